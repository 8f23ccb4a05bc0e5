"""The figure of a certificate: where V_dot > 0 on a 2-D slice, and the certified level set.

A pure function ``Certificate -> Figure`` on an Agg canvas, like the trajectory figures.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..verify import Certificate


def _panel(ax, cert: Certificate, base: np.ndarray, points: int, title: str) -> None:
    i, j = cert.slice
    box = cert.box
    a = np.linspace(box.lower[i], box.upper[i], points)
    b = np.linspace(box.lower[j], box.upper[j], points)
    A, B = np.meshgrid(a, b)
    X = np.broadcast_to(base, A.shape + (base.size,)).copy()
    X[..., i], X[..., j] = A, B
    D = cert.V_dot_at(X)
    V = cert.V_at(X)
    scale = max(1.0, float(np.nanmax(np.abs(D))))
    positive = np.where(np.isfinite(D), D > 1e-9 * scale, False).astype(float)
    ax.contourf(A, B, positive, levels=[-0.5, 0.5, 1.5], colors=["#ffffff", "#f4a3a3"])
    finite = V[np.isfinite(V)]
    if finite.size and np.ptp(finite) > 0:
        levels = np.quantile(finite, [0.05, 0.15, 0.3, 0.5, 0.7, 0.9])
        levels = np.unique(levels[levels > 0])
        if levels.size:
            ax.contour(A, B, V, levels=levels, colors="0.6", linewidths=0.6)
    if cert.region is not None and cert.region.c > 0:
        ax.contour(A, B, V, levels=[cert.region.c], colors="C0", linewidths=2.0)
    eq = np.array(cert.equilibrium, dtype=float)
    if np.allclose(np.delete(eq, [i, j]), np.delete(base, [i, j])):
        ax.plot(eq[i], eq[j], "k+", markersize=10, markeredgewidth=1.5)
    cx = cert.counterexample
    if cx is not None and np.allclose(np.delete(np.array(cx.x), [i, j]), np.delete(base, [i, j])):
        ax.plot(cx.x[i], cx.x[j], "k*", markersize=12)
    ax.set_xlabel(box.names[i])
    ax.set_ylabel(box.names[j])
    ax.set_title(title, fontsize="small")


def plot_region(cert: Certificate, *, points: int = 201, width: float = 10.0) -> Figure:
    """Slices of the state space: V_dot > 0 shaded, level curves of V, the level set ``{V <= c}``.

    The first panel is the plane of ``cert.slice`` through the equilibrium; a second one, when
    there is a counterexample, the same plane through it (the other states at its values).

    Parameters
    ----------
    cert : Certificate
        From :func:`lasalle.verify`.
    points : int
        Grid points per axis.
    width : float
        Figure width [in].

    Returns
    -------
    matplotlib.figure.Figure
        With an Agg canvas; save it with :func:`lasalle.plots.save_figure`.
    """
    panels = [(np.array(cert.equilibrium, dtype=float), "through the equilibrium")]
    if cert.counterexample is not None:
        panels.append((np.array(cert.counterexample.x, dtype=float), "through the counterexample"))
    fig = Figure(figsize=(width if len(panels) > 1 else width / 2 + 1, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    i, j = cert.slice
    for ax, (base, where) in zip(axes, panels):
        others = [f"{n} = {base[k]:g}" for k, n in enumerate(cert.box.names) if k not in (i, j)]
        lines = [", ".join(others[k:k + 3]) for k in range(0, len(others), 3)]
        _panel(ax, cert, base, points, "\n".join([where + ":"] + lines))
    handles = [
        Patch(facecolor="#f4a3a3", label="V_dot > 0"),
        Line2D([], [], color="0.6", linewidth=0.6, label="level curves of V"),
        Line2D([], [], color="k", marker="+", linestyle="none", label="equilibrium"),
    ]
    region = cert.region
    if region is not None and region.c > 0:
        conf = f"{100 * (1 - region.alpha):g} %"
        handles.append(Line2D([], [], color="C0", linewidth=2.0,
                              label=f"V = {region.c:.4g} (V_dot <= 0 inside, {conf} confidence)"))
    if cert.counterexample is not None:
        handles.append(Line2D([], [], color="k", marker="*", linestyle="none", label="counterexample"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize="small")
    verdict = cert.verdict.value
    caption = "no level set certified" if region is None or region.c == 0 else f"level set V <= {region.c:.4g}"
    if region is None and cert.proven:
        caption = "V_dot <= 0 everywhere"
    fig.suptitle(f"lasalle verify {cert.system}: {verdict}; {caption}", fontsize="medium")
    return fig
