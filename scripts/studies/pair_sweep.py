"""How much the ERI helps depends on how alike A and B are (the paper's Eq. 8).

    python scripts/studies/pair_sweep.py [--size 256] [--cases smile frown]

For several (A, B) pairs of built-in people, runs the demo's cases under exact Lambert
shading, in image space (Steps 1-5) and in texture space (use (b): the detail ERI in B's
albedo, front view; use (a): appearance textures, compared in UV), and prints PSNR (dB)
of geometry only and with the ERI against the ground truth in the wrinkle region.
Nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from eri3d.app.demo import CASES, DemoSettings, run_demo  # noqa: E402
from eri3d.faces import load_face_model  # noqa: E402

PAIRS = [
    ("erik", "diego"),
    ("diego", "kenji"),
    ("margaret", "priya"),
    ("erik", "amara"),
    ("kenji", "amara"),
    ("amara", "priya"),
    ("tunde", "erik"),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--cases", nargs="+", default=["smile", "frown", "sad"])
    args = parser.parse_args()
    model = load_face_model()
    cases = tuple(c for c in CASES if c.name in args.cases)
    print("PSNR (dB) in the wrinkle region: geometry only -> with the ERI")
    print("| A -> B | case | image space | texture (b), front | texture (a), UV |\n|---|---|---:|---:|---:|")
    for a, b in PAIRS:
        settings = DemoSettings.quick(size=args.size, identity_a=a, identity_b=b, shadings=("lambert",), cases=cases)
        settings = replace(settings, relighting=(), viewer_case=None)
        result = run_demo(settings, studio=settings.studio(model=model))
        for out in result.image:
            img = next(s for s in out.scores if s.region == "expression")
            rows = result.texture[out.case.name].rows
            b_ = next(
                r for r in rows if r["method"] == "shaded (b)" and r["view"] == "front" and r["region"] == "expression"
            )
            a_ = next(
                r
                for r in rows
                if r["method"] == "appearance (a)" and r["view"] == "texture" and r["region"] == "expression"
            )
            cells = [
                f"{x['psnr_geometric']:.2f} -> {x['psnr_eri']:.2f}"
                for x in ({"psnr_geometric": img.psnr_geometric, "psnr_eri": img.psnr_eri}, b_, a_)
            ]
            print(f"| {a} -> {b} | {out.case.name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
