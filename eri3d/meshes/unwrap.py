"""A user's mesh in texture space: a UV layout without overlaps, and the mesh's colour in it.

Texture-space ERIs need every texel to show one surface point. A mesh read from a file
(:class:`eri3d.io.meshfiles.MeshData`) may have UVs in several unit tiles (UDIM), several
materials with textures of their own, no UVs, or charts laid over each other (mirrored
halves, stacked copies). :func:`prepare_user_mesh` plans its texture sets and tiles
(:func:`eri3d.texture.udim.plan_tiles`: which materials share a texture, which tiles each
set uses, and whose UVs are not usable -- none, straddling tiles, overlapping, found by
rasterising the UV triangles with the package's one rasteriser,
:func:`eri3d.core.raster.coverage_count`); keeps the file's UVs wherever they are usable,
each tile of each set mapped exactly onto its own block of one square working atlas; and
gives the other materials a fresh atlas (:func:`eri3d.meshes.atlas.fresh_atlas`: xatlas,
through a simplified proxy on large meshes; on their triangles welded by position, so it
chooses its own seams) in a block of their own. Then it re-bakes the
mesh's colour into the atlas with the UV rasteriser: for each texel its triangle and
barycentrics are those of the same surface point in the file's triangle (the triangle
order is the file's; xatlas keeps it, which is checked), so its colour is the texel of the
file's tile image (when that image is as large as the atlas's tiles: copied exactly),
else the image sampled bilinearly at the file's UV (wrapping, as glTF and OBJ do), or the
file's vertex colours interpolated there. Gutters are filled tile by tile
(:func:`eri3d.texture.fill_gutters` with the atlas's regions).

Normals: vertices split along seams (the file's, the atlas's blocks, xatlas's) share a
position, and every vertex at one position gets one normal -- the file's normals at that
position averaged (hard edges in the file are smoothed), or
:func:`eri3d.io.meshfiles.welded_normals` when the file has none -- so seams cast no
shading seams.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ..core.rows import unique_rows
from ..errors import InputError
from ..geometry.mesh import TexturedMesh
from ..io.meshfiles import ANY_TILE, MeshData, TextureSet, welded_normals
from ..texture.gutters import fill_gutters
from ..texture.rasterize import MAX_SIZE, UVMap, uv_rasterize
from ..texture.udim import OVERLAP_TOLERANCE, TileLayout, plan_tiles
from ._sampling import sample_bilinear
from .atlas import fresh_atlas, uv_overlap, xatlas_atlas

__all__ = [
    "UserMesh",
    "prepare_user_mesh",
    "rebake_colour",
    "uv_overlap",
    "layout_problem",
    "xatlas_atlas",
    "OVERLAP_TOLERANCE",
]


Unwrap = Literal["auto", "always", "never"]


def layout_problem(uv, faces, size: int) -> str | None:
    """Why a UV layout (one texture) cannot carry a texture-space ERI, or None: no UVs,
    triangles straddling unit tiles, UVs outside the UDIM tiles (u < 0 or u >= 10, v < 0),
    or overlapping charts within a tile (:func:`uv_overlap` above :data:`OVERLAP_TOLERANCE`).
    UVs in several whole tiles (UDIM, :mod:`eri3d.texture.udim`) are fine."""
    if uv is None:
        return "no UVs"
    f = np.asarray(faces)
    plan = plan_tiles(uv, f, np.zeros(len(f), np.int64), [-1], int(size))
    return plan.problems.get(0)


@dataclass(frozen=True, eq=False)
class UserMesh:
    """A user's mesh ready for texture space.

    Attributes
    ----------
    mesh : TexturedMesh
        In the file's frame and units; UVs in the square working atlas of ``layout`` (no
        overlaps); one normal per position; ``texture`` (N, N, 3) float32 linear, the
        file's colour re-baked into the atlas (albedo 1 where the file had none), gutters
        filled tile by tile.
    uvmap : UVMap
        The atlas's UV raster (N = ``layout.size``).
    source_vertex : (V,) int64
        The vertex of the file (:attr:`source`) each vertex copies (same position; its
        file index is ``source.file_vertex[source_vertex]``).
    unwrapped : str or None
        Why xatlas made a fresh atlas for some or all triangles (the layout problem, per
        material when only some were; or "asked"), None when the file's layout was kept.
    has_colour : bool
        Whether the file had a texture, vertex colours or material colours (other than 1).
    source : MeshData
    layout : TileLayout
        The texture sets, their UDIM tiles and where each lies in the atlas.
    file_uv : (V, 2) float64
        Each vertex's UV in the written files' own UV space (the file's UVs, or xatlas's in
        tile 1001 for re-unwrapped triangles).
    """

    mesh: TexturedMesh
    uvmap: UVMap
    source_vertex: np.ndarray
    unwrapped: str | None
    has_colour: bool
    source: MeshData
    layout: TileLayout | None = None
    file_uv: np.ndarray | None = None

    @property
    def texture_size(self) -> int:
        """Texels per tile side (the atlas is ``layout.grid`` tiles square)."""
        return self.layout.tile_size if self.layout is not None else self.uvmap.size

    def fill_gutters(self, texture) -> np.ndarray:
        """``texture`` (N, N, ...) with its gutters filled tile by tile (nothing crosses a tile)."""
        regions = None if self.layout is None or len(self.layout.blocks) == 1 else self.layout.regions()
        return fill_gutters(texture, self.uvmap.coverage, regions=regions)

    def file_positions(self, vertices) -> np.ndarray:
        """(n_file_vertices, 3) float64: positions given per vertex of :attr:`mesh` (V, 3)
        in the file's index space (first copy of each file vertex; NaN for a file vertex no
        face uses), e.g. for :func:`eri3d.io.meshfiles.write_like_source`."""
        v = np.asarray(vertices, dtype=np.float64)
        if v.shape != self.mesh.vertices.shape:
            raise InputError(f"vertices: shape {v.shape}; expected the mesh's {self.mesh.vertices.shape}")
        file_index = self.source.file_vertex[self.source_vertex]
        out = np.full((self.source.n_file_vertices, 3), np.nan)
        out[file_index[::-1]] = v[::-1]
        return out

    def corner_uv(self) -> np.ndarray:
        """(F, 3, 2) float64: the written files' UV of every corner of ``source.faces``."""
        return self.file_uv[self.mesh.faces]

    def unwrapped_faces(self) -> np.ndarray:
        """(F,) bool: triangles whose UVs xatlas made (their corner_uv differs from the file's)."""
        gone = np.array([g.unwrapped for g in self.layout.groups])
        return gone[np.array([b.set for b in self.layout.blocks])[self.layout.face_block]]

    def tile_textures(self, atlas) -> tuple:
        """An atlas texture (N, N, 3) as the written files' textures: one
        :class:`~eri3d.io.meshfiles.TextureSet` per texture set (its ``name`` the file-name
        label: "" for the main set, e.g. ``_M_ScleraLeft``), images per UDIM tile, or under
        ``ANY_TILE`` when the layout uses tile 1001 only (plain file names)."""
        layout = self.layout
        tiles = layout.split(np.asarray(atlas, dtype=np.float32))
        names = self.source.materials
        out = []
        for i, g in enumerate(layout.groups):
            images = {
                (b.tile if layout.udim else ANY_TILE): tiles[j] for j, b in enumerate(layout.blocks) if b.set == i
            }
            materials = tuple(names[m] for m in g.materials if m >= 0)
            if materials:
                out.append(TextureSet(materials, images, g.label))
            if -1 in g.materials:  # the triangles without a material: the same images
                out.append(TextureSet((), images, g.label))
        return tuple(out)

    def layout_summary(self) -> str:
        """A line for reports: the file's layout kept (and its UDIM tiles), or what xatlas redid."""
        layout = self.layout
        tiles = sorted({b.tile for b in layout.blocks if not layout.groups[b.set].unwrapped})
        kept = "the file's" + (f" (UDIM tiles {', '.join(map(str, tiles))})" if layout.udim else "")
        if self.unwrapped is None:
            return kept
        if all(g.unwrapped for g in layout.groups):
            return f"xatlas: {self.unwrapped}"
        return f"{kept}; xatlas for {self.unwrapped}"


def _position_groups(vertices: np.ndarray):
    """(unique positions (P, 3), position id of each vertex (V,), first vertex of each position (P,))."""
    unique, inverse = unique_rows(vertices, return_inverse=True)
    inverse = inverse.reshape(-1)
    first = np.empty(len(unique), np.int64)
    first[inverse[::-1]] = np.arange(len(vertices))[::-1]
    return unique, inverse, first


def _normals_per_position(data: MeshData, position_id: np.ndarray, n_positions: int) -> np.ndarray:
    """(P, 3) one unit normal per position: the file's normals averaged, else welded normals."""
    geometric = welded_normals(data.vertices, data.faces)
    given = geometric if data.normals is None else data.normals
    acc = np.zeros((n_positions, 3))
    np.add.at(acc, position_id, given)
    fallback = np.zeros((n_positions, 3))
    fallback[position_id] = geometric
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.where(length > 1e-12, acc / np.maximum(length, 1e-300), fallback)


def rebake_colour(data: MeshData, uvmap: UVMap, layout: TileLayout) -> tuple[np.ndarray, bool]:
    """The file's colour in the atlas of ``uvmap`` (same triangles, same order as the
    file's): (N, N, 3) float32 linear, gutters filled per tile, and whether the file had
    colour. A texel of a tile image as large as the atlas's tiles is copied exactly."""
    cov = uvmap.coverage
    f = uvmap.face_id[cov]
    out = np.ones(cov.shape + (3,), np.float32)
    images, face_image, face_tile = data.face_images()
    kd = data.material_colors
    plain = kd is None or np.all(kd == 1.0)
    if not images and data.vertex_colors is None and plain:
        return out, False
    if images or data.vertex_colors is not None:  # per-texel surface points (not for material colours alone)
        b = uvmap.bary[cov]
        corners = data.faces[f]  # (M, 3) the file's vertices of each texel's triangle
    values = np.ones((len(f), 3), np.float32)
    which = face_image[f]
    if not plain:  # a material's own colour where nothing else colours it
        mat = data.face_material[f]
        values[mat >= 0] = kd[mat[mat >= 0]]
    if data.vertex_colors is not None:
        vc = np.einsum("mk,mkc->mc", b, data.vertex_colors[corners].astype(np.float64))
        values[which < 0] = vc[which < 0]
    if images:
        rows, cols = np.nonzero(cov)
        s = layout.tile_size
        regions = layout.regions()[rows, cols]
        unwrapped = np.array([layout.groups[blk.set].unwrapped for blk in layout.blocks])
        origin = np.array([[blk.row, blk.col] for blk in layout.blocks])
        for i, img in enumerate(images):
            sel = np.flatnonzero(which == i)
            if len(sel) == 0:
                continue
            exact = (img.shape[:2] == (s, s)) & ~unwrapped[regions[sel]]
            if exact.any():  # the tile's own texel: no resampling
                e = sel[exact]
                values[e] = img[rows[e] - origin[regions[e], 0], cols[e] - origin[regions[e], 1]]
            rest = sel[~exact] if exact.any() else sel
            if len(rest):
                file_uv = np.einsum("mk,mkc->mc", b[rest], data.uv[corners[rest]]) - face_tile[f[rest]]
                values[rest] = sample_bilinear(img, file_uv, wrap="repeat")
    out[cov] = values
    regions = None if len(layout.blocks) == 1 else layout.regions()
    return fill_gutters(out, cov, regions=regions), True


def _texture_keys(data: MeshData) -> np.ndarray:
    """(M,) per material: the index of its texture set, -1 untextured; a texture of the
    legacy kind (``MeshData.texture`` for every face) makes every material one set."""
    keys = np.full(len(data.materials), -1, np.int64)
    if not data.textures and data.texture is not None:
        keys[:] = 0
    for i, s in enumerate(data.textures):
        for m in s.materials:
            keys[data.materials.index(m)] = i
    return keys


def _unwrap_reason(data: MeshData, layout: TileLayout) -> str | None:
    if not layout.problems:
        return None
    reasons = set(layout.problems.values())
    if all(g.unwrapped for g in layout.groups) and len(reasons) == 1:
        return reasons.pop()
    by_reason: dict = {}
    for m, why in layout.problems.items():
        by_reason.setdefault(why, []).append(data.materials[m] if m >= 0 else "(no material)")
    return "; ".join(f"{', '.join(mats)}: {why}" for why, mats in by_reason.items())


def prepare_user_mesh(data: MeshData, texture_size: int = 1024, *, unwrap: Unwrap = "auto") -> UserMesh:
    """Make a read mesh ready for texture-space ERIs (see the module docstring).

    Parameters
    ----------
    data : MeshData
        From :func:`eri3d.io.meshfiles.read_mesh`.
    texture_size : int
        Texels per side of each UV tile's texture (the working atlas holds one such block
        per tile of each texture set: :mod:`eri3d.texture.udim`).
    unwrap : {"auto", "always", "never"}
        "auto": a fresh xatlas atlas for the materials whose layout has a problem
        (:func:`eri3d.texture.udim.plan_tiles`); "always" for every triangle; "never"
        raises an InputError naming the problem instead.

    Returns
    -------
    UserMesh
    """
    if not isinstance(data, MeshData):
        raise InputError(f"data: expected a MeshData (eri3d.io.meshfiles.read_mesh), got {type(data).__name__}")
    if not isinstance(texture_size, (int, np.integer)) or not 8 <= texture_size <= MAX_SIZE:
        raise InputError(f"texture_size: {texture_size!r}; expected an integer in 8..{MAX_SIZE}")
    if unwrap not in ("auto", "always", "never"):
        raise InputError(f"unwrap: {unwrap!r}; expected 'auto', 'always' or 'never'")
    name = str(data.source) if data.source is not None else "mesh"
    size = int(texture_size)
    tri = data.vertices[data.faces]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    uv = None if unwrap == "always" else data.uv
    layout = plan_tiles(
        uv, data.faces, data.face_material, _texture_keys(data), size, names=data.materials, areas=areas
    )
    if unwrap == "always":
        layout = replace(layout, problems={m: "asked" for m in layout.problems})
    reason = _unwrap_reason(data, layout)
    if reason is not None and unwrap == "never":
        raise InputError(f"{name}: its UV layout cannot carry a texture-space ERI: {reason}")
    positions, position_id, _ = _position_groups(data.vertices)
    normals = _normals_per_position(data, position_id, len(positions))
    n_faces, n_blocks = len(data.faces), len(layout.blocks)
    corner_uv = np.zeros((n_faces, 3, 2)) if data.uv is None else data.uv[data.faces]
    corner_block = np.repeat(layout.face_block[:, None], 3, axis=1)
    key = data.faces * n_blocks + corner_block  # one vertex per (file vertex copy, block)
    redo = np.zeros(n_faces, bool)
    if layout.problems:
        redo = np.array([layout.groups[b.set].unwrapped for b in layout.blocks])[layout.face_block]
        sub = np.flatnonzero(redo)
        welded_ids, welded = np.unique(position_id[data.faces[sub]], return_inverse=True)
        vertex_of, new_faces, new_uv = fresh_atlas(positions[welded_ids], welded.reshape(-1, 3), size)
        corner_uv[sub] = new_uv[new_faces]
        key[sub] = len(data.vertices) * n_blocks + new_faces
    _, first, inverse = np.unique(key.reshape(-1), return_index=True, return_inverse=True)
    faces = inverse.reshape(-1, 3)
    source_vertex = data.faces.reshape(-1)[first]
    file_uv = corner_uv.reshape(-1, 2)[first]
    atlas_uv = layout.to_atlas(file_uv, corner_block.reshape(-1)[first])
    mesh = TexturedMesh(data.vertices[source_vertex], faces, atlas_uv, normals[position_id[source_vertex]])
    uvmap = uv_rasterize(mesh, layout.size)
    texture, has_colour = rebake_colour(data, uvmap, layout)
    return UserMesh(mesh.with_texture(texture), uvmap, source_vertex, reason, has_colour, data, layout, file_uv)
