"""Benchmark of the 2D pipeline; every ratio is measured in this one run.

1. Our Delaunay piecewise-affine warp vs scikit-image's (``PiecewiseAffineTransform`` +
   ``warp``) on a 1024x1024 RGB float32 image with 81 points (goal: >= 30x), and the
   largest difference of their outputs (both without border anchors, so both are
   defined exactly on the points' convex hull and ``cval`` outside).
2. The full 2D mapping (Steps 2-5 with the Section 4 filter) at 1024x1024, ours vs the
   same steps with scikit-image's warp injected.
3. NCC weight map and adaptive filter at a small, the default and a large window
   (goal: large / default <= 1.5).
4. Peak memory per pixel of the full 2D mapping (Steps 2-5, filter and face masks, A, A'
   and B of one size) at 1 and 4 megapixels, each in a fresh process: the growth of the
   peak resident set (``VmHWM``) over the same process after a small warm-up mapping,
   divided by the pixel count. ``eri3d.image.mapping.MAPPING_BYTES_PER_PIXEL``, which the CLI uses to
   refuse inputs that would not fit in memory, must be at least the largest of these.

Timings are the median of several repeats (``time.perf_counter``). Run:
``python scripts/bench/bench_2d.py [--repeats N] [--json]`` (``--json``: the table on stderr and
the ratios as JSON on stdout, for ``scripts/bench/bench_all.py``).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time

import numpy as np
from benchlib import json_mode, median_times, record  # noqa: E402  (scripts/ is on sys.path when a script runs)
from skimage.transform import PiecewiseAffineTransform, warp

from eri3d.core.filtering import FilterSettings, adaptive_filter, weight_map
from eri3d.core.points import FeaturePoints
from eri3d.core.warp import _border_anchors, warp_image
from eri3d.image.mapping import MAPPING_BYTES_PER_PIXEL, hull_mask, map_expression

SIZE = 1024
MEMORY_SIDES = (1000, 2000)  # 1 and 4 megapixels


def skimage_warp(image, src_points, dst_points, *, output_shape, border=True):
    """The same warp with scikit-image: inverse map estimated from dst to src; with
    ``border``, the same 16 anchors as :mod:`eri3d.core.warp` (corners of the pixel extent and
    1/4, 1/2, 3/4 along each side) mapped to themselves (input and output of one size)."""
    src, dst = np.asarray(src_points, float), np.asarray(dst_points, float)
    if border:
        anchors = _border_anchors(tuple(output_shape[:2]))
        src, dst = np.vstack([src, anchors]), np.vstack([dst, anchors])
    tform = PiecewiseAffineTransform.from_estimate(dst, src)
    return warp(image, tform, output_shape=output_shape[:2], order=1, mode="constant", preserve_range=True).astype(
        np.float32
    )


def scene(seed: int = 0):
    rng = np.random.default_rng(seed)
    g = np.linspace(120, SIZE - 121, 9)
    src = np.array([(x, y) for y in g for x in g]) + rng.uniform(-15, 15, (81, 2))
    dst = src + rng.uniform(-8, 8, src.shape)
    y, x = np.mgrid[0:SIZE, 0:SIZE] / SIZE
    base = 0.5 + 0.2 * np.sin(2 * np.pi * (3 * x + 2 * y))[..., None] * np.float32([1.0, 0.8, 0.6])
    noise = rng.uniform(-0.05, 0.05, (SIZE, SIZE, 3))
    image = (base + noise).astype(np.float32)
    return src, dst, image


def bench_warp(repeats: int):
    src, dst, image = scene()
    ours = warp_image(image, src, dst, border=False)
    theirs = skimage_warp(image, src, dst, output_shape=image.shape, border=False)
    t = median_times(
        {
            "ours": lambda: warp_image(image, src, dst, border=False),
            "skimage": lambda: skimage_warp(image, src, dst, output_shape=image.shape, border=False),
        },
        repeats,
    )
    t_ours, t_sk = t["ours"], t["skimage"]
    return t_ours, t_sk, float(np.abs(ours - theirs).max())


def bench_mapping(repeats: int):
    src, dst, a = scene(1)
    a_prime = (a * (1 + 0.1 * np.sin(np.arange(SIZE) / 3.0))[:, None, None]).astype(np.float32)
    b = np.ascontiguousarray(a[::-1, ::-1] * 0.8)
    names = tuple(f"p{i}" for i in range(len(src)))
    pa, pap = FeaturePoints(names, src), FeaturePoints(names, dst)
    pb = FeaturePoints(names, 0.9 * src + (40.0, 60.0))  # B: a smaller face, placed elsewhere
    run = lambda w: map_expression(a, a_prime, b, pa, pap, pb, warp=w)  # noqa: E731
    ours, theirs = run(warp_image), run(skimage_warp)
    inside = hull_mask(ours.points_bg, b.shape)
    diff = float(np.abs(ours.b_prime - theirs.b_prime)[inside].max())
    t = median_times({"ours": lambda: run(warp_image), "skimage": lambda: run(skimage_warp)}, repeats)
    cpu = {}
    for name, w in (("ours", warp_image), ("skimage", skimage_warp)):  # CPU seconds (all threads): load-proof work
        c = time.process_time()
        for _ in range(max(1, repeats // 2)):
            run(w)
        cpu[name] = (time.process_time() - c) / max(1, repeats // 2)
    return t["ours"], t["skimage"], diff, cpu


def bench_filter(repeats: int):
    _, _, a = scene(2)
    rng = np.random.default_rng(3)
    a_prime = (a * (1 + 0.02 * rng.normal(size=a.shape[:2]))[..., None]).astype(np.float32)
    ratio = (a_prime[..., 0] / a[..., 0]).astype(np.float32)
    settings = (
        FilterSettings(window=3, sigma_smooth=2.0),
        FilterSettings(),
        FilterSettings(window=41, sigma_smooth=30.0),
    )
    rows = []
    for s in settings:
        w = weight_map(a, a_prime, window=s.window)
        t = median_times(
            {
                "ncc": lambda: weight_map(a, a_prime, window=s.window),
                "filter": lambda: adaptive_filter(ratio, w, sigma_smooth=s.sigma_smooth),
            },
            repeats,
        )
        rows.append((s, t["ncc"], t["filter"]))
    return rows


def memory_scene(side: int):
    """A, A', B (side x side RGB float32) and their points, scaled from :func:`scene`."""
    rng = np.random.default_rng(4)
    g = np.linspace(0.12, 0.88, 9) * side
    src = np.array([(x, y) for y in g for x in g]) + rng.uniform(-0.015, 0.015, (81, 2)) * side
    dst = src + rng.uniform(-0.008, 0.008, src.shape) * side
    y, x = np.mgrid[0:side, 0:side].astype(np.float32) / side
    a = (0.5 + 0.2 * np.sin(2 * np.pi * (3 * x + 2 * y))[..., None] * np.float32([1.0, 0.8, 0.6])).astype(np.float32)
    a_prime = (a * (1 + 0.1 * np.sin(np.arange(side, dtype=np.float32) / 3.0))[:, None, None]).astype(np.float32)
    b = np.ascontiguousarray(a[::-1, ::-1] * 0.8)
    names = tuple(f"p{i}" for i in range(len(src)))
    pa, pap = FeaturePoints(names, src), FeaturePoints(names, dst)
    return a, a_prime, b, pa, pap, FeaturePoints(names, 0.9 * src + 0.04 * side)


def _map_once(side: int) -> None:
    a, a_prime, b, pa, pap, pb = memory_scene(side)
    masks = (hull_mask(pa, a.shape), hull_mask(pap, a.shape))
    map_expression(a, a_prime, b, pa, pap, pb, face_masks=masks)


def _status_kb(field: str) -> int:
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith(field + ":"))


def memory_child(side: int) -> None:
    """In a fresh process: print the peak-RSS growth (bytes) of one mapping at ``side``.

    Linux keeps ``getrusage``'s ``ru_maxrss`` across ``execve``, so a child of a large
    process (a test run) would inherit its parent's peak; the peak is therefore read from
    ``/proc/self/status`` (``VmHWM``) after resetting it (``/proc/self/clear_refs``) to the
    current RSS once imports, numba kernels and thread pools are loaded.
    """
    _map_once(64)  # imports, numba kernels and thread pools loaded before the baseline
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")  # reset the peak RSS to the current RSS
        base = _status_kb("VmRSS")
        _map_once(side)
        peak = _status_kb("VmHWM")
    except OSError:  # no /proc: ru_maxrss (KiB on Linux), right when the parent is small
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        _map_once(side)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print((peak - base) * 1024)


def bench_memory():
    """(pixels, peak bytes) per size, each measured in its own process."""
    rows = []
    for side in MEMORY_SIDES:
        cmd = [sys.executable, __file__, "--memory-child", str(side)]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        rows.append((side * side, int(out.split()[-1])))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="repeats per timing (median); default 7")
    parser.add_argument("--memory-only", action="store_true", help="run only the memory benchmark (4.)")
    parser.add_argument("--memory-child", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--json", action="store_true", help="print the results as JSON on stdout (table on stderr)")
    args = parser.parse_args()
    if args.memory_child:
        memory_child(args.memory_child)
        return
    if args.json:
        json_mode("bench_2d.py")
    if not args.memory_only:
        run_timings(args.repeats)
    print("\n4. peak memory of the full 2D mapping (Steps 2-5 + filter + face masks; A, A', B of one size)")
    print(f"{'   size':<34}{'peak MB':>10}{'bytes/pixel':>13}")
    print("-" * 57)
    rows = bench_memory()
    for pixels, peak in rows:
        print(f"{f'   {pixels / 1e6:.0f} megapixels':<34}{peak / 1e6:>10.0f}{peak / pixels:>13.0f}")
    worst = max(peak / pixels for pixels, peak in rows)
    verdict = "covers" if MAPPING_BYTES_PER_PIXEL >= worst else "DOES NOT cover"
    print(f"   MAPPING_BYTES_PER_PIXEL = {MAPPING_BYTES_PER_PIXEL} {verdict} the measured {worst:.0f} bytes/pixel")
    record(
        "2D mapping peak memory per pixel (1 and 4 MP, worst)",
        worst / MAPPING_BYTES_PER_PIXEL,
        baseline=f"MAPPING_BYTES_PER_PIXEL = {MAPPING_BYTES_PER_PIXEL}",
        goal="<= 1",
    )


def run_timings(repeats: int) -> None:
    """Benchmarks 1-3."""
    t_ours, t_sk, diff = bench_warp(repeats)
    print(f"{'benchmark (1024x1024 RGB float32, 81 points)':<58}{'ours s':>9}{'skimage s':>11}{'ratio':>9}")
    print("-" * 87)
    print(f"{'1. warp (build + apply, no border anchors)':<58}{t_ours:>9.4f}{t_sk:>11.4f}{t_sk / t_ours:>8.1f}x")
    print(f"{'   max |ours - skimage| (values in [0.25, 0.75])':<58}{diff:>9.2e}")
    record("warp 1024^2 RGB, 81 points: speed-up", t_sk / t_ours, baseline="scikit-image PiecewiseAffine", goal=">= 30")
    t_ours, t_sk, diff, cpu = bench_mapping(repeats)
    print(f"{'2. full mapping, Steps 2-5 + filter (3 warps)':<58}{t_ours:>9.4f}{t_sk:>11.4f}{t_sk / t_ours:>8.1f}x")
    print(f"{'   the same in CPU seconds (all threads; load average ' + f'{os.getloadavg()[0]:.1f})':<58}"
          f"{cpu['ours']:>9.4f}{cpu['skimage']:>11.4f}{cpu['skimage'] / cpu['ours']:>8.1f}x")  # fmt: skip
    print(f"{'   max |B_prime ours - B_prime skimage| in the points hull':<58}{diff:>9.2e}")
    record(
        "full 2D mapping 1024^2 (Steps 2-5 + filter): speed-up", t_sk / t_ours,
        baseline="same with skimage warps", goal=">= 50",
    )  # fmt: skip
    record(
        "full 2D mapping 1024^2: CPU-time speed-up", cpu["skimage"] / cpu["ours"],
        baseline=f"same with skimage warps (load {os.getloadavg()[0]:.1f})",
    )  # fmt: skip
    rows = bench_filter(repeats)
    print()
    print("3. window-size independence (1024x1024; seconds, and ratio to the default settings)")
    print(
        f"{'   NCC window / sigma_smooth':<34}{'NCC s':>9}{'ratio':>7}"
        f"{'filter s':>10}{'ratio':>7}{'both s':>9}{'ratio':>7}"
    )
    print("-" * 83)
    ref = rows[1]
    for s, t_ncc, t_filt in rows:
        label = f"   {s.window} / {s.sigma_smooth:g}" + (" (default)" if s == FilterSettings() else "")
        both, ref_both = t_ncc + t_filt, ref[1] + ref[2]
        print(
            f"{label:<34}{t_ncc:>9.4f}{t_ncc / ref[1]:>7.2f}{t_filt:>10.4f}{t_filt / ref[2]:>7.2f}"
            f"{both:>9.4f}{both / ref_both:>7.2f}"
        )
    print("   (sigma <= 2 uses the exact Gaussian, cheaper than the 3 boxes used above 2 px)")
    large = rows[2]
    record(
        "NCC + filter, large window (41 / 30 px): time",
        (large[1] + large[2]) / (ref[1] + ref[2]),
        baseline="default window (7 / 5 px)",
        goal="<= 1.5",
    )
    print(f"\ngoals: warp >= 30x faster (skimage/ours); large/default window <= 1.5. repeats={repeats} (median)")


if __name__ == "__main__":
    main()
