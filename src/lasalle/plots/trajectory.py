"""Time-history figures of closed-loop runs: pure functions ``Trajectory -> Figure``.

The figures are built on :class:`matplotlib.figure.Figure` with an Agg canvas attached, never
through ``pyplot``: nothing is registered in a global figure manager, nothing is shown, and
the functions can run in threads or on a headless machine.  Every figure states in its caption
the integrator with its tolerances or step, whether the feedback is continuous or sampled,
and the controller's parameters; every axis label carries its unit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from ..controllers import BacksteppingLaw, BacksteppingScalarArm, PassivityArm, PassivityAttitude
from ..errors import IncompatibleSystemError, ParameterError
from ..plants import RigidBody, ScalarArm, TwoLinkArm
from ..sim import Status, Trajectory

_COMPONENT_STYLES = ("-", "--", ":", "-.")


@dataclass(frozen=True, kw_only=True)
class Panel:
    """One axis of a time-history figure.

    ``values(traj)`` returns ``(B, T, k)`` samples of ``k`` components named ``names``;
    ``reference(traj)`` returns ``k`` set-point values (None: no line) drawn dashed in grey.
    """

    ylabel: str
    names: tuple[str, ...]
    values: Callable[[Trajectory], NDArray[np.float64]]
    reference: Callable[[Trajectory], Sequence[float | None]] | None = None
    log: bool = False


def _x(lo: int, hi: int) -> Callable[[Trajectory], NDArray[np.float64]]:
    return lambda tr: tr.x[..., lo:hi]


def _u(lo: int, hi: int) -> Callable[[Trajectory], NDArray[np.float64]]:
    return lambda tr: tr.u[..., lo:hi]


def _V(tr: Trajectory) -> NDArray[np.float64]:
    return tr.V[..., None]


def _runs_controllers(tr: Trajectory) -> tuple[object, ...]:
    """Every run's controller (one shared object, or each run's own in a gain sweep)."""
    return (tr.controller,) if tr.controllers is None else tr.controllers


def _arm_refs(t: Trajectory) -> tuple[float, ...]:
    return tuple(float(v) for c in _runs_controllers(t) if isinstance(c, PassivityArm) for v in c.q_ref)


def _arm_torque_refs(t: Trajectory) -> tuple[float, ...]:
    return tuple(float(v) for b, c in enumerate(_runs_controllers(t)) if isinstance(c, PassivityArm)
                 for v in t.plant_of(b).gravity(c.q_ref))


def _scalar_refs(t: Trajectory) -> tuple[float, ...]:
    return tuple(float(c.q_ref) for c in _runs_controllers(t) if isinstance(c, BacksteppingScalarArm))


def _two_link_panels(tr: Trajectory) -> tuple[Panel, ...]:
    return (
        Panel(ylabel="joint angle q [rad]", names=("$q_1$", "$q_2$"), values=_x(0, 2), reference=_arm_refs),
        Panel(ylabel="joint rate $\\dot q$ [rad/s]", names=("$\\dot q_1$", "$\\dot q_2$"), values=_x(2, 4),
              reference=lambda t: (0.0, 0.0)),
        Panel(ylabel="torque u [N m]", names=("$u_1$", "$u_2$"), values=_u(0, 2), reference=_arm_torque_refs),
        Panel(ylabel="storage V [J]" if isinstance(tr.controller, PassivityArm) else "energy V [J]",
              names=("V",), values=_V, log=True),
    )


def _scalar_arm_panels(tr: Trajectory) -> tuple[Panel, ...]:
    return (
        Panel(ylabel="angle q [rad]", names=("q",), values=_x(0, 1), reference=_scalar_refs),
        Panel(ylabel="rate $\\dot q$ [rad/s]", names=("$\\dot q$",), values=_x(1, 2)),
        Panel(ylabel="actuator torque $\\xi$ [N m]", names=("$\\xi$",), values=_x(2, 3)),
        Panel(ylabel="torque rate $\\tau = \\dot\\xi$ [N m/s]", names=("$\\tau$",), values=_u(0, 1)),
        Panel(ylabel="$V_1$ [mixed units]", names=("$V_1$",), values=_V, log=True)
        if isinstance(tr.controller, BacksteppingScalarArm)
        else Panel(ylabel="energy V [J]", names=("V",), values=_V, log=True),
    )


def _rigid_body_panels(tr: Trajectory) -> tuple[Panel, ...]:
    sym = {"report": "\\rho", "gibbs": "g", "mrp": "\\sigma"}.get(tr.plant.kinematics.name, "\\rho")
    return (
        Panel(ylabel=f"attitude ${sym}$ ({tr.plant.kinematics.name}) [-]",
              names=tuple(f"${sym}_{i}$" for i in (1, 2, 3)), values=_x(0, 3), reference=lambda t: (0.0,)),
        Panel(ylabel="body rate $\\omega$ [rad/s]", names=tuple(f"$\\omega_{i}$" for i in (1, 2, 3)),
              values=_x(3, 6), reference=lambda t: (0.0,)),
        Panel(ylabel="torque u [N m]", names=("$u_1$", "$u_2$", "$u_3$"), values=_u(0, 3),
              reference=lambda t: (0.0,)),
        Panel(ylabel="storage U [J]" if isinstance(tr.controller, PassivityAttitude) else "energy V [J]",
              names=("U",) if isinstance(tr.controller, PassivityAttitude) else ("V",), values=_V, log=True),
    )


def panels(traj: Trajectory) -> tuple[Panel, ...]:
    """The panels drawn for ``traj``'s plant.

    Raises
    ------
    IncompatibleSystemError
        If the plant is not one of lasalle's.
    """
    if isinstance(traj.plant, TwoLinkArm):
        return _two_link_panels(traj)
    if isinstance(traj.plant, ScalarArm):
        return _scalar_arm_panels(traj)
    if isinstance(traj.plant, RigidBody):
        return _rigid_body_panels(traj)
    raise IncompatibleSystemError(f"no figure layout for plant {type(traj.plant).__name__}")


def _fmt_vec(v: NDArray[np.float64]) -> str:
    return "(" + ", ".join(f"{float(a):.4g}" for a in np.ravel(v)) + ")"


def _fmt_matrix(a: NDArray[np.float64]) -> str:
    if not np.any(a):
        return "0"
    if np.array_equal(a, np.diag(np.diag(a))):
        d = np.diag(a)
        return f"{d[0]:.4g} I" if np.all(d == d[0]) else "diag" + _fmt_vec(d)
    return "[" + "; ".join(" ".join(f"{x:.4g}" for x in row) for row in a) + "]"


def plant_title(traj: Trajectory) -> str:
    """The plant's name in words.

    Raises
    ------
    IncompatibleSystemError
        If the plant is not one of lasalle's.
    """
    p = traj.plant
    if isinstance(p, TwoLinkArm):
        return "Two-link arm"
    if isinstance(p, ScalarArm):
        return "Scalar arm with integrator"
    if isinstance(p, RigidBody):
        return f"Rigid body ({p.kinematics.name} kinematics)"
    raise IncompatibleSystemError(f"no title for plant {type(p).__name__}")


def system_title(traj: Trajectory) -> str:
    """One line naming the plant and the control law."""
    c = traj.controller
    if isinstance(c, PassivityArm):
        return f"{plant_title(traj)}, passivity law u = g(q) - Kp (q - q_ref) - k1 tanh(dq)"
    if isinstance(c, BacksteppingScalarArm):
        return f"{plant_title(traj)}, backstepping law '{c.law.value}'"
    if isinstance(c, PassivityAttitude):
        return f"{plant_title(traj)}, passivity law '{c.law.value}'"
    return f"{plant_title(traj)}, {type(c).__name__}"


def parameters_line(traj: Trajectory) -> str:
    """The plant and controller parameters with their units, for a caption.

    Raises
    ------
    IncompatibleSystemError
        If the plant is not one of lasalle's.
    """
    p, c = traj.plant, traj.controller
    if isinstance(p, TwoLinkArm):
        plant = (
            f"m1 = {p.m1:g} kg, m2 = {p.m2:g} kg, l1 = {p.l1:g} m, l2 = {p.l2:g} m, g = {p.g:g} m/s², "
            f"D = {_fmt_matrix(p.D)} N m s/rad"
        )
    elif isinstance(p, ScalarArm):
        plant = f"p1 = {p.p1:g} kg m², p3 = {p.p3:g} kg m²"
    elif isinstance(p, RigidBody):
        plant = f"J = {_fmt_matrix(p.J)} kg m²"
    else:
        raise IncompatibleSystemError(f"no parameter line for plant {type(p).__name__}")
    if isinstance(c, PassivityArm):
        ctrl = f"Kp = {_fmt_matrix(c.Kp)} N m/rad, k1 = {c.k1:g} N m, q_ref = {_fmt_vec(c.q_ref)} rad"
    elif isinstance(c, BacksteppingScalarArm):
        k = f", k = {c.k:g} 1/s" if c.law is BacksteppingLaw.LYAPUNOV else ""
        ctrl = f"q_ref = {c.q_ref:g} rad{k}"
    elif isinstance(c, PassivityAttitude):
        ctrl = f"k1 = {c.k1:g} N m, k2 = {c.k2:g} N m"
    else:
        ctrl = type(c).__name__
    return f"{plant}; {ctrl}"


def integration_line(traj: Trajectory) -> str:
    """Integrator, its tolerances or step, and the feedback mode, for a caption."""
    feedback = (
        "continuous feedback"
        if traj.sample_period is None
        else f"sampled feedback, zero-order hold, period {traj.sample_period:g} s"
    )
    return f"Integrator: {traj.solver.describe()}; {feedback}; t_final = {traj.t[-1]:g} s"


def _ends_line(traj: Trajectory, label: str = "run") -> str:
    bad = [b for b in range(traj.n_runs) if traj.status[b] != Status.OK]
    return "; ".join(f"{label} {b} {traj.describe_status(b)}" for b in bad)


def _new_figure(n_panels: int, width: float) -> tuple[Figure, list]:
    fig = Figure(figsize=(width, 1.9 * n_panels + 1.3), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]
    return fig, list(axes)


def _draw(axes, pans: Sequence[Panel], series: Sequence[tuple[str, Trajectory, int]]) -> None:
    multi = len(series) > 1
    for ax, pan in zip(axes, pans):
        for s, (label, tr, b) in enumerate(series):
            vals = pan.values(tr)[b]
            keep = np.all(np.isfinite(vals), axis=-1)
            for k, name in enumerate(pan.names):
                kw = {}
                if multi:
                    kw["color"] = f"C{s % 10}"
                    kw["linestyle"] = _COMPONENT_STYLES[k % len(_COMPONENT_STYLES)]
                    kw["label"] = f"{name}, {label}" if len(pan.names) > 1 else label
                else:
                    kw["color"] = f"C{k % 10}"
                    kw["label"] = name
                ax.plot(tr.t[keep], vals[keep, k], linewidth=1.3, **kw)
            if tr.status[b] != Status.OK and keep.any():
                last = np.flatnonzero(keep)[-1]
                ax.plot(np.repeat(tr.t[last], vals.shape[1]), vals[last], "x", color="k")
        if pan.reference is not None:
            tr0 = series[0][1]
            refs = [r for r in pan.reference(tr0) if r is not None]
            for r in sorted(set(float(r) for r in refs)):
                ax.axhline(r, color="0.5", linestyle="--", linewidth=0.8)
        if pan.log:
            data = np.concatenate([pan.values(tr)[b].ravel() for _, tr, b in series])
            data = data[np.isfinite(data)]
            if data.size and np.all(data > 0):
                ax.set_yscale("log")
        ax.set_ylabel(pan.ylabel)
        ax.grid(True, alpha=0.3)
        handles, _ = ax.get_legend_handles_labels()
        if 1 < len(handles) <= 12:
            ax.legend(loc="best", fontsize="small", ncol=min(3, len(handles)))
    axes[-1].set_xlabel("time t [s]")


def plot_trajectory(traj: Trajectory, *, title: str | None = None, width: float = 8.0) -> Figure:
    """Time histories of every run of ``traj``: states, inputs and the Lyapunov function.

    Parameters
    ----------
    traj : Trajectory
        The runs to draw (one line per run and component).
    title : str, optional
        Figure title; default :func:`system_title`.
    width : float
        Figure width [in].

    Returns
    -------
    matplotlib.figure.Figure
        With an Agg canvas; save it with :func:`save_figure` or ``fig.savefig``.

    Raises
    ------
    IncompatibleSystemError
        If the plant is not one of lasalle's.
    """
    pans = panels(traj)
    fig, axes = _new_figure(len(pans), width)
    series = [(f"run {b}", traj, b) for b in range(traj.n_runs)]
    _draw(axes, pans, series)
    fig.suptitle(title or system_title(traj), fontsize="medium")
    caption = [integration_line(traj), parameters_line(traj), "dashed grey: set point (torque: g(q_ref))"
               if isinstance(traj.plant, TwoLinkArm) else "dashed grey: set point"]
    ends = _ends_line(traj)
    if ends:
        caption.append("x: " + ends)
    fig.supxlabel("\n".join(caption), fontsize="x-small")
    return fig


def plot_comparison(trajs: Mapping[str, Trajectory], *, title: str | None = None, width: float = 8.0) -> Figure:
    """Overlay labelled trajectories of the same plant type (e.g. two control laws).

    Parameters
    ----------
    trajs : mapping label -> Trajectory
        At least one; all of the same plant type.  Every run of every trajectory is drawn.

    Raises
    ------
    ParameterError
        If ``trajs`` is empty or mixes plant types.
    """
    if not trajs:
        raise ParameterError("trajs must hold at least one trajectory; got an empty mapping")
    items = list(trajs.items())
    kinds = {type(tr.plant) for _, tr in items}
    if len(kinds) != 1:
        raise ParameterError(f"trajs must share one plant type; got {sorted(k.__name__ for k in kinds)}")
    first = items[0][1]
    pans = panels(first)
    fig, axes = _new_figure(len(pans), width)
    series = [
        (label if tr.n_runs == 1 else f"{label} run {b}", tr, b) for label, tr in items for b in range(tr.n_runs)
    ]
    _draw(axes, pans, series)
    fig.suptitle(title or f"{plant_title(first)}: " + " vs ".join(label for label, _ in items), fontsize="medium")
    lines = {integration_line(tr) for _, tr in items}
    caption = (
        [lines.pop()] if len(lines) == 1 else [f"{label}: {integration_line(tr)}" for label, tr in items]
    )
    caption += [f"{label}: {parameters_line(tr)}" for label, tr in items]
    ends = "; ".join(e for e in (_ends_line(tr, label) for label, tr in items) if e)
    if ends:
        caption.append("x: " + ends)
    fig.supxlabel("\n".join(caption), fontsize="x-small")
    return fig


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 100) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix), creating parent folders; return it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
