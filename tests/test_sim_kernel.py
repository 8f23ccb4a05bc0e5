"""The generated glue agrees with the declarations it serves (lasalle.sim.glue).

The glue's functions unpack rows of literal lengths (``SHAPE`` of the generated module, also
passed to the kernels); a mismatch with a plant's or controller's parameter vector would read
past a row.  Source of truth: the declarations' own ``params()``, ``n_states`` and ``n_inputs``.
"""

from __future__ import annotations

import re

import pytest

import lasalle as L
from lasalle.sim.glue import glue_for

PAIRS = [(L.TwoLinkArm, L.PassivityArm), (L.ScalarArm, L.BacksteppingScalarArm), (L.RigidBody, L.PassivityAttitude),
         (L.TwoLinkArm, L.ZeroInput), (L.ScalarArm, L.ZeroInput), (L.RigidBody, L.ZeroInput)]


@pytest.mark.parametrize("pair", PAIRS, ids=lambda p: f"{p[0].__name__}-{p[1].__name__}")
def test_entry_literals_match_the_objects(pair):
    plant_cls, ctrl_cls = pair
    plant, ctrl = plant_cls(), ctrl_cls()
    g = glue_for(plant_cls, ctrl_cls)
    expected = (plant.n_states, plant.n_inputs, plant.params().shape[0], max(1, ctrl.params().shape[0]))
    assert (g.n, g.m, g.NP, g.NC) == expected
    literals = re.search(r"^SHAPE = \((\d+), (\d+), (\d+), (\d+)\)$", g.path.read_text(), re.MULTILINE)
    assert literals is not None
    assert tuple(int(v) for v in literals.groups()) == expected
    # one generated module per pair, named for the pair, no system named anywhere else
    assert plant_cls.__name__ in g.path.name and ctrl_cls.__name__ in g.path.name


def test_supply_claims_follow_the_declarations():
    """A passivity monitor needs a declared supply rate: the backstepping law declares none."""
    assert glue_for(L.TwoLinkArm, L.PassivityArm).has_supply
    assert not glue_for(L.ScalarArm, L.BacksteppingScalarArm).has_supply
    assert glue_for(L.ScalarArm, L.ZeroInput).has_supply  # the plant's energy supply xi dq


def test_one_compiled_signature_for_every_batch_size_and_solver():
    """B = 1 once gave read-only parameter views (another Numba type) and a second 7-s compile;
    every batch size and solver must share one signature of the system-independent kernel
    (monitoring adds one)."""
    import subprocess
    import sys

    script = (
        "import numpy as np, lasalle as L; from lasalle.sim import _kernel\n"
        "p, c = L.ScalarArm(), L.BacksteppingScalarArm()\n"
        "L.simulate(p, c, [[1.0, 0.0, 0.0]], 1.0)\n"
        "L.simulate(p, c, np.zeros((40, 3)) + 0.5, 1.0, t_eval=[0.0, 0.5, 1.0])\n"
        "L.simulate(p, c, [[1.0, 0.0, 0.0]], 1.0, solver=L.Euler(dt=0.01), sample_period=0.1)\n"
        "L.simulate(p, c, np.zeros((3, 3)), 1.0, solver=L.RK4(dt=0.1))\n"
        "print(len(_kernel.run_range.signatures))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "1"
