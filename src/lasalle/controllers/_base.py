"""What every controller shares: the Controller protocol and the plant-type check."""

from __future__ import annotations

from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import IncompatibleSystemError


@runtime_checkable
class Plant(Protocol):
    """A plant ``x_dot = f(x, u)`` with a flat parameter vector."""

    n_states: ClassVar[int]
    n_inputs: ClassVar[int]
    state_names: ClassVar[tuple[str, ...]]
    input_names: ClassVar[tuple[str, ...]]

    def params(self) -> NDArray[np.float64]: ...

    def dynamics(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]: ...


@runtime_checkable
class Controller(Protocol):
    """A state-feedback law that carries its Lyapunov / storage function."""

    plant_type: ClassVar[type | tuple[type, ...]]

    def params(self) -> NDArray[np.float64]: ...

    def u(self, plant: Any, x: ArrayLike) -> NDArray[np.float64]: ...

    def V(self, plant: Any, x: ArrayLike) -> NDArray[np.float64]: ...

    def V_dot(self, plant: Any, x: ArrayLike) -> NDArray[np.float64]: ...


def check_plant(controller: Any, plant: Any) -> None:
    """Raise if ``plant`` is not the plant type ``controller`` was designed for.

    Raises
    ------
    IncompatibleSystemError
        With both type names.
    """
    types = controller.plant_type if isinstance(controller.plant_type, tuple) else (controller.plant_type,)
    if not isinstance(plant, types):
        names = " or ".join(t.__name__ for t in types)
        raise IncompatibleSystemError(
            f"{type(controller).__name__} controls a {names}; got plant {type(plant).__name__}"
        )
