"""The paper's Section 4 filter in UV space, island by island.

In image space the NCC weight map and the adaptive Gaussian run over the whole picture;
in a texture, neighbouring texels of different islands are unrelated surface points, and
gutter or unseen texels carry no data. So :func:`filter_texture_ratio` runs
:func:`eri3d.core.filtering.filter_ratio` once per island, on the island's bounding box,
with every texel outside the island (and every invalid texel) replaced by its nearest
valid texel of the same island for the NCC, and excluded from the normalised Gaussian by
the validity mask. Nothing leaks between islands or into unseen texels; invalid texels
stay 1.0.
"""

from __future__ import annotations

import numpy as np

from ..core.filtering import FilterSettings, filter_ratio
from ..errors import InputError
from .bake import TextureRatio
from .gutters import fill_gutters

__all__ = ["filter_texture_ratio"]


def filter_texture_ratio(
    eri: TextureRatio, shading_a, shading_a_prime, islands, *, settings: FilterSettings = FilterSettings()
) -> tuple[TextureRatio, np.ndarray]:
    """Section 4 on a texture-space ERI.

    Parameters
    ----------
    eri : TextureRatio
    shading_a, shading_a_prime : (N, N) or (N, N, 3) float, linear
        The two textures the ratio was taken of (A and A' in UV space); their NCC gives
        the weight ``1 - c``.
    islands : (N, N) int
        Island index per texel, -1 in the gutter (:func:`eri3d.texture.gutters.island_map`).
    settings : FilterSettings
        Window and sigmas in texels.

    Returns
    -------
    (filtered TextureRatio, weight (N, N) float32 in [0, 1], 0 outside valid texels)
    """
    isl = np.asarray(islands)
    if isl.shape != eri.valid.shape:
        raise InputError(f"islands: shape {isl.shape}; expected {eri.valid.shape}")
    a, ap = np.asarray(shading_a, np.float32), np.asarray(shading_a_prime, np.float32)
    ratio = eri.ratio.copy()
    weight = np.zeros(eri.valid.shape, np.float32)
    pad = settings.window + int(3 * settings.sigma_smooth) + 1
    for k in np.unique(isl[eri.valid]):
        inside = (isl == k) & eri.valid
        rows, cols = np.nonzero(inside)
        r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, isl.shape[0])
        c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, isl.shape[1])
        box = (slice(r0, r1), slice(c0, c1))
        m = inside[box]
        ca, cap = fill_gutters(a[box], m), fill_gutters(ap[box], m)
        filtered, w = filter_ratio(fill_gutters(ratio[box], m), ca, cap, valid=m, settings=settings)
        ratio[box][m] = filtered[m]
        weight[box][m] = w[m]
    ratio[~eri.valid] = 1.0
    return TextureRatio(ratio.astype(np.float32), eri.valid, eri.mode), weight
