"""Wrinkle-map benchmarks (issue 14), each against a baseline measured in the same run.

1. Composing 52 log wrinkle maps at 2048^2 (float32, every weight non-zero, so no map is
   skipped) with :func:`eri3d.texture.wrinklemaps.compose` vs a bare weighted sum of the
   same 52 arrays (the faster of ``np.dot`` and an in-place ``acc += w_i * L_i`` loop).
   Goal <= 1.5x. Median of ``--repeats`` interleaved runs.
2. ``eri3d animate`` at 512 px (level 2, 1024^2 maps) on the sample track's first
   ``--frames`` frames: frames per second of the render loop (three renders and two
   meshes per frame: geometry only, wrinkle maps, ground truth), the compose cost per
   frame, and the one-off bake.

Run: ``python scripts/bench_wrinklemaps.py [--repeats 5] [--frames 6]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchlib import median_times  # noqa: E402  (scripts/ is on sys.path when a script runs)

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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frames", type=int, default=6)
    args = ap.parse_args()
    c = bench_compose(args.repeats)
    print(f"1. compose 52 maps at 2048^2 (median of {args.repeats} interleaved runs)")
    print(f"   compose {c['compose']:.3f} s   np.dot {c['dot']:.3f} s   loop {c['loop']:.3f} s")
    print(f"   ratio to the faster bare weighted sum: {c['ratio']:.2f}  (goal <= 1.5)")
    a = bench_animate(args.frames)
    print(f"\n2. eri3d animate, 512 px, level 2, 1024^2 maps, {a['frames']} frames")
    print(
        f"   {a['render_fps']:.2f} frames/s (3 renders + 2 meshes a frame); compose "
        f"{1000 * a['compose_seconds_per_frame']:.1f} ms/frame; bake {a['bake_seconds']:.1f} s once"
    )


if __name__ == "__main__":
    main()
