"""Finding 4 (scalar arm, backstepping) against independent computations.

Oracles: the plant, k0 and both laws written again here from the report's text; V1_dot as a
central difference of V1 along the ODE (k0_dot by differences too); SciPy's solve_ivp for the
runs; the closed forms the finding prints, parsed back with SymPy and evaluated.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import lasalle as L
from lasalle.report import findings_scalar_arm as F
from lasalle.report._finding import FindingResult

P1, P3, QR, K = 3.473, 0.242, 0.3, 1.0


# --- the arm and the laws, written independently -------------------------------------------
def m_(q):
    return P1 + 2 * P3 * np.cos(q)


def c_(q, dq):
    return -P3 * np.sin(q) * dq


def ddq_(x):
    q, dq, xi = x
    return (xi - c_(q, dq) * dq) / m_(q)


def k0_(q, dq):
    return c_(q, dq) * dq + m_(q) * (QR - q - dq)


def k0_dot_(x, eps=1e-6):
    q, dq, _ = x
    dk_dq = (k0_(q + eps, dq) - k0_(q - eps, dq)) / (2 * eps)
    dk_ddq = (k0_(q, dq + eps) - k0_(q, dq - eps)) / (2 * eps)
    return dk_dq * dq + dk_ddq * ddq_(x)


def tau_printed(x):  # the report's last formula of II.B, as printed
    q, dq, xi = x
    m = m_(q)
    return k0_dot_(x) - 2 * dq / m**2 - xi / m**2 + c_(q, dq) * dq / m**2 + (QR - q) / m**2


def tau_lyapunov(x):
    q, dq, xi = x
    return k0_dot_(x) - dq / m_(q) - K * (xi - k0_(q, dq))


def V1(x):
    q, dq, xi = x
    return 0.5 * ((q - QR) ** 2 + dq**2 + (xi - k0_(q, dq)) ** 2)


def f_(x, tau):
    return np.array([x[1], ddq_(x), tau(x)])


def V1_dot_numeric(x, tau, eps=1e-6):
    x = np.asarray(x, dtype=float)
    f = f_(x, tau)
    return (V1(x + eps * f) - V1(x - eps * f)) / (2 * eps)


def closed_form(text, x):
    """Evaluate a printed closed form in m, e, z, dq, k at state x."""
    q, dq, xi = x
    env = {"m": m_(q), "e": q - QR, "z": xi - k0_(q, dq), "dq": dq, "k": K}
    return float(sp.sympify(text).subs(env))


STATES = [(-1.7, -1.0, 6.0), (0.3, 0.5, -1.0), (1.2, -0.3, 0.4), (-0.7, 0.0, 2.0), (2.0, 1.5, -3.0)]


@pytest.fixture(scope="module")
def result() -> FindingResult:
    return F.compute(F.Settings.reduced())


# --- the symbolic V1_dot --------------------------------------------------------------------
@pytest.mark.parametrize("x", STATES)
def test_printed_V1_dot_matches_a_numeric_derivative_along_the_ode(result, x):
    v = result.values
    assert v["V1_dot_report_law_verified"] is True
    assert closed_form(v["V1_dot_report_law"], x) == pytest.approx(V1_dot_numeric(x, tau_printed), rel=1e-6, abs=1e-8)


@pytest.mark.parametrize("x", STATES)
def test_lyapunov_and_intended_V1_dot_match_numeric_derivatives(result, x):
    v = result.values
    assert closed_form(v["V1_dot_lyapunov_law"], x) == pytest.approx(V1_dot_numeric(x, tau_lyapunov), rel=1e-6, abs=1e-8)

    def tau_intended(y):
        return k0_dot_(y) - y[1] / m_(y[0]) - (y[2] - k0_(y[0], y[1])) / m_(y[0]) ** 2

    assert closed_form(v["report_intended_V1_dot"], x) == pytest.approx(V1_dot_numeric(x, tau_intended), rel=1e-6,
                                                                         abs=1e-8)
    # the printed law is the intended one plus the printed difference
    assert tau_printed(x) - tau_intended(x) == pytest.approx(closed_form(v["printed_minus_intended_tau"], x), abs=1e-8)


def test_state_with_positive_V1_dot(result):
    v = result.values
    x = v["positive_state"]
    assert x == pytest.approx([QR - 1, 0.0, 2.0])
    m = m_(QR - 1)
    assert v["positive_state_V1_dot"] == pytest.approx((m - 2) / m**2, rel=1e-12)
    assert V1_dot_numeric(x, tau_printed) == pytest.approx((m - 2) / m**2, rel=1e-6) and (m - 2) / m**2 > 0
    assert v["report_law_verdict"] == "refuted" and v["lyapunov_law_verdict"] == "proven"
    cx = v["report_law_counterexample"]
    assert V1_dot_numeric(cx["x"], tau_printed) == pytest.approx(cx["V1_dot"], rel=1e-6) and cx["V1_dot"] > 0
    # the Lyapunov law's V1_dot vanishes at rest with z = 0 off the target: semidefinite only
    x_off = v["lyapunov_law_offset_rest_state"]
    assert x_off[0] - QR == pytest.approx(1.0) and x_off[2] == pytest.approx(k0_(x_off[0], 0.0))
    assert V1_dot_numeric(x_off, tau_lyapunov) == pytest.approx(0.0, abs=1e-8)
    assert v["lyapunov_law_V1_dot_at_offset_rest"] == pytest.approx(0.0, abs=1e-12)
    # on z = 0 the printed law's V1_dot is -dq^2 (closed form at z = 0): no rise there
    assert v["V1_dot_max_on_z0_slice"] == pytest.approx(0.0, abs=1e-12)
    assert V1_dot_numeric((1.0, 0.5, k0_(1.0, 0.5)), tau_printed) == pytest.approx(-0.25, rel=1e-6)
    # m(q) never reaches 1, so the printed law never equals the intended one
    assert v["m_range"] == pytest.approx([P1 - 2 * P3, P1 + 2 * P3])
    assert v["printed_law_equals_intended_somewhere"] is False


# --- runs -----------------------------------------------------------------------------------
def _run(tau, x0, t_final, t_eval):
    sol = solve_ivp(lambda t, x: f_(x, tau), (0, t_final), x0, method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=t_eval)
    assert sol.success
    return sol


def test_V1_rises_from_the_counterexample_but_not_from_q0(result):
    v = result.values
    s = F.Settings.reduced()
    t = np.linspace(0.0, 5.0, 501)
    sol = _run(tau_printed, v["report_law_counterexample"]["x"], 5.0, t)
    V = np.array([V1(x) for x in sol.y.T])
    rise = np.max(V - np.minimum.accumulate(V))
    assert v["V1_rises_from_counterexample"] is True
    assert v["V1_largest_rise_from_counterexample"] == pytest.approx(rise, rel=2e-3)
    assert v["V1_largest_rise_time_from_counterexample"] == pytest.approx(t[np.argmax(V - np.minimum.accumulate(V))],
                                                                          abs=2 * s.output_dt)
    sol0 = _run(tau_printed, [1.0, 0.0, 0.0], 20.0, np.linspace(0, 20, 401))
    V0 = np.array([V1(x) for x in sol0.y.T])
    assert np.all(np.diff(V0) < 0) and v["V1_rises_from_q0"] is False


def test_final_q_settling_and_tau_range(result):
    v = result.values
    s = F.Settings.reduced()
    t = np.linspace(0.0, s.t_final, 3001)
    for law, tau in (("report", tau_printed), ("lyapunov", tau_lyapunov)):
        sol = _run(tau, [1.0, 0.0, 0.0], s.t_final, t)
        assert v["final_q"][law] == pytest.approx(sol.y[0, -1], abs=1e-6)
        taus = np.array([tau(x) for x in sol.y.T])
        assert v["tau_range"][law] == pytest.approx([taus.min(), taus.max()], rel=2e-3, abs=1e-6)
        # tau is the rate of xi: its range is that of d(xi)/dt
        dxi = np.gradient(sol.y[2], t, edge_order=2)
        assert taus.min() == pytest.approx(dxi.min(), rel=1e-2) and taus.max() == pytest.approx(dxi.max(), rel=1e-2)
    e = np.abs(_run(tau_lyapunov, [1.0, 0.0, 0.0], s.t_final, t).y[0] - QR)
    last = np.flatnonzero(e > 0.02 * 0.7)[-1]
    assert v["settling_time"]["lyapunov"] == pytest.approx(t[last], abs=2 * (t[1] - t[0]))
    assert v["settling_time"]["report"] is None and "34 %" in v["settling_time_reason"]["report"]
    assert v["tau_unit"] == "N m/s" and v["xi_unit"] == "N m"


def test_intended_law_run(result):
    v = result.values
    s = F.Settings.reduced()

    def tau_intended(y):
        return k0_dot_(y) - y[1] / m_(y[0]) - (y[2] - k0_(y[0], y[1])) / m_(y[0]) ** 2

    t = np.linspace(0.0, s.long_t_final, 30001)
    sol = _run(tau_intended, [1.0, 0.0, 0.0], s.long_t_final, t)
    taus = np.array([tau_intended(x) for x in sol.y.T])
    assert v["intended_law_tau_range"] == pytest.approx([taus.min(), taus.max()], rel=2e-3)
    e = np.abs(sol.y[0] - QR)
    assert v["intended_law_settling_time"] == pytest.approx(t[np.flatnonzero(e > 0.014)[-1]], abs=0.2)


def test_steps_at_the_report_step(result):
    v = result.values
    h = v["report_dt"]
    # the reduced scalar finding infers the step as the reduced two-link finding does
    from lasalle.report import findings_two_link as T

    assert h == T.infer_report_dt(T.Settings.reduced())["report_euler_dt"]
    assert v["report_dt_source"] == "findings_two_link.infer_report_dt(Settings.reduced())"
    assert v["settling_steps_at_report_dt"]["lyapunov"] == pytest.approx(v["settling_time"]["lyapunov"] / h)
    assert v["settling_steps_at_report_dt"]["report"] is None
    # the report's loop written here: xi and dq first, then q with the new dq
    x = np.array([1.0, 0.0, 0.0])
    e = [abs(x[0] - QR)]
    for _ in range(int(F.Settings.reduced().t_final / h)):
        tau = tau_lyapunov(x)
        dq = x[1] + h * ddq_(x)
        x = np.array([x[0] + h * dq, dq, x[2] + h * tau])
        e.append(abs(x[0] - QR))
    last = np.flatnonzero(np.array(e) > 0.02 * 0.7)[-1]  # the crossing lies in step (last, last + 1]
    assert last <= v["settling_steps_report_loop"]["lyapunov"] <= last + 1


# --- the result as the page builder reads it ------------------------------------------------
def test_values_are_json_and_evidence_is_complete(result):
    json.dumps(result.values, allow_nan=False)
    assert result.section == "scalar_arm"
    names = {e.name for e in result.evidence}
    for c in result.claims:
        assert c.measured and set(c.evidence) <= names
    for e in result.evidence:
        assert e.caption and ("Dopri5" in e.caption or "grid" in e.caption)
        assert any(ax.get_title() for ax in e.figure.axes)
        for ax in e.figure.axes:
            if ax.get_label() != "<colorbar>":
                assert "[" in ax.get_xlabel() and "[" in ax.get_ylabel(), (e.name, ax.get_ylabel())


def test_largest_rise_closed_form():
    t = np.linspace(0, 3, 7)
    V = np.array([3.0, 2.0, 2.5, 1.0, 1.8, 0.5, 0.4])  # rises 0.5 at t = 1.0 and 0.8 at t = 2.0
    assert F.largest_rise(t, V) == (pytest.approx(0.8), pytest.approx(2.0))
    assert F.largest_rise(t, -np.sort(-V)) == (0.0, 0.0)


def test_settings_are_plain_and_checked():
    json.dumps(dataclasses.asdict(F.Settings()))
    with pytest.raises(L.ParameterError, match="p1 must exceed 2|p3|"):
        F.Settings(p1=0.4)
    with pytest.raises(L.ParameterError, match="long_t_final must be >= t_final"):
        F.Settings(long_t_final=10.0)
    with pytest.raises(L.ParameterError, match="report_dt must be > 0"):
        F.Settings(report_dt=-0.1)
    with pytest.raises(L.ParameterError, match="settings must be a findings_scalar_arm.Settings"):
        F.compute(settings=object())  # type: ignore[arg-type]
    assert math.isfinite(F.Settings(report_dt=0.064).report_dt)
