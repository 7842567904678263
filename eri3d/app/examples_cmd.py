"""``eri3d examples DIR``: copy the example inputs that ship with eri3d into DIR, so the
README's commands run the same from an installed wheel as from a checkout (where they are
``assets/examples/``).

Registered on the command line by :mod:`eri3d.app.cli`. The files (:func:`example_files`):
A, A', B as sRGB PNGs with their 68 feature points (``a.png``, ``a.json``, ...; the input
of ``eri3d map2d``) and an ARKit blendshape track (``sample_track.csv``, the input of
``eri3d animate``).
"""

from __future__ import annotations

from pathlib import Path

import typer

from ..io.assets import example_dir
from ..io.outputs import OutputFolder
from .commands import guarded, say


def example_files() -> list[Path]:
    """The shipped example files, sorted by name."""
    return sorted(p for p in example_dir().iterdir() if p.is_file())


def try_commands(folder: Path) -> list[str]:
    """The commands that use the examples copied into ``folder``."""
    d = Path(folder)
    return [
        f"eri3d map2d {d / 'a.png'} {d / 'a_prime.png'} {d / 'b.png'} --points-a {d / 'a.json'} "
        f"--points-a-prime {d / 'a_prime.json'} --points-b {d / 'b.json'} --out map2d-out",
        f"eri3d animate {d / 'sample_track.csv'} --target diego --out animate-out",
    ]


@guarded
def examples(
    out: Path = typer.Argument(Path("eri3d-examples"), help="Folder to copy the example inputs into (created)."),
) -> None:
    """Copy the example inputs shipped with eri3d (A, A', B images with their feature points,
    an ARKit blendshape track) into OUT, and print the commands that use them."""
    files = example_files()
    folder = OutputFolder(out)
    try:
        for path in files:
            folder.write_bytes(path.name, path.read_bytes())
    except BaseException:
        folder.abort()
        raise
    written = folder.commit()
    say(f"eri3d examples: wrote {', '.join(p.name for p in written)} to {Path(out).resolve()}; try:")
    for line in try_commands(Path(out)):
        say(f"  {line}")
