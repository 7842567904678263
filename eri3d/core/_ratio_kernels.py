"""Compiled Step 5 of :mod:`eri3d.core.ratio` (numba, parallel over rows, cached on disk):
``B' = R * B`` in one pass over memory that also checks every input value, so applying an
ERI costs about what a bare multiply does (``scripts/bench_texture.py`` measures it).

The check is branch-free: a float32 is negative, infinite or NaN exactly when its bit
pattern, read as an unsigned integer, is at least ``0x7F800000`` (sign bit, or an
all-ones exponent), so the kernel keeps the running maximum of the bit patterns (``-0.0``
is flagged too; the caller's full check then decides).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

BAD_BITS = np.uint32(0x7F800000)
_Y0, _Y1, _Y2 = np.float32(0.299), np.float32(0.587), np.float32(0.114)  # YUV_FROM_RGB[0]


@njit(parallel=True, cache=True, nogil=True)
def apply(img, r, img_bits, r_bits, mode):  # pragma: no cover - compiled
    """``img`` (H, W, C) float32, ``r`` (H, W, Cr) float32 with Cr in {1, C}, and the same
    arrays viewed as uint32. mode 0: multiply (every channel by ``r[..., 0]`` when Cr = 1,
    else channel by channel); mode 1: YUV with U, V kept (C = 3, Cr = 1): ``B + (R - 1) Y``
    clipped at 0. Returns ``(out, worst image bits, worst ratio bits)``."""
    h, w, nc = img.shape
    ncr = r.shape[2]
    out = np.empty_like(img)
    worst_img = np.zeros(h, np.uint32)
    worst_r = np.zeros(h, np.uint32)
    for y in prange(h):
        mi = np.uint32(0)
        mr = np.uint32(0)
        for x in range(w):
            for c in range(ncr):
                mr = max(mr, r_bits[y, x, c])
            for c in range(nc):
                mi = max(mi, img_bits[y, x, c])
            if mode == 1:
                add = (r[y, x, 0] - np.float32(1.0)) * (_Y0 * img[y, x, 0] + _Y1 * img[y, x, 1] + _Y2 * img[y, x, 2])
                for c in range(nc):
                    out[y, x, c] = max(img[y, x, c] + add, np.float32(0.0))
            elif ncr == 1:
                rv = r[y, x, 0]
                for c in range(nc):
                    out[y, x, c] = img[y, x, c] * rv
            else:
                for c in range(nc):
                    out[y, x, c] = img[y, x, c] * r[y, x, c]
        worst_img[y] = mi
        worst_r[y] = mr
    return out, worst_img.max(), worst_r.max()


FLAT_CHUNKS = 64  # blocks of the flat kernel: enough to balance the threads, few enough to reduce


@njit(parallel=True, cache=True, nogil=True)
def apply_flat(img, r, img_bits, r_bits):  # pragma: no cover - compiled
    """Element by element ``img * r`` of two 1-D float32 arrays of one length (mode rgb on
    (H, W, 3), or a grey image with its ratio), with the same checks as :func:`apply`.
    A straight loop over memory the compiler vectorises; :func:`apply`'s per-pixel channel
    loops do not, which costs the rgb mode ~1.8x a bare multiply instead of ~1.2x."""
    n = img.size
    out = np.empty_like(img)
    step = (n + FLAT_CHUNKS - 1) // FLAT_CHUNKS
    worst_img = np.zeros(FLAT_CHUNKS, np.uint32)
    worst_r = np.zeros(FLAT_CHUNKS, np.uint32)
    for k in prange(FLAT_CHUNKS):
        lo = k * step
        hi = min(n, lo + step)
        mi = np.uint32(0)
        mr = np.uint32(0)
        for i in range(lo, hi):
            out[i] = img[i] * r[i]
            mi = max(mi, img_bits[i])
            mr = max(mr, r_bits[i])
        worst_img[k] = mi
        worst_r[k] = mr
    return out, worst_img.max(), worst_r.max()
