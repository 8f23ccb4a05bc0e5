"""examples/flexible_joint.py: a system written only against the public API, end to end.

Oracles used here:

* Spong's equations written again by hand, integrated by SciPy's DOP853 at rtol 1e-12;
* the closed form V_dot = -kd dq2^2 of the example's docstring (by hand, there);
* the equilibrium x* = (q1_d, q1_d + M g L sin(q1_d) / k, 0, 0), where f(x*) = 0 exactly:
  spring torque k (q1 - q2) = -M g L sin(q1_d) balances gravity, and u(x*) = M g L sin(q1_d)
  balances the spring on the motor side.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import lasalle as L
from lasalle.declare.registry import discover

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "flexible_joint.py"
MGL = 1.0 * 9.81 * 0.5


@pytest.fixture(scope="module")
def system():
    return discover([EXAMPLE])["flexible-joint"]


def scipy_flexible_joint(x0, t_eval, I=0.25, J=0.1, k=100.0, kp=50.0, kd=5.0, q1d=0.8):
    from scipy.integrate import solve_ivp

    q2d = q1d + MGL * math.sin(q1d) / k

    def rhs(t, x):
        q1, q2, dq1, dq2 = x
        u = -kp * (q2 - q2d) - kd * dq2 + MGL * math.sin(q1d)
        return [dq1, dq2, (-MGL * math.sin(q1) - k * (q1 - q2)) / I, (k * (q1 - q2) + u) / J]

    sol = solve_ivp(rhs, (0.0, t_eval[-1]), x0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t_eval)
    return sol.y.T


def test_equilibrium_is_where_f_vanishes(system):
    plant, ctrl = system.defaults()
    xs = np.array(ctrl.equilibrium_state(plant))
    np.testing.assert_allclose(xs, [0.8, 0.8 + MGL * math.sin(0.8) / 100.0, 0.0, 0.0], rtol=0, atol=1e-15)
    # f(x*, u(x*)) = 0 to rounding of O(10) terms
    np.testing.assert_allclose(plant.dynamics(xs, ctrl.u(plant, xs)), 0.0, atol=1e-13)
    assert abs(float(ctrl.V(plant, xs))) < 1e-15


def test_simulate_equals_an_independent_scipy_run(system):
    """Dopri5 at rtol 1e-10 against DOP853 at 1e-12 over 5 s: the stiff spring (31.6 rad/s)
    keeps both local errors near their tolerances; 1e-6 rad bounds the difference with margin
    (measured 2e-8)."""
    plant, ctrl = system.defaults()
    t = np.linspace(0.0, 5.0, 51)
    x0 = [[0.0, 0.0, 0.0, 0.0], [2.0, -1.0, 0.0, 3.0]]
    traj = L.simulate(plant, ctrl, x0, 5.0, t_eval=t, solver=L.Dopri5(rtol=1e-10, atol=1e-12))
    for b in range(2):
        np.testing.assert_allclose(traj.x[b], scipy_flexible_joint(x0[b], t), rtol=0, atol=1e-6)
    # LaSalle: every run tends to x* (the link at q1_d)
    assert np.all(np.abs(traj.x[:, -1, 0] - 0.8) < 1e-3)


def test_verify_is_proven_with_V_dot_minus_kd_dq2_squared(system):
    plant, ctrl = system.defaults()
    cert = L.verify(plant, ctrl)
    assert cert.proven
    q1, q2, dq1, dq2 = cert.states
    kd = next(g for g in cert.gains if str(g) == "kd")
    assert sp.simplify(cert.V_dot - (-kd * dq2**2)) == 0
    passivity = cert.evidence_named("passivity")
    assert passivity is not None and passivity.holds and "lossless" in passivity.statement


def test_sweep_over_kd(system, tmp_path):
    import xarray as xr

    from lasalle.sweep import Axis, ICPoints, sweep

    plant, ctrl = system.defaults()
    res = sweep(plant, ctrl, [Axis("kd", np.array([1.0, 5.0, 20.0]))], ICPoints(np.array([[0.0, 0.0, 0.0, 0.0]])),
                ["settling_time", "final_error"], out=tmp_path / "s", t_final=10.0)
    ds = xr.open_zarr(res.path)
    assert ds["settling_time"].dims == ("kd", "run") and ds["kd"].values.tolist() == [1.0, 5.0, 20.0]
    for i, kd in enumerate((1.0, 5.0, 20.0)):
        traj = L.simulate(plant, system.controller(kd=kd), [[0.0, 0.0, 0.0, 0.0]], 10.0)
        assert ds["settling_time"].values[i, 0] == L.settling_time(traj)[0]


def test_cli_and_page(system, tmp_path):
    from _cli import run
    from fastapi.testclient import TestClient

    from lasalle.web import create_app

    out = tmp_path / "fj.csv"
    r = run("--systems", str(EXAMPLE), "simulate", "flexible-joint", "--q1-d", "0.5", "--kd", "8", "--q0", "0", "0.1",
            "--t-final", "4", "--out", str(out))
    assert r.exit_code == 0, r.stderr
    assert out.read_text().splitlines()[0] == "run,t,q1,q2,dq1,dq2,u,V"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    traj = L.simulate(system.plant(), system.controller(q1_d=0.5, kd=8.0), [[0.0, 0.1, 0.0, 0.0]], 4.0)
    np.testing.assert_allclose(data[:, 2:6], traj.x[0], rtol=1e-9, atol=1e-12)
    assert run("--systems", str(EXAMPLE), "verify", "flexible-joint").exit_code == 0
    with TestClient(create_app(registry=discover([EXAMPLE]), warm=False)) as client:
        body = client.post("/api/simulate", json={"system": "flexible-joint", "params": {"q1_d": 0.5, "kd": 8,
                                                                                         "q0": [0, 0.1]},
                                                  "t_final": 4}).json()
        np.testing.assert_array_equal(np.array(body["series"]["q1"]), traj.x[..., 0])
        # the drawing: the link end at distance L from the joint
        g = body["geometry"]
        np.testing.assert_allclose(np.hypot(np.array(g["x1"]), np.array(g["y1"])), 0.5, rtol=0, atol=1e-12)
