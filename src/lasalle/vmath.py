r"""Vectorisable maths for compiled formulas: a drop-in ``np`` for Numba without libm calls.

A formula written with ``np.sin(x)`` and compiled with its global ``np`` bound to this module
calls the functions below instead of libm.  They are Numba functions of one float64 (or two)
made of arithmetic, comparisons, selects and bit operations only, inlined at Numba-IR level
(``inline="always"``), so that LLVM's loop vectoriser turns a loop over lanes that calls them
into packed SIMD code (``vfmadd...pd`` on ymm registers with AVX2).  libm's ``sin`` is a call
that no loop around it can vectorise (this llvmlite has no SVML).

NaN and infinities pass through as in NumPy (``sin(inf) = nan``, ``exp(inf) = inf``,
``exp(-inf) = 0``, ``log(0) = -inf``, ``log(-1) = nan``, ``tanh(+-inf) = +-1``, signed zeros
kept): only the ``contract`` fast-math flag is used (a ``nnan``/``ninf`` flag would let LLVM
fold away the NaN checks that the simulator's divergence detection relies on).  The bit-level
steps (exact products, 2^k from integer bits) are intrinsics whose result does not depend on
whether the caller contracts ``a*b + c`` into an FMA.  Callers must not be compiled with
``fastmath=True`` or ``reassoc``: reassociation folds ``(x + 1.5 * 2^52) - 1.5 * 2^52``, the
rounding step of every reduction, into ``x``.  Without hardware FMA (x86 before Haswell) LLVM
lowers ``llvm.fma`` to a libm call: still correct, no longer vectorised.

Methods and error bounds
------------------------
Error in ulps of the exact result, from ``tests/test_vmath.py``: 10^6 points per range against
long double (and NumPy), 10^4 against mpmath at 160 bits.  "bound" is what the tests assert and
is derived from the method (the derivations are in the test's ``BOUND``); "measured" is the
largest error seen over all ranges (AMD EPYC Zen 3, AVX2 + FMA, compiled with ``contract``).

==========  ======================================================  ========  =====  ==========
function    method                                                  measured  bound  ns (libm)
==========  ======================================================  ========  =====  ==========
sin, cos,   Cody-Waite reduction by pi/2 in 3 parts (exact FMA       0.78      1      3.4 (14.7)
sincos      products, two-sum tail), fdlibm ``__kernel_sin/cos``
tan         ``sin / cos`` of the same reduction                     2.10      5      3.7 (22.8)
exp         Cody-Waite ln 2 reduction with tail, degree-12           0.59      1      2.8 (10.3)
            Chebyshev polynomial, ``2^k`` from integer bits in two   (0.76     (1.5
            factors (exact overflow, underflow, subnormals)          subnorm.)  sub.)
expm1       same, ``(e^r - 2^-k) 2^k`` with ``1 - 2^-k`` kept exact  0.87      1      3.6 (20.1)
log         fdlibm/musl ``log`` (``s = f/(2+f)``, Lg1..Lg7)          0.83      1      3.0 (11.1)
log1p       musl ``log1p`` with its correction term                  0.81      1      3.3 (17.3)
tanh        Cephes rational for ``|x| < 0.625``, else                1.30      2.5    4.4 (29.7)
            ``1 - 2/(e^{2|x|} + 1)``
sinh        fdlibm forms on ``expm1(|x|)``; ``e^|x|/2`` above 22     1.77      3      6.5 (31.3)
cosh        ``e^|x|/2 + 1/(4 e^|x|/2)``                              1.06      2      3.1 (8.0)
arctan      Cephes ``atan`` (3 ranges, rational 4/5)                 0.92      2      2.4 (17.1)
arctan2     Cephes kernel on min/max, quadrant as ``base +- a``,     1.57      3
            C99 special values
sqrt        the hardware instruction (``llvm.sqrt``)                 0.5       0.5    0.9 (0.9)
==========  ======================================================  ========  =====  ==========

"ns": per element in a loop over 4096 doubles on one core (4 lanes with AVX2), and in brackets
the same loop calling NumPy's function (a libm call per element).

All branches are selects: every lane computes every path (e.g. both tanh forms), which is what
lets the loop vectorise.  The functions compute in float64 whatever the argument type.

sin, cos, sincos and tan are exact to the bound for ``|x| <= TRIG_MAX`` (2^40, about 1.1e12):
the reduced argument's absolute error is below ``|k| 2^-158.3`` while ``|x - k pi/2| >=
2^-60.5`` for every double there (continued fractions of ``2^e 2/pi``; checked by the tests), a
relative error under 2^-58.  Beyond TRIG_MAX they return NaN (as for +-inf and NaN), where
NumPy returns a number: a correct reduction there needs Payne-Hanek's table of 2/pi bits, which would
cost every lane about twice the whole function, and a branch to libm for those arguments leaves
the loop scalar (measured: 18 ns instead of 3.4 ns per sin, although no argument took the
branch).  In the simulator a NaN there ends the run as diverged, as an angle of 10^12 rad means.

Not vectorisable (an njit wrapper around NumPy's own, i.e. a libm call): ``arcsin, arccos,
arcsinh, arccosh, arctanh, exp2, log2, log10, power, hypot, cbrt``.  Everything else here
(``abs, fabs, absolute, minimum, maximum, fmin, fmax, clip, sign, copysign, where, square,
floor, ceil, trunc, rint, isnan, isinf, isfinite, deg2rad, rad2deg``) is arithmetic or an LLVM
intrinsic that vectorises.  Constants: ``pi, e, inf, nan, float64``.

Sources: fdlibm 5.3 (Sun Microsystems, 1993) ``k_sin.c``, ``k_cos.c``, ``e_log.c``,
``s_log1p.c`` as in musl; Cephes 2.8 (S. L. Moshier) ``tanh.c``, ``atan.c``; W. J. Cody and
W. Waite, *Software Manual for the Elementary Functions* (1980); J.-M. Muller,
*Elementary Functions: Algorithms and Implementation*, 3rd ed. (2016), ch. 11 (reduction).
"""

from __future__ import annotations

import builtins
import math
import os

import numpy as _np
from llvmlite import ir as _ir
from numba import njit as _njit
from numba import types as _types
from numba.extending import intrinsic as _intrinsic

__all__ = [
    "OPTIONS", "TRIG_MAX", "lanes",
    "pi", "e", "inf", "nan", "float64",
    "sin", "cos", "sincos", "tan", "exp", "expm1", "log", "log1p", "tanh", "sinh", "cosh",
    "arctan", "arctan2", "sqrt",
    "abs", "absolute", "fabs", "minimum", "maximum", "fmin", "fmax", "clip", "sign", "copysign",
    "where", "square", "floor", "ceil", "trunc", "rint", "isnan", "isinf", "isfinite",
    "deg2rad", "rad2deg",
    "arcsin", "arccos", "arcsinh", "arccosh", "arctanh", "exp2", "log2", "log10", "power",
    "hypot", "cbrt",
]

#: Numba options of every function here.  ``inline="always"`` inlines at Numba-IR level, so the
#: caller's own fast-math flags and error model apply to the inlined code; the results do not
#: depend on them (exactness-critical steps are intrinsics).
OPTIONS = dict(forceinline=True, fastmath={"contract"}, error_model="numpy", nogil=True, cache=True)
_vjit = _njit(**OPTIONS)
_abs = builtins.abs

pi = math.pi
e = math.e
inf = math.inf
nan = math.nan
float64 = _np.float64

#: Largest |x| that sin/cos/tan reduce exactly enough (see the module docs); NaN beyond.
TRIG_MAX = 2.0**40


# ---------------------------------------------------------------------------------------------
# Host vector width
# ---------------------------------------------------------------------------------------------
def _features() -> dict[str, bool]:
    """CPU features Numba compiles for: ``NUMBA_CPU_FEATURES`` if set, else the host's."""
    from llvmlite import binding as ll
    from numba.core import config

    spec = getattr(config, "CPU_FEATURES", None) or os.environ.get("NUMBA_CPU_FEATURES")
    if spec:
        return {f[1:]: f[0] == "+" for f in str(spec).split(",") if f[:1] in "+-" and len(f) > 1}
    try:
        return dict(ll.get_host_cpu_features())
    except RuntimeError:  # llvmlite cannot read the features on this platform
        return {}


def lanes() -> int:
    """Number of float64 lanes of the widest vector unit Numba compiles for.

    8 with AVX-512F, 4 with AVX (or AVX2), 2 with SSE2, NEON/ASIMD or VSX, else 1.  Read from
    llvmlite's host CPU features, or from ``NUMBA_CPU_FEATURES`` when that is set (Numba then
    compiles for those features, not the host's).  LLVM may still prefer 256-bit vectors on
    AVX-512 parts (its ``prefer-vector-width`` default on Skylake-X and Ice Lake), so 8 lanes
    can run as two 4-wide halves.

    Returns
    -------
    int
        One of 1, 2, 4, 8.
    """
    f = _features()
    if f.get("avx512f"):
        return 8
    if f.get("avx") or f.get("avx2"):
        return 4
    if f.get("sse2") or f.get("neon") or f.get("asimd") or f.get("vsx"):
        return 2
    return 1


# ---------------------------------------------------------------------------------------------
# Intrinsics: FMA, a product no caller can contract, bit casts, a select
# ---------------------------------------------------------------------------------------------
@_intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (``llvm.fma.f64``)."""
    sig = _types.float64(_types.float64, _types.float64, _types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@_intrinsic
def _mul(typingctx, a, b):
    """``a * b`` rounded, as an ``fmul`` without fast-math flags: never fused into an FMA."""
    sig = _types.float64(_types.float64, _types.float64)

    def codegen(context, builder, signature, args):
        return builder.fmul(*args)

    return sig, codegen


@_intrinsic
def _bits(typingctx, x):
    """The IEEE-754 bits of a float64 as an int64."""
    sig = _types.int64(_types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], _ir.IntType(64))

    return sig, codegen


@_intrinsic
def _from_bits(typingctx, i):
    """The float64 whose IEEE-754 bits are the int64 ``i``."""
    sig = _types.float64(_types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], _ir.DoubleType())

    return sig, codegen


@_intrinsic
def _sel(typingctx, cond, a, b):
    """``a`` if ``cond`` else ``b`` as one LLVM ``select`` (both already computed).

    A conditional expression would do the same in one more basic block per choice; the blocks
    are what makes Numba slow to inline these functions (its inliner copies the caller's
    variables once per block), and what LLVM has to turn back into selects to vectorise."""
    if not isinstance(a, (_types.Number, _types.Boolean)) or not isinstance(b, (_types.Number, _types.Boolean)):
        return None
    ty = typingctx.unify_pairs(a, b)
    if ty is None:
        return None
    sig = ty(cond, a, b)

    def codegen(context, builder, signature, args):
        c = context.cast(builder, args[0], signature.args[0], _types.boolean)
        x = context.cast(builder, args[1], signature.args[1], signature.return_type)
        y = context.cast(builder, args[2], signature.args[2], signature.return_type)
        return builder.select(c, x, y)

    return sig, codegen


# 1.5 * 2^52: (x + MAGIC) - MAGIC rounds x to an integer for |x| < 2^51, and the low bits of
# x + MAGIC hold that integer in two's complement.
_MAGIC = 6755399441055744.0
_MAGIC_BITS = 0x4338000000000000
_TINY_TRIG = 2.0**-27  # sin x, tan x round to x below this (fdlibm's threshold)


@_vjit
def _round(x):
    """Nearest integer of ``x`` as a float (ties to even), for ``|x| < 2^51``; NaN stays NaN."""
    return (x + _MAGIC) - _MAGIC


@_vjit
def _int(k):
    """Integer-valued float ``k`` (``|k| < 2^51``) as an int64, without a float-to-int convert."""
    return _bits(k + _MAGIC) - _MAGIC_BITS


@_vjit
def _pow2(k):
    """``2.0**k`` for an int64 ``-1022 <= k <= 1023``."""
    return _from_bits((k + 1023) << 52)


@_vjit
def _copysign(a, b):
    """``|a|`` with the sign bit of ``b``."""
    return _from_bits((_bits(a) & 0x7FFFFFFFFFFFFFFF) | (_bits(b) & -0x8000000000000000))


@_vjit
def _two_sum(a, b):
    """``(s, t)`` with ``s = fl(a + b)`` and ``s + t = a + b`` exactly (Knuth)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


# ---------------------------------------------------------------------------------------------
# sin, cos, sincos, tan
# ---------------------------------------------------------------------------------------------
_TWO_OVER_PI = float.fromhex("0x1.45f306dc9c883p-1")
# pi/2 = P1 + P2 + P3 + O(2^-163)
_PIO2_1 = float.fromhex("0x1.921fb54442d18p+0")
_PIO2_2 = float.fromhex("0x1.1a62633145c07p-54")
_PIO2_3 = float.fromhex("-0x1.f1976b7ed8fbcp-110")

# fdlibm __kernel_sin / __kernel_cos on [-pi/4, pi/4]
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@_vjit
def _reduce_pio2(x):
    """``x = k pi/2 + r_hi + r_lo`` with ``|r_hi| <= pi/4 (1 + 2^-50)``: returns ``(k, r_hi, r_lo)``.

    ``k`` is an integer-valued float.  ``x - k P1`` is exact (a multiple of 2^-53 below 1 in
    magnitude), ``k P2`` is split exactly by an FMA and subtracted by an exact two-sum; only
    ``k P3 + w_err`` and the tail's subtraction round, and pi/2 is truncated after P3: absolute
    error below ``|k| 2^-158.3 + 2^-106 |r|``.  Meaningful for ``|x| <= TRIG_MAX``.
    """
    k = _round(x * _TWO_OVER_PI)
    r1 = _fma(-k, _PIO2_1, x)  # exact
    w = _mul(k, _PIO2_2)
    w_err = _fma(k, _PIO2_2, -w)  # k P2 = w + w_err exactly
    s, t = _two_sum(r1, -w)
    tail = t - _fma(k, _PIO2_3, w_err)
    r_hi = s + tail
    r_lo = tail - (r_hi - s)
    return k, r_hi, r_lo


@_vjit
def _ksin(x, y):
    """fdlibm ``__kernel_sin(x, y, 1)``: sin(x + y) for |x| <= pi/4, |y| <= ulp(x)/2."""
    z = x * x
    v = z * x
    r = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@_vjit
def _kcos(x, y):
    """fdlibm ``__kernel_cos(x, y)`` (FreeBSD form): cos(x + y) for |x| <= pi/4."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@_vjit
def _sincos_reduced(x):
    """``(sin r, cos r, q)`` with ``x = k pi/2 + r`` and ``q = k mod 4`` in {-2, -1, 0, 1, 2}."""
    k, r_hi, r_lo = _reduce_pio2(x)
    q = k - 4.0 * _round(0.25 * k)
    return _ksin(r_hi, r_lo), _kcos(r_hi, r_lo), q


@_vjit
def sincos(x):
    """``(sin x, cos x)`` [x in rad] from one argument reduction; each within 1 ulp, NaN beyond TRIG_MAX."""
    x = float(x)
    sr, cr, q = _sincos_reduced(x)
    odd = (q == 1.0) | (q == -1.0)
    s = _sel(odd, cr, sr)
    c = _sel(odd, sr, cr)
    s = _sel((q < 0.0) | (q > 1.5), -s, s)
    c = _sel((q > 0.5) | (q < -1.5), -c, c)
    s = _sel(_abs(x) < _TINY_TRIG, x, s)
    big = not (_abs(x) <= TRIG_MAX)  # also inf and NaN
    return _sel(big, nan, s), _sel(big, nan, c)


@_vjit
def sin(x):
    """Sine of ``x`` [rad]; within 1 ulp for ``|x| <= TRIG_MAX``, else NaN; signed zeros kept."""
    return sincos(x)[0]


@_vjit
def cos(x):
    """Cosine of ``x`` [rad]; within 1 ulp for ``|x| <= TRIG_MAX``, else NaN (``cos(+-inf) = nan``)."""
    return sincos(x)[1]


@_vjit
def tan(x):
    """Tangent of ``x`` [rad] as sin/cos of one reduction; within 5 ulp (measured 2.1), NaN beyond TRIG_MAX."""
    x = float(x)
    sr, cr, q = _sincos_reduced(x)
    odd = (q == 1.0) | (q == -1.0)
    num = _sel(odd, -cr, sr)
    den = _sel(odd, sr, cr)
    t = num / den
    t = _sel(_abs(x) > TRIG_MAX, nan, t)
    return _sel(_abs(x) < _TINY_TRIG, x, t)


# ---------------------------------------------------------------------------------------------
# exp, expm1, sinh, cosh, tanh
# ---------------------------------------------------------------------------------------------
_INV_LN2 = float.fromhex("0x1.71547652b82fep+0")
_LN2_HI = float.fromhex("0x1.62e42fefa39efp-1")
_LN2_LO = float.fromhex("0x1.abc9e3b39803fp-56")
# (e^r - 1 - r) / r^2 on [-ln2/2, ln2/2]: Chebyshev interpolant of degree 10 (mpmath.chebyfit),
# coefficients of r^0 .. r^10; max relative error of 1 + r + r^2 T(r) is 3e-3 * 2^-53.
_E0 = float.fromhex("0x1.0000000000000p-1")
_E1 = float.fromhex("0x1.5555555555557p-3")
_E2 = float.fromhex("0x1.5555555555556p-5")
_E3 = float.fromhex("0x1.11111111100dfp-7")
_E4 = float.fromhex("0x1.6c16c16c162d6p-10")
_E5 = float.fromhex("0x1.a01a01abe62ddp-13")
_E6 = float.fromhex("0x1.a01a01a6d7808p-16")
_E7 = float.fromhex("0x1.71de02375656cp-19")
_E8 = float.fromhex("0x1.27e4db67b4303p-22")
_E9 = float.fromhex("0x1.af4ddd84882fep-26")
_E10 = float.fromhex("0x1.1f72fc730b4ffp-29")


@_vjit
def _exp_reduced(x):
    """``(k, r, r_lo, q)``: ``x = k ln2 + r + r_lo`` (``|r| <= ln2/2``) and ``q = e^r - 1 - r``.

    ``x - k LN2_HI`` is exact (a multiple of 2^-54 below 1/2 in magnitude), ``k LN2_LO`` is
    split exactly and subtracted by a two-sum, so ``r + r_lo`` is ``x - k ln 2`` to 2^-100
    for ``|x| < 746``.  ``q = r^2 T(r) + r_lo (1 + r)`` includes the tail to first order.
    """
    k = _round(x * _INV_LN2)
    r1 = _fma(-k, _LN2_HI, x)  # exact
    w = _mul(k, _LN2_LO)
    w_err = _fma(k, _LN2_LO, -w)  # k LN2_LO = w + w_err exactly
    r, t = _two_sum(r1, -w)
    r_lo = t - w_err
    p = _E8 + r * (_E9 + r * _E10)
    p = _E4 + r * (_E5 + r * (_E6 + r * (_E7 + r * p)))
    p = _E0 + r * (_E1 + r * (_E2 + r * (_E3 + r * p)))
    return k, r, r_lo, _fma(r * r, p, r_lo + r_lo * r)


@_vjit
def _exp_scaled(x, m):
    """``e^x * 2^m`` for an int64 ``|m| <= 2``, with IEEE overflow, underflow and subnormals."""
    x = _sel(x > 711.0, 711.0, x)  # NaN passes both clamps
    x = _sel(x < -746.0, -746.0, x)
    k, r, r_lo, q = _exp_reduced(x)
    h = 1.0 + r  # fast two-sum: 1 + r = h + l exactly
    l = r - (h - 1.0)
    p = h + (l + q)  # e^r, rounded once
    ki = _int(k) + m
    k1 = ki >> 1
    # p 2^k1 is exact and normal; the second factor rounds once, to the final result.
    return p * _pow2(k1) * _pow2(ki - k1)


@_vjit
def exp(x):
    """``e^x``; within 1 ulp (measured 0.59), 1.5 for subnormal results; ``exp(-inf) = 0``, ``exp(710) = inf``."""
    return _exp_scaled(float(x), 0)


@_vjit
def expm1(x):
    """``e^x - 1``, accurate near 0; within 1 ulp (measured 0.87); ``expm1(-inf) = -1``."""
    x = float(x)
    xc = _sel(x > 710.0, 710.0, x)
    xc = _sel(xc < -40.0, -40.0, xc)
    k, r, r_lo, q = _exp_reduced(xc)
    ki = _int(k)  # -58 <= k <= 1024
    # 1 - 2^-k = c + c_lo: c exact for k <= 53, else 1 with the tail -2^-k apart
    c = _sel(ki <= 53, 1.0 - _pow2(-ki), 1.0)
    c_lo = _sel(ki > 53, -_pow2(-_sel(ki > 1000, 1000, ki)), 0.0)
    h, l = _two_sum(c, r)
    k1 = ki >> 1
    y = (h + (l + (q + c_lo))) * _pow2(k1) * _pow2(ki - k1)  # (e^r - 2^-k) 2^k
    return _sel(_abs(x) < 2.0**-54, x, y)


# Cephes tanh: tanh x = x + x^3 P(x^2)/Q(x^2) for |x| < 0.625
_TP0 = -9.64399179425052238628e-1
_TP1 = -9.92877231001918586564e1
_TP2 = -1.61468768441708447952e3
_TQ1 = 1.12811678491632931402e2
_TQ2 = 2.23548839060100448583e3
_TQ3 = 4.84406305325125486048e3


@_vjit
def tanh(x):
    """Hyperbolic tangent; within 2.5 ulp (measured 1.3); ``tanh(+-inf) = +-1``."""
    x = float(x)
    a = _abs(x)
    z = x * x
    ac = _sel(a > 22.0, 22.0, a)  # tanh rounds to 1 above 19.06; NaN passes
    # One division for both forms (a vector lane computes both): P/Q below 0.625, 2/(e^2a + 1)
    # above; each quotient is the one the form would compute alone, so rounding is unchanged.
    lo = a < 0.625
    d = (_sel(lo, _TP2 + z * (_TP1 + z * _TP0), 2.0)
         / _sel(lo, _TQ3 + z * (_TQ2 + z * (_TQ1 + z)), _exp_scaled(2.0 * ac, 0) + 1.0))
    t = _sel(lo, x + x * z * d, _copysign(1.0 - d, x))
    return _sel(a < 2.0**-28, x, t)


@_vjit
def sinh(x):
    """Hyperbolic sine (fdlibm's forms); within 3 ulp (measured 1.8); +-inf beyond +-710.48."""
    x = float(x)
    a = _abs(x)
    ac = _sel(a > 22.0, 22.0, a)
    t = expm1(ac)
    u = t / (t + 1.0)
    small = 0.5 * (2.0 * t - t * u)  # |x| < 1
    mid = 0.5 * (t + u)  # 1 <= |x| < 22
    big = _exp_scaled(a, -1)  # e^|x| / 2, exact scaling up to the overflow threshold
    s = _sel(a < 1.0, small, _sel(a < 22.0, mid, big))
    s = _copysign(s, x)
    return _sel(a < 2.0**-28, x, s)


@_vjit
def cosh(x):
    """Hyperbolic cosine; within 2 ulp (measured 1.1); inf beyond |x| = 710.48."""
    h = _exp_scaled(_abs(float(x)), -1)  # e^|x| / 2
    return h + 0.25 / h


# ---------------------------------------------------------------------------------------------
# log, log1p
# ---------------------------------------------------------------------------------------------
_L_LN2_HI = 6.93147180369123816490e-01  # 32 significant bits: k * LN2_HI exact for |k| < 2^21
_L_LN2_LO = 1.90821492927058770002e-10
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_SQRT_HALF_BITS = 0x3FE6A09E00000000  # high word of sqrt(2)/2, low word 0
_ONE_BITS = 0x3FF0000000000000
_MANT = 0x000FFFFFFFFFFFFF


@_vjit
def _log1p_kernel(f, k, c):
    """``log(1 + f) + k ln2 + c`` for ``1 + f`` in [sqrt(2)/2, sqrt(2)] (fdlibm/musl)."""
    hfsq = 0.5 * f * f
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    R = t2 + t1
    return s * (hfsq + R) + (k * _L_LN2_LO + c) - hfsq + f + k * _L_LN2_HI


@_vjit
def _split(u_bits):
    """``(m - 1, k)`` with ``u = 2^k m``, ``m`` in [sqrt(2)/2, sqrt(2)), for a positive normal u."""
    hx = u_bits + (_ONE_BITS - _SQRT_HALF_BITS)
    k = (hx >> 52) - 1023
    m = _from_bits((hx & _MANT) + _SQRT_HALF_BITS)
    return m - 1.0, _from_bits(k + _MAGIC_BITS) - _MAGIC  # k as a float, exactly


@_vjit
def log(x):
    """Natural logarithm; within 1 ulp (measured 0.83); ``log(0) = -inf``, ``log(x < 0) = nan``."""
    x = float(x)
    sub = x < 2.2250738585072014e-308
    xs = _sel(sub, x * 18014398509481984.0, x)  # * 2^54: subnormals become normal
    f, k = _split(_bits(xs))
    k = _sel(sub, k - 54.0, k)
    y = _log1p_kernel(f, k, 0.0)
    y = _sel(x == inf, x, y)
    y = _sel(x == 0.0, -inf, y)
    y = _sel(x < 0.0, nan, y)
    return _sel(x != x, x, y)


_LOG1P_HI = float.fromhex("0x1.a827a00000000p-2")  # musl: 1 + x < sqrt(2) (high word 0x3fda827a)
_LOG1P_LO = -float.fromhex("0x1.2bec4ffffffffp-2")  # musl: 1 + x >= sqrt(2)/2 (high word 0xbfd2bec4)


@_vjit
def log1p(x):
    """``log(1 + x)``, accurate near 0; within 1 ulp (measured 0.81); ``log1p(-1) = -inf``."""
    x = float(x)
    u = 1.0 + x
    fu, k = _split(_bits(u))
    cn = _sel(k >= 2.0, 1.0 - (u - x), x - (u - 1.0))
    c = _sel(k < 54.0, cn / u, 0.0)  # log(1 + x) - log(u), to first order
    near = (x < _LOG1P_HI) & (x >= _LOG1P_LO)  # 1 + x in [sqrt(2)/2, sqrt(2)): no reduction
    f = _sel(near, x, fu)
    k = _sel(near, 0.0, k)
    c = _sel(near, 0.0, c)
    y = _log1p_kernel(f, k, c)
    y = _sel(x == inf, x, y)
    y = _sel(x == -1.0, -inf, y)
    y = _sel(x < -1.0, nan, y)
    return _sel((x != x) | (_abs(x) < 2.0**-53), x, y)


# ---------------------------------------------------------------------------------------------
# arctan, arctan2
# ---------------------------------------------------------------------------------------------
_AP0 = -8.750608600031904122785e-1
_AP1 = -1.615753718733365076637e1
_AP2 = -7.500855792314704667340e1
_AP3 = -1.228866684490136173410e2
_AP4 = -6.485021904942025371773e1
_AQ0 = 2.485846490142306297962e1
_AQ1 = 1.650270098316988542046e2
_AQ2 = 4.328810604912902668951e2
_AQ3 = 4.853903996359136964868e2
_AQ4 = 1.945506571482613964425e2
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - fl(pi/2)
_PIO2 = math.pi / 2
_PIO4 = math.pi / 4


@_vjit
def _atan_pos(a):
    """Cephes ``atan`` for ``a >= 0`` (or NaN), ``a = inf`` included."""
    big = a > _T3P8
    mid = (a > 0.66) & (a <= _T3P8)
    num = _sel(big, -1.0, _sel(mid, a - 1.0, a))
    den = _sel(big, a, _sel(mid, a + 1.0, 1.0))
    t = num / den
    y0 = _sel(big, _PIO2, _sel(mid, _PIO4, 0.0))
    more = _sel(big, _MOREBITS, _sel(mid, 0.5 * _MOREBITS, 0.0))
    z = t * t
    p = (((_AP0 * z + _AP1) * z + _AP2) * z + _AP3) * z + _AP4
    q = ((((z + _AQ0) * z + _AQ1) * z + _AQ2) * z + _AQ3) * z + _AQ4
    return y0 + ((t * (z * p / q) + t) + more)


@_vjit
def arctan(x):
    """Inverse tangent [rad] in [-pi/2, pi/2]; within 2 ulp (measured 0.92)."""
    x = float(x)
    y = _copysign(_atan_pos(_abs(x)), x)
    return _sel((x != x) | (_abs(x) < 2.0**-28), x, y)


_PI_HI = math.pi
_PI_LO = 1.2246467991473532e-16  # pi - fl(pi)
_PIO2_HI = math.pi / 2
_PIO2_LO = 6.123233995736766e-17


@_vjit
def arctan2(y, x):
    """Angle of the point ``(x, y)`` [rad] in [-pi, pi], C99/NumPy special values; within 3 ulp (measured 1.6)."""
    y = float(y)
    x = float(x)
    ax = _abs(x)
    ay = _abs(y)
    swap = ay > ax
    mx = _sel(swap, ay, ax)
    mn = _sel(swap, ax, ay)
    both_inf = (mx == inf) & (mn == inf)
    t = mn / mx
    t = _sel(both_inf, 1.0, t)
    t = _sel(mx == 0.0, 0.0, t)
    a = _atan_pos(t)
    # base + sgn a with base = 0, pi/2 (swapped) or pi (x < 0, not swapped); pi/2 + a when both
    neg = _bits(x) < 0
    base_hi = _sel(swap, _PIO2_HI, _sel(neg, _PI_HI, 0.0))
    base_lo = _sel(swap, _PIO2_LO, _sel(neg, _PI_LO, 0.0))
    a = _sel(swap != neg, -a, a)
    r = _copysign(base_hi + (a + base_lo), y)
    return _sel((x != x) | (y != y), y + x, r)


# ---------------------------------------------------------------------------------------------
# Vectorisable one-liners (arithmetic, compares, LLVM intrinsics)
# ---------------------------------------------------------------------------------------------
@_vjit
def sqrt(x):
    """Square root: the hardware instruction (``llvm.sqrt``), correctly rounded; ``sqrt(-1) = nan``."""
    return _np.sqrt(float(x))


@_vjit
def fabs(x):
    """``|x|`` (``llvm.fabs``)."""
    return _abs(float(x))


abs = fabs  # noqa: A001 - the NumPy names
absolute = fabs


@_vjit
def minimum(a, b):
    """Smaller of ``a, b``; NaN if either is NaN (NumPy's ``minimum``)."""
    a = float(a)
    b = float(b)
    return _sel((a < b) | (a != a), a, b)


@_vjit
def maximum(a, b):
    """Larger of ``a, b``; NaN if either is NaN (NumPy's ``maximum``)."""
    a = float(a)
    b = float(b)
    return _sel((a > b) | (a != a), a, b)


@_vjit
def fmin(a, b):
    """Smaller of ``a, b``, ignoring a NaN (NumPy's ``fmin``)."""
    a = float(a)
    b = float(b)
    return _sel((a < b) | (b != b), a, b)


@_vjit
def fmax(a, b):
    """Larger of ``a, b``, ignoring a NaN (NumPy's ``fmax``)."""
    a = float(a)
    b = float(b)
    return _sel((a > b) | (b != b), a, b)


@_vjit
def clip(x, lo, hi):
    """``minimum(maximum(x, lo), hi)`` (NumPy's ``clip`` on scalars; NaN stays NaN)."""
    return minimum(maximum(x, lo), hi)


@_vjit
def sign(x):
    """-1, 0 or 1 by the sign of ``x`` (``sign(-0.0) = 0.0``, ``sign(nan) = nan``)."""
    x = float(x)
    s = _sel(x > 0.0, 1.0, _sel(x < 0.0, -1.0, 0.0))
    return _sel(x != x, x, s)


@_vjit
def copysign(a, b):
    """``|a|`` with the sign of ``b`` (sign bit, so ``copysign(1, -0.0) = -1``)."""
    return _copysign(float(a), float(b))


@_vjit
def where(cond, a, b):
    """``a`` if ``cond`` else ``b``, for scalars (a select)."""
    return _sel(cond, a, b)


@_vjit
def square(x):
    """``x * x``."""
    return x * x


@_vjit
def floor(x):
    """Largest integer <= x, as a float (``llvm.floor``)."""
    return _np.floor(float(x))


@_vjit
def ceil(x):
    """Smallest integer >= x, as a float (``llvm.ceil``)."""
    return _np.ceil(float(x))


@_vjit
def trunc(x):
    """``x`` rounded toward zero, as a float (``llvm.trunc``)."""
    return _np.trunc(float(x))


@_vjit
def rint(x):
    """``x`` rounded to the nearest integer, ties to even, as a float."""
    return _np.rint(float(x))


@_vjit
def isnan(x):
    """Whether ``x`` is NaN."""
    return x != x


@_vjit
def isinf(x):
    """Whether ``x`` is +-inf."""
    return _abs(float(x)) == inf


@_vjit
def isfinite(x):
    """Whether ``x`` is neither NaN nor +-inf."""
    return _abs(float(x)) < inf


@_vjit
def deg2rad(x):
    """Degrees to radians."""
    return x * (math.pi / 180.0)


@_vjit
def rad2deg(x):
    """Radians to degrees."""
    return x * (180.0 / math.pi)


# ---------------------------------------------------------------------------------------------
# Not vectorisable: NumPy's own (a libm call inside the loop)
# ---------------------------------------------------------------------------------------------
@_vjit
def arcsin(x):
    """NumPy's ``arcsin`` (libm; not vectorisable)."""
    return _np.arcsin(x)


@_vjit
def arccos(x):
    """NumPy's ``arccos`` (libm; not vectorisable)."""
    return _np.arccos(x)


@_vjit
def arcsinh(x):
    """NumPy's ``arcsinh`` (libm; not vectorisable)."""
    return _np.arcsinh(x)


@_vjit
def arccosh(x):
    """NumPy's ``arccosh`` (libm; not vectorisable)."""
    return _np.arccosh(x)


@_vjit
def arctanh(x):
    """NumPy's ``arctanh`` (libm; not vectorisable)."""
    return _np.arctanh(x)


@_vjit
def exp2(x):
    """NumPy's ``exp2`` (libm; not vectorisable)."""
    return _np.exp2(x)


@_vjit
def log2(x):
    """NumPy's ``log2`` (libm; not vectorisable)."""
    return _np.log2(x)


@_vjit
def log10(x):
    """NumPy's ``log10`` (libm; not vectorisable)."""
    return _np.log10(x)


@_vjit
def power(a, b):
    """NumPy's ``power`` (libm ``pow``; not vectorisable)."""
    return _np.power(a, b)


@_vjit
def hypot(a, b):
    """NumPy's ``hypot`` (libm; not vectorisable)."""
    return _np.hypot(a, b)


@_vjit
def cbrt(x):
    """NumPy's ``cbrt`` (libm; not vectorisable)."""
    return _np.cbrt(x)


def __getattr__(name: str):
    """Any other name is NumPy's (``np.linalg``, ``np.array``, ``np.dot``), so that a formula
    that uses one still compiles with ``np`` bound to this module (as libm or NumPy code, not
    vectorised)."""
    if name.startswith("__"):
        raise AttributeError(name)
    return getattr(_np, name)
