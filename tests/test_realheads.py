"""Real heads (issue 18): registration, parts and transfer on ICT FaceKit, a rig made elsewhere.

The data is a small piece of the kit in tests/data/ict (see its README): the mean head as
shipped (all 12 materials: face, head and neck, mouth socket, gums, teeth, eyeballs, tear
and occlusion shells, lashes; quads; centimetres), one sampled person's positions, and the
kit's own expression shapes for the smile and raised-eyebrows presets.
"""

from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from eri3d.core.points import IBUG68_MIRROR
from eri3d.errors import FitError, InputError
from eri3d.faces.model import load_face_model
from eri3d.geometry.closest import SurfaceQuery
from eri3d.geometry.graph import boundary_vertices
from eri3d.io.meshfiles import MeshData, read_mesh, welded_normals
from eri3d.meshes.nicp import Step, Targets, nonrigid_icp
from eri3d.meshes.parts import find_parts, parse_part_overrides
from eri3d.meshes.register import MAX_FLIPPED, check_landmarks_on_surface, fit_landmarks
from eri3d.meshes.transfer import register_user_mesh, transfer_expression
from eri3d.meshes.unwrap import prepare_user_mesh

ICT = Path(__file__).parent / "data" / "ict"
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def model():
    return load_face_model()


@pytest.fixture(scope="module")
def ict_dir(tmp_path_factory):
    """The kit's mean head and one person as OBJ files next to the kit's MTL, as shipped."""
    out = tmp_path_factory.mktemp("ict")
    text = gzip.decompress((ICT / "generic_neutral_mesh.obj.gz").read_bytes()).decode()
    (out / "generic_neutral_mesh.obj").write_text(text)
    shutil.copy(ICT / "ICTFaceModelMaterial.mtl", out)
    person = iter(np.load(ICT / "person_0003.npz")["vertices"])  # the kit's write_obj.py: only v lines change
    lines = [
        ("v {:.6f} {:.6f} {:.6f}".format(*next(person)) if line.startswith("v ") else line)
        for line in text.splitlines()
    ]
    (out / "person_0003.obj").write_text("\n".join(lines) + "\n")
    return out


@pytest.fixture(scope="module")
def landmarks():
    return np.array(json.loads((ICT / "landmarks68.json").read_text()))


@pytest.fixture(scope="module")
def person(model, ict_dir, landmarks):
    """person_0003 as shipped, registered (the fit is the expensive step: done once)."""
    data = read_mesh(ict_dir / "person_0003.obj")
    user = prepare_user_mesh(data, 256)
    reg = register_user_mesh(model, user, landmarks, subdivisions=1)
    return data, user, reg


def ict_expression(weights: dict) -> np.ndarray:
    """The kit's own displacement (26719, 3) in cm for ARKit-named weights."""
    e = np.load(ICT / "expressions.npz")
    names = [str(n) for n in e["names"]]
    out = np.zeros(e["deltas_10um"].shape[1:])
    for arkit, w in weights.items():
        for side, tag in (("Left", "_L"), ("Right", "_R")):
            if arkit.endswith(side):
                arkit = arkit[: -len(side)] + tag
        for name in [arkit] if arkit in names else [arkit + "_L", arkit + "_R"]:
            out += w * e["deltas_10um"][names.index(name)] / 1000.0
    return out


# --- the pieces, alone --------------------------------------------------------------------


def _sphere(n=3, radius=1.0):
    import trimesh

    s = trimesh.creation.icosphere(n, radius=radius)
    return np.asarray(s.vertices), np.asarray(s.faces)


def test_nicp_does_not_drag_the_template_into_a_hole_of_the_target():
    """An open scan: a sphere with a cap cut away. Pairs on the hole's rim are rejected,
    so the template's cap keeps its shape instead of collapsing onto the rim."""
    v, f = _sphere(4)
    keep = ~(v[f].mean(axis=1)[:, 2] > 0.8)  # a hole of about 37 degrees round +Z
    target = Targets(v, f[keep])
    src, sf = _sphere(3, radius=1.02)
    steps = (Step(0.02, 0.0, 0.0, 5), Step(0.005, 0.0, 0.0, 5))
    cap = src[:, 2] > 0.9
    for reject, expect in ((True, "round"), (False, "dragged")):
        out = nonrigid_icp(src, sf, target, steps=steps, distance_threshold=0.5, reject_border=reject)
        radius = np.linalg.norm(out.vertices[cap], axis=1)
        print(reject, radius.min(), radius.max())
        if expect == "round":
            assert radius.min() > 0.97  # the cap stays on the sphere it belongs to
        else:
            assert radius.min() < 0.95  # without the rule the rim pulls it in


def test_nicp_lets_go_of_pairs_that_would_turn_triangles_over():
    """Correspondences that cross (a patch whose closest points come in mirrored order, as
    a fold of a real target the template has no room for gives): without the guard the
    patch turns over; with it those pairs let go, nothing turns, the rest still fits."""
    from eri3d.geometry.closest import Closest

    x, y = np.meshgrid(np.linspace(-1, 1, 31), np.linspace(-1, 1, 31))
    src = np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]
    q = np.arange(x.size).reshape(x.shape)
    f = np.r_[
        np.c_[q[:-1, :-1].ravel(), q[:-1, 1:].ravel(), q[1:, 1:].ravel()],
        np.c_[q[:-1, :-1].ravel(), q[1:, 1:].ravel(), q[1:, :-1].ravel()],
    ]

    class CrossedQuery:
        faces = f

        def closest(self, points):
            out = points.copy()
            out[:, 2] = 0.1  # the target: the plane z = 0.1 ...
            inside = np.hypot(points[:, 0] - 0.3, points[:, 1]) < 0.25
            out[inside, 0] = 0.6 - points[inside, 0]  # ... paired in mirrored order on a patch
            d = np.linalg.norm(out - points, axis=1)
            return Closest(np.zeros(len(points), np.int64), out, np.tile([1.0, 0, 0], (len(points), 1)), d)

    target = Targets.__new__(Targets)
    target.query, target.vertex_normals, target.border_edge = CrossedQuery(), None, np.zeros((len(f), 3), bool)
    steps = (Step(0.003, 0.0, 0.0, 3),)

    def flipped(out):
        n0 = np.cross(src[f[:, 1]] - src[f[:, 0]], src[f[:, 2]] - src[f[:, 0]])
        n1 = np.cross(out[f[:, 1]] - out[f[:, 0]], out[f[:, 2]] - out[f[:, 0]])
        return int(np.sum(np.einsum("ij,ij->i", n0, n1) < 0))

    free = nonrigid_icp(src, f, target, steps=steps, distance_threshold=10.0, reject_border=False, guard_flips=False)
    guarded = nonrigid_icp(src, f, target, steps=steps, distance_threshold=10.0, reject_border=False)
    print("flipped without / with the guard:", flipped(free.vertices), flipped(guarded.vertices))
    assert flipped(free.vertices) > 10 and flipped(guarded.vertices) == 0
    far = np.hypot(src[:, 0] - 0.3, src[:, 1]) > 0.6
    assert np.abs(guarded.vertices[far, 2] - 0.1).max() < 0.02  # away from the patch it still fits


def test_parts_by_name_and_by_shape(model):
    head = model.mesh("default", "neutral", subdivisions=0)
    named = find_parts(head.vertices, head.faces)  # no names: the model's eyes, teeth, tongue are rigid
    roles = dict(zip(named.name, named.role))
    assert list(named.role).count("skin") == 1 and set(roles.values()) == {"skin", "rigid"}
    assert named.skin.sum() == np.sum(model.level(0).part <= 1)  # skin and mouth cavity
    # a thin shell hugging the skin follows it; a name beats the shape; overrides beat both
    n = welded_normals(head.vertices, head.faces)
    shell_v = head.vertices + 0.0005 * n
    v = np.r_[head.vertices, shell_v]
    f = np.r_[head.faces, head.faces[named.skin[head.faces].all(axis=1)][:200] + len(head.vertices)]
    shell = f[-1, 0]  # a vertex of the shell
    parts = find_parts(v, f)
    assert parts.role[parts.piece[shell]] == "follow" and "shell" in parts.why[parts.piece[shell]]
    fm = np.r_[np.zeros(len(head.faces), int), np.ones(200, int)]
    parts = find_parts(v, f, face_material=fm, material_names=("M_Face", "M_EyeLashes"))
    assert parts.role[parts.piece[shell]] == "follow" and "name" in parts.why[parts.piece[shell]]
    parts = find_parts(
        v,
        f,
        face_material=fm,
        material_names=("M_Face", "M_EyeLashes"),
        overrides=parse_part_overrides("M_EyeLashes=rigid"),
    )
    assert parts.role[parts.piece[shell]] == "rigid"
    with pytest.raises(InputError, match="names no material"):
        find_parts(v, f, overrides={"M_Hat": "rigid"})
    with pytest.raises(InputError, match="NAME=ROLE"):
        parse_part_overrides("M_Teeth=bone")


# --- ICT heads as shipped ------------------------------------------------------------------


def test_ict_landmark_indices_are_the_objs_own_vertices(ict_dir, landmarks):
    data = read_mesh(ict_dir / "generic_neutral_mesh.obj")
    text = (ict_dir / "generic_neutral_mesh.obj").read_text().splitlines()
    v_lines = np.array([line.split()[1:4] for line in text if line.startswith("v ")], float)
    assert len(v_lines) == 26719 and data.n_file_vertices == 26719
    np.testing.assert_array_equal(data.file_positions()[landmarks], v_lines[landmarks])


def test_ict_head_registers_within_a_millimetre_with_its_parts_told_apart(person):
    data, user, reg = person
    r = reg.residual
    print(f"person_0003: skin {r.rms_mm:.2f} mm RMS, {r.p95_mm:.2f} mm p95, mapped {r.mapped:.3f}, flipped {r.flipped}")
    assert r.rms_mm <= 1.0 and r.flipped == 0.0 and r.mapped > 0.8
    assert reg.shape is None  # the model's identity space does not hold an ICT person: the default template
    roles = {}
    for name, role in zip(reg.parts.name, reg.parts.role):
        roles.setdefault(name, set()).add(role)
    assert roles["M_Face, M_BackHead"] == {"skin"}
    for name in ("M_Teeth", "M_ScleraLeft", "M_IrisRight", "M_GumsTongue"):
        assert roles[name] == {"rigid"}, name
    for name in ("M_EyeLashes", "M_LacrimalFluid", "M_EyeOcclusion", "M_EyeBlend"):
        assert roles[name] == {"follow"}, name
    assert r.worst and all(p.rms_mm < 3.0 for p in r.parts if p.role == "skin" and np.isfinite(p.rms_mm))


def test_an_open_face_scan_fits_without_the_model_dragged_into_its_holes(model, ict_dir, landmarks):
    """Only the face material: no back of the head, open eyes, mouth and nostrils."""
    data = read_mesh(ict_dir / "generic_neutral_mesh.obj")
    face = data.face_material == data.materials.index("M_Face")
    used = np.unique(data.faces[face])
    remap = np.full(len(data.vertices), -1)
    remap[used] = np.arange(len(used))
    cut = MeshData(
        data.vertices[used],
        remap[data.faces[face]],
        file_vertex=data.file_vertex[used],
        n_file_vertices=data.n_file_vertices,
    )
    assert boundary_vertices(cut.faces, len(cut.vertices)).sum() > 500  # really open
    user = prepare_user_mesh(cut, 128)
    reg = register_user_mesh(model, user, landmarks, subdivisions=1)
    r = reg.residual
    print(f"open face: {r.rms_mm:.2f} mm RMS, {r.p95_mm:.2f} p95, flipped {r.flipped}")
    assert r.rms_mm <= 1.0 and r.flipped <= MAX_FLIPPED and r.flipped == 0.0


def test_rigid_parts_stay_rigid_and_lashes_ride_on_the_lids(model, person):
    data, user, reg = person
    moved = transfer_expression(model, reg, user.mesh, "erik", "surprise")  # jaw open, brows up, eyes wide
    motion = np.linalg.norm(moved - user.mesh.vertices, axis=1) * 10  # mm
    parts = reg.parts
    teeth_y = []
    for p, (name, role) in enumerate(zip(parts.name, parts.role)):
        ids = np.flatnonzero(parts.piece == p)
        if role == "rigid":  # nothing bends: every distance inside the piece is kept
            bend = np.abs(pdist(moved[ids][::3]) - pdist(user.mesh.vertices[ids][::3])).max()
            assert bend < 1e-9, (name, bend)
        if name == "M_Teeth":
            teeth_y.append((user.mesh.vertices[ids, 1].mean(), motion[ids].max()))
        if name.startswith("M_Sclera") or name.startswith("M_Iris"):
            assert motion[ids].max() < 1e-6, name  # eyeballs stay with the skull
    teeth_y.sort()
    lower, upper = [m for y, m in teeth_y[:16]], [m for y, m in teeth_y[16:]]
    assert max(upper) < 0.05 < 2.0 < min(lower), (upper, lower)  # mm: lower teeth go with the jaw, upper stay
    # lashes keep their place on the skin under them
    lash = np.flatnonzero(np.isin(parts.piece, [p for p, n in enumerate(parts.name) if n == "M_EyeLashes"]))
    skin_faces = user.mesh.faces[parts.skin[user.mesh.faces].all(axis=1)]
    before = SurfaceQuery(user.mesh.vertices, skin_faces).closest(user.mesh.vertices[lash])
    anchor = np.einsum("mk,mkc->mc", before.bary, moved[skin_faces[before.face]])  # the same skin point, moved
    np.testing.assert_allclose(np.linalg.norm(moved[lash] - anchor, axis=1), before.distance, atol=1e-9)
    assert np.linalg.norm(moved[lash] - user.mesh.vertices[lash], axis=1).max() > 0.2  # cm: the lids moved them
    roots = before.distance < 0.02  # cm: lash roots stay on the lid
    after = SurfaceQuery(moved, skin_faces).closest(moved[lash][roots])
    assert roots.sum() > 50 and after.distance.max() < 0.05


def test_transferred_presets_point_where_the_kits_own_expressions_do(model, person):
    """Direction of the transferred displacement against the kit's own shapes in its
    expression region (median cosine). The amplitude is the two rigs' own (MakeHuman's
    faceunits move less than ICT's: scripts/bench/bench_realheads.py reports the table)."""
    from eri3d.faces.presets import EXPRESSIONS

    data, user, reg = person
    for preset, floor in (("smile", 0.7), ("raised_eyebrows", 0.8)):
        moved = transfer_expression(model, reg, user.mesh, "erik", preset)
        ours = np.zeros((data.n_file_vertices, 3))
        ours[data.file_vertex[user.source_vertex]] = moved - user.mesh.vertices
        truth = ict_expression(EXPRESSIONS[preset])
        region = np.linalg.norm(truth, axis=1) > 0.1  # cm: ICT moves it more than 1 mm
        region[data.n_file_vertices :] = False
        a, b = ours[region], truth[region]
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-12)
        print(f"{preset}: median cosine {np.median(cos):.3f} over {region.sum()} vertices")
        assert np.median(cos) >= floor, preset


# --- bad landmarks fail fast, by name ---------------------------------------------------------


def test_landmarks_in_other_units_or_mirrored_are_refused_before_the_fit(model, ict_dir, landmarks):
    data = read_mesh(ict_dir / "generic_neutral_mesh.obj")
    points = data.file_positions()[landmarks]
    query = SurfaceQuery(data.vertices, data.faces)
    check_landmarks_on_surface(points, query)  # on the surface: fine
    with pytest.raises(
        InputError, match=r"off the mesh's surface .* 100x smaller than the mesh \(centimetres vs metres\?\)"
    ):
        check_landmarks_on_surface(points / 100.0, query)  # metres for a centimetre mesh
    with pytest.raises(InputError, match=r"10x larger than the mesh \(millimetres vs centimetres\?\)"):
        check_landmarks_on_surface(points * 10.0, query)
    with pytest.raises(FitError, match="mirrored left to right"):
        fit_landmarks(
            model, data.vertices, data.faces, landmarks[list(IBUG68_MIRROR)], landmark_vertices=data.file_positions()
        )
    with pytest.raises(FitError, match="iBUG-68 order"):
        fit_landmarks(
            model,
            data.vertices,
            data.faces,
            np.random.default_rng(1).permutation(landmarks),
            landmark_vertices=data.file_positions(),
        )


def test_a_landmark_index_of_an_unused_vertex_is_refused(model):
    head = model.mesh("default", "neutral", subdivisions=0)
    positions = np.r_[head.vertices, [[np.nan] * 3]]
    idx = np.r_[model.landmark_indices[:-1], len(head.vertices)]
    with pytest.raises(InputError, match="no face of the mesh uses"):
        fit_landmarks(model, head.vertices, head.faces, idx, landmark_vertices=positions)
