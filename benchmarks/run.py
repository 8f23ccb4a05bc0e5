"""Speed and accuracy of the batched simulator against baselines measured in the same run.

Run with ``make bench`` (or ``python benchmarks/run.py [--runs N]``).  Prints runs per second
of 10-s two-link closed-loop runs at rtol 1e-6 (atol 1e-9, outputs every 1 s) for

* lasalle.simulate (compiled, batched, all cores),
* a per-trajectory ``scipy.integrate.solve_ivp`` (RK45) loop with a hand-written NumPy-free
  right-hand side (the fastest plain-Python baseline),
* python-control's ``input_output_response`` on an ``nlsys`` (if ``control`` is installed),

* the previous release's kernel (lasalle 0.1, before systems became declarations: its
  hand-written glue), imported beside this one from git history (``benchmarks/previous.py``),
  interleaved with the current kernel in rounds: the ratio must stay >= 0.97 (issue 10),

their ratios, the agreement of the final states, and the time to a first result in a fresh
process (one run on the scalar path, 64 on the lane path): for a new system with the
system-independent kernels cached, for the machine's first system (kernels compiled too), and
warm.  Targets (issues 2, 10, 12): >= 12 000 runs/s, >= 200x the solve_ivp loop, first result
< 3 s warm and < 10 s for a new system.

The lane-parallel kernel (issue 12), all interleaved in rounds, best of each:

* two-link, final states only (``t_eval = [t_final]``, as the C program writes them): the lane
  path (``simulate(..., lanes=True)``), the scalar path (``lanes=False``), the previous
  release's kernel and a scalar C Dormand-Prince with scipy RK45's norm and step control
  (``benchmarks/c_baseline.py``: ``cc -O3 -march=native -fopenmp``, 2 threads; with and without
  ``-ffp-contract``); ratios against each, their final states compared.  Targets: >= 4x C and
  >= 4x the previous kernel (stretch 8x C);
* the rigid body in MRP with shadow switches and the scalar arm: lane vs scalar path vs the
  previous release, and the two-link on simulate's default 1001-point output grid;
* one run (the page's and the report's single runs): latency of the default path against the
  previous release (which ran a single run in the calling thread, deaf to Ctrl-C; this release
  runs it on one worker thread).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import lasalle as L

T_FINAL = 10.0
RTOL, ATOL = 1e-6, 1e-9
T_EVAL = np.linspace(0.0, T_FINAL, 11)


def initial_states(n: int, seed: int = 0) -> np.ndarray:
    """Joint angles uniform in [-pi, pi]^2, at rest."""
    rng = np.random.default_rng(seed)
    x0 = np.zeros((n, 4))
    x0[:, :2] = rng.uniform(-np.pi, np.pi, (n, 2))
    return x0


def python_rhs(arm: L.TwoLinkArm, ctrl: L.PassivityArm):
    """The closed loop written by hand in plain Python floats (what a user would write)."""
    m1, m2, l1, l2, g = arm.m1, arm.m2, arm.l1, arm.l2, arm.g
    D = arm.D
    Kp = ctrl.Kp
    k1 = ctrl.k1
    qr1, qr2 = ctrl.q_ref

    def f(t, x):
        q1, q2, dq1, dq2 = x
        c2, s2 = math.cos(q2), math.sin(q2)
        m22 = m2 * l2 * l2
        m12 = m22 + m2 * l1 * l2 * c2
        m11 = (m1 + m2) * l1 * l1 + m22 + 2 * m2 * l1 * l2 * c2
        h = m2 * l1 * l2 * s2
        g2 = m2 * g * l2 * math.cos(q1 + q2)
        g1 = (m1 + m2) * g * l1 * math.cos(q1) + g2
        e1, e2 = q1 - qr1, q2 - qr2
        u1 = g1 - Kp[0, 0] * e1 - Kp[0, 1] * e2 - k1 * math.tanh(dq1)
        u2 = g2 - Kp[1, 0] * e1 - Kp[1, 1] * e2 - k1 * math.tanh(dq2)
        r1 = u1 + h * dq2 * dq1 + h * (dq1 + dq2) * dq2 - D[0, 0] * dq1 - D[0, 1] * dq2 - g1
        r2 = u2 - h * dq1 * dq1 - D[1, 0] * dq1 - D[1, 1] * dq2 - g2
        det = m11 * m22 - m12 * m12
        return [dq1, dq2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det]

    return f


def bench_lasalle(x0: np.ndarray) -> tuple[float, np.ndarray]:
    arm, ctrl = L.TwoLinkArm(), L.PassivityArm()
    L.simulate(arm, ctrl, x0[:8], T_FINAL, t_eval=T_EVAL)  # compile / load the cache
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        tr = L.simulate(arm, ctrl, x0, T_FINAL, solver=L.Dopri5(rtol=RTOL, atol=ATOL), t_eval=T_EVAL)
        best = min(best, time.perf_counter() - t0)
    assert np.all(tr.ok), "benchmark runs must all succeed"
    return len(x0) / best, tr.x[:, -1]


def bench_solve_ivp(x0: np.ndarray) -> tuple[float, np.ndarray]:
    from scipy.integrate import solve_ivp

    f = python_rhs(L.TwoLinkArm(), L.PassivityArm())
    t0 = time.perf_counter()
    finals = [solve_ivp(f, (0, T_FINAL), xi, rtol=RTOL, atol=ATOL, t_eval=T_EVAL).y[:, -1] for xi in x0]
    return len(x0) / (time.perf_counter() - t0), np.array(finals)


def bench_python_control(x0: np.ndarray) -> float | None:
    try:
        import control as ct
    except ImportError:
        return None
    f = python_rhs(L.TwoLinkArm(), L.PassivityArm())
    sys_ = ct.nlsys(lambda t, x, u, params: f(t, x), None, inputs=0, states=4, outputs=4)
    t0 = time.perf_counter()
    for xi in x0:
        ct.input_output_response(sys_, T_EVAL, 0, X0=xi, solve_ivp_kwargs=dict(rtol=RTOL, atol=ATOL))
    return len(x0) / (time.perf_counter() - t0)


_FIRST_RESULT = (
    "import sys, time; t0 = time.perf_counter(); import numpy as np; import lasalle as L; "
    "P, C, x = {'two-link': (L.TwoLinkArm, L.PassivityArm, [1.0, 2.0, 0.0, 0.0]), "
    "'scalar-arm': (L.ScalarArm, L.BacksteppingScalarArm, [1.0, 0.0, 0.0])}[sys.argv[1]]; "
    "L.simulate(P(), C(), np.tile([x], (int(sys.argv[2]), 1)), 10.0); "
    "print(time.perf_counter() - t0)"
)


def against_previous(x0: np.ndarray, rounds: int = 5) -> tuple[float, float, float] | None:
    """Runs/s of the current kernel and of the previous release's, interleaved in ``rounds``
    (best of each), and the largest difference of their final states; None without git history."""
    sys.path.insert(0, os.path.dirname(__file__))
    import previous

    try:
        P = previous.load()
    except RuntimeError as e:
        print(f"previous-release kernel: skipped ({e})")
        return None
    pairs = ((L, L.TwoLinkArm(), L.PassivityArm()), (P, P.TwoLinkArm(), P.PassivityArm()))
    for lib, arm, ctrl in pairs:  # compile both before timing
        lib.simulate(arm, ctrl, x0[:8], T_FINAL, t_eval=T_EVAL)
    best = [math.inf, math.inf]
    finals = [None, None]
    for _ in range(rounds):
        for k, (lib, arm, ctrl) in enumerate(pairs):
            t0 = time.perf_counter()
            tr = lib.simulate(arm, ctrl, x0, T_FINAL, solver=lib.Dopri5(rtol=RTOL, atol=ATOL), t_eval=T_EVAL)
            best[k] = min(best[k], time.perf_counter() - t0)
            finals[k] = tr.x[:, -1]
    return len(x0) / best[0], len(x0) / best[1], float(np.abs(finals[0] - finals[1]).max())


def first_result_times(runs: int) -> tuple[float, float, float]:
    """Seconds to a first result of ``runs`` runs (1: the scalar path; 64: the lane path) in a
    fresh process, all in one new cache: the scalar arm on an empty cache (the machine's first
    system: the system-independent kernels are compiled too), then the two-link arm (a new
    system, the kernels cached), then the two-link arm again (warm)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, LASALLE_CACHE_DIR=cache)
        times = []
        for system in ("scalar-arm", "two-link", "two-link"):
            out = subprocess.run([sys.executable, "-c", _FIRST_RESULT, system, str(runs)], env=env,
                                 capture_output=True, text=True, check=True)
            times.append(float(out.stdout.strip().splitlines()[-1]))
    return times[0], times[1], times[2]


def _best_of(variants: dict, rounds: int) -> tuple[dict[str, float], dict]:
    """Seconds of each variant (best of ``rounds``, interleaved) and each one's last result."""
    best = {k: math.inf for k in variants}
    last = {}
    for _ in range(rounds):
        for k, fn in variants.items():
            t0 = time.perf_counter()
            out = fn()
            dt = getattr(out, "seconds", None) or (time.perf_counter() - t0)
            best[k] = min(best[k], dt)
            last[k] = out
    return best, last


def lanes_two_link(x0: np.ndarray, rounds: int = 5) -> None:
    """Issue 12's workload: 10-s two-link runs, final states only, against the baselines."""
    sys.path.insert(0, os.path.dirname(__file__))
    import c_baseline
    import previous

    arm, ctrl = L.TwoLinkArm(), L.PassivityArm()
    solver = L.Dopri5(rtol=RTOL, atol=ATOL)
    te = np.array([T_FINAL])
    variants = {
        "lasalle lane path": lambda: L.simulate(arm, ctrl, x0, T_FINAL, solver=solver, t_eval=te, lanes=True),
        "lasalle scalar path": lambda: L.simulate(arm, ctrl, x0, T_FINAL, solver=solver, t_eval=te, lanes=False),
    }
    try:
        P = previous.load()
        pa, pc = P.TwoLinkArm(), P.PassivityArm()
        variants["previous release"] = lambda: P.simulate(pa, pc, x0, T_FINAL, solver=P.Dopri5(rtol=RTOL, atol=ATOL),
                                                          t_eval=te)
    except RuntimeError as e:
        print(f"previous-release kernel: skipped ({e})")
    for fn in variants.values():  # compile (or load) every variant before timing
        fn()
    try:
        with contextlib.ExitStack() as stack:
            for label, contract in (("scalar C -O3", False), ("scalar C -O3 FMA", True)):
                c = stack.enter_context(c_baseline.build(contract=contract))
                variants[label] = (lambda c=c: c.run(x0, rtol=RTOL, atol=ATOL, t_final=T_FINAL, threads=2))
            best, last = _best_of(variants, rounds)
    except c_baseline.CompilerError as e:
        print(f"C baseline: skipped ({e})")
        best, last = _best_of(variants, rounds)
    from lasalle import vmath

    W = vmath.lanes()
    print(f"two-link, {len(x0)} runs, final states only, interleaved rounds (best of {rounds}); lanes W = {W}:")
    lane = best["lasalle lane path"]
    for k, v in best.items():
        ratio = "" if k == "lasalle lane path" else f"   lane path / this = {v / lane:5.2f}x"
        print(f"  {k:22s} {len(x0) / v:9.0f} runs/s{ratio}")
    ref = last["lasalle lane path"]
    for k in ("lasalle scalar path", "previous release", "scalar C -O3"):
        if k in last:
            o = last[k]
            x = o.x[:, -1] if o.x.ndim == 3 else o.x
            steps = o.n_steps
            print(f"  vs {k:20s}: max |final state difference| {np.abs(ref.x[:, -1] - x).max():.1e}, "
                  f"same accepted steps in {np.mean(ref.n_steps == steps):.1%} of runs")
    if "scalar C -O3" in best:
        print(f"  targets: lane path >= 4x C: {best['scalar C -O3'] / lane:.2f}x; >= 4x the previous kernel: "
              + (f"{best['previous release'] / lane:.2f}x" if "previous release" in best else "n/a"))


def lanes_other_systems(runs: int, rounds: int = 3) -> None:
    """The rigid body (MRP, shadow switches), the scalar arm, and the two-link with dense output."""
    sys.path.insert(0, os.path.dirname(__file__))
    import previous

    try:
        P = previous.load()
    except RuntimeError:
        P = None
    rng = np.random.default_rng(1)
    cases = []
    axis = rng.normal(size=(runs, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(0.0, np.pi, (runs, 1))
    x_rb = np.hstack([np.tan(angle / 4) * axis, rng.uniform(-1.0, 1.0, (runs, 3))])
    cases.append(("rigid body, MRP, shadow switches, 20 s, 201 points", lambda lib: (lib.RigidBody(kinematics=lib.MRP()),
                 lib.PassivityAttitude()), x_rb, 20.0, np.linspace(0.0, 20.0, 201)))
    x_sa = np.column_stack([rng.uniform(-2.0, 2.0, runs), rng.uniform(-1.0, 1.0, runs), rng.uniform(-3.0, 3.0, runs)])
    cases.append(("scalar arm, report law, 10 s, 201 points", lambda lib: (lib.ScalarArm(), lib.BacksteppingScalarArm()),
                  x_sa, 10.0, np.linspace(0.0, 10.0, 201)))
    cases.append(("two-link, 10 s, default 1001 points", lambda lib: (lib.TwoLinkArm(), lib.PassivityArm()),
                  initial_states(runs), T_FINAL, None))
    for title, make, x0, tf, te in cases:
        plant, ctrl = make(L)
        variants = {
            "lane path": functools.partial(L.simulate, plant, ctrl, x0, tf, t_eval=te, lanes=True),
            "scalar path": functools.partial(L.simulate, plant, ctrl, x0, tf, t_eval=te, lanes=False),
        }
        if P is not None:
            variants["previous release"] = functools.partial(P.simulate, *make(P), x0, tf, t_eval=te)
        for fn in variants.values():
            fn()
        best, last = _best_of(variants, rounds)
        lane = best["lane path"]
        parts = [f"{k} {runs / v:.0f} runs/s" + ("" if k == "lane path" else f" ({v / lane:.2f}x)")
                 for k, v in best.items()]
        dx = np.nanmax(np.abs(last["lane path"].x - last["scalar path"].x))
        print(f"{title}: " + ", ".join(parts) + f"; lane vs scalar path max |dx| {dx:.1e}, statuses equal: "
              f"{bool(np.all(last['lane path'].status == last['scalar path'].status))}")


def single_run_latency(rounds: int = 30) -> None:
    """One two-link run of 10 s on the default grid: this release's default path vs the previous."""
    sys.path.insert(0, os.path.dirname(__file__))
    import previous

    x0 = [[1.0, 2.0, 0.0, 0.0]]
    variants = {"this release": lambda: L.simulate(L.TwoLinkArm(), L.PassivityArm(), x0, T_FINAL)}
    try:
        P = previous.load()
        variants["previous release"] = lambda: P.simulate(P.TwoLinkArm(), P.PassivityArm(), x0, T_FINAL)
    except RuntimeError:
        pass
    for fn in variants.values():
        fn()
    times = {k: [] for k in variants}
    for _ in range(rounds):
        for k, fn in variants.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) for k, v in times.items()}
    print("one run (batch of 1, default path), median of " + str(rounds) + ": "
          + ", ".join(f"{k} {v * 1e3:.2f} ms" for k, v in med.items())
          + (f"; ratio {med['this release'] / med['previous release']:.2f} (target <= 1)" if len(med) == 2 else ""))


def machine_reference() -> float:
    """Nanoseconds per iteration of a compiled libm ``cos`` loop: this machine's speed right now.

    The development machines' speed varies with the host's load; quote it beside absolute
    rates (the ratios against the baselines are measured in the same run and need no such note).
    """
    from numba import njit

    @njit(cache=False)
    def loop(n):
        acc = 0.0
        for i in range(n):
            acc += np.cos(0.3 + 1e-9 * i)
        return acc

    loop(10)
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        loop(10_000_000)
        best = min(best, time.perf_counter() - t0)
    return best / 10_000_000 * 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10_000, help="runs in the lasalle batch")
    ap.add_argument("--baseline-runs", type=int, default=40, help="runs timed for the solve_ivp loop")
    args = ap.parse_args()

    x0 = initial_states(args.runs)
    print(f"two-link arm, {T_FINAL:g} s per run, Dopri5 rtol {RTOL:g} atol {ATOL:g}, {os.cpu_count()} cores")
    print(f"machine reference: a compiled cos loop takes {machine_reference():.2f} ns per iteration "
          "(4.5 ns when this 2-core machine was at its fastest)")
    for runs, path in ((1, "scalar path, 1 run"), (64, "lane path, 64 runs")):
        first, new, warm = first_result_times(runs)
        print(f"first result in a fresh process ({path}): a new system {new:.1f} s (target < 10; the kernels "
              f"cached), the machine's first system {first:.1f} s (kernels compiled too), warm {warm:.2f} s "
              "(target < 3)")
    rate, finals = bench_lasalle(x0)
    nb = min(args.baseline_runs, args.runs)
    rate_ivp, finals_ivp = bench_solve_ivp(x0[:nb])
    err = np.abs(finals[:nb] - finals_ivp).max()
    print(f"lasalle.simulate        {rate:10.0f} runs/s   (target >= 12000)")
    print(f"solve_ivp loop (RK45)   {rate_ivp:10.1f} runs/s   ratio {rate / rate_ivp:7.0f}x (target >= 200x)")
    print(f"  max |final state difference| over {nb} runs: {err:.2e} (same method and tolerances)")
    prev = against_previous(x0)
    if prev is not None:
        now, before, diff = prev
        print(f"current vs previous kernel (interleaved, best of 5): {now:.0f} vs {before:.0f} runs/s, ratio "
              f"{now / before:.3f} (target >= 0.97); max |final state difference| {diff:.2e}")
    rate_ct = bench_python_control(x0[: max(1, nb // 4)])
    if rate_ct is None:
        print("python-control          not installed (pip install control) - skipped")
    else:
        print(f"python-control          {rate_ct:10.1f} runs/s   ratio {rate / rate_ct:7.0f}x")
    print()
    print("--- the lane-parallel kernel (issue 12) ---")
    lanes_two_link(x0)
    lanes_other_systems(max(64, args.runs // 5))
    single_run_latency()


if __name__ == "__main__":
    main()
