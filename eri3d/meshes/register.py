"""Registration of the face model to a user's mesh of another topology (the dense correspondence).

Steps (all in :func:`register_to_model`):

1. **Landmarks.** The user names points of their mesh in the iBUG-68 scheme
   (:data:`eri3d.core.points.IBUG68_NAMES`): 68 vertex indices or 68 3D points in that
   order, or a dict ``{name: index or (x, y, z)}`` for a subset of at least
   :data:`MIN_LANDMARKS`. The model's own 68 are :attr:`eri3d.faces.FaceModel.landmark_indices`,
   or, for points found by a detector, ``model_landmarks``: where that detector puts them
   on the template (:func:`eri3d.meshes.autolandmarks.model_landmarks`), so that the
   detector's definition of each point cancels.
2. **Similarity.** Rotation, uniform scale and translation from the model's landmarks
   (on the ``template`` identity) to the user's, by Umeyama's least-squares method (no
   reflection). Every later step works in the *model frame*: the user's mesh moved by
   the inverse similarity, so it is in metres, +Y up, looking along +Z, like the model.
   Distances are reported in **millimetres at the model's scale** (user units divided
   by the similarity's scale), so they mean the same whatever the file's units.
3. **Non-rigid ICP.** trimesh's :func:`trimesh.registration.nricp_amberg` deforms the
   template's base mesh (subdivision level 0, welded) onto the user's surface, the
   landmarks as soft constraints; template points farther than ``distance_threshold``
   from the user's surface get no data term (parts the user's mesh lacks).
4. **Dense map.** The fitted base mesh is Loop-subdivided to ``subdivisions`` (the model's
   own subdivision matrices), and every user vertex is mapped to its closest point on
   that surface (:func:`trimesh.proximity.closest_point`): a model triangle and
   barycentrics (:class:`SurfaceMap`), valid on every identity and expression of the model
   at that level. Vertices farther than :data:`MAP_DISTANCE_MM` are left unmapped
   (outside what the model covers: hair, shoulders, the back of a full scan).

A fit is refused (:class:`~eri3d.errors.FitError`) when the landmarks do not fit by a
similarity (RMS above :data:`MAX_LANDMARK_RMS_MM`), when the mapped user vertices lie too
far from the fitted surface (RMS above :data:`MAX_RMS_MM` or 95th percentile above
:data:`MAX_P95_MM`), when too few user vertices are mapped (:data:`MIN_MAPPED`), or when
the fit turned faces over (more than :data:`MAX_FLIPPED` of the template's faces).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..core.points import IBUG68_NAMES
from ..errors import FitError, InputError
from ..faces.model import FaceModel
from ..geometry.mesh import TexturedMesh

__all__ = [
    "Similarity",
    "similarity_from_points",
    "LandmarkPairs",
    "landmark_pairs",
    "SurfaceMap",
    "surface_map",
    "face_parts",
    "group_parts",
    "mesh_pieces",
    "FitResidual",
    "Registration",
    "register_to_model",
    "MIN_LANDMARKS",
    "MAX_LANDMARK_RMS_MM",
    "MAX_RMS_MM",
    "MAX_P95_MM",
    "MAX_FLIPPED",
    "MIN_MAPPED",
    "MAP_DISTANCE_MM",
]

MIN_LANDMARKS = 4
"""Fewest landmarks accepted (a similarity needs 3 that are not on one line)."""
MAX_LANDMARK_RMS_MM = 12.0
"""Largest RMS landmark distance after the similarity (model mm); beyond it the landmarks
are taken to be wrong (order, mirrored, another object) rather than another face."""
MAX_RMS_MM = 1.5
"""Largest RMS distance of the mapped user vertices to the fitted surface (model mm)."""
MAX_P95_MM = 3.0
"""Largest 95th-percentile distance of the mapped user vertices (model mm)."""
MAX_FLIPPED = 0.005
"""Largest fraction of template faces whose normal the fit may turn by more than 90 degrees."""
MIN_MAPPED = 0.3
"""Smallest fraction of the user's vertices that must map onto the model."""
MAP_DISTANCE_MM = 6.0
"""A user vertex farther than this from the fitted surface is outside the model (unmapped)."""

NRICP_STEPS = ((0.02, 10.0, 0.5, 3), (0.005, 2.5, 0.5, 3), (0.002, 0.0, 0.0, 3))
"""The schedule for :func:`~trimesh.registration.nricp_amberg`: per step (stiffness,
landmark weight, normal weight, iterations), on the template scaled to unit size.
Stiffness decreasing as in Amberg et al.; after the similarity the template is already
close, so three iterations per step (measured in scripts/bench_usermesh.py; trimesh's
default schedule fits the built-in identities no better, in 40 iterations)."""


# --- similarity -------------------------------------------------------------------------


@dataclass(frozen=True)
class Similarity:
    """``x -> scale * R x + t``: model frame (metres) to the user's frame.

    ``scale`` float (user units per model metre), ``rotation`` (3, 3) proper rotation,
    ``translation`` (3,) user units.
    """

    scale: float
    rotation: np.ndarray
    translation: np.ndarray

    def apply(self, points) -> np.ndarray:
        """(..., 3) model-frame points to the user's frame."""
        return self.scale * np.asarray(points, dtype=np.float64) @ self.rotation.T + self.translation

    def invert(self, points) -> np.ndarray:
        """(..., 3) user-frame points to the model frame."""
        return (np.asarray(points, dtype=np.float64) - self.translation) @ self.rotation / self.scale

    def rotate(self, vectors) -> np.ndarray:
        """(..., 3) model-frame directions to the user's frame (rotation only)."""
        return np.asarray(vectors, dtype=np.float64) @ self.rotation.T

    def unrotate(self, vectors) -> np.ndarray:
        """(..., 3) user-frame directions to the model frame."""
        return np.asarray(vectors, dtype=np.float64) @ self.rotation


def similarity_from_points(source, target) -> Similarity:
    """Least-squares similarity ``target ~ s R source + t`` (Umeyama 1991, no reflection).

    ``source``, ``target``: (K, 3) float, K >= 3 corresponding points, not all on a line.
    """
    x = np.asarray(source, dtype=np.float64)
    y = np.asarray(target, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 2 or x.shape[1] != 3 or len(x) < 3:
        raise InputError(f"landmarks: shapes {x.shape} and {y.shape}; expected two (K, 3) arrays, K >= 3")
    mx, my = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - mx, y - my
    var_x = float(np.mean(np.sum(xc**2, axis=1)))
    u, d, vt = np.linalg.svd(yc.T @ xc / len(x))
    if var_x <= 0 or d[1] <= 1e-9 * d[0]:
        raise InputError("landmarks: the points lie on one line (or one point); a similarity needs three not in a line")
    sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
    rotation = u @ sign @ vt
    scale = float(np.trace(np.diag(d) @ sign) / var_x)
    return Similarity(scale, rotation, my - scale * rotation @ mx)


# --- landmarks -------------------------------------------------------------------------


@dataclass(frozen=True)
class LandmarkPairs:
    """User landmarks matched to the model's: ``names`` (K,), ``model_index`` (K,) int64
    indices into the model's 68, ``points`` (K, 3) float64 in the user's frame and units."""

    names: tuple[str, ...]
    model_index: np.ndarray
    points: np.ndarray


def landmark_pairs(landmarks, vertices) -> LandmarkPairs:
    """Parse user landmarks (see the module docstring) against the user's ``vertices`` (V, 3),
    or a :class:`~eri3d.io.meshfiles.MeshData`: then vertex indices are the file's own
    (:meth:`~eri3d.io.meshfiles.MeshData.file_positions`, e.g. an OBJ's ``v`` lines).

    Accepted: an array of 68 integer vertex indices, a (68, 3) array of points (both in
    iBUG-68 order), or a mapping ``{iBUG name: vertex index or (x, y, z)}`` with at least
    :data:`MIN_LANDMARKS` entries.
    """
    v = vertices.file_positions() if hasattr(vertices, "file_positions") else np.asarray(vertices, dtype=np.float64)
    if isinstance(landmarks, Mapping):
        names = tuple(landmarks)
        unknown = [n for n in names if n not in IBUG68_NAMES]
        if unknown:
            raise InputError(
                f"landmarks: unknown name(s) {', '.join(map(repr, unknown[:5]))}; valid names are iBUG-68's "
                f"({IBUG68_NAMES[0]}, ..., {IBUG68_NAMES[-1]})"
            )
        values = [landmarks[n] for n in names]
    else:
        arr = np.asarray(landmarks)
        if arr.ndim not in (1, 2) or len(arr) != 68:
            raise InputError(
                f"landmarks: shape {arr.shape}; expected 68 vertex indices or (68, 3) points in iBUG-68 order, "
                "or a dict {name: index or (x, y, z)} for a subset"
            )
        names, values = IBUG68_NAMES, list(arr)
    if len(names) < MIN_LANDMARKS:
        raise InputError(f"landmarks: {len(names)} given; expected at least {MIN_LANDMARKS}")
    points = []
    for name, value in zip(names, values):
        a = np.asarray(value)
        if a.ndim == 0 and (a.dtype.kind in "iu" or (a.dtype.kind == "f" and float(a).is_integer())):
            i = int(a)
            if not 0 <= i < len(v):
                raise InputError(f"landmarks[{name!r}]: vertex index {i} outside the mesh's 0..{len(v) - 1}")
            if not np.all(np.isfinite(v[i])):
                raise InputError(f"landmarks[{name!r}]: vertex index {i} is a vertex no face of the mesh uses")
            points.append(v[i])
        elif a.shape == (3,) and a.dtype.kind in "iuf" and np.all(np.isfinite(a)):
            points.append(a.astype(np.float64))
        else:
            raise InputError(f"landmarks[{name!r}]: {value!r}; expected a vertex index or a finite (x, y, z) point")
    index = np.array([IBUG68_NAMES.index(n) for n in names], dtype=np.int64)
    return LandmarkPairs(tuple(names), index, np.array(points))


# --- dense map ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SurfaceMap:
    """Points mapped onto the model's surface at one subdivision level.

    ``face`` (M,) int64: triangle of the level's faces (-1: unmapped); ``bary`` (M, 3)
    float64 barycentrics there; ``distance_mm`` (M,) float64 distance to the surface they
    were mapped onto (model mm).
    """

    face: np.ndarray
    bary: np.ndarray
    distance_mm: np.ndarray

    @property
    def mapped(self) -> np.ndarray:
        return self.face >= 0

    def interpolate(self, faces: np.ndarray, attribute) -> np.ndarray:
        """A per-vertex attribute (V, C) of a mesh with the level's ``faces``, at every
        mapped point: (M, C) float64, 0 where unmapped."""
        attr = np.asarray(attribute, dtype=np.float64)
        ok = self.mapped
        out = np.zeros((len(self.face), attr.shape[1]))
        out[ok] = np.einsum("mk,mkc->mc", self.bary[ok], attr[faces[self.face[ok]]])
        return out


def surface_map(
    surface_vertices,
    faces,
    points,
    *,
    max_distance_mm: float = MAP_DISTANCE_MM,
    face_part=None,
    point_group=None,
    point_part=None,
) -> SurfaceMap:
    """Closest points of ``points`` (M, 3) on a surface (``surface_vertices`` (W, 3), model
    frame, metres; ``faces`` (F, 3)) by :func:`trimesh.proximity.closest_point`; points
    farther than ``max_distance_mm`` are unmapped.

    With ``face_part`` (F,) int (the model's pieces: :func:`face_parts`) and
    ``point_group`` (M,) int (e.g. the connected pieces of the user's mesh), every group
    is mapped only onto the one part most of its points are closest to (see
    :func:`group_parts`), so that skin next to an eyeball, or a lip next to the teeth,
    does not land on the wrong piece. ``point_part`` (M,) int instead names each point's
    part directly (-1: any).
    """
    import trimesh

    v = np.asarray(surface_vertices, np.float64)
    f = np.asarray(faces, np.int64)
    pts = np.asarray(points, dtype=np.float64)
    closest, distance, tid = trimesh.proximity.closest_point(trimesh.Trimesh(v, f, process=False), pts)
    if face_part is not None and (point_group is not None or point_part is not None):
        face_part = np.asarray(face_part)
        wanted = group_parts(face_part[tid], point_group) if point_part is None else np.asarray(point_part)
        for part in np.unique(wanted[wanted >= 0]):
            wrong = np.flatnonzero((wanted == part) & (face_part[tid] != part))
            if len(wrong):
                keep = np.flatnonzero(face_part == part)
                sub = trimesh.Trimesh(v, f[keep], process=False)
                c, d, t = trimesh.proximity.closest_point(sub, pts[wrong])
                closest[wrong], distance[wrong], tid[wrong] = c, d, keep[t]
    bary = trimesh.triangles.points_to_barycentric(v[f[tid]], closest)
    bary = np.clip(bary, 0.0, 1.0)
    bary /= bary.sum(axis=1, keepdims=True)
    d_mm = 1000.0 * distance
    face = np.where(d_mm <= max_distance_mm, tid, -1).astype(np.int64)
    return SurfaceMap(face, bary, d_mm)


def group_parts(part, group) -> np.ndarray:
    """(M,) for every point, the part (of ``part`` (M,) int >= 0) most points of its
    ``group`` (M,) int have."""
    part, group = np.asarray(part, np.int64), np.asarray(group, np.int64)
    _, g = np.unique(group, return_inverse=True)
    g = g.reshape(-1)
    counts = np.zeros((g.max() + 1, part.max() + 1), np.int64)
    np.add.at(counts, (g, part), 1)
    return counts.argmax(axis=1)[g]


def face_parts(model: FaceModel, subdivisions: int) -> np.ndarray:
    """(F,) the connected piece of the model (skin with the mouth cavity, each eye, the
    teeth, the tongue) each triangle of a level belongs to."""
    lv = model.level(subdivisions)
    weld = lv.topology.weld
    return mesh_pieces(weld[lv.topology.faces], int(weld.max()) + 1)[weld[lv.topology.faces[:, 0]]]


def mesh_pieces(faces, n_vertices: int, vertices=None) -> np.ndarray:
    """(V,) connected-piece label of each vertex (vertices at one position joined when
    ``vertices`` is given, so UV seams do not cut pieces)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces, np.int64)
    ids = np.arange(n_vertices)
    if vertices is not None:
        _, ids = np.unique(np.asarray(vertices), axis=0, return_inverse=True)
        ids = ids.reshape(-1)
    n = int(ids.max()) + 1
    g = ids[f]
    rows, cols = np.r_[g[:, 0], g[:, 1]], np.r_[g[:, 1], g[:, 2]]
    _, label = connected_components(sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)), directed=False)
    return label[ids]


# --- registration -----------------------------------------------------------------------


@dataclass(frozen=True)
class FitResidual:
    """How well the model fits (model mm): ``rms_mm``, ``mean_mm``, ``p95_mm``, ``max_mm``
    of the mapped user vertices' distances to the fitted surface; ``landmark_rms_mm`` after
    the similarity alone; ``mapped`` fraction of user vertices mapped; ``flipped`` fraction
    of template faces turned over."""

    rms_mm: float
    mean_mm: float
    p95_mm: float
    max_mm: float
    landmark_rms_mm: float
    mapped: float
    flipped: float


@dataclass(frozen=True, eq=False)
class Registration:
    """The face model fitted to a user's mesh (see the module docstring).

    Attributes
    ----------
    similarity : Similarity           model frame -> the user's frame.
    subdivisions : int                level of the dense map.
    faces : (F, 3) int64              the level's triangles (split vertices, as the model's meshes).
    fitted : (V_s, 3) float64         the fitted template at that level (split vertices, model frame, m).
    vertex_map : SurfaceMap           each user vertex on the fitted surface.
    residual : FitResidual
    template : str                    the identity fitted.
    """

    similarity: Similarity
    subdivisions: int
    faces: np.ndarray
    fitted: np.ndarray
    vertex_map: SurfaceMap
    residual: FitResidual
    template: str = "default"
    landmarks: LandmarkPairs | None = field(default=None, repr=False)

    def to_model_frame(self, mesh: TexturedMesh) -> TexturedMesh:
        """A user-frame mesh moved into the model frame (positions by the inverse
        similarity, normals by its rotation), e.g. to render it under a :class:`Scene`."""
        s = self.similarity
        return TexturedMesh(s.invert(mesh.vertices), mesh.faces, mesh.uv, s.unrotate(mesh.normals), mesh.texture)


def _welded_base(model: FaceModel, identity: str):
    lv = model.level(0)
    weld = lv.topology.weld
    return lv.topology.position_matrix @ model.identity_vertices(identity), weld[lv.topology.faces], weld


def _flipped_fraction(before: np.ndarray, after: np.ndarray, faces: np.ndarray) -> float:
    def normals(v):
        return np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])

    a, b = normals(before), normals(after)
    ok = (np.linalg.norm(a, axis=1) > 0) & (np.linalg.norm(b, axis=1) > 0)
    return float(np.mean(np.einsum("ij,ij->i", a[ok], b[ok]) < 0))


def register_to_model(
    model: FaceModel,
    mesh: TexturedMesh,
    landmarks,
    *,
    subdivisions: int = 2,
    template: str = "default",
    distance_threshold: float = 0.01,
    steps=NRICP_STEPS,
    check: bool = True,
    model_landmarks=None,
) -> Registration:
    """Fit the face model to a user's mesh (see the module docstring for the steps).

    Parameters
    ----------
    model : FaceModel
    mesh : TexturedMesh
        The user's mesh (e.g. :attr:`UserMesh.mesh`), in its own frame and units.
    landmarks
        See :func:`landmark_pairs`.
    subdivisions : int
        Level of the model's surface the dense map lands on (0-3).
    template : str
        The built-in identity (or ``"default"``) that is fitted.
    distance_threshold : float
        Metres (model frame): farther template points get no data term in the ICP.
    steps
        :func:`~trimesh.registration.nricp_amberg`'s schedule.
    check : bool
        Raise :class:`~eri3d.errors.FitError` on a failed fit (see the module docstring);
        ``False`` returns it with its residual (for measuring).
    model_landmarks : (68, 3) float, optional
        The model side of the pairs as points on ``template``'s neutral surface (model
        frame, metres, iBUG-68 order, NaN where there is none) instead of the model's
        landmark vertices: for landmarks found by a detector, where that detector puts
        them on the model (:func:`eri3d.meshes.autolandmarks.model_landmarks`), so that
        the scheme's own definition of each point cancels. Only landmarks with a point on
        both sides are paired. Each point enters the ICP as its nearest vertex of the base
        mesh, asked to move as the point should (its target shifted by the same offset),
        so that a mesh equal to the template needs no motion.

    Returns
    -------
    Registration
    """
    import trimesh

    if not isinstance(mesh, TexturedMesh):
        raise InputError(f"mesh: expected a TexturedMesh (eri3d.meshes.prepare_user_mesh), got {type(mesh).__name__}")
    pairs = landmark_pairs(landmarks, mesh.vertices)
    model_side = None
    if model_landmarks is not None:
        model_side = np.asarray(model_landmarks, dtype=np.float64)
        if model_side.shape != (68, 3):
            raise InputError(f"model_landmarks: shape {model_side.shape}; expected (68, 3) points (NaN for none)")
        both = np.isfinite(model_side[pairs.model_index]).all(axis=1)
        pairs = LandmarkPairs(
            tuple(n for n, ok in zip(pairs.names, both) if ok), pairs.model_index[both], pairs.points[both]
        )
        if len(pairs.names) < MIN_LANDMARKS:
            raise InputError(
                f"landmarks: only {len(pairs.names)} of them have a point on the model side too; expected at "
                f"least {MIN_LANDMARKS}"
            )
    base, base_faces, weld0 = _welded_base(model, template)
    lv = model.level(subdivisions)
    welded_s = lv.topology.position_matrix @ base
    # The ICP moves the base mesh's vertices placed where the level's surface has them
    # (base vertices keep their index at every level), so a perfect fit is no motion;
    # the level's surface is then the template's plus the motion, subdivided.
    on_surface = welded_s[: len(base)]
    if model_side is None:
        model_lmk = weld0[model.landmark_indices[pairs.model_index]]
        model_pts, offset = on_surface[model_lmk], 0.0
    else:
        # A point on the surface enters the ICP as its nearest base vertex, asked to move as
        # the point should (its target shifted by the same offset). Not as a triangle and
        # barycentrics: trimesh's barycentric landmark term solves each corner as if the other
        # two stayed, which overshoots (a point at the triangle's centre moves 3x as far).
        from scipy.spatial import cKDTree

        model_pts = model_side[pairs.model_index]
        used = np.unique(base_faces)
        model_lmk = used[cKDTree(on_surface[used]).query(model_pts)[1]]
        offset = on_surface[model_lmk] - model_pts
    sim = similarity_from_points(model_pts, pairs.points)
    target_lmk = sim.invert(pairs.points)
    landmark_rms = 1000.0 * float(np.sqrt(np.mean(np.sum((target_lmk - model_pts) ** 2, axis=1))))
    if check and landmark_rms > MAX_LANDMARK_RMS_MM:
        raise FitError(
            f"landmarks: after the best rotation, scale and translation they are {landmark_rms:.1f} mm (RMS, at "
            f"the model's scale) from the model's; expected at most {MAX_LANDMARK_RMS_MM:g} mm. Check that they "
            "are in iBUG-68 order (image-left = the subject's right) and on the face"
        )
    user = sim.invert(mesh.vertices)
    positions, inverse = np.unique(user, axis=0, return_inverse=True)
    welded = inverse.reshape(-1)[mesh.faces]
    tri = positions[welded]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    # zero-area faces give the ICP's closest points no barycentrics (NaN normals)
    target = trimesh.Trimesh(positions, welded[area > 1e-14], process=False)
    source = trimesh.Trimesh(on_surface.copy(), base_faces, process=False)
    moved = trimesh.registration.nricp_amberg(
        source,
        target,
        source_landmarks=model_lmk,
        target_positions=target_lmk + offset,
        steps=[list(s) for s in steps],
        distance_threshold=distance_threshold / source.scale,
    )
    fitted = (welded_s + lv.topology.position_matrix @ (moved - on_surface))[lv.topology.weld]
    vmap = surface_map(
        fitted,
        lv.topology.faces,
        user,
        face_part=face_parts(model, subdivisions),
        point_group=mesh_pieces(mesh.faces, len(user), user),
    )
    d = vmap.distance_mm[vmap.mapped]
    if len(d) == 0:
        d = np.array([np.inf])
    residual = FitResidual(
        rms_mm=float(np.sqrt(np.mean(d**2))),
        mean_mm=float(d.mean()),
        p95_mm=float(np.percentile(d, 95)),
        max_mm=float(d.max()),
        landmark_rms_mm=landmark_rms,
        mapped=float(vmap.mapped.mean()),
        flipped=_flipped_fraction(on_surface, moved, base_faces),
    )
    reg = Registration(sim, int(subdivisions), lv.topology.faces, fitted, vmap, residual, template, pairs)
    if check:
        check_fit(reg)
    return reg


def check_fit(reg: Registration) -> None:
    """Raise :class:`~eri3d.errors.FitError` if ``reg`` fails a bound of the module docstring."""
    r = reg.residual
    problems = []
    if r.mapped < MIN_MAPPED:
        problems.append(
            f"only {100 * r.mapped:.0f}% of the mesh's vertices lie within {MAP_DISTANCE_MM:g} mm of the fitted "
            f"model (expected at least {100 * MIN_MAPPED:.0f}%)"
        )
    if r.rms_mm > MAX_RMS_MM or r.p95_mm > MAX_P95_MM:
        problems.append(
            f"the mesh lies {r.rms_mm:.2f} mm (RMS) / {r.p95_mm:.2f} mm (95th percentile) from the fitted model; "
            f"expected at most {MAX_RMS_MM:g} / {MAX_P95_MM:g} mm"
        )
    if r.flipped > MAX_FLIPPED:
        problems.append(
            f"the fit turned {100 * r.flipped:.1f}% of the model's faces over (at most {100 * MAX_FLIPPED:.1f}%)"
        )
    if problems:
        raise FitError(
            "mesh: the face model does not fit it: "
            + "; ".join(problems)
            + ". Is it a human head in one piece, with the landmarks in iBUG-68 order?"
        )
