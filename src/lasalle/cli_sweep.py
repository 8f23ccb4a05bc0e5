"""``lasalle sweep``: gain x initial-condition sweeps from the command line.

::

    lasalle sweep two-link --grid k1=0.25:4:16 --grid Kp=log:1:100:16 \\
        --ic-grid q1=-3.14:3.14:64 --ic-grid q2=-3.14:3.14:64 \\
        --metrics settling_time,overshoot,peak_u,chattering,certificate --out DIR --plot k1,Kp

Each system has the plant and controller options of ``lasalle simulate`` (fixed values for all
runs) and its integration options.  The store in ``DIR`` opens with ``xarray.open_zarr(DIR)``;
figures go to ``DIR/plots/``.  The same command resumes an interrupted sweep; exit status 0
done, 2 bad input (or a store of a different sweep), 130 interrupted (Ctrl-C: resumable).
"""

from __future__ import annotations

import inspect
import math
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
    INTEGRATION_OPTIONS, CliError, _Common, _opt, build_system, integration, make_command, system_annotations,
)
from .declare.edge import edge_options
from .declare.registry import System, discover
from .errors import LasalleError

#: Exit status of an interrupted sweep (Ctrl-C), as shells use for SIGINT.
EXIT_INTERRUPTED = 130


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


def _axes(option: str, texts: Sequence[str] | None) -> list[Any]:
    from .sweep import Axis

    out = []
    for t in texts or ():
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
            lo, hi = (float(p) for p in parts)
        except ValueError:
            raise CliError(f"--ic-range is written STATE=LOW:HIGH (e.g. q1=-3.14:3.14); got {t!r}") from None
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
        out.append((parts[0], parts[1]))
    return out


def _run_sweep(system: System, plant: Any, controller: Any, *, grid: Sequence[str] | None, ic_grid: Sequence[str] | None,
               ic_random: int | None, seed: int | None, ic_range: Sequence[str] | None, metrics: str | None,
               out: Path, plot: Sequence[str] | None, chunk_runs: int | None, scheduler: str | None,
               local_cluster: int | None, new_store: bool, trajectories: bool, common: _Common) -> None:
    from .sweep import DEFAULT_CHUNK_RUNS, SweepInterrupted, prepare, sweep
    from .sweep.metrics import DEFAULT_METRICS

    setting = integration(system, common)
    t_final, solver, t_eval = setting.t_final, setting.solver, setting.t_eval
    axes = _axes("--grid", grid)
    ics = _initial_conditions(system, ic_grid, ic_random, seed, ic_range)
    names = [m.strip() for m in metrics.split(",")] if metrics else [m.value for m in DEFAULT_METRICS]
    pairs = _plot_pairs(plot)
    execution = _execution(scheduler, local_cluster)
    kw = dict(t_final=t_final, solver=solver, t_eval=t_eval, sample_period=common.sample_period,
              chunk_runs=DEFAULT_CHUNK_RUNS if chunk_runs is None else chunk_runs, trajectories=trajectories)
    try:
        plan = prepare(plant, controller, axes, ics, names, **kw).plan
    except LasalleError as e:
        raise CliError(str(e)) from None
    dims = [a.name for a in axes] + ([a.name for a in ics.axes] if hasattr(ics, "axes") else ["run"])
    for x, y in pairs:
        for d in (x, y):
            if d not in dims:
                raise CliError(f"--plot {x},{y}: {d!r} is not an axis of this sweep; the axes are {', '.join(dims)}")
    stderr = Console(stderr=True)
    started = time.perf_counter()
    first: list[int] = []
    columns = (TextColumn("[progress.description]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("{task.fields[rate]}"), TextColumn("left"), TimeRemainingColumn())
    bar = Progress(*columns, console=stderr, transient=False)
    task = bar.add_task(f"sweep {system.name}", total=plan.n_runs, rate="")
    tasks: dict[str, Any] = {"runs": task}

    def progress(done: int, total: int, unit: str) -> None:
        # the bar appears once the store is open (a refused store prints only its error)
        if not first:
            first.append(done)
            bar.start()
        if unit != "runs":  # the certificates: one lasalle.verify a gain point
            if unit not in tasks:
                tasks[unit] = bar.add_task("verify", total=total, rate="")
            bar.update(tasks[unit], completed=done, rate=f"{unit}")
            return
        dt = time.perf_counter() - started
        rate = (done - first[0]) / dt if dt > 0 else 0.0
        bar.update(task, completed=done, rate=f"{rate:,.0f} runs/s" if done > first[0] else "")

    try:
        res = sweep(plant, controller, axes, ics, names, out=out, execution=execution, new_store=new_store,
                    progress=progress, **kw)
    except SweepInterrupted as e:
        if first:
            bar.stop()
        typer.echo(f"Interrupted: {e}", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except LasalleError as e:
        if first:
            bar.stop()
        raise CliError(str(e)) from None
    bar.stop()
    written = _plots(out, pairs, ics)
    console = base._console()
    resumed = f", {res.resumed} resumed from the store" if res.resumed else ""
    console.print(escape(f"wrote {out} ({res.n_runs} runs in {res.n_chunks} chunks: {res.computed} computed{resumed}; "
                         f"{res.seconds:.1f} s in all)"))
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
        plant, controller, _ = build_system(system, kw)
        common = _Common(kw["out"], None, *(kw[n] for n, _ in INTEGRATION_OPTIONS))
        _run_sweep(system, plant, controller, grid=kw["grid"], ic_grid=kw["ic_grid"], ic_random=kw["ic_random"],
                   seed=kw["seed"], ic_range=kw["ic_range"], metrics=kw["metrics"], out=kw["out"], plot=kw["plot"],
                   chunk_runs=kw["chunk_runs"], scheduler=kw["scheduler"], local_cluster=kw["local_cluster"],
                   new_store=kw["new_store"], trajectories=kw["trajectories"], common=common)

    initial = {o.field for o in edge_options(system) if o.kind == "initial"}
    own = [(n, a) for n, a in system_annotations(system) if n not in initial]
    fields = [
        ("out", OutDir, inspect.Parameter.empty), ("grid", Grid), ("ic_grid", IcGrid), ("ic_random", IcRandom),
        ("seed", Seed), ("ic_range", IcRange), ("metrics", Metrics), ("plot", PlotAxes), *own,
        *INTEGRATION_OPTIONS, ("chunk_runs", ChunkRuns), ("scheduler", Scheduler), ("local_cluster", LocalCluster),
        ("new_store", NewStore, False), ("trajectories", Trajectories, False),
    ]
    names = ", ".join(p.name for p in (*system.controller.parameters(), *system.plant.parameters()))
    doc = f"{system.title()}; axes e.g. {names}; {', '.join(system.plant.state_names)}."
    return make_command(fields, handler, doc)
