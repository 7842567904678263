"""The paper's equations checked against renders: one module per named check.

Each check module states the equation it tests, its experiments, its criteria and its
plots, and holds one function ``check_*(ctx, **hooks) -> CheckResult``: its criteria (what
is measured, the measured figure, the tolerance or expectation and the reason for it, pass
or fail), :class:`Info` lines (figures reported without a claim), further measured figures,
and its :class:`Plot` data. A check passes when all its criteria do. Every check takes the
pieces it verifies as keyword arguments (a render function, a ratio function, ...), so a
test can hand it a broken piece and see it fail (``tests/test_validate.py``).

Tolerances are bounds of float32 rounding or of Monte Carlo noise, stated with their
reasons (:mod:`.base`); expectations (an error that grows with shape or pose difference, a
ratio that changes with the light direction) are the paper's own statements.

Images are float32 linear light; ratios are computed in float64 from them, on pixels (or
texels) inside the silhouette-free mask whose denominator is at least
:data:`eri3d.core.ratio.DARK_THRESHOLD` in every channel (:func:`.measure.masked_ratio`).

* :mod:`.base` -- tolerances, :class:`Settings`, :class:`Criterion`, :class:`Info`,
  :class:`Plot`, :class:`CheckResult`;
* :mod:`.context` -- :class:`Context` (the model, renderer, scene, meshes and albedos the
  checks share), :func:`pinned`, :func:`blend_identity`, the hooks' types and defaults;
* :mod:`.measure` -- ratios on masks, statistics, rank correlation, turned heads and lights;
* the checks, in the paper's order (:data:`CHECKS`): :mod:`.eq1_lambert`,
  :mod:`.eq5_reflectance`, :mod:`.eq8_identities`, :mod:`.fig13_pose`, :mod:`.sec31_colour`,
  :mod:`.sec32_lights`, :mod:`.shadows`, :mod:`.pbr`, :mod:`.mitsuba`, :mod:`.blender`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from .base import (
    CHANGED,
    PRODUCT_RTOL,
    SHADER_RTOL,
    SUM_RTOL,
    TEXTURE_RTOL,
    ULP,
    CheckResult,
    Criterion,
    Info,
    Plot,
    Settings,
)
from .blender import check_blender
from .context import Context, appearance_texture, blend_identity, default_ratio, default_render, pinned
from .eq1_lambert import analytic_scenes, check_lambert_analytic
from .eq5_reflectance import check_reflectance
from .eq8_identities import check_identities
from .fig13_pose import check_pose
from .measure import MAPPING, rotation_y, turn_key
from .mitsuba import REFERENCE_TARGET, check_mitsuba, reference_lights
from .pbr import check_pbr, quantised_lambert
from .sec31_colour import check_colour
from .sec32_lights import check_light_changes
from .shadows import check_shadows, shadow_scene

__all__ = [
    "Settings",
    "Criterion",
    "Info",
    "Plot",
    "CheckResult",
    "Context",
    "CHECKS",
    "run_checks",
    "pinned",
    "blend_identity",
    "ULP",
    "SHADER_RTOL",
    "PRODUCT_RTOL",
    "SUM_RTOL",
    "TEXTURE_RTOL",
    "CHANGED",
    "REFERENCE_TARGET",
    "MAPPING",
    "default_render",
    "default_ratio",
    "appearance_texture",
    "analytic_scenes",
    "reference_lights",
    "rotation_y",
    "turn_key",
    "shadow_scene",
    "quantised_lambert",
    "check_lambert_analytic",
    "check_reflectance",
    "check_identities",
    "check_pose",
    "check_colour",
    "check_light_changes",
    "check_shadows",
    "check_pbr",
    "check_mitsuba",
    "check_blender",
]

CHECKS: dict[str, Callable[..., CheckResult]] = {
    "eq1_lambert": check_lambert_analytic,
    "eq5_reflectance": check_reflectance,
    "eq8_identities": check_identities,
    "fig13_pose": check_pose,
    "sec31_colour": check_colour,
    "sec32_lights": check_light_changes,
    "shadows": check_shadows,
    "pbr": check_pbr,
    "mitsuba": check_mitsuba,
    "blender": check_blender,
}
"""Every named check, in the order of the paper."""


def run_checks(ctx: Context, names=None, *, on_check: Callable[[str], None] | None = None) -> list[CheckResult]:
    """Run the checks ``names`` (default all of :data:`CHECKS`) and time each."""
    out = []
    for name in names or CHECKS:
        if on_check is not None:
            on_check(name)
        t = time.perf_counter()
        result = CHECKS[name](ctx)
        result.seconds = round(time.perf_counter() - t, 2)
        out.append(result)
    return out
