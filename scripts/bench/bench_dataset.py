"""Benchmark ``eri3d dataset``: samples per minute at 256 and 512 px on 1 and 2 local
processes, the same sets through a Dask LocalCluster with 2 workers, and peak memory per
worker.

    PYOPENGL_PLATFORM=egl python scripts/bench/bench_dataset.py [--n256 12] [--n512 8] [--rows out.json] [--json]

Every run makes a fresh set with the default config (subdivision 2, 512-texel skins) but
the resolution. Two rates are given: ``wall`` (whole run, process start-up included) and
``steady`` (from the first finished sample to the last: (n - 1) / time), which is what a
long run sees. The median CPU time per sample (of the worker process, all its threads)
shows whether workers slow each other down beyond sharing the cores. Goals (issue 12):
2 processes >= 1.8x one; Dask within 10 % of local processes. The machine's load average
is printed: other jobs on the same cores skew every number.
All runs of one resolution must give byte-identical sets (checked). ``--rows FILE`` writes
every run's numbers to FILE; ``--json``: the table on stderr and the results (speed-ups
and Dask ratios against their goals, the check that every run gave the same files, the
steady and wall rates, the load averages) as JSON on stdout, for ``scripts/bench/bench_all.py``.
``--repeats`` is accepted for bench_all and ignored: each set runs once (its ``n`` samples
are what the rates average over).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from benchlib import json_mode, record  # noqa: E402  (scripts/ is on sys.path when a script runs)

from eri3d.dataset import generate, resolve_config  # noqa: E402
from eri3d.dataset.layout import read_manifest  # noqa: E402


def run_set(out: Path, n: int, resolution: int, *, workers: int = 1, dask: bool = False) -> dict:
    cfg = resolve_config({"resolution": resolution})
    stamps: list[float] = []
    start = time.perf_counter()
    if dask:
        import distributed

        with (
            distributed.LocalCluster(
                n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None, silence_logs=40
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            ready = time.perf_counter()
            report = generate(out, n, 0, cfg, client=client, progress=lambda d, t: stamps.append(time.perf_counter()))
    else:
        ready = start
        report = generate(out, n, 0, cfg, workers=workers, progress=lambda d, t: stamps.append(time.perf_counter()))
    wall = time.perf_counter() - start
    done = stamps[1:]  # stamps[0]: before any work
    steady = (len(done) - 1) / (done[-1] - done[0]) * 60 if len(done) > 1 else float("nan")
    return {
        "resolution": resolution,
        "n": n,
        "mode": "dask" if dask else f"local x{workers}",
        "wall_s": wall,
        "cluster_start_s": ready - start,
        "wall_per_min": n / wall * 60,
        "steady_per_min": steady,
        "peak_rss_mb": sorted(report.peak_rss_mb.values()),
        "cpu_s_per_sample": sorted(report.sample_cpu_seconds)[len(report.sample_cpu_seconds) // 2],
        "s_per_sample_in_worker": sorted(report.sample_seconds)[len(report.sample_seconds) // 2],
        "manifest": [r["files"] for _, r in sorted(read_manifest(out).records.items())],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n256", type=int, default=12)
    ap.add_argument("--n512", type=int, default=8)
    ap.add_argument("--rows", type=Path, help="also write every run's numbers to this JSON file")
    ap.add_argument("--repeats", type=int, help="ignored (for bench_all.py): each set runs once")
    ap.add_argument("--json", action="store_true", help="print the results as JSON on stdout (table on stderr)")
    args = ap.parse_args()
    if args.json:
        json_mode("bench_dataset.py")
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    record("load average before", os.getloadavg()[0], unit=f"on {os.cpu_count()} cores")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for resolution, n in ((256, args.n256), (512, args.n512)):
            runs = [
                run_set(Path(tmp) / f"{resolution}-1", n, resolution, workers=1),
                run_set(Path(tmp) / f"{resolution}-2", n, resolution, workers=2),
                run_set(Path(tmp) / f"{resolution}-dask", n, resolution, dask=True),
            ]
            same = all(r["manifest"] == runs[0]["manifest"] for r in runs)
            record(
                f"{resolution} px: runs whose files equal the 1-process run's",
                sum(r["manifest"] == runs[0]["manifest"] for r in runs),
                unit="of 3",
                goal=">= 3",
            )
            for r in runs:
                r["identical_files"] = same
                r.pop("manifest")
                rows.append(r)
                print(
                    f"{resolution:4d} px  {r['mode']:9s}  n={n:3d}  wall {r['wall_s']:6.1f} s  "
                    f"{r['wall_per_min']:5.1f}/min (wall)  {r['steady_per_min']:5.1f}/min (steady)  "
                    f"median per sample {r['s_per_sample_in_worker']:.2f} s wall, {r['cpu_s_per_sample']:.2f} s CPU  "
                    f"peak RSS per worker {', '.join(f'{m:.0f}' for m in r['peak_rss_mb'])} MB"
                    + (f"  (cluster start {r['cluster_start_s']:.1f} s)" if r["mode"] == "dask" else ""),
                    flush=True,
                )
            one, two, dask = runs
            print(
                f"{resolution:4d} px  speed-up 2 vs 1 process: {two['steady_per_min'] / one['steady_per_min']:.2f}x "
                f"steady, {two['wall_per_min'] / one['wall_per_min']:.2f}x wall; Dask / local x2: "
                f"{dask['steady_per_min'] / two['steady_per_min']:.2f} steady, "
                f"{dask['wall_per_min'] / two['wall_per_min']:.2f} wall; identical files: {same}",
                flush=True,
            )
            for r in runs:
                record(f"{resolution} px, {r['mode']}: steady rate", r["steady_per_min"], unit="samples/min")
                record(f"{resolution} px, {r['mode']}: wall rate", r["wall_per_min"], unit="samples/min")
            record(
                f"{resolution} px, 2 processes vs 1: steady rate",
                two["steady_per_min"] / one["steady_per_min"],
                baseline="1 local process",
                goal=">= 1.8",
            )
            record(
                f"{resolution} px, Dask LocalCluster (2 workers): steady rate",
                dask["steady_per_min"] / two["steady_per_min"],
                baseline="2 local processes",
                goal=">= 0.9",
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    record("load average after", os.getloadavg()[0], unit=f"on {os.cpu_count()} cores")
    if args.rows:
        args.rows.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
