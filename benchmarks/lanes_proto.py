"""The lane-parallel kernel against the scalar kernel, side by side in one process (issue 12).

Two-link arm under the passivity law, 10 000 runs of 10 s from q0 uniform in [-pi, pi]^2 at
rest, Dopri5 rtol 1e-6 / atol 1e-9, outputs every 1 s, 2 threads over chunks of the batch as
``simulate._in_threads`` makes them; interleaved rounds, best round of each reported.

Variants (the glue is written here, with the signatures of the generated glue):

* ``scalar  libm``: ``_kernel._run_range`` with ``np.cos/np.sin/np.tanh`` (today's kernel);
* ``scalar  poly``: the same with the vectorisable maths (isolates what the lanes add);
* ``lanes   poly``: ``_lanes._run_lanes`` at W lanes with the vectorisable maths;
* ``lanes   libm``: ``_lanes._run_lanes`` with libm (no vectorisation: libm calls).

"poly" is :mod:`lasalle.vmath`.  Per lane-attempt: thread-seconds over the steps tried
(accepted + rejected), summed over runs.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

# A fresh Numba cache: a cache index keyed by the glue's dispatcher types (closures here) cannot
# be rebuilt by a later process.
os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="lanes-bench-"))

import numpy as np
from numba import njit

from lasalle import vmath
from lasalle.sim import _kernel, _lanes
from lasalle.sim.tableaus import DOPRI5

T_FINAL = 10.0
RTOL, ATOL = 1e-6, 1e-9
T_EVAL = np.linspace(0.0, T_FINAL, 11)
ARM = np.array([2.5, 1.5, 0.4, 0.4, 9.81, 0.0, 0.0, 0.0, 0.0])  # TwoLinkArm() params()
GAINS = np.array([10.0, 0.0, 0.0, 10.0, 1.0, 0.4, 0.0])  # PassivityArm() params()


def make_glue(sin, cos, tanh):
    """control, plant, storage, event, switch, supply of the two-link arm under PassivityArm."""
    inline = njit(error_model="numpy", nogil=True, inline="always")

    @inline
    def gravity(pp, q1, q2):
        g2 = pp[1] * pp[4] * pp[3] * cos(q1 + q2)
        return (pp[0] + pp[1]) * pp[4] * pp[2] * cos(q1) + g2, g2

    @inline
    def control(pp, pc, x):
        g1, g2 = gravity(pp, x[0], x[1])
        e1 = x[0] - pc[5]
        e2 = x[1] - pc[6]
        return (g1 - (pc[0] * e1 + pc[1] * e2) - pc[4] * tanh(x[2]),
                g2 - (pc[2] * e1 + pc[3] * e2) - pc[4] * tanh(x[3]))

    @inline
    def plant(pp, x, u):
        q1, q2, dq1, dq2 = x
        c2 = cos(q2)
        m22 = pp[1] * pp[3] * pp[3]
        m12 = m22 + pp[1] * pp[2] * pp[3] * c2
        m11 = (pp[0] + pp[1]) * pp[2] * pp[2] + m22 + 2.0 * pp[1] * pp[2] * pp[3] * c2
        h = pp[1] * pp[2] * pp[3] * sin(q2)
        c11, c12, c21, c22 = -h * dq2, -h * (dq1 + dq2), h * dq1, 0.0 * h
        g1, g2 = gravity(pp, q1, q2)
        r1 = u[0] - (c11 * dq1 + c12 * dq2) - (pp[5] * dq1 + pp[6] * dq2) - g1
        r2 = u[1] - (c21 * dq1 + c22 * dq2) - (pp[7] * dq1 + pp[8] * dq2) - g2
        det = m11 * m22 - m12 * m12
        return (dq1, dq2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)

    @inline
    def storage(pp, pc, x):
        c2 = np.cos(x[1])
        m22 = pp[1] * pp[3] * pp[3]
        m12 = m22 + pp[1] * pp[2] * pp[3] * c2
        m11 = (pp[0] + pp[1]) * pp[2] * pp[2] + m22 + 2.0 * pp[1] * pp[2] * pp[3] * c2
        e1 = x[0] - pc[5]
        e2 = x[1] - pc[6]
        kin = 0.5 * (m11 * x[2] * x[2] + 2.0 * m12 * x[2] * x[3] + m22 * x[3] * x[3])
        return kin + 0.5 * (pc[0] * e1 * e1 + (pc[1] + pc[2]) * e1 * e2 + pc[3] * e2 * e2)

    @inline
    def event(pp, x):
        return 1.0

    @inline
    def switch(pp, x):
        return None

    @inline
    def supply(pp, pc, x, u):
        return np.nan

    return control, plant, storage, event, switch, supply


def entries(glue, W):
    control, plant, storage, event, switch, supply = glue

    @njit(error_model="numpy", nogil=True)
    def scalar(lo, hi, PP, PC, X0, te, tf, method, settings, outputs):
        _kernel._run_range(control, plant, storage, event, switch, supply, 4, 2, 9, 7, lo, hi, PP, PC, X0, te, tf,
                           method, settings, outputs, None)

    if W == 4:
        @njit(error_model="numpy", nogil=True)
        def lanes(lo, hi, PP, PC, X0, te, tf, method, settings, outputs):
            _lanes._run_lanes(control, plant, storage, event, switch, supply, 4, 2, 9, 7, 4, lo, hi, PP, PC, X0,
                              te, tf, method, settings, outputs, None)
    elif W == 8:
        @njit(error_model="numpy", nogil=True)
        def lanes(lo, hi, PP, PC, X0, te, tf, method, settings, outputs):
            _lanes._run_lanes(control, plant, storage, event, switch, supply, 4, 2, 9, 7, 8, lo, hi, PP, PC, X0,
                              te, tf, method, settings, outputs, None)
    else:
        @njit(error_model="numpy", nogil=True)
        def lanes(lo, hi, PP, PC, X0, te, tf, method, settings, outputs):
            _lanes._run_lanes(control, plant, storage, event, switch, supply, 4, 2, 9, 7, 2, lo, hi, PP, PC, X0,
                              te, tf, method, settings, outputs, None)

    return scalar, lanes


def problem(B: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    X0 = np.zeros((B, 4))
    X0[:, :2] = rng.uniform(-np.pi, np.pi, (B, 2))
    PP = np.repeat(ARM[None], B, axis=0)
    PC = np.repeat(GAINS[None], B, axis=0)
    s = DOPRI5.stages
    method = tuple(np.array(a, dtype=np.float64, order="C")
                   for a in (DOPRI5.c, DOPRI5.A, DOPRI5.b, DOPRI5.b_err, DOPRI5.dense))
    settings = (True, True, DOPRI5.error_order, 0.0, RTOL, ATOL, 0.0, np.inf, 1_000_000, 0.0, 1e6)
    assert method[3].shape == (s + 1,)
    return PP, PC, X0, method, settings


def timed(entry, PP, PC, X0, method, settings, threads):
    """Seconds for the batch on ``threads`` threads (chunks as simulate._in_threads), outputs."""
    B = X0.shape[0]
    T = T_EVAL.shape[0]
    outputs = (np.full((B, T, 4), np.nan), np.full((B, T, 2), np.nan), np.full((B, T), np.nan),
               np.zeros(B, dtype=np.int64), np.zeros(B), np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.int64))

    def work(lo, hi):
        entry(lo, hi, PP, PC, X0, T_EVAL, T_FINAL, method, settings, outputs)

    edges = np.linspace(0, B, min(B, 8 * threads) + 1).astype(int)
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=threads) as pool:
        for f in [pool.submit(work, int(a), int(b)) for a, b in itertools.pairwise(edges)]:
            f.result()
    return time.perf_counter() - t0, outputs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--lanes", type=int, default=4, choices=(2, 4, 8), help="W")
    args = ap.parse_args()

    libm = make_glue(np.sin, np.cos, np.tanh)
    poly = make_glue(vmath.sin, vmath.cos, vmath.tanh)
    scalar_libm, lanes_libm = entries(libm, args.lanes)
    scalar_poly, lanes_poly = entries(poly, args.lanes)
    variants = {"scalar  libm": scalar_libm, "scalar  poly": scalar_poly,
                f"lanes   poly W={args.lanes}": lanes_poly, f"lanes   libm W={args.lanes}": lanes_libm}

    PP, PC, X0, method, settings = problem(args.runs)
    print(f"two-link arm, {args.runs} runs of {T_FINAL:g} s, Dopri5 rtol {RTOL:g} atol {ATOL:g}, "
          f"{args.threads} threads, {os.cpu_count()} cores; poly = lasalle.vmath, W = {args.lanes} "
          f"(host: vmath.lanes() = {vmath.lanes()})")
    for label, entry in variants.items():  # compile
        t0 = time.perf_counter()
        timed(entry, PP[:8], PC[:8], X0[:8], method, settings, 1)
        print(f"  compile {label:20s} {time.perf_counter() - t0:6.1f} s")

    best = {k: math.inf for k in variants}
    out = {}
    for _ in range(args.rounds):
        for label, entry in variants.items():
            dt, o = timed(entry, PP, PC, X0, method, settings, args.threads)
            best[label] = min(best[label], dt)
            out[label] = o
    base = best["scalar  libm"]
    ref = out["scalar  libm"]
    for label in variants:
        o = out[label]
        attempts = int(np.sum(o[5]) + np.sum(o[6]))
        ns = best[label] * args.threads / attempts * 1e9
        same = np.array_equal(o[5], out["scalar  poly" if "poly" in label else "scalar  libm"][5])
        dx = np.abs(o[0][:, -1] - ref[0][:, -1]).max()
        print(f"{label:20s} {args.runs / best[label]:9.0f} runs/s  {base / best[label]:5.2f}x  "
              f"{ns:6.0f} ns/lane-attempt  attempts {attempts}  steps = scalar same maths: {same}  "
              f"max|x(10) - scalar libm| {dx:.1e}  all ok: {bool(np.all(o[3] == 0))}")


if __name__ == "__main__":
    main()
