"""The README's "driven by a photo" figure: ``skimage.data.astronaut()`` (public domain)
driving diego's wrinkle maps through ``eri3d animate --from-photo``.

Reads the photo's weights as the command does (its default driver), renders the front view
at ``--size`` px and assembles ``assets/readme/photo_wrinklemaps.png``
(:func:`eri3d.app.report.wrinkle_figure`, titled): the photo cropped to the detected points
| geometry only | wrinkle maps | wrinkled mesh at the weights read. Prints the weights and
the scores. Needs the ``landmarks`` extra.

Run: ``python scripts/readme/photo_example.py [--size 384] [--out assets/readme/photo_wrinklemaps.png]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import eri3d.app.cli  # noqa: E402,F401  (the commands first: from_photo alone would import them half-made)
from eri3d.app.demo import astronaut_photo  # noqa: E402
from eri3d.app.from_photo import detection_tiles, read_photo_expression, wrinkle_panels, wrinkle_ratio  # noqa: E402
from eri3d.app.report import wrinkle_figure  # noqa: E402
from eri3d.core.color import linear_to_srgb  # noqa: E402
from eri3d.faces.albedo import skin_albedo  # noqa: E402
from eri3d.faces.model import load_face_model  # noqa: E402
from eri3d.io.images import encode_png, write_png  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=384)
    ap.add_argument("--target", default="diego")
    ap.add_argument("--out", type=Path, default=ROOT / "assets" / "readme" / "photo_wrinklemaps.png")
    args = ap.parse_args(argv)
    model = load_face_model()
    with tempfile.TemporaryDirectory() as tmp:
        photo = write_png(Path(tmp) / "astronaut.png", astronaut_photo())
        expr = read_photo_expression(photo, None, model)  # the command's default driver
    albedo = skin_albedo(model.identity_tone(args.target), size=1024, model=model)
    ratio, _ = wrinkle_ratio(model, args.target, expr.weights, size=1024, subdivisions=2, mode="product")
    front = {"front": 0.0}
    rows, picture, _ = wrinkle_panels(
        model, args.target, expr.weights, albedo, ratio.ratio, size=args.size, subdivisions=2, views=front
    )
    det = linear_to_srgb(np.clip(detection_tiles(expr, args.size)[0], 0, 1))
    title = f"the astronaut photo's expression on {args.target}"
    figure = wrinkle_figure(picture, title=title, photo=det).image
    args.out.write_bytes(encode_png(figure))
    top = sorted(expr.weights.items(), key=lambda kv: -kv[1])[:8]
    print("weights:", ", ".join(f"{k} {v:.2f}" for k, v in top))
    print(json.dumps(rows, indent=1))
    print(f"wrote {args.out} ({figure.shape[1]}x{figure.shape[0]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
