"""The package's one triangle rasteriser: which 2D triangle covers each pixel centre, and
its barycentric coordinates there.

Used by the Delaunay warp (:mod:`eri3d.core.warp`: output pixels -> triangles of the
destination points) and by the texture-space pipeline (:mod:`eri3d.texture`: texels ->
triangles of a mesh's UV layout); :func:`coverage_count` counts, with the same buckets,
how many triangles contain each centre strictly (overlapping UV charts, :mod:`eri3d.meshes`).

Rule
----
Pixel centres are at integer ``(x, y)``. A centre belongs to a triangle when its three
barycentric coordinates are all within ``[-INSIDE_EPS, 1 + INSIDE_EPS]`` (the test and
tolerance of scipy's ``Delaunay.find_simplex``, which scikit-image uses). A centre inside
several triangles -- on or within the tolerance of a shared edge or vertex -- goes to the
one with the **lowest index**. Degenerate triangles (scipy's condition-number test) cover
nothing. Barycentrics are computed in float64 and returned as float64: on a covered
centre they reproduce its position as ``sum_k b_k v_k`` to float64 rounding.

Cost: the triangles are bucketed by the rows they span (a counting sort), then one
compiled pass per row tests only that row's triangles, parallel over rows
(:mod:`eri3d.core._raster_kernels`); the barycentrics are a second pass, or computed where
they are used from the labels and the per-triangle transforms (:func:`rasterize_labels`).
"""

from __future__ import annotations

import numpy as np

from . import _raster_kernels as _kernels
from ._raster_kernels import INSIDE_EPS, STRICT_EPS
from .checks import check_memory, check_shape

__all__ = [
    "rasterize",
    "rasterize_labels",
    "barycentrics_of",
    "coverage_count",
    "interpolate",
    "barycentric_transforms",
    "INSIDE_EPS",
    "STRICT_EPS",
]

RASTER_BYTES_PER_PIXEL = 4 + 24
"""Output of :func:`rasterize` per pixel: int32 label and float64 barycentrics."""
_RCOND_LIMIT = 1000 * np.finfo(np.float64).eps  # scipy's cut-off for a degenerate simplex


def barycentric_transforms(corners: np.ndarray):
    """Per triangle of ``corners`` (T, 3, 2): the third vertex ``r`` (T, 2) and the inverse
    (T, 4) = (a, b, c, d) of the 2 x 2 matrix of edge vectors, so barycentrics are
    ``c0 = a dx + b dy``, ``c1 = c dx + d dy``, ``c2 = 1 - c0 - c1`` with ``(dx, dy) = q - r``
    (scipy's ``Delaunay.transform`` in closed form), and ``ok`` (T,) False for degenerate
    triangles (scipy's condition test)."""
    p = np.asarray(corners, dtype=np.float64)
    r = p[:, 2]
    a, b = p[:, 0, 0] - r[:, 0], p[:, 1, 0] - r[:, 0]
    c, d = p[:, 0, 1] - r[:, 1], p[:, 1, 1] - r[:, 1]
    det = a * d - b * c
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.stack([d, -b, -c, a], axis=1) / det[:, None]
        norm = np.maximum(np.abs(a) + np.abs(c), np.abs(b) + np.abs(d))
        inv_norm = np.maximum(np.abs(inv[:, 0]) + np.abs(inv[:, 2]), np.abs(inv[:, 1]) + np.abs(inv[:, 3]))
        fin = np.isfinite(inv)
        ok = (det != 0) & fin[:, 0] & fin[:, 1] & fin[:, 2] & fin[:, 3] & (1.0 / (norm * inv_norm) >= _RCOND_LIMIT)
    inv[~ok] = 0.0
    return np.ascontiguousarray(r), np.ascontiguousarray(inv), ok


def _buckets(corners, shape, bytes_per_pixel: int):
    """Row buckets of the triangles: CSR ``start`` (H + 1,), ``tri`` (ascending index per
    row), clipped pixel boxes ``lo``/``hi`` (T, 2) and the barycentric transforms; refuses
    a raster of ``bytes_per_pixel`` that would not fit in memory."""
    h, w = check_shape(shape, "shape")
    check_memory(h * w, bytes_per_pixel, "shape", "rasterising")
    pts = np.asarray(corners, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[1:] != (3, 2):
        raise ValueError(f"corners: shape {pts.shape}; expected (T, 3, 2)")
    r, inv, ok = barycentric_transforms(pts)
    finite = np.isfinite(pts.reshape(-1, 6)).all(axis=1)
    ok &= finite
    safe = np.where(finite[:, None, None], pts, 0.0)
    c0, c1, c2 = safe[:, 0], safe[:, 1], safe[:, 2]  # corner by corner: reductions over axis 1 are slow
    lo = np.maximum(np.ceil(np.minimum(np.minimum(c0, c1), c2) - 1e-6), 0).astype(np.int64)  # (T, 2) x, y
    hi = np.minimum(np.floor(np.maximum(np.maximum(c0, c1), c2) + 1e-6), [w - 1, h - 1]).astype(np.int64)
    ok &= (lo[:, 0] <= hi[:, 0]) & (lo[:, 1] <= hi[:, 1])
    ids = np.flatnonzero(ok)
    start, tri = _kernels.buckets(lo[:, 1], hi[:, 1], ids, h)  # counting sort: ascending index per row
    return h, w, start, tri, lo, hi, r, inv


def rasterize(corners, shape, *, barycentrics: bool = True):
    """Rasterise 2D triangles at pixel centres (see the module docstring for the rule).

    Parameters
    ----------
    corners : (T, 3, 2) array_like of float
        Triangle corners in ``(x, y)`` pixel coordinates, centres at integers.
    shape : tuple
        ``(H, W)`` (or ``(H, W, C)``) of the raster.
    barycentrics : bool
        Also return the barycentric coordinates.

    Returns
    -------
    labels : (H, W) int32
        Index of the covering triangle, -1 where no triangle covers the centre.
    bary : (H, W, 3) float64, only with ``barycentrics=True``
        Barycentric coordinates of each centre in its triangle (0 where uncovered).
    """
    labels, r, inv = rasterize_labels(corners, shape, bytes_per_pixel=RASTER_BYTES_PER_PIXEL if barycentrics else 4)
    return (labels, barycentrics_of(labels, r, inv)) if barycentrics else labels


def rasterize_labels(corners, shape, *, bytes_per_pixel: int = 4):
    """:func:`rasterize` without the (H, W, 3) barycentrics: ``labels`` (H, W) int32 and the
    triangles' barycentric transforms ``r`` (T, 2), ``inv`` (T, 4) float64
    (:func:`barycentric_transforms`), from which :func:`barycentrics_of` (or a kernel, with
    the same arithmetic) gives any pixel's barycentrics, identical to :func:`rasterize`'s.
    ``bytes_per_pixel``: what the caller will hold per pixel, for the memory check."""
    h, w, start, tri, lo, hi, r, inv = _buckets(corners, shape, bytes_per_pixel)
    labels = np.full((h, w), -1, np.int32)  # numpy's allocation: huge pages (eri3d.core._ratio_kernels)
    _kernels.rasterize(start, tri, lo, hi, r, inv, labels)
    return labels, r, inv


def barycentrics_of(labels, r, inv) -> np.ndarray:
    """(H, W, 3) float64 barycentrics of every pixel centre in its triangle ``labels``
    (0 where ``labels < 0``), from the transforms of :func:`rasterize_labels`."""
    lab = np.ascontiguousarray(labels, dtype=np.int32)
    bary = np.empty(lab.shape + (3,))
    _kernels.barycentrics(lab, np.ascontiguousarray(r, np.float64), np.ascontiguousarray(inv, np.float64), bary)
    return bary


def coverage_count(corners, shape) -> np.ndarray:
    """How many triangles of ``corners`` (T, 3, 2) contain each pixel centre *strictly*
    (every barycentric above :data:`STRICT_EPS`): (H, W) int32.

    Unlike :func:`rasterize`, a centre on (or within rounding of) a shared edge or vertex
    counts for none of the triangles that meet there, so two triangles that only touch
    never count twice; a count of 2 or more means the triangles overlap there (e.g. UV
    charts laid over each other). Degenerate triangles count nowhere.
    """
    h, w, start, tri, lo, hi, r, inv = _buckets(corners, shape, 4)
    return _kernels.coverage_count(start, tri, lo, hi, r, inv, h, w)


def interpolate(labels, bary, faces, attribute, *, normalize: bool = False) -> np.ndarray:
    """Per-vertex ``attribute`` (V, C) interpolated at every pixel of a raster: (H, W, C)
    float64, ``sum_k bary_k attribute[faces[labels, k]]``, 0 where ``labels < 0``; with
    ``normalize`` each vector is scaled to unit length (zero vectors stay zero)."""
    attr = np.ascontiguousarray(attribute, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    lab = np.ascontiguousarray(labels, dtype=np.int32)
    out = np.zeros(lab.shape + (attr.shape[1],))
    _kernels.interpolate(lab, np.ascontiguousarray(bary, np.float64), f, attr, bool(normalize), out)
    return out
