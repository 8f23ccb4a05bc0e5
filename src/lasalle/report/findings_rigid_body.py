r"""Findings 2 and 3 of the report audit: the rigid body's kinematics and its gain rule.

**Finding 2: which parameter set is the report's equation?**  The report writes
:math:`\dot\rho = (I + [\rho]_\times + \rho\rho^T)\,\omega` and calls :math:`\rho` "the
modified Rodrigues parameter".  The rotation matrix is integrated, :math:`\dot R = R[s\,\omega]_\times`
(body rates, ``R`` body to inertial), beside the report's equation driven by the same test
signal :math:`\omega(t)`; ``R(t)`` is converted to Gibbs and MRP parameters and the rate scale
``s`` is fitted so that the report's :math:`\rho(t)` equals the set's parameters of ``R``.  A set
whose fitted residual is at the integration tolerance is the one the equation tracks, and
``s`` is the factor by which the equation differs from that set's kinematics (Gibbs: exactly
2, since ``H_report = 2 H_gibbs``).  The same fit with inertial rates,
:math:`\dot R = [s\,\omega]_\times R`, checks the sign of :math:`[\rho]_\times`.  Then the 2 %
settling time of the report's gains (k1 = 1, k2 = 12) under each set, with the law derived
for that set and with the report's closed form ``u = -k2 tanh(omega) - 2 k1 rho`` applied
unchanged, and the :func:`lasalle.verify` verdict of each pair.

**Finding 3: the gain rule k2/k1 ~ 10.**  A (k1, k2) grid holding the report's k1 values and
a log-spaced k2 axis is simulated under the report's system (its kinematics and its law);
the k2 of least 2 % settling time is found per k1 and ``k2* = a k1^p`` is fitted by least
squares in log-log.  The linearisation :math:`J\ddot\rho + k_2\dot\rho + 2k_1\rho = 0` (per
principal axis :math:`J_i s^2 + k_2 s + 2k_1`) gives a critical damping
:math:`k_2 = 2\sqrt{2 k_1 J_i}`, i.e. ``p = 1/2``; the critical k2 is computed from the
eigenvalues of a finite-difference Jacobian of the closed loop and compared with the fit.
The report's five gain cases (k1 x4, x1/4, k2 x2, x1/2) are measured under the report's
kinematics and under true MRP kinematics with the derived law.

Every number comes from the computation in :func:`compute`; the only fixed text is the
report's own words and the wording around computed numbers.  Keys: ``docs/findings.md``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from .. import metrics
from .._formula import pure
from ..controllers import AttitudeLaw, PassivityAttitude
from ..errors import LasalleError, ParameterError
from ..kinematics import MRP, Gibbs, ReportRodrigues
from ..kinematics.attitude import coefficients, skew
from ..plants import RigidBody
from ..sim import Dopri5, Status, simulate
from ..verify import verify
from ._finding import Claim, Evidence, FindingResult, Progress, no_progress

SECTION = "rigid_body"


class AttitudeSet(enum.StrEnum):
    """The attitude parameter sets compared by finding 2."""

    REPORT = "report"
    GIBBS = "gibbs"
    MRP = "mrp"


class RateFrame(enum.StrEnum):
    """Frame of the rate that drives the rotation matrix in the kinematics fit."""

    #: ``R_dot = R [omega]x``: body rates, ``R`` body to inertial (lasalle's convention).
    BODY = "body"
    #: ``R_dot = [omega]x R``: the same vector read as an inertial rate (the sign check).
    INERTIAL = "inertial"


def _kinematics(kind: AttitudeSet):
    return {AttitudeSet.REPORT: ReportRodrigues(), AttitudeSet.GIBBS: Gibbs(), AttitudeSet.MRP: MRP()}[kind]


@dataclass(frozen=True, kw_only=True)
class Settings:
    """Every knob of findings 2 and 3; the defaults are the full report run.

    Attributes
    ----------
    k1, k2 : float
        The report's gains [N m] (k1 = 1, k2 = 12).
    rho0 : (3,) tuple
        Initial attitude parameters [-], the report's (-0.02, 0, 0.045).
    omega0 : (3,) tuple
        Initial body rate [rad/s], the report's (0.004, -0.007, 0.017).
    rtol, atol : float
        Dopri5 tolerances of every closed-loop run.
    settling_fraction : float
        Band of the settling time (0.02: the 2 % settling time).
    overshoot_floor : float
        Overshoots (fractions) at most this are "no overshoot", and changes at most this are
        "unchanged": the runs' integration error is far below it.
    signal_amplitude : float
        Amplitude of each axis of the test rate ``omega_i(t) = A sin(f_i t + phi_i)`` [rad/s].
    signal_frequencies, signal_phases : (3,) tuples
        ``f_i`` [rad/s] and ``phi_i`` [rad] of the test rate.
    signal_duration : float
        Length of the test signal [s].
    signal_points : int
        Output samples of the kinematics integration.
    kinematics_rtol : float
        Relative (and absolute) tolerance of the kinematics integration (SciPy DOP853).
    scale_min, scale_max : float
        Range of the fitted rate scale ``s``.
    scale_points : int
        Points of the coarse scale grid (then refined around the best one).
    match_tolerance : float
        A set "matches" when the relative RMS residual at the fitted scale is below this.
    settling_horizon : float
        Horizon of the per-set settling runs [s].
    settling_points : int
        Output samples of those runs.
    verified_sets : tuple of AttitudeSet
        Sets whose (set, law) pairs are verified symbolically (both laws each).
    sweep_k1 : tuple of float
        k1 values of the gain grid [N m]; the report's 0.25, 1, 4 and neighbours for the fit.
    sweep_k2_min, sweep_k2_max : float
        Ends of the log-spaced k2 axis [N m].
    sweep_k2_points : int
        Number of k2 values.
    sweep_horizon : float
        Horizon of the sweep runs [s] (a run still outside the band is "not settled").
    sweep_points : int
        Output samples of each sweep run.
    gain_factors : tuple of (float, float)
        ``(k1 factor, k2 factor)`` of the report's gain cases; the first is the baseline.
    gain_horizon : float
        Horizon of the gain-case runs [s] (long enough for MRP kinematics).
    gain_points : int
        Output samples of each gain-case run.
    plot_points : int
        At most this many samples of a time history go into a figure and its CSV.
    body_horizon : float
        Horizon of the report's closed loop integrated beside the body's true attitude [s].
    body_points : int
        Output samples of that run.
    """

    k1: float = 1.0
    k2: float = 12.0
    rho0: tuple[float, float, float] = (-0.02, 0.0, 0.045)
    omega0: tuple[float, float, float] = (0.004, -0.007, 0.017)
    rtol: float = 1e-9
    atol: float = 1e-12
    settling_fraction: float = 0.02
    overshoot_floor: float = 1e-6
    signal_amplitude: float = 0.2
    signal_frequencies: tuple[float, float, float] = (0.9, 1.3, 2.1)
    signal_phases: tuple[float, float, float] = (0.3, 1.1, 2.0)
    signal_duration: float = 6.0
    signal_points: int = 601
    kinematics_rtol: float = 1e-12
    scale_min: float = 0.5
    scale_max: float = 5.0
    scale_points: int = 91
    match_tolerance: float = 1e-6
    settling_horizon: float = 1000.0
    settling_points: int = 10001
    verified_sets: tuple[AttitudeSet, ...] = (AttitudeSet.REPORT, AttitudeSet.GIBBS, AttitudeSet.MRP)
    sweep_k1: tuple[float, ...] = (0.0625, 0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
    sweep_k2_min: float = 1.0
    sweep_k2_max: float = 100.0
    sweep_k2_points: int = 48
    sweep_horizon: float = 400.0
    sweep_points: int = 4001
    gain_factors: tuple[tuple[float, float], ...] = ((1.0, 1.0), (4.0, 1.0), (0.25, 1.0), (1.0, 2.0), (1.0, 0.5))
    gain_horizon: float = 2500.0
    gain_points: int = 25001
    plot_points: int = 2001
    body_horizon: float = 100.0
    body_points: int = 1001

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "rtol", "atol", "signal_amplitude", "signal_duration", "kinematics_rtol",
                     "scale_min", "match_tolerance", "settling_horizon", "sweep_k2_min", "sweep_horizon",
                     "gain_horizon", "overshoot_floor", "body_horizon"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"Settings.{name} must be a finite number > 0; got {v!r}")
        if not 0.0 < self.settling_fraction < 1.0:
            raise ParameterError(f"Settings.settling_fraction must lie in (0, 1); got {self.settling_fraction!r}")
        if not self.scale_max > self.scale_min:
            raise ParameterError(
                f"Settings.scale_max must exceed scale_min = {self.scale_min}; got {self.scale_max!r}"
            )
        if not self.sweep_k2_max > self.sweep_k2_min:
            raise ParameterError(
                f"Settings.sweep_k2_max must exceed sweep_k2_min = {self.sweep_k2_min}; got {self.sweep_k2_max!r}"
            )
        for name, lo in (("signal_points", 3), ("scale_points", 5), ("settling_points", 3),
                         ("sweep_k2_points", 3), ("sweep_points", 3), ("gain_points", 3), ("plot_points", 3), ("body_points", 3)):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= lo):
                raise ParameterError(f"Settings.{name} must be an integer >= {lo}; got {v!r}")
        for name in ("rho0", "omega0", "signal_frequencies", "signal_phases"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(float(a)) for a in v):
                raise ParameterError(f"Settings.{name} must be three finite numbers; got {v!r}")
        if not any(self.rho0):
            raise ParameterError(
                f"Settings.rho0 must not be zero (the settling band is relative to it); got {self.rho0!r}"
            )
        if len(self.sweep_k1) < 2 or any(not (math.isfinite(k) and k > 0) for k in self.sweep_k1):
            raise ParameterError(f"Settings.sweep_k1 must hold at least two finite values > 0; got {self.sweep_k1!r}")
        if not self.gain_factors or self.gain_factors[0] != (1.0, 1.0):
            raise ParameterError(
                f"Settings.gain_factors must start with the baseline (1.0, 1.0); got {self.gain_factors!r}"
            )
        try:
            object.__setattr__(self, "verified_sets", tuple(AttitudeSet(s) for s in self.verified_sets))
        except ValueError:
            raise ParameterError(
                f"Settings.verified_sets must hold {[m.value for m in AttitudeSet]}; got {self.verified_sets!r}"
            ) from None

    @classmethod
    def reduced(cls) -> Settings:
        """A fast setting for the test suite: coarser grids and shorter horizons, same code."""
        return cls(
            signal_points=201, kinematics_rtol=1e-11, scale_points=46, settling_horizon=500.0,
            settling_points=5001, verified_sets=(AttitudeSet.GIBBS,), sweep_k1=(0.25, 1.0, 4.0),
            sweep_k2_points=16, sweep_horizon=200.0, sweep_points=2001, gain_horizon=2000.0,
            gain_points=8001, plot_points=501, body_horizon=60.0, body_points=601,
        )


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------
def _num(v: float) -> float | None:
    """A finite float for findings.json, None for inf (not settled)."""
    v = float(v)
    return v if math.isfinite(v) else None


def _fmt_s(v: float | None) -> str:
    return "not settled" if v is None else f"{v:.3g} s"


def _pct(v: float) -> str:
    return f"{100.0 * v:.3g} %"


def _solver(s: Settings) -> Dopri5:
    return Dopri5(rtol=s.rtol, atol=s.atol)


def _x0(s: Settings) -> list[list[float]]:
    return [[*map(float, s.rho0), *map(float, s.omega0)]]


def _new_figure(rows: int, cols: int, width: float, height: float) -> tuple[Figure, NDArray[Any]]:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, cols, squeeze=False)


def _thin(n: int, at_most: int) -> NDArray[np.int64]:
    """Indices of at most ``at_most`` evenly spread samples of ``n``, first and last kept."""
    return np.unique(np.linspace(0, n - 1, min(n, at_most)).round().astype(np.int64))


def _rel_rms(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sqrt(mean |a - b|^2) / sqrt(mean |a|^2)`` over the last two axes' time and components;
    inf where ``b`` is not finite (a set that is singular on the path)."""
    num = np.sqrt(np.mean(np.sum((a - b) ** 2, axis=-1), axis=-1))
    den = np.sqrt(np.mean(np.sum(a**2, axis=-1), axis=-1))
    out = num / den
    return np.where(np.isfinite(out), out, np.inf)


# ---------------------------------------------------------------------------------------------
# Finding 2a: which set the report's equation tracks
# ---------------------------------------------------------------------------------------------
def rate_signal(s: Settings, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """The test body rate ``omega_i(t) = A sin(f_i t + phi_i)``: ``t (T,) -> (T, 3)`` [rad/s]."""
    f = np.asarray(s.signal_frequencies, dtype=np.float64)
    ph = np.asarray(s.signal_phases, dtype=np.float64)
    return s.signal_amplitude * np.sin(np.asarray(t, dtype=np.float64)[..., None] * f + ph)


def integrate_rotation(s: Settings, scales: NDArray[np.float64], frames: Sequence[RateFrame],
                       t_eval: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrices driven by ``scale * omega(t)``, from ``R(0) = I``.

    ``R_dot = R [s omega]x`` (BODY) or ``[s omega]x R`` (INERTIAL), integrated together with
    SciPy's DOP853 at ``rtol = atol = kinematics_rtol``.

    Parameters
    ----------
    scales : (n,) array
        Rate scales ``s`` [-].
    frames : n RateFrame
    t_eval : (T,) array
        Output times [s].

    Returns
    -------
    (n, T, 3, 3) array
    """
    from scipy.integrate import solve_ivp

    scales = np.asarray(scales, dtype=np.float64)
    body = np.array([RateFrame(f) is RateFrame.BODY for f in frames])
    if body.shape != scales.shape:
        raise ParameterError(f"frames must hold one frame per scale ({scales.shape[0]}); got {len(body)}")
    n = scales.shape[0]

    def rhs(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
        R = y.reshape(n, 3, 3)
        w = scales[:, None] * rate_signal(s, np.array([t]))[0]
        W = np.zeros((n, 3, 3))
        W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
        W[:, 1, 0], W[:, 2, 0], W[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
        return np.where(body[:, None, None], R @ W, W @ R).ravel()

    y0 = np.tile(np.eye(3).ravel(), n)
    sol = solve_ivp(rhs, (0.0, float(t_eval[-1])), y0, method="DOP853", t_eval=t_eval,
                    rtol=s.kinematics_rtol, atol=s.kinematics_rtol)
    if sol.status != 0:
        raise LasalleError(
            f"the rotation-matrix integration failed: {sol.message}; lower signal_amplitude or raise kinematics_rtol"
        )
    return sol.y.reshape(n, 3, 3, -1).transpose(0, 3, 1, 2)


def integrate_parameter_sets(s: Settings, t_eval: NDArray[np.float64]) -> dict[AttitudeSet, NDArray[np.float64]]:
    """Each set's own kinematics ``rho_dot = H(rho) omega(t)`` from ``rho(0) = 0``.

    ``H = alpha I + beta [rho]x + gamma rho rho^T`` with each set's ``(alpha, beta, gamma)``
    from lasalle's ``kinematics.attitude.coefficients`` (the formula the simulator compiles,
    run on NumPy); DOP853 at ``kinematics_rtol``.  Returns ``{set: (T, 3) array}``.
    """
    from scipy.integrate import solve_ivp

    sets = tuple(AttitudeSet)
    codes = [_kinematics(k).code for k in sets]
    coef = pure(coefficients)

    def rhs(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
        w = rate_signal(s, np.array([t]))[0]
        r = y.reshape(len(sets), 3)
        out = np.empty_like(r)
        for i, code in enumerate(codes):
            a, b, c = coef(code, r[i] @ r[i])
            out[i] = a * w + b * np.cross(r[i], w) + c * r[i] * (r[i] @ w)
        return out.ravel()

    sol = solve_ivp(rhs, (0.0, float(t_eval[-1])), np.zeros(3 * len(sets)), method="DOP853", t_eval=t_eval,
                    rtol=s.kinematics_rtol, atol=s.kinematics_rtol)
    if sol.status != 0:
        raise LasalleError(
            f"the parameter-set integration failed: {sol.message}; lower signal_amplitude or raise kinematics_rtol"
        )
    y = sol.y.T.reshape(-1, len(sets), 3)
    return {k: y[:, i, :] for i, k in enumerate(sets)}


def parameters_of(kind: AttitudeSet, R: NDArray[np.float64]) -> NDArray[np.float64]:
    """Gibbs or MRP parameters of ``R (..., 3, 3)`` (inf where Gibbs is singular)."""
    if kind is AttitudeSet.GIBBS:
        return Gibbs().from_rotation_matrix(R)
    if kind is AttitudeSet.MRP:
        return MRP().from_rotation_matrix(R)
    raise ParameterError(f"kind must be AttitudeSet.GIBBS or AttitudeSet.MRP (a set with an attitude); got {kind!r}")


@dataclass(frozen=True)
class _ScaleFit:
    kind: AttitudeSet
    frame: RateFrame
    scale: float
    residual: float


#: "rho_3 did not even converge even after 35 iterations" (the report, III.C, k1 x1/4).
REPORT_RHO3_ITERATIONS = 35

#: Gauss-Newton refinements of the fitted rate scale (an exact match converges in 2-3), and
#: the step below which a candidate counts as converged.
GAUSS_NEWTON_STEPS = 8
GAUSS_NEWTON_TOL = 1e-10

_CANDIDATES = ((AttitudeSet.GIBBS, RateFrame.BODY), (AttitudeSet.MRP, RateFrame.BODY),
               (AttitudeSet.GIBBS, RateFrame.INERTIAL), (AttitudeSet.MRP, RateFrame.INERTIAL))


def _residuals(rho: NDArray[np.float64], R: NDArray[np.float64], kind: AttitudeSet) -> NDArray[np.float64]:
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _rel_rms(rho[None], parameters_of(kind, R))


def fit_scales(s: Settings, t: NDArray[np.float64], rho_report: NDArray[np.float64]):
    """Fit the rate scale of every (set, frame) candidate to the report's ``rho(t)``.

    A coarse grid of ``scale_points`` scales, then Gauss-Newton steps from each candidate's
    best grid point on the residual vector ``rho_report(t) - P(R_s(t))`` (its derivative in
    ``s`` by a forward difference of a second integration), each step clipped to one grid
    spacing; they stop when a step is below ``1e-12`` or after :data:`GAUSS_NEWTON_STEPS`.
    The residual at the final scale is recomputed by a fresh integration.

    Returns
    -------
    grid : (S,) array
        The coarse scales [-].
    coarse : dict (set, frame) -> (S,) array
        Relative RMS residual on the grid (inf where the set is singular on the path).
    fits : dict (set, frame) -> _ScaleFit
    R_fit : (4, T, 3, 3) array
        Rotation matrices at each candidate's fitted scale, in the order of ``_CANDIDATES``.
    """
    grid = np.linspace(s.scale_min, s.scale_max, s.scale_points)
    h = grid[1] - grid[0]
    frames = (RateFrame.BODY, RateFrame.INERTIAL)
    R = integrate_rotation(s, np.tile(grid, 2), [f for f in frames for _ in grid], t)
    coarse: dict[tuple[AttitudeSet, RateFrame], NDArray[np.float64]] = {}
    for kind, frame in _CANDIDATES:
        sub = R[frames.index(frame) * grid.size:(frames.index(frame) + 1) * grid.size]
        coarse[(kind, frame)] = _residuals(rho_report, sub, kind)
    sc = np.array([grid[int(np.argmin(coarse[c]))] for c in _CANDIDATES])
    cand_frames = [c[1] for c in _CANDIDATES]
    delta = 1e-6
    active = np.ones(sc.size, dtype=bool)
    for _ in range(GAUSS_NEWTON_STEPS):
        ids = np.flatnonzero(active)
        fr = [cand_frames[i] for i in ids]
        Rp = integrate_rotation(s, np.concatenate([sc[ids], sc[ids] + delta]), fr * 2, t)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for j, i in enumerate(ids):
                kind = _CANDIDATES[i][0]
                p0 = parameters_of(kind, Rp[j])
                e0 = (rho_report - p0).ravel()
                de = (parameters_of(kind, Rp[j + ids.size]) - p0).ravel() / delta
                step = 0.0
                if np.all(np.isfinite(e0)) and np.all(np.isfinite(de)) and de @ de > 0:
                    step = float(np.clip((de @ e0) / (de @ de), -h, h))
                sc[i] = np.clip(sc[i] + step, s.scale_min, s.scale_max)
                active[i] = abs(step) > GAUSS_NEWTON_TOL
        if not active.any():
            break
    Rv = integrate_rotation(s, sc, cand_frames, t)
    fits = {c: _ScaleFit(kind=c[0], frame=c[1], scale=float(sc[i]),
                         residual=float(_residuals(rho_report, Rv[i:i + 1], c[0])[0]))
            for i, c in enumerate(_CANDIDATES)}
    return grid, coarse, fits, Rv


def h_ratio(kind: AttitudeSet, n: int = 64, seed: int = 0) -> tuple[float, float]:
    """Least-squares factor ``f`` with ``H_report ~ f H_set`` over ``n`` random ``rho`` in
    ``[-1, 1]^3``, and the largest entry of ``|H_report - f H_set|`` (0 for an exact multiple)."""
    rho = np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 3))
    Hr = ReportRodrigues().H(rho)
    Hs = _kinematics(kind).H(rho)
    f = float(np.sum(Hr * Hs) / np.sum(Hs * Hs))
    return f, float(np.max(np.abs(Hr - f * Hs)))


# ---------------------------------------------------------------------------------------------
# Closed-loop runs
# ---------------------------------------------------------------------------------------------
def _run(s: Settings, kind: AttitudeSet, law: AttitudeLaw, k1: float, k2: float, horizon: float, points: int):
    plant = RigidBody(kinematics=_kinematics(kind))
    ctrl = PassivityAttitude(k1=k1, k2=k2, law=law)
    return simulate(plant, ctrl, _x0(s), horizon, solver=_solver(s), t_eval=np.linspace(0.0, horizon, points))


def _settle(s: Settings, tr) -> float:
    return float(metrics.settling_time(tr, fraction=s.settling_fraction)[0])


def _overshoot(s: Settings, tr) -> float:
    os_ = float(metrics.overshoot(tr)[0])
    return 0.0 if os_ <= s.overshoot_floor else os_


def body_attitude_run(s: Settings) -> dict[str, NDArray[np.float64]]:
    """The report's closed loop (its kinematics and law) with the body's real attitude beside it.

    State ``[rho, omega, R_mrp, R_gibbs, R_2, R_rotvec]``: the closed loop from
    ``RigidBody.dynamics`` and ``PassivityAttitude.u`` (the formulas the simulator compiles);
    ``R_mrp``, ``R_gibbs`` and ``R_rotvec`` the body's attitude ``R_dot = R [omega]x`` started
    from ``rho(0)`` read as MRP (as the report names it), as a Gibbs vector and as a rotation
    vector (what ``rho`` is to first order); ``R_2`` driven by ``2 omega`` from the Gibbs
    reading (whose Gibbs vector the report's ``rho`` should equal).  SciPy DOP853 at
    ``rtol = kinematics_rtol``, ``atol = 1e-3 kinematics_rtol``.

    Returns
    -------
    dict
        ``t (T,)`` [s], ``rho (T, 3)`` [-], ``omega (T, 3)`` [rad/s] and ``R_mrp``, ``R_gibbs``,
        ``R_2``, ``R_rotvec`` ``(T, 3, 3)``.
    """
    from scipy.integrate import solve_ivp

    plant = RigidBody(kinematics=ReportRodrigues())
    ctrl = PassivityAttitude(k1=s.k1, k2=s.k2, law=AttitudeLaw.DERIVED)
    rho0 = np.asarray(s.rho0, dtype=np.float64)

    def rhs(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
        x = y[:6]
        W = skew(x[3:])
        R = y[6:].reshape(4, 3, 3)
        dR = np.stack([R[0] @ W, R[1] @ W, R[2] @ (2.0 * W), R[3] @ W])
        return np.concatenate([plant.dynamics(x, ctrl.u(plant, x)), dR.ravel()])

    from scipy.spatial.transform import Rotation

    Rg = Gibbs().to_rotation_matrix(rho0)
    Rv = Rotation.from_rotvec(rho0).as_matrix()
    y0 = np.concatenate([rho0, np.asarray(s.omega0, dtype=np.float64), MRP().to_rotation_matrix(rho0).ravel(),
                         Rg.ravel(), Rg.ravel(), Rv.ravel()])
    t = np.linspace(0.0, s.body_horizon, s.body_points)
    sol = solve_ivp(rhs, (0.0, s.body_horizon), y0, method="DOP853", t_eval=t, rtol=s.kinematics_rtol,
                    atol=1e-3 * s.kinematics_rtol)
    if sol.status != 0:
        raise LasalleError(f"the closed loop with the body's attitude failed: {sol.message}")
    y = sol.y.T
    R = y[:, 6:].reshape(-1, 4, 3, 3)
    return {"t": t, "rho": y[:, :3], "omega": y[:, 3:6], "R_mrp": R[:, 0], "R_gibbs": R[:, 1], "R_2": R[:, 2],
            "R_rotvec": R[:, 3]}


def rotation_angle(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angle of the rotation ``R (..., 3, 3)`` from the identity [rad], in [0, pi]."""
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    S = R - np.swapaxes(R, -1, -2)
    sn = 0.5 * np.linalg.norm(np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], -1), axis=-1)
    return np.arctan2(sn, c)


def _body_figure(s: Settings, run: Mapping[str, NDArray[np.float64]]) -> Evidence:
    t = run["t"]
    nr = np.linalg.norm(run["rho"], axis=-1)
    series = {
        "t_s": t,
        "true_angle_deg_mrp_reading": np.degrees(rotation_angle(run["R_mrp"])),
        "true_angle_deg_gibbs_reading": np.degrees(rotation_angle(run["R_gibbs"])),
        "angle_deg_rho_read_as_mrp": np.degrees(4.0 * np.arctan(nr)),
        "angle_deg_rho_read_as_gibbs": np.degrees(2.0 * np.arctan(nr)),
        "true_angle_deg_rotvec_reading": np.degrees(rotation_angle(run["R_rotvec"])),
        "angle_deg_rho_read_as_rotvec": np.degrees(nr),
    }
    fig, ax = _new_figure(1, 1, 8.0, 4.6)
    a = ax[0, 0]
    a.plot(t, series["true_angle_deg_mrp_reading"], "-", color="C0", label="body, rho(0) read as MRP")
    a.plot(t, series["angle_deg_rho_read_as_mrp"], "--", color="C0", label="what rho(t) says, read as MRP")
    a.plot(t, series["true_angle_deg_gibbs_reading"], "-", color="C1", label="body, rho(0) read as Gibbs")
    a.plot(t, series["angle_deg_rho_read_as_gibbs"], "--", color="C1", label="what rho(t) says, read as Gibbs")
    a.plot(t, series["true_angle_deg_rotvec_reading"], "-", color="C2", label="body, rho(0) read as rotation vector")
    a.plot(t, series["angle_deg_rho_read_as_rotvec"], "--", color="C2",
           label="what rho(t) says, read as rotation vector")
    a.set_xlabel("time t [s]")
    a.set_ylabel("rotation angle from the target [deg]")
    a.set_title("The report's closed loop: the body's attitude beside what rho says")
    a.grid(True, alpha=0.3)
    a.legend(fontsize="small", loc="best")
    return Evidence(
        name="rigid_body_true_attitude", title="Where the body really ends under the report's kinematics",
        figure=fig, series=series,
        caption=(f"Report kinematics and law, k1 = {s.k1:g} N m, k2 = {s.k2:g} N m, rho(0) = {s.rho0}, omega(0) = "
                 f"{s.omega0} rad/s. Solid: rotation angle [deg] of the body's attitude R_dot = R [omega(t)]x "
                 f"integrated beside the loop from rho(0) read as MRP, Gibbs vector or rotation vector; dashed: the "
                 f"angle rho(t) stands for under that reading (4 atan|rho|, 2 atan|rho|, |rho|). SciPy DOP853, rtol = "
                 f"{s.kinematics_rtol:g}."),
    )


def verdicts_of(s: Settings) -> dict[str, dict[str, Any]]:
    """``lasalle.verify`` of each (set in ``verified_sets``, law) pair at the report's gains.

    Returns ``{set: {law: {"verdict", "V_dot", "counterexample", "conclusion", "argument"}}}`` (plain
    JSON values; the conclusion and its argument are the stability verdict of the whole
    Lyapunov / LaSalle argument, :mod:`lasalle.verify.stability`).
    """
    verdicts: dict[str, dict[str, Any]] = {}
    for kind in s.verified_sets:
        verdicts[kind.value] = {}
        for law in (AttitudeLaw.DERIVED, AttitudeLaw.REPORT_CLOSED_FORM):
            cert = verify(RigidBody(kinematics=_kinematics(kind)), PassivityAttitude(k1=s.k1, k2=s.k2, law=law),
                          region=None)
            verdicts[kind.value][law.value] = {
                "verdict": cert.verdict.value,
                "V_dot": str(cert.V_dot),
                "counterexample": None if cert.counterexample is None else cert.counterexample.to_json(),
                "conclusion": cert.conclusion,
                "argument": cert.argument,
            }
    return verdicts


def _peak_rise(tr) -> float:
    """``max_t |rho(t)| / |rho(0)| - 1``: how far the initial rate carries |rho| above its start [-]."""
    e = metrics.error_signal(tr)[0]
    return float(max(0.0, np.max(e[np.isfinite(e)]) / e[0] - 1.0))


def linearised_jacobian(kind: AttitudeSet, law: AttitudeLaw, k1: float, k2: float,
                        eps: float = 1e-7) -> NDArray[np.float64]:
    """Central-difference Jacobian ``(6, 6)`` of the closed loop at the origin [1/s].

    Built from the plant's and the controller's NumPy formulas (``RigidBody.dynamics``,
    ``PassivityAttitude.u``), the ones the simulator compiles.
    """
    plant = RigidBody(kinematics=_kinematics(kind))
    ctrl = PassivityAttitude(k1=k1, k2=k2, law=law)
    E = eps * np.eye(6)
    f = lambda x: plant.dynamics(x, ctrl.u(plant, x))
    return ((f(E) - f(-E)) / (2.0 * eps)).T


def critical_k2(kind: AttitudeSet, k1: float, lo: float = 1e-3, hi: float = 1e4) -> float:
    """Smallest k2 [N m] at which every eigenvalue of the linearised closed loop is real
    (critical damping of the slowest-to-damp axis), by bisection in log k2 on the
    eigenvalues of :func:`linearised_jacobian` (derived law)."""
    def oscillates(k2: float) -> bool:
        lam = np.linalg.eigvals(linearised_jacobian(kind, AttitudeLaw.DERIVED, k1, k2))
        return bool(np.max(np.abs(lam.imag)) > 1e-9 * np.max(np.abs(lam)))

    if oscillates(hi) or not oscillates(lo):
        raise ParameterError(f"critical k2 for k1 = {k1} is not bracketed by [{lo}, {hi}] N m")
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if oscillates(mid) else (lo, mid)
    return hi


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------
_SET_LABEL = {AttitudeSet.REPORT: "report eq.", AttitudeSet.GIBBS: "Gibbs", AttitudeSet.MRP: "MRP"}
_SET_WORDS = {AttitudeSet.GIBBS: "Gibbs (classical Rodrigues)", AttitudeSet.MRP: "modified Rodrigues"}
_SYSTEM_WORDS = {
    AttitudeSet.REPORT: "the report kinematics and its closed-form law (= the law derived for it)",
    AttitudeSet.MRP: "MRP kinematics (what the report names) with the law derived for it",
}
_FRAME_WORDS = {"body": "R_dot = R [omega]x", "inertial": "R_dot = [omega]x R", "neither": "no rate frame fits"}
_FOLLOWS_WORDS = {"ratio": "ratio rule", "sqrt": "square-root law", "other": "neither law", "undetermined": "no fitted law"}


def _kinematics_figures(s: Settings, t, errs: Mapping[str, NDArray[np.float64]], grid, coarse,
                        fits) -> tuple[Evidence, Evidence]:
    fig, ax = _new_figure(1, 1, 8.0, 4.6)
    a = ax[0, 0]
    for label, e in errs.items():
        a.semilogy(t, np.maximum(e, 1e-18), label=label, linewidth=1.3)
    a.set_xlabel("time t [s]")
    a.set_ylabel("|parameters - parameters of R(t)| [-]")
    a.set_title("Attitude kinematics: each equation against the integrated rotation matrix")
    a.grid(True, alpha=0.3)
    a.legend(fontsize="small", loc="best")
    ev1 = Evidence(
        name="rigid_body_kinematics_error", title="Which parameter set the report's kinematics tracks",
        figure=fig, series={"t_s": t, **{k.replace(" ", "_"): v for k, v in errs.items()}},
        caption=(
            f"Error norm [-] of each set's parameters, integrated from their own equation, against the parameters "
            f"of R(t) from R_dot = R [s omega]x (body rates, R(0) = I), for the test rate "
            f"omega_i = {s.signal_amplitude:g} sin(f_i t + phi_i) rad/s, f = {s.signal_frequencies} rad/s, "
            f"phi = {s.signal_phases} rad, over {s.signal_duration:g} s. SciPy DOP853, rtol = atol = "
            f"{s.kinematics_rtol:g}; errors below 1e-18 drawn at 1e-18."
        ),
    )
    fig2, ax2 = _new_figure(1, 1, 8.0, 4.6)
    b = ax2[0, 0]
    for (kind, frame), r in coarse.items():
        style = "-" if frame is RateFrame.BODY else "--"
        b.semilogy(grid, np.where(np.isfinite(r), r, np.nan), style, label=f"{_SET_LABEL[kind]}, {frame.value} rates")
        f = fits[(kind, frame)]
        b.plot([f.scale], [max(f.residual, 1e-18)], "o", color=b.lines[-1].get_color())
        b.annotate(f"s = {f.scale:.6g}", (f.scale, max(f.residual, 1e-18)), textcoords="offset points",
                   xytext=(4, 6), fontsize="small")
    b.set_xlabel("rate scale s [-] (R driven by s omega)")
    b.set_ylabel("relative RMS residual [-]")
    b.set_title("Fitted rate scale: report's rho(t) against the set's parameters of R(t)")
    b.grid(True, alpha=0.3)
    b.legend(fontsize="small", loc="best")
    series = {"scale": grid}
    for (kind, frame), r in coarse.items():
        series[f"residual_{kind.value}_{frame.value}"] = np.where(np.isfinite(r), r, np.nan)
    ev2 = Evidence(
        name="rigid_body_kinematics_scale", title="Rate scale that maps the report's equation onto a set",
        figure=fig2, series=series,
        caption=(
            f"Relative RMS residual [-] between the report's rho(t) (its equation driven by omega) and the "
            f"Gibbs / MRP parameters of R(t) integrated with s omega, body (R_dot = R [s omega]x) and inertial "
            f"(R_dot = [s omega]x R) rates, on {grid.size} scales in [{s.scale_min:g}, {s.scale_max:g}]; dots: the "
            f"refined minimum of each. NaN (gap) where the Gibbs vector is singular on the path. SciPy DOP853, "
            f"rtol = atol = {s.kinematics_rtol:g}."
        ),
    )
    return ev1, ev2


def _settling_by_set_figure(s: Settings, runs: Mapping[tuple[AttitudeSet, AttitudeLaw], Any],
                            settle: Mapping[tuple[AttitudeSet, AttitudeLaw], float | None]) -> Evidence:
    fig, ax = _new_figure(1, 1, 8.0, 4.8)
    a = ax[0, 0]
    t = next(iter(runs.values())).t
    idx = _thin(t.size, s.plot_points)
    series: dict[str, NDArray[np.float64]] = {"t_s": t[idx]}
    for i, ((kind, law), tr) in enumerate(runs.items()):
        e = metrics.error_signal(tr)[0]
        y = e / e[0]
        style = "-" if law is AttitudeLaw.DERIVED else "--"
        a.semilogy(t[idx], y[idx], style, color=f"C{list(AttitudeSet).index(kind)}",
                   label=f"{_SET_LABEL[kind]}, {law.value} law: {_fmt_s(settle[(kind, law)])}")
        series[f"norm_rho_rel_{kind.value}_{law.value}"] = y[idx]
    a.axhline(s.settling_fraction, color="0.4", linestyle=":", linewidth=1.0,
              label=f"{100 * s.settling_fraction:g} % band")
    a.set_xlabel("time t [s]")
    a.set_ylabel("|rho(t)| / |rho(0)| [-]")
    a.set_title(f"Settling under each parameter set, k1 = {s.k1:g} N m, k2 = {s.k2:g} N m")
    a.grid(True, alpha=0.3)
    a.legend(fontsize="small", loc="best")
    return Evidence(
        name="rigid_body_settling_by_set", title="The report's gains under each attitude parameter set",
        figure=fig, series=series,
        caption=(
            f"|rho|/|rho(0)| [-] from rho(0) = {s.rho0}, omega(0) = {s.omega0} rad/s, read in each set's own "
            f"parameters; solid: law derived for the set (u = -k2 tanh(omega) - H^T grad W), dashed: the report's "
            f"closed form u = -k2 tanh(omega) - 2 k1 rho. Dopri5, rtol = {s.rtol:g}, atol = {s.atol:g}, "
            f"horizon {s.settling_horizon:g} s; settling time = last time above {100 * s.settling_fraction:g} % [s]."
        ),
    )


def _sweep_figures(s: Settings, k1s, k2s, T, OS, best, fit, crit) -> tuple[Evidence, Evidence, Evidence]:
    solver = f"Dopri5, rtol = {s.rtol:g}, atol = {s.atol:g}, horizon {s.sweep_horizon:g} s"
    fig, ax = _new_figure(1, 1, 8.0, 5.0)
    a = ax[0, 0]
    series: dict[str, NDArray[np.float64]] = {"k2_Nm": k2s}
    for i, k1 in enumerate(k1s):
        y = np.where(np.isfinite(T[i]), T[i], np.nan)
        a.loglog(k2s, y, "-", color=f"C{i % 10}", label=f"k1 = {k1:g} N m", linewidth=1.2)
        if best[i]["k2"] is not None:
            a.plot([best[i]["k2"]], [best[i]["settling_time"]], "o", color=f"C{i % 10}")
        series[f"settling_time_s_k1_{k1:g}"] = y
    a.set_xlabel("rate gain k2 [N m]")
    a.set_ylabel(f"{100 * s.settling_fraction:g} % settling time [s]")
    a.set_title("Settling time against k2 for each k1 (dots: best k2)")
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize="small", ncol=3, loc="best")
    ev1 = Evidence(
        name="rigid_body_settling_vs_k2", title="Settling time over the (k1, k2) grid",
        figure=fig, series=series,
        caption=(f"Report kinematics and law, rho(0) = {s.rho0}, omega(0) = {s.omega0} rad/s; "
                 f"{len(k2s)} log-spaced k2 in [{s.sweep_k2_min:g}, {s.sweep_k2_max:g}] N m. {solver}; gaps: not "
                 f"settled within the horizon. Settling time [s]: last time |rho| > {100 * s.settling_fraction:g} % "
                 f"of |rho(0)|."),
    )
    fig2, ax2 = _new_figure(1, 1, 7.0, 5.0)
    b = ax2[0, 0]
    kb = np.array([r["k1"] for r in best])
    k2b = np.array([np.nan if r["k2"] is None else r["k2"] for r in best])
    b.loglog(kb, k2b, "o", label="best k2 on the grid")
    kk = np.geomspace(min(k1s), max(k1s), 50)
    if fit["exponent"] is not None:
        b.loglog(kk, fit["prefactor"] * kk ** fit["exponent"], "-",
                 label=f"fit k2* = {fit['prefactor']:.3g} k1^{fit['exponent']:.3f}")
    b.loglog(k1s, crit, "s--", mfc="none", label="critical damping of the linearisation")
    b.loglog(kk, 10.0 * kk, ":", color="0.4", label="report's rule k2 = 10 k1")
    b.set_xlabel("attitude gain k1 [N m]")
    b.set_ylabel("rate gain k2 [N m]")
    b.set_title("Best k2 against k1")
    b.grid(True, which="both", alpha=0.3)
    b.legend(fontsize="small", loc="best")
    fitted = (fit["prefactor"] * np.asarray(k1s) ** fit["exponent"] if fit["exponent"] is not None
              else np.full(len(k1s), np.nan))
    ev2 = Evidence(
        name="rigid_body_best_k2_law", title="The law the best k2 follows",
        figure=fig2,
        series={"k1_Nm": np.asarray(k1s, dtype=np.float64), "best_k2_Nm": k2b, "fit_k2_Nm": fitted,
                "critical_k2_Nm": np.asarray(crit, dtype=np.float64)},
        caption=(f"Best k2 [N m] (least {100 * s.settling_fraction:g} % settling time on the grid; {solver}) per k1 "
                 f"[N m], the least-squares fit in log-log, the k2 of critical damping from the eigenvalues of a "
                 f"central-difference Jacobian of the closed loop at 0, and the report's ratio k2/k1 = 10."),
    )
    fig3, ax3 = _new_figure(1, 2, 11.0, 4.6)
    yy = np.arange(len(k1s))
    for c, (data, label, cmap) in enumerate(((T, "settling time [s]", "viridis"),
                                            (100.0 * OS, "overshoot [%]", "magma"))):
        m = ax3[0, c]
        img = m.pcolormesh(k2s, yy, np.ma.masked_invalid(np.where(np.isfinite(data), data, np.nan)),
                           shading="nearest", cmap=cmap)
        m.set_xscale("log")
        m.set_yticks(yy, [f"{k:g}" for k in k1s])
        m.set_xlabel("rate gain k2 [N m]")
        m.set_ylabel("attitude gain k1 [N m]")
        m.set_title(label.split(" [")[0].capitalize() + " over (k1, k2)")
        fig3.colorbar(img, ax=m, label=label)
        if c == 0:
            m.plot(k2b, yy, "*", color="w", markeredgecolor="k", markersize=11, label="best k2")
            m.legend(fontsize="small", loc="lower right")
    K1, K2 = np.meshgrid(np.asarray(k1s, dtype=np.float64), k2s, indexing="ij")
    ev3 = Evidence(
        name="rigid_body_gain_heatmap", title="Settling time and overshoot over (k1, k2)",
        figure=fig3,
        series={"k1_Nm": K1.ravel(), "k2_Nm": K2.ravel(),
                "settling_time_s": np.where(np.isfinite(T), T, np.nan).ravel(), "overshoot": OS.ravel()},
        caption=(f"Report kinematics and law; {solver}. Settling time [s] ({100 * s.settling_fraction:g} % of "
                 f"|rho(0)|; blank/NaN: not settled within the horizon) and overshoot [%] (lasalle.metrics.overshoot: "
                 f"largest excursion of a rho component past 0, relative to its initial value; rho2 starts at 0 and "
                 f"is left out; below {s.overshoot_floor:g} counted as 0)."),
    )
    return ev1, ev2, ev3


def _gain_figures(s: Settings, cases: Sequence[Mapping[str, Any]], runs) -> tuple[Evidence, Evidence]:
    out = []
    for kind in (AttitudeSet.REPORT, AttitudeSet.MRP):
        trs = [runs[(i, kind)] for i in range(len(cases))]
        t = trs[0].t
        # draw to 1.5 x the slowest settling time (the whole horizon if none settled)
        ends = [c[kind.value]["settling_time"] for c in cases]
        t_end = min(t[-1], 1.5 * max(e for e in ends if e is not None)) if any(e is not None for e in ends) else t[-1]
        keep = np.flatnonzero(t <= t_end)
        idx = keep[_thin(keep.size, s.plot_points)]
        if kind is AttitudeSet.MRP:  # a logarithmic time axis: half the samples log-spaced
            tl = np.geomspace(max(t[1], 1e-4 * t_end), t_end, s.plot_points // 2)
            idx = np.unique(np.concatenate([idx[:: 2], np.searchsorted(t, tl).clip(0, keep[-1])]))
        fig, ax = _new_figure(3, 1, 8.0, 8.5)
        series: dict[str, NDArray[np.float64]] = {"t_s": t[idx]}
        for i, (c, tr) in enumerate(zip(cases, trs)):
            lab = f"{c['case']}: k1 = {c['k1']:g}, k2 = {c['k2']:g}"
            nr = np.linalg.norm(tr.x[0, :, :3], axis=-1)
            r3 = tr.x[0, :, 2]
            nu = np.linalg.norm(tr.u[0], axis=-1)
            for a, y in zip(ax[:, 0], (nr, r3, nu)):
                a.plot(t[idx], y[idx], color=f"C{i}", label=lab, linewidth=1.2)
            key = c["case"].replace(" ", "_").replace("/", "_")
            series[f"norm_rho_{key}"] = nr[idx]
            series[f"rho3_{key}"] = r3[idx]
            series[f"norm_u_Nm_{key}"] = nu[idx]
        sym = "rho" if kind is AttitudeSet.REPORT else "sigma (MRP)"
        ax[0, 0].set_ylabel(f"|{sym}| [-]")
        ax[1, 0].set_ylabel(f"{sym} component 3 [-]")
        ax[2, 0].set_ylabel("|u| [N m]")
        ax[2, 0].set_xlabel("time t [s]" + (" (linear to 10 s, then logarithmic)" if kind is AttitudeSet.MRP else ""))
        ax[0, 0].set_title(f"Gain study under {_SET_LABEL[kind]} kinematics "
                           f"({'the report system' if kind is AttitudeSet.REPORT else 'derived law'})")
        for a in ax[:, 0]:
            if kind is AttitudeSet.MRP:
                a.set_xscale("symlog", linthresh=10.0)
            a.grid(True, alpha=0.3)
            a.axhline(0.0, color="0.5", linewidth=0.8, linestyle="--")
        ax[0, 0].legend(fontsize="small", loc="best")
        out.append(Evidence(
            name=f"rigid_body_gain_study_{kind.value}",
            title=f"The report's gain cases, {_SET_LABEL[kind]} kinematics",
            figure=fig, series=series,
            caption=(f"|rho| [-], rho_3 [-] and |u| [N m] from rho(0) = {s.rho0}, omega(0) = {s.omega0} rad/s, "
                     f"{_SYSTEM_WORDS[kind]}; "
                     f"Dopri5, rtol = {s.rtol:g}, atol = {s.atol:g}; drawn to {t_end:.4g} s of a {t[-1]:g} s run."),
        ))
    return out[0], out[1]


# ---------------------------------------------------------------------------------------------
# compute
# ---------------------------------------------------------------------------------------------
def _fit_power_law(k1: Sequence[float], k2: Sequence[float]) -> dict[str, Any]:
    """``k2 = a k1^p`` by least squares on ``log k2 = log a + p log k1``, with p's standard error."""
    x, y = np.log(np.asarray(k1, dtype=np.float64)), np.log(np.asarray(k2, dtype=np.float64))
    if x.size < 2:
        return {"prefactor": None, "exponent": None, "exponent_stderr": None, "points": int(x.size),
                "reason": "fewer than two k1 values have a settled best k2"}
    A = np.stack([np.ones_like(x), x], axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    dof = x.size - 2
    if dof > 0:
        s2 = float(np.sum((y - A @ coef) ** 2) / dof)
        se = float(math.sqrt(s2 * np.linalg.inv(A.T @ A)[1, 1]))
    else:
        se = None
    return {"prefactor": float(math.exp(coef[0])), "exponent": float(coef[1]), "exponent_stderr": se,
            "points": int(x.size), "reason": None}


def _direction(after: float | None, before: float | None, floor: float) -> int:
    """+1 increased, -1 decreased, 0 unchanged (within ``floor``); not settled counts as +inf."""
    a = math.inf if after is None else after
    b = math.inf if before is None else before
    if a == b or (math.isfinite(a) and math.isfinite(b) and abs(a - b) <= floor):
        return 0
    return 1 if a > b else -1


_WORD = {1: "increases", -1: "decreases", 0: "does not change"}


def compute(settings: Settings | None = None, progress: Progress = no_progress) -> FindingResult:
    """Findings 2 and 3: the report's kinematics, settling per set, the k2/k1 gain rule.

    Parameters
    ----------
    settings : Settings, optional
        Default ``Settings()`` (the full report run).
    progress : callable
        Called with a message before each long step.

    Returns
    -------
    FindingResult
        ``section = "rigid_body"``; keys in ``docs/findings.md``.
    """
    s = Settings() if settings is None else settings
    if not isinstance(s, Settings):
        raise ParameterError(f"settings must be a findings_rigid_body.Settings; got {type(s).__name__}")
    values: dict[str, Any] = {}
    claims: list[Claim] = []
    evidence: list[Evidence] = []
    # SymPy's verdicts in a second thread, beside the compiled runs (which release the GIL)
    pool = ThreadPoolExecutor(max_workers=1)
    try:
        verdict_job = pool.submit(verdicts_of, s)
        return _compute(s, progress, values, claims, evidence, verdict_job)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _compute(s: Settings, progress: Progress, values: dict[str, Any], claims: list[Claim],
             evidence: list[Evidence], verdict_job: Future) -> FindingResult:

    # --- finding 2a: kinematics -----------------------------------------------------------
    progress("kinematics: rotation matrix beside each parameter set")
    t = np.linspace(0.0, s.signal_duration, s.signal_points)
    own = integrate_parameter_sets(s, t)
    rho_rep = own[AttitudeSet.REPORT]
    R1 = integrate_rotation(s, np.array([1.0]), [RateFrame.BODY], t)[0]
    progress("kinematics: fitting the rate scale")
    grid, coarse, fits, Rv = fit_scales(s, t, rho_rep)
    body = {k: fits[(k, RateFrame.BODY)] for k in (AttitudeSet.GIBBS, AttitudeSet.MRP)}
    matched = [k for k, f in body.items() if f.residual < s.match_tolerance]
    match = min(matched, key=lambda k: body[k].residual) if matched else None
    inertial = {k: fits[(k, RateFrame.INERTIAL)] for k in (AttitudeSet.GIBBS, AttitudeSet.MRP)}
    frame = ("body" if match is not None else
             "inertial" if any(f.residual < s.match_tolerance for f in inertial.values()) else "neither")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        g_R1, m_R1 = parameters_of(AttitudeSet.GIBBS, R1), parameters_of(AttitudeSet.MRP, R1)
        i_g = _CANDIDATES.index((AttitudeSet.GIBBS, RateFrame.BODY))
        i_m = _CANDIDATES.index((AttitudeSet.MRP, RateFrame.BODY))
        g_Rs, m_Rs = parameters_of(AttitudeSet.GIBBS, Rv[i_g]), parameters_of(AttitudeSet.MRP, Rv[i_m])
    nrm = lambda a, b: np.linalg.norm(a - b, axis=-1)
    errs = {
        "Gibbs eq. vs Gibbs of R": nrm(own[AttitudeSet.GIBBS], g_R1),
        "MRP eq. vs MRP of R": nrm(own[AttitudeSet.MRP], m_R1),
        "report eq. vs Gibbs of R": nrm(rho_rep, g_R1),
        "report eq. vs MRP of R": nrm(rho_rep, m_R1),
        f"report eq. vs Gibbs of R(s = {body[AttitudeSet.GIBBS].scale:.6g})": nrm(rho_rep, g_Rs),
        f"report eq. vs MRP of R(s = {body[AttitudeSet.MRP].scale:.6g})": nrm(rho_rep, m_Rs),
    }
    own_residual = {
        "gibbs": float(_rel_rms(own[AttitudeSet.GIBBS][None], g_R1[None])[0]),
        "mrp": float(_rel_rms(own[AttitudeSet.MRP][None], m_R1[None])[0]),
    }
    hr = {k.value: h_ratio(k) for k in (AttitudeSet.GIBBS, AttitudeSet.MRP)}
    values["report_kinematics_matches"] = "none" if match is None else match.value
    values["report_kinematics_factor"] = None if match is None else body[match].scale
    values["report_kinematics_rate_frame"] = frame
    values["kinematics_scale_fit"] = {
        f"{k.value}_{fr.value}": {"scale": f.scale, "residual": f.residual} for (k, fr), f in fits.items()
    }
    values["kinematics_own_equation_residual"] = own_residual
    values["report_H_over_set_H"] = {k: {"factor": f, "max_deviation": d} for k, (f, d) in hr.items()}
    values["kinematics_test_signal_max_angle_rad"] = float(
        np.max(2.0 * np.arctan(np.linalg.norm(g_R1, axis=-1)))
    )
    ev_k1, ev_k2 = _kinematics_figures(s, t, errs, grid, coarse, fits)
    evidence += [ev_k1, ev_k2]
    g, m = body[AttitudeSet.GIBBS], body[AttitudeSet.MRP]
    claims.append(Claim(
        section=SECTION,
        report="rho is the modified Rodrigues parameter; rho_dot = (I + [rho]x + rho rho^T) omega (III.A)",
        measured=(
            (f"The report's equation tracks the {_SET_WORDS[match]} "
             f"parameters of R(t) integrated with {body[match].scale:.10g} x omega (relative RMS residual "
             f"{body[match].residual:.2g}); " if match is not None else
             f"The report's equation tracks no set to {s.match_tolerance:g}: the best Gibbs fit (s = {g.scale:.6g}) "
             f"leaves {g.residual:.2g}; ")
            + f"the best MRP fit (s = {m.scale:.4g}) leaves {m.residual:.2g}. H_report = {hr['gibbs'][0]:.6g} H_gibbs "
            f"(largest deviation {hr['gibbs'][1]:.1g}); least-squares H_report ~ {hr['mrp'][0]:.3g} H_mrp leaves "
            f"{hr['mrp'][1]:.2g}. Rate frame: {frame} ({_FRAME_WORDS[frame]}). Test rate up to "
            f"{values['kinematics_test_signal_max_angle_rad']:.3g} rad of rotation; DOP853 rtol {s.kinematics_rtol:g}."
        ),
        holds=match is AttitudeSet.MRP,
        evidence=(ev_k1.name, ev_k2.name),
    ))

    progress("kinematics: the body's attitude under the report's closed loop")
    run = body_attitude_run(s)
    g2 = parameters_of(AttitudeSet.GIBBS, run["R_2"])
    values["closed_loop_gibbs_residual"] = float(
        np.max(np.linalg.norm(run["rho"] - g2, axis=-1)) / np.max(np.linalg.norm(run["rho"], axis=-1))
    )
    angles = {k: np.degrees(rotation_angle(run[f"R_{k}"])) for k in ("mrp", "gibbs", "rotvec")}
    values["true_attitude_error_deg"] = {
        f"{k}_reading": {"initial": float(a[0]), "final": float(a[-1]), "at_s": s.body_horizon}
        for k, a in angles.items()
    }
    values["final_norm_rho_body_run"] = float(np.linalg.norm(run["rho"][-1]))
    values["true_attitude_final_mrp_norm"] = float(np.linalg.norm(parameters_of(AttitudeSet.MRP, run["R_mrp"][-1])))
    ev_b = _body_figure(s, run)
    evidence.append(ev_b)
    ta = values["true_attitude_error_deg"]
    claims.append(Claim(
        section=SECTION,
        report="the designed control stabilizes all the components of the modified Rodrigues parameter (III.C)",
        measured=(
            f"The report's |rho| reaches {values['final_norm_rho_body_run']:.2g} at {s.body_horizon:g} s; the body, "
            f"whose attitude follows R_dot = R [omega]x with the same omega(t), goes from "
            f"{ta['mrp_reading']['initial']:.3g} deg to {ta['mrp_reading']['final']:.3g} deg off the target with rho(0) "
            f"read as MRP (from {ta['gibbs_reading']['initial']:.3g} to {ta['gibbs_reading']['final']:.3g} deg read as "
            f"Gibbs, from {ta['rotvec_reading']['initial']:.3g} to {ta['rotvec_reading']['final']:.3g} deg read as a "
            f"rotation vector); the body's MRP ends at |sigma| = {values['true_attitude_final_mrp_norm']:.3g} (|rho(0)| = "
            f"{np.linalg.norm(s.rho0):.3g}). On this run rho(t) "
            + ("equals" if values["closed_loop_gibbs_residual"] < s.match_tolerance else "does not equal")
            + f" the Gibbs vector of an attitude turning at 2 omega (relative residual "
            f"{values['closed_loop_gibbs_residual']:.2g}). SciPy DOP853 rtol {s.kinematics_rtol:g}."
        ),
        holds=bool(values["true_attitude_final_mrp_norm"] < s.settling_fraction * float(np.linalg.norm(s.rho0))),
        evidence=(ev_b.name,),
    ))

    n_kinematics_claims = len(claims)

    # --- finding 2b: settling per set, verify verdicts ------------------------------------
    progress("kinematics: settling time under each parameter set")
    runs2: dict[tuple[AttitudeSet, AttitudeLaw], Any] = {}
    settle2: dict[tuple[AttitudeSet, AttitudeLaw], float | None] = {}
    for kind in AttitudeSet:
        for law in (AttitudeLaw.DERIVED, AttitudeLaw.REPORT_CLOSED_FORM):
            tr = _run(s, kind, law, s.k1, s.k2, s.settling_horizon, s.settling_points)
            if tr.status[0] != Status.OK:
                raise LasalleError(f"the {kind.value}/{law.value} run ended early: {tr.describe_status(0)}")
            runs2[(kind, law)] = tr
            settle2[(kind, law)] = _num(_settle(s, tr))
    values["settling_time"] = {k.value: settle2[(k, AttitudeLaw.DERIVED)] for k in AttitudeSet}
    values["settling_time_closed_form"] = {k.value: settle2[(k, AttitudeLaw.REPORT_CLOSED_FORM)] for k in AttitudeSet}
    values["settling_horizon_s"] = s.settling_horizon
    unsettled = [f"{k.value}/{law.value}" for (k, law), v in settle2.items() if v is None]
    values["settling_time_note"] = (
        None if not unsettled else f"not settled within {s.settling_horizon:g} s: {', '.join(unsettled)}"
    )
    ev_s = _settling_by_set_figure(s, runs2, settle2)
    evidence.append(ev_s)

    # --- finding 3: the gain grid ---------------------------------------------------------
    progress("gains: sweeping (k1, k2)")
    k1s = tuple(float(k) for k in s.sweep_k1)
    k2s = np.geomspace(s.sweep_k2_min, s.sweep_k2_max, s.sweep_k2_points)
    T = np.empty((len(k1s), k2s.size))
    OS = np.empty_like(T)
    for i, k1 in enumerate(k1s):
        for j, k2 in enumerate(k2s):
            tr = _run(s, AttitudeSet.REPORT, AttitudeLaw.DERIVED, k1, float(k2), s.sweep_horizon, s.sweep_points)
            T[i, j] = _settle(s, tr)
            OS[i, j] = _overshoot(s, tr)
    best = []
    for i, k1 in enumerate(k1s):
        if np.all(~np.isfinite(T[i])):
            best.append({"k1": k1, "k2": None, "settling_time": None, "overshoot": None, "k2_over_k1": None,
                         "reason": f"no k2 of the grid settles within {s.sweep_horizon:g} s"})
            continue
        j = int(np.argmin(T[i]))
        best.append({"k1": k1, "k2": float(k2s[j]), "settling_time": float(T[i, j]), "overshoot": float(OS[i, j]),
                     "k2_over_k1": float(k2s[j] / k1), "reason": None})
    ok = [b for b in best if b["k2"] is not None]
    fit = _fit_power_law([b["k1"] for b in ok], [b["k2"] for b in ok])
    progress("gains: linearisation eigenvalues")
    crit = [critical_k2(AttitudeSet.REPORT, k1) for k1 in k1s]
    crit_fit = _fit_power_law(k1s, crit)
    crit_mrp = critical_k2(AttitudeSet.MRP, s.k1)
    lam = np.linalg.eigvals(linearised_jacobian(AttitudeSet.REPORT, AttitudeLaw.DERIVED, s.k1, s.k2))
    values["best_k2"] = best
    values["best_k2_fit"] = fit
    if fit["exponent"] is None:
        follows = "undetermined"
    else:
        tol = max(0.1, 3.0 * (fit["exponent_stderr"] or 0.0))
        d_ratio, d_sqrt = abs(fit["exponent"] - 1.0), abs(fit["exponent"] - crit_fit["exponent"])
        follows = ("ratio" if d_ratio <= tol and d_ratio < d_sqrt else
                   "sqrt" if d_sqrt <= tol else "other")
    values["best_k2_follows"] = follows
    values["critical_k2"] = [{"k1": k1, "k2": c} for k1, c in zip(k1s, crit)]
    values["critical_k2_fit"] = crit_fit
    values["critical_k2_mrp_at_k1"] = {"k1": s.k1, "k2": crit_mrp}
    values["best_k2_over_critical"] = [
        {"k1": b["k1"], "ratio": b["k2"] / c} for b, c in zip(best, crit) if b["k2"] is not None
    ]
    values["linearised_eigenvalues"] = {"k1": s.k1, "k2": s.k2, "real": sorted(lam.real.tolist()),
                                        "imag": [float(v) for v in lam.imag[np.argsort(lam.real)]]}
    values["sweep_grid"] = {"k1": list(k1s), "k2_min": float(k2s[0]), "k2_max": float(k2s[-1]),
                            "k2_points": int(k2s.size), "horizon_s": s.sweep_horizon}
    ev_a, ev_b, ev_c = _sweep_figures(s, k1s, k2s, T, OS, best, fit, crit)
    evidence += [ev_a, ev_b, ev_c]
    base = next((b for b in best if b["k1"] == s.k1), None)
    claims.append(Claim(
        section=SECTION,
        report="the system's behaviour is desirable for k2/k1 ~ 10 (III.C)",
        measured=(
            "Best k2 (least 2 % settling) per k1: " + ", ".join(
                f"k1 = {b['k1']:g}: k2 = {b['k2']:.3g} (k2/k1 = {b['k2_over_k1']:.3g}, {b['settling_time']:.3g} s)"
                for b in ok)
             + (f"; fit k2* = {fit['prefactor']:.3g} k1^{fit['exponent']:.3f}"
                + (f" +- {fit['exponent_stderr']:.2g}" if fit["exponent_stderr"] is not None else "")
                if fit["exponent"] is not None else "")
             + f"; critical damping of the linearisation k2 = {crit_fit['prefactor']:.3g} k1^{crit_fit['exponent']:.3f}. "
             f"The best k2 follows the {_FOLLOWS_WORDS[follows]}"
             + (f"; at k1 = {s.k1:g} the best ratio is {base['k2_over_k1']:.3g}" if base and base["k2"] else "")
             + f". Report kinematics, Dopri5 rtol {s.rtol:g}, k2 grid {k2s.size} points in "
             f"[{s.sweep_k2_min:g}, {s.sweep_k2_max:g}] N m."
        ),
        holds=follows == "ratio",
        evidence=(ev_a.name, ev_b.name, ev_c.name),
    ))

    # --- the report's gain cases --------------------------------------------------------
    progress("gains: the report's gain cases")
    cases: list[dict[str, Any]] = []
    runs3: dict[tuple[int, AttitudeSet], Any] = {}
    names = {(1.0, 1.0): "baseline", (4.0, 1.0): "k1 x4", (0.25, 1.0): "k1 x1/4", (1.0, 2.0): "k2 x2",
             (1.0, 0.5): "k2 x1/2"}
    for i, (f1, f2) in enumerate(s.gain_factors):
        k1, k2 = s.k1 * f1, s.k2 * f2
        row: dict[str, Any] = {"case": names.get((f1, f2), f"k1 x{f1:g}, k2 x{f2:g}"), "k1": k1, "k2": k2}
        for kind in (AttitudeSet.REPORT, AttitudeSet.MRP):
            tr = _run(s, kind, AttitudeLaw.DERIVED, k1, k2, s.gain_horizon, s.gain_points)
            runs3[(i, kind)] = tr
            r3 = np.abs(tr.x[0, :, 2])
            above = np.flatnonzero(r3 > s.settling_fraction * abs(s.rho0[2])) if s.rho0[2] else np.array([], int)
            row[kind.value] = {
                "settling_time": _num(_settle(s, tr)),
                "overshoot": _overshoot(s, tr),
                "peak_rise": _peak_rise(tr),
                "rho3_settling_time": (None if above.size and above[-1] == tr.t.size - 1
                                       else float(tr.t[above[-1] + 1]) if above.size else 0.0),
                "final_norm_rho": float(metrics.final_error(tr)[0]),
                "final_norm_omega": float(np.linalg.norm(tr.x[0, -1, 3:])),
                "final_norm_u": float(np.linalg.norm(tr.u[0, -1])),
                "peak_norm_omega": float(np.max(np.linalg.norm(tr.x[0, :, 3:], axis=-1))),
                "peak_norm_u": float(metrics.peak_input(tr)[0]),
            }
        cases.append(row)
    values["gain_study"] = cases
    ev_g1, ev_g2 = _gain_figures(s, cases, runs3)
    evidence += [ev_g1, ev_g2]
    keyed = _gain_claims(s, cases, (ev_g1.name, ev_g2.name))
    claims += [c for _, c in keyed]
    values["gain_claims"] = {k: c.holds for k, c in keyed}
    values["gain_claims_peak_rise"] = {
        k: c.holds for k, c in _gain_claims(s, cases, (ev_g1.name, ev_g2.name), overshoot_key="peak_rise")
    }
    progress("kinematics: symbolic verdicts of each (set, law) pair (computed beside the runs)")
    verdicts = verdict_job.result()
    values["verify"] = verdicts
    refuted = [f"{k}/{law}" for k, d in verdicts.items() for law, v in d.items() if v["verdict"] == "refuted"]
    proven_cf = [k for k, d in verdicts.items() if d[AttitudeLaw.REPORT_CLOSED_FORM.value]["verdict"] == "proven"]
    st = values["settling_time"]
    stc = values["settling_time_closed_form"]
    claims.insert(n_kinematics_claims, Claim(
        section=SECTION,
        report=("u = -k2 tanh(omega) - (dW/drho [I + [rho]x + rho rho^T])^T with W = k1 ln(1 + rho^T rho) "
                "makes the system passive and, by Barbashin-Krasovskii-LaSalle, stable (III.B)"),
        measured=(
            f"With the law derived for each set's H (the report's for its own equation), 2 % settling with "
            f"k1 = {s.k1:g}, k2 = {s.k2:g}: report eq. {_fmt_s(st['report'])}, Gibbs "
            f"{_fmt_s(st['gibbs'])}, MRP {_fmt_s(st['mrp'])}; the report's closed form -2 k1 rho applied unchanged: "
            f"{_fmt_s(stc['report'])}, {_fmt_s(stc['gibbs'])}, {_fmt_s(stc['mrp'])}. Symbolic verdicts: "
            + "; ".join(f"{k}: " + ", ".join(f"{law} {v['verdict']}" for law, v in d.items()) for k, d in verdicts.items())
            + (f" (the closed form is proven for: {', '.join(proven_cf) or 'no set'}; refuted for: {', '.join(refuted)})"
               if refuted else "")
            + ". The stability conclusion (V positive definite, radially unbounded, LaSalle's invariance step): "
            + "; ".join(f"{k}: " + ", ".join(f"{law} {v['conclusion']}" for law, v in d.items()) for k, d in verdicts.items())
            + f" (report set, derived law: {verdicts.get('report', {}).get(AttitudeLaw.DERIVED.value, {}).get('argument', '')})"
            + f". Dopri5 rtol {s.rtol:g}, horizon {s.settling_horizon:g} s."
        ),
        holds=all(v is not None for v in st.values()) and all(
            v["verdict"] == "proven" and v["conclusion"] != "not shown"
            for d in verdicts.values() for law, v in d.items() if law == AttitudeLaw.DERIVED.value
        ),
        evidence=(ev_s.name,),
    ))

    return FindingResult(section=SECTION, values=values, claims=tuple(claims), evidence=tuple(evidence))


def _gain_claims(s: Settings, cases: Sequence[Mapping[str, Any]], ev: tuple[str, ...],
                 overshoot_key: str = "overshoot") -> list[tuple[str, Claim]]:
    """The report's statements on its gain cases, judged on its own system (report kinematics),
    each with its key in ``gain_claims``.  ``overshoot_key`` picks what "overshoot" is read as:
    ``"overshoot"`` (past zero, :func:`lasalle.metrics.overshoot`) or ``"peak_rise"``."""
    by = {c["case"]: c for c in cases}
    b = cases[0]
    out: list[tuple[str, Claim]] = []
    fl = s.overshoot_floor

    def eff(name: str, kind: str = "report") -> tuple[int, int]:
        c = by[name][kind]
        return (_direction(c["settling_time"], b[kind]["settling_time"], 1e-6 * s.gain_horizon),
                _direction(c[overshoot_key], b[kind][overshoot_key], fl))

    def text(name: str) -> str:
        r, m = by[name]["report"], by[name]["mrp"]
        ds, do = eff(name)
        dsm, dom = eff(name, "mrp")
        return (f"{name} (k1 = {by[name]['k1']:g}, k2 = {by[name]['k2']:g}): settling time {_fmt_s(b['report']['settling_time'])} "
                f"-> {_fmt_s(r['settling_time'])} ({_WORD[ds]}), overshoot {_pct(b['report']['overshoot'])} -> "
                f"{_pct(r['overshoot'])} ({_WORD[do]}; peak rise of |rho| above |rho(0)| {_pct(b['report']['peak_rise'])} -> "
                f"{_pct(r['peak_rise'])}), report kinematics; under MRP kinematics (derived law) "
                f"{_fmt_s(b['mrp']['settling_time'])} -> {_fmt_s(m['settling_time'])} ({_WORD[dsm]}), overshoot "
                f"{_pct(b['mrp']['overshoot'])} -> {_pct(m['overshoot'])} ({_WORD[dom]}). Dopri5 rtol {s.rtol:g}.")

    r = b["report"]
    settled = (r["final_norm_rho"] < s.settling_fraction * float(np.linalg.norm(s.rho0))
               and r["final_norm_omega"] < s.settling_fraction * r["peak_norm_omega"]
               and r["final_norm_u"] < s.settling_fraction * r["peak_norm_u"])
    out.append(("stabilise", Claim(
        section=SECTION,
        report="|rho|, |omega| and u stabilise to 0 (III.C, k1 = 1, k2 = 12)",
        measured=(f"At t = {s.gain_horizon:g} s: |rho| = {r['final_norm_rho']:.2g} (|rho(0)| = "
                  f"{np.linalg.norm(s.rho0):.3g}), |omega| = {r['final_norm_omega']:.2g} rad/s (peak "
                  f"{r['peak_norm_omega']:.3g}), |u| = {r['final_norm_u']:.2g} N m (peak {r['peak_norm_u']:.3g}); "
                  f"2 % settling time {_fmt_s(r['settling_time'])}. Report kinematics, Dopri5 rtol {s.rtol:g}."),
        holds=bool(settled), evidence=ev[:1],
    )))
    spec = (
        ("k1 x4", "Increasing k1 to 4 times its value reduces the settling time but increases the overshoot", (-1, 1)),
        ("k1 x1/4", "Reducing k1 to one-fourth reduces the overshoot but significantly increases the settling time", (1, -1)),
        ("k2 x2", "Doubling k2: the overshoot decreases but the settling time increases", (1, -1)),
        ("k2 x1/2", "Halving k2 increases the overshoot but decreases the settling time", (-1, 1)),
    )
    for name, words, want in spec:
        if name not in by:
            continue
        out.append((name.replace(" ", "_").replace("/", "_"),
                    Claim(section=SECTION, report=f"{name}: {words} (III.C)", measured=text(name),
                          holds=eff(name) == want, evidence=ev)))
    if "k1 x1/4" in by:
        c = by["k1 x1/4"]["report"]
        out.append(("k1_x1_4_rho3", Claim(
            section=SECTION,
            report="k1 x1/4: rho_3 did not even converge even after 35 iterations (III.C)",
            measured=(f"rho_3 enters its 2 % band (of |rho_3(0)| = {abs(s.rho0[2]):g}) at "
                      f"{_fmt_s(c['rho3_settling_time'])} with k1 x1/4, against "
                      f"{_fmt_s(b['report']['rho3_settling_time'])} at the baseline (report kinematics, Dopri5 rtol "
                      f"{s.rtol:g}). The report counts iterations of a loop whose step it does not state, so the "
                      f"claim cannot be checked in seconds"
                      + (f"; it holds for any step below {c['rho3_settling_time'] / REPORT_RHO3_ITERATIONS:.3g} s "
                         f"({REPORT_RHO3_ITERATIONS} iterations before {_fmt_s(c['rho3_settling_time'])})."
                         if c["rho3_settling_time"] is not None else "; rho_3 does not settle within the horizon.")),
            holds=None, evidence=ev[:1],
        )))
    if "k1 x4" in by and "k2 x1/2" in by:
        e1, e2 = eff("k1 x4"), eff("k2 x1/2")
        out.append(("k1_up_same_as_k2_down", Claim(
            section=SECTION,
            report=("increasing only k1 and decreasing only k2 have the exact same effect: increasing overshoot "
                    "and reducing settling time (III.C)"),
            measured=(f"k1 x4: settling {_WORD[e1[0]]}, overshoot {_WORD[e1[1]]} "
                      f"({_fmt_s(by['k1 x4']['report']['settling_time'])}, {_pct(by['k1 x4']['report']['overshoot'])}); "
                      f"k2 x1/2: settling {_WORD[e2[0]]}, overshoot {_WORD[e2[1]]} "
                      f"({_fmt_s(by['k2 x1/2']['report']['settling_time'])}, {_pct(by['k2 x1/2']['report']['overshoot'])}). "
                      f"Report kinematics, Dopri5 rtol {s.rtol:g}."),
            holds=e1 == e2 == (-1, 1), evidence=ev,
        )))
    if "k1 x1/4" in by and "k2 x2" in by:
        e1, e2 = eff("k1 x1/4"), eff("k2 x2")
        out.append(("k1_down_same_as_k2_up", Claim(
            section=SECTION,
            report=("decreasing only k1 and increasing only k2 have the exact same effect: decreasing overshoot "
                    "and increasing settling time (III.C)"),
            measured=(f"k1 x1/4: settling {_WORD[e1[0]]}, overshoot {_WORD[e1[1]]}; k2 x2: settling {_WORD[e2[0]]}, "
                      f"overshoot {_WORD[e2[1]]} (baseline overshoot {_pct(b['report']['overshoot'])}). Report "
                      f"kinematics, Dopri5 rtol {s.rtol:g}."),
            holds=e1 == e2 == (1, -1), evidence=ev,
        )))
    return out
