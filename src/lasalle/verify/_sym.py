"""The package's ``@formula`` functions run on SymPy symbols, exactly.

:func:`symbolic` is :func:`lasalle._formula.pure` for SymPy: the same bytecode, with

* ``np`` bound to :data:`SYMPY` (``cos``, ``sin``, ``tanh``, ``log``, ``log1p``, ``sqrt``, ``exp``),
* every called formula rebound the same way, whether named directly or through a module,
* every float constant of the code replaced by the rational of its decimal literal
  (``0.25 -> 1/4``), so that cancellations such as ``M M^-1 = I`` are exact.

Nothing is cached between calls: a rebinding lives as long as the closed loop built from it.
"""

from __future__ import annotations

import types
from typing import Any, Callable

import numpy as np
import sympy as sp
from numba.core.registry import CPUDispatcher

from .._formula import pure
from ..declare.formulas import sympy_namespace

#: The namespace bound to ``np`` in a symbolic formula (:func:`lasalle.declare.formulas.sympy_namespace`).
SYMPY = sympy_namespace()


def exact(value: Any) -> sp.Rational:
    """The rational number written by ``value``'s shortest decimal form (``0.242 -> 121/500``).

    Raises
    ------
    ValueError
        If ``value`` is not a finite real number.
    """
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"cannot make an exact number of {value!r}")
    return sp.Rational(repr(v))


def symbolic(f: Any) -> Callable[..., Any]:
    """The SymPy form of formula ``f`` (a ``@formula`` dispatcher or a plain Python function).

    Raises
    ------
    TypeError
        If ``f`` is neither.
    """
    if not isinstance(f, (CPUDispatcher, types.FunctionType)):
        raise TypeError(f"symbolic() expects a @formula function or a plain Python function; got {f!r}")
    return pure(f, SYMPY, constant=_rational)


def _rational(c: float) -> Any:
    """A float literal as the rational of its decimal form; inf and nan stay floats."""
    return sp.Rational(repr(c)) if np.isfinite(c) else c
