"""What the checks share: the :class:`Context` (settings, the face model, the renderer, the
scene, the UV raster, cached meshes and albedos), :func:`pinned` and :func:`blend_identity`
(the meshes several checks build), and the hooks' types with their defaults: a check's
``render``, ``ratio``, ``irradiance`` or ``appearance`` keyword replaces the piece it
verifies (:func:`default_render`, :func:`default_ratio`, :func:`appearance_texture`).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property

import numpy as np

from ...faces.albedo import SKIN_TONES_SRGB, skin_albedo
from ...faces.model import DEFAULT_MACROS, FaceModel, load_face_model
from ...faces.presets import IDENTITIES
from ...faces.regions import expression_region_mask, pixel_region, region_vertices
from ...geometry.mesh import TexturedMesh
from ...render.renderer import Renderer, shared_renderer
from ...render.scene import Scene, default_scene
from ...texture.bake import bake_ratio
from ...texture.rasterize import UVMap, uv_rasterize
from .base import Settings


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
        from ..groundtruth import Studio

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


RenderFn = Callable[..., np.ndarray]
"""``render(mesh, scene, albedo=True) -> (H, W, 3) float32`` linear colour."""

IrradianceFn = Callable[..., np.ndarray]
"""``irradiance(mesh, uvmap, lights, ambient, shadows=False) -> (N, N, 3)`` baked Lambert irradiance."""

AppearanceFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``appearance(albedo, irradiance) -> (N, N, 3) float32``: an appearance texture (lighting baked in)."""


def appearance_texture(rho: np.ndarray, irradiance: np.ndarray) -> np.ndarray:
    return (rho * irradiance).astype(np.float32)


def default_render(ctx: Context) -> RenderFn:
    return lambda mesh, scene, albedo=True: ctx.render(mesh, scene, albedo=albedo).color


RatioFn = Callable[..., np.ndarray]
"""``ratio(neutral, expression, lights, uvmap, ambient) -> (N, N) or (N, N, 3) float32`` baked ERI."""


def default_ratio(neutral, expression, lights, uvmap, ambient):
    return bake_ratio(neutral, expression, lights, uvmap, ambient=ambient).ratio
