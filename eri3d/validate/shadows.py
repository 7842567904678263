"""Shadows for exact Lambert renders in image space (the paper's Eq. 1 has no visibility term).

Choice: **ray casting the rendered pixels' surface points**, with the package's one visibility
test (:func:`eri3d.texture.bake.light_visibility`, trimesh's ray module), the same one the
texture-space bakes use with ``shadows=True``. So a texel and a pixel showing the same surface
point get the same visibility, and there is no shadow-map resolution, bias or acne to tune.

How: the renderer's ``face_id`` and ``bary`` passes give each pixel centre's triangle and
barycentric coordinates; the surface point is interpolated from the mesh vertices in float64,
the shading normal is the normal pass. By linearity of Eq. 1 in the lights, the shadowed
render is ``render(ambient only) + sum_i V_i * render(light i alone)``, each term an exact
float32 Lambert render, ``V_i`` the pixel's visibility of light ``i`` (1 or 0). The ambient
term is never shadowed (as in the bakes). Single sample per pixel (no supersampling).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.mesh import TexturedMesh
from ..render.renderer import Renderer
from ..render.scene import Scene
from ..texture.bake import light_visibility

__all__ = ["ShadowedRender", "render_shadowed", "pixel_surface"]


@dataclass
class ShadowedRender:
    """``color`` (H, W, 3) float32 linear shadowed Lambert render, ``unshadowed`` the same
    without visibility, ``visibility`` (L, H, W) bool per light (True on the background and
    where the light faces away), ``mask`` (H, W) bool silhouette-free pixels."""

    color: np.ndarray
    unshadowed: np.ndarray
    visibility: np.ndarray
    mask: np.ndarray


def pixel_surface(mesh: TexturedMesh, face_id: np.ndarray, bary: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(positions (M, 3) float64 metres, covered (H, W) bool): the surface point at each
    covered pixel centre, from the renderer's ``face_id`` (H, W) and ``bary`` (H, W, 3) passes."""
    covered = face_id >= 0
    tri = mesh.faces[face_id[covered]]
    b = bary[covered].astype(np.float64)
    b /= b.sum(axis=1, keepdims=True)
    return np.einsum("mk,mkj->mj", b, mesh.vertices[tri]), covered


def render_shadowed(renderer: Renderer, mesh: TexturedMesh, scene: Scene, *, albedo: bool = True) -> ShadowedRender:
    """Exact Lambert render of ``mesh`` under ``scene`` with ray-cast self-shadowing (see the
    module docstring). ``albedo=False`` renders the shading alone (albedo 1)."""
    geo = scene.render(renderer, mesh, albedo=albedo, passes=("face_id", "bary", "normal"))
    points, covered = pixel_surface(mesh, geo.face_id, geo.bary)
    normals = geo.normal[covered].astype(np.float64)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    color = renderer.render(mesh, scene.camera, (), ambient=scene.ambient, albedo=albedo).color.astype(np.float64)
    vis = np.ones((len(scene.lights),) + covered.shape, bool)
    for i, light in enumerate(scene.lights):
        term = renderer.render(mesh, scene.camera, (light,), albedo=albedo).color
        lit = term[covered].sum(axis=1) > 0  # only where the light reaches the shading normal
        v = np.ones(len(points), bool)
        idx = np.flatnonzero(lit)
        if len(idx):
            v[idx] = light_visibility(mesh, points[idx], normals[idx], light) > 0
        vis[i][covered] = v
        color += term * vis[i][..., None]
    return ShadowedRender(color.astype(np.float32), geo.color, vis, geo.mask)
