"""Per-run figures of merit of a :class:`~lasalle.Trajectory`: final error, settling, peak input.

The error is the distance to the controller's set point:

==========================  ====================================  =========
controller                  error ``e(t)``                        unit
==========================  ====================================  =========
PassivityArm                ``|q(t) - q_ref|`` (Euclidean)        [rad]
BacksteppingScalarArm       ``|q(t) - q_ref|``                    [rad]
PassivityAttitude           ``|rho(t)|`` (the set point is 0)     [-]
==========================  ====================================  =========

The settling time uses the 2 % criterion relative to the largest error of the run (which for
an arm started at rest is the initial error): the first output time after which ``e`` stays
within ``band * max e``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..controllers import BacksteppingScalarArm, PassivityArm, PassivityAttitude
from ..errors import IncompatibleSystemError, ParameterError
from ..sim import Status, Trajectory

#: Default settling band: 2 % of the run's largest error.
SETTLING_BAND = 0.02


@dataclass(frozen=True, kw_only=True)
class RunSummary:
    """Figures of merit of one run.

    Attributes
    ----------
    run : int
        Index in the batch.
    final_error : float
        ``e`` at the last finite output sample (NaN if there is none) [rad] or [-].
    t_last : float
        Time of that sample [s].
    settling_time : float or None
        2 % settling time [s]; None when the run never settles before it ends or did not
        reach ``t_final``.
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
    """Names and units of :func:`tracking_error` and of the input for ``traj``'s controller.

    Raises
    ------
    IncompatibleSystemError
        If the controller is not one of lasalle's.
    """
    c = traj.controller
    if isinstance(c, PassivityArm):
        return ErrorMeasure(symbol="|q - q_ref|", unit="rad", input_symbol="|u|", input_unit="N m")
    if isinstance(c, BacksteppingScalarArm):
        return ErrorMeasure(symbol="|q - q_ref|", unit="rad", input_symbol="|tau|", input_unit="N m/s")
    if isinstance(c, PassivityAttitude):
        return ErrorMeasure(symbol="|rho|", unit="-", input_symbol="|u|", input_unit="N m")
    raise IncompatibleSystemError(f"no error measure for controller {type(c).__name__}")


def tracking_error(traj: Trajectory) -> NDArray[np.float64]:
    """Distance to the set point, ``(B, T)`` (NaN where the run has stopped).

    Raises
    ------
    IncompatibleSystemError
        If the controller is not one of lasalle's.
    """
    c = traj.controller
    if isinstance(c, PassivityArm):
        return np.linalg.norm(traj.x[..., :2] - c.q_ref, axis=-1)
    if isinstance(c, BacksteppingScalarArm):
        return np.abs(traj.x[..., 0] - c.q_ref)
    if isinstance(c, PassivityAttitude):
        return np.linalg.norm(traj.x[..., :3], axis=-1)
    raise IncompatibleSystemError(f"no error measure for controller {type(c).__name__}")


def settling_time(t: NDArray[np.float64], e: NDArray[np.float64], band: float = SETTLING_BAND) -> float | None:
    """First time after which ``e`` stays within ``band * max(e)``; None if it never does.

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
    if e.size == 0:
        return None
    peak = float(np.max(e))
    if peak == 0.0:
        return float(t[0])
    outside = np.flatnonzero(e > band * peak)
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1]) + 1
    return None if k >= e.size else float(t[k])


def summarize(traj: Trajectory, *, band: float = SETTLING_BAND) -> tuple[RunSummary, ...]:
    """One :class:`RunSummary` per run of ``traj``."""
    err = tracking_error(traj)
    unorm = np.linalg.norm(traj.u, axis=-1)
    valid = traj.valid & np.isfinite(err) & np.isfinite(unorm)
    out = []
    for b in range(traj.n_runs):
        keep = valid[b]
        status = Status(int(traj.status[b]))
        if not keep.any():
            final, t_last, ts, peak = np.nan, 0.0, None, np.nan
        else:
            idx = np.flatnonzero(keep)
            final = float(err[b, idx[-1]])
            t_last = float(traj.t[idx[-1]])
            peak = float(np.max(unorm[b, keep]))
            ts = settling_time(traj.t[keep], err[b, keep], band) if status is Status.OK else None
        out.append(
            RunSummary(
                run=b, final_error=final, t_last=t_last, settling_time=ts, peak_u=peak,
                status=status, description=traj.describe_status(b),
            )
        )
    return tuple(out)
