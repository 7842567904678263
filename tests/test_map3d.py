"""``eri3d map3d`` end to end on the built-in faces (small setting): every output file, a
16-bit texture that reads back to the texture, a mesh that loads, and the ERI beating
geometry alone in the expression's region."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.io.images import read_image
from eri3d.io.meshfiles import read_mesh

pytestmark = [pytest.mark.gl, pytest.mark.slow]


@pytest.mark.parametrize("use", ["shaded", "appearance"])
def test_map3d_writes_texture_mesh_renders_and_scores(tmp_path, use):
    out = tmp_path / use
    args = [
        "map3d",
        "--source",
        "erik",
        "--expression",
        "frown",
        "--target",
        "diego",
        "--use",
        use,
        "--texture-size",
        "256",
        "--size",
        "128",
        "--subdivisions",
        "1",
        "--out",
        str(out),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    names = {p.name for p in out.iterdir()}
    assert {
        "texture.png",
        "texture_linear.npz",
        "eri.png",
        "eri.npz",
        "B_prime.obj",
        "B_prime.mtl",
        "B_prime.glb",
        "renders.png",
        "scores.json",
    } <= names
    linear = np.load(out / "texture_linear.npz")["texture"]
    png = read_image(out / "texture.png")
    assert png.shape == (256, 256, 3)
    np.testing.assert_allclose(png, np.clip(linear, 0, 1), atol=2e-4)  # 16-bit sRGB: ~1e-5 steps
    mesh = read_mesh(out / "B_prime.glb")
    assert mesh.texture is not None and len(mesh.faces) > 1000
    assert read_image(out / "renders.png").shape == (256, 384, 3)  # 2 views x 3 panels
    scores = json.loads((out / "scores.json").read_text())["scores"]
    front = [r for r in scores if r["view"] == "front" and r["region"] == "expression"]
    assert front and front[0]["psnr_eri"] > front[0]["psnr_geometric"], front
    # eri.npz: the ratio and its validity, False outside the UV layout (where the ratio is 1)
    with np.load(out / "eri.npz") as eri:
        ratio, valid = eri["ratio"], eri["valid"]
    from eri3d.faces.model import load_face_model
    from eri3d.texture import uv_rasterize

    covered = uv_rasterize(load_face_model().mesh("diego", subdivisions=1), 256).coverage
    assert valid.dtype == bool and valid.shape == covered.shape == ratio.shape[:2]
    assert not np.any(valid & ~covered) and valid.sum() > 0.5 * covered.sum()
    assert np.all(ratio[~valid] == 1.0) and np.any(np.abs(ratio[valid] - 1) > 0.01)
    # progress when stderr is not a terminal: one line per stage
    stages = [line for line in result.stderr.splitlines() if line.startswith("eri3d map3d: [")]
    assert [s.split("]")[0] for s in stages] == ["eri3d map3d: [1/3", "eri3d map3d: [2/3", "eri3d map3d: [3/3"]


def test_map3d_rejects_unknown_names(tmp_path):
    result = CliRunner().invoke(app, ["map3d", "--target", "nobody", "--out", str(tmp_path / "x")])
    assert result.exit_code == 2 and "--target: unknown identity 'nobody'" in result.output
