"""``eri3d demo``: the paper's figures from the built-in faces (:mod:`eri3d.app.demo`), and
the report (:mod:`eri3d.app.report`).

Registered on the command line by :mod:`eri3d.app.cli`.
"""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import InputError
from ..io.outputs import OutputFolder
from . import commands
from .commands import RatioMode, guarded, say, show_table
from .progress import Progress


@guarded
def demo(
    out: Path = typer.Option(
        Path("eri3d-out"), "--out", "-o", help="Output folder (created; files in it are replaced)."
    ),
    quick: bool = typer.Option(False, "--quick", help="Small renders (256 px) for tests and a first look."),
    size: int | None = typer.Option(
        None, "--size", show_default=False, help="Image size in pixels (default 512, or 256 with --quick)."
    ),
    mode: RatioMode = typer.Option(
        RatioMode.luma, "--mode", help="Image-space ERI mode ('luma': the Y ratio on R, G and B; see map2d)."
    ),
    quiet: bool = typer.Option(
        False, "--quiet", "-q", help="No progress bar or table; only the last line (as eri3d --quiet demo)."
    ),
) -> None:
    """The paper's figures from the built-in faces, in image space and in texture space,
    every result scored against rendered ground truth.

    Renders A, A' (person A neutral / with each expression), B and the ground truth B'
    (person B) under fixed lights, maps each expression with Steps 1-5 (exact Lambert and
    pyrender's PBR shading) and in texture space (Section 6), measures the lighting
    limitation and its 3D fix, and writes figures, plots, score tables (CSV, JSON), a 3D
    viewer and a self-contained index.html into OUT.
    """
    from dataclasses import replace

    from rich.table import Table

    from .demo import DemoSettings, run_demo
    from .report import headline, write_report

    shown = not quiet and commands.verbosity >= commands.NORMAL
    settings = replace(DemoSettings.quick() if quick else DemoSettings(), mode=mode.value)
    if size is not None:
        if size < 64:
            raise InputError(f"--size: {size}; expected at least 64 pixels")
        settings = replace(settings, size=size)
    folder = OutputFolder(out, last="index.html")  # checked before minutes of rendering
    try:
        with Progress("demo", total=settings.steps(), enabled=shown, every=0) as progress:  # a line a step when piped
            result = run_demo(settings, on_step=progress.advance)
        page = write_report(result, folder)
    except BaseException:
        folder.abort()
        raise
    folder.commit()
    rows = headline(result)
    if rows and shown:
        table = Table(title="PSNR (dB) in each expression's wrinkle region, against the ground truth (Lambert, front)")
        keys = [k for k in rows[0] if not k.startswith("SSIM")]
        for k in keys:
            table.add_column(k, justify="left" if k == "case" else "right")
        for r in rows:
            best = max(r[k] for k in keys if k != "case")
            table.add_row(
                *[
                    r[k] if k == "case" else (f"[bold]{r[k]:.2f}[/bold]" if r[k] == best else f"{r[k]:.2f}")
                    for k in keys
                ]
            )
        show_table(table)
    say(f"eri3d demo: wrote the report {page.name} and its figures to {page.parent.resolve()}")
