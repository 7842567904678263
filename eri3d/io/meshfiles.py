"""Mesh files at the package edge: OBJ (with MTL and texture), glTF/GLB and PLY, through trimesh.

:func:`read_mesh` returns a :class:`MeshData` of plain arrays (this layer does not know
:class:`eri3d.geometry.TexturedMesh`; converting is one call elsewhere). :func:`write_obj`,
:func:`write_glb` and :func:`write_ply` write one back, atomically, never over a path in
``protect``.

Colour spaces
-------------
In memory, textures and vertex colours are linear float32 in [0, 1]. Texture images (OBJ
``map_Kd``, PLY ``TextureFile``, glTF ``baseColorTexture``) and PLY/OBJ vertex colours are
sRGB in the file and decoded with the exact curve; glTF ``COLOR_0`` and ``baseColorFactor``
are linear by the glTF 2.0 specification and kept as they are (the factor multiplies the
texture or, on an untextured glTF mesh, becomes its vertex colour). OBJ ``Kd`` colours are
ignored: exporters write arbitrary ones (trimesh writes 0.4) next to a texture.

Texture row 0 is ``v = 1`` (the top of the image), as in the whole package.

Vertex order (what the reader guarantees)
-----------------------------------------
* glTF/GLB and PLY: the file's vertex order. Several meshes (glTF primitives) are
  concatenated in the file's mesh order (trimesh's scene graph lists them reversed), each
  moved by its node's transform (normals by its inverse transpose); a mesh instanced by
  several nodes appears once per node.
* OBJ: trimesh makes one vertex per distinct ``v/vt/vn`` corner combination, so a
  position with two UVs (a seam) becomes two vertices. Vertices come in the order of their
  ``v`` index (seam copies of one ``v`` next to each other, in no promised order);
  vertices no face uses are dropped. An OBJ in which every ``v`` has one ``vt`` and one
  ``vn`` (what :func:`write_obj` writes) therefore loads in file order. Faces keep file
  order; ``usemtl`` groups do not reorder them (the reader drops those lines before
  trimesh sees them, since it handles the one texture itself). Polygons are triangulated
  by trimesh.

Texture paths
-------------
Files a mesh refers to (MTL libraries, textures, glTF buffers and images) are looked up
inside the mesh's folder only: a reference that resolves outside it (``../x.png``, an
absolute path elsewhere, a symlink that points out) is refused with an
:class:`~eri3d.errors.InputError`, as is a missing or unreadable one. trimesh's own
resolver would instead fall back to a file with the same base name in the folder.
"""

from __future__ import annotations

import io
import json
import re
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ..core.checks import check_triangles
from ..core.color import linear_to_srgb, srgb_to_linear
from ..errors import InputError
from .images import _atomic_write, encode_png, read_image, to_uint8_srgb

__all__ = [
    "MeshData",
    "MESH_FORMATS",
    "read_mesh",
    "write_mesh",
    "write_obj",
    "write_glb",
    "encode_glb",
    "write_ply",
    "welded_normals",
]

MESH_FORMATS = {".obj": "obj", ".glb": "glb", ".gltf": "gltf", ".ply": "ply"}
"""File suffixes :func:`read_mesh` reads (case-insensitive) and trimesh's name for each."""

_DEGENERATE_AREA = 1e-14
"""A face is degenerate (zero area) if its area is at most this times the squared
diagonal of the mesh's bounding box."""


@dataclass(frozen=True, eq=False)
class MeshData:
    """A triangle mesh as read from or written to a file: plain arrays.

    Attributes
    ----------
    vertices : (V, 3) float64       positions, in the file's units (metres for eri3d meshes).
    faces : (F, 3) int64            vertex indices, counter-clockwise seen from outside.
    uv : (V, 2) float64 or None     texture coordinates, u right, v up.
    normals : (V, 3) float64 or None  unit vertex normals from the file (None: the file had none).
    texture : (H, W, 3) float32 or None  linear albedo in [0, 1], row 0 at v = 1; needs ``uv``.
    vertex_colors : (V, 3) float32 or None  linear RGB in [0, 1].
    source : Path or None           the file read, if any.
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None
    normals: np.ndarray | None = None
    texture: np.ndarray | None = None
    vertex_colors: np.ndarray | None = None
    source: Path | None = None

    def __post_init__(self):
        v, f = check_triangles(self.vertices, self.faces, "MeshData")
        fields = {"vertices": v, "faces": f}
        for name, width, dtype in (("uv", 2, np.float64), ("normals", 3, np.float64), ("vertex_colors", 3, np.float32)):
            arr = getattr(self, name)
            if arr is not None:
                arr = np.ascontiguousarray(arr, dtype=dtype)
                if arr.shape != (len(v), width):
                    raise InputError(f"MeshData.{name} must be ({len(v)}, {width}), got {arr.shape}")
            fields[name] = arr
        tex = self.texture
        if tex is not None:
            tex = np.ascontiguousarray(tex, dtype=np.float32)
            if tex.ndim != 3 or tex.shape[2] != 3 or min(tex.shape[:2]) < 1:
                raise InputError(f"MeshData.texture must be (H, W, 3), got {tex.shape}")
            if fields["uv"] is None:
                raise InputError("MeshData.texture needs uv: a texture without texture coordinates cannot be mapped")
        fields["texture"] = tex
        if self.source is not None:
            fields["source"] = Path(self.source)
        for name, arr in fields.items():
            object.__setattr__(self, name, arr)


# --- reading ---------------------------------------------------------------------------


def read_mesh(path) -> MeshData:
    """Read a triangle mesh: OBJ (+MTL + one texture), glTF/GLB (embedded or in-folder
    texture) or PLY (vertex colours).

    Parameters
    ----------
    path : path-like   a ``.obj``, ``.glb``, ``.gltf`` or ``.ply`` file (see :data:`MESH_FORMATS`).

    Returns
    -------
    MeshData
        See the module docstring for vertex order and colour spaces.

    Raises
    ------
    InputError
        Naming the file and the problem: unsupported suffix, missing/empty/unparseable
        file, no faces, non-finite vertices, UVs or normals, faces indexing outside the
        vertices, only zero-area faces, several textures, a texture without UVs, or a
        referenced file (MTL, texture, buffer) that is missing, unreadable or outside
        the mesh's folder.
    """
    path = Path(path)
    fmt = MESH_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise InputError(
            f"{path}: unsupported mesh format {path.suffix or '(no suffix)'!r}; supported: {', '.join(MESH_FORMATS)}"
        )
    if not path.is_file():
        raise InputError(f"{path}: mesh file not found")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if not data.strip():
        raise InputError(f"{path}: empty file; expected {fmt.upper()} mesh data")
    reader = {"obj": _read_obj, "ply": _read_ply, "glb": _read_gltf, "gltf": _read_gltf}[fmt]
    return reader(path, data, fmt)


def _inside(mesh_path: Path, ref: str, what: str, *, must_exist: bool = True) -> Path:
    """``ref`` (as written in the file) resolved inside the mesh's folder, or InputError."""
    folder = mesh_path.parent.resolve()
    if not ref or "\x00" in ref:
        raise InputError(f"{mesh_path}: {what} has an empty or invalid file name {ref!r}")
    try:
        target = (folder / ref).resolve()
        exists = target.is_file()
    except OSError as exc:  # e.g. a name too long for the file system
        raise InputError(f"{mesh_path}: {what} {ref[:80]!r} cannot be looked up ({exc.strerror or exc})") from None
    if not target.is_relative_to(folder):
        raise InputError(
            f"{mesh_path}: {what} {ref!r} resolves to {target}, outside the mesh's folder {folder}; "
            "referenced files must be inside the mesh's folder"
        )
    if must_exist and not exists:
        raise InputError(f"{mesh_path}: {what} {ref!r} not found in {folder}")
    return target


def _read_texture(mesh_path: Path, file: Path, what: str) -> np.ndarray:
    try:
        img = read_image(file)
    except (InputError, OSError) as exc:
        raise InputError(f"{mesh_path}: {what} {file.name!r} is unreadable: {exc}") from None
    return _rgb(img)


# 16-bit colour PNGs: imageio's pillow plugin writes none and reads them as 8 bits, so
# textures of 16 bits go through OpenCV here (grey 16-bit PNGs pillow handles).


def _rgb(img: np.ndarray) -> np.ndarray:
    return np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img


# OBJ ---------------------------------------------------------------------------------------

_MAP_OPTIONS = {"-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1, "-imfchan": 1}
_MAP_OPTIONS |= {"-mm": 2, "-texres": 1, "-o": 3, "-s": 3, "-t": 3}


def _map_file_name(rest: str) -> str:
    """The file name of an MTL ``map_Kd`` statement, after its options (``-s 1 1 1`` ...)."""
    tokens = rest.split()
    i = 0
    while i < len(tokens) and tokens[i].lower() in _MAP_OPTIONS:
        n = _MAP_OPTIONS[tokens[i].lower()]
        i += 1
        if n == 3:  # -o/-s/-t take 1 to 3 numbers
            for _ in range(3):
                if i < len(tokens) and re.fullmatch(r"[-+]?[\d.]+(e[-+]?\d+)?", tokens[i], re.I):
                    i += 1
        else:
            i += n
    return " ".join(tokens[i:])


def _obj_lines(text: str, keyword: str) -> list[str]:
    if keyword not in text:
        return []
    return [m.strip() for m in re.findall(rf"^[ \t]*{keyword}[ \t]+(.*)$", text, flags=re.M)]


def _mtl_textures(obj_path: Path, text: str) -> dict:
    """Material name -> (texture file, name as written, what) or None (untextured), for every
    material of every MTL library the OBJ names."""
    materials: dict = {}
    for line in _obj_lines(text, "mtllib"):
        whole = " " in line and _inside(obj_path, line, "material library (mtllib)", must_exist=False).is_file()
        for ref in [line] if whole else line.split():
            mtl = _inside(obj_path, ref, "material library (mtllib)")
            try:
                mtl_text = mtl.read_bytes().decode("utf-8", errors="replace")
            except OSError as exc:
                raise InputError(f"{obj_path}: material library {ref!r} is unreadable ({exc.strerror})") from None
            current = None
            for raw in mtl_text.splitlines():
                key, _, rest = raw.strip().partition(" ")
                if key.lower() == "newmtl":
                    current = rest.strip()
                    materials[current] = None
                elif key.lower() == "map_kd" and current is not None:
                    ref_tex = _map_file_name(rest)  # refused at once if it leaves the folder
                    what = f"texture (map_Kd in {mtl.name})"
                    materials[current] = (_inside(obj_path, ref_tex, what, must_exist=False), ref_tex, what)
    return materials


def _read_obj(path: Path, data: bytes, fmt: str) -> MeshData:
    if b"\x00" in data:
        raise InputError(f"{path}: binary data; an OBJ file is text (v/vt/vn/f lines)")
    text = data.decode("utf-8", errors="replace")
    short = re.search(r"^[ \t]*f(?:[ \t]++\S++){0,2}+[ \t]*+$", text, flags=re.M)  # possessive: no backtracking
    if short:
        line = text.count("\n", 0, short.start()) + 1
        raise InputError(f"{path}: line {line} is a face with fewer than 3 corners ({short.group().strip()!r})")
    materials = _mtl_textures(path, text)
    used = set(_obj_lines(text, "usemtl")) & set(materials) or set(materials)
    textures = {materials[m][0]: materials[m] for m in sorted(used) if materials[m] is not None}
    if len(textures) > 1:
        raise InputError(
            f"{path}: its materials use {len(textures)} textures ({', '.join(sorted(t.name for t in textures))}); "
            "supported is one texture per mesh (bake them into one atlas)"
        )
    texture = next(iter(textures.values()), None)
    # The texture is read here, so trimesh gets no materials; without usemtl lines it
    # keeps all faces in one group, in file order.
    stripped = re.sub(r"^[ \t]*(usemtl|mtllib)\b.*$", "", text, flags=re.M) if materials or "usemtl" in text else text
    try:
        mesh = _combine(path, _load_parts(path, stripped, fmt, skip_materials=True), srgb_colors=True)
        if mesh["uv"] is None and re.search(r"^[ \t]*f[ \t]+\S*\d/\d", stripped, flags=re.M):
            raise InputError(
                f"{path}: faces have vt indices but trimesh could not use them "
                "(every face corner needs a vt index, f v/vt or f v/vt/vn)"
            )
        _check_mesh(str(path), mesh["vertices"], mesh["faces"], mesh["uv"], mesh["normals"])
    except InputError:
        detail = _obj_diagnosis(stripped)  # trimesh's view hides bad indices (IndexError, index 0)
        if detail:
            raise InputError(f"{path}: {detail}") from None
        raise
    if texture is not None:
        file, ref, what = texture
        _inside(path, ref, what)  # exists
        if mesh["uv"] is None:
            raise InputError(
                f"{path}: has a texture ({ref}) but no usable UVs; "
                "every face corner needs a vt index (f v/vt or f v/vt/vn)"
            )
        mesh["texture"] = _read_texture(path, file, what)
    return _finish(path, mesh, checked=True)


# PLY ---------------------------------------------------------------------------------------


def _read_ply(path: Path, data: bytes, fmt: str) -> MeshData:
    end = data.find(b"end_header")
    header = data[: end if end >= 0 else 4096].decode("latin-1")
    if not header.startswith("ply"):
        raise InputError(f"{path}: not a PLY file (it must start with 'ply'); expected a PLY mesh")
    refs = [m.strip() for m in re.findall(r"^comment\s+TextureFile\s+(.*)$", header, flags=re.M)]
    texture_files = [_inside(path, ref, "texture (comment TextureFile)") for ref in refs]
    parts = _load_parts(path, data, fmt, skip_materials=True)
    mesh = _combine(path, parts, srgb_colors=True)
    if texture_files:
        if mesh["uv"] is None:
            raise InputError(f"{path}: names a texture ({texture_files[0].name}) but has no texture coordinates")
        mesh["texture"] = _read_texture(path, texture_files[0], "texture")
    return _finish(path, mesh)


# glTF / GLB --------------------------------------------------------------------------------


def _gltf_json(data: bytes, fmt: str) -> dict | None:
    """The JSON of a glTF/GLB file, or None if it cannot be found (trimesh then reports)."""
    try:
        if fmt == "glb":
            if data[:4] != b"glTF" or len(data) < 20:
                return None
            length, kind = struct.unpack("<I4s", data[12:20])
            if kind != b"JSON":
                return None
            tree = json.loads(data[20 : 20 + length])
        else:
            tree = json.loads(data)
    except (ValueError, struct.error):
        return None
    return tree if isinstance(tree, dict) else None


def _read_gltf(path: Path, data: bytes, fmt: str) -> MeshData:
    tree = _gltf_json(data, fmt)
    if tree is None:
        what = "binary glTF (GLB: 'glTF' magic, then a JSON chunk)" if fmt == "glb" else "glTF JSON"
        raise InputError(f"{path}: not a readable {what} file")
    for kind in ("buffers", "images"):
        items = tree.get(kind)
        for item in items if isinstance(items, list) else []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:"):
                _inside(path, unquote(uri), f"glTF {kind[:-1]} uri")
    parts = _load_parts(path, data, fmt, resolver=_FolderResolver(path))
    mesh = _combine(path, parts, srgb_colors=False)
    if mesh["texture"] is None and _gltf_has_texture(tree):
        raise InputError(f"{path}: its material has a baseColorTexture that could not be decoded or has no TEXCOORD_0")
    return _finish(path, mesh)


def _gltf_has_texture(tree: dict) -> bool:
    materials = tree.get("materials")
    for m in materials if isinstance(materials, list) else []:
        pbr = m.get("pbrMetallicRoughness") if isinstance(m, dict) else None
        if isinstance(pbr, dict) and "baseColorTexture" in pbr:
            return True
    return False


class _FolderResolver:
    """A trimesh resolver that serves files inside one folder, by their exact name only."""

    def __init__(self, mesh_path: Path):
        self.mesh_path = mesh_path
        self.file_name = mesh_path.name

    def get(self, name: str) -> bytes:
        return _inside(self.mesh_path, unquote(name), "referenced file").read_bytes()

    def __getitem__(self, name: str) -> bytes:
        return self.get(name)

    def namespaced(self, namespace: str):
        return self


# trimesh -> arrays -------------------------------------------------------------------------


def _load_parts(path: Path, data, fmt: str, **kwargs) -> list:
    """trimesh's view of the file (bytes or OBJ text) as (Trimesh, 4x4 transform) pairs;
    any failure is an InputError."""
    import trimesh

    file_obj = io.BytesIO(data.encode("utf-8") if isinstance(data, str) else data)
    try:
        with warnings.catch_warnings():
            # numpy's text parser stops quietly at the first bad number; make that an error
            warnings.filterwarnings("error", message=".*could not be read to its end.*")
            warnings.simplefilter("ignore", RuntimeWarning)
            loaded = trimesh.load(file_obj, file_type=fmt, process=False, **kwargs)
    except InputError:
        raise
    except Exception as exc:  # trimesh/numpy raise many types for broken files
        raise InputError(f"{path}: cannot read as {fmt.upper()} ({exc.__class__.__name__}: {exc})") from None
    if isinstance(loaded, trimesh.Scene):
        order = {name: i for i, name in enumerate(loaded.geometry)}  # the file's mesh order
        pairs = []
        for node in sorted(loaded.graph.nodes_geometry, key=lambda n: order[loaded.graph[n][1]]):
            transform, name = loaded.graph[node]
            pairs.append((loaded.geometry[name], np.asarray(transform, dtype=np.float64)))
    else:
        pairs = [(loaded, np.eye(4))]
    return [(g, t) for g, t in pairs if isinstance(g, trimesh.Trimesh) and len(g.faces)]


def _obj_diagnosis(text: str) -> str | None:
    """A face index of an OBJ that points at no v/vt/vn line (trimesh says IndexError, or
    silently reads index 0 as the first vertex), or None."""
    counts = {k: len(re.findall(rf"^[ \t]*{k}[ \t]", text, flags=re.M)) for k in ("v", "vt", "vn")}
    for corners in re.findall(r"^[ \t]*f[ \t]+(.*)$", text, flags=re.M):
        for corner in corners.split():
            for kind, idx in zip(("v", "vt", "vn"), corner.split("/")):
                if re.fullmatch(r"-?\d+", idx) and not (1 <= abs(int(idx)) <= counts[kind]):
                    return (
                        f"a face uses {kind} index {idx} but the file has {counts[kind]} {kind} lines "
                        f"(OBJ indices are 1..{counts[kind]}, or -1..-{counts[kind]} counted from the end)"
                    )
    return None


def _combine(path: Path, parts: list, *, srgb_colors: bool) -> dict:
    """Concatenate trimesh parts into plain arrays, checking faces index their own part."""
    if not parts:
        raise InputError(f"{path}: no faces (a point cloud or an empty scene); expected a triangle mesh")
    vs, fs, uvs, ns, cols, images = [], [], [], [], [], []
    offset = 0
    for g, transform in parts:
        v = np.array(g.vertices, dtype=np.float64).reshape(-1, 3)
        f = np.array(g.faces, dtype=np.int64).reshape(-1, 3)
        if f.min() < 0 or f.max() >= len(v):
            bad = f.max() if f.max() >= len(v) else f.min()
            raise InputError(f"{path}: a face uses vertex index {bad}, outside the {len(v)} vertices (0..{len(v) - 1})")
        n = g._cache.cache.get("vertex_normals")  # present only if the file had normals
        n = None if n is None else np.array(n, dtype=np.float64).reshape(-1, 3)
        if not np.allclose(transform, np.eye(4)):
            v = v @ transform[:3, :3].T + transform[:3, 3]
            if n is not None:
                n = n @ np.linalg.inv(transform[:3, :3])  # inverse transpose, applied to rows
        vs.append(v)
        fs.append(f + offset)
        offset += len(v)
        ns.append(n if n is not None and n.shape == v.shape else None)
        uv, image, color = _visuals(g, len(v), srgb_colors)
        uvs.append(uv)
        images.append(image)
        cols.append(color)
    mesh = {"vertices": np.concatenate(vs), "faces": np.concatenate(fs)}
    mesh["normals"] = np.concatenate(ns) if all(n is not None for n in ns) else None
    mesh["uv"] = np.concatenate(uvs) if all(u is not None for u in uvs) else None
    if any(c is not None for c in cols):
        mesh["vertex_colors"] = np.concatenate(
            [c if c is not None else np.ones((len(v), 3), np.float32) for c, v in zip(cols, vs)]
        )
    else:
        mesh["vertex_colors"] = None
    mesh["texture"] = _one_texture(path, images, mesh["uv"])
    return mesh


def _visuals(g, n_vertices: int, srgb_colors: bool):
    """(uv, (texture, factor) or None, linear vertex colours or None) of one trimesh part."""
    visual = g.visual
    uv = getattr(visual, "uv", None)
    uv = np.array(uv, dtype=np.float64)[:, :2] if uv is not None and len(uv) == n_vertices else None
    color = None
    if visual.kind == "vertex":
        color = np.asarray(visual.vertex_colors)[:, :3]
    elif visual.kind == "texture" and "color" in getattr(visual, "vertex_attributes", {}):
        color = np.asarray(visual.vertex_attributes["color"])
        color = color[:, :3] if color.ndim == 2 and len(color) == n_vertices else None
    if color is not None:
        color = color.astype(np.float32) / (255.0 if color.dtype.kind in "ui" else 1.0)
        color = srgb_to_linear(np.clip(color, 0, 1)) if srgb_colors else np.clip(color, 0, 1).astype(np.float32)
    image = None
    material = getattr(visual, "material", None)
    if material is not None and visual.kind == "texture":
        pil = getattr(material, "baseColorTexture", None)
        factor = getattr(material, "baseColorFactor", None)
        factor = np.ones(3, np.float32) if factor is None else np.asarray(factor, np.float32)[:3] / 255.0
        if pil is not None:
            image = (pil, factor)
        elif not np.allclose(factor, 1.0):  # an untextured glTF material's colour
            color = np.broadcast_to(factor, (n_vertices, 3)) * (1.0 if color is None else color)
    return uv, image, color


def _one_texture(path: Path, images: list, uv) -> np.ndarray | None:
    """The one texture (times its linear factor) shared by every part, or None."""
    found = [im for im in images if im is not None]
    if not found:
        return None
    decoded = {}
    for pil, factor in found:
        key = (id(pil), tuple(factor))
        if key not in decoded:
            decoded[key] = _pil_to_linear(path, pil) * factor
    first = next(iter(decoded.values()))
    n_distinct = 1 + sum(not (t.shape == first.shape and np.array_equal(t, first)) for t in decoded.values())
    if n_distinct > 1 or len(found) < len(images):
        raise InputError(
            f"{path}: its parts use {n_distinct} textures and {len(images) - len(found)} parts have none; "
            "supported is one texture shared by every part (bake them into one atlas)"
        )
    if uv is None:
        raise InputError(f"{path}: has a texture but no texture coordinates (TEXCOORD_0)")
    return first


def _pil_to_linear(path: Path, pil) -> np.ndarray:
    try:
        if pil.mode in ("I;16", "I;16B", "I;16L", "I"):
            arr = np.asarray(pil, dtype=np.float32) / 65535.0
        else:
            arr = np.asarray(pil.convert("RGB"), dtype=np.float32) / 255.0
    except Exception as exc:  # PIL decodes lazily: a broken image fails here
        raise InputError(f"{path}: its texture image is unreadable ({exc.__class__.__name__}: {exc})") from None
    return _rgb(srgb_to_linear(np.clip(arr, 0.0, 1.0)))


def _finish(path: Path, mesh: dict, *, checked: bool = False) -> MeshData:
    if not checked:
        _check_mesh(str(path), mesh["vertices"], mesh["faces"], mesh["uv"], mesh["normals"])
    normals = mesh["normals"]
    if normals is not None:
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(length > 0, normals / np.where(length > 0, length, 1.0), normals)
    return MeshData(
        mesh["vertices"], mesh["faces"], mesh["uv"], normals, mesh.get("texture"), mesh["vertex_colors"], path
    )


def _check_mesh(name: str, vertices, faces, uv=None, normals=None) -> None:
    """The content checks every mesh read or written passes; errors start with ``name``."""
    if len(faces) == 0:
        raise InputError(f"{name}: no faces; expected a triangle mesh")
    if faces.min() < 0 or faces.max() >= len(vertices):
        bad = faces.max() if faces.max() >= len(vertices) else faces.min()
        raise InputError(
            f"{name}: a face uses vertex index {bad}, outside the {len(vertices)} vertices (0..{len(vertices) - 1})"
        )
    for what, arr in (("vertices", vertices), ("uv", uv), ("normals", normals)):
        if arr is not None and not np.all(np.isfinite(arr)):
            rows = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
            raise InputError(
                f"{name}: {len(rows)} of {len(arr)} {what} are NaN or Inf (first: index {rows[0]}); expected finite"
            )
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    diag2 = float(np.sum(np.ptp(vertices[np.unique(faces)], axis=0) ** 2))
    if np.all(area <= _DEGENERATE_AREA * diag2):
        raise InputError(f"{name}: all {len(faces)} faces have zero area (degenerate); expected a surface")


# --- writing ---------------------------------------------------------------------------


def _as_meshdata(mesh) -> MeshData:
    """A MeshData, or any object with ``vertices`` and ``faces`` (and optionally ``uv``,
    ``normals``, ``texture``, ``vertex_colors``), e.g. an ``eri3d.geometry.TexturedMesh``."""
    if isinstance(mesh, MeshData):
        m = mesh
    elif hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        attrs = {k: getattr(mesh, k, None) for k in ("uv", "normals", "texture", "vertex_colors")}
        m = MeshData(mesh.vertices, mesh.faces, **attrs)
    else:
        raise InputError(f"mesh: {type(mesh).__name__}; expected a MeshData or an object with vertices and faces")
    _check_mesh("mesh", m.vertices, m.faces, m.uv, m.normals)
    if m.texture is not None and not np.all(np.isfinite(m.texture)):
        raise InputError("mesh: texture contains NaN or Inf")
    return m


def welded_normals(vertices, faces) -> np.ndarray:
    """Area-weighted unit vertex normals computed on the surface welded by position, so
    vertices duplicated along UV seams get identical normals. ``(V, 3)`` float64; a vertex
    no face uses (or only zero-area ones) gets ``(0, 0, 1)``."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    _, weld = np.unique(v, axis=0, return_inverse=True)
    weld = weld.reshape(-1)
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2 x area
    acc = np.zeros((weld.max() + 1, 3))
    for k in range(3):
        np.add.at(acc, weld[f[:, k]], face_n)
    n = acc[weld]
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.where(length > 0, length, 1.0), [0.0, 0.0, 1.0])


def _check_protect(paths, protect) -> None:
    protected = {Path(p).resolve() for p in protect}
    for p in paths:
        if Path(p).resolve() in protected:
            raise InputError(f"{p}: refusing to overwrite an input file; choose another output path")


def _plain_name(name: str) -> str:
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name):
        raise InputError(f"name: {name!r}; expected a plain file stem (letters, digits, _ . -), no folders or spaces")
    return name


def write_obj(dest, mesh, *, name: str | None = None, texture_bits: int = 8, protect=()) -> Path:
    """Write a mesh as OBJ, with an MTL and a PNG texture if it has UVs and a texture.

    Parameters
    ----------
    dest : path-like   the ``.obj`` path, or a folder (then the files are ``<name>.obj`` ...).
    mesh : MeshData or an object with ``vertices``, ``faces`` and optionally ``uv``,
        ``normals``, ``texture``, ``vertex_colors`` (e.g. ``eri3d.geometry.TexturedMesh``).
    name : str, optional   file stem when ``dest`` is a folder (default ``"mesh"``).
    texture_bits : 8 or 16   bit depth of the sRGB PNG texture.
    protect : iterable of path-like   paths that must not be overwritten.

    Positions, UVs and normals are written with 8 decimals; every vertex has its own
    ``vt`` and ``vn`` (same index), so :func:`read_mesh` gives the vertices back in
    order. Normals are the mesh's, or :func:`welded_normals`. The MTL has ``Kd 1 1 1``.
    Vertex colours are written (``v x y z r g b``, 8-bit sRGB) only when there are no UVs.
    The PNG, the MTL and then the OBJ are each written atomically.

    Returns
    -------
    Path of the ``.obj`` file.
    """
    import trimesh
    from trimesh.visual import ColorVisuals, TextureVisuals
    from trimesh.visual.material import SimpleMaterial

    m = _as_meshdata(mesh)
    dest = Path(dest)
    if texture_bits not in (8, 16):
        raise InputError(f"texture_bits: {texture_bits!r}; expected 8 or 16")
    if dest.suffix.lower() == ".obj":
        if name is not None:
            raise InputError(f"name: {name!r} given with an .obj path ({dest}); give a folder and a name, or a path")
        folder, stem = dest.parent, _plain_name(dest.stem)
    else:
        if dest.is_file():
            raise InputError(f"{dest}: is a file; expected a .obj path or a folder")
        folder, stem = dest, _plain_name("mesh" if name is None else name)
    obj_path, mtl_path, png_path = folder / f"{stem}.obj", folder / f"{stem}.mtl", folder / f"{stem}.png"
    written = [obj_path] + ([mtl_path] if m.uv is not None else []) + ([png_path] if m.texture is not None else [])
    _check_protect(written, protect)

    normals = m.normals if m.normals is not None else welded_normals(m.vertices, m.faces)
    if m.uv is not None:
        visual = TextureVisuals(uv=m.uv, material=SimpleMaterial(name=stem))
    elif m.vertex_colors is not None:
        visual = ColorVisuals(vertex_colors=_rgba8(m.vertex_colors, srgb=True))
    else:
        visual = None
    tm = trimesh.Trimesh(m.vertices, m.faces, vertex_normals=normals, visual=visual, process=False)
    text, _ = trimesh.exchange.obj.export_obj(
        tm, include_normals=True, include_texture=m.uv is not None, return_texture=True, mtl_name=mtl_path.name
    )
    if m.texture is not None:
        png = encode_png(m.texture, bits=texture_bits)
        _atomic_write(png_path, png, protect)
    if m.uv is not None:
        mtl = [f"# eri3d: Kd 1 (the texture is the albedo)\nnewmtl {stem}", "Ka 0 0 0", "Kd 1 1 1", "Ks 0 0 0"]
        mtl += ["illum 1"] + ([f"map_Kd {png_path.name}"] if m.texture is not None else [])
        _atomic_write(mtl_path, ("\n".join(mtl) + "\n").encode(), protect)
    return _atomic_write(obj_path, text.encode("utf-8"), protect)


def _rgba8(colors: np.ndarray, *, srgb: bool) -> np.ndarray:
    c = np.clip(colors, 0.0, 1.0)
    c = linear_to_srgb(c) if srgb else c
    rgb = np.round(c.astype(np.float64) * 255.0).astype(np.uint8)
    return np.column_stack([rgb, np.full(len(rgb), 255, np.uint8)])


def encode_glb(mesh) -> bytes:
    """A mesh as binary glTF (GLB) bytes, the texture embedded as an 8-bit sRGB PNG.

    The material is glTF's metallic-roughness with ``baseColorFactor`` 1, ``metallicFactor``
    0 and ``roughnessFactor`` 0.85 (trimesh's default material would export a 0.4 grey and
    glTF's default metallic 1, which render nearly black). Positions, UVs and normals are
    float32 (glTF's type); normals are the mesh's or :func:`welded_normals`. Vertex
    colours go to ``COLOR_0`` as 8-bit *linear* values (glTF's colour space for it).
    """
    import trimesh
    from PIL import Image
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    m = _as_meshdata(mesh)
    image = None if m.texture is None else Image.fromarray(to_uint8_srgb(m.texture))
    material = PBRMaterial(
        baseColorTexture=image, baseColorFactor=[255] * 4, metallicFactor=0.0, roughnessFactor=0.85, name="eri3d"
    )
    visual = TextureVisuals(uv=m.uv, material=material)
    if m.vertex_colors is not None:
        visual.vertex_attributes["color"] = _rgba8(m.vertex_colors, srgb=False)
    normals = m.normals if m.normals is not None else welded_normals(m.vertices, m.faces)
    tm = trimesh.Trimesh(m.vertices, m.faces, vertex_normals=normals, visual=visual, process=False)
    return tm.export(file_type="glb", include_normals=True)


def write_glb(path, mesh, *, protect=()) -> Path:
    """Write a mesh as binary glTF (GLB), atomically (:func:`encode_glb`); returns the path."""
    path = Path(path)
    if path.suffix.lower() != ".glb":
        raise InputError(f"{path}: expected a .glb path")
    _check_protect([path], protect)
    return _atomic_write(path, encode_glb(mesh), protect)


def write_ply(path, mesh, *, protect=()) -> Path:
    """Write a mesh as binary PLY: float32 positions and normals, 8-bit sRGB vertex colours.

    PLY has no standard texture reference, so a mesh with a texture is refused (use
    :func:`write_obj` or :func:`write_glb`); UVs without a texture are not written.

    Returns
    -------
    Path of the written file.
    """
    import trimesh

    m = _as_meshdata(mesh)
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise InputError(f"{path}: expected a .ply path")
    if m.texture is not None:
        raise InputError(f"{path}: PLY is written without textures; use write_obj or write_glb for a textured mesh")
    _check_protect([path], protect)
    normals = m.normals if m.normals is not None else welded_normals(m.vertices, m.faces)
    colors = None if m.vertex_colors is None else _rgba8(m.vertex_colors, srgb=True)
    tm = trimesh.Trimesh(m.vertices, m.faces, vertex_normals=normals, vertex_colors=colors, process=False)
    return _atomic_write(path, tm.export(file_type="ply", vertex_normal=True), protect)


def write_mesh(path, mesh, *, protect=(), **options) -> Path:
    """Write ``mesh`` in the format of ``path``'s suffix (``.obj``, ``.glb`` or ``.ply``);
    ``options`` go to :func:`write_obj` (``texture_bits``)."""
    writers = {".obj": write_obj, ".glb": write_glb, ".ply": write_ply}
    writer = writers.get(Path(path).suffix.lower())
    if writer is None:
        raise InputError(
            f"{path}: cannot write {Path(path).suffix or '(no suffix)'!r}; supported: {', '.join(writers)}"
        )
    return writer(path, mesh, protect=protect, **options)
