"""``lasalle.sweep``: gain x initial-condition sweeps, chunked, stored, resumable."""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import __version__
from .._formula import source_digest
from .._validate import finite_scalar
from ..errors import LasalleError, ParameterError
from ..sim import Status, simulate
from ..sim.simulate import check_system, default_t_eval
from ..sim.solvers import Dopri5, Solver
from .chunk import ChunkTask, RunSettings
from .execute import Execution, InProcess, open_executor
from .grid import (
    Axis,
    GainTarget,
    ICGrid,
    ICPoints,
    ICRandom,
    InitialConditions,
    apply_gains,
    resolve_gain_axes,
)
from .metrics import DESCRIPTIONS, VERDICT_CODES, Metric, certificate_code, parse_metrics
from .plan import ChunkPlan
from .store import SweepStore, Variable

#: Default most runs per chunk: about 55 MB of two-link trajectories at 1001 output points.
DEFAULT_CHUNK_RUNS = 1000



def system_name(plant: Any, controller: Any) -> str:
    """The system's name as on the command line (its controller's ``name``), else the classes'."""
    return type(controller).name or f"{type(plant).__name__} under {type(controller).__name__}"

#: ``status`` codes in the store, as :class:`lasalle.Status`.
STATUS_MEANINGS = " ".join(s.name.lower() for s in Status)


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: the finished chunks are stored and the sweep resumes from them.

    Attributes
    ----------
    path : Path
        The store.
    done, total : int
        Finished and all chunks.
    """

    def __init__(self, path: Path, done: int, total: int) -> None:
        self.path, self.done, self.total = path, done, total
        super().__init__(
            f"sweep interrupted with {done} of {total} chunks stored in {str(path)!r}; "
            "run the same sweep again to resume from them"
        )


@contextmanager
def _deferred_interrupt() -> Iterator[Callable[[], bool]]:
    """Turn a first Ctrl-C into a request: the running chunk is finished and stored, then the
    sweep stops; a second Ctrl-C raises at once.

    A KeyboardInterrupt raised asynchronously could land inside a store write (Zarr's I/O
    thread), a thread pool's wait or a compile, and leave the process hanging at exit; the
    flag is checked between chunks instead.  Only in the main thread (where Python delivers
    signals); the previous handler is restored on exit.
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    hits: list[int] = []
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum: int, frame: Any) -> None:
        hits.append(signum)
        if len(hits) > 1:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: bool(hits)
    finally:
        signal.signal(signal.SIGINT, previous)


def _stop_if(requested: Callable[[], bool]) -> None:
    if requested():
        raise KeyboardInterrupt


@dataclass(frozen=True)
class SweepResult:
    """What :func:`sweep` did.

    Attributes
    ----------
    path : Path
        The Zarr store (``xarray.open_zarr(path)``).
    n_runs, n_chunks : int
    computed, resumed : int
        Chunks computed by this call and chunks found finished in the store.
    runs_computed : int
        Runs simulated by this call.
    seconds : float
        Wall time of this call [s] (set-up, certificates and store included).
    """

    path: Path
    n_runs: int
    n_chunks: int
    computed: int
    resumed: int
    runs_computed: int
    seconds: float

    @property
    def runs_per_second(self) -> float:
        """Runs simulated by this call per second of its wall time (0 when none were)."""
        return self.runs_computed / self.seconds if self.seconds > 0 else 0.0

    def open(self) -> Any:
        """The store as an :class:`xarray.Dataset`."""
        import xarray as xr

        return xr.open_zarr(self.path)


# ---------------------------------------------------------------------------------------------
# Canonical, JSON-able descriptions (attributes and identity)
# ---------------------------------------------------------------------------------------------
def canonical(value: Any) -> Any:
    """A JSON-able description of a lasalle object: dataclasses by class and fields, arrays as
    nested lists (floats written exactly), enums by value."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {f.name: canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return {"class": type(value).__name__, **fields}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    return value


def _ics_description(ics: InitialConditions) -> dict[str, Any]:
    if isinstance(ics, ICGrid):
        return {"kind": "grid", "axes": {a.name: a.values.tolist() for a in ics.axes},
                "base": None if ics.base is None else np.asarray(ics.base).tolist()}
    if isinstance(ics, ICRandom):
        return {"kind": "random", "n": int(ics.n), "seed": int(ics.seed), "ranges": canonical(ics.ranges),
                "base": None if ics.base is None else np.asarray(ics.base).tolist()}
    return {"kind": "points", "n": int(ics.x0.shape[0]), "sha256": hashlib.sha256(ics.x0.tobytes()).hexdigest()}


def _code_digest() -> str:
    """The compiled sources' digest plus the metric definitions (lasalle/metrics.py)."""
    h = hashlib.sha256(source_digest().encode())
    h.update((Path(__file__).resolve().parents[1] / "metrics.py").read_bytes())
    return h.hexdigest()[:16]


# ---------------------------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Sweep:
    """A checked sweep: everything needed to plan, prepare and store its chunks."""

    plant: Any
    controller: Any
    gains: tuple[Axis, ...]
    targets: tuple[GainTarget, ...]
    ics: InitialConditions
    points: NDArray[np.float64] | None  #: (N, n) for point lists, None for a grid
    base: NDArray[np.float64] | None  #: the base state of a grid
    metrics: tuple[Metric, ...]
    settings: RunSettings
    plan: ChunkPlan

    @property
    def gain_shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.gains)

    @property
    def ic_dims(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.ics.axes) if isinstance(self.ics, ICGrid) else ("run",)

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.gains) + self.ic_dims

    def gain_objects(self, flat: int) -> tuple[Any, Any]:
        """Plant and controller of gain point ``flat`` (C order over the gain axes)."""
        idx = np.unravel_index(flat, self.gain_shape)
        return apply_gains(self.plant, self.controller, self.targets,
                           [a.values[i] for a, i in zip(self.gains, idx)])

    def task(self, chunk: int) -> ChunkTask:
        """The self-contained work of chunk ``chunk``."""
        idx = self.plan.indices(chunk)
        ng = len(self.gains)
        ic = idx[:, ng:]
        if isinstance(self.ics, ICGrid):
            x0 = self.ics.states(self.plant, ic)
        else:
            x0 = self.points[ic[:, 0]]
        plant, controller = self.plant, self.controller
        if ng:
            flat = np.ravel_multi_index(tuple(idx[:, :ng].T), self.gain_shape)
            uniq, inv = np.unique(flat, return_inverse=True)
            objs = [self.gain_objects(int(u)) for u in uniq]
            if any(t.owner == "plant" for t in self.targets):
                plant = tuple(objs[k][0] for k in inv)
            if any(t.owner == "controller" for t in self.targets):
                controller = tuple(objs[k][1] for k in inv)
        return ChunkTask(chunk, plant, controller, np.ascontiguousarray(x0), self.plan.region_shape(chunk))

    def identity(self) -> dict[str, Any]:
        s = self.settings
        parts = {
            "system": [type(self.plant).__name__, type(self.controller).__name__],
            "plant": canonical(self.plant),
            "controller": canonical(self.controller),
            "gain_axes": {a.name: a.values.tolist() for a in self.gains},
            "initial_conditions": _ics_description(self.ics),
            "metrics": [m.value for m in self.metrics],
            # the settings one by one, under the names of sweep()'s arguments, so that a refused
            # resume names the one that changed ("t_final changed"), not their group
            "t_final": s.t_final, "solver": canonical(s.solver), "t_eval": s.t_eval.tolist(),
            "sample_period": s.sample_period, "divergence_bound": s.divergence_bound,
            "trajectories": s.trajectories,
            "chunk_shape": list(self.plan.chunk_shape),
            "code": {"lasalle": __version__, "source_digest": _code_digest()},
        }
        text = json.dumps(parts, sort_keys=True, allow_nan=True)
        return {"digest": hashlib.sha256(text.encode()).hexdigest()[:16], "parts": parts}

    def variables(self) -> list[Variable]:
        """The store's arrays: coordinates (with their data), metrics, status, certificate."""
        out = [
            Variable(a.name, (a.name,), (len(a),), "f8", (len(a),),
                     {"long_name": t.meaning(), "spacing": a.spacing.value}, np.nan, np.asarray(a.values))
            for a, t in zip(self.gains, self.targets)
        ]
        coords = ""
        if isinstance(self.ics, ICGrid):
            out += [Variable(a.name, (a.name,), (len(a),), "f8", (len(a),),
                             {"long_name": f"initial {a.name}", "spacing": a.spacing.value}, np.nan,
                             np.asarray(a.values)) for a in self.ics.axes]
        else:
            N = self.points.shape[0]
            out.append(Variable("run", ("run",), (N,), "i8", (N,), {"long_name": "run number"}, -1, np.arange(N)))
            names = tuple(self.plant.state_names)
            out += [Variable(n, ("run",), (N,), "f8", (N,), {"long_name": f"initial {n}"}, np.nan,
                             np.ascontiguousarray(self.points[:, i])) for i, n in enumerate(names)]
            coords = " ".join(names)
        shape, chunks = self.plan.shape, self.plan.chunk_shape
        extra = {"coordinates": coords} if coords else {}
        for m in self.metrics:
            if m is Metric.CERTIFICATE:
                continue
            out.append(Variable(m.value, self.dims, shape, "f8", chunks, {"description": DESCRIPTIONS[m], **extra},
                                np.nan))
        out.append(Variable("status", self.dims, shape, "i1", chunks,
                            {"description": "how each run ended (lasalle.Status)",
                             "flag_values": [int(s) for s in Status], "flag_meanings": STATUS_MEANINGS, **extra}, -1))
        if self.settings.trajectories:
            te = self.settings.t_eval
            states, inputs = tuple(self.plant.state_names), tuple(self.plant.input_names)
            out += [
                Variable("time", ("time",), te.shape, "f8", te.shape, {"long_name": "output time", "units": "s"},
                         np.nan, te),
                Variable("state", ("state",), (len(states),), f"<U{max(map(len, states))}", (len(states),), {}, None,
                         np.array(states)),
                Variable("input", ("input",), (len(inputs),), f"<U{max(map(len, inputs))}", (len(inputs),), {}, None,
                         np.array(inputs)),
            ]
            T = te.size
            for name, tail, size, what in (("x", ("time", "state"), (T, len(states)), "state"),
                                           ("u", ("time", "input"), (T, len(inputs)), "input"),
                                           ("V", ("time",), (T,), "Lyapunov / storage function")):
                out.append(Variable(name, self.dims + tail, shape + size, "f8", chunks + size,
                                    {"description": f"{what} at the output times (NaN after a run stopped)", **extra},
                                    np.nan))
        if Metric.CERTIFICATE in self.metrics:
            gdims = tuple(a.name for a in self.gains)
            out.append(Variable(
                "certificate", gdims, self.gain_shape, "i1", self.gain_shape,
                {"description": DESCRIPTIONS[Metric.CERTIFICATE], "codes": dict(VERDICT_CODES),
                 "flag_values": list(VERDICT_CODES.values()), "flag_meanings": " ".join(VERDICT_CODES)}, -1,
            ))
        return out

    def attrs(self, identity: Mapping[str, Any]) -> dict[str, Any]:
        s = self.settings
        swept = {(t.owner, t.field) for t in self.targets}
        return {
            "title": f"lasalle sweep of {system_name(self.plant, self.controller)}",
            "system": system_name(self.plant, self.controller),
            "plant": json.dumps(canonical(self.plant)),
            "controller": json.dumps(canonical(self.controller)),
            "swept_fields": sorted(f"{o}.{f}" for o, f in swept),
            "note": "plant and controller hold the fixed values; the swept fields are overridden per gain point",
            "gain_axes": {a.name: t.meaning() for a, t in zip(self.gains, self.targets)},
            "initial_conditions": json.dumps(_ics_description(self.ics)),
            "ic_base": None if self.base is None else self.base.tolist(),
            "metrics": [m.value for m in self.metrics],
            "solver": s.solver.describe(),
            "t_final": s.t_final,
            "sample_period": s.sample_period,
            "divergence_bound": s.divergence_bound,
            "output_points": int(s.t_eval.size),
            "trajectories": s.trajectories,
            "n_runs": self.plan.n_runs,
            "chunk_shape": list(self.plan.chunk_shape),
            "identity": identity["digest"],
            "lasalle_version": __version__,
            "source_digest": identity["parts"]["code"]["source_digest"],
            "complete": False,
        }


def _plan_ics(plant: Any, ics: Any) -> tuple[tuple[int, ...], NDArray[np.float64] | None, NDArray[np.float64] | None]:
    if isinstance(ics, ICGrid):
        return ics.shape, None, ics.check(plant)
    if isinstance(ics, (ICPoints, ICRandom)):
        pts = ics.points(plant)
        return (pts.shape[0],), np.ascontiguousarray(pts), None
    raise ParameterError(f"initial_conditions must be an ICGrid, ICPoints or ICRandom; got {type(ics).__name__}")


def prepare(
    plant: Any, controller: Any, grid: Sequence[Axis], initial_conditions: InitialConditions,
    metrics: Sequence[Any], *, t_final: float, solver: Solver | None = None, t_eval: ArrayLike | None = None,
    sample_period: float | None = None, divergence_bound: float = 1e6, chunk_runs: int = DEFAULT_CHUNK_RUNS,
    trajectories: bool = False,
) -> _Sweep:
    """Check a sweep's arguments and plan it (see :func:`sweep` for the parameters).

    Nothing is written; one run (the first initial state, the fixed gains) is simulated to let
    :func:`lasalle.simulate` check the shared options.

    Returns
    -------
    The checked sweep, whose ``plan`` (:class:`ChunkPlan`) tells its shape and chunks.

    Raises
    ------
    ParameterError, ShapeError, IncompatibleSystemError
        As :func:`sweep`.
    """
    check_system(plant, controller, "sweep")
    grid = tuple(grid)
    if not all(isinstance(a, Axis) for a in grid):
        raise ParameterError(f"grid must be a sequence of Axis; got {[type(a).__name__ for a in grid]}")
    targets = resolve_gain_axes(plant, controller, grid)
    for a, t in zip(grid, targets):  # every value of every axis builds (the others fixed)
        for v in a.values:
            try:
                apply_gains(plant, controller, (t,), (v,))
            except LasalleError as e:
                raise ParameterError(f"axis {a.name} = {v:g} ({t.meaning()}): {e}") from None
    ic_shape, points, base = _plan_ics(plant, initial_conditions)
    if isinstance(initial_conditions, ICGrid):
        clash = {a.name for a in grid} & {a.name for a in initial_conditions.axes}
        if clash:
            raise ParameterError(f"{sorted(clash)} name both a gain axis and an initial-condition axis")
    metrics_ = parse_metrics(metrics)
    solver = Dopri5() if solver is None else solver
    te = default_t_eval(finite_scalar("t_final", t_final, positive=True), solver) if t_eval is None else t_eval
    if not isinstance(trajectories, bool):
        raise ParameterError(f"trajectories must be True or False; got {trajectories!r}")
    settings = RunSettings(float(t_final), solver, np.asarray(te, dtype=np.float64), sample_period,
                           float(divergence_bound), trajectories)
    _check_options(plant, controller, settings, initial_conditions, points)
    plan = ChunkPlan(tuple(len(a) for a in grid) + ic_shape, chunk_runs)
    return _Sweep(plant, controller, grid, targets, initial_conditions, points, base, metrics_, settings, plan)


def _check_options(plant: Any, controller: Any, settings: RunSettings, ics: InitialConditions,
                   points: NDArray[np.float64] | None) -> None:
    """simulate's own checks of the shared options, before a store is made.

    The initial states at the corners of a grid (or every listed point) are checked against
    ``divergence_bound``, and the first one is simulated once with the fixed system (one run,
    milliseconds), so that a bad ``t_eval``, ``sample_period`` or solver fails here.
    """
    if isinstance(ics, ICGrid):
        lo = ics.states(plant, np.zeros((1, len(ics.axes)), dtype=np.int64))
        hi = ics.states(plant, np.array([[len(a) - 1 for a in ics.axes]], dtype=np.int64))
        x = np.concatenate([lo, hi])
    else:
        x = points
    bound = finite_scalar("divergence_bound", settings.divergence_bound, positive=True)
    outside = np.flatnonzero(np.any(np.abs(x) > bound, axis=1))
    if outside.size:
        raise ParameterError(
            f"{outside.size} initial states lie outside divergence_bound = {bound:g} (e.g. {x[outside[0]].tolist()}); "
            "raise divergence_bound or shrink the initial conditions"
        )
    simulate(plant, controller, x[:1], settings.t_final, solver=settings.solver, t_eval=settings.t_eval,
             sample_period=settings.sample_period, divergence_bound=bound)


def sweep(
    plant: Any,
    controller: Any,
    grid: Sequence[Axis],
    initial_conditions: InitialConditions,
    metrics: Sequence[Any],
    *,
    out: str | Path,
    t_final: float,
    solver: Solver | None = None,
    t_eval: ArrayLike | None = None,
    sample_period: float | None = None,
    divergence_bound: float = 1e6,
    chunk_runs: int = DEFAULT_CHUNK_RUNS,
    trajectories: bool = False,
    execution: Execution | None = None,
    new_store: bool = False,
    progress: Callable[[int, int, str], None] | None = None,
    on_chunk: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Run ``plant`` under ``controller`` over a gain grid times a set of initial conditions.

    Every combination of the ``grid`` values and the initial conditions is one run of
    :func:`lasalle.simulate` with the shared options; runs go through the batched compiled
    simulator ``chunk_runs`` at a time, and each finished chunk's metrics (not its
    trajectories) are written to the Zarr store ``out``.  Calling ``sweep`` again with the same
    arguments resumes from the finished chunks; the result equals an uninterrupted run's.

    Parameters
    ----------
    plant, controller
        The fixed system; the swept fields are overridden per gain point.
    grid : sequence of Axis
        Gain axes named by dataclass fields (``k1``, ``Kp``, ``D``; see
        :func:`lasalle.sweep.gain_axes`); may be empty.
    initial_conditions : ICGrid, ICPoints or ICRandom
    metrics : sequence of Metric or names
        ``settling_time``, ``overshoot``, ``peak_u``, ``chattering``, ``final_error``,
        ``input_energy``, ``certificate`` (``lasalle.verify`` once per gain point).
    out : path
        The store folder (created; an existing store of the same sweep is resumed).
    t_final, solver, t_eval, sample_period, divergence_bound
        As in :func:`lasalle.simulate`, for every run.  ``t_eval`` is the grid the metrics are
        computed on (default: simulate's).
    chunk_runs : int
        Most runs per chunk; memory is about ``chunk_runs * T * (n + m + 1) * 8`` bytes per chunk
        in flight (``T`` output points), whatever the sweep's size.
    trajectories : bool
        Also store ``x``, ``u`` and ``V`` at every output time (dimensions ``time``, ``state``,
        ``input`` after the sweep's own); the store then grows with the sweep times ``T``.
    execution : InProcess, DaskCluster or LocalDaskCluster
        Default :class:`InProcess`: chunks one after another, each on all local cores.
    new_store : bool
        Replace a store of a different sweep at ``out`` instead of refusing.
    progress : callable(done, total, unit), optional
        Called with ``unit = "runs"`` once the store is open and after every stored chunk, and
        with ``unit = "gain points"`` after every certificate.
    on_chunk : callable(done, total), optional
        Called with the chunks stored (resumed ones included) and the chunk count, once the
        store is open and after every stored chunk (just before ``progress``).

    Returns
    -------
    SweepResult

    Raises
    ------
    ParameterError, ShapeError, IncompatibleSystemError
        For bad axes, initial conditions, metrics or simulate options (before anything runs).
    SweepMismatchError
        If ``out`` holds a different sweep (other grid, settings or code version).
    SweepLockedError
        If another process is writing ``out`` (a store has one writer); the message names it.
    SweepInterrupted
        On Ctrl-C: the finished chunks are stored; call again to resume.
    """
    t0 = time.perf_counter()
    sw = prepare(plant, controller, grid, initial_conditions, metrics, t_final=t_final, solver=solver,
                 t_eval=t_eval, sample_period=sample_period, divergence_bound=divergence_bound,
                 chunk_runs=chunk_runs, trajectories=trajectories)
    execution = InProcess() if execution is None else execution
    identity = sw.identity()
    path = Path(out)
    variables = sw.variables()
    chunked = [v.name for v in variables if v.data is None and v.name != Metric.CERTIFICATE.value]
    plan = sw.plan
    blocks = plan.blocks
    computed = runs_computed = resumed = 0
    try:
        # locked for the whole run (one writer); a new store is made at the first chunk, so that a
        # sweep failing before it leaves none; resume trusts only the chunks its files confirm
        with SweepStore.open(path, identity, variables, sw.attrs(identity), chunked=chunked,
                             new_store=new_store) as store, _deferred_interrupt() as stop_requested:
            done = store.done() & set(range(plan.n_chunks))
            todo = [c for c in range(plan.n_chunks) if c not in done]
            resumed = len(done)
            runs_done = sum(math.prod(plan.region_shape(c)) for c in done)
            if on_chunk is not None:
                on_chunk(resumed, plan.n_chunks)
            if progress is not None:
                progress(runs_done, plan.n_runs, "runs")
            with open_executor(execution) as ex:
                store.prepare()
                _stop_if(stop_requested)
                for chunk, values in ex.run_chunks((sw.task(c) for c in todo), sw.settings, sw.metrics,
                                                   key=identity["digest"]):
                    store.write_chunk(chunk, np.unravel_index(chunk, blocks), plan.region(chunk), values)
                    computed += 1
                    runs = math.prod(plan.region_shape(chunk))
                    runs_done += runs
                    runs_computed += runs
                    if on_chunk is not None:
                        on_chunk(resumed + computed, plan.n_chunks)
                    if progress is not None:
                        progress(runs_done, plan.n_runs, "runs")
                    _stop_if(stop_requested)
                if Metric.CERTIFICATE in sw.metrics and not store.whole_done(Metric.CERTIFICATE.value):
                    n = math.prod(sw.gain_shape)

                    def report(k: int) -> None:
                        if progress is not None:
                            progress(k, n, "gain points")
                        _stop_if(stop_requested)

                    codes = ex.map(certificate_code, [sw.gain_objects(i) for i in range(n)], report)
                    store.write_whole(Metric.CERTIFICATE.value,
                                      np.array(codes, dtype=np.int8).reshape(sw.gain_shape))
            store.finish()
    except KeyboardInterrupt:
        raise SweepInterrupted(path, resumed + computed, plan.n_chunks) from None
    return SweepResult(path, plan.n_runs, plan.n_chunks, computed, resumed, runs_computed, time.perf_counter() - t0)
