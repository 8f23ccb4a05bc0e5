"""One writer per sweep store, a resume that verifies what it trusts, no half-built stores
(issue 11, items 1 and 3).

Oracles:

* the store of the same sweep written once without interference (the reference), compared
  file by file, bit for bit (every file but the lock, which holds its writer's process id);
* a writer in a second process that holds the lock between two chunks (it waits in its
  progress callback), so that the second writer meets a held lock deterministically, and that
  is then killed with SIGKILL, so that the kernel, not the writer, must drop the lock.
"""

from __future__ import annotations

import hashlib
import importlib
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lasalle.errors import ParameterError
from lasalle.sweep import DaskCluster, SweepMismatchError, sweep
from lasalle.sweep.store import SweepLockedError

# The sweep, as source: the test and the writer process run the same one.
SETUP = """
import numpy as np
import lasalle as L
from lasalle.sweep import Axis, ICGrid

ARM, CTRL = L.TwoLinkArm(), L.PassivityArm()
GRID = [Axis("k1", [1.0, 2.0])]
ICS = ICGrid((Axis.linear("q1", -1.0, 1.0, 3), Axis.linear("q2", -1.0, 1.0, 2)))
METRICS = ["settling_time", "overshoot", "final_error"]
KW = dict(t_final=2.0, solver=L.Dopri5(rtol=1e-6, atol=1e-9), t_eval=np.linspace(0.0, 2.0, 51), chunk_runs=2)
"""
ns: dict = {}
exec(SETUP, ns)
ARM, CTRL, GRID, ICS, METRICS, KW = (ns[k] for k in ("ARM", "CTRL", "GRID", "ICS", "METRICS", "KW"))
N_CHUNKS = 6  # runs (2, 3, 2), chunk_runs 2: blocks (2, 3, 1)

# A writer that stores one chunk, then holds the store (and its lock) until GO exists.
WRITER = SETUP + """
import pathlib, sys, time
from lasalle.sweep import sweep

out, held, go = map(pathlib.Path, sys.argv[1:4])

def hold(done, total, unit):
    if done > 0 and not held.exists():
        held.write_text("one chunk stored")
        deadline = time.monotonic() + 120
        while not go.exists() and time.monotonic() < deadline:
            time.sleep(0.01)

sweep(ARM, CTRL, GRID, ICS, METRICS, out=out, progress=hold, **KW)
"""


def _files(root: Path) -> dict[str, bytes]:
    """Every file of a store by relative path, but the lock (its writer's process id)."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.relative_to(root).as_posix() != ".lasalle/lock"}


def _digest(root: Path) -> str:
    h = hashlib.sha256()
    for k, v in _files(root).items():
        h.update(k.encode() + b"\0" + v)
    return h.hexdigest()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "store"
    res = sweep(ARM, CTRL, GRID, ICS, METRICS, out=path, **KW)
    assert (res.n_chunks, res.computed) == (N_CHUNKS, N_CHUNKS)
    return path


def _wait_for(path: Path, proc: subprocess.Popen, seconds: float = 120.0) -> None:
    deadline = time.monotonic() + seconds
    while not path.exists():
        if proc.poll() is not None:
            raise AssertionError(f"the writer ended early: {proc.communicate()}")
        assert time.monotonic() < deadline, f"{path} did not appear in {seconds:g} s"
        time.sleep(0.01)


def test_second_writer_is_refused_while_the_first_holds_the_lock_and_kill_9_frees_it(reference, tmp_path):
    out, held, go = tmp_path / "D", tmp_path / "held", tmp_path / "go"
    first = subprocess.Popen([sys.executable, "-c", WRITER, str(out), str(held), str(go)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(held, first)
        before = _digest(out)
        assert (out / ".lasalle" / "lock").read_text().strip() == str(first.pid)
        # the scenario: the same sweep, and another one told to replace the store
        with pytest.raises(SweepLockedError, match=rf"{out.name}' is being written by process {first.pid} .*one "
                                                   "writer") as e:
            sweep(ARM, CTRL, GRID, ICS, METRICS, out=out, **KW)
        assert (e.value.path, e.value.pid) == (out, first.pid)
        with pytest.raises(SweepLockedError, match=f"process {first.pid}"):
            sweep(ARM, CTRL, GRID, ICS, METRICS, out=out, new_store=True, **dict(KW, t_final=1.5, t_eval=None))
        assert _digest(out) == before  # the refused writers touched nothing
        first.send_signal(signal.SIGKILL)  # holding the lock: only the kernel can release it
        first.wait(30)
    finally:
        go.write_text("go")
        if first.poll() is None:
            first.kill()
        first.communicate()
    res = sweep(ARM, CTRL, GRID, ICS, METRICS, out=out, **KW)
    assert res.resumed >= 1 and res.resumed + res.computed == N_CHUNKS
    assert _files(out) == _files(reference)


def _chunk_file(store: Path, name: str) -> Path:
    return store / name / "0.0.0"


DAMAGES = {
    # what was damaged -> (how, chunks recomputed)
    "a chunk file deleted": (lambda s: _chunk_file(s, "settling_time").unlink(), 1),
    "a metric folder removed": (lambda s: shutil.rmtree(s / "overshoot"), N_CHUNKS),
    "a chunk file truncated": (lambda s: _chunk_file(s, "status").write_bytes(
        _chunk_file(s, "status").read_bytes()[:5]), 1),
    "a chunk file overwritten": (lambda s: (s / "final_error" / "1.2.0").write_bytes(
        (s / "final_error" / "0.0.0").read_bytes()), 1),
    "a marker that does not parse": (lambda s: (s / ".lasalle" / "done" / "3").write_text("{"), 1),
    "the root attributes overwritten": (lambda s: (s / ".zattrs").write_text("{}"), 0),
    "the consolidated metadata deleted": (lambda s: (s / ".zmetadata").unlink(), 0),
    "an array's metadata deleted": (lambda s: (s / "k1" / ".zarray").unlink(), 0),
    "a coordinate's data overwritten": (lambda s: (s / "q1" / "0").write_bytes(b"\0" * 8), 0),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_store_heals_to_the_bytes_of_an_undamaged_one(reference, tmp_path, damage):
    how, recomputed = DAMAGES[damage]
    out = tmp_path / "D"
    shutil.copytree(reference, out)
    how(out)
    res = sweep(ARM, CTRL, GRID, ICS, METRICS, out=out, **KW)
    assert (res.computed, res.resumed) == (recomputed, N_CHUNKS - recomputed)
    assert _files(out) == _files(reference)


def test_a_store_damaged_mid_run_is_not_marked_complete_before_it_heals(reference, tmp_path):
    import xarray as xr

    out = tmp_path / "D"
    shutil.copytree(reference, out)
    _chunk_file(out, "settling_time").unlink()

    def look(done, total, unit):  # called once the store is open, before any chunk is computed
        if done < total:
            seen.append(xr.open_zarr(out).attrs["complete"])

    seen: list[bool] = []
    sweep(ARM, CTRL, GRID, ICS, METRICS, out=out, progress=look, **KW)
    assert seen == [False] and xr.open_zarr(out).attrs["complete"] is True


# ---------------------------------------------------------------------------------------------
# Nothing half-built (item 3)
# ---------------------------------------------------------------------------------------------
@pytest.fixture
def refused_address():
    """A port bound but not listening: connecting to it is refused at once."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.bind(("127.0.0.1", 0))
    try:
        yield f"tcp://127.0.0.1:{s.getsockname()[1]}"
    finally:
        s.close()


def test_an_unreachable_scheduler_is_reported_fast_and_leaves_no_store(tmp_path, refused_address):
    out = tmp_path / "D"
    t0 = time.monotonic()
    with pytest.raises(ParameterError, match=f"cannot reach the Dask scheduler at {refused_address} "
                                             r"\(ConnectionRefusedError"):
        sweep(ARM, CTRL, GRID, ICS, METRICS, out=out, execution=DaskCluster(refused_address), **KW)
    assert time.monotonic() - t0 < 5.0
    assert not out.exists()
    (tmp_path / "empty").mkdir()  # a folder of the user's stays as it was
    with pytest.raises(ParameterError, match="cannot reach"):
        sweep(ARM, CTRL, GRID, ICS, METRICS, out=tmp_path / "empty", execution=DaskCluster(refused_address), **KW)
    assert list((tmp_path / "empty").iterdir()) == []


def test_a_first_chunk_that_fails_leaves_no_store_and_the_users_store_intact(reference, tmp_path, monkeypatch):
    E = importlib.import_module("lasalle.sweep.execute")  # (lasalle.sweep is also the function)

    def no_finite_sample(*args, **kwargs):
        raise ParameterError("every run of the chunk has no finite sample")

    monkeypatch.setattr(E, "run_chunk", no_finite_sample)
    out = tmp_path / "D"
    with pytest.raises(ParameterError, match="no finite sample"):
        sweep(ARM, CTRL, GRID, ICS, METRICS, out=out, **KW)
    assert not out.exists()
    # a store of another sweep, to be replaced: it stays whole until a first chunk replaces it
    other = tmp_path / "other"
    shutil.copytree(reference, other)
    before = _files(other)
    with pytest.raises(ParameterError, match="no finite sample"):
        sweep(ARM, CTRL, GRID, ICS, ["final_error"], out=other, new_store=True, **KW)
    assert _files(other) == before
    monkeypatch.undo()
    with pytest.raises(SweepMismatchError):  # and it is still the other sweep's
        sweep(ARM, CTRL, GRID, ICS, ["final_error"], out=other, **KW)
    assert _files(other) == before
