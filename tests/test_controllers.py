"""Tests of the controllers: PassivityArm, BacksteppingScalarArm, PassivityAttitude.

Oracles used here:

* the control laws and storage functions as printed in the course report (sections I.B, II.B,
  III.B), re-typed here in NumPy;
* closed-form storage rates derived by hand in the docstrings below;
* the numerical derivative of each controller's own ``V`` along the closed-loop vector field
  ``f(x, u(x))`` of the plant (central difference), which checks the analytic ``V_dot``
  independently of how it was derived;
* the plant methods ``mass_matrix``, ``gravity``, ``mass``, ``coriolis``, tested in
  ``test_plants.py`` against a SymPy derivation and the report's closed forms.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lasalle.controllers import (
    AttitudeLaw,
    BacksteppingLaw,
    BacksteppingScalarArm,
    Controller,
    PassivityArm,
    PassivityAttitude,
)
from lasalle.errors import IncompatibleSystemError, ParameterError, ShapeError
from lasalle.kinematics import MRP, Gibbs, ReportRodrigues
from lasalle.plants import RigidBody, ScalarArm, TwoLinkArm

SETTINGS = settings(max_examples=50, deadline=None)


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Bounded floats; magnitudes below 1e-8 become exactly 0 (avoids pure-underflow cases)."""
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False).map(lambda v: 0.0 if abs(v) < 1e-8 else v)


def _vec(n: int, lo: float, hi: float) -> st.SearchStrategy[np.ndarray]:
    return st.lists(_floats(lo, hi), min_size=n, max_size=n).map(np.array)


def _spd(n: int, scale: float, shift: float) -> st.SearchStrategy[np.ndarray]:
    """Random SPD ``A A^T + shift I`` (exactly symmetric)."""
    def build(a):
        A = a.reshape(n, n)
        S = A @ A.T + shift * np.eye(n)
        return 0.5 * (S + S.T)
    return _vec(n * n, -scale, scale).map(build)


def _psd2() -> st.SearchStrategy[np.ndarray]:
    return _vec(4, -1.0, 1.0).map(lambda b: b.reshape(2, 2) @ b.reshape(2, 2).T)


def numeric_V_dot(ctrl, plant, x):
    """``dV/dx . f(x, u(x))`` by a central difference of ``ctrl.V`` along the closed-loop field.

    Step ``s = 1e-5 / |f|``: truncation ~ (1e-5)^2 |V'''| / 6 and rounding ~ 1e-16 |V| |f| / 1e-5,
    both far below the ``atol = 1e-7 |f| (1 + |V|)`` floor used with it.  Returns (value, |f|).
    """
    x = np.asarray(x, dtype=np.float64)
    f = plant.dynamics(x, ctrl.u(plant, x))
    nf = float(np.linalg.norm(f))
    if nf == 0.0:
        return 0.0, 0.0
    s = 1e-5 / nf
    return (float(ctrl.V(plant, x + s * f)) - float(ctrl.V(plant, x - s * f))) / (2 * s), nf


def assert_V_dot_matches_numeric(ctrl, plant, x):
    """Analytic ``V_dot`` equals the numerical derivative (rtol 1e-6, atol 1e-7 |f| (1 + |V|))."""
    numeric, nf = numeric_V_dot(ctrl, plant, x)
    V = abs(float(ctrl.V(plant, x)))
    np.testing.assert_allclose(ctrl.V_dot(plant, x), numeric, rtol=1e-6, atol=1e-7 * nf * (1.0 + V))


# ---------------------------------------------------------------------------------------------
# Strategies
# ---------------------------------------------------------------------------------------------
arms = st.builds(
    TwoLinkArm,
    m1=_floats(0.5, 5.0), m2=_floats(0.5, 5.0), l1=_floats(0.2, 1.0), l2=_floats(0.2, 1.0),
    g=_floats(0.0, 10.0), D=_psd2(),
)
arm_ctrls = st.builds(PassivityArm, Kp=_spd(2, 3.0, 0.5), k1=_floats(0.1, 5.0), q_ref=_vec(2, -1.5, 1.5))
arm_states = _vec(4, -3.0, 3.0)

scalar_arms = st.tuples(_floats(1.0, 5.0), _floats(-0.45, 0.45)).map(
    lambda t: ScalarArm(p1=t[0], p3=t[1] * t[0])  # m(q) >= 0.1 p1
)
bs_ctrls = st.builds(
    BacksteppingScalarArm, law=st.sampled_from(list(BacksteppingLaw)), k=_floats(0.1, 5.0), q_ref=_floats(-1.5, 1.5)
)
bs_states = st.tuples(_floats(-3.0, 3.0), _floats(-3.0, 3.0), _floats(-10.0, 10.0)).map(np.array)

kinematics_sets = st.sampled_from([ReportRodrigues(), Gibbs(), MRP()])
bodies = st.builds(RigidBody, J=_spd(3, 3.0, 1.0), kinematics=kinematics_sets)
att_ctrls = st.builds(
    PassivityAttitude, k1=_floats(0.1, 5.0), k2=_floats(0.1, 20.0), law=st.sampled_from(list(AttitudeLaw))
)
att_states = st.tuples(_vec(3, -1.5, 1.5), _vec(3, -2.0, 2.0)).map(np.concatenate)

#: Coefficient c of ``H(rho)^T grad W = c k1 rho`` for ``W = k1 ln(1 + rho^T rho)``:
#: grad W = 2 k1 rho / (1 + s2) and H^T rho = (alpha + gamma s2) rho = (1 + s2) rho * {1, 1/2, 1/4}.
H_T_GRAD_W = {ReportRodrigues: 2.0, Gibbs: 1.0, MRP: 0.5}


# ---------------------------------------------------------------------------------------------
# PassivityArm
# ---------------------------------------------------------------------------------------------
def test_passivity_arm_u_at_equilibrium_is_gravity():
    """At q = q_ref, dq = 0: u = g(q_ref) exactly (the Kp and tanh terms vanish).  With the
    report's values this is ~[19.88, 5.42] N m -- the report's "u1 ~ 20, u2 ~ 5 N m"."""
    arm, ctrl = TwoLinkArm(), PassivityArm()
    x_eq = np.array([0.4, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(ctrl.u(arm, x_eq), arm.gravity([0.4, 0.0]))
    np.testing.assert_allclose(ctrl.u(arm, x_eq), [19.88, 5.42], atol=0.005)
    assert ctrl.V(arm, x_eq) == 0.0
    assert ctrl.V_dot(arm, x_eq) == 0.0
    # The closed loop is at rest there.
    np.testing.assert_allclose(arm.dynamics(x_eq, ctrl.u(arm, x_eq)), 0.0, atol=1e-13)


@SETTINGS
@given(arm=arms, ctrl=arm_ctrls, x=arm_states)
def test_passivity_arm_closed_forms(arm, ctrl, x):
    """Report I.B: u = g(q) - Kp e - k1 tanh(dq); V = 1/2 dq^T M dq + 1/2 e^T Kp e;
    V_dot = -dq^T D dq - k1 dq^T tanh(dq) (using Mdot - 2C skew-symmetric).  rtol 1e-12."""
    q, dq = x[:2], x[2:]
    e = q - ctrl.q_ref
    g, M, Kp, k1 = arm.gravity(q), arm.mass_matrix(q), ctrl.Kp, ctrl.k1
    u = g - Kp @ e - k1 * np.tanh(dq)
    scale = np.abs(g).sum() + np.abs(Kp).max() * np.abs(e).sum() + k1
    np.testing.assert_allclose(ctrl.u(arm, x), u, rtol=1e-12, atol=1e-12 * scale)
    V = 0.5 * dq @ M @ dq + 0.5 * e @ Kp @ e
    np.testing.assert_allclose(ctrl.V(arm, x), V, rtol=1e-12)
    V_dot = -dq @ arm.D @ dq - k1 * dq @ np.tanh(dq)
    # Bound (STYLE rule 13): ctrl.V_dot is grad V . f(x, u(x)) (complex step), a sum of dq times
    # each generalized force (g, Kp e, k1 tanh dq, C dq, D dq, M ddq) that cancels down to the
    # closed form; each force and product is rounded to a few ulps of its own size, so the error
    # is within 32 eps |dq|_1 (sum of the forces' sizes), not within a multiple of |dq|^2 (which
    # failed for small rates: 4.5e-22 against 1e-22 at |dq|^2 = 1e-10).  Observed: <= 6.2 eps
    # times that sum over 20 000 draws, rates scaled down to 1e-12.
    eps = np.finfo(float).eps
    ddq = arm.dynamics(x, ctrl.u(arm, x))[2:]
    forces = (np.abs(g).sum() + np.abs(Kp @ e).sum() + np.abs(Kp).max() * np.abs(e).sum()
              + k1 * np.abs(np.tanh(dq)).sum() + np.abs(arm.coriolis(q, dq) @ dq).sum() + np.abs(arm.D @ dq).sum()
              + np.abs(M).max() * np.abs(ddq).sum())
    np.testing.assert_allclose(
        ctrl.V_dot(arm, x), V_dot, rtol=1e-12,
        atol=1e-12 * (np.abs(arm.D).max() + k1) * (dq @ dq) + 32 * eps * np.abs(dq).sum() * forces,
    )


@SETTINGS
@given(arm=arms, ctrl=arm_ctrls, x=arm_states)
def test_passivity_arm_V_dot_matches_numerical_derivative(arm, ctrl, x):
    assert_V_dot_matches_numeric(ctrl, arm, x)


@SETTINGS
@given(arm=arms, ctrl=arm_ctrls, x=arm_states)
def test_passivity_arm_V_positive_definite_about_equilibrium(arm, ctrl, x):
    """V >= 1/2 lambda_min(M(q)) |dq|^2 + 1/2 lambda_min(Kp) |e|^2, so V = 0 only at (q_ref, 0);
    V_dot <= 0 (D >= 0, x tanh x >= 0)."""
    q, dq = x[:2], x[2:]
    e = q - ctrl.q_ref
    lower = 0.5 * np.linalg.eigvalsh(arm.mass_matrix(q))[0] * (dq @ dq) + 0.5 * np.linalg.eigvalsh(ctrl.Kp)[0] * (e @ e)
    V = float(ctrl.V(arm, x))
    assert V >= lower * (1 - 1e-12) - 1e-300
    if np.any(e != 0) or np.any(dq != 0):
        assert V > 0.0
    assert ctrl.V(arm, np.concatenate([ctrl.q_ref, [0.0, 0.0]])) == 0.0
    assert ctrl.V_dot(arm, x) <= 1e-14 * (1 + dq @ dq)


# ---------------------------------------------------------------------------------------------
# BacksteppingScalarArm
# ---------------------------------------------------------------------------------------------
def _k0(arm, q_ref, q, dq):
    """Report II.B: k0 = c(q, dq) dq + m(q) (q_r - q - dq), c = -p3 sin(q) dq, m = p1 + 2 p3 cos q."""
    return -arm.p3 * np.sin(q) * dq * dq + (arm.p1 + 2 * arm.p3 * np.cos(q)) * (q_ref - q - dq)


@SETTINGS
@given(arm=scalar_arms, ctrl=bs_ctrls, x=bs_states)
def test_backstepping_k0_and_V_closed_forms(arm, ctrl, x):
    """k0 as printed; V1 = e^2/2 + dq^2/2 + (xi - k0)^2/2 (rtol 1e-12)."""
    q, dq, xi = x
    k0 = _k0(arm, ctrl.q_ref, q, dq)
    scale = (arm.p1 + 3 * abs(arm.p3)) * (abs(ctrl.q_ref) + abs(q) + abs(dq) + dq * dq)
    np.testing.assert_allclose(ctrl.k0(arm, x), k0, rtol=1e-12, atol=1e-12 * scale)
    V = 0.5 * ((q - ctrl.q_ref) ** 2 + dq * dq + (xi - k0) ** 2)
    np.testing.assert_allclose(ctrl.V(arm, x), V, rtol=1e-10)


@SETTINGS
@given(arm=scalar_arms, ctrl=bs_ctrls, x=bs_states)
def test_backstepping_u_closed_forms(arm, ctrl, x):
    """REPORT: tau = k0_dot - 2 dq/m^2 - xi/m^2 + c dq/m^2 + (q_r - q)/m^2 (as printed);
    LYAPUNOV: tau = k0_dot - dq/m - k (xi - k0).  k0_dot is the time derivative of the
    re-typed k0 along the plant, taken by central difference (rtol 1e-6)."""
    q, dq, xi = x
    f = arm.dynamics(x, [0.0])  # k0 depends on (q, dq) only, so xi_dot is irrelevant
    nf = float(np.linalg.norm(f[:2]))
    s = 1e-5 / max(nf, 1e-300)
    k0_dot = (_k0(arm, ctrl.q_ref, q + s * f[0], dq + s * f[1]) - _k0(arm, ctrl.q_ref, q - s * f[0], dq - s * f[1])) / (2 * s)
    m = arm.p1 + 2 * arm.p3 * np.cos(q)
    c = -arm.p3 * np.sin(q) * dq
    if ctrl.law is BacksteppingLaw.REPORT:
        tau = k0_dot - 2 * dq / m**2 - xi / m**2 + c * dq / m**2 + (ctrl.q_ref - q) / m**2
        rest = (2 * abs(dq) + abs(xi) + abs(c * dq) + abs(ctrl.q_ref - q)) / m**2
    else:
        z = xi - _k0(arm, ctrl.q_ref, q, dq)
        tau = k0_dot - dq / m - ctrl.k * z
        rest = abs(dq / m) + ctrl.k * abs(z)
    u = ctrl.u(arm, x)
    assert u.shape == (1,)
    np.testing.assert_allclose(u[0], tau, rtol=1e-6, atol=1e-7 * (1 + nf) * (1 + abs(k0_dot) + rest))


@SETTINGS
@given(arm=scalar_arms, ctrl=bs_ctrls, x=bs_states)
def test_backstepping_V_dot_matches_numerical_derivative(arm, ctrl, x):
    """Both laws: the analytic V1_dot is the true rate of V1 along the closed loop."""
    assert_V_dot_matches_numeric(ctrl, arm, x)


@SETTINGS
@given(arm=scalar_arms, k=_floats(0.1, 5.0), q_ref=_floats(-1.5, 1.5), x=bs_states)
def test_backstepping_lyapunov_law_V_dot_closed_form(arm, k, q_ref, x):
    """LYAPUNOV law: V1_dot = -dq^2 - k z^2 with z = xi - k0 (derivation in the module docstring:
    V1_dot = -dq^2 + z (dq/m + tau - k0_dot)).  rtol 1e-9 of the terms' size."""
    ctrl = BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV, k=k, q_ref=q_ref)
    q, dq, xi = x
    z = xi - _k0(arm, q_ref, q, dq)
    expected = -dq * dq - k * z * z
    V_dot = float(ctrl.V_dot(arm, x))
    np.testing.assert_allclose(V_dot, expected, rtol=1e-9, atol=1e-9 * (1 + abs(z)) * (1 + abs(ctrl.u(arm, x)[0])))
    assert V_dot <= 0.0 or expected == 0.0


def test_backstepping_equilibrium():
    """x = (q_r, 0, 0): k0 = 0, z = 0, V1 = 0, and both laws give tau = 0 (rest)."""
    arm = ScalarArm()
    for law in BacksteppingLaw:
        ctrl = BacksteppingScalarArm(law=law, q_ref=0.3)
        x = np.array([0.3, 0.0, 0.0])
        assert ctrl.k0(arm, x) == 0.0
        assert ctrl.V(arm, x) == 0.0
        assert ctrl.V_dot(arm, x) == 0.0
        np.testing.assert_allclose(ctrl.u(arm, x), [0.0], atol=1e-15)


def test_backstepping_report_law_is_not_a_descent_law():
    """The report's printed tau does not make V1_dot negative definite, contrary to its claim.

    At dq = 0, q = q_r - 1, xi = 2: z = xi - m(q) (q_r - q) = 2 - m, and
    V1_dot = z (dq/m + tau - k0_dot) = (2 - m) (-(xi - (q_r - q)) / m^2) = (m - 2) / m^2 > 0
    since m = p1 + 2 p3 cos q ~ 3.87 with the defaults.  The Lyapunov law gives -k z^2 < 0 there.
    """
    arm, q_ref = ScalarArm(), 0.3
    x = np.array([q_ref - 1.0, 0.0, 2.0])
    m = arm.p1 + 2 * arm.p3 * np.cos(q_ref - 1.0)
    report = BacksteppingScalarArm(law=BacksteppingLaw.REPORT, q_ref=q_ref)
    np.testing.assert_allclose(report.V_dot(arm, x), (m - 2) / m**2, rtol=1e-12)
    assert report.V_dot(arm, x) > 0.1
    lyap = BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV, k=1.0, q_ref=q_ref)
    np.testing.assert_allclose(lyap.V_dot(arm, x), -((2 - m) ** 2), rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# PassivityAttitude
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(body=bodies, ctrl=att_ctrls, x=att_states)
def test_attitude_u_closed_forms(body, ctrl, x):
    """u = -k2 tanh(omega) - c k1 rho with c = 2 for REPORT_CLOSED_FORM (report III.B, any set),
    and for DERIVED c = 2 (report H), 1 (Gibbs), 1/2 (MRP) from H^T rho = (alpha + gamma s2) rho."""
    rho, w = x[:3], x[3:]
    c = 2.0 if ctrl.law is AttitudeLaw.REPORT_CLOSED_FORM else H_T_GRAD_W[type(body.kinematics)]
    expected = -ctrl.k2 * np.tanh(w) - c * ctrl.k1 * rho
    np.testing.assert_allclose(ctrl.u(body, x), expected, rtol=1e-12, atol=1e-12 * (ctrl.k2 + 3 * ctrl.k1))


@SETTINGS
@given(body=bodies, k1=_floats(0.1, 5.0), k2=_floats(0.1, 20.0), x=att_states)
def test_attitude_report_closed_form_equals_derived_law_for_report_kinematics(body, k1, k2, x):
    """The report's "-2 k1 rho" is the derived law for its own H (I + [rho]x + rho rho^T)."""
    body = dataclasses.replace(body, kinematics=ReportRodrigues())
    derived = PassivityAttitude(k1=k1, k2=k2, law=AttitudeLaw.DERIVED)
    report = PassivityAttitude(k1=k1, k2=k2, law=AttitudeLaw.REPORT_CLOSED_FORM)
    np.testing.assert_allclose(derived.u(body, x), report.u(body, x), rtol=1e-12, atol=1e-12 * (k1 + k2))


@SETTINGS
@given(body=bodies, ctrl=att_ctrls, x=att_states)
def test_attitude_V_closed_form(body, ctrl, x):
    """U = 1/2 omega^T J omega + k1 ln(1 + rho^T rho) (report III.B), > 0 away from x = 0."""
    rho, w = x[:3], x[3:]
    U = 0.5 * w @ body.J @ w + ctrl.k1 * np.log1p(rho @ rho)
    # atol 4e-16 k1: the absolute resolution of k1 ln(1 + s2) evaluated as log(fl(1 + s2)); the
    # loss of *relative* accuracy near rho = 0 is tested separately below.
    np.testing.assert_allclose(ctrl.V(body, x), U, rtol=1e-12, atol=4e-16 * ctrl.k1)
    if np.any(x != 0):
        assert ctrl.V(body, x) > 0.0


@pytest.mark.parametrize("r", [1e-6, 1e-9])
def test_attitude_V_positive_and_accurate_near_equilibrium(r):
    """U(rho, 0) = k1 ln(1 + r^2) ~ k1 r^2 > 0 for rho = [r, 0, 0] != 0 (rtol 1e-12 vs log1p).

    KNOWN SRC BUG (src/lasalle/controllers/passivity.py, attitude_storage): the formula uses
    ``np.log(1.0 + s2)``, which rounds 1 + s2 first.  At r = 1e-6 the relative error is ~9e-5;
    at r = 1e-9, 1 + 1e-18 == 1.0 and U = 0 at a state that is not the equilibrium, so U is not
    positive definite in floating point.  ``np.log1p(s2)`` (supported by Numba) is exact here.
    """
    ctrl, body = PassivityAttitude(), RigidBody()
    x = np.array([r, 0.0, 0.0, 0.0, 0.0, 0.0])
    U = float(ctrl.V(body, x))
    assert U > 0.0, f"U(rho=[{r}, 0, 0], omega=0) = {U}: storage vanishes away from the equilibrium"
    np.testing.assert_allclose(U, ctrl.k1 * np.log1p(r * r), rtol=1e-12)


@SETTINGS
@given(body=bodies, ctrl=att_ctrls, x=att_states)
def test_attitude_V_dot_matches_numerical_derivative(body, ctrl, x):
    """Every law x parameter set: the analytic U_dot is the rate of U along the closed loop."""
    assert_V_dot_matches_numeric(ctrl, body, x)


@SETTINGS
@given(body=bodies, ctrl=att_ctrls, x=att_states)
def test_attitude_V_dot_closed_forms(body, ctrl, x):
    """U_dot = omega^T (u + H^T grad W), with H^T grad W = c k1 rho (c = 2, 1, 1/2 for the
    report, Gibbs, MRP sets):
    DERIVED: -k2 omega^T tanh(omega) for every set;
    REPORT_CLOSED_FORM: -k2 omega^T tanh(omega) - (2 - c) k1 omega^T rho, c = 2, 1, 1/2
    (report, Gibbs, MRP): zero extra term only for the report's own H.  rtol 1e-11."""
    rho, w = x[:3], x[3:]
    damping = -ctrl.k2 * w @ np.tanh(w)
    if ctrl.law is AttitudeLaw.DERIVED:
        expected = damping
    else:
        expected = damping - (2.0 - H_T_GRAD_W[type(body.kinematics)]) * ctrl.k1 * (w @ rho)
    atol = 1e-11 * (ctrl.k2 + 3 * ctrl.k1) * np.abs(w).sum() * (1 + rho @ rho)
    np.testing.assert_allclose(ctrl.V_dot(body, x), expected, rtol=1e-11, atol=atol)
    if ctrl.law is AttitudeLaw.DERIVED:
        assert ctrl.V_dot(body, x) <= 0.0


def test_attitude_report_initial_condition():
    """Report III.C, k1 = 1, k2 = 12, rho(0) = [-0.02, 0, 0.045], omega(0) = [0.004, -0.007, 0.017]:
    u(0) = -12 tanh(omega) - 2 rho (report H), closed form to rtol 1e-14."""
    x0 = np.array([-0.02, 0.0, 0.045, 0.004, -0.007, 0.017])
    ctrl, body = PassivityAttitude(), RigidBody()
    assert (ctrl.k1, ctrl.k2, ctrl.law) == (1.0, 12.0, AttitudeLaw.DERIVED)
    np.testing.assert_allclose(ctrl.u(body, x0), -12 * np.tanh(x0[3:]) - 2 * x0[:3], rtol=1e-14)
    np.testing.assert_array_equal(ctrl.u(body, np.zeros(6)), np.zeros(3))
    assert ctrl.V(body, np.zeros(6)) == 0.0


# ---------------------------------------------------------------------------------------------
# Shapes, pairing, validation, configuration values
# ---------------------------------------------------------------------------------------------
CASES = [
    (PassivityArm(), TwoLinkArm(), 4, 2),
    (BacksteppingScalarArm(), ScalarArm(), 3, 1),
    (BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV), ScalarArm(), 3, 1),
    (PassivityAttitude(), RigidBody(kinematics=MRP()), 6, 3),
    (PassivityAttitude(law=AttitudeLaw.REPORT_CLOSED_FORM), RigidBody(kinematics=Gibbs()), 6, 3),
]


@pytest.mark.parametrize(("ctrl", "plant", "n", "m"), CASES)
@pytest.mark.parametrize("batch", [(), (1,), (3, 5)])
def test_controller_batch_shapes(ctrl, plant, n, m, batch):
    """x (..., n) -> u (..., m), V (...), V_dot (...); batch axes kept; slices agree."""
    x = np.random.default_rng(5).uniform(-1, 1, batch + (n,))
    u, V, Vd = ctrl.u(plant, x), ctrl.V(plant, x), ctrl.V_dot(plant, x)
    assert u.shape == batch + (m,)
    assert V.shape == batch
    assert Vd.shape == batch
    for idx in np.ndindex(*batch):
        np.testing.assert_array_equal(u[idx], ctrl.u(plant, x[idx]))
        np.testing.assert_array_equal(V[idx], ctrl.V(plant, x[idx]))
    assert isinstance(ctrl, Controller)


WRONG = [
    (PassivityArm(), ScalarArm(), r"PassivityArm controls a TwoLinkArm; got plant ScalarArm"),
    (PassivityArm(), RigidBody(), r"PassivityArm controls a TwoLinkArm; got plant RigidBody"),
    (BacksteppingScalarArm(), TwoLinkArm(), r"BacksteppingScalarArm controls a ScalarArm; got plant TwoLinkArm"),
    (PassivityAttitude(), TwoLinkArm(), r"PassivityAttitude controls a RigidBody; got plant TwoLinkArm"),
]


@pytest.mark.parametrize(("ctrl", "plant", "match"), WRONG)
@pytest.mark.parametrize("method", ["u", "V", "V_dot"])
def test_wrong_plant_raises(ctrl, plant, match, method):
    x = np.zeros(plant.n_states)
    with pytest.raises(IncompatibleSystemError, match=match):
        getattr(ctrl, method)(plant, x)


def test_wrong_plant_raises_for_k0():
    with pytest.raises(IncompatibleSystemError, match=r"controls a ScalarArm; got plant TwoLinkArm"):
        BacksteppingScalarArm().k0(TwoLinkArm(), np.zeros(4))


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: PassivityArm(k1=0.0), r"k1 must be > 0; got 0\.0"),
        (lambda: PassivityArm(k1=-1.0), r"k1 must be > 0; got -1\.0"),
        (lambda: PassivityArm(k1=np.nan), r"k1 must be finite; got nan"),
        (lambda: PassivityArm(Kp=[[1.0, 2.0], [2.0, 1.0]]),
         r"Kp must be symmetric positive definite; its eigenvalues are \[-1\.0, 3\.0\]"),
        (lambda: PassivityArm(Kp=0.0), r"Kp must be symmetric positive definite; its eigenvalues are \[0\.0, 0\.0\]"),
        (lambda: PassivityArm(Kp=[[10.0, 1.0], [0.0, 10.0]]), r"Kp must be symmetric positive definite; it is not symmetric"),
        (lambda: PassivityArm(Kp=np.inf), r"Kp must be finite; got inf"),
        (lambda: PassivityArm(q_ref=(0.4, np.nan)), r"q_ref must be finite"),
        (lambda: PassivityAttitude(k1=0.0), r"k1 must be > 0; got 0\.0"),
        (lambda: PassivityAttitude(k2=-12.0), r"k2 must be > 0; got -12\.0"),
        (lambda: PassivityAttitude(k2=np.inf), r"k2 must be finite; got inf"),
        (lambda: PassivityAttitude(law="bogus"), r"law must be one of \['derived', 'report-closed-form'\]; got 'bogus'"),
        (lambda: PassivityAttitude(law=BacksteppingLaw.REPORT),
         r"law must be one of \['derived', 'report-closed-form'\]; got <BacksteppingLaw\.REPORT"),
        (lambda: BacksteppingScalarArm(k=0.0), r"k must be > 0; got 0\.0"),
        (lambda: BacksteppingScalarArm(q_ref=np.nan), r"q_ref must be finite; got nan"),
        (lambda: BacksteppingScalarArm(law="lyap"), r"law must be one of \['report', 'lyapunov'\]; got 'lyap'"),
    ],
)
def test_bad_gains_rejected(factory, match):
    with pytest.raises(ParameterError, match=match):
        factory()


def test_q_ref_wrong_shape_rejected():
    with pytest.raises(ShapeError, match=r"q_ref must have shape \(2,\); got shape \(3,\)"):
        PassivityArm(q_ref=(0.4, 0.0, 0.0))


def test_law_strings_are_coerced_to_enums():
    """The CLI edge passes strings; they become the enum members (and compare equal)."""
    assert PassivityAttitude(law="report-closed-form").law is AttitudeLaw.REPORT_CLOSED_FORM
    assert BacksteppingScalarArm(law="lyapunov").law is BacksteppingLaw.LYAPUNOV
    assert PassivityAttitude(law="derived") == PassivityAttitude()


@pytest.mark.parametrize(
    ("ctrl", "field", "value"),
    [(PassivityArm(), "k1", 2.0), (PassivityAttitude(), "k1", 2.0), (BacksteppingScalarArm(), "k", 2.0)],
)
def test_replace_equality_and_hash(ctrl, field, value):
    """``dataclasses.replace(ctrl, k1=2.0)`` is the sweep primitive: it re-validates, changes one
    field, and equal configurations compare and hash equal."""
    other = dataclasses.replace(ctrl, **{field: value})
    assert getattr(other, field) == value
    for f in dataclasses.fields(ctrl):
        if f.name != field:
            np.testing.assert_array_equal(getattr(other, f.name), getattr(ctrl, f.name))
    assert other != ctrl
    back = dataclasses.replace(other, **{field: getattr(ctrl, field)})
    assert back == ctrl
    assert hash(back) == hash(ctrl)
    assert len({ctrl, back, other}) == 2
    with pytest.raises(ParameterError, match=rf"{field} must be > 0"):
        dataclasses.replace(ctrl, **{field: -1.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(ctrl, field, value)


def test_passivity_arm_equal_configurations():
    """Kp = 10 (scalar) and Kp = 10 I are the same gain; q_ref as tuple or array."""
    a = PassivityArm(Kp=10.0, q_ref=(0.4, 0.0))
    b = PassivityArm(Kp=[[10.0, 0.0], [0.0, 10.0]], q_ref=np.array([0.4, 0.0]))
    assert a == b and hash(a) == hash(b)
    assert a != PassivityArm(Kp=[[10.0, 1.0], [1.0, 10.0]])
    assert a == PassivityArm()  # the defaults: Kp = 10 I, k1 = 1 (report), q_ref = [0.4, 0]
    Kp = np.array([[5.0, 1.0], [1.0, 4.0]])
    c = PassivityArm(Kp=Kp)
    Kp[0, 0] = 50.0  # the gain is copied, not aliased
    assert c.Kp[0, 0] == 5.0
    with pytest.raises(ValueError, match="read-only"):
        c.Kp[0, 0] = 1.0
