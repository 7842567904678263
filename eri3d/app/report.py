"""Figures and the HTML report of the demo (:mod:`eri3d.app.demo`).

Each case and shading model gives one PNG row like the paper's figures:
``B | geometric warp only (B_g) | with ERI (B') | ground truth | ERI | weight``. The ERI
panel uses :func:`eri3d.core.ratio.ratio_to_display` (ratio 1 = mid grey, log scale, 2 and
above white, 1/2 and below black); the weight panel shows Section 4's ``1 - c`` (white =
expressional, little smoothing). The HTML page embeds every figure (so it is
self-contained), links each PNG file by name, and holds the score table.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from ..core.ratio import ratio_to_display
from ..io.images import encode_png, to_uint8_srgb
from ..io.outputs import OutputFolder
from .demo import CaseOutput, DemoSettings, scores_table

PANELS = ("B", "B_g (warp only)", "B' (with ERI)", "ground truth", "ERI", "weight 1-c")
HEADER = 28


def figure_row(out: CaseOutput) -> np.ndarray:
    """(HEADER + H, 6 W, 3) uint8 figure of one case, display-encoded."""
    ratio = ratio_to_display(out.ratio)
    if ratio.ndim == 2:
        ratio = np.repeat(ratio[..., None], 3, axis=2)
    weight = np.repeat(np.clip(out.weight, 0, 1)[..., None], 3, axis=2)
    panels = [out.b, out.b_geometric, out.b_eri, out.truth, ratio, weight]
    tiles = [to_uint8_srgb(p, linear=False) for p in panels]
    h, w = tiles[0].shape[:2]
    row = np.zeros((HEADER + h, w * len(tiles), 3), np.uint8)
    scale = max(0.35, min(0.6, w / 500))
    for i, (tile, label) in enumerate(zip(tiles, PANELS)):
        row[HEADER:, i * w : (i + 1) * w] = tile
        cv2.putText(
            row, label, (i * w + 6, HEADER - 9), cv2.FONT_HERSHEY_SIMPLEX, scale, (235, 235, 235), 1, cv2.LINE_AA
        )
    return row


def figure_name(out: CaseOutput) -> str:
    return f"{out.case.name}_{out.shading}.png"


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def markdown_table(rows: list[dict], region: str = "expression") -> str:
    """The scores of one region as a Markdown table (for the README and the terminal)."""
    lines = [
        "| case | shading | PSNR B_g | PSNR ERI | SSIM B_g | SSIM ERI |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        if r["region"] == region:
            lines.append(
                f"| {r['case']} | {r['shading']} | {r['psnr_geometric']:.2f} | {r['psnr_eri']:.2f} "
                f"| {r['ssim_geometric']:.4f} | {r['ssim_eri']:.4f} |"
            )
    return "\n".join(lines)


def _html(outputs: Sequence[CaseOutput], rows: list[dict], pngs: dict[str, bytes], settings: DemoSettings) -> str:
    head = "".join(f"<th>{html.escape(k)}</th>" for k in rows[0])
    body = "".join(
        "<tr>"
        + "".join(
            f"<td>{v:.4f}</td>" if isinstance(v, float) else f"<td>{html.escape(str(v))}</td>" for v in r.values()
        )
        + "</tr>"
        for r in rows
    )
    figs = []
    for o in outputs:
        name = figure_name(o)
        data = base64.b64encode(pngs[name]).decode("ascii")
        figs.append(
            f'<figure><a href="{name}"><img src="data:image/png;base64,{data}" alt="{name}"></a>'
            f"<figcaption>{html.escape(o.case.name)} &mdash; {o.shading} shading "
            f'(<a href="{name}">{name}</a>)</figcaption></figure>'
        )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>eri3d demo: expression ratio images</title>
<style>body{{font-family:sans-serif;margin:2em;background:#fafafa}} img{{max-width:100%}}
table{{border-collapse:collapse}} td,th{{border:1px solid #ccc;padding:2px 8px;text-align:right}}
figure{{margin:1.5em 0}}</style></head><body>
<h1>Expression mapping with expression ratio images</h1>
<p>Person A ({html.escape(settings.identity_a)}) neutral and with each expression; person B
({html.escape(settings.identity_b)}) neutral (smiling for <i>frown_on_smile</i>). Each row:
B | B<sub>g</sub> (geometric warp only) | B' with the ERI | ground truth render | ERI (log scale,
grey = 1) | NCC weight 1&minus;c. {settings.size}&times;{settings.size} px, subdivision level
{settings.subdivisions}. Scores against the ground truth on display-encoded images: the whole face,
and the expression's wrinkle region.</p>
<h2>Scores</h2><table><tr>{head}</tr>{body}</table>
<h2>Figures</h2>{"".join(figs)}
</body></html>
"""


def write_report(outputs: Sequence[CaseOutput], folder: OutputFolder, settings: DemoSettings) -> Path:
    """Stage every figure PNG, ``scores.csv``, ``scores.json`` and ``index.html`` in
    ``folder`` (committed by the caller); returns the HTML path."""
    rows = scores_table(outputs)
    pngs = {}
    for o in outputs:
        name = figure_name(o)
        pngs[name] = encode_png(figure_row(o))
        folder.write_bytes(name, pngs[name])
    folder.write_text("scores.csv", _csv(rows))
    folder.write_text("scores.json", json.dumps(rows, indent=2) + "\n")
    return folder.write_text("index.html", _html(outputs, rows, pngs, settings))
