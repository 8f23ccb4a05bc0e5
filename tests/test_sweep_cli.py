"""``lasalle sweep`` from the command line: end to end, its errors, Ctrl-C and kill -9.

Oracle: :func:`lasalle.sweep.sweep` called from Python with the objects the options stand for;
the command must produce the same sweep identity and the same values bit for bit (also after
being killed with SIGKILL and interrupted with SIGINT, then resumed by the same command).
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from _cli import run

import lasalle as L
from lasalle.cli_sweep import BASE_STATES, EXIT_INTERRUPTED
from lasalle.sweep import Axis, ChunkPlan, ICGrid, sweep

METRICS = "settling_time,overshoot,peak_u,chattering"


def _python_twin(out: Path, grid: list[str], ic: list[str], t_final: float, chunk_runs: int, **ctrl) -> Path:
    sweep(L.TwoLinkArm(), L.PassivityArm(**ctrl), [Axis.parse(g) for g in grid],
          ICGrid(tuple(Axis.parse(a) for a in ic), base=np.array(BASE_STATES["two-link"])), METRICS.split(","),
          out=out, t_final=t_final, chunk_runs=chunk_runs)
    return out


def _same(a: Path, b: Path) -> None:
    got, ref = xr.open_zarr(a), xr.open_zarr(b)
    assert got.attrs["identity"] == ref.attrs["identity"]
    for name in [*METRICS.split(","), "status"]:
        np.testing.assert_array_equal(got[name].values, ref[name].values, err_msg=name)


def test_cli_sweep_end_to_end_with_plots(tmp_path):
    grid, ic = ["k1=0.5:3:2", "Kp=log:2:50:2"], ["q1=-3:3:4", "q2=-3:3:3"]
    args = ["sweep", "two-link", "--out", tmp_path / "s", "--t-final", "5", "--chunk-runs", "12",
            "--metrics", METRICS, "--plot", "k1,Kp", "--q-ref", "0.4", "0"]
    for g in grid:
        args += ["--grid", g]
    for a in ic:
        args += ["--ic-grid", a]
    r = run(*args)
    assert r.exit_code == 0, r.stderr
    assert "wrote" in r.stdout and "48 runs in 4 chunks: 4 computed" in r.stdout
    for f in ("settling_time_k1_Kp.png", "peak_u_k1_Kp.png", "basin_q1_q2.png"):
        assert (tmp_path / "s" / "plots" / f).stat().st_size > 10_000, f
    _same(tmp_path / "s", _python_twin(tmp_path / "py", grid, ic, 5.0, 12, q_ref=(0.4, 0.0)))
    again = run(*args)  # the same command on a finished store: nothing recomputed
    assert again.exit_code == 0 and "0 computed, 4 resumed from the store" in again.stdout


@pytest.mark.parametrize("extra, match", [
    (["--grid", "kd=1:2:3"], r"'kd' is not a field of TwoLinkArm or PassivityArm; the gain axes are .*k1"),
    (["--grid", "k1=1:2"], r"--grid k1=1:2: axis k1: 'k1=1:2' must have START:STOP:NUM"),
    (["--ic-grid", "q1=0:1:2", "--ic-random", "5"], "--ic-grid and --ic-random exclude each other"),
    (["--seed", "3"], "--seed and --ic-range apply to --ic-random N"),
    (["--metrics", "speed"], "unknown metric 'speed'; the metrics are settling_time"),
    (["--grid", "k1=1:2:2", "--plot", "k1,q9"], r"--plot k1,q9: 'q9' is not an axis of this sweep; the axes are k1, run"),
    (["--local-cluster", "2", "--scheduler", "tcp://127.0.0.1:8786"], "--scheduler and --local-cluster exclude"),
    (["--kp", "10"], r"--kp takes 2 numbers for two-link"),
    (["--grid", "k1=-1:1:3"], r"axis k1 = -1 \(controller.k1 = value\): k1 must be > 0"),
])
def test_cli_sweep_errors(tmp_path, extra, match):
    r = run("sweep", "two-link", "--out", tmp_path / "s", *extra)
    assert r.exit_code == 2, r.stdout
    assert r.stderr.startswith("Error: ")
    assert re.search(match, " ".join(r.stderr.split())), r.stderr


def test_cli_scheduler_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("LASALLE_SCHEDULER", "localhost-8786")
    r = run("sweep", "two-link", "--out", tmp_path / "s", "--grid", "k1=1:2:2")
    assert r.exit_code == 2
    assert "--scheduler: a Dask scheduler address is written tcp://HOST:PORT; got 'localhost-8786'" in r.stderr


def test_cli_store_of_another_sweep_is_refused(tmp_path):
    base = ["sweep", "two-link", "--out", tmp_path / "s", "--t-final", "1", "--metrics", "final_error"]
    assert run(*base, "--grid", "k1=1:2:2").exit_code == 0
    r = run(*base, "--grid", "k1=1:2:3")
    assert r.exit_code == 2 and r.stderr.startswith("Error: ")
    assert re.search(r"holds a different sweep \(.*gain_axes.* changed: stored \w+, this one \w+\); results are "
                     "never mixed", r.stderr)
    assert run(*base, "--grid", "k1=1:2:3", "--new-store").exit_code == 0


def _markers(out: Path) -> int:
    """Finished chunks: the markers named by their number (a kill may leave a marker's temporary
    file, ``.N.tmp-PID``, which is not a marker and is ignored on resume)."""
    d = out / ".lasalle" / "done"
    return sum(p.name.isdigit() for p in d.iterdir()) if d.exists() else 0


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "lasalle", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _signal_after(p: subprocess.Popen, out: Path, markers: int, sig: int) -> int:
    """Send ``sig`` once ``out`` holds ``markers`` finished chunks; return how many it held."""
    deadline = time.monotonic() + 120
    while _markers(out) < markers:
        assert p.poll() is None, f"the sweep ended before it could be interrupted: {p.communicate()}"
        assert time.monotonic() < deadline, "no chunk finished in 120 s"
        time.sleep(0.01)
    p.send_signal(sig)
    return _markers(out)


def test_kill_9_then_ctrl_c_then_resume_equals_an_uninterrupted_sweep(tmp_path):
    grid, ic = ["k1=0.5:3:4", "Kp=log:2:50:4"], ["q1=-3:3:15", "q2=-3:3:10"]  # 2400 runs
    # blocks (1, 1, 5, 10): 48 chunks, so that even a fast machine spends seconds on their writes
    n = ChunkPlan((4, 4, 15, 10), 50).n_chunks
    out = tmp_path / "s"
    args = ["sweep", "two-link", "--out", str(out), "--t-final", "10", "--chunk-runs", "50", "--metrics", METRICS]
    for g in grid:
        args += ["--grid", g]
    for a in ic:
        args += ["--ic-grid", a]
    assert n == 48
    p = _start(args)
    held = _signal_after(p, out, 2, signal.SIGKILL)  # machine lost
    p.communicate(timeout=30)
    assert p.returncode == -signal.SIGKILL
    p = _start(args)
    _signal_after(p, out, held + 3, signal.SIGINT)  # Ctrl-C
    _, err = p.communicate(timeout=60)
    assert p.returncode == EXIT_INTERRUPTED, err
    assert "Interrupted: sweep interrupted with" in err and "run the same sweep again to resume" in err
    stored = _markers(out)
    assert held < stored < n
    p = _start(args)
    so, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert f"{n} chunks: {n - stored} computed, {stored} resumed from the store" in " ".join(so.split())
    _same(out, _python_twin(tmp_path / "py", grid, ic, 10.0, 50))
