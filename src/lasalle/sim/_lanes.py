"""The lane-parallel batched integrator: ``W`` runs advance together, one per SIMD lane.

:func:`run_lanes` takes the arguments of :func:`lasalle.sim._kernel.run_range` plus ``lanes``
(a tuple of ``W`` zeros, whose type carries the lane count ``W``) and integrates runs
``lo <= i < hi`` with exactly the algorithm of
:func:`lasalle.sim._kernel.integrate_one`, per lane: each lane holds one run with its own
``t``, step size, accept/reject, dense output into its ``t_eval`` rows, status, events and
switches, zero-order hold and monitor.  A lane whose run ends takes the next run of the
range at once, so that lanes do not idle while a long run finishes.

One *attempt* (one step tried by every lane) is:

1. the step each lane tries (clipped to ``t_final`` or the next sample), as vector code
   (:func:`_try_steps`);
2. the **stage pass** (:func:`_stage_pass`), the only vectorised part, and the system's own
   function (``fns[6]``, a C callback compiled by :mod:`lasalle.sim.glue` with ``n, m, NP,
   NC`` and ``W`` as literals): for every stage, the stage states ``y + h sum_q a_iq k_q``
   and then one loop ``for lane in range(W)`` that reads the lane's state and parameters,
   evaluates the inlined closed-loop right-hand side (and the supply rate when monitored)
   and stores the result.  Every access of that loop is into one flat workspace at offsets
   that are compile-time constants, so LLVM sees that its iterations are independent and
   vectorises it with no runtime alias check (a loop of ``W = 4`` iterations gets none);
3. the error norms of all lanes and their step-size powers, as vector instructions (scipy's
   RK45 norm, IEEE);
4. the *common* attempts of all lanes at once, as vector code (:func:`_common_steps`): a
   rejected step, or an accepted one with no output time, event, clip, divergence, end or
   monitor in it, which is nearly every attempt of a long run;
5. per lane, scalar code, for the others: accept or reject, divergence, event location and
   switch (a lane that crosses retakes a shorter step while the others go on), dense output,
   monitor, sampling, the next step size, and refill, as in ``integrate_one``.

Steps 1, 3 and 4 are the scalar logic operation for operation (the same IEEE operations on
the same operands, no fast-math flags), so the lanes still take the scalar path's steps.

Everything but the two passes is system-independent: :func:`run_lanes` is compiled once per
machine and lane count and cached on disk; the system reaches it through ``fns``, the six
functions of :mod:`lasalle.sim._kernel` (for the per-lane scalar work) and its two passes.

The per-lane code, the error norms and the kernel's helpers (``_emit_x``, ``_initial_step``)
are compiled without fast-math flags, like the scalar path.  The passes the glue compiles,
:func:`_stage_pass` and :func:`_output_lanes`, carry ``fastmath={"contract"}`` (fused
multiply-adds; never ``nnan``/``ninf``, which would defeat the divergence check), so they may
round differently from the scalar path; :func:`_stage_pass_exact` and
:func:`_output_lanes_exact` are compiled without, and with them the lane path equals the scalar
path bit for bit (tests/test_lanes.py).  Either way a run's result does not depend on the lanes it
shared: every lane executes the same instructions on its own data.  ``W`` should be the host's
vector width (:func:`lasalle.vmath.lanes`) or a multiple of it, or 1.

A lane with no run left keeps computing the first run's initial state with a zero step
(finite, harmless numbers) and is masked out of all bookkeeping.  The ``stop`` flag of
``outputs`` (see :mod:`lasalle.sim._kernel`) is read before a run starts and on every
attempt; a set flag ends each lane's run at its next multiple of ``STOP_CHECK`` attempts.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, overload

from ._kernel import (
    DIVERGED,
    EPS,
    INTERRUPTED,
    MAX_FACTOR,
    MAX_STEPS,
    MIN_FACTOR,
    OK,
    ROW,
    SAFETY,
    STEP_SIZE_TOO_SMALL,
    STOP_CHECK,
    _crossing,
    _error_power,
    _initial_step,
    _interpolate,
    _supply_at,
    function_at,
    functions,
    row,
    stop_flag,
)

#: Options of the lane kernel's helpers (compiled into the cached entry point).
KERNEL_OPTIONS = {"error_model": "numpy", "nogil": True}
#: ``stage(ws, size, s, OS, OWQ, OAT, OBT, zoh, monitored)``: :func:`_stage_pass` on the
#: workspace ``ws`` of ``size`` entries (``zoh``, ``monitored``: 0 or 1).
STAGE = types.void(ROW, *([types.intp] * 8))
#: ``output(ws, zoh)``: :func:`_output_lanes` on a workspace laid out by :func:`_out_layout`.
OUTPUT = types.void(ROW, types.intp)
_stage_at, _output_at = function_at(STAGE), function_at(OUTPUT)
#: Options of the vectorised stage pass: only ``contract`` (FMA); ``nnan``/``ninf`` would let
#: LLVM fold away the checks that catch a diverging run.
STAGE_OPTIONS = {**KERNEL_OPTIONS, "fastmath": {"contract"}}
STAGE_OPTIONS_EXACT = KERNEL_OPTIONS

_INLINE = njit(error_model="numpy", nogil=True, inline="always")


# --- raw loads and stores, and tuples gathered from / scattered to lane-strided buffers -----
@intrinsic
def _ld(typingctx, ary, idx):
    """``ary[idx]`` as an in-bounds address: no negative-index wrap-around (which hides the
    address from LLVM's dependence analysis) and no bounds check."""
    sig = ary.dtype(ary, types.intp)

    def codegen(context, builder, sig, args):
        a = context.make_array(sig.args[0])(context, builder, args[0])
        return builder.load(builder.gep(a.data, [args[1]], inbounds=True))

    return sig, codegen


@intrinsic
def _st(typingctx, ary, idx, val):
    """``ary[idx] = val`` as an in-bounds address (see :func:`_ld`)."""
    sig = types.void(ary, types.intp, val)

    def codegen(context, builder, sig, args):
        a = context.make_array(sig.args[0])(context, builder, args[0])
        v = context.cast(builder, args[2], sig.args[2], sig.args[0].dtype)
        builder.store(v, builder.gep(a.data, [args[1]], inbounds=True))
        return context.get_dummy_value()

    return sig, codegen


def _addresses(context, builder, aryty, ary, off, stride, count):
    """The in-bounds addresses of ``ary[off + k stride]``, ``k < count``."""
    data = context.make_array(aryty)(context, builder, ary).data
    return [builder.gep(data, [builder.add(off, builder.mul(stride, ir.Constant(off.type, k)))], inbounds=True)
            for k in range(count)]


@intrinsic(prefer_literal=True)
def _gather(typingctx, buf, off, stride, count):
    """``(buf[off], buf[off + stride], ..., buf[off + (count - 1) stride])``, ``count`` literal
    (in-bounds loads, as :func:`_ld`)."""
    if not isinstance(count, types.IntegerLiteral):
        return None
    tup = types.UniTuple(buf.dtype, count.literal_value)

    def codegen(context, builder, sig, args):
        ptrs = _addresses(context, builder, sig.args[0], args[0], args[1], args[2], count.literal_value)
        return context.make_tuple(builder, tup, [builder.load(p) for p in ptrs])

    return tup(buf, types.intp, types.intp, count), codegen


@intrinsic
def _scatter(typingctx, buf, off, stride, values):
    """``buf[off + k stride] = values[k]`` for every entry of the tuple ``values``."""
    if not isinstance(values, types.BaseTuple):
        return None

    def codegen(context, builder, sig, args):
        ptrs = _addresses(context, builder, sig.args[0], args[0], args[1], args[2], len(values))
        for k, p in enumerate(ptrs):
            v = builder.extract_value(args[3], k)
            builder.store(context.cast(builder, v, values[k], sig.args[0].dtype), p)
        return context.get_dummy_value()

    return types.void(buf, types.intp, types.intp, values), codegen


def _inlined(fn):
    """The dispatcher to inline for a glue function's type: its ``inline`` twin when it has one
    (the generated glue's functions are calls, with an inlined twin for the hot loops), else
    itself."""
    d = fn.dispatcher
    return getattr(d, "inline", d)


# --- W-lane vector operations on lane-strided buffers ------------------------------------------
# The small sums around the stage loop (stage states, error norms) are written as LLVM vector
# instructions: left to the auto-vectorisers, loops of W = 4 iterations are unrolled first and
# then stay scalar.  Each operation is the scalar path's, lane by lane (same operands, same
# order), so that without fast-math flags every lane rounds exactly as integrate_one does.
def _vec_ptr(context, builder, aryty, ary, off, W, elem):
    """Pointer to ``<W x elem>`` at ``ary.flat[off]``."""
    a = context.make_array(aryty)(context, builder, ary)
    p = builder.gep(a.data, [off], inbounds=True)
    return builder.bitcast(p, ir.PointerType(ir.VectorType(elem, W)))


def _vector(context, builder, aryty, ary, off, W):
    """Pointer to ``<W x double>`` at ``ary[off]``."""
    return _vec_ptr(context, builder, aryty, ary, off, W, ir.DoubleType())


def _splat(builder, x, W):
    """``<W x type(x)>`` with every lane ``x``."""
    v = ir.Constant(ir.VectorType(x.type, W), ir.Undefined)
    for lane in range(W):
        v = builder.insert_element(v, x, ir.Constant(ir.IntType(32), lane))
    return v


def _width(W):
    """The lane count of ``W``: an integer literal, or a tuple of ``W`` entries (its type
    carries the count, so that the system-independent kernel is compiled once per ``W``)."""
    if isinstance(W, types.IntegerLiteral):
        return W.literal_value
    if isinstance(W, types.BaseTuple):
        return len(W)
    return None


def _vector_ops(flags):
    """``(zero, axpy, stage_state)`` intrinsics whose multiplies and adds carry ``flags``."""

    @intrinsic
    def zero(typingctx, dst, od, W):
        """``dst[od + l] = 0.0`` for every lane ``l``."""
        w = _width(W)
        if w is None:
            return None

        def codegen(context, builder, sig, args):
            builder.store(ir.Constant(ir.VectorType(ir.DoubleType(), w), 0.0),
                          _vector(context, builder, sig.args[0], args[0], args[1], w), align=8)
            return context.get_dummy_value()

        return types.void(dst, types.intp, W), codegen

    @intrinsic
    def axpy(typingctx, dst, od, a, src, os, W):
        """``dst[od + l] = dst[od + l] + a * src[os + l]`` (``acc += a * k`` of integrate_one)."""
        w = _width(W)
        if w is None:
            return None

        def codegen(context, builder, sig, args):
            d = _vector(context, builder, sig.args[0], args[0], args[1], w)
            k = builder.load(_vector(context, builder, sig.args[3], args[3], args[4], w), align=8)
            prod = builder.fmul(_splat(builder, args[2], w), k, flags=flags)
            builder.store(builder.fadd(builder.load(d, align=8), prod, flags=flags), d, align=8)
            return context.get_dummy_value()

        return types.void(dst, types.intp, types.float64, src, types.intp, W), codegen

    @intrinsic
    def stage_state(typingctx, buf, ox, oy, oh, oa, W):
        """``buf[ox + l] = buf[oy + l] + buf[oh + l] * buf[oa + l]`` (``y + h acc``)."""
        w = _width(W)
        if w is None:
            return None

        def codegen(context, builder, sig, args):
            ty = sig.args[0]
            y, h, acc = (builder.load(_vector(context, builder, ty, args[0], o, w), align=8) for o in args[2:5])
            out = builder.fadd(y, builder.fmul(h, acc, flags=flags), flags=flags)
            builder.store(out, _vector(context, builder, ty, args[0], args[1], w), align=8)
            return context.get_dummy_value()

        return types.void(buf, types.intp, types.intp, types.intp, types.intp, W), codegen

    return zero, axpy, stage_state


_vzero_c, _vaxpy_c, _vstage_c = _vector_ops(("contract",))
_vzero, _vaxpy, _vstage = _vector_ops(())


@intrinsic
def _verror(typingctx, buf, oe, oh, oy, ox, atol, rtol, acc2, W):
    """Per lane ``l`` (IEEE): ``err = h acc`` into ``buf[oe + l]`` (``acc`` there on entry) and
    ``acc2[l] += r^2``, ``r = err / (atol + rtol max(|y|, |y_new|))``: scipy's RK45 norm as
    integrate_one computes it (``max(a, b)`` is Numba's ``select(b > a, b, a)``)."""
    w = _width(W)
    if w is None:
        return None

    def codegen(context, builder, sig, args):
        ty = sig.args[0]
        vt = ir.VectorType(ir.DoubleType(), w)
        fabs = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vt, [vt]), f"llvm.fabs.v{w}f64")
        pe = _vector(context, builder, ty, args[0], args[1], w)
        h = builder.load(_vector(context, builder, ty, args[0], args[2], w), align=8)
        err = builder.fmul(h, builder.load(pe, align=8))
        builder.store(err, pe, align=8)
        ay = builder.call(fabs, [builder.load(_vector(context, builder, ty, args[0], args[3], w), align=8)])
        an = builder.call(fabs, [builder.load(_vector(context, builder, ty, args[0], args[4], w), align=8)])
        big = builder.select(builder.fcmp_ordered(">", an, ay), an, ay)
        r = builder.fdiv(err, builder.fadd(_splat(builder, args[5], w), builder.fmul(_splat(builder, args[6], w), big)))
        pa = _vector(context, builder, sig.args[7], args[7], ir.Constant(ir.IntType(64), 0), w)
        builder.store(builder.fadd(builder.load(pa, align=8), builder.fmul(r, r)), pa, align=8)
        return context.get_dummy_value()

    sig = types.void(buf, types.intp, types.intp, types.intp, types.intp, types.float64, types.float64, acc2, W)
    return sig, codegen


# --- the workspace: every region the stage loop touches, at compile-time offsets --------------
@_INLINE
def _layout(n, m, NP, NC, W):
    """Offsets of the workspace's regions and its size, every region lane-strided (entry ``k``
    of lane ``l`` at ``offset + k W + l``):

    ``X`` the stage state (after the pass: ``y_new``), ``F`` its derivative, ``Q`` its supply
    rate, ``A`` the stage sums, ``Y`` the step's start, ``H`` the step sizes, ``E`` the local
    error estimates, ``P``/``C`` plant and controller parameters, ``U`` the held input.
    """
    OX = 0
    OF = OX + n * W
    OQ = OF + n * W
    OA = OQ + W
    OY = OA + n * W
    OH = OY + n * W
    OE = OH + W
    OP = OE + n * W
    OC = OP + NP * W
    OU = OC + NC * W
    return OX, OF, OQ, OA, OY, OH, OE, OP, OC, OU, OU + m * W


def _stage_pass(control, plant, supply, n, m, NP, NC, W, s, OS, OWQ, OAT, OBT, WS, zoh, monitored):
    """Stages ``1 .. s`` of one step for all ``W`` lanes (``s`` the FSAL evaluation at ``y_new``).

    Everything is in the workspace ``WS`` (one array: one reference count per call): the
    regions of :func:`_layout`, and at offsets after them the slopes ``WS[OS + (q n + k) W + l]``
    (slot 0 filled by the caller), the stage supply rates ``WS[OWQ + q W + l]`` and the tableau,
    ``A[i, q]`` at ``WS[OAT + i s + q]`` and ``b[q]`` at ``WS[OBT + q]``.
    """


def _stage_pass_exact(control, plant, supply, n, m, NP, NC, W, s, OS, OWQ, OAT, OBT, WS, zoh, monitored):
    """:func:`_stage_pass` compiled without ``contract``: the scalar path's rounding."""


def _stage_pass_factory(vzero, vaxpy, vstage):
    """The overload of a stage pass whose stage sums use the given vector operations."""

    def factory(control, plant, supply, n, m, NP, NC, W, s, OS, OWQ, OAT, OBT, WS, zoh, monitored):
        """The stage pass for one system.  The glue functions are closure variables, not
        arguments, so that Numba inlines them (``inline="always"``) into the lane loop; a
        dispatcher passed as an argument stays a call, and a call does not vectorise."""
        if not all(isinstance(v, types.IntegerLiteral) for v in (n, m, NP, NC, W)):
            return None
        ctl, plt, sup = (_inlined(f) for f in (control, plant, supply))

        def impl(control, plant, supply, n, m, NP, NC, W, s, OS, OWQ, OAT, OBT, WS, zoh, monitored):
            OX, OF, OQ, OA, OY, OH, _, OP, OC, OU, _ = _layout(n, m, NP, NC, W)
            for i in range(1, s + 1):
                # y + h sum_q a_iq k_q (b_q for the last), in the order of integrate_one.
                last = i == s
                for k in range(n):
                    o = OA + k * W
                    vzero(WS, o, W)
                    for q in range(s if last else i):
                        a = WS[OBT + q] if last else WS[OAT + i * s + q]
                        vaxpy(WS, o, a, WS, OS + (q * n + k) * W, W)
                    vstage(WS, OX + k * W, OY + k * W, OH, o, W)
                # The vectorised loop: workspace only, constant offsets, the glue inlined.
                for lane in range(W):
                    x = _gather(WS, OX + lane, W, n)
                    pp = _gather(WS, OP + lane, W, NP)
                    pc = _gather(WS, OC + lane, W, NC)
                    if zoh:
                        u = _gather(WS, OU + lane, W, m)
                    else:
                        u = ctl(pp, pc, x)
                    _scatter(WS, OF + lane, W, plt(pp, x, u))
                    if monitored is not None:
                        _st(WS, OQ + lane, sup(pp, pc, x, u))
                for k in range(n):
                    _scatter(WS, OS + (i * n + k) * W, 1, _gather(WS, OF + k * W, 1, W))
                if monitored is not None:
                    _scatter(WS, OWQ + i * W, 1, _gather(WS, OQ, 1, W))

        return impl

    return factory


overload(_stage_pass, jit_options=STAGE_OPTIONS, prefer_literal=True)(
    _stage_pass_factory(_vzero_c, _vaxpy_c, _vstage_c))
overload(_stage_pass_exact, jit_options=STAGE_OPTIONS_EXACT, prefer_literal=True)(
    _stage_pass_factory(_vzero, _vaxpy, _vstage))


@_INLINE
def _emit_x(n, m, j, y, zoh, LU, l, out_x, out_u):
    """Write state ``y`` at output row ``j`` (and the held input ``LU[l]``, when sampled): ``u``
    and ``V`` at the output rows come after the run, from :func:`_output_pass`, ``W`` rows at
    a time."""
    for k in range(n):
        out_x[j, k] = y[k]
    if zoh:
        for k in range(m):
            out_u[j, k] = LU[l, k]


@_INLINE
def _out_layout(n, m, NP, NC, W):
    """Offsets of the output pass's workspace, lane-strided like :func:`_layout`: ``X`` the
    state, ``P``/``C`` the parameters, ``U`` the input, ``V`` the storage; and its size."""
    OP = n * W
    OC = OP + NP * W
    OU = OC + NC * W
    OV = OU + m * W
    return 0, OP, OC, OU, OV, OV + W


def _output_lanes(control, storage, n, m, NP, NC, W, WS, zoh):
    """``u = control(x)`` (unless sampled) and ``V = storage(x)`` for the ``W`` rows in the
    workspace ``WS`` (:func:`_out_layout`), in one vectorised loop: the system's output pass."""


def _output_lanes_exact(control, storage, n, m, NP, NC, W, WS, zoh):
    """:func:`_output_lanes` compiled without ``contract``."""


def _output_lanes_factory(control, storage, n, m, NP, NC, W, WS, zoh):
    if not all(isinstance(v, types.IntegerLiteral) for v in (n, m, NP, NC, W)):
        return None
    ctl, sto = _inlined(control), _inlined(storage)

    def impl(control, storage, n, m, NP, NC, W, WS, zoh):
        OX, OP, OC, OU, OV, _ = _out_layout(n, m, NP, NC, W)
        for lane in range(W):
            x = _gather(WS, OX + lane, W, n)
            pp = _gather(WS, OP + lane, W, NP)
            pc = _gather(WS, OC + lane, W, NC)
            if not zoh:
                _scatter(WS, OU + lane, W, ctl(pp, pc, x))
            _st(WS, OV + lane, sto(pp, pc, x))

    return impl


overload(_output_lanes, jit_options=STAGE_OPTIONS, prefer_literal=True)(_output_lanes_factory)
overload(_output_lanes_exact, jit_options=STAGE_OPTIONS_EXACT, prefer_literal=True)(_output_lanes_factory)


@njit(**KERNEL_OPTIONS)
def _output_pass(output, n, m, NP, NC, W, lo, hi, PP, PC, out_x, out_u, out_V, zoh):
    """``u = control(x)`` (unless sampled: then the kernel wrote the held input) and ``V =
    storage(x)`` at every output row of runs ``lo <= i < hi`` whose state was written, ``W``
    rows at a time by the system's ``output`` pass (the rows of one run, then the next run's:
    each lane gathers its own row's parameters).  A row never reached (NaN state) keeps its NaN."""
    T = out_x.shape[1]
    R = (hi - lo) * T
    OX, OP, OC, OU, OV, size = _out_layout(n, m, NP, NC, W)
    WS = np.zeros(size)
    for r0 in range(0, R, W):
        for l in range(W):
            r = min(r0 + l, R - 1)
            i = lo + r // T
            j = r - (r // T) * T
            for k in range(n):
                WS[OX + k * W + l] = out_x[i, j, k]
            for k in range(NP):
                WS[OP + k * W + l] = PP[i, k]
            for k in range(NC):
                WS[OC + k * W + l] = PC[i, k]
        output(row(WS, 0), zoh)
        for l in range(min(W, R - r0)):
            r = r0 + l
            i = lo + r // T
            j = r - (r // T) * T
            if out_x[i, j, 0] == out_x[i, j, 0]:
                if zoh == 0:
                    for k in range(m):
                        out_u[i, j, k] = WS[OU + k * W + l]
                out_V[i, j] = WS[OV + l]


# --- per-lane bookkeeping ----------------------------------------------------------------------
# Float state of lane l at LF[field, l], integer state at LI[field, l].
# F_TOUT: the lane's next output time t_eval[j] (inf past the last); I_DONE: 1 where
# _common_steps took the lane's attempt (its scalar step logic is skipped).
(F_T, F_H, F_HUSE, F_TNEW, F_HRES, F_EN, F_NEXT, F_SCUM, F_TOLCUM, F_V0, F_VOLD, F_RISE, F_TRISE, F_MARGIN,
 F_TMARGIN, F_TOUT) = range(16)
N_F = 16
(I_RUN, I_STATUS, I_STEPS, I_REJ, I_J, I_KSAMPLE, I_NRISE, I_CLIPPED, I_REJLAST, I_EVSTEP, I_BUSY,
 I_ATTEMPTS, I_DONE) = range(13)
N_I = 13


@_INLINE
def _norms_and_powers(EN, n, error_order):
    """Per lane ``l < W`` (``EN`` holds ``2 W``): ``EN[l]`` becomes the error norm
    ``sqrt(EN[l] / n)`` and ``EN[W + l]`` its step-size power
    (:func:`~lasalle.sim._kernel._error_power`), the operations of ``integrate_one``.

    ``W`` is read from ``EN``'s length, a runtime value, on purpose: a loop of a constant 4 or
    8 iterations is unrolled before LLVM's loop vectoriser sees it and stays scalar (measured:
    3.5x slower), while this one is vectorised (packed zmm code with AVX-512)."""
    W = EN.shape[0] // 2
    for l in range(W):
        en = np.sqrt(_ld(EN, l) / n)
        _st(EN, l, en)
        _st(EN, W + l, _error_power(en, error_order))


class _LaneIO:
    """W-wide vector loads and stores at flat offsets of Numba arrays, for the intrinsics of the
    step logic (aligned to one double: the offsets are not multiples of W)."""

    def __init__(self, context, builder, w):
        self.context, self.builder, self.w = context, builder, w

    def ptr(self, aryty, ary, off, elem=ir.DoubleType()):
        """``<w x elem>*`` at ``ary.flat[off]`` (``off`` an LLVM value or a Python int)."""
        if isinstance(off, int):
            off = ir.Constant(ir.IntType(64), off)
        return _vec_ptr(self.context, self.builder, aryty, ary, off, self.w, elem)

    def load(self, p):
        return self.builder.load(p, align=8)

    def store(self, v, p):
        self.builder.store(v, p, align=8)


@intrinsic
def _common_steps(typingctx, WS, OX, OY, OH, OK0, OKS, n, LF, LI, EN, bound, max_step, max_steps, t_final,
                  accept_ok, W):
    """The step logic of every lane whose attempt is a common one, as ``W``-wide vector code.

    Common: the lane is busy and either its step is rejected (error norm above 1 or NaN) with a
    new step that is neither too small nor past ``max_steps``, or accepted (``accept_ok``: no
    events) with a finite state within ``bound``, not clipped, not the retake of an event step,
    no output time within it, before ``t_final`` and under ``max_steps``.  For those lanes it
    does exactly what the scalar logic of :func:`run_lanes` does (the same IEEE operations and
    comparisons, Numba's ``max(a, b) = b > a ? b : a``, ``min(a, b) = b < a ? b : a``): ``t``,
    ``h``, the error norm, the counters, ``rejected_last``/``event_step``, and on acceptance
    ``Y = y_new`` and the FSAL slope ``K0 = Ks``; it sets ``LI[I_DONE, l]`` to 1 there and 0
    elsewhere.  ``EN``: the norms and powers of :func:`_norms_and_powers`.  The workspace
    offsets ``OX, OY, OH`` (:func:`_layout`), ``OK0``/``OKS`` (slopes 0 and ``s``) are lane-strided.
    """
    w = _width(W)
    if w is None:
        return None

    def codegen(context, builder, sig, args):
        (ws, ox, oy, oh, ok0, oks, nn, lf, li, en_a, bound_, max_step_, max_steps_, t_final_, accept_ok_,
         _) = args
        ty_ws, ty_lf, ty_li, ty_en = sig.args[0], sig.args[7], sig.args[8], sig.args[9]
        f64, i64 = ir.DoubleType(), ir.IntType(64)
        vf, vi = ir.VectorType(f64, w), ir.VectorType(i64, w)
        i1v = ir.VectorType(ir.IntType(1), w)

        io = _LaneIO(context, builder, w)
        ld, st, sel = io.load, io.store, builder.select

        def cf(x):
            return _splat(builder, ir.Constant(f64, x), w)

        def ci(x):
            return ir.Constant(vi, [ir.Constant(i64, x)] * w)

        fabs = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vf, [vf]), f"llvm.fabs.v{w}f64")
        W_ = ir.Constant(i64, w)
        lf_at = {f: io.ptr(ty_lf, lf, f * w) for f in (F_T, F_H, F_HUSE, F_TNEW, F_EN, F_TOUT)}
        li_at = {f: io.ptr(ty_li, li, f * w, i64) for f in (I_STEPS, I_REJ, I_CLIPPED, I_REJLAST, I_EVSTEP, I_BUSY,
                                                             I_DONE)}
        en = ld(io.ptr(ty_en, en_a, 0))
        pw = ld(io.ptr(ty_en, en_a, w))
        h_use = ld(io.ptr(ty_ws, ws, oh))
        t, h_old, t_new, t_out = (ld(lf_at[f]) for f in (F_T, F_H, F_TNEW, F_TOUT))
        n_steps, n_rej, clipped, rej_last, ev_step, busy = (
            ld(li_at[f]) for f in (I_STEPS, I_REJ, I_CLIPPED, I_REJLAST, I_EVSTEP, I_BUSY))
        zero_i = ci(0)
        one_i = ci(1)
        is_busy = builder.icmp_signed("!=", busy, zero_i)
        max_steps_v = _splat(builder, max_steps_, w)

        # rejected: not (en <= 1.0)
        rejected = builder.fcmp_unordered(">", en, cf(1.0))
        finite = builder.fcmp_ordered("<", builder.call(fabs, [en]), cf(np.inf))
        sp = builder.fmul(cf(SAFETY), pw)
        f_rej = sel(finite, sel(builder.fcmp_ordered(">", sp, cf(MIN_FACTOR)), sp, cf(MIN_FACTOR)), cf(MIN_FACTOR))
        h_rej = builder.fmul(h_use, f_rej)
        at = builder.call(fabs, [t])
        big_t = sel(builder.fcmp_ordered(">", cf(1e-3), at), cf(1e-3), at)
        too_small = builder.fcmp_ordered("<", h_rej, builder.fmul(cf(10.0 * EPS), big_t))
        rej_total = builder.add(n_steps, builder.add(n_rej, one_i))
        ok_rej = builder.and_(rejected, builder.not_(too_small))
        ok_rej = builder.and_(ok_rej, builder.icmp_signed("<", rej_total, max_steps_v))

        # accepted: every |y_new| <= bound, then the scalar path's factor
        within = ir.Constant(i1v, [1] * w)
        bound_v = _splat(builder, bound_, w)
        within_p = cgutils.alloca_once_value(builder, within)
        with cgutils.for_range(builder, nn) as loop:
            o = builder.add(ox, builder.mul(loop.index, W_))
            yk = ld(io.ptr(ty_ws, ws, o))
            okk = builder.fcmp_ordered("<=", builder.call(fabs, [yk]), bound_v)
            builder.store(builder.and_(builder.load(within_p), okk), within_p)
        within = builder.load(within_p)
        sp_a = sel(builder.fcmp_ordered("<", sp, cf(MAX_FACTOR)), sp, cf(MAX_FACTOR))
        f_acc = sel(builder.fcmp_ordered("==", en, cf(0.0)), cf(MAX_FACTOR), sp_a)
        f_acc = sel(builder.icmp_signed("!=", rej_last, zero_i),
                    sel(builder.fcmp_ordered("<", f_acc, cf(1.0)), f_acc, cf(1.0)), f_acc)
        h_prop = builder.fmul(h_use, f_acc)
        max_step_v = _splat(builder, max_step_, w)
        h_acc = sel(builder.fcmp_ordered("<", max_step_v, h_prop), max_step_v, h_prop)
        tol_t = builder.fmul(cf(1e-9), h_use)
        ok_acc = builder.and_(builder.not_(rejected), within)
        ok_acc = builder.and_(ok_acc, builder.icmp_signed("==", clipped, zero_i))
        ok_acc = builder.and_(ok_acc, builder.icmp_signed("==", ev_step, zero_i))
        ok_acc = builder.and_(ok_acc, builder.fcmp_ordered(">", t_out, builder.fadd(t_new, tol_t)))
        ok_acc = builder.and_(ok_acc, builder.fcmp_ordered("<", t_new, _splat(builder, t_final_, w)))
        acc_total = builder.add(builder.add(n_steps, one_i), n_rej)
        ok_acc = builder.and_(ok_acc, builder.icmp_signed("<", acc_total, max_steps_v))
        accept_all = builder.icmp_signed("!=", accept_ok_, ir.Constant(i64, 0))
        ok_acc = builder.and_(ok_acc, _splat(builder, accept_all, w))
        ok_rej = builder.and_(ok_rej, is_busy)
        ok_acc = builder.and_(ok_acc, is_busy)
        common = builder.or_(ok_rej, ok_acc)

        st(sel(ok_rej, h_rej, sel(ok_acc, h_acc, h_old)), lf_at[F_H])
        st(sel(ok_acc, t_new, t), lf_at[F_T])
        st(sel(common, en, ld(lf_at[F_EN])), lf_at[F_EN])
        st(builder.add(n_steps, builder.zext(ok_acc, vi)), li_at[I_STEPS])
        st(builder.add(n_rej, builder.zext(ok_rej, vi)), li_at[I_REJ])
        st(sel(ok_rej, one_i, sel(ok_acc, zero_i, rej_last)), li_at[I_REJLAST])
        st(sel(ok_rej, zero_i, ev_step), li_at[I_EVSTEP])
        st(builder.zext(common, vi), li_at[I_DONE])
        with cgutils.for_range(builder, nn) as loop:
            kw = builder.mul(loop.index, W_)
            py = io.ptr(ty_ws, ws, builder.add(oy, kw))
            st(sel(ok_acc, ld(io.ptr(ty_ws, ws, builder.add(ox, kw))), ld(py)), py)
            pk = io.ptr(ty_ws, ws, builder.add(ok0, kw))
            st(sel(ok_acc, ld(io.ptr(ty_ws, ws, builder.add(oks, kw))), ld(pk)), pk)
        return context.get_dummy_value()

    sig = types.void(WS, types.intp, types.intp, types.intp, types.intp, types.intp, types.intp, LF, LI, EN,
                     types.float64, types.float64, types.int64, types.float64, types.int64, W)
    return sig, codegen


@intrinsic
def _try_steps(typingctx, WS, OH, LF, LI, t_final, W):
    """The step every busy lane tries, as ``W``-wide vector code (the scalar logic of
    :func:`run_lanes`, operation for operation): ``attempts += 1``; ``h_use = h``, or the rest
    ``t_bound - t`` when ``t + h (1 + 1e-9) >= t_bound = min(t_final, next_sample)`` (clipped);
    ``t_new``; into ``LF``, ``LI`` and the workspace's step sizes ``WS[OH + l]``.  Idle lanes
    keep every field."""
    w = _width(W)
    if w is None:
        return None

    def codegen(context, builder, sig, args):
        ws, oh, lf, li, t_final_, _ = args
        ty_ws, ty_lf, ty_li = sig.args[0], sig.args[2], sig.args[3]
        f64, i64 = ir.DoubleType(), ir.IntType(64)
        vi = ir.VectorType(i64, w)
        io = _LaneIO(context, builder, w)
        ld, st = io.load, io.store
        lf_at = {f: io.ptr(ty_lf, lf, f * w) for f in (F_T, F_H, F_HUSE, F_TNEW, F_NEXT)}
        p_oh = io.ptr(ty_ws, ws, oh)
        p_busy, p_att, p_clip = (io.ptr(ty_li, li, f * w, i64) for f in (I_BUSY, I_ATTEMPTS, I_CLIPPED))
        zero_i = ir.Constant(vi, [ir.Constant(i64, 0)] * w)
        busy_i = ld(p_busy)
        busy = builder.icmp_signed("!=", busy_i, zero_i)
        st(builder.add(ld(p_att), builder.zext(busy, vi)), p_att)
        t, h, nxt = ld(lf_at[F_T]), ld(lf_at[F_H]), ld(lf_at[F_NEXT])
        tf = _splat(builder, t_final_, w)
        t_bound = builder.select(builder.fcmp_ordered("<", nxt, tf), nxt, tf)  # min(t_final, next)
        reach = builder.fadd(t, builder.fmul(h, _splat(builder, ir.Constant(f64, 1.0 + 1e-9), w)))
        clipped = builder.fcmp_ordered(">=", reach, t_bound)
        h_use = builder.select(clipped, builder.fsub(t_bound, t), h)
        t_new = builder.select(clipped, t_bound, builder.fadd(t, h_use))
        st(builder.select(busy, h_use, ld(lf_at[F_HUSE])), lf_at[F_HUSE])
        st(builder.select(busy, t_new, ld(lf_at[F_TNEW])), lf_at[F_TNEW])
        st(builder.select(busy, builder.zext(clipped, vi), ld(p_clip)), p_clip)
        st(builder.select(busy, h_use, ld(p_oh)), p_oh)
        return context.get_dummy_value()

    return types.void(WS, types.intp, LF, LI, types.float64, W), codegen


@njit(**KERNEL_OPTIONS)
def _finish(i, l, LF, LI, outputs, monitored):
    """Write lane ``l``'s run ``i``: status, end time, step counts, monitor summary.

    A call, not inlined: inlined (``inline="always"``) into ``_lanes``, its stores into the
    arrays of the ``outputs`` tuple did not reach them (seen with Numba 0.68, not pursued)."""
    status_out, t_end_out, n_steps_out, n_rej_out = outputs[3], outputs[4], outputs[5], outputs[6]
    status_out[i] = LI[I_STATUS, l]
    t_end_out[i] = LF[F_T, l]
    n_steps_out[i] = LI[I_STEPS, l]
    n_rej_out[i] = LI[I_REJ, l]
    if monitored is not None:
        mon = monitored[1]
        mon[i, 0] = LF[F_RISE, l]
        mon[i, 1] = LF[F_TRISE, l]
        mon[i, 2] = LI[I_NRISE, l]
        mon[i, 3] = LF[F_MARGIN, l]
        mon[i, 4] = LF[F_TMARGIN, l]


@njit(cache=True, **KERNEL_OPTIONS)
def run_lanes(fns, n, m, NP, NC, lanes, lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs, monitored):
    """Integrate runs ``lo <= i < hi`` into ``outputs`` (and ``monitored``), ``W`` at a time.

    The arguments of :func:`lasalle.sim._kernel.run_range`, with ``fns`` the addresses of
    ``(rhs, control, storage, event, switch, supply, stage, output)`` (the six functions of
    :mod:`lasalle.sim._kernel`, then the system's passes, :data:`STAGE` and :data:`OUTPUT`)
    and ``lanes``, a tuple of ``W`` zeros (``W`` a multiple of the vector width, or 1, and the
    ``W`` the passes were compiled for), after ``NC``.
    """
    rhs, control, storage, event, switch, supply = functions(fns)
    stage = _stage_at(fns[6])
    output = _output_at(fns[7])
    has_event = fns[3] != 0
    W = len(lanes)
    _, A, b, e, dense = method
    adaptive, has_dense, error_order, dt, rtol, atol, first_step, max_step, max_steps, Ts, bound = settings
    out_x, out_u, out_V = outputs[0], outputs[1], outputs[2]
    stop = stop_flag(outputs)
    s = b.shape[0]
    T = t_eval.shape[0]
    zoh = Ts > 0.0
    z = 1 if zoh else 0
    mon = 0 if monitored is None else 1
    OX, _, _, _, OY, OH, OE, OP, OC, OU, size = _layout(n, m, NP, NC, W)
    OS = size
    OWQ = OS + (s + 1) * n * W
    OAT = OWQ + (s + 1) * W
    OBT = OAT + s * s
    WS = np.zeros(OBT + s)
    K = WS[OS:OWQ]  # views for the per-lane code; the stage pass gets WS alone
    WQ = WS[OWQ:OAT]
    for i in range(s):
        WS[OBT + i] = b[i]
        for q in range(s):
            WS[OAT + i * s + q] = A[i, q]
    LF = np.zeros((N_F, W))
    LI = np.zeros((N_I, W), dtype=np.int64)
    EN = np.zeros(2 * W)  # per lane: sum of squared scaled errors, then norm; its power at W + l
    # Scratch of one lane's scalar work, in integrate_one's shapes.
    y = np.empty(n)
    y_new = np.empty(n)
    y_stage = np.empty(n)
    err = np.zeros(n)
    Kl = np.empty((s + 1, n))
    Wpoly = np.empty(s + 1)  # scratch of _interpolate
    f0 = np.empty(n)
    u = np.empty(m)  # scratch: the live law's input
    # Each lane's parameter rows and held input, contiguous: the system's functions get
    # pointers to them (the workspace holds them lane-strided, for the stage pass).
    LP = np.zeros((W, NP))
    LC = np.zeros((W, NC))
    LU = np.zeros((W, m))
    nxt = lo
    busy = 0
    for l in range(W):
        LI[I_RUN, l] = -1

    while True:
        # --- refill: every free lane takes the next run (one that ends at once is written) ----
        for l in range(W):
            while LI[I_BUSY, l] == 0 and nxt < hi and stop[0] == 0:
                i = nxt
                nxt += 1
                for k in range(NP):
                    LP[l, k] = PP[i, k]
                    WS[OP + k * W + l] = PP[i, k]
                for k in range(NC):
                    LC[l, k] = PC[i, k]
                    WS[OC + k * W + l] = PC[i, k]
                pp = row(LP, l * NP)
                pc = row(LC, l * NC)
                for k in range(n):
                    y[k] = X0[i, k]
                if has_event and event(pp, row(y, 0)) < 0.0:
                    switch(pp, row(y, 0))
                control(pp, pc, row(y, 0), row(LU, l * m))
                next_sample = Ts if zoh else np.inf
                rhs(pp, pc, row(y, 0), row(LU, l * m), z, row(f0, 0))
                for k in range(n):
                    K[k * W + l] = f0[k]
                    WS[OY + k * W + l] = y[k]
                for k in range(m):
                    WS[OU + k * W + l] = LU[l, k]
                V0 = storage(pp, pc, row(y, 0))
                if monitored is not None:
                    WQ[l] = _supply_at(control, supply, pp, pc, row(y, 0), zoh, row(LU, l * m), row(u, 0))
                j = 0
                while j < T and t_eval[j] <= 0.0:
                    _emit_x(n, m, j, y, zoh, LU, l, out_x[i], out_u[i])
                    if monitored is not None:
                        monitored[0][i, j] = 0.0
                    j += 1
                if adaptive:
                    if first_step > 0.0:
                        h = first_step
                    else:
                        h = _initial_step(rhs, n, pp, pc, y, f0, z, row(LU, l * m), rtol, atol, error_order,
                                          min(t_final, next_sample))
                else:
                    h = dt
                h = min(h, max_step)
                LF[F_T, l] = 0.0
                LF[F_H, l] = h
                LF[F_HRES, l] = h
                LF[F_EN, l] = 0.0
                LF[F_NEXT, l] = next_sample
                LF[F_SCUM, l] = 0.0
                LF[F_TOLCUM, l] = 0.0
                LF[F_V0, l] = V0
                LF[F_VOLD, l] = V0
                LF[F_RISE, l] = -np.inf
                LF[F_TRISE, l] = np.nan
                LF[F_MARGIN, l] = np.inf
                LF[F_TMARGIN, l] = np.nan
                LF[F_TOUT, l] = t_eval[j] if j < T else np.inf
                LI[I_RUN, l] = i
                LI[I_STATUS, l] = OK
                LI[I_STEPS, l] = 0
                LI[I_REJ, l] = 0
                LI[I_J, l] = j
                LI[I_KSAMPLE, l] = 1
                LI[I_NRISE, l] = 0
                LI[I_REJLAST, l] = 0
                LI[I_EVSTEP, l] = 0
                LI[I_ATTEMPTS, l] = 0
                if 0.0 < t_final:
                    LI[I_BUSY, l] = 1
                    busy += 1
                else:
                    _finish(i, l, LF, LI, outputs, monitored)
            if LI[I_BUSY, l] == 0 and LI[I_RUN, l] != -2:
                # Idle from now on: a finite state (run lo's start) and a zero step.
                LI[I_RUN, l] = -2
                for k in range(n):
                    WS[OY + k * W + l] = X0[lo, k]
                    for q in range(s + 1):
                        K[(q * n + k) * W + l] = 0.0
                for k in range(NP):
                    WS[OP + k * W + l] = PP[lo, k]
                for k in range(NC):
                    WS[OC + k * W + l] = PC[lo, k]
                WS[OH + l] = 0.0
        if busy == 0:
            break

        # --- the step each lane tries ---------------------------------------------------------
        _try_steps(WS, OH, LF, LI, t_final, lanes)
        if stop[0] != 0:
            for l in range(W):
                if LI[I_BUSY, l] != 0 and (LI[I_ATTEMPTS, l] & (STOP_CHECK - 1)) == 0:
                    # Stopped from another thread: the run ends now (the batch is discarded).
                    LI[I_STATUS, l] = INTERRUPTED
                    _finish(LI[I_RUN, l], l, LF, LI, outputs, monitored)
                    LI[I_BUSY, l] = 0
                    busy -= 1
                    WS[OH + l] = 0.0
            if busy == 0:
                break

        stage(row(WS, 0), WS.size, s, OS, OWQ, OAT, OBT, z, mon)

        # --- the error norms of all lanes at once (IEEE, per lane integrate_one's operations) ---
        if adaptive:
            _vzero(EN, 0, lanes)
            for k in range(n):
                o = OE + k * W
                _vzero(WS, o, lanes)
                for q in range(s + 1):
                    _vaxpy(WS, o, e[q], K, (q * n + k) * W, lanes)
                _verror(WS, o, OH, OY + k * W, OX + k * W, atol, rtol, EN, lanes)
            _norms_and_powers(EN, n, error_order)
            if monitored is None:
                # the common attempts of all lanes at once; the rest below, lane by lane
                _common_steps(WS, OX, OY, OH, OS, OS + s * n * W, n, LF, LI, EN, bound, max_step, max_steps,
                              t_final, 0 if has_event else 1, lanes)

        # --- per lane: integrate_one's step logic after the stages ------------------------------
        for l in range(W):
            if LI[I_BUSY, l] == 0 or LI[I_DONE, l] != 0:
                continue
            i = LI[I_RUN, l]
            pp = row(LP, l * NP)
            pc = row(LC, l * NC)
            t = LF[F_T, l]
            h = LF[F_H, l]
            h_use = LF[F_HUSE, l]
            t_new = LF[F_TNEW, l]
            clipped = LI[I_CLIPPED, l] != 0
            n_steps = LI[I_STEPS, l]
            n_rejected = LI[I_REJ, l]
            rejected_last = LI[I_REJLAST, l] != 0
            event_step = LI[I_EVSTEP, l] != 0
            en = LF[F_EN, l]
            status = OK
            done = False
            for k in range(n):
                y[k] = WS[OY + k * W + l]
                y_new[k] = WS[OX + k * W + l]

            retry = False
            if adaptive:
                for k in range(n):
                    err[k] = WS[OE + k * W + l]
                en = EN[l]
                if not (en <= 1.0):  # also catches nan
                    factor = MIN_FACTOR
                    if np.isfinite(en):
                        factor = max(MIN_FACTOR, SAFETY * EN[W + l])
                    h = h_use * factor
                    n_rejected += 1
                    rejected_last = True
                    event_step = False
                    retry = True
                    if h < 10.0 * EPS * max(abs(t), 1e-3):
                        status = STEP_SIZE_TOO_SMALL
                        done = True
                    elif n_steps + n_rejected >= max_steps:
                        status = MAX_STEPS
                        done = True

            if not retry:
                bad = False
                for k in range(n):
                    if not (abs(y_new[k]) <= bound):  # also catches nan and inf
                        bad = True
                if bad:
                    status = DIVERGED
                    t = t_new
                    done = True
                    retry = True
            if has_event and not retry and not event_step and event(pp, row(y_new, 0)) < 0.0:
                # Retake this lane's step so that it ends at the crossing (bisection on the
                # step's interpolant); the other lanes go on.
                _lane_slopes(K, Kl, l, s, n, W)
                LF[F_HRES, l] = h
                h = _crossing(event, pp, y, y_new, Kl, h_use, has_dense, dense, s, n, y_stage, Wpoly) * h_use
                event_step = True
                n_rejected += 1
                retry = True

            if not retry:
                j = LI[I_J, l]
                S_step = 0.0
                W_end = 0.0
                S_cum = LF[F_SCUM, l]
                if monitored is not None:
                    for q in range(s):
                        S_step += b[q] * WQ[q * W + l]
                    S_step *= h_use
                    W_end = WQ[s * W + l]  # the stage pass's supply at y_new
                tol_t = 1e-9 * h_use
                if j < T and t_eval[j] < t_new - tol_t:
                    _lane_slopes(K, Kl, l, s, n, W)
                while j < T and t_eval[j] < t_new - tol_t:
                    theta = (t_eval[j] - t) / h_use
                    _interpolate(theta, y, y_new, Kl, h_use, has_dense, dense, s, n, y_stage, Wpoly)
                    _emit_x(n, m, j, y_stage, zoh, LU, l, out_x[i], out_u[i])
                    if monitored is not None:
                        t2 = theta * theta
                        t3 = t2 * theta
                        monitored[0][i, j] = (S_cum + (-2.0 * t3 + 3.0 * t2) * S_step
                                              + h_use * ((t3 - 2.0 * t2 + theta) * WQ[l] + (t3 - t2) * W_end))
                    j += 1

                if monitored is not None:
                    if not adaptive:
                        for k in range(n):
                            err[k] = 0.5 * h_use * (K[(s * n + k) * W + l] - K[k * W + l])
                    V_old = LF[F_VOLD, l]
                    V_new = storage(pp, pc, row(y_new, 0))
                    for k in range(n):
                        y_stage[k] = y_new[k] + err[k]
                    tol_step = abs(storage(pp, pc, row(y_stage, 0)) - V_new)
                    tol_step += 8.0 * EPS * max(abs(V_new), abs(V_old))
                    excess = (V_new - V_old) - tol_step
                    if excess > 0.0:
                        LI[I_NRISE, l] += 1
                        if excess > LF[F_RISE, l]:
                            LF[F_RISE, l] = excess
                            LF[F_TRISE, l] = t_new
                    if adaptive:
                        quad = e[s] * W_end
                        for q in range(s):
                            quad += e[q] * WQ[q * W + l]
                        quad_err = abs(h_use * quad)
                    else:
                        quad_err = 0.5 * h_use * abs(W_end - WQ[l])
                    S_cum += S_step
                    tol_cum = LF[F_TOLCUM, l] + (tol_step + quad_err + 8.0 * EPS * abs(S_step))
                    LF[F_TOLCUM, l] = tol_cum
                    LF[F_SCUM, l] = S_cum
                    margin = S_cum + tol_cum - (V_new - LF[F_V0, l])
                    if margin < LF[F_MARGIN, l]:
                        LF[F_MARGIN, l] = margin
                        LF[F_TMARGIN, l] = t_new
                    LF[F_VOLD, l] = V_new
                changed = event_step
                if event_step:
                    switch(pp, row(y_new, 0))
                    event_step = False
                next_sample = LF[F_NEXT, l]
                hit_sample = zoh and clipped and min(t_final, next_sample) == next_sample
                if hit_sample:
                    control(pp, pc, row(y_new, 0), row(LU, l * m))
                    for k in range(m):
                        WS[OU + k * W + l] = LU[l, k]
                    LI[I_KSAMPLE, l] += 1
                    LF[F_NEXT, l] = LI[I_KSAMPLE, l] * Ts
                while j < T and t_eval[j] <= t_new + tol_t:
                    _emit_x(n, m, j, y_new, zoh, LU, l, out_x[i], out_u[i])
                    if monitored is not None:
                        monitored[0][i, j] = S_cum
                    j += 1
                LI[I_J, l] = j
                LF[F_TOUT, l] = t_eval[j] if j < T else np.inf

                if changed or hit_sample:
                    rhs(pp, pc, row(y_new, 0), row(LU, l * m), z, row(f0, 0))
                    for k in range(n):
                        K[k * W + l] = f0[k]
                else:
                    for k in range(n):
                        K[k * W + l] = K[(s * n + k) * W + l]
                for k in range(n):
                    WS[OY + k * W + l] = y_new[k]
                t = t_new
                n_steps += 1
                if monitored is not None:
                    WQ[l] = _supply_at(control, supply, pp, pc, row(y_new, 0), zoh, row(LU, l * m), row(u, 0))

                if adaptive:
                    if en == 0.0:
                        factor = MAX_FACTOR
                    else:
                        factor = min(MAX_FACTOR, SAFETY * EN[W + l])
                    if rejected_last:
                        factor = min(1.0, factor)
                    rejected_last = False
                    h_prop = h_use * factor
                    if changed:
                        h = max(LF[F_HRES, l], h_prop)
                    elif clipped:
                        h = max(h, h_prop)
                    else:
                        h = h_prop
                    h = min(h, max_step)
                    if n_steps + n_rejected >= max_steps and t < t_final:
                        status = MAX_STEPS
                        done = True
                else:
                    h = dt  # back to the fixed step after a step shortened to an event
                if not (t < t_final):
                    done = True

            LF[F_T, l] = t
            LF[F_H, l] = h
            LF[F_EN, l] = en
            LI[I_STEPS, l] = n_steps
            LI[I_REJ, l] = n_rejected
            LI[I_REJLAST, l] = rejected_last
            LI[I_EVSTEP, l] = event_step
            if done:
                LI[I_STATUS, l] = status
                _finish(i, l, LF, LI, outputs, monitored)
                LI[I_BUSY, l] = 0
                busy -= 1

    _output_pass(output, n, m, NP, NC, W, lo, hi, PP, PC, out_x, out_u, out_V, z)


@_INLINE
def _lane_slopes(K, Kl, l, s, n, W):
    """Lane ``l``'s slopes as the ``(s + 1, n)`` array that ``_interpolate`` reads."""
    for q in range(s + 1):
        for k in range(n):
            Kl[q, k] = K[(q * n + k) * W + l]
