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

import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any, Optional

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from .errors import LasalleError
from .report import cases as C

# The group, its table of commands and register() come before the import of lasalle.cli: that
# module imports this one at its end and calls register(); when this module is imported first,
# lasalle.cli runs (and calls register) in the middle of this import, and Typer only reads the
# group's commands later, when the command line is parsed.
sweep_app = typer.Typer(
    help="Sweep gains x initial conditions through the batched simulator; metrics into a resumable Zarr store.",
    no_args_is_help=True,
    rich_markup_mode="rich",
)
_COMMANDS: dict[str, Any] = {}
#: The sub-commands of ``lasalle sweep`` by system name (filled once, as this module loads).
SWEEP_COMMANDS: Mapping[str, Any] = MappingProxyType(_COMMANDS)


def register(app: typer.Typer, groups: Mapping[str, Mapping[str, Any]]) -> Mapping[str, Mapping[str, Any]]:
    """Add the ``sweep`` group to the root ``app``; return ``groups`` with ``sweep`` added.

    ``groups`` is :data:`lasalle.cli.GROUP_COMMANDS`, the groups whose arguments the
    pre-pass checks (so that ``--kp 10 20`` and ``--q-ref 0.4 0`` take their numbers as in
    ``lasalle simulate``); cli.py rebinds it to the result.
    """
    app.add_typer(sweep_app, name="sweep")
    return MappingProxyType({**groups, "sweep": SWEEP_COMMANDS})


from . import cli as base  # noqa: E402
from .cli import (  # noqa: E402
    AttJ, AttK1, AttK2, AttKinematics, AttLaw, AttShadow, ArmDamping, ArmG, ArmK1, ArmKp, ArmL1, ArmL2, ArmM1,
    ArmM2, ArmQRef, Atol, BsK, BsLaw, BsP1, BsP3, BsQRef, CliError, Dt, Rtol, SamplePeriod, SolverOpt, TFinal, TStep,
    _Common, _opt, _make_solver, _t_eval, _t_final, rigid_body_system, scalar_arm_system, two_link_system,
)

#: Exit status of an interrupted sweep (Ctrl-C), as shells use for SIGINT.
EXIT_INTERRUPTED = 130

#: Base initial state of each system: the states not on an --ic-grid / --ic-range.
BASE_STATES: Mapping[str, tuple[float, ...]] = MappingProxyType({
    "two-link": (*C.TWO_LINK_Q0, *C.TWO_LINK_DQ0),
    "scalar-arm": (C.SCALAR_ARM_Q0, C.SCALAR_ARM_DQ0, C.SCALAR_ARM_XI0),
    "rigid-body": (*C.RIGID_BODY_RHO0, *C.RIGID_BODY_OMEGA0),
})

#: The box of --ic-random when no --ic-range is given.
DEFAULT_RANGES: Mapping[str, Mapping[str, tuple[float, float]]] = MappingProxyType({
    "two-link": {"q1": (-math.pi, math.pi), "q2": (-math.pi, math.pi)},
    "scalar-arm": {"q": (-math.pi, math.pi)},
    "rigid-body": {"rho1": (-1.0, 1.0), "rho2": (-1.0, 1.0), "rho3": (-1.0, 1.0)},
})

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
    _opt("--ic-range", "Box of --ic-random, STATE=LOW:HIGH, repeatable (default: angles in [-pi, pi], "
         "rigid body rho in [-1, 1]^3).", _SWEEP, "STATE=LOW:HIGH"),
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


def _ranges(system: str, texts: Sequence[str] | None) -> dict[str, tuple[float, float]]:
    if not texts:
        return dict(DEFAULT_RANGES[system])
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


def _initial_conditions(system: str, ic_grid: Sequence[str] | None, ic_random: int | None, seed: int | None,
                        ic_range: Sequence[str] | None) -> Any:
    from .sweep import ICGrid, ICPoints, ICRandom

    base_x = np.array(BASE_STATES[system])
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


def _run_sweep(system: str, plant: Any, controller: Any, *, grid: Sequence[str] | None, ic_grid: Sequence[str] | None,
               ic_random: int | None, seed: int | None, ic_range: Sequence[str] | None, metrics: str | None,
               out: Path, plot: Sequence[str] | None, chunk_runs: int | None, scheduler: str | None,
               local_cluster: int | None, new_store: bool, trajectories: bool, common: _Common) -> None:
    from .sweep import DEFAULT_CHUNK_RUNS, SweepInterrupted, prepare, sweep
    from .sweep.metrics import DEFAULT_METRICS

    t_final = _t_final(system, common)
    solver = _make_solver(common, t_final)
    t_eval = _t_eval(common, t_final)
    if common.sample_period is not None and not common.sample_period > 0:
        raise CliError(f"--sample-period must be > 0 [s]; got {common.sample_period:g}")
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
    task = bar.add_task(f"sweep {system}", total=plan.n_runs, rate="")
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


def _common(out: Path, t_final: float | None, solver: Any, dt: float | None, rtol: float | None, atol: float | None,
            sample_period: float | None, t_step: float | None) -> _Common:
    return _Common(out, None, t_final, solver, dt, rtol, atol, sample_period, t_step)


@sweep_app.command("two-link")
def sweep_two_link(
    out: OutDir,
    grid: Grid = None,
    ic_grid: IcGrid = None,
    ic_random: IcRandom = None,
    seed: Seed = None,
    ic_range: IcRange = None,
    metrics: Metrics = None,
    plot: PlotAxes = None,
    kp: ArmKp = None,
    k1: ArmK1 = None,
    q_ref: ArmQRef = None,
    damping: ArmDamping = None,
    m1: ArmM1 = None,
    m2: ArmM2 = None,
    l1: ArmL1 = None,
    l2: ArmL2 = None,
    g: ArmG = None,
    t_final: TFinal = None,
    solver: SolverOpt = None,
    dt: Dt = None,
    rtol: Rtol = None,
    atol: Atol = None,
    sample_period: SamplePeriod = None,
    t_step: TStep = None,
    chunk_runs: ChunkRuns = None,
    scheduler: Scheduler = None,
    local_cluster: LocalCluster = None,
    new_store: NewStore = False,
    trajectories: Trajectories = False,
) -> None:
    """Two-link arm under u = g(q) - Kp (q - q_ref) - k1 tanh(dq); axes e.g. k1, Kp, D, m2, q_ref1; q1, q2, dq1, dq2."""
    plant, controller = two_link_system(kp, k1, q_ref, damping, m1, m2, l1, l2, g)
    _run_sweep("two-link", plant, controller, grid=grid, ic_grid=ic_grid, ic_random=ic_random, seed=seed,
               ic_range=ic_range, metrics=metrics, out=out, plot=plot, chunk_runs=chunk_runs, scheduler=scheduler,
               local_cluster=local_cluster, new_store=new_store, trajectories=trajectories,
               common=_common(out, t_final, solver, dt, rtol, atol, sample_period, t_step))


@sweep_app.command("scalar-arm")
def sweep_scalar_arm(
    out: OutDir,
    grid: Grid = None,
    ic_grid: IcGrid = None,
    ic_random: IcRandom = None,
    seed: Seed = None,
    ic_range: IcRange = None,
    metrics: Metrics = None,
    plot: PlotAxes = None,
    law: BsLaw = None,
    k: BsK = None,
    q_ref: BsQRef = None,
    p1: BsP1 = None,
    p3: BsP3 = None,
    t_final: TFinal = None,
    solver: SolverOpt = None,
    dt: Dt = None,
    rtol: Rtol = None,
    atol: Atol = None,
    sample_period: SamplePeriod = None,
    t_step: TStep = None,
    chunk_runs: ChunkRuns = None,
    scheduler: Scheduler = None,
    local_cluster: LocalCluster = None,
    new_store: NewStore = False,
    trajectories: Trajectories = False,
) -> None:
    """Scalar arm with integrator under backstepping; axes e.g. k, q_ref, p1, p3; q, dq, xi."""
    plant, controller = scalar_arm_system(law, k, q_ref, p1, p3)
    _run_sweep("scalar-arm", plant, controller, grid=grid, ic_grid=ic_grid, ic_random=ic_random, seed=seed,
               ic_range=ic_range, metrics=metrics, out=out, plot=plot, chunk_runs=chunk_runs, scheduler=scheduler,
               local_cluster=local_cluster, new_store=new_store, trajectories=trajectories,
               common=_common(out, t_final, solver, dt, rtol, atol, sample_period, t_step))


@sweep_app.command("rigid-body")
def sweep_rigid_body(
    out: OutDir,
    grid: Grid = None,
    ic_grid: IcGrid = None,
    ic_random: IcRandom = None,
    seed: Seed = None,
    ic_range: IcRange = None,
    metrics: Metrics = None,
    plot: PlotAxes = None,
    k1: AttK1 = None,
    k2: AttK2 = None,
    attitude_law: AttLaw = None,
    kinematics: AttKinematics = None,
    shadow: AttShadow = None,
    j: AttJ = None,
    t_final: TFinal = None,
    solver: SolverOpt = None,
    dt: Dt = None,
    rtol: Rtol = None,
    atol: Atol = None,
    sample_period: SamplePeriod = None,
    t_step: TStep = None,
    chunk_runs: ChunkRuns = None,
    scheduler: Scheduler = None,
    local_cluster: LocalCluster = None,
    new_store: NewStore = False,
    trajectories: Trajectories = False,
) -> None:
    """Rigid-body attitude under passivity feedback; axes e.g. k1, k2, J; rho1..3, omega1..3."""
    plant, controller = rigid_body_system(k1, k2, attitude_law, kinematics, shadow, j)
    _run_sweep("rigid-body", plant, controller, grid=grid, ic_grid=ic_grid, ic_random=ic_random, seed=seed,
               ic_range=ic_range, metrics=metrics, out=out, plot=plot, chunk_runs=chunk_runs, scheduler=scheduler,
               local_cluster=local_cluster, new_store=new_store, trajectories=trajectories,
               common=_common(out, t_final, solver, dt, rtol, atol, sample_period, t_step))


_COMMANDS.update({"two-link": sweep_two_link, "scalar-arm": sweep_scalar_arm, "rigid-body": sweep_rigid_body})
