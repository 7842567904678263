"""Run every benchmark in scripts/ and print one table of ratios against baselines and goals.

Each ``scripts/bench_*.py`` (bench_2d, bench_render, bench_texture, bench_wrinklemaps,
bench_dataset, bench_usermesh, bench_autolandmarks, bench_animate, any later one) runs as a subprocess
with ``--json`` (and ``--repeats`` when given) and this checkout first on ``PYTHONPATH``;
its JSON results (:mod:`benchlib`) become rows of one table: the value (a ratio against
the baseline measured in the same run, or a plain measurement where there is none), the
baseline, the goal and whether it is met. A script that does not take ``--json`` yet is
run plainly and its last lines are shown instead.

Run: ``python scripts/bench/bench_all.py [--repeats N] [--only 2d,render] [--json FILE]``.
Exit status 1 when a script fails or a goal is missed (0 otherwise).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def scripts(only: list[str] | None) -> list[Path]:
    found = sorted(p for p in HERE.glob("bench_*.py") if p.name != "bench_all.py")
    if only:
        found = [p for p in found if p.stem.removeprefix("bench_") in only]
    return found


def run(script: Path, repeats: int | None) -> dict:
    """``{"script", "seconds", "results"}`` or, on failure / no JSON, ``{"script", "error", "tail"}``."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep),
    }
    extra = [] if repeats is None else ["--repeats", str(repeats)]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(script), "--json", *extra], capture_output=True, text=True, env=env)
    # argparse: no --json option in this script (its usage line alone may name --json, so not just "--json")
    if proc.returncode == 2 and "unrecognized arguments: --json" in proc.stderr:
        proc = subprocess.run([sys.executable, str(script), *extra], capture_output=True, text=True, env=env)
        return {"script": script.name, "error": "no --json option", "tail": proc.stdout.strip().splitlines()[-5:]}
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"script": script.name, "error": f"exit status {proc.returncode}", "tail": proc.stderr.splitlines()[-8:]}
    try:
        doc = json.loads(proc.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {"script": script.name, "error": "no JSON on stdout", "tail": proc.stdout.splitlines()[-5:]}
    return {"script": script.name, "seconds": seconds, "results": doc["results"]}


def table(runs: list[dict]) -> str:
    head = ("benchmark", "value", "baseline (same run)", "goal", "met")
    rows = []
    for r in runs:
        for e in r.get("results", []):
            v = f"{e['value']:.2f}" if e["value"] == 0 or abs(e["value"]) >= 0.01 else f"{e['value']:.1e}"
            value = f"{v}{e['unit']}" if e["unit"] == "x" else f"{v} {e['unit']}".rstrip()
            met = "-" if e["met"] is None else ("yes" if e["met"] else "NO")
            rows.append((f"{r['script'].removesuffix('.py')}: {e['name']}", value, e["baseline"] or "-",
                         e["goal"] or "-", met))  # fmt: skip
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    line = lambda cells: "  ".join(
        f"{c:<{w}}" if i != 1 else f"{c:>{w}}" for i, (c, w) in enumerate(zip(cells, widths))
    )  # noqa: E731
    out = [line(head), "  ".join("-" * w for w in widths), *map(line, rows)]
    for r in runs:
        if "error" in r:
            out.append(f"{r['script']}: {r['error']}")
            out += [f"    {t}" for t in r["tail"]]
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, help="passed to every script (default: each script's own)")
    ap.add_argument("--only", help="comma-separated names, e.g. 2d,render (default: every bench_*.py)")
    ap.add_argument("--json", type=Path, help="also write all results to this JSON file")
    args = ap.parse_args()
    runs = []
    for script in scripts(args.only.split(",") if args.only else None):
        print(f"running {script.name} ...", file=sys.stderr, flush=True)
        runs.append(run(script, args.repeats))
        if "seconds" in runs[-1]:
            print(f"  {script.name}: {runs[-1]['seconds']:.0f} s", file=sys.stderr, flush=True)
    print(table(runs))
    if args.json:
        args.json.write_text(json.dumps(runs, indent=2) + "\n")
    missed = any(e["met"] is False for r in runs for e in r.get("results", []))
    return 1 if missed or any("error" in r for r in runs) else 0


if __name__ == "__main__":
    sys.exit(main())
