"""Regenerate the README's pictures and numbers from a fresh run of the demo.

    python scripts/readme/update_readme.py

Runs ``eri3d demo`` (default settings) into a temporary folder, writes the smile figures
(image space and texture space, at most twice the README column wide), the gain plot and
screenshots of the report's 3D viewer and of the wrinkle-map page (headless Chromium) to
``assets/readme/``, and rewrites the tables and their headline in ``scripts/readme/demo.md``
(``scripts/readme/blocks.py`` copies the headline into the README). Nothing in them is typed
by hand.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import cv2
import imageio.v3 as iio
import numpy as np
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.app import browser  # noqa: E402
from eri3d.app.cli import app  # noqa: E402
from eri3d.app.demo import DemoSettings  # noqa: E402
from eri3d.app.report import markdown_headline, markdown_table  # noqa: E402
from eri3d.io.figures import DISPLAY_WIDTH  # noqa: E402
from eri3d.io.images import write_png  # noqa: E402

sys.path.insert(0, str(ROOT / "scripts" / "readme"))
from blocks import replace_block  # noqa: E402

FIGURES = ("smile_lambert.png", "smile_texture.png")


def _for_readme(path: Path) -> np.ndarray:
    """A figure at most twice the README column wide (sharp on high-density screens): its
    text, sized for that column (eri3d.io.figures), keeps its size there."""
    fig = iio.imread(path)
    w = 2 * DISPLAY_WIDTH
    if fig.shape[1] <= w:
        return fig
    return cv2.resize(fig, (w, round(fig.shape[0] * w / fig.shape[1])), interpolation=cv2.INTER_AREA)


def _wrinkle_page_shot(driver, page: Path) -> np.ndarray:
    """The wrinkle-map page at 900 x 600 (shown about 830 px wide, its text stays near its
    size), its sliders set to the frown-on-smile case."""
    import io

    from PIL import Image

    from eri3d.faces.model import load_face_model

    driver.set_window_size(900, 600)
    driver.get(page.as_uri())
    browser.wait_for(driver, "return window.wmReady === true")
    for name, w in load_face_model().expression_weights(("smile", "frown")).items():
        driver.execute_script("window.wmSet(arguments[0], arguments[1])", name, float(w))
    browser.wait_for(driver, "return window.wmReady === true")
    return np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"))


def demo_headline(rows: list[dict], s) -> str:
    """The README's one paragraph on the demo's headline table (ranges over its cases)."""

    def span(key: str, fmt: str = ".2f") -> str:
        values = [r[key] for r in rows]
        return f"{min(values):{fmt}}-{max(values):{fmt}}"

    both = all(
        r["texture: ERI"] > r["texture: geometry only"] and r["image: ERI"] > r["image: warp only"] for r in rows
    )
    return (
        f"`eri3d demo`, {s.identity_a}'s expressions on {s.identity_b}, exact Lambert, front view, PSNR in each "
        f"expression's wrinkle region ({len(rows)} cases): texture space with the ERI **{span('texture: ERI')} dB** "
        f"against {span('texture: geometry only')} dB for geometry alone (SSIM {span('SSIM texture: ERI')} against "
        f"{span('SSIM texture: geometry only')}); image space (the paper's Steps 1-5) with the ERI "
        f"{span('image: ERI')} dB against {span('image: warp only')} dB for the warp alone."
        + (" The ERI wins in every case, in both spaces." if both else "")
    )


def _relighting_table(rows: list[dict]) -> str:
    lines = [
        "| case | lights changed | method | PSNR geometry only (dB) | PSNR with ERI (dB) |",
        "|---|---|---|---:|---:|",
    ]
    for r in rows:
        if r["region"] == "expression":
            lines.append(
                f"| {r['case']} | {r['view']} | {r['method']} | {r['psnr_geometric']:.2f} | {r['psnr_eri']:.2f} |"
            )
    return "\n".join(lines)


OPTIONAL_CHECKS = {"mitsuba": "reference"}
"""Checks that run only with an extra installed (check key -> extra): skipped without it."""


def _validation_summary(doc: dict) -> str:
    """The summary line, and what a user without the optional extras sees instead."""
    line = f"`eri3d validate --quick` as the demo runs it: {doc['summary']}"
    ran = [c for c in doc["checks"] if c["key"] in OPTIONAL_CHECKS and c["status"] != "skipped"]
    if ran:
        n = {s: sum(c["status"] == s for c in doc["checks"] if c not in ran) for s in ("pass", "fail", "skipped")}
        extras = ", ".join(sorted({f"`{OPTIONAL_CHECKS[c['key']]}`" for c in ran}))
        names = ", ".join(f"`{c['key']}`" for c in ran)
        line += (
            f" (without the {extras} extra, {names} is skipped: {n['pass']} passed, {n['fail']} failed, "
            f"{n['skipped'] + len(ran)} skipped)"
        )
    return line + "."


def _validation_table(doc: dict) -> str:
    lines = [
        _validation_summary(doc),
        "",
        "| check | equation | measured | value | expected | |",
        "|---|---|---|---:|---:|---|",
    ]
    for c in doc["checks"]:
        for i, k in enumerate(c["criteria"]):
            expect = "(reported)" if k["op"] == "info" else f"{k['op']} {k['limit']:.3g}"
            status = {True: "pass", False: "FAIL", None: "info"}[k["passed"]]
            cells = [c["title"] if i == 0 else "", c["equation"] if i == 0 else "", k["what"]]
            cells = [x.replace("|", "\\|") for x in cells]  # a pipe inside a cell would split it
            lines.append(f"| {cells[0]} | {cells[1]} | {cells[2]} | {k['measured']:.3g} | {expect} | {status} |")
    return "\n".join(lines)


def main() -> None:
    out = ROOT / "assets" / "readme"
    with tempfile.TemporaryDirectory() as tmp:
        result = CliRunner().invoke(app, ["demo", "--out", tmp, "--quiet"])
        if result.exit_code != 0:
            raise SystemExit(result.output)
        doc = json.loads((Path(tmp) / "scores.json").read_text())
        for name in FIGURES:
            write_png(out / name, _for_readme(Path(tmp) / name))
        write_png(out / "gain.png", iio.imread(Path(tmp) / "gain.png"))
        reason = browser.available()
        if reason is None:
            with browser.chromium() as driver:
                driver.get((Path(tmp) / "index.html").as_uri())
                browser.wait_for(driver, "return window.viewerReady === true")
                shot = browser.show_variant(driver, "#viewer-b-prime", "with ERI")
                write_png(out / "viewer.png", shot.astype(np.uint8))
                write_png(out / "wrinklemaps_viewer.png", _wrinkle_page_shot(driver, Path(tmp) / "wrinklemaps.html"))
        else:
            print(f"viewer screenshot not updated: {reason}")
    s = DemoSettings()
    tables = "\n".join(
        [
            "PSNR (dB) and SSIM against the ground truth **in each expression's wrinkle region** (exact Lambert, "
            "front view; best in bold). *image*: Steps 1-5, warp only = B_g. *texture*: use (b), the detail ERI "
            "multiplied into B's albedo on B's smooth expression; geometry only = without it.",
            "",
            markdown_headline(doc["headline"]),
            "",
            "![PSNR gain per expression](../../assets/readme/gain.png)",
            "",
            "The paper's lighting limitation (Section 7): A, A' lit by L1, B and its truth by L2. An ERI from L1 "
            "is wrong under L2; in texture space it can be baked again under L2 (wrinkle region):",
            "",
            _relighting_table(doc["relighting"]),
            "",
            "What is validated (each tolerance with its reason in `eri3d validate`'s output; the full sweeps, "
            "with Mitsuba at up to 256 samples per pixel, run without `--quick`):",
            "",
            _validation_table(doc["validation"]),
            "",
            "Image space, both shading models, wrinkle region:",
            "",
            markdown_table(doc["image_space"], "expression"),
        ]
    )
    out = ROOT / "scripts" / "readme" / "demo.md"
    replace_block(out, "demo-headline", demo_headline(doc["headline"], s))
    replace_block(out, "demo", tables)
    print(f"updated {out} and assets/readme/; python scripts/readme/blocks.py copies the headline into the README")


if __name__ == "__main__":
    main()
