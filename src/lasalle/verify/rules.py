r"""The proof rules: show that a rate :math:`\dot V` is :math:`\le 0` at every real state.

:func:`decompose` brings the expression to one fraction ``N/D`` (``sympy.cancel``), shows
``D > 0``, expands ``N`` into its terms and shows each term ``<= 0`` with a sign calculus
(a term of ``V_dot`` is ``t / D`` for a term ``t`` of ``N``):

====================  =====================================================================
rule                  fact
====================  =====================================================================
number                the sign of a rational number
positive symbol       a gain declared positive (``k1 > 0``)
even power            ``x**(2j) >= 0``, ``> 0`` when ``x`` is shown non-zero
x tanh x              ``x**a * tanh(c x)**b >= 0`` for odd ``a``, ``b`` and ``c > 0``
                      (tanh is odd and increasing)
bounded sum           ``a + sum b_i f_i(.) > 0`` when every ``|f_i| <= 1`` (cos, sin, tanh)
                      and ``a > sum |b_i|`` (e.g. ``m(q) = p1 + 2 p3 cos q``)
product / sum         signs multiply; a sum of terms of one sign keeps it
positive functions    ``exp``, ``cosh`` > 0; ``tanh`` has its argument's sign
quadratic form        the terms of degree two in the coordinates, ``-(v^T P v)`` with ``P``
                      positive semidefinite (every principal minor shown ``>= 0``)
grouping              when single terms fail: the terms regrouped by their monomial in the
                      coordinates, ``c(x) m(x)``, each group judged as a whole (e.g.
                      ``-(3 + cos q) dq**2``), then the quadratic form on the groups
====================  =====================================================================

Anything else is *not shown*: the verifier then searches for a counterexample.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from .certificate import Term

Sign = frozenset
POS: Sign = frozenset({1})
NEG: Sign = frozenset({-1})
ZERO: Sign = frozenset({0})
NONNEG: Sign = frozenset({0, 1})
NONPOS: Sign = frozenset({-1, 0})

_BOUNDED = (sp.cos, sp.sin, sp.tanh)


def _mul(a: Sign, b: Sign) -> Sign:
    return frozenset(x * y for x in a for y in b)


def _add(a: Sign, b: Sign) -> Sign | None:
    if a == ZERO:
        return b
    if b == ZERO:
        return a
    if a <= NONNEG and b <= NONNEG:
        return POS if POS in (a, b) else NONNEG
    if a <= NONPOS and b <= NONPOS:
        return NEG if NEG in (a, b) else NONPOS
    return None


def _bounds(e: sp.Expr) -> tuple[sp.Rational, sp.Rational] | None:
    """Rational ``(lo, hi)`` with ``lo <= e <= hi`` for sums of numbers times bounded functions."""
    if e.is_Rational:
        return e, e
    if isinstance(e, _BOUNDED):
        return sp.Integer(-1), sp.Integer(1)
    if e.is_Pow and isinstance(e.base, _BOUNDED) and e.exp.is_Integer and e.exp > 0:
        return (sp.Integer(0) if e.exp.is_even else sp.Integer(-1)), sp.Integer(1)
    if e.is_Mul:
        coeff, rest = e.as_coeff_Mul()
        if coeff.is_Rational and rest is not e:
            b = _bounds(rest)
            if b is not None:
                lo, hi = coeff * b[0], coeff * b[1]
                return min(lo, hi), max(lo, hi)
        return None
    if e.is_Add:
        lo, hi = sp.Integer(0), sp.Integer(0)
        for t in e.args:
            b = _bounds(t)
            if b is None:
                return None
            lo, hi = lo + b[0], hi + b[1]
        return lo, hi
    return None


def sign(e: sp.Expr, why: list[str]) -> Sign | None:
    """The set of signs ``e`` can take at real states, or None when no rule shows one.

    Appends to ``why`` the facts used (for the certificate's rule text).
    """
    e = sp.sympify(e)
    if e.is_Number:
        if e.is_zero:
            return ZERO
        why.append(f"{e} {'>' if e.is_positive else '<'} 0")
        return POS if e.is_positive else NEG
    if e.is_Symbol:
        for test, s, rel in (("is_positive", POS, "> 0"), ("is_negative", NEG, "< 0"),
                             ("is_nonnegative", NONNEG, ">= 0"), ("is_nonpositive", NONPOS, "<= 0")):
            if getattr(e, test):
                why.append(f"{e} {rel}")
                return s
        return None
    if e.is_Pow:
        return _sign_pow(e, why)
    if e.is_Mul:
        return _sign_mul(e, why)
    if e.is_Add:
        total: Sign | None = ZERO
        sub: list[str] = []
        for t in e.args:
            st = sign(t, sub)
            total = None if st is None or total is None else _add(total, st)
            if total is None:
                break
        if total is not None:
            why.extend(sub)
            return total
        b = _bounds(e)
        if b is not None and (b[0] > 0 or b[1] < 0):
            why.append(f"{e} lies in [{b[0]}, {b[1]}] (bounded sum: |cos|, |sin|, |tanh| <= 1)")
            return POS if b[0] > 0 else NEG
        return None
    if isinstance(e, sp.tanh):
        return sign(e.args[0], why)
    if isinstance(e, (sp.exp, sp.cosh)):
        return POS
    if isinstance(e, sp.Abs):
        return NONNEG
    if isinstance(e, sp.log):
        s = sign(sp.expand(e.args[0] - 1), why)  # log a >= 0 for a >= 1 (and > 0 for a > 1)
        return s if s is not None and s <= NONNEG else None
    return None


def _sign_pow(e: sp.Pow, why: list[str]) -> Sign | None:
    b, p = e.args
    sub: list[str] = []
    sb = sign(b, sub)
    if p.is_Integer:
        if p.is_even:
            if sb in (POS, NEG):
                why.extend(sub)
                why.append(f"{e} > 0 (even power of a non-zero number)")
                return POS
            if p > 0:
                why.append(f"{e} >= 0 (even power)")
                return NONNEG
            return None
        if sb is None or (p < 0 and 0 in sb):
            return None
        why.extend(sub)
        return sb
    if sb is not None and sb <= NONNEG and p.is_positive:
        why.extend(sub)
        return sb
    if sb == POS and p.is_real:
        why.extend(sub)
        return POS
    return None


def _odd_power(f: sp.Expr) -> tuple[sp.Expr, int] | None:
    base, p = f.as_base_exp()
    if p.is_Integer and p > 0 and p.is_odd:
        return base, int(p)
    return None


def _sign_mul(e: sp.Mul, why: list[str]) -> Sign | None:
    factors = list(e.args)
    total = POS
    used = [False] * len(factors)
    # x tanh x pairs: tanh(c x)**b with x**a, a and b odd, c > 0
    for i, f in enumerate(factors):
        ob = _odd_power(f)
        if ob is None or not isinstance(ob[0], sp.tanh) or used[i]:
            continue
        arg = ob[0].args[0]
        for j, g in enumerate(factors):
            if j == i or used[j]:
                continue
            og = _odd_power(g)
            if og is None:
                continue
            ratio = sp.cancel(arg / og[0])
            if ratio.is_Number and ratio.is_positive:
                used[i] = used[j] = True
                why.append(f"{og[0]}*tanh({arg}) >= 0 (x tanh x: tanh is odd and increasing)")
                total = _mul(total, NONNEG)
                break
    for f, u in zip(factors, used):
        if u:
            continue
        s = sign(f, why)
        if s is None:
            return None
        total = _mul(total, s)
    return total


def _quadratic_monomial(t: sp.Expr, variables: Sequence[sp.Symbol]) -> tuple[sp.Expr, tuple[int, int]] | None:
    """``(coefficient, (i, j))`` when ``t = coefficient * v_i * v_j`` with a state-free coefficient."""
    vs = list(variables)
    coeff = sp.Integer(1)
    idx: list[int] = []
    for f in sp.Mul.make_args(t):
        if not (f.free_symbols & set(vs)):
            coeff *= f
            continue
        b, p = f.as_base_exp()
        if b in vs and p.is_Integer and p > 0:
            idx += [vs.index(b)] * int(p)
        else:
            return None
    if len(idx) != 2:
        return None
    return coeff, (min(idx), max(idx))


def _quadratic_form(terms: Sequence[sp.Expr], variables: Sequence[sp.Symbol]) -> tuple[bool, str, list[sp.Expr]]:
    """Whether ``sum(terms) = -(v^T P v)`` with ``P`` positive semidefinite, and the rule text."""
    mons = [_quadratic_monomial(t, variables) for t in terms]
    used = sorted({k for _, ij in mons if ij for k in ij})  # type: ignore[misc]
    v = [variables[k] for k in used]
    n = len(v)
    P = sp.zeros(n, n)
    for coeff, (i, j) in mons:  # type: ignore[misc]
        a, b = used.index(i), used.index(j)
        if a == b:
            P[a, a] -= coeff
        else:
            P[a, b] -= coeff / 2
            P[b, a] -= coeff / 2
    minors = []
    ok = True
    for r in range(1, n + 1):
        for rows in itertools.combinations(range(n), r):
            m = sp.expand(P.extract(list(rows), list(rows)).det())
            minors.append(m)
            s = sign(m, [])
            if s is None or not s <= NONNEG:
                ok = False
    vec = "(" + ", ".join(map(str, v)) + ")"
    text = (
        f"quadratic form -(v^T P v) with v = {vec}, P = {P.tolist()} positive semidefinite: "
        f"its principal minors {minors} are >= 0"
        if ok else f"quadratic form -(v^T P v) with v = {vec}, P = {P.tolist()}: P is not shown positive semidefinite "
        f"(principal minors {minors})"
    )
    return ok, text, minors


@dataclass(frozen=True)
class Decomposition:
    """``V_dot = numerator / denominator`` split into terms, each with its rule."""

    expr: sp.Expr
    numerator: sp.Expr
    denominator: sp.Expr
    denominator_positive: str | None  #: why the denominator is > 0, None if not shown
    terms: tuple[Term, ...]
    proven: bool


def decompose(expr: sp.Expr, variables: Sequence[sp.Symbol]) -> Decomposition:
    """Try to show ``expr <= 0`` at every real value of ``variables`` (and of the gains).

    Parameters
    ----------
    expr : sympy.Expr
        The rate, in the coordinates ``variables``.
    variables : sequence of sympy.Symbol
        The coordinates (used to find the terms of a quadratic form).

    Returns
    -------
    Decomposition
        ``proven`` is True when the denominator is shown > 0 and every term (or the quadratic
        form of the degree-two terms) is shown <= 0.
    """
    e = sp.cancel(sp.together(sp.sympify(expr)))
    num, den = sp.fraction(e)
    den_why: list[str] = []
    sden = sign(den, den_why)
    if sden is None:
        sden = sign(sp.factor(den), den_why)
    if sden == NEG:
        num, den = -num, -den
        sden = POS
    num = sp.expand(num)
    simplified = num / den
    den_ok = sden == POS
    den_why_text = "; ".join(dict.fromkeys(den_why)) if den_ok else None
    if num == 0:
        return Decomposition(
            sp.Integer(0), num, den, den_why_text, (Term(sp.Integer(0), "V_dot = 0 identically", True),), True
        )
    parts = sp.Add.make_args(num)
    covered, ok = _cover(parts, variables)
    if not ok:
        grouped, ok_grouped = _cover(_group_by_monomial(parts, variables), variables)
        if ok_grouped:
            covered, ok = grouped, True
    terms = tuple(Term(t / den, r or "no rule shows this term <= 0", r is not None) for t, r in covered)
    return Decomposition(simplified, num, den, den_why_text, terms, den_ok and ok)


def _cover(parts: Sequence[sp.Expr], variables: Sequence[sp.Symbol]) -> tuple[list[tuple[sp.Expr, str | None]], bool]:
    """Each part with the rule that shows it <= 0 (None if none), the degree-two parts as one
    quadratic form when that covers the rest; and whether every part is covered."""
    shown: list[tuple[sp.Expr, str | None]] = []
    for t in parts:
        why: list[str] = []
        s = sign(t, why)
        ok = s is not None and s <= NONPOS
        shown.append((t, (f"{', '.join(dict.fromkeys(why))} => <= 0" if ok else None)))
    bad = [t for t, r in shown if r is None]
    if not bad:
        return shown, True
    quad = [t for t in parts if _quadratic_monomial(t, variables) is not None]
    if all(t in quad for t in bad):
        ok, text, _ = _quadratic_form(quad, variables)
        if ok:
            return [(t, r) for t, r in shown if t not in quad] + [(sp.Add(*quad), text)], True
    return shown, False


def _group_by_monomial(parts: Sequence[sp.Expr], variables: Sequence[sp.Symbol]) -> list[sp.Expr]:
    """The parts regrouped as ``c(x) * m(x)``, one per monomial ``m`` of the coordinates, so that a
    state-dependent coefficient such as ``-(p1 + 2 p3 cos q)`` of ``dq**2`` is judged as a whole."""
    vs = set(variables)
    groups: dict[sp.Expr, list[sp.Expr]] = {}
    for t in parts:
        mono, coeff = [], []
        for f in sp.Mul.make_args(t):
            b, p = f.as_base_exp()
            (mono if b in vs and p.is_Integer and p > 0 else coeff).append(f)
        groups.setdefault(sp.Mul(*mono), []).append(sp.Mul(*coeff))
    return [sp.Mul(sp.Add(*cs), m) for m, cs in groups.items()]
