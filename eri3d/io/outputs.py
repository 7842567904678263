"""The one writer of results: an output folder that is checked before any work starts,
written atomically, never over an input, and complete or untouched after an interruption.

Every command that writes files (``map2d``, ``map3d``, ``demo``, ...) goes through
:class:`OutputFolder`:

* :meth:`OutputFolder.__init__` checks at once that the folder can be created and written
  (so a bad ``--out`` fails before minutes of rendering, not after).
* Files are staged in a hidden sibling folder while the run works; :meth:`commit` moves
  them into place one ``os.replace`` at a time, the ``last`` file (e.g. ``index.html``)
  after all the others. An interrupted run therefore leaves the folder as it was, or,
  if it was interrupted during the moves, with some files replaced and no new ``last``
  file; the next run completes it. Stale staging folders of earlier interrupted runs are
  removed by the next run on the same folder.
* A path listed in ``protect`` (the inputs of the run) is never written.
* A run that fails or is interrupted calls :meth:`abort`: the staged files are dropped,
  and a folder the run created itself is removed again (a failed run leaves no empty
  output folder behind). ``abort(keep=(...))`` commits the named files instead, for
  diagnostics worth keeping when the work failed (e.g. a fit's report).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_write, fsync_dir
from .images import encode_png

__all__ = ["OutputFolder"]

_STAGE_PREFIX = ".eri3d-partial-"


class OutputFolder:
    """An output folder written as one transaction.

    Parameters
    ----------
    path : path-like
        The folder (created if missing).
    protect : iterable of path-like
        Files that must not be overwritten (the run's inputs).
    last : str, optional
        Name of the file moved into place after all others on :meth:`commit` (the file
        whose presence says the folder is complete).

    Raises
    ------
    InputError
        ``path`` is an existing file, or cannot be created or written.
    """

    def __init__(self, path, *, protect=(), last: str | None = None):
        self.path = Path(path)
        self.last = last
        self._protect = {Path(p).resolve() for p in protect}
        if self.path.exists() and not self.path.is_dir():
            raise InputError(f"{self.path}: exists and is not a folder; expected an output folder")
        self._created: list[Path] = []  # the folders this run made, deepest first (removed by abort)
        missing = self.path.absolute()
        while not missing.exists() and missing != missing.parent:
            self._created.append(missing)
            missing = missing.parent
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            for stale in self.path.parent.glob(_STAGE_PREFIX + self.path.name + "-*"):
                shutil.rmtree(stale, ignore_errors=True)
            self._stage = Path(tempfile.mkdtemp(prefix=f"{_STAGE_PREFIX}{self.path.name}-", dir=self.path.parent))
        except OSError as exc:
            self._remove_created()
            raise InputError(f"{self.path}: cannot create or write the output folder ({exc.strerror or exc})") from None
        self._names: list[str] = []

    def _remove_created(self) -> None:
        for folder in self._created:  # deepest first; stops at the first one not empty
            try:
                folder.rmdir()
            except OSError:
                break

    def _target(self, name: str) -> Path:
        if Path(name).name != name:
            raise InputError(f"{name!r}: output names are plain file names inside the output folder")
        if (self.path / name).resolve() in self._protect:
            raise InputError(f"{self.path / name}: refusing to overwrite an input file; choose another output folder")
        if name not in self._names:
            self._names.append(name)
        return self._stage / name

    def check_names(self, names) -> None:
        """Refuse at once (before any work) if one of ``names`` would overwrite an input."""
        for name in names:
            if (self.path / name).resolve() in self._protect:
                raise InputError(
                    f"{self.path / name}: refusing to overwrite an input file; choose another output folder"
                )

    def write_bytes(self, name: str, data: bytes) -> Path:
        """Stage ``data`` as ``name``; returns the final path (valid after :meth:`commit`)."""
        atomic_write(self._target(name), data)
        return self.path / name

    def write_text(self, name: str, text: str) -> Path:
        return self.write_bytes(name, text.encode("utf-8"))

    def write_png(self, name: str, image: np.ndarray, *, linear: bool = True, bits: int = 8) -> Path:
        """Stage an image as PNG (see :func:`eri3d.io.images.encode_png`)."""
        return self.write_bytes(name, encode_png(image, linear=linear, bits=bits))

    def staged(self, name: str) -> Path:
        """The staged file of ``name`` (for writers that need a path, e.g. mesh exporters)."""
        return self._target(name)

    def stage_dir(self) -> Path:
        """The staging folder, for writers that write several files themselves (e.g.
        OBJ + MTL + PNG); call :meth:`adopt_staged` afterwards."""
        return self._stage

    def adopt_staged(self) -> list[str]:
        """Register the files written directly into :meth:`stage_dir`; returns their names."""
        new = sorted(
            p.name
            for p in self._stage.iterdir()
            if p.is_file() and p.name not in self._names and not p.name.endswith(".tmp")
        )
        for name in new:
            self._target(name)
        return new

    def commit(self) -> list[Path]:
        """Move every staged file into the folder (``last`` at the end); returns the paths."""
        order = [n for n in self._names if n != self.last] + [n for n in self._names if n == self.last]
        done = []
        for name in order:
            os.replace(self._stage / name, self.path / name)
            done.append(self.path / name)
        if done:
            fsync_dir(self.path)  # the renames reach the disk (each file was fsync'ed when staged)
        shutil.rmtree(self._stage, ignore_errors=True)
        return done

    def abort(self, keep=()) -> list[Path]:
        """Drop everything staged, except the files named in ``keep`` (diagnostics of a
        failed run), which are committed; returns their paths. With nothing kept, the
        folder is left as it was: removed again if this run created it (and it is still
        empty: another process may have written into it meanwhile)."""
        keep = [n for n in self._names if n in set(keep) and (self._stage / n).is_file()]
        done = []
        try:
            for name in keep:
                os.replace(self._stage / name, self.path / name)
                done.append(self.path / name)
        finally:
            shutil.rmtree(self._stage, ignore_errors=True)
            if not done:
                self._remove_created()
        return done

    def __enter__(self) -> OutputFolder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()
