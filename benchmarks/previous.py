"""The previous release's kernel, imported beside this one for ratios measured in the same run.

``load(ref)`` extracts ``src/lasalle`` at the git commit ``ref`` (by ``git archive``, from this
repository's own history) into a temporary folder as the package ``lasalle_prev`` and imports
it.  Its kernel and formulas are then compiled and timed in the same process as the current
ones, interleaved in rounds.  Nothing of it is committed; without git history the baseline is
skipped with a message.
"""

from __future__ import annotations

import importlib
import io
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path
from types import ModuleType

#: The last commit before the systems became declarations (issue 10): lasalle 0.1's kernel.
PREVIOUS_RELEASE = "938534c"

ROOT = Path(__file__).resolve().parents[1]


def load(ref: str = PREVIOUS_RELEASE) -> ModuleType:
    """Import ``src/lasalle`` of commit ``ref`` as ``lasalle_prev``.

    Raises
    ------
    RuntimeError
        If git or the commit is not available (a tarball without history).
    """
    try:
        blob = subprocess.run(["git", "-C", str(ROOT), "archive", ref, "src/lasalle"], capture_output=True,
                              check=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        raise RuntimeError(f"the previous release ({ref}) is not in this checkout's git history: {e}") from None
    folder = Path(tempfile.mkdtemp(prefix="lasalle-prev-"))
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(folder, filter="data")
    target = folder / "lasalle_prev"
    shutil.move(str(folder / "src" / "lasalle"), target)
    sys.path.insert(0, str(folder))
    return importlib.import_module("lasalle_prev")
