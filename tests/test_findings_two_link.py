"""Findings 1 and 5 (two-link arm) against independent computations.

Oracles: the point-mass arm written again here from Spong's equations (not lasalle's formulas),
its closed-loop Jacobian by central finite differences with eigenvalues from numpy, the
closed form of the semi-implicit Euler stability bound, scipy.signal.cont2discrete for the
zero-order-hold loop, and the report's loop re-implemented here in plain Python.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import cont2discrete

import lasalle as L
from lasalle.report import findings_two_link as F
from lasalle.report import loop as R
from lasalle.report._finding import FindingResult

M1, M2, LL, G0, KP = 2.5, 1.5, 0.4, 9.81, 10.0
Q_REF = np.array([0.4, 0.0])


# --- the arm, written independently ---------------------------------------------------------
def mass(q):
    c2 = math.cos(q[1])
    m22 = M2 * LL**2
    m12 = m22 + M2 * LL**2 * c2
    m11 = (M1 + M2) * LL**2 + m22 + 2 * M2 * LL**2 * c2
    return np.array([[m11, m12], [m12, m22]])


def gravity(q):
    g2 = M2 * G0 * LL * math.cos(q[0] + q[1])
    return np.array([(M1 + M2) * G0 * LL * math.cos(q[0]) + g2, g2])


def coriolis_times_dq(q, dq):
    h = M2 * LL**2 * math.sin(q[1])
    return np.array([-h * (2 * dq[0] * dq[1] + dq[1] ** 2), h * dq[0] ** 2])


def control(x, k1):
    q, dq = x[:2], x[2:]
    return gravity(q) - KP * (q - Q_REF) - k1 * np.tanh(dq)


def closed_loop(x, k1):
    q, dq = x[:2], x[2:]
    u = control(x, k1)
    ddq = np.linalg.solve(mass(q), u - coriolis_times_dq(q, dq) - gravity(q))
    return np.concatenate([dq, ddq])


def fd_jacobian(k1, eps=1e-6):
    x0 = np.array([*Q_REF, 0.0, 0.0])
    J = np.zeros((4, 4))
    for j in range(4):
        d = np.zeros(4)
        d[j] = eps
        J[:, j] = (closed_loop(x0 + d, k1) - closed_loop(x0 - d, k1)) / (2 * eps)
    return J


def my_report_loop(k1, dt, t_final, x0=(1.0, 2.0, 0.0, 0.0)):
    """The report's loop, lines in its order: dq first, then q with the new dq."""
    x = np.array(x0, dtype=float)
    us = []
    for _ in range(math.floor(t_final / dt * (1 + 1e-12))):
        u = control(x, k1)
        us.append(u)
        ddq = np.linalg.solve(mass(x[:2]), u - coriolis_times_dq(x[:2], x[2:]) - gravity(x[:2]))
        dq = x[2:] + ddq * dt
        x = np.concatenate([x[:2] + dq * dt, dq])
    return np.array(us), x


@pytest.fixture(scope="module")
def result() -> FindingResult:
    return F.compute(F.Settings.reduced())


# --- linearisation --------------------------------------------------------------------------
def test_eigenvalues_and_explicit_critical_step_match_finite_difference_jacobian(result):
    for k1 in (0.5, 1.0, 2.0):
        lam = np.linalg.eigvals(fd_jacobian(k1))
        got = np.array(result.values["closed_loop_eigenvalues"][f"k1={k1:g}"])
        np.testing.assert_allclose(np.sort_complex(got[:, 0] + 1j * got[:, 1]), np.sort_complex(lam), rtol=1e-6)
        h_c = np.min(-2 * lam.real / np.abs(lam) ** 2)
        assert result.values["critical_dt_explicit"][f"k1={k1:g}"] == pytest.approx(h_c, rel=1e-6)


def test_semi_implicit_critical_step_matches_closed_form(result):
    # per mode mu e'' + k1 e' + Kp e = 0, the step v+ = v + h a, e+ = e + h v+ is stable iff
    # Kp h^2 + 2 k1 h < 4 mu and h < 2 mu / k1 (Jury); the smaller mode of M(q_r) binds
    mu = np.linalg.eigvalsh(mass(Q_REF))
    for k1 in (0.5, 1.0, 2.0):
        bound = min(min((-k1 + math.sqrt(k1 * k1 + 4 * KP * m)) / KP, 2 * m / k1) for m in mu)
        assert result.values["critical_dt_semi_implicit"][f"k1={k1:g}"] == pytest.approx(bound, rel=1e-8)
    np.testing.assert_allclose(result.values["mass_matrix_eigenvalues"], mu, rtol=1e-12)
    # there one multiplier of the step (built here from the finite-difference Jacobian) is -1
    J = fd_jacobian(2.0)
    h = result.values["critical_dt_semi_implicit"]["k1=2"]
    A21, A22 = J[2:, :2], J[2:, 2:]
    S = np.block([[np.eye(2) + h * h * A21, h * (np.eye(2) + h * A22)], [h * A21, np.eye(2) + h * A22]])
    z = np.linalg.eigvals(S)
    assert np.min(np.abs(z + 1.0)) < 1e-5 and np.max(np.abs(z)) == pytest.approx(1.0, abs=1e-5)
    assert result.values["semi_implicit_flip_at_critical_dt"]["k1=2"] is True
    assert result.values["semi_implicit_crossing_multiplier"]["k1=2"] == pytest.approx([-1.0, 0.0], abs=1e-6)


@settings(max_examples=25, deadline=None)
@given(k1=st.floats(0.1, 5.0), kp=st.floats(1.0, 100.0))
def test_semi_implicit_critical_step_closed_form_for_any_gains(k1, kp):
    plant = L.TwoLinkArm()
    ctrl = L.PassivityArm(Kp=kp, k1=k1, q_ref=Q_REF)
    mu = np.linalg.eigvalsh(mass(Q_REF))
    bound = min(min((-k1 + math.sqrt(k1 * k1 + 4 * kp * m)) / kp, 2 * m / k1) for m in mu)
    # Bound: the bisection stops at 1e-12 s, below 1e-10 of the smallest critical step of these
    # ranges (~0.02 s); the spectral radius it bisects is computed to a few eps away from a double
    # multiplier and to ~sqrt(eps) = 1.5e-8 at one (where the two Jury conditions meet), which
    # moves the crossing by less than 1e-6 relative.  Observed: <= 1.9e-11 over 1500 draws.
    assert F.semi_implicit_critical_step(F.closed_loop_matrix(plant, ctrl)) == pytest.approx(bound, rel=1e-6)


def test_linear_window_exists_for_every_studied_Kp(result):
    mu = np.linalg.eigvalsh(mass(Q_REF))[0]
    for row in result.values["linear_chattering_window_by_Kp"]:
        kp = row["Kp"]
        assert row["lo"] == pytest.approx((-2 + math.sqrt(4 + 4 * kp * mu)) / kp, rel=1e-8)
        assert row["hi"] == pytest.approx((-1 + math.sqrt(1 + 4 * kp * mu)) / kp, rel=1e-8)
        assert row["lo"] < row["hi"] and row["low_gain_stable_there"] is True


def test_chattering_onset_is_the_linear_flip_bound(result):
    v = result.values
    lo, hi = v["euler_chattering_dt_bracket"]
    assert hi - lo <= F.Settings.reduced().bisection_tol + 1e-15
    assert v["euler_chattering_dt"] == hi
    # the onset from simulation sits on the linear bound: the flip multiplier crosses -1 there;
    # 2 % covers the slow growth of the flip mode just above it over a 40 s run
    assert v["euler_chattering_dt"] == pytest.approx(v["euler_chattering_dt_linear"], rel=0.02)
    mu = np.linalg.eigvalsh(mass(Q_REF))[0]
    assert v["euler_chattering_dt_linear"] == pytest.approx((-2 + math.sqrt(4 + 4 * KP * mu)) / KP, rel=1e-8)


def test_digital_loop_matches_scipy_zoh():
    plant, ctrl = L.TwoLinkArm(), L.PassivityArm(k1=2.0)
    h = 0.064
    Minv = np.linalg.inv(mass(Q_REF))
    eps = 1e-6
    Gq = np.column_stack([(gravity(Q_REF + e) - gravity(Q_REF - e)) / (2 * eps) for e in np.eye(2) * eps])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ Gq, np.zeros((2, 2))]])
    B = np.vstack([np.zeros((2, 2)), Minv])
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(4), np.zeros((4, 2))), h, method="zoh")
    K = np.hstack([KP * np.eye(2) - Gq, 2.0 * np.eye(2)])
    np.testing.assert_allclose(F.digital_step_matrix(plant, ctrl, h), Ad - Bd @ K, atol=1e-8)


# --- the report's loop ----------------------------------------------------------------------
def test_report_loop_matches_an_independent_loop():
    dt, T = 0.064, 6.0
    tr = R.report_loop(L.TwoLinkArm(), L.PassivityArm(k1=2.0), [[1.0, 2.0, 0.0, 0.0]], T, dt, n_positions=2)
    us, x_end = my_report_loop(2.0, dt, T)
    np.testing.assert_allclose(tr.u[0, :-1], us, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(tr.x[0, -1], x_end, rtol=1e-9, atol=1e-9)
    assert tr.t.shape == (us.shape[0] + 1,) and tr.x.shape == (1, us.shape[0] + 1, 4)


def test_report_loop_on_the_rigid_body_advances_rho_with_the_new_rate():
    # the generic path (positions' rate from the plant's equation at the new rates), against
    # the report's rigid body written here: rho' = (I + [rho]x + rho rho^T) w, J w' = -w x Jw + u
    J = np.array([[20.85, 1.2, 0.9], [1.2, 17.85, 1.4], [0.9, 1.4, 15.85]])
    plant, ctrl = L.RigidBody(), L.PassivityAttitude()
    x = np.array([-0.02, 0.0, 0.045, 0.004, -0.007, 0.017])
    dt, n = 0.064, 50
    tr = R.report_loop(plant, ctrl, [x], n * dt, dt, n_positions=3)
    for _ in range(n):
        rho, w = x[:3], x[3:]
        u = np.asarray(ctrl.u(plant, x))
        w_new = w + dt * np.linalg.solve(J, u - np.cross(w, J @ w))
        skew = np.array([[0, -rho[2], rho[1]], [rho[2], 0, -rho[0]], [-rho[1], rho[0], 0]])
        rho_new = rho + dt * (np.eye(3) + skew + np.outer(rho, rho)) @ w_new
        x = np.concatenate([rho_new, w_new])
    np.testing.assert_allclose(tr.x[0, -1], x, rtol=1e-10, atol=1e-14)


def test_inferred_step_reproduces_the_reports_statements(result):
    v = result.values
    h = v["report_euler_dt"]
    lo, hi = v["report_euler_dt_interval"]
    assert isinstance(h, float) and lo <= h <= hi
    assert v["report_euler_scheme"] == "semi-implicit"
    assert v["report_loop_reproduces_report"] == {"explicit": False, "semi-implicit": True}
    # independent check at h: k1 = 2 alternates step by step, k1 = 1 does not
    for k1, alternating in ((2.0, True), (1.0, False)):
        us, _ = my_report_loop(k1, h, 40.0)
        tail = us[2 * len(us) // 3:, 0]
        d = np.diff(tail)
        frac = np.mean(d[1:] * d[:-1] < 0)
        assert bool(frac > 0.9) is alternating, (k1, frac)
    # ... and k1 = 0.5 settles later and with more overshoot than k1 = 1
    assert v["report_dt_behaviour"]["semi-implicit"] == {"k1=0.5": "settles", "k1=1": "settles", "k1=2": "chatters"}
    ts, os_ = v["settling_time_report_loop"], v["overshoot_report_loop"]
    assert ts["k1=0.5"] > ts["k1=1"] and os_["k1=0.5"] > os_["k1=1"]
    # explicit Euler diverges there: the linear multipliers of k1 = 0.5 are outside the unit circle
    assert max(v["euler_multiplier_moduli_at_report_dt"]["k1=0.5"]) > 1.0
    assert max(v["semi_implicit_multiplier_moduli_at_report_dt"]["k1=2"]) > 1.0
    assert max(v["semi_implicit_multiplier_moduli_at_report_dt"]["k1=1"]) < 1.0


def test_accurate_run_does_not_chatter(result):
    v = result.values
    assert v["chattering_in_accurate_k1_2"] is False
    assert max(v["chattering_index_accurate"].values()) < 0.1
    assert v["chattering_index_report_loop"]["k1=2"] > 0.9
    # the threshold sits in the gap the sweep shows between quiet and chattering runs
    assert v["chattering_index_max_not_chattering"] < v["chattering_index_threshold"] < v["chattering_index_min_chattering"]


# --- finding 5 ------------------------------------------------------------------------------
def test_steady_torque_is_gravity_at_q_ref(result):
    v = result.values
    np.testing.assert_allclose(v["g_at_q_ref"], gravity(Q_REF), rtol=1e-12)
    np.testing.assert_allclose(v["u_final"], gravity(Q_REF), atol=1e-3)
    # the report's "approximately 20 and 5 N m" at its written precision
    claim = next(c for c in result.claims if "u_1 stabilizes" in c.report)
    assert claim.holds is True


# --- classify on signals with a known answer -------------------------------------------------
def _hand_trajectory(u1):
    T = u1.size
    t = np.arange(T) * 0.1
    e = 0.6 * np.exp(-t)
    x = np.zeros((1, T, 4))
    x[0, :, 0] = 0.4 + e
    u = np.stack([u1, np.zeros(T)], axis=-1)[None]
    return L.Trajectory(t=t, x=x, u=u, V=np.zeros((1, T)), status=np.zeros(1, dtype=np.int64),
                        t_end=np.array([t[-1]]), n_steps=np.array([T - 1]), n_rejected=np.zeros(1, dtype=np.int64),
                        plant=L.TwoLinkArm(), controller=L.PassivityArm(), solver=L.Euler(dt=0.1))


@pytest.mark.parametrize(
    ("signal", "expected"),
    [
        (lambda k: 20 + 0.5 * (-1.0) ** k, F.Behaviour.CHATTERS),  # persistent two-step oscillation
        (lambda k: 20 + 0.5 * (-1.0) ** k * 0.9**k, F.Behaviour.SETTLES),  # decaying: not persistent
        (lambda k: 20 - np.exp(-0.1 * k), F.Behaviour.SETTLES),  # smooth
    ],
)
def test_classify_known_signals(signal, expected):
    tr = _hand_trajectory(signal(np.arange(300)))
    got = F.classify(tr, 0, tr.t, tail_fraction=1 / 3, index_threshold=0.5, persistence_threshold=0.5)
    assert got.behaviour is expected


def test_classify_rejects_bad_arguments():
    tr = _hand_trajectory(20 + 0.5 * (-1.0) ** np.arange(30))
    with pytest.raises(L.ParameterError, match=r"run must be an integer in \[0, 1\); got 1"):
        F.classify(tr, 1, tr.t, tail_fraction=0.3, index_threshold=0.5, persistence_threshold=0.5)
    with pytest.raises(L.ParameterError, match=r"index_threshold must lie in \(0, 1\); got 2"):
        F.classify(tr, 0, tr.t, tail_fraction=0.3, index_threshold=2, persistence_threshold=0.5)


# --- the result as the page builder reads it ------------------------------------------------
def test_values_are_json_and_evidence_is_complete(result):
    text = json.dumps(result.values, allow_nan=False)
    assert result.section == "two_link"
    for key in ("u_final", "g_at_q_ref", "euler_chattering_dt", "chattering_in_accurate_k1_2", "report_euler_dt"):
        assert key in json.loads(text)
    names = {e.name for e in result.evidence}
    for c in result.claims:
        assert c.measured and set(c.evidence) <= names
    for e in result.evidence:
        assert e.caption and ("Dopri5" in e.caption or "Euler" in e.caption)
        assert any(ax.get_title() for ax in e.figure.axes), e.name
        for ax in e.figure.axes:
            assert "[" in ax.get_xlabel() and ax.get_ylabel(), (e.name, ax.get_xlabel())


def test_settings_are_plain_and_checked():
    s = F.Settings()
    json.dumps(dataclasses.asdict(s))
    with pytest.raises(L.ParameterError, match="k1_chatter must be one of k1_values"):
        F.Settings(k1_chatter=3.0)
    with pytest.raises(L.ParameterError, match="dt_min must be < dt_max"):
        F.Settings(dt_min=0.2)
    with pytest.raises(L.ParameterError, match="settings must be a findings_two_link.Settings"):
        F.compute(settings={"t_final": 1.0})  # type: ignore[arg-type]
    with pytest.raises(L.errors.ShapeError, match=r"x0 must have shape \(B, 4\)"):
        R.report_loop(L.TwoLinkArm(), L.PassivityArm(), [1.0, 2.0, 0.0, 0.0], 1.0, 0.1, n_positions=2)
    with pytest.raises(L.ParameterError, match="dt must be <= t_final"):
        R.report_loop(L.TwoLinkArm(), L.PassivityArm(), [[1.0, 2.0, 0.0, 0.0]], 1.0, 2.0, n_positions=2)
