"""The user's own expression source: A and A' as meshes (a scan pair, or a blendshape rig at
some weights), mapped onto B in texture space (the paper's Steps 1-5 and Section 6 with
the user's A instead of a built-in face).

**Sources.** :func:`pair_source` takes A and A' of one topology (vertex ``i`` of A' is
vertex ``i`` of A in the files' own index space); :func:`rig_source` takes a rig
(:func:`eri3d.io.rigs.read_rig`) and ARKit weights, A' = neutral + sum_i w_i delta_i.

**Geometry** (``geometry``): how B gets A's motion.

* ``"direct"``: A and B share a topology (any two ICT FaceKit people do): B' = B + A's
  displacement, vertex by vertex (files of one rig share its frame and units). Exact when
  B's true expression is additive, as ICT's are: report it as the ceiling, it needs no ERI.
* ``"model"``: through the face model, the hub of ``map3d --target``: both A and B are
  registered (:func:`eri3d.meshes.transfer.register_user_mesh`), A's displacement is
  sampled onto the model fitted to A (each model vertex's closest point on A), and carried
  onto B as a built-in expression is (:func:`eri3d.meshes.transfer.transfer_displacement`).
  What reaches B is A's motion as the model's surface can hold it.
* ``"none"``: B keeps its neutral geometry; the ERI carries the whole shading change.

``"auto"`` is direct when A and B share a topology, else model.

**ERI** (``use``), baked on A's own surface in A's own UV layout, then carried to B:

* ``"shaded"`` (use b): R = E(A') / E(A_carried'), the Lambert irradiance of A' over that of
  A moved as B is moved (A' itself for direct geometry, so R = 1: the geometry carries all
  of it; A + the model's round trip of A's displacement for model geometry: the detail
  the model loses, left out where the round trip misses A' by more than
  :data:`CARRY_TOLERANCE_MM`; A itself for none: the paper's full ERI). B's texture is its
  albedo.
* ``"appearance"`` (use a): R = A''s texture / A's texture, the paper's appearance ratio in
  UV, when both files have textures (luma ratio, Section 3.2); else E(A') / E(A). B's
  texture is its lit appearance, shown unlit.

A is baked in the model frame (moved by the inverse of its landmark similarity), under the
scene's lights, so they fall on A as they fall on the model. The ERI reaches B's texels
through the files' shared triangles (direct) or, through the model, texel by texel: B's
texel -> its point on the model fitted to B -> the same model point fitted to A -> the
closest point of A -> A's UV.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import InputError
from ..faces.model import FaceModel
from ..geometry.closest import SurfaceQuery
from ..geometry.mesh import TexturedMesh
from ..io.meshfiles import MeshData, welded_normals
from ..io.rigs import Rig, same_topology
from ..render.scene import Scene
from ..texture.bake import TextureRatio, bake_ratio, ratio_of
from ..texture.mapping import apply_texture_ratio
from ._sampling import sample_bilinear
from .register import MAP_DISTANCE_MM, Registration, Similarity, fit_landmarks
from .transfer import DEFAULT_FRAMES, register_user_mesh, transfer_displacement
from .unwrap import UserMesh, prepare_user_mesh

__all__ = [
    "ExpressionSource",
    "pair_source",
    "rig_source",
    "same_topology",
    "SourceMappingResult",
    "map_source_expression",
    "map_mesh_expression",
    "builtin_as_mesh",
]

Geometry = Literal["auto", "direct", "model", "none"]
NO_MOTION = 1e-9
"""A' whose largest displacement from A is at most this fraction of A's size is A (no expression)."""


@dataclass(frozen=True, eq=False)
class ExpressionSource:
    """A and A': ``neutral`` (A as read), ``expression`` (V, 3) A''s positions per loaded
    vertex of A (A's units), ``name`` (for reports), ``expression_data`` (A' as read, for
    its texture; None for a rig), ``weights`` (a rig's ARKit weights), ``missing`` (the
    weights' blendshapes the rig has no shape for)."""

    neutral: MeshData
    expression: np.ndarray
    name: str
    expression_data: MeshData | None = None
    weights: dict | None = None
    missing: tuple[str, ...] = ()

    @property
    def displacement(self) -> np.ndarray:
        return self.expression - self.neutral.vertices


def _check_motion(a: MeshData, d: np.ndarray, what: str) -> None:
    size = float(np.linalg.norm(np.ptp(a.vertices, axis=0)))
    if not np.isfinite(d).all():
        raise InputError(f"{what}: its positions hold NaN or Inf")
    if np.abs(d).max(initial=0.0) <= NO_MOTION * size:
        raise InputError(f"{what}: identical to the neutral A; expected an expression (A' moved from A)")


def pair_source(a: MeshData, a_prime: MeshData) -> ExpressionSource:
    """A and A' of one topology (see the module docstring); one-line errors name A'."""
    name = str(a_prime.source or "A'")
    if not same_topology(a, a_prime):
        raise InputError(
            f"{name}: its topology differs from {a.source or 'A'} ({a_prime.n_file_vertices} vertices, "
            f"{len(a_prime.faces)} triangles against {a.n_file_vertices}, {len(a.faces)}); a pair A, A' needs one "
            "topology (vertex i of A' is vertex i of A), e.g. two exports of one rig"
        )
    file_pos = np.full((a_prime.n_file_vertices, 3), np.nan)
    file_pos[a_prime.file_vertex] = a_prime.vertices
    expression = file_pos[a.file_vertex]
    _check_motion(a, expression - a.vertices, name)
    label = f"{getattr(a.source, 'name', 'A')} -> {getattr(a_prime.source, 'name', 'A_prime')}"
    return ExpressionSource(a, expression, label, expression_data=a_prime)


def rig_source(rig: Rig, weights: dict[str, float]) -> ExpressionSource:
    """A = the rig's neutral, A' = neutral + its shapes at ARKit ``weights``."""
    missing = rig.missing(weights)
    if missing and len(missing) == sum(1 for w in weights.values() if w):
        raise InputError(
            f"{rig.source}: the rig has none of the blendshapes the weights name ({', '.join(missing[:6])}); "
            f"it has {', '.join(sorted({n for n, _ in rig.keys.values()})[:8])} ..."
        )
    d = rig.displacement(weights)
    _check_motion(rig.neutral, d, f"{rig.source} at {weights}")
    label = f"{rig.source.name} at " + ", ".join(f"{k}={v:g}" for k, v in weights.items() if v)
    return ExpressionSource(rig.neutral, rig.neutral.vertices + d, label, weights=dict(weights), missing=tuple(missing))


@dataclass(frozen=True, eq=False)
class SourceMappingResult:
    """What :func:`map_source_expression` returns (meshes in B's frame and units).

    ``eri`` the ERI in B's UV layout (the working atlas); ``texture`` B's new texture;
    ``mesh`` B' with it, ``geometry_only`` B' with B's own texture; ``user`` B prepared;
    ``source_user`` A prepared; ``source_eri`` the ERI in A's layout; ``registration`` /
    ``source_registration`` B's and A's fits (None for direct geometry); ``similarity`` /
    ``source_similarity`` their landmark similarities; ``geometry``, ``use``.
    """

    eri: TextureRatio
    texture: np.ndarray
    mesh: TexturedMesh
    geometry_only: TexturedMesh
    user: UserMesh
    source_user: UserMesh
    source_eri: TextureRatio
    registration: Registration | None
    source_registration: Registration | None
    similarity: Similarity
    source_similarity: Similarity
    geometry: str
    use: str

    @property
    def unlit(self) -> bool:
        return self.use == "appearance"


def _in_model_frame(mesh: TexturedMesh, sim: Similarity, vertices=None) -> TexturedMesh:
    v = sim.invert(mesh.vertices if vertices is None else vertices)
    return TexturedMesh(v, mesh.faces, mesh.uv, welded_normals(v, mesh.faces))


MOTION_SMOOTHNESS = 1e-3
"""Weight of the Laplacian term that extends A's motion over the model where A has no
vertex (relative to the data term's unit weights)."""


def _model_displacement(model: FaceModel, reg_a: Registration, d_model_frame) -> np.ndarray:
    """A's displacement as the model's surface holds it: per split vertex of the fitted
    level (V_s, 3), the least-squares field whose interpolation at A's mapped skin
    vertices (A's dense map) best reproduces their displacement ``d_model_frame`` (V_a, 3,
    model frame), with a small graph-Laplacian term (:data:`MOTION_SMOOTHNESS`) that
    carries it smoothly where A maps nothing (and gives zero on parts A never touches)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve

    from ..geometry.graph import adjacency

    lv = model.level(reg_a.subdivisions)
    weld = lv.topology.weld
    n = int(weld.max()) + 1
    vm = reg_a.vertex_map
    ok = vm.mapped & (reg_a.parts.skin if reg_a.parts is not None else True)
    rows = np.repeat(np.arange(int(ok.sum())), 3)
    cols = weld[reg_a.faces[vm.face[ok]]].reshape(-1)
    w = sp.csr_matrix((vm.bary[ok].reshape(-1), (rows, cols)), shape=(int(ok.sum()), n))
    adj = adjacency(weld[reg_a.faces], n)
    lap = sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj
    lhs = (w.T @ w + MOTION_SMOOTHNESS * (lap.T @ lap) + 1e-9 * sp.identity(n)).tocsc()
    rhs = w.T @ np.asarray(d_model_frame)[ok]
    welded = np.asarray(spsolve(lhs, rhs)).reshape(n, 3)
    return welded[weld]


CARRY_TOLERANCE_MM = 1.0
"""A detail ERI texel whose point of A' lies farther than this (model mm) from where the
geometry transfer puts it is not detail but a place the transfer cannot follow (a lip's
rim rolling over): it holds 1.0 (invalid)."""


def _trusted(ratio: TextureRatio, a_user: UserMesh, carried, expression) -> TextureRatio:
    """``ratio`` invalid (1.0) where the carried geometry misses A' by more than
    :data:`CARRY_TOLERANCE_MM` (interpolated per texel from the vertices' gaps)."""
    gap = 1000.0 * np.linalg.norm(np.asarray(carried) - np.asarray(expression), axis=1)
    far = a_user.uvmap.interpolate(gap[:, None])[..., 0] > CARRY_TOLERANCE_MM
    valid = ratio.valid & ~far
    out = ratio.ratio.copy()
    out[~valid] = 1.0
    return TextureRatio(out, valid, ratio.mode)


def _sample_ratio(ratio: TextureRatio, uv, ok) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear samples (M, C) of an ERI at UVs (M, 2), with its validity at the nearest texel."""
    from ..texture.gutters import fill_gutters

    filled = fill_gutters(ratio.ratio, ratio.valid) if ratio.valid.any() else ratio.ratio
    n = ratio.valid.shape[0]
    row = np.clip(np.rint((1.0 - uv[:, 1]) * n - 0.5).astype(np.int64), 0, n - 1)
    col = np.clip(np.rint(uv[:, 0] * n - 0.5).astype(np.int64), 0, n - 1)
    return sample_bilinear(filled, uv), ok & ratio.valid[row, col]


def _carry_ratio(ratio_a: TextureRatio, a_user: UserMesh, b_user: UserMesh, *, direct: bool, regs=None) -> TextureRatio:
    """A's ERI at every covered texel of B's layout (module docstring); 1.0 where invalid."""
    uvmap = b_user.uvmap
    cov = uvmap.coverage
    face, bary = uvmap.face_id[cov], uvmap.bary[cov]
    if direct:  # the files' shared triangles: the same (triangle, barycentrics) on A
        uv = np.einsum("mk,mkc->mc", bary, a_user.mesh.uv[a_user.mesh.faces[face]])
        ok = np.ones(len(face), bool)
    else:
        reg_a, reg_b = regs
        skin_b = reg_b.parts.skin[b_user.mesh.faces].all(axis=1)[face] if reg_b.parts is not None else True
        points = reg_b.similarity.invert(np.einsum("mk,mkc->mc", bary, b_user.mesh.vertices[b_user.mesh.faces[face]]))
        on_b = SurfaceQuery(reg_b.fitted, reg_b.faces).closest(points)
        model_pt = np.einsum("mk,mkc->mc", on_b.bary, reg_a.fitted[reg_b.faces[on_b.face]])
        a_points = reg_a.similarity.invert(a_user.mesh.vertices)
        skin_a = reg_a.parts.skin if reg_a.parts is not None else np.ones(len(a_points), bool)
        a_faces = a_user.mesh.faces[skin_a[a_user.mesh.faces].all(axis=1)]
        on_a = SurfaceQuery(a_points, a_faces).closest(model_pt)
        uv = np.einsum("mk,mkc->mc", on_a.bary, a_user.mesh.uv[a_faces[on_a.face]])
        ok = skin_b & (1000.0 * on_b.distance <= MAP_DISTANCE_MM) & (1000.0 * on_a.distance <= MAP_DISTANCE_MM)
    values, ok = _sample_ratio(ratio_a, uv, ok)
    out = np.ones(cov.shape + ratio_a.ratio.shape[2:], np.float32)
    valid = np.zeros(cov.shape, bool)
    idx = np.flatnonzero(cov)[ok]
    out.reshape(-1, *ratio_a.ratio.shape[2:])[idx] = values[ok]
    valid.reshape(-1)[idx] = True
    return TextureRatio(out, valid, ratio_a.mode)


def _texture_ratio(a_user: UserMesh, source: ExpressionSource) -> TextureRatio | None:
    """A''s texture over A's in A's atlas (luma ratio), when both files have a texture."""
    from .unwrap import rebake_colour

    if source.expression_data is None or not a_user.has_colour:
        return None
    tex_p, coloured = rebake_colour(source.expression_data, a_user.uvmap, a_user.layout)
    if not coloured:
        return None
    return ratio_of(tex_p.astype(np.float64), a_user.mesh.texture.astype(np.float64), a_user.uvmap.coverage, "single")


def map_source_expression(
    model: FaceModel,
    source: ExpressionSource,
    target: MeshData | UserMesh,
    landmarks,
    scene: Scene,
    *,
    source_landmarks=None,
    use: str = "shaded",
    geometry: Geometry = "auto",
    texture_size: int = 1024,
    subdivisions: int = 2,
    frames: str = DEFAULT_FRAMES,
    part_overrides=None,
    model_landmarks=None,
    source_model_landmarks=None,
    registrations: tuple[Registration, Registration] | None = None,
) -> SourceMappingResult:
    """Map the user's A -> A' onto B (see the module docstring).

    Parameters
    ----------
    source : ExpressionSource
    target : MeshData or UserMesh
        B, as read or prepared.
    landmarks
        B's iBUG-68 landmarks (:func:`eri3d.meshes.register.landmark_pairs`; vertex indices
        in B's file index space). For direct geometry they also serve A (same topology).
    scene : Scene
        The lights the ERI is baked under, in the model frame.
    source_landmarks
        A's landmarks (needed for model geometry; default ``landmarks`` when A and B share
        a topology).
    use : {"shaded", "appearance"}, geometry : {"auto", "direct", "model", "none"}
    texture_size, subdivisions, frames, part_overrides, model_landmarks, source_model_landmarks
        As :func:`eri3d.meshes.transfer.map_to_user_mesh` (``model_landmarks``: the model
        side for detected landmarks, B's and A's).
    registrations : (Registration or None, Registration or None), optional
        A's and B's fits to the model, used instead of registering (None: register): from
        an earlier call on the same A (neutral) and B with the same options
        (``result.source_registration``, ``result.registration``; several expressions of
        one pair), or B's exact fit when B is a built-in identity
        (:func:`eri3d.meshes.transfer.builtin_registration`).
    """
    if use not in ("shaded", "appearance"):
        raise InputError(f"use: {use!r}; expected 'shaded' or 'appearance'")
    if geometry not in ("auto", "direct", "model", "none"):
        raise InputError(f"geometry: {geometry!r}; expected 'auto', 'direct', 'model' or 'none'")
    b_user = target if isinstance(target, UserMesh) else prepare_user_mesh(target, texture_size)
    a_data = source.neutral
    shared = same_topology(a_data, b_user.source)
    if geometry == "auto":
        geometry = "direct" if shared else "model"
    if geometry == "direct" and not shared:
        raise InputError(
            f"geometry: 'direct' needs A and B of one topology; {a_data.source or 'A'} has {a_data.n_file_vertices} "
            f"vertices, {b_user.source.source or 'B'} {b_user.source.n_file_vertices}: use 'model'"
        )
    if source_landmarks is None:
        if not shared:
            raise InputError("source_landmarks: A's landmarks are needed when A and B have different topologies")
        source_landmarks = landmarks
    a_user = prepare_user_mesh(a_data, b_user.texture_size)
    a_expr = source.expression[a_user.source_vertex]
    reg_a = reg_b = None
    through_model = geometry == "model" or not shared  # the ERI needs the model to reach B
    if through_model:
        reg_a, reg_b = registrations if registrations is not None else (None, None)
        for r, u, who in ((reg_a, a_user, "A"), (reg_b, b_user, "B")):
            if r is not None and (r.subdivisions != subdivisions or len(r.vertex_map.face) != len(u.mesh.vertices)):
                raise InputError(
                    f"registrations: {who}'s fit is not of this {who} at subdivisions {subdivisions} (expected an "
                    "earlier model-geometry result's source_registration / registration, or None)"
                )
        if reg_a is None:
            reg_a = register_user_mesh(
                model,
                a_user,
                source_landmarks,
                subdivisions=subdivisions,
                model_landmarks=source_model_landmarks,
                part_overrides=part_overrides,
            )
        if reg_b is None:
            reg_b = register_user_mesh(
                model,
                b_user,
                landmarks,
                subdivisions=subdivisions,
                model_landmarks=model_landmarks,
                part_overrides=part_overrides,
            )
        sim_a, sim_b = reg_a.similarity, reg_b.similarity
    else:
        sim_b = fit_landmarks(
            model,
            b_user.source.vertices,
            b_user.source.faces,
            landmarks,
            landmark_vertices=b_user.source.file_positions(),
            model_landmarks=model_landmarks,
        ).similarity
        sim_a = fit_landmarks(
            model,
            a_data.vertices,
            a_data.faces,
            source_landmarks,
            landmark_vertices=a_data.file_positions(),
            model_landmarks=source_model_landmarks,
        ).similarity
    a_model = _in_model_frame(a_user.mesh, sim_a)
    a_prime_model = _in_model_frame(a_user.mesh, sim_a, a_expr)
    d_model = a_prime_model.vertices - a_model.vertices  # A's motion, model frame
    b = b_user.mesh
    if geometry == "direct":  # one rig's files: one frame and units
        offset = np.zeros((b_user.source.n_file_vertices, 3))
        offset[a_data.file_vertex] = source.displacement
        b_moved = b.vertices + offset[b_user.source.file_vertex[b_user.source_vertex]]
        carried = a_prime_model
    elif geometry == "model":
        d_fitted = _model_displacement(model, reg_a, d_model)
        b_moved = transfer_displacement(reg_b, b, reg_a.fitted, d_fitted, frames=frames)
        back = reg_a.vertex_map.interpolate(reg_a.faces, d_fitted)  # the model's round trip of A's motion
        carried = _in_model_frame(a_user.mesh, Similarity(1.0, np.eye(3), np.zeros(3)), a_model.vertices + back)
    else:
        b_moved = b.vertices.copy()
        carried = a_model
    if use == "appearance":
        ratio_a = _texture_ratio(a_user, source)
        if ratio_a is None:
            ratio_a = bake_ratio(a_model, a_prime_model, scene.lights, a_user.uvmap, ambient=scene.ambient)
    else:
        ratio_a = bake_ratio(carried, a_prime_model, scene.lights, a_user.uvmap, ambient=scene.ambient)
        ratio_a = _trusted(ratio_a, a_user, carried.vertices, a_prime_model.vertices)
    eri = _carry_ratio(ratio_a, a_user, b_user, direct=not through_model, regs=(reg_a, reg_b))
    new = b_user.fill_gutters(apply_texture_ratio(b.texture, eri))
    b_prime = TexturedMesh(b_moved, b.faces, b.uv, welded_normals(b_moved, b.faces))
    return SourceMappingResult(
        eri,
        new,
        b_prime.with_texture(new),
        b_prime.with_texture(b.texture),
        b_user,
        a_user,
        ratio_a,
        reg_b,
        reg_a,
        sim_b,
        sim_a,
        geometry,
        use,
    )


def map_mesh_expression(
    target,
    landmarks,
    *,
    source=None,
    source_expression=None,
    rig=None,
    weights=None,
    source_landmarks=None,
    scene: Scene | None = None,
    model: FaceModel | None = None,
    **options,
) -> SourceMappingResult:
    """The user's own expression onto a mesh in one call (the Python side of ``eri3d map3d
    --source A --source-expression A' --target B``).

    ``target`` B and ``source`` / ``source_expression`` A, A' are paths or
    :class:`~eri3d.io.meshfiles.MeshData`; or ``rig`` (a folder, a GLB, or a
    :class:`~eri3d.io.rigs.Rig`) with ``weights`` (ARKit ``{name: weight}``, a preset name
    or ``"name=value,..."``). ``landmarks`` / ``source_landmarks``: B's and A's (vertex
    indices in the file's own index space, or points). ``scene`` defaults to
    :func:`eri3d.render.default_scene`; ``options`` go to :func:`map_source_expression`.
    """
    from ..faces.model import load_face_model
    from ..faces.presets import EXPRESSIONS
    from ..io.meshfiles import read_mesh
    from ..io.rigs import parse_weights, read_rig
    from ..render.scene import default_scene

    def as_mesh(x):
        return x if isinstance(x, MeshData) else read_mesh(x)

    if rig is not None:
        if source is not None or source_expression is not None:
            raise InputError("rig: give a rig, or a source and source_expression, not both")
        w = (
            dict(EXPRESSIONS[weights])
            if isinstance(weights, str) and weights in EXPRESSIONS
            else parse_weights(weights)
        )
        src = rig_source(rig if isinstance(rig, Rig) else read_rig(rig), w)
    elif source is not None and source_expression is not None:
        src = pair_source(as_mesh(source), as_mesh(source_expression))
    else:
        raise InputError("source: expected source and source_expression (A, A'), or a rig with weights")
    return map_source_expression(
        model or load_face_model(),
        src,
        target if isinstance(target, UserMesh) else as_mesh(target),
        landmarks,
        scene or default_scene(),
        source_landmarks=source_landmarks,
        **options,
    )


def builtin_as_mesh(model, identity: str, subdivisions: int, texture_size: int) -> tuple[MeshData, np.ndarray]:
    """A built-in identity as a user's mesh would come (metres, its albedo as the texture,
    file order = the model's vertices) and its 68 landmark indices."""
    from ..faces.albedo import skin_albedo

    albedo = skin_albedo(model.identity_tone(identity), seed=1, size=texture_size, model=model)  # map_builtin's B
    mesh = model.mesh(identity, "neutral", subdivisions=subdivisions, wrinkles=False, albedo=albedo)
    return MeshData(mesh.vertices, mesh.faces, uv=mesh.uv, normals=mesh.normals, texture=albedo), model.landmark_indices
