"""Atomic, durable file writes: the one writer every output of the package goes through.

:func:`atomic_write` writes a temporary file next to the target (or in a given scratch
folder on the same file system), flushes and fsyncs it, renames it over the target and
fsyncs the folder: after a crash or a power loss the target holds its old bytes or the new
ones, never a mix, and a rename that returned is on disk. An OS error (no permission, disk
full) is raised naming the target, never the temporary file. Used by
:class:`eri3d.io.outputs.OutputFolder`, the image and mesh writers of :mod:`eri3d.io` and
the dataset's layout (:mod:`eri3d.dataset.layout`).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import InputError

__all__ = ["atomic_write", "write_durably", "fsync_dir", "named_os_errors"]


class named_os_errors:
    """Context manager: re-raise an OS error without a file name as one naming ``path``, so
    the message a user sees is ``<path>: No space left on device``."""

    def __init__(self, path):
        self.path = Path(path)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None and issubclass(exc_type, OSError) and exc.filename is None:
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from None
        return False


def fsync_dir(path) -> None:
    """fsync the folder ``path``: the renames and new names in it reach the disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_durably(path, data: bytes, *, fd: int | None = None) -> None:
    """Write ``data`` to ``path`` (created or truncated; or to the open descriptor ``fd`` of
    it, which is closed), flushed and fsync'ed before it returns; not atomic by itself
    (:func:`atomic_write` is)."""
    with named_os_errors(path), open(path, "wb") if fd is None else os.fdopen(fd, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path, data: bytes, protect=(), *, scratch=None) -> Path:
    """Write ``data`` to ``path`` atomically and durably (module docstring); returns ``path``.

    ``protect``: input files never to overwrite (InputError naming ``path``). ``scratch``:
    the folder of the temporary file (default ``path``'s own folder, where it is hidden:
    ``.<name>.<random>.tmp``; it must be on the same file system), created if missing. The
    file gets the usual permissions (0666 less the umask). A failure or an interrupt removes
    the temporary file next to the target; one in ``scratch`` (``<name>.<random>.tmp``) is
    left to that folder's owner, as a killed process leaves it (the dataset empties its
    ``.tmp/``).
    """
    path = Path(path)
    resolved = path.resolve()
    for p in protect:
        if Path(p).resolve() == resolved:
            raise InputError(f"{path}: refusing to overwrite an input file; choose another output path")
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        folder = path.parent if scratch is None else Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        prefix = f".{path.name}." if scratch is None else f"{path.name}."
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=prefix, suffix=".tmp")
        write_durably(tmp, data, fd=fd)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600
        os.replace(tmp, path)
        tmp = None
        fsync_dir(path.parent)
    except BaseException as exc:
        if tmp is not None and scratch is None and os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise
    return path
