"""Baked ERIs: the paper's Eq. (4) evaluated per texel, exactly, from the meshes themselves.

For a texel showing surface point ``p`` with shading normal ``n`` on mesh A and ``p'``,
``n'`` on mesh A' (the same texel, hence the same surface point, since A and A' share
topology and UVs), the Lambert irradiance under the scene's lights is

    E(p, n) = ambient + sum_i I_i c_i max(n . l_i(p), 0) [/ |p_i - p|^2 for point lights]

(Eqs. 1-2; directional light ``i``: ``l_i = -direction``; point light: ``l_i = (p_i - p) /
|p_i - p|``), and the baked ERI is ``R = E(p', n') / E(p, n)`` (Eq. 4): one ratio when every
light (and the ambient term) has one colour, one per channel otherwise (Section 3.1). This
is exactly what the renderer's Lambert shader computes at a pixel showing that point, so a
render of A' equals ``R`` times a render of A wherever both show the texel.

Visibility: Eq. (1) has no shadow term and neither has this bake by default. With
``shadows=True`` each light's term is multiplied by a visibility found by **ray casting**
against the mesh itself (trimesh's ray module; one ray per texel and light, offset along
the normal by ``SHADOW_OFFSET``), so self-shadowing is included; the ambient term is never
shadowed.

Cost. Without shadows a bake is one compiled pass over the UV raster
(:mod:`eri3d.core.lambert`): each texel's barycentrics, position, normal, both meshes'
irradiance and their ratio in float64 registers, the float32 ratio written; it equals the
array evaluation (:func:`lambert_irradiance` on the interpolated positions and normals)
to the bit, and holds nothing of size (N, N, 3). ``scripts/bench/bench_texture.py`` measures it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..core.lambert import LightArrays, raster_irradiance, raster_ratio
from ..core.ratio import DARK_THRESHOLD, MAX_RATIO
from ..errors import InputError
from ..geometry.mesh import TexturedMesh
from ..render.lights import DirectionalLight, Light, PointLight
from .rasterize import UVMap, uv_rasterize

__all__ = [
    "TextureRatio",
    "lambert_irradiance",
    "bake_irradiance",
    "bake_ratio",
    "lights_are_white",
    "light_visibility",
    "light_arrays",
    "SHADOW_OFFSET",
]

SHADOW_OFFSET = 2e-4
"""Metres a shadow ray starts above the surface (along the normal), against self-hits."""

BakeMode = Literal["auto", "single", "rgb"]


@dataclass(frozen=True, eq=False)
class TextureRatio:
    """An ERI in UV space.

    Attributes
    ----------
    ratio : (N, N) float32 (mode "single") or (N, N, 3) float32 (mode "rgb")
        ``R`` per texel; 1.0 where invalid.
    valid : (N, N) bool
        Texel covered by the UV layout and denominator >= the dark threshold (and, for a
        projected ERI, seen by some camera).
    mode : str
        "single" (one ratio for all channels) or "rgb".
    """

    ratio: np.ndarray
    valid: np.ndarray
    mode: str

    def per_channel(self) -> np.ndarray:
        """(N, N, 3) float32: the ratio of each channel (a "single" ratio repeated)."""
        return self.ratio if self.ratio.ndim == 3 else np.repeat(self.ratio[..., None], 3, axis=2)


def lights_are_white(lights: Sequence[Light], ambient=(0.0, 0.0, 0.0)) -> bool:
    """True when every light and the ambient term have one colour up to scale (Section 3.1:
    then the three channel ERIs are equal and one suffices)."""
    colours = [np.asarray(light.color, float) for light in lights if light.intensity > 0]
    amb = np.asarray(ambient, float)
    if np.any(amb > 0):
        colours.append(amb)
    if not colours:
        return True
    ref = colours[0] / max(np.abs(colours[0]).max(), 1e-300)
    return all(np.allclose(c / max(np.abs(c).max(), 1e-300), ref, rtol=0, atol=1e-12) for c in colours)


_RAY_MESHES: dict = {}
_RAY_CACHE_SIZE = 4


def _ray_mesh(mesh: TexturedMesh):
    """A trimesh of ``mesh``'s geometry whose ray accelerator is kept for the next call on the
    same arrays (a few meshes, keyed by array identity; the arrays are held, so ids stay unique)."""
    import trimesh

    key = (id(mesh.vertices), id(mesh.faces))
    if key not in _RAY_MESHES:
        while len(_RAY_MESHES) >= _RAY_CACHE_SIZE:
            _RAY_MESHES.pop(next(iter(_RAY_MESHES)))
        _RAY_MESHES[key] = (mesh.vertices, mesh.faces, trimesh.Trimesh(mesh.vertices, mesh.faces, process=False))
    return _RAY_MESHES[key][2]


def light_visibility(mesh: TexturedMesh, points: np.ndarray, normals: np.ndarray, light: Light) -> np.ndarray:
    """(M,) float64: 1 where the ray from ``points`` (M, 3) metres, started ``SHADOW_OFFSET``
    along the unit ``normals`` (M, 3), towards ``light`` leaves ``mesh`` unblocked, else 0.
    The one visibility test of the package (texture bakes and shadowed image renders)."""
    tm = _ray_mesh(mesh)
    origins = points + SHADOW_OFFSET * normals
    if isinstance(light, DirectionalLight):
        dirs = np.broadcast_to(-light.direction, points.shape).copy()
        hit = tm.ray.intersects_any(origins, dirs)
    else:
        to = light.position - origins
        dist = np.linalg.norm(to, axis=1)
        dirs = to / dist[:, None]
        loc, idx, _ = tm.ray.intersects_location(origins, dirs, multiple_hits=False)
        hit = np.zeros(len(points), bool)
        if len(idx):
            hit[idx] = np.linalg.norm(loc - origins[idx], axis=1) < dist[idx]
    return (~hit).astype(np.float64)


def lambert_irradiance(
    positions,
    normals,
    lights: Sequence[Light],
    ambient=(0.0, 0.0, 0.0),
    *,
    mesh: TexturedMesh | None = None,
    shadows: bool = False,
) -> np.ndarray:
    """Eqs. (1)-(2): linear RGB irradiance (..., 3) float64 at points with unit normals.

    ``positions``, ``normals``: (..., 3) float, metres and unit vectors. With ``shadows``
    (needs ``mesh``), each light's term is multiplied by its ray-cast visibility.
    """
    p = np.asarray(positions, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    if p.shape != n.shape or p.shape[-1] != 3:
        raise InputError(f"positions {p.shape} and normals {n.shape}: expected two (..., 3) arrays of one shape")
    if shadows and mesh is None:
        raise InputError("shadows=True needs the mesh to cast shadow rays against")
    flat_p, flat_n = p.reshape(-1, 3), n.reshape(-1, 3)
    e = np.broadcast_to(np.asarray(ambient, dtype=np.float64), flat_p.shape).copy()
    lit = np.linalg.norm(flat_n, axis=1) > 0
    for light in lights:
        if not isinstance(light, (DirectionalLight, PointLight)):
            raise InputError(f"lights: {type(light).__name__}; expected DirectionalLight or PointLight")
        if isinstance(light, DirectionalLight):
            cos = np.maximum(flat_n @ -light.direction, 0.0)
        else:
            d = light.position - flat_p
            d2 = np.einsum("ij,ij->i", d, d)
            cos = np.maximum(np.einsum("ij,ij->i", flat_n, d) / np.sqrt(d2), 0.0) / d2
        if shadows:
            front = np.flatnonzero(lit & (cos > 0))
            vis = np.ones(len(cos))
            if len(front):
                vis[front] = light_visibility(mesh, flat_p[front], flat_n[front], light)
            cos = cos * vis
        e += np.outer(cos, light.intensity * np.asarray(light.color, dtype=np.float64))
    return e.reshape(p.shape)


def light_arrays(lights: Sequence[Light], ambient=(0.0, 0.0, 0.0)) -> LightArrays:
    """``lights`` and ``ambient`` as the arrays of :mod:`eri3d.core.lambert`."""
    for light in lights:
        if not isinstance(light, (DirectionalLight, PointLight)):
            raise InputError(f"lights: {type(light).__name__}; expected DirectionalLight or PointLight")
    rgb = lambda light: light.intensity * np.asarray(light.color, dtype=np.float64)  # noqa: E731
    dirs = [light for light in lights if isinstance(light, DirectionalLight)]
    points = [light for light in lights if isinstance(light, PointLight)]
    amb = np.broadcast_to(np.asarray(ambient, dtype=np.float64), (3,))
    return LightArrays(
        [-light.direction for light in dirs], [rgb(light) for light in dirs],
        [light.position for light in points], [rgb(light) for light in points], amb,
    )  # fmt: skip


def bake_irradiance(
    mesh: TexturedMesh, uvmap: UVMap, lights: Sequence[Light], ambient=(0.0, 0.0, 0.0), *, shadows: bool = False
) -> np.ndarray:
    """(N, N, 3) float64 Lambert irradiance of ``mesh`` at every texel of ``uvmap`` (0 in
    the gutter): the render of ``mesh`` with albedo 1, texel by texel.

    Without shadows one compiled pass over the raster (:func:`eri3d.core.lambert.raster_irradiance`,
    the arithmetic of :func:`lambert_irradiance` in registers); with shadows the
    interpolated arrays go through :func:`lambert_irradiance` and its ray casts."""
    if not shadows:
        uvmap._check(mesh)
        return raster_irradiance(
            uvmap.face_id,
            uvmap.origin,
            uvmap.inverse,
            uvmap.faces,
            mesh.vertices,
            mesh.normals,
            light_arrays(lights, ambient),
        )
    cov = uvmap.coverage
    p, n = uvmap.positions(mesh), uvmap.normals(mesh)
    out = np.zeros(cov.shape + (3,))
    out[cov] = lambert_irradiance(p[cov], n[cov], lights, ambient, mesh=mesh, shadows=shadows)
    return out


def ratio_of(
    numerator: np.ndarray,
    denominator: np.ndarray,
    covered: np.ndarray,
    mode: str,
    dark_threshold: float = DARK_THRESHOLD,
) -> TextureRatio:
    """Eq. (4) per texel of two (N, N, 3) linear shadings: "single" takes the ratio of the
    channel sums, "rgb" one ratio per channel; texels whose denominator (sum, or any
    channel) is below ``dark_threshold`` or that are not ``covered`` are invalid (1.0)."""
    if mode == "single":
        num, den = numerator.sum(axis=-1), denominator.sum(axis=-1)
        ok = covered & (den >= dark_threshold)
    elif mode == "rgb":
        num, den = numerator, denominator
        ok = covered & (den >= dark_threshold).all(axis=-1)
    else:
        raise InputError(f"mode: {mode!r}; expected 'single' or 'rgb'")
    okb = ok if num.ndim == 2 else ok[..., None]
    ratio = np.ones_like(num)
    np.divide(num, den, out=ratio, where=okb & (den > 0))
    ratio = np.clip(np.where(okb, ratio, 1.0), 0.0, MAX_RATIO)
    return TextureRatio(ratio.astype(np.float32), ok, mode)


def bake_ratio(
    mesh_a: TexturedMesh,
    mesh_a_prime: TexturedMesh,
    lights: Sequence[Light],
    size: int | UVMap = 1024,
    *,
    ambient=(0.0, 0.0, 0.0),
    mode: BakeMode = "auto",
    shadows: bool = False,
    dark_threshold: float = DARK_THRESHOLD,
) -> TextureRatio:
    """The baked ERI of A -> A' in UV space (see the module docstring).

    Parameters
    ----------
    mesh_a, mesh_a_prime : TexturedMesh
        Neutral and expression meshes with the same triangles and UVs.
    lights : sequence of DirectionalLight / PointLight
    size : int or UVMap
        Texture size (a UV raster is made), or a ready :class:`UVMap` of this topology.
    ambient : (3,) float
        Ambient irradiance, linear RGB.
    mode : {"auto", "single", "rgb"}
        "auto": "single" when all lights share one colour (Section 3.1), else "rgb".
    shadows : bool
        Ray-cast self-shadowing (not in the paper's Eq. 1).

    Returns
    -------
    TextureRatio
    """
    if (
        mesh_a.faces.shape != mesh_a_prime.faces.shape
        or not np.array_equal(mesh_a.faces, mesh_a_prime.faces)
        or not np.array_equal(mesh_a.uv, mesh_a_prime.uv)
    ):
        raise InputError(
            "mesh_a_prime: triangles or UVs differ from mesh_a; a baked ERI needs one topology and "
            "UV layout (register other meshes first)"
        )
    uvmap = size if isinstance(size, UVMap) else uv_rasterize(mesh_a, size)
    if mode == "auto":
        mode = "single" if lights_are_white(lights, ambient) else "rgb"
    if mode not in ("single", "rgb"):
        raise InputError(f"mode: {mode!r}; expected 'auto', 'single' or 'rgb'")
    if not shadows:  # one compiled pass: both irradiances and their ratio per texel, no (N, N, 3) arrays
        uvmap._check(mesh_a)
        ratio, valid = raster_ratio(
            uvmap.face_id, uvmap.origin, uvmap.inverse, uvmap.faces, (mesh_a.vertices, mesh_a.normals),
            (mesh_a_prime.vertices, mesh_a_prime.normals), light_arrays(lights, ambient),
            per_channel=mode == "rgb", dark=dark_threshold, max_ratio=MAX_RATIO,
        )  # fmt: skip
        return TextureRatio(ratio, valid, mode)
    e_a = bake_irradiance(mesh_a, uvmap, lights, ambient, shadows=shadows)
    e_ap = bake_irradiance(mesh_a_prime, uvmap, lights, ambient, shadows=shadows)
    return ratio_of(e_ap, e_a, uvmap.coverage, mode, dark_threshold)
