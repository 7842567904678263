"""Compiled per-pixel loops of :mod:`eri3d.core.warp` (numba, parallel over rows, cached on disk).

The triangle of each output pixel comes from the package's one rasteriser
(:mod:`eri3d.core.raster`); this module holds the sampling kernel:

* :func:`sample` -- each output pixel's source position from its triangle's affine map,
  then a nearest or bilinear sample of the input; samples beyond the input's edge are
  ``cval`` and are interpolated like any other value (scipy's ``'grid-constant'``,
  scikit-image's ``mode='constant'``).

numba compiles it on first use (a few seconds) and caches the machine code next to
this file, so later processes start at once.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True, nogil=True)
def sample(img, labels, table, cval, order):  # pragma: no cover - compiled
    """Warp ``img`` (Hi, Wi, C) float32 to ``labels``' shape: (H, W, C) float32.

    ``table`` (T, 6) float64: per triangle the affine map ``sx = t0 x + t2 y + t4``,
    ``sy = t1 x + t3 y + t5`` from output to input pixel coordinates.
    """
    h, w = labels.shape
    hi, wi, nc = img.shape
    out = np.empty((h, w, nc), np.float32)
    for y in prange(h):
        for x in range(w):
            t = labels[y, x]
            if t < 0:
                for c in range(nc):
                    out[y, x, c] = cval
                continue
            sx = table[t, 0] * x + table[t, 2] * y + table[t, 4]
            sy = table[t, 1] * x + table[t, 3] * y + table[t, 5]
            if order == 0:
                ix, iy = int(np.floor(sx + 0.5)), int(np.floor(sy + 0.5))
                inside = 0 <= ix < wi and 0 <= iy < hi
                for c in range(nc):
                    out[y, x, c] = img[iy, ix, c] if inside else cval
                continue
            sx = min(max(sx, -1.0), float(wi))
            sy = min(max(sy, -1.0), float(hi))
            x0, y0 = min(np.floor(sx), wi - 1.0), min(np.floor(sy), hi - 1.0)
            fx, fy = np.float32(sx - x0), np.float32(sy - y0)
            ix, iy = int(x0), int(y0)
            left, right = ix >= 0, ix + 1 < wi
            top, bottom = iy >= 0, iy + 1 < hi
            for c in range(nc):
                v00 = img[iy, ix, c] if top and left else cval
                v01 = img[iy, ix + 1, c] if top and right else cval
                v10 = img[iy + 1, ix, c] if bottom and left else cval
                v11 = img[iy + 1, ix + 1, c] if bottom and right else cval
                up = v00 + fx * (v01 - v00)
                down = v10 + fx * (v11 - v10)
                out[y, x, c] = up + fy * (down - up)
    return out
