"""``eri3d validate``: every equation of the paper checked against renders, and against an
independent renderer (Mitsuba 3, optional).

Registered on the command line by :mod:`eri3d.app.cli`. Prints a table (one row per criterion:
what is measured, the figure, the tolerance or expectation and why, pass/fail) and writes
into the output folder:

* ``validation.json`` -- every check's criteria, figures and plot data;
* one PNG per plot (``eq8_identities_smile.png``, ``fig13_pose.png``, ``mitsuba_spp.png``, ...).

Exit status 0 when every check that ran passed, 1 when one failed, 2 on bad input.
"""

from __future__ import annotations

from pathlib import Path

import typer

from ..io.outputs import OutputFolder
from .commands import guarded, show_table
from .progress import Progress

EXIT_FAILED = 1


@guarded
def validate(
    quick: bool = typer.Option(False, "--quick", help="Small renders and sweeps (about a minute; the test setting)."),
    out: Path = typer.Option(Path("eri3d-validate"), "--out", "-o", help="Output folder (created if missing)."),
    only: list[str] = typer.Option(
        None, "--only", metavar="CHECK", help="Run only this check (repeatable): eq1_lambert, eq5_reflectance, ..."
    ),
) -> None:
    """Check every equation of the paper numerically: Eq. 1/4 (exact Lambert), Eq. 5
    (reflectance independence), Eqs. 7-9 (across identities), pose (Fig. 13), Sections 3.1
    and 3.2 (colour, light changes), shadows, beyond Lambert (PBR), and eri3d against
    Mitsuba 3 (when installed: pip install 'eri3d[reference]')."""
    from ..errors import InputError
    from ..validate.checks import CHECKS, Context, Settings, run_checks
    from ..validate.report import plot_png, results_json, results_table, summary

    names = list(only) if only else list(CHECKS)
    unknown = [n for n in names if n not in CHECKS]
    if unknown:
        raise InputError(f"--only: unknown check {unknown[0]!r}; valid: {', '.join(CHECKS)}")
    settings = Settings.quick() if quick else Settings()
    folder = OutputFolder(out, last="validation.json")  # checked before any rendering
    try:
        ctx = Context(settings)
        with Progress("validate", total=len(names), every=0) as progress:
            results = run_checks(ctx, names, on_check=lambda n: progress.begin(f"checking {n}"))
        written = {}
        for r in results:
            for spec in r.plots:
                name = f"{spec.name}.png"
                folder.write_bytes(name, plot_png(spec))
                written.setdefault(r.key, []).append(name)
        folder.write_text("validation.json", results_json(results, settings=settings, plots=written))
    except BaseException:
        folder.abort()
        raise
    folder.commit()
    show_table(results_table(results))
    typer.echo(
        f"eri3d validate: {summary(results)}; wrote validation.json and "
        f"{sum(map(len, written.values()))} plots to {Path(out).resolve()}"
    )
    if any(r.passed is False for r in results):
        raise typer.Exit(EXIT_FAILED)
