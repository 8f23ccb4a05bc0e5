"""Figures of a sweep store: a heatmap of a metric over two axes, and a basin map.

Both take the :class:`xarray.Dataset` of ``xarray.open_zarr(DIR)`` and return a matplotlib
``Figure`` with an Agg canvas (save it with :func:`lasalle.plots.save_figure`).
"""

from __future__ import annotations

import enum
import re
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, LogNorm
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..errors import ParameterError


class Reduce(enum.StrEnum):
    """How the dimensions not on the heatmap are summarised."""

    MEDIAN = "median"
    MAX = "max"
    MIN = "min"
    MEAN = "mean"


def _check_dims(ds: Any, var: str, x: str, y: str) -> Any:
    if var not in ds.data_vars:
        raise ParameterError(f"the store has no variable {var!r}; it has {', '.join(sorted(ds.data_vars))}")
    da = ds[var]
    for d in (x, y):
        if d not in da.dims:
            raise ParameterError(f"{var} has no axis {d!r}; its axes are {', '.join(da.dims)}")
    if x == y:
        raise ParameterError(f"a heatmap needs two different axes; got {x!r} twice")
    return da


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around the points ``v`` (geometric midpoints on a log axis)."""
    if v.size == 1:
        return np.array([v[0] * 0.5, v[0] * 1.5]) if log and v[0] > 0 else np.array([v[0] - 0.5, v[0] + 0.5])
    w = np.log(v) if log else v
    mid = 0.5 * (w[1:] + w[:-1])
    e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return np.exp(e) if log else e


def _is_log(ds: Any, dim: str) -> bool:
    return ds[dim].attrs.get("spacing") == "log" if dim in ds.coords else False


def plot_heatmap(ds: Any, metric: str, x: str, y: str, *, reduce: Reduce = Reduce.MEDIAN) -> Figure:
    """``metric`` over the axes ``x`` (horizontal) and ``y``, the other axes reduced.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep store.
    metric : str
        A data variable (``settling_time``, ``certificate``, ...).
    x, y : str
        Two of its dimensions (gain or initial-condition axes).
    reduce : Reduce
        Summary over the other dimensions (default the median; ``MAX`` is the worst case of
        a settling time).  ``inf`` (not settled) counts as larger than every number and is
        drawn grey.

    Raises
    ------
    ParameterError
        If the store has no such variable, or it has no such axis.
    """
    da = _check_dims(ds, metric, x, y)
    reduce = Reduce(reduce)
    other = [d for d in da.dims if d not in (x, y)]
    vals = da.transpose(y, x, *other).values.astype(np.float64)
    if other:
        flat = vals.reshape(vals.shape[0], vals.shape[1], -1)
        vals = getattr(np, reduce.value)(flat, axis=-1)
    xv, yv = np.asarray(ds[x].values, float), np.asarray(ds[y].values, float)
    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    xl, yl = _is_log(ds, x), _is_log(ds, y)
    if metric == "certificate":
        codes = da.attrs.get("codes", {"proven": 0, "refuted": 1, "unknown": 2})
        names = sorted(codes, key=codes.get)
        cmap = ListedColormap(["#4daf4a", "#e41a1c", "#ffbf00"][: len(names)])
        ax.pcolormesh(_edges(xv, xl), _edges(yv, yl), np.ma.masked_invalid(vals), cmap=cmap, vmin=-0.5,
                      vmax=len(names) - 0.5)
        ax.legend(handles=[Patch(color=cmap(i), label=n) for i, n in enumerate(names)], loc="best", fontsize="small")
        label = "lasalle.verify verdict"
    else:
        finite = np.isfinite(vals)
        cmap = ListedColormap(_viridis()).with_extremes(bad="0.6")
        pos = finite & (vals > 0)
        use_log = bool(pos.any()) and vals[finite].min() > 0 and vals[pos].max() / vals[pos].min() > 100
        norm = LogNorm(vals[pos].min(), vals[pos].max()) if use_log else None
        mesh = ax.pcolormesh(_edges(xv, xl), _edges(yv, yl), np.ma.masked_where(~finite, vals), cmap=cmap, norm=norm)
        label = (f"{reduce.value} {metric}" if other else metric) + _metric_unit(da)
        cb = fig.colorbar(mesh, ax=ax)
        cb.set_label(label + ("  (grey: inf, not settled)" if (~finite).any() else ""))
    if xl:
        ax.set_xscale("log")
    if yl:
        ax.set_yscale("log")
    _value_ticks(ax, "x", xv)
    _value_ticks(ax, "y", yv)
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(_label(ds, y))
    over = f", {reduce.value} over {', '.join(other)}" if other else ""
    ax.set_title(f"{ds.attrs.get('system', 'sweep')}: {metric}{over}", fontsize="small")
    return fig


#: Units of the axes a sweep can have, by field or state name without its component index
#: (the plants' and controllers' docs give the same).
AXIS_UNITS = {
    "k1": "N m", "k2": "N m", "Kp": "N m/rad", "D": "N m s/rad", "k": "1/s", "q_ref": "rad",
    "m1": "kg", "m2": "kg", "l1": "m", "l2": "m", "g": "m/s^2", "p1": "kg m^2", "p3": "kg m^2", "J": "kg m^2",
    "q": "rad", "dq": "rad/s", "xi": "N m", "rho": "-", "omega": "rad/s",
}


def _unit(dim: str) -> str:
    base = dim.rstrip("0123456789")
    return AXIS_UNITS.get(dim, AXIS_UNITS.get(base, ""))


def _label(ds: Any, dim: str) -> str:
    long = ds[dim].attrs.get("long_name", "") if dim in ds.coords else ""
    unit = _unit(dim)
    name = f"{dim} [{unit}]" if unit else dim
    return f"{name}  ({long})" if long and long != dim else name


def _metric_unit(da: Any) -> str:
    """The ``[unit]`` of a metric, from its description attribute ('' when it has none)."""
    m = re.search(r"\[([^\]]+)\]", str(da.attrs.get("description", "")))
    return f" [{m.group(1)}]" if m else ""


def _value_ticks(ax: Any, axis: str, values: np.ndarray) -> None:
    """Ticks at the cell centres, plain numbers (log axes otherwise label minor ticks 2x10^-1 ...)."""
    from matplotlib.ticker import FixedLocator, NullLocator

    step = max(1, int(np.ceil(values.size / 8)))
    shown = values[::step]
    a = ax.xaxis if axis == "x" else ax.yaxis
    a.set_major_locator(FixedLocator(shown))
    a.set_minor_locator(NullLocator())
    a.set_ticklabels([f"{v:.3g}" for v in shown])


def _viridis() -> Any:
    from matplotlib import colormaps

    return colormaps["viridis"](np.linspace(0, 1, 256))


def plot_basin(ds: Any, x: str, y: str, *, at: Mapping[str, float] | None = None) -> Figure:
    """Which initial states over ``x`` and ``y`` converge, and how fast.

    Colour: the 2 % settling time of the runs that settled (status ok, finite settling time);
    black: the runs that did not.  The other axes (gains, further states) are held at the
    points nearest to ``at`` (default: the middle point of each).

    Raises
    ------
    ParameterError
        If the store has no ``settling_time`` or no such axes, or ``at`` names an unknown axis.
    """
    da = _check_dims(ds, "settling_time", x, y)
    at = dict(at or {})
    unknown = set(at) - set(da.dims)
    if unknown:
        raise ParameterError(f"at names axes {sorted(unknown)} that settling_time does not have ({', '.join(da.dims)})")
    sel: dict[str, Any] = {}
    for d in da.dims:
        if d in (x, y):
            continue
        v = np.asarray(ds[d].values, float) if d in ds.coords else np.arange(da.sizes[d], dtype=float)
        k = int(np.argmin(np.abs(v - at[d]))) if d in at else v.size // 2
        sel[d] = k
    st = da.isel(sel).transpose(y, x).values.astype(np.float64)
    status = ds["status"].isel(sel).transpose(y, x).values if "status" in ds else np.zeros_like(st)
    ok = np.isfinite(st) & (status == 0)
    xv, yv = np.asarray(ds[x].values, float), np.asarray(ds[y].values, float)
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    cmap = ListedColormap(_viridis()).with_extremes(bad="black")
    mesh = ax.pcolormesh(_edges(xv, False), _edges(yv, False), np.ma.masked_where(~ok, st), cmap=cmap)
    fig.colorbar(mesh, ax=ax).set_label("2 % settling time [s]")
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(_label(ds, y))
    held = ", ".join(f"{d} = {float(ds[d].values[k]):g}" if d in ds.coords else f"{d} = #{k}" for d, k in sel.items())
    share = 100.0 * ok.mean()
    ax.set_title(f"{ds.attrs.get('system', 'sweep')}: basin ({share:.0f} % settle; black: not settled)"
                 + (f"\n{held}" if held else ""), fontsize="small")
    return fig
