"""Texture-space ERIs (the paper's Section 6): UV rasterisation, baked and projected ERIs,
gutters and island-aware filtering, and applying ERIs to textures."""

from .bake import TextureRatio, bake_irradiance, bake_ratio, lambert_irradiance, light_visibility, lights_are_white
from .filtering import filter_texture_ratio
from .gutters import fill_gutters, island_map, island_of_faces, mip_level
from .mapping import appearance_texture, apply_texture_ratio, detail_ratio
from .project import Projection, View, project_to_uv
from .rasterize import UVMap, uv_rasterize, uv_to_texel

__all__ = [
    "UVMap",
    "uv_rasterize",
    "uv_to_texel",
    "TextureRatio",
    "bake_ratio",
    "bake_irradiance",
    "lambert_irradiance",
    "lights_are_white",
    "light_visibility",
    "fill_gutters",
    "island_map",
    "island_of_faces",
    "mip_level",
    "filter_texture_ratio",
    "View",
    "Projection",
    "project_to_uv",
    "apply_texture_ratio",
    "appearance_texture",
    "detail_ratio",
]
