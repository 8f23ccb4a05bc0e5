"""Glue generated from a declaration: the six functions the compiled kernel calls, and its entry.

For a (plant class, controller class) pair, :func:`glue_for` writes a small Python module that
routes numbers between the kernel's tuples and the declared formulas:

* ``plant(pp, x, u) -> dx``, ``control(pp, pc, x) -> u``, ``storage(pp, pc, x) -> V``,
  ``event(pp, x) -> g``, ``switch(pp, x_array)`` (in place), ``supply(pp, pc, x, u) -> s``
  (NaN where the design makes no passivity claim), each rebuilding the formulas' named
  parameters (``p.m``, ``c.Kp[0][1]``) from the flat parameter tuple, all inlined;
* ``run(lo, hi, PP, PC, X0, ...)``, the scalar entry point: the generic stepper of
  :mod:`lasalle.sim._kernel` with the tuple lengths as literals, its formulas compiled with
  ``np`` bound to :mod:`lasalle._npscalar` (NumPy: libm's transcendentals);
* ``run_lanes(...)``, the lane entry point: :mod:`lasalle.sim._lanes` with ``W =``
  :func:`lasalle.vmath.lanes` runs a step, its own copies of the six functions (``vplant`` ...)
  compiled with ``np`` bound to :mod:`lasalle.vmath`, so that the stage pass vectorises.

Each entry compiles on its first call only.

No physics is written here and no system is named: every pair gets the same treatment.

Caching.  Numba caches compiled code per source file and checks only that file's time stamp,
but the entry point inlines formulas from other files.  The module's file name therefore holds
a key hashed from everything its machine code is made from: lasalle's compiled sources, the
generated text, every source file the formulas (and the formulas they call) are written in,
and the code objects themselves.  An edited user file gives a new key, so stale machine code
is never run; an unchanged one is loaded from Numba's cache by a second process, without
compiling.  The modules live in ``$LASALLE_CACHE_DIR`` (default ``~/.cache/lasalle/glue``).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import marshal
import os
import re
import sys
import tempfile
import threading
import time
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _npscalar, vmath
from .._formula import jit, source_digest, source_files
from ..declare.base import Controller, Plant, render
from ..errors import DeclarationError, IncompatibleSystemError

#: Glue modules older than this, of a pair whose key changed, are removed [s].
PRUNE_AGE_S = 86400.0

_lock = threading.Lock()


@dataclass(frozen=True)
class Glue:
    """The compiled closed loop of one (plant class, controller class) pair.

    Attributes
    ----------
    run : numba dispatcher
        ``run(lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs, monitored)``:
        the scalar path (one run at a time; formulas on NumPy/libm).
    run_lanes : numba dispatcher
        The same arguments: the lane path (:mod:`lasalle.sim._lanes`, ``lanes`` runs at a
        time; formulas on :mod:`lasalle.vmath`).
    lanes : int
        The lanes of ``run_lanes`` (:func:`lasalle.vmath.lanes` when generated).
    module : module
        The generated module (``control``, ``plant``, ``storage``, ``event``, ``switch``,
        ``supply``, and the lane path's ``vcontrol``, ``vplant`` ...).
    n, m, NP, NC : int
        States, inputs, and the lengths of the plant's and controller's parameter rows.
    has_supply : bool
        Whether a supply rate is declared (the passivity monitor needs one).
    path : Path
        The generated file.
    """

    run: Any
    run_lanes: Any
    lanes: int
    module: types.ModuleType
    n: int
    m: int
    NP: int
    NC: int
    has_supply: bool
    path: Path


def cache_dir() -> Path:
    """Where generated glue lives: ``$LASALLE_CACHE_DIR``, else ``~/.cache/lasalle/glue``
    (a temporary folder when that cannot be written)."""
    env = os.environ.get("LASALLE_CACHE_DIR")
    base = Path(env) if env else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "lasalle"
    for d in (base / "glue", Path(tempfile.gettempdir()) / f"lasalle-{os.getuid() if hasattr(os, 'getuid') else 0}"
              / "glue"):
        try:
            d.mkdir(parents=True, exist_ok=True)
            if os.access(d, os.W_OK):
                return d
        except OSError:
            continue
    raise OSError("no writable folder for lasalle's compiled glue: set LASALLE_CACHE_DIR")


def glue_for(plant_cls: type, controller_cls: type) -> Glue:
    """The compiled glue of a declared pair, generated (or loaded from the cache) once per process.

    Raises
    ------
    IncompatibleSystemError
        If either class is not a declaration, or the controller is not for this plant.
    DeclarationError
        If a formula cannot be compiled (naming it).
    """
    if not (isinstance(plant_cls, type) and issubclass(plant_cls, Plant) and not plant_cls.abstract):
        raise IncompatibleSystemError(
            f"the plant must be a declared lasalle.Plant; got {getattr(plant_cls, '__name__', plant_cls)!r}")
    if not (isinstance(controller_cls, type) and issubclass(controller_cls, Controller) and not controller_cls.abstract):
        raise IncompatibleSystemError(
            f"the controller must be a declared lasalle.Controller; got {getattr(controller_cls, '__name__', controller_cls)!r}")
    with _lock:
        return _glue_for(plant_cls, controller_cls)


@functools.lru_cache(maxsize=None)
def _glue_for(plant_cls: type, controller_cls: type) -> Glue:
    formulas = dict(controller_cls.formulas_for(plant_cls))
    pf = {k: plant_cls.formula(k) for k in ("f", "event", "switch")}
    source, injected, shapes = _source(plant_cls, controller_cls, pf, formulas)
    roots = [v for v in (*pf.values(), *formulas.values()) if v is not None]
    h = hashlib.sha256()
    h.update(source_digest().encode())
    h.update(source.encode())
    for path in source_files(*roots):
        h.update(str(path).encode())
        h.update(path.read_bytes())
    for fn in roots:
        h.update(marshal.dumps(fn.__code__))
    key = h.hexdigest()[:20]
    stem = f"glue_{_safe(plant_cls.__name__)}_{_safe(controller_cls.__name__)}"
    folder = cache_dir()
    path = folder / f"{stem}_{key}.py"
    text = f"# generated by lasalle: {plant_cls.__qualname__} under {controller_cls.__qualname__}; key {key}\n" + source
    if not path.exists():
        tmp = folder / f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp"
        tmp.write_text(text)
        os.replace(tmp, path)
        _prune(folder, stem, path)
    name = f"lasalle_glue_{key}"
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:  # pragma: no cover - a .py file always has a loader
            raise ImportError(f"cannot load the generated glue {path}")
        module = importlib.util.module_from_spec(spec)
        module.__dict__.update(injected)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            sys.modules.pop(name, None)
            raise
    n, m, NP, NC = shapes
    return Glue(run=module.run, run_lanes=module.run_lanes, lanes=module.LANES, module=module, n=n, m=m, NP=NP, NC=NC,
                has_supply=formulas.get("supply") is not None, path=path)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]", "_", name)[:40]


def _prune(folder: Path, stem: str, keep: Path) -> None:
    now = time.time()
    for old in folder.glob(f"{stem}_*.py"):
        try:
            if old != keep and now - old.stat().st_mtime > PRUNE_AGE_S:
                old.unlink()
        except OSError:
            continue


def _arity(value: Any) -> int | None:
    """The tuple length of a trial result, or None for a bare number."""
    return len(value) if isinstance(value, tuple) else None


def _unpack(result: str, arity: int | None, n: int) -> str:
    if arity is None:
        return f"(float({result}),)"
    return "(" + ", ".join(f"float({result}[{k}])" for k in range(n)) + ("," if n == 1 else "") + ")"


def _source(plant_cls: type, controller_cls: type, pf: dict[str, Any], cf: dict[str, Any]
            ) -> tuple[str, dict[str, Any], tuple[int, int, int, int]]:
    """The generated module's text, the globals to inject into it, and (n, m, NP, NC)."""
    from .._formula import pure

    plant, ctrl = plant_cls(), controller_cls()
    n, m = plant_cls.n_states, plant_cls.n_inputs
    classes: dict[Any, str] = {}
    p_expr, NP = render(plant_cls.__layout__, "pp", 0, classes)
    c_expr, NC = render(controller_cls.__layout__, "pc", 0, classes)
    # trial shapes on the NumPy back-end: a formula may return a bare number for one value
    x = tuple(float(v) for v in ctrl.equilibrium_state(plant)) if cf.get("equilibrium") else tuple(
        0.3 + 0.1 * i for i in range(n))
    u = (0.1,) * m
    P, C = plant.values(), ctrl.values()
    with np.errstate(all="ignore"):
        f_arity = _arity(pure(pf["f"])(P, x, u))
        u_arity = _arity(pure(cf["control"])(P, C, x))
    injected: dict[str, Any] = {}

    def inject(name: str, fn: Any, namespace: Any) -> str:
        try:
            injected[name] = jit(fn, namespace=namespace)
        except Exception as e:  # noqa: BLE001 - rebinding a user's formula
            raise DeclarationError(f"cannot compile {getattr(fn, '__qualname__', fn)}: {e}") from None
        return name

    lines = [
        "from numba import njit",
        "import numpy as np",
        "import sys",
        "from lasalle.sim import _kernel as _K",
        "from lasalle.sim import _lanes as _L",
        "_I = dict(error_model='numpy', nogil=True)",
        "_II = dict(_I, forceinline=True)",
        "",
        "@njit(**_II)",
        "def _p(pp):",
        f"    return {p_expr}",
        "",
        "@njit(**_II)",
        "def _c(pc):",
        f"    return {c_expr}",
    ]

    def define(name: str, signature: str, body: list[str]) -> None:
        # Each function twice: as a call (for the kernels' rare evaluations) and as its twin
        # ``name.inline``, inlined by LLVM (``forceinline``) at the hot sites, the stage and
        # output passes, so that the lane loop vectorises.  The formulas themselves are compiled
        # once each (lasalle._formula.FORMULA_OPTIONS: ``forceinline`` too, not Numba-IR
        # inlining, whose copy of the callee at every call site made compiling slow).
        for suffix, options in (("", "_I"), ("_inline", "_II")):
            lines.extend(["", f"@njit(**{options})", f"def {name}{suffix}({signature}):", *body])
        lines.append(f"{name}.inline = {name}_inline")

    # two families of the six functions: the scalar path's (np = NumPy with scalar selects:
    # libm's transcendentals) and the lane path's (np = lasalle.vmath: vectorisable)
    for pre, namespace in (("", _npscalar), ("v", vmath)):
        def use(key: str, fn: Any) -> str:
            return inject(f"_{pre}{key}", fn, namespace)  # noqa: B023 - called at once

        define(f"{pre}plant", "pp, x, u",
               [f"    r = {use('f', pf['f'])}(_p(pp), x, u)", f"    return {_unpack('r', f_arity, n)}"])
        define(f"{pre}control", "pp, pc, x",
               [f"    r = {use('control', cf['control'])}(_p(pp), _c(pc), x)",
                f"    return {_unpack('r', u_arity, m)}"])
        define(f"{pre}storage", "pp, pc, x",
               [f"    return float({use('storage', cf['storage'])}(_p(pp), _c(pc), x))"])
        if pf.get("event") is not None:
            xs = ", ".join(f"y[{k}]" for k in range(n)) + ("," if n == 1 else "")
            define(f"{pre}event", "pp, x", [f"    return float({use('event', pf['event'])}(_p(pp), x))"])
            define(f"{pre}switch", "pp, y", [f"    r = {use('switch', pf['switch'])}(_p(pp), ({xs}))",
                                             *(f"    y[{k}] = float(r[{k}])" for k in range(n))])
        else:
            define(f"{pre}event", "pp, x", ["    return 1.0"])
            define(f"{pre}switch", "pp, y", ["    return None"])
        if cf.get("supply") is not None:
            define(f"{pre}supply", "pp, pc, x, u",
                   [f"    return float({use('supply', cf['supply'])}(_p(pp), _c(pc), x, u))"])
        else:
            define(f"{pre}supply", "pp, pc, x, u", ["    return np.nan"])
    NPk, NCk = max(NP, 1), max(NC, 1)
    W = vmath.lanes()
    shape = f"{n}, {m}, {NPk}, {NCk}"
    args = "lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs, monitored"
    # the functions are passed as attributes of this module (a global dispatcher passed as a
    # value would be lowered as a run-time address, which Numba refuses to cache)
    lines += [
        "",
        "_S = sys.modules[__name__]",
        f"LANES = {W}",
        "",
        "@njit(cache=True, error_model='numpy', nogil=True)",
        f"def run({args}):",
        "    _K._run_range(_S.control, _S.plant, _S.storage, _S.event, _S.switch, _S.supply, "
        f"{shape}, {args})",
        "",
        "@njit(cache=True, error_model='numpy', nogil=True)",
        f"def run_lanes({args}):",
        "    _L._run_lanes(_S.vcontrol, _S.vplant, _S.vstorage, _S.vevent, _S.vswitch, _S.vsupply, "
        f"{shape}, {W}, {args})",
        "",
    ]
    for cls, gname in classes.items():
        injected[gname] = cls
    return "\n".join(lines), injected, (n, m, NPk, NCk)
