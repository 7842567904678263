"""Real heads: eri3d map3d on ICT FaceKit heads as shipped, and the transferred presets
against the kit's own expressions (issue 18, items 3, 5, 6).

    python scripts/bench/bench_realheads.py [--kit ../shared/data/ict-facekit] [--sampled 3] [--quick]
                                      [--auto 2] [--write scripts/bench/bench_realheads.md] [--json]

For every head (the kit's mean head, its two identity meshes, the six people, and
``--sampled`` more people drawn from the 100 identity modes with the kit's own sampling)
it runs ``eri3d map3d --target HEAD.obj --landmarks <the kit's 68 vertex indices>`` for
eri3d's smile, frown, sad and raised_eyebrows presets in a subprocess (wall time and
peak memory of that process; the machine's load average beside them), and ``--auto`` of
the heads once more with ``--landmarks auto``. Then, in-process, each preset transferred
onto each person is compared with the kit's own shape for the same ARKit weights (ICT
expressions are additive deltas, so every person's true expression is known), in the
kit's expression region (vertices the kit moves by more than 1 mm): the median cosine
of the displacements, the median magnitude ratio (ours / the kit's), and the share of
the region ours leaves still (under a tenth of the kit's motion), with what the source
(eri3d's MakeHuman faceunits) itself moves there.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts" / "bench"))

import benchlib
import numpy as np

PRESETS = ("smile", "frown", "sad", "raised_eyebrows")
PEAK_WRAPPER = """
import atexit, resource, sys
atexit.register(lambda: print("PEAK_KIB=%d" % resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr))
sys.argv = {argv!r}
from eri3d.app.cli import main
main()
"""
"""Runs the CLI and prints its process's peak resident memory (KiB) on exit."""


def ict_names(arkit: str, names: list[str]) -> list[str]:
    """The kit's shape names for one ARKit name (mouthSmileLeft -> mouthSmile_L;
    browInnerUp -> browInnerUp_L + browInnerUp_R, the kit splits it)."""
    m = re.fullmatch(r"(.*)(Left|Right)", arkit)
    if m:
        return [m.group(1) + ("_L" if m.group(2) == "Left" else "_R")]
    if arkit in names:
        return [arkit]
    return [n for n in (arkit + "_L", arkit + "_R") if n in names]


def heads(kit: Path, sampled: int, work: Path) -> list[Path]:
    out = [kit / "generic_neutral_mesh.obj", kit / "identity000.obj", kit / "identity001.obj"]
    out += sorted((kit / "people").glob("person_*.obj"))
    for seed in range(7, 7 + sampled):
        path = work / f"sampled_{seed:04d}.obj"
        subprocess.run(
            [sys.executable, str(kit / "write_obj.py"), "person", str(path), "--seed", str(seed)],
            check=True,
            capture_output=True,
        )
        out.append(path)
    return out


def run_map3d(head: Path, landmarks: str, preset: str, out: Path, quick: bool) -> dict:
    """One ``eri3d map3d`` in a subprocess: exit status, wall time, peak RSS, the fit."""
    argv = [
        "eri3d",
        "map3d",
        "--target",
        str(head),
        "--landmarks",
        landmarks,
        "--expression",
        preset,
        "--out",
        str(out),
    ]
    if quick:
        argv += ["--texture-size", "512", "--size", "256"]
    code = PEAK_WRAPPER.format(argv=argv)
    load = os.getloadavg()[0]
    t, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    wall, after = time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    peak = [int(x.split("=")[1]) for x in proc.stderr.splitlines() if x.startswith("PEAK_KIB=")]
    row = {
        "head": head.stem,
        "landmarks": "auto" if landmarks == "auto" else "the kit's 68",
        "preset": preset,
        "ok": proc.returncode == 0,
        "wall_s": wall,
        "cpu_s": cpu,
        "peak_gb": (peak[-1] if peak else 0) / 2**20,
        "load": load,
    }
    scores = out / "scores.json"
    if proc.returncode == 0 and scores.is_file():
        r = json.loads(scores.read_text())["registration"]
        row |= {k: r[k] for k in ("rms_mm", "p95_mm", "flipped", "mapped", "landmark_rms_mm", "deformation_rms_mm")}
    else:
        row["error"] = (proc.stderr.strip().splitlines() or ["?"])[-1][:300]
    return row


def compare_presets(kit: Path, people: list[Path], model) -> list[dict]:
    """The transferred presets against the kit's own expressions (module docstring)."""
    from eri3d.faces.presets import EXPRESSIONS
    from eri3d.io.meshfiles import read_mesh
    from eri3d.meshes.transfer import register_user_mesh, transfer_expression
    from eri3d.meshes.unwrap import prepare_user_mesh

    e = np.load(kit / "expression_deltas.npz")
    names = [str(n) for n in e["names"]]
    deltas = e["deltas"].astype(np.float64)
    marks = json.loads((kit / "vertex_indices.json").read_text())["idx_to_landmark_verts"]
    rows = []
    for path in people:
        data = read_mesh(path)
        user = prepare_user_mesh(data, 256)
        reg = register_user_mesh(model, user, marks, subdivisions=2)
        fv = data.file_vertex[user.source_vertex]
        skin = np.zeros(data.n_file_vertices, bool)
        skin[fv[reg.parts.skin]] = True
        for preset in PRESETS:
            weights = EXPRESSIONS[preset]
            truth = np.zeros_like(deltas[0])
            for arkit, w in weights.items():
                for n in ict_names(arkit, names):
                    truth += w * deltas[names.index(n)]
            moved = transfer_expression(model, reg, user.mesh, "erik", preset)
            ours = np.zeros_like(truth)
            ours[fv] = moved - user.mesh.vertices
            region = skin & (np.linalg.norm(truth, axis=1) > 0.1)  # cm: more than 1 mm
            a, b = 10 * ours[region], 10 * truth[region]  # mm
            na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
            cos = np.einsum("ij,ij->i", a, b) / np.maximum(na * nb, 1e-12)
            rows.append(
                {
                    "head": path.stem,
                    "preset": preset,
                    "region": int(region.sum()),
                    "cosine": float(np.median(cos)),
                    "ratio": float(np.median(na / nb)),
                    "still": float(np.mean(na < 0.1 * nb)),
                    "kit_p95_mm": float(np.percentile(nb, 95)),
                    "ours_p95_mm": float(np.percentile(na, 95)),
                }
            )
    return rows


def table(rows: list[dict], cols: list[tuple[str, str, str]]) -> str:
    head = (
        "| "
        + " | ".join(c[1] for c in cols)
        + " |\n|"
        + "|".join("---" if c[2] == "s" else "---:" for c in cols)
        + "|\n"
    )
    body = ""
    for r in rows:
        cells = []
        for key, _, fmt in cols:
            v = r.get(key, "")
            cells.append(format(v, fmt) if fmt != "s" and isinstance(v, (int, float)) else str(v))
        body += "| " + " | ".join(cells) + " |\n"
    return head + body


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kit", type=Path, default=ROOT.parent / "shared" / "data" / "ict-facekit")
    ap.add_argument("--sampled", type=int, default=3)
    ap.add_argument("--heads", type=int, default=0, help="only the first N heads (0: all)")
    ap.add_argument("--auto", type=int, default=2, help="heads also run with --landmarks auto")
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--quick", action="store_true", help="texture 512, renders 256 px")
    ap.add_argument("--write", type=Path, help="write the tables into this markdown file")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--from-runs", type=Path, help="JSON lines of earlier runs (this script's output): only compare")
    args = ap.parse_args()
    if args.json:
        benchlib.json_mode("bench_realheads")
    from eri3d.faces.model import load_face_model

    presets = args.presets.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        marks = work / "ict_landmarks.json"
        marks.write_text(
            json.dumps(json.loads((args.kit / "vertex_indices.json").read_text())["idx_to_landmark_verts"])
        )
        all_heads = heads(args.kit, args.sampled, work)
        if args.heads:
            all_heads = all_heads[: args.heads]
        runs = (
            [json.loads(x) for x in args.from_runs.read_text().splitlines() if x.startswith("{")]
            if args.from_runs
            else []
        )
        for head in [] if args.from_runs else all_heads:
            for preset in presets:
                runs.append(run_map3d(head, str(marks), preset, work / f"{head.stem}-{preset}", args.quick))
                print(json.dumps(runs[-1]))
        for head in [] if args.from_runs else all_heads[: args.auto]:
            runs.append(run_map3d(head, "auto", presets[0], work / f"{head.stem}-auto", args.quick))
            print(json.dumps(runs[-1]))
        people = [h for h in all_heads if h.stem.startswith(("person", "sampled"))]
        compare = compare_presets(args.kit, people, load_face_model())
    ok = [r for r in runs if r["ok"]]
    benchlib.record("ICT map3d runs that succeed", len(ok) / len(runs), unit="fraction", goal=">= 1")
    if ok:
        benchlib.record("ICT map3d skin residual, worst RMS", max(r["rms_mm"] for r in ok), unit="mm", goal="<= 1.0")
        benchlib.record("ICT map3d flipped faces, worst", max(r["flipped"] for r in ok), unit="fraction", goal="<= 0")
        benchlib.record("ICT map3d wall time, worst", max(r["wall_s"] for r in ok), unit="s", goal="<= 120")
        benchlib.record("ICT map3d CPU time, worst", max(r["cpu_s"] for r in ok), unit="s")  # wall >= CPU / 2
        benchlib.record("ICT map3d peak memory, worst", max(r["peak_gb"] for r in ok), unit="GB", goal="<= 4")
    run_cols = [
        ("head", "head", "s"),
        ("landmarks", "landmarks", "s"),
        ("preset", "preset", "s"),
        ("ok", "ok", "s"),
        ("rms_mm", "skin RMS (mm)", ".2f"),
        ("p95_mm", "p95 (mm)", ".2f"),
        ("flipped", "flipped", ".4f"),
        ("deformation_rms_mm", "bend RMS (mm)", ".1f"),
        ("wall_s", "wall (s)", ".0f"),
        ("cpu_s", "CPU (s)", ".0f"),
        ("peak_gb", "peak (GB)", ".2f"),
        ("load", "load", ".1f"),
    ]
    cmp_cols = [
        ("head", "person", "s"),
        ("preset", "preset", "s"),
        ("region", "region vertices", "d"),
        ("cosine", "median cosine", ".3f"),
        ("ratio", "median magnitude ratio", ".2f"),
        ("still", "still", ".1%"),
        ("kit_p95_mm", "kit p95 (mm)", ".1f"),
        ("ours_p95_mm", "ours p95 (mm)", ".1f"),
    ]
    text = (
        f"One run of `python scripts/bench/bench_realheads.py` ({time.strftime('%Y-%m-%d')}, 2-core machine"
        f"{', --quick' if args.quick else ''}).\n\n" + table(runs, run_cols) + "\n" + table(compare, cmp_cols)
    )
    print(text)
    if args.write:
        sys.path.insert(0, str(ROOT / "scripts" / "readme"))
        from blocks import replace_block

        replace_block(args.write, "realheads-headline", headline(runs, compare))
        replace_block(args.write, "realheads", text)


def headline(runs: list[dict], compare: list[dict]) -> str:
    """The README's paragraph on the runs and the comparison with the kit's shapes."""
    ok = [r for r in runs if r["ok"]]
    out = (
        f"ICT FaceKit heads as shipped (eyes, teeth, lashes, UDIM tiles, centimetres): `eri3d map3d --target` "
        f"succeeds on {len(ok)} of {len(runs)} runs"
    )
    if ok:
        rms = [r["rms_mm"] for r in ok]
        out += (
            f", skin residual {min(rms):.2f}-{max(rms):.2f} mm RMS, {max(r['flipped'] for r in ok):.0%} faces flipped, "
            f"at most {max(r['peak_gb'] for r in ok):.1f} GB and {max(r['cpu_s'] for r in ok):.0f} s of CPU per run"
        )
    by = {}
    for r in compare:
        by.setdefault(r["preset"], []).append(r)
    if by:
        parts = [
            f"{p} cosine {np.median([r['cosine'] for r in v]):.2f}, magnitude {np.median([r['ratio'] for r in v]):.2f}"
            for p, v in by.items()
        ]
        out += "; eri3d's presets against the kit's own shapes (median over people): " + "; ".join(parts)
    return out + "."


if __name__ == "__main__":
    main()
