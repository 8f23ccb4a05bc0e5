r"""Figures of merit of a :class:`~lasalle.Trajectory`: one pure function a metric, ``(B,)`` out.

Every function takes a Trajectory (from :func:`lasalle.simulate` or built by hand) and returns
one number per run, batch first and never squeezed (``(B,)`` also for ``B = 1``).  The error is
the distance to the controller's set point, read from its declaration: the states named by a
``Param(..., set_point=...)`` (or the controller's constant ``set_points``) minus their
references, in state order, and ``e`` its Euclidean norm:

* ``PassivityArm``: ``e = |q - q_ref|`` [rad]; components ``q1 - q_ref1``, ``q2 - q_ref2``;
* ``BacksteppingScalarArm``: ``e = |q - q_ref|`` [rad]; component ``q - q_ref``;
* ``PassivityAttitude``: ``e = |rho|`` [-] (set point 0); components ``rho1, rho2, rho3``.

**Stopped runs.**  A run that did not reach ``t_final`` has NaN rows after its ``t_end``.  Every
metric is computed on the *valid prefix*: the output samples up to (not including) the first
row whose state or input is not finite.  :func:`settling_time` also returns ``inf`` for every
run whose status is not OK, since "settled" is a claim about the whole horizon.

**No NaN.**  The results are finite or ``+inf`` (settling time only), so that CSV and Zarr
writers never see NaN (strict JSON has no ``inf`` either: map it to ``null`` when writing).  A
run without a single valid sample raises.

The definitions, with worked examples, are in ``docs/metrics.md``.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from functools import cached_property
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from .errors import IncompatibleSystemError, ParameterError, ShapeError
from .sim import Status, Trajectory

#: Default settling fraction: the 2 % settling time.
SETTLING_FRACTION = 0.02

#: Components whose initial offset is at most this times the largest one are left out of the
#: relative overshoot (they start on their reference: a relative excursion is undefined).
OVERSHOOT_SKIP = 1e-12

#: Increments of an input at most this times its range (max - min over the run) count as no
#: change in :func:`chattering_index`.
CHATTER_FLOOR = 1e-9


# ---------------------------------------------------------------------------------------------
# Compiled single passes over each run (the one implementation; NumPy arrays in and out)
# ---------------------------------------------------------------------------------------------
# A sweep computes several metrics of every run; as NumPy expressions each one made a handful
# of full passes over (B, T, n) temporaries, which cost as much as the integration itself.
# Each kernel below walks a run once, in order, over its valid prefix only.
_kernel = njit(cache=True, nogil=True)


@_kernel
def _prefix_lengths(x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.int64]:  # pragma: no cover
    B, T, n = x.shape
    m = u.shape[2]
    out = np.zeros(B, dtype=np.int64)
    for b in range(B):
        k = 0
        while k < T:
            ok = True
            for i in range(n):
                if not np.isfinite(x[b, k, i]):
                    ok = False
                    break
            if ok:
                for i in range(m):
                    if not np.isfinite(u[b, k, i]):
                        ok = False
                        break
            if not ok:
                break
            k += 1
        out[b] = k
    return out


@_kernel
def _settle(t, e, n, fraction, failed):  # pragma: no cover
    B = e.shape[0]
    out = np.zeros(B)
    for b in range(B):
        nb = n[b]
        ref = e[b, 0]
        if not ref > 0.0:
            ref = 0.0
            for k in range(nb):
                if e[b, k] > ref:
                    ref = e[b, k]
        level = fraction * ref
        last = -1
        for k in range(nb - 1, -1, -1):
            if e[b, k] > level:
                last = k
                break
        if failed[b] or (last >= 0 and last == nb - 1):
            out[b] = np.inf
        elif last >= 0:
            ek, ek1 = e[b, last], e[b, last + 1]
            s = (ek - level) / (ek - ek1)
            out[b] = t[last] + s * (t[last + 1] - t[last]) - t[0]
    return out


@_kernel
def _error_norm(x, r, idx):  # pragma: no cover
    B, T, _ = x.shape
    K = r.shape[1]
    out = np.empty((B, T))
    for b in range(B):
        for k in range(T):
            s = 0.0
            for j in range(K):
                dj = x[b, k, idx[j]] - r[b, j]
                s += dj * dj
            out[b, k] = np.sqrt(s)
    return out


@_kernel
def _overshoot(x, r, n, skip, idx):  # pragma: no cover
    B = x.shape[0]
    K = r.shape[1]
    out = np.zeros((B, K))
    for b in range(B):
        scale = 0.0
        for j in range(K):
            scale = max(scale, abs(x[b, 0, idx[j]] - r[b, j]))
        for j in range(K):
            d0 = x[b, 0, idx[j]] - r[b, j]
            if not abs(d0) > skip * scale:
                continue
            sgn = 1.0 if d0 > 0 else -1.0
            worst = -np.inf
            for k in range(n[b]):
                v = -sgn * (x[b, k, idx[j]] - r[b, j])
                if v > worst:
                    worst = v
            out[b, j] = max(worst, 0.0) / abs(d0)
    return out


@_kernel
def _peak(u, n):  # pragma: no cover
    B, T, m = u.shape
    out = np.zeros(B)
    for b in range(B):
        best = 0.0
        for k in range(n[b]):
            s = 0.0
            for i in range(m):
                s += u[b, k, i] * u[b, k, i]
            if s > best:
                best = s
        out[b] = np.sqrt(best)
    return out


@_kernel
def _energy(t, u, n):  # pragma: no cover
    B, T, m = u.shape
    out = np.zeros(B)
    for b in range(B):
        acc = 0.0
        prev = 0.0
        for k in range(n[b]):
            s = 0.0
            for i in range(m):
                s += u[b, k, i] * u[b, k, i]
            if k > 0:
                acc += 0.5 * (s + prev) * (t[k] - t[k - 1])
            prev = s
        out[b] = acc
    return out


@_kernel
def _chatter(u, n, floor):  # pragma: no cover
    B, N, m = u.shape
    out = np.zeros(B)
    for b in range(B):
        nb = n[b]
        if nb - 2 <= 0:
            continue
        best = 0.0
        for i in range(m):
            lo, hi = np.inf, -np.inf
            for k in range(nb):
                lo = min(lo, u[b, k, i])
                hi = max(hi, u[b, k, i])
            tol = floor * (hi - lo)
            last = 0.0
            count = 0
            for k in range(nb - 1):
                dk = u[b, k + 1, i] - u[b, k, i]
                if abs(dk) > tol:
                    sk = 1.0 if dk > 0 else -1.0
                    if sk * last < 0.0:
                        count += 1
                    last = sk
            best = max(best, count / (nb - 2))
        out[b] = best
    return out


# ---------------------------------------------------------------------------------------------
# The error and the valid prefix
# ---------------------------------------------------------------------------------------------
def set_point_states(traj: Trajectory) -> tuple[str, ...]:
    """The states the error is made of (those with a declared set point), in state order.

    Raises
    ------
    IncompatibleSystemError
        If the controller declares no set point.
    """
    names = tuple(traj.controller.set_point_values(traj.plant))
    if not names:
        c = type(traj.controller).__name__
        raise IncompatibleSystemError(
            f"the {c} controller has no set point, so there is no error to measure; declare one with "
            "Param(..., set_point=STATE) or set_points = {STATE: value} (or use a set-point controller)"
        )
    return names


def _setpoints(traj: Trajectory) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Each run's references ``(B, k)`` of the set-point states, and those states' indices ``(k,)``.

    ``set_point_values`` of each run's own controller (``traj.controllers``) where the runs
    have their own, each distinct object read once; else the shared controller's.
    """
    names = set_point_states(traj)
    idx = np.array([traj.plant.state_names.index(s) for s in names], dtype=np.int64)
    B = traj.n_runs
    if traj.controllers is None:
        row = np.array(list(traj.controller.set_point_values(traj.plant).values()), dtype=np.float64)
        return np.ascontiguousarray(np.broadcast_to(row, (B, row.size))), idx
    seen: dict[int, NDArray[np.float64]] = {}
    rows = []
    for b, c in enumerate(traj.controllers):
        r = seen.get(id(c))
        if r is None:
            r = seen[id(c)] = np.array(list(c.set_point_values(traj.plant_of(b)).values()), dtype=np.float64)
        rows.append(r)
    return np.ascontiguousarray(np.stack(rows)), idx


def _prefix(ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``(B, T)`` mask of the valid prefix: True up to the first False of ``ok`` (exclusive)."""
    return np.logical_and.accumulate(ok, axis=1)


def _valid_prefix(traj: Trajectory) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """Mask ``(B, T)`` of rows with finite state and input before the first bad row, and its
    length ``(B,)``.

    Raises
    ------
    ParameterError
        If a run has no valid sample at all.
    """
    n = _Prepared(traj).n
    return np.arange(traj.t.shape[0])[None, :] < n[:, None], n


def _last(a: NDArray[Any], n: NDArray[np.int64]) -> NDArray[Any]:
    """``a[b, n[b] - 1]`` for each run: the value at the last valid sample."""
    return a[np.arange(a.shape[0]), n - 1]


class _Prepared:
    """What several metrics of one trajectory share, each computed on first use only: the
    contiguous arrays, the valid-prefix lengths, the set points and the error.

    Lives for one call of a metric (or of :func:`evaluate`); never stored on the Trajectory,
    whose arrays a caller may change afterwards.
    """

    def __init__(self, traj: Trajectory) -> None:
        self.traj = traj

    @cached_property
    def t(self) -> NDArray[np.float64]:
        return np.asarray(self.traj.t, dtype=np.float64)

    @cached_property
    def x(self) -> NDArray[np.float64]:
        return np.ascontiguousarray(self.traj.x, dtype=np.float64)

    @cached_property
    def u(self) -> NDArray[np.float64]:
        return np.ascontiguousarray(self.traj.u, dtype=np.float64)

    @cached_property
    def n(self) -> NDArray[np.int64]:
        n = _prefix_lengths(self.x, self.u)
        empty = np.flatnonzero(n == 0)
        if empty.size:
            raise ParameterError(
                f"runs {empty.tolist()} have no finite sample (their first row is not finite); "
                "a Trajectory needs at least x(t0) and u(t0)"
            )
        return n

    @cached_property
    def _refs(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        return _setpoints(self.traj)

    @cached_property
    def r(self) -> NDArray[np.float64]:
        return self._refs[0]

    @cached_property
    def idx(self) -> NDArray[np.int64]:
        return self._refs[1]

    @cached_property
    def e(self) -> NDArray[np.float64]:
        return _error_norm(self.x, self.r, self.idx)


def error_signal(traj: Trajectory) -> NDArray[np.float64]:
    """Distance to the set point along each run.

    Parameters
    ----------
    traj : Trajectory
        Runs of a set-point controller (see the module table).

    Returns
    -------
    (B, T) array
        The Euclidean norm of the set-point states minus their references (``|q - q_ref|``
        [rad] for the two-link arm and the scalar arm, ``|rho|`` [-] for the rigid body); NaN in
        the rows after a run stopped.

    Raises
    ------
    IncompatibleSystemError
        For a controller without a set point (:class:`~lasalle.ZeroInput`).
    """
    return _Prepared(traj).e


def _last_above(e: NDArray[np.float64], mask: NDArray[np.bool_], level: NDArray[np.float64]) -> NDArray[np.int64]:
    """``(B,)`` index of the last valid sample with ``e > level``, or -1 where there is none."""
    above = mask & (e > level[:, None])
    T = e.shape[1]
    last = T - 1 - np.argmax(above[:, ::-1], axis=1)
    return np.where(above.any(axis=1), last, -1)


# ---------------------------------------------------------------------------------------------
# The metrics
# ---------------------------------------------------------------------------------------------
def settling_time(traj: Trajectory, *, fraction: float = SETTLING_FRACTION) -> NDArray[np.float64]:
    r"""The last time the error is above ``fraction`` times its initial value.

    With ``e`` the :func:`error_signal` and the level ``L = fraction * e(t0)``, the settling time
    is ``sup {t : e(t) > L} - t0``, the crossing located by linear interpolation between the
    last sample above ``L`` and the next one (exact for a piecewise-linear ``e``; for a smooth
    ``e`` the error is ``O(dt^2)``).  The default ``fraction = 0.02`` is the 2 % settling time.

    A run that starts on the set point (``e(t0) = 0``) is measured against its largest error
    instead, ``L = fraction * max e``, so that a run pushed off the set point by an initial rate
    still has a finite settling time.

    Parameters
    ----------
    traj : Trajectory
    fraction : float
        Relative band, in (0, 1).

    Returns
    -------
    (B,) array
        Settling time [s], measured from ``t[0]``: ``0`` where ``e`` is never above ``L``;
        ``inf`` where the last valid sample is still above ``L`` (not settled within the
        horizon) and for every run whose status is not OK.  Never NaN.

    Raises
    ------
    ParameterError
        If ``fraction`` is not in (0, 1).
    IncompatibleSystemError
        If the controller has no set point (see :func:`error_signal`).
    """
    return _settling_time(_Prepared(traj), fraction)


def _settling_time(p: _Prepared, fraction: float) -> NDArray[np.float64]:
    if not (isinstance(fraction, numbers.Real) and 0.0 < fraction < 1.0):
        raise ParameterError(f"fraction must lie in (0, 1), e.g. 0.02 for the 2 % settling time; got {fraction!r}")
    failed = np.asarray(p.traj.status) != Status.OK
    return _settle(p.t, p.e, p.n, float(fraction), failed)


def overshoot_components(traj: Trajectory) -> NDArray[np.float64]:
    r"""Relative overshoot of each coordinate that has a reference.

    For a coordinate ``y_i`` with reference ``r_i`` and initial offset ``d_i = y_i(t0) - r_i``,

    .. math:: \mathrm{OS}_i = \max\Big(0,\; \max_t \frac{-\operatorname{sign}(d_i)\,(y_i(t) - r_i)}{|d_i|}\Big),

    the largest excursion past the reference on the side opposite to the start, as a fraction
    of the initial offset (0.25 is 25 %).  The coordinates are ``q1, q2`` (two-link arm), ``q``
    (scalar arm) and ``rho1, rho2, rho3`` toward 0 (rigid body).  A component that starts on
    its reference, ``|d_i| <= 1e-12 max_j |d_j|``, has no defined relative overshoot and is
    reported as 0 (and so never sets :func:`overshoot`).  Computed on the valid prefix.

    Returns
    -------
    (B, k) array
        Non-negative fractions [-], never NaN.

    Raises
    ------
    IncompatibleSystemError
        If the controller has no set point (see :func:`error_signal`).
    """
    return _overshoot_components(_Prepared(traj))


def _overshoot_components(p: _Prepared) -> NDArray[np.float64]:
    return _overshoot(p.x, p.r, p.n, OVERSHOOT_SKIP, p.idx)


def overshoot(traj: Trajectory) -> NDArray[np.float64]:
    """The largest :func:`overshoot_components` of each run, ``(B,)`` fractions [-] (0 = none)."""
    return np.max(overshoot_components(traj), axis=1)


def peak_input(traj: Trajectory) -> NDArray[np.float64]:
    """``max_t |u(t)|``, the Euclidean norm of the input vector, over the valid prefix.

    Returns
    -------
    (B,) array
        [N m] for the two-link arm and the rigid body, [N m/s] for the scalar arm (its input is
        the torque rate ``tau``).
    """
    p = _Prepared(traj)
    return _peak(p.u, p.n)


def input_energy(traj: Trajectory) -> NDArray[np.float64]:
    """``int |u|^2 dt`` by the trapezoid rule on the output grid, over the valid prefix.

    The trapezoid rule treats ``u`` as piecewise linear between output samples; under a sample
    period (held input) it is exact only when the output grid contains both sides of each jump.

    Returns
    -------
    (B,) array
        [N^2 m^2 s] for the two-link arm and the rigid body, [N^2 m^2 / s] for the scalar arm;
        0 for a run with a single valid sample.
    """
    p = _Prepared(traj)
    return _energy(p.t, p.u, p.n)


def final_error(traj: Trajectory) -> NDArray[np.float64]:
    """The :func:`error_signal` at each run's last valid sample, ``(B,)`` [rad] or [-].

    For a run that stopped early this is the error when it stopped, not at ``t_final``.
    """
    p = _Prepared(traj)
    return _last(p.e, p.n)


def _resample(traj: Trajectory, grid: ArrayLike) -> NDArray[np.float64]:
    """``u`` linearly interpolated onto ``grid``: ``(B, N, m)``, NaN past a run's valid prefix."""
    g = np.asarray(grid, dtype=np.float64)
    t = traj.t
    if g.ndim != 1 or g.size < 3:
        raise ShapeError(f"grid must be a 1-D array of at least 3 times [s]; got shape {g.shape}")
    if not np.all(np.isfinite(g)) or np.any(np.diff(g) <= 0.0):
        raise ParameterError("grid must hold finite, strictly increasing times [s]")
    if g[0] < t[0] or g[-1] > t[-1]:
        raise ParameterError(
            f"grid must lie inside the output times [{t[0]:g}, {t[-1]:g}] s; got [{g[0]:g}, {g[-1]:g}] s"
        )
    mask, _ = _valid_prefix(traj)
    u = np.where(mask[..., None], traj.u, np.nan)
    i = np.clip(np.searchsorted(t, g, side="right") - 1, 0, t.size - 2)
    w = ((g - t[i]) / (t[i + 1] - t[i]))[None, :, None]
    lo, hi = u[:, i, :], u[:, i + 1, :]
    with np.errstate(invalid="ignore"):
        mid = lo + w * (hi - lo)
    return np.where(w == 0.0, lo, np.where(w == 1.0, hi, mid))


def chattering_index(traj: Trajectory, *, grid: ArrayLike | None = None) -> NDArray[np.float64]:
    r"""Fraction of grid steps on which the control's increment changes sign.

    On the grid ``g_0 < ... < g_{N-1}`` (default the trajectory's output times ``t``; else
    ``u`` linearly interpolated onto ``grid``), for each input component ``u_j``:

    * increments ``d_k = u_j(g_{k+1}) - u_j(g_k)``, ``k = 0 .. N-2``;
    * their signs ``s_k`` in {-1, 0, +1}, with ``s_k = 0`` where ``|d_k| <= 1e-9 (max u_j -
      min u_j)`` (noise floor; a constant input has only zero increments);
    * a reversal at step ``k >= 1`` where ``s_k != 0`` and ``s_k`` is opposite to the last
      non-zero sign before it (zero increments neither reverse nor reset the direction, so a
      held staircase that goes up, pauses and comes down reverses once);
    * the index: the number of reversals divided by ``N - 2``, the most there can be.

    The run's index is the largest over the components.  0 for a monotone (or constant)
    signal, 1 for one that alternates ``+1, -1, +1, ...``; a sinusoid sampled ``P`` times a
    period gives about ``2 / P``.  Only the valid prefix counts (``N`` is its length on the
    grid).  The value depends on the grid: under a sample period ``h``, pass
    ``grid = (k + 0.5) h`` so that each held value is seen once.

    Parameters
    ----------
    traj : Trajectory
    grid : (N,) array, optional
        Strictly increasing times inside ``[t[0], t[-1]]`` [s], ``N >= 3``.

    Returns
    -------
    (B,) array
        Fractions from 0 to 1 (dimensionless); 0 for a run with fewer than 3 valid grid points.

    Raises
    ------
    ShapeError, ParameterError
        If ``grid`` is not a 1-D increasing array of at least 3 times inside the output times.
    """
    return _chattering_index(_Prepared(traj), grid)


def _chattering_index(p: _Prepared, grid: ArrayLike | None) -> NDArray[np.float64]:
    if grid is None:
        return _chatter(p.u, p.n, CHATTER_FLOOR)
    u = np.ascontiguousarray(_resample(p.traj, grid), dtype=np.float64)
    n = np.sum(_prefix(np.all(np.isfinite(u), axis=-1)), axis=1).astype(np.int64)
    return _chatter(u, n, CHATTER_FLOOR)


#: The metrics :func:`evaluate` knows, by name.
NAMES = ("settling_time", "overshoot", "peak_input", "input_energy", "final_error", "chattering_index")


def evaluate(
    traj: Trajectory, names: Sequence[str], *, fraction: float = SETTLING_FRACTION, grid: ArrayLike | None = None
) -> dict[str, NDArray[np.float64]]:
    """Several metrics of ``traj`` at once, ``{name: (B,)}``, each equal to its function's.

    The valid prefix, the set points and the error are computed once for all of them (a sweep
    or a report table asks for four to six metrics of every chunk).

    Parameters
    ----------
    traj : Trajectory
    names : sequence of str
        Among :data:`NAMES`.
    fraction : float
        Band of ``settling_time``.
    grid : (N,) array, optional
        Grid of ``chattering_index``.

    Raises
    ------
    ParameterError
        For an unknown name (the message lists :data:`NAMES`), or as the metric functions do.
    """
    unknown = [n for n in names if n not in NAMES]
    if unknown:
        raise ParameterError(f"unknown metrics {unknown}; lasalle.metrics.evaluate knows {', '.join(NAMES)}")
    p = _Prepared(traj)
    compute = {
        "settling_time": lambda: _settling_time(p, fraction),
        "overshoot": lambda: np.max(_overshoot_components(p), axis=1),
        "peak_input": lambda: _peak(p.u, p.n),
        "input_energy": lambda: _energy(p.t, p.u, p.n),
        "final_error": lambda: _last(p.e, p.n),
        "chattering_index": lambda: _chattering_index(p, grid),
    }
    return {n: compute[n]() for n in names}
