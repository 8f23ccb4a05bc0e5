"""The scalar C Dormand-Prince baseline of the benchmarks (``benchmarks/c_baseline.py``).

Oracles:

* lasalle's scalar kernel, ``lasalle.simulate`` with ``Dopri5(rtol=1e-6, atol=1e-9)`` (and
  ``lanes=False`` where ``simulate`` has a lane path): the C program runs the same algorithm on the
  same closed loop, every expression in the same order, compiled without fused multiply-adds
  (``-ffp-contract=off``; Numba compiles the kernel without fast-math flags) and calling the
  same libm, except that lasalle computes the step-size factor ``err ** (-1/5)`` as
  ``exp(log(err) / -5)`` with :mod:`lasalle.vmath` (within 8 ulps of C's ``pow``).  So the
  accepted and rejected step counts must be equal; the final states agree to 1e-12 of
  ``max(1, |x|)`` on runs that do not amplify rounding, and otherwise to 100 times the change
  that a 1-ulp change of ``x0`` makes (measured per run), far below the 1e-6 that one accepted
  or rejected step taken differently produces.
* scipy's RK45 on a right-hand side written here in Python: an independent implementation of
  the same method and controller.  Its dot-product rounding differs, and it takes the last
  step to ``t_final`` even when it is shorter than 1e-9 of the step proposed (lasalle stretches
  the step before it), so its accepted count may exceed the C count by one; the final states
  then agree to the integration tolerance, not to the last bit.
"""

from __future__ import annotations

import importlib.util
import inspect
import math
import os
import shlex
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
T_FINAL, RTOL, ATOL = 10.0, 1e-6, 1e-9


def _load_baseline():
    spec = importlib.util.spec_from_file_location("c_baseline", ROOT / "benchmarks" / "c_baseline.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("c_baseline", module)
    spec.loader.exec_module(module)
    return module


cb = _load_baseline()
_CC = shlex.split(os.environ.get("CC") or "cc")[0]
pytestmark = pytest.mark.skipif(shutil.which(_CC) is None, reason=f"no C compiler ({_CC!r}) on PATH")


@pytest.fixture(scope="module")
def baseline():
    with cb.build() as b:
        yield b


def initial_states(n: int, seed: int) -> np.ndarray:
    """Joint angles uniform in [-pi, pi]^2, rates uniform in [-2, 2] rad/s."""
    rng = np.random.default_rng(seed)
    x0 = np.empty((n, 4))
    x0[:, :2] = rng.uniform(-np.pi, np.pi, (n, 2))
    x0[:, 2:] = rng.uniform(-2.0, 2.0, (n, 2))
    return x0


#: Two runs beside the random ones: at rest at q_ref (an equilibrium: the state stays put), and
#: one that leaves |x| <= 1e6 within a few steps (DIVERGED, at the same step in both).
SPECIAL = np.array([[0.4, 0.0, 0.0, 0.0], [0.0, 999999.0, 0.0, 1e5]])


def test_same_steps_and_states_as_lasalle(baseline):
    import lasalle as L

    x0 = np.concatenate([initial_states(20, seed=12), SPECIAL])
    c = baseline.run(x0, rtol=RTOL, atol=ATOL, t_final=T_FINAL, threads=2)
    scalar = {"lanes": False} if "lanes" in inspect.signature(L.simulate).parameters else {}
    tr = L.simulate(L.TwoLinkArm(), L.PassivityArm(), x0, T_FINAL, solver=L.Dopri5(rtol=RTOL, atol=ATOL), **scalar)
    np.testing.assert_array_equal(c.status, np.asarray(tr.status, dtype=np.int64))
    assert np.all(c.status[:-1] == cb.OK) and c.status[-1] == cb.DIVERGED
    np.testing.assert_array_equal(c.n_steps, tr.n_steps)
    np.testing.assert_array_equal(c.n_rejected, tr.n_rejected)
    ok = c.status == cb.OK
    ref = tr.x[ok, -1]
    # The runs' own sensitivity to rounding: the final states of each run started one ulp away
    # (x0 (1 +- 2^-52)), on lasalle's scalar path.  Two of these runs amplify a 1-ulp
    # perturbation to 1e-10 and 7e-8 in 10 s (measured); the step-size factor, C's pow against
    # lasalle's exp/log (within 8 ulps, tests/test_vmath.py), is such a perturbation at every step.
    x_ok = x0[ok]
    nudged = np.concatenate([x_ok * (1 + 2.0 ** -52), x_ok * (1 - 2.0 ** -52)])
    tn = L.simulate(L.TwoLinkArm(), L.PassivityArm(), nudged, T_FINAL, solver=L.Dopri5(rtol=RTOL, atol=ATOL), **scalar)
    m = int(ok.sum())
    sensitivity = np.maximum(np.abs(tn.x[:m, -1] - ref), np.abs(tn.x[m:, -1] - ref)).max(axis=1, keepdims=True)
    scale = 1e-12 * max(1.0, float(np.abs(ref).max()))
    assert np.all(np.abs(c.x[ok] - ref) <= scale + 100.0 * sensitivity), np.abs(c.x[ok] - ref).max(axis=1)
    # Most runs are not sensitive, and there the two agree to rounding.
    calm = sensitivity[:, 0] < 1e-13
    assert calm.sum() >= m // 2
    np.testing.assert_allclose(c.x[ok][calm], ref[calm], rtol=0, atol=scale)


M1, M2, L1, L2, G = 2.5, 1.5, 0.4, 0.4, 9.81
KP, K1, QR = 10.0, 1.0, (0.4, 0.0)


def closed_loop(t, x):
    """The two-link arm under ``u = g(q) - Kp (q - q_ref) - k1 tanh(dq)``, from the model
    equations (point masses at the link ends, D = 0), not from lasalle's formulas."""
    q1, q2, dq1, dq2 = x
    g2 = M2 * G * L2 * math.cos(q1 + q2)
    g1 = (M1 + M2) * G * L1 * math.cos(q1) + g2
    u1 = g1 - KP * (q1 - QR[0]) - K1 * math.tanh(dq1)
    u2 = g2 - KP * (q2 - QR[1]) - K1 * math.tanh(dq2)
    c2, h = math.cos(q2), M2 * L1 * L2 * math.sin(q2)
    m22 = M2 * L2 * L2
    m12 = m22 + M2 * L1 * L2 * c2
    m11 = (M1 + M2) * L1 * L1 + m22 + 2 * M2 * L1 * L2 * c2
    r1 = u1 + h * dq2 * dq1 + h * (dq1 + dq2) * dq2 - g1
    r2 = u2 - h * dq1 * dq1 - g2
    det = m11 * m22 - m12 * m12
    return [dq1, dq2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det]


def test_agrees_with_scipy_rk45(baseline):
    from scipy.integrate import solve_ivp

    x0 = initial_states(5, seed=7)
    c = baseline.run(x0, rtol=RTOL, atol=ATOL, t_final=T_FINAL, threads=1)
    for i, xi in enumerate(x0):
        sol = solve_ivp(closed_loop, (0.0, T_FINAL), xi, method="RK45", rtol=RTOL, atol=ATOL)
        accepted = len(sol.t) - 1
        attempts, extra = divmod(sol.nfev - 2, 6)  # 2 evaluations to start, 6 per attempt (FSAL)
        assert extra == 0
        assert 0 <= accepted - c.n_steps[i] <= 1, (i, accepted, c.n_steps[i])
        assert attempts - accepted == c.n_rejected[i], (i, attempts - accepted, c.n_rejected[i])
        # Same method, tolerances and (but for the last step) steps: the two differ by much less
        # than either's global error, which rtol 1e-6 keeps below about 1e-5 here.
        np.testing.assert_allclose(c.x[i], sol.y[:, -1], rtol=0, atol=1e-5)


def test_thread_count_does_not_change_results(baseline):
    x0 = initial_states(8, seed=3)
    one = baseline.run(x0, rtol=RTOL, atol=ATOL, t_final=T_FINAL, threads=1)
    two = baseline.run(x0, rtol=RTOL, atol=ATOL, t_final=T_FINAL, threads=2)
    np.testing.assert_array_equal(one.x, two.x)
    np.testing.assert_array_equal(one.n_steps, two.n_steps)
    assert one.seconds > 0 and two.seconds > 0


def test_statuses(baseline):
    c = baseline.run(SPECIAL, rtol=RTOL, atol=ATOL, t_final=T_FINAL)
    np.testing.assert_array_equal(c.status, [cb.OK, cb.DIVERGED])
    np.testing.assert_array_equal(c.x[0], SPECIAL[0])  # f = 0 at the equilibrium: exactly at rest
    assert np.all(np.abs(c.x[1]) <= 1e6)  # the last accepted state, inside the bound


def test_bad_arguments_are_named(baseline):
    with pytest.raises(ValueError, match=r"x0 must have shape \(B, 4\)"):
        baseline.run(np.zeros((3, 2)), rtol=RTOL, atol=ATOL, t_final=T_FINAL)
    with pytest.raises(ValueError, match="rtol must be a finite number > 0"):
        baseline.run(np.zeros((1, 4)), rtol=0.0, atol=ATOL, t_final=T_FINAL)
    with pytest.raises(ValueError, match="threads must be an integer >= 1"):
        baseline.run(np.zeros((1, 4)), rtol=RTOL, atol=ATOL, t_final=T_FINAL, threads=0)


def test_missing_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-lasalle")
    with pytest.raises(cb.CompilerError, match="needs a C compiler with OpenMP: 'no-such-compiler-lasalle'"):
        cb.compiler()
