"""Procedural skin albedo textures in the face model's UV layout (seeded, deterministic).

Reflectance really varies over the face, which is what the ERI must be independent of
(paper, Eq. (5)): a base skin tone, low-frequency blotches and regional redness (cheeks,
nose), darker skin around the eyes, pores, lips and brows, plus eyes (sclera, iris,
pupil), teeth, tongue and mouth cavity. Regions are defined on the canonical head
(:meth:`FaceModel.texel_map`), the lips and brows by the same feature curves as the
landmarks (:mod:`eri3d.faces.landmarks`), so painted features sit under their landmarks.

Output: float32 ``(size, size, 3)`` **linear** RGB in [0, 1], row 0 at v = 1; texels no
triangle covers take the colour of the nearest covered texel, so bilinear lookups at
chart borders do not bleed black.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree
from skimage.measure import points_in_poly

from ..core.color import srgb_to_linear
from ..errors import InputError
from .landmarks import BROW_CURVE, bezier, outer_lip_points

SKIN_TONES_SRGB = {
    "light": (0.93, 0.78, 0.69),
    "medium": (0.84, 0.64, 0.52),
    "olive": (0.74, 0.57, 0.42),
    "brown": (0.56, 0.39, 0.28),
    "dark": (0.35, 0.23, 0.17),
}
"""Base skin colours (sRGB-encoded, converted to linear on use)."""

_FIXED_LINEAR = {"mouth_cavity": (0.16, 0.035, 0.035), "teeth": (0.70, 0.67, 0.58), "tongue": (0.42, 0.11, 0.10)}
_SCLERA, _PUPIL = np.array([0.68, 0.64, 0.60]), np.array([0.01, 0.01, 0.01])
_IRIS_SRGB = [(0.36, 0.22, 0.12), (0.22, 0.14, 0.09), (0.33, 0.42, 0.52), (0.38, 0.40, 0.24)]


def _noise(rng, shape, sigma):
    """Unit-variance Gaussian-filtered white noise."""
    n = ndimage.gaussian_filter(rng.standard_normal(shape), sigma, mode="wrap")
    return n / max(n.std(), 1e-12)


def _blob(p, centre, radii):
    d = np.linalg.norm((p - np.asarray(centre)) / np.asarray(radii), axis=-1)
    return np.clip(1.0 - d * d, 0.0, 1.0) ** 2


def _feathered(mask, sigma):
    return ndimage.gaussian_filter(mask.astype(np.float64), sigma)


def skin_albedo(tone: str = "medium", *, seed: int = 0, size: int = 1024, model=None) -> np.ndarray:
    """A skin albedo texture for the face model's UV layout.

    Parameters
    ----------
    tone : str            one of :data:`SKIN_TONES_SRGB`.
    seed : int            seeds blotches, pores and iris colour; same seed, same bytes.
    size : int            texture width = height in texels (8..8192).
    model : FaceModel, optional   default :func:`eri3d.faces.model.load_face_model()`.

    Returns
    -------
    (size, size, 3) float32 linear RGB in [0, 1], row 0 at v = 1.
    """
    from .model import load_face_model

    if tone not in SKIN_TONES_SRGB:
        raise InputError(f"unknown skin tone {tone!r}; valid: {', '.join(SKIN_TONES_SRGB)}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    model = model or load_face_model()
    p, part = model.texel_map(size)
    names = model.part_names
    rng = np.random.default_rng(seed)
    s = size / 1024.0
    base = srgb_to_linear(np.array(SKIN_TONES_SRGB[tone]))
    blotch = _noise(rng, part.shape, 24 * s)
    pores = _noise(rng, part.shape, 0.7 * s)
    freckle = _noise(rng, part.shape, 2.0 * s)
    red = (
        0.8
        * (_blob(p, (0.042, -0.012, 0.07), (0.03, 0.025, 0.05)) + _blob(p, (-0.042, -0.012, 0.07), (0.03, 0.025, 0.05)))
        + _blob(p, (0.0, -0.01, 0.105), (0.014, 0.016, 0.02))
        + 0.3 * blotch.clip(0, None)
    )
    dark = _blob(p, (0.029, 0.022, 0.075), (0.022, 0.014, 0.03)) + _blob(
        p, (-0.029, 0.022, 0.075), (0.022, 0.014, 0.03)
    )
    rgb = base * np.exp(0.05 * blotch)[..., None]
    rgb = rgb * (1 - 0.10 * red[..., None] * np.array([0.0, 1.0, 0.8]))
    rgb = rgb * (1 - 0.18 * dark[..., None])
    rgb = rgb * (1 + 0.05 * pores - 0.04 * np.clip(freckle - 2.0, 0, None))[..., None]
    rgb = _paint_lips(model, p, rgb, base, s)
    rgb = _paint_brows(p, rgb, rng, s)
    rgb = _paint_eyes(model, p, part, rgb, rng)
    for name, colour in _FIXED_LINEAR.items():
        rgb[part == names.index(name)] = colour
    # seam dilation: uncovered texels copy the nearest covered texel
    idx = ndimage.distance_transform_edt(part < 0, return_distances=False, return_indices=True)
    rgb = rgb[idx[0], idx[1]]
    return np.clip(rgb, 0.0, 1.0).astype(np.float32)


def _front(p, z_min):
    return p[..., 2] > z_min


def _paint_lips(model, p, rgb, base, s):
    lm = model.canonical_positions(0)[model.level(0).topology.weld][model.landmark_indices]
    corners, mid_y = lm[[60, 64], :2], float(lm[[60, 64], 1].mean())
    poly = outer_lip_points(corners, mid_y)
    inside = points_in_poly(p[..., :2].reshape(-1, 2), poly).reshape(p.shape[:2]) & _front(p, 0.065)
    w = _feathered(inside, 1.5 * s)[..., None]
    lip = base * np.array([0.78, 0.48, 0.50])
    return rgb * (1 - w) + lip * w


def _paint_brows(p, rgb, rng, s):
    hair = _noise(rng, p.shape[:2], 0.8 * s)
    out = rgb
    for side in (-1, 1):
        curve = bezier(BROW_CURVE * [side, 1], np.linspace(0, 1, 64))
        xy = p[..., :2].reshape(-1, 2)
        lo, hi = curve.min(axis=0) - 0.006, curve.max(axis=0) + 0.006
        near = np.flatnonzero(_front(p, 0.06).ravel() & np.all((xy > lo) & (xy < hi), axis=1))
        dist, k = cKDTree(curve).query(xy[near])
        half_width = 0.0042 - 0.0022 * np.linspace(0, 1, 64)[k]  # thick inside, thin outside
        density = np.zeros(len(xy))
        density[near] = np.clip((half_width - dist) / 0.0012, 0, 1)
        w = (density.reshape(p.shape[:2]) * np.clip(0.75 + 0.35 * hair, 0, 1))[..., None]
        out = out * (1 - 0.85 * w) + np.array([0.035, 0.022, 0.015]) * 0.85 * w
    return out


def _paint_eyes(model, p, part, rgb, rng):
    iris = srgb_to_linear(np.array(_IRIS_SRGB[rng.integers(len(_IRIS_SRGB))]))
    canon = model.canonical_positions(0)
    welded_part = model.welded_part(0)
    for name in ("eye_left", "eye_right"):
        k = model.part_names.index(name)
        sel = part == k
        c = canon[welded_part == k].mean(axis=0)
        r = np.linalg.norm(p[..., :2] - c[:2], axis=-1)
        front = p[..., 2] > c[2]
        colour = np.where(((r < 0.0058) & front)[..., None], iris, _SCLERA)
        colour = np.where(((r < 0.0024) & front)[..., None], _PUPIL, colour)
        rgb[sel] = colour[sel]
    return rgb
