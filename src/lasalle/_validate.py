"""Argument checks shared by the solvers, the report's settings and the declarations' parameters
(raise, never assert); the parameters' own rules live in :mod:`lasalle.declare.fields`."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError, ShapeError


def finite_scalar(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a float after checking it is a finite real number.

    Raises
    ------
    ParameterError
        If the value is not a real number, not finite, or violates the sign requirement.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number; got {value!r}") from None
    if not np.isfinite(v):
        raise ParameterError(f"{name} must be finite; got {v}")
    if positive and not v > 0:
        raise ParameterError(f"{name} must be > 0; got {v}")
    if nonnegative and not v >= 0:
        raise ParameterError(f"{name} must be >= 0; got {v}")
    return v


def finite_array(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Return a read-only float64 copy of ``value`` with exactly ``shape``.

    Raises
    ------
    ShapeError
        If the shape differs.
    ParameterError
        If an entry is not a finite real number.
    """
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be an array of real numbers; got {value!r}") from None
    if a.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}; got shape {a.shape} ({value!r})")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be finite; got {a.tolist()}")
    a.flags.writeable = False
    return a
