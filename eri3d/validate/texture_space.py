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
    albedo_b_prime: np.ndarray | None = None  # (N, N, 3) linear: B's albedo times the detail ERI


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
    result.albedo_b_prime = albedo_b_prime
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


def relit_scenes(scene: Scene) -> dict[str, Scene]:
    """The light changes of the lighting-limitation measurement (Section 7): the key light
    turned 40 degrees about the vertical axis, and warm key / cool fill colours."""
    from dataclasses import replace

    key, *rest = scene.lights
    c, s = np.cos(np.radians(40.0)), np.sin(np.radians(40.0))
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    turned = replace(key, direction=rot @ key.direction)
    warm = replace(key, color=(1.0, 0.72, 0.5))
    cool = [replace(light, color=(0.55, 0.7, 1.0)) for light in rest]
    return {"direction": replace(scene, lights=(turned, *rest)), "colour": replace(scene, lights=(warm, *cool))}


def relighting_case(
    studio: Studio,
    person_a: Person,
    person_b: Person,
    case: str,
    expression,
    scene_b: Scene,
    *,
    change: str,
    uvmap: UVMap | None = None,
    mode: str = "single",
) -> list[dict]:
    """The paper's lighting limitation and its 3D fix, on ground truth: B (and the truth B')
    shown under ``scene_b`` while A and A' were captured under the studio's scene.

    Three methods, each scored on the face and the expression's region against the render
    of B' under ``scene_b``:

    * ``texture, ERI under L1``: use (b) with the detail ERI baked under A's lights;
    * ``texture, re-baked under L2``: the same ERI baked again under B's lights (what 3D
      allows and images do not);
    * ``image space``: Steps 2-5 with A, A' rendered under A's lights, B under B's.
    """
    from ..core.points import FeaturePoints
    from ..image.mapping import map_expression

    scene_a = studio.scene
    a_p, a_p_smooth = studio.mesh(person_a, expression), studio.mesh(person_a, expression, wrinkles=False)
    b_smooth = studio.mesh(person_b, expression, wrinkles=False)
    uvmap = uvmap or uv_rasterize(a_p, studio.texture_size)
    albedo_b = studio.albedo(person_b)
    truth = studio.shoot(person_b, expression, scene=scene_b, region_expression=expression)
    geo = studio.shoot(person_b, expression, scene=scene_b, mesh=b_smooth)
    face = truth.mask & geo.mask
    regions = {"face": face, "expression": face & truth.region}
    rows = []
    for method, lights_scene in (("texture, ERI under L1", scene_a), ("texture, re-baked under L2", scene_b)):
        r = detail_ratio(a_p_smooth, a_p, lights_scene.lights, uvmap, ambient=lights_scene.ambient, mode=mode)
        alb = fill_gutters(apply_texture_ratio(albedo_b, r), uvmap.coverage)
        eri = studio.shoot(person_b, expression, scene=scene_b, mesh=b_smooth.with_texture(alb))
        rows += _rows(
            case, method, change, compare_to_truth(case, "lambert", geo.display, eri.display, truth.display, regions)
        )
    a = studio.shoot(person_a, "neutral")
    ap = studio.shoot(person_a, expression)
    b = studio.shoot(person_b, "neutral", scene=scene_b)
    used = a.visible & ap.visible & b.visible
    names = tuple(n for n, u in zip(studio.point_names, used) if u)
    pts = [FeaturePoints(names, shot.points[used]) for shot in (a, ap, b)]
    res = map_expression(a.linear, ap.linear, b.linear, *pts, mode=mode, face_masks=(a.mask, ap.mask))
    img_face = face & b.mask
    rows += _rows(
        case,
        "image space",
        change,
        compare_to_truth(
            case,
            "lambert",
            _display(res.b_geometric),
            _display(res.b_prime),
            truth.display,
            {"face": img_face, "expression": img_face & truth.region},
        ),
    )
    return rows


def seam_pixels(face_id: np.ndarray, faces: np.ndarray, *, width: int = 2) -> np.ndarray:
    """(H, W) bool: pixels within ``width`` px of a UV seam in a render, i.e. of a pixel
    showing another UV island (from the render's ``face_id`` pass)."""
    from scipy import ndimage

    from ..texture.gutters import island_of_faces

    isl = np.where(face_id >= 0, island_of_faces(faces)[np.maximum(face_id, 0)], -1)
    grow = np.ones((2 * width + 1, 2 * width + 1), bool)
    lo = ndimage.grey_erosion(np.where(isl >= 0, isl, np.iinfo(np.int64).max), footprint=grow)
    hi = ndimage.grey_dilation(isl, footprint=grow)
    return (isl >= 0) & ((lo != isl) | (hi != isl)) & (lo != np.iinfo(np.int64).max)


def seam_visibility(
    studio: Studio, person_a: Person, person_b: Person, expression, *, width: int = 2, uvmap: UVMap | None = None
) -> dict:
    """Are UV seams visible in B'? Both uses rendered from the front and compared with the
    lit render of B' (with wrinkles): (a) ``texture_B'`` (lighting baked in) shown unlit on
    B's expression geometry, (b) the detail ERI in B's albedo on the smooth expression.
    Returns, per use, the mean absolute error (linear) and PSNR (display) on face pixels
    within ``width`` px of a UV seam and on all other face pixels."""
    from ..core.metrics import masked_psnr

    scene = studio.scene
    a, a_p = studio.mesh(person_a, "neutral"), studio.mesh(person_a, expression)
    a_p_smooth = studio.mesh(person_a, expression, wrinkles=False)
    b, b_truth = studio.mesh(person_b, "neutral"), studio.mesh(person_b, expression)
    b_smooth = studio.mesh(person_b, expression, wrinkles=False)
    uvmap = uvmap or uv_rasterize(a_p, studio.texture_size)
    albedo_b = studio.albedo(person_b)
    truth = studio.shoot(person_b, expression)
    r_app = bake_ratio(a, a_p, scene.lights, uvmap, ambient=scene.ambient)
    tex = apply_texture_ratio(albedo_b * bake_irradiance(b, uvmap, scene.lights, scene.ambient), r_app)
    unlit = Scene(scene.camera, lights=(), ambient=(1.0, 1.0, 1.0))
    mesh_a = b_truth.with_texture(fill_gutters(tex, uvmap.coverage))
    shot_a = studio.shoot(person_b, expression, scene=unlit, mesh=mesh_a)
    r = detail_ratio(a_p_smooth, a_p, scene.lights, uvmap, ambient=scene.ambient)
    mesh_b = b_smooth.with_texture(fill_gutters(apply_texture_ratio(albedo_b, r), uvmap.coverage))
    shot_b = studio.shoot(person_b, expression, mesh=mesh_b)
    ids = scene.render(studio.renderer, b_truth, passes=("face_id",)).face_id
    out = {}
    for use, shot in (("a", shot_a), ("b", shot_b)):
        face = truth.mask & shot.mask
        near = seam_pixels(ids, b_truth.faces, width=width) & face
        out[f"{use}_seam_pixels"], out[f"{use}_other_pixels"] = int(near.sum()), int((face & ~near).sum())
        for name, m in (("seam", near), ("other", face & ~near)):
            out[f"{use}_mae_{name}"] = float(np.abs(shot.linear - truth.linear)[m].mean())
            out[f"{use}_psnr_{name}"] = masked_psnr(shot.display, truth.display, m)
    return out


def projection_error(
    studio: Studio, person: Person, expression, *, yaws=(0.0,), texture_size: int = 1024, render_size: int | None = None
) -> dict:
    """The ERI projected from renders (A and A' from cameras at ``yaws`` degrees) against the
    baked ERI: median / p90 / p99 of |R_projected - R_baked| over texels seen by some view
    (all, and those seen head-on, normal within 30 degrees of a view), and the fraction of
    skin texels seen."""
    from ..texture.bake import ratio_of
    from ..texture.project import View, project_to_uv

    a, a_p = studio.mesh(person, "neutral"), studio.mesh(person, expression)
    uvmap = uv_rasterize(a, texture_size)
    scene = studio.scene
    size = render_size or scene.camera.width
    baked = bake_ratio(a, a_p, scene.lights, uvmap, ambient=scene.ambient)
    views_a, views_ap = [], []
    head_on = np.zeros(uvmap.face_id.shape, bool)
    normals = uvmap.normals(a)
    for yaw in yaws:
        cam = front_camera(size, yaw_deg=yaw)
        s = scene.with_camera(cam)
        views_a.append(View.from_render(cam, s.render(studio.renderer, a, albedo=False, passes=("depth",))))
        views_ap.append(View.from_render(cam, s.render(studio.renderer, a_p, albedo=False, passes=("depth",))))
        eye = cam.pose[:3, 3]
        to_eye = eye - uvmap.positions(a)
        cos = np.einsum("ijk,ijk->ij", normals, to_eye) / np.maximum(np.linalg.norm(to_eye, axis=-1), 1e-12)
        head_on |= cos > np.cos(np.radians(30.0))
    pa = project_to_uv(uvmap, a, views_a)
    pap = project_to_uv(uvmap, a_p, views_ap)
    proj = ratio_of(pap.texture, pa.texture, pa.seen & pap.seen, baked.mode)
    skin = uvmap.coverage & (studio.model.texel_map(texture_size)[1] == 0)
    out = {"views": len(yaws), "texture_size": texture_size, "render_size": size}
    both = proj.valid & baked.valid
    out["seen_fraction"] = float((both & skin).sum() / skin.sum())
    for name, m in (("all", both), ("head_on", both & head_on)):
        err = np.abs(proj.ratio - baked.ratio)[m]
        out[f"median_{name}"], out[f"p90_{name}"], out[f"p99_{name}"] = (
            float(v) for v in np.percentile(err, [50, 90, 99])
        )
    return out
