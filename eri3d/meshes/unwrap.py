"""A user's mesh in texture space: a UV layout without overlaps, and the mesh's colour in it.

Texture-space ERIs need every texel to show one surface point. A mesh read from a file
(:class:`eri3d.io.meshfiles.MeshData`) may have no UVs, UVs outside [0, 1] (tiling), or
charts laid over each other (mirrored halves, stacked copies). :func:`uv_overlap` finds
overlaps by rasterising the UV triangles with the package's one rasteriser
(:func:`eri3d.core.raster.coverage_count`) and counting texel centres that two triangles
contain strictly; more than :data:`OVERLAP_TOLERANCE` of the covered texels is an overlap.

:func:`prepare_user_mesh` then either keeps the file's layout or makes a fresh atlas with
xatlas (on the mesh welded by position, so xatlas chooses its own seams), and re-bakes the
mesh's colour into the layout with the UV rasteriser: for each texel of the new layout its
triangle and barycentrics are those of the same surface point in the file's triangle
(xatlas keeps the face order, which is checked), so its colour is the file's texture
sampled bilinearly at the file's UV there (wrapping, as glTF and OBJ do), or the file's
vertex colours interpolated there. Gutters are filled (:func:`eri3d.texture.fill_gutters`).

Normals: vertices that xatlas splits along its seams share a position, and every vertex
at one position gets one normal -- the file's normals at that position averaged (hard
edges in the file are smoothed), or :func:`eri3d.io.meshfiles.welded_normals` when the
file has none -- so the new seams cast no shading seams.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..core.raster import coverage_count
from ..errors import InputError
from ..geometry.mesh import TexturedMesh
from ..io.meshfiles import MeshData, welded_normals
from ..texture.gutters import fill_gutters
from ..texture.rasterize import MAX_SIZE, UVMap, uv_rasterize, uv_to_texel
from ._sampling import sample_bilinear

__all__ = ["UserMesh", "prepare_user_mesh", "uv_overlap", "layout_problem", "xatlas_atlas", "OVERLAP_TOLERANCE"]

OVERLAP_TOLERANCE = 1e-3
"""Fraction of covered texels that may be covered twice before a layout counts as overlapping."""

UV_SLACK = 1e-6
"""How far outside [0, 1] a UV may lie (rounding in files) before the layout counts as tiling."""

Unwrap = Literal["auto", "always", "never"]


def uv_overlap(uv, faces, size: int) -> float:
    """Fraction (0..1) of the texels covered by the UV triangles that two or more of them
    contain, in a ``size`` x ``size`` raster (0 for a layout without overlaps)."""
    xy = uv_to_texel(uv, int(size))
    counts = coverage_count(np.asarray(xy)[np.asarray(faces)], (size, size))
    covered = int(np.count_nonzero(counts))
    return 0.0 if covered == 0 else float(np.count_nonzero(counts >= 2)) / covered


def layout_problem(uv, faces, size: int) -> str | None:
    """Why a UV layout cannot carry a texture-space ERI, or None: no UVs, UVs outside
    [0, 1], or overlapping charts (:func:`uv_overlap` above :data:`OVERLAP_TOLERANCE`)."""
    if uv is None:
        return "no UVs"
    uv = np.asarray(uv, dtype=np.float64)
    used = uv[np.unique(np.asarray(faces))]
    if used.min() < -UV_SLACK or used.max() > 1 + UV_SLACK:
        return f"UVs outside [0, 1] (from {used.min():.3g} to {used.max():.3g}: a tiling layout)"
    overlap = uv_overlap(uv, faces, size)
    if overlap > OVERLAP_TOLERANCE:
        return f"overlapping UVs ({100 * overlap:.1f}% of the covered texels are covered twice)"
    return None


def xatlas_atlas(vertices, faces, size: int, *, padding: int | None = None):
    """A fresh UV atlas from xatlas for a ``size`` x ``size`` texture.

    Parameters
    ----------
    vertices : (V, 3) float, faces : (F, 3) int
        The mesh (welded or not; xatlas cuts seams where it chooses).
    padding : int, optional
        Texels between charts (default ``max(2, size // 256)``).

    Returns
    -------
    vertex_of : (V', 3) int64   the input vertex each output vertex copies.
    faces : (F, 3) int64        the same triangles in the same order, on output vertices.
    uv : (V', 2) float64        in [0, 1], u right, v up.
    """
    import xatlas

    v = np.ascontiguousarray(vertices, dtype=np.float32)
    f = np.ascontiguousarray(faces, dtype=np.uint32)
    atlas = xatlas.Atlas()
    atlas.add_mesh(v, f)
    pack = xatlas.PackOptions()
    pack.resolution = int(size)
    pack.padding = int(max(2, size // 256) if padding is None else padding)
    atlas.generate(xatlas.ChartOptions(), pack)
    vertex_of, new_faces, uv = atlas[0]
    vertex_of, new_faces = vertex_of.astype(np.int64), new_faces.astype(np.int64)
    if new_faces.shape != f.shape or not np.array_equal(vertex_of[new_faces], f.astype(np.int64)):
        raise InputError(
            f"mesh: xatlas changed the triangles ({len(f)} in, {len(new_faces)} out); "
            "remove degenerate and duplicate faces first"
        )
    return vertex_of, new_faces, uv.astype(np.float64)


@dataclass(frozen=True, eq=False)
class UserMesh:
    """A user's mesh ready for texture space.

    Attributes
    ----------
    mesh : TexturedMesh
        In the file's frame and units; a UV layout without overlaps; one normal per
        position; ``texture`` (N, N, 3) float32 linear, the file's colour re-baked
        (albedo 1 where the file had none), gutters filled.
    uvmap : UVMap
        The layout's UV raster at the texture's size.
    source_vertex : (V,) int64
        A vertex of the file (:attr:`source`) at the same position as each vertex.
    unwrapped : str or None
        Why xatlas made a fresh atlas (the file's layout problem, or "asked"), None when
        the file's layout was kept.
    has_colour : bool
        Whether the file had a texture or vertex colours.
    source : MeshData
    """

    mesh: TexturedMesh
    uvmap: UVMap
    source_vertex: np.ndarray
    unwrapped: str | None
    has_colour: bool
    source: MeshData


def _position_groups(vertices: np.ndarray):
    """(unique positions (P, 3), position id of each vertex (V,), first vertex of each position (P,))."""
    unique, inverse = np.unique(vertices, axis=0, return_inverse=True)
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


def _rebake(data: MeshData, uvmap: UVMap) -> tuple[np.ndarray, bool]:
    """The file's colour in the layout of ``uvmap`` (same triangles, same order as the
    file's): (N, N, 3) float32 linear, gutters filled, and whether the file had colour."""
    cov = uvmap.coverage
    f = uvmap.face_id[cov]
    b = uvmap.bary[cov]
    corners = data.faces[f]  # (M, 3) the file's vertices of each texel's triangle
    out = np.ones(cov.shape + (3,), np.float32)
    if data.texture is not None:
        old_uv = np.einsum("mk,mkc->mc", b, data.uv[corners])
        out[cov] = sample_bilinear(data.texture, old_uv, wrap="repeat")
    elif data.vertex_colors is not None:
        out[cov] = np.einsum("mk,mkc->mc", b, data.vertex_colors[corners].astype(np.float64))
    else:
        return out, False
    return fill_gutters(out, cov), True


def prepare_user_mesh(data: MeshData, texture_size: int = 1024, *, unwrap: Unwrap = "auto") -> UserMesh:
    """Make a read mesh ready for texture-space ERIs (see the module docstring).

    Parameters
    ----------
    data : MeshData
        From :func:`eri3d.io.meshfiles.read_mesh`.
    texture_size : int
        Size N of the (square) working texture.
    unwrap : {"auto", "always", "never"}
        "auto": a fresh xatlas atlas when the file's layout has a :func:`layout_problem`;
        "never" raises an InputError naming the problem instead.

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
    problem = "asked" if unwrap == "always" else layout_problem(data.uv, data.faces, int(texture_size))
    if problem is not None and unwrap == "never":
        raise InputError(f"{name}: its UV layout cannot carry a texture-space ERI: {problem}")
    positions, position_id, first = _position_groups(data.vertices)
    normals = _normals_per_position(data, position_id, len(positions))
    if problem is None:
        vertices, faces, uv, per_position = data.vertices, data.faces, data.uv, position_id
        source_vertex = np.arange(len(data.vertices), dtype=np.int64)
    else:
        per_position, faces, uv = xatlas_atlas(positions, position_id[data.faces], int(texture_size))
        vertices = positions[per_position]
        source_vertex = first[per_position]
    mesh = TexturedMesh(vertices, faces, uv, normals[per_position])
    uvmap = uv_rasterize(mesh, int(texture_size))
    texture, has_colour = _rebake(data, uvmap)
    return UserMesh(mesh.with_texture(texture), uvmap, source_vertex, problem, has_colour, data)
