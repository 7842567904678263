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


@njit(cache=True, nogil=True, inline="always")
def _lerp(v00, v01, v10, v11, fx, fy):  # pragma: no cover - compiled
    up = v00 + fx * (v01 - v00)
    down = v10 + fx * (v11 - v10)
    return up + fy * (down - up)


@njit(parallel=True, cache=True, nogil=True)
def sample(img, labels, table, cval, order, out):  # pragma: no cover - compiled
    """Warp ``img`` (Hi, Wi, C) float32 into ``out`` (H, W, C) float32, ``labels``' shape.

    ``table`` (T, 6) float64: per triangle the affine map ``sx = t0 x + t2 y + t4``,
    ``sy = t1 x + t3 y + t5`` from output to input pixel coordinates. Source positions in
    float64, the bilinear blend in float32. Samples whose four neighbours are all inside
    the input (nearly all) take a branch-free path; the others read ``cval`` outside.
    """
    h, w = labels.shape
    hi, wi, nc = img.shape
    cv = np.float32(cval)
    for y in prange(h):
        for x in range(w):
            t = labels[y, x]
            if t < 0:
                for c in range(nc):
                    out[y, x, c] = cv
                continue
            sx = table[t, 0] * x + table[t, 2] * y + table[t, 4]
            sy = table[t, 1] * x + table[t, 3] * y + table[t, 5]
            if order == 0:
                ix, iy = int(np.floor(sx + 0.5)), int(np.floor(sy + 0.5))
                inside = 0 <= ix < wi and 0 <= iy < hi
                for c in range(nc):
                    out[y, x, c] = img[iy, ix, c] if inside else cv
                continue
            sx = min(max(sx, -1.0), float(wi))
            sy = min(max(sy, -1.0), float(hi))
            x0, y0 = min(np.floor(sx), wi - 1.0), min(np.floor(sy), hi - 1.0)
            fx, fy = np.float32(sx - x0), np.float32(sy - y0)
            ix, iy = int(x0), int(y0)
            if ix >= 0 and iy >= 0 and ix + 1 < wi and iy + 1 < hi:
                for c in range(nc):
                    out[y, x, c] = _lerp(
                        img[iy, ix, c], img[iy, ix + 1, c], img[iy + 1, ix, c], img[iy + 1, ix + 1, c], fx, fy
                    )
                continue
            left, right = ix >= 0, ix + 1 < wi
            top, bottom = iy >= 0, iy + 1 < hi
            for c in range(nc):
                v00 = img[iy, ix, c] if top and left else cv
                v01 = img[iy, ix + 1, c] if top and right else cv
                v10 = img[iy + 1, ix, c] if bottom and left else cv
                v11 = img[iy + 1, ix + 1, c] if bottom and right else cv
                out[y, x, c] = _lerp(v00, v01, v10, v11, fx, fy)
