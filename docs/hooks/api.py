"""MkDocs hook: the API reference, one page per public module, generated from the code.

For every module of :data:`MODULES` the public names are read from its source (no import):
``__all__`` when it has one, else the names it re-exports explicitly (``from .x import y as
y``, the house style of ``__init__.py``) and the functions and classes it defines, skipping
``_private`` ones.  Each name becomes a ``::: module.name`` block that mkdocstrings renders
from its numpydoc docstring, on ``api/<module>.md``, a page that exists only in the build.

A public name, or a public method or property of a public class, without a docstring is
logged as a warning, so ``mkdocs build --strict`` (``make docs``, ``tests/test_docs.py``)
fails on it, as it fails on a broken link.  :data:`KNOWN_GAPS` lists the gaps found when the
site was set up, in files outside the site's set-up; each entry is to be removed with its fix.
"""

from __future__ import annotations

import ast
import logging
from pathlib import Path

from mkdocs.structure.files import File

log = logging.getLogger("mkdocs.plugins.lasalle_api")

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"

#: The public modules, in the order of the reference, with one line on each.
MODULES = {
    "lasalle": ("The top-level API: declarations, the built-in systems, simulate, verify, sweep, metrics, "
                "linearize."),
    "lasalle.declare": "Declaring a system: Plant, Controller, State, Input, Param.",
    "lasalle.verify": "Symbolic stability and passivity certificates.",
    "lasalle.sweep": "Gain x initial-condition sweeps: grids, chunked Zarr stores, Dask execution.",
    "lasalle.plots": "Figures of trajectories.",
    "lasalle.plots.sweep": "Figures of sweep stores: heatmaps and basin maps.",
    "lasalle.plots.region": "The figure of a certificate's region estimate.",
    "lasalle.interop": "Export to python-control (the optional extra lasalle[control]).",
    "lasalle.vmath": "Vectorisable maths for compiled formulas.",
}


#: Warnings that the build does not count (remove an entry when its source is fixed): none left.
KNOWN_GAPS: frozenset[str] = frozenset()


class _KnownGaps(logging.Filter):
    """Drops the records of :data:`KNOWN_GAPS` (to INFO: they are still shown with ``--verbose``)."""

    def filter(self, record: logging.LogRecord) -> bool:
        msg = record.getMessage()
        known = {g.format(src=SRC) for g in KNOWN_GAPS}
        if record.levelno == logging.WARNING and any(msg.endswith(g) for g in known):
            record.levelno, record.levelname = logging.INFO, "INFO"
        return True


def on_startup(command, dirty):
    """Install the :data:`KNOWN_GAPS` filter on MkDocs' handlers (where strict mode counts warnings)."""
    for handler in logging.getLogger("mkdocs").handlers:
        if not any(isinstance(f, _KnownGaps) for f in handler.filters):
            handler.addFilter(_KnownGaps())


def module_file(module: str) -> Path:
    """The source file of ``module`` under ``src/``."""
    path = SRC.joinpath(*module.split("."))
    return path / "__init__.py" if path.is_dir() else path.with_suffix(".py")


def public_names(module: str) -> list[str]:
    """The public names of ``module``, in source order, read from its AST."""
    tree = ast.parse(module_file(module).read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return [ast.literal_eval(e) for e in node.value.elts]  # type: ignore[attr-defined]
    names: list[str] = []
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            names += [a.asname for a in node.names if a.asname is not None and a.asname == a.name]
        elif isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.append(node.name)
    return [n for n in dict.fromkeys(names) if not n.startswith("_")]


def page(module: str) -> str:
    """The Markdown of ``api/<module>.md``."""
    lines = [f"# `{module}`", "", MODULES[module], "",
             f"::: {module}", "    options:", "      members: false", "      show_root_heading: false",
             "      show_root_toc_entry: false", ""]
    for name in public_names(module):
        lines += [f"::: {module}.{name}", ""]
    return "\n".join(lines)


def index() -> str:
    """The Markdown of ``api/index.md``: one line per module."""
    rows = ["# API reference", "", "Generated from the docstrings (numpydoc) of every public name.", "",
            "| module | |", "| --- | --- |"]
    rows += [f"| [`{m}`]({m}.md) | {text} |" for m, text in MODULES.items()]
    return "\n".join(rows) + "\n"


def check_docstrings() -> None:
    """Warn about every public name (and public method or property of a public class) without a docstring."""
    import importlib
    import inspect

    seen: set[int] = set()
    for module in MODULES:
        mod = importlib.import_module(module)
        for name in public_names(module):
            obj = getattr(mod, name, None)
            if obj is None:
                log.warning("lasalle API: %s.%s is listed as public but does not exist", module, name)
                continue
            if not (inspect.isclass(obj) or callable(obj)) or id(obj) in seen:
                continue
            seen.add(id(obj))
            if not (inspect.getdoc(obj) or "").strip():
                log.warning("lasalle API: %s.%s has no docstring", module, name)
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if attr.startswith("_"):
                        continue
                    fn = member.fget if isinstance(member, property) else getattr(member, "__func__", member)
                    if (inspect.isfunction(fn) or isinstance(member, property)) and not (fn.__doc__ or "").strip():
                        log.warning("lasalle API: %s.%s.%s has no docstring", module, name, attr)


def on_files(files, config):
    """Add the generated pages ``api/index.md`` and ``api/<module>.md``."""
    files.append(File.generated(config, "api/index.md", content=index()))
    for module in MODULES:
        files.append(File.generated(config, f"api/{module}.md", content=page(module)))
    check_docstrings()
    return files
