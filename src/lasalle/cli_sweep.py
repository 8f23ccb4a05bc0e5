"""``lasalle sweep``: gain x initial-condition sweeps from the command line.

::

    lasalle sweep two-link --grid k1=0.25:4:16 --grid Kp=log:1:100:16 \\
        --ic-grid q1=-3.14:3.14:64 --ic-grid q2=-3.14:3.14:64 \\
        --metrics settling_time,overshoot,peak_u,chattering,certificate --out DIR --plot k1,Kp

Each system has the plant and controller options of ``lasalle simulate`` (fixed values for all
runs) and its integration options.  The store in ``DIR`` opens with ``xarray.open_zarr(DIR)``;
figures go to ``DIR/plots/``.  The same command resumes an interrupted sweep; exit status 0
done, 2 bad input (or a store of a different sweep, or an estimate above a limit), 130
interrupted (Ctrl-C: resumable).  What a sweep needs (memory per chunk, steps per run, output
points, the initial states, disk for ``--trajectories``) is checked before anything runs.  On a
terminal a progress bar shows; otherwise (stderr to a file) one line every
:data:`PROGRESS_EVERY_S` seconds: chunks stored, runs per second, time left.
"""

from __future__ import annotations

import inspect
import math
import re
import shutil
import sys
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any, Optional

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from . import cli as base
from .cli import (
    INTEGRATION_OPTIONS,
    LIMIT_OPTIONS,
    NUMBER_FORM,
    CliError,
    Limits,
    _Common,
    _count,
    _is_number,
    _opt,
    _plural,
    build_system,
    check_memory,
    check_steps,
    divergence_bound,
    integration,
    limits,
    make_command,
    output_points,
    parse_number,
    system_annotations,
)
from .declare.edge import edge_options
from .declare.registry import System, discover
from .errors import LasalleError

#: Exit status of an interrupted sweep (Ctrl-C), as shells use for SIGINT.
EXIT_INTERRUPTED = 130

#: Seconds between two progress lines when stderr is not a terminal.
PROGRESS_EVERY_S = 10.0


class _BaseStates(Mapping[str, tuple[float, ...]]):
    """The base initial state of each of lasalle's own systems (its declared ``x0``), by name."""

    def _systems(self) -> Mapping[str, System]:
        return discover(environment=False, entry_points=False).systems

    def __getitem__(self, name: str) -> tuple[float, ...]:
        return self._systems()[name].x0()

    def __iter__(self) -> Iterator[str]:
        return iter(self._systems())

    def __len__(self) -> int:
        return len(self._systems())


#: Base initial state of each built-in system: the states not on an --ic-grid / --ic-range.
BASE_STATES: Mapping[str, tuple[float, ...]] = _BaseStates()


def default_ranges(system: System) -> dict[str, tuple[float, float]]:
    """The box of ``--ic-random`` without ``--ic-range``: every state's declared range."""
    return {s.name: s.range for s in system.plant.states if s.range is not None}


_SWEEP = "Sweep"
_EXEC = "Execution"
_OUT = "Output"

OutDir = Annotated[Path, _opt("--out", "Folder of the Zarr store (resumed when it holds the same sweep).", _OUT)]
Grid = Annotated[
    Optional[list[str]],
    _opt("--grid", "A gain axis NAME=START:STOP:NUM, NAME=log:START:STOP:NUM or NAME=V1,V2,...; NAME is a "
         "plant or controller field (matrices: value * I; q_ref1, q_ref2: components). Repeat for more axes.",
         _SWEEP, "NAME=..."),
]
IcGrid = Annotated[
    Optional[list[str]],
    _opt("--ic-grid", "An initial-state axis STATE=START:STOP:NUM (e.g. q1=-3.14:3.14:64); the other states "
         "at the report's initial state. Repeat for more axes.", _SWEEP, "STATE=..."),
]
IcRandom = Annotated[Optional[int], _opt("--ic-random", "N random initial states instead of --ic-grid.", _SWEEP, "N")]
Seed = Annotated[Optional[int], _opt("--seed", "Seed of --ic-random (default 0).", _SWEEP)]
IcRange = Annotated[
    Optional[list[str]],
    _opt("--ic-range", "Box of --ic-random, STATE=LOW:HIGH, repeatable (default: every state's declared range).",
         _SWEEP, "STATE=LOW:HIGH"),
]
Metrics = Annotated[
    Optional[str],
    _opt("--metrics", "Comma-separated: settling_time, overshoot, peak_u, chattering, final_error, input_energy, "
         "certificate (default settling_time,overshoot,peak_u,final_error).", _SWEEP, "M1,M2"),
]
PlotAxes = Annotated[
    Optional[list[str]],
    _opt("--plot", "Heatmaps of every metric over two axes X,Y into DIR/plots/ (repeatable).", _OUT, "X,Y"),
]
ChunkRuns = Annotated[Optional[int], _opt("--chunk-runs", "Most runs per chunk (default 1000); bounds memory.", _EXEC)]
Scheduler = Annotated[
    Optional[str],
    typer.Option("--scheduler", envvar="LASALLE_SCHEDULER", rich_help_panel=_EXEC, metavar="tcp://HOST:PORT",
                 help="Run the chunks on this Dask scheduler (also from LASALLE_SCHEDULER)."),
]
LocalCluster = Annotated[
    Optional[int], _opt("--local-cluster", "Start a local Dask cluster of N worker processes.", _EXEC, "N")
]
Trajectories = Annotated[
    bool, typer.Option("--trajectories", rich_help_panel=_OUT,
                       help="Also store x, u and V at every output time (the store grows with runs x points)."),
]
NewStore = Annotated[
    bool, typer.Option("--new-store", rich_help_panel=_OUT, help="Replace a store of a different sweep at --out.")
]


def _check_axis_numbers(option: str, text: str) -> None:
    """The numbers of ``NAME=START:STOP:NUM``, ``NAME=log:...`` or ``NAME=V1,V2,...`` are written
    in ASCII (``float`` alone would take '1_0' and full-width digits).

    Raises
    ------
    CliError
        Naming the option, the axis and the token.
    """
    _, eq, spec = text.partition("=")
    if not eq:
        return  # Axis.parse says how an axis is written
    tokens = re.split(r"[:,]", spec)
    if tokens and tokens[0].strip().lower() == "log":
        tokens = tokens[1:]
    for tok in tokens:
        if tok.strip() and not _is_number(tok):
            raise CliError(f"{option} {text}: {tok.strip()!r} is not a number ({NUMBER_FORM})")


def _axes(option: str, texts: Sequence[str] | None) -> list[Any]:
    from .sweep import Axis

    out = []
    for t in texts or ():
        _check_axis_numbers(option, t)
        try:
            out.append(Axis.parse(t))
        except LasalleError as e:
            raise CliError(f"{option} {t}: {e}") from None
    return out


def _ranges(system: System, texts: Sequence[str] | None) -> dict[str, tuple[float, float]]:
    if not texts:
        return default_ranges(system)
    out = {}
    for t in texts:
        name, eq, spec = t.partition("=")
        parts = spec.split(":")
        try:
            lo, hi = (parse_number(p) for p in parts)
        except ValueError:
            raise CliError(f"--ic-range is written STATE=LOW:HIGH (e.g. q1=-3.14:3.14; {NUMBER_FORM}); "
                           f"got {t!r}") from None
        if not eq or not name:
            raise CliError(f"--ic-range is written STATE=LOW:HIGH (e.g. q1=-3.14:3.14); got {t!r}")
        out[name.strip()] = (lo, hi)
    return out


def _initial_conditions(system: System, ic_grid: Sequence[str] | None, ic_random: int | None, seed: int | None,
                        ic_range: Sequence[str] | None) -> Any:
    from .sweep import ICGrid, ICPoints, ICRandom

    base_x = np.array(system.x0())
    if ic_grid and ic_random is not None:
        raise CliError("--ic-grid and --ic-random exclude each other; got both")
    if ic_random is None and (seed is not None or ic_range):
        raise CliError("--seed and --ic-range apply to --ic-random N; got them without --ic-random")
    try:
        if ic_grid:
            return ICGrid(tuple(_axes("--ic-grid", ic_grid)), base=base_x)
        if ic_random is not None:
            return ICRandom(ic_random, 0 if seed is None else seed, _ranges(system, ic_range), base=base_x)
        return ICPoints(base_x[None, :])
    except LasalleError as e:
        raise CliError(f"{'--ic-grid' if ic_grid else '--ic-random'}: {e}") from None


def _execution(scheduler: str | None, local_cluster: int | None) -> Any:
    from .sweep import DaskCluster, InProcess, LocalDaskCluster

    if scheduler and local_cluster is not None:
        raise CliError(f"--scheduler and --local-cluster exclude each other; got --scheduler {scheduler} "
                       f"and --local-cluster {local_cluster} (LASALLE_SCHEDULER also sets --scheduler)")
    try:
        if scheduler:
            return DaskCluster(scheduler)
        if local_cluster is not None:
            return LocalDaskCluster(local_cluster)
    except LasalleError as e:
        raise CliError(f"{'--scheduler' if scheduler else '--local-cluster'}: {e}") from None
    return InProcess()


def _plot_pairs(texts: Sequence[str] | None) -> list[tuple[str, str]]:
    out = []
    for t in texts or ():
        parts = [p.strip() for p in t.split(",")]
        if len(parts) != 2 or not all(parts):
            raise CliError(f"--plot takes two axis names X,Y (e.g. k1,k2); got {t!r}")
        if parts[0] == parts[1]:
            raise CliError(f"--plot {t}: a heatmap needs two different axes X,Y (e.g. k1,Kp); got {parts[0]!r} twice")
        out.append((parts[0], parts[1]))
    return out


def _metric_names(text: str | None) -> list[str] | None:
    """The names of ``--metrics`` (None: not given, the defaults).

    Raises
    ------
    CliError
        For an empty list or an empty name (``--metrics ""``, ``a,,b``).
    """
    if text is None:
        return None
    names = [m.strip() for m in text.split(",")]
    if not any(names):
        raise CliError(f"--metrics takes a comma-separated list of metrics (e.g. settling_time,overshoot); got {text!r}; "
                       "leave the option out for the defaults")
    if not all(names):
        raise CliError(f"--metrics {text}: a metric name is empty (a stray comma?)")
    return names


def _check_initial_bound(ic_grid: Sequence[str] | None, ic_range: Sequence[str] | None, axes_ic: Sequence[Any],
                         ranges: Mapping[str, tuple[float, float]] | None) -> None:
    """Every initial state inside the divergence bound of :func:`lasalle.simulate`.

    Raises
    ------
    CliError
        Naming ``--ic-grid`` or ``--ic-range`` and the value.
    """
    bound = divergence_bound()
    for text, a in zip(ic_grid or (), axes_ic):
        worst = float(np.max(np.abs(a.values))) if len(a.values) else 0.0
        if worst > bound:
            raise CliError(f"--ic-grid {text}: an initial state must lie within |x_i| <= {bound:g}, where a run counts "
                           f"as diverged; got {a.name} = {worst:g}")
    if ic_range and ranges:
        for name, (lo, hi) in ranges.items():
            if max(abs(lo), abs(hi)) > bound:
                raise CliError(f"--ic-range {name}={lo:g}:{hi:g}: an initial state must lie within |x_i| <= {bound:g}, "
                               "where a run counts as diverged")


def _estimates(plant: Any, setting: Any, lim: Limits, *, n_gain: int, ics: Any, ic_random: int | None,
               chunk_runs: int, local_cluster: int | None, trajectories: bool, out: Path) -> None:
    """Refuse a sweep that cannot fit before anything runs: steps per run, output points, the
    memory of the initial states and of the chunks in flight, the disk of ``--trajectories``.

    Raises
    ------
    CliError
        Naming the option, the estimate and the limit.
    """
    n = plant.n_states
    width = n + plant.n_inputs + 1
    check_steps(setting, lim)
    T = output_points(setting)
    if ic_random is not None:
        # the states (N, n), one uniform draw and one coordinate column of the store at a time
        check_memory(8.0 * ic_random * (n + 2), f"--ic-random {ic_random} ({_count(ic_random)} states of {n})",
                     "draw fewer states", lim)
        n_ic = ic_random
    elif hasattr(ics, "axes"):
        n_ic = math.prod(len(a) for a in ics.axes)
    else:
        n_ic = 1
    n_runs = n_gain * n_ic
    per_chunk = max(1, min(chunk_runs, n_runs))
    flight = local_cluster or 1
    chunks = math.ceil(n_runs / per_chunk)
    # each chunk in flight: its trajectories (x, u, V) and the metrics' temporaries of as much;
    # and a few hundred bytes of bookkeeping per chunk
    need = 8.0 * flight * per_chunk * T * width * 3 + 256.0 * chunks
    check_memory(need, f"the sweep ({_count(n_runs)} runs; {flight} chunk(s) of {_count(per_chunk)} runs x "
                 f"{_count(T)} output points in flight)", "use a smaller --chunk-runs, a larger --t-step or fewer runs", lim)
    if trajectories:
        disk = 8.0 * n_runs * T * width
        folder = out
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        try:
            free = shutil.disk_usage(folder).free
        except OSError:
            return
        if disk > free:
            raise CliError(f"--trajectories stores about {disk / 1e9:.3g} GB ({_count(n_runs)} runs x {_count(T)} "
                           f"output points x {width} values, uncompressed) and {str(folder)!r} has {free / 1e9:.3g} GB "
                           "free: use a larger --t-step, fewer runs, or leave --trajectories out")


#: The settings of a sweep's identity as the command line names them.
_SETTING_OPTIONS: Mapping[str, str] = MappingProxyType({
    "system": "the system", "plant": "the plant options", "controller": "the controller options",
    "gain_axes": "--grid", "initial_conditions": "--ic-grid / --ic-random / --ic-range / --seed",
    "metrics": "--metrics", "t_final": "--t-final", "solver": "--solver / --dt / --rtol / --atol",
    "t_eval": "--t-step", "sample_period": "--sample-period", "trajectories": "--trajectories",
    "chunk_shape": "--chunk-runs", "code": "lasalle's version",
})


def _mismatch_message(message: str, t_step_given: bool) -> str:
    """A refused resume in the options' words: ``(t_final (--t-final) changed: ...``."""
    m = re.search(r"holds a different sweep \((.*?) changed:", message)
    if m is None:
        return message
    keys = [k.strip() for k in m.group(1).split(",")]
    if "t_final" in keys and "t_eval" in keys and not t_step_given:
        keys.remove("t_eval")  # the default output times follow --t-final
    named = ", ".join(f"{k} ({_SETTING_OPTIONS[k]})" if k in _SETTING_OPTIONS else k for k in keys)
    return message[:m.start(1)] + named + message[m.end(1):]


class _ProgressLines:
    """Progress for a stderr that is not a terminal (a log file, a pipe): a line every
    :data:`PROGRESS_EVERY_S` seconds, from a thread, so that a long chunk does not hold it back."""

    def __init__(self, name: str, n_runs: int) -> None:
        self.name, self.n_runs = name, n_runs
        self.chunks = self.n_chunks = 0
        self.runs = self.runs0 = -1
        self.t0 = time.perf_counter()
        self.verify: tuple[int, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="lasalle-sweep-progress", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def on_chunk(self, done: int, total: int) -> None:
        self.chunks, self.n_chunks = done, total

    def on_runs(self, done: int, total: int, unit: str) -> None:
        if unit != "runs":
            self.verify = (done, total)
            return
        if self.runs0 < 0:
            self.runs0, self.t0 = done, time.perf_counter()
        self.runs = done

    def line(self) -> str:
        """``sweep two-link: 3 of 8 chunks (96 of 256 runs), 41 runs/s, about 4 s left``."""
        if self.verify is not None:
            k, n = self.verify
            return f"sweep {self.name}: all chunks stored; verifying {k} of {_plural(n, 'gain point')}"
        if self.runs < 0:
            return f"sweep {self.name}: opening the store"
        dt = time.perf_counter() - self.t0
        done = self.runs - self.runs0
        head = (f"sweep {self.name}: {self.chunks} of {_plural(self.n_chunks, 'chunk')} "
                f"({self.runs:,} of {self.n_runs:,} runs)")
        if done <= 0 or dt <= 0:
            return f"{head}, first chunk running"
        rate = done / dt
        left = (self.n_runs - self.runs) / rate
        return f"{head}, {rate:,.0f} runs/s, about {_duration(left)} left"

    def _loop(self) -> None:
        while not self._stop.wait(PROGRESS_EVERY_S):
            print(self.line(), file=sys.stderr, flush=True)


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _run_sweep(system: System, plant: Any, controller: Any, *, grid: Sequence[str] | None, ic_grid: Sequence[str] | None,
               ic_random: int | None, seed: int | None, ic_range: Sequence[str] | None, metrics: str | None,
               out: Path, plot: Sequence[str] | None, chunk_runs: int | None, scheduler: str | None,
               local_cluster: int | None, new_store: bool, trajectories: bool, common: _Common,
               lim: Limits | None = None) -> None:
    from .sweep import DEFAULT_CHUNK_RUNS, SweepInterrupted, prepare, sweep
    from .sweep.metrics import DEFAULT_METRICS
    from .sweep.store import SweepMismatchError

    lim = limits(None) if lim is None else lim
    setting = integration(system, common)
    t_final, solver, t_eval = setting.t_final, setting.solver, setting.t_eval
    axes = _axes("--grid", grid)
    seen: dict[str, str] = {}
    for text, a in zip(grid or (), axes):
        if a.name in seen:
            raise CliError(f"--grid {a.name} is given twice ({seen[a.name]} and {text}); each axis appears once")
        seen[a.name] = text
    ics = _initial_conditions(system, ic_grid, ic_random, seed, ic_range)
    given = _metric_names(metrics)
    names = given if given is not None else [m.value for m in DEFAULT_METRICS]
    pairs = _plot_pairs(plot)
    _check_initial_bound(ic_grid, ic_range, getattr(ics, "axes", ()) if ic_grid else (),
                         getattr(ics, "ranges", None) if ic_random is not None else None)
    runs_per_chunk = DEFAULT_CHUNK_RUNS if chunk_runs is None else chunk_runs
    if runs_per_chunk < 1:
        raise CliError(f"--chunk-runs takes a run count >= 1 (default {DEFAULT_CHUNK_RUNS}); got {runs_per_chunk}")
    _estimates(plant, setting, lim, n_gain=math.prod(len(a) for a in axes), ics=ics, ic_random=ic_random,
               chunk_runs=runs_per_chunk, local_cluster=local_cluster, trajectories=trajectories, out=out)
    # the heatmaps' axes before anything runs (a bad pair is not found after the whole sweep)
    dims = [a.name for a in axes] + ([a.name for a in ics.axes] if hasattr(ics, "axes") else ["run"])
    for x, y in pairs:
        for d in (x, y):
            if d not in dims:
                raise CliError(f"--plot {x},{y}: {d!r} is not an axis of this sweep; the axes are {', '.join(dims)}")
    execution = _execution(scheduler, local_cluster)
    kw = dict(t_final=t_final, solver=solver, t_eval=t_eval, sample_period=common.sample_period,
              chunk_runs=runs_per_chunk, trajectories=trajectories)
    try:
        plan = prepare(plant, controller, axes, ics, names, **kw).plan
    except LasalleError as e:
        raise CliError(str(e)) from None
    stderr = Console(stderr=True)
    terminal = sys.stderr.isatty()
    started = time.perf_counter()
    first: list[int] = []
    columns = (TextColumn("[progress.description]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("{task.fields[rate]}"), TextColumn("left"), TimeRemainingColumn())
    bar = Progress(*columns, console=stderr, transient=False)
    task = bar.add_task(f"sweep {system.name}", total=plan.n_runs, rate="")
    tasks: dict[str, Any] = {"runs": task}
    lines = _ProgressLines(system.name, plan.n_runs)

    def progress(done: int, total: int, unit: str) -> None:
        # the bar appears once the store is open (a refused store prints only its error)
        lines.on_runs(done, total, unit)
        if not first:
            first.append(done)
            (bar.start if terminal else lines.start)()
        if not terminal:
            return
        if unit != "runs":  # the certificates: one lasalle.verify a gain point
            if unit not in tasks:
                tasks[unit] = bar.add_task("verify", total=total, rate="")
            bar.update(tasks[unit], completed=done, rate=f"{unit}")
            return
        dt = time.perf_counter() - started
        rate = (done - first[0]) / dt if dt > 0 else 0.0
        bar.update(task, completed=done, rate=f"{rate:,.0f} runs/s" if done > first[0] else "")

    def stop_progress() -> None:
        lines.stop()
        if first and terminal:
            bar.stop()

    try:
        res = sweep(plant, controller, axes, ics, names, out=out, execution=execution, new_store=new_store,
                    progress=progress, on_chunk=lines.on_chunk, **kw)
    except SweepInterrupted as e:
        stop_progress()
        typer.echo(f"Interrupted: {e}", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except SweepMismatchError as e:
        stop_progress()
        raise CliError(_mismatch_message(str(e), common.t_step is not None)) from None
    except LasalleError as e:
        stop_progress()
        raise CliError(str(e)) from None
    except OSError as e:
        stop_progress()
        raise CliError(f"cannot write the sweep store --out {str(out)!r}: {e}") from None
    except BaseException:
        stop_progress()
        raise
    stop_progress()
    written = _plots(out, pairs, ics)
    console = base._console()
    resumed = f", {res.resumed} resumed from the store" if res.resumed else ""
    console.print(escape(f"wrote {out} ({_plural(res.n_runs, 'run')} in {_plural(res.n_chunks, 'chunk')}: "
                         f"{res.computed} computed{resumed}; {res.seconds:.1f} s in all)"))
    for f in written:
        console.print(escape(f"wrote {f}"))


def _plots(out: Path, pairs: Sequence[tuple[str, str]], ics: Any) -> list[Path]:
    """Heatmaps of every metric over each pair, and the basin map of a 2-D initial-state grid."""
    if not pairs and not (hasattr(ics, "axes") and len(ics.axes) >= 2):
        return []
    import xarray as xr

    from .plots import save_figure
    from .plots.sweep import plot_basin, plot_heatmap

    ds = xr.open_zarr(out)
    files = []
    try:
        for x, y in pairs:
            for var in ds.data_vars:
                if var == "status" or x not in ds[var].dims or y not in ds[var].dims:
                    continue
                files.append(save_figure(plot_heatmap(ds, str(var), x, y), out / "plots" / f"{var}_{x}_{y}.png"))
        if hasattr(ics, "axes") and len(ics.axes) >= 2 and "settling_time" in ds:
            a, b = ics.axes[0].name, ics.axes[1].name
            files.append(save_figure(plot_basin(ds, a, b), out / "plots" / f"basin_{a}_{b}.png"))
    except OSError as e:
        raise CliError(f"cannot write the figures: {e}") from None
    return files


def sweep_command(system: System) -> Any:
    """``lasalle sweep SYSTEM``: the system's plant and controller options (fixed values for all runs),
    its integration options, the axes and the execution options."""

    def handler(**kw: Any) -> None:
        lim = limits(kw["max_memory"], kw["max_steps"])
        plant, controller, _ = build_system(system, kw)
        common = _Common(kw["out"], None, *(kw[n] for n, _ in INTEGRATION_OPTIONS))
        _run_sweep(system, plant, controller, grid=kw["grid"], ic_grid=kw["ic_grid"], ic_random=kw["ic_random"],
                   seed=kw["seed"], ic_range=kw["ic_range"], metrics=kw["metrics"], out=kw["out"], plot=kw["plot"],
                   chunk_runs=kw["chunk_runs"], scheduler=kw["scheduler"], local_cluster=kw["local_cluster"],
                   new_store=kw["new_store"], trajectories=kw["trajectories"], common=common, lim=lim)

    initial = {o.field for o in edge_options(system) if o.kind == "initial"}
    own = [(n, a) for n, a in system_annotations(system) if n not in initial]
    fields = [
        ("out", OutDir, inspect.Parameter.empty), ("grid", Grid), ("ic_grid", IcGrid), ("ic_random", IcRandom),
        ("seed", Seed), ("ic_range", IcRange), ("metrics", Metrics), ("plot", PlotAxes), *own,
        *INTEGRATION_OPTIONS, *LIMIT_OPTIONS, ("chunk_runs", ChunkRuns), ("scheduler", Scheduler),
        ("local_cluster", LocalCluster),
        ("new_store", NewStore, False), ("trajectories", Trajectories, False),
    ]
    names = ", ".join(p.name for p in (*system.controller.parameters(), *system.plant.parameters()))
    doc = f"{system.title()}; axes e.g. {names}; {', '.join(system.plant.state_names)}."
    return make_command(fields, handler, doc)
