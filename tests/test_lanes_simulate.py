"""The lane path of ``simulate`` against the scalar path it must agree with (issue 12).

Oracle: ``simulate(..., lanes=False)``, the scalar reference path (one run at a time, the
formulas on NumPy/libm), on the same batch.  The lane path evaluates the same formulas with
:mod:`lasalle.vmath` (each function within a stated ulp bound of libm: tests/test_vmath.py), and
its stage pass fuses multiply-adds; every run still takes its own steps with the same error norm
and step-size control.  So:

* statuses agree run by run; step counts agree but for the rare run one of whose steps has an
  error norm within rounding of the accept threshold (or a last step within rounding of
  ``t_final``), which then takes one step more or fewer on one path: at most one, in at most a
  quarter of a batch (seen: 1 run of 12 on the flexible joint);
* states agree to a bound set by the integration, not by the last bit: per-evaluation rounding
  differences of a few ulps are propagated by the closed loop and controlled, like every
  other local error, by the step-size controller.  The bound used is ``TOL_FACTOR`` times the
  solver's own tolerance ``atol + rtol |x|`` (rtol 1e-6, atol 1e-9 here), a hundredth of the
  error either path has against the exact solution (tests/test_sim.py, DOP853 references);
* where the maths is the same operation on the same operands the paths are equal bit for bit:
  tests/test_lanes.py (the kernels on shared glue).

Bit-identity that must hold on the lane path itself: a run's result does not depend on the
runs that shared its lanes (the same run alone, ``B = 1`` on the lane path, gives the same bits).
"""

from __future__ import annotations

import re
import zlib

import numpy as np
import pytest
from llvmlite import binding as llvm

import lasalle as L
from lasalle import Controller, Input, Param, Plant, State, vmath
from lasalle.errors import ParameterError
from lasalle.sim.glue import glue_for

from _systems import every_system

RTOL, ATOL = 1e-6, 1e-9
#: Bound on |x_lanes - x_scalar| in units of the solver tolerance atol + rtol |x| (see above).
TOL_FACTOR = 10.0


def _states(plant, B: int, seed: int, scale: float = 0.8) -> np.ndarray:
    """``B`` initial states drawn uniformly in ``scale`` times each state's declared range
    (``[-1, 1]`` where none is declared)."""
    rng = np.random.default_rng(seed)
    lo = np.array([(s.range or (-1.0, 1.0))[0] for s in type(plant).states])
    hi = np.array([(s.range or (-1.0, 1.0))[1] for s in type(plant).states])
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * scale
    return mid + half * rng.uniform(-1.0, 1.0, (B, len(lo)))


def _both(plant, ctrl, x0, t_final, **kw):
    solver = kw.pop("solver", L.Dopri5(rtol=RTOL, atol=ATOL))
    return (L.simulate(plant, ctrl, x0, t_final, solver=solver, lanes=True, **kw),
            L.simulate(plant, ctrl, x0, t_final, solver=solver, lanes=False, **kw))


def _assert_steps(a, b) -> None:
    """Step counts equal but for at most a quarter of the runs, by at most one (see above)."""
    for field in ("n_steps", "n_rejected"):
        d = np.abs(getattr(a, field) - getattr(b, field))
        assert d.max() <= 1 and np.mean(d > 0) <= 0.25, (field, getattr(a, field), getattr(b, field))


def _assert_close(a: np.ndarray, b: np.ndarray, what: str) -> None:
    tol = TOL_FACTOR * (ATOL + RTOL * np.abs(b))
    bad = ~(np.abs(a - b) <= tol) & ~(np.isnan(a) & np.isnan(b))
    assert not bad.any(), f"{what}: {bad.sum()} entries differ beyond the bound; worst {np.nanmax(np.abs(a - b)):.3g}"


@pytest.mark.parametrize(("name", "plant", "ctrl"), every_system(), ids=[s[0] for s in every_system()])
def test_lane_path_agrees_with_scalar_path(name, plant, ctrl):
    """Every declared system (the built-ins in every law and kinematics, the flexible-joint
    example, the pendulum of docs/systems.md): a random batch on both paths."""
    x0 = _states(plant, 12, seed=zlib.crc32(name.encode()) % 1000)
    lanes, scalar = _both(plant, ctrl, x0, 4.0, t_eval=np.linspace(0.0, 4.0, 41))
    np.testing.assert_array_equal(lanes.status, scalar.status)
    _assert_steps(lanes, scalar)
    _assert_close(lanes.x, scalar.x, f"{name} x")
    # u and V are the formulas at those states: the same bound, scaled by their own size
    _assert_close(lanes.V, scalar.V, f"{name} V")
    assert np.nanmax(np.abs(lanes.u - scalar.u)) <= 1e-4 * (1.0 + np.nanmax(np.abs(scalar.u)))


def test_fixed_step_sampled_and_monitored_runs_agree():
    """RK4 and Euler (fixed step), a zero-order hold, and the passivity monitor on the lane path."""
    arm, ctrl = L.TwoLinkArm(D=0.1), L.PassivityArm()
    x0 = _states(arm, 9, seed=3)
    for solver in (L.RK4(dt=1e-3), L.Euler(dt=1e-4)):
        lanes, scalar = _both(arm, ctrl, x0, 1.0, solver=solver)
        np.testing.assert_array_equal(lanes.n_steps, scalar.n_steps)  # fixed steps: no threshold
        _assert_close(lanes.x, scalar.x, f"{solver} x")
    lanes, scalar = _both(arm, ctrl, x0, 2.0, sample_period=0.01, monitor=True)
    np.testing.assert_array_equal(lanes.status, scalar.status)
    _assert_close(lanes.x, scalar.x, "sampled x")
    np.testing.assert_array_equal(lanes.monitor.V_rises, scalar.monitor.V_rises)
    assert np.all(lanes.monitor.passivity_margin >= 0) and np.all(scalar.monitor.passivity_margin >= 0)
    np.testing.assert_allclose(lanes.monitor.passivity_margin, scalar.monitor.passivity_margin, rtol=1e-6, atol=1e-9)


# --- runs that diverge, hit the step-size floor, and end at very different times -------------------
class Blowup(Plant):
    """``x' = a x^2 + c / x + u``: from ``x0 > 0`` with ``a = 1`` and ``c = 0`` the solution
    ``x0 / (1 - x0 t)`` leaves every bound as ``t -> 1 / x0`` (DIVERGED); with ``a = 0`` and
    ``c = -1``, ``x^2 = x0^2 - 2 t`` reaches 0 with an infinite slope at ``t = x0^2 / 2``
    (the step-size floor); with ``a = -1``, ``c = 0`` it decays."""

    states = (State("x", "-", range=(0.1, 3.0)),)
    inputs = (Input("u", "-"),)
    a = Param(1.0, "-")
    c = Param(0.0, "-")

    @staticmethod
    def f(p, x, u):
        return (p.a * x[0] * x[0] + p.c / x[0] + u[0],)


class BlowupOpen(Controller):
    """No feedback (``u = 0``); V = x^2 / 2."""

    plant = Blowup
    k = Param(0.0, "1/s", ge=0)

    @staticmethod
    def control(p, c, x):
        return (-c.k * x[0],)

    @staticmethod
    def storage(p, c, x):
        return 0.5 * x[0] * x[0]


def _mixed_batch():
    """Runs of three fates interleaved, so that lanes finish at very different times."""
    plants, x0 = [], []
    for i in range(15):
        fate = i % 3
        plants.append(Blowup(a=(1.0, 0.0, -1.0)[fate], c=(0.0, -1.0, 0.0)[fate]))
        x0.append([0.5 + 0.1 * i])
    return plants, np.array(x0)


def test_diverging_step_floor_and_decaying_runs_agree():
    plants, x0 = _mixed_batch()
    lanes, scalar = _both(plants, BlowupOpen(), x0, 5.0, t_eval=np.linspace(0.0, 5.0, 21), divergence_bound=1e6)
    fates = np.arange(15) % 3
    assert np.all(lanes.status[fates == 0] == L.Status.DIVERGED)
    assert np.all(lanes.status[fates == 1] == L.Status.STEP_SIZE_TOO_SMALL)
    assert np.all(lanes.status[fates == 2] == L.Status.OK)
    np.testing.assert_array_equal(lanes.status, scalar.status)
    # where they end: blow-up at 1 / x0 (x reaches 1e6 about 1e-6 / x0^2 earlier), the floor at x0^2 / 2
    np.testing.assert_allclose(lanes.t_end[fates == 0], 1.0 / x0[fates == 0, 0], rtol=1e-5)
    np.testing.assert_allclose(lanes.t_end[fates == 1], x0[fates == 1, 0] ** 2 / 2, rtol=1e-4)
    np.testing.assert_allclose(lanes.t_end, scalar.t_end, rtol=1e-9)
    _assert_close(lanes.x, scalar.x, "mixed x")


def test_mrp_shadow_switching_agrees():
    """Large rotations under MRP kinematics: runs cross |s| = 1 and switch to the shadow set."""
    body = L.RigidBody(kinematics=L.MRP())
    ctrl = L.PassivityAttitude()
    rng = np.random.default_rng(7)
    axis = rng.normal(size=(10, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    # rotations of 110-170 degrees (|s| = tan(angle / 4)) spinning on at 2-4 rad/s about their
    # own axis: they pass 180 degrees, where |s| = 1 and the set switches (s -> -s / |s|^2)
    angle = rng.uniform(110.0, 170.0, (10, 1)) * np.pi / 180
    x0 = np.hstack([np.tan(angle / 4) * axis, rng.uniform(2.0, 4.0, (10, 1)) * axis])
    lanes, scalar = _both(body, ctrl, x0, 15.0, t_eval=np.linspace(0.0, 15.0, 301))
    s = lanes.x[:, :, :3]
    assert np.all(np.linalg.norm(s, axis=2) <= 1.0 + 1e-9), "MRP must stay in the unit ball (shadow switching)"
    switched = np.any(np.sum(s[:, 1:] * s[:, :-1], axis=2) < 0, axis=1)  # s flips across the switch
    assert switched.sum() >= 5, f"the batch must include runs that switch; {switched.sum()} of 10 do"
    np.testing.assert_array_equal(lanes.status, scalar.status)
    _assert_close(lanes.x, scalar.x, "MRP x")


def test_run_does_not_depend_on_its_neighbours():
    """Each run of a lane batch equals, bit for bit, the same run alone on the lane path."""
    plants, x0 = _mixed_batch()
    te = np.linspace(0.0, 5.0, 21)
    batch = L.simulate(plants, BlowupOpen(), x0, 5.0, t_eval=te, lanes=True)
    for i in (0, 1, 2, 7, 14):
        alone = L.simulate(plants[i], BlowupOpen(), x0[i:i + 1], 5.0, t_eval=te, lanes=True)
        for field in ("x", "u", "V", "status", "t_end", "n_steps", "n_rejected"):
            np.testing.assert_array_equal(getattr(alone, field)[0], getattr(batch, field)[i], err_msg=field)
    arm, ctrl = L.TwoLinkArm(), L.PassivityArm()
    x0 = _states(arm, 11, seed=5)
    batch = L.simulate(arm, ctrl, x0, 3.0, lanes=True)
    reordered = L.simulate(arm, ctrl, x0[::-1], 3.0, lanes=True)
    np.testing.assert_array_equal(batch.x, reordered.x[::-1])


def test_default_path_and_argument():
    """The default takes the lane path for batches of at least 2 W runs; ``lanes`` is checked."""
    arm, ctrl = L.TwoLinkArm(), L.PassivityArm()
    W = glue_for(type(arm), type(ctrl)).lanes
    assert W == vmath.lanes()
    x0 = _states(arm, 2 * W, seed=1)
    te = np.linspace(0.0, 1.0, 11)
    auto = L.simulate(arm, ctrl, x0, 1.0, t_eval=te)
    forced = L.simulate(arm, ctrl, x0, 1.0, t_eval=te, lanes=W >= 2)
    np.testing.assert_array_equal(auto.x, forced.x)
    one = L.simulate(arm, ctrl, x0[:1], 1.0, t_eval=te)
    np.testing.assert_array_equal(one.x, L.simulate(arm, ctrl, x0[:1], 1.0, t_eval=te, lanes=False).x)
    for bad in ("yes", 1, 4):
        with pytest.raises(ParameterError, match="lanes must be True, False or None"):
            L.simulate(arm, ctrl, x0, 1.0, lanes=bad)


def test_generated_stage_loop_is_vectorised():
    """The lane stage pass of a declared system's generated glue holds packed-double FMAs and
    multiplies on 256- or 512-bit registers (a refactor that scalarises the stage loop fails here), and
    the lane kernel on that freshly compiled family gives simulate's lane result."""
    features = llvm.get_host_cpu_features()
    if not (features.get("avx2", False) and features.get("fma", False)):
        pytest.skip("the host has no AVX2 + FMA: nothing to check at W = 4")
    from lasalle.sim import _lanes
    from lasalle.sim.glue import LANE_ROLES, compile_family

    arm, ctrl = L.TwoLinkArm(), L.PassivityArm()
    glue = glue_for(type(arm), type(ctrl))
    # the family compiled afresh (Numba hides the assembly of code loaded from its cache)
    compiled, addresses = compile_family(glue.module.LANE, LANE_ROLES, cache=False)
    x0 = _states(arm, 8, seed=2)
    tr = L.simulate(arm, ctrl, x0, 0.5, lanes=True)
    method, settings, outputs = _entry_arguments(tr, x0)
    _lanes.run_lanes(addresses, glue.n, glue.m, glue.NP, glue.NC, (0,) * glue.lanes, 0, 8,
                     np.repeat(arm.params()[None], 8, 0), np.repeat(ctrl.params()[None], 8, 0), x0, tr.t, 0.5,
                     method, settings, outputs, None)
    np.testing.assert_array_equal(outputs[0], tr.x)
    asm = compiled[LANE_ROLES.index("stage")]._library.get_asm_str()
    # 256-bit (AVX2, W = 4) or 512-bit (AVX-512, W = 8: LLVM uses zmm and no ymm on znver4)
    packed_fma = len(re.findall(r"\bvfn?m(?:add|sub)\d+pd\s+[^\n]*%[yz]mm", asm))
    packed_mul = len(re.findall(r"\bvmulpd\s+[^\n]*%[yz]mm", asm))
    assert packed_fma > 50 and packed_mul > 20, (packed_fma, packed_mul)


def _entry_arguments(tr, x0):
    """The ``method, settings, outputs`` a generated entry point takes, for ``tr``'s default
    Dopri5 run (as lasalle.sim.simulate builds them)."""
    from lasalle.sim.tableaus import DOPRI5

    tab = DOPRI5
    method = tuple(np.array(a, dtype=np.float64, order="C") for a in (tab.c, tab.A, tab.b, tab.b_err, tab.dense))
    solver = tr.solver
    settings = (True, True, tab.error_order, 0.0, solver.rtol, solver.atol, 0.0, np.inf, solver.max_steps, 0.0, 1e6)
    B, T, n = tr.x.shape
    outputs = (np.full((B, T, n), np.nan), np.full((B, T, tr.u.shape[2]), np.nan), np.full((B, T), np.nan),
               np.zeros(B, dtype=np.int64), np.zeros(B), np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.int64),
               np.zeros(1, dtype=np.int64))
    return method, settings, outputs
