"""The rules a formula obeys, checked when its class is made.

A formula runs on three back-ends (Numba in the batched kernel, NumPy arrays, SymPy symbols),
so it may use only what all three understand:

* arithmetic (``+ - * / **``), comparisons and ``if`` on *parameters* (``if c.law == 1:``), tuples
  and tuple unpacking, integer indexing of parameters (``c.Kp[0][1]``), ``abs``, ``float``;
* the NumPy functions of :data:`NUMPY_FUNCTIONS` written ``np.<name>`` (each has a SymPy
  counterpart in :func:`sympy_namespace`);
* other formulas: plain functions of the same kind, called by name (or ``@formula``
  dispatchers), and numbers defined at module level.

A formula may not call ``math``/``cmath`` functions (``math.sin`` does not broadcast over arrays
nor take symbols: write ``np.sin``), a NumPy function without a SymPy counterpart, or anything
else, nor hold comprehensions, lambdas or nested functions.  :func:`check` reads the bytecode
and raises :class:`~lasalle.DeclarationError` naming the formula, its file and line.
"""

from __future__ import annotations

import builtins
import dis
import functools
import numbers
import types
from typing import Any

import numpy as np

from .._formula import _function, _is_formula_function, _is_formula_module, is_library
from ..errors import DeclarationError


#: ``np.<name>`` a formula may use: each runs on NumPy arrays, in Numba and (see
#: :func:`sympy_namespace`) on SymPy symbols.
NUMPY_FUNCTIONS = frozenset({
    "cos", "sin", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh", "arcsinh",
    "arctanh", "exp", "expm1", "log", "log1p", "log2", "log10", "sqrt", "cbrt", "hypot", "abs",
    "absolute", "fabs", "sign", "minimum", "maximum", "where", "square", "pi", "e",
})


@functools.lru_cache(maxsize=1)
def sympy_namespace() -> types.SimpleNamespace:
    """The namespace bound to ``np`` in a symbolic formula: every name of :data:`NUMPY_FUNCTIONS`.

    SymPy loads here, on the first symbolic use, not with ``import lasalle``.
    """
    import sympy as sp

    ns = types.SimpleNamespace(
        cos=sp.cos, sin=sp.sin, tan=sp.tan, arcsin=sp.asin, arccos=sp.acos, arctan=sp.atan,
        arctan2=lambda y, x: sp.atan2(y, x), sinh=sp.sinh, cosh=sp.cosh, tanh=sp.tanh, arcsinh=sp.asinh,
        arctanh=sp.atanh, exp=sp.exp, expm1=lambda x: sp.exp(x) - 1, log=sp.log, log1p=lambda x: sp.log(1 + x),
        log2=lambda x: sp.log(x, 2), log10=lambda x: sp.log(x, 10), sqrt=sp.sqrt,
        cbrt=lambda x: sp.real_root(x, 3), hypot=lambda a, b: sp.sqrt(a * a + b * b), abs=sp.Abs,
        absolute=sp.Abs, fabs=sp.Abs, sign=sp.sign, minimum=sp.Min, maximum=sp.Max,
        where=lambda cond, a, b: sp.Piecewise((a, cond), (b, True)), square=lambda x: x * x, pi=sp.pi, e=sp.E,
    )
    missing = NUMPY_FUNCTIONS - set(vars(ns))
    if missing:  # pragma: no cover - the two lists are edited together
        raise RuntimeError(f"sympy_namespace lacks {sorted(missing)}")
    return ns


#: Builtins a formula may call.
BUILTINS = frozenset({"abs", "float", "int", "range", "len", "True", "False", "None"})

#: Functions whose result is not analytic in the state: a storage function using them gets
#: its rate along trajectories by central differences instead of the complex step.
NON_ANALYTIC = frozenset({"abs", "absolute", "fabs", "sign", "minimum", "maximum", "where"})


def _where(fn: types.FunctionType, lineno: int | None) -> str:
    line = lineno if lineno is not None else fn.__code__.co_firstlineno
    return f"{fn.__code__.co_filename}, line {line}"


def check(f: Any, owner: str, member: str, _seen: set[Any] | None = None) -> set[str]:
    """Check that formula ``f`` uses only what every back-end runs; return the NumPy names used.

    Raises
    ------
    DeclarationError
        ``"<owner>.<member> (<file>, line <n>) calls math.sin: ..."``.
    """
    fn = _function(f)
    seen = set() if _seen is None else _seen
    if fn in seen:
        return set()
    seen.add(fn)
    label = f"{owner}.{member}" if member == fn.__name__ or member.endswith(fn.__name__) else (
        f"{owner}.{member} (helper {fn.__name__})")
    for c in fn.__code__.co_consts:
        if isinstance(c, types.CodeType):
            raise DeclarationError(
                f"{label} ({_where(fn, c.co_firstlineno)}) holds a comprehension, lambda or nested function "
                f"({c.co_name}); formulas are straight-line code: write the terms out"
            )
    used: set[str] = set()
    instructions = list(dis.get_instructions(fn))
    line = None
    for k, ins in enumerate(instructions):
        if ins.starts_line is not None:
            line = ins.starts_line
        if ins.opname not in ("LOAD_GLOBAL", "LOAD_NAME"):
            continue
        name = ins.argval
        if name in fn.__globals__:
            obj = fn.__globals__[name]
        elif hasattr(builtins, name):
            if name not in BUILTINS:
                raise DeclarationError(
                    f"{label} ({_where(fn, line)}) calls the builtin {name}(), which the symbolic and compiled "
                    f"back-ends cannot run; use {', '.join(sorted(BUILTINS - {'True', 'False', 'None'}))} or "
                    "np.minimum / np.maximum"
                )
            continue
        else:
            raise DeclarationError(f"{label} ({_where(fn, line)}) reads the undefined name {name!r} (a module-level "
                                   "constant a formula reads is defined before the class)")
        attr = None
        nxt = instructions[k + 1] if k + 1 < len(instructions) else None
        if nxt is not None and nxt.opname in ("LOAD_ATTR", "LOAD_METHOD"):
            attr = nxt.argval
        if isinstance(obj, types.ModuleType):
            if obj.__name__ == "numpy":
                if attr not in NUMPY_FUNCTIONS:
                    raise DeclarationError(
                        f"{label} ({_where(fn, line)}) uses np.{attr}, which has no counterpart on every back-end "
                        f"(NumPy, SymPy, Numba); formulas may use np.{', np.'.join(sorted(NUMPY_FUNCTIONS))}"
                    )
                used.add(attr)
            elif obj.__name__ in ("math", "cmath"):
                raise DeclarationError(
                    f"{label} ({_where(fn, line)}) calls {obj.__name__}.{attr}: it takes neither NumPy arrays nor "
                    f"SymPy symbols; write np.{attr if attr in NUMPY_FUNCTIONS else '<function>'} instead"
                )
            elif _is_formula_module(obj):
                target = getattr(obj, attr, None) if attr else None
                if _is_formula_function(target):
                    used |= check(target, owner, f"{member} -> {obj.__name__}.{attr}", seen)
                elif not isinstance(target, numbers.Number):
                    raise DeclarationError(
                        f"{label} ({_where(fn, line)}) reads {obj.__name__}.{attr}, which is neither a formula nor a "
                        "number"
                    )
            else:
                raise DeclarationError(
                    f"{label} ({_where(fn, line)}) uses the module {obj.__name__}; formulas may call np.<function> "
                    "and other formulas only"
                )
        elif _is_formula_function(obj):
            used |= check(obj, owner, f"{member} -> {getattr(obj, '__name__', name)}", seen)
        elif isinstance(obj, (numbers.Number, np.number)) and not isinstance(obj, bool):
            continue
        elif isinstance(obj, np.ufunc) and obj.__name__ in NUMPY_FUNCTIONS:
            used.add(obj.__name__)
        elif callable(obj) and is_library(getattr(obj, "__module__", None)):
            raise DeclarationError(
                f"{label} ({_where(fn, line)}) calls {name} from {getattr(obj, '__module__', '?')}, which the "
                "symbolic and compiled back-ends cannot run; formulas may call np.<function> and other formulas"
            )
        else:
            raise DeclarationError(
                f"{label} ({_where(fn, line)}) reads the global {name} of type {type(obj).__name__}; formulas may "
                "read numbers, np and other formulas (put other values in a Param)"
            )
    return used


def analytic(f: Any) -> bool:
    """Whether formula ``f`` uses only analytic functions (no abs, sign, min/max, where)."""
    try:
        used = check(f, "", "")
    except DeclarationError:
        return False
    names = set()
    stack = [_function(f)]
    seen: set[Any] = set()
    while stack:
        fn = stack.pop()
        if fn in seen:
            continue
        seen.add(fn)
        for ins in dis.get_instructions(fn):
            if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME"):
                names.add(ins.argval)
                obj = fn.__globals__.get(ins.argval)
                if _is_formula_function(obj):
                    stack.append(_function(obj))
    return not (used & NON_ANALYTIC) and "abs" not in names
