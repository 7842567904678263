"""Pose (Figure 13): the mapping's error grows with the pose difference between A and B;
baked again under B's pose, the texture-space ERI stays exact.

Equation: ``B' = R_A B`` with B = A turned by a yaw (lights and camera fixed).

Experiments, per ``Settings.yaws`` yaw, the first expression: image space, Steps 2-5
(:data:`~.measure.MAPPING`) on the renders against the rendered truth, and geometry alone;
texture space, the appearance textures of the turned head times R_A baked at yaw 0, the ERI
re-baked under B's pose (Section 7), and geometry alone.

Criteria: texture space at yaw 0 and re-baked at every yaw exact (<= :data:`~.base.TEXTURE_RTOL`);
the error of R_A baked at yaw 0 rises with yaw (rank correlation >= 0.9); the image ERI's gain
over geometry alone falls with yaw (rank correlation <= -0.9); the image error at the last yaw
above yaw 0's; info: the image error's rank correlation. Plots: ``fig13_pose``.
Hooks: ``ratio`` (the baked ERIs), ``irradiance`` (B's and the truth's appearance textures),
``mapping(a, a', b, points_a, points_a', points_b)`` (Steps 2-5).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...core.ratio import DARK_THRESHOLD
from ...image.mapping import map_expression
from ...texture.bake import bake_irradiance
from .base import (
    TEXTURE_RTOL,
    CheckResult,
    Criterion,
    Info,
    Plot,
)
from .context import (
    Context,
    IrradianceFn,
    RatioFn,
    default_ratio,
)
from .measure import (
    MAPPING,
    feature_points,
    rotated_y,
    spearman,
)


def check_pose(
    ctx: Context,
    *,
    ratio: RatioFn | None = None,
    irradiance: IrradianceFn | None = None,
    mapping: Callable | None = None,
) -> CheckResult:
    """Figure 13: the mapping's error grows with the pose difference between A and B; baked
    again under B's pose, the texture-space ERI stays exact. Hooks: ``ratio`` (the baked
    ERIs), ``irradiance`` (B's and the truth's appearance textures), ``mapping`` (Steps 2-5,
    ``mapping(a, a', b, points_a, points_a', points_b)`` -> :class:`MappingResult`)."""
    from ..groundtruth import Person

    res = CheckResult(
        "fig13_pose",
        "Pose (Figure 13): error vs yaw difference",
        "B' = R_A B with B turned by yaw relative to A (lights and camera fixed)",
    )
    ratio = ratio or default_ratio
    irradiance = irradiance or bake_irradiance
    mapping = mapping or (lambda *args: map_expression(*args, **MAPPING))
    s = ctx.settings
    studio = ctx.studio
    person = Person(s.person_a)
    albedo = studio.albedo(person)
    expr = s.expressions[0]
    lights, ambient = ctx.scene.lights, ctx.scene.ambient
    a, ap = studio.mesh(person, "neutral"), studio.mesh(person, expr)
    r_a = np.asarray(ratio(a, ap, lights, ctx.uvmap, ambient), np.float64)
    r_a = r_a if r_a.ndim == 3 else r_a[..., None]
    shot_a, shot_ap = studio.shoot(person, "neutral"), studio.shoot(person, expr)
    reg_tex = ctx.region_texels(expr)
    lines = ("image ERI", "image geometry only", "texture ERI baked under A's pose")
    lines += ("texture ERI re-baked under B's pose", "texture geometry only")
    out = {k: [] for k in lines}
    rebaked_max = []  # per yaw: max relative error of the re-baked ERI over the region's texels
    for yaw in s.yaws:
        b, bp = rotated_y(a, yaw), rotated_y(ap, yaw)
        shot_b = studio.shoot(person, "neutral", mesh=b)
        truth = studio.shoot(person, expr, mesh=bp, region_expression=expr)
        pts = feature_points(shot_a, shot_ap, shot_b)
        m = mapping(shot_a.linear, shot_ap.linear, shot_b.linear, *pts)
        reg = truth.region & truth.mask & shot_b.mask
        mean_t = truth.linear[reg].mean()
        out["image ERI"].append(float(np.abs(m.b_prime - truth.linear)[reg].mean() / mean_t))
        out["image geometry only"].append(float(np.abs(m.b_geometric - truth.linear)[reg].mean() / mean_t))
        # texture space: appearance textures of the turned head, R_A baked at yaw 0
        tex_b = (albedo * irradiance(b, ctx.uvmap, lights, ambient)).astype(np.float32)
        tex_t = (albedo * irradiance(bp, ctx.uvmap, lights, ambient)).astype(np.float32)
        est = (r_a * tex_b).astype(np.float32)
        mt = reg_tex & (tex_b >= DARK_THRESHOLD).all(-1)
        mean_tt = tex_t[mt].mean()
        out["texture ERI baked under A's pose"].append(float(np.abs(est - tex_t)[mt].mean() / mean_tt))
        out["texture geometry only"].append(float(np.abs(tex_b - tex_t)[mt].mean() / mean_tt))
        # texture space's claim: the ERI baked again under B's pose and lights (Section 7's re-bake)
        r_b = np.asarray(ratio(b, bp, lights, ctx.uvmap, ambient), np.float64)
        r_b = r_b if r_b.ndim == 3 else r_b[..., None]
        rebaked = (r_b * tex_b).astype(np.float32)
        mr = mt & (tex_t >= DARK_THRESHOLD).all(-1)
        out["texture ERI re-baked under B's pose"].append(float(np.abs(rebaked - tex_t)[mr].mean() / tex_t[mr].mean()))
        rebaked_max.append(float((np.abs(rebaked - tex_t)[mr] / tex_t[mr]).max()) if mr.any() else float("nan"))
    res.figures.update({"yaw_deg": list(s.yaws), "expression": expr, **out})
    res.figures["texture ERI re-baked: max relative error per yaw"] = rebaked_max
    worse = [y for y, e, g in zip(s.yaws, out["image ERI"], out["image geometry only"]) if e >= g]
    res.figures["image: first yaw where the ERI is no better than geometry alone"] = worse[0] if worse else None
    res.plots.append(
        Plot(
            name="fig13_pose",
            title=f"Pose (Fig. 13): {s.person_a}, {expr}, B = A turned by yaw",
            xlabel="yaw difference between A and B (degrees)",
            ylabel="mean |B' - truth| / mean truth, expression region",
            x=list(s.yaws),
            lines=out,
        )
    )
    res.criteria += [
        Criterion(
            "texture space, yaw 0: relative error",
            out["texture ERI baked under A's pose"][0],
            "<=",
            TEXTURE_RTOL,
            "same shape, same pose: Eq. 10 exact; float32 texture, ratio and product",
        ),
        Criterion(
            "texture space, re-baked under B's pose and lights: max relative error over texels and yaws",
            max(rebaked_max),  # nan (fails) if a yaw left no texel to compare
            "<=",
            TEXTURE_RTOL,
            "texture space's fix (Section 7's re-bake): R = E(B')/E(B) baked in B's pose makes Eq. 10 exact at "
            "every yaw; float32 texture, ratio and product",
        ),
        Criterion(
            "texture space, ERI baked under A's pose: rank correlation of error with yaw",
            spearman(s.yaws, out["texture ERI baked under A's pose"]),
            ">=",
            0.9,
            "the limitation (Section 3.2): an ERI baked under A's pose and lights, applied to B turned under fixed "
            "lights, errs more as the pose difference grows",
        ),
        Criterion(
            "image space: rank correlation of the ERI's gain over geometry alone with yaw",
            spearman(s.yaws, np.subtract(out["image geometry only"], out["image ERI"])),
            "<=",
            -0.9,
            "the paper (Fig. 13): the dimple is mapped less and less, then not at all, as the poses move apart",
        ),
        Info(
            "image space: rank correlation of the error with yaw",
            spearman(s.yaws, out["image ERI"]),
            "the error rises and then levels off near geometry alone's",
        ),
        Criterion(
            f"image space, yaw {s.yaws[-1]:g} vs 0: error ratio",
            out["image ERI"][-1] / max(out["image ERI"][0], 1e-30),
            ">",
            1.0,
            "the 2D warp and the ratio both lose accuracy when B is turned",
        ),
    ]
    return res
