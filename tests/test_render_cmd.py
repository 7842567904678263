"""``eri3d render``: a built-in face or a user mesh under given lights, PNG + EXR + passes.

The exact checks use the Lambert model's definition (Eqs. 1-2 of the paper): with no
lights and ambient (1, 1, 1), an untextured surface is exactly 1 everywhere; a plane
facing a point light of intensity I at distance d receives I / d**2 at its foot."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.core.color import linear_to_srgb
from eri3d.io.exr import read_exr
from eri3d.io.images import read_image
from eri3d.io.meshfiles import MeshData, write_obj, write_ply

pytestmark = pytest.mark.gl

FAST = ("--subdivisions", "0", "--texture-size", "64")


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def square(tmp_path, name="square.ply", half=0.5):
    """A 2-triangle square in the z = 0 plane facing +Z, side 2 * half metres."""
    v = [[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]]
    return write_ply(tmp_path / name, MeshData(np.array(v, float), np.array([[0, 1, 2], [0, 2, 3]])))


def lights(tmp_path, doc, name="lights.json"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def test_builtin_face_writes_png_exr_and_every_pass(tmp_path, renderer):
    out = tmp_path / "out"
    result = run("render", "--expression", "smile", "--size", 64, *FAST, "--out", out)
    assert result.exit_code == 0, result.output
    npz = np.load(out / "render.npz")
    assert {k: (npz[k].dtype.str, npz[k].shape) for k in npz.files} == {
        "color": ("<f4", (64, 64, 3)),
        "mask": ("|b1", (64, 64)),
        "uv": ("<f4", (64, 64, 2)),
        "normal": ("<f4", (64, 64, 3)),
        "depth": ("<f4", (64, 64)),
        "face_id": ("<i4", (64, 64)),
        "bary": ("<f4", (64, 64, 3)),
    }
    assert all(np.all(np.isfinite(npz[k])) for k in npz.files)  # background depth is 0, not inf
    covered = npz["face_id"] >= 0
    assert 0.2 < covered.mean() < 0.9 and not (npz["mask"] & ~covered).any()
    assert np.all(npz["depth"][covered] > 0.5) and np.all(npz["depth"][~covered] == 0)
    np.testing.assert_allclose(np.linalg.norm(npz["normal"][covered], axis=-1), 1, atol=1e-3)
    np.testing.assert_allclose(npz["bary"][covered].sum(-1), 1, atol=1e-4)  # float32 on the GPU: 4e-5 seen
    np.testing.assert_array_equal(read_exr(out / "render.exr"), npz["color"])  # linear, identical
    png = read_image(out / "render.png", linear=False)  # 8-bit sRGB of the clipped linear colour
    np.testing.assert_allclose(png, linear_to_srgb(np.clip(npz["color"], 0, 1)), atol=0.5 / 255 + 1e-6)
    doc = json.loads((out / "render.json").read_text())
    assert doc["mesh"]["expression"] == "smile" and doc["supersample"] == 3 and len(doc["lights"]) == 2


def test_ambient_only_without_albedo_is_exactly_one(tmp_path, renderer):
    path = lights(tmp_path, {"lights": [], "ambient": [1, 1, 1]})
    out = tmp_path / "out"
    result = run("render", "--lights", path, "--no-albedo", "--size", 48, *FAST, "--no-exr", "-o", out)
    assert result.exit_code == 0, result.output
    npz = np.load(out / "render.npz")
    assert npz["mask"].sum() > 300
    np.testing.assert_array_equal(npz["color"][npz["mask"]], 1.0)
    assert not (out / "render.exr").exists()


def test_user_mesh_under_a_point_light_follows_the_inverse_square_law(tmp_path, renderer):
    """A square of side 1 m, no texture, no UVs, no normals in the file: welded normals
    (+Z); a point light 0.8 m in front of its centre with intensity 2 gives 2 / 0.64 there."""
    path = lights(
        tmp_path, {"lights": [{"type": "point", "position": [0, 0, 0.8], "intensity": 2}], "ambient": [0] * 3}
    )
    out = tmp_path / "out"
    result = run("render", square(tmp_path), "--lights", path, "--size", 65, "--supersample", 1, "-o", out)
    assert result.exit_code == 0, result.output
    npz = np.load(out / "render.npz")
    centre = npz["color"][32, 32]
    np.testing.assert_allclose(centre, 2 / 0.8**2, rtol=1e-4)
    np.testing.assert_allclose(npz["normal"][32, 32], [0, 0, 1], atol=1e-6)
    np.testing.assert_array_equal(npz["uv"][npz["face_id"] >= 0], 0.0)  # no UVs in the file: zeros
    # the framing camera shows the whole square: it covers the middle, the corners are background
    assert npz["face_id"][32, 32] >= 0 and npz["face_id"][0, 0] == -1


def test_yaw_turns_the_camera_about_the_vertical_axis(tmp_path, renderer):
    out = tmp_path / "out"
    result = run("render", square(tmp_path), "--yaw", 40, "--size", 33, "--supersample", 1, "-o", out)
    assert result.exit_code == 0, result.output
    pose = np.array(json.loads((out / "render.json").read_text())["camera"]["pose"])
    np.testing.assert_allclose(pose[:3, 2], [np.sin(np.deg2rad(40)), 0, np.cos(np.deg2rad(40))], atol=1e-12)


def test_textured_obj_and_pbr(tmp_path, renderer):
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float) * 0.1
    tex = np.zeros((4, 4, 3), np.float32)
    tex[...] = (0.2, 0.4, 0.6)
    mesh = MeshData(
        v, [[0, 1, 2], [0, 2, 3]], uv=(v[:, :2] / 0.2 + 0.5), normals=np.tile([0, 0, 1.0], (4, 1)), texture=tex
    )
    obj = write_obj(tmp_path / "m.obj", mesh, texture_bits=16)  # 8 bits would round 0.6 to 0.597
    amb = lights(tmp_path, {"ambient": [1, 1, 1]})
    out = tmp_path / "lam"
    assert run("render", obj, "--lights", amb, "--size", 32, "--supersample", 1, "-o", out).exit_code == 0
    npz = np.load(out / "render.npz")
    np.testing.assert_allclose(npz["color"][npz["mask"]], np.tile([0.2, 0.4, 0.6], (npz["mask"].sum(), 1)), atol=1e-4)
    result = run("render", obj, "--shading", "pbr", "--size", 32, "-o", tmp_path / "pbr")
    assert result.exit_code == 0, result.output
    assert np.load(tmp_path / "pbr" / "render.npz")["color"].max() > 0


@pytest.mark.parametrize(
    "args,message",
    [
        (("--size", "8"), "--size: 8; expected 16..4096"),
        (("--size", "4000", "--supersample", "3"), "= 12000 pixels per side; at most 4096"),
        (("--supersample", "2"), "--supersample: 2; expected an odd integer"),
        (("--shading", "pbr", "--supersample", "3"), "only 1 with --shading pbr"),
        (("--identity", "nobody"), "--identity: unknown identity 'nobody'"),
        (("--expression", "grin"), "--expression: unknown expression 'grin'"),
        (("--tone", "green"), "--tone: unknown skin tone 'green'"),
        (("--subdivisions", "5"), "--subdivisions: 5; expected 0..3"),
        (("--texture-size", "4"), "--texture-size: 4"),
        (("--yaw", "nan"), "--yaw: nan"),
    ],
)
def test_bad_options_exit_2_naming_the_option(tmp_path, args, message):
    result = run("render", *args, "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "out" / "render.json").exists()


@pytest.mark.parametrize(
    "content,message",
    [
        ("{nope", "not valid JSON (line 1"),
        ("[" * 100000 + "]" * 100000, "nested too deeply"),
        ('{"lights": [{"type": "spot"}]}', 'lights[0]: expected an object with "type"'),
        ('{"lights": [{"type": "point", "position": [0, 0]}]}', "lights[0]: PointLight.position must be 3"),
        ('{"lights": [{"type": "directional", "direction": [0, 0, 0]}]}', "direction must be non-zero"),
        ('{"lights": [{"type": "point", "position": [0, 0, 1], "intensity": -1}]}', "intensity must be"),
        ('{"ambient": [1, 1]}', "ambient must be 3 finite floats"),
        ('{"light": []}', "unknown keys ['light']"),
        ('{"lights": [' + ",".join(['{"type": "point", "position": [0, 0, 1]}'] * 5) + "]}", "more than 4 PointLights"),
    ],
)
def test_bad_lights_files_exit_2_naming_the_file(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    result = run("render", "--lights", path, "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert str(path) in result.output and message in result.output


def test_lights_too_bright_for_float32_are_refused_not_written(tmp_path, renderer):
    path = lights(tmp_path, {"lights": [{"type": "directional", "direction": [0, 0, -1], "intensity": 1e300}]})
    result = run("render", square(tmp_path), "--lights", path, "--size", 16, "--supersample", 1, "-o", tmp_path / "o")
    assert result.exit_code == 2 and "overflows float32" in result.output
    assert not (tmp_path / "o" / "render.npz").exists()


def test_broken_mesh_file_exits_2(tmp_path):
    (tmp_path / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    result = run("render", tmp_path / "broken.obj", "-o", tmp_path / "out")
    assert result.exit_code == 2 and "broken.obj" in result.output and "Traceback" not in result.output
