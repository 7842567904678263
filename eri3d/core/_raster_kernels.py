"""Compiled kernel of :mod:`eri3d.core.raster` (numba, parallel over rows, cached on disk)."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

INSIDE_EPS = 100 * np.finfo(np.float64).eps  # scipy's find_simplex tolerance on barycentrics
STRICT_EPS = 1e-9  # coverage_count: a centre counts when every barycentric exceeds this


@njit(parallel=True, cache=True, nogil=True)
def rasterize(start, tri, lo, hi, r, inv, h, w, want_bary):  # pragma: no cover - compiled
    """labels (h, w) int32 (-1 outside) and barycentrics (h, w, 3) float64 (or (1, 1, 3)).

    Row ``y`` tests triangles ``tri[start[y]:start[y + 1]]`` (ascending index), the first
    that contains a pixel centre wins. ``lo``/``hi``: (T, 2) int64 clipped pixel bounding
    boxes (x, y); ``r`` (T, 2) a vertex, ``inv`` (T, 4) the inverse edge matrix.
    """
    labels = np.full((h, w), -1, np.int32)
    bary = np.zeros((h, w, 3) if want_bary else (1, 1, 3), np.float64)
    e = INSIDE_EPS
    for y in prange(h):
        for k in range(start[y], start[y + 1]):
            t = tri[k]
            dy = y - r[t, 1]
            for x in range(lo[t, 0], hi[t, 0] + 1):
                if labels[y, x] >= 0:
                    continue
                dx = x - r[t, 0]
                c0 = inv[t, 0] * dx + inv[t, 1] * dy
                c1 = inv[t, 2] * dx + inv[t, 3] * dy
                c2 = 1.0 - c0 - c1
                if -e <= c0 <= 1 + e and -e <= c1 <= 1 + e and -e <= c2 <= 1 + e:
                    labels[y, x] = t
                    if want_bary:
                        bary[y, x, 0] = c0
                        bary[y, x, 1] = c1
                        bary[y, x, 2] = c2
    return labels, bary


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
def interpolate(labels, bary, faces, attr, normalize):  # pragma: no cover - compiled
    """(h, w, C) float64: per-vertex ``attr`` (V, C) interpolated with ``bary`` in the
    triangle ``faces[labels]`` of each pixel (0 where ``labels < 0``); optionally
    renormalised to unit length (0 stays 0)."""
    h, w = labels.shape
    nc = attr.shape[1]
    out = np.zeros((h, w, nc), np.float64)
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
    return out
