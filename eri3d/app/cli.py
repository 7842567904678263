"""The ``eri3d`` command line: a thin layer over the API.

Each command is a function registered on :data:`app` with ``@app.command(...)`` and
wrapped by :func:`guarded`, which turns an :class:`~eri3d.errors.InputError` (or an OS
error on a file) into a one-line message on stderr and exit status 2, and Ctrl-C into
exit status 130, never a traceback. Output folders are checked before any work starts
(:class:`~eri3d.io.outputs.OutputFolder`). To add a command, write another such function.

Exit codes: 0 success, 2 bad input (or a usage error), 130 interrupted, 1 when the
machine cannot do it (no OpenGL for a command that renders).

Verbosity is global: ``eri3d --quiet CMD`` prints only warnings and errors (on stderr),
``eri3d --verbose CMD`` adds what each step does (on stderr); commands print through
:func:`say` (normal output), :func:`detail` (verbose only) and :func:`warn`.
"""

from __future__ import annotations

import functools
from enum import Enum
from pathlib import Path

import typer

from .. import __version__
from ..core.filtering import FilterSettings
from ..core.points import check_matching, check_points
from ..errors import InputError, RenderingUnavailableError
from ..image.mapping import MAPPING_BYTES_PER_PIXEL, hull_mask, map_expression, mapping_memory
from ..io.images import available_memory, check_pixel_count, image_shape, read_image
from ..io.outputs import OutputFolder
from ..io.pointfiles import load_points
from .results import stage_mapping

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_UNAVAILABLE = 1

QUIET, NORMAL, VERBOSE = 0, 1, 2
verbosity = NORMAL
"""Set by the global ``--quiet`` / ``--verbose`` options on every invocation."""


def say(message: str) -> None:
    """Normal output (stdout), silenced by ``--quiet``."""
    if verbosity >= NORMAL:
        typer.echo(message)


def detail(message: str) -> None:
    """Progress details (stderr), shown with ``--verbose`` only."""
    if verbosity >= VERBOSE:
        typer.echo(f"eri3d: {message}", err=True)


def warn(message: str) -> None:
    """A warning (stderr), shown even with ``--quiet``."""
    typer.echo(f"eri3d: warning: {message}", err=True)


app = typer.Typer(
    name="eri3d",
    help="Expression ratio images (Liu, Shan, Zhang, SIGGRAPH 2001) in 2D and 3D.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"eri3d {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
    quiet: bool = typer.Option(
        False, "--quiet", "-q", help="Print only warnings and errors (a command's result files are still written)."
    ),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Also print what each step does (on stderr)."),
) -> None:
    """eri3d: map facial expressions, with their creases, through expression ratio images.

    Exit status: 0 success, 2 bad input or usage, 130 interrupted (Ctrl-C), 1 no OpenGL to render with.
    """
    global verbosity
    if quiet and verbose:
        raise typer.BadParameter("--quiet and --verbose exclude each other", param_hint="--quiet/--verbose")
    verbosity = QUIET if quiet else VERBOSE if verbose else NORMAL


def guarded(command):
    """Run ``command``; bad input ends it with ``eri3d: error: <message>`` and exit status 2,
    Ctrl-C with ``eri3d: interrupted`` and 130."""

    @functools.wraps(command)
    def run(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except InputError as exc:
            typer.echo(f"eri3d: error: {exc}", err=True)
        except OSError as exc:
            typer.echo(f"eri3d: error: {exc.filename or ''}: {exc.strerror or exc}", err=True)
        except RenderingUnavailableError as exc:
            typer.echo(f"eri3d: error: {exc}", err=True)
            raise typer.Exit(EXIT_UNAVAILABLE) from None
        except KeyboardInterrupt:
            typer.echo("eri3d: interrupted", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None
        raise typer.Exit(EXIT_BAD_INPUT)

    return run


class RatioMode(str, Enum):
    luma = "luma"
    yuv = "yuv"
    rgb = "rgb"
    single = "single"


def _load_points(path: Path, shape, image_path: Path):
    points = load_points(path)
    check_points(points, shape, name=f"{path} (points of {image_path.name})")
    return points


def _check_sizes(paths, max_pixels: int | None) -> None:
    """Refuse, from the files' headers alone, inputs larger than ``--max-pixels`` or (when it
    is not given) inputs whose mapping would not fit in the available memory."""
    shapes = {p: image_shape(p) for p in paths}
    if max_pixels is not None:
        for p, shape in shapes.items():
            check_pixel_count(p, shape, max_pixels, option="--max-pixels")
        return
    available = available_memory()
    if available is None:
        return
    need = mapping_memory(*shapes.values())
    if need > available:
        p, (h, w) = max(shapes.items(), key=lambda item: item[1][0] * item[1][1])
        raise InputError(
            f"{p}: {w}x{h} image ({h * w / 1e6:.1f} megapixels) needs about {need / 1e9:.1f} GB for the 2D "
            f"mapping ({MAPPING_BYTES_PER_PIXEL} bytes per pixel) but {available / 1e9:.1f} GB of memory is "
            f"available; downscale the images, or pass --max-pixels {h * w} to try anyway"
        )


def _warn_if_folded(result) -> None:
    if result.flipped_triangles:
        warn(
            f"{result.flipped_triangles} triangles of the warp onto B_g are mirrored: the "
            "points of A, A' and B do not correspond (a point set mirrored left-right, or points swapped?); "
            "B_prime.png is wrong there"
        )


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
    mode: RatioMode = typer.Option(
        RatioMode.luma,
        "--mode",
        help="luma: the paper's Y ratio applied to R, G, B alike (B's colours kept); yuv: Y ratio "
        "with U, V kept (the literal reading, shifts hue in creases); rgb: one ratio per channel; "
        "single: one ratio of the channel sums.",
    ),
    match_histograms: bool = typer.Option(False, "--match-histograms", help="Match A, A' to B on the face first."),
    no_filter: bool = typer.Option(False, "--no-filter", help="Skip Section 4's adaptive filter."),
    whole_image: bool = typer.Option(
        False,
        "--whole-image",
        help="Keep the ratio outside the face too (default: only inside the hull of "
        "the points, so background and hair keep B_g's pixels).",
    ),
    max_pixels: int | None = typer.Option(
        None,
        "--max-pixels",
        min=1,
        metavar="N",
        show_default=False,
        help="Refuse images with more pixels than this (default: automatic, whatever fits in the available memory).",
    ),
) -> None:
    """Map A's expression onto B (paper Steps 1-5). Writes B_g.png, B_prime.png, ERI.png,
    weight.png and B_g_points.json into OUT; never overwrites an input."""
    inputs = (a, a_prime, b, points_a, points_a_prime, points_b)
    folder = OutputFolder(out, protect=inputs)
    try:
        from .results import MAPPING_FILES

        folder.check_names(MAPPING_FILES)
        _check_sizes((a, a_prime, b), max_pixels)
        images = {p: read_image(p) for p in (a, a_prime, b)}
        detail("read " + ", ".join(f"{p} ({im.shape[1]}x{im.shape[0]})" for p, im in images.items()))
        pa = _load_points(points_a, images[a].shape, a)
        pap = _load_points(points_a_prime, images[a_prime].shape, a_prime)
        pb = _load_points(points_b, images[b].shape, b)
        check_matching((str(points_a), pa), (str(points_a_prime), pap), (str(points_b), pb))
        masks = None if whole_image else (hull_mask(pa, images[a].shape), hull_mask(pap, images[a_prime].shape))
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
            face_masks=masks,
        )
        detail(f"mapped with mode {mode.value}; {result.flipped_triangles} mirrored warp triangles")
        _warn_if_folded(result)
        stage_mapping(result, folder)
    except BaseException:
        folder.abort()
        raise
    written = folder.commit()
    say("wrote " + ", ".join(str(p) for p in written))


@app.command("demo")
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

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from .demo import DemoSettings, run_demo
    from .report import headline, write_report

    shown = not quiet and verbosity >= NORMAL
    settings = replace(DemoSettings.quick() if quick else DemoSettings(), mode=mode.value)
    if size is not None:
        if size < 64:
            raise InputError(f"--size: {size}; expected at least 64 pixels")
        settings = replace(settings, size=size)
    folder = OutputFolder(out, last="index.html")  # checked before minutes of rendering
    console = Console(stderr=True, quiet=not shown)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    try:
        with Progress(*columns, console=console, transient=False, disable=not shown) as progress:
            task = progress.add_task("rendering and mapping", total=settings.steps())
            result = run_demo(settings, on_step=lambda label: progress.update(task, advance=1, description=label))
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
        Console().print(table)
    say(f"eri3d demo: wrote the report {page.name} and its figures to {page.parent.resolve()}")


from . import map3d as _map3d  # noqa: E402,F401  (registers ``eri3d map3d`` on ``app``)
from . import render_cmd as _render_cmd  # noqa: E402,F401  (registers ``eri3d render`` on ``app``)


def main() -> None:
    """Entry point of the ``eri3d`` script and ``python -m eri3d``."""
    app()


if __name__ == "__main__":
    main()
