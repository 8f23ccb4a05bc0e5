"""Finding declared systems: lasalle's own, installed plugins, and the operator's files.

A *system* is a controller class with a ``name`` together with its plant class.  They are found

(a) among lasalle's own (:data:`lasalle.systems.BUILTIN_MODULES`),
(b) in installed distributions that declare them under the entry-point group
    ``lasalle.systems`` (the entry point names a module, a controller class, or a list of
    controller classes), the way pytest finds ``pytest11`` plugins,
(c) in files or modules named by ``--systems PATH`` (repeatable) or ``LASALLE_SYSTEMS``
    (``os.pathsep``-separated): a path to a ``.py`` file, or an importable module name.

Nothing is registered by import side effects: :func:`discover` returns a new
:class:`Registry` each time (the files it loads are memoised per process, keyed by their
path, size and time stamp, so that a class is the same object on every call).  Two sources
declaring the same name, a file that does not exist, does not import or declares nothing
raise :class:`RegistryError`, naming the file(s).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.metadata
import importlib.util
import os
import sys
import types
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import LasalleError
from .base import Controller, Plant

#: The entry-point group installed packages declare their systems under.
ENTRY_POINT_GROUP = "lasalle.systems"
#: The environment variable naming extra system files or modules (``os.pathsep``-separated).
ENV_VAR = "LASALLE_SYSTEMS"
#: Default horizon of a system whose controller declares none [s].
DEFAULT_T_FINAL = 10.0


class RegistryError(LasalleError, ValueError):
    """A systems source that cannot be used: missing, failing to import, empty, or a name clash."""


@dataclass(frozen=True)
class System:
    """One declared system: a named controller class and its plant class.

    Attributes
    ----------
    name : str
        The command-line word and the page's system name.
    plant, controller : type
        The declaration classes.
    origin : str
        Where it was found: ``"lasalle"``, ``"entry point NAME (DIST)"``, ``"file PATH"`` or
        ``"module NAME"``.
    """

    name: str
    plant: type
    controller: type
    origin: str

    @property
    def t_final(self) -> float:
        """The default horizon [s]."""
        t = self.controller.t_final
        return float(t) if t is not None else DEFAULT_T_FINAL

    def defaults(self) -> tuple[Any, Any]:
        """The plant and the controller at their declared defaults."""
        return self.plant(), self.controller()

    def x0(self) -> tuple[float, ...]:
        """The default initial state: the controller's ``x0``, else the equilibrium."""
        if self.controller.x0 is not None:
            return tuple(self.controller.x0)
        plant, ctrl = self.defaults()
        return tuple(ctrl.equilibrium_state(plant))

    def title(self) -> str:
        """``Two-link arm, passivity law u = ...``."""
        plant, ctrl = self.defaults()
        return f"{plant.describe()}, {ctrl.describe()}"


@dataclass(frozen=True)
class Registry:
    """The systems found, by name, in the order they were found."""

    systems: Mapping[str, System]

    def __getitem__(self, name: str) -> System:
        try:
            return self.systems[name]
        except KeyError:
            raise RegistryError(f"unknown system {name!r}; the systems are {', '.join(self.systems)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self.systems

    def __iter__(self):
        return iter(self.systems)

    def __len__(self) -> int:
        return len(self.systems)

    def names(self) -> tuple[str, ...]:
        """The system names, in order."""
        return tuple(self.systems)

    def of(self, plant: Any, controller: Any) -> System | None:
        """The registered system of a plant and controller object (by class), or None."""
        for s in self.systems.values():
            if type(controller) is s.controller and type(plant) is s.plant:
                return s
        return None


def systems_in(module: types.ModuleType) -> list[type]:
    """The named controller classes defined in ``module`` (not merely imported into it)."""
    out = []
    for obj in vars(module).values():
        if (isinstance(obj, type) and issubclass(obj, Controller) and not obj.abstract and obj.name
                and obj.__module__ == module.__name__):
            out.append(obj)
    return out


def _pairs(controllers: Iterable[type]) -> list[tuple[str, type, type]]:
    out = []
    for c in controllers:
        plants = c.plant if isinstance(c.plant, tuple) else (c.plant,)
        if c.plant is None or len(plants) != 1:
            continue  # a law for several plants has no single system (use Python)
        out.append((c.name, plants[0], c))
    return out


def _add(found: dict[str, System], name: str, plant: type, controller: type, origin: str) -> None:
    old = found.get(name)
    if old is not None and old.controller is not controller:
        raise RegistryError(
            f"two sources declare the system {name!r}: {old.origin} ({old.controller.__qualname__}) and {origin} "
            f"({controller.__qualname__}); rename one (the controller's name = ...)"
        )
    found[name] = System(name=name, plant=plant, controller=controller, origin=origin)


def discover(sources: Sequence[str | os.PathLike[str]] = (), *, environment: bool = True,
             entry_points: bool = True) -> Registry:
    """Every system lasalle can find.

    Parameters
    ----------
    sources : sequence of paths or module names
        Extra files (``pendulum.py``) or importable modules (``mypkg.systems``), in order.
    environment : bool
        Also read :data:`ENV_VAR` (after ``sources``).
    entry_points : bool
        Also load the installed packages' :data:`ENTRY_POINT_GROUP` entry points.

    Raises
    ------
    RegistryError
        For a source that does not exist, does not import (its exception in one line), declares
        no system, or two sources declaring the same name.
    """
    from .. import systems as builtin

    found: dict[str, System] = {}
    for modname in builtin.BUILTIN_MODULES:
        for name, plant, ctrl in _pairs(systems_in(importlib.import_module(modname))):
            _add(found, name, plant, ctrl, "lasalle")
    if entry_points:
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
            origin = f"entry point {ep.name} ({dist})"
            try:
                obj = ep.load()
            except Exception as e:  # noqa: BLE001 - a plugin's import error, reported in one line
                raise RegistryError(f"{origin} does not import: {type(e).__name__}: {_one_line(e)}") from None
            ctrls = _controllers_of(obj, origin)
            for name, plant, ctrl in _pairs(ctrls):
                _add(found, name, plant, ctrl, origin)
    extra = [str(s) for s in sources]
    if environment and os.environ.get(ENV_VAR):
        extra += [s for s in os.environ[ENV_VAR].split(os.pathsep) if s.strip()]
    for src in extra:
        module, origin = load_source(src)
        ctrls = systems_in(module)
        if not ctrls:
            raise RegistryError(
                f"{origin} declares no system: define a Controller subclass with a name (name = \"...\") and a plant"
            )
        for name, plant, ctrl in _pairs(ctrls):
            _add(found, name, plant, ctrl, origin)
    return Registry(systems=types.MappingProxyType(found))


def _controllers_of(obj: Any, origin: str) -> list[type]:
    if isinstance(obj, types.ModuleType):
        return systems_in(obj)
    if isinstance(obj, type) and issubclass(obj, Controller):
        return [obj]
    if isinstance(obj, (list, tuple)) and all(isinstance(c, type) and issubclass(c, Controller) for c in obj):
        return list(obj)
    raise RegistryError(f"{origin} must name a module, a Controller class or a list of them; got {obj!r}")


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def load_source(source: str) -> tuple[types.ModuleType, str]:
    """Import a systems file (``.py`` path) or module name; return the module and its origin text.

    Raises
    ------
    RegistryError
        If the file does not exist or the import fails (the exception in one line).
    """
    path = Path(source).expanduser()
    looks_like_path = source.endswith(".py") or os.sep in source or (os.altsep or "\0") in source
    if path.is_file():
        resolved = path.resolve()
        st = resolved.stat()
        return _load_file(str(resolved), st.st_size, st.st_mtime_ns), f"file {source}"
    if looks_like_path or path.exists():
        what = "is a folder, not a .py file" if path.is_dir() else "does not exist"
        raise RegistryError(f"--systems {source} {what}")
    try:
        return importlib.import_module(source), f"module {source}"
    except ModuleNotFoundError as e:
        if e.name and source.startswith(e.name):
            raise RegistryError(f"--systems {source}: no such file or importable module") from None
        raise RegistryError(f"module {source} does not import: {type(e).__name__}: {_one_line(e)}") from None
    except Exception as e:  # noqa: BLE001 - the module's own import error, in one line
        raise RegistryError(f"module {source} does not import: {type(e).__name__}: {_one_line(e)}") from None


@functools.lru_cache(maxsize=None)
def _load_file(path: str, size: int, mtime_ns: int) -> types.ModuleType:
    """Import the file at ``path`` once per (path, size, time stamp)."""
    digest = hashlib.sha256(f"{path}:{size}:{mtime_ns}".encode()).hexdigest()[:12]
    name = f"lasalle_user_{_stem(Path(path).stem)}_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise RegistryError(f"file {path} is not a Python source file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look classes up through sys.modules
    try:
        spec.loader.exec_module(module)
    except BaseException as e:
        sys.modules.pop(name, None)
        if isinstance(e, (KeyboardInterrupt, SystemExit)):
            raise
        raise RegistryError(f"file {path} does not import: {type(e).__name__}: {_one_line(e)}") from None
    for obj in vars(module).values():
        if isinstance(obj, type) and issubclass(obj, (Plant, Controller)) and obj.__module__ == name:
            obj.__lasalle_origin__ = path  # type: ignore[attr-defined]
    return module


def _stem(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text)[:40]


def rebuild_declared(origin: str, qualname: str, kwargs: dict[str, Any]) -> Any:
    """Unpickle a plant or controller whose class was loaded from the file ``origin``."""
    module, _ = load_source(origin)
    obj: Any = module
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj(**kwargs)
