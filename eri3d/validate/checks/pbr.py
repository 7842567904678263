"""Beyond Lambert: how far pyrender's PBR output (GGX specular, Fresnel, 8-bit gamma)
departs from Eq. 5.

Equation: ``R_rho = I'_rho / I_rho`` on the same points; Eq. 5 says independent of rho.

Experiments, per expression and region (the pixels the expression changes, its wrinkle
region), three skin tones: the albedo dependence of the PBR ratios, of the exact Lambert
ratios through pyrender's 8-bit gamma encoding (:func:`quantised_lambert`, the floor) and of
float Lambert; and the PBR ratio against the Lambert one.

Criteria: the PBR albedo dependence (least expression) above the 8-bit floor (worst); info:
the PBR vs Lambert ratio (worst expression). Plots: ``pbr_departure`` (bars).
Hook: ``render`` (the PBR renders).
"""

from __future__ import annotations

import numpy as np

from ...render.renderer import linear_to_pbr, pbr_to_linear
from .base import (
    CHANGED,
    CheckResult,
    Criterion,
    Info,
    Plot,
)
from .context import (
    Context,
    RenderFn,
    pinned,
)
from .measure import (
    masked_ratio,
    summary_stats,
)


def quantised_lambert(linear: np.ndarray) -> np.ndarray:
    """The Lambert render through pyrender's output encoding: gamma 2.2, 8 bits, decoded."""
    return pbr_to_linear(np.round(linear_to_pbr(linear) * 255.0) / 255.0)


def check_pbr(ctx: Context, *, render: RenderFn | None = None) -> CheckResult:
    """Beyond Lambert: how far pyrender's PBR output (GGX specular, Fresnel, 8-bit gamma)
    departs from Eq. 5, per expression and region."""
    res = CheckResult(
        "pbr",
        "Beyond Lambert: pyrender PBR vs Eq. 5",
        "R_rho = I'_rho / I_rho on the same points; Eq. 5 says independent of rho",
    )
    if render is None:

        def render(mesh, scene, albedo=True):
            return ctx.render(mesh, scene, albedo=albedo, shading="pbr").linear

    s = ctx.settings
    tones = ("light", "medium", "dark")
    table, plot = {}, {}
    for expr in s.expressions:
        a, ap = ctx.mesh(s.person_a), ctx.mesh(s.person_a, expr)
        p = pinned(a, ap)
        mask = ctx.render(a, albedo=False).mask
        r_shading, m_shading = masked_ratio(ctx.render(p, albedo=False).color, ctx.render(a, albedo=False).color, mask)
        changed = m_shading & (np.abs(r_shading - 1.0) >= CHANGED).any(-1)
        regions = {"changed": changed, "expression": ctx.region_pixels(expr, a)}
        pbr, lam, qnt = {}, {}, {}
        for tone in tones:
            rho = ctx.albedo(tone)
            pbr[tone] = masked_ratio(
                render(p.with_texture(rho), ctx.scene), render(a.with_texture(rho), ctx.scene), mask
            )
            la, lp = ctx.render(a.with_texture(rho)).color, ctx.render(p.with_texture(rho)).color
            lam[tone] = masked_ratio(lp, la, mask)
            qnt[tone] = masked_ratio(quantised_lambert(lp), quantised_lambert(la), mask)
        for name, reg in regions.items():
            row = {}
            for label, rs in (("PBR", pbr), ("Lambert 8-bit", qnt), ("Lambert float", lam)):
                ref, m0 = rs[tones[0]]
                dev = np.zeros(ref.shape[:2])
                m = reg & m0
                for tone in tones[1:]:
                    r, mt = rs[tone]
                    m &= mt
                    dev = np.maximum(dev, (np.abs(r - ref) / ref).max(-1))
                row[f"{label}: albedo dependence"] = summary_stats(dev[m])
            r_p, mp = pbr[tones[0]]
            r_l, ml = lam[tones[0]]
            row["PBR vs Lambert ratio"] = summary_stats(np.abs(r_p - r_l).max(-1)[reg & mp & ml])
            table[f"{expr} / {name}"] = row
            for key in ("PBR: albedo dependence", "Lambert 8-bit: albedo dependence"):
                plot.setdefault(f"{key}, {name}", []).append(row[key]["median"])
            plot.setdefault(f"PBR vs Lambert, {name}", []).append(row["PBR vs Lambert ratio"]["median"])
    res.figures["per expression and region (median, p90, ...)"] = table
    res.plots.append(
        Plot(
            name="pbr_departure",
            title=f"Beyond Lambert: pyrender PBR vs Eq. 5 ({s.person_a}; tones {', '.join(tones)})",
            ylabel="median relative departure",
            groups=list(s.expressions),
            bars=plot,
            logy=True,
        )
    )
    worst_face = min(table[f"{e} / changed"]["PBR: albedo dependence"]["median"] for e in s.expressions)
    floor_face = max(table[f"{e} / changed"]["Lambert 8-bit: albedo dependence"]["median"] for e in s.expressions)
    res.criteria += [
        Criterion(
            "PBR albedo dependence (median over the pixels the expression changes, least expression) / 8-bit "
            "quantisation floor (worst)",
            worst_face / max(floor_face, 1e-30),
            ">",
            1.0,
            "specular and Fresnel terms are not proportional to albedo: PBR departs from Eq. 5 beyond what its "
            "8-bit gamma output alone explains",
        ),
        Info(
            "PBR vs Lambert ratio, expression region, median (worst expression)",
            max(table[f"{e} / expression"]["PBR vs Lambert ratio"]["median"] for e in s.expressions),
            "how much a Lambert-derived ERI misses on PBR renders",
        ),
    ]
    return res
