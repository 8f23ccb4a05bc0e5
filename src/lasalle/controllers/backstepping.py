r"""Backstepping for the scalar arm with an integrator (the course report, section II).

Virtual control (report): ``k0(q, dq) = c(q, dq) dq + m(q) (q_r - q - dq)``, which makes
``V0 = e^2/2 + dq^2/2`` decrease as ``-dq^2`` when ``xi = k0``.  With ``z = xi - k0`` and
``V1 = V0 + z^2/2`` the exact rate along the plant is

.. math:: \dot V_1 = -\dot q^2 + z\,(\dot q/m(q) + \tau - \dot k_0),

so ``tau = k0_dot - dq/m - k z`` gives ``V1_dot = -dq^2 - k z^2`` (``BacksteppingLaw.LYAPUNOV``),
while the report's printed result is
``tau = k0_dot - 2 dq/m^2 - xi/m^2 + c dq/m^2 + (q_r - q)/m^2`` (``BacksteppingLaw.REPORT``).
``k0_dot`` is the exact time derivative of ``k0`` along the plant in both laws.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._formula import formula, pure
from .._validate import finite_scalar
from ..errors import ParameterError
from ..plants import scalar_arm as sa
from ..plants.scalar_arm import ScalarArm
from ._base import check_plant

LAW, KZ, QREF = range(3)


class BacksteppingLaw(enum.StrEnum):
    """Which torque-rate law ``BacksteppingScalarArm`` applies."""

    #: The report's final formula for tau, exactly as printed.
    REPORT = "report"
    #: ``tau = k0_dot - dq/m - k z``, derived so that ``V1_dot = -dq^2 - k z^2``.
    LYAPUNOV = "lyapunov"


@formula
def virtual_control(pp, pc, q, dq):
    """``k0 = c(q, dq) dq + m(q) (q_r - q - dq)`` [N m]."""
    return sa.coriolis(pp, q, dq) * dq + sa.mass(pp, q) * (pc[QREF] - q - dq)


@formula
def virtual_control_rate(pp, pc, q, dq, xi):
    """``k0_dot = dk0/dq dq + dk0/ddq ddq`` along the plant [N m/s]."""
    p3 = pp[sa.P3]
    m = sa.mass(pp, q)
    dm = -2.0 * p3 * np.sin(q)
    dk0_dq = -p3 * np.cos(q) * dq * dq + dm * (pc[QREF] - q - dq) - m
    dk0_ddq = -2.0 * p3 * np.sin(q) * dq - m
    return dk0_dq * dq + dk0_ddq * sa.acceleration(pp, q, dq, xi)


@formula
def backstepping_control(pp, pc, q, dq, xi):
    """Torque rate ``tau`` [N m/s] of the chosen law."""
    m = sa.mass(pp, q)
    k0_dot = virtual_control_rate(pp, pc, q, dq, xi)
    if pc[LAW] == 0.0:
        c_dq = sa.coriolis(pp, q, dq) * dq
        m2 = m * m
        return k0_dot - 2.0 * dq / m2 - xi / m2 + c_dq / m2 + (pc[QREF] - q) / m2
    z = xi - virtual_control(pp, pc, q, dq)
    return k0_dot - dq / m - pc[KZ] * z


@formula
def backstepping_lyapunov(pp, pc, q, dq, xi):
    """``V1 = e^2/2 + dq^2/2 + (xi - k0)^2/2``."""
    e = q - pc[QREF]
    z = xi - virtual_control(pp, pc, q, dq)
    return 0.5 * (e * e + dq * dq + z * z)


@formula
def backstepping_lyapunov_rate(pp, pc, q, dq, xi):
    """``V1_dot = -dq^2 + z (dq/m + tau - k0_dot)`` along the plant, for the chosen tau."""
    m = sa.mass(pp, q)
    z = xi - virtual_control(pp, pc, q, dq)
    tau = backstepping_control(pp, pc, q, dq, xi)
    return -dq * dq + z * (dq / m + tau - virtual_control_rate(pp, pc, q, dq, xi))


@dataclass(frozen=True, kw_only=True)
class BacksteppingScalarArm:
    """Backstepping set-point law for :class:`~lasalle.plants.ScalarArm`.

    Parameters
    ----------
    law : BacksteppingLaw
        ``REPORT`` (default: the report's formula as printed) or ``LYAPUNOV``.
    k : float
        Gain on ``z = xi - k0`` in the Lyapunov law [1/s], > 0 (unused by ``REPORT``).
    q_ref : float
        Constant reference [rad].

    Raises
    ------
    ParameterError
        If ``k <= 0``, a value is not finite, or ``law`` is not a :class:`BacksteppingLaw`.
    """

    law: BacksteppingLaw = BacksteppingLaw.REPORT
    k: float = 1.0  # [1/s]
    q_ref: float = 0.3  # [rad]

    plant_type: ClassVar[type] = ScalarArm

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "law", BacksteppingLaw(self.law))
        except ValueError:
            raise ParameterError(
                f"law must be one of {[m.value for m in BacksteppingLaw]}; got {self.law!r}"
            ) from None
        object.__setattr__(self, "k", finite_scalar("k", self.k, positive=True))
        object.__setattr__(self, "q_ref", finite_scalar("q_ref", self.q_ref))

    def params(self) -> NDArray[np.float64]:
        """Flat vector ``[law code, k, q_ref]`` read by the compiled formulas."""
        code = 0.0 if self.law is BacksteppingLaw.REPORT else 1.0
        return np.array([code, self.k, self.q_ref], dtype=np.float64)

    def _call(self, f, plant: ScalarArm, x: ArrayLike):
        check_plant(self, plant)
        x = np.asarray(x, dtype=np.float64)
        return np.asarray(pure(f)(plant.params(), self.params(), x[..., 0], x[..., 1], x[..., 2]))

    def u(self, plant: ScalarArm, x: ArrayLike) -> NDArray[np.float64]:
        """Torque rate: ``x (..., 3) -> (..., 1)`` [N m/s]."""
        return self._call(backstepping_control, plant, x)[..., None]

    def k0(self, plant: ScalarArm, x: ArrayLike) -> NDArray[np.float64]:
        """Virtual control ``k0(q, dq)``: ``x (..., 3) -> (...)`` [N m]."""
        check_plant(self, plant)
        x = np.asarray(x, dtype=np.float64)
        return np.asarray(pure(virtual_control)(plant.params(), self.params(), x[..., 0], x[..., 1]))

    def V(self, plant: ScalarArm, x: ArrayLike) -> NDArray[np.float64]:
        """``V1``: ``x (..., 3) -> (...)``."""
        return self._call(backstepping_lyapunov, plant, x)

    def V_dot(self, plant: ScalarArm, x: ArrayLike) -> NDArray[np.float64]:
        """Analytic ``dV1/dt`` along the closed loop: ``x (..., 3) -> (...)``."""
        return self._call(backstepping_lyapunov_rate, plant, x)
