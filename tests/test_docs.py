"""The documentation site: ``mkdocs build --strict`` succeeds, offline, with every public name.

Strict mode turns every warning into a failure: a link to a page or anchor that does not exist,
a numpydoc section that names a parameter the signature lacks, and (``docs/hooks/api.py``) a
public name without a docstring.  The site is built into a temporary folder; the checks read
the inventory mkdocstrings writes (``objects.inv``, one entry per documented object) and the
HTML (nothing may be loaded from the network).
"""

from __future__ import annotations

import importlib.util
import logging
import os
import re
import subprocess
import sys
import zlib
from pathlib import Path

import pytest

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings_handlers.python")
pytest.importorskip("material")

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    spec = importlib.util.spec_from_file_location("lasalle_docs_api", ROOT / "docs" / "hooks" / "api.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)], cwd=ROOT,
                          capture_output=True, text=True, env=env, timeout=600, check=False)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-8000:]
    return out


def inventory(site: Path) -> set[str]:
    """The object names of a Sphinx inventory (version 2: four header lines, then zlib)."""
    raw = (site / "objects.inv").read_bytes()
    body = raw.split(b"\n", 4)[4]
    return {line.split(" ", 1)[0] for line in zlib.decompress(body).decode().splitlines() if line}


def test_strict_build_documents_every_public_name(site):
    assert (site / "index.html").is_file() and (site / "api" / "lasalle.html").is_file()
    names = inventory(site)
    hooks = _hooks()
    missing = [f"{m}.{n}" for m in hooks.MODULES for n in hooks.public_names(m) if f"{m}.{n}" not in names]
    assert not missing, missing
    # the names of this issue, and the public API the README shows
    for name in ("lasalle.linearize", "lasalle.Linearization", "lasalle.interop.to_control",
                 "lasalle.interop.to_control_ss", "lasalle.simulate", "lasalle.verify", "lasalle.Trajectory",
                 "lasalle.Trajectory.to_xarray", "lasalle.Trajectory.to_dataframe", "lasalle.sweep.Axis",
                 "lasalle.plots.sweep.plot_heatmap", "lasalle.declare.Plant"):
        assert name in names, name


def test_public_names_match_the_package():
    """The names the reference lists are the names the package exports (read from the code)."""
    import lasalle
    import lasalle.interop

    names = _hooks().public_names("lasalle")
    for n in ("linearize", "Linearization", "simulate", "verify", "sweep", "TwoLinkArm", "ParameterError"):
        assert n in names
    assert all(hasattr(lasalle, n) for n in names)
    assert set(_hooks().public_names("lasalle.interop")) == {"MissingDependencyError", "to_control",
                                                              "to_control_ss"}
    assert "_control" not in _hooks().public_names("lasalle.interop") and lasalle.interop.EXTRA == "control"


def test_the_site_loads_nothing_from_the_network(site):
    pattern = re.compile(r'<(?:script|link|img|iframe)[^>]+(?:src|href)="(https?:)?//', re.IGNORECASE)
    offenders = [str(p.relative_to(site)) for p in site.rglob("*.html") if pattern.search(p.read_text("utf-8"))]
    assert not offenders, offenders


def test_a_missing_docstring_is_a_warning(caplog, monkeypatch, tmp_path):
    """The hook warns (so ``--strict`` fails) on a public function without a docstring."""
    hooks = _hooks()
    pkg = tmp_path / "undocumented_pkg.py"
    pkg.write_text('def documented():\n    """Yes."""\n\n\ndef bare():\n    return 1\n\n\ndef _private():\n    pass\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(hooks, "SRC", tmp_path)
    monkeypatch.setattr(hooks, "MODULES", {"undocumented_pkg": "a test module"})
    with caplog.at_level(logging.WARNING, logger="mkdocs.plugins.lasalle_api"):
        hooks.check_docstrings()
    assert [r.getMessage() for r in caplog.records] == ["lasalle API: undocumented_pkg.bare has no docstring"]
