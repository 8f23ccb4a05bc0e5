"""Glue generated from a declaration: the functions the compiled kernels call, and their entries.

The kernels (:func:`lasalle.sim._kernel.run_range`, :func:`lasalle.sim._lanes.run_lanes`) do
not depend on the system: they are compiled once per machine and cached, and reach a system
through first-class functions of fixed signatures on pointer rows (:mod:`lasalle.sim._kernel`).
For a (plant class, controller class) pair, :func:`glue_for` writes a small Python module that
makes those functions from the declared formulas:

* ``plant(pp, x, u) -> dx``, ``control(pp, pc, x) -> u``, ``storage(pp, pc, x) -> V``,
  ``event(pp, x) -> g``, ``switch(pp, x_array)`` (in place), ``supply(pp, pc, x, u) -> s``
  (NaN where the design makes no passivity claim) on tuples, each rebuilding the formulas'
  named parameters (``p.m``, ``c.Kp[0][1]``) from the flat parameter tuple, all inlined;
* ``abi_rhs``, ``abi_control`` ... (:func:`abi_source`): the same in the kernels' signatures,
  unpacking the rows into tuples of the literal lengths ``SHAPE = (n, m, NP, NC)``, the
  scalar path's family (``SCALAR``), with ``np`` bound to :mod:`lasalle._npscalar` (NumPy:
  libm's transcendentals);
* ``vabi_rhs`` ... and the lane passes ``vabi_stage``, ``vabi_output`` (``LANE``): the lane
  path's family, on copies of the tuple functions (``vplant`` ...) compiled with ``np`` bound
  to :mod:`lasalle.vmath`, at ``W =`` :func:`lasalle.vmath.lanes` lanes, so that the stage
  pass vectorises.

A family is compiled (as C callbacks) on the first call of its entry, ``Glue.run`` or
``Glue.run_lanes``, only.

No physics is written here and no system is named: every pair gets the same treatment.

Caching.  Numba caches compiled code per source file and checks only that file's time stamp,
but the system's functions inline formulas from other files.  The module's file name therefore holds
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
from . import _kernel as _K
from . import _lanes as _L

#: Glue modules older than this, of a pair whose key changed, are removed [s].
PRUNE_AGE_S = 86400.0

_lock = threading.Lock()


@dataclass(frozen=True)
class Glue:
    """The compiled closed loop of one (plant class, controller class) pair.

    Attributes
    ----------
    run : callable
        ``run(lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs, monitored)``:
        the scalar path (one run at a time; formulas on NumPy/libm).  Releases the GIL.
    run_lanes : callable
        The same arguments: the lane path (:mod:`lasalle.sim._lanes`, ``lanes`` runs at a
        time; formulas on :mod:`lasalle.vmath`).
    lanes : int
        The lanes of ``run_lanes`` (:func:`lasalle.vmath.lanes` when generated).
    module : module
        The generated module (``control``, ``plant``, ``storage``, ``event``, ``switch``,
        ``supply``, and the lane path's ``vcontrol``, ``vplant`` ...; the families ``SCALAR``
        and ``LANE`` of the kernels' functions, uncompiled).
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
    run, run_lanes = _entries(_family(module, "SCALAR", KERNEL_ROLES), _family(module, "LANE", LANE_ROLES), shapes,
                              module.LANES)
    return Glue(run=run, run_lanes=run_lanes, lanes=module.LANES, module=module, n=n, m=m, NP=NP, NC=NC,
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
        "from numba import njit, carray as _carray",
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
    shape = (n, m, NPk, NCk)
    # The system's functions for the kernels (plain functions here, compiled as C callbacks
    # on first use by compile_family: a family that is never run is never compiled).
    lines += ["", "_S = sys.modules[__name__]", f"SHAPE = {shape}", f"LANES = {W}"]
    def have(role: str) -> bool:  # a plant without events leaves event and switch out
        return pf.get("event") is not None or role not in ("event", "switch")

    lines += abi_source("", shape, W, {k: f"{k}_inline" for k in ROLES if have(k)}, {})
    lines += abi_source("v", shape, W, {k: f"v{k}_inline" for k in ROLES if have(k)},
                        {k: f"_S.v{k}" for k in ("control", "plant", "storage", "supply")})
    lines += ["", "SCALAR = {" + ", ".join(f"{k!r}: abi_{k}" for k in KERNEL_ROLES if have(k)) + "}",
              "LANE = {" + ", ".join(f"{k!r}: vabi_{k}" for k in LANE_ROLES if have(k)) + "}", ""]
    for cls, gname in classes.items():
        injected[gname] = cls
    return "\n".join(lines), injected, shape


#: The formulas' roles, as the tuple-level functions of the generated module name them.
ROLES = ("plant", "control", "storage", "event", "switch", "supply")
#: The functions of :func:`lasalle.sim._kernel.run_range`, in its order (``fns``).
KERNEL_ROLES = tuple(_K.SIGNATURES)
#: The functions of :func:`lasalle.sim._lanes.run_lanes`: the same, then the two passes.
LANE_ROLES = KERNEL_ROLES + ("stage", "output")
_SIGNATURES = {**_K.SIGNATURES, "stage": _L.STAGE, "output": _L.OUTPUT}
#: Options of the system's compiled functions.
CFUNC_OPTIONS: dict[str, Any] = {"error_model": "numpy", "nogil": True}


def abi_source(pre: str, shape: tuple[int, int, int, int], W: int, calls: dict[str, str], values: dict[str, str],
               *, exact: bool = False) -> list[str]:
    """Source lines of a system's functions in the kernels' signatures (:mod:`lasalle.sim._kernel`).

    Each unpacks its pointer rows into tuples of the literal lengths ``shape = (n, m, NP,
    NC)`` and calls the tuple-level functions named in ``calls`` (role -> name:
    ``plant(pp, x, u) -> dx``, ``control(pp, pc, x) -> u``, ``storage``, ``supply``, and
    ``event`` and ``switch(pp, x_inout)`` if the plant has events), defined as
    ``{pre}abi_{role}``.  With ``values``
    (role -> expression of the dispatcher for control, plant, storage, supply: a module
    attribute, which Numba can cache where a global dispatcher value it cannot) it also
    defines the lane passes ``{pre}abi_stage`` and ``{pre}abi_output`` at ``W`` lanes, with
    ``fastmath={"contract"}`` unless ``exact``.
    """
    n, m, NP, NC = shape

    def tup(name: str, k: int) -> str:
        return "(" + ", ".join(f"{name}[{i}]" for i in range(k)) + ("," if k == 1 else "") + ")"

    P, C, X = tup("pp", NP), tup("pc", NC), tup("x", n)
    c = calls
    out = [
        "", f"def {pre}abi_rhs(pp, pc, x, u, zoh, f):", f"    P = {P}", f"    X = {X}", "    if zoh != 0:",
        f"        r = {c['plant']}(P, X, {tup('u', m)})", "    else:",
        f"        r = {c['plant']}(P, X, {c['control']}(P, {C}, X))",
        *(f"    f[{k}] = r[{k}]" for k in range(n)),
        "", f"def {pre}abi_control(pp, pc, x, u):", f"    r = {c['control']}({P}, {C}, {X})",
        *(f"    u[{k}] = r[{k}]" for k in range(m)),
        "", f"def {pre}abi_storage(pp, pc, x):", f"    return {c['storage']}({P}, {C}, {X})",
        "", f"def {pre}abi_supply(pp, pc, x, u):", f"    return {c['supply']}({P}, {C}, {X}, {tup('u', m)})",
    ]
    if "event" in c:
        out += ["", f"def {pre}abi_event(pp, x):", f"    return {c['event']}({P}, {X})",
                "", f"def {pre}abi_switch(pp, x):", f"    {c['switch']}({P}, x)"]
    if values:
        v = values
        suffix = "_exact" if exact else ""
        head = f"{n}, {m}, {NP}, {NC}, {W}"
        size = (n + NP + NC + m + 1) * W
        stage = f"_L._stage_pass{suffix}({v['control']}, {v['plant']}, {v['supply']}, {head}, s, OS, OWQ, OAT, OBT, WS"
        out += [
            "", f"def {pre}abi_stage(ws, size, s, OS, OWQ, OAT, OBT, zoh, monitored):", "    WS = _carray(ws, size)",
            "    if monitored != 0:", f"        {stage}, zoh != 0, True)",
            "    else:", f"        {stage}, zoh != 0, None)",
            "", f"def {pre}abi_output(ws, zoh):", f"    WS = _carray(ws, {size})",
            f"    _L._output_lanes{suffix}({v['control']}, {v['storage']}, {head}, WS, zoh != 0)",
        ]
    return out


def compile_family(functions: dict[str, Any], roles: tuple[str, ...], *, cache: bool
                   ) -> tuple[tuple[Any, ...], tuple[int, ...]]:
    """``functions[role]`` for each role, compiled as a C callback of the kernels' signature
    (cached on disk with ``cache``: then each must be defined at the top level of a file), and
    the callbacks' addresses (valid while the callbacks live).  A role missing from
    ``functions`` (``event`` and ``switch`` of a plant without events) gets None and the
    address 0."""
    from numba import cfunc

    compiled = tuple(None if functions.get(r) is None else cfunc(_SIGNATURES[r], cache=cache, **CFUNC_OPTIONS)(
        functions[r]) for r in roles)
    return compiled, tuple(0 if f is None else f.address for f in compiled)


def closed_loop(functions: dict[str, Any], shape: tuple[int, int, int, int], W: int, *,
                exact: bool = False) -> tuple[Any, Any, Any]:
    """The entry points ``(run, run_lanes, compiled)`` of a system given by its tuple-level functions.

    ``functions``: role -> Numba dispatcher (``plant(pp, x, u)``, ``control(pp, pc, x)``,
    ``storage``, ``event``, ``switch(pp, x_inout)``, ``supply``) on tuples of the lengths
    ``shape = (n, m, NP, NC)``; the lane path runs ``W`` lanes, its passes without fused
    multiply-adds if ``exact`` (then it equals the scalar path bit for bit).  ``compiled()``
    gives the C callbacks (in :data:`LANE_ROLES` order).  Compiled on first use, in this process
    only (no disk cache): for tests and experiments; :func:`glue_for` is the way a declared
    system is compiled.
    """
    from numba import carray

    S = types.ModuleType("lasalle_closed_loop")
    for k, f in functions.items():
        setattr(S, k, f)
    namespace: dict[str, Any] = {"_S": S, "_L": _L, "_carray": carray, **functions}
    text = "\n".join(abi_source("", shape, W, {k: k for k in ROLES}, {k: f"_S.{k}" for k in ROLES}, exact=exact))
    exec(compile(text, "<lasalle closed loop>", "exec"), namespace)  # noqa: S102 - our own generated source
    done: list[tuple[Any, ...]] = []

    def compiled() -> tuple[Any, ...]:
        with _lock:
            if not done:
                done.append(compile_family({k: namespace[f"abi_{k}"] for k in LANE_ROLES}, LANE_ROLES, cache=False))
        return done[0]

    scalar = len(KERNEL_ROLES)
    return (*_entries(lambda: tuple(f[:scalar] for f in compiled()), compiled, shape, W), lambda: compiled()[0])


def _entries(scalar: Any, lane: Any, shape: tuple[int, int, int, int], W: int) -> tuple[Any, Any]:
    """``(run, run_lanes)``: the kernels on the functions that ``scalar()`` and ``lane()``
    return, as ``(C callbacks, their addresses)`` (each called on every run: memoise there)."""
    n, m, NP, NC = shape
    token = (0,) * W

    def run(lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs, monitored):
        _K.run_range(scalar()[1], n, m, NP, NC, lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs,
                     monitored)

    def run_lanes(lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs, monitored):
        _L.run_lanes(lane()[1], n, m, NP, NC, token, lo, hi, PP, PC, X0, t_eval, t_final, method, settings, outputs,
                     monitored)

    return run, run_lanes


def _family(module: types.ModuleType, name: str, roles: tuple[str, ...]) -> Any:
    """A memoised loader of the module's function family ``name`` (``SCALAR`` or ``LANE``),
    compiled (or loaded from Numba's cache) on its first call, by one thread."""
    done: list[tuple[Any, ...]] = []
    lock = threading.Lock()

    def load() -> tuple[Any, ...]:
        if not done:
            with lock:
                if not done:
                    done.append(compile_family(getattr(module, name), roles, cache=True))
        return done[0]

    return load
