"""Tests of the three plants: TwoLinkArm, ScalarArm, RigidBody.

Oracles used here:

* an independent SymPy derivation of the two-link arm (Lagrangian of two point masses, inertia
  matrix as the Hessian of the kinetic energy, Christoffel symbols of the first kind, gravity as
  the gradient of the potential) -- written from the model description only, not from the
  ``lasalle`` formulas;
* closed forms printed in the course report (``m(q) = p1 + 2 p3 cos q``, ``c = -p3 sin(q) dq``,
  the inertia matrix J, ``J omega_dot = -omega x J omega + u``);
* ``numpy.cross`` as a second implementation of the cross product;
* property tests (``Mdot - 2C`` skew-symmetric, energy balance ``dE/dt = dq^T (u - D dq)``).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from lasalle._formula import pure
from lasalle.errors import ParameterError, ShapeError
from lasalle.kinematics import MRP, Gibbs, ReportRodrigues
from lasalle.plants import RigidBody, ScalarArm, TwoLinkArm
from lasalle.systems import two_link as tl

SETTINGS = settings(max_examples=50, deadline=None)

# The course report, section I.C and III.C.
REPORT_M1, REPORT_M2, REPORT_L, REPORT_G = 2.5, 1.5, 0.4, 9.81
REPORT_Q_REF = np.array([0.4, 0.0])
REPORT_J = np.array([[20.85, 1.2, 0.9], [1.2, 17.85, 1.4], [0.9, 1.4, 15.85]])


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Bounded floats; magnitudes below 1e-8 become exactly 0.

    The identities tested are algebraic; tiny and subnormal values only exercise floating-point
    underflow (e.g. ``np.linalg.norm([0, 0, 4e-204]) == 0``), not the formulas.
    """
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False).map(lambda v: 0.0 if abs(v) < 1e-8 else v)


def _vec(n: int, lo: float, hi: float) -> st.SearchStrategy[np.ndarray]:
    return st.lists(_floats(lo, hi), min_size=n, max_size=n).map(np.array)


def _psd2(scale: float) -> st.SearchStrategy[np.ndarray]:
    """Random symmetric PSD 2x2 ``B B^T`` (exactly symmetric in floating point)."""
    return _vec(4, -scale, scale).map(lambda b: b.reshape(2, 2) @ b.reshape(2, 2).T)


arm_params = st.fixed_dictionaries(
    {"m1": _floats(0.1, 10.0), "m2": _floats(0.1, 10.0), "l1": _floats(0.1, 2.0), "l2": _floats(0.1, 2.0),
     "g": _floats(0.0, 20.0)}
)
angles2 = _vec(2, -2 * np.pi, 2 * np.pi)
rates2 = _vec(2, -5.0, 5.0)


def assert_close(actual, expected, rtol, scale):
    """``assert_allclose`` with an absolute floor of ``rtol * scale``.

    ``scale`` is the size of the individual terms that make up an entry.  Entries such as
    ``M12 = m2 l2^2 + m2 l1 l2 cos q2`` or ``C11 = -m2 l1 l2 sin(q2) dq2`` can cancel to (near)
    zero, where a purely relative comparison of two correctly rounded evaluations (one of them
    SymPy's unsimplified expression) is meaningless.
    """
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


def _scales(params, dq=(0.0, 0.0)):
    """Term sizes of M, C, g: sum of |coefficients| times the trigonometric bound 1."""
    m1, m2, l1, l2, g = (params[k] for k in ("m1", "m2", "l1", "l2", "g"))
    sM = (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2
    sC = 2 * m2 * l1 * l2 * (abs(dq[0]) + abs(dq[1]))
    sg = g * ((m1 + m2) * l1 + m2 * l2)
    return sM, sC, sg


# ---------------------------------------------------------------------------------------------
# Independent SymPy derivation of the two-link arm
# ---------------------------------------------------------------------------------------------
@functools.cache
def _two_link_reference():
    """Lambdified ``M, C, g, T, P`` and the Euler-Lagrange left-hand side, from first principles.

    p1 = l1 (cos q1, sin q1), p2 = p1 + l2 (cos(q1+q2), sin(q1+q2)); gravity along -y;
    T = 1/2 m1 |p1_dot|^2 + 1/2 m2 |p2_dot|^2, P = g (m1 y1 + m2 y2), L = T - P.
    """
    q1, q2, dq1, dq2, ddq1, ddq2 = sp.symbols("q1 q2 dq1 dq2 ddq1 ddq2", real=True)
    m1, m2, l1, l2, g = sp.symbols("m1 m2 l1 l2 g", positive=True)
    q, dq, ddq = sp.Matrix([q1, q2]), sp.Matrix([dq1, dq2]), sp.Matrix([ddq1, ddq2])
    p1 = sp.Matrix([l1 * sp.cos(q1), l1 * sp.sin(q1)])
    p2 = p1 + sp.Matrix([l2 * sp.cos(q1 + q2), l2 * sp.sin(q1 + q2)])
    v1, v2 = p1.jacobian(q) * dq, p2.jacobian(q) * dq
    T = sp.Rational(1, 2) * m1 * v1.dot(v1) + sp.Rational(1, 2) * m2 * v2.dot(v2)
    P = g * (m1 * p1[1] + m2 * p2[1])
    L = T - P

    M = sp.hessian(T, dq)
    C = sp.zeros(2, 2)
    for k in range(2):
        for j in range(2):
            C[k, j] = sum(
                sp.Rational(1, 2) * (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j]) - sp.diff(M[i, j], q[k])) * dq[i]
                for i in range(2)
            )
    grav = sp.Matrix([sp.diff(P, q[k]) for k in range(2)])
    # d/dt (dL/d dq_k) by the chain rule, then minus dL/dq_k.
    el = sp.Matrix(
        [
            sum(sp.diff(L, dq[k], q[i]) * dq[i] + sp.diff(L, dq[k], dq[i]) * ddq[i] for i in range(2))
            - sp.diff(L, q[k])
            for k in range(2)
        ]
    )
    args = (q1, q2, dq1, dq2, ddq1, ddq2, m1, m2, l1, l2, g)
    return {name: sp.lambdify(args, expr, "numpy") for name, expr in
            {"M": M, "C": C, "g": grav, "T": T, "P": P, "EL": el}.items()}


def _ref(name, params, q, dq=(0.0, 0.0), ddq=(0.0, 0.0)):
    f = _two_link_reference()[name]
    out = f(*q, *dq, *ddq, params["m1"], params["m2"], params["l1"], params["l2"], params["g"])
    return np.array(out, dtype=np.float64).squeeze()


# ---------------------------------------------------------------------------------------------
# TwoLinkArm
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(params=arm_params, q=angles2, dq=rates2)
def test_two_link_M_C_g_match_sympy_lagrangian(params, q, dq):
    """M, C, g equal the independent SymPy derivation (rtol 1e-12, floor 1e-12 * max entry)."""
    arm = TwoLinkArm(**params)
    sM, sC, sg = _scales(params, dq)
    assert_close(arm.mass_matrix(q), _ref("M", params, q), rtol=1e-12, scale=sM)
    assert_close(arm.coriolis(q, dq), _ref("C", params, q, dq), rtol=1e-12, scale=sC)
    assert_close(arm.gravity(q), _ref("g", params, q), rtol=1e-12, scale=sg)


@SETTINGS
@given(params=arm_params, q=angles2, dq=rates2, ddq=_vec(2, -20.0, 20.0))
def test_two_link_euler_lagrange_equations(params, q, dq, ddq):
    """``M ddq + C dq + g`` equals ``d/dt(dL/d dq) - dL/dq`` of the SymPy Lagrangian (rtol 1e-12)."""
    arm = TwoLinkArm(**params)
    lhs = arm.mass_matrix(q) @ ddq + arm.coriolis(q, dq) @ dq + arm.gravity(q)
    # Floor relative to the size of the terms, since the sum can cancel.
    sM, sC, sg = _scales(params, dq)
    scale = sM * np.abs(ddq).sum() + sC * np.abs(dq).sum() + sg
    np.testing.assert_allclose(lhs, _ref("EL", params, q, dq, ddq), rtol=1e-12, atol=1e-12 * scale)


@SETTINGS
@given(params=arm_params, D=_psd2(2.0), q=angles2, dq=rates2, u=_vec(2, -50.0, 50.0))
def test_two_link_dynamics_solves_the_model(params, D, q, dq, u):
    """``dynamics`` returns ``[dq, ddq]`` with ``M ddq = u - C dq - D dq - g`` (SymPy M, C, g).

    Tolerance: 1e-10 relative to the largest term, M being well conditioned for these ranges.
    """
    arm = TwoLinkArm(**params, D=D)
    x = np.concatenate([q, dq])
    f = arm.dynamics(x, u)
    np.testing.assert_array_equal(f[:2], dq)
    rhs = u - _ref("C", params, q, dq) @ dq - D @ dq - _ref("g", params, q)
    residual = _ref("M", params, q) @ f[2:] - rhs
    scale = max(float(np.max(np.abs(rhs))), float(np.max(np.abs(u))), 1.0)
    np.testing.assert_allclose(residual, 0.0, atol=1e-10 * scale)


@SETTINGS
@given(params=arm_params, q=angles2, dq=rates2)
def test_two_link_Mdot_minus_2C_is_skew_symmetric(params, q, dq):
    """``N = Mdot - 2C`` satisfies ``N + N^T = 0`` (1e-10 relative to the size of C's terms).

    ``Mdot = dM/dq2 * dq2`` (M depends on q2 only), with ``dM/dq2`` by the complex-step
    derivative ``Im M(q2 + i h) / h``, h = 1e-30, of the plant's own formula: exact to rounding.
    """
    arm = TwoLinkArm(**params)
    h = 1e-30
    m11, m12, m22 = pure(tl.mass_matrix_entries)(arm.values(), complex(q[1], h))
    dM = np.array([[m11.imag, m12.imag], [m12.imag, m22.imag]]) / h
    Mdot = dM * dq[1]
    C = arm.coriolis(q, dq)
    N = Mdot - 2.0 * C
    scale = _scales(params, dq)[1]
    np.testing.assert_allclose(N + N.T, 0.0, atol=1e-10 * scale)
    # Not vacuous: N is the 2x2 skew matrix with N12 = m2 l1 l2 sin(q2) (2 dq1 + dq2).
    n12 = params["m2"] * params["l1"] * params["l2"] * np.sin(q[1]) * (2 * dq[0] + dq[1])
    np.testing.assert_allclose(N[0, 1], n12, rtol=1e-10, atol=1e-10 * scale)
    # And M really does not depend on q1 (so the chain rule has one term): equality is exact.
    np.testing.assert_array_equal(arm.mass_matrix(q), arm.mass_matrix([q[0] + 1.0, q[1]]))


@SETTINGS
@given(params=arm_params, q=angles2, dq=rates2)
def test_two_link_energy_is_T_plus_P(params, q, dq):
    """``energy`` equals T + P of the SymPy derivation, P = 0 with both links horizontal (rtol 1e-12)."""
    arm = TwoLinkArm(**params)
    expected = _ref("T", params, q, dq) + _ref("P", params, q)
    sM, _, sg = _scales(params)
    scale = sM * np.abs(dq).sum() ** 2 + sg
    np.testing.assert_allclose(arm.energy(q, dq), expected, rtol=1e-12, atol=1e-12 * scale)


@SETTINGS
@given(params=arm_params, D=_psd2(2.0), q=angles2, dq=rates2, u=_vec(2, -20.0, 20.0))
def test_two_link_energy_balance_along_dynamics(params, D, q, dq, u):
    """``dE/dt = dq^T u - dq^T D dq`` (work-energy theorem), E differentiated numerically.

    Central difference of ``energy`` along the vector field f(x, u), step 1e-5 / |f|; the
    truncation plus rounding error is below 1e-6 relative to |f| (1 + |E|) here.
    """
    arm = TwoLinkArm(**params, D=D)
    x = np.concatenate([q, dq])
    f = arm.dynamics(x, u)
    nf = float(np.linalg.norm(f))
    if nf == 0.0:
        return
    s = 1e-5 / nf

    def E(y):
        return float(arm.energy(y[:2], y[2:]))

    numeric = (E(x + s * f) - E(x - s * f)) / (2 * s)
    expected = dq @ u - dq @ D @ dq
    np.testing.assert_allclose(numeric, expected, rtol=1e-6, atol=1e-6 * nf * (1.0 + abs(E(x))))


@pytest.mark.parametrize("batch", [(), (1,), (3, 5), (2, 1, 4)])
def test_two_link_batch_shapes_preserved(batch):
    """Leading batch axes are kept (never squeezed) and each slice equals the unbatched call."""
    rng = np.random.default_rng(0)
    arm = TwoLinkArm(D=[[0.3, 0.1], [0.1, 0.2]])
    q = rng.uniform(-3, 3, batch + (2,))
    dq = rng.uniform(-3, 3, batch + (2,))
    u = rng.uniform(-3, 3, batch + (2,))
    x = np.concatenate([q, dq], axis=-1)
    M, C, g = arm.mass_matrix(q), arm.coriolis(q, dq), arm.gravity(q)
    E, f = arm.energy(q, dq), arm.dynamics(x, u)
    assert M.shape == batch + (2, 2)
    assert C.shape == batch + (2, 2)
    assert g.shape == batch + (2,)
    assert E.shape == batch
    assert f.shape == batch + (4,)
    for idx in np.ndindex(*batch):
        np.testing.assert_array_equal(M[idx], arm.mass_matrix(q[idx]))
        np.testing.assert_array_equal(C[idx], arm.coriolis(q[idx], dq[idx]))
        np.testing.assert_array_equal(g[idx], arm.gravity(q[idx]))
        np.testing.assert_array_equal(E[idx], arm.energy(q[idx], dq[idx]))
        np.testing.assert_array_equal(f[idx], arm.dynamics(x[idx], u[idx]))


def test_two_link_batch_broadcasts_q_against_dq():
    """A single ``dq (2,)`` broadcasts against ``q (3, 5, 2)``: C is ``(3, 5, 2, 2)``."""
    arm = TwoLinkArm()
    q = np.linspace(-1, 1, 30).reshape(3, 5, 2)
    dq = np.array([0.7, -0.2])
    C = arm.coriolis(q, dq)
    assert C.shape == (3, 5, 2, 2)
    np.testing.assert_array_equal(C[2, 4], arm.coriolis(q[2, 4], dq))


def test_two_link_gravity_at_report_reference():
    """g(q_ref = [0.4, 0]) with the report's values (m1 = 2.5, m2 = 1.5, l = 0.4, g = 9.81).

    Closed form at q2 = 0: g1 = ((m1 + m2) l + m2 l) g cos(0.4) ~ 19.88 N m,
    g2 = m2 l g cos(0.4) ~ 5.42 N m; the report reads u1 ~ 20 and u2 ~ 5 N m at steady state.
    """
    arm = TwoLinkArm(m1=REPORT_M1, m2=REPORT_M2, l1=REPORT_L, l2=REPORT_L, g=REPORT_G)
    m1, m2, l, g = REPORT_M1, REPORT_M2, REPORT_L, REPORT_G
    expected = np.array([((m1 + m2) * l + m2 * l) * g * np.cos(0.4), m2 * l * g * np.cos(0.4)])
    np.testing.assert_allclose(arm.gravity(REPORT_Q_REF), expected, rtol=1e-14)
    np.testing.assert_allclose(arm.gravity(REPORT_Q_REF), [19.88, 5.42], atol=0.005)
    # The defaults are the report's values.
    assert arm == TwoLinkArm()


def test_two_link_potential_zero_horizontal_and_energy_closed_form():
    """Both links horizontal at rest: E = 0; straight up at rest: E = g (m1 l1 + m2 (l1 + l2))."""
    arm = TwoLinkArm(m1=2.0, m2=3.0, l1=0.5, l2=0.7, g=9.81)
    assert arm.energy([0.0, 0.0], [0.0, 0.0]) == 0.0
    np.testing.assert_allclose(
        arm.energy([np.pi / 2, 0.0], [0.0, 0.0]), 9.81 * (2.0 * 0.5 + 3.0 * 1.2), rtol=1e-14
    )
    # Straight out, spinning joint 1 only: T = 1/2 (m1 l1^2 + m2 (l1 + l2)^2) w^2.
    w = 1.3
    np.testing.assert_allclose(
        arm.energy([0.0, 0.0], [w, 0.0]), 0.5 * (2.0 * 0.25 + 3.0 * 1.44) * w * w, rtol=1e-14
    )


def test_two_link_D_scalar_means_D_times_identity():
    arm = TwoLinkArm(D=0.3)
    np.testing.assert_array_equal(arm.D, 0.3 * np.eye(2))
    assert arm == TwoLinkArm(D=[[0.3, 0.0], [0.0, 0.3]])
    assert hash(arm) == hash(TwoLinkArm(D=[[0.3, 0.0], [0.0, 0.3]]))


def test_two_link_D_matrix_accepted_and_copied_read_only():
    D = np.array([[0.5, 0.1], [0.1, 0.2]])
    arm = TwoLinkArm(D=D)
    np.testing.assert_array_equal(arm.D, D)
    D[0, 0] = 99.0  # the caller's array is copied, not aliased
    assert arm.D[0, 0] == 0.5
    with pytest.raises(ValueError, match="read-only"):
        arm.D[0, 0] = 1.0
    # Singular PSD damping (eigenvalues 0 and 2) is allowed: D >= 0 in the report.
    TwoLinkArm(D=[[1.0, 1.0], [1.0, 1.0]])


@pytest.mark.parametrize(
    ("D", "match"),
    [
        ([[1.0, 0.5], [0.0, 1.0]], r"D must be symmetric positive semi-definite; it is not symmetric"),
        ([[1.0, 2.0], [2.0, 1.0]], r"D must be symmetric positive semi-definite; its eigenvalues are \[-1\.0, 3\.0\]"),
        (-0.5, r"D must be symmetric positive semi-definite; its eigenvalues are \[-0\.5, -0\.5\]"),
        ([[np.nan, 0.0], [0.0, 1.0]], r"D must be finite"),
    ],
)
def test_two_link_D_rejected(D, match):
    with pytest.raises(ParameterError, match=match):
        TwoLinkArm(D=D)


def test_two_link_D_wrong_shape_rejected():
    with pytest.raises(ShapeError, match=r"D must have shape \(2, 2\); got shape \(3, 3\)"):
        TwoLinkArm(D=np.eye(3))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"m1": 0.0}, r"m1 must be > 0; got 0\.0"),
        ({"m2": -1.5}, r"m2 must be > 0; got -1\.5"),
        ({"l1": 0.0}, r"l1 must be > 0"),
        ({"l2": np.inf}, r"l2 must be finite; got inf"),
        ({"m1": np.nan}, r"m1 must be finite; got nan"),
        ({"g": -9.81}, r"g must be >= 0; got -9\.81"),
        ({"m1": "heavy"}, r"m1 must be a real number; got 'heavy'"),
    ],
)
def test_two_link_bad_parameters_rejected(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        TwoLinkArm(**kwargs)


def test_two_link_replace_revalidates_and_equality():
    arm = TwoLinkArm()
    heavier = dataclasses.replace(arm, m1=3.0)
    assert heavier.m1 == 3.0 and heavier.m2 == arm.m2
    assert heavier != arm
    assert dataclasses.replace(heavier, m1=2.5) == arm
    assert hash(dataclasses.replace(heavier, m1=2.5)) == hash(arm)
    with pytest.raises(ParameterError, match=r"m1 must be > 0"):
        dataclasses.replace(arm, m1=-1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        arm.m1 = 1.0  # type: ignore[misc]


def test_two_link_equality_is_numerical_for_signed_zero():
    """D = 0.0 and D = -0.0 are the same (zero) damping matrix, so the plants must be equal.

    ``ScalarArm(p3=0.0) == ScalarArm(p3=-0.0)`` holds (float fields), and value equality of
    arrays (``np.array_equal``) treats -0.0 == 0.0; comparing ``tobytes()`` alone would not,
    in which the sign bit differs (the declarations compare ``(v + 0.0).tobytes()``: lasalle.declare.base).
    """
    assert ScalarArm(p3=0.0) == ScalarArm(p3=-0.0)
    a, b = TwoLinkArm(D=0.0), TwoLinkArm(D=-0.0)
    assert np.array_equal(a.D, b.D)
    assert a == b, "TwoLinkArm(D=0.0) != TwoLinkArm(D=-0.0): the key compares bytes, not values"
    assert hash(a) == hash(b)


# ---------------------------------------------------------------------------------------------
# ScalarArm
# ---------------------------------------------------------------------------------------------
scalar_params = st.tuples(_floats(0.5, 10.0), _floats(-0.99, 0.99)).map(
    lambda t: {"p1": t[0], "p3": t[1] * t[0] / 2.0}  # |p3| < p1 / 2
)


@SETTINGS
@given(params=scalar_params, q=_floats(-7.0, 7.0), dq=_floats(-5.0, 5.0))
def test_scalar_arm_mass_and_coriolis_closed_forms(params, q, dq):
    """Report, section II.A: m(q) = p1 + 2 p3 cos q, c(q, dq) = -p3 sin(q) dq (rtol 1e-14)."""
    arm = ScalarArm(**params)
    p1, p3 = params["p1"], params["p3"]
    np.testing.assert_allclose(arm.mass(q), p1 + 2 * p3 * np.cos(q), rtol=1e-14)
    np.testing.assert_allclose(arm.coriolis(q, dq), -p3 * np.sin(q) * dq, rtol=1e-14, atol=1e-300)
    assert arm.mass(q) > 0.0


@SETTINGS
@given(params=scalar_params, q=_floats(-7.0, 7.0), dq=_floats(-5.0, 5.0))
def test_scalar_arm_coriolis_is_the_lagrangian_one(params, q, dq):
    """For T = 1/2 m(q) dq^2 the Euler-Lagrange equation gives c(q, dq) = 1/2 m'(q) dq.

    m'(q) by central difference of ``mass`` (h = 1e-6); error < 1e-8 relative to p3 |dq|.
    """
    arm = ScalarArm(**params)
    h = 1e-6
    dm = (arm.mass(q + h) - arm.mass(q - h)) / (2 * h)
    np.testing.assert_allclose(arm.coriolis(q, dq), 0.5 * dm * dq, atol=1e-8 * (abs(params["p3"]) + 1.0) * abs(dq))


@SETTINGS
@given(params=scalar_params, x=_vec(3, -5.0, 5.0), tau=_floats(-10.0, 10.0))
def test_scalar_arm_dynamics_closed_form(params, x, tau):
    """f = [dq, (xi + p3 sin(q) dq^2) / (p1 + 2 p3 cos q), tau] (report: m ddq + c dq = xi, xi_dot = tau)."""
    arm = ScalarArm(**params)
    q, dq, xi = x
    p1, p3 = params["p1"], params["p3"]
    expected = [dq, (xi + p3 * np.sin(q) * dq * dq) / (p1 + 2 * p3 * np.cos(q)), tau]
    f = arm.dynamics(x, [tau])
    assert f.shape == (3,)
    assert f[0] == dq and f[2] == tau
    np.testing.assert_allclose(f[1], expected[1], rtol=1e-12, atol=1e-12 * (abs(xi) + abs(p3) * dq * dq) / p1)


@SETTINGS
@given(params=scalar_params, x=_vec(3, -5.0, 5.0))
def test_scalar_arm_energy_balance(params, x):
    """dE/dt = dq xi with E = 1/2 m(q) dq^2 (xi is the joint torque); central difference along f."""
    arm = ScalarArm(**params)
    f = arm.dynamics(x, [0.0])
    nf = float(np.linalg.norm(f))
    if nf == 0.0:
        return
    s = 1e-5 / nf

    def E(y):
        return float(arm.energy(y[0], y[1]))

    numeric = (E(x + s * f) - E(x - s * f)) / (2 * s)
    np.testing.assert_allclose(numeric, x[1] * x[2], rtol=1e-6, atol=1e-6 * nf * (1.0 + E(x)))


@pytest.mark.parametrize("batch", [(), (1,), (4, 3)])
def test_scalar_arm_batch_shapes(batch):
    rng = np.random.default_rng(1)
    arm = ScalarArm()
    x = rng.uniform(-2, 2, batch + (3,))
    u = rng.uniform(-2, 2, batch + (1,))
    f = arm.dynamics(x, u)
    assert f.shape == batch + (3,)
    assert arm.mass(x[..., 0]).shape == batch
    assert arm.coriolis(x[..., 0], x[..., 1]).shape == batch
    assert arm.energy(x[..., 0], x[..., 1]).shape == batch
    for idx in np.ndindex(*batch):
        np.testing.assert_array_equal(f[idx], arm.dynamics(x[idx], u[idx]))


@pytest.mark.parametrize(("p1", "p3"), [(1.0, 0.5), (1.0, -0.5), (1.0, 0.6), (0.0, 0.0), (-1.0, 0.1)])
def test_scalar_arm_p1_must_exceed_2_abs_p3(p1, p3):
    """m(q) = p1 + 2 p3 cos q reaches p1 - 2|p3|; it must stay > 0 for every q."""
    with pytest.raises(ParameterError, match=r"p1 must exceed 2\|p3\|"):
        ScalarArm(p1=p1, p3=p3)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"p1": np.inf}, r"p1 must be finite; got inf"), ({"p3": np.nan}, r"p3 must be finite; got nan"),
     ({"p1": None}, r"p1 must be a real number; got None")],
)
def test_scalar_arm_non_finite_rejected(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        ScalarArm(**kwargs)


def test_scalar_arm_boundary_just_inside_accepted():
    """p1 = 2|p3| + tiny is valid; m(pi) = p1 - 2 p3 is then tiny but positive."""
    arm = ScalarArm(p1=1.0 + 1e-9, p3=0.5)
    assert arm.mass(np.pi) > 0.0


# ---------------------------------------------------------------------------------------------
# RigidBody
# ---------------------------------------------------------------------------------------------
def _spd3():
    """Random SPD 3x3: A A^T + 0.5 I, A entries in [-3, 3]; symmetrised exactly."""
    def build(a):
        A = a.reshape(3, 3)
        J = A @ A.T + 0.5 * np.eye(3)
        return 0.5 * (J + J.T)
    return _vec(9, -3.0, 3.0).map(build)


kinematics_sets = st.sampled_from([ReportRodrigues(), Gibbs(), MRP(), MRP(shadow=False)])


def test_rigid_body_default_J_is_the_report_matrix():
    """Report, section III.C."""
    np.testing.assert_array_equal(RigidBody().J, REPORT_J)
    assert isinstance(RigidBody().kinematics, ReportRodrigues)


@pytest.mark.parametrize(
    ("J", "match"),
    [
        (np.diag([1.0, 2.0, -1.0]), r"J must be symmetric positive definite; its eigenvalues are \[-1\.0, 1\.0, 2\.0\]"),
        (np.diag([1.0, 0.0, 2.0]), r"J must be symmetric positive definite; its eigenvalues are \[0\.0, 1\.0, 2\.0\]"),
        ([[20.85, 1.2, 0.9], [1.2, 17.85, 1.4], [0.9, -1.4, 15.85]],
         r"J must be symmetric positive definite; it is not symmetric: \[\[20\.85, 1\.2, 0\.9\]"),
        (np.full((3, 3), np.nan), r"J must be finite"),
    ],
)
def test_rigid_body_bad_J_rejected(J, match):
    with pytest.raises(ParameterError, match=match):
        RigidBody(J=J)


def test_rigid_body_J_wrong_shape_rejected():
    with pytest.raises(ShapeError, match=r"J must have shape \(3, 3\); got shape \(2, 2\)"):
        RigidBody(J=np.eye(2))


def test_rigid_body_scalar_J_means_isotropic():
    np.testing.assert_array_equal(RigidBody(J=4.0).J, 4.0 * np.eye(3))


@pytest.mark.parametrize("bad", ["mrp", None, 2])
def test_rigid_body_kinematics_must_be_a_parameter_set(bad):
    with pytest.raises(ParameterError, match=r"kinematics must be an attitude parameter set"):
        RigidBody(kinematics=bad)


@pytest.mark.parametrize("cls", [MRP, Gibbs])
def test_rigid_body_kinematics_class_instead_of_instance_rejected(cls):
    """Passing the class (``MRP``) instead of an instance (``MRP()``) must fail at construction.

    KNOWN SRC BUG (src/lasalle/plants/rigid_body.py, RigidBody.__post_init__): the
    runtime-checkable Protocol check ``isinstance(MRP, AttitudeParameters)`` is True for the
    class object (it has every attribute), so the body is built and only fails later, e.g.
    ``RigidBody(kinematics=MRP).H(np.zeros(3))`` -> TypeError: MRP.H() missing 'rho'.
    """
    with pytest.raises(ParameterError, match=r"kinematics must be an attitude parameter set"):
        RigidBody(kinematics=cls)


@SETTINGS
@given(J=_spd3(), kin=kinematics_sets, x=_vec(6, -2.0, 2.0), u=_vec(3, -10.0, 10.0))
def test_rigid_body_euler_equation(J, kin, x, u):
    """``J omega_dot = -omega x J omega + u`` (numpy.cross) and ``rho_dot = H(rho) omega``.

    Tolerance 1e-11 relative to the largest term; J is well conditioned (eigenvalues >= 0.5).
    """
    body = RigidBody(J=J, kinematics=kin)
    rho, w = x[:3], x[3:]
    f = body.dynamics(x, u)
    rhs = -np.cross(w, J @ w) + u
    scale = max(float(np.max(np.abs(u))), float(np.max(np.abs(np.cross(w, J @ w)))), 1.0)
    np.testing.assert_allclose(J @ f[3:], rhs, rtol=0, atol=1e-11 * scale * np.linalg.cond(J))
    np.testing.assert_allclose(f[:3], kin.H(rho) @ w, rtol=1e-13, atol=1e-13 * (1 + rho @ rho) * np.abs(w).max())


@SETTINGS
@given(J=_spd3(), x=_vec(6, -2.0, 2.0), u=_vec(3, -10.0, 10.0))
def test_rigid_body_gyroscopic_term_does_no_work(J, x, u):
    """``omega^T J omega_dot = omega^T u``: the gyroscopic torque is orthogonal to omega, so
    d/dt(1/2 omega^T J omega) = omega^T u (energy changes only through u)."""
    body = RigidBody(J=J)
    w = x[3:]
    f = body.dynamics(x, u)
    scale = np.linalg.norm(w) * (np.linalg.norm(u) + np.linalg.norm(J @ w) * np.linalg.norm(w) + 1.0)
    np.testing.assert_allclose(w @ (J @ f[3:]), w @ u, rtol=0, atol=1e-11 * scale * np.linalg.cond(J))
    # With u = 0 the rate of kinetic energy is zero.
    f0 = body.dynamics(x, np.zeros(3))
    np.testing.assert_allclose(w @ (J @ f0[3:]), 0.0, atol=1e-11 * scale * np.linalg.cond(J))


@SETTINGS
@given(J=_spd3(), w=_vec(3, -3.0, 3.0))
def test_rigid_body_energy_closed_form(J, w):
    """``energy`` = 1/2 omega^T J omega (rtol 1e-13)."""
    np.testing.assert_allclose(RigidBody(J=J).energy(w), 0.5 * w @ J @ w, rtol=1e-13, atol=1e-300)


def test_rigid_body_report_initial_state_rates():
    """At the report's x(0) with u = 0 the Euler equation matches the closed form (rtol 1e-13).

    rho(0) = [-0.02, 0, 0.045], omega(0) = [0.004, -0.007, 0.017] rad/s (report, III.C).
    """
    body = RigidBody()
    rho, w = np.array([-0.02, 0.0, 0.045]), np.array([0.004, -0.007, 0.017])
    f = body.dynamics(np.concatenate([rho, w]), np.zeros(3))
    np.testing.assert_allclose(f[3:], np.linalg.solve(REPORT_J, -np.cross(w, REPORT_J @ w)), rtol=1e-12)
    H = np.eye(3) + np.array([[0, -rho[2], rho[1]], [rho[2], 0, -rho[0]], [-rho[1], rho[0], 0]]) + np.outer(rho, rho)
    np.testing.assert_allclose(f[:3], H @ w, rtol=1e-14)


@pytest.mark.parametrize("batch", [(), (1,), (2, 3)])
def test_rigid_body_batch_shapes(batch):
    rng = np.random.default_rng(2)
    body = RigidBody(kinematics=MRP())
    x = rng.uniform(-1, 1, batch + (6,))
    u = rng.uniform(-1, 1, batch + (3,))
    f = body.dynamics(x, u)
    assert f.shape == batch + (6,)
    assert body.energy(x[..., 3:]).shape == batch
    assert body.H(x[..., :3]).shape == batch + (3, 3)
    assert body.rotation_matrix(x[..., :3]).shape == batch + (3, 3)
    for idx in np.ndindex(*batch):
        np.testing.assert_array_equal(f[idx], body.dynamics(x[idx], u[idx]))


def test_rigid_body_equality_and_replace():
    a = RigidBody(kinematics=MRP())
    assert a == RigidBody(J=REPORT_J.tolist(), kinematics=MRP())
    assert hash(a) == hash(RigidBody(J=REPORT_J.tolist(), kinematics=MRP()))
    assert a != RigidBody(kinematics=Gibbs())
    b = dataclasses.replace(a, J=np.eye(3))
    np.testing.assert_array_equal(b.J, np.eye(3))
    assert b.kinematics == MRP()
    with pytest.raises(ParameterError, match=r"J must be symmetric positive definite"):
        dataclasses.replace(a, J=-np.eye(3))


@pytest.mark.parametrize("plant", [TwoLinkArm(), ScalarArm(), RigidBody()], ids=lambda p: type(p).__name__)
def test_every_state_and_input_has_a_unit(plant):
    assert len(plant.state_units) == len(plant.state_names) == plant.n_states
    assert len(plant.input_units) == len(plant.input_names) == plant.n_inputs
    assert all(isinstance(u, str) and u for u in plant.state_units + plant.input_units)
