"""Users' own meshes (issue 10, items 2-5), small settings.

* UVs where there are none: overlaps are found with the one rasteriser; a mesh stripped of
  UVs (vertex colours in a PLY file) or with overlapping UVs gets an xatlas atlas and its
  colour re-baked; renders match the original's; xatlas's seam copies carry one normal.
* Registration: a known rigid + scale transform of a built-in head is recovered to well
  under 1 mm; another identity and a remeshed head fit under the stated bounds; bad
  landmarks and a mesh that is no head raise clear errors.
* Carrying an expression: onto the template itself it is exact; onto a remeshed head
  (a topology no model vertex lines up with, xatlas UVs) the result is scored against the
  remeshed true expression next to the same mapping on the original topology.
"""

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from eri3d.core.metrics import masked_psnr
from eri3d.core.raster import coverage_count
from eri3d.errors import FitError, InputError
from eri3d.faces import load_face_model, skin_albedo
from eri3d.geometry import TexturedMesh
from eri3d.io.meshfiles import MeshData, read_mesh, welded_normals, write_obj, write_ply
from eri3d.meshes import (
    layout_problem,
    map_to_user_mesh,
    prepare_user_mesh,
    register_to_model,
    similarity_from_points,
    transfer_expression,
    uv_overlap,
)
from eri3d.meshes._sampling import sample_bilinear
from eri3d.meshes.register import MAX_P95_MM, MAX_RMS_MM
from eri3d.render import default_scene

pytestmark = pytest.mark.slow

TEX = 256
ROT = Rotation.from_euler("xyz", [12.0, -30.0, 7.0], degrees=True).as_matrix()


@pytest.fixture(scope="module")
def model():
    return load_face_model()


@pytest.fixture(scope="module")
def head(model):
    albedo = skin_albedo(model.identity_tone("diego"), seed=1, size=TEX, model=model)
    return model.mesh("diego", "neutral", subdivisions=0, albedo=albedo)


def _moved(mesh: TexturedMesh, scale=1100.0, shift=(30.0, -20.0, 500.0)) -> TexturedMesh:
    """The mesh in millimetres times 1.1, turned and shifted: a user's frame."""
    return TexturedMesh(scale * mesh.vertices @ ROT.T + shift, mesh.faces, mesh.uv, mesh.normals @ ROT.T)


# --- item 2: UVs where there are none ------------------------------------------------------


def test_coverage_count_counts_overlaps_but_not_shared_edges():
    square = np.array([[[0, 0], [8, 0], [8, 8]], [[0, 0], [8, 8], [0, 8]]], float)  # two halves of a square
    assert coverage_count(square, (10, 10)).max() == 1
    stacked = np.concatenate([square, square[:1]])  # a third triangle over the first
    counts = coverage_count(stacked, (10, 10))
    assert counts.max() == 2 and (counts == 2).sum() == (coverage_count(square[:1], (10, 10)) == 1).sum()


def test_layout_problems_are_named(model, head):
    assert layout_problem(head.uv, head.faces, TEX) is None and uv_overlap(head.uv, head.faces, TEX) == 0.0
    assert layout_problem(None, head.faces, TEX) == "no UVs"
    folded = head.uv.copy()
    folded[:, 0] = 0.5 + np.abs(folded[:, 0] - 0.5)
    assert layout_problem(folded, head.faces, TEX).startswith("overlapping UVs")
    assert layout_problem(head.uv + [1.0, 0.0], head.faces, TEX) is None  # UDIM tile 1002: usable
    assert layout_problem(head.uv + [-1.0, 0.0], head.faces, TEX).startswith("UVs outside the UDIM tiles")
    assert layout_problem(head.uv + [0.5, 0.0], head.faces, TEX).startswith("UVs straddle tile borders")
    with pytest.raises(InputError, match="overlapping UVs"):
        prepare_user_mesh(MeshData(head.vertices, head.faces, uv=folded), TEX, unwrap="never")


def test_stripped_uv_mesh_through_ply_gets_an_atlas_and_its_colours(tmp_path, head, renderer):
    colours = sample_bilinear(head.texture, head.uv).astype(np.float32)
    path = write_ply(tmp_path / "head.ply", MeshData(head.vertices, head.faces, vertex_colors=colours))
    data = read_mesh(path)
    assert data.uv is None and data.vertex_colors is not None
    user = prepare_user_mesh(data, TEX)
    assert user.unwrapped == "no UVs" and uv_overlap(user.mesh.uv, user.mesh.faces, TEX) == 0.0
    np.testing.assert_allclose(user.mesh.vertices, data.vertices[user.source_vertex], atol=0)
    # reference: the original's shading times its vertex colours interpolated where each pixel looks
    scene = default_scene(128)
    shading = scene.render(
        renderer,
        TexturedMesh(head.vertices, head.faces, head.uv, head.normals),
        albedo=False,
        passes=("face_id", "bary"),
    )
    covered = shading.face_id >= 0
    corner = data.vertex_colors[head.faces[np.maximum(shading.face_id, 0)]]
    reference = shading.color * np.where(covered[..., None], np.einsum("hwk,hwkc->hwc", shading.bary, corner), 0)
    new = scene.render(renderer, user.mesh)
    mask = shading.mask & new.mask
    psnr = masked_psnr(new.display, _srgb(reference), mask)
    assert psnr > 35.0, psnr  # measured 41-42 dB at 256 texels (texel sampling of the Gouraud colours)


def _srgb(linear):
    from eri3d.core.color import linear_to_srgb

    return linear_to_srgb(np.clip(linear, 0.0, 1.0))


def test_overlapping_uvs_are_rebaked_onto_a_fresh_atlas(head, renderer):
    folded = head.uv.copy()
    folded[:, 0] = 0.5 + np.abs(folded[:, 0] - 0.5)  # the left half mirrored onto the right
    original = TexturedMesh(head.vertices, head.faces, folded, head.normals, head.texture)
    user = prepare_user_mesh(MeshData(head.vertices, head.faces, uv=folded, texture=head.texture), TEX)
    assert user.unwrapped.startswith("overlapping UVs")
    scene = default_scene(128)
    ref, new = scene.render(renderer, original), scene.render(renderer, user.mesh)
    psnr = masked_psnr(new.display, ref.display, ref.mask & new.mask)
    assert psnr > 33.0, psnr  # measured ~37 dB: texture -> new atlas (bilinear twice) -> render


def test_xatlas_seam_copies_share_one_normal_and_shade_without_seams(head, renderer):
    user = prepare_user_mesh(MeshData(head.vertices, head.faces), TEX)
    m = user.mesh
    _, position = np.unique(m.vertices, axis=0, return_inverse=True)
    position = position.reshape(-1)
    assert len(m.vertices) > len(np.unique(position))  # xatlas did split vertices along its seams
    first = np.zeros((position.max() + 1, 3))
    first[position] = m.normals
    np.testing.assert_array_equal(m.normals, first[position])  # every copy has the same normal
    scene = default_scene(128)
    welded = TexturedMesh(head.vertices, head.faces, head.uv, welded_normals(head.vertices, head.faces))
    a, b = scene.render(renderer, welded, albedo=False), scene.render(renderer, m, albedo=False)
    mask = a.mask & b.mask
    assert np.abs(a.color - b.color)[mask].max() < 1e-4  # the same shading: no seam anywhere
    # control: normals per xatlas chart (not welded) do show the seams
    import trimesh

    per_chart = trimesh.Trimesh(m.vertices, m.faces, process=False).vertex_normals
    c = scene.render(renderer, TexturedMesh(m.vertices, m.faces, m.uv, per_chart), albedo=False)
    assert np.abs(a.color - c.color)[mask & c.mask].max() > 1e-2


# --- item 3: registration ---------------------------------------------------------------


def test_similarity_from_points_is_exact():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(20, 3))
    s = similarity_from_points(x, 2.5 * x @ ROT.T + [1.0, 2.0, 3.0])
    assert abs(s.scale - 2.5) < 1e-12 and np.abs(s.rotation - ROT).max() < 1e-12
    np.testing.assert_allclose(s.invert(s.apply(x)), x, atol=1e-12)


def test_registration_recovers_a_rigid_and_scale_transform_of_a_builtin_head(model):
    template = model.mesh("default", "neutral", subdivisions=0)
    user = _moved(template)
    reg = register_to_model(model, user, model.landmark_indices, subdivisions=0)
    s = reg.similarity
    assert abs(s.scale / 1100.0 - 1) < 1e-9 and np.abs(s.rotation - ROT).max() < 1e-9
    error_mm = 1000 * np.linalg.norm(s.invert(user.vertices) - template.vertices, axis=1).max()
    assert error_mm < 1e-6  # well under 1 mm
    r = reg.residual
    assert r.rms_mm < 1e-3 and r.max_mm < 1e-2 and r.mapped == 1.0 and r.flipped == 0.0


def test_registration_of_another_identity_given_named_points_stays_under_the_bound(model):
    diego = model.mesh("diego", "neutral", subdivisions=1)
    user = _moved(diego)
    names = model.landmark_names
    subset = {names[i]: user.vertices[model.landmark_indices[i]] for i in range(0, 68, 2)}  # 34 of them, as points
    reg = register_to_model(model, user, subset, subdivisions=1)
    r = reg.residual
    print(f"diego, 34 landmark points: residual {r.rms_mm:.2f} mm RMS, {r.p95_mm:.2f} mm p95, {r.max_mm:.2f} max")
    assert r.rms_mm < MAX_RMS_MM and r.p95_mm < MAX_P95_MM and r.mapped > 0.98


def test_bad_landmarks_and_meshes_raise_clear_errors(model, head):
    user = _moved(head)
    idx = model.landmark_indices
    with pytest.raises(InputError, match="expected 68 vertex indices"):
        register_to_model(model, user, idx[:10], subdivisions=0)
    with pytest.raises(InputError, match="unknown name"):
        register_to_model(model, user, {"nose_tip": 1, "a": 2, "b": 3, "c": 4}, subdivisions=0)
    with pytest.raises(InputError, match="outside the mesh"):
        register_to_model(model, user, np.r_[idx[:-1], 10**6], subdivisions=0)
    with pytest.raises(InputError, match="at least 4"):
        register_to_model(model, user, {model.landmark_names[0]: 0}, subdivisions=0)
    shuffled = np.random.default_rng(0).permutation(idx)
    with pytest.raises(FitError, match="iBUG-68 order"):
        register_to_model(model, user, shuffled, subdivisions=0)
    import trimesh

    ball = trimesh.creation.icosphere(4, radius=0.1)
    sphere = TexturedMesh(ball.vertices, ball.faces, np.zeros((len(ball.vertices), 2)), ball.vertex_normals)
    marks = ball.vertices[cKDTree(ball.vertices).query(head.vertices[idx])[1]]  # the head's landmarks on a ball
    with pytest.raises(FitError, match="does not fit"):
        register_to_model(model, sphere, marks, subdivisions=0)


# --- item 4: carrying an expression -----------------------------------------------------


def test_transfer_onto_the_template_itself_reproduces_its_expression(model):
    a = model.mesh("erik", "neutral", subdivisions=0)
    a_p = model.mesh("erik", "smile", subdivisions=0, wrinkles=False)
    user = _moved(a)
    reg = register_to_model(model, user, model.landmark_indices, subdivisions=0, template="erik")
    for frames in ("local", "global"):
        moved = transfer_expression(model, reg, user, "erik", "smile", frames=frames)
        error_mm = 1000 * np.linalg.norm(reg.similarity.invert(moved) - a_p.vertices, axis=1).max()
        assert error_mm < 1e-3, (frames, error_mm)


# --- item 5: a remeshed head --------------------------------------------------------------


@pytest.fixture(scope="module")
def remeshed_case(model):
    from eri3d.render import shared_renderer
    from eri3d.validate.user_meshes import evaluate_user_mapping, original_head, remeshed_head

    scene = default_scene(128)
    renderer = shared_renderer()
    out = {}
    for topology in ("original", "remeshed"):
        if topology == "original":
            head = original_head(model, "diego", subdivisions=1, texture_size=TEX)
        else:
            head = remeshed_head(model, "diego", subdivisions=1, faces=16000, texture_size=TEX)
        result = map_to_user_mesh(
            model, "erik", "smile", head.data, head.landmarks, scene, texture_size=TEX, subdivisions=1
        )
        scores = evaluate_user_mapping(model, head, result, "smile", scene, renderer, views={"front": 0.0})
        out[topology] = (head, result, scores)
    return out


def test_remeshed_head_has_a_topology_of_its_own(model, remeshed_case):
    head = remeshed_case["remeshed"][0]
    lv = model.level(1)
    model_vertices = lv.topology.position_matrix @ model.identity_vertices("diego")
    distance_mm = 1000 * cKDTree(model_vertices).query(head.data.vertices)[0]
    assert len(head.data.faces) != len(lv.topology.faces)
    assert np.median(distance_mm) > 0.3 and np.mean(distance_mm < 1e-3) < 0.01


def test_remeshed_registration_stays_under_the_bound(remeshed_case):
    for topology in ("original", "remeshed"):
        r = remeshed_case[topology][1].registration.residual
        print(f"{topology}: residual {r.rms_mm:.2f} mm RMS, {r.p95_mm:.2f} mm p95, mapped {100 * r.mapped:.1f}%")
        assert r.rms_mm < MAX_RMS_MM and r.p95_mm < MAX_P95_MM and r.flipped == 0.0


def test_mapping_onto_a_remeshed_head_is_close_to_the_original_topology(remeshed_case):
    table = {}
    for topology, (_, result, scores) in remeshed_case.items():
        row = next(r for r in scores.rows if r["region"] == "expression")
        table[topology] = (row["psnr_geometric"], row["psnr_eri"], scores.geometry["p95_mm"])
        print(
            f"{topology}: region PSNR {row['psnr_geometric']:.2f} -> {row['psnr_eri']:.2f} dB, "
            f"geometry p95 {scores.geometry['p95_mm']:.2f} mm"
        )
        assert result.user.unwrapped is None  # the remeshed head's xatlas layout is kept
        assert scores.geometry["p95_mm"] < 2.0
    assert table["remeshed"][1] > table["original"][1] - 2.0, table
    assert table["remeshed"][1] > 25.0, table


def test_map3d_takes_a_mesh_target_with_landmarks(tmp_path, model):
    a = model.mesh("diego", "neutral", subdivisions=0)
    mesh_path = write_obj(tmp_path / "in" / "head.obj", MeshData(1000 * a.vertices, a.faces, uv=a.uv))
    marks = tmp_path / "in" / "head.json"
    marks.write_text(json.dumps([int(i) for i in model.landmark_indices]))
    out = tmp_path / "out"
    args = [
        "map3d",
        "--target",
        str(mesh_path),
        "--landmarks",
        str(marks),
        "--expression",
        "frown",
        "--texture-size",
        "128",
        "--size",
        "64",
        "--subdivisions",
        "0",
        "--out",
        str(out),
    ]
    result = CliRunner().invoke(__import__("eri3d.app.cli", fromlist=["app"]).app, args)
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "scores.json").read_text())
    assert doc["registration"]["rms_mm"] < MAX_RMS_MM and abs(doc["registration"]["scale"] - 1000) < 100
    fit = doc["registration"]["identity_fit"]  # diego is made of the model's targets: found in its space
    assert fit["rms_mm"] < 0.5 and fit["targets"].get("head-round", 0) > 0.3, fit
    assert read_mesh(out / "B_prime.glb").texture.shape == (128, 128, 3)
    missing = CliRunner().invoke(
        __import__("eri3d.app.cli", fromlist=["app"]).app,
        ["map3d", "--target", str(mesh_path), "--out", str(tmp_path / "x")],
    )
    assert missing.exit_code == 2 and "--landmarks" in missing.output


def test_fitted_surface_of_an_unmoved_template_is_the_models_own_surface(model):
    """register_to_model's step 4 alone: the fit's base-vertex motion carried to the
    subdivided level. No motion gives the model's neutral surface exactly; a uniform 1 mm
    shift moves every vertex of the level by 1 mm (subdivision weights sum to 1) and is a
    deformation of 1 mm RMS."""
    from eri3d.meshes.register import deformation_rms_mm, fitted_surface, template_for_fit

    tpl = template_for_fit(model, "default", 1)
    still = fitted_surface(model, tpl, tpl.base)
    np.testing.assert_array_equal(still, model.mesh("default", "neutral", wrinkles=False, subdivisions=1).vertices)
    shift = np.array([0.001, -0.0005, 0.0002])
    moved = fitted_surface(model, tpl, tpl.base + shift)
    np.testing.assert_allclose(moved - still, np.broadcast_to(shift, still.shape), rtol=0, atol=1e-15)
    assert deformation_rms_mm(tpl, tpl.base) == 0.0
    assert deformation_rms_mm(tpl, tpl.base + shift) == pytest.approx(1000 * np.linalg.norm(shift), rel=1e-12)
