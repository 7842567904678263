"""UV rasterisation: what each texel of an N x N texture shows on a mesh.

For every texel centre the mesh triangle that covers it in UV space, its barycentric
coordinates there, and from them any per-vertex attribute interpolated (world position,
shading normal). This is the correspondence the texture-space pipeline lives on: on the
built-in faces vertex ``i`` and UV ``(u, v)`` mean the same surface point on every
identity and expression, so texel ``(row, col)`` does too -- no 2D warp is needed.

Texel centres follow the package convention: texel ``(row, col)`` sits at
``u = (col + 0.5) / W``, ``v = 1 - (row + 0.5) / H`` (row 0 is v = 1). The covering rule is
the package's one rasteriser's (:mod:`eri3d.core.raster`): a centre on an edge shared by
two triangles goes to the lower triangle index; a centre on an island's outer edge (within
scipy's barycentric tolerance) is covered; every other centre outside all triangles is
uncovered and belongs to the gutter (:mod:`eri3d.texture.gutters`). Interpolation is exact
at texel centres: linear in the barycentrics, in float64.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..core.raster import RASTER_BYTES_PER_PIXEL, barycentrics_of, interpolate, rasterize_labels
from ..errors import InputError
from ..geometry.mesh import TexturedMesh

__all__ = ["UVMap", "uv_rasterize", "uv_to_texel"]

MAX_SIZE = 8192


def uv_to_texel(uv, size: int) -> np.ndarray:
    """(N, 2) ``(x, y)`` texel coordinates (centres at integers) of ``uv`` (N, 2) in a
    ``size`` x ``size`` texture: ``x = u W - 0.5``, ``y = (1 - v) H - 0.5``."""
    uv = np.asarray(uv, dtype=np.float64)
    return np.c_[uv[..., 0] * size - 0.5, (1.0 - uv[..., 1]) * size - 0.5]


@dataclass(frozen=True, eq=False)
class UVMap:
    """The UV raster of one topology and UV layout.

    Attributes
    ----------
    faces : (F, 3) int64
        The mesh's triangles (vertex indices).
    face_id : (N, N) int32
        Triangle covering each texel centre, -1 in the gutter.
    origin, inverse : (F, 2) and (F, 4) float64
        Each triangle's barycentric transform in texel coordinates
        (:func:`eri3d.core.raster.barycentric_transforms`): kernels that take them compute
        a texel's barycentrics where they need them, without the (N, N, 3) array.
    bary : (N, N, 3) float64
        Barycentric coordinates of each texel centre in that triangle (0 in the gutter);
        made on first use (400 MB at 4096^2) and kept.
    """

    faces: np.ndarray
    face_id: np.ndarray
    origin: np.ndarray
    inverse: np.ndarray

    @cached_property
    def bary(self) -> np.ndarray:
        return barycentrics_of(self.face_id, self.origin, self.inverse)

    @property
    def size(self) -> int:
        return self.face_id.shape[0]

    @property
    def coverage(self) -> np.ndarray:
        """(N, N) bool: texels some triangle covers."""
        return self.face_id >= 0

    def interpolate(self, attribute) -> np.ndarray:
        """A per-vertex attribute (V, C) interpolated at every texel: (N, N, C) float64,
        0 in the gutter. Exact (barycentric, float64) at texel centres."""
        attr = np.asarray(attribute, dtype=np.float64)
        if attr.ndim != 2 or attr.shape[0] <= int(self.faces.max()):
            raise InputError(f"attribute: shape {attr.shape}; expected (V, C) with V > {int(self.faces.max())}")
        return interpolate(self.face_id, self.bary, self.faces, attr)

    def positions(self, mesh: TexturedMesh) -> np.ndarray:
        """(N, N, 3) float64 world positions (metres) of ``mesh`` at each texel."""
        self._check(mesh)
        return self.interpolate(mesh.vertices)

    def normals(self, mesh: TexturedMesh) -> np.ndarray:
        """(N, N, 3) float64 unit shading normals of ``mesh`` at each texel (the vertex
        normals interpolated and renormalised, as the renderer's fragment shader does)."""
        self._check(mesh)
        return interpolate(self.face_id, self.bary, self.faces, mesh.normals, normalize=True)

    def _check(self, mesh: TexturedMesh) -> None:
        if mesh.faces.shape != self.faces.shape or not np.array_equal(mesh.faces, self.faces):
            raise InputError("mesh: its triangles differ from this UVMap's; rasterise its own UV layout")


def uv_rasterize(mesh: TexturedMesh, size: int) -> UVMap:
    """Rasterise ``mesh``'s UV layout into a ``size`` x ``size`` texture (see the module
    docstring for the rule). Depends only on the faces and UVs, so one UVMap serves every
    identity and expression of the built-in faces."""
    if not isinstance(mesh, TexturedMesh):
        raise InputError(f"mesh: expected an eri3d TexturedMesh, got {type(mesh).__name__}")
    if not isinstance(size, (int, np.integer)) or not 8 <= size <= MAX_SIZE:
        raise InputError(f"size: {size!r}; expected an integer texture size in 8..{MAX_SIZE}")
    xy = uv_to_texel(mesh.uv, int(size))
    face_id, origin, inverse = rasterize_labels(xy[mesh.faces], (size, size), bytes_per_pixel=RASTER_BYTES_PER_PIXEL)
    return UVMap(mesh.faces, face_id, origin, inverse)
