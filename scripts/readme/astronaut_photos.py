"""The README's photo-pair picture: what ``map3d --source-photos`` does with one real photo.

    python scripts/readme/astronaut_photos.py

Needs the landmarks extra and OpenGL. ``skimage.data.astronaut()`` (public domain) is one
photo, not a pair, so ``map3d --source-photos astronaut.png astronaut.png`` refuses it
(printed). The part of the pipeline one photo does support is shown: the face model
fitted to it (identity, camera from MediaPipe's 478 points) and the photo projected into
the model's UV, the A of a pair. Writes ``assets/readme/astronaut_photo_fit.png``: the
photo's face | the fitted model seen by the fitted camera, over the photo | the photo in
the model's UV.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from skimage import data
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.app.cli import app
from eri3d.core.color import linear_to_srgb, srgb_to_linear
from eri3d.faces.model import load_face_model
from eri3d.io import figures
from eri3d.io.images import encode_png, write_png
from eri3d.meshes.photos import detect_pair, face_hull, fit_photo_pair
from eri3d.render import shared_renderer
from eri3d.render.scene import DEFAULT_AMBIENT, DEFAULT_LIGHTS, Scene
from eri3d.texture.project import View, project_to_uv
from eri3d.texture.rasterize import uv_rasterize

PANEL = 320


def main(argv=None) -> int:
    import argparse

    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    photo = srgb_to_linear(data.astronaut() / 255.0).astype(np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "astronaut.png"
        write_png(path, photo)
        run = CliRunner().invoke(
            app, ["map3d", "--source-photos", str(path), str(path), "--target", "diego", "--out", str(Path(tmp) / "o")]
        )
        print(f"$ eri3d map3d --source-photos astronaut.png astronaut.png --target diego\n{run.output.strip()}")
    model = load_face_model()
    found, _ = detect_pair(photo, photo, names=("astronaut", "astronaut"))
    h, w = photo.shape[:2]
    fit = fit_photo_pair(model, found, found, (w, h))
    print(f"fitted {fit.identity}: points {fit.a.rms_px:.2f} px RMS; per identity {fit.identity_rms}")
    renderer = shared_renderer(w, h)
    lit = Scene(fit.a.camera, DEFAULT_LIGHTS, DEFAULT_AMBIENT).render(renderer, fit.a.mesh, supersample=3)
    depth = Scene(fit.a.camera, (), (1.0, 1.0, 1.0)).render(renderer, fit.a.mesh, passes=("depth",))
    hull = face_hull(found.mesh[:, :2], (h, w))
    uvmap = uv_rasterize(fit.a.mesh, 1024)
    proj = project_to_uv(uvmap, fit.a.mesh, [View(fit.a.camera, photo, depth.depth, depth.mask & hull)])
    over = np.where(lit.mask[..., None], 0.5 * photo + 0.5 * lit.color, photo)
    xy = found.mesh[:, :2]
    lo, hi = xy.min(0), xy.max(0)
    half = 0.75 * float(np.max(hi - lo))
    cx, cy = (lo + hi) / 2
    box = (slice(max(0, int(cy - half)), int(cy + half)), slice(max(0, int(cx - half)), int(cx + half)))
    rows, cols = np.nonzero(proj.seen)
    uvbox = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))

    def srgb(x):
        return linear_to_srgb(np.clip(x, 0.0, 1.0))

    panels = [
        figures.Panel(srgb(photo[box]), "the photo (one: A only)"),
        figures.Panel(srgb(over[box]), f"model fitted ({fit.identity}), its camera"),
        figures.Panel(srgb(proj.texture[uvbox]), "the photo in the model's UV"),
    ]
    out = ROOT / "assets" / "readme" / "astronaut_photo_fit.png"
    out.write_bytes(encode_png(figures.grid([panels], panel_size=(PANEL, PANEL)).image))
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
