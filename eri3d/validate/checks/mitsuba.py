"""An independent renderer: eri3d's exact Lambert against Mitsuba 3 (diffuse BSDF, direct
integrator) on a wrinkled head; skipped when Mitsuba is not installed.

Equation: ``R_eri3d = R_mitsuba`` on unshadowed, silhouette-free pixels.

Experiments: the first expression under :func:`reference_lights` (directional and point
lights: every light convention at once), eri3d's box-filtered supersampling against
Mitsuba's renders at each ``Settings.mitsuba_spp`` (one seed for A and A': common random
numbers), on the pixels the expression changes; and, with ``Settings.mitsuba_center``, one
ray per pixel centre (no Monte Carlo noise).

Criteria: the median |R_eri3d - R_mitsuba| at the most samples < :data:`REFERENCE_TARGET`;
the p99 falls with spp; the fitted global shading scale within 1e-3 of 1; at pixel centres
the median <= :data:`~.base.SHADER_RTOL`. Plots: ``mitsuba_spp``.
Hook: ``reference`` (a module like :mod:`eri3d.validate.reference`).
"""

from __future__ import annotations

import numpy as np

from ...render.lights import DirectionalLight, PointLight
from ...render.scene import Scene, default_scene
from .base import (
    CHANGED,
    SHADER_RTOL,
    CheckResult,
    Criterion,
    Plot,
)
from .context import (
    Context,
)
from .measure import (
    masked_ratio,
    summary_stats,
)

REFERENCE_TARGET = 1e-3
"""The issue's target for the median |R_eri3d - R_mitsuba| on a wrinkled head at 256 px."""


def reference_lights() -> tuple:
    """Warm key, cool fill (directional) and a white point light near the face: all three
    light conventions (travel direction, irradiance, radiant intensity / d^2) at once."""
    return (
        DirectionalLight((0.45, -0.55, -1.0), color=(1.0, 0.85, 0.7), intensity=0.85),
        DirectionalLight((-0.7, -0.1, -1.0), color=(0.6, 0.75, 1.0), intensity=0.3),
        PointLight((0.25, 0.35, 0.6), intensity=0.12),
    )


def check_mitsuba(ctx: Context, *, reference=None) -> CheckResult:
    """eri3d's exact Lambert against Mitsuba 3 (diffuse BSDF, direct integrator) on a wrinkled
    head: shading and ratios on the same pixels."""
    from .. import reference as ref_mod

    res = CheckResult(
        "mitsuba",
        "Independent renderer: Mitsuba 3",
        "R_eri3d = R_mitsuba on unshadowed, silhouette-free pixels (diffuse BSDF, direct integrator)",
    )
    if reference is None:
        if not ref_mod.mitsuba_available():
            res.skipped = f"Mitsuba 3 not installed; {ref_mod.INSTALL_HINT}"
            return res
        reference = ref_mod
    s = ctx.settings
    expr = s.expressions[0]
    sub = s.mitsuba_subdivisions
    a = ctx.mesh(s.person_a, subdivisions=sub)
    ap = ctx.mesh(s.person_a, expr, subdivisions=sub)
    scene = Scene(default_scene(s.mitsuba_size).camera, lights=reference_lights(), ambient=(0.0, 0.0, 0.0))
    cam, k = scene.camera, s.mitsuba_supersample
    eri = {n: ctx.render(m, scene, albedo=False, supersample=k) for n, m in (("a", a), ("ap", ap))}
    passes = {n: reference.render_passes(m, cam, scene.lights) for n, m in (("a", a), ("ap", ap))}
    base = eri["a"].mask & eri["ap"].mask & passes["a"]["facing"] & passes["ap"]["facing"]
    shadowed = np.concatenate([passes["a"]["shadowed"], passes["ap"]["shadowed"]])
    keep_centre = base & ~shadowed.any(0)
    keep_box = base & ~reference.dilate_mask(shadowed, 1).any(0)  # box footprints straddle shadow edges
    r_eri, m_eri = masked_ratio(eri["ap"].color, eri["a"].color, keep_box)
    sweep = {}
    for spp in s.mitsuba_spp:
        # one seed for A and A' (common random numbers: the same sub-pixel samples in both, as
        # eri3d's supersampling uses one sub-pixel grid for both)
        ma = reference.render_reference(a, cam, scene.lights, spp=spp, seed=spp)
        map_ = reference.render_reference(ap, cam, scene.lights, spp=spp, seed=spp)
        r_m, m_m = masked_ratio(map_, ma, keep_box)
        m = m_eri & m_m
        d = np.abs(r_eri - r_m)[m]
        changed = m & (np.abs(r_eri - 1.0) >= CHANGED).any(-1)
        d_changed = np.abs(r_eri - r_m)[changed]
        e = eri["a"].color.astype(np.float64)[m]
        scale = float(np.sum(ma[m] * e) / np.sum(ma[m].astype(np.float64) ** 2))
        shading = np.abs(scale * ma[m] - e) / e.max()
        sweep[spp] = {
            "ratio": summary_stats(d_changed),
            "ratio, all pixels": summary_stats(d),
            "shading_rel_to_peak": summary_stats(shading),
            "fitted_scale": scale,
        }
    res.figures.update(
        {
            "size": s.mitsuba_size,
            "subdivisions": sub,
            "expression": expr,
            "eri3d supersample (box filter)": k,
            "pixels compared (box)": int(keep_box.sum()),
            "of which the expression changes (|R - 1| >= 1e-3)": int(changed.sum()),
            "pixels excluded as Mitsuba-shadowed": int((base & shadowed.any(0)).sum()),
            "box filter, per spp": {str(k_): v for k_, v in sweep.items()},
        }
    )
    spps = list(s.mitsuba_spp)
    last = sweep[spps[-1]]
    if s.mitsuba_center:
        ca = reference.render_reference(a, cam, scene.lights, spp=1, pixel_filter="center")
        cap = reference.render_reference(ap, cam, scene.lights, spp=1, pixel_filter="center")
        r_c, m_c = masked_ratio(cap, ca, keep_centre)
        r_e1, m_e1 = masked_ratio(
            ctx.render(ap, scene, albedo=False).color, ctx.render(a, scene, albedo=False).color, keep_centre
        )
        res.figures["pixel centres (no Monte Carlo noise)"] = {"ratio": summary_stats(np.abs(r_c - r_e1)[m_c & m_e1])}
    res.plots.append(
        Plot(
            name="mitsuba_spp",
            title=f"eri3d vs Mitsuba 3, wrinkled head ({expr}), {s.mitsuba_size} px, box filter",
            xlabel="Mitsuba samples per pixel",
            ylabel="|R_eri3d - R_mitsuba|, pixels where |R - 1| >= 1e-3",
            x=spps,
            lines={
                "median": [sweep[n]["ratio"]["median"] for n in spps],
                "p99": [sweep[n]["ratio"]["p99"] for n in spps],
                "1/sqrt(spp) from the first p99": [sweep[spps[0]]["ratio"]["p99"] * np.sqrt(spps[0] / n) for n in spps],
            },
            logx=True,
            logy=True,
        )
    )
    p99 = [sweep[n]["ratio"]["p99"] for n in spps]
    res.criteria += [
        Criterion(
            f"median |R_eri3d - R_mitsuba| at {spps[-1]} spp, {s.mitsuba_size} px, pixels the expression changes",
            last["ratio"]["median"],
            "<",
            REFERENCE_TARGET,
            "the issue's target; what remains is Mitsuba's Monte Carlo noise over the pixel footprint",
        ),
        Criterion(
            "p99 falls with spp: max p99(n_{k+1}) / p99(n_k)",
            float(max(b / a_ for a_, b in zip(p99, p99[1:]))) if len(p99) > 1 else float("nan"),
            "<",
            1.0,
            "Monte Carlo noise: the tail shrinks like 1/sqrt(spp)",
        ),
        Criterion(
            f"fitted global scale of the shading at {spps[-1]} spp: |s - 1|",
            abs(last["fitted_scale"] - 1.0),
            "<=",
            1e-3,
            "conventions matched (pi of the diffuse BSDF, irradiance, radiant intensity); noise averages out "
            "over ~1e4 pixels",
        ),
    ]
    if s.mitsuba_center:
        res.criteria.append(
            Criterion(
                "pixel centres: median |R_eri3d - R_mitsuba|",
                res.figures["pixel centres (no Monte Carlo noise)"]["ratio"]["median"],
                "<=",
                SHADER_RTOL,
                "one ray per pixel centre, delta lights evaluated exactly: float32 agreement",
            )
        )
    return res
