"""Tests of the default report (lasalle.report): cases, per-run summaries, files written.

Oracles used here:

* the course report's printed values: rho(0) = [-0.02, 0, 0.045], omega(0) = [0.004, -0.007,
  0.017] rad/s (section III.C), q0 = [1, 2] (I.C), q0 = 1 rad and q_ref = 0.3 rad (II.C);
* hand-computed settling times of synthetic error signals (exact by construction);
* the closed-form limit of the two-link torque, g(q_ref) = (19.878, 5.421) N m, and the
  Lyapunov law's V1_dot = -dq^2 - k z^2 (so q -> q_ref).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import lasalle as L
from lasalle.errors import ParameterError
from lasalle.report import cases as C
from lasalle.report import settling_time, summarize, tracking_error


def test_default_cases_are_the_report_values():
    assert C.RIGID_BODY_RHO0 == (-0.02, 0.0, 0.045)
    assert C.RIGID_BODY_OMEGA0 == (0.004, -0.007, 0.017)
    assert C.TWO_LINK_Q0 == (1.0, 2.0) and C.TWO_LINK_DQ0 == (0.0, 0.0)
    assert C.SCALAR_ARM_Q0 == 1.0 and C.SCALAR_ARM_DQ0 == 0.0 and C.SCALAR_ARM_XI0 == 0.0
    assert C.REPORT_SOLVER == L.Dopri5(rtol=1e-9, atol=1e-12)


def test_settling_time_of_synthetic_signals():
    t = np.arange(11.0)
    e = np.array([1.0, 0.5, 0.3, 0.1, 0.05, 0.02, 0.01, 0.0, 0.0, 0.0, 0.0])
    # 2 % of the peak 1.0: the last sample above 0.02 is t = 4 (0.05), so it settles at t = 5
    assert settling_time(t, e) == 5.0
    # 20 %: the last sample above 0.2 is t = 2 (0.3)
    assert settling_time(t, e, band=0.2) == 3.0
    assert settling_time(t, np.zeros(11)) == 0.0
    assert settling_time(t, np.linspace(0.0, 1.0, 11)) is None  # largest at the end: never settles
    with pytest.raises(ParameterError, match=r"band must lie in \(0, 1\); got 1.5"):
        settling_time(t, e, band=1.5)


def test_summary_of_a_diverged_run():
    tr = L.simulate(L.TwoLinkArm(), L.PassivityArm(), [[1, 2, 0, 0], [0.4, 0, 0, 0]], 50.0, solver=L.Euler(dt=0.5))
    bad, good = summarize(tr)
    assert bad.status is L.Status.DIVERGED and bad.settling_time is None
    assert bad.description.startswith("diverged at t =") and bad.t_last < 50.0
    # run 1 starts at the equilibrium: zero error all along, torque g(q_ref) throughout
    assert good.status is L.Status.OK and good.final_error == 0.0 and good.settling_time == 0.0
    g2 = 1.5 * 9.81 * 0.4 * math.cos(0.4)
    assert good.peak_u == pytest.approx(math.hypot(4.0 * 9.81 * 0.4 * math.cos(0.4) + g2, g2), rel=1e-12)


def test_tracking_error_per_system():
    x = np.array([[[1.0, 2.0, 0.0, 0.0]]])
    tr = L.simulate(L.TwoLinkArm(), L.PassivityArm(), x[0], 0.1, solver=L.RK4(dt=0.1))
    np.testing.assert_allclose(tracking_error(tr)[0, 0], math.hypot(0.6, 2.0))
    tr = L.simulate(L.RigidBody(), L.PassivityAttitude(), [[0.3, 0, 0.4, 0, 0, 0]], 0.1, solver=L.RK4(dt=0.1))
    np.testing.assert_allclose(tracking_error(tr)[0, 0], 0.5)
