"""Tests of ``lasalle.sweep`` in-process: per-run parameters, axes, the planner, the store.

Oracles:

* a sweep's value at a grid point equals ``lasalle.simulate`` of that one setting (built
  independently with ``dataclasses.replace``) followed by the same ``lasalle.metrics``
  function, bit for bit: each run of the batched kernel is computed alone (its own steps, its
  own parameter row), so the batch it sits in does not change it;
* log-spaced axes against the closed form ``start * (stop/start)^(k/(n-1))``;
* the planner's blocks against a brute-force enumeration of the run array;
* an interrupted and resumed sweep against an uninterrupted one (bit for bit), also after a
  chunk's files were overwritten without a marker (a half-written chunk);
* the certificate codes against ``lasalle.verify`` run directly.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import xarray as xr
import zarr

import lasalle as L
from lasalle import metrics as M
from lasalle.errors import IncompatibleSystemError, ParameterError, ShapeError
from lasalle.sweep import (
    VERDICT_CODES,
    Axis,
    ChunkPlan,
    ICGrid,
    ICPoints,
    ICRandom,
    SweepInterrupted,
    SweepMismatchError,
    gain_axes,
    sweep,
)
from lasalle.sweep.grid import apply_gains, resolve_gain_axes

ARM, CTRL = L.TwoLinkArm(), L.PassivityArm()
T_FINAL = 4.0
SOLVER = L.Dopri5(rtol=1e-6, atol=1e-9)
T_EVAL = np.linspace(0.0, T_FINAL, 201)


# ---------------------------------------------------------------------------------------------
# Per-run plants and controllers in simulate
# ---------------------------------------------------------------------------------------------
def test_simulate_with_one_controller_per_run_equals_separate_runs():
    ctrls = [L.PassivityArm(k1=0.5, q_ref=(0.2, -0.3)), L.PassivityArm(k1=2.0, Kp=30.0, q_ref=(-0.5, 0.1))]
    x0 = np.array([[1.0, 0.5, 0.0, 0.0], [-1.0, 2.0, 0.1, 0.0]])
    both = L.simulate(ARM, ctrls, x0, T_FINAL, solver=SOLVER, t_eval=T_EVAL)
    assert both.controllers == tuple(ctrls) and both.controller_of(1) is ctrls[1]
    for b, c in enumerate(ctrls):
        one = L.simulate(ARM, c, x0[b:b + 1], T_FINAL, solver=SOLVER, t_eval=T_EVAL)
        np.testing.assert_array_equal(both.x[b], one.x[0])
        np.testing.assert_array_equal(both.u[b], one.u[0])
        # the metrics measure each run against its own set point
        np.testing.assert_array_equal(M.final_error(both)[b], M.final_error(one)[0])
        np.testing.assert_array_equal(M.settling_time(both)[b], M.settling_time(one)[0])
        np.testing.assert_array_equal(M.overshoot(both)[b], M.overshoot(one)[0])
    # independent check of the set point used: |q(t_end) - q_ref| of each run by hand
    hand = np.linalg.norm(both.x[:, -1, :2] - np.array([c.q_ref for c in ctrls]), axis=1)
    np.testing.assert_allclose(M.final_error(both), hand, rtol=0, atol=1e-15)


def test_simulate_with_one_plant_per_run():
    plants = [L.TwoLinkArm(m2=1.0), L.TwoLinkArm(m2=3.0)]
    x0 = np.array([[1.0, 0.5, 0.0, 0.0]] * 2)
    both = L.simulate(plants, CTRL, x0, T_FINAL, solver=SOLVER, t_eval=T_EVAL)
    for b, p in enumerate(plants):
        one = L.simulate(p, CTRL, x0[b:b + 1], T_FINAL, solver=SOLVER, t_eval=T_EVAL)
        np.testing.assert_array_equal(both.x[b], one.x[0])
    assert both.plant_of(1) is plants[1]
    assert not np.array_equal(both.x[0], both.x[1])


def test_simulate_per_run_errors():
    x0 = np.zeros((2, 4))
    with pytest.raises(ShapeError, match=r"controller sequence must hold one object per run, B = 2.*got 3"):
        L.simulate(ARM, [CTRL] * 3, x0, 1.0)
    with pytest.raises(IncompatibleSystemError, match="one class; got PassivityArm and ZeroInput"):
        L.simulate(ARM, [CTRL, L.ZeroInput()], x0, 1.0)
    with pytest.raises(ShapeError, match="empty list"):
        L.simulate([], CTRL, x0, 1.0)


# ---------------------------------------------------------------------------------------------
# Axes
# ---------------------------------------------------------------------------------------------
def test_axis_parse_linear_log_and_list():
    a = Axis.parse("k1=0.25:4:16")
    np.testing.assert_array_equal(a.values, np.linspace(0.25, 4.0, 16))
    g = Axis.parse("k1=log:0.25:4:5")
    closed = 0.25 * (4.0 / 0.25) ** (np.arange(5) / 4)  # 0.25, 0.5, 1, 2, 4
    np.testing.assert_allclose(g.values, closed, rtol=4e-16 * 4)
    np.testing.assert_allclose(g.values, [0.25, 0.5, 1.0, 2.0, 4.0], rtol=1e-15)
    assert g.spacing == "log"
    assert Axis.parse("D=0,0.5,2").values.tolist() == [0.0, 0.5, 2.0]


@pytest.mark.parametrize("text, match", [
    ("k1", "an axis is written NAME=START:STOP:NUM"),
    ("k1=1:2", "must have START:STOP:NUM"),
    ("k1=1:2:x", "NUM of 'k1=1:2:x' must be an integer"),
    ("k1=log:0:2:3", "log axis k1 needs start and stop > 0"),
    ("k1=1:1:3", "would repeat one value"),
    ("k1=1:2:0", r"NUM must be an integer in \[1,"),
    ("k1=a,b", "must be numbers"),
])
def test_axis_parse_errors(text, match):
    with pytest.raises(ParameterError, match=match):
        Axis.parse(text)


def test_gain_axes_and_their_meaning():
    names = gain_axes(ARM, CTRL)
    for n in ("k1", "Kp", "q_ref1", "q_ref2", "D", "m1", "m2", "l1", "l2", "g", "plant.D", "controller.k1"):
        assert n in names
    assert names["Kp"].meaning() == "controller.Kp = value * I"
    t = resolve_gain_axes(ARM, CTRL, [Axis("Kp", [3.0]), Axis("D", [0.5]), Axis("q_ref2", [-0.7]), Axis("m2", [2.0])])
    p, c = apply_gains(ARM, CTRL, t, [3.0, 0.5, -0.7, 2.0])
    np.testing.assert_array_equal(c.Kp, 3.0 * np.eye(2))
    np.testing.assert_array_equal(p.D, 0.5 * np.eye(2))
    np.testing.assert_array_equal(c.q_ref, [CTRL.q_ref[0], -0.7])
    assert p.m2 == 2.0 and c.k1 == CTRL.k1
    with pytest.raises(ParameterError, match=r"'kd' is not a field of TwoLinkArm or PassivityArm; the gain axes are .*k1"):
        resolve_gain_axes(ARM, CTRL, [Axis("kd", [1.0])])
    with pytest.raises(ParameterError, match="both sweep controller.k1"):
        resolve_gain_axes(ARM, CTRL, [Axis("k1", [1.0]), Axis("controller.k1", [2.0])])


def test_bad_axis_value_is_refused_before_anything_runs(tmp_path):
    with pytest.raises(ParameterError, match=r"axis k1 = -1 \(controller.k1 = value\): k1 must be > 0"):
        sweep(ARM, CTRL, [Axis("k1", [1.0, -1.0])], ICPoints(np.zeros((1, 4))), ["final_error"],
              out=tmp_path / "s", t_final=1.0)
    assert not (tmp_path / "s").exists()
    with pytest.raises(ParameterError, match="'p' is not a state of TwoLinkArm; the initial-condition axes are q1"):
        sweep(ARM, CTRL, [], ICGrid((Axis("p", [0.0]),)), ["final_error"], out=tmp_path / "s", t_final=1.0)
    with pytest.raises(ParameterError, match="unknown metric 'speed'; the metrics are settling_time"):
        sweep(ARM, CTRL, [], ICPoints(np.zeros((1, 4))), ["speed"], out=tmp_path / "s", t_final=1.0)


# ---------------------------------------------------------------------------------------------
# The planner
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("shape, chunk_runs", [((16, 16, 64, 64), 1000), ((5, 4), 3), ((7,), 10), ((3, 5, 2), 4),
                                               ((2, 3), 1)])
def test_chunk_plan_covers_every_run_once(shape, chunk_runs):
    plan = ChunkPlan(shape, chunk_runs)
    if math.prod(shape) > 100_000:
        c = plan.chunk_shape
        assert c == (1, 1, 15, 64) and math.prod(c) <= chunk_runs
        return
    seen = np.zeros(shape, dtype=int)
    for k in range(plan.n_chunks):
        idx = plan.indices(k)
        assert 1 <= idx.shape[0] <= chunk_runs
        region = plan.region(k)
        np.testing.assert_array_equal(idx, np.argwhere(np.ones(plan.region_shape(k)))
                                      + [r.start for r in region])
        seen[tuple(idx.T)] += 1
    np.testing.assert_array_equal(seen, 1)


# ---------------------------------------------------------------------------------------------
# Sweeps end to end
# ---------------------------------------------------------------------------------------------
GRID = [Axis.linear("k1", 0.5, 3.0, 3), Axis.log("Kp", 2.0, 50.0, 2)]
ICS = ICGrid((Axis.linear("q1", -2.0, 2.0, 3), Axis.linear("q2", -1.0, 1.0, 2)), base=np.array([0, 0, 0.0, 0.0]))
KW = {"t_final": T_FINAL, "solver": SOLVER, "t_eval": T_EVAL, "chunk_runs": 4}
METRICS = ["settling_time", "overshoot", "peak_u", "chattering", "final_error", "input_energy"]
FUNCS = {"settling_time": M.settling_time, "overshoot": M.overshoot, "peak_u": M.peak_input,
         "chattering": M.chattering_index, "final_error": M.final_error, "input_energy": M.input_energy}


def _direct(k1, kp, q1, q2):
    ctrl = dataclasses.replace(CTRL, k1=k1, Kp=kp * np.eye(2))
    tr = L.simulate(ARM, ctrl, [[q1, q2, 0.0, 0.0]], T_FINAL, solver=SOLVER, t_eval=T_EVAL)
    return tr


@pytest.fixture(scope="module")
def grid_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "grid"
    res = sweep(ARM, CTRL, GRID, ICS, METRICS, out=path, **KW)
    return path, res


def test_grid_sweep_store_equals_direct_runs(grid_store):
    path, res = grid_store
    plan = ChunkPlan((3, 2, 3, 2), 4)  # blocks (1, 1, 2, 2): q1 cut in 2 + 1
    assert plan.chunk_shape == (1, 1, 2, 2)
    assert (res.n_runs, res.n_chunks, res.computed, res.resumed) == (36, 12, 12, 0)
    ds = xr.open_zarr(path)
    assert ds.settling_time.dims == ("k1", "Kp", "q1", "q2")
    np.testing.assert_array_equal(ds.k1.values, GRID[0].values)
    assert ds.attrs["complete"] is True and ds.attrs["gain_axes"]["Kp"] == "controller.Kp = value * I"
    assert ds.status.dtype == np.int8
    assert json.loads(ds.attrs["controller"])["k1"] == CTRL.k1
    rng = np.random.default_rng(1)
    for i, j, a, b in [(0, 0, 0, 0), (2, 1, 2, 1)] + [tuple(rng.integers(0, n) for n in (3, 2, 3, 2)) for _ in range(2)]:
        tr = _direct(GRID[0].values[i], GRID[1].values[j], ICS.axes[0].values[a], ICS.axes[1].values[b])
        for name, f in FUNCS.items():
            assert ds[name].values[i, j, a, b] == f(tr)[0], name
        assert ds.status.values[i, j, a, b] == tr.status[0]
    for name in FUNCS:
        assert not np.isnan(ds[name].values).any()


def test_resume_after_interrupt_and_half_written_chunk(grid_store, tmp_path):
    ref_path, _ = grid_store
    path = tmp_path / "s"
    calls = []

    def stop_after_three(done, total, unit):
        calls.append(done)
        if len(calls) == 4:  # the initial call, then three stored chunks
            raise KeyboardInterrupt

    plan = ChunkPlan((3, 2, 3, 2), 4)
    with pytest.raises(SweepInterrupted, match=r"3 of 12 chunks stored .* run the same sweep again") as e:
        sweep(ARM, CTRL, GRID, ICS, METRICS, out=path, progress=stop_after_three, **KW)
    assert e.value.done == 3
    assert sorted(int(p.name) for p in (path / ".lasalle" / "done").iterdir()) == [0, 1, 2]
    partial = xr.open_zarr(path)
    stored = sum(math.prod(plan.region_shape(k)) for k in range(3))
    assert partial.attrs["complete"] is False and np.isnan(partial.settling_time.values).sum() == 36 - stored
    # a half-written chunk: chunk 3's files hold garbage, but it has no marker
    z = zarr.open_group(str(path), mode="r+")
    z["settling_time"][plan.region(3)] = -1.0
    z["status"][plan.region(3)] = 3
    res = sweep(ARM, CTRL, GRID, ICS, METRICS, out=path, **KW)
    assert (res.computed, res.resumed) == (9, 3)
    got, ref = xr.open_zarr(path), xr.open_zarr(ref_path)
    for name in [*FUNCS, "status"]:
        np.testing.assert_array_equal(got[name].values, ref[name].values, err_msg=name)
    again = sweep(ARM, CTRL, GRID, ICS, METRICS, out=path, **KW)  # complete: nothing to do
    assert (again.computed, again.resumed) == (0, 12)


def test_changed_sweep_is_refused_or_replaced(grid_store, tmp_path):
    path = tmp_path / "s"
    small = dict(KW, chunk_runs=6)
    sweep(ARM, CTRL, GRID[:1], ICS, ["final_error"], out=path, **small)
    with pytest.raises(SweepMismatchError, match=r"holds a different sweep \(gain_axes changed.*--new-store"):
        sweep(ARM, CTRL, [Axis.linear("k1", 0.5, 3.0, 4)], ICS, ["final_error"], out=path, **small)
    with pytest.raises(SweepMismatchError, match=r"\(t_eval, t_final changed") as caught:  # the setting (issue 11)
        sweep(ARM, CTRL, GRID[:1], ICS, ["final_error"], out=path, **dict(small, t_final=3.0, t_eval=None))
    assert caught.value.changed == ("t_eval", "t_final") and caught.value.path == path  # for scripts
    res = sweep(ARM, CTRL, [Axis.linear("k1", 0.5, 3.0, 4)], ICS, ["final_error"], out=path, new_store=True, **small)
    assert res.computed == res.n_chunks and xr.open_zarr(path).sizes["k1"] == 4
    # a creation that died before writing its identity is ours to redo
    (path / ".lasalle" / "identity.json").unlink()
    res = sweep(ARM, CTRL, GRID[:1], ICS, ["final_error"], out=path, **small)
    assert res.computed == res.n_chunks and (path / ".lasalle" / "identity.json").exists()
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(ParameterError, match="is not a lasalle sweep store"):
        sweep(ARM, CTRL, GRID[:1], ICS, ["final_error"], out=tmp_path / "other", **small)


def test_random_initial_conditions_are_a_run_dimension(tmp_path):
    ics = ICRandom(5, 7, {"q1": (-3.0, 3.0), "dq2": (-1.0, 1.0)}, base=np.array([0.0, 0.3, 0.0, 0.0]))
    sweep(ARM, CTRL, [Axis("k1", [1.0, 2.0])], ics, ["final_error"], out=tmp_path / "r", **dict(KW, chunk_runs=3))
    ds = xr.open_zarr(tmp_path / "r")
    assert ds.final_error.dims == ("k1", "run")
    pts = ics.points(ARM)
    rng = np.random.default_rng(7)  # the documented draw: states in the order of ranges
    np.testing.assert_array_equal(pts[:, 0], rng.uniform(-3.0, 3.0, 5))
    np.testing.assert_array_equal(pts[:, 3], rng.uniform(-1.0, 1.0, 5))
    for k, n in enumerate(ARM.state_names):
        np.testing.assert_array_equal(ds[n].values, pts[:, k])
    assert set(ds.final_error.coords) >= {"q1", "q2", "dq1", "dq2", "k1", "run"}
    tr = L.simulate(ARM, dataclasses.replace(CTRL, k1=2.0), pts[3:4], T_FINAL, solver=SOLVER, t_eval=T_EVAL)
    assert ds.final_error.values[1, 3] == M.final_error(tr)[0]


def test_certificate_once_per_gain_point(tmp_path):
    from lasalle.verify import verify

    grid = [Axis("k", [0.5, 2.0])]
    sa, bs = L.ScalarArm(), L.BacksteppingScalarArm(law=L.BacksteppingLaw.LYAPUNOV)
    seen = []
    sweep(sa, bs, grid, ICPoints([[1.0, 0.0, 0.0]]), ["final_error", "certificate"], out=tmp_path / "c",
          t_final=2.0, t_eval=np.linspace(0, 2.0, 51), progress=lambda *a: seen.append(a))
    assert seen == [(0, 2, "runs"), (2, 2, "runs"), (1, 2, "gain points"), (2, 2, "gain points")]  # one chunk
    ds = xr.open_zarr(tmp_path / "c")
    assert ds.certificate.dims == ("k",) and ds.certificate.dtype == np.int8
    assert dict(ds.certificate.attrs["codes"]) == dict(VERDICT_CODES)
    for i, k in enumerate(grid[0].values):
        want = verify(sa, dataclasses.replace(bs, k=k), region=None).verdict.value
        assert ds.certificate.values[i] == VERDICT_CODES[want]


def test_trajectories_on_request_equal_simulate(tmp_path):
    ics = ICPoints([[1.0, -0.5, 0.0, 0.0], [0.2, 0.3, 0.1, 0.0]])
    sweep(ARM, CTRL, [Axis("k1", [0.5, 2.0])], ics, ["final_error"], out=tmp_path / "t", trajectories=True,
          **dict(KW, chunk_runs=1))
    ds = xr.open_zarr(tmp_path / "t")
    assert ds.x.dims == ("k1", "run", "time", "state") and ds.u.dims == ("k1", "run", "time", "input")
    assert ds.state.values.tolist() == list(ARM.state_names) and ds.input.values.tolist() == ["u1", "u2"]
    np.testing.assert_array_equal(ds.time.values, T_EVAL)
    tr = L.simulate(ARM, dataclasses.replace(CTRL, k1=2.0), ics.x0[1:], T_FINAL, solver=SOLVER, t_eval=T_EVAL)
    np.testing.assert_array_equal(ds.x.values[1, 1], tr.x[0])
    np.testing.assert_array_equal(ds.u.values[1, 1], tr.u[0])
    np.testing.assert_array_equal(ds.V.values[1, 1], tr.V[0])
    assert ds.attrs["trajectories"] is True


def test_heatmap_and_basin_show_the_store_values(grid_store):
    from lasalle.plots.sweep import Reduce, plot_basin, plot_heatmap

    ds = xr.open_zarr(grid_store[0])
    st = ds.settling_time.values  # (k1, Kp, q1, q2)
    fig = plot_heatmap(ds, "peak_u", "k1", "Kp", reduce=Reduce.MAX)
    shown = np.asarray(fig.axes[0].collections[0].get_array()).reshape(2, 3)  # rows Kp, columns k1
    np.testing.assert_array_equal(shown, ds.peak_u.values.max(axis=(2, 3)).T)
    assert fig.axes[0].get_yscale() == "log" and fig.axes[0].get_xscale() == "linear"
    fig = plot_basin(ds, "q1", "q2", at={"k1": 3.0, "Kp": 2.0})
    mesh = fig.axes[0].collections[0].get_array()
    want = st[2, 0].T  # k1 = 3 is index 2, Kp = 2 index 0; rows q2, columns q1
    settled = np.isfinite(want) & (ds.status.values[2, 0].T == 0)
    np.testing.assert_array_equal(np.ma.getmaskarray(mesh).reshape(want.shape), ~settled)
    np.testing.assert_array_equal(np.ma.getdata(mesh).reshape(want.shape)[settled], want[settled])
    with pytest.raises(ParameterError, match="certificate|no variable 'certificate'"):
        plot_heatmap(ds, "certificate", "k1", "Kp")
    with pytest.raises(ParameterError, match="settling_time has no axis 'dq1'; its axes are k1, Kp, q1, q2"):
        plot_heatmap(ds, "settling_time", "k1", "dq1")


def test_lasalle_sweep_is_the_sweep_function():
    # the spelling: lasalle.sweep(plant, controller, grid, initial_conditions, metrics, ...)
    import lasalle as L
    from lasalle.sweep import core

    assert L.sweep is core.sweep and callable(L.sweep)
