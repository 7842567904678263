"""How consistently the face model is registered to real heads: ICT FaceKit's people share
one topology, so two people's fits should put each rig vertex at one point of the model.

    python scripts/studies/ict_correspondence.py [--kit /work/shared/data/ict-facekit]
        [--people 1,2,3,4] [--subdivisions 1] [--json]

Every person (``people/person_000N.obj``) is registered with the kit's 68 landmarks
(:func:`eri3d.meshes.transfer.register_user_mesh`), with and without the identity fit
(``shape=False``: the ICP from the default template). Each face vertex (the kit's v lines
0-9408) that lands on the model's skin is taken to its point on the default identity's
surface; the table gives, over every pair of people, the distance (mm) between the two
points of one rig vertex: the registration's tangential slip between two real heads, which
moves the creases an ERI carries from A to B. (Not the error against a truth: the kit's
own correspondence need not be the model's. It is what differs between two fits.)
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts" / "bench"))

import benchlib

FACE_VERTICES = 9409  # the kit's README: v lines 0-9408 are the face


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kit", type=Path, default=Path("/work/shared/data/ict-facekit"))
    ap.add_argument("--people", default="1,2,3,4")
    ap.add_argument("--subdivisions", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.json:
        benchlib.json_mode("ict_correspondence")
    from eri3d.faces.model import load_face_model
    from eri3d.io.meshfiles import read_mesh
    from eri3d.meshes.transfer import register_user_mesh
    from eri3d.meshes.unwrap import prepare_user_mesh

    model = load_face_model()
    s = args.subdivisions
    ref = model.mesh("default", "neutral", subdivisions=s, wrinkles=False)
    marks = json.loads((args.kit / "vertex_indices.json").read_text())["idx_to_landmark_verts"]
    people = [int(p) for p in args.people.split(",")]
    users = {p: prepare_user_mesh(read_mesh(args.kit / "people" / f"person_{p:04d}.obj"), 256) for p in people}
    lines = [
        "| start of the ICP | fits: skin RMS (mm) | kept identity fits | disagreement mean / median / p95 (mm) |",
        "|---|---|---:|---:|",
    ]
    for label, shape in (("the default template (no identity fit)", False), ("the identity fit, when kept", True)):
        t = time.perf_counter()
        points, rms, kept = {}, [], 0
        for p, user in users.items():
            reg = register_user_mesh(model, user, marks, subdivisions=s, check=False, shape=shape)
            vm = reg.vertex_map
            file_vertex = user.source.file_vertex[user.source_vertex]
            ok = vm.mapped & reg.parts.skin & (file_vertex < FACE_VERTICES)
            at = np.full((user.source.n_file_vertices, 3), np.nan)
            at[file_vertex[ok]] = np.einsum("mk,mkc->mc", vm.bary[ok], ref.vertices[ref.faces[vm.face[ok]]])
            points[p] = at
            rms.append(reg.residual.rms_mm)
            kept += reg.shape is not None
        d = np.concatenate(
            [
                (lambda x: x[np.isfinite(x)])(1000.0 * np.linalg.norm(points[i] - points[j], axis=1))
                for i, j in itertools.combinations(people, 2)
            ]
        )
        lines.append(
            f"| {label} | {min(rms):.2f}-{max(rms):.2f} | {kept} of {len(people)} | "
            f"{d.mean():.2f} / {np.median(d):.2f} / {np.percentile(d, 95):.2f} |"
        )
        benchlib.record(f"{label} median", float(np.median(d)), unit="mm")
        print(f"{label}: {time.perf_counter() - t:.0f} s", file=sys.stderr)
    print(
        f"ICT people {args.people}, the kit's 68 landmarks, level {s}; {len(people) * (len(people) - 1) // 2} pairs, "
        "face vertices on the model's skin in both fits.\n"
    )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
