"""Mesh files (issue 10, item 1): OBJ/GLB/PLY survive a round trip through eri3d's reader
and writers; a texture path that leaves the mesh's folder is refused; every bad mesh gets a
clear error naming the file; no broken file makes the reader crash with anything but an
:class:`InputError`.

Tolerances, from the file formats: OBJ is written with 8 decimals (positions, UVs and
normals within 5e-9 + float64 rounding); GLB and PLY store float32 (within 2**-24 relative);
textures and vertex colours are 8-bit sRGB (within half an sRGB code of the float input,
and a file that was read is written back to the same codes).
"""

import gzip
import json
import os
import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eri3d.core.color import linear_to_srgb, srgb_to_linear
from eri3d.errors import InputError, InputWarning
from eri3d.io import MeshData, read_mesh, write_glb, write_mesh, write_obj, write_ply
from eri3d.io.meshfiles import TextureSet
from eri3d.io.images import read_image, write_png
from eri3d.io.meshfiles import welded_normals

OBJ_DECIMALS = 5e-9 + 1e-15  # half the last of 8 written decimals (+ float64 rounding)
HALF_CODE = 0.5 / 255 + 1e-6  # half an 8-bit sRGB code (+ float32 curve rounding)


def _sphere(subdivisions=2, radius=0.1, seed=0, texture_size=(16, 32)):
    """An icosphere with spherical UVs (u = longitude, v = latitude), its exact normals and
    a random linear texture; no seam split, so some faces wrap in u (fine for I/O)."""
    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    unit = np.asarray(ico.vertices)
    uv = np.column_stack(
        [0.5 + np.arctan2(unit[:, 0], unit[:, 2]) / (2 * np.pi), 0.5 + np.arcsin(np.clip(unit[:, 1], -1, 1)) / np.pi]
    )
    texture = np.random.default_rng(seed).random((*texture_size, 3), dtype=np.float32)
    return MeshData(unit * radius, np.asarray(ico.faces), uv, unit, texture)


def _srgb_codes_apart(a, b) -> float:
    return float(np.max(np.abs(linear_to_srgb(a) - linear_to_srgb(b))))


# --- round trips -------------------------------------------------------------------------


def test_obj_round_trip_of_the_builtin_face_keeps_geometry_uvs_and_texture(tmp_path):
    from eri3d.faces import load_face_model, skin_albedo

    face = load_face_model().mesh("erik", subdivisions=0, albedo=skin_albedo("light", size=256))
    first = read_mesh(write_obj(tmp_path / "a", face, name="erik"))
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["erik.mtl", "erik.obj", "erik.png"]
    # Every vertex has its own vt and vn, so the seam duplicates come back in order.
    assert first.vertices.shape == face.vertices.shape
    np.testing.assert_array_equal(first.faces, face.faces)
    assert np.max(np.abs(first.vertices - face.vertices)) <= OBJ_DECIMALS
    assert np.max(np.abs(first.uv - face.uv)) <= OBJ_DECIMALS
    assert np.max(np.abs(first.normals - face.normals)) <= 2 * OBJ_DECIMALS  # then renormalised
    assert first.texture.shape == face.texture.shape and first.texture.dtype == np.float32
    assert _srgb_codes_apart(first.texture, face.texture) <= HALF_CODE
    # load -> save -> load: what was read is written back exactly.
    second = read_mesh(write_obj(tmp_path / "b" / "erik.obj", first))
    np.testing.assert_array_equal(second.faces, first.faces)
    np.testing.assert_array_equal(second.vertices, first.vertices)
    np.testing.assert_array_equal(second.uv, first.uv)
    np.testing.assert_array_equal(second.texture, first.texture)
    assert second.source == tmp_path / "b" / "erik.obj"


def test_obj_texture_is_the_png_next_to_it_with_row_0_at_the_top(tmp_path):
    mesh = _sphere()
    back = read_mesh(write_obj(tmp_path / "s.obj", mesh))
    png = read_image(tmp_path / "s.png")  # row 0 of the file = row 0 of the texture = v = 1
    np.testing.assert_array_equal(back.texture, png)
    assert _srgb_codes_apart(png, mesh.texture) <= HALF_CODE
    assert "Kd 1 1 1" in (tmp_path / "s.mtl").read_text()


def test_obj_16_bit_texture_keeps_16_bits(tmp_path):
    import cv2

    mesh = _sphere()
    back = read_mesh(write_obj(tmp_path / "s.obj", mesh, texture_bits=16))
    codes = cv2.imread(str(tmp_path / "s.png"), cv2.IMREAD_UNCHANGED)[..., ::-1]
    assert codes.dtype == np.uint16
    np.testing.assert_allclose(codes / 65535.0, linear_to_srgb(mesh.texture), atol=0.5 / 65535 + 1e-6)
    assert _srgb_codes_apart(back.texture, mesh.texture) <= 0.5 / 65535 + 1e-6


def test_glb_round_trip_keeps_geometry_uvs_normals_and_texture(tmp_path):
    mesh = _sphere()
    first = read_mesh(write_glb(tmp_path / "s.glb", mesh))
    np.testing.assert_array_equal(first.faces, mesh.faces)
    f32 = 2.0**-24
    assert np.max(np.abs(first.vertices - mesh.vertices)) <= f32 * 0.1
    assert np.max(np.abs(first.uv - mesh.uv)) <= 2 * f32  # stored as float32 1 - v
    assert np.max(np.abs(first.normals - mesh.normals)) <= 4 * f32
    assert _srgb_codes_apart(first.texture, mesh.texture) <= HALF_CODE
    second = read_mesh(write_glb(tmp_path / "again.glb", first))
    np.testing.assert_array_equal(second.vertices, first.vertices)
    assert np.max(np.abs(second.uv - first.uv)) <= f32
    np.testing.assert_array_equal(second.texture, first.texture)


def _glb_chunks(path):
    data = path.read_bytes()
    n_json = struct.unpack("<I", data[12:16])[0]
    tree = json.loads(data[20 : 20 + n_json])
    return tree, data[20 + n_json + 8 :]


def _glb_accessor(tree, binary, index):
    acc = tree["accessors"][index]
    view = tree["bufferViews"][acc["bufferView"]]
    width = {"VEC2": 2, "VEC3": 3, "VEC4": 4, "SCALAR": 1}[acc["type"]]
    dtype = {5126: np.float32, 5121: np.uint8, 5125: np.uint32}[acc["componentType"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    return np.frombuffer(binary, dtype, acc["count"] * width, start).reshape(acc["count"], width)


def test_glb_is_a_white_dielectric_with_normals_and_gltf_uv_convention(tmp_path):
    """What a glTF viewer sees: baseColorFactor 1, metallic 0 (trimesh's default material
    would be 0.4 grey and metallic), NORMAL present, TEXCOORD_0 = (u, 1 - v) (glTF's origin
    is the top-left of the image) and the embedded image's first row is the texture's row 0."""
    from PIL import Image

    mesh = _sphere()
    tree, binary = _glb_chunks(write_glb(tmp_path / "s.glb", mesh))
    pbr = tree["materials"][0]["pbrMetallicRoughness"]
    assert pbr["baseColorFactor"] == [1.0, 1.0, 1.0, 1.0]
    assert pbr["metallicFactor"] == 0.0 and pbr["roughnessFactor"] == 0.85
    attributes = tree["meshes"][0]["primitives"][0]["attributes"]
    np.testing.assert_allclose(_glb_accessor(tree, binary, attributes["NORMAL"]), mesh.normals, atol=1e-7)
    texcoord = _glb_accessor(tree, binary, attributes["TEXCOORD_0"])
    np.testing.assert_allclose(texcoord, np.column_stack([mesh.uv[:, 0], 1 - mesh.uv[:, 1]]), atol=1e-7)
    view = tree["bufferViews"][tree["images"][0]["bufferView"]]
    start = view.get("byteOffset", 0)
    import io

    image = np.asarray(Image.open(io.BytesIO(binary[start : start + view["byteLength"]])).convert("RGB"))
    assert np.max(np.abs(image / 255.0 - linear_to_srgb(mesh.texture))) <= HALF_CODE


def test_ply_round_trip_keeps_geometry_and_vertex_colours(tmp_path):
    sphere = _sphere()
    colors = np.random.default_rng(1).random((len(sphere.vertices), 3), dtype=np.float32)
    mesh = MeshData(sphere.vertices, sphere.faces, normals=sphere.normals, vertex_colors=colors)
    first = read_mesh(write_ply(tmp_path / "s.ply", mesh))
    np.testing.assert_array_equal(first.faces, mesh.faces)
    assert np.max(np.abs(first.vertices - mesh.vertices)) <= 2.0**-24 * 0.1
    assert np.max(np.abs(first.normals - mesh.normals)) <= 4 * 2.0**-24
    assert first.uv is None and first.texture is None
    assert _srgb_codes_apart(first.vertex_colors, colors) <= HALF_CODE
    second = read_mesh(write_ply(tmp_path / "again.ply", first))
    np.testing.assert_array_equal(second.vertices, first.vertices)
    np.testing.assert_array_equal(second.vertex_colors, first.vertex_colors)


def test_vertex_colours_are_srgb_in_ply_and_linear_in_gltf(tmp_path):
    ply = tmp_path / "c.ply"
    ply.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
        "property list uchar int vertex_indices\nend_header\n0 0 0 188 188 188\n1 0 0 188 188 188\n"
        "0 1 0 255 0 0\n3 0 1 2\n"
    )
    mesh = read_mesh(ply)
    np.testing.assert_allclose(mesh.vertex_colors[0], srgb_to_linear(188 / 255), rtol=1e-6)  # 0.5029
    tree, binary = _glb_chunks(write_glb(tmp_path / "c.glb", mesh))
    color = _glb_accessor(tree, binary, tree["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"])
    np.testing.assert_array_equal(color[0], [128, 128, 128, 255])  # linear 0.5029 * 255 -> 128
    np.testing.assert_array_equal(color[2], [255, 0, 0, 255])
    np.testing.assert_allclose(read_mesh(tmp_path / "c.glb").vertex_colors[0], 128 / 255, rtol=1e-6)


def test_vertex_colours_round_trip_through_obj_and_an_untextured_gltf_colour_is_kept(tmp_path):
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    sphere = _sphere(1)
    colors = np.random.default_rng(3).random((len(sphere.vertices), 3), dtype=np.float32)
    back = read_mesh(write_obj(tmp_path / "c.obj", MeshData(sphere.vertices, sphere.faces, vertex_colors=colors)))
    assert back.uv is None and _srgb_codes_apart(back.vertex_colors, colors) <= HALF_CODE
    # glTF: an untextured material's baseColorFactor (linear) is the surface colour.
    red = PBRMaterial(baseColorFactor=[255, 64, 0, 255], metallicFactor=0.0)
    tm = trimesh.Trimesh(sphere.vertices, sphere.faces, visual=TextureVisuals(material=red), process=False)
    (tmp_path / "red.glb").write_bytes(tm.export(file_type="glb"))
    np.testing.assert_allclose(read_mesh(tmp_path / "red.glb").vertex_colors, [[1.0, 64 / 255, 0.0]] * 42, rtol=1e-6)


def test_obj_reader_splits_seams_keeps_v_order_and_face_order(tmp_path):
    """One vertex per distinct v/vt pair, in v order; unused v dropped; usemtl groups do not
    reorder faces (trimesh alone would load them group by group, last group first)."""
    (tmp_path / "m.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 5 5 5\n"
        "vt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\nvt 0.5 0.5\n"
        "usemtl a\nf 1/1 2/2 3/3\nusemtl b\nf 2/5 4/4 3/3\nf 1/1 3/3 4/4\n"
    )
    mesh = read_mesh(tmp_path / "m.obj")
    # v 2 has two UVs (a seam) -> two vertices next to each other; v 5 is unused.
    np.testing.assert_array_equal(mesh.vertices[:, :2], [[0, 0], [1, 0], [1, 0], [0, 1], [1, 1]])
    corners_uv = mesh.uv[mesh.faces]
    np.testing.assert_array_equal(corners_uv[0], [[0, 0], [1, 0], [0, 1]])
    np.testing.assert_array_equal(corners_uv[1], [[0.5, 0.5], [1, 1], [0, 1]])
    np.testing.assert_array_equal(
        mesh.vertices[mesh.faces][:, :, :2],
        [[[0, 0], [1, 0], [0, 1]], [[1, 0], [1, 1], [0, 1]], [[0, 0], [0, 1], [1, 1]]],
    )
    assert mesh.normals is None  # the file had none


def test_gltf_nodes_are_concatenated_with_their_transforms(tmp_path):
    """Two nodes with one mesh each: positions moved by each node's transform, normals by its
    inverse transpose (trimesh's own Scene.dump() drops the file's normals)."""
    a, b = _sphere(1), _sphere(1, radius=0.05)
    transform = np.diag([2.0, 1.0, 1.0, 1.0])
    transform[:3, 3] = [0.3, 0.0, 0.0]
    scene = trimesh.Scene()
    for name, m, t in (("a", a, np.eye(4)), ("b", b, transform)):
        tm = trimesh.Trimesh(m.vertices, m.faces, vertex_normals=m.normals, process=False)
        scene.add_geometry(tm, node_name=name, geom_name=name, transform=t)
    path = tmp_path / "two.glb"
    path.write_bytes(scene.export(file_type="glb", include_normals=True))
    mesh = read_mesh(path)
    n_a = len(a.vertices)
    np.testing.assert_array_equal(mesh.faces, np.vstack([a.faces, b.faces + n_a]))
    expected = np.vstack([a.vertices, b.vertices * [2, 1, 1] + [0.3, 0, 0]])
    np.testing.assert_allclose(mesh.vertices, expected, atol=1e-7)
    nb = b.normals / [2, 1, 1]
    np.testing.assert_allclose(mesh.normals[n_a:], nb / np.linalg.norm(nb, axis=1, keepdims=True), atol=1e-6)


def test_writers_weld_normals_across_seams_when_the_mesh_has_none(tmp_path):
    face_model_like = _sphere(1)
    v = np.vstack([face_model_like.vertices, face_model_like.vertices[:1]])  # a seam copy of vertex 0
    f = face_model_like.faces.copy()
    f[f[:, 0] == 0, 0] = len(v) - 1  # some faces use the copy
    n = welded_normals(v, f)
    np.testing.assert_array_equal(n[0], n[-1])
    np.testing.assert_allclose(n[0], face_model_like.normals[0], atol=0.02)  # a coarse sphere's normal
    back = read_mesh(write_glb(tmp_path / "w.glb", MeshData(v, f)))
    np.testing.assert_allclose(back.normals, n, atol=1e-7)


def test_write_mesh_picks_the_writer_by_suffix_and_refuses_others(tmp_path):
    mesh = MeshData(_sphere(1).vertices, _sphere(1).faces)
    for suffix in (".obj", ".glb", ".ply"):
        assert read_mesh(write_mesh(tmp_path / f"m{suffix}", mesh)).faces.shape == mesh.faces.shape
    with pytest.raises(InputError, match=r"m\.stl: cannot write '\.stl'; supported: \.obj, \.glb, \.ply"):
        write_mesh(tmp_path / "m.stl", mesh)


def test_writers_never_overwrite_a_protected_path_and_leave_no_temporaries(tmp_path):
    mesh = _sphere(1)
    obj = write_obj(tmp_path / "m.obj", mesh)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    bigger = MeshData(mesh.vertices * 2, mesh.faces, mesh.uv, mesh.normals, mesh.texture)
    with pytest.raises(InputError, match="m.mtl: refusing to overwrite an input"):
        write_obj(obj, bigger, protect=[tmp_path / "m.mtl"])  # the PNG, written first, is not touched either
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_glb(tmp_path / "m.glb", mesh, protect=[tmp_path / "m.glb"])
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    with pytest.raises(InputError, match="plain file stem"):
        write_obj(tmp_path, mesh, name="../evil")
    with pytest.raises(InputError, match="PLY is written without textures"):
        write_ply(tmp_path / "t.ply", mesh)
    with pytest.raises(InputError, match="mesh: 1 of .* vertices are NaN"):
        write_glb(tmp_path / "n.glb", MeshData(np.vstack([[np.nan, 0, 0], mesh.vertices[1:]]), mesh.faces))


# --- refused texture paths -----------------------------------------------------------------


def _obj_with_texture(folder, map_kd: str, *, name="m"):
    """A one-triangle OBJ whose MTL's map_Kd is ``map_kd`` (as written)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.obj").write_text(
        f"mtllib {name}.mtl\nusemtl skin\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n"
    )
    (folder / f"{name}.mtl").write_text(f"newmtl skin\nKd 0.8 0.8 0.8\nmap_Kd {map_kd}\n")
    return folder / f"{name}.obj"


@pytest.fixture
def secret_png(tmp_path):
    """A texture outside the mesh folder, and a decoy with the same name inside it (trimesh's
    resolver falls back to a file of the same base name, which would hide the refusal)."""
    write_png(tmp_path / "elsewhere" / "secret.png", np.ones((2, 2, 3), np.float32))
    write_png(tmp_path / "meshes" / "secret.png", np.zeros((2, 2, 3), np.float32))
    return tmp_path / "elsewhere" / "secret.png"


@pytest.mark.parametrize("how", ["dotdot", "absolute", "symlink"])
def test_a_texture_path_leaving_the_mesh_folder_is_refused(tmp_path, secret_png, how):
    mesh_dir = tmp_path / "meshes"
    if how == "symlink":
        os.symlink(secret_png, mesh_dir / "link.png")
        ref = "link.png"
    else:
        ref = "../elsewhere/secret.png" if how == "dotdot" else str(secret_png)
    obj = _obj_with_texture(mesh_dir, ref)
    with pytest.raises(InputError, match="outside the mesh's folder") as err:
        read_mesh(obj)
    assert str(obj) in str(err.value) and repr(ref) in str(err.value)


def test_map_kd_options_and_subfolders_are_understood(tmp_path):
    write_png(tmp_path / "m" / "tex" / "skin.png", np.full((2, 2, 3), 0.5, np.float32))
    mesh = read_mesh(_obj_with_texture(tmp_path / "m", "-s 1 1 1 -bm 0.5 tex/skin.png"))
    np.testing.assert_allclose(mesh.texture, srgb_to_linear(np.round(linear_to_srgb(0.5) * 255) / 255))


def test_escaping_mtllib_gltf_uri_and_ply_texture_file_are_refused(tmp_path, secret_png):
    mesh_dir = tmp_path / "meshes"
    (tmp_path / "elsewhere" / "x.mtl").write_text("newmtl a\n")
    (mesh_dir / "a.obj").write_text("mtllib ../elsewhere/x.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(InputError, match=r"a\.obj: material library \(mtllib\) '\.\./elsewhere/x\.mtl'.*outside"):
        read_mesh(mesh_dir / "a.obj")

    gltf = write_glb(mesh_dir / "s.glb", _sphere(1))
    tree, binary = _glb_chunks(gltf)
    (mesh_dir / "s.bin").write_bytes(binary)
    tree["buffers"][0]["uri"] = "s.bin"
    tree["images"] = [{"uri": "../elsewhere/secret.png"}]
    (mesh_dir / "s.gltf").write_text(json.dumps(tree))
    with pytest.raises(InputError, match=r"s\.gltf: glTF image uri '\.\./elsewhere/secret\.png'.*outside"):
        read_mesh(mesh_dir / "s.gltf")

    ply = mesh_dir / "t.ply"
    ply.write_text(
        "ply\nformat ascii 1.0\ncomment TextureFile ../elsewhere/secret.png\nelement vertex 3\n"
        "property float x\nproperty float y\nproperty float z\nproperty float s\nproperty float t\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n"
    )
    with pytest.raises(InputError, match=r"t\.ply: texture \(comment TextureFile\).*outside"):
        read_mesh(ply)


def test_a_gltf_with_its_buffer_and_texture_in_the_folder_loads(tmp_path):
    mesh = _sphere(1)
    tree, binary = _glb_chunks(write_glb(tmp_path / "s.glb", mesh))
    (tmp_path / "s.bin").write_bytes(binary)
    tree["buffers"][0]["uri"] = "s.bin"
    (tmp_path / "s.gltf").write_text(json.dumps(tree))
    back = read_mesh(tmp_path / "s.gltf")
    np.testing.assert_allclose(back.vertices, mesh.vertices, atol=1e-8)
    assert _srgb_codes_apart(back.texture, mesh.texture) <= HALF_CODE


# --- bad meshes ----------------------------------------------------------------------------

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
PLY_HEAD = (
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
)

BAD_MESHES = {
    "no faces (obj)": ("m.obj", TRI, r"m\.obj: no faces"),
    "no faces (ply)": (
        "m.ply",
        PLY_HEAD.replace("element face 1\nproperty list uchar int vertex_indices\n", "") + "0 0 0\n1 0 0\n0 1 0\n",
        r"m\.ply: no faces",
    ),
    "nan vertex (obj)": (
        "m.obj",
        TRI.replace("v 1 0 0", "v 1 nan 0") + "f 1 2 3\n",
        r"m\.obj: 1 of 3 vertices are NaN or Inf \(first: index 1\)",
    ),
    "inf vertex (ply)": (
        "m.ply",
        PLY_HEAD + "0 0 0\n1 0 inf\n0 1 0\n3 0 1 2\n",
        r"m\.ply: 1 of 3 vertices are NaN or Inf",
    ),
    "index out of range (obj)": (
        "m.obj",
        TRI + "f 1 2 4\n",
        r"m\.obj: a face uses v index 4 but the file has 3 v lines",
    ),
    "index 0 (obj)": ("m.obj", TRI + "f 0 1 2\n", r"m\.obj: a face uses v index 0 but the file has 3 v lines"),
    "vt index out of range (obj)": (
        "m.obj",
        TRI + "vt 0 0\nf 1/1 2/1 3/2\n",
        r"m\.obj: a face uses vt index 2 but the file has 1 vt lines",
    ),
    "index out of range (ply)": (
        "m.ply",
        PLY_HEAD + "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
        r"m\.ply: a face uses vertex index 7, outside the 3 vertices \(0\.\.2\)",
    ),
    "degenerate only (obj)": (
        "m.obj",
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 1 4\n",
        r"m\.obj: all 2 faces have zero area \(degenerate\)",
    ),
    "degenerate only (ply)": (
        "m.ply",
        PLY_HEAD + "0 0 0\n0 0 0\n0 0 0\n3 0 1 2\n",
        r"m\.ply: all 1 faces have zero area",
    ),
    "empty": ("m.obj", "", r"m\.obj: empty file; expected OBJ mesh data"),
    "binary garbage": ("m.obj", b"\x00\x01\xfe" * 30, r"m\.obj: binary data; an OBJ file is text"),
    "unparseable number": ("m.obj", TRI + "f 1 2 x\n", r"m\.obj: line 4: a face corner is not made of integers"),
    "wrong ply header": ("m.ply", "plx" + PLY_HEAD[3:], r"m\.ply: not a PLY file \(it must start with 'ply'\)"),
    "wrong glb header": ("m.glb", b"gLTF" + b"\x00" * 40, r"m\.glb: not a readable binary glTF"),
    "unsupported format": (
        "m.stl",
        "solid x\n",
        r"m\.stl: unsupported mesh format '\.stl'; supported: \.obj, \.glb, \.gltf, \.ply",
    ),
}


@pytest.mark.parametrize("case", BAD_MESHES, ids=list(BAD_MESHES))
def test_each_bad_mesh_gets_its_clear_error(tmp_path, case):
    name, content, message = BAD_MESHES[case]
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(InputError, match=message):
        read_mesh(path)


def test_bad_glb_contents_get_their_clear_errors(tmp_path):
    good = write_glb(tmp_path / "tri.glb", MeshData([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
    tree, binary = _glb_chunks(good)
    start = len(good.read_bytes()) - len(binary)
    prim = tree["meshes"][0]["primitives"][0]

    def patched(name, accessor, value):
        view = tree["bufferViews"][tree["accessors"][accessor]["bufferView"]]
        data = _overwrite(good.read_bytes(), start + view.get("byteOffset", 0), value)
        (tmp_path / name).write_bytes(data)
        return tmp_path / name

    with pytest.raises(InputError, match=r"oor\.glb: a face uses vertex index 9, outside the 3 vertices"):
        read_mesh(patched("oor.glb", prim["indices"], np.uint32(9).tobytes()))
    with pytest.raises(InputError, match=r"nan\.glb: 1 of 3 vertices are NaN or Inf"):
        read_mesh(patched("nan.glb", prim["attributes"]["POSITION"], np.float32(np.nan).tobytes()))


def test_missing_files_are_named_and_a_missing_texture_or_mtl_is_a_warning(tmp_path):
    with pytest.raises(InputError, match=r"nothere\.obj: mesh file not found"):
        read_mesh(tmp_path / "nothere.obj")
    with pytest.warns(InputWarning, match=r"m\.obj: texture \(map_Kd in m\.mtl\) 'gone\.png' not found in .*untextured"):
        mesh = read_mesh(_obj_with_texture(tmp_path / "a", "gone.png"))
    assert mesh.texture is None and mesh.textures == () and mesh.materials == ("skin",)
    obj = _obj_with_texture(tmp_path / "b", "broken.png")
    (tmp_path / "b" / "broken.png").write_bytes(b"\x89PNG not really")
    with pytest.raises(InputError, match=r"m\.obj: texture \(map_Kd in m\.mtl\) 'broken\.png' is unreadable"):
        read_mesh(obj)
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "m.obj").write_text("mtllib lost.mtl\n" + TRI + "usemtl skin\nf 1 2 3\n")
    with pytest.warns(InputWarning, match=r"m\.obj: material library \(mtllib\) 'lost\.mtl' not found in .*without"):
        mesh = read_mesh(tmp_path / "c" / "m.obj")
    assert mesh.materials == ("skin",) and len(mesh.faces) == 1


def test_a_texture_without_uvs_is_refused_and_several_textures_are_read(tmp_path):
    obj = _obj_with_texture(tmp_path / "a", "t.png")
    write_png(tmp_path / "a" / "t.png", np.zeros((2, 2, 3), np.float32))
    obj.write_text("mtllib m.mtl\nusemtl skin\n" + TRI + "f 1 2 3\n")
    with pytest.raises(InputError, match=r"m\.obj: has a texture \(t\.png\) but no usable UVs"):
        read_mesh(obj)
    write_png(tmp_path / "a" / "u.png", np.ones((2, 2, 3), np.float32))
    (tmp_path / "a" / "m.mtl").write_text("newmtl skin\nmap_Kd t.png\nnewmtl eyes\nmap_Kd u.png\n")
    obj.write_text("mtllib m.mtl\n" + TRI + "vt 0 0\nusemtl skin\nf 1/1 2/1 3/1\nusemtl eyes\nf 1/1 3/1 2/1\n")
    mesh = read_mesh(obj)
    assert mesh.texture is None and mesh.materials == ("skin", "eyes")
    assert [(s.materials, s.name, sorted(s.images)) for s in mesh.textures] == [(("skin",), "t.png", [0]), (("eyes",), "u.png", [0])]
    images, which, _ = mesh.face_images()
    assert [float(images[i].mean()) for i in which] == [0.0, 1.0]


# --- no crash on broken files --------------------------------------------------------------


@pytest.fixture(scope="module")
def valid_files(tmp_path_factory):
    """Valid small OBJ(+MTL+PNG), GLB and PLY files, as bytes, and a folder to break them in."""
    folder = tmp_path_factory.mktemp("valid")
    sphere = _sphere(1, texture_size=(4, 4))
    colors = np.random.default_rng(2).random((len(sphere.vertices), 3), dtype=np.float32)
    write_obj(folder / "v.obj", sphere)
    write_glb(folder / "v.glb", sphere)
    write_ply(folder / "v.ply", MeshData(sphere.vertices, sphere.faces, vertex_colors=colors))
    return folder, {s: (folder / f"v{s}").read_bytes() for s in (".obj", ".glb", ".ply")}


def check_read_or_refuse(path):
    """read_mesh either refuses with an InputError naming the file, or returns a valid mesh."""
    try:
        mesh = read_mesh(path)
    except InputError as exc:
        assert str(path) in str(exc)
        return
    assert len(mesh.faces) and mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices)
    assert np.all(np.isfinite(mesh.vertices))


def _overwrite(data: bytes, at: int, new: bytes) -> bytes:
    return data[:at] + new + data[at + len(new) :]


BROKEN = {
    "truncated obj": (".obj", lambda b: b[: len(b) // 2]),
    "truncated obj face line": (".obj", lambda b: b[: b.rindex(b"f ") + 9]),  # 'f 12/12/12 1'
    "obj face corner cut": (".obj", lambda b: b[: b.rindex(b"f ") + 2] + b"7/7/7 8/8/8 9"),
    "truncated glb": (".glb", lambda b: b[: len(b) // 2]),
    "glb header only": (".glb", lambda b: b[:12]),
    "truncated ply": (".ply", lambda b: b[: len(b) // 2]),
    "ply header only": (".ply", lambda b: b[: b.index(b"end_header") + 11]),
    "glb with the ply's bytes": (".ply", lambda b: b),
    "nan in ply": (".ply", lambda b: _overwrite(b, b.index(b"end_header\n") + 11, np.float32([np.nan] * 3).tobytes())),
}


@pytest.mark.parametrize("case", BROKEN, ids=list(BROKEN))
def test_broken_corpus_is_refused_not_crashed(valid_files, case):
    folder, files = valid_files
    suffix, damage = BROKEN[case]
    path = folder / f"broken{'.glb' if case.startswith('glb with') else suffix}"
    path.write_bytes(damage(files[suffix]))
    with pytest.raises(InputError, match=str(path)):
        read_mesh(path)


_SETTINGS = settings(
    max_examples=60, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@_SETTINGS
@given(suffix=st.sampled_from([".obj", ".glb", ".ply"]), data=st.binary(max_size=600))
def test_random_bytes_never_crash_the_reader(valid_files, suffix, data):
    folder, _ = valid_files
    path = folder / f"random{suffix}"
    path.write_bytes(data)
    check_read_or_refuse(path)


@_SETTINGS
@given(suffix=st.sampled_from([".obj", ".glb", ".ply"]), cut=st.floats(0.0, 1.0))
def test_random_truncations_never_crash_the_reader(valid_files, suffix, cut):
    folder, files = valid_files
    path = folder / f"cut{suffix}"
    path.write_bytes(files[suffix][: int(cut * len(files[suffix]))])
    check_read_or_refuse(path)


@_SETTINGS
@given(
    suffix=st.sampled_from([".obj", ".glb", ".ply"]),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(0, 255)), min_size=1, max_size=8),
)
def test_random_byte_changes_never_crash_the_reader(valid_files, suffix, flips):
    folder, files = valid_files
    data = bytearray(files[suffix])
    for where, value in flips:
        data[int(where * len(data))] = value
    path = folder / f"flip{suffix}"
    path.write_bytes(bytes(data))
    check_read_or_refuse(path)


_number = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.sampled_from(["x", "", "1e999", "-0"]))
_index = st.one_of(st.integers(-6, 8).map(str), st.sampled_from(["", "x", "99999999999999999999"]))
_corner = st.tuples(_index, st.sampled_from(["", "/", "//"]), _index).map("".join)
_obj_line = st.one_of(
    st.lists(_number, min_size=2, max_size=4).map(lambda xs: "v " + " ".join(xs)),
    st.lists(_number, min_size=1, max_size=3).map(lambda xs: "vt " + " ".join(xs)),
    st.lists(_number, min_size=2, max_size=3).map(lambda xs: "vn " + " ".join(xs)),
    st.lists(_corner, min_size=0, max_size=5).map(lambda cs: "f " + " ".join(cs)),
    st.sampled_from(["usemtl a", "mtllib v.mtl", "o x", "g y", "s 1", "# c", "vp 1", "l 1 2"]),
)


@_SETTINGS
@given(lines=st.lists(_obj_line, max_size=14))
def test_random_obj_text_never_crashes_the_reader(valid_files, lines):
    """OBJ-shaped text (v/vt/vn/f lines with bad numbers, bad and out-of-range indices)."""
    folder, _ = valid_files
    path = folder / "text.obj"
    path.write_text("\n".join(lines) + "\n")
    check_read_or_refuse(path)


# --- the file's index space (issue 18, item 1) ----------------------------------------------

ICT = Path(__file__).resolve().parent / "data" / "ict"


@pytest.fixture(scope="module")
def ict(tmp_path_factory):
    """tests/data/ict's piece of ICT FaceKit (MIT), unpacked with its MTL."""
    folder = tmp_path_factory.mktemp("ict")
    (folder / "head.obj").write_bytes(gzip.decompress((ICT / "ict_piece.obj.gz").read_bytes()))
    (folder / "ICTFaceModelMaterial.mtl").write_bytes((ICT / "ICTFaceModelMaterial.mtl").read_bytes())
    return folder / "head.obj"


def _v_lines(path) -> np.ndarray:
    """The file's v lines parsed by Python's float, in file order (an independent reader)."""
    return np.array([[float(x) for x in ln.split()[1:4]] for ln in open(path) if ln.startswith("v ")])


def test_obj_reader_parses_every_corner_form_negative_indices_ngons_groups_and_colours(tmp_path):
    text = (
        "# a comment\nmtllib none.mtl\n"
        "v 0 0 0 1 0.5 0\nv 1 0 0 1 0.5 0\n  v 1 1 0 0 0 1 # trailing comment\nv 0 1 0 0 0 1\nv 2 0.5 0 1 1 1\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5\n"
        "vn 0 0 1\n"
        "o thing\ng left\nusemtl a\nf 1/1/1 2/2/1 3/3/1 4/4/1\n"  # a quad, v/vt/vn
        "g right\nusemtl\tb\nf -4/-1/-1 5/5/1 \\\n -3/3/1\n"  # negative indices (v 2 with vt 5: a seam), a joined line
        "f 2/2/1 5/5/1 3/3/1\n"
    )
    (tmp_path / "m.obj").write_text(text)
    with pytest.warns(InputWarning, match=r"'none\.mtl' not found"):
        mesh = read_mesh(tmp_path / "m.obj")
    # one vertex per distinct (v, vt, vn) corner, in v order
    np.testing.assert_array_equal(mesh.file_vertex, [0, 1, 1, 2, 3, 4])
    assert mesh.n_file_vertices == 5 and mesh.materials == ("a", "b") and mesh.groups == ("left", "right")
    np.testing.assert_array_equal(mesh.face_polygon, [0, 0, 1, 2])  # the quad is two triangles
    np.testing.assert_array_equal(mesh.face_material, [0, 0, 1, 1])
    np.testing.assert_array_equal(mesh.face_group, [0, 0, 1, 1])
    np.testing.assert_array_equal(mesh.file_vertex[mesh.faces], [[0, 1, 2], [0, 2, 3], [1, 4, 2], [1, 4, 2]])
    np.testing.assert_array_equal(mesh.faces[2:], [[2, 5, 3], [1, 5, 3]])  # v 2's two copies
    np.testing.assert_array_equal(mesh.uv[mesh.faces[2]], [[0.5, 0], [0.5, 0], [1, 1]])  # "vt 0.5": v = 0
    np.testing.assert_array_equal(mesh.normals, np.tile([0.0, 0.0, 1.0], (6, 1)))
    np.testing.assert_allclose(mesh.vertex_colors[0], srgb_to_linear(np.float32([1, 0.5, 0])), rtol=1e-6)
    np.testing.assert_array_equal(mesh.file_positions(), _v_lines_text(text))


def _v_lines_text(text: str) -> np.ndarray:
    return np.array([[float(x) for x in ln.split()[1:4]] for ln in text.splitlines() if ln.strip().startswith("v ")])


def test_obj_numbers_are_read_exactly(tmp_path):
    """Shortest decimals, 17-digit ones, exponents and a 25-digit mantissa: the numba fast
    path or Python's float, always equal to float(text)."""
    rng = np.random.default_rng(3)
    values = np.r_[rng.normal(size=60) * 10.0 ** rng.integers(-12, 12, 60), 0.1, -0.0, 5e-324, 1.7976931348623157e308]
    texts = [repr(float(x)) for x in values] + ["1234567890.12345678901234567", "-1e-5", "+3.5E+2", "7."]
    rows = [texts[i : i + 3] for i in range(0, len(texts) - 2, 3)]
    obj = "".join(f"v {' '.join(r)}\n" for r in rows) + "f 1 2 3\n"
    (tmp_path / "n.obj").write_text(obj)
    parsed = read_mesh(tmp_path / "n.obj").file_positions()
    expected = np.array([[float(t) for t in r] for r in rows])
    used = np.isfinite(parsed).all(axis=1)
    np.testing.assert_array_equal(parsed[used], expected[used])  # bit for bit
    assert used.sum() == 3


def test_ict_landmark_indices_land_on_their_own_v_lines(ict):
    """ICT's 68 landmark indices point into the OBJ's v lines: every one resolves to its own
    line's point, through load_mesh_landmarks and landmark_pairs alike (trimesh's renumbered
    vertices put 0 of 68 there: the issue's failure)."""
    from eri3d.io.pointfiles import load_mesh_landmarks
    from eri3d.meshes.register import landmark_pairs

    mesh = read_mesh(ict)
    assert len(mesh.vertices) > mesh.n_file_vertices - 2000  # seams split vertices, unused v lines dropped
    v = _v_lines(ict)
    assert mesh.n_file_vertices == len(v)
    indices = json.loads((ICT / "landmarks68.json").read_text())
    marks = load_mesh_landmarks(ICT / "landmarks68.json", mesh=mesh)
    np.testing.assert_array_equal(np.array(marks), v[indices])
    np.testing.assert_array_equal(landmark_pairs(indices, mesh).points, v[indices])
    tm = trimesh.load(ict, process=False, force="mesh")
    assert np.sum(np.all(np.asarray(tm.vertices)[indices] == v[indices], axis=1)) < 10


def test_landmark_indices_outside_the_file_or_on_unused_vertices_are_named(ict, tmp_path):
    from eri3d.io.pointfiles import load_mesh_landmarks

    mesh = read_mesh(ict)
    path = tmp_path / "marks.json"
    path.write_text(json.dumps({"nose_tip": 99999}))
    with pytest.raises(InputError, match=r"marks\.json: landmark 'nose_tip' is vertex index 99999, outside the file's"):
        load_mesh_landmarks(path, mesh=mesh)
    path.write_text(json.dumps({"nose_tip": 10000}))  # a head-and-neck v line no face of the piece uses
    with pytest.raises(InputError, match=r"landmark 'nose_tip' is vertex index 10000, a vertex no face .* uses"):
        load_mesh_landmarks(path, mesh=mesh)


def test_rewriting_an_obj_keeps_its_text_and_moves_only_the_v_lines(ict, tmp_path):
    from eri3d.io.meshwrite import write_like_source

    mesh = read_mesh(ict)
    source = ict.read_text().splitlines()
    same = write_like_source(tmp_path / "same" / "B.obj", mesh, mesh.file_positions())
    assert [p.name for p in same] == ["B.mtl", "B.obj"]
    out = (tmp_path / "same" / "B.obj").read_text().splitlines()
    changed = [i for i, (a, b) in enumerate(zip(source, out)) if a != b]
    assert len(out) == len(source) and [out[i] for i in changed] == ["mtllib B.mtl"]
    mtl = (tmp_path / "same" / "B.mtl").read_text()
    assert mtl.split("\n", 1)[1] == (ICT / "ICTFaceModelMaterial.mtl").read_text()  # the user's MTL, whole
    # move every used vertex: only those v lines change, and they read back exactly
    moved = mesh.file_positions() * 1.01 + [0.5, -0.25, 1.0]
    write_like_source(tmp_path / "moved" / "B.obj", mesh, moved)
    text = (tmp_path / "moved" / "B.obj").read_text().splitlines()
    assert len(text) == len(source)
    differ = {i for i, (a, b) in enumerate(zip(source, text)) if a != b}
    v_lines = [i for i, line in enumerate(source) if line.startswith("v ")]
    used = np.isfinite(moved).all(axis=1)
    assert differ == {v_lines[i] for i in np.flatnonzero(used)} | {source.index("mtllib ICTFaceModelMaterial.mtl")}
    back = read_mesh(tmp_path / "moved" / "B.obj")
    np.testing.assert_array_equal(back.file_positions()[used], moved[used])
    np.testing.assert_array_equal(back.faces, mesh.faces)
    sizes = [len(line.split()) - 1 for line in text if line.startswith("f ")]
    assert sizes == [len(line.split()) - 1 for line in source if line.startswith("f ")] and sizes.count(4) > 10000


def test_vn_lines_turn_with_the_surface(tmp_path):
    """A quad sphere with normals, turned by a rotation: its vn lines are turned by it."""
    from scipy.spatial.transform import Rotation

    from eri3d.io.meshwrite import write_like_source

    ico = trimesh.creation.uv_sphere(radius=1.0, count=[8, 12])
    v, f = np.asarray(ico.vertices), np.asarray(ico.faces)
    n = v / np.linalg.norm(v, axis=1, keepdims=True)
    lines = [f"v {a} {b} {c}" for a, b, c in v] + [f"vn {a} {b} {c}" for a, b, c in n]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in f]
    (tmp_path / "s.obj").write_text("\n".join(lines) + "\n")
    mesh = read_mesh(tmp_path / "s.obj")
    rot = Rotation.from_euler("xyz", [20, -35, 50], degrees=True).as_matrix()
    write_like_source(tmp_path / "out" / "s.obj", mesh, mesh.file_positions() @ rot.T)
    back = read_mesh(tmp_path / "out" / "s.obj")
    turned = mesh.normals @ rot.T
    np.testing.assert_allclose(back.normals, turned, atol=1e-12)
    assert not (tmp_path / "out" / "s.mtl").exists()  # no textures, no library: none written


def test_new_uvs_rewrite_vt_and_f_lines_of_those_polygons_only(ict, tmp_path):
    """Re-unwrapped triangles: new vt lines after the file's, their polygons' f lines rewritten
    (a quad cut by a seam becomes two triangles), everything else as in the file."""
    from eri3d.io.meshwrite import write_like_source

    mesh = read_mesh(ict)
    corner_uv = mesh.uv[mesh.faces].copy()
    sclera = mesh.face_material == mesh.materials.index("M_ScleraLeft")
    tris = np.flatnonzero(sclera)
    corner_uv[tris] = np.random.default_rng(0).random((len(tris), 3, 2))  # every triangle its own chart
    quad_tri = tris[np.bincount(mesh.face_polygon[tris])[mesh.face_polygon[tris]] == 2]
    whole = quad_tri[::2][:5]  # some quads keep consistent UVs: they stay quads
    for t in whole:
        corner_uv[t + 1, 0], corner_uv[t + 1, 1] = corner_uv[t, 0], corner_uv[t, 2]
    write_like_source(tmp_path / "B.obj", mesh, mesh.file_positions(), corner_uv=corner_uv)
    back = read_mesh(tmp_path / "B.obj")
    np.testing.assert_array_equal(back.uv[back.faces], corner_uv)
    np.testing.assert_array_equal(back.file_vertex[back.faces], mesh.file_vertex[mesh.faces])
    np.testing.assert_array_equal(back.face_material, mesh.face_material)
    src, out = ict.read_text().splitlines(), (tmp_path / "B.obj").read_text().splitlines()
    # quads cut by the random charts became two f lines each; the 5 consistent ones stay quads
    assert sum(ln.startswith("f ") for ln in out) == sum(ln.startswith("f ") for ln in src) + len(quad_tri) // 2 - 5
    # the new vt lines are one block right after the file's last vt line
    last_vt = max(i for i, ln in enumerate(src) if ln.startswith("vt "))
    n_new = sum(ln.startswith("vt ") for ln in out) - sum(ln.startswith("vt ") for ln in src)
    lib = src.index("mtllib ICTFaceModelMaterial.mtl")
    assert n_new > 0 and out[lib] == "mtllib B.mtl" and out[: last_vt + 1] == src[:lib] + ["mtllib B.mtl"] + src[lib + 1 : last_vt + 1]
    assert all(ln.startswith("vt ") for ln in out[last_vt + 1 : last_vt + 1 + n_new])
    # every f line of another material is unchanged and in place
    polys = [ln for ln in src if ln.startswith("f ")]
    redone = set(np.unique(mesh.face_polygon[tris]).tolist())
    kept_src = [ln for i, ln in enumerate(polys) if i not in redone]
    out_f = [ln for ln in out if ln.startswith("f ")]
    assert [ln for ln in out_f if ln in set(kept_src)] == kept_src
    assert [ln for ln in out if not ln.startswith(("f ", "vt ", "mtllib"))] == [
        ln for ln in src if not ln.startswith(("f ", "vt ", "mtllib"))
    ]


def test_glb_and_ply_keep_their_vertex_order_and_ply_its_polygons(tmp_path):
    rng = np.random.default_rng(5)
    v = rng.random((7, 3))
    f = np.array([[3, 0, 6], [5, 1, 2], [6, 4, 3]])
    tm = trimesh.Trimesh(v, f, process=False)
    (tmp_path / "m.glb").write_bytes(tm.export(file_type="glb"))
    g = read_mesh(tmp_path / "m.glb")
    np.testing.assert_allclose(g.vertices, v, rtol=1e-7)
    np.testing.assert_array_equal(g.faces, f)
    np.testing.assert_array_equal(g.file_vertex, np.arange(7))
    head = (
        "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 3\nproperty list uchar int vertex_indices\nend_header\n"
    )
    body = "".join(f"{a} {b} {c}\n" for a, b, c in rng.random((6, 3)).astype(np.float32)) + "4 0 1 2 3\n3 1 4 2\n5 5 0 3 2 4\n"
    (tmp_path / "m.ply").write_text(head + body)
    p = read_mesh(tmp_path / "m.ply")
    np.testing.assert_array_equal(p.face_polygon, [0, 0, 1, 2, 2, 2])  # file order (trimesh puts triangles first)
    np.testing.assert_array_equal(p.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2], [5, 0, 3], [5, 3, 2], [5, 2, 4]])


def test_ply_with_uvs_per_face_corner_keeps_file_indices(tmp_path):
    head = (
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 2\nproperty list uchar int vertex_indices\nproperty list uchar float texcoord\nend_header\n"
    )
    body = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2 6 0 0 1 0 1 1\n3 0 2 3 6 0.5 0.5 1 1 0 1\n"
    (tmp_path / "t.ply").write_text(head + body)
    m = read_mesh(tmp_path / "t.ply")
    np.testing.assert_array_equal(m.file_vertex, [0, 0, 1, 2, 3])  # vertex 0 has two UVs
    np.testing.assert_array_equal(m.file_vertex[m.faces], [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(m.uv[m.faces[1]], [[0.5, 0.5], [1, 1], [0, 1]])


def test_glb_and_ply_written_like_their_source_keep_order_polygons_and_tiles(tmp_path):
    from eri3d.io.meshwrite import write_like_source

    head = (
        "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
    )
    body = "0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0 9 9 9\n2 0 0 1 2 3\n2 1 0 4 5 6\n4 0 1 2 3\n4 1 4 5 2\n"
    (tmp_path / "q.ply").write_text(head + body)
    src = read_mesh(tmp_path / "q.ply")
    moved = src.file_positions() + [0.0, 0.0, 0.5]
    write_like_source(tmp_path / "out" / "q.ply", src, moved)
    back = read_mesh(tmp_path / "out" / "q.ply")
    np.testing.assert_allclose(back.vertices, moved, rtol=1e-7)
    np.testing.assert_array_equal(back.faces, src.faces)
    np.testing.assert_array_equal(back.face_polygon, src.face_polygon)  # two quads, as in the file
    assert _srgb_codes_apart(back.vertex_colors, src.vertex_colors) <= HALF_CODE
    # an OBJ over two UDIM tiles, as GLB: a primitive per (material, tile) with its own image
    (tmp_path / "two.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 2 0 0\nv 2 1 0\nvt 0.1 0.1\nvt 0.9 0.1\nvt 0.9 0.9\nvt 1.1 0.1\nvt 1.9 0.1\n"
        "vt 1.9 0.9\nusemtl a\nf 1/1 2/2 3/3\nf 2/4 4/5 5/6\n"
    )
    two = read_mesh(tmp_path / "two.obj")
    red, blue = np.zeros((4, 4, 3), np.float32), np.zeros((4, 4, 3), np.float32)
    red[..., 0], blue[..., 2] = 1.0, 1.0
    sets = (TextureSet(("a",), {1001: red, 1002: blue}),)
    write_like_source(tmp_path / "out" / "two.glb", two, two.file_positions(), textures=sets)
    glb = read_mesh(tmp_path / "out" / "two.glb")
    assert glb.materials == ("a.1001", "a.1002") and len(glb.textures) == 2
    images, which, _ = glb.face_images()
    assert images[which[0]][0, 0, 0] == 1.0 and images[which[1]][0, 0, 2] == 1.0
    np.testing.assert_allclose(glb.uv[glb.faces], two.uv[two.faces], atol=1e-7)  # UVs as in the file


def test_a_glb_is_patched_in_place_keeping_morph_targets_skins_and_node_transforms(tmp_path):
    """A GLB with a node matrix, a morph target and a skin: B' moves its POSITION and NORMAL
    accessors and replaces its base colour image; everything else stays as in the file."""
    from eri3d.io.meshwrite import write_like_source

    sphere = _sphere(1)
    src = write_glb(tmp_path / "rig.glb", sphere)
    tree, binary = _glb_chunks(src)
    binary = bytearray(binary)
    n = len(sphere.vertices)
    delta = np.random.default_rng(1).normal(size=(n, 3)).astype(np.float32) * 0.01
    tree["bufferViews"].append({"buffer": 0, "byteOffset": len(binary), "byteLength": delta.nbytes})
    binary += delta.tobytes()
    tree["accessors"].append(
        {"bufferView": len(tree["bufferViews"]) - 1, "componentType": 5126, "count": n, "type": "VEC3",
         "min": delta.min(0).tolist(), "max": delta.max(0).tolist()}
    )
    prim = tree["meshes"][0]["primitives"][0]
    prim["targets"] = [{"POSITION": len(tree["accessors"]) - 1}]
    tree["meshes"][0]["weights"] = [0.25]
    node = next(i for i, nd in enumerate(tree["nodes"]) if "mesh" in nd)
    tree["nodes"][node]["matrix"] = [2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0.5, 0, 0, 1]
    tree["nodes"].append({"name": "joint"})
    tree["skins"] = [{"joints": [len(tree["nodes"]) - 1]}]
    tree["nodes"][node]["skin"] = 0
    tree["scenes"][0]["nodes"].append(len(tree["nodes"]) - 1)
    js = json.dumps(tree).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\x00" * (-len(binary) % 4)
    (tmp_path / "rig.glb").write_bytes(
        struct.pack("<4sII", b"glTF", 2, 28 + len(js) + len(binary)) + struct.pack("<I4s", len(js), b"JSON") + js
        + struct.pack("<I4s", len(binary), b"BIN\x00") + bytes(binary)
    )
    mesh = read_mesh(tmp_path / "rig.glb")
    np.testing.assert_allclose(mesh.vertices, 2 * sphere.vertices + [0.5, 0, 0], atol=1e-7)
    moved = mesh.file_positions() + [0.0, 0.1, 0.0]
    new = np.full((4, 4, 3), 0.25, np.float32)
    out = tmp_path / "out" / "B.glb"
    write_like_source(out, mesh, moved, textures=(TextureSet(mesh.materials, {0: new}),))
    after, after_bin = _glb_chunks(out)
    for key in ("skins", "scenes"):
        assert after[key] == tree[key]
    assert after["nodes"] == tree["nodes"] and after["meshes"] == tree["meshes"]
    target = _glb_accessor(after, after_bin, after["meshes"][0]["primitives"][0]["targets"][0]["POSITION"])
    np.testing.assert_array_equal(target, delta)  # the morph target, byte for byte
    back = read_mesh(out)
    np.testing.assert_allclose(back.vertices, moved, atol=2e-7)  # float32
    np.testing.assert_allclose(back.normals, mesh.normals, atol=1e-6)  # a translation turns nothing
    assert len(after["images"]) == 1 and _srgb_codes_apart(back.texture, new) <= HALF_CODE
