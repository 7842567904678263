"""Wrinkle-map benchmarks (issue 14), each against a baseline measured in the same run.

1. Composing 52 log wrinkle maps at 2048^2 (float32, every weight non-zero, so no map is
   skipped) with :func:`eri3d.texture.wrinklemaps.compose` vs a bare weighted sum of the
   same 52 arrays (the faster of ``np.dot`` and an in-place ``acc += w_i * L_i`` loop).
   Goal <= 1.5x. Median of ``--repeats`` interleaved runs.
2. ``eri3d animate`` at 512 px (level 2, 1024^2 maps) on the sample track's first
   ``--frames`` frames: frames per second of the render loop (two renders and two meshes
   per frame: the smooth surface, whose one render makes the geometry-only and the
   wrinkle-map panels, and the ground truth), the compose cost per frame, and the one-off
   bake. Not run by default: ``scripts/bench/bench_animate.py`` measures animate for issue 20.
3. The ``eri3d wrinklemaps`` GLB (diego, maps baked as the command does: 1024^2, level 2)
   at mesh levels ``--glb-levels``: bytes with sparse morph targets vs all dense, the
   fraction of vertices each target stores (POSITION changed, NORMAL changed, the union
   that is stored), encode time both ways (median of ``--repeats`` interleaved runs), the
   size with separate index sets per attribute, and how far normals would be off on the
   positions' index set alone.

Run: ``python scripts/bench/bench_wrinklemaps.py [--repeats 5] [--frames 6] [--parts compose,animate,glb]
[--json]`` (``--json``: table on stderr, results as JSON on stdout, for ``scripts/bench/bench_all.py``).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchlib import json_mode, median_times, record  # noqa: E402  (scripts/ is on sys.path when a script runs)

from eri3d.texture.wrinklemaps import WrinkleMaps, compose  # noqa: E402


def bench_compose(repeats: int, size: int = 2048, k: int = 52) -> dict:
    rng = np.random.default_rng(0)
    logs = (rng.standard_normal((k, size, size), dtype=np.float32) * 0.05).astype(np.float32)
    names = tuple(f"b{i}" for i in range(k))
    maps = WrinkleMaps(names, logs, np.ones((size, size), bool), np.ones(k))
    weights = dict(zip(names, rng.uniform(0.05, 1.0, k)))
    w = np.array([weights[n] for n in names], np.float32)
    out = np.empty((size, size), np.float32)
    flat = logs.reshape(k, -1)

    def dot():
        np.dot(w, flat, out=out.reshape(-1))

    def loop():
        acc = np.zeros((size, size), np.float32)
        for i in range(k):
            acc += w[i] * logs[i]

    def eri3d():
        compose(maps, weights, out=out)

    t = median_times({"compose": eri3d, "dot": dot, "loop": loop}, repeats)
    base = min(t["dot"], t["loop"])
    return {**t, "baseline": base, "ratio": t["compose"] / base}


def bench_animate(frames: int) -> dict:
    from eri3d.app.animate_cmd import animate_track

    with tempfile.TemporaryDirectory() as tmp:
        doc = animate_track(
            ROOT / "assets" / "examples" / "sample_track.csv",
            "diego",
            Path(tmp) / "out",
            size=512,
            texture_size=1024,
            subdivisions=2,
            max_frames=frames,
        )
    return {k: doc[k] for k in ("frames", "render_fps", "compose_seconds_per_frame", "bake_seconds")}


def bench_glb(levels, repeats: int, texture_size: int = 1024) -> list[dict]:
    from eri3d.faces.albedo import skin_albedo
    from eri3d.faces.model import load_face_model
    from eri3d.texture.wrinkle_export import encode_wrinkle_glb
    from eri3d.texture.wrinklemaps import bake_wrinkle_maps

    model = load_face_model()
    maps = bake_wrinkle_maps(model, "diego", size=texture_size, subdivisions=2)
    albedo = skin_albedo(model.identity_tone("diego"), size=texture_size, model=model)
    rows = []
    for level in levels:
        sizes = {}

        def encoder(sparse):
            def run():
                sizes[sparse] = len(encode_wrinkle_glb(model, maps, albedo=albedo, subdivisions=level, sparse=sparse))

            return run

        t = median_times({"sparse": encoder(True), "dense": encoder(False)}, repeats)
        base = model.mesh("diego", "neutral", wrinkles=False, subdivisions=level)
        n = len(base.vertices)
        index_bytes = 2 if n <= 65536 else 4
        pos = nrm = union = 0
        separate = shared = 0
        angles = []
        for name in model.blendshape_names:
            m = model.mesh("diego", {name: 1.0}, wrinkles=False, subdivisions=level)
            p = np.any((m.vertices - base.vertices).astype(np.float32) != 0, axis=1)
            q = np.any((m.normals - base.normals).astype(np.float32) != 0, axis=1)
            pos, nrm, union = pos + p.sum(), nrm + q.sum(), union + (p | q).sum()
            separate += sum(min(k * (12 + index_bytes), 12 * n) for k in (p.sum(), q.sum()))
            shared += min((p | q).sum() * (24 + index_bytes), 24 * n)
            lost = q & ~p  # normal changes a positions-only index set would drop
            cos = np.sum(m.normals[lost] * base.normals[lost], axis=1)
            angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
        total = 52 * n
        ang = np.concatenate(angles)
        rows.append(
            {
                "level": level,
                "vertices": n,
                "sparse_mb": sizes[True] / 1e6,
                "dense_mb": sizes[False] / 1e6,
                "morph_dense_mb": 24 * total / 1e6,
                "morph_shared_mb": shared / 1e6,
                "morph_separate_mb": separate / 1e6,
                "pos_frac": pos / total,
                "nrm_frac": nrm / total,
                "stored_frac": union / total,
                "t_sparse": t["sparse"],
                "t_dense": t["dense"],
                "lost_normals": int(len(ang)),
                "lost_max_deg": float(ang.max()) if len(ang) else 0.0,
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats per timing (median); default 5")
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--parts", default="compose,glb", help="which of compose,animate,glb to run (default compose,glb)")
    ap.add_argument("--glb-levels", default="0,1,2", help="GLB mesh levels for part 3")
    ap.add_argument("--json", action="store_true", help="print the results as JSON on stdout (table on stderr)")
    args = ap.parse_args()
    if args.json:
        json_mode("bench_wrinklemaps.py")
    parts = args.parts.split(",")
    if "compose" in parts:
        c = bench_compose(args.repeats)
        print(f"1. compose 52 maps at 2048^2 (median of {args.repeats} interleaved runs)")
        print(f"   compose {c['compose']:.3f} s   np.dot {c['dot']:.3f} s   loop {c['loop']:.3f} s")
        print(f"   ratio to the faster bare weighted sum: {c['ratio']:.2f}  (goal <= 1.5)")
        record(
            "compose 52 maps at 2048^2: time",
            c["ratio"],
            baseline="faster of np.dot and an in-place loop",
            goal="<= 1.5",
        )
    if "animate" in parts:
        a = bench_animate(args.frames)
        print(f"\n2. eri3d animate, 512 px, level 2, 1024^2 maps, {a['frames']} frames")
        print(
            f"   {a['render_fps']:.2f} frames/s (3 renders + 2 meshes a frame); compose "
            f"{1000 * a['compose_seconds_per_frame']:.1f} ms/frame; bake {a['bake_seconds']:.1f} s once"
        )
        record("animate 512 px, level 2, 1024^2 maps: render loop", a["render_fps"], unit="frames/s")
    if "glb" in parts:
        print(f"\n3. eri3d wrinklemaps GLB, diego, 1024^2 maps (median of {args.repeats} interleaved encodes)")
        for r in bench_glb([int(x) for x in args.glb_levels.split(",")], args.repeats):
            print(
                f"   level {r['level']} ({r['vertices']} vertices): {r['sparse_mb']:.2f} MB sparse vs "
                f"{r['dense_mb']:.2f} MB dense ({r['sparse_mb'] / r['dense_mb']:.2f}x); morph data "
                f"{r['morph_shared_mb']:.2f} MB vs {r['morph_dense_mb']:.2f} (separate index sets "
                f"{r['morph_separate_mb']:.2f})"
            )
            print(
                f"     vertices stored per target: POSITION changed {r['pos_frac']:.3f}, NORMAL changed "
                f"{r['nrm_frac']:.3f}, stored (union) {r['stored_frac']:.3f}; encode {r['t_sparse']:.2f} s "
                f"vs {r['t_dense']:.2f} s dense"
            )
            print(
                f"     normals on the positions' index set alone would drop {r['lost_normals']} normal "
                f"changes (52 targets), up to {r['lost_max_deg']:.2f} deg"
            )
            record(f"wrinklemaps GLB level {r['level']}: size, sparse morph targets", r["sparse_mb"], unit="MB")
            record(f"wrinklemaps GLB level {r['level']}: size, dense morph targets", r["dense_mb"], unit="MB")


if __name__ == "__main__":
    main()
