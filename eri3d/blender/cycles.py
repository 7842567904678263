"""Blender's Cycles as a second independent renderer: a ``.blend`` of
:func:`eri3d.blender.build.write_wrinkle_blend`, its shape keys set to some weights,
rendered under an eri3d :class:`~eri3d.render.scene.Scene` (issue 19, item 2).

:func:`render_blend` opens the file, sets every shape key (the drivers set the wrinkle
maps' weights from them), replaces the camera, lamps and world by the scene's
(:func:`eri3d.blender.build.apply_scene`, units in :mod:`eri3d.blender.convert`) and
renders on the CPU:

* direct light only (``max_bounces`` 0): the diffuse BSDF of the ``Skin`` material lit by
  the delta lamps and the world, as eri3d's exact Lambert model;
* a box pixel filter one pixel wide: each pixel is the average over its square, as eri3d's
  ``supersample`` renders; no denoising, no adaptive sampling, no light threshold, no
  clamping (every sample counts, unbiased);
* ``shadows=False``: the lamps cast no shadows and the head is invisible to shadow and
  diffuse rays, so the world lights it unoccluded (eri3d's constant ambient term);
  ``shadows=True``: Cycles' own shadows and ambient occlusion;
* ``per_light=True`` (default): each lamp and the world are rendered alone and the images
  summed (light is additive), which removes Cycles' choice of one lamp per sample, the
  main source of noise with several lamps; the sub-pixel positions follow the same seed
  in every pass;
* ``maps=False``: the ``ERI Wrinkle Maps`` group node muted (its ``Albedo`` passes
  through): the same head without the creases;
* ``filter_width``: the box filter's width in pixels; 0.01 puts every sample within 0.005
  px of the pixel centre, where eri3d's single-sample passes are.

The result is Cycles' float32 linear radiance read from an OpenEXR file, row 0 at the top.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..render.scene import Scene
from ._bpy import bpy_module, quiet
from .build import GROUP_NODE, MATERIAL_NAME, OBJECT_NAME, apply_scene

__all__ = ["CyclesRender", "render_blend", "set_weights"]


@dataclass
class CyclesRender:
    """``color`` (H, W, 3) float32 linear radiance (eri3d's ``rho E``), ``alpha`` (H, W)
    float32 coverage of the pixel by the head, both row 0 at the top; ``seconds`` of
    rendering (all passes); ``samples`` per pixel and the number of ``passes``."""

    color: np.ndarray
    alpha: np.ndarray
    seconds: float
    samples: int
    passes: int


def set_weights(bpy, weights: Mapping[str, float], *, obj_name: str = OBJECT_NAME) -> None:
    """Set every shape key of the head: ``weights`` (name -> value in [0, 1]), 0 for the rest."""
    obj = bpy.data.objects.get(obj_name)
    if obj is None or obj.data.shape_keys is None:
        raise InputError(f"blend: no object {obj_name!r} with shape keys; expected a file of write_wrinkle_blend")
    blocks = obj.data.shape_keys.key_blocks
    unknown = [k for k in weights if k not in blocks]
    if unknown:
        raise InputError(f"weights: {unknown[0]!r} is not a shape key of {obj_name!r}")
    for kb in blocks[1:]:
        w = float(weights.get(kb.name, 0.0))
        if not 0.0 <= w <= 1.0:
            raise InputError(f"weights: {kb.name}={w}; expected a value in [0, 1]")
        kb.value = w


def _cycles(bsc, samples: int, seed: int, threads: int, filter_width: float = 1.0) -> None:
    bsc.render.engine = "CYCLES"
    c = bsc.cycles
    c.device = "CPU"
    c.samples = int(samples)
    c.seed, c.use_animated_seed = int(seed), False
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.max_bounces = 0
    c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = c.volume_bounces = c.transparent_max_bounces = 0
    c.caustics_reflective = c.caustics_refractive = False
    c.light_sampling_threshold = 0.0
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    c.pixel_filter_type, c.filter_width = "BOX", float(filter_width)
    c.use_light_tree = False
    r = bsc.render
    r.film_transparent = True
    r.threads_mode, r.threads = ("FIXED", threads) if threads else ("AUTO", 1)
    bsc.view_settings.view_transform = "Standard"
    bsc.view_settings.look = "None"
    bsc.view_settings.exposure, bsc.view_settings.gamma = 0.0, 1.0
    f = r.image_settings
    f.file_format, f.color_mode, f.color_depth, f.exr_codec = "OPEN_EXR", "RGBA", "32", "ZIP"


def _render_exr(bpy, folder: Path, name: str) -> np.ndarray:
    bsc = bpy.context.scene
    path = folder / f"{name}.exr"
    bsc.render.filepath = str(path)
    with quiet():
        bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(path))
    img.colorspace_settings.name = "Non-Color"  # the file's values as they are (scene linear)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    os.remove(path)
    return px.reshape(h, w, 4)[::-1]


def render_blend(
    path,
    weights: Mapping[str, float],
    scene: Scene,
    *,
    samples: int = 64,
    seed: int = 0,
    shadows: bool = False,
    maps: bool = True,
    per_light: bool = True,
    threads: int = 0,
    filter_width: float = 1.0,
) -> CyclesRender:
    """Render the ``.blend`` at ``path`` in Cycles at ``weights`` under ``scene`` (module
    docstring). ``threads`` 0: Blender's choice (all cores). Replaces the ``bpy`` session."""
    bpy = bpy_module()
    path = Path(path)
    if not path.is_file():
        raise InputError(f"blend: {path}: no such file")
    if not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(f"samples: {samples!r}; expected a positive integer")
    with quiet():
        bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    bsc = bpy.context.scene
    set_weights(bpy, weights)
    head = bpy.data.objects[OBJECT_NAME]
    mat = bpy.data.materials.get(MATERIAL_NAME)
    if mat is None or GROUP_NODE not in mat.node_tree.nodes:
        raise InputError(f"blend: {path}: no material {MATERIAL_NAME!r} with a {GROUP_NODE!r} node")
    mat.node_tree.nodes[GROUP_NODE].mute = not maps
    head.visible_shadow = head.visible_diffuse = bool(shadows)
    if not 0.01 <= filter_width <= 1.5:
        raise InputError(f"filter_width: {filter_width!r}; expected 0.01 to 1.5 pixels")
    _cycles(bsc, samples, seed, threads, filter_width)
    if per_light:
        parts = [replace(scene, lights=(light,), ambient=(0.0, 0.0, 0.0)) for light in scene.lights]
        if any(scene.ambient):
            parts.append(replace(scene, lights=()))
    else:
        parts = [scene]
    total = None
    seconds = 0.0
    with tempfile.TemporaryDirectory(prefix="eri3d-cycles-") as tmp:
        for k, part in enumerate(parts):
            apply_scene(bpy, part)
            for obj in bsc.objects:
                if obj.type == "LIGHT":
                    obj.data.use_shadow = bool(shadows)
            t = time.perf_counter()
            px = _render_exr(bpy, Path(tmp), f"pass{k}")
            seconds += time.perf_counter() - t
            total = px if total is None else total + px * np.array([1, 1, 1, 0], np.float32)
    return CyclesRender(
        np.ascontiguousarray(total[..., :3]), np.ascontiguousarray(total[..., 3]), seconds, int(samples), len(parts)
    )
