"""A load test on loopback: 50 concurrent clients for 20 s against ``lasalle serve``'s app.

Every request must be answered, and only with 2xx or a limit status (413, 429): no 5xx, no
timeout, no dropped connection.  The server must stay responsive: a probe of ``/api/health``
runs beside the clients, and the 429 answers (all slots busy) must come back at once rather
than after queueing.  The p95 latency of each kind of answer is printed (run with ``-s``).

The clients send what the page sends: simulations with changing gains (most requests), small
gain maps, and certificates of a few gain settings (cached after their first computation).
"""

from __future__ import annotations

import asyncio
import random
import socket
import subprocess
import sys
import time
from collections import Counter

import httpx
import numpy as np
import pytest

CLIENTS = 50
DURATION_S = 20.0
#: Answers the clients may get: success or a limit; anything else fails the test.
ALLOWED = {200, 413, 429}


def _request(rng: random.Random) -> tuple[str, dict]:
    u = rng.random()
    if u < 0.8:
        system = rng.choice(["two-link", "scalar-arm", "rigid-body"])
        params = {"two-link": {"k1": rng.uniform(0.2, 5), "kp": [rng.uniform(2, 40), rng.uniform(2, 40)]},
                  "scalar-arm": {"law": "lyapunov", "k": rng.uniform(0.2, 5)},
                  "rigid-body": {"k1": rng.uniform(0.2, 5), "k2": rng.uniform(1, 30)}}[system]
        return "/api/simulate", {"system": system, "params": params}
    if u < 0.9:
        return "/api/sweep", {"system": "two-link", "t_final": 10,
                              "x": {"name": "k1", "values": [0.5, 1.0, 2.0]},
                              "y": {"name": "kp", "index": 0, "values": [5.0, 10.0, 20.0]}}
    return "/api/verify", {"system": "two-link", "params": {"k1": rng.choice([1.0, 2.0, 3.0])}}


async def _client(c: httpx.AsyncClient, seed: int, stop: float, out: list) -> None:
    rng = random.Random(seed)
    while time.perf_counter() < stop:
        path, body = _request(rng)
        t0 = time.perf_counter()
        try:
            r = await c.post(path, json=body)
            # a 200 is a result, a 413/429 an ErrorResponse (read without parsing the JSON: the
            # clients share this process's CPU with the server)
            ok = r.content.startswith(b'{"system"') if r.status_code == 200 else r.content.startswith(b'{"error"')
            app_ms = float(r.headers["server-timing"].partition("dur=")[2])
            out.append((path, r.status_code, time.perf_counter() - t0, ok, app_ms))
        except httpx.HTTPError as e:  # a timeout or a dropped connection: recorded, fails the test
            out.append((path, type(e).__name__, time.perf_counter() - t0, False, float("nan")))
        if r.status_code == 429:
            await asyncio.sleep(0.2)  # back off a little, as the page does (it waits 0.3 s)


async def _probe(c: httpx.AsyncClient, stop: float, out: list) -> None:
    while time.perf_counter() < stop:
        t0 = time.perf_counter()
        r = await c.get("/api/health")
        out.append((r.status_code, time.perf_counter() - t0))
        await asyncio.sleep(0.25)


@pytest.fixture(scope="module")
def server():
    """``lasalle serve --no-open`` in its own process (its own GIL: the clients do not share it)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    proc = subprocess.Popen([sys.executable, "-m", "lasalle", "serve", "--no-open", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    try:
        while True:  # until it listens and the kernels are warm (not part of the load)
            assert proc.poll() is None, proc.stdout.read().decode()
            assert time.monotonic() < deadline, "lasalle serve did not start within 60 s"
            try:
                if httpx.get(url + "/api/health", timeout=2).json()["ready"]:
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_fifty_clients_for_twenty_seconds(server):
    url = server

    async def main():
        results: list = []
        probes: list = []
        limits = httpx.Limits(max_connections=CLIENTS + 5, max_keepalive_connections=CLIENTS + 5)
        async with httpx.AsyncClient(base_url=url, timeout=30, limits=limits) as c:
            stop = time.perf_counter() + DURATION_S
            await asyncio.gather(*(_client(c, i, stop, results) for i in range(CLIENTS)), _probe(c, stop, probes))
        return results, probes

    t0 = time.perf_counter()
    results, probes = asyncio.run(main())
    elapsed = time.perf_counter() - t0

    statuses = Counter(status for _, status, *_ in results)
    lat = {s: np.array([dt for _, st, dt, *_ in results if st == s]) for s in statuses}
    all_lat = np.array([dt for _, _, dt, *_ in results])
    probe_lat = np.array([dt for _, dt in probes])
    print(f"\nload: {CLIENTS} clients, {elapsed:.1f} s, {len(results)} requests ({len(results) / elapsed:.0f}/s), "
          f"statuses {dict(statuses)}")
    print(f"load: p50 {np.percentile(all_lat, 50) * 1e3:.0f} ms, p95 {np.percentile(all_lat, 95) * 1e3:.0f} ms, "
          f"max {all_lat.max() * 1e3:.0f} ms over every answer")
    for s, v in sorted(lat.items(), key=lambda kv: str(kv[0])):
        print(f"load: status {s}: {v.size} answers, p95 {np.percentile(v, 95) * 1e3:.0f} ms")
    print(f"load: /api/health probe p95 {np.percentile(probe_lat, 95) * 1e3:.0f} ms, "
          f"max {probe_lat.max() * 1e3:.0f} ms ({probe_lat.size} probes)")
    by_path = Counter((p, s) for p, s, *_ in results)
    print(f"load: by endpoint {dict(by_path)}")

    assert set(statuses) <= ALLOWED, statuses  # every request answered, 2xx or a limit status
    assert all(r[3] for r in results)
    assert statuses[200] >= 100, statuses  # the server got work done under load
    assert {p for p, s in by_path if s == 200} == {"/api/simulate", "/api/sweep", "/api/verify"}
    # responsive: the app answers "busy" without queueing the request behind the running ones.
    # Its own time for a 429 (Server-Timing: from the app receiving the request to its answer)
    # is well under a millisecond of work; the bound leaves room for the event loop's share of a
    # CPU-starved 2-core machine (other test suites running beside this one), not for a queue
    # (that would be a whole simulation or gain map per request ahead).
    app_ms = {s: np.array([r[4] for r in results if r[1] == s]) for s in (200, 429)}
    print("load: app time (Server-Timing) " + ", ".join(
        f"{s}: p50 {np.percentile(v, 50):.1f} ms, p95 {np.percentile(v, 95):.1f} ms" for s, v in app_ms.items() if v.size))
    if app_ms[429].size:
        assert np.percentile(app_ms[429], 95) < 1000.0
    assert probes and all(s == 200 for s, _ in probes)
    assert all_lat.max() < 30.0  # nothing waited for the client's timeout
