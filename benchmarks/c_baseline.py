"""The scalar C Dormand-Prince baseline of the benchmarks (issue 12), compiled at bench time.

``benchmarks/c/dopri5_two_link.c`` integrates the two-link arm under the passivity law (lasalle's
default parameters) with Dormand-Prince 5(4) and scipy RK45's error norm, step control and
initial step, exactly as lasalle's scalar kernel does, one run per OpenMP iteration.  It is
compiled with the system C compiler (``$CC`` or ``cc``)::

    cc -O3 -march=native -fopenmp -ffp-contract=off

``-ffp-contract=off`` keeps GCC from fusing ``a*b + c`` into FMAs (GCC fuses by default in its
GNU C mode; Numba compiles lasalle's scalar kernel without fast-math flags, so it never does):
with it and the same libm, the C code rounds every operation as lasalle does, so both take the
same steps and reach the same final states.  Pass ``contract=True`` for the fused variant.

Run as a script for the benchmark's workload::

    python benchmarks/c_baseline.py [--runs 10000] [--threads 2] [--rounds 3]

prints runs per second of 10-s runs at rtol 1e-6 / atol 1e-9, ``q0`` uniform in [-pi, pi]^2
(seed 0, as ``benchmarks/run.py``), ``dq0 = 0``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

SOURCE = Path(__file__).resolve().parent / "c" / "dopri5_two_link.c"
FLAGS = ("-O3", "-march=native", "-fopenmp")
#: Status codes written by the C program (lasalle's ``Status`` values).
OK, DIVERGED, STEP_SIZE_TOO_SMALL, MAX_STEPS = 0, 1, 2, 3


class CompilerError(RuntimeError):
    """The C baseline could not be compiled (no compiler, or the compiler failed)."""


@dataclass(frozen=True)
class CRuns:
    """Results of a batch of C runs.

    Attributes
    ----------
    x : (B, 4) array
        Final states ``[q1, q2, dq1, dq2]`` at ``t_final`` [rad, rad/s] (the last accepted
        state for runs that did not finish).
    n_steps, n_rejected : (B,) int arrays
        Accepted and rejected steps of each run.
    status : (B,) int array
        ``OK``, ``DIVERGED``, ``STEP_SIZE_TOO_SMALL`` or ``MAX_STEPS``.
    seconds : float
        Wall time of the parallel loop, measured inside the C program (``omp_get_wtime``) [s].
    """

    x: NDArray[np.float64]
    n_steps: NDArray[np.int64]
    n_rejected: NDArray[np.int64]
    status: NDArray[np.int64]
    seconds: float


@dataclass(frozen=True)
class Baseline:
    """A compiled C baseline executable (see :func:`build`)."""

    executable: Path
    command: tuple[str, ...]

    def run(self, x0: ArrayLike, *, rtol: float, atol: float, t_final: float, threads: int = 2) -> CRuns:
        """Integrate the runs from ``x0 (B, 4)`` to ``t_final`` [s] on ``threads`` OpenMP threads.

        Raises
        ------
        ValueError
            If ``x0`` is not ``(B, 4)`` and finite, or a setting is out of range.
        RuntimeError
            If the C program fails.
        """
        x0 = np.ascontiguousarray(x0, dtype=np.float64)
        if x0.ndim != 2 or x0.shape[1] != 4 or x0.shape[0] == 0:
            raise ValueError(f"x0 must have shape (B, 4) with B >= 1; got {x0.shape}")
        if not np.all(np.isfinite(x0)):
            raise ValueError("x0 must be finite")
        for name, v in (("rtol", rtol), ("atol", atol), ("t_final", t_final)):
            if not (v > 0 and np.isfinite(v)):
                raise ValueError(f"{name} must be a finite number > 0; got {v!r}")
        if not (isinstance(threads, int) and threads >= 1):
            raise ValueError(f"threads must be an integer >= 1; got {threads!r}")
        B = x0.shape[0]
        with tempfile.TemporaryDirectory(prefix="lasalle-c-run-") as tmp:
            src, dst = Path(tmp) / "in.bin", Path(tmp) / "out.bin"
            with open(src, "wb") as f:
                np.array([B], dtype=np.int64).tofile(f)
                np.array([rtol, atol, t_final], dtype=np.float64).tofile(f)
                x0.tofile(f)
            done = subprocess.run([str(self.executable), str(src), str(dst), str(threads)], capture_output=True,
                                  text=True)
            if done.returncode != 0:
                raise RuntimeError(f"the C baseline failed (exit {done.returncode}): {done.stderr.strip()}")
            out = np.fromfile(dst, dtype=np.uint8)
        seconds = float(out[:8].view(np.float64)[0])
        x = out[8 : 8 + 32 * B].view(np.float64).reshape(B, 4).copy()
        counts = out[8 + 32 * B :].view(np.int64).reshape(3, B).copy()
        return CRuns(x=x, n_steps=counts[0], n_rejected=counts[1], status=counts[2], seconds=seconds)


def compiler() -> str:
    """The C compiler: ``$CC`` if set, else ``cc``.

    Raises
    ------
    CompilerError
        If it is not on ``PATH``.
    """
    cc = os.environ.get("CC") or "cc"
    first = shlex.split(cc)[0]
    if shutil.which(first) is None:
        raise CompilerError(
            f"the C baseline needs a C compiler with OpenMP: {first!r} (from $CC, default 'cc') is not on PATH; "
            "install one (Debian/Ubuntu: apt-get install gcc) or set CC"
        )
    return cc


def compile_to(directory: Path, *, contract: bool = False) -> Baseline:
    """Compile :data:`SOURCE` into ``directory`` and return the executable.

    ``contract=False`` adds ``-ffp-contract=off`` (no fused multiply-adds: the same rounding as
    lasalle's scalar kernel).

    Raises
    ------
    CompilerError
        If no compiler is found or compilation fails (its messages are in the error).
    """
    exe = Path(directory) / "dopri5_two_link"
    cmd = (*shlex.split(compiler()), *FLAGS, *(() if contract else ("-ffp-contract=off",)), "-o", str(exe),
           str(SOURCE), "-lm")
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise CompilerError(f"compiling the C baseline failed: {' '.join(cmd)}\n{done.stderr.strip()}")
    return Baseline(executable=exe, command=cmd)


@contextlib.contextmanager
def build(*, contract: bool = False) -> Iterator[Baseline]:
    """The baseline compiled into a temporary directory, removed on exit."""
    with tempfile.TemporaryDirectory(prefix="lasalle-c-baseline-") as tmp:
        yield compile_to(Path(tmp), contract=contract)


def run(x0: ArrayLike, *, rtol: float, atol: float, t_final: float, threads: int = 2,
        contract: bool = False) -> CRuns:
    """Compile the baseline, integrate ``x0 (B, 4)`` and return the results (one-shot form).

    Raises
    ------
    CompilerError
        If the C compiler is missing or fails.
    """
    with build(contract=contract) as baseline:
        return baseline.run(x0, rtol=rtol, atol=atol, t_final=t_final, threads=threads)


def initial_states(n: int, seed: int = 0) -> NDArray[np.float64]:
    """Joint angles uniform in [-pi, pi]^2, at rest (the benchmark's runs)."""
    rng = np.random.default_rng(seed)
    x0 = np.zeros((n, 4))
    x0[:, :2] = rng.uniform(-np.pi, np.pi, (n, 2))
    return x0


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="Runs per second of the scalar C Dormand-Prince baseline.")
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3, help="best of this many timed rounds")
    ap.add_argument("--t-final", type=float, default=10.0)
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--atol", type=float, default=1e-9)
    ap.add_argument("--contract", action="store_true", help="let the compiler fuse multiply-adds (FMA)")
    args = ap.parse_args(argv)
    x0 = initial_states(args.runs)
    with build(contract=args.contract) as c:
        res = [c.run(x0, rtol=args.rtol, atol=args.atol, t_final=args.t_final, threads=args.threads)
               for _ in range(args.rounds)]
        best = min(r.seconds for r in res)
        r = res[0]
        print(f"C Dormand-Prince baseline ({' '.join(c.command[:-4])}): two-link arm, {args.runs} runs of "
              f"{args.t_final:g} s, rtol {args.rtol:g} atol {args.atol:g}, {args.threads} threads")
        print(f"  {args.runs / best:10.0f} runs/s  (best of {args.rounds}: {best:.3f} s; "
              f"{int(r.n_steps.sum())} accepted + {int(r.n_rejected.sum())} rejected steps, "
              f"{int(np.sum(r.status != OK))} runs not OK)")


if __name__ == "__main__":
    sys.exit(main())
