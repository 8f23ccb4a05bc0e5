"""A :class:`~lasalle.Trajectory` as labelled data: an :class:`xarray.Dataset` or a long
:class:`pandas.DataFrame` (the implementations of ``Trajectory.to_xarray`` and
``Trajectory.to_dataframe``).

The dataset has dimensions ``run`` and ``time``; one data variable per state, per input and
``V`` (``(run, time)``, with ``units`` and ``long_name`` attributes from the declaration), and
``status`` (the :class:`~lasalle.Status` name of each run) and ``t_end`` per run.  When the runs
carry their own plants or controllers (``simulate`` given one per run), every parameter of
those objects is a coordinate along ``run``: numbers and flags ``(run,)``, vectors and matrices
``(run, <name>_dim_0, ...)``, choices by name; with ``units``.  A parameter named like one of
the dataset's own variables or dimensions is prefixed with its class (``PassivityArm.k1``).

The data frame is the CSV of :meth:`Trajectory.to_csv`: the columns ``run, t``, the states,
the inputs, ``V``, one row per finite sample.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .trajectory import Status


def to_xarray(traj: Any) -> Any:
    """The trajectory as an :class:`xarray.Dataset` (see the module docstring)."""
    import xarray as xr

    plant, controller = traj.plant, traj.controller
    pc = type(plant)
    data: dict[str, Any] = {}
    dims = ("run", "time")
    for i, s in enumerate(pc.states):
        data[s.name] = (dims, traj.x[..., i], {"units": s.unit, "long_name": s.doc or s.name})
    for i, u in enumerate(pc.inputs):
        data[u.name] = (dims, traj.u[..., i], {"units": u.unit, "long_name": u.doc or u.name})
    data["V"] = (dims, traj.V, {"units": type(controller).storage_unit,
                                "long_name": type(controller).storage_label})
    data["status"] = (("run",), np.array([Status(int(s)).name.lower() for s in traj.status]),
                      {"long_name": "how the run ended"})
    data["t_end"] = (("run",), np.asarray(traj.t_end, dtype=np.float64),
                     {"units": "s", "long_name": "time the run reached"})
    coords: dict[str, Any] = {
        "run": ("run", np.arange(traj.n_runs), {"long_name": "run"}),
        "time": ("time", np.asarray(traj.t, dtype=np.float64), {"units": "s", "long_name": "time"}),
    }
    taken = set(data) | set(coords)
    for objs in (traj.plants, traj.controllers):
        if objs is not None:
            coords.update(_parameter_coords(objs, taken))
    attrs = {
        "plant": type(plant).__name__,
        "controller": type(controller).__name__,
        "plant_description": plant.describe(),
        "controller_description": controller.describe(),
        "solver": traj.solver.describe() if hasattr(traj.solver, "describe") else str(traj.solver),
    }
    if traj.sample_period is not None:
        attrs["sample_period"] = float(traj.sample_period)
    if traj.plants is None:
        attrs["plant_parameters"] = plant.parameters_line()
    if traj.controllers is None:
        attrs["controller_parameters"] = controller.parameters_line()
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _parameter_coords(objs: tuple[Any, ...], taken: set[str]) -> dict[str, Any]:
    """Coordinates along ``run`` of every parameter of the per-run objects ``objs``."""
    from ..declare.fields import Kind

    cls = type(objs[0])
    out: dict[str, Any] = {}
    for p in cls.parameters():
        name = p.name if p.name not in taken else f"{cls.__name__}.{p.name}"
        attrs = {"units": p.unit, "long_name": p.doc or p.name}
        values = [getattr(o, p.name) for o in objs]
        if p.kind is Kind.CHOICE:
            out[name] = ("run", np.array([p.choice_name(v) for v in values]), {"long_name": p.doc or p.name})
        elif p.kind is Kind.FLAG:
            out[name] = ("run", np.array(values, dtype=bool), {"long_name": p.doc or p.name})
        elif p.kind is Kind.NUMBER:
            out[name] = ("run", np.array(values, dtype=np.float64), attrs)
        else:
            a = np.stack([np.asarray(v, dtype=np.float64) for v in values])
            out[name] = (("run", *(f"{p.name}_dim_{k}" for k in range(a.ndim - 1))), a, attrs)
        taken.add(name)
    return out


def to_dataframe(traj: Any) -> Any:
    """The finite rows as a long :class:`pandas.DataFrame` with the CSV's columns."""
    import pandas as pd

    df = pd.DataFrame(traj.table(), columns=list(traj.columns))
    df["run"] = df["run"].astype(np.int64)
    return df
