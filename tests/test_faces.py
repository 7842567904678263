"""Face model invariants: shared topology and UV layout, seams, determinism, bad input."""

import numpy as np
import pytest
import trimesh

from eri3d.errors import InputError
from eri3d.faces import EXPRESSIONS, compose_expressions, load_face_model
from eri3d.geometry.subdivision import loop_subdivide

FM = load_face_model()


def test_identities_and_expressions_share_vertex_order_triangles_and_uvs():
    ref = FM.mesh("default", "neutral", subdivisions=1)
    for identity in FM.identity_names:
        for expression in ("neutral", "smile", "surprise"):
            m = FM.mesh(identity, expression, subdivisions=1)
            assert m.vertices.shape == ref.vertices.shape
            np.testing.assert_array_equal(m.faces, ref.faces)
            np.testing.assert_array_equal(m.uv, ref.uv)


def test_at_least_six_distinct_identities():
    assert len(FM.identity_names) >= 6
    verts = [FM.identity_vertices(n) for n in FM.identity_names]
    for i in range(len(verts)):
        for j in range(i):
            assert np.linalg.norm(verts[i] - verts[j], axis=1).mean() > 0.002  # > 2 mm apart on average


def test_coarse_vertices_keep_their_index_and_uv_when_subdividing():
    n0 = len(FM.level(0).uv)
    for k in (1, 2):
        np.testing.assert_array_equal(FM.level(k).uv[:n0], FM.level(0).uv)


def test_uv_layout_is_in_unit_square_and_not_mirrored():
    lv = FM.level(1)
    assert lv.uv.min() >= 0.0 and lv.uv.max() <= 1.0
    a, b, c = (lv.uv[lv.topology.faces[:, k]] for k in range(3))
    signed = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    assert np.all(signed > 0)  # every chart counter-clockwise, as seen from outside in 3D


def test_seam_duplicates_share_position_and_normal_even_with_wrinkles():
    m = FM.mesh("diego", "frown_on_smile", subdivisions=2)
    weld = FM.level(2).topology.weld
    first = np.full(weld.max() + 1, -1)
    first[weld[::-1]] = np.arange(len(weld))[::-1]
    rep = first[weld]
    assert np.any(rep != np.arange(len(weld)))  # there are seams
    np.testing.assert_array_equal(m.vertices, m.vertices[rep])
    np.testing.assert_array_equal(m.normals, m.normals[rep])


def test_mesh_is_deterministic():
    a = FM.mesh("priya", "thinking")
    b = load_face_model().mesh("priya", "thinking")
    assert a.vertices.tobytes() == b.vertices.tobytes() and a.normals.tobytes() == b.normals.tobytes()


def test_head_is_in_metres_centred_and_faces_plus_z():
    m = FM.mesh("erik", "neutral", subdivisions=0)
    assert np.all(np.abs(m.vertices) < 0.2)
    nose = m.vertices[np.argmax(m.vertices[:, 2])]
    assert abs(nose[0]) < 0.005 and nose[2] > 0.08
    # outward normals: the front of the face points towards +z
    front = (m.vertices[:, 2] > 0.07) & (FM.level(0).part == FM.part_names.index("skin"))
    assert m.normals[front, 2].mean() > 0.4  # nostrils and lip undersides face down
    assert m.normals[np.argmax(m.vertices[:, 2]), 2] > 0.9


def test_loop_subdivision_matches_trimesh():
    sphere = trimesh.creation.icosphere(1)
    topo = loop_subdivide(sphere.faces, np.arange(len(sphere.vertices)), 2)
    ours = topo.position_matrix @ sphere.vertices
    theirs, _ = trimesh.remesh.subdivide_loop(sphere.vertices, sphere.faces, 2)
    d = np.linalg.norm(ours[:, None] - theirs[None], axis=2).min(axis=1)
    assert ours.shape == theirs.shape and d.max() < 1e-12


def test_presets_cover_the_papers_expressions_and_compose():
    for name in ("smile", "sad", "frown", "raised_eyebrows", "thinking", "surprise", "frown_on_smile"):
        assert name in FM.expression_names
    both = compose_expressions("smile", "frown")
    assert both["mouthSmileLeft"] == EXPRESSIONS["smile"]["mouthSmileLeft"]
    assert both["browDownLeft"] == EXPRESSIONS["frown"]["browDownLeft"]
    assert compose_expressions("smile", "smile")["mouthSmileLeft"] == 1.0  # saturates
    np.testing.assert_allclose(FM.expression_delta(["smile", "frown"]), FM.expression_delta(both))


def test_expressions_move_the_face():
    for name in FM.expression_names[1:]:
        assert np.abs(FM.expression_delta(name)).max() > 0.003


@pytest.mark.parametrize(
    "call, must_list",
    [
        (lambda: FM.mesh("nobody"), "amara"),
        (lambda: FM.mesh("amara", "grin"), "smile"),
        (lambda: FM.mesh("amara", {"mouthSmile": 0.5}), "mouthSmileLeft"),
        (lambda: FM.mesh("amara", {"jawOpen": 1.5}), "[0, 1]"),
        (lambda: FM.mesh("amara", {"jawOpen": float("nan")}), "[0, 1]"),
        (lambda: FM.mesh("amara", subdivisions=7), "0..3"),
        (lambda: FM.mesh({"macros": {"age": 0.1}}), "[0.5, 1.0]"),
        (lambda: FM.mesh({"shape": {"nose-big": 0.5}}), "nose-hump-incr"),
    ],
)
def test_bad_names_and_weights_raise_input_error_listing_valid_values(call, must_list):
    with pytest.raises(InputError, match=None) as err:
        call()
    assert must_list in str(err.value)
