"""Compiled sRGB encoding for :func:`eri3d.core.color.linear_to_srgb` (numba, cached on
disk): one pass over the image instead of numpy's five temporaries (``maximum``, the
power, the multiply, ``where``, the cast). The same float32 operations in the same order:
``12.92 x`` below 0.0031308, else ``1.055 x^(1/2.4) - 0.055``."""

from __future__ import annotations

import numpy as np
from numba import njit

_KNEE = np.float32(0.0031308)
_SLOPE = np.float32(12.92)
_GAIN = np.float32(1.055)
_OFFSET = np.float32(0.055)
_POWER = np.float32(1.0 / 2.4)


@njit(cache=True, nogil=True)
def encode(x, out):  # pragma: no cover - compiled
    """``x`` (N,) float32 linear -> ``out`` (N,) float32 sRGB-encoded (no clipping)."""
    for i in range(x.shape[0]):
        v = x[i]
        if v <= _KNEE:
            out[i] = _SLOPE * v
        else:
            out[i] = _GAIN * v**_POWER - _OFFSET
