"""The compiled metrics against their NumPy definitions, on runs that exercise every path.

Oracle: the vectorised NumPy expressions below, written from the definitions in
docs/metrics.md (they were lasalle.metrics' implementation before the single-pass compiled
kernels replaced it).  The runs cover settled and unsettled runs, runs that diverged under a
coarse Euler step (NaN rows after t_end), per-run set points (a gain sweep), sampled control
(staircase inputs), runs that start on their set point, and all three systems.
"""

from __future__ import annotations

import numpy as np
import pytest

import lasalle as L
from lasalle import metrics as M


def _mask(tr):
    ok = np.all(np.isfinite(tr.x), axis=-1) & np.all(np.isfinite(tr.u), axis=-1)
    return np.logical_and.accumulate(ok, axis=1)


def _offsets(tr):
    c = tr.controllers or (tr.controller,) * tr.n_runs
    if isinstance(tr.controller, L.PassivityAttitude):
        return tr.x[..., :3]
    k = 2 if isinstance(tr.controller, L.PassivityArm) else 1
    refs = np.array([np.reshape(ci.q_ref, (k,)) for ci in c])
    return tr.x[..., :k] - refs[:, None, :]


def settling(tr, fraction=0.02):
    e = np.linalg.norm(_offsets(tr), axis=-1)
    mask = _mask(tr)
    n = mask.sum(1)
    ref = np.where(e[:, 0] > 0, e[:, 0], np.max(np.where(mask, e, 0.0), axis=1))
    level = fraction * ref
    above = mask & (e > level[:, None])
    k = np.where(above.any(1), e.shape[1] - 1 - np.argmax(above[:, ::-1], axis=1), -1)
    out = np.zeros(tr.n_runs)
    for b in np.flatnonzero((k >= 0) & (k < n - 1)):
        s = (e[b, k[b]] - level[b]) / (e[b, k[b]] - e[b, k[b] + 1])
        out[b] = tr.t[k[b]] + s * (tr.t[k[b] + 1] - tr.t[k[b]]) - tr.t[0]
    out[(k >= 0) & (k == n - 1)] = np.inf
    out[tr.status != L.Status.OK] = np.inf
    return out


def overshoot_components(tr):
    d = _offsets(tr)
    mask = _mask(tr)
    d0 = d[:, 0, :]
    used = np.abs(d0) > M.OVERSHOOT_SKIP * np.max(np.abs(d0), axis=1, keepdims=True)
    past = np.where(mask[..., None], -np.sign(d0)[:, None, :] * d, -np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(used, np.maximum(past.max(1), 0.0) / np.where(used, np.abs(d0), 1.0), 0.0)


def peak(tr):
    return np.max(np.linalg.norm(np.where(_mask(tr)[..., None], tr.u, 0.0), axis=-1), axis=1)


def energy(tr):
    mask = _mask(tr)
    u2 = np.sum(np.where(mask[..., None], tr.u, 0.0) ** 2, axis=-1)
    pair = mask[:, 1:] & mask[:, :-1]
    return np.sum(np.where(pair, 0.5 * (u2[:, 1:] + u2[:, :-1]) * np.diff(tr.t), 0.0), axis=1)


def chattering(tr):
    mask = _mask(tr)
    u = np.where(mask[..., None], tr.u, np.nan)
    d = np.diff(u, axis=1)
    m3 = mask[..., None]
    span = np.max(np.where(m3, u, -np.inf), axis=1) - np.min(np.where(m3, u, np.inf), axis=1)
    with np.errstate(invalid="ignore"):
        big = np.isfinite(d) & (np.abs(d) > M.CHATTER_FLOOR * span[:, None, :])
    s = np.where(big, np.sign(d), 0.0)
    k = np.arange(s.shape[1])[None, :, None]
    last = np.maximum.accumulate(np.where(big, k, -1), axis=1)
    prev = np.take_along_axis(s, np.maximum(last[:, :-1, :], 0), axis=1) * (last[:, :-1, :] >= 0)
    count = np.sum((s[:, 1:, :] * prev) < 0.0, axis=1)
    n = np.maximum(mask.sum(axis=1) - 2, 0)
    return np.max(np.where(n[:, None] > 0, count / np.maximum(n, 1)[:, None], 0.0), axis=1)


def _runs():
    rng = np.random.default_rng(7)
    x0 = np.zeros((60, 4))
    x0[:, :2] = rng.uniform(-3, 3, (60, 2))
    x0[:, 2:] = rng.normal(0, 1, (60, 2))
    x0[:4, :2] = (0.4, 0.0)  # on the set point, pushed off by a rate
    arm = L.TwoLinkArm()
    yield "two-link", L.simulate(arm, L.PassivityArm(), x0, 10.0)
    yield "two-link euler, diverging", L.simulate(arm, L.PassivityArm(k1=2.0), x0, 10.0, solver=L.Euler(dt=0.09))
    refs = [L.PassivityArm(q_ref=tuple(rng.uniform(-1, 1, 2))) for _ in range(60)]
    yield "two-link per-run set points", L.simulate(arm, refs, x0, 5.0)
    yield "two-link sampled", L.simulate(arm, L.PassivityArm(), x0, 10.0, sample_period=0.05)
    x1 = np.column_stack([rng.uniform(-1, 2, 40), rng.normal(0, 1, 40), rng.normal(0, 1, 40)])
    for law in L.BacksteppingLaw:
        yield f"scalar arm {law.value}", L.simulate(L.ScalarArm(), L.BacksteppingScalarArm(law=law), x1, 20.0)
    x2 = np.column_stack([rng.uniform(-0.5, 0.5, (40, 3)), rng.normal(0, 0.1, (40, 3))])
    yield "rigid body", L.simulate(L.RigidBody(), L.PassivityAttitude(), x2, 30.0)


RUNS = dict(_runs())


@pytest.mark.parametrize("case", list(RUNS))
def test_compiled_metrics_equal_their_numpy_definitions(case):
    tr = RUNS[case]
    pairs = [
        (M.settling_time(tr), settling(tr)),
        (M.overshoot_components(tr), overshoot_components(tr)),
        (M.peak_input(tr), peak(tr)),
        (M.input_energy(tr), energy(tr)),
        (M.chattering_index(tr), chattering(tr)),
        (M.error_signal(tr), np.linalg.norm(_offsets(tr), axis=-1)),
    ]
    for got, want in pairs:
        # the same sums in another order: equal to a few ulps of the values
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    if "diverging" in case:
        assert np.sum(tr.status == L.Status.DIVERGED) > 10  # the stopped-run paths are exercised


@pytest.mark.parametrize("case", ["two-link euler, diverging", "two-link per-run set points", "rigid body"])
def test_evaluate_equals_each_metric_function(case):
    tr = RUNS[case]
    grid = np.linspace(tr.t[0], tr.t[-1], 301)
    got = M.evaluate(tr, M.NAMES, fraction=0.05, grid=grid)
    want = {
        "settling_time": M.settling_time(tr, fraction=0.05), "overshoot": M.overshoot(tr),
        "peak_input": M.peak_input(tr), "input_energy": M.input_energy(tr), "final_error": M.final_error(tr),
        "chattering_index": M.chattering_index(tr, grid=grid),
    }
    assert list(got) == list(M.NAMES)
    for k in M.NAMES:
        np.testing.assert_array_equal(got[k], want[k])  # the same kernels on the same arrays
    with pytest.raises(L.ParameterError, match="unknown metrics \\['peak_u'\\]"):
        M.evaluate(tr, ["peak_u"])
