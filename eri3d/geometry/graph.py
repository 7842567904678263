"""Graphs of triangle meshes: vertex adjacency, connected pieces, boundaries, smoothing.

One place for the sparse matrices every mesh algorithm of the package builds (UV
islands, the pieces of a head, normal smoothing, the non-rigid fit's stiffness term).
All functions take ``faces`` (F, 3) int vertex indices and return scipy sparse matrices
or numpy arrays; nothing here knows about positions unless given them.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..core.rows import unique_rows

__all__ = [
    "edges",
    "edge_counts",
    "edge_adjacency",
    "adjacency",
    "components",
    "face_components",
    "boundary_edges",
    "boundary_vertices",
    "weld_by_position",
    "smooth_vertex_values",
]


def edges(faces) -> np.ndarray:
    """(E, 2) int64 unique undirected edges of the triangles, each as (low, high)."""
    unique, _ = _edge_keys(faces)
    return unique


def edge_counts(faces) -> tuple[np.ndarray, np.ndarray]:
    """:func:`edges` and how many triangle sides each edge is (E,) int64 (1: an open
    border, 2: between two triangles, more: non-manifold)."""
    return _edge_keys(faces)


def _edge_keys(faces) -> tuple[np.ndarray, np.ndarray]:
    """The unique undirected edges (E, 2) int64 (low, high) in lexicographic order and how
    many triangle sides each is, through one int64 key per edge (a 1-D sort, several times
    faster than ``np.unique(..., axis=0)`` on the rows; the same result)."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if f.size == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    a = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    b = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    low, high = np.minimum(a, b), np.maximum(a, b)
    n = np.int64(high.max()) + 1
    keys, count = np.unique(low * n + high, return_counts=True)
    return np.stack([keys // n, keys % n], axis=1), count


def edge_adjacency(pairs, n_vertices: int) -> sp.csr_matrix:
    """(V, V) symmetric vertex adjacency (csr, float64) of the undirected edges ``pairs``
    (E, 2) int: 1 for each edge given once (a pair given twice counts twice)."""
    e = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    rows, cols = np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]]
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(int(n_vertices), int(n_vertices)))


def adjacency(faces, n_vertices: int) -> sp.csr_matrix:
    """(V, V) symmetric 0/1 vertex adjacency (csr, float64) through the triangles' edges."""
    return edge_adjacency(edges(faces), n_vertices)


def components(faces, n_vertices: int, *, join=None) -> np.ndarray:
    """(V,) int64 connected-piece label of each vertex.

    ``join`` (V,) int, optional: vertices with one ``join`` value are one node (e.g. the
    same file vertex, or the same position), so UV-seam copies do not cut a piece. A
    vertex no triangle uses is a piece of its own.
    """
    f = np.asarray(faces, dtype=np.int64)
    ids = np.arange(int(n_vertices)) if join is None else np.unique(np.asarray(join), return_inverse=True)[1]
    ids = ids.reshape(-1)
    n = int(ids.max()) + 1 if len(ids) else 0
    g = ids[f]
    rows, cols = np.r_[g[:, 0], g[:, 1]], np.r_[g[:, 1], g[:, 2]]
    _, label = connected_components(sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)), directed=False)
    return label[ids].astype(np.int64)


def face_components(faces) -> np.ndarray:
    """(F,) int64 connected-piece label of each triangle through shared vertex indices."""
    f = np.asarray(faces, dtype=np.int64)
    n = int(f.max()) + 1 if f.size else 0
    return components(f, n)[f[:, 0]]


def boundary_edges(faces) -> np.ndarray:
    """(B, 2) int64 edges used by exactly one triangle (the mesh's open borders)."""
    unique, count = _edge_keys(faces)
    return unique[count == 1]


def boundary_vertices(faces, n_vertices: int) -> np.ndarray:
    """(V,) bool: the vertex lies on an open border (an edge of one triangle)."""
    out = np.zeros(int(n_vertices), bool)
    out[boundary_edges(faces).reshape(-1)] = True
    return out


def weld_by_position(vertices) -> np.ndarray:
    """(V,) int64 one id per distinct position (exact float equality)."""
    _, ids = unique_rows(np.asarray(vertices), return_inverse=True)
    return ids.reshape(-1).astype(np.int64)


def smooth_vertex_values(values, faces, steps: int, *, join=None) -> np.ndarray:
    """``values`` (V, C) averaged ``steps`` times over each vertex and its neighbours
    (uniform weights; vertices with one ``join`` id are one node). Float64, same shape."""
    v = np.asarray(values, dtype=np.float64)
    ids = np.arange(len(v)) if join is None else np.unique(np.asarray(join), return_inverse=True)[1].reshape(-1)
    n = int(ids.max()) + 1
    a = adjacency(ids[np.asarray(faces, dtype=np.int64)], n) + sp.identity(n, format="csr")
    a = sp.diags(1.0 / np.asarray(a.sum(axis=1)).ravel()) @ a
    node = np.zeros((n,) + v.shape[1:])
    np.add.at(node, ids, v)
    node /= np.bincount(ids, minlength=n).reshape((n,) + (1,) * (v.ndim - 1))
    for _ in range(int(steps)):
        node = a @ node
    return node[ids]
