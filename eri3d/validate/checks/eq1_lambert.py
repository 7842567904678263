"""Eq. 1 / Eq. 4: the exact Lambert render equals the closed form on analytic scenes.

Equation: ``I = rho * (ambient + sum_i I_i c_i max(n . l_i, 0) [/ d_i^2])``.

Experiments (:func:`analytic_scenes`): a tilted plane under one white light, under three
coloured directional lights and ambient, under two point lights close by (inverse-square
falloff), and a sphere under coloured directional and point lights with ambient; each
rendered and compared with :func:`eri3d.validate.analytic.closed_form_lambert`, silhouette
pixels excluded.

Criteria: max |render - closed form| / peak over the scenes <= :data:`~.base.SHADER_RTOL`.
Plots: none. Hook: ``render(mesh, scene, albedo=True)``.
"""

from __future__ import annotations

import numpy as np

from ...geometry.camera import Camera, look_at
from ...render.lights import DirectionalLight, PointLight
from ...render.scene import Scene
from .. import analytic
from .base import (
    SHADER_RTOL,
    CheckResult,
    Criterion,
)
from .context import (
    Context,
    RenderFn,
)
from .measure import (
    summary_stats,
)


def analytic_scenes(size: int):
    """(camera, [(label, AnalyticScene, lights, ambient)]): a tilted plane under one white
    light, under three coloured directional lights and ambient, under two coloured point
    lights close by (strong inverse-square falloff across the plane), and a sphere under
    coloured directional and point lights with ambient."""
    cam = Camera(size, size - size // 8, pose=look_at((0.6, 0.4, 2.4), (0.02, -0.03, 0.0)), yfov=0.8)
    plane, sphere = analytic.tilted_plane(cam), analytic.radial_sphere(cam)
    warm, cool, green = (1.0, 0.8, 0.6), (0.2, 0.4, 1.0), (0.5, 1.0, 0.3)
    directional = [
        DirectionalLight((-0.3, -0.2, -1.0), color=warm, intensity=1.2),
        DirectionalLight((0.8, 0.1, -0.5), color=cool, intensity=0.6),
        DirectionalLight((0.1, -0.9, -0.3), color=green, intensity=0.4),
    ]
    points = [
        PointLight((0.3, 0.5, 0.45), color=(0.9, 1.0, 0.3), intensity=0.25),
        PointLight((-0.6, -0.3, 0.35), color=(0.3, 0.2, 0.9), intensity=0.2),
    ]
    return cam, [
        ("plane, one white light", plane, [DirectionalLight((0.2, -0.3, -1.0))], (0.0, 0.0, 0.0)),
        ("plane, 3 coloured lights + ambient", plane, directional, (0.05, 0.02, 0.1)),
        ("plane, 2 point lights (falloff)", plane, points, (0.0, 0.0, 0.0)),
        ("sphere, coloured + point lights", sphere, directional[:2] + points, (0.05, 0.02, 0.1)),
    ]


def check_lambert_analytic(ctx: Context, *, render: RenderFn | None = None) -> CheckResult:
    """Eq. 1 / Eq. 4: the exact Lambert render equals the closed form on analytic scenes."""
    res = CheckResult(
        "eq1_lambert",
        "Eq. 1/4: exact Lambert on analytic scenes",
        "I = rho * (ambient + sum_i I_i c_i max(n . l_i, 0) [/ d_i^2])",
    )
    cam, scenes = analytic_scenes(ctx.settings.size)
    if render is None:

        def render(mesh, scene, albedo=True):
            return ctx.renderer.render(mesh, scene.camera, scene.lights, ambient=scene.ambient, albedo=albedo).color

    worst, per = 0.0, {}
    for label, an, lights, ambient in scenes:
        scene = Scene(cam, lights=tuple(lights), ambient=ambient)
        img = render(an.mesh, scene)
        mask = ctx.renderer.render(an.mesh, cam).mask & an.hit
        ref = analytic.closed_form_lambert(an, lights, ambient)
        err = (np.abs(img - ref).max(axis=-1) / ref.max())[mask]
        per[label] = {"pixels": int(mask.sum()), **summary_stats(err)}
        worst = max(worst, float(err.max()))
    res.figures["scenes"] = per
    res.criteria.append(
        Criterion(
            f"max |render - closed form| / peak, {len(scenes)} scenes",
            worst,
            "<=",
            SHADER_RTOL,
            "float32: the rasteriser interpolates position and normal in float32 (~1e-6 of a triangle) and the "
            "shader sums Eq. 1 in float32; silhouette pixels excluded (render mask)",
        )
    )
    return res
