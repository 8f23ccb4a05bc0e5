"""The sweep's Zarr store: one variable per metric, atomic chunk completion, resume.

Layout of ``DIR`` (Zarr format 2 with consolidated metadata, so that ``xarray.open_zarr(DIR)``
opens it without a warning; written with zarr-python 3):

* one array per coordinate (the gain axes, the initial-condition axes, or ``run`` and one
  array per state along it) and per data variable (each metric, ``status``, ``certificate``),
  each with its dimension names in ``_ARRAY_DIMENSIONS``;
* the fixed settings, axis meanings and the sweep's identity in the root attributes;
* ``DIR/.lasalle/identity.json``: the identity of the sweep (what was asked, and which code);
* ``DIR/.lasalle/done/<chunk>``: one marker a finished chunk.

**Atomicity.**  A chunk of the run array is exactly one Zarr chunk of every run-shaped array
(see :mod:`lasalle.sweep.plan`), so chunks never share a file.  A chunk is finished when its
marker exists, and the marker is written only after every data file of the chunk has been
written and ``fsync``-ed: to a temporary name, ``fsync``-ed, then renamed into place with
:func:`os.replace` and the directory ``fsync``-ed.  A chunk without a marker is recomputed
and rewritten on resume, whatever its files hold; a half-written chunk is never read as done.
"""

from __future__ import annotations

import json
import os
import shutil
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from numpy.typing import NDArray

from ..errors import LasalleError, ParameterError

#: The folder of the sweep's own bookkeeping inside the store.
META_DIR = ".lasalle"


class SweepMismatchError(LasalleError, ValueError):
    """An existing store belongs to a different sweep (grid, settings or code version)."""


@dataclass(frozen=True)
class Variable:
    """One array of the store: name, dimensions, dtype, Zarr chunk shape and attributes."""

    name: str
    dims: tuple[str, ...]
    shape: tuple[int, ...]
    dtype: str
    chunks: tuple[int, ...]
    attrs: Mapping[str, Any]
    fill: Any
    data: NDArray[Any] | None = None  #: written at creation (coordinates)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return  # platforms without directory fds (Windows): the rename is still atomic
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _consolidate(path: Path) -> None:
    import zarr

    with warnings.catch_warnings():
        # the bookkeeping folder .lasalle and the figures are not Zarr nodes; zarr says so and skips them
        warnings.filterwarnings("ignore", message=r"Object at (\.lasalle|plots) is not recognized")
        zarr.consolidate_metadata(str(path))


def _identity_diff(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    keys = sorted(set(old) | set(new))
    return [k for k in keys if old.get(k) != new.get(k)]


class SweepStore:
    """An open sweep store; create with :meth:`create` or :meth:`open`.

    Parameters
    ----------
    path : Path
        The store folder.
    identity : mapping
        The identity this store was made for (see ``lasalle.sweep.core``).
    """

    def __init__(self, path: Path, identity: Mapping[str, Any]) -> None:
        import zarr

        self.path = Path(path)
        self.identity = dict(identity)
        self._group = zarr.open_group(str(self.path), mode="r+", zarr_format=2)
        self._arrays: dict[str, Any] = {}

    # -- creation and opening ---------------------------------------------------------------
    @classmethod
    def open_or_create(
        cls, path: Path, identity: Mapping[str, Any], variables: Sequence[Variable], attrs: Mapping[str, Any],
        *, new_store: bool = False,
    ) -> SweepStore:
        """Open the sweep at ``path`` to resume it, or create it there.

        Raises
        ------
        SweepMismatchError
            If ``path`` holds another sweep (and ``new_store`` is False): the message names what
            differs.
        ParameterError
            If ``path`` exists and is not a sweep store (a file, or a folder with other content).
        """
        path = Path(path)
        ident_file = path / META_DIR / "identity.json"
        if path.exists() and not path.is_dir():
            raise ParameterError(f"the sweep store must be a folder; {str(path)!r} is a file")
        if path.is_dir() and (path / META_DIR).is_dir() and not ident_file.exists():
            shutil.rmtree(path)  # a creation of ours that died before its identity was written
        if path.is_dir() and any(path.iterdir()):
            if not ident_file.exists():
                raise ParameterError(
                    f"{str(path)!r} exists and is not a lasalle sweep store (no {META_DIR}/identity.json); "
                    "choose an empty or new folder"
                )
            old = json.loads(ident_file.read_text(encoding="utf-8"))
            if old.get("digest") == identity["digest"]:
                return cls(path, identity)
            if not new_store:
                what = ", ".join(_identity_diff(old.get("parts", {}), identity["parts"])) or "the digest"
                raise SweepMismatchError(
                    f"{str(path)!r} holds a different sweep ({what} changed: stored {old.get('digest')}, "
                    f"this one {identity['digest']}); results are never mixed: use another --out folder, "
                    "or new_store=True (--new-store) to replace it"
                )
            shutil.rmtree(path)
        return cls._create(path, identity, variables, attrs)

    @classmethod
    def _create(cls, path: Path, identity: Mapping[str, Any], variables: Sequence[Variable],
                attrs: Mapping[str, Any]) -> SweepStore:
        import zarr

        path.mkdir(parents=True, exist_ok=True)
        root = zarr.open_group(str(path), mode="w", zarr_format=2)
        root.attrs.update(dict(attrs))
        for v in variables:
            arr = root.create_array(
                v.name, shape=v.shape, dtype=v.dtype, chunks=v.chunks or (), fill_value=v.fill,
                attributes={**v.attrs, "_ARRAY_DIMENSIONS": list(v.dims)},
                config={"write_empty_chunks": True},  # one file per chunk, always (see write_chunk)
            )
            if v.data is not None:
                arr[...] = v.data
        (path / META_DIR / "done").mkdir(parents=True, exist_ok=True)
        _consolidate(path)
        # the identity goes last: a folder without it is an unfinished creation, not a sweep
        atomic_write_text(path / META_DIR / "identity.json", json.dumps(identity, indent=1, sort_keys=True))
        return cls(path, identity)

    # -- chunks -----------------------------------------------------------------------------
    def done(self) -> set[int]:
        """Chunks with a completion marker."""
        d = self.path / META_DIR / "done"
        return {int(p.name) for p in d.iterdir() if p.name.isdigit()}

    def _array(self, name: str) -> Any:
        a = self._arrays.get(name)
        if a is None:
            a = self._arrays[name] = self._group[name]
        return a

    def write_chunk(self, chunk: int, block: Sequence[int], region: tuple[slice, ...],
                    values: Mapping[str, NDArray[Any]]) -> None:
        """Write a finished chunk's values, make them durable, then mark the chunk done.

        Parameters
        ----------
        chunk : int
            The chunk number (the marker's name).
        block : sequence of int
            The chunk's block index (its Zarr chunk key).
        region : tuple of slice
            Where the values go in each run-shaped array.
        values : mapping name -> array of the region's shape

        Raises
        ------
        OSError
            If a chunk file cannot be written or is missing after the write.
        """
        for name, v in values.items():
            self._array(name)[region] = v
        for name in values:
            # arrays with trailing per-run axes (time, state) hold them in one chunk: index 0
            idx = [int(b) for b in block] + [0] * (self._array(name).ndim - len(block))
            f = self.path / name / (".".join(map(str, idx)) if idx else "0")
            if not f.exists():
                raise OSError(f"chunk {chunk}: Zarr wrote no file {f} for {name} (expected one per chunk)")
            _fsync_file(f)
        atomic_write_text(self.path / META_DIR / "done" / str(int(chunk)), f"{chunk}\n")

    def write_whole(self, name: str, value: NDArray[Any]) -> None:
        """Write a whole small array (the certificate) and mark it done as ``name``."""
        self._array(name)[...] = value
        d = self.path / name
        for f in d.iterdir():
            if not f.name.startswith("."):
                _fsync_file(f)
        atomic_write_text(self.path / META_DIR / f"{name}.done", "done\n")

    def whole_done(self, name: str) -> bool:
        return (self.path / META_DIR / f"{name}.done").exists()

    def finish(self, attrs: Mapping[str, Any], integer_arrays: Sequence[str] = ()) -> None:
        """Record the sweep as complete in the attributes and re-consolidate the metadata.

        The integer arrays (``status``, ``certificate``) are filled with -1 while the sweep
        runs, so that an unfinished chunk reads as missing (xarray masks it); once every chunk
        is written their fill value is dropped, so that xarray opens them as integers.
        """
        for name in integer_arrays:
            meta = self.path / name / ".zarray"
            doc = json.loads(meta.read_text(encoding="utf-8"))
            if doc.get("fill_value") is not None:
                doc["fill_value"] = None
                atomic_write_text(meta, json.dumps(doc, indent=4))
        self._group.attrs.update(dict(attrs))
        _consolidate(self.path)
