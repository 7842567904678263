"""How much the ERI helps depends on how alike A and B are (the paper's Eq. 8).

    python scripts/pair_sweep.py [--size 256]

For several (A, B) pairs of built-in people, runs the demo's smile and frown cases under
exact Lambert shading and prints PSNR (dB) of B_g and of the ERI result against the
ground truth, in the wrinkle region and over the face. Nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from eri3d.app.demo import CASES, DemoSettings, run_demo  # noqa: E402
from eri3d.faces import load_face_model  # noqa: E402

PAIRS = [
    ("erik", "diego"),
    ("diego", "kenji"),
    ("margaret", "priya"),
    ("erik", "amara"),
    ("kenji", "amara"),
    ("priya", "amara"),
    ("amara", "priya"),
    ("tunde", "erik"),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    args = parser.parse_args()
    model = load_face_model()
    cases = tuple(c for c in CASES if c.name in ("smile", "frown"))
    print(f"{'A -> B':18s} {'case':6s} {'region B_g':>10s} {'region ERI':>10s} {'face B_g':>9s} {'face ERI':>9s}")
    for a, b in PAIRS:
        settings = DemoSettings.quick(size=args.size, identity_a=a, identity_b=b, shadings=("lambert",), cases=cases)
        for out in run_demo(settings, studio=settings.studio(model=model)):
            face, region = out.scores
            print(
                f"{a + ' -> ' + b:18s} {out.case.name:6s} {region.psnr_geometric:10.2f} {region.psnr_eri:10.2f} "
                f"{face.psnr_geometric:9.2f} {face.psnr_eri:9.2f}"
            )


if __name__ == "__main__":
    main()
