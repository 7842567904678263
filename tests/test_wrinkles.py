"""Expression wrinkles: present only under their expressions, only inside their regions, on
skin only, deep enough to carry the paper's claim (the ERI carries the creases) for every
preset, and deeper with age."""

import numpy as np
import pytest

from eri3d.faces import load_face_model
from eri3d.faces.presets import EXPRESSIONS
from eri3d.faces.regions import expression_region_mask, region_vertices
from eri3d.faces.wrinkles import CLEARANCE, CREASES, DIMPLES, age_scales, wrinkle_displacement, wrinkle_region
from eri3d.geometry.camera import Camera, look_at
from eri3d.render import DEFAULT_AMBIENT, DEFAULT_LIGHTS, DirectionalLight, shared_renderer

FM = load_face_model()
LEVEL = 2
PRESETS = [name for name in EXPRESSIONS if name != "neutral"]
NON_SKIN = ("mouth_cavity", "teeth", "tongue", "eye_left", "eye_right")


def _angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0)))


def _one_ring(mask, faces):
    """Vertices in ``mask`` or sharing a triangle with one."""
    hit = mask[faces].any(axis=1)
    out = mask.copy()
    out[faces[hit].ravel()] = True
    return out


def _irradiance(normals):
    """Lambert irradiance (V,) per vertex under the demo's white lights and ambient (Eq. 1)."""
    e = np.full(len(normals), float(np.mean(DEFAULT_AMBIENT)))
    for light in DEFAULT_LIGHTS:
        assert isinstance(light, DirectionalLight)
        e += light.intensity * float(np.mean(light.color)) * np.clip(normals @ -light.direction, 0.0, None)
    return e


def crease_p95(identity, expression, subdivisions=LEVEL):
    """p95 over the expression's region of |R - 1|, R = wrinkled / smooth shading per vertex."""
    creased = FM.mesh(identity, expression, wrinkles=True, subdivisions=subdivisions)
    smooth = FM.mesh(identity, expression, wrinkles=False, subdivisions=subdivisions)
    ratio = _irradiance(creased.normals) / _irradiance(smooth.normals)
    inside = region_vertices(FM, expression, subdivisions)
    return float(np.percentile(np.abs(ratio - 1.0)[inside], 95))


def test_neutral_face_has_no_wrinkles():
    for identity in ("tunde", "margaret", "default"):
        a = FM.mesh(identity, "neutral", wrinkles=True)
        b = FM.mesh(identity, "neutral", wrinkles=False)
        assert a.vertices.tobytes() == b.vertices.tobytes() and a.normals.tobytes() == b.normals.tobytes()
    c, part = FM.canonical_positions(LEVEL), FM.welded_part(LEVEL)
    assert not wrinkle_displacement(c, {}, part, age=1.0).any()
    assert not wrinkle_displacement(c, {"jawOpen": 1.0, "eyeBlinkLeft": 1.0}, part, age=1.0).any()


@pytest.mark.parametrize("expression", PRESETS)
def test_wrinkles_change_the_surface_only_inside_their_regions(expression):
    smooth = FM.mesh("margaret", expression, wrinkles=False, subdivisions=LEVEL)
    creased = FM.mesh("margaret", expression, wrinkles=True, subdivisions=LEVEL)
    topo = FM.level(LEVEL).topology
    inside_w = wrinkle_region(FM.canonical_positions(LEVEL), FM.expression_weights(expression))
    inside = inside_w[topo.weld]
    assert creased.vertices[~inside].tobytes() == smooth.vertices[~inside].tobytes()  # exactly zero outside
    # a normal depends on the triangles around its vertex: allow the region's one-ring
    near = _one_ring(inside_w, topo.weld[topo.faces])[topo.weld]
    outside = np.linalg.norm(smooth.normals - creased.normals, axis=1)[~near]
    assert outside.max() < 1e-12  # bit-for-bit the smooth surface's normals
    change = _angle_deg(smooth.normals, creased.normals)[inside]
    assert change.max() > 15.0  # degrees: real creases


@pytest.mark.parametrize("expression", [*PRESETS, tuple(PRESETS)])
def test_wrinkles_never_move_eyes_mouth_cavity_teeth_or_tongue(expression):
    """Only skin creases, and skin within 2 mm of what it covers stays put: no eye, mouth
    cavity, tooth or tongue vertex moves or changes its normal, whatever the expression."""
    expr = list(expression) if isinstance(expression, tuple) else expression
    lv = FM.level(LEVEL)
    other = np.isin(lv.part, [FM.part_names.index(n) for n in NON_SKIN])
    assert other.sum() > 1000
    for identity in ("margaret", "amara"):  # the oldest (deepest creases) and a young one
        smooth = FM.mesh(identity, expr, wrinkles=False, subdivisions=LEVEL)
        creased = FM.mesh(identity, expr, wrinkles=True, subdivisions=LEVEL)
        assert creased.vertices[other].tobytes() == smooth.vertices[other].tobytes()
        assert creased.normals[other].tobytes() == smooth.normals[other].tobytes()
    # and the height field itself is zero on every non-skin vertex and near them
    c, part = FM.canonical_positions(LEVEL), FM.welded_part(LEVEL)
    h = wrinkle_displacement(c, FM.expression_weights(expr), part, age=1.0)
    assert not h[part != 0].any()
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(c[part != 0]).query(c[part == 0])
    assert not h[part == 0][dist < CLEARANCE[0]].any()


def test_each_wrinkle_appears_only_with_its_driving_blendshapes():
    c = FM.canonical_positions(LEVEL)
    forehead = c[:, 1] > 0.065
    brows_up = wrinkle_region(c, {"browInnerUp": 1.0})
    smile = wrinkle_region(c, {"mouthSmileLeft": 1.0})
    assert brows_up.any() and not brows_up[c[:, 1] < 0.04].any()
    assert smile.any() and not smile[forehead].any()
    assert not smile[c[:, 0] < -0.005].any()  # mouthSmileLeft creases the subject's left only
    chin = wrinkle_region(c, {"mouthShrugLower": 1.0})
    assert chin.any() and not chin[c[:, 1] > -0.04].any()
    assert not wrinkle_region(c, {"jawOpen": 1.0}).any()
    # the corrugator obliques of grief need the inner brows raised and drawn down together
    grief = wrinkle_displacement(c, {"browInnerUp": 0.9, "browDownLeft": 0.35}, FM.welded_part(LEVEL))
    raised = wrinkle_displacement(c, {"browInnerUp": 0.9}, FM.welded_part(LEVEL))
    between_brows = (np.abs(c[:, 0]) < 0.012) & (c[:, 1] > 0.032) & (c[:, 1] < 0.048) & (c[:, 2] > 0.07)
    assert np.abs(grief[between_brows]).max() > 3 * np.abs(raised[between_brows]).max()


def test_wrinkle_depth_scales_with_blendshape_weight():
    full = FM.mesh("erik", {"browOuterUpLeft": 1.0}, subdivisions=1)
    half = FM.mesh("erik", {"browOuterUpLeft": 0.5}, subdivisions=1)
    smooth_full = FM.mesh("erik", {"browOuterUpLeft": 1.0}, subdivisions=1, wrinkles=False)
    smooth_half = FM.mesh("erik", {"browOuterUpLeft": 0.5}, subdivisions=1, wrinkles=False)
    d_full = np.linalg.norm(full.vertices - smooth_full.vertices, axis=1)
    d_half = np.linalg.norm(half.vertices - smooth_half.vertices, axis=1)
    assert d_full.max() > 0.001
    np.testing.assert_allclose(d_half, 0.5 * d_full, atol=1e-9)


def test_wrinkles_deepen_and_widen_with_age():
    """The law of :func:`age_scales`: depth x (1 + t), width x (1 + 0.3 t), t = (age - 0.5) / 0.5."""
    assert age_scales(0.5) == (1.0, 1.0) and age_scales(1.0) == pytest.approx((2.0, 1.3))
    c, part = FM.canonical_positions(LEVEL), FM.welded_part(LEVEL)
    weights = FM.expression_weights("raised_eyebrows")
    young = wrinkle_displacement(c, weights, part, age=0.5)
    old = wrinkle_displacement(c, weights, part, age=1.0)
    assert young.min() < -0.001  # metres: the deepest crease
    assert old.min() / young.min() == pytest.approx(2.0, rel=0.05)
    # wider: more of the forehead lies deeper than half the deepest crease
    assert (old < 0.5 * old.min()).sum() > 1.15 * (young < 0.5 * young.min()).sum()
    # through the model: the same head at an older age creases more, in every preset
    spec = {"macros": {"gender": 0.8, "age": 0.5}}
    older = {"macros": {"gender": 0.8, "age": 0.9}}
    assert FM.identity_age(spec) == 0.5 and FM.identity_age(older) == 0.9 and FM.identity_age("default") == 0.5
    for expression in ("sad", "thinking"):
        assert crease_p95(older, expression) > 1.3 * crease_p95(spec, expression)


@pytest.mark.parametrize("expression", PRESETS)
@pytest.mark.parametrize("identity", ["default", "erik", "diego"])
def test_every_preset_creases_its_region(identity, expression):
    """Under the demo's lights, the shading ratio of the wrinkled over the smooth face
    departs from 1 by at least 0.12 on the 5 % most creased vertices of the expression's
    region (measured 0.134 to 0.307 at the default age 0.5, erik 0.5 and diego 0.7)."""
    assert crease_p95(identity, expression) >= 0.12


def test_creases_are_wide_enough_for_a_512_px_render():
    """At 512 px the face is about 300 px wide (0.5 mm per pixel): every crease is at
    least 1.5 mm wide at half depth (3 px), and at least as wide as the level-2 mesh's
    edges where it lies, so the mesh samples it."""
    c = FM.canonical_positions(LEVEL)
    lv = FM.level(LEVEL)
    faces = lv.topology.weld[lv.topology.faces]
    mid = c[faces].mean(axis=1)
    edge = np.linalg.norm(c[faces[:, 0]] - c[faces[:, 1]], axis=1)
    front = mid[:, 2] > 0.03
    for family, creases in CREASES.items():
        for crease in creases:
            fwhm = 2 * np.sqrt(np.log(2)) * crease.width
            assert fwhm >= 0.0015, (family, fwhm)
            pts = np.asarray(crease.points)
            near = front & (np.linalg.norm(mid[:, None, :2] - pts[None, ::4], axis=2).min(axis=1) < 0.003)
            assert fwhm >= 0.9 * np.median(edge[near]), (family, fwhm, np.median(edge[near]))
    assert len(DIMPLES) > 10


def test_region_mask_is_empty_for_neutral_and_on_skin_for_expressions():
    _, part = FM.texel_map(256)
    assert not expression_region_mask(load_face_model(), "neutral", 256).any()
    for name in PRESETS:
        mask = expression_region_mask(load_face_model(), name, 256)
        assert mask.dtype == bool and mask.shape == (256, 256)
        assert 50 < mask.sum() and np.all(part[mask] == 0)


def test_thinking_is_asymmetric():
    """The thinking preset creases one side more: the left brow drawn down (glabella),
    the right one raised (forehead), the left eye narrowed (crow's feet, lower lid)."""
    c, part = FM.canonical_positions(LEVEL), FM.welded_part(LEVEL)
    h = wrinkle_displacement(c, FM.expression_weights("thinking"), part)
    x, y = c[:, 0], c[:, 1]
    eye = (np.abs(x) > 0.02) & (np.abs(x) < 0.065) & (y > -0.005) & (y < 0.04)
    assert np.abs(h[eye & (x > 0)]).sum() > 5 * np.abs(h[eye & (x < 0)]).sum()
    brow = (y > 0.065) & (np.abs(x) > 0.03)
    assert np.abs(h[brow & (x < 0)]).sum() > 5 * np.abs(h[brow & (x > 0)]).sum()


@pytest.mark.gl
@pytest.mark.parametrize("expression", PRESETS)
def test_wrinkles_are_visible_in_a_shaded_render(expression):
    cam = Camera(256, 256, look_at((0.0, 0.05, 0.45), (0.0, 0.02, 0.0)), yfov=np.radians(24))
    light = [DirectionalLight(direction=(0.3, -0.8, -0.5))]
    r = shared_renderer(256, 256)
    a = r.render(FM.mesh("amara", expression, wrinkles=True), cam, light, albedo=False)
    b = r.render(FM.mesh("amara", expression, wrinkles=False), cam, light, albedo=False)
    both = a.mask & b.mask
    diff = np.abs(a.color - b.color)[both].max()
    assert diff > 0.08, f"{expression}: wrinkles change shading by at most {diff:.3f}"


@pytest.mark.parametrize("age", [0.5, 0.8])
def test_cached_wrinkle_terms_give_the_direct_heights_and_regions_to_the_bit(age):
    """FaceModel keeps the weight-independent part of the wrinkles (windows, clearance,
    profiles); per expression only the drives change, and the heights and regions equal
    those computed from scratch, for every preset and a mix of all blendshapes."""
    canonical, part = FM.canonical_positions(1), FM.welded_part(1)
    terms = FM.wrinkle_terms(1, age)
    mixes = [FM.expression_weights(e) for e in EXPRESSIONS] + [dict.fromkeys(FM.blendshape_names, 0.35)]
    for weights in mixes:
        np.testing.assert_array_equal(terms.displacement(weights), wrinkle_displacement(canonical, weights, part, age))
        np.testing.assert_array_equal(terms.region(weights), wrinkle_region(canonical, weights))
    assert FM.wrinkle_terms(1, age) is terms
