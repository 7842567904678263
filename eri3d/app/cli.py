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


class MotionMode(str, Enum):
    auto = "auto"
    similarity = "similarity"
    raw = "raw"


_DETECTED_HELP = (
    "; default: the 68 iBUG points detected automatically (MediaPipe, offline; needs pip install 'eri3d[landmarks]')"
)


@app.command("map2d")
@guarded
def map2d(
    a: Path = typer.Argument(..., help="A: neutral face of person A (PNG, sRGB)."),
    a_prime: Path = typer.Argument(..., help="A': the same person with the expression."),
    b: Path = typer.Argument(..., help="B: neutral face of person B."),
    points_a: Path | None = typer.Option(
        None, "--points-a", show_default=False, help="Feature points of A (.json or .pts)" + _DETECTED_HELP + "."
    ),
    points_a_prime: Path | None = typer.Option(
        None, "--points-a-prime", show_default=False, help="Feature points of A'" + _DETECTED_HELP + "."
    ),
    points_b: Path | None = typer.Option(
        None, "--points-b", show_default=False, help="Feature points of B" + _DETECTED_HELP + "."
    ),
    out: Path = typer.Option(..., "--out", help="Output folder (created if missing)."),
    motion: MotionMode = typer.Option(
        MotionMode.auto,
        "--motion",
        help="Step 2's point motion A' - A on B: raw: as it is, in pixels (the paper); similarity: scaled and "
        "rotated to B's face by the least-squares similarity transform of A's points onto B's (for faces of "
        "different sizes). auto: similarity when any points were detected (photos), raw when all three point "
        "files are given.",
    ),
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
    weight.png and B_g_points.json into OUT, and A_points.json, A_prime_points.json,
    B_points.json for the points it detected; never overwrites an input.

    Without --points-a/--points-a-prime/--points-b the 68 iBUG points are detected on
    that image (the eri3d[landmarks] extra), and --motion auto scales the expression's
    motion to B's face (see eri3d.image.mapping.motion_transform)."""
    inputs = tuple(p for p in (a, a_prime, b, points_a, points_a_prime, points_b) if p is not None)
    folder = OutputFolder(out, protect=inputs)
    try:
        from ..io.pointfiles import encode_points
        from .results import MAPPING_FILES

        roles = (("A", a, points_a, "--points-a"), ("A_prime", a_prime, points_a_prime, "--points-a-prime"))
        roles += (("B", b, points_b, "--points-b"),)
        detect_names = [f"{role}_points.json" for role, _, pts, _ in roles if pts is None]
        folder.check_names(MAPPING_FILES + tuple(detect_names))
        _check_sizes((a, a_prime, b), max_pixels)
        images = {p: read_image(p) for p in (a, a_prime, b)}
        detail("read " + ", ".join(f"{p} ({im.shape[1]}x{im.shape[0]})" for p, im in images.items()))
        points, labels, detected = [], [], []
        if detect_names:
            from ..io.detect import FaceLandmarker

            landmarker = FaceLandmarker()  # one model load for all images; closed explicitly below
        try:
            for role, image, pts, option in roles:
                if pts is not None:
                    points.append(_load_points(pts, images[image].shape, image))
                    labels.append(str(pts))
                    continue
                found = landmarker.detect(images[image], name=str(image))
                if found is None:
                    raise InputError(
                        f"{image}: the landmark detector found no face; mark the points by hand and pass {option} FILE"
                    )
                label = f"points detected on {image}"
                check_points(found.points, images[image].shape, name=label)
                points.append(found.points)
                labels.append(label)
                detected.append((role, found.points))
        finally:
            if detect_names:
                landmarker.close()
        pa, pap, pb = points
        check_matching(*zip(labels, points))
        if motion is MotionMode.auto:
            motion = MotionMode.similarity if detected else MotionMode.raw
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
            motion=motion.value,
        )
        detail(f"mapped with mode {mode.value}; {result.flipped_triangles} mirrored warp triangles")
        _warn_if_folded(result)
        stage_mapping(result, folder)
        for role, found in detected:
            folder.write_text(f"{role}_points.json", encode_points(found))
        if motion is MotionMode.similarity:
            import math

            m = result.motion_matrix  # s R: its first column is s (cos t, sin t)
            scale, angle = math.hypot(m[0, 0], m[1, 0]), math.degrees(math.atan2(m[1, 0], m[0, 0]))
            typer.echo(f"motion A' - A scaled by {scale:.3f} and rotated by {angle:+.1f} deg to B's face (--motion)")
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


from . import animate_cmd as _animate_cmd  # noqa: E402,F401  (registers ``eri3d animate`` on ``app``)
from . import blender_cmd as _blender_cmd  # noqa: E402,F401  (registers ``eri3d blender ...`` on ``app``)
from . import map3d as _map3d  # noqa: E402,F401  (registers ``eri3d map3d`` on ``app``)
from . import render_cmd as _render_cmd  # noqa: E402,F401  (registers ``eri3d render`` on ``app``)
from . import track_cmd as _track_cmd  # noqa: E402,F401  (registers ``eri3d track`` on ``app``)
from . import validate_cmd as _validate_cmd  # noqa: E402,F401  (registers ``eri3d validate`` on ``app``)


@app.command("dataset")
@guarded
def dataset(
    out: Path | None = typer.Option(None, "--out", "-o", help="Dataset folder to make or complete (resumable)."),
    n: int | None = typer.Option(None, "--n", help="Number of samples (with --out)."),
    seed: int = typer.Option(0, "--seed", help="Master seed; sample i's seed derives from (seed, i)."),
    workers: int | None = typer.Option(None, "--workers", "-j", help="Local worker processes (default 1)."),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Dask scheduler address (tcp://host:8786): render on that cluster instead."
    ),
    config: Path | None = typer.Option(
        None,
        "--config",
        help="JSON or TOML file of distributions (keys: eri3d.dataset.config.SPEC, listed in each set's README).",
    ),
    verify: Path | None = typer.Option(None, "--verify", help="Re-check a finished set: exit 2 if anything is bad."),
    score: Path | None = typer.Option(None, "--score", help="Score a set: PSNR/SSIM per expression, table and plots."),
) -> None:
    """Synthetic ground-truth sets: A, A', B, true B', B_g and B' by the ERI, with every
    parameter, masks and landmarks; deterministic, resumable, parallel (local or Dask).

    \b
    Make:   eri3d dataset --out DIR --n N --seed S [--workers K | --scheduler ADDRESS] [--config FILE]
    Check:  eri3d dataset --verify DIR
    Score:  eri3d dataset --score DIR
    """
    import time

    from rich.console import Console

    modes = [name for name, v in (("--out", out), ("--verify", verify), ("--score", score)) if v is not None]
    if len(modes) != 1:
        raise InputError("dataset: give exactly one of --out DIR (make), --verify DIR or --score DIR")
    if verify is not None:
        from ..dataset.verify import verify as verify_set

        report = verify_set(verify)
        if not report.ok:
            lines = "\n  ".join(report.problems)
            raise InputError(f"{verify}: {len(report.problems)} problem(s):\n  {lines}")
        typer.echo(f"{verify}: ok, {report.samples} samples, {report.files} files match their sha256")
        return
    if score is not None:
        from rich.table import Table

        from ..dataset.score import format_cell, summary_columns
        from ..dataset.score import score as score_set

        report = score_set(score)
        table = Table(title=f"{score}: against the true B' (mean ± 95 % CI; gain: paired, over B_g)")
        columns = summary_columns(report.methods)
        for name in ["expression", "region", "n"] + [c[0] for c in columns]:
            table.add_column(name, justify="left" if name in ("expression", "region") else "right")
        for e in report.summary:
            table.add_row(e["label"], e["region"], str(e["n"]), *(format_cell(e[key], d) for _, key, d in columns))
        Console().print(table)
        typer.echo("wrote " + ", ".join(str(p) for p in report.written))
        return
    if n is None:
        raise InputError("dataset: --out needs --n N (the number of samples)")
    if workers is not None and scheduler is not None:
        raise InputError("dataset: give --workers (local processes) or --scheduler (a Dask cluster), not both")
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from ..dataset.config import default_config, load_config
    from ..dataset.run import generate

    cfg = load_config(config) if config is not None else default_config()
    client = None
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError:
            raise InputError("--scheduler needs Dask: pip install 'eri3d[cluster]'") from None
        try:
            client = Client(scheduler, timeout="20s")
        except OSError as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    rate = TextColumn("{task.fields[rate]}")
    columns = (
        TextColumn("samples"),
        BarColumn(),
        MofNCompleteColumn(),
        rate,
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    console = Console(stderr=True)
    try:
        with Progress(*columns, console=console) as progress:
            task = progress.add_task("samples", total=n, rate="")
            start: dict = {}

            def on_progress(done: int, total: int) -> None:
                now = time.perf_counter()
                if not start:  # samples kept from an earlier run do not count towards the speed
                    start["at"] = (now, done)
                    progress.reset(task, total=total, completed=done, rate="")
                t0, done0 = start["at"]
                speed = (done - done0) / (now - t0) if done > done0 else 0.0
                progress.update(task, completed=done, rate=f"{speed:.2f} samples/s" if speed else "")

            report = generate(out, n, seed, cfg, workers=workers or 1, client=client, progress=on_progress)
    finally:
        if client is not None:
            client.close()
    peak = max(report.peak_rss_mb.values(), default=0.0)
    typer.echo(
        f"eri3d dataset: {report.n} samples in {report.out} ({report.made} made, {report.kept} kept) "
        f"in {report.seconds:.1f} s; peak memory per worker {peak:.0f} MB"
    )


def main() -> None:
    """Entry point of the ``eri3d`` script and ``python -m eri3d``."""
    app()


if __name__ == "__main__":
    main()
