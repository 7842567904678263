"""Carrying an expression and its ERI from the face model onto a user's mesh.

Geometry (the paper's Step 2 lifted to 3D): deformation transfer of A -> A' onto B by
displacements in local surface frames. A user vertex is mapped onto the model's surface
(a triangle and barycentrics: :class:`~eri3d.meshes.register.Registration`); there the
smooth expression's displacement ``d = A' - A`` is interpolated and written in an
orthonormal frame of A's surface, ``(t, n x t, n)``: ``n`` A's normal (averaged over about
:data:`FRAME_SMOOTHING_MM`, so the frame follows the face's shape, not a lip's edge) and
``t`` the model's x axis (subject's right to left) projected onto the tangent plane (its
y axis where x is nearly normal), ``c = (t.d, (n x t).d, n.d)``. B's frame is built at
the same model point on the *fitted* model (B's shape on the model's topology): its
normal ``n_B`` (averaged alike) and ``t_B`` = A's ``t`` projected onto B's tangent plane,
so both frames share their tangent direction; then ``d_B = s R (c_0 t_B + c_1 (n_B x t_B)
+ c_2 n_B)`` in B's frame (``s R`` the registration's similarity: B's units and pose). A
push along A's normal stays along B's normal and a slide along the skin stays a slide
along B's skin, whatever B's shape, size and pose. Where ``n`` and ``n_B`` differ by more
than :data:`MAX_FRAME_ANGLE_DEG` the frames are not trusted and ``d`` is carried
unrotated; ``frames="global"`` does that everywhere (``d_B = s R d``).

ERI: the texture-space ERI of A (:func:`eri3d.texture.detail_ratio` or
:func:`eri3d.texture.bake_ratio`, in the model's UV layout) is resampled into B's own UV
layout through the dense map (:func:`texel_map`): each of B's texels shows a surface point
whose model UV is known, and the model's ERI, its gutters filled so that a bilinear tap at
an island's edge reads only that island, is sampled there. Texels whose model point is
invalid in the ERI or unmapped hold 1.0; B's new texture has its gutters filled
(:func:`eri3d.texture.fill_gutters`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import InputError
from ..faces.model import FaceModel
from ..geometry.mesh import TexturedMesh
from ..io.meshfiles import MeshData, welded_normals
from ..io.pointfiles import resolve_landmarks
from ..render.scene import Scene
from ..texture.bake import TextureRatio, bake_ratio
from ..texture.gutters import fill_gutters, island_of_faces
from ..texture.mapping import apply_texture_ratio, detail_ratio
from ..texture.rasterize import UVMap, uv_rasterize
from ._sampling import sample_bilinear
from .register import Registration, face_parts, group_parts, mesh_pieces, register_to_model, surface_map
from .unwrap import UserMesh, prepare_user_mesh

__all__ = [
    "TexelMap",
    "texel_map",
    "local_frames",
    "transfer_expression",
    "resample_ratio",
    "UserMappingResult",
    "map_to_user_mesh",
]

Frames = Literal["local", "global"]

MAX_FRAME_ANGLE_DEG = 45.0
"""Largest angle between A's normal at a mapped point and B's normal for which the
displacement is carried in local frames; beyond it (a thin lip edge, a fold the fit did
not follow) it is carried unrotated."""


# --- texels -> the model's surface ------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TexelMap:
    """Each texel of a user mesh's UV layout on the model's surface.

    ``model_uv`` (N, N, 2) float64: the model UV (u right, v up) of the surface point the
    texel shows (0 where not ``valid``); ``valid`` (N, N) bool: covered by the user's
    layout and mapped onto the model.
    """

    model_uv: np.ndarray
    valid: np.ndarray


def texel_map(model: FaceModel, reg: Registration, user: TexturedMesh, uvmap: UVMap) -> TexelMap:
    """Map every covered texel of ``uvmap`` (``user``'s layout) to a model UV.

    Inside a user triangle whose corners map to nearby points of one UV island of the
    model, the model UV is interpolated from the corners' (exact at the corners; the
    closest-point map is smooth). "Nearby": the corners' model-UV edges are at most
    :data:`UV_STRETCH_SLACK` times as long, per unit of 3D edge length, as the model's
    own triangles there allow. Texels of the other triangles -- across a model UV seam,
    or with an unmapped corner -- are mapped one by one (closest point on the fitted
    surface).
    """
    lv = model.level(reg.subdivisions)
    faces, uv_model = lv.topology.faces, lv.uv
    vm = reg.vertex_map
    corner_uv = vm.interpolate(faces, uv_model)  # (V, 2)
    island = island_of_faces(faces)
    vertex_island = np.where(vm.mapped, island[np.maximum(vm.face, 0)], -1)
    fi = vertex_island[user.faces]
    smooth = (fi[:, 0] >= 0) & (fi[:, 0] == fi[:, 1]) & (fi[:, 1] == fi[:, 2])
    # UV length per metre of each model face, and of each user face's corners
    stretch = _uv_stretch(reg.fitted, faces, uv_model)
    allowed = UV_STRETCH_SLACK * stretch[np.maximum(vm.face, 0)][user.faces].max(axis=1)
    points = reg.similarity.invert(user.vertices)
    smooth &= _uv_stretch(points, user.faces, corner_uv) <= allowed
    cov = uvmap.coverage
    out = uvmap.interpolate(corner_uv)
    valid = cov.copy()
    # one by one: texels of the other triangles with a mapped corner (a triangle none of
    # whose corners maps lies off the model: a scalp, teeth or lash tile of a UDIM layout)
    reachable = vm.mapped[user.faces].any(axis=1)
    exact = cov & (~smooth & reachable)[np.maximum(uvmap.face_id, 0)]
    if exact.any():
        # each texel keeps to the model part its piece of the user's mesh was mapped onto
        part = face_parts(model, reg.subdivisions)
        pieces = mesh_pieces(user.faces, len(user.vertices), user.vertices)
        mapped = vm.mapped
        vertex_part = np.full(len(mapped), -1)
        vertex_part[mapped] = group_parts(part[vm.face[mapped]], pieces[mapped])
        corner = user.faces[uvmap.face_id[exact]]
        texel_part = vertex_part[corner].max(axis=1)  # -1 only when no corner is mapped
        smap = surface_map(
            reg.fitted,
            faces,
            reg.similarity.invert(uvmap.interpolate(user.vertices)[exact]),
            face_part=part,
            point_part=texel_part,
        )
        out[exact] = smap.interpolate(faces, uv_model)
        valid[exact] = smap.mapped
    out[~valid] = 0.0
    return TexelMap(out, valid)


UV_STRETCH_SLACK = 2.0
"""How much more UV length per 3D length a user triangle's mapped corners may span than
the model's triangles at those corners before its texels are mapped one by one."""


def _uv_stretch(vertices, faces, uv) -> np.ndarray:
    """(F,) the largest ratio of UV edge length to 3D edge length over each triangle's edges."""
    v, t = np.asarray(vertices)[faces], np.asarray(uv)[faces]
    d3 = np.linalg.norm(v - np.roll(v, 1, axis=1), axis=2)
    d2 = np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2)
    return (d2 / np.maximum(d3, 1e-12)).max(axis=1)


def resample_ratio(eri: TextureRatio, tmap: TexelMap) -> TextureRatio:
    """The model-layout ERI ``eri`` at every texel of a user layout (see the module
    docstring): same mode, 1.0 where invalid."""
    filled = fill_gutters(eri.ratio, eri.valid) if eri.valid.any() else eri.ratio
    ok = tmap.valid.copy()
    uv = tmap.model_uv[ok]
    n = eri.valid.shape[0]
    row = np.clip(np.rint((1.0 - uv[:, 1]) * n - 0.5).astype(np.int64), 0, n - 1)
    col = np.clip(np.rint(uv[:, 0] * n - 0.5).astype(np.int64), 0, n - 1)
    ok_points = eri.valid[row, col]
    values = sample_bilinear(filled, uv)
    shape = tmap.valid.shape + filled.shape[2:]
    ratio = np.ones(shape, np.float32)
    idx = np.flatnonzero(ok)[ok_points]
    ratio.reshape(-1, *filled.shape[2:])[idx] = values[ok_points]
    valid = np.zeros(tmap.valid.shape, bool)
    valid.reshape(-1)[idx] = True
    return TextureRatio(ratio, valid, eri.mode)


# --- geometry ---------------------------------------------------------------------------


def local_frames(normals) -> np.ndarray:
    """(V, 3) unit tangents ``t``: the x axis projected onto each normal's tangent plane
    (the y axis where the normal is within ~25 degrees of x). ``normals`` (V, 3) unit."""
    n = np.asarray(normals, dtype=np.float64)
    axis = np.where((np.abs(n[:, 0]) > 0.9)[:, None], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    t = axis - np.einsum("ij,ij->i", axis, n)[:, None] * n
    return t / np.linalg.norm(t, axis=1, keepdims=True)


FRAME_SMOOTHING_MM = 10.0
"""Radius (roughly, model mm) over which the normals that define the local frames are
averaged: the frames follow the face's shape at that scale, not a lip's edge."""


def _smooth_normals(vertices, faces, subdivisions: int) -> np.ndarray:
    """(V, 3) welded unit normals averaged over neighbours (graph smoothing on the welded
    surface) for about :data:`FRAME_SMOOTHING_MM`."""
    import scipy.sparse as sp

    v = np.asarray(vertices, np.float64)
    _, ids = np.unique(v, axis=0, return_inverse=True)
    ids = ids.reshape(-1)
    n = int(ids.max()) + 1
    g = ids[faces]
    rows = np.r_[g[:, 0], g[:, 1], g[:, 2], g[:, 1], g[:, 2], g[:, 0]]
    cols = np.r_[g[:, 1], g[:, 2], g[:, 0], g[:, 0], g[:, 1], g[:, 2]]
    adj = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)).tocsr()
    adj.data[:] = 1.0
    adj = adj + sp.identity(n, format="csr")
    adj = sp.diags(1.0 / np.asarray(adj.sum(axis=1)).ravel()) @ adj
    welded = np.zeros((n, 3))
    welded[ids] = welded_normals(v, faces)
    edge = float(np.median(np.linalg.norm(v[faces[:, 0]] - v[faces[:, 1]], axis=1)))
    steps = int(np.ceil((FRAME_SMOOTHING_MM / 1000.0 / max(edge, 1e-6)) ** 2))
    for _ in range(min(steps, 400)):
        welded = adj @ welded
    return _unit(welded)[ids]


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(length > 1e-12, v / np.maximum(length, 1e-300), 0.0)


def transfer_expression(
    model: FaceModel,
    reg: Registration,
    user: TexturedMesh,
    source,
    expression,
    *,
    frames: Frames = "local",
) -> np.ndarray:
    """B' vertices: ``user``'s vertices (V, 3) (its frame and units) moved by ``source``'s
    smooth ``expression`` transferred as in the module docstring. Unmapped vertices stay."""
    if frames not in ("local", "global"):
        raise InputError(f"frames: {frames!r}; expected 'local' or 'global'")
    s = reg.subdivisions
    a = model.mesh(source, "neutral", subdivisions=s, wrinkles=False)
    a_p = model.mesh(source, expression, subdivisions=s, wrinkles=False)
    d = a_p.vertices - a.vertices
    vm, faces = reg.vertex_map, a.faces
    ok = vm.mapped
    d_at = vm.interpolate(faces, d)
    if frames == "global":
        d_b = d_at
    else:
        n_a = _unit(vm.interpolate(faces, _smooth_normals(a.vertices, faces, reg.subdivisions)))
        t_a = local_frames(np.where(np.linalg.norm(n_a, axis=1, keepdims=True) > 0, n_a, [0.0, 0.0, 1.0]))
        c = np.stack([np.einsum("ij,ij->i", t_a, d_at), np.einsum("ij,ij->i", np.cross(n_a, t_a), d_at)], 1)
        c = np.c_[c, np.einsum("ij,ij->i", n_a, d_at)]
        # B's frame from the fitted model at the same model point: B's shape on the
        # model's topology, so A's and B's frames are taken at one surface point
        n_b = _unit(vm.interpolate(faces, _smooth_normals(reg.fitted, faces, reg.subdivisions)))
        t_b = _unit(t_a - np.einsum("ij,ij->i", t_a, n_b)[:, None] * n_b)
        d_b = c[:, :1] * t_b + c[:, 1:2] * np.cross(n_b, t_b) + c[:, 2:] * n_b
        # where A's and B's surfaces disagree in direction the frames are not reliable
        unreliable = np.einsum("ij,ij->i", n_a, n_b) < np.cos(np.radians(MAX_FRAME_ANGLE_DEG))
        d_b[unreliable] = d_at[unreliable]
    d_b[~ok] = 0.0
    return user.vertices + reg.similarity.scale * reg.similarity.rotate(d_b)


# --- end to end -------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class UserMappingResult:
    """What :func:`map_to_user_mesh` returns (meshes in the user's frame and units).

    ``eri`` the applied ERI in B's UV layout; ``texture`` (N, N, 3) float32 linear, B's new
    texture (albedo for "shaded", lit appearance for "appearance"), gutters filled;
    ``mesh`` B's transferred expression carrying it; ``geometry_only`` the same geometry
    with B's unchanged texture; ``user`` B as prepared (layout, colour);
    ``registration`` the fit; ``use`` which use.
    """

    eri: TextureRatio
    texture: np.ndarray
    mesh: TexturedMesh
    geometry_only: TexturedMesh
    user: UserMesh
    registration: Registration
    use: str

    @property
    def unlit(self) -> bool:
        return self.use == "appearance"


def map_to_user_mesh(
    model: FaceModel,
    source: str,
    expression,
    target: MeshData | UserMesh,
    landmarks,
    scene: Scene,
    *,
    use: str = "shaded",
    texture_size: int = 1024,
    subdivisions: int = 2,
    frames: Frames = "local",
    registration: Registration | None = None,
    ratio: TextureRatio | None = None,
    **register_options,
) -> UserMappingResult:
    """Map ``source``'s ``expression`` onto a user's mesh (the built-in counterpart is
    :func:`eri3d.texture.builtin.map_builtin`).

    Parameters
    ----------
    model : FaceModel
    source : str
        Built-in identity A.
    expression : str or dict
        A preset name or ``{blendshape: weight}``.
    target : MeshData or UserMesh
        B, as read (:func:`eri3d.io.meshfiles.read_mesh`) or prepared
        (:func:`eri3d.meshes.prepare_user_mesh`; it keeps its own texture size).
    landmarks
        B's landmarks (:func:`eri3d.meshes.register.landmark_pairs`).
    scene : Scene
        The lights the ERI is baked under, in the model frame (B is lit in the model
        frame: :meth:`Registration.to_model_frame`).
    use : {"shaded", "appearance"}
        As in :mod:`eri3d.texture.mapping`: B's texture is its albedo (shaded) or its lit
        appearance, e.g. a photo scan (appearance).
    texture_size, subdivisions : int
        B's working texture size (when ``target`` is a MeshData) and the model level.
    frames : {"local", "global"}
        How displacements are carried (module docstring).
    registration : Registration, optional
        A fit already made for this target (then ``landmarks`` is not used).
    ratio : TextureRatio, optional
        An ERI already in the model's UV layout (any size; e.g. composed wrinkle maps,
        :func:`eri3d.texture.wrinklemaps.compose`) to carry instead of baking ``source``'s
        detail ERI; ``use`` and ``scene`` then do not affect it.
    register_options
        Passed to :func:`~eri3d.meshes.register.register_to_model`.
    """
    if use not in ("shaded", "appearance"):
        raise InputError(f"use: {use!r}; expected 'shaded' or 'appearance'")
    user = target if isinstance(target, UserMesh) else prepare_user_mesh(target, texture_size)
    b = user.mesh
    if registration is None:  # vertex indices are the file's own (an OBJ's v lines)
        landmarks = resolve_landmarks(landmarks, user.source)
    reg = registration or register_to_model(model, b, landmarks, subdivisions=subdivisions, **register_options)
    s = reg.subdivisions
    size = user.texture_size  # the model's ERI at one tile's size; resampled into every tile
    a = model.mesh(source, "neutral", subdivisions=s)
    a_p = model.mesh(source, expression, subdivisions=s)
    model_uv = uv_rasterize(a, size)
    if ratio is not None:
        if not isinstance(ratio, TextureRatio) or ratio.valid.ndim != 2 or ratio.ratio.shape[:2] != ratio.valid.shape:
            raise InputError("ratio: expected a TextureRatio in the model's UV layout ((N, N) valid mask)")
        eri_model = ratio
    elif use == "shaded":
        a_smooth = model.mesh(source, expression, subdivisions=s, wrinkles=False)
        eri_model = detail_ratio(a_smooth, a_p, scene.lights, model_uv, ambient=scene.ambient)
    else:
        eri_model = bake_ratio(a, a_p, scene.lights, model_uv, ambient=scene.ambient)
    eri = resample_ratio(eri_model, texel_map(model, reg, b, user.uvmap))
    moved = transfer_expression(model, reg, b, source, expression, frames=frames)
    b_prime = TexturedMesh(moved, b.faces, b.uv, welded_normals(moved, b.faces))
    new = user.fill_gutters(apply_texture_ratio(b.texture, eri))
    return UserMappingResult(eri, new, b_prime.with_texture(new), b_prime.with_texture(b.texture), user, reg, use)
