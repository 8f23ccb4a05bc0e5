"""Editing a formula must never leave stale compiled code behind.

Numba checks a cached function against its own source file only; the kernel inlines the
formulas of other files.  This test works on a private copy of the package (its own cache
files), runs a simulation, edits one formula file (gravity doubled), and runs again in a fresh
process: the torque at the set point must follow the edit.  Source of the expected values:
u(q_ref) = g(q_ref) = ((m1 + m2) l1 + m2 l2) g cos(0.4) = 19.878 N m for the joint 1 torque.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import lasalle

SCRIPT = (
    "import lasalle as L; "
    "tr = L.simulate(L.TwoLinkArm(), L.PassivityArm(), [[0.4, 0.0, 0.0, 0.0]], 0.1); "
    "print(tr.u[0, -1, 0])"
)


def _run(pkg_root: Path) -> float:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(pkg_root)
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True,
                         cwd=pkg_root)
    return float(out.stdout.strip().splitlines()[-1])


def test_edited_formula_is_recompiled(tmp_path):
    src = Path(lasalle.__file__).resolve().parent
    pkg = tmp_path / "lasalle"
    shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    before = _run(tmp_path)
    assert abs(before - 19.8783) < 1e-3
    two_link = pkg / "plants" / "two_link.py"
    text = two_link.read_text()
    edited = text.replace("    return g1, g2\n", "    return 2.0 * g1, 2.0 * g2\n", 1)
    assert edited != text
    two_link.write_text(edited)
    after = _run(tmp_path)
    assert abs(after - 2 * 19.8783) < 2e-3, "stale machine code: the edit of gravity_entries was not compiled"
