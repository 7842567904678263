"""Rendered ground truth of the built-in faces: people with their own skin, rendered under one
:class:`~eri3d.render.Scene`, with their feature points and expression regions.

A :class:`Studio` is what the demo, the validation and the dataset generator share: it
renders any person with any expression (wrinkles included) and returns a :class:`Shot`:
linear and display images, the silhouette-free mask, the projected feature points with
their visibility and, on request, the pixels of an expression's region.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InputError
from ..faces.albedo import SKIN_TONES_SRGB, skin_albedo
from ..faces.landmarks import LANDMARK_NAMES, project_landmarks, support_points
from ..faces.model import FaceModel, load_face_model
from ..faces.regions import pixel_region, region_vertices
from ..geometry.mesh import TexturedMesh
from ..render.renderer import Renderer, shared_renderer
from ..render.scene import Scene

__all__ = ["Person", "Shot", "Studio"]


@dataclass(frozen=True)
class Person:
    """Who is rendered: an ``identity`` (a built-in name or a dict of MakeHuman targets, see
    :meth:`FaceModel.identity_vertices`), a skin ``tone`` (:data:`SKIN_TONES_SRGB`; ``None``
    = the built-in identity's own) and the ``seed`` of the procedural skin."""

    identity: str | tuple = "default"
    tone: str | None = None
    seed: int = 0

    def __post_init__(self):
        if isinstance(self.identity, dict):  # frozen, hashable form of {"macros": {...}, "shape": {...}}
            frozen = tuple(sorted((k, tuple(sorted(v.items()))) for k, v in self.identity.items()))
            object.__setattr__(self, "identity", frozen)

    def identity_spec(self):
        """The identity as :meth:`FaceModel.identity_vertices` takes it (a name or a dict)."""
        if isinstance(self.identity, str):
            return self.identity
        return {k: dict(v) for k, v in self.identity}

    def resolved_tone(self, model: FaceModel) -> str:
        if self.tone is not None:
            if self.tone not in SKIN_TONES_SRGB:
                raise InputError(f"tone: {self.tone!r}; expected one of {', '.join(SKIN_TONES_SRGB)}")
            return self.tone
        if isinstance(self.identity, str) and self.identity in model.identity_names:
            return model.identity_tone(self.identity)
        return "medium"


@dataclass
class Shot:
    """One render: ``linear`` (H, W, 3) float32 linear light, ``display`` (H, W, 3) float32
    display-encoded in [0, 1], ``mask`` (H, W) bool (silhouette-free), ``points`` feature
    points (L, 2) pixels, ``visible`` (L,) bool, ``region`` (H, W) bool or None (pixels
    showing the asked expression's region), ``mesh`` the rendered mesh."""

    linear: np.ndarray
    display: np.ndarray
    mask: np.ndarray
    points: np.ndarray
    visible: np.ndarray
    region: np.ndarray | None
    mesh: TexturedMesh


class Studio:
    """Renders people of one face model under one scene.

    Parameters
    ----------
    scene : Scene
        Camera, lights and ambient of every shot.
    model : FaceModel, optional
        Default :func:`load_face_model`.
    renderer : Renderer, optional
        Default the process's :func:`shared_renderer`.
    subdivisions : int
        Loop subdivision level of the meshes (2: about 77k vertices, enough for wrinkles).
    texture_size : int
        Size of the procedural albedo textures.
    support : bool
        Use the model's support points (forehead, scalp, cheeks) besides the 68 landmarks
        as feature points.
    supersample : odd int
        Antialiasing of Lambert renders (:meth:`eri3d.render.Renderer.render`).
    """

    def __init__(
        self,
        scene: Scene,
        *,
        model: FaceModel | None = None,
        renderer: Renderer | None = None,
        subdivisions: int = 2,
        texture_size: int = 1024,
        support: bool = True,
        supersample: int = 1,
    ):
        self.scene = scene
        self.model = model or load_face_model()
        self.renderer = renderer or shared_renderer(scene.camera.width, scene.camera.height)
        self.subdivisions = subdivisions
        self.texture_size = texture_size
        self.supersample = supersample
        extra = support_points(self.model) if support else np.zeros(0, np.int64)
        self.point_index = np.r_[self.model.landmark_indices, extra].astype(np.int64)
        self.point_names = LANDMARK_NAMES + tuple(f"support_{i}" for i in range(len(extra)))
        self._mesh = lru_cache(maxsize=8)(self._make_mesh)
        self._albedo = lru_cache(maxsize=4)(self._make_albedo)

    def _make_albedo(self, tone: str, seed: int) -> np.ndarray:
        return skin_albedo(tone, seed=seed, size=self.texture_size, model=self.model)

    def albedo(self, person: Person) -> np.ndarray:
        """The person's linear albedo texture (cached by tone and seed)."""
        return self._albedo(person.resolved_tone(self.model), person.seed)

    def _make_mesh(self, person: Person, expression, wrinkles: bool) -> TexturedMesh:
        expr = list(expression) if isinstance(expression, tuple) else expression
        return self.model.mesh(
            person.identity_spec(), expr, subdivisions=self.subdivisions, albedo=self.albedo(person), wrinkles=wrinkles
        )

    def mesh(self, person: Person, expression, *, wrinkles: bool = True) -> TexturedMesh:
        """The person's mesh with ``expression`` (a preset name, or a tuple of them), with
        (or without) its wrinkles, and the person's albedo (cached)."""
        return self._mesh(person, expression, wrinkles)

    def shoot(
        self,
        person: Person,
        expression,
        shading: str = "lambert",
        *,
        region_expression=None,
        scene: Scene | None = None,
        mesh: TexturedMesh | None = None,
    ) -> Shot:
        """Render ``person`` with ``expression`` under the studio's scene (or ``scene``), with
        ``shading`` "lambert" or "pbr"; with ``region_expression``, also the pixels of that
        expression's region. ``mesh`` replaces the person's mesh (e.g. another albedo)."""
        mesh = self.mesh(person, expression) if mesh is None else mesh
        scene = scene or self.scene
        k = self.supersample if shading == "lambert" else 1
        res = scene.render(self.renderer, mesh, shading=shading, passes=("depth", "face_id", "bary"), supersample=k)
        xy, visible = project_landmarks(mesh.vertices[self.point_index], scene.camera, res.depth)
        region = None
        if region_expression is not None:
            inside = region_vertices(self.model, region_expression, self.subdivisions)
            region = pixel_region(inside, mesh.faces, res.face_id, res.bary)
        return Shot(res.linear, res.display, res.mask, xy, visible, region, mesh)
