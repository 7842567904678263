"""The renderer's claims: exact linear Lambert (checked against numpy), linearity in the
lights, the UV convention round trip, a silhouette-free mask, projection agreement with
Camera.project, determinism, and a clear error without a GL stack."""

import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
import trimesh
from scipy.ndimage import map_coordinates

from eri3d.errors import InputError
from eri3d.geometry.camera import Camera, look_at
from eri3d.geometry.mesh import TexturedMesh
from eri3d.render import DirectionalLight, PointLight, RenderResult
from eri3d.render.renderer import CACHE_SIZE

RTOL = 1e-5  # float32 shader arithmetic vs float64 numpy, relative to the peak value


def sphere(subdivisions=4, radius=1.0, texture=None):
    """Icosphere with smooth vertex normals and a spherical (longitude, latitude) UV map."""
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    p = s.vertices / radius
    uv = np.c_[np.arctan2(p[:, 0], p[:, 2]) / (2 * np.pi) + 0.5, np.arcsin(np.clip(p[:, 1], -1, 1)) / np.pi + 0.5]
    return TexturedMesh(s.vertices, s.faces, uv, s.vertex_normals, texture)


def plane(size=2.0, texture=None, z=0.0):
    """Square facing +Z, uv = (0, 0) bottom-left to (1, 1) top-right, two triangles."""
    h = size / 2
    v = np.array([[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    return TexturedMesh(v, [[0, 1, 2], [0, 2, 3]], uv, np.tile([0.0, 0.0, 1.0], (4, 1)), texture)


def oblique_camera(size=96, orthographic=False):
    pose = look_at((1.3, 0.9, 2.6), (0.05, -0.02, 0.0), up=(0.2, 1.0, 0.0))
    if orthographic:
        return Camera(size, size + 16, pose=pose, ortho_half_height=1.2)
    return Camera(size, size + 16, pose=pose, yfov=0.9)


LIGHTS = [
    DirectionalLight((-0.3, -0.2, -1.0), color=(1.0, 0.8, 0.6), intensity=1.5),
    DirectionalLight((1.0, 0.1, -0.4), color=(0.2, 0.4, 1.0), intensity=0.7),
    PointLight((0.5, 2.0, 2.0), color=(0.9, 1.0, 0.3), intensity=6.0),
    PointLight((-2.0, -0.5, 1.0), color=(0.3, 0.2, 0.9), intensity=3.0),
]
AMBIENT = (0.05, 0.02, 0.1)


def numpy_lambert(mesh, res: RenderResult, lights, ambient):
    """Eqs. 1-2 in float64: normals and points interpolated with the bary pass on face_id."""
    px = res.face_id >= 0
    tri = mesh.faces[res.face_id[px]]
    b = res.bary[px].astype(np.float64)[..., None]
    n = (mesh.normals[tri] * b).sum(axis=1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    x = (mesh.vertices[tri] * b).sum(axis=1)
    irr = np.tile(np.asarray(ambient, float), (len(n), 1))
    for light in lights:
        if isinstance(light, DirectionalLight):
            irr += light.intensity * light.color * np.maximum(n @ -light.direction, 0)[:, None]
        else:
            d = light.position - x
            d2 = (d * d).sum(axis=1)
            cos = np.maximum((n * d).sum(axis=1) / np.sqrt(d2), 0)
            irr += light.intensity * light.color * (cos / d2)[:, None]
    out = np.zeros(res.color.shape)
    out[px] = irr
    return out


@pytest.mark.parametrize("orthographic", [False, True])
def test_lambert_render_equals_numpy_lambert(renderer, orthographic):
    mesh = sphere()
    res = renderer.render(
        mesh,
        oblique_camera(orthographic=orthographic),
        LIGHTS,
        ambient=AMBIENT,
        albedo=False,
        passes=("face_id", "bary"),
    )
    assert res.color.dtype == np.float32 and res.color.shape == (112, 96, 3)
    expected = numpy_lambert(mesh, res, LIGHTS, AMBIENT)
    assert (res.face_id >= 0).sum() > 3000
    err = np.abs(res.color - expected).max(axis=-1) / expected.max()
    assert err[res.mask].max() < RTOL, err[res.mask].max()  # measured 4e-6
    # near-silhouette triangles seen edge-on: llvmpipe's per-attribute plane equations are
    # ill-conditioned there (bary sums off by 5e-4), measured 5e-5; the mask drops them
    assert err.max() < 2e-4, err.max()
    assert np.all(res.color[res.face_id < 0] == 0)


def test_lambert_output_is_linear_and_unclamped(renderer):
    mesh, cam = sphere(3), oblique_camera()
    one = renderer.render(mesh, cam, LIGHTS, ambient=AMBIENT).color
    two = renderer.render(mesh, cam, [scaled(light, 2.0) for light in LIGHTS], ambient=2 * np.array(AMBIENT)).color
    np.testing.assert_array_equal(two, 2 * one)  # scaling by 2 is exact in float arithmetic
    assert two.max() > 1.0  # no clamp
    # doubling one light adds that light's own render
    first = renderer.render(mesh, cam, LIGHTS[:1]).color
    extra = renderer.render(mesh, cam, [scaled(LIGHTS[0], 2.0)] + LIGHTS[1:], ambient=AMBIENT).color
    np.testing.assert_allclose(extra, one + first, rtol=0, atol=RTOL * extra.max())


def scaled(light, k):
    if isinstance(light, DirectionalLight):
        return DirectionalLight(light.direction, light.color, light.intensity * k)
    return PointLight(light.position, light.color, light.intensity * k)


def test_albedo_multiplies_shading(renderer):
    rng = np.random.default_rng(0)
    tex = rng.uniform(0.1, 0.9, (32, 64, 3)).astype(np.float32)
    mesh, cam = sphere(3, texture=tex), oblique_camera()
    shaded = renderer.render(mesh, cam, LIGHTS, albedo=True).color
    shading = renderer.render(mesh, cam, LIGHTS, albedo=False).color
    rho = renderer.render(mesh, cam, [], ambient=(1.0, 1.0, 1.0)).color
    np.testing.assert_allclose(shaded, rho * shading, rtol=1e-6, atol=1e-7)


def bilinear(texture, uv):
    """Sample (H, W, 3) at uv with the package convention, clamp-to-edge bilinear."""
    h, w = texture.shape[:2]
    rows, cols = (1 - uv[..., 1]) * h - 0.5, uv[..., 0] * w - 0.5
    return np.stack([map_coordinates(texture[..., c], [rows, cols], order=1, mode="nearest") for c in range(3)], -1)


@pytest.mark.parametrize("mesh_fn", [plane, sphere])
def test_uv_pass_samples_back_the_drawn_texture(renderer, mesh_fn):
    rng = np.random.default_rng(1)
    tex = rng.uniform(0.0, 1.0, (16, 24, 3)).astype(np.float32)  # high contrast, no symmetry
    mesh = mesh_fn(texture=tex)
    cam = Camera(128, 128, pose=look_at((0.0, 0.2, 3.0)), yfov=0.8)
    res = renderer.render(mesh, cam, [], ambient=(1.0, 1.0, 1.0), passes=("uv",))
    m = res.mask
    assert m.sum() > 2000
    drawn = res.color[m]
    err = np.abs(drawn - bilinear(tex, res.uv[m])).max()
    assert err < 1e-5, err  # float32 bilinear filtering (measured 4.5e-7)
    flipped = np.abs(drawn - bilinear(tex[::-1], res.uv[m])).max()
    assert flipped > 0.3  # the v convention is really being tested


def test_projected_surface_point_lands_on_its_pixel(renderer):
    mesh = sphere(3)
    for ortho in (False, True):
        cam = oblique_camera(orthographic=ortho)
        res = renderer.render(mesh, cam, [], passes=("face_id", "bary", "depth"))
        ys, xs = np.nonzero(res.mask)
        tri = mesh.faces[res.face_id[ys, xs]]
        x = (mesh.vertices[tri] * res.bary[ys, xs][..., None]).sum(axis=1)
        xy, depth = cam.project(x)
        np.testing.assert_allclose(xy, np.c_[xs, ys], atol=2e-3)
        np.testing.assert_allclose(res.depth[ys, xs], depth, rtol=1e-5)
        assert np.all(np.isinf(res.depth[res.face_id < 0]))


def test_normal_pass_is_the_shading_normal(renderer):
    mesh = sphere(4)
    cam = oblique_camera()
    res = renderer.render(mesh, cam, [], passes=("normal", "face_id", "bary"))
    px = res.mask
    np.testing.assert_allclose(np.linalg.norm(res.normal[px], axis=1), 1.0, atol=1e-6)
    tri = mesh.faces[res.face_id[px]]
    x = (mesh.vertices[tri] * res.bary[px][..., None]).sum(axis=1)
    # on a sphere the interpolated vertex normal is close to the radial direction
    cos = (res.normal[px] * x / np.linalg.norm(x, axis=1, keepdims=True)).sum(axis=1)
    assert cos.min() > 0.999


def test_mask_excludes_silhouette_pixels(renderer):
    radius, half = 1.0, 1.25
    cam = Camera(101, 101, pose=look_at((0.0, 0.0, 4.0)), ortho_half_height=half)
    res = renderer.render(sphere(5, radius), cam, [], passes=("face_id",))
    px = 2 * half / 101  # pixel size in metres
    yy, xx = np.mgrid[0:101, 0:101]
    cx, cy = (xx - 50) * px, (50 - yy) * px
    corner_r = np.hypot(np.abs(cx) + px / 2, np.abs(cy) + px / 2)  # farthest corner of the pixel
    r = np.hypot(cx, cy)
    inscribed = radius * np.cos(np.pi / (5 * 16))  # the polyhedron is inside the sphere
    assert np.all(corner_r[res.mask] < radius)  # every masked pixel is fully covered
    silhouette = (res.face_id >= 0) & (corner_r >= radius)
    assert silhouette.sum() > 100 and not np.any(res.mask[silhouette])
    assert np.all(res.mask[r < inscribed - 4 * px])  # and the interior is kept


def test_mask_excludes_occlusion_boundaries(renderer):
    cam = Camera(96, 96, pose=look_at((0.0, 0.0, 4.0)), yfov=0.7)
    front, back = sphere(3, 0.5), plane(3.0, z=-1.0)
    res = renderer.render([back, front], cam, [], passes=("face_id",))
    on_sphere = res.mesh_index == 1
    ring = cv2.dilate(on_sphere.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~on_sphere
    edge = on_sphere & ~cv2.erode(on_sphere.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert on_sphere.sum() > 500 and ring.sum() > 50
    assert not np.any(res.mask & (ring | edge))  # both sides of the occluding contour
    assert res.mask[res.mesh_index == 0].mean() > 0.9  # the plane elsewhere is kept


def test_same_inputs_give_the_same_bytes(renderer):
    mesh, cam = sphere(3, texture=np.full((8, 8, 3), 0.5, np.float32)), oblique_camera()
    passes = ("uv", "normal", "depth", "face_id", "bary")
    first = renderer.render(mesh, cam, LIGHTS, passes=passes)
    again = renderer.render(mesh, cam, LIGHTS, passes=passes)
    renderer.render([plane(), sphere(2)], Camera(64, 48, yfov=1.0, pose=look_at((0, 0, 3))), LIGHTS[2:], shading="pbr")
    fresh = renderer.render(mesh, cam, LIGHTS, passes=passes)
    for name in ("color", "mask") + passes:
        a, b, c = (getattr(r, name) for r in (first, again, fresh))
        assert a.tobytes() == b.tobytes() == c.tobytes(), name


def test_pbr_returns_8bit_gamma_encoded_color(renderer):
    mesh, cam = sphere(3), oblique_camera()
    res = renderer.render(mesh, cam, LIGHTS, shading="pbr", passes=("uv",))
    codes = res.color * 255
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-3)
    assert 0 <= res.color.min() and res.color.max() <= 1
    lam = renderer.render(mesh, cam, LIGHTS, passes=("uv",))
    assert res.mask.tobytes() == lam.mask.tobytes() and res.uv.tobytes() == lam.uv.tobytes()
    assert res.color[res.mask].mean() > 0.1
    assert np.all(res.color[:2] == 0)  # background stays black (the sphere is inside)


def test_unrequested_passes_are_none(renderer):
    res = renderer.render(plane(), oblique_camera(), [])
    assert res.uv is None and res.normal is None and res.depth is None and res.face_id is None and res.bary is None


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(shading="phong"), "shading"),
        (dict(passes=("uv", "albedo")), "passes"),
        (dict(lights=[DirectionalLight((0, 0, -1.0))] * 5), "at most 4"),
        (dict(ambient=(-1.0, 0, 0)), "ambient"),
    ],
)
def test_bad_arguments_raise_input_error(renderer, kwargs, match):
    args = dict(lights=[])
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        renderer.render(plane(), oblique_camera(), **args)


def test_light_validation():
    with pytest.raises(InputError, match="direction"):
        DirectionalLight((0.0, 0.0, 0.0))
    with pytest.raises(InputError, match="intensity"):
        PointLight((0.0, 0.0, 1.0), intensity=-1.0)
    assert DirectionalLight((0, 0, -2), color=[1, 1, 1]).color.tolist() == [1.0, 1.0, 1.0]  # ints are not /255


@pytest.mark.parametrize(
    "env",
    [{"PYOPENGL_PLATFORM": "osmesa"}, {"__EGL_VENDOR_LIBRARY_FILENAMES": "/nonexistent/no_vendor.json"}],
    ids=["wrong-platform", "no-egl-vendor"],
)
def test_missing_gl_gives_clear_error(env):
    code = (
        "from eri3d.render import Renderer\n"
        "from eri3d.errors import RenderingUnavailableError\n"
        "try:\n    Renderer(8, 8)\nexcept RenderingUnavailableError as e:\n    print('CLEAR:', e)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        cwd=os.path.dirname(os.path.dirname(__file__)),
        timeout=60,
    )
    assert "CLEAR:" in proc.stdout, proc.stdout + proc.stderr
    assert "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri" in proc.stdout


def test_gpu_meshes_are_reused_across_cameras_and_bounded(renderer):
    mesh = sphere(2)
    renderer.render(mesh, oblique_camera(), LIGHTS)
    gpu = renderer._gpu_mesh(mesh, albedo=True, pbr=False).primitives[0]
    vao = gpu._vaid
    renderer.render(mesh, oblique_camera(orthographic=True), LIGHTS[:1])
    assert gpu._vaid == vao  # camera and lights changed, nothing re-uploaded
    for _ in range(CACHE_SIZE + 1):
        renderer.render(sphere(1), oblique_camera(), [])
    assert len(renderer._geometry._items) == CACHE_SIZE and not gpu._in_context()
