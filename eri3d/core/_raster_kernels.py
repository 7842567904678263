"""Compiled kernel of :mod:`eri3d.core.raster` (numba, parallel over rows, cached on disk)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

INSIDE_EPS = 100 * np.finfo(np.float64).eps  # scipy's find_simplex tolerance on barycentrics
STRICT_EPS = 1e-9  # coverage_count: a centre counts when every barycentric exceeds this


@njit(cache=True, nogil=True)
def buckets(lo_y, hi_y, ids, h):  # pragma: no cover - compiled
    """Row buckets of triangles ``ids`` (ascending) spanning rows ``lo_y[i]..hi_y[i]``: CSR
    ``start`` (h + 1,) int64 and ``tri`` (ascending index within each row), by counting sort."""
    start = np.zeros(h + 1, np.int64)
    for i in ids:
        for y in range(lo_y[i], hi_y[i] + 1):
            start[y + 1] += 1
    for y in range(h):
        start[y + 1] += start[y]
    fill = start[:-1].copy()
    tri = np.empty(start[h], np.int64)
    for i in ids:
        for y in range(lo_y[i], hi_y[i] + 1):
            tri[fill[y]] = i
            fill[y] += 1
    return start, tri


@njit(cache=True, nogil=True, inline="always")
def _span(a, b, lo, hi, e):  # pragma: no cover - compiled
    """The x of ``[lo, hi]`` where ``-e <= a x + b <= 1 + e``, widened by one pixel on each
    side (rounding of the division; the exact test of :func:`rasterize` decides)."""
    if a > 0:
        lo = max(lo, np.ceil((-e - b) / a) - 1.0)
        hi = min(hi, np.floor((1.0 + e - b) / a) + 1.0)
    elif a < 0:
        lo = max(lo, np.ceil((1.0 + e - b) / a) - 1.0)
        hi = min(hi, np.floor((-e - b) / a) + 1.0)
    elif not (-e <= b <= 1.0 + e):
        hi = lo - 1.0
    return lo, hi


@njit(parallel=True, cache=True, nogil=True)
def rasterize(start, tri, lo, hi, r, inv, labels):  # pragma: no cover - compiled
    """``labels`` (h, w) int32, -1 from the caller: the covering triangle of each pixel
    centre is written, the rest stays -1.

    Row ``y`` tests triangles ``tri[start[y]:start[y + 1]]`` (ascending index), the first
    that contains a pixel centre wins. ``lo``/``hi``: (T, 2) int64 clipped pixel bounding
    boxes (x, y); ``r`` (T, 2) a vertex, ``inv`` (T, 4) the inverse edge matrix. Each
    triangle's test runs over the span of its row where the three barycentrics (affine in
    x) can pass, plus a pixel either side, not over its whole bounding box.
    """
    h = labels.shape[0]
    e = INSIDE_EPS
    for y in prange(h):
        for k in range(start[y], start[y + 1]):
            t = tri[k]
            dy = y - r[t, 1]
            # c0 = a0 x + b0, c1 = a1 x + b1, c2 = 1 - c0 - c1
            a0, b0 = inv[t, 0], inv[t, 1] * dy - inv[t, 0] * r[t, 0]
            a1, b1 = inv[t, 2], inv[t, 3] * dy - inv[t, 2] * r[t, 0]
            xl, xh = _span(a0, b0, float(lo[t, 0]), float(hi[t, 0]), e)
            xl, xh = _span(a1, b1, xl, xh, e)
            xl, xh = _span(-a0 - a1, 1.0 - b0 - b1, xl, xh, e)
            if not xl <= xh:
                continue
            for x in range(int(xl), int(xh) + 1):
                if labels[y, x] >= 0:
                    continue
                dx = x - r[t, 0]
                c0 = inv[t, 0] * dx + inv[t, 1] * dy
                c1 = inv[t, 2] * dx + inv[t, 3] * dy
                c2 = 1.0 - c0 - c1
                if -e <= c0 <= 1 + e and -e <= c1 <= 1 + e and -e <= c2 <= 1 + e:
                    labels[y, x] = t


@njit(cache=True, nogil=True, inline="always")
def barycentric(t, x, y, r, inv):  # pragma: no cover - compiled
    """Barycentrics ``(c0, c1, c2)`` of pixel centre ``(x, y)`` in triangle ``t``: the
    arithmetic of :func:`rasterize`'s test, so a pixel's coordinates are the ones it passed."""
    dx = x - r[t, 0]
    dy = y - r[t, 1]
    c0 = inv[t, 0] * dx + inv[t, 1] * dy
    c1 = inv[t, 2] * dx + inv[t, 3] * dy
    return c0, c1, 1.0 - c0 - c1


@njit(parallel=True, cache=True, nogil=True)
def barycentrics(labels, r, inv, bary):  # pragma: no cover - compiled
    """``bary`` (h, w, 3) float64: the barycentrics of every pixel centre in its triangle
    ``labels`` (0 where ``labels < 0``)."""
    h, w = labels.shape
    for y in prange(h):
        for x in range(w):
            t = labels[y, x]
            if t < 0:
                bary[y, x, 0] = 0.0
                bary[y, x, 1] = 0.0
                bary[y, x, 2] = 0.0
            else:
                bary[y, x, 0], bary[y, x, 1], bary[y, x, 2] = barycentric(t, x, y, r, inv)


@njit(parallel=True, cache=True, nogil=True)
def coverage_count(start, tri, lo, hi, r, inv, h, w):  # pragma: no cover - compiled
    """counts (h, w) int32: triangles of each row's bucket whose barycentrics at the pixel
    centre all exceed ``STRICT_EPS`` (same buckets and transforms as :func:`rasterize`)."""
    counts = np.zeros((h, w), np.int32)
    e = STRICT_EPS
    for y in prange(h):
        for k in range(start[y], start[y + 1]):
            t = tri[k]
            dy = y - r[t, 1]
            for x in range(lo[t, 0], hi[t, 0] + 1):
                dx = x - r[t, 0]
                c0 = inv[t, 0] * dx + inv[t, 1] * dy
                c1 = inv[t, 2] * dx + inv[t, 3] * dy
                if c0 > e and c1 > e and 1.0 - c0 - c1 > e:
                    counts[y, x] += 1
    return counts


@njit(parallel=True, cache=True, nogil=True)
def interpolate(labels, bary, faces, attr, normalize, out):  # pragma: no cover - compiled
    """``out`` (h, w, C) float64 zeros: per-vertex ``attr`` (V, C) interpolated with ``bary``
    in the triangle ``faces[labels]`` of each pixel is written (0 stays where ``labels <
    0``); optionally renormalised to unit length (0 stays 0)."""
    h, w = labels.shape
    nc = attr.shape[1]
    for y in prange(h):
        for x in range(w):
            t = labels[y, x]
            if t < 0:
                continue
            i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
            b0, b1, b2 = bary[y, x, 0], bary[y, x, 1], bary[y, x, 2]
            s = 0.0
            for c in range(nc):
                v = b0 * attr[i0, c] + b1 * attr[i1, c] + b2 * attr[i2, c]
                out[y, x, c] = v
                s += v * v
            if normalize and s > 0:
                s = np.sqrt(s)
                for c in range(nc):
                    out[y, x, c] /= s
