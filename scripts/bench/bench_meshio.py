"""Mesh file speed: eri3d's OBJ reader against trimesh's loader, and the writer that keeps the file.

    python scripts/bench/bench_meshio.py [--quick] [--repeats N] [--triangles N] [--json]

Reads (interleaved, median of ``--repeats``, after one untimed warm-up that compiles the
numba tokenizer): an ICT FaceKit head (``../shared/data/ict-facekit``, else the piece in
``tests/data/ict``; 26,719 ``v``, quads, 12 materials, UVs in 7 tiles) and a synthetic
grid OBJ of ``--triangles`` triangles (default 5,000,000; ``--quick`` 500,000) with
``v/vt/vn`` corners and a UV seam every 64 columns, written to a temporary folder.
``eri3d`` is :func:`eri3d.io.meshfiles.read_mesh` (OBJ + MTL, the file's index space
kept); ``trimesh`` is ``trimesh.load(path, process=False)``, the loader eri3d used before
(it renumbers vertices). Also :func:`eri3d.io.meshwrite.write_like_source` with every
vertex moved (the user's text rewritten), and each reader's peak memory in a fresh
process. Ratios are eri3d / trimesh in the same run (goal: <= 1, not slower).
"""

from __future__ import annotations

import argparse
import gzip
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchlib import json_mode, median_times, record  # noqa: E402

from eri3d.io.meshfiles import read_mesh  # noqa: E402
from eri3d.io.meshwrite import write_like_source  # noqa: E402

KIT = ROOT.parent.parent / "shared" / "data" / "ict-facekit"


def synthetic_obj(path: Path, triangles: int) -> Path:
    """A wavy grid of about ``triangles`` triangles, v/vt/vn corners, a UV seam every 64 columns."""
    n = int(np.sqrt(triangles / 2)) + 1
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    v = np.c_[x.ravel(), y.ravel(), 0.05 * np.sin(9 * x.ravel()) * np.cos(7 * y.ravel())]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    tri = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    # vt: one per v, plus a second copy for the columns on a seam (col % 64 == 0)
    col = np.tile(np.arange(n), n)
    seam = np.flatnonzero((col % 64 == 0) & (col > 0))
    uv = np.c_[x.ravel(), y.ravel()]
    vt = np.r_[uv, uv[seam] + [0.0, 0.0]]
    second = np.full(n * n, -1)
    second[seam] = n * n + np.arange(len(seam))
    tcol = col[tri].min(axis=1)  # the cell's left column: its seam corners take the copy
    vt_idx = tri.copy()
    on = (col[tri] % 64 == 0) & (col[tri] > 0) & (col[tri] > tcol[:, None])
    vt_idx[on] = second[tri[on]]
    with open(path, "w") as fh:
        np.savetxt(fh, v, fmt="v %.6f %.6f %.6f")
        np.savetxt(fh, vt, fmt="vt %.6f %.6f")
        fh.write("vn 0 0 1\n")
        corners = np.stack([tri + 1, vt_idx + 1, np.ones_like(tri)], axis=2).reshape(len(tri), 9)
        np.savetxt(fh, corners, fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
    return path


def ict_head(folder: Path) -> Path:
    if (KIT / "generic_neutral_mesh.obj").is_file():
        (folder / "ict.obj").write_bytes((KIT / "generic_neutral_mesh.obj").read_bytes())
        (folder / "ICTFaceModelMaterial.mtl").write_bytes((KIT / "ICTFaceModelMaterial.mtl").read_bytes())
        return folder / "ict.obj"
    data = ROOT / "tests" / "data" / "ict"
    (folder / "ict.obj").write_bytes(gzip.decompress((data / "ict_piece.obj.gz").read_bytes()))
    (folder / "ICTFaceModelMaterial.mtl").write_bytes((data / "ICTFaceModelMaterial.mtl").read_bytes())
    return folder / "ict.obj"


def peak_mb(reader: str, path=None) -> float:
    """Peak resident memory (MB) of a fresh Python process that imports ``reader``'s loader
    and, with ``path``, reads that file."""
    load = "from eri3d.io.meshfiles import read_mesh as load\n" if reader == "eri3d" else "import trimesh\n"
    call = (
        ""
        if path is None
        else ("load(sys.argv[1])\n" if reader == "eri3d" else "trimesh.load(sys.argv[1], process=False)\n")
    )
    # VmHWM, not ru_maxrss: that one survives fork + exec and reports the parent's peak
    code = (
        "import sys\n"
        + load
        + call
        + "print([ln.split()[1] for ln in open('/proc/self/status') if ln.startswith('VmHWM')][0])"
    )
    argv = [sys.executable, "-c", code] + ([] if path is None else [str(path)])
    return int(subprocess.run(argv, capture_output=True, text=True, check=True).stdout.split()[-1]) / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="500,000 triangles, one repeat")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--triangles", type=int, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.json:
        json_mode("bench_meshio")
    import trimesh

    repeats = args.repeats or (1 if args.quick else 3)
    triangles = args.triangles or (500_000 if args.quick else 5_000_000)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t = time.perf_counter()
        big = synthetic_obj(tmp / "grid.obj", triangles)
        print(f"wrote the synthetic OBJ ({big.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t:.0f} s")
        ict = ict_head(tmp)
        idle = {r: peak_mb(r) for r in ("eri3d", "trimesh")}
        print(f"peak RSS after the imports alone: eri3d {idle['eri3d']:.0f} MB, trimesh {idle['trimesh']:.0f} MB")
        print(
            "| file | eri3d read_mesh (s) | trimesh.load (s) | eri3d / trimesh | peak RSS eri3d (MB) "
            "| peak RSS trimesh (MB) |"
        )
        print("|---|---|---|---|---|---|")
        for label, path in (("ICT head", ict), (f"grid, {triangles / 1e6:g}M triangles", big)):
            times = median_times(
                {"eri3d": lambda p=path: read_mesh(p), "trimesh": lambda p=path: trimesh.load(p, process=False)},
                repeats,
                warmup=True,
            )
            ratio = times["eri3d"] / times["trimesh"]
            mem = {r: peak_mb(r, path) for r in ("eri3d", "trimesh")}
            print(
                f"| {label} | {times['eri3d']:.2f} | {times['trimesh']:.2f} | {ratio:.2f} | {mem['eri3d']:.0f} | "
                f"{mem['trimesh']:.0f} |"
            )
            key = "ict" if label.startswith("ICT") else "grid"
            record(f"read_mesh / trimesh.load, {key}", ratio, baseline="trimesh.load(process=False)", goal="<= 1")
            record(f"read_mesh peak RSS, {key}", mem["eri3d"], unit="MB")
        print()
        print("| file | write_like_source, every vertex moved (s) | read_mesh (s) | write / read |")
        print("|---|---|---|---|")
        for label, path in (("ICT head", ict), (f"grid, {triangles / 1e6:g}M triangles", big)):
            mesh = read_mesh(path)
            moved = mesh.file_positions() * 1.001 + 0.01
            out = tmp / "out" / f"{path.stem}_B.obj"
            times = median_times(
                {
                    "write": lambda m=mesh, p=moved, o=out: write_like_source(o, m, p),
                    "read": lambda p=path: read_mesh(p),
                },
                repeats,
            )
            print(f"| {label} | {times['write']:.2f} | {times['read']:.2f} | {times['write'] / times['read']:.2f} |")
            key = "ict" if label.startswith("ICT") else "grid"
            record(f"write_like_source / read_mesh, {key}", times["write"] / times["read"], baseline="read_mesh")


if __name__ == "__main__":
    main()
