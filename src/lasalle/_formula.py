"""The decorator for physics formulas: written once, run by NumPy, Numba and SymPy.

A formula is a plain function of scalars (or of broadcasting NumPy arrays) that uses only
arithmetic, tuple returns, calls of other formulas and ``np.<function>`` calls
(``np.cos``, ``np.sin``, ``np.tanh``, ``np.log``, ``np.log1p``, ``np.sqrt``).  ``@formula`` makes it a lazy
Numba dispatcher: the compiled simulator calls it with floats.  :func:`pure` gives the same
source as ordinary Python, with its nested formula calls resolved to Python too and ``np``
bound to the namespace asked for (NumPy for batched arrays, a SymPy namespace for symbolic
checks), so that no formula is ever written twice.
"""

from __future__ import annotations

import functools
import hashlib
import sys
import types
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Callable

import numpy as np
from numba import njit
from numba.core.registry import CPUDispatcher

#: Options shared by every compiled formula.  ``error_model="numpy"`` makes a division by zero
#: give inf/nan (caught by the simulator's divergence check) instead of raising inside a kernel.
JIT_OPTIONS: dict[str, Any] = dict(cache=True, error_model="numpy", nogil=True)
INLINE_OPTIONS: dict[str, Any] = dict(JIT_OPTIONS, inline="always")

formula = njit(**JIT_OPTIONS)


#: Subpackages whose modules define ``@formula`` or kernel code.
COMPILED_PACKAGES = ("plants", "controllers", "kinematics", "sim")


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 of the sources that compiled code is made from (memoised per process)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    files = [root / "_formula.py"] + [p for d in COMPILED_PACKAGES for p in (root / d).rglob("*.py")]
    for path in sorted(files):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def compiled_dispatchers() -> list[Any]:
    """Every Numba dispatcher defined in the package's loaded compiled modules."""
    out = []
    for name, module in list(sys.modules.items()):
        if module is None or not name.startswith("lasalle.") or name.split(".")[1] not in COMPILED_PACKAGES:
            continue
        for obj in vars(module).values():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                out.append(obj)
    return out


def discard_stale_cache(dispatchers: Iterable[Any]) -> None:
    """Delete Numba's cached machine code of the package if any compiled source changed.

    Numba invalidates a cached function only when *its own* file changes, but the kernels
    inline, and the formulas call, functions of other files.  The cache directory of each
    entry point in ``dispatchers`` therefore carries a stamp named after
    :func:`source_digest`; when a stamp is missing, the cached ``.nbi``/``.nbc`` files of every
    compiled module of the package (:func:`compiled_dispatchers`) are removed, so everything
    is recompiled from the current sources.  Failing to clean (a read-only directory) leaves
    Numba's own behaviour.
    """
    digest = source_digest()
    stamps = []
    for d in dispatchers:
        path = getattr(getattr(d, "_cache", None), "_cache_path", None)
        if path is not None:
            stamps.append(Path(path) / f"lasalle-{digest}.stamp")
    if all(stamp.exists() for stamp in stamps):
        return
    try:
        for d in compiled_dispatchers():
            path = getattr(getattr(d, "_cache", None), "_cache_path", None)
            if path is None:
                continue
            module = d.py_func.__module__.rsplit(".", 1)[-1]
            for old in Path(path).glob(f"{module}.*.nb[ic]"):
                old.unlink(missing_ok=True)
        for stamp in stamps:
            for old in stamp.parent.glob("lasalle-*.stamp"):
                old.unlink(missing_ok=True)
            stamp.parent.mkdir(parents=True, exist_ok=True)
            stamp.touch()
    except OSError:
        return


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
    if isinstance(f, CPUDispatcher):
        f = f.py_func
    if not isinstance(f, types.FunctionType):
        raise TypeError(f"pure() expects a function decorated with @formula; got {f!r}")
    return _rebind(f, namespace, constant, {})


class _ModuleView:
    """A module whose formulas come back rebound (its other attributes unchanged)."""

    def __init__(self, module: types.ModuleType, namespace: Any, constant: Any, memo: dict[Any, Any]) -> None:
        self._args = (module, namespace, constant, memo)

    def __getattr__(self, name: str) -> Any:
        module, namespace, constant, memo = self._args
        obj = getattr(module, name)
        if isinstance(obj, CPUDispatcher):
            return _rebind(obj.py_func, namespace, constant, memo)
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


def _rebind(fn: types.FunctionType, namespace: Any, constant: Any, memo: dict[Any, Any]) -> types.FunctionType:
    """``fn`` with ``np`` -> ``namespace`` and its formula calls rebound (memo: per call of pure)."""
    if fn in memo:
        return memo[fn]
    glb = dict(fn.__globals__)
    glb["np"] = namespace
    code = fn.__code__ if constant is None else _code_with_constants(fn.__code__, constant)
    out = types.FunctionType(code, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    memo[fn] = out
    for name in fn.__code__.co_names:
        obj = glb.get(name)
        if isinstance(obj, CPUDispatcher):
            glb[name] = _rebind(obj.py_func, namespace, constant, memo)
        elif isinstance(obj, types.ModuleType) and obj is not np and obj.__name__.startswith("lasalle."):
            glb[name] = _ModuleView(obj, namespace, constant, memo)
    return out
