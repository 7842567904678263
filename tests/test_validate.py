"""``eri3d validate``: every check of the paper's equations passes on the quick setting, and
every check fails when the maths it verifies is broken (a swapped light, albedo leaked into
the shading, a deliberately wrong ratio, a mis-converted camera).

The Mitsuba comparison needs the optional extra (``pip install 'eri3d[reference]'``); its
tests are skipped, with that reason, when Mitsuba is absent."""

import json
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.texture.bake import bake_ratio
from eri3d.validate import checks
from eri3d.validate import reference as ref
from eri3d.validate.checks import Context, Settings
from eri3d.validate.report import plot_png, results_json, results_table

pytestmark = pytest.mark.gl

OWN_TESTS = ("mitsuba", "blender")  # the independent renderers: optional extras, tested below and in test_blender.py
needs_mitsuba = pytest.mark.skipif(not ref.mitsuba_available(), reason=f"Mitsuba 3 not installed: {ref.INSTALL_HINT}")


@pytest.fixture(scope="module")
def ctx(renderer):
    return Context(Settings.quick(), renderer=renderer)


@pytest.fixture(scope="module")
def results(ctx):
    """Every check on the quick setting, run once for the module."""
    names = [n for n in checks.CHECKS if n not in OWN_TESTS]
    return {r.key: r for r in checks.run_checks(ctx, names)}


def failed(result, prefix):
    """The check failed, and precisely on the criterion starting with ``prefix``."""
    return result.passed is False and result.criterion(prefix).passed is False


# --- every check passes on the quick setting --------------------------------------------------------------


@pytest.mark.parametrize("name", [n for n in checks.CHECKS if n not in OWN_TESTS])
def test_check_passes_on_the_quick_setting(results, name):
    r = results[name]
    assert r.criteria and r.skipped is None
    bad = [(c.what, c.measured, c.op, c.limit) for c in r.criteria if c.passed is False]
    assert r.passed, bad
    assert all(np.isfinite(c.measured) for c in r.criteria if c.passed is not None)


def test_exact_checks_are_tight_not_loose(results):
    """The float tolerances are rounding bounds, and the measured figures reach the same order
    (a tolerance orders of magnitude above what is measured would hide a real error)."""
    eq5 = results["eq5_reflectance"].criterion("image space")
    assert eq5.limit == pytest.approx(2**-23, rel=1e-6) and eq5.measured > eq5.limit / 10
    assert results["eq1_lambert"].criterion("max |render").measured > 1e-7


# --- and fails when the maths is broken ---------------------------------------------------------------------


def test_eq1_fails_with_a_swapped_light(ctx):
    def swapped(mesh, scene, albedo=True):
        lights = list(scene.lights)
        if len(lights) > 1:  # the first two lights exchange their colours
            lights[0], lights[1] = replace(lights[0], color=lights[1].color), replace(lights[1], color=lights[0].color)
        return ctx.renderer.render(mesh, scene.camera, lights, ambient=scene.ambient, albedo=albedo).color

    assert failed(checks.check_lambert_analytic(ctx, render=swapped), "max |render")


def test_eq1_fails_without_the_inverse_square(ctx):
    def linear_falloff(mesh, scene, albedo=True):  # point lights at 1/d as if d were 1: wrong falloff
        from eri3d.render import PointLight

        lights = [
            replace(li, intensity=li.intensity * float(np.linalg.norm(li.position)))
            if isinstance(li, PointLight)
            else li
            for li in scene.lights
        ]
        return ctx.renderer.render(mesh, scene.camera, lights, ambient=scene.ambient, albedo=albedo).color

    assert failed(checks.check_lambert_analytic(ctx, render=linear_falloff), "max |render")


def _albedo_of(ctx, mesh, scene):
    return ctx.renderer.render(mesh, scene.camera, (), ambient=(1.0, 1.0, 1.0)).color


def test_eq5_fails_when_albedo_leaks_into_the_shading(ctx):
    def leaky(mesh, scene, albedo=True):  # an albedo-dependent additive term, as subsurface light would be
        c = ctx.render(mesh, scene, albedo=albedo).color
        return c + np.float32(0.01) * _albedo_of(ctx, mesh, scene) ** 2

    assert failed(checks.check_reflectance(ctx, render=leaky), "image space")


def wrong_ratio(neutral, expression, lights, uvmap, ambient):
    """A deliberately wrong ratio: 1% too strong."""
    return bake_ratio(neutral, expression, lights, uvmap, ambient=ambient).ratio * np.float32(1.01)


def test_eq8_fails_with_a_wrong_ratio(ctx):
    assert failed(checks.check_identities(ctx, ratio=wrong_ratio), "t=0")


def test_eq8_fails_when_the_ratio_ignores_the_shape(ctx):
    """R_B replaced by R_A whatever B is: the error no longer grows with the shape difference."""
    r = checks.check_identities(ctx, ratio=lambda n, e, li, uv, am: _same_as_a(ctx, e, li, uv, am))
    assert failed(r, "rank correlation")


def _same_as_a(ctx, expression, lights, uvmap, ambient):
    """R_A for every B (looked up by which expression B shows)."""
    s = ctx.settings
    for expr in s.expressions:
        if any(m is expression for k, m in ctx._meshes.items() if k[1] == expr):
            return bake_ratio(ctx.mesh(s.person_a), ctx.mesh(s.person_a, expr), lights, uvmap, ambient=ambient).ratio
    raise AssertionError("unknown expression mesh")


def test_pose_fails_with_a_wrong_ratio(ctx):
    assert failed(checks.check_pose(ctx, ratio=wrong_ratio), "texture space, yaw 0")


def test_colour_fails_with_a_swapped_light(ctx):
    """B' rendered with key and fill colours exchanged: the per-channel ERI no longer matches."""

    def swapped(scene):
        key, fill = scene.lights
        return replace(scene, lights=(replace(key, color=fill.color), replace(fill, color=key.color)))

    assert failed(checks.check_colour(ctx, truth_scene=swapped), "coloured lights: per-channel")


def test_colour_fails_when_one_light_is_tinted(ctx):
    """'One light colour' with the fill light slightly bluer: the channel ERIs differ."""
    base = checks.default_render(ctx)

    def tinted(mesh, scene, albedo=True):
        key, fill = scene.lights
        if np.allclose(key.color, fill.color):
            scene = replace(scene, lights=(key, replace(fill, color=fill.color * np.array([0.98, 1.0, 1.02]))))
        return base(mesh, scene, albedo)

    assert failed(checks.check_colour(ctx, render=tinted), "one light colour")


def test_light_changes_fail_when_scaling_is_not_uniform(ctx):
    """'Scaling' that scales only the key light is a change of the lighting, not of intensity."""

    def key_only(scene, k):
        key, *rest = scene.lights
        return replace(scene, lights=(replace(key, intensity=key.intensity * k), *rest))

    assert failed(checks.check_light_changes(ctx, scale=key_only), "intensity")


def test_shadows_fail_when_albedo_leaks_into_the_shading(ctx):
    from eri3d.validate.shadows import render_shadowed

    def leaky(mesh, scene, albedo=True):
        c = render_shadowed(ctx.renderer, mesh, scene, albedo=albedo).color
        return c + np.float32(0.01) * _albedo_of(ctx, mesh, scene) ** 2

    assert failed(checks.check_shadows(ctx, shadowed=leaky), "image space, shadowed")


def test_pbr_check_fails_when_the_renderer_is_lambert(ctx):
    """If 'PBR' were Lambert with 8-bit output, its departure would be the quantisation floor."""

    def lambert_8bit(mesh, scene, albedo=True):
        return checks.quantised_lambert(ctx.render(mesh, scene, albedo=albedo).color)

    assert failed(checks.check_pbr(ctx, render=lambert_8bit), "PBR albedo dependence")


# --- the pieces ---------------------------------------------------------------------------------------------


def test_pinned_mesh_keeps_points_and_takes_expression_normals(ctx):
    a, ap = ctx.mesh("erik"), ctx.mesh("erik", "smile")
    p = checks.pinned(a, ap)
    assert p.vertices is a.vertices and p.normals is ap.normals and p.uv is a.uv


def test_blend_identity_goes_from_a_to_c(ctx):
    model = ctx.model
    v0 = model.identity_vertices(checks.blend_identity("erik", "diego", 0.0))
    v1 = model.identity_vertices(checks.blend_identity("erik", "diego", 1.0))
    np.testing.assert_allclose(v0, model.identity_vertices("erik"), atol=1e-12)
    np.testing.assert_allclose(v1, model.identity_vertices("diego"), atol=1e-12)


def test_shadowed_render_darkens_only_occluded_pixels(ctx):
    from eri3d.validate.shadows import render_shadowed

    scene = checks.shadow_scene(ctx.scene)
    sh = render_shadowed(ctx.renderer, ctx.mesh("erik"), scene, albedo=False)
    occluded = ~sh.visibility.all(axis=0)
    assert occluded[sh.mask].mean() > 0.01
    assert np.all(sh.color <= sh.unshadowed + 1e-6)
    free = sh.mask & ~occluded
    np.testing.assert_allclose(sh.color[free], sh.unshadowed[free], rtol=4 * checks.ULP, atol=0)
    assert np.all(sh.color[sh.mask & occluded].sum(-1) < sh.unshadowed[sh.mask & occluded].sum(-1))


# --- Mitsuba -------------------------------------------------------------------------------------------------


@needs_mitsuba
def test_mitsuba_agrees_on_a_wrinkled_head_at_256px(ctx):
    r = checks.check_mitsuba(ctx)
    assert ctx.settings.mitsuba_size == 256 and ctx.settings.mitsuba_subdivisions == 2
    bad = [(c.what, c.measured, c.op, c.limit) for c in r.criteria if c.passed is False]
    assert r.passed, bad
    assert r.criterion("median").measured < 1e-3  # the target
    spps = [str(n) for n in ctx.settings.mitsuba_spp]
    p99 = [r.figures["box filter, per spp"][n]["ratio"]["p99"] for n in spps]
    assert p99 == sorted(p99, reverse=True)  # Monte Carlo noise: the tail falls with the sample count


@pytest.fixture(scope="module")
def small_ctx(renderer):
    return Context(
        replace(Settings.quick(), mitsuba_size=64, mitsuba_subdivisions=1, mitsuba_spp=(1, 4)), renderer=renderer
    )


@needs_mitsuba
def test_mitsuba_check_fails_with_a_mirrored_camera(small_ctx, monkeypatch):
    monkeypatch.setattr(ref, "GL_FROM_MITSUBA", np.diag([1.0, 1.0, -1.0, 1.0]))  # forgets the x flip
    assert failed(checks.check_mitsuba(small_ctx), "median")


@needs_mitsuba
def test_mitsuba_check_fails_without_the_pi_of_the_diffuse_bsdf(small_ctx, monkeypatch):
    """Radiance instead of irradiance (ratios unchanged): the fitted scale is pi, not 1."""
    real = ref.render_reference
    monkeypatch.setattr(ref, "render_reference", lambda *a, **k: real(*a, **k) / np.float32(np.pi))
    r = checks.check_mitsuba(small_ctx)
    assert failed(r, "fitted global scale")
    assert r.criterion("fitted global scale").measured == pytest.approx(np.pi - 1, abs=0.01)


@needs_mitsuba
def test_mitsuba_pixel_centres_reproject_onto_eri3d_pixels():
    """Mitsuba's hit point at each pixel centre projects (eri3d Camera.project) onto that pixel."""
    from eri3d.geometry.camera import Camera, look_at
    from eri3d.validate.analytic import radial_sphere

    cam = Camera(64, 48, pose=look_at((0.7, -0.4, 3.0), (0.1, 0.05, 0.0)), yfov=0.6)
    mesh = radial_sphere(cam, centre=(0.45, 0.3, -0.2), radius=0.3, subdivisions=3).mesh
    p = ref.render_passes(mesh, cam)
    rows, cols = np.nonzero(p["hit"])
    xy, _ = cam.project(p["position"][rows, cols])
    assert len(rows) > 100
    assert np.abs(xy - np.c_[cols, rows]).max() < 1e-3


def test_reference_absent_says_how_to_install(ctx, monkeypatch):
    monkeypatch.setattr(ref, "mitsuba_available", lambda: False)
    r = checks.check_mitsuba(ctx)
    assert r.status == "skipped" and "pip install 'eri3d[reference]'" in r.skipped


# --- report and command line --------------------------------------------------------------------------------


def test_report_json_table_and_plots(results):
    rs = list(results.values())
    doc = json.loads(results_json(rs, settings=Settings.quick()))
    assert [c["key"] for c in doc["checks"]] == [r.key for r in rs]
    assert all(c["status"] == "pass" for c in doc["checks"])
    assert results_table(rs).row_count == sum(len(r.criteria) for r in rs)
    specs = [spec for r in rs for spec in r.plots]
    assert {"fig13_pose", "sec32_light_direction", "pbr_departure"} <= {s.name for s in specs}
    png = plot_png(specs[0])
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_validate_writes_json_and_plots(tmp_path):
    from eri3d.app.cli import app

    out = tmp_path / "v"
    res = CliRunner().invoke(
        app, ["validate", "--quick", "--only", "eq1_lambert", "--only", "fig13_pose", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "validation.json").read_text())
    assert [c["key"] for c in doc["checks"]] == ["eq1_lambert", "fig13_pose"]
    assert doc["checks"][1]["plot_files"] == ["fig13_pose.png"]
    assert (out / "fig13_pose.png").read_bytes()[:4] == b"\x89PNG" and "2 passed, 0 failed" in res.output


def test_cli_validate_exit_status_1_when_a_check_fails(tmp_path, monkeypatch):
    from eri3d.app.cli import app

    real = checks.CHECKS["eq1_lambert"]

    def broken(ctx):
        r = real(ctx)
        r.criteria[0].measured = 1.0
        return r

    monkeypatch.setitem(checks.CHECKS, "eq1_lambert", broken)
    res = CliRunner().invoke(app, ["validate", "--quick", "--only", "eq1_lambert", "--out", str(tmp_path / "v")])
    assert res.exit_code == 1 and "1 failed" in res.output


def test_cli_validate_rejects_an_unknown_check(tmp_path):
    from eri3d.app.cli import app

    res = CliRunner().invoke(app, ["validate", "--only", "eq99", "--out", str(tmp_path / "v")])
    assert res.exit_code == 2 and "unknown check 'eq99'" in res.output


# --- every criterion has a hook, and fails when the maths breaks on part of the image only -----------------
#
# A check that takes a max (or a min) over pixels, texels, expressions, yaws or angles must be
# tested with a breakage on part of its data: a global breakage cannot tell max from median.
# These run on a tiny setting (64 px, 128 texels), where every check passes unbroken.

PATCH = (slice(28, 32), slice(28, 32))  # 16 pixels of a 64 px render, on the face


@pytest.fixture(scope="module")
def tiny(renderer):
    return Context(replace(Settings.quick(), size=64, texture_size=128, random_textures=1), renderer=renderer)


@pytest.mark.parametrize("name", [n for n in checks.CHECKS if n not in OWN_TESTS])
def test_every_check_passes_unbroken_on_the_tiny_setting(tiny, name):
    r = checks.CHECKS[name](tiny)
    assert r.passed, [(c.what, c.measured, c.op, c.limit) for c in r.criteria if c.passed is False]


def _patched(img, factor=1.0 + 1e-3, channel=slice(None)):
    out = np.array(img, np.float32, copy=True)
    out[PATCH + (channel,)] *= np.float32(factor)
    return out


def _some_texels(e, k=16):
    """(rows, cols) of ``k`` lit texels of an irradiance map."""
    rows, cols = np.nonzero(e.sum(-1) > 0.05)
    pick = np.linspace(0, len(rows) - 1, k).astype(int)
    return rows[pick], cols[pick]


def _expr_of(ctx, mesh):
    """The expression a cached mesh of ``ctx`` shows (None when it is not one of them)."""
    return next((k[1] for k, m in ctx._meshes.items() if m is mesh), None)


def _is_pinned(ctx, mesh):
    """A pinned mesh (neutral points, expression normals) or an expression mesh."""
    return any(mesh.normals is m.normals for k, m in ctx._meshes.items() if k[1] != "neutral")


def test_eq1_fails_when_a_few_pixels_are_wrong(tiny):
    def patched(mesh, scene, albedo=True):
        img = tiny.renderer.render(mesh, scene.camera, scene.lights, ambient=scene.ambient, albedo=albedo).color
        return _patched(img)

    assert failed(checks.check_lambert_analytic(tiny, render=patched), "max |render")


def test_eq5_image_fails_when_albedo_leaks_into_a_few_pixels(tiny):
    base = checks.default_render(tiny)

    def leaky(mesh, scene, albedo=True):
        img = base(mesh, scene, albedo)
        if _is_pinned(tiny, mesh) and mesh.texture is not tiny.ones:
            img = img.copy()
            img[PATCH] += np.float32(0.01) * _albedo_of(tiny, mesh, scene)[PATCH] ** 2
        return img

    assert failed(checks.check_reflectance(tiny, render=leaky), "image space")


def test_eq5_texture_fails_when_albedo_leaks_into_a_few_texels(tiny):
    def leaky(rho, e):
        t = (rho * e).astype(np.float32)
        rows, cols = _some_texels(e)
        t[rows, cols] += np.float32(1e-3) * rho[rows, cols] ** 2
        return t

    assert failed(checks.check_reflectance(tiny, appearance=leaky), "texture space")


def _true_ratio(neutral, expression, lights, uvmap, ambient):
    return bake_ratio(neutral, expression, lights, uvmap, ambient=ambient).ratio


def _shape_mm(ctx, mesh):
    a = ctx.mesh(ctx.settings.person_a)
    return float(np.sqrt(np.mean(np.sum((mesh.vertices - a.vertices) ** 2, axis=1))) * 1000)


def test_eq8_t0_fails_when_one_expression_is_wrong(tiny):
    """B = A for one expression only: the worst expression must count, not the typical one."""

    def one_wrong(neutral, expression, lights, uvmap, ambient):
        r = _true_ratio(neutral, expression, lights, uvmap, ambient)
        return r * np.float32(1.01) if _expr_of(tiny, expression) == "frown" and _shape_mm(tiny, neutral) == 0 else r

    assert failed(checks.check_identities(tiny, ratio=one_wrong), "t=0")


def test_eq8_rank_fails_when_one_expression_shrinks_with_the_shape_difference(tiny):
    """For one expression R_B drifts away from R_A the *less* B differs from A: its error
    falls with the shape difference (rank -1) while the other's rises (rank +1)."""
    s = tiny.settings
    far = _shape_mm(tiny, tiny.mesh(checks.blend_identity(s.person_a, s.person_c, 1.0)))
    r_a = {e: _true_ratio(tiny.mesh(s.person_a), tiny.mesh(s.person_a, e), tiny.scene.lights, tiny.uvmap,
                          tiny.scene.ambient) for e in s.expressions}  # fmt: skip

    def shrinking(neutral, expression, lights, uvmap, ambient):
        r = _true_ratio(neutral, expression, lights, uvmap, ambient)
        expr = _expr_of(tiny, expression)
        if expr != "frown":
            return r
        return r_a[expr] + np.float32(0.05 * (1.0 + far - _shape_mm(tiny, neutral)) / (1.0 + far))

    assert failed(checks.check_identities(tiny, ratio=shrinking), "rank correlation")


def test_eq8_t1_fails_when_one_expression_is_no_better_than_no_ratio(tiny):
    s = tiny.settings
    far = _shape_mm(tiny, tiny.mesh(checks.blend_identity(s.person_a, s.person_c, 1.0)))

    def mirrored_at_1(neutral, expression, lights, uvmap, ambient):
        r = _true_ratio(neutral, expression, lights, uvmap, ambient)
        at_1 = abs(_shape_mm(tiny, neutral) - far) < 1e-6
        return (np.float32(2) - r) if at_1 and _expr_of(tiny, expression) == "frown" else r

    assert failed(checks.check_identities(tiny, ratio=mirrored_at_1), "t=1")


def _yaw_of(ctx, mesh) -> float:
    """Degrees ``mesh`` is turned about the vertical relative to person A's neutral mesh."""
    from eri3d.validate.groundtruth import Person

    a = ctx.studio.mesh(Person(ctx.settings.person_a), "neutral")
    x0, z0, x1, z1 = a.vertices[:, 0], a.vertices[:, 2], mesh.vertices[:, 0], mesh.vertices[:, 2]
    return float(np.degrees(np.arctan2(np.sum(z0 * x1 - x0 * z1), np.sum(x0 * x1 + z0 * z1))))


def test_pose_rebaked_fails_when_the_rebake_is_wrong_at_one_yaw(tiny):
    middle = tiny.settings.yaws[1]

    def wrong_at_middle(neutral, expression, lights, uvmap, ambient):
        r = _true_ratio(neutral, expression, lights, uvmap, ambient)
        return r * np.float32(1.001) if abs(_yaw_of(tiny, neutral) - middle) < 0.1 else r

    assert failed(checks.check_pose(tiny, ratio=wrong_at_middle), "texture space, re-baked")


def test_pose_limitation_fails_when_the_head_turns_without_its_shading(tiny):
    """B's textures baked as if B were not turned: the fixed-light ERI no longer errs more with yaw."""
    from eri3d.texture.bake import bake_irradiance

    def unturned(mesh, uvmap, lights, ambient, shadows=False):
        rot = checks.rotation_y(-_yaw_of(tiny, mesh))
        back = replace(mesh, vertices=mesh.vertices @ rot.T, normals=mesh.normals @ rot.T)
        return bake_irradiance(back, uvmap, lights, ambient, shadows=shadows)

    assert failed(checks.check_pose(tiny, irradiance=unturned), "texture space, ERI baked under A's pose")


def test_pose_image_gain_fails_when_the_mapping_drops_the_ratio(tiny):
    from eri3d.image.mapping import map_expression

    def warp_only(*args):
        m = map_expression(*args, **checks.MAPPING)
        return replace(m, b_prime=m.b_geometric)

    assert failed(checks.check_pose(tiny, mapping=warp_only), "image space: rank correlation of the ERI's gain")


def test_pose_image_error_ratio_fails_when_yaw_0_is_the_worst(tiny):
    from eri3d.image.mapping import map_expression

    def bad_at_0(a, ap, b, *points):
        m = map_expression(a, ap, b, *points, **checks.MAPPING)
        return replace(m, b_prime=np.zeros_like(m.b_prime)) if np.array_equal(a, b) else m

    assert failed(checks.check_pose(tiny, mapping=bad_at_0), "image space, yaw")


def _one_colour(scene):
    return all(np.allclose(li.color, scene.lights[0].color) for li in scene.lights)


def test_colour_one_light_fails_when_a_few_pixels_differ_per_channel(tiny):
    base = checks.default_render(tiny)

    def patched(mesh, scene, albedo=True):
        img = base(mesh, scene, albedo)
        return _patched(img, channel=0) if _one_colour(scene) and _is_pinned(tiny, mesh) else img

    assert failed(checks.check_colour(tiny, render=patched), "one light colour")


def test_colour_coloured_fails_when_the_renderer_is_grey(tiny):
    base = checks.default_render(tiny)

    def grey(mesh, scene, albedo=True):
        img = base(mesh, scene, albedo)
        return np.repeat(img.mean(-1, keepdims=True), 3, axis=-1).astype(np.float32)

    assert failed(checks.check_colour(tiny, render=grey), "coloured lights: p90")


def test_colour_per_channel_fails_when_a_few_truth_pixels_differ(tiny):
    base = checks.default_render(tiny)
    rho_b = tiny.albedo("dark", seed=7)

    def patched(mesh, scene, albedo=True):
        img = base(mesh, scene, albedo)
        return _patched(img) if mesh.texture is rho_b and _is_pinned(tiny, mesh) else img

    assert failed(checks.check_colour(tiny, render=patched), "coloured lights: per-channel")


def test_light_scaling_fails_when_a_few_pixels_do_not_scale(tiny):
    base = checks.default_render(tiny)

    def patched(mesh, scene, albedo=True):
        img = base(mesh, scene, albedo)
        return _patched(img) if scene is not tiny.scene and _is_pinned(tiny, mesh) else img

    assert failed(checks.check_light_changes(tiny, render=patched), "intensity")


def test_light_turn_fails_when_one_angle_does_not_turn_the_light(tiny):
    middle = tiny.settings.light_angles[1]

    def stuck(scene, deg):
        return scene if deg == middle else checks.turn_key(scene, deg)

    assert failed(checks.check_light_changes(tiny, turn=stuck), "key turned")


def test_shadows_fail_when_nothing_is_occluded(tiny):
    r = checks.check_shadows(tiny, occluded=lambda mesh, scene: np.zeros((64, 64), bool))
    assert failed(r, "shadows occur")


def test_shadows_image_fails_when_albedo_leaks_into_a_few_pixels(tiny):
    from eri3d.validate.shadows import render_shadowed

    def leaky(mesh, scene, albedo=True):
        img = render_shadowed(tiny.renderer, mesh, scene, albedo=albedo).color
        if _is_pinned(tiny, mesh) and mesh.texture is not tiny.ones:
            img = img.copy()
            img[PATCH] += np.float32(0.01) * _albedo_of(tiny, mesh, scene)[PATCH] ** 2
        return img

    assert failed(checks.check_shadows(tiny, shadowed=leaky), "image space, shadowed")


def test_shadows_texture_fails_when_albedo_leaks_into_a_few_texels(tiny):
    def leaky(rho, e):
        t = (rho * e).astype(np.float32)
        rows, cols = _some_texels(e)
        t[rows, cols] += np.float32(1e-3) * rho[rows, cols] ** 2
        return t

    assert failed(checks.check_shadows(tiny, appearance=leaky), "texture space, shadowed")


def test_shadows_across_identities_fail_when_the_bakes_ignore_shadows(tiny):
    from eri3d.texture.bake import bake_irradiance

    def unshadowed(mesh, uvmap, lights, ambient, shadows=False):
        return bake_irradiance(mesh, uvmap, lights, ambient, shadows=False)

    assert failed(checks.check_shadows(tiny, irradiance=unshadowed), "expression changes R")


def test_pbr_fails_when_one_expression_renders_as_lambert(tiny):
    """The least expression counts: PBR departing from Eq. 5 on one expression is not enough."""
    frown = tiny.mesh(tiny.settings.person_a, "frown")
    state = {"lambert": False}  # the expression's pinned mesh is rendered first, then the neutral one

    def half_lambert(mesh, scene, albedo=True):
        if _is_pinned(tiny, mesh):
            state["lambert"] = mesh.normals is frown.normals
        if state["lambert"]:
            return checks.quantised_lambert(tiny.render(mesh, scene, albedo=albedo).color)
        return tiny.render(mesh, scene, albedo=albedo, shading="pbr").linear

    assert failed(checks.check_pbr(tiny, render=half_lambert), "PBR albedo dependence")


@needs_mitsuba
def test_mitsuba_check_fails_when_more_samples_do_not_lower_the_noise(small_ctx):
    from types import SimpleNamespace

    def one_spp(*args, spp=1, seed=0, **kwargs):
        return ref.render_reference(*args, spp=min(spp, 1), seed=1, **kwargs)

    fake = SimpleNamespace(**{k: getattr(ref, k) for k in dir(ref) if not k.startswith("__")})
    fake.render_reference = one_spp
    assert failed(checks.check_mitsuba(small_ctx, reference=fake), "p99 falls")


def test_cli_validate_exits_1_when_any_check_fails_not_only_all(tmp_path, monkeypatch):
    from eri3d.app.cli import app
    from eri3d.validate.checks import CheckResult, Criterion

    def fake(key, ok):
        return lambda ctx: CheckResult(key, key, "x", [Criterion("c", 0.0 if ok else 1.0, "<=", 0.5, "r")])

    for key, ok in (("eq1_lambert", True), ("eq5_reflectance", False)):
        monkeypatch.setitem(checks.CHECKS, key, fake(key, ok))
    args = ["validate", "--quick", "--only", "eq1_lambert", "--only", "eq5_reflectance", "--out", str(tmp_path / "v")]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 1 and "1 passed, 1 failed" in res.output
    monkeypatch.setitem(checks.CHECKS, "eq5_reflectance", fake("eq5_reflectance", True))
    assert CliRunner().invoke(app, args).exit_code == 0


def test_plots_and_info_lines_are_typed_and_keep_the_json_records():
    """Plot checks its series against its x (or groups); Info makes no claim (passed None)
    and a Criterion no longer takes op "info"; both write validation.json's records."""
    from eri3d.validate.checks import CheckResult, Criterion, Info, Plot

    with pytest.raises(ValueError, match="3 values for 2 points"):
        Plot(name="p", title="t", ylabel="y", x=[0, 1], lines={"median": [1, 2, 3]})
    with pytest.raises(ValueError, match="one of them"):
        Plot(name="p", title="t", ylabel="y", x=[0], lines={"a": [1]}, groups=["g"], bars={"b": [1]})
    with pytest.raises(ValueError, match="op 'info'"):
        Criterion("c", 1.0, "info", 0.0, "r")
    line = Plot(name="p", title="t", xlabel="x", ylabel="y", x=[1, 2], lines={"a": [3, 4]}, logx=True, logy=True)
    assert line.as_dict() == {
        "name": "p", "title": "t", "xlabel": "x", "ylabel": "y", "x": [1, 2], "lines": {"a": [3, 4]},
        "logx": True, "logy": True,
    }  # fmt: skip
    bars = Plot(name="b", title="t", ylabel="y", groups=["g", "h"], bars={"a": [1, 2]})
    assert bars.kind == "bars" and list(bars.as_dict()) == ["name", "kind", "title", "ylabel", "groups", "bars"]
    info = Info("reported", float("nan"), "no claim")
    assert info.passed is None
    assert info.as_dict() == {
        "what": "reported", "measured": info.measured, "op": "info", "limit": 0.0, "reason": "no claim",
        "passed": None,
    }  # fmt: skip
    res = CheckResult("k", "k", "x", [Criterion("c", 0.1, "<=", 0.5, "r"), info])
    assert res.passed is True and res.criterion("rep") is info
    res.criteria.append(Criterion("d", float("nan"), "<=", 0.5, "r"))
    assert res.passed is False
