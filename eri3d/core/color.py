"""Colour conversions: the exact sRGB transfer curve (IEC 61966-2-1), RGB <-> YUV and
histogram matching with an optional face mask (the paper's Section 3.2).

Linear light is the working space of every computation in eri3d; sRGB only at files.
"""

from __future__ import annotations

import numpy as np
from skimage import color as skcolor
from skimage import exposure as skexposure

from ..errors import InputError
from . import _color_kernels
from .checks import check_image, check_mask, check_rgb


def srgb_to_linear(srgb) -> np.ndarray:
    """sRGB-encoded values in [0, 1] -> linear light, float32, same shape."""
    s = np.asarray(srgb, dtype=np.float32)
    return np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(linear) -> np.ndarray:
    """Linear light in [0, 1] -> sRGB-encoded values, float32, same shape (no clipping)."""
    x = np.asarray(linear, dtype=np.float32)
    if x.size < COMPILED_FROM:
        xp = np.maximum(x, 0.0)
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * xp ** (1.0 / 2.4) - 0.055).astype(np.float32)
    flat = np.ascontiguousarray(x).reshape(-1)
    out = np.empty_like(flat)
    _color_kernels.encode(flat, out)
    return out.reshape(x.shape)


COMPILED_FROM = 4096
"""Values from which :func:`linear_to_srgb` runs its compiled pass
(:mod:`eri3d.core._color_kernels`); numpy below (no call overhead on small arrays)."""


# --- YUV (Section 3.2) -----------------------------------------------------------------

YUV_FROM_RGB = np.array(
    [[0.299, 0.587, 0.114], [-0.14714119, -0.28886916, 0.43601035], [0.61497538, -0.51496512, -0.10001026]]
)
"""BT.601 RGB -> YUV matrix as in Foley, van Dam et al. (the paper's ref. [7]):
``Y = 0.299 R + 0.587 G + 0.114 B``, ``U = 0.492 (B - Y)``, ``V = 0.877 (R - Y)``.
The same matrix as :func:`skimage.color.rgb2yuv`, which does the conversion."""


def rgb_to_yuv(rgb) -> np.ndarray:
    """Linear RGB ``(H, W, 3)`` -> YUV ``(H, W, 3)`` float32 with :data:`YUV_FROM_RGB`.

    Y is the luma of the paper's Section 3.2; here it is taken of linear light (the
    package's working space), so ``Y`` scales exactly with the light intensity.
    """
    return skcolor.rgb2yuv(check_rgb(rgb, "rgb")).astype(np.float32)


def yuv_to_rgb(yuv) -> np.ndarray:
    """YUV ``(H, W, 3)`` -> linear RGB ``(H, W, 3)`` float32; the inverse of :func:`rgb_to_yuv`
    (round trip exact to ~2e-7 relative)."""
    return skcolor.yuv2rgb(check_rgb(yuv, "yuv")).astype(np.float32)


def luma(image) -> np.ndarray:
    """Y of :data:`YUV_FROM_RGB`: ``(H, W, 3)`` -> ``(H, W)`` float32; ``(H, W)`` is returned as is."""
    arr = np.asarray(image, dtype=np.float32)
    if arr.ndim == 2:
        return arr
    return (check_rgb(arr, "image") @ YUV_FROM_RGB[0].astype(np.float32)).astype(np.float32)


# --- Histogram matching (Section 3.2) --------------------------------------------------


def _planes(arr: np.ndarray) -> list[np.ndarray]:
    return [arr] if arr.ndim == 2 else [arr[..., c] for c in range(arr.shape[2])]


def _cdf_mapping(source: np.ndarray, template: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots ``(x, y)`` of the monotone map sending the CDF of ``source`` values onto that of
    ``template`` values (1-D arrays); the same construction as scikit-image's
    ``_match_cumulative_cdf``, so applied to ``source`` itself it gives the same values."""
    src_values, src_counts = np.unique(source, return_counts=True)
    tmpl_values, tmpl_counts = np.unique(template, return_counts=True)
    src_q = np.cumsum(src_counts) / source.size
    tmpl_q = np.cumsum(tmpl_counts) / template.size
    return src_values, np.interp(src_q, tmpl_q, tmpl_values)


def _apply_mapping(values: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Piecewise-linear map through knots ``(x, y)``; beyond the knots, a pure gain
    (``v * y[0] / x[0]`` below, ``v * y[-1] / x[-1]`` above), so black stays black and
    values outside the estimated range (A' darker or brighter than A) are not clamped."""
    out = np.interp(values, x, y)
    for end in (0, -1):
        gain = y[end] / x[end] if x[end] > 0 else 1.0
        beyond = values < x[0] if end == 0 else values > x[-1]
        out[beyond] = values[beyond] * gain
    return out


def match_histograms_shared(images, reference, *, mask=None, reference_mask=None) -> list[np.ndarray]:
    """Histogram matching (Section 3.2, the paper's ref. [8]) of several images with one mapping.

    Per channel, the monotone map that sends the cumulative histogram of ``images[0]``
    (inside ``mask``) onto that of ``reference`` (inside ``reference_mask``) is estimated
    and applied to *every* image in ``images`` and to every pixel (so there is no seam at
    the mask boundary). Beyond the range of values it was estimated on, the map is
    continued as a pure gain (through black), not clamped.

    Why one mapping: for expression mapping ``images = (A, A')``. Matching A' on its own
    would re-normalise the very shading change (wrinkles darken A') that the ERI must
    carry; the mapping estimated on the neutral A and shared by A' only removes the
    lighting difference between A and B. Under a pure gain (Section 3.2) the mapping is
    linear and the ratio A'/A is unchanged.

    Parameters
    ----------
    images : sequence of (H, W) or (H, W, C) float arrays, same shape
        Linear light; the first one defines the mapping.
    reference : (H2, W2) or (H2, W2, C) float array
        Image whose histogram is matched (B); may differ in size, not in channels.
    mask, reference_mask : (H, W) / (H2, W2) bool, optional
        Face masks; only these pixels enter the histograms. ``None`` = whole image.

    Returns
    -------
    list of float32 arrays, shapes as ``images``.

    Raises
    ------
    InputError
        Different shapes or channel counts, or a mask of the wrong shape / all False.
    """
    try:
        images = list(images)
    except TypeError:
        raise InputError(f"images: {type(images).__name__}; expected a sequence of images") from None
    if not images:
        raise InputError("images: expected at least one image")
    imgs = [check_image(im, f"images[{i}]") for i, im in enumerate(images)]
    ref = check_image(reference, "reference")
    for i, im in enumerate(imgs[1:], start=1):
        if im.shape != imgs[0].shape:
            raise InputError(f"images[{i}]: shape {im.shape} differs from images[0] {imgs[0].shape}")
    if imgs[0].shape[2:] != ref.shape[2:]:
        raise InputError(f"reference: shape {ref.shape} has other channels than image {imgs[0].shape}")
    m = check_mask(mask, imgs[0].shape, "mask")
    rm = check_mask(reference_mask, ref.shape, "reference_mask")
    outs = [np.empty_like(im) for im in imgs]
    for c, (src_c, ref_c) in enumerate(zip(_planes(imgs[0]), _planes(ref))):
        x, y = _cdf_mapping(src_c[m].astype(np.float64), ref_c[rm].astype(np.float64))
        for im, out in zip(imgs, outs):
            chan = _planes(im)[c]
            mapped = _apply_mapping(chan.astype(np.float64), x, y).astype(np.float32)
            if out.ndim == 2:
                out[...] = mapped
            else:
                out[..., c] = mapped
    return outs


def match_histograms(image, reference, *, mask=None, reference_mask=None) -> np.ndarray:
    """Match the per-channel histogram of ``image`` to ``reference`` (Section 3.2).

    Without masks this is :func:`skimage.exposure.match_histograms`; with a face mask
    (which scikit-image lacks) only the masked pixels enter the two histograms, see
    :func:`match_histograms_shared` (same construction, so a full mask gives scikit-image's
    result). Shapes as there; returns float32.
    """
    if mask is None and reference_mask is None:
        img, ref = check_image(image, "image"), check_image(reference, "reference")
        if img.shape[2:] != ref.shape[2:]:
            raise InputError(f"reference: shape {ref.shape} has other channels than image {img.shape}")
        axis = -1 if img.ndim == 3 else None
        return skexposure.match_histograms(img, ref, channel_axis=axis).astype(np.float32)
    return match_histograms_shared([image], reference, mask=mask, reference_mask=reference_mask)[0]
