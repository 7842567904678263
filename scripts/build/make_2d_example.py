"""Write the bundled 2D example (``assets/examples/``): A, A', B images and their points.

    python scripts/build/make_2d_example.py

Renders person A neutral and smiling and person B neutral with the demo's camera and lights
(exact Lambert, 256 px, saved as 8-bit sRGB PNG) and saves the visible feature points of
each as eri3d JSON, so that ``eri3d map2d`` can be tried on files::

    eri3d map2d assets/examples/a.png assets/examples/a_prime.png assets/examples/b.png \\
        --points-a assets/examples/a.json --points-a-prime assets/examples/a_prime.json \\
        --points-b assets/examples/b.json --out eri3d-map2d
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.app.demo import DemoSettings
from eri3d.core.points import FeaturePoints
from eri3d.io.images import write_png  # noqa: E402
from eri3d.io.pointfiles import save_points  # noqa: E402


def main() -> None:
    settings = DemoSettings.quick()
    studio = settings.studio()
    shots = {
        "a": studio.shoot(settings.person_a, "neutral", "lambert"),
        "a_prime": studio.shoot(settings.person_a, "smile", "lambert"),
        "b": studio.shoot(settings.person_b, "neutral", "lambert"),
    }
    used = np.logical_and.reduce([s.visible for s in shots.values()])
    names = tuple(n for n, u in zip(studio.point_names, used) if u)
    out = ROOT / "assets" / "examples"
    for name, shot in shots.items():
        write_png(out / f"{name}.png", shot.linear)
        save_points(
            out / f"{name}.json", FeaturePoints(names, shot.points[used]), image_size=(settings.size, settings.size)
        )
    print(f"wrote {len(shots)} images and point files ({len(names)} points each) to {out}")


if __name__ == "__main__":
    main()
