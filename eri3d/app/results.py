"""Which files a result becomes. Every command writes through one
:class:`~eri3d.io.outputs.OutputFolder` (checked up front, atomic, never over an input)."""

from __future__ import annotations

from ..core.ratio import ratio_to_display
from ..image.mapping import MappingResult
from ..io.outputs import OutputFolder
from ..io.pointfiles import encode_points

MAPPING_FILES = ("B_g.png", "B_prime.png", "ERI.png", "weight.png", "B_g_points.json")


def stage_mapping(result: MappingResult, folder: OutputFolder) -> None:
    """Stage a 2D mapping's pictures in ``folder``:

    * ``B_g.png``, ``B_prime.png``: linear images as 8-bit sRGB (clipped to [0, 1]);
    * ``ERI.png``: the ratio as :func:`eri3d.core.ratio.ratio_to_display` shows it (ratio 1
      mid grey, log scale, 1/2 black, 2 white; per channel in rgb mode);
    * ``weight.png``: Section 4's weight, 0 black to 1 white (display values);
    * ``B_g_points.json``: B_g's feature points.
    """
    folder.check_names(MAPPING_FILES)
    folder.write_png("B_g.png", result.b_geometric)
    folder.write_png("B_prime.png", result.b_prime)
    folder.write_png("ERI.png", ratio_to_display(result.ratio), linear=False)
    folder.write_png("weight.png", result.weight, linear=False)
    folder.write_text("B_g_points.json", encode_points(result.points_bg))
