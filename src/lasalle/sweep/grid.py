"""Sweep axes: the swept plant and controller fields, and the initial conditions.

An :class:`Axis` is a name and its values.  A *gain axis* names a dataclass field of the plant
or the controller (``k1``, ``Kp``, ``D``, ``m2``, ``q_ref1``); :func:`gain_axes` lists the valid
names of a system and :func:`apply_gains` builds the plant and controller of one grid point
with :func:`dataclasses.replace`.  What a scalar axis value means for each kind of field:

* a scalar field (``k1``, ``m2``, ``p1``): the value itself;
* a square-matrix field (``Kp``, ``D``, ``J``): ``value * I``;
* a vector field (``q_ref`` of the two-link arm): one axis per component, ``q_ref1``,
  ``q_ref2`` (1-based), the other components at the fixed controller's values.

Fields that are not numbers (``law``, ``kinematics``) are not axes.  A name that both the plant
and the controller own must be written ``plant.NAME`` or ``controller.NAME``; the qualified
form is accepted for every field.

Initial conditions are either a grid over some states (:class:`ICGrid`, each state axis a
dimension of the result) or a list of points (:class:`ICPoints`, :class:`ICRandom`: one ``run``
dimension with the states as coordinates); states not on a grid take ``base``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError, ShapeError

#: Most points one axis may hold.
MAX_AXIS_POINTS = 10_000_000


class Spacing(enum.StrEnum):
    """How an axis' points are spaced."""

    LINEAR = "linear"
    LOG = "log"
    LIST = "list"  #: values given one by one


@dataclass(frozen=True, eq=False)
class Axis:
    """One swept quantity: a name and its values.

    Parameters
    ----------
    name : str
        A gain-axis name (see :func:`gain_axes`) or a state name of the plant (``q1``, ``dq2``).
    values : (N,) array
        Finite values, N >= 1, no repeats.
    spacing : Spacing
        How the values were made (recorded in the store's attributes).

    Raises
    ------
    ParameterError
        If the name is empty, a value is not finite, or a value repeats.
    ShapeError
        If ``values`` is not a non-empty 1-D array.
    """

    name: str
    values: NDArray[np.float64]
    spacing: Spacing = Spacing.LIST

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError(f"Axis name must be a non-empty string; got {self.name!r}")
        try:
            v = np.array(self.values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterError(f"axis {self.name} values must be real numbers; got {self.values!r}") from None
        if v.ndim != 1 or v.size == 0:
            raise ShapeError(f"axis {self.name} values must be a non-empty 1-D array; got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"axis {self.name} values must be finite; got {v[~np.isfinite(v)][:5].tolist()}")
        if np.unique(v).size != v.size:
            raise ParameterError(f"axis {self.name} values must not repeat; got {v.tolist()[:10]}")
        v.flags.writeable = False
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "spacing", Spacing(self.spacing))

    def __len__(self) -> int:
        return int(self.values.size)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Axis):
            return NotImplemented
        return self.name == other.name and np.array_equal(self.values, other.values)

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def linear(cls, name: str, start: float, stop: float, num: int) -> Axis:
        """``num`` evenly spaced values from ``start`` to ``stop`` (both included)."""
        start, stop, num = _range_args(name, start, stop, num)
        return cls(name, np.linspace(start, stop, num), Spacing.LINEAR)

    @classmethod
    def log(cls, name: str, start: float, stop: float, num: int) -> Axis:
        """``num`` log-spaced values from ``start`` to ``stop`` (both > 0, both included).

        Raises
        ------
        ParameterError
            If ``start`` or ``stop`` is not > 0.
        """
        start, stop, num = _range_args(name, start, stop, num)
        if not (start > 0 and stop > 0):
            raise ParameterError(f"log axis {name} needs start and stop > 0; got {start:g}:{stop:g}")
        return cls(name, np.geomspace(start, stop, num), Spacing.LOG)

    @classmethod
    def parse(cls, text: str) -> Axis:
        """An axis from ``NAME=START:STOP:NUM``, ``NAME=log:START:STOP:NUM`` or ``NAME=V1,V2,...``.

        Raises
        ------
        ParameterError
            Naming the text, the expected forms and what is wrong.
        """
        forms = "NAME=START:STOP:NUM, NAME=log:START:STOP:NUM or NAME=V1,V2,..."
        name, eq, spec = str(text).partition("=")
        name = name.strip()
        if not eq or not name or not spec.strip():
            raise ParameterError(f"an axis is written {forms}; got {text!r}")
        parts = [p.strip() for p in spec.split(":")]
        log = parts[0].lower() == "log"
        if log:
            parts = parts[1:]
        if len(parts) == 1 and not log:
            try:
                values = [float(v) for v in parts[0].split(",")]
            except ValueError:
                raise ParameterError(f"axis {name}: the values of {text!r} must be numbers ({forms})") from None
            return cls(name, np.array(values), Spacing.LIST)
        if len(parts) != 3:
            raise ParameterError(f"axis {name}: {text!r} must have START:STOP:NUM ({forms})")
        try:
            start, stop = float(parts[0]), float(parts[1])
        except ValueError:
            raise ParameterError(f"axis {name}: START and STOP of {text!r} must be numbers ({forms})") from None
        try:
            num = int(parts[2])
        except ValueError:
            raise ParameterError(f"axis {name}: NUM of {text!r} must be an integer >= 1; got {parts[2]!r}") from None
        return (cls.log if log else cls.linear)(name, start, stop, num)

    def describe(self) -> str:
        """``k1 = linear 0.25 .. 4 (16 points)`` or the listed values."""
        if self.spacing is Spacing.LIST:
            return f"{self.name} = {', '.join(f'{v:g}' for v in self.values)}"
        return f"{self.name} = {self.spacing.value} {self.values[0]:g} .. {self.values[-1]:g} ({len(self)} points)"


def _range_args(name: str, start: Any, stop: Any, num: Any) -> tuple[float, float, int]:
    for what, v in (("start", start), ("stop", stop)):
        if not (isinstance(v, numbers.Real) and math.isfinite(v)):
            raise ParameterError(f"axis {name}: {what} must be a finite number; got {v!r}")
    if isinstance(num, bool) or not isinstance(num, numbers.Integral) or not 1 <= num <= MAX_AXIS_POINTS:
        raise ParameterError(f"axis {name}: NUM must be an integer in [1, {MAX_AXIS_POINTS}]; got {num!r}")
    if num > 1 and start == stop:
        raise ParameterError(f"axis {name}: start = stop = {start:g} with {num} points would repeat one value")
    return float(start), float(stop), int(num)


# ---------------------------------------------------------------------------------------------
# Gain axes: dataclass fields of the plant and the controller
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GainTarget:
    """Where a gain axis writes: ``owner`` ('plant' or 'controller'), the field, and how."""

    owner: str
    field: str
    kind: str  #: 'scalar', 'identity' (value * I) or 'component'
    index: int = -1  #: the component of a vector field (0-based)

    def meaning(self) -> str:
        """``controller.Kp = value * I`` and the like, for the store's attributes."""
        where = f"{self.owner}.{self.field}"
        if self.kind == "identity":
            return f"{where} = value * I"
        if self.kind == "component":
            return f"{where}[{self.index}] = value"
        return f"{where} = value"


def _targets(owner: str, obj: Any) -> dict[str, GainTarget]:
    out: dict[str, GainTarget] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, (bool, enum.Enum)):
            continue
        if isinstance(v, numbers.Real):
            out[f.name] = GainTarget(owner, f.name, "scalar")
        elif isinstance(v, np.ndarray) and v.ndim == 2 and v.shape[0] == v.shape[1]:
            out[f.name] = GainTarget(owner, f.name, "identity")
        elif isinstance(v, np.ndarray) and v.ndim == 1:
            for i in range(v.size):
                out[f"{f.name}{i + 1}"] = GainTarget(owner, f.name, "component", i)
    return out


def gain_axes(plant: Any, controller: Any) -> dict[str, GainTarget]:
    """The valid gain-axis names of a system and where each one writes.

    Bare names where the plant and the controller do not share them, and the qualified
    ``plant.NAME`` / ``controller.NAME`` for every field.
    """
    p, c = _targets("plant", plant), _targets("controller", controller)
    out: dict[str, GainTarget] = {}
    for name, t in (*p.items(), *c.items()):
        if not (name in p and name in c):
            out[name] = t
    out.update({f"plant.{n}": t for n, t in p.items()})
    out.update({f"controller.{n}": t for n, t in c.items()})
    return out


def resolve_gain_axes(plant: Any, controller: Any, axes: Sequence[Axis]) -> tuple[GainTarget, ...]:
    """The target of each gain axis, in order.

    Raises
    ------
    ParameterError
        If a name is not a gain axis of the system (the message lists the valid names), or two
        axes write the same field component.
    """
    valid = gain_axes(plant, controller)
    out = []
    seen: dict[tuple[str, str, int], str] = {}
    for ax in axes:
        t = valid.get(ax.name)
        if t is None:
            bare = sorted(n for n in valid if "." not in n)
            raise ParameterError(
                f"{ax.name!r} is not a field of {type(plant).__name__} or {type(controller).__name__}; "
                f"the gain axes are {', '.join(bare)} (or plant.NAME / controller.NAME)"
            )
        key = (t.owner, t.field, t.index)
        if key in seen:
            raise ParameterError(f"axes {seen[key]!r} and {ax.name!r} both sweep {t.meaning()}")
        seen[key] = ax.name
        out.append(t)
    return tuple(out)


def apply_gains(plant: Any, controller: Any, targets: Sequence[GainTarget], values: Sequence[float]) -> tuple[Any, Any]:
    """The plant and controller with the swept fields set to ``values`` (one per target).

    Raises
    ------
    ParameterError
        From the plant's or controller's own checks (e.g. ``k1 <= 0``), naming the field.
    """
    changes: dict[str, dict[str, Any]] = {"plant": {}, "controller": {}}
    objs = {"plant": plant, "controller": controller}
    for t, v in zip(targets, values):
        v = float(v)
        if t.kind == "scalar":
            changes[t.owner][t.field] = v
        elif t.kind == "identity":
            n = getattr(objs[t.owner], t.field).shape[0]
            changes[t.owner][t.field] = v * np.eye(n)
        else:
            cur = changes[t.owner].get(t.field)
            vec = np.array(getattr(objs[t.owner], t.field) if cur is None else cur, dtype=np.float64)
            vec[t.index] = v
            changes[t.owner][t.field] = vec
    p = dataclasses.replace(plant, **changes["plant"]) if changes["plant"] else plant
    c = dataclasses.replace(controller, **changes["controller"]) if changes["controller"] else controller
    return p, c


# ---------------------------------------------------------------------------------------------
# Initial conditions
# ---------------------------------------------------------------------------------------------
def _base(plant: Any, base: ArrayLike | None) -> NDArray[np.float64]:
    n = plant.n_states
    if base is None:
        return np.zeros(n)
    b = np.array(base, dtype=np.float64)
    if b.shape != (n,):
        raise ShapeError(f"base must be one state of {type(plant).__name__}, shape ({n},); got shape {b.shape}")
    if not np.all(np.isfinite(b)):
        raise ParameterError(f"base must be finite; got {b.tolist()}")
    return b


def _state_index(plant: Any, name: str) -> int:
    names = tuple(plant.state_names)
    if name not in names:
        raise ParameterError(
            f"{name!r} is not a state of {type(plant).__name__}; the initial-condition axes are {', '.join(names)}"
        )
    return names.index(name)


@dataclass(frozen=True, eq=False)
class ICGrid:
    """A grid of initial states: one axis per swept state, the others at ``base``.

    Parameters
    ----------
    axes : sequence of Axis
        Named by the plant's state names (``q1``, ``dq2``, ``rho3``), each state at most once.
    base : (n,) array, optional
        The state the unswept components are taken from; default zeros.
    """

    axes: tuple[Axis, ...]
    base: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        axes = tuple(self.axes)
        if not axes or not all(isinstance(a, Axis) for a in axes):
            raise ParameterError(f"ICGrid needs at least one Axis; got {self.axes!r}")
        names = [a.name for a in axes]
        if len(set(names)) != len(names):
            raise ParameterError(f"ICGrid axes must name distinct states; got {names}")
        object.__setattr__(self, "axes", axes)

    def check(self, plant: Any) -> NDArray[np.float64]:
        """The base state, after checking every axis names a state of ``plant``."""
        for a in self.axes:
            _state_index(plant, a.name)
        return _base(plant, self.base)

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid's shape: one length per axis, in order."""
        return tuple(len(a) for a in self.axes)

    def states(self, plant: Any, index: NDArray[np.int64]) -> NDArray[np.float64]:
        """Initial states ``(R, n)`` of the grid points with multi-indices ``index (R, d)``."""
        x = np.repeat(self.check(plant)[None, :], index.shape[0], axis=0)
        for j, a in enumerate(self.axes):
            x[:, _state_index(plant, a.name)] = a.values[index[:, j]]
        return x


@dataclass(frozen=True, eq=False)
class ICPoints:
    """Initial states given one by one: ``x0 (N, n)``, a ``run`` dimension in the store."""

    x0: NDArray[np.float64]

    def __post_init__(self) -> None:
        a = np.array(self.x0, dtype=np.float64)
        if a.ndim != 2 or a.shape[0] == 0:
            raise ShapeError(f"ICPoints x0 must have shape (N, n) with N >= 1; got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ParameterError("ICPoints x0 must be finite")
        a.flags.writeable = False
        object.__setattr__(self, "x0", a)

    def points(self, plant: Any) -> NDArray[np.float64]:
        """The ``(N, n)`` states, after checking their width against ``plant``."""
        if self.x0.shape[1] != plant.n_states:
            raise ShapeError(
                f"ICPoints x0 must have shape (N, {plant.n_states}) for {type(plant).__name__}; got {self.x0.shape}"
            )
        return self.x0


@dataclass(frozen=True, eq=False)
class ICRandom:
    """``n`` initial states drawn uniformly from a box, reproducibly from ``seed``.

    Parameters
    ----------
    n : int
        Number of states, >= 1.
    seed : int
        Seed of :func:`numpy.random.default_rng`, >= 0.
    ranges : mapping state name -> (low, high)
        The drawn states and their bounds; the other states are at ``base``.
    base : (n,) array, optional
        Default zeros.
    """

    n: int
    seed: int
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    base: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        for what, v, low in (("n", self.n, 1), ("seed", self.seed, 0)):
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < low:
                raise ParameterError(f"ICRandom {what} must be an integer >= {low}; got {v!r}")
        if not self.ranges:
            raise ParameterError("ICRandom needs ranges, e.g. {'q1': (-3.14, 3.14)}; got none")
        clean = {}
        for name, r in dict(self.ranges).items():
            try:
                lo, hi = (float(v) for v in r)
            except (TypeError, ValueError):
                raise ParameterError(f"ICRandom range of {name} must be (low, high); got {r!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ParameterError(f"ICRandom range of {name} must be finite with low < high; got ({lo}, {hi})")
            clean[str(name)] = (lo, hi)
        object.__setattr__(self, "ranges", clean)

    def points(self, plant: Any) -> NDArray[np.float64]:
        """The ``(n, n_states)`` states (the same for the same seed, on every machine)."""
        x = np.repeat(_base(plant, self.base)[None, :], int(self.n), axis=0)
        rng = np.random.default_rng(int(self.seed))
        for name, (lo, hi) in self.ranges.items():
            x[:, _state_index(plant, name)] = rng.uniform(lo, hi, int(self.n))
        return x


InitialConditions = ICGrid | ICPoints | ICRandom
