"""Photo pairs onto a mesh, measured where the truth is known (issue 23, item 3).

    python scripts/studies/photo_pair_study.py [--size 384] [--texture-size 512] [--expressions smile,frown]

Needs the landmarks extra and OpenGL. Renders built-in person A (``--source``, default
erik) neutral and with each expression under the demo's scene (Lambert, 3x supersampled)
and uses the two renders as the photos A, A' of ``map3d --source-photos``; B
(``--target``, default diego, albedo seed 1 as map3d's built-in B) gets the expression
and is scored against B's true expression render (wrinkles on, same lights and camera):

* photos, geometry none: B neutral, albedo x the photos' ERI in the model's UV
  (:func:`eri3d.meshes.photos.map_photo_expression`), rendered lit;
* photos, geometry model: B at the weights fitted from A', albedo x the ERI over the
  fitted meshes' own Lambert ratio;
* (a) geometry only: B at the true expression, smooth, its albedo (map3d's baseline);
  also B at the fitted weights (what the photo fit's geometry alone reaches);
* (b) the texture-space built-in path (:func:`eri3d.texture.builtin.map_builtin`,
  shaded): the ceiling, it knows A's meshes exactly;
* (c) map2d in image space (:func:`eri3d.image.mapping.map_expression`, detected points on
  the three renders, B = B's neutral render).

Prints PSNR / SSIM (sRGB display values) in the expression's region and over the face,
front view, and the fit: chosen identity, points' RMS, weights, and the fitted A''s
vertex error against A''s true smooth expression (mm, skin vertices of the expression's
region).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.core.color import linear_to_srgb
from eri3d.core.metrics import masked_psnr, masked_ssim
from eri3d.faces.model import load_face_model
from eri3d.faces.regions import region_vertices
from eri3d.image.mapping import map_expression
from eri3d.io.detect import FaceLandmarker
from eri3d.meshes.photos import map_photo_expression
from eri3d.render import default_scene
from eri3d.texture.builtin import map_builtin
from eri3d.validate.groundtruth import Person, Studio

VARIANTS = [("none", False, "neutral"), ("model", False, "neutral"), ("model", True, "neutral"),
            ("model", False, "points"), ("model", False, "calibrated")]  # fmt: skip
"""(geometry, UV optical flow, driver of A''s weights) of the photo runs."""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=384)
    p.add_argument("--texture-size", type=int, default=512)
    p.add_argument("--subdivisions", type=int, default=2)
    p.add_argument("--source", default="erik")
    p.add_argument("--target", default="diego")
    p.add_argument("--expressions", default="smile,frown,raised_eyebrows")
    p.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    model = load_face_model()
    scene = default_scene(args.size)
    studio = Studio(scene, model=model, subdivisions=args.subdivisions, texture_size=args.texture_size, supersample=3)
    A, B = Person(args.source), Person(args.target, seed=1)
    a = studio.shoot(A, "neutral")
    b = studio.shoot(B, "neutral")
    rows = []
    with FaceLandmarker() as det:
        found_a, found_b = det.detect(a.linear), det.detect(b.linear)
        for expr in args.expressions.split(","):
            ap = studio.shoot(A, expr)
            truth = studio.shoot(B, expr, region_expression=expr)
            found_p = det.detect(ap.linear)
            shots, fits = {}, {}

            def shot(mesh):
                return scene.render(studio.renderer, mesh, supersample=3)

            for geometry, flow, driver in VARIANTS:
                res = map_photo_expression(
                    model, a.linear, ap.linear, args.target, scene, detections=(found_a, found_p), geometry=geometry,
                    texture_size=args.texture_size, subdivisions=args.subdivisions, flow=flow, driver=driver,
                )  # fmt: skip
                name = f"photos, geometry {geometry}" + (", UV flow" if flow else "")
                name += f", {driver}" if driver != "neutral" else ""
                shots[name] = shot(res.mesh)
                if geometry == "model" and not flow:
                    shots[f"geometry only (weights: {driver})"] = shot(res.geometry_only)
                    fits[driver] = res.fit
            builtin = map_builtin(
                model, args.source, expr, args.target, scene, texture_size=args.texture_size,
                subdivisions=args.subdivisions,
            )  # fmt: skip
            shots["B neutral (no change)"] = shot(studio.mesh(B, "neutral", wrinkles=False))
            shots["(a) geometry only (true expression)"] = shot(builtin.geometry_only)
            shots["(b) texture space, built-in (ceiling)"] = shot(builtin.mesh)
            m2 = map_expression(a.linear, ap.linear, b.linear, found_a.points, found_p.points, found_b.points)
            face = truth.mask
            disp = {k: v.display for k, v in shots.items()}
            disp["(c) map2d, image space"] = linear_to_srgb(np.clip(m2.b_prime, 0, 1))
            for v in shots.values():
                face = face & v.mask
            region = face & truth.region
            inside = region_vertices(model, expr, args.subdivisions)
            true_smooth = model.mesh(args.source, expr, subdivisions=args.subdivisions, wrinkles=False)
            fit = fits["neutral"]

            def vertex_rms(mesh):
                d = 1000 * np.linalg.norm(mesh.vertices - true_smooth.vertices, axis=1)[inside]
                return float(np.sqrt(np.mean(d**2)))

            errors = {k: vertex_rms(f.a_prime.mesh) for k, f in fits.items()} | {"neutral A": vertex_rms(fit.a.mesh)}
            row = {
                "expression": expr,
                "identity_fitted": fit.identity,
                "points_rms_px": [round(fit.a.rms_px, 2), round(fit.a_prime.rms_px, 2)],
                "weights_fitted": {d: dict(sorted(((k, round(v, 2)) for k, v in f.a_prime.weights.items()),
                                                  key=lambda kv: -kv[1])) for d, f in fits.items()},
                "weights_true": model.expression_weights(expr),
                "a_prime_vertex_error_mm": errors,
                "region_pixels": int(region.sum()),
                "scores": {
                    k: {
                        "psnr_region": masked_psnr(v, truth.display, region),
                        "ssim_region": masked_ssim(v, truth.display, region),
                        "psnr_face": masked_psnr(v, truth.display, face),
                        "ssim_face": masked_ssim(v, truth.display, face),
                    }
                    for k, v in disp.items()
                },
            }  # fmt: skip
            rows.append(row)
            print(
                f"\n== {args.source} -> {args.target}, {expr}: fitted {fit.identity}, points RMS "
                f"{row['points_rms_px']} px, region {row['region_pixels']} px"
            )
            print("   A' vertex RMS (mm, the expression's region) by driver: "
                  + ", ".join(f"{k} {v:.2f}" for k, v in errors.items()))  # fmt: skip
            for d, wf in row["weights_fitted"].items():
                print(f"   weights ({d}): {dict(list(wf.items())[:8])}")
            print(f"   {'':52s} {'PSNR reg':>9s} {'SSIM reg':>9s} {'PSNR face':>10s} {'SSIM face':>10s}")
            for k, s in row["scores"].items():
                print(f"   {k:52s} {s['psnr_region']:9.2f} {s['ssim_region']:9.4f} {s['psnr_face']:10.2f} "
                      f"{s['ssim_face']:10.4f}")  # fmt: skip
    print(f"\n{time.perf_counter() - t0:.0f} s; size {args.size} px, texture {args.texture_size}, "
          f"subdivisions {args.subdivisions}")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
