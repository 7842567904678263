"""Per-blendshape wrinkle maps (issue 14): composed ERIs are exactly 1 at weight 0 and the
baked map at weight 1, beat geometry alone against ground truth at combined weights, and
the normal-map deltas relight where the ERI cannot. Small setting: 256^2, level 1."""

import numpy as np
import pytest

from eri3d.faces.model import load_face_model
from eri3d.faces.presets import EXPRESSIONS
from eri3d.texture import bake_ratio, uv_rasterize
from eri3d.texture import wrinklemaps as wm

SIZE, SUB = 256, 1


@pytest.fixture(scope="module")
def model():
    return load_face_model()


@pytest.fixture(scope="module")
def maps(model):
    return wm.bake_wrinkle_maps(model, "default", size=SIZE, subdivisions=SUB)


def test_creasing_blendshapes_are_the_wrinkle_drivers(model):
    names = wm.creasing_blendshapes(model.blendshape_names)
    assert "browInnerUp" in names and "mouthSmileLeft" in names and "noseSneerRight" in names
    assert "jawOpen" not in names and "eyeBlinkLeft" not in names
    assert wm.blendshape_gain("noseSneerLeft") == 2.5 and wm.blendshape_gain("jawOpen") == 0.0


@pytest.mark.parametrize("mode", ["product", "saturating"])
def test_weight_zero_composes_to_exactly_one(maps, mode):
    r = wm.compose(maps, {n: 0.0 for n in maps.names}, mode=mode)
    assert r.dtype == np.float32 and r.shape == (SIZE, SIZE)
    assert np.all(r == 1.0)
    assert np.all(wm.compose(maps, {"jawOpen": 1.0}, mode=mode) == 1.0)  # no map: no crease


@pytest.mark.parametrize("name", ["browInnerUp", "noseSneerLeft", "mouthSmileRight"])
def test_single_blendshape_at_one_reproduces_its_baked_map(model, maps, name):
    for mode in ("product", "saturating"):
        assert np.array_equal(wm.compose(maps, {name: 1.0}, mode=mode), maps.ratio(name))
    # and that map is the detail ERI of eri3d.texture (Eq. 4 per texel) to float32 rounding
    smooth = model.mesh("default", {name: 1.0}, wrinkles=False, subdivisions=SUB)
    wrinkled = model.mesh("default", {name: 1.0}, wrinkles=True, subdivisions=SUB)
    ref = bake_ratio(smooth, wrinkled, wm.CANONICAL_RIG, uv_rasterize(smooth, SIZE), ambient=wm.CANONICAL_AMBIENT)
    ok = ref.valid & maps.valid
    np.testing.assert_allclose(maps.ratio(name)[ok], ref.ratio[ok], rtol=2e-6)
    assert np.abs(maps.log_ratio[maps.names.index(name)]).max() > 0.02  # it does crease


def test_maps_are_exactly_one_outside_the_wrinkles(model, maps):
    from scipy import ndimage

    regions = wm.family_regions(model, SIZE, {"browInnerUp": 1.0})
    # the window on the texels, grown by the normals' one-ring (a level-1 triangle spans texels)
    outside = ~ndimage.binary_dilation(regions["forehead"], iterations=8)
    assert np.all(maps.log_ratio[maps.names.index("browInnerUp")][outside] == 0.0)


@pytest.mark.parametrize("expression", ["smile", "frown", "sad", "frown_on_smile"])
def test_composed_maps_beat_geometry_alone_against_ground_truth(model, maps, expression):
    """Product composition at the presets' weights, shading PSNR in each driven wrinkle
    family's region against the wrinkled mesh of the combined expression."""
    err = wm.composition_error(model, maps, EXPRESSIONS[expression], modes=("product",))
    assert "all" in err
    for region, row in err.items():
        assert row["product"] > row["geometry"] + 2.0, (region, row)


@pytest.mark.parametrize(
    "weights",
    [{"browDownLeft": 0.5}, {"browInnerUp": 0.6, "browOuterUpLeft": 0.6}, {"mouthFrownLeft": 0.4}],
)
def test_composed_maps_beat_geometry_for_singles_and_pairs(model, maps, weights):
    err = wm.composition_error(model, maps, weights)
    for region, row in err.items():
        assert max(row["product"], row["saturating"]) > row["geometry"], (region, row)


def test_pair_correction_is_exact_at_the_pair_and_helps_nearby(model):
    pair = ("cheekSquintLeft", "mouthSmileLeft")
    m = wm.bake_wrinkle_maps(model, size=SIZE, subdivisions=SUB, names=pair, pairs=[pair])
    smooth = model.mesh("default", dict.fromkeys(pair, 1.0), wrinkles=False, subdivisions=SUB)
    wrinkled = model.mesh("default", dict.fromkeys(pair, 1.0), wrinkles=True, subdivisions=SUB)
    ref = bake_ratio(smooth, wrinkled, wm.CANONICAL_RIG, uv_rasterize(smooth, SIZE), ambient=wm.CANONICAL_AMBIENT)
    ok = ref.valid & m.valid
    r = wm.compose(m, dict.fromkeys(pair, 1.0))
    np.testing.assert_allclose(r[ok], ref.ratio[ok], rtol=1e-5)
    err = wm.composition_error(model, m, dict.fromkeys(pair, 0.7), modes=("product",))
    assert err["all"]["product+pairs"] > err["all"]["product"]


def test_normal_map_relights_the_eri_does_not(model):
    """Under the baking rig both carriers are exact; under a different rig the normal map
    still is (same normals), the ERI is not (it holds the old rig's shading ratio)."""
    r = wm.relight_comparison(model, "browInnerUp", size=SIZE, subdivisions=SUB)
    assert r["psnr_eri_bake"] > 100 and r["psnr_normal_map_bake"] > 100
    assert r["psnr_normal_map"] > 100
    assert r["psnr_eri"] < r["psnr_normal_map"] - 50


def test_bad_weights_are_refused(maps):
    from eri3d.errors import InputError

    with pytest.raises(InputError, match="weight"):
        wm.compose(maps, {"browInnerUp": 1.5})
    with pytest.raises(InputError, match="mode"):
        wm.compose(maps, {}, mode="sum")


# -- export ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def glb(model, maps):
    from eri3d.faces.albedo import skin_albedo
    from eri3d.texture.wrinkle_export import encode_wrinkle_glb

    return encode_wrinkle_glb(model, maps, albedo=skin_albedo("medium", size=SIZE, model=model), subdivisions=0)


def test_glb_is_structurally_valid_and_names_round_trip(model, maps, glb, tmp_path):
    pygltflib = pytest.importorskip("pygltflib")
    g = pygltflib.GLTF2.load_from_bytes(glb)
    blob = g.binary_blob()
    assert len(blob) == g.buffers[0].byteLength
    for view in g.bufferViews:
        assert view.byteOffset % 4 == 0 and view.byteOffset + view.byteLength <= len(blob)
    for acc in g.accessors:
        size = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[acc.type] * 4
        if acc.bufferView is not None:
            assert acc.count * size <= g.bufferViews[acc.bufferView].byteLength
        if acc.sparse is not None:  # the morph targets
            assert acc.sparse.count * size <= g.bufferViews[acc.sparse.values.bufferView].byteLength
    prim = g.meshes[0].primitives[0]
    n = g.accessors[prim.attributes.POSITION].count
    assert len(prim.targets) == 52 and all(g.accessors[t["POSITION"]].count == n for t in prim.targets)
    assert g.meshes[0].extras["targetNames"] == list(model.blendshape_names)
    desc = g.extras["eri3d_wrinkle_maps"]
    assert [m["blendshape"] for m in desc["maps"]] == list(maps.names)
    assert all(g.textures[m["gltf_texture"]].name.startswith("wrinkle_") for m in desc["maps"])
    # morph targets move the vertices as the model's blendshapes do (all 52, exactly:
    # test_glb_sparse_morph_targets_decode_to_the_dense_deltas)
    acc = g.accessors[prim.targets[model.blendshape_names.index("jawOpen")]["POSITION"]]
    d = np.zeros((acc.count, 3), np.float32)
    sp = acc.sparse
    iv, vv = g.bufferViews[sp.indices.bufferView], g.bufferViews[sp.values.bufferView]
    d[np.frombuffer(blob, {5123: np.uint16, 5125: np.uint32}[sp.indices.componentType], sp.count, iv.byteOffset)] = (
        np.frombuffer(blob, np.float32, sp.count * 3, vv.byteOffset).reshape(-1, 3)
    )
    ref = model.mesh("default", {"jawOpen": 1.0}, wrinkles=False, subdivisions=0).vertices
    base = model.mesh("default", "neutral", subdivisions=0).vertices
    np.testing.assert_allclose(d, ref - base, atol=1e-6)
    # trimesh reads the names too (it loads no morph targets, sparse or not)
    import trimesh

    path = tmp_path / "head.glb"
    path.write_bytes(glb)
    geom = next(iter(trimesh.load(path).geometry.values()))
    assert list(geom.metadata["targetNames"]) == list(model.blendshape_names)


def test_glb_wrinkle_textures_decode_to_the_maps(maps, glb):
    pygltflib = pytest.importorskip("pygltflib")
    import io

    from PIL import Image

    from eri3d.texture.wrinkle_export import LOG_RANGE, decode_log_maps

    g = pygltflib.GLTF2.load_from_bytes(glb)
    blob = g.binary_blob()
    desc = g.extras["eri3d_wrinkle_maps"]
    tex = sorted({m["gltf_texture"] for m in desc["maps"]})
    ims = []
    for t in tex:
        v = g.bufferViews[g.images[g.textures[t].source].bufferView]
        ims.append(np.asarray(Image.open(io.BytesIO(blob[v.byteOffset : v.byteOffset + v.byteLength]))))
    dec = decode_log_maps(ims, len(maps.names))
    # half a companded step: |d logR| <= sqrt(|logR| L) / 127 + L / (2 127^2)
    bound = np.sqrt(np.abs(maps.log_ratio) * LOG_RANGE) / 127 + LOG_RANGE / (2 * 127**2) + 1e-6
    assert np.all(np.abs(dec - maps.log_ratio) <= bound)
    assert np.all(dec[maps.log_ratio == 0] == 0.0)  # no crease stays exactly 1


def test_glb_texture_sampled_at_a_vertexs_texcoord_is_its_albedo(model, maps):
    """glTF's v points down: the GLB's base colour sampled at a vertex's TEXCOORD_0 (image
    row ``v H``) is the albedo at that vertex's texel in eri3d's convention (row ``(1 - v) H``).
    An albedo whose red channel encodes the texel row tells a flipped v from a right one."""
    import io

    from PIL import Image

    from eri3d.core.color import srgb_to_linear
    from eri3d.texture.wrinkle_export import encode_wrinkle_glb

    n = 64
    rows, cols = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    albedo = np.stack([(rows + 0.5) / n, (cols + 0.5) / n, np.full((n, n), 0.5)], axis=-1).astype(np.float32)
    doc, blob = _glb_chunks(encode_wrinkle_glb(model, maps, albedo=albedo, subdivisions=0))
    prim = doc["meshes"][0]["primitives"][0]
    acc = doc["accessors"][prim["attributes"]["TEXCOORD_0"]]
    view = doc["bufferViews"][acc["bufferView"]]
    st = np.frombuffer(blob, np.float32, 2 * acc["count"], view["byteOffset"] + acc.get("byteOffset", 0))
    st = st.reshape(-1, 2)
    tex = doc["materials"][prim["material"]]["pbrMetallicRoughness"]["baseColorTexture"]["index"]
    iv = doc["bufferViews"][doc["images"][doc["textures"][tex]["source"]]["bufferView"]]
    image = srgb_to_linear(
        np.asarray(Image.open(io.BytesIO(blob[iv["byteOffset"] : iv["byteOffset"] + iv["byteLength"]]))) / 255.0
    )
    uv = model.mesh("default", "neutral", subdivisions=0).uv
    far = np.abs(uv[:, 1] - 0.5) > 0.2  # v far from the middle: a flip moves these by > 0.4
    assert far.sum() > 100
    gl_row = np.clip((st[far, 1] * n).astype(int), 0, n - 1)  # glTF: image row = v_gl * H
    gl_col = np.clip((st[far, 0] * n).astype(int), 0, n - 1)
    sampled = image[gl_row, gl_col]
    expected_row = (1.0 - uv[far, 1]) * n  # eri3d: texel row = (1 - v) H
    np.testing.assert_allclose(sampled[:, 0] * n, expected_row, atol=1.5)  # within a texel (and 8 bits)
    np.testing.assert_allclose(sampled[:, 1] * n, uv[far, 0] * n, atol=1.5)


def _glb_chunks(glb: bytes) -> tuple[dict, bytes]:
    """The JSON and BIN chunks of a GLB, read by hand (no glTF library)."""
    import json
    import struct

    magic, version, total = struct.unpack_from("<4sII", glb)
    assert magic == b"glTF" and version == 2 and total == len(glb)
    jlen, jtype = struct.unpack_from("<I4s", glb, 12)
    blen, btype = struct.unpack_from("<I4s", glb, 20 + jlen)
    assert jtype == b"JSON" and btype == b"BIN\x00"
    return json.loads(glb[20 : 20 + jlen]), glb[28 + jlen : 28 + jlen + blen]


def _read_accessor(doc: dict, blob: bytes, index: int) -> np.ndarray:
    """(count, 3) float32 of a tightly packed VEC3 accessor, resolving glTF 2.0 sparse
    substitution (spec 3.6.2.3): the bufferView's data or zeros, then values at indices."""
    acc = doc["accessors"][index]
    assert acc["type"] == "VEC3" and acc["componentType"] == 5126 and "byteOffset" not in acc
    n = acc["count"]
    if "bufferView" in acc:
        view = doc["bufferViews"][acc["bufferView"]]
        assert "byteStride" not in view and view["byteLength"] == 12 * n
        out = np.frombuffer(blob, np.float32, 3 * n, view["byteOffset"]).reshape(n, 3).copy()
    else:
        out = np.zeros((n, 3), np.float32)
    if "sparse" in acc:
        sp = acc["sparse"]
        k = sp["count"]
        assert k >= 1
        iview, vview = doc["bufferViews"][sp["indices"]["bufferView"]], doc["bufferViews"][sp["values"]["bufferView"]]
        assert "target" not in iview and "target" not in vview  # the spec forbids it for sparse views
        idx = np.frombuffer(
            blob,
            {5121: np.uint8, 5123: np.uint16, 5125: np.uint32}[sp["indices"]["componentType"]],
            k,
            iview["byteOffset"],
        )
        assert np.all(np.diff(idx.astype(np.int64)) > 0) and idx[-1] < n  # strictly increasing, in range
        out[idx] = np.frombuffer(blob, np.float32, 3 * k, vview["byteOffset"]).reshape(k, 3)
    return out


def _morph_deltas(model, subdivisions: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    base = model.mesh("default", "neutral", wrinkles=False, subdivisions=subdivisions)
    out = {}
    for n in model.blendshape_names:
        m = model.mesh("default", {n: 1.0}, wrinkles=False, subdivisions=subdivisions)
        out[n] = ((m.vertices - base.vertices).astype(np.float32), (m.normals - base.normals).astype(np.float32))
    return out


def test_glb_sparse_morph_targets_decode_to_the_dense_deltas(model, maps, glb):
    """Every one of the 52 targets, decoded with numpy from the GLB's JSON and BIN chunks,
    equals the model's dense float32 POSITION and NORMAL deltas exactly (tolerance 0: only
    exactly-zero rows are left out); each is sparse over the vertices where either delta is
    non-zero, POSITION min / max are the decoded array's, and the morph data is < 1/3 dense."""
    from eri3d.texture.wrinkle_export import encode_wrinkle_glb

    doc, blob = _glb_chunks(glb)
    prim = doc["meshes"][0]["primitives"][0]
    names = doc["meshes"][0]["extras"]["targetNames"]
    assert names == list(model.blendshape_names) and len(prim["targets"]) == 52
    nvert = doc["accessors"][prim["attributes"]["POSITION"]]["count"]
    deltas = _morph_deltas(model, 0)
    stored = 0
    for name, target in zip(names, prim["targets"]):
        dp, dn = deltas[name]
        pos, nrm = _read_accessor(doc, blob, target["POSITION"]), _read_accessor(doc, blob, target["NORMAL"])
        assert np.array_equal(pos, dp) and np.array_equal(nrm, dn), name
        pa, na = doc["accessors"][target["POSITION"]], doc["accessors"][target["NORMAL"]]
        assert pa["min"] == [float(x) for x in dp.min(0)] and pa["max"] == [float(x) for x in dp.max(0)]
        changed = np.any(dp != 0, 1) | np.any(dn != 0, 1)
        assert "bufferView" not in pa and pa["sparse"]["count"] == na["sparse"]["count"] == changed.sum(), name
        assert pa["sparse"]["indices"] == na["sparse"]["indices"]  # one index view per target
        stored += changed.sum()
    assert stored / (52 * nvert) < 0.3  # blendshapes move a part of the face
    dense = encode_wrinkle_glb(model, maps, subdivisions=0, sparse=False)
    ddoc, dblob = _glb_chunks(dense)
    for name, target in zip(names, ddoc["meshes"][0]["primitives"][0]["targets"]):
        assert "sparse" not in ddoc["accessors"][target["POSITION"]]
        assert np.array_equal(_read_accessor(ddoc, dblob, target["POSITION"]), deltas[name][0])
    assert len(glb) < len(dense) - 2 * 52 * 24 * nvert / 3


class _ToyModel:
    """A 6 x 6 vertex grid with three blendshapes: one that moves nothing, one that lifts
    every vertex, one that lifts a corner (its normals change on the adjacent ring)."""

    blendshape_names = ("still", "lift", "corner")

    def mesh(self, identity="default", expression="neutral", *, wrinkles=False, subdivisions=0):
        from eri3d.geometry.mesh import TexturedMesh
        from eri3d.geometry.subdivision import vertex_normals

        u, v = np.meshgrid(np.linspace(0, 1, 6), np.linspace(0, 1, 6))
        uv = np.c_[u.ravel(), v.ravel()]
        pos = np.c_[0.1 * uv - 0.05, np.zeros(36)]
        w = {} if expression == "neutral" else expression
        pos[:, 2] += 0.01 * w.get("lift", 0.0)
        pos[0, 2] += 0.02 * w.get("corner", 0.0)
        q = np.arange(36).reshape(6, 6)[:-1, :-1].ravel()
        faces = np.r_[np.c_[q, q + 1, q + 7], np.c_[q, q + 7, q + 6]]
        return TexturedMesh(pos, faces, uv, vertex_normals(pos, faces))


@pytest.fixture(scope="module")
def toy_glb():
    from eri3d.texture.wrinkle_export import encode_wrinkle_glb

    toy = wm.WrinkleMaps(("corner",), np.zeros((1, 8, 8), np.float32), np.ones((8, 8), bool), np.ones(1))
    return encode_wrinkle_glb(_ToyModel(), toy, subdivisions=0)


def test_glb_targets_fall_back_to_dense_and_to_zeros(toy_glb):
    """A target that changes every vertex is dense (sparse would be larger); one that
    changes none has neither bufferView nor sparse (sparse.count must be >= 1: the spec's
    all-zeros accessor); a local one is sparse. All decode to the deltas exactly."""
    doc, blob = _glb_chunks(toy_glb)
    toy = _ToyModel()
    base = toy.mesh()
    kinds = {}
    for name, target in zip(toy.blendshape_names, doc["meshes"][0]["primitives"][0]["targets"]):
        m = toy.mesh(expression={name: 1.0})
        for attr, ref in (("POSITION", m.vertices - base.vertices), ("NORMAL", m.normals - base.normals)):
            acc = doc["accessors"][target[attr]]
            assert np.array_equal(_read_accessor(doc, blob, target[attr]), ref.astype(np.float32)), (name, attr)
            kinds[name, attr] = "dense" if "bufferView" in acc else "sparse" if "sparse" in acc else "zeros"
        pmin, pmax = doc["accessors"][target["POSITION"]]["min"], doc["accessors"][target["POSITION"]]["max"]
        assert pmin == [float(x) for x in (m.vertices - base.vertices).astype(np.float32).min(0)]
        assert pmax == [float(x) for x in (m.vertices - base.vertices).astype(np.float32).max(0)]
    assert kinds == {
        ("still", "POSITION"): "zeros",
        ("still", "NORMAL"): "zeros",
        ("lift", "POSITION"): "dense",
        ("lift", "NORMAL"): "dense",
        ("corner", "POSITION"): "sparse",
        ("corner", "NORMAL"): "sparse",
    }
    corner = doc["accessors"][doc["meshes"][0]["primitives"][0]["targets"][2]["NORMAL"]]["sparse"]
    assert corner["count"] == 4 and corner["indices"]["componentType"] == 5123  # the corner + its 3 neighbours


def test_sparse_indices_widen_past_uint16():
    from eri3d.texture.wrinkle_export import _Buffer

    for n, comp in ((65536, 5123), (65537, 5125)):
        d = np.zeros((n, 3), np.float32)
        d[[0, n - 1]] = 1e-3
        buf = _Buffer()
        acc = buf.accessors[buf.morph_target({"POSITION": d})["POSITION"]]
        assert acc["sparse"]["indices"]["componentType"] == comp and acc["sparse"]["count"] == 2
        view = buf.views[acc["sparse"]["indices"]["bufferView"]]
        idx = np.frombuffer(bytes(buf.data), {5123: np.uint16, 5125: np.uint32}[comp], 2, view["byteOffset"])
        assert list(idx) == [0, n - 1]


@pytest.mark.parametrize("which", ["glb", "toy_glb"])
def test_glb_passes_the_khronos_validator(which, request, tmp_path):
    """Runs the ``gltf-validator`` npm package when it is installed (ERI3D_GLTF_VALIDATOR =
    the folder holding its node_modules); skipped otherwise. ``toy_glb`` holds the dense and
    the all-zeros morph-target forms, ``glb`` the sparse ones."""
    import json
    import os
    import shutil
    import subprocess

    folder = os.environ.get("ERI3D_GLTF_VALIDATOR")
    if not folder or not shutil.which("node") or not os.path.isdir(os.path.join(folder, "node_modules")):
        pytest.skip("gltf-validator not installed (set ERI3D_GLTF_VALIDATOR)")
    path = tmp_path / "head.glb"
    path.write_bytes(request.getfixturevalue(which))
    js = (
        "const v=require('gltf-validator');const d=new Uint8Array(require('fs').readFileSync(process.argv[1]));"
        "v.validateBytes(d).then(r=>console.log(JSON.stringify(r.issues)))"
    )
    out = subprocess.run(["node", "-e", js, str(path)], cwd=folder, capture_output=True, text=True, check=True)
    issues = json.loads(out.stdout)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]


# -- eri3d animate ---------------------------------------------------------------------


@pytest.mark.gl
def test_animate_writes_a_video_of_the_track_and_is_stable(tmp_path):
    import json

    import imageio.v3 as iio
    from typer.testing import CliRunner

    from eri3d.app.cli import app
    from eri3d.io.assets import assets_dir

    track = tmp_path / "track.csv"
    lines = (assets_dir() / "examples" / "sample_track.csv").read_text().splitlines()
    track.write_text("\n".join([lines[0], lines[0 + 1], lines[8 + 1], lines[18 + 1]]) + "\n")  # neutral, smile, frown
    out = tmp_path / "anim"
    args = ["animate", str(track), "--target", "diego", "--out", str(out), "--size", "96"]
    res = CliRunner().invoke(app, [*args, "--texture-size", "256", "--subdivisions", "1", "--fps", "6"])
    assert res.exit_code == 0, res.output
    frames = list(iio.imiter(out / "video.mp4"))
    assert len(frames) == 3 and frames[0].shape == (96 + 32, 3 * 96, 3)  # under a 32-px title strip
    doc = json.loads((out / "scores.json").read_text())
    assert doc["frames"] == 3 and len(doc["per_frame"]) == 3
    st = doc["stability"]
    assert st["static_texels"] > 0 and st["max_static_log_step"] == 0.0  # static skin never flickers
    assert st["max_step_over_lipschitz_bound"] <= 1.0
    for row in doc["per_frame"][1:]:  # smile, frown: the maps beat geometry alone where they crease
        assert row["psnr_eri_region"] > row["psnr_geometry_region"]


def test_animate_panels_from_one_untextured_render_equal_textured_renders(renderer, model):
    """animate renders the smooth surface once, untextured, and makes the geometry-only and
    the wrinkle-map panels by sampling each albedo at the pixels' uv: the same pixels as a
    render with that texture, to float32 rounding."""
    from dataclasses import replace

    from eri3d.app.animate_cmd import textured_panels
    from eri3d.faces import skin_albedo
    from eri3d.render import Scene, front_camera

    albedo = skin_albedo("medium", size=256, model=model)
    ratio = np.exp(np.random.default_rng(0).normal(0, 0.2, (256, 256))).astype(np.float32)
    mesh = model.mesh("diego", "smile", wrinkles=False, subdivisions=1)
    scene = Scene(front_camera(96), lights=wm.CANONICAL_RIG, ambient=wm.CANONICAL_AMBIENT)
    shading = scene.render(renderer, mesh, albedo=False, passes=("uv", "depth"))
    panels = textured_panels(shading, albedo, albedo * ratio[..., None])
    for tex, panel in zip((albedo, albedo * ratio[..., None]), panels):
        ref = scene.render(renderer, replace(mesh, texture=tex.astype(np.float32)))
        np.testing.assert_array_equal(panel.mask, ref.mask)
        np.testing.assert_allclose(panel.color, ref.color, rtol=2e-6, atol=1e-7)
        assert panel.color[ref.mask].min() > 0


def _preview(tmp_path, rows=(1, 9, 19)):
    """``eri3d animate --preview`` of three rows of the sample track (neutral, smile, frown)."""
    from typer.testing import CliRunner

    from eri3d.app.cli import app
    from eri3d.io.assets import assets_dir

    track = tmp_path / "track.csv"
    lines = (assets_dir() / "examples" / "sample_track.csv").read_text().splitlines()
    track.write_text("\n".join([lines[0], *(lines[r] for r in rows)]) + "\n")
    out = tmp_path / "preview"
    args = ["animate", str(track), "--preview", "--target", "diego", "--out", str(out), "--fps", "4"]
    res = CliRunner().invoke(app, [*args, "--texture-size", "256", "--subdivisions", "1"])
    assert res.exit_code == 0, res.output
    return track, out


def test_animate_preview_writes_the_glb_and_a_page_that_carries_the_track(tmp_path, model):
    """--preview renders no frames: a GLB with the morphs and maps, and the viewer page with
    every frame's weights embedded (as read from the track)."""
    import json
    import re

    from eri3d.app.animate_cmd import read_track

    track, out = _preview(tmp_path)
    assert sorted(p.name for p in out.iterdir()) == ["head.glb", "preview.html"]
    assert (out / "head.glb").read_bytes()[:4] == b"glTF"
    page = (out / "preview.html").read_text()
    cfg = json.loads(re.search(r'<script type="application/json" id="wm-data">(.*?)</script>', page, re.S).group(1))
    times, frames = read_track(track, model.blendshape_names)
    got = cfg["track"]
    assert got["fps"] == 4.0 and got["timecodes"] == times and len(got["weights"]) == 3
    assert set(got["names"]) == {n for f in frames for n in f}
    for f, row in zip(frames, got["weights"]):
        assert row == pytest.approx([round(f.get(n, 0.0), 4) for n in got["names"]], abs=1e-12)


@pytest.mark.slow
def test_animate_preview_plays_the_track_in_the_browser(tmp_path, model):
    """In headless Chromium the page plays the track (the frame shown advances on its own),
    and a frame shown sets every morph to that frame's weight and creases where the maps do."""
    import io

    from PIL import Image

    from eri3d.app import browser
    from eri3d.app.animate_cmd import read_track

    if browser.available():
        pytest.skip(browser.available())
    track, out = _preview(tmp_path)
    _, frames = read_track(track, model.blendshape_names)
    with browser.chromium() as d:
        d.set_window_size(1000, 720)
        d.get((out / "preview.html").resolve().as_uri())
        browser.wait_for(d, "return window.wmReady === true && window.wmFrame >= 0")
        seen = {d.execute_script("return window.wmFrame")}
        browser.wait_for(d, f"return window.wmFrame !== {seen.pop()}")  # 4 frames/s: it moves on by itself
        shots = []
        for i in (0, 1):
            d.execute_script(f"window.wmShowFrame({i})")
            browser.wait_for(d, "return window.wmReady === true")
            infl = d.execute_script(
                "const m = window.wmMesh; const o = {};"
                "for (const [n, i] of Object.entries(m.morphTargetDictionary)) o[n] = m.morphTargetInfluences[i];"
                "return o;"
            )
            for name in model.blendshape_names:
                assert infl[name] == pytest.approx(round(frames[i].get(name, 0.0), 4), abs=1e-6), (i, name)
            shots.append(np.asarray(Image.open(io.BytesIO(d.get_screenshot_as_png())).convert("RGB")).astype(int))
        assert browser.console_problems(d) == []
        assert browser.external_requests(d) == []
    assert np.abs(shots[1] - shots[0]).sum(-1).max() > 30  # the smile frame moves and creases the face


def test_animate_refuses_a_track_without_timecode(tmp_path):
    from typer.testing import CliRunner

    from eri3d.app.cli import app

    bad = tmp_path / "bad.csv"
    bad.write_text("jawOpen\n0.5\n")
    res = CliRunner().invoke(app, ["animate", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "Timecode" in res.output


@pytest.mark.slow
def test_wrinklemaps_command_and_slider_viewer(tmp_path):
    """``eri3d wrinklemaps`` writes the GLB, the recipe and the page; in headless Chromium
    the sliders drive the morph and the wrinkle maps (the maps darken the creases)."""
    import json

    from typer.testing import CliRunner

    from eri3d.app import browser
    from eri3d.app.cli import app

    out = tmp_path / "wm"
    args = ["wrinklemaps", "--target", "diego", "--out", str(out), "--texture-size", "256"]
    res = CliRunner().invoke(app, [*args, "--subdivisions", "1", "--mesh-subdivisions", "0"])
    assert res.exit_code == 0, res.output
    desc = json.loads((out / "blend.json").read_text())
    assert {m["texture"] for m in desc["maps"]} <= {p.name for p in out.glob("wrinkle_*.png")}
    if browser.available():
        pytest.skip(browser.available())
    import io

    from PIL import Image

    with browser.chromium() as d:
        d.set_window_size(1000, 720)
        d.get((out / "viewer.html").resolve().as_uri())
        browser.wait_for(d, "return window.wmReady === true")

        def shot():
            browser.wait_for(d, "return window.wmReady === true")
            return np.asarray(Image.open(io.BytesIO(d.get_screenshot_as_png())).convert("RGB")).astype(int)

        # three.js's GLTFLoader resolves the sparse morph targets to the model's deltas
        decoded = d.execute_script(_MORPH_DUMP_JS)
        neutral = shot()
        d.execute_script("window.wmSet('noseSneerLeft', 1.0); window.wmSet('noseSneerRight', 1.0)")
        sneer = shot()
        d.execute_script("document.getElementById('wm-on').click(); window.wmSet('noseSneerLeft', 1.0)")
        no_maps = shot()
        assert browser.console_problems(d) == []
        assert browser.external_requests(d) == []
    assert np.abs(sneer - neutral).sum(-1).max() > 30  # the morph moves the face
    assert np.abs(sneer - no_maps).sum(-1).max() > 30  # the maps add the creases
    import base64

    from eri3d.faces.model import load_face_model

    model = load_face_model()
    got = np.frombuffer(base64.b64decode(decoded), np.float32).reshape(2, 52, -1, 3)
    base = model.mesh("diego", "neutral", wrinkles=False, subdivisions=0)
    for i, n in enumerate(model.blendshape_names):  # exactly, all 52 (tolerance 0)
        m = model.mesh("diego", {n: 1.0}, wrinkles=False, subdivisions=0)
        assert np.array_equal(got[0, i], (m.vertices - base.vertices).astype(np.float32)), n
        assert np.array_equal(got[1, i], (m.normals - base.normals).astype(np.float32)), n


_MORPH_DUMP_JS = """
const g = window.wmMesh.geometry, parts = [];
for (const k of ['position', 'normal']) for (const a of g.morphAttributes[k]) parts.push(Float32Array.from(a.array));
const all = new Uint8Array(parts.reduce((s, p) => s + p.byteLength, 0));
let o = 0;
for (const p of parts) { all.set(new Uint8Array(p.buffer), o); o += p.byteLength; }
let s = '';
for (let i = 0; i < all.length; i += 0x8000) s += String.fromCharCode.apply(null, all.subarray(i, i + 0x8000));
return btoa(s);
"""


def test_composed_normal_maps_relight_composed_eris_do_not(model):
    """At the frown's weights: under the baking rig composed ERIs and composed normal maps
    both beat geometry; under a new rig only the normal maps do."""
    names = ("browDownLeft", "browDownRight", "noseSneerLeft", "noseSneerRight", "eyeSquintLeft", "eyeSquintRight")
    m = wm.bake_wrinkle_maps(model, size=SIZE, subdivisions=SUB, names=names, normal_maps=True)
    assert m.normals.shape == (len(names), SIZE, SIZE, 3)
    assert np.allclose(wm.compose_normals(m, {}), (0, 0, 1))
    w = EXPRESSIONS["frown"]
    bake = wm.relit_composition_error(model, m, w, (wm.CANONICAL_RIG, wm.CANONICAL_AMBIENT))
    new = wm.relit_composition_error(model, m, w)
    assert bake["eri"] > bake["geometry"] + 2 and bake["normal_map"] > bake["geometry"] + 2
    assert new["normal_map"] > new["geometry"] + 2 > new["eri"] + 2
