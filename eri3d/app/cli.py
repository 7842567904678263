"""The ``eri3d`` command line: a thin layer over the API.

Each command is a function registered on :data:`~eri3d.app.commands.app` with ``@app.command(...)`` and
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

from enum import Enum
from pathlib import Path

import typer

from ..core.filtering import FilterSettings
from ..core.points import check_matching, check_points
from ..errors import InputError
from ..image.mapping import MAPPING_BYTES_PER_PIXEL, hull_mask, map_expression, mapping_memory
from ..io.images import available_memory, check_pixel_count, image_shape, read_image
from ..io.outputs import OutputFolder
from ..io.pointfiles import load_points
from . import commands
from .commands import (  # noqa: F401  (re-exported: the names commands and tests use)
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_UNAVAILABLE,
    app,
    check_choice,
    check_range,
    detail,
    guarded,
    say,
    show_table,
    warn,
)
from .progress import Progress
from .results import stage_mapping

VERIFY_SHOWN = 50
"""``dataset --verify`` lists this many problems, then counts the rest."""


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
        metavar="N",
        show_default=False,
        help="Refuse images with more pixels than this (default: automatic, whatever fits in the available memory).",
    ),
) -> None:
    """Map A's expression onto B (paper Steps 1-5). Writes B_g.png, B_prime.png, ERI.png,
    weight.png, B_g_points.json and overview.png (them all in one titled figure) into OUT,
    and A_points.json, A_prime_points.json, B_points.json for the points it detected; never
    overwrites an input.

    Without --points-a/--points-a-prime/--points-b the 68 iBUG points are detected on
    that image (the eri3d[landmarks] extra), and --motion auto scales the expression's
    motion to B's face (see eri3d.image.mapping.motion_transform)."""
    if max_pixels is not None and max_pixels < 1:
        raise InputError(f"--max-pixels: {max_pixels}; expected a positive number of pixels")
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
        given = {role: _load_points(pts, images[image].shape, image) for role, image, pts, _ in roles if pts}
        points, labels, detected = [], [], []
        if detect_names:  # after the given files were checked: loading the model takes seconds
            from ..io.detect import FaceLandmarker

            landmarker = FaceLandmarker()  # one model load for all images; closed explicitly below
        try:
            for role, image, pts, option in roles:
                if pts is not None:
                    points.append(given[role])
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
        stage_mapping(result, folder, images[b])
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


from . import animate_cmd as _animate_cmd  # noqa: E402,F401  (registers ``eri3d animate`` on ``app``)
from . import blender_cmd as _blender_cmd  # noqa: E402,F401  (registers ``eri3d blender ...`` on ``app``)
from . import examples_cmd as _examples_cmd  # noqa: E402,F401  (registers ``eri3d examples`` on ``app``)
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

    modes = [name for name, v in (("--out", out), ("--verify", verify), ("--score", score)) if v is not None]
    if len(modes) != 1:
        raise InputError("dataset: give exactly one of --out DIR (make), --verify DIR or --score DIR")
    if verify is not None:
        from ..dataset.verify import verify as verify_set

        report = verify_set(verify)
        if not report.ok:
            shown = report.problems[:VERIFY_SHOWN]
            hidden = len(report.problems) - len(shown) + report.more
            lines = "\n  ".join(shown + ([f"... and {hidden} more"] if hidden else []))
            raise InputError(f"{verify}: {len(report.problems) + report.more} problem(s):\n  {lines}")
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
        show_table(table)
        typer.echo("wrote " + ", ".join(str(p) for p in report.written))
        return
    from ..dataset.layout import MAX_N

    if n is None:
        raise InputError("dataset: --out needs --n N (the number of samples)")
    check_range("--n", n, 1, MAX_N, "samples")
    if seed < 0:
        raise InputError(f"--seed: {seed}; expected an integer >= 0")
    if workers is not None and scheduler is not None:
        raise InputError("dataset: give --workers (local processes) or --scheduler (a Dask cluster), not both")
    if workers is not None and workers < 1:
        raise InputError(f"--workers: {workers}; expected at least 1 local process")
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
        except Exception as exc:  # distributed raises OSError, ValueError, TypeError, ... for bad addresses
            why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise InputError(
                f"--scheduler: {scheduler!r}: cannot connect ({why}); expected a Dask scheduler address such as "
                "tcp://host:8786"
            ) from None
    try:
        with Progress("dataset", total=n, remaining=True) as progress:
            start: dict = {}

            def on_progress(done: int, total: int) -> None:
                now = time.perf_counter()
                if not start:  # samples kept from an earlier run do not count towards the speed
                    start["at"] = (now, done)
                    progress.set(done, total, f"samples ({done} kept)" if done else "samples")
                    return
                t0, done0 = start["at"]
                speed = (done - done0) / (now - t0) if done > done0 else 0.0
                progress.advance(f"samples, {speed:.2f} samples/s" if speed else "samples", done - progress.done)

            report = generate(out, n, seed, cfg, workers=workers or 1, client=client, progress=on_progress)
    finally:
        if client is not None:
            client.close()
    if report.removed:
        shown = ", ".join(report.removed[:5]) + (" ..." if len(report.removed) > 5 else "")
        warn(f"removed {len(report.removed)} entries that were not part of the set: {shown}")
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
