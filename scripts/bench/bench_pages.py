"""How fast the demo's pages load in headless Chromium, and how heavy they are.

    python scripts/bench/bench_pages.py [DIR] [--repeats 5] [--json]

DIR is an ``eri3d demo`` output folder (default: a fresh ``eri3d demo --quick`` in a
temporary folder). Each page is opened from file:// in turn, ``--repeats`` times, in one
browser; a page's time is from navigation start to its first 3D frame on screen (the
report's viewer ``data-ready-ms``, the wrinkle page's ``window.wmReadyMs``, both set two
animation frames after the first draw). The baseline, measured in the same run, is the
floor of any such page here: the same embedded three.js drawing one cube. Prints each
page's size, its median time and the ratio to the baseline; the folder's total weight.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts" / "bench"))

import benchlib  # noqa: E402

from eri3d.app import browser  # noqa: E402
from eri3d.app.viewer import viewer_head_html  # noqa: E402

PAGES = {  # the time the page recorded, or (pages made before it recorded one) the time its ready flag is seen
    "index.html": "return document.querySelector('.eri3d-viewer')?.dataset.readyMs"
    " || (window.viewerReady === true && performance.now())",
    "wrinklemaps.html": "return window.wmReadyMs || (window.wmReady === true && performance.now())",
}

BASELINE = """<!doctype html><html><head><meta charset="utf-8">{head}</head><body>
<canvas id="c" style="width:800px;height:600px"></canvas>
<script type="module">
import * as THREE from 'three';
const r = new THREE.WebGLRenderer({{ canvas: document.getElementById('c'), antialias: true }});
r.setSize(800, 600, false);
const scene = new THREE.Scene();
scene.add(new THREE.Mesh(new THREE.BoxGeometry(1, 1, 1), new THREE.MeshLambertMaterial({{ color: 0xc08060 }})));
scene.add(new THREE.DirectionalLight(0xffffff, 2));
const cam = new THREE.PerspectiveCamera(30, 4 / 3, 0.1, 10);
cam.position.set(1.5, 1.5, 3); cam.lookAt(0, 0, 0);
requestAnimationFrame(() => {{
  r.render(scene, cam);
  requestAnimationFrame(() => requestAnimationFrame(() => {{ window.readyMs = performance.now(); }}));
}});
</script></body></html>
"""


def load_ms(driver, path: Path, ready_js: str) -> float:
    driver.get("about:blank")
    driver.get(path.as_uri())
    t0 = time.monotonic()
    while time.monotonic() - t0 < 120:
        value = driver.execute_script(ready_js)
        if value:
            return float(value)
        time.sleep(0.05)
    raise TimeoutError(f"{path.name}: not ready after 120 s; console: {driver.get_log('browser')}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", type=Path)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true", help="for bench_all: one JSON document on stdout")
    args = ap.parse_args()
    if args.json:
        benchlib.json_mode("bench_pages")
    reason = browser.available()
    if reason:
        raise SystemExit(f"bench_pages: {reason}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.folder
        if folder is None:
            from typer.testing import CliRunner

            from eri3d.app.cli import app

            folder = Path(tmp) / "demo"
            res = CliRunner().invoke(app, ["demo", "--quick", "--quiet", "--out", str(folder)])
            if res.exit_code != 0:
                raise SystemExit(res.output)
        base = Path(tmp) / "baseline.html"
        base.write_text(BASELINE.format(head=viewer_head_html()))
        pages = {"baseline (three.js, one cube)": (base, "return window.readyMs")}
        pages |= {name: (folder / name, js) for name, js in PAGES.items() if (folder / name).is_file()}
        times = {k: [] for k in pages}
        with browser.chromium() as driver:
            for _ in range(args.repeats):  # the pages take turns: a change of load hits all alike
                for k, (path, js) in pages.items():
                    times[k].append(load_ms(driver, path, js))
        sizes = {k: path.stat().st_size / 1e6 for k, (path, _) in pages.items()}
        total = sum(p.stat().st_size for p in folder.iterdir() if p.is_file()) / 1e6
    med = {k: statistics.median(v) for k, v in times.items()}
    floor = med["baseline (three.js, one cube)"]
    print(f"{'page':32} {'MB':>6} {'ready (ms)':>11} {'x baseline':>11}   (median of {args.repeats})")
    for k in pages:
        mb = sizes[k]
        print(f"{k:32} {mb:6.2f} {med[k]:11.0f} {med[k] / floor:11.2f}")
        if k in PAGES:
            benchlib.record(f"{k}: ready", med[k] / floor, baseline="three.js drawing one cube")
            benchlib.record(f"{k}: ready", med[k] / 1000, unit="s", goal="< 2")
            benchlib.record(f"{k}: size", mb, unit="MB")
    print(f"output folder: {total:.1f} MB")
    benchlib.record("output folder", total, unit="MB")
    try:
        import os

        print(f"load average: {', '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    except OSError:
        pass


if __name__ == "__main__":
    main()
