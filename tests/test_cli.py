"""``eri3d map2d`` end to end on small synthetic PNGs."""

import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.core.points import FeaturePoints
from eri3d.io.images import read_image, write_png
from eri3d.io.pointfiles import save_points

SIZE = 64
NAMES = tuple(f"p{i}" for i in range(9))


def face(albedo, creases):
    y, x = np.mgrid[0:SIZE, 0:SIZE] / SIZE - 0.5
    z = 6.0 * np.exp(-(x**2 + y**2) / 0.08) + (0.5 * np.sin(40 * y) * np.exp(-(x**2) / 0.02) if creases else 0)
    gy, gx = np.gradient(z)
    n = np.dstack([-gx, -gy, np.ones_like(z)])
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    shade = np.clip(n @ (np.array([0.3, 0.4, 1.0]) / np.linalg.norm([0.3, 0.4, 1.0])), 0, 1)
    return (np.asarray(albedo) * shade[..., None]).astype(np.float32)


@pytest.fixture
def inputs(tmp_path):
    g = np.linspace(12, SIZE - 13, 3)
    xy = np.array([(x, y) for y in g for x in g])
    moved = xy + np.where(np.arange(9)[:, None] == 7, (0.0, 2.0), 0.0)  # the mouth's middle moves down
    files = {
        "a": write_png(tmp_path / "A.png", face([0.8, 0.6, 0.5], False)),
        "ap": write_png(tmp_path / "A_prime.png", face([0.8, 0.6, 0.5], True)),
        "b": write_png(tmp_path / "B.png", face([0.5, 0.4, 0.35], False)),
        "pa": save_points(tmp_path / "a.json", FeaturePoints(NAMES, xy)),
        "pap": save_points(tmp_path / "ap.json", FeaturePoints(NAMES, moved)),
        "pb": save_points(tmp_path / "b.json", FeaturePoints(NAMES, xy + 1.5)),
    }
    return files


def argv(f, out, *extra):
    return [
        "map2d",
        str(f["a"]),
        str(f["ap"]),
        str(f["b"]),
        "--points-a",
        str(f["pa"]),
        "--points-a-prime",
        str(f["pap"]),
        "--points-b",
        str(f["pb"]),
        "--out",
        str(out),
        *extra,
    ]


OUTPUTS = ("B_g.png", "B_prime.png", "ERI.png", "weight.png", "B_g_points.json")


@pytest.mark.parametrize("extra", [(), ("--mode", "rgb", "--match-histograms"), ("--mode", "single", "--no-filter")])
def test_map2d_writes_all_outputs(inputs, tmp_path, extra):
    out = tmp_path / "out"
    result = CliRunner().invoke(app, argv(inputs, out, *extra))
    assert result.exit_code == 0, result.output
    assert all((out / name).is_file() for name in OUTPUTS)
    b_prime, b_g = read_image(out / "B_prime.png"), read_image(out / "B_g.png")
    assert b_prime.shape == (SIZE, SIZE, 3)
    assert np.abs(b_prime - b_g).max() > 0.02  # the creases' shading was transferred
    eri = read_image(out / "ERI.png", linear=False)
    assert abs(float(np.median(eri)) - 128 / 255) < 0.03  # most of the face unchanged: mid grey
    assert not any(p.name.endswith(".tmp") for p in out.iterdir())  # atomic writes leave no litter


def test_map2d_refuses_to_overwrite_an_input_and_writes_nothing(inputs, tmp_path):
    target = tmp_path / "B_prime.png"
    inputs["b"].rename(target)
    inputs["b"] = target
    before = target.read_bytes()
    result = CliRunner().invoke(app, argv(inputs, tmp_path))
    assert result.exit_code == 2
    assert "refusing to overwrite an input file" in result.output
    assert target.read_bytes() == before
    assert not (tmp_path / "B_g.png").exists()


def missing_image(f, t):
    f["a"] = t / "missing.png"


def too_few_points(f, t):
    f["pb"] = save_points(t / "few.json", FeaturePoints(NAMES[:3], [[5.0, 5], [40, 5], [5, 40]]))


def point_outside(f, t):
    column = np.full((9, 2), 5.0) + np.arange(9)[:, None] * (0, 9.0)  # point 7 at y = 68 > 63.5
    f["pa"] = save_points(t / "far.json", FeaturePoints(NAMES, column))


def unreadable_points(f, t):
    (t / "junk.json").write_text("{not json")
    f["pap"] = t / "junk.json"


def grey_target(f, t):
    f["b"] = write_png(t / "grey.png", np.full((SIZE, SIZE), 0.5, np.float32))


@pytest.mark.parametrize(
    "breaks,message",
    [
        (missing_image, "missing.png: image file not found"),
        (too_few_points, "few.json has 3 points but"),
        (point_outside, "far.json (points of A.png): point 7"),
        (unreadable_points, "junk.json"),
        (grey_target, "b: 1 channel(s) but a has 3"),
    ],
)
def test_bad_input_exits_with_a_one_line_message_naming_it(inputs, tmp_path, breaks, message):
    breaks(inputs, tmp_path)
    result = CliRunner().invoke(app, argv(inputs, tmp_path / "out"))
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output and len(result.output.strip().splitlines()) == 1


def test_unknown_mode_is_a_usage_error(inputs, tmp_path):
    result = CliRunner().invoke(app, argv(inputs, tmp_path / "out", "--mode", "hsv"))
    assert result.exit_code == 2 and "hsv" in result.output
