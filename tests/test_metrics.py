"""Tests of ``lasalle.metrics`` on signals whose answer is known in closed form.

Trajectories are built directly from synthetic arrays (the plant and controller only say which
coordinates have a reference); one end-to-end check runs ``lasalle.simulate``.

Oracles used here:

* first-order decay ``e(t) = e0 exp(-t/tau)``: the fraction-``f`` settling time is
  ``tau ln(1/f)`` (``tau ln 50`` at 2 %); no overshoot;
* the underdamped second-order step response ``y = 1 - exp(-zeta wn t) (cos wd t +
  zeta / sqrt(1 - zeta^2) sin wd t)``, ``wd = wn sqrt(1 - zeta^2)``: overshoot
  ``exp(-zeta pi / sqrt(1 - zeta^2))``; its 2 % settling time is the last root of
  ``|y - 1| = 0.02``, found by ``scipy.optimize.brentq`` on the closed form;
* ``int_0^T A^2 sin^2(w t) dt = A^2 T / 2`` over whole periods (the trapezoid rule is exact
  to round-off for a periodic integrand over whole periods); ``max |A sin| = A``;
* an alternating ``+1, -1, ...`` input (chattering index exactly 1), a ramp (exactly 0), a
  sinusoid sampled ``P`` times a period (``2 / P`` up to the end effects);
* a run with a NaN tail (status DIVERGED): the same closed forms on the valid prefix.

Tolerances: the metrics interpolate linearly between output samples, so on a grid of step
``dt`` a crossing time is off by ``O(dt^2 |e''| / |e'|)`` and a sampled maximum by
``O(dt^2 |y''|)``; each test states its bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import lasalle as L
from lasalle import metrics as M
from lasalle.errors import IncompatibleSystemError, ParameterError, ShapeError
from lasalle.report import summarize
from lasalle.report.cases import REPORT_SOLVER, T_FINAL, TWO_LINK_DQ0, TWO_LINK_Q0


def make_traj(t, x, u, plant, controller, status=None):
    """A Trajectory from arrays ``t (T,)``, ``x (B, T, n)``, ``u (B, T, m)``."""
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    B, T = x.shape[:2]
    status = np.zeros(B, dtype=np.int64) if status is None else np.asarray(status, dtype=np.int64)
    valid = np.all(np.isfinite(x), axis=-1)
    t_end = np.array([t[np.flatnonzero(v)[-1]] if v.any() else t[0] for v in valid])
    zeros = np.zeros(B, dtype=np.int64)
    return L.Trajectory(t=t, x=x, u=u, V=np.zeros((B, T)), status=status, t_end=t_end, n_steps=zeros,
                        n_rejected=zeros, plant=plant, controller=controller, solver=None)


def scalar_traj(t, q, tau=None, q_ref=0.3, status=None):
    """Scalar arm runs with ``q (B, T)`` (dq, xi zero) and input ``tau (B, T)``."""
    q = np.atleast_2d(q)
    x = np.stack([q, np.zeros_like(q), np.zeros_like(q)], axis=-1)
    u = np.zeros_like(q)[..., None] if tau is None else np.atleast_2d(tau)[..., None]
    return make_traj(t, x, u, L.ScalarArm(), L.BacksteppingScalarArm(q_ref=q_ref), status)


def two_link_traj(t, q1, q2, u=None, q_ref=(0.4, 0.0), status=None):
    q1, q2 = np.atleast_2d(q1), np.atleast_2d(q2)
    x = np.stack([q1, q2, np.zeros_like(q1), np.zeros_like(q1)], axis=-1)
    u = np.zeros(q1.shape + (2,)) if u is None else np.asarray(u)
    return make_traj(t, x, u, L.TwoLinkArm(), L.PassivityArm(q_ref=q_ref), status)


def step_response(t, zeta, wn):
    """Unit step response of ``wn^2 / (s^2 + 2 zeta wn s + wn^2)``, ``0 < zeta < 1``."""
    wd = wn * math.sqrt(1.0 - zeta**2)
    return 1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * t))


# ---------------------------------------------------------------------------------------------
# error signal
# ---------------------------------------------------------------------------------------------
def test_error_signal_is_the_distance_to_the_set_point():
    t = np.array([0.0, 1.0])
    tr = two_link_traj(t, [[1.0, 0.4]], [[2.0, 0.0]])
    np.testing.assert_allclose(M.error_signal(tr), [[math.hypot(0.6, 2.0), 0.0]], rtol=1e-15)
    tr = scalar_traj(t, [[1.0, 0.2]])
    np.testing.assert_allclose(M.error_signal(tr), [[0.7, 0.1]], rtol=1e-14)
    x = np.array([[[0.3, 0.0, 0.4, 1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]])
    tr = make_traj(t, x, np.zeros((1, 2, 3)), L.RigidBody(), L.PassivityAttitude())
    np.testing.assert_allclose(M.error_signal(tr), [[0.5, 0.0]], rtol=1e-15)  # |rho|, omega ignored


def test_zero_input_has_no_set_point():
    t = np.array([0.0, 1.0])
    tr = make_traj(t, np.zeros((1, 2, 3)), np.zeros((1, 2, 1)), L.ScalarArm(), L.ZeroInput())
    for f in (M.error_signal, M.settling_time, M.overshoot, M.final_error):
        with pytest.raises(IncompatibleSystemError, match="ZeroInput controller has no set point"):
            f(tr)
    # the input metrics need no set point
    assert M.peak_input(tr).tolist() == [0.0] and M.input_energy(tr).tolist() == [0.0]
    assert M.chattering_index(tr).tolist() == [0.0]


# ---------------------------------------------------------------------------------------------
# settling time
# ---------------------------------------------------------------------------------------------
def test_settling_time_of_first_order_decays_is_tau_ln_50():
    # e = exp(-t/tau) on dt = 0.01: the chord of a convex e lies above it by at most
    # dt^2 max|e''| / 8, so the interpolated crossing is late by at most about dt^2 / (8 tau)
    # (times exp(dt/tau) < 1.05 for the largest e'' in the interval)
    dt = 0.01
    t = np.linspace(0.0, 40.0, 4001)
    taus = np.array([0.5, 1.0, 2.0, 5.0])
    tr = scalar_traj(t, 0.3 + 0.7 * np.exp(-t[None, :] / taus[:, None]))
    bound = 1.05 * dt**2 / (8.0 * taus)
    for fraction in (0.02, 0.05):
        ts = M.settling_time(tr, fraction=fraction)
        assert ts.shape == (4,)
        late = ts - taus * math.log(1.0 / fraction)
        assert np.all(late >= -1e-12) and np.all(late <= bound), late
    # the same in the other direction (start below q_ref): the error is |q - q_ref|
    tr = scalar_traj(t, 0.3 - 2.0 * np.exp(-t / 2.0))
    np.testing.assert_allclose(M.settling_time(tr), [2.0 * math.log(50.0)], atol=1e-5)


def test_settling_time_of_an_underdamped_response_is_the_last_root_of_the_band():
    zeta, wn, dt = 0.3, 2.0, 1e-3
    t = np.arange(0.0, 20.0 + dt / 2, dt)
    tr = scalar_traj(t, step_response(t, zeta, wn), q_ref=1.0)

    # oracle: the last crossing of |y - 1| = 0.02 on the closed form; beyond the envelope time
    # exp(-zeta wn t) / sqrt(1 - zeta^2) = 0.02 the error stays inside the band
    def g(s):
        return abs(step_response(np.array(s), zeta, wn) - 1.0) - 0.02

    t_env = math.log(50.0 / math.sqrt(1.0 - zeta**2)) / (zeta * wn)
    s = np.linspace(0.0, t_env, 200001)
    gs = g(s)
    k = np.flatnonzero((gs[:-1] > 0) & (gs[1:] <= 0))[-1]
    t_settle = brentq(g, s[k], s[k + 1], xtol=1e-14)
    assert 0.8 * t_env < t_settle <= t_env
    # linear interpolation of a smooth crossing on dt = 1e-3: error ~ dt^2 |e''|/|e'| < 1e-5 s
    np.testing.assert_allclose(M.settling_time(tr), [t_settle], atol=1e-5)


def test_settling_time_edge_cases():
    t = np.linspace(0.0, 10.0, 11)
    q = np.stack([
        np.full(11, 0.3),                     # on the set point throughout: 0
        0.3 + np.linspace(1.0, 0.5, 11),      # still at half its initial error: not settled
        0.3 + np.r_[1.0, 0.5, np.zeros(9)],   # crosses 0.02 between t = 1 and t = 2
    ])
    ts = M.settling_time(scalar_traj(t, q))
    assert ts[0] == 0.0 and ts[1] == math.inf
    # linear crossing of 0.02 on the segment 0.5 -> 0: t = 1 + (0.5 - 0.02) / 0.5
    assert ts[2] == pytest.approx(1.0 + 0.48 / 0.5, abs=1e-14)
    assert not np.any(np.isnan(ts))


def test_settling_time_of_a_run_started_on_the_set_point_is_relative_to_its_peak():
    # rho(0) = 0 but omega(0) != 0: rho2 = t exp(-t) peaks at 1/e; 2 % of the peak is crossed at
    # the root of t exp(-t) = 0.02 / e beyond t = 1
    t = np.linspace(0.0, 20.0, 20001)
    r = t * np.exp(-t)
    x = np.zeros((1, t.size, 6))
    x[0, :, 1] = r
    tr = make_traj(t, x, np.zeros((1, t.size, 3)), L.RigidBody(), L.PassivityAttitude())
    root = brentq(lambda s: s * math.exp(-s) - 0.02 / math.e, 1.0, 20.0, xtol=1e-14)
    np.testing.assert_allclose(M.settling_time(tr), [root], atol=1e-5)
    assert M.overshoot(tr).tolist() == [0.0]  # every component starts on its reference


def test_settling_fraction_is_checked():
    tr = scalar_traj(np.array([0.0, 1.0]), [[1.0, 0.3]])
    for bad in (0.0, 1.0, -0.1, 2.0, "0.02"):
        with pytest.raises(ParameterError, match=r"fraction must lie in \(0, 1\)"):
            M.settling_time(tr, fraction=bad)


# ---------------------------------------------------------------------------------------------
# overshoot
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.5, 0.7])
def test_overshoot_of_an_underdamped_step_is_the_closed_form(zeta):
    # peak of the sampled response on dt = 1e-3: off by <= dt^2 |y''| / 2 < 1e-5 (wn = 2)
    wn, dt = 2.0, 1e-3
    t = np.arange(0.0, 30.0, dt)
    tr = scalar_traj(t, step_response(t, zeta, wn), q_ref=1.0)
    expected = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    np.testing.assert_allclose(M.overshoot(tr), [expected], atol=1e-5)
    assert M.overshoot_components(tr).shape == (1, 1)
    # scaled and mirrored (start above the reference, overshoot below it): the same fraction
    tr = scalar_traj(t, 2.0 - 3.0 * step_response(t, zeta, wn), q_ref=-1.0)
    np.testing.assert_allclose(M.overshoot(tr), [expected], atol=1e-5)


def test_overshoot_per_component_and_its_max():
    dt = 1e-3
    t = np.arange(0.0, 30.0, dt)
    os3 = math.exp(-0.3 * math.pi / math.sqrt(1.0 - 0.09))
    os6 = math.exp(-0.6 * math.pi / math.sqrt(1.0 - 0.36))
    # q1: 1 -> 0.4 underdamped (zeta 0.3); q2: 2 -> 0 first-order (no overshoot)
    q1 = 1.0 - 0.6 * step_response(t, 0.3, 2.0)
    q2 = 2.0 * np.exp(-t)
    tr = two_link_traj(t, [q1, q2], [q2, q1])  # run 1 swaps them: q1 decays, q2 overshoots
    c = M.overshoot_components(tr)
    assert c.shape == (2, 2)
    np.testing.assert_allclose(c[0], [os3, 0.0], atol=1e-5)
    # run 1: q1 = 2 exp(-t) -> 0.4 crosses 0.4 (excursion 0.4 past a 1.6 offset); q2 = q1 of run 0
    # approaches 0 from above and never crosses it
    np.testing.assert_allclose(c[1], [0.4 / 1.6, 0.0], atol=1e-5)
    np.testing.assert_allclose(M.overshoot(tr), [os3, 0.25], atol=1e-5)
    # rigid body: rho1 from -0.02 overshoots 0 (zeta 0.6), rho2 starts at 0 and moves (skipped),
    # rho3 decays from 0.045
    x = np.zeros((1, t.size, 6))
    x[0, :, 0] = -0.02 * (1.0 - step_response(t, 0.6, 1.0))
    x[0, :, 1] = 0.01 * np.sin(t) * np.exp(-t)
    x[0, :, 2] = 0.045 * np.exp(-t)
    tr = make_traj(t, x, np.zeros((1, t.size, 3)), L.RigidBody(), L.PassivityAttitude())
    np.testing.assert_allclose(M.overshoot_components(tr), [[os6, 0.0, 0.0]], atol=1e-5)


# ---------------------------------------------------------------------------------------------
# input: peak and energy
# ---------------------------------------------------------------------------------------------
def test_peak_input_and_input_energy_of_sinusoids():
    # 3 whole periods of w = 2 pi / 4 on 4000 steps: the samples hit the peaks at t = 1, 5, 9,
    # and the trapezoid rule is exact to round-off for a periodic integrand over whole periods
    A, w, T = 3.0, 2.0 * math.pi / 4.0, 12.0
    t = np.linspace(0.0, T, 4001)
    s, c = A * np.sin(w * t), A * np.cos(w * t)
    u = np.stack([np.stack([s, np.zeros_like(s)], -1), np.stack([s, c], -1)])
    tr = two_link_traj(t, np.full((2, t.size), 0.4), np.zeros((2, t.size)), u=u)
    np.testing.assert_allclose(M.peak_input(tr), [A, A], rtol=1e-14)  # |(s, c)| = A throughout
    np.testing.assert_allclose(M.input_energy(tr), [A**2 * T / 2.0, A**2 * T], rtol=1e-12)
    # scalar arm: tau = A sin(w t) over one whole period
    t1 = np.linspace(0.0, 4.0, 401)
    tr = scalar_traj(t1, np.full(t1.size, 0.3), A * np.sin(w * t1))
    np.testing.assert_allclose(M.input_energy(tr), [A**2 * 2.0], rtol=1e-12)
    np.testing.assert_allclose(M.peak_input(tr), [A], rtol=1e-14)


def test_final_error_is_the_last_sample():
    t = np.linspace(0.0, 5.0, 6)
    tr = scalar_traj(t, [0.3 + 0.5 ** np.arange(6), 0.3 - 0.1 * np.ones(6)])
    np.testing.assert_allclose(M.final_error(tr), [0.5**5, 0.1], rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# chattering index
# ---------------------------------------------------------------------------------------------
def test_chattering_index_of_alternating_ramp_constant_and_sinusoid():
    N, P = 1001, 50
    t = np.linspace(0.0, 10.0, N)
    k = np.arange(N)
    tau = np.stack([
        (-1.0) ** k,                                # alternates: every step reverses -> 1
        2.0 * t - 3.0,                              # ramp -> 0
        np.full(N, 7.0),                            # constant -> 0 (no increment above the floor)
        np.sin(2.0 * math.pi * k / P + 0.1),        # P samples a period: 2 reversals a period
        (t >= 5.0) + 1e-12 * (-1.0) ** k,           # a step + noise under 1e-9 x its range of 1
    ])
    ci = M.chattering_index(scalar_traj(t, np.full((5, N), 0.3), tau))
    assert ci.shape == (5,)
    assert ci[0] == 1.0 and ci[1] == 0.0 and ci[2] == 0.0 and ci[4] == 0.0
    # 20 periods: 40 extrema among the N - 2 = 999 interior samples (phase 0.1 keeps them off
    # the sample points), so exactly 40 / 999
    assert ci[3] == pytest.approx(40.0 / 999.0, abs=1e-15)


def test_chattering_index_is_the_max_over_input_components():
    t = np.linspace(0.0, 1.0, 101)
    u = np.stack([t, (-1.0) ** np.arange(101)], axis=-1)[None]
    tr = two_link_traj(t, np.full((1, 101), 0.4), np.zeros((1, 101)), u=u)
    assert M.chattering_index(tr).tolist() == [1.0]


def test_chattering_index_on_a_grid_sees_a_held_input_once_per_period():
    # a held (zero-order hold) input alternating at the sample period h = 0.1 s, output every
    # 0.01 s: on the output grid the increments are a jump every 10 steps and 0 between, each
    # jump reversing the last one (the zero increments are skipped), so 99 reversals among the
    # 999 interior samples; on the mid-sample grid (k + 1/2) h every step reverses
    h = 0.1
    t = np.linspace(0.0, 10.0, 1001)
    held = (-1.0) ** np.floor(t / h + 1e-9)
    tr = scalar_traj(t, np.full(t.size, 0.3), held)
    assert M.chattering_index(tr)[0] == pytest.approx(99.0 / 999.0, abs=1e-15)
    grid = (np.arange(100) + 0.5) * h
    assert M.chattering_index(tr, grid=grid).tolist() == [1.0]
    # a linear input resampled anywhere stays monotone
    tr = scalar_traj(t, np.full(t.size, 0.3), 3.0 * t)
    assert M.chattering_index(tr, grid=np.linspace(0.05, 9.95, 37)).tolist() == [0.0]


def test_chattering_grid_is_checked():
    t = np.linspace(0.0, 1.0, 11)
    tr = scalar_traj(t, np.full(11, 0.3), t)
    with pytest.raises(ShapeError, match="grid must be a 1-D array of at least 3 times"):
        M.chattering_index(tr, grid=[0.0, 1.0])
    with pytest.raises(ParameterError, match="strictly increasing"):
        M.chattering_index(tr, grid=[0.0, 0.5, 0.5, 1.0])
    with pytest.raises(ParameterError, match=r"grid must lie inside the output times \[0, 1\] s"):
        M.chattering_index(tr, grid=[0.0, 0.5, 2.0])


# ---------------------------------------------------------------------------------------------
# runs that stopped early
# ---------------------------------------------------------------------------------------------
def test_metrics_use_the_valid_prefix_of_a_stopped_run():
    # two runs on t = 0 .. 10 (dt = 0.01); run 0 is NaN after t = 4 (index 400) and DIVERGED
    t = np.linspace(0.0, 10.0, 1001)
    q = 0.3 + 0.7 * np.exp(-t)
    q = np.stack([q, q])
    A, w = 2.0, 2.0 * math.pi  # period 1 s: 4 whole periods before the stop
    tau = np.stack([A * np.sin(w * t), A * np.sin(w * t)])
    q[0, 401:] = np.nan
    tau[0, 401:] = np.nan
    tr = scalar_traj(t, q, tau, status=[L.Status.DIVERGED, L.Status.OK])
    ts = M.settling_time(tr)
    assert ts[0] == math.inf  # did not finish
    np.testing.assert_allclose(ts[1], math.log(50.0), atol=1e-5)
    np.testing.assert_allclose(M.final_error(tr), [0.7 * math.exp(-4.0), 0.7 * math.exp(-10.0)], rtol=1e-12)
    np.testing.assert_allclose(M.input_energy(tr), [A**2 * 4.0 / 2.0, A**2 * 10.0 / 2.0], rtol=1e-12)
    np.testing.assert_allclose(M.peak_input(tr), [A, A], rtol=1e-12)
    assert M.overshoot(tr).tolist() == [0.0, 0.0]
    # 100 samples a period: 2 reversals a period among n - 2 interior samples
    np.testing.assert_allclose(M.chattering_index(tr), [8.0 / 399.0, 20.0 / 999.0], rtol=1e-12)
    for f in (M.settling_time, M.overshoot, M.peak_input, M.input_energy, M.final_error, M.chattering_index):
        v = f(tr)
        assert v.shape == (2,) and not np.any(np.isnan(v)), f.__name__
    # a grid that reaches past the stop: only the grid points before it count
    ci = M.chattering_index(tr, grid=np.linspace(0.0, 10.0, 1001))
    np.testing.assert_allclose(ci, [8.0 / 399.0, 20.0 / 999.0], rtol=1e-12)


def test_a_run_with_no_finite_sample_raises():
    t = np.array([0.0, 1.0])
    tr = scalar_traj(t, [[0.5, 0.4], [np.nan, np.nan]], status=[0, 1])
    with pytest.raises(ParameterError, match=r"runs \[1\] have no finite sample"):
        M.peak_input(tr)


def test_batch_axis_is_never_squeezed():
    t = np.linspace(0.0, 1.0, 5)
    tr = scalar_traj(t, [0.3 + np.exp(-t)], np.cos(t))
    for f in (M.settling_time, M.overshoot, M.peak_input, M.input_energy, M.final_error, M.chattering_index):
        assert f(tr).shape == (1,), f.__name__
    assert M.overshoot_components(tr).shape == (1, 1)
    assert M.error_signal(tr).shape == (1, 5)


def test_public_names():
    for name in ("error_signal", "settling_time", "overshoot", "overshoot_components", "peak_input",
                 "input_energy", "final_error", "chattering_index"):
        assert getattr(L, name) is getattr(M, name)


# ---------------------------------------------------------------------------------------------
# end to end: the two-link arm's default run
# ---------------------------------------------------------------------------------------------
def test_two_link_default_run():
    x0 = [[*TWO_LINK_Q0, *TWO_LINK_DQ0]]
    tr = L.simulate(L.TwoLinkArm(), L.PassivityArm(), x0, T_FINAL["two-link"], solver=REPORT_SOLVER)
    assert tr.ok.all()
    ts = M.settling_time(tr)
    assert np.isfinite(ts[0]) and 0.0 < ts[0] < T_FINAL["two-link"]
    # independent: a plain loop over the samples for the last one above 2 % of e(0)
    q_ref = tr.controller.q_ref
    e = [math.hypot(tr.x[0, i, 0] - q_ref[0], tr.x[0, i, 1] - q_ref[1]) for i in range(tr.t.size)]
    k = max(i for i in range(len(e)) if e[i] > 0.02 * e[0])
    assert tr.t[k] < ts[0] <= tr.t[k + 1]
    # overshoot from the extremes of q1 and q2: both start above q_ref (1 > 0.4, 2 > 0), so
    # the excursion past it is q_ref - min q, relative to q(0) - q_ref
    os1 = max(0.0, q_ref[0] - min(tr.x[0, :, 0])) / (TWO_LINK_Q0[0] - q_ref[0])
    os2 = max(0.0, q_ref[1] - min(tr.x[0, :, 1])) / (TWO_LINK_Q0[1] - q_ref[1])
    np.testing.assert_allclose(M.overshoot_components(tr), [[os1, os2]], rtol=1e-12)
    assert 0.0 < M.overshoot(tr)[0] == max(os1, os2) < 10.0
    # the CLI summary reads the same numbers
    (s,) = summarize(tr)
    assert s.settling_time == ts[0] and s.peak_u == M.peak_input(tr)[0]
    assert s.final_error == M.final_error(tr)[0] < 1e-2
