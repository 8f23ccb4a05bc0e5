"""The closed loops as SymPy expressions, built from the same formulas the simulator compiles.

For each (plant, controller) pair the state symbols follow the simulator's order, the parameter
vectors are the plant's and controller's ``params()`` as exact rationals (integer-coded fields,
such as the attitude set code or the law code, stay plain numbers so that the formulas'
``if`` branches and ``int(...)`` work), and the key gains become positive symbols when their
value is positive, so that a proof holds for every positive gain.  Then

* ``u`` is the controller's law formula (or a custom ``control`` formula),
* ``f(x)`` the plant's formulas with that ``u``,
* ``V`` the controller's storage formula,

all through :func:`lasalle.verify._sym.symbolic`, with no formula written twice.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from ..controllers import BacksteppingScalarArm, PassivityArm, PassivityAttitude
from ..controllers import backstepping as bs
from ..controllers import passivity as ps
from ..controllers._base import check_plant
from ..errors import IncompatibleSystemError
from ..kinematics import attitude as at
from ..plants import RigidBody, ScalarArm, TwoLinkArm
from ..plants import rigid_body as rb
from ..plants import scalar_arm as sa
from ..plants import two_link as tl
from ._sym import exact, symbolic
from .certificate import Box, Evidence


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

    @property
    def V_dot(self) -> sp.Expr:
        """``grad V . f``, unsimplified."""
        return sp.Add(*[sp.diff(self.V, x) * fx for x, fx in zip(self.states, self.f)])


def _params(values: Any, integer_fields: tuple[int, ...] = ()) -> list[Any]:
    out: list[Any] = [exact(v) for v in np.asarray(values, dtype=np.float64)]
    for i in integer_fields:
        out[i] = int(round(float(values[i])))
    return out


def _gain(pc: list[Any], index: int, name: str, gains: dict[sp.Symbol, float]) -> None:
    """Make ``pc[index]`` a positive symbol if its value is positive (a negative one stays a number)."""
    value = float(pc[index])
    if value > 0:
        s = sp.Symbol(name, positive=True)
        pc[index] = s
        gains[s] = value


def _tuple(u: Any) -> tuple[Any, ...]:
    return tuple(u) if isinstance(u, (tuple, list)) else (u,)


def _two_link(plant: TwoLinkArm, ctrl: PassivityArm, control: Callable[..., Any] | None) -> ClosedLoop:
    x = q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2", real=True)
    pp = _params(plant.params())
    pc = _params(ctrl.params())
    gains: dict[sp.Symbol, float] = {}
    _gain(pc, ps.K1, "k1", gains)
    law = symbolic(control if control is not None else ps.arm_control)
    accel = symbolic(tl.acceleration)
    u = _tuple(law(pp, pc, *x))
    f = (dq1, dq2, *accel(pp, *x, *u))
    V = symbolic(ps.arm_storage)(pp, pc, *x)
    # passivity of the modified dynamics: u = g - Kp e + nu (the law with k1 = 0, plus nu)
    nu = sp.symbols("nu1 nu2", real=True)
    pc0 = list(pc)
    pc0[ps.K1] = 0
    u0 = tuple(a + b for a, b in zip(_tuple(law(pp, pc0, *x)), nu))
    f0 = (dq1, dq2, *accel(pp, *x, *u0))
    V_dot0 = sp.Add(*[sp.diff(V, s) * fs for s, fs in zip(x, f0)])
    passivity = Passivity(
        nu=nu, y=(dq1, dq2), V_dot=V_dot0,
        meaning="u = (the law with k1 = 0) + nu = g(q) - Kp e + nu, a free input nu, output y = dq",
    )
    qr = tuple(float(v) for v in ctrl.q_ref)
    box = Box.around(plant.state_names, (*qr, 0.0, 0.0), (np.pi, np.pi, 3.0, 3.0))
    return ClosedLoop(
        system="two-link", states=x, f=f, V=V, gains=gains, equilibrium=(*qr, 0.0, 0.0), box=box,
        slice=(0, 2), passivity=passivity, evidence=(_skew_symmetry(pp, x),),
    )


def _skew_symmetry(pp: list[Any], x: tuple[sp.Symbol, ...]) -> Evidence:
    """``N = Mdot - 2C`` from the plant's own M and C formulas, and ``N + N^T = 0``."""
    q1, q2, dq1, dq2 = x
    m11, m12, m22 = symbolic(tl.mass_matrix_entries)(pp, q2)
    c11, c12, c21, c22 = symbolic(tl.coriolis_entries)(pp, q2, dq1, dq2)
    M = sp.Matrix([[m11, m12], [m12, m22]])
    C = sp.Matrix([[c11, c12], [c21, c22]])
    Mdot = M.diff(q1) * dq1 + M.diff(q2) * dq2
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


def _scalar_arm(plant: ScalarArm, ctrl: BacksteppingScalarArm, control: Callable[..., Any] | None) -> ClosedLoop:
    x = q, dq, xi = sp.symbols("q dq xi", real=True)
    pp = _params(plant.params())
    pc = _params(ctrl.params(), integer_fields=(bs.LAW,))
    gains: dict[sp.Symbol, float] = {}
    if ctrl.law is bs.BacksteppingLaw.LYAPUNOV:
        _gain(pc, bs.KZ, "k", gains)
    law = symbolic(control if control is not None else bs.backstepping_control)
    (tau,) = _tuple(law(pp, pc, *x))
    f = (dq, symbolic(sa.acceleration)(pp, q, dq, xi), tau)
    V = symbolic(bs.backstepping_lyapunov)(pp, pc, *x)
    z = sp.Symbol("z", real=True)
    k0 = symbolic(bs.virtual_control)(pp, pc, q, dq)
    change = CoordinateChange(
        new=z, old=xi, expr=z + k0, inverse=xi - k0,
        meaning="backstepping coordinates: z = xi - k0(q, dq), k0 the virtual control",
    )
    qr = float(ctrl.q_ref)
    box = Box.around(plant.state_names, (qr, 0.0, 0.0), (2.0, 2.0, 8.0))
    return ClosedLoop(
        system="scalar-arm", states=x, f=f, V=V, gains=gains, equilibrium=(qr, 0.0, 0.0), box=box,
        slice=(0, 2), coordinates=(change,),
    )


def _rigid_body(plant: RigidBody, ctrl: PassivityAttitude, control: Callable[..., Any] | None) -> ClosedLoop:
    x = sp.symbols("rho1 rho2 rho3 omega1 omega2 omega3", real=True)
    w = x[3:]
    pp = _params(plant.params(), integer_fields=(rb.KIN, rb.SHADOW))
    J = sp.Matrix(3, 3, pp[rb.J0:rb.J0 + 9])
    pp[rb.JINV0:rb.JINV0 + 9] = list(J.inv())  # exact, so that J J^-1 = I cancels exactly
    pc = _params(ctrl.params(), integer_fields=(ps.ALAW,))
    gains: dict[sp.Symbol, float] = {}
    _gain(pc, ps.AK1, "k1", gains)
    _gain(pc, ps.AK2, "k2", gains)
    law = symbolic(control if control is not None else ps.attitude_control)
    kin = symbolic(at.rho_dot)
    wdot = symbolic(rb.omega_dot)
    code = int(pp[rb.KIN])
    u = _tuple(law(pp, pc, *x))
    f = (*kin(code, *x), *wdot(pp, *w, *u))
    V = symbolic(ps.attitude_storage)(pp, pc, *x)
    nu = sp.symbols("nu1 nu2 nu3", real=True)
    pc0 = list(pc)
    pc0[ps.AK2] = 0
    u0 = tuple(a + b for a, b in zip(_tuple(law(pp, pc0, *x)), nu))
    f0 = (*kin(code, *x), *wdot(pp, *w, *u0))
    V_dot0 = sp.Add(*[sp.diff(V, s) * fs for s, fs in zip(x, f0)])
    passivity = Passivity(
        nu=nu, y=tuple(w), V_dot=V_dot0,
        meaning="u = (the law with k2 = 0) + nu, a free input nu (for the derived law "
        "u = nu - H(rho)^T grad W), output y = omega",
    )
    box = Box.around(plant.state_names, (0.0,) * 6, (1.0,) * 6)
    return ClosedLoop(
        system="rigid-body", states=x, f=f, V=V, gains=gains, equilibrium=(0.0,) * 6, box=box,
        slice=(0, 3), passivity=passivity,
    )


#: Closed-loop builders by (controller type, plant type).
_BUILDERS: Mapping[tuple[type, type], Callable[..., ClosedLoop]] = {
    (PassivityArm, TwoLinkArm): _two_link,
    (BacksteppingScalarArm, ScalarArm): _scalar_arm,
    (PassivityAttitude, RigidBody): _rigid_body,
}


def closed_loop(plant: Any, controller: Any, *, control: Callable[..., Any] | None = None) -> ClosedLoop:
    """The symbolic closed loop of ``plant`` under ``controller``.

    Parameters
    ----------
    plant, controller
        One of lasalle's three designed pairs. A subclass is verified with its base class's
        formulas (an overridden ``u`` is not seen): pass ``control=`` for another law.
    control : formula, optional
        A law replacing the controller's, with the signature of its law formula
        (``arm_control(pp, pc, q1, q2, dq1, dq2) -> (u1, u2)``,
        ``backstepping_control(pp, pc, q, dq, xi) -> tau``,
        ``attitude_control(pp, pc, rho1, ..., omega3) -> (u1, u2, u3)``): a ``@formula`` or a plain
        function written with ``np.`` calls.  V stays the controller's.

    Raises
    ------
    IncompatibleSystemError
        If the pair is not one lasalle designs, or the plant is not the controller's.
    """
    for (ct, pt), build in _BUILDERS.items():
        if isinstance(controller, ct):
            check_plant(controller, plant)
            if not isinstance(plant, pt):  # pragma: no cover - check_plant covers it
                break
            return build(plant, controller, control)
    names = ", ".join(f"{c.__name__} with {p.__name__}" for c, p in _BUILDERS)
    raise IncompatibleSystemError(
        f"verify knows the closed loops {names}; got controller {type(controller).__name__} "
        f"with plant {type(plant).__name__}"
    )
