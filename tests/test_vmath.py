"""``lasalle.vmath``: error bounds in ulps, special values and vectorisation of the compiled maths.

Oracles:

* long double (x87, 64-bit significand) evaluations of NumPy's ufuncs: the platform's ``sinl``,
  ``expl``, ... are within one long-double ulp, i.e. 2^-11 double ulp, so a double result's
  error in ulps is known to within ``REF_SLACK``.  10^6 points per range, fixed seeds.  Where
  ``long double`` is just ``double`` (MSVC, Apple arm64) NumPy's float64 result is the
  reference instead, with ``NUMPY_SLACK`` ulps for its own error.
* NumPy's float64 functions (the platform libm) on the same points, to the bound plus
  ``NUMPY_SLACK``: glibc documents at most 2 ulp for every function tested here on x86-64
  (``libm-test-ulps``), usually 1.
* mpmath at 160 bits on 10^4 points of each function (spread over its ranges), plus the
  doubles closest to multiples of pi/2 (continued fractions of 2^e 2/pi), where the trig
  argument reduction is hardest.

Error is ``|computed - exact| / ulp(exact)`` with ``ulp(v) = 2^(floor(log2 |v|) - 52)``, at
least 2^-1074.  The bound asserted for each function is the one derived for its method in
``BOUND`` below, not the largest error seen (those are listed in the module docstring of
``lasalle.vmath``).

Special values (NaN, +-inf, +-0, subnormals, overflow thresholds) must equal NumPy's bit for bit
(sign of zero included) or both be NaN.  Vectorisation is checked in the machine code: a loop
over arrays calling the functions compiles to packed-double AVX instructions on ymm registers
and to no call at all.
"""

from __future__ import annotations

import functools
import math
import re
import types
import zlib

import mpmath
import numpy as np
import pytest
from numba import njit

from lasalle import vmath as vm

N = 1_000_000
#: How lasalle's lane kernel compiles: the caller's flags apply to the inlined vmath code.
JIT = dict(fastmath={"contract"}, error_model="numpy")

LONG = np.finfo(np.longdouble).nmant >= 63
#: Uncertainty of the long-double reference, in double ulps: its own error (one long-double ulp,
#: 2^-11 double ulp) plus the rounding of ``computed - reference`` in long double.
REF_SLACK = 2.0**-9
#: NumPy's float64 libm is within 2 ulp of the exact result for these functions (glibc).
NUMPY_SLACK = 2.0

# Bounds [ulp of the exact result] and where they come from.  "fdlibm" bounds are the < 1 ulp
# its authors state for k_sin.c, k_cos.c, e_log.c, s_log1p.c (as in musl); our branchless
# versions compute the same operations.  Chains of roundings are bounded by adding the
# relative errors of the steps: a result within u ulp has relative error < u 2^-52, and a
# relative error r is below r 2^53 ulp.
BOUND = {
    # fdlibm kernels (< 1 ulp); the 3-part reduction adds < 2^-15 ulp for |x| <= TRIG_MAX:
    # absolute error < |k| 2^-158.3 against |x - k pi/2| >= 2^-60.5 (test_reduction_lower_bound).
    "sin": 1.0,
    "cos": 1.0,
    # sin and cos (relative error < 2^-52 each) and a division (2^-53): < 5 2^-53.
    "tan": 5.0,
    # 0.5 (rounding of 1 + r + q) + 0.02 (the polynomial: 3e-3 2^-53 relative, and its
    # evaluation: |q| < 0.07 with a few roundings) + 2^-100 (reduction); the scaling by 2^k is
    # exact.  A subnormal result rounds once more: +0.5.
    "exp": 1.0,
    "exp_subnormal": 1.5,
    # same terms; the two-sum keeps 1 - 2^-k exact, so one final rounding: 0.5 + 0.1 + slack.
    "expm1": 1.0,
    "log": 1.0,
    "log1p": 1.0,
    # |x| >= 0.625: E = e^{2|x|} (1 ulp, 2 2^-53 relative), E + 1 and 2/(E+1) rounded (2^-53
    # each): 4 2^-53 relative on a term <= 0.45 of a result >= 0.55: 1.6 ulp, + 0.5 for 1 - q.
    # |x| < 0.625: Cephes' rational form, 0.5 + 0.11 * (its evaluation, < 6 2^-53): 1.2 ulp.
    "tanh": 2.5,
    # |x| < 1: t = expm1 (1 ulp), u = t/(t+1) and 2t - t u: sensitivity <= 1.46 to t, three
    # roundings weighted <= 0.46, final rounding: < 3.  |x| >= 1: t + u, u < t: < 2.5.
    "sinh": 3.0,
    # h = e^|x|/2 (1 ulp), 0.25/h <= h/4 (two roundings), the sum rounded: 1 + 0.25 + 0.5 ...
    "cosh": 2.0,
    # Cephes rational (2.6e-18 relative on its range) + the reduction's quotient (0.5) and the
    # sum with the constant (0.5) and final rounding: < 2.
    "arctan": 2.0,
    # min/max quotient (2^-53 relative, sensitivity <= 1), the arctan kernel (2 ulp), pi/2 - a
    # and pi - a (errors of a shrink, the constants' tails are added): < 3.
    "arctan2": 3.0,
    "sqrt": 0.5,  # IEEE-754: correctly rounded
}


# ---------------------------------------------------------------------------------------------
# Compiled loops over arrays: the functions are globals of the loop, as in a formula (a
# function passed as an argument would not be inlined at Numba-IR level).
# ---------------------------------------------------------------------------------------------
@functools.cache
def loop1(name: str, fastmath=frozenset({"contract"})):
    f = getattr(vm, name)

    @njit(fastmath=set(fastmath) or False, error_model="numpy")
    def loop(a, out):
        for i in range(a.shape[0]):
            out[i] = f(a[i])

    return loop


@functools.cache
def loop2(name: str):
    f = getattr(vm, name)

    @njit(**JIT)
    def loop(a, b, out):
        for i in range(a.shape[0]):
            out[i] = f(a[i], b[i])

    return loop


@njit(**JIT)
def _sincos_loop(a, s, c):
    for i in range(a.shape[0]):
        s[i], c[i] = vm.sincos(a[i])


def apply(name: str, *args: np.ndarray, fastmath=frozenset({"contract"})) -> np.ndarray:
    args = tuple(np.ascontiguousarray(a, dtype=np.float64) for a in args)
    out = np.empty_like(args[0])
    if len(args) == 1:
        loop1(name, fastmath)(args[0], out)
    else:
        loop2(name)(*args, out)
    return out


# ---------------------------------------------------------------------------------------------
# Error in ulps
# ---------------------------------------------------------------------------------------------
def ulp_error(got: np.ndarray, exact) -> np.ndarray:
    """``|got - exact| / ulp(exact)``; 0 where both are the same non-finite value, inf where
    only one is finite or NaN."""
    ref = np.asarray(exact, dtype=np.longdouble)
    _, ex = np.frexp(ref)
    ulp = np.ldexp(np.ones_like(ref), np.maximum(ex.astype(np.int64) - 53, -1074))
    with np.errstate(all="ignore"):
        err = np.abs(got.astype(np.longdouble) - ref) / ulp
    both = (np.isnan(ref) & np.isnan(got)) | (ref == got)
    err = np.where(np.isfinite(ref) & np.isfinite(got), err, np.where(both, 0.0, np.inf))
    return err.astype(np.float64)


def reference(name: str, *args: np.ndarray) -> tuple[np.ndarray, float]:
    """Reference values and their uncertainty in ulps."""
    f = getattr(np, name)
    with np.errstate(all="ignore"):
        if LONG:
            return f(*(a.astype(np.longdouble) for a in args)), REF_SLACK
        return f(*args), NUMPY_SLACK


# ---------------------------------------------------------------------------------------------
# Ranges: 10^6 points each, seeded by name
# ---------------------------------------------------------------------------------------------
def _rng(label: str) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(label.encode()))


def U(lo: float, hi: float):
    return lambda rng: rng.uniform(lo, hi, N)


def LOG(lo: float, hi: float, signed: bool = True):
    """|x| = 2^u with u uniform in [lo, hi]."""

    def draw(rng):
        x = np.exp2(rng.uniform(lo, hi, N))
        return x * rng.choice([-1.0, 1.0], N) if signed else x

    return draw


TRIG = {
    "|x| < 1": U(-1, 1),
    "|x| < 100": U(-100, 100),
    "|x| < 1e5": U(-1e5, 1e5),
    "1e5 < |x| < TRIG_MAX": LOG(16.6, 40),
    "subnormal to 1": LOG(-1074, 0),
}
RANGES = {
    "sin": TRIG,
    "cos": TRIG,
    "tan": TRIG,
    "exp": {
        "|x| < 1": U(-1, 1),
        "[-700, 709.78]": U(-700, 709.78),
        "near overflow": U(708, 709.78),
        "tiny": LOG(-1074, -1),
    },
    "expm1": {
        "tiny": LOG(-60, -1),
        "|x| < 1": U(-1, 1),
        "[-40, 709.78]": U(-40, 709.78),
        "[-745, -30]": U(-745, -30),
    },
    "log": {
        "[0.5, 2]": U(0.5, 2),
        "1 +- 1e-6": U(1 - 1e-6, 1 + 1e-6),
        "all normals": LOG(-1022, 1023.99, signed=False),
        "subnormals": LOG(-1074, -1022, signed=False),
    },
    "log1p": {
        "tiny": LOG(-60, -1),
        "[-0.999, 1]": U(-0.999, 1),
        "near -1": U(-1, -0.9),
        "large": LOG(-1, 1023.99, signed=False),
    },
    "tanh": {"|x| < 0.625": U(-0.625, 0.625), "|x| < 5": U(-5, 5), "|x| < 25": U(-25, 25), "tiny": LOG(-60, -1)},
    "sinh": {"|x| < 1": U(-1, 1), "|x| < 22": U(-22, 22), "|x| < 710.47": U(-710.47, 710.47), "tiny": LOG(-60, -1)},
    "cosh": {"|x| < 1": U(-1, 1), "|x| < 22": U(-22, 22), "|x| < 710.47": U(-710.47, 710.47)},
    "arctan": {
        "|x| < 1": U(-1, 1),
        "|x| < 100": U(-100, 100),
        "2^-60 .. 2^60": LOG(-60, 60),
        "all doubles": LOG(-1074, 1023.99),
    },
    "sqrt": {"[0, 4]": U(0, 4), "all doubles": LOG(-1074, 1023.99, signed=False)},
}
RANGES2 = {
    "unit square": (U(-1, 1), U(-1, 1)),
    "2^-60 .. 2^60": (LOG(-60, 60), LOG(-60, 60)),
    "all doubles": (LOG(-1074, 1023.99), LOG(-1074, 1023.99)),
}
CASES = [(f, r) for f, rs in RANGES.items() for r in rs]


def bound(name: str, label: str) -> float:
    if name == "exp" and label == "tiny":
        return BOUND["exp"]
    return BOUND[name]


@pytest.mark.parametrize(("name", "label"), CASES, ids=[f"{f}-{r}" for f, r in CASES])
def test_ulp_bound(name, label):
    x = RANGES[name][label](_rng(f"{name} {label}"))
    got = apply(name, x)
    exact, slack = reference(name, x)
    err = ulp_error(got, exact)
    i = int(np.argmax(err))
    assert err[i] <= bound(name, label) + slack, f"{name}({x[i]!r}) = {got[i]!r}: {err[i]:.3f} ulp"
    # NumPy's own float64 result, as an independent oracle.
    with np.errstate(all="ignore"):
        d = ulp_error(got, getattr(np, name)(x))
    j = int(np.argmax(d))
    assert d[j] <= bound(name, label) + NUMPY_SLACK + slack, f"{name}({x[j]!r}) differs from NumPy by {d[j]:.3f} ulp"


def test_exp_subnormal_results():
    x = U(-745.13, -708.4)(_rng("exp subnormal results"))
    exact, slack = reference("exp", x)
    err = ulp_error(apply("exp", x), exact)
    assert err.max() <= BOUND["exp_subnormal"] + slack


@pytest.mark.parametrize("label", list(RANGES2))
def test_arctan2_ulp_bound(label):
    ys, xs = RANGES2[label]
    y, x = ys(_rng(f"arctan2 y {label}")), xs(_rng(f"arctan2 x {label}"))
    got = apply("arctan2", y, x)
    exact, slack = reference("arctan2", y, x)
    err = ulp_error(got, exact)
    i = int(np.argmax(err))
    assert err[i] <= BOUND["arctan2"] + slack, f"arctan2({y[i]!r}, {x[i]!r}): {err[i]:.3f} ulp"


def test_sincos_is_sin_and_cos():
    x = np.concatenate([U(-1e5, 1e5)(_rng("sincos")), LOG(-1074, 40)(_rng("sincos log"))])
    s, c = np.empty_like(x), np.empty_like(x)
    _sincos_loop(x, s, c)
    np.testing.assert_array_equal(s, apply("sin", x))
    np.testing.assert_array_equal(c, apply("cos", x))


@njit(error_model="numpy")  # no fast-math flag at all
def _uncontracted(x, out):
    for i in range(x.shape[0]):
        out[i, 0] = vm.sin(x[i])
        out[i, 1] = vm.expm1(x[i])
        out[i, 2] = vm.log1p(x[i])
        out[i, 3] = vm.tanh(x[i])


def test_bound_without_contraction():
    """The bounds hold when the caller compiles without the ``contract`` flag: the
    exactness-critical steps (reductions, two-sums, 2^k) are intrinsics that no flag changes."""
    x = U(-1, 1)(_rng("uncontracted"))[: N // 10]
    out = np.empty((x.size, 4))
    _uncontracted(x, out)
    for j, name in enumerate(["sin", "expm1", "log1p", "tanh"]):
        exact, slack = reference(name, x)
        assert ulp_error(out[:, j], exact).max() <= BOUND[name] + slack, name


# ---------------------------------------------------------------------------------------------
# mpmath
# ---------------------------------------------------------------------------------------------
MP = {
    "sin": mpmath.sin, "cos": mpmath.cos, "tan": mpmath.tan, "exp": mpmath.exp, "expm1": mpmath.expm1,
    "log": mpmath.log, "log1p": mpmath.log1p, "tanh": mpmath.tanh, "sinh": mpmath.sinh, "cosh": mpmath.cosh,
    "arctan": mpmath.atan, "sqrt": mpmath.sqrt,
}


def mp_exact(f, *args) -> np.ndarray:
    """``f`` at 160 bits, rounded to long double (enough to measure ulps to 2^-10)."""
    out = np.empty(len(args[0]), dtype=np.longdouble)
    with mpmath.workprec(160):
        for i, a in enumerate(zip(*args)):
            v = f(*(mpmath.mpf(float(t)) for t in a))
            out[i] = np.longdouble(mpmath.nstr(v, 25, strip_zeros=False)) if mpmath.isfinite(v) else float(v)
    return out


@pytest.mark.parametrize("name", list(MP))
def test_ulp_bound_against_mpmath(name):
    ranges = RANGES[name]
    per = 10_000 // len(ranges)
    x = np.concatenate([draw(_rng(f"{name} {label}"))[:per] for label, draw in ranges.items()])
    err = ulp_error(apply(name, x), mp_exact(MP[name], x))
    i = int(np.argmax(err))
    assert err[i] <= bound(name, "") + REF_SLACK, f"{name}({x[i]!r}): {err[i]:.3f} ulp against mpmath"


def test_arctan2_against_mpmath():
    y = np.concatenate([ys(_rng(f"arctan2 y {k}"))[:3334] for k, (ys, _) in RANGES2.items()])
    x = np.concatenate([xs(_rng(f"arctan2 x {k}"))[:3334] for k, (_, xs) in RANGES2.items()])
    err = ulp_error(apply("arctan2", y, x), mp_exact(mpmath.atan2, y, x))
    assert err.max() <= BOUND["arctan2"] + REF_SLACK


def near_multiples_of_pio2(max_exponent: int) -> np.ndarray:
    """Doubles closest to a multiple of pi/2 below ``2^(max_exponent + 1)``.

    For each binade 2^e, the doubles are ``m 2^(e-52)``, ``m < 2^53``; ``|m 2^(e-52) 2/pi - k|``
    is smallest at the convergent denominators ``m`` of ``2^(e-52) 2/pi`` (best
    approximations), so those ``m`` give every binade's hardest case.
    """
    out = []
    with mpmath.workprec(600):
        two_over_pi = 2 / mpmath.pi
        for e in range(-1, max_exponent + 1):
            g = mpmath.mpf(2) ** (e - 52) * two_over_pi
            g -= mpmath.floor(g)
            p0, q0, p1, q1 = 0, 1, 1, 0
            t = g
            while True:
                a = int(mpmath.floor(t))
                p0, q0, p1, q1 = p1, q1, a * p1 + p0, a * q1 + q0
                if q1 >= 2**53:
                    break
                if q1 > 0:
                    out.append(math.ldexp(q1, e - 52))
                if t == a:
                    break
                t = 1 / (t - a)
    x = np.unique(np.array(out))
    return x[(x > 0) & (x <= vm.TRIG_MAX)]


def test_reduction_lower_bound():
    """|x - k pi/2| >= 2^-60.5 for every double up to TRIG_MAX: the premise of the sin/cos bound."""
    x = near_multiples_of_pio2(40)
    with mpmath.workprec(600):
        r = [abs(mpmath.mpf(float(v)) - mpmath.nint(mpmath.mpf(float(v)) * 2 / mpmath.pi) * mpmath.pi / 2) for v in x]
    assert float(mpmath.log(min(r), 2)) >= -60.5


@pytest.mark.parametrize("name", ["sin", "cos", "tan"])
def test_trig_hard_cases(name):
    """Arguments closest to multiples of pi/2 (the reduction's worst cases), with +- signs."""
    x = near_multiples_of_pio2(40)
    x = np.concatenate([x, -x, np.nextafter(x, np.inf), np.nextafter(x, 0)])
    x = x[np.abs(x) <= vm.TRIG_MAX]
    err = ulp_error(apply(name, x), mp_exact(MP[name], x))
    i = int(np.argmax(err))
    assert err[i] <= BOUND[name] + REF_SLACK, f"{name}({x[i]!r}): {err[i]:.3f} ulp"


def test_trig_beyond_range_is_nan():
    """Beyond TRIG_MAX the reduction would need Payne-Hanek: NaN, which the simulator reports
    as a diverged run (NumPy returns a number there; this is the one documented difference)."""
    x = np.array([np.nextafter(vm.TRIG_MAX, np.inf), -2.0**41, 1e15, 1e300, -1.7976931348623157e308])
    for name in ("sin", "cos", "tan"):
        assert np.all(np.isnan(apply(name, x))), name
    assert np.all(np.isfinite(apply("sin", np.array([vm.TRIG_MAX, -vm.TRIG_MAX]))))


# ---------------------------------------------------------------------------------------------
# Special values: bit for bit as NumPy
# ---------------------------------------------------------------------------------------------
TINY = [5e-324, 1e-320, 2.2250738585072014e-308, 1e-300, 1e-20, 2.0**-30]
SPECIALS = [math.nan, math.inf, -math.inf, 0.0, -0.0] + TINY + [-t for t in TINY]
EXTRA = {
    "exp": [709.79, 710.0, 1e300, -745.14, -745.2, -746.0, -1e300],
    "expm1": [709.79, 710.0, 1e300, -40.0, -50.0, -745.2, -1e300],
    "log": [1.0, -1.0, -1e-300, -math.inf],
    "log1p": [-1.0, -1.5, -2.0, -math.inf, 1e300],
    "tanh": [19.1, -19.1, 20.0, -25.0, 1e300, -1e300],
    "sinh": [710.48, -710.48, 711.0, -1e300],
    "cosh": [710.48, -710.48, 711.0, 1e300],
    "arctan": [1e300, -1e300],
    "sqrt": [-1.0, -1e-320, 4.0, 1e300],
}
EXACT_NAMES = ["sin", "cos", "tan", "exp", "expm1", "log", "log1p", "tanh", "sinh", "cosh", "arctan", "sqrt"]


def _same(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    """Equal bit for bit (sign of zero included), or both NaN."""
    return (np.isnan(got) & np.isnan(want)) | ((got == want) & (np.signbit(got) == np.signbit(want)))


def _no_exact_value(name: str, x: np.ndarray) -> np.ndarray:
    """Inputs in SPECIALS whose result is not an exact value (log of a subnormal, ...)."""
    if name == "log":
        return (x != 0) & (np.abs(x) < np.inf) & (x > 0) & (x != 1.0)
    if name == "sqrt":
        return (x > 0) & (x < np.inf) & (x != 4.0)
    return np.zeros_like(x, dtype=bool)


@pytest.mark.parametrize("name", EXACT_NAMES)
def test_special_values(name):
    x = np.array(SPECIALS + EXTRA.get(name, []))
    x = x[~_no_exact_value(name, x)]
    got = apply(name, x)
    with np.errstate(all="ignore"):
        want = getattr(np, name)(x)
    bad = ~_same(got, want)
    assert not bad.any(), [(v, g, w) for v, g, w in zip(x[bad], got[bad], want[bad])]


def test_arctan2_special_values():
    """C99 Annex F's table (NumPy's): signed zeros, infinities, NaN."""
    v = [0.0, -0.0, 1.0, -1.0, 5e-324, -5e-324, 1e300, -1e300, math.inf, -math.inf, math.nan]
    y, x = (a.ravel() for a in np.meshgrid(v, v))
    got = apply("arctan2", y, x)
    want = np.arctan2(y, x)
    finite_ratio = np.isfinite(y) & np.isfinite(x) & (y != 0) & (x != 0)
    bad = ~_same(got, want) & ~finite_ratio  # ordinary values are covered by the ulp tests
    assert not bad.any(), [(a, b, g, w) for a, b, g, w in zip(y[bad], x[bad], got[bad], want[bad])]
    err = ulp_error(got[finite_ratio], np.arctan2(y[finite_ratio].astype(np.longdouble), x[finite_ratio]))
    assert err.max() <= BOUND["arctan2"] + REF_SLACK


HELPERS1 = ["fabs", "abs", "absolute", "sign", "square", "floor", "ceil", "trunc", "rint", "deg2rad", "rad2deg"]
HELPERS2 = ["minimum", "maximum", "fmin", "fmax", "copysign"]
GRID = np.array(SPECIALS + [0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 1.0, -1.0, 3.7, -3.7, 1e300, -1e300, 2.0**52 + 1])


@pytest.mark.parametrize("name", HELPERS1)
def test_helpers_equal_numpy(name):
    got = apply(name, GRID)
    with np.errstate(all="ignore"):
        want = getattr(np, name)(GRID)
    assert _same(got, want).all(), list(zip(GRID, got, want))


@pytest.mark.parametrize("name", HELPERS2)
def test_binary_helpers_equal_numpy(name):
    a, b = (g.ravel() for g in np.meshgrid(GRID, GRID))
    got = apply(name, a, b)
    want = getattr(np, name)(a, b)
    assert _same(got, want).all()


def test_predicates_and_where():
    @njit(**JIT)
    def preds(x, out):
        for i in range(x.shape[0]):
            out[i, 0] = vm.isnan(x[i])
            out[i, 1] = vm.isinf(x[i])
            out[i, 2] = vm.isfinite(x[i])
            out[i, 3] = vm.where(x[i] > 0.0, 1.0, -1.0)
            out[i, 4] = vm.clip(x[i], -1.0, 1.0)

    out = np.empty((GRID.size, 5))
    preds(GRID, out)
    np.testing.assert_array_equal(out[:, 0], np.isnan(GRID))
    np.testing.assert_array_equal(out[:, 1], np.isinf(GRID))
    np.testing.assert_array_equal(out[:, 2], np.isfinite(GRID))
    np.testing.assert_array_equal(out[:, 3], np.where(GRID > 0, 1.0, -1.0))
    assert _same(out[:, 4], np.clip(GRID, -1.0, 1.0)).all()


FALLBACKS = ["arcsin", "arccos", "arcsinh", "arccosh", "arctanh", "exp2", "log2", "log10", "cbrt"]


#: The C library's name of each fallback (what Numba's ``np.<name>`` on a scalar calls).
LIBM = {"arcsin": "asin", "arccos": "acos", "arcsinh": "asinh", "arccosh": "acosh", "arctanh": "atanh",
        "exp2": "exp2", "log2": "log2", "log10": "log10", "cbrt": "cbrt"}


def _libm(name: str):
    import ctypes
    import ctypes.util

    f = getattr(ctypes.CDLL(ctypes.util.find_library("m")), LIBM[name])
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double]
    return np.vectorize(f, otypes=[np.float64])


@pytest.mark.parametrize("name", FALLBACKS)
def test_fallbacks_are_numpys(name):
    """The fallbacks are NumPy's functions as Numba compiles them: the C library's, bit for bit.
    NumPy's own ufuncs on arrays may take SIMD code instead (with AVX-512, its SVML-derived
    arcsin, arcsinh, arctanh, cbrt ... on Zen 4 here): those agree within 4 ulps, the bound
    NumPy states for them (measured here: 1 ulp at most)."""
    x = np.array(SPECIALS + [0.3, -0.7, 1.0, 1.5, 10.0, 1e10])
    with np.errstate(all="ignore"):
        got = apply(name, x)
        assert _same(got, _libm(name)(x)).all()
        want = getattr(np, name)(x)
    finite = np.isfinite(want)
    assert _same(got[~finite], want[~finite]).all()
    assert (np.abs(got[finite] - want[finite]) <= 4 * np.spacing(np.abs(want[finite]))).all()


def test_binary_fallbacks_are_numpys():
    bases = [0.0, -0.0, 0.5, 2.0, -2.0, 3.0, math.inf, math.nan]
    a, b = (g.ravel() for g in np.meshgrid(bases, [0.0, 0.5, -1.5, 2.0, math.nan]))
    with np.errstate(all="ignore"):
        assert _same(apply("power", a, b), np.power(a, b)).all()
        assert _same(apply("hypot", a, b), np.hypot(a, b)).all()


# ---------------------------------------------------------------------------------------------
# A drop-in ``np`` for formulas
# ---------------------------------------------------------------------------------------------
def _formula(q1, q2, dq):
    """A formula in lasalle's style: ``np.<name>`` calls and constants."""
    c = np.cos(q1 + q2) * np.float64(2.0)
    return c * np.sin(q2) - np.tanh(dq) * np.pi + np.sqrt(np.abs(q1))


def test_module_replaces_np_in_a_formula():
    rebound = types.FunctionType(_formula.__code__, {**_formula.__globals__, "np": vm}, "rebound")
    compiled = njit(**JIT)(rebound)
    for args in [(0.4, -1.3, 0.2), (3.0, 2.0, -5.0), (-0.0, 0.0, 0.0), (1e5, -7.5, 30.0)]:
        assert compiled(*args) == pytest.approx(_formula(*args), rel=1e-14, abs=1e-14)


def test_every_public_name_exists():
    missing = [n for n in vm.__all__ if not hasattr(vm, n)]
    assert not missing
    for n in ("sin", "cos", "tanh", "exp", "log", "log1p", "sqrt", "arctan2", "pi", "e", "float64"):
        assert n in vm.__all__


def test_constants_are_exact_splits():
    """The reduction constants are the leading parts of pi/2, 2/pi and ln 2 (mpmath, 400 bits)."""
    with mpmath.workprec(400):
        pio2 = mpmath.pi / 2
        assert vm._PIO2_1 == float(pio2)
        assert vm._PIO2_2 == float(pio2 - vm._PIO2_1)
        assert vm._PIO2_3 == float(pio2 - vm._PIO2_1 - vm._PIO2_2)
        assert abs(pio2 - vm._PIO2_1 - vm._PIO2_2 - vm._PIO2_3) < mpmath.mpf(2) ** -163
        assert vm._TWO_OVER_PI == float(2 / mpmath.pi)
        ln2 = mpmath.log(2)
        assert vm._LN2_HI == float(ln2) and vm._LN2_LO == float(ln2 - vm._LN2_HI)
        assert vm._INV_LN2 == float(1 / ln2)


# ---------------------------------------------------------------------------------------------
# Vectorisation in the machine code
# ---------------------------------------------------------------------------------------------
def _host_has_avx2() -> bool:
    from llvmlite import binding as ll
    from numba.core import config

    if config.CPU_NAME or config.CPU_FEATURES:  # Numba told to compile for another CPU
        return False
    f = ll.get_host_cpu_features()
    return bool(f.get("avx2") and f.get("fma"))


needs_avx2 = pytest.mark.skipif(
    not _host_has_avx2(),
    reason="host CPU has no AVX2 + FMA (or NUMBA_CPU_NAME/FEATURES is set): no 4-wide packed code to look for",
)


def loop_body(dispatcher) -> str:
    """Assembly of the compiled function itself (not its CPython wrapper)."""
    asm = dispatcher.inspect_asm(dispatcher.signatures[0])
    labels = [m for m in re.finditer(r"^(_ZN\S+):", asm, re.M)
              if "cpython" not in m.group(1) and "NumbaEnv" not in m.group(1)]
    start = labels[0].end()
    end = asm.find(".Lfunc_end", start)
    return asm[start:end]


#: A packed arithmetic instruction on 256- or 512-bit registers (``fabs`` is an ``vandps`` on
#: doubles).  With AVX-512 (W = 8; Zen 4 here, znver4) LLVM uses zmm registers and no ymm at all.
PACKED = re.compile(
    r"\bv(?:fn?m(?:add|sub)\d+|mul|add|sub|div|sqrt|round|blendv|cmp\w*|and|andn|or|xor|max|min|rndscale)p[sd]\s"
    r"[^\n]*%[yz]mm"
)
VECTORISED = ["sin", "cos", "tan", "exp", "expm1", "log", "log1p", "tanh", "sinh", "cosh", "arctan", "sqrt",
              "fabs", "sign", "floor", "rint"]


@needs_avx2
def test_lane_loop_vectorises():
    """The issue's check: sin * tanh over lanes becomes packed FMA code with no libm call."""

    @njit(**JIT)
    def lanes(a, b, out):
        for lane in range(a.shape[0]):
            out[lane] = vm.sin(a[lane]) * vm.tanh(b[lane])

    a = np.linspace(-3, 3, 64)
    out = np.empty_like(a)
    lanes(a, a, out)
    body = loop_body(lanes)
    assert re.search(r"vfn?m(add|sub)\d+pd\s[^\n]*%[yz]mm", body), "no packed FMA on ymm/zmm registers"
    assert re.search(r"vmulpd\s[^\n]*%[yz]mm", body), "no packed multiply on ymm/zmm registers"
    assert not re.search(r"\bcall", body), "a call is left in the loop: " + str(re.findall(r"call\w*\s+\S+", body))
    assert not re.search(r"\$(sin|tanh|exp|cos)\b", body)
    np.testing.assert_allclose(out, np.sin(a) * np.tanh(a), rtol=4e-16, atol=0)


@needs_avx2
@pytest.mark.parametrize("name", VECTORISED)
def test_function_vectorises(name):
    x = np.linspace(0.1, 3.0, 64)
    apply(name, x)
    body = loop_body(loop1(name, frozenset({"contract"})))
    assert PACKED.search(body), f"{name}: no packed-double ymm/zmm instruction"
    assert not re.search(r"\bcall", body), f"{name}: a call is left in the loop"


@needs_avx2
def test_arctan2_vectorises():
    x = np.linspace(-3.0, 3.0, 64)
    apply("arctan2", x, x[::-1].copy())
    body = loop_body(loop2("arctan2"))
    assert PACKED.search(body) and not re.search(r"\bcall", body)


# ---------------------------------------------------------------------------------------------
# lanes()
# ---------------------------------------------------------------------------------------------
def test_lanes_is_a_vector_width():
    assert vm.lanes() in (1, 2, 4, 8)


@pytest.mark.parametrize(
    ("features", "width"),
    [("+avx512f,+avx2,+avx,+sse2", 8), ("-avx512f,+avx2,+avx,+sse2", 4), ("+avx,+sse2", 4), ("+sse2", 2),
     ("+neon", 2), ("-sse2", 1)],
)
def test_lanes_follows_numba_cpu_features(monkeypatch, features, width):
    from numba.core import config

    monkeypatch.setattr(config, "CPU_FEATURES", features)
    assert vm.lanes() == width


def test_step_size_power_bound():
    """The step controller's ``err ** (-1/5)`` (``sim/_kernel._error_power``, vmath ``exp`` of
    ``log``) against the same power in long double (``numpy.power`` on ``np.longdouble``, 64-bit
    mantissa): within 8 ulps on 10^6 log-uniform errors in [1e-12, 3] (observed max 7.53:
    ``log``'s 1 ulp, ``exp``'s 1 ulp and the rounding of the product, which ``exp`` turns into a
    relative error of ``|log(err) / 5| <= 5.6`` ulps of its argument)."""
    from lasalle.sim._kernel import _error_power

    @njit
    def powers(en, out):
        for i in range(en.size):
            out[i] = _error_power(en[i], 4)

    en = 10.0 ** _rng("step-size power").uniform(-12.0, np.log10(3.0), N)
    got = np.empty_like(en)
    powers(en, got)
    # The exponent is the double nearest -1/5, as in the kernel and in libm's pow(err, -0.2).
    exact = np.power(en.astype(np.longdouble), np.longdouble(-1.0 / 5.0))
    assert ulp_error(got, exact).max() <= 8.0
