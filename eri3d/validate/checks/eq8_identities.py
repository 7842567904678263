"""Eqs. 7-9: the approximation R_A ~ R_B across identities.

Equation: ``I'_a/I_a ~ I'_b/I_b`` (Eq. 8): exact for equal shapes, the error grows with the
shape difference.

Experiment, per expression: B = (1 - t) A + t C (:func:`~.context.blend_identity`) for each
``Settings.blend_steps`` t, the ERIs baked in texture space, |R_A - R_B| over the skin the
expression changes and over its wrinkle region, against the RMS shape difference of the
skin vertices (mm).

Criteria: t = 0 exact (max / max R <= :data:`~.base.TEXTURE_RTOL`); the median error's rank
correlation with the shape difference >= 0.9 (worst region and expression); at t = 1 the
median error below the median |R_B - 1| (Eq. 8 beats no ratio). Plots:
``eq8_identities_<expression>`` (median and p90 per region against the shape difference).
Hook: ``ratio(neutral, expression, lights, uvmap, ambient)``, B's baked ERI.
"""

from __future__ import annotations

import numpy as np

from ...faces.model import FaceModel
from ...geometry.mesh import TexturedMesh
from ...texture.bake import bake_ratio
from .base import (
    CHANGED,
    TEXTURE_RTOL,
    CheckResult,
    Criterion,
    Plot,
)
from .context import (
    Context,
    RatioFn,
    blend_identity,
    default_ratio,
)
from .measure import (
    spearman,
    summary_stats,
)


def _skin_rms_mm(model: FaceModel, sub: int, a: TexturedMesh, b: TexturedMesh) -> float:
    skin = model.level(sub).part == model.part_names.index("skin")
    d = a.vertices[skin] - b.vertices[skin]
    return float(1000 * np.sqrt(np.mean(np.sum(d * d, axis=1))))


def check_identities(ctx: Context, *, ratio: RatioFn | None = None) -> CheckResult:
    """Eqs. 7-9: the error of R_A ~ R_B grows with the shape difference between A and B."""
    res = CheckResult(
        "eq8_identities",
        "Eqs. 7-9: the approximation across identities",
        "I'_a/I_a ~ I'_b/I_b (Eq. 8): exact for equal shapes, error grows with shape difference",
    )
    ratio = ratio or default_ratio
    s = ctx.settings
    lights, ambient = ctx.scene.lights, ctx.scene.ambient
    rows, zero_err, spearmans, rel_at_1 = [], 0.0, [], []
    for expr in s.expressions:
        a = ctx.mesh(s.person_a)
        r_a = bake_ratio(a, ctx.mesh(s.person_a, expr), lights, ctx.uvmap, ambient=ambient)
        changed = (
            ctx.skin_texels & r_a.valid & (np.abs(r_a.ratio - 1.0) >= CHANGED).reshape(r_a.valid.shape + (-1,)).any(-1)
        )
        regions = {"changed skin": changed, "expression": ctx.region_texels(expr)}
        curve = {k: [] for k in regions}
        shape_mm = []
        for t in s.blend_steps:
            spec = blend_identity(s.person_a, s.person_c, t) if t > 0 else s.person_a
            b, bp = ctx.mesh(spec), ctx.mesh(spec, expr)
            r_b = np.asarray(ratio(b, bp, lights, ctx.uvmap, ambient), np.float64)
            shape_mm.append(_skin_rms_mm(ctx.model, s.subdivisions, a, b))
            valid = r_a.valid & bake_ratio(b, bp, lights, ctx.uvmap, ambient=ambient).valid
            d = np.abs(r_a.ratio - r_b)
            signal = np.abs(r_b - 1.0)
            for name, reg in regions.items():
                m = valid & reg
                st = summary_stats(d[m])
                st["signal_median"] = float(np.median(signal[m]))
                curve[name].append(st)
                rows.append({"expression": expr, "region": name, "t": t, "shape_rms_mm": shape_mm[-1], **st})
            if t == 0:
                zero_err = max(zero_err, float(d[valid & ctx.skin_texels].max() / r_a.ratio[valid].max()))
        for name in regions:
            spearmans.append(spearman(shape_mm, [c["median"] for c in curve[name]]))
        last = curve["expression"][-1]
        rel_at_1.append(last["median"] / last["signal_median"])
        res.plots.append(
            Plot(
                name=f"eq8_identities_{expr}",
                title=f"Eq. 8 across identities: {s.person_a} -> {s.person_c}, {expr} (texture space)",
                xlabel="shape difference A-B, RMS over skin vertices (mm)",
                ylabel="|R_A - R_B| per texel",
                x=shape_mm,
                lines={
                    **{f"{k} median": [c["median"] for c in v] for k, v in curve.items()},
                    **{f"{k} p90": [c["p90"] for c in v] for k, v in curve.items()},
                },
                annotate=[f"t={t:g}" for t in s.blend_steps],
            )
        )
    res.figures["sweep"] = rows
    res.criteria += [
        Criterion(
            "t=0 (B = A): max |R_A - R_B| / max R",
            zero_err,
            "<=",
            TEXTURE_RTOL,
            "Eq. 8 is exact for equal shapes; the ratios are float32 (4 roundings)",
        ),
        Criterion(
            "rank correlation of the median error with shape difference (worst region/expression)",
            float(np.min(spearmans)),  # nan (fails) if some curve is flat
            ">=",
            0.9,
            "the paper: the error increases with the shape difference (at most one neighbour inversion)",
        ),
        Criterion(
            "t=1, expression region: median |R_A - R_B| / median |R_B - 1| (worst expression)",
            float(max(rel_at_1)),
            "<",
            1.0,
            "Eq. 8 useful: R_A predicts B's shading change better than no ratio (R = 1, geometry alone)",
        ),
    ]
    return res
