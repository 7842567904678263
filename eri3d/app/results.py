"""Which files a result becomes. Every command writes through one
:class:`~eri3d.io.outputs.OutputFolder` (checked up front, atomic, never over an input)."""

from __future__ import annotations

import numpy as np

from ..core.color import linear_to_srgb
from ..core.ratio import ratio_to_display
from ..image.mapping import MappingResult
from ..io.images import encode_png
from ..io.outputs import OutputFolder
from ..io.pointfiles import encode_points

MAPPING_FILES = ("B_g.png", "B_prime.png", "ERI.png", "weight.png", "B_g_points.json", "overview.png")
OVERVIEW_HEIGHT = 384
"""Pixels: the panels' height in ``overview.png`` (at most; smaller inputs stay as they are)."""


def overview(result: MappingResult, b=None) -> np.ndarray:
    """uint8 sRGB, titled: A and A' aligned to B_g, the ERI (log-scale colour bar) and
    Section 4's weight above B (``b``, linear, when given), B_g and B', all cropped around
    B_g's feature points."""
    from ..io import figures

    def shown(image):
        return linear_to_srgb(np.clip(image, 0.0, 1.0))

    xy = result.points_bg.xy
    h, w = result.b_geometric.shape[:2]
    mask = np.zeros((h, w), bool)
    lo, hi = np.floor(xy.min(axis=0)).astype(int), np.ceil(xy.max(axis=0)).astype(int)
    mask[max(lo[1], 0) : max(hi[1], 0) + 1, max(lo[0], 0) : max(hi[0], 0) + 1] = True
    box = figures.crop_box([mask], margin=0.3)
    crop = lambda im: figures.crop(im, box)  # noqa: E731
    top = [
        figures.Panel(crop(shown(result.a_aligned)), "A (aligned)") if result.a_aligned is not None else None,
        figures.Panel(crop(shown(result.a_prime_aligned)), "A' (aligned)")
        if result.a_prime_aligned is not None
        else None,
        figures.Panel(crop(ratio_to_display(result.ratio)), "ERI A'/A", ratio=True),
        figures.Panel(crop(np.clip(result.weight, 0, 1)), "weight 1-c"),
    ]
    bottom = [
        figures.Panel(crop(shown(b)), "B") if b is not None else None,
        figures.Panel(crop(shown(result.b_geometric)), "B_g (warp only)"),
        figures.Panel(crop(shown(result.b_prime)), "B' (with ERI)"),
    ]
    ch, cw = box[1] - box[0], box[3] - box[2]
    s = min(1.0, OVERVIEW_HEIGHT / ch)
    return figures.grid([top, bottom], panel_size=(round(cw * s), round(ch * s))).image


def stage_mapping(result: MappingResult, folder: OutputFolder, b=None) -> None:
    """Stage a 2D mapping's pictures in ``folder``:

    * ``B_g.png``, ``B_prime.png``: linear images as 8-bit sRGB (clipped to [0, 1]);
    * ``ERI.png``: the ratio as :func:`eri3d.core.ratio.ratio_to_display` shows it (ratio 1
      mid grey, log scale, 1/2 black, 2 white; per channel in rgb mode);
    * ``weight.png``: Section 4's weight, 0 black to 1 white (display values);
    * ``B_g_points.json``: B_g's feature points;
    * ``overview.png``: the titled figure of :func:`overview` (``b``: the input B, linear).
    """
    folder.check_names(MAPPING_FILES)
    folder.write_png("B_g.png", result.b_geometric)
    folder.write_png("B_prime.png", result.b_prime)
    folder.write_png("ERI.png", ratio_to_display(result.ratio), linear=False)
    folder.write_png("weight.png", result.weight, linear=False)
    folder.write_text("B_g_points.json", encode_points(result.points_bg))
    folder.write_bytes("overview.png", encode_png(overview(result, b)))
