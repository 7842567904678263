"""YUV and histogram matching (Section 3.2)."""

import numpy as np
import pytest
from skimage.exposure import match_histograms as sk_match

from eri3d.core.color import YUV_FROM_RGB, luma, match_histograms, match_histograms_shared, rgb_to_yuv, yuv_to_rgb
from eri3d.errors import InputError


def rgb(seed, shape=(32, 40, 3)):
    return np.random.default_rng(seed).uniform(0, 1, shape).astype(np.float32)


def test_yuv_is_bt601_as_in_foley_van_dam():
    x = rgb(0).reshape(-1, 3).astype(np.float64)
    y = x @ [0.299, 0.587, 0.114]
    expected = np.stack([y, 0.492 * (x[:, 2] - y), 0.877 * (x[:, 0] - y)], axis=1)
    got = rgb_to_yuv(x.reshape(32, 40, 3).astype(np.float32)).reshape(-1, 3)
    np.testing.assert_allclose(got, expected, atol=2e-3)  # 0.492 / 0.877 are rounded constants
    np.testing.assert_allclose(got[:, 0], y, atol=1e-6)
    np.testing.assert_allclose(luma(x.reshape(32, 40, 3)).ravel(), y, atol=1e-6)
    assert YUV_FROM_RGB.shape == (3, 3)


def test_yuv_round_trip_is_exact_to_float32():
    x = rgb(1) * 3 - 0.5  # also outside [0, 1]: linear HDR values
    np.testing.assert_allclose(yuv_to_rgb(rgb_to_yuv(x)), x, atol=1e-6)


def test_grey_is_pure_luma():
    g = np.full((2, 2, 3), 0.37, np.float32)
    yuv = rgb_to_yuv(g)
    np.testing.assert_allclose(yuv[..., 0], 0.37, atol=1e-7)
    np.testing.assert_allclose(yuv[..., 1:], 0, atol=1e-7)


def test_full_mask_matching_equals_scikit_image():
    img, ref = rgb(2), rgb(3, (20, 30, 3)) ** 2
    full = np.ones(img.shape[:2], bool)
    ours = match_histograms(img, ref, mask=full)
    np.testing.assert_allclose(ours, sk_match(img, ref, channel_axis=-1), atol=1e-6)
    np.testing.assert_allclose(match_histograms(img, ref), ours, atol=1e-6)


def test_masked_matching_uses_only_the_face_pixels():
    """The backgrounds differ wildly; only the face's histogram must be matched."""
    y, x = np.mgrid[0:64, 0:64]
    face = (x - 32) ** 2 + (y - 32) ** 2 < 20**2
    rng = np.random.default_rng(4)
    a = np.where(face, rng.uniform(0.2, 0.4, (64, 64)), 0.0).astype(np.float32)
    b = np.where(face, rng.uniform(0.5, 0.9, (64, 64)), 1.0).astype(np.float32)
    masked = match_histograms(a, b, mask=face, reference_mask=face)
    whole = match_histograms(a, b)
    q = np.linspace(0.05, 0.95, 10)
    masked_err = np.abs(np.quantile(masked[face], q) - np.quantile(b[face], q)).max()
    whole_err = np.abs(np.quantile(whole[face], q) - np.quantile(b[face], q)).max()
    assert masked_err < 0.01
    assert whole_err > 0.1


def test_shared_mapping_keeps_the_ratio_under_a_light_gain():
    """A and A' matched to B = 0.5 x (A's lighting) with A's mapping: A'/A survives;
    matching A' on its own would flatten the expression it carries."""
    rng = np.random.default_rng(5)
    a = rng.uniform(0.2, 0.8, (64, 64)).astype(np.float32)
    r = np.ones((64, 64), np.float32)
    r[20:40] = 0.6  # a crease darkens A'
    a_prime = a * r
    b = 0.5 * rng.uniform(0.2, 0.8, (64, 64)).astype(np.float32)
    a_m, ap_m = match_histograms_shared([a, a_prime], b)
    shared_err = np.abs(ap_m / a_m - r).max()
    independent_err = np.abs(match_histograms(a_prime, b) / a_m - r).max()
    assert shared_err < 0.05
    assert independent_err > 0.2


def test_bad_masks_and_channel_counts_are_named():
    img = rgb(6)
    with pytest.raises(InputError, match=r"mask: expected a boolean \(H, W\) mask of shape \(32, 40\)"):
        match_histograms(img, img, mask=np.ones((3, 3), bool))
    with pytest.raises(InputError, match="reference_mask: mask selects no pixel"):
        match_histograms(img, img, reference_mask=np.zeros((32, 40), bool))
    with pytest.raises(InputError, match="reference: shape .* has other channels"):
        match_histograms(img, img[..., 0])
    with pytest.raises(InputError, match=r"rgb: shape \(4, 4\); expected \(H, W, 3\)"):
        rgb_to_yuv(np.zeros((4, 4)))
