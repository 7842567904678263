"""Expression ratio images: Eqs. (4), (5) and (10), Sections 3.1 and 3.2.

An ERI is ``R = A' / A`` of two aligned linear-light images of the same face, neutral
(A) and with an expression (A'). Under the Lambertian model (Eqs. 1-4) it depends only on
normals and lights, not on albedo, so ``B' = R * B`` transfers the shading change to
another face B (Eq. 10).

Four modes. Section 3.2 (the paper's preferred mode) takes "the ratio image only for the
Y component" of YUV (:data:`eri3d.core.color.YUV_FROM_RGB`), maps it "to the Y component
of the input image" and converts back to RGB. In linear light that sentence has two
readings, which differ only in how the one Y ratio ``R_Y = Y(A') / Y(A)`` is applied:

* ``"luma"``, reading (ii): ``B' = R_Y * B`` on every RGB channel. B's Y is scaled by
  ``R_Y`` and its chromaticity (``R : G : B``) is kept; U and V scale with Y. This is what
  a change of shading does to a Lambertian surface under white light (Eq. 5), and the
  default of :func:`eri3d.image.mapping.map_expression` and of ``eri3d map2d``.
* ``"yuv"``, reading (i), the literal one: B to YUV, ``Y' = R_Y * Y`` with U and V kept,
  back to RGB. Keeping U, V while Y changes adds ``(R_Y - 1) Y`` to every channel, a
  shift of chromaticity in linear light: where B darkens (``R_Y < 1``) the same amount
  leaves every channel, so skin turns more saturated (its blue channel goes below 0 and
  is clipped) and creases and shadows turn dark red or orange; where it brightens, skin
  turns whitish.
* ``"rgb"`` (Section 3.1, coloured lights): one ratio per R, G, B channel, each applied
  to its own channel.
* ``"single"`` (Section 3.1, lights that share one colour): one ratio of the channel
  sums ``sum_c A'_c / sum_c A_c``, applied to every channel. Under lights of one colour
  the three per-channel ratios are equal, and equal to this one (and to ``R_Y``).

``"luma"`` and ``"yuv"`` compute the same ratio array; the mode recorded in the
:class:`ExpressionRatio` says how it is applied. ``scripts/studies/ratio_modes.py`` scores every
mode against rendered ground truth.

Ratios are float32 with a boolean validity mask: a pixel is invalid where a denominator
is below ``dark_threshold`` (linear light); invalid pixels hold 1.0 ("no change").
Finite inputs never give NaN or Inf: ratios are clipped to ``[0, max_ratio]``.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np

from ..errors import InputError
from . import _filter_kernels
from . import _ratio_kernels as _kernels
from .checks import FLOAT32_MAX, check_float32_range, check_image, check_memory

Mode = Literal["luma", "yuv", "rgb", "single"]
MODES = ("luma", "yuv", "rgb", "single")
_LUMA_MODES = ("luma", "yuv")  # modes whose ratio is the ratio of Y
DARK_THRESHOLD = 1e-3
MAX_RATIO = 1e3


class ExpressionRatio(NamedTuple):
    """An ERI: ``ratio`` float32 ``(H, W)`` (modes luma/yuv/single, or grey inputs) or
    ``(H, W, 3)`` (mode rgb); ``valid`` bool ``(H, W)``; ``mode`` one of :data:`MODES`."""

    ratio: np.ndarray
    valid: np.ndarray
    mode: str


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _channels(image: np.ndarray) -> int:
    return 1 if image.ndim == 2 else image.shape[2]


def _check_mode(mode) -> None:
    if mode not in MODES:
        raise InputError(f"mode: {mode!r}; expected one of {', '.join(MODES)}")


def expression_ratio(
    a, a_prime, *, mode: Mode = "luma", dark_threshold: float = DARK_THRESHOLD, max_ratio: float = MAX_RATIO
) -> ExpressionRatio:
    """The expression ratio image ``R = A' / A`` (Eq. 4, computed as in Step 4).

    Parameters
    ----------
    a, a_prime : (H, W) or (H, W, 3) float array
        Aligned neutral and expression images, linear light, same shape.
    mode : {"luma", "yuv", "rgb", "single"}
        See the module docstring. Grey inputs give the same ``(H, W)`` ratio in every mode.
    dark_threshold : float
        A pixel is invalid where the denominator (Y, channel sum, or any RGB channel) is
        below this linear value (default 1e-3, about 8-bit sRGB code 1): a ratio there is
        noise. Invalid pixels hold 1.0.
    max_ratio : float
        Ratios are clipped to ``[0, max_ratio]`` (default 1e3) so no Inf can appear.

    Returns
    -------
    ExpressionRatio
        ``ratio`` float32 ``(H, W)`` or ``(H, W, 3)`` (mode rgb), ``valid`` bool ``(H, W)``.
    """
    _check_mode(mode)
    a = check_image(a, "a")
    a_prime = check_image(a_prime, "a_prime")
    if a.shape != a_prime.shape:
        raise InputError(f"a_prime: shape {a_prime.shape} differs from a {a.shape}; expected aligned images")
    if not _is_number(dark_threshold) or not dark_threshold > 0:
        raise InputError(f"dark_threshold: {dark_threshold!r}; expected a positive linear value such as 1e-3")
    if not _is_number(max_ratio) or not 0 < max_ratio <= FLOAT32_MAX:
        raise InputError(f"max_ratio: {max_ratio!r}; expected a finite positive number such as 1e3")
    kind = 0 if (a.ndim == 2 or mode in _LUMA_MODES) else (1 if mode == "single" else 2)
    planes = [np.ascontiguousarray(x[..., None] if x.ndim == 2 else x) for x in (a, a_prime)]
    ratio = np.empty(a.shape[:2] + (a.shape[2] if kind == 2 else 1,), np.float32)
    valid = np.empty(a.shape[:2], bool)
    _filter_kernels.ratio(*planes, kind, float(dark_threshold), float(max_ratio), ratio, valid)
    return ExpressionRatio(ratio[..., 0] if kind != 2 else ratio, valid, mode)


def _check_finite_ratio(r: np.ndarray) -> None:
    if not np.all(np.isfinite(r)) or r.min(initial=0.0) < 0:
        raise InputError("ratio: contains NaN, Inf or negative values; expected finite ratios >= 0")


def _ratio_array(ratio, name: str = "ratio") -> np.ndarray:
    """A ratio image as float64: real numbers, (H, W) or (H, W, 3), non-empty, finite, >= 0."""
    r = np.asarray(ratio)
    if r.dtype.kind not in "fiu" or not (r.ndim == 2 or (r.ndim == 3 and r.shape[2] == 3)) or r.size == 0:
        raise InputError(f"{name}: {r.dtype} {r.shape}; expected a non-empty real (H, W) or (H, W, 3) ratio image")
    check_float32_range(r, name, "finite ratios >= 0")
    r = r.astype(np.float64)
    _check_finite_ratio(r)
    return r


def _check_ratio(ratio, image: np.ndarray, mode: str) -> np.ndarray:
    r = _ratio_array(ratio).astype(np.float32)
    expected = image.shape if (mode == "rgb" and image.ndim == 3) else image.shape[:2]
    if r.shape != expected:
        raise InputError(f"ratio: shape {r.shape}; expected {expected} for a {image.shape} image in mode {mode!r}")
    _check_finite_ratio(r)
    return r


def apply_ratio(image, ratio, *, mode: Mode | None = None) -> np.ndarray:
    """``B' = R * B`` (Eqs. 5, 10; Step 5) in the ratio's mode.

    * ``"rgb"``: each channel times its own ratio (Section 3.1).
    * ``"single"`` and ``"luma"``: every channel times the one ratio (for ``"luma"``,
      reading (ii) of Section 3.2: Y scaled, chromaticity kept).
    * ``"yuv"``: B to YUV, ``Y' = R * Y`` with U, V kept, back to RGB (reading (i) of
      Section 3.2). Since RGB is linear in YUV this adds ``(R - 1) Y`` to every channel,
      which goes below zero for saturated colours under ``R < 1``; such values are
      clipped to 0.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) float array, linear light.
    ratio : ExpressionRatio, or an array (H, W), or (H, W, 3) in mode rgb; float, finite, >= 0.
    mode : {"luma", "yuv", "rgb", "single"}, optional
        Default: the ExpressionRatio's own mode, or "luma" for a bare array. An
        ExpressionRatio of another mode is refused (its ratio means something else).

    Returns
    -------
    float32 array, shape of ``image``, linear light (may exceed 1 where ``R > 1``).
    """
    if isinstance(ratio, ExpressionRatio):
        if mode is not None and mode != ratio.mode:
            raise InputError(
                f"mode: {mode!r} differs from the ExpressionRatio's mode {ratio.mode!r}; "
                "apply a ratio in the mode it was computed in"
            )
        mode, ratio = ratio.mode, ratio.ratio
    mode = "luma" if mode is None else mode
    _check_mode(mode)
    img = np.asarray(image)
    r = np.asarray(ratio)
    if img.dtype != np.float32 or r.dtype != np.float32 or img.ndim not in (2, 3) or r.ndim not in (2, 3):
        img = check_image(image, "image")  # the slow path: full checks and conversions
        r = _check_ratio(ratio, img, mode)
    expected = img.shape if (mode == "rgb" and img.ndim == 3) else img.shape[:2]
    if r.shape != expected or not (img.ndim == 2 or img.shape[2] == 3) or min(img.shape[:2]) < 1:
        check_image(image, "image")
        _check_ratio(ratio, img, mode)  # raises with the message naming the shapes
    check_memory(img.shape[0] * img.shape[1], 8 * _channels(img), "image", "applying the ratio")
    planes = np.ascontiguousarray(img[..., None] if img.ndim == 2 else img)
    rr = np.ascontiguousarray(r[..., None] if r.ndim == 2 else r)
    yuv = mode == "yuv" and img.ndim == 3
    out = np.empty_like(planes)  # numpy's allocation: huge pages (see eri3d.core._ratio_kernels)
    if not yuv and rr.shape == planes.shape:  # element by element: the flat, vectorised kernel
        a, b = planes.reshape(-1), rr.reshape(-1)
        _, worst_image, worst_ratio = _kernels.apply_flat(a, b, a.view(np.uint32), b.view(np.uint32), out.reshape(-1))
    else:  # (H, W, 3) by (H, W, 1): one ratio per pixel, pixels interleaved
        a, b = planes.reshape(-1), rr.reshape(-1)
        _, worst_image, worst_ratio = _kernels.apply(a, b, a.view(np.uint32), b.view(np.uint32), yuv, out.reshape(-1))
    if worst_image >= _kernels.BAD_BITS:
        check_image(image, "image")  # raises, naming what is wrong (or passes for -0.0)
    if worst_ratio >= _kernels.BAD_BITS:
        _check_finite_ratio(r)
    # the worst bit patterns of valid inputs are their maxima: R * B (or B + (R - 1) Y) may overflow float32
    top_image, top_ratio = (float(np.array(b, np.uint32).view(np.float32)) for b in (worst_image, worst_ratio))
    if top_image * (1.0 + top_ratio) > FLOAT32_MAX and not np.all(np.isfinite(out)):
        raise InputError(
            f"ratio: R * image overflows float32 (image up to {top_image:.3g}, ratio up to {top_ratio:.3g}); "
            "expected ratios and images whose product is finite"
        )
    return out[..., 0] if img.ndim == 2 else out


def scale_ratio(ratio, intensity: float) -> np.ndarray:
    """A partial (or exaggerated) expression: ``R ** t`` with ``t = intensity``.

    ``t = 0`` is no change (all ones), ``t = 1`` the full ERI, ``0 < t < 1`` a partial
    expression, ``t > 1`` an exaggerated one. Why a power and not ``1 + t (R - 1)``:
    shading changes combine multiplicatively (Eq. 5), so the natural interpolation is
    linear in ``log R``. The power stays positive for every ``t`` (the linear form goes
    negative for ``t > 1 / (1 - R)``), treats darkening and brightening symmetrically
    (``R = 1/2`` and ``R = 2`` move by equal log amounts), and its exponents add:
    ``R**s * R**t = R**(s + t)``, so applying half an expression twice is the whole one.
    Both forms agree to first order where ``R`` is near 1.

    Returns float32, shape of ``ratio``; invalid pixels (1.0) stay 1.0.
    """
    r = _ratio_array(ratio)
    if isinstance(intensity, bool) or not isinstance(intensity, (int, float, np.integer, np.floating)):
        raise InputError(f"intensity: {intensity!r}; expected a finite number (0 = none, 1 = full)")
    if not np.isfinite(intensity):
        raise InputError(f"intensity: {intensity}; expected a finite number (0 = none, 1 = full)")
    with np.errstate(divide="ignore", over="ignore"):  # 0 ** negative t, or R ** large t, is inf; clip it
        out = np.power(r, float(intensity))
    return np.clip(out, 0.0, MAX_RATIO).astype(np.float32)


def compose_ratios(*ratios: ExpressionRatio, intensities=None) -> ExpressionRatio:
    """Several expressions at once (the paper's Figure 8, a frown onto a smile):
    ``R = prod_i R_i ** t_i``.

    The ERIs must already be in one frame (warped onto the same feature points) and
    share one mode. A product, because each ERI multiplies the shading it finds (Eq. 5):
    applying ``R_1`` then ``R_2`` to B gives ``R_2 R_1 B``, and where the expressions
    live in separate regions (each ratio 1 outside its own) the product is each
    expression in its own region, the "sum of the two expressions" of Figure 8. A pixel
    is valid only if it is valid in every ERI.

    Parameters
    ----------
    *ratios : ExpressionRatio
        At least one; same shape and mode.
    intensities : sequence of float, optional
        One ``t_i`` per ERI (see :func:`scale_ratio`); default all 1.
    """
    if not ratios:
        raise InputError("ratios: expected at least one ExpressionRatio")
    for i, e in enumerate(ratios):
        if not isinstance(e, ExpressionRatio):
            raise InputError(f"ratios[{i}]: {type(e).__name__}; expected an ExpressionRatio (from expression_ratio)")
        _ratio_array(e.ratio, f"ratios[{i}].ratio")
        if np.shape(e.valid) != np.shape(e.ratio)[:2] or np.asarray(e.valid).dtype != bool:
            raise InputError(
                f"ratios[{i}].valid: {np.asarray(e.valid).dtype} {np.shape(e.valid)}; expected a bool "
                f"{np.shape(e.ratio)[:2]} mask"
            )
    try:
        t = [1.0] * len(ratios) if intensities is None else [float(v) for v in intensities]
    except (TypeError, ValueError):
        raise InputError(f"intensities: {intensities!r}; expected one number per ratio") from None
    if len(t) != len(ratios):
        raise InputError(f"intensities: {len(t)} values for {len(ratios)} ratios; expected one per ratio")
    if not all(np.isfinite(t)):
        raise InputError(f"intensities: {t}; expected finite numbers (0 = none, 1 = full)")
    first = ratios[0]
    for i, e in enumerate(ratios[1:], start=1):
        if np.shape(e.ratio) != np.shape(first.ratio) or e.mode != first.mode:
            raise InputError(
                f"ratios[{i}]: shape {np.shape(e.ratio)} mode {e.mode!r} differ from ratios[0] "
                f"{np.shape(first.ratio)} {first.mode!r}; expected ERIs in one frame and one mode"
            )
    _check_mode(first.mode)
    product = np.ones(np.shape(first.ratio), dtype=np.float64)
    valid = np.ones(np.shape(first.valid), dtype=bool)
    for e, ti in zip(ratios, t):
        product *= scale_ratio(e.ratio, ti)
        valid &= e.valid
    product = np.clip(product, 0.0, MAX_RATIO)
    product[~valid] = 1.0
    return ExpressionRatio(product.astype(np.float32), valid, first.mode)


def ratio_to_display(ratio, *, max_ratio: float = 2.0) -> np.ndarray:
    """A viewable picture of an ERI (as the paper's Figure 3, right).

    Each channel is mapped log-scaled to display values in [0, 1]:
    ``0.5 + 0.5 * clip(log(R) / log(max_ratio), -1, 1)``, so ratio 1 is mid grey (8-bit
    code 128), ``max_ratio`` (default 2) and above white, ``1 / max_ratio`` and below
    black. The values are display (sRGB-encoded) codes: write with
    ``write_png(..., linear=False)``. A ``(H, W, 3)`` ratio gives a colour picture.
    """
    r = np.asarray(ratio, dtype=np.float64)
    if not max_ratio > 1:
        raise InputError(f"max_ratio: {max_ratio}; expected a number > 1 such as 2")
    with np.errstate(divide="ignore", invalid="ignore"):
        logr = np.log(np.nan_to_num(r, nan=1.0, posinf=max_ratio, neginf=0.0))
    return (0.5 + 0.5 * np.clip(logr / np.log(max_ratio), -1.0, 1.0)).astype(np.float32)
