"""Where the face assets are: inside the installed package, or the source tree's ``assets/``.

The repository keeps the assets in its top-level ``assets/`` folder; a built wheel ships
the runtime files of that folder as the package data ``eri3d/_assets`` (see
``pyproject.toml``), found here with :mod:`importlib.resources`. In an editable install
(or a plain source checkout) that package data does not exist and the source tree's
``assets/`` is used. ``$ERI3D_ASSETS`` overrides both.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from ..errors import InputError

ASSETS_ENV = "ERI3D_ASSETS"
REQUIRED = ("face_model.npz", "face_model.json")


def _packaged() -> Path | None:
    try:
        root = resources.files("eri3d") / "_assets"
    except ModuleNotFoundError:  # pragma: no cover - eri3d is always importable here
        return None
    path = Path(str(root))
    return path if (path / REQUIRED[0]).is_file() else None


def assets_dir(path=None) -> Path:
    """The assets directory: ``path``, else ``$ERI3D_ASSETS``, else the installed package's
    data, else the source tree's ``assets/``.

    Raises
    ------
    InputError
        The directory lacks ``face_model.npz`` or ``face_model.json``.
    """
    chosen = path or os.environ.get(ASSETS_ENV)
    p = Path(chosen) if chosen else (_packaged() or Path(__file__).resolve().parents[2] / "assets")
    missing = [name for name in REQUIRED if not (p / name).is_file()]
    if missing:
        raise InputError(
            f"assets directory {str(p)!r} has no {' or '.join(missing)}; "
            f"reinstall eri3d, run scripts/build/build_assets.py, or set {ASSETS_ENV}"
        )
    return p


def example_dir() -> Path:
    """The bundled 2D example (A, A', B PNGs with their point files) for ``eri3d map2d``."""
    return assets_dir() / "examples"
