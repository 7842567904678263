"""The compiled Step 5 (``apply_ratio``) equals its numpy definition in every mode, for
contiguous, strided, grey and float64 inputs, and still names bad values."""

import numpy as np
import pytest

from eri3d.core.color import rgb_to_yuv, yuv_to_rgb
from eri3d.core.ratio import apply_ratio
from eri3d.errors import InputError

rng = np.random.default_rng(7)
IMG = rng.uniform(0.0, 1.0, (37, 53, 3)).astype(np.float32)
R1 = rng.uniform(0.0, 2.0, (37, 53)).astype(np.float32)
R3 = rng.uniform(0.0, 2.0, (37, 53, 3)).astype(np.float32)


def reference(img, r, mode):
    if mode == "rgb" or img.ndim == 2:
        return img * r
    if mode in ("single", "luma"):
        return img * r[..., None]
    yuv = rgb_to_yuv(img)
    yuv[..., 0] *= r
    return np.maximum(yuv_to_rgb(yuv), 0.0)


@pytest.mark.parametrize("mode", ["single", "luma", "yuv", "rgb"])
def test_compiled_apply_equals_the_numpy_definition(mode):
    r = R3 if mode == "rgb" else R1
    np.testing.assert_allclose(apply_ratio(IMG, r, mode=mode), reference(IMG, r, mode), rtol=1e-6, atol=2e-7)
    strided = np.ascontiguousarray(np.pad(IMG, ((0, 0), (0, 5), (0, 0))))[:, :53]
    np.testing.assert_allclose(apply_ratio(strided, r, mode=mode), reference(IMG, r, mode), rtol=1e-6, atol=2e-7)
    out64 = apply_ratio(IMG.astype(np.float64), r.astype(np.float64), mode=mode)
    assert out64.dtype == np.float32
    np.testing.assert_allclose(out64, reference(IMG, r, mode), rtol=1e-6, atol=2e-7)


def test_grey_images_and_bad_values():
    grey = IMG[..., 0].copy()
    np.testing.assert_array_equal(apply_ratio(grey, R1, mode="single"), grey * R1)
    for bad in (np.nan, np.inf, -0.5):
        img = IMG.copy()
        img[3, 4, 1] = bad
        with pytest.raises(InputError, match="image"):
            apply_ratio(img, R1, mode="single")
        r = R1.copy()
        r[5, 6] = bad
        with pytest.raises(InputError, match="ratio"):
            apply_ratio(IMG, r, mode="yuv")
    with pytest.raises(InputError, match="ratio: shape"):
        apply_ratio(IMG, R1[:-1], mode="single")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -0.5])
def test_the_flat_kernel_checks_every_value_too(bad):
    """Element-by-element products (mode rgb, and a grey image with its ratio) take the
    flat kernel; a bad value anywhere, including the last element, is still caught."""
    r3 = np.repeat(R1[..., None], 3, axis=2) * np.float32(0.9)
    np.testing.assert_array_equal(apply_ratio(IMG, r3, mode="rgb"), IMG * r3)
    grey = IMG[..., 0].copy()
    np.testing.assert_array_equal(apply_ratio(grey, R1, mode="rgb"), grey * R1)
    for where in ((0, 0, 0), (-1, -1, -1)):
        img, r = IMG.copy(), r3.copy()
        img[where] = bad
        with pytest.raises(InputError, match="image"):
            apply_ratio(img, r3, mode="rgb")
        r[where] = bad
        with pytest.raises(InputError, match="ratio"):
            apply_ratio(IMG, r, mode="rgb")
