"""The README's "driven by a photo" figure: ``skimage.data.astronaut()`` (public domain)
driving diego's wrinkle maps through ``eri3d animate --from-photo``.

Writes the photo to a temporary folder, runs the command there (front and 3/4 renders at
``--size`` px), and assembles ``assets/readme/photo_wrinklemaps.png``: the photo cropped
to the detected points | geometry only | wrinkle maps | wrinkled mesh at the weights read
(front view). Prints the weights and the scores. Needs the ``landmarks`` extra.

Run: ``python scripts/photo_example.py [--size 384] [--out assets/readme/photo_wrinklemaps.png]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from eri3d.app.demo import astronaut_photo  # noqa: E402
from eri3d.app.from_photo import animate_photo  # noqa: E402
from eri3d.app.report import labelled_row  # noqa: E402
from eri3d.io.images import encode_png, read_image, write_png  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=384)
    ap.add_argument("--target", default="diego")
    ap.add_argument("--out", type=Path, default=ROOT / "assets" / "readme" / "photo_wrinklemaps.png")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        photo = write_png(Path(tmp) / "astronaut.png", astronaut_photo())
        doc = animate_photo(photo, args.target, Path(tmp) / "out", size=args.size)
        det = read_image(Path(tmp) / "out" / "detection.png", linear=False)
        renders = read_image(Path(tmp) / "out" / "renders.png", linear=False)
    s = args.size
    front = [renders[:s, k * s : (k + 1) * s] for k in range(3)]
    det = det[:, : det.shape[0]] if det.shape[1] > det.shape[0] else det
    picture = labelled_row([det, *front], ["photo (68 points)", "geometry only", "wrinkle maps", "wrinkled mesh"])
    args.out.write_bytes(encode_png(picture))
    top = sorted(doc["weights"].items(), key=lambda kv: -kv[1])[:8]
    print("weights:", ", ".join(f"{k} {v:.2f}" for k, v in top))
    print(json.dumps(doc["psnr_db_srgb"], indent=1))
    print(f"wrote {args.out} ({np.asarray(picture).shape[1]}x{np.asarray(picture).shape[0]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
