"""Render the face assets' contact sheet: identities x expressions under one fixed light.

    PYOPENGL_PLATFORM=egl python scripts/build/contact_sheet.py [--out assets/contact_sheet.png]

Rows 1..N: every built-in identity with its procedural skin albedo (exact Lambert,
:mod:`eri3d.render`). Last rows: shading only (albedo 1, shown at exposure
:data:`SHADING_EXPOSURE` so that lit skin does not clip to white) for two identities,
where the expression wrinkles show best. Columns: neutral and the named expression presets.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402

from eri3d.core.color import linear_to_srgb  # noqa: E402
from eri3d.faces import load_face_model  # noqa: E402
from eri3d.faces.albedo import skin_albedo  # noqa: E402
from eri3d.geometry.camera import Camera, look_at  # noqa: E402
from eri3d.io.figures import table  # noqa: E402
from eri3d.io.images import write_png  # noqa: E402
from eri3d.render import DirectionalLight, shared_renderer  # noqa: E402

TILE = 176
LIGHTS = [DirectionalLight(direction=(0.45, -0.55, -0.7), intensity=1.6)]
AMBIENT = (0.18, 0.18, 0.18)
SHADING_ROWS = ("margaret", "diego")
SHADING_EXPOSURE = 0.55


def render_sheet(model) -> np.ndarray:
    """The sheet as uint8 (H, W, 3) sRGB, titled (:func:`eri3d.io.figures.table`)."""
    cam = Camera(TILE, TILE, look_at((0.0, 0.04, 0.55), (0.0, -0.005, 0.0)), yfov=np.radians(27))
    renderer = shared_renderer(TILE, TILE)
    rows = [(name, True) for name in model.identity_names] + [(name, False) for name in SHADING_ROWS]
    expressions = model.expression_names
    cells = []
    for i, (identity, textured) in enumerate(rows):
        albedo = skin_albedo(model.identity_tone(identity), seed=i, size=1024) if textured else None
        exposure = 1.0 if textured else SHADING_EXPOSURE
        cells.append([])
        for expression in expressions:
            mesh = model.mesh(identity, expression, albedo=albedo)
            res = renderer.render(mesh, cam, LIGHTS, ambient=AMBIENT, albedo=textured)
            cells[-1].append(linear_to_srgb(np.clip(exposure * res.color, 0.0, 1.0)))
    titles = [identity if textured else (identity, "(shading)") for identity, textured in rows]
    names = [e.replace("_", " ") for e in expressions]
    return table(cells, col_titles=names, row_titles=titles, tile=(TILE, TILE)).image


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).resolve().parents[2] / "assets" / "contact_sheet.png"
    )
    args = parser.parse_args()
    write_png(args.out, render_sheet(load_face_model()))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
