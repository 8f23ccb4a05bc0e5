"""The sweep's Zarr store: one variable per metric, one writer, verified chunks, resume.

Layout of ``DIR`` (Zarr format 2 with consolidated metadata, so that ``xarray.open_zarr(DIR)``
opens it without a warning; written with zarr-python 3):

* one array per coordinate (the gain axes, the initial-condition axes, or ``run`` and one
  array per state along it) and per data variable (each metric, ``status``, ``certificate``),
  each with its dimension names in ``_ARRAY_DIMENSIONS``;
* the fixed settings, axis meanings and the sweep's identity in the root attributes;
* ``DIR/.lasalle/identity.json``: the identity of the sweep (what was asked, and which code);
* ``DIR/.lasalle/done/<chunk>``: one marker a finished chunk, holding the SHA-256 of each of
  the chunk's files (``certificate.done`` the same for the certificate);
* ``DIR/.lasalle/lock``: the writer's lock, holding its process id.

**One writer.**  A sweep holds an exclusive OS lock (``flock``) on ``DIR/.lasalle/lock`` from
before it looks at the store until it ends; a second sweep on the same folder is refused with
:class:`SweepLockedError`, naming the holder's process id.  The kernel drops the lock when the
process ends, however it ends (``kill -9`` included), so a lock is never stale.  The lock file
itself stays in the store (removing it while another process may have it open would let two
writers lock two different files).

**Atomicity.**  A chunk of the run array is exactly one Zarr chunk of every run-shaped array
(see :mod:`lasalle.sweep.plan`), so chunks never share a file.  A chunk's marker is written
only after every data file of the chunk has been written, read back, hashed and
``fsync``-ed: to a temporary name, ``fsync``-ed, then renamed into place with
:func:`os.replace` and the folder ``fsync``-ed.

**Resume verifies what it trusts.**  On resume a chunk counts as done only if its marker
parses and every file it names still holds the bytes it hashed; otherwise the marker is
dropped and the chunk recomputed.  The store's other files (Zarr metadata, coordinates,
attributes, consolidated metadata) are compared byte for byte with what a fresh creation
writes, and rewritten where they differ.  So a store damaged by any cause (a chunk file
deleted or truncated, a variable's folder removed, a metadata file overwritten) heals on the
next run, to the bytes of an undamaged store.

**Nothing half-built.**  A new store is created once the chunks can run (the cluster is
reached), a store of another sweep is replaced only when the first chunk's values are in hand,
and a sweep that fails before storing a chunk (an unreachable scheduler, a metric that cannot
be computed) removes what it created: the folder is left as it was found, and removed if the
sweep made it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._atomic import fsync_dir, write_bytes_atomic, write_text_atomic
from ..errors import LasalleError, ParameterError

#: The folder of the sweep's own bookkeeping inside the store.
META_DIR = ".lasalle"

#: The lock file in :data:`META_DIR`.
LOCK_FILE = "lock"

#: Root attribute that says every chunk (and the certificate) is stored.
COMPLETE = "complete"


class SweepMismatchError(LasalleError, ValueError):
    """An existing store belongs to a different sweep (grid, settings or code version).

    Attributes
    ----------
    path : Path
        The store.
    changed : tuple of str
        The parts of the sweep's identity that differ from the stored one, under the names of
        :func:`lasalle.sweep`'s arguments (``"t_final"``, ``"gain_axes"``, ``"code"`` ...);
        empty when the stored identity could not be read part by part.
    """

    def __init__(self, message: str, path: Path | None = None, changed: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.path = path
        self.changed = tuple(changed)


class SweepLockedError(LasalleError, RuntimeError):
    """Another process is writing the sweep store: a store has one writer.

    Attributes
    ----------
    path : Path
        The store.
    pid : int or None
        The process id of the writer holding the lock (None if it could not be read).
    """

    def __init__(self, path: Path, pid: int | None) -> None:
        self.path, self.pid = Path(path), pid
        holder = f"process {pid}" if pid is not None else "another process"
        super().__init__(
            f"the sweep store {str(path)!r} is being written by {holder} (it holds "
            f"{str(Path(path) / META_DIR / LOCK_FILE)!r}); a store has one writer: wait for that sweep to end "
            "or stop it, then run this one again (it resumes), or use another --out folder"
        )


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

    @property
    def blocks(self) -> tuple[int, ...]:
        """Zarr chunks along each dimension."""
        return tuple(math.ceil(s / c) if c else 1 for s, c in zip(self.shape, self.chunks))

    def key(self, index: Sequence[int]) -> str:
        """The store key (path relative to the store) of the Zarr chunk at block ``index``;
        trailing dimensions left out of ``index`` are in one chunk (index 0)."""
        idx = [int(i) for i in index] + [0] * (len(self.shape) - len(index))
        return f"{self.name}/{'.'.join(map(str, idx)) if idx else '0'}"


# ---------------------------------------------------------------------------------------------
# The lock
# ---------------------------------------------------------------------------------------------
def _try_lock(fd: int) -> bool:
    """Take an exclusive lock on the open file ``fd`` without waiting; False if it is held."""
    if sys.platform == "win32":  # pragma: no cover - exercised on Windows only
        import msvcrt

        try:
            os.lseek(fd, 0, os.SEEK_SET)
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True
    import fcntl

    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def _holder(lock_file: Path) -> int | None:
    """The process id written in ``lock_file`` by its holder (None if none can be read yet)."""
    for _ in range(20):  # the holder writes its id just after it locks: give it a moment
        try:
            text = lock_file.read_text(encoding="ascii").strip()
        except (OSError, UnicodeDecodeError):
            text = ""
        if text.isdigit():
            return int(text)
        time.sleep(0.01)
    return None


class StoreLock:
    """An exclusive OS lock on a store's lock file, held until :meth:`release` (or the process
    ends: the kernel drops it then, so a killed writer never leaves a stale lock).

    Use :meth:`acquire`.
    """

    def __init__(self, lock_file: Path, fd: int) -> None:
        self.lock_file = lock_file
        self._fd: int | None = fd

    @classmethod
    def acquire(cls, lock_file: Path, store: Path) -> StoreLock:
        """Lock ``lock_file`` (created if missing) and write this process's id into it.

        Raises
        ------
        SweepLockedError
            If another process holds the lock.
        """
        for _ in range(10):
            fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                locked = _try_lock(fd)
                # the file may have been replaced between open and lock: then lock the new one
                same = locked and os.path.samestat(os.fstat(fd), os.stat(lock_file))
            except FileNotFoundError:
                same = False
            except BaseException:
                os.close(fd)
                raise
            if not locked:
                os.close(fd)
                raise SweepLockedError(store, _holder(lock_file))
            if same:
                os.ftruncate(fd, 0)
                os.lseek(fd, 0, os.SEEK_SET)
                os.write(fd, f"{os.getpid()}\n".encode("ascii"))
                return cls(lock_file, fd)
            os.close(fd)
        raise SweepLockedError(store, _holder(lock_file))  # pragma: no cover - a file replaced 10 times

    def release(self) -> None:
        """Drop the lock (closing its file); idempotent."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)


# ---------------------------------------------------------------------------------------------
# The skeleton: every file but the chunks' data, as a fresh creation writes it
# ---------------------------------------------------------------------------------------------
def _integer_arrays(variables: Sequence[Variable]) -> list[str]:
    """Integer arrays without data (``status``, ``certificate``): filled with -1 while the sweep
    runs, so that an unfinished chunk reads as missing; without a fill value once complete."""
    return [v.name for v in variables if v.dtype.startswith("i") and v.data is None]


def _skeleton(variables: Sequence[Variable], attrs: Mapping[str, Any], *, complete: bool) -> dict[str, bytes]:
    """The bytes of every file of a new store other than the chunks of the data variables
    (Zarr group and array metadata, coordinate chunks, consolidated metadata), by store key.

    Written by zarr into memory, so that they are exactly the bytes it writes to a folder; with
    ``complete`` the root attributes say so and the integer arrays lose their fill value.
    """
    import zarr
    from zarr.storage import MemoryStore

    files: dict[str, Any] = {}
    store = MemoryStore(files)
    root = zarr.open_group(store, mode="w", zarr_format=2)
    root.attrs.update({**attrs, COMPLETE: complete})
    for v in variables:
        arr = root.create_array(
            v.name, shape=v.shape, dtype=v.dtype, chunks=v.chunks or (), fill_value=v.fill,
            attributes={**v.attrs, "_ARRAY_DIMENSIONS": list(v.dims)},
            config={"write_empty_chunks": True},  # one file per chunk, always (see write_chunk)
        )
        if v.data is not None:
            arr[...] = v.data
    out = {k: b.to_bytes() for k, b in files.items()}
    if complete:
        for name in _integer_arrays(variables):
            doc = json.loads(out[f"{name}/.zarray"])
            doc["fill_value"] = None
            out[f"{name}/.zarray"] = json.dumps(doc, indent=4).encode()
            files[f"{name}/.zarray"] = type(files[f"{name}/.zarray"]).from_bytes(out[f"{name}/.zarray"])
    zarr.consolidate_metadata(store)
    out[".zmetadata"] = files[".zmetadata"].to_bytes()
    return out


def _read(path: Path) -> bytes | None:
    try:
        return path.read_bytes()
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
        return None


def _hash_and_sync(path: Path) -> str:
    """SHA-256 of the file's bytes, after making them durable.

    Raises
    ------
    OSError
        If the file is missing.
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
        os.fsync(f.fileno())
    return h.hexdigest()


def _sha256(path: Path) -> str | None:
    try:
        with open(path, "rb") as f:
            return hashlib.file_digest(f, "sha256").hexdigest()
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
        return None


def _read_json(path: Path) -> Any:
    """The JSON document in ``path``; None if it is missing or does not parse."""
    data = _read(path)
    if data is None:
        return None
    try:
        return json.loads(data)
    except (ValueError, UnicodeDecodeError):
        return None


def _identity_diff(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    keys = sorted(set(old) | set(new))
    return [k for k in keys if old.get(k) != new.get(k)]


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    else:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()


def _clear(path: Path) -> None:
    """Remove everything in the store folder but the lock file; the identity goes first, so that
    a clearing cut short leaves a folder that reads as an unfinished creation."""
    meta = path / META_DIR
    _remove(meta / "identity.json")
    for p in path.iterdir():
        if p.name != META_DIR:
            _remove(p)
    for p in meta.iterdir():
        if p.name != LOCK_FILE:
            _remove(p)


# ---------------------------------------------------------------------------------------------
# The store
# ---------------------------------------------------------------------------------------------
class SweepStore:
    """A sweep store opened for writing by this process alone; open with :meth:`open`, as a
    context manager (leaving it drops the lock, and removes what a failed first chunk left).

    Attributes
    ----------
    path : Path
        The store folder.
    identity : dict
        The identity this store is written for (see ``lasalle.sweep.core``).
    """

    def __init__(self, path: Path, identity: Mapping[str, Any], variables: Sequence[Variable],
                 attrs: Mapping[str, Any], chunked: Sequence[str], lock: StoreLock, mode: str,
                 made: Sequence[Path]) -> None:
        self.path = Path(path)
        self.identity = dict(identity)
        self._variables = {v.name: v for v in variables}
        self._attrs = dict(attrs)
        self._chunked = tuple(chunked)
        self._whole = tuple(v.name for v in variables if v.data is None and v.name not in self._chunked)
        unknown = set(self._chunked) - set(self._variables)
        if unknown:
            raise ValueError(f"chunked arrays {sorted(unknown)} are not variables of the store")
        self._lock = lock
        self._mode = mode  # "resume": a store of this sweep; "create" / "replace": made at the first chunk
        self._made = list(made)  # folders this call created (removed if it fails before a chunk)
        self._fresh = mode != "resume"  # created (or replaced) by this call
        self._group: Any = None
        self._arrays: dict[str, Any] = {}
        self._done: set[int] = set()
        self._markers_written = 0

    # -- opening ---------------------------------------------------------------------------
    @classmethod
    def open(
        cls, path: Path, identity: Mapping[str, Any], variables: Sequence[Variable], attrs: Mapping[str, Any],
        *, chunked: Sequence[str], new_store: bool = False,
    ) -> SweepStore:
        """Lock the sweep store at ``path`` and open it to resume it, or prepare to create it.

        A store of the same sweep is verified (see the module docstring) and opened; a new one is
        created, and a store of another sweep replaced (with ``new_store``), only when the first
        chunk is written.

        Parameters
        ----------
        path : Path
            The store folder.
        identity : mapping
            ``{"digest": str, "parts": mapping}``: what the store is for.
        variables : sequence of Variable
            Its arrays.
        attrs : mapping
            Its root attributes.
        chunked : sequence of str
            The arrays every chunk writes (the others without data are written whole).
        new_store : bool
            Replace a store of another sweep instead of refusing.

        Raises
        ------
        SweepLockedError
            If another process is writing the store.
        SweepMismatchError
            If ``path`` holds another sweep (and ``new_store`` is False): the message names what
            differs.
        ParameterError
            If ``path`` exists and is not a sweep store (a file, or a folder with other content).
        """
        path = Path(path)
        meta = path / META_DIR
        if path.exists() and not path.is_dir():
            raise ParameterError(f"the sweep store must be a folder; {str(path)!r} is a file")
        if path.is_dir() and not meta.is_dir() and any(path.iterdir()):
            raise ParameterError(
                f"{str(path)!r} exists and is not a lasalle sweep store (no {META_DIR}/identity.json); "
                "choose an empty or new folder"
            )
        made: list[Path] = []
        for folder in (path, meta):
            if not folder.exists():
                folder.mkdir(parents=True, exist_ok=True)
                made.append(folder)
        lock = StoreLock.acquire(meta / LOCK_FILE, path)  # refused: nothing of ours to remove
        try:
            old = _read_json(meta / "identity.json")
            if not isinstance(old, Mapping) or "digest" not in old:
                mode = "create"  # empty, or a creation of ours that died before its identity was written
            elif old["digest"] == identity["digest"]:
                mode = "resume"
            elif new_store:
                mode = "replace"
            else:
                parts = old.get("parts") if isinstance(old.get("parts"), Mapping) else {}
                changed = tuple(_identity_diff(parts, identity["parts"]))
                what = ", ".join(changed) or "the digest"
                raise SweepMismatchError(
                    f"{str(path)!r} holds a different sweep ({what} changed: stored {old.get('digest')}, "
                    f"this one {identity['digest']}); results are never mixed: use another --out folder, "
                    "or new_store=True (--new-store) to replace it", path, changed)
            store = cls(path, identity, variables, attrs, chunked, lock, mode, made)
            if mode == "resume":
                store._verify()
        except BaseException:
            lock.release()
            raise
        return store

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        try:
            if kind is not None and self._fresh and self._markers_written == 0:
                self._abandon()
        finally:
            self.close()

    def close(self) -> None:
        """Drop the lock; idempotent."""
        self._lock.release()

    def _abandon(self) -> None:
        """Undo a creation that stored no chunk: remove what it wrote, and the folders it made."""
        if self._group is not None:
            _clear(self.path)
            self._group = None
        if self.path / META_DIR in self._made:
            # ours alone: nobody else can have opened the lock file inside a folder we just made
            # without being refused, and a later writer checks that its lock file is the live one
            with contextlib.suppress(FileNotFoundError):
                (self.path / META_DIR / LOCK_FILE).unlink()
        for folder in reversed(self._made):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty

    def prepare(self) -> None:
        """Create a new store now, before the first chunk is computed (a store of another sweep
        is replaced only when the first chunk is written, so that it survives a sweep that fails
        before that).  A no-op when resuming."""
        if self._mode == "create":
            self._materialize()

    def _materialize(self) -> None:
        """Create the store (replacing what the folder held), at the latest when the first value
        is written."""
        if self._group is not None:
            return
        if self._mode != "resume":
            _clear(self.path)
            files = _skeleton(list(self._variables.values()), self._attrs, complete=False)
            self._write_files(files)
            (self.path / META_DIR / "done").mkdir(parents=True, exist_ok=True)
            # the identity goes last: a folder without it is an unfinished creation, not a sweep
            write_text_atomic(self.path / META_DIR / "identity.json",
                              json.dumps(self.identity, indent=1, sort_keys=True))
            self._mode = "resume"
        self._open_group()

    def _open_group(self) -> None:
        import zarr

        self._group = zarr.open_group(str(self.path), mode="r+", zarr_format=2, use_consolidated=False)
        self._arrays = {}

    def _write_files(self, files: Mapping[str, bytes]) -> None:
        """Write store files by key, each atomically; ``.zmetadata`` last."""
        for key in sorted(files, key=lambda k: (k == ".zmetadata", k)):
            write_bytes_atomic(self.path / key, files[key])

    # -- verification ----------------------------------------------------------------------
    def _chunk_keys(self, chunk: int) -> dict[str, str]:
        """Store key of chunk ``chunk``'s file in each chunked array."""
        out = {}
        for name in self._chunked:
            v = self._variables[name]
            out[name] = v.key(np.unravel_index(chunk, v.blocks))
        return out

    def _n_chunks(self) -> int:
        if not self._chunked:
            return 0
        return math.prod(self._variables[self._chunked[0]].blocks)

    def _marker_ok(self, marker: Path, keys: Iterable[str]) -> bool:
        doc = _read_json(marker)
        if not isinstance(doc, Mapping) or not isinstance(doc.get("files"), Mapping):
            return False
        files = doc["files"]
        if set(files) != set(keys):
            return False
        return all(_sha256(self.path / k) == files[k] for k in files)

    def _whole_keys(self, name: str) -> list[str]:
        v = self._variables[name]
        return [v.key(idx) for idx in np.ndindex(*v.blocks)]

    def _verify(self) -> None:
        """Resume: trust a chunk marker only if the files match it, and the store's other files
        only if they are what a creation writes; rewrite those that are not, and drop the
        markers that lie, so that the damaged chunks are recomputed.  A store that is not
        complete after that is marked incomplete (its metadata as during a run)."""
        self._remove_temporaries()
        variables = list(self._variables.values())
        fresh = _skeleton(variables, self._attrs, complete=False)
        final = _skeleton(variables, self._attrs, complete=True)
        on_disk = {k: _read(self.path / k) for k in fresh}
        done_dir = self.path / META_DIR / "done"
        done_dir.mkdir(parents=True, exist_ok=True)
        n = self._n_chunks()
        self._done = set()
        for marker in done_dir.iterdir():
            if not marker.name.isdigit():
                continue
            c = int(marker.name)
            if c < n and self._marker_ok(marker, self._chunk_keys(c).values()):
                self._done.add(c)
            else:
                marker.unlink()
        for name in self._whole:
            marker = self.path / META_DIR / f"{name}.done"
            if marker.exists() and not self._marker_ok(marker, self._whole_keys(name)):
                marker.unlink()
        complete = (all(on_disk[k] == final[k] for k in final) and len(self._done) == n
                    and all(self.whole_done(name) for name in self._whole))
        if not complete:
            self._write_files({k: b for k, b in fresh.items() if on_disk[k] != b})
            fsync_dir(done_dir)
        self._open_group()

    def _remove_temporaries(self) -> None:
        """Remove the temporary files of writers that died mid-write (we hold the lock: no
        writer is alive) from the folders this module writes into."""
        folders = [self.path, self.path / META_DIR, self.path / META_DIR / "done"]
        folders += [self.path / name for name in self._variables]
        for folder in folders:
            with contextlib.suppress(FileNotFoundError, NotADirectoryError):
                for entry in os.scandir(folder):
                    if entry.name.startswith(".") and ".tmp-" in entry.name and entry.is_file(follow_symlinks=False):
                        with contextlib.suppress(FileNotFoundError):
                            os.unlink(entry.path)

    # -- chunks ----------------------------------------------------------------------------
    def done(self) -> set[int]:
        """Chunks stored and verified (empty for a store still to be created)."""
        return set(self._done) if self._mode == "resume" else set()

    def _array(self, name: str) -> Any:
        a = self._arrays.get(name)
        if a is None:
            a = self._arrays[name] = self._group[name]
        return a

    def write_chunk(self, chunk: int, block: Sequence[int], region: tuple[slice, ...],
                    values: Mapping[str, NDArray[Any]]) -> None:
        """Write a finished chunk's values, make them durable, then mark the chunk done.

        The first chunk written creates the store (or replaces the other sweep's).

        Parameters
        ----------
        chunk : int
            The chunk number (the marker's name).
        block : sequence of int
            The chunk's block index (its Zarr chunk key).
        region : tuple of slice
            Where the values go in each run-shaped array.
        values : mapping name -> array of the region's shape
            One entry per chunked array.

        Raises
        ------
        OSError
            If a chunk file cannot be written or is missing after the write.
        ValueError
            If ``values`` does not hold exactly the chunked arrays.
        """
        if set(values) != set(self._chunked):
            raise ValueError(f"chunk {chunk} has values for {sorted(values)}; the store's chunked arrays are "
                             f"{sorted(self._chunked)}")
        self._materialize()
        for name, v in values.items():
            self._array(name)[region] = v
        files = {}
        for name in values:
            key = self._variables[name].key(block)
            f = self.path / key
            if not f.exists():
                raise OSError(f"chunk {chunk}: Zarr wrote no file {f} for {name} (expected one per chunk)")
            files[key] = _hash_and_sync(f)
        doc = {"chunk": int(chunk), "files": dict(sorted(files.items()))}
        write_text_atomic(self.path / META_DIR / "done" / str(int(chunk)), json.dumps(doc, indent=1) + "\n")
        self._done.add(int(chunk))
        self._markers_written += 1

    def write_whole(self, name: str, value: NDArray[Any]) -> None:
        """Write a whole small array (the certificate) and mark it done as ``name``."""
        self._materialize()
        self._array(name)[...] = value
        files = {k: _hash_and_sync(self.path / k) for k in self._whole_keys(name)}
        doc = {"files": dict(sorted(files.items()))}
        write_text_atomic(self.path / META_DIR / f"{name}.done", json.dumps(doc, indent=1) + "\n")

    def whole_done(self, name: str) -> bool:
        """``name`` (written whole) is stored and its files match its marker."""
        marker = self.path / META_DIR / f"{name}.done"
        return self._mode == "resume" and self._marker_ok(marker, self._whole_keys(name))

    def finish(self) -> None:
        """Record the sweep as complete: the root attribute ``complete``, the integer arrays
        without fill value (so that xarray opens them as integers), the consolidated metadata.

        Each file is replaced atomically, the consolidated metadata last.
        """
        self._materialize()
        final = _skeleton(list(self._variables.values()), self._attrs, complete=True)
        self._write_files({k: b for k, b in final.items() if _read(self.path / k) != b})
