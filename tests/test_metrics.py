import numpy as np
import pytest
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from eri3d.core.metrics import masked_psnr, masked_ssim
from eri3d.errors import InputError


def test_full_mask_equals_scikit_image():
    rng = np.random.default_rng(1)
    ref = rng.random((40, 50, 3))
    img = np.clip(ref + rng.normal(0, 0.05, ref.shape), 0, 1)
    full = np.ones((40, 50), bool)
    assert masked_psnr(img, ref, full) == pytest.approx(peak_signal_noise_ratio(ref, img, data_range=1.0), rel=1e-12)
    expect = structural_similarity(img, ref, data_range=1.0, channel_axis=2)
    assert masked_ssim(img, ref, full) == pytest.approx(expect, rel=1e-9)


def test_pixels_outside_the_mask_do_not_count():
    ref = np.zeros((20, 20))
    img = np.zeros((20, 20))
    img[:, 10:] = 1.0  # errors only on the right half
    left = np.zeros((20, 20), bool)
    left[:, :10] = True
    assert masked_psnr(img, ref, left) == float("inf")
    assert masked_psnr(img, ref, ~left) == pytest.approx(0.0)


def test_bad_arguments_are_named():
    with pytest.raises(InputError, match="differs"):
        masked_psnr(np.zeros((3, 3)), np.zeros((3, 4)), np.ones((3, 3), bool))
    with pytest.raises(InputError, match="mask: expected a boolean"):
        masked_ssim(np.zeros((9, 9)), np.zeros((9, 9)), np.ones((3, 3), bool))
    with pytest.raises(InputError, match="no pixel"):
        masked_psnr(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3), bool))
