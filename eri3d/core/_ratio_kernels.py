"""Compiled Step 5 of :mod:`eri3d.core.ratio` (numba, cached on disk): ``B' = R * B`` in
one pass over memory that also checks every input value, so applying an ERI costs about
what a bare multiply does (``scripts/bench/bench_texture.py`` measures it).

The check is branch-free: a float32 is negative, infinite or NaN exactly when its bit
pattern, read as an unsigned integer, is at least ``0x7F800000`` (sign bit, or an
all-ones exponent), so the kernel keeps the running maximum of the bit patterns (``-0.0``
is flagged too; the caller's full check then decides).

The caller allocates the output with numpy: numpy asks the kernel for transparent huge
pages on large arrays (``madvise``), an allocation inside a kernel does not, and faulting
in 4 KiB pages made the kernel cost twice a bare multiply.

One thread, like numpy's multiply: the work is memory-bound, and on 2 shared cores the
second thread's wake-up and share of the bus cost more than it brings (4096^2 RGB under a
load of 7-8: one thread 0.68-0.97x a bare multiply, two threads 0.89-1.21x).
"""

from __future__ import annotations

import numpy as np
from numba import njit

BAD_BITS = np.uint32(0x7F800000)
_Y0, _Y1, _Y2 = np.float32(0.299), np.float32(0.587), np.float32(0.114)  # YUV_FROM_RGB[0]


@njit(cache=True, nogil=True)
def apply(img, r, img_bits, r_bits, yuv, out):  # pragma: no cover - compiled
    """``img`` (3 N,) float32, RGB pixels interleaved, ``r`` (N,) float32 (one ratio per
    pixel), the same arrays viewed as uint32, and ``out`` (3 N,) float32. ``yuv`` False:
    every channel times its pixel's ratio; True: YUV with U, V kept, ``B + (R - 1) Y``
    clipped at 0. Returns ``(out, worst image bits, worst ratio bits)``."""
    mr = np.uint32(0)
    if yuv:
        for x in range(r.size):
            a0, a1, a2 = img[3 * x], img[3 * x + 1], img[3 * x + 2]
            add = (r[x] - np.float32(1.0)) * (_Y0 * a0 + _Y1 * a1 + _Y2 * a2)
            out[3 * x] = max(a0 + add, np.float32(0.0))
            out[3 * x + 1] = max(a1 + add, np.float32(0.0))
            out[3 * x + 2] = max(a2 + add, np.float32(0.0))
            mr = max(mr, r_bits[x])
    else:
        for x in range(r.size):
            rv = r[x]
            out[3 * x] = img[3 * x] * rv
            out[3 * x + 1] = img[3 * x + 1] * rv
            out[3 * x + 2] = img[3 * x + 2] * rv
            mr = max(mr, r_bits[x])
    mi = np.uint32(0)
    for i in range(img.size):
        mi = max(mi, img_bits[i])
    return out, mi, mr


@njit(cache=True, nogil=True)
def apply_flat(img, r, img_bits, r_bits, out):  # pragma: no cover - compiled
    """Element by element ``out = img * r`` of 1-D float32 arrays of one length (mode rgb
    on (H, W, 3), or a grey image with its ratio), with the same checks as :func:`apply`:
    a loop over whole arrays, which the compiler vectorises."""
    mi = np.uint32(0)
    mr = np.uint32(0)
    for i in range(img.size):
        out[i] = img[i] * r[i]
        mi = max(mi, img_bits[i])
        mr = max(mr, r_bits[i])
    return out, mi, mr
