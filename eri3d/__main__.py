"""``python -m eri3d``: the command line (:mod:`eri3d.app.cli`)."""

from .app.cli import main

main()
