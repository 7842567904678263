"""Texture-space expression mapping on the built-in faces, end to end (``eri3d map3d``).

Person A's expression is carried onto person B through the shared UV layout: no feature
points and no 2D warp. Two uses (see :mod:`eri3d.texture.mapping`):

* ``"shaded"`` (default): B's smooth expression geometry with B's albedo times the detail
  ERI of A (its creases), for a renderer that lights the mesh;
* ``"appearance"``: B's texture with the lighting baked in, times the ERI of A, shown unlit
  on B's expression geometry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..faces.albedo import skin_albedo
from ..faces.model import FaceModel
from ..geometry.mesh import TexturedMesh
from ..render.scene import Scene
from .bake import TextureRatio, bake_irradiance, bake_ratio
from .gutters import fill_gutters
from .mapping import apply_texture_ratio, detail_ratio
from .rasterize import uv_rasterize

__all__ = ["TextureMappingResult", "map_builtin"]

Use = Literal["shaded", "appearance"]


@dataclass(frozen=True, eq=False)
class TextureMappingResult:
    """What :func:`map_builtin` returns.

    ``eri`` the applied ERI (texture space); ``texture`` (N, N, 3) float32 linear: B's new
    texture (albedo for "shaded", lit appearance for "appearance"), gutters filled;
    ``mesh`` B's expression mesh carrying it; ``geometry_only`` the same mesh with B's
    unchanged texture; ``truth`` B's true expression mesh (wrinkles, own albedo or lit
    texture); ``use`` which use; ``unlit`` whether the meshes are meant to be shown
    without lights (appearance textures).
    """

    eri: TextureRatio
    texture: np.ndarray
    mesh: TexturedMesh
    geometry_only: TexturedMesh
    truth: TexturedMesh
    use: str

    @property
    def unlit(self) -> bool:
        return self.use == "appearance"


def map_builtin(
    model: FaceModel,
    source: str,
    expression,
    target: str,
    scene: Scene,
    *,
    use: Use = "shaded",
    texture_size: int = 1024,
    subdivisions: int = 2,
    seed: int = 0,
) -> TextureMappingResult:
    """Map ``source``'s ``expression`` onto ``target`` in texture space.

    Parameters
    ----------
    model : FaceModel
    source, target : str
        Built-in identities (their own skin tones; albedo seeds ``seed`` and ``seed + 1``).
    expression : str or dict
        A preset name or ``{blendshape: weight}``.
    scene : Scene
        The lights the ERI is baked under (and B is shown under).
    use : {"shaded", "appearance"}
    texture_size, subdivisions : int
    """
    albedo_b = skin_albedo(model.identity_tone(target), seed=seed + 1, size=texture_size, model=model)
    a = model.mesh(source, "neutral", subdivisions=subdivisions)
    a_p = model.mesh(source, expression, subdivisions=subdivisions)
    b_truth = model.mesh(target, expression, subdivisions=subdivisions)
    uvmap = uv_rasterize(a, texture_size)
    if use == "shaded":
        a_smooth = model.mesh(source, expression, subdivisions=subdivisions, wrinkles=False)
        eri = detail_ratio(a_smooth, a_p, scene.lights, uvmap, ambient=scene.ambient)
        b_geo = model.mesh(target, expression, subdivisions=subdivisions, wrinkles=False)
        new = fill_gutters(apply_texture_ratio(albedo_b, eri), uvmap.coverage)
        return TextureMappingResult(
            eri, new, b_geo.with_texture(new), b_geo.with_texture(albedo_b), b_truth.with_texture(albedo_b), use
        )
    if use == "appearance":
        eri = bake_ratio(a, a_p, scene.lights, uvmap, ambient=scene.ambient)
        b = model.mesh(target, "neutral", subdivisions=subdivisions)
        tex_b = albedo_b * bake_irradiance(b, uvmap, scene.lights, scene.ambient)
        tex_truth = albedo_b * bake_irradiance(b_truth, uvmap, scene.lights, scene.ambient)
        new = fill_gutters(apply_texture_ratio(tex_b, eri), uvmap.coverage)
        cov = uvmap.coverage
        return TextureMappingResult(
            eri,
            new,
            b_truth.with_texture(new),
            b_truth.with_texture(fill_gutters(tex_b.astype(np.float32), cov)),
            b_truth.with_texture(fill_gutters(tex_truth.astype(np.float32), cov)),
            use,
        )
    from ..errors import InputError

    raise InputError(f"use: {use!r}; expected 'shaded' or 'appearance'")
