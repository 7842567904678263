"""The main job: the paper's Section 5 figures from the built-in faces, with ground truth.

For each case (an expression of :data:`CASES`) and each shading model, four renders under
the same fixed lights and camera (:func:`demo_camera`, :data:`DEMO_LIGHTS`):

* A  = person A neutral,        A' = person A with the expression (wrinkles included),
* B  = person B neutral (or smiling, for Figure 8's frown on a smile),
* B'_true = person B with the expression: the ground truth the 2D method never sees.

Feature points are the model's 68 landmarks plus support points on the forehead, scalp,
temples and cheeks (:func:`support_points`), projected into each image (Step 1,
automatic; only points visible in A, A' and B are used). Steps 2-5 run through
:func:`eri3d.image_mapping.map_expression` with Section 4 filtering and the renders' face
masks, so background and silhouette pixels carry no ratio. B_g (geometric warp only) and B' (with the ERI) are scored against the
ground truth with PSNR and SSIM on the face mask and on the expression's region (where its
wrinkles are).

The ERI mode defaults to ``"single"``: the lights are white, so one ratio is exact
(Section 3.1) and, applied to all channels, it scales the linear RGB as shading does.
The paper's ``"luma"`` mode (scale Y, keep U and V) was designed for gamma-encoded
photographs; in linear light, keeping U and V while Y changes shifts hue, which measured
0.05-1.1 dB worse than ``"single"`` in the wrinkle regions (quick setting, erik -> diego).

Scores are computed on display-encoded images in [0, 1]: the exact-Lambert renders
(linear float) are clipped to [0, 1] and sRGB-encoded; pyrender's PBR renders are its own
8-bit gamma-2.2 output. The 2D mapping itself always runs in linear light (PBR output is
decoded with ``c ** 2.2`` first).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from .camera import Camera, look_at
from .color import linear_to_srgb
from .faces import FaceModel, load_face_model
from .image_mapping import map_expression
from .landmarks import LANDMARK_NAMES, project_landmarks
from .metrics import masked_psnr, masked_ssim
from .points import FeaturePoints
from .render import DirectionalLight, Renderer, shared_renderer
from .wrinkles import wrinkle_region

PBR_GAMMA = 2.2
"""pyrender's PBR shader encodes its output with ``pow(c, 1/2.2)``."""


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

DEMO_LIGHTS = (
    DirectionalLight(direction=(0.45, -0.55, -1.0), intensity=0.85),  # key: upper left, front
    DirectionalLight(direction=(-0.7, -0.1, -1.0), intensity=0.3),  # fill from the right
)
DEMO_AMBIENT = (0.06, 0.06, 0.06)


def demo_camera(size: int) -> Camera:
    """The fixed camera: perspective, 20 degrees vertical field of view, 0.72 m in front
    of the face, looking at the middle of the face; ``size`` x ``size`` pixels."""
    return Camera(size, size, pose=look_at([0.0, 0.01, 0.72], [0.0, 0.01, 0.0]), yfov=np.deg2rad(20.0))


@dataclass(frozen=True)
class DemoSettings:
    """What the demo renders. ``quick`` settings (:meth:`quick`) are for the test suite."""

    size: int = 512
    subdivisions: int = 2
    person_a: str = "erik"
    person_b: str = "diego"
    tone_a: str | None = None  # None: the identity's own tone
    tone_b: str | None = None
    texture_size: int = 1024
    seed: int = 0
    mode: str = "single"
    shadings: tuple[str, ...] = ("lambert", "pbr")
    cases: tuple[Case, ...] = CASES

    @classmethod
    def quick(cls, **kw) -> "DemoSettings":
        return cls(**{"size": 256, "texture_size": 512, **kw})


@dataclass
class Shot:
    """One render: ``linear`` (H, W, 3) float32 linear light, ``display`` (H, W, 3) float32
    display-encoded in [0, 1], ``mask`` (H, W) bool, ``points`` landmark pixels (L, 2),
    ``visible`` (L,) bool, ``region`` (H, W) bool or None (pixels showing a wrinkle region)."""

    linear: np.ndarray
    display: np.ndarray
    mask: np.ndarray
    points: np.ndarray
    visible: np.ndarray
    region: np.ndarray | None = None


@dataclass
class CaseScores:
    """Scores of one case under one shading model (dB for PSNR, SSIM in [-1, 1])."""

    case: str
    shading: str
    region: str  # "face" or "expression"
    pixels: int
    psnr_geometric: float
    psnr_eri: float
    ssim_geometric: float
    ssim_eri: float


@dataclass
class CaseOutput:
    """Images of one case and shading, all (H, W, 3) display-encoded float32 in [0, 1]
    except ``ratio`` (the ERI, linear ratio) and ``weight`` (H, W) in [0, 1]."""

    case: Case
    shading: str
    b: np.ndarray
    b_geometric: np.ndarray
    b_eri: np.ndarray
    truth: np.ndarray
    ratio: np.ndarray
    weight: np.ndarray
    scores: list[CaseScores] = field(default_factory=list)


SUPPORT_SPACING = 0.022
"""Grid spacing (metres) of the support points added to the 68 landmarks."""


def support_points(model: FaceModel, spacing: float = SUPPORT_SPACING, clearance: float = 0.012) -> np.ndarray:
    """Base-mesh vertex indices of extra feature points covering the front of the head.

    The 68 landmarks (:mod:`eri3d.landmarks`) stop at the brows and the jaw; without points
    on the forehead, scalp, temples and neck, the warps of A and A' stretch the same
    triangles differently there and misalign a region that did not move. These are the
    front-facing skin vertices nearest a square grid (``spacing`` metres) in the
    canonical head's frontal projection, at least ``clearance`` metres from every landmark.
    Like the landmarks, they are vertex indices, so they follow identities and expressions.
    """
    from .subdivision import vertex_normals

    lv = model.level(0)
    p = model.canonical_positions(0)[lv.topology.weld]
    n = vertex_normals(model.canonical_positions(0), lv.topology.weld[lv.topology.faces])[lv.topology.weld]
    ok = (lv.part == 0) & (n[:, 2] > 0.35)
    landmarks = p[model.landmark_indices, :2]
    lo, hi = p[ok, :2].min(axis=0), p[ok, :2].max(axis=0)
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], spacing), np.arange(lo[1], hi[1], spacing))
    grid = np.c_[gx.ravel(), gy.ravel()] + spacing / 2
    cand = np.flatnonzero(ok)
    d = np.linalg.norm(p[cand, None, :2] - grid[None], axis=2)
    pick = cand[np.argmin(d, axis=0)]
    close = d.min(axis=0) < spacing / 3
    far = np.linalg.norm(p[pick, None, :2] - landmarks[None], axis=2).min(axis=1) > clearance
    return np.unique(pick[close & far])


class DemoScene:
    """Renders faces of one model under the demo's fixed camera and lights."""

    def __init__(self, settings: DemoSettings, model: FaceModel | None = None, renderer: Renderer | None = None):
        from .albedo import skin_albedo

        self.settings = settings
        self.model = model or load_face_model()
        self.renderer = renderer or shared_renderer(settings.size, settings.size)
        self.camera = demo_camera(settings.size)
        tone_a = settings.tone_a or self.model.identity_tone(settings.person_a)
        tone_b = settings.tone_b or self.model.identity_tone(settings.person_b)
        self.albedo = {
            settings.person_a: skin_albedo(tone_a, seed=settings.seed, size=settings.texture_size),
            settings.person_b: skin_albedo(tone_b, seed=settings.seed + 1, size=settings.texture_size),
        }
        self.landmark_index = np.r_[self.model.landmark_indices, support_points(self.model)]
        self.point_names = LANDMARK_NAMES + tuple(
            f"support_{i}" for i in range(len(self.landmark_index) - len(LANDMARK_NAMES)))
        self._meshes: dict = {}

    def mesh(self, person: str, expression):
        key = (person, expression)
        if key not in self._meshes:
            self._meshes[key] = self.model.mesh(
                person, list(expression) if isinstance(expression, tuple) else expression,
                subdivisions=self.settings.subdivisions, albedo=self.albedo[person],
            )
        return self._meshes[key]

    def region_vertices(self, expression) -> np.ndarray:
        """Bool (V,) over split vertices: inside a wrinkle region that ``expression`` drives."""
        weights = self.model.expression_weights(expression)
        canonical = self.model.canonical_positions(self.settings.subdivisions)
        lv = self.model.level(self.settings.subdivisions)
        skin = lv.part == self.model.part_names.index("skin")
        return wrinkle_region(canonical, weights)[lv.topology.weld] & skin

    def shoot(self, person: str, expression, shading: str, region_expression=None) -> Shot:
        mesh = self.mesh(person, expression)
        res = self.renderer.render(
            mesh, self.camera, DEMO_LIGHTS, shading=shading, ambient=DEMO_AMBIENT,
            passes=("depth", "face_id", "bary"),
        )
        if shading == "lambert":
            linear = res.color
            display = _encode(linear, shading)
        else:
            display = res.color
            linear = (display.astype(np.float32) ** np.float32(PBR_GAMMA)).astype(np.float32)
        xy, visible = project_landmarks(mesh.vertices[self.landmark_index], self.camera, res.depth)
        region = None
        if region_expression is not None:
            inside = self.region_vertices(region_expression)
            covered = res.face_id >= 0
            corner = mesh.faces[np.where(covered, res.face_id, 0)]
            weight = (inside[corner] * res.bary).sum(axis=-1)
            region = covered & (weight >= 0.5)
        return Shot(linear, display, res.mask, xy, visible, region)


def _encode(image: np.ndarray, shading: str) -> np.ndarray:
    """Linear light -> the display encoding of ``shading``'s renders, clipped to [0, 1]."""
    image = np.clip(image, 0.0, 1.0)
    if shading == "lambert":
        return linear_to_srgb(image)
    return (image ** np.float32(1.0 / PBR_GAMMA)).astype(np.float32)


def _scores(case: Case, shading: str, bg, eri, truth: Shot, face: np.ndarray) -> list[CaseScores]:
    out = []
    for region, mask in (("face", face), ("expression", face & truth.region)):
        out.append(
            CaseScores(
                case.name, shading, region, int(mask.sum()),
                masked_psnr(bg, truth.display, mask), masked_psnr(eri, truth.display, mask),
                masked_ssim(bg, truth.display, mask), masked_ssim(eri, truth.display, mask),
            )
        )
    return out


def run_case(scene: DemoScene, case: Case, shading: str) -> CaseOutput:
    """Render A, A', B, B'_true for ``case``, run Steps 2-5 and score the results."""
    s = scene.settings
    a = scene.shoot(s.person_a, "neutral", shading)
    a_prime = scene.shoot(s.person_a, case.expression, shading)
    b = scene.shoot(s.person_b, case.target_base, shading)
    truth = scene.shoot(s.person_b, case.truth_expression, shading, region_expression=case.expression)
    used = a.visible & a_prime.visible & b.visible
    names = tuple(n for n, u in zip(scene.point_names, used) if u)
    pts = [FeaturePoints(names, shot.points[used]) for shot in (a, a_prime, b)]
    result = map_expression(a.linear, a_prime.linear, b.linear, *pts, mode=scene.settings.mode,
                            face_masks=(a.mask, a_prime.mask))
    bg = _encode(result.b_geometric, shading)
    eri = _encode(result.b_prime, shading)
    face = truth.mask & b.mask
    out = CaseOutput(case, shading, b.display, bg, eri, truth.display, result.ratio, result.weight)
    out.scores = _scores(case, shading, bg, eri, truth, face)
    return out


def run_demo(settings: DemoSettings = DemoSettings(), *, on_step: Callable[[str], None] | None = None,
             scene: DemoScene | None = None) -> list[CaseOutput]:
    """Every case under every shading model of ``settings``; ``on_step(label)`` is called
    after each (case, shading) pair, e.g. to advance a progress bar."""
    scene = scene or DemoScene(settings)
    outputs = []
    for case in settings.cases:
        for shading in settings.shadings:
            outputs.append(run_case(scene, case, shading))
            if on_step is not None:
                on_step(f"{case.name} ({shading})")
    return outputs


def scores_table(outputs: Sequence[CaseOutput]) -> list[dict]:
    """All scores as plain dicts (one per case, shading and region), for CSV/JSON."""
    return [asdict(s) for o in outputs for s in o.scores]
