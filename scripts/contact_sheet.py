"""Render the face assets' contact sheet: identities x expressions under one fixed light.

    PYOPENGL_PLATFORM=egl python scripts/contact_sheet.py [--out assets/contact_sheet.png]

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

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from eri3d.faces import load_face_model  # noqa: E402
from eri3d.faces.albedo import skin_albedo  # noqa: E402
from eri3d.geometry.camera import Camera, look_at  # noqa: E402
from eri3d.io.images import write_png  # noqa: E402
from eri3d.render import DirectionalLight, shared_renderer  # noqa: E402

TILE = 176
LABEL_H, LABEL_W = 22, 96
LIGHTS = [DirectionalLight(direction=(0.45, -0.55, -0.7), intensity=1.6)]
AMBIENT = (0.18, 0.18, 0.18)
SHADING_ROWS = ("margaret", "diego")
SHADING_EXPOSURE = 0.55


def _label(img, text, x, y):
    """Write white text into float image ``img`` (OpenCV draws on 8-bit only)."""
    ink = np.zeros(img.shape[:2], np.uint8)
    cv2.putText(ink, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.42, 255, 1, cv2.LINE_AA)
    a = (ink.astype(np.float32) / 255.0)[..., None]
    img[:] = img * (1 - a) + 0.8 * a


def render_sheet(model) -> np.ndarray:
    """The sheet as float32 (H, W, 3) linear RGB."""
    cam = Camera(TILE, TILE, look_at((0.0, 0.04, 0.55), (0.0, -0.005, 0.0)), yfov=np.radians(27))
    renderer = shared_renderer(TILE, TILE)
    rows = [(name, True) for name in model.identity_names] + [(name, False) for name in SHADING_ROWS]
    expressions = model.expression_names
    sheet = np.zeros((LABEL_H + TILE * len(rows), LABEL_W + TILE * len(expressions), 3), np.float32)
    for j, expression in enumerate(expressions):
        _label(sheet, expression, LABEL_W + j * TILE + 6, LABEL_H - 7)
    for i, (identity, textured) in enumerate(rows):
        albedo = skin_albedo(model.identity_tone(identity), seed=i, size=1024) if textured else None
        y0 = LABEL_H + i * TILE
        _label(sheet, identity, 4, y0 + TILE // 2)
        if not textured:
            _label(sheet, "(shading)", 4, y0 + TILE // 2 + 18)
        for j, expression in enumerate(expressions):
            mesh = model.mesh(identity, expression, albedo=albedo)
            res = renderer.render(mesh, cam, LIGHTS, ambient=AMBIENT, albedo=textured)
            x0 = LABEL_W + j * TILE
            exposure = 1.0 if textured else SHADING_EXPOSURE
            sheet[y0 : y0 + TILE, x0 : x0 + TILE] = np.clip(exposure * res.color, 0.0, 1.0)
    return sheet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).resolve().parent.parent / "assets" / "contact_sheet.png"
    )
    args = parser.parse_args()
    write_png(args.out, render_sheet(load_face_model()))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
