"""How well a photo drives the wrinkle maps (issue 14, item 5), measured on renders.

A "photo" is a render of a built-in person A (wrinkles on, the demo's lights, front view)
at a preset expression with known weights ``w``. MediaPipe's FaceLandmarker reads its 52
blendshape scores; :func:`eri3d.faces.driver.weights_from_scores` turns them into weights
``w_hat`` (raw scores, or referenced to a render of A's neutral face, with and without a
dead zone). B's wrinkle maps are composed at ``w_hat`` on B's smooth expression at ``w_hat``
and compared, in texture space (Lambert shading under the maps' baking rig), with B's
wrinkled mesh at the *true* ``w``: the whole chain photo -> weights -> geometry + creases.

The ``calibrated`` driver (:class:`eri3d.faces.driver.DriverCalibration`) is evaluated on
held-out identities only: for each person A it is refitted on the stored training samples
(``--samples``, written by ``scripts/build/fit_driver_calibration.py``) of the other identities,
never with the shipped calibration (fitted on all seven, A included). A second calibrated
row also leaves out every training render whose expression involves the photo's preset
(the training data hold the presets at other intensities and in mixtures, a prior the
first row benefits from).

Printed per driver (mean over A x expression, n = persons x expressions):

* ``|w_hat - w|_1``: the sum of absolute weight errors over the model's 52 blendshapes;
* shading PSNR (dB, data range 1) in the wrinkle regions of the true expression, for the
  smooth mesh at ``w_hat`` (geometry only) and with the composed maps (``maps``); the
  ``oracle`` row composes at the true ``w``.

Run: ``python scripts/studies/photo_driver_study.py [--persons erik,margaret,tunde] [--target diego]
[--size 512] [--json FILE] [--markdown FILE]`` (``--markdown``: rewrite the table's block and
its headline in that file, ``scripts/studies/photo_driver_study.md``; ``scripts/readme/blocks.py``
copies the headline into the README).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.faces.albedo import skin_albedo  # noqa: E402
from eri3d.faces.driver import weights_from_scores  # noqa: E402
from eri3d.faces.model import load_face_model  # noqa: E402
from eri3d.faces.presets import EXPRESSIONS  # noqa: E402
from eri3d.io.detect import FaceLandmarker  # noqa: E402
from eri3d.render.renderer import shared_renderer  # noqa: E402
from eri3d.render.scene import default_scene  # noqa: E402
from eri3d.texture.bake import bake_irradiance  # noqa: E402
from eri3d.texture.rasterize import uv_rasterize  # noqa: E402
from eri3d.texture.wrinklemaps import CANONICAL_AMBIENT, CANONICAL_RIG, bake_wrinkle_maps, compose, family_regions  # noqa: E402

sys.path.insert(0, str(ROOT / "scripts" / "build"))
import fit_driver_calibration  # noqa: E402

HELD_OUT = "calibrated (fit without the photo's identity)"
HELD_OUT_BOTH = "calibrated (fit without the photo's identity and expression)"
DRIVERS = {
    "raw": {"neutral": False, "floor": 0.0},
    "raw, floor 0.1": {"neutral": False, "floor": 0.1},
    "neutral-referenced": {"neutral": True, "floor": 0.0},
    "neutral-referenced, floor 0.1": {"neutral": True, "floor": 0.1},
    HELD_OUT: {"neutral": False, "floor": 0.0, "calibrated": "identity"},
    HELD_OUT_BOTH: {"neutral": False, "floor": 0.0, "calibrated": "identity+expression"},
}


def psnr(a, b, mask) -> float:
    mse = float(np.mean((a[mask] - b[mask]) ** 2))
    return float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--persons", default="erik,margaret,tunde")
    ap.add_argument("--target", default="diego")
    ap.add_argument("--size", type=int, default=512, help="render size (px) and map size (texels)")
    ap.add_argument(
        "--samples", type=Path, default=fit_driver_calibration.SAMPLES, help="the calibration's training samples"
    )
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    args = ap.parse_args(argv)
    model = load_face_model()
    names = model.blendshape_names
    expressions = [e for e in EXPRESSIONS if e != "neutral"]
    scene = default_scene(args.size)
    renderer = shared_renderer(args.size, args.size)
    scores: dict[tuple[str, str], dict] = {}
    with FaceLandmarker() as landmarker:
        for person in args.persons.split(","):
            albedo = skin_albedo(model.identity_tone(person), size=1024, model=model)
            for e in ["neutral", *expressions]:
                photo = scene.render(renderer, model.mesh(person, e, subdivisions=2, albedo=albedo)).linear
                found = landmarker.detect(photo)
                if found is None:
                    print(f"no face detected on {person} {e}", file=sys.stderr)
                    continue
                scores[person, e] = found.blendshapes
    maps = bake_wrinkle_maps(model, args.target, size=args.size, subdivisions=2)
    uvmap = uv_rasterize(model.mesh(args.target, "neutral", subdivisions=2), args.size)

    def shading(weights, wrinkles):
        m = model.mesh(args.target, weights, wrinkles=wrinkles, subdivisions=2)
        return bake_irradiance(m, uvmap, CANONICAL_RIG, CANONICAL_AMBIENT).mean(axis=-1)

    samples = fit_driver_calibration.read_samples(args.samples)
    held_out: dict[tuple, object] = {}  # (person, expression or None) -> calibration fitted without them

    def calibration_without(person, expression=None):
        key = (person, expression)
        if key not in held_out:
            held_out[key] = fit_driver_calibration.fit_excluding(samples, person, expression)
            assert person not in held_out[key].meta["training"]["identities"]
        return held_out[key]

    rows = []
    for (person, e), s in scores.items():
        if e == "neutral" or (person, "neutral") not in scores:
            continue
        w = EXPRESSIONS[e]
        truth = shading(w, True)
        region = np.logical_or.reduce(list(family_regions(model, args.size, w).values())) & maps.valid
        oracle = shading(w, False) * compose(maps, w)
        row = {"person": person, "expression": e, "oracle": psnr(oracle, truth, region), "drivers": {}}
        for label, d in DRIVERS.items():
            neutral = scores[person, "neutral"] if d["neutral"] else None
            held = d.get("calibrated")
            cal = calibration_without(person, e if held == "identity+expression" else None) if held else None
            w_hat = weights_from_scores(s, names, neutral=neutral, floor=d["floor"], calibration=cal)
            err = float(sum(abs(w_hat.get(k, 0.0) - w.get(k, 0.0)) for k in names))
            geo = shading(w_hat, False)
            row["drivers"][label] = {
                "weight_error": err,
                "geometry": psnr(geo, truth, region),
                "maps": psnr(geo * compose(maps, w_hat), truth, region),
                "weights": w_hat,
            }
        rows.append(row)
        print(
            f"{person:9s} {e:16s} oracle {row['oracle']:.2f}  "
            + "  ".join(
                f"{k}: {v['geometry']:.2f}->{v['maps']:.2f} (|dw| {v['weight_error']:.2f})"
                for k, v in row["drivers"].items()
            ),
            flush=True,
        )
    n = len(rows)
    lines = [
        f"Photo-driven wrinkle maps on {args.target} (n = {n} photos: {args.persons} x {len(expressions)} "
        f"expressions, {args.size} px renders, {args.size}^2 maps). Shading PSNR (dB) in the true expression's "
        "wrinkle regions against the wrinkled mesh at the true weights; mean over the photos. The calibrated row "
        "maps each photo's scores with a calibration fitted (scripts/build/fit_driver_calibration.py) on the renders "
        "of "
        "the other six identities only: the photo's person is never in its training data (its expression is, as "
        "the preset at other intensities and in mixtures); the last calibrated row also leaves out every "
        "training render whose expression involves the photo's preset (alone or in a mixture).",
        "",
        "| driver | weight error (L1 over 52) | geometry only | with wrinkle maps | gain |",
        "|---|---|---|---|---|",
    ]
    summary = {}
    for label in DRIVERS:
        err = np.mean([r["drivers"][label]["weight_error"] for r in rows])
        geo = np.mean([r["drivers"][label]["geometry"] for r in rows])
        mp = np.mean([r["drivers"][label]["maps"] for r in rows])
        summary[label] = {"weight_error": err, "geometry": geo, "maps": mp}
        lines.append(f"| {label} | {err:.3f} | {geo:.2f} | {mp:.2f} | {mp - geo:+.2f} |")
    oracle = np.mean([r["oracle"] for r in rows])
    lines.append(f"| true weights (oracle) | 0 | - | {oracle:.2f} | - |")
    lines.append("")
    for label in (HELD_OUT, HELD_OUT_BOTH):
        diff = np.array([r["drivers"][label]["maps"] - r["drivers"]["raw"]["maps"] for r in rows])
        closer = sum(r["drivers"][label]["weight_error"] < r["drivers"]["raw"]["weight_error"] for r in rows)
        lines.append(
            f"- {label} vs raw, with wrinkle maps: {diff.mean():+.2f} dB (sd {diff.std(ddof=1):.2f} over the "
            f"photos, {diff.min():+.2f} to {diff.max():+.2f}); better on {int((diff > 0).sum())} of {n} photos, "
            f"weights closer to the truth on {closer} of {n}."
        )
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        sys.path.insert(0, str(ROOT / "scripts" / "readme"))
        from blocks import replace_block

        held, raw = summary[HELD_OUT], summary["raw"]
        headline = (
            f"A photo's expression onto {args.target} ({len(rows)} renders of built-in faces used as photos, true "
            "weights known), shading PSNR in the wrinkle regions: the calibrated driver's wrinkle maps reach "
            f"**{held['maps']:.2f} dB** ({held['maps'] - held['geometry']:+.2f} over geometry alone; raw scores "
            f"{raw['maps']:.2f}, {raw['maps'] - raw['geometry']:+.2f}; the true weights {oracle:.2f}), with the "
            "photo's person left out of the calibration."
        )
        replace_block(args.markdown, "photo-headline", headline)
        replace_block(args.markdown, "photo", text)
    if args.json:
        args.json.write_text(json.dumps({"summary": summary, "oracle": oracle, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
