"""eri3d's scene and head in Blender's conventions (pure numpy: no ``bpy`` here).

Frames
------
eri3d's world is +Y up with the face looking along +Z (metres); Blender's is +Z up with a
character's front facing -Y (what Blender's Front view, numpad 1, shows). A point ``p``
goes to ``BLENDER_FROM_ERI3D @ p``, i.e. ``(x, y, z) -> (x, -z, y)`` (a rotation, det +1:
windings and handedness are kept). Cameras look along their local -Z with +Y up in both
(OpenGL's convention), so a camera's ``matrix_world`` is ``BLENDER_FROM_ERI3D_4 @ pose``.
A sun lamp shines along its local -Z.

Light units (measured in Cycles 5.0 on a white diffuse plane, ``tests/test_blender.py``)
---------------------------------------------------------------------------------------
Cycles' diffuse BSDF returns the radiance ``rho E / pi`` for an irradiance ``E``, and a
pixel holds that radiance. eri3d's exact Lambert pixel is ``rho E`` with ``E = I c
max(n.l, 0)`` (directional) or ``I c max(n.l, 0) / d^2`` (point). So:

* directional light ``I`` -> a sun of strength ``pi I`` (W/m^2; ``angle`` 0: a delta light);
* point light ``I`` -> a point lamp of power ``4 pi^2 I`` (W: radiant intensity
  ``P / (4 pi)`` W/sr; ``shadow_soft_size`` 0: a point, no soft falloff);
* ambient irradiance ``a`` -> a world background of colour ``a`` and strength 1: an
  unoccluded diffuse surface receives ``pi a`` from it and returns ``rho a``.

Colours are linear RGB in both (Blender's scene-linear space is Linear Rec.709, the
primaries of eri3d's linear sRGB).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry.camera import Camera
from ..render.lights import DirectionalLight, Light, PointLight

__all__ = [
    "BLENDER_FROM_ERI3D",
    "BLENDER_FROM_ERI3D_4",
    "to_blender",
    "BlenderCamera",
    "BlenderLight",
    "blender_camera",
    "blender_light",
    "sun_rotation",
    "HeadMesh",
    "head_mesh",
    "angle_weighted_normals",
]

BLENDER_FROM_ERI3D = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""(3, 3) rotation: eri3d world (+Y up, face to +Z) -> Blender world (+Z up, face to -Y)."""
BLENDER_FROM_ERI3D_4 = np.eye(4)
BLENDER_FROM_ERI3D_4[:3, :3] = BLENDER_FROM_ERI3D


def to_blender(points) -> np.ndarray:
    """(N, 3) float64 eri3d points (or directions) in Blender's world frame."""
    return np.asarray(points, np.float64) @ BLENDER_FROM_ERI3D.T


@dataclass(frozen=True)
class BlenderCamera:
    """A Blender perspective camera: ``matrix_world`` (4, 4), vertical field of view
    ``angle_y`` (radians, ``sensor_fit='VERTICAL'``), clip distances (m) and resolution (px)."""

    matrix_world: np.ndarray
    angle_y: float
    clip_start: float
    clip_end: float
    width: int
    height: int


@dataclass(frozen=True)
class BlenderLight:
    """A Blender lamp: ``type`` ``'SUN'`` or ``'POINT'``, ``energy`` (sun strength W/m^2 or
    point power W), linear ``color`` (3,), ``matrix_world`` (4, 4)."""

    type: str
    energy: float
    color: tuple
    matrix_world: np.ndarray


def blender_camera(camera: Camera) -> BlenderCamera:
    """``camera`` (perspective) as a Blender camera that sees the same image."""
    if not isinstance(camera, Camera) or camera.is_orthographic:
        raise InputError("camera: expected a perspective eri3d Camera")
    return BlenderCamera(
        BLENDER_FROM_ERI3D_4 @ camera.pose,
        float(camera.yfov),
        float(camera.znear),
        float(camera.zfar),
        int(camera.width),
        int(camera.height),
    )


def sun_rotation(direction) -> np.ndarray:
    """(3, 3) rotation whose local -Z is the unit travel ``direction`` (Blender frame)."""
    d = np.asarray(direction, np.float64)
    z = -d / np.linalg.norm(d)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def blender_light(light: Light, *, distance: float = 1.0) -> BlenderLight:
    """``light`` as a Blender lamp (module docstring). A sun is placed ``distance`` metres
    up-light of the origin, where it is easy to see in the viewport (a sun's position does
    not change its light)."""
    m = np.eye(4)
    color = tuple(float(c) for c in light.color)
    if isinstance(light, DirectionalLight):
        d = to_blender(light.direction[None])[0]
        m[:3, :3] = sun_rotation(d)
        m[:3, 3] = -distance * d
        return BlenderLight("SUN", math.pi * light.intensity, color, m)
    if isinstance(light, PointLight):
        m[:3, 3] = to_blender(light.position[None])[0]
        return BlenderLight("POINT", 4 * math.pi**2 * light.intensity, color, m)
    raise InputError(f"light: {type(light).__name__}; expected an eri3d DirectionalLight or PointLight")


@dataclass(frozen=True, eq=False)
class HeadMesh:
    """A built-in head as a Blender mesh wants it (eri3d's frame; :func:`to_blender` turns it).

    Attributes
    ----------
    vertices : (W, 3) float64      welded positions (metres) of the neutral smooth head: one
        vertex per surface point, so that Blender's normals are continuous across UV seams.
    faces : (F, 3) int64           welded vertex indices, counter-clockwise from outside.
    corner_uv : (F, 3, 2) float64  the UV of each face corner (u right, v up, as Blender's).
    names : tuple[str, ...]        the 52 ARKit blendshapes, in the model's order.
    offsets : (52, W, 3) float32   each blendshape's offset at weight 1 (metres).
    split : (V,) int64             welded vertex of each vertex of the model's own (split)
        mesh, :meth:`eri3d.faces.model.FaceModel.mesh`: ``vertices[split]`` are its positions.
    """

    vertices: np.ndarray
    faces: np.ndarray
    corner_uv: np.ndarray
    names: tuple
    offsets: np.ndarray
    split: np.ndarray


def head_mesh(model, identity="default", *, subdivisions: int = 1) -> HeadMesh:
    """The welded neutral smooth head of ``identity`` at ``subdivisions`` with its 52 shape
    offsets. Exact: every blendshape is linear in the base vertices and so is the
    subdivision, so ``vertices + sum_i w_i offsets[i]`` at the split vertices is
    ``model.mesh(identity, w, wrinkles=False, subdivisions=...)`` (to float32 rounding of
    the offsets)."""
    level = model.level(subdivisions)
    topo = level.topology
    p = topo.position_matrix
    vertices = p @ model.identity_vertices(identity)
    offsets = np.stack([p @ model.expression_delta({n: 1.0}) for n in model.blendshape_names]).astype(np.float32)
    faces = topo.weld[topo.faces]
    return HeadMesh(vertices, faces, level.uv[topo.faces], tuple(model.blendshape_names), offsets, topo.weld)


def angle_weighted_normals(vertices, faces) -> np.ndarray:
    """(W, 3) float64 unit vertex normals weighted by each face's corner angle, the
    weighting Blender uses for smooth shading (eri3d's own are area-weighted,
    :func:`eri3d.geometry.subdivision.vertex_normals`); for measuring what that choice
    alone changes in a render."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces)
    p = v[f]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    n = np.zeros_like(v)
    for k in range(3):
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        cos = np.sum(a * b, 1) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
        angle = np.arccos(np.clip(cos, -1.0, 1.0))
        for j in range(3):
            n[:, j] += np.bincount(f[:, k], angle * fn[:, j], len(v))
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
