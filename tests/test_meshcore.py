"""The pieces under registration and transfer on small made-up meshes, each against an
oracle of its own (geometry worked out by hand, not the code under test), in seconds.

Written for the mutation pass (scripts/mutation_pass.py): each test pins a behaviour that a
planted bug changed without any other test noticing -- a reflection taken for a rotation,
an index one past the end, a bound joined with ``and``, barycentrics off the triangle, the
validity of a resampled ERI, rigid and follow parts, the trust mask of a user's source.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from eri3d.errors import FitError, InputError
from eri3d.geometry.closest import SurfaceQuery, barycentric
from eri3d.geometry.graph import boundary_edges, components
from eri3d.meshes.nicp import Step, Targets, nonrigid_icp
from eri3d.meshes.parts import HeadParts, find_parts
from eri3d.meshes.register import (
    MAX_DEFORMATION_RMS_MM,
    MAX_FLIPPED,
    MAX_P95_MM,
    MAX_RMS_MM,
    MIN_MAPPED,
    FitResidual,
    Registration,
    check_fit,
    landmark_pairs,
    robust_similarity,
    similarity_from_points,
    surface_map,
)
from eri3d.meshes.transfer import TexelMap, _rigid_fit, move_parts, resample_ratio
from eri3d.texture.bake import TextureRatio

R1 = Rotation.from_euler("xyz", [10.0, -25.0, 40.0], degrees=True).as_matrix()
R2 = Rotation.from_euler("xyz", [-30.0, 15.0, 5.0], degrees=True).as_matrix()


def grid(n=11, size=1.0, z=0.0, x0=-0.5, y0=-0.5):
    """An n x n vertex grid in the plane z, two triangles per cell (counter-clockwise seen from +z)."""
    x, y = np.meshgrid(np.linspace(x0, x0 + size, n), np.linspace(y0, y0 + size, n))
    v = np.c_[x.ravel(), y.ravel(), np.full(x.size, z)]
    q = np.arange(n * n).reshape(n, n)
    f = np.r_[
        np.c_[q[:-1, :-1].ravel(), q[:-1, 1:].ravel(), q[1:, 1:].ravel()],
        np.c_[q[:-1, :-1].ravel(), q[1:, 1:].ravel(), q[1:, :-1].ravel()],
    ]
    return v, f


def signed_volume(p):
    """Signed volume of the tetrahedron p (4, 3)."""
    return float(np.linalg.det(np.stack([p[1] - p[0], p[2] - p[0], p[3] - p[0]])))


# --- similarity and landmarks -------------------------------------------------------------


def test_the_similarity_of_mirrored_points_is_a_rotation_not_a_reflection():
    x = np.random.default_rng(0).normal(size=(20, 3))
    s = similarity_from_points(x, x * [-1.0, 1.0, 1.0])  # a mirrored mesh's landmarks
    assert np.linalg.det(s.rotation) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(s.rotation @ s.rotation.T, np.eye(3), atol=1e-12)


def test_an_outlier_landmark_gets_no_weight_and_does_not_bend_the_similarity():
    x = 0.05 * np.random.default_rng(1).normal(size=(20, 3))  # model frame, metres
    y = 2.0 * x @ R1.T + [0.3, -0.1, 0.2]
    y[0] += [0.3, 0.0, 0.0]  # 150 mm off at the model's scale: a point of another scheme
    sim, w, r = robust_similarity(x, y)
    assert w[0] == 0.0 and np.all(w[1:] > 0.99)
    assert abs(sim.scale - 2.0) < 1e-9 and np.abs(sim.rotation - R1).max() < 1e-9
    assert abs(r[0] - 150.0) < 1e-6 and r[1:].max() < 1e-9


def test_a_landmark_index_one_past_the_last_vertex_is_refused_by_name():
    v = np.random.default_rng(2).normal(size=(100, 3))
    with pytest.raises(InputError, match=r"vertex index 100 outside the mesh's 0\.\.99"):
        landmark_pairs(np.r_[np.arange(67), 100], v)
    assert len(landmark_pairs(np.r_[np.arange(67), 99], v).points) == 68  # the last vertex is fine


def _registration(residual: FitResidual) -> Registration:
    return Registration(None, 0, None, None, None, residual)


def test_each_fit_bound_alone_refuses_the_fit():
    good = FitResidual(
        rms_mm=0.5, mean_mm=0.4, p95_mm=1.0, max_mm=2.0, landmark_rms_mm=3.0, mapped=0.9, flipped=0.0,
        deformation_rms_mm=4.0,
    )  # fmt: skip
    check_fit(_registration(good))
    for change, match in (
        ({"p95_mm": MAX_P95_MM + 0.1}, "95th percentile"),
        ({"rms_mm": MAX_RMS_MM + 0.1, "max_mm": 3.0}, "95th percentile"),
        ({"deformation_rms_mm": MAX_DEFORMATION_RMS_MM + 0.1}, "had to bend"),
        ({"flipped": MAX_FLIPPED + 0.001}, "faces over"),
        ({"mapped": MIN_MAPPED - 0.01}, "of the mesh's skin"),
    ):
        with pytest.raises(FitError, match=match):
            check_fit(_registration(dataclasses.replace(good, **change)))


def test_the_flipped_fraction_counts_the_triangles_turned_over():
    from eri3d.meshes.register import _flipped_fraction

    v, f = grid(5, 1.0)  # 32 triangles
    after = v.copy()
    after[12, 2] = 0.2  # the centre vertex lifted: its 6 triangles tilt, none turns over
    assert _flipped_fraction(v, after, f) == 0.0
    after[12, :2] = [0.49, 0.49]  # pulled across its neighbours: some of its triangles turn over
    n0 = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n1 = np.cross(after[f[:, 1]] - after[f[:, 0]], after[f[:, 2]] - after[f[:, 0]])
    turned = int(np.sum(n0[:, 2] * n1[:, 2] < 0))  # the sheet faces +z: a triangle turned faces -z
    assert turned > 0 and _flipped_fraction(v, after, f) == pytest.approx(turned / len(f), abs=1e-12)


# --- closest points, barycentrics, graphs ------------------------------------------------------

TRI = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def test_barycentrics_are_clipped_to_the_triangle_and_sum_to_one():
    points = np.array([[0.25, 0.25, 0.5], [0.5, 0.5, 0.0], [2.0, -1.0, 0.0], [-1.0, -1.0, 0.0]])
    want = np.array([[0.5, 0.25, 0.25], [0.0, 0.5, 0.5], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(barycentric(np.broadcast_to(TRI, (4, 3, 3)), points), want, atol=1e-15)


def test_closest_points_and_distances_on_a_triangle():
    hit = SurfaceQuery(TRI, [[0, 1, 2]]).closest([[0.25, 0.25, 2.0], [2.0, -1.0, 0.0]])
    np.testing.assert_allclose(hit.distance, [2.0, np.sqrt(2.0)], atol=1e-12)
    np.testing.assert_allclose(hit.point, [[0.25, 0.25, 0.0], [1.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(hit.bary, [[0.5, 0.25, 0.25], [0.0, 1.0, 0.0]], atol=1e-12)


def test_borders_and_pieces_of_small_meshes():
    pair = np.array([[0, 1, 2], [2, 1, 3]])
    assert sorted(map(tuple, boundary_edges(pair))) == [(0, 1), (0, 2), (1, 3), (2, 3)]
    assert len(set(components([[0, 1, 2]], 3))) == 1  # one triangle is one piece
    two = np.array([[0, 1, 2], [3, 4, 5]])
    assert len(set(components(two, 6))) == 2
    assert len(set(components(two, 6, join=[0, 1, 2, 2, 4, 5]))) == 1  # vertex 3 is vertex 2


def test_the_border_flag_of_a_triangle_edge_is_the_edge_opposite_that_corner():
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    t = Targets(v, [[0, 1, 2], [2, 1, 3]])  # the shared edge 1-2 is opposite corner 0, then corner 2
    np.testing.assert_array_equal(t.border_edge, [[False, True, True], [True, True, False]])


def test_the_fit_gives_no_data_term_to_pairs_beyond_the_distance_threshold():
    """Half of a sheet lies 2 cm above a target patch, the other half is 0.3 or more from
    any target: only the first half is pulled; the other half follows by stiffness alone
    (it stays flat, continuing the first), not towards the far patch."""
    src, sf = grid(11, 2.0, 0.0, -1.0, -1.0)
    near_v, near_f = grid(11, 1.0, 0.02, -1.0, -1.0)  # under x in [-1, 0]
    far_v, far_f = grid(11, 1.0, 0.5, 0.3, -1.0)  # x in [0.3, 1.3], 0.5 up
    target = Targets(np.r_[near_v, far_v], np.r_[near_f, far_f + len(near_v)])
    steps = (Step(0.05, 0.0, 0.0, 5),)
    out = nonrigid_icp(src, sf, target, steps=steps, distance_threshold=0.1, reject_border=False).vertices
    np.testing.assert_allclose(out[src[:, 0] <= -0.2, 2], 0.02, atol=2e-3)
    assert np.abs(out[src[:, 0] >= 0.3, 2] - 0.02).max() < 0.01


# --- the dense map ----------------------------------------------------------------------------


def test_the_dense_map_leaves_far_points_unmapped_and_keeps_points_to_their_part():
    v = np.r_[0.1 * TRI, 0.1 * TRI + [0.0, 0.0, 0.002]]  # metres: part 0 at z = 0, part 1 2 mm above
    f = np.array([[0, 1, 2], [3, 4, 5]])
    m = surface_map(v, f[:1], [[0.02, 0.02, 0.001], [0.02, 0.02, 0.010]])
    np.testing.assert_array_equal(m.face, [0, -1])  # 1 mm: mapped; 10 mm: beyond MAP_DISTANCE_MM
    np.testing.assert_allclose(m.distance_mm, [1.0, 10.0], atol=1e-9)
    m = surface_map(v, f, [[0.02, 0.02, 0.003]] * 2, face_part=np.array([0, 1]), point_part=np.array([0, -1]))
    np.testing.assert_array_equal(m.face, [0, 1])  # kept to part 0 though part 1 is nearer; free: nearest
    np.testing.assert_allclose(m.distance_mm, [3.0, 1.0], atol=1e-9)


# --- parts ----------------------------------------------------------------------------------


def _sphere(centre, radius, n=2):
    import trimesh

    s = trimesh.creation.icosphere(n, radius=radius)
    return np.asarray(s.vertices) + centre, np.asarray(s.faces)


def _join(*meshes):
    vs, fs, k = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(np.asarray(f) + k)
        k += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def test_the_skin_is_the_piece_holding_the_landmarks_not_the_largest():
    face = grid(11, 0.2)
    cap = _sphere([3.0, 0.0, 0.0], 1.0)  # a far bigger piece: a hair cap, a body
    v, f = _join(face, cap)
    parts = find_parts(v, f, landmarks=face[0][[0, 10, 60, 110, 120]])
    assert parts.role[parts.piece[0]] == "skin" and parts.role[parts.piece[-1]] == "rigid"


def test_parts_share_the_skins_material_and_names_are_read_in_any_case():
    face, patch, cards = grid(11, 0.2), grid(5, 0.05, 0.0, 2.0, 0.0), grid(5, 0.05, 0.0, -2.0, 0.0)
    v, f = _join(face, patch, cards)
    fm = np.r_[np.zeros(len(face[1]) + len(patch[1]), int), np.ones(len(cards[1]), int)]
    parts = find_parts(v, f, face_material=fm, material_names=("M_01", "Hair_Cards"), landmarks=face[0][:5])
    patch_piece, cards_piece = parts.piece[len(face[0])], parts.piece[-1]
    assert parts.role[patch_piece] == "skin" and "shares a material" in parts.why[patch_piece]
    assert parts.role[cards_piece] == "follow" and "name" in parts.why[cards_piece]  # far away, but named hair


def test_vertices_of_one_material_at_one_position_are_one_piece():
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1, 1, 0]])
    parts = find_parts(v, [[0, 1, 2], [3, 4, 5]])  # a seam split the shared edge's vertices
    assert len(parts.role) == 1 and parts.role == ("skin",)


# --- transfer: resampling the ERI, moving parts -------------------------------------------------------


def test_resampled_ratio_is_valid_exactly_where_the_model_texel_is():
    ratio = np.full((8, 8), 2.0, np.float32)
    valid = np.zeros((8, 8), bool)
    valid[:, :4] = True  # the left half of the model's layout
    uv = np.zeros((4, 4, 2))
    uv[..., 0] = np.where(np.arange(4) < 2, 0.1, 0.9)[None, :]  # user texels: columns 0-1 left, 2-3 right
    uv[..., 1] = 0.5
    tvalid = np.ones((4, 4), bool)
    tvalid[0, 0] = False
    out = resample_ratio(TextureRatio(ratio, valid, "single"), TexelMap(uv, tvalid))
    want = tvalid & (np.arange(4) < 2)[None, :]
    np.testing.assert_array_equal(out.valid, want)
    np.testing.assert_array_equal(out.ratio, np.where(want, 2.0, 1.0))


TETRA = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def test_rigid_fit_recovers_a_rotation_and_never_mirrors():
    a = np.random.default_rng(3).normal(size=(30, 3))
    x = TETRA + [2.0, 1.0, 0.0]
    np.testing.assert_allclose(_rigid_fit(a, a @ R2.T + [1.0, 2.0, 3.0], x), x @ R2.T + [1.0, 2.0, 3.0], atol=1e-12)
    moved = _rigid_fit(a, a * [-1.0, 1.0, 1.0], x)  # the best *rotation* towards a mirror image
    assert signed_volume(moved) == pytest.approx(signed_volume(x), abs=1e-12)


def test_skin_rigid_and_follow_parts_move_by_their_rules():
    """The skin (a sheet) turned and shifted as one body: every part goes with it exactly --
    a lash above the sheet keeps its place in the sheet's frame, unmapped skin takes the
    motion of its mapped neighbours; a rigid piece goes by the model's own motion (another
    rotation), unbent."""
    skin_v, skin_f = grid(11, 1.0)
    lash = np.array([[0.05, 0.02, 0.01], [0.1, 0.02, 0.01], [0.05, 0.08, 0.012]])  # just above the sheet
    v, f = _join((skin_v, skin_f), (TETRA * 0.2 + [0.0, 0.0, -0.5], [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]))
    v, f = _join((v, f), (lash, [[0, 1, 2]]))
    n_skin, n_rigid = len(skin_v), 4
    piece = np.r_[np.zeros(n_skin, int), np.ones(n_rigid, int), np.full(3, 2)]
    parts = HeadParts(piece, ("skin", "rigid", "follow"), ("skin", "teeth", "lash"), ("", "", ""))
    t1, t2 = np.array([0.1, -0.2, 0.3]), np.array([0.0, 0.5, -0.1])
    skin_motion = v @ R1.T + t1 - v
    model_motion = v @ R2.T + t2 - v
    mapped = np.ones(len(v), bool)
    mapped[n_skin + n_rigid :] = False
    out = move_parts(v, f, skin_motion, model_motion, mapped, parts)
    skin, rigid, follow = piece == 0, piece == 1, piece == 2
    np.testing.assert_allclose(out[skin], (v @ R1.T + t1)[skin], atol=1e-12)
    np.testing.assert_allclose(out[follow], (v @ R1.T + t1)[follow], atol=1e-12)
    np.testing.assert_allclose(out[rigid], (v @ R2.T + t2)[rigid], atol=1e-12)
    # a third of the skin maps nowhere (a neck below the model): it takes its mapped
    # neighbours' motion (the harmonic extension of a shift is that shift)
    mapped[: n_skin // 3] = False
    shift = np.where(mapped[:, None], t1, 0.0)
    out = move_parts(v, f, shift, model_motion, mapped, parts)
    np.testing.assert_allclose(out[skin], v[skin] + t1, atol=1e-6)


# --- rigs: morph targets, topology --------------------------------------------------------------


def _glb(tree: dict, binary: bytes) -> bytes:
    import json
    import struct

    text = json.dumps(tree).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(binary), b"BIN\0") + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def test_a_sparse_morph_target_under_a_turned_scaled_node_is_read_in_the_meshs_frame(tmp_path):
    """One triangle, its node turned 90 degrees about z and scaled 2; one morph target
    (jawOpen) as a sparse accessor moving only vertex 2 by +z. The rig's neutral and
    delta are in the frame read_mesh puts the base in: ``2 R p`` and ``2 R d``."""
    from eri3d.io.rigs import read_rig

    pos = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], np.float32)
    binary = pos.tobytes() + np.array([0, 1, 2, 0], np.uint16).tobytes()  # indices padded to 4 bytes
    binary += np.array([2], np.uint32).tobytes() + np.array([[0.0, 0.0, 1.0]], np.float32).tobytes()
    tree = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 6},
            {"buffer": 0, "byteOffset": 44, "byteLength": 4},
            {"buffer": 0, "byteOffset": 48, "byteLength": 12},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
            {
                "componentType": 5126,
                "count": 3,
                "type": "VEC3",
                "sparse": {
                    "count": 1,
                    "indices": {"bufferView": 2, "componentType": 5125},
                    "values": {"bufferView": 3},
                },
            },
        ],
        "meshes": [
            {
                "primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "targets": [{"POSITION": 2}]}],
                "extras": {"targetNames": ["jawOpen"]},
            }
        ],
        "nodes": [{"mesh": 0, "rotation": [0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)], "scale": [2.0, 2.0, 2.0]}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    (tmp_path / "rig.glb").write_bytes(_glb(tree, binary))
    rig = read_rig(tmp_path / "rig.glb")
    linear = 2.0 * Rotation.from_euler("z", 90, degrees=True).as_matrix()
    np.testing.assert_allclose(rig.neutral.file_positions(), pos @ linear.T, atol=1e-6)
    want = np.zeros((rig.neutral.n_file_vertices, 3))
    want[2] = linear @ [0.0, 0.0, 1.0]
    got = np.zeros_like(want)
    got[rig.neutral.file_vertex] = rig.deltas["jawOpen"]
    np.testing.assert_allclose(got, want, atol=1e-6)
    np.testing.assert_allclose(
        rig.displacement({"jawOpen": 0.25})[rig.neutral.file_vertex == 2], 0.25 * want[2:], atol=1e-6
    )


def test_same_topology_compares_the_triangles_not_only_their_counts():
    from eri3d.io.meshfiles import MeshData
    from eri3d.io.rigs import same_topology

    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    a = MeshData(v, np.array([[0, 1, 2], [2, 1, 3]]))
    assert same_topology(a, MeshData(v + 1.0, np.array([[0, 1, 2], [2, 1, 3]])))
    assert not same_topology(a, MeshData(v, np.array([[0, 1, 3], [0, 3, 2]])))


# --- OBJ text ----------------------------------------------------------------------------------


def test_rewriting_a_crlf_obj_keeps_its_line_endings():
    from eri3d.io.obj import parse_obj

    text = b"v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n"
    obj = parse_obj(text, "crlf.obj")
    assert obj.rewrite({1: b"v 2 0 0"}) == b"v 0 0 0\r\nv 2 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n"


# --- the user's own source: pairs and the trust mask -----------------------------------------------


def test_a_pair_source_reads_a_prime_through_the_files_own_vertex_indices():
    """A loaded with a UV seam (file vertex 2 loaded twice), A' without: A''s position of
    each of A's loaded vertices is the one of its file vertex."""
    from eri3d.io.meshfiles import MeshData
    from eri3d.meshes.source import pair_source

    p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    p_prime = p + [[0.0, 0.0, 0.1], [0.0, 0.0, 0.2], [0.0, 0.0, 0.3], [0.0, 0.0, 0.4]]
    a = MeshData(
        p[[0, 1, 2, 3, 2]], np.array([[0, 1, 2], [4, 1, 3]]), file_vertex=np.array([0, 1, 2, 3, 2]), n_file_vertices=4
    )
    a_prime = MeshData(p_prime, np.array([[0, 1, 2], [2, 1, 3]]))
    src = pair_source(a, a_prime)
    np.testing.assert_array_equal(src.expression, p_prime[[0, 1, 2, 3, 2]])


def test_the_detail_eri_is_not_trusted_where_the_carried_geometry_misses_a_prime():
    """Texels of triangles whose corners all lie 2 mm from A' (more than CARRY_TOLERANCE_MM)
    hold 1.0 and are invalid; texels of triangles that all meet A' keep their ratio."""
    from eri3d.io.meshfiles import MeshData
    from eri3d.meshes.source import _trusted
    from eri3d.meshes.unwrap import prepare_user_mesh

    v, f = grid(9, 0.1, 0.0, 0.0, 0.0)  # metres, 10 cm
    user = prepare_user_mesh(MeshData(v, f, uv=0.05 + 9.0 * v[:, :2]), 64)
    pts = user.mesh.vertices
    expression = pts + np.where(pts[:, :1] > 0.06 - 1e-9, [0.0, 0.0, 0.002], 0.0)  # the x > 6 cm side moved 2 mm
    cov = user.uvmap.coverage
    ratio = TextureRatio(np.where(cov, 2.0, 1.0).astype(np.float32), cov, "single")
    out = _trusted(ratio, user, pts, expression)
    corner_x = pts[user.mesh.faces][:, :, 0]
    face = np.where(cov, user.uvmap.face_id, -1)
    far = np.isin(face, np.flatnonzero(corner_x.min(axis=1) > 0.06 - 1e-9))
    near = np.isin(face, np.flatnonzero(corner_x.max(axis=1) < 0.06 - 1e-9))
    assert far.sum() > 100 and near.sum() > 100
    assert not out.valid[far].any() and np.all(out.ratio[far] == 1.0)
    assert out.valid[near].all() and np.all(out.ratio[near] == 2.0)


def test_the_fit_gives_no_data_term_to_pairs_whose_normals_face_away():
    """A sheet 2 cm under a sheet that faces the other way (its triangles wound backwards):
    with the normal weight on, no pair agrees in direction, so only the landmarks (the four
    corners, held where they are) act and the sheet stays flat where it was."""
    src, sf = grid(11, 1.0)
    tv, tf = grid(11, 1.0, 0.02)
    target = Targets(tv, tf[:, ::-1])  # normals -z, against the source's +z
    corners = np.array([0, 10, 110, 120])
    out = nonrigid_icp(
        src, sf, target, landmarks=corners, landmark_targets=src[corners], steps=(Step(0.05, 1.0, 1.0, 3),),
        distance_threshold=0.1, reject_border=False,
    ).vertices  # fmt: skip
    assert np.abs(out[:, 2]).max() < 1e-6


# --- OBJ and meshes written like their source ------------------------------------------------------


def test_an_obj_vt_line_with_u_alone_has_v_zero():
    from eri3d.io.obj import parse_obj

    obj = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.5\nvt 0.25 0.75\nvt 1 1\nf 1/1 2/2 3/3\n", "u.obj")
    np.testing.assert_array_equal(obj.vt, [[0.5, 0.0], [0.25, 0.75], [1.0, 1.0]])


def test_an_obj_written_like_its_source_keeps_the_colour_numbers_of_moved_v_lines(tmp_path):
    from eri3d.io.meshfiles import read_mesh
    from eri3d.io.meshwrite import write_like_source

    src = tmp_path / "c.obj"
    src.write_bytes(b"v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    data = read_mesh(src)
    pos = data.file_positions() + [0.0, 0.0, 0.5]
    write_like_source(tmp_path / "out" / "c.obj", data, pos)
    lines = (tmp_path / "out" / "c.obj").read_bytes().splitlines()
    assert lines[:3] == [b"v 0.0 0.0 0.5 1 0 0", b"v 1.0 0.0 0.5 0 1 0", b"v 0.0 1.0 0.5 0 0 1"]


def test_a_ply_quad_written_as_obj_stays_one_quad_on_the_files_vertices(tmp_path):
    from eri3d.io.meshfiles import read_mesh
    from eri3d.io.meshwrite import write_like_source

    src = tmp_path / "q.ply"
    src.write_text(
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n4 0 1 2 3\n3 1 4 2\n"
    )
    data = read_mesh(src)
    write_like_source(tmp_path / "out" / "q.obj", data, data.file_positions())
    faces = [line for line in (tmp_path / "out" / "q.obj").read_text().splitlines() if line.startswith("f ")]
    assert [f.split()[1:] for f in faces] == [["1", "2", "3", "4"], ["2", "5", "3"]]


def test_only_the_skin_carries_the_eri_into_the_users_layout():
    """The template itself as the user's mesh, each vertex mapped onto its own corner (an
    exact registration): the texels of the eyes', teeth's and tongue's triangles (rigid
    parts keep their texture) are invalid; the skin's are valid."""
    from eri3d.faces.model import load_face_model
    from eri3d.meshes.register import Similarity, SurfaceMap
    from eri3d.meshes.transfer import texel_map
    from eri3d.texture.rasterize import uv_rasterize

    model = load_face_model()
    mesh = model.mesh("default", "neutral", subdivisions=0)
    faces = model.level(0).topology.faces
    n = len(mesh.vertices)
    face_of, slot = np.full(n, -1), np.zeros(n, int)
    face_of[faces.ravel()[::-1]] = np.repeat(np.arange(len(faces)), 3)[::-1]
    slot[faces.ravel()[::-1]] = np.tile([0, 1, 2], len(faces))[::-1]
    bary = np.eye(3)[slot]
    vmap = SurfaceMap(face_of, bary, np.zeros(n))
    rigid = model.level(0).part > 1  # eyes, teeth, tongue; 0 and 1 are the skin and mouth cavity
    parts = HeadParts(rigid.astype(np.int64), ("skin", "rigid"), ("skin", "rigid"), ("", ""))
    reg = Registration(Similarity(1.0, np.eye(3), np.zeros(3)), 0, faces, mesh.vertices, vmap, None, parts=parts)
    uvmap = uv_rasterize(mesh, 128)
    tmap = texel_map(model, reg, mesh, uvmap)
    face = uvmap.face_id
    rigid_face = rigid[mesh.faces].any(axis=1)
    on_rigid = (face >= 0) & rigid_face[np.maximum(face, 0)]
    on_skin = (face >= 0) & ~rigid_face[np.maximum(face, 0)]
    assert on_rigid.sum() > 50 and not tmap.valid[on_rigid].any()
    assert tmap.valid[on_skin].mean() > 0.99


def test_direct_geometry_moves_each_file_vertex_of_b_by_as_motion_there():
    """A, A' and B of one topology in the files' own index space, loaded with seam copies
    (file vertex != loaded vertex): B' - B at every loaded vertex of B is A' - A at its file vertex."""
    from eri3d.faces.model import load_face_model
    from eri3d.io.meshfiles import MeshData
    from eri3d.meshes.source import map_source_expression, pair_source
    from eri3d.render import default_scene

    model = load_face_model()
    weld = model.level(0).topology.weld

    def data(identity, expression="neutral"):
        m = model.mesh(identity, expression, subdivisions=0, wrinkles=False)
        return MeshData(m.vertices, m.faces, uv=m.uv, file_vertex=weld, n_file_vertices=int(weld.max()) + 1)

    a, a_prime, b = data("erik"), data("erik", "smile"), data("diego")
    assert len(a.vertices) > a.n_file_vertices  # seam copies
    result = map_source_expression(
        model, pair_source(a, a_prime), b, weld[model.landmark_indices], default_scene(64), texture_size=64
    )  # landmark indices in the files' index space
    assert result.geometry == "direct"
    file_motion = np.zeros((a.n_file_vertices, 3))
    file_motion[weld] = a_prime.vertices - a.vertices
    got = result.mesh.vertices - result.user.mesh.vertices
    np.testing.assert_allclose(got, file_motion[weld[result.user.source_vertex]], atol=1e-12)


def test_negative_obj_indices_count_back_from_the_face_line_not_the_files_end():
    from eri3d.io.obj import parse_obj

    obj = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nf 1 2 -1\n", "neg.obj")
    np.testing.assert_array_equal(obj.corner_v, [0, 1, 2, 0, 1, 3])
