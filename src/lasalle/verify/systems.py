"""The closed loop of any declared system as SymPy expressions, from the formulas the simulator compiles.

For a plant and a controller, the state symbols follow the declared order; the parameters are
the declarations' own values as exact rationals (``0.242 -> 121/500``; choice codes stay
integers, so that the formulas' ``if`` branches work), and the controller's scalar gains
declared ``gt=0`` become positive symbols when their value is positive, so that a proof holds
for every positive gain.  Then

* ``u`` is the controller's ``control`` formula (or a custom ``control`` formula),
* ``f(x)`` the plant's ``f`` with that ``u``,
* ``V`` the controller's ``storage``,

all through :func:`lasalle.verify._sym.symbolic`, with no formula written twice.  What else the
declaration says becomes evidence: a change of coordinates (``coordinates``), the passivity of
the law without its damping injection (``damping`` and ``output``), the skew-symmetry of
``Mdot - 2C`` (``inertia``, ``coriolis``, ``positions``, ``velocities``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from ..sim.simulate import check_system
from ._sym import exact, symbolic
from .certificate import Box, Evidence

#: Half-width of the search box for a state declared without a range.
DEFAULT_HALF_WIDTH = 1.0


@dataclass(frozen=True)
class CoordinateChange:
    """Prove in coordinates where state ``old`` is replaced by ``expr`` of a new symbol ``new``."""

    new: sp.Symbol
    old: sp.Symbol
    expr: sp.Expr  #: ``old`` written in the new coordinates
    inverse: sp.Expr  #: ``new`` written in the original states
    meaning: str


@dataclass(frozen=True)
class Passivity:
    """The storage rate with the damping injection removed and a free input ``nu`` added."""

    nu: tuple[sp.Symbol, ...]
    y: tuple[sp.Expr, ...]
    V_dot: sp.Expr  #: dV/dt along the loop with u = (law with damping gain 0) + nu
    meaning: str


@dataclass(frozen=True, kw_only=True)
class ClosedLoop:
    """A closed loop ``x_dot = f(x)`` with its storage function ``V``, symbolically."""

    system: str
    states: tuple[sp.Symbol, ...]
    f: tuple[sp.Expr, ...]
    V: sp.Expr
    gains: Mapping[sp.Symbol, float]
    equilibrium: tuple[float, ...]
    box: Box
    slice: tuple[int, int]  #: two state indices for the figure of the region estimate
    coordinates: tuple[CoordinateChange, ...] = ()
    passivity: Passivity | None = None
    evidence: tuple[Evidence, ...] = field(default=())
    #: ``x*`` exactly, from the controller's ``equilibrium`` formula on SymPy (``4/5 + 981
    #: sin(4/5)/20000``), or the set points as rationals; gains as symbols.
    equilibrium_exact: tuple[sp.Expr, ...] = ()

    @property
    def V_dot(self) -> sp.Expr:
        """``grad V . f``, unsimplified."""
        return sp.Add(*[sp.diff(self.V, x) * fx for x, fx in zip(self.states, self.f)])


def _tuple(u: Any) -> tuple[Any, ...]:
    return tuple(u) if isinstance(u, (tuple, list)) else (u,)


def system_name(plant: Any, controller: Any) -> str:
    """The name a certificate carries: the controller's ``name``, else ``Plant/Controller``."""
    return type(controller).name or f"{type(plant).__name__}/{type(controller).__name__}"


def closed_loop(plant: Any, controller: Any, *, control: Callable[..., Any] | None = None) -> ClosedLoop:
    """The symbolic closed loop of ``plant`` under ``controller``.

    Parameters
    ----------
    plant, controller
        A declared plant and a controller designed for it.
    control : formula, optional
        A law replacing the controller's, with the signature of its ``control`` formula,
        ``control(p, c, x) -> (u1, ...)``: a plain function written with ``np.`` calls (e.g. a
        mutated law for a test).  V stays the controller's.

    Raises
    ------
    IncompatibleSystemError
        If the objects are not declarations, or the plant is not the controller's.
    """
    check_system(plant, controller, "verify")
    plant_cls, ctrl_cls = type(plant), type(controller)
    formulas = ctrl_cls.formulas_for(plant_cls)
    names = plant_cls.state_names
    x = tuple(sp.Symbol(n, real=True) for n in names)
    gains: dict[sp.Symbol, float] = {}
    P = plant.symbolic_values()
    C = controller.symbolic_values(gains)
    law = symbolic(control if control is not None else formulas["control"])
    dynamics = symbolic(plant_cls.formula("f"))
    u = _tuple(law(P, C, x))
    f = _tuple(dynamics(P, x, u))
    V = sp.sympify(symbolic(formulas["storage"])(P, C, x))
    equilibrium = tuple(float(v) for v in controller.equilibrium_state(plant))
    eq_formula = formulas.get("equilibrium")
    if eq_formula is not None:
        star = _tuple(symbolic(eq_formula)(P, C))
        star = tuple(sp.sympify(v) for v in star)
    else:
        star = tuple(exact(v) for v in equilibrium)
    half = [(s.range[1] - s.range[0]) / 2.0 if s.range is not None else DEFAULT_HALF_WIDTH for s in plant_cls.states]
    box = Box.around(names, equilibrium, half)
    evidence: list[Evidence] = []
    if plant_cls.formula("inertia") is not None and plant_cls.positions:
        evidence.append(_skew_symmetry(plant_cls, P, x))
    return ClosedLoop(
        system=system_name(plant, controller), states=x, f=f, V=V, gains=gains, equilibrium=equilibrium, box=box,
        slice=_slice(plant_cls, ctrl_cls), coordinates=_coordinates(formulas.get("coordinates"), P, C, x),
        passivity=_passivity(ctrl_cls, plant_cls, law, dynamics, P, C, x, V), evidence=tuple(evidence),
        equilibrium_exact=star,
    )


def _slice(plant_cls: type, ctrl_cls: type) -> tuple[int, int]:
    chosen = getattr(ctrl_cls, "region_slice", None)
    names = plant_cls.state_names
    if chosen:
        return names.index(chosen[0]), names.index(chosen[1])
    groups = plant_cls.state_groups()
    if len(groups) > 1:
        return 0, names.index(groups[1][1][0])
    return (0, 1) if len(names) > 1 else (0, 0)


def _coordinates(fn: Any, P: Any, C: Any, x: tuple[sp.Symbol, ...]) -> tuple[CoordinateChange, ...]:
    """The declared changes of coordinates ``{"z": ("xi", xi - k0)}`` as :class:`CoordinateChange`."""
    if fn is None:
        return ()
    out = []
    doc = (getattr(fn, "__doc__", None) or "").strip().splitlines()
    meaning = doc[0].rstrip(".") if doc else "the declared coordinates"
    for name, (old_name, inverse) in dict(symbolic(fn)(P, C, x)).items():
        old = next(s for s in x if s.name == old_name)
        new = sp.Symbol(name, real=True)
        sols = sp.solve(sp.Eq(new, inverse), old)
        if len(sols) != 1:
            continue
        out.append(CoordinateChange(new=new, old=old, expr=sols[0], inverse=inverse, meaning=meaning))
    return tuple(out)


def _passivity(ctrl_cls: type, plant_cls: type, law: Any, dynamics: Any, P: Any, C: Any,
               x: tuple[sp.Symbol, ...], V: sp.Expr) -> Passivity | None:
    """``u = (the law with the damping gains 0) + nu``, output ``y``: V_dot with a free input."""
    damping, output = ctrl_cls.damping, ctrl_cls.output
    if not damping or not output:
        return None
    nu = tuple(sp.Symbol(f"nu{i + 1}", real=True) for i in range(plant_cls.n_inputs))
    C0 = C._replace(**{d: 0 for d in damping})
    u0 = tuple(a + b for a, b in zip(_tuple(law(P, C0, x)), nu))
    f0 = _tuple(dynamics(P, x, u0))
    V_dot0 = sp.Add(*[sp.diff(V, s) * fs for s, fs in zip(x, f0)])
    y = tuple(next(s for s in x if s.name == o) for o in output)
    gains = ", ".join(damping)
    return Passivity(
        nu=nu, y=y, V_dot=V_dot0,
        meaning=f"u = (the law with {gains} = 0) + nu, a free input nu, output y = ({', '.join(output)})",
    )


def _skew_symmetry(plant_cls: type, P: Any, x: tuple[sp.Symbol, ...]) -> Evidence:
    """``N = Mdot - 2C`` from the plant's own ``inertia`` and ``coriolis`` formulas, and ``N + N^T = 0``."""
    M = sp.Matrix(symbolic(plant_cls.formula("inertia"))(P, x))
    C = sp.Matrix(symbolic(plant_cls.formula("coriolis"))(P, x))
    by_name = {s.name: s for s in x}
    q = [by_name[n] for n in plant_cls.positions]
    dq = [by_name[n] for n in plant_cls.velocities]
    Mdot = sp.zeros(*M.shape)
    for qi, dqi in zip(q, dq):
        Mdot += M.diff(qi) * dqi
    N = sp.simplify(Mdot - 2 * C)
    S = sp.simplify(N + N.T)
    holds = S.is_zero_matrix is True
    return Evidence(
        name="skew-symmetry",
        statement=(
            "N = Mdot - 2C is skew-symmetric: N + N^T simplifies to 0, so dq^T (Mdot - 2C) dq = 0 "
            "and the Coriolis terms drop out of V_dot" if holds
            else "N = Mdot - 2C is NOT skew-symmetric: N + N^T does not simplify to 0"
        ),
        holds=holds,
        expr=N,
    )
