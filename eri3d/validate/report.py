"""The validation's outputs: a rich terminal table, a JSON document and PNG plots of the
:class:`~eri3d.validate.checks.CheckResult` list.

* :func:`results_table` -- one row per criterion: check, equation, what is measured, the
  measured figure, the tolerance or expectation, its reason, pass/fail.
* :func:`results_json` -- everything measured (criteria, figures, plot data), JSON text.
* :func:`plot_png` -- one PNG (bytes) per :class:`~eri3d.validate.checks.Plot`, drawn with
  matplotlib's Agg backend (:func:`plot_figure`: the figure itself).
"""

from __future__ import annotations

import json
import math

import numpy as np

from .checks import CheckResult, Info, Plot

__all__ = ["results_table", "results_json", "plot_png", "plot_figure", "summary"]


def _fmt(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "nan"
    if x == 0:
        return "0"
    ax = abs(x)
    return f"{x:.3g}" if 1e-3 <= ax < 1e4 else f"{x:.2e}"


def results_table(results: list[CheckResult]):
    """A :class:`rich.table.Table` of every criterion of every check."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="eri3d validate: the paper's equations against renders", show_lines=True)
    for col, kw in (
        ("check", {"style": "bold"}),
        ("equation", {"max_width": 28}),
        ("measured", {"max_width": 40}),
        ("value", {"justify": "right"}),
        ("expect", {"justify": "right"}),
        ("reason", {"max_width": 42}),
        ("", {"justify": "center"}),
    ):
        table.add_column(col, **kw)
    marks = {True: "[green]pass[/green]", False: "[red]FAIL[/red]", None: "info"}
    for r in results:
        if r.skipped is not None:
            table.add_row(
                escape(r.title), escape(r.equation), "skipped", "-", "-", escape(r.skipped), "[yellow]skip[/yellow]"
            )
            continue
        for i, c in enumerate(r.criteria):
            expect = "-" if isinstance(c, Info) else f"{c.op} {_fmt(c.limit)}"
            table.add_row(
                escape(r.title) if i == 0 else "",
                escape(r.equation) if i == 0 else "",
                escape(c.what),
                _fmt(c.measured),
                escape(expect),
                escape(c.reason),
                marks[c.passed],
            )
    return table


def summary(results: list[CheckResult]) -> str:
    """``"7 passed, 1 failed, 1 skipped"``."""
    n = {s: sum(r.status == s for r in results) for s in ("pass", "fail", "skipped")}
    return f"{n['pass']} passed, {n['fail']} failed, {n['skipped']} skipped"


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def results_json(results: list[CheckResult], *, settings=None, plots: dict | None = None) -> str:
    """JSON text of every check: status, criteria (with ``passed``), figures, plot data and
    the written plot file names (``plots``: check key -> list of names)."""
    from dataclasses import asdict

    doc = {
        "summary": summary(results),
        "settings": asdict(settings) if settings is not None else None,
        "checks": [
            {
                "key": r.key,
                "title": r.title,
                "equation": r.equation,
                "status": r.status,
                "skipped": r.skipped,
                "seconds": r.seconds,
                "criteria": [c.as_dict() for c in r.criteria],
                "figures": r.figures,
                "plot_data": [p.as_dict() for p in r.plots],
                "plot_files": (plots or {}).get(r.key, []),
            }
            for r in results
        ],
    }
    return json.dumps(_jsonable(doc), indent=2) + "\n"


def plot_png(spec: Plot) -> bytes:
    """One plot as PNG bytes (matplotlib, Agg backend)."""
    from ..io.figures import plot_png as png

    return png(plot_figure(spec))


def plot_figure(spec: Plot):
    """One plot as a drawn matplotlib figure: text sized for display
    (:func:`eri3d.io.figures.plot_rc`), the legend below the axes, where it covers no data."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..io.figures import plot_rc

    bars = spec.kind == "bars"
    width_px, dpi = (1000 if bars else 860), 100
    n = len(spec.bars if bars else spec.lines)
    with matplotlib.rc_context(plot_rc(width_px, dpi)):
        fig = Figure(figsize=(width_px / dpi, 4.6 + 0.3 * ((n + 1) // 2)), dpi=dpi, layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        if bars:
            groups, bars_ = spec.groups, spec.bars
            width = 0.8 / max(len(bars_), 1)
            x = np.arange(len(groups))
            for i, (label, values) in enumerate(bars_.items()):
                vals = [v if v is not None and np.isfinite(v) and v > 0 else np.nan for v in values]
                ax.bar(x + (i - (len(bars_) - 1) / 2) * width, vals, width, label=label)
            ax.set_xticks(x, groups)
        else:
            x = spec.x
            for label, ys in spec.lines.items():
                style = "--" if ("p90" in label or "p99" in label) else "-"
                if "geometry only" in label or "baseline" in label:
                    style = ":"
                kw = {"color": "0.5", "marker": None, "lw": 1.0} if "sqrt" in label else {"marker": "o", "ms": 4}
                ax.plot(x, ys, ":" if "sqrt" in label else style, label=label, **kw)
            if spec.annotate:
                first = next(iter(spec.lines.values()))
                for xi, yi, text in zip(x, first, spec.annotate):
                    ax.annotate(text, (xi, yi), textcoords="offset points", xytext=(3, 5), color="0.35")
            if spec.logx:
                ax.set_xscale("log", base=2)
        if spec.logy:
            ax.set_yscale("log")
        ax.set_title(spec.title or spec.name)
        ax.set_xlabel(spec.xlabel)
        ax.set_ylabel(spec.ylabel)
        ax.grid(True, alpha=0.3, which="both")
        fig.legend(loc="outside lower center", ncol=2, frameon=False)
        fig.canvas.draw()  # makes every tick label at the sizes above
    return fig
