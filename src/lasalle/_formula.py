"""Physics formulas: written once, run by NumPy, SymPy and Numba.

A formula is a plain function of scalars (or of broadcasting NumPy arrays) that uses only
arithmetic, tuples, ``if`` on parameters, calls of other formulas and ``np.<function>`` calls
(``np.cos``, ``np.sin``, ``np.tanh``, ``np.log``, ``np.log1p``, ``np.sqrt`` ...).  The one source
runs on three back-ends, each made by *rebinding*: a copy of the function (same bytecode) whose
globals name another namespace for ``np`` and whose called formulas are rebound the same way.

* :func:`pure` gives it as ordinary Python with ``np`` bound to NumPy (batched arrays) or to a
  SymPy namespace (symbolic checks), with float literals optionally made exact;
* :func:`jit` gives it compiled by Numba, inlined into the batched kernel.

``@formula`` (a lazy Numba dispatcher) marks a helper that is also called directly from
compiled code; plain functions work as helpers too, since the back-ends rebind both.
"""

from __future__ import annotations

import functools
import hashlib
import sys
import types
from pathlib import Path
from typing import Any, Callable

import numpy as np
from numba import njit
from numba.core.registry import CPUDispatcher

#: Options shared by every compiled formula.  ``error_model="numpy"`` makes a division by zero
#: give inf/nan (caught by the simulator's divergence check) instead of raising inside a kernel.
JIT_OPTIONS: dict[str, Any] = dict(cache=True, error_model="numpy", nogil=True)
INLINE_OPTIONS: dict[str, Any] = dict(JIT_OPTIONS, inline="always")
#: Formulas compiled into generated glue: inlined, never cached on their own (the glue's
#: entry point is cached, keyed by the sources it is made from).
FORMULA_OPTIONS: dict[str, Any] = dict(error_model="numpy", nogil=True, forceinline=True)

formula = njit(**JIT_OPTIONS)

#: Top-level packages whose functions are library code, never rebound.
LIBRARY_ROOTS = frozenset({"numpy", "scipy", "sympy", "numba", "llvmlite", "mpmath", "flint", "builtins"})

#: Subpackages whose modules hold code the compiled kernels are made from.
COMPILED_PACKAGES = ("declare", "systems", "kinematics", "sim")


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 of lasalle's sources that compiled code is made from (memoised per process)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    files = [root / "_formula.py", root / "vmath.py", root / "_npscalar.py"] + [p for d in COMPILED_PACKAGES for p in (root / d).rglob("*.py")]
    for path in sorted(files):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def is_library(module_name: str | None) -> bool:
    """Whether functions of this module are library code (NumPy, the standard library ...)."""
    if not module_name:
        return True
    root = module_name.split(".", 1)[0]
    return root in LIBRARY_ROOTS or root in sys.stdlib_module_names


def _is_formula_function(obj: Any) -> bool:
    """A user or lasalle function that the back-ends rebind (not library code)."""
    if isinstance(obj, CPUDispatcher):
        return True
    return isinstance(obj, types.FunctionType) and not is_library(obj.__module__)


def _is_formula_module(obj: Any) -> bool:
    return isinstance(obj, types.ModuleType) and obj is not np and not is_library(obj.__name__)


def code_names(code: types.CodeType) -> set[str]:
    """Global and attribute names used by ``code`` and the code objects nested in it."""
    names = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            names |= code_names(c)
    return names


def pure(f: Any, namespace: Any = np, *, constant: Callable[[float], Any] | None = None) -> Callable[..., Any]:
    """Return the pure-Python form of formula ``f`` with ``np`` bound to ``namespace``.

    Every formula it calls, by name or through a module attribute (``tl.gravity_entries``),
    is rebound the same way, so nothing compiled is ever called.

    Parameters
    ----------
    f : numba dispatcher made by :data:`formula`, or a plain Python function
        The formula.
    namespace : module-like, default numpy
        Object providing ``cos``, ``sin``, ``tanh``, ``log``, ``log1p``, ``sqrt`` ... for ``np``.
    constant : callable, optional
        Applied to every float literal of the code (e.g. ``0.25 -> Rational(1, 4)`` for
        exact symbolic work); default: literals unchanged.

    Returns
    -------
    callable
        A function with the formula's signature that runs as Python on arrays or symbols.

    Raises
    ------
    TypeError
        If ``f`` is neither a compiled formula nor a Python function.
    """
    fn = _function(f)
    if namespace is np and constant is None:
        return _pure_numpy(fn)
    return _rebind(fn, namespace, constant, {}, jit=False)


@functools.lru_cache(maxsize=512)
def _pure_numpy(fn: types.FunctionType) -> Callable[..., Any]:
    """The NumPy form, memoised per function (it is called on every batched method call)."""
    return _rebind(fn, np, None, {}, jit=False)


def jit(f: Any, namespace: Any = np) -> Any:
    """The compiled form of formula ``f``: a Numba dispatcher, inlined where it is called.

    Its helpers (plain functions or ``@formula`` dispatchers) are rebound and compiled the same
    way, with ``np`` bound to ``namespace`` (a module Numba can compile calls of: NumPy itself,
    or :mod:`lasalle.vmath`).

    Raises
    ------
    TypeError
        If ``f`` is neither a compiled formula nor a Python function.
    """
    return _rebind(_function(f), namespace, None, {}, jit=True)


def _function(f: Any) -> types.FunctionType:
    if isinstance(f, CPUDispatcher):
        f = f.py_func
    if isinstance(f, staticmethod):
        f = f.__func__
    if not isinstance(f, types.FunctionType):
        raise TypeError(f"expected a formula (a Python function or an @formula dispatcher); got {f!r}")
    return f


class _ModuleView:
    """A module whose formulas come back rebound (its other attributes unchanged)."""

    def __init__(self, module: types.ModuleType, namespace: Any, constant: Any, memo: dict[Any, Any]) -> None:
        self._args = (module, namespace, constant, memo)

    def __getattr__(self, name: str) -> Any:
        module, namespace, constant, memo = self._args
        obj = getattr(module, name)
        if _is_formula_function(obj):
            return _rebind(_function(obj), namespace, constant, memo, jit=False)
        return obj


def _code_with_constants(code: types.CodeType, constant: Callable[[float], Any]) -> types.CodeType:
    consts = []
    for c in code.co_consts:
        if isinstance(c, float):
            c = constant(c)
        elif isinstance(c, types.CodeType):
            c = _code_with_constants(c, constant)
        consts.append(c)
    return code.replace(co_consts=tuple(consts))


def _rebind(fn: types.FunctionType, namespace: Any, constant: Any, memo: dict[Any, Any], *, jit: bool) -> Any:
    """``fn`` with ``np`` -> ``namespace`` and its formula calls rebound (memo: per call).

    In ``jit`` mode the result and every helper are Numba dispatchers (``inline="always"``);
    a module attribute call (``tl.helper``) is then not supported: Numba needs the helper as
    a global name, which the declarations' formulas use.
    """
    if fn in memo:
        return memo[fn]
    glb = dict(fn.__globals__)
    code = fn.__code__ if constant is None else _code_with_constants(fn.__code__, constant)
    out = types.FunctionType(code, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    out.__qualname__ = fn.__qualname__
    out.__module__ = fn.__module__
    result = njit(**FORMULA_OPTIONS)(out) if jit else out
    memo[fn] = result
    for name in code_names(fn.__code__):
        obj = glb.get(name)
        if obj is np or (isinstance(obj, types.ModuleType) and obj.__name__ == "numpy"):
            glb[name] = namespace
        elif _is_formula_function(obj):
            glb[name] = _rebind(_function(obj), namespace, constant, memo, jit=jit)
        elif _is_formula_module(obj):
            glb[name] = (_JitModuleView if jit else _ModuleView)(obj, namespace, constant, memo)
        elif namespace is not np and _is_numpy_callable(obj):
            glb[name] = getattr(namespace, obj.__name__)
    return result


class _JitModuleView(types.ModuleType):
    """For Numba: a real module object whose formula attributes are the compiled rebound ones."""

    def __init__(self, module: types.ModuleType, namespace: Any, constant: Any, memo: dict[Any, Any]) -> None:
        super().__init__(module.__name__)
        for name, obj in vars(module).items():
            if _is_formula_function(obj):
                setattr(self, name, _rebind(_function(obj), namespace, constant, memo, jit=True))
            elif not name.startswith("__"):
                setattr(self, name, obj)


def _is_numpy_callable(obj: Any) -> bool:
    """A NumPy function imported by name (``from numpy import sin``)."""
    return isinstance(obj, np.ufunc) or (callable(obj) and getattr(obj, "__module__", "") in ("numpy", "numpy.core"))


def source_files(*functions: Any) -> list[Path]:
    """The files the formulas ``functions`` and every formula they call are written in."""
    seen: set[Any] = set()
    files: set[Path] = set()

    def walk(fn: types.FunctionType) -> None:
        if fn in seen:
            return
        seen.add(fn)
        path = Path(fn.__code__.co_filename)
        if path.is_file():
            files.add(path.resolve())
        for name in code_names(fn.__code__):
            obj = fn.__globals__.get(name)
            if _is_formula_function(obj):
                walk(_function(obj))
            elif _is_formula_module(obj):
                for v in vars(obj).values():
                    if _is_formula_function(v):
                        walk(_function(v))

    for f in functions:
        if f is not None:
            walk(_function(f))
    return sorted(files)
