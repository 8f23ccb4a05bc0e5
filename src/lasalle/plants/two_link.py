r"""Two-link planar manipulator with point masses at the link ends.

.. math:: M(q)\ddot q + C(q,\dot q)\dot q + D\dot q + g(q) = u

``q1`` is link 1's angle from the horizontal, ``q2`` link 2's angle relative to link 1 (both
[rad]); gravity acts along -y.  State ``x = [q1, q2, dq1, dq2]``, input ``u = [u1, u2]`` [N m].
Derivation: Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*, sec. 7.4, with the
link inertias about their centres set to zero and the centres of mass at the link ends.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._formula import formula, pure
from .._validate import ArrayFieldsEq, finite_scalar, psd_matrix

# Layout of TwoLinkArm.params(): the compiled formulas index the vector with these names.
M1, M2, L1, L2, G, D11, D12, D21, D22 = range(9)
N_PARAMS = 9


@formula
def mass_matrix_entries(p, q2):
    """Entries ``(M11, M12, M22)`` of the symmetric inertia matrix [kg m^2]."""
    m1, m2, l1, l2 = p[M1], p[M2], p[L1], p[L2]
    c2 = np.cos(q2)
    m22 = m2 * l2 * l2
    m12 = m22 + m2 * l1 * l2 * c2
    m11 = (m1 + m2) * l1 * l1 + m22 + 2.0 * m2 * l1 * l2 * c2
    return m11, m12, m22


@formula
def coriolis_entries(p, q2, dq1, dq2):
    """Entries ``(C11, C12, C21, C22)`` of the Christoffel-symbol matrix [kg m^2/s]."""
    h = p[M2] * p[L1] * p[L2] * np.sin(q2)
    return -h * dq2, -h * (dq1 + dq2), h * dq1, 0.0 * h


@formula
def gravity_entries(p, q1, q2):
    """Gravity torques ``(g1, g2)`` = dP/dq [N m]."""
    c1 = np.cos(q1)
    c12 = np.cos(q1 + q2)
    g2 = p[M2] * p[G] * p[L2] * c12
    g1 = (p[M1] + p[M2]) * p[G] * p[L1] * c1 + g2
    return g1, g2


@formula
def potential(p, q1, q2):
    """Potential energy [J], zero with both links horizontal at the base's height."""
    y1 = p[L1] * np.sin(q1)
    y2 = y1 + p[L2] * np.sin(q1 + q2)
    return p[G] * (p[M1] * y1 + p[M2] * y2)


@formula
def total_energy(p, q1, q2, dq1, dq2):
    """``1/2 dq^T M(q) dq + P(q)`` [J]."""
    m11, m12, m22 = mass_matrix_entries(p, q2)
    kinetic = 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)
    return kinetic + potential(p, q1, q2)


@formula
def acceleration(p, q1, q2, dq1, dq2, u1, u2):
    """Joint accelerations ``(ddq1, ddq2)`` [rad/s^2] from ``M ddq = u - C dq - D dq - g``."""
    m11, m12, m22 = mass_matrix_entries(p, q2)
    c11, c12, c21, c22 = coriolis_entries(p, q2, dq1, dq2)
    g1, g2 = gravity_entries(p, q1, q2)
    r1 = u1 - (c11 * dq1 + c12 * dq2) - (p[D11] * dq1 + p[D12] * dq2) - g1
    r2 = u2 - (c21 * dq1 + c22 * dq2) - (p[D21] * dq1 + p[D22] * dq2) - g2
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


@dataclass(frozen=True, kw_only=True, eq=False)
class TwoLinkArm(ArrayFieldsEq):
    """Planar two-link arm, point masses ``m1``, ``m2`` at the ends of links ``l1``, ``l2``.

    Parameters
    ----------
    m1, m2 : float
        Point masses at the ends of link 1 and link 2 [kg], > 0.
    l1, l2 : float
        Link lengths [m], > 0.
    g : float
        Gravitational acceleration [m/s^2], >= 0, acting along -y.
    D : float or (2, 2) array
        Viscous joint damping [N m s/rad], symmetric positive semi-definite; a scalar means D*I.

    Raises
    ------
    ParameterError
        If a mass or length is not > 0, g < 0, D is not symmetric PSD, or a value is not finite.
    """

    m1: float = 2.5  # [kg]
    m2: float = 1.5  # [kg]
    l1: float = 0.4  # [m]
    l2: float = 0.4  # [m]
    g: float = 9.81  # [m/s^2]
    D: NDArray[np.float64] = field(default=0.0)  # type: ignore[assignment]  # [N m s/rad]

    n_states: ClassVar[int] = 4
    n_inputs: ClassVar[int] = 2
    state_names: ClassVar[tuple[str, ...]] = ("q1", "q2", "dq1", "dq2")
    input_names: ClassVar[tuple[str, ...]] = ("u1", "u2")
    #: Units of the states and inputs, in the order of the names (figures, tables, the web page).
    state_units: ClassVar[tuple[str, ...]] = ("rad", "rad", "rad/s", "rad/s")
    input_units: ClassVar[tuple[str, ...]] = ("N m", "N m")

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2"):
            object.__setattr__(self, name, finite_scalar(name, getattr(self, name), positive=True))
        object.__setattr__(self, "g", finite_scalar("g", self.g, nonnegative=True))
        object.__setattr__(self, "D", psd_matrix("D", self.D, 2))

    def params(self) -> NDArray[np.float64]:
        """Flat parameter vector read by the compiled formulas (layout: module constants)."""
        return np.array([self.m1, self.m2, self.l1, self.l2, self.g, *self.D.ravel()], dtype=np.float64)

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """Inertia matrix ``M(q)``: ``q (..., 2)`` -> ``(..., 2, 2)`` [kg m^2]."""
        q = np.asarray(q, dtype=np.float64)
        m11, m12, m22 = pure(mass_matrix_entries)(self.params(), q[..., 1])
        return _stack2x2(m11, m12, m12, m22, q.shape[:-1])

    def coriolis(self, q: ArrayLike, dq: ArrayLike) -> NDArray[np.float64]:
        """Christoffel matrix ``C(q, dq)`` with ``Mdot - 2C`` skew: ``(..., 2), (..., 2) -> (..., 2, 2)``."""
        q = np.asarray(q, dtype=np.float64)
        dq = np.asarray(dq, dtype=np.float64)
        shape = np.broadcast_shapes(q.shape, dq.shape)[:-1]
        entries = pure(coriolis_entries)(self.params(), q[..., 1], dq[..., 0], dq[..., 1])
        return _stack2x2(*entries, shape)

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """Gravity torque ``g(q)``: ``(..., 2) -> (..., 2)`` [N m]."""
        q = np.asarray(q, dtype=np.float64)
        g1, g2 = pure(gravity_entries)(self.params(), q[..., 0], q[..., 1])
        return np.stack(np.broadcast_arrays(g1, g2), axis=-1)

    def energy(self, q: ArrayLike, dq: ArrayLike) -> NDArray[np.float64]:
        """Total mechanical energy ``1/2 dq^T M dq + P(q)``: ``(..., 2), (..., 2) -> (...)`` [J]."""
        q = np.asarray(q, dtype=np.float64)
        dq = np.asarray(dq, dtype=np.float64)
        e = pure(total_energy)(self.params(), q[..., 0], q[..., 1], dq[..., 0], dq[..., 1])
        return np.asarray(e, dtype=np.float64)

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """State derivative ``f(x, u)``: ``x (..., 4), u (..., 2) -> (..., 4)``."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        a1, a2 = pure(acceleration)(self.params(), x[..., 0], x[..., 1], x[..., 2], x[..., 3], u[..., 0], u[..., 1])
        return np.stack(np.broadcast_arrays(x[..., 2], x[..., 3], a1, a2), axis=-1)


def _stack2x2(a, b, c, d, shape) -> NDArray[np.float64]:
    a, b, c, d = (np.broadcast_to(np.asarray(v, dtype=np.float64), shape) for v in (a, b, c, d))
    return np.stack([np.stack([a, b], axis=-1), np.stack([c, d], axis=-1)], axis=-2)
