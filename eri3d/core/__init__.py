"""The maths of the paper on numpy arrays: ratios (Eqs. 4, 5, 10), colour (Sections 3.1,
3.2), the Section 4 filter, the Delaunay warp, feature points, masked metrics and the
shared input validators. Imports nothing of eri3d but its errors."""

from .color import (
    linear_to_srgb,
    luma,
    match_histograms,
    match_histograms_shared,
    rgb_to_yuv,
    srgb_to_linear,
    yuv_to_rgb,
)
from .filtering import FilterSettings, adaptive_filter, filter_ratio, weight_map
from .metrics import masked_psnr, masked_ssim
from .points import IBUG68_NAMES, FeaturePoints, check_matching, check_points
from .ratio import MODES, ExpressionRatio, apply_ratio, compose_ratios, expression_ratio, ratio_to_display, scale_ratio
from .warp import PiecewiseAffineWarp, warp_image

__all__ = [
    "linear_to_srgb",
    "srgb_to_linear",
    "luma",
    "rgb_to_yuv",
    "yuv_to_rgb",
    "match_histograms",
    "match_histograms_shared",
    "FilterSettings",
    "adaptive_filter",
    "filter_ratio",
    "weight_map",
    "masked_psnr",
    "masked_ssim",
    "FeaturePoints",
    "IBUG68_NAMES",
    "check_matching",
    "check_points",
    "MODES",
    "ExpressionRatio",
    "apply_ratio",
    "compose_ratios",
    "expression_ratio",
    "ratio_to_display",
    "scale_ratio",
    "PiecewiseAffineWarp",
    "warp_image",
]
