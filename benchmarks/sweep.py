"""Cost of the sweep machinery, and its memory against the sweep's size.

Run with ``make bench`` (after ``benchmarks/run.py``) or ``python benchmarks/sweep.py``
(``--runs 10000 --memory-runs 100000`` for a quick look).  Two parts:

1. **Throughput.**  A two-link sweep of ``--runs`` runs (10 s each, Dopri5 rtol 1e-6, atol
   1e-9, metrics settling_time, overshoot, peak_u, chattering, on simulate's default 1001-point
   output grid and on a 101-point one, ``--points``): a 10 x 10 (k1, Kp) grid times
   ``runs / 100`` random initial states, through ``lasalle.sweep`` into a Zarr store, beside the same runs through plain
   ``lasalle.simulate`` in the same process, in batches of the same chunk size (one batch of
   all runs would need ``runs * 1001 * 7 * 8`` bytes of trajectories: 5.6 GB for 100 000), once
   without and once with the same metric functions.  Prints runs/s of each and the overhead
   ratios.  Target (issue 5): the sweep within 10 % of the plain batched simulator.
2. **Memory.**  Peak resident memory (``resource.getrusage`` max RSS, each in a fresh process)
   of a ``--memory-runs`` sweep (default 1 000 000; 1 s runs on a 101-point output grid, so
   that it finishes in minutes) for each ``--memory-chunks`` value, beside a sweep a tenth as
   large: peak memory follows the chunk size, not the number of runs.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import lasalle as L
from lasalle import metrics as M
from lasalle.sweep import Axis, ICRandom, sweep

T_FINAL = 10.0
SOLVER = L.Dopri5(rtol=1e-6, atol=1e-9)
METRICS = ("settling_time", "overshoot", "peak_u", "chattering")
METRIC_FUNCTIONS = (M.settling_time, M.overshoot, M.peak_input, M.chattering_index)
#: Output grid of the memory sweep: 101 points (memory is chunk_runs x points; fewer points make
#: the million runs take minutes, not an hour, on two cores).
MEMORY_T_EVAL = np.linspace(0.0, 1.0, 101)
GRID = (Axis.linear("k1", 0.5, 4.0, 10), Axis.log("Kp", 2.0, 50.0, 10))


def _ics(runs: int, seed: int = 0) -> ICRandom:
    n = max(1, runs // 100)
    return ICRandom(n, seed, {"q1": (-np.pi, np.pi), "q2": (-np.pi, np.pi)})


def _runs_of_sweep(runs: int, seed: int) -> tuple[list, np.ndarray]:
    """The sweep's runs in its own order: per-run controllers and initial states."""
    plant, base = L.TwoLinkArm(), L.PassivityArm()
    pts = _ics(runs, seed).points(plant)
    ctrls = []
    for k1 in GRID[0].values:
        for kp in GRID[1].values:
            ctrls.append(L.PassivityArm(Kp=kp, k1=k1, q_ref=base.q_ref))
    per_run = [c for c in ctrls for _ in range(pts.shape[0])]
    x0 = np.tile(pts, (len(ctrls), 1))
    return per_run, x0


def _plain(ctrls: list, x0: np.ndarray, chunk_runs: int, t_eval: np.ndarray, with_metrics: bool) -> float:
    plant = L.TwoLinkArm()
    t = time.perf_counter()
    for lo in range(0, x0.shape[0], chunk_runs):
        tr = L.simulate(plant, ctrls[lo:lo + chunk_runs], x0[lo:lo + chunk_runs], T_FINAL, solver=SOLVER,
                        t_eval=t_eval)
        if with_metrics:
            for f in METRIC_FUNCTIONS:
                f(tr)
    return time.perf_counter() - t


def _sweep(runs: int, seed: int, chunk_runs: int, t_eval: np.ndarray) -> float:
    out = Path(tempfile.mkdtemp(prefix="lasalle-bench-sweep-"))
    try:
        t = time.perf_counter()
        res = sweep(L.TwoLinkArm(), L.PassivityArm(), GRID, _ics(runs, seed), METRICS, out=out / "s",
                    t_final=T_FINAL, solver=SOLVER, t_eval=t_eval, chunk_runs=chunk_runs)
        dt = time.perf_counter() - t
    finally:
        shutil.rmtree(out, ignore_errors=True)
    assert res.runs_computed == runs
    return dt


def throughput(runs: int, chunk_runs: int, points: int, rounds: int) -> None:
    """The three variants on the same runs, interleaved in ``rounds`` rounds (the order rotating),
    so that a change of the machine's load hits all three alike."""
    t_eval = np.linspace(0.0, T_FINAL, points)
    for b in (2, 64):  # compile/load both paths (64 runs take the lane path)
        L.simulate(L.TwoLinkArm(), L.PassivityArm(), np.zeros((b, 4)) + 0.1, 1.0, solver=SOLVER)
    per = runs // rounds
    times = np.zeros((rounds, 3))
    for r in range(rounds):
        ctrls, x0 = _runs_of_sweep(per, seed=r)
        for k in np.roll(np.arange(3), r):
            times[r, k] = (_sweep(per, r, chunk_runs, t_eval) if k == 2
                           else _plain(ctrls, x0, chunk_runs, t_eval, with_metrics=bool(k)))
    B = per * rounds
    tot = times.sum(axis=0)
    ratio = np.median(times[:, 2] / times[:, 0]), np.median(times[:, 2] / times[:, 1])
    print(f"throughput: {B} two-link runs ({rounds} rounds), 10 s each, rtol 1e-6, {points} output points, "
          f"chunks of {chunk_runs}")
    print(f"  plain simulate (batches of {chunk_runs}):          {B / tot[0]:9.0f} runs/s  ({tot[0]:.1f} s)")
    print(f"  plain simulate + the 4 metric functions:   {B / tot[1]:9.0f} runs/s  ({tot[1]:.1f} s)")
    print(f"  lasalle.sweep (metrics, Zarr store):       {B / tot[2]:9.0f} runs/s  ({tot[2]:.1f} s)")
    print(f"  sweep / plain simulate:                    {ratio[0]:9.3f}  (median over rounds; target < 1.10)")
    print(f"  sweep / (simulate + metrics):              {ratio[1]:9.3f}  (the store and bookkeeping)")


def _memory_child(runs: int, chunk_runs: int) -> None:
    out = Path(tempfile.mkdtemp(prefix="lasalle-bench-mem-"))
    try:
        t = time.perf_counter()
        sweep(L.TwoLinkArm(), L.PassivityArm(), GRID, _ics(runs), METRICS, out=out / "s", t_final=1.0,
              solver=SOLVER, t_eval=MEMORY_T_EVAL, chunk_runs=chunk_runs)
        dt = time.perf_counter() - t
    finally:
        shutil.rmtree(out, ignore_errors=True)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    print(json.dumps({"runs": runs, "chunk_runs": chunk_runs, "max_rss": rss, "seconds": dt}))


def memory(runs: int, chunk_sizes: list[int]) -> None:
    print("memory: peak RSS of a two-link sweep (1 s runs, 101 output points), a fresh process each")
    for c in chunk_sizes:
        for n in (max(runs // 10, 100), runs):
            p = subprocess.run([sys.executable, __file__, "--memory-child", str(n), str(c)], capture_output=True,
                               text=True, check=True, env={**os.environ})
            r = json.loads(p.stdout.strip().splitlines()[-1])
            print(f"  chunk {c:6d}  runs {n:8d}: peak RSS {r['max_rss'] / 2**20:7.0f} MiB  ({r['seconds']:.0f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100_000, help="runs of the throughput sweep (a multiple of 100 x rounds)")
    ap.add_argument("--chunk-runs", type=int, default=1000, help="runs per chunk of the throughput sweep")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds of the throughput runs")
    ap.add_argument("--points", type=int, nargs="+", default=[1001, 101],
                    help="output points of the throughput runs (one measurement each; 1001 is simulate's default)")
    ap.add_argument("--memory-runs", type=int, default=1_000_000, help="runs of the memory sweep (0: skip)")
    ap.add_argument("--memory-chunks", type=int, nargs="+", default=[500, 2000], help="chunk sizes of the memory sweep")
    ap.add_argument("--memory-child", type=int, nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.memory_child:
        _memory_child(*a.memory_child)
        return
    for points in a.points:
        throughput(a.runs, a.chunk_runs, points, a.rounds)
    if a.memory_runs:
        memory(a.memory_runs, a.memory_chunks)


if __name__ == "__main__":
    main()
