"""Applying texture-space ERIs: Section 6's "apply ERIs to the texture image", two ways.

(a) **Appearance textures** (lighting baked in, as from a photo scan):
    ``texture_B = albedo_B x shading_B(neutral)``; ``texture_B' = R x texture_B`` with the
    ERI ``R = shading_A'/shading_A`` baked in UV (Eq. 10 per texel). Shown unlit on B's
    expression geometry. Its ground truth is ``albedo_B x shading_B'(expression, wrinkles)``.
(b) **Shaded models** (the renderer relights the mesh): the *detail* ERI
    ``R_detail = shading(A' with wrinkles) / shading(A' smooth blendshape)`` carries the
    creases that B's smooth expression geometry lacks, as a wrinkle map does:
    ``albedo_B' = R_detail x albedo_B``, rendered on B's smooth expression under the same
    lights. Its ground truth is the render of B' with its wrinkles.

Both are exact (to float rounding) when A and B have the same shape (Eq. 8 is then an
equality) and approximate otherwise, the error growing with the shape difference.
"""

from __future__ import annotations

import numpy as np

from ..core.ratio import apply_ratio
from ..errors import InputError
from ..geometry.mesh import TexturedMesh
from .bake import TextureRatio, bake_irradiance, bake_ratio
from .rasterize import UVMap

__all__ = ["apply_texture_ratio", "appearance_texture", "detail_ratio"]


def apply_texture_ratio(texture, eri: TextureRatio) -> np.ndarray:
    """``texture' = R x texture`` per texel (Eq. 10 in UV space): (N, N, 3) float32 linear.
    Invalid texels of the ERI hold 1 and so keep the texture's value."""
    tex = np.asarray(texture)
    if tex.shape[:2] != eri.valid.shape:
        raise InputError(f"texture: shape {tex.shape}; expected the ERI's texture size {eri.valid.shape}")
    return apply_ratio(tex, eri.ratio, mode="rgb" if eri.ratio.ndim == 3 else "single")


def appearance_texture(mesh: TexturedMesh, uvmap: UVMap, albedo, lights, ambient=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(N, N, 3) float32 linear texture with the lighting baked in: ``albedo x shading``
    per texel (what a photo scan of ``mesh`` under ``lights`` would carry; 0 in the gutter)."""
    alb = np.asarray(albedo, dtype=np.float32)
    if alb.shape != uvmap.face_id.shape + (3,):
        raise InputError(f"albedo: shape {alb.shape}; expected {uvmap.face_id.shape + (3,)} (the UV map's size)")
    return (alb * bake_irradiance(mesh, uvmap, lights, ambient)).astype(np.float32)


def detail_ratio(
    smooth: TexturedMesh,
    wrinkled: TexturedMesh,
    lights,
    uvmap: UVMap,
    *,
    ambient=(0.0, 0.0, 0.0),
    mode="auto",
    shadows: bool = False,
) -> TextureRatio:
    """Use (b)'s ERI: shading of the wrinkled expression over that of its smooth blendshape,
    per texel (both meshes of one topology)."""
    return bake_ratio(smooth, wrinkled, lights, uvmap, ambient=ambient, mode=mode, shadows=shadows)
