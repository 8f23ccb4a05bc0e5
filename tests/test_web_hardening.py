"""The server against hostile and broken clients (issue 11, items 4-7).

Oracles: raw sockets speaking HTTP/1.1 by hand (a chunked 256 MB upload, trickled headers,
forged ``Host`` headers, two requests on one connection), the server process's resident memory
(psutil), a server in a child process with a low file limit, and ``RepeatFilter`` on a fake
clock.  Servers run on 127.0.0.1 with ``warm=False`` apps (no request here simulates).
"""

from __future__ import annotations

import importlib
import json
import logging
import select
import socket
import subprocess
import sys
import time
from urllib.parse import urlsplit

import httpx
import numpy as np
import psutil
import pytest
from fastapi.testclient import TestClient

from lasalle.errors import ParameterError
from lasalle.web import create_app
from lasalle.web.guard import RepeatFilter, allowed_hosts
from lasalle.web.server import ServerSettings, connection_cap, guarded_app, listen_backlog, serve_in_thread


def _connect(url: str, timeout: float = 10.0) -> socket.socket:
    u = urlsplit(url)
    return socket.create_connection((u.hostname, u.port), timeout=timeout)


def _read_response(sock: socket.socket) -> tuple[int, dict[str, str], bytes]:
    """One HTTP/1.1 response with a Content-Length: status, headers, body."""
    buf = b""
    while b"\r\n\r\n" not in buf:
        data = sock.recv(65536)
        if not data:
            raise ConnectionError(f"closed after {buf!r}")
        buf += data
    head, body = buf.split(b"\r\n\r\n", 1)
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    headers = {k.strip().lower(): v.strip() for k, v in (line.split(":", 1) for line in lines[1:])}
    n = int(headers.get("content-length", "0"))
    while len(body) < n:
        data = sock.recv(65536)
        if not data:
            raise ConnectionError("closed mid-body")
        body += data
    return status, headers, body[:n]


def _request(sock: socket.socket, method: str, path: str, host: str = "127.0.0.1",
             body: bytes | None = None) -> tuple[int, dict[str, str], bytes]:
    extra = f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n" if body is not None else ""
    sock.sendall(f"{method} {path} HTTP/1.1\r\nHost: {host}\r\n{extra}\r\n".encode() + (body or b""))
    return _read_response(sock)


def _closed(sock: socket.socket) -> bool:
    """The server closed (or reset) the connection: whatever it sent last has been read."""
    try:
        while select.select([sock], [], [], 0)[0]:
            if not sock.recv(65536):
                return True
    except OSError:
        return True
    return False


# ---------------------------------------------------------------------------------------------
# Item 4: a chunked body is counted as it streams
# ---------------------------------------------------------------------------------------------
def test_a_chunked_256_mb_upload_gets_413_at_the_limit_with_flat_memory():
    app = create_app(warm=False)
    limit = 1_000_000  # Limits().max_body_bytes
    me = psutil.Process()
    with serve_in_thread(app) as url:
        sock = _connect(url)
        assert _request(sock, "GET", "/api/health")[0] == 200
        rss0 = me.memory_info().rss
        sock.sendall(b"POST /api/simulate HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                     b"Transfer-Encoding: chunked\r\n\r\n")
        piece = b" " * 65536
        chunk = f"{len(piece):x}\r\n".encode() + piece + b"\r\n"
        sent = 0
        while sent < 256 * 2**20 and not select.select([sock], [], [], 0)[0]:  # until the answer comes
            sock.sendall(chunk)
            sent += len(piece)
        status, headers, body = _read_response(sock)
        grew = me.memory_info().rss - rss0
        sock.close()
    assert status == 413, (status, body)
    assert json.loads(body) == {"error": f"the request body has more than {limit} bytes; the server takes at most "
                                         f"{limit}", "field": None, "detail": None}
    assert limit < sent < 32 * 2**20  # stopped at the limit, plus what the socket buffers held
    assert grew < 8 * 2**20, f"the server's memory grew by {grew / 2**20:.1f} MB"


def test_a_chunked_body_over_the_limit_through_the_asgi_app():
    from lasalle.web.systems import Limits

    with TestClient(create_app(Limits(max_body_bytes=1000), warm=False)) as c:
        def body():
            yield b'{"system": "two-link", "params": {"k1": '
            for _ in range(100):
                yield b" " * 100
            yield b"1}"

        r = c.post("/api/simulate", content=body(), headers={"Content-Type": "application/json"})
        assert r.status_code == 413 and r.json()["error"].startswith("the request body has more than 1000 bytes")
        assert r.json()["field"] is None


# ---------------------------------------------------------------------------------------------
# Item 5: slow clients time out; connections are capped below the file limit; logs rate-limited
# ---------------------------------------------------------------------------------------------
def test_trickled_headers_time_out_and_health_answers_with_twice_the_cap_open():
    cap, timeout = 20, 1.5
    settings = ServerSettings(request_timeout_s=timeout, max_connections=cap)
    with serve_in_thread(create_app(warm=False), settings=settings) as url:
        slow = []
        for _ in range(2 * cap):
            s = _connect(url)
            s.sendall(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n")
            slow.append((time.monotonic(), s))
        t0 = time.monotonic()
        r = httpx.get(url + "/api/health", timeout=5)  # a fresh client among 2 x cap slow ones
        assert r.status_code == 200 and time.monotonic() - t0 < 2.0
        closed_after: list[float] = []
        deadline = time.monotonic() + timeout + 3.0
        pending = list(slow)
        while pending and time.monotonic() < deadline:
            for opened, s in list(pending):
                if _closed(s):
                    closed_after.append(time.monotonic() - opened)
                    pending.remove((opened, s))
                else:
                    try:
                        s.send(b"X-Trickle: 1\r\n")  # one header line at a time, never the end
                    except OSError:
                        pass
            time.sleep(0.1)
        open_at_end = [time.monotonic() - o for o, _ in pending]
        for _, s in slow:
            s.close()
    assert not open_at_end, f"{len(open_at_end)} trickling connections still open after {timeout + 3.0:g} s"
    assert max(closed_after) < timeout + 1.0


def test_the_timeout_answers_408_to_a_head_that_never_ends():
    with serve_in_thread(create_app(warm=False), settings=ServerSettings(request_timeout_s=0.5)) as url:
        s = _connect(url)
        s.sendall(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n")
        status, headers, body = _read_response(s)
        assert status == 408 and headers["connection"] == "close"
        assert json.loads(body)["error"] == "the request did not arrive within 0.5 s"
        s.close()
        s = _connect(url)  # a keep-alive connection waits between requests (keep_alive_s), not 0.5 s
        assert _request(s, "GET", "/api/health")[0] == 200
        time.sleep(1.0)
        assert _request(s, "GET", "/api/health")[0] == 200
        s.close()


def test_the_connection_cap_stays_below_the_file_limit():
    for files in (256, 1024, 4096, 20000, 1 << 20):
        cap, backlog = connection_cap(files), listen_backlog(files)
        assert cap + 2 * backlog + 64 <= files, files  # 64: the process's own files
        assert cap >= min(files // 2, 1000)


SERVER = """
import resource, sys, time
soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
resource.setrlimit(resource.RLIMIT_NOFILE, (256, hard))
from lasalle.web import create_app
from lasalle.web.server import serve_in_thread
with serve_in_thread(create_app(warm=False)) as url:
    print(url, flush=True)
    sys.stdin.readline()
"""


def test_a_flood_of_connections_cannot_exhaust_a_low_file_limit():
    pytest.importorskip("resource")
    proc = subprocess.Popen([sys.executable, "-c", SERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    socks = []
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://"), proc.communicate(timeout=30)
        u = urlsplit(url)
        for _ in range(600):  # over twice the 256 files the server may open, all at once
            s = socket.socket()
            s.setblocking(False)
            s.connect_ex((u.hostname, u.port))
            socks.append(s)
        deadline = time.monotonic() + 20
        waiting = list(socks)
        while waiting and time.monotonic() < deadline:  # every connect done (the kernel queues them)
            _, ready, _ = select.select([], waiting, [], 0.5)
            waiting = [s for s in waiting if s not in ready]
        assert len(psutil.Process(proc.pid).net_connections()) < 256
        r = httpx.get(url + "/api/health", timeout=10)
        assert r.status_code == 200
    finally:
        for s in socks:
            s.close()
        out, err = proc.communicate("\n", timeout=30)
    assert proc.returncode == 0, err
    assert len(err) < 2000 and "Too many open files" not in err, err[-2000:]


def test_repeated_log_lines_are_counted_not_written():
    now = [100.0]
    f = RepeatFilter(5, clock=lambda: now[0])
    logger = logging.getLogger("lasalle.test.flood")
    records = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record.getMessage())

    logger.addHandler(Keep())
    logger.addFilter(f)
    logger.propagate = False
    try:
        for i in range(1000):
            logger.error("socket.accept() out of system resource\nsocket: %d", i)
        logger.error("another message")
        now[0] += 1.0
        logger.error("socket.accept() out of system resource\nsocket: %d", 1000)
    finally:
        logger.removeFilter(f)
        logger.handlers.clear()
    assert records[:5] == [f"socket.accept() out of system resource\nsocket: {i}" for i in range(5)]
    assert records[5] == "another message"
    assert records[6] == "socket.accept() out of system resource\nsocket: 1000 [995 more like this in the last 1.0 s]"
    assert len(records) == 7
    with pytest.raises(ParameterError, match="per_second must be an integer >= 1"):
        RepeatFilter(0)


# ---------------------------------------------------------------------------------------------
# Item 6: the Host header must name this server
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("base, allowed", [
    ("http://127.0.0.1:8000", True), ("http://localhost:8000", True), ("http://[::1]:8000", True),
    ("http://LOCALHOST.", True), ("http://evil.example", False), ("http://127.0.0.1.evil.example:8000", False),
    ("http://tuner.lan:8000", False),
])
def test_only_this_servers_names_are_served(base, allowed):
    with TestClient(guarded_app(create_app(warm=False), "127.0.0.1"), base_url=base) as c:
        r = c.get("/api/health")
    if allowed:
        assert r.status_code == 200
    else:
        host = urlsplit(base).netloc
        assert r.status_code == 400
        assert r.json() == {"error": f"the Host header {host!r} is not a name of this server (127.0.0.1, [::1], "
                                     f"localhost); to serve it, start the server with --allow-host "
                                     f"{urlsplit(base).hostname}", "field": None, "detail": None}


def test_allow_host_and_the_bound_host_add_names():
    app = guarded_app(create_app(warm=False), "192.168.1.20", ["tuner.lan", "Lab.Example.org:8000"])
    for base in ("http://tuner.lan:8000", "http://lab.example.org", "http://192.168.1.20:8000", "http://localhost"):
        with TestClient(app, base_url=base) as c:
            assert c.get("/api/health").status_code == 200, base
    assert allowed_hosts("::1") == {"127.0.0.1", "localhost", "[::1]"}
    assert allowed_hosts("0.0.0.0") == {"127.0.0.1", "localhost", "[::1]"}
    assert "*" in allowed_hosts(None, ["*"])
    with pytest.raises(ParameterError, match="--allow-host takes a host name .* got 'a/b'"):
        allowed_hosts(None, ["a/b"])


def test_a_forged_host_is_refused_by_the_real_server_and_the_connection_goes_on():
    with serve_in_thread(create_app(warm=False)) as url:
        s = _connect(url)
        status, _, body = _request(s, "GET", "/api/health", host="evil.example")
        assert status == 400 and json.loads(body)["error"].startswith("the Host header 'evil.example' is not")
        status, _, body = _request(s, "GET", "/api/health", host=urlsplit(url).netloc)
        assert status == 200 and json.loads(body)["status"] == "ok"
        s.close()


def test_serve_allow_host_reaches_the_server(monkeypatch):
    import uvicorn
    from _cli import run

    apps = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: apps.append((app, kw)))
    r = run("serve", "--no-open", "--allow-host", "tuner.lan", "--allow-host", "box.local")
    assert r.exit_code == 0, r.output
    app, kw = apps[0]
    assert app.hosts == {"127.0.0.1", "localhost", "[::1]", "tuner.lan", "box.local"}
    assert kw["timeout_keep_alive"] == 30 and kw["backlog"] == listen_backlog()
    r = run("serve", "--no-open", "--allow-host", "a b")
    assert r.exit_code == 2 and "--allow-host" in r.output + r.stderr


# ---------------------------------------------------------------------------------------------
# Item 7: an unexpected error is a JSON 500, logged, on a connection that stays open
# ---------------------------------------------------------------------------------------------
def test_an_unexpected_error_is_a_json_500_and_the_connection_stays_usable(monkeypatch, caplog):
    verify_module = importlib.import_module("lasalle.verify")  # (lasalle.verify is also the function)

    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(verify_module, "verify", singular)
    caplog.set_level(logging.ERROR, logger="lasalle.web")
    with serve_in_thread(create_app(warm=False)) as url:
        s = _connect(url)
        status, headers, body = _request(s, "POST", "/api/verify", body=b'{"system": "two-link"}')
        assert status == 500 and headers["content-type"] == "application/json"
        assert headers.get("connection") != "close"
        assert json.loads(body) == {"error": "internal error: LinAlgError: Singular matrix", "field": None,
                                    "detail": None}
        status, _, body = _request(s, "GET", "/api/health")  # the same connection
        assert status == 200 and json.loads(body)["status"] == "ok"
        s.close()
    logged = [r for r in caplog.records if r.name == "lasalle.web" and r.levelno == logging.ERROR]
    assert logged and logged[0].getMessage() == "internal error on POST /api/verify"
    assert logged[0].exc_info is not None and logged[0].exc_info[0] is np.linalg.LinAlgError


def test_an_unexpected_error_through_the_asgi_app(monkeypatch):
    verify_module = importlib.import_module("lasalle.verify")
    monkeypatch.setattr(verify_module, "verify", lambda *a, **k: 1 / 0)
    with TestClient(create_app(warm=False), raise_server_exceptions=True) as c:
        r = c.post("/api/verify", json={"system": "scalar-arm"})
    assert r.status_code == 500
    assert r.json() == {"error": "internal error: ZeroDivisionError: division by zero", "field": None, "detail": None}

