"""Per-run figures of merit of a :class:`~lasalle.Trajectory` for the CLI and report tables.

The numbers come from :mod:`lasalle.metrics` (the one implementation; definitions in
``docs/metrics.md``): :func:`~lasalle.metrics.final_error`, the 2 % settling time
:func:`~lasalle.metrics.settling_time` (the last time the error is above 2 % of its initial
value) and :func:`~lasalle.metrics.peak_input`.  This module adds the names and units the
tables print, and one :class:`RunSummary` per run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import metrics
from ..errors import ParameterError
from ..sim import Status, Trajectory

#: Default settling band: 2 %.
SETTLING_BAND = metrics.SETTLING_FRACTION


@dataclass(frozen=True, kw_only=True)
class RunSummary:
    """Figures of merit of one run.

    Attributes
    ----------
    run : int
        Index in the batch.
    final_error : float
        ``e`` at the last finite output sample [rad] or [-].
    t_last : float
        Time of that sample [s].
    settling_time : float or None
        2 % settling time [s] (:func:`lasalle.metrics.settling_time`); None where that is
        ``inf``: the run never settles before it ends or did not reach ``t_final``.
    peak_u : float
        ``max_t |u(t)|`` (Euclidean norm over the inputs) over the finite samples.
    status : Status
        How the run ended.
    description : str
        ``'ok'`` or e.g. ``'diverged at t = 2 s'``.
    """

    run: int
    final_error: float
    t_last: float
    settling_time: float | None
    peak_u: float
    status: Status
    description: str


@dataclass(frozen=True, kw_only=True)
class ErrorMeasure:
    """How the error is named in tables and plots."""

    symbol: str  #: e.g. ``'|q - q_ref|'``
    unit: str  #: e.g. ``'rad'``
    input_symbol: str  #: e.g. ``'|u|'``
    input_unit: str  #: e.g. ``'N m'``


def error_measure(traj: Trajectory) -> ErrorMeasure:
    """Names and units of :func:`tracking_error` and of the input for ``traj``'s controller,
    from its declaration: ``|q - q_ref|`` over the set-point states, ``|u|`` over the inputs.

    Raises
    ------
    IncompatibleSystemError
        If the controller declares no set point.
    """
    plant, ctrl = traj.plant, traj.controller
    states = metrics.set_point_states(traj)
    refs = {p.name: p.set_point for p in type(ctrl).parameters() if p.set_point}
    groups = dict(plant.state_groups())
    error = _norm_text(states, groups, {s: name for name, sp in refs.items() for s in sp})
    inputs = plant.input_names
    return ErrorMeasure(symbol=error, unit=_common_unit([plant.state_units[plant.state_names.index(s)] for s in states]),
                        input_symbol=f"|{_group_symbol(inputs, 'u')}|",
                        input_unit=_common_unit(list(plant.input_units)))


def _group_symbol(names: tuple[str, ...], fallback: str) -> str:
    """``q`` for ``(q1, q2)``: the common stem of numbered names, else the one name."""
    if len(names) == 1:
        return names[0]
    stems = {n.rstrip("0123456789") for n in names}
    return stems.pop() if len(stems) == 1 and stems != {""} else fallback


def _norm_text(states: tuple[str, ...], groups: dict[str, tuple[str, ...]], ref_of: dict[str, str]) -> str:
    """``|q - q_ref|``, ``|rho|`` (reference 0), ``|theta - theta_ref|``."""
    sym = _group_symbol(states, "x")
    refs = {ref_of.get(s) for s in states}
    if refs == {None}:
        return f"|{sym}|"
    ref = refs.pop() if len(refs) == 1 else f"{sym}_ref"
    return f"|{sym} - {ref}|"


def _common_unit(units: list[str]) -> str:
    return units[0] if units and all(u == units[0] for u in units) else "mixed"


def tracking_error(traj: Trajectory) -> NDArray[np.float64]:
    """Distance to the set point, ``(B, T)`` (NaN where the run has stopped).

    The same as :func:`lasalle.metrics.error_signal`.

    Raises
    ------
    IncompatibleSystemError
        If the controller has no set point or is not one of lasalle's.
    """
    return metrics.error_signal(traj)


def settling_time(t: NDArray[np.float64], e: NDArray[np.float64], band: float = SETTLING_BAND) -> float | None:
    """Sampled settling time of one error series: the first sample after the last one above
    ``band * max(e)``; None if the last sample is still above.

    An array-level helper kept for callers that hold bare samples; it shares its search with
    :func:`lasalle.metrics.settling_time`, which is the definition the tables use (relative to
    the initial error, with the crossing interpolated between samples).

    Parameters
    ----------
    t : (T,) array
        Sample times [s].
    e : (T,) array
        Non-negative error samples (finite).
    band : float
        Relative band, in (0, 1).

    Raises
    ------
    ParameterError
        If ``band`` is not in (0, 1).
    """
    if not 0.0 < band < 1.0:
        raise ParameterError(f"band must lie in (0, 1); got {band}")
    e = np.asarray(e, dtype=np.float64)
    if e.size == 0:
        return None
    level = np.array([band * float(np.max(e))])
    k = int(metrics._last_above(e[None, :], np.ones((1, e.size), dtype=bool), level)[0])
    if k + 1 >= e.size:
        return None
    return float(t[k + 1])


def summarize(traj: Trajectory, *, band: float = SETTLING_BAND) -> tuple[RunSummary, ...]:
    """One :class:`RunSummary` per run of ``traj``; ``band`` is the settling fraction.

    Raises
    ------
    ParameterError
        If ``band`` is not in (0, 1).
    IncompatibleSystemError
        If the controller has no set point.
    """
    final = metrics.final_error(traj)
    ts = metrics.settling_time(traj, fraction=band)
    peak = metrics.peak_input(traj)
    _, n = metrics._valid_prefix(traj)
    return tuple(
        RunSummary(
            run=b, final_error=float(final[b]), t_last=float(traj.t[n[b] - 1]),
            settling_time=float(ts[b]) if np.isfinite(ts[b]) else None, peak_u=float(peak[b]),
            status=Status(int(traj.status[b])), description=traj.describe_status(b),
        )
        for b in range(traj.n_runs)
    )
