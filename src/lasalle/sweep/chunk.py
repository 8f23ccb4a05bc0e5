"""One chunk of a sweep: the self-contained work a worker runs, and its result."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..sim import simulate
from ..sim.solvers import Solver
from .metrics import Metric, run_metrics


@dataclass(frozen=True, eq=False)
class RunSettings:
    """The :func:`lasalle.simulate` options every run of a sweep shares."""

    t_final: float
    solver: Solver
    t_eval: NDArray[np.float64]
    sample_period: float | None
    divergence_bound: float
    trajectories: bool = False  #: also return x, u, V at every output time


@dataclass(frozen=True, eq=False)
class ChunkTask:
    """One chunk's work, self-contained so that a Dask worker can run it.

    ``plant`` / ``controller`` are one object or a tuple of one per run; ``x0 (R, n)``.
    """

    chunk: int
    plant: Any
    controller: Any
    x0: NDArray[np.float64]
    shape: tuple[int, ...]


def run_chunk(task: ChunkTask, settings: RunSettings, metrics: tuple[Metric, ...]) -> dict[str, NDArray[Any]]:
    """Simulate one chunk and reduce it to its metrics: ``{name: array of task.shape}``.

    Only the metrics (and ``status``) leave the function, and the trajectories ``x``, ``u``,
    ``V`` only when ``settings.trajectories`` asks for them.
    """
    traj = simulate(
        task.plant, task.controller, task.x0, settings.t_final, solver=settings.solver, t_eval=settings.t_eval,
        sample_period=settings.sample_period, divergence_bound=settings.divergence_bound,
    )
    out: dict[str, NDArray[Any]] = {k: v.reshape(task.shape) for k, v in run_metrics(traj, metrics).items()}
    out["status"] = traj.status.astype(np.int8).reshape(task.shape)
    if settings.trajectories:
        T = traj.t.size
        out["x"] = traj.x.reshape(task.shape + (T, traj.x.shape[2]))
        out["u"] = traj.u.reshape(task.shape + (T, traj.u.shape[2]))
        out["V"] = traj.V.reshape(task.shape + (T,))
    return out


