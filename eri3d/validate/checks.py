"""The paper's equations checked against renders: one function per named check.

Each check states the equation it tests and returns a :class:`CheckResult`: its criteria
(what is measured, the measured figure, the tolerance or expectation and the reason for it,
pass or fail), further measured figures, and the data of its plots. A check passes when all
its criteria do. Every check takes the pieces it verifies as keyword arguments (a render
function, a ratio function, ...), so a test can hand it a broken piece and see it fail.

Tolerances are bounds of float32 rounding or of Monte Carlo noise, stated with their
reasons; expectations (an error that grows with shape or pose difference, a ratio that
changes with the light direction) are the paper's own statements.

Images are float32 linear light; ratios are computed in float64 from them, on pixels (or
texels) inside the silhouette-free mask whose denominator is at least
:data:`eri3d.core.ratio.DARK_THRESHOLD` in every channel.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from ..core.points import FeaturePoints
from ..core.ratio import DARK_THRESHOLD
from ..faces.albedo import SKIN_TONES_SRGB, skin_albedo
from ..faces.model import DEFAULT_MACROS, FaceModel, load_face_model
from ..faces.presets import IDENTITIES
from ..faces.regions import expression_region_mask, pixel_region, region_vertices
from ..geometry.camera import Camera, look_at
from ..geometry.mesh import TexturedMesh
from ..image.mapping import map_expression
from ..render.lights import DirectionalLight, PointLight
from ..render.renderer import Renderer, linear_to_pbr, pbr_to_linear, shared_renderer
from ..render.scene import Scene, default_scene
from ..texture.bake import bake_irradiance, bake_ratio
from ..texture.rasterize import UVMap, uv_rasterize
from . import analytic
from .shadows import render_shadowed

__all__ = [
    "Settings",
    "Criterion",
    "CheckResult",
    "Context",
    "CHECKS",
    "run_checks",
    "pinned",
    "blend_identity",
    "ULP",
]

ULP = 2.0**-24
"""Unit roundoff of float32 (half an ulp of 1): one float32 rounding moves a value by at most
this much, relatively."""
SHADER_RTOL = 1e-5
"""Exact Lambert render vs closed form, relative to the image's peak: the rasteriser
interpolates position and normal across a triangle in float32 (about 1e-6 of the triangle's
extent at a pixel centre) and the shader evaluates Eq. 1 in float32."""
PRODUCT_RTOL = 2 * ULP / (1 - ULP)
"""A ratio of two float32 renders that share the shading ``E`` and multiply it by the same
albedo: ``fl(rho E') / fl(rho E)`` against ``E' / E`` differs by two roundings."""
SUM_RTOL = 24 * ULP
"""Two ratios of float32 irradiances computed by different float32 operation sequences (other
light colours or intensities): the shader's irradiance, ambient + 2 lights, each term
``fl(fl(I c) cos)``, summed twice and times the albedo, plus the rounding of the uniforms,
is within 6 roundings of exact; a ratio of two within 12; two ratios of each other within 24."""
CHANGED = 1e-3
"""A pixel or texel whose ratio differs from 1 by at least this much is changed by the
expression; statistics over all face pixels would be dominated by the many the expression
leaves untouched (R = 1 exactly on both sides of a comparison)."""
TEXTURE_RTOL = 4 * ULP
"""Texture-space results stored as float32 (texture, ratio, product): up to 4 roundings."""


# --- settings, results --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Settings:
    """How big the validation is. :meth:`quick` is the test-suite setting."""

    size: int = 256  # image size (px)
    subdivisions: int = 2  # head mesh level
    texture_size: int = 512  # UV-space resolution (texels) and albedo texture size
    expressions: tuple[str, ...] = ("smile", "frown", "raised_eyebrows", "sad")
    person_a: str = "erik"  # the source person A
    person_c: str = "diego"  # the identity the sweep blends A towards
    blend_steps: tuple[float, ...] = (0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0)
    yaws: tuple[float, ...] = (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
    light_angles: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0)
    random_textures: int = 2  # random albedo textures besides the skin tones
    mitsuba_size: int = 256
    mitsuba_subdivisions: int = 2
    mitsuba_spp: tuple[int, ...] = (4, 16, 64, 256)
    mitsuba_supersample: int = 7  # eri3d's box filter for the comparison with Mitsuba's
    mitsuba_center: bool = True  # also the pixel-centre comparison (no Monte Carlo noise)
    blender_size: int = 256  # Cycles vs eri3d (eri3d.validate.blender_check)
    blender_spp: int = 32  # Cycles samples per pixel, per lamp
    blender_supersample: int = 7
    blender_presets: tuple[str, ...] = ("smile", "sad", "frown", "raised_eyebrows", "thinking", "surprise")

    @classmethod
    def quick(cls) -> Settings:
        """Small renders and sweeps (the test suite's setting, about a minute)."""
        return cls(
            size=128,
            subdivisions=1,
            texture_size=256,
            expressions=("smile", "frown"),
            blend_steps=(0.0, 0.5, 1.0),
            yaws=(0.0, 20.0, 40.0),
            light_angles=(0.0, 20.0, 40.0),
            random_textures=1,
            mitsuba_spp=(4, 16),
            mitsuba_supersample=5,
            mitsuba_center=False,
            blender_size=128,
            blender_spp=16,
            blender_supersample=5,
            blender_presets=("smile",),
        )


_OPS = {"<=": np.less_equal, "<": np.less, ">=": np.greater_equal, ">": np.greater}


@dataclass
class Criterion:
    """One measured figure against its tolerance or expectation. ``op`` is one of
    ``<=, <, >=, >`` (``measured op limit`` passes), or ``"info"`` for a figure reported
    without a pass/fail claim."""

    what: str
    measured: float
    op: str
    limit: float
    reason: str

    @property
    def passed(self) -> bool | None:
        if self.op == "info":
            return None
        return bool(np.isfinite(self.measured) and _OPS[self.op](self.measured, self.limit))


@dataclass
class CheckResult:
    """A named check: ``key``, ``title``, the ``equation`` it tests, its ``criteria``, further
    measured ``figures`` (JSON-able), ``plots`` (specs drawn by :mod:`eri3d.validate.report`),
    ``skipped`` (the reason, when it could not run) and the run ``seconds``."""

    key: str
    title: str
    equation: str
    criteria: list[Criterion] = field(default_factory=list)
    figures: dict = field(default_factory=dict)
    plots: list[dict] = field(default_factory=list)
    skipped: str | None = None
    seconds: float = 0.0

    @property
    def passed(self) -> bool | None:
        """True / False, or None when skipped."""
        if self.skipped is not None:
            return None
        return all(c.passed is not False for c in self.criteria)

    @property
    def status(self) -> str:
        return {True: "pass", False: "fail", None: "skipped"}[self.passed]

    def criterion(self, what_prefix: str) -> Criterion:
        """The criterion whose ``what`` starts with ``what_prefix``."""
        return next(c for c in self.criteria if c.what.startswith(what_prefix))


# --- shared context -----------------------------------------------------------------------------------


class Context:
    """What the checks share: settings, the face model, the renderer, the scene, the UV raster,
    meshes and albedos (cached)."""

    def __init__(self, settings: Settings | None = None, *, model: FaceModel | None = None, renderer=None):
        self.settings = settings or Settings()
        self.model = model or load_face_model()
        self.renderer: Renderer = renderer or shared_renderer(self.settings.size, self.settings.size)
        self.scene: Scene = default_scene(self.settings.size)
        self._meshes: dict = {}
        self._albedos: dict = {}
        self._regions: dict = {}

    @cached_property
    def studio(self):
        """A :class:`~eri3d.validate.groundtruth.Studio` on this context's scene, model and renderer."""
        from .groundtruth import Studio

        s = self.settings
        return Studio(
            self.scene,
            model=self.model,
            renderer=self.renderer,
            subdivisions=s.subdivisions,
            texture_size=s.texture_size,
        )

    def mesh(self, identity, expression="neutral", *, wrinkles=True, subdivisions=None) -> TexturedMesh:
        """A head mesh (albedo 1), cached. ``identity``: a built-in name or a spec dict."""
        sub = self.settings.subdivisions if subdivisions is None else subdivisions
        key = (repr(identity), expression, wrinkles, sub)
        if key not in self._meshes:
            self._meshes[key] = self.model.mesh(identity, expression, wrinkles=wrinkles, subdivisions=sub)
        return self._meshes[key]

    def albedo(self, tone: str, seed: int = 0) -> np.ndarray:
        """A procedural skin albedo (linear, texture_size), cached."""
        if (tone, seed) not in self._albedos:
            size = self.settings.texture_size
            self._albedos[(tone, seed)] = skin_albedo(tone, seed=seed, size=size, model=self.model)
        return self._albedos[(tone, seed)]

    def albedos(self) -> dict[str, np.ndarray]:
        """Every albedo Eq. 5 is checked with: the skin tones and seeded random textures."""
        out = {f"skin {t}": self.albedo(t) for t in SKIN_TONES_SRGB}
        n = self.settings.texture_size
        for s in range(self.settings.random_textures):
            rng = np.random.default_rng(1000 + s)
            out[f"random {s}"] = rng.uniform(0.02, 1.0, (n, n, 3)).astype(np.float32)
        return out

    @cached_property
    def ones(self) -> np.ndarray:
        """An all-ones albedo texture: the reference of the albedo comparisons (same shader
        program as the textured renders)."""
        n = self.settings.texture_size
        return np.ones((n, n, 3), np.float32)

    @cached_property
    def uvmap(self) -> UVMap:
        return uv_rasterize(self.mesh("default"), self.settings.texture_size)

    @cached_property
    def skin_texels(self) -> np.ndarray:
        part = self.model.texel_map(self.settings.texture_size)[1]
        return self.uvmap.coverage & (part == self.model.part_names.index("skin"))

    def region_texels(self, expression) -> np.ndarray:
        """(N, N) bool: skin texels of the expression's wrinkle region (cached)."""
        if expression not in self._regions:
            self._regions[expression] = expression_region_mask(self.model, expression, self.settings.texture_size)
        return self._regions[expression] & self.skin_texels

    def region_pixels(self, expression, mesh: TexturedMesh, scene: Scene | None = None) -> np.ndarray:
        """(H, W) bool: pixels of ``mesh``'s render showing the expression's region."""
        res = (scene or self.scene).render(self.renderer, mesh, albedo=False, passes=("face_id", "bary"))
        inside = region_vertices(self.model, expression, self.settings.subdivisions)
        return pixel_region(inside, mesh.faces, res.face_id, res.bary) & res.mask

    def render(self, mesh: TexturedMesh, scene: Scene | None = None, **kwargs):
        return (scene or self.scene).render(self.renderer, mesh, **kwargs)


def pinned(neutral: TexturedMesh, expression: TexturedMesh) -> TexturedMesh:
    """The neutral mesh's surface points with the expression's normals (and the neutral's
    albedo): every surface point stays on its pixel while it is shaded as after the
    deformation (Eq. 2, with the point lights' ``l'_i`` taken at the neutral point). Renders of
    this and of ``neutral`` compare the same surface point at every pixel."""
    return TexturedMesh(neutral.vertices, neutral.faces, neutral.uv, expression.normals, neutral.texture)


def blend_identity(a: str, c: str, t: float) -> dict:
    """The identity ``(1 - t) A + t C``: the two built-in identities' macro and shape-target
    weights interpolated linearly (missing macros take MakeHuman's defaults, missing shape
    targets weight 0); ``t = 0`` is A, ``t = 1`` is C."""
    sa, sc = IDENTITIES[a], IDENTITIES[c]
    macros = {
        k: (1 - t) * sa["macros"].get(k, DEFAULT_MACROS[k]) + t * sc["macros"].get(k, DEFAULT_MACROS[k])
        for k in DEFAULT_MACROS
    }
    names = sorted(set(sa["shape"]) | set(sc["shape"]))
    shape = {k: (1 - t) * sa["shape"].get(k, 0.0) + t * sc["shape"].get(k, 0.0) for k in names}
    return {"macros": macros, "shape": shape}


def _ratio(num: np.ndarray, den: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(float64 num / den (..., 3), mask): where ``ok`` and every channel of ``den`` is at
    least the dark threshold."""
    num, den = np.asarray(num, np.float64), np.asarray(den, np.float64)
    m = ok & (den >= DARK_THRESHOLD).all(axis=-1)
    r = np.ones_like(num)
    np.divide(num, den, out=r, where=m[..., None])
    return r, m


def _stats(x) -> dict:
    x = np.asarray(x, np.float64).ravel()
    if x.size == 0:
        return {"n": 0, "median": float("nan"), "p90": float("nan"), "p99": float("nan"), "max": float("nan")}
    q = np.percentile(x, [50, 90, 99])
    return {"n": int(x.size), "median": float(q[0]), "p90": float(q[1]), "p99": float(q[2]), "max": float(x.max())}


def _spearman(x, y) -> float:
    """Spearman rank correlation (ties get their mean rank); nan for fewer than 2 points or a
    constant series (then nothing grows)."""
    from scipy.stats import spearmanr

    if len(x) < 2 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan")
    return float(spearmanr(x, y).statistic)


def _rel_rows(a: np.ndarray, b: np.ndarray, m: np.ndarray) -> np.ndarray:
    """|a - b| / |b| at mask ``m`` (all channels)."""
    m = np.broadcast_to(m[..., None], a.shape) if m.ndim < a.ndim else m
    return (np.abs(a[m] - b[m]) / np.abs(b[m])).ravel()


def _rotation_y(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rotated(mesh: TexturedMesh, deg: float) -> TexturedMesh:
    """``mesh`` turned ``deg`` degrees about the vertical axis through the origin (the head's
    centre), positions and normals."""
    rot = _rotation_y(deg)
    return TexturedMesh(mesh.vertices @ rot.T, mesh.faces, mesh.uv, mesh.normals @ rot.T, mesh.texture)


def _turn_key(scene: Scene, deg: float) -> Scene:
    """The scene with its first (key) light turned ``deg`` degrees about the vertical axis."""
    key, *rest = scene.lights
    return replace(scene, lights=(replace(key, direction=_rotation_y(deg) @ key.direction), *rest))


RenderFn = Callable[..., np.ndarray]
"""``render(mesh, scene, albedo=True) -> (H, W, 3) float32`` linear colour."""

IrradianceFn = Callable[..., np.ndarray]
"""``irradiance(mesh, uvmap, lights, ambient, shadows=False) -> (N, N, 3)`` baked Lambert irradiance."""

AppearanceFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``appearance(albedo, irradiance) -> (N, N, 3) float32``: an appearance texture (lighting baked in)."""


def _appearance(rho: np.ndarray, irradiance: np.ndarray) -> np.ndarray:
    return (rho * irradiance).astype(np.float32)


def _default_render(ctx: Context) -> RenderFn:
    return lambda mesh, scene, albedo=True: ctx.render(mesh, scene, albedo=albedo).color


# --- Eq. 1 / Eq. 4: exact Lambert on analytic scenes -------------------------------------------------------


def analytic_scenes(size: int):
    """(camera, [(label, AnalyticScene, lights, ambient)]): a tilted plane under one white
    light, under three coloured directional lights and ambient, under two coloured point
    lights close by (strong inverse-square falloff across the plane), and a sphere under
    coloured directional and point lights with ambient."""
    cam = Camera(size, size - size // 8, pose=look_at((0.6, 0.4, 2.4), (0.02, -0.03, 0.0)), yfov=0.8)
    plane, sphere = analytic.tilted_plane(cam), analytic.radial_sphere(cam)
    warm, cool, green = (1.0, 0.8, 0.6), (0.2, 0.4, 1.0), (0.5, 1.0, 0.3)
    directional = [
        DirectionalLight((-0.3, -0.2, -1.0), color=warm, intensity=1.2),
        DirectionalLight((0.8, 0.1, -0.5), color=cool, intensity=0.6),
        DirectionalLight((0.1, -0.9, -0.3), color=green, intensity=0.4),
    ]
    points = [
        PointLight((0.3, 0.5, 0.45), color=(0.9, 1.0, 0.3), intensity=0.25),
        PointLight((-0.6, -0.3, 0.35), color=(0.3, 0.2, 0.9), intensity=0.2),
    ]
    return cam, [
        ("plane, one white light", plane, [DirectionalLight((0.2, -0.3, -1.0))], (0.0, 0.0, 0.0)),
        ("plane, 3 coloured lights + ambient", plane, directional, (0.05, 0.02, 0.1)),
        ("plane, 2 point lights (falloff)", plane, points, (0.0, 0.0, 0.0)),
        ("sphere, coloured + point lights", sphere, directional[:2] + points, (0.05, 0.02, 0.1)),
    ]


def check_lambert_analytic(ctx: Context, *, render: RenderFn | None = None) -> CheckResult:
    """Eq. 1 / Eq. 4: the exact Lambert render equals the closed form on analytic scenes."""
    res = CheckResult(
        "eq1_lambert",
        "Eq. 1/4: exact Lambert on analytic scenes",
        "I = rho * (ambient + sum_i I_i c_i max(n . l_i, 0) [/ d_i^2])",
    )
    cam, scenes = analytic_scenes(ctx.settings.size)
    if render is None:

        def render(mesh, scene, albedo=True):
            return ctx.renderer.render(mesh, scene.camera, scene.lights, ambient=scene.ambient, albedo=albedo).color

    worst, per = 0.0, {}
    for label, an, lights, ambient in scenes:
        scene = Scene(cam, lights=tuple(lights), ambient=ambient)
        img = render(an.mesh, scene)
        mask = ctx.renderer.render(an.mesh, cam).mask & an.hit
        ref = analytic.closed_form_lambert(an, lights, ambient)
        err = (np.abs(img - ref).max(axis=-1) / ref.max())[mask]
        per[label] = {"pixels": int(mask.sum()), **_stats(err)}
        worst = max(worst, float(err.max()))
    res.figures["scenes"] = per
    res.criteria.append(
        Criterion(
            f"max |render - closed form| / peak, {len(scenes)} scenes",
            worst,
            "<=",
            SHADER_RTOL,
            "float32: the rasteriser interpolates position and normal in float32 (~1e-6 of a triangle) and the "
            "shader sums Eq. 1 in float32; silhouette pixels excluded (render mask)",
        )
    )
    return res


# --- Eq. 5: reflectance independence on real heads ----------------------------------------------------------


def check_reflectance(
    ctx: Context, *, render: RenderFn | None = None, appearance: AppearanceFn | None = None
) -> CheckResult:
    """Eq. 5: on the same surface points the ratio does not depend on the albedo (``render``:
    the image-space renders; ``appearance``: the texture-space appearance textures)."""
    res = CheckResult(
        "eq5_reflectance",
        "Eq. 5: reflectance independence on real heads",
        "I' = R I with R = sum I_i n'.l_i / sum I_i n.l_i, the same for every albedo rho",
    )
    render = render or _default_render(ctx)
    appearance = appearance or _appearance
    s = ctx.settings
    albedos = ctx.albedos()
    img_worst, tex_worst, moved = 0.0, 0.0, []
    per = {}
    for expr in s.expressions:
        a, ap = ctx.mesh(s.person_a), ctx.mesh(s.person_a, expr)
        p = pinned(a, ap)
        mask = ctx.render(a, albedo=False).mask
        r_ref, m_ref = _ratio(
            render(p.with_texture(ctx.ones), ctx.scene), render(a.with_texture(ctx.ones), ctx.scene), mask
        )
        r_moved_ref, mmr = _ratio(
            render(ap.with_texture(ctx.ones), ctx.scene), render(a.with_texture(ctx.ones), ctx.scene), mask
        )
        e_a = bake_irradiance(a, ctx.uvmap, ctx.scene.lights, ctx.scene.ambient)
        e_ap = bake_irradiance(ap, ctx.uvmap, ctx.scene.lights, ctx.scene.ambient)
        r_tex_ref, m_tex = _ratio(e_ap, e_a, ctx.skin_texels)
        for name, rho in albedos.items():
            img_a = render(a.with_texture(rho), ctx.scene)
            r, m = _ratio(render(p.with_texture(rho), ctx.scene), img_a, mask)
            both = m & m_ref
            e = _rel_rows(r, r_ref, both)
            img_worst = max(img_worst, float(e.max()))
            # texture space: appearance textures (lighting baked in) of A and the real A'
            t_a, t_ap = appearance(rho, e_a), appearance(rho, e_ap)
            rt, mt = _ratio(t_ap, t_a, m_tex)
            et = _rel_rows(rt, r_tex_ref, mt & m_tex)
            tex_worst = max(tex_worst, float(et.max()))
            # the same with the real A' in image space: surface points move between the renders
            r_moved, mm = _ratio(render(ap.with_texture(rho), ctx.scene), img_a, mask)
            moved.append(float(np.median(np.abs(r_moved - r_moved_ref)[mm & mmr])))
            per[f"{expr} / {name}"] = {"image_max_rel": float(e.max()), "texture_max_rel": float(et.max())}
    res.figures["cases"] = per
    res.figures["pixels compared (last case)"] = int(both.sum())
    res.criteria += [
        Criterion(
            f"image space: max |R_rho - R_1| / R_1 ({len(albedos)} albedos x {len(s.expressions)} expressions)",
            img_worst,
            "<=",
            PRODUCT_RTOL,
            "2 float32 roundings: fl(rho E')/fl(rho E) vs E'/E (neutral points with the expression's normals, so "
            "every pixel keeps its surface point)",
        ),
        Criterion(
            "texture space: max |R_rho - R| / R (real A', appearance textures)",
            tex_worst,
            "<=",
            PRODUCT_RTOL,
            "2 float32 roundings of the textures rho*E (texel = same surface point on A and A')",
        ),
        Criterion(
            "image space with the real A' (points move): median |R_rho - R_1|",
            float(np.median(moved)),
            "info",
            0.0,
            "why the surface point must stay on its pixel: pixels then mix albedos",
        ),
    ]
    return res


# --- Eqs. 7-9: the approximation across identities -----------------------------------------------------------

RatioFn = Callable[..., np.ndarray]
"""``ratio(neutral, expression, lights, uvmap, ambient) -> (N, N) or (N, N, 3) float32`` baked ERI."""


def _default_ratio(neutral, expression, lights, uvmap, ambient):
    return bake_ratio(neutral, expression, lights, uvmap, ambient=ambient).ratio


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
    ratio = ratio or _default_ratio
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
                st = _stats(d[m])
                st["signal_median"] = float(np.median(signal[m]))
                curve[name].append(st)
                rows.append({"expression": expr, "region": name, "t": t, "shape_rms_mm": shape_mm[-1], **st})
            if t == 0:
                zero_err = max(zero_err, float(d[valid & ctx.skin_texels].max() / r_a.ratio[valid].max()))
        for name in regions:
            spearmans.append(_spearman(shape_mm, [c["median"] for c in curve[name]]))
        last = curve["expression"][-1]
        rel_at_1.append(last["median"] / last["signal_median"])
        res.plots.append(
            {
                "name": f"eq8_identities_{expr}",
                "title": f"Eq. 8 across identities: {s.person_a} -> {s.person_c}, {expr} (texture space)",
                "xlabel": "shape difference A-B, RMS over skin vertices (mm)",
                "ylabel": "|R_A - R_B| per texel",
                "x": shape_mm,
                "lines": {
                    **{f"{k} median": [c["median"] for c in v] for k, v in curve.items()},
                    **{f"{k} p90": [c["p90"] for c in v] for k, v in curve.items()},
                },
                "annotate": [f"t={t:g}" for t in s.blend_steps],
            }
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


# --- Pose (Figure 13) -----------------------------------------------------------------------------------


_MAPPING = {"mode": "single", "filtering": None}
"""Steps 2-5 as measured here: one ratio (the lights are white) and no Section 4 filter -- on
renders there is no misalignment noise for it to remove, and at these sizes it would blur
the creases whose transfer is measured."""


def _feature_points(*shots):
    used = np.logical_and.reduce([sh.visible for sh in shots])
    names = tuple(f"p{i}" for i in np.flatnonzero(used))
    return [FeaturePoints(names, sh.points[used]) for sh in shots]


def check_pose(
    ctx: Context,
    *,
    ratio: RatioFn | None = None,
    irradiance: IrradianceFn | None = None,
    mapping: Callable | None = None,
) -> CheckResult:
    """Figure 13: the mapping's error grows with the pose difference between A and B; baked
    again under B's pose, the texture-space ERI stays exact. Hooks: ``ratio`` (the baked
    ERIs), ``irradiance`` (B's and the truth's appearance textures), ``mapping`` (Steps 2-5,
    ``mapping(a, a', b, points_a, points_a', points_b)`` -> :class:`MappingResult`)."""
    from .groundtruth import Person

    res = CheckResult(
        "fig13_pose",
        "Pose (Figure 13): error vs yaw difference",
        "B' = R_A B with B turned by yaw relative to A (lights and camera fixed)",
    )
    ratio = ratio or _default_ratio
    irradiance = irradiance or bake_irradiance
    mapping = mapping or (lambda *args: map_expression(*args, **_MAPPING))
    s = ctx.settings
    studio = ctx.studio
    person = Person(s.person_a)
    albedo = studio.albedo(person)
    expr = s.expressions[0]
    lights, ambient = ctx.scene.lights, ctx.scene.ambient
    a, ap = studio.mesh(person, "neutral"), studio.mesh(person, expr)
    r_a = np.asarray(ratio(a, ap, lights, ctx.uvmap, ambient), np.float64)
    r_a = r_a if r_a.ndim == 3 else r_a[..., None]
    shot_a, shot_ap = studio.shoot(person, "neutral"), studio.shoot(person, expr)
    reg_tex = ctx.region_texels(expr)
    lines = ("image ERI", "image geometry only", "texture ERI baked under A's pose")
    lines += ("texture ERI re-baked under B's pose", "texture geometry only")
    out = {k: [] for k in lines}
    rebaked_max = []  # per yaw: max relative error of the re-baked ERI over the region's texels
    for yaw in s.yaws:
        b, bp = _rotated(a, yaw), _rotated(ap, yaw)
        shot_b = studio.shoot(person, "neutral", mesh=b)
        truth = studio.shoot(person, expr, mesh=bp, region_expression=expr)
        pts = _feature_points(shot_a, shot_ap, shot_b)
        m = mapping(shot_a.linear, shot_ap.linear, shot_b.linear, *pts)
        reg = truth.region & truth.mask & shot_b.mask
        mean_t = truth.linear[reg].mean()
        out["image ERI"].append(float(np.abs(m.b_prime - truth.linear)[reg].mean() / mean_t))
        out["image geometry only"].append(float(np.abs(m.b_geometric - truth.linear)[reg].mean() / mean_t))
        # texture space: appearance textures of the turned head, R_A baked at yaw 0
        tex_b = (albedo * irradiance(b, ctx.uvmap, lights, ambient)).astype(np.float32)
        tex_t = (albedo * irradiance(bp, ctx.uvmap, lights, ambient)).astype(np.float32)
        est = (r_a * tex_b).astype(np.float32)
        mt = reg_tex & (tex_b >= DARK_THRESHOLD).all(-1)
        mean_tt = tex_t[mt].mean()
        out["texture ERI baked under A's pose"].append(float(np.abs(est - tex_t)[mt].mean() / mean_tt))
        out["texture geometry only"].append(float(np.abs(tex_b - tex_t)[mt].mean() / mean_tt))
        # texture space's claim: the ERI baked again under B's pose and lights (Section 7's re-bake)
        r_b = np.asarray(ratio(b, bp, lights, ctx.uvmap, ambient), np.float64)
        r_b = r_b if r_b.ndim == 3 else r_b[..., None]
        rebaked = (r_b * tex_b).astype(np.float32)
        mr = mt & (tex_t >= DARK_THRESHOLD).all(-1)
        out["texture ERI re-baked under B's pose"].append(float(np.abs(rebaked - tex_t)[mr].mean() / tex_t[mr].mean()))
        rebaked_max.append(float((np.abs(rebaked - tex_t)[mr] / tex_t[mr]).max()) if mr.any() else float("nan"))
    res.figures.update({"yaw_deg": list(s.yaws), "expression": expr, **out})
    res.figures["texture ERI re-baked: max relative error per yaw"] = rebaked_max
    worse = [y for y, e, g in zip(s.yaws, out["image ERI"], out["image geometry only"]) if e >= g]
    res.figures["image: first yaw where the ERI is no better than geometry alone"] = worse[0] if worse else None
    res.plots.append(
        {
            "name": "fig13_pose",
            "title": f"Pose (Fig. 13): {s.person_a}, {expr}, B = A turned by yaw",
            "xlabel": "yaw difference between A and B (degrees)",
            "ylabel": "mean |B' - truth| / mean truth, expression region",
            "x": list(s.yaws),
            "lines": out,
        }
    )
    res.criteria += [
        Criterion(
            "texture space, yaw 0: relative error",
            out["texture ERI baked under A's pose"][0],
            "<=",
            TEXTURE_RTOL,
            "same shape, same pose: Eq. 10 exact; float32 texture, ratio and product",
        ),
        Criterion(
            "texture space, re-baked under B's pose and lights: max relative error over texels and yaws",
            max(rebaked_max),  # nan (fails) if a yaw left no texel to compare
            "<=",
            TEXTURE_RTOL,
            "texture space's fix (Section 7's re-bake): R = E(B')/E(B) baked in B's pose makes Eq. 10 exact at "
            "every yaw; float32 texture, ratio and product",
        ),
        Criterion(
            "texture space, ERI baked under A's pose: rank correlation of error with yaw",
            _spearman(s.yaws, out["texture ERI baked under A's pose"]),
            ">=",
            0.9,
            "the limitation (Section 3.2): an ERI baked under A's pose and lights, applied to B turned under fixed "
            "lights, errs more as the pose difference grows",
        ),
        Criterion(
            "image space: rank correlation of the ERI's gain over geometry alone with yaw",
            _spearman(s.yaws, np.subtract(out["image geometry only"], out["image ERI"])),
            "<=",
            -0.9,
            "the paper (Fig. 13): the dimple is mapped less and less, then not at all, as the poses move apart",
        ),
        Criterion(
            "image space: rank correlation of the error with yaw",
            _spearman(s.yaws, out["image ERI"]),
            "info",
            0.0,
            "the error rises and then levels off near geometry alone's",
        ),
        Criterion(
            f"image space, yaw {s.yaws[-1]:g} vs 0: error ratio",
            out["image ERI"][-1] / max(out["image ERI"][0], 1e-30),
            ">",
            1.0,
            "the 2D warp and the ratio both lose accuracy when B is turned",
        ),
    ]
    return res


# --- Section 3.1: colour -------------------------------------------------------------------------------


def check_colour(ctx: Context, *, render: RenderFn | None = None, truth_scene: Callable | None = None) -> CheckResult:
    """Section 3.1: one light colour -> equal channel ERIs; coloured lights -> they differ, and
    applying each channel's ERI to its channel is exact."""
    res = CheckResult(
        "sec31_colour",
        "Section 3.1: coloured lights",
        "R_c = sum I_i c_ic n'.l_i / sum I_i c_ic n.l_i; equal for all c when every c_i is one colour",
    )
    render = render or _default_render(ctx)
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
    r1, m1 = _ratio(render(p.with_texture(rho_a), one), render(a.with_texture(rho_a), one), mask)
    spread1 = (np.ptp(r1, axis=-1) / r1.mean(axis=-1))[m1]
    rc, mc = _ratio(render(p.with_texture(rho_a), coloured), render(a.with_texture(rho_a), coloured), mask)
    spread_c = (np.ptp(rc, axis=-1) / rc.mean(axis=-1))[mc]
    # apply per channel to B (same shape, another albedo): exact; one ratio for all: not
    b = render(a.with_texture(rho_b), coloured).astype(np.float64)
    t_scene = truth_scene(coloured) if truth_scene else coloured
    truth = render(p.with_texture(rho_b), t_scene).astype(np.float64)
    m = mc & (truth >= DARK_THRESHOLD).all(-1)
    per_channel = _rel_rows(rc * b, truth, m)
    r_sum, _ = _ratio(
        render(p.with_texture(rho_a), coloured).sum(-1, keepdims=True),
        render(a.with_texture(rho_a), coloured).sum(-1, keepdims=True),
        mc,
    )
    one_ratio = _rel_rows(r_sum * b, truth, m)
    res.figures.update(
        {
            "one colour: channel spread": _stats(spread1),
            "coloured: channel spread": _stats(spread_c),
            "per-channel application: rel error": _stats(per_channel),
            "one ratio (channel sums) applied: rel error": _stats(one_ratio),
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
        Criterion(
            "coloured lights: one ratio (channel sums) applied: p90 rel error",
            float(np.percentile(one_ratio, 90)),
            "info",
            0.0,
            "what a single ERI costs under coloured lights",
        ),
    ]
    return res


# --- Section 3.2: light changes -------------------------------------------------------------------------

ScaleFn = Callable[[Scene, float], Scene]


def check_light_changes(
    ctx: Context,
    *,
    scale: ScaleFn | None = None,
    render: RenderFn | None = None,
    turn: Callable[[Scene, float], Scene] | None = None,
) -> CheckResult:
    """Section 3.2: a pure intensity scaling leaves R unchanged; turning the key light changes
    it; how much histogram matching recovers of the resulting error. Hooks: ``scale(scene,
    k)``, ``render`` (the renders under scaled lights), ``turn(scene, degrees)`` (the key
    light turned)."""
    res = CheckResult(
        "sec32_lights",
        "Section 3.2: light changes",
        "R(k I_i, l_i) = R(I_i, l_i); R(I_i, l'_i) != R(I_i, l_i)",
    )
    scale = scale or (lambda scene, k: scene.scaled(k))
    render = render or _default_render(ctx)
    turn = turn or _turn_key
    s = ctx.settings
    expr = s.expressions[0]
    a, ap = ctx.mesh(s.person_a), ctx.mesh(s.person_a, expr)
    p = pinned(a, ap)
    mask = ctx.render(a, albedo=False).mask
    r0, m0 = _ratio(render(p, ctx.scene, albedo=False), render(a, ctx.scene, albedo=False), mask)
    worst = 0.0
    for k in (0.37, 2.9):
        sc = scale(ctx.scene, k)
        rk, mk = _ratio(render(p, sc, albedo=False), render(a, sc, albedo=False), mask)
        worst = max(worst, float(_rel_rows(rk, r0, mk & m0).max()))
    # turning the key light: texture space, exact bakes
    region = ctx.region_texels(expr)
    base = bake_ratio(a, ap, ctx.scene.lights, ctx.uvmap, ambient=ctx.scene.ambient)
    d_med, d_p90 = [], []
    for ang in s.light_angles:
        sc = turn(ctx.scene, ang)
        r = bake_ratio(a, ap, sc.lights, ctx.uvmap, ambient=sc.ambient)
        d = np.abs(r.ratio - base.ratio)[r.valid & base.valid & region]
        d_med.append(float(np.median(d)))
        d_p90.append(float(np.percentile(d, 90)))
    # histogram matching (image space): A, A' under L1, B under L2 = key turned
    from .groundtruth import Person

    studio = ctx.studio
    pa, pb = Person(s.person_a), Person(s.person_c)
    errs = {"lights differ": [], "lights differ + histogram matching": [], "same lights (baseline)": []}
    recovered = []
    for ang in s.light_angles:
        l2 = turn(ctx.scene, ang)
        sa, sap = studio.shoot(pa, "neutral"), studio.shoot(pa, expr)
        sa2, sap2 = studio.shoot(pa, "neutral", scene=l2), studio.shoot(pa, expr, scene=l2)
        sb = studio.shoot(pb, "neutral", scene=l2)
        truth = studio.shoot(pb, expr, scene=l2, region_expression=expr)
        pts = _feature_points(sa, sap, sb)
        reg = truth.region & truth.mask & sb.mask
        mean_t = truth.linear[reg].mean()
        for name, (x, xp, hm) in {
            "lights differ": (sa, sap, None),
            "lights differ + histogram matching": (sa, sap, "face"),
            "same lights (baseline)": (sa2, sap2, None),
        }.items():
            m = map_expression(
                x.linear, xp.linear, sb.linear, *pts, **_MAPPING, histogram_matching=hm, face_masks=(x.mask, xp.mask)
            )
            errs[name].append(float(np.abs(m.b_prime - truth.linear)[reg].mean() / mean_t))
        gap = errs["lights differ"][-1] - errs["same lights (baseline)"][-1]
        if ang > 0 and gap > 0:
            recovered.append((errs["lights differ"][-1] - errs["lights differ + histogram matching"][-1]) / gap)
    res.figures.update(
        {
            "key light angle (deg)": list(s.light_angles),
            "median |R(angle) - R(0)|, expression region": d_med,
            "p90 |R(angle) - R(0)|": d_p90,
            "image-space relative error of B'": errs,
            "fraction of the lighting error recovered by histogram matching": recovered,
        }
    )
    res.plots += [
        {
            "name": "sec32_light_direction",
            "title": f"Section 3.2: key light turned ({s.person_a}, {expr}, texture space)",
            "xlabel": "key light turned about the vertical (degrees)",
            "ylabel": "|R(angle) - R(0)|, expression region",
            "x": list(s.light_angles),
            "lines": {"median": d_med, "p90": d_p90},
        },
        {
            "name": "sec32_histogram_matching",
            "title": f"Section 3.2: B ({s.person_c}) under the turned key light, image space",
            "xlabel": "key light turned about the vertical (degrees)",
            "ylabel": "mean |B' - truth| / mean truth, expression region",
            "x": list(s.light_angles),
            "lines": errs,
        },
    ]
    res.criteria += [
        Criterion(
            "intensity x0.37 and x2.9: max |R_k - R| / R",
            worst,
            "<=",
            SUM_RTOL,
            "Section 3.2: exact under pure scaling; float32 shader sums (24 ulp bound)",
        ),
        Criterion(
            "key turned (every angle > 0): smallest median |dR|",
            min(d_med[1:]),
            ">",
            TEXTURE_RTOL,
            "Section 3.2: R depends on the light directions, so Eq. 10 no longer holds (beyond float32 rounding)",
        ),
        Criterion(
            "rank correlation with the angle: median |dR|",
            _spearman(s.light_angles, d_med),
            "info",
            0.0,
            "no claim in the paper on how R changes with the angle",
        ),
        Criterion(
            "rank correlation with the angle: p90 |dR|",
            _spearman(s.light_angles, d_p90),
            "info",
            0.0,
            "no claim in the paper on how R changes with the angle",
        ),
        Criterion(
            "histogram matching: fraction of the lighting error recovered (median over angles)",
            float(np.median(recovered)) if recovered else float("nan"),
            "info",
            0.0,
            "the paper: 'helpful in reducing some of the artifacts'; measured, no claim",
        ),
    ]
    return res


# --- Shadows -------------------------------------------------------------------------------------------------


def shadow_scene(scene: Scene) -> Scene:
    """The scene with its key light raking from the subject's left (low, from the side), so
    that the nose, brows and cheeks cast shadows."""
    key, *rest = scene.lights
    return replace(scene, lights=(replace(key, direction=(0.85, -0.35, -0.4)), *rest))


ShadowFn = Callable[..., np.ndarray]
"""``shadowed(mesh, scene, albedo=True) -> (H, W, 3) float32``: a shadowed Lambert render."""


def check_shadows(
    ctx: Context,
    *,
    shadowed: ShadowFn | None = None,
    occluded: Callable | None = None,
    irradiance: IrradianceFn | None = None,
    appearance: AppearanceFn | None = None,
) -> CheckResult:
    """Shadows (not in Eq. 1): same geometry stays reflectance-independent; across identities
    self-shadowing adds error. Hooks: ``shadowed`` (image renders), ``occluded(mesh, scene)``
    ((H, W) bool, pixels with a light occluded), ``irradiance`` (the bakes, with
    ``shadows=``), ``appearance`` (texture-space appearance textures)."""
    res = CheckResult(
        "shadows",
        "Shadows: visibility V_i in Eq. 1",
        "I = rho (ambient + sum_i V_i I_i max(n.l_i, 0)); R independent of rho for the same geometry",
    )
    if shadowed is None:

        def shadowed(mesh, scene, albedo=True):
            return render_shadowed(ctx.renderer, mesh, scene, albedo=albedo).color

    if occluded is None:

        def occluded(mesh, scene):
            return ~render_shadowed(ctx.renderer, mesh, scene, albedo=False).visibility.all(axis=0)

    irradiance = irradiance or bake_irradiance
    appearance = appearance or _appearance
    s = ctx.settings
    expr = s.expressions[0]
    scene = shadow_scene(ctx.scene)
    lights, ambient = scene.lights, scene.ambient
    a, ap = ctx.mesh(s.person_a), ctx.mesh(s.person_a, expr)
    c, cp = ctx.mesh(s.person_c), ctx.mesh(s.person_c, expr)
    p = pinned(a, ap)
    albedos = [ctx.albedo("light"), ctx.albedo("dark"), *[v for k, v in ctx.albedos().items() if "random" in k][:1]]
    # image space: shadowed renders of A and of A's points with A''s normals
    mask = ctx.render(a, scene, albedo=False).mask
    shadow_fraction = float(occluded(a, scene)[mask].mean())
    r_ref, m_ref = _ratio(shadowed(p.with_texture(ctx.ones), scene), shadowed(a.with_texture(ctx.ones), scene), mask)
    img_worst = 0.0
    for rho in albedos:
        r, m = _ratio(shadowed(p.with_texture(rho), scene), shadowed(a.with_texture(rho), scene), mask)
        img_worst = max(img_worst, float(_rel_rows(r, r_ref, m & m_ref).max()))
    # texture space: irradiance of each mesh with and without baked shadows
    irr = {
        (name, flag): irradiance(mesh, ctx.uvmap, lights, ambient, shadows=flag)
        for name, mesh in (("a", a), ("ap", ap), ("c", c), ("cp", cp))
        for flag in (False, True)
    }
    occluded = {n: (irr[(n, True)] < irr[(n, False)] - 1e-12).any(-1) & ctx.skin_texels for n in ("a", "ap", "c", "cp")}
    r_tex, m_tex = _ratio(irr[("ap", True)], irr[("a", True)], ctx.skin_texels)
    tex_worst = 0.0
    for rho in albedos:
        rt, mt = _ratio(appearance(rho, irr[("ap", True)]), appearance(rho, irr[("a", True)]), m_tex)
        tex_worst = max(tex_worst, float(_rel_rows(rt, r_tex, mt).max()))
    # across identities: R_A vs R_C with and without shadows; where the shadows of A and C differ
    r_a0, _ = _ratio(irr[("ap", False)], irr[("a", False)], ctx.skin_texels)
    r_c0, _ = _ratio(irr[("cp", False)], irr[("c", False)], ctx.skin_texels)
    changed = (np.abs(r_a0 - 1.0) >= CHANGED).any(-1) | (np.abs(r_c0 - 1.0) >= CHANGED).any(-1)
    differ = ((occluded["a"] != occluded["c"]) | (occluded["ap"] != occluded["cp"])) & changed
    regions = {"changed skin": changed, "expression": ctx.region_texels(expr), "shadows differ": differ}
    across = {}
    for flag in (False, True):
        ra, ma = _ratio(irr[("ap", flag)], irr[("a", flag)], ctx.skin_texels)
        rc, mc = _ratio(irr[("cp", flag)], irr[("c", flag)], ctx.skin_texels)
        d = np.abs(ra - rc).max(-1)
        for name, reg in regions.items():
            across[f"{name}, {'shadows' if flag else 'no shadows'}"] = _stats(d[ma & mc & reg])
    res.figures.update(
        {
            "face pixels with a light occluded (image, A)": shadow_fraction,
            "skin texels with a light occluded (A)": float(occluded["a"][ctx.skin_texels].mean()),
            f"skin texels the expression changes whose shadows differ between {s.person_a} and {s.person_c}": float(
                differ[ctx.skin_texels].mean()
            ),
            f"|R_A - R_C| ({s.person_a} vs {s.person_c})": across,
        }
    )
    res.plots.append(
        {
            "name": "shadows_across_identities",
            "kind": "bars",
            "title": f"Shadows: |R_A - R_C|, {s.person_a} vs {s.person_c}, {expr} (texture space)",
            "ylabel": "|R_A - R_C| per texel",
            "groups": list(regions),
            "bars": {
                f"{stat}, {flag}": [across[f"{g}, {flag}"][stat] for g in regions]
                for flag in ("no shadows", "shadows")
                for stat in ("median", "p90")
            },
            "logy": True,
        }
    )
    res.criteria += [
        Criterion(
            "shadows occur: fraction of face pixels with a light occluded",
            shadow_fraction,
            ">=",
            0.01,
            "otherwise the checks below would test nothing",
        ),
        Criterion(
            "image space, shadowed, same points: max |R_rho - R_1| / R_1",
            img_worst,
            "<=",
            TEXTURE_RTOL,
            "V_i multiplies each light's term; rho still cancels (float32 terms summed: 4 roundings)",
        ),
        Criterion(
            "texture space, shadowed bakes, real A': max |R_rho - R| / R",
            tex_worst,
            "<=",
            PRODUCT_RTOL,
            "the same surface point on A and A'; 2 float32 roundings of rho*E",
        ),
        Criterion(
            "expression changes R, shadows of A and C differ: median |R_A - R_C| with / without shadows",
            across["shadows differ, shadows"]["median"] / max(across["shadows differ, no shadows"]["median"], 1e-30),
            ">",
            1.0,
            "a shadow edge that falls elsewhere on B than on A is not in R_B: self-shadowing breaks Eq. 8 there",
        ),
        Criterion(
            "skin the expression changes: p90 |R_A - R_C| with / without shadows",
            across["changed skin, shadows"]["p90"] / max(across["changed skin, no shadows"]["p90"], 1e-30),
            "info",
            0.0,
            "over all changed skin: where both are shadowed only ambient + fill remain, on both sides alike",
        ),
    ]
    return res


# --- Beyond Lambert: pyrender's PBR ---------------------------------------------------------------------


def _quantised_lambert(linear: np.ndarray) -> np.ndarray:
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
        r_shading, m_shading = _ratio(ctx.render(p, albedo=False).color, ctx.render(a, albedo=False).color, mask)
        changed = m_shading & (np.abs(r_shading - 1.0) >= CHANGED).any(-1)
        regions = {"changed": changed, "expression": ctx.region_pixels(expr, a)}
        pbr, lam, qnt = {}, {}, {}
        for tone in tones:
            rho = ctx.albedo(tone)
            pbr[tone] = _ratio(render(p.with_texture(rho), ctx.scene), render(a.with_texture(rho), ctx.scene), mask)
            la, lp = ctx.render(a.with_texture(rho)).color, ctx.render(p.with_texture(rho)).color
            lam[tone] = _ratio(lp, la, mask)
            qnt[tone] = _ratio(_quantised_lambert(lp), _quantised_lambert(la), mask)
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
                row[f"{label}: albedo dependence"] = _stats(dev[m])
            r_p, mp = pbr[tones[0]]
            r_l, ml = lam[tones[0]]
            row["PBR vs Lambert ratio"] = _stats(np.abs(r_p - r_l).max(-1)[reg & mp & ml])
            table[f"{expr} / {name}"] = row
            for key in ("PBR: albedo dependence", "Lambert 8-bit: albedo dependence"):
                plot.setdefault(f"{key}, {name}", []).append(row[key]["median"])
            plot.setdefault(f"PBR vs Lambert, {name}", []).append(row["PBR vs Lambert ratio"]["median"])
    res.figures["per expression and region (median, p90, ...)"] = table
    res.plots.append(
        {
            "name": "pbr_departure",
            "kind": "bars",
            "title": f"Beyond Lambert: pyrender PBR vs Eq. 5 ({s.person_a}; tones {', '.join(tones)})",
            "ylabel": "median relative departure",
            "groups": list(s.expressions),
            "bars": plot,
            "logy": True,
        }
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
        Criterion(
            "PBR vs Lambert ratio, expression region, median (worst expression)",
            max(table[f"{e} / expression"]["PBR vs Lambert ratio"]["median"] for e in s.expressions),
            "info",
            0.0,
            "how much a Lambert-derived ERI misses on PBR renders",
        ),
    ]
    return res


# --- Independent renderer: Mitsuba 3 -------------------------------------------------------------------------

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
    from . import reference as ref_mod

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
    r_eri, m_eri = _ratio(eri["ap"].color, eri["a"].color, keep_box)
    sweep = {}
    for spp in s.mitsuba_spp:
        # one seed for A and A' (common random numbers: the same sub-pixel samples in both, as
        # eri3d's supersampling uses one sub-pixel grid for both)
        ma = reference.render_reference(a, cam, scene.lights, spp=spp, seed=spp)
        map_ = reference.render_reference(ap, cam, scene.lights, spp=spp, seed=spp)
        r_m, m_m = _ratio(map_, ma, keep_box)
        m = m_eri & m_m
        d = np.abs(r_eri - r_m)[m]
        changed = m & (np.abs(r_eri - 1.0) >= CHANGED).any(-1)
        d_changed = np.abs(r_eri - r_m)[changed]
        e = eri["a"].color.astype(np.float64)[m]
        scale = float(np.sum(ma[m] * e) / np.sum(ma[m].astype(np.float64) ** 2))
        shading = np.abs(scale * ma[m] - e) / e.max()
        sweep[spp] = {
            "ratio": _stats(d_changed),
            "ratio, all pixels": _stats(d),
            "shading_rel_to_peak": _stats(shading),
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
        r_c, m_c = _ratio(cap, ca, keep_centre)
        r_e1, m_e1 = _ratio(
            ctx.render(ap, scene, albedo=False).color, ctx.render(a, scene, albedo=False).color, keep_centre
        )
        res.figures["pixel centres (no Monte Carlo noise)"] = {"ratio": _stats(np.abs(r_c - r_e1)[m_c & m_e1])}
    res.plots.append(
        {
            "name": "mitsuba_spp",
            "title": f"eri3d vs Mitsuba 3, wrinkled head ({expr}), {s.mitsuba_size} px, box filter",
            "xlabel": "Mitsuba samples per pixel",
            "ylabel": "|R_eri3d - R_mitsuba|, pixels where |R - 1| >= 1e-3",
            "x": spps,
            "lines": {
                "median": [sweep[n]["ratio"]["median"] for n in spps],
                "p99": [sweep[n]["ratio"]["p99"] for n in spps],
                "1/sqrt(spp) from the first p99": [sweep[spps[0]]["ratio"]["p99"] * np.sqrt(spps[0] / n) for n in spps],
            },
            "logx": True,
            "logy": True,
        }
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


def check_blender(ctx: Context, **kwargs) -> CheckResult:
    """Blender's Cycles against eri3d on the wrinkle maps' ``.blend``: see
    :mod:`eri3d.validate.blender_check` (imported here on use: it imports this module)."""
    from .blender_check import check_blender as run

    return run(ctx, **kwargs)


# --- running ---------------------------------------------------------------------------------------------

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
