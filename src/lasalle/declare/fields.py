"""What a declaration is made of: :class:`State`, :class:`Input` and :class:`Param`.

Each is one object that every consumer reads (the simulator, verify, the metrics, sweeps, plots,
the command line and the page): a fact about a system is written once, here.

* a :class:`State` has a name, a unit, a range (the slider of the page, the default box of a
  random sweep and, centred on the equilibrium, the search box of ``verify``), a slider step
  and a label for figures;
* an :class:`Input` has a name, a unit and a label;
* a :class:`Param` has a default, a unit, hard bounds (``gt``, ``ge``, ``lt``, ``le``; for
  arrays ``shape``, ``symmetric``, ``spd``, ``psd``), soft bounds and a step (sliders, default
  sweep ranges), choices, a doc string, and how the command line and the page spell it.

A parameter is read inside a formula as ``p.NAME`` (plant) or ``c.NAME`` (controller): a float
for a number or a flag, a tuple for a vector (``c.q_ref[0]``), a tuple of rows for a matrix
(``c.Kp[0][1]``), the choice's code for a choice (its position in ``choices``, or what
``encode`` makes of it).
"""

from __future__ import annotations

import enum
import math
import numbers
import operator
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DeclarationError, ParameterError, ShapeError

#: The bound rules of a scalar parameter, by their symbol.
_HOLDS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le}

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

#: How a matrix parameter is written on the command line and the page: every entry row by row,
#: its diagonal, or one number times the identity.
FORMS = ("full", "diagonal", "scalar")


def _check_name(kind: str, name: Any) -> str:
    if not isinstance(name, str) or not _IDENTIFIER.match(name) or name.startswith("__"):
        raise DeclarationError(f"{kind} name must be a Python identifier (letters, digits, _); got {name!r}")
    return name


def _check_range(owner: str, rng: Any) -> tuple[float, float] | None:
    if rng is None:
        return None
    try:
        lo, hi = (float(v) for v in rng)
    except (TypeError, ValueError):
        raise DeclarationError(f"{owner}: range must be (low, high) with numbers; got {rng!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise DeclarationError(f"{owner}: range must be finite with low < high; got {rng!r}")
    return lo, hi


@dataclass(frozen=True)
class State:
    """One state of a plant.

    Parameters
    ----------
    name : str
        A Python identifier; the CSV column, the symbol in ``verify``, the CLI's ``--NAME0``.
    unit : str
        Its unit (``"rad"``, ``"rad/s"``, ``"-"`` for none).
    range : (float, float), optional
        Values of interest: the page's slider, the default box of ``sweep --ic-random`` and
        the half-widths of ``verify``'s search box, centred on the equilibrium.
    step : float, optional
        The slider step (default: 1/200 of the range).
    label : str, optional
        The name in figures (matplotlib mathtext, e.g. ``r"$\\dot q_1$"``); default the name.
    doc : str
        One line for help texts.

    Raises
    ------
    DeclarationError
        If the name is not an identifier or the range is not finite with low < high.
    """

    name: str
    unit: str = "-"
    range: tuple[float, float] | None = None
    step: float | None = None
    label: str | None = None
    doc: str = ""

    def __post_init__(self) -> None:
        _check_name("State", self.name)
        if not isinstance(self.unit, str):
            raise DeclarationError(f"State {self.name}: unit must be a string such as 'rad'; got {self.unit!r}")
        object.__setattr__(self, "range", _check_range(f"State {self.name}", self.range))
        if self.step is not None and not (isinstance(self.step, numbers.Real) and self.step > 0):
            raise DeclarationError(f"State {self.name}: step must be a number > 0; got {self.step!r}")

    @property
    def display(self) -> str:
        """The label for figures (the name when none was given)."""
        return self.label or self.name

    def slider_step(self) -> float | None:
        """The page's step for this state: ``step``, else 1/200 of the range rounded to 1, 2 or 5."""
        if self.step is not None:
            return float(self.step)
        if self.range is None:
            return None
        return _nice((self.range[1] - self.range[0]) / 200.0)


@dataclass(frozen=True)
class Input:
    """One input of a plant: a name, a unit, a label for figures, one line of doc."""

    name: str
    unit: str = "-"
    label: str | None = None
    doc: str = ""

    def __post_init__(self) -> None:
        _check_name("Input", self.name)
        if not isinstance(self.unit, str):
            raise DeclarationError(f"Input {self.name}: unit must be a string such as 'N m'; got {self.unit!r}")

    @property
    def display(self) -> str:
        """The label for figures (the name when none was given)."""
        return self.label or self.name


def _nice(x: float) -> float:
    """``x`` rounded down to 1, 2 or 5 times a power of ten."""
    if not x > 0:
        return 1.0
    e = math.floor(math.log10(x))
    m = x / 10**e
    return float((5 if m >= 5 else 2 if m >= 2 else 1) * 10.0**e)


class Kind(enum.StrEnum):
    """What a parameter holds."""

    NUMBER = "number"
    FLAG = "flag"
    ARRAY = "array"
    CHOICE = "choice"


class Param:
    """One parameter of a plant or a controller.

    Parameters
    ----------
    default
        A number, a flag (``True``/``False``), a vector or matrix (give ``shape``; a number
        for a square matrix means that number times the identity), or a choice (give
        ``choices``).
    unit : str
        Its unit (``"-"`` for none).
    gt, ge, lt, le : float, optional
        Hard bounds, enforced at construction (for arrays: on every entry).
    shape : tuple of int, optional
        ``(n,)`` for a vector, ``(n, m)`` for a matrix.
    symmetric, spd, psd : bool
        A square matrix must be symmetric / symmetric positive definite / semidefinite.
    choices : enum class, or mapping name -> value (or class of values)
        The allowed values; a string names one (``"lyapunov"``).  A class in the mapping
        accepts its instances (``{"mrp": MRP}`` accepts ``MRP(shadow=False)``), and the
        fields of that class (flags and numbers) become options that apply to that choice
        only (``--shadow/--no-shadow`` with ``--kinematics mrp``).
    encode : callable, optional
        For a choice: its value inside formulas, a number or a (named) tuple of numbers;
        default the choice's position in ``choices``.
    set_point : str or tuple of str, optional
        The states this parameter is the reference of (``set_point="theta"``; for a vector,
        one state per entry): the metrics' error, the plots' dashed lines and the
        equilibrium of ``verify``.
    soft : (float, float), optional
        Range of interest: the page's slider and a suggested sweep range (not enforced).
    step : float, optional
        The slider step.
    symbolic : bool, optional
        Keep it as a positive symbol in ``verify``'s proof (default: a controller's scalar
        parameter declared ``gt=0``), so that a proof holds for every positive value.
    option : str, optional
        The command-line option and request field, in snake case (``"damping"`` gives
        ``--damping`` and ``params.damping``); default the name in lower case.
    form : str
        A matrix's form at the command line and on the page: ``"full"`` (every entry, row
        by row; default), ``"diagonal"`` or ``"scalar"`` (one number times the identity).
    requires : mapping, optional
        ``{"law": "lyapunov"}``: the parameter means something only with these values of
        other parameters; giving it otherwise is refused at the command line.
    role : str, optional
        What it is, for that message ("the z gain").
    expects : str, optional
        What a choice must be, for the error message ("an attitude parameter set").
    label, doc : str
        Its name in figures and one line for help texts.

    Raises
    ------
    DeclarationError
        If the declaration itself is inconsistent (a bound on a choice, a shape with the wrong
        default, an unknown form ...), when the class holding it is made.
    """

    def __init__(
        self,
        default: Any,
        unit: str = "-",
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        shape: tuple[int, ...] | None = None,
        symmetric: bool = False,
        spd: bool = False,
        psd: bool = False,
        choices: Any = None,
        encode: Callable[[Any], Any] | None = None,
        set_point: str | Sequence[str] | None = None,
        soft: tuple[float, float] | None = None,
        step: float | None = None,
        symbolic: bool | None = None,
        option: str | None = None,
        form: str = "full",
        requires: Mapping[str, Any] | None = None,
        role: str | None = None,
        expects: str | None = None,
        label: str | None = None,
        doc: str = "",
    ) -> None:
        self.default = default
        self.unit = unit
        self.gt, self.ge, self.lt, self.le = gt, ge, lt, le
        self.shape = None if shape is None else tuple(int(s) for s in shape)
        self.symmetric = bool(symmetric or spd or psd)
        self.spd, self.psd = bool(spd), bool(psd)
        self.encode = encode
        self.set_point = (set_point,) if isinstance(set_point, str) else (
            None if set_point is None else tuple(set_point))
        self.soft = soft
        self.step = step
        self.symbolic = symbolic
        self._option = option
        self.form = form
        self.requires = dict(requires or {})
        self.role = role
        self.expects = expects
        self.label = label
        self.doc = doc
        self.name = ""
        self.owner = ""
        self.choices: dict[str, Any] | None = None
        self.enum: type[enum.Enum] | None = None
        if choices is not None:
            if isinstance(choices, type) and issubclass(choices, enum.Enum):
                self.enum = choices
                self.choices = {str(m.value): m for m in choices}
            elif isinstance(choices, Mapping):
                self.choices = {str(k): v for k, v in choices.items()}
            else:
                raise DeclarationError(f"Param choices must be an Enum class or a mapping name -> value; got {choices!r}")
        if self.choices is not None:
            self.kind = Kind.CHOICE
        elif isinstance(default, bool):
            self.kind = Kind.FLAG
        elif self.shape is not None:
            self.kind = Kind.ARRAY
        else:
            self.kind = Kind.NUMBER

    # -- declaration -------------------------------------------------------------------------
    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name
        self.owner = owner.__name__

    def bind(self, owner: str, name: str) -> None:
        """Record the owning class and the attribute name, and check the declaration itself.

        Raises
        ------
        DeclarationError
            Naming ``owner.name`` and what is inconsistent.
        """
        self.owner, self.name = owner, _check_name("Param", name)
        where = f"{owner}.{name}"
        if not isinstance(self.unit, str):
            raise DeclarationError(f"{where}: unit must be a string such as 'kg'; got {self.unit!r}")
        if self.form not in FORMS:
            raise DeclarationError(f"{where}: form must be one of {', '.join(FORMS)}; got {self.form!r}")
        bounds = [b for b in (self.gt, self.ge, self.lt, self.le) if b is not None]
        if self.kind is Kind.CHOICE and (bounds or self.shape):
            raise DeclarationError(f"{where}: a choice takes no bounds or shape")
        for b in bounds:
            if not (isinstance(b, numbers.Real) and not isinstance(b, bool) and math.isfinite(b)):
                raise DeclarationError(f"{where}: bounds must be finite numbers; got {b!r}")
        if self.shape is not None:
            if not 1 <= len(self.shape) <= 2 or any(s < 1 for s in self.shape):
                raise DeclarationError(f"{where}: shape must be (n,) or (n, m) with n, m >= 1; got {self.shape}")
            if self.symmetric and (len(self.shape) != 2 or self.shape[0] != self.shape[1]):
                raise DeclarationError(f"{where}: symmetric, spd and psd need a square shape (n, n); got {self.shape}")
            if self.form != "full" and (len(self.shape) != 2 or self.shape[0] != self.shape[1]):
                raise DeclarationError(f"{where}: form {self.form!r} needs a square shape (n, n); got {self.shape}")
        elif self.symmetric or self.form != "full":
            raise DeclarationError(f"{where}: symmetric, spd, psd and form need shape=(n, n)")
        if self.soft is not None:
            object_range = _check_range(where + " soft", self.soft)
            self.soft = object_range
        if self.step is not None and not (isinstance(self.step, numbers.Real) and self.step > 0):
            raise DeclarationError(f"{where}: step must be a number > 0; got {self.step!r}")
        if self.option is not None and not _IDENTIFIER.match(self.option):
            raise DeclarationError(f"{where}: option must be an identifier in snake case; got {self._option!r}")
        if self.kind is Kind.CHOICE and not self.choices:
            raise DeclarationError(f"{where}: choices must not be empty")
        try:
            self.convert(self.default)
        except (ParameterError, ShapeError) as e:
            raise DeclarationError(f"{where}: the default {self.default!r} breaks its own rule: {e}") from None

    @property
    def option(self) -> str:
        """The command-line option (``--`` + this in kebab case) and request field name."""
        return self._option if self._option is not None else self.name.lower()

    @property
    def cli(self) -> str:
        """``--option-name``."""
        return "--" + self.option.replace("_", "-")

    @property
    def display(self) -> str:
        """The name in figures and captions."""
        return self.label or self.name

    def __repr__(self) -> str:
        return f"Param({self.default!r}, {self.unit!r}) as {self.owner}.{self.name}"

    # -- values ------------------------------------------------------------------------------
    def _error(self, message: str) -> ParameterError:
        return ParameterError(message, owner=self.owner or None, fields=(self.name,))

    def convert(self, value: Any) -> Any:
        """The value as stored on the object: a float, a read-only array, a choice.

        Raises
        ------
        ParameterError
            Naming the parameter, the rule and the value (``owner`` and ``fields`` set).
        ShapeError
            If an array has the wrong shape.
        """
        if self.kind is Kind.CHOICE:
            return self._choice(value)
        if self.kind is Kind.FLAG:
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            raise self._error(f"{self.name} must be True or False; got {value!r}")
        if self.kind is Kind.NUMBER:
            v = self._number(value)
            self._bounds(v)
            return v
        return self._array(value)

    def _number(self, value: Any) -> float:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
            try:
                if isinstance(value, (bool, np.bool_, str, bytes)):
                    raise TypeError
                v = float(value)
            except (TypeError, ValueError):
                raise self._error(f"{self.name} must be a real number; got {value!r}") from None
        else:
            v = float(value)
        if not math.isfinite(v):
            raise self._error(f"{self.name} must be finite; got {v}")
        return v

    def _bounds(self, a: float | np.ndarray) -> None:
        """The float ``a``, or every entry of the array ``a``, within the declared bounds.

        A float is compared as a float: a one-entry array per bound cost about 10 us a
        parameter, a third of building a two-link arm and its law."""
        array = isinstance(a, np.ndarray)
        for bound, sym in ((self.gt, ">"), (self.ge, ">="), (self.lt, "<"), (self.le, "<=")):
            if bound is not None and not np.all(_HOLDS[sym](a, bound)):
                where = " (every entry)" if array and a.size > 1 else ""
                raise self._error(f"{self.name} must be {sym} {bound:g}{where}; got {a.tolist() if array else repr(a)}")

    def _array(self, value: Any) -> np.ndarray:
        from .._validate import finite_array

        shape = self.shape
        assert shape is not None
        square = len(shape) == 2 and shape[0] == shape[1]
        if square and np.ndim(value) == 0 and not isinstance(value, (str, bytes)):
            s = self._number(value)
            value = s * np.eye(shape[0])
        try:
            a = finite_array(self.name, value, shape)
        except ParameterError as e:
            raise self._error(str(e)) from None
        except ShapeError as e:
            raise ShapeError(str(e)) from None
        if self.symmetric:
            self._symmetry(a)
        self._bounds(a)
        return a

    def _symmetry(self, a: np.ndarray) -> None:
        what = ("symmetric positive definite" if self.spd else
                "symmetric positive semi-definite" if self.psd else "symmetric")
        # entry by entry, relative to the two entries compared (a scale-free test)
        diff = np.abs(a - a.T)
        scale = np.maximum(np.abs(a), np.abs(a.T))
        if np.any(diff > 1e-12 * scale):
            raise self._error(f"{self.name} must be {what}; it is not symmetric: {a.tolist()}")
        if not (self.spd or self.psd):
            return
        eig = np.linalg.eigvalsh(0.5 * (a + a.T))
        if self.spd and not np.all(eig > 0):
            raise self._error(f"{self.name} must be {what}; its eigenvalues are {np.round(eig, 6).tolist()}")
        if self.psd and not np.all(eig >= -1e-12 * max(1.0, float(np.max(np.abs(a))))):
            raise self._error(f"{self.name} must be {what}; its eigenvalues are {np.round(eig, 6).tolist()}")

    def _choice(self, value: Any) -> Any:
        assert self.choices is not None
        names = list(self.choices)
        if self.enum is not None:
            try:
                return self.enum(value)
            except ValueError:
                raise self._error(f"{self.name} must be one of {names}; got {value!r}") from None
        classes = any(isinstance(v, type) for v in self.choices.values())
        if isinstance(value, str) and not classes:  # a name (the edge maps names of classes itself)
            if value in self.choices:
                return self.choices[value]
        else:
            for v in self.choices.values():
                if isinstance(v, type):
                    if not isinstance(value, type) and isinstance(value, v):
                        return value
                elif value is v or _same(value, v):
                    return v
        what = self.expects or f"one of {names} ({self._choice_help()})"
        raise self._error(f"{self.name} must be {what}; got {value!r}")

    def from_name(self, name: str) -> Any:
        """The choice called ``name`` (a new default instance for a class of values).

        Raises
        ------
        ParameterError
            Listing the names.
        """
        assert self.choices is not None
        if name not in self.choices:
            raise self._error(f"{self.name} must be one of {list(self.choices)}; got {name!r}")
        v = self.choices[name]
        return v() if isinstance(v, type) else v

    def _choice_help(self) -> str:
        assert self.choices is not None
        return " or ".join(f"{v.__name__}()" if isinstance(v, type) else repr(v) for v in self.choices.values())

    def choice_name(self, value: Any) -> str:
        """The name of a choice value (its key in ``choices``)."""
        assert self.choices is not None
        for k, v in self.choices.items():
            if (isinstance(v, type) and isinstance(value, v)) or v is value or _same(v, value):
                return k
        raise ValueError(f"{value!r} is not a choice of {self.owner}.{self.name}")

    def code(self, value: Any) -> Any:
        """The value a formula reads: float, tuple of floats / rows, or a choice's code."""
        if self.kind is Kind.CHOICE:
            if self.encode is not None:
                return self.encode(value)
            return list(self.choices or {}).index(self.choice_name(value))
        if self.kind is Kind.FLAG:
            return 1.0 if value else 0.0
        if self.kind is Kind.NUMBER:
            return float(value)
        a = np.asarray(value, dtype=np.float64)
        if a.ndim == 1:
            return tuple(float(v) for v in a)
        return tuple(tuple(float(v) for v in row) for row in a)

    # -- the edge (command line and page) ----------------------------------------------------
    def edge_size(self) -> int:
        """How many numbers the option takes (1 for numbers, flags and choices)."""
        if self.kind is not Kind.ARRAY:
            return 1
        assert self.shape is not None
        if self.form == "diagonal":
            return self.shape[0]
        if self.form == "scalar":
            return 1
        return int(np.prod(self.shape))

    def from_edge(self, numbers_: Sequence[float]) -> Any:
        """The parameter's value from the option's numbers (``--kp 10 20`` -> diag(10, 20))."""
        if self.kind is not Kind.ARRAY:
            return float(numbers_[0])
        assert self.shape is not None
        v = np.asarray(numbers_, dtype=np.float64)
        if self.form == "diagonal":
            return np.diag(v)
        if self.form == "scalar":
            return float(v[0])
        return v.reshape(self.shape)

    def to_edge(self, value: Any) -> list[float]:
        """The option's numbers for a value (the inverse of :meth:`from_edge` on its form)."""
        a = np.asarray(value, dtype=np.float64)
        if self.form == "diagonal":
            return [float(v) for v in np.diag(a)]
        if self.form == "scalar":
            d = np.diag(a)
            return [float(d[0])]
        return [float(v) for v in a.ravel()]

    def components(self) -> list[str] | None:
        """Labels of the option's numbers: ``["Kp11", "Kp22"]`` (None for one number)."""
        if self.kind is not Kind.ARRAY or self.edge_size() == 1:
            return None
        assert self.shape is not None
        if self.form == "diagonal":
            return [f"{self.name}{i + 1}{i + 1}" for i in range(self.shape[0])]
        if len(self.shape) == 1:
            return [f"{self.name}{i + 1}" for i in range(self.shape[0])]
        return [f"{self.name}{i + 1}{j + 1}" for i in range(self.shape[0]) for j in range(self.shape[1])]

    def symbolic_gain(self, controller: bool) -> bool:
        """Whether ``verify`` keeps this parameter as a positive symbol."""
        if self.symbolic is not None:
            return bool(self.symbolic) and self.kind is Kind.NUMBER
        return controller and self.kind is Kind.NUMBER and self.gt is not None and self.gt >= 0


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(a == b) and type(a) is type(b)
    except Exception:  # noqa: BLE001 - arbitrary user values: not equal
        return False


def sub_options(param: Param) -> list[tuple[str, str, Any]]:
    """For a choice of classes: ``(choice name, field name, default)`` of every flag or number
    field of each choice class (``("mrp", "shadow", True)``), which become options that apply
    to that choice only."""
    import dataclasses

    out = []
    for key, v in (param.choices or {}).items():
        if isinstance(v, type) and dataclasses.is_dataclass(v):
            for f in dataclasses.fields(v):
                if f.default is not dataclasses.MISSING and isinstance(f.default, (bool, int, float)):
                    out.append((key, f.name, f.default))
    return out
