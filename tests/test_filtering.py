"""Section 4: NCC weight map and the adaptive (k-level) Gaussian filter of the ERI."""

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from eri3d.core.filtering import (
    FilterSettings,
    adaptive_filter,
    box_widths,
    fast_gaussian,
    filter_ratio,
    level_sigmas,
    normalized_cross_correlation,
    weight_map,
)
from eri3d.core.ratio import expression_ratio
from eri3d.errors import InputError


def texture(seed, shape=(64, 64)):
    rng = np.random.default_rng(seed)
    return (0.5 + 2.0 * gaussian_filter(rng.normal(0, 0.1, shape), 1.5)).astype(np.float32)


def test_ncc_is_one_for_a_gain_and_offset_and_minus_one_for_a_negative():
    a = texture(0)
    assert np.allclose(normalized_cross_correlation(a, 2.5 * a + 0.1), 1.0, atol=1e-5)
    assert np.allclose(normalized_cross_correlation(a, 1.0 - a), -1.0, atol=1e-5)


def test_ncc_matches_the_direct_window_sum():
    a, b = texture(1), texture(2)
    c = normalized_cross_correlation(a, b, window=7)
    for r, col in [(10, 10), (30, 45), (50, 20)]:
        wa = a[r - 3 : r + 4, col - 3 : col + 4].astype(np.float64).ravel()
        wb = b[r - 3 : r + 4, col - 3 : col + 4].astype(np.float64).ravel()
        assert c[r, col] == pytest.approx(np.corrcoef(wa, wb)[0, 1], abs=1e-5)


def test_ncc_in_flat_regions_is_one_if_both_are_flat_and_zero_if_one_is():
    flat = np.full((32, 32), 0.4, np.float32)
    assert np.all(normalized_cross_correlation(flat, flat + 0.1) == 1.0)
    assert np.all(normalized_cross_correlation(flat, texture(3, (32, 32))) == 0.0)


def test_ncc_of_colour_images_is_that_of_their_luma():
    a = np.dstack([texture(4), texture(5), texture(6)])
    b = a[..., ::-1].copy()
    y = lambda im: im @ np.float32([0.299, 0.587, 0.114])  # noqa: E731
    np.testing.assert_allclose(normalized_cross_correlation(a, b), normalized_cross_correlation(y(a), y(b)), atol=1e-5)


def test_weight_is_one_minus_c_clipped_to_zero_one():
    a = texture(7)
    assert np.allclose(weight_map(a, 3 * a), 0.0, atol=1e-5)
    assert np.all(weight_map(a, 1 - a) == 1.0)  # anti-correlated: maximal weight, not 2
    w = weight_map(a, texture(8))
    assert w.min() >= 0 and w.max() <= 1 and w.dtype == np.float32


@pytest.mark.parametrize("sigma", [0.7, 1.5, 3.0, 5.0, 12.0])
def test_fast_gaussian_approximates_the_gaussian(sigma):
    impulse = np.zeros((129, 129))
    impulse[64, 64] = 1.0
    got = fast_gaussian(impulse, sigma)
    yy, xx = np.mgrid[:129, :129] - 64
    assert got.sum() == pytest.approx(1.0, abs=1e-9)
    assert np.sqrt((got * xx**2).sum()) == pytest.approx(sigma, rel=0.06)
    ref = gaussian_filter(impulse, sigma)
    assert np.abs(got - ref).max() <= 0.1 * ref.max()


def test_box_widths_are_odd_and_their_variance_is_closest_to_sigma_squared():
    for sigma in [2.5, 4.0, 9.3, 30.0]:
        ws = box_widths(sigma)
        assert len(ws) == 3 and all(w % 2 == 1 for w in ws)
        assert np.sqrt(sum((w * w - 1) / 12 for w in ws)) == pytest.approx(sigma, rel=0.06)


def crease_example(size=128, seed=9):
    """Top half: the expression adds sharp creases (R drops to 0.6 on 3-px lines every 8 px,
    so every 7-px window sees one).
    Everywhere: misalignment noise in A' (2 % multiplicative)."""
    rng = np.random.default_rng(seed)
    a = texture(seed, (size, size))
    rows = np.arange(size)
    crease_rows = (rows % 8 < 3) & (rows < size // 2)
    r_true = np.where(crease_rows, 0.6, 1.0)[:, None] * np.ones((1, size))
    a_prime = (a * r_true * (1 + 0.02 * rng.normal(size=(size, size)))).astype(np.float32)
    return a, a_prime, crease_rows


def test_adaptive_filter_keeps_creases_where_weight_is_high_and_removes_noise_where_low():
    a, a_prime, crease_rows = crease_example()
    eri = expression_ratio(a, a_prime)
    w = weight_map(a, a_prime)
    top, bottom = slice(8, 56), slice(72, 120)  # away from the boundary between the regions
    assert (w[top] >= 0.25).mean() > 0.9 and (w[bottom] < 0.25).mean() > 0.99  # the two levels
    out = adaptive_filter(eri.ratio, w, valid=eri.valid)

    def contrast(r):
        return r[top][~crease_rows[top]].mean() - r[top][crease_rows[top]].mean()

    kept = contrast(out) / contrast(eri.ratio)
    noise_drop = 1 - out[bottom, 8:-8].std() / eri.ratio[bottom, 8:-8].std()
    assert kept > 0.8, f"only {kept:.0%} of the crease contrast kept"
    assert noise_drop > 0.85, f"noise std dropped by only {noise_drop:.0%}"
    uniform = adaptive_filter(eri.ratio, np.zeros_like(w), valid=eri.valid)  # sigma_smooth everywhere
    assert contrast(uniform) / contrast(eri.ratio) < 0.3  # what a non-adaptive filter would do


def test_invalid_ratio_pixels_do_not_bleed_into_their_neighbours():
    r = np.full((40, 40), 2.0, np.float32)
    valid = np.ones((40, 40), bool)
    valid[15:25, 15:25] = False
    r[~valid] = 1.0
    out = adaptive_filter(r, np.zeros((40, 40), np.float32), valid=valid, sigma_smooth=6.0)
    np.testing.assert_allclose(out[valid], 2.0, rtol=1e-6)
    assert np.all(out[~valid] == 1.0)


def test_constant_ratio_is_kept_exactly_at_the_border_and_per_channel():
    r = np.ones((30, 30, 3), np.float32) * np.float32([0.5, 1.0, 1.5])
    w = np.random.default_rng(10).uniform(0, 1, (30, 30)).astype(np.float32)
    np.testing.assert_allclose(adaptive_filter(r, w, levels=4), r, rtol=1e-6)


def test_levels_run_from_strong_smoothing_at_low_weight_to_little_at_high():
    assert level_sigmas(2, 1.0, 5.0) == pytest.approx([5.0, 1.0])
    s4 = level_sigmas(4, 1.0, 8.0)
    assert s4 == pytest.approx([8.0, 4.0, 2.0, 1.0])
    assert level_sigmas(1, 1.0, 5.0) == [5.0]
    impulse = np.ones((21, 21), np.float32)
    impulse[10, 10] = 2.0
    high = adaptive_filter(impulse, np.ones((21, 21), np.float32), sigma_detail=0.0)
    assert np.array_equal(high, impulse)  # sigma 0 at the top level: untouched


@pytest.mark.parametrize(
    "kwargs,message",
    [
        (dict(weight=np.full((8, 8), 1.5)), "map in [0, 1], got shape (8, 8), range [1.5, 1.5]"),
        (dict(weight=np.zeros((4, 4))), "weight: expected an (H, W) = (8, 8) map"),
        (dict(valid=np.ones((8, 8))), "valid: expected a boolean (H, W)"),
        (dict(levels=0), "levels: 0; expected an integer >= 1"),
        (dict(sigma_detail=3.0, sigma_smooth=1.0), "expected 0 <= sigma_detail <= sigma_smooth"),
        (dict(ratio=np.full((8, 8), np.inf)), "ratio: expected a finite"),
        (dict(full_weight=0.0), "full_weight: 0.0; expected a weight in (0, 1]"),
    ],
)
def test_bad_filter_arguments_are_named(kwargs, message):
    args = dict(ratio=np.ones((8, 8)), weight=np.zeros((8, 8))) | kwargs
    with pytest.raises(InputError) as err:
        adaptive_filter(args.pop("ratio"), args.pop("weight"), **args)
    assert message in str(err.value)


@pytest.mark.parametrize("window", [4, 1, 7.0])
def test_ncc_window_must_be_an_odd_integer(window):
    with pytest.raises(InputError, match="window: .*; expected an odd integer >= 3"):
        normalized_cross_correlation(texture(0), texture(1), window=window)


def test_ncc_rejects_unaligned_images():
    with pytest.raises(InputError, match=r"a_prime: shape \(64, 60\) differs from a \(64, 64\)"):
        normalized_cross_correlation(texture(0), texture(1, (64, 60)))


def test_filter_ratio_uses_every_field_of_its_settings():
    """``FilterSettings(window=...)`` and the rest reach the NCC and the filter: the result
    is the two steps run by hand with those values, and differs from the defaults'."""
    a, a_prime, _ = crease_example()
    eri = expression_ratio(a, a_prime)
    settings = FilterSettings(window=11, levels=3, sigma_detail=1.0, sigma_smooth=4.0, full_weight=0.3)
    ratio, weight = filter_ratio(eri.ratio, a, a_prime, valid=eri.valid, settings=settings)
    expected_weight = weight_map(a, a_prime, window=11)
    np.testing.assert_array_equal(weight, expected_weight)
    expected = adaptive_filter(
        eri.ratio, expected_weight, valid=eri.valid, levels=3, sigma_detail=1.0, sigma_smooth=4.0, full_weight=0.3
    )
    np.testing.assert_array_equal(ratio, expected)
    assert np.abs(weight - weight_map(a, a_prime)).max() > 0.1  # window 11 is not the default 7
