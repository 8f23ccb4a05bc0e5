"""The open loop ``u = 0`` for any plant: for energy checks and as a baseline.

:class:`ZeroInput` is written for every plant at once: its ``V`` is the plant's declared
``energy``, its supply rate the plant's ``supply`` (for which the energy is a storage function:
``u^T dq`` for the two-link arm, ``xi dq`` for the scalar arm, ``u^T omega`` for the rigid body),
and its ``V_dot`` is derived like every controller's.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

from ..declare import Controller
from ..errors import IncompatibleSystemError


@functools.lru_cache(maxsize=None)
def _formulas(plant_cls: type) -> Mapping[str, Any]:
    energy = plant_cls.formula("energy")
    if energy is None:
        raise IncompatibleSystemError(
            f"ZeroInput takes the plant's energy as V; {plant_cls.__name__} declares no energy formula "
            "(@staticmethod def energy(p, x))"
        )
    zeros = ", ".join(["0.0"] * plant_cls.n_inputs)
    source = (
        f"def control(p, c, x):\n    return ({zeros},)\n"
        "def storage(p, c, x):\n    return _energy(p, x)\n"
        "def supply(p, c, x, u):\n    return _supply(p, x, u)\n"
    )
    glb: dict[str, Any] = {"__name__": __name__, "_energy": energy, "_supply": plant_cls.formula("supply")}
    exec(compile(source, f"<ZeroInput for {plant_cls.__name__}>", "exec"), glb)  # noqa: S102 - our own source
    out = {"control": glb["control"], "storage": glb["storage"]}
    if plant_cls.formula("supply") is not None:
        out["supply"] = glb["supply"]
    return out


class ZeroInput(Controller):
    """No control, ``u = 0``; its ``V`` is the plant's energy.

    * TwoLinkArm: ``V = 1/2 dq^T M dq + P(q)``, ``V_dot = -dq^T D dq``.
    * ScalarArm: ``V = 1/2 m(q) dq^2``, ``V_dot = xi dq`` (``xi`` stays at ``xi(0)``).
    * RigidBody: ``V = 1/2 omega^T J omega``, ``V_dot = 0``.
    * Any declared plant with an ``energy`` formula.

    Raises
    ------
    IncompatibleSystemError
        When used with a plant that declares no energy.
    """

    plant = None
    title = "ZeroInput (u = 0)"
    storage_label = "energy V"
    storage_unit = "J"

    @classmethod
    def formulas_for(cls, plant_cls: type) -> Mapping[str, Any]:
        """``u = 0``, the plant's energy and supply rate."""
        return _formulas(plant_cls)
