"""Renders (or photographs) back into UV space: what a user with multi-view captures has.

For every texel, its 3D point on the mesh is projected into each view (backward lookup,
so no holes). The view sees the texel when

* the point projects inside the view's silhouette-free mask (all four bilinear taps
  inside it),
* the depth drawn at that pixel agrees with the point's depth within ``depth_tolerance``
  (relative: times the pixel's footprint, i.e. the world size of one pixel there, plus a
  fixed ``DEPTH_SLACK``) -- the depth test against occluders,
* the surface faces the camera: ``cos = n . (eye - p) / |eye - p| >= min_cos``.

The view's colour is sampled bilinearly at the projected position. Views are fused with
weights ``cos^2 / d^2`` (obliqueness and distance: the texel's footprint in the view); a
texel no view saw is left out of ``seen`` (and holds 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry.camera import Camera
from ..geometry.mesh import TexturedMesh
from ..render.masks import pixel_footprint
from .rasterize import UVMap

__all__ = ["View", "Projection", "project_to_uv", "DEPTH_SLACK"]

DEPTH_SLACK = 1e-4
"""Metres added to the relative depth tolerance (float32 depth rounding)."""


@dataclass(frozen=True, eq=False)
class View:
    """One image of the mesh: ``camera``, ``image`` (H, W, 3) float32 linear, ``depth``
    (H, W) float32 metres along the viewing axis (``inf`` on the background), ``mask``
    (H, W) bool pixels to trust (e.g. :attr:`eri3d.render.RenderResult.mask`)."""

    camera: Camera
    image: np.ndarray
    depth: np.ndarray
    mask: np.ndarray

    @classmethod
    def from_render(cls, camera: Camera, result) -> View:
        """A view from a :class:`~eri3d.render.RenderResult` rendered with the depth pass."""
        if result.depth is None:
            raise InputError("result: rendered without the depth pass; render with passes=('depth',)")
        return cls(camera, result.linear, result.depth, result.mask)


@dataclass(frozen=True, eq=False)
class Projection:
    """Views fused in UV space: ``texture`` (N, N, 3) float32 (0 where unseen), ``weight``
    (N, N) float32 total fusion weight, ``seen`` (N, N) bool, ``views`` (N, N) int8 how many
    views saw each texel."""

    texture: np.ndarray
    weight: np.ndarray
    seen: np.ndarray
    views: np.ndarray


def _sample(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples (M,) or (M, C) of ``image`` at float pixel positions inside
    ``[0, W - 1] x [0, H - 1]`` (centres at integers)."""
    h, w = image.shape[:2]
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 2)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2)
    fx, fy = (x - x0), (y - y0)
    if image.ndim == 3:
        fx, fy = fx[:, None], fy[:, None]
    top = image[y0, x0] * (1 - fx) + image[y0, x0 + 1] * fx
    bottom = image[y0 + 1, x0] * (1 - fx) + image[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def project_to_uv(
    uvmap: UVMap, mesh: TexturedMesh, views: Sequence[View], *, depth_tolerance: float = 1.5, min_cos: float = 0.15
) -> Projection:
    """Fuse ``views`` of ``mesh`` into its UV layout (see the module docstring).

    Parameters
    ----------
    uvmap : UVMap of ``mesh``'s topology.
    mesh : TexturedMesh
        The geometry the views show (world coordinates, metres).
    views : sequence of View
    depth_tolerance : float
        Depth agreement needed, in pixel footprints.
    min_cos : float
        Smallest cosine between normal and view direction that counts as seen.
    """
    if not views:
        raise InputError("views: expected at least one View")
    cov = uvmap.coverage
    p = uvmap.positions(mesh)[cov]
    n = uvmap.normals(mesh)[cov]
    acc = np.zeros((len(p), 3))
    wsum = np.zeros(len(p))
    count = np.zeros(len(p), np.int8)
    for i, view in enumerate(views):
        cam = view.camera
        img = np.ascontiguousarray(view.image, dtype=np.float32)
        if img.shape[:2] != (cam.height, cam.width) or view.depth.shape != img.shape[:2]:
            raise InputError(
                f"views[{i}]: image {img.shape} / depth {view.depth.shape} differ from the camera's "
                f"{cam.height}x{cam.width}"
            )
        xy, z = cam.project(p)
        eye = cam.pose[:3, 3]
        to_eye = eye - p
        dist = np.linalg.norm(to_eye, axis=1)
        cos = np.einsum("ij,ij->i", n, to_eye) / dist
        x, y = xy[:, 0], xy[:, 1]
        inside = (x >= 0) & (y >= 0) & (x <= cam.width - 1) & (y <= cam.height - 1) & (z > 0) & (cos >= min_cos)
        idx = np.flatnonzero(inside)
        if not len(idx):
            continue
        xs, ys = x[idx], y[idx]
        trusted = _sample(view.mask.astype(np.float32), xs, ys) >= 0.999
        depth = np.where(np.isfinite(view.depth), view.depth, np.float32(1e9)).astype(np.float32)
        ix, iy = np.rint(xs).astype(int), np.rint(ys).astype(int)
        drawn = depth[iy, ix]
        tol = depth_tolerance * pixel_footprint(cam, z[idx].astype(np.float32)) + DEPTH_SLACK
        ok = trusted & (np.abs(drawn - z[idx]) <= tol)
        idx, xs, ys = idx[ok], xs[ok], ys[ok]
        colour = _sample(img, xs, ys)
        w = cos[idx] ** 2 / dist[idx] ** 2
        acc[idx] += w[:, None] * colour
        wsum[idx] += w
        count[idx] += 1
    seen_flat = wsum > 0
    texture = np.zeros(cov.shape + (3,), np.float32)
    weight = np.zeros(cov.shape, np.float32)
    views_seen = np.zeros(cov.shape, np.int8)
    fused = np.zeros_like(acc)
    fused[seen_flat] = acc[seen_flat] / wsum[seen_flat, None]
    texture[cov] = fused
    weight[cov] = wsum
    views_seen[cov] = count
    seen = np.zeros(cov.shape, bool)
    seen[cov] = seen_flat
    return Projection(texture, weight, seen, views_seen)
