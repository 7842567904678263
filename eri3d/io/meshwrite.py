"""A deformed user mesh written back in the user's own file layout, so it drops back into
their rig: :func:`write_like_source`.

What is kept, per format of the file the mesh was read from (:class:`MeshData.source`):

* **OBJ -> OBJ**: the user's own text, line for line. Only the ``v`` lines whose position
  changed are rewritten (file order, shortest round-trip decimals, any ``w`` or colour
  numbers kept as written); ``vn`` lines are turned by the rotation the surface underwent
  at their vertices (:func:`local_rotations`: the old welded normal onto the new one, and
  exact for a rigid motion), and rewritten only where a vertex or a neighbour moved; ``vt``, ``f``, ``g``, ``o``, ``s``,
  ``usemtl`` and comment lines, quads and n-gons stay exactly. Where triangles have new UVs
  (re-unwrapped by xatlas), new ``vt`` lines are added after the file's last ``vt`` line and
  those polygons' ``f`` lines rewritten (one line per triangle where a seam cuts a polygon;
  ``v`` and ``vn`` indices unchanged). The ``mtllib`` line names the new MTL (further
  ``mtllib`` lines are commented out: their materials are merged into it).
* **any -> OBJ** (the source is not an OBJ, or cannot be read again): an OBJ rebuilt from the
  kept records: one ``v`` per file vertex in file order, polygons from ``face_polygon``
  (fans rejoined), ``g`` and ``usemtl`` where they change.
* **glTF/GLB -> GLB**: the user's file patched in place: its POSITION (and NORMAL,
  TANGENT) accessors moved, each node's transform undone, and each textured material's
  base colour image replaced (its factor baked into the new image); node transforms,
  skins, morph targets, other attributes and materials stay as in the file, in one
  embedded buffer (checked first against the vertices read; a file that cannot be patched
  so -- compressed or quantized positions, a mesh instanced by two nodes, new UVs, a
  material over several tiles -- is written as below).
* **-> GLB** otherwise: one glTF mesh per group, one primitive per (material, UV tile), UVs
  as in the written OBJ (glTF's default REPEAT wrap makes a tile's UVs sample its own
  image; v flipped to glTF's convention), each primitive's own texture image embedded.
* **PLY -> PLY**: the same vertex count and order, polygons as in the file (binary
  little-endian), vertex colours and UVs kept, the texture named by ``comment TextureFile``.

MTL: based on the user's MTL (every block kept; ``map_Kd`` of each material pointing to its
new texture; the other maps' file names rewritten relative to the new folder), or a fresh
one when the file had none. A material that had no texture gets ``Kd 1 1 1``: its colour
(``MeshData.material_colors``) is in the new texture.

Texture file names (:func:`texture_file_names`): ``<stem><label>.png`` for a texture set in
one plain image, ``<stem><label>.<tile>.png`` per UDIM tile (``B_prime.1001.png``, ...). In
the MTL a material whose triangles lie in one tile names that tile's file (glTF's, Blender's
and most renderers' default REPEAT wrap then sample it right); one spanning several tiles
names the set ``<stem><label>.<UDIM>.png`` (Mari's and Blender's token). Blender 5.0's OBJ
importer does not expand ``<UDIM>`` in an MTL (it loads a missing file; checked with
``bpy`` 5.0.1), so such materials need their image set to tiled there by hand.
Every file is written atomically (textures, then the MTL, then the mesh), never over a
path in ``protect``.
"""

from __future__ import annotations

import os
import re
import struct
from pathlib import Path

import numpy as np

from ..core.rows import unique_rows
from ..errors import InputError
from .atomic import atomic_write
from .glb import pack_glb
from .images import encode_png, to_uint8_srgb
from .meshfiles import (
    ANY_TILE,
    UDIM_TOKEN,
    MeshData,
    TextureSet,
    _check_protect,
    _map_file_name,
    _plain_name,
    face_tiles,
    udim_number,
)
from .obj import format_floats, parse_obj

__all__ = ["write_like_source", "texture_file_names", "file_normals", "local_rotations"]

_MAP_KEYS = {"map_ka", "map_kd", "map_ks", "map_ns", "map_d", "map_bump", "bump", "disp", "decal", "refl", "norm"}
_MAP_KEYS |= {"map_pr", "map_pm", "map_ps", "map_ke", "map_tr"}


def texture_file_names(stem: str, textures) -> list[tuple[dict, str]]:
    """Per texture set: ``({tile: file name}, the name an MTL map_Kd gives it)`` (see the
    module docstring)."""
    out = []
    for s in textures:
        label = s.name
        if label and not re.fullmatch(r"[A-Za-z0-9_.-]+", label):
            raise InputError(f"textures: label {label!r}; expected letters, digits, _ . -")
        names = {t: f"{stem}{label}.png" if t == ANY_TILE else f"{stem}{label}.{t}.png" for t in s.images}
        if len(names) == 1:
            ref = next(iter(names.values()))
        else:
            ref = f"{stem}{label}.{UDIM_TOKEN}.png"
        out.append((names, ref))
    return out


def write_like_source(
    dest, source: MeshData, positions, *, corner_uv=None, textures=(), texture_bits: int = 8, protect=()
) -> list[Path]:
    """Write ``source`` with new vertex positions (and textures, UVs) in its file's own layout.

    Parameters
    ----------
    dest : path-like
        The mesh to write: ``.obj`` (with its MTL and textures), ``.glb`` or ``.ply``.
    source : MeshData
        The mesh as read (:func:`eri3d.io.meshfiles.read_mesh`); its ``source`` file is read
        again for an OBJ or PLY written like it.
    positions : (n_file_vertices, 3) float
        New positions in the file's index space (:meth:`MeshData.file_positions`); a NaN row
        keeps the file's.
    corner_uv : (F, 3, 2) float, optional
        The UV of every corner of ``source.faces`` in the written file (u right, v up, in
        UDIM tiles); default the file's. Triangles whose corners differ get new ``vt`` lines.
    textures : tuple of TextureSet
        The new textures: ``materials`` (names in ``source.materials``; empty for the
        triangles without a material), images per UDIM tile or one under ``ANY_TILE``,
        ``name`` the file-name label ("" for the main set).
    texture_bits : 8 or 16
    protect : iterable of path-like
        Paths that must not be written (the inputs).

    Returns
    -------
    list of Path
        Every file written, the mesh last.
    """
    dest = Path(dest)
    suffix = dest.suffix.lower()
    if suffix not in (".obj", ".glb", ".ply"):
        raise InputError(f"{dest}: cannot write {dest.suffix or '(no suffix)'!r}; supported: .obj, .glb, .ply")
    if not isinstance(source, MeshData):
        raise InputError(f"source: expected a MeshData (read_mesh), got {type(source).__name__}")
    if texture_bits not in (8, 16):
        raise InputError(f"texture_bits: {texture_bits!r}; expected 8 or 16")
    stem = _plain_name(dest.stem)
    pos = np.asarray(positions, dtype=np.float64)
    if pos.shape != (source.n_file_vertices, 3):
        raise InputError(f"positions: shape {pos.shape}; expected the file's ({source.n_file_vertices}, 3)")
    old = source.file_positions()
    keep = ~np.all(np.isfinite(pos), axis=1)
    pos = np.where(keep[:, None], old, pos)
    if not np.all(np.isfinite(pos[np.isfinite(old).all(axis=1)])):
        raise InputError("positions: NaN or Inf")
    if corner_uv is None:
        corner_uv = None if source.uv is None else source.uv[source.faces]
    else:
        corner_uv = np.asarray(corner_uv, dtype=np.float64)
        if corner_uv.shape != (len(source.faces), 3, 2) or not np.all(np.isfinite(corner_uv)):
            raise InputError(f"corner_uv: shape {corner_uv.shape}; expected finite ({len(source.faces)}, 3, 2)")
    textures = tuple(textures)
    for s in textures:
        if not isinstance(s, TextureSet):
            raise InputError(f"textures: expected TextureSet items, got {type(s).__name__}")
        unknown = [m for m in s.materials if m not in source.materials]
        if unknown:
            raise InputError(f"textures: material {unknown[0]!r} is not one of the mesh's")
    if textures and corner_uv is None:
        raise InputError("textures: the mesh has no UVs; give corner_uv")
    src = source.source
    src_fmt = src.suffix.lower() if src is not None else None
    if suffix == ".obj":
        if src_fmt == ".obj" and src.is_file():
            return _obj_like_source(dest, stem, source, pos, corner_uv, textures, texture_bits, protect)
        return _obj_rebuilt(dest, stem, source, pos, corner_uv, textures, texture_bits, protect)
    if suffix == ".glb":
        return _glb(dest, stem, source, pos, corner_uv, textures, protect)
    return _ply(dest, stem, source, pos, corner_uv, textures, texture_bits, protect)


# --- normals -------------------------------------------------------------------------------


def file_normals(source: MeshData, positions) -> np.ndarray:
    """(n_file_vertices, 3) area-weighted unit normals of the file's own vertices at
    ``positions`` (the triangles in file index space; (0, 0, 1) where no face is)."""
    v = np.nan_to_num(np.asarray(positions, dtype=np.float64))
    f = source.file_vertex[source.faces]
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    acc = _scatter_add(f.T.reshape(-1), np.tile(face_n, (3, 1)), len(v))
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.where(length > 0, acc / np.where(length > 0, length, 1.0), [0.0, 0.0, 1.0])


def local_rotations(source: MeshData, before, after) -> tuple[np.ndarray, np.ndarray]:
    """The rotation the surface underwent at every file vertex: ``(R (n_file, 3, 3),
    moved (n_file,) bool)``. ``R = F_after F_before^T`` with ``F`` the vertex's orthonormal
    frame: its welded normal (:func:`file_normals`) and the edge to its first neighbour
    (in the file's face order) projected onto the tangent plane. So ``R`` takes the old
    normal exactly onto the new one, and a rigid motion gives its rotation exactly;
    ``moved`` is False (and ``R`` the identity) where neither the vertex nor a neighbour moved."""
    p0 = np.nan_to_num(np.asarray(before, dtype=np.float64))
    p1 = np.nan_to_num(np.asarray(after, dtype=np.float64))
    n = len(p0)
    f = source.file_vertex[source.faces]
    a = np.r_[f[:, 0], f[:, 1], f[:, 2]]
    b = np.r_[f[:, 1], f[:, 2], f[:, 0]]
    changed = np.any(p0 != p1, axis=1)
    moved = changed | (np.bincount(a, weights=changed[b], minlength=n) > 0)
    moved |= np.bincount(b, weights=changed[a], minlength=n) > 0
    first = np.full(n, -1, np.int64)
    first[a[::-1]] = b[::-1]  # each vertex's first neighbour
    rot = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    idx = np.flatnonzero(moved & (first >= 0))
    if len(idx):
        frames = []
        for p in (p0, p1):
            nrm = file_normals(source, p)[idx]
            e = p[first[idx]] - p[idx]
            t = e - np.einsum("ij,ij->i", e, nrm)[:, None] * nrm
            length = np.linalg.norm(t, axis=1, keepdims=True)
            # an edge along the normal: any tangent (the same rule before and after)
            alt = np.cross(nrm, np.where(np.abs(nrm[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
            t = np.where(length > 1e-12 * np.linalg.norm(e, axis=1, keepdims=True), t, alt)
            t /= np.linalg.norm(t, axis=1, keepdims=True)
            frames.append(np.stack([t, np.cross(nrm, t), nrm], axis=2))  # columns t, n x t, n
        rot[idx] = frames[1] @ np.transpose(frames[0], (0, 2, 1))
    return rot, moved


def _scatter_add(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """(n, C) sums of the rows of ``values`` (M, C) by ``index`` (M,) (``np.add.at``, by bincount)."""
    return np.stack([np.bincount(index, weights=values[:, c], minlength=n) for c in range(values.shape[1])], axis=1)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(n > 0, v / np.where(n > 0, n, 1.0), v)


# --- textures and MTL ------------------------------------------------------------------------


def _material_tiles(source: MeshData, corner_uv) -> dict:
    """Material name (None for triangles without one) -> the UDIM tiles its triangles use."""
    out: dict = {}
    if corner_uv is None:
        return out
    tile, _ = face_tiles(corner_uv.reshape(-1, 2), np.arange(3 * len(corner_uv)).reshape(-1, 3))
    number = udim_number(tile[:, 0], tile[:, 1])
    for m in np.unique(source.face_material).tolist():
        name = source.materials[m] if m >= 0 else None
        out[name] = sorted(set(np.unique(number[source.face_material == m]).tolist()))
    return out


def _write_textures(folder: Path, stem: str, textures, bits: int, protect, material_tiles: dict):
    """Write every texture image; returns (paths, material name -> map_Kd reference; the key
    ``None`` for triangles without a material). A material whose triangles lie in one tile
    names that tile's file (any reader's REPEAT wrap samples it right); one that spans
    several tiles names the set with the ``<UDIM>`` token."""
    written, refs = [], {}
    names = texture_file_names(stem, textures)
    paths = [folder / n for files, _ in names for n in files.values()]
    _check_protect(paths, protect)
    done = set()
    for s, (files, ref) in zip(textures, names):
        for tile, img in s.images.items():
            if files[tile] not in done:  # sets may share images (a set's material-less faces)
                done.add(files[tile])
                written.append(atomic_write(folder / files[tile], encode_png(img, bits=bits), protect))
        for m in s.materials or (None,):
            tiles = [t for t in material_tiles.get(m, []) if t in files]
            refs[m] = files[tiles[0]] if len(tiles) == 1 else ref
    return written, refs


def _mtl_blocks(source: MeshData) -> tuple[list, list]:
    """(the MTL files the OBJ names that exist, [(material name, [lines])] in file order)."""
    if source.source is None or source.source.suffix.lower() != ".obj" or not source.source.is_file():
        return [], []
    from .meshfiles import _inside

    obj_text = source.source.read_bytes()
    libs = re.findall(rb"^[ \t]*mtllib[ \t]+(.*?)[ \t]*\r?$", obj_text, flags=re.M)
    files, blocks = [], []
    for raw in libs:
        line = raw.decode("utf-8", errors="replace").strip()
        try:
            whole = " " in line and _inside(source.source, line, "mtllib", must_exist=False).is_file()
            refs = [line] if whole else line.split()
            paths = [_inside(source.source, r, "mtllib", must_exist=False) for r in refs]
        except InputError:
            continue
        for p in paths:
            if not p.is_file():
                continue
            files.append(p)
            current = None
            for text in p.read_bytes().decode("utf-8", errors="replace").splitlines():
                key = text.strip().split(None, 1)[0].lower() if text.strip() else ""
                if key == "newmtl":
                    current = (text.strip().split(None, 1) + [""])[1].strip()
                    blocks.append((current, [text.rstrip("\r")]))
                elif current is not None:
                    blocks[-1][1].append(text.rstrip("\r"))
    return files, blocks


def _repath(line: str, src_folder: Path, dest_folder: Path) -> str:
    """A map statement with its (relative) file name rewritten for a file in ``dest_folder``."""
    body = line.strip()
    key, _, rest = body.partition(" ")
    name = _map_file_name(rest)
    if not name or os.path.isabs(name) or src_folder.resolve() == dest_folder.resolve():
        return line
    new = os.path.relpath(src_folder / name, dest_folder).replace(os.sep, "/")
    return f"{key} {rest[: len(rest) - len(name)]}{new}" if rest.endswith(name) else line


def _mtl_text(source: MeshData, dest_folder: Path, refs: dict, fresh_name: str | None) -> str:
    """The new MTL: the user's blocks with map_Kd pointing to the new textures, or fresh ones."""
    files, blocks = _mtl_blocks(source)
    src_folder = source.source.parent if source.source is not None else dest_folder
    textured_before = {m for s in source.textures for m in s.materials}
    lines = [
        "# eri3d: " + (f"based on {', '.join(f.name for f in files)}; " if files else "") + "map_Kd = new textures"
    ]
    seen = set()
    for name, body in blocks:
        if name in seen:
            continue
        seen.add(name)
        out, has_kd = [], False
        for text in body:
            key = text.strip().split(None, 1)[0].lower() if text.strip() else ""
            if key == "map_kd" and name in refs:
                continue
            if key == "kd" and name in refs and name not in textured_before:
                out.append("Kd 1 1 1  # eri3d: the material's colour is in the texture")
                has_kd = True
                continue
            out.append(_repath(text, src_folder, dest_folder) if key in _MAP_KEYS else text)
        if name in refs:
            while out and not out[-1].strip():
                out.pop()
            if not has_kd and name not in textured_before:
                out.append("Kd 1 1 1")
            out.append(f"map_Kd {refs[name]}")
        lines += out
    for name in list(source.materials) + ([fresh_name] if fresh_name else []):
        if name in seen or (name not in refs and name != fresh_name):
            continue
        seen.add(name)
        ref = refs.get(name if name != fresh_name else None)
        lines += [f"newmtl {name}", "Ka 0 0 0", "Kd 1 1 1", "Ks 0 0 0", "illum 1"]
        lines += [f"map_Kd {ref}"] if ref else []
    return "\n".join(lines) + "\n"


# --- OBJ like its source -----------------------------------------------------------------------


def _obj_like_source(dest, stem, source, pos, corner_uv, textures, bits, protect) -> list[Path]:
    name = str(source.source)
    obj = parse_obj(source.source.read_bytes(), name)
    corners, polygon = obj.fan()
    fv = source.file_vertex[source.faces]
    if (
        len(obj.v) != source.n_file_vertices
        or corners.shape != source.faces.shape
        or not np.array_equal(obj.corner_v[corners], fv)
        or not np.array_equal(polygon, source.face_polygon)
    ):
        raise InputError(f"{name}: the file changed since it was read; read it again before writing a mesh like it")
    folder = dest.parent
    mtl_path = folder / f"{stem}.mtl"
    _check_protect([dest, mtl_path], protect)
    repl: dict[int, bytes] = {}
    inserts: dict[int, bytes] = {}
    # v lines whose position changed
    changed = np.flatnonzero(np.any(pos != obj.v, axis=1) & np.all(np.isfinite(pos), axis=1))
    if len(changed):
        text = obj.text
        v_lines = obj.lines["v"][changed]
        repl.update(zip(v_lines.tolist(), format_floats(pos[changed], "v ")))
        extra = np.flatnonzero(obj.v_count[changed] > 3)  # keep "w" or colour numbers as written
        for line in v_lines[extra].tolist():
            tokens = text[obj.line_start[line] : obj.line_end[line]].split(b"#", 1)[0].split()
            repl[line] += b" " + b" ".join(tokens[4:])
    # vn lines: turned with the surface at their vertices
    if obj.corner_vn is not None and len(obj.vn) and (obj.corner_vn >= 0).all() and len(changed):
        rot, moved_v = local_rotations(source, obj.v, pos)
        cv, cvn = obj.corner_v, obj.corner_vn
        moved = moved_v[cv]
        if moved.any():
            turned = np.einsum("nij,nj->ni", rot[cv[moved]], obj.vn[cvn[moved]])
            # a vn shared with unturned corners: the mean
            acc = _scatter_add(np.r_[cvn[moved], cvn[~moved]], np.r_[turned, obj.vn[cvn[~moved]]], len(obj.vn))
            touched = np.unique(cvn[moved])
            new_vn = _unit(acc[touched])
            repl.update(zip(obj.lines["vn"][touched].tolist(), format_floats(new_vn, "vn ")))
    # new UVs (re-unwrapped triangles)
    if corner_uv is not None:
        old_uv = source.uv[source.faces] if source.uv is not None else None
        redo_tri = np.ones(len(source.faces), bool) if old_uv is None else np.any(corner_uv != old_uv, axis=(1, 2))
        if redo_tri.any():
            _obj_new_uvs(obj, corners, polygon, corner_uv, redo_tri, repl, inserts)
    # material library
    refs: dict = {}
    written: list[Path] = []
    if textures:
        written, refs = _write_textures(folder, stem, textures, bits, protect, _material_tiles(source, corner_uv))
    lib_lines = obj.lines["mtllib"].tolist()
    needs_lib = bool(textures) or bool(lib_lines)
    fresh = None
    if None in refs and (source.face_material < 0).any():
        fresh = stem
        first_f = int(obj.lines["f"][0])
        inserts[first_f] = inserts.get(first_f, b"") + f"usemtl {stem}\n".encode()
    if needs_lib:
        if lib_lines:
            repl[lib_lines[0]] = f"mtllib {mtl_path.name}".encode()
            for line in lib_lines[1:]:
                repl[line] = b"# eri3d: merged into " + mtl_path.name.encode() + b": " + obj.line_text(line).encode()
        else:
            data_lines = np.concatenate([obj.lines[k] for k in ("v", "vt", "vn", "f")])
            at = int(data_lines.min()) if len(data_lines) else 0
            inserts[at] = f"mtllib {mtl_path.name}\n".encode() + inserts.get(at, b"")
        mtl = _mtl_text(source, folder, refs, fresh)
        written.append(atomic_write(mtl_path, mtl.encode("utf-8"), protect))
    written.append(atomic_write(dest, obj.rewrite(repl, inserts), protect))
    return written


def _obj_new_uvs(obj, corners, polygon, corner_uv, redo_tri, repl, inserts) -> None:
    """New vt lines and f lines for the polygons of the ``redo_tri`` triangles (in place)."""
    flat = corners.reshape(-1)
    vals = corner_uv.reshape(-1, 2)
    redo_poly = np.unique(polygon[redo_tri])
    in_redo = np.zeros(obj.n_polygons, bool)
    in_redo[redo_poly] = True
    tri_sel = in_redo[polygon]
    sel_flat = np.repeat(tri_sel, 3)
    c_sel, v_sel = flat[sel_flat], vals[sel_flat]
    uniq_c, first = np.unique(c_sel, return_index=True)
    uv_of_corner = np.full((len(obj.corner_v), 2), np.nan)
    uv_of_corner[uniq_c] = v_sel[first]
    agree = np.all(uv_of_corner[c_sel] == v_sel, axis=1).reshape(-1, 3).all(axis=1)
    tris = np.flatnonzero(tri_sel)
    poly_ok = np.ones(obj.n_polygons, bool)
    np.logical_and.at(poly_ok, polygon[tris], agree)
    # vt values: per corner for whole polygons, per triangle corner where a seam cuts one
    whole = redo_poly[poly_ok[redo_poly]]
    cut = redo_poly[~poly_ok[redo_poly]]
    start = np.asarray(obj.poly_start, np.int64)
    counts = start[whole + 1] - start[whole]
    ends = np.cumsum(counts)
    rows_whole = np.repeat(start[whole] - (ends - counts), counts) + np.arange(int(ends[-1]) if len(ends) else 0)
    cut_tris = tris[np.isin(polygon[tris], cut)]
    table = np.concatenate([uv_of_corner[rows_whole], corner_uv[cut_tris].reshape(-1, 2)])
    uniq, inv = unique_rows(table, return_inverse=True)
    inv = inv.reshape(-1)
    base = len(obj.vt)
    vt_of_corner = np.full(len(obj.corner_v), -1, np.int64)
    vt_of_corner[rows_whole] = base + inv[: len(rows_whole)]
    vt_of_cut = (base + inv[len(rows_whole) :]).reshape(-1, 3)
    cvn = obj.corner_vn

    def corner_text(c, vt):
        v = int(obj.corner_v[c]) + 1
        if cvn is not None and cvn[c] >= 0:
            return f"{v}/{vt + 1}/{int(cvn[c]) + 1}"
        return f"{v}/{vt + 1}"

    f_lines = obj.lines["f"]
    # the whole polygons' f lines, their corners' texts made in one pass over flat lists
    v_text = (np.asarray(obj.corner_v)[rows_whole] + 1).tolist()
    vt_text = (vt_of_corner[rows_whole] + 1).tolist()
    if cvn is None:
        texts = [f"{v}/{t}" for v, t in zip(v_text, vt_text)]
    else:
        vn_text = (np.asarray(cvn)[rows_whole] + 1).tolist()
        texts = [f"{v}/{t}/{n}" if n > 0 else f"{v}/{t}" for v, t, n in zip(v_text, vt_text, vn_text)]
    for p, end, count in zip(f_lines[whole].tolist(), ends.tolist(), counts.tolist()):
        repl[int(p)] = ("f " + " ".join(texts[end - count : end])).encode()
    by_poly: dict = {}
    for t, vts in zip(cut_tris.tolist(), vt_of_cut.tolist()):
        by_poly.setdefault(int(polygon[t]), []).append(
            "f " + " ".join(corner_text(int(c), vt) for c, vt in zip(corners[t].tolist(), vts))
        )
    for p, lines in by_poly.items():
        repl[int(f_lines[p])] = "\n".join(lines).encode()
    # the new vt lines go after the last vt line (or before the first face)
    at = int(obj.lines["vt"][-1]) + 1 if len(obj.lines["vt"]) else int(f_lines.min())
    inserts[at] = b"".join(t + b"\n" for t in format_floats(uniq, "vt ")) + inserts.get(at, b"")
    # faces after it that count vt indices back from themselves now count the new lines too
    later = np.flatnonzero((f_lines >= at) & ~in_redo)
    text = obj.text
    for p in later.tolist():
        line = int(f_lines[p])
        if b"/-" in text[obj.line_start[line] : obj.line_end[line]]:
            cs = range(int(obj.poly_start[p]), int(obj.poly_start[p + 1]))
            repl[line] = ("f " + " ".join(corner_text(c, int(obj.corner_vt[c])) for c in cs)).encode()


# --- OBJ rebuilt from the records ---------------------------------------------------------------


def _polygons(source: MeshData, corner_uv=None):
    """Per polygon of the file: its corners as (triangle, slot) lists rejoined from its fan
    of triangles (``None`` where they are no fan of one polygon, or disagree on a shared
    corner's UV: then the polygon is written as its triangles)."""
    poly = source.face_polygon
    starts = np.r_[0, np.flatnonzero(np.diff(poly)) + 1, len(poly)]
    f = source.faces
    # triangle t continues the fan of t - 1: same first corner, its second is t-1's third
    cont = np.zeros(len(f), bool)
    if len(f) > 1:
        same = (f[1:, 0] == f[:-1, 0]) & (f[1:, 1] == f[:-1, 2]) & (poly[1:] == poly[:-1])
        if corner_uv is not None:
            same &= np.all(corner_uv[1:, 0] == corner_uv[:-1, 0], axis=1)
            same &= np.all(corner_uv[1:, 1] == corner_uv[:-1, 2], axis=1)
        cont[1:] = same
    out = []
    for a, b in zip(starts[:-1].tolist(), starts[1:].tolist()):
        if b - a == 1 or cont[a + 1 : b].all():
            out.append([(a, 0), (a, 1), (a, 2)] + [(t, 2) for t in range(a + 1, b)])
        else:
            out.append(None)
    return starts, out


def _obj_rebuilt(dest, stem, source, pos, corner_uv, textures, bits, protect) -> list[Path]:
    folder = dest.parent
    mtl_path = folder / f"{stem}.mtl"
    _check_protect([dest, mtl_path], protect)
    tiles = _material_tiles(source, corner_uv)
    written, refs = _write_textures(folder, stem, textures, bits, protect, tiles) if textures else ([], {})
    lines = [f"# eri3d: written like {source.source.name if source.source else 'the mesh'}"]
    if textures:
        lines.append(f"mtllib {mtl_path.name}")
    lines += [t.decode() for t in format_floats(np.nan_to_num(pos), "v ")]
    uv_index = None
    if corner_uv is not None:
        uniq, inv = unique_rows(corner_uv.reshape(-1, 2), return_inverse=True)
        uv_index = inv.reshape(-1, 3)
        lines += [t.decode() for t in format_floats(uniq, "vt ")]
    normals = None
    if source.normals is not None:
        normals = _loaded_normals(source, pos)
        lines += [t.decode() for t in format_floats(normals, "vn ")]
    fv = source.file_vertex
    starts, polys = _polygons(source, corner_uv)
    mat, grp = source.face_material, source.face_group
    cur_m, cur_g = None, None
    fresh = None if None not in refs else stem
    for p, corners in enumerate(polys):
        t0 = int(starts[p])
        if source.groups and grp[t0] != cur_g:
            cur_g = grp[t0]
            lines.append(f"g {source.groups[cur_g]}" if cur_g >= 0 else "g default")
        m = mat[t0]
        if m != cur_m:
            cur_m = m
            name = source.materials[m] if m >= 0 else fresh
            if name is not None:
                lines.append(f"usemtl {name}")
        groups = (
            [corners] if corners is not None else [[(t, k) for k in range(3)] for t in range(t0, int(starts[p + 1]))]
        )
        for cs in groups:
            parts = []
            for t, k in cs:
                vtx = int(source.faces[t, k])
                s = str(int(fv[vtx]) + 1)
                if uv_index is not None:
                    s += f"/{int(uv_index[t, k]) + 1}"
                if normals is not None:
                    s += ("/" if uv_index is not None else "//") + str(vtx + 1)
                parts.append(s)
            lines.append("f " + " ".join(parts))
    if textures:
        written.append(atomic_write(mtl_path, _mtl_text(source, folder, refs, fresh).encode("utf-8"), protect))
    written.append(atomic_write(dest, ("\n".join(lines) + "\n").encode("utf-8"), protect))
    return written


# --- GLB ---------------------------------------------------------------------------------------


def _loaded_normals(source: MeshData, pos) -> np.ndarray:
    """(V, 3) unit normals of the loaded vertices at the new positions: the file's normals
    turned with their vertices, or the file vertices' welded normals."""
    fv = source.file_vertex
    if source.normals is None:
        return file_normals(source, pos)[fv]
    rot, _ = local_rotations(source, source.file_positions(), pos)
    return _unit(np.einsum("nij,nj->ni", rot[fv], source.normals))


def _glb(dest, stem, source, pos, corner_uv, textures, protect) -> list[Path]:
    """A GLB: a glTF/GLB source patched in place (:func:`_glb_patched`), else one mesh per
    group, one primitive per (material, UV tile), textures embedded."""
    _check_protect([dest], protect)
    src = source.source
    if src is not None and src.suffix.lower() in (".glb", ".gltf") and src.is_file():
        unchanged_uv = corner_uv is None or (
            source.uv is not None and np.array_equal(corner_uv, source.uv[source.faces])
        )
        patched = _glb_patched(dest, stem, source, pos, corner_uv, textures, protect) if unchanged_uv else None
        if patched is not None:
            return [atomic_write(dest, patched, protect)]
    f = source.faces
    vertex_pos = pos[source.file_vertex]
    normals = _loaded_normals(source, pos)
    if corner_uv is not None:
        tile, _ = face_tiles(corner_uv.reshape(-1, 2), np.arange(3 * len(f)).reshape(-1, 3))
        number = udim_number(tile[:, 0], tile[:, 1])
    else:
        number = np.full(len(f), 1001)
    image_of = {}  # (material index, tile) -> image
    for s in textures:
        mats = [source.materials.index(m) for m in s.materials] or [-1]
        for m in mats:
            for t, img in s.images.items():
                image_of[(m, t)] = img
    group = source.face_group
    key = np.stack([np.maximum(group, -1), source.face_material, number], axis=1)
    combos, which = unique_rows(key, return_inverse=True)
    which = which.reshape(-1)
    builder = _GlbBuilder()
    meshes: dict = {}
    for ci, (g, m, t) in enumerate(combos.tolist()):
        tris = np.flatnonzero(which == ci)
        corner_keys = f[tris].reshape(-1)
        if corner_uv is not None:
            cu = corner_uv[tris].reshape(-1, 2)
            _, idx, inv = unique_rows(np.c_[corner_keys, cu], return_index=True, return_inverse=True)
        else:
            cu = None
            _, idx, inv = np.unique(corner_keys, return_index=True, return_inverse=True)
        verts = corner_keys[idx]
        img = image_of.get((m, t), image_of.get((m, ANY_TILE)))
        mname = source.materials[m] if m >= 0 else stem
        several = len({tuple(c)[2] for c in combos.tolist() if c[1] == m}) > 1 and (m, ANY_TILE) not in image_of
        material = builder.material(f"{mname}.{t}" if several else mname, img)
        uv = None if cu is None else cu[idx] * [1.0, -1.0] + [0.0, 1.0]  # glTF: v down
        prim = builder.primitive(vertex_pos[verts], normals[verts], uv, inv.reshape(-1, 3), material)
        gname = source.groups[g] if g >= 0 and source.groups else stem
        meshes.setdefault(gname, []).append(prim)
    data = builder.finish(meshes)
    return [atomic_write(dest, data, protect)]


class _GlbBuilder:
    """A minimal binary glTF 2.0 writer: float32 positions/normals/UVs, uint32 indices,
    metallic-roughness materials (metallic 0, roughness 0.85, base colour 1), PNG images."""

    def __init__(self):
        self.bin = bytearray()
        self.views, self.accessors, self.materials, self.images, self.textures = [], [], [], [], []
        self._material_index: dict = {}

    def _view(self, data: bytes, target=None) -> int:
        while len(self.bin) % 4:
            self.bin += b"\x00"
        view = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if target:
            view["target"] = target
        self.bin += data
        self.views.append(view)
        return len(self.views) - 1

    def _accessor(self, arr: np.ndarray, kind: str, component: int, target, minmax=False) -> int:
        view = self._view(arr.tobytes(), target)
        acc = {"bufferView": view, "componentType": component, "count": len(arr), "type": kind}
        if minmax:
            acc["min"] = arr.min(axis=0).tolist()
            acc["max"] = arr.max(axis=0).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def material(self, name: str, image) -> int:
        key = (name, id(image))
        if key in self._material_index:
            return self._material_index[key]
        pbr = {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.85}
        if image is not None:
            view = self._view(encode_png(to_uint8_srgb(image)))
            self.images.append({"bufferView": view, "mimeType": "image/png", "name": name})
            self.textures.append({"source": len(self.images) - 1})
            pbr["baseColorTexture"] = {"index": len(self.textures) - 1}
        self.materials.append({"name": name, "pbrMetallicRoughness": pbr, "doubleSided": False})
        self._material_index[key] = len(self.materials) - 1
        return len(self.materials) - 1

    def primitive(self, positions, normals, uv, triangles, material: int) -> dict:
        attrs = {
            "POSITION": self._accessor(np.asarray(positions, np.float32), "VEC3", 5126, 34962, minmax=True),
            "NORMAL": self._accessor(np.asarray(normals, np.float32), "VEC3", 5126, 34962),
        }
        if uv is not None:
            attrs["TEXCOORD_0"] = self._accessor(np.asarray(uv, np.float32), "VEC2", 5126, 34962)
        idx = self._accessor(np.asarray(triangles, np.uint32).reshape(-1), "SCALAR", 5125, 34963)
        return {"attributes": attrs, "indices": idx, "material": material, "mode": 4}

    def finish(self, meshes: dict) -> bytes:
        names = list(meshes)
        tree = {
            "asset": {"version": "2.0", "generator": "eri3d"},
            "scene": 0,
            "scenes": [{"nodes": list(range(len(names)))}],
            "nodes": [{"name": n, "mesh": i} for i, n in enumerate(names)],
            "meshes": [{"name": n, "primitives": meshes[n]} for n in names],
            "materials": self.materials,
            "accessors": self.accessors,
            "bufferViews": self.views,
            "buffers": [{"byteLength": len(self.bin)}],
        }
        if self.images:
            tree["images"], tree["textures"] = self.images, self.textures
        return pack_glb(tree, self.bin)


# --- PLY ---------------------------------------------------------------------------------------


def _ply(dest, stem, source, pos, corner_uv, textures, bits, protect) -> list[Path]:
    """Binary PLY: the file's vertices in order, its polygons, UVs per vertex (or per face
    corner when the file's vertices carry several), colours, the texture by TextureFile."""
    _check_protect([dest], protect)
    n = source.n_file_vertices
    written = []
    images = [img for s in textures for img in s.images.values()]
    texture_name = None
    if images:
        if len(images) > 1:
            raise InputError(f"{dest}: PLY names one texture file; this mesh has {len(images)} (write .obj or .glb)")
        texture_name = f"{stem}.png"
        _check_protect([dest.parent / texture_name], protect)
        written.append(atomic_write(dest.parent / texture_name, encode_png(images[0], bits=bits), protect))
    fv = source.file_vertex
    first = source.first_copy()
    normals = file_normals(source, pos)
    if source.normals is not None:
        normals = np.where((first >= 0)[:, None], _loaded_normals(source, pos)[np.maximum(first, 0)], normals)
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    per_vertex_uv = None
    if corner_uv is not None:
        cu = corner_uv.reshape(-1, 2)
        fvc = fv[source.faces].reshape(-1)
        uv_v = np.full((n, 2), np.nan)
        uv_v[fvc] = cu
        if np.all(uv_v[fvc] == cu):
            per_vertex_uv = np.nan_to_num(uv_v)
            fields += [("s", "<f4"), ("t", "<f4")]
    if source.vertex_colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    vert = np.zeros(n, dtype=fields)
    for i, c in enumerate("xyz"):
        vert[c] = pos[:, i]
        vert["n" + c] = normals[:, i]
    if per_vertex_uv is not None:
        vert["s"], vert["t"] = per_vertex_uv[:, 0], per_vertex_uv[:, 1]
    if source.vertex_colors is not None:
        rgb = to_uint8_srgb(np.where((first >= 0)[:, None], source.vertex_colors[np.maximum(first, 0)], 1.0))
        vert["red"], vert["green"], vert["blue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    starts, polys = _polygons(source, corner_uv)
    face_rows, face_uv = [], []
    for p, corners in enumerate(polys):
        groups = (
            [corners]
            if corners is not None
            else [[(t, k) for k in range(3)] for t in range(int(starts[p]), int(starts[p + 1]))]
        )
        for cs in groups:
            face_rows.append([int(fv[source.faces[t, k]]) for t, k in cs])
            if corner_uv is not None and per_vertex_uv is None:
                face_uv.append([float(x) for t, k in cs for x in corner_uv[t, k]])
    header = [
        "ply",
        "format binary_little_endian 1.0",
        f"comment eri3d: written like {source.source.name if source.source else 'the mesh'}",
    ]
    if texture_name:
        header.append(f"comment TextureFile {texture_name}")
    header.append(f"element vertex {n}")
    names = {"<f4": "float", "u1": "uchar"}
    header += [f"property {names[t]} {c}" for c, t in fields]
    header += [f"element face {len(face_rows)}", "property list uchar int vertex_indices"]
    if face_uv:
        header.append("property list uchar float texcoord")
    header.append("end_header")
    body = bytearray(("\n".join(header) + "\n").encode("ascii"))
    body += vert.tobytes()
    for i, row in enumerate(face_rows):
        body += struct.pack(f"<B{len(row)}i", len(row), *row)
        if face_uv:
            body += struct.pack(f"<B{len(face_uv[i])}f", len(face_uv[i]), *face_uv[i])
    written.append(atomic_write(dest, bytes(body), protect))
    return written


# --- GLB patched in place (a glTF/GLB source) ------------------------------------------------

_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _gltf_source(source: MeshData):
    """(tree, [bytes of every buffer]) of a glTF/GLB source file, or None."""
    from .meshfiles import _gltf_json, _inside

    path = source.source
    data = path.read_bytes()
    fmt = "glb" if path.suffix.lower() == ".glb" else "gltf"
    tree = _gltf_json(data, fmt)
    if tree is None:
        return None
    buffers = []
    for i, buf in enumerate(tree.get("buffers", [])):
        uri = buf.get("uri")
        if uri is None and fmt == "glb" and i == 0:
            length = struct.unpack("<I", data[12:16])[0]
            at = 20 + length
            size = struct.unpack("<I", data[at : at + 4])[0]
            buffers.append(data[at + 8 : at + 8 + size])
        elif isinstance(uri, str) and uri.startswith("data:"):
            import base64

            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        elif isinstance(uri, str):
            from urllib.parse import unquote

            buffers.append(_inside(path, unquote(uri), "glTF buffer uri").read_bytes())
        else:
            return None
    return tree, buffers


def _node_matrices(tree) -> dict:
    """World matrix (4, 4) of every node of the default scene, by node index."""
    nodes = tree.get("nodes", [])
    scene = tree.get("scenes", [{}])[tree.get("scene", 0)] if tree.get("scenes") else {"nodes": range(len(nodes))}
    out: dict = {}

    def local(n):
        if "matrix" in n:
            return np.asarray(n["matrix"], dtype=np.float64).reshape(4, 4).T
        t = np.eye(4)
        t[:3, 3] = n.get("translation", [0, 0, 0])
        x, y, z, w = n.get("rotation", [0, 0, 0, 1])
        r = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        s = np.diag(list(n.get("scale", [1, 1, 1])) + [1.0])
        m = np.eye(4)
        m[:3, :3] = r
        return t @ m @ s

    def walk(i, parent, depth=0):
        if i in out or depth > 64:
            return
        out[i] = parent @ local(nodes[i])
        for c in nodes[i].get("children", []):
            walk(c, out[i], depth + 1)

    for i in scene.get("nodes", []):
        walk(i, np.eye(4))
    return out


def _accessor_view(tree, buffers, index):
    """(buffer index, byte offset, stride, dtype, width, count) of a plain accessor, or None."""
    acc = tree["accessors"][index]
    if "sparse" in acc or "bufferView" not in acc or acc.get("componentType") not in _COMPONENT:
        return None
    view = tree["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(_COMPONENT[acc["componentType"]])
    width = _WIDTH.get(acc.get("type"), 0)
    stride = view.get("byteStride") or dtype.itemsize * width
    offset = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    return view["buffer"], offset, stride, dtype, width, acc["count"]


def _read_accessor(buffers, spec) -> np.ndarray:
    b, offset, stride, dtype, width, count = spec
    raw = np.frombuffer(buffers[b], dtype=np.uint8)
    rows = np.lib.stride_tricks.as_strided(raw[offset:], (count, width * dtype.itemsize), (stride, 1))
    return rows.copy().view(dtype).reshape(count, width)


def _write_accessor(buffers, spec, values) -> None:
    b, offset, stride, dtype, width, count = spec
    raw = np.frombuffer(buffers[b], dtype=np.uint8)
    rows = np.lib.stride_tricks.as_strided(raw[offset:], (count, width * dtype.itemsize), (stride, 1))
    rows[:] = np.ascontiguousarray(values, dtype=dtype).view(np.uint8).reshape(count, -1)


def _glb_patched(dest, stem, source, pos, corner_uv, textures, protect) -> bytes | None:
    """The source GLB/glTF with its POSITION and NORMAL (and TANGENT) accessors moved and its
    base colour images replaced, everything else (node transforms, skins, morph targets,
    other attributes, extensions) as in the file; None when the file cannot be patched so
    (compressed or quantized positions, a mesh instanced twice, UVs over several tiles for
    one material, or a layout that does not match what was read)."""
    got = _gltf_source(source)
    if got is None:
        return None
    tree, buffers = got
    buffers = [bytearray(b) for b in buffers]
    world = _node_matrices(tree)
    users: dict = {}
    for node in sorted(world):
        mesh = tree["nodes"][node].get("mesh")
        if mesh is not None:
            users.setdefault(mesh, []).append(node)
    parts = []
    for mi, mesh in enumerate(tree.get("meshes", [])):
        for pi, prim in enumerate(mesh.get("primitives", [])):
            if prim.get("mode", 4) != 4 or mi not in users:
                continue
            if len(users[mi]) != 1 or "extensions" in prim:
                return None
            spec = _accessor_view(tree, buffers, prim["attributes"]["POSITION"])
            if spec is None or spec[3] != np.float32 or spec[4] != 3:
                return None
            parts.append((mi, pi, users[mi][0], spec))
    # the vertices as read_mesh concatenated them: check before writing anything
    starts, offset = [], 0
    for *_, spec in parts:
        starts.append(offset)
        offset += spec[5]
    if offset != len(source.vertices):
        return None
    scale = float(np.ptp(source.vertices, axis=0).max()) or 1.0
    rot, _ = local_rotations(source, source.file_positions(), pos)
    new_normals = _loaded_normals(source, pos) if source.normals is not None else None
    for (_, _, node, spec), a in zip(parts, starts):
        m = world[node]
        local = _read_accessor(buffers, spec).astype(np.float64)
        if not np.allclose(local @ m[:3, :3].T + m[:3, 3], source.vertices[a : a + spec[5]], rtol=0, atol=1e-5 * scale):
            return None
    images = {}  # material name -> the one new image
    for s in textures:
        if len(s.images) != 1:
            return None
        for name in s.materials:
            images[name] = next(iter(s.images.values()))
    material_of = {}
    for (mi, pi, node, spec), a in zip(parts, starts):
        m = world[node]
        inv = np.linalg.inv(m)
        prim = tree["meshes"][mi]["primitives"][pi]
        verts = slice(a, a + spec[5])
        local = np.c_[pos[verts], np.ones(spec[5])] @ inv.T
        _write_accessor(buffers, spec, local[:, :3])
        acc = tree["accessors"][prim["attributes"]["POSITION"]]
        acc["min"], acc["max"] = local[:, :3].min(axis=0).tolist(), local[:, :3].max(axis=0).tolist()
        for attr in ("NORMAL", "TANGENT"):
            if attr not in prim["attributes"]:
                continue
            nspec = _accessor_view(tree, buffers, prim["attributes"][attr])
            if nspec is None or nspec[3] != np.float32:
                continue
            old = _read_accessor(buffers, nspec).astype(np.float64)
            m3 = m[:3, :3]
            if attr == "NORMAL":
                if new_normals is None:
                    continue
                turned = new_normals[verts] @ m3  # world -> local: the transpose of the inverse transpose
            else:
                w = old[:, :3] @ m3.T
                turned = np.einsum("nij,nj->ni", rot[a : a + spec[5]], w) @ np.linalg.inv(m3).T
            old[:, :3] = _unit(turned)
            _write_accessor(buffers, nspec, old)
        mats = source.face_material[np.flatnonzero((source.faces[:, 0] >= a) & (source.faces[:, 0] < a + spec[5]))]
        if len(mats) and "material" in prim and mats[0] >= 0:
            material_of[prim["material"]] = source.materials[int(mats[0])]
    # the new images: each textured material its own embedded PNG, its factor baked in; an
    # image only that material used is replaced where it was
    uses: dict = {}
    for mat in tree.get("materials", []):
        t = mat.get("pbrMetallicRoughness", {}).get("baseColorTexture", {}).get("index")
        for key in ("normalTexture", "occlusionTexture", "emissiveTexture"):
            if key in mat:
                uses.setdefault(("tex", mat[key].get("index")), []).append(None)
        if t is not None:
            uses.setdefault(("tex", t), []).append(mat)
    new_views: list[bytes] = []
    replaced: dict = {}  # bufferView -> new bytes
    for gi, name in material_of.items():
        if name not in images:
            continue
        mat = tree["materials"][gi]
        pbr = mat.setdefault("pbrMetallicRoughness", {})
        alpha = (pbr.get("baseColorFactor") or [1, 1, 1, 1])[3]
        pbr["baseColorFactor"] = [1.0, 1.0, 1.0, alpha]
        png = encode_png(to_uint8_srgb(images[name]))
        tex = pbr.get("baseColorTexture")
        t = tex.get("index") if tex else None
        src = tree["textures"][t].get("source") if t is not None and t < len(tree.get("textures", [])) else None
        sharers = [u for (kind, i), us in uses.items() for u in us if kind == "tex" and i == t]
        alone = (
            src is not None
            and len(sharers) == 1
            and all(tree["textures"][k].get("source") != src for k in range(len(tree["textures"])) if k != t)
        )
        if alone and "bufferView" in tree["images"][src]:
            replaced[tree["images"][src]["bufferView"]] = png
            tree["images"][src]["mimeType"] = "image/png"
            continue
        tree.setdefault("images", []).append(
            {"bufferView": len(tree["bufferViews"]) + len(new_views), "mimeType": "image/png", "name": f"{stem}_{name}"}
        )
        new_views.append(png)
        tree.setdefault("textures", []).append({"source": len(tree["images"]) - 1})
        pbr["baseColorTexture"] = {**(tex or {}), "index": len(tree["textures"]) - 1}
    # one embedded buffer: every view copied (aligned), external images embedded
    out = bytearray()
    views = tree.get("bufferViews", [])
    for k, v in enumerate(views):
        while len(out) % 8:
            out += b"\x00"
        data = replaced.get(k)
        if data is None:
            data = bytes(buffers[v["buffer"]][v.get("byteOffset", 0) : v.get("byteOffset", 0) + v["byteLength"]])
        else:
            v.pop("byteStride", None)
        v["buffer"], v["byteOffset"], v["byteLength"] = 0, len(out), len(data)
        out += data
    for data in new_views:
        while len(out) % 8:
            out += b"\x00"
        views.append({"buffer": 0, "byteOffset": len(out), "byteLength": len(data)})
        out += data
    from .meshfiles import _inside

    for img in tree.get("images", []):
        uri = img.get("uri")
        if isinstance(uri, str):
            from urllib.parse import unquote

            if uri.startswith("data:"):
                import base64

                data = base64.b64decode(uri.split(",", 1)[1])
            else:
                data = _inside(source.source, unquote(uri), "glTF image uri").read_bytes()
            while len(out) % 8:
                out += b"\x00"
            views.append({"buffer": 0, "byteOffset": len(out), "byteLength": len(data)})
            out += data
            img.pop("uri")
            img["bufferView"] = len(views) - 1
            img.setdefault("mimeType", "image/png" if data[:4] == b"\x89PNG" else "image/jpeg")
    tree["bufferViews"] = views
    tree["buffers"] = [{"byteLength": len(out)}]
    return pack_glb(tree, out)
