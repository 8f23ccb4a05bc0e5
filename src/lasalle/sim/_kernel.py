"""The compiled batched integrator: one generic explicit Runge-Kutta stepper, run per run.

``integrate_one`` advances one closed-loop run with its own parameters and, for adaptive
tableaus, its own step sequence.  The method is data (``c, A, b, b_err, dense``: see
:mod:`lasalle.sim.tableaus`).  The system arrives as six functions generated from its
declaration by :mod:`lasalle.sim.glue` (control, plant, storage, event, switch, supply) passed
as arguments, and the tuple lengths as literals, from the generated entry point ``run``: each
system is compiled to its own machine code in which states and parameters are tuples held in
registers, the closed-loop right-hand side is inlined, and nothing is allocated or
reference-counted inside the step loop.  The entry points release the GIL, so
:mod:`lasalle.sim.simulate` runs chunks of a batch on several threads.

Stopping.  ``outputs`` may hold an eighth array after the seven results, ``stop``: ``(1,)
int64``, zero while the batch may run.  Another thread (the one that received Ctrl-C) sets
``stop[0] = 1``; every run reads it before it starts and every :data:`STOP_CHECK` step attempts
(accepted, rejected or retaken at an event), and a run that sees it ends at once with status
:data:`INTERRUPTED` (its outputs are then partial: the caller discards the batch).  Without the
eighth array (a 7-tuple) nothing stops a run.  :func:`stop_flag` reads the convention for any
kernel that takes ``outputs`` (the lane kernel included).
"""

from __future__ import annotations

import numpy as np
from numba import literally, njit
from numba.extending import overload
from numba.np.unsafe.ndarray import to_fixed_tuple

from .. import vmath
from .._formula import FORMULA_OPTIONS

# Not cached on their own: a kernel function's cache index would list every system's glue
# functions in its signatures (and Numba re-pickles the whole index on each save).  The
# generated entry point of each system is cached, with this code linked in (sim/glue.py).
JIT_OPTIONS = dict(error_model="numpy", nogil=True)
INLINE_OPTIONS = FORMULA_OPTIONS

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


@njit(**INLINE_OPTIONS)
def _rhs(control, plant, pp, pc, x, zoh, u_hold):
    """Closed-loop ``f`` at state tuple ``x``: the held input, or the live control law."""
    if zoh:
        return plant(pp, x, u_hold)
    return plant(pp, x, control(pp, pc, x))


@njit(**JIT_OPTIONS)
def _rhs_call(control, plant, pp, pc, x, zoh, u_hold):
    """:func:`_rhs` as a call, for the rare evaluations outside the stage loop (less code)."""
    return _rhs(control, plant, pp, pc, x, zoh, u_hold)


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
def _initial_step(control, plant, n, pp, pc, y, f0, zoh, u_hold, rtol, atol, error_order, t_span):
    """Starting step of Hairer, Norsett & Wanner (1993), sec. II.4 (as in scipy)."""
    d0 = _rms(y, y, y, rtol, atol)
    d1 = _rms(f0, y, y, rtol, atol)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_span)
    y1 = np.empty(n)
    for k in range(n):
        y1[k] = y[k] + h0 * f0[k]
    f1 = _rhs_call(control, plant, pp, pc, to_fixed_tuple(y1, n), zoh, u_hold)
    for k in range(n):
        y1[k] = f1[k] - f0[k]
    d2 = _rms(y1, y, y, rtol, atol) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (error_order + 1))
    return min(100.0 * h0, h1, t_span)


@njit(**INLINE_OPTIONS)
def _interpolate(theta, y, y_new, K, h, has_dense, dense, s, n, out):
    """State at ``t + theta h`` inside the step just taken, into ``out``.

    The tableau's continuous extension when it has one, else the cubic Hermite interpolant
    of the step's ends (values ``y, y_new``, slopes ``K[0], K[s]``).
    """
    if has_dense:
        d = dense.shape[1]
        for k in range(n):
            acc = 0.0
            for q in range(s + 1):
                poly = 0.0
                pw = theta
                for r_ in range(d):
                    poly += dense[q, r_] * pw
                    pw *= theta
                acc += K[q, k] * poly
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
def _supply_at(control, supply, pp, pc, x, zoh, u_hold):
    """Supply rate ``nu^T y`` at state tuple ``x`` under the input actually applied."""
    u = u_hold if zoh else control(pp, pc, x)
    return supply(pp, pc, x, u)


@njit(**JIT_OPTIONS)
def _emit(control, storage, n, m, j, pp, pc, y, zoh, u_hold, out_x, out_u, out_V):
    """Write state ``y``, its input and V at output row ``j``."""
    for k in range(n):
        out_x[j, k] = y[k]
    x = to_fixed_tuple(out_x[j], n)
    u = u_hold if zoh else control(pp, pc, x)
    for k in range(m):
        out_u[j, k] = u[k]
    out_V[j] = storage(pp, pc, x)


@njit(**JIT_OPTIONS)
def integrate_one(control, plant, storage, event, switch, supply, n, m, NP, NC, pp_row, pc_row, x0, t_eval, t_final,
                  method, settings, out_x, out_u, out_V, monitored, stop):
    """Integrate one run; fill its output rows; return (status, t_end, n_steps, n_rejected).

    ``control, plant, storage, event, switch, supply`` are the system's generated functions
    (:mod:`lasalle.sim.glue`); ``n, m, NP, NC`` (state, input and parameter lengths) must be literals;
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
    literally(n)
    literally(m)
    literally(NP)
    literally(NC)
    pp = to_fixed_tuple(pp_row, NP)
    pc = to_fixed_tuple(pc_row, NC)
    s = b.shape[0]
    T = t_eval.shape[0]
    K = np.empty((s + 1, n))
    y = x0.copy()
    y_new = np.empty(n)
    y_stage = np.empty(n)
    err = np.zeros(n)
    Wq = np.zeros(s)  # supply rate at the stages of the current step
    zoh = Ts > 0.0

    if event(pp, to_fixed_tuple(y, n)) < 0.0:
        switch(pp, y)
    u_hold = control(pp, pc, to_fixed_tuple(y, n))
    k_sample = 1
    next_sample = Ts if zoh else np.inf
    f = _rhs_call(control, plant, pp, pc, to_fixed_tuple(y, n), zoh, u_hold)
    for k in range(n):
        K[0, k] = f[k]

    t = 0.0
    j = 0
    S_cum = 0.0
    tol_cum = 0.0
    V0 = storage(pp, pc, to_fixed_tuple(y, n))
    V_old = V0
    rise_max = -np.inf
    t_rise = np.nan
    n_rise = 0
    margin_min = np.inf
    t_margin = np.nan
    if monitored is not None:
        Wq[0] = _supply_at(control, supply, pp, pc, to_fixed_tuple(y, n), zoh, u_hold)
    while j < T and t_eval[j] <= 0.0:
        _emit(control, storage, n, m, j, pp, pc, y, zoh, u_hold, out_x, out_u, out_V)
        if monitored is not None:
            monitored[0][j] = 0.0
        j += 1

    if adaptive:
        if first_step > 0.0:
            h = first_step
        else:
            h = _initial_step(control, plant, n, pp, pc, y, K[0], zoh, u_hold, rtol, atol, error_order,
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

        # Stages 1 .. s-1, then the solution y_new and its derivative (the FSAL stage s): one
        # loop, so the closed-loop right-hand side is inlined at a single place.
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
            f = _rhs(control, plant, pp, pc, to_fixed_tuple(target, n), zoh, u_hold)
            for k in range(n):
                K[i, k] = f[k]
            if monitored is not None and i < s:
                Wq[i] = _supply_at(control, supply, pp, pc, to_fixed_tuple(y_stage, n), zoh, u_hold)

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
        if not event_step and event(pp, to_fixed_tuple(y_new, n)) < 0.0:
            lo_, hi_ = 0.0, 1.0
            for _ in range(60):
                mid = 0.5 * (lo_ + hi_)
                _interpolate(mid, y, y_new, K, h_use, has_dense, dense, s, n, y_stage)
                if event(pp, to_fixed_tuple(y_stage, n)) < 0.0:
                    hi_ = mid
                else:
                    lo_ = mid
                if hi_ - lo_ <= 1e-15:
                    break
            h_resume = h
            h = hi_ * h_use
            event_step = True
            n_rejected += 1
            continue

        S_step = 0.0
        W_end = 0.0
        if monitored is not None:
            for q in range(s):
                S_step += b[q] * Wq[q]
            S_step *= h_use
            W_end = _supply_at(control, supply, pp, pc, to_fixed_tuple(y_new, n), zoh, u_hold)

        # Outputs strictly inside the step: interpolate the step just taken.
        tol_t = 1e-9 * h_use
        while j < T and t_eval[j] < t_new - tol_t:
            theta = (t_eval[j] - t) / h_use
            _interpolate(theta, y, y_new, K, h_use, has_dense, dense, s, n, y_stage)
            _emit(control, storage, n, m, j, pp, pc, y_stage, zoh, u_hold, out_x, out_u, out_V)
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
            V_new = storage(pp, pc, to_fixed_tuple(y_new, n))
            for k in range(n):
                y_stage[k] = y_new[k] + err[k]
            tol_step = abs(storage(pp, pc, to_fixed_tuple(y_stage, n)) - V_new)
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
            switch(pp, y_new)
            event_step = False
        hit_sample = zoh and clipped and t_bound == next_sample
        if hit_sample:
            u_hold = control(pp, pc, to_fixed_tuple(y_new, n))
            k_sample += 1
            next_sample = k_sample * Ts
        while j < T and t_eval[j] <= t_new + tol_t:
            _emit(control, storage, n, m, j, pp, pc, y_new, zoh, u_hold, out_x, out_u, out_V)
            if monitored is not None:
                monitored[0][j] = S_cum
            j += 1

        if changed or hit_sample:
            f = _rhs_call(control, plant, pp, pc, to_fixed_tuple(y_new, n), zoh, u_hold)
            for k in range(n):
                K[0, k] = f[k]
        else:
            for k in range(n):
                K[0, k] = K[s, k]
        for k in range(n):
            y[k] = y_new[k]
        t = t_new
        n_steps += 1
        if monitored is not None:
            Wq[0] = _supply_at(control, supply, pp, pc, to_fixed_tuple(y, n), zoh, u_hold)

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


@njit(**JIT_OPTIONS)
def _run_range(control, plant, storage, event, switch, supply, n, m, NP, NC, lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs, monitored):
    """Integrate runs ``lo <= i < hi`` of the batch into ``outputs`` (and ``monitored``: None or
    ``(S (B, T), mon (B, 5))``).

    ``outputs = (x, u, V, status, t_end, n_steps, n_rejected[, stop])``: with ``stop`` (see the
    module's notes) the range ends early once ``stop[0]`` is non-zero; runs not started keep
    their initial outputs."""
    out_x, out_u, out_V, status, t_end, n_steps, n_rejected = outputs[0], outputs[1], outputs[2], outputs[3], \
        outputs[4], outputs[5], outputs[6]
    stop = stop_flag(outputs)
    for i in range(lo, hi):
        if stop[0] != 0:
            break
        if monitored is None:
            st, te, ns, nr = integrate_one(
                control, plant, storage, event, switch, supply, n, m, NP, NC, PP[i], PC[i], X0[i], t_eval, t_final,
                method, settings, out_x[i], out_u[i], out_V[i], None, stop,
            )
        else:
            st, te, ns, nr = integrate_one(
                control, plant, storage, event, switch, supply, n, m, NP, NC, PP[i], PC[i], X0[i], t_eval, t_final,
                method, settings, out_x[i], out_u[i], out_V[i], (monitored[0][i], monitored[1][i]), stop,
            )
        status[i] = st
        t_end[i] = te
        n_steps[i] = ns
        n_rejected[i] = nr
