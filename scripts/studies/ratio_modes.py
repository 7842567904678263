"""Which ratio mode is right: every mode of :mod:`eri3d.core.ratio` scored against ground truth.

    python scripts/studies/ratio_modes.py [--size 256] [--pairs erik:diego,margaret:priya]

Runs the demo (:func:`eri3d.app.demo.run_demo`, exact Lambert shading, white lights) once
per ratio mode and prints PSNR (dB) and SSIM of B' against the rendered ground truth, in
the expression's wrinkle region and over the face, per expression, and the mean over the
cases. The geometric warp alone (B_g) is the same for every mode and printed once.
Nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from eri3d.app.demo import DemoSettings, run_demo  # noqa: E402
from eri3d.core.ratio import MODES  # noqa: E402


def scores(size: int, identity_a: str, identity_b: str):
    """{mode: {(case, region): CaseScores}} under Lambert shading."""
    base = DemoSettings.quick(size=size, identity_a=identity_a, identity_b=identity_b, shadings=("lambert",))
    studio = base.studio()
    out = {}
    for mode in MODES:
        settings = DemoSettings.quick(
            size=size, identity_a=identity_a, identity_b=identity_b, shadings=("lambert",), mode=mode
        )
        outputs = run_demo(settings, studio=studio)
        out[mode] = {(s.case, s.region): s for o in outputs for s in o.scores}
    return out


def _cell(psnr: float, ssim: float) -> str:
    return f"{psnr:.2f}/{ssim:.4f}".rjust(14)


def print_table(table, identity_a: str, identity_b: str, size: int) -> None:
    modes = list(table)
    keys = list(table[modes[0]])
    print(f"\n{identity_a} -> {identity_b}, {size} px, Lambert: PSNR dB / SSIM of B' against the ground truth")
    head = f"{'case':<17}{'region':<11}{'B_g':>14}" + "".join(f"{m:>14}" for m in modes)
    print(head)
    print("-" * len(head))
    for region in ("expression", "face"):
        rows = [k for k in keys if k[1] == region]
        for key in rows:
            g = table[modes[0]][key]
            cells = "".join(_cell(table[m][key].psnr_eri, table[m][key].ssim_eri) for m in modes)
            print(f"{key[0]:<17}{region:<11}{_cell(g.psnr_geometric, g.ssim_geometric)}{cells}")

        def mean(mode, attr, rows=rows):
            return float(np.mean([getattr(table[mode][k], attr) for k in rows]))

        geometric = _cell(mean(modes[0], "psnr_geometric"), mean(modes[0], "ssim_geometric"))
        cells = "".join(_cell(mean(m, "psnr_eri"), mean(m, "ssim_eri")) for m in modes)
        print(f"{'mean':<17}{region:<11}{geometric}{cells}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256, help="render size in pixels (default 256)")
    parser.add_argument("--pairs", default="erik:diego", help="comma-separated A:B identities (default erik:diego)")
    args = parser.parse_args()
    for pair in args.pairs.split(","):
        a, b = pair.split(":")
        print_table(scores(args.size, a, b), a, b, args.size)


if __name__ == "__main__":
    main()
