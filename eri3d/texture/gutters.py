"""Islands and gutters of a UV layout.

An *island* is a connected piece of the UV layout (triangles sharing UV edges); the
*gutter* is the texels no triangle covers. Before any filter or mip-map runs on a
texture, :func:`fill_gutters` gives every gutter texel the value of the nearest covered
texel (exact Euclidean distance transform, ties broken by scipy's scan order), so a
bilinear lookup at an island's edge -- the renderer samples textures with ``GL_LINEAR`` --
reads only that island's colour, and a mip level ``L`` (2^L x 2^L box) stays clean where
islands are at least ``2^L`` texels apart.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..core.checks import check_memory
from ..errors import InputError
from ..geometry.graph import face_components
from .rasterize import UVMap

__all__ = ["island_of_faces", "island_map", "fill_gutters", "mip_level"]


def island_of_faces(faces: np.ndarray) -> np.ndarray:
    """(F,) int64 island index of each triangle: connected components of the triangles
    through shared (split, i.e. UV) vertices (:func:`eri3d.geometry.graph.face_components`)."""
    return face_components(faces)


def island_map(uvmap: UVMap) -> np.ndarray:
    """(N, N) int64 island index of every texel, -1 in the gutter."""
    isl = island_of_faces(uvmap.faces)
    return np.where(uvmap.coverage, isl[np.maximum(uvmap.face_id, 0)], -1)


def fill_gutters(texture, covered, *, regions=None) -> np.ndarray:
    """Every texel where ``covered`` is False takes the value of the nearest covered texel.

    Parameters
    ----------
    texture : (N, M) or (N, M, C) array of real numbers or bool, finite
    covered : (N, M) bool
        Texels with real values (e.g. ``UVMap.coverage``, or the texels a camera saw).
    regions : (N, M) int, optional
        Separate regions (e.g. the UDIM tiles of an atlas, :meth:`eri3d.texture.udim.TileLayout.regions`):
        a texel of region ``r >= 0`` takes the nearest covered texel *of region r*, so
        nothing crosses from one region into another; texels of region -1, and of a region
        with no covered texel, are left as they are.

    Returns
    -------
    array of ``texture``'s shape and dtype; covered texels unchanged.
    """
    tex = np.asarray(texture)
    if tex.ndim not in (2, 3) or tex.size == 0:
        raise InputError(f"texture: shape {tex.shape}; expected a non-empty (N, M) or (N, M, C) texture")
    if tex.dtype.kind not in "biuf":
        raise InputError(f"texture: dtype {tex.dtype}; expected real numbers (float, int) or bool")
    channels = tex.shape[2] if tex.ndim == 3 else 1
    check_memory(tex.shape[0] * tex.shape[1], 16 + tex.itemsize * channels, "texture", "filling the gutters")
    if tex.dtype.kind == "f" and not np.all(np.isfinite(tex)):
        raise InputError("texture: contains NaN or Inf; expected finite values")
    cov = np.asarray(covered, dtype=bool)
    if cov.shape != tex.shape[:2]:
        raise InputError(f"covered: shape {cov.shape}; expected the texture's (H, W) = {tex.shape[:2]}")
    if not cov.any():
        raise InputError("covered: no texel is covered; nothing to fill the gutters from")
    if regions is not None:
        return _fill_regions(tex, cov, np.asarray(regions))
    if cov.all():
        return tex.copy()
    idx = ndimage.distance_transform_edt(~cov, return_distances=False, return_indices=True)
    return tex[idx[0], idx[1]]


def _fill_regions(tex: np.ndarray, cov: np.ndarray, regions: np.ndarray) -> np.ndarray:
    if regions.shape != cov.shape or regions.dtype.kind not in "iu":
        raise InputError(f"regions: {regions.dtype} {regions.shape}; expected integer labels of shape {cov.shape}")
    out = tex.copy()
    labels = regions.astype(np.int64) + 1  # find_objects: label 0 is background
    for r, box in enumerate(ndimage.find_objects(labels)):
        if box is None:
            continue
        inside = labels[box] == r + 1
        src = cov[box] & inside
        if not src.any() or src.sum() == inside.sum():
            continue
        idx = ndimage.distance_transform_edt(~src, return_distances=False, return_indices=True)
        gutter = inside & ~src  # only these change: gather nothing else
        out[box][gutter] = tex[box][idx[0][gutter], idx[1][gutter]]
    return out


def mip_level(texture, level: int) -> np.ndarray:
    """The ``level``-th mip-map of a texture: means over 2^level x 2^level blocks (sides
    must be divisible), as GPU mip chains are built."""
    tex = np.asarray(texture, dtype=np.float64)
    k = 2 ** int(level)
    h, w = tex.shape[:2]
    if h % k or w % k:
        raise InputError(f"texture: {h}x{w} is not divisible by 2^{level}")
    return tex.reshape(h // k, k, w // k, k, *tex.shape[2:]).mean(axis=(1, 3))
