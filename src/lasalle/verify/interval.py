r"""Rigorous interval bounds of SymPy expressions on boxes, and branch-and-bound proofs with them.

Interval arithmetic
-------------------
:class:`IntervalFunction` compiles SymPy expressions of some variables into an evaluator over
:class:`Interval`\ s ``[lo, hi]`` whose endpoints are exact binary numbers held as python-flint
``arb`` values.  Every operation computes the endpoint formulas with Arb's ball arithmetic (an
Arb function applied to exact inputs returns a ball that contains the exact result) and keeps
the ball's lower end for ``lo`` and its upper end for ``hi``: outward rounding.  So for every
point ``x`` of the box the true value ``e(x)`` lies in ``[lo, hi]`` (the *enclosure
property*), by induction over the expression tree:

* ``+ - * /`` and integer powers use the endpoint formulas of interval arithmetic (a divisor
  containing 0 gives the whole line);
* increasing functions (``exp``, ``log``, ``log1p``, ``sqrt``, rational powers, ``tanh``,
  ``atan``, ``sinh``, ``asinh``, ``atanh``, ``asin``) map ``[lo, hi]`` to ``[f(lo), f(hi)]``;
  ``acos`` is decreasing; ``cosh`` and ``Abs`` are decreasing then increasing at 0;
* ``sin`` and ``cos`` take the endpoint values and add ``+-1`` wherever an extremum
  ``k pi`` (``cos``) or ``pi/2 + k pi`` (``sin``) may lie in the interval (Arb decides with a
  ball for pi, and includes the extremum when in doubt); ``tan`` is increasing between its poles;
* ``sign``, ``Min``, ``Max`` are monotone; ``Piecewise`` takes the hull of every branch whose
  condition may hold (conditions are decided with the same intervals, three-valued);
* exact rationals enter as the tightest enclosure of ``p/q`` (``arb(fmpq(p, q))``), never
  through a float; a SymPy ``Float`` enters as its exact binary value; ``pi`` and ``E`` as Arb
  balls.

Outside a function's domain (``log`` of an interval reaching 0, a division by an interval
containing 0) or where a bound is not finite, the result is the whole line, which no test
below accepts.  Keeping the endpoints exact (rather than a midpoint-radius ball) matters: a
product with an exact 0, or ``tanh`` at an endpoint 0, stays exactly 0, so a bound
``hi <= 0`` can be reached on boxes that touch the set where an expression vanishes.

Gradients and Hessians are SymPy derivatives evaluated in the same arithmetic: enclosures of
the derivative over the box.

Branch and bound: ``e <= 0`` on a box (:func:`prove_nonpositive`)
-----------------------------------------------------------------
The expression is written in shifted coordinates ``h = x - x*`` (exact SymPy substitution, so
that ``x*`` is the exact origin) and restricted to the states it depends on (the others cannot
change its value: the bound holds on the projection of the box, e.g. ``V_dot = -k1 dq^T
tanh(dq)`` of the two-link arm is bounded on the ``dq`` plane only).  The box is then split
until each sub-box ``B`` is settled:

1. **value**: ``hi <= 0`` (``< 0`` for the strict claim) of the least of three enclosures of
   ``e`` on ``B``: the natural one, the mean-value form ``e(m) + grad e(B) . (B - m)``, and the
   *monotonicity* form: where the enclosure of ``de/dh_i`` on ``B`` has one sign, ``e`` is
   largest on one face of ``B`` in ``h_i`` (``e(h) <= e(h with h_i on that face)`` for every
   ``h`` of ``B``), so ``e`` is bounded on that face instead (every such coordinate at once:
   each step stays in ``B``, where the derivative signs were shown).
2. **second order at x***: on a sub-box that contains ``x*`` (the first splits are at ``x*``,
   so such a box has ``x*`` as a corner), when ``e(x*) = 0`` and ``grad e(x*) = 0`` are shown
   *exactly* (SymPy: the substituted expressions simplify to 0; a ball containing 0 is not
   enough), Taylor's theorem gives ``e(x) = 1/2 h^T H(xi) h`` with ``xi`` on the segment
   ``[x*, x]``, which lies in ``B`` (a box is convex).  If every symmetric matrix of the interval
   Hessian ``H(B)`` is negative semidefinite (definite), ``e <= 0`` on ``B`` (``e < 0`` except at
   ``x*``).  Shown by: dropping rows and columns that are exactly 0; Gershgorin's discs of the
   interval matrix (``hi(H_ii) + sum_j max|H_ij| <= 0``, ``< 0`` for definite); or Weyl's
   inequality ``lambda_max(A) <= lambda_max(A_c) + ||A - A_c||_2`` with the midpoint matrix
   ``A_c``, ``||A - A_c||_2`` bounded by the Frobenius norm of the radius matrix ``r``, and
   ``-A_c - r I`` shown positive definite by an LDL^T factorisation in ball arithmetic whose
   pivots are all certainly positive.
3. **refutation**: ``e`` at the midpoint of ``B`` has an enclosure with ``lo > 0``: the
   midpoint (or a nearby decimal point) is re-checked at ``check_precision`` bits at its exact
   rational coordinates, in the original (unshifted) expression, and becomes the
   counterexample.
4. otherwise ``B`` is bisected: at ``x*`` in a coordinate where ``x*`` is interior, else in the
   coordinate of largest ``|de/dh_i| * width_i`` (the smear), else the widest.

Boxes are taken largest upper bound first (counterexamples early); a budget of boxes (or
seconds: that makes the result depend on the machine) stops the search with ``unknown`` and
the unsettled boxes.  Everything else is deterministic.

Semidefinite rates.  Most Lyapunov designs have ``V_dot`` only negative *semidefinite*
(``-k1 dq tanh dq`` vanishes on the whole plane ``dq = 0``).  The claim proven here is the
non-strict ``e <= 0``, for which ``hi = 0`` suffices: exact endpoints, the projection onto the
variables that appear and the monotonicity form settle boxes touching the zero set.  The strict
claim ``e < 0`` except at ``x*`` (``strict=True``: what the region estimate needs when it does
not rely on LaSalle's invariance step) is false for such rates, and comes out ``unknown``.

Region estimate (:func:`certify_level_set`)
-------------------------------------------
The largest ``c`` (to a relative tolerance) such that, on the box ``B``, ``V > c`` on every face
of ``B`` and ``V_dot <= 0`` (strict: ``V_dot < 0`` except at ``x*``) on ``{V <= c}``: then
``Omega_c = {x in B : V(x) <= c}`` is compact, lies in the interior of ``B`` and is positively
invariant.  The face bound is a best-first minimisation of the enclosure of ``V`` on each face;
the main search takes sub-boxes least ``lo(V)`` first, drops those with ``lo(V)`` above the
current bound ``c``, settles the others as in :func:`prove_nonpositive`, and lowers ``c`` below
``V`` at each rigorously found state with ``V_dot > 0``.  The certified ``c`` is a float below
``lo(V)`` of every sub-box left unsettled and below the face bound.
"""

from __future__ import annotations

import enum
import heapq
import itertools
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy as sp
from flint import arb, ctx, fmpq
from sympy.codegen.cfunctions import expm1 as _sp_expm1
from sympy.codegen.cfunctions import log1p as _sp_log1p

from ..errors import ParameterError, ShapeError
from .certificate import Box


class Status(enum.StrEnum):
    """The outcome of a proof attempt."""

    #: Shown, rigorously.
    PROVEN = "proven"
    #: A concrete counterexample, confirmed at high precision (or exactly).
    REFUTED = "refuted"
    #: Neither (a budget ran out, or no argument applies).
    UNKNOWN = "unknown"


# --------------------------------------------------------------------------------------------
# Intervals with exact arb endpoints
# --------------------------------------------------------------------------------------------


class Interval:
    """The real interval ``[lo, hi]``; ``lo``, ``hi`` are exact ``arb`` numbers (or +-inf).

    Immutable by convention.  The whole line (:data:`ENTIRE`) stands for "no bound known": a
    domain error, a non-finite value or an unsupported case.
    """

    __slots__ = ("lo", "hi")

    def __init__(self, lo: arb, hi: arb) -> None:
        self.lo = lo
        self.hi = hi

    @staticmethod
    def point(value: Any) -> Interval:
        """The tightest enclosure of an exact number (int, Fraction, SymPy Rational, float)."""
        q = _fraction(value)
        b = arb(fmpq(q.numerator, q.denominator))
        return Interval(b.lower(), b.upper())

    @staticmethod
    def between(lo: Any, hi: Any) -> Interval:
        """An enclosure of ``[lo, hi]`` for exact numbers ``lo <= hi``."""
        a, b = _fraction(lo), _fraction(hi)
        return Interval(arb(fmpq(a.numerator, a.denominator)).lower(), arb(fmpq(b.numerator, b.denominator)).upper())

    @property
    def finite(self) -> bool:
        """Both ends finite."""
        return self is not ENTIRE

    def bounds(self) -> tuple[float, float]:
        """``(lo, hi)`` as floats rounded outward."""
        if self is ENTIRE:
            return -math.inf, math.inf
        return _float_down(self.lo), _float_up(self.hi)

    def contains(self, x: Any) -> bool:
        """Whether the exact number ``x`` lies in the interval."""
        if self is ENTIRE:
            return True
        return _arb_fraction(self.lo) <= _fraction(x) <= _arb_fraction(self.hi)

    def __repr__(self) -> str:
        lo, hi = self.bounds()
        return f"Interval[{lo!r}, {hi!r}]"


ENTIRE = Interval(arb.neg_inf(), arb.pos_inf())
_ZERO = arb(0)
_ONE = arb(1)


def _fraction(value: Any) -> Fraction:
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ParameterError(f"an exact number must be finite; got {value!r}")
        return Fraction(value)
    e = sp.sympify(value)
    if e.is_Rational:
        return Fraction(int(e.p), int(e.q))
    if e.is_Float:
        r = sp.Rational(e)  # the Float's exact binary value
        return Fraction(int(r.p), int(r.q))
    raise ParameterError(f"expected an exact number (int, Fraction, Rational or float); got {value!r}")


def _arb_fraction(a: arb) -> Fraction:
    """The exact value of an exact finite arb."""
    m, e = a.man_exp()
    m, e = int(m), int(e)
    return Fraction(m * 2**e) if e >= 0 else Fraction(m, 2 ** (-e))


def _float_down(a: arb) -> float:
    """The largest float <= the exact arb ``a``."""
    if not a.is_finite():
        return -math.inf
    return _fdown(_arb_fraction(a))


def _float_up(a: arb) -> float:
    """The smallest float >= the exact arb ``a``."""
    if not a.is_finite():
        return math.inf
    return _fup(_arb_fraction(a))


def _fdown(q: Fraction) -> float:
    try:
        f = float(q)
    except OverflowError:
        return sys.float_info.max if q > 0 else -math.inf
    return math.nextafter(f, -math.inf) if Fraction(f) > q else f


def _fup(q: Fraction) -> float:
    try:
        f = float(q)
    except OverflowError:
        return math.inf if q > 0 else -sys.float_info.max
    return math.nextafter(f, math.inf) if Fraction(f) < q else f


def _mk(lo: arb, hi: arb) -> Interval:
    if not (lo.is_finite() and hi.is_finite()):
        return ENTIRE
    return Interval(lo, hi)


def _hull_balls(*balls: arb) -> Interval:
    lo = balls[0].lower()
    hi = balls[0].upper()
    for b in balls[1:]:
        bl, bu = b.lower(), b.upper()
        if bl < lo:
            lo = bl
        if bu > hi:
            hi = bu
    return _mk(lo, hi)


def _hull(a: Interval, b: Interval) -> Interval:
    if a is ENTIRE or b is ENTIRE:
        return ENTIRE
    return Interval(a.lo if a.lo < b.lo else b.lo, a.hi if a.hi > b.hi else b.hi)


def _add(a: Interval, b: Interval) -> Interval:
    if a is ENTIRE or b is ENTIRE:
        return ENTIRE
    return _mk((a.lo + b.lo).lower(), (a.hi + b.hi).upper())


def _neg(a: Interval) -> Interval:
    if a is ENTIRE:
        return ENTIRE
    return Interval(-a.hi, -a.lo)


def _mul(a: Interval, b: Interval) -> Interval:
    if a is ENTIRE or b is ENTIRE:
        return ENTIRE
    if a.lo >= 0 and b.lo >= 0:
        return _mk((a.lo * b.lo).lower(), (a.hi * b.hi).upper())
    return _hull_balls(a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi)


def _recip(b: Interval) -> Interval:
    if b is ENTIRE or not (b.lo > 0 or b.hi < 0):
        return ENTIRE
    return _mk((_ONE / b.hi).lower(), (_ONE / b.lo).upper())


def _pow_int(a: Interval, n: int) -> Interval:
    if n == 0:
        return Interval(_ONE, _ONE)
    if n < 0:
        return _recip(_pow_int(a, -n))
    if a is ENTIRE:
        return ENTIRE
    if n == 1:
        return a
    if n % 2:
        return _mk((a.lo**n).lower(), (a.hi**n).upper())
    if a.lo >= 0:
        return _mk((a.lo**n).lower(), (a.hi**n).upper())
    if a.hi <= 0:
        return _mk((a.hi**n).lower(), (a.lo**n).upper())
    m = -a.lo if -a.lo > a.hi else a.hi
    return _mk(_ZERO, (m**n).upper())


def _increasing(fn: Callable[[arb], arb], a: Interval) -> Interval:
    if a is ENTIRE:
        return ENTIRE
    return _mk(fn(a.lo).lower(), fn(a.hi).upper())


def _exp(a: Interval) -> Interval:
    return _increasing(arb.exp, a)


def _log(a: Interval) -> Interval:
    if a is ENTIRE or not a.lo > 0:
        return ENTIRE
    return _increasing(arb.log, a)


def _log1p(a: Interval) -> Interval:
    if a is ENTIRE or not a.lo > -1:
        return ENTIRE
    return _increasing(arb.log1p, a)


def _sqrt(a: Interval) -> Interval:
    if a is ENTIRE or not a.lo >= 0:
        return ENTIRE
    return _increasing(arb.sqrt, a)


def _rational_power(a: Interval, p: int, q: int) -> Interval:
    """``a**(p/q)`` for ``q > 1``: real (SymPy's principal branch) only for ``a >= 0``."""
    if a is ENTIRE or not a.lo >= 0:
        return ENTIRE
    r = arb(fmpq(p, q))

    def f(x: arb) -> arb:
        if x == 0:
            return _ZERO if p > 0 else arb.pos_inf()
        return x**r

    if p > 0:
        return _mk(f(a.lo).lower(), f(a.hi).upper())
    if not a.lo > 0:
        return ENTIRE
    return _mk(f(a.hi).lower(), f(a.lo).upper())


def _cosh(a: Interval) -> Interval:
    if a is ENTIRE:
        return ENTIRE
    if a.lo >= 0:
        return _increasing(arb.cosh, a)
    if a.hi <= 0:
        return _mk(a.hi.cosh().lower(), a.lo.cosh().upper())
    m = -a.lo if -a.lo > a.hi else a.hi
    return _mk(_ONE, m.cosh().upper())


def _abs(a: Interval) -> Interval:
    if a is ENTIRE:
        return ENTIRE
    if a.lo >= 0:
        return a
    if a.hi <= 0:
        return _neg(a)
    return Interval(_ZERO, -a.lo if -a.lo > a.hi else a.hi)


def _sign(a: Interval) -> Interval:
    if a is ENTIRE:
        return Interval(-_ONE, _ONE)
    return Interval(a.lo.sgn(), a.hi.sgn())


def _may_hit(a: Interval, offset: arb) -> tuple[bool, bool]:
    """Whether some ``(k + offset) pi`` with k even / k odd may lie in ``a`` (conservative)."""
    pi = arb.pi()
    k0 = int(((a.lo / pi) - offset).lower().floor().unique_fmpz())
    k1 = int(((a.hi / pi) - offset).upper().ceil().unique_fmpz())
    even = odd = False
    for k in range(k0, k1 + 1):
        t = (arb(k) + offset) * pi
        if t < a.lo or t > a.hi:  # certainly outside
            continue
        if k % 2:
            odd = True
        else:
            even = True
    return even, odd


def _periodic(a: Interval, fn: Callable[[arb], arb], offset: arb) -> Interval:
    if a is ENTIRE or not (a.hi - a.lo).upper() < 2 * arb.pi().lower():
        return Interval(-_ONE, _ONE)
    top, bottom = _may_hit(a, offset)
    r = _hull_balls(fn(a.lo), fn(a.hi))
    lo = -_ONE if bottom or r.lo < -1 else r.lo
    hi = _ONE if top or r.hi > 1 else r.hi
    return Interval(lo, hi)


_HALF = arb(fmpq(1, 2))


def _cos(a: Interval) -> Interval:
    return _periodic(a, arb.cos, _ZERO)  # maxima at 2k pi, minima at (2k+1) pi


def _sin(a: Interval) -> Interval:
    return _periodic(a, arb.sin, _HALF)  # maxima at pi/2 + 2k pi, minima at pi/2 + (2k+1) pi


def _tan(a: Interval) -> Interval:
    if a is ENTIRE:
        return ENTIRE
    even, odd = _may_hit(a, _HALF)
    if even or odd or not (a.hi - a.lo).upper() < arb.pi().lower():
        return ENTIRE
    return _increasing(arb.tan, a)


def _domain(lo: int | None, hi: int | None, fn: Callable[[arb], arb], increasing: bool = True):
    def f(a: Interval) -> Interval:
        if a is ENTIRE or (lo is not None and not a.lo > lo) or (hi is not None and not a.hi < hi):
            return ENTIRE
        if increasing:
            return _increasing(fn, a)
        return _mk(fn(a.hi).lower(), fn(a.lo).upper())
    return f


def _closed_domain(lo: int, hi: int, fn: Callable[[arb], arb], increasing: bool):
    def f(a: Interval) -> Interval:
        if a is ENTIRE or not (a.lo >= lo and a.hi <= hi):
            return ENTIRE
        if increasing:
            return _increasing(fn, a)
        return _mk(fn(a.hi).lower(), fn(a.lo).upper())
    return f


#: One-argument SymPy functions and their interval versions.
_UNARY: dict[type, Callable[[Interval], Interval]] = {
    sp.exp: _exp,
    sp.log: _log,
    _sp_log1p: _log1p,
    _sp_expm1: lambda a: _increasing(arb.expm1, a),
    sp.sin: _sin,
    sp.cos: _cos,
    sp.tan: _tan,
    sp.tanh: lambda a: _increasing(arb.tanh, a),
    sp.sinh: lambda a: _increasing(arb.sinh, a),
    sp.cosh: _cosh,
    sp.sech: lambda a: _recip(_cosh(a)),
    sp.sec: lambda a: _recip(_cos(a)),
    sp.csc: lambda a: _recip(_sin(a)),
    sp.cot: lambda a: _recip(_tan(a)),
    sp.coth: lambda a: _recip(_increasing(arb.tanh, a)),
    sp.atan: lambda a: _increasing(arb.atan, a),
    sp.asinh: lambda a: _increasing(arb.asinh, a),
    sp.atanh: _domain(-1, 1, arb.atanh),
    sp.asin: _closed_domain(-1, 1, arb.asin, True),
    sp.acos: _closed_domain(-1, 1, arb.acos, False),
    sp.Abs: _abs,
    sp.sign: _sign,
}

#: Functions whose derivative is not continuous (or does not exist) somewhere.
_NONSMOOTH = (sp.Abs, sp.sign, sp.Piecewise, sp.Min, sp.Max, sp.Heaviside, sp.floor, sp.ceiling)

SUPPORTED = sorted({f.__name__ for f in _UNARY} | {"Add", "Mul", "Pow", "Min", "Max", "Piecewise"})


# --------------------------------------------------------------------------------------------
# Compilation of SymPy expressions
# --------------------------------------------------------------------------------------------

Env = list
Node = Callable[[Env, list], Interval]


class IntervalFunction:
    """SymPy expressions of ``variables`` compiled to enclosures over :class:`Interval` boxes.

    Parameters
    ----------
    variables : sequence of sympy.Symbol
    exprs : sequence of sympy.Expr
        Free of symbols other than ``variables`` (substitute the gains first).

    Raises
    ------
    ParameterError
        If an expression has another free symbol or a function without an interval version.

    Notes
    -----
    Common subexpressions (``sympy.cse``) are evaluated once per call.  Calls use the current
    ``flint.ctx.prec`` (53 bits unless set); :meth:`at_precision` sets it for one call.
    """

    def __init__(self, variables: Sequence[sp.Symbol], exprs: Sequence[Any]) -> None:
        self.variables = tuple(variables)
        self.exprs = tuple(sp.sympify(e) for e in exprs)
        extra = set().union(*(e.free_symbols for e in self.exprs)) - set(self.variables) if self.exprs else set()
        if extra:
            raise ParameterError(
                f"expressions for interval evaluation may only use the variables "
                f"{[str(v) for v in self.variables]}; they also use {sorted(map(str, extra))}: "
                "substitute their values first"
            )
        self.smooth = not any(e.has(*_NONSMOOTH) for e in self.exprs)
        self._const_specs: list[Any] = []
        self._const_index: dict[Any, int] = {}
        self._const_cache: dict[int, list[Interval]] = {}
        index: dict[sp.Symbol, int] = {v: i for i, v in enumerate(self.variables)}
        replacements, reduced = sp.cse(list(self.exprs)) if self.exprs else ([], [])
        self._steps: list[Node] = []
        for sym, sub in replacements:
            self._steps.append(self._compile(sub, index))
            index[sym] = len(self.variables) + len(self._steps) - 1
        self._outputs = [self._compile(r, index) for r in reduced]

    # -- evaluation --------------------------------------------------------------------------

    def __call__(self, X: Sequence[Interval]) -> tuple[Interval, ...]:
        """Enclosures of the expressions for the variables in the intervals ``X``."""
        if len(X) != len(self.variables):
            raise ShapeError(f"expected {len(self.variables)} intervals; got {len(X)}")
        consts = self._constants()
        env = list(X)
        for step in self._steps:
            env.append(step(env, consts))
        return tuple(o(env, consts) for o in self._outputs)

    def at_precision(self, X: Sequence[Interval], bits: int) -> tuple[Interval, ...]:
        """:meth:`__call__` at ``bits`` bits of working precision."""
        with ctx.workprec(bits):
            return self(X)

    def on_box(self, lower: Sequence[Any], upper: Sequence[Any]) -> tuple[Interval, ...]:
        """Enclosures on the box ``lower <= x <= upper`` (exact numbers)."""
        return self([Interval.between(a, b) for a, b in zip(lower, upper, strict=True)])

    def at_point(self, x: Sequence[Any], bits: int | None = None) -> tuple[Interval, ...]:
        """Enclosures at the exact point ``x`` (``bits`` of precision, default current)."""
        if bits is None:
            return self([Interval.point(v) for v in x])
        with ctx.workprec(bits):
            return self([Interval.point(v) for v in x])

    def _constants(self) -> list[Interval]:
        prec = ctx.prec
        c = self._const_cache.get(prec)
        if c is None:
            c = [_constant(spec) for spec in self._const_specs]
            self._const_cache[prec] = c
        return c

    # -- compilation -------------------------------------------------------------------------

    def _const(self, spec: Any) -> Node:
        j = self._const_index.get(spec)
        if j is None:
            j = len(self._const_specs)
            self._const_specs.append(spec)
            self._const_index[spec] = j
        return lambda env, c: c[j]

    def _compile(self, e: sp.Expr, index: Mapping[sp.Symbol, int]) -> Node:
        if e.is_Symbol:
            i = index[e]
            return lambda env, c: env[i]
        if e.is_Rational:
            return self._const(("q", int(e.p), int(e.q)))
        if e.is_Float:
            q = Fraction(sp.Rational(e).p, sp.Rational(e).q)
            return self._const(("q", q.numerator, q.denominator))
        if e is sp.pi:
            return self._const(("pi",))
        if e is sp.E:
            return self._const(("e",))
        if e.is_Add:
            parts = [self._compile(a, index) for a in e.args]

            def add(env, c):
                acc = parts[0](env, c)
                for p in parts[1:]:
                    acc = _add(acc, p(env, c))
                return acc
            return add
        if e.is_Mul:
            coeff, rest = e.as_coeff_Mul()
            factors = [self._compile(a, index) for a in sp.Mul.make_args(rest)]

            def mul(env, c):
                acc = factors[0](env, c)
                for p in factors[1:]:
                    acc = _mul(acc, p(env, c))
                return acc
            if coeff == 1:
                return mul
            if coeff == -1:
                return lambda env, c: _neg(mul(env, c))
            k = self._compile(coeff, index)
            return lambda env, c: _mul(k(env, c), mul(env, c))
        if e.is_Pow:
            return self._compile_pow(e, index)
        if isinstance(e, sp.Piecewise):
            return self._compile_piecewise(e, index)
        if isinstance(e, (sp.Min, sp.Max)):
            parts = [self._compile(a, index) for a in e.args]
            is_min = isinstance(e, sp.Min)

            def minmax(env, c):
                vals = [p(env, c) for p in parts]
                if any(v is ENTIRE for v in vals):
                    return ENTIRE
                pick = min if is_min else max
                lo = pick((v.lo for v in vals), key=_arb_fraction)
                hi = pick((v.hi for v in vals), key=_arb_fraction)
                return Interval(lo, hi)
            return minmax
        fn = _UNARY.get(type(e))
        if fn is not None and len(e.args) == 1:
            arg = self._compile(e.args[0], index)
            return lambda env, c: fn(arg(env, c))
        if isinstance(e, sp.log) and len(e.args) == 2:  # log(x, b) = log x / log b
            return self._compile(sp.log(e.args[0]) / sp.log(e.args[1]), index)
        raise ParameterError(
            f"interval evaluation does not support {type(e).__name__} (in {e}); supported: {', '.join(SUPPORTED)}"
        )

    def _compile_pow(self, e: sp.Pow, index: Mapping[sp.Symbol, int]) -> Node:
        b, p = e.args
        if b is sp.E:
            arg = self._compile(p, index)
            return lambda env, c: _exp(arg(env, c))
        base = self._compile(b, index)
        if p.is_Integer:
            n = int(p)
            return lambda env, c: _pow_int(base(env, c), n)
        if p.is_Rational:
            num, den = int(p.p), int(p.q)
            if den == 2:
                def half(env, c):
                    return _pow_int(_sqrt(base(env, c)), num)
                return half
            return lambda env, c: _rational_power(base(env, c), num, den)
        # x**y = exp(y log x), x > 0
        expo = self._compile(p, index)
        return lambda env, c: _exp(_mul(expo(env, c), _log(base(env, c))))

    def _compile_piecewise(self, e: sp.Piecewise, index: Mapping[sp.Symbol, int]) -> Node:
        branches = [(self._compile(x, index), self._compile_cond(cnd, index)) for x, cnd in e.args]

        def piecewise(env, c):
            out: Interval | None = None
            for value, cond in branches:
                holds = cond(env, c)
                if holds is False:
                    continue
                v = value(env, c)
                out = v if out is None else _hull(out, v)
                if holds is True:
                    return out
            return ENTIRE  # no branch certainly holds: the expression may be undefined
        return piecewise

    def _compile_cond(self, cnd: Any, index: Mapping[sp.Symbol, int]) -> Callable[[Env, list], bool | None]:
        if cnd is sp.true or cnd is True:
            return lambda env, c: True
        if cnd is sp.false or cnd is False:
            return lambda env, c: False
        if isinstance(cnd, sp.Not):
            inner = self._compile_cond(cnd.args[0], index)
            return lambda env, c: (None if (r := inner(env, c)) is None else not r)
        if isinstance(cnd, (sp.And, sp.Or)):
            parts = [self._compile_cond(a, index) for a in cnd.args]
            is_and = isinstance(cnd, sp.And)

            def logic(env, c):
                vals = [p(env, c) for p in parts]
                if is_and:
                    return False if False in vals else (True if all(v is True for v in vals) else None)
                return True if True in vals else (False if all(v is False for v in vals) else None)
            return logic
        if isinstance(cnd, sp.core.relational.Relational):
            d = self._compile(cnd.lhs - cnd.rhs, index)
            op = cnd.rel_op

            def rel(env, c):
                x = d(env, c)
                if x is ENTIRE:
                    return None
                if op in ("<", "<=", ">", ">="):
                    if op in (">", ">="):
                        x = _neg(x)
                    strict = op in ("<", ">")
                    if (x.hi < 0) if strict else (x.hi <= 0):
                        return True
                    if (x.lo >= 0) if strict else (x.lo > 0):
                        return False
                    return None
                zero = x.lo == 0 and x.hi == 0
                excluded = x.lo > 0 or x.hi < 0
                if op == "==":
                    return True if zero else (False if excluded else None)
                if op == "!=":
                    return False if zero else (True if excluded else None)
                return None
            return rel
        raise ParameterError(f"interval evaluation does not support the condition {cnd}")


def _constant(spec: tuple) -> Interval:
    if spec[0] == "q":
        b = arb(fmpq(spec[1], spec[2]))
    elif spec[0] == "pi":
        b = arb.pi()
    else:
        b = arb(1).exp()
    return Interval(b.lower(), b.upper())


# --------------------------------------------------------------------------------------------
# Public helpers: enclosures on a box
# --------------------------------------------------------------------------------------------


def exact(value: Any) -> sp.Rational:
    """``value`` as an exact SymPy rational: a float by its shortest decimal form (``0.4 -> 2/5``).

    Raises
    ------
    ParameterError
        If ``value`` is not a finite real number.
    """
    e = sp.sympify(value)
    if e.is_Rational:
        return e
    if isinstance(value, Fraction):
        return sp.Rational(value.numerator, value.denominator)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"expected a finite real number; got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"expected a finite real number; got {value!r}")
    return sp.Rational(repr(v))


def numeric(expr: Any, values: Mapping[sp.Symbol, Any] | None) -> sp.Expr:
    """``expr`` with every gain of ``values`` replaced by its exact rational value."""
    e = sp.sympify(expr)
    if values:
        e = e.xreplace({g: exact(v) for g, v in values.items()})
    return e


def _bounds_of(box: Box | Sequence[tuple[Any, Any]], n: int) -> list[tuple[Fraction, Fraction]]:
    if isinstance(box, Box):
        pairs = list(zip(box.lower, box.upper))
    else:
        pairs = [tuple(p) for p in box]
    if len(pairs) != n:
        raise ShapeError(f"box needs one (lower, upper) pair per state ({n}); got {len(pairs)}")
    out = []
    for a, b in pairs:
        fa, fb = _fraction(exact(a)), _fraction(exact(b))
        if not fa < fb:
            raise ParameterError(f"box bounds must satisfy lower < upper; got [{a}, {b}]")
        out.append((fa, fb))
    return out


def enclose(
    expr: Any, states: Sequence[sp.Symbol], box: Box | Sequence[tuple[Any, Any]],
    values: Mapping[sp.Symbol, Any] | None = None,
) -> Interval:
    """An interval that contains ``expr(x)`` for every ``x`` of the box (gains at ``values``).

    Raises
    ------
    ParameterError
        If a symbol other than the states is left, or a function is not supported.
    """
    bounds = _bounds_of(box, len(states))
    return IntervalFunction(states, [numeric(expr, values)]).on_box(*zip(*bounds))[0]


def enclose_gradient(
    expr: Any, states: Sequence[sp.Symbol], box: Box | Sequence[tuple[Any, Any]],
    values: Mapping[sp.Symbol, Any] | None = None,
) -> tuple[Interval, ...]:
    """Enclosures of ``d expr / d x_i`` on the box, one per state."""
    e = numeric(expr, values)
    bounds = _bounds_of(box, len(states))
    return IntervalFunction(states, [sp.diff(e, s) for s in states]).on_box(*zip(*bounds))


def enclose_hessian(
    expr: Any, states: Sequence[sp.Symbol], box: Box | Sequence[tuple[Any, Any]],
    values: Mapping[sp.Symbol, Any] | None = None,
) -> tuple[tuple[Interval, ...], ...]:
    """Enclosures of ``d^2 expr / d x_i d x_j`` on the box: an ``n x n`` symmetric nested tuple."""
    e = numeric(expr, values)
    n = len(states)
    pairs = [(i, j) for i in range(n) for j in range(i, n)]
    fn = IntervalFunction(states, [sp.diff(e, states[i], states[j]) for i, j in pairs])
    vals = fn.on_box(*zip(*_bounds_of(box, n)))
    H: list[list[Interval]] = [[ENTIRE] * n for _ in range(n)]
    for (i, j), v in zip(pairs, vals):
        H[i][j] = H[j][i] = v
    return tuple(tuple(r) for r in H)


def is_exactly_zero(expr: Any) -> bool | None:
    """True when ``expr`` (a constant) simplifies to 0, False when shown non-zero, else None.

    Non-zero is shown by a 200-bit enclosure that excludes 0.
    """
    e = sp.sympify(expr)
    if e == 0:
        return True
    try:
        s = sp.simplify(e)
    except Exception:  # pragma: no cover - SymPy failures are treated as "not shown"
        s = e
    if s == 0 or s.is_zero is True:
        return True
    if not s.free_symbols:
        try:
            v = IntervalFunction((), [s]).at_point((), bits=200)[0]
        except ParameterError:
            return None
        if v.finite and (v.lo > 0 or v.hi < 0):
            return False
    return None


def negative_definite(H: Sequence[Sequence[Interval]], *, strict: bool) -> tuple[bool, str]:
    """Whether every symmetric matrix in the interval matrix ``H`` is negative (semi)definite.

    ``strict`` asks for definite.  Returns ``(shown, how)``.  Sound (see the module notes);
    not complete: False means "not shown".
    """
    n = len(H)
    keep = [i for i in range(n) if not all(H[i][j].finite and H[i][j].lo == 0 and H[i][j].hi == 0 for j in range(n))]
    if strict and len(keep) < n:
        return False, "a row of the Hessian is exactly zero"
    if not keep:
        return True, "the Hessian is exactly zero on the box"
    A = [[H[i][j] for j in keep] for i in keep]
    m = len(A)
    if any(not A[i][j].finite for i in range(m) for j in range(m)):
        return False, "the Hessian enclosure is not finite"
    # Gershgorin discs of every matrix in [A]
    ok = True
    for i in range(m):
        s = A[i][i].hi
        for j in range(m):
            if j != i:
                a = A[i][j]
                s = (s + (-a.lo if -a.lo > a.hi else a.hi)).upper()
        if not (s < 0 if strict else s <= 0):
            ok = False
            break
    if ok:
        return True, "Gershgorin discs of the interval Hessian lie in Re " + ("< 0" if strict else "<= 0")
    # Weyl: lambda_max(A) <= lambda_max(A_c) + ||R||_F; -A_c - ||R||_F I positive definite
    mid = [[(A[i][j].lo + A[i][j].hi) / 2 for j in range(m)] for i in range(m)]
    rad2 = _ZERO
    for i in range(m):
        for j in range(m):
            r = ((A[i][j].hi - A[i][j].lo) / 2).upper()
            rad2 = (rad2 + r * r).upper()
    rf = rad2.sqrt().upper()
    B = [[-mid[i][j] - (rf if i == j else _ZERO) for j in range(m)] for i in range(m)]
    if _ldl_positive(B):
        return True, ("midpoint Hessian minus the Frobenius norm of the radius matrix is negative definite "
                      "(LDL^T pivots in ball arithmetic), by Weyl's inequality")
    return False, "neither Gershgorin's discs nor the midpoint-radius test show the interval Hessian " + (
        "negative definite" if strict else "negative semidefinite")


def _ldl_positive(B: list[list[arb]]) -> bool:
    """Whether the symmetric ball matrix ``B`` is certainly positive definite (LDL^T, upper part)."""
    m = len(B)
    L = [[_ZERO] * m for _ in range(m)]
    d = [_ZERO] * m
    for k in range(m):
        s = B[k][k]
        for j in range(k):
            s = s - L[k][j] * L[k][j] * d[j]
        if not s > 0:
            return False
        d[k] = s
        for i in range(k + 1, m):
            t = B[min(i, k)][max(i, k)]
            for j in range(k):
                t = t - L[i][j] * L[k][j] * d[j]
            L[i][k] = t / s
    return True


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Witness:
    """A state at which an expression was evaluated rigorously (a counterexample).

    ``x`` are floats in the states' order; ``exact`` the exact rational coordinates at which
    ``enclosure`` (outward-rounded floats) was computed at ``bits`` bits; ``value`` its midpoint.
    """

    x: tuple[float, ...]
    exact: tuple[str, ...]
    value: float
    enclosure: tuple[float, float]
    bits: int

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of every field."""
        return {"x": list(self.x), "exact": list(self.exact), "value": self.value,
                "enclosure": list(self.enclosure), "bits": self.bits}


@dataclass(frozen=True, kw_only=True)
class BranchAndBound:
    """Budget and precision of a branch-and-bound proof.

    Parameters
    ----------
    max_boxes : int
        Sub-boxes examined before giving up (``unknown``), >= 1.
    max_seconds : float or None
        A wall-clock budget as well; None (default) keeps the result deterministic.
    min_width : float
        Sub-boxes narrower than this fraction of the box in every coordinate are not split
        further (they stay unsettled), in (0, 1).
    precision : int
        Bits of the interval arithmetic, >= 30.
    check_precision : int
        Bits of the re-evaluation of a counterexample, >= precision.

    Raises
    ------
    ParameterError
        If a value is out of range.
    """

    max_boxes: int = 200_000
    max_seconds: float | None = None
    min_width: float = 2.0**-40
    precision: int = 53
    check_precision: int = 200

    def __post_init__(self) -> None:
        if not isinstance(self.max_boxes, int) or isinstance(self.max_boxes, bool) or self.max_boxes < 1:
            raise ParameterError(f"BranchAndBound.max_boxes must be an integer >= 1; got {self.max_boxes!r}")
        if self.max_seconds is not None and not (isinstance(self.max_seconds, (int, float)) and self.max_seconds > 0):
            raise ParameterError(f"BranchAndBound.max_seconds must be > 0 or None; got {self.max_seconds!r}")
        if not (isinstance(self.min_width, (int, float)) and 0 < self.min_width < 1):
            raise ParameterError(f"BranchAndBound.min_width must lie in (0, 1); got {self.min_width!r}")
        if not isinstance(self.precision, int) or self.precision < 30:
            raise ParameterError(f"BranchAndBound.precision must be an integer >= 30; got {self.precision!r}")
        if not isinstance(self.check_precision, int) or self.check_precision < self.precision:
            raise ParameterError(
                f"BranchAndBound.check_precision must be an integer >= precision ({self.precision}); "
                f"got {self.check_precision!r}"
            )


@dataclass(frozen=True, kw_only=True)
class BoundProof:
    """The result of :func:`prove_nonpositive`.

    Attributes
    ----------
    status : Status
        ``proven``: the claim holds at every state of ``box``; ``refuted``: ``counterexample``
        has ``expr > 0`` (re-checked at ``check_precision`` bits); ``unknown``: the budget ran
        out with ``unproven`` left.
    claim : str
        ``"V_dot <= 0"`` or ``"V_dot < 0 except at x*"`` (with the expression's name).
    strict : bool
    box : Box
    variables : tuple of str
        The states the expression depends on; the bound was proven on the projection onto them.
    boxes, depth : int
        Sub-boxes examined; deepest split level.
    seconds : float
    unproven : tuple of Box
        The unsettled sub-boxes (full dimension: the projected-out states span the box).
    unproven_fraction : float
        Their volume over the projected box's.
    counterexample : Witness or None
    second_order : str
        What was shown at ``x*`` (value, gradient) for the Taylor argument, or why it is not used.
    reason : str
        One sentence.
    """

    status: Status
    claim: str
    strict: bool
    box: Box
    variables: tuple[str, ...]
    boxes: int
    depth: int
    seconds: float
    unproven: tuple[Box, ...]
    unproven_fraction: float
    counterexample: Witness | None
    second_order: str
    reason: str

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of every field."""
        return {
            "status": self.status.value, "claim": self.claim, "strict": self.strict,
            "box": self.box.to_dict(), "variables": list(self.variables), "boxes": self.boxes,
            "depth": self.depth, "seconds": self.seconds,
            "unproven": [b.to_dict() for b in self.unproven], "unproven_fraction": self.unproven_fraction,
            "counterexample": None if self.counterexample is None else self.counterexample.to_json(),
            "second_order": self.second_order, "reason": self.reason,
        }


@dataclass(frozen=True, kw_only=True)
class LevelSet:
    """The result of :func:`certify_level_set`: ``Omega_c = {x in box : V(x) <= c}``.

    Attributes
    ----------
    status : Status
        ``proven`` when ``c > 0``: ``V > c`` on the box's faces and V_dot <= 0 (``strict``:
        V_dot < 0 except at x*) on ``Omega_c``; ``refuted`` when V_dot > 0 arbitrarily close
        to x* (no level set works; ``witness``); else ``unknown`` (``c = 0``).
    c : float
        The certified level (a float below every bound used).
    c_upper : float or None
        A rigorous upper end: no ``c >= c_upper`` satisfies the claim (V at a state of a face,
        or at a state with V_dot > 0), None if none was found.
    limited_by : str
        ``"box"`` (the faces), ``"violation"`` (a state with V_dot > 0), ``"unsettled"``
        (sub-boxes left by the budget or the minimum width) or ``"equilibrium"``.
    strict : bool
    box : Box
    boxes, depth : int
    seconds : float
    witness : Witness or None
        The state with V_dot > 0 that limits ``c`` (re-checked), if any.
    reason : str
    """

    status: Status
    c: float
    c_upper: float | None
    limited_by: str
    strict: bool
    box: Box
    boxes: int
    depth: int
    seconds: float
    witness: Witness | None
    reason: str

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of every field."""
        return {
            "status": self.status.value, "c": self.c, "c_upper": self.c_upper, "limited_by": self.limited_by,
            "strict": self.strict, "box": self.box.to_dict(), "boxes": self.boxes, "depth": self.depth,
            "seconds": self.seconds, "witness": None if self.witness is None else self.witness.to_json(),
            "reason": self.reason,
        }


# --------------------------------------------------------------------------------------------
# The problem in shifted, projected coordinates
# --------------------------------------------------------------------------------------------

FBox = tuple[tuple[Fraction, Fraction], ...]


def _check_states(states: Sequence[sp.Symbol]) -> tuple[sp.Symbol, ...]:
    st = tuple(states)
    if not st or not all(isinstance(s, sp.Symbol) for s in st):
        raise ParameterError(f"states must be a non-empty sequence of sympy Symbols; got {states!r}")
    if len(set(st)) != len(st):
        raise ParameterError(f"states must be distinct; got {[str(s) for s in st]}")
    return st


class _Shift:
    """Coordinates ``h = x - x*`` (exact): ``x_i`` is replaced by ``x*_i + h_i`` where ``x*_i != 0``."""

    def __init__(self, states: tuple[sp.Symbol, ...], x_star: Sequence[Any], bounds: list[tuple[Fraction, Fraction]]):
        if len(x_star) != len(states):
            raise ShapeError(f"x_star needs one value per state ({len(states)}); got {len(x_star)}")
        self.states = states
        self.star = tuple(exact(v) for v in x_star)
        self.star_q = tuple(_fraction(v) for v in self.star)
        self.h = tuple(s if v == 0 else sp.Dummy(f"{s.name}_h", real=True) for s, v in zip(states, self.star))
        self.forward = {s: v + h for s, v, h in zip(states, self.star, self.h) if v != 0}
        self.bounds = bounds
        self.hbounds: FBox = tuple((a - q, b - q) for (a, b), q in zip(bounds, self.star_q))
        self.inside = all(a <= 0 <= b for a, b in self.hbounds)
        self.interior = all(a < 0 < b for a, b in self.hbounds)

    def shifted(self, e: sp.Expr) -> sp.Expr:
        return e.xreplace(self.forward) if self.forward else e


class _Rate:
    """An expression ``e(h)`` restricted to the coordinates it depends on, with its derivatives."""

    def __init__(self, e: sp.Expr, shift: _Shift, name: str, use_second_order: bool = True):
        self.name = name
        self.shift = shift
        self.e_orig = e
        self.e = sp.sympify(shift.shifted(e))
        free = self.e.free_symbols
        self.used = tuple(i for i, h in enumerate(shift.h) if h in free)
        self.vars = tuple(shift.h[i] for i in self.used)
        self.f = IntervalFunction(self.vars, [self.e])
        self.smooth = self.f.smooth
        self.grad = (IntervalFunction(self.vars, [self.e, *[sp.diff(self.e, v) for v in self.vars]])
                     if self.smooth else None)
        self.hess: IntervalFunction | None = None
        self.pairs = [(i, j) for i in range(len(self.vars)) for j in range(i, len(self.vars))]
        self.orig = IntervalFunction(shift.states, [e])
        self.local = self._local() if shift.inside else "x* is not in the box"
        self.second_order = self.local == "ok" and self.smooth and bool(self.vars)
        if self.second_order and use_second_order:
            second = [sp.diff(self.e, self.vars[i], self.vars[j]) for i, j in self.pairs]
            self.hess = IntervalFunction(self.vars, second)

    def _local(self) -> str:
        at0 = {v: 0 for v in self.vars}
        z = is_exactly_zero(self.e.xreplace(at0))
        if z is not True:
            return f"{self.name}(x*) = 0 is not shown exactly"
        if not self.smooth:
            return f"{self.name} is not smooth (Abs, sign, Piecewise, Min or Max)"
        for v in self.vars:
            g = is_exactly_zero(sp.diff(self.e, v).xreplace(at0))
            if g is not True:
                return f"d{self.name}/d{v} (x*) = 0 is not shown exactly"
        return "ok"

    def project(self, box: FBox) -> FBox:
        return tuple(box[i] for i in self.used)


def _intervals(box: FBox) -> list[Interval]:
    return [Interval.between(a, b) for a, b in box]


def _contains0(box: FBox) -> bool:
    return all(a <= 0 <= b for a, b in box)


def _mid(box: FBox) -> tuple[Fraction, ...]:
    return tuple((a + b) / 2 for a, b in box)


def _accept(hi: arb, strict: bool) -> bool:
    return bool(hi < 0) if strict else bool(hi <= 0)


def _upper(rate: _Rate, box: FBox, strict: bool, goal: arb | None = None) -> tuple[arb, list[Interval] | None]:
    """The least upper bound of ``e`` on ``box`` (projected) by the natural, mean-value and
    monotonicity forms, stopping early once it is <= 0 (< 0 if ``strict``; <= ``goal`` when a
    goal is given); and the gradient enclosure (for the split choice)."""
    def _accept(hi: arb, strict: bool) -> bool:
        if goal is not None:
            return bool(hi <= goal)
        return bool(hi < 0) if strict else bool(hi <= 0)

    X = _intervals(box)
    if rate.grad is None:
        return rate.f(X)[0].hi, None
    out = rate.grad(X)
    F, G = out[0], list(out[1:])
    best = F.hi
    if not F.finite:  # e may be undefined somewhere in the box: no derivative argument
        return best, None
    if _accept(best, strict) or any(g is ENTIRE for g in G):
        return best, G
    m = _mid(box)
    fm = rate.f([Interval.point(v) for v in m])[0]
    mv = fm
    for g, (a, b), c in zip(G, box, m):
        mv = _add(mv, _mul(g, Interval.between(a - c, b - c)))
    if mv.finite and mv.hi < best:
        best = mv.hi
    if _accept(best, strict):
        return best, G
    # monotonicity: fix each coordinate with a one-signed derivative at the face where e is largest
    fixed = list(box)
    any_fixed = False
    for i, g in enumerate(G):
        a, b = box[i]
        if a == b:
            continue
        if g.lo >= 0:
            fixed[i] = (b, b)
            any_fixed = True
        elif g.hi <= 0:
            fixed[i] = (a, a)
            any_fixed = True
    if any_fixed:
        fb = tuple(fixed)
        Xf = _intervals(fb)
        o2 = rate.grad(Xf)
        if o2[0].finite and o2[0].hi < best:
            best = o2[0].hi
        if not _accept(best, strict):
            # one more round on the face
            again = list(fb)
            more = False
            for i, g in enumerate(o2[1:]):
                a, b = fb[i]
                if a == b:
                    continue
                if g.lo >= 0:
                    again[i], more = (b, b), True
                elif g.hi <= 0:
                    again[i], more = (a, a), True
            if more:
                v = rate.f(_intervals(tuple(again)))[0]
                if v.finite and v.hi < best:
                    best = v.hi
    return best, G


def _settles(rate: _Rate, box: FBox, strict: bool) -> tuple[bool, list[Interval] | None]:
    """Whether ``e <= 0`` (strict: ``< 0`` except at x*) is shown on the projected ``box``."""
    if not rate.vars:
        v = rate.f([])[0]
        return v.finite and _accept(v.hi, strict), None
    hi, G = _upper(rate, box, strict)
    if _accept(hi, strict):
        return True, G
    if rate.hess is not None and hi.is_finite() and _contains0(box):
        Hv = rate.hess(_intervals(box))
        n = len(rate.vars)
        H = [[ENTIRE] * n for _ in range(n)]
        for (i, j), v in zip(rate.pairs, Hv):
            H[i][j] = H[j][i] = v
        ok, _ = negative_definite(H, strict=strict)
        if ok:
            return True, G
    return False, G


def _split(box: FBox, root: FBox, G: list[Interval] | None) -> tuple[int, Fraction]:
    widths = [(b - a) / (rb - ra) for (a, b), (ra, rb) in zip(box, root)]
    inner = [i for i, (a, b) in enumerate(box) if a < 0 < b]
    if inner:
        i = max(inner, key=lambda k: widths[k])
        return i, Fraction(0)
    if G is not None and all(g.finite for g in G):
        scores = []
        for g, (a, b) in zip(G, box):
            mag = -g.lo if -g.lo > g.hi else g.hi
            scores.append(_arb_fraction(mag.upper()) * (b - a))
        k = max(range(len(box)), key=lambda j: scores[j])
        if scores[k] > 0 and widths[k] > 0:
            a, b = box[k]
            return k, (a + b) / 2
    k = max(range(len(box)), key=lambda j: widths[j])
    a, b = box[k]
    return k, (a + b) / 2


def _children(box: FBox, i: int, at: Fraction) -> tuple[FBox, FBox]:
    a, b = box[i]
    left = box[:i] + ((a, at),) + box[i + 1:]
    right = box[:i] + ((at, b),) + box[i + 1:]
    return left, right


def _narrow(box: FBox, root: FBox, min_width: float) -> bool:
    return all((b - a) <= Fraction(min_width) * (rb - ra) for (a, b), (ra, rb) in zip(box, root))


def _volume(box: FBox) -> Fraction:
    v = Fraction(1)
    for a, b in box:
        v *= b - a
    return v


def _decimal_candidates(x: Sequence[Fraction]) -> list[tuple[Fraction, ...]]:
    out = []
    for d in range(0, 10):
        out.append(tuple(Fraction(round(v, d)) for v in x))
    out.append(tuple(x))
    return out


def _in_bounds(x: Sequence[Fraction], bounds: Sequence[tuple[Fraction, Fraction]]) -> bool:
    return all(a <= v <= b for v, (a, b) in zip(x, bounds))


def _witness(orig: IntervalFunction, x: Sequence[Fraction], bits: int) -> Witness:
    with ctx.workprec(bits):
        v = orig([Interval.point(q) for q in x])[0]
        mid = (v.lo + v.hi) / 2 if v.finite else arb("nan")
    lo, hi = v.bounds()
    return Witness(
        x=tuple(float(q) for q in x),
        exact=tuple(str(q) for q in x),
        value=float(mid) if v.finite else math.nan,
        enclosure=(lo, hi),
        bits=bits,
    )


def confirm_positive(
    orig: IntervalFunction, x: Sequence[Fraction], bounds: Sequence[tuple[Fraction, Fraction]], bits: int,
) -> Witness | None:
    """A state near ``x`` (decimal roundings first) inside ``bounds`` where the expression of
    ``orig`` is certainly > 0 at ``bits`` bits, or None."""
    for cand in _decimal_candidates(x):
        if not _in_bounds(cand, bounds):
            continue
        with ctx.workprec(bits):
            v = orig([Interval.point(q) for q in cand])[0]
        if v.finite and v.lo > 0:
            return _witness(orig, cand, bits)
    return None


def _full_point(shift: _Shift, rate: _Rate, hpoint: Sequence[Fraction]) -> tuple[Fraction, ...]:
    """A full state from a point of the projected, shifted coordinates (others at x* or mid)."""
    x = []
    it = iter(hpoint)
    used = set(rate.used)
    for i, (q, (a, b)) in enumerate(zip(shift.star_q, shift.bounds)):
        if i in used:
            x.append(q + next(it))
        else:
            x.append(q if a <= q <= b else (a + b) / 2)
    return tuple(x)


def _full_box(shift: _Shift, rate: _Rate, hbox: FBox, names: tuple[str, ...]) -> Box:
    lo, hi = [], []
    proj = dict(zip(rate.used, hbox))
    for i, (q, (a, b)) in enumerate(zip(shift.star_q, shift.bounds)):
        if i in proj:
            ha, hb = proj[i]
            lo.append(_fdown(q + ha))
            hi.append(_fup(q + hb))
        else:
            lo.append(_fdown(a))
            hi.append(_fup(b))
    return Box(names=names, lower=tuple(lo), upper=tuple(hi))


def _local_refutation(rate: _Rate, shift: _Shift, bits: int) -> tuple[Witness | None, str]:
    """A state with ``e > 0`` next to x* when ``e(x*) > 0`` or ``grad e(x*) != 0`` (exactly)."""
    at0 = {v: 0 for v in rate.vars}
    x0 = shift.star_q
    if is_exactly_zero(rate.e.xreplace(at0)) is False:
        w = confirm_positive(rate.orig, x0, shift.bounds, bits)
        if w is not None:
            return w, f"{rate.name}(x*) > 0"
        return None, f"{rate.name}(x*) != 0"
    if not rate.smooth:
        return None, ""
    grads = []
    for v in rate.vars:
        g = sp.diff(rate.e, v).xreplace(at0)
        z = is_exactly_zero(g)
        grads.append((z, g))
    if not any(z is False for z, _ in grads):
        return None, ""
    direction = []
    with ctx.workprec(bits):
        for z, g in grads:
            if z is True:
                direction.append(Fraction(0))
            else:
                v = IntervalFunction((), [g]).at_point(())[0]
                direction.append(Fraction(float((v.lo + v.hi) / 2)))
    for k in range(1, 16):
        t = Fraction(1, 2**k)
        hp = [t * d for d in direction]
        x = _full_point(shift, rate, hp)
        if not _in_bounds(x, shift.bounds):
            continue
        w = confirm_positive(rate.orig, x, shift.bounds, bits)
        if w is not None:
            return w, f"grad {rate.name}(x*) != 0: {rate.name} > 0 next to x* along the gradient"
    return None, f"grad {rate.name}(x*) != 0"


def _zero_off_star(rate: _Rate, shift: _Shift, bits: int) -> tuple[Witness | None, str]:
    """For the strict claim: a state x != x* of the box with ``e(x) = 0`` exactly, when ``e``
    does not depend on some state and ``e(x*) = 0`` (then ``e`` vanishes on a whole line)."""
    dropped = [i for i in range(len(shift.states)) if i not in rate.used]
    if not dropped or not shift.inside:
        return None, ""
    if is_exactly_zero(rate.e.xreplace({v: 0 for v in rate.vars})) is not True:
        return None, ""
    i = dropped[0]
    a, b = shift.bounds[i]
    q = shift.star_q[i]
    x = list(shift.star_q)
    x[i] = (q + b) / 2 if b - q >= q - a else (q + a) / 2
    w = _witness(rate.orig, x, bits)
    return w, (f"{rate.name} = 0 at x = {w.x} != x*: {rate.name} does not depend on {shift.states[i]} "
               f"and {rate.name}(x*) = 0")


def _names(states: tuple[sp.Symbol, ...]) -> tuple[str, ...]:
    return tuple(str(s) for s in states)


def _as_box(states: tuple[sp.Symbol, ...], bounds: list[tuple[Fraction, Fraction]]) -> Box:
    return Box(names=_names(states), lower=tuple(_fdown(a) for a, _ in bounds),
               upper=tuple(_fup(b) for _, b in bounds))


def prove_nonpositive(
    states: Sequence[sp.Symbol],
    expr: Any,
    box: Box | Sequence[tuple[Any, Any]],
    *,
    x_star: Sequence[Any],
    values: Mapping[sp.Symbol, Any] | None = None,
    strict: bool = False,
    options: BranchAndBound | None = None,
    name: str = "V_dot",
) -> BoundProof:
    """Prove ``expr <= 0`` on the box (``strict``: ``expr < 0`` except at ``x_star``), or refute it.

    Parameters
    ----------
    states : sequence of sympy.Symbol
        The state symbols, in the order of ``box`` and ``x_star``.
    expr : sympy.Expr
        The rate, e.g. V_dot (simplified: interval bounds of an unsimplified form such as
        ``grad V . f`` with ``M M^-1`` uncancelled are much wider).
    box : Box or sequence of (lower, upper)
    x_star : sequence of numbers
        The equilibrium (exact rationals are kept; a float is read by its decimal form).
    values : mapping sympy.Symbol -> number, optional
        Values of the gains in ``expr``: the proof is for these values.
    strict : bool
        Prove ``expr < 0`` at every state of the box other than ``x_star``.
    options : BranchAndBound, optional
    name : str
        The expression's name in the texts.

    Returns
    -------
    BoundProof

    Raises
    ------
    ParameterError
        If a symbol other than the states is left in ``expr``, a function is not supported,
        or the box bounds are bad.
    ShapeError
        If ``box`` or ``x_star`` does not have one entry per state.
    """
    opts = options if options is not None else BranchAndBound()
    st = _check_states(states)
    t0 = time.perf_counter()
    with ctx.workprec(opts.precision):
        bounds = _bounds_of(box, len(st))
        shift = _Shift(st, x_star, bounds)
        e = numeric(expr, values)
        rate = _Rate(e, shift, name)
        return _prove(rate, shift, st, bounds, strict, opts, t0)


def _prove(rate: _Rate, shift: _Shift, st, bounds, strict: bool, opts: BranchAndBound, t0: float) -> BoundProof:
    name = rate.name
    claim = f"{name} < 0 except at x*" if strict else f"{name} <= 0"
    the_box = _as_box(st, bounds)
    var_names = tuple(str(st[i]) for i in rate.used)
    second = (
        f"{name}(x*) = 0 and grad {name}(x*) = 0 exactly: the interval Hessian is used on sub-boxes containing x*"
        if rate.second_order else (f"not used: {rate.local}" if rate.local != "ok" else "not needed")
    )
    dropped = [str(s) for i, s in enumerate(st) if i not in rate.used]
    proj = (f"; {', '.join(dropped)} do not appear in {name}: bounded on the projection onto "
            f"({', '.join(var_names)})" if dropped and var_names else "")

    def result(status, boxes, depth, unproven, frac, cx, reason):
        return BoundProof(
            status=status, claim=claim, strict=strict, box=the_box, variables=var_names, boxes=boxes, depth=depth,
            seconds=time.perf_counter() - t0, unproven=tuple(unproven), unproven_fraction=float(frac),
            counterexample=cx, second_order=second, reason=reason,
        )

    if shift.inside:
        w, why = _local_refutation(rate, shift, opts.check_precision)
        if w is not None:
            return result(Status.REFUTED, 0, 0, [], 0, w, f"{claim} fails next to x*: {why}")
        if strict:
            w, why = _zero_off_star(rate, shift, opts.check_precision)
            if w is not None:
                return result(Status.REFUTED, 0, 0, [], 0, w, f"{claim} fails: {why}")
    if not rate.vars:
        v = rate.f([])[0]
        if v.finite and _accept(v.hi, strict):
            return result(Status.PROVEN, 1, 0, [], 0, None, f"{name} is the constant {v.bounds()[1]:.6g}")
        if v.finite and v.lo > 0:
            x = _full_point(shift, rate, ())
            return result(Status.REFUTED, 1, 0, [], 0, _witness(rate.orig, x, opts.check_precision),
                          f"{name} is a positive constant")
        return result(Status.UNKNOWN, 1, 0, [the_box], 1, None, f"{name} is a constant whose sign is not shown")
    root = rate.project(shift.hbounds)
    vol = _volume(root)
    counter = itertools.count()
    heap: list[tuple[float, int, int, FBox]] = [(0.0, next(counter), 0, root)]
    left: list[FBox] = []
    boxes = depth = 0
    deadline = None if opts.max_seconds is None else t0 + opts.max_seconds
    while heap:
        if boxes >= opts.max_boxes or (deadline is not None and time.perf_counter() > deadline):
            break
        _, _, d, b = heapq.heappop(heap)
        boxes += 1
        depth = max(depth, d)
        ok, G = _settles(rate, b, strict)
        if ok:
            continue
        m = _mid(b)
        fm = rate.f([Interval.point(v) for v in m])[0]
        if fm.finite and fm.lo > 0:
            w = confirm_positive(rate.orig, _full_point(shift, rate, m), shift.bounds, opts.check_precision)
            if w is not None:
                return result(Status.REFUTED, boxes, depth, [], 0, w,
                              f"{name} > 0 at x = {w.x} (enclosure {w.enclosure} at {w.bits} bits)")
        if _narrow(b, root, opts.min_width):
            left.append(b)
            continue
        i, at = _split(b, root, G)
        for child in _children(b, i, at):
            X = _intervals(child)
            hi = rate.f(X)[0].hi
            key = -_float_up(hi) if hi.is_finite() else -math.inf
            heapq.heappush(heap, (key, next(counter), d + 1, child))
    rest = left + [b for _, _, _, b in heap]
    if not rest:
        return result(Status.PROVEN, boxes, depth, [], 0, None,
                      f"{claim} on every sub-box ({boxes} examined, depth {depth}){proj}")
    frac = sum((_volume(b) for b in rest), Fraction(0)) / vol
    unproven = [_full_box(shift, rate, b, the_box.names) for b in rest]
    why = "the budget ran out" if heap else "sub-boxes reached the minimum width"
    return result(Status.UNKNOWN, boxes, depth, unproven, frac, None,
                  f"{why} with {len(rest)} sub-boxes unsettled ({100 * float(frac):.3g} % of the box){proj}")


# --------------------------------------------------------------------------------------------
# Region estimate
# --------------------------------------------------------------------------------------------


def _lower(neg: _Rate, box: FBox, goal: Fraction | None) -> tuple[Fraction | None, list[Interval] | None]:
    """A lower bound of ``V = -neg`` on the full-coordinate ``box`` (None if not finite), stopping
    early once it is >= ``goal``; and the gradient enclosure of ``-V``."""
    pb = neg.project(box)
    if not neg.vars:
        v = neg.f([])[0]
        return (None if not v.finite else -_arb_fraction(v.hi)), None
    g = None if goal is None else -arb(fmpq(goal.numerator, goal.denominator)).upper()
    hi, G = _upper(neg, pb, False, goal=g if g is not None else arb.neg_inf())
    return (None if not hi.is_finite() else -_arb_fraction(hi)), G


def _point_upper(Vf: IntervalFunction, x: Sequence[Fraction]) -> Fraction | None:
    v = Vf([Interval.point(q) for q in x])[0]
    return _arb_fraction(v.hi) if v.finite else None


def _face_samples(Vf: IntervalFunction, face: FBox, n: int, seed: int) -> Fraction | None:
    """The least rigorous upper bound of V at ``n`` scrambled Sobol points of ``face``."""
    from scipy.stats import qmc

    free = [i for i, (a, b) in enumerate(face) if a < b]
    best = _point_upper(Vf, _mid(face))
    if not free:
        return best
    u = qmc.Sobol(d=len(free), scramble=True, seed=seed).random_base2(max(1, math.ceil(math.log2(n))))
    for row in u:
        x = [a for a, _ in face]
        for k, i in enumerate(free):
            a, b = face[i]
            x[i] = a + (b - a) * Fraction(float(row[k]))
        v = _point_upper(Vf, x)
        if v is not None and (best is None or v < best):
            best = v
    return best


def _face_lower_bound(Vf: IntervalFunction, neg: _Rate, face: FBox, root: FBox, cap: Fraction | None,
                      rel_tol: float, max_boxes: int) -> tuple[Fraction, Fraction | None, int]:
    """A rigorous lower bound of V on ``face`` (to ``rel_tol``, or >= ``cap``), a rigorous upper
    bound of its minimum (V at a point), and the boxes used.  Best first on the lower bound."""
    counter = itertools.count()
    low = Fraction(-10**30)
    first, G0 = _lower(neg, face, cap)
    heap = [(first if first is not None else low, next(counter), face, G0)]
    ub: Fraction | None = None
    n = 0
    while heap and n < max_boxes:
        lo, _, b, G = heap[0]
        if cap is not None and lo >= cap:
            break
        if ub is not None and ub - lo <= Fraction(rel_tol) * abs(ub):
            break
        heapq.heappop(heap)
        n += 1
        u = _point_upper(Vf, _mid(b))
        if u is not None and (ub is None or u < ub):
            ub = u
        free = [i for i, (a, c) in enumerate(b) if a < c]
        if not free or _narrow(b, root, 2.0**-40):
            heapq.heappush(heap, (lo, next(counter), b, G))
            break
        i, at = _split_free(b, root, G, neg)
        goal = cap if ub is None or (cap is not None and cap < ub) else ub
        for child in _children(b, i, at):
            cl, Gc = _lower(neg, child, goal)
            heapq.heappush(heap, (cl if cl is not None else low, next(counter), child, Gc))
    lb = heap[0][0] if heap else (ub if ub is not None else Fraction(0))
    return lb, ub, n


def _split_free(b: FBox, root: FBox, G: list[Interval] | None, rate: _Rate) -> tuple[int, Fraction]:
    """A split of the full-coordinate box ``b``: at 0, else by the smear of the (projected) gradient,
    else the widest coordinate."""
    widths = [(c - a) / (rc - ra) for (a, c), (ra, rc) in zip(b, root)]
    inner = [i for i, (a, c) in enumerate(b) if a < 0 < c]
    if inner:
        return max(inner, key=lambda k: widths[k]), Fraction(0)
    if G is not None and all(g.finite for g in G):
        scores = [Fraction(0)] * len(b)
        for g, i in zip(G, rate.used):
            a, c = b[i]
            mag = -g.lo if -g.lo > g.hi else g.hi
            scores[i] = _arb_fraction(mag.upper()) * (c - a) / (root[i][1] - root[i][0])
        k = max(range(len(b)), key=lambda j: scores[j])
        if scores[k] > 0:
            a, c = b[k]
            return k, (a + c) / 2
    k = max(range(len(b)), key=lambda j: widths[j])
    a, c = b[k]
    return k, (a + c) / 2


def certify_level_set(
    states: Sequence[sp.Symbol],
    V: Any,
    V_dot: Any,
    box: Box | Sequence[tuple[Any, Any]],
    *,
    x_star: Sequence[Any],
    values: Mapping[sp.Symbol, Any] | None = None,
    strict: bool = False,
    rel_tol: float = 1e-3,
    options: BranchAndBound | None = None,
) -> LevelSet:
    """The largest certified ``c`` with ``V > c`` on the box's faces and V_dot <= 0 on ``{V <= c}``.

    Parameters
    ----------
    states : sequence of sympy.Symbol
    V, V_dot : sympy.Expr
        The Lyapunov function and its (simplified) rate along the closed loop.
    box : Box or sequence of (lower, upper)
        Must contain ``x_star`` in its interior.
    x_star : sequence of numbers
    values : mapping sympy.Symbol -> number, optional
        Values of the gains.
    strict : bool
        Prove V_dot < 0 on ``{V <= c}`` except at x* (Lyapunov's theorem needs no invariance
        step then); the default proves V_dot <= 0, which LaSalle's invariance principle
        completes when the largest invariant set in ``{V_dot = 0}`` is ``{x*}``.
    rel_tol : float
        Relative tolerance on ``c``, in (0, 1).
    options : BranchAndBound, optional
        ``max_boxes`` bounds the main search and each face's search.

    Returns
    -------
    LevelSet

    Raises
    ------
    ParameterError, ShapeError
        As :func:`prove_nonpositive`, or if ``rel_tol`` is not in (0, 1).
    """
    opts = options if options is not None else BranchAndBound()
    if not (isinstance(rel_tol, (int, float)) and 0 < rel_tol < 1):
        raise ParameterError(f"rel_tol must lie in (0, 1); got {rel_tol!r}")
    st = _check_states(states)
    t0 = time.perf_counter()
    with ctx.workprec(opts.precision):
        bounds = _bounds_of(box, len(st))
        shift = _Shift(st, x_star, bounds)
        return _level_set(st, numeric(V, values), numeric(V_dot, values), bounds, shift, strict, rel_tol, opts, t0)


def _level_set(st, Vn, Dn, bounds, shift: _Shift, strict, rel_tol, opts: BranchAndBound, t0) -> LevelSet:
    the_box = _as_box(st, bounds)

    def result(status, c, c_upper, limited_by, boxes, depth, witness, reason):
        return LevelSet(status=status, c=c, c_upper=c_upper, limited_by=limited_by, strict=strict, box=the_box,
                        boxes=boxes, depth=depth, seconds=time.perf_counter() - t0, witness=witness, reason=reason)

    if not shift.interior:
        return result(Status.UNKNOWN, 0.0, None, "equilibrium", 0, 0, None, "x* is not in the interior of the box")
    Vs = sp.sympify(shift.shifted(Vn))
    if is_exactly_zero(Vs.xreplace({h: 0 for h in shift.h})) is not True:
        return result(Status.UNKNOWN, 0.0, None, "equilibrium", 0, 0, None, "V(x*) = 0 is not shown exactly")
    Vf = IntervalFunction(shift.h, [Vs])
    rate = _Rate(Dn, shift, "V_dot")
    w, why = _local_refutation(rate, shift, opts.check_precision)
    if w is not None:
        return result(Status.REFUTED, 0.0, 0.0, "equilibrium", 0, 0, w,
                      f"V_dot > 0 arbitrarily close to x* ({why}): no level set of V is certified")
    if strict:
        w, why = _zero_off_star(rate, shift, opts.check_precision)
        if w is not None:
            return result(Status.REFUTED, 0.0, 0.0, "equilibrium", 0, 0, w,
                          f"the strict claim fails arbitrarily close to x*: {why} (use V_dot <= 0 and LaSalle's step)")
    # 1. the faces: sampled upper bounds first (a cap), then a rigorous lower bound of each
    hb = shift.hbounds
    n = len(st)
    neg = _Rate(-Vs, _Shift(shift.h, (0,) * n, list(hb)), "-V", use_second_order=False)
    faces = []
    for i in range(n):
        for side in (0, 1):
            v = hb[i][side]
            faces.append(hb[:i] + ((v, v),) + hb[i + 1:])
    c_upper: Fraction | None = None
    for k, face in enumerate(faces):
        u = _face_samples(Vf, face, 32, k)
        if u is not None and (c_upper is None or u < c_upper):
            c_upper = u
    cap = c_upper
    c_face: Fraction | None = None
    face_boxes = 0
    for face in faces:
        lb, ub, used = _face_lower_bound(Vf, neg, face, hb, cap, rel_tol, opts.max_boxes)
        face_boxes += used
        if ub is not None and (c_upper is None or ub < c_upper):
            c_upper = cap = ub
        c_face = lb if c_face is None or lb < c_face else c_face
    if c_face is None:  # pragma: no cover - a box has faces
        c_face = Fraction(0)
    bound = c_face if c_upper is None else min(c_face, c_upper)
    limited_by = "box"
    witness: Witness | None = None
    # 2. the main search, least V first
    counter = itertools.count()
    root = hb
    heap: list[tuple[Fraction, int, int, FBox]] = []

    def push(b: FBox, d: int) -> None:
        lo, _ = _lower(neg, b, bound)
        lo = lo if lo is not None else Fraction(-10**30)
        if lo < bound:
            heapq.heappush(heap, (lo, next(counter), d, b))

    push(root, 0)
    boxes = depth = 0
    deadline = None if opts.max_seconds is None else t0 + opts.max_seconds
    stopped = False
    while heap:
        lo, _, d, b = heap[0]
        if lo >= bound - Fraction(rel_tol) * abs(bound):
            break
        if boxes >= opts.max_boxes or (deadline is not None and time.perf_counter() > deadline):
            stopped = True
            break
        heapq.heappop(heap)
        if lo >= bound:
            continue
        boxes += 1
        depth = max(depth, d)
        pb = rate.project(b)
        ok, G = _settles(rate, pb, strict)
        if ok:
            continue
        m = _mid(b)
        dm = rate.f([Interval.point(m[i]) for i in rate.used])[0] if rate.vars else rate.f([])[0]
        if dm.finite and dm.lo > 0:
            x = tuple(q + h for q, h in zip(shift.star_q, m))
            wit = confirm_positive(rate.orig, x, bounds, opts.check_precision)
            if wit is not None:
                xq = tuple(Fraction(s) for s in wit.exact)
                hq = tuple(q - s for q, s in zip(xq, shift.star_q))
                vm = Vf([Interval.point(v) for v in hq])[0]
                if vm.finite:
                    vlo, vhi = _arb_fraction(vm.lo), _arb_fraction(vm.hi)
                    if vlo < bound:
                        bound, limited_by, witness = vlo, "violation", wit
                    if c_upper is None or vhi < c_upper:
                        c_upper = vhi
        if _narrow(b, root, opts.min_width):
            if lo < bound:
                bound, limited_by = lo, "unsettled"
            continue
        i, at = _split_free(b, root, G, rate)
        for child in _children(b, i, at):
            push(child, d + 1)
    c_cert = bound
    if heap and heap[0][0] < c_cert:
        c_cert = heap[0][0]
        if stopped:
            limited_by = "unsettled"
    boxes += face_boxes
    if not c_cert > 0:
        why = {
            "violation": "V_dot > 0 at states of ever smaller V",
            "unsettled": "sub-boxes at small V stay unsettled" + (
                " (the strict claim fails where V_dot = 0 away from x*: use LaSalle's step)" if strict else ""),
            "box": "V reaches the box's faces at V = 0",
        }.get(limited_by, "")
        return result(Status.UNKNOWN, 0.0, None if c_upper is None else _fup(c_upper), limited_by, boxes, depth,
                      witness, f"no level set is certified: {why}")
    c = _fdown(c_cert)
    if Fraction(c) >= c_cert:
        c = math.nextafter(c, -math.inf)
    cond = "V_dot < 0 except at x*" if strict else "V_dot <= 0"
    limit = {"box": "the box's faces", "violation": "a state with V_dot > 0", "unsettled": "unsettled sub-boxes"}[
        limited_by]
    return result(
        Status.PROVEN, c, None if c_upper is None else _fup(c_upper), limited_by, boxes, depth, witness,
        f"V > {c:.6g} on the box's faces and {cond} on {{V <= {c:.6g}}} in the box; c is limited by {limit}",
    )
