"""The ``eri3d`` command line: a thin layer over the API.

Each command is a function registered on :data:`app` with ``@app.command(...)`` and
wrapped by :func:`guarded`, which turns an :class:`~eri3d.errors.InputError` (or an OS
error on a file) into a one-line message on stderr and exit status 2, never a traceback.
To add a command, write another such function.
"""

from __future__ import annotations

import functools
from enum import Enum
from pathlib import Path

import typer

from .errors import InputError
from .filtering import FilterSettings
from .image_mapping import map_expression, write_result
from .imagefile import read_image
from .points import check_matching, check_points, load_points

app = typer.Typer(
    name="eri3d",
    help="Expression ratio images (Liu, Shan, Zhang, SIGGRAPH 2001) in 2D and 3D.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _main() -> None:
    """eri3d: map facial expressions, with their creases, through expression ratio images."""


def guarded(command):
    """Run ``command``; bad input ends it with ``eri3d: error: <message>`` and exit status 2."""

    @functools.wraps(command)
    def run(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except InputError as exc:
            typer.echo(f"eri3d: error: {exc}", err=True)
        except OSError as exc:
            typer.echo(f"eri3d: error: {exc.filename or ''}: {exc.strerror or exc}", err=True)
        raise typer.Exit(2)

    return run


class RatioMode(str, Enum):
    luma = "luma"
    rgb = "rgb"
    single = "single"


def _load_points(path: Path, image_shape, image_path: Path):
    points = load_points(path)
    check_points(points, image_shape, name=f"{path} (points of {image_path.name})")
    return points


@app.command("map2d")
@guarded
def map2d(
    a: Path = typer.Argument(..., help="A: neutral face of person A (PNG, sRGB)."),
    a_prime: Path = typer.Argument(..., help="A': the same person with the expression."),
    b: Path = typer.Argument(..., help="B: neutral face of person B."),
    points_a: Path = typer.Option(..., "--points-a", help="Feature points of A (.json or .pts)."),
    points_a_prime: Path = typer.Option(..., "--points-a-prime", help="Feature points of A'."),
    points_b: Path = typer.Option(..., "--points-b", help="Feature points of B."),
    out: Path = typer.Option(..., "--out", help="Output folder (created if missing)."),
    mode: RatioMode = typer.Option(RatioMode.luma, "--mode", help="Ratio of luma (paper), per channel, or one."),
    match_histograms: bool = typer.Option(False, "--match-histograms", help="Match A, A' to B on the face first."),
    no_filter: bool = typer.Option(False, "--no-filter", help="Skip Section 4's adaptive filter."),
) -> None:
    """Map A's expression onto B (paper Steps 1-5). Writes B_g.png, B_prime.png, ERI.png,
    weight.png and B_g_points.json into OUT; never overwrites an input."""
    images = {p: read_image(p) for p in (a, a_prime, b)}
    pa = _load_points(points_a, images[a].shape, a)
    pap = _load_points(points_a_prime, images[a_prime].shape, a_prime)
    pb = _load_points(points_b, images[b].shape, b)
    check_matching((str(points_a), pa), (str(points_a_prime), pap), (str(points_b), pb))
    result = map_expression(
        images[a],
        images[a_prime],
        images[b],
        pa,
        pap,
        pb,
        mode=mode.value,
        histogram_matching="face" if match_histograms else None,
        filtering=None if no_filter else FilterSettings(),
    )
    written = write_result(result, out, protect=(a, a_prime, b, points_a, points_a_prime, points_b))
    typer.echo("wrote " + ", ".join(str(p) for p in written))


@app.command("demo")
@guarded
def demo(
    out: Path = typer.Option(Path("eri3d-out"), "--out", "-o", help="Output folder (created; files in it are replaced)."),
    quick: bool = typer.Option(False, "--quick", help="Small renders (256 px) for tests and a first look."),
    size: int = typer.Option(0, "--size", help="Image size in pixels (default 512, or 256 with --quick)."),
    mode: RatioMode = typer.Option(RatioMode.single, "--mode", help="ERI mode (the demo's lights are white, so 'single' is exact; 'luma' is the paper's YUV mode)."),
) -> None:
    """The paper's Section 5 figures from the built-in faces, scored against ground truth.

    Renders A, A' (person A neutral / with each expression), B and the ground truth B'
    (person B) under fixed lights with exact Lambert and pyrender's PBR shading, maps each
    expression with Steps 1-5, and writes one figure per expression and shading, a score
    table (CSV, JSON) and an HTML page into OUT.
    """
    from dataclasses import replace

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from .demo import DemoSettings, run_demo, scores_table
    from .report import write_report

    settings = replace(DemoSettings.quick() if quick else DemoSettings(), mode=mode.value)
    if size:
        if size < 64:
            raise InputError(f"--size: {size}; expected at least 64 pixels")
        settings = replace(settings, size=size)
    console = Console(stderr=True)
    steps = len(settings.cases) * len(settings.shadings)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        task = progress.add_task("rendering and mapping", total=steps)
        outputs = run_demo(settings, on_step=lambda label: progress.update(task, advance=1, description=label))
    page = write_report(outputs, out, settings)
    table = Table(title="ERI vs geometric warp (B_g), against the ground truth")
    for col in ("case", "shading", "region", "PSNR B_g", "PSNR ERI", "SSIM B_g", "SSIM ERI"):
        table.add_column(col, justify="left" if col in ("case", "shading", "region") else "right")
    for r in scores_table(outputs):
        table.add_row(r["case"], r["shading"], r["region"], f"{r['psnr_geometric']:.2f}", f"{r['psnr_eri']:.2f}",
                      f"{r['ssim_geometric']:.4f}", f"{r['ssim_eri']:.4f}")
    Console().print(table)
    typer.echo(f"eri3d demo: wrote {len(outputs)} figures, scores.csv, scores.json and {page.name} to {page.parent.resolve()}")


if __name__ == "__main__":
    app()
