"""What a verification returns: the verdict, the simplified V_dot, the proof or the counterexample.

All result objects are frozen dataclasses holding SymPy expressions and plain numbers;
:meth:`Certificate.to_json` gives the documented JSON form (``docs/verify.md``).
"""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError, ShapeError

if TYPE_CHECKING:  # SymPy is imported when a verification runs, not with lasalle
    import sympy as sp


class Verdict(enum.StrEnum):
    """The outcome of :func:`lasalle.verify`."""

    #: V_dot <= 0 at every state: written as a sum of terms, each shown <= 0 by a rule.
    PROVEN = "proven"
    #: A concrete state where V_dot > 0, confirmed at high precision.
    REFUTED = "refuted"
    #: Neither: no rule covers V_dot and the search found no state with V_dot > 0.
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class Box:
    """An axis-aligned box of states: ``lower[i] <= x[i] <= upper[i]``, in the simulator's order.

    Parameters
    ----------
    names : tuple of str
        State names, in the plant's order (``plant.state_names``).
    lower, upper : tuple of float
        Bounds, finite, ``lower < upper``, units of each state.

    Raises
    ------
    ShapeError
        If the lengths differ.
    ParameterError
        If a bound is not finite, or ``lower >= upper`` somewhere.
    """

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def __post_init__(self) -> None:
        names, lo, hi = tuple(self.names), tuple(map(float, self.lower)), tuple(map(float, self.upper))
        if not len(names) == len(lo) == len(hi):
            raise ShapeError(
                f"Box needs one lower and one upper bound per state {names}; got {len(lo)} and {len(hi)}"
            )
        for n, a, b in zip(names, lo, hi):
            if not (math.isfinite(a) and math.isfinite(b)):
                raise ParameterError(f"box bounds of {n} must be finite; got [{a}, {b}]")
            if not a < b:
                raise ParameterError(f"box bounds of {n} must satisfy lower < upper; got [{a}, {b}]")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def around(cls, names: Sequence[str], center: Sequence[float], half_widths: Sequence[float]) -> Box:
        """The box ``center +- half_widths``."""
        return cls(
            names=tuple(names),
            lower=tuple(float(c) - float(h) for c, h in zip(center, half_widths)),
            upper=tuple(float(c) + float(h) for c, h in zip(center, half_widths)),
        )

    def with_bounds(self, bounds: Mapping[str, tuple[float, float]]) -> Box:
        """This box with the bounds of some states replaced: ``{"dq": (-5, 5)}``.

        Raises
        ------
        ParameterError
            If a name is not one of the box's states.
        """
        unknown = [n for n in bounds if n not in self.names]
        if unknown:
            raise ParameterError(f"box names must be states {list(self.names)}; got {unknown}")
        lo, hi = list(self.lower), list(self.upper)
        for n, (a, b) in bounds.items():
            i = self.names.index(n)
            lo[i], hi[i] = float(a), float(b)
        return Box(names=self.names, lower=tuple(lo), upper=tuple(hi))

    @property
    def lo(self) -> NDArray[np.float64]:
        """Lower bounds as an array ``(n,)``."""
        return np.array(self.lower)

    @property
    def hi(self) -> NDArray[np.float64]:
        """Upper bounds as an array ``(n,)``."""
        return np.array(self.upper)

    def contains(self, x: ArrayLike) -> NDArray[np.bool_]:
        """Whether each state ``x (..., n)`` lies in the box."""
        x = np.asarray(x, dtype=np.float64)
        return np.all((x >= self.lo) & (x <= self.hi), axis=-1)

    def to_dict(self) -> dict[str, list[float]]:
        """``{"q": [lo, hi], ...}`` in state order."""
        return {n: [a, b] for n, a, b in zip(self.names, self.lower, self.upper)}


@dataclass(frozen=True, kw_only=True)
class Search:
    """How a counterexample (a state with V_dot > 0) is searched for.

    Parameters
    ----------
    samples : int
        Scrambled Sobol points drawn in the box (rounded up to a power of two), >= 16.
    starts : int
        Best samples from which L-BFGS-B maximises V_dot inside the box, >= 1.
    seed : int
        Seed of the Sobol scrambling: the search is deterministic for a given seed.
    digits : int
        Significant digits of the re-evaluation of V_dot at the candidate (exact rational
        coordinates, SymPy ``evalf``), >= 30.

    Raises
    ------
    ParameterError
        If a count is out of range.
    """

    samples: int = 4096
    starts: int = 8
    seed: int = 0
    digits: int = 50

    def __post_init__(self) -> None:
        for name, low in (("samples", 16), ("starts", 1), ("digits", 30)):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < low:
                raise ParameterError(f"Search.{name} must be an integer >= {low}; got {v!r}")
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise ParameterError(f"Search.seed must be an integer >= 0; got {self.seed!r}")


@dataclass(frozen=True, kw_only=True)
class RegionOptions:
    """How the region-of-attraction estimate of a non-proven certificate is sampled.

    Parameters
    ----------
    samples : int
        Independent uniform states of the level set that must all show V_dot <= 0, >= 10.
    alpha : float
        1 - confidence of the bound on the violating fraction, in (0, 1).
    seed : int
        Seed of the random draws.

    Raises
    ------
    ParameterError
        If ``samples < 10`` or ``alpha`` is not in (0, 1).
    """

    samples: int = 3000
    alpha: float = 0.05
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.samples, (int, np.integer)) or isinstance(self.samples, bool) or self.samples < 10:
            raise ParameterError(f"RegionOptions.samples must be an integer >= 10; got {self.samples!r}")
        if not (isinstance(self.alpha, (int, float)) and 0.0 < float(self.alpha) < 1.0):
            raise ParameterError(f"RegionOptions.alpha must lie in (0, 1); got {self.alpha!r}")
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise ParameterError(f"RegionOptions.seed must be an integer >= 0; got {self.seed!r}")


@dataclass(frozen=True)
class Term:
    """One term of V_dot and the rule that shows it <= 0 (``holds``), or why none does."""

    expr: sp.Expr
    rule: str
    holds: bool

    def to_json(self) -> dict[str, Any]:
        """``{"term": str, "rule": str, "holds": bool}``."""
        return {"term": str(self.expr), "rule": self.rule, "holds": self.holds}


@dataclass(frozen=True)
class Evidence:
    """A symbolic fact checked on the way, e.g. ``Mdot - 2C`` skew-symmetric, or passivity."""

    name: str
    statement: str
    holds: bool
    expr: sp.Expr | None = None

    def to_json(self) -> dict[str, Any]:
        """``{"name", "statement", "holds", "expr"}`` (``expr`` a string or null)."""
        return {
            "name": self.name,
            "statement": self.statement,
            "holds": self.holds,
            "expr": None if self.expr is None else str(self.expr),
        }


@dataclass(frozen=True)
class Counterexample:
    """A state ``x`` (simulator's order) where V_dot > 0."""

    x: tuple[float, ...]
    V_dot: float
    V_dot_digits: str  #: V_dot at the exact rational ``x``, to ``Search.digits`` digits
    V: float

    def to_json(self) -> dict[str, Any]:
        """``{"x": [...], "V_dot": float, "V_dot_digits": str, "V": float}``."""
        return {"x": list(self.x), "V_dot": self.V_dot, "V_dot_digits": self.V_dot_digits, "V": self.V}


@dataclass(frozen=True)
class RegionEstimate:
    """The largest sampled level set ``{V <= c}`` of the equilibrium on which V_dot <= 0.

    ``c == 0`` means no level set is certified (``reason`` says why).  Otherwise ``samples``
    independent uniform states of ``{V <= c}`` inside ``sample_box`` all had V_dot <= 0, so with
    confidence ``1 - alpha`` the fraction of that set (by volume) where V_dot > 0 is at most
    ``violation_bound = -ln(alpha) / samples`` (the rule of three: 3/n at 95 %).
    """

    c: float
    samples: int
    alpha: float
    violation_bound: float
    limited_by: str  #: "violation" (a state with V_dot > 0 at V = c), "box" or "none"
    sample_box: Box | None
    witness: tuple[float, ...] | None  #: the state that limits c, if any
    reason: str

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of every field."""
        return {
            "c": self.c,
            "samples": self.samples,
            "alpha": self.alpha,
            "confidence": 1.0 - self.alpha,
            "violation_bound": self.violation_bound,
            "limited_by": self.limited_by,
            "sample_box": None if self.sample_box is None else self.sample_box.to_dict(),
            "witness": None if self.witness is None else list(self.witness),
            "reason": self.reason,
        }


def numpy_function(states: Sequence[sp.Symbol], expr: sp.Expr):
    """``expr`` of the state symbols compiled to NumPy: ``x (..., n) -> (...)``."""
    import sympy as sp

    # exact rationals become floats first: NumPy's printer writes p/q with Python ints, which
    # overflow for the huge p, q of parameters such as 2.5e-188
    floats = {r: sp.Float(r, 17) for r in expr.atoms(sp.Rational) if not r.is_Integer or abs(r) > 2**53}
    f = sp.lambdify(list(states), expr.xreplace(floats), modules="numpy")

    def call(x: ArrayLike) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 0 or x.shape[-1] != len(states):
            raise ShapeError(f"x must have shape (..., {len(states)}); got shape {x.shape}")
        with np.errstate(all="ignore"):
            out = f(*np.moveaxis(x, -1, 0))
        return np.broadcast_to(np.asarray(out, dtype=np.float64), x.shape[:-1]).copy()

    return call


@dataclass(frozen=True, kw_only=True, eq=False)
class Certificate:
    """The result of :func:`lasalle.verify`.

    Attributes
    ----------
    system : str
        The system's name (its controller's ``name``, e.g. ``"two-link"``).
    verdict : Verdict
    states : tuple of sympy.Symbol
        The state symbols, in the simulator's order.
    gains : mapping sympy.Symbol -> float
        Gains kept as positive symbols in V and V_dot, with the values used for numbers; a
        proof holds for every positive value of them (other parameters at their values).
    V, V_dot : sympy.Expr
        The Lyapunov / storage function and its simplified rate along the closed loop.
    terms : tuple of Term
        The terms of V_dot with the rule applied to each.
    evidence : tuple of Evidence
        Skew-symmetry, passivity identity, change of coordinates, local analysis.
    counterexample : Counterexample or None
    box : Box
        Where the search (and the region estimate) looked.
    search : Search
    region : RegionEstimate or None
        For a certificate that is not proven (and ``region`` was not switched off).
    equilibrium : tuple of float
    slice : (int, int)
        The two states of the 2-D slice drawn by :func:`lasalle.plots.region.plot_region`.
    denominator : sympy.Expr or 1
        ``V_dot = sum(terms)``, each term a numerator term over this common denominator.
    stability : StabilityReport or None
        The rest of the stability argument (:mod:`lasalle.verify.stability`): V positive
        definite and radially unbounded, LaSalle's invariance step, the rigorous box proof, the
        certified level set and the conclusion; None when ``verify(premises=False)``.
    """

    system: str
    verdict: Verdict
    states: tuple[sp.Symbol, ...]
    gains: Mapping[sp.Symbol, float]
    V: sp.Expr
    V_dot: sp.Expr
    terms: tuple[Term, ...]
    evidence: tuple[Evidence, ...]
    counterexample: Counterexample | None
    box: Box
    search: Search
    region: RegionEstimate | None
    equilibrium: tuple[float, ...]
    slice: tuple[int, int] = (0, 1)  #: two state indices for the figure of the region estimate
    denominator: Any = 1  #: the common denominator D > 0 of the terms (1 when V_dot is a sum)
    stability: Any = None  #: StabilityReport (lasalle.verify.stability), or None

    @property
    def proven(self) -> bool:
        """``verdict is Verdict.PROVEN`` (V_dot <= 0, globally or on the box: see :attr:`scope`)."""
        return self.verdict is Verdict.PROVEN

    @property
    def scope(self) -> str | None:
        """``"global"`` or ``"box"`` for a proven verdict (None otherwise, or without premises)."""
        if self.stability is not None:
            return self.stability.scope
        return "global" if self.proven else None

    @property
    def conclusion(self) -> str:
        """``globally asymptotically stable``, ``asymptotically stable on {V <= c}``,
        ``asymptotically stable``, ``stable`` or ``not shown``."""
        return "not shown" if self.stability is None else self.stability.conclusion.value

    @property
    def argument(self) -> str:
        """The sentence a textbook would write for the conclusion, naming the theorem and each premise."""
        return "the premises were not checked (verify(premises=False))" if self.stability is None else \
            self.stability.stability.argument

    @property
    def asymptotically_stable(self) -> bool:
        """Asymptotic stability shown, globally or on a certified region ``{V <= c}``."""
        return self.stability is not None and self.stability.asymptotically_stable

    @property
    def V_positive(self) -> str:
        """``proven`` / ``refuted`` / ``unknown``: V(x*) = 0 and V > 0 elsewhere."""
        return "unknown" if self.stability is None else self.stability.positivity.status.value

    @property
    def V_radially_unbounded(self) -> str:
        """``proven`` / ``refuted`` / ``unknown`` (needed for a global conclusion)."""
        return "unknown" if self.stability is None else self.stability.radial.status.value

    @property
    def invariance(self) -> str:
        """LaSalle's step: ``proven``, ``refuted``, ``unknown`` or ``not needed``."""
        return "unknown" if self.stability is None else self.stability.invariance_status

    def numeric(self, expr: sp.Expr) -> sp.Expr:
        """``expr`` with the symbolic gains replaced by their values."""
        from ._sym import exact

        return expr.subs({g: exact(v) for g, v in self.gains.items()})

    @functools.cached_property
    def _V_fn(self):
        return numpy_function(self.states, self.numeric(self.V))

    @functools.cached_property
    def _V_dot_fn(self):
        return numpy_function(self.states, self.numeric(self.V_dot))

    def V_at(self, x: ArrayLike) -> NDArray[np.float64]:
        """V at states ``x (..., n)`` (gains at their values): ``-> (...)``."""
        return self._V_fn(x)

    def V_dot_at(self, x: ArrayLike) -> NDArray[np.float64]:
        """The symbolic V_dot, compiled to NumPy, at states ``x (..., n)``: ``-> (...)``."""
        return self._V_dot_fn(x)

    def evidence_named(self, name: str) -> Evidence | None:
        """The evidence item called ``name``, if any."""
        return next((e for e in self.evidence if e.name == name), None)

    def to_json(self) -> dict[str, Any]:
        """The documented JSON form (see ``docs/verify.md``)."""
        return {
            "system": self.system,
            "verdict": self.verdict.value,
            "states": [str(s) for s in self.states],
            "V": str(self.V),
            "V_dot": str(self.V_dot),
            "terms": [str(t.expr) for t in self.terms],
            "proof": [t.to_json() for t in self.terms],
            "counterexample": None if self.counterexample is None else self.counterexample.to_json(),
            "box": self.box.to_dict(),
            "parameters": {str(g): float(v) for g, v in self.gains.items()},
            "equilibrium": list(self.equilibrium),
            "evidence": [e.to_json() for e in self.evidence],
            "search": {
                "sampler": "scrambled Sobol",
                "samples": self.search.samples,
                "starts": self.search.starts,
                "optimiser": "L-BFGS-B",
                "seed": self.search.seed,
                "digits": self.search.digits,
            },
            "region": None if self.region is None else {"method": "sampled", **self.region.to_json()},
            **(self.stability.to_json() if self.stability is not None else {
                "scope": self.scope, "V_positive": "unknown", "V_counterexample": None,
                "V_radially_unbounded": "unknown", "invariance": "unknown", "conclusion": "not shown",
                "argument": self.argument}),
        }

    def _repr_html_(self) -> str:
        """A compact table for notebooks: the verdict, the premises, V and V_dot."""
        from .._html import certificate_html

        return certificate_html(self)
