"""The paper's claim, measured on a generated set (``eri3d dataset --score DIR``).

For every sample, B_g (the geometric warp alone), B' by the image-space ERI and, when the
set has it, B' by the texture-space ERI are compared with the true B' by PSNR and SSIM
(:func:`eri3d.validate.scoring.compare_to_truth`: display-encoded images in [0, 1], on
masks), on the face and on the expression's wrinkle regions. Per expression (the
sample's ``label``: a preset's name or ``random``) and over all samples, the means are
given with 95 % confidence intervals (Student's t over samples), together with the
paired gain of each ERI over B_g (mean of per-sample differences, with its interval).

Display encoding: exact-Lambert sets are clipped to [0, 1] and sRGB-encoded; PBR sets are
re-encoded with pyrender's gamma 2.2 (``c ** (1/2.2)``), which gives back its 8-bit
output for the renders.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.color import linear_to_srgb
from ..errors import InputError
from ..io.outputs import OutputFolder
from ..render.renderer import linear_to_pbr
from ..validate.scoring import compare_to_truth
from . import layout

__all__ = ["score", "ScoreReport", "METHODS", "REGIONS", "summary_markdown", "summary_columns", "format_cell"]

METHODS = {"geometric": "B_g", "image_eri": "B_prime_image_eri", "texture_eri": "B_prime_texture_eri"}
"""Scored answers (name -> array); ``texture_eri`` only where the set holds it."""

REGIONS = {"face": "face", "wrinkles": "region"}
"""Score regions (name -> mask array). Regions under ``MIN_REGION_PIXELS`` pixels are skipped."""

SCORES_FOLDER = "scores"
CONFIDENCE = 0.95


@dataclass
class ScoreReport:
    """``rows``: one dict per sample and region; ``summary``: one dict per expression and
    region (``label`` ``"all"``: every sample); ``methods``: the methods present."""

    rows: list[dict]
    summary: list[dict]
    methods: list[str]
    written: list[Path]


def display(linear: np.ndarray, shading: str) -> np.ndarray:
    """Linear light -> the display encoding the scores are taken in (see module docstring)."""
    if shading == "lambert":
        return linear_to_srgb(np.clip(linear, 0.0, 1.0))
    return linear_to_pbr(linear)


def score_sample(root: Path, record: dict) -> list[dict]:
    """The rows of one sample: per region, PSNR (dB) and SSIM of each method present."""
    shading = record["parameters"]["render"]["shading"]
    with np.load(Path(root) / layout.sample_folder(record["index"]) / "arrays.npz") as arrays:
        truth = display(arrays["B_prime_true"], shading)
        regions = {name: arrays[key] for name, key in REGIONS.items()}
        answers = {m: display(arrays[key], shading) for m, key in METHODS.items() if key in arrays.files}
    rows = {}
    for method, image in answers.items():
        if method == "geometric":
            continue
        for s in compare_to_truth(record["label"], shading, answers["geometric"], image, truth, regions):
            row = rows.setdefault(
                s.region,
                {
                    "index": record["index"],
                    "label": record["label"],
                    "shading": shading,
                    "region": s.region,
                    "pixels": s.pixels,
                    "psnr_geometric": s.psnr_geometric,
                    "ssim_geometric": s.ssim_geometric,
                },
            )
            row[f"psnr_{method}"], row[f"ssim_{method}"] = s.psnr_eri, s.ssim_eri
    return list(rows.values())


RANGES = {"psnr": (0.0, math.inf), "ssim": (-1.0, 1.0)}
"""Where each metric lives (PSNR of images in [0, 1] is never negative, SSIM is at most 1);
a gain, the difference of two values, lives in ``(low - high, high - low)``. Interval
bounds are clipped to these: a t interval over a few samples of SSIM near 1 would pass 1."""


def metric_range(metric: str, gain: bool = False) -> tuple[float, float]:
    """The interval a ``metric`` (``"psnr"`` or ``"ssim"``), or its paired gain, lives in."""
    lo, hi = RANGES[metric]
    return (lo - hi, hi - lo) if gain else (lo, hi)


def mean_ci(values, confidence: float = CONFIDENCE, bounds=(-math.inf, math.inf)) -> tuple[float, float, float, int]:
    """``(mean, low, high, n)`` of the finite values, a Student-t interval clipped to
    ``bounds`` (the metric's range, :func:`metric_range`; ``nan`` bounds for fewer than 2
    values)."""
    from scipy import stats

    v = np.asarray([x for x in values if math.isfinite(x)], float)
    if len(v) == 0:
        return math.nan, math.nan, math.nan, 0
    m = float(v.mean())
    if len(v) < 2:
        return m, math.nan, math.nan, 1
    half = float(stats.t.ppf(0.5 + confidence / 2, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v)))
    return m, max(m - half, bounds[0]), min(m + half, bounds[1]), len(v)


def summarize(rows: list[dict], methods: list[str]) -> list[dict]:
    """Means and intervals per (label, region), labels sorted, then ``all``."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row["label"], row["region"])].append(row)
        groups[("all", row["region"])].append(row)
    order = sorted(k for k in groups if k[0] != "all") + sorted(k for k in groups if k[0] == "all")
    out = []
    for label, region in order:
        g = groups[(label, region)]
        entry = {"label": label, "region": region, "n": len(g)}
        for metric in ("psnr", "ssim"):
            for method in methods:
                values = (r[f"{metric}_{method}"] for r in g)
                entry[f"{metric}_{method}"] = mean_ci(values, bounds=metric_range(metric))[:3]
            for method in methods:
                if method != "geometric":
                    gain = (r[f"{metric}_{method}"] - r[f"{metric}_geometric"] for r in g)
                    entry[f"{metric}_gain_{method}"] = mean_ci(gain, bounds=metric_range(metric, gain=True))[:3]
        out.append(entry)
    return out


def format_cell(triple, digits: int) -> str:
    """``"mean ± half-width"`` of a ``(mean, low, high)`` triple, or ``"mean [low, high]"``
    when the interval was clipped to the metric's range (``n/a`` when undefined)."""
    m, lo, hi = triple
    if not math.isfinite(m):
        return "n/a"
    if not math.isfinite(lo):
        return f"{m:.{digits}f}"
    if abs((m - lo) - (hi - m)) > 0.5 * 10.0**-digits:
        return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"
    return f"{m:.{digits}f} ± {(hi - lo) / 2:.{digits}f}"


def summary_columns(methods: list[str]) -> list[tuple[str, str, int]]:
    """``(header, summary key, digits)`` of the summary table."""
    names = {"geometric": "B_g", "image_eri": "image ERI", "texture_eri": "texture ERI"}
    cols = []
    for metric, digits in (("psnr", 2), ("ssim", 4)):
        cols += [(f"{metric.upper()} {names[m]}", f"{metric}_{m}", digits) for m in methods]
        cols += [(f"{metric.upper()} gain {names[m]}", f"{metric}_gain_{m}", digits) for m in methods[1:]]
    return cols


def summary_markdown(summary: list[dict], methods: list[str]) -> str:
    """The summary as a Markdown table (mean ± 95 % CI half-width)."""
    cols = summary_columns(methods)
    head = ["expression", "region", "n"] + [c[0] for c in cols]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in summary:
        cells = [e["label"], e["region"], str(e["n"])] + [format_cell(e[key], d) for _, key, d in cols]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


_NAMES = {"geometric": "B_g (geometry only)", "image_eri": "B' image-space ERI", "texture_eri": "B' texture-space ERI"}


def _plot(summary: list[dict], methods: list[str]) -> bytes:
    """PNG of :func:`plot_figure`."""
    from ..io.figures import plot_png

    return plot_png(plot_figure(summary, methods))


def plot_figure(summary: list[dict], methods: list[str]):
    """A drawn matplotlib figure, four rows: PSNR and SSIM of every method against the true
    B', then the paired gains of each ERI over B_g; columns: the face and the wrinkle
    regions. Points are means, bars 95 % intervals (clipped to the metric's range); one
    legend below the plots; text sized for display (:func:`eri3d.io.figures.plot_rc`)."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..io.figures import plot_rc

    rows = [("psnr", False, "PSNR (dB)"), ("ssim", False, "SSIM"), ("psnr", True, "PSNR gain (dB)")]
    rows.append(("ssim", True, "SSIM gain"))
    eris = [m for m in methods if m != "geometric"]
    width_px, dpi = 1000, 100
    with matplotlib.rc_context(plot_rc(width_px, dpi)):
        fig = Figure(figsize=(width_px / dpi, 16.5), dpi=dpi, layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(len(rows), 2)
        for col, region in enumerate(REGIONS):
            entries = [e for e in summary if e["region"] == region]
            x = np.arange(len(entries))
            where = "face" if region == "face" else "wrinkle regions"
            for row, (metric, gain, ylabel) in enumerate(rows):
                ax = axes[row, col]
                shown = eris if gain else methods
                for k, method in enumerate(shown):
                    key = f"{metric}_gain_{method}" if gain else f"{metric}_{method}"
                    m = np.array([e[key][0] for e in entries])
                    lo, hi = np.array([e[key][1] for e in entries]), np.array([e[key][2] for e in entries])
                    err = np.nan_to_num(np.vstack([m - lo, hi - m]))
                    offset = (k - (len(shown) - 1) / 2) * 0.18
                    color = f"C{methods.index(method)}"
                    ax.errorbar(x + offset, m, yerr=err, fmt="o", capsize=3, color=color, label=_NAMES[method])
                if gain:
                    ax.axhline(0.0, color="0.5", lw=0.8)
                    ax.set_title(f"gain over B_g, {where}")
                else:
                    ax.set_title(f"against the true B', {where}")
                ax.set_xticks(x, [f"{e['label']} ({e['n']})" for e in entries], rotation=30, ha="right")
                ax.set_ylabel(ylabel)
                ax.grid(axis="y", alpha=0.3)
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), frameon=False)
        fig.suptitle("eri3d dataset score: mean and 95 % interval over samples (n per expression)")
        fig.canvas.draw()  # makes every tick label at the sizes above
    return fig


def _json_safe(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    return value


def score(root, *, out=None) -> ScoreReport:
    """Score every sample of the set in ``root``; writes ``per_sample.csv``, ``summary.csv``,
    ``summary.json``, ``summary.md`` and ``scores.png`` into ``out`` (default
    ``root/scores``), atomically.

    Raises
    ------
    InputError
        ``root`` holds no dataset, or no scorable sample.
    """
    root = Path(root)
    head = layout.read_header(root) if root.is_dir() else None
    if head is None:
        raise InputError(f"{root}: no {layout.HEADER}; expected a folder made by `eri3d dataset --out`")
    records = layout.read_manifest(root).records
    if not records:
        raise InputError(f"{root}: the manifest lists no sample; make the set first")
    rows = [row for i in sorted(records) for row in score_sample(root, records[i])]
    if not rows:
        raise InputError(f"{root}: no sample has a region large enough to score")
    methods = [m for m in METHODS if f"psnr_{m}" in rows[0]]
    summary = summarize(rows, methods)
    folder = OutputFolder(Path(out) if out is not None else root / SCORES_FOLDER)
    try:
        folder.write_text("per_sample.csv", _csv(rows))
        flat = [
            {k: (v if not isinstance(v, tuple) else v[0]) for k, v in e.items()}
            | {f"{k}_ci_low": v[1] for k, v in e.items() if isinstance(v, tuple)}
            | {f"{k}_ci_high": v[2] for k, v in e.items() if isinstance(v, tuple)}
            for e in summary
        ]
        folder.write_text("summary.csv", _csv(flat))
        doc = {"confidence": CONFIDENCE, "methods": methods, "summary": _json_safe(summary)}
        folder.write_text("summary.json", json.dumps(doc, indent=2, allow_nan=False) + "\n")
        folder.write_text("summary.md", summary_markdown(summary, methods))
        folder.write_bytes("scores.png", _plot(summary, methods))
    except BaseException:
        folder.abort()
        raise
    return ScoreReport(rows, summary, methods, folder.commit())
