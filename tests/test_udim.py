"""UDIM tiles (issue 18, item 1): UVs in several unit tiles are kept, each tile an exact
block of one working atlas; gutters stay inside their tile; xatlas only re-unwraps the
materials without usable UVs; a texture painted per tile comes back per tile, named the
UDIM way; ICT FaceKit's own layout (tests/data/ict, MIT licence) is kept."""

import gzip
import re
from pathlib import Path

import numpy as np
import pytest

from eri3d.errors import InputError
from eri3d.io.images import read_image, write_png
from eri3d.io.meshfiles import ANY_TILE, MeshData, TextureSet, face_tiles, read_mesh, udim_number
from eri3d.io.meshwrite import texture_file_names, write_like_source
from eri3d.meshes.unwrap import prepare_user_mesh
from eri3d.texture.gutters import fill_gutters
from eri3d.texture.rasterize import uv_to_texel
from eri3d.texture.udim import plan_tiles

DATA = Path(__file__).resolve().parent / "data"
S = 32  # texels per tile side


def _grid(n, k=0, m=0, z=0.0):
    """An n x n grid of quads split in triangles on the plane z, UVs filling tile (k, m) with
    a margin: (vertices (V, 3), faces (F, 3), uv (V, 2))."""
    t = np.linspace(0.05, 0.95, n + 1)
    u, v = np.meshgrid(t, t)
    uv = np.c_[u.ravel() + k, v.ravel() + m]
    xyz = np.c_[u.ravel() + 2 * k, v.ravel() + 2 * m, np.full(u.size, z)]
    i = np.arange((n + 1) * (n + 1)).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()
    return xyz, np.r_[np.c_[a, b, c], np.c_[a, c, d]], uv


def _join(*parts):
    vs, fs, uvs, mats, off = [], [], [], [], 0
    for j, (v, f, uv) in enumerate(parts):
        vs.append(v)
        fs.append(f + off)
        uvs.append(uv)
        mats.append(np.full(len(f), j))
        off += len(v)
    return np.concatenate(vs), np.concatenate(fs), np.concatenate(uvs), np.concatenate(mats)


def test_tile_numbers_follow_the_udim_convention():
    assert udim_number(0, 0) == 1001 and udim_number(1, 0) == 1002 and udim_number(9, 0) == 1010
    assert udim_number(0, 1) == 1011 and udim_number(3, 2) == 1024
    assert udim_number(10, 0) == -1 and udim_number(-1, 0) == -1 and udim_number(0, -1) == -1
    uv = np.array([[1.1, 0.1], [1.9, 0.1], [1.5, 0.9], [0.9, 0.5], [1.2, 0.5]])
    tile, straddles = face_tiles(uv, [[0, 1, 2], [3, 1, 4]])
    np.testing.assert_array_equal(tile, [[1, 0], [1, 0]])
    np.testing.assert_array_equal(straddles, [False, True])  # a corner at u = 0.9 is in tile 1001


def test_tiles_are_exact_blocks_of_the_atlas_and_split_and_merge_invert():
    v, f, uv, mat = _join(_grid(3, 0), _grid(3, 1), _grid(3, 2, 1))
    layout = plan_tiles(uv, f, mat, [-1, -1, -1], S)
    assert [b.tile for b in layout.blocks] == [1001, 1002, 1013] and layout.grid == 2 and layout.size == 2 * S
    assert layout.udim and not layout.problems and len(layout.groups) == 1
    rows, cols = np.mgrid[0:S, 0:S]
    centres = np.c_[(cols.ravel() + 0.5) / S, 1 - (rows.ravel() + 0.5) / S]  # tile-local texel centres
    for j, b in enumerate(layout.blocks):
        k, m = (b.tile - 1001) % 10, (b.tile - 1001) // 10
        xy = uv_to_texel(layout.to_atlas(centres + [k, m], np.full(len(centres), j)), layout.size)
        np.testing.assert_allclose(xy, np.c_[cols.ravel() + b.col, rows.ravel() + b.row], rtol=0, atol=1e-9)
    tiles = [np.random.default_rng(j).random((S, S, 3), dtype=np.float32) for j in range(3)]
    atlas = layout.merge(tiles)
    for a, b in zip(layout.split(atlas), tiles):
        np.testing.assert_array_equal(a, b)
    regions = layout.regions()
    assert (regions >= 0).sum() == 3 * S * S and set(np.unique(regions)) == {-1, 0, 1, 2}


def test_plan_keeps_usable_tiles_and_unwraps_only_materials_without_usable_uvs():
    base = _grid(4, 0)
    folded = (base[0] + [0, 0, 1], base[1], base[2].copy())
    folded[2][:, 0] = 0.5 + np.abs(folded[2][:, 0] - 0.5)  # mirrored onto itself: overlapping
    over = (base[0] + [0, 0, 2], base[1], base[2])  # lies over material 0 in tile 1001
    shifted = (base[0] + [0, 0, 3], base[1], base[2] + [0.4, 0])  # straddles 1001 | 1002
    second = _grid(4, 1)
    v, f, uv, mat = _join(base, folded, over, shifted, second)
    names = ["skin", "folded", "eyes", "strad", "scalp"]
    layout = plan_tiles(uv, f, mat, [-1] * 5, S, names=names)
    assert set(layout.problems) == {1, 3}
    assert layout.problems[1].startswith("overlapping UVs") and layout.problems[3].startswith("UVs straddle")
    groups = [(g.materials, g.label, g.unwrapped) for g in layout.groups]
    # skin and scalp share the main set (different tiles); eyes overlap skin: a set of their own
    assert groups == [((0, 4), "", False), ((2,), "_eyes", False), ((1, 3), "_unwrapped", True)]
    assert [(b.set, b.tile) for b in layout.blocks] == [(0, 1001), (0, 1002), (1, 1001), (2, 1001)]
    # a texture shared by skin and eyes makes their overlap a problem: both re-unwrapped
    shared = plan_tiles(uv, f, mat, [0, -1, 0, -1, -1], S, names=names)
    assert {0, 2} <= set(shared.problems) and "shared texture" in shared.problems[0]
    v, f, uv, mat = _join(_grid(2, 0), _grid(2, 1), _grid(2, 2))
    with pytest.raises(InputError, match=r"texture_size: 3 tiles of 8192 texels need a 16384-texel working atlas"):
        plan_tiles(uv, f, mat, [-1, -1, -1], 8192)


def test_gutters_are_filled_inside_their_own_tile():
    tex = np.zeros((8, 16, 3), np.float32)
    cov = np.zeros((8, 16), bool)
    tex[:, 7], cov[:, 7] = 1.0, True  # tile 0's island touches the border to tile 1
    tex[:, 15], cov[:, 15] = 0.25, True  # tile 1's island is at its far edge
    regions = np.repeat([[0] * 8 + [1] * 8], 8, axis=0)
    whole = fill_gutters(tex, cov)
    per_tile = fill_gutters(tex, cov, regions=regions)
    assert whole[0, 8, 0] == 1.0  # the plain fill crosses the border
    np.testing.assert_array_equal(per_tile[:, :8], 1.0)
    np.testing.assert_array_equal(per_tile[:, 8:], 0.25)


def _two_tile_obj(folder, size=S):
    """A two-material quad grid OBJ over tiles 1001 (skin) and 1002 (scalp), both on one
    UDIM texture set ``paint.<UDIM>.png`` with random tiles; returns (path, tile images)."""
    folder.mkdir(parents=True, exist_ok=True)
    lines, n = ["mtllib m.mtl"], 6
    for k in range(2):
        t = np.linspace(0.05, 0.95, n + 1)
        for y in t:
            for x in t:
                lines.append(f"v {x + 2 * k} {y} 0")
        for y in t:
            for x in t:
                lines.append(f"vt {x + k} {y}")
    grid = (n + 1) ** 2
    for k, name in enumerate(("skin", "scalp")):
        lines.append(f"g part{k}\nusemtl {name}")
        for r in range(n):
            for c in range(n):
                a = k * grid + r * (n + 1) + c + 1
                q = [a, a + 1, a + n + 2, a + n + 1]
                lines.append("f " + " ".join(f"{i}/{i}" for i in q))
    (folder / "m.obj").write_text("\n".join(lines) + "\n")
    (folder / "m.mtl").write_text("newmtl skin\nKd 0.5 0.5 0.5\nmap_Kd paint.<UDIM>.png\nnewmtl scalp\nmap_Kd paint.<UDIM>.png\n")
    tiles = {}
    for t, seed in ((1001, 1), (1002, 2)):
        write_png(folder / f"paint.{t}.png", np.random.default_rng(seed).random((size, size, 3), dtype=np.float32))
        tiles[t] = read_image(folder / f"paint.{t}.png")  # as 8-bit sRGB decodes it
    return folder / "m.obj", tiles


def test_a_texture_painted_per_tile_comes_back_per_tile(tmp_path):
    path, tiles = _two_tile_obj(tmp_path / "in")
    data = read_mesh(path)
    assert [(s.materials, s.name, sorted(s.images)) for s in data.textures] == [
        (("skin", "scalp"), "paint.<UDIM>.png", [1001, 1002])
    ]
    user = prepare_user_mesh(data, S)
    assert user.unwrapped is None and user.layout_summary() == "the file's (UDIM tiles 1001, 1002)"
    cov = user.layout.split(user.uvmap.coverage)
    for block, atlas_tile in zip(user.layout.blocks, user.layout.split(user.mesh.texture)):
        # covered texels are the tile's own texels, copied (no resampling)
        np.testing.assert_array_equal(atlas_tile[cov[block.tile - 1001]], tiles[block.tile][cov[block.tile - 1001]])
    out = tmp_path / "out" / "B.obj"
    written = write_like_source(
        out, data, user.file_positions(user.mesh.vertices), corner_uv=user.corner_uv(),
        textures=user.tile_textures(user.mesh.texture),
    )
    assert sorted(p.name for p in written) == ["B.1001.png", "B.1002.png", "B.mtl", "B.obj"]
    mtl = (tmp_path / "out" / "B.mtl").read_text()
    # each material lies in one tile: its map_Kd names that tile's file (Blender reads it)
    assert re.findall(r"^newmtl (\w+)|^map_Kd (\S+)", mtl, flags=re.M) == [("skin", ""), ("", "B.1001.png"), ("scalp", ""), ("", "B.1002.png")]
    back = read_mesh(out)
    for t in (1001, 1002):
        img = read_image(tmp_path / "out" / f"B.{t}.png")
        c = cov[t - 1001]
        np.testing.assert_array_equal(img[c], tiles[t][c])  # 8-bit codes unchanged where covered
    assert back.face_polygon[-1] == 71 and np.array_equal(back.faces, data.faces)
    assert "Kd 1 1 1" not in mtl  # the materials were textured: their Kd is the user's


def test_texture_file_names_follow_udim_naming():
    img = np.zeros((2, 2, 3), np.float32)
    sets = (TextureSet(("a",), {1001: img, 1002: img}, ""), TextureSet(("b",), {ANY_TILE: img}, "_eyes"))
    assert texture_file_names("B_prime", sets) == [
        ({1001: "B_prime.1001.png", 1002: "B_prime.1002.png"}, "B_prime.<UDIM>.png"),
        ({ANY_TILE: "B_prime_eyes.png"}, "B_prime_eyes.png"),
    ]


@pytest.fixture(scope="module")
def ict(tmp_path_factory):
    """tests/data/ict's piece of ICT FaceKit, unpacked with its MTL (read-only input)."""
    folder = tmp_path_factory.mktemp("ict")
    (folder / "head.obj").write_bytes(gzip.decompress((DATA / "ict" / "ict_piece.obj.gz").read_bytes()))
    (folder / "ICTFaceModelMaterial.mtl").write_bytes((DATA / "ict" / "ICTFaceModelMaterial.mtl").read_bytes())
    return folder / "head.obj"


def test_ict_layout_is_kept_tile_by_tile_with_the_sclera_in_a_set_of_its_own(ict):
    data = read_mesh(ict)
    user = prepare_user_mesh(data, 64)
    layout = user.layout
    assert user.unwrapped is None  # nothing re-unwrapped: every material's UVs are usable
    names = [[data.materials[m] for m in g.materials] for g in layout.groups]
    assert names == [["M_Face", "M_LacrimalFluid", "M_EyeLashes"], ["M_ScleraLeft"]]
    assert [(b.set, b.tile) for b in layout.blocks] == [(0, 1001), (0, 1005), (0, 1006), (0, 1007), (1, 1001)]
    assert layout.size == 3 * 64  # five 64-texel tiles in a 3 x 3 grid
    # the atlas UVs are the file's, moved tile by tile: every kept corner's UV comes back
    np.testing.assert_array_equal(user.corner_uv(), data.uv[data.faces])
    material_colour = data.material_colors[data.materials.index("M_EyeLashes")]
    lashes = user.layout.split(user.mesh.texture)[3][user.layout.split(user.uvmap.coverage)[3]]
    np.testing.assert_array_equal(lashes, np.broadcast_to(material_colour, lashes.shape))  # Kd 0 (black)


def test_meshdata_textures_need_known_materials_and_uvs():
    v, f, uv = _grid(1)
    img = np.zeros((2, 2, 3), np.float32)
    with pytest.raises(InputError, match="material 'x' is not in MeshData.materials"):
        MeshData(v, f, uv=uv, textures=(TextureSet(("x",), {ANY_TILE: img}),))
    with pytest.raises(InputError, match="textures need uv"):
        MeshData(v, f, materials=("x",), textures=(TextureSet(("x",), {ANY_TILE: img}),))
    with pytest.raises(InputError, match="tile 5; expected a UDIM number"):
        TextureSet(("x",), {5: img})
