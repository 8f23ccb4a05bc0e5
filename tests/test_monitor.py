"""Along-trajectory monitors: ``simulate(..., monitor=True)``.

Sources: the storage identities of the designs (report sections I and III; Khalil,
*Nonlinear Systems*, 3rd ed., ch. 6): for the two-link arm ``V_dot = nu^T dq - dq^T D dq``
with ``nu = u - g(q) + Kp e``; for the attitude ``U_dot = nu^T omega`` exactly; for the open
loop ``E_dot = u^T dq - dq^T D dq``.  The backstepping counterexample state is the
closed-form one of tests/test_controllers.py: at ``x = (q_r - 1, 0, 2)``,
``V1_dot = (m - 2)/m^2 > 0``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid

from lasalle import (
    MRP,
    BacksteppingLaw,
    BacksteppingScalarArm,
    Dopri5,
    Euler,
    Gibbs,
    ParameterError,
    PassivityArm,
    PassivityAttitude,
    ReportRodrigues,
    RigidBody,
    ScalarArm,
    TwoLinkArm,
    ZeroInput,
    simulate,
)

ACCURATE = Dopri5(rtol=1e-10, atol=1e-12)
rng = np.random.default_rng(20261213)


def _arm_states(B: int) -> np.ndarray:
    x0 = np.zeros((B, 4))
    x0[:, :2] = rng.uniform(-np.pi, np.pi, (B, 2))
    x0[:, 2:] = rng.uniform(-2, 2, (B, 2))
    return x0


@pytest.mark.parametrize("D", [0.0, 0.3])
def test_passivity_arm_certified_along_accurate_runs(D):
    tr = simulate(TwoLinkArm(D=D), PassivityArm(), _arm_states(6), 10.0, solver=ACCURATE, monitor=True)
    m = tr.monitor
    assert np.all(tr.ok)
    assert np.all(m.V_nonincreasing), m.V_rise_excess
    assert np.all(m.passive), m.passivity_margin


def test_two_link_supply_minus_storage_is_the_dissipated_energy():
    """S(t) - (V(t) - V(0)) = int dq^T D dq dt (>= 0), checked by the trapezoid rule on a fine grid."""
    D = 0.4
    t = np.linspace(0.0, 5.0, 5001)
    tr = simulate(TwoLinkArm(D=D), PassivityArm(), [[1.0, 2.0, 0.0, 0.0]], 5.0, solver=ACCURATE, t_eval=t,
                  monitor=True)
    dq = tr.x[0, :, 2:]
    dissipated = trapezoid(D * np.sum(dq * dq, axis=1), t)
    gap = tr.monitor.supply[0, -1] - (tr.V[0, -1] - tr.V[0, 0])
    # trapezoid error on dt = 1e-3 for this signal is ~1e-6 relative; the run's own error ~1e-9
    assert gap == pytest.approx(dissipated, rel=1e-5)


@pytest.mark.parametrize("kin", [ReportRodrigues(), Gibbs(), MRP()], ids=lambda k: k.name)
def test_attitude_storage_equals_supply(kin):
    """U_dot = nu^T omega holds with equality (lossless), so S(t) = U(t) - U(0) at every output."""
    x0 = [[-0.02, 0.0, 0.045, 0.004, -0.007, 0.017], [0.5, 0.5, 0.5, 0.6, 0.6, 0.6]]
    tr = simulate(RigidBody(kinematics=kin), PassivityAttitude(), x0, 20.0, solver=ACCURATE, monitor=True)
    m = tr.monitor
    np.testing.assert_allclose(m.supply, tr.V - tr.V[:, :1], atol=1e-9)
    assert np.all(m.V_nonincreasing)
    assert np.all(m.passive)


def test_open_loop_energy_monitor():
    tr = simulate(TwoLinkArm(D=0.5), ZeroInput(), _arm_states(4), 10.0, solver=ACCURATE, monitor=True)
    assert np.all(tr.monitor.V_nonincreasing)
    assert np.all(tr.monitor.passive)
    np.testing.assert_array_equal(tr.monitor.supply, 0.0)  # u = 0: no energy supplied


def test_lyapunov_backstepping_never_rises_and_has_no_passivity_claim():
    x0 = rng.uniform(-2, 2, (6, 3))
    tr = simulate(ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV), x0, 20.0, solver=ACCURATE,
                  monitor=True)
    assert np.all(tr.monitor.V_nonincreasing)
    assert tr.monitor.supply is None and tr.monitor.passive is None


def test_report_backstepping_law_rise_is_flagged():
    plant, ctrl = ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.REPORT)
    x_bad = np.array([[ctrl.q_ref - 1.0, 0.0, 2.0]])
    assert ctrl.V_dot(plant, x_bad)[0] > 0.1  # closed form (m - 2)/m^2 = 0.125
    tr = simulate(plant, ctrl, x_bad, 2.0, solver=ACCURATE, monitor=True)
    m = tr.monitor
    assert m.V_rises[0] > 0 and m.V_rise_excess[0] > 0
    assert 0.0 < m.t_V_rise[0] <= 2.0


def test_sign_flipped_damping_is_flagged():
    """Mutation: k1 < 0 injects energy; the monitor must see V rise (constructed past validation)."""
    bad = PassivityArm()
    object.__setattr__(bad, "k1", -1.0)
    tr = simulate(TwoLinkArm(), bad, [[0.5, 0.2, 0.5, -0.5]], 3.0, solver=ACCURATE, monitor=True)
    assert tr.monitor.V_rises[0] > 0
    # the modified plant stays passive for any input: the supply accounts for the injected energy
    assert tr.monitor.passive[0]


def test_sampled_control_breaks_the_decrease_but_not_the_plant_passivity():
    """A digital controller at Ts = 0.01 s lets V rise on some steps (the ZOH input is not the
    continuous law); V(t) - V(0) <= int nu^T dq still holds, being a property of the plant."""
    tr = simulate(TwoLinkArm(), PassivityArm(), [[1.0, 2.0, 0.0, 0.0]], 10.0, solver=ACCURATE, sample_period=0.01,
                  monitor=True)
    assert tr.monitor.V_rises[0] > 0
    assert tr.monitor.passive[0]


def test_euler_tolerance_covers_its_own_error():
    """With a fixed step the tolerance is the step's first-order error estimate h (k_1 - k_0)/2."""
    tr = simulate(TwoLinkArm(), PassivityArm(), [[1.0, 2.0, 0.0, 0.0]], 5.0, solver=Euler(dt=1e-3), monitor=True)
    assert tr.monitor.V_nonincreasing[0] and tr.monitor.passive[0]


def test_monitor_off_by_default_and_validated():
    tr = simulate(TwoLinkArm(), PassivityArm(), [[1.0, 2.0, 0.0, 0.0]], 1.0)
    assert tr.monitor is None
    with pytest.raises(ParameterError, match="monitor must be True or False; got 'yes'"):
        simulate(TwoLinkArm(), PassivityArm(), [[1.0, 2.0, 0.0, 0.0]], 1.0, monitor="yes")


def test_monitor_does_not_change_the_trajectory():
    x0 = _arm_states(3)
    a = simulate(TwoLinkArm(), PassivityArm(), x0, 5.0)
    b = simulate(TwoLinkArm(), PassivityArm(), x0, 5.0, monitor=True)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.n_steps, b.n_steps)
