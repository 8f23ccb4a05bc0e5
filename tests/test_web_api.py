"""The JSON API of ``lasalle serve`` against lasalle itself, its error paths and its limits.

Oracles: every value the API returns is compared with the public API called directly with the
objects built by hand (``lasalle.simulate`` + ``lasalle.metrics``, ``lasalle.verify``); the
animation geometry with the plant's potential-energy formula (the link heights) and with
rotation-matrix identities.  The server runs the same deterministic kernels, and JSON carries
doubles exactly (``repr``), so those comparisons are exact unless a tolerance is stated.
"""

from __future__ import annotations

import asyncio
import json
import sys
import warnings
from pathlib import Path

import httpx
import numpy as np
import pytest

with warnings.catch_warnings():  # Starlette >= 1.10 asks for httpx2, which is not a dependency
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient
import lasalle as L
from lasalle import metrics as MX
from lasalle.systems import two_link as tl
from lasalle.web import Limits, create_app
from lasalle.web.app import LRUCache

METRICS = ("settling_time", "overshoot", "peak_input", "chattering_index", "final_error", "input_energy")


@pytest.fixture(scope="module")
def client():
    # warm: the kernels are compiled before the first request (a cold Numba cache on a fresh
    # clone takes longer than the 10 s wall-time limit the requests run under)
    with TestClient(create_app()) as c:
        yield c


def arr(values) -> np.ndarray:
    """JSON lists with null -> float arrays with NaN."""
    return np.array([[np.nan if v is None else v for v in row] for row in values], dtype=np.float64)


def assert_matches(body: dict, traj: L.Trajectory) -> None:
    """A /api/simulate body holds exactly ``traj``'s samples, status and metrics."""
    assert body["columns"] == list(traj.columns[2:])
    np.testing.assert_array_equal(body["t"], traj.t)
    data = np.concatenate([traj.x, traj.u, traj.V[..., None]], axis=-1)
    for i, name in enumerate(body["columns"]):
        np.testing.assert_array_equal(arr(body["series"][name]), data[..., i], err_msg=name)
    assert body["status"] == [L.Status(int(s)).name.lower() for s in traj.status]
    np.testing.assert_array_equal(body["t_end"], traj.t_end)
    for m in METRICS:
        expected = getattr(MX, m)(traj)
        got = np.array([np.inf if v is None else v for v in body["metrics"][m]])
        np.testing.assert_array_equal(got, expected, err_msg=m)


# ---------------------------------------------------------------------------------------------
# Values equal lasalle.simulate for the same settings
# ---------------------------------------------------------------------------------------------
def test_two_link_equals_simulate_and_the_issue_example(client):
    r = client.post("/api/simulate", json={"system": "two-link", "params": {"k1": 2}, "t_final": 10})
    assert r.status_code == 200, r.text
    body = r.json()
    # CLI defaults: q(0) = (1, 2), dq(0) = 0, Dopri5(1e-6, 1e-9), 1001 output points
    traj = L.simulate(L.TwoLinkArm(), L.PassivityArm(k1=2.0), [[1.0, 2.0, 0.0, 0.0]], 10.0, solver=L.Dopri5())
    assert_matches(body, traj)
    assert len(body["t"]) == 1001 and body["solver"] == L.Dopri5().describe()
    assert body["status"] == ["ok"]


def test_two_link_geometry_is_the_plants_kinematics(client):
    body = client.post("/api/simulate", json={"system": "two-link", "params": {"l1": 0.5, "l2": 0.3, "m1": 2,
                                                                                  "m2": 1}, "t_final": 3}).json()
    g = {k: arr(v) for k, v in body["geometry"].items()}
    q1, q2 = arr(body["series"]["q1"]), arr(body["series"]["q2"])
    # link lengths: |p1| = l1, |p2 - p1| = l2 (1e-12 m: round-off of cos/sin)
    np.testing.assert_allclose(np.hypot(g["x1"], g["y1"]), 0.5, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(g["x2"] - g["x1"], g["y2"] - g["y1"]), 0.3, rtol=0, atol=1e-12)
    # heights against the plant's potential P = g (m1 y1 + m2 y2) (the plant's sign convention)
    plant = L.TwoLinkArm(l1=0.5, l2=0.3, m1=2.0, m2=1.0)
    P = np.array([[tl.potential(plant.values(), a, b) for a, b in zip(r1, r2)] for r1, r2 in zip(q1, q2)])
    np.testing.assert_allclose(plant.g * (2.0 * g["y1"] + 1.0 * g["y2"]), P, rtol=1e-12, atol=1e-12)


def test_scalar_arm_euler_sampled_equals_simulate(client):
    body = client.post("/api/simulate", json={
        "system": "scalar-arm", "params": {"law": "lyapunov", "k": 2.5, "q_ref": 0.5, "q0": [0.2], "xi0": [0.1]},
        "t_final": 4, "solver": "euler", "dt": 0.002, "sample_period": 0.01,
    }).json()
    traj = L.simulate(L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov", k=2.5, q_ref=0.5),
                      [[0.2, 0.0, 0.1]], 4.0, solver=L.Euler(dt=0.002), sample_period=0.01)
    assert_matches(body, traj)
    assert body["geometry"] is None and body["sample_period"] == 0.01
    assert len(body["t"]) == 2001  # every Euler step: 4 / 0.002 + 1


def test_rigid_body_mrp_equals_simulate_and_rotations_are_orthonormal(client):
    body = client.post("/api/simulate", json={
        "system": "rigid-body", "params": {"k1": 2, "k2": 5, "kinematics": "mrp", "rho0": [0.3, -0.2, 0.4]},
        "t_final": 5, "solver": "rk4", "dt": 0.01, "t_step": 0.05,
    }).json()
    traj = L.simulate(L.RigidBody(kinematics=L.MRP()), L.PassivityAttitude(k1=2.0, k2=5.0),
                      [[0.3, -0.2, 0.4, 0.004, -0.007, 0.017]], 5.0, solver=L.RK4(dt=0.01),
                      t_eval=np.minimum(np.arange(101) * 0.05, 5.0))
    assert_matches(body, traj)
    R = np.array(body["geometry"]["R"])  # (B, T, 3, 3)
    assert R.shape == (1, 101, 3, 3)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(R, L.MRP().to_rotation_matrix(traj.x[..., :3]), rtol=0, atol=0)


def test_several_runs_batch_first(client):
    body = client.post("/api/simulate", json={
        "system": "two-link", "params": {"q0": [[1, 2], [0.5, -0.5], [0, 0]]}, "t_final": 2,
    }).json()
    x0 = [[1, 2, 0, 0], [0.5, -0.5, 0, 0], [0, 0, 0, 0]]
    traj = L.simulate(L.TwoLinkArm(), L.PassivityArm(), np.array(x0, float), 2.0)
    assert_matches(body, traj)
    assert np.array(body["series"]["q1"]).shape == (3, 1001)
    assert all(len(v) == 3 for v in body["metrics"].values())


def test_a_diverged_run_has_null_rows_and_a_status(client):
    # Euler with dt = 0.5 s on the arm (natural frequency ~ sqrt(Kp / M) ~ 3 rad/s) blows up
    body = client.post("/api/simulate", json={"system": "two-link", "params": {"kp": [50, 50]}, "t_final": 200,
                                               "solver": "euler", "dt": 0.5}).json()
    traj = L.simulate(L.TwoLinkArm(), L.PassivityArm(Kp=np.diag([50.0, 50.0])), [[1.0, 2.0, 0.0, 0.0]], 200.0,
                      solver=L.Euler(dt=0.5))
    assert traj.status[0] == L.Status.DIVERGED  # the premise
    assert body["status"] == ["diverged"] and body["status_text"][0].startswith("diverged at t = ")
    assert body["series"]["q1"][0][-1] is None and body["metrics"]["settling_time"] == [None]
    assert_matches(body, traj)


def test_a_run_without_a_finite_sample_has_null_metrics(client):
    # m1 = 1e308 overflows the gravity torque (m1 + m2) g l1 cos q1, so u(0) = inf: no finite first
    # row, which lasalle.metrics refuses; the other cell keeps its metrics
    body = client.post("/api/sweep", json={"system": "two-link", "t_final": 1, "x": {"name": "m1", "values": [2.5, 1e308]},
                                            "y": {"name": "k1", "values": [1]}}).json()
    assert all(v[0][1] is None for v in body["metrics"].values()), body["metrics"]
    traj = L.simulate(L.TwoLinkArm(), L.PassivityArm(), [[1.0, 2.0, 0.0, 0.0]], 1.0)
    for m in METRICS:
        got, want = body["metrics"][m][0][0], float(getattr(MX, m)(traj)[0])
        assert (got is None and want == np.inf) or got == pytest.approx(want, rel=1e-12), m


# ---------------------------------------------------------------------------------------------
# Verify and the certificate cache
# ---------------------------------------------------------------------------------------------
def test_verify_equals_lasalle_verify_and_is_cached(client):
    r1 = client.post("/api/verify", json={"system": "scalar-arm", "params": {"law": "report"}})
    assert r1.status_code == 200, r1.text
    a = r1.json()
    cert = L.verify(L.ScalarArm(), L.BacksteppingScalarArm(law="report"))
    assert a["verdict"] == cert.verdict.value == "refuted"
    assert a["V_dot"] == str(cert.V_dot) and a["certificate"] == json.loads(json.dumps(cert.to_json()))
    assert a["counterexample"]["V_dot"] == cert.counterexample.V_dot > 0
    assert a["cached"] is False
    b = client.post("/api/verify", json={"system": "scalar-arm", "params": {"law": "report", "q_ref": 0.3}}).json()
    assert b["cached"] is True  # q_ref = 0.3 is the default: the same loop, the same key
    assert {**b, "cached": False} == a


def test_verify_two_link_proven(client):
    body = client.post("/api/verify", json={"system": "two-link", "params": {"k1": 3, "kp": [20, 5]}}).json()
    assert body["verdict"] == L.verify(L.TwoLinkArm(), L.PassivityArm(k1=3.0, Kp=np.diag([20.0, 5.0]))).verdict.value
    assert body["verdict"] == "proven" and body["counterexample"] is None


def test_lru_cache_keeps_the_most_recent():
    c = LRUCache(2)
    c.put("a", 1)
    c.put("b", 2)
    assert c.get("a") == 1  # a is now the most recent
    c.put("c", 3)
    assert c.get("b") is None and c.get("a") == 1 and c.get("c") == 3 and len(c) == 2


def test_each_app_has_its_own_cache():
    a, b = create_app(warm=False), create_app(warm=False)
    assert a.state.lasalle.certificates is not b.state.lasalle.certificates


# ---------------------------------------------------------------------------------------------
# Sweep: one run a cell, equal to simulating each cell alone
# ---------------------------------------------------------------------------------------------
def test_sweep_equals_cell_by_cell_simulation(client):
    xs, ys = [0.5, 2.0, 6.0], [5.0, 20.0]
    r = client.post("/api/sweep", json={"system": "two-link", "params": {"kp": [10, 7]}, "t_final": 8,
                                         "x": {"name": "k1", "values": xs},
                                         "y": {"name": "kp", "index": 0, "values": ys}})
    assert r.status_code == 200, r.text
    body = r.json()
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            traj = L.simulate(L.TwoLinkArm(), L.PassivityArm(k1=x, Kp=np.diag([y, 7.0])), [[1.0, 2.0, 0.0, 0.0]], 8.0)
            for m in METRICS:
                got = body["metrics"][m][i][j]
                want = float(getattr(MX, m)(traj)[0])
                # a batch of per-run controllers steps each run as alone: equal to round-off
                assert (got is None and want == np.inf) or got == pytest.approx(want, rel=1e-12, abs=1e-15), m
            assert body["status"][i][j] == "ok"
    assert body["x"]["values"] == xs and body["y"] == {"name": "kp", "index": 0, "values": ys}


# ---------------------------------------------------------------------------------------------
# Every 4xx names the field
# ---------------------------------------------------------------------------------------------
BAD_SIMULATE = [
    ({"system": "nope"}, "system", "two-link"),
    ({"params": {}}, "system", ""),
    ({"system": "two-link", "params": {"kq": 2}}, "params.kq", "Extra inputs"),
    ({"system": "two-link", "tfinal": 2}, "tfinal", "Extra inputs"),
    ({"system": "two-link", "params": {"k1": "big"}}, "params.k1", "number"),
    ({"system": "two-link", "params": {"k1": -2}}, "params.k1", "k1 must be > 0"),
    ({"system": "two-link", "params": {"q0": [1]}}, "params.q0", "at least 2"),
    ({"system": "two-link", "params": {"kp": [1, 2, 3]}}, "params.kp", "at most 2"),
    ({"system": "two-link", "params": {"kp": [10, -1]}}, "params.kp", "Kp"),
    ({"system": "two-link", "params": {"m1": 0}}, "params.m1", "m1"),
    ({"system": "two-link", "params": {"q0": [[1, 2], [0, 0], [1, 1]], "dq0": [[0, 0], [1, 1]]}}, "params.dq0",
     "dq0 was given 2 times but q0 3 times"),
    ({"system": "two-link", "t_final": 0}, "t_final", "greater than 0"),
    ({"system": "two-link", "t_final": -3}, "t_final", "greater than 0"),
    ({"system": "two-link", "solver": "euler"}, "dt", "needs dt"),
    ({"system": "two-link", "solver": "ode45"}, "solver", "dopri5"),
    ({"system": "two-link", "dt": 0.01}, "dt", "dt applies to solver euler or rk4"),
    ({"system": "two-link", "solver": "rk4", "dt": 0.01, "rtol": 1e-3}, "rtol", "rtol applies to solver dopri5"),
    ({"system": "two-link", "solver": "rk4", "dt": -0.01}, "dt", "dt must be > 0"),
    ({"system": "two-link", "solver": "rk4", "dt": 50}, "dt", "dt must be <= t_final"),
    ({"system": "two-link", "rtol": 0}, "rtol", "rtol must be > 0"),
    ({"system": "two-link", "rtol": 1e-20}, "rtol", "rtol must be >= 1e-14"),
    ({"system": "two-link", "sample_period": 0}, "sample_period", "sample_period must be > 0"),
    ({"system": "two-link", "sample_period": 100}, "sample_period", "sample_period must be <= t_final"),
    ({"system": "two-link", "t_step": -1}, "t_step", "t_step must be > 0"),
    ({"system": "scalar-arm", "params": {"k": 3}}, "params.k", "k is the z gain of law lyapunov"),
    ({"system": "scalar-arm", "params": {"law": "backstep"}}, "params.law", "lyapunov"),
    ({"system": "scalar-arm", "params": {"p1": 0.4, "p3": 0.3}}, "params.p1", "p1"),
    ({"system": "scalar-arm", "params": {"q0": [[0.1], [0.2]], "xi0": [[0], [0], [0]]}}, "params.q0",
     "q0 was given 2 times but xi0 3 times"),
    ({"system": "rigid-body", "params": {"shadow": False}}, "params.shadow", "applies to kinematics mrp only"),
    ({"system": "rigid-body", "params": {"kinematics": "euler"}}, "params.kinematics", "mrp"),
    ({"system": "rigid-body", "params": {"j": [1, 0, 0, 0, 1, 0, 0, 0, -1]}}, "params.j", "positive definite"),
    ({"system": "rigid-body", "params": {"j": [1, 2, 3]}}, "params.j", "at least 9"),
    ({"system": "rigid-body", "params": {"kp": [1, 2]}}, "params.kp", "Extra inputs"),
]


def _check_error(r: httpx.Response, status: int, field: str, match: str) -> dict:
    assert r.status_code == status, r.text
    body = r.json()
    assert set(body) == {"error", "field", "detail"}
    assert body["field"] == (field or None), body
    assert match in body["error"], body
    if field:  # the message names the field (its last part, as a user wrote it)
        assert field.split(".")[-1].split("[")[0] in body["error"], body
    assert "Traceback" not in r.text
    return body


@pytest.mark.parametrize(("body", "field", "match"), BAD_SIMULATE, ids=[f for _, f, _ in BAD_SIMULATE])
def test_simulate_errors_name_the_field(client, body, field, match):
    _check_error(client.post("/api/simulate", json=body), 422, field, match)


@pytest.mark.parametrize("text", ['{"system": "two-link", "params": {"k1": NaN}}',
                                  '{"system": "two-link", "params": {"k1": Infinity}}'])
def test_non_finite_numbers_are_refused(client, text):
    r = client.post("/api/simulate", content=text, headers={"content-type": "application/json"})
    _check_error(r, 422, "params.k1", "finite")


def test_broken_json_is_a_422(client):
    r = client.post("/api/simulate", content=b'{"system": "two-link",', headers={"content-type": "application/json"})
    assert r.status_code == 422 and "JSON" in r.json()["error"] and "Traceback" not in r.text


def test_verify_refuses_initial_conditions(client):
    r = client.post("/api/verify", json={"system": "two-link", "params": {"q0": [1, 2]}})
    _check_error(r, 422, "params.q0", "Extra inputs")
    _check_error(client.post("/api/verify", json={"system": "two-link", "params": {"k1": 0}}), 422, "params.k1",
                 "k1 must be > 0")


BAD_SWEEP = [
    ({"x": {"name": "k9", "values": [1]}, "y": {"name": "k1", "values": [1]}}, "x.name", "one of kp, k1"),
    ({"x": {"name": "k1", "index": 1, "values": [1]}, "y": {"name": "k1", "values": [1]}}, "x.index", "k1 is a number"),
    ({"x": {"name": "k1", "values": [1]}, "y": {"name": "kp", "values": [1]}}, "y.index", "must be 0 to 1"),
    ({"x": {"name": "k1", "values": [1]}, "y": {"name": "kp", "index": 2, "values": [1]}}, "y.index", "0 to 1"),
    ({"x": {"name": "k1", "values": []}, "y": {"name": "m1", "values": [1]}}, "x.values", "at least 1"),
    ({"x": {"name": "k1", "values": [1, -1]}, "y": {"name": "m1", "values": [1]}}, "params.k1", "k1 must be > 0"),
    ({"x": {"name": "law", "values": [1]}, "y": {"name": "m1", "values": [1]}}, "x.name", "numeric parameter"),
    ({"x": {"name": "k1", "values": [1]}, "y": {"name": "m1", "values": [1]},
      "params": {"q0": [[1, 2], [0, 0]]}}, "params", "one run a cell"),
]


@pytest.mark.parametrize(("extra", "field", "match"), BAD_SWEEP, ids=[f"{i}-{f}" for i, (_, f, _) in enumerate(BAD_SWEEP)])
def test_sweep_errors_name_the_field(client, extra, field, match):
    _check_error(client.post("/api/sweep", json={"system": "two-link", "t_final": 1, **extra}), 422, field, match)


# ---------------------------------------------------------------------------------------------
# Limits: 413 over a size limit, 429 when busy
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small():
    limits = Limits(max_runs=2, max_points=5000, max_steps=10_000, max_sweep_cells=4, max_sweep_points=6000,
                    max_body_bytes=4000)
    with TestClient(create_app(limits)) as c:  # warm, as in client()
        yield c


LIMITED = [
    ("/api/simulate", {"params": {"q0": [[1, 2], [0, 0], [1, 1]]}}, "params", "at most 2"),
    ("/api/simulate", {"t_step": 0.001}, "t_step", "at most 5000"),
    ("/api/simulate", {"params": {"q0": [[1, 2], [0, 0]]}, "t_step": 0.01}, "t_step", "at most 5000"),
    ("/api/simulate", {"solver": "euler", "dt": 0.001}, "dt", "at most 10000"),
    ("/api/simulate", {"sample_period": 1e-3}, "sample_period", "at most 10000"),
    ("/api/sweep", {"x": {"name": "k1", "values": [1, 2, 3]}, "y": {"name": "m1", "values": [1, 2]}}, "x.values",
     "at most 4"),
    ("/api/sweep", {"x": {"name": "k1", "values": [1, 2]}, "y": {"name": "m1", "values": [1, 2]}, "t_step": 0.01},
     "t_step", "at most 6000"),
]


@pytest.mark.parametrize(("path", "extra", "field", "match"), LIMITED)
def test_over_a_limit_is_413(small, path, extra, field, match):
    _check_error(small.post(path, json={"system": "two-link", **extra}), 413, field, match)


def test_euler_points_over_the_limit(small):
    # t_final 60 / dt 0.01 = 6000 steps (< 10000 allowed) but 6001 output points (> 5000)
    _check_error(small.post("/api/simulate", json={"system": "two-link", "t_final": 60, "solver": "euler",
                                                   "dt": 0.01}), 413, "dt", "at most 5000")


def test_a_large_body_is_413(small):
    r = small.post("/api/simulate", json={"system": "two-link", "params": {"q0": [[1.0, 2.0]] * 400}})
    assert r.status_code == 413 and "at most 4000" in r.json()["error"]


def test_dopri5_steps_are_capped_by_the_limit(small):
    # rtol 1e-13 over 30 s needs far more than 10 000 steps: the run stops with max_steps, a result
    body = small.post("/api/simulate", json={"system": "two-link", "rtol": 1e-13, "atol": 1e-15}).json()
    assert body["status"] == ["max_steps"]
    traj = L.simulate(L.TwoLinkArm(), L.PassivityArm(), [[1.0, 2.0, 0.0, 0.0]], 30.0,
                      solver=L.Dopri5(rtol=1e-13, atol=1e-15, max_steps=10_000))
    assert_matches(body, traj)


def test_wall_time_over_the_limit_is_413():
    with TestClient(create_app(Limits(wall_time_s=1e-3), warm=False)) as c:
        c.post("/api/simulate", json={"system": "two-link", "t_final": 0.1})  # load the kernel
        r = c.post("/api/sweep", json={"system": "two-link", "t_final": 300,
                                       "x": {"name": "k1", "values": list(np.linspace(0.5, 8, 8))},
                                       "y": {"name": "m1", "values": list(np.linspace(1, 4, 8))}})
    _check_error(r, 413, "", "longer than the server's limit of 0.001 s")


def test_a_certificate_past_its_wall_time_is_413_then_cached():
    import time

    app = create_app(Limits(verify_wall_time_s=1e-3), warm=False)
    body = {"system": "rigid-body", "params": {"k2": 7}}
    with TestClient(app) as c:
        _check_error(c.post("/api/verify", json=body), 413, "", "longer than the server's limit of 0.001 s")
        pool = app.state.lasalle.verify_pool
        deadline = time.monotonic() + 120
        while pool.busy and time.monotonic() < deadline:  # the computation goes on in its thread
            time.sleep(0.05)
        r = c.post("/api/verify", json=body)
    assert r.status_code == 200 and r.json()["cached"] is True
    assert r.json()["verdict"] == L.verify(L.RigidBody(), L.PassivityAttitude(k2=7.0)).verdict.value


def test_busy_server_answers_429_at_once():
    app = create_app(Limits(concurrent_simulations=1), warm=False)
    heavy = {"system": "two-link", "t_final": 300, "x": {"name": "k1", "values": list(np.linspace(0.5, 8, 8))},
             "y": {"name": "m1", "values": list(np.linspace(1, 4, 8))}}
    light = {"system": "two-link", "t_final": 1}
    pool = app.state.lasalle.sim_pool

    async def main():
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test") as c:
            assert (await c.post("/api/simulate", json=light)).status_code == 200  # kernel loaded
            first = asyncio.create_task(c.post("/api/sweep", json=heavy))
            while pool.busy < 1:  # until the sweep holds the only slot
                await asyncio.sleep(0.001)
            t0 = asyncio.get_running_loop().time()
            busy = await c.post("/api/simulate", json=light)
            waited = asyncio.get_running_loop().time() - t0
            done = await first
            again = await c.post("/api/simulate", json=light)
        return busy, waited, done, again

    busy, waited, done, again = asyncio.run(main())
    _check_error(busy, 429, "", "slots are busy")
    assert busy.headers["retry-after"] == "1"
    assert waited < 0.5  # answered at once, not queued behind the sweep (0.5 s: a loaded machine)
    assert done.status_code == 200 and again.status_code == 200


# ---------------------------------------------------------------------------------------------
# The page and its assets
# ---------------------------------------------------------------------------------------------
def test_page_and_plotly_are_served_locally(client):
    import plotly

    page = client.get("/")
    assert page.status_code == 200 and '<script src="/vendor/plotly.min.js">' in page.text
    js = client.get("/vendor/plotly.min.js")
    plotly_file = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    assert js.status_code == 200 and js.content == plotly_file.read_bytes()
    for asset in ("/static/app.js", "/static/style.css"):
        r = client.get(asset)
        assert r.status_code == 200
        assert "http://" not in r.text and "https://" not in r.text  # offline: no CDN, no remote asset
    assert "https://" not in page.text and "http://" not in page.text
    assert client.get("/docs").status_code == 404  # FastAPI's docs page would load a CDN


def test_openapi_lists_the_api(client):
    schema = client.get("/openapi.json").json()
    assert {"/api/simulate", "/api/verify", "/api/sweep", "/api/systems"} <= set(schema["paths"])
    for path in ("/api/simulate", "/api/verify", "/api/sweep"):
        assert {"200", "413", "422", "429"} <= set(schema["paths"][path]["post"]["responses"])


def test_systems_lists_defaults_and_columns(client):
    info = client.get("/api/systems").json()
    by = {s["name"]: s for s in info["systems"]}
    assert by["two-link"]["columns"] == list(L.TwoLinkArm().state_names + L.TwoLinkArm().input_names) + ["V"]
    k1 = next(p for p in by["two-link"]["params"] if p["name"] == "k1")
    assert k1["default"] == L.PassivityArm().k1
    kp = next(p for p in by["two-link"]["params"] if p["name"] == "kp")
    assert kp["default"] == np.diag(L.PassivityArm().Kp).tolist()
    assert by["rigid-body"]["t_final"] == 40.0 and info["limits"]["max_runs"] == Limits().max_runs
    # every plotted series and every dimensional metric has its unit (the plants' docs)
    for s in info["systems"]:
        assert set(s["columns"]) | {"peak_input", "input_energy", "final_error"} == set(s["units"]), s["name"]
    assert by["scalar-arm"]["units"]["tau"] == "N m/s"  # tau = d(xi)/dt, a torque rate
    assert by["two-link"]["units"]["u1"] == "N m" and by["rigid-body"]["units"]["rho1"] == "-"


# ---------------------------------------------------------------------------------------------
# lasalle serve
# ---------------------------------------------------------------------------------------------
def test_serve_binds_localhost_and_no_open_never_opens(monkeypatch):
    import webbrowser

    import uvicorn
    from _cli import run

    calls, opened = [], []
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: calls.append(kw))
    monkeypatch.setattr(webbrowser, "open", lambda *a, **k: opened.append(a))
    monkeypatch.setattr(webbrowser, "get", lambda *a, **k: object())  # a browser is at hand
    interval = sys.getswitchinterval()
    r = run("serve", "--no-open", "--port", "8123")
    assert r.exit_code == 0, r.output
    assert sys.getswitchinterval() == interval  # restored when the server returns
    # the bound address, the port and the keep-alive; the hardening options (a header timeout, a
    # connection cap, docs/hardening.md) come with them
    assert len(calls) == 1
    assert {k: calls[0][k] for k in ("host", "port", "log_level", "timeout_keep_alive")} == \
        {"host": "127.0.0.1", "port": 8123, "log_level": "warning", "timeout_keep_alive": 30}
    assert opened == []
    assert "http://127.0.0.1:8123/" in r.output


def test_serve_opens_the_page_only_when_a_browser_is_at_hand(monkeypatch):
    import threading
    import webbrowser

    import uvicorn
    from _cli import run

    class Now:  # threading.Timer that fires at start()
        def __init__(self, delay, fn, args=()):
            self.fn, self.args = fn, args

        def start(self):
            self.fn(*self.args)

    opened = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: None)
    monkeypatch.setattr(threading, "Timer", Now)
    monkeypatch.setattr(webbrowser, "open", lambda url, *a, **k: opened.append(url))
    monkeypatch.setattr(webbrowser, "get", lambda *a, **k: object())
    assert run("serve", "--port", "8124").exit_code == 0
    assert opened == ["http://127.0.0.1:8124/"]

    def none(*a, **k):
        raise webbrowser.Error("could not locate runnable browser")

    monkeypatch.setattr(webbrowser, "get", none)
    assert run("serve", "--port", "8125").exit_code == 0
    assert opened == ["http://127.0.0.1:8124/"]  # no browser at hand: nothing opened
