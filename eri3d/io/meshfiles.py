"""Mesh files at the package edge: OBJ (with MTL and textures), glTF/GLB and PLY.

:func:`read_mesh` returns a :class:`MeshData` of plain arrays (this layer does not know
:class:`eri3d.geometry.TexturedMesh`; converting is one call elsewhere). OBJ is read by
eri3d's own parser (:mod:`eri3d.io.obj`), glTF/GLB and PLY through trimesh's parsers.
:func:`write_obj`, :func:`write_glb` and :func:`write_ply` write a mesh afresh;
:func:`eri3d.io.meshwrite.write_like_source` writes a deformed one in its source file's own
layout. Every writer is atomic and never writes over a path in ``protect``.

The file's index space
----------------------
:attr:`MeshData.file_vertex` gives the file's own index of every loaded vertex and
:meth:`MeshData.file_positions` the positions in that index space, so a user's vertex
index (landmarks, vertex groups) means the file's vertex wherever it is used:

* OBJ: one loaded vertex per distinct ``v/vt/vn`` corner combination (a position with two
  UVs, a seam, becomes two vertices; with ``vn`` on only some corners the normals are not
  used), in the order of their ``v`` index (copies of one ``v`` by ``vt``, then ``vn``);
  ``v`` lines no face uses are not loaded but counted (:attr:`MeshData.n_file_vertices`).
  Polygons are fan-triangulated in file order (:attr:`MeshData.face_polygon`), ``usemtl``
  gives :attr:`MeshData.face_material`, ``g``/``o`` :attr:`MeshData.face_group`. An OBJ in
  which every ``v`` has one ``vt`` and one ``vn`` (what :func:`write_obj` writes) loads in
  file order. Faces without ``vt`` among faces with them get UV (0, 0).
* glTF/GLB: the file's vertex order; several primitives concatenated in the file's mesh
  and primitive order, each moved by its node's transform (normals by its inverse
  transpose; a mesh instanced by several nodes appears once per node); one material per
  glTF material, one group per primitive; a primitive without TEXCOORD_0 among ones with
  it gets UV (0, 0).
* PLY: the file's vertex order and faces (polygons fan-triangulated in file order), split
  per (vertex, UV) pair only where the file gives UVs per face corner.

Materials and textures
----------------------
Each material's colour texture is a :class:`TextureSet` in :attr:`MeshData.textures`: one
image (a plain ``map_Kd`` file, a glTF texture: it repeats over any tile) or one image per
UDIM tile (``map_Kd skin.<UDIM>.png``, or ``skin.1001.png`` for a material over several
tiles whose sibling files exist). Materials sharing one file share one set. A missing
material library or texture file is an :class:`~eri3d.errors.InputWarning` (the mesh is
read without it); an unreadable one, or one outside the mesh's folder, is an error.
:attr:`MeshData.texture` is the mesh's texture when it has exactly one image.

Colour spaces
-------------
In memory, textures and vertex colours are linear float32 in [0, 1]. Texture images (OBJ
``map_Kd``, PLY ``TextureFile``, glTF ``baseColorTexture``) and PLY/OBJ vertex colours are
sRGB in the file and decoded with the exact curve; glTF ``COLOR_0`` and ``baseColorFactor``
are linear by the glTF 2.0 specification and kept as they are (the factor multiplies the
texture or, on an untextured glTF mesh, becomes its vertex colour). OBJ ``Kd`` colours are
kept per material (:attr:`MeshData.material_colors`) and colour only the triangles that
no texture or vertex colour covers: exporters write arbitrary ones (trimesh writes 0.4)
next to a texture.

Texture row 0 is the top of the image (``v = 1``, or ``v = m + 1`` in tile row ``m``), as
in the whole package.

Texture paths
-------------
Files a mesh refers to (MTL libraries, textures, glTF buffers and images) are looked up
inside the mesh's folder only: a reference that resolves outside it (``../x.png``, an
absolute path elsewhere, a symlink that points out) is refused with an
:class:`~eri3d.errors.InputError`. trimesh's own resolver would instead fall back to a file
with the same base name in the folder.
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

from ..core.checks import available_memory, check_triangles
from ..core.color import linear_to_srgb, srgb_to_linear
from ..errors import InputError, InputWarning
from .images import _atomic_write, encode_png, read_image, to_uint8_srgb
from .obj import parse_obj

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

ANY_TILE = 0
"""The key of :attr:`TextureSet.images` for one image that serves every UV tile (a plain
``map_Kd`` file or glTF texture, which repeats outside [0, 1])."""

UDIM_TOKEN = "<UDIM>"
"""The tile placeholder in a texture file name (``skin.<UDIM>.png``: ``skin.1001.png``, ...)."""

TILE_SLACK = 1e-6
"""How far (in UV units) a corner may lie outside its face's unit tile (rounding in files)."""


def udim_number(k, m):
    """The UDIM number ``1001 + k + 10 m`` of the unit tile ``[k, k+1) x [m, m+1)`` (arrays
    or ints); -1 where the tile has none (``k`` outside 0..9 or ``m`` outside 0..899)."""
    k, m = np.asarray(k), np.asarray(m)
    ok = (k >= 0) & (k <= 9) & (m >= 0) & (m < 900)
    return np.where(ok, 1001 + k + 10 * m, -1)


def face_tiles(uv, faces) -> tuple[np.ndarray, np.ndarray]:
    """The unit UV tile of every triangle: ``(tile (F, 2) int64 (k, m), straddles (F,) bool)``.

    A triangle's tile is the one holding the centroid of its UVs; it *straddles* when a
    corner lies more than :data:`TILE_SLACK` outside that tile.
    """
    t = np.asarray(uv, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]  # (F, 3, 2)
    tile = np.floor(t.mean(axis=1)).astype(np.int64)
    local = t - tile[:, None, :]
    straddles = ((local < -TILE_SLACK) | (local > 1 + TILE_SLACK)).any(axis=(1, 2))
    return tile, straddles


@dataclass(frozen=True, eq=False)
class TextureSet:
    """The colour texture some materials of a mesh share: one image, or one per UV tile.

    Attributes
    ----------
    materials : tuple of str
        Names (in :attr:`MeshData.materials`) of the materials that use it.
    images : dict int -> (H, W, 3) float32
        Linear RGB in [0, 1], row 0 at the top of the tile (``v = m + 1``): per UDIM tile
        number (1001, 1002, ...), or one image under :data:`ANY_TILE` that serves every tile.
    name : str
        The file reference as the mesh's file wrote it (e.g. ``skin.<UDIM>.png``), or "".
    """

    materials: tuple
    images: dict
    name: str = ""

    def __post_init__(self):
        object.__setattr__(self, "materials", tuple(str(m) for m in self.materials))
        images = {}
        for tile, img in dict(self.images).items():
            arr = np.ascontiguousarray(img, dtype=np.float32)
            if arr.ndim != 3 or arr.shape[2] != 3 or min(arr.shape[:2]) < 1:
                raise InputError(f"TextureSet.images[{tile}] must be (H, W, 3), got {arr.shape}")
            if not isinstance(tile, (int, np.integer)) or not (tile == ANY_TILE or 1001 <= tile <= 9999):
                raise InputError(f"TextureSet.images: tile {tile!r}; expected a UDIM number (1001..) or ANY_TILE (0)")
            images[int(tile)] = arr
        object.__setattr__(self, "images", images)


@dataclass(frozen=True, eq=False)
class MeshData:
    """A triangle mesh as read from or written to a file: plain arrays.

    Attributes
    ----------
    vertices : (V, 3) float64       positions, in the file's units (metres for eri3d meshes).
    faces : (F, 3) int64            vertex indices, counter-clockwise seen from outside.
    uv : (V, 2) float64 or None     texture coordinates, u right, v up (any unit tile).
    normals : (V, 3) float64 or None  unit vertex normals from the file (None: the file had none).
    texture : (H, W, 3) float32 or None  linear albedo in [0, 1], row 0 at v = 1; needs ``uv``.
        The mesh's one texture image when it has exactly one (else None: see ``textures``).
    vertex_colors : (V, 3) float32 or None  linear RGB in [0, 1].
    source : Path or None           the file read, if any.
    file_vertex : (V,) int64        the file's own index of each vertex (OBJ: its ``v`` line,
        0-based; glTF/GLB, PLY: the file's vertex order). Default ``arange(V)``.
    n_file_vertices : int           how many vertices the file has (OBJ: ``v`` lines, also
        those no face uses). Default ``max(file_vertex) + 1``.
    face_polygon : (F,) int64       the file's polygon each triangle was cut from (OBJ: the
        ``f`` lines in order, 0-based; PLY: its faces; glTF: the triangle itself), non-decreasing.
    face_material : (F,) int64      index into ``materials``; -1 for none.
    materials : tuple of str        material names (OBJ ``usemtl``, glTF materials).
    face_group : (F,) int64         index into ``groups``; -1 for none.
    groups : tuple of str           OBJ ``g``/``o`` names, glTF mesh names.
    textures : tuple of TextureSet  the materials' colour textures (empty: ``texture``, if
        any, serves every face).
    material_colors : (M, 3) float32 or None  each material's own colour, linear RGB (OBJ
        ``Kd`` as the MTL gives it, 1 where it gives none): the albedo of its triangles that
        no texture or vertex colour covers.
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None
    normals: np.ndarray | None = None
    texture: np.ndarray | None = None
    vertex_colors: np.ndarray | None = None
    source: Path | None = None
    file_vertex: np.ndarray | None = None
    n_file_vertices: int | None = None
    face_polygon: np.ndarray | None = None
    face_material: np.ndarray | None = None
    materials: tuple = ()
    face_group: np.ndarray | None = None
    groups: tuple = ()
    textures: tuple = ()
    material_colors: np.ndarray | None = None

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
        fv = np.arange(len(v), dtype=np.int64) if self.file_vertex is None else self._ints("file_vertex", len(v))
        n_file = int(fv.max()) + 1 if len(fv) else 0
        if self.n_file_vertices is not None:
            if int(self.n_file_vertices) < n_file:
                raise InputError(
                    f"MeshData.n_file_vertices: {self.n_file_vertices}; file_vertex goes up to {n_file - 1}"
                )
            n_file = int(self.n_file_vertices)
        if len(fv) and fv.min() < 0:
            raise InputError("MeshData.file_vertex must be >= 0")
        fields["file_vertex"], fields["n_file_vertices"] = fv, n_file
        poly = np.arange(len(f), dtype=np.int64) if self.face_polygon is None else self._ints("face_polygon", len(f))
        if len(poly) > 1 and np.any(np.diff(poly) < 0):
            raise InputError("MeshData.face_polygon must be non-decreasing (triangles of one polygon together)")
        fields["face_polygon"] = poly
        for what, names in (("material", self.materials), ("group", self.groups)):
            names = tuple(str(n) for n in names)
            idx = getattr(self, f"face_{what}")
            idx = np.full(len(f), -1, np.int64) if idx is None else self._ints(f"face_{what}", len(f))
            if len(idx) and (idx.min() < -1 or idx.max() >= len(names)):
                raise InputError(f"MeshData.face_{what} must index {what}s (0..{len(names) - 1}) or be -1")
            fields[f"face_{what}"], fields[f"{what}s"] = idx, names
        sets = tuple(self.textures)
        for s in sets:
            if not isinstance(s, TextureSet):
                raise InputError(f"MeshData.textures: expected TextureSet items, got {type(s).__name__}")
            if fields["uv"] is None:
                raise InputError("MeshData.textures need uv: a texture without texture coordinates cannot be mapped")
            unknown = [m for m in s.materials if m not in fields["materials"]]
            if unknown:
                raise InputError(f"MeshData.textures: material {unknown[0]!r} is not in MeshData.materials")
        fields["textures"] = sets
        mc = self.material_colors
        if mc is not None:
            mc = np.ascontiguousarray(mc, dtype=np.float32)
            if mc.shape != (len(fields["materials"]), 3) or not np.all(np.isfinite(mc)):
                raise InputError(
                    f"MeshData.material_colors must be finite ({len(fields['materials'])}, 3), got {mc.shape}"
                )
        fields["material_colors"] = mc
        for name, arr in fields.items():
            object.__setattr__(self, name, arr)

    def _ints(self, name: str, n: int) -> np.ndarray:
        arr = np.asarray(getattr(self, name))
        if arr.shape != (n,) or (arr.size and arr.dtype.kind not in "iu"):
            raise InputError(f"MeshData.{name} must be ({n},) integers, got {arr.shape} {arr.dtype}")
        return np.ascontiguousarray(arr, dtype=np.int64)

    def file_positions(self) -> np.ndarray:
        """(n_file_vertices, 3) float64 positions in the file's index space: row ``i`` is the
        file's vertex ``i`` (a user index ``i`` means this point everywhere); NaN for a file
        vertex no loaded vertex has (an OBJ ``v`` line no face uses)."""
        out = np.full((self.n_file_vertices, 3), np.nan)
        out[self.file_vertex[::-1]] = self.vertices[::-1]  # the first loaded copy wins
        return out

    def first_copy(self) -> np.ndarray:
        """(n_file_vertices,) int64: the first loaded vertex of each file vertex, -1 for none."""
        out = np.full(self.n_file_vertices, -1, np.int64)
        out[self.file_vertex[::-1]] = np.arange(len(self.vertices))[::-1]
        return out

    def face_images(self) -> tuple[list, np.ndarray, np.ndarray]:
        """Which image colours each triangle: ``(images, image (F,) int64 index into images or
        -1, tile (F, 2) int64 (k, m) of the UV tile the image is laid in)``: look an image up
        at ``uv - tile`` (with wrap). From ``textures``, or ``texture`` for every triangle."""
        n = len(self.faces)
        image = np.full(n, -1, np.int64)
        if self.uv is None:
            return [], image, np.zeros((n, 2), np.int64)
        tile, _ = face_tiles(self.uv, self.faces)
        if not self.textures:
            if self.texture is None:
                return [], image, tile
            return [self.texture], np.zeros(n, np.int64), np.zeros((n, 2), np.int64)
        images: list = []
        number = udim_number(tile[:, 0], tile[:, 1])
        where = np.zeros((n, 2), np.int64)
        for s in self.textures:
            mats = [self.materials.index(m) for m in s.materials]
            mine = np.isin(self.face_material, mats)
            for key, img in s.images.items():
                sel = mine if key == ANY_TILE else mine & (number == key)
                if sel.any():
                    image[sel] = len(images)
                    where[sel] = 0 if key == ANY_TILE else tile[sel]
                    images.append(img)
        return images, image, where


# --- reading ---------------------------------------------------------------------------


def read_mesh(path) -> MeshData:
    """Read a mesh: OBJ (+ MTL + textures, UDIM tiles), glTF/GLB (embedded or in-folder
    textures) or PLY (vertex colours, a texture).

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
        file (with the line, for OBJ), no faces, non-finite vertices, UVs or normals,
        faces indexing outside the vertices, only zero-area faces, a texture without UVs,
        a referenced file (texture, buffer) that is unreadable or outside the mesh's
        folder, or a glTF buffer that is missing.

    Warns
    -----
    InputWarning
        A material library or texture file the mesh names is missing (read without it).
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


def _mtl_materials(obj_path: Path, mtllibs) -> tuple[dict, dict]:
    """(material name -> (texture reference as written, what) or None (untextured); material
    name -> Kd (3,) float) for every material of every MTL library the OBJ names
    (``mtllibs``: the text after each ``mtllib``). A library that is missing or unreadable
    is a warning (the mesh loads without its textures); one outside the mesh's folder is
    refused."""
    materials: dict = {}
    colors: dict = {}
    for line in mtllibs:
        whole = " " in line and _inside(obj_path, line, "material library (mtllib)", must_exist=False).is_file()
        for ref in [line] if whole else line.split():
            mtl = _inside(obj_path, ref, "material library (mtllib)", must_exist=False)
            try:
                mtl_text = mtl.read_bytes().decode("utf-8", errors="replace")
            except OSError as exc:
                why = "not found" if isinstance(exc, FileNotFoundError) else f"unreadable ({exc.strerror or exc})"
                warnings.warn(
                    f"{obj_path}: material library (mtllib) {ref!r} {why} in {obj_path.parent.resolve()}; "
                    "the mesh is read without its textures",
                    InputWarning,
                    stacklevel=4,
                )
                continue
            current = None
            for raw in mtl_text.splitlines():
                key, _, rest = raw.strip().partition(" ")
                if key.lower() == "newmtl":
                    current = rest.strip()
                    materials[current] = None
                elif key.lower() == "kd" and current is not None:
                    kd = _floats(rest, 3)
                    if kd is not None:
                        colors[current] = kd
                elif key.lower() == "map_kd" and current is not None:
                    ref_tex = _map_file_name(rest)
                    what = f"texture (map_Kd in {mtl.name})"
                    _inside(obj_path, ref_tex.replace(UDIM_TOKEN, "1001"), what, must_exist=False)  # leaves the folder?
                    materials[current] = (ref_tex, what)
    return materials, colors


def _floats(text: str, n: int):
    """The first ``n`` numbers of ``text`` as a float64 array (finite), or None."""
    try:
        values = np.array([float(t) for t in text.split()[:n]], dtype=np.float64)
    except ValueError:
        return None
    return values if len(values) == n and np.all(np.isfinite(values)) else None


_TILE_IN_NAME = re.compile(r"(?<![0-9])(1[0-9]{3})(?=\.[^.]+$)")
"""A UDIM number just before a texture file's suffix (``skin.1001.png``, ``skin_1001.png``)."""


def _material_images(path: Path, ref: str, what: str, tiles) -> tuple[dict, str]:
    """The images of one ``map_Kd``: ``({tile: image}, name)``. ``<UDIM>`` in the name, or a
    file named for one tile of a material that spans several tiles whose sibling files exist,
    is a UDIM set (one image per tile in ``tiles``, the UDIM numbers the material's
    triangles use); a plain file serves every tile. Missing files are warnings."""
    udim = UDIM_TOKEN in ref.upper()
    if not udim:
        match = _TILE_IN_NAME.search(ref)
        if match and len(tiles) > 1:
            siblings = [ref[: match.start()] + str(t) + ref[match.end() :] for t in tiles]
            if all(_inside(path, s, what, must_exist=False).is_file() for s in siblings):
                ref, udim = ref[: match.start()] + UDIM_TOKEN + ref[match.end() :], True
    if not udim:
        file = _inside(path, ref, what, must_exist=False)
        if not file.is_file():
            warnings.warn(
                f"{path}: {what} {ref!r} not found in {path.parent.resolve()}; its material is read untextured",
                InputWarning,
                stacklevel=5,
            )
            return {}, ref
        return {ANY_TILE: _read_texture(path, file, what)}, ref
    token = re.compile(re.escape(UDIM_TOKEN), re.I)
    images, missing = {}, []
    for t in tiles:
        name = token.sub(str(t), ref)
        file = _inside(path, name, what, must_exist=False)
        if file.is_file():
            images[int(t)] = _read_texture(path, file, what)
        else:
            missing.append(name)
    if missing:
        warnings.warn(
            f"{path}: {what} {ref!r}: no file for tile(s) {', '.join(missing[:6])}"
            f"{' ...' if len(missing) > 6 else ''} in {path.parent.resolve()}; those tiles are read untextured",
            InputWarning,
            stacklevel=5,
        )
    return images, ref


OBJ_BYTES_PER_BYTE = 8
"""Peak memory of reading an OBJ per byte of its text, with a margin (scripts/bench/bench_meshio.py
measured a 2.2 GB peak for 394 MB of v/vt/vn text and 5M triangles: 5.2 bytes per byte
above the imports)."""


def _read_obj(path: Path, data: bytes, fmt: str) -> MeshData:
    available = available_memory()
    need = OBJ_BYTES_PER_BYTE * len(data)
    if available is not None and need > available:
        raise InputError(
            f"{path}: {len(data) / 1e6:.0f} MB of OBJ text; reading it needs about {need / 1e9:.1f} GB but "
            f"{available / 1e9:.1f} GB of memory is available"
        )
    obj = parse_obj(data, str(path))
    if obj.n_polygons == 0:
        raise InputError(f"{path}: no faces; expected a triangle mesh")
    corners, polygon = obj.fan()
    cv, cvt, cvn = obj.corner_v, obj.corner_vt, obj.corner_vn
    if cvn is not None and (cvn < 0).any():
        cvn = None  # some corners have no normal: the file's normals are not used
    file_vertex, vt_of, vn_of, inverse = _corner_vertices(cv, cvt, cvn, len(obj.v), len(obj.vt), len(obj.vn))
    faces = inverse[corners]
    vertices = obj.v[file_vertex]
    uv = None
    if cvt is not None:  # a corner without a vt (another face has them): UV (0, 0), "no UVs" for unwrapping
        uv = np.where((vt_of >= 0)[:, None], obj.vt[np.maximum(vt_of, 0)], 0.0)
    normals = None if cvn is None else obj.vn[vn_of]
    colors = None
    if obj.v_color is not None:
        c = obj.v_color[file_vertex]
        c = c / 255.0 if np.nanmax(c) > 1.0 else c  # 0-255 colours
        colors = srgb_to_linear(np.clip(np.nan_to_num(c), 0.0, 1.0).astype(np.float32))
    _check_mesh(str(path), vertices, faces, uv, normals)
    materials = obj.materials
    face_material = obj.poly_material[polygon]
    library, kd = _mtl_materials(path, obj.mtllibs)
    if not materials and library:
        # no usemtl: every face takes the library's one textured material, if there is one
        textured = [m for m, t in library.items() if t is not None]
        if len(textured) == 1 or len(library) == 1:
            materials, face_material = (textured or list(library))[:1], np.zeros(len(faces), np.int64)
            materials = tuple(materials)
    sets, texture = _obj_texture_sets(path, library, materials, face_material, uv, faces)
    length = np.linalg.norm(normals, axis=1, keepdims=True) if normals is not None else None
    if normals is not None:
        normals = np.where(length > 0, normals / np.where(length > 0, length, 1.0), normals)
    return MeshData(
        vertices,
        faces,
        uv,
        normals,
        texture,
        colors,
        path,
        file_vertex=file_vertex,
        n_file_vertices=len(obj.v),
        face_polygon=polygon,
        face_material=face_material,
        materials=materials,
        face_group=obj.poly_group[polygon],
        groups=obj.groups,
        textures=sets,
        material_colors=np.array([kd.get(m, (1.0, 1.0, 1.0)) for m in materials], np.float32).reshape(-1, 3),
    )


def _corner_vertices(cv, cvt, cvn, nv: int, nvt: int, nvn: int):
    """One vertex per distinct (v, vt, vn) corner combination, sorted by (v, vt, vn):
    ``(file v (V,), vt (V,) or None, vn (V,) or None, vertex of each corner (C,))``; -1
    for a missing vt. Most corners repeat their v's first combination, so only the
    others (seams) are sorted: O(C) plus a sort of the seam corners."""
    if cvt is None and cvn is None:
        used = np.zeros(nv, bool)
        used[cv] = True
        index = np.cumsum(used) - 1
        return np.flatnonzero(used), None, None, index[cv]
    a, b = nvt + 2, nvn + 1  # vt + 1 in 0..nvt (0: none), vn + 1 in 0..nvn
    if nv * a * b >= 2**62:  # keys would overflow: sort the rows
        rows = np.stack([cv, -1 if cvt is None else cvt, -1 if cvn is None else cvn], axis=1)
        uniq, inverse = np.unique(rows, axis=0, return_inverse=True)
        return uniq[:, 0], (None if cvt is None else uniq[:, 1]), (None if cvn is None else uniq[:, 2]), inverse
    key = (cv * a + (0 if cvt is None else cvt + 1)) * b + (0 if cvn is None else cvn + 1)
    first = np.full(nv, -1, np.int64)
    first[cv[::-1]] = key[::-1]
    other = key != first[cv]
    keys = np.sort(np.concatenate([first[first >= 0], key[other]]), kind="stable")  # nearly sorted: timsort
    keys = keys[np.r_[True, keys[1:] != keys[:-1]]]
    at_first = np.searchsorted(keys, first)
    inverse = at_first[cv]
    inverse[other] = np.searchsorted(keys, key[other])
    v, rest = np.divmod(keys, a * b)
    t, n = np.divmod(rest, b)
    return v, (None if cvt is None else t - 1), (None if cvn is None else n - 1), inverse


def _obj_texture_sets(path, library, materials, face_material, uv, faces):
    """(texture sets, the one texture image or None) of the used materials' ``map_Kd``."""
    refs: dict = {}  # texture reference -> materials using it
    for i, m in enumerate(materials):
        entry = library.get(m)
        if entry is not None and np.any(face_material == i):
            refs.setdefault(entry, []).append(m)
    if not refs:
        return (), None
    if uv is None:
        ref = next(iter(refs))[0]
        raise InputError(
            f"{path}: has a texture ({ref}) but no usable UVs; every face corner needs a vt index (f v/vt or f v/vt/vn)"
        )
    tile, _ = face_tiles(uv, faces)
    number = udim_number(tile[:, 0], tile[:, 1])
    sets = []
    for (ref, what), mats in refs.items():
        mine = np.isin(face_material, [materials.index(m) for m in mats])
        tiles = sorted(int(t) for t in np.unique(number[mine]) if t > 0)
        images, name = _material_images(path, ref, what, tiles)
        if images:
            sets.append(TextureSet(tuple(mats), images, name))
    distinct = {id(img) for s in sets for img in s.images.values()}
    texture = None
    if len(distinct) == 1 and len(sets) == 1:
        texture = next(iter(sets[0].images.values()))
    return tuple(sets), texture


# PLY ---------------------------------------------------------------------------------------


def _read_ply(path: Path, data: bytes, fmt: str) -> MeshData:
    end = data.find(b"end_header")
    header = data[: end if end >= 0 else 4096].decode("latin-1")
    if not header.startswith("ply"):
        raise InputError(f"{path}: not a PLY file (it must start with 'ply'); expected a PLY mesh")
    refs = [m.strip() for m in re.findall(r"^comment\s+TextureFile\s+(.*)$", header, flags=re.M)]
    texture_files = [_inside(path, ref, "texture (comment TextureFile)") for ref in refs]
    raw = _ply_elements(path, data)
    mesh = _ply_polygons(path, raw) if raw is not None else None
    if mesh is None:  # trimesh's own view (it triangulates, and may reorder, polygons)
        mesh = _combine(path, _load_parts(path, data, fmt, skip_materials=True), srgb_colors=True)
        mesh["materials"], mesh["face_material"], mesh["groups"], mesh["face_group"] = (), None, (), None
    mesh["textures"] = ()
    if texture_files:
        if mesh["uv"] is None:
            raise InputError(f"{path}: names a texture ({texture_files[0].name}) but has no texture coordinates")
        mesh["texture"] = _read_texture(path, texture_files[0], "texture")
    return _finish(path, mesh)


def _ply_elements(path: Path, data: bytes) -> dict | None:
    """The raw elements of a PLY file as trimesh's PLY parser reads them (before it
    triangulates and reorders polygons), or None if that parser is not available."""
    try:
        from trimesh.exchange.ply import _parse_header, _ply_ascii, _ply_binary
    except ImportError:
        return None
    stream = io.BytesIO(data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            elements, is_ascii, _ = _parse_header(stream)
            body = stream.tell()
            lists = any("$LIST" in t for el in elements.values() for t in el["properties"].values())
            if is_ascii:
                _ply_ascii(elements, stream)
            elif lists:  # lists of any length (trimesh's binary reader wants them all alike)
                _ply_binary_lists(path, elements, data, body)
            else:
                _ply_binary(elements, stream)
    except InputError:
        raise
    except Exception as exc:  # trimesh/numpy raise many types for broken files
        raise InputError(f"{path}: cannot read as PLY ({exc.__class__.__name__}: {exc})") from None
    return elements


def _ply_binary_lists(path: Path, elements: dict, data: bytes, start: int) -> None:
    """Fill ``elements`` (trimesh's header parse) from binary PLY ``data`` after offset
    ``start``: scalars as arrays, list properties as ``(sizes, flat items)``."""
    from ._ply_kernels import scan_records

    buf = np.frombuffer(data, dtype=np.uint8)
    pos = start
    for name, el in elements.items():
        props = list(el["properties"].items())
        n = int(el["length"])
        if n < 0 or n > len(data):
            raise InputError(f"{path}: element {name!r} claims {n} records; the file has {len(data)} bytes")
        if not any("$LIST" in t for _, t in props):  # fixed-size records: one structured read
            dtype = np.dtype(props)
            if pos + n * dtype.itemsize > len(data):
                raise InputError(f"{path}: the data of element {name!r} ends early (truncated binary PLY)")
            el["data"] = np.frombuffer(data, dtype=dtype, count=n, offset=pos)
            pos += n * dtype.itemsize
            continue
        is_list = np.array(["$LIST" in t for _, t in props], np.int8)
        count_t = [np.dtype(t.split(",")[0]) if "$LIST" in t else np.dtype("u1") for _, t in props]
        item_t = [np.dtype(t.split(")")[-1]) if "$LIST" in t else np.dtype(t) for _, t in props]
        big = any(t.byteorder == ">" for t in item_t)
        offset, count, pos, ok = scan_records(
            buf,
            pos,
            n,
            is_list,
            np.array([t.itemsize for t in count_t], np.int64),
            np.array([t.itemsize for t in item_t], np.int64),
            big,
        )
        if not ok:
            raise InputError(f"{path}: the data of element {name!r} ends early (truncated binary PLY)")
        out = {}
        for p, (prop, _) in enumerate(props):
            t = item_t[p]
            if is_list[p]:
                sizes = count[:, p]
                first = np.repeat(offset[:, p], sizes) + t.itemsize * (
                    np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
                )
            else:
                sizes, first = None, offset[:, p]
            raw = buf[first[:, None] + np.arange(t.itemsize)]
            values = raw.reshape(-1).view(t)
            out[prop] = (sizes, values) if sizes is not None else values
        el["data"] = out


_PLY_UV = (("texture_u", "texture_v"), ("u", "v"), ("s", "t"), ("texture_s", "texture_t"))
_PLY_RGB = (("red", "green", "blue"), ("r", "g", "b"), ("diffuse_red", "diffuse_green", "diffuse_blue"))


def _ply_field(element: dict, name: str):
    data = element.get("data")
    try:
        arr = np.asarray(data[name])
    except (KeyError, ValueError, IndexError, TypeError):
        return None
    return arr.reshape(-1) if arr.ndim == 2 and arr.shape[1] == 1 else arr  # ASCII columns are (N, 1)


def _ply_lists(face: dict, names) -> tuple[np.ndarray, np.ndarray] | None:
    """(sizes (P,), flat values) of a PLY face list property, whichever way trimesh stored it."""
    data = face.get("data")
    for name in names:
        try:
            col = data[name]
        except (KeyError, ValueError, IndexError, TypeError):
            continue
        if isinstance(col, tuple):  # (sizes, flat) from _ply_binary_lists
            return col
        col = np.asarray(col)
        if col.dtype.names and "f1" in col.dtype.names:
            col = col["f1"]
        if col.dtype == object:
            items = [np.asarray(c).reshape(-1) for c in col]
            sizes = np.array([len(c) for c in items], np.int64)
            flat = np.concatenate(items) if items else np.zeros(0)
            return sizes, flat
        if col.ndim == 2:
            return np.full(len(col), col.shape[1], np.int64), col.reshape(-1)
    return None


def _ply_polygons(path: Path, raw: dict) -> dict | None:
    """The mesh of a PLY file's raw elements with its polygons fan-triangulated in file
    order and its vertices in file order (split per (vertex, texcoord) pair when the file
    gives texture coordinates per face corner); None when the elements are not understood."""
    vertex, face = raw.get("vertex"), raw.get("face")
    if not isinstance(vertex, dict) or not isinstance(face, dict) or not face.get("length"):
        return None
    xyz = [_ply_field(vertex, c) for c in "xyz"]
    polys = _ply_lists(face, ("vertex_indices", "vertex_index"))
    if any(c is None for c in xyz) or polys is None:
        return None
    positions = np.stack(xyz, axis=1).astype(np.float64)
    sizes, corner_v = polys
    corner_v = corner_v.astype(np.int64)
    n_file = len(positions)
    if len(corner_v) and (corner_v.min() < 0 or corner_v.max() >= n_file):
        bad = corner_v.max() if corner_v.max() >= n_file else corner_v.min()
        raise InputError(f"{path}: a face uses vertex index {bad}, outside the {n_file} vertices (0..{n_file - 1})")
    if (sizes < 3).any():
        raise InputError(f"{path}: face {int(np.flatnonzero(sizes < 3)[0])} has fewer than 3 corners")
    start = np.r_[0, np.cumsum(sizes)]
    n_tri = sizes - 2
    polygon = np.repeat(np.arange(len(sizes)), n_tri)
    first = np.repeat(start[:-1], n_tri)
    i = np.arange(len(polygon)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    tri_corners = np.stack([first, first + i, first + i + 1], axis=1)
    per_face = _ply_lists(face, ("texcoord", "texture_coordinates"))
    uv_file = None
    for u, v in _PLY_UV:
        cu, cv = _ply_field(vertex, u), _ply_field(vertex, v)
        if cu is not None and cv is not None:
            uv_file = np.stack([cu, cv], axis=1).astype(np.float64)
            break
    if per_face is not None and np.array_equal(per_face[0], 2 * sizes):
        corner_uv = per_face[1].astype(np.float64).reshape(-1, 2)
        _, uv_id = np.unique(corner_uv, axis=0, return_inverse=True)
        _, first_c, inverse = np.unique(
            corner_v * (int(uv_id.max()) + 1) + uv_id.reshape(-1), return_index=True, return_inverse=True
        )
        file_vertex, uv = corner_v[first_c], corner_uv[first_c]
        faces = inverse.reshape(-1)[tri_corners]
    else:
        file_vertex, uv = np.arange(n_file, dtype=np.int64), uv_file
        faces = corner_v[tri_corners]
    normals = None
    nxyz = [_ply_field(vertex, c) for c in ("nx", "ny", "nz")]
    if all(c is not None for c in nxyz):
        normals = np.stack(nxyz, axis=1).astype(np.float64)[file_vertex]
    colors = None
    for names in _PLY_RGB:
        rgb = [_ply_field(vertex, c) for c in names]
        if all(c is not None for c in rgb):
            c = np.stack(rgb, axis=1)
            scale = float(np.iinfo(c.dtype).max) if c.dtype.kind in "ui" else 1.0
            colors = srgb_to_linear(np.clip(c.astype(np.float32) / scale, 0, 1))[file_vertex]
            break
    return {
        "vertices": positions[file_vertex],
        "faces": faces,
        "uv": uv,
        "normals": normals,
        "vertex_colors": colors,
        "file_vertex": file_vertex,
        "n_file_vertices": n_file,
        "face_polygon": polygon,
        "materials": (),
        "face_material": None,
        "groups": (),
        "face_group": None,
    }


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
    if not mesh["textures"] and _gltf_has_texture(tree):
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
            pairs.append((loaded.geometry[name], np.asarray(transform, dtype=np.float64), str(name)))
    else:
        pairs = [(loaded, np.eye(4), path.stem)]
    return [(g, t, n) for g, t, n in pairs if isinstance(g, trimesh.Trimesh) and len(g.faces)]


def _combine(path: Path, parts: list, *, srgb_colors: bool) -> dict:
    """Concatenate trimesh parts into plain arrays, checking faces index their own part;
    one material per distinct trimesh material, one group per part."""
    if not parts:
        raise InputError(f"{path}: no faces (a point cloud or an empty scene); expected a triangle mesh")
    vs, fs, uvs, ns, cols, images, mats, part_names = [], [], [], [], [], [], [], []
    offset = 0
    for g, transform, part in parts:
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
        mats.append(getattr(g.visual, "material", None))
        part_names.append(part)
    mesh = {"vertices": np.concatenate(vs), "faces": np.concatenate(fs)}
    mesh["normals"] = np.concatenate(ns) if all(n is not None for n in ns) else None
    if any(u is not None for u in uvs):  # a part without TEXCOORD_0: UV (0, 0), "no UVs" for unwrapping
        mesh["uv"] = np.concatenate([u if u is not None else np.zeros((len(v), 2)) for u, v in zip(uvs, vs)])
    else:
        mesh["uv"] = None
    if any(c is not None for c in cols):
        mesh["vertex_colors"] = np.concatenate(
            [c if c is not None else np.ones((len(v), 3), np.float32) for c, v in zip(cols, vs)]
        )
    else:
        mesh["vertex_colors"] = None
    counts = [len(f) for f in fs]
    names = _unique_names([getattr(m, "name", None) or f"material_{i}" for i, m in enumerate(mats)], mats)
    materials = tuple(dict.fromkeys(names))
    mesh["face_material"] = np.repeat([materials.index(n) for n in names], counts).astype(np.int64)
    mesh["materials"] = materials
    groups = tuple(dict.fromkeys(part_names))
    mesh["face_group"] = np.repeat([groups.index(n) for n in part_names], counts).astype(np.int64)
    mesh["groups"] = groups
    mesh["textures"], mesh["texture"] = _part_textures(path, images, names, mesh["uv"])
    return mesh


def _unique_names(names: list, materials: list) -> list:
    """One name per distinct material object (several parts may share one); a name that two
    different materials carry gets ``_1``, ``_2`` ... on the later ones."""
    by_id: dict = {}
    taken: set = set()
    out = []
    for name, m in zip(names, materials):
        key = id(m) if m is not None else ("none", name)
        if key not in by_id:
            base, k = name, 0
            while name in taken:
                k += 1
                name = f"{base}_{k}"
            taken.add(name)
            by_id[key] = name
        out.append(by_id[key])
    return out


def _part_textures(path: Path, images: list, names: list, uv) -> tuple[tuple, np.ndarray | None]:
    """(one TextureSet per textured material, the texture when every part has the same one)."""
    decoded: dict = {}
    sets: dict = {}
    for im, name in zip(images, names):
        if im is None or name in sets:
            continue
        pil, factor = im
        key = (id(pil), tuple(factor))
        if key not in decoded:
            decoded[key] = _pil_to_linear(path, pil) * factor
        sets[name] = decoded[key]
    if not sets:
        return (), None
    if uv is None:
        raise InputError(f"{path}: has a texture but no texture coordinates (TEXCOORD_0)")
    textures = tuple(TextureSet((name,), {ANY_TILE: img}) for name, img in sets.items())
    distinct = list({id(t): t for t in sets.values()}.values())
    one = distinct[0] if len(distinct) == 1 and all(im is not None for im in images) else None
    return textures, one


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
    extra = ("file_vertex", "n_file_vertices", "face_polygon", "face_material", "materials", "face_group", "groups")
    return MeshData(
        mesh["vertices"],
        mesh["faces"],
        mesh["uv"],
        normals,
        mesh.get("texture"),
        mesh["vertex_colors"],
        path,
        textures=mesh.get("textures", ()),
        **{k: mesh[k] for k in extra if mesh.get(k) is not None},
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
    used = np.zeros(len(vertices), bool)
    used[faces.reshape(-1)] = True
    diag2 = float(np.sum(np.ptp(vertices[used], axis=0) ** 2))
    for start in range(0, len(faces), 1 << 16):  # stop at the first chunk with a face of some area
        tri = vertices[faces[start : start + (1 << 16)]]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        if np.any(area > _DEGENERATE_AREA * diag2):
            return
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
