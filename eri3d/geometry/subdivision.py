"""Loop subdivision as sparse matrices, on a mesh whose UV seams duplicate vertices.

Loop's rules are linear in the vertex positions, so one level is a sparse matrix ``S``
with ``new_positions = S @ positions``; the face assets build ``S`` once and apply it to
every identity and expression. trimesh's ``subdivide_loop`` returns positions only, not
the matrix, and would treat UV-seam duplicates as open boundaries (creases at seams),
which is why this module exists.

A mesh is given as triangles on *split* vertices (one per position-and-UV pair) and a map
``weld`` from split vertex to *welded* vertex (one per surface point). Positions are
smoothed on the welded surface (Loop's interior and boundary rules); UVs are interpolated
linearly (edge midpoints) on the split mesh, so seams stay seams and do not crack.
Old split vertices keep their indices; new ones (one per split edge) follow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..core import _mesh_kernels
from ..core.rows import unique_rows


@dataclass(frozen=True)
class SubdividedTopology:
    """Topology after ``levels`` Loop subdivisions.

    Attributes
    ----------
    faces : (F, 3) int64   triangles on split vertices.
    weld : (N,) int64      welded vertex of each split vertex.
    uv_matrix : (N, N0) sparse   split UVs = ``uv_matrix @ uv0`` (linear).
    position_matrix : (W, W0) sparse   welded positions = ``position_matrix @ p0`` (Loop).
    """

    faces: np.ndarray
    weld: np.ndarray
    uv_matrix: sp.csr_matrix
    position_matrix: sp.csr_matrix


def _edges(faces: np.ndarray):
    """Unique sorted edges (E, 2) and, per face corner-edge (F, 3), the edge index."""
    e = np.sort(np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1), axis=2)
    unique, inverse = unique_rows(e.reshape(-1, 2), return_inverse=True)
    return unique, inverse.reshape(-1, 3)


def _loop_matrix(faces: np.ndarray, n: int) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """One Loop level on a welded triangle mesh: matrix (n + E, n), edges, face-edge ids."""
    edges, fe = _edges(faces)
    n_e = len(edges)
    # opposite vertex of every (face, edge) incidence
    opp = faces[:, [2, 0, 1]].ravel()
    inc_e = fe.ravel()
    count = np.bincount(inc_e, minlength=n_e)
    boundary = count == 1
    rows, cols, vals = [], [], []
    # edge points: 3/8 (a + b) + 1/8 (c + d); boundary: 1/2 (a + b)
    w_end = np.where(boundary, 0.5, 0.375)
    for k in (0, 1):
        rows.append(n + np.arange(n_e))
        cols.append(edges[:, k])
        vals.append(w_end)
    rows.append(n + inc_e)
    cols.append(opp)
    vals.append(np.where(boundary[inc_e], 0.0, 0.125))
    # vertex points
    is_bv = np.zeros(n, bool)
    is_bv[edges[boundary].ravel()] = True
    nb = np.r_[edges[:, 1], edges[:, 0]]
    ctr = np.r_[edges[:, 0], edges[:, 1]]
    valence = np.bincount(ctr, minlength=n).astype(float)
    beta = np.zeros(n)
    ok = valence > 0
    beta[ok] = (0.625 - (0.375 + 0.25 * np.cos(2 * np.pi / valence[ok])) ** 2) / valence[ok]
    both = np.r_[boundary, boundary]
    w_nb = np.where(is_bv[ctr], np.where(both, 0.125, 0.0), beta[ctr])
    rows.append(ctr)
    cols.append(nb)
    vals.append(w_nb)
    self_w = np.where(is_bv, 0.75, 1.0 - valence * beta)
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    vals.append(self_w)
    S = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n + n_e, n))
    return S, edges, fe


def _split_faces(faces: np.ndarray, fe: np.ndarray, n: int) -> np.ndarray:
    """The 4-to-1 split of each triangle, new edge vertex of edge e at index n + e."""
    a, b, c = faces.T
    ab, bc, ca = (n + fe).T
    return np.concatenate([np.c_[a, ab, ca], np.c_[ab, b, bc], np.c_[ca, bc, c], np.c_[ab, bc, ca]])


def loop_subdivide(faces: np.ndarray, weld: np.ndarray, levels: int) -> SubdividedTopology:
    """Loop-subdivide ``levels`` times; see the module docstring for the conventions.

    Parameters
    ----------
    faces : (F, 3) int  triangles on split vertices, counter-clockwise.
    weld : (N,) int     welded vertex id of each split vertex (0 .. W-1, all used).
    levels : int >= 0
    """
    faces = np.asarray(faces, np.int64)
    weld = np.asarray(weld, np.int64)
    n_split, n_weld = len(weld), int(weld.max()) + 1
    U = sp.identity(n_split, format="csr")
    P = sp.identity(n_weld, format="csr")
    for _ in range(levels):
        welded_faces = weld[faces]
        S, w_edges, _ = _loop_matrix(welded_faces, n_weld)
        s_edges, s_fe = _edges(faces)
        # UVs: old split vertices kept, split edges get their midpoint
        n_se = len(s_edges)
        M = sp.vstack(
            [
                sp.identity(n_split, format="csr"),
                sp.csr_matrix(
                    (np.full(2 * n_se, 0.5), (np.r_[np.arange(n_se), np.arange(n_se)], s_edges.T.ravel())),
                    shape=(n_se, n_split),
                ),
            ]
        ).tocsr()
        # the welded edge of each split edge
        w_of_s = np.sort(weld[s_edges], axis=1)
        w_edge_id = np.searchsorted(w_edges[:, 0] * n_weld + w_edges[:, 1], w_of_s[:, 0] * n_weld + w_of_s[:, 1])
        faces = _split_faces(faces, s_fe, n_split)
        weld = np.r_[weld, n_weld + w_edge_id]
        U, P = (M @ U).tocsr(), (S @ P).tocsr()
        n_split, n_weld = len(weld), n_weld + len(w_edges)
    return SubdividedTopology(faces, weld, U, P)


def vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (V, 3) float64 of a (welded) triangle mesh: the
    sum of the (unnormalised) normals of the faces at each vertex, made unit length.
    One compiled pass (:mod:`eri3d.core._mesh_kernels`)."""
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if f.size and (f.min() < 0 or f.max() >= len(pos)):
        raise ValueError(f"faces: vertex indices outside 0..{len(pos) - 1}")
    out = np.zeros_like(pos)
    _mesh_kernels.vertex_normals(pos, f.reshape(-1, 3), out)
    return out
