"""``examples/tutorial.ipynb`` runs from top to bottom without an error.

nbclient executes every cell in a local IPython kernel started from this interpreter (a
kernel spec written for the test, so the notebook runs against the lasalle under test, not
whatever ``python3`` a machine's Jupyter knows), in a temporary folder (the sweep's store is
written there).  Any cell that raises fails the test with the cell's traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("control")

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "tutorial.ipynb"
#: Seconds one cell may take: the first simulation compiles the notebook's system (~10 s on 2 cores).
CELL_TIMEOUT = 300


@pytest.fixture
def kernel_name(tmp_path, monkeypatch):
    """A kernel spec ``lasalle-test`` that starts ``sys.executable -m ipykernel_launcher``."""
    spec = tmp_path / "jupyter" / "kernels" / "lasalle-test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "lasalle test", "language": "python",
    }))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    return "lasalle-test"


def test_tutorial_notebook_runs(tmp_path, kernel_name):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        "the notebook is stored without outputs"
    work = tmp_path / "run"
    work.mkdir()
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name=kernel_name,
                                     resources={"metadata": {"path": str(work)}})
    client.execute()  # raises CellExecutionError on the first cell that raises
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "\n".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert "ParameterError: kd must be > 0" in text
    assert "proven" in text and "runs in" in text
    html = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert any("lasalle-trajectory" in h for h in html) and any("lasalle-certificate" in h for h in html)
    assert sum("image/png" in o.get("data", {}) for o in outputs) >= 3  # trajectory, heatmap, comparison
    assert (work / "pendulum-sweep").is_dir()
