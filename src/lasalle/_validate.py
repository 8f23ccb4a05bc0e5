"""Argument checks shared by the plants, controllers and solvers (raise, never assert)."""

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


def square_matrix(name: str, value: ArrayLike, n: int, *, scalar_means_identity: bool = True) -> NDArray[np.float64]:
    """A read-only ``(n, n)`` matrix; a scalar ``s`` means ``s * I`` when allowed."""
    a = np.asarray(value, dtype=np.float64) if np.ndim(value) == 0 else value
    if scalar_means_identity and np.ndim(a) == 0:
        s = finite_scalar(name, a)
        a = s * np.eye(n)
    return finite_array(name, a, (n, n))


def spd_matrix(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    """A read-only symmetric positive definite ``(n, n)`` matrix (a scalar means ``s * I``).

    Raises
    ------
    ParameterError
        If the matrix is not symmetric (to 1e-12 relative) or an eigenvalue is <= 0.
    """
    a = square_matrix(name, value, n)
    scale = max(1.0, float(np.max(np.abs(a))))
    if not np.allclose(a, a.T, rtol=0.0, atol=1e-12 * scale):
        raise ParameterError(f"{name} must be symmetric positive definite; it is not symmetric: {a.tolist()}")
    eig = np.linalg.eigvalsh(a)
    if not np.all(eig > 0):
        raise ParameterError(
            f"{name} must be symmetric positive definite; its eigenvalues are {np.round(eig, 6).tolist()}"
        )
    return a


def psd_matrix(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    """A read-only symmetric positive semi-definite ``(n, n)`` matrix (a scalar means ``s * I``)."""
    a = square_matrix(name, value, n)
    scale = max(1.0, float(np.max(np.abs(a))))
    if not np.allclose(a, a.T, rtol=0.0, atol=1e-12 * scale):
        raise ParameterError(f"{name} must be symmetric positive semi-definite; it is not symmetric: {a.tolist()}")
    eig = np.linalg.eigvalsh(a)
    if not np.all(eig >= -1e-12 * scale):
        raise ParameterError(
            f"{name} must be symmetric positive semi-definite; its eigenvalues are {np.round(eig, 6).tolist()}"
        )
    return a


class ArrayFieldsEq:
    """Value equality and hashing for frozen dataclasses whose fields may be NumPy arrays.

    Use with ``@dataclass(frozen=True, kw_only=True, eq=False)``.
    """

    def _key(self) -> tuple[Any, ...]:
        from dataclasses import fields

        out: list[Any] = []
        for f in fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            # + 0.0 maps -0.0 to 0.0, so equality is numerical, as for float fields
            out.append((v.shape, (v + 0.0).tobytes()) if isinstance(v, np.ndarray) else v)
        return tuple(out)

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, self._key()))
