"""The open loop ``u = 0``: for energy checks of the plants and as a baseline in sweeps."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._formula import formula, pure
from ..plants import rigid_body as rb
from ..plants import scalar_arm as sa
from ..plants import two_link as tl
from ..plants.rigid_body import RigidBody
from ..plants.scalar_arm import ScalarArm
from ..plants.two_link import TwoLinkArm
from ._base import check_plant


@formula
def two_link_free_rate(pp, dq1, dq2):
    """``dE/dt = -dq^T D dq`` with ``u = 0`` [W]."""
    return -(pp[tl.D11] * dq1 * dq1 + (pp[tl.D12] + pp[tl.D21]) * dq1 * dq2 + pp[tl.D22] * dq2 * dq2)


@dataclass(frozen=True, kw_only=True)
class ZeroInput:
    """No control, ``u = 0``; its ``V`` is the plant's energy.

    * TwoLinkArm: ``V = 1/2 dq^T M dq + P(q)``, ``V_dot = -dq^T D dq``.
    * ScalarArm: ``V = 1/2 m(q) dq^2``, ``V_dot = xi dq`` (``xi`` stays at ``xi(0)``).
    * RigidBody: ``V = 1/2 omega^T J omega``, ``V_dot = 0``.
    """

    plant_type: ClassVar[tuple[type, ...]] = (TwoLinkArm, ScalarArm, RigidBody)

    def params(self) -> NDArray[np.float64]:
        """No parameters (a one-element placeholder keeps the compiled layout uniform)."""
        return np.zeros(1)

    def u(self, plant: Any, x: ArrayLike) -> NDArray[np.float64]:
        """``u = 0``: ``x (..., n) -> (..., m)``."""
        check_plant(self, plant)
        x = np.asarray(x, dtype=np.float64)
        return np.zeros(x.shape[:-1] + (plant.n_inputs,))

    def V(self, plant: Any, x: ArrayLike) -> NDArray[np.float64]:
        """The plant's energy [J]: ``x (..., n) -> (...)``."""
        check_plant(self, plant)
        x = np.asarray(x, dtype=np.float64)
        p = plant.params()
        if isinstance(plant, TwoLinkArm):
            return np.asarray(pure(tl.total_energy)(p, x[..., 0], x[..., 1], x[..., 2], x[..., 3]))
        if isinstance(plant, ScalarArm):
            return np.asarray(pure(sa.kinetic_energy)(p, x[..., 0], x[..., 1]))
        return np.asarray(pure(rb.kinetic_energy)(p, x[..., 3], x[..., 4], x[..., 5]))

    def V_dot(self, plant: Any, x: ArrayLike) -> NDArray[np.float64]:
        """Analytic ``dV/dt`` with ``u = 0`` [W]: ``x (..., n) -> (...)``."""
        check_plant(self, plant)
        x = np.asarray(x, dtype=np.float64)
        if isinstance(plant, TwoLinkArm):
            return np.asarray(pure(two_link_free_rate)(plant.params(), x[..., 2], x[..., 3]))
        if isinstance(plant, ScalarArm):
            return x[..., 2] * x[..., 1]
        return np.zeros(x.shape[:-1])
