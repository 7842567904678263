"""Eq. 5: on the same surface points the ratio does not depend on the albedo.

Equation: ``I' = R I`` with ``R = sum I_i n'.l_i / sum I_i n.l_i``, the same for every albedo rho.

Experiments, per expression and albedo (:meth:`~.context.Context.albedos`: the skin tones and
seeded random textures): in image space, renders of A and of A's points with A''s normals
(:func:`~.context.pinned`) against the all-ones albedo's ratio; in texture space, the
appearance textures rho E of A and the real A'; and, for contrast, image space with the
real A' (surface points move between the renders).

Criteria: image space and texture space max |R_rho - R_1| / R_1 <= :data:`~.base.PRODUCT_RTOL`;
info: the median error with the real A' in image space. Plots: none.
Hooks: ``render`` (the image-space renders), ``appearance(albedo, irradiance)`` (the textures).
"""

from __future__ import annotations

import numpy as np

from ...texture.bake import bake_irradiance
from .base import (
    PRODUCT_RTOL,
    CheckResult,
    Criterion,
    Info,
)
from .context import (
    AppearanceFn,
    Context,
    RenderFn,
    appearance_texture,
    default_render,
    pinned,
)
from .measure import (
    masked_ratio,
    relative_errors,
)


def check_reflectance(
    ctx: Context, *, render: RenderFn | None = None, appearance: AppearanceFn | None = None
) -> CheckResult:
    """Eq. 5: on the same surface points the ratio does not depend on the albedo (``render``:
    the image-space renders; ``appearance``: the texture-space appearance textures)."""
    res = CheckResult(
        "eq5_reflectance",
        "Eq. 5: reflectance independence on real heads",
        "I' = R I with R = sum I_i n'.l_i / sum I_i n.l_i, the same for every albedo rho",
    )
    render = render or default_render(ctx)
    appearance = appearance or appearance_texture
    s = ctx.settings
    albedos = ctx.albedos()
    img_worst, tex_worst, moved = 0.0, 0.0, []
    per = {}
    for expr in s.expressions:
        a, ap = ctx.mesh(s.person_a), ctx.mesh(s.person_a, expr)
        p = pinned(a, ap)
        mask = ctx.render(a, albedo=False).mask
        r_ref, m_ref = masked_ratio(
            render(p.with_texture(ctx.ones), ctx.scene), render(a.with_texture(ctx.ones), ctx.scene), mask
        )
        r_moved_ref, mmr = masked_ratio(
            render(ap.with_texture(ctx.ones), ctx.scene), render(a.with_texture(ctx.ones), ctx.scene), mask
        )
        e_a = bake_irradiance(a, ctx.uvmap, ctx.scene.lights, ctx.scene.ambient)
        e_ap = bake_irradiance(ap, ctx.uvmap, ctx.scene.lights, ctx.scene.ambient)
        r_tex_ref, m_tex = masked_ratio(e_ap, e_a, ctx.skin_texels)
        for name, rho in albedos.items():
            img_a = render(a.with_texture(rho), ctx.scene)
            r, m = masked_ratio(render(p.with_texture(rho), ctx.scene), img_a, mask)
            both = m & m_ref
            e = relative_errors(r, r_ref, both)
            img_worst = max(img_worst, float(e.max()))
            # texture space: appearance textures (lighting baked in) of A and the real A'
            t_a, t_ap = appearance(rho, e_a), appearance(rho, e_ap)
            rt, mt = masked_ratio(t_ap, t_a, m_tex)
            et = relative_errors(rt, r_tex_ref, mt & m_tex)
            tex_worst = max(tex_worst, float(et.max()))
            # the same with the real A' in image space: surface points move between the renders
            r_moved, mm = masked_ratio(render(ap.with_texture(rho), ctx.scene), img_a, mask)
            moved.append(float(np.median(np.abs(r_moved - r_moved_ref)[mm & mmr])))
            per[f"{expr} / {name}"] = {"image_max_rel": float(e.max()), "texture_max_rel": float(et.max())}
    res.figures["cases"] = per
    res.figures["pixels compared (last case)"] = int(both.sum())
    res.criteria += [
        Criterion(
            f"image space: max |R_rho - R_1| / R_1 ({len(albedos)} albedos x {len(s.expressions)} expressions)",
            img_worst,
            "<=",
            PRODUCT_RTOL,
            "2 float32 roundings: fl(rho E')/fl(rho E) vs E'/E (neutral points with the expression's normals, so "
            "every pixel keeps its surface point)",
        ),
        Criterion(
            "texture space: max |R_rho - R| / R (real A', appearance textures)",
            tex_worst,
            "<=",
            PRODUCT_RTOL,
            "2 float32 roundings of the textures rho*E (texel = same surface point on A and A')",
        ),
        Info(
            "image space with the real A' (points move): median |R_rho - R_1|",
            float(np.median(moved)),
            "why the surface point must stay on its pixel: pixels then mix albedos",
        ),
    ]
    return res
