"""Colour conversions: the exact sRGB transfer curve (IEC 61966-2-1).

Linear light is the working space of every computation in eri3d; sRGB only at files.
"""

from __future__ import annotations

import numpy as np


def srgb_to_linear(srgb) -> np.ndarray:
    """sRGB-encoded values in [0, 1] -> linear light, float32, same shape."""
    s = np.asarray(srgb, dtype=np.float32)
    return np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(linear) -> np.ndarray:
    """Linear light in [0, 1] -> sRGB-encoded values, float32, same shape (no clipping)."""
    x = np.asarray(linear, dtype=np.float32)
    xp = np.maximum(x, 0.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * xp ** (1.0 / 2.4) - 0.055).astype(np.float32)
