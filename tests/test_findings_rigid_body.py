"""Findings 2 and 3 (rigid body) against independent computations.

Oracles: SciPy's ``Rotation`` and a quaternion integrated here (kinematics); the closed loop
rewritten here from the report's equations and integrated by SciPy's ``solve_ivp`` (settling
times, best k2, gain cases); the closed-form critical damping of the linearisation
``J_i s^2 + k2 s + c k1`` and numpy eigenvalues of a finite-difference Jacobian of that
rewritten loop; the storage rate ``omega^T (u + H^T grad W)`` evaluated here (counterexamples).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from lasalle.errors import ParameterError
from lasalle.systems.rigid_body import REPORT_J
from lasalle.report import findings_rigid_body as F

J = np.array(REPORT_J)
SETTINGS = F.Settings.reduced()


@pytest.fixture(scope="module")
def result():
    return F.compute(SETTINGS)


# ---------------------------------------------------------------------------------------------
# An independent closed loop: the report's equations written out again
# ---------------------------------------------------------------------------------------------
def _coeffs(kind: str, s2: float) -> tuple[float, float, float]:
    return {"report": (1.0, 1.0, 1.0), "gibbs": (0.5, 0.5, 0.5), "mrp": ((1.0 - s2) / 4.0, 0.5, 0.5)}[kind]


def _H_times(kind, rho, w, transpose=False):
    a, b, c = _coeffs(kind, float(rho @ rho))
    return a * w + (-b if transpose else b) * np.cross(rho, w) + c * rho * (rho @ w)


def _control(kind, law, k1, k2, rho, w):
    if law == "derived":
        ff = _H_times(kind, rho, 2.0 * k1 * rho / (1.0 + rho @ rho), transpose=True)
    else:
        ff = 2.0 * k1 * rho
    return -k2 * np.tanh(w) - ff


def _f(kind, law, k1, k2):
    Jinv = np.linalg.inv(J)

    def f(t, x):
        rho, w = x[:3], x[3:]
        u = _control(kind, law, k1, k2, rho, w)
        return np.concatenate([_H_times(kind, rho, w), Jinv @ (u - np.cross(w, J @ w))])

    return f


def _settling(kind, law, k1, k2, horizon, fraction=0.02):
    """Last crossing of |rho| = fraction |rho(0)|, located by brentq on DOP853's dense output."""
    x0 = np.array([*SETTINGS.rho0, *SETTINGS.omega0])
    sol = solve_ivp(_f(kind, law, k1, k2), (0.0, horizon), x0, method="DOP853", rtol=1e-11, atol=1e-14,
                    dense_output=True)
    t = np.linspace(0.0, horizon, 8001)
    X = sol.sol(t)
    e = np.linalg.norm(X[:3], axis=0)
    level = fraction * e[0]
    k = np.flatnonzero(e > level)[-1]
    assert k < t.size - 1, "not settled within the test horizon"
    tc = brentq(lambda tt: np.linalg.norm(sol.sol(tt)[:3]) - level, t[k], t[k + 1], xtol=1e-12)
    rho = X[:3].T
    d0 = rho[0]
    used = np.abs(d0) > 0
    os_ = np.max(np.maximum(0.0, -np.sign(d0[used]) * rho[:, used]) / np.abs(d0[used]))
    return tc, os_


# ---------------------------------------------------------------------------------------------
# Finding 2: kinematics
# ---------------------------------------------------------------------------------------------
def _quaternion_history(scale, t):
    """Body-rate attitude q_dot = 1/2 q (x) (0, s omega) (scalar-last), integrated here."""
    def rhs(tt, q):
        w = scale * F.rate_signal(SETTINGS, np.array([tt]))[0]
        v, q0 = q[:3], q[3]
        return 0.5 * np.concatenate([q0 * w + np.cross(v, w), [-(v @ w)]])

    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0, 0.0, 1.0], method="DOP853", t_eval=t, rtol=1e-12, atol=1e-12)
    return Rotation.from_quat(sol.y.T)


def _report_rho(t):
    sol = solve_ivp(lambda tt, r: _H_times("report", r, F.rate_signal(SETTINGS, np.array([tt]))[0]),
                    (0.0, t[-1]), np.zeros(3), method="DOP853", t_eval=t, rtol=1e-12, atol=1e-12)
    return sol.y.T


def _gibbs_of(rot):
    rv = rot.as_rotvec()
    th = np.linalg.norm(rv, axis=-1, keepdims=True)
    return np.where(th > 0, rv / np.where(th > 0, th, 1.0) * np.tan(th / 2.0), 0.0)


def test_quaternion_oracle_is_body_rates():
    # the oracle's own convention, checked by finite differences: R_dot = R [omega]x
    t = np.linspace(0.0, 2.0, 2001)
    R = _quaternion_history(1.0, t).as_matrix()
    dR = (R[1002] - R[1000]) / (t[1002] - t[1000])
    w = F.rate_signal(SETTINGS, t[1001:1002])[0]
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    np.testing.assert_allclose(dR, R[1001] @ W, atol=1e-6)


def test_rotation_integration_matches_scipy_quaternions():
    t = np.linspace(0.0, SETTINGS.signal_duration, 101)
    R = F.integrate_rotation(SETTINGS, np.array([1.0, 2.0]), [F.RateFrame.BODY] * 2, t)
    for i, s in enumerate((1.0, 2.0)):
        np.testing.assert_allclose(R[i], _quaternion_history(s, t).as_matrix(), atol=1e-9)


def test_report_equation_is_twice_gibbs_not_mrp(result):
    v = result.values
    t = np.linspace(0.0, SETTINGS.signal_duration, 201)
    rho = _report_rho(t)
    # Gibbs of the attitude integrated with 2 omega reproduces the report's rho (to the tolerance)
    np.testing.assert_allclose(rho, _gibbs_of(_quaternion_history(2.0, t)), atol=1e-9)
    assert v["report_kinematics_matches"] == "gibbs"
    assert v["report_kinematics_factor"] == pytest.approx(2.0, abs=1e-8)
    assert v["report_kinematics_rate_frame"] == "body"
    assert v["kinematics_scale_fit"]["gibbs_body"]["residual"] < 1e-8
    # MRP: no rate scale makes it match; the best one on a grid here leaves what the module found
    scales = np.linspace(2.5, 4.5, 21)
    res = []
    for s in scales:
        m = _quaternion_history(s, t).as_mrp()
        res.append(np.sqrt(np.mean(np.sum((rho - m) ** 2, -1)) / np.mean(np.sum(rho**2, -1))))
    best = float(np.min(res))
    fit = v["kinematics_scale_fit"]["mrp_body"]
    assert best > 0.1
    assert fit["residual"] == pytest.approx(best, rel=0.02)
    assert fit["scale"] == pytest.approx(scales[int(np.argmin(res))], abs=0.11)


def test_own_equations_track_their_sets(result):
    # lasalle's Gibbs and MRP kinematics against the attitude they should describe
    t = np.linspace(0.0, SETTINGS.signal_duration, SETTINGS.signal_points)
    own = F.integrate_parameter_sets(SETTINGS, t)
    rot = _quaternion_history(1.0, t)
    np.testing.assert_allclose(own[F.AttitudeSet.GIBBS], _gibbs_of(rot), atol=1e-9)
    np.testing.assert_allclose(own[F.AttitudeSet.MRP], rot.as_mrp(), atol=1e-9)
    assert max(result.values["kinematics_own_equation_residual"].values()) < 1e-8


def test_H_ratio_against_matrices_built_here(result):
    rng = np.random.default_rng(5)
    for rho in rng.uniform(-1, 1, (5, 3)):
        S = np.array([[0, -rho[2], rho[1]], [rho[2], 0, -rho[0]], [-rho[1], rho[0], 0]])
        Hr = np.eye(3) + S + np.outer(rho, rho)
        np.testing.assert_allclose(Hr, 2.0 * F.Gibbs().H(rho), atol=1e-15)
    assert result.values["report_H_over_set_H"]["gibbs"]["factor"] == pytest.approx(2.0, abs=1e-14)
    assert result.values["report_H_over_set_H"]["mrp"]["max_deviation"] > 0.1


def test_body_attitude_under_the_report_loop(result):
    # the report's loop rewritten here, with the body's attitude as a quaternion beside it
    f = _f("report", "derived", SETTINGS.k1, SETTINGS.k2)
    rho0 = np.array(SETTINGS.rho0)
    n = np.linalg.norm(rho0)
    starts = {"mrp": Rotation.from_mrp(rho0),
              "gibbs": Rotation.from_rotvec(rho0 / n * 2.0 * np.arctan(n)),
              "rotvec": Rotation.from_rotvec(rho0)}

    def rhs(t, y):
        x, q = y[:6], y[6:]
        w, v, q0 = x[3:], q[:3], q[3]
        return np.concatenate([f(t, x), 0.5 * np.concatenate([q0 * w + np.cross(v, w), [-(v @ w)]])])

    got = result.values["true_attitude_error_deg"]
    for k, r0 in starts.items():
        y0 = np.concatenate([rho0, SETTINGS.omega0, r0.as_quat()])
        sol = solve_ivp(rhs, (0.0, SETTINGS.body_horizon), y0, method="DOP853", rtol=1e-12, atol=1e-14)
        end = Rotation.from_quat(sol.y[6:, -1])
        assert got[f"{k}_reading"]["initial"] == pytest.approx(np.degrees(r0.magnitude()), abs=1e-9)
        assert got[f"{k}_reading"]["final"] == pytest.approx(np.degrees(end.magnitude()), abs=1e-6)
        if k == "mrp":
            assert result.values["true_attitude_final_mrp_norm"] == pytest.approx(
                np.linalg.norm(end.as_mrp()), rel=1e-6)
            # the loop's own rho has settled, the body has not
            assert np.linalg.norm(sol.y[:3, -1]) < 1e-3 * n
            assert np.degrees(end.magnitude()) > 0.5 * np.degrees(r0.magnitude())
        if k == "rotvec":  # to first order rho is the rotation vector: the body nearly reaches the target
            assert np.degrees(end.magnitude()) < 0.05 * np.degrees(r0.magnitude())
    assert result.values["closed_loop_gibbs_residual"] < 1e-8


# ---------------------------------------------------------------------------------------------
# Finding 2: settling per set and verdicts
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["report", "gibbs", "mrp"])
def test_settling_time_per_set_against_solve_ivp(result, kind):
    # rel 1e-3: the module interpolates on a 0.1 s output grid; the oracle locates the crossing exactly
    for key, law in (("settling_time", "derived"), ("settling_time_closed_form", "closed")):
        ref, _ = _settling(kind, law, SETTINGS.k1, SETTINGS.k2, SETTINGS.settling_horizon)
        assert result.values[key][kind] == pytest.approx(ref, rel=1e-3), (key, kind)


def test_verdicts_and_counterexample(result):
    v = result.values["verify"]["gibbs"]
    assert v["derived"]["verdict"] == "proven"
    assert v["report-closed-form"]["verdict"] == "refuted"
    x = np.array(v["report-closed-form"]["counterexample"]["x"])
    rho, w = x[:3], x[3:]
    u = _control("gibbs", "closed", SETTINGS.k1, SETTINGS.k2, rho, w)
    U_dot = w @ (u + _H_times("gibbs", rho, 2.0 * SETTINGS.k1 * rho / (1.0 + rho @ rho), transpose=True))
    assert U_dot > 0
    assert U_dot == pytest.approx(v["report-closed-form"]["counterexample"]["V_dot"], rel=1e-9)
    # and the derived law's storage rate is -k2 w.tanh(w) <= 0 at the same state
    u_d = _control("gibbs", "derived", SETTINGS.k1, SETTINGS.k2, rho, w)
    U_dot_d = w @ (u_d + _H_times("gibbs", rho, 2.0 * SETTINGS.k1 * rho / (1.0 + rho @ rho), transpose=True))
    assert U_dot_d == pytest.approx(-SETTINGS.k2 * w @ np.tanh(w), rel=1e-12)


# ---------------------------------------------------------------------------------------------
# Finding 3: the gain rule
# ---------------------------------------------------------------------------------------------
def _fd_jacobian(kind, k1, k2, eps=1e-7):
    f = _f(kind, "derived", k1, k2)
    return np.stack([(f(0, eps * e) - f(0, -eps * e)) / (2 * eps) for e in np.eye(6)], axis=1)


def test_linearisation_and_critical_k2(result):
    lam_max = np.max(np.linalg.eigvalsh(J))
    for row in result.values["critical_k2"]:
        # J_i s^2 + k2 s + 2 k1 = 0 is critically damped for the largest J_i at k2 = 2 sqrt(2 k1 J_max)
        assert row["k2"] == pytest.approx(2.0 * math.sqrt(2.0 * row["k1"] * lam_max), rel=1e-8)
    mrp = result.values["critical_k2_mrp_at_k1"]
    assert mrp["k2"] == pytest.approx(2.0 * math.sqrt(mrp["k1"] * lam_max / 8.0), rel=1e-8)
    assert result.values["critical_k2_fit"]["exponent"] == pytest.approx(0.5, abs=1e-9)
    lam = np.linalg.eigvals(_fd_jacobian("report", SETTINGS.k1, SETTINGS.k2))
    got = result.values["linearised_eigenvalues"]
    np.testing.assert_allclose(sorted(lam.real), got["real"], atol=1e-6)
    np.testing.assert_allclose(sorted(np.abs(lam.imag)), sorted(np.abs(got["imag"])), atol=1e-6)


def test_best_k2_is_a_grid_minimum_by_an_independent_simulation(result):
    v = result.values
    k2s = np.geomspace(SETTINGS.sweep_k2_min, SETTINGS.sweep_k2_max, SETTINGS.sweep_k2_points)
    rows = v["best_k2"]
    assert [r["k1"] for r in rows] == list(SETTINGS.sweep_k1)
    for r in rows:
        j = int(np.argmin(np.abs(k2s - r["k2"])))
        t_best, _ = _settling("report", "derived", r["k1"], k2s[j], SETTINGS.sweep_horizon)
        assert r["settling_time"] == pytest.approx(t_best, rel=2e-3)
        for jj in (j - 1, j + 1):
            if 0 <= jj < k2s.size:
                t_n, _ = _settling("report", "derived", r["k1"], k2s[jj], SETTINGS.sweep_horizon)
                assert t_n >= t_best * (1 - 2e-3)
    p, loga = np.polyfit(np.log([r["k1"] for r in rows]), np.log([r["k2"] for r in rows]), 1)
    assert v["best_k2_fit"]["exponent"] == pytest.approx(p, rel=1e-9)
    assert v["best_k2_fit"]["prefactor"] == pytest.approx(math.exp(loga), rel=1e-9)
    # the linear theory's square-root law, not the report's ratio rule
    assert abs(p - 0.5) < 0.15 and abs(p - 1.0) > 0.3
    assert v["best_k2_follows"] == "sqrt"


def test_gain_cases_against_solve_ivp(result):
    by = {c["case"]: c for c in result.values["gain_study"]}
    base_t, base_os = _settling("report", "derived", 1.0, 12.0, 200.0)
    x4_t, x4_os = _settling("report", "derived", 4.0, 12.0, 200.0)
    half_t, half_os = _settling("report", "derived", 1.0, 6.0, 200.0)
    assert by["baseline"]["report"]["settling_time"] == pytest.approx(base_t, rel=2e-3)
    assert by["k1 x4"]["report"]["settling_time"] == pytest.approx(x4_t, rel=2e-3)
    assert by["k1 x4"]["report"]["overshoot"] == pytest.approx(x4_os, rel=1e-3)
    assert by["k2 x1/2"]["report"]["overshoot"] == pytest.approx(half_os, rel=1e-3)
    claims = result.values["gain_claims"]
    assert claims["k1_x4"] is bool((x4_t < base_t) and (x4_os > base_os + SETTINGS.overshoot_floor))
    assert claims["k2_x1_2"] is bool((half_t < base_t) and (half_os > base_os + SETTINGS.overshoot_floor))
    assert claims["k1_up_same_as_k2_down"] is bool(claims["k1_x4"] and claims["k2_x1_2"])
    assert claims["k1_x1_4_rho3"] is None


# ---------------------------------------------------------------------------------------------
# The result's form
# ---------------------------------------------------------------------------------------------
def test_result_form(result):
    assert result.section == "rigid_body"
    json.dumps(result.values, allow_nan=False)
    assert set(result.values["settling_time"]) == {"report", "gibbs", "mrp"}
    for row in result.values["best_k2"]:
        assert {"k1", "k2", "settling_time"} <= set(row)
    names = [e.name for e in result.evidence]
    assert len(names) == len(set(names))
    for e in result.evidence:
        assert "rtol" in e.caption and "[" in e.caption
        axes = [ax for ax in e.figure.axes if ax.get_label() != "<colorbar>"]
        assert all(ax.get_ylabel() for ax in axes), e.name
        assert any(ax.get_xlabel() for ax in axes) and any(ax.get_title() for ax in axes), e.name
        for ax in axes:
            if ax.get_legend_handles_labels()[0] and len(axes) == 1:
                assert ax.get_legend() is not None, e.name
    for c in result.claims:
        assert set(c.evidence) <= set(names)
        assert c.measured and c.report


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sweep_k1": (1.0,)}, "sweep_k1 must hold at least two"),
        ({"gain_factors": ((2.0, 1.0),)}, "gain_factors must start with the baseline"),
        ({"rtol": -1.0}, "rtol must be a finite number > 0"),
        ({"scale_min": 3.0, "scale_max": 2.0}, "scale_max must exceed"),
        ({"settling_fraction": 1.5}, "settling_fraction must lie in"),
        ({"verified_sets": ("quaternion",)}, "verified_sets must hold"),
        ({"rho0": (0.0, 0.0, 0.0)}, "rho0 must not be zero"),
    ],
)
def test_bad_settings_raise(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        F.Settings(**kwargs)


def test_compute_rejects_other_settings():
    with pytest.raises(ParameterError, match="settings must be a findings_rigid_body.Settings"):
        F.compute(object())  # type: ignore[arg-type]
