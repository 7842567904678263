"""Texture-space benchmarks, each against a baseline measured in the same run.

1. Applying an ERI to a 4096x4096 RGB texture in every mode vs a bare numpy multiply of
   the same arrays (goal <= 1.2x in each of 3 rounds: the operation is memory-bound and
   the multiply is its floor). Variants are interleaved and the median of ``--repeats``
   taken per round; the worst round is recorded.
2. UV rasterisation + bake of the baked ERI (152k-triangle head) at 2048^2 and 4096^2:
   wall and CPU time with the load average, and the growth of the peak resident memory of
   a fresh process doing only that (goal at 4096^2: <= 1 s, <= 1 GB above the mesh); at
   2048^2 also the old array path (float64 (N, N, 3) positions, normals and irradiance),
   its time and how far the ratios differ.
3. The ERI projected from 4 rendered views at 2048^2 vs the bake at the same size.

Run: ``python scripts/bench/bench_texture.py [--repeats 5] [--json]`` (``--json``: table on
stderr, results as JSON on stdout, for ``scripts/bench/bench_all.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchlib import json_mode, median_times, record  # noqa: E402  (scripts/ is on sys.path when a script runs)

from eri3d.core.ratio import apply_ratio  # noqa: E402


def bench_apply(repeats: int, rounds: int = 3) -> list[tuple]:
    """``(mode, [ratio per round])``: in each of ``rounds`` rounds, the median of ``repeats``
    interleaved runs of every mode over that of the bare multiply of the same arrays."""
    rng = np.random.default_rng(0)
    n = 4096
    img = rng.uniform(0.05, 1.0, (n, n, 3)).astype(np.float32)
    r1 = rng.uniform(0.5, 1.5, (n, n)).astype(np.float32)
    r3 = rng.uniform(0.5, 1.5, (n, n, 3)).astype(np.float32)
    apply_ratio(img[:8, :8], r1[:8, :8], mode="yuv")  # compile
    fns = {
        "bare multiply (H,W,3)*(H,W,1)": lambda: img * r1[..., None],
        "bare multiply (H,W,3)*(H,W,3)": lambda: img * r3,
        "single": lambda: apply_ratio(img, r1, mode="single"),
        "luma": lambda: apply_ratio(img, r1, mode="luma"),
        "yuv": lambda: apply_ratio(img, r1, mode="yuv"),
        "rgb": lambda: apply_ratio(img, r3, mode="rgb"),
    }
    modes = ("single", "luma", "yuv", "rgb")
    ratios = {m: [] for m in modes}
    for _ in range(rounds):
        t = median_times(fns, repeats)
        base1, base3 = t["bare multiply (H,W,3)*(H,W,1)"], t["bare multiply (H,W,3)*(H,W,3)"]
        for m in modes:
            ratios[m].append(t[m] / (base3 if m == "rgb" else base1))
    return [(m, ratios[m]) for m in modes]


BAKE = """
import json, os, sys, time
sys.path.insert(0, {root!r})
import numpy as np
from eri3d.faces import load_face_model
from eri3d.render import default_scene
from eri3d.texture import bake_ratio, lambert_irradiance, uv_rasterize
from eri3d.texture.bake import ratio_of
m = load_face_model(); sc = default_scene(512)
a, ap = m.mesh("erik", "neutral"), m.mesh("erik", "smile")
uv_rasterize(a, 64); bake_ratio(a, ap, sc.lights, 64, ambient=sc.ambient)  # compile
def status(key):  # kB, from /proc/self/status
    return next(int(x.split()[1]) for x in open("/proc/self/status") if x.startswith(key + ":"))
open("/proc/self/clear_refs", "w").write("5")  # Linux: the peak (VmHWM) restarts at the current RSS
before = status("VmRSS")
load = os.getloadavg()[0]
c = time.process_time(); t = time.perf_counter(); uvm = uv_rasterize(a, {n}); t_raster = time.perf_counter() - t
eri = bake_ratio(a, ap, sc.lights, uvm, ambient=sc.ambient)
t_total = time.perf_counter() - t; cpu = time.process_time() - c
peak = status("VmHWM")
out = dict(raster=t_raster, bake=t_total - t_raster, cpu=cpu, peak_mb=(peak - before) / 1024, load=load)
if {reference}:  # the array path the kernels replaced: (N, N, 3) positions, normals, irradiance
    def old(mesh):
        cov = uvm.coverage
        e = np.zeros(cov.shape + (3,))
        e[cov] = lambert_irradiance(uvm.positions(mesh)[cov], uvm.normals(mesh)[cov], sc.lights, sc.ambient)
        return e
    t = time.perf_counter()
    ref = ratio_of(old(ap), old(a), uvm.coverage, eri.mode)
    out["reference"] = time.perf_counter() - t
    rel = np.abs(eri.ratio.astype(np.float64) - ref.ratio) / ref.ratio
    out.update(max_rel=float(rel.max()), median_rel=float(np.median(rel[eri.valid])),
               same_valid=bool(np.array_equal(eri.valid, ref.valid)))
print(json.dumps(out))
"""


def bench_bake() -> list[dict]:
    """One fresh process per size (peak memory of that alone); at 2048^2 also the old array
    path, its time and the largest / median relative difference of the ratios."""
    out = []
    for n in (2048, 4096):
        code = BAKE.format(root=str(ROOT), n=n, reference=n == 2048)
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        out.append({"size": n, **json.loads(res.stdout.strip().splitlines()[-1])})
    return out


def bench_projection(repeats: int) -> dict:
    from eri3d.faces import load_face_model
    from eri3d.render import default_scene, front_camera, shared_renderer
    from eri3d.texture import View, bake_ratio, project_to_uv, uv_rasterize

    m, sc, r = load_face_model(), default_scene(512), shared_renderer()
    a, ap = m.mesh("erik", "neutral"), m.mesh("erik", "smile")
    uvm = uv_rasterize(a, 2048)
    cams = [front_camera(512, yaw_deg=y) for y in (0.0, 40.0, -40.0, 80.0)]
    views = {
        k: [View.from_render(c, sc.with_camera(c).render(r, mesh, albedo=False, passes=("depth",))) for c in cams]
        for k, mesh in (("a", a), ("ap", ap))
    }

    def project():
        project_to_uv(uvm, a, views["a"])
        project_to_uv(uvm, ap, views["ap"])

    t = median_times(
        {"bake": lambda: bake_ratio(a, ap, sc.lights, uvm, ambient=sc.ambient), "project": project}, repeats
    )
    return t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats per timing (median); default 5")
    ap.add_argument("--json", action="store_true", help="print the results as JSON on stdout (table on stderr)")
    args = ap.parse_args()
    if args.json:
        json_mode("bench_texture.py")
    print("1. apply an ERI to a 4096x4096 RGB texture: time / bare multiply, 3 rounds, each the median of",
          args.repeats, "interleaved runs (goal <= 1.2 in every round)")  # fmt: skip
    print(f"{'mode':<10}{'round 1':>9}{'round 2':>9}{'round 3':>9}{'worst':>8}   load {os.getloadavg()[0]:.1f}")
    for mode, rounds in bench_apply(args.repeats):
        print(f"{mode:<10}" + "".join(f"{r:>9.2f}" for r in rounds) + f"{max(rounds):>8.2f}")
        record(
            f"apply ERI to 4096^2 RGB, mode {mode}: time (worst of 3 rounds)", max(rounds),
            baseline="bare numpy multiply", goal="<= 1.2",
        )  # fmt: skip
    print("\n2. UV rasterisation + bake (152k triangles), fresh process per size (goal at 4096^2: <= 1 s, <= 1 GB)")
    print(f"{'size':<8}{'raster s':>10}{'bake s':>10}{'total s':>9}{'cpu s':>8}{'peak MB':>9}{'load':>6}")
    for row in bench_bake():
        total = row["raster"] + row["bake"]
        print(
            f"{row['size']:<8}{row['raster']:>10.2f}{row['bake']:>10.2f}{total:>9.2f}{row['cpu']:>8.2f}"
            f"{row['peak_mb']:>9.0f}{row['load']:>6.1f}"
        )
        goal = {"goal": "<= 1"} if row["size"] == 4096 else {}
        load = f"1-min load {row['load']:.1f} on {os.cpu_count()} cores"
        record(f"UV raster + bake {row['size']}^2 (152k triangles): time", total, unit="s", baseline=load, **goal)
        record(f"UV raster + bake {row['size']}^2: CPU time (all threads)", row["cpu"], unit="s", baseline=load)
        record(
            f"UV raster + bake {row['size']}^2: peak RSS above the mesh", row["peak_mb"], unit="MB",
            **({"goal": "<= 1024"} if row["size"] == 4096 else {}),
        )  # fmt: skip
        if "reference" in row:
            print(
                f"        old array path (bake only) {row['reference']:.2f} s: {row['reference'] / row['bake']:.0f}x "
                f"slower; ratios differ by max {row['max_rel']:.1e}, median {row['median_rel']:.1e} relative; "
                f"same validity: {row['same_valid']}"
            )
            record(
                f"bake {row['size']}^2: speed-up", row["reference"] / row["bake"],
                baseline="old array path (float64 (N, N, 3) arrays)",
            )  # fmt: skip
            record(f"bake {row['size']}^2: max relative difference", row["max_rel"], unit="", baseline="old array path")
    print("\n3. ERI from 4 rendered views (512 px) projected into 2048^2, vs the bake at 2048^2")
    t = bench_projection(max(2, args.repeats // 2))
    print(f"bake {t['bake']:.2f} s, projection (A and A') {t['project']:.2f} s, ratio {t['project'] / t['bake']:.2f}")
    record("ERI projected from 4 views into 2048^2: time", t["project"] / t["bake"], baseline="bake at 2048^2")


if __name__ == "__main__":
    main()
