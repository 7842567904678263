"""``eri3d dataset``: synthetic ground-truth sets (:mod:`eri3d.dataset`), in three modes,
one function each: :func:`make_set` (``--out``), :func:`verify_set` (``--verify``) and
:func:`score_set` (``--score``); :func:`dataset` is the command that picks one.

Registered on the command line by :mod:`eri3d.app.cli`.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ..errors import InputError
from .commands import check_range, guarded, show_table, warn
from .progress import Progress

VERIFY_SHOWN = 50
"""``dataset --verify`` lists this many problems, then counts the rest."""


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
    modes = [name for name, v in (("--out", out), ("--verify", verify), ("--score", score)) if v is not None]
    if len(modes) != 1:
        raise InputError("dataset: give exactly one of --out DIR (make), --verify DIR or --score DIR")
    if verify is not None:
        verify_set(verify)
    elif score is not None:
        score_set(score)
    else:
        make_set(out, n, seed, workers=workers, scheduler=scheduler, config=config)


def verify_set(root: Path) -> None:
    """``--verify DIR``: re-check a finished set; its problems (the first
    :data:`VERIFY_SHOWN`, then a count) as an InputError."""
    from ..dataset.verify import verify

    report = verify(root)
    if not report.ok:
        shown = report.problems[:VERIFY_SHOWN]
        hidden = len(report.problems) - len(shown) + report.more
        lines = "\n  ".join(shown + ([f"... and {hidden} more"] if hidden else []))
        raise InputError(f"{root}: {len(report.problems) + report.more} problem(s):\n  {lines}")
    typer.echo(f"{root}: ok, {report.samples} samples, {report.files} files match their sha256")


def score_set(root: Path) -> None:
    """``--score DIR``: PSNR/SSIM per expression and region against the true B', as a table
    (the files :func:`eri3d.dataset.score.score` writes are listed after it)."""
    from rich.table import Table

    from ..dataset.score import format_cell, score, summary_columns

    report = score(root)
    table = Table(title=f"{root}: against the true B' (mean ± 95 % CI; gain: paired, over B_g)")
    columns = summary_columns(report.methods)
    for name in ["expression", "region", "n"] + [c[0] for c in columns]:
        table.add_column(name, justify="left" if name in ("expression", "region") else "right")
    for e in report.summary:
        table.add_row(e["label"], e["region"], str(e["n"]), *(format_cell(e[key], d) for _, key, d in columns))
    show_table(table)
    typer.echo("wrote " + ", ".join(str(p) for p in report.written))


def _connect(scheduler: str):
    """A Dask client of ``scheduler`` (``--scheduler``), or an InputError saying why not."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs Dask: pip install 'eri3d[cluster]'") from None
    try:
        return Client(scheduler, timeout="20s")
    except Exception as exc:  # distributed raises OSError, ValueError, TypeError, ... for bad addresses
        why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InputError(
            f"--scheduler: {scheduler!r}: cannot connect ({why}); expected a Dask scheduler address such as "
            "tcp://host:8786"
        ) from None


def make_set(
    out: Path, n: int | None, seed: int, *, workers: int | None, scheduler: str | None, config: Path | None
) -> None:
    """``--out DIR --n N``: make (or complete) a set of ``n`` samples, with a progress bar
    and the samples' speed; every option checked before the first sample."""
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
    client = _connect(scheduler) if scheduler is not None else None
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
