"""Outputs appear whole or not at all (issue 11, item 2): ``lasalle._atomic`` and its users
(``Trajectory.to_csv``, ``save_figure``, the report build).

Oracles: the previous file's bytes, kept aside before the write; the folder's listing (no
temporary file left behind by a failure); a writer process killed with SIGKILL while its
temporary file is growing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import lasalle as L
from lasalle._atomic import atomic_outputs, atomic_path, atomic_write, write_bytes_atomic, write_text_atomic


class Boom(RuntimeError):
    pass


def _old(tmp_path: Path, name: str = "a.csv", data: bytes = b"old,file\n1,2\n") -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


def test_a_write_that_raises_leaves_the_old_file_and_no_temporary(tmp_path):
    p = _old(tmp_path)
    with pytest.raises(Boom):
        with atomic_write(p) as f:
            f.write("new,half")
            raise Boom
    assert p.read_bytes() == b"old,file\n1,2\n"
    assert os.listdir(tmp_path) == ["a.csv"]
    write_text_atomic(p, "new\n")
    assert p.read_text() == "new\n" and os.listdir(tmp_path) == ["a.csv"]


def test_the_temporary_keeps_the_suffix_and_the_old_files_permissions(tmp_path):
    p = _old(tmp_path, "fig.svg")
    os.chmod(p, 0o640)
    with atomic_path(p) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".svg" and tmp.name.startswith(".fig.tmp-")
        tmp.write_text("<svg/>")
        assert p.read_bytes() == b"old,file\n1,2\n"  # untouched until the block ends
    assert p.read_text() == "<svg/>" and (os.stat(p).st_mode & 0o777) == 0o640


def test_several_outputs_are_committed_together_or_not_at_all(tmp_path):
    a = _old(tmp_path)
    (tmp_path / "blocker").write_text("a file where a folder should be")
    with pytest.raises(OSError):  # the second destination cannot be written: nothing is
        with atomic_outputs(a, tmp_path / "blocker" / "plot.png") as (ta, tp):
            ta.write_text("new")  # pragma: no cover - the temporaries are made before the block
    assert a.read_bytes() == b"old,file\n1,2\n" and sorted(os.listdir(tmp_path)) == ["a.csv", "blocker"]
    b = tmp_path / "b.json"
    with pytest.raises(Boom):
        with atomic_outputs(a, b) as (ta, tb):
            ta.write_text("new a")
            tb.write_text("new b")
            raise Boom  # e.g. the plot failed after the CSV was written
    assert a.read_bytes() == b"old,file\n1,2\n" and not b.exists()
    with atomic_outputs(a, b) as (ta, tb):
        ta.write_text("new a")
        tb.write_text("new b")
    assert (a.read_text(), b.read_text()) == ("new a", "new b")
    assert sorted(os.listdir(tmp_path)) == ["a.csv", "b.json", "blocker"]
    with pytest.raises(ValueError, match="given twice"):
        with atomic_outputs(a, tmp_path / "." / "a.csv"):
            pass  # pragma: no cover


def _trajectory(points: int = 201) -> L.Trajectory:
    return L.simulate(L.TwoLinkArm(), L.PassivityArm(), [[0.5, -0.3, 0.0, 0.0]], 2.0,
                      t_eval=np.linspace(0.0, 2.0, points))


def test_to_csv_failing_mid_write_keeps_the_old_csv(tmp_path, monkeypatch):
    p = _old(tmp_path)
    tr = _trajectory()

    def half(fname, *args, **kwargs):
        Path(fname).write_text("t,run\n0,")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savetxt", half)
    with pytest.raises(OSError, match="No space left"):
        tr.to_csv(p)
    assert p.read_bytes() == b"old,file\n1,2\n" and os.listdir(tmp_path) == ["a.csv"]
    monkeypatch.undo()
    assert tr.to_csv(p) == p
    rows = np.loadtxt(p, delimiter=",", skiprows=1)
    assert rows.shape == (201, len(tr.columns)) and os.listdir(tmp_path) == ["a.csv"]


def test_save_figure_is_atomic_and_takes_the_format_from_the_suffix(tmp_path, monkeypatch):
    from lasalle.plots import save_figure
    from lasalle.plots.trajectory import plot_trajectory

    fig = plot_trajectory(_trajectory(51))
    png = save_figure(fig, tmp_path / "s.png")
    svg = save_figure(fig, tmp_path / "s.svg")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and b"<svg" in svg.read_bytes()[:400]
    before = png.read_bytes()

    def half(fname, **kwargs):
        Path(fname).write_bytes(b"\x89PNG half")
        raise Boom

    monkeypatch.setattr(fig, "savefig", half)
    with pytest.raises(Boom):
        save_figure(fig, png)
    assert png.read_bytes() == before and sorted(os.listdir(tmp_path)) == ["s.png", "s.svg"]


def test_report_files_are_written_atomically(tmp_path, monkeypatch):
    from lasalle.report import build

    p = write_bytes_atomic(tmp_path / "findings.json", b"{}\n")
    monkeypatch.setattr(os, "replace", lambda *a: (_ for _ in ()).throw(Boom()))
    with pytest.raises(Boom):
        build._write_atomic(p, b'{"new": 1}\n')
    assert p.read_bytes() == b"{}\n" and os.listdir(tmp_path) == ["findings.json"]


# A writer of a CSV big enough to take a few seconds (1.2 M rows).
WRITER = """
import sys
import numpy as np
import lasalle as L
tr = L.simulate(L.TwoLinkArm(), L.PassivityArm(), [[0.5, -0.3, 0.0, 0.0]] * 4, 4.0,
                t_eval=np.linspace(0.0, 4.0, 300_001))
print("simulated", flush=True)
tr.to_csv(sys.argv[1])
"""


def test_a_writer_killed_mid_write_leaves_the_previous_csv_intact(tmp_path):
    p = _old(tmp_path)
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(p)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        grown = None
        while grown is None:  # a file (the temporary, or the CSV itself) is being filled
            assert proc.poll() is None, f"the writer ended before it was killed: {proc.communicate()}"
            assert time.monotonic() < deadline, "the writer wrote nothing in 120 s"
            for f in tmp_path.iterdir():
                if f.stat().st_size > 1_000_000:
                    grown = f
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    assert p.read_bytes() == b"old,file\n1,2\n"  # the previous file, whole
    assert grown.name.startswith(".a.tmp-")  # only a hidden temporary holds the truncated rows
