"""The command line: the one place where strings become objects.

::

    lasalle [--systems PATH ...] simulate SYSTEM [options] --out FILE.csv [--plot FILE.png]
    lasalle [--systems PATH ...] verify SYSTEM [plant and controller options] [--json FILE] [--plot FILE.png]
    lasalle [--systems PATH ...] sweep SYSTEM [options] --out DIR
    lasalle [--systems PATH ...] systems
    lasalle report --out DIR
    lasalle serve [--systems PATH ...]
    lasalle --version

Every system found (lasalle's own, installed packages' ``lasalle.systems`` entry points,
``--systems`` files or modules and ``LASALLE_SYSTEMS``: :mod:`lasalle.declare.registry`) is a
sub-command of ``simulate``, ``verify`` and ``sweep``, with options derived from its declaration
(:mod:`lasalle.declare.edge`): ``--<param>`` for every parameter, ``--<group>0`` /
``--<state>0`` for the initial state (repeatable: one run per occurrence; an option given once
applies to every run), and the integration options.

Exit status: 0 success; 2 bad input or a resource limit (an estimate above ``--max-memory`` or
``--max-steps``, memory exhausted, a file that cannot be written), with one line on stderr naming
the option, what it expects and what it got; 3 a run did not reach ``--t-final`` (it diverged,
or the adaptive solver gave up): the summary says which run and when, and the CSV holds only its
finite rows; 70 an internal error (a bug: one line, ``lasalle --debug ...`` prints the
traceback); 130 interrupted (Ctrl-C).  ``lasalle verify`` exits 0 when the certificate is
proven, 1 when it is refuted or unknown.  No command prints a traceback unless ``--debug`` is
given.

Click's options take a fixed count of values, once, so a short pre-pass over the arguments
(:func:`preflight`) checks the count, numeric form and finiteness of every numeric option's
values, joins the values of each multi-number option into one token, and only then hands the
arguments to Typer.
"""

from __future__ import annotations

import difflib
import enum
import inspect
import math
import os
import sys
import traceback
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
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
from .declare import edge as E
from .declare.registry import ENV_VAR, Registry, RegistryError, System, discover
from .errors import LasalleError
from .report.summary import error_measure, summarize
from .sim import Dopri5, Status, Trajectory, simulate

#: Exit statuses.
EXIT_OK, EXIT_USAGE, EXIT_RUN_FAILED = 0, 2, 3
#: Exit status of ``lasalle verify`` when the certificate is refuted or unknown.
EXIT_NOT_CERTIFIED = 1
#: Exit status of an internal error (a bug in lasalle, not the input): sysexits' EX_SOFTWARE.
EXIT_INTERNAL = 70
#: Exit status after Ctrl-C (128 + SIGINT, as shells report it).
EXIT_INTERRUPTED = 130

#: Most output samples per run that ``--t-step`` may ask for.
MAX_OUTPUT_POINTS = E.MAX_OUTPUT_POINTS

#: Figure formats accepted by ``--plot``.
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


class SolverName(enum.StrEnum):
    """``--solver`` choices."""

    EULER = "euler"
    RK4 = "rk4"
    DOPRI5 = "dopri5"


class CliError(Exception):
    """Bad command-line input: printed as one ``Error: ...`` line, exit status 2."""


NAMER = E.CliNamer()


def edge_error(e: E.EdgeError) -> CliError:
    """An edge error as a command-line error (its message already names the options)."""
    return CliError(str(e))


# ---------------------------------------------------------------------------------------------
# The options of a command
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OptionSpec:
    """A numeric or flag option as the pre-pass checks it."""

    arity: int  #: numbers taken (0 for a flag)
    numeric: bool
    repeatable: bool
    meaning: str = ""  #: the values in order, with units (for the message)


#: Options every simulating command shares: (name, Python name, arity, numeric).
_INTEGRATION = ("--t-final", "--dt", "--rtol", "--atol", "--sample-period", "--t-step", "--max-memory",
                "--max-steps")


def system_option_specs(system: System) -> dict[str, OptionSpec]:
    """The pre-pass specs of a system's own options (``--q0`` takes 2 numbers, repeatable)."""
    out: dict[str, OptionSpec] = {}
    for o in E.edge_options(system):
        if o.kind == "flag":
            out[NAMER.name(o.field)] = OptionSpec(0, False, False)
            out[NAMER.name(o.field, False)] = OptionSpec(0, False, False)
        elif o.kind == "choice":
            out[NAMER.name(o.field)] = OptionSpec(1, False, False)
        else:
            out[NAMER.name(o.field)] = OptionSpec(o.size, True, o.repeatable, o.meaning)
    return out


# ---------------------------------------------------------------------------------------------
# Pre-pass and error handling
# ---------------------------------------------------------------------------------------------
#: A number as the command line accepts it: ASCII digits, an optional sign, point and exponent,
#: or inf / nan (refused later as not finite, with their own message).  Python's ``float``
#: also takes full-width and other Unicode digits ('\uff11') and underscores ('1_0'): not here.
NUMBER_FORM, parse_number = E.NUMBER_FORM, E.parse_number


def _is_number(tok: str) -> bool:
    try:
        parse_number(tok)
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


def preflight(root: Any, args: Sequence[str]) -> list[str]:
    """Check and normalise the arguments of ``lasalle simulate|verify|sweep SYSTEM ...`` before Typer parses them.

    For every option: it must belong to the system (``--kp`` is not a rigid-body option), a
    numeric option must be followed by exactly its count of finite numbers, an option that does
    not repeat must appear once, and unknown options are reported with the nearest names.  The
    values of multi-number options are joined into one token.  Other commands and ``--help``
    pass through unchanged.

    Raises
    ------
    CliError
        With one line naming the option, what it expects and what it got.
    """
    args = list(args)
    prefix, args = _split_root(args)
    if len(args) < 2 or args[0] not in GROUPS:
        return prefix + args
    where = args[0]
    group = getattr(root, "commands", {}).get(where)
    systems = getattr(group, "commands", {})
    system = args[1]
    if system not in systems or any(a in ("--help", "-h") for a in args[2:]):
        return prefix + args
    cmd = systems[system]
    options = _option_table(cmd)
    specs: dict[str, OptionSpec] = dict(getattr(cmd, "lasalle_specs", {}))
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
            owners = [s for s, c in systems.items() if s != system and name in _option_table(c)]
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
        spec = specs.get(name)
        numeric = spec is not None and spec.numeric
        if spec is not None:
            expected = spec.arity
        else:
            expected = 0 if getattr(param, "is_flag", False) else param.nargs
        if len(values) != expected or (numeric and not all(_is_number(v) for v in values)):
            what = "number" if numeric else "value"
            shown = spec is not None and spec.meaning and (spec.arity > 1 or spec.repeatable)
            meaning = f" ({spec.meaning})" if shown else ""
            if expected == 0:
                raise CliError(f"{name} is a flag and takes no value; got {_given(values)}")
            form = f" ({NUMBER_FORM})" if numeric and len(values) == expected else ""
            raise CliError(
                f"{name} takes {_plural(expected, what)} for {system}{meaning}; "
                f"got {_plural(len(values), 'value')}: {_given(values)}{form}"
            )
        if numeric and not all(math.isfinite(parse_number(v)) for v in values):
            raise CliError(f"{name} takes finite numbers; got {_given(values)}")
        if spec is not None and spec.arity > 1:
            out += [name, " ".join(values)]
        else:
            out += [tok] + (values if not has_inline else [])
        i = j
    for pname, n in counts.items():
        p = next(q for q in cmd.params if q.name == pname)
        if n > 1 and not getattr(p, "multiple", False):
            raise CliError(
                f"{first_name[pname]} was given {n} times; it takes one value for all runs "
                "(only the initial-condition options repeat, one run per occurrence)"
            )
    return prefix + out


def _split_root(args: list[str]) -> tuple[list[str], list[str]]:
    """The root options (before the command) and the rest."""
    i = 0
    while i < len(args) and args[i].startswith("-"):
        if args[i] == "--systems" and i + 1 < len(args):
            i += 2
        else:
            i += 1
    return args[:i], args[i:]


def root_sources(args: Sequence[str]) -> list[str]:
    """The ``--systems`` paths given before the command."""
    prefix, _ = _split_root(list(args))
    out = []
    i = 0
    while i < len(prefix):
        tok = prefix[i]
        if tok == "--systems" and i + 1 < len(prefix):
            out.append(prefix[i + 1])
            i += 2
            continue
        if tok.startswith("--systems="):
            out.append(tok.split("=", 1)[1])
        i += 1
    return out


def _click_exception_class() -> type[BaseException]:
    """Click's ``ClickException`` (bundled in recent Typer, a dependency in older ones)."""
    return next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


_ClickException = _click_exception_class()


def _fail(message: str, code: int = EXIT_USAGE) -> NoReturn:
    typer.echo("Error: " + " ".join(str(message).split()), err=True)
    sys.exit(code)


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return text or type(e).__name__


def failure(e: BaseException) -> tuple[str, int]:
    """The one-line message and the exit status of an exception that reached the top.

    Bad input and resource limits exit 2: lasalle's own errors (``LasalleError``: a parameter,
    a shape, a store of another sweep), memory exhausted, a file that cannot be read or written,
    a numerical failure of the given numbers (``LinAlgError``, overflow, recursion too deep);
    anything else is a bug in lasalle, :data:`EXIT_INTERNAL`.
    """
    if isinstance(e, LasalleError):
        return _one_line(e), EXIT_USAGE
    if isinstance(e, MemoryError):
        detail = f" ({_one_line(e)})" if str(e) else ""
        return (f"out of memory{detail}: the input asks for more memory than this machine has; ask for "
                "less (fewer runs, output points or samples; --max-memory bounds the estimate)"), EXIT_USAGE
    if isinstance(e, OSError):
        return f"cannot read or write a file: {_one_line(e)}", EXIT_USAGE
    if isinstance(e, (np.linalg.LinAlgError, FloatingPointError, OverflowError, ZeroDivisionError)):
        return (f"a numerical failure with these inputs ({type(e).__name__}: {_one_line(e)}); "
                "check the magnitudes of the numbers given"), EXIT_USAGE
    if isinstance(e, RecursionError):
        return f"the input is too deeply nested to process ({_one_line(e)})", EXIT_USAGE
    return (f"internal error (a bug in lasalle, not in the input): {type(e).__name__}: {_one_line(e)}; "
            "run the command again with 'lasalle --debug ...' for the traceback, and report it"), EXIT_INTERNAL


def no_flag_metavars(cmd: Any) -> None:
    """Show no metavar for flags in ``--help``, in ``cmd`` and every command below it.

    Typer 0.29's rich help shows ``param.display_type_rich()``, which for an option without a
    metavar returns its type, ``<bool>``, also for flags (its plain help and Click skip flags).
    An empty metavar shows nothing; the help option (made on first use) gets one too.
    """
    import click

    for p in getattr(cmd, "params", ()):
        if getattr(p, "is_flag", False) and p.metavar is None:
            p.metavar = ""
    try:
        ctx = click.Context(cmd, **{k: v for k, v in (getattr(cmd, "context_settings", None) or {}).items()
                                    if k == "help_option_names"})
        h = cmd.get_help_option(ctx)
    except Exception:  # noqa: BLE001 - cosmetic: a command of another shape keeps its help as it is
        h = None
    if h is not None and h.metavar is None:
        h.metavar = ""
    for sub in getattr(cmd, "commands", {}).values():
        no_flag_metavars(sub)


class LasalleGroup(TyperGroup):
    """The root command: finds the systems, adds their commands, runs :func:`preflight`, and
    prints any usage error as one line."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):  # noqa: D102
        argv = list(sys.argv[1:] if args is None else args)
        try:
            registry = discover(root_sources(argv))
        except RegistryError as e:
            if not standalone_mode:
                raise
            _fail(str(e))
        except KeyboardInterrupt:
            if not standalone_mode:
                raise
            typer.echo("Interrupted.", err=True)
            sys.exit(EXIT_INTERRUPTED)
        add_system_commands(self, registry)
        no_flag_metavars(self)
        if not standalone_mode:
            return super().main(argv, prog_name, complete_var, standalone_mode, **extra)
        debug = "--debug" in _split_root(argv)[0]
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
        except (typer.Abort, KeyboardInterrupt):
            typer.echo("Interrupted.", err=True)
            sys.exit(EXIT_INTERRUPTED)
        except Exception as e:  # noqa: BLE001 - the one place every other failure becomes one line
            if debug:
                traceback.print_exc(file=sys.stderr)
            message, code = failure(e)
            _fail(message, code)
        sys.exit(rv if isinstance(rv, int) else EXIT_OK)


# ---------------------------------------------------------------------------------------------
# Shared settings
# ---------------------------------------------------------------------------------------------
def _vector(option: str, text: str, arity: int) -> tuple[float, ...]:
    parts = text.replace(",", " ").split()
    try:
        values = tuple(parse_number(p) for p in parts)
    except ValueError:
        raise CliError(f"{option} takes {_plural(arity, 'number')}; got {text!r} ({NUMBER_FORM})") from None
    if len(values) != arity or not all(math.isfinite(v) for v in values):
        raise CliError(f"{option} takes {_plural(arity, 'finite number')}; got {text!r}")
    return values


@dataclass(frozen=True)
class _Common:
    """The options every simulating command shares."""

    out: Path
    plot: Path | None
    t_final: float | None
    solver: SolverName | None
    dt: float | None
    rtol: float | None
    atol: float | None
    sample_period: float | None
    t_step: float | None


def integration(system: System, common: _Common) -> E.Integration:
    """The solver, output grid and sample period of the options (``--t-final`` default: the system's).

    Raises
    ------
    CliError
        Naming the option.
    """
    t_final = system.t_final if common.t_final is None else common.t_final
    try:
        return E.integration(t_final=t_final, solver=None if common.solver is None else str(common.solver),
                             dt=common.dt, rtol=common.rtol, atol=common.atol, sample_period=common.sample_period,
                             t_step=common.t_step, namer=NAMER)
    except E.EdgeError as e:
        raise edge_error(e) from None


# ---------------------------------------------------------------------------------------------
# Resource limits: what a command asks for, estimated before it runs
# ---------------------------------------------------------------------------------------------
#: Most steps per run of a fixed-step solver (euler, rk4) unless ``--max-steps`` says otherwise
#: (dopri5 has its own: a run ends with status "max steps" after ``Dopri5.max_steps`` attempts).
DEFAULT_MAX_STEPS = 10_000_000

#: Share of the machine's physical memory that ``--max-memory`` defaults to.
MEMORY_SHARE = 0.5

#: Memory used when the machine's cannot be read [bytes].
FALLBACK_MEMORY = 8e9

#: Bytes in a GB (decimal, as --max-memory counts them).
GB = 1e9


def physical_memory() -> float | None:
    """This machine's physical memory [bytes], or None where it cannot be read."""
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


@dataclass(frozen=True)
class Limits:
    """What one command may ask for: ``memory`` [bytes] and fixed-step ``steps`` per run."""

    memory: float
    steps: float
    memory_given: bool = False

    def memory_text(self) -> str:
        """The memory limit and where it comes from, for the messages."""
        if self.memory_given:
            return f"the limit is --max-memory {self.memory / GB:.3g} GB"
        ram = physical_memory()
        whose = (f"{MEMORY_SHARE:.0%} of this machine's {ram / GB:.3g} GB" if ram is not None
                 else "lasalle's fallback when the machine's memory cannot be read")
        return f"the limit is {self.memory / GB:.3g} GB (the default of --max-memory: {whose})"


def limits(max_memory: float | None, max_steps: float | None = None) -> Limits:
    """The limits of ``--max-memory`` [GB] and ``--max-steps`` (None: the defaults).

    Raises
    ------
    CliError
        If a limit is not > 0 (``--max-steps``: not >= 1).
    """
    if max_memory is not None and not (math.isfinite(max_memory) and max_memory > 0):
        raise CliError(f"--max-memory takes a size in GB, > 0 (e.g. --max-memory 16); got {max_memory:g}")
    if max_steps is not None and not (math.isfinite(max_steps) and max_steps >= 1):
        raise CliError(f"--max-steps takes a step count >= 1 (e.g. --max-steps 1e8); got {max_steps:g}")
    ram = physical_memory()
    memory = max_memory * GB if max_memory is not None else MEMORY_SHARE * (ram if ram is not None else FALLBACK_MEMORY)
    steps = float(DEFAULT_MAX_STEPS if max_steps is None else max_steps)
    return Limits(memory, steps, max_memory is not None)


def _count(x: float) -> str:
    """``3,000,002``; ``3.2e+16`` beyond what commas keep readable."""
    return f"{x:,.0f}" if x < 1e15 else f"{x:.3g}"


def check_steps(setting: E.Integration, lim: Limits) -> float | None:
    """The steps per run of a fixed-step solver (None for dopri5), refused above ``lim.steps``.

    A run takes ``t_final / dt`` steps, plus one at every sample of ``--sample-period`` (a step
    ends at each sample instant).

    Raises
    ------
    CliError
        Naming ``--dt``, the estimate and the limit.
    """
    solver = setting.solver
    if solver.tableau.adaptive:
        return None
    steps = math.ceil(setting.t_final / solver.dt * (1 - 1e-12))
    extra = ""
    if setting.sample_period is not None:
        steps += math.ceil(setting.t_final / setting.sample_period * (1 - 1e-12))
        extra = f" plus one per --sample-period {setting.sample_period:g} s"
    if steps > lim.steps:
        raise CliError(
            f"--dt {solver.dt:g} asks for {_count(steps)} steps per run (--t-final {setting.t_final:g} s / --dt{extra}); "
            f"at most {_count(lim.steps)} are allowed: use a larger --dt, or raise the limit with --max-steps")
    return float(steps)


def output_points(setting: E.Integration) -> int:
    """Output points per run; the every-step default of euler / rk4 refused above
    :data:`MAX_OUTPUT_POINTS` (``--t-step`` is checked where it is read).

    Raises
    ------
    CliError
        Naming ``--dt`` and ``--t-step``.
    """
    from .sim.simulate import DEFAULT_OUTPUT_POINTS

    if setting.t_eval is not None:
        return int(setting.t_eval.size)
    if setting.solver.tableau.adaptive:
        return DEFAULT_OUTPUT_POINTS
    dt = setting.solver.dt
    steps = math.floor(setting.t_final / dt * (1 + 1e-12))  # as simulate's default_t_eval counts them
    points = steps + 1 + (setting.t_final - steps * dt > 1e-9 * dt)
    if points > MAX_OUTPUT_POINTS:
        raise CliError(
            f"--dt {setting.solver.dt:g} gives {_count(points)} output points per run (without --t-step every step "
            f"is one); at most {_count(MAX_OUTPUT_POINTS)} are allowed: give --t-step, the output spacing [s]")
    return points


def check_memory(need: float, what: str, fix: str, lim: Limits) -> None:
    """Refuse ``need`` bytes above ``lim.memory``.

    Raises
    ------
    CliError
        ``"{what} needs about N GB; the limit is M GB (...): {fix}, or raise --max-memory"``.
    """
    if need > lim.memory:
        raise CliError(f"{what} needs about {need / GB:.3g} GB of memory; {lim.memory_text()}: {fix}, "
                       "or raise the limit with --max-memory")


def divergence_bound() -> float:
    """The bound ``|x_i| <= bound`` beyond which :func:`lasalle.simulate` ends a run as diverged."""
    from .sim.simulate import simulate as the_simulate

    return float(inspect.signature(the_simulate).parameters["divergence_bound"].default)


def _edge_values(system: System, kw: Mapping[str, Any]) -> dict[str, Any]:
    """The system's option values from the command's keyword arguments (vectors parsed)."""
    values: dict[str, Any] = {}
    for o in E.edge_options(system):
        v = kw.get(o.field)
        if v is None or v == []:
            continue
        if o.kind == "initial":
            values[o.field] = [_vector(NAMER.name(o.field), t, o.size) if isinstance(t, str) else (float(t),)
                               for t in v]
        elif o.kind == "vector":
            values[o.field] = list(_vector(NAMER.name(o.field), v, o.size))
        elif o.kind == "choice":
            values[o.field] = str(v.value if isinstance(v, enum.Enum) else v)
        else:
            values[o.field] = v
    return values


def build_system(system: System, kw: Mapping[str, Any]) -> tuple[Any, Any, dict[str, Any]]:
    """The plant and controller of the options, and the parsed values.

    Raises
    ------
    CliError
        Naming the option of an invalid value.
    """
    values = _edge_values(system, kw)
    try:
        plant, controller = E.build(system, values, NAMER)
    except E.EdgeError as e:
        raise edge_error(e) from None
    return plant, controller, values


def initial_states(system: System, values: Mapping[str, Any]) -> np.ndarray:
    """``x0 (B, n)`` from the initial-condition options.

    Raises
    ------
    CliError
        If two options are given more than once with different counts.
    """
    try:
        return E.initial_states(system, values, NAMER)
    except E.EdgeError as e:
        raise edge_error(e) from None


def _check_outputs(common: _Common) -> None:
    if common.plot is not None and common.plot.suffix.lower() not in PLOT_SUFFIXES:
        raise CliError(f"--plot takes a file ending in {', '.join(PLOT_SUFFIXES)}; got {str(common.plot)!r}")
    if common.out.exists() and common.out.is_dir():
        raise CliError(f"--out takes a CSV file path; got the folder {str(common.out)!r}")
    if common.plot is not None and os.path.abspath(common.plot) == os.path.abspath(common.out):
        raise CliError(f"--out and --plot name the same file {str(common.out)!r}; give each its own")


def _given_options(system: System, values: Mapping[str, Any]) -> str:
    """The system options the user gave, as written (``--g 1e+308 --q0 1 2``)."""
    parts = []
    for o in E.edge_options(system):
        v = values.get(o.field)
        if v is None:
            continue
        rows = v if o.kind == "initial" else [v]
        parts += [NAMER.given(o.field, r) for r in rows]
    return " ".join(parts)


def check_initial_bound(system: System, values: Mapping[str, Any], x0: np.ndarray) -> None:
    """Every initial state inside the divergence bound of :func:`lasalle.simulate`.

    Raises
    ------
    CliError
        Naming the initial-condition option and its value (``--q0 1e+300 2``).
    """
    bound = divergence_bound()
    bad = np.flatnonzero(np.any(np.abs(x0) > bound, axis=1))
    if not bad.size:
        return
    b = int(bad[0])
    names = system.plant.state_names
    for o in E.edge_options(system):
        if o.kind != "initial":
            continue
        idx = [names.index(st) for st in o.states]
        if np.any(np.abs(x0[b, idx]) > bound):
            shown = NAMER.given(o.field, [float(v) for v in x0[b, idx]])
            raise CliError(
                f"{shown} (run {b}): an initial state must lie within |x_i| <= {bound:g}, where a run counts as "
                f"diverged; start inside it")
    raise CliError(f"run {b} starts outside |x_i| <= {bound:g}, where a run counts as diverged")  # pragma: no cover


def _check_first_rows(system: System, traj: Trajectory, values: Mapping[str, Any]) -> None:
    """Refuse a run whose very first row (x, u, V at t = 0) is not finite: the given numbers are
    beyond floating point (``--g 1e308`` makes u(0) infinite), and there is nothing to write.

    Raises
    ------
    CliError
        Naming the run, what is not finite and the options given.
    """
    ok = (np.isfinite(traj.x[:, 0]).all(axis=-1) & np.isfinite(traj.u[:, 0]).all(axis=-1)
          & np.isfinite(traj.V[:, 0]))
    if ok.all():
        return
    b = int(np.flatnonzero(~ok)[0])
    names = (*traj.plant.state_names, *traj.plant.input_names, "V")
    row = (*traj.x[b, 0], *traj.u[b, 0], traj.V[b, 0])
    what = ", ".join(f"{n} = {v:g}" for n, v in zip(names, row) if not math.isfinite(v))
    given = _given_options(system, values)
    hint = f" with {given}" if given else ""
    raise CliError(
        f"run {b} has no finite sample: at t = 0 {what} (beyond floating point){hint}; use smaller magnitudes "
        "(nothing was written)")


def _cannot_write(e: OSError, outputs: Mapping[str, Path | None]) -> CliError:
    """``cannot write --plot 'x/y.png': ...``: the option whose path the failure is about."""
    failed = os.path.abspath(e.filename) if isinstance(e.filename, (str, os.PathLike)) else None
    given = {option: os.path.abspath(path) for option, path in outputs.items() if path is not None}
    if failed is not None:
        # the file itself or a folder above it; else a temporary file beside it
        for match in (lambda full: full == failed or full.startswith(failed.rstrip(os.sep) + os.sep),
                      lambda full: os.path.dirname(full) == os.path.dirname(failed)):
            for option, full in given.items():
                if match(full):
                    return CliError(f"cannot write {option} {str(outputs[option])!r}: {e.strerror or e} "
                                    f"({e.filename}); nothing was written")
    return CliError(f"cannot write the output: {e} (nothing was written)")


def _run(system: System, plant: Any, controller: Any, x0: np.ndarray, common: _Common,
         lim: Limits | None = None, values: Mapping[str, Any] | None = None) -> None:
    """Validate the shared options, estimate what the run needs, simulate, write the CSV (and
    plot) together, print the summary."""
    values = {} if values is None else values
    lim = limits(None) if lim is None else lim
    _check_outputs(common)
    setting = integration(system, common)
    check_initial_bound(system, values, x0)
    check_steps(setting, lim)
    T = output_points(setting)
    B = x0.shape[0]
    width = plant.n_states + plant.n_inputs + 1
    # the trajectory (x, u, V), the CSV table (run, t and those), the figure's copy of the lines
    check_memory(8.0 * B * T * (3 * width + 2), f"simulate ({_plural(B, 'run')} x {_count(T)} output points)",
                 "use a larger --t-step, fewer runs or a shorter --t-final", lim)
    stderr = Console(stderr=True)
    try:
        with stderr.status(f"simulating {_plural(B, 'run')} of {system.name} ..."):
            try:
                traj = simulate(plant, controller, x0, setting.t_final, solver=setting.solver,
                                t_eval=setting.t_eval, sample_period=setting.sample_period)
            except LasalleError as e:
                raise CliError(str(e)) from None
        _check_first_rows(system, traj, values)
        from ._atomic import atomic_outputs

        paths = [common.out] + ([common.plot] if common.plot is not None else [])
        try:
            # both files or neither: a figure that cannot be written leaves no new CSV (and the old one whole)
            with atomic_outputs(*paths) as tmps:
                traj.to_csv(tmps[0])
                if common.plot is not None:
                    from .plots import plot_trajectory, save_figure

                    save_figure(plot_trajectory(traj), tmps[1])
        except OSError as e:
            raise _cannot_write(e, {"--out": common.out, "--plot": common.plot}) from None
    except KeyboardInterrupt:
        typer.echo(f"Interrupted: nothing was written ({common.out} is as it was)", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    _print_summary(system.name, traj, x0, common)
    failed = [s for s in summarize(traj) if s.status is not Status.OK]
    for s in failed:
        typer.echo(
            f"run {s.run} {s.description}; {common.out} holds its finite rows up to t = {s.t_last:g} s", err=True
        )
    if failed:
        raise typer.Exit(EXIT_RUN_FAILED)


def _console() -> Console:
    return Console(width=None if sys.stdout.isatty() else 160, highlight=False)


def _print_summary(name: str, traj: Trajectory, x0: np.ndarray, common: _Common) -> None:
    try:
        m = error_measure(traj)
        summaries = summarize(traj)
    except LasalleError:  # a law without a set point: no error to measure
        m, summaries = None, None
    table = Table(title=escape(f"lasalle simulate {name}: {traj.solver.describe()}"), title_justify="left")
    table.add_column("run", justify="right")
    table.add_column(f"x0 = ({', '.join(traj.plant.state_names)})")
    if m is not None:
        table.add_column(escape(f"final {m.symbol} [{m.unit}]"), justify="right")
        table.add_column(escape("2 % settling [s]"), justify="right")
        table.add_column(escape(f"peak {m.input_symbol} [{m.input_unit}]"), justify="right")
    table.add_column("status")
    for b in range(traj.n_runs):
        desc = traj.describe_status(b)
        status = escape(desc) if traj.status[b] == Status.OK else f"[bold red]{escape(desc)}[/]"
        row = [str(b), "(" + ", ".join(f"{v:g}" for v in x0[b]) + ")"]
        if summaries is not None:
            s = summaries[b]
            row += [f"{s.final_error:.3g}", "not settled" if s.settling_time is None else f"{s.settling_time:.3g}",
                    f"{s.peak_u:.4g}"]
        table.add_row(*row, status)
    console = _console()
    console.print(table)
    rows = int(traj.valid.sum())
    plot = f" and {common.plot}" if common.plot is not None else ""
    console.print(f"wrote {common.out} ({_plural(rows, 'row')}, {_plural(traj.n_runs, 'run')}){plot}")


# ---------------------------------------------------------------------------------------------
# The commands
# ---------------------------------------------------------------------------------------------
app = typer.Typer(
    cls=LasalleGroup,
    name="lasalle",
    help="Model, simulate, verify, sweep and tune Lyapunov-, passivity- and backstepping-based controllers.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
)


def _version(value: bool | None) -> None:
    if value:
        typer.echo(f"lasalle {__version__}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    ctx: typer.Context,
    version: Annotated[
        Optional[bool],
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = None,
    systems: Annotated[
        Optional[list[str]],
        typer.Option("--systems", metavar="PATH",
                     help=f"A Python file or module declaring systems (repeatable; also ${ENV_VAR}, "
                     f"{os.pathsep!r}-separated)."),
    ] = None,
    debug: Annotated[
        bool,
        typer.Option("--debug", help="On an error, also print the Python traceback (for a bug report); the exit "
                     "status is the same."),
    ] = False,
) -> None:
    """Model, simulate, verify, sweep and tune Lyapunov-, passivity- and backstepping-based controllers."""
    ctx.obj = list(systems or [])


def root_systems(ctx: typer.Context) -> list[str]:
    """The root command's ``--systems`` paths (the sub-commands' context reads them here)."""
    root = ctx.find_root()
    return list(root.obj or []) if isinstance(root.obj, list) else []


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
TFinal = Annotated[Optional[float], _opt("--t-final", "End time [s] (default: the system's).", _INT)]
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

#: The integration options of the simulating commands, as (Python name, annotation).
INTEGRATION_OPTIONS: tuple[tuple[str, Any], ...] = (
    ("t_final", TFinal), ("solver", SolverOpt), ("dt", Dt), ("rtol", Rtol), ("atol", Atol),
    ("sample_period", SamplePeriod), ("t_step", TStep),
)

_LIMITS = "Limits"
MaxMemory = Annotated[
    Optional[float],
    _opt("--max-memory", f"Most memory the command may ask for, in GB (default {MEMORY_SHARE:.0%} of this machine's "
         "physical memory); a larger estimate is refused before anything runs.", _LIMITS, "GB"),
]
MaxSteps = Annotated[
    Optional[float],
    _opt("--max-steps", f"Most steps per run of euler / rk4 (default {DEFAULT_MAX_STEPS:,}); a longer run is "
         "refused before anything runs.", _LIMITS, "N"),
]
#: The limit options of the simulating commands, as (Python name, annotation).
LIMIT_OPTIONS: tuple[tuple[str, Any], ...] = (("max_memory", MaxMemory), ("max_steps", MaxSteps))


def _fmt(value: Any) -> str:
    return E.format_numbers(value)


def _choice_enum(o: E.EdgeOption) -> type[enum.Enum]:
    return enum.StrEnum(f"Choice_{o.field}", {c.upper().replace("-", "_"): c for c in (o.choices or ())})


def system_annotations(system: System) -> list[tuple[str, Any]]:
    """``(Python name, Annotated type)`` of every option derived from ``system``'s declaration."""
    out = []
    for o in E.edge_options(system):
        unit = f" [{o.unit}]" if o.unit and o.unit != "-" else (" [-]" if o.unit == "-" else "")
        doc = (o.doc or o.label)
        doc = doc[0].upper() + doc[1:] if doc else o.field
        panel = {"controller": _CTRL, "plant": _PLANT, "initial": _IC}[o.group]
        if o.kind == "initial":
            meta = " ".join(s.upper() for s in o.states)
            ann = Annotated[Optional[list[str] if o.size > 1 else list[float]],
                            _opt(NAMER.name(o.field), f"{doc}{unit} (default {_fmt(o.default)}).", panel, meta)]
        elif o.kind == "vector":
            meta = " ".join(c.upper() for c in (o.components or ()))
            what = "Diagonal of " if o.param is not None and o.param.form == "diagonal" else ""
            ann = Annotated[Optional[str], _opt(NAMER.name(o.field), f"{what}{doc}{unit} (default {_fmt(o.default)}).",
                                                panel, meta)]
        elif o.kind == "number":
            ann = Annotated[Optional[float], _opt(NAMER.name(o.field), f"{doc}{unit} (default {_fmt(o.default)}).",
                                                  panel)]
        elif o.kind == "choice":
            ann = Annotated[Optional[_choice_enum(o)], _opt(NAMER.name(o.field), f"{doc} (default {o.default}).", panel)]
        else:
            req = " and ".join(f"--{k.replace('_', '-')} {v}" for k, v in o.requires.items())
            extra = f"; {req} only" if req else ""
            ann = Annotated[Optional[bool], typer.Option(f"{NAMER.name(o.field)}/{NAMER.name(o.field, False)}",
                                                         help=f"{doc} (default {'on' if o.default else 'off'}{extra}).",
                                                         rich_help_panel=panel)]
        out.append((o.field, ann))
    return out


def make_command(fields: Sequence[tuple[str, Any] | tuple[str, Any, Any]], handler: Callable[..., None],
                 doc: str) -> Callable[..., None]:
    """A function with the keyword signature ``fields`` (for Typer) that calls ``handler(**kw)``.

    ``fields`` holds ``(Python name, Annotated type)`` (default None) or ``(name, type, default)``
    (``inspect.Parameter.empty``: required).

    Raises
    ------
    CliError
        If two fields share a name (a declared parameter named like one of lasalle's options).
    """
    seen = set()
    params = []
    for item in fields:
        name, ann = item[0], item[1]
        default = item[2] if len(item) > 2 else None
        if name in seen:
            raise CliError(f"the option --{name.replace('_', '-')} is declared twice: a parameter is named like one "
                           "of lasalle's own options (rename it, or give it option=...)")
        seen.add(name)
        params.append(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=ann))

    def command(**kw: Any) -> None:
        handler(**kw)

    command.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    command.__annotations__ = {item[0]: item[1] for item in fields}
    command.__doc__ = doc
    return command


def _csv_doc(system: System) -> str:
    cols = ",".join(("run", "t", *system.plant.state_names, *system.plant.input_names, "V"))
    return f"{system.title()}. CSV: {cols}."


def simulate_command(system: System) -> Callable[..., None]:
    """``lasalle simulate SYSTEM``."""

    def handler(**kw: Any) -> None:
        lim = limits(kw["max_memory"], kw["max_steps"])
        plant, controller, values = build_system(system, kw)
        x0 = initial_states(system, values)
        common = _Common(kw["out"], kw["plot"], *(kw[n] for n, _ in INTEGRATION_OPTIONS))
        _run(system, plant, controller, x0, common, lim, values)

    fields = [("out", Out, inspect.Parameter.empty), ("plot", PlotPath), *system_annotations(system),
              *INTEGRATION_OPTIONS, *LIMIT_OPTIONS]
    return make_command(fields, handler, _csv_doc(system))


# ---------------------------------------------------------------------------------------------
# lasalle verify
# ---------------------------------------------------------------------------------------------
_VERIFY = "Verification"
JsonPath = Annotated[Optional[Path], _opt("--json", "Write the certificate as JSON to this file.", _OUT)]
RegionPlot = Annotated[
    Optional[Path],
    _opt("--plot", "Figure of V_dot > 0 on a 2-D slice with the certified level set (.png, .pdf or .svg).", _OUT),
]
Samples = Annotated[Optional[int], _opt("--samples", "Sobol samples of the counterexample search (default 4096).", _VERIFY)]
#: Arrays as long as the Sobol points that evaluating V_dot on them holds at once (an estimate:
#: NumPy evaluates the expression's sub-terms one by one; the largest designs stay below it).
VERIFY_TEMPORARIES = 32
Seed = Annotated[Optional[int], _opt("--seed", "Seed of the search and of the region sampling (default 0).", _VERIFY)]
BoxOpt = Annotated[
    Optional[list[str]],
    _opt("--box", "Bounds of one state for the search, the box proof and the region, STATE=LO:HI (repeatable; "
         "default: the bounds in docs/verify.md).", _VERIFY, metavar="STATE=LO:HI"),
]


@dataclass(frozen=True)
class _VerifyOutput:
    """The options of ``lasalle verify`` that are not about the plant or the controller."""

    json: Path | None
    plot: Path | None
    samples: int | None
    seed: int | None
    max_memory: float | None = None
    box: Mapping[str, tuple[float, float]] | None = None


def verify_command(system: System) -> Callable[..., None]:
    """``lasalle verify SYSTEM``."""
    own = [(n, a) for n, a in system_annotations(system)
           if next(o for o in E.edge_options(system) if o.field == n).kind != "initial"]

    def handler(**kw: Any) -> None:
        try:
            box = E.parse_box(system, kw["box"] or (), NAMER) or None
        except E.EdgeError as e:
            raise edge_error(e) from None
        plant, controller, _ = build_system(system, kw)
        _verify(system.name, plant, controller, _VerifyOutput(kw["json_path"], kw["plot"], kw["samples"], kw["seed"],
                                                              kw["max_memory"], box))

    fields = [*own, ("box", BoxOpt), ("json_path", JsonPath), ("plot", RegionPlot), ("samples", Samples),
              ("seed", Seed), ("max_memory", MaxMemory)]
    return make_command(fields, handler, f"Certify {system.title()}: V_dot <= 0 along the closed loop, and the "
                        "stability it gives (exit 0 only for asymptotic stability, globally or on a certified region).")


def _verify(system: str, plant: Any, controller: Any, opts: _VerifyOutput) -> None:
    """Verify, print the verdict and the evidence, write the JSON and the figure; exit 0 or 1."""
    import json

    from .verify import RegionOptions, Search, verify

    if opts.json is not None and opts.json.exists() and opts.json.is_dir():
        raise CliError(f"--json takes a file path; got the folder {str(opts.json)!r}")
    if opts.plot is not None and opts.plot.suffix.lower() not in PLOT_SUFFIXES:
        raise CliError(f"--plot takes a file ending in {', '.join(PLOT_SUFFIXES)}; got {str(opts.plot)!r}")
    try:
        search = Search(**{k: v for k, v in (("samples", opts.samples), ("seed", opts.seed)) if v is not None})
        region = RegionOptions(**({"seed": opts.seed} if opts.seed is not None else {}))
    except LasalleError as e:
        option = "--samples" if "samples" in str(e) else "--seed"
        value = opts.samples if option == "--samples" else opts.seed
        raise CliError(f"invalid {option} {value}: {e}") from None
    if opts.json is not None and opts.plot is not None and os.path.abspath(opts.json) == os.path.abspath(opts.plot):
        raise CliError(f"--json and --plot name the same file {str(opts.json)!r}; give each its own")
    # the counterexample search evaluates V_dot at every Sobol point (rounded up to a power of
    # two) at once: the points and about VERIFY_TEMPORARIES arrays as long, of 8 bytes each
    points = 1 << max(0, math.ceil(math.log2(search.samples)))
    check_memory(8.0 * points * (plant.n_states + VERIFY_TEMPORARIES),
                 f"the counterexample search (--samples {search.samples}: {_count(points)} Sobol points)",
                 "use fewer --samples", limits(opts.max_memory))
    stderr = Console(stderr=True)
    with stderr.status(f"verifying {system} ..."):
        try:
            cert = verify(plant, controller, search=search, region=region, box=opts.box)
        except LasalleError as e:
            raise CliError(str(e)) from None
    _print_certificate(cert)
    from ._atomic import atomic_outputs

    targets = {k: p for k, p in (("json", opts.json), ("plot", opts.plot)) if p is not None}
    try:
        # both files or neither: a figure that cannot be written leaves no new JSON (and the old one whole)
        with atomic_outputs(*targets.values()) as tmps:
            tmp = dict(zip(targets, tmps))
            if "json" in tmp:
                tmp["json"].write_text(json.dumps(cert.to_json(), indent=2) + "\n")
            if "plot" in tmp:
                from .plots import save_figure
                from .plots.region import plot_region

                save_figure(plot_region(cert), tmp["plot"])
    except OSError as e:
        raise _cannot_write(e, {"--json": opts.json, "--plot": opts.plot}) from None
    written = [str(p) for p in targets.values()]
    if written:
        _console().print(escape("wrote " + " and ".join(written)))
    if not cert.asymptotically_stable:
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
        head = f"region estimate (sampled): {{V <= {r.c:.6g}}}" if r.c > 0 else "region estimate (sampled): none"
        console.print(escape(f"{head}: {r.reason}"))
    _print_stability(console, cert)


_STATUS_STYLE = {"proven": "green", "refuted": "red", "unknown": "yellow", "not needed": "dim"}


def _print_stability(console: Console, cert: Any) -> None:
    """The premises of the stability argument, each with its outcome and how, then the conclusion."""
    st = cert.stability
    if st is None:
        return
    pos, rad = st.positivity, st.radial
    vdot = {"refuted": "refuted: V_dot > 0 at the counterexample above",
            "unknown": "unknown: neither shown nor refuted"}.get(cert.verdict.value, f"proven, {cert.scope}")
    if st.box_proof is not None:
        bp = st.box_proof
        vdot += f" (interval branch and bound on the box: {bp.status.value}, {bp.boxes} sub-boxes)"
    rows = [
        ("V positive definite", pos.status.value, pos.argument),
        ("V radially unbounded", rad.status.value, rad.argument),
        ("V_dot <= 0", cert.verdict.value, vdot),
        ("invariance (LaSalle)", st.invariance_status,
         "V_dot < 0 except at x*, so LaSalle's step is not needed" if st.invariance_status == "not needed"
         else st.invariance.argument),
    ]
    if st.level_set is not None:
        ls = st.level_set
        rows.append(("certified level set", ls.status.value, f"c = {ls.c:.6g}: {ls.reason}"))
    table = Table(title="premises of the stability argument", title_justify="left")
    table.add_column("premise")
    table.add_column("outcome", justify="center")
    table.add_column("how")
    for name, status, how in rows:
        table.add_row(escape(name), f"[{_STATUS_STYLE.get(status, 'white')}]{escape(status)}[/]", escape(str(how)))
    console.print(table)
    style = "bold green" if cert.asymptotically_stable else "bold yellow"
    conclusion = cert.conclusion
    if st.stability.c is not None and "{V <= c}" in conclusion:
        conclusion = conclusion.replace("{V <= c}", f"{{V <= {st.stability.c:.6g}}}")
    console.print(f"conclusion: [{style}]{escape(conclusion)}[/]")
    console.print(escape(f"argument: {cert.argument}"))

# ---------------------------------------------------------------------------------------------
# lasalle systems
# ---------------------------------------------------------------------------------------------
@app.command("systems")
def systems_command(ctx: typer.Context) -> None:
    """List every system found, where it came from, and its parameters with units, defaults and bounds."""
    _print_systems(discover(root_systems(ctx)))


def _bounds(p: Any) -> str:
    parts = [f"{sym} {v:g}" for sym, v in (("> ", p.gt), (">= ", p.ge), ("< ", p.lt), ("<= ", p.le)) if v is not None]
    if p.spd:
        parts.append("SPD")
    elif p.psd:
        parts.append("PSD")
    elif p.symmetric:
        parts.append("symmetric")
    if p.choices:
        parts.append("one of " + ", ".join(p.choices))
    return ", ".join(x.replace("  ", " ") for x in parts) or "finite"


def _print_systems(registry: Registry) -> None:
    console = _console()
    for s in registry.systems.values():
        table = Table(title=escape(f"{s.name}: {s.title()} ({s.origin})"), title_justify="left")
        for col in ("option", "of", "unit", "default", "bounds", "meaning"):
            table.add_column(col)
        for o in E.edge_options(s):
            if o.kind == "flag":
                name = f"{NAMER.name(o.field)}/{NAMER.name(o.field, False)}"
            else:
                name = NAMER.name(o.field)
            bounds = _bounds(o.param) if o.param is not None else ("one run per occurrence" if o.kind == "initial"
                                                                   else "")
            table.add_row(escape(name), o.group, escape(o.unit), escape(_fmt(o.default)), escape(bounds),
                          escape(o.doc))
        console.print(table)
        console.print(escape(f"states {', '.join(s.plant.state_names)}; inputs {', '.join(s.plant.input_names)}; "
                             f"t_final {s.t_final:g} s"))


# ---------------------------------------------------------------------------------------------
# lasalle report
# ---------------------------------------------------------------------------------------------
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
# The system groups, built per invocation from the registry
# ---------------------------------------------------------------------------------------------
#: The command groups whose sub-commands are the systems, with their help.
GROUP_HELP: Mapping[str, str] = MappingProxyType({
    "simulate": "Simulate one system in closed loop; write a CSV, a summary and optionally a figure.",
    "verify": "Certify a design: V_dot <= 0 along the closed loop (proven), a state with V_dot > 0 (refuted), "
              "or unknown. Exit status 0 proven, 1 refuted or unknown, 2 bad input.",
    "sweep": "Sweep gains x initial conditions through the batched simulator; metrics into a resumable Zarr store.",
})
GROUPS = tuple(GROUP_HELP)


def _factories() -> Mapping[str, Callable[[System], Callable[..., None]]]:
    from .cli_sweep import sweep_command

    return {"simulate": simulate_command, "verify": verify_command, "sweep": sweep_command}


def add_system_commands(root: Any, registry: Registry) -> None:
    """Add ``simulate``, ``verify`` and ``sweep`` with one sub-command per system to the click
    group ``root`` (a fresh group per invocation: nothing global is changed)."""
    factories = _factories()
    for group, help_ in GROUP_HELP.items():
        sub = typer.Typer(help=help_, no_args_is_help=True, rich_markup_mode="rich", add_completion=False)
        specs = {}
        for name, system in registry.systems.items():
            sub.command(name)(factories[group](system))
            specs[name] = {**system_option_specs(system), **COMMON_SPECS[group]}
        cmd = typer.main.get_command(sub)
        for name, c in getattr(cmd, "commands", {}).items():
            c.lasalle_specs = specs[name]  # type: ignore[attr-defined]
            c.lasalle_system = registry.systems[name]  # type: ignore[attr-defined]
        cmd.name = group
        root.add_command(cmd, group)


#: The pre-pass specs of each group's own numeric options.
COMMON_SPECS: Mapping[str, Mapping[str, OptionSpec]] = MappingProxyType({
    "simulate": {o: OptionSpec(1, True, False) for o in _INTEGRATION},
    "verify": {"--samples": OptionSpec(1, True, False), "--seed": OptionSpec(1, True, False),
               "--max-memory": OptionSpec(1, True, False)},
    "sweep": {**{o: OptionSpec(1, True, False) for o in _INTEGRATION}, "--ic-random": OptionSpec(1, True, False),
              "--seed": OptionSpec(1, True, False), "--chunk-runs": OptionSpec(1, True, False),
              "--local-cluster": OptionSpec(1, True, False)},
})


from .cli_serve import register as _register_serve  # noqa: E402  (needs the names above)

_register_serve(app)


def main() -> None:
    """Console entry point (``lasalle``)."""
    app(prog_name="lasalle")
