"""The main job: the paper's Section 5 figures from the built-in faces, with ground truth.

For each case (an expression of :data:`CASES`) and each shading model, four renders under
the same fixed lights and camera (:func:`eri3d.render.default_scene`):

* A  = person A neutral,        A' = person A with the expression (wrinkles included),
* B  = person B neutral (or smiling, for Figure 8's frown on a smile),
* B'_true = person B with the expression: the ground truth the 2D method never sees.

Feature points are the model's 68 landmarks plus support points on the forehead, scalp,
temples and cheeks (:func:`eri3d.faces.support_points`), projected into each image (Step 1,
automatic; only points visible in A, A' and B are used). Steps 2-5 run through
:func:`eri3d.image.mapping.map_expression` with Section 4 filtering and the renders' face
masks, so background and silhouette pixels carry no ratio. B_g (geometric warp only) and
B' (with the ERI) are scored against the ground truth with PSNR and SSIM on the face mask
and on the expression's region (where its wrinkles are).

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

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ..core.points import FeaturePoints
from ..image.mapping import map_expression
from ..render.renderer import linear_to_pbr
from ..render.scene import default_scene
from ..validate.groundtruth import Person, Studio
from ..validate.scoring import CaseScores, compare_to_truth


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
    mode: str = "single"
    shadings: tuple[str, ...] = ("lambert", "pbr")
    cases: tuple[Case, ...] = CASES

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
        return Studio(default_scene(self.size), subdivisions=self.subdivisions, texture_size=self.texture_size, **kw)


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
    out = CaseOutput(case, shading, b.display, bg, eri, truth.display, result.ratio, result.weight)
    out.scores = compare_to_truth(
        case.name, shading, bg, eri, truth.display, {"face": face, "expression": face & truth.region}
    )
    return out


def run_demo(
    settings: DemoSettings = DemoSettings(),
    *,
    on_step: Callable[[str], None] | None = None,
    studio: Studio | None = None,
) -> list[CaseOutput]:
    """Every case under every shading model of ``settings``; ``on_step(label)`` is called
    after each (case, shading) pair, e.g. to advance a progress bar."""
    studio = studio or settings.studio()
    outputs = []
    for case in settings.cases:
        for shading in settings.shadings:
            outputs.append(run_case(studio, settings, case, shading))
            if on_step is not None:
                on_step(f"{case.name} ({shading})")
    return outputs


def scores_table(outputs: Sequence[CaseOutput]) -> list[dict]:
    """All scores as plain dicts (one per case, shading and region), for CSV/JSON."""
    return [asdict(s) for o in outputs for s in o.scores]
