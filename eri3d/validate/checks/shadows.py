"""Shadows: the visibility V_i in Eq. 1. On the same geometry R stays independent of the
albedo; across identities self-shadowing adds error where the shadows fall differently.

Equation: ``I = rho (ambient + sum_i V_i I_i max(n.l_i, 0))``.

Experiments, the first expression under :func:`shadow_scene` (a raking key light): image space,
shadowed renders of A's pinned points for three albedos; texture space, shadowed bakes'
appearance textures of A and the real A'; across identities, |R_A - R_C| with and without
baked shadows over the changed skin, the expression region and the texels whose shadows
differ between A and C.

Criteria: shadows occur (>= 1 % of the face pixels); image space <= :data:`~.base.TEXTURE_RTOL`
and texture space <= :data:`~.base.PRODUCT_RTOL`; where the shadows differ, the median
|R_A - R_C| larger with shadows than without; info: the same over all changed skin (p90).
Plots: ``shadows_across_identities`` (bars). Hooks: ``shadowed(mesh, scene, albedo=True)``,
``occluded(mesh, scene)``, ``irradiance`` (the bakes, with ``shadows=``), ``appearance``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ...render.scene import Scene
from ...texture.bake import bake_irradiance
from ..shadows import render_shadowed
from .base import (
    CHANGED,
    PRODUCT_RTOL,
    TEXTURE_RTOL,
    CheckResult,
    Criterion,
    Info,
    Plot,
)
from .context import (
    AppearanceFn,
    Context,
    IrradianceFn,
    appearance_texture,
    pinned,
)
from .measure import (
    masked_ratio,
    relative_errors,
    summary_stats,
)


def shadow_scene(scene: Scene) -> Scene:
    """The scene with its key light raking from the subject's left (low, from the side), so
    that the nose, brows and cheeks cast shadows."""
    key, *rest = scene.lights
    return replace(scene, lights=(replace(key, direction=(0.85, -0.35, -0.4)), *rest))


ShadowFn = Callable[..., np.ndarray]
"""``shadowed(mesh, scene, albedo=True) -> (H, W, 3) float32``: a shadowed Lambert render."""


def check_shadows(
    ctx: Context,
    *,
    shadowed: ShadowFn | None = None,
    occluded: Callable | None = None,
    irradiance: IrradianceFn | None = None,
    appearance: AppearanceFn | None = None,
) -> CheckResult:
    """Shadows (not in Eq. 1): same geometry stays reflectance-independent; across identities
    self-shadowing adds error. Hooks: ``shadowed`` (image renders), ``occluded(mesh, scene)``
    ((H, W) bool, pixels with a light occluded), ``irradiance`` (the bakes, with
    ``shadows=``), ``appearance`` (texture-space appearance textures)."""
    res = CheckResult(
        "shadows",
        "Shadows: visibility V_i in Eq. 1",
        "I = rho (ambient + sum_i V_i I_i max(n.l_i, 0)); R independent of rho for the same geometry",
    )
    if shadowed is None:

        def shadowed(mesh, scene, albedo=True):
            return render_shadowed(ctx.renderer, mesh, scene, albedo=albedo).color

    if occluded is None:

        def occluded(mesh, scene):
            return ~render_shadowed(ctx.renderer, mesh, scene, albedo=False).visibility.all(axis=0)

    irradiance = irradiance or bake_irradiance
    appearance = appearance or appearance_texture
    s = ctx.settings
    expr = s.expressions[0]
    scene = shadow_scene(ctx.scene)
    lights, ambient = scene.lights, scene.ambient
    a, ap = ctx.mesh(s.person_a), ctx.mesh(s.person_a, expr)
    c, cp = ctx.mesh(s.person_c), ctx.mesh(s.person_c, expr)
    p = pinned(a, ap)
    albedos = [ctx.albedo("light"), ctx.albedo("dark"), *[v for k, v in ctx.albedos().items() if "random" in k][:1]]
    # image space: shadowed renders of A and of A's points with A''s normals
    mask = ctx.render(a, scene, albedo=False).mask
    shadow_fraction = float(occluded(a, scene)[mask].mean())
    r_ref, m_ref = masked_ratio(
        shadowed(p.with_texture(ctx.ones), scene), shadowed(a.with_texture(ctx.ones), scene), mask
    )
    img_worst = 0.0
    for rho in albedos:
        r, m = masked_ratio(shadowed(p.with_texture(rho), scene), shadowed(a.with_texture(rho), scene), mask)
        img_worst = max(img_worst, float(relative_errors(r, r_ref, m & m_ref).max()))
    # texture space: irradiance of each mesh with and without baked shadows
    irr = {
        (name, flag): irradiance(mesh, ctx.uvmap, lights, ambient, shadows=flag)
        for name, mesh in (("a", a), ("ap", ap), ("c", c), ("cp", cp))
        for flag in (False, True)
    }
    occluded = {n: (irr[(n, True)] < irr[(n, False)] - 1e-12).any(-1) & ctx.skin_texels for n in ("a", "ap", "c", "cp")}
    r_tex, m_tex = masked_ratio(irr[("ap", True)], irr[("a", True)], ctx.skin_texels)
    tex_worst = 0.0
    for rho in albedos:
        rt, mt = masked_ratio(appearance(rho, irr[("ap", True)]), appearance(rho, irr[("a", True)]), m_tex)
        tex_worst = max(tex_worst, float(relative_errors(rt, r_tex, mt).max()))
    # across identities: R_A vs R_C with and without shadows; where the shadows of A and C differ
    r_a0, _ = masked_ratio(irr[("ap", False)], irr[("a", False)], ctx.skin_texels)
    r_c0, _ = masked_ratio(irr[("cp", False)], irr[("c", False)], ctx.skin_texels)
    changed = (np.abs(r_a0 - 1.0) >= CHANGED).any(-1) | (np.abs(r_c0 - 1.0) >= CHANGED).any(-1)
    differ = ((occluded["a"] != occluded["c"]) | (occluded["ap"] != occluded["cp"])) & changed
    regions = {"changed skin": changed, "expression": ctx.region_texels(expr), "shadows differ": differ}
    across = {}
    for flag in (False, True):
        ra, ma = masked_ratio(irr[("ap", flag)], irr[("a", flag)], ctx.skin_texels)
        rc, mc = masked_ratio(irr[("cp", flag)], irr[("c", flag)], ctx.skin_texels)
        d = np.abs(ra - rc).max(-1)
        for name, reg in regions.items():
            across[f"{name}, {'shadows' if flag else 'no shadows'}"] = summary_stats(d[ma & mc & reg])
    res.figures.update(
        {
            "face pixels with a light occluded (image, A)": shadow_fraction,
            "skin texels with a light occluded (A)": float(occluded["a"][ctx.skin_texels].mean()),
            f"skin texels the expression changes whose shadows differ between {s.person_a} and {s.person_c}": float(
                differ[ctx.skin_texels].mean()
            ),
            f"|R_A - R_C| ({s.person_a} vs {s.person_c})": across,
        }
    )
    res.plots.append(
        Plot(
            name="shadows_across_identities",
            title=f"Shadows: |R_A - R_C|, {s.person_a} vs {s.person_c}, {expr} (texture space)",
            ylabel="|R_A - R_C| per texel",
            groups=list(regions),
            bars={
                f"{stat}, {flag}": [across[f"{g}, {flag}"][stat] for g in regions]
                for flag in ("no shadows", "shadows")
                for stat in ("median", "p90")
            },
            logy=True,
        )
    )
    res.criteria += [
        Criterion(
            "shadows occur: fraction of face pixels with a light occluded",
            shadow_fraction,
            ">=",
            0.01,
            "otherwise the checks below would test nothing",
        ),
        Criterion(
            "image space, shadowed, same points: max |R_rho - R_1| / R_1",
            img_worst,
            "<=",
            TEXTURE_RTOL,
            "V_i multiplies each light's term; rho still cancels (float32 terms summed: 4 roundings)",
        ),
        Criterion(
            "texture space, shadowed bakes, real A': max |R_rho - R| / R",
            tex_worst,
            "<=",
            PRODUCT_RTOL,
            "the same surface point on A and A'; 2 float32 roundings of rho*E",
        ),
        Criterion(
            "expression changes R, shadows of A and C differ: median |R_A - R_C| with / without shadows",
            across["shadows differ, shadows"]["median"] / max(across["shadows differ, no shadows"]["median"], 1e-30),
            ">",
            1.0,
            "a shadow edge that falls elsewhere on B than on A is not in R_B: self-shadowing breaks Eq. 8 there",
        ),
        Info(
            "skin the expression changes: p90 |R_A - R_C| with / without shadows",
            across["changed skin, shadows"]["p90"] / max(across["changed skin, no shadows"]["p90"], 1e-30),
            "over all changed skin: where both are shadowed only ambient + fill remain, on both sides alike",
        ),
    ]
    return res
