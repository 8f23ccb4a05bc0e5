"""``lasalle.sweep`` on a real Dask cluster: a scheduler and two workers on 127.0.0.1, and on a
``LocalDaskCluster`` (with the certificates computed on its worker).

The cluster is started as separate ``dask scheduler`` / ``dask worker`` processes on free
ports (found by binding a socket to port 0).  One worker is killed with SIGKILL (no nanny, so
it is gone for good) while it runs chunks or holds finished ones not yet stored, after some
chunks are stored; the scheduler gives its chunks to the other worker and the sweep completes.

Oracle: the same sweep run in-process.  The stores must be equal bit for bit: every run is
computed alone by the compiled kernel (its own adaptive steps, its own parameter row) and every
metric row by row, so neither the chunk a run sits in, nor the process, nor the order in which
chunks finish changes a value; both processes load the same compiled code from the shared
Numba cache on one machine.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import distributed
import numpy as np
import pytest
import xarray as xr

import lasalle as L
from lasalle.sweep import Axis, DaskCluster, ICGrid, sweep

ARM, CTRL = L.TwoLinkArm(), L.PassivityArm()
GRID = [Axis.linear("k1", 0.5, 3.0, 3), Axis.log("Kp", 2.0, 50.0, 3)]
ICS = ICGrid((Axis.linear("q1", -3.0, 3.0, 6), Axis.linear("q2", -3.0, 3.0, 6)))
KW = {"t_final": 8.0, "solver": L.Dopri5(rtol=1e-6, atol=1e-9), "chunk_runs": 36}  # 9 chunks of 36 runs
METRICS = ["settling_time", "overshoot", "peak_u", "chattering", "final_error"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args: str) -> subprocess.Popen:
    exe = Path(sys.executable).with_name("dask")
    return subprocess.Popen([str(exe), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=dict(os.environ))


@pytest.fixture()
def cluster():
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")]
    workers = {}
    try:
        for _ in range(2):
            wport = _free_port()
            p = _dask("worker", address, "--host", "127.0.0.1", "--worker-port", str(wport), "--nthreads", "1",
                      "--no-nanny", "--no-dashboard", "--death-timeout", "60")
            procs.append(p)
            workers[f"tcp://127.0.0.1:{wport}"] = p
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_dask_sweep_survives_a_killed_worker_and_equals_in_process(cluster, tmp_path):
    address, workers = cluster
    local = sweep(ARM, CTRL, GRID, ICS, METRICS, out=tmp_path / "local", **KW)
    assert local.n_chunks == 9
    killed: list[str] = []
    observer = distributed.Client(address, timeout=30)

    def kill_a_busy_worker(done: int, total: int, unit: str) -> None:
        if killed or done < 2 * 36:
            return
        deadline = time.monotonic() + 20
        # A worker with chunks running or queued, or holding finished chunks this process has
        # not stored yet (every chunk is submitted at once and the sweep waits in this call):
        # with the lane kernel the 36-run chunks take milliseconds, and a worker that was only
        # asked for running tasks was often found idle with its results done (seen in CI).
        # Killing it loses those results either way: the scheduler recomputes them elsewhere.
        while time.monotonic() < deadline:
            processing, held = observer.processing(), observer.has_what()
            busy = [w for w in workers if processing.get(w) or held.get(w)]
            if busy:
                workers[busy[0]].send_signal(signal.SIGKILL)
                workers[busy[0]].wait(timeout=10)
                killed.append(busy[0])
                return
            time.sleep(0.05)

    try:
        res = sweep(ARM, CTRL, GRID, ICS, METRICS, out=tmp_path / "dask", execution=DaskCluster(address),
                    progress=kill_a_busy_worker, **KW)
        alive = set(observer.scheduler_info()["workers"])
    finally:
        observer.close()
    assert killed, "no worker ran or held a chunk after two were stored: the kill did not happen mid-sweep"
    assert killed[0] not in alive and len(alive) == 1
    assert (res.computed, res.n_chunks) == (9, 9)
    got, ref = xr.open_zarr(tmp_path / "dask"), xr.open_zarr(tmp_path / "local")
    assert got.attrs["complete"] is True and got.attrs["identity"] == ref.attrs["identity"]
    for name in [*METRICS, "status"]:
        np.testing.assert_array_equal(got[name].values, ref[name].values, err_msg=name)


def test_local_cluster_with_certificates_equals_in_process(tmp_path):
    from lasalle.sweep import ICPoints, LocalDaskCluster
    from lasalle.sweep.metrics import VERDICT_CODES
    from lasalle.verify import verify

    args = (L.RigidBody(), L.PassivityAttitude(), [Axis("k2", [1.0, 12.0])],
            ICPoints([[0.1, -0.2, 0.05, 0.0, 0.0, 0.0], [0.0, 0.3, 0.0, 0.01, 0.0, 0.0]]),
            ["final_error", "peak_u", "certificate"])
    kw = {"t_final": 3.0, "t_eval": np.linspace(0.0, 3.0, 61), "chunk_runs": 2}
    sweep(*args, out=tmp_path / "local", **kw)
    res = sweep(*args, out=tmp_path / "cluster", execution=LocalDaskCluster(1), **kw)
    assert res.computed == 2
    got, ref = xr.open_zarr(tmp_path / "cluster"), xr.open_zarr(tmp_path / "local")
    for name in ("final_error", "peak_u", "status", "certificate"):
        np.testing.assert_array_equal(got[name].values, ref[name].values, err_msg=name)
    want = [VERDICT_CODES[verify(L.RigidBody(), L.PassivityAttitude(k2=k), region=None).verdict.value] for k in (1.0, 12.0)]
    assert got.certificate.values.tolist() == want
