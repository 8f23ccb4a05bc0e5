"""``Plant`` and ``Controller``: a system declared once, as a class.

A subclass lists its states, inputs and parameters and writes its formulas as static methods;
the class is then turned into a frozen, keyword-only dataclass whose constructor checks every
:class:`~lasalle.declare.fields.Param` rule (``Pendulum(m=2.0)``), and every consumer of
lasalle (the compiled simulator, ``verify``, the metrics, sweeps, plots, the command line, the
page) reads the declaration.  See ``docs/systems.md``.

Formula members
---------------
Plant:       ``f(p, x, u)`` (required), ``energy(p, x)``, ``supply(p, x, u)`` (the supply rate
             for which ``energy`` is a storage function), ``event(p, x)`` / ``switch(p, x)``
             (a state representation that must change during a run: the kernel switches where
             ``event`` becomes negative, to ``switch``'s state), ``derived(p)`` (extra values
             computed once per parameter set, e.g. an inverse), ``inertia(p, x)`` /
             ``coriolis(p, x)`` (for mechanical plants: the evidence that ``Mdot - 2C`` is
             skew-symmetric).
Controller:  ``control(p, c, x)`` and ``storage(p, c, x)`` (required), ``supply(p, c, x, u)``
             (the passivity monitor's and ``verify``'s supply rate), ``equilibrium(p, c)`` (the
             state the design regulates to; default: the set points, zero elsewhere),
             ``coordinates(p, c, x)`` (a change of coordinates in which ``verify`` may prove
             ``V_dot <= 0``, ``{"z": ("xi", expr)}``), ``derived(c)`` (as for a plant).

``p`` and ``c`` are the plant's and the controller's parameters by name (named tuples),
``x`` and ``u`` tuples in the declared order.  The members are consumed by the declaration:
the class keeps NumPy methods in their place (``plant.dynamics(x, u)``, ``controller.u(plant,
x)``, ``controller.V(plant, x)``, ``controller.V_dot(plant, x)``), batch first, and
``cls.formula(name)`` gives the formula itself.
"""

from __future__ import annotations

import collections
import dataclasses
import inspect
import math
import types
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._formula import pure
from ..errors import DeclarationError, IncompatibleSystemError, ParameterError, ShapeError
from . import formulas as F
from .fields import Input, Kind, Param, State, sub_options

#: Formula members of a plant, of a controller.
PLANT_MEMBERS = ("f", "energy", "supply", "event", "switch", "derived", "inertia", "coriolis")
CONTROLLER_MEMBERS = ("control", "storage", "supply", "equilibrium", "coordinates", "derived")

#: Class attributes of a declaration that are not parameters.
PLANT_ATTRIBUTES = frozenset({"states", "inputs", "groups", "title", "positions", "velocities", "abstract",
                              "panel_labels"})
CONTROLLER_ATTRIBUTES = frozenset({
    "plant", "name", "title", "x0", "t_final", "set_points", "damping", "output", "abstract", "plant_type",
    "storage_unit", "storage_label", "region_slice",
})

_RESERVED = frozenset({
    "params", "dynamics", "u", "V", "V_dot", "formula", "check", "describe", "evaluate", "n_states", "n_inputs",
    "state_names", "input_names", "state_units", "input_units", "replace",
}) | PLANT_ATTRIBUTES | CONTROLLER_ATTRIBUTES | set(PLANT_MEMBERS) | set(CONTROLLER_MEMBERS)


# ---------------------------------------------------------------------------------------------
# Parameter values as formulas read them: nested tuples and named tuples of numbers
# ---------------------------------------------------------------------------------------------
def flatten(value: Any) -> list[Any]:
    """The numbers of a formula value in order (depth first)."""
    if isinstance(value, tuple):
        out: list[Any] = []
        for v in value:
            out += flatten(v)
        return out
    return [value]


def template(value: Any) -> Any:
    """The structure of a formula value: ``None`` for a number, else ``(namedtuple class or
    None, children)``."""
    if isinstance(value, tuple):
        cls = type(value) if hasattr(value, "_fields") else None
        return (cls, tuple(template(v) for v in value))
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"a parameter must read as numbers in formulas; got {value!r}")
    return None


def rebuild(tpl: Any, leaves: Sequence[Any], start: int = 0) -> tuple[Any, int]:
    """The formula value of structure ``tpl`` from ``leaves[start:]``; and the next index."""
    if tpl is None:
        return leaves[start], start + 1
    cls, children = tpl
    items = []
    for ch in children:
        v, start = rebuild(ch, leaves, start)
        items.append(v)
    return (cls(*items) if cls is not None else tuple(items)), start


def render(tpl: Any, source: str, start: int, classes: dict[Any, str]) -> tuple[str, int]:
    """Python source of the formula value of structure ``tpl`` read from ``source[start:]``.

    ``classes`` maps each named-tuple class to the global name the generated code uses.
    """
    if tpl is None:
        return f"{source}[{start}]", start + 1
    cls, children = tpl
    parts = []
    for ch in children:
        s, start = render(ch, source, start, classes)
        parts.append(s)
    if cls is not None:
        if cls not in classes:
            classes[cls] = f"_N{len(classes)}"
        return f"{classes[cls]}({', '.join(parts)})", start
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")", start


def _numbers(value: Any, convert: Any) -> Any:
    """``value`` with every number replaced by ``convert(number)`` (structure kept)."""
    if isinstance(value, tuple):
        items = [_numbers(v, convert) for v in value]
        return type(value)(*items) if hasattr(value, "_fields") else tuple(items)
    return convert(value)


# ---------------------------------------------------------------------------------------------
# The common base
# ---------------------------------------------------------------------------------------------
class Declared:
    """What plants and controllers share: parameters, formulas, value semantics."""

    abstract: ClassVar[bool] = True
    __params__: ClassVar[tuple[Param, ...]] = ()
    __formulas__: ClassVar[Mapping[str, types.FunctionType]] = types.MappingProxyType({})
    __formula_members__: ClassVar[Mapping[str, Any]] = types.MappingProxyType({})
    #: The named tuple of the formula parameters, its layout and the derived names.
    __values_type__: ClassVar[type]
    __layout__: ClassVar[Any]
    __derived_names__: ClassVar[tuple[str, ...]] = ()
    _members: ClassVar[tuple[str, ...]] = ()
    _attributes: ClassVar[frozenset[str]] = frozenset()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("abstract", False):
            return
        cls.abstract = False
        _collect(cls)
        cls._declare()
        _make_dataclass(cls)
        cls._trial()

    # -- hooks of the two kinds ---------------------------------------------------------------
    @classmethod
    def _declare(cls) -> None:  # pragma: no cover - overridden
        pass

    @classmethod
    def _trial(cls) -> None:  # pragma: no cover - overridden
        pass

    # -- construction --------------------------------------------------------------------------
    def __post_init__(self) -> None:
        for p in type(self).__params__:
            object.__setattr__(self, p.name, p.convert(getattr(self, p.name)))
        check = getattr(self, "check", None)
        if check is not None:
            try:
                check()
            except ParameterError as e:
                if e.owner is None:
                    e.owner = type(self).__name__
                raise
        object.__setattr__(self, "_cache", {})

    @classmethod
    def formula(cls, name: str) -> types.FunctionType | None:
        """The declared formula ``name`` (``"f"``, ``"control"`` ...), or None when absent."""
        return cls.__formulas__.get(name)

    @classmethod
    def parameters(cls) -> tuple[Param, ...]:
        """The declared parameters, in order."""
        return cls.__params__

    # -- the values formulas read --------------------------------------------------------------
    def values(self) -> Any:
        """The parameters as the NumPy back-end's formulas read them (``p.m``, ``c.Kp[0][1]``)."""
        cache = self._cache
        if "values" not in cache:
            cache["values"] = self._values(lambda p, v: p.code(getattr(self, p.name)), exact=False)
        return cache["values"]

    def _values(self, code: Any, exact: bool) -> Any:
        cls = type(self)
        base = {p.name: code(p, getattr(self, p.name)) for p in cls.__params__}
        derived = cls.formula("derived")
        extra: Mapping[str, Any] = {}
        if derived is not None:
            partial = _partial_type(cls)(**base)
            ns = F.sympy_namespace() if exact else np
            fn = pure(derived, ns, constant=_rational if exact else None)
            extra = fn(partial)
            if not isinstance(extra, Mapping) or tuple(extra) != cls.__derived_names__:
                raise DeclarationError(
                    f"{cls.__name__}.derived must return a dict with the keys {list(cls.__derived_names__)} "
                    f"(always the same); got {extra!r}"
                )
        return cls.__values_type__(**base, **extra)

    def symbolic_values(self, gains: dict[Any, float] | None = None) -> Any:
        """The parameters as exact SymPy numbers (``0.242 -> 121/500``); choice codes stay integers.

        With ``gains`` (a dict), the controller's scalar parameters declared ``gt=0`` (or
        ``symbolic=True``) whose value is > 0 become positive symbols, recorded in ``gains``
        with their values, so that a proof holds for every positive value.
        """
        import sympy as sp

        is_controller = isinstance(self, Controller)

        def code(p: Param, v: Any) -> Any:
            value = p.code(v)
            if p.kind is Kind.CHOICE:
                return _numbers(value, lambda x: int(x) if float(x).is_integer() else _exact(x))
            if gains is not None and p.symbolic_gain(is_controller) and float(value) > 0:
                s = sp.Symbol(p.name, positive=True)
                gains[s] = float(value)
                return s
            return _numbers(value, _exact)

        return self._values(code, exact=True)

    def params(self) -> NDArray[np.float64]:
        """Every number formulas read, flat (the compiled kernel's parameter row)."""
        cache = self._cache
        if "params" not in cache:
            leaves = flatten(self.values())
            a = np.array([float(v) for v in leaves], dtype=np.float64)
            a.flags.writeable = False
            cache["params"] = a
        return cache["params"]

    # -- value semantics -----------------------------------------------------------------------
    def _key(self) -> tuple[Any, ...]:
        out: list[Any] = []
        for p in type(self).__params__:
            v = getattr(self, p.name)
            out.append((v.shape, (v + 0.0).tobytes()) if isinstance(v, np.ndarray) else v)
        return tuple(out)

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__qualname__, self._key()))

    def __reduce__(self) -> Any:
        origin = type(self).__dict__.get("__lasalle_origin__")
        kwargs = {p.name: getattr(self, p.name) for p in type(self).__params__}
        if origin is not None:
            from .registry import rebuild_declared

            return rebuild_declared, (origin, type(self).__qualname__, kwargs)
        return _construct, (type(self), kwargs)

    def describe(self) -> str:
        """One line naming the object for captions: ``title``, else the docstring's first line."""
        cls = type(self)
        title = cls.__dict__.get("title") or getattr(cls, "title", None)
        if title:
            return str(title)
        doc = inspect.getdoc(cls) or cls.__name__
        return doc.strip().splitlines()[0].rstrip(".")

    def parameters_line(self) -> str:
        """``m = 1 kg, l = 0.5 m, ...`` for a caption."""
        parts = []
        for p in type(self).__params__:
            v = getattr(self, p.name)
            if p.kind is Kind.CHOICE:
                parts.append(f"{p.name} = {p.choice_name(v)}")
                continue
            if p.kind is Kind.FLAG:
                parts.append(f"{p.name} = {'on' if v else 'off'}")
                continue
            unit = "" if p.unit in ("-", "") else f" {p.unit}"
            parts.append(f"{p.name} = {format_value(v)}{unit}")
        return ", ".join(parts)


def format_value(v: Any) -> str:
    """A number, vector or matrix for a caption: ``10 I``, ``diag(10, 20)``, ``(0.4, 0)``."""
    a = np.asarray(v, dtype=np.float64)
    if a.ndim == 0:
        return f"{float(a):.4g}"
    if a.ndim == 1:
        return "(" + ", ".join(f"{x:.4g}" for x in a) + ")"
    if not np.any(a):
        return "0"
    if a.shape[0] == a.shape[1] and np.array_equal(a, np.diag(np.diag(a))):
        d = np.diag(a)
        return f"{d[0]:.4g} I" if np.all(d == d[0]) else "diag(" + ", ".join(f"{x:.4g}" for x in d) + ")"
    return "[" + "; ".join(" ".join(f"{x:.4g}" for x in row) for row in a) + "]"


def _construct(cls: type, kwargs: dict[str, Any]) -> Any:
    return cls(**kwargs)


def _exact(v: Any) -> Any:
    import sympy as sp

    v = float(v)
    if not math.isfinite(v):
        raise ParameterError(f"cannot make an exact number of {v!r}")
    return sp.Rational(repr(v))


def _rational(c: float) -> Any:
    import sympy as sp

    return sp.Rational(repr(c)) if math.isfinite(c) else c


def _partial_type(cls: type) -> type:
    cached = cls.__dict__.get("__partial_type__")
    if cached is None:
        cached = collections.namedtuple(f"{cls.__name__}Base", [p.name for p in cls.__params__])
        cls.__partial_type__ = cached  # type: ignore[attr-defined]
    return cached


def _collect(cls: type) -> None:
    """Gather the parameters and formula members of ``cls`` and its declared bases."""
    base = next((b for b in cls.__mro__[1:] if isinstance(b, type) and issubclass(b, Declared) and
                 not b.__dict__.get("abstract", False) and "__params__" in b.__dict__), None)
    params: dict[str, Param] = {p.name: p for p in (base.__params__ if base is not None else ())}
    formulas: dict[str, Any] = dict(base.__formulas__) if base is not None else {}
    for name, v in list(cls.__dict__.items()):
        if isinstance(v, Param):
            if name in _RESERVED or name.startswith("_"):
                raise DeclarationError(
                    f"{cls.__name__}.{name}: a parameter may not be named {name!r} (a name lasalle reserves)"
                )
            v.bind(cls.__name__, name)
            params[name] = v
    for name in cls._members:
        v = cls.__dict__.get(name)
        if v is None:
            continue
        if isinstance(v, staticmethod):
            formulas[name] = v.__func__
            delattr(cls, name)
        elif isinstance(v, types.FunctionType):
            first = next(iter(inspect.signature(v).parameters), None)
            if first == "self":
                continue  # an ordinary method of the same name (kept)
            formulas[name] = v
            delattr(cls, name)
        elif isinstance(v, classmethod):
            raise DeclarationError(f"{cls.__name__}.{name} must be a @staticmethod formula, not a classmethod")
        else:
            raise DeclarationError(f"{cls.__name__}.{name} must be a formula (a @staticmethod); got {v!r}")
    for name, fn in dict(cls.__dict__.get("__formula_members__", {})).items():
        if name not in cls._members:
            raise DeclarationError(f"{cls.__name__}.__formula_members__: {name!r} is not a formula member "
                                   f"({', '.join(cls._members)})")
        formulas[name] = fn.__func__ if isinstance(fn, staticmethod) else fn
    for name, fn in formulas.items():
        F.check(fn, cls.__name__, name)
    cls.__params__ = tuple(params.values())
    cls.__formulas__ = types.MappingProxyType(formulas)


def _make_dataclass(cls: type) -> None:
    """Turn the parameters into the fields of a frozen, keyword-only dataclass."""
    own = [p for p in cls.__params__ if isinstance(cls.__dict__.get(p.name), Param)]
    # only the parameters become fields (an annotated class attribute such as ``t_final: float``
    # stays a class attribute)
    annotations: dict[str, Any] = {}
    for p in own:
        annotations[p.name] = Any
        default = p.default
        try:
            hash(default)
            setattr(cls, p.name, dataclasses.field(default=default))
        except TypeError:
            setattr(cls, p.name, dataclasses.field(default_factory=lambda d=default: d))
    cls.__annotations__ = annotations
    dataclasses.dataclass(frozen=True, kw_only=True, eq=False, repr=True)(cls)
    # layout: the formula value's structure, from the defaults
    try:
        default = cls()
    except (ParameterError, ShapeError) as e:
        raise DeclarationError(f"{cls.__name__}: the default parameters break a rule: {e}") from None
    base = {p.name: p.code(getattr(default, p.name)) for p in cls.__params__}
    derived = cls.__formulas__.get("derived")
    names = tuple(base)
    if derived is not None:
        partial = _partial_type(cls)(**base)
        try:
            extra = pure(derived)(partial)
        except Exception as e:  # noqa: BLE001 - any error of a user's formula is a declaration error
            raise DeclarationError(f"{cls.__name__}.derived fails on the default parameters: {_describe(e)}") from None
        if not isinstance(extra, Mapping):
            raise DeclarationError(f"{cls.__name__}.derived must return a dict name -> value; got {extra!r}")
        clash = set(extra) & set(names)
        if clash:
            raise DeclarationError(f"{cls.__name__}.derived returns {sorted(clash)}, which are parameter names")
        cls.__derived_names__ = tuple(extra)
        names = names + tuple(extra)
    cls.__values_type__ = collections.namedtuple(f"{cls.__name__}Values", names)
    try:
        cls.__layout__ = template(default.values())
    except TypeError as e:
        raise DeclarationError(f"{cls.__name__}: {e} (a choice's encode must give numbers)") from None


def _describe(e: BaseException) -> str:
    """One line: the exception, with the file and line of the innermost frame of user code."""
    tb = e.__traceback__
    where = ""
    while tb is not None:
        frame = tb.tb_frame
        if "lasalle/declare" not in frame.f_code.co_filename.replace("\\", "/"):
            where = f" ({frame.f_code.co_filename}, line {tb.tb_lineno}, in {frame.f_code.co_name})"
        tb = tb.tb_next
    return f"{type(e).__name__}: {e}{where}"


def _stack(values: Any, n: int, what: str) -> NDArray[np.float64]:
    """A formula's tuple result as ``(..., n)`` (a bare value is accepted for n = 1)."""
    if not isinstance(values, tuple):
        if n == 1:
            values = (values,)
        else:
            raise DeclarationError(f"{what} must return a tuple of {n} values; got {type(values).__name__}")
    if len(values) != n:
        raise DeclarationError(f"{what} must return {n} values; it returned {len(values)}")
    arrays = np.broadcast_arrays(*(np.asarray(v) for v in values))
    return np.stack([np.asarray(a, dtype=np.result_type(a, np.float64)) for a in arrays], axis=-1)


def _columns(x: ArrayLike, n: int, what: str = "x") -> tuple[NDArray[Any], tuple[NDArray[Any], ...]]:
    a = np.asarray(x)
    if not np.iscomplexobj(a):
        a = np.asarray(a, dtype=np.float64)
    if a.ndim == 0 or a.shape[-1] != n:
        raise ShapeError(f"{what} must have shape (..., {n}); got shape {a.shape}")
    return a, tuple(a[..., i] for i in range(n))


def _trial_state(states: Sequence[State]) -> tuple[float, ...]:
    """A generic state for trial evaluations: off zero, inside the declared ranges."""
    out = []
    for i, s in enumerate(states):
        if s.range is not None:
            lo, hi = s.range
            out.append(lo + (0.55 + 0.03 * i) * (hi - lo))
        else:
            out.append(0.3 + 0.1 * i)
    return tuple(out)


def _try(cls: type, member: str, call: Any) -> Any:
    try:
        with np.errstate(all="ignore"):
            return call()
    except DeclarationError:
        raise
    except Exception as e:  # noqa: BLE001 - any error of a user's formula is a declaration error
        raise DeclarationError(f"{cls.__name__}.{member} fails on the NumPy back-end: {_describe(e)}") from None


# ---------------------------------------------------------------------------------------------
# Plant
# ---------------------------------------------------------------------------------------------
class Plant(Declared):
    """Base class of a plant ``x_dot = f(x, u)``: declare states, inputs, parameters and ``f``.

    Class attributes
    ----------------
    states : tuple of State
    inputs : tuple of Input
    groups : mapping name -> tuple of state names, optional
        States entered together at the command line and on the page: ``{"q": ("q1", "q2")}``
        gives ``--q0 Q1 Q2``; every other state gets ``--<state>0``.
    title : str, optional
        The plant's name in figures (default: the docstring's first line).
    positions, velocities : tuple of str, optional
        For a mechanical plant with ``inertia`` and ``coriolis`` formulas: the generalised
        coordinates and their rates.
    panel_labels : mapping state or input name -> str, optional
        The words of a figure panel's axis label, by any state or input the panel shows
        (``{"q1": "joint angle q"}``); default the components' labels.

    See the module docstring for the formula members.
    """

    abstract = True
    states: ClassVar[tuple[State, ...]] = ()
    inputs: ClassVar[tuple[Input, ...]] = ()
    groups: ClassVar[Mapping[str, tuple[str, ...]]] = types.MappingProxyType({})
    positions: ClassVar[tuple[str, ...]] = ()
    velocities: ClassVar[tuple[str, ...]] = ()
    panel_labels: ClassVar[Mapping[str, str]] = types.MappingProxyType({})
    n_states: ClassVar[int]
    n_inputs: ClassVar[int]
    state_names: ClassVar[tuple[str, ...]]
    input_names: ClassVar[tuple[str, ...]]
    state_units: ClassVar[tuple[str, ...]]
    input_units: ClassVar[tuple[str, ...]]
    _members = PLANT_MEMBERS

    @classmethod
    def _declare(cls) -> None:
        name = cls.__name__
        states, inputs = cls.states, cls.inputs
        if not isinstance(states, (tuple, list)) or not states or not all(isinstance(s, State) for s in states):
            raise DeclarationError(f"{name}.states must be a non-empty tuple of State(...); got {states!r}")
        if not isinstance(inputs, (tuple, list)) or not inputs or not all(isinstance(u, Input) for u in inputs):
            raise DeclarationError(f"{name}.inputs must be a non-empty tuple of Input(...); got {inputs!r}")
        cls.states, cls.inputs = tuple(states), tuple(inputs)
        names = [s.name for s in cls.states] + [u.name for u in cls.inputs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise DeclarationError(f"{name}: state and input names must be distinct; {dup} repeat")
        for p in cls.__params__:
            if p.name in names:
                raise DeclarationError(f"{name}.{p.name}: a parameter may not be named like a state or an input")
        if "f" not in cls.__formulas__:
            raise DeclarationError(f"{name} must declare its dynamics: @staticmethod def f(p, x, u): return (...)")
        if ("event" in cls.__formulas__) != ("switch" in cls.__formulas__):
            raise DeclarationError(f"{name}: event and switch are declared together (where to switch, and to what)")
        if ("inertia" in cls.__formulas__) != ("coriolis" in cls.__formulas__):
            raise DeclarationError(f"{name}: inertia and coriolis are declared together")
        cls.n_states, cls.n_inputs = len(cls.states), len(cls.inputs)
        cls.state_names = tuple(s.name for s in cls.states)
        cls.input_names = tuple(u.name for u in cls.inputs)
        cls.state_units = tuple(s.unit for s in cls.states)
        cls.input_units = tuple(u.unit for u in cls.inputs)
        groups: dict[str, tuple[str, ...]] = {}
        taken: dict[str, str] = {}
        for g, members in dict(cls.groups).items():
            members = (members,) if isinstance(members, str) else tuple(members)
            if not members or any(m not in cls.state_names for m in members):
                raise DeclarationError(f"{name}.groups[{g!r}] must name states of {cls.state_names}; got {members}")
            for m in members:
                if m in taken:
                    raise DeclarationError(f"{name}.groups: state {m} is in both {taken[m]!r} and {g!r}")
                taken[m] = g
            groups[g] = members
        cls.groups = types.MappingProxyType(groups)
        for attr in ("positions", "velocities"):
            v = tuple(getattr(cls, attr))
            if any(s not in cls.state_names for s in v):
                raise DeclarationError(f"{name}.{attr} must name states of {cls.state_names}; got {v}")
            setattr(cls, attr, v)
        if "inertia" in cls.__formulas__ and (not cls.positions or len(cls.positions) != len(cls.velocities)):
            raise DeclarationError(f"{name}: inertia and coriolis need positions and velocities of equal length")

    @classmethod
    def _trial(cls) -> None:
        plant = cls()
        x = np.array(_trial_state(cls.states))
        u = np.full(cls.n_inputs, 0.1)
        dx = _try(cls, "f", lambda: plant.dynamics(x, u))
        if dx.shape != (cls.n_states,):
            raise DeclarationError(f"{cls.__name__}.f must return {cls.n_states} values; got shape {dx.shape}")
        for member in ("energy", "event"):
            if member in cls.__formulas__:
                v = _try(cls, member, lambda m=member: plant.evaluate(m, x))
                if np.shape(v) != ():
                    raise DeclarationError(f"{cls.__name__}.{member} must return one number; got {v!r}")
        if "supply" in cls.__formulas__:
            v = _try(cls, "supply", lambda: plant.evaluate("supply", x, u))
            if np.shape(v) != ():
                raise DeclarationError(f"{cls.__name__}.supply must return one number; got {v!r}")
        if "switch" in cls.__formulas__:
            v = _try(cls, "switch", lambda: plant.evaluate("switch", x))
            if np.shape(v) != (cls.n_states,):
                raise DeclarationError(f"{cls.__name__}.switch must return the {cls.n_states} switched states")

    # -- NumPy methods, batch first ------------------------------------------------------------
    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """``f(x, u)``: ``x (..., n), u (..., m) -> (..., n)``."""
        _, xs = _columns(x, self.n_states)
        _, us = _columns(u, self.n_inputs, "u")
        out = pure(self.formula("f"))(self.values(), xs, us)
        return _stack(out, self.n_states, f"{type(self).__name__}.f")

    def evaluate(self, member: str, *arrays: ArrayLike) -> NDArray[np.float64]:
        """A formula member of the plant on NumPy arrays: ``evaluate("energy", x)``,
        ``evaluate("supply", x, u)``, ``evaluate("switch", x)`` (``(..., n)``).

        Raises
        ------
        IncompatibleSystemError
            If the plant does not declare ``member``.
        """
        fn = self.formula(member)
        if fn is None:
            raise IncompatibleSystemError(f"{type(self).__name__} declares no {member} formula")
        args = [_columns(a, n, w)[1] for a, n, w in
                zip(arrays, (self.n_states, self.n_inputs), ("x", "u"))]
        out = pure(fn)(self.values(), *args)
        if member == "switch":
            return _stack(out, self.n_states, f"{type(self).__name__}.switch")
        if member in ("inertia", "coriolis"):
            return np.asarray(out)
        return np.asarray(out, dtype=np.result_type(np.asarray(out), np.float64))

    def energy(self, x: ArrayLike) -> NDArray[np.float64]:
        """The plant's declared energy ``(..., n) -> (...)``."""
        return self.evaluate("energy", x)

    def panel_label(self, unit: str, names: tuple[str, ...]) -> str:
        """The words of the axis label of a figure panel showing ``names`` (all in ``unit``)."""
        for n in names:
            if n in self.panel_labels:
                return self.panel_labels[n]
        labels = {s.name: s.display for s in (*self.states, *self.inputs)}
        return ", ".join(labels[n] for n in names)

    @classmethod
    def state_index(cls, name: str) -> int:
        """Position of state ``name``.

        Raises
        ------
        ParameterError
            Listing the states.
        """
        if name not in cls.state_names:
            raise ParameterError(f"{name!r} is not a state of {cls.__name__}; the states are {', '.join(cls.state_names)}")
        return cls.state_names.index(name)

    @classmethod
    def state_groups(cls) -> tuple[tuple[str, tuple[str, ...]], ...]:
        """The states as the command line and the page enter them: ``(("q", ("q1", "q2")),
        ("xi", ("xi",)), ...)`` in state order (a group where the first of its states is)."""
        out = []
        done: set[str] = set()
        for s in cls.state_names:
            if s in done:
                continue
            g = next((g for g, m in cls.groups.items() if s in m), None)
            members = cls.groups[g] if g is not None else (s,)
            out.append((g if g is not None else s, members))
            done |= set(members)
        return tuple(out)


# ---------------------------------------------------------------------------------------------
# Controller
# ---------------------------------------------------------------------------------------------
class Controller(Declared):
    """Base class of a state-feedback law that carries its Lyapunov / storage function.

    Class attributes
    ----------------
    plant : Plant subclass (or a tuple of them)
        The plant the law is designed for; ``None`` for a law written for every plant
        (override :meth:`formulas_for`).
    name : str, optional
        The system's name at the command line and on the page (``lasalle simulate NAME``);
        a controller without one is usable from Python only.
    title : str, optional
        The law in words, for figures (default: the docstring's first line).
    x0 : tuple of float, optional
        Default initial state (default: the equilibrium).
    t_final : float, optional
        Default horizon [s] (default 10).
    set_points : mapping state -> float, optional
        Constant references of states that no parameter sets (``{"rho1": 0.0, ...}``).
    damping : tuple of str, optional
        The damping-injection gains (``("k1",)``) and
    output : tuple of str, optional
        the passive output (``("dq1", "dq2")``): ``verify`` checks that the law without the
        damping injection, plus a free input ``nu``, makes ``V_dot = nu^T y + S`` with
        ``S <= 0`` (the closed loop is passive from ``nu`` to ``y``).
    storage_unit, storage_label : str, optional
        The unit of ``V`` (``"J"``) and its name in figures (``"storage V"``).
    region_slice : (str, str), optional
        The two states of the 2-D slice on which ``verify``'s region figure is drawn.

    See the module docstring for the formula members.
    """

    abstract = True
    plant: ClassVar[Any] = None
    plant_type: ClassVar[Any]
    name: ClassVar[str | None] = None
    title: ClassVar[str | None] = None
    x0: ClassVar[tuple[float, ...] | None] = None
    t_final: ClassVar[float | None] = None
    set_points: ClassVar[Mapping[str, float]] = types.MappingProxyType({})
    damping: ClassVar[tuple[str, ...]] = ()
    output: ClassVar[tuple[str, ...]] = ()
    storage_unit: ClassVar[str] = "-"
    storage_label: ClassVar[str] = "V"
    region_slice: ClassVar[tuple[str, str] | None] = None
    _members = CONTROLLER_MEMBERS

    @classmethod
    def _declare(cls) -> None:
        name = cls.__name__
        plant = cls.plant
        plants = plant if isinstance(plant, tuple) else (plant,)
        if plant is not None and not all(isinstance(p, type) and issubclass(p, Plant) and not p.abstract
                                         for p in plants):
            raise DeclarationError(f"{name}.plant must be a Plant subclass (the plant the law is for); got {plant!r}")
        cls.plant_type = plant if plant is not None else Plant
        if cls.name is not None and not (isinstance(cls.name, str) and cls.name and
                                         all(c.isalnum() or c in "-_" for c in cls.name)):
            raise DeclarationError(f"{name}.name must be a command-line word such as 'pendulum'; got {cls.name!r}")
        generic = cls.formulas_for.__func__ is not Controller.formulas_for.__func__  # type: ignore[attr-defined]
        if not generic:
            for member in ("control", "storage"):
                if member not in cls.__formulas__:
                    what = "the law: def control(p, c, x): return (u1, ...)" if member == "control" else (
                        "its Lyapunov / storage function: def storage(p, c, x): return V")
                    raise DeclarationError(f"{name} must declare {what}, as a @staticmethod")
        if plant is None:
            if not generic:
                raise DeclarationError(f"{name}.plant must name the Plant subclass the law is for")
            return
        for p in plants:
            for q in cls.__params__:
                if q.name in p.state_names or q.name in p.input_names:
                    raise DeclarationError(f"{name}.{q.name}: a parameter may not be named like a state or input "
                                           f"of {p.__name__}")
                clash = next((r for r in p.__params__ if r.option == q.option), None)
                if clash is not None:
                    raise DeclarationError(
                        f"{name}.{q.name} and {p.__name__}.{clash.name} would both be the option --{q.option}: "
                        "rename one (or give it option=...)"
                    )
            _check_set_points(cls, p)
        if cls.x0 is not None:
            x0 = tuple(cls.x0)
            for p in plants:
                if len(x0) != p.n_states or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in x0):
                    raise DeclarationError(f"{name}.x0 must be {p.n_states} finite numbers (one per state of "
                                           f"{p.__name__}); got {cls.x0!r}")
            cls.x0 = tuple(float(v) for v in x0)
        if cls.t_final is not None and not (isinstance(cls.t_final, (int, float)) and cls.t_final > 0):
            raise DeclarationError(f"{name}.t_final must be a number of seconds > 0; got {cls.t_final!r}")
        for attr in ("damping", "output"):
            setattr(cls, attr, tuple(getattr(cls, attr)))
        for d in cls.damping:
            if d not in {q.name for q in cls.__params__}:
                raise DeclarationError(f"{name}.damping must name parameters of {name}; got {d!r}")
        for p in plants:
            if cls.output and (len(cls.output) != p.n_inputs or any(s not in p.state_names for s in cls.output)):
                raise DeclarationError(f"{name}.output must name {p.n_inputs} states of {p.__name__} (one per input)")

    @classmethod
    def _trial(cls) -> None:
        if cls.plant is None:
            return
        for plant_cls in (cls.plant if isinstance(cls.plant, tuple) else (cls.plant,)):
            plant, ctrl = plant_cls(), cls()
            x = np.array(cls.x0 if cls.x0 is not None else _trial_state(plant_cls.states))
            u = _try(cls, "control", lambda: ctrl.u(plant, x))
            if u.shape != (plant.n_inputs,):
                raise DeclarationError(f"{cls.__name__}.control must return {plant.n_inputs} values")
            for member in ("storage", "supply"):
                if cls.formula(member) is None:
                    continue
                call = (lambda: ctrl.V(plant, x)) if member == "storage" else (lambda: ctrl.supply(plant, x, u))
                v = _try(cls, member, call)
                if np.shape(v) != ():
                    raise DeclarationError(f"{cls.__name__}.{member} must return one number; got {v!r}")
            eq = _try(cls, "equilibrium", lambda: ctrl.equilibrium_state(plant))
            if len(eq) != plant.n_states:
                raise DeclarationError(f"{cls.__name__}.equilibrium must return {plant.n_states} values")

    # -- the formulas for a plant ---------------------------------------------------------------
    @classmethod
    def formulas_for(cls, plant_cls: type) -> Mapping[str, Any]:
        """The controller's formulas for a plant class: ``control``, ``storage`` and the optional
        ``supply``, ``equilibrium``, ``coordinates``.  A law written for every plant (``plant =
        None``, like :class:`~lasalle.ZeroInput`) overrides this."""
        return cls.__formulas__

    def check_plant(self, plant: Any) -> None:
        """Raise if ``plant`` is not the plant this controller was designed for.

        Raises
        ------
        IncompatibleSystemError
            With both type names.
        """
        types_ = self.plant_type if isinstance(self.plant_type, tuple) else (self.plant_type,)
        if not isinstance(plant, types_):
            names = " or ".join(t.__name__ for t in types_)
            raise IncompatibleSystemError(f"{type(self).__name__} controls a {names}; got plant {type(plant).__name__}")

    def _formula_for(self, plant: Any, member: str) -> Any:
        self.check_plant(plant)
        fn = type(self).formulas_for(type(plant)).get(member)
        return fn

    # -- NumPy methods, batch first ------------------------------------------------------------
    def u(self, plant: Any, x: ArrayLike) -> NDArray[np.float64]:
        """The control law: ``x (..., n) -> (..., m)``."""
        fn = self._formula_for(plant, "control")
        _, xs = _columns(x, plant.n_states)
        return _stack(pure(fn)(plant.values(), self.values(), xs), plant.n_inputs, f"{type(self).__name__}.control")

    def V(self, plant: Any, x: ArrayLike) -> NDArray[np.float64]:
        """The Lyapunov / storage function: ``x (..., n) -> (...)``."""
        fn = self._formula_for(plant, "storage")
        a, xs = _columns(x, plant.n_states)
        out = np.asarray(pure(fn)(plant.values(), self.values(), xs))
        return np.broadcast_to(out, a.shape[:-1]) if out.shape != a.shape[:-1] else out

    def V_dot(self, plant: Any, x: ArrayLike) -> NDArray[np.float64]:
        """``dV/dt`` along the closed loop, ``grad V . f(x, u(x))``: ``x (..., n) -> (...)``.

        Not written by hand: the directional derivative of ``storage`` along the closed-loop
        field, by the complex step ``Im V(x + i h f) / h`` (exact to rounding) when the storage
        formula is analytic, else by Richardson-extrapolated central differences.
        """
        a, _ = _columns(x, plant.n_states)
        f = plant.dynamics(a, self.u(plant, a))
        storage = self._formula_for(plant, "storage")
        if F.analytic(storage):
            h = 1e-30
            try:
                with np.errstate(all="ignore"):
                    out = np.asarray(self.V(plant, a + 1j * h * f))
            except TypeError:  # a formula that takes only real numbers (float(...))
                out = None
            if out is not None and np.iscomplexobj(out):
                return np.imag(out) / h
        scale = np.maximum(1.0, np.linalg.norm(a, axis=-1, keepdims=True)) / np.maximum(
            1e-300, np.linalg.norm(f, axis=-1, keepdims=True))
        h = 1e-4 * scale

        def d(step: Any) -> Any:
            return (self.V(plant, a + step * f) - self.V(plant, a - step * f)) / (2.0 * step[..., 0])

        return (4.0 * d(h / 2) - d(h)) / 3.0

    def supply(self, plant: Any, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """The declared supply rate ``s(x, u)``: ``(..., n), (..., m) -> (...)``.

        Raises
        ------
        IncompatibleSystemError
            If the design declares none.
        """
        fn = self._formula_for(plant, "supply")
        if fn is None:
            raise IncompatibleSystemError(f"{type(self).__name__} declares no supply rate")
        _, xs = _columns(x, plant.n_states)
        _, us = _columns(u, plant.n_inputs, "u")
        return np.asarray(pure(fn)(plant.values(), self.values(), xs, us))

    def evaluate(self, member: str, plant: Any, *arrays: ArrayLike) -> Any:
        """A formula member on NumPy arrays: ``evaluate("coordinates", plant, x)``."""
        fn = self._formula_for(plant, member)
        if fn is None:
            raise IncompatibleSystemError(f"{type(self).__name__} declares no {member} formula")
        args = [_columns(a, n, w)[1] for a, n, w in zip(arrays, (plant.n_states, plant.n_inputs), ("x", "u"))]
        return pure(fn)(plant.values(), self.values(), *args)

    # -- set points ----------------------------------------------------------------------------
    def set_point_values(self, plant: Any) -> dict[str, float]:
        """``{state: reference}`` of every state with a set point, in state order."""
        refs: dict[str, float] = dict(type(self).set_points)
        for p in type(self).__params__:
            if p.set_point is None:
                continue
            v = np.ravel(np.asarray(getattr(self, p.name), dtype=np.float64))
            for s, r in zip(p.set_point, v):
                refs[s] = float(r)
        return {s: refs[s] for s in plant.state_names if s in refs}

    def equilibrium_state(self, plant: Any) -> tuple[float, ...]:
        """The state ``x*`` the design regulates to: its ``equilibrium`` formula, else the set
        points with every other state at 0."""
        fn = self._formula_for(plant, "equilibrium")
        if fn is not None:
            out = pure(fn)(plant.values(), self.values())
            out = out if isinstance(out, tuple) else (out,)
            return tuple(float(v) for v in out)
        refs = self.set_point_values(plant)
        return tuple(refs.get(s, 0.0) for s in plant.state_names)


def _check_set_points(cls: type, plant_cls: type) -> None:
    seen: dict[str, str] = {}
    for s, v in dict(cls.set_points).items():
        if s not in plant_cls.state_names or not isinstance(v, (int, float)):
            raise DeclarationError(f"{cls.__name__}.set_points must map states of {plant_cls.__name__} to numbers; "
                                   f"got {s!r}: {v!r}")
        seen[s] = "set_points"
    for p in cls.__params__:
        if p.set_point is None:
            continue
        size = 1 if p.kind is Kind.NUMBER else (int(np.prod(p.shape)) if p.kind is Kind.ARRAY else -1)
        if size != len(p.set_point) or any(s not in plant_cls.state_names for s in p.set_point):
            raise DeclarationError(
                f"{cls.__name__}.{p.name}: set_point must name {max(size, 1)} state(s) of {plant_cls.__name__} "
                f"(one per entry); got {p.set_point}"
            )
        for s in p.set_point:
            if s in seen:
                raise DeclarationError(f"{cls.__name__}: state {s} has two set points ({seen[s]} and {p.name})")
            seen[s] = p.name


def choice_sub_options(params: Sequence[Param]) -> list[tuple[Param, str, str, Any]]:
    """``(choice parameter, choice name, field, default)`` of every option that applies to one
    choice only (``MRP.shadow`` of ``kinematics``)."""
    return [(p, key, fname, default) for p in params if p.kind is Kind.CHOICE
            for key, fname, default in sub_options(p)]
