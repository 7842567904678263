"""Carrying an expression and its ERI from the face model onto a user's mesh.

Geometry (the paper's Step 2 lifted to 3D): deformation transfer of A -> A' onto B by
displacements, unrotated by default (:data:`DEFAULT_FRAMES`) or in local surface frames
(``frames="local"``, below). A user vertex is mapped onto the model's surface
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
from ..geometry.closest import SurfaceQuery
from ..geometry.graph import adjacency, smooth_vertex_values, weld_by_position
from ..geometry.mesh import TexturedMesh
from ..io.meshfiles import MeshData, welded_normals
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
    "transfer_displacement",
    "move_parts",
    "resample_ratio",
    "UserMappingResult",
    "map_to_user_mesh",
    "register_user_mesh",
    "builtin_registration",
]

Frames = Literal["local", "global"]
DEFAULT_FRAMES: Frames = "global"
"""How displacements are carried by default. Unrotated (``"global"``, ``d_B = s R d``) won
on every pair whose truth we know: the remeshed erik's smile onto diego 36.15 against
31.45 dB in local frames (``scripts/studies/remeshed_source.md``); ICT FaceKit's smile,
frown, sad and raised brows over three pairs of its people 31.4 / 38.3 / 41.4 / 34.4
against 28.8 / 37.6 / 37.0 / 33.5 dB (``scripts/studies/ict_groundtruth.py --frames``,
both runs of 2026-12-18 before the NICP flip-guard change, which took the global ones to
31.5 / 38.4 / 41.6 / 34.7; expression region, geometry only). Local frames stay for heads
shaped far from any the model or the kit holds, which we cannot score."""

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
    if reg.parts is not None:  # only the skin carries the ERI; eyes, teeth, lashes keep their texture
        cov = uvmap.coverage & reg.parts.skin[user.faces].all(axis=1)[np.maximum(uvmap.face_id, 0)]
    else:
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
    v = np.asarray(vertices, np.float64)
    edge = float(np.median(np.linalg.norm(v[faces[:, 0]] - v[faces[:, 1]], axis=1)))
    steps = min(int(np.ceil((FRAME_SMOOTHING_MM / 1000.0 / max(edge, 1e-6)) ** 2)), 400)
    return _unit(smooth_vertex_values(welded_normals(v, faces), faces, steps, join=weld_by_position(v)))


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
    frames: Frames = DEFAULT_FRAMES,
) -> np.ndarray:
    """B' vertices: ``user``'s vertices (V, 3) (its frame and units) moved by built-in
    ``source``'s smooth ``expression`` (:func:`transfer_displacement`)."""
    if frames not in ("local", "global"):
        raise InputError(f"frames: {frames!r}; expected 'local' or 'global'")
    s = reg.subdivisions
    a = model.mesh(source, "neutral", subdivisions=s, wrinkles=False)
    a_p = model.mesh(source, expression, subdivisions=s, wrinkles=False)
    return transfer_displacement(reg, user, a.vertices, a_p.vertices - a.vertices, frames=frames)


def transfer_displacement(
    reg: Registration,
    user: TexturedMesh,
    neutral,
    displacement,
    *,
    frames: Frames = DEFAULT_FRAMES,
) -> np.ndarray:
    """B' vertices: ``user``'s vertices (V, 3) (its frame and units) moved by A's
    displacement as in the module docstring, part by part (:attr:`Registration.parts`;
    see :func:`move_parts` for the rules).

    ``neutral`` (V_s, 3) is A's neutral surface on the model's topology at the
    registration's level (model frame, metres: a built-in identity's mesh, or the model
    fitted to a user's A) and ``displacement`` (V_s, 3) A's motion there.
    """
    if frames not in ("local", "global"):
        raise InputError(f"frames: {frames!r}; expected 'local' or 'global'")
    a = np.asarray(neutral, np.float64)
    d = np.asarray(displacement, np.float64)
    vm, faces = reg.vertex_map, reg.faces
    ok = vm.mapped
    d_at = vm.interpolate(faces, d)
    if frames == "global":
        d_b = d_at
    else:
        n_a = _unit(vm.interpolate(faces, _smooth_normals(a, faces, reg.subdivisions)))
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
    points = reg.similarity.invert(user.vertices)
    moved = move_parts(points, user.faces, d_b, d_at, ok, reg.parts)
    return reg.similarity.apply(moved)


RIGID_NEIGHBOURS = 200
"""Skin vertices nearest to a rigid part that carries it when none of the part maps onto the model."""


def move_parts(points, faces, skin_motion, model_motion, mapped, parts=None) -> np.ndarray:
    """The user's vertices (model frame) after the expression, by the rules of each part
    (:mod:`eri3d.meshes.parts`):

    * **skin**, mapped: moved by ``skin_motion`` (V, 3), the transferred displacement;
      unmapped skin (a mouth socket deeper than the model's, the neck below it) by the
      harmonic extension of its mapped neighbours' motion over the mesh (zero where a
      piece has no mapped vertex);
    * **rigid** (eyeballs, teeth): the rotation and translation that best fit the model's
      own motion ``model_motion`` at the points the part maps onto (Kabsch), so eyeballs
      and upper teeth stay with the skull, lower teeth and tongue go with the jaw, and
      nothing bends; a part that maps nowhere goes with the nearest skin;
    * **follow** (lashes, tear and occlusion shells): each vertex keeps its offset from
      the closest point of the neutral skin, in that skin triangle's frame, so it rides
      on the lid or the cheek it sits on.

    ``points`` (V, 3), ``faces`` (F, 3), ``mapped`` (V,) bool; ``parts`` None: all skin.
    """
    from scipy.spatial import cKDTree

    p = np.asarray(points, np.float64)
    f = np.asarray(faces, np.int64)
    n = len(p)
    role = np.full(n, "skin", object) if parts is None else np.asarray(parts.role, object)[parts.piece]
    piece = np.zeros(n, np.int64) if parts is None else parts.piece
    skin = role == "skin"
    motion = np.zeros((n, 3))
    motion[skin & mapped] = skin_motion[skin & mapped]
    loose = skin & ~mapped
    if loose.any() and (skin & mapped).any():
        motion[loose] = _harmonic_fill(p, f, motion, skin & mapped, loose)
    out = p + motion
    skin_ids = np.flatnonzero(skin)
    for q in np.unique(piece[role == "rigid"]):
        ids = np.flatnonzero(piece == q)
        src = ids[mapped[ids]]
        if len(src) >= 3:
            a, b = p[src], p[src] + model_motion[src]
        else:
            near = skin_ids[cKDTree(p[skin_ids]).query(p[ids].mean(axis=0), k=min(RIGID_NEIGHBOURS, len(skin_ids)))[1]]
            a, b = p[near], out[near]
        out[ids] = _rigid_fit(a, b, p[ids])
    follow = np.flatnonzero(role == "follow")
    if len(follow):
        skin_faces = f[skin[f].all(axis=1)]
        hit = SurfaceQuery(p, skin_faces).closest(p[follow])
        tri0, tri1 = p[skin_faces[hit.face]], out[skin_faces[hit.face]]
        r0, r1 = _triangle_frames(tri0), _triangle_frames(tri1)
        anchor1 = np.einsum("mk,mkc->mc", hit.bary, tri1)
        offset = np.einsum("mij,mj->mi", r0, p[follow] - hit.point)  # in the neutral triangle's frame
        out[follow] = anchor1 + np.einsum("mij,mj->mi", np.transpose(r1, (0, 2, 1)), offset)
    return out


def _rigid_fit(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x`` moved by the rotation and translation that best map points ``a`` to ``b`` (Kabsch)."""
    ma, mb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((b - mb).T @ (a - ma))
    sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
    rot = u @ sign @ vt
    return (x - ma) @ rot.T + mb


def _triangle_frames(tri: np.ndarray) -> np.ndarray:
    """(M, 3, 3) orthonormal frames of triangles (M, 3, 3): rows edge 0->1, normal x edge, normal."""
    e = _unit(tri[:, 1] - tri[:, 0])
    nrm = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    return np.stack([e, np.cross(nrm, e), nrm], axis=1)


def _harmonic_fill(points, faces, values, known, unknown) -> np.ndarray:
    """Values (U, 3) at the ``unknown`` vertices: the harmonic extension (graph Laplacian,
    vertices at one position joined) of ``values`` at the ``known`` ones; zero in pieces
    with no known vertex."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve

    ids = weld_by_position(points)
    m = int(ids.max()) + 1
    adj = adjacency(ids[faces], m)
    lap = (sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj).tocsr()
    node_val = np.zeros((m, 3))
    node_val[ids[known]] = values[known]
    k_node = np.zeros(m, bool)
    k_node[ids[known]] = True
    u_node = np.zeros(m, bool)
    u_node[ids[unknown]] = True
    u_node &= ~k_node
    ui, ki = np.flatnonzero(u_node), np.flatnonzero(k_node)
    out_node = node_val.copy()
    if len(ui):
        luu = lap[ui][:, ui]
        rhs = -(lap[ui][:, ki] @ node_val[ki])
        # nodes of pieces without a known vertex have a singular block: regularise them to zero
        luu = luu + sp.identity(len(ui), format="csr") * 1e-9
        out_node[ui] = np.asarray(spsolve(luu.tocsc(), rhs)).reshape(-1, 3)
    return out_node[ids[unknown]]


# --- end to end -------------------------------------------------------------------------


def register_user_mesh(model: FaceModel, user: UserMesh, landmarks, *, part_overrides=None, **register_options):
    """:func:`~eri3d.meshes.register.register_to_model` on a prepared user mesh: its parts
    found on the file's own topology and names (:func:`eri3d.meshes.parts.find_parts`,
    ``part_overrides`` ``{name: role}``), vertex-index landmarks read in the file's index
    space."""
    from .parts import find_parts
    from .register import landmark_pairs

    data = user.source
    positions = data.file_positions()
    points = landmark_pairs(landmarks, positions).points
    face_material = getattr(data, "face_material", None)
    materials = tuple(getattr(data, "materials", ()) or ())
    parts = find_parts(
        data.vertices,
        data.faces,
        join=getattr(data, "file_vertex", None),
        face_material=face_material,
        material_names=materials,
        landmarks=points,
        overrides=part_overrides,
    )
    return register_to_model(
        model,
        user.mesh,
        landmarks,
        parts=parts.carried(user.source_vertex),
        landmark_vertices=positions,
        face_material=face_material,
        material_names=materials,
        **register_options,
    )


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
    frames: Frames = DEFAULT_FRAMES,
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
    if registration is None:
        registration = register_user_mesh(model, user, landmarks, subdivisions=subdivisions, **register_options)
    reg = registration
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


def builtin_registration(model: FaceModel, identity: str, user: UserMesh, subdivisions: int) -> Registration:
    """The exact fit of a built-in identity's own mesh, for a target that *is* one
    (``map3d --target diego`` with a user's source): ``user`` prepared from
    :func:`eri3d.meshes.source.builtin_as_mesh`'s mesh (the file's vertex ``i`` is the
    model's split vertex ``i`` at ``subdivisions``). The model fitted to it is the
    identity's neutral itself, each vertex maps onto its own position (the corner of one of
    its triangles) and the similarity is the identity: registering the model to its own
    mesh by landmarks and ICP would only add the fit's tangential slip.

    Raises
    ------
    InputError
        ``user``'s positions are not the identity's at that level.
    """
    from .register import FitResidual, Similarity, SurfaceMap

    s = int(subdivisions)
    neutral = model.mesh(identity, "neutral", subdivisions=s, wrinkles=False)
    data = user.source
    if data.n_file_vertices != len(neutral.vertices) or not np.allclose(
        data.vertices, neutral.vertices[data.file_vertex], rtol=0.0, atol=1e-9
    ):
        raise InputError(
            f"{data.source or 'target'}: not the built-in {identity!r} at subdivisions {s} "
            f"({data.n_file_vertices} vertices against {len(neutral.vertices)})"
        )
    faces = neutral.faces
    face_of = np.zeros(len(neutral.vertices), np.int64)
    corner = np.zeros(len(neutral.vertices), np.int64)
    for k in range(3):
        face_of[faces[:, k]] = np.arange(len(faces))
        corner[faces[:, k]] = k
    v = data.file_vertex[user.source_vertex]
    bary = np.zeros((len(v), 3))
    bary[np.arange(len(v)), corner[v]] = 1.0
    vmap = SurfaceMap(face_of[v], bary, np.zeros(len(v)))
    zero = FitResidual(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    return Registration(Similarity(1.0, np.eye(3), np.zeros(3)), s, faces, neutral.vertices, vmap, zero, identity)
