"""Outputs that appear whole or not at all.

Every file lasalle writes goes first to a temporary file in the destination's folder (so that
the final :func:`os.replace` is a rename within one file system, which POSIX makes atomic) and
is renamed into place only once it has been written completely, flushed and ``fsync``-ed.  A
reader, or a later run, sees the previous file or the whole new one, never a truncated one:

* a write that raises removes its temporary file and leaves the previous file untouched;
* a process killed mid-write (SIGKILL, power loss) leaves the previous file untouched and at
  most a hidden temporary ``.NAME.tmp-PID-XXXXXXXX.SUFFIX`` beside it (the suffix is kept, so
  that writers which choose a format from it, such as Matplotlib, still do).

:func:`atomic_path` hands out the temporary path, for writers that take a path;
:func:`atomic_write` opens it as a file; :func:`write_bytes_atomic` and
:func:`write_text_atomic` write a whole value; :func:`atomic_outputs` commits several files
together, only if every one of them was written.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_outputs", "atomic_path", "atomic_write", "write_bytes_atomic", "write_text_atomic"]


def fsync_dir(path: str | os.PathLike[str]) -> None:
    """``fsync`` the folder ``path`` so that a rename inside it survives a power loss.

    A no-op where folders cannot be opened (Windows): the rename itself is still atomic.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a folder
    finally:
        os.close(fd)


def _temporary(path: Path) -> Path:
    """A new, empty file beside ``path``, with ``path``'s permissions if it exists (else the
    umask's), named ``.STEM.tmp-PID-RANDOM.SUFFIX``.

    Raises
    ------
    OSError
        If the folder cannot be written (permissions, missing, full).
    """
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        mode = None
    for _ in range(100):
        tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}-{secrets.token_hex(4)}{path.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        try:
            if mode is not None:
                os.chmod(tmp, mode)
        finally:
            os.close(fd)
        return tmp
    raise FileExistsError(f"could not create a temporary file beside {str(path)!r}")  # pragma: no cover


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _discard(tmp: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)


@contextlib.contextmanager
def atomic_outputs(*paths: str | os.PathLike[str], durable: bool = True) -> Iterator[list[Path]]:
    """Write several files and commit them together, only if every one was written.

    Yields one temporary path per destination, in the same folder and with the same suffix;
    write each of them.  When the block ends without an exception, each temporary file is
    ``fsync``-ed and renamed onto its destination; when it raises, every temporary file is
    removed and no destination is touched.  The temporaries are all created before the block
    runs, so that an unwritable destination fails before anything is written.

    Parameters
    ----------
    *paths : path
        The destinations; their folders are created if missing.
    durable : bool
        ``fsync`` each file before its rename and each folder after (default True).

    Yields
    ------
    list of Path
        The temporary paths, in the order of ``paths``.

    Raises
    ------
    OSError
        If a folder cannot be created or written; nothing is then written.
    ValueError
        If a destination is given twice.

    Notes
    -----
    The renames happen one after another once all files are complete: a process killed in
    between leaves some destinations new and others old (each one whole).
    """
    dests = [Path(p) for p in paths]
    if len({os.path.abspath(d) for d in dests}) != len(dests):
        raise ValueError(f"atomic_outputs: a destination is given twice: {[str(d) for d in dests]}")
    tmps: list[Path] = []
    try:
        for d in dests:
            d.parent.mkdir(parents=True, exist_ok=True)
            tmps.append(_temporary(d))
        yield list(tmps)
        for t in tmps:
            if not t.exists():
                raise FileNotFoundError(f"the writer removed its temporary file {str(t)!r}")
            if durable:
                _fsync_file(t)
        for t, d in zip(tmps, dests):
            os.replace(t, d)
    except BaseException:
        for t in tmps:
            _discard(t)
        raise
    if durable:
        for folder in {d.parent for d in dests}:
            fsync_dir(folder)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, durable: bool = True) -> Iterator[Path]:
    """A temporary path to write; renamed onto ``path`` if the block succeeds.

    The one-file :func:`atomic_outputs`: the temporary path keeps ``path``'s suffix, for writers
    that choose a format from it.

    Raises
    ------
    OSError
        If the folder cannot be created or written.
    """
    with atomic_outputs(path, durable=durable) as (tmp,):
        yield tmp


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w", *, encoding: str | None = "utf-8",
                 newline: str | None = None, durable: bool = True) -> Iterator[IO[Any]]:
    """Open a temporary file to write; it replaces ``path`` only if the block succeeds.

    Parameters
    ----------
    path : path
        The destination.
    mode : {"w", "wb"}
        Text or binary.
    encoding, newline
        As in :func:`open` (text mode only).
    durable : bool
        ``fsync`` before the rename (default True).

    Raises
    ------
    ValueError
        If ``mode`` is neither ``"w"`` nor ``"wb"``.
    OSError
        If the folder cannot be created or written; ``path`` is then untouched.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb'; got {mode!r}")
    with atomic_path(path, durable=durable) as tmp:
        if mode == "wb":
            f: IO[Any] = open(tmp, "wb")  # noqa: SIM115 - closed below, before the rename
        else:
            f = open(tmp, "w", encoding=encoding, newline=newline)  # noqa: SIM115
        with f:
            yield f


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes, *, durable: bool = True) -> Path:
    """Replace ``path`` by ``data`` atomically; return ``path``.

    Raises
    ------
    OSError
        If the folder cannot be created or written; ``path`` is then untouched.
    """
    with atomic_write(path, "wb", durable=durable) as f:
        f.write(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8",
                      durable: bool = True) -> Path:
    """Replace ``path`` by ``text`` atomically; return ``path``.

    Raises
    ------
    OSError
        If the folder cannot be created or written; ``path`` is then untouched.
    """
    return write_bytes_atomic(path, text.encode(encoding), durable=durable)
