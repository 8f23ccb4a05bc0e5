"""``lasalle.linearize``: the exact Jacobians of every declared system.

Oracles used here:

* central differences of the NumPy methods the simulator shares its formulas with
  (``plant.dynamics``, ``controller.u``), with Richardson's a-posteriori error estimate;
* the closed form of the two-link arm's linearised closed loop in the report's findings
  (``findings_two_link.closed_loop_matrix``: ``M(q_r) e'' + (D + k1 I) e' + Kp e = 0``) and its
  eigenvalues written out from the eigenvalues of ``M(q_r)``;
* closed forms written out by hand here: the pendulum of ``docs/systems.md``, Spong's flexible
  joint (``examples/flexible_joint.py``), the scalar arm and the rigid body at their equilibria;
* the error paths (a missing, non-finite, wrongly shaped or non-equilibrium point; a formula
  not differentiable at the point).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from _systems import SYSTEM_IDS, Pendulum, PendulumPassivity, every_system, flexible_joint

import lasalle as L
from lasalle import Input, Plant, State
from lasalle.report.findings_two_link import closed_loop_matrix

EPS = np.finfo(np.float64).eps


class Root(Plant):
    """x_dot = sqrt(x) + u: not differentiable at x = 0."""

    states = (State("x", "-"),)
    inputs = (Input("u", "-"),)

    @staticmethod
    def f(p, x, u):
        return np.sqrt(x[0]) + u[0]


@pytest.fixture(scope="module")
def flexible():
    return flexible_joint()


@pytest.fixture(scope="module", params=SYSTEM_IDS)
def system(request):
    return next(s for s in every_system() if s[0] == request.param)


def central_jacobian(fn, z, h):
    """``d fn / dz`` by central differences with steps ``h (k,)``: ``(len(fn(z)), k)``."""
    cols = []
    for j in range(z.size):
        e = np.zeros(z.size)
        e[j] = h[j]
        cols.append((np.asarray(fn(z + e)) - np.asarray(fn(z - e))) / (2.0 * h[j]))
    return np.stack(cols, axis=-1)


def assert_matches_central_differences(exact, fn, z, F):
    """``exact`` against central differences of ``fn`` at ``z``, within their error bound.

    Central differences with step ``h`` err by ``h^2 f'''/6 + O(h^4)`` (truncation) plus the
    rounding of the two evaluations over ``2h``.  Richardson's a-posteriori estimate bounds the
    truncation error of ``D(h/2)`` by ``|D(h) - D(h/2)| / 3`` (the ``h^2`` term shrinks 4-fold);
    each evaluation of ``f_i`` rounds within ``64 eps F_i``, ``F_i`` the size of its terms on the
    stencil: ``F`` (at the point) plus ``sum_j |exact_ij| (|z_j| + h_j)`` (so the rounding of
    ``D(h/2)`` is at most ``64 eps F_i / (h/2)``).  Twice their sum is the bound.
    """
    h = 1e-3 * np.maximum(1.0, np.abs(z))
    F = F + np.abs(exact) @ (np.abs(z) + h)
    d1, d2 = central_jacobian(fn, z, h), central_jacobian(fn, z, h / 2.0)
    bound = 2.0 * (np.abs(d1 - d2) / 3.0 + 64.0 * EPS * F[:, None] / (h[None, :] / 2.0))
    err = np.abs(d2 - exact)
    assert np.all(err <= bound), f"max error {np.max(err - bound)} over the bound; error {err}, bound {bound}"


def term_size(lin):
    """``F_i = sum_j |A_ij x_j| + sum_k |B_ik| (|u_k| + sum_j |K_kj x_j|) + |f0_i|``: the size of f_i's
    terms at the point (the largest terms are the held input, which cancels gravity, and the
    first-order terms)."""
    Kx = np.abs(lin.K) @ np.abs(lin.x) if lin.K is not None else 0.0
    return np.abs(lin.A) @ np.abs(lin.x) + np.abs(lin.B) @ (np.abs(lin.u) + Kx) + np.abs(lin.f0)


# ---------------------------------------------------------------------------------------------
# Central differences, every system
# ---------------------------------------------------------------------------------------------
def test_open_and_closed_loop_match_central_differences(system):
    _, plant, ctrl = system
    lin = L.linearize(plant, ctrl)
    x, u = lin.x, lin.u
    n = plant.n_states
    F = term_size(lin)
    assert_matches_central_differences(lin.A, lambda z: plant.dynamics(z, u), x, F)
    assert_matches_central_differences(lin.B, lambda v: plant.dynamics(x, v), u, F)
    assert_matches_central_differences(lin.A_cl, lambda z: plant.dynamics(z, ctrl.u(plant, z)), x, F)
    # the law's terms: the held input (and the first-order terms, added by the helper)
    assert_matches_central_differences(lin.K, lambda z: ctrl.u(plant, z), x, np.abs(u))
    # the equilibrium: f(x*, u*) = 0 to rounding, and u* is the law there
    np.testing.assert_array_equal(x, np.asarray(ctrl.equilibrium_state(plant)))
    np.testing.assert_allclose(u, ctrl.u(plant, x), rtol=8 * EPS, atol=8 * EPS * float(np.max(F, initial=0.0)))
    assert lin.A.shape == (n, n) and lin.B.shape == (n, plant.n_inputs) and lin.K.shape == (plant.n_inputs, n)
    assert lin.state_names == type(plant).state_names and lin.input_units == type(plant).input_units
    # A_cl = A + B K (the chain rule; both sides rounded, so within 4 eps of the terms' sizes)
    np.testing.assert_allclose(lin.A_cl, lin.A + lin.B @ lin.K, rtol=0,
                               atol=float(4 * EPS * np.max(np.abs(lin.A) + np.abs(lin.B) @ np.abs(lin.K))))
    # grad V at x* vanishes: x* is the minimum of V for every design here
    np.testing.assert_allclose(lin.grad_V, 0.0, atol=1e-12)


def test_the_closed_loops_are_stable_at_their_equilibria(system):
    """Lyapunov's indirect method agrees with the certificates: every design is locally
    exponentially stable (the report law of the scalar arm too, with a slow real eigenvalue)."""
    lin = L.linearize(system[1], system[2])
    assert lin.stable, lin.eigenvalues


# ---------------------------------------------------------------------------------------------
# The two-link arm: the report's closed form
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("k1", [0.5, 1.0, 2.0, 8.0])
def test_two_link_matches_the_findings_closed_form(k1):
    plant, ctrl = L.TwoLinkArm(), L.PassivityArm(k1=k1)
    lin = L.linearize(plant, ctrl)
    A_ref = closed_loop_matrix(plant, ctrl)
    # closed_loop_matrix inverts M(q_r) in float: normwise relative error <= 16 cond(M) eps
    # (LAPACK's bound for a 2 x 2 inverse, with room); lin.A_cl is correctly rounded
    M = plant.mass_matrix(ctrl.q_ref)
    bound = 16 * np.linalg.cond(M) * EPS * np.max(np.abs(A_ref))
    np.testing.assert_allclose(lin.A_cl, A_ref, rtol=0, atol=bound)


@pytest.mark.parametrize("k1, D", [(1.0, 0.0), (2.0, 0.0), (0.5, 0.3), (20.0, 0.1)])
def test_two_link_eigenvalues_closed_form(k1, D):
    """With ``Kp = kp I`` and ``D = d I``: ``mu lambda^2 + (d + k1) lambda + kp = 0`` for each
    eigenvalue ``mu`` of ``M(q_r)`` (the three matrices commute)."""
    plant, ctrl = L.TwoLinkArm(D=D), L.PassivityArm(k1=k1)
    lin = L.linearize(plant, ctrl)
    M = plant.mass_matrix(ctrl.q_ref)
    a, b, c = M[0, 0], M[1, 1], M[0, 1]
    mus = ((a + b) / 2 + math.hypot((a - b) / 2, c), (a + b) / 2 - math.hypot((a - b) / 2, c))
    kp, damping = 10.0, D + k1
    ref = []
    for mu in mus:
        disc = complex(damping * damping - 4 * mu * kp)
        ref += [(-damping + disc ** 0.5) / (2 * mu), (-damping - disc ** 0.5) / (2 * mu)]
    ref = np.array(sorted(ref, key=lambda z: (z.real, z.imag)))
    # eigvals is backward stable: |d lambda| <= kappa(lambda) * 4 n eps ||A||_F, kappa the
    # eigenvalue's condition number 1 / |y^H x|; the closed form rounds within 16 eps |lambda|
    w, vl, vr = scipy.linalg.eig(lin.A_cl, left=True, right=True)
    kappa = 1.0 / np.abs(np.sum(vl.conj() * vr, axis=0))  # scipy normalises each vector to norm 1
    kappa = kappa[np.lexsort((w.imag, w.real))]  # in the order of lin.eigenvalues
    bound = kappa * 16 * EPS * np.linalg.norm(lin.A_cl) + 16 * EPS * np.abs(ref)
    assert np.all(np.abs(lin.eigenvalues - ref) <= bound), (lin.eigenvalues, ref, bound)


def test_two_link_open_loop_holding_input_is_gravity():
    plant = L.TwoLinkArm()
    q = np.array([0.4, -0.3])
    lin = L.linearize(plant, x=[*q, 0.0, 0.0])
    # u* = g(q): one Newton step from 0 on an input-affine plant, rounded twice (<= 4 eps |g|)
    np.testing.assert_allclose(lin.u, plant.gravity(q), rtol=4 * EPS)
    assert not lin.closed_loop and lin.K is None and lin.A_cl is None and lin.grad_V is None
    # the arm is unstable open loop at a held posture: a positive real eigenvalue (the
    # inverted-pendulum-like mode of the gravity stiffness)
    assert np.max(lin.eigenvalues.real) > 0 and not lin.stable


# ---------------------------------------------------------------------------------------------
# Closed forms written out by hand
# ---------------------------------------------------------------------------------------------
def test_pendulum_closed_form():
    plant, ctrl = Pendulum(m=1.2, b=0.1), PendulumPassivity(kp=4.0, kd=0.7, theta_ref=0.9)
    lin = L.linearize(plant, ctrl)
    m, l, b, g, th = 1.2, 0.5, 0.1, 9.81, 0.9
    I = m * l * l
    A = [[0.0, 1.0], [-m * g * l * math.cos(th) / I, -b / I]]
    B = [[0.0], [1.0 / I]]
    K = [[m * g * l * math.cos(th) - 4.0, -0.7]]
    A_cl = [[0.0, 1.0], [-4.0 / I, -(b + 0.7) / I]]
    # each closed form rounds within 8 eps relative (a few operations); lin's are correctly rounded
    for got, ref in ((lin.A, A), (lin.B, B), (lin.K, K), (lin.A_cl, A_cl)):
        np.testing.assert_allclose(got, ref, rtol=8 * EPS, atol=8 * EPS * np.max(np.abs(ref)))
    np.testing.assert_allclose(lin.u, [m * g * l * math.sin(th)], rtol=4 * EPS)
    lam = np.roots([1.0, (b + 0.7) / I, 4.0 / I])
    np.testing.assert_allclose(np.sort_complex(lin.eigenvalues), np.sort_complex(lam), rtol=64 * EPS)


def test_flexible_joint_closed_form(flexible):
    plant, ctrl = flexible
    lin = L.linearize(plant, ctrl)
    I, J, MGL, k, kp, kd, q1d = 0.25, 0.1, 1.0 * 9.81 * 0.5, 100.0, 50.0, 5.0, 0.8
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [(-MGL * math.cos(q1d) - k) / I, k / I, 0, 0], [k / J, -k / J, 0, 0]])
    B = np.array([[0.0], [0.0], [0.0], [1.0 / J]])
    K = np.array([[0.0, -kp, 0.0, -kd]])
    for got, ref in ((lin.A, A), (lin.B, B), (lin.K, K), (lin.A_cl, A + B @ K)):
        np.testing.assert_allclose(got, ref, rtol=8 * EPS, atol=8 * EPS * np.max(np.abs(ref)))
    np.testing.assert_allclose(lin.u, [MGL * math.sin(q1d)], rtol=4 * EPS)
    np.testing.assert_allclose(lin.x, [q1d, q1d + MGL * math.sin(q1d) / k, 0, 0], rtol=4 * EPS)


def test_scalar_arm_closed_form():
    plant, ctrl = L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov", k=2.0, q_ref=-0.4)
    lin = L.linearize(plant, ctrl)
    m = 3.473 + 2 * 0.242 * math.cos(-0.4)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0 / m], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(lin.A, A, rtol=8 * EPS, atol=0)
    np.testing.assert_array_equal(lin.B, [[0.0], [0.0], [1.0]])


@pytest.mark.parametrize("kinematics", [L.ReportRodrigues(), L.Gibbs(), L.MRP()])
def test_rigid_body_closed_form(kinematics):
    """At rest at the origin: ``rho_dot = H(0) omega``, ``J omega_dot = u`` (the gyroscopic term
    is quadratic), and the derived law ``u = -k2 tanh(omega) - H(rho)^T grad W`` has
    ``K = [-2 k1 H(0)^T, -k2 I]``."""
    plant, ctrl = L.RigidBody(kinematics=kinematics), L.PassivityAttitude(k1=1.5, k2=7.0)
    lin = L.linearize(plant, ctrl)
    H0 = plant.H(np.zeros(3))
    Jinv = np.linalg.inv(np.asarray(plant.J))
    A = np.zeros((6, 6))
    A[:3, 3:] = H0
    B = np.vstack([np.zeros((3, 3)), Jinv])
    K = np.hstack([-2 * 1.5 * H0.T, -7.0 * np.eye(3)])
    np.testing.assert_allclose(lin.A, A, rtol=0, atol=4 * EPS)
    # np.linalg.inv of the well-conditioned J: within 16 cond(J) eps normwise
    bound = 16 * np.linalg.cond(plant.J) * EPS * np.max(np.abs(Jinv))
    np.testing.assert_allclose(lin.B, B, rtol=0, atol=bound)
    np.testing.assert_allclose(lin.K, K, rtol=0, atol=4 * EPS * 7.0)


# ---------------------------------------------------------------------------------------------
# The result object
# ---------------------------------------------------------------------------------------------
def test_result_is_frozen_and_read_only():
    lin = L.linearize(L.ScalarArm(), L.BacksteppingScalarArm())
    with pytest.raises(dataclasses.FrozenInstanceError):
        lin.A = np.eye(3)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        lin.A[0, 0] = 1.0
    assert lin.state_units == ("rad", "rad/s", "N m") and lin.input_names == ("tau",)
    assert "scalar-arm" in repr(lin) and "closed loop" in repr(lin)
    assert lin.eigenvalues.dtype == np.complex128


def test_away_from_an_equilibrium_on_request():
    plant, ctrl = L.TwoLinkArm(), L.PassivityArm()
    x = np.array([1.0, 2.0, 0.3, -0.2])
    lin = L.linearize(plant, ctrl, x, require_equilibrium=False)
    f = plant.dynamics(x, ctrl.u(plant, x))
    # f0 is correctly rounded; the NumPy evaluation rounds within 64 eps of its terms (~ |u| |B|)
    np.testing.assert_allclose(lin.f0, f, rtol=0, atol=64 * EPS * float(np.max(np.abs(lin.B) @ np.abs(lin.u)) + 1))
    assert_matches_central_differences(lin.A_cl, lambda z: plant.dynamics(z, ctrl.u(plant, z)), x, term_size(lin))


# ---------------------------------------------------------------------------------------------
# Error paths
# ---------------------------------------------------------------------------------------------
def test_errors_name_the_argument():
    plant, ctrl = L.TwoLinkArm(), L.PassivityArm()
    with pytest.raises(L.ParameterError, match=r"x must be finite; got .*q2 not finite"):
        L.linearize(plant, ctrl, [0.4, np.nan, 0.0, 0.0])
    with pytest.raises(L.ParameterError, match="u must be finite"):
        L.linearize(plant, x=[0.4, 0.0, 0.0, 0.0], u=[np.inf, 0.0])
    with pytest.raises(L.ShapeError, match=r"x must have shape \(4,\)"):
        L.linearize(plant, ctrl, [0.4, 0.0])
    with pytest.raises(L.ShapeError, match=r"u must have shape \(2,\)"):
        L.linearize(plant, x=[0.4, 0.0, 0.0, 0.0], u=[1.0, 2.0, 3.0])
    with pytest.raises(L.ParameterError, match="x is required without a controller"):
        L.linearize(plant)
    with pytest.raises(L.ParameterError, match="u is the controller's law"):
        L.linearize(plant, ctrl, u=[0.0, 0.0])
    with pytest.raises(L.ParameterError, match=r"not an equilibrium of the closed loop \(two-link\): f\[dq1\] = 9.486"):
        L.linearize(plant, ctrl, [1.0, 2.0, 0.0, 0.0])
    with pytest.raises(L.ParameterError, match="not an equilibrium of the plant at this input"):
        L.linearize(plant, x=[0.4, 0.0, 0.0, 0.0], u=[0.0, 0.0])
    with pytest.raises(L.ParameterError, match="no input holds x"):
        L.linearize(L.ScalarArm(), x=[0.0, 1.0, 0.0])
    with pytest.raises(L.ParameterError, match="require_equilibrium must be True or False"):
        L.linearize(plant, ctrl, require_equilibrium=1)
    with pytest.raises(L.IncompatibleSystemError, match="declared lasalle.Plant"):
        L.linearize(object())
    with pytest.raises(L.IncompatibleSystemError):
        L.linearize(plant, L.BacksteppingScalarArm())
    # the open loop (u = 0) of the arm is not at rest at the origin: gravity
    with pytest.raises(L.ParameterError, match="not an equilibrium"):
        L.linearize(plant, L.ZeroInput())
    e = pytest.raises(L.ParameterError, L.linearize, plant, ctrl, [1.0, 2.0, 0.0, 0.0]).value
    assert e.fields == ("x",)


def test_not_differentiable_at_the_point():
    with pytest.raises(L.ParameterError, match=r"A is not finite at x = \[0.0\].*not differentiable"):
        L.linearize(Root(), x=[0.0], u=[0.0])
    lin = L.linearize(Root(), x=[4.0])  # held by u = -2
    np.testing.assert_array_equal(lin.A, [[0.25]])
    np.testing.assert_array_equal(lin.u, [-2.0])
