"""Compiled pass of :mod:`eri3d.core.checks` (numba, cached on disk): the largest float32
bit pattern of an array, read as unsigned integers, under a mask.

A float32 is negative, infinite or NaN exactly when its bits are at least ``0x7F800000``
(sign bit, or an all-ones exponent); with the sign bit masked off, exactly when it is
infinite or NaN. One vectorised pass over memory, no temporaries, instead of numpy's
``isfinite`` mask, its ``all`` and a ``min``. ``-0.0`` is flagged too; callers then decide
with the full numpy check.
"""

from __future__ import annotations

import numpy as np
from numba import njit

BAD_BITS = np.uint32(0x7F800000)
SIGN_OFF = np.uint32(0x7FFFFFFF)
ALL_BITS = np.uint32(0xFFFFFFFF)


@njit(cache=True, nogil=True)
def max_bits(bits, mask):  # pragma: no cover - compiled
    """``max(bits & mask)`` of a 1-D uint32 array (0 when empty)."""
    m = np.uint32(0)
    for i in range(bits.size):
        m = max(m, bits[i] & mask)
    return m
