"""Section 3.1: one light colour gives equal channel ERIs; coloured lights make them differ,
and each channel's ERI applied to its channel is exact.

Equation: ``R_c = sum I_i c_ic n'.l_i / sum I_i c_ic n.l_i``, equal for every c when all c_i
are one colour.

Experiments, the first expression on A's pinned points (:func:`~.context.pinned`): lights of
one tint; a warm key and a cool fill; those channel ERIs applied to B (the same shape with
another albedo) against B's render, per channel and as one ratio of the channel sums.

Criteria: one colour, max channel spread <= :data:`~.base.SUM_RTOL`; coloured, p90 channel
spread > :data:`~.base.SUM_RTOL`; per-channel application, max relative error <=
:data:`~.base.TEXTURE_RTOL`; info: the one ratio's p90 error. Plots: none.
Hooks: ``render``, ``truth_scene(scene)`` (the scene of B's ground truth).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ...core.ratio import DARK_THRESHOLD
from ...faces.presets import IDENTITIES
from .base import (
    SUM_RTOL,
    TEXTURE_RTOL,
    CheckResult,
    Criterion,
    Info,
)
from .context import (
    Context,
    RenderFn,
    default_render,
    pinned,
)
from .measure import (
    masked_ratio,
    relative_errors,
    summary_stats,
)


def check_colour(ctx: Context, *, render: RenderFn | None = None, truth_scene: Callable | None = None) -> CheckResult:
    """Section 3.1: one light colour -> equal channel ERIs; coloured lights -> they differ, and
    applying each channel's ERI to its channel is exact."""
    res = CheckResult(
        "sec31_colour",
        "Section 3.1: coloured lights",
        "R_c = sum I_i c_ic n'.l_i / sum I_i c_ic n.l_i; equal for all c when every c_i is one colour",
    )
    render = render or default_render(ctx)
    s = ctx.settings
    expr = s.expressions[0]
    a, ap = ctx.mesh(s.person_a), ctx.mesh(s.person_a, expr)
    p = pinned(a, ap)
    rho_a, rho_b = ctx.albedo(IDENTITIES[s.person_a]["tone"]), ctx.albedo("dark", seed=7)
    mask = ctx.render(a, albedo=False).mask
    tint = np.array([1.0, 0.78, 0.56])
    one = replace(
        ctx.scene, lights=tuple(replace(li, color=tint) for li in ctx.scene.lights), ambient=tuple(0.06 * tint)
    )
    warm, cool = (1.0, 0.72, 0.5), (0.55, 0.7, 1.0)
    key, fill = ctx.scene.lights
    coloured = replace(ctx.scene, lights=(replace(key, color=warm), replace(fill, color=cool)))
    r1, m1 = masked_ratio(render(p.with_texture(rho_a), one), render(a.with_texture(rho_a), one), mask)
    spread1 = (np.ptp(r1, axis=-1) / r1.mean(axis=-1))[m1]
    rc, mc = masked_ratio(render(p.with_texture(rho_a), coloured), render(a.with_texture(rho_a), coloured), mask)
    spread_c = (np.ptp(rc, axis=-1) / rc.mean(axis=-1))[mc]
    # apply per channel to B (same shape, another albedo): exact; one ratio for all: not
    b = render(a.with_texture(rho_b), coloured).astype(np.float64)
    t_scene = truth_scene(coloured) if truth_scene else coloured
    truth = render(p.with_texture(rho_b), t_scene).astype(np.float64)
    m = mc & (truth >= DARK_THRESHOLD).all(-1)
    per_channel = relative_errors(rc * b, truth, m)
    r_sum, _ = masked_ratio(
        render(p.with_texture(rho_a), coloured).sum(-1, keepdims=True),
        render(a.with_texture(rho_a), coloured).sum(-1, keepdims=True),
        mc,
    )
    one_ratio = relative_errors(r_sum * b, truth, m)
    res.figures.update(
        {
            "one colour: channel spread": summary_stats(spread1),
            "coloured: channel spread": summary_stats(spread_c),
            "per-channel application: rel error": summary_stats(per_channel),
            "one ratio (channel sums) applied: rel error": summary_stats(one_ratio),
        }
    )
    res.criteria += [
        Criterion(
            "one light colour: max (max_c R_c - min_c R_c) / mean R",
            float(spread1.max()),
            "<=",
            SUM_RTOL,
            "Section 3.1: equal ERIs; float32 shader sums per channel round differently (24 ulp bound)",
        ),
        Criterion(
            "coloured lights: p90 channel spread",
            float(np.percentile(spread_c, 90)),
            ">",
            SUM_RTOL,
            "Section 3.1: under warm key / cool fill the channel ERIs differ beyond rounding",
        ),
        Criterion(
            "coloured lights: per-channel R_c B_c vs render of B': max rel error",
            float(per_channel.max()),
            "<=",
            TEXTURE_RTOL,
            "Section 3.1: each ERI applied to its channel is exact on the same shape (float32: 4 roundings)",
        ),
        Info(
            "coloured lights: one ratio (channel sums) applied: p90 rel error",
            float(np.percentile(one_ratio, 90)),
            "what a single ERI costs under coloured lights",
        ),
    ]
    return res
