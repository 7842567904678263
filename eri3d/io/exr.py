"""OpenEXR files of linear float images: a small writer (and a reader of what it writes).

No library is needed for the subset eri3d writes: a single-part scanline file, one
scanline per block, no compression, 32-bit ``FLOAT`` channels (``R``, ``G``, ``B`` for
an ``(H, W, 3)`` image, ``Y`` for ``(H, W)``), data and display window ``(0, 0)`` to
``(W - 1, H - 1)``, increasing-y line order. This is the layout of the OpenEXR file
format specification ("OpenEXR File Layout"), which every EXR reader accepts. Values are
written as they are: linear light, not clipped.

:func:`read_exr` reads back exactly that subset (it refuses compressed or tiled files);
it exists for tests and round trips, not as a general EXR reader.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["encode_exr", "read_exr"]

_MAGIC = 20000630
_FLOAT = 2  # EXR pixel type FLOAT (UINT = 0, HALF = 1)


def _attribute(name: str, kind: str, value: bytes) -> bytes:
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value


def encode_exr(image) -> bytes:
    """EXR bytes of a float image.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) float array
        Linear light (any finite floats; stored as float32, not clipped). Row 0 is the top.

    Raises
    ------
    InputError
        Not a finite float ``(H, W)`` / ``(H, W, 3)`` array.
    """
    arr = np.asarray(image)
    if arr.dtype.kind != "f" or not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 3)) or 0 in arr.shape:
        raise InputError(f"EXR image: {arr.dtype} {arr.shape}; expected float (H, W) or (H, W, 3)")
    if not np.all(np.isfinite(arr)):
        raise InputError("EXR image contains NaN or Inf")
    arr = arr.astype("<f4")
    h, w = arr.shape[:2]
    names = ("Y",) if arr.ndim == 2 else ("R", "G", "B")
    planes = {"Y": arr} if arr.ndim == 2 else {n: arr[..., i] for i, n in enumerate(names)}
    order = sorted(names)  # the specification stores channels in alphabetical order
    chlist = b"".join(n.encode() + b"\0" + struct.pack("<iB3xii", _FLOAT, 0, 1, 1) for n in order) + b"\0"
    box = struct.pack("<iiii", 0, 0, w - 1, h - 1)
    header = (
        struct.pack("<ii", _MAGIC, 2)
        + _attribute("channels", "chlist", chlist)
        + _attribute("compression", "compression", b"\0")
        + _attribute("dataWindow", "box2i", box)
        + _attribute("displayWindow", "box2i", box)
        + _attribute("lineOrder", "lineOrder", b"\0")
        + _attribute("pixelAspectRatio", "float", struct.pack("<f", 1.0))
        + _attribute("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0))
        + _attribute("screenWindowWidth", "float", struct.pack("<f", 1.0))
        + b"\0"
    )
    row_bytes = 4 * w * len(order)
    block = 8 + row_bytes
    start = len(header) + 8 * h
    offsets = np.arange(h, dtype="<u8") * block + start
    rows = np.concatenate([planes[n] for n in order], axis=1)  # (H, C * W): one channel after the other
    blocks = np.empty((h, block), np.uint8)
    blocks[:, :8] = np.c_[np.arange(h, dtype="<i4"), np.full(h, row_bytes, "<i4")].view(np.uint8)
    blocks[:, 8:] = np.ascontiguousarray(rows).view(np.uint8).reshape(h, row_bytes)
    return header + offsets.tobytes() + blocks.tobytes()


def read_exr(path) -> np.ndarray:
    """Read an uncompressed scanline FLOAT EXR (what :func:`encode_exr` writes) as float32
    ``(H, W, 3)`` (channels R, G, B) or ``(H, W)`` (channel Y)."""
    path = Path(path)
    data = path.read_bytes()
    if len(data) < 8 or struct.unpack_from("<i", data)[0] != _MAGIC:
        raise InputError(f"{path}: not an OpenEXR file")
    pos, attrs = 8, {}
    try:
        while data[pos] != 0:
            name_end = data.index(b"\0", pos)
            kind_end = data.index(b"\0", name_end + 1)
            (size,) = struct.unpack_from("<i", data, kind_end + 1)
            attrs[data[pos:name_end].decode()] = data[kind_end + 5 : kind_end + 5 + size]
            pos = kind_end + 5 + size
        pos += 1
        channels, p = [], 0
        chlist = attrs["channels"]
        while chlist[p] != 0:
            end = chlist.index(b"\0", p)
            kind = struct.unpack_from("<i", chlist, end + 1)[0]
            channels.append((chlist[p:end].decode(), kind))
            p = end + 17
        x0, y0, x1, y1 = struct.unpack("<iiii", attrs["dataWindow"])
    except (IndexError, KeyError, ValueError, struct.error):
        raise InputError(f"{path}: broken or unsupported OpenEXR header") from None
    if attrs.get("compression") != b"\0" or any(kind != _FLOAT for _, kind in channels):
        raise InputError(f"{path}: only uncompressed FLOAT EXR files are read")
    h, w = y1 - y0 + 1, x1 - x0 + 1
    offsets = np.frombuffer(data, "<u8", h, pos)
    planes = np.empty((h, len(channels), w), np.float32)
    for row, off in enumerate(offsets):
        planes[row] = np.frombuffer(data, "<f4", len(channels) * w, int(off) + 8).reshape(len(channels), w)
    by_name = {name: planes[:, i] for i, (name, _) in enumerate(channels)}
    if set(by_name) == {"Y"}:
        return by_name["Y"].copy()
    return np.stack([by_name[c] for c in "RGB"], axis=-1)
