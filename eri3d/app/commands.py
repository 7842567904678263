"""What every ``eri3d`` command shares: :func:`guarded` (bad input -> one line and exit
status 2, Ctrl-C -> 130), the verbosity (:func:`say`, :func:`detail`, :func:`warn`,
:func:`show_table`), the option checks run before any work, and the pieces
:mod:`eri3d.app.cli` assembles the command line from (:class:`OneLineUsageErrors`,
:func:`global_options`).

A command module (``map3d``, ``animate_cmd``, ...) imports this module, never
:mod:`eri3d.app.cli`: it defines its command as a plain function wrapped by
:func:`guarded`, and :mod:`eri3d.app.cli` registers it in its list of commands. This module
imports no command, so command modules and the library code they use can be imported in
any order.
"""

from __future__ import annotations

import functools
import sys
from enum import Enum

import typer
import typer.core
from typer.core import TyperGroup

from .. import __version__
from ..errors import InputError, RenderingUnavailableError

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_UNAVAILABLE = 1

MAX_RENDER_SIDE = 4096
"""Largest framebuffer side of a command that renders (``--size`` times ``--supersample``): the float render targets
take about 80 bytes per pixel, 1.3 GB at 4096 x 4096."""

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


def show_table(table) -> None:
    """Print a rich ``table`` on stdout (silenced by ``--quiet``): fitted to a terminal; at
    its full width when stdout is not one, so a log or a pipe keeps every cell whole."""
    from rich.console import Console

    if verbosity < NORMAL:
        return
    console = Console()
    (console if console.is_terminal else Console(width=10_000)).print(table)


def warn(message: str) -> None:
    """A warning (stderr), shown even with ``--quiet``."""
    typer.echo(f"eri3d: warning: {message}", err=True)


_click_errors = (getattr(typer.core, "_click", None) or typer.core.click).exceptions
"""The exceptions of the click that typer runs on: its own vendored copy (recent typer), else
the click package."""


class OneLineUsageErrors(TyperGroup):
    """The command group: a usage error (an unknown option, a value of the wrong type or out
    of range) ends with eri3d's one line, ``eri3d: error: <what> (see eri3d CMD --help)``
    and exit status 2, like bad input does, instead of click's usage block."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except _click_errors.NoArgsIsHelpError as exc:
            exc.show()
            sys.exit(exc.exit_code)
        except _click_errors.UsageError as exc:
            where = exc.ctx.command_path if exc.ctx is not None else "eri3d"
            message = " ".join(exc.format_message().split()).rstrip(".")
            typer.echo(f"eri3d: error: {message} (see {where} --help)", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except _click_errors.ClickException as exc:
            exc.show()
            sys.exit(exc.exit_code)
        except typer.Abort:
            typer.echo("eri3d: aborted", err=True)
            sys.exit(1)
        sys.exit(code if isinstance(code, int) else 0)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"eri3d {__version__}")
        raise typer.Exit()


def global_options(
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
            where = f"{exc.filename}: " if exc.filename else ""  # every writer names its file (a full disk too)
            typer.echo(f"eri3d: error: {where}{exc.strerror or exc}", err=True)
        except RenderingUnavailableError as exc:
            typer.echo(f"eri3d: error: {exc}", err=True)
            raise typer.Exit(EXIT_UNAVAILABLE) from None
        except KeyboardInterrupt:
            typer.echo("eri3d: interrupted", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None
        raise typer.Exit(EXIT_BAD_INPUT)

    return run


def check_range(option: str, value, low, high, unit: str = "") -> None:
    """Refuse (InputError naming ``option``) a ``value`` outside ``low..high`` (inclusive) or not finite."""
    if not (value == value and low <= value <= high):  # value == value: refuse NaN
        raise InputError(f"{option}: {value}; expected {low}..{high}{' ' + unit if unit else ''}")


def check_choice(option: str, value: str, choices) -> None:
    """Refuse (InputError naming ``option``) a ``value`` not in ``choices``."""
    if value not in choices:
        raise InputError(f"{option}: {value!r}; expected one of {', '.join(map(repr, choices))}")


class RatioMode(str, Enum):
    """``--mode`` of the 2D mapping (``map2d``, ``demo``): :func:`eri3d.image.mapping.map_expression`'s ``mode``."""

    luma = "luma"
    yuv = "yuv"
    rgb = "rgb"
    single = "single"
