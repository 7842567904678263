"""Bring your own expression (issue 23): A and A' as the user's meshes or rig, onto B.

Exactness where the maths is exact (A = B: Eq. 5 in texture space, any albedo); the
geometry carried vertex by vertex when A and B share a topology; rigs read from folders
and GLB morph targets; one-line errors naming the file.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from eri3d.errors import InputError
from eri3d.faces.albedo import skin_albedo
from eri3d.faces.model import load_face_model
from eri3d.geometry.mesh import TexturedMesh
from eri3d.io.meshfiles import MeshData, read_mesh, welded_normals, write_obj
from eri3d.io.rigs import arkit_name, parse_weights, read_rig
from eri3d.meshes.register import fit_landmarks
from eri3d.meshes.source import map_source_expression, pair_source, rig_source
from eri3d.meshes.unwrap import prepare_user_mesh
from eri3d.render.scene import default_scene
from eri3d.texture.bake import bake_irradiance

ICT = Path(__file__).parent / "data" / "ict"
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def model():
    return load_face_model()


def builtin_file(model, identity, expression="neutral", *, texture=None, subdivisions=1):
    """A built-in head as a user's file would hold it (metres; the model's vertex order)."""
    m = model.mesh(identity, expression, subdivisions=subdivisions)
    return MeshData(m.vertices, m.faces, uv=m.uv, normals=m.normals, texture=texture)


def test_arkit_names_and_weights():
    assert arkit_name("mouthSmile_L") == ("mouthSmileLeft", "")
    assert arkit_name("browInnerUp_R") == ("browInnerUp", "R")  # ICT splits the unsided blendshape
    assert arkit_name("jawOpen") == ("jawOpen", "") and arkit_name("nose") is None
    assert parse_weights("mouthSmile_L=0.8, browInnerUp=0.5") == {"mouthSmileLeft": 0.8, "browInnerUp": 0.5}
    for bad, match in (
        ("smile=1", "no ARKit"),
        ("jawOpen=2", r"in \[0, 1\]"),
        ("jawOpen=x", "a number"),
        ("", "no weights"),
    ):
        with pytest.raises(InputError, match=match):
            parse_weights(bad)


def test_a_equals_b_gives_a_primes_shading_in_texture_space_exactly(model):
    """Eq. 5 in texture space: with B = A (the same file) and B's texture its lit
    appearance, B's new texture is A' lit, albedo x E(A'), to float32 precision, for any
    albedo (here a random one, not a skin)."""
    rng = np.random.default_rng(3)
    size = 128
    albedo = rng.uniform(0.05, 1.0, (size, size, 3)).astype(np.float32)
    a = builtin_file(model, "erik", subdivisions=1)
    a_prime = builtin_file(model, "erik", "smile", subdivisions=1)
    scene = default_scene(128)
    user = prepare_user_mesh(a, size)
    # the scene's lights stand in the model frame: B is lit there (moved by its landmark similarity)
    sim = fit_landmarks(model, a.vertices, a.faces, model.landmark_indices).similarity

    def lit(vertices):
        v = sim.invert(vertices)
        mesh = TexturedMesh(v, user.mesh.faces, user.mesh.uv, welded_normals(v, user.mesh.faces))
        return albedo * bake_irradiance(mesh, user.uvmap, scene.lights, scene.ambient).astype(np.float32)

    b = MeshData(a.vertices, a.faces, uv=a.uv, normals=a.normals, texture=lit(user.mesh.vertices))
    result = map_source_expression(
        model, pair_source(a, a_prime), b, model.landmark_indices, scene, use="appearance", texture_size=size
    )
    assert result.geometry == "direct"
    cov = result.user.uvmap.coverage & result.eri.valid
    truth = lit(a_prime.vertices[result.user.source_vertex])
    err = np.abs(result.texture[cov] - truth[cov]) / np.maximum(truth[cov], 1e-6)
    print(f"A = B: max relative error {err.max():.2e} over {cov.sum()} texels")
    assert cov.sum() > 0.95 * result.user.uvmap.coverage.sum() and err.max() < 1e-5  # float32 products of float64 bakes
    np.testing.assert_allclose(result.mesh.vertices, a_prime.vertices, atol=1e-12)  # the geometry went along too


def test_shaded_direct_geometry_needs_no_eri_and_moves_b_by_as_motion(model):
    a, a_prime = builtin_file(model, "erik"), builtin_file(model, "erik", "smile")
    b = builtin_file(model, "diego", texture=skin_albedo("dark", size=64, model=model))
    result = map_source_expression(
        model, pair_source(a, a_prime), b, model.landmark_indices, default_scene(64), texture_size=64
    )
    np.testing.assert_allclose(
        result.mesh.vertices - result.user.mesh.vertices,
        (a_prime.vertices - a.vertices)[result.user.source_vertex],
        atol=1e-12,
    )
    assert np.all(result.eri.ratio == 1.0)  # the geometry carries A's whole shading change
    none = map_source_expression(
        model, pair_source(a, a_prime), b, model.landmark_indices, default_scene(64), texture_size=64, geometry="none"
    )
    np.testing.assert_array_equal(none.mesh.vertices, none.user.mesh.vertices)
    assert np.abs(np.log(none.eri.ratio[none.eri.valid])).max() > 0.05  # now the ERI carries it


def test_bad_sources_get_one_line_errors_naming_the_file(model, tmp_path):
    a = builtin_file(model, "erik", subdivisions=0)
    other = builtin_file(model, "erik", subdivisions=1)
    write_obj(tmp_path / "A.obj", a)
    write_obj(tmp_path / "A_prime.obj", other)
    with pytest.raises(InputError, match=r"A_prime\.obj: its topology differs from .*A\.obj"):
        pair_source(read_mesh(tmp_path / "A.obj"), read_mesh(tmp_path / "A_prime.obj"))
    write_obj(tmp_path / "same.obj", a)
    with pytest.raises(InputError, match=r"same\.obj: identical to the neutral A"):
        pair_source(read_mesh(tmp_path / "A.obj"), read_mesh(tmp_path / "same.obj"))
    rig = tmp_path / "rig"
    rig.mkdir()
    write_obj(rig / "mouthSmile_L.obj", a)
    with pytest.raises(InputError, match="no neutral mesh"):
        read_rig(rig)
    write_obj(rig / "neutral.obj", a)
    write_obj(rig / "happy.obj", a)
    with pytest.raises(InputError, match=r"happy\.obj: 'happy' is neither the neutral nor an ARKit"):
        read_rig(rig)
    (rig / "happy.obj").unlink()
    write_obj(rig / "jawOpen.obj", other)
    with pytest.raises(InputError, match=r"jawOpen\.obj: its topology differs"):
        read_rig(rig)
    with pytest.raises(InputError, match="geometry: 'direct' needs A and B of one topology"):
        map_source_expression(
            model,
            pair_source(a, builtin_file(model, "erik", "smile", subdivisions=0)),
            other,
            model.landmark_indices,
            default_scene(64),
            geometry="direct",
            texture_size=64,
        )


@pytest.fixture(scope="module")
def ict_rig(tmp_path_factory):
    """A rig folder in ICT's layout: the kit's piece as neutral.obj and ARKit-named shapes
    from the kit's own deltas (the piece keeps the kit's first 11,248 v lines)."""
    out = tmp_path_factory.mktemp("rig")
    text = gzip.decompress((ICT / "ict_piece.obj.gz").read_bytes()).decode().splitlines()
    (out / "ICTFaceModelMaterial.mtl").write_bytes((ICT / "ICTFaceModelMaterial.mtl").read_bytes())
    e = np.load(ICT / "expressions.npz")
    names = [str(n) for n in e["names"]]

    def write(name, delta):
        k = 0
        lines = []
        for line in text:
            if line.startswith("v "):
                p = np.array(line.split()[1:4], float) + (delta[k] if k < 11248 else 0.0)
                line = "v {:.6f} {:.6f} {:.6f}".format(*p)
                k += 1
            lines.append(line)
        (out / f"{name}.obj").write_text("\n".join(lines) + "\n")

    write("neutral", np.zeros((11248, 3)))
    for shape in ("mouthSmile_L", "mouthSmile_R", "browInnerUp_L", "browInnerUp_R"):
        write(shape, e["deltas_10um"][names.index(shape)][:11248] / 1000.0)
    return out


def test_a_rig_folder_gives_its_shapes_at_arkit_weights(ict_rig):
    rig = read_rig(ict_rig)
    assert set(rig.keys) == {"mouthSmile_L", "mouthSmile_R", "browInnerUp_L", "browInnerUp_R"}
    assert rig.keys["browInnerUp_L"] == ("browInnerUp", "L")
    e = np.load(ICT / "expressions.npz")
    names = [str(n) for n in e["names"]]
    src = rig_source(rig, {"mouthSmileLeft": 0.5, "browInnerUp": 1.0, "jawOpen": 0.3})
    assert src.missing == ("jawOpen",)  # the rig has no jaw shape: left out, said
    want = np.zeros((rig.neutral.n_file_vertices, 3))
    want[:11248] = (
        0.5 * e["deltas_10um"][names.index("mouthSmile_L")]
        + e["deltas_10um"][names.index("browInnerUp_L")]
        + e["deltas_10um"][names.index("browInnerUp_R")]
    )[:11248] / 1000.0
    got = np.zeros_like(want)
    got[rig.neutral.file_vertex] = src.displacement
    used = np.isfinite(rig.neutral.file_positions()).all(axis=1)  # the piece keeps v lines no face uses
    np.testing.assert_allclose(got[used], want[used], atol=2e-6)  # the OBJ's 6 decimals
    with pytest.raises(InputError, match="has none of the blendshapes"):
        rig_source(rig, {"jawOpen": 1.0})


def test_a_glb_rig_is_read_from_its_morph_targets(model, tmp_path):
    """eri3d's own wrinkle GLB (52 sparse morph targets, extras.targetNames) read back as a rig."""
    from eri3d.texture.wrinkle_export import encode_wrinkle_glb
    from eri3d.texture.wrinklemaps import bake_wrinkle_maps

    maps = bake_wrinkle_maps(model, "diego", size=64, subdivisions=1, names=("mouthSmileLeft", "jawOpen"))
    (tmp_path / "rig.glb").write_bytes(encode_wrinkle_glb(model, maps, subdivisions=1))
    rig = read_rig(tmp_path / "rig.glb")
    assert len(rig.keys) == 52
    smooth = model.mesh("diego", "neutral", subdivisions=1, wrinkles=False)
    smile = model.mesh("diego", {"mouthSmileLeft": 1.0}, subdivisions=1, wrinkles=False)
    np.testing.assert_allclose(rig.deltas["mouthSmileLeft"], smile.vertices - smooth.vertices, atol=1e-6)  # float32


def test_map3d_takes_a_users_pair_and_a_rig(model, ict_rig, tmp_path):
    from typer.testing import CliRunner

    from eri3d.app.cli import app

    marks = ICT / "landmarks68.json"
    runner = CliRunner()
    out = tmp_path / "out"
    args = [
        "map3d",
        "--source-rig",
        str(ict_rig),
        "--weights",
        "smile",
        "--target",
        str(ict_rig / "neutral.obj"),
        "--landmarks",
        str(marks),
        "--out",
        str(out),
        "--texture-size",
        "128",
        "--size",
        "96",
        "--subdivisions",
        "1",
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "scores.json").read_text())
    assert doc["geometry"] == "direct" and doc["weights"]["mouthSmileLeft"] == pytest.approx(0.85)
    moved = read_mesh(out / "B_prime.obj")
    base = read_mesh(ict_rig / "neutral.obj")
    assert moved.n_file_vertices == base.n_file_vertices
    assert np.nanmax(np.abs(moved.file_positions() - base.file_positions())[:11248]) > 0.1  # cm: the smile moved it
    bad = runner.invoke(
        app, ["map3d", "--source", str(ict_rig / "neutral.obj"), "--target", "diego", "--out", str(tmp_path / "x")]
    )
    assert bad.exit_code == 2 and "--source-expression" in bad.output


def test_a_builtin_target_gets_its_exact_fit(model):
    """builtin_registration: every vertex of a built-in target maps onto its own position on
    the identity's own mesh (no fit, no slip); another mesh is refused."""
    from eri3d.meshes.source import builtin_as_mesh
    from eri3d.meshes.transfer import builtin_registration

    data, _ = builtin_as_mesh(model, "diego", 1, 32)
    user = prepare_user_mesh(data, 32)
    reg = builtin_registration(model, "diego", user, 1)
    np.testing.assert_allclose(reg.vertex_map.interpolate(reg.faces, reg.fitted), user.mesh.vertices, atol=1e-12)
    assert reg.vertex_map.mapped.all() and reg.similarity.scale == 1.0
    with pytest.raises(InputError, match="not the built-in 'erik'"):
        builtin_registration(model, "erik", user, 1)


def test_blenders_mapping_takes_the_users_pair_and_rig_as_map3d_does(ict_rig, tmp_path):
    """The add-on's call (eri3d.app.blender_cmd.map_mesh_file) with your own source gives the
    very texture `eri3d map3d --source-rig` / `--source A --source-expression A'` gives on
    the same file (the add-on runs it on Blender's OBJ export; tests/test_blender.py)."""
    from typer.testing import CliRunner

    from eri3d.app.blender_cmd import map_mesh_file
    from eri3d.app.cli import app

    marks = ICT / "landmarks68.json"
    target = ict_rig / "neutral.obj"
    common = ["--texture-size", "128", "--subdivisions", "1", "--size", "64"]
    cases = {
        "rig": ({"source_rig": ict_rig, "weights": "smile"}, ["--source-rig", str(ict_rig), "--weights", "smile"]),
        "pair": (
            {"source_mesh": target, "source_expression_mesh": ict_rig / "mouthSmile_L.obj"},
            ["--source", str(target), "--source-expression", str(ict_rig / "mouthSmile_L.obj")],
        ),
    }
    for name, (kwargs, args) in cases.items():
        done = map_mesh_file(target, marks, tmp_path / f"addon_{name}", texture_size=128, subdivisions=1, **kwargs)
        assert done["residual"] is None and done["textures"]  # one topology: A's motion carried directly
        cli = tmp_path / f"cli_{name}"
        result = CliRunner().invoke(
            app, ["map3d", *args, "--target", str(target), "--landmarks", str(marks), "-o", str(cli), *common]
        )
        assert result.exit_code == 0, result.output
        ours, theirs = np.load(tmp_path / f"addon_{name}" / "texture_linear.npz"), np.load(cli / "texture_linear.npz")
        assert sorted(ours.files) == sorted(theirs.files)
        for key in ours.files:
            np.testing.assert_array_equal(ours[key], theirs[key], err_msg=f"{name}: {key}")
    with pytest.raises(InputError, match="not yet supported with your own source"):
        map_mesh_file(target, "auto", tmp_path / "auto", source_rig=ict_rig)
