r"""Passivity-based laws of the course report: the two-link arm (I) and the attitude (III)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._formula import formula, pure
from .._validate import ArrayFieldsEq, finite_array, finite_scalar, spd_matrix
from ..errors import ParameterError
from ..kinematics.attitude import h_transpose_times
from ..plants import two_link as tl
from ..plants.rigid_body import KIN, RigidBody, kinetic_energy
from ..plants.two_link import TwoLinkArm
from ._base import check_plant

# ---------------------------------------------------------------------------------------------
# Two-link arm:  u = g(q) - Kp (q - q_ref) - k1 tanh(dq),  V = 1/2 dq^T M dq + 1/2 e^T Kp e
# ---------------------------------------------------------------------------------------------
KP11, KP12, KP21, KP22, K1, QR1, QR2 = range(7)


@formula
def arm_control(pp, pc, q1, q2, dq1, dq2):
    """``u = g(q) - Kp e - k1 tanh(dq)`` [N m], ``e = q - q_ref``."""
    g1, g2 = tl.gravity_entries(pp, q1, q2)
    e1 = q1 - pc[QR1]
    e2 = q2 - pc[QR2]
    u1 = g1 - (pc[KP11] * e1 + pc[KP12] * e2) - pc[K1] * np.tanh(dq1)
    u2 = g2 - (pc[KP21] * e1 + pc[KP22] * e2) - pc[K1] * np.tanh(dq2)
    return u1, u2


@formula
def arm_storage(pp, pc, q1, q2, dq1, dq2):
    """``V = 1/2 dq^T M(q) dq + 1/2 e^T Kp e`` [J]."""
    m11, m12, m22 = tl.mass_matrix_entries(pp, q2)
    e1 = q1 - pc[QR1]
    e2 = q2 - pc[QR2]
    kin = 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)
    pot = 0.5 * (pc[KP11] * e1 * e1 + (pc[KP12] + pc[KP21]) * e1 * e2 + pc[KP22] * e2 * e2)
    return kin + pot


@formula
def arm_storage_rate(pp, pc, q1, q2, dq1, dq2):
    """``V_dot = -dq^T D dq - k1 dq^T tanh(dq)`` [W] (uses Mdot - 2C skew-symmetric)."""
    ddq = pp[tl.D11] * dq1 * dq1 + (pp[tl.D12] + pp[tl.D21]) * dq1 * dq2 + pp[tl.D22] * dq2 * dq2
    return -ddq - pc[K1] * (dq1 * np.tanh(dq1) + dq2 * np.tanh(dq2))


@formula
def arm_supply(pp, pc, q1, q2, dq1, dq2, u1, u2):
    """Supply rate ``nu^T y`` of the modified dynamics: ``nu = u - g(q) + Kp e``, ``y = dq`` [W].

    ``V_dot = nu^T dq - dq^T D dq <= nu^T dq`` for any input ``u``.
    """
    g1, g2 = tl.gravity_entries(pp, q1, q2)
    e1 = q1 - pc[QR1]
    e2 = q2 - pc[QR2]
    nu1 = u1 - g1 + pc[KP11] * e1 + pc[KP12] * e2
    nu2 = u2 - g2 + pc[KP21] * e1 + pc[KP22] * e2
    return nu1 * dq1 + nu2 * dq2


@dataclass(frozen=True, kw_only=True, eq=False)
class PassivityArm(ArrayFieldsEq):
    """Passivity-based set-point law for :class:`~lasalle.plants.TwoLinkArm`.

    ``u = g(q) - Kp (q - q_ref) - k1 tanh(dq)``; storage ``V = 1/2 dq^T M dq + 1/2 e^T Kp e``.

    Parameters
    ----------
    Kp : float or (2, 2) array
        Proportional gain [N m/rad], symmetric positive definite (a scalar means Kp*I).
        Default ``10 I``: the report gives no value.
    k1 : float
        Damping-injection gain [N m], > 0, on ``tanh(dq)``.
    q_ref : (2,) array
        Constant joint reference [rad].

    Raises
    ------
    ParameterError
        If Kp is not symmetric positive definite, k1 <= 0, or a value is not finite.
    """

    Kp: NDArray[np.float64] = field(default=10.0)  # type: ignore[assignment]  # [N m/rad]
    k1: float = 1.0  # [N m]
    q_ref: NDArray[np.float64] = field(default=(0.4, 0.0))  # type: ignore[assignment]  # [rad]

    plant_type: ClassVar[type] = TwoLinkArm

    def __post_init__(self) -> None:
        object.__setattr__(self, "Kp", spd_matrix("Kp", self.Kp, 2))
        object.__setattr__(self, "k1", finite_scalar("k1", self.k1, positive=True))
        object.__setattr__(self, "q_ref", finite_array("q_ref", self.q_ref, (2,)))

    def params(self) -> NDArray[np.float64]:
        """Flat vector ``[Kp (4), k1, q_ref (2)]`` read by the compiled formulas."""
        return np.array([*self.Kp.ravel(), self.k1, *self.q_ref], dtype=np.float64)

    def _call(self, f, plant: TwoLinkArm, x: ArrayLike):
        check_plant(self, plant)
        x = np.asarray(x, dtype=np.float64)
        return pure(f)(plant.params(), self.params(), x[..., 0], x[..., 1], x[..., 2], x[..., 3])

    def u(self, plant: TwoLinkArm, x: ArrayLike) -> NDArray[np.float64]:
        """Control torque: ``x (..., 4) -> (..., 2)`` [N m]."""
        return np.stack(np.broadcast_arrays(*self._call(arm_control, plant, x)), axis=-1)

    def V(self, plant: TwoLinkArm, x: ArrayLike) -> NDArray[np.float64]:
        """Storage function: ``x (..., 4) -> (...)`` [J]."""
        return np.asarray(self._call(arm_storage, plant, x))

    def V_dot(self, plant: TwoLinkArm, x: ArrayLike) -> NDArray[np.float64]:
        """Analytic ``dV/dt`` along the closed loop: ``x (..., 4) -> (...)`` [W]."""
        return np.asarray(self._call(arm_storage_rate, plant, x))

    def supply(self, plant: TwoLinkArm, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """Supply rate ``nu^T dq`` with ``nu = u - g(q) + Kp e``: ``(..., 4), (..., 2) -> (...)`` [W]."""
        check_plant(self, plant)
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        return np.asarray(pure(arm_supply)(plant.params(), self.params(), *(x[..., i] for i in range(4)),
                                           u[..., 0], u[..., 1]))


# ---------------------------------------------------------------------------------------------
# Attitude:  u = -k2 tanh(omega) - (dW/drho H(rho))^T,  W = k1 ln(1 + rho^T rho)
# ---------------------------------------------------------------------------------------------
AK1, AK2, ALAW = range(3)


class AttitudeLaw(enum.StrEnum):
    """Which attitude feedback ``PassivityAttitude`` applies."""

    #: ``u = -k2 tanh(omega) - H(rho)^T grad W``, with the plant's own ``H``: right for every set.
    DERIVED = "derived"
    #: The report's closed form ``u = -k2 tanh(omega) - 2 k1 rho``, applied unchanged to any set.
    REPORT_CLOSED_FORM = "report-closed-form"


@formula
def attitude_feedforward(pp, pc, r1, r2, r3):
    """The passivating term ``H(rho)^T grad W`` of the chosen law [N m]."""
    s2 = r1 * r1 + r2 * r2 + r3 * r3
    if pc[ALAW] == 1.0:
        return 2.0 * pc[AK1] * r1, 2.0 * pc[AK1] * r2, 2.0 * pc[AK1] * r3
    gw = 2.0 * pc[AK1] / (1.0 + s2)
    return h_transpose_times(int(pp[KIN]), r1, r2, r3, gw * r1, gw * r2, gw * r3)


@formula
def attitude_control(pp, pc, r1, r2, r3, w1, w2, w3):
    """``u = -k2 tanh(omega) - H^T grad W`` [N m]."""
    f1, f2, f3 = attitude_feedforward(pp, pc, r1, r2, r3)
    k2 = pc[AK2]
    return -k2 * np.tanh(w1) - f1, -k2 * np.tanh(w2) - f2, -k2 * np.tanh(w3) - f3


@formula
def attitude_storage(pp, pc, r1, r2, r3, w1, w2, w3):
    """``U = 1/2 omega^T J omega + k1 ln(1 + rho^T rho)`` [J]."""
    return kinetic_energy(pp, w1, w2, w3) + pc[AK1] * np.log1p(r1 * r1 + r2 * r2 + r3 * r3)


@formula
def attitude_storage_rate(pp, pc, r1, r2, r3, w1, w2, w3):
    """``U_dot = omega^T (u + H^T grad W)`` [W]; ``-k2 omega^T tanh(omega)`` for the derived law."""
    u1, u2, u3 = attitude_control(pp, pc, r1, r2, r3, w1, w2, w3)
    gw = 2.0 * pc[AK1] / (1.0 + r1 * r1 + r2 * r2 + r3 * r3)
    h1, h2, h3 = h_transpose_times(int(pp[KIN]), r1, r2, r3, gw * r1, gw * r2, gw * r3)
    return w1 * (u1 + h1) + w2 * (u2 + h2) + w3 * (u3 + h3)


@formula
def attitude_supply(pp, pc, r1, r2, r3, w1, w2, w3, u1, u2, u3):
    """Supply rate ``nu^T omega`` with ``nu = u + H^T grad W`` [W]; ``U_dot`` equals it for any ``u``."""
    gw = 2.0 * pc[AK1] / (1.0 + r1 * r1 + r2 * r2 + r3 * r3)
    h1, h2, h3 = h_transpose_times(int(pp[KIN]), r1, r2, r3, gw * r1, gw * r2, gw * r3)
    return w1 * (u1 + h1) + w2 * (u2 + h2) + w3 * (u3 + h3)


@dataclass(frozen=True, kw_only=True)
class PassivityAttitude:
    """Passivity-based attitude regulator for :class:`~lasalle.plants.RigidBody`.

    Parameters
    ----------
    k1 : float
        Weight of ``W = k1 ln(1 + rho^T rho)`` [N m], > 0.
    k2 : float
        Rate-damping gain on ``tanh(omega)`` [N m], > 0.
    law : AttitudeLaw
        ``DERIVED`` (default) uses the plant's ``H``, so ``U_dot = -k2 omega^T tanh(omega)``
        for every parameter set; ``REPORT_CLOSED_FORM`` applies ``-2 k1 rho`` whatever the set.

    Raises
    ------
    ParameterError
        If a gain is not a finite number > 0 or ``law`` is not an :class:`AttitudeLaw`.
    """

    k1: float = 1.0  # [N m]
    k2: float = 12.0  # [N m]
    law: AttitudeLaw = AttitudeLaw.DERIVED

    plant_type: ClassVar[type] = RigidBody

    def __post_init__(self) -> None:
        object.__setattr__(self, "k1", finite_scalar("k1", self.k1, positive=True))
        object.__setattr__(self, "k2", finite_scalar("k2", self.k2, positive=True))
        try:
            object.__setattr__(self, "law", AttitudeLaw(self.law))
        except ValueError:
            raise ParameterError(
                f"law must be one of {[m.value for m in AttitudeLaw]}; got {self.law!r}"
            ) from None

    def params(self) -> NDArray[np.float64]:
        """Flat vector ``[k1, k2, law code]`` read by the compiled formulas."""
        code = 1.0 if self.law is AttitudeLaw.REPORT_CLOSED_FORM else 0.0
        return np.array([self.k1, self.k2, code], dtype=np.float64)

    def _call(self, f, plant: RigidBody, x: ArrayLike):
        check_plant(self, plant)
        x = np.asarray(x, dtype=np.float64)
        return pure(f)(plant.params(), self.params(), *(x[..., i] for i in range(6)))

    def u(self, plant: RigidBody, x: ArrayLike) -> NDArray[np.float64]:
        """Control torque: ``x (..., 6) -> (..., 3)`` [N m]."""
        return np.stack(np.broadcast_arrays(*self._call(attitude_control, plant, x)), axis=-1)

    def V(self, plant: RigidBody, x: ArrayLike) -> NDArray[np.float64]:
        """Storage ``U``: ``x (..., 6) -> (...)`` [J]."""
        return np.asarray(self._call(attitude_storage, plant, x))

    def V_dot(self, plant: RigidBody, x: ArrayLike) -> NDArray[np.float64]:
        """Analytic ``dU/dt`` along the closed loop: ``x (..., 6) -> (...)`` [W]."""
        return np.asarray(self._call(attitude_storage_rate, plant, x))

    def supply(self, plant: RigidBody, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """Supply rate ``nu^T omega``, ``nu = u + H^T grad W``: ``(..., 6), (..., 3) -> (...)`` [W]."""
        check_plant(self, plant)
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        return np.asarray(pure(attitude_supply)(plant.params(), self.params(), *(x[..., i] for i in range(6)),
                                                *(u[..., i] for i in range(3))))
