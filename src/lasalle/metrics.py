r"""Figures of merit of a :class:`~lasalle.Trajectory`: one pure function a metric, ``(B,)`` out.

Every function takes a Trajectory (from :func:`lasalle.simulate` or built by hand) and returns
one number per run, batch first and never squeezed (``(B,)`` also for ``B = 1``).  The error is
the distance to the controller's set point:

* ``PassivityArm``: ``e = |q - q_ref|`` (Euclidean) [rad]; components ``q1 - q_ref1``,
  ``q2 - q_ref2``;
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
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .controllers import BacksteppingScalarArm, PassivityArm, PassivityAttitude, ZeroInput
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
# The error and the valid prefix
# ---------------------------------------------------------------------------------------------
def _references(traj: Trajectory, k: int) -> NDArray[np.float64]:
    """Each run's set point ``q_ref``, ``(B, 1, k)`` (or ``(k,)`` when the runs share one).

    With per-run controllers (a gain sweep), each distinct controller object is read once.
    """
    if traj.controllers is None:
        return np.reshape(np.asarray(traj.controller.q_ref, dtype=np.float64), (k,))
    seen: dict[int, NDArray[np.float64]] = {}
    rows = []
    for c in traj.controllers:
        r = seen.get(id(c))
        if r is None:
            r = seen[id(c)] = np.reshape(np.asarray(c.q_ref, dtype=np.float64), (k,))
        rows.append(r)
    return np.stack(rows)[:, None, :]


def _offsets(traj: Trajectory) -> NDArray[np.float64]:
    """Signed offsets ``y_i(t) - r_i`` of the coordinates that have a reference, ``(B, T, k)``.

    The reference is each run's own controller's (``traj.controllers``) where the runs have
    their own, else the shared controller's.
    """
    c = traj.controller
    if isinstance(c, PassivityArm):
        return traj.x[..., :2] - _references(traj, 2)
    if isinstance(c, BacksteppingScalarArm):
        return traj.x[..., :1] - _references(traj, 1)
    if isinstance(c, PassivityAttitude):
        return traj.x[..., :3].copy()
    if isinstance(c, ZeroInput):
        raise IncompatibleSystemError(
            "the ZeroInput controller has no set point, so there is no error to measure; "
            "use a set-point controller (PassivityArm, BacksteppingScalarArm, PassivityAttitude)"
        )
    raise IncompatibleSystemError(
        f"no set point known for controller {type(c).__name__}; the metrics know PassivityArm, "
        "BacksteppingScalarArm and PassivityAttitude"
    )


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
    ok = np.all(np.isfinite(traj.x), axis=-1) & np.all(np.isfinite(traj.u), axis=-1)
    mask = _prefix(ok)
    n = mask.sum(axis=1)
    empty = np.flatnonzero(n == 0)
    if empty.size:
        raise ParameterError(
            f"runs {empty.tolist()} have no finite sample (their first row is not finite); "
            "a Trajectory needs at least x(t0) and u(t0)"
        )
    return mask, n


def _last(a: NDArray[Any], n: NDArray[np.int64]) -> NDArray[Any]:
    """``a[b, n[b] - 1]`` for each run: the value at the last valid sample."""
    return a[np.arange(a.shape[0]), n - 1]


def error_signal(traj: Trajectory) -> NDArray[np.float64]:
    """Distance to the set point along each run.

    Parameters
    ----------
    traj : Trajectory
        Runs of a set-point controller (see the module table).

    Returns
    -------
    (B, T) array
        ``|q - q_ref|`` [rad] for the two-link arm (Euclidean) and the scalar arm, ``|rho|`` [-]
        for the rigid body; NaN in the rows after a run stopped.

    Raises
    ------
    IncompatibleSystemError
        For :class:`~lasalle.ZeroInput` (no set point) or a controller lasalle does not know.
    """
    return np.linalg.norm(_offsets(traj), axis=-1)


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
    if not (isinstance(fraction, numbers.Real) and 0.0 < fraction < 1.0):
        raise ParameterError(f"fraction must lie in (0, 1), e.g. 0.02 for the 2 % settling time; got {fraction!r}")
    e = error_signal(traj)
    mask, n = _valid_prefix(traj)
    e0 = e[:, 0]
    ref = np.where(e0 > 0.0, e0, np.max(np.where(mask, e, 0.0), axis=1))
    level = fraction * ref
    k = _last_above(e, mask, level)
    t = traj.t
    out = np.zeros(traj.n_runs)
    inside = (k >= 0) & (k < n - 1)  # crosses down between samples k and k + 1
    if inside.any():
        b = np.flatnonzero(inside)
        kb = k[b]
        ek, ek1 = e[b, kb], e[b, kb + 1]
        s = (ek - level[b]) / (ek - ek1)  # in (0, 1]: ek > L >= ek1
        out[b] = t[kb] + s * (t[kb + 1] - t[kb]) - t[0]
    out[(k >= 0) & (k == n - 1)] = np.inf
    out[np.asarray(traj.status) != Status.OK] = np.inf
    return out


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
    d = _offsets(traj)
    mask, _ = _valid_prefix(traj)
    d0 = d[:, 0, :]
    scale = np.max(np.abs(d0), axis=1, keepdims=True)
    used = np.abs(d0) > OVERSHOOT_SKIP * scale  # False everywhere when the run starts on r
    past = -np.sign(d0)[:, None, :] * d  # > 0 on the far side of the reference
    past = np.where(mask[..., None], past, -np.inf)
    worst = np.max(past, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(used, np.maximum(worst, 0.0) / np.where(used, np.abs(d0), 1.0), 0.0)
    return rel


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
    mask, _ = _valid_prefix(traj)
    unorm = np.linalg.norm(np.where(mask[..., None], traj.u, 0.0), axis=-1)
    return np.max(unorm, axis=1)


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
    mask, _ = _valid_prefix(traj)
    u2 = np.sum(np.where(mask[..., None], traj.u, 0.0) ** 2, axis=-1)
    pair = mask[:, 1:] & mask[:, :-1]
    dt = np.diff(traj.t)
    return np.sum(np.where(pair, 0.5 * (u2[:, 1:] + u2[:, :-1]) * dt, 0.0), axis=1)


def final_error(traj: Trajectory) -> NDArray[np.float64]:
    """The :func:`error_signal` at each run's last valid sample, ``(B,)`` [rad] or [-].

    For a run that stopped early this is the error when it stopped, not at ``t_final``.
    """
    e = error_signal(traj)
    _, n = _valid_prefix(traj)
    return _last(e, n)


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
        Fractions in [0, 1] [-]; 0 for a run with fewer than 3 valid grid points.

    Raises
    ------
    ShapeError, ParameterError
        If ``grid`` is not a 1-D increasing array of at least 3 times inside the output times.
    """
    if grid is None:
        mask, _ = _valid_prefix(traj)
        u = np.where(mask[..., None], traj.u, np.nan)
    else:
        u = _resample(traj, grid)
        mask = _prefix(np.all(np.isfinite(u), axis=-1))
    d = np.diff(u, axis=1)  # (B, N-1, m)
    m3 = mask[..., None]
    span = np.max(np.where(m3, u, -np.inf), axis=1) - np.min(np.where(m3, u, np.inf), axis=1)  # (B, m)
    with np.errstate(invalid="ignore"):
        big = np.isfinite(d) & (np.abs(d) > CHATTER_FLOOR * span[:, None, :])
    s = np.where(big, np.sign(d), 0.0)
    # sign of the last significant increment before step k (0 where there is none yet)
    k = np.arange(s.shape[1])[None, :, None]
    last = np.maximum.accumulate(np.where(big, k, -1), axis=1)  # (B, N-1, m)
    prev = np.take_along_axis(s, np.maximum(last[:, :-1, :], 0), axis=1) * (last[:, :-1, :] >= 0)
    flips = (s[:, 1:, :] * prev) < 0.0  # (B, N-2, m): step k + 1 reverses the last direction
    n = np.maximum(mask.sum(axis=1) - 2, 0)  # interior samples of the valid prefix
    count = np.sum(flips, axis=1)  # (B, m)
    frac = np.where(n[:, None] > 0, count / np.maximum(n, 1)[:, None], 0.0)
    return np.max(frac, axis=1)
