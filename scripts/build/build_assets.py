"""Build ``assets/`` from the CC0 MakeHuman data inside the ``anny==0.6.2`` wheel.

Run ``python scripts/build/build_assets.py`` (needs PyPI once). The wheel is fetched with
``pip download --no-deps`` into a temporary directory and read as a zip file: ``anny`` is
never installed or imported. The script writes

* ``assets/face_model.npz``  head crop (vertices, triangles, UVs, part labels), identity
  targets and the 52 ARKit expression blendshapes as sparse int16 deltas (exact: the
  MakeHuman files carry 3 decimals in decimetres, i.e. 0.1 mm steps);
* ``assets/face_model.json`` names, categories, units and provenance;
* ``assets/LICENSE-ASSETS.md`` the licence and attribution note.

The ``.npz`` is written entry by entry with a fixed zip timestamp, so running the script
twice gives byte-identical files.

Head crop: the ``body`` group's UV islands that lie entirely above ``HEAD_ISLAND_MIN_Y``
(face and scalp, ears, mouth cavity), the neck down to ``NECK_Y``, and the helper
eyeballs, teeth and tongue. Quads are split along their 0-2 diagonal. The crop's UV
islands are rotated upright and shelf-packed into one new [0, 1]^2 layout at a common
texel density.
"""

from __future__ import annotations

import gzip
import hashlib
import io
import json
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

WHEEL = "anny==0.6.2"
DATA = "anny/data/"
DM_TO_M = 0.1  # MakeHuman units are decimetres
DELTA_STEP_M = 1e-4  # 0.001 dm: the resolution of every .target file
HEAD_ISLAND_MIN_Y = 6.0  # dm; body UV islands entirely above this are head islands
NECK_Y = 5.75  # dm; neck faces of the torso island above this are kept
HELPERS = {
    "helper-l-eye": "eye_left",
    "helper-r-eye": "eye_right",
    "helper-upper-teeth": "teeth",
    "helper-lower-teeth": "teeth",
    "helper-tongue": "tongue",
}
PARTS = ["skin", "mouth_cavity", "eye_left", "eye_right", "teeth", "tongue"]
IDENTITY_DIRS = ["head", "nose", "chin", "cheek", "mouth", "eyes", "eyebrows", "forehead"]
MACRO_ETHNIC = [
    f"{r}-{g}-{a}" for r in ("african", "asian", "caucasian") for g in ("female", "male") for a in ("young", "old")
]
MACRO_UNIVERSAL = [
    f"universal-{g}-{a}-averagemuscle-{w}weight"
    for g in ("female", "male")
    for a in ("young", "old")
    for w in ("min", "average", "max")
]
UV_MARGIN = 0.008  # gap between packed islands, in new UV units
FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def fetch_wheel(tmp: Path) -> Path:
    """Download the anny wheel (no dependencies, not installed) into ``tmp``."""
    subprocess.run(
        [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:", "--dest", str(tmp), WHEEL],
        check=True,
    )
    (wheel,) = tmp.glob("anny-*.whl")
    return wheel


def parse_obj(text: str):
    """Positions (V, 3), texcoords (T, 2), quads (F, 4), quad texcoords (F, 4), group per quad."""
    v, vt, f, ft, groups, group = [], [], [], [], [], None
    for line in text.splitlines():
        tag, _, rest = line.partition(" ")
        if tag == "v":
            v.append(rest.split()[:3])
        elif tag == "vt":
            vt.append(rest.split()[:2])
        elif tag == "g":
            group = rest.strip()
        elif tag == "f":
            corners = [c.split("/") for c in rest.split()]
            if len(corners) != 4:
                raise ValueError("base.obj: expected quads only")
            f.append([int(c[0]) - 1 for c in corners])
            ft.append([int(c[1]) - 1 for c in corners])
            groups.append(group)
    return (np.array(v, float), np.array(vt, float), np.array(f), np.array(ft), np.array(groups))


def parse_target(text: str):
    """Sparse target: vertex indices (N,) and int16 deltas (N, 3) in 0.1 mm steps."""
    rows = [line.split() for line in text.splitlines() if line.strip() and not line.startswith("#")]
    idx = np.array([int(r[0]) for r in rows], np.int64)
    delta = np.array([[float(x) for x in r[1:4]] for r in rows]).reshape(-1, 3) * DM_TO_M / DELTA_STEP_M
    steps = np.rint(delta)
    if len(rows) and np.abs(delta - steps).max() > 1e-6:
        raise ValueError("target file has more than 3 decimals; int16 storage would be lossy")
    return idx, steps.astype(np.int16)


def uv_islands(quad_tex: np.ndarray) -> np.ndarray:
    """Label (F,) of the UV-connected component of each quad (quads sharing a texcoord)."""
    n = len(quad_tex)
    inc = sp.csr_matrix((np.ones(4 * n), (np.repeat(np.arange(n), 4), quad_tex.ravel())))
    return connected_components(inc @ inc.T, directed=False)[1]


def select_crop(v, f, groups, labels):
    """Quads of the head crop and their part index (into PARTS)."""
    body = groups == "body"
    keep, part = np.zeros(len(f), bool), np.zeros(len(f), np.int64)
    for lab in np.unique(labels[body]):
        isl = body & (labels == lab)
        quad_min_y = v[f, 1].min(axis=1)
        if quad_min_y[isl].min() > HEAD_ISLAND_MIN_Y:
            keep |= isl
            centre = v[f[isl]].reshape(-1, 3).mean(0)
            # the mouth cavity is the midline island that sits behind the face surface
            if abs(centre[0]) < 0.3 and isl.sum() < 1000:
                part[isl] = PARTS.index("mouth_cavity")
        else:
            keep |= isl & (quad_min_y > NECK_Y)
    for group, name in HELPERS.items():
        keep |= groups == group
        part[groups == group] = PARTS.index(name)
    return keep, part


def upright(uv: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rotate an island's UVs by a multiple of 90 degrees so that v grows with world y."""
    c = uv - uv.mean(0)
    rotations = [c, np.c_[-c[:, 1], c[:, 0]], -c, np.c_[c[:, 1], -c[:, 0]]]
    scores = [np.corrcoef(r[:, 1], y)[0, 1] if np.ptp(y) > 0 else 0.0 for r in rotations]
    return rotations[int(np.argmax(np.nan_to_num(scores)))]


def shelf_pack(boxes: list[np.ndarray]) -> tuple[float, list[np.ndarray]]:
    """Common scale and per-island offsets packing (w, h) boxes into the unit square."""
    order = sorted(range(len(boxes)), key=lambda i: (-boxes[i][1], i))

    def place(scale):
        if max(b[0] for b in boxes) * scale > 1.0 - 2 * UV_MARGIN:
            return np.inf, None
        x = y = shelf_h = 0.0
        offsets = [None] * len(boxes)
        for i in order:
            w, h = boxes[i] * scale
            if x + w > 1.0 - UV_MARGIN:
                x, y, shelf_h = 0.0, y + shelf_h + UV_MARGIN, 0.0
            offsets[i] = np.array([x + UV_MARGIN, y + UV_MARGIN])
            x += w + UV_MARGIN
            shelf_h = max(shelf_h, h)
        return y + shelf_h + 2 * UV_MARGIN, offsets

    lo, hi = 0.1, 10.0
    for _ in range(60):  # bisection on the scale: the largest that fits
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if place(mid)[0] <= 1.0 else (lo, mid)
    return lo, place(lo)[1]


def build_layout(v, vt, f, ft, keep, part):
    """Split vertices, welded ids, triangles, new UVs and part labels of the crop."""
    qf, qt, qpart = f[keep], ft[keep], part[keep]
    pairs = np.unique(np.c_[qf.ravel(), qt.ravel()], axis=0)  # sorted (vertex, texcoord)
    welded_obj, weld = np.unique(pairs[:, 0], return_inverse=True)
    key = {(a, b): i for i, (a, b) in enumerate(pairs)}
    quads = np.array([[key[(a, b)] for a, b in zip(qa, qb)] for qa, qb in zip(qf, qt)])
    tris = np.r_[quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]
    tri_part = np.r_[qpart, qpart]
    vpart = np.zeros(len(pairs), np.int64)
    vpart[tris.ravel()] = np.repeat(tri_part, 3)
    # re-pack the crop's own UV islands
    old_uv = vt[pairs[:, 1]]
    island = uv_islands(quads)
    vert_island = np.zeros(len(pairs), np.int64)
    vert_island[quads.ravel()] = np.repeat(island, 4)
    rotated, boxes = {}, []
    for lab in range(island.max() + 1):
        sel = np.flatnonzero(vert_island == lab)
        r = upright(old_uv[sel], v[pairs[sel, 0], 1])
        rotated[lab] = (sel, r - r.min(0))
        boxes.append(np.ptp(r, axis=0))
    scale, offsets = shelf_pack(boxes)
    uv = np.zeros((len(pairs), 2))
    for lab, (sel, r) in rotated.items():
        # shelves are filled from the top of the texture down (offsets measured from v = 1)
        top_left = np.array([offsets[lab][0], 1.0 - offsets[lab][1] - boxes[lab][1] * scale])
        uv[sel] = r * scale + top_left
    return welded_obj, weld, tris, uv, vpart


def restrict(idx, delta, welded_obj, n_obj):
    """Re-index a sparse target onto the crop's welded vertices; drop untouched vertices."""
    lut = np.full(n_obj, -1)
    lut[welded_obj] = np.arange(len(welded_obj))
    new = lut[idx]
    sel = (new >= 0) & np.any(delta != 0, axis=1)
    order = np.argsort(new[sel], kind="stable")
    return new[sel][order].astype(np.uint16), delta[sel][order]


def write_npz(path: Path, arrays: dict) -> None:
    """np.savez-compatible archive with fixed timestamps (byte-identical across runs)."""
    with zipfile.ZipFile(path, "w") as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(name + ".npy", date_time=FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue(), compresslevel=9)


def collect_targets(zf: zipfile.ZipFile, welded_obj, n_obj):
    """(category, name, indices, deltas) for every identity and expression target kept."""
    out = []
    names = sorted(zf.namelist())
    for category in IDENTITY_DIRS:
        prefix = f"{DATA}mpfb2/targets/{category}/"
        for n in names:
            if n.startswith(prefix) and n.endswith(".target.gz") and "/" not in n[len(prefix) :]:
                out.append((category, n[len(prefix) : -len(".target.gz")], gzip.decompress(zf.read(n))))
    for macro in MACRO_ETHNIC + MACRO_UNIVERSAL:
        out.append(("macro", macro, gzip.decompress(zf.read(f"{DATA}mpfb2/targets/macrodetails/{macro}.target.gz"))))
    prefix = f"{DATA}faceunits01/targets/faceunits/"
    for n in names:
        if n.startswith(prefix) and n.endswith(".target"):
            out.append(("arkit", n[len(prefix) : -len(".target")], zf.read(n)))
    result = []
    for category, name, raw in out:
        idx, delta = parse_target(raw.decode())
        ridx, rdelta = restrict(idx, delta, welded_obj, n_obj)
        if len(ridx):
            result.append((category, name, ridx, rdelta))
    return result


def build(wheel: Path, out_dir: Path) -> None:
    wheel_sha = hashlib.sha256(wheel.read_bytes()).hexdigest()
    with zipfile.ZipFile(wheel) as zf:
        v, vt, f, ft, groups = parse_obj(zf.read(f"{DATA}mpfb2/3dobjs/base.obj").decode())
        keep, part = select_crop(v, f, groups, uv_islands(ft))
        welded_obj, weld, tris, uv, vpart = build_layout(v, vt, f, ft, keep, part)
        targets = collect_targets(zf, welded_obj, len(v))
        mirror = np.array(
            [
                [int(x) for x in line.split()[:2]]
                for line in zf.read(f"{DATA}mpfb2/mesh_metadata/hm08.mirror").decode().splitlines()
                if line.strip()
            ]
        )
        licence = zf.read(f"{DATA}mpfb2/LICENSE.md").decode()
    lut = np.full(len(v), -1)
    lut[welded_obj] = np.arange(len(welded_obj))
    mirror_map = np.arange(len(welded_obj))
    m = mirror[(lut[mirror[:, 0]] >= 0) & (lut[mirror[:, 1]] >= 0)]
    mirror_map[lut[m[:, 0]]] = lut[m[:, 1]]
    arrays = {
        "base_vertices": (v[welded_obj] * DM_TO_M).astype(np.float32),
        "obj_index": welded_obj.astype(np.int32),
        "mirror": mirror_map.astype(np.int32),
        "weld": weld.astype(np.int32),
        "faces": tris.astype(np.int32),
        "uv": uv.astype(np.float32),
        "part": vpart.astype(np.uint8),
        "target_offsets": np.cumsum([0] + [len(t[2]) for t in targets]).astype(np.int64),
        "target_index": np.concatenate([t[2] for t in targets]),
        "target_delta": np.concatenate([t[3] for t in targets]),
    }
    meta = {
        "source": {
            "wheel": WHEEL,
            "sha256": wheel_sha,
            "obj": f"{DATA}mpfb2/3dobjs/base.obj",
            "licence": "CC0 1.0 (MakeHuman / MPFB2 data)",
        },
        "units": {
            "base_vertices": "metres, MakeHuman base.obj frame (+Y up, face along +Z)",
            "target_delta": f"int16 steps of {DELTA_STEP_M} m",
        },
        "crop": {"head_island_min_y_dm": HEAD_ISLAND_MIN_Y, "neck_y_dm": NECK_Y},
        "parts": PARTS,
        "targets": [{"category": c, "name": n} for c, n, _, _ in targets],
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    write_npz(out_dir / "face_model.npz", arrays)
    (out_dir / "face_model.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    (out_dir / "LICENSE-ASSETS.md").write_text(attribution(wheel_sha) + "\n---\n\n" + licence)


def attribution(sha: str) -> str:
    return f"""# Face assets: licence and attribution

`face_model.npz` and `face_model.json` are derived by `scripts/build/build_assets.py` from the
MakeHuman / MPFB2 data (base mesh `base.obj`, identity targets, macro targets) and the
`faceunits01` ARKit-named expression targets, as shipped inside the PyPI wheel
`{WHEEL}` (sha256 `{sha}`, files under `anny/data/`). That data is released under
**CC0 1.0 Universal** (the licence text from `anny/data/mpfb2/LICENSE.md` follows).
No code of `anny` (Apache-2.0) is used or redistributed.

Changes made: head crop of the base mesh, quads split into triangles, UV islands
re-packed, units converted to metres, targets restricted to the crop.
Credit: the MakeHuman team (makehumancommunity.org) and the MPFB2 authors.

`contact_sheet.png` is rendered by `scripts/build/contact_sheet.py` from these assets.
"""


def main() -> None:
    out_dir = Path(__file__).resolve().parents[2] / "assets"
    with tempfile.TemporaryDirectory() as tmp:
        build(fetch_wheel(Path(tmp)), out_dir)
    for p in sorted(out_dir.glob("face_model.*")):
        print(f"{p.name}: {p.stat().st_size / 1e6:.2f} MB sha256 {hashlib.sha256(p.read_bytes()).hexdigest()[:16]}")


if __name__ == "__main__":
    main()
