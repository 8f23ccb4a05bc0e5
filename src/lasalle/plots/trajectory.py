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

from ..errors import ParameterError
from ..sim import Status, Trajectory

_COMPONENT_STYLES = ("-", "--", ":", "-.")


@dataclass(frozen=True, kw_only=True)
class Panel:
    """One axis of a time-history figure.

    ``values(traj)`` returns ``(B, T, k)`` samples of ``k`` components named ``names``;
    ``reference(traj)`` returns set-point values (None: no line) drawn dashed in grey.
    """

    ylabel: str
    names: tuple[str, ...]
    values: Callable[[Trajectory], NDArray[np.float64]]
    reference: Callable[[Trajectory], Sequence[float | None]] | None = None
    log: bool = False


def _V(tr: Trajectory) -> NDArray[np.float64]:
    return tr.V[..., None]


def _equilibria(tr: Trajectory) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    """Each distinct run's equilibrium ``x*`` and the input there ``u* = u(x*)``."""
    seen: dict[tuple[int, int], tuple[tuple[float, ...], tuple[float, ...]]] = {}
    for b in range(tr.n_runs):
        plant, ctrl = tr.plant_of(b), tr.controller_of(b)
        key = (id(plant), id(ctrl))
        if key not in seen:
            xs = np.array(ctrl.equilibrium_state(plant), dtype=np.float64)
            us = ctrl.u(plant, xs)
            seen[key] = (tuple(float(v) for v in xs), tuple(float(v) for v in us))
    return list(seen.values())


def _columns(kind: str, idx: tuple[int, ...]) -> Callable[[Trajectory], NDArray[np.float64]]:
    sl = list(idx)
    return (lambda tr: tr.x[..., sl]) if kind == "x" else (lambda tr: tr.u[..., sl])


def _references(kind: str, idx: tuple[int, ...]) -> Callable[[Trajectory], tuple[float, ...]]:
    def refs(tr: Trajectory) -> tuple[float, ...]:
        return tuple(pt[0 if kind == "x" else 1][i] for pt in _equilibria(tr) for i in idx)

    return refs


def panels(traj: Trajectory) -> tuple[Panel, ...]:
    """The panels drawn for ``traj``, from its declaration.

    One panel per unit of the states (in state order), one per unit of the inputs, and V:
    each labelled by the plant's ``panel_label`` (its ``panel_labels``, else the components'
    labels) and the unit; the dashed grey lines are the equilibrium ``x*`` and its input
    ``u* = u(x*)`` (for a gain sweep, every run's own).
    """
    plant, ctrl = traj.plant, traj.controller
    out = []
    for kind, items in (("x", plant.states), ("u", plant.inputs)):
        units: dict[str, list[int]] = {}
        for i, item in enumerate(items):
            units.setdefault(item.unit, []).append(i)
        for unit, idx in units.items():
            members = tuple(items[i] for i in idx)
            label = plant.panel_label(unit, tuple(m.name for m in members))
            out.append(Panel(ylabel=f"{label} [{unit}]", names=tuple(m.display for m in members),
                             values=_columns(kind, tuple(idx)), reference=_references(kind, tuple(idx))))
    out.append(Panel(ylabel=f"{ctrl.storage_label} [{ctrl.storage_unit}]", names=(_symbol(ctrl.storage_label),),
                     values=_V, log=True))
    return tuple(out)


def _symbol(label: str) -> str:
    """``"storage V"`` -> ``"V"``: the symbol at the end of a label."""
    return label.split()[-1] if label.strip() else "V"


def pretty_unit(text: str) -> str:
    """Powers as superscripts for captions: ``kg m^2`` -> ``kg m²``."""
    for a, b in (("^-1", "⁻¹"), ("^2", "²"), ("^3", "³")):
        text = text.replace(a, b)
    return text


def plant_title(traj: Trajectory) -> str:
    """The plant's name in words (its declaration's ``title`` or ``describe()``)."""
    return traj.plant.describe()


def system_title(traj: Trajectory) -> str:
    """One line naming the plant and the control law."""
    return f"{plant_title(traj)}, {traj.controller.describe()}"


def parameters_line(traj: Trajectory) -> str:
    """The plant and controller parameters with their units, for a caption."""
    p, c = traj.plant, traj.controller
    ctrl = c.parameters_line() or type(c).__name__
    return pretty_unit(f"{p.parameters_line()}; {ctrl}")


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

    """
    pans = panels(traj)
    fig, axes = _new_figure(len(pans), width)
    series = [(f"run {b}", traj, b) for b in range(traj.n_runs)]
    _draw(axes, pans, series)
    fig.suptitle(title or system_title(traj), fontsize="medium")
    caption = [integration_line(traj), parameters_line(traj),
               "dashed grey: the equilibrium x* and the input there, u(x*)"]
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
    """Write ``fig`` to ``path`` (format from the suffix), creating parent folders; return it.

    The file appears whole or not at all (written beside ``path``, then renamed into place): a
    failure mid-write leaves the previous file intact.
    """
    from .._atomic import atomic_path

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or None  # None: Matplotlib's savefig.format
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)
    return path
