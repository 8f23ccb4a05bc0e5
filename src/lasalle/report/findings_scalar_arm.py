r"""Finding 4 of the report audit: backstepping for the scalar arm with an integrator.

The course report (section II) derives, for ``m(q) q'' + c(q, q') q' = xi``, ``xi' = tau``, the
virtual control ``k0 = c q' + m (q_r - q - q')`` and ``V1 = e^2/2 + q'^2/2 + (xi - k0)^2/2``,
and prints

.. math:: \tau = \dot k_0 - \frac{2\dot q}{m^2} - \frac{\xi}{m^2} + \frac{c\,\dot q}{m^2} + \frac{q_r - q}{m^2},

claiming ``V1_dot < 0``.  This module recomputes, on every run:

* ``V1_dot`` for the printed law and for the Lyapunov-derived law (``tau = k0_dot - q'/m - k z``)
  with SymPy, from the plant's and the controller's own formulas on symbols (the parameters
  ``p1, p3, q_r, k`` symbolic too), in the backstepping coordinate ``z = xi - k0``; the verdicts
  of :func:`lasalle.verify`; the factor the report's narrative drops; the law its own last
  condition gives; a state where ``V1_dot > 0`` and the value there;
* whether ``V1`` rises along simulated runs (from ``q0 = 1`` and from the counterexample);
* the final ``q``, the 2 % settling time and the range of ``tau`` and ``xi`` of both laws;
* the unit of ``tau`` by dimensional analysis (``sympy.physics.units``).
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from .._validate import finite_scalar
from ..controllers import BacksteppingLaw, BacksteppingScalarArm
from ..errors import ParameterError
from ..metrics import overshoot, settling_time
from ..plants import ScalarArm
from ..sim import Dopri5, Euler, Trajectory, simulate
from . import cases as C
from ._finding import Claim, Evidence, FindingResult, Progress, no_progress
from .findings_two_link import Settings as TwoLinkSettings
from .findings_two_link import infer_report_dt
from .loop import report_loop

SECTION = "scalar_arm"

#: The two laws, in the order of every per-law object of findings.json.
LAWS = (BacksteppingLaw.REPORT, BacksteppingLaw.LYAPUNOV)

#: Legend names of the laws.
LAW_NAME = {BacksteppingLaw.REPORT: "the report's printed law", BacksteppingLaw.LYAPUNOV: "Lyapunov-derived law"}


@dataclass(frozen=True, kw_only=True)
class Settings:
    """Every knob of finding 4; the defaults are the full report run.

    Attributes
    ----------
    p1, p3 : float
        Plant inertia coefficients [kg m^2] (the report gives none: lasalle's defaults).
    k : float
        Gain of the Lyapunov law on ``z`` [1/s].
    q_ref, q0 : float
        Reference and initial angle [rad] (report, section II.C); the arm starts at rest with
        ``xi = 0``.
    extra_q0 : tuple of float
        Further initial angles [rad] for "different initial conditions converge".
    t_final : float
        Horizon of the runs [s].
    long_t_final : float
        Horizon of a second run of the report's law, long enough for it to settle [s].
    rtol, atol : float
        Dopri5 tolerances.
    output_dt : float
        Output grid [s].
    report_dt : float or None
        The report's Euler step [s]; None infers it (``findings_two_link.infer_report_dt``,
        about 3 s) with the two-link finding's default settings, or its reduced ones when
        ``reduced_step_inference``, so that it equals ``two_link.report_euler_dt`` of the same
        report.
    reduced_step_inference : bool
        Infer the step with ``findings_two_link.Settings.reduced()`` (set by :meth:`reduced`).
    report_iterations : int
        The report's "around 100 iterations".
    search_samples, search_starts : int
        The refutation search of :func:`lasalle.verify`.
    map_points : int
        Points per axis of the V1_dot sign map.
    """

    p1: float = 3.473
    p3: float = 0.242
    k: float = 1.0
    q_ref: float = 0.3
    q0: float = C.SCALAR_ARM_Q0
    extra_q0: tuple[float, ...] = (-0.5, 0.0, 0.6, 1.5)
    t_final: float = C.T_FINAL["scalar-arm"]
    long_t_final: float = 600.0
    rtol: float = C.REPORT_SOLVER.rtol
    atol: float = C.REPORT_SOLVER.atol
    output_dt: float = 0.01
    report_dt: float | None = None
    reduced_step_inference: bool = False
    report_iterations: int = 100
    search_samples: int = 4096
    search_starts: int = 8
    map_points: int = 121

    @classmethod
    def reduced(cls) -> Settings:
        """Fewer samples and grid points for the test suite (same code paths)."""
        return cls(extra_q0=(0.0,), search_samples=512, search_starts=2, map_points=41, long_t_final=300.0,
                   output_dt=0.02, reduced_step_inference=True)

    def __post_init__(self) -> None:
        for name in ("t_final", "long_t_final", "rtol", "atol", "output_dt", "k"):
            finite_scalar(name, getattr(self, name), positive=True)
        if self.report_dt is not None:
            finite_scalar("report_dt", self.report_dt, positive=True)
        if not isinstance(self.reduced_step_inference, bool):
            raise ParameterError(f"reduced_step_inference must be True or False; got {self.reduced_step_inference!r}")
        if not self.long_t_final >= self.t_final:
            raise ParameterError(f"long_t_final must be >= t_final = {self.t_final}; got {self.long_t_final}")
        for name in ("report_iterations", "search_samples", "search_starts", "map_points"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 2:
                raise ParameterError(f"{name} must be an integer >= 2; got {v!r}")
        ScalarArm(p1=self.p1, p3=self.p3)  # raises if m(q) can vanish

    def plant(self) -> ScalarArm:
        """The arm."""
        return ScalarArm(p1=self.p1, p3=self.p3)

    def controller(self, law: BacksteppingLaw) -> BacksteppingScalarArm:
        """``BacksteppingScalarArm(law, k, q_ref)``."""
        return BacksteppingScalarArm(law=law, k=self.k, q_ref=self.q_ref)

    def accurate(self) -> Dopri5:
        """The accurate solver."""
        return Dopri5(rtol=self.rtol, atol=self.atol)


# ---------------------------------------------------------------------------------------------
# The symbolic part
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Derivation:
    """What SymPy shows about V1_dot (all strings are SymPy's printing; bools are identities)."""

    V1_dot_report_law: str  #: for the printed tau, in z = xi - k0, with m = m(q), e = q - q_r
    V1_dot_report_law_holds: bool
    V1_dot_lyapunov_law: str
    V1_dot_lyapunov_law_holds: bool
    V1_dot_general: str  #: for any tau
    V1_dot_general_holds: bool
    narrative_term: str  #: the report's last line's second term, in z
    narrative_term_holds: bool
    dropped_factor: str  #: V1_dot + dq^2 over the narrative's term
    narrative_equation_holds: bool  #: the report's last V1_dot line equals V1_dot for every tau
    intended_tau: str  #: tau solved from the report's own condition
    intended_V1_dot: str
    intended_V1_dot_holds: bool
    printed_minus_intended: str
    printed_minus_intended_holds: bool
    positive_state_V1_dot: str  #: V1_dot at (q_r - 1, 0, 2)
    positive_state_holds: bool


def derive() -> Derivation:
    """Build V1_dot on symbols from the plant's and controller's formulas and check the closed forms.

    Every ``*_holds`` is ``sympy.simplify(expression - closed form) == 0`` with ``xi = z + k0``.
    """
    import sympy as sp

    from ..systems import scalar_arm as sa
    from ..verify._sym import symbolic

    bs = sa
    q, dq, xi, z, tau = sp.symbols("q dq xi z tau", real=True)
    p1, p3, k = sp.symbols("p1 p3 k", positive=True)
    qr = sp.Symbol("q_r", real=True)
    M, E = sp.Symbol("m", positive=True), sp.Symbol("e", real=True)
    pp = sa.ScalarArm.__values_type__(p1=p1, p3=p3)
    pc = {law: BacksteppingScalarArm.__values_type__(law=sp.Integer(0 if law is BacksteppingLaw.REPORT else 1), k=k,
                                                     q_ref=qr) for law in LAWS}
    V = symbolic(BacksteppingScalarArm.formula("storage"))(pp, pc[BacksteppingLaw.REPORT], (q, dq, xi))
    acc = symbolic(sa.acceleration)(pp, q, dq, xi)
    m = symbolic(sa.mass)(pp, q)
    c = symbolic(sa.coriolis)(pp, q, dq)
    k0 = symbolic(bs.virtual_control)(pp, pc[BacksteppingLaw.REPORT], q, dq)
    k0_dot = symbolic(bs.virtual_control_rate)(pp, pc[BacksteppingLaw.REPORT], q, dq, xi)
    K0D = sp.Symbol("k0_dot", real=True)

    def v_dot(t):
        return sp.diff(V, q) * dq + sp.diff(V, dq) * acc + sp.diff(V, xi) * t

    def same(expr, closed) -> bool:
        return bool(sp.simplify((expr - closed).subs(xi, z + k0)) == 0)

    tau_r = symbolic(bs.backstepping_control)(pp, pc[BacksteppingLaw.REPORT], q, dq, xi)
    tau_l = symbolic(bs.backstepping_control)(pp, pc[BacksteppingLaw.LYAPUNOV], q, dq, xi)
    report_closed = -dq**2 - z**2 / M**2 + (M - 1) * z * (2 * dq + E) / M**2
    lyap_closed = -dq**2 - k * z**2
    general_closed = -dq**2 + (z / M) * (dq + M * tau - M * K0D)
    intended_tau = K0D - dq / M - z / M**2
    intended_closed = -dq**2 - z**2 / M**2
    diff_closed = (M - 1) * (2 * dq + E) / M**2
    subs = {M: m, E: q - qr, K0D: k0_dot}
    narrative = (xi - c * dq) / m + q - qr + dq
    at = {q: qr - 1, dq: 0, xi: 2}
    pos_closed = (M - 2) / M**2
    m_at = m.subs(q, qr - 1)
    return Derivation(
        V1_dot_report_law=str(report_closed),
        V1_dot_report_law_holds=same(v_dot(tau_r), report_closed.xreplace(subs)),
        V1_dot_lyapunov_law=str(lyap_closed),
        V1_dot_lyapunov_law_holds=same(v_dot(tau_l), lyap_closed),
        V1_dot_general=str(general_closed),
        V1_dot_general_holds=same(v_dot(tau), general_closed.xreplace(subs)),
        narrative_term=str(z / M),
        narrative_term_holds=same(narrative, (z / M).xreplace(subs)),
        dropped_factor=str(sp.expand(sp.simplify((general_closed + dq**2) / (z / M)))),
        narrative_equation_holds=same(v_dot(tau), -dq**2 + narrative),
        intended_tau=str(intended_tau),
        intended_V1_dot=str(intended_closed),
        intended_V1_dot_holds=same(v_dot(intended_tau.xreplace(subs)), intended_closed.xreplace(subs)),
        printed_minus_intended=str(diff_closed),
        printed_minus_intended_holds=same(tau_r - intended_tau.xreplace(subs), diff_closed.xreplace(subs)),
        positive_state_V1_dot=f"{pos_closed} with m = m(q_r - 1)",
        positive_state_holds=bool(sp.simplify(v_dot(tau_r).subs(at) - pos_closed.subs(M, m_at)) == 0),
    )


def tau_unit() -> tuple[str, bool, bool]:
    """Unit of ``tau = d xi / dt`` from ``xi = m(q) q''`` with m in kg m^2 and q'' in rad/s^2.

    Returns
    -------
    (str, bool, bool)
        tau's unit in SI base units, whether it equals N m/s, and whether xi's equals N m.
    """
    from sympy.physics import units as u

    base = [u.kilogram, u.meter, u.second]
    xi = u.kilogram * u.meter**2 / u.second**2  # rad is dimensionless
    tau = u.convert_to(xi / u.second, base)
    nms = u.convert_to(u.newton * u.meter / u.second, base)
    nm = u.convert_to(u.newton * u.meter, base)
    return str(tau), bool(tau == nms), bool(u.convert_to(xi, base) == nm)


# ---------------------------------------------------------------------------------------------
# Along runs
# ---------------------------------------------------------------------------------------------
def largest_rise(t: NDArray[np.float64], V: NDArray[np.float64]) -> tuple[float, float]:
    """The largest rise of ``V`` above its running minimum, and when it peaks.

    ``max_j (V_j - min_{i <= j} V_i)`` over the finite samples; ``(0, t[0])`` for a
    non-increasing ``V``.

    Returns
    -------
    (size, time)
        In V's unit and [s].
    """
    ok = np.isfinite(V)
    t, V = t[ok], V[ok]
    rise = V - np.minimum.accumulate(V)
    j = int(np.argmax(rise))
    return float(rise[j]), float(t[j])


def intended_tau(plant: ScalarArm, controller: BacksteppingScalarArm, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """The law the report's own last condition gives: ``tau = k0_dot - dq/m - z/m^2`` [N m/s].

    ``x (..., 3) -> (...)``; ``k0``, ``k0_dot`` and ``m`` are the plant's and controller's formulas.
    """
    return _intended_law(plant, controller)(x)


def _intended_law(plant: ScalarArm, controller: BacksteppingScalarArm):
    """:func:`intended_tau` with the formulas bound once (a right-hand side called thousands of times)."""
    from .._formula import pure
    from ..systems import scalar_arm as sa

    bs = sa
    pp, pc = plant.values(), controller.values()
    mass, k0, k0_dot = pure(sa.mass), pure(bs.virtual_control), pure(bs.virtual_control_rate)

    def tau(x: NDArray[np.float64]) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=np.float64)
        q, dq, xi = x[..., 0], x[..., 1], x[..., 2]
        m = mass(pp, q)
        z = xi - k0(pp, pc, q, dq)
        return k0_dot(pp, pc, q, dq, xi) - dq / m - z / m**2

    return tau


def simulate_intended(s: Settings, t_final: float, t_eval: NDArray[np.float64]) -> Trajectory:
    """The report's intended law from ``(q0, 0, 0)`` by SciPy's DOP853 (it has no compiled kernel).

    Returns
    -------
    Trajectory
        One run on ``t_eval``; ``u`` = the intended tau [N m/s], ``V`` = V1; the controller
        field is the printed-law controller (same ``q_ref``, so the metrics apply).

    Raises
    ------
    ParameterError
        If the integration fails.
    """
    from scipy.integrate import solve_ivp

    plant, ctrl = s.plant(), s.controller(BacksteppingLaw.REPORT)
    law = _intended_law(plant, ctrl)
    from .._formula import pure
    from ..systems import scalar_arm as sa

    acc, pp = pure(sa.acceleration), plant.values()

    def f(t, x):
        return np.array([x[1], acc(pp, x[0], x[1], x[2]), law(x)])

    sol = solve_ivp(f, (0.0, t_final), [s.q0, 0.0, 0.0], method="DOP853", rtol=s.rtol, atol=s.atol, t_eval=t_eval)
    if not sol.success:
        raise ParameterError(f"the intended law's integration failed: {sol.message}")
    x = sol.y.T[None]
    return Trajectory(
        t=np.asarray(sol.t), x=x, u=law(x)[..., None], V=np.asarray(ctrl.V(plant, x)),
        status=np.zeros(1, dtype=np.int64), t_end=np.array([t_final]), n_steps=np.array([sol.nfev // 12]),  # DOP853: 12 evaluations a step
        n_rejected=np.zeros(1, dtype=np.int64), plant=plant, controller=ctrl,
        solver=_ScipySolver(rtol=s.rtol, atol=s.atol),
    )


@dataclass(frozen=True, kw_only=True)
class _ScipySolver:
    """Caption record of a SciPy DOP853 run."""

    rtol: float
    atol: float

    def describe(self) -> str:
        """One line for figure captions."""
        return f"SciPy solve_ivp DOP853, rtol = {self.rtol:g}, atol = {self.atol:g}"


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _grid(t_final: float, dt: float) -> NDArray[np.float64]:
    n = max(2, math.ceil(t_final / dt - 1e-9))
    return np.linspace(0.0, t_final, n + 1)


def compute(settings: Settings | None = None, progress: Progress = no_progress) -> FindingResult:
    """Recompute finding 4 (see the module docstring and ``docs/findings.md``).

    Parameters
    ----------
    settings : Settings, optional
        Default :class:`Settings` (the full report run).
    progress : callable(str)
        Called before each long step.

    Returns
    -------
    FindingResult
        Section ``"scalar_arm"``.
    """
    from ..verify import Search, verify

    s = Settings() if settings is None else settings
    if not isinstance(s, Settings):
        raise ParameterError(f"settings must be a findings_scalar_arm.Settings; got {type(s).__name__}")
    plant = s.plant()
    ctrl = {law: s.controller(law) for law in LAWS}

    # lasalle.verify (SymPy, holds the GIL) runs in a second thread beside the compiled and
    # NumPy runs below, which release it for most of their time
    search = Search(samples=s.search_samples, starts=s.search_starts)
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = pool.submit(lambda: {law: verify(plant, ctrl[law], search=search, region=None) for law in LAWS})
        return _compute(s, plant, ctrl, pending, progress)


def _symbolic_values(s: Settings, plant: ScalarArm, ctrl: dict, progress: Progress) -> dict[str, Any]:
    """The SymPy identities, the state with V1_dot > 0 and the units (keys of docs/findings.md)."""
    v: dict[str, Any] = {}
    progress("scalar arm: V1_dot with SymPy")
    d = derive()
    v["V1_dot_report_law"] = d.V1_dot_report_law
    v["V1_dot_report_law_verified"] = d.V1_dot_report_law_holds
    v["V1_dot_lyapunov_law"] = d.V1_dot_lyapunov_law
    v["V1_dot_lyapunov_law_verified"] = d.V1_dot_lyapunov_law_holds
    v["V1_dot_any_tau"] = d.V1_dot_general
    v["V1_dot_any_tau_verified"] = d.V1_dot_general_holds
    v["report_narrative_second_term"] = d.narrative_term
    v["report_narrative_second_term_verified"] = d.narrative_term_holds
    v["report_narrative_dropped_factor"] = d.dropped_factor
    v["report_narrative_V1_dot_correct"] = d.narrative_equation_holds
    v["report_intended_tau"] = d.intended_tau
    v["report_intended_V1_dot"] = d.intended_V1_dot
    v["report_intended_V1_dot_verified"] = d.intended_V1_dot_holds
    v["printed_minus_intended_tau"] = d.printed_minus_intended
    v["printed_minus_intended_tau_verified"] = d.printed_minus_intended_holds
    m_range = [plant.p1 - 2 * abs(plant.p3), plant.p1 + 2 * abs(plant.p3)]
    v["m_range"] = m_range
    v["printed_law_equals_intended_somewhere"] = bool(m_range[0] <= 1.0 <= m_range[1])

    x_pos = np.array([[s.q_ref - 1.0, 0.0, 2.0]])
    vd_pos = float(ctrl[BacksteppingLaw.REPORT].V_dot(plant, x_pos)[0])
    m_pos = float(plant.mass(s.q_ref - 1.0))
    v["positive_state"] = [float(x) for x in x_pos[0]]
    v["positive_state_V1_dot"] = vd_pos
    v["positive_state_V1_dot_closed_form"] = d.positive_state_V1_dot
    v["positive_state_V1_dot_closed_form_value"] = (m_pos - 2.0) / m_pos**2
    v["positive_state_closed_form_verified"] = d.positive_state_holds
    # V1_dot of the Lyapunov law vanishes at rest with z = 0 away from q_r: semidefinite only
    ly = ctrl[BacksteppingLaw.LYAPUNOV]
    q_off = s.q_ref + 1.0
    x_off = np.array([[q_off, 0.0, float(ly.k0(plant, np.array([[q_off, 0.0, 0.0]]))[0])]])
    v["lyapunov_law_offset_rest_state"] = [float(x) for x in x_off[0]]
    v["lyapunov_law_V1_dot_at_offset_rest"] = float(ly.V_dot(plant, x_off)[0])
    unit, is_nms, xi_nm = tau_unit()
    v["tau_unit_si"] = unit
    v["tau_unit"] = "N m/s" if is_nms else unit
    v["xi_unit"] = "N m" if xi_nm else "kg m^2/s^2"
    return v


def _compute(s: Settings, plant: ScalarArm, ctrl: dict, pending: Future, progress: Progress) -> FindingResult:
    """The body of :func:`compute`; ``pending`` delivers the two certificates."""
    v: dict[str, Any] = {}

    progress("scalar arm: accurate runs of both laws")
    x0 = np.array([[s.q0, 0.0, 0.0]])
    grid = _grid(s.t_final, s.output_dt)
    acc = {law: simulate(plant, ctrl[law], x0, s.t_final, solver=s.accurate(), t_eval=grid, monitor=True)
           for law in LAWS}
    long_grid = _grid(s.long_t_final, 10 * s.output_dt)
    long = simulate(plant, ctrl[BacksteppingLaw.REPORT], x0, s.long_t_final, solver=s.accurate(), t_eval=long_grid)
    ts = {law: float(settling_time(acc[law])[0]) for law in LAWS}
    v["final_q"] = {law.value: float(acc[law].x[0, -1, 0]) for law in LAWS}
    v["settling_time"] = {law.value: _finite(ts[law]) for law in LAWS}
    v["settling_time_reason"] = {
        law.value: (
            "settled" if np.isfinite(ts[law]) else
            f"|q - q_r| at t_final = {s.t_final:g} s is {abs(v['final_q'][law.value] - s.q_ref):.3g} rad, "
            f"{100 * abs(v['final_q'][law.value] - s.q_ref) / abs(s.q0 - s.q_ref):.0f} % of the initial error"
        ) for law in LAWS
    }
    ts_long = float(settling_time(long)[0])
    v["settling_time_report_law_long"] = _finite(ts_long)
    v["long_t_final"] = s.long_t_final
    v["tau_range"] = {law.value: [float(acc[law].u[0, :, 0].min()), float(acc[law].u[0, :, 0].max())] for law in LAWS}
    v["xi_range"] = {law.value: [float(acc[law].x[0, :, 2].min()), float(acc[law].x[0, :, 2].max())] for law in LAWS}
    v["tau_final"] = {law.value: float(acc[law].u[0, -1, 0]) for law in LAWS}
    shape = {law: _tau_shape(acc[law]) for law in LAWS}
    v["tau_negative_then_positive_then_zero"] = {law.value: shape[law] for law in LAWS}

    progress("scalar arm: the report's intended law (SciPy DOP853)")
    intended = simulate_intended(s, s.long_t_final, long_grid)
    ts_int = float(settling_time(intended)[0])
    v["intended_law_settling_time"] = _finite(ts_int)
    v["intended_law_tau_range"] = [float(intended.u[0, :, 0].min()), float(intended.u[0, :, 0].max())]
    v["intended_law_xi_range"] = [float(intended.x[0, :, 2].min()), float(intended.x[0, :, 2].max())]
    v["intended_law_overshoot"] = float(overshoot(intended)[0])
    v["intended_law_dt_implied_by_report_iterations"] = _finite(ts_int / s.report_iterations)
    v["tau_negative_then_positive_then_zero"]["intended"] = _tau_shape(intended)

    progress("scalar arm: the report's loop and several initial angles")
    if s.report_dt is None:
        tl = TwoLinkSettings.reduced() if s.reduced_step_inference else TwoLinkSettings()
        h = float(infer_report_dt(tl)["report_euler_dt"])
        v["report_dt_source"] = (
            f"findings_two_link.infer_report_dt(Settings{'.reduced' if s.reduced_step_inference else ''}())"
        )
    else:
        h = float(s.report_dt)
        v["report_dt_source"] = "Settings.report_dt"
    v["report_dt"] = h
    loop = {law: report_loop(plant, ctrl[law], x0, s.t_final, h, n_positions=1) for law in LAWS}
    expl = {law: simulate(plant, ctrl[law], x0, s.t_final, solver=Euler(dt=h)) for law in LAWS}
    v["settling_steps_at_report_dt"] = {
        law.value: _finite(ts[law] / h) for law in LAWS
    }
    v["settling_steps_report_loop"] = {law.value: _finite(float(settling_time(loop[law])[0]) / h) for law in LAWS}
    v["settling_steps_explicit_euler"] = {law.value: _finite(float(settling_time(expl[law])[0]) / h) for law in LAWS}
    v["settling_steps_report_law_long"] = _finite(ts_long / h)
    v["dt_implied_by_report_iterations"] = {law.value: _finite(ts[law] / s.report_iterations) for law in LAWS}
    x0s = np.array([[q, 0.0, 0.0] for q in (s.q0, *s.extra_q0)])
    many = {law: simulate(plant, ctrl[law], x0s, s.t_final, solver=s.accurate(), t_eval=grid) for law in LAWS}
    st_many = {law: settling_time(many[law]) for law in LAWS}
    v["initial_angles"] = [float(x) for x in x0s[:, 0]]
    v["settling_time_initial_angles"] = {law.value: [_finite(x) for x in st_many[law]] for law in LAWS}

    v = {**_symbolic_values(s, plant, ctrl, progress), **v}  # the symbolic keys first in findings.json

    progress("scalar arm: verify both laws")
    certs = pending.result()
    v["report_law_verdict"] = certs[BacksteppingLaw.REPORT].verdict.value
    v["lyapunov_law_verdict"] = certs[BacksteppingLaw.LYAPUNOV].verdict.value
    v["stability"] = {law.value: {"conclusion": certs[law].conclusion, "argument": certs[law].argument,
                                  "V_positive": certs[law].V_positive, "invariance": certs[law].invariance}
                      for law in LAWS}
    cx = certs[BacksteppingLaw.REPORT].counterexample
    v["report_law_counterexample"] = None if cx is None else {"x": list(cx.x), "V1_dot": cx.V_dot}
    progress("scalar arm: V1 along runs")
    rep = acc[BacksteppingLaw.REPORT]
    rise, t_rise = largest_rise(rep.t, rep.V[0])
    v["V1_rises_from_q0"] = bool(rise > 0.0 or rep.monitor.V_rises[0] > 0)
    v["V1_largest_rise_from_q0"] = rise
    v["V1_largest_rise_time_from_q0"] = t_rise
    v["V1_monitor_rises_from_q0"] = int(rep.monitor.V_rises[0])
    x_pos = np.array([v["positive_state"]])
    starts = [("counterexample", None if cx is None else np.array([cx.x])), ("positive_state", x_pos)]
    runs_rise = {}
    for name, xs in starts:
        if xs is None:
            continue
        tr = simulate(plant, ctrl[BacksteppingLaw.REPORT], xs, s.t_final, solver=s.accurate(), t_eval=grid,
                      monitor=True)
        r, tr_t = largest_rise(tr.t, tr.V[0])
        runs_rise[name] = tr
        v[f"V1_rises_from_{name}"] = bool(r > 0.0)
        v[f"V1_largest_rise_from_{name}"] = r
        v[f"V1_largest_rise_time_from_{name}"] = tr_t
        v[f"V1_monitor_rises_from_{name}"] = int(tr.monitor.V_rises[0])

    progress("scalar arm: V1_dot sign map")
    # on the slice xi = k0(q, dq) (z = 0) the printed law's V1_dot is -dq^2: no rise there,
    # which is why the map is drawn on dq = 0 instead
    qs = np.linspace(s.q_ref - 2.0, s.q_ref + 2.0, s.map_points)
    dqs = np.linspace(-2.0, 2.0, s.map_points)
    Qg, DQ = np.meshgrid(qs, dqs)
    rep_ctrl = ctrl[BacksteppingLaw.REPORT]
    K0 = np.asarray(rep_ctrl.k0(plant, np.stack([Qg, DQ, np.zeros_like(Qg)], axis=-1)))
    vd_z0 = np.asarray(rep_ctrl.V_dot(plant, np.stack([Qg, DQ, K0], axis=-1)))
    v["V1_dot_max_on_z0_slice"] = float(np.max(vd_z0))
    v["V1_dot_z0_slice_max_deviation_from_minus_dq2"] = float(np.max(np.abs(vd_z0 + DQ**2)))
    claims = _claims(s, v, h)
    evidence = (
        _fig_q(s, acc, many, intended),
        _fig_tau(s, acc, intended),
        _fig_V1(s, rep, runs_rise),
        _fig_sign_map(s, plant, ctrl[BacksteppingLaw.REPORT], cx, v["V1_dot_max_on_z0_slice"]),
    )
    return FindingResult(section=SECTION, values=v, claims=claims, evidence=evidence)


def _tau_shape(tr: Trajectory) -> bool:
    """tau(0) < 0, later > 0 after its minimum, and |tau(t_final)| < 1 % of max |tau|."""
    u = tr.u[0, :, 0]
    i_min = int(np.argmin(u))
    return bool(u[0] < 0 and np.any(u[i_min:] > 0) and abs(u[-1]) < 0.01 * np.max(np.abs(u)))


def _fmt(x: float | None, spec: str = ".3g") -> str:
    return "none within the horizon" if x is None else format(x, spec)


def _claims(s: Settings, v: dict[str, Any], h: float) -> tuple[Claim, ...]:
    R, Ly = BacksteppingLaw.REPORT.value, BacksteppingLaw.LYAPUNOV.value
    tol = f"Dopri5 rtol {s.rtol:g}, atol {s.atol:g}"
    cx = v["report_law_counterexample"]
    c = []
    c.append(Claim(
        section=SECTION,
        report="\"The control obtained ensures that the time derivative of the CLF V1 is negative definite\"",
        measured=(
            f"lasalle.verify: printed law {v['report_law_verdict']}, Lyapunov-derived law (k = {s.k:g}) "
            f"{v['lyapunov_law_verdict']}. SymPy, in z = xi - k0: printed law V1_dot = {v['V1_dot_report_law']} "
            f"(identity {'verified' if v['V1_dot_report_law_verified'] else 'NOT verified'}); at (q_r - 1, 0, 2) "
            f"V1_dot = {v['positive_state_V1_dot_closed_form']} = {v['positive_state_V1_dot']:.4g} "
            f"{'>' if v['positive_state_V1_dot'] > 0 else '<='} 0"
            + (f"; search: V1_dot = {cx['V1_dot']:.4g} at {cx['x']}" if cx else "")
        ),
        holds=v["report_law_verdict"] == "proven",
        evidence=("scalar_arm_V1_dot_sign_map", "scalar_arm_V1"),
    ))
    st = v["stability"]
    c.append(Claim(
        section=SECTION,
        report="\"... and hence ensures Lyapunov stability\" (II.B, the printed law)",
        measured=(
            f"lasalle.verify's conclusion for the printed law: {st[R]['conclusion']} ({st[R]['argument']}). For the "
            f"Lyapunov-derived law (k = {s.k:g}): {st[Ly]['conclusion']} ({st[Ly]['argument']})"
        ),
        holds=st[R]["conclusion"] != "not shown",
        evidence=("scalar_arm_V1_dot_sign_map",),
    ))
    c.append(Claim(
        section=SECTION,
        report="last lines of II.B: \"V1_dot = -dq^2 + ((xi - c dq)/m + q - q_r + dq)\", then "
        "\"dq + m tau - m k0_dot = -((xi - c dq)/m + q - q_r + dq)\"",
        measured=(
            f"SymPy: for any tau, V1_dot = {v['V1_dot_any_tau']}; the report's second term is {v['report_narrative_second_term']} "
            f"and drops the factor ({v['report_narrative_dropped_factor']}). Its own condition gives tau = "
            f"{v['report_intended_tau']} and V1_dot = {v['report_intended_V1_dot']} <= 0; the printed tau differs "
            f"from it by {v['printed_minus_intended_tau']}, which vanishes at every dq and e only where m(q) = 1, "
            f"{'reached' if v['printed_law_equals_intended_somewhere'] else 'never reached'}: m(q) spans "
            f"[{v['m_range'][0]:.4g}, {v['m_range'][1]:.4g}] kg m^2"
        ),
        holds=bool(v["report_narrative_V1_dot_correct"]),
        evidence=("scalar_arm_V1_dot_sign_map",),
    ))
    steps = v["settling_steps_at_report_dt"]
    c.append(Claim(
        section=SECTION,
        report=f"\"q converges to the reference q_r in around {s.report_iterations} iterations\" (q0 = {s.q0:g} rad)",
        measured=(
            f"printed law: q({s.t_final:g} s) = {v['final_q'][R]:.3g} rad, not settled to 2 % ("
            f"{v['settling_time_reason'][R]}); it settles after {_fmt(v['settling_time_report_law_long'])} s "
            f"= {_fmt(v['settling_steps_report_law_long'], '.0f')} steps of dt = {h:.4g} s. Lyapunov law (k = {s.k:g}): "
            f"{_fmt(v['settling_time'][Ly])} s = {_fmt(steps[Ly], '.0f')} steps of {h:.4g} s (report loop "
            f"{_fmt(v['settling_steps_report_loop'][Ly], '.0f')}). The report's intended law: "
            f"{_fmt(v['intended_law_settling_time'])} s, {s.report_iterations} iterations if dt = "
            f"{_fmt(v['intended_law_dt_implied_by_report_iterations'])} s. {tol}"
        ),
        holds=steps[R] is not None and abs(steps[R] - s.report_iterations) <= 0.5 * s.report_iterations,
        evidence=("scalar_arm_q_laws",),
    ))
    lo, hi = v["tau_range"][R]
    inside = lo > -0.2 and hi < 0.1
    c.append(Claim(
        section=SECTION,
        report="\"The control torque stays within a fairly reasonable margin of (-0.2 N-m, 0.1 N-m)\"",
        measured=(
            f"tau = d(xi)/dt is a torque rate, unit {v['tau_unit']} ({v['tau_unit_si']}); over {s.t_final:g} s "
            f"({tol}) the printed law's tau spans [{lo:.3g}, {hi:.3g}] {v['tau_unit']} and its torque xi "
            f"[{v['xi_range'][R][0]:.3g}, {v['xi_range'][R][1]:.3g}] N m; the Lyapunov law's tau spans "
            f"[{v['tau_range'][Ly][0]:.3g}, {v['tau_range'][Ly][1]:.3g}] {v['tau_unit']}, xi "
            f"[{v['xi_range'][Ly][0]:.3g}, {v['xi_range'][Ly][1]:.3g}] N m; the report's intended law's tau spans "
            f"[{v['intended_law_tau_range'][0]:.3g}, {v['intended_law_tau_range'][1]:.3g}] {v['tau_unit']} (SciPy "
            f"DOP853 over {s.long_t_final:g} s). The printed law's tau is "
            f"{'inside' if inside else 'outside'} the stated interval"
            + ("" if v["tau_unit"] == "N m" else ", but it is not in N m")
        ),
        holds=inside if v["tau_unit"] == "N m" else None,
        evidence=("scalar_arm_tau_xi",),
    ))
    c.append(Claim(
        section=SECTION,
        report="\"tau starts off with a negative value ... increases to a positive value before stabilizing at 0 N-m\"",
        measured=(
            f"negative first, then positive, then below 1 % of its peak at {s.t_final:g} s: printed law "
            f"{'yes' if v['tau_negative_then_positive_then_zero'][R] else 'no'} (tau({s.t_final:g} s) = "
            f"{v['tau_final'][R]:.2g} {v['tau_unit']}), Lyapunov law "
            f"{'yes' if v['tau_negative_then_positive_then_zero'][Ly] else 'no'}"
        ),
        holds=bool(v["tau_negative_then_positive_then_zero"][R]),
        evidence=("scalar_arm_tau_xi",),
    ))
    st = v["settling_time_initial_angles"]
    c.append(Claim(
        section=SECTION,
        report="\"different initial conditions converge to the desired state in an acceptable number of iterations\"",
        measured=(
            f"q0 = {v['initial_angles']} rad: 2 % settling times [s] within {s.t_final:g} s, printed law "
            + ", ".join(_fmt(x) for x in st[R]) + "; Lyapunov law " + ", ".join(_fmt(x) for x in st[Ly])
            + f" ({tol})"
        ),
        holds=all(x is not None for x in st[R]),
        evidence=("scalar_arm_q_laws",),
    ))
    return tuple(c)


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


def _on(t: NDArray[np.float64], tr: Trajectory, values: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.interp(t, tr.t, values)


def _fig_q(s: Settings, acc, many, intended: Trajectory) -> Evidence:
    fig, (ax, bx) = _figure(2)
    t = acc[LAWS[0]].t
    series = {"t_s": t}
    q_int = _on(t, intended, intended.x[0, :, 0])
    ax.plot(t, q_int, color="tab:purple", ls="--", label="the report's intended law (SciPy DOP853)")
    series["q_intended_rad"] = q_int
    for law, color in zip(LAWS, ("tab:red", "tab:blue")):
        ax.plot(t, acc[law].x[0, :, 0], color=color, label=LAW_NAME[law])
        series[f"q_{law.value}_rad"] = acc[law].x[0, :, 0]
        for b in range(many[law].n_runs):
            bx.plot(t, many[law].x[b, :, 0], color=color, lw=0.8, ls="-" if law is LAWS[0] else "--",
                    label=LAW_NAME[law] if b == 0 else None)
            series[f"q_{law.value}_run{b}_rad"] = many[law].x[b, :, 0]
    for a in (ax, bx):
        a.axhline(s.q_ref, color="0.4", ls=":", label=f"q_r = {s.q_ref:g} rad")
        a.set_xlabel("time t [s]")
        a.set_ylabel("angle q [rad]")
        a.legend(fontsize=7)
    ax.set_title(f"Scalar arm: q(t) from q0 = {s.q0:g} rad, printed law vs Lyapunov-derived law (k = {s.k:g})")
    bx.set_title(f"several initial angles q0 = {[float(x) for x in many[LAWS[0]].x[:, 0, 0]]} rad")
    caption = (
        f"Scalar arm (p1 = {s.p1:g}, p3 = {s.p3:g} kg m^2), q_r = {s.q_ref:g} rad, at rest with xi = 0; "
        f"Dopri5 rtol {s.rtol:g}, atol {s.atol:g}, output every {acc[LAWS[0]].t[1]:.3g} s; the intended law "
        f"tau = k0_dot - dq/m - z/m^2 by SciPy DOP853 at the same tolerances, interpolated. Angles in rad."
    )
    return _evidence(name="scalar_arm_q_laws", title="q(t) under both laws", figure=fig, series=series, caption=caption)


def _fig_tau(s: Settings, acc, intended: Trajectory) -> Evidence:
    fig, (ax, bx) = _figure(2)
    t = acc[LAWS[0]].t
    series = {"t_s": t}
    tau_int = _on(t, intended, intended.u[0, :, 0])
    xi_int = _on(t, intended, intended.x[0, :, 2])
    ax.plot(t, tau_int, color="tab:purple", ls="--", label="tau, the report's intended law")
    bx.plot(t, xi_int, color="tab:purple", ls="--", label="xi, the report's intended law")
    series["tau_intended_Nm_per_s"] = tau_int
    series["xi_intended_Nm"] = xi_int
    for law, color in zip(LAWS, ("tab:red", "tab:blue")):
        ax.plot(t, acc[law].u[0, :, 0], color=color, label=f"tau, {LAW_NAME[law]}")
        bx.plot(t, acc[law].x[0, :, 2], color=color, label=f"xi, {LAW_NAME[law]}")
        series[f"tau_{law.value}_Nm_per_s"] = acc[law].u[0, :, 0]
        series[f"xi_{law.value}_Nm"] = acc[law].x[0, :, 2]
    ax.axhspan(-0.2, 0.1, color="0.9", zorder=0, label="the report's (-0.2, 0.1) 'N m'")
    ax.set_ylabel("tau = d xi/dt [N m/s]")
    bx.set_ylabel("actuator torque xi [N m]")
    for a in (ax, bx):
        a.set_xlabel("time t [s]")
        a.legend(fontsize=7)
    ax.set_title("Scalar arm: the control tau is a torque rate; the torque is xi")
    ax.set_xlim(0.0, min(t[-1], 20.0))
    bx.set_xlim(0.0, min(t[-1], 20.0))
    caption = (
        f"tau [N m/s] and xi [N m] from q0 = {s.q0:g} rad, q_r = {s.q_ref:g} rad; Dopri5 rtol {s.rtol:g}, "
        f"atol {s.atol:g} (intended law: SciPy DOP853, same tolerances). Grey band: the interval the report "
        "states for tau, in its unit N m."
    )
    return _evidence(name="scalar_arm_tau_xi", title="tau(t) and xi(t)", figure=fig, series=series, caption=caption)


def _fig_V1(s: Settings, rep: Trajectory, runs_rise: dict[str, Trajectory]) -> Evidence:
    fig, (ax,) = _figure(1, height=3.8)
    t = rep.t
    series = {"t_s": t, "V1_from_q0": rep.V[0]}
    ax.semilogy(t, rep.V[0], color="tab:red", label=f"from (q0, 0, 0) = ({s.q0:g}, 0, 0)")
    for (name, tr), color in zip(runs_rise.items(), ("tab:purple", "tab:orange")):
        x0 = tr.x[0, 0]
        r, tt = largest_rise(tr.t, tr.V[0])
        ax.semilogy(tr.t, tr.V[0], color=color, label=f"from {name} ({x0[0]:.3g}, {x0[1]:.3g}, {x0[2]:.3g}): "
                    f"largest rise {r:.3g} at {tt:.3g} s")
        series[f"V1_from_{name}"] = tr.V[0]
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("V1 [mixed units]")
    ax.set_title("Scalar arm, printed law: V1 along runs (a rise means V1_dot > 0)")
    ax.legend(fontsize=7)
    caption = (
        f"V1 = e^2/2 + dq^2/2 + (xi - k0)^2/2 along the printed law's runs, Dopri5 rtol {s.rtol:g}, atol {s.atol:g}; "
        "its terms mix rad^2, rad^2/s^2 and (N m)^2, so V1 has no single unit."
    )
    return _evidence(name="scalar_arm_V1", title="V1 along the printed law", figure=fig, series=series, caption=caption)


def _fig_sign_map(s: Settings, plant: ScalarArm, ctrl: BacksteppingScalarArm, cx, max_z0: float) -> Evidence:
    n = s.map_points
    qs = np.linspace(s.q_ref - 2.0, s.q_ref + 2.0, n)
    xis = np.linspace(-8.0, 8.0, n)
    Q, XI = np.meshgrid(qs, xis)
    X = np.stack([Q, np.zeros_like(Q), XI], axis=-1)
    Vd = np.asarray(ctrl.V_dot(plant, X), dtype=np.float64)
    k0 = np.asarray(ctrl.k0(plant, X), dtype=np.float64)
    fig, (ax,) = _figure(1, width=7.0, height=5.5)
    from matplotlib.colors import TwoSlopeNorm

    lo, hi = float(np.min(Vd)), float(np.max(Vd))
    norm = TwoSlopeNorm(vcenter=0.0, vmin=min(lo, -1e-12), vmax=max(hi, 1e-12))  # each sign its own scale
    mesh = ax.pcolormesh(Q, XI, Vd, cmap="RdBu_r", norm=norm, shading="auto")
    fig.colorbar(mesh, ax=ax, label="V1_dot [mixed units per s]")
    ax.contour(Q, XI, Vd, levels=[0.0], colors="k", linewidths=0.8)
    ax.plot(qs, k0[0], color="tab:green", lw=1.0, label="xi = k0(q, 0) (z = 0)")
    ax.plot([s.q_ref - 1.0], [2.0], "k*", ms=10, label="(q_r - 1, 0, 2)")
    ax.set_xlabel("angle q [rad]")
    ax.set_ylabel("actuator torque xi [N m]")
    ax.set_title(f"Printed law: V1_dot at dq = 0 (red > 0, max {hi:.3g}; black: = 0)")
    ax.legend(fontsize=7, loc="upper right")
    caption = (
        f"V1_dot = dV1/dt along the closed loop under the printed law, from the controller's analytic rate, on a "
        f"{n} x {n} grid of (q [rad], xi [N m]) at dq = 0 rad/s, q_r = {s.q_ref:g} rad, p1 = {s.p1:g}, p3 = {s.p3:g} kg m^2. "
        f"On the slice xi = k0(q, dq) (z = 0) its largest value is {max_z0:.3g}, so V1 rises only off z = 0."
    )
    series = {"q_rad": Q.ravel(), "xi_Nm": XI.ravel(), "V1_dot": Vd.ravel()}
    return _evidence(name="scalar_arm_V1_dot_sign_map", title="Where V1 rises", figure=fig, series=series,
                    caption=caption)
