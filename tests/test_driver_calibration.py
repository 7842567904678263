"""The learned driver calibration (issue 14, item 5): a tracker's scores -> the model's weights.

:class:`eri3d.faces.driver.DriverCalibration` is an affine map per blendshape, clipped to
[0, 1], fitted by ridge regression with mirror-shared coefficients on renders of the
built-in faces (``scripts/build/fit_driver_calibration.py``; its samples, scores and true weights,
are stored in ``tests/data/driver_calibration_samples.json.gz``). Claims tested: the fit
recovers an affine map exactly; the shipped file loads, covers every blendshape, is mirror
symmetric and is exactly what the script fits from the stored samples; applying it is
deterministic and stays in [0, 1]; a bad file is refused by name; and on *fresh* renders of
an identity left out of the fit the calibrated weights are closer to the true weights than
the raw scores.
"""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from eri3d.errors import InputError
from eri3d.faces import load_face_model, skin_albedo
from eri3d.faces.driver import (
    DriverCalibration,
    load_driver_calibration,
    mirror_name,
    weights_from_scores,
)
from eri3d.faces.presets import EXPRESSIONS
from eri3d.render import default_scene

ROOT = Path(__file__).resolve().parent.parent
NAMES = load_face_model().blendshape_names
NO_EXTRA = "the landmarks extra is not installed (pip install 'eri3d[landmarks]')"


def _fit_script():
    spec = importlib.util.spec_from_file_location(
        "fit_driver_calibration", ROOT / "scripts" / "build" / "fit_driver_calibration.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def script():
    return _fit_script()


@pytest.fixture(scope="module")
def samples(script):
    return script.read_samples(script.SAMPLES)


def test_mirror_names_swap_sides_and_keep_central_ones():
    assert mirror_name("mouthSmileLeft") == "mouthSmileRight" and mirror_name("jawRight") == "jawLeft"
    assert mirror_name("mouthLeft") == "mouthRight" and mirror_name("browInnerUp") == "browInnerUp"
    assert sorted(mirror_name(n) for n in NAMES) == sorted(NAMES)


def test_the_fit_recovers_a_mirror_symmetric_affine_map_exactly():
    rng = np.random.default_rng(3)
    index = {n: i for i, n in enumerate(NAMES)}
    perm = np.array([index[mirror_name(n)] for n in NAMES])
    a = rng.normal(size=(len(NAMES), len(NAMES))) * 0.1
    a = (a + a[perm][:, perm]) / 2  # A[m(j), m(i)] = A[j, i]: the map commutes with mirroring
    b = rng.uniform(0, 0.2, len(NAMES))
    b = (b + b[perm]) / 2
    x = rng.uniform(0, 1, size=(300, len(NAMES)))
    y = x @ a.T + b
    scores = [dict(zip(NAMES, row)) for row in x]
    cal = DriverCalibration.fit(scores, [dict(zip(NAMES, row)) for row in y], NAMES, ridge=0.0)
    np.testing.assert_allclose(cal.coefficients[:, :-1], a, atol=1e-9)
    np.testing.assert_allclose(cal.coefficients[:, -1], b, atol=1e-9)
    again = DriverCalibration.from_dict(json.loads(json.dumps(cal.to_dict(digits=12))))
    assert again.outputs == cal.outputs and np.allclose(again.coefficients, cal.coefficients, atol=1e-11)


def test_the_shipped_calibration_covers_every_blendshape_and_is_mirror_symmetric():
    cal = load_driver_calibration(names=NAMES)
    assert set(cal.outputs) == set(NAMES) and cal.inputs == NAMES
    assert cal.meta["fit_version"] >= 1 and isinstance(cal.meta["seed"], int)
    assert len(cal.meta["training"]["identities"]) == 7 and cal.meta["training"]["samples"] > 500
    row = {n: r for n, r in zip(cal.outputs, cal.coefficients)}
    col = {n: i for i, n in enumerate(cal.inputs)}
    perm = [col[mirror_name(n)] for n in cal.inputs]
    for name in NAMES:
        mirrored = row[mirror_name(name)]
        np.testing.assert_allclose(row[name][:-1], mirrored[:-1][perm], atol=2e-6, err_msg=name)
        assert abs(row[name][-1] - mirrored[-1]) <= 2e-6


def test_the_shipped_calibration_is_what_the_script_fits_from_the_stored_samples(script, samples):
    shipped = json.loads((ROOT / "assets" / "driver_calibration.json").read_text())
    refit = script.fit_excluding(samples, None).to_dict()
    assert refit["coefficients"] == shipped["coefficients"]
    assert refit["ridge"] == shipped["ridge"] and refit["training"] == shipped["training"]


def test_applying_it_is_deterministic_and_stays_in_0_1():
    cal = load_driver_calibration()
    rng = np.random.default_rng(0)
    cases = [{}, dict.fromkeys(NAMES, 1.0), dict.fromkeys(NAMES, 0.0)]
    cases += [dict(zip(NAMES, rng.uniform(0, 1, len(NAMES)))) for _ in range(50)]
    for scores in cases:
        w = cal.apply(scores)
        assert w == cal.apply(dict(scores)) and list(w) == list(cal.outputs)
        assert all(0.0 <= v <= 1.0 for v in w.values())
        driven = weights_from_scores(scores, NAMES, calibration=cal)
        assert driven == {n: v for n, v in w.items() if v > 0}
    assert weights_from_scores(cases[4], NAMES, calibration=cal, floor=0.2) == {
        n: v for n, v in cal.apply(cases[4]).items() if v >= 0.2
    }


def test_a_calibration_and_a_neutral_reference_are_one_or_the_other():
    with pytest.raises(InputError, match="give neutral or calibration"):
        weights_from_scores({}, NAMES, neutral={}, calibration=load_driver_calibration())


@pytest.mark.parametrize(
    "content, needle",
    [
        ("{not json", "not a JSON driver calibration"),
        ("[" * 100000 + "]" * 100000, "not a JSON driver calibration"),
        ("[1, 2]", "document: a list, not a JSON object"),
        ('{"format": "something", "version": 1}', "format/version: 'something' version 1"),
        ('{"format": "eri3d-driver-calibration", "version": 1, "inputs": [], "coefficients": {}}', "inputs: missing"),
        (
            '{"format": "eri3d-driver-calibration", "version": 1, "inputs": ["jawOpen"], '
            '"coefficients": {"jawOpen": {"bias": "x", "scores": {}}}}',
            "coefficients['jawOpen']: expected {'bias': number",
        ),
        (
            '{"format": "eri3d-driver-calibration", "version": 1, "inputs": ["jawOpen"], '
            '"coefficients": {"jawOpen": {"bias": 0, "scores": {"earWiggle": 1}}}}',
            "coefficients['jawOpen']['earWiggle']: 1 (unknown input",
        ),
        (
            '{"format": "eri3d-driver-calibration", "version": 1, "inputs": ["jawOpen"], '
            '"coefficients": {"jawOpen": {"bias": 0, "scores": {"jawOpen": 1}}}}',
            "no coefficients for browDownLeft",
        ),
    ],
)
def test_a_bad_calibration_file_is_refused_by_name(tmp_path, content, needle):
    path = tmp_path / "cal.json"
    path.write_text(content)
    with pytest.raises(InputError) as info:
        load_driver_calibration(path, names=NAMES)
    assert str(path) in str(info.value) and needle in str(info.value), str(info.value)
    with pytest.raises(InputError, match="cannot read"):
        load_driver_calibration(tmp_path / "missing.json")


HELD_OUT = "erik"
PHOTO_EXPRESSIONS = ("smile", "sad", "frown", "raised_eyebrows", "surprise")


@pytest.mark.slow
def test_on_an_identity_left_out_of_the_fit_calibrated_weights_are_closer_to_the_truth(script, samples, renderer):
    """Fit on the six other identities' stored samples; fresh 256 px renders of erik
    (demo scene, wrinkles on) at five presets. Measured: mean L1 weight error over the 52
    names 4.33 raw -> 2.24 calibrated (frown alone gets no better, 4.25 -> 4.40); the
    margin asked is half the measured gap."""
    pytest.importorskip("mediapipe", reason=NO_EXTRA)
    from eri3d.io.detect import FaceLandmarker

    cal = script.fit_excluding(samples, HELD_OUT)
    assert HELD_OUT not in cal.meta["training"]["identities"]
    model = load_face_model()
    scene = default_scene(256)
    albedo = skin_albedo(model.identity_tone(HELD_OUT), size=512, model=model)
    raw, calibrated = [], []
    with FaceLandmarker() as landmarker:
        for e in PHOTO_EXPRESSIONS:
            photo = scene.render(renderer, model.mesh(HELD_OUT, e, subdivisions=2, albedo=albedo)).linear
            s = landmarker.detect(photo).blendshapes
            truth = EXPRESSIONS[e]
            raw.append(script.weight_error(weights_from_scores(s, NAMES), truth, NAMES))
            calibrated.append(script.weight_error(weights_from_scores(s, NAMES, calibration=cal), truth, NAMES))
    raw, calibrated = np.mean(raw), np.mean(calibrated)
    assert calibrated < raw - 1.0, (raw, calibrated)
