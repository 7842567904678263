"""Closed-form Lambert scenes for the paper's Eqs. 1 and 4: what a render must equal, computed
without the renderer's passes.

For each pixel centre the camera ray is built from the camera's intrinsics in numpy (pixel
centres at integers, y down), intersected with the surface in float64, and Eq. 1 evaluated
there: ``I = rho (ambient + sum_i I_i c_i max(n . l_i, 0) [/ d_i^2])``.

* :func:`tilted_plane`: a square tilted about two axes; ray-plane intersection is exact and
  the normal constant.
* :func:`radial_sphere`: an icosphere whose vertex normals are radial. On such a mesh the
  interpolated, renormalised shading normal at a surface point ``p`` is exactly
  ``(p - c) / |p - c|`` (the barycentric mix of ``(v_k - c) / r`` is ``(p - c) / r``), so
  Eq. 1 has a closed form at the ray's hit on the flat triangle. The triangle is found by
  trimesh's ray caster; the hit point is then solved in float64 (Moller-Trumbore).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from ..geometry.camera import Camera
from ..geometry.mesh import TexturedMesh
from ..render.lights import DirectionalLight, PointLight

__all__ = ["AnalyticScene", "pixel_rays", "tilted_plane", "radial_sphere", "closed_form_lambert"]


@dataclass(frozen=True, eq=False)
class AnalyticScene:
    """A mesh with a constant albedo ``rho`` (3,), and per pixel the surface point ``points``
    (H, W, 3), unit normal ``normals`` (H, W, 3) and ``hit`` (H, W) bool from the closed-form
    intersection."""

    name: str
    mesh: TexturedMesh
    rho: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    hit: np.ndarray


def pixel_rays(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), unit directions (H, W, 3)) in world space of the rays through every pixel
    centre of a perspective ``camera``: pixel ``(x, y)`` looks along camera-space
    ``((x - (W-1)/2) / f, -(y - (H-1)/2) / f, -1)`` with ``f = H / (2 tan(yfov / 2))``."""
    f = 0.5 * camera.height / np.tan(0.5 * camera.yfov)
    ys, xs = np.mgrid[: camera.height, : camera.width].astype(np.float64)
    d = np.stack([(xs - (camera.width - 1) / 2) / f, -(ys - (camera.height - 1) / 2) / f, -np.ones_like(xs)], -1)
    d = d @ camera.pose[:3, :3].T
    return camera.pose[:3, 3].copy(), d / np.linalg.norm(d, axis=-1, keepdims=True)


def _constant_texture(rho) -> np.ndarray:
    return np.broadcast_to(np.asarray(rho, np.float32), (4, 4, 3)).copy()


def tilted_plane(camera: Camera, rho=(0.8, 0.6, 0.4), *, size: float = 1.6, tilt_deg=(35.0, -20.0)) -> AnalyticScene:
    """A ``size`` x ``size`` square through the origin, facing +Z turned ``tilt_deg`` about X
    then Y, two triangles, constant albedo ``rho``."""
    ax, ay = np.radians(tilt_deg)
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rot = ry @ rx
    h = size / 2
    corners = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]]) @ rot.T
    n = rot @ np.array([0.0, 0.0, 1.0])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    mesh = TexturedMesh(corners, [[0, 1, 2], [0, 2, 3]], uv, np.tile(n, (4, 1)), _constant_texture(rho))
    origin, dirs = pixel_rays(camera)
    t = -((origin @ n) / (dirs @ n))
    points = origin + t[..., None] * dirs
    local = points @ rot  # back in the square's own frame
    hit = (t > 0) & (np.abs(local[..., 0]) < h) & (np.abs(local[..., 1]) < h)
    normals = np.broadcast_to(n, points.shape).copy()
    return AnalyticScene("tilted plane", mesh, np.asarray(rho, np.float64), points, normals, hit)


def radial_sphere(
    camera: Camera, rho=(0.7, 0.75, 0.5), *, centre=(0.0, 0.0, 0.0), radius: float = 0.5, subdivisions: int = 5
) -> AnalyticScene:
    """An icosphere with radial vertex normals (see the module docstring), constant albedo."""
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    c = np.asarray(centre, np.float64)
    v = np.asarray(s.vertices, np.float64)
    n = v / np.linalg.norm(v, axis=1, keepdims=True)
    uv = np.c_[np.arctan2(n[:, 0], n[:, 2]) / (2 * np.pi) + 0.5, np.arcsin(np.clip(n[:, 1], -1, 1)) / np.pi + 0.5]
    mesh = TexturedMesh(v + c, s.faces, uv, n, _constant_texture(rho))
    origin, dirs = pixel_rays(camera)
    flat = dirs.reshape(-1, 3)
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    tri = tm.ray.intersects_first(np.broadcast_to(origin, flat.shape).copy(), flat)
    hit = tri >= 0
    points = np.zeros_like(flat)
    corners = mesh.vertices[mesh.faces[tri[hit]]]
    points[hit] = _ray_triangle(origin, flat[hit], corners)
    normals = np.zeros_like(flat)
    normals[hit] = (points[hit] - c) / np.linalg.norm(points[hit] - c, axis=1, keepdims=True)
    shape = dirs.shape
    rho = np.asarray(rho, np.float64)
    return AnalyticScene("sphere", mesh, rho, points.reshape(shape), normals.reshape(shape), hit.reshape(shape[:2]))


def _ray_triangle(origin, dirs, corners) -> np.ndarray:
    """Moller-Trumbore in float64: the points where rays ``origin + t dirs`` (M, 3) meet the
    planes of triangles ``corners`` (M, 3, 3)."""
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    pvec = np.cross(dirs, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    qvec = np.cross(origin - corners[:, 0], e1)
    t = np.einsum("ij,ij->i", e2, qvec) / det
    return origin + t[:, None] * dirs


def closed_form_lambert(scene: AnalyticScene, lights, ambient=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Eq. 1 at every hit pixel: (H, W, 3) float64, 0 elsewhere."""
    p, n = scene.points, scene.normals
    e = np.broadcast_to(np.asarray(ambient, np.float64), p.shape).copy()
    for light in lights:
        rgb = light.intensity * np.asarray(light.color, np.float64)
        if isinstance(light, DirectionalLight):
            e += np.maximum(n @ -light.direction, 0.0)[..., None] * rgb
        elif isinstance(light, PointLight):
            d = light.position - p
            d2 = np.einsum("...j,...j->...", d, d)
            cos = np.einsum("...j,...j->...", n, d) / np.sqrt(d2)
            e += (np.maximum(cos, 0.0) / d2)[..., None] * rgb
    return np.where(scene.hit[..., None], scene.rho * e, 0.0)
