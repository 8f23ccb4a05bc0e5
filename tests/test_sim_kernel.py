"""The compiled entry points agree with the Python objects they serve.

The entry points of lasalle.sim._kernel pass tuple lengths as literals (Numba needs them at
compile time); a mismatch with a plant's or controller's parameter vector would read past a
row.  Source of truth: the dataclasses' own ``params()``, ``n_states`` and ``n_inputs``.
"""

from __future__ import annotations

import inspect
import re

import pytest

from lasalle.sim import _kernel as K
from lasalle.sim.simulate import _SYSTEMS


@pytest.mark.parametrize("pair", sorted(_SYSTEMS, key=lambda p: _SYSTEMS[p]), ids=lambda p: f"{p[0].__name__}-{p[1].__name__}")
def test_entry_literals_match_the_objects(pair):
    ctrl_cls, plant_cls = pair
    code = _SYSTEMS[pair]
    plant, ctrl = plant_cls(), ctrl_cls()
    expected = (plant.n_states, plant.n_inputs, plant.params().shape[0], ctrl.params().shape[0])
    assert K.ENTRY_SHAPES[code] == expected
    src = inspect.getsource(K.ENTRY_POINTS[code].py_func)
    literals = re.search(r"(\d+), (\d+), (\d+), (\d+), lo, hi", src)
    assert literals is not None, src
    assert tuple(int(v) for v in literals.groups()) == expected


def test_every_entry_point_is_reachable():
    assert set(K.ENTRY_POINTS) == set(_SYSTEMS.values()) == set(K.ENTRY_SHAPES)


def test_one_compiled_signature_for_every_batch_size_and_solver():
    """B = 1 once gave read-only parameter views (another Numba type) and a second 7-s compile;
    every batch size and solver must share one machine-code signature (monitoring adds one)."""
    import subprocess
    import sys

    script = (
        "import numpy as np, lasalle as L; from lasalle.sim import _kernel as K\n"
        "p, c = L.ScalarArm(), L.BacksteppingScalarArm()\n"
        "L.simulate(p, c, [[1.0, 0.0, 0.0]], 1.0)\n"
        "L.simulate(p, c, np.zeros((40, 3)) + 0.5, 1.0, t_eval=[0.0, 0.5, 1.0])\n"
        "L.simulate(p, c, [[1.0, 0.0, 0.0]], 1.0, solver=L.Euler(dt=0.01), sample_period=0.1)\n"
        "L.simulate(p, c, np.zeros((3, 3)), 1.0, solver=L.RK4(dt=0.1))\n"
        "print(len(K.run_scalar_arm.signatures))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "1"
