"""The JSON shapes of the web API: pydantic models of every request and response.

The request models of each system are built from its declaration (:func:`build_models`):
field names are the command-line option names with ``_`` (``--q-ref`` -> ``q_ref``); a field
left out (or ``null``) takes the declared default.  Numbers must be finite (``NaN`` and
``Infinity``, which Python's JSON reader accepts, are refused).  Unknown fields are refused, so
that a typo is an error naming the field rather than a silently ignored input.

Responses are batch first: ``series["q1"]`` is ``(B, T)``, ``metrics["overshoot"]`` is ``(B,)``,
also for one run.  Values that are not finite (the rows after a run stopped, an infinite
settling time) are ``null``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, create_model


def _not_a_flag(value: Any) -> Any:
    """A JSON boolean is not a number (pydantic would read ``true`` as 1)."""
    if isinstance(value, bool):
        raise ValueError("a number is required; got a boolean (true/false)")
    return value

#: A finite number (``NaN`` / ``Infinity`` and booleans refused).
Finite = Annotated[float, Field(allow_inf_nan=False), BeforeValidator(_not_a_flag)]
#: A finite number > 0.
PositiveFinite = Annotated[float, Field(gt=0, allow_inf_nan=False), BeforeValidator(_not_a_flag)]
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
# Requests: the integration options, and per system models built from its declaration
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


def _camel(name: str) -> str:
    return "".join(part[:1].upper() + part[1:] for part in name.replace("_", "-").split("-") if part) or "System"


def _edge_field(o: Any) -> tuple[Any, Any]:
    """The pydantic field of one edge option (None: the declared default)."""
    unit = f" [{o.unit}]" if o.unit else ""
    doc = f"{o.doc or o.label}{unit}; default {o.default!r}"
    if o.kind == "number":
        return Finite | None, Field(None, description=doc)
    if o.kind == "vector":
        return _vec(o.size, f"{o.doc or o.label}, {o.meaning}") | None, None
    if o.kind == "choice":
        return Literal[tuple(o.choices)] | None, Field(None, description=doc)  # type: ignore[misc]
    if o.kind == "flag":
        req = ", ".join(f"{k} {v}" for k, v in o.requires.items())
        return bool | None, Field(None, description=doc + (f" ({req} only)" if req else ""))
    return _ic(o.size, f"{o.label}: {o.meaning}") | None, None


@dataclass(frozen=True)
class SystemModels:
    """The request models of one system: its parameters, with the initial state, and the requests."""

    system: type[BaseModel]  #: plant and controller parameters (verify)
    params: type[BaseModel]  #: with the initial-condition fields (simulate, sweep)
    simulate: type[BaseModel]
    verify: type[BaseModel]
    sweep: type[BaseModel]


@dataclass(frozen=True)
class Models:
    """Every system's request models and the unions the API's routes take."""

    by_system: Mapping[str, SystemModels]
    simulate: Any
    verify: Any
    sweep: Any


def build_models(registry: Any) -> Models:
    """The request models of every system of ``registry``, from their declarations.

    Field names are the command-line option names with ``_``; a field left out (or null) takes
    the declared default; unknown fields are refused.
    """
    from ..declare.edge import edge_options

    out: dict[str, SystemModels] = {}
    for name, system in registry.systems.items():
        camel = _camel(name)
        opts = edge_options(system)
        own = {o.field: _edge_field(o) for o in opts if o.kind != "initial"}
        initial = {o.field: _edge_field(o) for o in opts if o.kind == "initial"}
        doc = system.title()
        sys_model = create_model(f"{camel}System", __base__=_Strict, __doc__=doc, **own)
        params = create_model(f"{camel}Params", __base__=sys_model, __doc__=f"{doc}, with the initial state",
                              **initial)
        tag = Literal[name]  # type: ignore[valid-type]
        simulate = create_model(f"{camel}Simulate", __base__=_Integration, system=(tag, ...),
                                params=(params, Field(default_factory=params)))
        verify = create_model(f"{camel}Verify", __base__=_Strict, system=(tag, ...),
                              params=(sys_model, Field(default_factory=sys_model)))
        sweep = create_model(f"{camel}Sweep", __base__=_Sweep, system=(tag, ...),
                             params=(params, Field(default_factory=params)))
        out[name] = SystemModels(system=sys_model, params=params, simulate=simulate, verify=verify, sweep=sweep)

    def union(kind: str) -> Any:
        models = [getattr(m, kind) for m in out.values()]
        if len(models) == 1:
            return models[0]
        return Annotated[Union[tuple(models)], Field(discriminator="system")]  # noqa: UP007 - a runtime union

    return Models(by_system=MappingProxyType(out), simulate=union("simulate"), verify=union("verify"),
                  sweep=union("sweep"))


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
        description="for the animation, from the plant's drawing: a planar chain {x1, y1, x2, y2, ...} of "
        "points from the origin (B, T) [m], or a body frame {R}, rotation matrices (B, T, 3, 3); null when "
        "the plant declares no drawing",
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
    conclusion: str = Field(description="globally asymptotically stable, asymptotically stable on {V <= c}, "
                            "asymptotically stable, stable or not shown")
    argument: str = Field(description="the textbook sentence for the conclusion: the theorem and each premise")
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
