"""The built-in A/A' exported as files with a remeshed topology, used as a user's source
(``map3d --source A.obj --source-expression A_prime.obj --target diego``), against the
built-in path (``map3d --source erik --expression smile --target diego``), issue 23 item 4.

Front render, expression region, PSNR with the ERI against B's true wrinkled expression.
``scripts/studies/remeshed_source.py`` prints every variant; here the two that bound it:

* the oracle (A's true correspondence, B's exact fit, global frames): everything the
  files' path does but A's registration -- export, read-back, A's atlas, the ERI baked
  on A's surface and resampled into B's layout, A's motion on the model -- must stay
  within 0.5 dB of the built-in path;
* the files as ``map3d`` runs them: A registered to the model by landmarks and ICP,
  starting from the model's identity space fitted to A (:mod:`eri3d.meshes.shape_fit`;
  before it, A's tangential slip of about 1 mm cost 4 dB here), displacements unrotated
  (:data:`eri3d.meshes.transfer.DEFAULT_FRAMES`).
"""

from __future__ import annotations

import pytest

from eri3d.faces.model import load_face_model
from eri3d.render.renderer import shared_renderer
from eri3d.render.scene import default_scene
from eri3d.validate.remeshed_source import export_remeshed_pair, score_remeshed_source

pytestmark = [pytest.mark.gl, pytest.mark.slow, pytest.mark.filterwarnings("ignore::UserWarning")]
SIZE, TEXTURE, LEVEL, FACES = 256, 256, 1, 20000
TOLERANCE_DB = 0.5


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    model = load_face_model()
    head, a, a_prime = export_remeshed_pair(
        model, "erik", "smile", tmp_path_factory.mktemp("src"), subdivisions=LEVEL, faces=FACES, texture_size=TEXTURE
    )
    return model, head, (a, a_prime), default_scene(SIZE), shared_renderer(SIZE, SIZE)


def _psnr(rows):
    r = {row["case"]: row for row in rows if row["region"] == "expression"}
    return r["built-in"]["psnr_eri"], r["files"]["psnr_eri"]


def test_remeshed_files_reach_the_builtin_path_when_as_fit_is_true(setup):
    model, head, paths, scene, renderer = setup
    rows, _ = score_remeshed_source(
        model, head, paths, "diego", "smile", scene, renderer, texture_size=TEXTURE, frames="global",
        b_fit="exact", a_fit="truth",
    )  # fmt: skip
    builtin, files = _psnr(rows)
    print(f"built-in {builtin:.2f} dB, files with A's true correspondence {files:.2f} dB")
    assert files >= builtin - TOLERANCE_DB


def test_remeshed_files_as_map3d_runs_them_within_half_a_db_of_the_builtin_path(setup):
    model, head, paths, scene, renderer = setup
    rows, result = score_remeshed_source(model, head, paths, "diego", "smile", scene, renderer, texture_size=TEXTURE)
    builtin, files = _psnr(rows)
    fit = result.source_registration.residual
    print(f"built-in {builtin:.2f} dB, files as map3d runs them {files:.2f} dB; A's fit {fit.rms_mm:.2f} mm RMS")
    assert files >= builtin - TOLERANCE_DB
