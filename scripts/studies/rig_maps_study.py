"""What a rig's maps carry, measured on ICT FaceKit's full head and its 53 shapes
(issue 23, item 2): ``python scripts/studies/rig_maps_study.py [--texture-size 512] [--size 384]``.

Reads /work/shared/data/ict-facekit (a study may; tests use tests/data/ict). For both kinds
of maps (:mod:`eri3d.meshes.rig_maps`: ``detail`` over smoothed morphs, ``full`` for unlit
display) it prints, against the full shapes (a rig's truth): PSNR in texture space (linear
irradiance over the texels the shapes move) and in a front render (sRGB, the moving part)
of the baseline and of the baseline times the composed maps, per shape at weight 0.5 and 1
(averaged) and for eri3d's expression presets mapped onto ICT's shapes; and what the maps
hold (``|log R|``). Writes the rows as JSON to ``--json`` when given.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from eri3d.app.rig_animate import RigRenderer
from eri3d.faces.presets import EXPRESSIONS
from eri3d.io.meshfiles import read_mesh
from eri3d.io.rigs import Rig, arkit_name
from eri3d.meshes.rig_maps import bake_rig_maps, shape_weights, texture_scores
from eri3d.meshes.unwrap import prepare_user_mesh

KIT = Path("/work/shared/data/ict-facekit")


def ict_rig() -> Rig:
    neutral = read_mesh(KIT / "generic_neutral_mesh.obj")
    e = np.load(KIT / "expression_deltas.npz")
    deltas, keys = {}, {}
    for name, d in zip(e["names"], e["deltas"]):
        key = arkit_name(str(name))
        if key is None:
            continue
        deltas[str(name)] = d.astype(np.float64)[neutral.file_vertex]
        keys[str(name)] = key
    return Rig(neutral, deltas, keys, KIT)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--texture-size", type=int, default=256)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--smoothing", type=float, default=3.0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rig = ict_rig()
    user = prepare_user_mesh(rig.neutral, args.texture_size)
    print(f"ICT FaceKit: {len(rig.deltas)} shapes, {len(user.layout.blocks)} tiles, {user.layout_summary()}")
    doc = {}
    for kind in ("detail", "full"):
        t0 = time.perf_counter()
        rm = bake_rig_maps(rig, kind=kind, smoothing=args.smoothing, user=user)
        bake = time.perf_counter() - t0
        view = RigRenderer(rm, args.size)
        lr, valid = np.abs(rm.maps.log_ratio), rm.maps.valid
        per = []
        for i, n in enumerate(rm.names):
            a = lr[i][valid]
            row = {"shape": n, "max": float(a.max()), "p99": float(np.percentile(a, 99)),
                   "frac_above_0.01": float(np.mean(a > 0.01)),
                   "morph_removed_max_cm": float(np.abs(rm.full[i] - rm.morphs[i]).max())}  # fmt: skip
            for w in (0.5, 1.0):
                r = view.panels({n: w})[1]
                row[f"render_{w}"] = (r["psnr_baseline_moving"], r["psnr_maps_moving"])
            t = texture_scores(rm, {n: 0.5})  # at weight 1 the maps are exact by construction (tests)
            row["tex_0.5"] = (t["psnr_baseline"], t["psnr_maps"])
            per.append(row)
        presets = {}
        for p in ("smile", "frown", "sad", "raised_eyebrows", "surprise"):
            w = shape_weights(rig, EXPRESSIONS[p])
            t = texture_scores(rm, w)
            r = view.panels(w)[1]
            presets[p] = {"tex": (t["psnr_baseline"], t["psnr_maps"]),
                          "render": (r["psnr_baseline_moving"], r["psnr_maps_moving"])}  # fmt: skip
        doc[kind] = {"bake_seconds": bake, "shapes": per, "presets": presets}

        def mean(key, j):
            vals = [r[key][j] for r in per if r[key][j] is not None and np.isfinite(r[key][j])]
            return float(np.mean(vals)) if vals else float("nan")

        print(f"\n{kind} maps (smoothing {rm.smoothing:g} edges), bake {bake:.1f} s")
        print(f"  |log R| over valid texels, median over shapes: max {np.median([r['max'] for r in per]):.3f}, "
              f"p99 {np.median([r['p99'] for r in per]):.4f}, texels above 0.01: "
              f"{100 * np.median([r['frac_above_0.01'] for r in per]):.2f} %; morph removed by smoothing: "
              f"median max {np.median([r['morph_removed_max_cm'] for r in per]):.3f} cm")  # fmt: skip
        for w in (0.5, 1.0):
            ren = f"render_{w}"
            tex = f"texture {mean('tex_0.5', 0):.2f} -> {mean('tex_0.5', 1):.2f} dB" if w == 0.5 else "texture exact"
            print(f"  single shapes at {w}: {tex}; front render (moving part) {mean(ren, 0):.2f} -> "
                  f"{mean(ren, 1):.2f} dB")  # fmt: skip
        for p, s in presets.items():
            print(f"  {p:16s} texture {s['tex'][0]:.2f} -> {s['tex'][1]:.2f} dB; render {s['render'][0]:.2f} -> "
                  f"{s['render'][1]:.2f} dB")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(doc, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
