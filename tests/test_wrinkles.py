"""Expression wrinkles: present only under their expressions, only inside their regions."""

import numpy as np
import pytest

from eri3d.faces import load_face_model
from eri3d.faces.regions import expression_region_mask
from eri3d.faces.wrinkles import wrinkle_region
from eri3d.geometry.camera import Camera, look_at
from eri3d.render import DirectionalLight, shared_renderer

FM = load_face_model()
LEVEL = 2


def _angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0)))


def _one_ring(mask, faces):
    """Vertices in ``mask`` or sharing a triangle with one."""
    hit = mask[faces].any(axis=1)
    out = mask.copy()
    out[faces[hit].ravel()] = True
    return out


def test_neutral_face_has_no_wrinkles():
    a = FM.mesh("tunde", "neutral", wrinkles=True)
    b = FM.mesh("tunde", "neutral", wrinkles=False)
    assert a.vertices.tobytes() == b.vertices.tobytes() and a.normals.tobytes() == b.normals.tobytes()


@pytest.mark.parametrize(
    "expression", ["smile", "sad", "frown", "raised_eyebrows", "thinking", "surprise", "frown_on_smile"]
)
def test_wrinkles_change_normals_only_inside_their_regions(expression):
    smooth = FM.mesh("margaret", expression, wrinkles=False, subdivisions=LEVEL)
    creased = FM.mesh("margaret", expression, wrinkles=True, subdivisions=LEVEL)
    topo = FM.level(LEVEL).topology
    inside_w = wrinkle_region(FM.canonical_positions(LEVEL), FM.expression_weights(expression))
    # a normal depends on the triangles around its vertex: allow the region's one-ring
    near = _one_ring(inside_w, topo.weld[topo.faces])[topo.weld]
    outside = np.linalg.norm(smooth.normals - creased.normals, axis=1)[~near]
    assert outside.max() < 1e-12  # bit-for-bit the smooth surface's normals
    change = _angle_deg(smooth.normals, creased.normals)[inside_w[topo.weld]]
    assert change.max() > 10.0  # degrees: real creases (measured 14 to 30)


def test_each_wrinkle_appears_only_with_its_driving_blendshapes():
    c = FM.canonical_positions(LEVEL)
    forehead = c[:, 1] > 0.065
    brows_up = wrinkle_region(c, {"browInnerUp": 1.0})
    smile = wrinkle_region(c, {"mouthSmileLeft": 1.0})
    assert brows_up.any() and not brows_up[c[:, 1] < 0.03].any()
    assert smile.any() and not smile[forehead].any()
    assert not smile[c[:, 0] < -0.005].any()  # mouthSmileLeft creases the subject's left only
    assert not wrinkle_region(c, {"jawOpen": 1.0}).any()


def test_wrinkle_depth_scales_with_blendshape_weight():
    full = FM.mesh("erik", {"browDownLeft": 1.0}, subdivisions=1)
    half = FM.mesh("erik", {"browDownLeft": 0.5}, subdivisions=1)
    smooth_full = FM.mesh("erik", {"browDownLeft": 1.0}, subdivisions=1, wrinkles=False)
    smooth_half = FM.mesh("erik", {"browDownLeft": 0.5}, subdivisions=1, wrinkles=False)
    d_full = np.linalg.norm(full.vertices - smooth_full.vertices, axis=1)
    d_half = np.linalg.norm(half.vertices - smooth_half.vertices, axis=1)
    assert d_full.max() > 0.0005
    np.testing.assert_allclose(d_half, 0.5 * d_full, atol=1e-9)


def test_region_mask_is_empty_for_neutral_and_on_skin_for_expressions():
    _, part = FM.texel_map(256)
    assert not expression_region_mask(load_face_model(), "neutral", 256).any()
    for name in ("smile", "thinking", "raised_eyebrows"):
        mask = expression_region_mask(load_face_model(), name, 256)
        assert mask.dtype == bool and mask.shape == (256, 256)
        assert 50 < mask.sum() and np.all(part[mask] == 0)


def test_wrinkles_are_visible_in_a_shaded_render():
    cam = Camera(256, 256, look_at((0.0, 0.05, 0.45), (0.0, 0.02, 0.0)), yfov=np.radians(24))
    light = [DirectionalLight(direction=(0.3, -0.8, -0.5))]
    r = shared_renderer(256, 256)
    for name in ("raised_eyebrows", "thinking", "smile"):
        a = r.render(FM.mesh("amara", name, wrinkles=True), cam, light, albedo=False)
        b = r.render(FM.mesh("amara", name, wrinkles=False), cam, light, albedo=False)
        both = a.mask & b.mask
        diff = np.abs(a.color - b.color)[both].max()
        assert diff > 0.08, f"{name}: wrinkles change shading by at most {diff:.3f}"
