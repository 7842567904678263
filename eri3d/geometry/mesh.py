"""The textured triangle mesh handed from the face assets to the renderer and to UV-space code.

A :class:`TexturedMesh` is plain arrays, no GL state. Vertex ``i`` means the same point on
every face built from the same model (identities and expressions share topology), and
all such meshes share one UV layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.checks import check_triangles
from ..errors import InputError


@dataclass(frozen=True, eq=False)
class TexturedMesh:
    """Triangle mesh with per-vertex UVs and normals and an optional albedo texture.

    Attributes
    ----------
    vertices : (V, 3) float64
        Positions in metres (+Y up, the face looks along +Z).
    faces : (F, 3) int64
        Vertex indices, counter-clockwise seen from outside.
    uv : (V, 2) float64
        Texture coordinates, u right, v up, in [0, 1]. Vertices on UV seams are
        duplicated (same position, different uv).
    normals : (V, 3) float64
        Unit vertex normals used for shading. Seam duplicates must carry identical
        normals, so they are computed on the welded surface, not per UV chart.
    texture : (Ht, Wt, 3) float32 or None
        Linear-light albedo in [0, 1]; row 0 is v = 1 (top of the texture). ``None``
        means albedo 1 everywhere (a shading-only render).
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    normals: np.ndarray
    texture: np.ndarray | None = None

    def __post_init__(self):
        v, f = check_triangles(self.vertices, self.faces, "TexturedMesh")
        uv = np.ascontiguousarray(self.uv, dtype=np.float64)
        n = np.ascontiguousarray(self.normals, dtype=np.float64)
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise InputError(f"TexturedMesh.faces index outside [0, {len(v)})")
        if uv.shape != (len(v), 2):
            raise InputError(f"TexturedMesh.uv must be ({len(v)}, 2), got {uv.shape}")
        if n.shape != v.shape:
            raise InputError(f"TexturedMesh.normals must be {v.shape}, got {n.shape}")
        for name, arr in (("vertices", v), ("uv", uv), ("normals", n)):
            if not np.all(np.isfinite(arr)):
                raise InputError(f"TexturedMesh.{name} contains NaN or Inf")
        tex = self.texture
        if tex is not None:
            tex = np.ascontiguousarray(tex, dtype=np.float32)
            if tex.ndim != 3 or tex.shape[2] != 3:
                raise InputError(f"TexturedMesh.texture must be (H, W, 3), got {tex.shape}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "uv", uv)
        object.__setattr__(self, "normals", n)
        object.__setattr__(self, "texture", tex)

    def with_texture(self, texture) -> TexturedMesh:
        """Same geometry, another albedo texture (``None`` for albedo 1)."""
        return TexturedMesh(self.vertices, self.faces, self.uv, self.normals, texture)
