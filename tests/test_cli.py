"""``eri3d map2d`` end to end on small synthetic PNGs."""

import numpy as np
import pytest
from test_imagefile import png_header
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.core.points import FeaturePoints
from eri3d.image.mapping import MAPPING_BYTES_PER_PIXEL
from eri3d.io.assets import assets_dir
from eri3d.io.images import read_image, write_png
from eri3d.io.pointfiles import load_points, save_points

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


OUTPUTS = ("B_g.png", "B_prime.png", "ERI.png", "weight.png", "B_g_points.json", "overview.png")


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


# --- Defects found when the CLI was tried as a new user would (issue 8, Section 3) -------


def example_argv(out, *extra, points_b=None):
    ex = assets_dir() / "examples"
    return [
        "map2d",
        *(str(ex / f"{n}.png") for n in ("a", "a_prime", "b")),
        "--points-a",
        str(ex / "a.json"),
        "--points-a-prime",
        str(ex / "a_prime.json"),
        "--points-b",
        str(points_b or ex / "b.json"),
        "--out",
        str(out),
        *extra,
    ]


def chromaticity(rgb):
    return rgb / np.maximum(rgb.sum(axis=2, keepdims=True), 1e-12)


MAX_CHROMA_SHIFT = 0.03  # measured 0.011 for the default (8-bit rounding); 0.28 for the yuv reading


def test_default_map2d_keeps_b_s_colours_on_the_bundled_example(tmp_path):
    """The default mode changes B's shading, not its colour: no lit pixel of B' has a
    chromaticity (r, g, b) / (r + g + b) more than 0.03 from B_g's. The literal YUV
    reading, once the default, made dark-red and orange streaks here (creases, ear shadows)."""
    result = CliRunner().invoke(app, example_argv(tmp_path / "out"))
    assert result.exit_code == 0, result.output
    b_prime, b_g = read_image(tmp_path / "out" / "B_prime.png"), read_image(tmp_path / "out" / "B_g.png")
    lit = (b_g.sum(axis=2) > 0.03) & (b_prime.sum(axis=2) > 0.03)  # 8-bit rounding dominates below
    assert lit.sum() > 20000
    shift = np.abs(chromaticity(b_prime) - chromaticity(b_g)).max(axis=2)[lit]
    assert shift.max() < MAX_CHROMA_SHIFT, f"{(shift >= MAX_CHROMA_SHIFT).sum()} pixels changed colour"
    assert np.abs(b_prime - b_g)[lit].max() > 0.05  # and the expression's shading did change


def test_mirrored_points_of_b_give_a_warning_and_still_exit_0(tmp_path):
    pb = load_points(assets_dir() / "examples" / "b.json")
    mirrored = FeaturePoints(pb.names, np.column_stack([pb.image_size[0] - 1 - pb.xy[:, 0], pb.xy[:, 1]]))
    path = save_points(tmp_path / "b_mirrored.json", mirrored)
    result = CliRunner().invoke(app, example_argv(tmp_path / "out", points_b=path))
    assert result.exit_code == 0, result.output
    warning = [line for line in result.stderr.splitlines() if line.startswith("eri3d: warning:")]
    assert len(warning) == 1 and "mirrored" in warning[0] and "do not correspond" in warning[0]
    assert (tmp_path / "out" / "B_prime.png").is_file()
    plain = CliRunner().invoke(app, example_argv(tmp_path / "out2"))
    assert "warning" not in plain.stderr


def test_a_huge_image_is_refused_from_its_header_before_any_work(inputs, tmp_path, monkeypatch):
    """A 12000 x 12000 PNG (under Pillow's bomb limit) once ran minutes at 18.8 GB. With
    16 GB available it is refused at once, naming the file, the need and the override."""
    monkeypatch.setattr("eri3d.app.map2d_cmd.available_memory", lambda: 16 * 10**9)
    inputs["b"] = png_header(tmp_path / "huge.png", 12000, 12000)
    result = CliRunner().invoke(app, argv(inputs, tmp_path / "out"))
    assert result.exit_code == 2
    assert "huge.png: 12000x12000 image (144.0 megapixels) needs about" in result.output
    assert "16.0 GB of memory is available" in result.output and "--max-pixels 144000000" in result.output
    assert "cannot decode" not in result.output  # refused from the header, never decoded
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_inputs_are_refused_exactly_when_the_estimate_exceeds_available_memory(inputs, tmp_path, monkeypatch):
    """The refusal threshold is MAPPING_BYTES_PER_PIXEL x the largest input's pixels: just
    enough memory maps, a byte less is refused."""
    need = MAPPING_BYTES_PER_PIXEL * SIZE * SIZE
    monkeypatch.setattr("eri3d.app.map2d_cmd.available_memory", lambda: need - 1)
    refused = CliRunner().invoke(app, argv(inputs, tmp_path / "out"))
    assert refused.exit_code == 2 and "--max-pixels 4096 to try anyway" in refused.output
    monkeypatch.setattr("eri3d.app.map2d_cmd.available_memory", lambda: need)
    assert CliRunner().invoke(app, argv(inputs, tmp_path / "out")).exit_code == 0


def test_max_pixels_overrides_the_memory_check_both_ways(inputs, tmp_path, monkeypatch):
    monkeypatch.setattr("eri3d.app.map2d_cmd.available_memory", lambda: 1000)  # far too little
    result = CliRunner().invoke(app, argv(inputs, tmp_path / "out", "--max-pixels", str(SIZE * SIZE)))
    assert result.exit_code == 0, result.output
    result = CliRunner().invoke(app, argv(inputs, tmp_path / "out2", "--max-pixels", "4095"))
    assert result.exit_code == 2
    assert "A.png: 64x64 image" in result.output and "larger than --max-pixels = 4095" in result.output


@pytest.mark.parametrize("content", [b"", b"this is text, not a picture\n"])
def test_a_file_that_is_not_an_image_is_named_as_such(inputs, tmp_path, content):
    (tmp_path / "fake.png").write_bytes(content)
    inputs["ap"] = tmp_path / "fake.png"
    result = CliRunner().invoke(app, argv(inputs, tmp_path / "out"))
    assert result.exit_code == 2
    assert "fake.png:" in result.output and "not a readable image" in result.output
    assert "pip install" not in result.output and "pyav" not in result.output


def test_map2d_keeps_the_ratio_inside_the_face_by_default(inputs, tmp_path):
    """Issue 8, defect 7: on a photo the ratio outside the face (the hull of the points)
    must not streak the background: by default the ERI is 1 there; --whole-image lifts it."""
    noisy = read_image(inputs["ap"]) * np.float32(1.0)
    rng = np.random.default_rng(0)
    noisy[:6] *= rng.uniform(0.5, 1.5, noisy[:6].shape).astype(np.float32)  # texture change above the face
    inputs["ap"] = write_png(tmp_path / "A_prime_noisy.png", noisy)
    out, whole = tmp_path / "out", tmp_path / "whole"
    assert CliRunner().invoke(app, argv(inputs, out)).exit_code == 0
    assert CliRunner().invoke(app, argv(inputs, whole, "--whole-image")).exit_code == 0
    eri, eri_whole = read_image(out / "ERI.png", linear=False), read_image(whole / "ERI.png", linear=False)
    band = (slice(0, 6), slice(None))  # outside the hull of the points (y >= 12)
    assert np.abs(eri[band] - 128 / 255).max() < 1e-6  # ratio 1 exactly: mid grey
    assert np.abs(eri_whole[band] - 128 / 255).max() > 0.05
