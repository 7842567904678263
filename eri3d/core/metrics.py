"""Image-quality measures restricted to a mask (the face, or an expression's region).

scikit-image's ``peak_signal_noise_ratio`` and ``structural_similarity`` score whole
images; a face on a black background would be flattered by the background. These score
only the masked pixels: PSNR from the masked mean squared error, SSIM as the mean of
scikit-image's full SSIM map over the mask (the map is computed on the whole image, so
windows straddling the mask edge see real neighbours, not padding).
"""

from __future__ import annotations

import numpy as np
from skimage.metrics import structural_similarity

from ..errors import InputError
from .checks import check_mask, check_same_shape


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
    channel_axis = 2 if image.ndim == 3 else None
    _, smap = structural_similarity(image, reference, data_range=data_range, channel_axis=channel_axis, full=True)
    if smap.ndim == 3:
        smap = smap.mean(axis=2)
    pad = (7 - 1) // 2
    inner = np.zeros_like(mask)
    inner[pad:-pad, pad:-pad] = mask[pad:-pad, pad:-pad]
    if not inner.any():
        raise InputError("mask selects no pixel at least 3 pixels from the image border")
    return float(smap[inner].mean())
