"""``eri3d animate`` at 512 px (issue 20: >= 10 frames/s end to end), absolute times with the
load average (there is no same-run baseline for a frame rate).

1. The sample track (24 frames; diego, level 2, 1024^2 maps) through
   :func:`eri3d.app.animate_cmd.animate_track` in a fresh process: wall time from the call
   to the files written, the one-off setup (maps, albedo, renderer), the frame loop in
   frames per second (compose, two meshes, two renders, panels, scores, H.264) and its
   CPU seconds per frame (all threads, the renderer's included).
2. The floor of that loop on this machine: the CPU time of one frame's two renders alone
   (Mesa's llvmpipe rasterises on the CPU; the smooth surface untextured with its uv pass,
   the wrinkled truth with face ids and barycentrics), and the frame rate that leaves on
   the machine's cores if nothing else ran.
3. ``eri3d animate --preview`` of the same track: wall time to the GLB and the page that
   plays it in the browser.

Run: ``python scripts/bench/bench_animate.py [--frames 24] [--json]`` (``--json``: table on
stderr, results as JSON on stdout, for ``scripts/bench/bench_all.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchlib import json_mode, record  # noqa: E402  (scripts/ is on sys.path when a script runs)

TRACK = ROOT / "assets" / "examples" / "sample_track.csv"

RUN = """
import json, os, sys, tempfile, time
sys.path.insert(0, {root!r})
from pathlib import Path
t = time.perf_counter(); load = os.getloadavg()[0]
from eri3d.app.animate_cmd import animate_track, preview_track
with tempfile.TemporaryDirectory() as tmp:
    doc = animate_track(Path({track!r}), "diego", Path(tmp) / "a", size=512, texture_size=1024, subdivisions=2,
                        max_frames={frames})
    wall = time.perf_counter() - t
    t = time.perf_counter()
    preview_track(Path({track!r}), "diego", Path(tmp) / "p", texture_size=1024, subdivisions=2)
    preview = time.perf_counter() - t
loop = doc["frames"] / doc["render_fps"]
print(json.dumps(dict(frames=doc["frames"], wall=wall, loop=loop, fps=doc["render_fps"],
                      cpu_per_frame=doc["frame_cpu_seconds"], preview=preview, load=load)))
"""

FLOOR = """
import json, sys, time
sys.path.insert(0, {root!r})
from eri3d.app.animate_cmd import read_track
from eri3d.faces import load_face_model, skin_albedo
from eri3d.render import Scene, front_camera, shared_renderer
from eri3d.texture.wrinklemaps import CANONICAL_AMBIENT, CANONICAL_RIG
model = load_face_model()
_, frames = read_track({track!r}, model.blendshape_names)
albedo = skin_albedo(model.identity_tone("diego"), size=1024, model=model)
scene, r = Scene(front_camera(512), lights=CANONICAL_RIG, ambient=CANONICAL_AMBIENT), shared_renderer(512, 512)
best = float("inf")
for w in frames[8:12]:
    smooth = model.mesh("diego", w, wrinkles=False, subdivisions=2)
    truth = model.mesh("diego", w, wrinkles=True, subdivisions=2, albedo=albedo)
    for _ in range(2):  # the second time the meshes are on the GPU already, as in the loop
        c = time.process_time()
        scene.render(r, smooth, albedo=False, passes=("uv", "depth"))
        scene.render(r, truth, passes=("face_id", "bary"))
        best = min(best, time.process_time() - c)
print(json.dumps(dict(render_cpu=best, faces=len(truth.faces))))
"""


def child(code: str) -> dict:
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=24, help="frames of the sample track (default: all 24)")
    ap.add_argument("--repeats", type=int, help="ignored (one run; accepted for bench_all.py)")
    ap.add_argument("--json", action="store_true", help="print the results as JSON on stdout (table on stderr)")
    args = ap.parse_args()
    if args.json:
        json_mode("bench_animate.py")
    cores = os.cpu_count()
    a = child(RUN.format(root=str(ROOT), track=str(TRACK), frames=args.frames))
    f = child(FLOOR.format(root=str(ROOT), track=str(TRACK)))
    load = f"1-min load {a['load']:.1f} on {cores} cores"
    print(f"1. eri3d animate, sample track ({a['frames']} frames), 512 px, level 2, 1024^2 maps ({load})")
    print(f"   end to end {a['wall']:.1f} s: setup {a['wall'] - a['loop']:.1f} s, frame loop {a['loop']:.1f} s")
    print(f"   frame loop {a['fps']:.2f} frames/s, {a['cpu_per_frame']:.3f} CPU s per frame (all threads)")
    print(f"2. floor: one frame's two renders ({f['faces']} triangles each) {f['render_cpu']:.3f} CPU s")
    print(f"   -> at most {cores / f['render_cpu']:.1f} frames/s on {cores} idle cores if nothing else ran")
    print(f"3. eri3d animate --preview: {a['preview']:.1f} s to head.glb + preview.html")
    record("animate 512 px, sample track: frame loop", a["fps"], unit="frames/s", baseline=load, goal=">= 10")
    record("animate 512 px, sample track: end to end", a["frames"] / a["wall"], unit="frames/s", baseline=load)
    record("animate 512 px: CPU per frame (all threads)", a["cpu_per_frame"], unit="s", baseline=load)
    record(
        "animate 512 px: the two renders' CPU per frame (llvmpipe)", f["render_cpu"], unit="s",
        baseline=f"bound {cores / f['render_cpu']:.1f} frames/s on {cores} cores",
    )  # fmt: skip
    record("animate --preview, sample track: time to the page", a["preview"], unit="s", baseline=load)


if __name__ == "__main__":
    main()
