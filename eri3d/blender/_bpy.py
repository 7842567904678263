"""The one place that imports ``bpy`` (lazily, on first use)."""

from __future__ import annotations

import functools
import sys

__all__ = ["INSTALL_HINT", "BlenderUnavailableError", "blender_available", "bpy_module"]

INSTALL_HINT = (
    "install Blender's Python module with: pip install 'eri3d[blender]' "
    "(bpy 5.0.1, which PyPI has for Python 3.11 only)"
)


class BlenderUnavailableError(RuntimeError):
    """``bpy`` cannot be imported here; the message says how to install it."""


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
