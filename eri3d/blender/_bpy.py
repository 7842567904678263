"""The one place that imports ``bpy`` (lazily, on first use)."""

from __future__ import annotations

import contextlib
import functools
import os
import sys

from ..errors import RenderingUnavailableError

__all__ = ["INSTALL_HINT", "BlenderUnavailableError", "blender_available", "bpy_module", "quiet"]

INSTALL_HINT = (
    "install Blender's Python module with: pip install 'eri3d[blender]' "
    "(bpy 5.0.1, which PyPI has for Python 3.11 only)"
)


class BlenderUnavailableError(RenderingUnavailableError):
    """``bpy`` cannot be imported here; the message says how to install it (a
    :class:`~eri3d.errors.RenderingUnavailableError`: the command line exits with status 1,
    the machine cannot do it, printing the message)."""


@functools.cache
def bpy_module():
    """The ``bpy`` module, imported on first use.

    Raises
    ------
    BlenderUnavailableError
        ``bpy`` is not installed (or fails to load), with :data:`INSTALL_HINT`.
    """
    try:
        import bpy
    except ImportError as exc:
        python = f"{sys.version_info.major}.{sys.version_info.minor}"
        raise BlenderUnavailableError(f"bpy is not importable on Python {python} ({exc}); {INSTALL_HINT}") from None
    return bpy


def blender_available() -> bool:
    """True when ``bpy`` can be imported."""
    try:
        bpy_module()
    except BlenderUnavailableError:
        return False
    return True


@contextlib.contextmanager
def quiet():
    """Silence what Blender prints on standard output (render progress, "Info: Saved ...")
    while the block runs: it writes to file descriptor 1 from C, past ``sys.stdout``.
    Standard error, where Blender's errors go, is left alone."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            try:
                yield
            finally:
                sys.stdout.flush()
                os.dup2(saved, 1)
    finally:
        os.close(saved)
