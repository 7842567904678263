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
    renders = read_image(out / "renders.png")  # UV ERI and texture, then 2 views x 3 renders, titled
    assert renders.shape[0] > 2 * 100 and 4 * 90 < renders.shape[1] < 4 * 128 + 200
    scores = json.loads((out / "scores.json").read_text())["scores"]
    front = [r for r in scores if r["view"] == "front" and r["region"] == "expression"]
    assert front and front[0]["psnr_eri"] > front[0]["psnr_geometric"], front


def test_map3d_rejects_unknown_names(tmp_path):
    result = CliRunner().invoke(app, ["map3d", "--target", "nobody", "--out", str(tmp_path / "x")])
    assert result.exit_code == 2 and "--target: unknown identity 'nobody'" in result.output
