"""The ERI's claims (Eqs. 4, 5, 10; Sections 3.1, 3.2) on synthetic Lambertian arrays."""

import numpy as np
import pytest

from eri3d.core.color import luma, rgb_to_yuv
from eri3d.core.ratio import (
    ExpressionRatio,
    apply_ratio,
    compose_ratios,
    expression_ratio,
    ratio_to_display,
    scale_ratio,
)
from eri3d.errors import InputError

RTOL = 1e-5  # float32 arithmetic on values of order 1: a few ulps


def normals(height):
    """Unit normals (H, W, 3) of a height field z(x, y), +Z towards the viewer."""
    gy, gx = np.gradient(height)
    n = np.dstack([-gx, -gy, np.ones_like(height)])
    return n / np.linalg.norm(n, axis=2, keepdims=True)


def shading(n, lights):
    """Lambert (Eq. 1 without rho): sum_i I_i max(n . l_i, 0); lights = [(dir, rgb)]."""
    out = np.zeros(n.shape[:2] + (3,))
    for direction, rgb in lights:
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        out += np.maximum(n @ d, 0.0)[..., None] * np.asarray(rgb, float)
    return out


def faces(size=64):
    """Height fields of a neutral dome and the same dome with creases (the expression)."""
    y, x = np.mgrid[0:size, 0:size] / size - 0.5
    dome = 8.0 * np.exp(-(x**2 + y**2) / 0.1)
    creases = 0.8 * np.sin(40 * y) * np.exp(-(x**2) / 0.02)
    return dome, dome + creases


WHITE = [((0.3, 0.4, 1.0), (0.9, 0.9, 0.9)), ((-0.6, 0.1, 1.0), (0.4, 0.4, 0.4))]
ONE_COLOUR = [((0.3, 0.4, 1.0), (1.0, 0.8, 0.6)), ((-0.6, 0.1, 1.0), (0.5, 0.4, 0.3))]
COLOURED = [((0.3, 0.4, 1.0), (1.0, 0.2, 0.1)), ((-0.6, 0.1, 1.0), (0.1, 0.3, 1.0))]


def pair(lights, albedo):
    neutral, expression = faces(albedo.shape[0])
    a = (albedo * shading(normals(neutral), lights)).astype(np.float32)
    a_prime = (albedo * shading(normals(expression), lights)).astype(np.float32)
    return a, a_prime


def albedo(seed, size=64):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.2, 0.9, (size, size, 3))


@pytest.mark.parametrize("mode", ["rgb", "single", "luma"])
def test_ratio_times_neutral_is_expression_on_aligned_images(mode):
    """Eq. (5) under white lights: every mode that scales R, G, B alike (luma's reading
    (ii) of Section 3.2 included) gives A' back from A exactly."""
    a, a_prime = pair(WHITE, albedo(0))
    eri = expression_ratio(a, a_prime, mode=mode)
    assert eri.valid.all()
    np.testing.assert_allclose(apply_ratio(a, eri.ratio, mode=mode), a_prime, rtol=RTOL, atol=1e-7)


def test_yuv_ratio_times_neutral_gives_the_expression_luma_and_keeps_u_and_v():
    """Section 3.2, reading (i): the Y ratio maps Y exactly; U, V stay those of the input."""
    a, a_prime = pair(WHITE, albedo(0))
    eri = expression_ratio(a, a_prime, mode="yuv")
    out = apply_ratio(a, eri.ratio, mode="yuv")
    clipped = (out == 0).any(axis=2)  # (R - 1) Y < -channel: clipped at 0, documented
    assert clipped.mean() < 0.05
    np.testing.assert_allclose(luma(out)[~clipped], luma(a_prime)[~clipped], rtol=RTOL, atol=1e-6)
    np.testing.assert_allclose(rgb_to_yuv(out)[~clipped][:, 1:], rgb_to_yuv(a)[~clipped][:, 1:], atol=1e-6)


def chromaticity(rgb):
    return rgb / rgb.sum(axis=-1, keepdims=True)


def test_luma_ratio_maps_y_and_keeps_chromaticity_where_yuv_shifts_it():
    """Section 3.2, reading (ii): ``R_Y * B`` has Y = R_Y * Y(B) and B's chromaticity, on
    saturated skin too. Reading (i) keeps U, V instead, which changes the chromaticity as
    Y changes: creases (R_Y < 1) on red skin turn redder (the dark-red streaks of the
    bundled example)."""
    rng = np.random.default_rng(7)
    skin = np.float32([0.6, 0.25, 0.15]) * rng.uniform(0.5, 1.0, (32, 32, 1)).astype(np.float32)
    a, a_prime = pair(WHITE, albedo(8, size=32))
    eri = expression_ratio(a, a_prime, mode="luma")
    assert eri.ratio.min() < 0.7  # deep creases
    out = apply_ratio(skin, eri)
    np.testing.assert_allclose(luma(out), eri.ratio * luma(skin), rtol=RTOL, atol=1e-7)
    np.testing.assert_allclose(chromaticity(out), chromaticity(skin), atol=1e-6)
    literal = apply_ratio(skin, expression_ratio(a, a_prime, mode="yuv"))
    lit = (literal > 0).all(axis=2)
    shift = np.abs(chromaticity(literal[lit]) - chromaticity(skin[lit])).max()
    assert shift > 0.05, f"reading (i) moved chromaticity by only {shift:.3f}"
    np.testing.assert_array_equal(expression_ratio(a, a_prime, mode="yuv").ratio, eri.ratio)  # one ratio


def test_per_channel_ratio_times_neutral_is_expression_under_coloured_lights():
    a, a_prime = pair(COLOURED, albedo(1))
    eri = expression_ratio(a, a_prime, mode="rgb")
    np.testing.assert_allclose(apply_ratio(a, eri.ratio, mode="rgb"), a_prime, rtol=RTOL, atol=1e-7)


@pytest.mark.parametrize("mode,lights", [("rgb", COLOURED), ("luma", WHITE), ("yuv", WHITE), ("single", ONE_COLOUR)])
def test_eri_is_independent_of_albedo(mode, lights):
    r1 = expression_ratio(*pair(lights, albedo(1)), mode=mode).ratio
    r2 = expression_ratio(*pair(lights, albedo(2)), mode=mode).ratio
    assert np.abs(r1 - 1).max() > 0.1  # the expression really changes the shading
    np.testing.assert_allclose(r1, r2, rtol=RTOL)


@pytest.mark.parametrize("mode", ["luma", "yuv", "rgb", "single"])
def test_eri_is_invariant_to_light_intensity_scaling(mode):
    """Section 3.2: a pure intensity scaling of the lights leaves the ERI unchanged."""
    brighter = [(d, tuple(3.7 * c for c in rgb)) for d, rgb in COLOURED]
    r1 = expression_ratio(*pair(COLOURED, albedo(3)), mode=mode).ratio
    r2 = expression_ratio(*pair(brighter, albedo(3)), mode=mode).ratio
    np.testing.assert_allclose(r1, r2, rtol=RTOL)


def test_single_eri_equals_each_channel_ratio_when_lights_share_one_colour():
    a, a_prime = pair(ONE_COLOUR, albedo(4))
    rgb = expression_ratio(a, a_prime, mode="rgb").ratio
    single = expression_ratio(a, a_prime, mode="single").ratio
    lum = expression_ratio(a, a_prime, mode="luma").ratio
    for c in range(3):
        np.testing.assert_allclose(rgb[..., c], single, rtol=RTOL)
    np.testing.assert_allclose(lum, single, rtol=RTOL)


def test_per_channel_eris_differ_under_coloured_lights():
    a, a_prime = pair(COLOURED, albedo(4))
    rgb = expression_ratio(a, a_prime, mode="rgb").ratio
    single = expression_ratio(a, a_prime, mode="single")
    assert np.abs(rgb[..., 0] - rgb[..., 2]).max() > 0.05
    # and the single ERI is then wrong: it does not reproduce A'
    err = np.abs(apply_ratio(a, single.ratio, mode="single") - a_prime).max()
    assert err > 0.01


def test_dark_denominator_is_invalid_and_holds_one():
    a = np.full((8, 8), 0.5, np.float32)
    a[:2] = 0.0
    a[2, :] = 5e-4  # below the default threshold 1e-3
    a_prime = np.full((8, 8), 0.25, np.float32)
    a_prime[5] = 0.0
    eri = expression_ratio(a, a_prime)
    assert not eri.valid[:3].any() and eri.valid[3:].all()
    assert np.all(eri.ratio[:3] == 1.0)
    assert np.all(eri.ratio[5] == 0.0)
    np.testing.assert_allclose(eri.ratio[3:5], 0.5)
    assert expression_ratio(a, a_prime, dark_threshold=1e-4).valid[2].all()


THRESHOLD = 2.0**-10  # exactly representable in float32 and float64, so "exactly at" is exact
BELOW = float(np.nextafter(np.float32(THRESHOLD), np.float32(0)))  # one float32 step below


@pytest.mark.parametrize(
    "mode, at, below",
    [
        ("luma", THRESHOLD, BELOW),  # grey images: the denominator is the pixel itself
        ("yuv", THRESHOLD, BELOW),
        ("single", (THRESHOLD / 4, THRESHOLD / 4, THRESHOLD / 2), (0.0, 0.0, BELOW)),  # channel sums
        ("rgb", (THRESHOLD, 0.5, 0.5), (0.5, BELOW, 0.5)),
    ],
)
def test_denominator_exactly_at_dark_threshold_is_valid_and_just_below_is_not(mode, at, below):
    """The documented rule: a pixel is invalid where the denominator (the grey value, the
    channel sum, or any RGB channel) is *below* dark_threshold. Exactly at it, the pixel
    keeps its ratio; one float32 step below, it holds 1.0."""
    shape = (3, 4) if np.ndim(at) == 0 else (3, 4, 3)
    a = np.full(shape, 0.5, np.float32)
    a[0], a[1] = at, below
    eri = expression_ratio(a, 1.5 * a, mode=mode, dark_threshold=THRESHOLD)
    assert eri.valid[0].all() and not eri.valid[1].any() and eri.valid[2].all()
    np.testing.assert_allclose(eri.ratio[0], 1.5, rtol=RTOL)
    assert np.all(eri.ratio[1] == 1.0)


def test_rgb_pixel_is_invalid_if_any_channel_is_dark():
    a = np.full((4, 4, 3), 0.5, np.float32)
    a[0, 0, 2] = 0.0
    eri = expression_ratio(a, a, mode="rgb")
    assert not eri.valid[0, 0] and eri.valid.sum() == 15
    assert np.all(eri.ratio[0, 0] == 1.0)


def test_extreme_inputs_give_no_nan_or_inf():
    a = np.array([[1e-3, 0.0], [1e-30, 1.0]], np.float32)
    a_prime = np.array([[3e38, 3e38], [1.0, 0.0]], np.float32)
    eri = expression_ratio(a, a_prime)
    assert np.all(np.isfinite(eri.ratio))
    assert eri.ratio.max() <= 1e3
    assert np.all(np.isfinite(scale_ratio(eri.ratio, -2.0)))
    assert np.all(np.isfinite(apply_ratio(a, eri.ratio)))


def test_intensity_zero_is_no_change_and_one_is_the_full_expression():
    r = expression_ratio(*pair(WHITE, albedo(5))).ratio
    assert np.all(scale_ratio(r, 0.0) == 1.0)
    np.testing.assert_allclose(scale_ratio(r, 1.0), r, rtol=RTOL)
    half = scale_ratio(r, 0.5)
    # a partial expression lies between none and full, pixel by pixel
    assert np.all((half - 1) * (r - 1) >= 0) and np.all(np.abs(half - 1) <= np.abs(r - 1) + 1e-7)


def test_intensity_exponents_add_under_composition():
    e = expression_ratio(*pair(WHITE, albedo(5)))
    composed = compose_ratios(e, e, intensities=(0.3, 0.45))
    np.testing.assert_allclose(composed.ratio, scale_ratio(e.ratio, 0.75), rtol=RTOL)
    twice_half = compose_ratios(e, e, intensities=(0.5, 0.5))
    np.testing.assert_allclose(twice_half.ratio, e.ratio, rtol=RTOL)


def test_composing_expressions_in_separate_regions_gives_each_in_its_own_region():
    """Figure 8: a frown (top) mapped onto a smile (bottom) is the sum of the two."""
    rng = np.random.default_rng(6)
    frown = np.ones((32, 32), np.float32)
    smile = np.ones((32, 32), np.float32)
    frown[:12] = rng.uniform(0.5, 1.5, (12, 32))
    smile[20:] = rng.uniform(0.5, 1.5, (12, 32))
    valid = np.ones((32, 32), bool)
    both = compose_ratios(ExpressionRatio(frown, valid, "luma"), ExpressionRatio(smile, valid, "luma"))
    np.testing.assert_allclose(both.ratio[:16], frown[:16], rtol=RTOL)
    np.testing.assert_allclose(both.ratio[16:], smile[16:], rtol=RTOL)
    b = rng.uniform(0.1, 0.9, (32, 32, 3)).astype(np.float32)
    one_after_other = apply_ratio(apply_ratio(b, smile), frown)
    np.testing.assert_allclose(apply_ratio(b, both.ratio), one_after_other, rtol=RTOL, atol=1e-7)


def test_composition_is_valid_only_where_every_eri_is_valid():
    v1 = np.ones((4, 4), bool)
    v2 = v1.copy()
    v1[0, 0] = v2[3, 3] = False
    r = np.full((4, 4), 2.0, np.float32)
    out = compose_ratios(ExpressionRatio(r, v1, "luma"), ExpressionRatio(r, v2, "luma"))
    assert out.valid.sum() == 14 and out.ratio[0, 0] == 1.0 and out.ratio[3, 3] == 1.0
    assert out.ratio[1, 1] == pytest.approx(4.0)


def test_ratio_picture_maps_one_to_mid_grey_on_a_log_scale():
    pic = ratio_to_display(np.array([1.0, 2.0, 0.5, 4.0, 0.0, np.sqrt(2)]))
    np.testing.assert_allclose(pic, [0.5, 1.0, 0.0, 1.0, 0.0, 0.75], atol=1e-6)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        (dict(mode="hsv"), "mode: 'hsv'; expected one of luma, yuv, rgb, single"),
        (dict(a_prime=np.zeros((4, 5), np.float32)), "a_prime: shape (4, 5) differs from a (4, 4)"),
        (dict(a=np.full((4, 4), np.nan, np.float32)), "a: contains NaN or Inf"),
        (dict(a=np.zeros((4, 4), np.uint8)), "a: dtype uint8; expected float linear light"),
        (dict(a_prime=-np.ones((4, 4), np.float32)), "a_prime: has negative values"),
        (dict(a=np.zeros((4, 4, 2), np.float32)), "a: shape (4, 4, 2); expected (H, W) or (H, W, 3)"),
        (dict(dark_threshold=0.0), "dark_threshold: 0.0; expected a positive"),
    ],
)
def test_bad_input_names_the_argument(kwargs, message):
    args = dict(a=np.ones((4, 4), np.float32), a_prime=np.ones((4, 4), np.float32)) | kwargs
    with pytest.raises(InputError) as err:
        expression_ratio(**args)
    assert message in str(err.value)


def test_apply_rejects_a_ratio_of_the_wrong_shape():
    with pytest.raises(InputError, match=r"ratio: shape \(4, 4\); expected \(4, 4, 3\)"):
        apply_ratio(np.ones((4, 4, 3), np.float32), np.ones((4, 4)), mode="rgb")


def test_compose_rejects_eris_in_different_modes():
    v = np.ones((4, 4), bool)
    with pytest.raises(InputError, match="ratios\\[1\\]: .* expected ERIs in one frame and one mode"):
        compose_ratios(ExpressionRatio(np.ones((4, 4)), v, "luma"), ExpressionRatio(np.ones((4, 4)), v, "single"))
