"""Cut a small piece of ICT FaceKit (MIT licence) into tests/data/ict/ for the tests.

    python scripts/build/make_ict_testdata.py [--kit ../shared/data/ict-facekit]

Writes ``tests/data/ict/ict_piece.obj.gz`` (the kit's OBJ layout, text as in the kit), its
material library ``ICTFaceModelMaterial.mtl``, ``landmarks68.json`` (the kit's 68 iBUG
landmark indices, ``vertex_indices.json["idx_to_landmark_verts"]``) and the kit's
``LICENSE``. The piece keeps the kit's first 11,248 ``v`` lines as they are (the face and
the head and neck: the landmark indices point into them unchanged) with the face's
polygons (the head and neck's ``v`` lines stay, used by no face), then appends, renumbered,
the eyelashes (tile 1007), the left eye's sclera (whose UVs lie over the face's in tile
1001) and the lacrimal fluid (one material over tiles 1005 and 1006): quads and
triangles, four materials, UVs in four tiles.

For the real-head tests (tests/test_realheads.py) it also writes the kit's mean head as
shipped (``generic_neutral_mesh.obj.gz``), one sampled person's positions
(``person_0003.npz``) and the kit's own expression shapes for eri3d's smile and
raised-eyebrows presets and jawOpen (``expressions.npz``, int16 in 10 micrometre steps);
``README.md`` there says what each holds.
"""

from __future__ import annotations

import argparse
import gzip
import json
import shutil
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
KEEP_FIRST = 11248  # v lines 0..11247: face and head/neck (the kit's README)
PARTS = ("M_Face", "M_EyeLashes", "M_ScleraLeft", "M_LacrimalFluid")
PERSON = "person_0003"
SHAPES = (  # the kit's shapes for eri3d's smile and raised_eyebrows presets, and the jaw
    "mouthSmile_L", "mouthSmile_R", "cheekSquint_L", "cheekSquint_R", "eyeSquint_L", "eyeSquint_R",
    "mouthDimple_L", "mouthDimple_R", "browInnerUp_L", "browInnerUp_R", "browOuterUp_L", "browOuterUp_R",
    "eyeWide_L", "eyeWide_R", "jawOpen",
)  # fmt: skip


def write_real_head_data(kit: Path, out: Path) -> None:
    """The mean head as shipped, one person's v lines, the kit's expression shapes."""
    head = (kit / "generic_neutral_mesh.obj").read_bytes()
    (out / "generic_neutral_mesh.obj.gz").write_bytes(gzip.compress(head, compresslevel=9, mtime=0))
    rows = [
        ln.split()[1:4] for ln in (kit / "people" / f"{PERSON}.obj").read_text().splitlines() if ln.startswith("v ")
    ]
    np.savez_compressed(out / f"{PERSON}.npz", vertices=np.array(rows, np.float32))
    e = np.load(kit / "expression_deltas.npz")
    names = [str(n) for n in e["names"]]
    deltas = e["deltas"][[names.index(n) for n in SHAPES]]
    np.savez_compressed(
        out / "expressions.npz", names=np.array(SHAPES), deltas_10um=np.round(deltas * 1000).astype(np.int16)
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kit", type=Path, default=ROOT.parent / "shared" / "data" / "ict-facekit")
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "data" / "ict")
    args = ap.parse_args()
    lines = (args.kit / "generic_neutral_mesh.obj").read_text().splitlines()
    header = [ln for ln in lines if ln.startswith("#") or not ln.strip()][:25]
    v = [ln for ln in lines if ln.startswith("v ")]
    vt = [ln for ln in lines if ln.startswith("vt ")]
    faces, material = [], None
    for ln in lines:
        if ln.startswith("usemtl"):
            material = ln.split()[1]
        elif ln.startswith("f ") and material in PARTS:
            corners = [tuple(int(x) - 1 for x in c.split("/")) for c in ln.split()[1:]]
            faces.append((material, corners))
    used_v = sorted({i for _, c in faces for i, _ in c} | set(range(KEEP_FIRST)))
    extra = [i for i in used_v if i >= KEEP_FIRST]
    v_map = {i: i for i in range(KEEP_FIRST)} | {i: KEEP_FIRST + k for k, i in enumerate(extra)}
    used_vt = sorted({t for _, c in faces for _, t in c})
    vt_map = {t: k for k, t in enumerate(used_vt)}
    out = header + ["", "mtllib ICTFaceModelMaterial.mtl"]
    out += [v[i] for i in range(KEEP_FIRST)] + [v[i] for i in extra]
    out += [vt[t] for t in used_vt]
    current = None
    for m, c in faces:
        if m != current:
            out.append(f"usemtl {m}")
            current = m
        out.append("f " + " ".join(f"{v_map[i] + 1}/{vt_map[t] + 1}" for i, t in c))
    args.out.mkdir(parents=True, exist_ok=True)
    data = gzip.compress(("\n".join(out) + "\n").encode(), compresslevel=9, mtime=0)  # same bytes every run
    (args.out / "ict_piece.obj.gz").write_bytes(data)
    shutil.copy(args.kit / "ICTFaceModelMaterial.mtl", args.out / "ICTFaceModelMaterial.mtl")
    shutil.copy(args.kit / "LICENSE", args.out / "LICENSE")
    marks = json.loads((args.kit / "vertex_indices.json").read_text())["idx_to_landmark_verts"]
    (args.out / "landmarks68.json").write_text(json.dumps(marks) + "\n")
    write_real_head_data(args.kit, args.out)
    n_f = len(faces)
    size = (args.out / "ict_piece.obj.gz").stat().st_size
    print(f"wrote {args.out}: {len(used_v)} v, {len(used_vt)} vt, {n_f} polygons, {size / 1e3:.0f} kB gzipped")


if __name__ == "__main__":
    main()
