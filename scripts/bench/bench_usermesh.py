"""User meshes measured: registration residuals and the remeshed-target error table.

    python scripts/bench/bench_usermesh.py [--quick] [--json]

For a built-in identity B on the model's own topology and remeshed to a topology of its
own with xatlas UVs (:func:`eri3d.validate.user_meshes.remeshed_head`), fit the face model
from B's 68 landmark points, map A's expression onto B through the registration
(:func:`eri3d.meshes.map_to_user_mesh`, use "shaded", local and global frames) and score
renders against B's true expression; the built-in mapping (B's own expression geometry,
shared UVs) is the reference. Also the re-bake error of a fresh atlas
(:func:`eri3d.meshes.atlas.fresh_atlas`). Prints markdown tables;
``--json``: the tables on stderr and, as JSON on stdout for ``scripts/bench/bench_all.py``, the
registration residuals (RMS, p95, mm) and the expression region's PSNR (dB) as plain
measurements (no goals). ``--repeats`` is accepted for bench_all and ignored: nothing
here is timed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchlib import json_mode, record  # noqa: E402  (scripts/ is on sys.path when a script runs)

from eri3d.core.metrics import masked_psnr  # noqa: E402
from eri3d.faces import load_face_model  # noqa: E402
from eri3d.faces.albedo import skin_albedo  # noqa: E402
from eri3d.faces.regions import pixel_region, region_vertices  # noqa: E402
from eri3d.geometry import TexturedMesh  # noqa: E402
from eri3d.io.meshfiles import MeshData  # noqa: E402
from eri3d.meshes import map_to_user_mesh, prepare_user_mesh  # noqa: E402
from eri3d.render import default_scene, front_camera, shared_renderer  # noqa: E402
from eri3d.texture.builtin import map_builtin  # noqa: E402
from eri3d.validate.scoring import compare_to_truth  # noqa: E402
from eri3d.validate.user_meshes import evaluate_user_mapping, original_head, remeshed_head  # noqa: E402

VIEWS = {"front": 0.0, "three_quarter": 35.0}


def builtin_rows(model, scene, renderer, a, b, expr, s, tex, ss):
    bi = map_builtin(model, a, expr, b, scene, texture_size=tex, subdivisions=s)
    inside = region_vertices(model, expr, s)
    rows = []
    for view, yaw in VIEWS.items():
        sc = scene.with_camera(front_camera(scene.camera.width, yaw_deg=yaw))
        t = sc.render(renderer, bi.truth, supersample=ss, passes=("face_id", "bary"))
        g, e = sc.render(renderer, bi.geometry_only, supersample=ss), sc.render(renderer, bi.mesh, supersample=ss)
        face = t.mask & g.mask & e.mask
        region = face & pixel_region(inside, bi.truth.faces, t.face_id, t.bary)
        for x in compare_to_truth("", view, g.display, e.display, t.display, {"face": face, "expression": region}):
            rows.append({**x.__dict__, "view": view})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="level 1, 256 px: about two minutes")
    ap.add_argument("--repeats", type=int, help="ignored (for bench_all.py): nothing is timed")
    ap.add_argument("--json", action="store_true", help="print the results as JSON on stdout (tables on stderr)")
    args = ap.parse_args()
    if args.json:
        json_mode("bench_usermesh.py")
    if args.quick:
        s, tex, size, faces, ss, pairs = 1, 256, 256, 16000, 1, [("erik", "diego", "smile")]
    else:
        s, tex, size, faces, ss = 2, 1024, 512, 60000, 3
        pairs = [("erik", "diego", "smile")]
    model = load_face_model()
    scene = default_scene(size)
    renderer = shared_renderer(size, size)
    reg_lines, map_lines, geo_lines = [], [], []
    heads = {}
    for a, b, expr in pairs:
        case = f"{a} -> {b}, {expr}"
        for topo in ("original", "remeshed"):
            if (b, topo) not in heads:
                heads[b, topo] = (
                    original_head(model, b, subdivisions=s, texture_size=tex)
                    if topo == "original"
                    else remeshed_head(model, b, subdivisions=s, faces=faces, texture_size=tex)
                )
            head = heads[b, topo]
            reg = None
            for frames in ("local", "global"):
                t0 = time.time()
                res = map_to_user_mesh(
                    model,
                    a,
                    expr,
                    head.data,
                    head.landmarks,
                    scene,
                    texture_size=tex,
                    subdivisions=s,
                    frames=frames,
                    registration=reg,
                )
                if reg is None:
                    reg = res.registration
                    r = reg.residual
                    reg_lines.append(
                        f"| {case} | {topo} | {len(head.data.faces)} | {r.landmark_rms_mm:.2f} | {r.rms_mm:.2f} | "
                        f"{r.p95_mm:.2f} | {r.max_mm:.2f} | {100 * r.mapped:.1f}% | {100 * r.flipped:.2f}% | "
                        f"{time.time() - t0:.0f} s |"
                    )
                    record(f"{case}, {topo}: landmarks RMS", r.landmark_rms_mm, unit="mm")
                    record(f"{case}, {topo}: residual RMS", r.rms_mm, unit="mm")
                    record(f"{case}, {topo}: residual p95", r.p95_mm, unit="mm")
                sc = evaluate_user_mapping(model, head, res, expr, scene, renderer, case=case, supersample=ss)
                for row in sc.rows:
                    map_lines.append(_score_line(case, f"{topo}, {frames} frames", row))
                    _record_psnr(case, f"{topo}, {frames} frames", row)
                g = sc.geometry
                geo_lines.append(
                    f"| {case} | {topo} | {frames} | {g['mean_mm']:.2f} | {g['p95_mm']:.2f} | {g['max_mm']:.2f} | "
                    f"{g['true_motion_mean_mm']:.2f} |"
                )
                print(f"# {case} {topo} {frames} done", file=sys.stderr, flush=True)
        for row in builtin_rows(model, scene, renderer, a, b, expr, s, tex, ss):
            map_lines.append(_score_line(case, "built-in (B's true smooth expression, shared UVs)", row))
            _record_psnr(case, "built-in", row)
    print(f"Level {s}, texture {tex}, renders {size} px (supersample {ss}).\n")
    print("| case | B topology | faces | landmarks RMS | residual RMS | p95 | max | mapped | flipped | fit time |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    print("\n".join(reg_lines))
    print("\n| case | mapping | view | region | PSNR geometry only -> with ERI (dB) | SSIM |")
    print("|---|---|---|---|---:|---:|")
    print("\n".join(map_lines))
    print("\n| case | B topology | frames | transferred - true (mm) mean | p95 | max | true motion mean (mm) |")
    print("|---|---|---|---:|---:|---:|---:|")
    print("\n".join(geo_lines))
    rebake(model, scene, renderer, s, tex)


def _score_line(case, mapping, row):
    return (
        f"| {case} | {mapping} | {row['view']} | {row['region']} | "
        f"{row['psnr_geometric']:.2f} -> {row['psnr_eri']:.2f} | {row['ssim_geometric']:.3f} -> {row['ssim_eri']:.3f} |"
    )


def _record_psnr(case, mapping, row):
    """The expression region's PSNR with the ERI and with geometry only (dB), as plain measurements."""
    if row["region"] == "expression":
        for key, label in (("psnr_eri", "with ERI"), ("psnr_geometric", "geometry only")):
            record(f"{case}, {mapping}, {row['view']}, expression: PSNR {label}", row[key], unit="dB")


def rebake(model, scene, renderer, s, tex):
    """Texture through overlapping UVs, and vertex colours without UVs -> xatlas -> render."""
    albedo = skin_albedo(model.identity_tone("diego"), seed=1, size=tex, model=model)
    head = model.mesh("diego", "neutral", subdivisions=s, albedo=albedo)
    folded = head.uv.copy()
    folded[:, 0] = 0.5 + np.abs(folded[:, 0] - 0.5)
    print(f"\n| fresh-atlas re-bake, diego level {s}, {tex} px texture | PSNR vs the original's render (dB) |")
    print("|---|---:|")
    user = prepare_user_mesh(MeshData(head.vertices, head.faces, uv=folded, texture=albedo), tex)
    ref = scene.render(renderer, TexturedMesh(head.vertices, head.faces, folded, head.normals, albedo))
    new = scene.render(renderer, user.mesh)
    psnr = masked_psnr(new.display, ref.display, ref.mask & new.mask)
    print(f"| texture through mirrored UVs ({user.unwrapped}) | {psnr:.2f} |")
    record(f"fresh-atlas re-bake, level {s}, {tex} px: texture through mirrored UVs, PSNR", psnr, unit="dB")
    from eri3d.core.color import linear_to_srgb
    from eri3d.meshes._sampling import sample_bilinear

    colours = sample_bilinear(albedo, head.uv).astype(np.float32)
    user = prepare_user_mesh(MeshData(head.vertices, head.faces, vertex_colors=colours), tex)
    shading = scene.render(renderer, head, albedo=False, passes=("face_id", "bary"))
    corner = colours[head.faces[np.maximum(shading.face_id, 0)]]
    reference = shading.color * np.einsum("hwk,hwkc->hwc", shading.bary, corner)
    new = scene.render(renderer, user.mesh)
    mask = shading.mask & new.mask
    psnr = masked_psnr(new.display, linear_to_srgb(np.clip(reference, 0, 1)), mask)
    print(f"| vertex colours, no UVs ({user.unwrapped}) | {psnr:.2f} |")
    record(f"fresh-atlas re-bake, level {s}, {tex} px: vertex colours, no UVs, PSNR", psnr, unit="dB")


if __name__ == "__main__":
    main()
