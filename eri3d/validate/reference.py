"""An independent renderer: Mitsuba 3 (``scalar_rgb``, CPU, headless) rendering the same scene
as eri3d's exact Lambert path, so that the renderer's equations are checked by code that
shares none of ours.

Optional: ``pip install 'eri3d[reference]'`` installs Mitsuba; it is imported on first use
and :class:`ReferenceUnavailableError` says how to install it when it is absent.

Public functions
----------------
:func:`render_reference`  (H, W, 3) float32 linear irradiance seen through each pixel (albedo 1).
:func:`render_passes`     per-pixel surface point, shading normal, hit, facing and shadowing, as Mitsuba sees them.
:func:`shadow_masks`      (L, H, W) bool: light i is blocked by the scene at the pixel's surface point.

Conventions (checked in ``tests/test_validate.py``)
---------------------------------------------------
Camera   eri3d's ``Camera.pose`` is camera-to-world in the OpenGL convention (looks along local
         -Z, +Y up). Mitsuba's perspective sensor looks along local +Z with +Y up and local +X
         pointing to the image's LEFT, so its ``to_world = pose @ diag(-1, 1, -1, 1)`` (a
         180-degree turn about the camera's Y axis; det +1). ``fov = degrees(yfov)`` with
         ``fov_axis='y'`` (Mitsuba's default axis is x). Film pixel (col, row) covers
         ``[col, col+1] x [row, row+1]`` in Mitsuba's film coordinates, so its centre is eri3d's
         pixel coordinate (col, row) (centres at integers, row 0 at the top).
Lights   directional: Mitsuba's ``direction`` is the direction light travels (light -> scene),
         as eri3d's; ``irradiance = intensity * color``. Point: Mitsuba's ``intensity =
         intensity * color`` is a radiant intensity (W/sr), so the irradiance is
         ``I c max(n.l, 0) / d^2`` as eri3d's. Ambient: a ``constant`` environment of radiance
         ``ambient / pi``; an *unoccluded* surface receives ``ambient``, an occluded one less
         (ambient occlusion, which eri3d's constant ambient term lacks: compare with ambient 0).
BSDF     Mitsuba's ``diffuse`` with reflectance 1 returns radiance ``E / pi``; every image is
         multiplied by ``pi`` here, so it is the irradiance ``E``: eri3d's exact Lambert render
         with albedo 1. The BSDF is one-sided in the shading frame: a pixel whose view direction
         is below the interpolated normal's horizon (``facing`` False, only at grazing
         silhouettes) renders 0 where eri3d gives ``n.l``.
Normals  the mesh's vertex normals, interpolated barycentrically and renormalised, as eri3d's
         shader does.
Shadows  inherent in Mitsuba: delta lights are tested with a shadow ray from the surface (with
         Mitsuba's own offset), including the "shadow terminator" self-shadowing near
         ``n.l = 0`` where the light is below a triangle's geometric plane.
         :func:`shadow_masks` reproduces exactly those tests at pixel centres.

Pixel filters: ``"box"`` (``mi.render``: ``spp`` jittered camera samples per pixel, the
average over the pixel square, Monte Carlo) and ``"center"`` (one ray through each pixel
centre, as eri3d's single-sample renders). Lights are rendered one at a time and summed
(linearity), which removes Mitsuba's emitter-selection noise: a delta light is then
evaluated exactly per camera sample.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..geometry.camera import Camera
from ..geometry.mesh import TexturedMesh
from ..render.lights import DirectionalLight, Light, PointLight

__all__ = [
    "ReferenceUnavailableError",
    "mitsuba_available",
    "render_reference",
    "render_passes",
    "shadow_masks",
    "to_mitsuba_camera",
    "dilate_mask",
    "INSTALL_HINT",
]

VARIANT = "scalar_rgb"
INSTALL_HINT = "install the optional reference renderer with: pip install 'eri3d[reference]' (Mitsuba 3)"

GL_FROM_MITSUBA = np.diag([-1.0, 1.0, -1.0, 1.0])
"""OpenGL camera frame (x right, y up, looks -z) <- Mitsuba camera frame (x left, y up, looks +z)."""


class ReferenceUnavailableError(RuntimeError):
    """Mitsuba 3 is not installed; the message says how to install it."""


@functools.cache
def _mi():
    """(mitsuba, drjit) with the ``scalar_rgb`` variant set; imported on first use."""
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError as exc:
        raise ReferenceUnavailableError(f"Mitsuba 3 is not installed ({exc}); {INSTALL_HINT}") from None
    if mi.variant() != VARIANT:
        mi.set_variant(VARIANT)
    return mi, dr


def mitsuba_available() -> bool:
    """True when Mitsuba 3 can be imported."""
    try:
        _mi()
    except ReferenceUnavailableError:
        return False
    return True


# --- inputs ---------------------------------------------------------------------------------------


def _lights(lights: Sequence[Light]):
    """[(kind, vec3, rgb)]: 'directional' with its unit travel direction, or 'point' with its position."""
    out = []
    for i, light in enumerate(lights):
        rgb = float(light.intensity) * np.asarray(light.color, np.float64)
        if isinstance(light, DirectionalLight):
            out.append(("directional", np.asarray(light.direction, np.float64), rgb))
        elif isinstance(light, PointLight):
            out.append(("point", np.asarray(light.position, np.float64), rgb))
        else:
            raise InputError(f"lights[{i}]: {type(light).__name__}; expected eri3d DirectionalLight or PointLight")
    return out


def _mesh(mesh: TexturedMesh):
    mi, dr = _mi()
    if not isinstance(mesh, TexturedMesh):
        raise InputError(f"mesh: expected an eri3d TexturedMesh, got {type(mesh).__name__}")
    props = mi.Properties()
    props["face_normals"] = False  # interpolate the given vertex normals
    props["bsdf"] = mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}})
    out = mi.Mesh("eri3d_mesh", len(mesh.vertices), len(mesh.faces), props=props, has_vertex_normals=True)
    params = mi.traverse(out)
    params["vertex_positions"] = dr.scalar.ArrayXf(mesh.vertices.astype(np.float32).ravel())
    params["faces"] = dr.scalar.ArrayXu(mesh.faces.astype(np.uint32).ravel())
    params["vertex_normals"] = dr.scalar.ArrayXf(mesh.normals.astype(np.float32).ravel())
    params.update()
    return out


def to_mitsuba_camera(camera: Camera) -> tuple[np.ndarray, float]:
    """(``to_world`` 4x4, ``fov`` in degrees) of a Mitsuba ``perspective`` sensor with
    ``fov_axis='y'`` that sees what ``camera`` (perspective) sees."""
    if not isinstance(camera, Camera) or camera.is_orthographic:
        raise InputError("camera: expected a perspective eri3d Camera")
    return camera.pose @ GL_FROM_MITSUBA, math.degrees(camera.yfov)


def _emitter(kind, vec, rgb):
    if kind == "directional":
        return {"type": "directional", "direction": vec.tolist(), "irradiance": {"type": "rgb", "value": rgb.tolist()}}
    if kind == "point":
        return {"type": "point", "position": vec.tolist(), "intensity": {"type": "rgb", "value": rgb.tolist()}}
    # ambient: radiance ambient/pi -> irradiance `ambient` on an unoccluded surface
    return {"type": "constant", "radiance": {"type": "rgb", "value": (rgb / math.pi).tolist()}}


def _direct(emitter_samples, bsdf_samples):
    return {
        "type": "direct",
        "emitter_samples": int(emitter_samples),
        "bsdf_samples": int(bsdf_samples),
        "hide_emitters": True,
    }


def _scene(mesh, emitters, camera: Camera, *, spp, seed, integrator):
    mi, _ = _mi()
    to_world, fov = to_mitsuba_camera(camera)
    film = {
        "type": "hdrfilm",
        "width": camera.width,
        "height": camera.height,
        "rfilter": {"type": "box"},
        "component_format": "float32",
        "pixel_format": "rgb",
    }
    d = {
        "type": "scene",
        "integrator": integrator,
        "sensor": {
            "type": "perspective",
            "fov": fov,
            "fov_axis": "y",
            "to_world": mi.ScalarTransform4f(to_world),
            "near_clip": float(camera.znear),
            "far_clip": float(camera.zfar),
            "film": film,
            "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
        },
        "mesh": mesh,
    }
    for k, e in enumerate(emitters):
        d[f"emitter_{k}"] = _emitter(*e)
    return mi.load_dict(d)


def _centre_rays(scene, camera: Camera):
    """Yield (row, col, ray) for the ray through each pixel centre, from Mitsuba's own sensor."""
    mi, _ = _mi()
    sensor = scene.sensors()[0]
    half = mi.Point2f(0.5, 0.5)
    w, h = camera.width, camera.height
    for r in range(h):
        v = (r + 0.5) / h
        for c in range(w):
            ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f((c + 0.5) / w, v), half)
            yield r, c, ray


def _render_centres(scene, camera: Camera, seed):
    mi, _ = _mi()
    integrator = scene.integrator()
    sampler = scene.sensors()[0].sampler().clone()
    sampler.seed(int(seed), 1)
    out = np.zeros((camera.height, camera.width, 3), np.float64)
    for r, c, ray in _centre_rays(scene, camera):
        if not scene.ray_test(ray):
            continue  # background: 0 (emitters are hidden)
        spec, _, _ = integrator.sample(scene, sampler, mi.RayDifferential3f(ray))
        out[r, c] = spec
        sampler.advance()
    return out


# --- public API -----------------------------------------------------------------------------------


def render_reference(
    mesh: TexturedMesh,
    camera: Camera,
    lights: Sequence[Light],
    *,
    ambient=(0.0, 0.0, 0.0),
    spp: int = 64,
    seed: int = 0,
    pixel_filter: str = "box",
) -> np.ndarray:
    """Irradiance image (albedo 1) of ``mesh`` rendered by Mitsuba 3.

    Returns (H, W, 3) float32 linear ``ambient_visible + sum_i I_i c_i max(n.l_i, 0) vis_i``:
    eri3d's exact Lambert render with ``albedo=False``, plus Mitsuba's shadows (and ambient
    occlusion); 0 on the background. ``pixel_filter``: ``"box"`` (pixel-area average from
    ``spp`` jittered camera samples; Monte Carlo noise falls as ``1/sqrt(spp)``) or
    ``"center"`` (one ray through each pixel centre; ``spp`` samples of the ambient term on
    it, the delta lights are exact). Each light is rendered alone and the images summed.
    """
    mi, _ = _mi()
    if pixel_filter not in ("box", "center"):
        raise InputError(f"pixel_filter: {pixel_filter!r}; expected 'box' or 'center'")
    if not isinstance(spp, (int, np.integer)) or spp < 1:
        raise InputError(f"spp: {spp!r}; expected a positive integer (samples per pixel)")
    m = _mesh(mesh)
    emitters = _lights(lights)
    amb = np.asarray(ambient, np.float64).reshape(3)
    centre = pixel_filter == "center"
    passes = [([e], _direct(1, 0)) for e in emitters]
    if np.any(amb != 0):
        passes.append(([("ambient", None, amb)], _direct(0, spp if centre else 1)))
    total = np.zeros((camera.height, camera.width, 3))
    for k, (em, integrator) in enumerate(passes):
        s = seed + 7919 * k
        scene = _scene(m, em, camera, spp=1 if centre else spp, seed=s, integrator=integrator)
        img = _render_centres(scene, camera, s) if centre else np.array(mi.render(scene), dtype=np.float64)[..., :3]
        total += img * math.pi  # diffuse (rho = 1) radiance E / pi -> irradiance E
    return total.astype(np.float32)


def render_passes(mesh: TexturedMesh, camera: Camera, lights: Sequence[Light] = ()) -> dict:
    """Per-pixel geometry as Mitsuba sees it, one ray through each pixel centre.

    Returns a dict: ``hit`` (H, W) bool, ``position`` (H, W, 3) float64 world metres,
    ``normal`` (H, W, 3) unit shading normal, ``face_id`` (H, W) int64 (-1 off the mesh),
    ``facing`` (H, W) bool: the view direction is above the shading normal's horizon, and
    ``shadowed`` (L, H, W) bool: light i is blocked by the mesh at the pixel's surface point,
    tested with Mitsuba's ``scene.ray_test`` on ``si.spawn_ray(-direction)`` (directional) or
    ``si.spawn_ray_to(position)`` (point) -- the shadow rays, with the same self-intersection
    offset, that the ``direct`` integrator traces; only where the light is above the shading
    horizon (elsewhere both renderers give 0).
    """
    mi, _ = _mi()
    m = _mesh(mesh)
    emitters = _lights(lights)
    scene = _scene(m, [], camera, spp=1, seed=0, integrator=_direct(1, 0))
    h, w = camera.height, camera.width
    hit, facing = np.zeros((h, w), bool), np.zeros((h, w), bool)
    pos, nrm = np.zeros((h, w, 3)), np.zeros((h, w, 3))
    fid = np.full((h, w), -1, np.int64)
    shadowed = np.zeros((len(emitters), h, w), bool)
    targets = [(k, mi.Vector3f(*(-v)) if k == "directional" else mi.Point3f(*v), v) for k, v, _ in emitters]
    for r, c, ray in _centre_rays(scene, camera):
        si = scene.ray_intersect(ray)
        if not si.is_valid():
            continue
        hit[r, c] = True
        p, n = np.asarray(si.p), np.asarray(si.sh_frame.n)
        pos[r, c], nrm[r, c] = p, n
        fid[r, c] = si.prim_index
        facing[r, c] = si.wi.z > 0  # Frame3f::cos_theta(wi) > 0, the diffuse BSDF's own test
        for i, (kind, target, vec) in enumerate(targets):
            if kind == "directional":
                if np.dot(n, -vec) > 0:
                    shadowed[i, r, c] = scene.ray_test(si.spawn_ray(target))
            elif np.dot(n, vec - p) > 0:
                shadowed[i, r, c] = scene.ray_test(si.spawn_ray_to(target))
    return {"hit": hit, "position": pos, "normal": nrm, "face_id": fid, "facing": facing, "shadowed": shadowed}


def shadow_masks(mesh: TexturedMesh, camera: Camera, lights: Sequence[Light], *, dilate: int = 0) -> np.ndarray:
    """(L, H, W) bool: ``render_passes(...)["shadowed"]``, grown by ``dilate`` pixels (square)
    for the ``"box"`` filter, whose pixel footprint can straddle a shadow edge."""
    masks = render_passes(mesh, camera, lights)["shadowed"]
    return dilate_mask(masks, int(dilate)) if dilate > 0 else masks


def dilate_mask(mask: np.ndarray, k: int) -> np.ndarray:
    """Binary dilation of the last two axes of ``mask`` by a (2k+1) x (2k+1) square."""
    out = mask.copy()
    h, w = mask.shape[-2:]
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            out[..., max(0, dy) : h + min(0, dy), max(0, dx) : w + min(0, dx)] |= mask[
                ..., max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)
            ]
    return out
