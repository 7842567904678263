"""The main job: the paper's figures from the built-in faces, in image space and in texture
space, every result scored against rendered ground truth.

For each case (an expression of :data:`CASES`):

* **Image space** (the paper's Steps 1-5), per shading model: A = person A neutral, A' =
  A with the expression (wrinkles included), B = person B neutral (or smiling, for Figure
  8's frown on a smile), and the ground truth B' = B with the expression, rendered under
  one scene (:func:`eri3d.render.default_scene`). Feature points are the 68 landmarks
  plus support points (:func:`eri3d.faces.support_points`) projected into each image;
  Steps 2-5 run through :func:`eri3d.image.mapping.map_expression` with Section 4
  filtering and the renders' face masks. B_g (warp only) and B' (with the ERI) are scored.
* **Texture space** (Section 6, :mod:`eri3d.validate.texture_space`): the ERI baked in UV,
  both uses -- (a) appearance textures, (b) the detail ERI as a wrinkle map on B's smooth
  expression -- scored in texture space and in front and 3/4 renders.

Then the paper's lighting limitation (Section 7) and its 3D fix (the ERI re-baked under
B's lights), a 3D viewer of B' (geometry only | with ERI | ground truth), and, beyond the
paper, B's per-blendshape wrinkle maps (:mod:`eri3d.texture.wrinklemaps`) composed at
each case's weights against the wrinkled mesh, and driven by a real photo
(``skimage.data.astronaut()``, public domain) when the ``landmarks`` extra is installed.

The image-space ERI mode defaults to ``"luma"`` (the Y ratio applied to R, G and B, reading
(ii) of Section 3.2; under the demo's white lights it equals ``"single"`` in the wrinkle
regions, ``scripts/studies/ratio_modes.py`` compares the modes). Scores are computed on
display-encoded images in [0, 1]: exact-Lambert renders (linear float, 3x supersampled)
clipped and sRGB-encoded; pyrender's PBR renders its own 8-bit gamma-2.2 output. The mappings run in linear light.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ..core.points import FeaturePoints
from ..image.mapping import map_expression
from ..render.renderer import linear_to_pbr
from ..render.scene import default_scene
from ..validate.groundtruth import Person, Studio
from ..validate.scoring import CaseScores, compare_to_truth
from ..validate.texture_space import TextureCase, evaluate_texture_case, relighting_case, relit_scenes


@dataclass(frozen=True)
class Case:
    """One row of the demo: ``expression`` (A') mapped onto B showing ``target_base``;
    the ground truth is B with ``truth`` (a preset name or a list composed by adding)."""

    name: str
    expression: str
    target_base: str = "neutral"
    truth: str | tuple[str, ...] | None = None

    @property
    def truth_expression(self):
        return self.truth if self.truth is not None else self.expression


CASES: tuple[Case, ...] = (
    Case("smile", "smile"),
    Case("sad", "sad"),
    Case("frown", "frown"),
    Case("raised_eyebrows", "raised_eyebrows"),
    Case("thinking", "thinking"),
    Case("frown_on_smile", "frown", target_base="smile", truth=("smile", "frown")),
)


@dataclass(frozen=True)
class DemoSettings:
    """What the demo renders. ``quick`` settings (:meth:`quick`) are for the test suite."""

    size: int = 512
    subdivisions: int = 2
    identity_a: str = "erik"
    identity_b: str = "diego"
    tone_a: str | None = None  # None: the identity's own tone
    tone_b: str | None = None
    texture_size: int = 1024
    seed: int = 0
    mode: str = "luma"
    shadings: tuple[str, ...] = ("lambert", "pbr")
    cases: tuple[Case, ...] = CASES
    texture_space: bool = True
    relighting: tuple[str, ...] = ("smile", "frown")  # cases measured under changed lights
    viewer_case: str | None = "smile"  # the case shown in the 3D viewer (None: no viewer)
    supersample: int = 3
    validation: bool = True  # run `eri3d validate --quick` and show its summary
    wrinkle_maps: bool = True  # B's wrinkle maps composed per case, and driven by a photo
    wrinkle_figure_case: str = "frown_on_smile"  # the case whose renders are shown

    @classmethod
    def quick(cls, **kw) -> DemoSettings:
        return cls(**{"size": 256, "texture_size": 512, **kw})

    @property
    def person_a(self) -> Person:
        return Person(self.identity_a, self.tone_a, self.seed)

    @property
    def person_b(self) -> Person:
        return Person(self.identity_b, self.tone_b, self.seed + 1)

    def studio(self, **kw) -> Studio:
        """The studio these settings render with (default scene at ``size``)."""
        kw = {"supersample": self.supersample, **kw}
        return Studio(default_scene(self.size), subdivisions=self.subdivisions, texture_size=self.texture_size, **kw)

    def steps(self) -> int:
        """How many progress steps :func:`run_demo` reports."""
        n = len(self.cases) * len(self.shadings)
        if self.texture_space:
            n += len(self.cases) + 2 * len(self.relighting) + (self.viewer_case is not None)
        return n + (len(_validation_checks()) if self.validation else 0) + 2 * self.wrinkle_maps


@dataclass
class CaseOutput:
    """Images of one case and shading, all (H, W, 3) display-encoded float32 in [0, 1]
    except ``ratio`` (the ERI, linear ratio) and ``weight`` (H, W) in [0, 1]."""

    case: Case
    shading: str
    a: np.ndarray
    a_prime: np.ndarray
    b: np.ndarray
    b_geometric: np.ndarray
    b_eri: np.ndarray
    truth: np.ndarray
    ratio: np.ndarray
    weight: np.ndarray
    scores: list[CaseScores] = field(default_factory=list)


def _display(linear: np.ndarray, shading: str) -> np.ndarray:
    """Linear light -> the display encoding of ``shading``'s renders, clipped to [0, 1]."""
    from ..core.color import linear_to_srgb

    return linear_to_srgb(np.clip(linear, 0.0, 1.0)) if shading == "lambert" else linear_to_pbr(linear)


def run_case(studio: Studio, settings: DemoSettings, case: Case, shading: str) -> CaseOutput:
    """Render A, A', B, B'_true for ``case``, run Steps 2-5 and score the results."""
    pa, pb = settings.person_a, settings.person_b
    a = studio.shoot(pa, "neutral", shading)
    a_prime = studio.shoot(pa, case.expression, shading)
    b = studio.shoot(pb, case.target_base, shading)
    truth = studio.shoot(pb, case.truth_expression, shading, region_expression=case.expression)
    used = a.visible & a_prime.visible & b.visible
    names = tuple(n for n, u in zip(studio.point_names, used) if u)
    pts = [FeaturePoints(names, shot.points[used]) for shot in (a, a_prime, b)]
    result = map_expression(
        a.linear, a_prime.linear, b.linear, *pts, mode=settings.mode, face_masks=(a.mask, a_prime.mask)
    )
    bg = _display(result.b_geometric, shading)
    eri = _display(result.b_prime, shading)
    face = truth.mask & b.mask
    out = CaseOutput(
        case, shading, a.display, a_prime.display, b.display, bg, eri, truth.display, result.ratio, result.weight
    )
    out.scores = compare_to_truth(
        case.name, shading, bg, eri, truth.display, {"face": face, "expression": face & truth.region}
    )
    return out


@dataclass
class DemoResult:
    """Everything the demo made: ``image`` (one :class:`CaseOutput` per case and shading),
    ``texture`` (case name -> :class:`~eri3d.validate.texture_space.TextureCase`),
    ``relighting`` (score rows of the lighting limitation), ``viewer`` (variant name ->
    GLB bytes of B' for the 3D viewer, or empty)."""

    settings: DemoSettings
    image: list[CaseOutput] = field(default_factory=list)
    texture: dict[str, TextureCase] = field(default_factory=dict)
    relighting: list[dict] = field(default_factory=list)
    viewer: dict[str, bytes] = field(default_factory=dict)
    validation: list = field(default_factory=list)  # eri3d.validate.checks.CheckResult, quick setting
    wrinkles: WrinkleSection | None = None


@dataclass
class WrinkleSection:
    """B's wrinkle maps in the demo. ``rows``: per case, texture-space shading PSNR (dB,
    data range 1) in the driven wrinkle regions of geometry only and of the composed maps
    against the wrinkled mesh (:func:`~eri3d.texture.wrinklemaps.composition_error`);
    ``picture`` (display-encoded float32) the renders of ``case`` (geometry only | maps |
    wrinkled mesh) with their score ``rows`` in ``picture_rows``; ``photo`` the same
    driven by the astronaut photo (``weights``, ``detection`` and ``picture`` images,
    ``rows``), or None with the reason in ``photo_skipped``."""

    identity: str
    rows: list[dict]
    case: str
    picture: np.ndarray
    picture_rows: list[dict]
    photo: dict | None = None
    photo_skipped: str | None = None
    viewer_html: str | None = None


def astronaut_photo() -> np.ndarray:
    """(512, 512, 3) float32 linear: ``skimage.data.astronaut()`` (public domain, ships with scikit-image)."""
    from skimage import data

    from ..core.color import srgb_to_linear

    return srgb_to_linear(data.astronaut() / 255.0).astype(np.float32)


def run_wrinkle_section(studio: Studio, settings: DemoSettings, step=lambda label: None) -> WrinkleSection:
    """Bake B's wrinkle maps, compose them at every case's weights, render one case and
    the astronaut photo's expression (see :class:`WrinkleSection`)."""
    from ..io.detect import LandmarksUnavailableError
    from ..texture.wrinkle_export import encode_wrinkle_glb
    from ..texture.wrinklemaps import bake_wrinkle_maps, compose, composition_error
    from .from_photo import PhotoExpression, detection_picture, wrinkle_panels
    from .wrinkle_viewer import wrinkle_viewer_html

    model, pb = studio.model, settings.person_b
    ident = pb.identity_spec()
    maps = bake_wrinkle_maps(model, ident, size=settings.texture_size, subdivisions=settings.subdivisions)
    albedo = studio.albedo(pb)
    rows = []
    for case in settings.cases:
        err = composition_error(model, maps, model.expression_weights(case.truth_expression), modes=("product",))
        if "all" in err:
            rows.append(
                {
                    "case": case.name,
                    "PSNR geometry only (dB)": err["all"]["geometry"],
                    "PSNR wrinkle maps (dB)": err["all"]["product"],
                }
            )
    case = next((c for c in settings.cases if c.name == settings.wrinkle_figure_case), settings.cases[0])
    w = model.expression_weights(case.truth_expression)
    front = {"front": 0.0}
    picture_rows, picture, _ = wrinkle_panels(
        model, ident, w, albedo, compose(maps, w), size=settings.size, subdivisions=settings.subdivisions, views=front
    )
    section = WrinkleSection(str(pb.identity), rows, case.name, picture, picture_rows)
    glb = encode_wrinkle_glb(model, maps, albedo=albedo, subdivisions=0)  # the base mesh: a 2.7 MB page, not 8
    section.viewer_html = wrinkle_viewer_html(
        glb, title=f"eri3d wrinkle maps: {pb.identity}", back=("index.html", "back to the report")
    )
    step("wrinkle maps")
    try:
        from ..faces.driver import load_driver_calibration, weights_from_scores
        from ..io.detect import detect_face

        photo = astronaut_photo()
        found = detect_face(photo, name="astronaut")
    except LandmarksUnavailableError as exc:
        section.photo_skipped = str(exc)
    else:
        names = model.blendshape_names  # the command's default driver: the shipped calibration
        pw = weights_from_scores(found.blendshapes, names, calibration=load_driver_calibration(names=names))
        expr = PhotoExpression(pw, found.blendshapes, None, [photo], [found.points.xy], {"name": "calibrated"})
        prow, ppic, _ = wrinkle_panels(
            model, ident, pw, albedo, compose(maps, pw), size=settings.size, subdivisions=settings.subdivisions,
            views=front,
        )  # fmt: skip
        section.photo = {
            "weights": pw,
            "detection": detection_picture(expr, height=settings.size),
            "picture": ppic,
            "rows": prow,
        }
    step("driven by a photo")
    return section


def _validation_checks() -> list[str]:
    from ..validate.checks import CHECKS

    return list(CHECKS)


def viewer_glbs(studio: Studio, settings: DemoSettings, case: Case, tc: TextureCase, *, size: int = 512) -> dict:
    """B' of ``case`` as light GLBs (:func:`eri3d.app.viewer.compact_glb`) for the report's
    viewer: geometry only (B's smooth expression, own albedo) and with the detail ERI (same
    geometry, new albedo), both at subdivision level 1 (the ERI carries the creases in the
    texture), and the ground truth (wrinkled, the studio's level, which the creases need);
    textures reduced to ``size`` texels."""
    import cv2

    from .viewer import compact_glb

    pb = settings.person_b
    expr = list(case.truth_expression) if isinstance(case.truth_expression, tuple) else case.truth_expression
    smooth = studio.model.mesh(pb.identity_spec(), expr, subdivisions=1, wrinkles=False, albedo=studio.albedo(pb))
    truth = studio.mesh(pb, case.truth_expression)

    def small(tex):
        return cv2.resize(tex, (size, size), interpolation=cv2.INTER_AREA) if tex.shape[0] > size else tex

    return {
        "geometry only": compact_glb(smooth.with_texture(small(smooth.texture))),
        "with ERI": compact_glb(smooth.with_texture(small(tc.albedo_b_prime))),
        "ground truth": compact_glb(truth.with_texture(small(truth.texture))),
    }


def run_demo(
    settings: DemoSettings = DemoSettings(),
    *,
    on_step: Callable[[str], None] | None = None,
    studio: Studio | None = None,
) -> DemoResult:
    """Every case of ``settings``: image space under every shading model, then texture
    space, the lighting limitation and the viewer's GLBs. ``on_step(label)`` is called
    after each of :meth:`DemoSettings.steps` steps, e.g. to advance a progress bar."""
    studio = studio or settings.studio()
    step = on_step or (lambda label: None)
    out = DemoResult(settings)
    for case in settings.cases:
        for shading in settings.shadings:
            out.image.append(run_case(studio, settings, case, shading))
            step(f"{case.name} ({shading})")
    if settings.validation:
        from ..validate.checks import Context, Settings, run_checks

        ctx = Context(Settings.quick(), model=studio.model, renderer=studio.renderer)
        out.validation = run_checks(ctx, on_check=lambda name: step(f"validate: {name}"))
    if settings.wrinkle_maps:
        out.wrinkles = run_wrinkle_section(studio, settings, step)
    if not settings.texture_space:
        return out
    pa, pb = settings.person_a, settings.person_b
    for case in settings.cases:
        out.texture[case.name] = evaluate_texture_case(
            studio, pa, pb, case.name, case.expression, case.target_base, case.truth_expression
        )
        step(f"{case.name} (texture space)")
    for name in settings.relighting:
        for change, scene in relit_scenes(studio.scene).items():
            out.relighting += relighting_case(
                studio, pa, pb, name, name, scene, change=change, mode="rgb" if change == "colour" else "single"
            )
            step(f"{name} (lights changed: {change})")
    if settings.viewer_case is not None:
        case = next(c for c in settings.cases if c.name == settings.viewer_case)
        out.viewer = viewer_glbs(studio, settings, case, out.texture[case.name])
        step("3D viewer")
    return out


def scores_table(outputs: Sequence[CaseOutput]) -> list[dict]:
    """All image-space scores as plain dicts (one per case, shading and region)."""
    return [asdict(s) for o in outputs for s in o.scores]


def texture_rows(result: DemoResult) -> list[dict]:
    """All texture-space score rows (case, method, view, region, ...)."""
    return [row for tc in result.texture.values() for row in tc.rows]
