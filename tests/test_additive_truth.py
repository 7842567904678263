"""Ground truth on real shapes (issue 23, item 4): ICT FaceKit people, whose expressions are
additive deltas, so B's true expression is B + the delta that moves A.

Runs the study's core (:func:`eri3d.validate.additive_truth.score_additive_pair`, what
``scripts/studies/ict_groundtruth.py`` runs on the kit) on the kit's pieces in tests/data/ict at
a tiny size: the kit's mean head as A, a sampled person as B, the kit's own smile.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from eri3d.errors import InputError
from eri3d.faces.model import load_face_model
from eri3d.faces.presets import EXPRESSIONS
from eri3d.io.meshfiles import read_mesh
from eri3d.render.renderer import shared_renderer
from eri3d.render.scene import default_scene
from eri3d.validate.additive_truth import METHODS, additive_delta, score_additive_pair, with_positions

ICT = Path(__file__).parent / "data" / "ict"
FACE_VERTICES = 9409  # the kit's v lines 0-9408 are the face (its README)
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def people(tmp_path_factory):
    out = tmp_path_factory.mktemp("ict")
    (out / "generic_neutral_mesh.obj").write_bytes(gzip.decompress((ICT / "generic_neutral_mesh.obj.gz").read_bytes()))
    (out / "ICTFaceModelMaterial.mtl").write_bytes((ICT / "ICTFaceModelMaterial.mtl").read_bytes())
    a = read_mesh(out / "generic_neutral_mesh.obj")
    b = with_positions(a, np.load(ICT / "person_0003.npz")["vertices"].astype(np.float64))
    return a, b


def test_additive_delta_reads_the_kits_split_shapes():
    e = np.load(ICT / "expressions.npz")
    names, deltas = e["names"], e["deltas_10um"] / 1000.0
    d = additive_delta(names, deltas, {"browInnerUp": 0.5, "mouthSmileLeft": 1.0})
    idx = {str(n): i for i, n in enumerate(names)}
    want = 0.5 * (deltas[idx["browInnerUp_L"]] + deltas[idx["browInnerUp_R"]]) + deltas[idx["mouthSmile_L"]]
    np.testing.assert_allclose(d, want, atol=1e-12)
    with pytest.raises(InputError, match="no shape for mouthFrownLeft"):
        additive_delta(names, deltas, {"mouthFrownLeft": 0.5})


@pytest.mark.gl
@pytest.mark.slow
def test_ground_truth_study_runs_on_the_kits_pieces(people):
    a, b = people
    e = np.load(ICT / "expressions.npz")
    delta = additive_delta(e["names"], e["deltas_10um"] / 1000.0, EXPRESSIONS["smile"])
    face = np.zeros(a.n_file_vertices, bool)
    face[:FACE_VERTICES] = True
    model = load_face_model()
    size = 96
    scores = score_additive_pair(
        model,
        a,
        b,
        delta,
        json.loads((ICT / "landmarks68.json").read_text()),
        default_scene(size),
        shared_renderer(size, size),
        case="smile",
        threshold=0.05,
        face_vertices=face,
        methods=("image", "none", "direct"),
        texture_size=64,
        subdivisions=1,
    )
    rows = {(r["method"], r["region"]): r for r in scores.rows}
    assert {m for m, _ in rows} == {METHODS[k] for k in ("image", "none", "direct")}
    region = rows[METHODS["none"], "expression"]
    assert 100 < region["pixels"] < rows[METHODS["none"], "face"]["pixels"]
    image, none = rows[METHODS["image"], "expression"], rows[METHODS["none"], "expression"]
    print(image, none, sep="\n")
    assert image["psnr_eri"] > image["psnr_geometric"]  # image space: the ERI brings B_g closer (+0.35 dB here)
    # on B's neutral geometry the smooth delta's shading change is small next to the motion (about 0 dB), but there
    assert np.abs(scores.images["none_eri"] - scores.images["none_geometric"]).max() > 0.02
    assert abs(none["psnr_eri"] - none["psnr_geometric"]) < 0.5
    ceiling = rows[METHODS["direct"], "expression"]
    assert ceiling["psnr_eri"] > 60 and ceiling["ssim_eri"] > 0.999  # B + the delta is the truth
    assert set(scores.images) >= {"A", "A_prime", "B", "truth", "image_eri", "none_eri"}
