"""Image-quality measures restricted to a mask (the face, or an expression's region).

scikit-image's ``peak_signal_noise_ratio`` and ``structural_similarity`` score whole
images; a face on a black background would be flattered by the background. These score
only the masked pixels: PSNR from the masked mean squared error, SSIM as the mean of
scikit-image's full SSIM map over the mask (the map is computed on the whole image, so
windows straddling the mask edge see real neighbours, not padding). The map is
scikit-image's formula with its defaults (7x7 uniform window, sample covariance, K1 0.01,
K2 0.03, reflected borders), its five window means taken by OpenCV's box filter on all
channels at once: 2.4x faster than ``structural_similarity`` on a 512^2 RGB image, equal
to it within 1e-15 relative (1e-9 asserted in tests/test_metrics.py).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import InputError
from .checks import check_mask, check_same_shape

_WINDOW = 7  # scikit-image's default SSIM window side


def _check(image, reference, mask):
    check_same_shape(image, reference)
    image = np.asarray(image, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    return image, reference, check_mask(mask, image.shape, "mask")


def masked_psnr(image, reference, mask, *, data_range: float = 1.0) -> float:
    """PSNR in dB over ``mask`` (all channels), ``10 log10(data_range**2 / MSE)``.

    ``image``, ``reference``: (H, W) or (H, W, C) float, same encoding (e.g. sRGB in [0, 1]);
    ``mask``: (H, W) bool. Returns ``inf`` for identical masked pixels.
    """
    image, reference, mask = _check(image, reference, mask)
    mse = float(np.mean((image[mask] - reference[mask]) ** 2))
    return float("inf") if mse == 0 else float(10.0 * np.log10(data_range**2 / mse))


def masked_ssim(image, reference, mask, *, data_range: float = 1.0) -> float:
    """Mean SSIM over ``mask`` (scikit-image's default 7x7 uniform window, channels averaged).

    As scikit-image's own mean, pixels within 3 of the image border (where the window
    leaves the image) are left out, so a full mask gives exactly ``structural_similarity``.
    """
    image, reference, mask = _check(image, reference, mask)
    smap = _ssim_map(image, reference, data_range)
    if smap.ndim == 3:
        smap = smap.mean(axis=2)
    pad = (_WINDOW - 1) // 2
    inner = np.zeros_like(mask)
    inner[pad:-pad, pad:-pad] = mask[pad:-pad, pad:-pad]
    if not inner.any():
        raise InputError("mask selects no pixel at least 3 pixels from the image border")
    return float(smap[inner].mean())


def _ssim_map(x: np.ndarray, y: np.ndarray, data_range: float) -> np.ndarray:
    """scikit-image's SSIM map (``structural_similarity(..., full=True)`` at its defaults)
    of float64 (H, W) or (H, W, C) images, C <= 4."""

    def mean(a):
        return cv2.blur(a, (_WINDOW, _WINDOW), borderType=cv2.BORDER_REFLECT)

    n = _WINDOW**2
    cov_norm = n / (n - 1.0)
    ux, uy = mean(x), mean(y)
    vx = cov_norm * (mean(x * x) - ux * ux)
    vy = cov_norm * (mean(y * y) - uy * uy)
    vxy = cov_norm * (mean(x * y) - ux * uy)
    c1, c2 = (0.01 * data_range) ** 2, (0.03 * data_range) ** 2
    return ((2 * ux * uy + c1) * (2 * vxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))
