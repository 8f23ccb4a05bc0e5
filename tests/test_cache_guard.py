"""Editing a formula must never leave stale compiled code behind.

Numba checks a cached function against its own source file only; the generated glue's entry
point inlines formulas of other files.  Its file name therefore holds a key of every source it
is made from (lasalle.sim.glue).  Two edits are checked, each between two fresh processes that
share one cache folder:

* lasalle's own formula (on a private copy of the package): gravity doubled; the torque at the
  set point, u(q_ref) = g(q_ref) = ((m1 + m2) l1 + m2 l2) g cos(0.4) = 19.878 N m for joint 1,
  must follow the edit;
* a user's system file: the pendulum's law u = m g l sin(theta) - kp (theta - theta_ref) - ...,
  at theta = theta_ref = 0.3 and rest, u = m g l sin(0.3) = 1.4496 N m; edited to 2 m g l sin.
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

PENDULUM = '''
import numpy as np
from lasalle import Controller, Input, Param, Plant, State

GAIN = 1.0

class Pendulum(Plant):
    states = (State("theta", "rad", range=(-np.pi, np.pi)), State("dtheta", "rad/s", range=(-10.0, 10.0)))
    inputs = (Input("u", "N m"),)
    m = Param(1.0, "kg", gt=0)
    l = Param(0.5, "m", gt=0)
    g = Param(9.81, "m/s^2", ge=0)

    @staticmethod
    def f(p, x, u):
        theta, dtheta = x
        return dtheta, (u[0] - p.m * p.g * p.l * np.sin(theta)) / (p.m * p.l * p.l)

class PendulumLaw(Controller):
    plant = Pendulum
    name = "pendulum"
    kp = Param(5.0, "N m/rad", gt=0)
    kd = Param(1.0, "N m", gt=0)
    theta_ref = Param(0.3, "rad", set_point="theta")

    @staticmethod
    def control(p, c, x):
        theta, dtheta = x
        return (GAIN * p.m * p.g * p.l * np.sin(theta) - c.kp * (theta - c.theta_ref) - c.kd * np.tanh(dtheta),)

    @staticmethod
    def storage(p, c, x):
        theta, dtheta = x
        return 0.5 * p.m * p.l * p.l * dtheta * dtheta + 0.5 * c.kp * (theta - c.theta_ref) ** 2
'''

USER_SCRIPT = (
    "import sys, lasalle as L; from lasalle.declare.registry import discover; "
    "s = discover([sys.argv[1]])['pendulum']; "
    "tr = L.simulate(s.plant(), s.controller(), [[0.3, 0.0]], 0.01, solver=L.RK4(dt=0.01)); "
    "print(tr.u[0, 0, 0])"
)


def _env(cache: Path, pythonpath: Path | None = None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["LASALLE_CACHE_DIR"] = str(cache)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    return env


def _run(args: list[str], env: dict[str, str], cwd: Path) -> float:
    out = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, check=True, cwd=cwd)
    return float(out.stdout.strip().splitlines()[-1])


def test_edited_lasalle_formula_is_recompiled(tmp_path):
    src = Path(lasalle.__file__).resolve().parent
    pkg = tmp_path / "lasalle"
    shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    env = _env(tmp_path / "cache", tmp_path)
    before = _run(["-c", SCRIPT], env, tmp_path)
    assert abs(before - 19.8783) < 1e-3
    two_link = pkg / "systems" / "two_link.py"
    text = two_link.read_text()
    edited = text.replace("    return g1, g2\n", "    return 2.0 * g1, 2.0 * g2\n", 1)
    assert edited != text
    two_link.write_text(edited)
    after = _run(["-c", SCRIPT], env, tmp_path)
    assert abs(after - 2 * 19.8783) < 2e-3, "stale machine code: the edit of gravity_entries was not compiled"


def test_edited_user_file_runs_its_new_code(tmp_path):
    """Also a module-level constant (GAIN) that the compiled law reads: Numba freezes globals at
    compile time, so the file's whole text is in the key."""
    user = tmp_path / "pendulum.py"
    user.write_text(PENDULUM)
    env = _env(tmp_path / "cache")
    mgl_sin = 1.0 * 9.81 * 0.5 * 0.29552020666133955  # m g l sin(0.3)
    before = _run(["-c", USER_SCRIPT, str(user)], env, tmp_path)
    assert abs(before - mgl_sin) < 1e-12
    again = _run(["-c", USER_SCRIPT, str(user)], env, tmp_path)  # from the cache: the same
    assert again == before
    user.write_text(PENDULUM.replace("GAIN = 1.0", "GAIN = 2.0"))
    after = _run(["-c", USER_SCRIPT, str(user)], env, tmp_path)
    assert abs(after - 2 * mgl_sin) < 1e-12, "stale machine code: the edited user file was not compiled"
