"""The lane-parallel kernel (``lasalle.sim._lanes``) against the scalar kernel it must equal.

Oracle: :func:`lasalle.sim._kernel.run_range`, the scalar reference path, run on the same
glue functions.  :func:`lasalle.sim._lanes.run_lanes` with the exact passes
(``closed_loop(..., exact=True)``: the stage and output passes without fused multiply-adds)
must equal it bit for bit in every output, status and step count: the per-lane algorithm is
``integrate_one``'s, and every floating-point operation is the same operation on the same
operands.  With the fused passes (``contract``) it rounds differently where LLVM fuses
``a * b + c``; its difference from the scalar path is bounded below, with the reason.

The systems are written here with the glue signatures of issue 10 (``control(pp, pc, x)``,
``plant(pp, x, u)``, ``storage``, ``event``, ``switch``, ``supply``), independent of the
system declarations and their generated glue; their transcendentals are :mod:`lasalle.vmath`'s
(libm calls would not vectorise):

* the two-link arm under the passivity law (the formulas of ``plants/two_link.py`` and
  ``controllers/passivity.py``), with a supply rate for the monitor;
* a rigid body in MRP with shadow switching (``1 - |s|^2`` as the event, ``s -> -s/|s|^2``
  as the switch) under the derived passivity law;
* a scalar system ``x' = a x^2 + c / x - k x`` whose runs, by their parameters, decay
  (``a = -1``), blow up at ``t = 1 / x0`` (``a = 1``: DIVERGED) or reach an infinite slope at
  ``t = x0^2 / 2`` (``c = -1``: the step-size floor).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from llvmlite import binding as llvm
from numba import njit

from lasalle import vmath
from lasalle.sim import _kernel
from lasalle.sim.glue import LANE_ROLES, closed_loop
from lasalle.sim.tableaus import DOPRI5, RK4

glue = njit(error_model="numpy", nogil=True, inline="always")

# --- vectorisable maths: the glue's transcendentals must not be libm calls --------------------
vsin, vcos, vtanh = vmath.sin, vmath.cos, vmath.tanh


# --- two-link arm under PassivityArm (plants/two_link.py, controllers/passivity.py) ----------
M1, M2, L1, L2, G, D11, D12, D21, D22 = range(9)
KP11, KP12, KP21, KP22, K1, QR1, QR2 = range(7)
ARM = np.array([2.5, 1.5, 0.4, 0.4, 9.81, 0.1, 0.0, 0.0, 0.1])
ARM_GAINS = np.array([10.0, 0.0, 0.0, 10.0, 1.0, 0.4, 0.0])


@glue
def _gravity(pp, q1, q2):
    g2 = pp[M2] * pp[G] * pp[L2] * vcos(q1 + q2)
    return (pp[M1] + pp[M2]) * pp[G] * pp[L1] * vcos(q1) + g2, g2


@glue
def arm_control(pp, pc, x):
    g1, g2 = _gravity(pp, x[0], x[1])
    e1 = x[0] - pc[QR1]
    e2 = x[1] - pc[QR2]
    return (g1 - (pc[KP11] * e1 + pc[KP12] * e2) - pc[K1] * vtanh(x[2]),
            g2 - (pc[KP21] * e1 + pc[KP22] * e2) - pc[K1] * vtanh(x[3]))


@glue
def arm_plant(pp, x, u):
    q1, q2, dq1, dq2 = x
    c2 = vcos(q2)
    m22 = pp[M2] * pp[L2] * pp[L2]
    m12 = m22 + pp[M2] * pp[L1] * pp[L2] * c2
    m11 = (pp[M1] + pp[M2]) * pp[L1] * pp[L1] + m22 + 2.0 * pp[M2] * pp[L1] * pp[L2] * c2
    h = pp[M2] * pp[L1] * pp[L2] * vsin(q2)
    c11, c12, c21, c22 = -h * dq2, -h * (dq1 + dq2), h * dq1, 0.0 * h
    g1, g2 = _gravity(pp, q1, q2)
    r1 = u[0] - (c11 * dq1 + c12 * dq2) - (pp[D11] * dq1 + pp[D12] * dq2) - g1
    r2 = u[1] - (c21 * dq1 + c22 * dq2) - (pp[D21] * dq1 + pp[D22] * dq2) - g2
    det = m11 * m22 - m12 * m12
    return (dq1, dq2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)


@glue
def arm_storage(pp, pc, x):
    q1, q2, dq1, dq2 = x
    c2 = np.cos(q2)  # scalar code only: libm is fine here
    m22 = pp[M2] * pp[L2] * pp[L2]
    m12 = m22 + pp[M2] * pp[L1] * pp[L2] * c2
    m11 = (pp[M1] + pp[M2]) * pp[L1] * pp[L1] + m22 + 2.0 * pp[M2] * pp[L1] * pp[L2] * c2
    e1 = q1 - pc[QR1]
    e2 = q2 - pc[QR2]
    kin = 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)
    return kin + 0.5 * (pc[KP11] * e1 * e1 + (pc[KP12] + pc[KP21]) * e1 * e2 + pc[KP22] * e2 * e2)


@glue
def arm_supply(pp, pc, x, u):
    g1, g2 = _gravity(pp, x[0], x[1])
    e1 = x[0] - pc[QR1]
    e2 = x[1] - pc[QR2]
    return (u[0] - g1 + pc[KP11] * e1 + pc[KP12] * e2) * x[2] + (u[1] - g2 + pc[KP21] * e1 + pc[KP22] * e2) * x[3]


@glue
def no_event(pp, x):
    return 1.0


@glue
def no_switch(pp, x):
    return None


# --- rigid body, MRP with shadow switching, under PassivityAttitude (derived law) -------------
J0, JINV0, KIN, SHADOW = 0, 9, 18, 19
AK1, AK2, ALAW = range(3)
MRP_CODE = 2.0
_J = np.array([[20.85, 1.2, 0.9], [1.2, 17.85, 1.4], [0.9, 1.4, 15.85]])
BODY = np.concatenate([_J.ravel(), np.linalg.inv(_J).ravel(), [MRP_CODE, 1.0]])
BODY_GAINS = np.array([2.0, 20.0, 0.0])


@glue
def _coefficients(code, s2):
    """``(alpha, beta, gamma)`` of ``H(rho)``: the report's set, Gibbs, MRP (kinematics/attitude.py)."""
    if code == 0:
        return 1.0 + 0.0 * s2, 1.0, 1.0
    if code == 1:
        return 0.5 + 0.0 * s2, 0.5, 0.5
    return 0.25 * (1.0 - s2), 0.5, 0.5


@glue
def body_plant(pp, x, u):
    r1, r2, r3, w1, w2, w3 = x
    a, b, c = _coefficients(int(pp[KIN]), r1 * r1 + r2 * r2 + r3 * r3)
    rw = r1 * w1 + r2 * w2 + r3 * w3
    h1 = pp[J0 + 0] * w1 + pp[J0 + 1] * w2 + pp[J0 + 2] * w3
    h2 = pp[J0 + 3] * w1 + pp[J0 + 4] * w2 + pp[J0 + 5] * w3
    h3 = pp[J0 + 6] * w1 + pp[J0 + 7] * w2 + pp[J0 + 8] * w3
    t1 = u[0] - (w2 * h3 - w3 * h2)
    t2 = u[1] - (w3 * h1 - w1 * h3)
    t3 = u[2] - (w1 * h2 - w2 * h1)
    return (a * w1 + b * (r2 * w3 - r3 * w2) + c * r1 * rw,
            a * w2 + b * (r3 * w1 - r1 * w3) + c * r2 * rw,
            a * w3 + b * (r1 * w2 - r2 * w1) + c * r3 * rw,
            pp[JINV0 + 0] * t1 + pp[JINV0 + 1] * t2 + pp[JINV0 + 2] * t3,
            pp[JINV0 + 3] * t1 + pp[JINV0 + 4] * t2 + pp[JINV0 + 5] * t3,
            pp[JINV0 + 6] * t1 + pp[JINV0 + 7] * t2 + pp[JINV0 + 8] * t3)


@glue
def _h_transpose_grad(pp, pc, r1, r2, r3):
    """``H(rho)^T grad W`` with ``W = k1 ln(1 + |rho|^2)``."""
    s2 = r1 * r1 + r2 * r2 + r3 * r3
    gw = 2.0 * pc[AK1] / (1.0 + s2)
    v1, v2, v3 = gw * r1, gw * r2, gw * r3
    a, b, c = _coefficients(int(pp[KIN]), s2)
    rv = r1 * v1 + r2 * v2 + r3 * v3
    return (a * v1 - b * (r2 * v3 - r3 * v2) + c * r1 * rv,
            a * v2 - b * (r3 * v1 - r1 * v3) + c * r2 * rv,
            a * v3 - b * (r1 * v2 - r2 * v1) + c * r3 * rv)


@glue
def body_control(pp, pc, x):
    f1, f2, f3 = _h_transpose_grad(pp, pc, x[0], x[1], x[2])
    k2 = pc[AK2]
    return (-k2 * vtanh(x[3]) - f1, -k2 * vtanh(x[4]) - f2, -k2 * vtanh(x[5]) - f3)


@glue
def body_storage(pp, pc, x):
    w1, w2, w3 = x[3], x[4], x[5]
    h1 = pp[J0 + 0] * w1 + pp[J0 + 1] * w2 + pp[J0 + 2] * w3
    h2 = pp[J0 + 3] * w1 + pp[J0 + 4] * w2 + pp[J0 + 5] * w3
    h3 = pp[J0 + 6] * w1 + pp[J0 + 7] * w2 + pp[J0 + 8] * w3
    return 0.5 * (w1 * h1 + w2 * h2 + w3 * h3) + pc[AK1] * np.log1p(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])


@glue
def body_supply(pp, pc, x, u):
    h1, h2, h3 = _h_transpose_grad(pp, pc, x[0], x[1], x[2])
    return x[3] * (u[0] + h1) + x[4] * (u[1] + h2) + x[5] * (u[2] + h3)


@glue
def body_event(pp, x):
    if pp[SHADOW] == 1.0:
        return 1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    return 1.0


@glue
def body_switch(pp, x):
    s2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
    x[0] = -x[0] / s2
    x[1] = -x[1] / s2
    x[2] = -x[2] / s2


# --- scalar x' = a x^2 + c / x - k x: decays, diverges or reaches the step-size floor ---------
@glue
def sc_control(pp, pc, x):
    return (-pc[0] * x[0],)


@glue
def sc_plant(pp, x, u):
    return (pp[0] * x[0] * x[0] + pp[1] / x[0] + u[0],)


@glue
def sc_storage(pp, pc, x):
    return 0.5 * x[0] * x[0]


@glue
def sc_supply(pp, pc, x, u):
    return u[0] * x[0]


# --- entry points: the scalar reference path and the two lane paths, W = 4 --------------------
W = 4


def entries(shape, **functions):
    """``(scalar, fused lanes, exact lanes, the fused path's compiled functions)`` of a system."""
    scalar, fused, compiled = closed_loop(functions, shape, W)
    _, exact, _ = closed_loop(functions, shape, W, exact=True)
    return scalar, fused, exact, compiled


scalar_arm, fast_arm, exact_arm, arm_compiled = entries(
    (4, 2, 9, 7), control=arm_control, plant=arm_plant, storage=arm_storage, event=no_event, switch=no_switch,
    supply=arm_supply)
scalar_body, _, exact_body, _ = entries(
    (6, 3, 20, 3), control=body_control, plant=body_plant, storage=body_storage, event=body_event,
    switch=body_switch, supply=body_supply)
scalar_sc, _, exact_sc, _ = entries(
    (1, 1, 2, 1), control=sc_control, plant=sc_plant, storage=sc_storage, event=no_event, switch=no_switch,
    supply=sc_supply)


# --- running a batch -------------------------------------------------------------------------
def method_settings(tableau=DOPRI5, *, dt=0.0, rtol=1e-6, atol=1e-9, first_step=0.0, max_step=np.inf,
                    max_steps=1_000_000, Ts=0.0, bound=1e6):
    """``method`` and ``settings`` as ``simulate._run`` builds them."""
    s = tableau.stages
    e = tableau.b_err if tableau.b_err is not None else np.zeros(s + 1)
    dense = tableau.dense if tableau.dense is not None else np.zeros((s + 1, 1))
    method = tuple(np.array(a, dtype=np.float64, order="C") for a in (tableau.c, tableau.A, tableau.b, e, dense))
    adaptive = tableau.adaptive
    settings = (adaptive, tableau.dense is not None, tableau.error_order, 0.0 if adaptive else dt,
                rtol if adaptive else 0.0, atol if adaptive else 0.0, first_step if adaptive else 0.0,
                max_step if adaptive else np.inf, max_steps if adaptive else np.iinfo(np.int64).max, Ts, bound)
    return method, settings


def run(entry, PP, PC, X0, te, tf, method, settings, monitor=False, lo=0, hi=None):
    """Every output of ``entry`` over runs ``lo .. hi`` of the batch, as a dict of arrays."""
    B, n = X0.shape
    m = {4: 2, 6: 3, 1: 1}[n]
    T = te.shape[0]
    out = {"x": np.full((B, T, n), np.nan), "u": np.full((B, T, m), np.nan), "V": np.full((B, T), np.nan),
           "status": np.full(B, -1, dtype=np.int64), "t_end": np.full(B, np.nan),
           "n_steps": np.full(B, -1, dtype=np.int64), "n_rejected": np.full(B, -1, dtype=np.int64)}
    outputs = (out["x"], out["u"], out["V"], out["status"], out["t_end"], out["n_steps"], out["n_rejected"])
    monitored = None
    if monitor:
        out["S"] = np.full((B, T), np.nan)
        out["mon"] = np.full((B, 5), np.nan)
        monitored = (out["S"], out["mon"])
    entry(lo, B if hi is None else hi, PP, PC, X0, te, tf, method, settings, outputs, monitored)
    return out


def assert_bit_identical(a, b):
    for key in a:
        np.testing.assert_array_equal(a[key].view(np.uint8) if a[key].dtype == np.float64 else a[key],
                                      b[key].view(np.uint8) if b[key].dtype == np.float64 else b[key],
                                      err_msg=key)


def arm_batch(B, seed, spread_gains=False):
    rng = np.random.default_rng(seed)
    X0 = np.zeros((B, 4))
    X0[:, :2] = rng.uniform(-np.pi, np.pi, (B, 2))
    X0[:, 2:] = rng.uniform(-1.0, 1.0, (B, 2))
    PP = np.repeat(ARM[None], B, axis=0)
    PC = np.repeat(ARM_GAINS[None], B, axis=0)
    if spread_gains:  # per-run plants and controllers
        PP[:, M2] *= rng.uniform(0.5, 2.0, B)
        PC[:, K1] = rng.uniform(0.1, 5.0, B)
        PC[:, KP11] = PC[:, KP22] = rng.uniform(1.0, 40.0, B)
    return PP, PC, X0


def body_batch(B, seed):
    """Tumbling bodies: large rates, so that most runs cross |s| = 1 and switch, some many times;
    some start outside the unit ball (switched before the first step)."""
    rng = np.random.default_rng(seed)
    X0 = np.zeros((B, 6))
    d = rng.normal(size=(B, 3))
    X0[:, :3] = d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0.0, 1.5, (B, 1))
    X0[:, 3:] = rng.normal(scale=1.5, size=(B, 3))
    PP = np.repeat(BODY[None], B, axis=0)
    PP[: B // 5, SHADOW] = 0.0  # some runs without shadow switching
    PC = np.repeat(BODY_GAINS[None], B, axis=0)
    PC[:, AK2] = rng.uniform(2.0, 40.0, B)
    return PP, PC, X0


def sc_batch(B, seed):
    """Kinds of run by parameters: decay, blow-up at t = 1/x0 (DIVERGED), infinite slope at
    t = x0^2/2 (STEP_SIZE_TOO_SMALL)."""
    rng = np.random.default_rng(seed)
    kind = rng.integers(0, 3, B)
    X0 = rng.uniform(0.3, 1.5, (B, 1))
    PP = np.zeros((B, 2))
    PP[kind == 0, 0] = -1.0
    PP[kind == 1, 0] = 1.0
    PP[kind == 2, 1] = -1.0
    PC = rng.uniform(0.0, 0.2, (B, 1))
    return PP, PC, X0


TE = np.linspace(0.0, 5.0, 26)


# --- lane path = scalar path -------------------------------------------------------------------
@pytest.mark.parametrize("monitor", [False, True], ids=["plain", "monitored"])
def test_two_link_equals_scalar(monitor):
    PP, PC, X0 = arm_batch(37, seed=1, spread_gains=True)
    method, settings = method_settings()
    ref = run(scalar_arm, PP, PC, X0, TE, 5.0, method, settings, monitor)
    got = run(exact_arm, PP, PC, X0, TE, 5.0, method, settings, monitor)
    assert_bit_identical(ref, got)
    assert np.all(ref["status"] == _kernel.OK)
    assert np.ptp(ref["n_steps"]) > 20  # runs of very different lengths shared lanes


@pytest.mark.parametrize("width", [1, 4, 8])
def test_two_link_final_states_only_equals_scalar(width):
    """Outputs only at t_final (the benchmark's workload): nearly every attempt is a common one,
    taken by the vector step logic (_lanes._try_steps, _common_steps), which must equal the
    scalar logic at every lane count a host may use (8 with AVX-512, 4 with AVX2, 1)."""
    PP, PC, X0 = arm_batch(53, seed=7, spread_gains=True)
    te = np.array([5.0])
    method, settings = method_settings()
    exact = exact_arm
    if width != W:
        _, exact, _ = closed_loop(dict(control=arm_control, plant=arm_plant, storage=arm_storage, event=no_event,
                                       switch=no_switch, supply=arm_supply), (4, 2, 9, 7), width, exact=True)
    ref = run(scalar_arm, PP, PC, X0, te, 5.0, method, settings)
    got = run(exact, PP, PC, X0, te, 5.0, method, settings)
    assert_bit_identical(ref, got)
    assert ref["n_rejected"].sum() > 50  # rejections went through the vector logic too


@pytest.mark.parametrize("monitor", [False, True], ids=["plain", "monitored"])
def test_two_link_sampled_rk4_equals_scalar(monitor):
    """Fixed-step RK4 under zero-order hold, Ts not a multiple of dt; and adaptive with hold."""
    PP, PC, X0 = arm_batch(11, seed=2)
    for tableau, kw in ((RK4, {"dt": 0.013}), (DOPRI5, {})):
        method, settings = method_settings(tableau, Ts=0.05, **kw)
        ref = run(scalar_arm, PP, PC, X0, TE, 5.0, method, settings, monitor)
        got = run(exact_arm, PP, PC, X0, TE, 5.0, method, settings, monitor)
        assert_bit_identical(ref, got)


def test_max_steps_and_first_step_equal_scalar():
    PP, PC, X0 = arm_batch(9, seed=3)
    method, settings = method_settings(max_steps=60, first_step=1e-3, max_step=0.5)
    ref = run(scalar_arm, PP, PC, X0, TE, 5.0, method, settings)
    got = run(exact_arm, PP, PC, X0, TE, 5.0, method, settings)
    assert_bit_identical(ref, got)
    assert np.all(ref["status"] == _kernel.MAX_STEPS)


def test_rigid_body_shadow_switching_equals_scalar():
    PP, PC, X0 = body_batch(23, seed=4)
    method, settings = method_settings()
    te = np.linspace(0.0, 20.0, 41)
    ref = run(scalar_body, PP, PC, X0, te, 20.0, method, settings)
    got = run(exact_body, PP, PC, X0, te, 20.0, method, settings)
    assert_bit_identical(ref, got)
    s2 = np.sum(ref["x"][:, :, :3] ** 2, axis=2)
    assert np.all(s2[PP[:, SHADOW] == 1.0] <= 1.0 + 1e-12)  # the shadow set keeps |s| <= 1
    assert np.any(np.sum(X0[PP[:, SHADOW] == 1.0, :3] ** 2, axis=1) > 1.0)  # a switch at t = 0
    assert np.sum(ref["n_rejected"] > 0) > 5


def test_rigid_body_rk4_switching_equals_scalar():
    PP, PC, X0 = body_batch(10, seed=5)
    method, settings = method_settings(RK4, dt=0.02)
    te = np.linspace(0.0, 10.0, 21)
    assert_bit_identical(run(scalar_body, PP, PC, X0, te, 10.0, method, settings),
                         run(exact_body, PP, PC, X0, te, 10.0, method, settings))


def test_diverging_and_step_floor_runs_equal_scalar():
    PP, PC, X0 = sc_batch(30, seed=6)
    method, settings = method_settings()
    te = np.linspace(0.0, 3.0, 31)
    ref = run(scalar_sc, PP, PC, X0, te, 3.0, method, settings)
    got = run(exact_sc, PP, PC, X0, te, 3.0, method, settings)
    assert_bit_identical(ref, got)
    statuses = set(ref["status"].tolist())
    assert statuses == {_kernel.OK, _kernel.DIVERGED, _kernel.STEP_SIZE_TOO_SMALL}, statuses
    blown = ref["status"] == _kernel.DIVERGED
    # x' = x^2 - k x from x0 blows up at t* = ln(x0 / (x0 - k)) / k (1 / x0 for k = 0).
    x0, k = X0[blown, 0], PC[blown, 0]
    np.testing.assert_allclose(ref["t_end"][blown], np.log(x0 / (x0 - k)) / k, rtol=1e-4)


def test_stop_flag_set_before_start_runs_nothing():
    """``outputs`` with an eighth array ``stop`` (the kernel's Ctrl-C convention): set before
    the range starts, neither path starts a run (the outputs keep their initial values)."""
    PP, PC, X0 = sc_batch(6, seed=13)
    method, settings = method_settings()
    te = np.linspace(0.0, 1.0, 3)
    for entry in (scalar_sc, exact_sc):
        B, T = 6, te.shape[0]
        outputs = (np.full((B, T, 1), np.nan), np.full((B, T, 1), np.nan), np.full((B, T), np.nan),
                   np.full(B, -1, dtype=np.int64), np.full(B, np.nan), np.full(B, -1, dtype=np.int64),
                   np.full(B, -1, dtype=np.int64), np.ones(1, dtype=np.int64))
        entry(0, B, PP, PC, X0, te, 1.0, method, settings, outputs, None)
        assert np.all(outputs[3] == -1) and np.all(np.isnan(outputs[0]))


# --- a run's result does not depend on its neighbours ------------------------------------------
def test_run_independent_of_batch_neighbours():
    """Run r alone (three lanes idle), at other positions of other batches, and in a sub-range
    lo..hi: bit-identical on the fused (contract) lane path."""
    PP, PC, X0 = arm_batch(24, seed=7, spread_gains=True)
    method, settings = method_settings()
    full = run(fast_arm, PP, PC, X0, TE, 5.0, method, settings)
    perm = np.random.default_rng(8).permutation(24)
    shuffled = run(fast_arm, PP[perm], PC[perm], X0[perm], TE, 5.0, method, settings)
    part = run(fast_arm, PP, PC, X0, TE, 5.0, method, settings, lo=5, hi=14)
    for key in full:
        np.testing.assert_array_equal(full[key][perm], shuffled[key], err_msg=key)
        np.testing.assert_array_equal(full[key][5:14], part[key][5:14], err_msg=key)
    for r in (0, 13, 23):
        alone = run(fast_arm, PP[r:r + 1], PC[r:r + 1], X0[r:r + 1], TE, 5.0, method, settings)
        for key in full:
            np.testing.assert_array_equal(full[key][r], alone[key][0], err_msg=key)


# --- the fused path: the same algorithm, roundings of fused multiply-adds ----------------------
def test_contract_path_one_step_within_ulps():
    """One RK4 step, h = 0.01, from 4000 random states: an FMA rounds ``a * b + c`` once where
    the scalar path rounds twice, so each stage slope differs by a few ulp of the terms it sums
    (the arm's slopes add about ten terms of up to ~100), and the step's increment h sum b_i k_i
    carries h times that: a few ulp of |y|.  Measured: at most 4 ulp of max_k |y_k| (1 ulp at
    h = 1e-3, 10 at 5e-2: it scales with h); asserted 16."""
    rng = np.random.default_rng(11)
    N = 4000
    X0 = np.zeros((N, 4))
    X0[:, :2] = rng.uniform(-np.pi, np.pi, (N, 2))
    X0[:, 2:] = rng.uniform(-3.0, 3.0, (N, 2))
    PP, PC = np.repeat(ARM[None], N, axis=0), np.repeat(ARM_GAINS[None], N, axis=0)
    method, settings = method_settings(RK4, dt=0.01)
    te = np.array([0.0, 0.01])
    ref = run(scalar_arm, PP, PC, X0, te, 0.01, method, settings)["x"][:, 1]
    got = run(fast_arm, PP, PC, X0, te, 0.01, method, settings)["x"][:, 1]
    ulp = np.spacing(np.abs(ref).max(axis=1, keepdims=True))
    assert np.max(np.abs(got - ref) / ulp) <= 16


def test_contract_path_as_accurate_as_scalar():
    """Over whole runs a step decision may flip where an error norm lies within rounding of 1,
    and from there the two paths take different, equally controlled steps: they then differ by
    the size of the global error each has, not by ulps.  Against a reference at rtol 1e-12:
    the fused path's errors have the scalar path's median (ratio 1.000 measured; one run's
    ratio ranged 0.53-1.86 over 260 runs of two seeds) and the same largest error (to 1e-5
    relative), and the two paths differ by less than the larger of their two errors in every
    run (at most 0.70 of it measured); 95-97 % of the runs take the very same steps."""
    PP, PC, X0 = arm_batch(60, seed=9, spread_gains=True)
    method, settings = method_settings()
    ref = run(scalar_arm, PP, PC, X0, TE, 5.0, method, settings)
    got = run(fast_arm, PP, PC, X0, TE, 5.0, method, settings)
    m2, s2 = method_settings(rtol=1e-12, atol=1e-14)
    tight = run(scalar_arm, PP, PC, X0, TE, 5.0, m2, s2)["x"]
    e_scalar = np.abs(ref["x"] - tight).max(axis=(1, 2))
    e_fused = np.abs(got["x"] - tight).max(axis=(1, 2))
    diff = np.abs(got["x"] - ref["x"]).max(axis=(1, 2))
    assert np.array_equal(ref["status"], got["status"])
    assert 0.98 <= np.median(e_fused / e_scalar) <= 1.02
    assert abs(e_fused.max() / e_scalar.max() - 1.0) <= 0.1
    assert np.all(diff <= np.maximum(e_scalar, e_fused))
    same_steps = (ref["n_steps"] == got["n_steps"]) & (ref["n_rejected"] == got["n_rejected"])
    assert np.mean(same_steps) >= 0.8


# --- vectorisation of the stage loop -------------------------------------------------------------
def test_stage_loop_is_vectorised():
    """The system's compiled stage pass holds packed-double FMAs and multiplies on 256-bit registers."""
    features = llvm.get_host_cpu_features()
    if not (features.get("avx2", False) and features.get("fma", False)):
        pytest.skip("the host has no AVX2 + FMA: nothing to check at W = 4")
    PP, PC, X0 = arm_batch(4, seed=10)
    method, settings = method_settings()
    run(fast_arm, PP, PC, X0, TE, 1.0, method, settings)
    stage = arm_compiled()[LANE_ROLES.index("stage")]
    asm = stage._library.get_asm_str()
    packed_fma = len(re.findall(r"\bvfn?m(?:add|sub)\d+pd\s+[^\n]*%ymm", asm))
    packed_mul = len(re.findall(r"\bvmulpd\s+[^\n]*%ymm", asm))
    assert packed_fma > 50 and packed_mul > 20, (packed_fma, packed_mul)
