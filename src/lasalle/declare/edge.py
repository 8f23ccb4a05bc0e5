"""From words and numbers to objects: the options of a declared system, for the CLI and the page.

:func:`edge_options` derives, from a :class:`~lasalle.declare.registry.System`, every input a
user can give at the command line (``--kp 10 20``) or in a request (``"params": {"kp": [10,
20]}``), under one snake-case *field* name:

* one per parameter of the plant and of the controller (``option=`` renames it; a matrix takes
  the numbers of its ``form``: every entry, its diagonal, or one number times the identity; a
  choice takes its name);
* one flag or number per field of a choice's class (``shadow`` of ``MRP``), which applies to
  that choice only;
* one per state group (``q0``: ``q1 q2``) and per state outside a group (``xi0``), the initial
  conditions, repeatable (one run per value).

:func:`build` and :func:`initial_states` turn given values into the plant, the controller and
``x0 (B, n)``; what they refuse is an :class:`EdgeError` that carries the field, with a message
whose option names come from a :class:`Namer` (``--q-ref`` at the command line, ``q_ref`` in the
API), so that neither edge parses the other's messages.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..errors import LasalleError, ParameterError, ShapeError
from .fields import Kind, Param
from .registry import System


class EdgeError(LasalleError, ValueError):
    """An input the system refuses, about ``field`` (the snake-case option / request field)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


class Namer(Protocol):
    """How an edge names its inputs in messages."""

    def name(self, field: str, value: Any = None) -> str:
        """The option or field as the user writes it (``--q-ref``; ``--no-shadow`` for a false flag)."""
        ...

    def given(self, field: str, value: Any) -> str:
        """The option with its value, as the user wrote it (``--kp 10 -1``)."""
        ...


class CliNamer:
    """``--q-ref``, ``--no-shadow``, ``--kp 10 -1``."""

    def name(self, field: str, value: Any = None) -> str:
        opt = "--" + field.replace("_", "-")
        if value is False:
            return "--no-" + field.replace("_", "-")
        return opt

    def given(self, field: str, value: Any) -> str:
        if isinstance(value, bool):
            return self.name(field, value)
        return f"{self.name(field)} {format_numbers(value)}".strip()


class FieldNamer:
    """``q_ref``, ``shadow=false``, ``kp = [10, -1]`` (the API's request fields)."""

    def name(self, field: str, value: Any = None) -> str:
        if isinstance(value, bool):
            return f"{field}={'true' if value else 'false'}"
        return field

    def given(self, field: str, value: Any) -> str:
        if isinstance(value, bool):
            return self.name(field, value)
        return f"{field} {format_numbers(value)}".strip()


def format_numbers(value: Any) -> str:
    """``10 -1`` for ``[10, -1]``, ``2`` for ``2.0``, a choice's name as it is."""
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        return " ".join(format_numbers(v) for v in np.ravel(np.asarray(value, dtype=object)))
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


@dataclass(frozen=True)
class EdgeOption:
    """One input of a system at the command line and in the API.

    Attributes
    ----------
    field : str
        Snake-case name: the request field, and the option ``--field-name``.
    kind : str
        ``"number"``, ``"vector"`` (``size`` numbers), ``"choice"``, ``"flag"`` or ``"initial"``
        (a state group's initial value: ``size`` numbers, repeatable).
    group : str
        ``"controller"``, ``"plant"`` or ``"initial"``.
    size : int
        Numbers per value.
    """

    field: str
    kind: str
    group: str
    size: int
    unit: str
    label: str
    doc: str
    default: Any
    soft: tuple[float, float] | None = None
    step: float | None = None
    choices: tuple[str, ...] | None = None
    components: tuple[str, ...] | None = None
    requires: Mapping[str, Any] = field(default_factory=dict)
    role: str | None = None
    param: Param | None = None
    states: tuple[str, ...] = ()
    sub: tuple[str, str] | None = None  #: (choice field, field of the choice's class)
    meaning: str = ""

    @property
    def numeric(self) -> bool:
        """Whether the option takes numbers (numbers, vectors, initial states)."""
        return self.kind in ("number", "vector", "initial")

    @property
    def repeatable(self) -> bool:
        """Initial conditions repeat: one run per occurrence."""
        return self.kind == "initial"


def _unit_text(units: Sequence[str]) -> str:
    return units[0] if all(u == units[0] for u in units) else ", ".join(units)


def edge_options(system: System) -> tuple[EdgeOption, ...]:
    """Every input of ``system``: the controller's parameters, the initial states, the plant's."""
    plant_cls, ctrl_cls = system.plant, system.controller
    plant, ctrl = system.defaults()
    out: list[EdgeOption] = []
    for group, cls, obj in (("controller", ctrl_cls, ctrl), ("plant", plant_cls, plant)):
        for p in cls.parameters():
            out.append(_param_option(p, group, getattr(obj, p.name)))
            if p.kind is Kind.CHOICE:
                out += _sub_options(p, group, getattr(obj, p.name))
        if group == "controller":
            out += _initial_options(system)
    fields = [o.field for o in out]
    dup = sorted({f for f in fields if fields.count(f) > 1})
    if dup:
        from ..errors import DeclarationError

        raise DeclarationError(f"system {system.name}: the options {dup} repeat (rename a parameter or give option=)")
    return tuple(out)


def _param_option(p: Param, group: str, value: Any) -> EdgeOption:
    unit = p.unit
    if p.kind is Kind.CHOICE:
        names = tuple(p.choices or ())
        return EdgeOption(field=p.option, kind="choice", group=group, size=1, unit="", label=p.display, doc=p.doc,
                          default=p.choice_name(value), choices=names, requires=dict(p.requires), role=p.role, param=p)
    if p.kind is Kind.FLAG:
        return EdgeOption(field=p.option, kind="flag", group=group, size=1, unit="", label=p.display, doc=p.doc,
                          default=bool(value), requires=dict(p.requires), role=p.role, param=p)
    if p.kind is Kind.NUMBER:
        return EdgeOption(field=p.option, kind="number", group=group, size=1, unit=unit, label=p.display, doc=p.doc,
                          default=float(value), soft=p.soft, step=p.step, requires=dict(p.requires), role=p.role,
                          param=p, meaning=f"{p.name} [{unit}]")
    numbers = p.to_edge(value)
    comps = p.components()
    size = p.edge_size()
    kind = "number" if size == 1 else "vector"
    label = p.display if p.form != "diagonal" or p.label else f"{p.name} diag"
    if p.form == "diagonal":
        meaning = f"the diagonal {' '.join(comps or ())} [{unit}]"
    elif size == 1:
        meaning = f"{p.name}, times I [{unit}]"
    elif len(p.shape or ()) == 2:
        meaning = f"{' '.join(comps or ())}, row by row [{unit}]"
    else:
        meaning = f"{' '.join(p.set_point) if p.set_point else ' '.join(comps or ())} [{unit}]"
    return EdgeOption(field=p.option, kind=kind, group=group, size=size, unit=unit, label=label, doc=p.doc,
                      default=numbers[0] if size == 1 else numbers, soft=p.soft, step=p.step,
                      components=tuple(comps) if comps else None, requires=dict(p.requires), role=p.role, param=p,
                      meaning=meaning)


def _sub_options(p: Param, group: str, value: Any) -> list[EdgeOption]:
    out = []
    for key, v in (p.choices or {}).items():
        if not (isinstance(v, type) and dataclasses.is_dataclass(v)):
            continue
        for f in dataclasses.fields(v):
            if f.default is dataclasses.MISSING:
                continue
            kind = "flag" if isinstance(f.default, bool) else "number"
            current = getattr(value, f.name, f.default) if isinstance(value, v) else f.default
            out.append(EdgeOption(field=f.name, kind=kind, group=group, size=1, unit="", label=f"{v.__name__} {f.name}",
                                  doc=f"{f.name} of {p.option} {key}", default=current,
                                  requires={p.option: key}, sub=(p.option, f.name)))
    return out


def _initial_options(system: System) -> list[EdgeOption]:
    plant_cls = system.plant
    x0 = system.x0()
    by_name = {s.name: s for s in plant_cls.states}
    out = []
    for gname, members in plant_cls.state_groups():
        states = [by_name[m] for m in members]
        idx = [plant_cls.state_names.index(m) for m in members]
        units = [s.unit for s in states]
        ranges = [s.range for s in states if s.range is not None]
        soft = (min(r[0] for r in ranges), max(r[1] for r in ranges)) if ranges else None
        steps = [s.slider_step() for s in states if s.slider_step() is not None]
        unit = _unit_text(units)
        out.append(EdgeOption(
            field=f"{gname}0", kind="initial", group="initial", size=len(members), unit=unit,
            label=f"{gname}(0)", doc=", ".join(s.doc for s in states if s.doc) or f"initial {gname}",
            default=[float(x0[i]) for i in idx], soft=soft, step=min(steps) if steps else None,
            components=tuple(members) if len(members) > 1 else None, states=tuple(members),
            meaning=f"{' '.join(members)} [{unit}]",
        ))
    return out


# ---------------------------------------------------------------------------------------------
# Given values -> objects
# ---------------------------------------------------------------------------------------------
def _option(options: Sequence[EdgeOption], name: str) -> EdgeOption | None:
    return next((o for o in options if o.field == name), None)


def _effective(options: Sequence[EdgeOption], values: Mapping[str, Any], name: str) -> Any:
    if name in values and values[name] is not None:
        return values[name]
    o = _option(options, name)
    return None if o is None else o.default


def _check_requires(options: Sequence[EdgeOption], values: Mapping[str, Any], namer: Namer) -> None:
    for o in options:
        if not o.requires or values.get(o.field) is None:
            continue
        bad = {k: v for k, v in o.requires.items() if str(_effective(options, values, k)) != str(v)}
        if not bad:
            continue
        need = " and ".join(f"{namer.name(k)} {v}" for k, v in o.requires.items())
        got = " and ".join(f"{namer.name(k)} {_effective(options, values, k)}" for k in bad)
        shown = namer.given(o.field, values[o.field])
        if o.role:
            raise EdgeError(f"{namer.name(o.field)} is {o.role} of {need} only; got {shown} with {got}", o.field)
        raise EdgeError(f"{namer.name(o.field, values[o.field])} applies to {need} only; got {shown} with {got}",
                        o.field)


def _value(o: EdgeOption, v: Any, values: Mapping[str, Any], options: Sequence[EdgeOption]) -> Any:
    """The parameter value of option ``o`` from its edge value ``v``."""
    p = o.param
    assert p is not None
    if o.kind == "choice":
        if p.enum is not None:
            return str(v)
        chosen = p.from_name(str(v))
        subs = {s.sub[1]: values[s.field] for s in options if s.sub is not None and s.sub[0] == o.field
                and values.get(s.field) is not None}
        return dataclasses.replace(chosen, **subs) if subs else chosen
    if o.kind == "flag":
        return bool(v)
    if p.kind is Kind.ARRAY:
        nums = [float(x) for x in np.ravel(np.asarray(v, dtype=np.float64))]
        return p.from_edge(nums)
    return float(np.ravel(np.asarray(v, dtype=np.float64))[0]) if not isinstance(v, (int, float)) else float(v)


def build(system: System, values: Mapping[str, Any], namer: Namer | None = None) -> tuple[Any, Any]:
    """The plant and the controller of ``system`` with the given edge values (None: default).

    Parameters
    ----------
    values : mapping field -> value
        Numbers (a number, or a list for a vector), a choice's name, a flag; fields of the
        initial conditions are ignored here.

    Raises
    ------
    EdgeError
        Naming the field (for a rule between several parameters, the first of them).
    """
    namer = namer or CliNamer()
    options = edge_options(system)
    known = {o.field for o in options}
    unknown = [k for k, v in values.items() if v is not None and k not in known]
    if unknown:
        raise EdgeError(f"{namer.name(unknown[0])} is not an input of {system.name}", unknown[0])
    _check_requires(options, values, namer)
    # a choice's class field given without the choice itself: it applies to the default choice
    out = []
    for group, cls in (("plant", system.plant), ("controller", system.controller)):
        kwargs: dict[str, Any] = {}
        given: dict[str, str] = {}
        for o in options:
            if o.group != group or o.param is None:
                continue
            v = values.get(o.field)
            subs_given = any(values.get(s.field) is not None for s in options if s.sub and s.sub[0] == o.field)
            if v is None and not subs_given:
                continue
            if v is None:
                v = o.default
            kwargs[o.param.name] = _value(o, v, values, options)
            given[o.param.name] = o.field
        out.append(_construct(cls, kwargs, given, options, values, namer))
    return out[0], out[1]


def _construct(cls: type, kwargs: dict[str, Any], given: dict[str, str], options: Sequence[EdgeOption],
               values: Mapping[str, Any], namer: Namer) -> Any:
    try:
        return cls(**kwargs)
    except (ParameterError, ShapeError) as e:
        names = list(getattr(e, "fields", ()) or ())
        by_param = {o.param.name: o for o in options if o.param is not None and o.param.owner in
                    {c.__name__ for c in cls.__mro__}}
        opts = [by_param[n] for n in names if n in by_param]
        if not opts:
            raise EdgeError(str(e)) from None
        if len(opts) == 1:
            o = opts[0]
            label = namer.given(o.field, _effective(options, values, o.field))
        else:
            shown = ", ".join(f"{o.param.name} = {format_numbers(_effective(options, values, o.field))}"
                              for o in opts if o.param is not None)
            label = "/".join(namer.name(o.field) for o in opts) + f" ({shown})"
        raise EdgeError(f"invalid {label}: {e}", opts[0].field) from None


def initial_states(system: System, values: Mapping[str, Any], namer: Namer | None = None) -> np.ndarray:
    """``x0 (B, n)`` from the initial-condition fields (a vector, or a list of vectors: one run each).

    An option given once (or not at all: its default) applies to every run; the run count is
    the largest count given.

    Raises
    ------
    EdgeError
        If two options are given with different counts (neither 1), or a value has the wrong
        length or is not finite.
    """
    namer = namer or CliNamer()
    opts = [o for o in edge_options(system) if o.kind == "initial"]
    runs: dict[str, list[tuple[float, ...]]] = {}
    for o in opts:
        v = values.get(o.field)
        if v is None:
            continue
        rows = v if (isinstance(v, (list, tuple)) and v and isinstance(v[0], (list, tuple, np.ndarray))) else [v]
        clean = []
        for r in rows:
            nums = tuple(float(x) for x in np.ravel(np.asarray(r, dtype=np.float64)))
            if len(nums) != o.size:
                raise EdgeError(f"{namer.name(o.field)} takes {o.size} numbers ({o.meaning}); got {len(nums)}", o.field)
            if not all(math.isfinite(x) for x in nums):
                raise EdgeError(f"{namer.name(o.field)} takes finite numbers; got {format_numbers(nums)}", o.field)
            clean.append(nums)
        runs[o.field] = clean
    counts = {k: len(v) for k, v in runs.items()}
    B = max(counts.values(), default=1)
    for k, n in counts.items():
        if n not in (1, B):
            longest = next(f for f, m in counts.items() if m == B)
            raise EdgeError(
                f"{namer.name(k)} was given {n} times but {namer.name(longest)} {B} times; give each "
                f"initial-condition option once (it then applies to every run) or once per run ({B} times)", k)
    x0 = np.empty((B, system.plant.n_states))
    names = system.plant.state_names
    for o in opts:
        rows = runs.get(o.field, [tuple(o.default)])
        block = np.array(rows * B if len(rows) == 1 else rows, dtype=np.float64)
        for j, s in enumerate(o.states):
            x0[:, names.index(s)] = block[:, j]
    return x0


# ---------------------------------------------------------------------------------------------
# Integration settings
# ---------------------------------------------------------------------------------------------
#: Solver names at the edges.
SOLVER_NAMES = ("euler", "rk4", "dopri5")

#: Most output samples per run that ``t_step`` may ask for.
MAX_OUTPUT_POINTS = 10_000_000


@dataclass(frozen=True)
class Integration:
    """A run's integration settings as objects: the solver, ``t_eval`` (None: the default) and
    the sample period (None: continuous feedback)."""

    t_final: float
    solver: Any
    t_eval: np.ndarray | None
    sample_period: float | None


def _positive(namer: Namer, field: str, value: float | None, unit: str) -> None:
    if value is not None and not value > 0:
        raise EdgeError(f"{namer.name(field)} must be > 0 [{unit}]; got {value:g}", field)


def _at_most_t_final(namer: Namer, field: str, value: float | None, t_final: float) -> None:
    if value is not None and value > t_final:
        raise EdgeError(f"{namer.name(field)} must be <= {namer.name('t_final')} = {t_final:g} s; got {value:g}",
                        field)


def check_period(namer: Namer, field: str, value: float | None, t_final: float) -> None:
    """``value`` (a step, period or spacing [s]) is > 0 and at most ``t_final``.

    Raises
    ------
    EdgeError
        Naming ``field``.
    """
    _positive(namer, field, value, "s")
    _at_most_t_final(namer, field, value, t_final)


def integration(*, t_final: float, solver: str | None, dt: float | None, rtol: float | None, atol: float | None,
                sample_period: float | None, t_step: float | None, namer: Namer | None = None) -> Integration:
    """The solver, output grid and sample period of the given settings (None: default).

    Raises
    ------
    EdgeError
        Naming the setting: ``dt`` with an adaptive solver, ``rtol`` with a fixed step, a value
        <= 0, a step longer than ``t_final``, too many output points.
    """
    from ..sim import RK4, Dopri5, Euler

    namer = namer or CliNamer()
    for name_, value in (("t_final", t_final), ("dt", dt), ("rtol", rtol), ("atol", atol),
                         ("sample_period", sample_period), ("t_step", t_step)):
        if value is not None and not math.isfinite(value):
            raise EdgeError(f"{namer.name(name_)} must be finite; got {value}", name_)
    _positive(namer, "t_final", t_final, "s")
    name = "dopri5" if solver is None else str(solver)
    if name not in SOLVER_NAMES:
        raise EdgeError(f"{namer.name('solver')} must be one of {', '.join(SOLVER_NAMES)}; got {name!r}", "solver")
    if name in ("euler", "rk4"):
        for field, v in (("rtol", rtol), ("atol", atol)):
            if v is not None:
                raise EdgeError(
                    f"{namer.name(field)} applies to {namer.name('solver')} dopri5 (error-controlled steps); "
                    f"{namer.name('solver')} {name} takes a fixed step {namer.name('dt')}; got {namer.name(field)} {v:g}",
                    field)
        if dt is None:
            raise EdgeError(f"{namer.name('solver')} {name} needs {namer.name('dt')}, its fixed step [s] (e.g. "
                            f"{namer.name('dt')} 0.001); got no {namer.name('dt')}", "dt")
        _positive(namer, "dt", dt, "s")
        _at_most_t_final(namer, "dt", dt, t_final)
        the_solver: Any = (Euler if name == "euler" else RK4)(dt=dt)
    else:
        if dt is not None:
            default = " (the default)" if solver is None else ""
            raise EdgeError(
                f"{namer.name('dt')} applies to {namer.name('solver')} euler or rk4 (fixed step); the solver is "
                f"dopri5{default}, which chooses its steps from {namer.name('rtol')}/{namer.name('atol')}; got "
                f"{namer.name('dt')} {dt:g}", "dt")
        _positive(namer, "rtol", rtol, "-")
        _positive(namer, "atol", atol, "-")
        kwargs = {k: v for k, v in (("rtol", rtol), ("atol", atol)) if v is not None}
        try:
            the_solver = Dopri5(**kwargs)
        except ParameterError as e:
            field = next((k for k in kwargs if str(e).startswith(k)), "rtol")
            raise EdgeError(f"invalid {namer.given(field, kwargs[field])}: {_rename(str(e), namer)}", field) from None
    _positive(namer, "sample_period", sample_period, "s")
    _at_most_t_final(namer, "sample_period", sample_period, t_final)
    t_eval = None
    if t_step is not None:
        _positive(namer, "t_step", t_step, "s")
        _at_most_t_final(namer, "t_step", t_step, t_final)
        n = int(math.floor(t_final / t_step * (1.0 + 1e-12)))
        if n + 1 > MAX_OUTPUT_POINTS:
            raise EdgeError(
                f"{namer.name('t_step')} {t_step:g} asks for {n + 1} output points per run; at most "
                f"{MAX_OUTPUT_POINTS} are allowed (use a larger {namer.name('t_step')})", "t_step")
        grid = np.minimum(np.arange(n + 1) * t_step, t_final)
        if t_final - grid[-1] > 1e-9 * t_step:
            grid = np.append(grid, t_final)
        else:
            grid[-1] = t_final
        t_eval = grid
    return Integration(t_final=float(t_final), solver=the_solver, t_eval=t_eval, sample_period=sample_period)


def _rename(message: str, namer: Namer) -> str:
    """A library message with its first word, a field name, as the edge writes it."""
    head, _, rest = message.partition(" ")
    return f"{namer.name(head)} {rest}" if head.isidentifier() else message


def parse_box(system: System, texts: Sequence[str], namer: Namer | None = None, field: str = "box"
              ) -> dict[str, tuple[float, float]]:
    """``{"dq": (-5.0, 5.0)}`` from ``["dq=-5:5", ...]`` (``verify --box NAME=LO:HI``).

    Raises
    ------
    EdgeError
        For a name that is not a state (the message lists them), ``LO >= HI``, a bound that is
        not a finite number, a state given twice, or text not of the form ``NAME=LO:HI``.
    """
    namer = namer or CliNamer()
    states = system.plant.state_names
    out: dict[str, tuple[float, float]] = {}
    for text in texts:
        name, eq, spec = str(text).partition("=")
        name = name.strip()
        parts = spec.split(":")
        if not eq or not name or len(parts) != 2:
            raise EdgeError(f"{namer.name(field)} is written STATE=LO:HI (e.g. {states[0]}=-1:1); got {text!r}", field)
        if name not in states:
            raise EdgeError(f"{namer.name(field)} {text}: {name!r} is not a state of {system.name}; the states are "
                            f"{', '.join(states)}", field)
        try:
            lo, hi = (parse_number(p) for p in parts)
        except ValueError:
            raise EdgeError(f"{namer.name(field)} {text}: LO and HI must be numbers ({NUMBER_FORM})", field) from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise EdgeError(f"{namer.name(field)} {text}: the bounds must be finite; got [{lo:g}, {hi:g}]", field)
        if not lo < hi:
            raise EdgeError(f"{namer.name(field)} {text}: LO must be < HI; got [{lo:g}, {hi:g}]", field)
        if name in out:
            raise EdgeError(f"{namer.name(field)} {name} was given twice", field)
        out[name] = (lo, hi)
    return out


_NUMBER = re.compile(r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf|infinity|nan)", re.IGNORECASE)

#: How a number is written, for the messages.
NUMBER_FORM = "numbers are written with ASCII digits, e.g. 10, -0.5, 1e-3"


def parse_number(text: str) -> float:
    """``text`` as a float, written in ASCII (``10``, ``-0.5``, ``1e-3``, ``inf``, ``nan``).

    Raises
    ------
    ValueError
        For anything else, including what ``float`` alone would take: full-width or other
        Unicode digits, underscores (``1_0``), surrounding text.
    """
    t = text.strip()
    if not _NUMBER.fullmatch(t):
        raise ValueError(f"not a number: {text!r} ({NUMBER_FORM})")
    return float(t)
