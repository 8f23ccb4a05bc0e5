"""The package's ``@formula`` functions run on SymPy symbols, exactly.

:func:`lasalle._formula.pure` rebinds ``np`` in a formula and in the formulas it calls by
name, but not in those it calls through a module attribute (``tl.gravity_entries(...)``,
``sa.mass(...)``), which then stay Numba dispatchers that cannot take symbols; and a formula's
float literals (``0.5``, ``2.0``) would turn every exact rational into a rounded ``Float``.
:func:`symbolic` therefore rebinds a formula for SymPy itself: the same bytecode, with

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

#: The namespace bound to ``np`` in a symbolic formula.
SYMPY = types.SimpleNamespace(
    cos=sp.cos,
    sin=sp.sin,
    tan=sp.tan,
    tanh=sp.tanh,
    exp=sp.exp,
    log=sp.log,
    log1p=lambda x: sp.log(1 + x),
    sqrt=sp.sqrt,
    abs=sp.Abs,
    pi=sp.pi,
)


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


def _exact_code(code: types.CodeType) -> types.CodeType:
    consts = []
    for c in code.co_consts:
        if isinstance(c, float) and np.isfinite(c):
            c = sp.Rational(repr(c))
        elif isinstance(c, types.CodeType):
            c = _exact_code(c)
        consts.append(c)
    return code.replace(co_consts=tuple(consts))


class _ModuleView:
    """A module whose formulas come back rebound for SymPy (other attributes unchanged)."""

    def __init__(self, module: types.ModuleType, memo: dict[Any, Any]) -> None:
        self._module = module
        self._memo = memo

    def __getattr__(self, name: str) -> Any:
        obj = getattr(self._module, name)
        if isinstance(obj, CPUDispatcher):
            return _rebind(obj.py_func, self._memo)
        return obj


def _rebind(fn: types.FunctionType, memo: dict[Any, Any]) -> types.FunctionType:
    if fn in memo:
        return memo[fn]
    glb = dict(fn.__globals__)
    glb["np"] = SYMPY
    out = types.FunctionType(_exact_code(fn.__code__), glb, fn.__name__, fn.__defaults__, fn.__closure__)
    memo[fn] = out
    for name in fn.__code__.co_names:
        obj = glb.get(name)
        if isinstance(obj, CPUDispatcher):
            glb[name] = _rebind(obj.py_func, memo)
        elif isinstance(obj, types.ModuleType) and obj is not np:
            glb[name] = _ModuleView(obj, memo)
    return out


def symbolic(f: Any) -> Callable[..., Any]:
    """The SymPy form of formula ``f`` (a ``@formula`` dispatcher or a plain Python function).

    Raises
    ------
    TypeError
        If ``f`` is neither.
    """
    if isinstance(f, CPUDispatcher):
        return _rebind(f.py_func, {})
    if isinstance(f, types.FunctionType):
        return _rebind(f, {})
    raise TypeError(f"symbolic() expects a @formula function or a plain Python function; got {f!r}")
