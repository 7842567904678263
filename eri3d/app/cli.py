"""The ``eri3d`` command line: a thin layer over the API, assembled here and nowhere else.

Each command is a plain function in its own module (``map2d_cmd``, ``map3d``, ...), wrapped
by :func:`~eri3d.app.commands.guarded`, which turns an :class:`~eri3d.errors.InputError`
(or an OS error on a file) into a one-line message on stderr and exit status 2, and Ctrl-C
into exit status 130, never a traceback. Output folders are checked before any work starts
(:class:`~eri3d.io.outputs.OutputFolder`). :data:`COMMANDS` and :data:`BLENDER_COMMANDS`
list them all, in the order ``eri3d --help`` shows them; :func:`build_app` registers them.
To add a command, write such a function and add it to the list. The command modules import
:mod:`eri3d.app.commands`, never this module.

Exit codes (:data:`EXIT_BAD_INPUT`, :data:`EXIT_INTERRUPTED`, :data:`EXIT_UNAVAILABLE`): 0
success, 2 bad input (or a usage error), 130 interrupted, 1 when the machine cannot do it
(no OpenGL for a command that renders).

Verbosity is global: ``eri3d --quiet CMD`` prints only warnings and errors (on stderr),
``eri3d --verbose CMD`` adds what each step does (on stderr); commands print through
:func:`~eri3d.app.commands.say` (normal output), :func:`~eri3d.app.commands.detail`
(verbose only) and :func:`~eri3d.app.commands.warn`.
"""

from __future__ import annotations

import typer

from . import (
    animate_cmd,
    blender_cmd,
    dataset_cmd,
    demo_cmd,
    examples_cmd,
    map2d_cmd,
    map3d,
    render_cmd,
    track_cmd,
    validate_cmd,
)
from .commands import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_UNAVAILABLE, OneLineUsageErrors, global_options

__all__ = [
    "COMMANDS",
    "BLENDER_COMMANDS",
    "build_app",
    "app",
    "main",
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_UNAVAILABLE",
]

COMMANDS = (
    ("map2d", map2d_cmd.map2d),
    ("demo", demo_cmd.demo),
    ("render", render_cmd.render),
    ("map3d", map3d.map3d),
    ("animate", animate_cmd.animate),
    ("wrinklemaps", animate_cmd.wrinklemaps),
    ("examples", examples_cmd.examples),
    ("track", track_cmd.track),
    ("validate", validate_cmd.validate),
    ("dataset", dataset_cmd.dataset),
)
"""``eri3d NAME``: (name, command function), in the order of ``eri3d --help``."""

BLENDER_COMMANDS = (
    ("addon", blender_cmd.addon),
    ("wrinklemaps", blender_cmd.wrinklemaps),
)
"""``eri3d blender NAME``: (name, command function)."""

_TYPER_OPTIONS = {"add_completion": False, "pretty_exceptions_enable": False, "rich_markup_mode": None}


def build_app() -> typer.Typer:
    """The ``eri3d`` command group: the global options (:func:`~eri3d.app.commands.global_options`),
    :data:`COMMANDS` and the ``blender`` group of :data:`BLENDER_COMMANDS`."""
    root = typer.Typer(
        name="eri3d",
        cls=OneLineUsageErrors,
        help="Expression ratio images (Liu, Shan, Zhang, SIGGRAPH 2001) in 2D and 3D.",
        no_args_is_help=True,
        **_TYPER_OPTIONS,
    )
    root.callback()(global_options)
    for name, command in COMMANDS:
        root.command(name)(command)
    blender = typer.Typer(name="blender", help=blender_cmd.HELP, no_args_is_help=True, **_TYPER_OPTIONS)
    for name, command in BLENDER_COMMANDS:
        blender.command(name)(command)
    root.add_typer(blender, name="blender")
    return root


app = build_app()
"""The ``eri3d`` command group (what the entry point runs and the tests invoke)."""


def main() -> None:
    """Entry point of the ``eri3d`` script and ``python -m eri3d``."""
    app()


if __name__ == "__main__":
    main()
