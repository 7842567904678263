"""A fresh UV atlas for a large mesh (issue 20): the proxy path of
:func:`eri3d.meshes.atlas.fresh_atlas` against xatlas on the whole mesh, in the same run.

1. The built-in diego at level 2 welded by position (76,477 vertices, 152,448 triangles,
   metres), the head ``map3d --target`` gets when a user's file has no UVs:
   :func:`~eri3d.meshes.atlas.proxy_atlas` and :func:`~eri3d.meshes.atlas.xatlas_atlas`
   at 2048^2, each once (xatlas takes over a minute), their wall times and ratio; the
   layouts' overlap (:func:`~eri3d.meshes.atlas.uv_overlap`, goal <= the 0.1 % a layout
   may overlap), median texel density (texels per mm^2), the spread of texel density
   over the triangles (5th / 95th percentile over the median) and the triangles left
   with no UV area.
2. With ``--ict DIR`` (an ICT FaceKit folder), its mean head with the UVs dropped
   (centimetres; eyes, teeth, lashes; 52,220 triangles): the same at 1024^2.

Run: ``python scripts/bench/bench_atlas.py [--ict ../shared/data/ict-facekit] [--json]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchlib import json_mode, record  # noqa: E402

from eri3d.core.rows import unique_rows  # noqa: E402
from eri3d.meshes.atlas import proxy_atlas, uv_overlap, xatlas_atlas  # noqa: E402
from eri3d.texture.udim import OVERLAP_TOLERANCE  # noqa: E402


def _welded(vertices, faces):
    positions, ids = unique_rows(np.asarray(vertices), return_inverse=True)
    return positions, ids[np.asarray(faces)]


def layout_stats(vertices, faces, out, size: int, mm_per_unit: float) -> dict:
    _, new_faces, uv = out
    t = uv[new_faces]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    uv_area = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    p = vertices[faces]
    area_mm2 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) * mm_per_unit**2
    density = uv_area * size**2 / np.maximum(area_mm2, 1e-300)
    med = float(np.median(density))
    p5, p95 = np.percentile(density, [5, 95]) / med
    return {
        "overlap": uv_overlap(uv, new_faces, size),
        "density": med,
        "p5": float(p5),
        "p95": float(p95),
        "collapsed": float(np.mean(density < 1e-3 * med)),
    }


def compare(name: str, vertices, faces, size: int, mm_per_unit: float) -> None:
    load = os.getloadavg()[0]
    t = time.perf_counter()
    proxy = proxy_atlas(vertices, faces, size)
    t_proxy = time.perf_counter() - t
    t = time.perf_counter()
    whole = xatlas_atlas(vertices, faces, size)
    t_whole = time.perf_counter() - t
    print(f"\n{name} ({len(faces)} triangles), {size}^2, load {load:.1f} -> {os.getloadavg()[0]:.1f}")
    print(f"{'':<22}{'s':>7}{'overlap':>10}{'texels/mm2':>12}{'p5':>7}{'p95':>7}{'no area':>9}")
    sp, sw = (layout_stats(vertices, faces, out, size, mm_per_unit) for out in (proxy, whole))
    for label, secs, s in (("proxy (fresh_atlas)", t_proxy, sp), ("xatlas, whole mesh", t_whole, sw)):
        print(
            f"{label:<22}{secs:>7.1f}{100 * s['overlap']:>9.3f}%{s['density']:>12.2f}{s['p5']:>7.2f}{s['p95']:>7.2f}"
            f"{100 * s['collapsed']:>8.2f}%"
        )
    print(f"speed-up {t_whole / t_proxy:.1f}x, median texel density {sp['density'] / sw['density']:.2f}x xatlas's")
    record(f"{name}: fresh atlas, speed-up", t_whole / t_proxy, baseline="xatlas on the whole mesh")
    record(f"{name}: fresh atlas, time", t_proxy, unit="s", baseline=f"1-min load {load:.1f}")
    record(f"{name}: fresh atlas, overlap", sp["overlap"], unit="", goal=f"<= {OVERLAP_TOLERANCE}")
    record(f"{name}: fresh atlas, median texel density", sp["density"] / sw["density"], baseline="xatlas's")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ict", type=Path, help="an ICT FaceKit folder (its generic_neutral_mesh.obj)")
    ap.add_argument("--repeats", type=int, help="ignored (for bench_all.py): each layout is made once")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.json:
        json_mode("bench_atlas.py")
    from eri3d.faces import load_face_model

    head = load_face_model().mesh("diego", "neutral", subdivisions=2)
    compare("diego level 2 (metres)", *_welded(head.vertices, head.faces), 2048, 1000.0)
    if args.ict is not None:
        from eri3d.io.meshfiles import read_mesh

        data = read_mesh(args.ict / "generic_neutral_mesh.obj")
        compare("ICT mean head without its UVs (cm)", *_welded(data.vertices, data.faces), 1024, 10.0)


if __name__ == "__main__":
    main()
