"""From a validated request to lasalle objects, through the declarations' own edge.

The web edge and the command line turn the same field names into the same plant, controller,
initial state and solver: :mod:`lasalle.declare.edge` does the work for both, so that a request
``{"params": {"k1": 2}}`` and ``lasalle simulate two-link --k1 2`` simulate the same loop.  Its
errors carry the field they are about, named here as request fields (``params.k1``).

This module holds no physics and names no system: the animation geometry comes from each
plant's own ``drawing`` (if it declares one), the controls of the page from the declarations.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..declare import edge as E
from ..declare.registry import Registry, System
from ..sim import Dopri5
from . import models as M

#: The request fields at the top level (the rest are under ``params``).
INTEGRATION_FIELDS = ("t_final", "solver", "dt", "rtol", "atol", "sample_period", "t_step")

#: Output points per run of Dopri5 without ``t_step`` (lasalle.simulate's default).
DOPRI5_DEFAULT_POINTS = 1001

NAMER = E.FieldNamer()


class InputError(Exception):
    """A request the validators let through but the system refuses: HTTP 422.

    Attributes
    ----------
    field : str or None
        The request field it is about (``params.k1``, ``dt``), when one is known.
    """

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


class LimitError(InputError):
    """A request over one of the server's limits: HTTP 413."""


def _request_field(field: str | None) -> str | None:
    if field is None:
        return None
    return field if field in INTEGRATION_FIELDS else f"params.{field}"


def from_edge(e: E.EdgeError) -> InputError:
    """An edge error as an :class:`InputError` naming the request field."""
    return InputError(str(e), _request_field(e.field))


@dataclass(frozen=True, kw_only=True)
class Setup:
    """Everything :func:`lasalle.simulate` needs for one request."""

    system: str
    plant: Any
    controller: Any
    x0: NDArray[np.float64]  # (B, n)
    t_final: float  # [s]
    solver: Any
    t_eval: NDArray[np.float64] | None  # (T,) [s]
    sample_period: float | None  # [s]
    points: int  # T, output samples per run


def _values(params: Any) -> dict[str, Any]:
    """A request's ``params`` model as edge values (None: not given)."""
    return {k: v for k, v in params.model_dump().items() if v is not None}


def build_system(system: System, params: Any) -> tuple[Any, Any]:
    """The plant and controller of ``params`` (a system or params model).

    Raises
    ------
    InputError
        Naming the field of an invalid value.
    """
    try:
        return E.build(system, {k: v for k, v in _values(params).items() if not _initial(system, k)}, NAMER)
    except E.EdgeError as e:
        raise from_edge(e) from None


def _initial(system: System, field: str) -> bool:
    return any(o.field == field and o.kind == "initial" for o in E.edge_options(system))


def initial_states(system: System, params: Any) -> NDArray[np.float64]:
    """``x0 (B, n)`` of the initial-condition fields of ``params``.

    Raises
    ------
    InputError
        Naming the field.
    """
    try:
        return E.initial_states(system, _values(params), NAMER)
    except E.EdgeError as e:
        raise from_edge(e) from None


def spec(o: E.EdgeOption) -> M.ParamSpec:
    """The page's control of one edge option."""
    kind = {"number": "number", "vector": "vector", "choice": "choice", "flag": "bool", "initial": "vector"}[o.kind]
    lo, hi = o.soft if o.soft is not None else (None, None)
    return M.ParamSpec(
        name=o.field, label=o.label, unit=o.unit if o.unit != "" else "", group=o.group, kind=kind, size=o.size,
        default=o.default, min=lo, max=hi, step=o.step, choices=list(o.choices) if o.choices else None,
        components=list(o.components) if o.components else None,
        requires={k: str(v) for k, v in o.requires.items()} or None,
    )


def units(system: System) -> dict[str, str]:
    """Unit of every CSV column and of the dimensional metrics of ``system``."""
    plant_cls = system.plant
    out = {**dict(zip(plant_cls.state_names, plant_cls.state_units)),
           **dict(zip(plant_cls.input_names, plant_cls.input_units)), "V": system.controller.storage_unit}
    u = plant_cls.input_units
    common = u[0] if all(x == u[0] for x in u) else "mixed"
    out["peak_input"] = common
    out["input_energy"] = f"({common})^2 s" if common != "mixed" else "mixed"
    plant, ctrl = system.defaults()
    refs = list(ctrl.set_point_values(plant))
    su = {plant_cls.state_units[plant_cls.state_names.index(s)] for s in refs}
    out["final_error"] = su.pop() if len(su) == 1 else ("mixed" if su else "-")
    return out


def system_info(registry: Registry) -> list[M.SystemInfo]:
    """The systems, their CSV columns, default horizon and controls."""
    out = []
    for name, system in registry.systems.items():
        plant_cls = system.plant
        columns = [*plant_cls.state_names, *plant_cls.input_names, "V"]
        out.append(M.SystemInfo(name=name, title=system.title(), columns=columns, states=list(plant_cls.state_names),
                                inputs=list(plant_cls.input_names), t_final=system.t_final,
                                params=[spec(o) for o in E.edge_options(system)], units=units(system)))
    return out


@dataclass(frozen=True)
class Limits:
    """What one request may ask for.

    Attributes
    ----------
    max_runs : int
        Runs of one ``/api/simulate`` request.
    max_points : int
        Output samples of one ``/api/simulate`` request, runs times points per run.
    max_sweep_points : int
        Output samples of one gain map, cells times points per run (it answers only metrics).
    max_steps : int
        Integration steps per run (Dopri5's ``max_steps``; fixed-step and sample counts are
        checked before running).
    max_sweep_cells : int
        Cells of one gain map.
    wall_time_s : float
        Seconds a simulation or gain map may run before the server answers 413.
    verify_wall_time_s : float
        The same for a certificate (symbolic, 1-5 s).
    concurrent_simulations, concurrent_verifications : int
        Requests computed at once; one more is answered 429 at once.
    verify_cache_size : int
        Certificates kept (least recently used dropped).
    max_body_bytes : int
        Largest request body.
    """

    max_runs: int = 16
    max_points: int = 50_000
    max_sweep_points: int = 200_000
    max_steps: int = 200_000
    max_sweep_cells: int = 64
    wall_time_s: float = 10.0
    verify_wall_time_s: float = 30.0
    concurrent_simulations: int = 2
    concurrent_verifications: int = 1
    verify_cache_size: int = 128
    max_body_bytes: int = 1_000_000

    def __post_init__(self) -> None:
        for name in ("max_runs", "max_points", "max_sweep_points", "max_steps", "max_sweep_cells", "concurrent_simulations",
                     "concurrent_verifications", "verify_cache_size", "max_body_bytes"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"Limits.{name} must be a positive integer; got {v!r}")
        for name in ("wall_time_s", "verify_wall_time_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"Limits.{name} must be a finite number of seconds > 0; got {v!r}")


def _count_points(req: Any, t_final: float, solver: Any) -> int:
    """Output samples per run that ``simulate`` will return (before it runs)."""
    if req.t_step is not None:
        return math.floor(t_final / req.t_step * (1.0 + 1e-12)) + 2
    if isinstance(solver, Dopri5):
        return DOPRI5_DEFAULT_POINTS
    return math.ceil(t_final / solver.dt * (1.0 - 1e-12)) + 1


def setup(system: System, req: Any, limits: Limits, *, max_runs: int | None = None,
          max_points: int | None = None) -> Setup:
    """Resolve a simulate (or sweep) request into lasalle objects, checking the limits.

    Raises
    ------
    InputError
        For a value the system refuses, naming the request field.
    LimitError
        When the request asks for more runs, points or steps than ``limits`` allow.
    """
    plant, controller = build_system(system, req.params)
    x0 = initial_states(system, req.params)
    t_final = system.t_final if req.t_final is None else float(req.t_final)
    try:
        setting = E.integration(t_final=t_final, solver=req.solver, dt=req.dt, rtol=req.rtol, atol=req.atol,
                                sample_period=req.sample_period, t_step=None, namer=NAMER)
        E.check_period(NAMER, "t_step", req.t_step, t_final)
    except E.EdgeError as e:
        raise from_edge(e) from None
    solver = setting.solver
    max_runs = limits.max_runs if max_runs is None else max_runs
    max_points = limits.max_points if max_points is None else max_points
    if x0.shape[0] > max_runs:
        raise LimitError(f"the initial-condition fields of params ask for {x0.shape[0]} runs; the server "
                         f"allows at most {max_runs} a request", "params")
    if not isinstance(solver, Dopri5):
        steps = t_final / solver.dt
        if steps > limits.max_steps:
            raise LimitError(
                f"t_final / dt = {t_final:g} / {solver.dt:g} = {steps:.4g} steps per run; the server allows "
                f"at most {limits.max_steps} (use a larger dt or a shorter t_final)", "dt")
    else:
        solver = replace(solver, max_steps=min(solver.max_steps, limits.max_steps))
    if req.sample_period is not None and t_final / req.sample_period > limits.max_steps:
        raise LimitError(
            f"t_final / sample_period = {t_final / req.sample_period:.4g} controller samples per run; the "
            f"server allows at most {limits.max_steps} (use a larger sample_period)", "sample_period")
    points = _count_points(req, t_final, solver)
    if points * x0.shape[0] > max_points:
        field = "t_step" if req.t_step is not None else ("dt" if not isinstance(solver, Dopri5) else "params")
        fix = "fewer runs in params" if field == "params" else f"a larger {field}"
        raise LimitError(
            f"this request asks for {x0.shape[0]} run(s) x {points} output points = {points * x0.shape[0]} "
            f"samples; the server allows at most {max_points} (use {fix})", field)
    t_eval = None
    if req.t_step is not None:
        try:
            t_eval = E.integration(t_final=t_final, solver=req.solver, dt=req.dt, rtol=req.rtol, atol=req.atol,
                                   sample_period=None, t_step=req.t_step, namer=NAMER).t_eval
        except E.EdgeError as e:
            raise from_edge(e) from None
        assert t_eval is not None
        points = int(t_eval.shape[0])
    return Setup(system=system.name, plant=plant, controller=controller, x0=x0, t_final=t_final, solver=solver,
                 t_eval=t_eval, sample_period=req.sample_period, points=points)


# ---------------------------------------------------------------------------------------------
# Results -> JSON
# ---------------------------------------------------------------------------------------------
def nulls(a: Any) -> Any:
    """``a`` as nested lists of floats with ``None`` where it is not finite."""
    a = np.asarray(a, dtype=np.float64)
    if np.all(np.isfinite(a)):
        return a.tolist()
    obj = a.astype(object)
    obj[~np.isfinite(a)] = None
    return obj.tolist()


def geometry(plant: Any, x: NDArray[np.float64]) -> dict[str, Any] | None:
    """The animation geometry of the plant's own ``drawing`` (None when it declares none)."""
    draw = getattr(plant, "drawing", None)
    if draw is None:
        return None
    out = draw(x)
    if out is None:
        return None
    return {k: (v if isinstance(v, str) else nulls(v)) for k, v in out.items()}


def sweep_value(system: System, params: Any, axis: M.SweepAxis, value: float, where: str) -> Any:
    """``params`` with the axis's field (or its component) set to ``value``.

    Raises
    ------
    InputError
        If the field is not a numeric parameter of the system, or ``index`` does not fit it.
    """
    opts: Mapping[str, E.EdgeOption] = {o.field: o for o in E.edge_options(system)}
    o = opts.get(axis.name)
    numeric = [name for name, q in opts.items() if q.kind in ("number", "vector", "initial")]
    if o is None or o.kind not in ("number", "vector", "initial"):
        raise InputError(f"{where}.name must be a numeric parameter of this system, one of "
                         f"{', '.join(numeric)}; got {axis.name!r}", f"{where}.name")
    if o.kind == "number":
        if axis.index is not None:
            raise InputError(f"{where}.index applies to vector parameters; {axis.name} is a number; "
                             f"got index {axis.index}", f"{where}.index")
        return params.model_copy(update={axis.name: float(value)})
    if axis.index is None or axis.index >= o.size:
        raise InputError(f"{where}.index must be 0 to {o.size - 1} for {axis.name} ({o.size} numbers); "
                         f"got {axis.index}", f"{where}.index")
    current = getattr(params, axis.name)
    if current is not None and current and isinstance(current[0], list):
        raise InputError(f"params.{axis.name} must be one vector in a gain map (one run a cell); got "
                         f"{len(current)} vectors", f"params.{axis.name}")
    vec = list(o.default) if current is None else list(current)
    vec[axis.index] = float(value)
    return params.model_copy(update={axis.name: vec})
