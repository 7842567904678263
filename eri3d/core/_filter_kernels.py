"""Compiled per-pixel arithmetic of :mod:`eri3d.core.filtering` and
:func:`eri3d.core.ratio.expression_ratio` (numba, parallel over rows, cached on disk).

The window sums stay with OpenCV's box filter; what numpy did between them in a dozen
full-size temporaries (luma, products, variances, masks, selections) is one pass here,
with the same formulas: luma in float32 as :func:`eri3d.core.color.luma`, the NCC
statistics and the ratios in float64. Outputs are allocated by the callers, with numpy
(huge pages; see :mod:`eri3d.core._ratio_kernels`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

_Y0, _Y1, _Y2 = np.float32(0.299), np.float32(0.587), np.float32(0.114)  # YUV_FROM_RGB[0]


@njit(cache=True, nogil=True, inline="always")
def _luma(img, y, x):  # pragma: no cover - compiled
    """Y of pixel (y, x) of an (H, W, 3) float32 image, or its value when (H, W, 1)."""
    if img.shape[2] == 1:
        return img[y, x, 0]
    return _Y0 * img[y, x, 0] + _Y1 * img[y, x, 1] + _Y2 * img[y, x, 2]


@njit(cache=True, nogil=True, inline="always")
def _reflect(p, n):  # pragma: no cover - compiled
    """Index ``p`` reflected into ``0..n-1`` with the edge repeated (OpenCV's BORDER_REFLECT,
    ``fedcba|abcdefgh|hgfedcb``, as often as needed)."""
    if n == 1:
        return 0
    while p < 0 or p >= n:
        p = -p - 1 if p < 0 else 2 * n - 1 - p
    return p


@njit(cache=True, nogil=True, inline="always")
def _add_row(col, a, b, y):  # pragma: no cover - compiled
    """Add row ``y``'s ``x, y, x x, y y, x y`` (lumas, float64) to the column sums ``col``."""
    for c in range(col.shape[1]):
        x = np.float64(_luma(a, y, c))
        v = np.float64(_luma(b, y, c))
        col[0, c] += x
        col[1, c] += v
        col[2, c] += x * x
        col[3, c] += v * v
        col[4, c] += x * v


@njit(cache=True, nogil=True, inline="always")
def _move_rows(col, a, b, y_in, y_out):  # pragma: no cover - compiled
    """Column sums ``col`` moved down: row ``y_in`` enters, row ``y_out`` leaves."""
    for c in range(col.shape[1]):
        x, v = np.float64(_luma(a, y_in, c)), np.float64(_luma(b, y_in, c))
        xo, vo = np.float64(_luma(a, y_out, c)), np.float64(_luma(b, y_out, c))
        col[0, c] += x - xo
        col[1, c] += v - vo
        col[2, c] += x * x - xo * xo
        col[3, c] += v * v - vo * vo
        col[4, c] += x * v - xo * vo


@njit(cache=True, nogil=True, inline="always")
def _ncc_value(sx, sy, sxx, syy, sxy, flat_variance):  # pragma: no cover - compiled
    """``c`` from the window means: 1 where both windows are flat, 0 where one is."""
    vx = max(sxx - sx * sx, 0.0)
    vy = max(syy - sy * sy, 0.0)
    flat_x, flat_y = vx < flat_variance, vy < flat_variance
    if not flat_x and not flat_y:
        return (sxy - sx * sy) / np.sqrt(vx * vy)
    return 1.0 if flat_x and flat_y else 0.0


@njit(parallel=True, cache=True, nogil=True)
def ncc(a, b, radius, flat_variance, weight, block, out):  # pragma: no cover - compiled
    """Normalised cross-correlation of the lumas of ``a`` and ``b`` ((H, W, C) float32, C in
    {1, 3}) over ``(2 radius + 1)^2`` windows reflected at the border, into ``out`` (H, W)
    float32: ``c`` clipped to [-1, 1], or with ``weight`` ``1 - clip(c, 0, 1)``.

    The window sums of ``x, y, x x, y y, x y`` (float64) are running sums, as a box
    filter's: per block of ``block`` rows, column sums moved down a row at a time, and
    along each row a sum moved a column at a time; nothing of image size is stored."""
    h, w = out.shape
    n = 2 * radius + 1
    scale = 1.0 / (n * n)
    xin = np.empty(w, np.int64)  # the columns entering and leaving the window at each x
    xout = np.empty(w, np.int64)
    for x in range(w):
        xin[x], xout[x] = _reflect(x + radius, w), _reflect(x - radius - 1, w)
    for blk in prange((h + block - 1) // block):
        y0 = blk * block
        col = np.zeros((5, w))
        for d in range(-radius, radius + 1):
            _add_row(col, a, b, _reflect(y0 + d, h))
        for y in range(y0, min(h, y0 + block)):
            if y > y0:
                _move_rows(col, a, b, _reflect(y + radius, h), _reflect(y - radius - 1, h))
            s0 = s1 = s2 = s3 = s4 = 0.0
            for d in range(-radius, radius + 1):
                k = _reflect(d, w)
                s0 += col[0, k]
                s1 += col[1, k]
                s2 += col[2, k]
                s3 += col[3, k]
                s4 += col[4, k]
            for x in range(w):
                if x > 0:
                    i, o = xin[x], xout[x]
                    s0 += col[0, i] - col[0, o]
                    s1 += col[1, i] - col[1, o]
                    s2 += col[2, i] - col[2, o]
                    s3 += col[3, i] - col[3, o]
                    s4 += col[4, i] - col[4, o]
                v = _ncc_value(s0 * scale, s1 * scale, s2 * scale, s3 * scale, s4 * scale, flat_variance)
                cc = np.float32(min(max(v, -1.0), 1.0))
                out[y, x] = np.float32(1.0) - min(max(cc, np.float32(0.0)), np.float32(1.0)) if weight else cc


@njit(parallel=True, cache=True, nogil=True)
def prepare_levels(ratio, weight, valid, scale, top, rv, vf, bins, counts):  # pragma: no cover - compiled
    """The inputs of :func:`eri3d.core.filtering.adaptive_filter`'s levels in one pass:
    ``vf`` (H, W) float32 the validity as 0/1, ``rv`` (H, W, C) the ratio times it, ``bins``
    (H, W) int32 the level ``min(int(weight * scale), top)`` of each pixel, and ``counts``
    (H, top + 1) int64 the pixels of each level per row (zeros from the caller)."""
    h, w, nc = ratio.shape
    for r in prange(h):
        for c in range(w):
            v = np.float32(1.0) if valid[r, c] else np.float32(0.0)
            vf[r, c] = v
            for k in range(nc):
                rv[r, c, k] = ratio[r, c, k] * v
            j = min(int(np.float64(weight[r, c]) * scale), top)
            bins[r, c] = j
            counts[r, j] += 1


@njit(parallel=True, cache=True, nogil=True)
def take_level(out, num, den, bins, level):  # pragma: no cover - compiled
    """Where ``bins == level``: ``out = num / den`` (1 where ``den <= 1e-9``). ``out``,
    ``num`` (H, W, C) float32, ``den`` (H, W) float32, ``bins`` (H, W) int32; in place."""
    h, w, nc = out.shape
    for r in prange(h):
        for c in range(w):
            if bins[r, c] != level:
                continue
            d = den[r, c]
            for k in range(nc):
                out[r, c, k] = num[r, c, k] / d if d > 1e-9 else np.float32(1.0)


@njit(parallel=True, cache=True, nogil=True)
def reset_invalid(out, valid):  # pragma: no cover - compiled
    """``out[~valid] = 1`` for ``out`` (H, W, C) float32, ``valid`` (H, W) bool; in place."""
    h, w, nc = out.shape
    for r in prange(h):
        for c in range(w):
            if not valid[r, c]:
                for k in range(nc):
                    out[r, c, k] = np.float32(1.0)


@njit(parallel=True, cache=True, nogil=True)
def ratio(a, b, kind, dark, max_ratio, out, valid):  # pragma: no cover - compiled
    """Eq. (4) per pixel of aligned ``a`` (A) and ``b`` (A'), (H, W, C) float32.

    ``kind`` 0: Y of each (C = 3; or the value, C = 1); 1: the channel sums (float32);
    2: per channel. Ratios in float64, clipped to ``[0, max_ratio]``, float32 out; a pixel
    is valid where its denominator (every channel's, for kind 2) is >= ``dark``; invalid
    pixels hold 1. Writes ``out`` (H, W, 1 or C) float32 and ``valid`` (H, W) bool."""
    h, w, nc = a.shape
    for r in prange(h):
        for c in range(w):
            if kind == 2:
                ok = True
                for k in range(nc):
                    ok = ok and np.float64(a[r, c, k]) >= dark
                valid[r, c] = ok
                for k in range(nc):
                    v = np.float64(b[r, c, k]) / np.float64(a[r, c, k]) if ok else 1.0
                    out[r, c, k] = np.float32(min(max(v, 0.0), max_ratio))
                continue
            if kind == 0:
                num, den = np.float64(_luma(b, r, c)), np.float64(_luma(a, r, c))
            else:
                sa, sb = np.float32(0.0), np.float32(0.0)
                for k in range(nc):
                    sa += a[r, c, k]
                    sb += b[r, c, k]
                num, den = np.float64(sb), np.float64(sa)
            ok = den >= dark
            valid[r, c] = ok
            out[r, c, 0] = np.float32(min(max(num / den, 0.0), max_ratio)) if ok else np.float32(1.0)
