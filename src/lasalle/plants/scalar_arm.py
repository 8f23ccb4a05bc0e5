r"""Scalar manipulator augmented with an integrator (the course report, section II).

.. math:: m(q)\ddot q + c(q,\dot q)\dot q = \xi, \qquad \dot\xi = \tau

with :math:`m(q) = p_1 + 2 p_3 \cos q` and :math:`c(q,\dot q) = -p_3 \sin(q)\,\dot q`.
State ``x = [q, dq, xi]`` ([rad], [rad/s], [N m]); input ``tau`` = d(xi)/dt [N m/s]: the
integrator makes the control a torque *rate*, although the report calls it a torque in N m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._formula import formula, pure
from .._validate import finite_scalar
from ..errors import ParameterError

P1, P3 = range(2)
N_PARAMS = 2


@formula
def mass(p, q):
    """Inertia ``m(q) = p1 + 2 p3 cos q`` [kg m^2]."""
    return p[P1] + 2.0 * p[P3] * np.cos(q)


@formula
def coriolis(p, q, dq):
    """Coefficient ``c(q, dq) = -p3 sin(q) dq`` [kg m^2/s]."""
    return -p[P3] * np.sin(q) * dq


@formula
def kinetic_energy(p, q, dq):
    """``1/2 m(q) dq^2`` [J]."""
    return 0.5 * mass(p, q) * dq * dq


@formula
def acceleration(p, q, dq, xi):
    """``ddq = (xi - c(q, dq) dq) / m(q)`` [rad/s^2]."""
    return (xi - coriolis(p, q, dq) * dq) / mass(p, q)


@dataclass(frozen=True, kw_only=True)
class ScalarArm:
    """One-joint arm with an actuator integrator.

    Parameters
    ----------
    p1, p3 : float
        Inertia coefficients [kg m^2]; ``p1 > 2|p3|`` so that ``m(q) > 0`` for every ``q``.
        Defaults 3.473 and 0.242 (the classic two-link values of Spong's book; the report
        gives none).

    Raises
    ------
    ParameterError
        If ``p1 <= 2|p3|`` (m(q) would vanish) or a value is not finite.
    """

    p1: float = 3.473  # [kg m^2]
    p3: float = 0.242  # [kg m^2]

    n_states: ClassVar[int] = 3
    n_inputs: ClassVar[int] = 1
    state_names: ClassVar[tuple[str, ...]] = ("q", "dq", "xi")
    input_names: ClassVar[tuple[str, ...]] = ("tau",)
    #: Units of the states and inputs, in the order of the names (figures, tables, the web page).
    state_units: ClassVar[tuple[str, ...]] = ("rad", "rad/s", "N m")
    input_units: ClassVar[tuple[str, ...]] = ("N m/s",)

    def __post_init__(self) -> None:
        p1 = finite_scalar("p1", self.p1)
        p3 = finite_scalar("p3", self.p3)
        if not p1 > 2.0 * abs(p3):
            raise ParameterError(
                f"p1 must exceed 2|p3| so that m(q) = p1 + 2 p3 cos q > 0 for all q; "
                f"got p1 = {p1}, p3 = {p3} (m(q) reaches {p1 - 2 * abs(p3)})"
            )
        object.__setattr__(self, "p1", p1)
        object.__setattr__(self, "p3", p3)

    def params(self) -> NDArray[np.float64]:
        """Flat parameter vector ``[p1, p3]`` read by the compiled formulas."""
        return np.array([self.p1, self.p3], dtype=np.float64)

    def mass(self, q: ArrayLike) -> NDArray[np.float64]:
        """``m(q)``: ``(...) -> (...)`` [kg m^2]."""
        return np.asarray(pure(mass)(self.params(), np.asarray(q, dtype=np.float64)), dtype=np.float64)

    def coriolis(self, q: ArrayLike, dq: ArrayLike) -> NDArray[np.float64]:
        """``c(q, dq)``: ``(...), (...) -> (...)`` [kg m^2/s]."""
        return np.asarray(
            pure(coriolis)(self.params(), np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)),
            dtype=np.float64,
        )

    def energy(self, q: ArrayLike, dq: ArrayLike) -> NDArray[np.float64]:
        """Kinetic energy ``1/2 m(q) dq^2`` [J] (the model has no potential)."""
        return np.asarray(
            pure(kinetic_energy)(self.params(), np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)),
            dtype=np.float64,
        )

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """``f(x, tau)``: ``x (..., 3), u (..., 1) -> (..., 3)``."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        a = pure(acceleration)(self.params(), x[..., 0], x[..., 1], x[..., 2])
        return np.stack(np.broadcast_arrays(x[..., 1], a, u[..., 0]), axis=-1)
