"""Compiled per-vertex sums over triangles (numba, cached on disk), for
:func:`eri3d.geometry.subdivision.vertex_normals`.

The arithmetic is the numpy version's, operation for operation (face normal ``(p1 - p0)
x (p2 - p0)`` component by component, the corner sums taken corner by corner in face
order and added to zero in that order, ``sqrt(x^2 + y^2 + z^2)``), so the result is the
same to the bit; it only skips the dozen temporaries of size (F, 3).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def vertex_normals(positions, faces, out):  # pragma: no cover - compiled
    """Area-weighted unit vertex normals of ``positions`` (V, 3) float64 over ``faces``
    (F, 3) int64 into ``out`` (V, 3) float64 zeros (zero normals stay zero)."""
    nf = faces.shape[0]
    nv = positions.shape[0]
    fn = np.empty((nf, 3))
    for f in range(nf):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        a0 = positions[i1, 0] - positions[i0, 0]
        a1 = positions[i1, 1] - positions[i0, 1]
        a2 = positions[i1, 2] - positions[i0, 2]
        b0 = positions[i2, 0] - positions[i0, 0]
        b1 = positions[i2, 1] - positions[i0, 1]
        b2 = positions[i2, 2] - positions[i0, 2]
        fn[f, 0] = a1 * b2 - a2 * b1
        fn[f, 1] = a2 * b0 - a0 * b2
        fn[f, 2] = a0 * b1 - a1 * b0
    acc = np.empty((nv, 3))
    for k in range(3):  # numpy: n += bincount(faces[:, k], fn[:, j]) for each corner k
        acc[:] = 0.0
        for f in range(nf):
            v = faces[f, k]
            for j in range(3):
                acc[v, j] += fn[f, j]
        for v in range(nv):
            for j in range(3):
                out[v, j] += acc[v, j]
    for v in range(nv):
        x, y, z = out[v, 0], out[v, 1], out[v, 2]
        s = np.sqrt(x * x + y * y + z * z)
        if s > 0:
            out[v, 0], out[v, 1], out[v, 2] = x / s, y / s, z / s
