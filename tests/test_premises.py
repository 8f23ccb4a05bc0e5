"""Tests of the stability premises and the conclusion (lasalle.verify.premises).

The closed loops are written here with SymPy by hand, independently of lasalle's system
declarations (which are being refactored):

* the two-link arm with point masses m1 = 2.5, m2 = 1.5 kg, l1 = l2 = 0.4 m, g = 9.81, under
  ``u = g(q) - Kp e - k1 tanh(dq) [- D dq]`` with ``Kp = 10 I``, ``q_ref = (0.4, 0)``, and
  ``V = dq^T M dq / 2 + e^T Kp e / 2``;
* the rigid body with Gibbs parameters, ``H = (I + [rho]x + rho rho^T)/2``,
  ``W = k1 ln(1 + rho^T rho)``, ``u = -k2 tanh(omega) - H^T grad W``, ``V = W + omega^T J omega/2``;
* the scalar arm with an integrator under the Lyapunov backstepping law,
  ``V1 = (e^2 + dq^2 + z^2)/2``, ``z = xi - k0(q, dq)``, ``V1_dot = -dq^2 - k z^2``;
* small systems whose answers are known by hand (stated at each test).

Oracles: closed forms by hand (equilibria, limits along rays), exact rational arithmetic
(``fractions.Fraction``) and SymPy at 50 digits for re-checking every counterexample.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction

import pytest
import sympy as sp

from lasalle.errors import ParameterError, ShapeError
from lasalle.verify.certificate import Box
from lasalle.verify.interval import Status, certify_level_set, prove_nonpositive
from lasalle.verify.premises import (
    Conclusion,
    Premises,
    Scope,
    conclude,
    invariance,
    positive_definite,
    radially_unbounded,
)
from lasalle.verify.rules import decompose

x, y = sp.symbols("x y", real=True)


# ---------------------------------------------------------------------------------------------
# Closed loops written by hand
# ---------------------------------------------------------------------------------------------


@functools.cache
def two_link(damping: bool = False):
    """``(states, f, V, V_dot simplified, x*, gains)`` of the two-link arm under PassivityArm."""
    q1, q2, dq1, dq2 = X = sp.symbols("q1 q2 dq1 dq2", real=True)
    k1 = sp.Symbol("k1", positive=True)
    m1, m2, l1, l2 = sp.Rational(5, 2), sp.Rational(3, 2), sp.Rational(2, 5), sp.Rational(2, 5)
    g = sp.Rational(981, 100)
    p1, p2, p3 = m1 * l1**2 + m2 * (l1**2 + l2**2), m2 * l2**2, m2 * l1 * l2
    M = sp.Matrix([[p1 + 2 * p3 * sp.cos(q2), p2 + p3 * sp.cos(q2)], [p2 + p3 * sp.cos(q2), p2]])
    h = -p3 * sp.sin(q2)
    C = sp.Matrix([[h * dq2, h * (dq1 + dq2)], [-h * dq1, 0]])
    G = sp.Matrix([(m1 + m2) * g * l1 * sp.cos(q1) + m2 * g * l2 * sp.cos(q1 + q2), m2 * g * l2 * sp.cos(q1 + q2)])
    Kp = 10 * sp.eye(2)
    e = sp.Matrix([q1 - sp.Rational(2, 5), q2])
    dq = sp.Matrix([dq1, dq2])
    u = G - Kp * e - k1 * dq.applyfunc(sp.tanh)
    if damping:
        u = u - sp.Matrix([[2, sp.Rational(1, 2)], [sp.Rational(1, 2), 1]]) * dq
    ddq = M.LUsolve(u - C * dq - G)
    f = (dq1, dq2, ddq[0], ddq[1])
    V = (dq.T * M * dq)[0] / 2 + (e.T * Kp * e)[0] / 2
    V_dot = decompose(sum(sp.diff(V, s) * fs for s, fs in zip(X, f)), X)
    assert V_dot.proven  # the rules of lasalle.verify.rules show it (tested in test_verify.py)
    return X, f, V, V_dot.expr, (sp.Rational(2, 5), 0, 0, 0), {k1: 1.0}


@functools.cache
def rigid_body():
    """The rigid body with Gibbs parameters and the derived law."""
    rho = sp.Matrix(sp.symbols("rho1 rho2 rho3", real=True))
    w = sp.Matrix(sp.symbols("omega1 omega2 omega3", real=True))
    k1, k2 = sp.symbols("k1 k2", positive=True)
    J = sp.Matrix([[20, 1, 0], [1, 17, sp.Rational(1, 2)], [0, sp.Rational(1, 2), 15]])

    def cross(a):
        return sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])

    H = (sp.eye(3) + cross(rho) + rho * rho.T) / 2
    W = k1 * sp.log(1 + (rho.T * rho)[0])
    u = -k2 * w.applyfunc(sp.tanh) - H.T * sp.Matrix([sp.diff(W, r) for r in rho])
    X = (*rho, *w)
    f = (*(H * w), *(J.inv() * (u - cross(w) * J * w)))
    V = W + (w.T * J * w)[0] / 2
    V_dot = decompose(sum(sp.diff(V, s) * fs for s, fs in zip(X, f)), X)
    assert V_dot.proven
    return X, f, V, V_dot.expr, (0,) * 6, {k1: 1.0, k2: 1.0}


@functools.cache
def backstepping():
    """The scalar arm with an integrator under the Lyapunov backstepping law; and ``z``'s definition."""
    q, dq, xi = X = sp.symbols("q dq xi", real=True)
    k = sp.Symbol("k", positive=True)
    p1, p3, qr = sp.Rational(3473, 1000), sp.Rational(242, 1000), sp.Rational(3, 10)
    m = p1 + 2 * p3 * sp.cos(q)
    c = -p3 * sp.sin(q) * dq
    ddq = (xi - c * dq) / m
    k0 = c * dq + m * (qr - q - dq)
    z_def = xi - k0
    tau = sp.diff(k0, q) * dq + sp.diff(k0, dq) * ddq - dq / m - k * z_def
    f = (dq, ddq, tau)
    V = ((q - qr) ** 2 + dq**2 + z_def**2) / 2
    V_dot = sum(sp.diff(V, s) * fs for s, fs in zip(X, f))
    z = sp.Symbol("z", real=True)
    return X, f, V, V_dot, (qr, 0, 0), {k: 1.0}, z, z_def


@functools.cache
def flexible_joint():
    """Spong's flexible joint under motor PD with gravity feedforward (examples/flexible_joint.py),
    in the coordinates ``(q1, h2 = q2 - q2_d, dq1, dq2)`` where ``x* = (q1_d, 0, 0, 0)`` is exact.

    ``I q1'' = -MgL sin q1 - k (q1 - q2)``, ``J q2'' = k (q1 - q2) + u``, ``u = -kp (q2 - q2_d) - kd q2'
    + MgL sin q1_d``, ``q2_d = q1_d + MgL sin(q1_d) / k``; ``I = 1/4``, ``J = 1/10``, ``MgL = 981/200``,
    ``k = 100``, ``q1_d = 4/5``; ``kp = 50``, ``kd = 5``.  ``V`` is the energy plus the P term's
    potential minus the feedforward's, 0 at x*; ``V_dot = -kd dq2^2`` (by hand, the docstring)."""
    q1, h2, dq1, dq2 = X = sp.symbols("q1 h2 dq1 dq2", real=True)
    kp, kd = sp.symbols("kp kd", positive=True)
    I, J, MgL, k, q1d = sp.Rational(1, 4), sp.Rational(1, 10), sp.Rational(981, 200), 100, sp.Rational(4, 5)
    q2d = q1d + MgL * sp.sin(q1d) / k
    q2 = h2 + q2d
    u = -kp * h2 - kd * dq2 + MgL * sp.sin(q1d)
    f = (dq1, dq2, (-MgL * sp.sin(q1) - k * (q1 - q2)) / I, (k * (q1 - q2) + u) / J)
    energy = I * dq1**2 / 2 + J * dq2**2 / 2 + k * (q1 - q2) ** 2 / 2 + MgL * (1 - sp.cos(q1))
    at_rest = k * (q1d - q2d) ** 2 / 2 + MgL * (1 - sp.cos(q1d))
    V = energy - at_rest + kp * h2**2 / 2 - MgL * sp.sin(q1d) * h2
    return X, f, V, -kd * dq2**2, (q1d, 0, 0, 0), {kp: 50.0, kd: 5.0}


def V_at(V, states, point) -> sp.Float:
    """Independent re-check: V at exact rational coordinates, 50 digits (SymPy / mpmath)."""
    return sp.N(V.xreplace({s: sp.Rational(str(Fraction(p))) for s, p in zip(states, point)}), 50)


# ---------------------------------------------------------------------------------------------
# V positive definite
# ---------------------------------------------------------------------------------------------


def test_two_link_V_positive_definite_globally():
    X, _, V, _, xs, gains = two_link()
    r = positive_definite(X, V, xs, values=gains)
    assert r.status is Status.PROVEN and r.scope is Scope.GLOBAL and r.local is Status.PROVEN
    assert "leading principal minors" in r.argument and "bounded sum" in r.argument


def test_rigid_body_V_positive_definite_for_every_gain():
    X, _, V, _, xs, gains = rigid_body()
    r = positive_definite(X, V, xs, values=gains)
    assert r.status is Status.PROVEN and r.scope is Scope.GLOBAL
    assert "for every positive value of the gains" in r.argument and "log" in r.argument


def test_backstepping_V_positive_definite_in_z_coordinates_and_only_locally_without():
    X, _, V, _, xs, gains, z, z_def = backstepping()
    r = positive_definite(X, V, xs, values=gains, aux={z: z_def})
    assert r.status is Status.PROVEN and r.scope is Scope.GLOBAL and "in the coordinates z =" in r.argument
    # in (q, dq, xi) the degree-two coefficients depend on dq and q: only the Hessian at x* shows it
    r = positive_definite(X, V, xs, values=gains)
    assert r.status is Status.PROVEN and r.scope is Scope.LOCAL


def test_V_with_a_sign_error_is_refuted_with_a_state_where_V_is_negative():
    X, _, V, _, xs, gains = two_link()
    bad = V - 10 * ((X[0] - sp.Rational(2, 5)) ** 2 + X[1] ** 2)  # potential energy with the wrong sign
    r = positive_definite(X, bad, xs, values=gains)
    assert r.status is Status.REFUTED and r.local is Status.REFUTED
    w = r.counterexample
    assert w is not None and w.enclosure[1] < 0
    assert V_at(bad, X, w.exact) < 0  # re-checked independently
    assert any(abs(a - b) > 0 for a, b in zip(w.x, (0.4, 0, 0, 0)))


def test_semidefinite_V_without_potential_energy_is_refuted():
    """``V = dq^T M dq / 2`` does not depend on q1: V = 0 at (q1 != q_ref, q2 = 0, dq = 0)."""
    X, _, V, _, xs, gains = two_link()
    kinetic = sp.expand(V - 5 * ((X[0] - sp.Rational(2, 5)) ** 2 + X[1] ** 2))
    r = positive_definite(X, kinetic, xs, values=gains)
    assert r.status is Status.REFUTED and "does not depend on q1" in r.argument
    assert V_at(kinetic, X, r.counterexample.exact) == 0 and r.counterexample.x[0] != 0.4


def test_semidefinite_V_vanishing_on_a_line_is_refuted_exactly():
    """``(x - y)^2`` vanishes on x = y: the search rounds a near-zero to an exact zero."""
    r = positive_definite((x, y), (x - y) ** 2, (0, 0))
    assert r.status is Status.REFUTED
    a, b = (Fraction(s) for s in r.counterexample.exact)
    assert a == b != 0


def test_V_positive_on_a_box_only():
    """``x^2 - x^4 > 0`` for 0 < |x| < 1: proven on |x| <= 0.5, refuted on |x| <= 2."""
    r = positive_definite((x,), x**2 - x**4, (0,), box=[(-0.5, 0.5)])
    assert r.status is Status.PROVEN and r.scope is Scope.BOX and r.box_proof is not None
    r = positive_definite((x,), x**2 - x**4, (0,), box=[(-2, 2)])
    assert r.status is Status.REFUTED
    v = Fraction(r.counterexample.exact[0])
    assert abs(v) >= 1 and v**2 - v**4 <= 0  # exact rational re-check


def test_V_not_zero_at_the_equilibrium_is_refuted():
    r = positive_definite((x,), x**2 + 1, (0,))
    assert r.status is Status.REFUTED and "is not 0" in r.argument


# ---------------------------------------------------------------------------------------------
# V radially unbounded
# ---------------------------------------------------------------------------------------------


def test_two_link_and_rigid_body_V_radially_unbounded():
    X, _, V, _, xs, gains = two_link()
    assert radially_unbounded(X, V, xs, values=gains).status is Status.PROVEN
    X, _, V, _, xs, gains = rigid_body()
    r = radially_unbounded(X, V, xs, values=gains)
    # k1 ln(1 + rho^T rho) grows only logarithmically, and is still radially unbounded
    assert r.status is Status.PROVEN and "grows without bound" in r.argument


def test_backstepping_V_radially_unbounded_in_z_coordinates():
    X, _, V, _, xs, gains, z, z_def = backstepping()
    assert radially_unbounded(X, V, xs, values=gains, aux={z: z_def}).status is Status.PROVEN


@pytest.mark.parametrize(
    "V, direction, limit",
    [
        (sp.tanh(x) ** 2 + y**2, (1.0, 0.0), "1"),  # tanh(t)^2 -> 1
        (y**2 / 2 + 1 - sp.cos(x), (1.0, 0.0), "AccumBounds(0, 2)"),  # the pendulum's energy
        (x**2 + y**2 / (1 + y**2), (0.0, 1.0), "1"),
    ],
)
def test_V_bounded_along_a_ray_is_not_radially_unbounded(V, direction, limit):
    r = radially_unbounded((x, y), V, (0, 0))
    assert r.status is Status.REFUTED
    assert r.direction == direction and r.limit == limit


def test_flexible_joint_V_radially_unbounded_by_a_dominant_quadratic_part():
    """V = a positive definite quadratic form in (q1 - q2, q2, dq) + MgL (1 - cos q1) (bounded) + a
    term linear in q2: the quadratic part dominates.  Independent check of the rule's P: the
    degree-two part is 1/8 dq1^2 + 1/20 dq2^2 + 50 (q1 - q2)^2 + 25 h2^2, so P = [[50, -50], [-50,
    75]] in (q1 - 4/5, h2), with leading minors 50 and 1250 > 0."""
    X, _, V, _, xs, gains = flexible_joint()
    r = radially_unbounded(X, V, xs, values=gains)
    assert r.status is Status.PROVEN
    assert "dominates" in r.argument and "[[50, -50, 0, 0], [-50, 75, 0, 0]" in r.argument


@pytest.mark.parametrize(
    "V",
    [
        x**2 + y**2 + sp.tanh(x * y) - 3 * x * sp.sin(y),  # bounded term, linear term with a bounded coefficient
        x**2 + y**2 + x * y * sp.cos(x) + 5 * y,  # P(x) = [[1, cos(x)/2], [cos(x)/2, 1]] >= I/2
        sp.log(sp.cosh(x)) + x**2 / 2 + y**2,  # not bounded terms, but strongly convex: Hessian in [[1, 2], 0; 0, 2]
    ],
)
def test_V_with_a_dominant_quadratic_part_or_strongly_convex_is_radially_unbounded(V):
    assert radially_unbounded((x, y), V, (0, 0)).status is Status.PROVEN


@pytest.mark.parametrize(
    "V",
    [
        # the quadratic part misses y; V = 1 - cos(t) along the y axis (refuted there)
        x**2 + (1 - sp.cos(y)),
        # P(x) = [[1, -cos x], [-cos x, 1]] is only semidefinite at cos x = 1, and indeed
        # V(2 pi k, 2 pi k) = 0 for every k: V is not radially unbounded (no ray shows it)
        x**2 - 2 * x * y * sp.cos(x) + y**2,
    ],
)
def test_V_with_a_bounded_term_but_no_dominant_quadratic_part_is_not_proven(V):
    assert radially_unbounded((x, y), V, (0, 0)).status is not Status.PROVEN


# ---------------------------------------------------------------------------------------------
# LaSalle's invariance step
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("damping", [False, True])
def test_two_link_invariance_E_is_dq_zero(damping):
    X, f, _, V_dot, xs, gains = two_link(damping)
    r = invariance(X, f, V_dot, xs, values=gains)
    assert r.status is Status.PROVEN
    assert r.E == ("dq1 = 0, dq2 = 0",)
    assert "d/dt along f" in r.chain[-1] and r.chain[-1].endswith("x = x* = (2/5, 0, 0, 0)")


def test_rigid_body_invariance_E_is_omega_zero():
    X, f, _, V_dot, xs, gains = rigid_body()
    r = invariance(X, f, V_dot, xs, values=gains)
    assert r.status is Status.PROVEN and r.E == ("omega1 = 0, omega2 = 0, omega3 = 0",)


def test_backstepping_invariance_with_z_and_unknown_without():
    X, f, _, V_dot, xs, gains, z, z_def = backstepping()
    k = next(iter(gains))
    r = invariance(X, f, -X[1] ** 2 - k * z**2, xs, values=gains, aux={z: z_def})
    assert r.status is Status.PROVEN and r.E == ("dq = 0, z = 0",)
    # expanded in (q, dq, xi) the rate is not a sum of terms <= 0: E is not computed, and the
    # search finds no other equilibrium (there is none: f = 0 forces dq = 0, xi = 0, z = 0, q = q_r)
    r = invariance(X, f, sp.expand(V_dot), xs, values=gains, starts=8)
    assert r.status is Status.UNKNOWN


def test_second_equilibrium_in_E_refutes_invariance_exactly():
    """``x' = y, y' = -x + x^3 - y``, V_dot = -y^2: E = {y = 0} holds the equilibria (+-1, 0)."""
    f = (y, -x + x**3 - y)
    r = invariance((x, y), f, -y**2, (0, 0))
    assert r.status is Status.REFUTED
    assert r.invariant.radius == 0 and r.invariant.x in ((1.0, 0.0), (-1.0, 0.0))


def test_second_equilibrium_certified_by_krawczyk():
    """``y' = 2 sin x - x - y``: the equilibria x = 2 sin x (x ~ 1.8955) are not closed forms."""
    f = (y, 2 * sp.sin(x) - x - y)
    r = invariance((x, y), f, -y**2, (0, 0), starts=16)
    assert r.status is Status.REFUTED and "Krawczyk" in r.invariant.how
    xe, ye = r.invariant.x
    # the zero lies within radius of the reported point; |d/dx (2 sin x - x)| <= 3 bounds the residual
    assert abs(2 * math.sin(xe) - xe) <= 3 * r.invariant.radius + 1e-15 and abs(ye) <= r.invariant.radius
    assert 1.89 < abs(xe) < 1.90


def test_pendulum_invariance_refuted_at_pi():
    r = invariance((x, y), (y, -sp.sin(x) - y), -y**2, (0, 0), starts=16)
    assert r.status is Status.REFUTED and abs(abs(r.invariant.x[0]) - math.pi) < 1e-12


def test_flexible_joint_invariance_by_a_residual_equation_with_one_root():
    """On E = {dq2 = 0}: q1 = q1_d + (1 + kp/k) h2 and dq1 = 0 by the linear steps, then ddq1 = 0 leaves
    g(h2) = 200 kp h2 + 981 sin(q1_d + 3 h2/2) - 981 sin(q1_d) = 0 (kp = 50), whose derivative
    10000 + 1471.5 cos(.) lies in [8528.5, 11471.5] on all of R (by hand): h2 = 0 is its only root."""
    X, f, _, V_dot, xs, gains = flexible_joint()
    r = invariance(X, f, V_dot, xs, values=gains)
    assert r.status is Status.PROVEN and r.scope is Scope.GLOBAL
    assert r.E == ("dq2 = 0",)
    assert "lies in [8528.5, 11471.5] for every real h2" in r.chain[-1]
    assert r.chain[-1].endswith("x = x* = (4/5, 0, 0, 0)")
    assert r.to_json()["scope"] == "global"


def test_residual_whose_derivative_changes_sign_is_not_claimed_unique():
    """``x' = y, y' = sin x - x/2 - y``, V_dot = -y^2: on E = {y = 0}, sin x - x/2 = 0, with the
    three roots 0 and +-1.8955 (derivative cos x - 1/2 of both signs): no uniqueness, globally or on
    the box; the search certifies the equilibrium at a root != 0 (Krawczyk) and refutes."""
    f = (y, sp.sin(x) - x / 2 - y)
    for scope in (Scope.GLOBAL, Scope.BOX):
        r = invariance((x, y), f, -y**2, (0, 0), box=[(-4, 4), (-4, 4)], scope=scope, starts=16)
        assert r.status is Status.REFUTED and r.scope is None
        assert 1.89 < abs(r.invariant.x[0]) < 1.90
        assert not any("x = 0" in line for line in r.chain)


def test_residual_with_one_root_on_the_box_only_shown_there():
    """``y' = -x/2 - sin x - y``: x/2 + sin x = 0 only at x = 0 (|x| = 2 |sin x| <= 2 < pi forces
    sin x and x of one sign), but the derivative 1/2 + cos x changes sign: no global claim by the
    rule; on the box [-4, 4] the bisection shows the one root (scope box)."""
    f = (y, -x / 2 - sp.sin(x) - y)
    r = invariance((x, y), f, -y**2, (0, 0), box=[(-4, 4), (-4, 4)], starts=16)
    assert r.status is Status.UNKNOWN
    r = invariance((x, y), f, -y**2, (0, 0), box=[(-4, 4), (-4, 4)], scope=Scope.BOX, starts=16)
    assert r.status is Status.PROVEN and r.scope is Scope.BOX and "(the box)" in r.chain[-1]
    with pytest.raises(ParameterError, match="needs the box"):
        invariance((x, y), f, -y**2, (0, 0), scope=Scope.BOX)


def test_invariance_input_errors():
    with pytest.raises(ShapeError, match="f needs one component per state"):
        invariance((x, y), (y,), -y**2, (0, 0))
    with pytest.raises(ParameterError, match="aux keys must be new symbols"):
        invariance((x, y), (y, -x), -y**2, (0, 0), aux={x: y})
    with pytest.raises(ShapeError, match="x_star needs one value per state"):
        positive_definite((x, y), x**2 + y**2, (0,))


# ---------------------------------------------------------------------------------------------
# The conclusion
# ---------------------------------------------------------------------------------------------

P, R, U = Status.PROVEN, Status.REFUTED, Status.UNKNOWN
G, B, LOC = Scope.GLOBAL, Scope.BOX, Scope.LOCAL
BOX = Box(names=("x",), lower=(-1.5,), upper=(1.5,))


@pytest.mark.parametrize(
    "premises, conclusion, theorem",
    [
        # Barbashin-Krasovskii-LaSalle: semidefinite V_dot, invariance
        (Premises(V_dot=P, V_dot_scope=G, V_positive=P, V_positive_scope=G, V_radially_unbounded=P, invariance=P),
         Conclusion.GLOBAL, "LaSalle"),
        # Barbashin-Krasovskii: V_dot < 0 away from x*, invariance not needed
        (Premises(V_dot=P, V_dot_scope=G, V_dot_strict=P, V_dot_strict_scope=G, V_positive=P, V_positive_scope=G,
                  V_radially_unbounded=P), Conclusion.GLOBAL, "Barbashin-Krasovskii"),
        # not radially unbounded: a certified level set instead
        (Premises(V_dot=P, V_dot_scope=G, V_positive=P, V_positive_scope=G, V_radially_unbounded=R, invariance=P,
                  region_c=0.5, region_box=BOX), Conclusion.REGION, "LaSalle"),
        (Premises(V_dot=P, V_dot_scope=B, V_positive=P, V_positive_scope=B, region_c=0.5, region_box=BOX,
                  region_strict=True), Conclusion.REGION, "Lyapunov"),
        # x' = -x + x^3 on |x| <= 1.5: V_dot > 0 somewhere in the box, V_dot < 0 on {V <= c}
        (Premises(V_dot=R, V_dot_scope=B, V_positive=P, V_positive_scope=G, region_c=0.5, region_box=BOX,
                  region_strict=True), Conclusion.REGION, "Lyapunov"),
        # a level set with V_dot <= 0 only needs the invariance step
        (Premises(V_dot=P, V_dot_scope=B, V_positive=P, V_positive_scope=B, invariance=U, region_c=0.5,
                  region_box=BOX), Conclusion.STABLE, "Lyapunov"),
        # no certified level: locally asymptotically stable
        (Premises(V_dot=P, V_dot_scope=G, V_positive=P, V_positive_scope=LOC, invariance=P),
         Conclusion.LOCAL, "LaSalle"),
        (Premises(V_dot=P, V_dot_scope=B, V_dot_strict=P, V_dot_strict_scope=B, V_positive=P, V_positive_scope=B,
                  region_c=0.0, region_box=BOX), Conclusion.LOCAL, "Lyapunov"),
        # invariance refuted: stable only
        (Premises(V_dot=P, V_dot_scope=G, V_positive=P, V_positive_scope=G, V_radially_unbounded=P, invariance=R),
         Conclusion.STABLE, "Lyapunov"),
        # a missing premise
        (Premises(V_dot=R, V_positive=P, V_positive_scope=G, V_radially_unbounded=P, invariance=P),
         Conclusion.NOT_SHOWN, None),
        (Premises(V_dot=P, V_dot_scope=G, V_positive=R, V_positive_scope=B), Conclusion.NOT_SHOWN, None),
        (Premises(V_dot=U, V_positive=P, V_positive_scope=G), Conclusion.NOT_SHOWN, None),
    ],
)
def test_conclude(premises, conclusion, theorem):
    s = conclude(premises)
    assert s.conclusion is conclusion
    if theorem is None:
        assert s.theorem is None and s.argument.startswith("No stability conclusion")
    else:
        assert theorem in s.theorem and theorem in s.argument
    assert "V positive definite:" in s.argument  # every premise's status is named
    if conclusion is Conclusion.REGION:
        assert s.c == 0.5 and s.box == BOX and "{V <= 0.5}" in s.argument
    # LaSalle's step is "not needed" exactly when the theorem used is Lyapunov's or Barbashin-Krasovskii's
    # with V_dot < 0 away from x*
    strict_used = conclusion in (Conclusion.GLOBAL, Conclusion.REGION, Conclusion.LOCAL) and "LaSalle" not in s.theorem
    assert s.invariance_needed is not strict_used


# ---------------------------------------------------------------------------------------------
# Premises to conclusion, end to end
# ---------------------------------------------------------------------------------------------


def test_two_link_globally_asymptotically_stable_by_lasalle():
    X, f, V, V_dot, xs, gains = two_link()
    box = [(0.4 - math.pi, 0.4 + math.pi), (-math.pi, math.pi), (-3, 3), (-3, 3)]
    strict = prove_nonpositive(X, V_dot, box, x_star=xs, values=gains, strict=True)
    assert strict.status is Status.REFUTED  # V_dot = 0 on dq = 0: only semidefinite
    s = conclude(Premises(
        V_dot=Status.PROVEN, V_dot_scope=Scope.GLOBAL,  # the term rules (decompose) showed it
        V_dot_strict=strict.status,
        V_positive=positive_definite(X, V, xs, values=gains).status, V_positive_scope=Scope.GLOBAL,
        V_radially_unbounded=radially_unbounded(X, V, xs, values=gains).status,
        invariance=invariance(X, f, V_dot, xs, values=gains).status,
    ))
    assert s.conclusion is Conclusion.GLOBAL and "LaSalle" in s.theorem


def test_scalar_cubic_system_asymptotically_stable_on_a_level_set():
    """``x' = -x + x^3``, V = x^2/2: V_dot = -x^2 + x^4 < 0 for 0 < |x| < 1, so the largest level
    set in |x| <= 1.5 is V < 1/2 (V = 1/2 at |x| = 1, where V_dot = 0)."""
    V, V_dot = x**2 / 2, -x**2 + x**4
    pd = positive_definite((x,), V, (0,))
    box = prove_nonpositive((x,), V_dot, [(-1.5, 1.5)], x_star=(0,), strict=True)
    assert box.status is Status.REFUTED  # V_dot > 0 for |x| > 1
    level = certify_level_set((x,), V, V_dot, [(-1.5, 1.5)], x_star=(0,), strict=True)
    s = conclude(Premises(
        V_dot=box.status, V_dot_scope=Scope.BOX, V_dot_strict=box.status, V_dot_strict_scope=Scope.BOX,
        V_positive=pd.status, V_positive_scope=pd.scope, V_radially_unbounded=Status.PROVEN,
        region_c=level.c, region_box=level.box, region_strict=level.strict,
    ))
    assert s.conclusion is Conclusion.REGION and s.theorem == "Lyapunov's direct method"
    assert 0.5 * (1 - 1e-3) <= s.c < 0.5  # rel_tol 1e-3 of certify_level_set; 1/2 itself is not certified
