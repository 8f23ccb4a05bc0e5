r"""Rigid-body rotation (the course report, section III).

.. math:: \dot\rho = H(\rho)\,\omega, \qquad J\dot\omega = -\omega\times J\omega + u

State ``x = [rho1, rho2, rho3, omega1, omega2, omega3]`` (attitude parameters [-], body rate
[rad/s]); input ``u`` the body torque [N m].  ``H`` is that of the chosen parameter set
(:mod:`lasalle.kinematics`); the default is the report's equation as printed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._formula import formula, pure
from .._validate import ArrayFieldsEq, spd_matrix
from ..errors import ParameterError
from ..kinematics.attitude import MRP, AttitudeParameters, ReportRodrigues

J0, JINV0, KIN, SHADOW = 0, 9, 18, 19
N_PARAMS = 20

#: Inertia matrix of the course report [kg m^2].
REPORT_J = ((20.85, 1.2, 0.9), (1.2, 17.85, 1.4), (0.9, 1.4, 15.85))


@formula
def omega_dot(p, w1, w2, w3, u1, u2, u3):
    """``J^-1 (u - omega x J omega)`` component-wise [rad/s^2]."""
    h1 = p[J0 + 0] * w1 + p[J0 + 1] * w2 + p[J0 + 2] * w3
    h2 = p[J0 + 3] * w1 + p[J0 + 4] * w2 + p[J0 + 5] * w3
    h3 = p[J0 + 6] * w1 + p[J0 + 7] * w2 + p[J0 + 8] * w3
    r1 = u1 - (w2 * h3 - w3 * h2)
    r2 = u2 - (w3 * h1 - w1 * h3)
    r3 = u3 - (w1 * h2 - w2 * h1)
    return (
        p[JINV0 + 0] * r1 + p[JINV0 + 1] * r2 + p[JINV0 + 2] * r3,
        p[JINV0 + 3] * r1 + p[JINV0 + 4] * r2 + p[JINV0 + 5] * r3,
        p[JINV0 + 6] * r1 + p[JINV0 + 7] * r2 + p[JINV0 + 8] * r3,
    )


@formula
def kinetic_energy(p, w1, w2, w3):
    """``1/2 omega^T J omega`` [J]."""
    h1 = p[J0 + 0] * w1 + p[J0 + 1] * w2 + p[J0 + 2] * w3
    h2 = p[J0 + 3] * w1 + p[J0 + 4] * w2 + p[J0 + 5] * w3
    h3 = p[J0 + 6] * w1 + p[J0 + 7] * w2 + p[J0 + 8] * w3
    return 0.5 * (w1 * h1 + w2 * h2 + w3 * h3)


@dataclass(frozen=True, kw_only=True, eq=False)
class RigidBody(ArrayFieldsEq):
    """A rigid body with inertia ``J`` and a chosen attitude parameter set.

    Parameters
    ----------
    J : (3, 3) array
        Inertia matrix about the centre of mass, body axes [kg m^2]; symmetric positive
        definite.  Default: the report's matrix.
    kinematics : AttitudeParameters
        :class:`~lasalle.kinematics.ReportRodrigues` (default, the report's equation),
        :class:`~lasalle.kinematics.Gibbs` or :class:`~lasalle.kinematics.MRP`.

    Raises
    ------
    ParameterError
        If ``J`` is not symmetric positive definite or ``kinematics`` is not a parameter set.
    """

    J: NDArray[np.float64] = field(default=REPORT_J)  # type: ignore[assignment]  # [kg m^2]
    kinematics: AttitudeParameters = field(default_factory=ReportRodrigues)

    n_states: ClassVar[int] = 6
    n_inputs: ClassVar[int] = 3
    state_names: ClassVar[tuple[str, ...]] = ("rho1", "rho2", "rho3", "omega1", "omega2", "omega3")
    input_names: ClassVar[tuple[str, ...]] = ("u1", "u2", "u3")
    #: Units of the states and inputs, in the order of the names (figures, tables, the web page).
    state_units: ClassVar[tuple[str, ...]] = ("-", "-", "-", "rad/s", "rad/s", "rad/s")
    input_units: ClassVar[tuple[str, ...]] = ("N m", "N m", "N m")

    def __post_init__(self) -> None:
        object.__setattr__(self, "J", spd_matrix("J", self.J, 3))
        if isinstance(self.kinematics, type) or not isinstance(self.kinematics, AttitudeParameters):
            raise ParameterError(
                "kinematics must be an attitude parameter set (ReportRodrigues(), Gibbs() or MRP()); "
                f"got {self.kinematics!r}"
            )

    def params(self) -> NDArray[np.float64]:
        """Flat parameter vector ``[J (9), J^-1 (9), set code, shadow flag]``."""
        shadow = 1.0 if isinstance(self.kinematics, MRP) and self.kinematics.shadow else 0.0
        return np.concatenate(
            [self.J.ravel(), np.linalg.inv(self.J).ravel(), [float(self.kinematics.code), shadow]]
        )

    def H(self, rho: ArrayLike) -> NDArray[np.float64]:
        """Kinematic matrix of the parameter set: ``(..., 3) -> (..., 3, 3)``."""
        return self.kinematics.H(rho)

    def rotation_matrix(self, rho: ArrayLike) -> NDArray[np.float64]:
        """Body-to-inertial rotation matrix: ``(..., 3) -> (..., 3, 3)``."""
        return self.kinematics.to_rotation_matrix(rho)

    def energy(self, omega: ArrayLike) -> NDArray[np.float64]:
        """Rotational kinetic energy ``1/2 omega^T J omega``: ``(..., 3) -> (...)`` [J]."""
        w = np.asarray(omega, dtype=np.float64)
        return np.asarray(pure(kinetic_energy)(self.params(), w[..., 0], w[..., 1], w[..., 2]))

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """``f(x, u)``: ``x (..., 6), u (..., 3) -> (..., 6)``."""
        from ..kinematics.attitude import rho_dot

        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        r = [x[..., i] for i in range(3)]
        w = [x[..., 3 + i] for i in range(3)]
        dr = pure(rho_dot)(self.kinematics.code, *r, *w)
        dw = pure(omega_dot)(self.params(), *w, u[..., 0], u[..., 1], u[..., 2])
        return np.stack(np.broadcast_arrays(*dr, *dw), axis=-1)
