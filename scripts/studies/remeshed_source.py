"""The built-in A/A' exported as remeshed files and used as ``map3d --source A.obj
--source-expression A_prime.obj --target diego``, against ``map3d --source erik
--expression smile --target diego`` (issue 23, item 4; :mod:`eri3d.validate.remeshed_source`).

    python scripts/studies/remeshed_source.py [--source erik] [--target diego] [--expression smile]
        [--subdivisions 1] [--faces 20000] [--texture-size 256] [--size 256] [--json]

Rows, front view, PSNR dB geometry only -> with the ERI: the built-in path; the files as
``map3d`` runs them (A and B registered, displacements unrotated: the defaults); the same
in local frames; A registered without the identity fit (``shape=False``, the ICP from
the default template, as before it); B given its exact fit; and A given the remesh's true
correspondence (the oracle that isolates A's registration).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts" / "bench"))

import benchlib

VARIANTS = (  # label, frames, B's fit, A's fit ("plain": registered without the identity fit)
    ("files as map3d runs them (A and B registered, global frames)", "global", "registered", "registered"),
    ("files, A and B registered, local frames", "local", "registered", "registered"),
    ("files, A registered without the identity fit, global frames", "global", "registered", "plain"),
    ("files, B's exact fit, global frames", "global", "exact", "registered"),
    ("files, B's exact fit, global frames, A's true correspondence (oracle)", "global", "exact", "truth"),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--source", default="erik")
    ap.add_argument("--target", default="diego")
    ap.add_argument("--expression", default="smile")
    ap.add_argument("--subdivisions", type=int, default=1)
    ap.add_argument("--faces", type=int, default=20000)
    ap.add_argument("--texture-size", type=int, default=256)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.json:
        benchlib.json_mode("remeshed_source")
    from eri3d.faces.model import load_face_model
    from eri3d.io.meshfiles import read_mesh
    from eri3d.meshes.transfer import register_user_mesh
    from eri3d.meshes.unwrap import prepare_user_mesh
    from eri3d.render.renderer import shared_renderer
    from eri3d.render.scene import default_scene
    from eri3d.validate.remeshed_source import export_remeshed_pair, score_remeshed_source

    model = load_face_model()
    scene = default_scene(args.size)
    renderer = shared_renderer(args.size, args.size)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        head, a, a_prime = export_remeshed_pair(
            model,
            args.source,
            args.expression,
            tmp,
            subdivisions=args.subdivisions,
            faces=args.faces,
            texture_size=args.texture_size,
        )
        print(f"A: {len(head.data.vertices)} vertices, {len(head.data.faces)} triangles", file=sys.stderr)
        lines = [
            "| path | region | PSNR geometry only -> with ERI (dB) | SSIM | B' geometry p95 (mm) |",
            "|---|---|---:|---:|---:|",
        ]
        reg_a, builtin_done = None, False
        a_user = prepare_user_mesh(read_mesh(a), args.texture_size)
        plain = register_user_mesh(model, a_user, head.landmarks, subdivisions=args.subdivisions, shape=False)
        for label, frames, b_fit, a_fit in VARIANTS:
            t = time.perf_counter()
            given = plain if a_fit == "plain" else reg_a if a_fit == "registered" else None
            rows, result = score_remeshed_source(
                model,
                head,
                (a, a_prime),
                args.target,
                args.expression,
                scene,
                renderer,
                texture_size=args.texture_size,
                frames=frames,
                b_fit=b_fit,
                a_fit="truth" if a_fit == "truth" else "registered",
                source_registration=given,
            )
            if a_fit == "registered":
                reg_a = result.source_registration
            for r in rows:
                if r["case"] == "built-in" and builtin_done:
                    continue
                name = "built-in (map_builtin)" if r["case"] == "built-in" else label
                geo = f"{r['geometry_p95_mm']:.2f}" if "geometry_p95_mm" in r else ""
                lines.append(
                    f"| {name} | {r['region']} | {r['psnr_geometric']:.2f} -> {r['psnr_eri']:.2f} | "
                    f"{r['ssim_geometric']:.3f} -> {r['ssim_eri']:.3f} | {geo} |"
                )
                benchlib.record(f"{name} {r['region']} psnr_eri", r["psnr_eri"], unit="dB")
            builtin_done = True
            print(f"{label}: {time.perf_counter() - t:.0f} s", file=sys.stderr)
    fit, before = reg_a.residual, plain.residual
    print(
        f"{args.source} -> {args.target}, {args.expression}; level {args.subdivisions}, A remeshed to "
        f"{len(head.data.faces)} triangles, texture {args.texture_size}, renders {args.size} px "
        f"({time.perf_counter() - t0:.0f} s). A's registration: residual {fit.rms_mm:.2f} mm RMS "
        f"({before.rms_mm:.2f} without the identity fit; its own fit {reg_a.shape.rms_mm:.2f} mm), "
        f"landmarks {fit.landmark_rms_mm:.2f} mm RMS, mapped {fit.mapped:.1%}.\n"
    )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
