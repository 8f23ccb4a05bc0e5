"""The JSON shapes of the web API: pydantic models of every request and response.

Field names are the command-line option names with ``_`` (``--q-ref`` -> ``q_ref``); a field
left out (or ``null``) takes the CLI's default.  Numbers must be finite (``NaN`` and
``Infinity``, which Python's JSON reader accepts, are refused).  Unknown fields are refused, so
that a typo is an error naming the field rather than a silently ignored input.

Responses are batch first: ``series["q1"]`` is ``(B, T)``, ``metrics["overshoot"]`` is ``(B,)``,
also for one run.  Values that are not finite (the rows after a run stopped, an infinite
settling time) are ``null``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

#: A finite number (``NaN`` / ``Infinity`` refused).
Finite = Annotated[float, Field(allow_inf_nan=False)]
#: A finite number > 0.
PositiveFinite = Annotated[float, Field(gt=0, allow_inf_nan=False)]
#: A JSON number or null (null where the value is not finite).
MaybeFloat = float | None


def _vec(n: int, meaning: str) -> Any:
    return Annotated[list[Finite], Field(min_length=n, max_length=n, description=meaning)]


def _ic(n: int, meaning: str) -> Any:
    """An initial-condition field: one vector (every run) or one vector per run."""
    one = Annotated[list[Finite], Field(min_length=n, max_length=n)]
    return Annotated[
        one | Annotated[list[one], Field(min_length=1)],
        Field(union_mode="left_to_right", description=f"{meaning}; one vector, or a list of them (one run each)"),
    ]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# ---------------------------------------------------------------------------------------------
# System parameters (plant and controller), then with the initial state
# ---------------------------------------------------------------------------------------------
class TwoLinkSystem(_Strict):
    """Two-link arm under ``u = g(q) - Kp (q - q_ref) - k1 tanh(dq)``."""

    kp: _vec(2, "diagonal of Kp, Kp11 Kp22 [N m/rad]") | None = None
    k1: Finite | None = Field(None, description="damping-injection gain on tanh(dq) [N m]")
    q_ref: _vec(2, "set point q1 q2 [rad]") | None = None
    damping: Finite | None = Field(None, description="viscous joint damping D, times I [N m s/rad]")
    m1: Finite | None = Field(None, description="mass at the end of link 1 [kg]")
    m2: Finite | None = Field(None, description="mass at the end of link 2 [kg]")
    l1: Finite | None = Field(None, description="length of link 1 [m]")
    l2: Finite | None = Field(None, description="length of link 2 [m]")
    g: Finite | None = Field(None, description="gravity [m/s^2]")


class TwoLinkParams(TwoLinkSystem):
    """Two-link arm parameters with the initial state."""

    q0: _ic(2, "joint angles q(0) [rad]") | None = None
    dq0: _ic(2, "joint rates dq(0) [rad/s]") | None = None


class ScalarArmSystem(_Strict):
    """Scalar arm with an integrator under backstepping."""

    law: Literal["report", "lyapunov"] | None = Field(None, description="torque-rate law")
    k: Finite | None = Field(None, description="gain on z = xi - k0 of law lyapunov [1/s]")
    q_ref: Finite | None = Field(None, description="set point [rad]")
    p1: Finite | None = Field(None, description="inertia coefficient p1 [kg m^2]")
    p3: Finite | None = Field(None, description="inertia coefficient p3 [kg m^2]")


class ScalarArmParams(ScalarArmSystem):
    """Scalar arm parameters with the initial state."""

    q0: _ic(1, "angle q(0) [rad]") | None = None
    dq0: _ic(1, "rate dq(0) [rad/s]") | None = None
    xi0: _ic(1, "actuator torque xi(0) [N m]") | None = None


class RigidBodySystem(_Strict):
    """Rigid-body attitude under passivity feedback."""

    k1: Finite | None = Field(None, description="weight of W = k1 ln(1 + rho^T rho) [N m]")
    k2: Finite | None = Field(None, description="rate-damping gain on tanh(omega) [N m]")
    attitude_law: Literal["derived", "report-closed-form"] | None = Field(None, description="feedback law")
    kinematics: Literal["report", "gibbs", "mrp"] | None = Field(None, description="attitude parameter set")
    shadow: bool | None = Field(None, description="MRP shadow-set switching (kinematics mrp only)")
    j: _vec(9, "inertia J, row by row [kg m^2]") | None = None


#: The plant-and-controller model of each system.
SYSTEM_MODELS = {"two-link": TwoLinkSystem, "scalar-arm": ScalarArmSystem, "rigid-body": RigidBodySystem}


class RigidBodyParams(RigidBodySystem):
    """Rigid-body parameters with the initial state."""

    rho0: _ic(3, "attitude parameters rho(0) [-]") | None = None
    omega0: _ic(3, "body rate omega(0) [rad/s]") | None = None


# ---------------------------------------------------------------------------------------------
# Requests
# ---------------------------------------------------------------------------------------------
class _Integration(_Strict):
    """The options every system shares (``lasalle simulate``'s integration options)."""

    t_final: PositiveFinite | None = Field(None, description="end time [s] (default per system, as in the CLI)")
    solver: Literal["euler", "rk4", "dopri5"] | None = Field(None, description="integrator (default dopri5)")
    dt: Finite | None = Field(None, description="fixed step of euler / rk4 [s] (required for them)")
    rtol: Finite | None = Field(None, description="dopri5 relative tolerance")
    atol: Finite | None = Field(None, description="dopri5 absolute tolerance")
    sample_period: Finite | None = Field(None, description="digital controller period, zero-order hold [s]")
    t_step: Finite | None = Field(None, description="output spacing [s]")


class TwoLinkSimulate(_Integration):
    system: Literal["two-link"]
    params: TwoLinkParams = Field(default_factory=TwoLinkParams)


class ScalarArmSimulate(_Integration):
    system: Literal["scalar-arm"]
    params: ScalarArmParams = Field(default_factory=ScalarArmParams)


class RigidBodySimulate(_Integration):
    system: Literal["rigid-body"]
    params: RigidBodyParams = Field(default_factory=RigidBodyParams)


SimulateRequest = Annotated[
    TwoLinkSimulate | ScalarArmSimulate | RigidBodySimulate, Field(discriminator="system")
]

#: The simulate request model of each system.
SIMULATE_MODELS = {"two-link": TwoLinkSimulate, "scalar-arm": ScalarArmSimulate, "rigid-body": RigidBodySimulate}


class TwoLinkVerify(_Strict):
    system: Literal["two-link"]
    params: TwoLinkSystem = Field(default_factory=TwoLinkSystem)


class ScalarArmVerify(_Strict):
    system: Literal["scalar-arm"]
    params: ScalarArmSystem = Field(default_factory=ScalarArmSystem)


class RigidBodyVerify(_Strict):
    system: Literal["rigid-body"]
    params: RigidBodySystem = Field(default_factory=RigidBodySystem)


VerifyRequest = Annotated[TwoLinkVerify | ScalarArmVerify | RigidBodyVerify, Field(discriminator="system")]


class SweepAxis(_Strict):
    """One axis of a gain map: a numeric parameter (a component of a vector one) and its values."""

    name: str = Field(description="a numeric field of params, e.g. k1 or kp")
    index: Annotated[int, Field(ge=0)] | None = Field(
        None, description="component of a vector parameter (kp: 0 is Kp11); null for a scalar one"
    )
    values: Annotated[list[Finite], Field(min_length=1, description="the values, in order")]


class _Sweep(_Integration):
    x: SweepAxis
    y: SweepAxis


class TwoLinkSweep(_Sweep):
    system: Literal["two-link"]
    params: TwoLinkParams = Field(default_factory=TwoLinkParams)


class ScalarArmSweep(_Sweep):
    system: Literal["scalar-arm"]
    params: ScalarArmParams = Field(default_factory=ScalarArmParams)


class RigidBodySweep(_Sweep):
    system: Literal["rigid-body"]
    params: RigidBodyParams = Field(default_factory=RigidBodyParams)


SweepRequest = Annotated[TwoLinkSweep | ScalarArmSweep | RigidBodySweep, Field(discriminator="system")]


# ---------------------------------------------------------------------------------------------
# Responses
# ---------------------------------------------------------------------------------------------
class Metrics(BaseModel):
    """:mod:`lasalle.metrics` of each run, ``(B,)``.

    ``null`` for an infinite settling time (not settled, or the run stopped), and for every
    metric of a run without a single finite sample (its initial state or input overflows).
    """

    settling_time: list[MaybeFloat] = Field(description="2 % settling time [s]; null: not settled")
    overshoot: list[MaybeFloat] = Field(description="largest relative excursion past the set point [-]")
    peak_input: list[MaybeFloat] = Field(description="max_t |u(t)| (Euclidean) in the input's unit")
    chattering_index: list[MaybeFloat] = Field(description="sign changes of du per sample [-]")
    final_error: list[MaybeFloat] = Field(description="distance to the set point at the last valid sample")
    input_energy: list[MaybeFloat] = Field(description="int |u|^2 dt")


class SimulateResponse(BaseModel):
    """One batch of runs, sampled at the shared times ``t``."""

    system: str
    solver: str = Field(description="the integrator and its step or tolerances")
    sample_period: MaybeFloat
    t: list[float] = Field(description="output times (T,) [s]")
    columns: list[str] = Field(description="series names in CSV order: the states, the inputs, V")
    series: dict[str, list[list[MaybeFloat]]] = Field(description="each column (B, T); null after a run stopped")
    metrics: Metrics
    status: list[str] = Field(description="per run: ok, diverged, step_size_too_small or max_steps")
    status_text: list[str] = Field(description="per run, e.g. 'diverged at t = 3.2 s'")
    t_end: list[float] = Field(description="time each run reached [s]")
    geometry: dict[str, Any] | None = Field(
        None,
        description="for the animation: two-link {x1, y1, x2, y2} link ends (B, T) [m]; rigid-body "
        "{R} body-to-inertial rotation matrices (B, T, 3, 3); null for the scalar arm",
    )


class CounterexampleOut(BaseModel):
    x: list[float]
    V_dot: float
    V: float


class VerifyResponse(BaseModel):
    """The certificate's verdict and its main evidence; ``certificate`` is its full JSON."""

    system: str
    verdict: Literal["proven", "refuted", "unknown"]
    V: str
    V_dot: str
    counterexample: CounterexampleOut | None
    cached: bool = Field(description="true when served from the app's certificate cache")
    certificate: dict[str, Any] = Field(description="Certificate.to_json() (docs/verify.md)")


class SweepAxisOut(BaseModel):
    name: str
    index: int | None
    values: list[float]


class SweepResponse(BaseModel):
    """Metrics on the grid: ``metrics[name][i][j]`` at ``y.values[i]``, ``x.values[j]``."""

    system: str
    x: SweepAxisOut
    y: SweepAxisOut
    metrics: dict[str, list[list[MaybeFloat]]]
    status: list[list[str]]


class ParamSpec(BaseModel):
    """One input of a system, for building the page's controls."""

    name: str
    label: str
    unit: str
    group: Literal["controller", "plant", "initial"]
    kind: Literal["number", "vector", "choice", "bool"]
    size: int = Field(description="count of numbers (1 for number, choice and bool)")
    default: Any
    min: float | None = Field(None, description="slider range (a hint, not a limit)")
    max: float | None = None
    step: float | None = None
    choices: list[str] | None = None
    components: list[str] | None = Field(None, description="labels of a vector's numbers")
    requires: dict[str, str] | None = Field(None, description="applies only where these fields take these values")


class SystemInfo(BaseModel):
    name: str
    title: str
    columns: list[str] = Field(description="the CSV columns after run, t: states, inputs, V")
    states: list[str]
    inputs: list[str]
    t_final: float = Field(description="default end time [s]")
    params: list[ParamSpec]
    units: dict[str, str] = Field(
        default_factory=dict,
        description="unit of every CSV column and of the metrics peak_input, input_energy, final_error",
    )


class LimitsOut(BaseModel):
    max_runs: int
    max_points: int
    max_steps: int
    max_sweep_cells: int
    wall_time_s: float
    verify_wall_time_s: float
    concurrent_simulations: int
    concurrent_verifications: int


class SystemsResponse(BaseModel):
    systems: list[SystemInfo]
    limits: LimitsOut
    solver_defaults: dict[str, float]


class ErrorResponse(BaseModel):
    """Every 4xx: ``error`` is one line; ``field`` the request field it is about, if one."""

    error: str
    field: str | None = None
    detail: list[dict[str, Any]] | None = Field(None, description="every validation error, for 422")
