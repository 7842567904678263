"""Texture-space ERIs measured against rendered ground truth (the paper's Section 6).

For one expression mapped from person A to person B, :func:`evaluate_texture_case` runs
both uses of :mod:`eri3d.texture.mapping` and scores each against its own ground truth:

* (a) appearance textures: ``texture_B' = R x texture_B`` against
  ``albedo_B x shading_B'``, in texture space (skin texels, and the expression's region
  texels) and in unlit renders on B's expression geometry;
* (b) shaded models: ``albedo_B x R_detail`` rendered on B's smooth expression against the
  render of B' with wrinkles, in Lambert renders from each view;

with the *geometry only* result as the baseline each time (B's texture unchanged on the
expression geometry; B's smooth expression with its own albedo). Scores are PSNR (dB) and
SSIM of display-encoded (sRGB) images on masks, as :mod:`eri3d.validate.scoring`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..core.color import linear_to_srgb
from ..faces.regions import expression_region_mask
from ..render.scene import Scene, front_camera
from ..texture.bake import bake_irradiance, bake_ratio
from ..texture.gutters import fill_gutters
from ..texture.mapping import apply_texture_ratio, detail_ratio
from ..texture.rasterize import UVMap, uv_rasterize
from .groundtruth import Person, Studio
from .scoring import compare_to_truth

__all__ = ["TextureCase", "evaluate_texture_case", "VIEWS"]

VIEWS = {"front": 0.0, "three_quarter": 35.0}
"""Camera yaw (degrees) of the views the texture-space results are rendered from."""


@dataclass
class TextureCase:
    """Scores (``rows``: dicts with case, method, view, region, pixels, PSNR/SSIM of
    geometry only and with the ERI) and pictures (``images``: name -> (H, W, 3) float32
    display-encoded in [0, 1]) of one texture-space case."""

    rows: list[dict] = field(default_factory=list)
    images: dict[str, np.ndarray] = field(default_factory=dict)
    eri: np.ndarray | None = None  # the detail ERI (b), (N, N) or (N, N, 3)
    appearance_eri: np.ndarray | None = None  # the ERI of use (a)


def _display(linear):
    return linear_to_srgb(np.clip(linear, 0.0, 1.0))


def _rows(case, method, view, scores):
    out = []
    for s in scores:
        row = asdict(s)
        row.update(case=case, method=method, view=view)
        row.pop("shading")
        out.append(row)
    return out


def evaluate_texture_case(
    studio: Studio,
    person_a: Person,
    person_b: Person,
    case: str,
    expression,
    target_base="neutral",
    truth_expression=None,
    *,
    views=VIEWS,
    scene_b: Scene | None = None,
    uvmap: UVMap | None = None,
) -> TextureCase:
    """Both texture-space uses for one case, scored (see the module docstring).

    ``expression`` is A's expression (a preset name); B shows ``target_base`` and its truth
    is ``truth_expression`` (default ``expression``; a tuple composes presets). The ERIs are
    baked under the studio's scene; B is shown under ``scene_b`` (default the same) -- a
    different ``scene_b`` is the paper's lighting limitation (Section 7), see
    :func:`eri3d.validate.texture_space.relighting_cases`.
    """
    truth_expression = expression if truth_expression is None else truth_expression
    scene_a = studio.scene
    scene_b = scene_b or scene_a
    model = studio.model
    a, a_p = studio.mesh(person_a, "neutral"), studio.mesh(person_a, expression)
    a_p_smooth = studio.mesh(person_a, expression, wrinkles=False)
    b = studio.mesh(person_b, target_base)
    b_truth = studio.mesh(person_b, truth_expression)
    b_smooth = studio.mesh(person_b, truth_expression, wrinkles=False)
    uvmap = uvmap or uv_rasterize(a, studio.texture_size)
    albedo_b = studio.albedo(person_b)
    skin = uvmap.coverage & (model.texel_map(uvmap.size)[1] == model.part_names.index("skin"))
    region_tex = expression_region_mask(model, expression, uvmap.size) & skin
    result = TextureCase()

    # (a) appearance textures, lighting baked in, shown unlit on B's expression geometry
    r_app = bake_ratio(a, a_p, scene_a.lights, uvmap, ambient=scene_a.ambient)
    tex_b = albedo_b * bake_irradiance(b, uvmap, scene_b.lights, scene_b.ambient)
    tex_b_prime = apply_texture_ratio(tex_b, r_app)
    tex_truth = albedo_b * bake_irradiance(b_truth, uvmap, scene_b.lights, scene_b.ambient)
    scores = compare_to_truth(
        case,
        "texture",
        _display(tex_b),
        _display(tex_b_prime),
        _display(tex_truth),
        {"face": skin, "expression": region_tex},
    )
    result.rows += _rows(case, "appearance (a)", "texture", scores)
    result.appearance_eri = r_app.ratio

    # (b) shaded models: the detail ERI as a wrinkle map on B's smooth expression
    r_detail = detail_ratio(a_p_smooth, a_p, scene_a.lights, uvmap, ambient=scene_a.ambient)
    result.eri = r_detail.ratio
    albedo_b_prime = fill_gutters(apply_texture_ratio(albedo_b, r_detail), uvmap.coverage)
    result.images["albedo_b_prime"] = _display(albedo_b_prime)
    for view, yaw in views.items():
        scene = scene_b.with_camera(front_camera(scene_a.camera.width, yaw_deg=yaw))
        truth = studio.shoot(person_b, truth_expression, scene=scene, region_expression=expression)
        geo = studio.shoot(person_b, truth_expression, scene=scene, mesh=b_smooth)
        eri = studio.shoot(person_b, truth_expression, scene=scene, mesh=b_smooth.with_texture(albedo_b_prime))
        face = truth.mask & geo.mask
        scores = compare_to_truth(
            case, "lambert", geo.display, eri.display, truth.display, {"face": face, "expression": face & truth.region}
        )
        result.rows += _rows(case, "shaded (b)", view, scores)
        result.images[f"{view}_geometry"] = geo.display
        result.images[f"{view}_eri"] = eri.display
        result.images[f"{view}_truth"] = truth.display
        # (a) in renders: unlit (ambient 1, no lights) on B's expression geometry
        unlit = Scene(scene.camera, lights=(), ambient=(1.0, 1.0, 1.0))
        tb = fill_gutters(tex_b, uvmap.coverage)
        shots = [
            studio.shoot(person_b, truth_expression, scene=unlit, mesh=b_truth.with_texture(t))
            for t in (tb, fill_gutters(tex_b_prime, uvmap.coverage), fill_gutters(tex_truth, uvmap.coverage))
        ]
        face_a = shots[0].mask & shots[2].mask
        scores = compare_to_truth(
            case,
            "unlit",
            shots[0].display,
            shots[1].display,
            shots[2].display,
            {"face": face_a, "expression": face_a & truth.region},
        )
        result.rows += _rows(case, "appearance (a)", view, scores)
    return result
