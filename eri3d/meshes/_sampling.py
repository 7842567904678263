"""Bilinear texture lookups at UV coordinates (the package's texel convention)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def sample_bilinear(texture, uv, *, wrap: str = "clamp") -> np.ndarray:
    """Bilinear samples of ``texture`` (H, W) or (H, W, C) at ``uv`` (..., 2).

    Texel ``(row, col)`` has its centre at ``u = (col + 0.5) / W``, ``v = 1 - (row + 0.5) / H``,
    so a lookup at a texel centre returns that texel exactly. ``wrap``: ``"clamp"`` (clamp
    to the edge texels, as the renderer samples) or ``"repeat"`` (the glTF / OBJ default
    for coordinates outside [0, 1]). Returns float64 of shape ``uv.shape[:-1] (+ (C,))``.
    """
    tex = np.asarray(texture)
    uv = np.asarray(uv, dtype=np.float64)
    if wrap not in ("clamp", "repeat"):
        raise InputError(f"wrap: {wrap!r}; expected 'clamp' or 'repeat'")
    h, w = tex.shape[:2]
    x = uv[..., 0] * w - 0.5
    y = (1.0 - uv[..., 1]) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)

    def index(i, n):
        return np.mod(i, n) if wrap == "repeat" else np.clip(i, 0, n - 1)

    xa, xb, ya, yb = index(x0, w), index(x0 + 1, w), index(y0, h), index(y0 + 1, h)
    if tex.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    t = tex.astype(np.float64, copy=False)
    top = t[ya, xa] * (1 - fx) + t[ya, xb] * fx
    bottom = t[yb, xa] * (1 - fx) + t[yb, xb] * fx
    return top * (1 - fy) + bottom * fy
