"""The command line: the one place where strings become objects.

::

    lasalle simulate two-link   [options] --out FILE.csv [--plot FILE.png]
    lasalle simulate scalar-arm [options] --out FILE.csv [--plot FILE.png]
    lasalle simulate rigid-body [options] --out FILE.csv [--plot FILE.png]
    lasalle verify two-link|scalar-arm|rigid-body [plant and controller options] [--json FILE] [--plot FILE.png]
    lasalle report --out DIR
    lasalle --version

Each system is its own sub-command with only the options that mean something for it, so that
``--q0`` takes two numbers for the two-link arm and one for the scalar arm.  Initial-condition
options (``--q0``, ``--dq0``, ``--xi0``, ``--rho0``, ``--omega0``) repeat: one run per
occurrence, an option given once applies to every run.

``lasalle verify`` takes the plant and controller options of ``lasalle simulate`` (not the
initial conditions or the integration options) and exits with 0 when the certificate is
proven, 1 when it is refuted or unknown.

Exit status: 0 success; 2 bad input, with one line on stderr naming the option, what it expects
and what it got; 3 a run did not reach ``--t-final`` (it diverged, or the adaptive solver gave
up): the summary says which run and when, and the CSV holds only its finite rows.

Typer cannot declare a repeatable option with several values (``--q0 A B --q0 C D``), so a
short pre-pass over the arguments (:func:`preflight`) checks the count, numeric form and
finiteness of every numeric option's values, joins the values of each multi-number option into
one token, and only then hands the arguments to Typer.
"""

from __future__ import annotations

import difflib
import enum
import math
import sys
import typing
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any, NoReturn, Optional

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from typer.core import TyperGroup

from . import __version__
from .controllers import AttitudeLaw, BacksteppingLaw, BacksteppingScalarArm, PassivityArm, PassivityAttitude
from .errors import LasalleError
from .kinematics import KINEMATICS, MRP
from .plants import RigidBody, ScalarArm, TwoLinkArm
from .report import cases as C
from .report.summary import error_measure, summarize
from .sim import RK4, Dopri5, Euler, Status, Trajectory, simulate

#: Exit statuses.
EXIT_OK, EXIT_USAGE, EXIT_RUN_FAILED = 0, 2, 3
#: Exit status of ``lasalle verify`` when the certificate is refuted or unknown.
EXIT_NOT_CERTIFIED = 1

#: Most output samples per run that ``--t-step`` may ask for.
MAX_OUTPUT_POINTS = 10_000_000

#: Figure formats accepted by ``--plot``.
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


class SolverName(enum.StrEnum):
    """``--solver`` choices."""

    EULER = "euler"
    RK4 = "rk4"
    DOPRI5 = "dopri5"


#: Solver classes by their CLI name.
SOLVERS = MappingProxyType({SolverName.EULER: Euler, SolverName.RK4: RK4, SolverName.DOPRI5: Dopri5})

#: ``--kinematics`` choices: the names of :data:`lasalle.kinematics.KINEMATICS`.
KinematicsName = enum.StrEnum("KinematicsName", {name.upper(): name for name in KINEMATICS})


class CliError(Exception):
    """Bad command-line input: printed as one ``Error: ...`` line, exit status 2."""


@dataclass(frozen=True)
class VectorOption:
    """A numeric option of fixed arity, as the pre-pass checks it."""

    arity: int
    meaning: str  #: the values in order, with units
    repeatable: bool


#: The numeric options with a fixed count of values, per system.  Those with arity > 1 are
#: declared to Typer as strings and receive the values joined by the pre-pass.
VECTOR_OPTIONS: Mapping[str, Mapping[str, VectorOption]] = MappingProxyType({
    "two-link": {
        "--q0": VectorOption(2, "q1 q2 [rad]", True),
        "--dq0": VectorOption(2, "dq1 dq2 [rad/s]", True),
        "--kp": VectorOption(2, "the diagonal Kp11 Kp22 [N m/rad]", False),
        "--q-ref": VectorOption(2, "q1 q2 [rad]", False),
    },
    "scalar-arm": {
        "--q0": VectorOption(1, "q [rad]", True),
        "--dq0": VectorOption(1, "dq [rad/s]", True),
        "--xi0": VectorOption(1, "xi [N m]", True),
        "--q-ref": VectorOption(1, "q [rad]", False),
    },
    "rigid-body": {
        "--rho0": VectorOption(3, "rho1 rho2 rho3 [-]", True),
        "--omega0": VectorOption(3, "omega1 omega2 omega3 [rad/s]", True),
        "--j": VectorOption(9, "J11 J12 J13 J21 J22 J23 J31 J32 J33, row by row [kg m^2]", False),
    },
})


# ---------------------------------------------------------------------------------------------
# Pre-pass and error handling
# ---------------------------------------------------------------------------------------------
def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _given(values: Sequence[str]) -> str:
    return "nothing" if not values else repr(" ".join(values))


def _option_table(cmd: Any) -> dict[str, Any]:
    table = {}
    for p in cmd.params:
        for name in (*getattr(p, "opts", ()), *getattr(p, "secondary_opts", ())):
            if name.startswith("--"):
                table[name] = p
    return table


def _numeric_parameters(func: Any) -> set[str]:
    """Names of ``func``'s parameters annotated with float (alone, optional or in a list)."""

    def has_float(hint: Any) -> bool:
        return hint is float or any(has_float(a) for a in typing.get_args(hint))

    return {name for name, hint in typing.get_type_hints(func).items() if has_float(hint)}


def preflight(root: Any, args: Sequence[str]) -> list[str]:
    """Check and normalise the arguments of ``lasalle simulate|verify SYSTEM ...`` before Typer parses them.

    For every option: it must belong to the system (``--kp`` is not a rigid-body option), a
    numeric option must be followed by exactly its count of finite numbers, and an option
    that does not repeat must appear once, and unknown options are reported with the nearest
    names.  The values of multi-number options are joined into one token.  Other commands and
    ``--help`` pass through unchanged.

    Raises
    ------
    CliError
        With one line naming the option, what it expects and what it got.
    """
    args = list(args)
    if len(args) < 2 or args[0] not in GROUP_COMMANDS:
        return args
    where = args[0]
    group = getattr(root, "commands", {}).get(where)
    systems = getattr(group, "commands", {})
    commands = GROUP_COMMANDS[where]
    system = args[1]
    if system not in systems or any(a in ("--help", "-h") for a in args[2:]):
        return args
    options = _option_table(systems[system])
    vectors = VECTOR_OPTIONS.get(system, {})
    numeric_names = _numeric_parameters(commands[system]) if system in commands else set()
    counts: Counter[str] = Counter()
    first_name: dict[str, str] = {}
    out = args[:2]
    rest = args[2:]
    i = 0
    while i < len(rest):
        tok = rest[i]
        if tok == "--":
            out.extend(rest[i:])
            break
        if not tok.startswith("--"):
            raise CliError(
                f"lasalle {where} {system} takes no positional arguments; got {tok!r} "
                "(every input is an option, e.g. --q0 ...)"
            )
        name, has_inline, inline = tok.partition("=")
        param = options.get(name)
        if param is None:
            owners = [s for s, cmd in systems.items() if s != system and name in _option_table(cmd)]
            if owners:
                raise CliError(
                    f"{name} does not apply to {system}: it is an option of {' and '.join(owners)} "
                    f"(see 'lasalle {where} {system} --help' for the options of {system})"
                )
            near = difflib.get_close_matches(name, sorted(options), n=3)
            hint = f"did you mean {' or '.join(near)}? " if near else ""
            raise CliError(
                f"{name} is not an option of lasalle {where} {system}; {hint}"
                f"(see 'lasalle {where} {system} --help')"
            )
        counts[param.name] += 1
        first_name.setdefault(param.name, name)
        values = [inline] if has_inline else []
        j = i + 1
        while j < len(rest) and not rest[j].startswith("--"):
            values.append(rest[j])
            j += 1
        vec = vectors.get(name)
        numeric = vec is not None or param.name in numeric_names
        expected = vec.arity if vec is not None else (0 if getattr(param, "is_flag", False) else param.nargs)
        if len(values) != expected or (numeric and not all(_is_number(v) for v in values)):
            what = "number" if numeric else "value"
            meaning = f" ({vec.meaning})" if vec is not None else ""
            if expected == 0:
                raise CliError(f"{name} is a flag and takes no value; got {_given(values)}")
            raise CliError(
                f"{name} takes {_plural(expected, what)} for {system}{meaning}; "
                f"got {_plural(len(values), 'value')}: {_given(values)}"
            )
        if numeric and not all(math.isfinite(float(v)) for v in values):
            raise CliError(f"{name} takes finite numbers; got {_given(values)}")
        if vec is not None and vec.arity > 1:
            out += [name, " ".join(values)]
        else:
            out += [tok] + (values if not has_inline else [])
        i = j
    for pname, n in counts.items():
        p = next(q for q in systems[system].params if q.name == pname)
        if n > 1 and not getattr(p, "multiple", False):
            raise CliError(
                f"{first_name[pname]} was given {n} times; it takes one value for all runs "
                "(only the initial-condition options repeat, one run per occurrence)"
            )
    return out


def _click_exception_class() -> type[BaseException]:
    """Click's ``ClickException`` (bundled in recent Typer, a dependency in older ones)."""
    return next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


_ClickException = _click_exception_class()


def _fail(message: str, code: int = EXIT_USAGE) -> NoReturn:
    typer.echo("Error: " + " ".join(str(message).split()), err=True)
    sys.exit(code)


class LasalleGroup(TyperGroup):
    """The root command: runs :func:`preflight`, prints any usage error as one line."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):  # noqa: D102
        argv = list(sys.argv[1:] if args is None else args)
        if not standalone_mode:
            return super().main(argv, prog_name, complete_var, standalone_mode, **extra)
        try:
            argv = preflight(self, argv)
            rv = super().main(argv, prog_name, complete_var, False, **extra)
        except CliError as e:
            _fail(str(e))
        except _ClickException as e:  # type: ignore[misc]
            if type(e).__name__ == "NoArgsIsHelpError":
                e.show()  # type: ignore[attr-defined]
                sys.exit(e.exit_code)  # type: ignore[attr-defined]
            ctx = getattr(e, "ctx", None)
            where = f"{ctx.command_path}: " if ctx is not None and ctx.command_path else ""
            _fail(where + e.format_message(), e.exit_code)  # type: ignore[attr-defined]
        except typer.Abort:
            typer.echo("Aborted.", err=True)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else EXIT_OK)


# ---------------------------------------------------------------------------------------------
# From strings to objects
# ---------------------------------------------------------------------------------------------
def _vector(option: str, text: str, arity: int) -> tuple[float, ...]:
    parts = text.replace(",", " ").split()
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise CliError(f"{option} takes {_plural(arity, 'number')}; got {text!r}") from None
    if len(values) != arity or not all(math.isfinite(v) for v in values):
        raise CliError(f"{option} takes {_plural(arity, 'finite number')}; got {text!r}")
    return values


def _fmt(values: Sequence[float]) -> str:
    return " ".join(f"{v:g}" for v in values)


def _g(value: Any) -> str:
    """A scalar option's value as typed back to the user ('' when not given)."""
    if value is None:
        return ""
    return f"{value:g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class _Given:
    """An option as the user wrote it, to name it in an error about a dataclass field."""

    option: str
    text: str = ""

    def label(self) -> str:
        return f"{self.option} {self.text}".strip()


def _build(cls: Any, fields: Mapping[str, _Given], /, *args: Any, **kwargs: Any) -> Any:
    """``cls(**kwargs)``; a LasalleError is re-raised naming the option of the field it is about."""
    try:
        return cls(*args, **kwargs)
    except LasalleError as e:
        raise CliError(_name_option(str(e), fields)) from None


def _name_option(message: str, fields: Mapping[str, _Given]) -> str:
    field = message.split(" ", 1)[0]
    given = fields.get(field)
    return f"invalid {given.label()}: {message}" if given is not None else message


def _check_positive(option: str, value: float | None, unit: str) -> None:
    if value is not None and not value > 0:
        raise CliError(f"{option} must be > 0 [{unit}]; got {value:g}")


def _check_at_most_t_final(option: str, value: float | None, t_final: float) -> None:
    if value is not None and value > t_final:
        raise CliError(f"{option} must be <= --t-final = {t_final:g} s; got {value:g}")


@dataclass(frozen=True)
class _Common:
    """The options every system shares."""

    out: Path
    plot: Path | None
    t_final: float | None
    solver: SolverName | None
    dt: float | None
    rtol: float | None
    atol: float | None
    sample_period: float | None
    t_step: float | None


def _t_final(system: str, common: _Common) -> float:
    t_final = C.T_FINAL[system] if common.t_final is None else common.t_final
    _check_positive("--t-final", t_final, "s")
    return t_final


def _make_solver(common: _Common, t_final: float) -> Euler | RK4 | Dopri5:
    name = SolverName.DOPRI5 if common.solver is None else common.solver
    if name in (SolverName.EULER, SolverName.RK4):
        for opt, v in (("--rtol", common.rtol), ("--atol", common.atol)):
            if v is not None:
                raise CliError(
                    f"{opt} applies to --solver dopri5 (error-controlled steps); --solver {name} "
                    f"takes a fixed step --dt; got {opt} {v:g}"
                )
        if common.dt is None:
            raise CliError(f"--solver {name} needs --dt, its fixed step [s] (e.g. --dt 0.001); got no --dt")
        _check_positive("--dt", common.dt, "s")
        _check_at_most_t_final("--dt", common.dt, t_final)
        return SOLVERS[name](dt=common.dt)
    if common.dt is not None:
        default = " (the default)" if common.solver is None else ""
        raise CliError(
            f"--dt applies to --solver euler or rk4 (fixed step); the solver is dopri5{default}, which "
            f"chooses its steps from --rtol/--atol; got --dt {common.dt:g}"
        )
    _check_positive("--rtol", common.rtol, "-")
    _check_positive("--atol", common.atol, "-")
    kwargs = {k: v for k, v in (("rtol", common.rtol), ("atol", common.atol)) if v is not None}
    fields = {k: _Given(f"--{k}", f"{v:g}") for k, v in kwargs.items()}
    return _build(Dopri5, fields, **kwargs)


def _t_eval(common: _Common, t_final: float) -> np.ndarray | None:
    if common.t_step is None:
        return None
    _check_positive("--t-step", common.t_step, "s")
    _check_at_most_t_final("--t-step", common.t_step, t_final)
    n = int(math.floor(t_final / common.t_step * (1.0 + 1e-12)))
    if n + 1 > MAX_OUTPUT_POINTS:
        raise CliError(
            f"--t-step {common.t_step:g} asks for {n + 1} output points per run; at most "
            f"{MAX_OUTPUT_POINTS} are allowed (use a larger --t-step)"
        )
    grid = np.minimum(np.arange(n + 1) * common.t_step, t_final)
    if t_final - grid[-1] > 1e-9 * common.t_step:
        grid = np.append(grid, t_final)
    else:
        grid[-1] = t_final
    return grid


def initial_states(parts: Sequence[tuple[str, Sequence[tuple[float, ...]] | None, tuple[float, ...]]]) -> np.ndarray:
    """Stack repeated initial-condition options into ``x0 (B, n)``.

    Parameters
    ----------
    parts : sequence of (option, values or None, default)
        In state order; ``values`` holds one tuple per occurrence of the option.

    The run count ``B`` is the largest occurrence count; an option given once (or not at all,
    which means its default) applies to every run.

    Raises
    ------
    CliError
        If two options are given more than once with different counts.
    """
    counts = {opt: len(v) for opt, v, _ in parts if v}
    B = max(counts.values(), default=1)
    for opt, n in counts.items():
        if n not in (1, B):
            longest = next(o for o, m in counts.items() if m == B)
            raise CliError(
                f"{opt} was given {n} times but {longest} {B} times; give each initial-condition option "
                f"once (it then applies to every run) or once per run ({B} times)"
            )
    cols = []
    for _, values, default in parts:
        rows = [default] if not values else list(values)
        cols.append(np.array(rows * B if len(rows) == 1 else rows, dtype=np.float64))
    return np.concatenate(cols, axis=1)


def _check_outputs(common: _Common) -> None:
    if common.plot is not None and common.plot.suffix.lower() not in PLOT_SUFFIXES:
        raise CliError(f"--plot takes a file ending in {', '.join(PLOT_SUFFIXES)}; got {str(common.plot)!r}")
    if common.out.exists() and common.out.is_dir():
        raise CliError(f"--out takes a CSV file path; got the folder {str(common.out)!r}")


def _run(system: str, plant: Any, controller: Any, x0: np.ndarray, common: _Common) -> None:
    """Validate the shared options, simulate, write the CSV (and plot), print the summary."""
    _check_outputs(common)
    t_final = _t_final(system, common)
    solver = _make_solver(common, t_final)
    t_eval = _t_eval(common, t_final)
    _check_positive("--sample-period", common.sample_period, "s")
    _check_at_most_t_final("--sample-period", common.sample_period, t_final)
    fields = {
        "t_final": _Given("--t-final", f"{t_final:g}"),
        "dt": _Given("--dt", _g(common.dt)),
        "sample_period": _Given("--sample-period", _g(common.sample_period)),
        "t_eval": _Given("--t-step", _g(common.t_step)),
    }
    stderr = Console(stderr=True)
    with stderr.status(f"simulating {_plural(x0.shape[0], 'run')} of {system} ..."):
        traj = _build(
            simulate, fields, plant, controller, x0, t_final, solver=solver, t_eval=t_eval,
            sample_period=common.sample_period,
        )
    try:
        traj.to_csv(common.out)
        if common.plot is not None:
            from .plots import plot_trajectory, save_figure

            save_figure(plot_trajectory(traj), common.plot)
    except OSError as e:
        raise CliError(f"cannot write the output: {e}") from None
    _print_summary(system, traj, x0, common)
    failed = [s for s in summarize(traj) if s.status is not Status.OK]
    for s in failed:
        typer.echo(
            f"run {s.run} {s.description}; {common.out} holds its finite rows up to t = {s.t_last:g} s", err=True
        )
    if failed:
        raise typer.Exit(EXIT_RUN_FAILED)


def _console() -> Console:
    return Console(width=None if sys.stdout.isatty() else 160, highlight=False)


def _print_summary(system: str, traj: Trajectory, x0: np.ndarray, common: _Common) -> None:
    m = error_measure(traj)
    table = Table(title=escape(f"lasalle simulate {system}: {traj.solver.describe()}"), title_justify="left")
    table.add_column("run", justify="right")
    table.add_column(f"x0 = ({', '.join(traj.plant.state_names)})")
    table.add_column(escape(f"final {m.symbol} [{m.unit}]"), justify="right")
    table.add_column(escape("2 % settling [s]"), justify="right")
    table.add_column(escape(f"peak {m.input_symbol} [{m.input_unit}]"), justify="right")
    table.add_column("status")
    for s in summarize(traj):
        table.add_row(
            str(s.run),
            "(" + ", ".join(f"{v:g}" for v in x0[s.run]) + ")",
            f"{s.final_error:.3g}",
            "not settled" if s.settling_time is None else f"{s.settling_time:.3g}",
            f"{s.peak_u:.4g}",
            escape(s.description) if s.status is Status.OK else f"[bold red]{escape(s.description)}[/]",
        )
    console = _console()
    console.print(table)
    rows = int(traj.valid.sum())
    plot = f" and {common.plot}" if common.plot is not None else ""
    console.print(f"wrote {common.out} ({rows} rows, {_plural(traj.n_runs, 'run')}){plot}")


# ---------------------------------------------------------------------------------------------
# The commands
# ---------------------------------------------------------------------------------------------
app = typer.Typer(
    cls=LasalleGroup,
    name="lasalle",
    help="Lyapunov, passivity and backstepping control of the course report's three systems.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
)
simulate_app = typer.Typer(
    help="Simulate one system in closed loop; write a CSV, a summary and optionally a figure.",
    no_args_is_help=True,
    rich_markup_mode="rich",
)
app.add_typer(simulate_app, name="simulate")


def _version(value: bool | None) -> None:
    if value:
        typer.echo(f"lasalle {__version__}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    version: Annotated[
        Optional[bool],
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = None,
) -> None:
    """Lyapunov, passivity and backstepping control of the course report's three systems."""


_OUT = "Output"
_INT = "Integration"
_IC = "Initial conditions (repeat for more runs)"
_PLANT = "Plant"
_CTRL = "Controller"


def _opt(name: str, help: str, panel: str, metavar: str | None = None) -> Any:
    """A Typer option whose help text may hold unit brackets like ``[rad]`` (escaped for rich)."""
    return typer.Option(name, help=help.replace("[", "\\["), rich_help_panel=panel, metavar=metavar)



Out = Annotated[Path, _opt("--out", "CSV file to write (finite rows only).", _OUT)]
PlotPath = Annotated[Optional[Path], _opt("--plot", "Figure to write (.png, .pdf or .svg).", _OUT)]
TFinal = Annotated[
    Optional[float],
    _opt("--t-final", "End time [s] (default: "
         + ", ".join(f"{s} {t:g}" for s, t in C.T_FINAL.items()) + ").", _INT),
]
SolverOpt = Annotated[Optional[SolverName], _opt("--solver", "Integrator (default dopri5).", _INT)]
Dt = Annotated[Optional[float], _opt("--dt", "Fixed step of euler / rk4 [s] (required for them).", _INT)]
Rtol = Annotated[Optional[float], _opt("--rtol", f"dopri5 relative tolerance (default {Dopri5().rtol:g}).", _INT)]
Atol = Annotated[Optional[float], _opt("--atol", f"dopri5 absolute tolerance (default {Dopri5().atol:g}).", _INT)]
SamplePeriod = Annotated[
    Optional[float],
    _opt("--sample-period", "Digital controller: u computed every SAMPLE_PERIOD [s], held in between "
         "(default: continuous feedback).", _INT),
]
TStep = Annotated[
    Optional[float],
    _opt("--t-step", "Output spacing [s] (default: every step for euler/rk4, 1001 points for dopri5).", _INT),
]


def _vec_values(option: str, system: str, texts: Sequence[str] | None) -> list[tuple[float, ...]] | None:
    if not texts:
        return None
    arity = VECTOR_OPTIONS[system][option].arity
    return [_vector(option, t, arity) for t in texts]


def _scalar_values(values: Sequence[float] | None) -> list[tuple[float, ...]] | None:
    return [(float(v),) for v in values] if values else None


_ARM, _ARM_PLANT = PassivityArm(), TwoLinkArm()
_BS, _SA = BacksteppingScalarArm(), ScalarArm()
_ATT, _RB = PassivityAttitude(), RigidBody()

# The plant and controller options, shared by ``simulate`` and ``verify``.
ArmKp = Annotated[Optional[str], _opt("--kp", f"Diagonal of Kp [N m/rad] (default {_fmt(np.diag(_ARM.Kp))}).", _CTRL, "KP11 KP22")]
ArmK1 = Annotated[Optional[float], _opt("--k1", f"Damping-injection gain on tanh(dq) [N m] (default {_ARM.k1:g}).", _CTRL)]
ArmQRef = Annotated[Optional[str], _opt("--q-ref", f"Set point [rad] (default {_fmt(_ARM.q_ref)}).", _CTRL, "Q1 Q2")]
ArmDamping = Annotated[Optional[float], _opt("--damping", "Viscous joint damping D, times I [N m s/rad] (default 0).", _PLANT)]
ArmM1 = Annotated[Optional[float], _opt("--m1", f"Mass at the end of link 1 [kg] (default {_ARM_PLANT.m1:g}).", _PLANT)]
ArmM2 = Annotated[Optional[float], _opt("--m2", f"Mass at the end of link 2 [kg] (default {_ARM_PLANT.m2:g}).", _PLANT)]
ArmL1 = Annotated[Optional[float], _opt("--l1", f"Length of link 1 [m] (default {_ARM_PLANT.l1:g}).", _PLANT)]
ArmL2 = Annotated[Optional[float], _opt("--l2", f"Length of link 2 [m] (default {_ARM_PLANT.l2:g}).", _PLANT)]
ArmG = Annotated[Optional[float], _opt("--g", f"Gravity [m/s^2] (default {_ARM_PLANT.g:g}).", _PLANT)]
BsLaw = Annotated[Optional[BacksteppingLaw], _opt("--law", f"Torque-rate law (default {_BS.law.value}).", _CTRL)]
BsK = Annotated[Optional[float], _opt("--k", f"Gain on z = xi - k0 of --law lyapunov [1/s] (default {_BS.k:g}).", _CTRL)]
BsQRef = Annotated[Optional[float], _opt("--q-ref", f"Set point [rad] (default {_BS.q_ref:g}).", _CTRL, "Q")]
BsP1 = Annotated[Optional[float], _opt("--p1", f"Inertia coefficient p1 [kg m^2] (default {_SA.p1:g}).", _PLANT)]
BsP3 = Annotated[Optional[float], _opt("--p3", f"Inertia coefficient p3 [kg m^2] (default {_SA.p3:g}).", _PLANT)]
AttK1 = Annotated[Optional[float], _opt("--k1", f"Weight of W = k1 ln(1 + rho^T rho) [N m] (default {_ATT.k1:g}).", _CTRL)]
AttK2 = Annotated[Optional[float], _opt("--k2", f"Rate-damping gain on tanh(omega) [N m] (default {_ATT.k2:g}).", _CTRL)]
AttLaw = Annotated[Optional[AttitudeLaw], _opt("--attitude-law", f"Feedback law (default {_ATT.law.value}).", _CTRL)]
AttKinematics = Annotated[Optional[KinematicsName], _opt("--kinematics", f"Attitude parameter set (default {_RB.kinematics.name}).", _PLANT)]
AttShadow = Annotated[Optional[bool], _opt("--shadow/--no-shadow", "MRP shadow-set switching at |s| > 1 (default on; --kinematics mrp only).", _PLANT)]
AttJ = Annotated[Optional[str], _opt("--j", "Inertia J, 9 numbers row by row [kg m^2] (default: the report's).", _PLANT, "J11 ... J33")]


def two_link_system(
    kp: str | None, k1: float | None, q_ref: str | None, damping: float | None,
    m1: float | None, m2: float | None, l1: float | None, l2: float | None, g: float | None,
) -> tuple[TwoLinkArm, PassivityArm]:
    """The two-link arm and its controller from the options (None: the default).

    Raises
    ------
    CliError
        Naming the option of an invalid field.
    """
    pk = {k: v for k, v in dict(m1=m1, m2=m2, l1=l1, l2=l2, g=g, D=damping).items() if v is not None}
    plant = _build(
        TwoLinkArm, {k: _Given("--damping" if k == "D" else f"--{k}", f"{v:g}") for k, v in pk.items()}, **pk
    )
    ck: dict[str, Any] = {}
    if kp is not None:
        ck["Kp"] = np.diag(_vector("--kp", kp, 2))
    if k1 is not None:
        ck["k1"] = k1
    if q_ref is not None:
        ck["q_ref"] = _vector("--q-ref", q_ref, 2)
    fields = {"Kp": _Given("--kp", kp or ""), "k1": _Given("--k1", _g(k1)), "q_ref": _Given("--q-ref", q_ref or "")}
    return plant, _build(PassivityArm, fields, **ck)


def scalar_arm_system(
    law: BacksteppingLaw | None, k: float | None, q_ref: float | None, p1: float | None, p3: float | None
) -> tuple[ScalarArm, BacksteppingScalarArm]:
    """The scalar arm and its backstepping controller from the options (None: the default).

    Raises
    ------
    CliError
        Naming the option of an invalid field, or ``--k`` given with ``--law report``.
    """
    pk = {n: v for n, v in dict(p1=p1, p3=p3).items() if v is not None}
    both = f"p1 = {_SA.p1 if p1 is None else p1:g}, p3 = {_SA.p3 if p3 is None else p3:g}"
    plant = _build(ScalarArm, {"p1": _Given("--p1/--p3", f"({both})"), "p3": _Given("--p3", _g(p3))}, **pk)
    law_ = _BS.law if law is None else law
    if k is not None and law_ is BacksteppingLaw.REPORT:
        raise CliError(
            f"--k is the z gain of --law lyapunov; the report's law has no such gain; got --k {k:g} with --law report"
        )
    ck = {n: v for n, v in dict(law=law, k=k, q_ref=q_ref).items() if v is not None}
    controller = _build(
        BacksteppingScalarArm,
        {"k": _Given("--k", _g(k)), "q_ref": _Given("--q-ref", _g(q_ref)), "law": _Given("--law", _g(law))},
        **ck,
    )
    return plant, controller


def rigid_body_system(
    k1: float | None, k2: float | None, attitude_law: AttitudeLaw | None, kinematics: Any,
    shadow: bool | None, j: str | None,
) -> tuple[RigidBody, PassivityAttitude]:
    """The rigid body and its attitude controller from the options (None: the default).

    Raises
    ------
    CliError
        Naming the option of an invalid field, or ``--shadow`` without ``--kinematics mrp``.
    """
    kin_name = _RB.kinematics.name if kinematics is None else str(kinematics)
    if shadow is not None and kin_name != "mrp":
        flag = "--shadow" if shadow else "--no-shadow"
        raise CliError(f"{flag} applies to --kinematics mrp only; got {flag} with --kinematics {kin_name}")
    kin = KINEMATICS[kin_name]() if shadow is None else MRP(shadow=shadow)
    pk: dict[str, Any] = {"kinematics": kin}
    if j is not None:
        pk["J"] = np.reshape(_vector("--j", j, 9), (3, 3))
    plant = _build(RigidBody, {"J": _Given("--j", j or "")}, **pk)
    ck = {n: v for n, v in dict(k1=k1, k2=k2, law=attitude_law).items() if v is not None}
    controller = _build(
        PassivityAttitude,
        {"k1": _Given("--k1", _g(k1)), "k2": _Given("--k2", _g(k2)), "law": _Given("--attitude-law", _g(attitude_law))},
        **ck,
    )
    return plant, controller


@simulate_app.command("two-link")
def two_link(
    out: Out,
    plot: PlotPath = None,
    q0: Annotated[Optional[list[str]], _opt("--q0", f"Joint angles q(0) [rad] (default {_fmt(C.TWO_LINK_Q0)}).", _IC, "Q1 Q2")] = None,
    dq0: Annotated[Optional[list[str]], _opt("--dq0", f"Joint rates dq(0) [rad/s] (default {_fmt(C.TWO_LINK_DQ0)}).", _IC, "DQ1 DQ2")] = None,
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
) -> None:
    """Two-link arm under u = g(q) - Kp (q - q_ref) - k1 tanh(dq). CSV: run,t,q1,q2,dq1,dq2,u1,u2,V."""
    system = "two-link"
    plant, controller = two_link_system(kp, k1, q_ref, damping, m1, m2, l1, l2, g)
    x0 = initial_states([
        ("--q0", _vec_values("--q0", system, q0), C.TWO_LINK_Q0),
        ("--dq0", _vec_values("--dq0", system, dq0), C.TWO_LINK_DQ0),
    ])
    _run(system, plant, controller, x0, _Common(out, plot, t_final, solver, dt, rtol, atol, sample_period, t_step))


@simulate_app.command("scalar-arm")
def scalar_arm(
    out: Out,
    plot: PlotPath = None,
    q0: Annotated[Optional[list[float]], _opt("--q0", f"Angle q(0) [rad] (default {C.SCALAR_ARM_Q0:g}).", _IC, "Q")] = None,
    dq0: Annotated[Optional[list[float]], _opt("--dq0", f"Rate dq(0) [rad/s] (default {C.SCALAR_ARM_DQ0:g}).", _IC, "DQ")] = None,
    xi0: Annotated[Optional[list[float]], _opt("--xi0", f"Actuator torque xi(0) [N m] (default {C.SCALAR_ARM_XI0:g}).", _IC, "XI")] = None,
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
) -> None:
    """Scalar arm with integrator under backstepping; tau is a torque rate in N m/s. CSV: run,t,q,dq,xi,tau,V."""
    system = "scalar-arm"
    plant, controller = scalar_arm_system(law, k, q_ref, p1, p3)
    x0 = initial_states([
        ("--q0", _scalar_values(q0), (C.SCALAR_ARM_Q0,)),
        ("--dq0", _scalar_values(dq0), (C.SCALAR_ARM_DQ0,)),
        ("--xi0", _scalar_values(xi0), (C.SCALAR_ARM_XI0,)),
    ])
    _run(system, plant, controller, x0, _Common(out, plot, t_final, solver, dt, rtol, atol, sample_period, t_step))


@simulate_app.command("rigid-body")
def rigid_body(
    out: Out,
    plot: PlotPath = None,
    rho0: Annotated[Optional[list[str]], _opt("--rho0", f"Attitude parameters rho(0) [-] (default {_fmt(C.RIGID_BODY_RHO0)}).", _IC, "R1 R2 R3")] = None,
    omega0: Annotated[Optional[list[str]], _opt("--omega0", f"Body rate omega(0) [rad/s] (default {_fmt(C.RIGID_BODY_OMEGA0)}).", _IC, "W1 W2 W3")] = None,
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
) -> None:
    """Rigid-body attitude under passivity feedback. CSV: run,t,rho1,rho2,rho3,omega1,omega2,omega3,u1,u2,u3,V."""
    system = "rigid-body"
    plant, controller = rigid_body_system(k1, k2, attitude_law, kinematics, shadow, j)
    x0 = initial_states([
        ("--rho0", _vec_values("--rho0", system, rho0), C.RIGID_BODY_RHO0),
        ("--omega0", _vec_values("--omega0", system, omega0), C.RIGID_BODY_OMEGA0),
    ])
    _run(system, plant, controller, x0, _Common(out, plot, t_final, solver, dt, rtol, atol, sample_period, t_step))


#: The sub-commands of ``lasalle simulate`` by system name.
SYSTEM_COMMANDS: Mapping[str, Any] = MappingProxyType(
    {"two-link": two_link, "scalar-arm": scalar_arm, "rigid-body": rigid_body}
)


# ---------------------------------------------------------------------------------------------
# lasalle verify
# ---------------------------------------------------------------------------------------------
verify_app = typer.Typer(
    help="Certify a design: V_dot <= 0 along the closed loop (proven), a state with V_dot > 0 (refuted), "
    "or unknown. Exit status 0 proven, 1 refuted or unknown, 2 bad input.",
    no_args_is_help=True,
    rich_markup_mode="rich",
)
app.add_typer(verify_app, name="verify")

_VERIFY = "Verification"
JsonPath = Annotated[Optional[Path], _opt("--json", "Write the certificate as JSON to this file.", _OUT)]
RegionPlot = Annotated[
    Optional[Path],
    _opt("--plot", "Figure of V_dot > 0 on a 2-D slice with the certified level set (.png, .pdf or .svg).", _OUT),
]
Samples = Annotated[Optional[int], _opt("--samples", "Sobol samples of the counterexample search (default 4096).", _VERIFY)]
Seed = Annotated[Optional[int], _opt("--seed", "Seed of the search and of the region sampling (default 0).", _VERIFY)]


@dataclass(frozen=True)
class _VerifyOutput:
    """The options of ``lasalle verify`` that are not about the plant or the controller."""

    json: Path | None
    plot: Path | None
    samples: int | None
    seed: int | None


@verify_app.command("two-link")
def verify_two_link(
    kp: ArmKp = None,
    k1: ArmK1 = None,
    q_ref: ArmQRef = None,
    damping: ArmDamping = None,
    m1: ArmM1 = None,
    m2: ArmM2 = None,
    l1: ArmL1 = None,
    l2: ArmL2 = None,
    g: ArmG = None,
    json_path: JsonPath = None,
    plot: RegionPlot = None,
    samples: Samples = None,
    seed: Seed = None,
) -> None:
    """Certify u = g(q) - Kp (q - q_ref) - k1 tanh(dq) with V = 1/2 dq^T M dq + 1/2 e^T Kp e."""
    plant, controller = two_link_system(kp, k1, q_ref, damping, m1, m2, l1, l2, g)
    _verify("two-link", plant, controller, _VerifyOutput(json_path, plot, samples, seed))


@verify_app.command("scalar-arm")
def verify_scalar_arm(
    law: BsLaw = None,
    k: BsK = None,
    q_ref: BsQRef = None,
    p1: BsP1 = None,
    p3: BsP3 = None,
    json_path: JsonPath = None,
    plot: RegionPlot = None,
    samples: Samples = None,
    seed: Seed = None,
) -> None:
    """Certify the backstepping law with V1 = e^2/2 + dq^2/2 + (xi - k0)^2/2."""
    plant, controller = scalar_arm_system(law, k, q_ref, p1, p3)
    _verify("scalar-arm", plant, controller, _VerifyOutput(json_path, plot, samples, seed))


@verify_app.command("rigid-body")
def verify_rigid_body(
    k1: AttK1 = None,
    k2: AttK2 = None,
    attitude_law: AttLaw = None,
    kinematics: AttKinematics = None,
    shadow: AttShadow = None,
    j: AttJ = None,
    json_path: JsonPath = None,
    plot: RegionPlot = None,
    samples: Samples = None,
    seed: Seed = None,
) -> None:
    """Certify the attitude law with U = 1/2 omega^T J omega + k1 ln(1 + rho^T rho)."""
    plant, controller = rigid_body_system(k1, k2, attitude_law, kinematics, shadow, j)
    _verify("rigid-body", plant, controller, _VerifyOutput(json_path, plot, samples, seed))


#: The sub-commands of ``lasalle verify`` by system name.
VERIFY_COMMANDS: Mapping[str, Any] = MappingProxyType(
    {"two-link": verify_two_link, "scalar-arm": verify_scalar_arm, "rigid-body": verify_rigid_body}
)

#: The command groups whose arguments :func:`preflight` checks, with their sub-commands.
GROUP_COMMANDS: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {"simulate": SYSTEM_COMMANDS, "verify": VERIFY_COMMANDS}
)


def _verify(system: str, plant: Any, controller: Any, opts: _VerifyOutput) -> None:
    """Verify, print the verdict and the evidence, write the JSON and the figure; exit 0 or 1."""
    import json

    from .verify import RegionOptions, Search, verify

    if opts.json is not None and opts.json.exists() and opts.json.is_dir():
        raise CliError(f"--json takes a file path; got the folder {str(opts.json)!r}")
    if opts.plot is not None and opts.plot.suffix.lower() not in PLOT_SUFFIXES:
        raise CliError(f"--plot takes a file ending in {', '.join(PLOT_SUFFIXES)}; got {str(opts.plot)!r}")
    kw = {k: v for k, v in (("samples", opts.samples), ("seed", opts.seed)) if v is not None}
    fields = {"Search.samples": _Given("--samples", _g(opts.samples)), "Search.seed": _Given("--seed", _g(opts.seed))}
    search = _build(Search, fields, **kw)
    region = _build(RegionOptions, {"RegionOptions.seed": _Given("--seed", _g(opts.seed))},
                    **({"seed": opts.seed} if opts.seed is not None else {}))
    stderr = Console(stderr=True)
    with stderr.status(f"verifying {system} ..."):
        cert = verify(plant, controller, search=search, region=region)
    _print_certificate(cert)
    written = []
    try:
        if opts.json is not None:
            opts.json.parent.mkdir(parents=True, exist_ok=True)
            opts.json.write_text(json.dumps(cert.to_json(), indent=2) + "\n")
            written.append(str(opts.json))
        if opts.plot is not None:
            from .plots import save_figure
            from .plots.region import plot_region

            save_figure(plot_region(cert), opts.plot)
            written.append(str(opts.plot))
    except OSError as e:
        raise CliError(f"cannot write the output: {e}") from None
    if written:
        _console().print(escape("wrote " + " and ".join(written)))
    if not cert.proven:
        raise typer.Exit(EXIT_NOT_CERTIFIED)


_VERDICT_STYLE = {"proven": "bold green", "refuted": "bold red", "unknown": "bold yellow"}


def _print_certificate(cert: Any) -> None:
    console = _console()
    verdict = cert.verdict.value
    console.print(f"lasalle verify {cert.system}: [{_VERDICT_STYLE[verdict]}]{verdict.upper()}[/]")
    if cert.gains:
        gains = ", ".join(f"{g} = {v:g}" for g, v in cert.gains.items())
        scope = ", ".join(f"{g} > 0" for g in cert.gains)
        note = f" (the proof holds for every {scope}, the other parameters at their values)" if cert.proven else ""
        console.print(escape(f"gains: {gains}{note}"))
    console.print(escape(f"V     = {cert.V}"))
    console.print(escape(f"V_dot = {cert.V_dot}"))
    den = cert.denominator
    title = "terms of V_dot" if den == 1 else "terms N_i of V_dot = sum(N_i) / D (D > 0: see 'denominator')"
    table = Table(title=escape(title), title_justify="left")
    table.add_column("term")
    table.add_column("rule")
    table.add_column("<= 0", justify="center")
    for t in cert.terms:
        table.add_row(escape(str(t.expr * den)), escape(t.rule), "yes" if t.holds else "[red]not shown[/]")
    console.print(table)
    for e in cert.evidence:
        mark = "[green]holds[/]" if e.holds else "[red]fails[/]"
        console.print(f"{escape(e.name)} ({mark}): {escape(e.statement)}")
    box = ", ".join(f"{n} in [{a:g}, {b:g}]" for n, a, b in zip(cert.box.names, cert.box.lower, cert.box.upper))
    console.print(escape(f"box: {box}"))
    cx = cert.counterexample
    if cx is not None:
        names = ", ".join(cert.box.names)
        state = ", ".join(f"{v:g}" for v in cx.x)
        console.print(escape(f"counterexample: ({names}) = ({state}): V_dot = {cx.V_dot:.6g} > 0 "
                             f"({cert.search.digits} digits: {cx.V_dot_digits}), V = {cx.V:.6g}"))
    elif not cert.proven:
        console.print(escape(f"no state with V_dot > 0 found ({cert.search.samples} Sobol samples, "
                             f"{cert.search.starts} L-BFGS-B starts)"))
    if cert.region is not None:
        r = cert.region
        head = f"region estimate: {{V <= {r.c:.6g}}}" if r.c > 0 else "region estimate: none"
        console.print(escape(f"{head}: {r.reason}"))


@app.command("report")
def report(
    out: Annotated[Path, _opt("--out", "Folder for index.html, report.pdf, findings.json, figures/, data/.", _OUT)] = Path("report"),
    force: Annotated[bool, _opt("--force", "Rebuild even when the manifest says the report is up to date.", _OUT)] = False,
    quick: Annotated[
        bool, _opt("--quick", "Reduced setting (shorter horizons, coarse sweeps, no PDF): same code paths, "
                   "for previews and tests; not the report's numbers.", _INT)
    ] = False,
) -> None:
    """Reproduce every figure of the course report and audit its claims (index.html, findings.json)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .report.build import ReportSettings, build_report, n_steps

    if out.exists() and not out.is_dir():
        raise CliError(f"--out takes a folder; got the file {str(out)!r}")
    settings = ReportSettings.reduced() if quick else ReportSettings()
    stderr = Console(stderr=True)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    try:
        with Progress(*columns, console=stderr, transient=True) as bar:
            task = bar.add_task("lasalle report", total=n_steps(settings))
            rep = build_report(
                out, settings, force=force,
                on_step=lambda desc, adv: bar.update(task, description=escape(desc), advance=adv),
            )
    except OSError as e:
        raise CliError(f"cannot write into --out {str(out)!r}: {e}") from None
    console = _console()
    if rep.up_to_date:
        console.print(escape(f"{out}/ is up to date (inputs hash {rep.inputs_hash[:16]}); --force rebuilds it"))
        return
    claims = rep.findings["claims"]
    verdicts = {True: "holds", False: "does not hold", None: "ambiguous"}
    table = Table(title=escape(f"lasalle report: {len(claims)} claims of the course report"), title_justify="left")
    for col in ("section", "the report says", "verdict"):
        table.add_column(col)
    for c in claims:
        text = c["report"] if len(c["report"]) <= 70 else c["report"][:67] + "..."
        table.add_row(c["section"], escape(text), verdicts[c["holds"]])
    console.print(table)
    console.print(escape(f"wrote {len(rep.files)} files into {out}/ in {rep.seconds:.1f} s: "
                         f"{out / 'index.html'}, {out / 'findings.json'}"
                         + (f", {out / 'report.pdf'}" if settings.pdf else "")))


# ---------------------------------------------------------------------------------------------
# lasalle sweep (cli_sweep.py) and lasalle serve (cli_serve.py) register themselves here, after
# every shared option and system builder above is defined (they import them from this module).
# ---------------------------------------------------------------------------------------------
from .cli_sweep import register as _register_sweep  # noqa: E402  (needs the names above)
GROUP_COMMANDS = _register_sweep(app, GROUP_COMMANDS)
from .cli_serve import register as _register_serve  # noqa: E402
_register_serve(app)


def main() -> None:
    """Console entry point (``lasalle``)."""
    app(prog_name="lasalle")
