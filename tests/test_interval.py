"""Tests of the rigorous interval arithmetic and the branch and bound (lasalle.verify.interval).

Oracles:

* mpmath through SymPy's ``evalf`` at 60 significant digits, an independent arbitrary-precision
  implementation: its error on these formulas is far below ``1e-50 (1 + |v|)``, so an enclosure
  ``[lo, hi]`` must satisfy ``lo - 1e-50 (1 + |v|) <= v <= hi + 1e-50 (1 + |v|)``; anything
  outside is a bug, not rounding;
* NumPy float64 for single functions at points: NumPy's ``exp, log, sin, cos, tan, tanh, sinh,
  cosh, arctan, arcsinh, log1p, sqrt`` are accurate to a few units in the last place (glibc's
  documented maxima are <= 4 ulp), so the float lies within ``4 eps |v| + 4 eps`` of the
  53-bit enclosure (the ``+ 4 eps`` covers ``|v| < 1``, where an ulp of the argument dominates);
* exact rational arithmetic (``fractions.Fraction``) for polynomial counterexamples;
* the two-link arm's level set, computed by hand: on the faces ``dq2 = +-3`` the least V is
  ``(9/2) det M / M11`` at ``q = q_ref``, ``cos q2 = 1`` (``det M / M11`` decreases in ``cos q2``
  on ``(-1, 1]``), i.e. ``27/85``; every other face has a larger minimum.
"""

from __future__ import annotations

import math
import time
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sympy.codegen.cfunctions import log1p as sp_log1p

from lasalle.errors import ParameterError, ShapeError
from lasalle.verify.interval import (
    BranchAndBound,
    Interval,
    IntervalFunction,
    Status,
    certify_level_set,
    enclose,
    enclose_gradient,
    enclose_hessian,
    negative_definite,
    prove_nonpositive,
)
from test_premises import rigid_body, two_link

x, y = sp.symbols("x y", real=True)
EPS = 2.0**-52

#: Deterministic hypothesis runs (a failure is reproducible, never a lucky seed).
DET = settings(derandomize=True, max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def mp(expr, point) -> sp.Float:
    """The oracle: ``expr`` at the exact rational ``point`` by mpmath, 60 digits."""
    return sp.N(expr.xreplace({s: sp.Rational(p.numerator, p.denominator) for s, p in point.items()}), 60)


def encloses(iv: Interval, v: sp.Float) -> bool:
    tol = sp.Float(10) ** -50 * (1 + abs(v))
    lo, hi = iv.bounds()
    return sp.Float(lo, 60) - tol <= v <= sp.Float(hi, 60) + tol


# (SymPy function, NumPy function, domain of the interval ends)
UNARY = [
    (sp.exp, np.exp, (-5, 5)),
    (sp.log, np.log, (1e-3, 50)),
    (sp.sqrt, np.sqrt, (0, 50)),
    (lambda a: sp.log(1 + a), np.log1p, (-0.99, 50)),
    (sp_log1p, np.log1p, (-0.99, 50)),
    (sp.sin, np.sin, (-10, 10)),
    (sp.cos, np.cos, (-10, 10)),
    (sp.tan, np.tan, (-1.5, 1.5)),
    (sp.tanh, np.tanh, (-6, 6)),
    (sp.sinh, np.sinh, (-5, 5)),
    (sp.cosh, np.cosh, (-5, 5)),
    (sp.atan, np.arctan, (-20, 20)),
    (sp.asinh, np.arcsinh, (-20, 20)),
    (sp.Abs, np.abs, (-5, 5)),
    (sp.sign, np.sign, (-5, 5)),
    (lambda a: a**3 - 2 * a**2, lambda a: a**3 - 2 * a**2, (-3, 3)),
    (lambda a: 1 / (1 + a**2), lambda a: 1 / (1 + a**2), (-3, 3)),
    (lambda a: a ** sp.Rational(2, 3), lambda a: np.cbrt(a) ** 2, (0, 8)),
    (lambda a: a * sp.tanh(a), lambda a: a * np.tanh(a), (-4, 4)),
    (lambda a: sp.Piecewise((a**2, a < 1), (2 - a, True)), lambda a: np.where(a < 1, a**2, 2 - a), (-3, 3)),
    (lambda a: sp.Max(a, a**2 - 1), lambda a: np.maximum(a, a**2 - 1), (-3, 3)),
]


#: Grid of the drawn rationals: exact binary fractions with small denominators (SymPy's oracle
#: factors the rationals it raises to fractional powers).
GRID = 2**16


@st.composite
def interval_and_point(draw, lo, hi):
    """A sub-interval ``[a, b]`` of ``[lo, hi]`` (``a < b``, binary rationals) and a point in it."""
    i, j = sorted(draw(st.lists(st.integers(0, GRID), min_size=2, max_size=2, unique=True)))
    t = Fraction(draw(st.integers(0, GRID)), GRID)
    lo_, hi_ = Fraction(lo), Fraction(hi)
    a = lo_ + (hi_ - lo_) * Fraction(i, GRID)
    b = lo_ + (hi_ - lo_) * Fraction(j, GRID)
    return a, b, a + (b - a) * t


@pytest.mark.parametrize("k", range(len(UNARY)))
@DET
@given(data=st.data())
def test_unary_enclosure_contains_the_value_at_every_point(k, data):
    fn, _, (lo, hi) = UNARY[k]
    a, b, p = data.draw(interval_and_point(lo, hi))
    e = fn(x)
    iv = IntervalFunction((x,), [e]).on_box([a], [b])[0]
    assert encloses(iv, mp(e, {x: p}))


#: The entries of UNARY that are one library function (NumPy's few-ulp accuracy applies).
SINGLE = range(15)


@pytest.mark.parametrize("k", SINGLE)
@DET
@given(t=st.floats(0, 1))
def test_point_enclosure_agrees_with_numpy(k, t):
    fn, npfn, (lo, hi) = UNARY[k]
    p = float(lo + (hi - lo) * t)
    if fn is sp.sign and p == 0:
        p = 0.5
    iv = IntervalFunction((x,), [fn(x)]).at_point([p])[0]
    lo_, hi_ = iv.bounds()
    v = float(npfn(np.float64(p)))
    tol = 4 * EPS * abs(v) + 4 * EPS
    assert lo_ - tol <= v <= hi_ + tol
    assert hi_ - lo_ <= 8 * EPS * (1 + abs(v))  # a point enclosure at 53 bits is tight


@st.composite
def sub_box(draw, bounds):
    """A sub-box of ``bounds`` and a point in it (exact binary rationals)."""
    box, point = [], []
    for lo, hi in bounds:
        a, b, p = draw(interval_and_point(lo, hi))
        box.append((a, b))
        point.append(p)
    return box, point


_FORMULAS: dict[str, tuple] = {}


def formulas(name):
    """The raw rate ``grad V . f`` (M^-1, the Coriolis terms and all) and V of a closed loop,
    compiled once."""
    if name not in _FORMULAS:
        X, f, V, _, xs, gains = two_link() if name == "two-link" else rigid_body()
        raw = sum(sp.diff(V, s) * fs for s, fs in zip(X, f))
        subs = {g: sp.Rational(repr(v)) for g, v in gains.items()}
        exprs = [raw.xreplace(subs), V.xreplace(subs)]
        if name == "two-link":
            bounds = [(0.4 - 3, 0.4 + 3), (-3, 3), (-3, 3), (-3, 3)]
        else:
            bounds = [(-1, 1)] * 6
        _FORMULAS[name] = (X, exprs, IntervalFunction(X, exprs), bounds)
    return _FORMULAS[name]


@pytest.mark.parametrize("name", ["two-link", "rigid-body"])
@settings(derandomize=True, max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_closed_loop_rates_enclosed_on_every_sub_box(name, data):
    X, exprs, fn, bounds = formulas(name)
    box, point = data.draw(sub_box(bounds))
    ivs = fn.on_box(*zip(*box))
    at = dict(zip(X, point))
    for e, iv in zip(exprs, ivs):
        assert encloses(iv, mp(e, at))


@DET
@given(data=st.data())
def test_gradient_and_hessian_enclosures(data):
    e = sp.tanh(x) * y**2 - sp.cos(x * y) + sp.log(1 + x**2) / (2 + sp.sin(y))
    box, point = data.draw(sub_box([(-2, 2), (-2, 2)]))
    at = dict(zip((x, y), point))
    G = enclose_gradient(e, (x, y), box)
    H = enclose_hessian(e, (x, y), box)
    for i, s in enumerate((x, y)):
        assert encloses(G[i], mp(sp.diff(e, s), at))
        for j, t in enumerate((x, y)):
            assert encloses(H[i][j], mp(sp.diff(e, s, t), at))


def test_exact_rationals_enter_exactly():
    third = Interval.point(sp.Rational(1, 3))
    assert third.contains(Fraction(1, 3))
    lo, hi = third.bounds()
    assert hi - lo <= 2 * EPS / 3  # the tightest 53-bit enclosure of 1/3 is one ulp wide
    # x - 1/10 at x = 1/10 encloses 0; the float 0.1 enters as its binary value, which is not 1/10
    assert IntervalFunction((x,), [x - sp.Rational(1, 10)]).at_point([Fraction(1, 10)])[0].contains(0)
    f = IntervalFunction((x,), [x - sp.Float(0.1)]).at_point([Fraction(1, 10)], bits=200)[0]
    assert not f.contains(0) and f.contains(Fraction(1, 10) - Fraction(0.1))


def test_exact_zero_endpoints_are_kept():
    """``-x tanh x`` on [0, 1] has the upper bound 0 exactly (a ball would give a tiny positive)."""
    iv = enclose(-x * sp.tanh(x), (x,), [(0, 1)])
    assert iv.hi == 0 and iv.lo < 0
    assert enclose(-(x - y) ** 2, (x, y), [(0, 1), (0, 1)]).hi == 0


def test_domain_errors_give_the_whole_line():
    assert not enclose(sp.log(x), (x,), [(-1, 1)]).finite
    assert not enclose(1 / x, (x,), [(-1, 1)]).finite
    assert not enclose(sp.tan(x), (x,), [(1, 2)]).finite  # pi/2 inside


def test_input_errors():
    with pytest.raises(ParameterError, match="substitute their values first"):
        enclose(x * y, (x,), [(0, 1)])
    with pytest.raises(ParameterError, match="does not support gamma"):
        enclose(sp.gamma(x), (x,), [(1, 2)])
    with pytest.raises(ParameterError, match="lower < upper"):
        enclose(x, (x,), [(1, 1)])
    with pytest.raises(ShapeError, match="one \\(lower, upper\\) pair per state"):
        prove_nonpositive((x, y), -x**2, [(0, 1)], x_star=(0, 0))
    with pytest.raises(ParameterError, match="max_boxes must be an integer >= 1"):
        BranchAndBound(max_boxes=0)


# ---------------------------------------------------------------------------------------------
# Interval matrices
# ---------------------------------------------------------------------------------------------


def _im(rows, rad=0.0):
    return [[Interval.between(Fraction(v) - Fraction(rad), Fraction(v) + Fraction(rad)) for v in r] for r in rows]


def test_negative_definite_tests():
    assert negative_definite(_im([[-2, 1], [1, -2]], 0.1), strict=True)[0]  # Gershgorin
    # Gershgorin fails in row 0 (-1 + 1.2 > 0) but the matrix is definite: det = 0.56, trace = -3
    ok, how = negative_definite(_im([[-1, 1.2], [1.2, -2]], 0.01), strict=True)
    assert ok and "Weyl" in how
    assert negative_definite(_im([[0, 0], [0, -1]]), strict=False)[0]  # semidefinite, zero row dropped
    assert not negative_definite(_im([[0, 0], [0, -1]]), strict=True)[0]
    assert not negative_definite(_im([[-1, 2], [2, -1]]), strict=False)[0]  # eigenvalue +1


@DET
@given(st.lists(st.floats(-3, 3), min_size=6, max_size=6), st.floats(0, 0.5))
def test_negative_definite_is_sound(entries, rad):
    """Whenever the test says "negative definite", every corner matrix of the interval matrix has
    eigenvalues <= 0 (NumPy's eigvalsh is backward stable: eigenvalues within 1e-12 here)."""
    a, b, c, d, e, f = entries
    A = np.array([[a, b, c], [b, d, e], [c, e, f]])
    ok, _ = negative_definite(_im(A.tolist(), rad), strict=True)
    if ok:
        for signs in np.ndindex(2, 2, 2, 2, 2, 2):
            s = (np.array(signs) * 2 - 1) * rad
            E = np.array([[s[0], s[1], s[2]], [s[1], s[3], s[4]], [s[2], s[4], s[5]]])
            assert np.max(np.linalg.eigvalsh(A + E)) < 1e-12


# ---------------------------------------------------------------------------------------------
# Branch and bound
# ---------------------------------------------------------------------------------------------

CUBIC = -(x**2) + x**4  # V_dot of x' = -x + x^3 with V = x^2/2


def test_cubic_rate_proven_on_the_box_where_it_holds():
    r = prove_nonpositive((x,), CUBIC, [(-0.9, 0.9)], x_star=(0,))
    assert r.status is Status.PROVEN and r.unproven == () and r.unproven_fraction == 0
    assert "Hessian" in r.second_order
    s = prove_nonpositive((x,), CUBIC, [(-0.9, 0.9)], x_star=(0,), strict=True)
    assert s.status is Status.PROVEN and s.claim == "V_dot < 0 except at x*"


def test_cubic_rate_refuted_beyond_one():
    r = prove_nonpositive((x,), CUBIC, [(-1.5, 1.5)], x_star=(0,))
    assert r.status is Status.REFUTED
    w = r.counterexample
    v = Fraction(w.exact[0])
    assert abs(v) > 1 and v**4 - v**2 > 0  # exact rational re-check
    assert w.bits == 200 and w.enclosure[0] > 0


def test_deterministic():
    a = prove_nonpositive((x, y), -(x**2) - y**2 + x * y**3, [(-1, 1), (-1, 1)], x_star=(0, 0))
    b = prove_nonpositive((x, y), -(x**2) - y**2 + x * y**3, [(-1, 1), (-1, 1)], x_star=(0, 0))
    assert (a.status, a.boxes, a.depth, a.counterexample) == (b.status, b.boxes, b.depth, b.counterexample)


def test_budget_leaves_the_unproven_part():
    r = prove_nonpositive((x, y), -(x**2) - y**2 + x**2 * y**2, [(-1.2, 1.2), (-1.2, 1.2)], x_star=(0, 0),
                          options=BranchAndBound(max_boxes=5))
    assert r.status is Status.UNKNOWN and r.boxes == 5
    assert r.unproven and 0 < r.unproven_fraction <= 1
    # the box is the decimal [-6/5, 6/5], reported rounded outward to floats (one ulp at most)
    edge = math.nextafter(1.2, math.inf)
    for b in r.unproven:
        assert all(-edge <= lo < hi <= edge for lo, hi in zip(b.lower, b.upper))


def test_equilibrium_off_a_dyadic_grid():
    """x* = 0.4 (2/5 is not a binary number): the shift makes it the exact origin."""
    r = prove_nonpositive((x,), -(x - sp.Rational(2, 5)) * sp.tanh(x - sp.Rational(2, 5)), [(-1, 2)],
                          x_star=(0.4,), strict=True)
    assert r.status is Status.PROVEN


def test_rates_positive_next_to_the_equilibrium_are_refuted():
    # a non-zero gradient at x*: V_dot > 0 along it
    r = prove_nonpositive((x, y), -(x**2) + y, [(-1, 1), (-1, 1)], x_star=(0, 0))
    assert r.status is Status.REFUTED and "next to x*" in r.reason
    a, b = (Fraction(s) for s in r.counterexample.exact)
    assert -(a**2) + b > 0
    # zero gradient, indefinite Hessian: found by the midpoint samples
    r = prove_nonpositive((x, y), -(x**2) + 3 * x * y, [(-1, 1), (-1, 1)], x_star=(0, 0))
    assert r.status is Status.REFUTED
    a, b = (Fraction(s) for s in r.counterexample.exact)
    assert -(a**2) + 3 * a * b > 0


def test_two_link_rate_on_the_projection():
    X, _, _, V_dot, xs, gains = two_link()
    box = [(0.4 - math.pi, 0.4 + math.pi), (-math.pi, math.pi), (-3, 3), (-3, 3)]
    t = time.perf_counter()
    r = prove_nonpositive(X, V_dot, box, x_star=xs, values=gains)
    assert time.perf_counter() - t < 5
    assert r.status is Status.PROVEN and r.variables == ("dq1", "dq2") and "projection" in r.reason
    # strictly negative it is not: V_dot = 0 on the whole plane dq = 0
    s = prove_nonpositive(X, V_dot, box, x_star=xs, values=gains, strict=True)
    assert s.status is Status.REFUTED and s.counterexample.enclosure == (0.0, 0.0)
    assert s.counterexample.x[2:] == (0.0, 0.0) and s.counterexample.x[0] != 0.4


# ---------------------------------------------------------------------------------------------
# Level sets
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("strict", [False, True])
def test_cubic_level_set(strict):
    r = certify_level_set((x,), x**2 / 2, CUBIC, [(-1.5, 1.5)], x_star=(0,), strict=strict)
    assert r.status is Status.PROVEN and r.limited_by == "violation"
    assert 0.5 * (1 - 1e-3) <= r.c < 0.5 <= r.c_upper  # rel_tol = 1e-3
    v = Fraction(r.witness.exact[0])
    assert abs(v) > 1 and v**4 - v**2 > 0


def test_two_link_level_set_limited_by_the_box():
    X, _, V, V_dot, xs, gains = two_link()
    box = [(0.4 - math.pi, 0.4 + math.pi), (-math.pi, math.pi), (-3, 3), (-3, 3)]
    r = certify_level_set(X, V, V_dot, box, x_star=xs, values=gains, rel_tol=1e-2)
    exact = 27 / 85
    assert r.status is Status.PROVEN and r.limited_by == "box"
    assert exact * (1 - 1e-2) <= r.c < exact <= r.c_upper * (1 + 1e-15)
    # the strict claim fails at dq = 0, q != q_ref: LaSalle's step is needed
    s = certify_level_set(X, V, V_dot, box, x_star=xs, values=gains, strict=True)
    assert s.status is Status.REFUTED and s.c == 0


def test_level_set_needs_the_equilibrium_inside():
    r = certify_level_set((x,), x**2, -(x**2), [(0.5, 1)], x_star=(0,))
    assert r.status is Status.UNKNOWN and r.c == 0 and "interior" in r.reason
