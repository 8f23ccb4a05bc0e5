"""The compiled batched integrator: one generic explicit Runge-Kutta stepper, run per run.

``integrate_batch`` runs ``B`` closed-loop simulations in parallel (``numba.prange``), each
with its own parameters and, for adaptive tableaus, its own step sequence.  The method is
data (``c, A, b, b_err, dense``: see :mod:`lasalle.sim.tableaus`); the system is an integer
code dispatched in :mod:`lasalle.sim._systems`.  Nothing is allocated inside the step loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._formula import JIT_OPTIONS
from . import _systems as S

OK, DIVERGED, STEP_SIZE_TOO_SMALL, MAX_STEPS = 0, 1, 2, 3

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
EPS = 2.220446049250313e-16


@njit(**JIT_OPTIONS)
def _rhs(sys, pp, pc, x, zoh, u_hold, u_work, dx):
    if zoh:
        S.plant(sys, pp, x, u_hold, dx)
    else:
        S.control(sys, pp, pc, x, u_work)
        S.plant(sys, pp, x, u_work, dx)


@njit(**JIT_OPTIONS)
def _rms(v, y, y2, rtol, atol):
    acc = 0.0
    n = v.shape[0]
    for k in range(n):
        sc = atol + rtol * max(abs(y[k]), abs(y2[k]))
        r = v[k] / sc
        acc += r * r
    return np.sqrt(acc / n)


@njit(**JIT_OPTIONS)
def _initial_step(sys, pp, pc, y, f0, zoh, u_hold, u_work, y1, f1, rtol, atol, error_order, t_span):
    """Starting step of Hairer, Norsett & Wanner (1993), sec. II.4 (as in scipy)."""
    d0 = _rms(y, y, y, rtol, atol)
    d1 = _rms(f0, y, y, rtol, atol)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_span)
    for k in range(y.shape[0]):
        y1[k] = y[k] + h0 * f0[k]
    _rhs(sys, pp, pc, y1, zoh, u_hold, u_work, f1)
    for k in range(y.shape[0]):
        y1[k] = f1[k] - f0[k]
    d2 = _rms(y1, y, y, rtol, atol) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (error_order + 1))
    return min(100.0 * h0, h1, t_span)


@njit(**JIT_OPTIONS)
def _emit(j, sys, pp, pc, y, zoh, u_hold, u_work, out_x, out_u, out_V):
    """Write state ``y`` (normalised copy), its input and V at output row ``j``."""
    n = y.shape[0]
    for k in range(n):
        out_x[j, k] = y[k]
    S.normalize(sys, pp, out_x[j])
    if zoh:
        for k in range(u_hold.shape[0]):
            out_u[j, k] = u_hold[k]
    else:
        S.control(sys, pp, pc, out_x[j], u_work)
        for k in range(u_work.shape[0]):
            out_u[j, k] = u_work[k]
    out_V[j] = S.storage(sys, pp, pc, out_x[j])


@njit(**JIT_OPTIONS)
def integrate_one(
    sys, pp, pc, x0, m, t_eval, t_final,
    c, A, b, e, dense, adaptive, has_dense, error_order,
    dt, rtol, atol, first_step, max_step, max_steps, Ts, bound,
    out_x, out_u, out_V,
):
    """Integrate one run; fill its output rows; return (status, t_end, n_steps, n_rejected)."""
    n = x0.shape[0]
    s = b.shape[0]
    T = t_eval.shape[0]
    K = np.empty((s + 1, n))
    y = x0.copy()
    y_new = np.empty(n)
    y_stage = np.empty(n)
    err = np.empty(n)
    u_hold = np.zeros(m)
    u_next = np.zeros(m)
    u_work = np.zeros(m)
    zoh = Ts > 0.0

    S.normalize(sys, pp, y)
    if zoh:
        S.control(sys, pp, pc, y, u_hold)
    k_sample = 1
    next_sample = Ts if zoh else np.inf
    _rhs(sys, pp, pc, y, zoh, u_hold, u_work, K[0])

    t = 0.0
    j = 0
    while j < T and t_eval[j] <= 0.0:
        _emit(j, sys, pp, pc, y, zoh, u_hold, u_work, out_x, out_u, out_V)
        j += 1

    if adaptive:
        if first_step > 0.0:
            h = first_step
        else:
            h = _initial_step(sys, pp, pc, y, K[0], zoh, u_hold, u_work, y_stage, err,
                              rtol, atol, error_order, min(t_final, next_sample))
    else:
        h = dt
    h = min(h, max_step)

    status = OK
    n_steps = 0
    n_rejected = 0
    rejected_last = False
    en = 0.0
    while t < t_final:
        t_bound = min(t_final, next_sample)
        h_use = h
        clipped = False
        if t + h_use * (1.0 + 1e-9) >= t_bound:
            h_use = t_bound - t
            clipped = True
        t_new = t_bound if clipped else t + h_use

        for i in range(1, s):
            for k in range(n):
                acc = 0.0
                for q in range(i):
                    acc += A[i, q] * K[q, k]
                y_stage[k] = y[k] + h_use * acc
            _rhs(sys, pp, pc, y_stage, zoh, u_hold, u_work, K[i])
        for k in range(n):
            acc = 0.0
            for q in range(s):
                acc += b[q] * K[q, k]
            y_new[k] = y[k] + h_use * acc
        _rhs(sys, pp, pc, y_new, zoh, u_hold, u_work, K[s])

        if adaptive:
            for k in range(n):
                acc = 0.0
                for q in range(s + 1):
                    acc += e[q] * K[q, k]
                err[k] = h_use * acc
            en = _rms(err, y, y_new, rtol, atol)
            if not (en <= 1.0):  # also catches nan
                factor = MIN_FACTOR
                if np.isfinite(en):
                    factor = max(MIN_FACTOR, SAFETY * en ** (-1.0 / (error_order + 1)))
                h = h_use * factor
                n_rejected += 1
                rejected_last = True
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

        # Outputs strictly inside the step: interpolate the step just taken.
        tol_t = 1e-9 * h_use
        while j < T and t_eval[j] < t_new - tol_t:
            theta = (t_eval[j] - t) / h_use
            if has_dense:
                d = dense.shape[1]
                for k in range(n):
                    acc = 0.0
                    for q in range(s + 1):
                        poly = 0.0
                        pw = theta
                        for r in range(d):
                            poly += dense[q, r] * pw
                            pw *= theta
                        acc += K[q, k] * poly
                    y_stage[k] = y[k] + h_use * acc
            else:
                t2 = theta * theta
                t3 = t2 * theta
                h00 = 2.0 * t3 - 3.0 * t2 + 1.0
                h10 = t3 - 2.0 * t2 + theta
                h01 = -2.0 * t3 + 3.0 * t2
                h11 = t3 - t2
                for k in range(n):
                    y_stage[k] = h00 * y[k] + h10 * h_use * K[0, k] + h01 * y_new[k] + h11 * h_use * K[s, k]
            _emit(j, sys, pp, pc, y_stage, zoh, u_hold, u_work, out_x, out_u, out_V)
            j += 1

        changed = S.normalize(sys, pp, y_new)
        hit_sample = zoh and clipped and t_bound == next_sample
        if hit_sample:
            S.control(sys, pp, pc, y_new, u_next)
            for k in range(m):
                u_hold[k] = u_next[k]
            k_sample += 1
            next_sample = k_sample * Ts
        while j < T and t_eval[j] <= t_new + tol_t:
            _emit(j, sys, pp, pc, y_new, zoh, u_hold, u_work, out_x, out_u, out_V)
            j += 1

        if changed or hit_sample:
            _rhs(sys, pp, pc, y_new, zoh, u_hold, u_work, K[0])
        else:
            for k in range(n):
                K[0, k] = K[s, k]
        for k in range(n):
            y[k] = y_new[k]
        t = t_new
        n_steps += 1

        if adaptive:
            if en == 0.0:
                factor = MAX_FACTOR
            else:
                factor = min(MAX_FACTOR, SAFETY * en ** (-1.0 / (error_order + 1)))
            if rejected_last:
                factor = min(1.0, factor)
            rejected_last = False
            h_prop = h_use * factor
            h = max(h, h_prop) if clipped else h_prop
            h = min(h, max_step)
            if n_steps + n_rejected >= max_steps and t < t_final:
                status = MAX_STEPS
                break
    return status, t, n_steps, n_rejected


@njit(parallel=True, **JIT_OPTIONS)
def integrate_batch(
    sys, PP, PC, X0, m, t_eval, t_final,
    c, A, b, e, dense, adaptive, has_dense, error_order,
    dt, rtol, atol, first_step, max_step, max_steps, Ts, bound,
    out_x, out_u, out_V, status, t_end, n_steps, n_rejected,
):
    """Run ``integrate_one`` for every row of ``X0`` in parallel, writing into the outputs."""
    for i in prange(X0.shape[0]):
        st, te, ns, nr = integrate_one(
            sys, PP[i], PC[i], X0[i], m, t_eval, t_final,
            c, A, b, e, dense, adaptive, has_dense, error_order,
            dt, rtol, atol, first_step, max_step, max_steps, Ts, bound,
            out_x[i], out_u[i], out_V[i],
        )
        status[i] = st
        t_end[i] = te
        n_steps[i] = ns
        n_rejected[i] = nr
