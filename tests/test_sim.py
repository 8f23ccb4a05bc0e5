"""Numerical tests of the simulator, ``lasalle.simulate``, through its public API only.

Oracles used here:

* ``scipy.integrate.solve_ivp`` (DOP853 at rtol 1e-12, atol 1e-14) on right-hand sides built
  outside the compiled kernel.  The two-link arm and the rigid body are written out by hand
  below from the model equations of the issue (point masses at the link ends; the three
  kinematic matrices ``H``; ``J omega_dot = -omega x J omega + u``; the two passivity laws).
  The scalar arm uses the plant's ``dynamics(x, u)`` and the controller's ``u(plant, x)``
  NumPy methods: these share their formulas with the kernel on purpose (house style: physics
  written once; the formulas themselves are tested in ``test_plants.py`` and
  ``test_controllers.py``), so that oracle checks the integrator, not the law;
* scipy's RK45, the same Dormand-Prince 5(4) pair with the same error norm and step-size
  control: the default ``Dopri5`` must take the same steps;
* closed forms: ``g(q_ref)`` of the arm, the report backstepping law's ``V1_dot`` at one
  state, the definition of one Euler / RK4 step;
* properties: energy and angular momentum conserved without input, storage functions
  non-increasing, convergence order of each method (Hairer, Norsett & Wanner, *Solving ODEs I*,
  sec. II.3 (order) and II.4 (tolerance proportionality of error-per-step control)), the
  zero-order hold, batch independence.

Every simulation here is short and small so that the file runs in well under a minute on two
cores once Numba's on-disk cache is warm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp

from lasalle import (
    MRP,
    RK4,
    BacksteppingScalarArm,
    Dopri5,
    Euler,
    Gibbs,
    PassivityArm,
    PassivityAttitude,
    ReportRodrigues,
    RigidBody,
    ScalarArm,
    Status,
    TwoLinkArm,
    simulate,
)
from lasalle.controllers import AttitudeLaw, BacksteppingLaw, ZeroInput

ACCURATE = Dopri5(rtol=1e-10, atol=1e-12)
ORACLE_TOL = dict(rtol=1e-12, atol=1e-14)

# The course report's initial states (sections I.C, II.C, III.C) and its inertia matrix.
ARM_X0 = np.array([1.0, 2.0, 0.0, 0.0])
SCALAR_X0 = np.array([1.0, 0.0, 0.0])
BODY_X0 = np.array([-0.02, 0.0, 0.045, 0.004, -0.007, 0.017])
REPORT_J = np.array([[20.85, 1.2, 0.9], [1.2, 17.85, 1.4], [0.9, 1.4, 15.85]])
#: A large rigid-body state: theta = 4 atan(|s|) = 2.86 rad and |omega| = 1.04 rad/s about
#: nearly the same axis, so the MRP |s| crosses 1 (theta = pi) within the first second.
BIG_BODY_X0 = np.array([0.5, 0.5, 0.5, 0.6, 0.6, 0.6])

KINEMATICS = [ReportRodrigues(), Gibbs(), MRP()]


# ---------------------------------------------------------------------------------------------
# Independent right-hand sides (hand-written from the model equations, not from lasalle)
# ---------------------------------------------------------------------------------------------
def two_link_model(plant: TwoLinkArm):
    """Open-loop ``f(x, u)`` and ``g(q)`` of the arm, written out from the model.

    Point masses ``m1`` at the end of link 1 and ``m2`` at the end of link 2; ``q1`` from the
    horizontal, ``q2`` relative; Lagrange's equations give (Spong et al., sec. 7.4)
    ``M11 = (m1 + m2) l1^2 + m2 l2^2 + 2 m2 l1 l2 cos q2``, ``M12 = m2 l2^2 + m2 l1 l2 cos q2``,
    ``M22 = m2 l2^2``, Coriolis/centripetal torques ``h (-2 dq1 dq2 - dq2^2, dq1^2)`` with
    ``h = m2 l1 l2 sin q2``, and gravity ``g2 = m2 g l2 cos(q1 + q2)``,
    ``g1 = (m1 + m2) g l1 cos q1 + g2``.
    """
    m1, m2, l1, l2, g = plant.m1, plant.m2, plant.l1, plant.l2, plant.g
    D = np.array(plant.D, dtype=float)

    def gravity(q):
        g2 = m2 * g * l2 * math.cos(q[0] + q[1])
        return np.array([(m1 + m2) * g * l1 * math.cos(q[0]) + g2, g2])

    def dynamics(x, u):
        q, dq = x[:2], x[2:]
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        M = np.array(
            [[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m2 * l2**2 + m2 * l1 * l2 * c2],
             [m2 * l2**2 + m2 * l1 * l2 * c2, m2 * l2**2]]
        )
        h = m2 * l1 * l2 * s2
        cor = h * np.array([-2.0 * dq[0] * dq[1] - dq[1] ** 2, dq[0] ** 2])
        return np.concatenate([dq, np.linalg.solve(M, u - cor - D @ dq - gravity(q))])

    return dynamics, gravity


def two_link_closed_loop(plant: TwoLinkArm, ctrl: PassivityArm):
    """``f(t, x)`` of the arm under ``u = g(q) - Kp (q - q_ref) - k1 tanh(dq)``, and the law."""
    dynamics, gravity = two_link_model(plant)
    Kp = np.array(ctrl.Kp, dtype=float)
    k1 = ctrl.k1
    q_ref = np.array(ctrl.q_ref, dtype=float)

    def control(x):
        q, dq = x[:2], x[2:]
        return gravity(q) - Kp @ (q - q_ref) - k1 * np.tanh(dq)

    return (lambda t, x: dynamics(x, control(x))), control


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def kinematic_matrix(kin, rho):
    """``H(rho)`` of each parameter set, as printed in the issue (report, Gibbs, MRP)."""
    I, S, P = np.eye(3), _skew(rho), np.outer(rho, rho)
    if isinstance(kin, ReportRodrigues):
        return I + S + P
    if isinstance(kin, Gibbs):
        return 0.5 * (I + S + P)
    return 0.25 * ((1.0 - rho @ rho) * I + 2.0 * S + 2.0 * P)


def rigid_body_closed_loop(plant: RigidBody, ctrl: PassivityAttitude):
    """``f(x)`` of ``rho_dot = H omega``, ``J omega_dot = -omega x J omega + u`` under the
    derived law ``u = -k2 tanh(omega) - H^T grad W``, ``grad W = 2 k1 rho / (1 + rho^T rho)``."""
    J = np.array(plant.J, dtype=float)
    kin = plant.kinematics
    k1, k2 = ctrl.k1, ctrl.k2
    assert ctrl.law is AttitudeLaw.DERIVED  # the only law written out here

    def control(x):
        rho, w = x[:3], x[3:]
        return -k2 * np.tanh(w) - kinematic_matrix(kin, rho).T @ (2.0 * k1 * rho / (1.0 + rho @ rho))

    def f(t, x):
        rho, w = x[:3], x[3:]
        dw = np.linalg.solve(J, control(x) - np.cross(w, J @ w))
        return np.concatenate([kinematic_matrix(kin, rho) @ w, dw])

    return f, control


def library_closed_loop(plant, ctrl):
    """``f(x) = plant.dynamics(x, ctrl.u(plant, x))`` from the NumPy methods (shared formulas)."""
    return lambda t, x: plant.dynamics(x, ctrl.u(plant, x))


def dop853(f, x0, t_eval, **kw):
    """scipy's DOP853 at the oracle tolerance, sampled at ``t_eval``: ``(T, n)``."""
    sol = solve_ivp(f, (0.0, float(t_eval[-1])), np.asarray(x0, float), method="DOP853", t_eval=t_eval,
                    **(ORACLE_TOL | kw))
    assert sol.success, sol.message
    return sol.y.T


def mrp_oracle(f, x0, t_eval):
    """DOP853 of an MRP closed loop with the shadow switch located exactly at ``|s| = 1``.

    Integrates until the event ``|s|^2 = 1`` (crossing upwards), replaces ``s`` by its shadow
    ``-s / |s|^2`` and restarts, so the controller always sees ``|s| <= 1``: the closed loop
    that a digital controller holding the short-rotation MRP would produce.
    Returns the states at ``t_eval`` and the switching times.
    """
    def crossing(t, x):
        return x[:3] @ x[:3] - 1.0

    crossing.terminal, crossing.direction = True, 1.0
    t, x, out, switches = 0.0, np.asarray(x0, float), [], []
    t_final = float(t_eval[-1])
    while True:
        sol = solve_ivp(f, (t, t_final), x, method="DOP853", events=crossing, dense_output=True, **ORACLE_TOL)
        assert sol.status in (0, 1), sol.message
        end = sol.t[-1]
        sel = t_eval[(t_eval >= t) & ((t_eval <= end) if sol.status == 0 else (t_eval < end))]
        if sel.size:
            out.append(sol.sol(sel).T)
        if sol.status == 0:
            return np.concatenate(out), switches
        t, x = end, sol.y[:, -1].copy()
        x[:3] = -x[:3] / (x[:3] @ x[:3])
        switches.append(t)


def sample_times(t_final, n, seed):
    """``0``, ``t_final`` and ``n`` random times in between: off the integrator's steps."""
    rng = np.random.default_rng(seed)
    return np.concatenate([[0.0], np.sort(rng.uniform(0.0, t_final, n)), [t_final]])


def rotation_matrices_by_integration(R0, omega_of_t, t_eval):
    """Integrate ``R_dot = R [omega]x`` (body rates, body-to-inertial R) with DOP853."""
    def f(t, r):
        return (r.reshape(3, 3) @ _skew(omega_of_t(t))).ravel()

    return dop853(f, R0.ravel(), t_eval).reshape(-1, 3, 3)


# ---------------------------------------------------------------------------------------------
# 1. Accuracy against scipy
# ---------------------------------------------------------------------------------------------
def test_two_link_matches_dop853():
    """Dopri5 at rtol 1e-10 vs DOP853 at rtol 1e-12, at 200 off-step times (dense output)."""
    plant, ctrl = TwoLinkArm(), PassivityArm()
    f, control = two_link_closed_loop(plant, ctrl)
    te = sample_times(10.0, 200, seed=1)
    ref = dop853(f, ARM_X0, te)
    traj = simulate(plant, ctrl, [ARM_X0], 10.0, solver=ACCURATE, t_eval=te)
    assert traj.status[0] == Status.OK
    np.testing.assert_allclose(traj.x[0], ref, rtol=0, atol=1e-7)
    # The input column: the law at the reference state, to the state tolerance times |du/dx| ~ Kp.
    np.testing.assert_allclose(traj.u[0], np.array([control(x) for x in ref]), rtol=0, atol=1e-6)


def test_two_link_with_damping_matches_dop853():
    plant, ctrl = TwoLinkArm(D=[[0.4, 0.1], [0.1, 0.2]]), PassivityArm(Kp=[[12.0, 1.0], [1.0, 8.0]], k1=2.0)
    f, _ = two_link_closed_loop(plant, ctrl)
    te = np.linspace(0.0, 5.0, 101)
    x0 = np.array([-0.5, 1.2, 1.0, -2.0])
    traj = simulate(plant, ctrl, [x0], 5.0, solver=ACCURATE, t_eval=te)
    np.testing.assert_allclose(traj.x[0], dop853(f, x0, te), rtol=0, atol=1e-7)


@pytest.mark.parametrize("law", list(BacksteppingLaw))
def test_scalar_arm_matches_dop853(law):
    plant, ctrl = ScalarArm(), BacksteppingScalarArm(law=law)
    te = sample_times(10.0, 100, seed=2)
    ref = dop853(library_closed_loop(plant, ctrl), SCALAR_X0, te)
    traj = simulate(plant, ctrl, [SCALAR_X0], 10.0, solver=ACCURATE, t_eval=te)
    assert traj.status[0] == Status.OK
    np.testing.assert_allclose(traj.x[0], ref, rtol=0, atol=1e-7)


@pytest.mark.parametrize("kin", KINEMATICS, ids=lambda k: k.name)
def test_rigid_body_matches_dop853_from_the_report_state(kin):
    plant, ctrl = RigidBody(kinematics=kin), PassivityAttitude()
    f, _ = rigid_body_closed_loop(plant, ctrl)
    te = sample_times(20.0, 100, seed=3)
    ref = dop853(f, BODY_X0, te)
    traj = simulate(plant, ctrl, [BODY_X0], 20.0, solver=ACCURATE, t_eval=te)
    assert traj.status[0] == Status.OK
    np.testing.assert_allclose(traj.x[0], ref, rtol=0, atol=1e-7)


def test_rigid_body_mrp_matches_dop853_through_shadow_switches():
    """A large state whose MRP crosses |s| = 1: attitude compared as rotation matrices.

    The derived law on MRP applies ``-k1/2 s``, which changes sign with the representation
    (``s -> -s`` at ``|s| = 1``): the closed loop is defined by the controller seeing the
    short-rotation set ``|s| <= 1`` at every instant, so the oracle locates each switch as an
    event.  An integrator that switches only at its own step ends applies the long-rotation
    torque for part of a step, an error of order (step) x k1 / |J| that does not shrink with
    rtol at the rate rtol does.
    """
    plant, ctrl = RigidBody(kinematics=MRP()), PassivityAttitude()
    f, _ = rigid_body_closed_loop(plant, ctrl)
    te = np.linspace(0.0, 10.0, 201)
    ref, switches = mrp_oracle(f, BIG_BODY_X0, te)
    assert len(switches) >= 1  # the case does exercise the switch
    traj = simulate(plant, ctrl, [BIG_BODY_X0], 10.0, solver=ACCURATE, t_eval=te)
    assert traj.status[0] == Status.OK
    np.testing.assert_allclose(plant.rotation_matrix(traj.x[0, :, :3]), plant.rotation_matrix(ref[:, :3]),
                               rtol=0, atol=1e-7)
    np.testing.assert_allclose(traj.x[0, :, 3:], ref[:, 3:], rtol=0, atol=1e-7)


def test_default_dopri5_takes_the_steps_of_scipy_rk45():
    """Same pair, norm and controller as scipy's RK45 (``Dopri5`` docstring): same steps.

    With an identical step sequence the two solutions differ by round-off in the right-hand
    side only; 1e-9 leaves room for a step sequence that parts late in the run.
    """
    plant, ctrl = TwoLinkArm(), PassivityArm()
    f, _ = two_link_closed_loop(plant, ctrl)
    sol = solve_ivp(f, (0.0, 10.0), ARM_X0, method="RK45", rtol=1e-6, atol=1e-9)
    traj = simulate(plant, ctrl, [ARM_X0], 10.0, solver=Dopri5(rtol=1e-6, atol=1e-9))
    n_scipy = len(sol.t) - 1
    # scipy evaluates f once at t0, once choosing the first step, then 6 times per attempt.
    attempts_scipy = (sol.nfev - 2) // 6
    assert abs(int(traj.n_steps[0]) - n_scipy) <= 0.03 * n_scipy
    attempts = int(traj.n_steps[0] + traj.n_rejected[0])
    assert abs(attempts - attempts_scipy) <= 0.03 * attempts_scipy
    np.testing.assert_allclose(traj.x[0, -1], sol.y[:, -1], rtol=0, atol=1e-9)
    # The default solver is Dopri5(rtol=1e-6, atol=1e-9).
    default = simulate(plant, ctrl, [ARM_X0], 10.0)
    np.testing.assert_array_equal(default.x, traj.x)


def test_outputs_u_and_V_are_the_controller_at_the_output_state():
    """``u`` and ``V`` columns equal the controller's own NumPy methods at each output row."""
    cases = [
        (TwoLinkArm(D=0.3), PassivityArm(k1=2.0), ARM_X0),
        (ScalarArm(), BacksteppingScalarArm(), SCALAR_X0),
        (RigidBody(kinematics=MRP()), PassivityAttitude(), BIG_BODY_X0),
        (RigidBody(kinematics=Gibbs()), PassivityAttitude(law=AttitudeLaw.REPORT_CLOSED_FORM), BODY_X0),
    ]
    for plant, ctrl, x0 in cases:
        traj = simulate(plant, ctrl, [x0], 3.0, t_eval=np.linspace(0, 3, 31))
        np.testing.assert_allclose(traj.u[0], ctrl.u(plant, traj.x[0]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(traj.V[0], ctrl.V(plant, traj.x[0]), rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(traj.x[0, 0], x0)


# ---------------------------------------------------------------------------------------------
# 2. Conservation without input
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "plant, x0",
    [
        (TwoLinkArm(), np.array([[1.0, 2.0, 0.0, 0.0], [0.3, -0.5, 1.0, -2.0]])),
        (ScalarArm(), np.array([[1.0, 0.5, 0.0], [-2.0, -1.5, 0.0]])),
        (RigidBody(kinematics=MRP()), np.array([BIG_BODY_X0, [0.1, -0.2, 0.3, 1.0, -0.5, 0.3]])),
    ],
    ids=["two-link", "scalar-arm", "rigid-body"],
)
def test_energy_conserved_with_zero_input(plant, x0):
    """The issue: energy conserved to 1e-8 relative over 10 s with u = 0, D = 0, rtol 1e-10.

    ``ZeroInput`` applies u = 0 and reports the plant's energy as V.  Scalar arm: tau = 0 keeps
    xi = 0, so ``m(q) ddq + c dq^2 = 0`` conserves ``1/2 m dq^2``.  "Relative" is to the size of
    the terms that make up E: ``max_t (T + |P|)`` for the arm, whose potential changes sign,
    E(0) otherwise (kinetic energy only).  scipy's RK45 (the same method) at rtol 1e-10 meets
    this with a margin of 3 to 10 on these states (free double pendulum, rates up to 30 rad/s).
    """
    traj = simulate(plant, ZeroInput(), x0, 10.0, solver=ACCURATE)
    assert np.all(traj.status == Status.OK)
    np.testing.assert_array_equal(traj.u, 0.0)
    x = traj.x
    if isinstance(plant, TwoLinkArm):
        E = plant.energy(x[..., :2], x[..., 2:])
        P = plant.energy(x[..., :2], np.zeros_like(x[..., 2:]))
        scale = np.max(E - P + np.abs(P), axis=1)
    elif isinstance(plant, ScalarArm):
        E = plant.energy(x[..., 0], x[..., 1])
        scale = E[:, 0]
    else:
        E = plant.energy(x[..., 3:])
        scale = E[:, 0]
    np.testing.assert_allclose(traj.V, E, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(E - E[:, :1]) / scale[:, None]) <= 1e-8


def test_torque_free_rigid_body_conserves_energy_and_inertial_momentum_through_switches():
    """Torque-free body (ZeroInput): 1/2 omega^T J omega and R J omega are constant.

    ``R J omega`` is the angular momentum in inertial axes (Euler's equations without torque,
    Schaub & Junkins sec. 4.2); computing it with ``plant.rotation_matrix`` of the stored MRP
    checks that the representation stays the same attitude through every shadow switch.
    """
    plant, ctrl = RigidBody(kinematics=MRP()), ZeroInput()
    x0 = np.array([BIG_BODY_X0, [0.1, -0.2, 0.3, 1.0, -0.5, 0.3]])
    traj = simulate(plant, ctrl, x0, 10.0, solver=ACCURATE)
    assert np.all(traj.status == Status.OK)
    rho, w = traj.x[..., :3], traj.x[..., 3:]
    E = plant.energy(w)
    assert np.max(np.abs(E / E[:, :1] - 1.0)) <= 1e-8
    h = np.einsum("btij,jk,btk->bti", plant.rotation_matrix(rho), REPORT_J, w)
    assert np.max(np.linalg.norm(h - h[:, :1], axis=-1) / np.linalg.norm(h[:, 0], axis=-1)[:, None]) <= 1e-8
    # Non-vacuous: each run switches to the shadow set (rho jumps) at least once.
    jumps = np.linalg.norm(np.diff(rho, axis=1), axis=-1) > 0.5
    assert np.all(jumps.sum(axis=1) >= 1)


def test_two_link_energy_balance_with_dissipation():
    """``V(t) + int_0^t (k1 dq^T tanh dq + dq^T D dq) ds = V(0)`` along an accurate run.

    The storage rate ``V_dot = -k1 dq^T tanh(dq) - dq^T D dq`` follows from ``Mdot - 2C``
    skew-symmetric (Ortega et al., *Passivity-based Control of Euler-Lagrange Systems*,
    sec. 2.2).  The dissipated energy is integrated by Simpson's rule on a 1 ms grid
    (quadrature error ~ h^4 |f''''| T / 180, far below 1e-8 here).
    """
    D = np.array([[0.5, 0.1], [0.1, 0.3]])
    plant, ctrl = TwoLinkArm(D=D), PassivityArm(k1=1.5)
    te = np.linspace(0.0, 5.0, 5001)
    traj = simulate(plant, ctrl, [ARM_X0], 5.0, solver=ACCURATE, t_eval=te)
    dq = traj.x[0, :, 2:]
    p_diss = ctrl.k1 * np.sum(dq * np.tanh(dq), axis=-1) + np.einsum("ti,ij,tj->t", dq, D, dq)
    lost = simpson(p_diss, x=te)
    V = traj.V[0]
    assert V[0] - V[-1] > 0.5 * V[0]  # a substantial part of V is dissipated
    assert abs(V[-1] + lost - V[0]) <= 1e-8 * V[0]


# ---------------------------------------------------------------------------------------------
# 3. The arm's closed loop reaches q_ref, with u = g(q_ref)
# ---------------------------------------------------------------------------------------------
def test_two_link_settles_at_q_ref_with_gravity_torque():
    """After 60 s: q = q_ref, dq = 0, u = g(q_ref), the report's "about 20 and 5 N m".

    Closed form: ``g(q_ref) = ((m1 + m2) l1 g cos 0.4 + m2 l2 g cos 0.4, m2 l2 g cos 0.4)``
    = (19.8783, 5.4214) N m.  Tolerance: the linearisation ``M(q_ref) e'' + k1 e' + Kp e = 0``
    has its slowest eigenvalues at Re = -0.325 1/s, so after 60 s the error is
    ~ 2 rad x exp(-0.325 x 60) ~ 1e-8; 1e-6 in q and dq and Kp x 1e-6 = 1e-5 N m in u.
    """
    plant, ctrl = TwoLinkArm(), PassivityArm()
    traj = simulate(plant, ctrl, [ARM_X0], 60.0, solver=ACCURATE, t_eval=[0.0, 30.0, 60.0])
    c = math.cos(0.4)
    g_ref = np.array([(2.5 + 1.5) * 0.4 * 9.81 * c + 1.5 * 0.4 * 9.81 * c, 1.5 * 0.4 * 9.81 * c])
    np.testing.assert_allclose(g_ref, [19.8783, 5.4214], atol=1e-4)
    np.testing.assert_allclose(traj.x[0, -1], [0.4, 0.0, 0.0, 0.0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(traj.u[0, -1], g_ref, rtol=0, atol=1e-5)
    assert abs(traj.u[0, -1, 0] - 20) < 0.2 and abs(traj.u[0, -1, 1] - 5) < 0.5  # "about 20 and 5"
    assert traj.V[0, -1] < 1e-10 * traj.V[0, 0]


# ---------------------------------------------------------------------------------------------
# 4. Storage functions along accurate trajectories
# ---------------------------------------------------------------------------------------------
def _assert_non_increasing(traj, factor=0.5):
    V = traj.V
    tol = 1e-8 * np.maximum(1.0, V[:, :1])
    assert np.all(traj.status == Status.OK)
    rise = np.max(np.diff(V, axis=1) - tol)
    assert rise <= 0.0, f"V rises by {rise + tol.max():.3g} beyond the tolerance"
    assert np.all(V[:, -1] < factor * V[:, 0])  # and it does decrease


@pytest.mark.parametrize("D", [0.0, [[0.5, 0.1], [0.1, 0.3]]], ids=["D=0", "D>0"])
def test_passivity_arm_V_non_increasing(D):
    rng = np.random.default_rng(4)
    x0 = np.column_stack([rng.uniform(-np.pi, np.pi, (8, 2)), rng.uniform(-2, 2, (8, 2))])
    traj = simulate(TwoLinkArm(D=D), PassivityArm(), x0, 10.0, solver=ACCURATE, t_eval=np.linspace(0, 10, 501))
    _assert_non_increasing(traj)


def test_lyapunov_backstepping_V_non_increasing():
    rng = np.random.default_rng(5)
    x0 = np.column_stack([rng.uniform(-2, 2, 8), rng.uniform(-1, 1, 8), rng.uniform(-3, 3, 8)])
    ctrl = BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV)
    traj = simulate(ScalarArm(), ctrl, x0, 10.0, solver=ACCURATE, t_eval=np.linspace(0, 10, 501))
    _assert_non_increasing(traj)


@pytest.mark.parametrize("kin", KINEMATICS, ids=lambda k: k.name)
def test_passivity_attitude_V_non_increasing(kin):
    rng = np.random.default_rng(6)
    rho = rng.normal(size=(8, 3))
    rho *= rng.uniform(0.05, 0.5, (8, 1)) / np.linalg.norm(rho, axis=1, keepdims=True)
    x0 = np.column_stack([rho, rng.uniform(-0.5, 0.5, (8, 3))])
    traj = simulate(RigidBody(kinematics=kin), PassivityAttitude(), x0, 20.0, solver=ACCURATE,
                    t_eval=np.linspace(0, 20, 401))
    _assert_non_increasing(traj, factor=0.9)


def test_report_backstepping_law_raises_V():
    """The report's law is not a descent law: at x = (q_r - 1, 0, 2), V1_dot = (m - 2)/m^2 > 0.

    Derivation: e = -1, dq = 0 give k0 = m (q_r - q) = m, z = 2 - m, and
    tau - k0_dot = (-xi + (q_r - q)) / m^2 = -1/m^2, so V1_dot = z (tau - k0_dot) = (m - 2)/m^2
    with m = m(q_r - 1) = p1 + 2 p3 cos(q_r - 1) = 3.843 > 2.
    """
    plant, ctrl = ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.REPORT)
    q = ctrl.q_ref - 1.0
    m = plant.p1 + 2.0 * plant.p3 * math.cos(q)
    rate = (m - 2.0) / m**2
    assert rate > 0.1
    np.testing.assert_allclose(ctrl.V_dot(plant, [q, 0.0, 2.0]), rate, rtol=1e-12)
    h = 1e-4
    traj = simulate(plant, ctrl, [[q, 0.0, 2.0]], 0.05, solver=ACCURATE, t_eval=[0.0, h, 0.05])
    V = traj.V[0]
    # Along the simulated run V grows at the closed-form rate (to O(h) in the difference) ...
    np.testing.assert_allclose((V[1] - V[0]) / h, rate, rtol=1e-3)
    # ... and rises far beyond the tolerance of the non-increasing test.
    assert V[2] - V[0] > 1e3 * 1e-8 * max(1.0, V[0])


# ---------------------------------------------------------------------------------------------
# 5. MRP shadow switching
# ---------------------------------------------------------------------------------------------
def test_mrp_shadow_switching_keeps_attitude_continuous():
    """Large rate, attitude-independent torque (k1 = 1e-300: u = -k2 tanh(omega)).

    * every stored MRP has ``|s| <= 1`` (to round-off), and the representation does switch;
    * ``R(s(t))`` is continuous: its largest jump between output rows is no larger than the
      rotation over one output interval, ``|omega| dt`` (times 1.5);
    * ``omega(t)`` does not depend on the attitude here, so DOP853 integrates it alone (and
      the simulated rates must match it); ``R(s(t))`` must match ``R_dot = R [omega]x``
      integrated by DOP853 along those rates from ``R(s(0))``.
    """
    plant, ctrl = RigidBody(kinematics=MRP()), PassivityAttitude(k1=1e-300)
    te = np.linspace(0.0, 10.0, 1001)
    x0 = np.array([0.3, -0.4, 0.7, 1.2, -0.8, 0.5])
    traj = simulate(plant, ctrl, [x0], 10.0, solver=ACCURATE, t_eval=te)
    assert traj.status[0] == Status.OK
    s, w = traj.x[0, :, :3], traj.x[0, :, 3:]
    assert np.max(np.linalg.norm(s, axis=1)) <= 1.0 + 1e-12
    n_switch = np.sum(np.linalg.norm(np.diff(s, axis=0), axis=1) > 0.5)
    assert n_switch >= 1

    R = plant.rotation_matrix(s)
    jump = np.linalg.norm(np.diff(R, axis=0), ord=2, axis=(1, 2))
    # |R(t + dt) - R(t)|_2 = 2 sin(angle / 2) <= angle <= max |omega| dt.
    assert np.max(jump) <= 1.5 * np.max(np.linalg.norm(w, axis=1)) * (te[1] - te[0])

    f, _ = rigid_body_closed_loop(plant, ctrl)
    # With k1 -> 0 the rate equation does not involve the attitude: integrate it alone.
    w_of_t = solve_ivp(lambda t, v: f(t, np.concatenate([np.zeros(3), v]))[3:], (0, 10), x0[3:],
                       method="DOP853", dense_output=True, **ORACLE_TOL).sol
    np.testing.assert_allclose(w, w_of_t(te).T, rtol=0, atol=1e-7)
    R_ref = rotation_matrices_by_integration(plant.rotation_matrix(x0[:3]), w_of_t, te)
    np.testing.assert_allclose(R, R_ref, rtol=0, atol=1e-7)


def test_mrp_initial_state_outside_the_unit_ball_is_stored_as_its_shadow():
    """x0 with |s| = 2 is the same attitude as its shadow -s/|s|^2 (|s| = 1/2): the first row
    holds the shadow, with the same rotation matrix."""
    plant, ctrl = RigidBody(kinematics=MRP()), PassivityAttitude()
    x0 = np.array([0.0, 2.0 * 0.6, 2.0 * 0.8, 0.1, 0.0, -0.1])
    traj = simulate(plant, ctrl, [x0], 1.0, t_eval=[0.0, 1.0])
    np.testing.assert_allclose(traj.x[0, 0, :3], [0.0, -0.3, -0.4], rtol=0, atol=1e-15)
    np.testing.assert_allclose(plant.rotation_matrix(traj.x[0, 0, :3]), plant.rotation_matrix(x0[:3]), atol=1e-14)
    np.testing.assert_array_equal(traj.x[0, 0, 3:], x0[3:])


def test_mrp_without_shadow_set_leaves_the_unit_ball():
    """Control case for the switch: with ``MRP(shadow=False)`` the same run has |s| > 1."""
    plant, ctrl = RigidBody(kinematics=MRP(shadow=False)), PassivityAttitude(k1=1e-300)
    x0 = np.array([0.3, -0.4, 0.7, 1.2, -0.8, 0.5])
    traj = simulate(plant, ctrl, [x0], 3.0, solver=ACCURATE)
    assert np.max(np.linalg.norm(traj.x[0, :, :3], axis=1)) > 1.5


def test_mrp_closed_loop_converges_with_rtol():
    """Through a switch, the MRP closed loop (k1 = 1) is a well-posed ODE, so runs at rtol 1e-8
    and 1e-10 must agree to about the looser tolerance (1e-6 leaves a factor 100), as they do
    for every other system.  Independent of any oracle: it fails while the switch happens at
    the integrator's step ends (see the DOP853 test above)."""
    plant, ctrl = RigidBody(kinematics=MRP()), PassivityAttitude()
    te = np.linspace(0.0, 10.0, 101)
    a = simulate(plant, ctrl, [BIG_BODY_X0], 10.0, solver=Dopri5(rtol=1e-8, atol=1e-10), t_eval=te)
    b = simulate(plant, ctrl, [BIG_BODY_X0], 10.0, solver=ACCURATE, t_eval=te)
    Ra, Rb = plant.rotation_matrix(a.x[0, :, :3]), plant.rotation_matrix(b.x[0, :, :3])
    assert np.max(np.abs(Ra - Rb)) <= 1e-6


# ---------------------------------------------------------------------------------------------
# 6. Convergence order
# ---------------------------------------------------------------------------------------------
def _order(solver_of, steps, plant, ctrl, x0, t_final=1.0):
    ref = simulate(plant, ctrl, [x0], t_final, solver=Dopri5(rtol=1e-13, atol=1e-15), t_eval=[t_final]).x[0, -1]
    err = [np.max(np.abs(simulate(plant, ctrl, [x0], t_final, solver=solver_of(h)).x[0, -1] - ref)) for h in steps]
    return np.polyfit(np.log(steps), np.log(err), 1)[0], err


ORDER_CASES = {
    "scalar-arm": (ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV), SCALAR_X0,
                   [1 / 25, 1 / 50, 1 / 100, 1 / 200, 1 / 400], [1 / 5, 1 / 10, 1 / 20, 1 / 40]),
    "two-link": (TwoLinkArm(), PassivityArm(), np.array([0.6, 0.3, 0.0, 0.0]),
                 [1 / 100, 1 / 200, 1 / 400, 1 / 800, 1 / 1600], [1 / 20, 1 / 40, 1 / 80, 1 / 160]),
}


@pytest.mark.parametrize("case", ORDER_CASES)
def test_fixed_step_convergence_order(case):
    """Global error at t = 1 vs dt: slope 1 for Euler, 4 for RK4 (HNW sec. II.3, Thm. 3.6)."""
    plant, ctrl, x0, dt_euler, dt_rk4 = ORDER_CASES[case]
    slope, _ = _order(lambda h: Euler(dt=h), dt_euler, plant, ctrl, x0)
    assert abs(slope - 1.0) <= 0.15
    slope, err = _order(lambda h: RK4(dt=h), dt_rk4, plant, ctrl, x0)
    assert abs(slope - 4.0) <= 0.3
    assert err[-1] > 1e-11  # still above the reference's own error


def test_dopri5_tolerance_proportionality():
    """Error at t = 1 vs rtol over 1e-4..1e-8: log-log slope in [0.7, 1.3].

    Error-per-step control with local extrapolation (the 5th-order solution is propagated)
    makes the global error proportional to the tolerance (HNW sec. II.4, "tolerance
    proportionality").
    """
    plant, ctrl = ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV)
    rtols = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8]
    slope, err = _order(lambda r: Dopri5(rtol=r, atol=r * 1e-3), rtols, plant, ctrl, SCALAR_X0)
    assert 0.7 <= slope <= 1.3
    assert all(e2 < e1 for e1, e2 in zip(err, err[1:]))


@pytest.mark.parametrize(
    "plant, ctrl, x0, dt, t_final, grid",
    [
        (ScalarArm(), BacksteppingScalarArm(), SCALAR_X0, 0.3, 1.0, [0.0, 0.3, 0.6, 0.9, 1.0]),
        (TwoLinkArm(), PassivityArm(), np.array([0.6, 0.3, 0.5, -0.2]), 0.03, 0.1, [0.0, 0.03, 0.06, 0.09, 0.1]),
    ],
    ids=["scalar-arm", "two-link"],
)
@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_fixed_step_solvers_follow_their_tableau(plant, ctrl, x0, dt, t_final, grid, method):
    """Each output row of Euler / RK4 is one textbook step from the previous row.

    Euler: ``x+ = x + h f(x)``; RK4: ``x+ = x + h (k1 + 2 k2 + 2 k3 + k4) / 6`` (HNW sec. II.1).
    dt does not divide t_final: the last step is shortened to end at t_final.
    """
    f = library_closed_loop(plant, ctrl)

    def euler(x, h):
        return x + h * f(0, x)

    def rk4(x, h):
        k1 = f(0, x)
        k2 = f(0, x + h / 2 * k1)
        k3 = f(0, x + h / 2 * k2)
        k4 = f(0, x + h * k3)
        return x + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6

    solver, step = (Euler(dt=dt), euler) if method == "euler" else (RK4(dt=dt), rk4)
    traj = simulate(plant, ctrl, [x0], t_final, solver=solver)
    assert traj.status[0] == Status.OK
    np.testing.assert_allclose(traj.t, grid, rtol=0, atol=1e-15)
    assert traj.n_steps[0] == 4 and traj.n_rejected[0] == 0
    x = traj.x[0]
    expected = np.array([step(x[k], traj.t[k + 1] - traj.t[k]) for k in range(4)])
    np.testing.assert_allclose(x[1:], expected, rtol=1e-13, atol=1e-13)


# ---------------------------------------------------------------------------------------------
# 7. Output grid and interpolation
# ---------------------------------------------------------------------------------------------
def test_default_output_grids():
    plant, ctrl = ScalarArm(), BacksteppingScalarArm()
    for solver in (Euler(dt=0.01), RK4(dt=0.01)):
        traj = simulate(plant, ctrl, [SCALAR_X0], 1.0, solver=solver)
        assert traj.t.shape == (101,) and traj.x.shape == (1, 101, 3)
        np.testing.assert_allclose(traj.t, np.arange(101) * 0.01, rtol=0, atol=1e-14)
        assert traj.t[-1] == 1.0 and traj.n_steps[0] == 100
    traj = simulate(plant, ctrl, [SCALAR_X0], 1.0, solver=Dopri5())
    np.testing.assert_allclose(traj.t, np.linspace(0.0, 1.0, 1001), rtol=0, atol=1e-15)
    assert traj.x.shape == (1, 1001, 3) and traj.V.shape == (1, 1001) and traj.u.shape == (1, 1001, 1)


@pytest.mark.parametrize("solver", [Euler(dt=0.05), RK4(dt=0.05), Dopri5()], ids=["euler", "rk4", "dopri5"])
def test_explicit_t_eval_is_respected_exactly(solver):
    plant, ctrl = ScalarArm(), BacksteppingScalarArm()
    te = np.array([0.013, 0.1, 0.25, 0.2501, 0.77, 1.0])
    traj = simulate(plant, ctrl, [SCALAR_X0], 1.0, solver=solver, t_eval=te)
    np.testing.assert_array_equal(traj.t, te)
    assert traj.x.shape == (1, 6, 3) and np.all(np.isfinite(traj.x))


def test_fixed_step_rows_on_the_grid_do_not_depend_on_t_eval():
    """Output times on the step grid are the step's end values, whatever else is requested."""
    plant, ctrl = ScalarArm(), BacksteppingScalarArm()
    full = simulate(plant, ctrl, [SCALAR_X0], 1.0, solver=RK4(dt=0.1))
    some = simulate(plant, ctrl, [SCALAR_X0], 1.0, solver=RK4(dt=0.1), t_eval=[0.0, 0.35, 0.5, 0.93, 1.0])
    np.testing.assert_allclose(some.x[0, [0, 2, 4]], full.x[0, [0, 5, 10]], rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("solver", [Euler(dt=0.02), RK4(dt=0.1)], ids=["euler", "rk4"])
def test_fixed_step_interpolation_is_as_accurate_as_the_steps(solver):
    """Off the step grid, fixed-step output is the cubic Hermite interpolant of the step ends.

    Hermite interpolation is linear in its data, so at a midpoint the error is the interpolant
    of the nodal errors plus the interpolation error of the exact solution:
    ``|H(e)| <= max(|e_k|, |e_k+1|) + h/8 |e'_k - e'_k+1|`` with ``e' ~ L e`` (hL/4 <= 0.5
    here), and ``H(x) - x`` computed from the reference.  So each midpoint error must lie
    below 1.5 x its neighbours' plus 1.5 x the exact solution's interpolation error.
    """
    plant, ctrl = TwoLinkArm(), PassivityArm()
    f = library_closed_loop(plant, ctrl)
    x0 = np.array([0.6, 0.3, 0.0, 0.0])
    dt = solver.dt
    nodes = np.arange(0, 21) * dt
    mids = nodes[:-1] + dt / 2
    te = np.sort(np.concatenate([nodes, mids]))
    t_final = float(nodes[-1])
    ref = simulate(plant, ctrl, [x0], t_final, solver=Dopri5(rtol=1e-12, atol=1e-14), t_eval=te).x[0]
    traj = simulate(plant, ctrl, [x0], t_final, solver=solver, t_eval=te)
    err = np.max(np.abs(traj.x[0] - ref), axis=1)
    e_node, e_mid = err[0::2], err[1::2]
    neighbour = np.maximum(e_node[:-1], e_node[1:])
    r_node, r_mid = ref[0::2], ref[1::2]
    slope = f(0, r_node)
    hermite = (r_node[:-1] + r_node[1:]) / 2 + dt / 8 * (slope[:-1] - slope[1:])
    interp = np.max(np.abs(hermite - r_mid), axis=1)
    assert np.all(e_mid <= 1.5 * neighbour + 1.5 * interp)
    assert np.max(e_mid) > 1e-4  # the errors compared are the method's, not round-off


# ---------------------------------------------------------------------------------------------
# 8. Sampled-data control (zero-order hold)
# ---------------------------------------------------------------------------------------------
def test_zero_order_hold_is_piecewise_constant_and_sampled_at_k_Ts():
    plant, ctrl = TwoLinkArm(), PassivityArm()
    Ts = 0.1
    te = np.arange(0, 201) * 0.005  # 20 output rows per sample period, 1 s
    traj = simulate(plant, ctrl, [ARM_X0], 1.0, solver=ACCURATE, t_eval=te, sample_period=Ts)
    assert traj.sample_period == Ts
    u, x = traj.u[0], traj.x[0]
    k = np.floor(te / Ts + 1e-9).astype(int)
    for j in range(10):
        rows = np.flatnonzero(k == j)
        assert rows.size == 20 and np.isclose(te[rows[0]], j * Ts)
        np.testing.assert_array_equal(u[rows], np.broadcast_to(u[rows[0]], u[rows].shape))
        # the held value is the law at the sample instant's state
        np.testing.assert_allclose(u[rows[0]], ctrl.u(plant, x[rows[0]]), rtol=1e-12, atol=1e-12)
    # t = 1 s is the 11th sample instant: its row holds the new sample
    np.testing.assert_allclose(u[-1], ctrl.u(plant, x[-1]), rtol=1e-12, atol=1e-12)
    # it really is held: the live law differs from it inside a period
    assert np.max(np.abs(ctrl.u(plant, x) - u)) > 0.1


def test_zero_order_hold_plant_is_integrated_accurately():
    """With u held, each period is an ODE with constant input: compare with DOP853 period by
    period, using the hand-written arm with u frozen at the sample's value.  The held torque
    excites the arm (rates reach ~70 rad/s), so the tolerance is 1e-7 relative to max |x|."""
    plant, ctrl = TwoLinkArm(), PassivityArm()
    Ts, n_periods = 0.05, 20
    te = np.linspace(0.0, 1.0, 81)
    traj = simulate(plant, ctrl, [ARM_X0], 1.0, solver=ACCURATE, t_eval=te, sample_period=Ts)
    dynamics, _ = two_link_model(plant)
    _, control = two_link_closed_loop(plant, ctrl)
    x = ARM_X0.copy()
    ref = []
    for k in range(n_periods):
        u_k = control(x)
        seg = te[(te >= k * Ts - 1e-12) & (te < (k + 1) * Ts - 1e-12)]
        sol = solve_ivp(lambda t, y: dynamics(y, u_k), (k * Ts, (k + 1) * Ts), x, method="DOP853",
                        dense_output=True, **ORACLE_TOL)
        ref.append(sol.sol(seg).T)
        x = sol.y[:, -1]
    ref.append(x[None])
    ref = np.concatenate(ref)
    np.testing.assert_allclose(traj.x[0], ref, rtol=0, atol=1e-7 * np.max(np.abs(ref)))


def test_zero_order_hold_tends_to_continuous_feedback_linearly():
    """Holding u for Ts perturbs the loop by O(Ts): the error at t = 2 vs the continuous run
    falls with slope ~1 in Ts (a first-order perturbation of the vector field)."""
    plant, ctrl = TwoLinkArm(), PassivityArm()
    cont = simulate(plant, ctrl, [ARM_X0], 2.0, solver=ACCURATE, t_eval=[2.0]).x[0, -1]
    periods = [0.04, 0.02, 0.01, 0.005]
    err = [np.max(np.abs(simulate(plant, ctrl, [ARM_X0], 2.0, solver=ACCURATE, t_eval=[2.0],
                                  sample_period=Ts).x[0, -1] - cont)) for Ts in periods]
    slope = np.polyfit(np.log(periods), np.log(err), 1)[0]
    assert abs(slope - 1.0) <= 0.2


def test_euler_with_continuous_control_is_the_sampled_loop_with_Ts_equal_dt():
    """The report's loop (u evaluated at each step's start) = Euler(dt) with sample_period=dt."""
    plant, ctrl = TwoLinkArm(), PassivityArm()
    a = simulate(plant, ctrl, [ARM_X0], 2.0, solver=Euler(dt=0.01))
    b = simulate(plant, ctrl, [ARM_X0], 2.0, solver=Euler(dt=0.01), sample_period=0.01)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(b.x, a.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.u, a.u, rtol=1e-12, atol=1e-11)


# ---------------------------------------------------------------------------------------------
# 9. Divergence
# ---------------------------------------------------------------------------------------------
def test_diverging_run_is_cut_and_leaves_its_batch_alone(tmp_path):
    plant, ctrl, solver = TwoLinkArm(), PassivityArm(), Euler(dt=0.01)
    x0 = np.array([ARM_X0, [1.0, 2.0, 100.0, 100.0], [0.2, -0.3, 0.5, 0.0]])
    traj = simulate(plant, ctrl, x0, 5.0, solver=solver)
    assert traj.status.tolist() == [Status.OK, Status.DIVERGED, Status.OK]
    np.testing.assert_array_equal(traj.t_end[[0, 2]], 5.0)
    t_end = traj.t_end[1]
    assert 0.0 < t_end < 5.0
    before, after = traj.t < t_end - 1e-12, traj.t > t_end + 1e-12
    assert before.sum() >= 2 and after.sum() >= 2
    assert np.all(np.isfinite(traj.x[1, before])) and np.all(np.abs(traj.x[1, before]) <= 1e6)
    for a in (traj.x[1, after], traj.u[1, after], traj.V[1, after]):
        assert np.all(np.isnan(a))
    assert traj.describe_status(1).startswith("diverged at t = ")
    # the other runs are the runs alone
    for i in (0, 2):
        alone = simulate(plant, ctrl, x0[i : i + 1], 5.0, solver=solver)
        np.testing.assert_allclose(traj.x[i], alone.x[0], rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(traj.u[i], alone.u[0], rtol=1e-14, atol=1e-14)
    # the CSV holds exactly the finite rows, run by run
    path = traj.to_csv(tmp_path / "runs.csv")
    header = path.read_text().splitlines()[0]
    assert header == "run,t,q1,q2,dq1,dq2,u1,u2,V"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.all(np.isfinite(data))
    n_finite = int(np.sum(np.all(np.isfinite(traj.x[1]), axis=1)))
    assert np.bincount(data[:, 0].astype(int)).tolist() == [traj.t.size, n_finite, traj.t.size]
    rows_1 = data[data[:, 0] == 1]
    np.testing.assert_allclose(rows_1[:, 2:6], traj.x[1, :n_finite], rtol=1e-9, atol=1e-12)


def test_max_steps_stops_the_run_with_its_own_status():
    """A step budget too small for t_final ends the run with MAX_STEPS at t_end < t_final;
    the rows up to t_end are computed, those after it are NaN."""
    plant, ctrl = ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV)
    traj = simulate(plant, ctrl, [SCALAR_X0], 1.0, solver=Dopri5(max_steps=5))
    assert traj.status[0] == Status.MAX_STEPS and traj.n_steps[0] + traj.n_rejected[0] == 5
    t_end = traj.t_end[0]
    assert 0.0 < t_end < 1.0
    assert np.all(np.isfinite(traj.x[0, traj.t <= t_end])) and np.all(np.isnan(traj.x[0, traj.t > t_end]))
    assert traj.describe_status(0) == f"max steps at t = {t_end:.6g} s"


def test_max_step_bounds_the_adaptive_step():
    plant, ctrl = ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV)
    free = simulate(plant, ctrl, [SCALAR_X0], 1.0)
    capped = simulate(plant, ctrl, [SCALAR_X0], 1.0, solver=Dopri5(max_step=0.01))
    assert free.n_steps[0] < 50 and capped.n_steps[0] >= 100
    np.testing.assert_allclose(capped.x, free.x, rtol=0, atol=1e-5)  # both within rtol 1e-6


def test_large_euler_step_diverges():
    """The report-style Euler loop with dt = 0.5 is unstable for the arm (|1 + h lambda| > 1)."""
    traj = simulate(TwoLinkArm(), PassivityArm(), [ARM_X0], 50.0, solver=Euler(dt=0.5))
    assert traj.status[0] == Status.DIVERGED and traj.t_end[0] < 50.0
    assert np.all(np.isnan(traj.x[0, traj.t > traj.t_end[0]]))


def test_divergence_bound_cuts_at_the_first_exceedance():
    """With a bound of 3 the run stops at the end of the step on which a state first leaves
    ``|x_i| <= 3``: no earlier than the crossing time t* (located on a 0.1 ms grid of the
    unbounded run, here t* = 0.035 s: dq2 swings past -3 rad/s) and within a step or two of
    it (the mean step over [0, t*] at rtol 1e-10 is 2 ms)."""
    plant, ctrl = TwoLinkArm(), PassivityArm()
    te = np.linspace(0.0, 0.5, 5001)
    free = simulate(plant, ctrl, [ARM_X0], 0.5, solver=ACCURATE, t_eval=te)
    outside = np.max(np.abs(free.x[0]), axis=1) > 3.0
    assert outside.any()
    t_star = te[np.argmax(outside)]
    cut = simulate(plant, ctrl, [ARM_X0], 0.5, solver=ACCURATE, t_eval=te, divergence_bound=3.0)
    assert cut.status[0] == Status.DIVERGED
    assert t_star - 1e-4 <= cut.t_end[0] <= t_star + 5e-3
    # The computed rows are a prefix, equal to the unbounded run's.  Rows inside the step that
    # left the bound are not computed either, so the last one lies up to a step before t_end.
    ok = cut.valid[0]
    n_ok = int(ok.sum())
    assert ok[:n_ok].all() and not ok[n_ok:].any()
    assert cut.t_end[0] - 5e-3 <= te[n_ok - 1] < cut.t_end[0]
    np.testing.assert_allclose(cut.x[0, ok], free.x[0, ok], rtol=0, atol=1e-12)
    assert np.all(np.isnan(cut.x[0, te > cut.t_end[0]]))


# ---------------------------------------------------------------------------------------------
# 10. Batch semantics
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "plant, ctrl, x0",
    [(TwoLinkArm(), PassivityArm(), ARM_X0), (ScalarArm(), BacksteppingScalarArm(), SCALAR_X0),
     (RigidBody(), PassivityAttitude(), BODY_X0)],
    ids=["two-link", "scalar-arm", "rigid-body"],
)
def test_single_run_is_not_squeezed(plant, ctrl, x0):
    traj = simulate(plant, ctrl, [x0], 1.0, t_eval=[0.0, 0.5, 1.0])
    n, m = plant.n_states, plant.n_inputs
    assert traj.x.shape == (1, 3, n) and traj.u.shape == (1, 3, m) and traj.V.shape == (1, 3)
    assert traj.status.shape == traj.t_end.shape == traj.n_steps.shape == traj.n_rejected.shape == (1,)
    assert traj.n_runs == 1 and traj.ok.tolist() == [True]


@pytest.mark.parametrize("lanes", [True, False], ids=["lane path", "scalar path"])
def test_large_batch_on_threads_equals_runs_alone(lanes):
    """100 random runs (more than the threading threshold of any small core count), each
    adaptive with its own step sequence, equal the same runs simulated one at a time on the
    same path, bit for bit (the default takes the lane path for the batch and the scalar path
    for a run alone, whose maths rounds differently: tests/test_lanes_simulate.py)."""
    rng = np.random.default_rng(7)
    x0 = np.column_stack([rng.uniform(-np.pi, np.pi, (100, 2)), rng.uniform(-3, 3, (100, 2))])
    plant, ctrl = TwoLinkArm(), PassivityArm()
    te = np.linspace(0.0, 2.0, 21)
    batch = simulate(plant, ctrl, x0, 2.0, t_eval=te, lanes=lanes)
    assert batch.x.shape == (100, 21, 4) and np.all(batch.status == Status.OK)
    assert np.ptp(batch.n_steps) > 0  # the runs do adapt independently
    for i in range(100):
        alone = simulate(plant, ctrl, x0[i : i + 1], 2.0, t_eval=te, lanes=lanes)
        np.testing.assert_array_equal(batch.x[i], alone.x[0])
        np.testing.assert_array_equal(batch.V[i], alone.V[0])
        assert batch.n_steps[i] == alone.n_steps[0] and batch.n_rejected[i] == alone.n_rejected[0]


def _random_states(plant, B, rng):
    if isinstance(plant, TwoLinkArm):
        return np.column_stack([rng.uniform(-np.pi, np.pi, (B, 2)), rng.uniform(-3, 3, (B, 2))])
    if isinstance(plant, ScalarArm):
        return np.column_stack([rng.uniform(-2, 2, B), rng.uniform(-1, 1, B), rng.uniform(-3, 3, B)])
    return np.column_stack([rng.uniform(-0.5, 0.5, (B, 3)), rng.uniform(-1.0, 1.0, (B, 3))])


@pytest.mark.parametrize(
    "plant, ctrl",
    [
        (TwoLinkArm(D=0.2), PassivityArm(k1=3.0)),
        (ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.REPORT)),
        (ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV, k=2.0)),
        *[(RigidBody(kinematics=k), PassivityAttitude()) for k in KINEMATICS],
    ],
    ids=["two-link", "scalar-report", "scalar-lyapunov", *[f"rigid-{k.name}" for k in KINEMATICS]],
)
@pytest.mark.parametrize("solver", [Dopri5(rtol=1e-8, atol=1e-10), RK4(dt=0.01)], ids=["dopri5", "rk4"])
def test_batch_equals_runs_alone(plant, ctrl, solver):
    x0 = _random_states(plant, 6, np.random.default_rng(8))
    te = np.linspace(0, 3, 7)
    batch = simulate(plant, ctrl, x0, 3.0, solver=solver, t_eval=te)
    assert np.all(batch.status == Status.OK)
    for i in range(6):
        alone = simulate(plant, ctrl, x0[i : i + 1], 3.0, solver=solver, t_eval=te)
        np.testing.assert_allclose(batch.x[i], alone.x[0], rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(batch.u[i], alone.u[0], rtol=1e-14, atol=1e-14)
        assert batch.n_steps[i] == alone.n_steps[0]


def test_select_cuts_every_per_run_field():
    from lasalle.errors import ShapeError

    ctrls = [PassivityArm(k1=k) for k in (0.5, 1.0, 2.0)]
    tr = simulate(TwoLinkArm(), ctrls, [[1.0, 2.0, 0.0, 0.0]] * 3, 1.0, solver=RK4(dt=0.01), monitor=True)
    sub = tr.select([2, 0])
    np.testing.assert_array_equal(sub.x, tr.x[[2, 0]])
    assert sub.controllers == (ctrls[2], ctrls[0]) and sub.controller is ctrls[2]
    np.testing.assert_array_equal(sub.monitor.V_rises, tr.monitor.V_rises[[2, 0]])
    assert sub.select(slice(1, 2)).x.shape == (1, tr.t.size, 4)  # batch axis kept
    with pytest.raises(ShapeError, match="at least one"):
        tr.select([])
