"""Issue 20's end-to-end goals timed as a user runs them, with the machine's load average.

    python scripts/bench/bench_interactive.py [--only usermesh,ict,demo,tests] [--kit DIR] [--json]

Each job runs in a subprocess (wall time, the process's peak resident memory, its CPU
time, the 1-minute load average before and after), against the issue's goals:

* ``usermesh``: ``eri3d map3d --target`` a 152k-face head without UVs (the built-in diego
  at level 2, welded, written as a bare OBJ), ``--landmarks auto``: <= 15 s, <= 1.5 GB;
* ``ict``: ``eri3d map3d`` onto an ICT FaceKit head (``--kit``, default
  ``../shared/data/ict-facekit``; skipped when absent) with the kit's 68 landmark
  vertices: <= 20 s;
* ``demo``: ``eri3d demo``: <= 60 s;
* ``tests``: the README's test command (``python -m pytest -q``): <= 240 s (only when
  asked for with ``--only``: it takes minutes).

There is no same-run baseline for a whole command, so the values are absolute seconds;
on a shared machine read them with the load average beside them (and the CPU seconds,
which a loaded machine inflates less). ``--repeats`` is accepted for bench_all and ignored.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts" / "bench"))

import benchlib  # noqa: E402

WRAPPER = """
import atexit, resource, sys, time
c0 = time.process_time()
def _report():
    r = resource.getrusage(resource.RUSAGE_SELF)
    print("PEAK_KIB=%d CPU_S=%.2f" % (r.ru_maxrss, r.ru_utime + r.ru_stime), file=sys.stderr)
atexit.register(_report)
sys.argv = {argv!r}
from eri3d.app.cli import main
main()
"""


def timed(argv: list[str], cwd: Path) -> dict:
    """Run the eri3d CLI with ``argv`` in a subprocess: ok, wall_s, cpu_s, peak_gb, load."""
    load0 = os.getloadavg()[0]
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", WRAPPER.format(argv=argv)], capture_output=True, text=True, cwd=cwd)
    wall = time.perf_counter() - t
    stats = [x for x in proc.stderr.splitlines() if x.startswith("PEAK_KIB=")]
    peak = cpu = 0.0
    if stats:
        fields = dict(f.split("=") for f in stats[-1].split())
        peak, cpu = int(fields["PEAK_KIB"]) / 2**20, float(fields["CPU_S"])
    row = {"ok": proc.returncode == 0, "wall_s": wall, "cpu_s": cpu, "peak_gb": peak}
    row["load"] = f"{load0:.1f} -> {os.getloadavg()[0]:.1f}"
    if proc.returncode != 0:
        row["error"] = (proc.stderr.strip().splitlines() or ["?"])[-1][:300]
    return row


def head_without_uvs(path: Path) -> None:
    """The built-in diego at level 2 welded by position (76,477 vertices, 152,448
    triangles) as an OBJ of ``v`` and ``f`` lines only."""
    from eri3d.core.rows import unique_rows
    from eri3d.faces.model import load_face_model

    head = load_face_model().mesh("diego", "neutral", subdivisions=2)
    positions, ids = unique_rows(head.vertices, return_inverse=True)
    faces = ids[head.faces]
    text = "".join(f"v {a:.6f} {b:.6f} {c:.6f}\n" for a, b, c in positions.tolist())
    text += "".join(f"f {a} {b} {c}\n" for a, b, c in (faces + 1).tolist())
    path.write_text(text)


def report(name: str, row: dict, goal_s: float, goal_gb: float | None = None) -> None:
    extra = f", CPU {row['cpu_s']:.1f} s, peak {row['peak_gb']:.2f} GB, load {row['load']}"
    print(f"{name}: {'ok' if row['ok'] else 'FAILED'} {row['wall_s']:.1f} s wall{extra}")
    if not row["ok"]:
        print(f"    {row['error']}")
    benchlib.record(f"{name}: wall (load {row['load']})", row["wall_s"], unit="s", goal=f"<= {goal_s}")
    benchlib.record(f"{name}: CPU", row["cpu_s"], unit="s")
    if goal_gb is not None:
        benchlib.record(f"{name}: peak memory", row["peak_gb"], unit="GB", goal=f"<= {goal_gb}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="usermesh,ict,demo", help="comma-separated: usermesh, ict, demo, tests")
    ap.add_argument("--kit", type=Path, default=ROOT.parent / "shared" / "data" / "ict-facekit")
    ap.add_argument("--repeats", type=int, help="ignored (for bench_all.py): each job runs once")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.json:
        benchlib.json_mode("bench_interactive.py")
    jobs = args.only.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if "usermesh" in jobs:
            target = work / "head152k.obj"
            head_without_uvs(target)
            argv = ["eri3d", "map3d", "--target", str(target), "--landmarks", "auto", "--out", str(work / "u")]
            report("map3d onto a 152k-face head without UVs, --landmarks auto", timed(argv, ROOT), 15, 1.5)
        if "ict" in jobs:
            head = args.kit / "people" / "person_0001.obj"
            if head.is_file():
                marks = work / "ict_landmarks.json"
                indices = json.loads((args.kit / "vertex_indices.json").read_text())["idx_to_landmark_verts"]
                marks.write_text(json.dumps(indices))
                argv = ["eri3d", "map3d", "--target", str(head), "--landmarks", str(marks), "--out", str(work / "i")]
                report("map3d onto ICT person_0001, the kit's landmarks", timed(argv, ROOT), 20)
            else:
                print(f"ict: skipped ({head} not found)")
        if "demo" in jobs:
            report("eri3d demo", timed(["eri3d", "demo", "--out", str(work / "d")], ROOT), 60)
        if "tests" in jobs:
            load0 = os.getloadavg()[0]
            t = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=ROOT)
            row = {"ok": proc.returncode == 0, "wall_s": time.perf_counter() - t, "cpu_s": 0.0, "peak_gb": 0.0}
            row |= {"load": f"{load0:.1f} -> {os.getloadavg()[0]:.1f}", "error": f"exit status {proc.returncode}"}
            report("python -m pytest -q", row, 240)


if __name__ == "__main__":
    main()
