"""Section 3.2: light changes. A pure intensity scaling leaves R unchanged; turning the key
light changes it; histogram matching recovers part of the resulting error.

Equation: ``R(k I_i, l_i) = R(I_i, l_i)``; ``R(I_i, l'_i) != R(I_i, l_i)``.

Experiments, the first expression: intensities x0.37 and x2.9 (image space, pinned points);
the key light turned by each ``Settings.light_angles`` angle (texture-space bakes, the
expression region); image space with A, A' under the scene's lights and B under the turned
key, mapped without and with histogram matching, and with the same lights as a baseline.

Criteria: scaling, max |R_k - R| / R <= :data:`~.base.SUM_RTOL`; turned, the smallest median
|dR| > :data:`~.base.TEXTURE_RTOL`; info: the rank correlations of the median and p90 |dR|
with the angle, and the fraction of the lighting error histogram matching recovers.
Plots: ``sec32_light_direction``, ``sec32_histogram_matching``.
Hooks: ``scale(scene, k)``, ``render`` (the renders under scaled lights), ``turn(scene, degrees)``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...image.mapping import map_expression
from ...render.scene import Scene
from ...texture.bake import bake_ratio
from .base import (
    SUM_RTOL,
    TEXTURE_RTOL,
    CheckResult,
    Criterion,
    Info,
    Plot,
)
from .context import (
    Context,
    RenderFn,
    default_render,
    pinned,
)
from .measure import (
    MAPPING,
    feature_points,
    masked_ratio,
    relative_errors,
    spearman,
    turn_key,
)

ScaleFn = Callable[[Scene, float], Scene]


def check_light_changes(
    ctx: Context,
    *,
    scale: ScaleFn | None = None,
    render: RenderFn | None = None,
    turn: Callable[[Scene, float], Scene] | None = None,
) -> CheckResult:
    """Section 3.2: a pure intensity scaling leaves R unchanged; turning the key light changes
    it; how much histogram matching recovers of the resulting error. Hooks: ``scale(scene,
    k)``, ``render`` (the renders under scaled lights), ``turn(scene, degrees)`` (the key
    light turned)."""
    res = CheckResult(
        "sec32_lights",
        "Section 3.2: light changes",
        "R(k I_i, l_i) = R(I_i, l_i); R(I_i, l'_i) != R(I_i, l_i)",
    )
    scale = scale or (lambda scene, k: scene.scaled(k))
    render = render or default_render(ctx)
    turn = turn or turn_key
    s = ctx.settings
    expr = s.expressions[0]
    a, ap = ctx.mesh(s.person_a), ctx.mesh(s.person_a, expr)
    p = pinned(a, ap)
    mask = ctx.render(a, albedo=False).mask
    r0, m0 = masked_ratio(render(p, ctx.scene, albedo=False), render(a, ctx.scene, albedo=False), mask)
    worst = 0.0
    for k in (0.37, 2.9):
        sc = scale(ctx.scene, k)
        rk, mk = masked_ratio(render(p, sc, albedo=False), render(a, sc, albedo=False), mask)
        worst = max(worst, float(relative_errors(rk, r0, mk & m0).max()))
    # turning the key light: texture space, exact bakes
    region = ctx.region_texels(expr)
    base = bake_ratio(a, ap, ctx.scene.lights, ctx.uvmap, ambient=ctx.scene.ambient)
    d_med, d_p90 = [], []
    for ang in s.light_angles:
        sc = turn(ctx.scene, ang)
        r = bake_ratio(a, ap, sc.lights, ctx.uvmap, ambient=sc.ambient)
        d = np.abs(r.ratio - base.ratio)[r.valid & base.valid & region]
        d_med.append(float(np.median(d)))
        d_p90.append(float(np.percentile(d, 90)))
    # histogram matching (image space): A, A' under L1, B under L2 = key turned
    from ..groundtruth import Person

    studio = ctx.studio
    pa, pb = Person(s.person_a), Person(s.person_c)
    errs = {"lights differ": [], "lights differ + histogram matching": [], "same lights (baseline)": []}
    recovered = []
    for ang in s.light_angles:
        l2 = turn(ctx.scene, ang)
        sa, sap = studio.shoot(pa, "neutral"), studio.shoot(pa, expr)
        sa2, sap2 = studio.shoot(pa, "neutral", scene=l2), studio.shoot(pa, expr, scene=l2)
        sb = studio.shoot(pb, "neutral", scene=l2)
        truth = studio.shoot(pb, expr, scene=l2, region_expression=expr)
        pts = feature_points(sa, sap, sb)
        reg = truth.region & truth.mask & sb.mask
        mean_t = truth.linear[reg].mean()
        for name, (x, xp, hm) in {
            "lights differ": (sa, sap, None),
            "lights differ + histogram matching": (sa, sap, "face"),
            "same lights (baseline)": (sa2, sap2, None),
        }.items():
            m = map_expression(
                x.linear, xp.linear, sb.linear, *pts, **MAPPING, histogram_matching=hm, face_masks=(x.mask, xp.mask)
            )
            errs[name].append(float(np.abs(m.b_prime - truth.linear)[reg].mean() / mean_t))
        gap = errs["lights differ"][-1] - errs["same lights (baseline)"][-1]
        if ang > 0 and gap > 0:
            recovered.append((errs["lights differ"][-1] - errs["lights differ + histogram matching"][-1]) / gap)
    res.figures.update(
        {
            "key light angle (deg)": list(s.light_angles),
            "median |R(angle) - R(0)|, expression region": d_med,
            "p90 |R(angle) - R(0)|": d_p90,
            "image-space relative error of B'": errs,
            "fraction of the lighting error recovered by histogram matching": recovered,
        }
    )
    res.plots += [
        Plot(
            name="sec32_light_direction",
            title=f"Section 3.2: key light turned ({s.person_a}, {expr}, texture space)",
            xlabel="key light turned about the vertical (degrees)",
            ylabel="|R(angle) - R(0)|, expression region",
            x=list(s.light_angles),
            lines={"median": d_med, "p90": d_p90},
        ),
        Plot(
            name="sec32_histogram_matching",
            title=f"Section 3.2: B ({s.person_c}) under the turned key light, image space",
            xlabel="key light turned about the vertical (degrees)",
            ylabel="mean |B' - truth| / mean truth, expression region",
            x=list(s.light_angles),
            lines=errs,
        ),
    ]
    res.criteria += [
        Criterion(
            "intensity x0.37 and x2.9: max |R_k - R| / R",
            worst,
            "<=",
            SUM_RTOL,
            "Section 3.2: exact under pure scaling; float32 shader sums (24 ulp bound)",
        ),
        Criterion(
            "key turned (every angle > 0): smallest median |dR|",
            min(d_med[1:]),
            ">",
            TEXTURE_RTOL,
            "Section 3.2: R depends on the light directions, so Eq. 10 no longer holds (beyond float32 rounding)",
        ),
        Info(
            "rank correlation with the angle: median |dR|",
            spearman(s.light_angles, d_med),
            "no claim in the paper on how R changes with the angle",
        ),
        Info(
            "rank correlation with the angle: p90 |dR|",
            spearman(s.light_angles, d_p90),
            "no claim in the paper on how R changes with the angle",
        ),
        Info(
            "histogram matching: fraction of the lighting error recovered (median over angles)",
            float(np.median(recovered)) if recovered else float("nan"),
            "the paper: 'helpful in reducing some of the artifacts'; measured, no claim",
        ),
    ]
    return res
