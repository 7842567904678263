"""Input validators shared by the whole package: one place that says what a valid image,
mask, point array, shape or 3-vector is, and how the error for a bad one reads.

Every function raises :class:`~eri3d.errors.InputError` naming ``name`` (the argument or
file) and what a valid value looks like, and returns the validated value in the dtype
the package computes with.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import InputError
from . import _check_kernels

COINCIDENT_PX = 1e-3
"""Two feature points closer than this (pixels) are the same point: one tolerance for
point files, warps and anchors alike."""


def available_memory() -> int | None:
    """Bytes of memory available to a new computation without swapping: ``MemAvailable`` of
    ``/proc/meminfo`` (Linux), else free physical pages (``os.sysconf``), else None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def check_memory(pixels: int, bytes_per_pixel: int, name: str, what: str) -> None:
    """Refuse, before allocating, a computation on ``pixels`` pixels that needs about
    ``bytes_per_pixel`` each when that exceeds :func:`available_memory`; the message names
    ``name`` and says ``what`` would be allocated."""
    available = available_memory()
    need = int(pixels) * int(bytes_per_pixel)
    if available is not None and need > available:
        raise InputError(
            f"{name}: {pixels / 1e6:.1f} megapixels; {what} needs about {need / 1e9:.1f} GB but "
            f"{available / 1e9:.1f} GB of memory is available; expected a smaller image"
        )


FLOAT32_MAX = float(np.finfo(np.float32).max)


def check_float32_range(arr: np.ndarray, name: str, expected: str = "finite values") -> None:
    """Refuse NaN / Inf, and (for wider floats) values that float32, the dtype the package
    computes in, cannot hold (they would become Inf)."""
    if _float32_ok(arr, True):
        return
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: contains NaN or Inf; expected {expected}")
    if arr.dtype.kind == "f" and arr.dtype.itemsize > 4 and arr.size and np.abs(arr).max() > FLOAT32_MAX:
        raise InputError(f"{name}: values up to {np.abs(arr).max():.3g} exceed float32's range ({FLOAT32_MAX:.3g})")


CHECK_BYTES_PER_PIXEL = 16
"""What validating an image costs per pixel (a float32 copy and the finiteness mask of
up to 3 channels): a (broadcast) array whose check alone would not fit is refused."""


def _float32_ok(arr: np.ndarray, allow_negative: bool) -> bool:
    """True when ``arr`` is C-contiguous float32, finite and (unless ``allow_negative``) has
    no sign bit set: :mod:`eri3d.core._check_kernels`. False means "ask numpy" (also for
    other dtypes and layouts, and for ``-0.0``), not "invalid"."""
    if not isinstance(arr, np.ndarray) or arr.dtype != np.float32 or not arr.flags.c_contiguous or not arr.size:
        return False
    mask = _check_kernels.SIGN_OFF if allow_negative else _check_kernels.ALL_BITS
    return _check_kernels.max_bits(arr.reshape(-1).view(np.uint32), mask) < _check_kernels.BAD_BITS


def all_finite(arr: np.ndarray) -> bool:
    """``np.all(np.isfinite(arr))``, in one compiled pass for C-contiguous float32."""
    return _float32_ok(arr, True) or bool(np.all(np.isfinite(arr)))


def check_image(image, name: str, *, allow_negative: bool = False) -> np.ndarray:
    """A linear-light image: real float dtype, shape ``(H, W)`` or ``(H, W, 3)``, finite,
    non-negative (unless ``allow_negative``). Returned as float32."""
    arr = np.asarray(image)
    if arr.dtype.kind != "f":
        raise InputError(
            f"{name}: dtype {arr.dtype}; expected float linear light (read files with "
            "eri3d.io.read_image, or divide 8-bit data by 255 and linearise)"
        )
    if not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 3)) or min(arr.shape[:2], default=0) < 1:
        raise InputError(f"{name}: shape {arr.shape}; expected (H, W) or (H, W, 3)")
    check_memory(arr.shape[0] * arr.shape[1], CHECK_BYTES_PER_PIXEL, name, "checking the image")
    if _float32_ok(arr, allow_negative):  # one compiled pass says the array is valid
        return arr
    check_float32_range(arr, name, "finite linear light")
    if not allow_negative and arr.min() < 0:
        raise InputError(f"{name}: has negative values (min {arr.min():.3g}); expected linear light >= 0")
    return arr.astype(np.float32, copy=False)


def check_rgb(rgb, name: str) -> np.ndarray:
    """An ``(H, W, 3)`` array (any real values), returned as float32."""
    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype.kind not in "fiub":
        raise InputError(f"{name}: shape {arr.shape}; expected (H, W, 3) RGB numbers, got {arr.dtype}")
    return arr.astype(np.float32, copy=False)


def check_mask(mask, shape, name: str, *, allow_empty: bool = False) -> np.ndarray:
    """A boolean ``(H, W)`` mask matching ``shape[:2]``; ``None`` means all True."""
    hw = tuple(int(s) for s in shape[:2])
    if mask is None:
        return np.ones(hw, dtype=bool)
    m = np.asarray(mask)
    if m.shape != hw or m.dtype != bool:
        raise InputError(f"{name}: expected a boolean (H, W) mask of shape {hw}, got {m.dtype} {m.shape}")
    if not allow_empty and not m.any():
        raise InputError(f"{name}: mask selects no pixel; expected at least one True pixel")
    return m


def check_xy(points, name: str) -> np.ndarray:
    """An ``(N, 2)`` array of finite ``(x, y)`` pixel coordinates, as float64."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an (N, 2) array of (x, y) pixel coordinates") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name}: shape {arr.shape}; expected (N, 2) (x, y) pixel coordinates")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise InputError(f"{name}[{bad}] = {arr[bad].tolist()} is not finite; points must be finite pixels")
    return arr


def check_shape(shape, name: str) -> tuple[int, int]:
    """``(H, W)`` positive integers from an ``(H, W)`` or ``(H, W, C)`` shape."""
    try:
        hw = tuple(int(s) for s in tuple(shape)[:2])
    except (TypeError, ValueError):
        raise InputError(f"{name}: {shape!r}; expected (H, W) or (H, W, C) positive integers") from None
    if len(hw) != 2 or min(hw) < 1:
        raise InputError(f"{name}: {shape!r}; expected (H, W) or (H, W, C) positive integers")
    return hw


def check_vec3(value, name: str, *, non_negative: bool = False) -> np.ndarray:
    """Three finite floats (a direction, position or linear RGB colour), as float64."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be 3 finite floats, got {value!r}")
    if non_negative and np.any(arr < 0):
        raise InputError(f"{name} must be non-negative linear RGB floats, got {value!r}")
    return arr


def check_same_shape(image, reference, names=("image", "reference")) -> None:
    """Two arrays of one shape."""
    if np.shape(image) != np.shape(reference):
        raise InputError(f"{names[0]}: shape {np.shape(image)} differs from {names[1]} shape {np.shape(reference)}")


def check_triangles(vertices, faces, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(V, 3)`` float64 vertices and ``(F, 3)`` int64 triangles (shapes only; index range
    and finiteness are the caller's, which knows what its file or object may hold)."""
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InputError(f"{name}.vertices must be (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise InputError(f"{name}.faces must be (F, 3), got {f.shape}")
    return v, f
