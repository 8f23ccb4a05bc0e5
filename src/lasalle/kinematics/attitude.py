r"""Attitude parameter sets: the report's equation, Gibbs (classical Rodrigues) and MRP.

Every set writes its kinematics as :math:`\dot\rho = H(\rho)\,\omega` with

.. math:: H(\rho) = \alpha(\rho^T\rho)\, I + \beta\, [\rho]_\times + \gamma\, \rho\rho^T

where ``omega`` is the body angular velocity [rad/s] and the rotation matrix ``R`` maps body
to inertial components, :math:`\dot R = R[\omega]_\times`.

==========  =====================  =====  =====  ==========================================
set         alpha                  beta   gamma  source
==========  =====================  =====  =====  ==========================================
report      1                      1      1      the course report's equation, as printed
gibbs       1/2                    1/2    1/2    Schaub & Junkins, *Analytical Mechanics of
                                                 Space Systems*, eq. (3.126)
mrp         (1 - rho^T rho)/4      1/2    1/2    Schaub & Junkins, eq. (3.154)
==========  =====================  =====  =====  ==========================================

The report calls its parameters "modified Rodrigues parameters", but its matrix is twice the
Gibbs matrix; :class:`ReportRodrigues` keeps the equation exactly and, having no attitude
of its own, maps to a rotation matrix as the report names it (MRP).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

import collections

from .._formula import pure
from ..errors import ShapeError

REPORT, GIBBS, MRP_CODE = 0, 1, 2

#: What a rigid body's formulas read of its parameter set: ``p.kinematics.code`` (0 report, 1
#: Gibbs, 2 MRP) and ``p.kinematics.shadow`` (1.0: switch to the MRP shadow set at |s| = 1).
AttitudeCode = collections.namedtuple("AttitudeCode", ["code", "shadow"])


def coefficients(code, s2):
    """``(alpha, beta, gamma)`` of ``H`` for parameter set ``code`` at ``s2 = rho^T rho``."""
    if code == REPORT:
        return 1.0 + 0.0 * s2, 1.0, 1.0
    if code == GIBBS:
        return 0.5 + 0.0 * s2, 0.5, 0.5
    return 0.25 * (1.0 - s2), 0.5, 0.5


def rho_dot(code, r1, r2, r3, w1, w2, w3):
    """``H(rho) omega`` component-wise: ``alpha w + beta rho x w + gamma rho (rho . w)``."""
    s2 = r1 * r1 + r2 * r2 + r3 * r3
    a, b, c = coefficients(code, s2)
    rw = r1 * w1 + r2 * w2 + r3 * w3
    return (
        a * w1 + b * (r2 * w3 - r3 * w2) + c * r1 * rw,
        a * w2 + b * (r3 * w1 - r1 * w3) + c * r2 * rw,
        a * w3 + b * (r1 * w2 - r2 * w1) + c * r3 * rw,
    )


def h_transpose_times(code, r1, r2, r3, v1, v2, v3):
    """``H(rho)^T v`` component-wise (``[rho]x^T = -[rho]x``)."""
    s2 = r1 * r1 + r2 * r2 + r3 * r3
    a, b, c = coefficients(code, s2)
    rv = r1 * v1 + r2 * v2 + r3 * v3
    return (
        a * v1 - b * (r2 * v3 - r3 * v2) + c * r1 * rv,
        a * v2 - b * (r3 * v1 - r1 * v3) + c * r2 * rv,
        a * v3 - b * (r1 * v2 - r2 * v1) + c * r3 * rv,
    )


def skew(v: ArrayLike) -> NDArray[np.float64]:
    """Cross-product matrix ``[v]x`` with ``[v]x w = v x w``: ``(..., 3) -> (..., 3, 3)``."""
    v = np.asarray(v, dtype=np.float64)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], axis=-2
    )


def _vec3(name: str, rho: ArrayLike) -> NDArray[np.float64]:
    r = np.asarray(rho, dtype=np.float64)
    if r.ndim == 0 or r.shape[-1] != 3:
        raise ShapeError(f"{name} must have shape (..., 3); got shape {r.shape}")
    return r


def _H(code: int, rho: ArrayLike) -> NDArray[np.float64]:
    r = _vec3("rho", rho)
    s2 = np.sum(r * r, axis=-1)
    a, b, c = pure(coefficients)(code, s2)
    a = np.broadcast_to(a, s2.shape)[..., None, None]
    return a * np.eye(3) + b * skew(r) + c * r[..., :, None] * r[..., None, :]


def _mrp_to_matrix(s: NDArray[np.float64]) -> NDArray[np.float64]:
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    S = skew(s)
    return np.eye(3) + (8.0 * S @ S + 4.0 * (1.0 - s2) * S) / (1.0 + s2) ** 2


def _quaternion_from_matrix(R: ArrayLike) -> NDArray[np.float64]:
    """Scalar-last unit quaternion with non-negative scalar part, via SciPy."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        raise ShapeError(f"R must have shape (..., 3, 3); got shape {R.shape}")
    quat = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(R.shape[:-2] + (4,))
    return np.where(quat[..., 3:4] < 0, -quat, quat)


@runtime_checkable
class AttitudeParameters(Protocol):
    """A three-parameter attitude set with kinematics ``rho_dot = H(rho) omega``."""

    code: ClassVar[int]
    name: ClassVar[str]

    def H(self, rho: ArrayLike) -> NDArray[np.float64]: ...

    def to_rotation_matrix(self, rho: ArrayLike) -> NDArray[np.float64]: ...

    def from_rotation_matrix(self, R: ArrayLike) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class ReportRodrigues:
    """The report's equation ``rho_dot = (I + [rho]x + rho rho^T) omega``, exactly as printed.

    It is twice the Gibbs kinematics; the rotation-matrix map is the MRP one, the set the
    report names.
    """

    code: ClassVar[int] = REPORT
    name: ClassVar[str] = "report"

    def H(self, rho: ArrayLike) -> NDArray[np.float64]:
        """``H(rho)``: ``(..., 3) -> (..., 3, 3)``."""
        return _H(self.code, rho)

    def to_rotation_matrix(self, rho: ArrayLike) -> NDArray[np.float64]:
        """Body-to-inertial ``R``, reading ``rho`` as MRP (as the report names it)."""
        return _mrp_to_matrix(_vec3("rho", rho))

    def from_rotation_matrix(self, R: ArrayLike) -> NDArray[np.float64]:
        """MRP of ``R`` with ``|rho| <= 1``."""
        return MRP().from_rotation_matrix(R)


@dataclass(frozen=True)
class Gibbs:
    """Classical Rodrigues (Gibbs) vector ``g = e tan(theta/2)``; singular at theta = pi."""

    code: ClassVar[int] = GIBBS
    name: ClassVar[str] = "gibbs"

    def H(self, rho: ArrayLike) -> NDArray[np.float64]:
        """``H(g) = 1/2 (I + [g]x + g g^T)``: ``(..., 3) -> (..., 3, 3)``."""
        return _H(self.code, rho)

    def to_rotation_matrix(self, rho: ArrayLike) -> NDArray[np.float64]:
        """``R = I + 2 ([g]x + [g]x^2) / (1 + g^T g)``: ``(..., 3) -> (..., 3, 3)``."""
        g = _vec3("rho", rho)
        S = skew(g)
        g2 = np.sum(g * g, axis=-1)[..., None, None]
        return np.eye(3) + 2.0 * (S + S @ S) / (1.0 + g2)

    def from_rotation_matrix(self, R: ArrayLike) -> NDArray[np.float64]:
        """``g = q_vec / q_0`` (inf at theta = pi): ``(..., 3, 3) -> (..., 3)``."""
        quat = _quaternion_from_matrix(R)
        with np.errstate(divide="ignore", invalid="ignore"):
            return quat[..., :3] / quat[..., 3:4]


@dataclass(frozen=True)
class MRP:
    """Modified Rodrigues parameters ``s = e tan(theta/4)`` with shadow-set switching.

    Parameters
    ----------
    shadow : bool
        Switch to the shadow set ``-s / |s|^2`` whenever ``|s| > 1`` (default True), so that
        ``|s| <= 1`` and the description stays far from its singularity at theta = 2 pi.
    """

    shadow: bool = True
    code: ClassVar[int] = MRP_CODE
    name: ClassVar[str] = "mrp"

    def H(self, rho: ArrayLike) -> NDArray[np.float64]:
        """``H(s) = 1/4 ((1 - s^T s) I + 2 [s]x + 2 s s^T)``: ``(..., 3) -> (..., 3, 3)``."""
        return _H(self.code, rho)

    def to_rotation_matrix(self, rho: ArrayLike) -> NDArray[np.float64]:
        """``R = I + (8 [s]x^2 + 4 (1 - s^T s) [s]x) / (1 + s^T s)^2``."""
        return _mrp_to_matrix(_vec3("rho", rho))

    def from_rotation_matrix(self, R: ArrayLike) -> NDArray[np.float64]:
        """``s = q_vec / (1 + q_0)`` with ``q_0 >= 0``, so ``|s| <= 1``."""
        quat = _quaternion_from_matrix(R)
        return quat[..., :3] / (1.0 + quat[..., 3:4])

    @staticmethod
    def shadow_of(rho: ArrayLike) -> NDArray[np.float64]:
        """The shadow set ``-s / (s^T s)``, the same attitude: ``(..., 3) -> (..., 3)``."""
        s = _vec3("rho", rho)
        return -s / np.sum(s * s, axis=-1, keepdims=True)


#: The parameter sets by the names used at the CLI and web edge.
KINEMATICS = MappingProxyType({"report": ReportRodrigues, "gibbs": Gibbs, "mrp": MRP})


def attitude_code(kinematics: AttitudeParameters) -> AttitudeCode:
    """The numbers a rigid body's formulas read of its parameter set (see :data:`AttitudeCode`)."""
    return AttitudeCode(float(kinematics.code), 1.0 if getattr(kinematics, "shadow", False) else 0.0)
