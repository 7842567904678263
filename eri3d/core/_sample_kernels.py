"""Compiled bilinear texture lookups (numba, parallel, cached on disk): the arithmetic of
:func:`eri3d.meshes._sampling.sample_bilinear` with ``wrap="clamp"`` (float64, texel
``(row, col)`` centred at ``u = (col + 0.5) / W``, ``v = 1 - (row + 0.5) / H``, indices
clamped to the edge texels, as the renderer's texture unit samples), point by point,
without its (M, 4, C) temporaries."""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True, nogil=True)
def sample_clamped(texture, uv, out):  # pragma: no cover - compiled
    """``out`` (M, C) float64: ``texture`` (H, W, C) float32 sampled at ``uv`` (M, 2) float64."""
    h, w, nc = texture.shape
    for i in prange(uv.shape[0]):
        x = uv[i, 0] * w - 0.5
        y = (1.0 - uv[i, 1]) * h - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        fx, fy = x - x0, y - y0
        xa, ya = int(x0), int(y0)
        xb, yb = min(max(xa + 1, 0), w - 1), min(max(ya + 1, 0), h - 1)
        xa, ya = min(max(xa, 0), w - 1), min(max(ya, 0), h - 1)
        for c in range(nc):
            top = np.float64(texture[ya, xa, c]) * (1 - fx) + np.float64(texture[ya, xb, c]) * fx
            bottom = np.float64(texture[yb, xa, c]) * (1 - fx) + np.float64(texture[yb, xb, c]) * fx
            out[i, c] = top * (1 - fy) + bottom * fy
