"""From a validated request to lasalle objects, through the command line's own builders.

The web edge and the CLI turn the same option names into the same plant, controller, initial
state and solver: :func:`lasalle.cli.two_link_system` and its siblings, ``initial_states`` and
``_make_solver`` do the work, so that a request ``{"params": {"k1": 2}}`` and ``lasalle simulate
two-link --k1 2`` simulate the same loop.  Their :class:`~lasalle.cli.CliError` messages, which
name ``--options``, are re-worded to name the request field (``params.k1``).

This module holds no physics; the link-end and rotation-matrix geometry for the animations
comes from the plant's parameters and its kinematics' ``to_rotation_matrix``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import cli
from ..report import cases as C
from ..sim import Dopri5
from . import models as M

#: The request fields at the top level (the rest are under ``params``).
INTEGRATION_FIELDS = ("t_final", "solver", "dt", "rtol", "atol", "sample_period", "t_step")

#: Output points per run of Dopri5 without ``t_step`` (lasalle.simulate's default).
DOPRI5_DEFAULT_POINTS = 1001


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


# ---------------------------------------------------------------------------------------------
# CLI messages -> request fields
# ---------------------------------------------------------------------------------------------
_OPTION = re.compile(r"--(no-)?([a-z][a-z0-9]*(?:-[a-z0-9]+)*)")


def _field_of(option: str) -> str:
    """The request field of a CLI option name (``q-ref`` -> ``params.q_ref``, ``dt`` -> ``dt``)."""
    name = option.replace("-", "_")
    return name if name in INTEGRATION_FIELDS else f"params.{name}"


def translate(err: cli.CliError) -> InputError:
    """A CLI error as an :class:`InputError` naming request fields instead of options."""
    text = str(err)
    first = _OPTION.search(text)
    field = None if first is None else _field_of(first.group(2))
    if "needs --dt" in text:
        field = "dt"

    def sub(m: re.Match[str]) -> str:
        name = m.group(2).replace("-", "_")
        if m.group(1):  # --no-shadow
            return f"{name}=false"
        if name == "shadow":
            return f"{name}=true"
        return name

    text = _OPTION.sub(sub, text)
    return InputError(text, field)


def _text(values: Sequence[float] | None) -> str | None:
    """A vector as the CLI's option text (``repr`` round-trips every double)."""
    return None if values is None else " ".join(repr(float(v)) for v in values)


def _runs(values: Any) -> list[tuple[float, ...]] | None:
    """An initial-condition field (one vector, or one per run) as the CLI's repeated values."""
    if values is None:
        return None
    if values and isinstance(values[0], (list, tuple)):
        return [tuple(float(v) for v in row) for row in values]
    return [tuple(float(v) for v in values)]


# ---------------------------------------------------------------------------------------------
# The systems
# ---------------------------------------------------------------------------------------------
def _two_link(p: M.TwoLinkSystem) -> tuple[Any, Any]:
    return cli.two_link_system(_text(p.kp), p.k1, _text(p.q_ref), p.damping, p.m1, p.m2, p.l1, p.l2, p.g)


def _scalar_arm(p: M.ScalarArmSystem) -> tuple[Any, Any]:
    law = None if p.law is None else cli.BacksteppingLaw(p.law)
    return cli.scalar_arm_system(law, p.k, p.q_ref, p.p1, p.p3)


def _rigid_body(p: M.RigidBodySystem) -> tuple[Any, Any]:
    law = None if p.attitude_law is None else cli.AttitudeLaw(p.attitude_law)
    kin = None if p.kinematics is None else cli.KinematicsName(p.kinematics)
    return cli.rigid_body_system(p.k1, p.k2, law, kin, p.shadow, _text(p.j))


def _two_link_x0(p: M.TwoLinkParams) -> list[tuple[str, Any, tuple[float, ...]]]:
    return [("--q0", _runs(p.q0), C.TWO_LINK_Q0), ("--dq0", _runs(p.dq0), C.TWO_LINK_DQ0)]


def _scalar_arm_x0(p: M.ScalarArmParams) -> list[tuple[str, Any, tuple[float, ...]]]:
    return [
        ("--q0", _runs(p.q0), (C.SCALAR_ARM_Q0,)),
        ("--dq0", _runs(p.dq0), (C.SCALAR_ARM_DQ0,)),
        ("--xi0", _runs(p.xi0), (C.SCALAR_ARM_XI0,)),
    ]


def _rigid_body_x0(p: M.RigidBodyParams) -> list[tuple[str, Any, tuple[float, ...]]]:
    return [("--rho0", _runs(p.rho0), C.RIGID_BODY_RHO0), ("--omega0", _runs(p.omega0), C.RIGID_BODY_OMEGA0)]


def _two_link_geometry(plant: Any, x: NDArray[np.float64]) -> dict[str, Any]:
    """Link ends in the plane [m]: ``q1`` from the horizontal, ``q2`` relative to link 1."""
    q1, q2 = x[..., 0], x[..., 1]
    x1, y1 = plant.l1 * np.cos(q1), plant.l1 * np.sin(q1)
    x2, y2 = x1 + plant.l2 * np.cos(q1 + q2), y1 + plant.l2 * np.sin(q1 + q2)
    return {"x1": nulls(x1), "y1": nulls(y1), "x2": nulls(x2), "y2": nulls(y2)}


def _rigid_body_geometry(plant: Any, x: NDArray[np.float64]) -> dict[str, Any]:
    """Body-to-inertial rotation matrices ``(B, T, 3, 3)`` from the plant's attitude set."""
    rho = x[..., :3]
    ok = np.all(np.isfinite(rho), axis=-1)
    R = np.full((*rho.shape[:-1], 3, 3), np.nan)
    R[ok] = plant.kinematics.to_rotation_matrix(rho[ok])
    return {"R": nulls(R)}


@dataclass(frozen=True)
class SystemDef:
    """One system of the web edge: its models, builders and page controls."""

    title: str
    build: Callable[[Any], tuple[Any, Any]]
    initial: Callable[[Any], list[tuple[str, Any, tuple[float, ...]]]]
    geometry: Callable[[Any, NDArray[np.float64]], dict[str, Any]] | None
    specs: tuple[M.ParamSpec, ...]


def _spec(name: str, label: str, unit: str, group: str, default: Any, lo: float | None = None,
          hi: float | None = None, step: float | None = None, **kw: Any) -> M.ParamSpec:
    if isinstance(default, bool):
        kind, size = "bool", 1
    elif isinstance(default, str):
        kind, size = "choice", 1
    elif isinstance(default, (tuple, list)):
        kind, size, default = "vector", len(default), [float(v) for v in default]
    else:
        kind, size, default = "number", 1, float(default)
    return M.ParamSpec(name=name, label=label, unit=unit, group=group, kind=kind, size=size, default=default,
                       min=lo, max=hi, step=step, **kw)


_ARM, _ARMP = cli.PassivityArm(), cli.TwoLinkArm()
_BS, _SA = cli.BacksteppingScalarArm(), cli.ScalarArm()
_ATT, _RB = cli.PassivityAttitude(), cli.RigidBody()

SYSTEMS: Mapping[str, SystemDef] = MappingProxyType({
    "two-link": SystemDef(
        "Two-link arm, passivity control u = g(q) - Kp (q - q_ref) - k1 tanh(dq)",
        _two_link, _two_link_x0, _two_link_geometry,
        (
            _spec("kp", "Kp diag", "N m/rad", "controller", tuple(np.diag(_ARM.Kp)), 0.5, 60, 0.5,
                  components=["Kp11", "Kp22"]),
            _spec("k1", "k1", "N m", "controller", _ARM.k1, 0.05, 20, 0.05),
            _spec("q_ref", "q_ref", "rad", "controller", tuple(_ARM.q_ref), -3.14, 3.14, 0.01),
            _spec("q0", "q(0)", "rad", "initial", C.TWO_LINK_Q0, -3.14, 3.14, 0.01),
            _spec("dq0", "dq(0)", "rad/s", "initial", C.TWO_LINK_DQ0, -5, 5, 0.05),
            _spec("damping", "damping D", "N m s/rad", "plant", 0.0, 0, 5, 0.05),
            _spec("m1", "m1", "kg", "plant", _ARMP.m1, 0.1, 10, 0.1),
            _spec("m2", "m2", "kg", "plant", _ARMP.m2, 0.1, 10, 0.1),
            _spec("l1", "l1", "m", "plant", _ARMP.l1, 0.05, 2, 0.01),
            _spec("l2", "l2", "m", "plant", _ARMP.l2, 0.05, 2, 0.01),
            _spec("g", "g", "m/s^2", "plant", _ARMP.g, 0, 20, 0.01),
        ),
    ),
    "scalar-arm": SystemDef(
        "Scalar arm with an integrator, backstepping",
        _scalar_arm, _scalar_arm_x0, None,
        (
            _spec("law", "law", "", "controller", _BS.law.value, choices=[v.value for v in cli.BacksteppingLaw]),
            _spec("k", "k", "1/s", "controller", _BS.k, 0.05, 20, 0.05, requires={"law": "lyapunov"}),
            _spec("q_ref", "q_ref", "rad", "controller", _BS.q_ref, -3.14, 3.14, 0.01),
            _spec("q0", "q(0)", "rad", "initial", (C.SCALAR_ARM_Q0,), -3.14, 3.14, 0.01),
            _spec("dq0", "dq(0)", "rad/s", "initial", (C.SCALAR_ARM_DQ0,), -5, 5, 0.05),
            _spec("xi0", "xi(0)", "N m", "initial", (C.SCALAR_ARM_XI0,), -5, 5, 0.05),
            _spec("p1", "p1", "kg m^2", "plant", _SA.p1, 0.5, 10, 0.01),
            _spec("p3", "p3", "kg m^2", "plant", _SA.p3, 0, 1, 0.001),
        ),
    ),
    "rigid-body": SystemDef(
        "Rigid body, passivity attitude control",
        _rigid_body, _rigid_body_x0, _rigid_body_geometry,
        (
            _spec("k1", "k1", "N m", "controller", _ATT.k1, 0.05, 20, 0.05),
            _spec("k2", "k2", "N m", "controller", _ATT.k2, 0.1, 50, 0.1),
            _spec("attitude_law", "attitude law", "", "controller", _ATT.law.value,
                  choices=[v.value for v in cli.AttitudeLaw]),
            _spec("kinematics", "attitude parameters", "", "plant", _RB.kinematics.name,
                  choices=list(cli.KINEMATICS)),
            _spec("shadow", "MRP shadow set", "", "plant", True, requires={"kinematics": "mrp"}),
            _spec("rho0", "rho(0)", "-", "initial", C.RIGID_BODY_RHO0, -1, 1, 0.005),
            _spec("omega0", "omega(0)", "rad/s", "initial", C.RIGID_BODY_OMEGA0, -1, 1, 0.001),
            _spec("j", "J (row by row)", "kg m^2", "plant", tuple(_RB.J.ravel()), -5, 40, 0.05,
                  components=[f"J{i}{k}" for i in (1, 2, 3) for k in (1, 2, 3)]),
        ),
    ),
})


#: Units of what each system's plots show beyond its plant's states and inputs (which carry
#: their own, ``state_units`` / ``input_units``): V is an energy except the backstepping V1,
#: which adds rad^2, (rad/s)^2 and (N m)^2 halves; and the metrics that have a unit.
EXTRA_UNITS: Mapping[str, Mapping[str, str]] = MappingProxyType({
    "two-link": MappingProxyType({"V": "J", "peak_input": "N m", "input_energy": "N^2 m^2 s", "final_error": "rad"}),
    "scalar-arm": MappingProxyType({"V": "mixed", "peak_input": "N m/s", "input_energy": "N^2 m^2/s",
                                    "final_error": "rad"}),
    "rigid-body": MappingProxyType({"V": "J", "peak_input": "N m", "input_energy": "N^2 m^2 s", "final_error": "-"}),
})


def units(plant: Any, system: str) -> dict[str, str]:
    """Unit of every CSV column of ``plant`` and of the dimensional metrics of ``system``."""
    return {**dict(zip(plant.state_names, plant.state_units)), **dict(zip(plant.input_names, plant.input_units)),
            **EXTRA_UNITS[system]}


def system_info() -> list[M.SystemInfo]:
    """The systems, their CSV columns, default horizon and controls."""
    out = []
    for name, d in SYSTEMS.items():
        plant, _ = d.build(M.SYSTEM_MODELS[name]())
        columns = [*plant.state_names, *plant.input_names, "V"]
        out.append(M.SystemInfo(name=name, title=d.title, columns=columns, states=list(plant.state_names),
                                inputs=list(plant.input_names), t_final=C.T_FINAL[name],
                                params=list(d.specs), units=units(plant, name)))
    return out


# ---------------------------------------------------------------------------------------------
# Requests -> objects
# ---------------------------------------------------------------------------------------------
def build_system(system: str, params: Any) -> tuple[Any, Any]:
    """The plant and controller of ``params`` (a ``*System`` or ``*Params`` model).

    Raises
    ------
    InputError
        Naming the field of an invalid value.
    """
    try:
        return SYSTEMS[system].build(params)
    except cli.CliError as e:
        raise translate(e) from None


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


def setup(req: Any, limits: Limits, *, max_runs: int | None = None, max_points: int | None = None) -> Setup:
    """Resolve a simulate (or sweep) request into lasalle objects, checking the limits.

    Raises
    ------
    InputError
        For a value the CLI would refuse, naming the request field.
    LimitError
        When the request asks for more runs, points or steps than ``limits`` allow.
    """
    system = req.system
    plant, controller = build_system(system, req.params)
    try:
        x0 = cli.initial_states(SYSTEMS[system].initial(req.params))
        t_final = C.T_FINAL[system] if req.t_final is None else float(req.t_final)
        common = cli._Common(Path("-"), None, t_final, None if req.solver is None else cli.SolverName(req.solver),
                             req.dt, req.rtol, req.atol, req.sample_period, req.t_step)
        solver = cli._make_solver(common, t_final)
        for name in ("sample_period", "t_step"):
            value = getattr(req, name)
            cli._check_positive(f"--{name.replace('_', '-')}", value, "s")
            cli._check_at_most_t_final(f"--{name.replace('_', '-')}", value, t_final)
    except cli.CliError as e:
        raise translate(e) from None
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
    try:
        t_eval = cli._t_eval(common, t_final)
    except cli.CliError as e:
        raise translate(e) from None
    if t_eval is not None:
        points = int(t_eval.shape[0])
    return Setup(system=system, plant=plant, controller=controller, x0=x0, t_final=t_final, solver=solver,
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


def sweep_value(params: Any, axis: M.SweepAxis, value: float, where: str) -> Any:
    """``params`` with the axis's field (or its component) set to ``value``.

    Raises
    ------
    InputError
        If the field is not a numeric parameter of the system, or ``index`` does not fit it.
    """
    specs = {s.name: s for s in SYSTEMS[_system_of(params)].specs}
    spec = specs.get(axis.name)
    numeric = [s.name for s in specs.values() if s.kind in ("number", "vector")]
    if spec is None or spec.kind not in ("number", "vector"):
        raise InputError(f"{where}.name must be a numeric parameter of this system, one of "
                         f"{', '.join(numeric)}; got {axis.name!r}", f"{where}.name")
    if spec.kind == "number":
        if axis.index is not None:
            raise InputError(f"{where}.index applies to vector parameters; {axis.name} is a number; "
                             f"got index {axis.index}", f"{where}.index")
        return params.model_copy(update={axis.name: float(value)})
    if axis.index is None or axis.index >= spec.size:
        raise InputError(f"{where}.index must be 0 to {spec.size - 1} for {axis.name} ({spec.size} numbers); "
                         f"got {axis.index}", f"{where}.index")
    current = getattr(params, axis.name)
    if current is not None and current and isinstance(current[0], list):
        raise InputError(f"params.{axis.name} must be one vector in a gain map (one run a cell); got "
                         f"{len(current)} vectors", f"params.{axis.name}")
    vec = list(spec.default) if current is None else list(current)
    vec[axis.index] = float(value)
    return params.model_copy(update={axis.name: vec})


def _system_of(params: Any) -> str:
    for name, cls in M.SYSTEM_MODELS.items():
        if isinstance(params, cls):
            return name
    raise TypeError(f"not a parameter model: {type(params).__name__}")
