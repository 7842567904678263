"""Image files at the package edge: read as linear float32, write PNG atomically.

Reading checks the file's header first (:func:`image_shape`: is it an image, how large),
then converts 8/16-bit sRGB to linear float32 in [0, 1] with the exact sRGB curve
(:func:`eri3d.core.color.srgb_to_linear`). Writing converts linear float to 8-bit sRGB, writes
to a temporary file in the destination folder and renames it into place, so a reader
never sees a half-written file. Writers refuse to overwrite any path passed as
``protect`` (the inputs of a run).
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path

import cv2
import imageio.v3 as iio
import numpy as np
from PIL import Image, UnidentifiedImageError

from ..core.checks import available_memory  # noqa: F401  (re-exported: the CLI's memory check)
from ..core.color import linear_to_srgb, srgb_to_linear
from ..errors import InputError
from .atomic import atomic_write


def image_shape(path) -> tuple[int, int]:
    """``(H, W)`` of an image file from its header, without decoding the pixels.

    Raises
    ------
    InputError
        Naming the file: missing, empty, or not an image format Pillow reads (PNG, JPEG,
        TIFF, BMP, ...), e.g. a text file renamed ``.png``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: image file not found")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: empty file (0 bytes), not a readable image; expected a PNG, JPEG or TIFF image")
    try:
        with warnings.catch_warnings():  # the size is checked by the caller, not by Pillow's warning
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                width, height = im.size
    except Image.DecompressionBombError as exc:
        raise InputError(f"{path}: {exc}; expected a smaller image") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError):
        raise InputError(
            f"{path}: not a readable image: its content is not PNG, JPEG, TIFF, BMP or another image format "
            "Pillow reads"
        ) from None
    return int(height), int(width)


def check_pixel_count(path, shape, max_pixels: int, *, option: str = "max_pixels") -> None:
    """Refuse an image of ``shape`` ``(H, W)`` read from ``path`` with more than ``max_pixels``
    pixels; the message names the file, its size and ``option`` (the override to raise)."""
    h, w = shape
    if h * w > max_pixels:
        raise InputError(
            f"{path}: {w}x{h} image ({h * w / 1e6:.1f} megapixels) is larger than {option} = {max_pixels}; "
            f"downscale it, or raise {option} to at least {h * w}"
        )


def read_image(path, *, linear: bool = True, max_pixels: int | None = None) -> np.ndarray:
    """Read an 8- or 16-bit image file.

    Parameters
    ----------
    path : str or Path
    linear : bool
        Convert sRGB to linear light (default), else return the file's values.
    max_pixels : int, optional
        Refuse (before decoding anything: the size comes from the file's header) an image
        of more pixels than this. Default: no limit beyond Pillow's decompression-bomb one.

    Returns
    -------
    (H, W) or (H, W, 3) float32
        Linear light in [0, 1] if ``linear`` (the default), else the file's sRGB values
        scaled to [0, 1]. An alpha channel is dropped.

    Raises
    ------
    InputError
        Naming the file: missing, empty, not an image, too large, or of an unsupported
        pixel type.
    """
    path = Path(path)
    shape = image_shape(path)
    if max_pixels is not None:
        check_pixel_count(path, shape, max_pixels)
    try:
        if _png_bit_depth(path) == 16:  # Pillow reduces 16-bit RGB PNGs to 8 bits; OpenCV keeps them
            img = _read_png16(path)
        else:
            with warnings.catch_warnings():  # imageio's legacy plugins warn while probing bad files
                warnings.simplefilter("ignore", DeprecationWarning)
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                img = iio.imread(path, plugin="pillow")
    except Exception as exc:  # Pillow raises several types for damaged files
        raise InputError(f"{path}: not a readable image: cannot decode it ({exc})") from None
    if img.dtype == np.uint8:
        arr = img.astype(np.float32) / 255.0
    elif img.dtype == np.uint16:
        arr = img.astype(np.float32) / 65535.0
    elif img.dtype == bool:
        arr = img.astype(np.float32)
    else:
        raise InputError(f"{path}: unsupported pixel type {img.dtype}; expected 8- or 16-bit")
    if arr.ndim == 3:
        if arr.shape[2] == 4:
            arr = arr[..., :3]
        elif arr.shape[2] == 2:
            arr = arr[..., 0]
        elif arr.shape[2] == 1:
            arr = arr[..., 0]
        elif arr.shape[2] != 3:
            raise InputError(f"{path}: {arr.shape[2]} channels; expected 1, 3 or 4")
    elif arr.ndim != 2:
        raise InputError(f"{path}: image has shape {img.shape}; expected (H, W) or (H, W, C)")
    return srgb_to_linear(arr) if linear else arr


def check_writable(path, option: str) -> None:
    """Refuse at once (before any work) an output file ``path`` that cannot be written:
    its folder (or the nearest existing ancestor, where the folders will be made) is
    probed with a temporary file. InputError naming ``option`` and the path."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{option}: {path}: is a folder; expected a file name")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        if not folder.is_dir():
            raise NotADirectoryError(20, "not a folder", str(folder))
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".probe")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise InputError(f"{option}: {path}: cannot write there ({folder}: {exc.strerror or exc})") from None


def to_uint8_srgb(image, *, linear: bool = True) -> np.ndarray:
    """Linear (or already-sRGB if ``linear=False``) float image -> uint8 sRGB, clipped to [0, 1]."""
    arr = np.asarray(image, dtype=np.float32)
    if not np.all(np.isfinite(arr)):
        raise InputError("image to write contains NaN or Inf")
    if linear:
        arr = linear_to_srgb(np.clip(arr, 0.0, 1.0))
    return np.round(np.clip(arr, 0.0, 1.0) * 255.0).astype(np.uint8)


def encode_png(image, *, linear: bool = True, bits: int = 8) -> bytes:
    """PNG bytes of a float image (linear light unless ``linear=False``: then values are
    already display-encoded in [0, 1]) or of a uint8 / uint16 image, as 8- or 16-bit sRGB.

    Floats are clipped to [0, 1]; 16 bits keep 65536 levels, for textures that will be
    read back and computed with (still sRGB-encoded: :func:`read_image` decodes them).
    """
    arr = np.asarray(image)
    if bits not in (8, 16):
        raise InputError(f"bits: {bits!r}; expected 8 or 16")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)):
            raise InputError("image to write contains NaN or Inf")
        enc = linear_to_srgb(np.clip(arr, 0.0, 1.0)) if linear else np.clip(arr, 0.0, 1.0)
        scale = 255.0 if bits == 8 else 65535.0
        arr = np.round(enc.astype(np.float64) * scale).astype(np.uint8 if bits == 8 else np.uint16)
    elif arr.dtype not in (np.uint8, np.uint16):
        raise InputError(f"image to write has dtype {arr.dtype}; expected float, uint8 or uint16")
    if arr.dtype == np.uint16:  # Pillow cannot write 16-bit RGB; OpenCV can (it wants BGR)
        ok, buf = cv2.imencode(".png", np.ascontiguousarray(arr[..., ::-1] if arr.ndim == 3 else arr))
        if not ok:  # pragma: no cover - OpenCV encodes any uint16 (H, W[, 3]) array
            raise InputError("image: OpenCV could not encode a 16-bit PNG")
        return buf.tobytes()
    return iio.imwrite("<bytes>", arr, extension=".png")


def _png_bit_depth(path: Path) -> int | None:
    """Bit depth from a PNG's IHDR chunk, None for other files."""
    with open(path, "rb") as fh:
        head = fh.read(26)
    return head[24] if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR" else None


def _read_png16(path: Path) -> np.ndarray:
    """A 16-bit PNG as uint16 (H, W) or (H, W, 3|4) in RGB(A) order."""
    arr = cv2.imdecode(np.fromfile(path, np.uint8), cv2.IMREAD_UNCHANGED)
    if arr is None:
        raise ValueError("OpenCV cannot decode it")
    if arr.ndim == 3:
        arr = arr[..., [2, 1, 0, 3]] if arr.shape[2] == 4 else arr[..., 2::-1]
    return arr


def write_png(path, image, *, linear: bool = True, bits: int = 8, protect=()) -> Path:
    """Write an image as PNG (:func:`encode_png`), atomically. ``protect`` lists paths that
    must not be overwritten (the inputs)."""
    return atomic_write(Path(path), encode_png(image, linear=linear, bits=bits), protect)


def write_text(path, text: str, *, protect=()) -> Path:
    """Write a UTF-8 text file atomically (reports, JSON, CSV, HTML)."""
    return atomic_write(Path(path), text.encode("utf-8"), protect)
