"""Procedural skin albedo: seeded, in the UV layout, with tones, lips, brows and pores."""

import numpy as np
import pytest

from eri3d.errors import InputError
from eri3d.faces import load_face_model
from eri3d.faces.albedo import SKIN_TONES_SRGB, skin_albedo

FM = load_face_model()
SIZE = 256


def _texel(tex, uv):
    """Nearest texel of a UV point, texel centre ((1 - v) H - 0.5, u W - 0.5)."""
    h, w = tex.shape[:2]
    return tex[int(round((1 - uv[1]) * h - 0.5)), int(round(uv[0] * w - 0.5))]


def test_same_seed_same_bytes_other_seed_other_pores():
    a = skin_albedo("olive", seed=3, size=SIZE)
    assert a.tobytes() == skin_albedo("olive", seed=3, size=SIZE).tobytes()
    assert a.tobytes() != skin_albedo("olive", seed=4, size=SIZE).tobytes()


def test_albedo_is_linear_float32_in_unit_range():
    a = skin_albedo("light", seed=0, size=SIZE)
    assert a.dtype == np.float32 and a.shape == (SIZE, SIZE, 3)
    assert a.min() >= 0.0 and a.max() <= 1.0


def test_at_least_four_distinct_skin_tones():
    assert len(SKIN_TONES_SRGB) >= 4
    _, part = FM.texel_map(SIZE)
    means = [skin_albedo(t, seed=0, size=SIZE)[part == 0].mean(axis=0) for t in SKIN_TONES_SRGB]
    lum = sorted(m.mean() for m in means)
    assert all(b > 1.2 * a for a, b in zip(lum, lum[1:]))


def test_lips_are_redder_and_brows_darker_than_the_skin_around_them():
    tex = skin_albedo("medium", seed=0, size=1024)
    uv = FM.level(0).uv[FM.landmark_indices]
    names = list(FM.landmark_names)
    lip = _texel(tex, 0.5 * (uv[names.index("outer_lip_04")] + uv[names.index("inner_lip_3")]))
    cheek = _texel(tex, uv[names.index("jaw_05")] * 0.3 + uv[names.index("nose_base_1")] * 0.7)
    assert lip[0] / lip[1] > 1.3 * cheek[0] / cheek[1]
    brow = _texel(tex, uv[names.index("left_brow_3")])
    forehead = _texel(tex, uv[names.index("left_brow_3")] + np.array([0.0, 0.03]))
    assert brow.mean() < 0.5 * forehead.mean()


def test_reflectance_varies_at_small_scale():
    tex = skin_albedo("brown", seed=0, size=1024)
    p, part = FM.texel_map(1024)
    patch = (part == 0) & (np.abs(p[..., 0]) < 0.02) & (np.abs(p[..., 1] - 0.08) < 0.01) & (p[..., 2] > 0.06)
    lum = tex.mean(axis=2)
    rough = np.abs(lum - np.roll(lum, 1, axis=1))[patch & np.roll(patch, 1, axis=1)]
    assert patch.sum() > 500 and np.median(rough) / lum[patch].mean() > 0.005  # pores


def test_unknown_tone_lists_the_valid_ones():
    with pytest.raises(InputError, match="medium"):
        skin_albedo("green")
