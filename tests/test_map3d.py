"""``eri3d map3d`` end to end on the built-in faces (small setting): every output file, a
16-bit texture that reads back to the texture, a mesh that loads, and the ERI beating
geometry alone in the expression's region."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.io.images import read_image
from eri3d.io.meshfiles import read_mesh

pytestmark = [pytest.mark.gl, pytest.mark.slow]


@pytest.mark.parametrize("use", ["shaded", "appearance"])
def test_map3d_writes_texture_mesh_renders_and_scores(tmp_path, use):
    out = tmp_path / use
    args = [
        "map3d",
        "--source",
        "erik",
        "--expression",
        "frown",
        "--target",
        "diego",
        "--use",
        use,
        "--texture-size",
        "256",
        "--size",
        "128",
        "--subdivisions",
        "1",
        "--out",
        str(out),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    names = {p.name for p in out.iterdir()}
    assert {
        "texture.png",
        "texture_linear.npz",
        "eri.png",
        "eri.npz",
        "B_prime.obj",
        "B_prime.mtl",
        "B_prime.glb",
        "renders.png",
        "scores.json",
    } <= names
    linear = np.load(out / "texture_linear.npz")["texture"]
    png = read_image(out / "texture.png")
    assert png.shape == (256, 256, 3)
    np.testing.assert_allclose(png, np.clip(linear, 0, 1), atol=2e-4)  # 16-bit sRGB: ~1e-5 steps
    mesh = read_mesh(out / "B_prime.glb")
    assert mesh.texture is not None and len(mesh.faces) > 1000
    assert read_image(out / "renders.png").shape == (256, 384, 3)  # 2 views x 3 panels
    scores = json.loads((out / "scores.json").read_text())["scores"]
    front = [r for r in scores if r["view"] == "front" and r["region"] == "expression"]
    assert front and front[0]["psnr_eri"] > front[0]["psnr_geometric"], front


def test_map3d_rejects_unknown_names(tmp_path):
    result = CliRunner().invoke(app, ["map3d", "--target", "nobody", "--out", str(tmp_path / "x")])
    assert result.exit_code == 2 and "--target: unknown identity 'nobody'" in result.output


def _udim_head_obj(folder, model):
    """diego's head (mm) as a user's OBJ: triangle pairs joined into quads, UVs split over
    two UDIM tiles (u > 0.5 moved to tile 1002), a material and a group per tile, no MTL
    (a warning); returns its path and the landmark indices (its v lines)."""
    a = model.mesh("diego", "neutral", subdivisions=0)
    v, f, uv = 1000 * a.vertices, a.faces, a.uv
    tile = (uv[f].mean(axis=1)[:, 0] > 0.5).astype(int)
    edge = {}
    for t, (i, j, k) in enumerate(f.tolist()):
        for p, q in ((i, j), (j, k), (k, i)):
            edge[(p, q)] = t
    used, polys = np.zeros(len(f), bool), []
    for t, (i, j, k) in enumerate(f.tolist()):
        if used[t]:
            continue
        used[t] = True
        u = edge.get((i, k))  # the neighbour across edge k-i, if it is free and in the same tile
        if u is not None and not used[u] and tile[u] == tile[t]:
            d = next(x for x in f[u].tolist() if x not in (i, k))
            used[u] = True
            polys.append((tile[t], [i, j, k, d]))
        else:
            polys.append((tile[t], [i, j, k]))
    lines = ["mtllib head.mtl"] + [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
    lines += [f"vt {s!r} {t!r}" for s, t in uv.tolist()] + [f"vt {s + 1!r} {t!r}" for s, t in uv.tolist()]
    for k, name in ((0, "left"), (1, "right")):
        lines += [f"g {name}_part", f"usemtl {name}"]
        lines += ["f " + " ".join(f"{c + 1}/{c + 1 + k * len(uv)}" for c in cs) for tk, cs in polys if tk == k]
    path = folder / "head.obj"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path, [int(i) for i in model.landmark_indices]


def test_map3d_writes_a_udim_user_mesh_back_in_its_own_layout(tmp_path):
    """A quad OBJ over UDIM tiles 1001 and 1002: B_prime.obj has the same v lines in the same
    order (moved), the same f, g and usemtl lines, an MTL naming one texture per tile, and
    every texture output is per tile; the missing MTL is a warning, not an error."""
    from eri3d.faces.model import load_face_model

    model = load_face_model()
    path, marks = _udim_head_obj(tmp_path / "in", model)
    (tmp_path / "in" / "marks.json").write_text(json.dumps(marks))
    out = tmp_path / "out"
    args = ["map3d", "--target", str(path), "--landmarks", str(tmp_path / "in" / "marks.json"), "--expression"]
    args += ["smile", "--texture-size", "128", "--size", "64", "--subdivisions", "0", "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "warning: " in result.output and "head.mtl' not found" in result.output
    names = {p.name for p in out.iterdir()}
    per_tile = {f"{kind}.{t}.png" for kind in ("texture", "eri", "B_prime") for t in (1001, 1002)}
    assert per_tile | {"B_prime.obj", "B_prime.mtl", "B_prime.glb", "eri.npz", "texture_linear.npz"} <= names
    assert "texture.png" not in names
    src, new = path.read_text().splitlines(), (out / "B_prime.obj").read_text().splitlines()
    assert len(new) == len(src)
    for a, b in zip(src, new):
        if a.startswith("v "):
            assert b.startswith("v ")
        elif a.startswith("mtllib"):
            assert b == "mtllib B_prime.mtl"
        else:
            assert a == b  # vt, f (quads stay quads), g, usemtl: the user's own lines
    moved = sum(a != b for a, b in zip(src, new) if a.startswith("v "))
    assert moved > 100  # the smile moved the vertices of the face
    mtl = (out / "B_prime.mtl").read_text()
    assert "newmtl left" in mtl and "map_Kd B_prime.1001.png" in mtl and "map_Kd B_prime.1002.png" in mtl
    back = read_mesh(out / "B_prime.obj")
    assert back.n_file_vertices == sum(a.startswith("v ") for a in src)
    assert [(s.materials, sorted(s.images)) for s in back.textures] == [(("left",), [0]), (("right",), [0])]
    for t in (1001, 1002):
        assert read_image(out / f"texture.{t}.png").shape == (128, 128, 3)
    saved = np.load(out / "texture_linear.npz")
    assert set(saved.files) == {"texture.1001", "texture.1002"}
    np.testing.assert_allclose(read_image(out / "texture.1001.png"), np.clip(saved["texture.1001"], 0, 1), atol=2e-4)
    eri = np.load(out / "eri.npz")
    assert set(eri.files) == {"ratio.1001", "ratio.1002", "valid.1001", "valid.1002"}
    assert eri["valid.1001"].any() and eri["valid.1002"].any()  # both halves of the face carry the ERI
    doc = json.loads((out / "scores.json").read_text())
    assert doc["uv_layout"] == "the file's (UDIM tiles 1001, 1002)" and doc["texture_tiles"] == [".1001", ".1002"]
    glb = read_mesh(out / "B_prime.glb")
    assert sorted(glb.materials) == ["left", "right"] and len(glb.textures) == 2
