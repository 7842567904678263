"""ERI filtering (Section 4): an NCC weight map and a k-level adaptive Gaussian filter.

Misalignment of A and A' (the warps follow a coarse set of points) makes the ratio noisy.
The paper's remedy: per pixel, the normalised cross-correlation ``c`` of A and A' over a
window; weight ``1 - c``; then smooth the ERI little where the weight is high (A and A'
differ: the expression's creases live there) and strongly where it is low.

Cost. Every window sum is a running sum, O(1) per pixel whatever the window: the NCC's
five (luma, its square, the product) in one compiled pass that stores nothing of image
size (:mod:`eri3d.core._filter_kernels`; it agrees with box filters of the same sums to
one float32 ulp), and each Gaussian is approximated by three box filters
(``cv2.boxFilter``; Wells 1986; widths chosen as in Kovesi 2010 so the variance matches
``sigma**2`` to within the rounding of odd integer widths). So neither the NCC window nor
the Gaussian sigma changes the cost; ``scripts/bench/bench_2d.py`` measures it. Gaussians of
sigma <= 2 px are exact (at most 13 taps, bounded cost), where boxes would be too coarse.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError
from . import _filter_kernels as _kernels
from .checks import all_finite, check_float32_range, check_image, check_mask

NCC_WINDOW = 7
FLAT_VARIANCE = 1e-6
SIGMA_DETAIL = 0.5
SIGMA_SMOOTH = 5.0
BOX_PASSES = 3
FULL_WEIGHT = 0.5
EXACT_SIGMA = 2.0
MAX_SIGMA = 1000.0
"""Largest Gaussian sigma (pixels) accepted: OpenCV pads by the box width, so a sigma of
1e9 once asked for gigabytes (std::bad_alloc); the paper smooths with a few pixels."""


def _box(image: np.ndarray, width: int) -> np.ndarray:
    """Mean over a ``width x width`` window (reflected border), O(1) per pixel."""
    return cv2.boxFilter(image, -1, (width, width), normalize=True, borderType=cv2.BORDER_REFLECT)


def _check_window(window) -> int:
    if not (isinstance(window, (int, np.integer)) and window >= 3 and window % 2 == 1):
        raise InputError(f"window: {window!r}; expected an odd integer >= 3 (pixels per side)")
    return int(window)


def _planes(image, name: str) -> np.ndarray:
    """A checked linear image as (H, W, C) float32, C-contiguous (C = 1 for grey)."""
    arr = check_image(image, name, allow_negative=True)
    return np.ascontiguousarray(arr[..., None] if arr.ndim == 2 else arr)


def _ncc(a, a_prime, window, flat_variance, *, weight: bool) -> np.ndarray:
    window = _check_window(window)
    x, y = _planes(a, "a"), _planes(a_prime, "a_prime")
    if x.shape[:2] != y.shape[:2]:
        raise InputError(f"a_prime: shape {np.shape(a_prime)} differs from a {np.shape(a)}; expected aligned images")
    out = np.empty(x.shape[:2], np.float32)
    block = max(32, 4 * window, -(-x.shape[0] // 8))  # rows per task: a few per thread, each well past its start-up
    _kernels.ncc(x, y, window // 2, float(flat_variance), weight, block, out)
    return out


def normalized_cross_correlation(a, a_prime, *, window: int = NCC_WINDOW, flat_variance: float = FLAT_VARIANCE):
    """Per-pixel normalised cross-correlation ``c`` of aligned A and A' (Section 4).

    ``c = cov(A, A') / sqrt(var(A) var(A'))`` over the ``window x window`` square
    centred on each pixel (reflected at the image border), on luma (Y of
    :data:`eri3d.core.color.YUV_FROM_RGB`) for colour images. Invariant to gain and offset.

    Flat windows, where a variance is below ``flat_variance`` (linear light squared,
    default 1e-6, i.e. a standard deviation of 1e-3): if both windows are flat they agree
    up to an offset, ``c = 1``; if only one is, structure appeared or vanished with the
    expression, ``c = 0``.

    Window means are OpenCV box filters of luma and its products (float64); the rest is
    one compiled pass (:mod:`eri3d.core._filter_kernels`).

    Parameters
    ----------
    a, a_prime : (H, W) or (H, W, 3) float arrays, same shape, linear light.
    window : odd int >= 3, pixels per side (default 7).

    Returns
    -------
    (H, W) float32 in [-1, 1].
    """
    return _ncc(a, a_prime, window, flat_variance, weight=False)


def weight_map(a, a_prime, *, window: int = NCC_WINDOW, flat_variance: float = FLAT_VARIANCE) -> np.ndarray:
    """Section 4's weight ``1 - c``, with ``c`` clipped to [0, 1] so the weight is in [0, 1].

    Anti-correlated windows (``c < 0``, shading inverted by a crease) are as
    "expressional" as uncorrelated ones, so they get the maximum weight 1 rather than up
    to 2. Returns (H, W) float32; see :func:`normalized_cross_correlation`.
    """
    return _ncc(a, a_prime, window, flat_variance, weight=True)


def box_widths(sigma: float, passes: int = BOX_PASSES) -> list[int]:
    """Odd box widths whose ``passes``-fold convolution approximates a Gaussian of
    ``sigma`` pixels (Kovesi 2010): a box of width ``w`` has variance ``(w**2 - 1) / 12``;
    ``m`` boxes of width ``wl`` and the rest ``wl + 2`` bring the sum closest to ``sigma**2``."""
    if sigma <= 0:
        return []
    n = passes
    ideal = np.sqrt(12.0 * sigma**2 / n + 1.0)
    wl = int(np.floor(ideal))
    wl -= 1 - wl % 2  # largest odd width <= ideal
    m = int(round((12.0 * sigma**2 - n * wl**2 - 4 * n * wl - 3 * n) / (-4.0 * wl - 4.0)))
    m = min(max(m, 0), n)
    return [w for w in [wl] * m + [wl + 2] * (n - m) if w > 1]


def fast_gaussian(image: np.ndarray, sigma: float, *, passes: int = BOX_PASSES) -> np.ndarray:
    """Gaussian blur of ``sigma`` pixels at a cost that does not grow with ``sigma``.

    For ``sigma <= EXACT_SIGMA`` (2 px) an exact separable Gaussian (``cv2.GaussianBlur``,
    at most 13 taps, so bounded cost): boxes are too coarse there. Above, ``passes`` box
    filters of :func:`box_widths`: the kernel's standard deviation is within 6 % of
    ``sigma`` (4.83 for 5, 15.83 for 16) and its values within 10 % of the true peak.
    Reflected border; ``(H, W)`` or ``(H, W, C<=4)``; float32 out (OpenCV accumulates
    box sums in double). ``sigma = 0`` is the identity.
    """
    if not 0 <= sigma <= MAX_SIGMA:
        raise InputError(f"sigma: {sigma!r}; expected 0 <= sigma <= {MAX_SIGMA:g} pixels")
    out = np.ascontiguousarray(image, dtype=np.float32)
    if sigma <= 0:
        return out.copy()
    if sigma <= EXACT_SIGMA:
        k = 2 * int(np.ceil(3 * sigma)) + 1
        return cv2.GaussianBlur(out, (k, k), sigma, borderType=cv2.BORDER_REFLECT)
    for w in box_widths(sigma, passes):
        out = _box(out, w)
    return out


def _check_filter_args(ratio, weight, valid, levels, sigma_detail, sigma_smooth):
    r, w = np.asarray(ratio), np.asarray(weight)
    if r.dtype.kind not in "fiu":
        raise InputError(f"ratio: dtype {r.dtype}; expected a real-valued (H, W) or (H, W, 3) ratio image")
    if w.dtype.kind not in "fiu":
        raise InputError(f"weight: dtype {w.dtype}; expected a real-valued (H, W) map in [0, 1]")
    if r.ndim not in (2, 3) or not all_finite(r):
        raise InputError(f"ratio: expected a finite (H, W) or (H, W, 3) ratio image, got shape {r.shape}")
    if r.dtype.itemsize > 4:  # float32 and narrower: finite is in range
        check_float32_range(r, "ratio", "finite ratios")
    r = r.astype(np.float32)
    w = w if w.dtype in (np.float32, np.float64) else w.astype(np.float64)
    if w.shape != r.shape[:2] or (w.size and not (w.min() >= 0 and w.max() <= 1)):
        rng = f", range [{w.min():.3g}, {w.max():.3g}]" if w.size and np.all(np.isfinite(w)) else ""
        raise InputError(f"weight: expected an (H, W) = {r.shape[:2]} map in [0, 1], got shape {w.shape}{rng}")
    v = check_mask(valid, r.shape, "valid", allow_empty=True)
    if not (isinstance(levels, (int, np.integer)) and levels >= 1):
        raise InputError(f"levels: {levels!r}; expected an integer >= 1 (the paper uses 2)")
    if not 0 <= sigma_detail <= sigma_smooth <= MAX_SIGMA:
        raise InputError(
            f"sigma_detail, sigma_smooth: {sigma_detail}, {sigma_smooth}; expected 0 <= sigma_detail <= sigma_smooth "
            f"<= {MAX_SIGMA:g} pixels"
        )
    return r, w, v


def level_sigmas(levels: int, sigma_detail: float = SIGMA_DETAIL, sigma_smooth: float = SIGMA_SMOOTH) -> list[float]:
    """Gaussian sigma per weight level, level 0 (lowest weight) first: geometric steps from
    ``sigma_smooth`` down to ``sigma_detail``; one level is ``[sigma_smooth]``."""
    if levels == 1:
        return [float(sigma_smooth)]
    if sigma_detail == 0:
        return [float(sigma_smooth) * (1 - j / (levels - 1)) for j in range(levels)]
    return [float(s) for s in np.geomspace(sigma_smooth, sigma_detail, levels)]


def adaptive_filter(
    ratio,
    weight,
    *,
    valid=None,
    levels: int = 2,
    sigma_detail: float = SIGMA_DETAIL,
    sigma_smooth: float = SIGMA_SMOOTH,
    full_weight: float = FULL_WEIGHT,
) -> np.ndarray:
    """Section 4's adaptive Gaussian filter of an ERI.

    The weight is discretised into ``levels`` equal bins of ``[0, full_weight]``, weights
    above ``full_weight`` joining the top bin (default 0.5, so two levels split at weight
    0.25, i.e. ``c = 0.75``: aligned non-expression skin correlates at ``c`` > 0.9, a
    window with a crease well below 0.75). Bin ``j`` is filtered with the ``j``-th of
    :func:`level_sigmas` (``sigma_smooth`` for the lowest weights, ``sigma_detail`` for
    the highest), and each pixel takes the result of its own bin. Each Gaussian
    (:func:`fast_gaussian`) is applied as a normalised convolution with the validity
    mask, ``G*(R v) / G*(v)``: invalid ratio pixels contribute nothing to their
    neighbours and constants are kept exactly, also at the border. Invalid pixels stay 1.0.

    Parameters
    ----------
    ratio : (H, W) or (H, W, 3) float, finite.
    weight : (H, W) float in [0, 1], e.g. :func:`weight_map`.
    valid : (H, W) bool, optional; default all valid.
    levels : int >= 1 (default 2, as in the paper).
    sigma_detail, sigma_smooth : float, pixels; ``0 <= sigma_detail <= sigma_smooth``
        (defaults 0.5 and 5: "little smoothing in expressional areas", a 3-px crease keeps
        about 85 % of its contrast; strong smoothing elsewhere, white noise std / 10).
    full_weight : float in (0, 1], see above.

    Returns
    -------
    float32 array, shape of ``ratio``.
    """
    r, w, v = _check_filter_args(ratio, weight, valid, levels, sigma_detail, sigma_smooth)
    if not 0 < full_weight <= 1:
        raise InputError(f"full_weight: {full_weight}; expected a weight in (0, 1] such as 0.5")
    planes = np.ascontiguousarray(r[..., None] if r.ndim == 2 else r)
    hw = planes.shape[:2]
    rv, vf, bins = np.empty_like(planes), np.empty(hw, np.float32), np.empty(hw, np.int32)
    counts = np.zeros((hw[0], levels), np.int64)
    _kernels.prepare_levels(planes, w, v, levels / full_weight, levels - 1, rv, vf, bins, counts)
    counts = counts.sum(axis=0)
    out = np.ones_like(planes)
    for j, sigma in enumerate(level_sigmas(levels, sigma_detail, sigma_smooth)):
        if not counts[j]:
            continue
        num = fast_gaussian(rv[..., 0] if r.ndim == 2 else rv, sigma)
        num = num[..., None] if num.ndim == 2 else num
        _kernels.take_level(out, num, fast_gaussian(vf, sigma), bins, j)  # out = num / den on this level
    _kernels.reset_invalid(out, v)
    return out[..., 0] if r.ndim == 2 else out


@dataclass(frozen=True)
class FilterSettings:
    """Parameters of Section 4's filter: NCC ``window`` (odd, pixels), weight ``levels``,
    Gaussian ``sigma_detail`` / ``sigma_smooth`` (pixels) and ``full_weight``; see
    :func:`weight_map` and :func:`adaptive_filter`."""

    window: int = NCC_WINDOW
    levels: int = 2
    sigma_detail: float = SIGMA_DETAIL
    sigma_smooth: float = SIGMA_SMOOTH
    full_weight: float = FULL_WEIGHT


def check_filter_settings(settings, name: str = "settings", *, allow_none: bool = False):
    """``settings`` if it is a :class:`FilterSettings` (or None, when ``allow_none``), else an
    InputError naming ``name``; the values inside are checked where they are used."""
    if settings is None and allow_none:
        return None
    if not isinstance(settings, FilterSettings):
        raise InputError(
            f"{name}: {type(settings).__name__} {settings!r:.40}; expected eri3d.FilterSettings(...)"
            + (" or None (no filtering)" if allow_none else "")
        )
    return settings


def filter_ratio(ratio, a, a_prime, *, valid=None, settings: FilterSettings = FilterSettings()):
    """Section 4 end to end: weight map of aligned A, A', then the adaptive filter of R.

    Returns ``(filtered ratio float32 shaped as ratio, weight (H, W) float32)``.
    """
    check_filter_settings(settings)
    weight = weight_map(a, a_prime, window=settings.window)
    filtered = adaptive_filter(
        ratio,
        weight,
        valid=valid,
        levels=settings.levels,
        sigma_detail=settings.sigma_detail,
        sigma_smooth=settings.sigma_smooth,
        full_weight=settings.full_weight,
    )
    return filtered, weight
