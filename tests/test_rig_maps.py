"""The user's rig as the source of wrinkle maps (issue 23, item 2): per-shape ERIs baked in
the rig's own UVs (UDIM tiles kept), exported with the rig's own morph targets, driven by
a track; on a small piece of ICT FaceKit (tests/data/ict, MIT licence).

Exact where the maths is: at weight 1 the detail map times the smoothed morph's shading
*is* the full shape's shading, and the full map times the neutral's is too (float32); the
GLB's morph targets read back bit for bit; the low-pass is linear.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from eri3d.errors import InputError
from eri3d.io.rigs import read_rig
from eri3d.meshes.rig_export import encode_rig_glb, tile_map_files, tile_suffixes
from eri3d.meshes.rig_maps import bake_rig_maps, shape_weights, smooth_deltas, texture_scores
from eri3d.texture.wrinklemaps import compose

ICT = Path(__file__).parent / "data" / "ict"
SHAPES = ("mouthSmile_L", "jawOpen", "browInnerUp_L")
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def write_rig(out: Path, shapes=SHAPES) -> Path:
    """ICT's piece as neutral.obj and the kit's own shapes beside it (the piece keeps the
    kit's first 11,248 v lines), as ``write_obj.py rig`` lays a rig out."""
    out.mkdir(parents=True, exist_ok=True)
    text = gzip.decompress((ICT / "ict_piece.obj.gz").read_bytes()).decode().splitlines()
    (out / "ICTFaceModelMaterial.mtl").write_bytes((ICT / "ICTFaceModelMaterial.mtl").read_bytes())
    e = np.load(ICT / "expressions.npz")
    names = [str(n) for n in e["names"]]

    def write(name, delta):
        k, lines = 0, []
        for line in text:
            if line.startswith("v "):
                p = np.array(line.split()[1:4], float) + (delta[k] if k < 11248 else 0.0)
                line = "v {:.6f} {:.6f} {:.6f}".format(*p)
                k += 1
            lines.append(line)
        (out / f"{name}.obj").write_text("\n".join(lines) + "\n")

    write("neutral", np.zeros((11248, 3)))
    for shape in shapes:
        write(shape, e["deltas_10um"][names.index(shape)][:11248] / 1000.0)
    return out


@pytest.fixture(scope="module")
def rig_dir(tmp_path_factory):
    return write_rig(tmp_path_factory.mktemp("rig") / "ict")


@pytest.fixture(scope="module")
def rig(rig_dir):
    return read_rig(rig_dir)


@pytest.fixture(scope="module")
def detail(rig):
    return bake_rig_maps(rig, texture_size=64)


@pytest.fixture(scope="module")
def full(rig, detail):
    return bake_rig_maps(rig, texture_size=64, kind="full", user=detail.user)


def test_maps_keep_the_rigs_udim_tiles(detail):
    layout = detail.user.layout
    assert layout.udim and {b.tile for b in layout.blocks} == {1001, 1005, 1006, 1007}
    assert tile_suffixes(detail.user) == [".1001", ".1005", ".1006", ".1007", "_M_ScleraLeft.1001"]
    assert tile_map_files(detail)[1] == ["wrinkle_0.1005.png"]  # three shapes: one PNG per tile
    assert detail.maps.log_ratio.shape == (3, layout.size, layout.size) and detail.maps.log_ratio.dtype == np.float32


def test_detail_map_times_the_smoothed_morphs_shading_is_the_full_shapes_exactly(detail):
    """log R_i = log E(n + d_i) - log E(n + s(d_i)): at weight 1, texel by texel."""
    valid = detail.maps.valid
    for name in detail.names:
        truth = detail.shading({name: 1.0}, full=True)
        smooth = detail.shading({name: 1.0}, full=False)
        np.testing.assert_allclose((smooth * compose(detail.maps, {name: 1.0}))[valid], truth[valid], rtol=2e-6)
        assert np.abs(smooth - truth)[valid].max() > 1e-3  # the smoothing removed shading the map restores


def test_full_map_times_the_neutral_shading_is_the_full_shapes_exactly(full):
    valid = full.maps.valid
    assert np.array_equal(full.morphs, full.full)  # the full morphs are exported
    for name in full.names:
        truth = full.shading({name: 1.0}, full=True)
        np.testing.assert_allclose(
            (full.neutral_shading * compose(full.maps, {name: 1.0}))[valid], truth[valid], rtol=2e-6
        )


def test_the_detail_maps_carry_less_than_the_full_maps_and_compose_to_one_at_rest(detail, full):
    assert np.array_equal(compose(detail.maps, {}), np.ones_like(detail.maps.log_ratio[0]))
    k = detail.names.index("jawOpen")
    assert 0.01 < np.abs(detail.maps.log_ratio[k]).max()
    assert np.abs(detail.maps.log_ratio[k]).mean() < 0.7 * np.abs(full.maps.log_ratio[k]).mean()
    # half a shape: an approximation, measured; the maps help the smoothed morph
    s = texture_scores(detail, {"jawOpen": 0.5, "mouthSmile_L": 0.5})
    assert s["psnr_maps"] > s["psnr_baseline"] + 3.0, s
    assert texture_scores(detail, {"jawOpen": 1.0})["psnr_maps"] > 100  # exact: float32 rounding


def test_the_low_pass_is_linear_and_zero_width_is_the_identity(detail):
    user = detail.user
    v, f = user.mesh.vertices, user.mesh.faces
    used = np.unique(f)
    remap = np.full(len(v), -1)
    remap[used] = np.arange(len(used))
    d = detail.full[:2, used].astype(np.float64)
    s = smooth_deltas(v[used], remap[f], np.concatenate([d, d[:1] + 2 * d[1:]]), 3.0)
    np.testing.assert_allclose(s[2], s[0] + 2 * s[1], atol=1e-9 * np.abs(d).max())
    assert np.array_equal(smooth_deltas(v[used], remap[f], d, 0.0), d)
    assert np.abs(s[:2] - d).max() > 1e-3  # cm: it smooths
    with pytest.raises(InputError, match="smoothing"):
        smooth_deltas(v[used], remap[f], d, -1.0)


def test_shape_weights_drive_both_halves_of_a_split_blendshape(rig):
    assert shape_weights(rig, {"browInnerUp": 0.5, "tongueOut": 1.0}) == {"browInnerUp_L": 0.5}


def test_glb_morph_targets_read_back_as_written(detail, tmp_path):
    """The exported morphs (smoothed, float32) come back bit for bit through read_rig, in
    the GLB's vertex order (one primitive per tile, its vertices ascending)."""
    path = tmp_path / "rig.glb"
    path.write_bytes(encode_rig_glb(detail))
    back = read_rig(path)
    layout, faces = detail.user.layout, detail.user.mesh.faces
    order = np.concatenate([np.unique(faces[layout.face_block == j]) for j in range(len(layout.blocks))])
    assert set(back.deltas) == set(detail.names)
    for k, name in enumerate(detail.names):
        assert np.array_equal(back.deltas[name], detail.morphs[k][order].astype(np.float64)), name
    np.testing.assert_array_equal(back.neutral.vertices, detail.user.mesh.vertices[order].astype(np.float32))
    doc = json.loads(path.read_bytes()[20 : 20 + int.from_bytes(path.read_bytes()[12:16], "little")])
    desc = doc["extras"]["eri3d_wrinkle_maps"]
    assert [t["tile"] for t in desc["tiles"]] == [b.tile for b in layout.blocks]
    assert [m["name"] for m in doc["materials"]] == [t["material"] for t in desc["tiles"]]
    assert desc["use"] == "shaded" and desc["kind"] == "detail" and desc["maps"] == desc["tiles"][0]["maps"]
    uv = np.concatenate(
        [detail.user.file_uv[np.unique(faces[layout.face_block == j])] for j in range(len(layout.blocks))]
    )
    np.testing.assert_allclose(back.neutral.uv, uv, atol=1e-6)  # the file's own UVs, tile offsets kept


def test_glb_maps_decode_to_the_baked_maps_within_the_packing_step(detail):
    import io

    from PIL import Image

    from eri3d.texture.wrinkle_export import LOG_RANGE, decode_log_maps

    glb = encode_rig_glb(detail)
    doc = json.loads(glb[20 : 20 + int.from_bytes(glb[12:16], "little")])
    binary = glb[20 + int.from_bytes(glb[12:16], "little") + 8 :]
    layout = detail.user.layout
    for j, tile in enumerate(doc["extras"]["eri3d_wrinkle_maps"]["tiles"]):
        images = []
        for t in sorted({m["gltf_texture"] for m in tile["maps"]}):
            view = doc["bufferViews"][doc["images"][doc["textures"][t]["source"]]["bufferView"]]
            png = binary[view["byteOffset"] : view["byteOffset"] + view["byteLength"]]
            images.append(np.asarray(Image.open(io.BytesIO(png)).convert("RGB")))
        got = decode_log_maps(images, len(detail.names))
        want = np.stack([layout.split(lr)[j] for lr in detail.maps.log_ratio]).clip(-LOG_RANGE, LOG_RANGE)
        t = np.sqrt(np.abs(want) / LOG_RANGE)
        bound = LOG_RANGE * (2 * t * 0.5 / 127 + (0.5 / 127) ** 2) + 1e-6
        assert np.all(np.abs(got - want) <= bound), j


@pytest.mark.gl
@pytest.mark.slow
def test_wrinklemaps_and_animate_run_on_a_rig_end_to_end(rig_dir, tmp_path):
    from typer.testing import CliRunner

    from eri3d.app.cli import app

    runner = CliRunner()
    out = tmp_path / "wm"
    res = runner.invoke(app, ["wrinklemaps", "--rig", str(rig_dir), "--out", str(out), "--texture-size", "64",
                              "--size", "64"])  # fmt: skip
    assert res.exit_code == 0, res.output
    names = {p.name for p in out.iterdir()}
    assert {"rig.glb", "blend.json", "viewer.html", "scores.json", "wrinkle_0.1001.png",
            "wrinkle_0_M_ScleraLeft.1001.png"} <= names  # fmt: skip
    desc = json.loads((out / "blend.json").read_text())
    assert {f for t in desc["tiles"] for f in t["files"]} <= names
    scores = json.loads((out / "scores.json").read_text())
    ones = [r for r in scores["scores"] if r["weight"] == 1.0]
    assert len(ones) == 3 and all(r["texture_psnr_maps"] > 100 for r in ones)  # exact at weight 1
    assert read_rig(out / "rig.glb").keys == read_rig(rig_dir).keys  # the GLB is a rig again
    track = tmp_path / "track.csv"
    track.write_text("Timecode,JawOpen,MouthSmileLeft\n0,0.2,0.5\n1,0.8,1.0\n")
    out = tmp_path / "anim"
    res = runner.invoke(app, ["animate", str(track), "--rig", str(rig_dir), "--out", str(out), "--texture-size",
                              "64", "--size", "64"])  # fmt: skip
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "scores.json").read_text())
    assert (out / "video.mp4").stat().st_size > 0 and doc["frames"] == 2
    for row in doc["per_frame"]:  # the maps bring the smoothed morphs closer to the full shapes
        assert row["texture_psnr_maps"] > row["texture_psnr_baseline"]
        assert row["psnr_maps_moving"] > row["psnr_baseline_moving"] - 0.5, row
    out = tmp_path / "prev"
    res = runner.invoke(app, ["animate", str(track), "--rig", str(rig_dir), "--preview", "--maps", "full", "--out",
                              str(out), "--texture-size", "64"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert '"track"' in (out / "preview.html").read_text() and (out / "rig.glb").is_file()


def test_bad_rigs_get_one_line_errors_naming_the_file(rig_dir, tmp_path):
    import shutil

    from typer.testing import CliRunner

    from eri3d.app.cli import app
    from eri3d.io.meshfiles import read_mesh, write_glb

    runner = CliRunner()

    def fails(args, *match):
        res = runner.invoke(app, args)
        assert res.exit_code == 2, res.output
        text = res.output.strip()
        assert len(text.splitlines()) == 1, text
        for m in match:
            assert m in text, text

    bad = tmp_path / "bad"
    bad.mkdir()
    shutil.copy(rig_dir / "jawOpen.obj", bad / "jawOpen.obj")
    out = str(tmp_path / "o")
    fails(["wrinklemaps", "--rig", str(bad), "--out", out], str(bad), "no neutral mesh")
    shutil.copy(rig_dir / "neutral.obj", bad / "neutral.obj")
    (bad / "smirk.obj").write_bytes((rig_dir / "jawOpen.obj").read_bytes())
    fails(["wrinklemaps", "--rig", str(bad), "--out", out], "smirk.obj", "ARKit blendshape name")
    (bad / "smirk.obj").unlink()
    lines = (rig_dir / "jawOpen.obj").read_text().splitlines()
    (bad / "mouthSmile_L.obj").write_text("\n".join(x for x in lines if not x.startswith("f ")) + "\nf 1 2 3\n")
    fails(["wrinklemaps", "--rig", str(bad), "--out", out], "mouthSmile_L.obj", "topology differs")
    (bad / "mouthSmile_L.obj").unlink()
    plain = tmp_path / "plain.glb"
    write_glb(plain, read_mesh(rig_dir / "neutral.obj"))
    fails(["wrinklemaps", "--rig", str(plain), "--out", out], "plain.glb", "no morph targets")
    track = tmp_path / "track.csv"
    track.write_text("Timecode,TongueOut\n0,1\n")
    fails(["animate", str(track), "--rig", str(bad), "--out", out, "--texture-size", "64"], str(track), "drive none")
    fails(["wrinklemaps", "--rig", str(bad), "--maps", "detail", "--smoothing", "0", "--out", out], "--smoothing")
    assert not (tmp_path / "o").exists()


_MORPHS_JS = """
const out = [];
for (const m of window.wmMeshes) {
  const a = m.geometry.morphAttributes.position;
  out.push([m.material.name, m.geometry.attributes.position.count, a.length,
            Array.from(a[0].array.slice(0, 6))]);
}
return out;
"""


@pytest.mark.slow
def test_the_viewer_drives_every_tiles_morphs_and_maps(detail, tmp_path):
    """In headless Chromium the rig's page loads one mesh per tile, each with the rig's
    morphs; a slider moves them and the maps change the shading (off: the smooth morph only)."""
    import io

    from PIL import Image

    from eri3d.app import browser
    from eri3d.app.wrinkle_viewer import wrinkle_viewer_html

    if browser.available():
        pytest.skip(browser.available())
    glb = encode_rig_glb(detail)
    page = tmp_path / "viewer.html"
    page.write_text(wrinkle_viewer_html(glb, title="rig"))
    layout, faces = detail.user.layout, detail.user.mesh.faces
    with browser.chromium() as d:
        d.set_window_size(900, 640)
        d.get(page.resolve().as_uri())
        browser.wait_for(d, "return window.wmReady === true")

        def shot():
            browser.wait_for(d, "return window.wmReady === true")
            return np.asarray(Image.open(io.BytesIO(d.get_screenshot_as_png())).convert("RGB")).astype(int)

        meshes = d.execute_script(_MORPHS_JS)
        neutral = shot()
        d.execute_script("window.wmSet('jawOpen', 1.0)")
        jaw = shot()
        d.execute_script("document.getElementById('wm-on').click(); window.wmSet('jawOpen', 1.0)")
        no_maps = shot()
        assert browser.console_problems(d) == []
        assert browser.external_requests(d) == []
    assert [m[0] for m in meshes] == ["1001", "1005", "1006", "1007", "M_ScleraLeft.1001"]
    for j, (_name, count, targets, first) in enumerate(meshes):
        verts = np.unique(faces[layout.face_block == j])
        assert count == len(verts) and targets == len(detail.names)
        assert np.array_equal(np.float32(first), detail.morphs[0][verts[:2]].reshape(-1))
    assert np.abs(jaw - neutral).sum(-1).max() > 30  # the morph moves the face
    assert np.abs(jaw - no_maps).sum(-1).max() > 12  # the maps add the shading the smooth morph lacks


@pytest.mark.slow
@pytest.mark.gl
def test_a_smiling_photo_drives_the_rig(rig_dir, tmp_path, renderer):
    """``animate --from-photo PHOTO --neutral N --rig DIR``: MediaPipe's scores of a render
    of erik smiling become the rig's shape weights (both halves of the smile)."""
    pytest.importorskip("mediapipe", reason="needs the 'landmarks' extra")
    from typer.testing import CliRunner

    from eri3d.app.cli import app
    from eri3d.faces.albedo import skin_albedo
    from eri3d.faces.model import load_face_model
    from eri3d.io.images import write_png
    from eri3d.render.scene import default_scene

    model = load_face_model()
    scene = default_scene(256)
    albedo = skin_albedo(model.identity_tone("erik"), size=512, model=model)
    photos = {}
    for e in ("smile", "neutral"):
        image = scene.render(renderer, model.mesh("erik", e, subdivisions=2, albedo=albedo)).linear
        photos[e] = write_png(tmp_path / f"erik_{e}.png", image)
    out = tmp_path / "photo"
    args = ["animate", "--from-photo", str(photos["smile"]), "--neutral", str(photos["neutral"]), "--rig",
            str(rig_dir), "--out", str(out), "--size", "96", "--texture-size", "64"]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert {p.name for p in out.iterdir()} == {"renders.png", "detection.png", "weights.json", "scores.json"}
    doc = json.loads((out / "scores.json").read_text())
    assert doc["shape_weights"]["mouthSmile_L"] > 0.6  # the photo's smile, on the rig's own shape
    assert doc["texture"]["psnr_maps"] > doc["texture"]["psnr_baseline"]
