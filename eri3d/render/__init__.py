"""Rendering: the only sub-package that touches OpenGL (through pyrender, in
:mod:`eri3d.render.renderer`). Lights, scenes and the silhouette mask are plain data and
numpy, importable without a GL stack."""

from .lights import DirectionalLight, Light, PointLight
from .masks import interior_mask, pixel_footprint
from .renderer import PASSES, Renderer, RenderResult, linear_to_pbr, pbr_to_linear, shared_renderer
from .scene import DEFAULT_AMBIENT, DEFAULT_LIGHTS, Scene, default_scene, front_camera

__all__ = [
    "DirectionalLight",
    "PointLight",
    "Light",
    "Renderer",
    "RenderResult",
    "shared_renderer",
    "PASSES",
    "Scene",
    "default_scene",
    "front_camera",
    "DEFAULT_LIGHTS",
    "DEFAULT_AMBIENT",
    "interior_mask",
    "pixel_footprint",
    "pbr_to_linear",
    "linear_to_pbr",
]
