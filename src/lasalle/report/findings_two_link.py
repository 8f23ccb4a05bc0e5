r"""Findings 1 and 5 of the report audit: chattering at ``k1 = 2`` and the arm's steady torque.

The course report (section I) integrates the two-link arm under ``u = g(q) - Kp e - k1 tanh(dq)``
with the loop it prints,

.. math:: \dot q_{next} = \dot q_{prev} + \ddot q\,\Delta t, \qquad q_{next} = q_{prev} + \dot q\,\Delta t,

at a step it does not state, and says that ``k1 = 2`` "chatters", ``k1 = 0.5`` is "sluggish"
with "significant overshoot" and ``k1 = 1`` is "desirable".  This module recomputes, on every
run:

* the closed-loop eigenvalues of the linearisation at the equilibrium,
  ``M(q_r) e'' + k1 e' + Kp e = 0`` (``u`` cancels gravity exactly and ``tanh'(0) = 1``), the
  Euler multipliers ``1 + h lambda`` and the critical steps of the two readings of the loop:
  **explicit** Euler (``q`` advanced with the old rate: :class:`lasalle.Euler`) and
  **semi-implicit** Euler (``q`` advanced with the new rate, the order in which the report
  writes the two lines);
* a sweep of the step for each ``k1`` under both readings, each run classified as
  :class:`Behaviour` (settles, chatters, oscillates, diverges) by :func:`classify`, the onset
  of chattering at ``k1 = 2`` bisected and compared with the linear critical step;
* the step the report must have used: the steps at which its three statements hold together,
  and whether such a step exists under each reading;
* the accurate response (Dopri5, tight tolerance), its chattering index on a fixed grid, and
  a digital controller (zero-order hold at the same period, accurate plant);
* the torque the controller settles to against ``g(q_r)`` (finding 5).

Every number is computed in :func:`compute`; ``docs/findings.md`` defines each key.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from .._validate import finite_scalar
from ..controllers import PassivityArm
from ..errors import ParameterError
from ..metrics import chattering_index, error_signal, overshoot, settling_time
from ..plants import TwoLinkArm
from ..sim import Dopri5, Euler, Status, Trajectory, simulate
from . import cases as C
from ._finding import Claim, Evidence, FindingResult, Progress, no_progress
from .loop import report_loop, report_loop_sweep

SECTION = "two_link"


# ---------------------------------------------------------------------------------------------
# What "chatters" means
# ---------------------------------------------------------------------------------------------
class Scheme(enum.StrEnum):
    """The two readings of the report's Euler loop."""

    #: ``q_next = q + dt dq_prev``: forward Euler, :class:`lasalle.Euler`.
    EXPLICIT = "explicit"
    #: ``q_next = q + dt dq_next``: the lines in the report's order, :func:`report_loop`.
    SEMI_IMPLICIT = "semi-implicit"


class Behaviour(enum.StrEnum):
    """How a run ends, by :func:`classify`."""

    SETTLES = "settles"
    CHATTERS = "chatters"
    OSCILLATES = "oscillates"  #: bounded, neither settled nor chattering
    DIVERGES = "diverges"


#: Behaviour codes in the CSV of the step sweep (NaN-free numbers for a plot).
BEHAVIOUR_CODE = {Behaviour.SETTLES: 0.0, Behaviour.OSCILLATES: 1.0, Behaviour.CHATTERS: 2.0, Behaviour.DIVERGES: 3.0}


@dataclass(frozen=True, kw_only=True)
class Classification:
    """The classification of one run (see :func:`classify`)."""

    behaviour: Behaviour
    index: float  #: chattering index of u on the tail's samples [-] (0 for a diverged run)
    amplitude: float  #: half peak-to-peak of the two-step component of u in the tail [N m]
    persistence: float  #: that amplitude in the tail's second half over its first half [-]
    visible: bool  #: amplitude above the round-off floor 1e-9 max |u|


def classify(traj: Trajectory, run: int, grid: NDArray[np.float64], *, tail_fraction: float,
             index_threshold: float, persistence_threshold: float) -> Classification:
    """Classify run ``run`` of ``traj`` on the output times ``grid``.

    * status not OK: **diverges**;
    * on the tail ``t >= (1 - tail_fraction) t_final`` of ``grid``: the chattering index of
      ``u`` (:func:`lasalle.chattering_index`) at least ``index_threshold``, and the two-step
      component of ``u``, ``A = max |u_{k+1} - 2 u_k + u_{k-1}| / 4``, persistent (its value on
      the tail's second half at least ``persistence_threshold`` times the first half's) and
      above round-off (``> 1e-9 max |u|``): **chatters**;
    * else, a finite 2 % settling time (:func:`lasalle.settling_time`: inside the band from
      some time on, up to the end of the run): **settles**;
    * else: **oscillates** (bounded, not settled).

    Parameters
    ----------
    traj : Trajectory
    run : int
    grid : (N,) array
        Times at which ``u`` is sampled [s]: every step of a fixed-step run, a fixed grid for an
        adaptive one.
    tail_fraction, index_threshold, persistence_threshold : float

    Returns
    -------
    Classification

    Raises
    ------
    ParameterError
        If ``run`` is not a run of ``traj`` or a threshold is outside (0, 1).
    """
    if not isinstance(run, (int, np.integer)) or not 0 <= run < traj.n_runs:
        raise ParameterError(f"run must be an integer in [0, {traj.n_runs}); got {run!r}")
    for name, value in (("tail_fraction", tail_fraction), ("index_threshold", index_threshold),
                        ("persistence_threshold", persistence_threshold)):
        if not (isinstance(value, (int, float)) and 0.0 < value < 1.0):
            raise ParameterError(f"{name} must lie in (0, 1); got {value!r}")
    one = traj.select(slice(run, run + 1))
    if one.status[0] != Status.OK:
        return Classification(behaviour=Behaviour.DIVERGES, index=0.0, amplitude=math.inf, persistence=math.inf,
                       visible=True)
    t_start = (1.0 - tail_fraction) * grid[-1]
    tail = grid[grid >= t_start]
    index = float(chattering_index(one, grid=tail)[0])
    u = _at(one, tail)  # (N, m)
    half = tail.size // 2
    a1 = _two_step_amplitude(u[: half + 1])
    a2 = _two_step_amplitude(u[half - 1:])
    amplitude = max(a1, a2)
    persistence = a2 / a1 if a1 > 0 else (math.inf if a2 > 0 else 0.0)
    floor = 1e-9 * float(np.nanmax(np.abs(one.u)))
    if index >= index_threshold and amplitude > floor and persistence >= persistence_threshold:
        behaviour = Behaviour.CHATTERS
    else:
        settled = bool(np.isfinite(settling_time(one)[0]))
        behaviour = Behaviour.SETTLES if settled else Behaviour.OSCILLATES
    return Classification(behaviour=behaviour, index=index, amplitude=amplitude, persistence=float(persistence),
                   visible=amplitude > floor)


def _two_step_amplitude(u: NDArray[np.float64]) -> float:
    if u.shape[0] < 3:
        return 0.0
    return float(np.max(np.abs(u[2:] - 2.0 * u[1:-1] + u[:-2])) / 4.0)


def _at(traj: Trajectory, grid: NDArray[np.float64]) -> NDArray[np.float64]:
    """``u`` of a one-run Trajectory linearly interpolated on ``grid``: ``(N, m)``."""
    return np.stack([np.interp(grid, traj.t, traj.u[0, :, j]) for j in range(traj.u.shape[2])], axis=-1)


def _rows(traj: Trajectory, idx: NDArray[np.int64]) -> Trajectory:
    """``traj`` at the output rows ``idx`` only."""
    return Trajectory(
        t=traj.t[idx], x=traj.x[:, idx], u=traj.u[:, idx], V=traj.V[:, idx], status=traj.status, t_end=traj.t_end,
        n_steps=traj.n_steps, n_rejected=traj.n_rejected, plant=traj.plant, controller=traj.controller,
        solver=traj.solver, sample_period=traj.sample_period,
    )


# ---------------------------------------------------------------------------------------------
# Settings
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Settings:
    """Every knob of finding 1 and 5; the defaults are the full report run.

    Attributes
    ----------
    m1, m2, l, g : float
        Plant (report, section I.C) [kg], [kg], [m] (both links), [m/s^2].
    Kp : float
        Proportional gain, ``Kp I`` [N m/rad] (the report gives none: lasalle's default).
    k1_values : tuple of float
        The report's damping gains [N m]; ``k1_nominal`` and ``k1_chatter`` are among them.
    q_ref, q0 : (2,) tuples [rad]; the arm starts at rest.
    extra_q0 : tuple of (2,) tuples
        Further initial angles [rad] for "several initial states converge".
    t_final : float
        Horizon of every run [s]: 40 s, longer than ``cases.T_FINAL`` (30 s) so that the
        ``k1 = 0.5`` runs (accurate 2 % settling 27 s) can settle inside it.
    rtol, atol : float
        Dopri5 tolerances of the accurate runs.
    output_dt : float
        Output grid of the accurate runs in the figures [s].
    dt_min, dt_max, sweep_points : float, float, int
        The Euler step grid of the sweep [s].
    bisection_tol : float
        Width at which the bisection of the chattering onset stops [s].
    tail_fraction, index_threshold, persistence_threshold : float
        The chattering test (:func:`classify`).
    digital_divergence_bound : float
        State bound beyond which a digital-controller run counts as diverged (|dq| in rad/s).
    Kp_study : tuple of float
        Proportional gains [N m/rad] of the linear window study (the report gives no Kp).
    """

    m1: float = 2.5
    m2: float = 1.5
    l: float = 0.4
    g: float = 9.81
    Kp: float = 10.0
    k1_values: tuple[float, ...] = (0.5, 1.0, 2.0)
    k1_nominal: float = 1.0
    k1_chatter: float = 2.0
    q_ref: tuple[float, float] = (0.4, 0.0)
    q0: tuple[float, float] = C.TWO_LINK_Q0
    extra_q0: tuple[tuple[float, float], ...] = ((-1.0, 1.0), (2.0, -1.5), (0.0, 0.0), (1.5, 3.0))
    t_final: float = 40.0
    rtol: float = C.REPORT_SOLVER.rtol
    atol: float = C.REPORT_SOLVER.atol
    output_dt: float = 0.01
    dt_min: float = 0.02
    dt_max: float = 0.12
    sweep_points: int = 101
    bisection_tol: float = 1e-4
    tail_fraction: float = 1.0 / 3.0
    index_threshold: float = 0.5
    persistence_threshold: float = 0.5
    digital_divergence_bound: float = 1e3
    Kp_study: tuple[float, ...] = (1.0, 3.0, 10.0, 30.0, 100.0)

    @classmethod
    def reduced(cls) -> Settings:
        """A coarser step grid and looser bisection for the test suite (same code paths)."""
        return cls(dt_min=0.03, sweep_points=19, bisection_tol=1e-3, extra_q0=((-1.0, 1.0),))

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l", "Kp", "t_final", "rtol", "atol", "output_dt", "dt_min", "dt_max",
                     "bisection_tol", "digital_divergence_bound"):
            finite_scalar(name, getattr(self, name), positive=True)
        if not self.dt_min < self.dt_max:
            raise ParameterError(f"dt_min must be < dt_max; got dt_min = {self.dt_min}, dt_max = {self.dt_max}")
        if not isinstance(self.sweep_points, int) or self.sweep_points < 3:
            raise ParameterError(f"sweep_points must be an integer >= 3; got {self.sweep_points!r}")
        for name in ("tail_fraction", "index_threshold", "persistence_threshold"):
            v = finite_scalar(name, getattr(self, name))
            if not 0.0 < v < 1.0:
                raise ParameterError(f"{name} must lie in (0, 1); got {v}")
        for name in ("k1_nominal", "k1_chatter"):
            if getattr(self, name) not in self.k1_values:
                raise ParameterError(f"{name} must be one of k1_values = {self.k1_values}; got {getattr(self, name)}")
        if len(self.k1_values) != 3 or sorted(self.k1_values) != list(self.k1_values):
            raise ParameterError(
                f"k1_values must be the report's three gains in increasing order (low, nominal, high); got {self.k1_values}"
            )

    @property
    def k1_low(self) -> float:
        """The gain the report calls sluggish (the smallest of ``k1_values``)."""
        return self.k1_values[0]

    def plant(self) -> TwoLinkArm:
        """The report's arm."""
        return TwoLinkArm(m1=self.m1, m2=self.m2, l1=self.l, l2=self.l, g=self.g)

    def controller(self, k1: float) -> PassivityArm:
        """``PassivityArm(Kp I, k1, q_ref)``."""
        return PassivityArm(Kp=self.Kp, k1=k1, q_ref=self.q_ref)

    def x0(self) -> NDArray[np.float64]:
        """``[[q0, 0, 0]]``, (1, 4)."""
        return np.array([[*self.q0, 0.0, 0.0]])

    def accurate(self) -> Dopri5:
        """The accurate solver."""
        return Dopri5(rtol=self.rtol, atol=self.atol)

    def sweep_grid(self) -> NDArray[np.float64]:
        """The Euler steps of the sweep [s]."""
        return np.linspace(self.dt_min, self.dt_max, self.sweep_points)


# ---------------------------------------------------------------------------------------------
# Linearisation at the equilibrium
# ---------------------------------------------------------------------------------------------
def closed_loop_matrix(plant: TwoLinkArm, controller: PassivityArm) -> NDArray[np.float64]:
    r"""Jacobian ``A (4, 4)`` of the closed loop at ``(q_ref, 0)`` [1/s].

    ``u = g(q) - Kp e - k1 tanh(dq)`` cancels gravity exactly, ``C(q, dq) dq`` is quadratic in
    ``dq`` and ``tanh'(0) = 1``, so ``M(q_r) e'' + (D + k1 I) e' + Kp e = 0``:
    ``A = [[0, I], [-M^-1 Kp, -M^-1 (D + k1 I)]]`` with ``M = M(q_r)``.
    """
    M = plant.mass_matrix(controller.q_ref)
    Minv = np.linalg.inv(M)
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Minv @ controller.Kp
    A[2:, 2:] = -Minv @ (plant.D + controller.k1 * np.eye(2))
    return A


def explicit_critical_step(eigenvalues: NDArray[np.complex128]) -> float:
    """Largest ``h`` with ``|1 + h lambda| < 1`` for every eigenvalue: ``min -2 Re(l) / |l|^2`` [s]."""
    lam = np.asarray(eigenvalues)
    if np.any(lam.real >= 0):
        raise ParameterError(f"the linearisation is not stable (eigenvalues {lam.tolist()}): no Euler step is")
    return float(np.min(-2.0 * lam.real / np.abs(lam) ** 2))


def semi_implicit_step_matrix(A: NDArray[np.float64], h: float) -> NDArray[np.float64]:
    """One step of semi-implicit Euler on ``x' = A x`` with ``A = [[0, I], [A21, A22]]``: ``(4, 4)``.

    ``v+ = v + h (A21 e + A22 v)``; ``e+ = e + h v+``.
    """
    n = A.shape[0] // 2
    A21, A22 = A[n:, :n], A[n:, n:]
    eye = np.eye(n)
    top = np.hstack([eye + h * h * A21, h * (eye + h * A22)])
    bottom = np.hstack([h * A21, eye + h * A22])
    return np.vstack([top, bottom])


def semi_implicit_critical_step(A: NDArray[np.float64], h_max: float | None = None, tol: float = 1e-12) -> float:
    """Smallest ``h`` at which the spectral radius of :func:`semi_implicit_step_matrix` reaches 1 [s].

    ``h_max`` (default: doubled from the explicit critical step until the step is unstable
    there) is scanned on 400 steps, then the first unstable one is bisected to ``tol``.

    Raises
    ------
    ParameterError
        If the loop is stable for every step up to ``h_max`` (or up to 1e6 s by default).
    """
    def rho(h: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(semi_implicit_step_matrix(A, h)))))

    if h_max is None:
        h_max = explicit_critical_step(np.linalg.eigvals(A))
        while rho(h_max) <= 1.0 and h_max < 1e6:
            h_max *= 2.0
    hs = np.linspace(h_max / 400, h_max, 400)
    hi = next((h for h in hs if rho(h) > 1.0), None)
    if hi is None:
        raise ParameterError(f"semi-implicit Euler is stable for every step up to h_max = {h_max} s; raise h_max")
    lo = hi - (hs[1] - hs[0])
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if rho(mid) > 1.0 else (mid, hi)
    return 0.5 * (lo + hi)


def gravity_jacobian(plant: TwoLinkArm, q: NDArray[np.float64], step: float = 1e-6) -> NDArray[np.float64]:
    """``dg/dq (2, 2)`` at ``q`` by central differences [N m/rad] (error O(step^2) ~ 1e-11)."""
    G = np.zeros((2, 2))
    for j in range(2):
        d = np.zeros(2)
        d[j] = step
        G[:, j] = (plant.gravity(q + d) - plant.gravity(q - d)) / (2 * step)
    return G


def digital_step_matrix(plant: TwoLinkArm, controller: PassivityArm, h: float) -> NDArray[np.float64]:
    r"""The linearised sampled-data loop over one period ``h`` (zero-order hold): ``(4, 4)``.

    Near ``(q_r, 0)``: ``M e'' = du - G e`` (``du = u - g(q_r)``, ``G = dg/dq(q_r)``) and the held
    ``du_k = (G - Kp) e_k - (D + k1) dq_k``; with ``[Phi, Gam] = expm([[A_ol, B], [0, 0]] h)``,
    ``x_{k+1} = (Phi - Gam K) x_k``.
    """
    from scipy.linalg import expm

    q_r = np.asarray(controller.q_ref)
    M = plant.mass_matrix(q_r)
    Minv = np.linalg.inv(M)
    G = gravity_jacobian(plant, q_r)
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Minv @ G
    A[2:, 2:] = -Minv @ plant.D
    Bm = np.zeros((4, 2))
    Bm[2:, :] = Minv
    K = np.hstack([controller.Kp - G, plant.D * 0 + controller.k1 * np.eye(2)])
    aug = np.zeros((6, 6))
    aug[:4, :4] = A
    aug[:4, 4:] = Bm
    E = expm(aug * h)
    Phi, Gam = E[:4, :4], E[:4, 4:]
    return Phi - Gam @ K


# ---------------------------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class SweptRun:
    """One run of the sweep: its classification, 2 % settling time [s] and overshoot [-]."""

    verdict: Classification
    settling_time: float
    overshoot: float


def _runs(s: Settings, k1: float, scheme: Scheme, dts: Sequence[float]) -> list[SweptRun]:
    """Classify the Euler runs of gain ``k1`` at each step of ``dts`` under ``scheme``."""
    plant, ctrl = s.plant(), s.controller(k1)
    kw = {"tail_fraction": s.tail_fraction, "index_threshold": s.index_threshold,
          "persistence_threshold": s.persistence_threshold}
    if scheme is Scheme.EXPLICIT:
        trs = [simulate(plant, ctrl, s.x0(), s.t_final, solver=Euler(dt=float(dt))) for dt in dts]
    else:
        trs = report_loop_sweep(plant, ctrl, s.x0(), s.t_final, np.asarray(dts, dtype=np.float64), n_positions=2)
    return [SweptRun(verdict=classify(tr, 0, tr.t, **kw), settling_time=float(settling_time(tr)[0]),
                     overshoot=float(overshoot(tr)[0])) for tr in trs]


def _onset(s: Settings, k1: float, scheme: Scheme, grid: NDArray[np.float64], swept: list[SweptRun],
           target: Behaviour) -> tuple[float, float] | None:
    """Bracket ``(lo, hi)`` of the smallest swept step where ``target`` starts, bisected to tol.

    ``hi`` shows ``target``, ``lo`` does not; None if no swept step shows it (or the first does).
    """
    hits = [i for i, r in enumerate(swept) if r.verdict.behaviour is target]
    if not hits or hits[0] == 0:
        return None
    lo, hi = float(grid[hits[0] - 1]), float(grid[hits[0]])
    while hi - lo > s.bisection_tol:
        mid = 0.5 * (lo + hi)
        if _runs(s, k1, scheme, [mid])[0].verdict.behaviour is target:
            hi = mid
        else:
            lo = mid
    return lo, hi


def _consistent(s: Settings, runs: dict[float, list[SweptRun]]) -> NDArray[np.bool_]:
    """Steps at which the report's three statements hold together (see docs/findings.md).

    ``k1_nominal`` settles; ``k1_chatter`` chatters; ``k1_low`` settles, later and with more
    overshoot than ``k1_nominal``.
    """
    lo, nom, hi = runs[s.k1_low], runs[s.k1_nominal], runs[s.k1_chatter]
    ok = []
    for a, b, c in zip(lo, nom, hi):
        clean = b.verdict.behaviour is Behaviour.SETTLES
        chat = c.verdict.behaviour is Behaviour.CHATTERS
        slow = (a.verdict.behaviour is Behaviour.SETTLES and a.settling_time > b.settling_time
                and a.overshoot > b.overshoot)
        ok.append(clean and chat and slow)
    return np.array(ok, dtype=bool)


def _longest_run(mask: NDArray[np.bool_]) -> tuple[int, int] | None:
    best, start = None, None
    for i, v in enumerate([*mask, False]):
        if v and start is None:
            start = i
        if not v and start is not None:
            if best is None or i - start > best[1] - best[0] + 1:
                best = (start, i - 1)
            start = None
    return best


def _metrics(tr: Trajectory) -> tuple[float, float]:
    return float(settling_time(tr)[0]), float(overshoot(tr)[0])


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _select_step(s: Settings, grid: NDArray[np.float64], runs: dict[Scheme, dict[float, list[SweptRun]]],
                 h_semi_chatter: float) -> dict[str, Any]:
    """The report's step from the sweep: the ``report_euler_*`` keys (see docs/findings.md)."""
    v: dict[str, Any] = {}
    consistent = {sc: _consistent(s, runs[sc]) for sc in Scheme}
    v["report_loop_reproduces_report"] = {sc.value: bool(consistent[sc].any()) for sc in Scheme}
    span = {sc: _longest_run(consistent[sc]) for sc in Scheme}
    if span[Scheme.SEMI_IMPLICIT] is not None:
        scheme_used = Scheme.SEMI_IMPLICIT
    elif span[Scheme.EXPLICIT] is not None:
        scheme_used = Scheme.EXPLICIT
    else:
        scheme_used = None
    if scheme_used is not None:
        i0, i1 = span[scheme_used]
        mid = 0.5 * (grid[i0] + grid[i1])
        idx = np.flatnonzero(consistent[scheme_used])
        h = float(grid[idx[np.argmin(np.abs(grid[idx] - mid))]])
        v["report_euler_dt"] = h
        v["report_euler_dt_interval"] = [float(grid[i0]), float(grid[i1])]
        v["report_euler_scheme"] = scheme_used.value
        v["report_euler_dt_reason"] = (
            f"the {scheme_used.value} step closest to the middle of the longest run of swept steps at which "
            f"k1 = {s.k1_nominal:g} settles, k1 = {s.k1_chatter:g} chatters and k1 = {s.k1_low:g} settles "
            f"slower and with more overshoot than k1 = {s.k1_nominal:g}"
        )
    else:
        # no step reproduces all three: the middle of the steps where k1 = nominal is clean and
        # k1 = chatter chatters (semi-implicit reading), said so in a key
        semi_runs = runs[Scheme.SEMI_IMPLICIT]
        two = np.array([a.verdict.behaviour is Behaviour.SETTLES and b.verdict.behaviour is Behaviour.CHATTERS
                        for a, b in zip(semi_runs[s.k1_nominal], semi_runs[s.k1_chatter])])
        sp_ = _longest_run(two)
        if sp_ is None:
            h = float(h_semi_chatter * 1.1)
            v["report_euler_dt_interval"] = None
            v["report_euler_dt_reason"] = (
                "no swept step reproduces the report's statements under either reading; 1.1 times the linear "
                "critical semi-implicit step of the chattering gain"
            )
        else:
            h = float(grid[(sp_[0] + sp_[1]) // 2])
            v["report_euler_dt_interval"] = [float(grid[sp_[0]]), float(grid[sp_[1]])]
            v["report_euler_dt_reason"] = (
                f"no swept step reproduces all three statements; the middle of the steps at which k1 = "
                f"{s.k1_nominal:g} settles and k1 = {s.k1_chatter:g} chatters (semi-implicit)"
            )
        v["report_euler_dt"] = h
        v["report_euler_scheme"] = Scheme.SEMI_IMPLICIT.value
    return v


def infer_report_dt(settings: Settings | None = None, progress: Progress = no_progress) -> dict[str, Any]:
    """Only the step inference of :func:`compute` (both sweeps, no bisection, no figures).

    For the other sections, which need the report's step without the rest of finding 1.

    Returns
    -------
    dict
        ``report_euler_dt`` [s] (a positive float), ``report_euler_dt_interval``,
        ``report_euler_scheme``, ``report_euler_dt_reason``, ``report_loop_reproduces_report``.
    """
    s = Settings() if settings is None else settings
    if not isinstance(s, Settings):
        raise ParameterError(f"settings must be a findings_two_link.Settings; got {type(s).__name__}")
    grid = s.sweep_grid()
    runs = {}
    for scheme in Scheme:
        progress(f"two-link: Euler step sweep ({scheme.value})")
        runs[scheme] = {k: _runs(s, k, scheme, grid) for k in s.k1_values}
    A = closed_loop_matrix(s.plant(), s.controller(s.k1_chatter))
    h_c = semi_implicit_critical_step(A)
    return _select_step(s, grid, runs, h_c)


# ---------------------------------------------------------------------------------------------
# compute
# ---------------------------------------------------------------------------------------------
def compute(settings: Settings | None = None, progress: Progress = no_progress) -> FindingResult:
    """Recompute findings 1 and 5 (see the module docstring and ``docs/findings.md``).

    Parameters
    ----------
    settings : Settings, optional
        Default :class:`Settings` (the full report run).
    progress : callable(str)
        Called before each long step.

    Returns
    -------
    FindingResult
        Section ``"two_link"``.
    """
    s = Settings() if settings is None else settings
    if not isinstance(s, Settings):
        raise ParameterError(f"settings must be a findings_two_link.Settings; got {type(s).__name__}")
    plant = s.plant()
    q_ref = np.asarray(s.q_ref)
    ks = s.k1_values
    v: dict[str, Any] = {}

    # --- linearisation ----------------------------------------------------------------------
    progress("two-link: linearisation and critical Euler steps")
    M = plant.mass_matrix(q_ref)
    mu = np.linalg.eigvalsh(M)
    v["mass_matrix_eigenvalues"] = [float(x) for x in mu]
    A = {k: closed_loop_matrix(plant, s.controller(k)) for k in ks}
    lam = {k: np.linalg.eigvals(A[k]) for k in ks}
    h_exp = {k: explicit_critical_step(lam[k]) for k in ks}
    h_semi = {k: semi_implicit_critical_step(A[k]) for k in ks}
    v["closed_loop_eigenvalues"] = {
        _key(k): [[float(z.real), float(z.imag)] for z in sorted(lam[k], key=lambda z: (z.real, z.imag))] for k in ks
    }
    v["critical_dt_explicit"] = {_key(k): h_exp[k] for k in ks}
    v["critical_dt_semi_implicit"] = {_key(k): h_semi[k] for k in ks}
    # how the semi-implicit step loses stability: the multiplier that leaves the unit circle
    # just above h_c, real and near -1 (a period-two "flip") or complex
    crossing = {}
    for k in ks:
        z = np.linalg.eigvals(semi_implicit_step_matrix(A[k], h_semi[k] * (1 + 1e-9)))
        zc = z[np.argmax(np.abs(z))]
        crossing[k] = [float(zc.real), float(zc.imag)]
    v["semi_implicit_crossing_multiplier"] = {_key(k): crossing[k] for k in ks}
    # the report gives no Kp: the linear window [h_c(k1_chatter), h_c(k1_nominal)) of steps at
    # which the chattering gain flips and the nominal one does not, for other Kp
    window = []
    for kp in s.Kp_study:
        sk = Settings(**{**_settings_dict(s), "Kp": kp})
        hc = {k: semi_implicit_critical_step(closed_loop_matrix(plant, sk.controller(k)))
              for k in (s.k1_low, s.k1_nominal, s.k1_chatter)}
        window.append({"Kp": float(kp), "lo": hc[s.k1_chatter], "hi": hc[s.k1_nominal],
                       "low_gain_stable_there": bool(hc[s.k1_low] > hc[s.k1_nominal])})
    v["linear_chattering_window_by_Kp"] = window
    v["semi_implicit_flip_at_critical_dt"] = {
        _key(k): bool(abs(crossing[k][1]) < 1e-6 and abs(crossing[k][0] + 1.0) < 1e-6) for k in ks
    }

    # --- accurate runs ----------------------------------------------------------------------
    progress("two-link: accurate runs (Dopri5)")
    grid_out = np.arange(0.0, s.t_final + 0.5 * s.output_dt, s.output_dt)
    grid_out[-1] = min(grid_out[-1], s.t_final)
    acc = {k: simulate(plant, s.controller(k), s.x0(), s.t_final, solver=s.accurate(), t_eval=grid_out) for k in ks}
    acc_m = {k: _metrics(acc[k]) for k in ks}
    v["settling_time_accurate"] = {_key(k): _finite(acc_m[k][0]) for k in ks}
    v["overshoot_accurate"] = {_key(k): acc_m[k][1] for k in ks}
    nominal = acc[s.k1_nominal]
    u_final = nominal.u[0, -1]
    g_ref = plant.gravity(q_ref)
    v["u_final"] = [float(x) for x in u_final]
    v["g_at_q_ref"] = [float(x) for x in g_ref]
    v["u_final_minus_g"] = [float(x) for x in u_final - g_ref]
    v["final_error_accurate"] = float(np.linalg.norm(nominal.x[0, -1, :2] - q_ref))

    # --- the sweep under both readings -----------------------------------------------------
    grid = s.sweep_grid()
    runs: dict[Scheme, dict[float, list[SweptRun]]] = {}
    for scheme in Scheme:
        progress(f"two-link: Euler step sweep ({scheme.value})")
        runs[scheme] = {k: _runs(s, k, scheme, grid) for k in ks}

    progress("two-link: bisection of the chattering onset")
    onset = {sc: _onset(s, s.k1_chatter, sc, grid, runs[sc][s.k1_chatter], Behaviour.CHATTERS) for sc in Scheme}
    semi_onset = onset[Scheme.SEMI_IMPLICIT]
    if semi_onset is None:
        v["euler_chattering_dt"] = None
        v["euler_chattering_dt_reason"] = (
            f"no swept step in [{s.dt_min:g}, {s.dt_max:g}] s makes the k1 = {s.k1_chatter:g} report loop chatter"
        )
    else:
        v["euler_chattering_dt"] = semi_onset[1]
        v["euler_chattering_dt_bracket"] = list(semi_onset)
    v["euler_chattering_dt_linear"] = h_semi[s.k1_chatter]
    exp_onset = onset[Scheme.EXPLICIT]
    v["explicit_euler_chattering_dt"] = None if exp_onset is None else exp_onset[1]
    if exp_onset is None:
        v["explicit_euler_chattering_dt_reason"] = _no_chatter_reason(s, grid, runs[Scheme.EXPLICIT][s.k1_chatter])
    v["explicit_euler_chattering_dt_linear"] = h_exp[s.k1_chatter]

    # --- the report's step ------------------------------------------------------------------
    v.update(_select_step(s, grid, runs, h_semi[s.k1_chatter]))
    h = v["report_euler_dt"]
    i_h = int(np.argmin(np.abs(grid - h)))
    v["report_dt_behaviour"] = {
        sc.value: {_key(k): runs[sc][k][i_h].verdict.behaviour.value for k in ks} for sc in Scheme
    }

    # --- runs at the report's step ------------------------------------------------------------
    progress("two-link: runs at the report's step")
    n_h = math.floor(s.t_final / h * (1 + 1e-12))
    grid_h = np.arange(n_h + 1) * h
    kw = {"tail_fraction": s.tail_fraction, "index_threshold": s.index_threshold,
          "persistence_threshold": s.persistence_threshold}
    semi = {k: report_loop(plant, s.controller(k), s.x0(), s.t_final, h, n_positions=2) for k in ks}
    expl = {k: simulate(plant, s.controller(k), s.x0(), s.t_final, solver=Euler(dt=h), t_eval=grid_h) for k in ks}
    acc_h = {k: simulate(plant, s.controller(k), s.x0(), s.t_final, solver=s.accurate(), t_eval=grid_h) for k in ks}
    # the digital runs are sampled at k h (figure) and (k + 1/2) h, where each held value is
    # seen once (the chattering test; see lasalle.chattering_index)
    mid_h = grid_h[:-1] + 0.5 * h
    te_dig = np.sort(np.concatenate([grid_h, mid_h]))
    at_kh = np.searchsorted(te_dig, grid_h)
    dig_all = {k: simulate(plant, s.controller(k), s.x0(), s.t_final, solver=s.accurate(), t_eval=te_dig,
                           sample_period=h, divergence_bound=s.digital_divergence_bound) for k in ks}
    dig = {k: _rows(dig_all[k], at_kh) for k in ks}
    ver_acc = {k: classify(acc_h[k], 0, grid_h, **kw) for k in ks}
    ver_dig = {k: classify(dig_all[k], 0, mid_h, **kw) for k in ks}
    semi_m = {k: _metrics(semi[k]) for k in ks}
    kc = s.k1_chatter
    v["chattering_in_accurate_k1_2"] = ver_acc[kc].behaviour is Behaviour.CHATTERS
    v["chattering_index_accurate"] = {_key(k): ver_acc[k].index for k in ks}
    v["chattering_index_report_loop"] = {_key(k): classify(semi[k], 0, semi[k].t, **kw).index for k in ks}
    v["chattering_index_threshold"] = s.index_threshold
    # the data behind the threshold: the index of every bounded swept run, by verdict
    swept = [r.verdict for sc in Scheme for k in ks for r in runs[sc][k] if r.verdict.behaviour is not Behaviour.DIVERGES]
    quiet = [x.index for x in swept if x.behaviour is not Behaviour.CHATTERS and x.visible]
    loud = [x.index for x in swept if x.behaviour is Behaviour.CHATTERS]
    v["chattering_index_max_not_chattering"] = max(quiet) if quiet else None
    v["chattering_index_min_chattering"] = min(loud) if loud else None
    v["chattering_amplitude_report_loop_k1_2"] = _finite(classify(semi[kc], 0, semi[kc].t, **kw).amplitude)
    v["settling_time_report_loop"] = {_key(k): _finite(semi_m[k][0]) for k in ks}
    v["overshoot_report_loop"] = {_key(k): semi_m[k][1] for k in ks}
    v["digital_controller_behaviour"] = {_key(k): ver_dig[k].behaviour.value for k in ks}
    v["digital_controller_status"] = {_key(k): dig[k].describe_status(0) for k in ks}
    zoh = {k: digital_step_matrix(plant, s.controller(k), h) for k in ks}
    v["digital_linear_spectral_radius"] = {_key(k): float(np.max(np.abs(np.linalg.eigvals(zoh[k])))) for k in ks}
    mult_exp = {k: 1.0 + h * lam[k] for k in ks}
    mult_semi = {k: np.linalg.eigvals(semi_implicit_step_matrix(A[k], h)) for k in ks}
    mult_dig = {k: np.linalg.eigvals(zoh[k]) for k in ks}
    v["euler_multipliers_at_report_dt"] = {
        _key(k): [[float(z.real), float(z.imag)] for z in sorted(mult_exp[k], key=lambda z: (z.real, z.imag))] for k in ks
    }
    v["euler_multiplier_moduli_at_report_dt"] = {_key(k): sorted(float(x) for x in np.abs(mult_exp[k])) for k in ks}
    v["semi_implicit_multiplier_moduli_at_report_dt"] = {
        _key(k): sorted(float(x) for x in np.abs(mult_semi[k])) for k in ks
    }
    v["settling_steps_at_report_dt"] = _finite(acc_m[s.k1_nominal][0] / h)

    # --- several initial states -------------------------------------------------------------
    progress("two-link: several initial states")
    x0s = np.array([[*s.q0, 0.0, 0.0], *[[*q, 0.0, 0.0] for q in s.extra_q0]])
    many = simulate(plant, s.controller(s.k1_nominal), x0s, s.t_final, solver=s.accurate(), t_eval=grid_out)
    many_semi = report_loop(plant, s.controller(s.k1_nominal), x0s, s.t_final, h, n_positions=2)
    st_many = settling_time(many)
    st_many_semi = settling_time(many_semi)
    v["initial_states"] = [list(map(float, r[:2])) for r in x0s]
    v["settling_time_initial_states"] = [_finite(x) for x in st_many]
    v["settling_time_initial_states_report_loop"] = [_finite(x) for x in st_many_semi]
    v["all_initial_states_settle"] = bool(np.all(np.isfinite(st_many)))

    # --- the stability argument of I.B: passive, zero-state observable, damping injection ------
    from ..verify import verify

    cert = verify(plant, s.controller(s.k1_nominal), region=None)
    v["stability"] = {"conclusion": cert.conclusion, "argument": cert.argument, "V_positive": cert.V_positive,
                      "V_radially_unbounded": cert.V_radially_unbounded, "invariance": cert.invariance,
                      "invariance_chain": list(cert.stability.invariance.chain) if cert.stability else []}

    # --- claims -----------------------------------------------------------------------------
    claims = _claims(s, v, h_exp, h_semi, acc_m, semi_m, ver_acc, ver_dig, st_many, st_many_semi)
    evidence = (
        _fig_sweep(s, grid, runs, v, h_exp, h_semi),
        _fig_multipliers(s, h, mult_exp, mult_semi, mult_dig),
        _fig_k1_2(s, h, grid_h, acc_h[kc], semi[kc], expl[kc], dig[kc]),
        _fig_torque(s, nominal, g_ref),
        _fig_initial_states(s, many, x0s),
    )
    return FindingResult(section=SECTION, values=v, claims=claims, evidence=evidence)


def _settings_dict(s: Settings) -> dict[str, Any]:
    return {f.name: getattr(s, f.name) for f in fields(s)}


def _key(k: float) -> str:
    return f"k1={k:g}"


def _no_chatter_reason(s: Settings, grid, swept: list[SweptRun]) -> str:
    verdicts = [r.verdict for r in swept]
    kinds = {b.value: sum(1 for x in verdicts if x.behaviour is b) for b in Behaviour}
    top = max((x.index for x in verdicts if x.behaviour is not Behaviour.DIVERGES), default=0.0)
    return (
        f"explicit Euler never chatters at k1 = {s.k1_chatter:g} on the {grid.size} steps in "
        f"[{s.dt_min:g}, {s.dt_max:g}] s: runs by behaviour {kinds}; the largest tail chattering index of a bounded "
        f"run is {top:.3f} < {s.index_threshold:g}"
    )


def _round_to_report(value: float, written: float, resolution: float = 1.0) -> bool:
    """Whether ``value`` rounds to the report's ``written`` number at ``resolution`` (its last digit)."""
    return abs(value - written) <= 0.5 * resolution


def _claims(s, v, h_exp, h_semi, acc_m, semi_m, ver_acc, ver_dig, st_many, st_many_semi) -> tuple[Claim, ...]:
    h = v["report_euler_dt"]
    kn, kc, kl = s.k1_nominal, s.k1_chatter, s.k1_low
    tol = f"Dopri5 rtol {s.rtol:g}, atol {s.atol:g}"
    ts = acc_m[kn][0]
    steps = v["settling_steps_at_report_dt"]
    u1, u2 = v["u_final"]
    g1, g2 = v["g_at_q_ref"]
    # "approximately 20": within a factor 2 either way, read as loop steps or as seconds
    steps_fit = steps is not None and 20 / 2 <= steps <= 20 * 2
    seconds_fit = bool(np.isfinite(ts) and 20 / 2 <= ts <= 20 * 2)
    c = []
    c.append(Claim(
        section=SECTION,
        report="\"the state q converges to q_r in approximately 20 iterations\" (q0 = [1, 2], k1 = 1)",
        measured=(
            f"2 % settling time {ts:.3g} s ({tol}); at the inferred step dt = {h:.4g} s that is {steps:.0f} loop "
            f"steps ({'about' if steps_fit else 'not'} 20); 20 steps would need dt = {ts / 20:.3g} s, "
            f"{'above' if ts / 20 > max(h_exp[kn], h_semi[kn]) else 'within'} both critical steps at k1 = {kn:g} "
            f"(explicit {h_exp[kn]:.3g} s, semi-implicit {h_semi[kn]:.3g} s). Read as seconds: 20 vs {ts:.3g} s "
            f"({'within' if seconds_fit else 'outside'} a factor 2). The report does not say what an iteration is"
        ),
        holds=True if steps_fit else (None if seconds_fit else False),
        evidence=("two_link_initial_states_error",),
    ))
    ok1, ok2 = _round_to_report(u1, 20.0), _round_to_report(u2, 5.0)
    is_gravity = bool(np.max(np.abs(v["u_final_minus_g"])) <= 1e-3 * np.max(np.abs(v["g_at_q_ref"])))
    c.append(Claim(
        section=SECTION,
        report="\"u_1 stabilizes at approximately 20 N-m and u_2 stabilizes at approximately 5 N-m\"",
        measured=(
            f"u(t_final = {s.t_final:g} s) = [{u1:.4g}, {u2:.4g}] N m ({tol}) against g(q_r) = [{g1:.4g}, {g2:.4g}] "
            f"N m from the plant's gravity formula"
            + (": the steady torque is the gravity torque at q_r" if is_gravity else "")
            + f" (u - g = [{v['u_final_minus_g'][0]:.2g}, {v['u_final_minus_g'][1]:.2g}] N m); "
            f"rounded to the report's digits: {'yes' if ok1 else 'no'} and {'yes' if ok2 else 'no'}"
        ),
        holds=ok1 and ok2,
        evidence=("two_link_torque_convergence",),
    ))
    semi_beh = v["report_dt_behaviour"][Scheme.SEMI_IMPLICIT.value]
    exp_beh = v["report_dt_behaviour"][Scheme.EXPLICIT.value]
    c.append(Claim(
        section=SECTION,
        report="k1 = 2: \"the control input components oscillate at a very high frequency about some mean ... "
        "increasing the value of the gain k1 increases chattering in our system\"",
        measured=(
            f"accurate run ({tol}): chattering index {ver_acc[kc].index:.3f} on a grid of {h:.4g} s "
            f"(threshold {s.index_threshold:g}): {ver_acc[kc].behaviour.value}. The report's loop (semi-implicit "
            f"Euler) chatters for dt >= {_fmt(v['euler_chattering_dt'])} s (bisected; linear prediction "
            f"{h_semi[kc]:.4g} s, where a multiplier leaves the unit circle at "
            f"{_complex(v['semi_implicit_crossing_multiplier'][_key(kc)])}"
            f"{': a period-two oscillation' if v['semi_implicit_flip_at_critical_dt'][_key(kc)] else ''}); "
            f"at dt = {h:.4g} s it "
            f"{semi_beh[_key(kc)]}; explicit Euler at that step: {exp_beh[_key(kc)]}; a digital controller at "
            f"period {h:.4g} s (ZOH, accurate plant): {ver_dig[kc].behaviour.value} "
            f"(linear spectral radius {v['digital_linear_spectral_radius'][_key(kc)]:.3g})"
            + (". The chattering is the integrator's, not the controller's"
               if not v["chattering_in_accurate_k1_2"] and semi_beh[_key(kc)] == Behaviour.CHATTERS.value else "")
        ),
        holds=bool(v["chattering_in_accurate_k1_2"]),
        evidence=("two_link_euler_step_sweep", "two_link_euler_multipliers", "two_link_k1_2_integrations"),
    ))
    slower = acc_m[kl][0] > acc_m[kn][0]
    more_os = acc_m[kl][1] > acc_m[kn][1]
    c.append(Claim(
        section=SECTION,
        report="k1 = 0.5: \"the response of system becomes sluggish ... and there is significant overshoot\"",
        measured=(
            f"accurate: 2 % settling time {_fmt(acc_m[kl][0], '.3g')} s vs {_fmt(acc_m[kn][0], '.3g')} s at k1 = "
            f"{kn:g}, overshoot {100 * acc_m[kl][1]:.0f} % vs {100 * acc_m[kn][1]:.0f} % ({tol}); report loop at "
            f"dt = {h:.4g} s: {semi_beh[_key(kl)]}, settling {_fmt(semi_m[kl][0], '.3g')} s, overshoot "
            f"{100 * semi_m[kl][1]:.0f} %; explicit Euler at that step: {exp_beh[_key(kl)]}"
        ),
        holds=bool(slower and more_os),
        evidence=(),
    ))
    n = len(st_many)
    c.append(Claim(
        section=SECTION,
        report="\"different initial states all converge to the constant reference in approximately 20 iterations\"",
        measured=(
            f"{int(np.sum(np.isfinite(st_many)))} of {n} initial states settle to 2 % ({tol}), settling times "
            + ", ".join(_fmt(x, '.3g') for x in st_many) + " s; report loop at dt = "
            f"{h:.4g} s: {int(np.sum(np.isfinite(st_many_semi)))} of {n} settle"
        ),
        holds=bool(np.all(np.isfinite(st_many))),
        evidence=("two_link_initial_states_error",),
    ))
    st = v["stability"]
    c.append(Claim(
        section=SECTION,
        report="the modified dynamics are passive with y = e_dot and (nu, y) zero-state observable, so nu = "
        "-k1 tanh(e_dot) makes q track the constant q_r (I.B)",
        measured=(
            f"lasalle.verify at k1 = {s.k1_nominal:g}: {st['conclusion']}. {st['argument']} Invariance chain: "
            + " => ".join(st["invariance_chain"]) if st["invariance_chain"] else
            f"lasalle.verify at k1 = {s.k1_nominal:g}: {st['conclusion']}. {st['argument']}"
        ),
        holds=st["conclusion"] == "globally asymptotically stable",
        evidence=("two_link_initial_states_error",),
    ))
    c.append(Claim(
        section=SECTION,
        report="the loop \"dq_next = dq_prev + ddq dt, q_next = q_prev + dq dt\" at an unstated dt",
        measured=(
            f"inferred step {h:.4g} s ({v['report_euler_scheme']} reading; "
            + ("interval " + " to ".join(f"{x:.4g}" for x in v["report_euler_dt_interval"]) + " s"
               if v.get("report_euler_dt_interval") else "no interval")
            + f"). All three statements hold at some step: semi-implicit "
            f"{'yes' if v['report_loop_reproduces_report']['semi-implicit'] else 'no'}, explicit "
            f"{'yes' if v['report_loop_reproduces_report']['explicit'] else 'no'}"
        ),
        holds=bool(any(v["report_loop_reproduces_report"].values())),
        evidence=("two_link_euler_step_sweep",),
    ))
    return tuple(c)


def _complex(z: list[float]) -> str:
    return f"{z[0]:.3g}" if abs(z[1]) < 1e-9 else f"{z[0]:.3g} {'+' if z[1] >= 0 else '-'} {abs(z[1]):.3g}i"


def _fmt(x: float | None, spec: str = ".4g") -> str:
    if x is None or not np.isfinite(x):
        return "none (never within the horizon)"
    return format(x, spec)


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------
def _evidence(**kw: Any) -> Evidence:
    """An :class:`Evidence` whose axes titles fit the figure's width (10 pt)."""
    for ax in kw["figure"].axes:
        ax.title.set_fontsize(10)
    return Evidence(**kw)


def _figure(rows: int, width: float = 8.0, height: float = 3.0) -> tuple[Figure, list]:
    fig = Figure(figsize=(width, height * rows), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, list(fig.subplots(rows, 1, squeeze=False)[:, 0])


def _fig_sweep(s, grid, runs, v, h_exp, h_semi) -> Evidence:
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    fig, (ax, bx) = _figure(2, height=3.2)
    series: dict[str, NDArray[np.float64]] = {"dt_s": grid}
    colors = dict(zip(s.k1_values, ("tab:blue", "tab:green", "tab:red")))
    rows, labels = [], []
    for sc, style in ((Scheme.SEMI_IMPLICIT, "-"), (Scheme.EXPLICIT, "--")):
        for k in s.k1_values:
            ver = [r.verdict for r in runs[sc][k]]
            idx = np.array([np.nan if x.behaviour is Behaviour.DIVERGES else x.index for x in ver])
            code = np.array([BEHAVIOUR_CODE[x.behaviour] for x in ver])
            name = f"{sc.value}_k1_{k:g}"
            series[f"chattering_index_{name}"] = idx
            series[f"behaviour_{name}"] = code
            ax.plot(grid, idx, style, color=colors[k], label=f"k1 = {k:g}, {sc.value}")
            rows.append(code)
            labels.append(f"k1 = {k:g}, {sc.value}")
    kc = s.k1_chatter
    ax.axvline(h_semi[kc], color="tab:red", lw=0.8, ls=":", label=f"linear h_c, semi-implicit, k1 = {kc:g}")
    ax.axvline(h_exp[kc], color="tab:red", lw=0.8, ls="-.", label=f"linear h_c, explicit, k1 = {kc:g}")
    ax.axhline(s.index_threshold, color="0.4", lw=0.8, ls="--", label=f"threshold {s.index_threshold:g}")
    # the behaviour map: one row per (scheme, k1), one column per step
    step = grid[1] - grid[0]
    edges = np.append(grid - 0.5 * step, grid[-1] + 0.5 * step)
    cmap = ListedColormap(["#9ecae1", "#fdd0a2", "#e6550d", "#636363"])
    bx.pcolormesh(edges, np.arange(len(rows) + 1), np.array(rows), cmap=cmap, vmin=-0.5, vmax=3.5)
    bx.set_yticks(np.arange(len(rows)) + 0.5, labels, fontsize=7)
    bx.set_ylabel("run (gain, reading)")
    bx.legend(handles=[Patch(color=cmap(int(c)), label=b.value) for b, c in BEHAVIOUR_CODE.items()],
              fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.25))
    for a in (ax, bx):
        a.axvline(v["report_euler_dt"], color="k", lw=1.2, label=f"inferred report dt = {v['report_euler_dt']:.4g} s")
        if v.get("report_euler_dt_interval"):
            lo, hi = v["report_euler_dt_interval"]
            a.axvspan(lo - 0.5 * step, hi + 0.5 * step, fill=False, hatch="//", edgecolor="0.3", lw=0.0, zorder=3)
        a.set_xlabel("Euler step dt [s]")
        a.set_xlim(edges[0], edges[-1])
    ax.set_ylabel("chattering index [-]")
    ax.set_title(f"Two-link arm: Euler step sweep, q0 = {list(s.q0)} rad, {s.t_final:g} s runs (gaps: diverged)")
    ax.legend(fontsize=6, ncol=2, loc="center right")
    bx.set_title("Behaviour of each run (hatched: the report's three statements hold)")
    caption = (
        f"Forward (explicit, lasalle.Euler) and semi-implicit (the report's loop) Euler at {grid.size} steps from "
        f"{s.dt_min:g} to {s.dt_max:g} s, Kp = {s.Kp:g} I N m/rad, t_final = {s.t_final:g} s. Chattering index: "
        f"fraction of steps on which u's increment reverses, on the run's own steps in the last "
        f"{s.tail_fraction:.2g} of the horizon; 'chatters' = index >= {s.index_threshold:g} with a persistent "
        f"two-step component. Vertical lines: linear critical steps for k1 = {kc:g} [s]; black: the inferred step."
    )
    return _evidence(name="two_link_euler_step_sweep", title="Chattering against the Euler step", figure=fig,
                    series=series, caption=caption)


def _fig_multipliers(s, h, mult_exp, mult_semi, mult_dig) -> Evidence:
    fig, (ax,) = _figure(1, width=6.5, height=6.0)
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8, label="unit circle")
    colors = dict(zip(s.k1_values, ("tab:blue", "tab:green", "tab:red")))
    rows = []
    for code, (name, mult, marker) in enumerate((("explicit Euler 1 + h lambda", mult_exp, "o"),
                                                 ("semi-implicit Euler", mult_semi, "s"),
                                                 ("digital controller (ZOH)", mult_dig, "^"))):
        for k in s.k1_values:
            z = mult[k]
            ax.scatter(z.real, z.imag, marker=marker, facecolors="none", edgecolors=colors[k], s=40,
                       label=f"{name}, k1 = {k:g}")
            rows += [(k, code, zz.real, zz.imag, abs(zz)) for zz in z]
    r = np.array(rows)
    ax.set_aspect("equal")
    ax.set_xlabel("Re(multiplier) [-]")
    ax.set_ylabel("Im(multiplier) [-]")
    ax.set_title(f"Per-step multipliers of the linearised loop at h = {h:.4g} s")
    ax.legend(fontsize=6, loc="lower left")
    caption = (
        f"Eigenvalues lambda of the closed loop linearised at q = q_r, dq = 0 (M(q_r) e'' + k1 e' + Kp e = 0, "
        f"Kp = {s.Kp:g} I N m/rad); explicit Euler multipliers 1 + h lambda, eigenvalues of one semi-implicit "
        f"step, and of one period of the zero-order-hold loop (matrix exponential), h = {h:.4g} s. Outside the "
        "unit circle: the step amplifies that mode. scheme: 0 explicit, 1 semi-implicit, 2 digital."
    )
    return _evidence(name="two_link_euler_multipliers", title="Euler multipliers and the unit circle", figure=fig,
                    series={"k1_Nm": r[:, 0], "scheme": r[:, 1], "re": r[:, 2], "im": r[:, 3], "modulus": r[:, 4]},
                    caption=caption)


def _fig_k1_2(s, h, grid_h, acc, semi, expl, dig) -> Evidence:
    fig, (ax, bx, cx) = _figure(3, height=2.7)
    T = min(grid_h.size, semi.t.size)
    t = grid_h[:T]
    series = {"t_s": t}
    labels = {
        "accurate": f"accurate (Dopri5 rtol {s.rtol:g})",
        "report_loop": f"report loop (semi-implicit Euler), dt = {h:.4g} s",
        "explicit_euler": f"explicit Euler, dt = {h:.4g} s ({expl.describe_status(0)})",
        "digital": f"digital controller, ZOH {h:.4g} s ({dig.describe_status(0)})",
    }
    tail = t >= t[-1] - 3.0
    for name, tr, style in (("accurate", acc, "-"), ("report_loop", semi, "-"), ("explicit_euler", expl, "--"),
                            ("digital", dig, ":")):
        u1 = tr.u[0, :T, 0]
        q2 = tr.x[0, :T, 1]
        series[f"u1_{name}_Nm"] = u1
        series[f"q2_{name}_rad"] = q2
        ax.plot(t, u1, style, lw=0.9, label=labels[name])
        bx.plot(t, q2, style, lw=0.9, label=labels[name])
        cx.plot(t[tail], u1[tail], style, lw=0.9, marker="." if name == "report_loop" else None, ms=3,
                label=labels[name])
    for a, key in ((ax, "u1"), (bx, "q2")):
        ref = np.concatenate([series[f"{key}_accurate_{'Nm' if key == 'u1' else 'rad'}"],
                              series[f"{key}_report_loop_{'Nm' if key == 'u1' else 'rad'}"]])
        ref = ref[np.isfinite(ref)]
        lo, hi = float(ref.min()), float(ref.max())
        pad = 0.2 * (hi - lo)
        a.set_ylim(lo - pad, hi + pad)
        a.set_xlim(0.0, min(t[-1], 15.0))
    ax.set_ylabel("u1 [N m]")
    ax.set_title(f"Two-link arm, k1 = {s.k1_chatter:g}: one controller, four integrations")
    ax.legend(fontsize=6)
    bx.set_ylabel("q2 [rad]")
    cx.set_ylabel("u1 [N m]")
    mean = float(np.mean(series["u1_report_loop_Nm"][tail]))
    g1 = float(acc.plant.gravity(acc.controller.q_ref)[0])
    cx.set_title(f"last 3 s: report loop u1, mean {mean:.4g} N m (g1(q_r) = {g1:.4g} N m)")
    for a in (ax, bx, cx):
        a.set_xlabel("time t [s]")
    caption = (
        f"k1 = {s.k1_chatter:g}, Kp = {s.Kp:g} I N m/rad, q0 = {list(s.q0)} rad at rest; samples every h = {h:.4g} s. "
        f"Accurate: Dopri5 rtol {s.rtol:g}, atol {s.atol:g}; report loop: semi-implicit Euler dt = {h:.4g} s; "
        f"explicit Euler dt = {h:.4g} s; digital: u held over {h:.4g} s, plant by Dopri5 rtol {s.rtol:g} "
        f"(a run stops when |x_i| > {s.digital_divergence_bound:g}). NaN in the CSV: the run had diverged."
    )
    return _evidence(name="two_link_k1_2_integrations", title="k1 = 2: accurate, report loop, Euler, digital",
                    figure=fig, series=series, caption=caption)


def _fig_torque(s, nominal, g_ref) -> Evidence:
    fig, (ax,) = _figure(1, height=3.6)
    t = nominal.t
    u_end = nominal.u[0, -1]
    ax.plot(t, nominal.u[0, :, 0], color="tab:blue", label="u1 accurate")
    ax.plot(t, nominal.u[0, :, 1], color="tab:orange", label="u2 accurate")
    ax.axhline(g_ref[0], color="tab:blue", lw=0.8, ls=":", label=f"g1(q_r) = {g_ref[0]:.4g} N m")
    ax.axhline(g_ref[1], color="tab:orange", lw=0.8, ls=":", label=f"g2(q_r) = {g_ref[1]:.4g} N m")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("torque u [N m]")
    ax.set_title(f"Two-link arm, k1 = {s.k1_nominal:g}: u({t[-1]:g} s) = [{u_end[0]:.4g}, {u_end[1]:.4g}] N m "
                 f"against g(q_r)")
    ax.legend(fontsize=7, ncol=2)
    caption = (
        f"u = g(q) - Kp e - k1 tanh(dq), Kp = {s.Kp:g} I N m/rad, k1 = {s.k1_nominal:g} N m, q0 = {list(s.q0)} rad; "
        f"Dopri5 rtol {s.rtol:g}, atol {s.atol:g}, output every {s.output_dt:g} s; g(q_r) from the plant's gravity "
        "formula (dotted). Torques in N m."
    )
    series = {"t_s": t, "u1_Nm": nominal.u[0, :, 0], "u2_Nm": nominal.u[0, :, 1],
              "g1_q_ref_Nm": np.full(t.size, g_ref[0]), "g2_q_ref_Nm": np.full(t.size, g_ref[1])}
    return _evidence(name="two_link_torque_convergence", title="Steady torque against g(q_r)", figure=fig,
                    series=series, caption=caption)


def _fig_initial_states(s, many, x0s) -> Evidence:
    fig, (ax,) = _figure(1, height=3.6)
    e = error_signal(many)
    series = {"t_s": many.t}
    for b in range(many.n_runs):
        label = f"q0 = [{x0s[b, 0]:g}, {x0s[b, 1]:g}]"
        ax.semilogy(many.t, np.maximum(e[b], 1e-12), label=label)
        series[f"error_run{b}_rad"] = e[b]
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("|q - q_r| [rad]")
    ax.set_title(f"Two-link arm, k1 = {s.k1_nominal:g}: several initial states")
    ax.legend(fontsize=7)
    caption = (
        f"Error norm |q - q_r| [rad] from {many.n_runs} initial angles at rest, k1 = {s.k1_nominal:g} N m, "
        f"Kp = {s.Kp:g} I N m/rad; Dopri5 rtol {s.rtol:g}, atol {s.atol:g}, output every {s.output_dt:g} s."
    )
    return _evidence(name="two_link_initial_states_error", title="Several initial states", figure=fig, series=series,
                    caption=caption)
