"""The README's real-photo example: the built-in smile mapped onto ``skimage.data.astronaut()``.

    python scripts/readme/astronaut_example.py [--keep DIR] [--match-histograms]

Needs the landmarks extra (``pip install -e '.[landmarks]'``) and OpenGL. Renders person
"erik" neutral (A) and smiling (A') with the demo's scene at 512 px, takes the astronaut
photo (public domain, ships with scikit-image) as B, and runs ``eri3d map2d`` on the three
PNGs with no point files: the 68 points are detected on each image, and the motion of
Step 2 is scaled to B's face (``--motion auto``); then again with ``--motion raw`` (the
paper's pixel motion) for comparison. Writes ``assets/readme/astronaut.png`` (A | A' | B over
B_g | B' | B' with raw motion, each cropped to the face and titled) and prints the commands, the
motion scaling, the detector's smile scores and mouth widths on every image, and timings.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from skimage import data
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.app.cli import app
from eri3d.io import figures
from eri3d.io.detect import FaceLandmarker
from eri3d.io.images import read_image, to_uint8_srgb, write_png
from eri3d.io.pointfiles import load_points
from eri3d.render import default_scene
from eri3d.validate.groundtruth import Person, Studio

PANEL = 320  # px, each panel of the figure
LABELS = ("A (render)", "A' (render)", "B (photo)", "B_g (warp only)", "B' (with ERI)", "B', --motion raw")


def face_crop(image: np.ndarray, xy: np.ndarray, pad: float = 0.35) -> np.ndarray:
    """A square sRGB uint8 crop around the points' bounding box (``pad`` of its size on each
    side), resized to PANEL x PANEL."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() * (0.5 + pad)
    x0, y0 = np.floor(centre - half).astype(int)
    x1, y1 = np.ceil(centre + half).astype(int)
    h, w = image.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    crop = to_uint8_srgb(image[y0:y1, x0:x1])
    return cv2.resize(crop, (PANEL, PANEL), interpolation=cv2.INTER_CUBIC if x1 - x0 < PANEL else cv2.INTER_AREA)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", type=Path, help="write the inputs and map2d's outputs here (default: a temp dir)")
    parser.add_argument("--match-histograms", action="store_true", help="pass --match-histograms to map2d")
    parser.add_argument("--out", type=Path, default=ROOT / "assets" / "readme" / "astronaut.png")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        studio = Studio(default_scene(512))
        write_png(work / "A.png", studio.shoot(Person("erik"), "neutral").linear)
        write_png(work / "A_prime.png", studio.shoot(Person("erik"), "smile").linear)
        write_png(work / "B.png", data.astronaut())  # uint8 sRGB, written as it is
        t_render = time.perf_counter() - t0

        out, out_raw = work / "map2d", work / "map2d_raw"
        argv = ["map2d", *(str(work / n) for n in ("A.png", "A_prime.png", "B.png"))]
        argv += ["--match-histograms"] if args.match_histograms else []
        t_map = []
        for extra in (["--out", str(out)], ["--out", str(out_raw), "--motion", "raw"]):  # raw: the paper's pixel motion
            t0 = time.perf_counter()
            result = CliRunner().invoke(app, argv + extra)
            t_map.append(time.perf_counter() - t0)
            if result.exit_code != 0:
                raise SystemExit(result.output)
            print("$ eri3d " + shlex.join(argv + extra).replace(str(work) + "/", ""))
            print("\n".join(line for line in result.output.splitlines() if not line.startswith("wrote ")))

        images = {n: read_image(work / f"{n}.png") for n in ("A", "A_prime", "B")}
        images["B_g"], images["B_prime"] = read_image(out / "B_g.png"), read_image(out / "B_prime.png")
        images["B_prime_raw"] = read_image(out_raw / "B_prime.png")
        pts = {n: load_points(out / f"{n}_points.json").xy for n in ("A", "A_prime", "B")}
        crop_of = {"A": pts["A"], "A_prime": pts["A"]} | {n: pts["B"] for n in ("B", "B_g", "B_prime", "B_prime_raw")}
        panels = [figures.Panel(face_crop(images[n], crop_of[n]), t) for n, t in zip(crop_of, LABELS)]
        figure = figures.grid([panels[:3], panels[3:]]).image  # two rows of three, titled
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_png(args.out, figure)
        print(f"wrote {args.out} ({figure.shape[1]}x{figure.shape[0]})")

        with FaceLandmarker() as lm:  # what the detector makes of the results
            for n in crop_of:
                found = lm.detect(images[n])
                if found is None:
                    print(f"  {n}: no face detected")
                    continue
                s = found.blendshapes
                width = np.hypot(*(found.points.xy[54] - found.points.xy[48]))
                print(
                    f"  {n}: mouthSmile L/R {s['mouthSmileLeft']:.2f}/{s['mouthSmileRight']:.2f}, "
                    f"jawOpen {s['jawOpen']:.2f}, mouth width {width:.1f} px"
                )
        print(f"timings: render A, A' {t_render:.1f} s; map2d (3 detections + mapping) {t_map[0]:.1f} s")


if __name__ == "__main__":
    main()
