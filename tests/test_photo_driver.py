"""Driven by a photo (issue 14, item 5): ``eri3d animate --from-photo``.

The pure driver (scores -> weights, :mod:`eri3d.faces.driver`) is tested exactly; the
command is tested end to end on a "photo" that is a render of a built-in person with a
known expression, so what it must read is known: a smile must come out as a smile, the
wrinkle ratio it writes must be the composition of the target's maps at the weights it
reports, and the creases must bring the render closer to the wrinkled mesh at those
weights than geometry alone. Tests that run the detector need the ``landmarks`` extra
and are skipped, with the reason, without it.
"""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.errors import InputError
from eri3d.faces import load_face_model, skin_albedo
from eri3d.faces.driver import weights_from_scores
from eri3d.io.images import write_png
from eri3d.io.meshfiles import MeshData, read_mesh, write_obj
from eri3d.render import default_scene
from eri3d.texture.wrinklemaps import bake_wrinkle_maps, compose

NO_EXTRA = "the landmarks extra is not installed (pip install 'eri3d[landmarks]')"
NAMES = load_face_model().blendshape_names


# --- the driver: scores -> weights ---------------------------------------------------------


def test_raw_scores_are_the_weights_with_neutral_and_unknown_names_dropped():
    scores = {"_neutral": 0.9, "mouthSmileLeft": 0.8, "JawOpen": 0.25, "earWiggle": 0.7, "browInnerUp": 0.0}
    assert weights_from_scores(scores, NAMES) == {"jawOpen": 0.25, "mouthSmileLeft": 0.8}
    assert list(weights_from_scores(scores, NAMES)) == [n for n in NAMES if n in ("jawOpen", "mouthSmileLeft")]


def test_neutral_reference_maps_the_neutral_photo_to_zero_and_keeps_one_at_one():
    neutral = {"eyeSquintLeft": 0.6, "browInnerUp": 0.3, "mouthSmileLeft": 0.05}
    assert weights_from_scores(neutral, NAMES, neutral=neutral) == {}
    w = weights_from_scores({"eyeSquintLeft": 0.8, "browInnerUp": 1.0, "mouthSmileLeft": 0.05}, NAMES, neutral=neutral)
    assert w == {"eyeSquintLeft": pytest.approx(0.5, abs=1e-12), "browInnerUp": 1.0}
    # below the resting score is no negative weight
    assert weights_from_scores({"eyeSquintLeft": 0.2}, NAMES, neutral=neutral) == {}


def test_floor_drops_small_weights_only():
    scores = {"mouthSmileLeft": 0.8, "eyeLookDownLeft": 0.09, "eyeSquintLeft": 0.1}
    assert weights_from_scores(scores, NAMES, floor=0.1) == {"eyeSquintLeft": 0.1, "mouthSmileLeft": 0.8}


@pytest.mark.parametrize(
    "scores, kwargs, needle",
    [
        ([0.5], {}, "scores: list; expected a mapping"),
        ({"jawOpen": "wide"}, {}, "scores['jawOpen']: 'wide'"),
        ({"jawOpen": 1.5}, {}, "scores['jawOpen']: 1.5; expected a score in [0, 1]"),
        ({"jawOpen": float("nan")}, {}, "scores['jawOpen']: nan"),
        ({"jawOpen": True}, {}, "expected a number"),
        ({"jawOpen": 0.5}, {"neutral": {"jawOpen": -0.2}}, "neutral['jawOpen']: -0.2"),
        ({"jawOpen": 0.5}, {"floor": 1.0}, "floor: 1.0; expected a number in [0, 1)"),
    ],
)
def test_bad_scores_are_named(scores, kwargs, needle):
    with pytest.raises(InputError) as info:
        weights_from_scores(scores, NAMES, **kwargs)
    assert needle in str(info.value)


# --- the command ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def photos(tmp_path_factory, renderer):
    """erik smiling and at rest, rendered like the demo's photos (256 px, wrinkles on)."""
    model = load_face_model()
    folder = tmp_path_factory.mktemp("photos")
    scene = default_scene(256)
    albedo = skin_albedo(model.identity_tone("erik"), size=512, model=model)
    paths = {}
    for e in ("smile", "neutral"):
        image = scene.render(renderer, model.mesh("erik", e, subdivisions=2, albedo=albedo)).linear
        paths[e] = write_png(folder / f"erik_{e}.png", image)
    return paths


def _run(*args):
    return CliRunner().invoke(app, ["animate", *map(str, args)])


SMALL = ("--size", 128, "--texture-size", 256, "--subdivisions", 1)


@pytest.mark.slow
def test_a_smiling_photo_puts_a_smile_with_its_creases_on_a_builtin_face(tmp_path, photos):
    pytest.importorskip("mediapipe", reason=NO_EXTRA)
    out = tmp_path / "out"
    before = photos["smile"].read_bytes()
    result = _run(
        "--from-photo", photos["smile"], "--neutral", photos["neutral"], "--target", "diego", *SMALL, "-o", out
    )
    assert result.exit_code == 0, result.output
    assert photos["smile"].read_bytes() == before  # the input is never touched
    expected = {"detection.png", "weights.json", "renders.png", "texture.png", "texture_linear.npz", "eri.png"}
    expected |= {"eri.npz", "B_prime.obj", "B_prime.mtl", "B_prime.png", "B_prime.glb", "scores.json"}
    assert {p.name for p in out.iterdir()} == expected
    w = json.loads((out / "weights.json").read_text())["weights"]
    # what the photo shows: both mouth corners smiling (the preset's 0.85; MediaPipe read 0.85-0.86)
    assert w["mouthSmileLeft"] > 0.6 and w["mouthSmileRight"] > 0.6
    # and no frown or open jaw beyond the tracker's noise (browDown read 0.012-0.015 here)
    assert all(v < 0.05 for k, v in w.items() if k.startswith(("browDown", "mouthFrown", "jawOpen"))), w
    # the ratio written is the composition of diego's maps at the weights reported
    model = load_face_model()
    maps = bake_wrinkle_maps(model, "diego", size=256, subdivisions=1)
    saved = np.load(out / "eri.npz")
    np.testing.assert_allclose(saved["ratio"], compose(maps, w), rtol=0, atol=1e-6)
    assert np.array_equal(saved["valid"], maps.valid & saved["valid"])
    doc = json.loads((out / "scores.json").read_text())
    front = next(r for r in doc["psnr_db_srgb"] if r["view"] == "front")
    assert front["psnr_maps_region"] > front["psnr_geometry_region"] + 1.0, front
    assert read_mesh(out / "B_prime.glb").texture.shape == (256, 256, 3)


@pytest.mark.slow
@pytest.mark.parametrize("landmarks", ["file", "auto"])
def test_a_photo_drives_a_registered_user_mesh(tmp_path, photos, landmarks):
    pytest.importorskip("mediapipe", reason=NO_EXTRA)
    model = load_face_model()
    a = model.mesh("diego", "neutral", subdivisions=0)
    mesh_path = write_obj(tmp_path / "in" / "head.obj", MeshData(1000 * a.vertices, a.faces, uv=a.uv))
    marks = tmp_path / "in" / "head.json"
    marks.write_text(json.dumps([int(i) for i in model.landmark_indices]))
    out = tmp_path / "out"
    how = marks if landmarks == "file" else "auto"
    args = ("--from-photo", photos["smile"], "--target", mesh_path, "--landmarks", how, "--source", "diego")
    result = _run(*args, *SMALL[:4], "--subdivisions", 0, "-o", out)
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "scores.json").read_text())
    assert doc["maps"]["identity"] == "diego" and doc["registration"]["rms_mm"] < 1.5
    if landmarks == "auto":  # found on a render of the mesh, written to inspect and correct
        assert doc["landmarks"]["file"] == "landmarks_auto.json" and doc["landmarks"]["kept"] >= 40
        assert (out / "landmarks_auto.png").is_file()
        return
    # the mesh has the model's own UVs: the ratio resampled into them is the model-layout one
    w = doc["weights"]
    maps = bake_wrinkle_maps(model, "diego", size=256, subdivisions=0)
    saved = np.load(out / "eri.npz")
    both = saved["valid"] & maps.valid
    assert both.mean() > 0.3
    err = np.abs(np.log(saved["ratio"][both]) - np.log(compose(maps, w)[both]))
    assert np.median(err) < 1e-3 and np.percentile(err, 99) < 0.05, (np.median(err), np.percentile(err, 99))
    creased = saved["ratio"][both] < 0.95  # creases arrived: as many as in the model's layout
    assert creased.sum() > 50 and abs(creased.mean() / (compose(maps, w)[both] < 0.95).mean() - 1) < 0.2
    assert read_mesh(out / "B_prime.glb").texture.shape == (256, 256, 3)


def test_a_photo_without_a_face_is_refused_by_name(tmp_path):
    pytest.importorskip("mediapipe", reason=NO_EXTRA)
    grey = write_png(tmp_path / "wall.png", np.full((96, 96, 3), 0.3, np.float32))
    result = _run("--from-photo", grey, "-o", tmp_path / "out")
    assert result.exit_code == 2
    assert f"--from-photo: {grey}: no face detected" in result.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args, needle",
    [
        ((), "give a TRACK.csv or --from-photo PHOTO"),
        (("track.csv", "--from-photo", "a.png"), "give a TRACK.csv or --from-photo PHOTO"),
        (("track.csv", "--neutral", "n.png"), "--neutral: only with --from-photo"),
        (("track.csv", "--landmarks", "m.json"), "--landmarks: only with --from-photo"),
        (("track.csv", "--driver", "raw"), "--driver: only with --from-photo"),
    ],
)
def test_track_and_photo_options_are_checked(args, needle):
    result = _run(*args)
    assert result.exit_code == 2 and needle in result.output, result.output


def test_photo_targets_are_checked_before_any_work(tmp_path):
    photo = write_png(tmp_path / "p.png", np.zeros((8, 8, 3), np.float32))
    cases = [
        (("--target", "nobody"), "--target: unknown identity 'nobody'"),
        (("--target", str(tmp_path / "m.obj")), "--landmarks: a mesh --target"),
        (("--landmarks", "m.json"), "--landmarks: only for a mesh --target"),
        (("--source", "nobody"), "--source: unknown identity 'nobody'"),
        (("--mode", "sum"), "--mode: 'sum'"),
        (("--floor", "1"), "--floor: 1.0; expected a weight in [0, 1)"),
        (("--driver", "magic"), "--driver: 'magic'; expected one of raw, neutral, calibrated"),
        (("--driver", "neutral"), "--driver neutral: needs --neutral PHOTO"),
        (("--driver", "calibrated", "--neutral", str(photo)), "--neutral: only with --driver neutral"),
        (("--driver", "raw", "--calibration", "c.json"), "--calibration: only with --driver calibrated"),
    ]
    for extra, needle in cases:
        result = _run("--from-photo", photo, *extra, "-o", tmp_path / "out")
        assert result.exit_code == 2 and needle in result.output, (extra, result.output)


def test_the_default_driver_is_the_shipped_calibration_and_is_recorded(photos):
    """The default ``--driver`` maps the scores with the shipped calibration: on erik's
    smile (a face the calibration was fitted on: a check of the wiring, not a held-out
    measurement, which is tests/test_driver_calibration.py's) it reads the cheek raise
    MediaPipe never reports, which the raw driver leaves at 0."""
    pytest.importorskip("mediapipe", reason=NO_EXTRA)
    from eri3d.app.from_photo import read_photo_expression
    from eri3d.faces.driver import DEFAULT_DRIVER, load_driver_calibration

    model = load_face_model()
    expr = read_photo_expression(photos["smile"], None, model)
    assert expr.driver["name"] == DEFAULT_DRIVER == "calibrated" and expr.driver["calibration"]["fit_version"] >= 1
    assert expr.weights == weights_from_scores(expr.scores, NAMES, calibration=load_driver_calibration())
    assert expr.weights["cheekSquintLeft"] > 0.3 and expr.weights["mouthSmileLeft"] > 0.6
    raw = read_photo_expression(photos["smile"], None, model, driver="raw")
    assert raw.driver["name"] == "raw" and raw.weights == weights_from_scores(raw.scores, NAMES)
    assert raw.weights.get("cheekSquintLeft", 0.0) < 0.05
    with pytest.raises(InputError, match="--driver neutral: needs --neutral"):
        read_photo_expression(photos["smile"], None, model, driver="neutral")
