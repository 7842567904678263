"""Automatic landmarks on a user's mesh measured against the model's own.

    python scripts/bench/bench_autolandmarks.py [--quick] [--registration] [--json]

For built-in identities exported as user meshes (:func:`eri3d.validate.user_meshes.original_head`,
and diego remeshed: :func:`~eri3d.validate.user_meshes.remeshed_head`), whose true landmark
points are the model's (:attr:`FaceModel.landmark_indices` on the identity's surface):

1. per group of iBUG points, the 3D distance (mm) of every detected-and-lifted point
   (:func:`eri3d.meshes.autolandmarks.detect_mesh_landmarks` with nothing dropped) to the
   true one, lit and unlit renders: this is what decides which groups are dropped;
2. the kept points' error (median, p95, max) for lit / unlit and one view / three yaws;
3. registration (landmark RMS after the similarity, residual RMS / p95) and the mapping's PSNR
   (erik's smile, local and global frames, scored against the true expression as
   scripts/bench/bench_usermesh.py does) for three landmark sets: the true 68 (paired with the
   model's landmark vertices), ``auto`` paired with the model's landmark vertices (the
   previous default), and ``auto, offsets cancelled``: paired with the points the detector
   finds on the model's own template (:func:`eri3d.meshes.autolandmarks.model_landmarks`,
   ``register_to_model(model_landmarks=...)``), only points kept on both sides.

Needs the ``eri3d[landmarks]`` extra. Prints markdown tables; ``--json``: the tables on
stderr and, as JSON on stdout for ``scripts/bench/bench_all.py``, plain measurements (no goals):
the kept points' error (median, p95, mm; lit, one view) per head, and for table 3 the
landmark RMS, residual RMS / p95 (mm) and the expression region's PSNR with the ERI (dB).
``--repeats`` is accepted for bench_all and ignored: nothing here is timed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from unittest import mock

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchlib import json_mode, record  # noqa: E402  (scripts/ is on sys.path when a script runs)

from eri3d.faces import load_face_model  # noqa: E402
from eri3d.meshes import autolandmarks, map_to_user_mesh, prepare_user_mesh  # noqa: E402
from eri3d.meshes.autolandmarks import detect_mesh_landmarks, model_landmarks  # noqa: E402
from eri3d.render import default_scene, shared_renderer  # noqa: E402
from eri3d.validate.user_meshes import evaluate_user_mapping, original_head, remeshed_head  # noqa: E402

GROUPS = {
    "jaw 0-16": range(0, 17),
    "brows 17-26": range(17, 27),
    "nose 27-35": range(27, 36),
    "eyes 36-47": range(36, 48),
    "outer lip 48-59": range(48, 60),
    "inner lip 60-67": range(60, 68),
}


def stats(e):
    e = np.asarray(e)[np.isfinite(e)]
    return (np.median(e), np.percentile(e, 95), e.max(), len(e)) if len(e) else (np.nan,) * 3 + (0,)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two identities, no mapping")
    ap.add_argument("--registration", action="store_true", help="table 3 only")
    ap.add_argument("--repeats", type=int, help="ignored (for bench_all.py): nothing is timed")
    ap.add_argument("--json", action="store_true", help="print the results as JSON on stdout (tables on stderr)")
    args = ap.parse_args()
    if args.json:
        json_mode("bench_autolandmarks.py")
    model = load_face_model()
    renderer = shared_renderer()
    tex, s = 256, 1
    heads = {i: original_head(model, i, subdivisions=s, texture_size=tex) for i in ("diego", "amara", "erik", "priya")}
    if args.quick:
        heads = {k: heads[k] for k in ("diego", "amara")}
    heads["diego remeshed"] = remeshed_head(model, "diego", subdivisions=s, faces=16000, texture_size=tex)
    users = {k: prepare_user_mesh(h.data, tex) for k, h in heads.items()}

    if args.registration:
        chosen = {k: detect_mesh_landmarks(u.mesh, renderer=renderer) for k, u in users.items() if k != "erik"}
    else:
        chosen = detection_tables(heads, users, renderer)
    if args.quick:
        return
    registration_table(model, heads, users, chosen, renderer, s)


def detection_tables(heads, users, renderer):
    print("\n1. every point lifted (nothing dropped), error to the true point, mm: median / max per group\n")
    print("| head | render | " + " | ".join(GROUPS) + " |")
    print("|---|---|" + "---:|" * len(GROUPS))
    with mock.patch.object(autolandmarks, "CONTOUR_POINTS", {}):
        for k, h in heads.items():
            for lit in (True, False):
                found = detect_mesh_landmarks(users[k].mesh, lit=lit, renderer=renderer)
                err = 1000 * np.linalg.norm(found.points - h.landmarks, axis=1)
                cells = []
                for idx in GROUPS.values():
                    med, _, mx, n = stats(err[list(idx)])
                    cells.append(f"{med:.1f} / {mx:.1f} ({n})")
                print(f"| {k} | {'lit' if lit else 'unlit'} | " + " | ".join(cells) + " |")

    print("\n2. kept points (jaw and inner lips dropped), error to the true point, mm\n")
    print("| head | render | yaws | kept | median | p95 | max |")
    print("|---|---|---|---:|---:|---:|---:|")
    chosen = {}
    for k, h in heads.items():
        for lit in (True, False):
            for yaws in ((0.0,), (0.0, -20.0, 20.0)):
                found = detect_mesh_landmarks(users[k].mesh, lit=lit, yaws=yaws, renderer=renderer)
                err = 1000 * np.linalg.norm(found.points - h.landmarks, axis=1)
                med, p95, mx, n = stats(err)
                print(
                    f"| {k} | {'lit' if lit else 'unlit'} | {', '.join(f'{y:g}' for y in yaws)} | {n} | "
                    f"{med:.2f} | {p95:.2f} | {mx:.2f} |"
                )
                if lit and len(yaws) == 1:
                    chosen[k] = found
                    record(f"{k}, kept points (lit, one view): error median", med, unit="mm")
                    record(f"{k}, kept points (lit, one view): error p95", p95, unit="mm")
    return chosen


def registration_table(model, heads, users, chosen, renderer, s):
    print("\n3. registration and mapping (erik's smile, level 1, front view, expression region)\n")
    print(
        "| head | landmarks | frames | landmark RMS | residual RMS | p95 "
        "| PSNR geometry -> ERI (dB) | geometry p95 (mm) |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|")
    scene = default_scene(256)
    model_side = model_landmarks(model, renderer=renderer)
    print(f"(model side: {int(model_side.kept.sum())} points kept on the template)\n")
    for k, h in heads.items():
        if k == "erik":
            continue
        variants = (
            ("true 68", h.landmarks, None),
            ("auto", chosen[k].landmarks, None),
            ("auto, offsets cancelled", chosen[k].landmarks, model_side.points),
        )
        for label, marks, side in variants:
            reg = None
            for frames in ("local", "global"):
                result = map_to_user_mesh(
                    model,
                    "erik",
                    "smile",
                    users[k],
                    marks,
                    scene,
                    subdivisions=s,
                    frames=frames,
                    registration=reg,
                    model_landmarks=side,
                )
                reg = result.registration
                sc = evaluate_user_mapping(model, h, result, "smile", scene, renderer, views={"front": 0.0})
                row = next(r for r in sc.rows if r["region"] == "expression")
                r = reg.residual
                print(
                    f"| {k} | {label} | {frames} | {r.landmark_rms_mm:.2f} | {r.rms_mm:.2f} | {r.p95_mm:.2f} | "
                    f"{row['psnr_geometric']:.2f} -> {row['psnr_eri']:.2f} | {sc.geometry['p95_mm']:.2f} |"
                )
                if frames == "local":  # one registration for both frames
                    record(f"{k}, {label}: landmark RMS", r.landmark_rms_mm, unit="mm")
                    record(f"{k}, {label}: residual RMS", r.rms_mm, unit="mm")
                    record(f"{k}, {label}: residual p95", r.p95_mm, unit="mm")
                record(f"{k}, {label}, {frames} frames: PSNR with ERI (expression)", row["psnr_eri"], unit="dB")


if __name__ == "__main__":
    main()
