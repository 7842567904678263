"""Feature-point files: the eri3d JSON format, iBUG .pts, and clear errors for bad points."""

import json

import numpy as np
import pytest

from eri3d.core.points import FeaturePoints, check_matching, check_points
from eri3d.errors import InputError
from eri3d.io.pointfiles import load_points, save_points

SHAPE = (100, 120, 3)  # H, W, C


def _points(n=5, seed=0, names=None):
    xy = np.random.default_rng(seed).uniform(5, 95, (n, 2))
    return FeaturePoints(tuple(names or (f"p{i}" for i in range(n))), xy)


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def _pts_text(xy, n=None):
    body = "\n".join(f"{x} {y}" for x, y in xy)
    return f"version: 1\nn_points:  {len(xy) if n is None else n}\n{{\n{body}\n}}\n"


def test_json_round_trip_is_exact(tmp_path):
    points = FeaturePoints(("a", "b", "c"), np.array([[0.1, 1 / 3], [119.5, -0.5], [np.pi, 42.0]]))
    path = save_points(tmp_path / "out" / "p.json", points, image_size=(120, 100))
    loaded = load_points(path)
    assert loaded.names == points.names
    np.testing.assert_array_equal(loaded.xy, points.xy)  # bit-exact, not approximately
    assert loaded.image_size == (120, 100)
    doc = json.loads(path.read_text())
    assert doc["format"] == "eri3d-points" and doc["version"] == 1 and doc["image_size"] == [120, 100]
    assert doc["points"][0] == {"name": "a", "x": 0.1, "y": 1 / 3}
    assert [p.name for p in path.parent.iterdir()] == ["p.json"]  # no temporary file left behind


def test_save_points_never_overwrites_a_protected_input(tmp_path):
    path = save_points(tmp_path / "p.json", _points())
    with pytest.raises(InputError, match="refusing to overwrite an input file"):
        save_points(path, _points(seed=1), protect=[path])
    assert load_points(path) == _points()


def test_ibug_pts_file_parses_to_zero_based_coordinates(tmp_path):
    xy = np.column_stack([np.arange(1, 69) * 1.5, np.arange(1, 69) + 0.25])
    points = load_points(_write(tmp_path, "face.pts", _pts_text(xy)))
    np.testing.assert_array_equal(points.xy, xy - 1.0)  # 1-based (Matlab) -> pixel centres at 0
    assert len(points) == 68 and len(set(points.names)) == 68
    assert points.names[0] == "jaw_01" and points.names[16] == "jaw_17"
    assert points.names[36] == "right_eye_1" and points.names[-1] == "inner_lip_8"


def test_pts_with_other_counts_gets_numbered_names(tmp_path):
    points = load_points(_write(tmp_path, "few.pts", _pts_text([[1, 2], [3, 4], [5, 9]])))
    assert points.names == ("pt_001", "pt_002", "pt_003")
    np.testing.assert_array_equal(points.xy, [[0, 1], [2, 3], [4, 8]])
    crlf = tmp_path / "crlf.pts"  # Windows line endings, no final newline
    crlf.write_bytes(b"version: 1\r\nn_points: 3\r\n{\r\n1 2\r\n3 4\r\n5 9\r\n}")
    assert load_points(crlf) == points


@pytest.mark.parametrize(
    "filename, text, message",
    [
        ("bad.json", '{"format": "eri3d-points", "version": 1, "points": [', "not valid JSON (line 1"),
        ("bad.json", '{"format": "other", "points": []}', 'expected a JSON object with "format": "eri3d-points"'),
        ("bad.json", '{"format": "eri3d-points", "version": 2, "points": []}', "version 2 is not supported"),
        (
            "bad.json",
            '{"format": "eri3d-points", "version": 1, "points": [{"name": "a", "x": 1}]}',
            'points[0] must be an object with "name", "x" and "y"',
        ),
        (
            "bad.json",
            '{"format": "eri3d-points", "version": 1, "points": [{"name": "a", "x": 1, "y": "2"}]}',
            "points[0] ('a') has x=1, y='2'; expected numbers",
        ),
        (
            "bad.json",
            '{"format": "eri3d-points", "version": 1, "points": '
            '[{"name": "a", "x": 1, "y": 2}, {"name": "a", "x": 3, "y": 4}]}',
            "points[1] repeats the name 'a'",
        ),
        (
            "bad.json",
            '{"format": "eri3d-points", "version": 1, "points": [{"name": "a", "x": NaN, "y": 2}]}',
            "point 0 ('a') is [nan, 2.0]; coordinates must be finite",
        ),
        (
            "bad.json",
            '{"format": "eri3d-points", "version": 1, "image_size": [0, 5], "points": []}',
            "image_size: [0, 5]; expected [W, H]",
        ),
        ("bad.pts", _pts_text([[1, 2], [3, 4]], n=68), "header says n_points: 68 but the file has 2 point lines"),
        ("bad.pts", "version: 1\n{\n1 2\n}\n", "not a .pts file"),
        ("bad.pts", _pts_text([[1, 2], [3, 4]]).replace("3 4", "3 x"), "point line 2 is '3 x'; expected two numbers"),
        ("bad.pts", _pts_text([[1, 2], [3, "inf"]]), "point 1 ('pt_002') is [2.0, inf]"),
        ("bad.txt", "", "unknown points file type '.txt'"),
    ],
)
def test_malformed_files_give_errors_naming_the_file(tmp_path, filename, text, message):
    path = _write(tmp_path, filename, text)
    with pytest.raises(InputError) as info:
        load_points(path)
    assert str(info.value).startswith(f"{path}: ")
    assert message in str(info.value)


def test_missing_and_unreadable_files_give_errors_naming_the_file(tmp_path):
    with pytest.raises(InputError, match=r"nope\.json: points file not found"):
        load_points(tmp_path / "nope.json")
    binary = tmp_path / "binary.pts"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match=r"binary\.pts: cannot read points file \(UnicodeDecodeError"):
        load_points(binary)


def test_valid_points_pass_the_check():
    check_points(_points(), SHAPE, name="A.json")  # raises nothing
    corners = FeaturePoints(("a", "b", "c"), np.array([[-0.5, -0.5], [119.5, -0.5], [119.5, 99.5]]))
    check_points(corners, SHAPE[:2], name="corners")  # the pixel extent's corners are inside


@pytest.mark.parametrize(
    "xy, size, message",
    [
        ([[1, 2], [np.nan, 3], [5, 9]], None, "A.json: point 1 ('p1') is [nan, 3.0]; coordinates must be finite"),
        ([[1, 2], [3, np.inf], [5, 9]], None, "point 1 ('p1') is [3.0, inf]"),
        ([[1, 2], [120.0, 3], [5, 9]], None, "A.json: point 1 ('p1') at [120.0, 3.0] is outside the 120x100 image"),
        ([[1, 2], [3, -0.6], [5, 9]], None, "valid x is in [-0.5, 119.5], y in [-0.5, 99.5]"),
        ([[1, 2], [5, 9], [1, 2.0001]], None, "A.json: points 0 ('p0') and 2 ('p2') coincide at [1.0, 2.0]"),
        ([[1, 1], [2, 2], [3, 3], [50, 50.0]], None, "A.json: the 4 points are degenerate"),
        ([[1, 2], [5, 9]], None, "the 2 points are degenerate (fewer than 3"),
        ([[1, 2], [3, 4], [5, 9]], (64, 64), "A.json: points were marked on a 64x64 image but the image is 120x100"),
    ],
)
def test_bad_points_give_errors_naming_the_set(xy, size, message):
    xy = np.array(xy, dtype=np.float64)
    points = FeaturePoints(tuple(f"p{i}" for i in range(len(xy))), xy, image_size=size)
    with pytest.raises(InputError) as info:
        check_points(points, SHAPE, name="A.json")
    assert message in str(info.value)


def test_matching_sets_pass_and_mismatched_sets_name_both():
    a, b = _points(seed=1), _points(seed=2)
    check_matching(("A.json", a), ("A'.json", b), ("B.json", _points(seed=3)))  # raises nothing
    with pytest.raises(InputError, match=r"B\.json has 4 points but A\.json has 5"):
        check_matching(("A.json", a), ("B.json", _points(n=4)))
    renamed = FeaturePoints(("p0", "p1", "nose", "p3", "p4"), b.xy)
    with pytest.raises(InputError, match=r"B\.json and A\.json have different names: point 2 is 'nose'"):
        check_matching(("A.json", a), ("B.json", renamed))
    shuffled = FeaturePoints(("p1", "p0", "p2", "p3", "p4"), b.xy)
    with pytest.raises(InputError, match="the same names in a different order"):
        check_matching(("A.json", a), ("B.json", shuffled))


def test_feature_points_reject_bad_construction():
    with pytest.raises(InputError, match=r"FeaturePoints.xy: shape \(3,\)"):
        FeaturePoints(("a", "b", "c"), np.zeros(3))
    with pytest.raises(InputError, match="FeaturePoints.names: expected 2 non-empty strings"):
        FeaturePoints(("a",), np.zeros((2, 2)))
    with pytest.raises(InputError, match=r"\['a'\] used more than once"):
        FeaturePoints(("a", "a"), np.zeros((2, 2)))
    points = _points()
    with pytest.raises(ValueError):
        points.xy[0, 0] = 3.0  # read-only: a loaded point set cannot be changed behind its back


@pytest.mark.parametrize(
    "suffix, content, needle",
    [
        (".json", "[" * 100000 + "]" * 100000, "JSON nested too deeply; not an eri3d landmarks file"),
        (".json", "{nope", "not valid JSON (line 1"),
        (".obj", "[]", "unknown landmarks file type '.obj'; expected .json or .txt"),
    ],
)
def test_bad_mesh_landmark_files_are_named(tmp_path, suffix, content, needle):
    from eri3d.io.pointfiles import load_mesh_landmarks

    path = tmp_path / f"marks{suffix}"
    path.write_text(content)
    with pytest.raises(InputError) as info:
        load_mesh_landmarks(path)
    assert str(path) in str(info.value) and needle in str(info.value)
