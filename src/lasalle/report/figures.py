"""The figures of the course report, each drawn twice: as the report did it, and accurately.

Every figure the report describes is a :class:`FigureSpec`: a few labelled cases (plant,
controller, initial states), the signals it plots, and the report's own words about it.
:func:`run_figure` simulates each case in two (or three) modes,

* ``report`` - the report's equations under the report's own loop, ``dq_next = dq + ddq dt``
  then ``q_next = q + dq_next dt`` (semi-implicit Euler: the positions advance with the new
  rates, :func:`~lasalle.report.loop.report_loop`), at the step inferred from the
  report's statements (``two_link.report_euler_dt`` of the findings);
* ``accurate`` - the same equations under adaptive Dopri5 at a tight tolerance;
* ``correct`` - only where the mathematics disagrees with the report's equations (the
  scalar arm's torque-rate law, the rigid body's parameter set): the corrected equations,
  Dopri5 at the same tolerance, overlaid dashed on the accurate column;

and :func:`draw_figure` puts the modes side by side (rows = signals, columns = modes).
:func:`figure_metrics` is the table printed under each figure and :func:`figure_series` every
plotted sample for ``data/<name>.csv``.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from .. import metrics
from ..controllers import AttitudeLaw, BacksteppingLaw, BacksteppingScalarArm, PassivityArm, PassivityAttitude
from ..errors import ParameterError
from ..kinematics import MRP
from ..plants import RigidBody, ScalarArm, TwoLinkArm
from ..sim import Dopri5, Status, Trajectory, simulate
from . import cases as C
from .loop import report_loop

_STYLES = ("-", "--", ":", "-.")


class Mode(enum.Enum):
    """How a case is simulated (see the module docstring)."""

    REPORT = "report"
    ACCURATE = "accurate"
    CORRECT = "correct"


@dataclass(frozen=True, kw_only=True)
class Signal:
    """One row of a figure: ``values(traj) -> (B, T, k)`` with ``k`` component names."""

    ylabel: str
    names: tuple[str, ...]
    values: Callable[[Trajectory], NDArray[np.float64]]
    reference: tuple[float, ...] = ()
    column: str = ""  #: CSV column stem with unit, e.g. ``"q_rad"``


@dataclass(frozen=True, kw_only=True)
class Case:
    """One labelled set of runs within a figure: ``x0`` is ``(B, n)``."""

    label: str
    plant: Any
    controller: Any
    x0: tuple[tuple[float, ...], ...]
    correct: tuple[Any, Any] | None = None  #: (plant, controller) of the correct mode, if any


@dataclass(frozen=True, kw_only=True)
class FigureSpec:
    """A figure of the course report.

    Attributes
    ----------
    name : str
        File stem (``two_link_q``).
    section : str
        ``two_link``, ``scalar_arm`` or ``rigid_body``.
    title : str
    report_says : str
        The report's words about this figure.
    signals : tuple of Signal
        The rows.
    cases : tuple of Case
    t_final : float
        Horizon [s].
    correct_note : str
        What the correct mode changes and why (empty when there is no correct mode).
    """

    name: str
    section: str
    title: str
    report_says: str
    signals: tuple[Signal, ...]
    cases: tuple[Case, ...]
    t_final: float
    correct_note: str = ""


@dataclass(frozen=True, kw_only=True)
class FigureRuns:
    """The simulations of one :class:`FigureSpec`: ``runs[mode][case label]``."""

    spec: FigureSpec
    runs: Mapping[Mode, Mapping[str, Trajectory]]
    report_dt: float
    accurate: Dopri5


# ---------------------------------------------------------------------------------------------
# Signals
# ---------------------------------------------------------------------------------------------
def _x(lo: int, hi: int) -> Callable[[Trajectory], NDArray[np.float64]]:
    return lambda tr: tr.x[..., lo:hi]


def _u(lo: int, hi: int) -> Callable[[Trajectory], NDArray[np.float64]]:
    return lambda tr: tr.u[..., lo:hi]


def _norm(f: Callable[[Trajectory], NDArray[np.float64]]) -> Callable[[Trajectory], NDArray[np.float64]]:
    return lambda tr: np.linalg.norm(f(tr), axis=-1, keepdims=True)


def _error(tr: Trajectory) -> NDArray[np.float64]:
    return metrics.error_signal(tr)[..., None]


ARM_Q = Signal(ylabel="q [rad]", names=("$q_1$", "$q_2$"), values=_x(0, 2), column="q_rad")
ARM_E = Signal(ylabel="$|q - q_r|$ [rad]", names=("$|q - q_r|$",), values=_error, column="error_rad")
ARM_UN = Signal(ylabel="$|u|$ [N m]", names=("$|u|$",), values=_norm(_u(0, 2)), column="u_norm_Nm")
ARM_U = Signal(ylabel="u [N m]", names=("$u_1$", "$u_2$"), values=_u(0, 2), column="u_Nm")
SA_Q = Signal(ylabel="q [rad]", names=("q",), values=_x(0, 1), column="q_rad")
SA_TAU = Signal(ylabel="$\\tau = \\dot\\xi$ [N m/s]", names=("$\\tau$",), values=_u(0, 1), column="tau_Nm_per_s")
RB_RN = Signal(ylabel="$|\\rho|$ [-]", names=("$|\\rho|$",), values=_norm(_x(0, 3)), column="rho_norm")
RB_WN = Signal(ylabel="$|\\omega|$ [rad/s]", names=("$|\\omega|$",), values=_norm(_x(3, 6)), column="omega_norm_rad_s")
RB_UN = Signal(ylabel="$|u|$ [N m]", names=("$|u|$",), values=_norm(_u(0, 3)), column="u_norm_Nm")
RB_R = Signal(ylabel="$\\rho$ [-]", names=("$\\rho_1$", "$\\rho_2$", "$\\rho_3$"), values=_x(0, 3), column="rho")
RB_W = Signal(ylabel="$\\omega$ [rad/s]", names=("$\\omega_1$", "$\\omega_2$", "$\\omega_3$"), values=_x(3, 6),
              column="omega_rad_s")
RB_U = Signal(ylabel="u [N m]", names=("$u_1$", "$u_2$", "$u_3$"), values=_u(0, 3), column="u_Nm")


# ---------------------------------------------------------------------------------------------
# The figures of the report
# ---------------------------------------------------------------------------------------------
#: Extra initial states of the "several initial states" figures (the report draws several but
#: does not print them): spread over the joint space / angle range, at rest.
TWO_LINK_STARTS = ((1.0, 2.0), (-1.0, 1.0), (2.0, -1.0), (-2.0, -2.0), (0.0, 2.5))
SCALAR_ARM_STARTS = (-1.0, -0.5, 0.0, 0.6, 1.0, 1.5)


def report_figures(*, t_final: Mapping[str, float] | None = None) -> tuple[FigureSpec, ...]:
    """Every figure the course report describes, in its order (sections I, II, III).

    Parameters
    ----------
    t_final : mapping system -> float, optional
        Horizons [s] by ``"two-link"``, ``"scalar-arm"``, ``"rigid-body"`` (default
        :data:`lasalle.report.cases.T_FINAL`).
    """
    T = dict(C.T_FINAL) if t_final is None else dict(t_final)
    for k in ("two-link", "scalar-arm", "rigid-body"):
        if k not in T or not np.isfinite(T[k]) or T[k] <= 0:
            raise ParameterError(f"t_final must give a positive horizon [s] for {k!r}; got {T.get(k)!r}")
    arm, ctl = TwoLinkArm(), PassivityArm()
    x_arm = ((*C.TWO_LINK_Q0, *C.TWO_LINK_DQ0),)
    base = Case(label="k1 = 1", plant=arm, controller=ctl, x0=x_arm)

    def k1_case(k1: float) -> Case:
        return Case(label=f"k1 = {k1:g}", plant=arm, controller=dataclasses.replace(ctl, k1=k1), x0=x_arm)

    sa, law_r = ScalarArm(), BacksteppingScalarArm(law=BacksteppingLaw.REPORT)
    law_l = BacksteppingScalarArm(law=BacksteppingLaw.LYAPUNOV)
    x_sa = ((C.SCALAR_ARM_Q0, C.SCALAR_ARM_DQ0, C.SCALAR_ARM_XI0),)
    sa_case = Case(label="q0 = 1", plant=sa, controller=law_r, x0=x_sa, correct=(sa, law_l))
    sa_note = ("correct: the torque-rate law derived from V1 (BacksteppingLaw.LYAPUNOV, "
               "V1_dot = -dq^2 - k z^2) in place of the report's printed tau")

    rb, att = RigidBody(), PassivityAttitude()
    mrp = RigidBody(kinematics=MRP())
    x_rb = ((*C.RIGID_BODY_RHO0, *C.RIGID_BODY_OMEGA0),)

    def rb_case(label: str, **gains: float) -> Case:
        c = dataclasses.replace(att, **gains)
        return Case(label=label, plant=rb, controller=c, x0=x_rb,
                    correct=(mrp, dataclasses.replace(c, law=AttitudeLaw.DERIVED)))

    rb_note = ("correct: the modified Rodrigues parameters the report names (MRP kinematics, "
               "rho_dot = 1/4((1 - |rho|^2) I + 2[rho]x + 2 rho rho^T) omega) with the law derived for them")
    two, sca, rig = T["two-link"], T["scalar-arm"], T["rigid-body"]
    return (
        FigureSpec(name="two_link_q_error", section="two_link", title="q converging to q_r from q0 = [1, 2]",
                   report_says="the state q converges to q_r in approximately 20 iterations",
                   signals=(ARM_E,), cases=(base,), t_final=two),
        FigureSpec(name="two_link_u_norm", section="two_link", title="|u|(t)",
                   report_says="the control input rises and stabilizes at approximately 20 N-m",
                   signals=(ARM_UN,), cases=(base,), t_final=two),
        FigureSpec(name="two_link_u", section="two_link", title="u1(t), u2(t)",
                   report_says="u_1 stabilizes at approximately 20 N-m and u_2 stabilizes at approximately 5 N-m",
                   signals=(ARM_U,), cases=(base,), t_final=two),
        FigureSpec(name="two_link_q", section="two_link", title="q1(t), q2(t)",
                   report_says="q_1 starts from 1 and q_2 starts from 2 ... q_1 stabilizes at 0.4 and q_2 stabilizes at 0",
                   signals=(Signal(ylabel=ARM_Q.ylabel, names=ARM_Q.names, values=ARM_Q.values,
                                   reference=(0.4, 0.0), column=ARM_Q.column),), cases=(base,), t_final=two),
        FigureSpec(name="two_link_initial_states", section="two_link", title="several initial states",
                   report_says="different initial states all converge to the constant reference in approximately "
                               "20 iterations",
                   signals=(ARM_E,),
                   cases=(Case(label="q0 grid", plant=arm, controller=ctl,
                               x0=tuple((*q, 0.0, 0.0) for q in TWO_LINK_STARTS)),), t_final=two),
        FigureSpec(name="two_link_k1_2", section="two_link", title="k1 = 2 (the report: chattering)",
                   report_says="the control input components oscillate at a very high frequency about some mean ... "
                               "This is called chattering ... increasing the value of the gain k_1 increases chattering",
                   signals=(ARM_Q, ARM_U), cases=(k1_case(2.0), base), t_final=two),
        FigureSpec(name="two_link_k1_0_5", section="two_link", title="k1 = 0.5 (the report: sluggish, overshoot)",
                   report_says="the response of system becomes sluggish ... there is significant overshoot ... "
                               "decreasing the value of the gain k_1 ... increases the settling time and the overshoot",
                   signals=(ARM_Q, ARM_U), cases=(k1_case(0.5), base), t_final=two),
        FigureSpec(name="scalar_arm_q", section="scalar_arm", title="q(t) from q0 = 1 to q_r = 0.3",
                   report_says="q converges to the reference q_r in around 100 iterations",
                   signals=(SA_Q,), cases=(sa_case,), t_final=sca, correct_note=sa_note),
        FigureSpec(name="scalar_arm_tau", section="scalar_arm", title="tau(t)",
                   report_says="tau starts off with a negative value ... increases to a positive value before "
                               "stabilizing at 0 N-m ... stays within (-0.2 N-m, 0.1 N-m)",
                   signals=(SA_TAU,), cases=(sa_case,), t_final=sca, correct_note=sa_note),
        FigureSpec(name="scalar_arm_initial_states", section="scalar_arm", title="several q0",
                   report_says="the angle q converging to the reference q_r for different values of the initial "
                               "angle q_0",
                   signals=(SA_Q,),
                   cases=(Case(label="q0 grid", plant=sa, controller=law_r,
                               x0=tuple((q, 0.0, 0.0) for q in SCALAR_ARM_STARTS), correct=(sa, law_l)),),
                   t_final=sca, correct_note=sa_note),
        FigureSpec(name="rigid_body_norms", section="rigid_body", title="|rho|, |omega|, |u| (t)",
                   report_says="stabilization of the magnitude of the modified Rodrigues parameter ... of the "
                               "angular velocity vector ... the magnitude of the control input",
                   signals=(RB_RN, RB_WN, RB_UN), cases=(rb_case("k1 = 1, k2 = 12"),), t_final=rig,
                   correct_note=rb_note),
        FigureSpec(name="rigid_body_components", section="rigid_body", title="components of rho, omega, u",
                   report_says="the designed control stabilizes all the components ... The variation of the "
                               "components of the control also stabilizes at 0",
                   signals=(RB_R, RB_W, RB_U), cases=(rb_case("k1 = 1, k2 = 12"),), t_final=rig,
                   correct_note=rb_note),
        FigureSpec(name="rigid_body_k1", section="rigid_body", title="k1 x4 and x1/4",
                   report_says="Increasing k_1 to 4 times ... reduces the settling time but increases the overshoot. "
                               "Reducing k_1 to one-fourth ... reduces the overshoot but significantly increases the "
                               "settling time (rho_3 did not even converge even after 35 iterations)",
                   signals=(RB_RN, RB_R), cases=(rb_case("k1 = 4", k1=4.0), rb_case("k1 = 1"),
                                                 rb_case("k1 = 0.25", k1=0.25)), t_final=rig, correct_note=rb_note),
        FigureSpec(name="rigid_body_k2", section="rigid_body", title="k2 x2 and x1/2",
                   report_says="Doubling the value of k_2 ... the overshoot decreases but the settling time "
                               "increases. And making the value of k_2 half ... increases the overshoot but "
                               "decreases the settling time",
                   signals=(RB_RN, RB_R), cases=(rb_case("k2 = 24", k2=24.0), rb_case("k2 = 12"),
                                                 rb_case("k2 = 6", k2=6.0)), t_final=rig, correct_note=rb_note),
    )


# ---------------------------------------------------------------------------------------------
# Running and drawing
# ---------------------------------------------------------------------------------------------
def run_figure(spec: FigureSpec, *, report_dt: float, accurate: Dopri5, t_step: float | None = None) -> FigureRuns:
    """Simulate every case of ``spec`` in each mode.

    Parameters
    ----------
    spec : FigureSpec
    report_dt : float
        Forward-Euler step of the ``report`` mode [s].
    accurate : Dopri5
        The solver of the ``accurate`` and ``correct`` modes.
    t_step : float, optional
        Output spacing of the adaptive modes [s] (default: 2001 points over the horizon).

    Raises
    ------
    ParameterError
        If ``report_dt`` is not a positive step below the horizon.
    """
    if not (np.isfinite(report_dt) and 0 < report_dt <= spec.t_final):
        raise ParameterError(f"report_dt must be a step in (0, {spec.t_final:g}] s; got {report_dt!r}")
    grid = (np.linspace(0.0, spec.t_final, 2001) if t_step is None
            else np.minimum(np.arange(0.0, spec.t_final + 0.5 * t_step, t_step), spec.t_final))
    runs: dict[Mode, dict[str, Trajectory]] = {Mode.REPORT: {}, Mode.ACCURATE: {}}
    for case in spec.cases:
        x0 = np.array(case.x0, dtype=np.float64)
        runs[Mode.REPORT][case.label] = report_loop(case.plant, case.controller, x0, spec.t_final, report_dt,
                                                    n_positions=n_positions(case.plant))
        runs[Mode.ACCURATE][case.label] = simulate(case.plant, case.controller, x0, spec.t_final,
                                                   solver=accurate, t_eval=grid)
        if case.correct is not None:
            plant, controller = case.correct
            runs.setdefault(Mode.CORRECT, {})[case.label] = simulate(plant, controller, x0, spec.t_final,
                                                                     solver=accurate, t_eval=grid)
    return FigureRuns(spec=spec, runs=runs, report_dt=report_dt, accurate=accurate)


def n_positions(plant: Any) -> int:
    """How many leading states the report's loop advances with the new rates: q, q or rho."""
    if isinstance(plant, TwoLinkArm):
        return 2
    if isinstance(plant, ScalarArm):
        return 1
    if isinstance(plant, RigidBody):
        return 3
    raise ParameterError(f"plant must be TwoLinkArm, ScalarArm or RigidBody; got {type(plant).__name__}")


def mode_label(fr: FigureRuns, mode: Mode) -> str:
    """Column heading of ``mode``: what it integrates and how."""
    if mode is Mode.REPORT:
        return f"as in the report: its Euler loop (semi-implicit), dt = {fr.report_dt:.4g} s"
    if mode is Mode.ACCURATE:
        return f"accurate: Dopri5, rtol = {fr.accurate.rtol:g}, atol = {fr.accurate.atol:g}"
    return f"correct equations: Dopri5, rtol = {fr.accurate.rtol:g}"


def draw_figure(fr: FigureRuns) -> Figure:
    """Rows = signals, columns = ``report`` and ``accurate`` (``correct`` dashed over it)."""
    spec = fr.spec
    nrow = len(spec.signals)
    fig = Figure(figsize=(11.0, 2.3 * nrow + 1.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrow, 2, sharex=True, squeeze=False)
    columns = [(Mode.REPORT,), (Mode.ACCURATE, Mode.CORRECT) if Mode.CORRECT in fr.runs else (Mode.ACCURATE,)]
    for j, modes in enumerate(columns):
        for i, sig in enumerate(spec.signals):
            ax = axes[i, j]
            _draw_signal(ax, fr, sig, modes)
            ax.set_ylabel(sig.ylabel)
            ax.grid(True, alpha=0.3)
            for r in sig.reference:
                ax.axhline(r, color="0.5", linestyle="--", linewidth=0.8)
            if i == 0:
                ax.set_title(mode_label(fr, modes[0]) + ("\n(dashed: " + mode_label(fr, Mode.CORRECT) + ")"
                                                        if len(modes) > 1 else ""), fontsize="small")
        axes[-1, j].set_xlabel("time t [s]")
    # One y-range per row, so that the columns compare at a glance; where an Euler run blew
    # up, its column keeps the accurate range (the blow-up is marked and named, off scale).
    for i in range(nrow):
        (lo0, hi0), (lo1, hi1) = axes[i, 0].get_ylim(), axes[i, 1].get_ylim()
        span = max(hi1 - lo1, 1e-300)
        if (hi0 - lo0) > 10 * span:
            pad = 0.25 * span
            axes[i, 0].set_ylim(lo1 - pad, hi1 + pad)
            ended = [f"{case.label}: {tr.describe_status(b)}" for case in spec.cases
                     for tr in (fr.runs[Mode.REPORT][case.label],) for b in range(tr.n_runs)
                     if tr.status[b] != Status.OK]
            if ended:
                axes[i, 0].text(0.02, 0.04, "off scale - " + "; ".join(ended[:3]) + (" ..." if len(ended) > 3 else ""),
                                transform=axes[i, 0].transAxes, fontsize="x-small", color="C3")
        else:
            rng = (min(lo0, lo1), max(hi0, hi1))
            for a in axes[i]:
                a.set_ylim(rng)
    fig.suptitle(f"{_SECTION_TITLES[spec.section]}: {spec.title}", fontsize="medium")
    note = [f"horizon {spec.t_final:g} s; output: every Euler step / 2001 dense-output points"]
    if spec.correct_note:
        note.append(spec.correct_note)
    fig.supxlabel("\n".join(note), fontsize="x-small")
    return fig


_SECTION_TITLES = {"two_link": "Two-link arm (I)", "scalar_arm": "Scalar arm with integrator (II)",
                   "rigid_body": "Rigid-body attitude (III)"}


def _draw_signal(ax: Any, fr: FigureRuns, sig: Signal, modes: Sequence[Mode]) -> None:
    n_cases = len(fr.spec.cases)
    for mode in modes:
        dashed = mode is Mode.CORRECT
        for c, case in enumerate(fr.spec.cases):
            tr = fr.runs[mode][case.label]
            vals = sig.values(tr)
            for b in range(tr.n_runs):
                keep = np.all(np.isfinite(vals[b]), axis=-1)
                for k, name in enumerate(sig.names):
                    if n_cases > 1:
                        color, style = f"C{c}", _STYLES[k % len(_STYLES)]
                        label = f"{name}, {case.label}" if len(sig.names) > 1 else case.label
                    elif tr.n_runs > 1:
                        color, style = f"C{b % 10}", _STYLES[k % len(_STYLES)]
                        label = _start_label(tr, b) if k == 0 else None
                    else:
                        color, style, label = f"C{k}", "-", name
                    if dashed:
                        style, label = "--", None
                    ax.plot(tr.t[keep], vals[b, keep, k], style, color=color, linewidth=1.1 if not dashed else 0.9,
                            label=None if mode is Mode.CORRECT else label)
                if tr.status[b] != Status.OK and keep.any():
                    last = np.flatnonzero(keep)[-1]
                    ax.plot(np.repeat(tr.t[last], vals.shape[-1]), vals[b, last], "x", color="k")
    handles, _ = ax.get_legend_handles_labels()
    if 1 <= len(handles) <= 12 and (len(handles) > 1 or n_cases > 1):
        ax.legend(loc="best", fontsize="x-small", ncol=min(3, len(handles)))


def _start_label(tr: Trajectory, b: int) -> str:
    q0 = tr.x[b, 0]
    if isinstance(tr.plant, TwoLinkArm):
        return f"q0 = ({q0[0]:g}, {q0[1]:g})"
    if isinstance(tr.plant, ScalarArm):
        return f"q0 = {q0[0]:g}"
    return f"run {b}"


# ---------------------------------------------------------------------------------------------
# Tables and data
# ---------------------------------------------------------------------------------------------
#: Columns of :func:`figure_metrics`: (key, heading with unit placeholder).
METRIC_COLUMNS = ("settling_time_s", "overshoot_pct", "peak_u", "u_energy", "final_error", "chattering_index")


def input_units(plant: Any) -> tuple[str, str]:
    """Units of ``peak |u|`` and of ``int |u|^2 dt`` for ``plant`` (from its ``input_units``)."""
    u = plant.input_units[0]
    if u == "N m/s":
        return u, "N^2 m^2/s"
    return u, "N^2 m^2 s"


def figure_metrics(fr: FigureRuns) -> list[dict[str, Any]]:
    """One row per (mode, case, run): the metrics of :mod:`lasalle.metrics`.

    The chattering index is measured on a fixed grid of spacing ``max(report_dt, 0.01 s)``
    over the whole horizon for every mode, so that an Euler run and a dense-output run are
    compared on the same samples.
    """
    rows = []
    h = max(fr.report_dt, 0.01)
    for mode, by_case in fr.runs.items():
        for label, tr in by_case.items():
            t_hi = tr.t[-1]
            grid = np.arange(0.0, t_hi - 1e-12, h)
            grid = grid if grid.size >= 3 else None
            m = metrics.evaluate(tr, metrics.NAMES, grid=grid)
            ts, os_, pk, en, fe, ch = (m[k] for k in ("settling_time", "overshoot", "peak_input", "input_energy",
                                                       "final_error", "chattering_index"))
            for b in range(tr.n_runs):
                rows.append({
                    "mode": mode.value, "case": label, "run": b,
                    "x0": [float(v) for v in tr.x[b, 0]],
                    "settling_time_s": float(ts[b]) if np.isfinite(ts[b]) else None,
                    "overshoot_pct": 100.0 * float(os_[b]),
                    "peak_u": float(pk[b]), "u_energy": float(en[b]), "final_error": float(fe[b]),
                    "chattering_index": float(ch[b]), "status": tr.describe_status(b),
                    "n_steps": int(tr.n_steps[b]),
                })
    return rows


def figure_series(fr: FigureRuns) -> dict[str, NDArray[Any]]:
    """Every plotted sample, long format: ``mode, case, run, t_s`` then one column per component.

    NaN appears only where a run stopped early (its status says why), never as filler of a
    finished run.
    """
    cols: dict[str, list[Any]] = {"mode": [], "case": [], "run": [], "t_s": []}
    comp_cols = [f"{s.column}_{k + 1}" if len(s.names) > 1 else s.column for s in fr.spec.signals
                 for k in range(len(s.names))]
    for c in comp_cols:
        cols[c] = []
    for mode, by_case in fr.runs.items():
        for label, tr in by_case.items():
            vals = np.concatenate([s.values(tr) for s in fr.spec.signals], axis=-1)  # (B, T, K)
            for b in range(tr.n_runs):
                keep = np.all(np.isfinite(tr.x[b]), axis=-1)
                n = int(keep.sum())
                cols["mode"] += [mode.value] * n
                cols["case"] += [label] * n
                cols["run"] += [b] * n
                cols["t_s"] += tr.t[keep].tolist()
                for k, c in enumerate(comp_cols):
                    cols[c] += vals[b, keep, k].tolist()
    return {k: np.asarray(v) for k, v in cols.items()}


def measured_line(fr: FigureRuns) -> str:
    """The measurement printed beside the report's words: settling and end values per mode."""
    parts = []
    spec = fr.spec
    for mode in fr.runs:
        for label, tr in fr.runs[mode].items():
            ts = metrics.settling_time(tr)
            os_ = metrics.overshoot(tr)
            bits = []
            for b in range(tr.n_runs):
                bits.append(("not settled" if not np.isfinite(ts[b]) else f"{ts[b]:.3g} s")
                            + (f", overshoot {100 * os_[b]:.3g} %" if os_[b] > 0 else ""))
            if tr.n_runs <= 2:
                settle = "; ".join(bits)
            elif np.all(np.isfinite(ts)):
                settle = f"slowest of {tr.n_runs} starts {np.max(ts):.3g} s"
            else:
                settle = f"{int(np.sum(~np.isfinite(ts)))} of {tr.n_runs} starts not settled"
            end = []
            if any(s is ARM_U or s is ARM_UN or s is RB_U or s is RB_UN or s is SA_TAU for s in spec.signals):
                u_end = tr.u[0, np.flatnonzero(np.all(np.isfinite(tr.u[0]), axis=-1))[-1]]
                unit = input_units(tr.plant)[0]
                end.append(f"u(t_end) = ({', '.join(f'{v:.4g}' for v in u_end)}) {unit}")
            if isinstance(tr.plant, TwoLinkArm):
                q_end = tr.x[0, np.flatnonzero(np.all(np.isfinite(tr.x[0]), axis=-1))[-1], :2]
                end.append(f"q(t_end) = ({q_end[0]:.4g}, {q_end[1]:.4g}) rad")
            if isinstance(tr.plant, ScalarArm):
                q_end = tr.x[:, :, 0][np.isfinite(tr.x[:, :, 0])][-1]
                end.append(f"q(t_end) = {q_end:.4g} rad")
            status = [tr.describe_status(b) for b in range(tr.n_runs) if tr.status[b] != Status.OK]
            parts.append(f"{mode.value}, {label}: 2 % settling {settle}"
                         + (f"; {', '.join(end)}" if end else "")
                         + (f"; {', '.join(status)}" if status else ""))
    return " | ".join(parts)
