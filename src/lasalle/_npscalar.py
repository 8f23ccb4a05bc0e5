"""``np`` for formulas compiled into the scalar path: NumPy, with scalar selects.

A declared formula is written with ``np`` (``np.sin(x)``, ``np.where(c, a, b)``).  The scalar
path of the simulator compiles it with ``np`` bound to this module: NumPy's own functions (libm
calls, the fastest scalar transcendentals), except the elementwise selects, which on Numba's
NumPy return 0-d arrays for scalar arguments (``np.where(c, 1.0, x)`` then fails to unify with
a float) and here are :mod:`lasalle.vmath`'s scalar ones, with NumPy's NaN rules.  The lane
path binds ``np`` to :mod:`lasalle.vmath` instead.
"""

from __future__ import annotations

from typing import Any

import numpy as _np

from .vmath import clip, copysign, fmax, fmin, maximum, minimum, sign, square, where

__all__ = ["clip", "copysign", "fmax", "fmin", "maximum", "minimum", "sign", "square", "where"]


def __getattr__(name: str) -> Any:
    """Everything else is NumPy's (``np.sin``, ``np.pi``, ``np.linalg``)."""
    return getattr(_np, name)
