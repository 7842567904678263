"""Closest points on a triangle surface: libigl's AABB tree, built once, queried many times.

Every mesh step that asks "where on that surface is this point" (the non-rigid fit's
correspondences, the dense map of a user's mesh onto the face model, the landmark
checks, parts that follow the skin) goes through :class:`SurfaceQuery`. libigl's query
is exact (the true closest point over all triangles) and an order of magnitude faster
than trimesh's rtree path (scripts/bench_closest.py measures both).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.checks import check_triangles
from ..errors import InputError

__all__ = ["Closest", "SurfaceQuery", "barycentric"]


@dataclass(frozen=True, eq=False)
class Closest:
    """Closest points of M query points: ``face`` (M,) int64 triangle, ``point`` (M, 3)
    float64, ``bary`` (M, 3) float64 barycentrics in that triangle (non-negative, summing to
    1), ``distance`` (M,) float64 (the surface's units)."""

    face: np.ndarray
    point: np.ndarray
    bary: np.ndarray
    distance: np.ndarray


def barycentric(triangles, points) -> np.ndarray:
    """(M, 3) barycentrics of ``points`` (M, 3) in ``triangles`` (M, 3, 3), clipped to the
    triangle and renormalised (points are expected on or near their triangle; a
    degenerate triangle gives its first corner)."""
    t = np.asarray(triangles, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    e0, e1, d = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0], p - t[:, 0]
    d00, d01, d11 = (e0 * e0).sum(1), (e0 * e1).sum(1), (e1 * e1).sum(1)
    d20, d21 = (d * e0).sum(1), (d * e1).sum(1)
    den = d00 * d11 - d01 * d01
    ok = den > 1e-300
    safe = np.where(ok, den, 1.0)
    b1 = np.where(ok, (d11 * d20 - d01 * d21) / safe, 0.0)
    b2 = np.where(ok, (d00 * d21 - d01 * d20) / safe, 0.0)
    bary = np.clip(np.stack([1.0 - b1 - b2, b1, b2], axis=1), 0.0, None)
    s = bary.sum(axis=1, keepdims=True)
    return np.where(s > 0, bary / np.where(s > 0, s, 1.0), [1.0, 0.0, 0.0])


class SurfaceQuery:
    """An AABB tree over a triangle surface for exact closest-point queries.

    Parameters
    ----------
    vertices : (V, 3) float, faces : (F, 3) int
        The surface (any units). Zero-area triangles are allowed (their closest point
        is still exact; their barycentrics are the first corner's).
    """

    def __init__(self, vertices, faces):
        import igl

        v, f = check_triangles(vertices, faces, "surface")
        if len(f) == 0:
            raise InputError("surface: no triangles to query")
        self.vertices, self.faces = v, f
        self._tree = igl.AABB()
        self._tree.init(v, f)

    def closest(self, points) -> Closest:
        """The closest surface point of every row of ``points`` (M, 3)."""
        p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        if len(p) == 0:
            return Closest(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
        d2, face, point = self._tree.squared_distance(self.vertices, self.faces, p)
        face = np.asarray(face, dtype=np.int64).reshape(-1)
        point = np.asarray(point, dtype=np.float64).reshape(-1, 3)
        bary = barycentric(self.vertices[self.faces[face]], point)
        return Closest(face, point, bary, np.sqrt(np.maximum(np.asarray(d2, dtype=np.float64).reshape(-1), 0.0)))
