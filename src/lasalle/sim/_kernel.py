"""The compiled batched integrator: one generic explicit Runge-Kutta stepper, run per run.

``integrate_one`` advances one closed-loop run with its own parameters and, for adaptive
tableaus, its own step sequence.  The method is data (``c, A, b, b_err, dense``: see
:mod:`lasalle.sim.tableaus`).

The system arrives as data too: ``fns``, the addresses of its functions (C callbacks compiled
by :mod:`lasalle.sim.glue` from the declaration, kept alive by their owner) with the fixed
signatures :data:`RHS`, :data:`CONTROL`, :data:`STORAGE`, :data:`EVENT`, :data:`SWITCH`,
:data:`SUPPLY`, on pointers to float64 rows (parameters, states, inputs), and the lengths
``n, m, NP, NC`` as ordinary integers.  Inside, each address becomes a first-class function
value (:func:`function_at`): integers, not ``FunctionType`` arguments, because Numba types a
tuple of C callbacks in Python at every call (about 150 us for six).  The kernel therefore does not depend on the
system: :func:`run_range` is compiled once per machine and cached on disk (``cache=True``), and
a new system compiles only its own small functions, which an indirect call (a few nanoseconds)
reaches.  Nothing is allocated or reference-counted inside the step loop.  The entry points
release the GIL, so :mod:`lasalle.sim.simulate` runs chunks of a batch on several threads.

Stopping.  ``outputs`` may hold an eighth array after the seven results, ``stop``: ``(1,)
int64``, zero while the batch may run.  Another thread (the one that received Ctrl-C) sets
``stop[0] = 1``; every run reads it before it starts and every :data:`STOP_CHECK` step attempts
(accepted, rejected or retaken at an event), and a run that sees it ends at once with status
:data:`INTERRUPTED` (its outputs are then partial: the caller discards the batch).  Without the
eighth array (a 7-tuple) nothing stops a run.  :func:`stop_flag` reads the convention for any
kernel that takes ``outputs`` (the lane kernel included).
"""

from __future__ import annotations

import warnings

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import NumbaExperimentalFeatureWarning
from numba.extending import intrinsic, overload

from .. import vmath
from .._formula import FORMULA_OPTIONS

# The kernels take the system's functions as first-class function values, on purpose.
warnings.filterwarnings("ignore", ".*First-class function type", NumbaExperimentalFeatureWarning)

#: Options of the kernel's helpers (compiled into the cached entry points, not cached alone).
JIT_OPTIONS = dict(error_model="numpy", nogil=True)
INLINE_OPTIONS = FORMULA_OPTIONS
#: Options of the entry points: compiled once per machine, for every system.
ENTRY_OPTIONS = {**JIT_OPTIONS, "cache": True}

# --- the system's functions: fixed signatures on float64 rows ---------------------------------
#: A pointer to a row of float64 (``pp``, ``pc``: parameters; ``x``: a state; ``u``: an input).
ROW = types.CPointer(types.float64)
#: ``rhs(pp, pc, x, u_hold, zoh, f_out)``: the closed-loop ``f`` at ``x`` into ``f_out``, under the
#: held input ``u_hold`` when ``zoh`` is non-zero, else under the live control law.
RHS = types.void(ROW, ROW, ROW, ROW, types.intp, ROW)
#: ``control(pp, pc, x, u_out)``.
CONTROL = types.void(ROW, ROW, ROW, ROW)
#: ``storage(pp, pc, x) -> V``.
STORAGE = types.float64(ROW, ROW, ROW)
#: ``event(pp, x) -> g`` (a switch is due where ``g < 0``).  A plant without events passes the
#: address 0 for ``event`` and ``switch``: the kernels then never call them.
EVENT = types.float64(ROW, ROW)
#: ``switch(pp, x_inout)``, in place.
SWITCH = types.void(ROW, ROW)
#: ``supply(pp, pc, x, u) -> nu^T y`` (NaN where the design makes no passivity claim).
SUPPLY = types.float64(ROW, ROW, ROW, ROW)
#: The order of ``fns``.
SIGNATURES = {"rhs": RHS, "control": CONTROL, "storage": STORAGE, "event": EVENT, "switch": SWITCH,
              "supply": SUPPLY}


def function_at(sig):
    """An intrinsic ``at(address) -> f``: the C function at an integer address as a first-class
    function of signature ``sig`` (called through the pointer, no Python involved)."""
    fnty = types.FunctionType(sig)

    @intrinsic
    def at(typingctx, address):
        if not isinstance(address, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            f = cgutils.create_struct_proxy(fnty)(context, builder)
            f.c_addr = builder.inttoptr(args[0], cgutils.voidptr_t)
            f.py_addr = cgutils.get_null_value(cgutils.voidptr_t)
            f.jit_addr = cgutils.get_null_value(cgutils.voidptr_t)
            return f._getvalue()

        return fnty(address), codegen

    return at


_rhs_at, _control_at, _storage_at, _event_at, _switch_at, _supply_at_address = (
    function_at(sig) for sig in SIGNATURES.values())


@njit(**INLINE_OPTIONS)
def functions(fns):
    """``(rhs, control, storage, event, switch, supply)`` from their addresses ``fns[:6]``."""
    return (_rhs_at(fns[0]), _control_at(fns[1]), _storage_at(fns[2]), _event_at(fns[3]), _switch_at(fns[4]),
            _supply_at_address(fns[5]))

OK, DIVERGED, STEP_SIZE_TOO_SMALL, MAX_STEPS = 0, 1, 2, 3
#: Status of a run stopped through the ``stop`` flag (not a :class:`~lasalle.sim.Status`: a
#: stopped batch is discarded, never returned).
INTERRUPTED = 4
#: Step attempts between two reads of the ``stop`` flag (a power of two: a mask test).  At the
#: slowest kernel step seen (a few microseconds, monitored rigid body) that is about a millisecond.
STOP_CHECK = 256

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
EPS = 2.220446049250313e-16


def stop_flag(outputs):
    """The ``stop`` array of ``outputs`` (its eighth entry), or a fresh zero for a 7-tuple."""
    raise NotImplementedError("compiled only: stop_flag is called from kernels")  # pragma: no cover


@overload(stop_flag)
def _stop_flag(outputs):
    if len(outputs) > 7:
        return lambda outputs: outputs[7]
    return lambda outputs: np.zeros(1, dtype=np.int64)


@njit(**INLINE_OPTIONS)
def _error_power(en, error_order):
    """``en ** (-1 / (error_order + 1))``, the step-size controller's power of the error norm,
    as ``exp(log(en) * (-1 / (error_order + 1)))`` with :mod:`lasalle.vmath`'s ``exp`` and
    ``log`` (each within 1 ulp): within 8 ulps of libm's ``pow`` (measured on 10^6 errors in
    [1e-12, 3]), which scipy's RK45 uses, and
    about twice as fast; the scalar and the lane kernels share it, so they take the same steps."""
    return vmath.exp(vmath.log(en) * (-1.0 / (error_order + 1)))


@intrinsic
def row(typingctx, ary, off):
    """The address of ``ary.flat[off]`` (``ary`` C-contiguous) as a :data:`ROW` pointer.

    Take it at the call that uses it: Numba may free an array after its last use, and a
    pointer is not a use."""
    if not (isinstance(ary, types.Array) and ary.layout == "C" and ary.dtype == types.float64):
        return None
    sig = ROW(ary, types.intp)

    def codegen(context, builder, sig, args):
        a = context.make_array(sig.args[0])(context, builder, args[0])
        return builder.gep(a.data, [args[1]], inbounds=True)

    return sig, codegen


@njit(**JIT_OPTIONS)
def _rms(v, y, y2, rtol, atol):
    """RMS of ``v / (atol + rtol max(|y|, |y2|))`` (the error norm of scipy's RK45)."""
    acc = 0.0
    n = len(v)
    for k in range(n):
        r = v[k] / (atol + rtol * max(abs(y[k]), abs(y2[k])))
        acc += r * r
    return np.sqrt(acc / n)


@njit(**JIT_OPTIONS)
def _initial_step(rhs, n, pp, pc, y, f0, zoh, u_hold, rtol, atol, error_order, t_span):
    """Starting step of Hairer, Norsett & Wanner (1993), sec. II.4 (as in scipy).

    ``pp, pc, u_hold``: :data:`ROW` pointers; ``y, f0``: arrays."""
    d0 = _rms(y, y, y, rtol, atol)
    d1 = _rms(f0, y, y, rtol, atol)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_span)
    y1 = np.empty(n)
    f1 = np.empty(n)
    for k in range(n):
        y1[k] = y[k] + h0 * f0[k]
    rhs(pp, pc, row(y1, 0), u_hold, zoh, row(f1, 0))
    for k in range(n):
        y1[k] = f1[k] - f0[k]
    d2 = _rms(y1, y, y, rtol, atol) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (error_order + 1))
    return min(100.0 * h0, h1, t_span)


@njit(**INLINE_OPTIONS)
def _interpolate(theta, y, y_new, K, h, has_dense, dense, s, n, out, poly):
    """State at ``t + theta h`` inside the step just taken, into ``out`` (``poly``: scratch of
    ``s + 1`` entries).

    The tableau's continuous extension when it has one, else the cubic Hermite interpolant
    of the step's ends (values ``y, y_new``, slopes ``K[0], K[s]``).
    """
    if has_dense:
        d = dense.shape[1]
        for q in range(s + 1):  # the weights' polynomials in theta, once for every state
            acc = 0.0
            pw = theta
            for r_ in range(d):
                acc += dense[q, r_] * pw
                pw *= theta
            poly[q] = acc
        for k in range(n):
            acc = 0.0
            for q in range(s + 1):
                acc += K[q, k] * poly[q]
            out[k] = y[k] + h * acc
    else:
        t2 = theta * theta
        t3 = t2 * theta
        h00 = 2.0 * t3 - 3.0 * t2 + 1.0
        h10 = t3 - 2.0 * t2 + theta
        h01 = -2.0 * t3 + 3.0 * t2
        h11 = t3 - t2
        for k in range(n):
            out[k] = h00 * y[k] + h10 * h * K[0, k] + h01 * y_new[k] + h11 * h * K[s, k]


@njit(**INLINE_OPTIONS)
def _crossing(event, pp, y, y_new, K, h, has_dense, dense, s, n, out, poly):
    """The fraction of the step just taken (``y`` to ``y_new`` over ``h``) at which ``event``
    first becomes ``< 0``: bisection on the step's interpolant (:func:`_interpolate`, into the
    scratch ``out``) to 1e-15 of the step, the upper end returned (the event has fired there)."""
    lo_, hi_ = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo_ + hi_)
        _interpolate(mid, y, y_new, K, h, has_dense, dense, s, n, out, poly)
        if event(pp, row(out, 0)) < 0.0:
            hi_ = mid
        else:
            lo_ = mid
        if hi_ - lo_ <= 1e-15:
            break
    return hi_


@njit(**INLINE_OPTIONS)
def _supply_at(control, supply, pp, pc, x, zoh, u_hold, u):
    """Supply rate ``nu^T y`` at state ``x`` under the input actually applied (``u``: scratch
    for the live law's input; all :data:`ROW` pointers)."""
    if zoh:
        return supply(pp, pc, x, u_hold)
    control(pp, pc, x, u)
    return supply(pp, pc, x, u)


@njit(**JIT_OPTIONS)
def _emit(control, storage, n, m, j, pp, pc, y, zoh, u_hold, u, out_x, out_u, out_V):
    """Write state ``y``, its input and V at output row ``j`` (``u_hold, u``: arrays, the held
    input and scratch)."""
    for k in range(n):
        out_x[j, k] = y[k]
    if zoh:
        for k in range(m):
            out_u[j, k] = u_hold[k]
    else:
        control(pp, pc, row(y, 0), row(u, 0))
        for k in range(m):
            out_u[j, k] = u[k]
    out_V[j] = storage(pp, pc, row(y, 0))


@njit(**JIT_OPTIONS)
def integrate_one(fns, n, m, pp_row, pc_row, x0, t_eval, t_final, method, settings, out_x, out_u, out_V, monitored,
                  stop):
    """Integrate one run; fill its output rows; return (status, t_end, n_steps, n_rejected).

    ``fns``: the addresses of the system's ``rhs, control, storage, event, switch, supply`` (see
    the module's notes); ``n, m`` the state and input lengths; ``pp_row, pc_row`` its parameter rows
    (C-contiguous float64 arrays: the functions get pointers to them);
    ``method = (c, A, b, b_err, dense)``; ``settings = (adaptive, has_dense, error_order, dt,
    rtol, atol, first_step, max_step, max_steps, Ts, bound)``.

    With ``monitored = (S_row, mon_row)`` (None: no monitoring, and that branch is pruned at
    compile time, so an unmonitored run pays nothing), every accepted step also checks the storage function: a rise of ``V``
    over one step beyond the step's tolerance ``|V(y_new + err) - V(y_new)|`` (``err`` the
    local error estimate; ``h (k_s - k_0) / 2`` for fixed-step methods) is counted, and the
    passivity inequality ``V(t) - V(0) <= S(t) + sum of tolerances`` is checked with
    ``S = int nu^T y dt`` integrated by the method's own quadrature of the stage supplies.
    ``S_row`` gets ``S`` at the output times (cubic Hermite within a step); ``mon_row`` gets
    ``[largest rise excess, its time, rises counted, smallest passivity margin, its time]``.

    ``stop`` is the ``(1,)`` int64 flag of the batch: read every :data:`STOP_CHECK` step
    attempts; once non-zero, the run ends with status :data:`INTERRUPTED`.
    """
    c, A, b, e, dense = method
    adaptive, has_dense, error_order, dt, rtol, atol, first_step, max_step, max_steps, Ts, bound = settings
    rhs, control, storage, event, switch, supply = functions(fns)
    pp = row(pp_row, 0)  # arguments: alive for the whole call
    pc = row(pc_row, 0)
    s = b.shape[0]
    T = t_eval.shape[0]
    K = np.empty((s + 1, n))
    y = x0.copy()
    y_new = np.empty(n)
    y_stage = np.empty(n)
    err = np.zeros(n)
    Wq = np.zeros(s)  # supply rate at the stages of the current step
    Wpoly = np.empty(s + 1)  # scratch of _interpolate
    u_hold = np.empty(m)
    u = np.empty(m)  # scratch: the live law's input
    zoh = Ts > 0.0
    z = 1 if zoh else 0

    has_event = fns[3] != 0
    if has_event and event(pp, row(y, 0)) < 0.0:
        switch(pp, row(y, 0))
    control(pp, pc, row(y, 0), row(u_hold, 0))
    k_sample = 1
    next_sample = Ts if zoh else np.inf
    rhs(pp, pc, row(y, 0), row(u_hold, 0), z, row(K, 0))

    t = 0.0
    j = 0
    S_cum = 0.0
    tol_cum = 0.0
    V0 = storage(pp, pc, row(y, 0))
    V_old = V0
    rise_max = -np.inf
    t_rise = np.nan
    n_rise = 0
    margin_min = np.inf
    t_margin = np.nan
    if monitored is not None:
        Wq[0] = _supply_at(control, supply, pp, pc, row(y, 0), zoh, row(u_hold, 0), row(u, 0))
    while j < T and t_eval[j] <= 0.0:
        _emit(control, storage, n, m, j, pp, pc, y, zoh, u_hold, u, out_x, out_u, out_V)
        if monitored is not None:
            monitored[0][j] = 0.0
        j += 1

    if adaptive:
        if first_step > 0.0:
            h = first_step
        else:
            h = _initial_step(rhs, n, pp, pc, y, K[0], z, row(u_hold, 0), rtol, atol, error_order,
                              min(t_final, next_sample))
    else:
        h = dt
    h = min(h, max_step)

    status = OK
    n_steps = 0
    n_rejected = 0
    rejected_last = False
    event_step = False
    h_resume = h
    en = 0.0
    attempts = 0
    while t < t_final:
        attempts += 1
        if (attempts & (STOP_CHECK - 1)) == 0 and stop[0] != 0:
            status = INTERRUPTED
            break
        t_bound = min(t_final, next_sample)
        h_use = h
        clipped = False
        if t + h_use * (1.0 + 1e-9) >= t_bound:
            h_use = t_bound - t
            clipped = True
        t_new = t_bound if clipped else t + h_use

        # Stages 1 .. s-1, then the solution y_new and its derivative (the FSAL stage s).
        for i in range(1, s + 1):
            target = y_stage if i < s else y_new
            for k in range(n):
                acc = 0.0
                if i < s:
                    for q in range(i):
                        acc += A[i, q] * K[q, k]
                else:
                    for q in range(s):
                        acc += b[q] * K[q, k]
                target[k] = y[k] + h_use * acc
            rhs(pp, pc, row(target, 0), row(u_hold, 0), z, row(K, i * n))
            if monitored is not None and i < s:
                Wq[i] = _supply_at(control, supply, pp, pc, row(y_stage, 0), zoh, row(u_hold, 0), row(u, 0))

        if adaptive:
            acc2 = 0.0
            for k in range(n):
                acc = 0.0
                for q in range(s + 1):
                    acc += e[q] * K[q, k]
                err[k] = h_use * acc
                r = err[k] / (atol + rtol * max(abs(y[k]), abs(y_new[k])))
                acc2 += r * r
            en = np.sqrt(acc2 / n)
            if not (en <= 1.0):  # also catches nan
                factor = MIN_FACTOR
                if np.isfinite(en):
                    factor = max(MIN_FACTOR, SAFETY * _error_power(en, error_order))
                h = h_use * factor
                n_rejected += 1
                rejected_last = True
                event_step = False
                if h < 10.0 * EPS * max(abs(t), 1e-3):
                    status = STEP_SIZE_TOO_SMALL
                    break
                if n_steps + n_rejected >= max_steps:
                    status = MAX_STEPS
                    break
                continue

        bad = False
        for k in range(n):
            if not (abs(y_new[k]) <= bound):  # also catches nan and inf
                bad = True
        if bad:
            status = DIVERGED
            t = t_new
            break

        # An event (g from >= 0 to < 0) inside the step: retake the step so that it ends at
        # the crossing, located by bisection on the step's interpolant; switch there.
        if has_event and not event_step and event(pp, row(y_new, 0)) < 0.0:
            h_resume = h
            h = _crossing(event, pp, y, y_new, K, h_use, has_dense, dense, s, n, y_stage, Wpoly) * h_use
            event_step = True
            n_rejected += 1
            continue

        S_step = 0.0
        W_end = 0.0
        if monitored is not None:
            for q in range(s):
                S_step += b[q] * Wq[q]
            S_step *= h_use
            W_end = _supply_at(control, supply, pp, pc, row(y_new, 0), zoh, row(u_hold, 0), row(u, 0))

        # Outputs strictly inside the step: interpolate the step just taken.
        tol_t = 1e-9 * h_use
        while j < T and t_eval[j] < t_new - tol_t:
            theta = (t_eval[j] - t) / h_use
            _interpolate(theta, y, y_new, K, h_use, has_dense, dense, s, n, y_stage, Wpoly)
            _emit(control, storage, n, m, j, pp, pc, y_stage, zoh, u_hold, u, out_x, out_u, out_V)
            if monitored is not None:  # cubic Hermite from S and its rate at the step's ends
                t2 = theta * theta
                t3 = t2 * theta
                monitored[0][j] = (S_cum + (-2.0 * t3 + 3.0 * t2) * S_step
                            + h_use * ((t3 - 2.0 * t2 + theta) * Wq[0] + (t3 - t2) * W_end))
            j += 1

        if monitored is not None:
            if not adaptive:
                for k in range(n):
                    err[k] = 0.5 * h_use * (K[s, k] - K[0, k])
            V_new = storage(pp, pc, row(y_new, 0))
            for k in range(n):
                y_stage[k] = y_new[k] + err[k]
            tol_step = abs(storage(pp, pc, row(y_stage, 0)) - V_new)
            tol_step += 8.0 * EPS * max(abs(V_new), abs(V_old))
            excess = (V_new - V_old) - tol_step
            if excess > 0.0:
                n_rise += 1
                if excess > rise_max:
                    rise_max = excess
                    t_rise = t_new
            # The quadrature's own error: the embedded weights' difference, or for fixed-step
            # methods the trapezoid-minus-rectangle gap.
            if adaptive:
                quad = e[s] * W_end
                for q in range(s):
                    quad += e[q] * Wq[q]
                quad_err = abs(h_use * quad)
            else:
                quad_err = 0.5 * h_use * abs(W_end - Wq[0])
            S_cum += S_step
            tol_cum += tol_step + quad_err + 8.0 * EPS * abs(S_step)
            margin = S_cum + tol_cum - (V_new - V0)
            if margin < margin_min:
                margin_min = margin
                t_margin = t_new
            V_old = V_new
        changed = event_step
        if event_step:
            switch(pp, row(y_new, 0))
            event_step = False
        hit_sample = zoh and clipped and t_bound == next_sample
        if hit_sample:
            control(pp, pc, row(y_new, 0), row(u_hold, 0))
            k_sample += 1
            next_sample = k_sample * Ts
        while j < T and t_eval[j] <= t_new + tol_t:
            _emit(control, storage, n, m, j, pp, pc, y_new, zoh, u_hold, u, out_x, out_u, out_V)
            if monitored is not None:
                monitored[0][j] = S_cum
            j += 1

        if changed or hit_sample:
            rhs(pp, pc, row(y_new, 0), row(u_hold, 0), z, row(K, 0))
        else:
            for k in range(n):
                K[0, k] = K[s, k]
        for k in range(n):
            y[k] = y_new[k]
        t = t_new
        n_steps += 1
        if monitored is not None:
            Wq[0] = _supply_at(control, supply, pp, pc, row(y, 0), zoh, row(u_hold, 0), row(u, 0))

        if adaptive:
            if en == 0.0:
                factor = MAX_FACTOR
            else:
                factor = min(MAX_FACTOR, SAFETY * _error_power(en, error_order))
            if rejected_last:
                factor = min(1.0, factor)
            rejected_last = False
            h_prop = h_use * factor
            if changed:
                h = max(h_resume, h_prop)
            elif clipped:
                h = max(h, h_prop)
            else:
                h = h_prop
            h = min(h, max_step)
            if n_steps + n_rejected >= max_steps and t < t_final:
                status = MAX_STEPS
                break
        else:
            h = dt  # back to the fixed step after a step shortened to an event
    if monitored is not None:
        monitored[1][0] = rise_max
        monitored[1][1] = t_rise
        monitored[1][2] = n_rise
        monitored[1][3] = margin_min
        monitored[1][4] = t_margin
    return status, t, n_steps, n_rejected


@njit(**ENTRY_OPTIONS)
def run_range(fns, n, m, NP, NC, lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs, monitored):
    """Integrate runs ``lo <= i < hi`` of the batch into ``outputs`` (and ``monitored``: None or
    ``(S (B, T), mon (B, 5))``).

    ``fns``: the addresses of the system's functions (see the module's notes); ``n, m, NP, NC``: the lengths of
    its states, inputs and parameter rows.  ``outputs = (x, u, V, status, t_end, n_steps,
    n_rejected[, stop])``: with ``stop`` (see the module's notes) the range ends early once
    ``stop[0]`` is non-zero; runs not started keep their initial outputs."""
    out_x, out_u, out_V, status, t_end, n_steps, n_rejected = outputs[0], outputs[1], outputs[2], outputs[3], \
        outputs[4], outputs[5], outputs[6]
    stop = stop_flag(outputs)
    pp = np.empty(NP)  # the run's rows, contiguous whatever the layout of PP and PC
    pc = np.empty(NC)
    for i in range(lo, hi):
        if stop[0] != 0:
            break
        for k in range(NP):
            pp[k] = PP[i, k]
        for k in range(NC):
            pc[k] = PC[i, k]
        if monitored is None:
            st, te, ns, nr = integrate_one(fns, n, m, pp, pc, X0[i], t_eval, t_final, method, settings, out_x[i],
                                           out_u[i], out_V[i], None, stop)
        else:
            st, te, ns, nr = integrate_one(fns, n, m, pp, pc, X0[i], t_eval, t_final, method, settings, out_x[i],
                                           out_u[i], out_V[i], (monitored[0][i], monitored[1][i]), stop)
        status[i] = st
        t_end[i] = te
        n_steps[i] = ns
        n_rejected[i] = nr
