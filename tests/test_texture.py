"""Texture-space ERIs (the paper's Section 6): the UV raster is exact at texel centres, the
baked ERI is Eq. (4) per texel and independent of albedo (Eq. 5), projection from renders
agrees with the bake, gutters keep islands apart, and the detail ERI beats geometry alone
on rendered ground truth."""

import numpy as np
import pytest

from eri3d.core.filtering import FilterSettings
from eri3d.core.raster import rasterize
from eri3d.errors import InputError
from eri3d.faces import load_face_model, skin_albedo
from eri3d.geometry import TexturedMesh
from eri3d.render import DirectionalLight, PointLight, Scene, default_scene, front_camera
from eri3d.texture import (
    View,
    apply_texture_ratio,
    bake_irradiance,
    bake_ratio,
    fill_gutters,
    filter_texture_ratio,
    island_map,
    lambert_irradiance,
    lights_are_white,
    mip_level,
    project_to_uv,
    uv_rasterize,
)
from eri3d.texture.bake import ratio_of
from eri3d.texture.rasterize import uv_to_texel

SIZE = 256  # texture
COLOURED = (
    DirectionalLight((0.4, -0.5, -1.0), color=(1.0, 0.7, 0.5), intensity=0.9),
    DirectionalLight((-0.8, 0.1, -0.6), color=(0.3, 0.5, 1.0), intensity=0.4),
    PointLight((0.3, 0.4, 0.6), color=(0.8, 1.0, 0.6), intensity=0.05),
)


@pytest.fixture(scope="module")
def model():
    return load_face_model()


@pytest.fixture(scope="module")
def meshes(model):
    return {e: model.mesh("erik", e, subdivisions=1) for e in ("neutral", "smile", "frown")}


@pytest.fixture(scope="module")
def uvmap(meshes):
    return uv_rasterize(meshes["neutral"], SIZE)


def test_uv_raster_is_exact_at_texel_centres(meshes, uvmap):
    """Interpolated UVs at covered texel centres are the texel centres themselves."""
    uv = uvmap.interpolate(meshes["neutral"].uv)
    rows, cols = np.nonzero(uvmap.coverage)
    expected = np.c_[(cols + 0.5) / SIZE, 1.0 - (rows + 0.5) / SIZE]
    np.testing.assert_allclose(uv[rows, cols], expected, rtol=0, atol=1e-12)
    assert 0.3 < uvmap.coverage.mean() < 0.7
    bary = uvmap.bary[uvmap.coverage]
    assert bary.min() >= -1e-12 and np.allclose(bary.sum(axis=1), 1.0)


def test_baked_eri_is_eq4_per_texel(meshes, uvmap):
    """R = E(A') / E(A) with E the Lambert irradiance of each mesh at the texel's own point."""
    lights = default_scene(64).lights
    eri = bake_ratio(meshes["neutral"], meshes["smile"], lights, uvmap, ambient=(0.05,) * 3)
    ea = bake_irradiance(meshes["neutral"], uvmap, lights, (0.05,) * 3)
    eap = bake_irradiance(meshes["smile"], uvmap, lights, (0.05,) * 3)
    v = eri.valid
    assert eri.mode == "single" and v.sum() > 0.9 * uvmap.coverage.sum()
    np.testing.assert_allclose(eri.ratio[v], eap.sum(-1)[v] / ea.sum(-1)[v], rtol=1e-6)
    assert np.all(eri.ratio[~v] == 1.0)
    assert np.abs(eri.ratio[v] - 1).max() > 0.2  # the smile really changes the shading


def test_eq5_in_texture_space_is_exact_for_any_albedo(meshes, uvmap):
    """Same geometry, another albedo: R x (albedo x E_A) equals albedo x E_A' to float32
    precision (stated tolerance 2e-6 relative), whatever the albedo (skin tones, noise)."""
    scene = default_scene(64)
    eri = bake_ratio(meshes["neutral"], meshes["smile"], scene.lights, uvmap, ambient=scene.ambient)
    ea = bake_irradiance(meshes["neutral"], uvmap, scene.lights, scene.ambient)
    eap = bake_irradiance(meshes["smile"], uvmap, scene.lights, scene.ambient)
    rng = np.random.default_rng(1)
    for albedo in (
        skin_albedo("dark", size=SIZE),
        skin_albedo("light", seed=3, size=SIZE),
        rng.uniform(0.01, 1.0, (SIZE, SIZE, 3)).astype(np.float32),
    ):
        mapped = apply_texture_ratio(albedo * ea, eri)
        truth = albedo * eap
        v = eri.valid
        np.testing.assert_allclose(mapped[v], truth[v], rtol=2e-6, atol=1e-7)


def test_pure_light_scaling_leaves_the_eri_unchanged(meshes, uvmap):
    scene = default_scene(64)
    one = bake_ratio(meshes["neutral"], meshes["frown"], scene.lights, uvmap, ambient=scene.ambient)
    scaled = scene.scaled(3.7)
    two = bake_ratio(meshes["neutral"], meshes["frown"], scaled.lights, uvmap, ambient=scaled.ambient)
    np.testing.assert_array_equal(one.valid, two.valid)
    np.testing.assert_allclose(one.ratio, two.ratio, rtol=1e-6)


def test_coloured_lights_give_per_channel_eris_that_differ(meshes, uvmap):
    """Section 3.1: one colour -> one ratio ("auto" picks single); coloured lights -> three
    ratios, which differ, and each applied to its channel is exact."""
    white = default_scene(64).lights
    assert lights_are_white(white) and not lights_are_white(COLOURED)
    eri = bake_ratio(meshes["neutral"], meshes["smile"], COLOURED, uvmap)
    assert eri.mode == "rgb" and eri.ratio.shape == (SIZE, SIZE, 3)
    v = eri.valid
    assert np.abs(eri.ratio[v][:, 0] - eri.ratio[v][:, 2]).max() > 0.05
    ea = bake_irradiance(meshes["neutral"], uvmap, COLOURED)
    eap = bake_irradiance(meshes["smile"], uvmap, COLOURED)
    albedo = skin_albedo("medium", size=SIZE)
    np.testing.assert_allclose(apply_texture_ratio(albedo * ea, eri)[v], (albedo * eap)[v], rtol=2e-6, atol=1e-7)
    single = bake_ratio(meshes["neutral"], meshes["smile"], COLOURED, uvmap, mode="single")
    err = np.abs(apply_texture_ratio(albedo * ea, single)[v] - (albedo * eap)[v]).max()
    assert err > 1e-3  # one ratio is not enough under coloured lights


def _numpy_bake(mesh, uvmap, lights, ambient=(0.0, 0.0, 0.0)):
    """The bake as it was before the compiled kernels: interpolated (N, N, 3) positions and
    normals through :func:`lambert_irradiance` (the reference the kernels must reproduce)."""
    cov = uvmap.coverage
    out = np.zeros(cov.shape + (3,))
    out[cov] = lambert_irradiance(uvmap.positions(mesh)[cov], uvmap.normals(mesh)[cov], lights, ambient)
    return out


@pytest.mark.parametrize("rig", ["white", "coloured+point"])
def test_compiled_bake_reproduces_the_numpy_evaluation(meshes, uvmap, rig):
    """The one-pass kernels (barycentrics, position, normal and irradiance in registers)
    compute Eq. (1)-(2) and Eq. (4) as the array evaluation does: irradiance to float64
    rounding, the float32 ratio and its validity bit for bit."""
    lights, ambient = (default_scene(64).lights, (0.05,) * 3) if rig == "white" else (COLOURED, (0.02, 0.03, 0.01))
    a, ap = meshes["neutral"], meshes["smile"]
    ref_a, ref_ap = _numpy_bake(a, uvmap, lights, ambient), _numpy_bake(ap, uvmap, lights, ambient)
    np.testing.assert_allclose(bake_irradiance(a, uvmap, lights, ambient), ref_a, rtol=1e-14, atol=1e-15)
    for mode in ("single", "rgb"):
        eri = bake_ratio(a, ap, lights, uvmap, ambient=ambient, mode=mode)
        ref = ratio_of(ref_ap, ref_a, uvmap.coverage, mode)
        assert eri.ratio.dtype == np.float32 and eri.ratio.shape == ref.ratio.shape
        np.testing.assert_array_equal(eri.valid, ref.valid)
        np.testing.assert_array_equal(eri.ratio, ref.ratio)


def test_barycentrics_are_made_on_demand_and_equal_the_rasterisers(meshes, uvmap):
    """UVMap keeps labels and per-triangle transforms; its ``bary`` equals what the
    rasteriser returns with barycentrics (the same arithmetic), and is made once."""
    xy = uv_to_texel(meshes["neutral"].uv, SIZE)
    labels, bary = rasterize(xy[meshes["neutral"].faces], (SIZE, SIZE))
    np.testing.assert_array_equal(uvmap.face_id, labels)
    np.testing.assert_array_equal(uvmap.bary, bary)
    assert uvmap.bary is uvmap.bary


@pytest.mark.gl
def test_renders_agree_with_the_bake_and_projection_recovers_it(renderer, meshes, uvmap):
    """A render of A' is R times a render of A at every pixel (same surface point); the ERI
    projected back from renders agrees with the baked one on texels seen head-on
    (stated: median < 1e-3, measured ~2e-5; p90 < 2e-2 from bilinear resampling)."""
    scene = default_scene(192)
    a, ap = meshes["neutral"], meshes["smile"]
    eri = bake_ratio(a, ap, scene.lights, uvmap, ambient=scene.ambient)
    ra = scene.render(renderer, a, albedo=False, passes=("depth",))
    rap = scene.render(renderer, ap, albedo=False, passes=("depth",))
    pa = project_to_uv(uvmap, a, [View.from_render(scene.camera, ra)])
    pap = project_to_uv(uvmap, ap, [View.from_render(scene.camera, rap)])
    frontal = uvmap.normals(a)[..., 2] > 0.8
    both = pa.seen & pap.seen & eri.valid & frontal
    assert both.sum() > 1000
    err = np.abs(pap.texture.sum(-1)[both] / pa.texture.sum(-1)[both] - eri.ratio[both])
    assert np.median(err) < 1e-3 and np.percentile(err, 90) < 2e-2, (np.median(err), np.percentile(err, 90))


@pytest.mark.gl
def test_texture_render_projection_round_trip(renderer, meshes, uvmap):
    """Texture -> unlit render -> projection back recovers the texture where visible
    (a texture smooth on the surface, so continuous across UV seams: the error is that of
    two bilinear resamplings, stated median < 5e-4 and p99 < 2e-3; measured 1.4e-4 and
    1.0e-3, max 1.1e-2 at grazing texels near island edges)."""
    a = meshes["neutral"]
    x, y, z = np.moveaxis(uvmap.positions(a), -1, 0) * 40.0
    tex = np.dstack([0.3 + 0.2 * np.sin(x), 0.4 + 0.2 * np.cos(y), 0.5 + 0.1 * np.sin(z)]).astype(np.float32)
    tex = fill_gutters(tex, uvmap.coverage)
    cam = front_camera(384)
    unlit = Scene(cam, lights=(), ambient=(1.0, 1.0, 1.0))
    res = unlit.render(renderer, a.with_texture(tex), passes=("depth",))
    proj = project_to_uv(uvmap, a, [View.from_render(cam, res)])
    seen = proj.seen & uvmap.coverage
    assert seen.sum() > 5000
    err = np.abs(proj.texture[seen] - tex[seen]).max(axis=1)
    assert np.median(err) < 5e-4 and np.percentile(err, 99) < 2e-3, (np.median(err), np.percentile(err, 99))


@pytest.mark.gl
def test_more_views_see_more_texels(renderer, meshes, uvmap):
    a = meshes["neutral"]
    views = []
    seen = []
    for yaw in (0.0, 50.0, -50.0):
        scene = default_scene(128).with_camera(front_camera(128, yaw_deg=yaw))
        views.append(View.from_render(scene.camera, scene.render(renderer, a, albedo=False, passes=("depth",))))
        seen.append(project_to_uv(uvmap, a, views).seen.sum())
    assert seen[0] < seen[1] < seen[2]


def test_gutters_keep_islands_apart_through_filtering_and_mipmaps():
    """Constructed case: two islands 16 texels apart, one red, one blue. After the gutter
    fill, the island-aware filter and mip levels up to 3 (8x8 boxes), no texel of one
    island's footprint holds the other's colour."""
    n = 64
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    uv = np.array([[4, 4], [24, 4], [24, 60], [4, 60], [40, 4], [60, 4], [60, 60], [40, 60]], float) / n
    mesh = TexturedMesh(np.c_[uv, np.zeros(8)], faces, uv, np.tile([0.0, 0.0, 1.0], (8, 1)))
    uvm = uv_rasterize(mesh, n)
    isl = island_map(uvm)
    assert set(np.unique(isl)) == {-1, 0, 1}
    tex = np.zeros((n, n, 3), np.float32)
    tex[isl == 0] = (1.0, 0.0, 0.0)
    tex[isl == 1] = (0.0, 0.0, 1.0)
    filled = fill_gutters(tex, uvm.coverage)
    left, right = np.arange(n) < 32, np.arange(n) >= 32
    assert filled[:, left, 2].max() == 0 and filled[:, right, 0].max() == 0
    for level in range(4):
        mip = mip_level(filled, level)
        k = 2**level
        assert mip[:, : 32 // k, 2].max() == 0 and mip[:, 32 // k :, 0].max() == 0
    # the Section 4 filter, island by island: a ratio of 2 on island 0 stays off island 1
    from eri3d.texture.bake import TextureRatio

    ratio = np.where(isl == 0, 2.0, 1.0).astype(np.float32)
    eri = TextureRatio(ratio, uvm.coverage, "single")
    grey = filled[..., 0] * 0 + 0.5
    out, _ = filter_texture_ratio(eri, grey, grey, isl, settings=FilterSettings(sigma_smooth=6.0))
    np.testing.assert_allclose(out.ratio[isl == 0], 2.0, rtol=1e-5)
    assert np.all(out.ratio[isl == 1] == 1.0) and np.all(out.ratio[isl == -1] == 1.0)


def test_bake_refuses_meshes_of_different_topology(meshes, uvmap):
    a = meshes["neutral"]
    other = TexturedMesh(a.vertices, a.faces[::-1], a.uv, a.normals)
    with pytest.raises(InputError, match="triangles or UVs differ"):
        bake_ratio(a, other, default_scene(32).lights, uvmap)
    with pytest.raises(InputError, match="size"):
        uv_rasterize(a, 4)


@pytest.mark.gl
@pytest.mark.parametrize("case", ["smile", "frown"])
def test_detail_eri_beats_geometry_only_in_the_wrinkle_region(case):
    """Mode (b) on rendered ground truth, erik -> diego: the smooth expression with the
    detail ERI in its albedo is closer to the wrinkled render than the smooth expression
    alone, in the expression's region, from the front and from a 3/4 view."""
    from eri3d.app.demo import DemoSettings
    from eri3d.validate.texture_space import evaluate_texture_case

    s = DemoSettings.quick(size=160, texture_size=512, subdivisions=2)
    res = evaluate_texture_case(s.studio(), s.person_a, s.person_b, case, case)
    rows = [r for r in res.rows if r["method"] == "shaded (b)" and r["region"] == "expression"]
    assert len(rows) == 2
    for r in rows:
        assert r["psnr_eri"] > r["psnr_geometric"] + 1.0, r
        assert r["ssim_eri"] > r["ssim_geometric"], r


# --- the bake against an oracle written apart from it --------------------------------------------


def _two_squares():
    """Two unit squares with one UV chart each: S1 in z = 0 facing +z (u in [0, 0.5]), S2 in
    z = -1 facing -z (u in [0.5, 1]); position <-> uv is affine on each, so the oracle below
    needs no rasteriser: texel (row, col) has uv ((col + 0.5) / N, 1 - (row + 0.5) / N)."""
    square = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    v1 = np.c_[square, np.zeros(4)]
    v2 = np.c_[square[:, ::-1], -np.ones(4)]  # x <-> y swapped: wound to face -z
    uv1 = np.c_[(square[:, 0] + 0.5) / 2, square[:, 1] + 0.5]
    uv2 = np.c_[0.5 + (square[:, 1] + 0.5) / 2, square[:, 0] + 0.5]
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    normals = np.r_[np.tile([0.0, 0.0, 1.0], (4, 1)), np.tile([0.0, 0.0, -1.0], (4, 1))]
    return TexturedMesh(np.r_[v1, v2], faces, np.r_[uv1, uv2], normals)


def _oracle_points(n):
    """(N, N, 3) position, normal and the chart (1, 2) of every texel centre of the two squares."""
    col, row = np.meshgrid(np.arange(n), np.arange(n))
    u, v = (col + 0.5) / n, 1.0 - (row + 0.5) / n
    first = u < 0.5
    x1, y1 = 2 * u - 0.5, v - 0.5
    x2, y2 = v - 0.5, 2 * (u - 0.5) - 0.5
    pos = np.where(first[..., None], np.stack([x1, y1, 0 * u], -1), np.stack([x2, y2, -1 + 0 * u], -1))
    nrm = np.where(first[..., None], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0])
    return pos, nrm, np.where(first, 1, 2)


def _oracle_irradiance(pos, nrm, lights, ambient):
    """Eqs. 1-2 written out: ambient + sum_i I_i c_i max(n.l_i, 0) [/ d_i^2]."""
    e = np.broadcast_to(np.asarray(ambient, float), pos.shape).copy()
    for light in lights:
        if isinstance(light, PointLight):
            d = np.asarray(light.position) - pos
            dist = np.sqrt((d * d).sum(-1))
            term = np.maximum((nrm * d).sum(-1) / dist, 0.0) / dist**2  # cos / d^2
        else:
            term = np.maximum((nrm * -np.asarray(light.direction)).sum(-1), 0.0)
        e += term[..., None] * light.intensity * np.asarray(light.color, float)
    return e


def test_point_light_falloff_and_directional_light_match_the_closed_form():
    mesh, n = _two_squares(), 96
    uvm = uv_rasterize(mesh, n)
    pos, nrm, chart = _oracle_points(n)
    lights = [PointLight((0.15, -0.1, 0.4), intensity=0.3), DirectionalLight((0.3, 0.2, -1.0), intensity=0.5)]
    ambient = (0.01, 0.02, 0.03)
    got = bake_irradiance(mesh, uvm, lights, ambient)
    want = _oracle_irradiance(pos, nrm, lights, ambient)
    cov = uvm.coverage
    assert cov[chart == 1].mean() > 0.9 and cov[chart == 2].mean() > 0.9
    np.testing.assert_allclose(got[cov], want[cov], rtol=1e-6)  # float32 kernels: a few roundings
    # the point light falls off as 1/d^2 across S1: its brightest and darkest texels differ a lot
    lit = cov & (chart == 1)
    assert got[lit].sum(-1).max() > 3 * got[lit].sum(-1).min()
    np.testing.assert_allclose(got[cov & (chart == 2)], np.broadcast_to(ambient, got[cov & (chart == 2)].shape))


def test_single_mode_masks_texels_darker_than_the_threshold():
    """S2 faces away from every light: only a dim ambient (sum below DARK_THRESHOLD) reaches it,
    so its texels are invalid with ratio 1; S1's ratio is E'(sum) / E(sum) of the oracle."""
    from eri3d.core.ratio import DARK_THRESHOLD

    mesh, n = _two_squares(), 64
    tilt = np.array([0.2, 0.1, 1.0]) / np.linalg.norm([0.2, 0.1, 1.0])
    bent = TexturedMesh(mesh.vertices, mesh.faces, mesh.uv, np.r_[np.tile(tilt, (4, 1)), mesh.normals[4:]])
    uvm = uv_rasterize(mesh, n)
    lights = [PointLight((0.15, -0.1, 0.4), intensity=0.3)]
    ambient = (1e-4, 1e-4, 1e-4)  # 3e-4 summed: below the threshold
    r = bake_ratio(mesh, bent, lights, uvm, ambient=ambient, mode="single")
    pos, nrm, chart = _oracle_points(n)
    nrm_b = np.where((chart == 1)[..., None], tilt, nrm)
    e_a = _oracle_irradiance(pos, nrm, lights, ambient).sum(-1)
    e_b = _oracle_irradiance(pos, nrm_b, lights, ambient).sum(-1)
    cov = uvm.coverage
    assert r.mode == "single" and r.ratio.shape == (n, n)
    np.testing.assert_array_equal(r.valid, cov & (e_a >= DARK_THRESHOLD))
    assert not r.valid[chart == 2].any() and r.valid[cov & (chart == 1)].all()
    assert np.all(r.ratio[~r.valid] == 1.0)
    np.testing.assert_allclose(r.ratio[r.valid], e_b[r.valid] / e_a[r.valid], rtol=1e-6)


def test_rgb_mode_masks_a_texel_dark_in_any_channel():
    """Under a light with almost no blue, the blue irradiance falls below the dark threshold
    across part of S1: those texels are invalid in "rgb" mode (ratio 1 in every channel),
    however bright their red is; elsewhere each channel's ratio is the oracle's."""
    from eri3d.core.ratio import DARK_THRESHOLD

    mesh, n = _two_squares(), 64
    tilt = np.array([0.2, 0.1, 1.0]) / np.linalg.norm([0.2, 0.1, 1.0])
    bent = TexturedMesh(mesh.vertices, mesh.faces, mesh.uv, np.r_[np.tile(tilt, (4, 1)), mesh.normals[4:]])
    uvm = uv_rasterize(mesh, n)
    lights = [PointLight((0.15, -0.1, 0.4), color=(1.0, 0.5, 0.004), intensity=0.3)]
    r = bake_ratio(mesh, bent, lights, uvm, mode="rgb")
    pos, nrm, chart = _oracle_points(n)
    nrm_b = np.where((chart == 1)[..., None], tilt, nrm)
    e_a = _oracle_irradiance(pos, nrm, lights, (0.0, 0.0, 0.0))
    e_b = _oracle_irradiance(pos, nrm_b, lights, (0.0, 0.0, 0.0))
    cov = uvm.coverage & (chart == 1)
    blue_dark = cov & (e_a[..., 2] < DARK_THRESHOLD) & (e_a[..., 0] >= DARK_THRESHOLD)
    assert r.ratio.shape == (n, n, 3) and 0.05 < blue_dark.sum() / cov.sum() < 0.95  # a mix on S1
    np.testing.assert_array_equal(r.valid, uvm.coverage & (e_a >= DARK_THRESHOLD).all(-1))
    assert np.all(r.ratio[~r.valid] == 1.0)
    np.testing.assert_allclose(r.ratio[r.valid], e_b[r.valid] / e_a[r.valid], rtol=1e-6)


def test_compiled_texture_lookup_is_the_numpy_bilinear_sample():
    """sample_texture (compiled) returns sample_bilinear's clamped values to the bit, inside,
    on and beyond the texture's edge, for RGB and grey textures."""
    from eri3d.meshes._sampling import sample_bilinear
    from eri3d.texture.sampling import sample_texture

    rng = np.random.default_rng(4)
    tex = rng.random((37, 53, 3)).astype(np.float32)
    uv = np.vstack([rng.uniform(-0.1, 1.1, (500, 2)), [[0, 0], [1, 1], [0.5 / 53, 1 - 0.5 / 37]]])
    np.testing.assert_array_equal(sample_texture(tex, uv), sample_bilinear(tex, uv))
    np.testing.assert_array_equal(
        sample_texture(tex[..., 1], uv.reshape(-1, 1, 2)), sample_bilinear(tex[..., 1], uv.reshape(-1, 1, 2))
    )
