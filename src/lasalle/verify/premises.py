r"""The premises of a Lyapunov / LaSalle stability argument, each proven, refuted or unknown, and
the conclusion they support.

Inputs are SymPy objects only: the state symbols, the closed loop ``x_dot = f(x)``, ``V``, its
rate ``V_dot = grad V . f`` (simplified), the equilibrium ``x*`` and the gains (positive symbols,
with their values for the numeric steps).  Symbolic steps keep the gains as symbols (a proof
then holds for every positive value); rigorous numeric steps substitute their values.

Premises
--------
:func:`positive_definite` -- ``V(x*) = 0`` and ``V(x) > 0`` for ``x != x*``.

* *global, symbolic*: in ``h = x - x*`` the expanded ``V`` is split into (i) the terms of degree
  two in ``h``, ``h^T P(h) h`` with a coefficient matrix that may depend on the state, shown
  positive definite at every state by its leading principal minors (each shown ``> 0`` by the
  sign rules of :mod:`lasalle.verify.rules`, e.g. ``p1 p2 - p2^2 - p3^2 cos^2 q2 > 0`` by the
  bounded-sum rule); (ii) even powers ``c h_i^(2k)``, ``c > 0``; (iii) increasing functions of a
  positive definite argument, ``c log(1 + s)``, ``c s^r``, ``c tanh(s)``, ``c atan(s)``,
  ``c asinh(s)`` with ``s`` positive definite in its variables (recursively); (iv) other terms
  shown ``>= 0`` by the sign rules and 0 at ``x*``.  When (i)-(iii) involve every state,
  ``V = 0`` forces every ``h_i = 0``: ``V`` is positive definite.
* *local*: ``grad V(x*) = 0`` exactly and the Hessian at ``x*`` positive definite (leading minors
  enclosed at 200 bits): ``x*`` is a strict local minimum, ``V > 0`` on a neighbourhood.
* *box*: :func:`lasalle.verify.interval.prove_nonpositive` of ``-V`` with the strict claim.
* *refutation*: a state ``x != x*`` with ``V(x) < 0`` (enclosure at 200 bits) or ``V(x) = 0``
  exactly (SymPy, at exact rational coordinates): a state ``V`` does not depend on; sampling
  (scrambled Sobol) and L-BFGS-B on ``V(x) / |x - x*|^2``; the eigenvector of a negative Hessian
  eigenvalue at ``x*``.

:func:`radially_unbounded` -- ``V(x) -> oo`` as ``|x| -> oo``: proven by the same split when
every piece grows without bound in its variables (``P(h) >= lambda I`` uniformly: bounded
entries and leading minors bounded away from 0 by the bounded-sum rule; even powers;
``log(1 + s)``, ``s^r``, ``asinh(s)`` of such an ``s``: ``k1 ln(1 + rho^T rho)`` grows only
logarithmically and is radially unbounded); else, at the gains' values, when a quadratic part
dominates: ``V = h^T P(x) h + b(x)^T h + c(x)`` with every coefficient constant or bounded on
``R^n`` (each outermost ``sin, cos, tanh, sech, atan`` of a state replaced by its range, and the
rest enclosed in interval arithmetic) and every symmetric matrix of ``P``'s interval enclosure
positive definite (block by block, scaled to a unit diagonal, by Gershgorin's discs or the
midpoint-radius test): ``V >= lambda |h|^2 - B |h| - C`` (the flexible joint's ``k (q1 - q2)^2/2
+ kp (q2 - q2_d)^2/2 + MgL (1 - cos q1) - MgL sin(q1_d) (q2 - q2_d)``); or when ``V`` is strongly
convex: ``V(x*) = 0``, ``grad V(x*) = 0`` exactly and the Hessian's enclosure over ``R^n``
positive definite in the same way, so ``V >= lambda |h|^2 / 2`` (Taylor).  Refuted when ``V``
stays bounded along a ray ``x* + t d`` (SymPy's ``limit`` as ``t -> oo`` is finite or a bounded
``AccumBounds``, for ``d`` among the axes and the pairwise diagonals): ``tanh(x)^2 + y^2`` along
``x``.

:func:`invariance` -- LaSalle's step: the only solution that stays in
``E = {V_dot = 0}`` is ``x*``.  ``V_dot`` is split by :func:`lasalle.verify.rules.decompose`
into terms each ``<= 0`` over a positive denominator, so ``V_dot = 0`` iff every term is 0; a
term's zero set is read from its factors (``x tanh(c x) = 0`` iff ``x = 0``; an even power; a
constant or sign-definite factor never vanishes; a quadratic form ``-(v^T P v)`` with ``P``
positive definite vanishes iff ``v = 0``, with ``P`` constant and semidefinite iff ``P v = 0``).
On a solution that stays in ``E`` every defining expression ``g`` stays 0, so does
``d/dt g = grad g . f``, and so on.  Each equation (numerator after ``cancel``, factors shown
non-zero removed) is solved for a state it contains linearly with a coefficient shown non-zero,
or split into the alternatives of its factors, or -- an equation ``g(u) = 0`` left in one
unknown state ``u`` (the gains at their values) with ``g(u*) = 0`` exactly -- settled as
``u = u*`` when ``g`` is strictly monotone: ``g'`` enclosed over all of R (``sin, cos, tanh`` by
their ranges) away from 0, or of one sign by the sign rules (global); with ``scope=BOX``, also
when bisection of the box's side in ``u`` leaves pieces on which ``g`` excludes 0, or which
contain ``u*`` and on which ``g'`` excludes 0 (the result's ``scope`` is then ``box``).  The
flexible joint's ``MgL (sin q1_d - sin(q1_d + a h2)) - kp h2 = 0`` has ``g' <= MgL a - kp < 0``.
``proven`` when every alternative forces every state to its value at ``x*`` (or contradicts
itself); ``refuted`` when an alternative forces a point other than ``x*`` at which ``f = 0``
exactly, or when a numerical search finds an
equilibrium ``x_e != x*`` that is certified (exact rational zero of ``f``, or Krawczyk's interval
Newton test, which proves a unique zero of ``f`` in a small box excluding ``x*``): an equilibrium
is an invariant set, and ``V_dot = grad V . f = 0`` there, so it lies in ``E``.  Never proven
without the symbolic chain.

:func:`conclude` -- the conclusion, a pure function of the premises (see its docstring).
"""

from __future__ import annotations

import enum
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp
from flint import ctx

from ..errors import ParameterError, ShapeError
from .certificate import Box, numpy_function
from .interval import (
    BoundProof,
    BranchAndBound,
    Interval,
    IntervalFunction,
    Status,
    Witness,
    _add,
    _bounds_of,
    _fraction,
    _mul,
    _neg,
    confirm_positive,
    exact,
    is_exactly_zero,
    negative_definite,
    numeric,
    prove_nonpositive,
)
from .rules import NEG, NONNEG, POS, _bounds, decompose, sign


class Scope(enum.StrEnum):
    """Where a premise was shown."""

    #: At every state.
    GLOBAL = "global"
    #: At every state of the stated box.
    BOX = "box"
    #: On some neighbourhood of x* (of unstated size).
    LOCAL = "local"


def _check(states: Sequence[sp.Symbol], x_star: Sequence[Any]) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Rational, ...]]:
    st = tuple(states)
    if not st or not all(isinstance(s, sp.Symbol) for s in st):
        raise ParameterError(f"states must be a non-empty sequence of sympy Symbols; got {states!r}")
    if len(x_star) != len(st):
        raise ShapeError(f"x_star needs one value per state ({len(st)}); got {len(x_star)}")
    return st, tuple(exact(v) for v in x_star)


class _Coords:
    """``h = x - x*``: ``x_i -> x*_i + h_i`` where ``x*_i != 0`` (exact), and back for texts."""

    def __init__(self, states: tuple[sp.Symbol, ...], star: tuple[sp.Rational, ...]):
        self.states = states
        self.star = star
        self.h = tuple(s if v == 0 else sp.Dummy(f"{s.name}_h", real=True) for s, v in zip(states, star))
        self.fwd = {s: v + h for s, v, h in zip(states, star, self.h) if v != 0}
        self.back = {h: s - v for s, v, h in zip(states, star, self.h) if v != 0}
        self.at_star = {s: v for s, v in zip(states, star)}

    def shifted(self, e: sp.Expr) -> sp.Expr:
        return sp.sympify(e).xreplace(self.fwd) if self.fwd else sp.sympify(e)

    def text(self, e: Any) -> str:
        return str(sp.sympify(e).xreplace(self.back)) if self.back else str(e)


def _sign_pos(e: sp.Expr, num: Mapping[sp.Symbol, Any]) -> tuple[bool, str, bool]:
    """Whether ``e > 0`` at every state is shown: (shown, why, for every positive gain)."""
    for form in (e, sp.expand(e), sp.factor(e)):
        why: list[str] = []
        if sign(form, why) == POS:
            return True, "; ".join(dict.fromkeys(why)), True
    if num:
        en = sp.expand(e.xreplace(num))
        for form in (en, sp.factor(en)):
            why = []
            if sign(form, why) == POS:
                return True, "; ".join(dict.fromkeys(why)) + " (at the gains' values)", False
    return False, "", False


def _nonzero(e: sp.Expr) -> bool:
    """``e`` never vanishes at a real state (sign rules: > 0 or < 0)."""
    for form in (e, sp.factor(e)):
        s = sign(form, [])
        if s in (POS, NEG):
            return True
    return False


# --------------------------------------------------------------------------------------------
# Positive definiteness and radial unboundedness: the split of V
# --------------------------------------------------------------------------------------------


@dataclass
class _Split:
    ok: bool  #: every term is accounted for (V >= 0 and each piece as stated)
    covered: set[int] = field(default_factory=set)  #: coordinates forced to 0 by V = 0
    radial: bool = True  #: every piece grows without bound in its coordinates
    texts: list[str] = field(default_factory=list)
    radial_texts: list[str] = field(default_factory=list)
    gains_only: bool = False  #: some minor was shown only at the gains' values


def _poly_split(t: sp.Expr, hv: Sequence[sp.Symbol]) -> tuple[list[int], sp.Expr]:
    """The coordinates of the polynomial factors of ``t`` (with multiplicity) and the rest."""
    idx: list[int] = []
    other = []
    for f in sp.Mul.make_args(t):
        b, p = f.as_base_exp()
        if b in hv and p.is_Integer and p > 0:
            idx += [hv.index(b)] * int(p)
        else:
            other.append(f)
    return sorted(idx), sp.Mul(*other)


_BOUNDED_OF = {sp.tanh: "tanh", sp.atan: "atan"}
#: Functions whose derivative is not continuous somewhere (no Taylor argument through them).
_NONSMOOTH_FUNCTIONS = (sp.Abs, sp.sign, sp.Piecewise, sp.Min, sp.Max, sp.Heaviside, sp.floor, sp.ceiling)
_UNBOUNDED_OF = {sp.asinh: "asinh"}


def _split_V(E: sp.Expr, hv: tuple[sp.Symbol, ...], num: Mapping[sp.Symbol, Any], show=str, depth: int = 0) -> _Split:
    terms = sp.Add.make_args(sp.expand(E))
    quad: dict[tuple[int, int], sp.Expr] = {}
    out = _Split(ok=True)
    hset = set(hv)
    zero = {v: 0 for v in hv}
    for t in terms:
        idx, other = _poly_split(t, hv)
        if len(idx) >= 2:
            if (len(idx) > 2 and len(set(idx)) == 1 and len(idx) % 2 == 0 and not (other.free_symbols & hset)
                    and sign(other, []) == POS):
                i = idx[0]
                out.covered.add(i)
                out.texts.append(f"{show(t)} > 0 for {show(hv[i])} != 0 (a positive constant times an even power)")
                out.radial_texts.append(f"{show(t)} grows without bound in {show(hv[i])}")
                continue
            i, j = idx[0], idx[1]
            coeff = other * sp.Mul(*[hv[k] for k in idx[2:]])
            quad[(i, j)] = quad.get((i, j), sp.Integer(0)) + coeff
            continue
        if not idx and depth < 3:
            piece = _monotone_piece(t, hv, num, show, depth)
            if piece is not None:
                vs, radial, text, rtext = piece
                out.covered |= vs
                out.radial &= radial
                out.texts.append(text)
                out.radial_texts.append(rtext)
                continue
        why: list[str] = []
        s = sign(t, why)
        if s is not None and s <= NONNEG and sp.simplify(t.xreplace(zero)) == 0:
            out.texts.append(f"{show(t)} >= 0 ({'; '.join(dict.fromkeys(why))}) and vanishes at x*")
            continue
        out.ok = False
        out.texts.append(f"the term {show(t)} is not shown >= 0")
        return out
    if quad:
        used, P = _gram(quad)
        n = len(used)
        v = "(" + ", ".join(show(hv[k]) for k in used) + ")"
        reasons = []
        minors = []
        for k in range(1, n + 1):
            m = sp.expand(P[:k, :k].det())
            minors.append(m)
            ok, why, every = _sign_pos(m, num)
            if not ok:
                out.ok = False
                out.texts.append(f"the degree-two terms are v^T P v with v = {v}, P = {show(P)}; "
                                 f"its leading minor {show(m)} is not shown > 0")
                return out
            out.gains_only |= not every
            reasons.append(why)
        out.covered |= set(used)
        out.texts.append(
            f"the degree-two terms are v^T P(x) v with v = {v}, P = {show(P)}, positive definite at every "
            f"state: its leading principal minors {[show(m) for m in minors]} are > 0 "
            f"({'; '.join(dict.fromkeys(reasons))})"
        )
        # uniformly: bounded entries and minors bounded away from 0 (at the gains' values)
        Pn = P.xreplace(num) if num else P
        bounded = all(_bounds(sp.expand(Pn[a, b])) is not None for a in range(n) for b in range(n))
        lows = [_bounds(sp.expand(Pn[:k, :k].det())) for k in range(1, n + 1)]
        if bounded and all(lo is not None and lo[0] > 0 for lo in lows):
            out.radial_texts.append(
                f"P(x) >= lambda I uniformly (bounded entries; leading minors >= {[lo[0] for lo in lows]}), "
                f"so v^T P v >= lambda |v|^2"
            )
        else:
            out.radial = False
            out.radial_texts.append("P(x) is not shown bounded below by lambda I uniformly")
    return out


def _monotone_piece(t: sp.Expr, hv: tuple[sp.Symbol, ...], num: Mapping[sp.Symbol, Any], show, depth: int):
    """``c g(s)`` with ``c > 0`` state-free and ``g`` increasing, ``g(0) = 0``, ``s`` positive definite."""
    hset = set(hv)
    c, g = sp.Integer(1), None
    for f in sp.Mul.make_args(t):
        if f.free_symbols & hset:
            if g is not None:
                return None
            g = f
        else:
            c = c * f
    if g is None or sign(c, []) != POS:
        return None
    from sympy.codegen.cfunctions import log1p as _log1p

    if isinstance(g, sp.log) and len(g.args) == 1:
        s, name, unbounded = sp.expand(g.args[0] - 1), f"log({show(g.args[0])})", True
    elif isinstance(g, _log1p):
        s, name, unbounded = g.args[0], f"log1p({show(g.args[0])})", True
    elif type(g) in _BOUNDED_OF:
        s, name, unbounded = g.args[0], show(g), False
    elif type(g) in _UNBOUNDED_OF:
        s, name, unbounded = g.args[0], show(g), True
    elif g.is_Pow and g.exp.is_Rational and g.exp > 0 and not g.exp.is_Integer:
        s, name, unbounded = g.base, show(g), True
    else:
        return None
    vs = {hv.index(v) for v in s.free_symbols & hset}
    sub = _split_V(s, hv, num, show, depth + 1)
    if not (sub.ok and sub.covered == vs):
        return None
    names = ", ".join(show(hv[i]) for i in sorted(vs))
    text = (f"{show(t)} > 0 unless ({names}) = 0: {name} is an increasing function of s = {show(s)}, 0 at s = 0, "
            f"and s is "
            f"positive definite in ({names}) [{'; '.join(sub.texts)}]")
    radial = unbounded and sub.radial
    rtext = (f"{name} grows without bound with s, which grows without bound in ({names})" if radial
             else f"{name} is bounded or s is not shown to grow without bound")
    return vs, radial, text, rtext


#: Functions bounded on the whole line, by the enclosure of their range used in :func:`_everywhere`
#: (``atan`` as ``pi/2`` times ``[-1, 1]``, exactly).
_RANGE_OF: dict[type, tuple[int, int, sp.Expr]] = {
    sp.sin: (-1, 1, sp.Integer(1)), sp.cos: (-1, 1, sp.Integer(1)), sp.tanh: (-1, 1, sp.Integer(1)),
    sp.sech: (0, 1, sp.Integer(1)), sp.atan: (-1, 1, sp.pi / 2),
}


def _everywhere(e: sp.Expr, variables: Sequence[sp.Symbol], bits: int = 106) -> Interval | None:
    """An enclosure of ``e(x)`` over every real ``x`` (the ``variables``), or None.

    Each outermost ``sin, cos, tanh, sech, atan`` of an argument with a variable is replaced by
    a new variable ranging over the function's range (``[-1, 1]``; ``[0, 1]``; ``pi/2 [-1, 1]``),
    every occurrence independently (in ``e``, else in ``trigsimp(e)``, an equal expression): for each ``x`` the value ``e(x)`` is the replaced
    expression at one point of the box of ranges, so the interval enclosure over that box
    (:class:`~lasalle.verify.interval.IntervalFunction`) contains it.  None when a variable is
    left outside such a function (``x sin x``, ``x^2``), another symbol is left, or the
    enclosure is not finite (``1/cos x``).
    """
    vs = set(variables)
    ranges: list[tuple[sp.Symbol, int, int]] = []

    def walk(t: sp.Expr) -> sp.Expr:
        if not (t.free_symbols & vs):
            return t
        spec = _RANGE_OF.get(type(t))
        if spec is not None and len(t.args) == 1:
            d = sp.Dummy("r", real=True)
            ranges.append((d, spec[0], spec[1]))
            return spec[2] * d
        if not t.args:
            return t
        return t.func(*[walk(a) for a in t.args])

    e = sp.sympify(e)
    r = walk(e)
    if r.free_symbols - {d for d, _, _ in ranges} and sp.count_ops(e) <= _MAX_OPS:
        ranges.clear()
        r = walk(sp.trigsimp(e))  # sinh(x)**2/cosh(x)**2 -> tanh(x)**2
    if r.free_symbols - {d for d, _, _ in ranges}:
        return None
    try:
        fn = IntervalFunction([d for d, _, _ in ranges], [r])
    except ParameterError:
        return None
    with ctx.workprec(bits):
        v = fn([Interval.between(lo, hi) for _, lo, hi in ranges])[0]
    return v if v.finite else None


def _fmt(v: Interval) -> str:
    lo, hi = v.bounds()
    return f"{lo:.6g}" if f"{lo:.6g}" == f"{hi:.6g}" else f"[{lo:.6g}, {hi:.6g}]"


def _in(v: Interval) -> str:
    """``"= 3"`` or ``"in [1, 2]"``."""
    t = _fmt(v)
    return ("in " if t.startswith("[") else "= ") + t


def _positive_definite_matrices(M: list[list[Interval]]) -> tuple[bool, str]:
    """Whether every symmetric matrix of the interval matrix ``M`` is positive definite.

    Rows and columns are grouped into the blocks that ``M``'s exactly-zero entries separate (a
    block-diagonal matrix is positive definite iff its blocks are); each block is scaled as
    ``D A D`` with ``D`` diagonal, rational and ``~ 1/sqrt(mid(A_ii))`` (a congruence: it keeps
    definiteness, and makes a badly scaled block well scaled), and ``-D A D`` is shown negative
    definite by :func:`~lasalle.verify.interval.negative_definite` (Gershgorin's discs, or the
    midpoint-radius test with Weyl's inequality)."""
    n = len(M)
    if any(not M[i][j].finite for i in range(n) for j in range(n)):
        return False, "an entry is not bounded"

    def zero(a: Interval) -> bool:
        return a.lo == 0 and a.hi == 0

    block = list(range(n))
    for i in range(n):
        for j in range(n):
            if not zero(M[i][j]) and block[i] != block[j]:
                old, new = block[j], block[i]
                block = [new if b == old else b for b in block]
    hows = []
    for b in dict.fromkeys(block):
        idx = [i for i in range(n) if block[i] == b]
        d = []
        for i in idx:
            lo, hi = M[i][i].bounds()
            if not lo > 0:
                return False, f"a diagonal entry is not shown > 0 (enclosure [{lo:.6g}, {hi:.6g}])"
            d.append(Fraction(1 / math.sqrt(0.5 * (lo + hi))).limit_denominator(10**12))
        A = [[_neg(_mul(Interval.point(d[a] * d[c]), M[i][j])) for c, j in enumerate(idx)] for a, i in enumerate(idx)]
        shown, how = negative_definite(A, strict=True)
        if not shown:
            return False, f"the block of rows {idx} is not shown positive definite: {how}"
        hows.append(how)
    how = "; ".join(dict.fromkeys(hows)).replace("Hessian", "matrix")
    return True, f"block by block, each scaled to a unit diagonal (a congruence), minus it: {how}"


def _coercive(E: sp.Expr, hv: tuple[sp.Symbol, ...], show=str) -> tuple[bool, str]:
    """Whether ``E = h^T P(x) h + b(x)^T h + c(x)`` with ``P``, ``b``, ``c`` bounded on R^n and
    ``P(x) >= lambda I`` uniformly, ``lambda > 0``: then ``E >= lambda |h|^2 - B |h| - C -> oo``.

    ``E`` is numeric (the gains substituted) in ``h = x - x*``.  Each expanded term is ``h_i h_j``,
    ``h_i`` or 1 times a coefficient that is constant or bounded on R^n (:func:`_everywhere`);
    every symmetric matrix of the interval matrix of ``P``'s enclosures is shown positive
    definite (:func:`~lasalle.verify.interval.negative_definite` of ``-P``: Gershgorin's discs or
    the midpoint-radius test), which holds on a compact set of matrices, so with a uniform
    ``lambda``.  Returns ``(shown, the argument or why not)``."""
    n = len(hv)
    quad: dict[tuple[int, int], sp.Expr] = {}
    lin: dict[int, sp.Expr] = {}
    rest = sp.Integer(0)
    for t in sp.Add.make_args(sp.expand(E)):
        idx, other = _poly_split(t, hv)
        if len(idx) > 2:
            return False, f"the term {show(t)} has degree {len(idx)} > 2 in x - x*"
        if len(idx) == 2:
            quad[(idx[0], idx[1])] = quad.get((idx[0], idx[1]), sp.Integer(0)) + other
        elif len(idx) == 1:
            lin[idx[0]] = lin.get(idx[0], sp.Integer(0)) + other
        else:
            rest = rest + t
    if not quad:
        return False, "V has no terms of degree two in x - x*"
    P: list[list[Interval]] = [[Interval.point(0) for _ in range(n)] for _ in range(n)]
    half = Interval.point(Fraction(1, 2))
    for (i, j), c in quad.items():
        v = _everywhere(c, hv)
        if v is None:
            return False, f"the coefficient {show(c)} of {show(hv[i] * hv[j])} is not shown bounded"
        if i == j:
            P[i][i] = v
        else:
            P[i][j] = P[j][i] = _mul(half, v)
    missing = [show(hv[i]) for i in range(n) if all(P[i][j].finite and P[i][j].lo == 0 and P[i][j].hi == 0
                                                     for j in range(n))]
    if missing:
        return False, f"the degree-two part of V does not involve {', '.join(missing)}"
    shown, how = _positive_definite_matrices(P)
    if not shown:
        return False, f"the degree-two part h^T P h is not shown uniformly positive definite ({how})"
    b_texts = []
    for i, c in sorted(lin.items()):
        v = _everywhere(c, hv)
        if v is None:
            return False, f"the coefficient {show(c)} of {show(hv[i])} is not shown bounded"
        b_texts.append(f"the coefficient of {show(hv[i])} {_in(v)}")
    c_enc = _everywhere(rest, hv) if rest != 0 else Interval.point(0)
    if c_enc is None:
        return False, f"the terms {show(rest)} of degree zero in x - x* are not shown bounded"
    P_text = "[" + ", ".join("[" + ", ".join(_fmt(P[i][j]) for j in range(n)) + "]" for i in range(n)) + "]"
    return True, (
        "V = h^T P(x) h + b(x)^T h + c(x) in h = x - x* with coefficients constant or bounded on R^n "
        "(sin, cos, tanh, sech in [-1, 1], atan in [-pi/2, pi/2]; each occurrence independently): "
        f"P(x) in {P_text} for h = ({', '.join(show(h) for h in hv)}), every symmetric matrix of which is positive "
        f"definite ({how}; a compact set of matrices, so P(x) >= lambda I with one lambda > 0)"
        + (f"; b(x): {', '.join(b_texts)}" if b_texts else "") + f"; c(x) {_in(c_enc)}; so "
        "V >= lambda |h|^2 - B |h| - C -> oo as |x| -> oo"
    )


def _strongly_convex(E: sp.Expr, hv: tuple[sp.Symbol, ...], show=str) -> tuple[bool, str]:
    """Whether ``E`` (numeric, in ``h = x - x*``) is strongly convex with its minimum 0 at ``h = 0``.

    ``E(0) = 0`` and ``grad E(0) = 0`` exactly (SymPy), ``E`` smooth, and every symmetric matrix
    of the enclosure of the Hessian over R^n (each entry by :func:`_everywhere`) positive
    definite: a compact set, so ``H(x) >= lambda I`` with one ``lambda > 0``, and by Taylor's
    theorem with the integral remainder ``E(h) >= lambda |h|^2 / 2``: ``E`` is positive definite
    and radially unbounded.  Returns ``(shown, the argument or why not)``."""
    n = len(hv)
    if E.has(*_NONSMOOTH_FUNCTIONS):
        return False, "V is not smooth"
    zero = {h: 0 for h in hv}
    if is_exactly_zero(E.xreplace(zero)) is not True:
        return False, "V(x*) = 0 is not shown exactly"
    grad = [sp.diff(E, h) for h in hv]
    if not all(is_exactly_zero(g.xreplace(zero)) is True for g in grad):
        return False, "grad V(x*) = 0 is not shown exactly"
    H: list[list[Interval]] = [[Interval.point(0)] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            v = _everywhere(sp.diff(grad[i], hv[j]), hv)
            if v is None:
                return False, f"the Hessian entry d2V/d{show(hv[i])}d{show(hv[j])} is not shown bounded"
            H[i][j] = H[j][i] = v
    shown, how = _positive_definite_matrices(H)
    if not shown:
        return False, f"the Hessian of V is not shown uniformly positive definite ({how})"
    H_text = "[" + ", ".join("[" + ", ".join(_fmt(H[i][j]) for j in range(n)) + "]" for i in range(n)) + "]"
    return True, (
        f"V(x*) = 0 and grad V(x*) = 0 exactly, and the Hessian of V lies in {H_text} at every state (entries "
        "bounded by the ranges of sin, cos, tanh), every symmetric matrix of which is positive definite "
        f"({how}; a compact set of matrices, so H(x) >= lambda I with one lambda > 0): by Taylor's theorem "
        "V(x) >= lambda |x - x*|^2 / 2 (strongly convex), so V is positive definite and grows without bound"
    )


def _aux_coordinates(st: tuple[sp.Symbol, ...], star: tuple[sp.Rational, ...], aux: Mapping[sp.Symbol, Any] | None):
    """New coordinates from ``aux``: each ``z = a x_j + b`` (``a`` shown non-zero, ``a`` and ``b`` free of
    every replaced state) replaces a state ``x_j``; the map is a bijection (triangular).

    Returns ``(states, x*, inverse, text, radial)`` in the new coordinates, where ``inverse``
    maps each replaced state to ``(z - b)/a`` and ``radial`` says whether ``|x| -> oo`` implies
    ``|new coordinates| -> oo`` (``a`` constant, ``b`` continuous).

    Raises
    ------
    ParameterError
        If an aux definition does not replace a state that way.
    """
    if not aux:
        return st, star, {}, "", True
    defs = {sp.sympify(k): sp.sympify(v) for k, v in aux.items()}
    replaced: dict[sp.Symbol, sp.Symbol] = {}
    inverse: dict[sp.Symbol, sp.Expr] = {}
    texts, radial = [], True
    for z, e in defs.items():
        if not isinstance(z, sp.Symbol) or z in st:
            raise ParameterError(f"aux keys must be new symbols (not states); got {z}")
        found = None
        for s in st:
            if s in replaced or s not in e.free_symbols or not e.is_polynomial(s):
                continue
            p = sp.Poly(e, s)
            if p.degree() != 1:
                continue
            a, b = p.all_coeffs()
            if (a.free_symbols | b.free_symbols) & (set(replaced) | {s}):
                continue
            if _nonzero(a):
                found = (s, a, b)
                break
        if found is None:
            raise ParameterError(
                f"aux {z} = {e} must replace a state x_j as a*x_j + b with a shown non-zero and a, b free of x_j "
                "and of the other replaced states"
            )
        s, a, b = found
        replaced[s] = z
        inverse[s] = (z - b) / a
        texts.append(f"{z} = {e}")
        den = sp.fraction(sp.together(b))[1]
        if a.free_symbols & set(st) or not (not (den.free_symbols & set(st)) or sign(den, []) == POS):
            radial = False
    new_states = tuple(replaced.get(s, s) for s in st)
    at = dict(zip(st, star))
    new_star = tuple(sp.nsimplify(defs[replaced[s]].xreplace(at)) if s in replaced else v
                     for s, v in zip(st, star))
    new_star = tuple(sp.simplify(v) for v in new_star)
    text = ("in the coordinates " + ", ".join(texts) + " (a bijection: each replaces one state linearly with a "
            "non-zero coefficient)")
    return new_states, new_star, inverse, text, radial


@dataclass(frozen=True, kw_only=True)
class Positivity:
    """The result of :func:`positive_definite`.

    Attributes
    ----------
    status : Status
        ``proven`` (on ``scope``), ``refuted`` (``counterexample``: x != x* with V <= 0, or
        V(x*) != 0) or ``unknown``.
    scope : Scope or None
        ``global``, ``box`` or ``local`` for a proven status; where the counterexample lies
        (``box``) for a refuted one.
    local : Status
        Whether x* is shown a strict local minimum of V with value 0 (``proven`` whenever
        ``status`` is proven; may be proven while a counterexample lies far away).
    counterexample : Witness or None
    argument : str
    steps : tuple of str
    box_proof : BoundProof or None
        The branch and bound of ``-V < 0`` except at x*, when it ran.
    """

    status: Status
    scope: Scope | None
    local: Status
    counterexample: Witness | None
    argument: str
    steps: tuple[str, ...]
    box_proof: BoundProof | None = None

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (``box_proof`` by its own ``to_json``)."""
        return {
            "status": self.status.value, "scope": None if self.scope is None else self.scope.value,
            "local": self.local.value,
            "counterexample": None if self.counterexample is None else self.counterexample.to_json(),
            "argument": self.argument, "steps": list(self.steps),
            "box_proof": None if self.box_proof is None else self.box_proof.to_json(),
        }


def _default_box(star: Sequence[sp.Rational], box: Box | Sequence[tuple[Any, Any]] | None, n: int,
                 half: float = 4.0) -> list[tuple[Fraction, Fraction]]:
    if box is not None:
        return _bounds_of(box, n)
    return [(_fraction(v) - Fraction(half), _fraction(v) + Fraction(half)) for v in star]


def _exact_zero_at(e: sp.Expr, states: Sequence[sp.Symbol], x: Sequence[Fraction]) -> bool:
    v = e.xreplace({s: sp.Rational(q.numerator, q.denominator) for s, q in zip(states, x)})
    return is_exactly_zero(v) is True


def _witness_at(e: sp.Expr, states: Sequence[sp.Symbol], x: Sequence[Fraction], bits: int = 200) -> Witness:
    fn = IntervalFunction(states, [e])
    with ctx.workprec(bits):
        v = fn([Interval.point(q) for q in x])[0]
    lo, hi = v.bounds()
    return Witness(x=tuple(float(q) for q in x), exact=tuple(str(q) for q in x),
                   value=0.5 * (lo + hi) if v.finite else math.nan, enclosure=(lo, hi), bits=bits)


def _sobol(bounds: Sequence[tuple[Fraction, Fraction]], n: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    lo = np.array([float(a) for a, _ in bounds])
    hi = np.array([float(b) for _, b in bounds])
    m = max(4, math.ceil(math.log2(max(n, 2))))
    u = qmc.Sobol(d=len(bounds), scramble=True, seed=seed).random_base2(m)
    return lo + (hi - lo) * u


def _search_nonpositive(Vn: sp.Expr, states, star, bounds, samples: int, seed: int) -> Witness | None:
    """A state x != x* of the box with V(x) < 0 (200-bit enclosure) or V(x) = 0 exactly."""
    from scipy.optimize import minimize

    x0 = np.array([float(v) for v in star])
    Vf = numpy_function(states, Vn)
    X = _sobol(bounds, samples, seed)
    r2 = np.sum((X - x0) ** 2, axis=-1)
    keep = r2 > 1e-12
    X, r2 = X[keep], r2[keep]
    with np.errstate(all="ignore"):
        ratio = Vf(X) / r2
    ratio = np.where(np.isfinite(ratio), ratio, np.inf)
    order = np.argsort(ratio)[:8]
    lo = np.array([float(a) for a, _ in bounds])
    hi = np.array([float(b) for _, b in bounds])
    cands = []
    for j in order:
        def obj(x):
            d = float(np.sum((x - x0) ** 2))
            v = float(Vf(x))
            return v / d if d > 1e-18 and math.isfinite(v) else 1e300
        res = minimize(obj, X[j], method="L-BFGS-B", bounds=list(zip(lo, hi)), options={"maxiter": 200})
        x = np.clip(res.x, lo, hi)
        cands.append((obj(x), x))
        cands.append((float(ratio[j]), X[j]))
    cands.sort(key=lambda p: p[0])
    minus = IntervalFunction(states, [-Vn])
    for val, x in cands[:8]:
        if not val <= 1e-9:
            break
        xq = [Fraction(v) for v in x]
        w = confirm_positive(minus, xq, bounds, 200)
        if w is not None:
            return _witness_at(Vn, states, [Fraction(s) for s in w.exact])
        for d in range(0, 9):
            xr = [Fraction(round(v, d)) for v in xq]
            if all(a <= v <= b for v, (a, b) in zip(xr, bounds)) and any(
                    v != _fraction(s) for v, s in zip(xr, star)) and _exact_zero_at(Vn, states, xr):
                return _witness_at(Vn, states, xr)
    return None


def positive_definite(
    states: Sequence[sp.Symbol],
    V: Any,
    x_star: Sequence[Any],
    *,
    values: Mapping[sp.Symbol, Any] | None = None,
    box: Box | Sequence[tuple[Any, Any]] | None = None,
    aux: Mapping[sp.Symbol, Any] | None = None,
    options: BranchAndBound | None = None,
    samples: int = 1024,
    seed: int = 0,
) -> Positivity:
    """Is ``V(x*) = 0`` and ``V(x) > 0`` for every ``x != x*``?  (See the module notes.)

    Parameters
    ----------
    states : sequence of sympy.Symbol
    V : sympy.Expr
        May contain gains (positive symbols): the symbolic route keeps them.
    x_star : sequence of numbers
    values : mapping sympy.Symbol -> number, optional
        The gains' values, for the numeric steps.
    box : Box or sequence of (lower, upper), optional
        Where to prove ``V > 0`` by branch and bound when no global argument applies, and where
        to search for a counterexample (default ``x* +- 4``, search only).
    aux : mapping sympy.Symbol -> sympy.Expr, optional
        Coordinates for the symbolic route (backstepping: ``{z: xi - k0(q, dq)}``), each
        replacing one state linearly; ``V`` is rewritten in them (``V = (e^2 + dq^2 + z^2)/2``).
    options : BranchAndBound, optional
        Budget of the box proof (default 20000 boxes).
    samples, seed : int
        Size and seed of the Sobol sample of the search.

    Returns
    -------
    Positivity

    Raises
    ------
    ParameterError, ShapeError
        For bad states, ``x_star`` or box, or a symbol left without a value in a numeric step.
    """
    st, star = _check(states, x_star)
    co = _Coords(st, star)
    num = {g: exact(v) for g, v in (values or {}).items()}
    Vs = sp.sympify(V)
    Vn = numeric(Vs, values)
    bounds = _default_box(star, box, len(st))
    steps: list[str] = []

    def done(status, scope, local, cx, argument, proof=None):
        return Positivity(status=status, scope=scope, local=local, counterexample=cx, argument=argument,
                          steps=tuple(steps), box_proof=proof)

    # V(x*) = 0
    v0 = Vs.xreplace(co.at_star)
    z = is_exactly_zero(v0)
    if z is not True and num:
        z = is_exactly_zero(v0.xreplace(num))
    if z is False:
        w = _witness_at(Vn, st, [_fraction(v) for v in star])
        return done(Status.REFUTED, Scope.BOX, Status.REFUTED, w, f"V(x*) = {sp.simplify(v0)} is not 0")
    if z is None:
        return done(Status.UNKNOWN, None, Status.UNKNOWN, None, "V(x*) = 0 is not shown exactly")
    steps.append("V(x*) = 0 exactly")
    # a state V does not depend on
    missing = [i for i, s in enumerate(st) if s not in Vn.free_symbols]
    if missing:
        i = missing[0]
        a, b = bounds[i]
        q = _fraction(star[i])
        x = [_fraction(v) for v in star]
        x[i] = (q + b) / 2 if b - q >= q - a else (q + a) / 2
        w = _witness_at(Vn, st, x)
        return done(Status.REFUTED, Scope.BOX, Status.REFUTED, w,
                    f"V does not depend on {st[i]}: V = V(x*) = 0 at x = {w.x} != x* (V is at most semidefinite)")
    # global, symbolic (in the aux coordinates, if any)
    st2, star2, inverse, aux_text, _ = _aux_coordinates(st, star, aux)
    co2 = _Coords(st2, star2)
    Vh = co2.shifted(sp.expand(Vs.xreplace(inverse)) if inverse else Vs)
    sp_ = _split_V(Vh, co2.h, num, co2.text)
    steps.extend(sp_.texts)
    if sp_.ok and sp_.covered == set(range(len(st))):
        every = "" if sp_.gains_only else " (for every positive value of the gains)"
        where = f" {aux_text}" if aux_text else ""
        return done(Status.PROVEN, Scope.GLOBAL, Status.PROVEN, None,
                    "V is positive definite at every state" + every + where + ": " + "; ".join(sp_.texts)
                    + "; so V = 0 forces x = x*")
    # global, numeric: strongly convex with its minimum 0 at x* (in x - x*, the gains' values)
    convex, why = _strongly_convex(co.shifted(Vn), co.h, co.text)
    steps.append(("" if convex else "not shown strongly convex: ") + why)
    if convex:
        return done(Status.PROVEN, Scope.GLOBAL, Status.PROVEN, None,
                    "V is positive definite at every state (at the gains' values): " + why)
    # local: gradient and Hessian at x*
    Vhn = co.shifted(Vn)
    at0 = {h: 0 for h in co.h}
    grad = [sp.diff(Vhn, h).xreplace(at0) for h in co.h]
    gz = [is_exactly_zero(g) for g in grad]
    local = Status.UNKNOWN
    cx: Witness | None = None
    minus = IntervalFunction(st, [-Vn])
    x0q = [_fraction(v) for v in star]
    if any(g is False for g in gz):
        d = [0.0 if g is True else float(sp.N(e, 30)) for g, e in zip(gz, grad)]
        cx = _along(minus, x0q, [-v for v in d], bounds)
        steps.append(f"grad V(x*) = {[co.text(g) for g in grad]} is not 0: V < 0 next to x*")
        local = Status.REFUTED
    elif all(g is True for g in gz):
        H = sp.Matrix(len(st), len(st), lambda i, j: sp.diff(Vhn, co.h[i], co.h[j]).xreplace(at0))
        pd = True
        for k in range(1, len(st) + 1):
            m = H[:k, :k].det()
            e = IntervalFunction((), [m]).at_point((), bits=200)[0]
            if not (e.finite and e.lo > 0):
                pd = False
                break
        if pd:
            local = Status.PROVEN
            steps.append(f"grad V(x*) = 0 and the Hessian of V at x*, {H.tolist()}, is positive definite "
                         "(leading minors > 0 at 200 bits): V > 0 on a neighbourhood of x*")
        else:
            Hf = np.array(H.evalf(30).tolist(), dtype=np.float64)
            eig, vec = np.linalg.eigh(0.5 * (Hf + Hf.T))
            if eig[0] < -1e-12 * max(1.0, float(np.max(np.abs(eig)))):
                cx = _along(minus, x0q, list(vec[:, 0]), bounds)
                if cx is not None:
                    local = Status.REFUTED
                    steps.append(f"the Hessian of V at x* has the negative eigenvalue {eig[0]:.6g}: V < 0 next to x*")
    if cx is not None:
        return done(Status.REFUTED, Scope.BOX, local, cx, f"V <= 0 at x = {cx.x} != x*: " + steps[-1])
    # the box, by branch and bound
    proof = None
    if box is not None:
        proof = prove_nonpositive(st, -Vn, box, x_star=star, strict=True, name="-V",
                                  options=options if options is not None else BranchAndBound(max_boxes=20000))
        steps.append(f"branch and bound of -V < 0 except at x* on the box: {proof.status.value} ({proof.reason})")
        if proof.status is Status.PROVEN:
            return done(Status.PROVEN, Scope.BOX, Status.PROVEN, None,
                        f"V > 0 at every state of the box except x* (interval branch and bound, {proof.boxes} boxes)",
                        proof)
        if proof.status is Status.REFUTED and proof.counterexample is not None:
            w = proof.counterexample
            return done(Status.REFUTED, Scope.BOX, local, _witness_at(Vn, st, [Fraction(s) for s in w.exact]),
                        f"V <= 0 at x = {w.x} != x* ({proof.reason})", proof)
    w = _search_nonpositive(Vn, st, star, bounds, samples, seed)
    if w is not None:
        return done(Status.REFUTED, Scope.BOX, local, w,
                    f"V <= 0 at x = {w.x} != x* (enclosure {w.enclosure} at {w.bits} bits, or exactly 0)", proof)
    if local is Status.PROVEN:
        return done(Status.PROVEN, Scope.LOCAL, Status.PROVEN, None,
                    "V > 0 on a neighbourhood of x* (strict local minimum, second order); not shown on a box or "
                    "globally", proof)
    return done(Status.UNKNOWN, None, local, None, "no argument shows V > 0 away from x*, and no state with V <= 0 "
                "was found", proof)


def _along(minus: IntervalFunction, x0: Sequence[Fraction], direction: Sequence[float],
           bounds: Sequence[tuple[Fraction, Fraction]]) -> Witness | None:
    """A state ``x0 + t d`` (t = 2^-k) where the expression of ``minus`` is certainly > 0."""
    nrm = math.sqrt(sum(v * v for v in direction)) or 1.0
    d = [Fraction(v / nrm) for v in direction]
    for k in range(1, 30):
        t = Fraction(1, 2**k)
        x = [a + t * b for a, b in zip(x0, d)]
        if not all(a <= v <= b for v, (a, b) in zip(x, bounds)):
            continue
        w = confirm_positive(minus, x, bounds, 200)
        if w is not None:
            return _witness_at(-minus.exprs[0], minus.variables, [Fraction(s) for s in w.exact])
    return None


@dataclass(frozen=True, kw_only=True)
class Radial:
    """The result of :func:`radially_unbounded`: ``status``, the ``argument``, and for a refutation
    the ray ``x* + t direction`` along which V stays bounded (``limit``: SymPy's limit as t -> oo)."""

    status: Status
    argument: str
    direction: tuple[float, ...] | None = None
    limit: str | None = None

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of every field."""
        return {"status": self.status.value, "argument": self.argument,
                "direction": None if self.direction is None else list(self.direction), "limit": self.limit}


def radially_unbounded(
    states: Sequence[sp.Symbol], V: Any, x_star: Sequence[Any], *, values: Mapping[sp.Symbol, Any] | None = None,
    aux: Mapping[sp.Symbol, Any] | None = None,
) -> Radial:
    """Does ``V(x) -> oo`` as ``|x| -> oo``?  (See the module notes.)

    ``aux`` as in :func:`positive_definite`; radial unboundedness carries over from the new
    coordinates when each aux is ``a x_j + b`` with a constant ``a`` and a continuous ``b`` of
    the unreplaced states (then ``|x| -> oo`` implies ``|(new coordinates)| -> oo``).

    Raises
    ------
    ParameterError, ShapeError
        For bad states, ``x_star`` or ``aux``.
    """
    st, star = _check(states, x_star)
    co = _Coords(st, star)
    num = {g: exact(v) for g, v in (values or {}).items()}
    st2, star2, inverse, aux_text, transfers = _aux_coordinates(st, star, aux)
    co2 = _Coords(st2, star2)
    Vh = co2.shifted(sp.expand(sp.sympify(V).xreplace(inverse)) if inverse else sp.sympify(V))
    s = _split_V(Vh, co2.h, num, co2.text)
    where = (f" ({aux_text}; |x| -> oo implies |new coordinates| -> oo: constant coefficients, continuous "
             "offsets)") if aux_text else ""
    if s.ok and s.covered == set(range(len(st))) and s.radial and transfers:
        return Radial(status=Status.PROVEN, argument="V >= its pieces, each >= 0 and growing without bound in its "
                      "coordinates, which together are all the states" + where + ": " + "; ".join(s.radial_texts))
    coercive, why_not = False, ""
    if transfers:
        Vhn = numeric(Vh, values)
        coercive, why_not = _coercive(Vhn, co2.h, co2.text)
        if coercive:
            return Radial(status=Status.PROVEN, argument="a quadratic part that dominates the rest (at the gains' "
                          "values)" + where + ": " + why_not)
        convex, why_not_convex = _strongly_convex(Vhn, co2.h, co2.text)
        if convex:
            return Radial(status=Status.PROVEN, argument="V is strongly convex (at the gains' values)" + where + ": "
                          + why_not_convex)
        why_not += f"; not shown strongly convex: {why_not_convex}"
    Vn = co.shifted(numeric(V, values))
    t = sp.Dummy("t", positive=True)
    n = len(st)
    dirs: list[tuple[int, ...]] = []
    for i in range(n):
        for sgn in (1, -1):
            dirs.append(tuple(sgn if k == i else 0 for k in range(n)))
    for i, j in itertools.combinations(range(n), 2):
        for si, sj in ((1, 1), (1, -1)):
            dirs.append(tuple(si if k == i else (sj if k == j else 0) for k in range(n)))
    for d in dirs:
        ray = Vn.xreplace({h: di * t for h, di in zip(co.h, d)})
        try:
            lim = sp.limit(ray, t, sp.oo)
        except Exception:  # pragma: no cover - SymPy cannot always take the limit: no conclusion
            continue
        bounded = False
        if isinstance(lim, sp.AccumBounds):
            bounded = lim.min.is_finite is True and lim.max.is_finite is True
        elif lim.is_number:
            bounded = lim.is_finite is True
        if bounded:
            return Radial(status=Status.REFUTED, direction=tuple(float(v) for v in d), limit=str(lim),
                          argument=f"V stays bounded along the ray x* + t {d}: its limit as t -> oo is {lim}")
    why = "; ".join(s.texts + s.radial_texts + ([f"not a dominant quadratic part: {why_not}"] if why_not else []))
    return Radial(status=Status.UNKNOWN, argument="no split of V into growing pieces covers every state, and V grows "
                  "along every ray tried" + (f" ({why})" if why else ""))


# --------------------------------------------------------------------------------------------
# LaSalle's invariance step
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Equilibrium:
    """An equilibrium ``x_e != x*`` of the closed loop: exact (``radius == 0``) or the unique zero
    of f in the box ``x +- radius`` (Krawczyk's test)."""

    x: tuple[float, ...]
    radius: float
    how: str

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of every field."""
        return {"x": list(self.x), "radius": self.radius, "how": self.how}


@dataclass(frozen=True, kw_only=True)
class Invariance:
    """The result of :func:`invariance`.

    Attributes
    ----------
    status : Status
        ``proven``: the only solution that stays in E is x*; ``refuted``: ``invariant`` is another
        invariant point in E; ``unknown``.
    E : tuple of str
        The alternatives of E, each as its defining equations (``"dq1 = 0, dq2 = 0"``).
    chain : tuple of str
        The implications, in order.
    argument : str
    invariant : Equilibrium or None
    scope : Scope or None
        Where a proven status holds: ``global`` (every solution that stays in E), or ``box`` (every
        solution that stays in E and in the box: enough for LaSalle's principle on a level set
        inside the box, not for a global conclusion); None unless proven.
    """

    status: Status
    E: tuple[str, ...]
    chain: tuple[str, ...]
    argument: str
    invariant: Equilibrium | None = None
    scope: Scope | None = None

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of every field."""
        return {"status": self.status.value, "E": list(self.E), "chain": list(self.chain), "argument": self.argument,
                "invariant": None if self.invariant is None else self.invariant.to_json(),
                "scope": None if self.scope is None else self.scope.value}


def _zero_alternatives(t: sp.Expr, variables: Sequence[sp.Symbol]) -> list[list[sp.Expr]] | None:
    """The zero set of a term ``t <= 0`` as alternatives, each a list of expressions = 0."""
    vs = set(variables)
    if not (t.free_symbols & vs):
        return [] if not is_exactly_zero(t) else [[]]
    if t.is_Add:
        return _quadratic_zero(t, variables)
    alts: list[list[sp.Expr]] = []
    for f in sp.Mul.make_args(t):
        if not (f.free_symbols & vs):
            if _nonzero(f):
                continue
            return None
        b, p = f.as_base_exp()
        if p.is_number and p.is_negative:
            continue  # 1/b never vanishes where it is defined
        if not (p.is_number and p.is_positive):
            if _nonzero(f):
                continue
            return None
        if isinstance(b, (sp.exp, sp.cosh)) or _nonzero(b):
            continue
        if isinstance(b, sp.tanh):
            arg = b.args[0]
            coeff, rest = arg.as_coeff_Mul()
            alts.append([rest])
            continue
        if b.is_Add:
            sub = _quadratic_zero(b, variables) if p.is_even else None
            alts.extend(sub if sub else [[b]])
            continue
        alts.append([b])
    uniq: list[list[sp.Expr]] = []
    for a in alts:
        if a not in uniq:
            uniq.append(a)
    return uniq


def _gram(coefficients: dict[tuple[int, int], sp.Expr]) -> tuple[list[int], sp.Matrix]:
    """``(used, P)``: the symmetric ``P`` with ``sum c_ij v_i v_j = v^T P v`` over the variables
    ``used`` (sorted) that the monomials ``(i, j) -> c_ij`` name, each cross term split in half."""
    used = sorted({k for ij in coefficients for k in ij})
    P = sp.zeros(len(used), len(used))
    for (i, j), c in coefficients.items():
        a, b = used.index(i), used.index(j)
        if a == b:
            P[a, a] += c
        else:
            P[a, b] += c / 2
            P[b, a] += c / 2
    return used, P


def _quadratic_zero(t: sp.Expr, variables: Sequence[sp.Symbol]) -> list[list[sp.Expr]] | None:
    """Zero set of ``t = +-(v^T P v)``: ``v = 0`` for ``P`` definite, ``P v = 0`` for a constant
    semidefinite ``P``; None if ``t`` is not such a form."""
    vs = list(variables)
    mons: dict[tuple[int, int], sp.Expr] = {}
    for term in sp.Add.make_args(sp.expand(t)):
        idx, other = _poly_split(term, vs)
        if len(idx) != 2:
            return None
        mons[(idx[0], idx[1])] = mons.get((idx[0], idx[1]), sp.Integer(0)) + other
    used, P = _gram(mons)
    n = len(used)
    v = sp.Matrix([vs[k] for k in used])
    for Q in (P, -P):
        if all(_sign_pos(sp.expand(Q[:k, :k].det()), {})[0] for k in range(1, n + 1)):
            return [[vs[k] for k in used]]
    if not (P.free_symbols & set(vs)):
        rows = [sp.expand(r) for r in (P * v) if sp.expand(r) != 0]
        return [rows]
    return None


_MAX_OPS = 600  #: larger equations are not factored or solved (SymPy's time grows fast)


def _numerator(e: sp.Expr, variables: Sequence[sp.Symbol]) -> sp.Expr:
    """The numerator of ``e`` with the factors shown non-zero removed (``e = 0`` iff it is 0).

    A state-free factor that is not shown non-zero (``k - 2``) keeps the numerator whole."""
    num, _ = sp.fraction(sp.cancel(sp.together(e)))
    num = sp.expand(num)
    vs = set(variables)
    if num == 0 or not (num.free_symbols & vs) or sp.count_ops(num) > _MAX_OPS:
        return num
    coeff, factors = sp.factor_list(num)
    if any(not (f.free_symbols & vs) and not _nonzero(f) for f, _ in factors):
        return num
    keep = [f**k for f, k in factors if (f.free_symbols & vs) and not _nonzero(f)]
    return sp.expand(sp.Mul(*keep)) if keep else sp.Integer(1)


def _factors(e: sp.Expr, variables: Sequence[sp.Symbol]) -> list[sp.Expr]:
    """The distinct factors of ``e`` that may vanish."""
    if not (e.free_symbols & set(variables)):
        return [e]
    _, factors = sp.factor_list(e)
    return [f for f, _ in factors if (f.free_symbols & set(variables)) and not _nonzero(f)]


def _linear_solve(g: sp.Expr, variables: Sequence[sp.Symbol]) -> tuple[sp.Symbol, sp.Expr, str] | None:
    """``g = a v + b`` with ``a`` free of ``v`` and shown non-zero: ``(v, -b/a, why)``."""
    for v in variables:
        if v not in g.free_symbols:
            continue
        p = sp.Poly(g, v) if g.is_polynomial(v) else None
        if p is None or p.degree() != 1:
            continue
        a, b = p.all_coeffs()
        if _nonzero(a):
            return v, sp.cancel(-b / a), f"{a} != 0"
    return None


@dataclass
class _Branch:
    eqs: list[sp.Expr]
    subs: dict[sp.Symbol, sp.Expr]
    chain: list[str]
    box_only: bool = False  #: some step holds only on the box
    tried: set[sp.Expr] = field(default_factory=set)  #: equations the one-unknown step did not settle


#: Sub-intervals the one-unknown step may examine on the box.
_ROOT_PIECES = 4096


#: Functions analytic on the whole real line.
_ANALYTIC = (sp.sin, sp.cos, sp.exp, sp.tanh, sp.sinh, sp.cosh, sp.sech, sp.atan, sp.asinh)


def _analytic(e: sp.Expr, u: sp.Symbol) -> bool:
    """Whether ``e`` is built from ``u`` and constants by ``+``, ``*``, powers with non-negative
    integer exponents and the functions of :data:`_ANALYTIC` alone: then it is analytic (so
    continuously differentiable) in ``u`` on all of R, with no pole or branch point."""
    if u not in e.free_symbols:
        return True
    if e == u:
        return True
    if e.is_Add or e.is_Mul:
        return all(_analytic(a, u) for a in e.args)
    if e.is_Pow:
        return e.exp.is_Integer and e.exp >= 0 and _analytic(e.base, u)
    if isinstance(e, _ANALYTIC) and len(e.args) == 1:
        return _analytic(e.args[0], u)
    return False


def _unique_root(g: sp.Expr, u: sp.Symbol, u_star: sp.Rational, values: Mapping[sp.Symbol, Any] | None,
                 bounds: Sequence[tuple[Fraction, Fraction]] | None, index: int) -> tuple[Scope, str] | None:
    """Whether ``u = u*`` is the only real solution of ``g(u) = 0`` (``g`` of the one unknown ``u``,
    the gains at their values): ``(scope, the argument)`` or None.

    ``g(u*) = 0`` exactly (SymPy), ``g`` analytic on R (:func:`_analytic`: no pole, branch point
    or kink, so the mean value theorem applies on every interval) and:

    * *global*: ``g'`` has one strict sign on R -- its enclosure over every real ``u``
      (:func:`_everywhere`: ``sin``, ``cos``, ``tanh`` in their ranges) excludes 0, or the sign
      rules show ``g' > 0`` or ``< 0``; then ``g`` is strictly monotone and ``u*`` its only root;
    * *box* (``bounds`` given): ``[a, b]``, the box's side in ``u``, is split (first at ``u*``)
      into pieces on each of which either the enclosure of ``g`` excludes 0 (no root) or the piece
      contains ``u*`` and the enclosure of ``g'`` excludes 0 (``g`` strictly monotone there: its
      only root is ``u*``), at most :data:`_ROOT_PIECES` pieces, none narrower than ``2^-40 (b - a)``.
    """
    gn = numeric(g, values)
    if gn.free_symbols != {u} or not _analytic(gn, u) or is_exactly_zero(gn.xreplace({u: u_star})) is not True:
        return None
    dg = sp.diff(gn, u)
    try:
        fn = IntervalFunction([u], [gn, dg])
    except ParameterError:
        return None
    gains = " (at the gains' values)" if gn != g else ""
    head = f"{g} = 0{gains} => {u} = {u_star}"
    v = _everywhere(dg, [u])
    if v is not None and (v.lo > 0 or v.hi < 0):
        return Scope.GLOBAL, (
            f"{head}: its derivative in {u}, {dg}, lies in {_fmt(v)} for every real {u} (sin, cos, tanh bounded "
            f"by their ranges), so it is strictly {'increasing' if v.lo > 0 else 'decreasing'} on R and vanishes "
            f"only at {u} = {u_star}")
    why: list[str] = []
    sg = sign(dg, why)
    if sg in (POS, NEG):
        return Scope.GLOBAL, (
            f"{head}: its derivative in {u}, {dg}, is {'> 0' if sg == POS else '< 0'} at every {u} "
            f"({'; '.join(dict.fromkeys(why))}), so it is strictly monotone on R and vanishes only at {u} = {u_star}")
    if bounds is None:
        return None
    a, b = bounds[index]
    us = _fraction(u_star)
    if not a <= us <= b:
        return None
    stack = [(lo, hi) for lo, hi in ((a, us), (us, b)) if lo < hi]
    pieces = 0
    with ctx.workprec(106):
        while stack:
            lo, hi = stack.pop()
            pieces += 1
            if pieces > _ROOT_PIECES:
                return None
            gv, dv = fn([Interval.between(lo, hi)])
            if gv.finite and (gv.lo > 0 or gv.hi < 0):
                continue
            if lo <= us <= hi and dv.finite and (dv.lo > 0 or dv.hi < 0):
                continue
            if hi - lo < (b - a) / 2**40:  # a root other than u* (or a double root at it), likely
                return None
            mid = (lo + hi) / 2
            stack += [(lo, mid), (mid, hi)]
    return Scope.BOX, (
        f"{head} for {u} in [{float(a):.6g}, {float(b):.6g}] (the box): {pieces} sub-intervals, on each of which "
        f"the enclosure of {g} excludes 0 or, next to {u} = {u_star}, that of its derivative {dg} does (strictly "
        "monotone there)")


def invariance(
    states: Sequence[sp.Symbol],
    f: Sequence[Any],
    V_dot: Any,
    x_star: Sequence[Any],
    *,
    values: Mapping[sp.Symbol, Any] | None = None,
    aux: Mapping[sp.Symbol, Any] | None = None,
    box: Box | Sequence[tuple[Any, Any]] | None = None,
    scope: Scope = Scope.GLOBAL,
    derivatives: int = 4,
    starts: int = 64,
    seed: int = 0,
) -> Invariance:
    """LaSalle's step: is x* the only solution that stays in ``E = {V_dot = 0}``?

    Parameters
    ----------
    states : sequence of sympy.Symbol
    f : sequence of sympy.Expr
        The closed loop ``x_dot = f(x)``, one component per state.
    V_dot : sympy.Expr
        ``grad V . f`` (any equal form; a refutation uses ``V_dot = 0`` wherever ``f = 0``).
    x_star : sequence of numbers
    values : mapping sympy.Symbol -> number, optional
        The gains' values, for the numerical search of other equilibria.
    aux : mapping sympy.Symbol -> sympy.Expr, optional
        Auxiliary coordinates that ``V_dot`` may be written in, by their definition in the
        states (backstepping: ``{z: xi - k0(q, dq)}`` for ``V_dot = -dq**2 - k*z**2``).
    box : Box or sequence of (lower, upper), optional
        Where to search for other equilibria (default ``x* +- 4``), and where the claim holds
        with ``scope=Scope.BOX``.
    scope : Scope
        The claim wanted: ``GLOBAL`` (the default: every step holds at every state) or ``BOX``
        (steps may also hold only on ``box``: the only solution that stays in E and in the box
        is x*; the result's ``scope`` says which was shown).  A caller that concludes global
        stability from ``status`` alone must keep the default.
    derivatives : int
        Rounds of time derivatives of the defining equations, >= 1.
    starts, seed : int
        Starts (scrambled Sobol) and seed of the equilibrium search.

    Returns
    -------
    Invariance

    Raises
    ------
    ParameterError, ShapeError
        For bad states, ``f``, ``x_star``, ``aux`` or ``scope`` (``BOX`` without a box).
    """
    st, star = _check(states, x_star)
    if len(f) != len(st):
        raise ShapeError(f"f needs one component per state ({len(st)}); got {len(f)}")
    if not (isinstance(derivatives, int) and derivatives >= 1):
        raise ParameterError(f"derivatives must be an integer >= 1; got {derivatives!r}")
    if scope not in (Scope.GLOBAL, Scope.BOX):
        raise ParameterError(f"scope must be Scope.GLOBAL or Scope.BOX; got {scope!r}")
    if scope is Scope.BOX and box is None:
        raise ParameterError("scope=Scope.BOX needs the box the claim is about; pass box=...")
    root_box = _bounds_of(box, len(st)) if scope is Scope.BOX else None
    fs = [sp.sympify(e) for e in f]
    aux_map = {sp.sympify(k): sp.sympify(v) for k, v in (aux or {}).items()}
    bad = [k for k in aux_map if not isinstance(k, sp.Symbol) or k in st]
    if bad:
        raise ParameterError(f"aux keys must be new symbols (not states); got {bad}")
    at_star = {s: v for s, v in zip(st, star)}
    # x* must be an equilibrium
    for s, fi in zip(st, fs):
        if is_exactly_zero(fi.xreplace(at_star)) is not True:
            return Invariance(status=Status.UNKNOWN, E=(), chain=(),
                              argument=f"f(x*) = 0 is not shown exactly (component d{s}/dt = {fi.xreplace(at_star)})")
    variables = list(st) + list(aux_map)
    dec = decompose(sp.sympify(V_dot), variables)
    if not dec.proven:
        result = _other_equilibrium(st, fs, star, values, box, starts, seed)
        if result is not None:
            return Invariance(status=Status.REFUTED, E=(), chain=(), invariant=result,
                              argument=f"V_dot is not shown <= 0 term by term, so E is not computed symbolically; "
                              f"but f has the equilibrium {result.x} != x* ({result.how}), an invariant set in E")
        return Invariance(status=Status.UNKNOWN, E=(), chain=(),
                          argument="V_dot is not shown <= 0 term by term: E = {V_dot = 0} is not computed symbolically")
    term_alts = []
    term_texts = []
    for term in dec.terms:
        t = sp.cancel(term.expr * dec.denominator)
        alts = _zero_alternatives(t, variables)
        if alts is None:
            return Invariance(status=Status.UNKNOWN, E=(), chain=(),
                              argument=f"the zero set of the term {term.expr} of V_dot is not read off its factors")
        term_alts.append(alts)
        term_texts.append(f"{term.expr} = 0 iff " + " or ".join(
            ", ".join(f"{e} = 0" for e in a) if a else "always" for a in alts) if alts else f"{term.expr} != 0")
    branches0 = []
    for combo in itertools.product(*term_alts):
        eqs: list[sp.Expr] = []
        for a in combo:
            for e in a:
                if e not in eqs:
                    eqs.append(e)
        branches0.append(eqs)
        if len(branches0) > 32:
            return Invariance(status=Status.UNKNOWN, E=(), chain=(), argument="E has too many alternatives")
    E_text = tuple(", ".join(f"{e} = 0" for e in b) or "every state" for b in branches0)
    head = (f"V_dot = {dec.expr} is a sum of terms each <= 0 over a positive denominator, so V_dot = 0 iff every "
            f"term vanishes: " + "; ".join(term_texts))
    chain: list[str] = [head]
    other: Equilibrium | None = None
    all_ok = True
    box_only = False
    for eqs in branches0:
        state_eqs = [sp.sympify(e).xreplace(aux_map) for e in eqs]
        ok, lines, point, on_box = _settle_branch(st, fs, state_eqs, star, derivatives, values, root_box)
        box_only |= on_box
        where = f"on E: {', '.join(f'{e} = 0' for e in eqs)}"
        chain.extend(" => ".join([where] + ([ln] if ln else [])) for ln in lines)
        if point is not None:
            other = point
        if not ok:
            all_ok = False
    if other is not None:
        return Invariance(status=Status.REFUTED, E=E_text, chain=tuple(chain), invariant=other,
                          argument=f"E contains the equilibrium {other.x} != x* ({other.how}): an invariant set "
                          "other than x*")
    if all_ok:
        where = (" (on the box: a solution that stays in E and in the box)" if box_only else "")
        return Invariance(status=Status.PROVEN, E=E_text, chain=tuple(chain),
                          scope=Scope.BOX if box_only else Scope.GLOBAL,
                          argument="a solution that stays in E satisfies every defining equation and its time "
                          "derivatives along f for all t, and these force x = x*" + where + ": "
                          + "; ".join(chain[1:]))
    result = _other_equilibrium(st, fs, star, values, box, starts, seed)
    if result is not None:
        return Invariance(status=Status.REFUTED, E=E_text, chain=tuple(chain), invariant=result,
                          argument=f"f has the equilibrium {result.x} != x* ({result.how}); V_dot = grad V . f = 0 "
                          "there, so it is an invariant set in E other than x*")
    return Invariance(status=Status.UNKNOWN, E=E_text, chain=tuple(chain),
                      argument="the equations of E and their derivatives are not solved symbolically, and no "
                      "other equilibrium was found")


def _settle_branch(st, fs, eqs, star, rounds: int, values=None, bounds=None
                   ) -> tuple[bool, list[str], Equilibrium | None, bool]:
    """Whether the alternative ``eqs = 0`` of E forces x = x* (or is empty) for solutions that
    stay in it; one chain line per sub-alternative; an equilibrium != x* that it forces, if any;
    whether some step holds only on the box (``bounds``: the box of ``scope=BOX``, else None).

    Sub-alternatives come from equations that factor: a solution in E satisfies, at each time,
    one factor; by Baire's theorem one factor vanishes on a whole time interval, where the
    derivative argument applies; if every sub-alternative forces x* (or none), the solution is
    at x* on an interval, hence always (x* is an equilibrium; solutions are unique)."""
    stack = [_Branch(eqs=list(eqs), subs={}, chain=[])]
    lines: list[str] = []
    ok = True
    found: Equilibrium | None = None
    explored = 0
    box_only = False
    while stack:
        br = stack.pop()
        explored += 1
        if explored > 32:
            return False, lines + ["too many alternatives"], found, box_only
        res = _solve_branch(st, fs, br, star, rounds, stack, values, bounds)
        lines.append(" => ".join(br.chain))
        box_only |= br.box_only
        if res == "x*" or res == "empty":
            continue
        if isinstance(res, Equilibrium):
            found = res
        ok = False
    return ok, lines, found, box_only


def _solve_branch(st, fs, br: _Branch, star, rounds, stack, values=None, bounds=None) -> Any:
    variables = list(st)
    current = [sp.sympify(e) for e in br.eqs]
    eqs0 = set(current)
    for r in range(rounds + 1):
        vanishing: list[sp.Expr] = []
        pending = current
        changed = True
        while changed:
            changed = False
            rest: list[sp.Expr] = []
            for k, g in enumerate(pending):
                gx = g.xreplace(br.subs)
                if sp.count_ops(gx) > _MAX_OPS:
                    rest.append(gx)
                    continue
                gs = _numerator(gx, variables)
                if gs == 0:
                    continue
                if not (gs.free_symbols & set(variables)):
                    br.chain.append(f"{gs} = 0 is impossible: no solution stays here")
                    return "empty"
                sol = _linear_solve(gs, [v for v in variables if v not in br.subs])
                if sol is not None:
                    v, val, why = sol
                    br.subs = {a: sp.cancel(e.xreplace({v: val})) for a, e in br.subs.items()}
                    br.subs[v] = val
                    vanishing.append(v - val)
                    plain = sp.expand(gs - (v - val)) == 0 or sp.expand(gs + (v - val)) == 0
                    if not (plain and r == 0 and g in eqs0):
                        br.chain.append(f"{v} = {val}" if plain else f"{gs} = 0 => {v} = {val}")
                    changed = True
                    continue
                facs = _factors(gs, variables)
                if len(facs) > 1:
                    others = [e for e in pending[k + 1:]] + rest + vanishing
                    for fac in facs[1:]:
                        stack.append(_Branch(eqs=[fac] + others, subs=dict(br.subs),
                                             chain=br.chain + [f"{gs} = 0 => {fac} = 0 (one factor)"],
                                             box_only=br.box_only))
                    br.chain.append(f"{gs} = 0 => {facs[0]} = 0 (one factor; the others in turn)")
                    rest.append(facs[0])
                    changed = True
                    continue
                # one equation in one unknown: x*'s value its only root (strict monotonicity)
                unknowns = [v for v in variables if v not in br.subs and v in gs.free_symbols]
                if len(unknowns) == 1 and gs not in br.tried:
                    u = unknowns[0]
                    i = variables.index(u)
                    root = _unique_root(gs, u, star[i], values, bounds, i)
                    if root is None:
                        br.tried.add(gs)
                    else:
                        where, text = root
                        val = star[i]
                        br.subs = {a: sp.cancel(e.xreplace({u: val})) for a, e in br.subs.items()}
                        br.subs[u] = val
                        vanishing.append(u - val)
                        br.chain.append(text)
                        br.box_only |= where is Scope.BOX
                        changed = True
                        continue
                rest.append(gs)
            pending = rest
        vanishing.extend(pending)
        free = [v for v in variables if v not in br.subs]
        if not free:
            point = [sp.simplify(br.subs[v]) for v in variables]
            if all(is_exactly_zero(p - s) is True for p, s in zip(point, star)):
                br.chain.append(f"x = x* = {tuple(star)}")
                return "x*"
            at = dict(zip(variables, point))
            if all(is_exactly_zero(fi.xreplace(at)) is True for fi in fs):
                br.chain.append(f"x = {tuple(point)}, an equilibrium")
                return Equilibrium(x=tuple(float(sp.N(p, 30)) for p in point), radius=0.0,
                                   how=f"exact: f = 0 at {tuple(point)}")
            br.chain.append(f"the forced point {tuple(point)} is not an equilibrium: no solution stays there")
            return "empty"
        if r == rounds or not vanishing:
            break
        # every function that vanishes along the solution has a vanishing time derivative
        current = [sp.Add(*[sp.diff(g, s) * fi for s, fi in zip(st, fs)]) for g in vanishing]
        br.chain.append("d/dt along f")
    br.chain.append(f"not solved for {', '.join(str(v) for v in variables if v not in br.subs)}")
    return "unknown"


def _other_equilibrium(st, fs, star, values, box, starts: int, seed: int) -> Equilibrium | None:
    """A certified equilibrium of f other than x* in the box (exact, or Krawczyk), or None."""
    from scipy.optimize import least_squares

    fn = [numeric(e, values) for e in fs]
    if set().union(*(e.free_symbols for e in fn)) - set(st):
        return None
    bounds = _default_box(star, box, len(st))
    F = [numpy_function(st, e) for e in fn]
    Jm = sp.Matrix(fn).jacobian(list(st))
    Jf = [[numpy_function(st, Jm[i, j]) for j in range(len(st))] for i in range(len(st))]
    lo = np.array([float(a) for a, _ in bounds])
    hi = np.array([float(b) for _, b in bounds])
    x0 = np.array([float(v) for v in star])
    X = _sobol(bounds, starts, seed)
    roots: list[np.ndarray] = []
    for s in X:
        try:
            res = least_squares(lambda x: np.array([float(g(x)) for g in F]), s,
                                jac=lambda x: np.array([[float(g(x)) for g in row] for row in Jf]),
                                bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200)
        except Exception:  # pragma: no cover - a failed local solve is skipped
            continue
        x = res.x
        if not np.all(np.isfinite(x)) or np.max(np.abs(res.fun)) > 1e-9:
            continue
        if np.max(np.abs(x - x0)) < 1e-6 * max(1.0, float(np.max(np.abs(x0)))):
            continue
        if any(np.max(np.abs(x - r)) < 1e-6 for r in roots):
            continue
        roots.append(x)
    roots.sort(key=lambda r: float(np.sum((r - x0) ** 2)))
    for x in roots:
        eq = _certify_root(st, fn, Jm, x, star)
        if eq is not None:
            return eq
    return None


def _simple_number(v: float) -> sp.Expr | None:
    """A rational with a small denominator, or such a multiple of pi, within 1e-9 of ``v``."""
    if abs(v) < 1e-12:
        return sp.Integer(0)
    for scale, unit in ((1.0, sp.Integer(1)), (math.pi, sp.pi)):
        q = Fraction(v / scale).limit_denominator(1000)
        if abs(float(q) * scale - v) < 1e-9 * max(1.0, abs(v)):
            return sp.Rational(q.numerator, q.denominator) * unit
    return None


def _certify_root(st, fn, Jm, x: np.ndarray, star) -> Equilibrium | None:
    # exact: a simple rational (or pi multiple) point where f vanishes exactly
    guess = [_simple_number(float(v)) for v in x]
    if all(g is not None for g in guess):
        at = dict(zip(st, guess))
        if all(is_exactly_zero(e.xreplace(at)) is True for e in fn) and any(
                is_exactly_zero(g - s) is False for g, s in zip(guess, star)):
            return Equilibrium(x=tuple(float(sp.N(g, 30)) for g in guess), radius=0.0,
                               how=f"exact: f = 0 at {tuple(guess)}")
    # Krawczyk: K(X) = m - Y f(m) + (I - Y J(X)) (X - m) inside X => a unique zero in X
    n = len(st)
    Ffun = IntervalFunction(st, fn)
    Jfun = IntervalFunction(st, [Jm[i, j] for i in range(n) for j in range(n)])
    m = [Fraction(float(v)) for v in x]
    Jmid = np.array([[float(sp.N(Jm[i, j].xreplace(dict(zip(st, map(float, x)))))) for j in range(n)]
                     for i in range(n)])
    try:
        Y = np.linalg.inv(Jmid)
    except np.linalg.LinAlgError:
        return None
    Yq = [[Interval.point(Fraction(float(Y[i, j]))) for j in range(n)] for i in range(n)]
    with ctx.workprec(106):
        fm = Ffun([Interval.point(v) for v in m])
        for r in (Fraction(1, 10**10), Fraction(1, 10**8), Fraction(1, 10**6), Fraction(1, 10**4)):
            rad = [r * max(Fraction(1), abs(v)) for v in m]
            Xb = [Interval.between(v - d, v + d) for v, d in zip(m, rad)]
            Jx = Jfun(Xb)
            J = [[Jx[i * n + j] for j in range(n)] for i in range(n)]
            inside = True
            for i in range(n):
                k = Interval.point(m[i])
                yf = Interval.point(0)
                for j in range(n):
                    yf = _add(yf, _mul(Yq[i][j], fm[j]))
                k = _add(k, _neg(yf))
                for c in range(n):
                    mic = Interval.point(1 if i == c else 0)
                    for j in range(n):
                        mic = _add(mic, _neg(_mul(Yq[i][j], J[j][c])))
                    k = _add(k, _mul(mic, Interval.between(-rad[c], rad[c])))
                lo_i, hi_i = m[i] - rad[i], m[i] + rad[i]
                if not (k.finite and Interval.point(lo_i).hi < k.lo and k.hi < Interval.point(hi_i).lo):
                    inside = False
                    break
            if inside:
                far = any(abs(_fraction(s) - v) > d for s, v, d in zip(star, m, rad))
                if far:
                    return Equilibrium(x=tuple(float(v) for v in m), radius=float(max(rad)),
                                       how=f"Krawczyk's test: a unique zero of f within {float(max(rad)):.1e} of it")
    return None


# --------------------------------------------------------------------------------------------
# The conclusion
# --------------------------------------------------------------------------------------------


class Conclusion(enum.StrEnum):
    """What the premises support about the equilibrium x*."""

    GLOBAL = "globally asymptotically stable"
    REGION = "asymptotically stable on {V <= c}"
    #: Asymptotically stable, with no region of attraction certified.
    LOCAL = "asymptotically stable"
    STABLE = "stable"
    NOT_SHOWN = "not shown"


@dataclass(frozen=True, kw_only=True)
class Premises:
    """The premises' outcomes, as :func:`conclude` reads them.

    Attributes
    ----------
    V_dot, V_dot_scope
        V_dot <= 0 (``box``: on a box containing x*).
    V_dot_strict, V_dot_strict_scope
        V_dot < 0 at every state other than x* (on the scope).
    V_positive, V_positive_scope
        V positive definite (``local``: on a neighbourhood of x*).  Pass the strongest scope
        proven: a :class:`Positivity` refuted on a box but with ``local`` proven gives
        ``V_positive=PROVEN, V_positive_scope=LOCAL``.
    V_radially_unbounded
    invariance
        LaSalle's step: the only solution staying in {V_dot = 0} is x*.
    region_c, region_box, region_strict
        A certified level set: ``V > c`` on the faces of ``region_box`` and V_dot <= 0 (< 0 except
        at x* if ``region_strict``) on ``{V <= c}`` in it (:func:`~lasalle.verify.interval.certify_level_set`).
    """

    V_dot: Status
    V_dot_scope: Scope | None = None
    V_dot_strict: Status = Status.UNKNOWN
    V_dot_strict_scope: Scope | None = None
    V_positive: Status = Status.UNKNOWN
    V_positive_scope: Scope | None = None
    V_radially_unbounded: Status = Status.UNKNOWN
    invariance: Status = Status.UNKNOWN
    region_c: float | None = None
    region_box: Box | None = None
    region_strict: bool = False


@dataclass(frozen=True, kw_only=True)
class Stability:
    """The result of :func:`conclude`: ``conclusion``, the ``theorem`` used, the textbook ``argument``,
    the certified level ``c`` and ``box`` for a region, and ``invariance_needed`` (False when
    V_dot < 0 away from x* makes LaSalle's step unnecessary: the lead's ``not needed``)."""

    conclusion: Conclusion
    theorem: str | None
    argument: str
    c: float | None = None
    box: Box | None = None
    invariance_needed: bool = True

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of every field."""
        return {"conclusion": self.conclusion.value, "theorem": self.theorem, "argument": self.argument,
                "c": self.c, "box": None if self.box is None else self.box.to_dict(),
                "invariance_needed": self.invariance_needed}


def _st(s: Status, scope: Scope | None = None) -> str:
    return s.value + (f", {scope.value}" if scope is not None and s is Status.PROVEN else "")


def conclude(p: Premises) -> Stability:
    """The stability conclusion the premises support, with the sentence a textbook would write.

    Rules (x* an equilibrium; "near x*" means global, on a box containing x*, or local):

    * ``globally asymptotically stable``: V positive definite (global), radially unbounded,
      V_dot <= 0 (global), and either V_dot < 0 away from x* (global; Barbashin-Krasovskii) or
      the invariance step (LaSalle's invariance principle, Barbashin-Krasovskii-LaSalle).
    * ``asymptotically stable on {V <= c}``: V positive definite near x*, a certified level set
      ``c > 0`` of the box, and V_dot < 0 away from x* on it (Lyapunov) or the invariance step
      (LaSalle's invariance principle on the compact positively invariant set {V <= c}).  The
      level set also counts as V_dot <= 0 near x* (it is a neighbourhood of x*), so V_dot may be
      refuted on the larger box.
    * ``asymptotically stable``: V positive definite and V_dot <= 0 near x*, and V_dot < 0 away
      from x* near x* or the invariance step, but no level set certified.
    * ``stable``: V positive definite and V_dot <= 0 near x* (Lyapunov's direct method).
    * ``not shown``: otherwise.
    """
    prem = (f"V positive definite: {_st(p.V_positive, p.V_positive_scope)}; V_dot <= 0: "
            f"{_st(p.V_dot, p.V_dot_scope)}; V_dot < 0 away from x*: {_st(p.V_dot_strict, p.V_dot_strict_scope)}; "
            f"V radially unbounded: {p.V_radially_unbounded.value}; invariance (LaSalle): {p.invariance.value}")
    pd = p.V_positive is Status.PROVEN and p.V_positive_scope is not None
    region = p.region_c is not None and p.region_c > 0 and p.region_box is not None
    # a certified level set is a neighbourhood of x* on which V_dot <= 0 was shown
    vdot = (p.V_dot is Status.PROVEN and p.V_dot_scope in (Scope.GLOBAL, Scope.BOX, Scope.LOCAL)) or region
    strict_global = p.V_dot_strict is Status.PROVEN and p.V_dot_strict_scope is Scope.GLOBAL
    strict_near = p.V_dot_strict is Status.PROVEN and p.V_dot_strict_scope is not None
    inv = p.invariance is Status.PROVEN
    if not (pd and vdot):
        missing = []
        if not pd:
            missing.append(f"V positive definite is {p.V_positive.value}")
        if not vdot:
            missing.append(f"V_dot <= 0 is {p.V_dot.value}")
        return Stability(conclusion=Conclusion.NOT_SHOWN, theorem=None,
                         argument=f"No stability conclusion: {' and '.join(missing)} ({prem}).")
    if (p.V_positive_scope is Scope.GLOBAL and p.V_dot_scope is Scope.GLOBAL
            and p.V_radially_unbounded is Status.PROVEN and (strict_global or inv)):
        if strict_global:
            return Stability(
                conclusion=Conclusion.GLOBAL, theorem="Barbashin-Krasovskii theorem", invariance_needed=False,
                argument="By the Barbashin-Krasovskii theorem (Lyapunov's direct method with a radially unbounded "
                f"V), x* is globally asymptotically stable: V is positive definite and radially unbounded and V_dot "
                f"< 0 at every state other than x* ({prem}).")
        return Stability(
            conclusion=Conclusion.GLOBAL, theorem="LaSalle's invariance principle (Barbashin-Krasovskii-LaSalle)",
            argument="By LaSalle's invariance principle (the Barbashin-Krasovskii-LaSalle theorem), x* is globally "
            "asymptotically stable: V is positive definite and radially unbounded, V_dot <= 0 at every state, and "
            f"the only solution that stays in {{V_dot = 0}} is x* ({prem}).")
    c, box = p.region_c, p.region_box
    if region and (p.region_strict or inv):
        if p.region_strict:
            return Stability(
                conclusion=Conclusion.REGION, theorem="Lyapunov's direct method", c=c, box=box,
                invariance_needed=False,
                argument=f"By Lyapunov's direct method, x* is asymptotically stable and Omega = {{V <= {c:.6g}}} in "
                f"the box {box.to_dict()} lies in its region of attraction: V is positive definite, V > {c:.6g} on "
                f"the box's faces, so Omega is compact and positively invariant, and V_dot < 0 on Omega except at "
                f"x* ({prem}).")
        return Stability(
            conclusion=Conclusion.REGION, theorem="LaSalle's invariance principle", c=c, box=box,
            argument=f"By LaSalle's invariance principle, x* is asymptotically stable and Omega = {{V <= {c:.6g}}} "
            f"in the box {box.to_dict()} lies in its region of attraction: V is positive definite, V > {c:.6g} on "
            f"the box's faces, so Omega is compact and positively invariant, V_dot <= 0 on Omega, and the only "
            f"solution that stays in {{V_dot = 0}} is x* ({prem}).")
    if strict_near or inv:
        theorem = "Lyapunov's direct method" if strict_near else "LaSalle's invariance principle"
        why = ("V_dot < 0 near x* except at x*" if strict_near
               else "V_dot <= 0 near x* and the only solution that stays in {V_dot = 0} is x*")
        return Stability(
            conclusion=Conclusion.LOCAL, theorem=theorem, invariance_needed=not strict_near,
            argument=f"By {theorem}, x* is (locally) asymptotically stable: V is positive definite near x* and "
            f"{why}; no region of attraction is certified ({prem}).")
    return Stability(
        conclusion=Conclusion.STABLE, theorem="Lyapunov's direct method",
        argument="By Lyapunov's direct method, x* is stable: V is positive definite and V_dot <= 0 near x*; "
        f"attraction is not shown ({prem}).")
