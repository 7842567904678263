"""Scoring against rendered ground truth: PSNR and SSIM of candidate images on the face and
on the expression's region (:mod:`eri3d.faces.regions`).

One module for every comparison the toolkit reports (demo, dataset score, validation):
images are compared display-encoded in [0, 1] (what a viewer sees), on masks that exclude
the background and silhouettes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.metrics import masked_psnr, masked_ssim

__all__ = ["CaseScores", "compare_to_truth", "MIN_REGION_PIXELS"]

MIN_REGION_PIXELS = 16
"""A region with fewer pixels is not scored (its SSIM and PSNR would be noise)."""


@dataclass
class CaseScores:
    """Scores of one case, shading and region: PSNR in dB, SSIM in [-1, 1], of the
    geometric warp alone (``*_geometric``) and with the ERI (``*_eri``)."""

    case: str
    shading: str
    region: str  # "face" or "expression"
    pixels: int
    psnr_geometric: float
    psnr_eri: float
    ssim_geometric: float
    ssim_eri: float


def compare_to_truth(
    case: str, shading: str, geometric: np.ndarray, eri: np.ndarray, truth: np.ndarray, regions: dict[str, np.ndarray]
) -> list[CaseScores]:
    """PSNR/SSIM of ``geometric`` and ``eri`` against ``truth`` on each named mask of
    ``regions`` (all (H, W[, 3]) display-encoded float in [0, 1]; masks (H, W) bool).
    Regions with fewer than :data:`MIN_REGION_PIXELS` pixels are skipped."""
    out = []
    for region, mask in regions.items():
        if int(mask.sum()) < MIN_REGION_PIXELS:
            continue
        out.append(
            CaseScores(
                case,
                shading,
                region,
                int(mask.sum()),
                masked_psnr(geometric, truth, mask),
                masked_psnr(eri, truth, mask),
                masked_ssim(geometric, truth, mask),
                masked_ssim(eri, truth, mask),
            )
        )
    return out
