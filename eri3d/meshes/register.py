"""Registration of the face model to a user's mesh of another topology (the dense correspondence).

:func:`register_to_model` runs these steps, each a function of its own:

1. **Landmarks** (:func:`landmark_pairs`). The user names points of their mesh in the
   iBUG-68 scheme (:data:`eri3d.core.points.IBUG68_NAMES`): 68 vertex indices or 68 3D
   points in that order, or a dict ``{name: index or (x, y, z)}`` for a subset of at least
   :data:`MIN_LANDMARKS`. Vertex indices mean the vertices of the array given (for a
   file, its own index space: :meth:`eri3d.io.meshfiles.MeshData.file_positions`). The
   model side is :attr:`eri3d.faces.FaceModel.landmark_indices`, or, for points found by a
   detector, ``model_landmarks``: where that detector puts them on the template
   (:func:`eri3d.meshes.autolandmarks.model_landmarks`), so the detector's definitions cancel.
   Points given as positions are checked to lie on the mesh first
   (:func:`check_landmarks_on_surface`): a file in other units or another mesh's points
   is a one-line error in milliseconds, not a fit.
2. **Similarity** (:func:`robust_similarity`). Rotation, uniform scale and translation
   from the model's landmarks to the user's, by Umeyama's least squares (no reflection),
   iteratively reweighted: points whose scheme differs (a jaw line drawn elsewhere, a
   closed mouth's inner lip) get a small weight instead of bending the fit
   (Tukey's biweight on the residuals, :data:`TUKEY_C` times their robust spread, never
   below :data:`TUKEY_FLOOR_MM`). The jaw line (iBUG 0-16), a silhouette rather than a
   surface point, starts at :data:`CONTOUR_WEIGHT`. Every later step works in the *model
   frame*: the user's mesh moved by the inverse similarity, in metres, +Y up, looking
   along +Z, like the model. Distances are reported in **millimetres at the model's
   scale** (user units divided by the similarity's scale), so they mean the same whatever
   the file's units. Landmarks that fit no similarity are diagnosed
   (:func:`diagnose_landmarks`: mirrored, 1-based, or wrong order).
3. **Surface fit.** First the template's shape (:func:`shape_template`): the model's
   identity targets and a global affine map fitted to the user's skin
   (:mod:`eri3d.meshes.shape_fit`), kept when they hold it (:data:`SHAPE_TRUST_MM`: a
   head made with the model's own targets, whose correspondence is then the model's
   own). Then (:func:`fit_template`) the template's skin and mouth cavity at
   subdivision level 0 are deformed onto the user's *skin* (:mod:`eri3d.meshes.parts`:
   eyes, teeth, lashes and shells are not fitted) by non-rigid ICP
   (:func:`eri3d.meshes.nicp.nonrigid_icp`), the landmarks as soft constraints. Only the
   skin takes a data term; pairs farther than ``distance_threshold``, pairs whose normals
   disagree, and pairs on an open border of the user's surface (the rim of an open scan's
   eye or mouth hole) take none, so an open mesh does not drag the model into its holes.
   Each base vertex is paired through its point on the subdivided surface (the cage's
   offset from it, :meth:`Template.cage_offsets`), so a user mesh equal to the template
   at ``subdivisions`` needs no motion.
   The model's eyes, teeth and tongue then follow the fitted skin rigidly
   (:func:`carry_template_parts`).
4. **Dense map** (:func:`dense_map`). The fitted base mesh is Loop-subdivided to
   ``subdivisions`` (the model's own subdivision matrices) and every user vertex is
   mapped to its closest point on that surface (libigl's AABB tree): a model triangle and
   barycentrics (:class:`SurfaceMap`), valid on every identity and expression of the model
   at that level. Skin maps onto the model's skin, each rigid piece onto the one model
   rigid part (eye, teeth, tongue) most of its points are closest to, when it is within
   :data:`RIGID_REACH_MM` (else onto the nearest skin); pieces that follow the skin are not mapped
   (they ride on the user's own skin). Vertices farther than :data:`MAP_DISTANCE_MM` are
   unmapped (outside what the model covers: hair, shoulders, the back of a full scan).
5. **Residual** (:func:`fit_residual`): over the mapped skin, overall and per part.

A fit is refused (:class:`~eri3d.errors.FitError`, :func:`check_fit`) when the landmarks do
not fit by a similarity (weighted RMS above :data:`MAX_LANDMARK_RMS_MM`), when the mapped
skin lies too far from the fitted surface (RMS above :data:`MAX_RMS_MM` or 95th percentile
above :data:`MAX_P95_MM`), when the template had to bend more than a head needs
(:data:`MAX_DEFORMATION_RMS_MM`: a ball wraps at 0.5 mm RMS), when too little of the skin
is mapped (:data:`MIN_MAPPED`), or when the fit turned faces over (more than
:data:`MAX_FLIPPED` of the template's fitted faces). The error names the worst part of
the skin.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.points import IBUG68_GROUPS, IBUG68_MIRROR, IBUG68_NAMES
from ..core.rows import unique_rows
from ..errors import FitError, InputError
from ..faces.model import FaceModel
from ..geometry.closest import SurfaceQuery
from ..geometry.graph import components
from ..geometry.mesh import TexturedMesh
from .nicp import Step, Targets, nonrigid_icp
from .parts import HeadParts, find_parts
from .shape_fit import ShapeFit, fit_shape

__all__ = [
    "Similarity",
    "similarity_from_points",
    "robust_similarity",
    "LandmarkPairs",
    "landmark_pairs",
    "check_landmarks_on_surface",
    "diagnose_landmarks",
    "LandmarkFit",
    "fit_landmarks",
    "SurfaceMap",
    "surface_map",
    "face_parts",
    "group_parts",
    "mesh_pieces",
    "Template",
    "template_for_fit",
    "shape_template",
    "fit_template",
    "carry_template_parts",
    "fitted_surface",
    "deformation_rms_mm",
    "dense_map",
    "FitResidual",
    "PartResidual",
    "fit_residual",
    "Registration",
    "register_to_model",
    "check_fit",
    "MIN_LANDMARKS",
    "MAX_LANDMARK_RMS_MM",
    "MAX_RMS_MM",
    "MAX_P95_MM",
    "MAX_FLIPPED",
    "MAX_DEFORMATION_RMS_MM",
    "MIN_MAPPED",
    "MAP_DISTANCE_MM",
    "MAP_NORMAL_DEG",
    "NICP_STEPS",
]

MIN_LANDMARKS = 4
"""Fewest landmarks accepted (a similarity needs 3 that are not on one line)."""
MAX_LANDMARK_RMS_MM = 12.0
"""Largest weighted RMS landmark distance after the similarity (model mm); beyond it the
landmarks are taken to be wrong (order, mirrored, another object) rather than another face."""
MAX_RMS_MM = 1.5
"""Largest RMS distance of the mapped skin to the fitted surface (model mm)."""
MAX_P95_MM = 3.0
"""Largest 95th-percentile distance of the mapped skin (model mm)."""
MAX_FLIPPED = 0.005
"""Largest fraction of fitted template faces whose normal the fit may turn by more than 90 degrees."""
MAX_DEFORMATION_RMS_MM = 12.0
"""Largest RMS motion of the fitted template's vertices beyond the similarity (model mm):
human heads need 3-8 mm (the built-in identities 2.8-3.8, ICT FaceKit people up to 7.2);
a ball with a head's landmarks on it needs 17."""
MIN_MAPPED = 0.3
"""Smallest fraction of the user's skin vertices that must map onto the model."""
MAP_DISTANCE_MM = 6.0
"""A user vertex farther than this from the fitted surface is outside the model (unmapped)."""
MAP_NORMAL_DEG = 60.0
"""A skin vertex whose normal is farther than this from the fitted surface's is unmapped."""
CONTOUR_WEIGHT = 0.25
"""Starting weight of the jaw-line landmarks (iBUG 0-16): a silhouette of the face seen
from the front, which landmark schemes place differently in 3D."""
TUKEY_C = 4.685
"""Tukey's biweight constant (95 % efficiency for normal residuals), in robust standard
deviations (1.4826 x the median absolute residual)."""
TUKEY_FLOOR_MM = 6.0
"""The biweight's scale never falls below this (model mm): landmark schemes differ by a
few millimetres everywhere, which is not an outlier."""
ON_SURFACE = 0.02
"""Landmark points farther than this fraction of the mesh's bounding-box diagonal from its
surface are not on it (5 mm on a 25 cm head)."""

NICP_STEPS = (
    Step(0.02, 10.0, 0.5, 5),
    Step(0.01, 5.0, 0.5, 5),
    Step(0.005, 2.5, 0.5, 5),
    Step(0.003, 0.0, 0.5, 5),
)
"""The non-rigid ICP's schedule (:class:`eri3d.meshes.nicp.Step`: stiffness, landmark
weight, normal weight, iterations) on the template scaled to a unit bounding-box diagonal:
stiffness falling as in Amberg et al.; the landmarks let go before the last step, so the
final shape is the surface's (measured on ICT FaceKit heads and the built-in identities,
scripts/bench/bench_usermesh.py and scripts/bench/bench_realheads.py)."""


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


def similarity_from_points(source, target, weights=None) -> Similarity:
    """Least-squares similarity ``target ~ s R source + t`` (Umeyama 1991, no reflection).

    ``source``, ``target``: (K, 3) float, K >= 3 corresponding points, not all on a line;
    ``weights`` (K,) non-negative, optional.
    """
    x = np.asarray(source, dtype=np.float64)
    y = np.asarray(target, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 2 or x.shape[1] != 3 or len(x) < 3:
        raise InputError(f"landmarks: shapes {x.shape} and {y.shape}; expected two (K, 3) arrays, K >= 3")
    w = np.ones(len(x)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    mx, my = w @ x, w @ y
    xc, yc = x - mx, y - my
    var_x = float(w @ np.sum(xc**2, axis=1))
    u, d, vt = np.linalg.svd((yc * w[:, None]).T @ xc)
    if var_x <= 0 or d[1] <= 1e-9 * d[0]:
        raise InputError("landmarks: the points lie on one line (or one point); a similarity needs three not in a line")
    sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
    rotation = u @ sign @ vt
    scale = float(np.trace(np.diag(d) @ sign) / var_x)
    return Similarity(scale, rotation, my - scale * rotation @ mx)


def robust_similarity(model_points, user_points, base_weights=None, *, iterations: int = 10):
    """Umeyama's similarity, iteratively reweighted by Tukey's biweight (module docstring, step 2).

    Returns ``(Similarity, weights (K,) in [0, 1], residual_mm (K,))``: the final weight of
    every pair (``base_weights`` times the biweight) and its distance after the
    similarity, in model mm. ``model_points`` are in metres (the model frame).
    """
    x = np.asarray(model_points, np.float64)
    y = np.asarray(user_points, np.float64)
    base = np.ones(len(x)) if base_weights is None else np.asarray(base_weights, np.float64)
    w = base.copy()
    sim = similarity_from_points(x, y, w)
    for _ in range(iterations):
        r = 1000.0 * np.linalg.norm(sim.invert(y) - x, axis=1)
        scale = max(TUKEY_FLOOR_MM, 1.4826 * float(np.median(r)))
        u = r / (TUKEY_C * scale)
        new = base * np.where(u < 1.0, (1.0 - u**2) ** 2, 0.0)
        if np.count_nonzero(new > 0) < 3 or np.allclose(new, w, atol=1e-6):
            break
        w = new
        sim = similarity_from_points(x, y, w)
    r = 1000.0 * np.linalg.norm(sim.invert(y) - x, axis=1)
    return sim, w, r


# --- landmarks -------------------------------------------------------------------------


@dataclass(frozen=True)
class LandmarkPairs:
    """User landmarks matched to the model's: ``names`` (K,), ``model_index`` (K,) int64
    indices into the model's 68, ``points`` (K, 3) float64 in the user's frame and units,
    ``from_index`` whether they were given as vertex indices (else as points)."""

    names: tuple[str, ...]
    model_index: np.ndarray
    points: np.ndarray
    from_index: bool = False


def landmark_pairs(landmarks, vertices) -> LandmarkPairs:
    """Parse user landmarks (see the module docstring) against ``vertices`` (V, 3), the
    positions a vertex index refers to, or a :class:`~eri3d.io.meshfiles.MeshData`: then
    vertex indices are the file's own (:meth:`~eri3d.io.meshfiles.MeshData.file_positions`,
    e.g. an OBJ's ``v`` lines).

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
    points, by_index = [], []
    for name, value in zip(names, values):
        a = np.asarray(value)
        if a.ndim == 0 and (a.dtype.kind in "iu" or (a.dtype.kind == "f" and float(a).is_integer())):
            i = int(a)
            if not 0 <= i < len(v):
                raise InputError(f"landmarks[{name!r}]: vertex index {i} outside the mesh's 0..{len(v) - 1}")
            if not np.all(np.isfinite(v[i])):
                raise InputError(f"landmarks[{name!r}]: vertex index {i} is a vertex no face of the mesh uses")
            points.append(v[i])
            by_index.append(True)
        elif a.shape == (3,) and a.dtype.kind in "iuf" and np.all(np.isfinite(a)):
            points.append(a.astype(np.float64))
            by_index.append(False)
        else:
            raise InputError(f"landmarks[{name!r}]: {value!r}; expected a vertex index or a finite (x, y, z) point")
    index = np.array([IBUG68_NAMES.index(n) for n in names], dtype=np.int64)
    return LandmarkPairs(tuple(names), index, np.array(points), all(by_index))


UNIT_FACTORS = (
    (1000.0, "millimetres vs metres"),
    (100.0, "centimetres vs metres"),
    (10.0, "millimetres vs centimetres"),
    (25.4, "millimetres vs inches"),
    (2.54, "centimetres vs inches"),
    (39.37, "inches vs metres"),
)
"""Scale factors between landmark files and meshes that a unit mix-up gives."""


def _units_hint(points: np.ndarray, query: SurfaceQuery, tol: float) -> str:
    """The unit mix-up that puts ``points`` on the surface when they are scaled by it
    (about the frame's origin, which both files share), or ''."""
    for factor, what in UNIT_FACTORS:
        for f, order in ((factor, "smaller"), (1.0 / factor, "larger")):
            if np.mean(query.closest(points * f).distance > tol) <= 0.25:
                return f"; scaled by {f:g} they lie on it: they are {factor:g}x {order} than the mesh ({what}?)"
    return ""


def check_landmarks_on_surface(points, query: SurfaceQuery, name: str = "landmarks") -> None:
    """Refuse landmark points that do not lie on the surface of ``query`` (module
    docstring, step 1): one line naming the distance in the mesh's units and the likely
    mistake (units, mirrored, another mesh). Costs one closest-point query per point."""
    p = np.asarray(points, np.float64)
    used = np.unique(query.faces)
    lo, hi = query.vertices[used].min(axis=0), query.vertices[used].max(axis=0)
    diag = float(np.linalg.norm(hi - lo))
    tol = ON_SURFACE * diag
    d = query.closest(p).distance
    far = d > tol
    if np.mean(far) <= 0.25:
        return
    hint = _units_hint(p, query, tol)
    if not hint:
        centre_x = 0.5 * (lo[0] + hi[0])
        mirrored = p * [-1.0, 1.0, 1.0] + [2.0 * centre_x, 0.0, 0.0]
        if np.mean(query.closest(mirrored).distance > tol) <= 0.25:
            hint = "; mirrored in x they would lie on it: is the mesh or the landmark file mirrored?"
        else:
            hint = "; are they the landmarks of another mesh, or in another frame?"
    raise InputError(
        f"{name}: {int(far.sum())} of {len(p)} points lie off the mesh's surface (median distance {np.median(d):.4g} "
        f"in the mesh's units, the mesh's size is {diag:.4g}; expected within {tol:.3g}){hint}"
    )


def diagnose_landmarks(model_points, user_points, names=None) -> str:
    """Why landmarks fit no similarity: tries them mirrored left to right (iBUG-68's
    image-left is the subject's right) and, for vertex indices, one off (1-based); returns
    a hint to append to the error, or a general one."""
    x = np.asarray(model_points, np.float64)
    y = np.asarray(user_points, np.float64)
    if names is not None and len(names) == len(x):
        index = [IBUG68_NAMES.index(n) for n in names]
        position = {i: k for k, i in enumerate(index)}
        pairs = [(k, position[IBUG68_MIRROR[i]]) for k, i in enumerate(index) if IBUG68_MIRROR[i] in position]
        if len(pairs) >= MIN_LANDMARKS:
            k, m = np.array(pairs).T
            _, _, r = robust_similarity(x[k], y[m])
            if np.sqrt(np.mean(r**2)) <= MAX_LANDMARK_RMS_MM:
                return (
                    " They fit when mirrored left to right: in iBUG-68 order the first jaw point and "
                    "right_brow_1 are on the subject's right (image-left)"
                )
    return " Check that they are in iBUG-68 order (image-left = the subject's right) and on the face"


# --- the template -------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Template:
    """The model prepared for a fit (level 0, welded) and its level-``subdivisions`` surface.

    ``base`` (W0, 3) the template identity's welded base vertices (model frame, m);
    ``faces`` (F0, 3) welded base triangles; ``part`` (W0,) model part of each base vertex;
    ``fitted_vertices`` (K,) the base vertices the ICP deforms (skin and mouth cavity),
    ``fitted_faces`` their triangles (indices into ``fitted_vertices``), ``active`` (K,)
    those that take a data term (skin); ``level`` the subdivision level, ``identity`` the
    template's name; ``even`` (W0, W0) sparse: the base vertices' points on the level's
    surface are ``even @ base`` (the rows of the level's Loop matrix that keep the base
    vertices).
    """

    base: np.ndarray
    faces: np.ndarray
    part: np.ndarray
    fitted_vertices: np.ndarray
    fitted_faces: np.ndarray
    active: np.ndarray
    level: int
    identity: str
    even: object

    def cage_offsets(self) -> np.ndarray:
        """(W0, 3) every base vertex minus its point on the level's surface (model frame,
        m): zero at level 0; a convex cage lies outside its Loop surface."""
        return self.base - np.asarray(self.even @ self.base)


FITTED_PARTS = ("skin", "mouth_cavity")
"""Model parts the non-rigid fit deforms (and pairs with the user's skin); the others
(eyes, teeth, tongue) are carried by :func:`carry_template_parts`."""


def template_for_fit(model: FaceModel, identity: str = "default", subdivisions: int = 2) -> Template:
    """The :class:`Template` of ``identity``: skin and mouth cavity fitted, skin and cavity
    active (the cavity's normals face inwards, so it pairs only with a user's mouth socket,
    if there is one); eyes, teeth and tongue carried (:func:`carry_template_parts`)."""
    lv = model.level(0)
    weld = lv.topology.weld
    base = lv.topology.position_matrix @ model.identity_vertices(identity)
    faces = weld[lv.topology.faces]
    part = model.welded_part(0)
    fitted_ids = [model.part_names.index(p) for p in FITTED_PARTS]
    keep = np.isin(part, fitted_ids)
    idx = np.flatnonzero(keep)
    remap = np.full(len(base), -1, np.int64)
    remap[idx] = np.arange(len(idx))
    sub = remap[faces[keep[faces].all(axis=1)]]
    even = model.level(subdivisions).topology.position_matrix[: len(base)].tocsr()
    return Template(base, faces, part, idx, sub, np.ones(len(idx), bool), int(subdivisions), identity, even)


def fit_template(
    template: Template,
    target: Targets,
    model_vertices: np.ndarray,
    target_points: np.ndarray,
    weights: np.ndarray,
    *,
    distance_threshold: float = 0.01,
    steps=NICP_STEPS,
    model_side=None,
) -> np.ndarray:
    """Step 3: the base vertices (W0, 3) after the non-rigid fit onto ``target`` (the
    user's skin in the model frame), eyes, teeth and tongue carried along.

    ``model_vertices`` (K,) the base vertices of the landmark pairs' model side,
    ``target_points`` (K, 3) the user's landmarks in the model frame, ``weights`` (K,)
    their weights. With ``model_side`` (K, 3) the model side is points on the template
    instead: each enters as its nearest fitted base vertex, asked to move as the point
    should (its target shifted by the same offset), so that a mesh equal to the template
    needs no motion. (Not as a triangle and barycentrics: a barycentric landmark term
    solves each corner as if the other two stayed, which overshoots up to 3x.)"""
    from scipy.spatial import cKDTree

    src = template.base[template.fitted_vertices]
    cage = template.cage_offsets()[template.fitted_vertices]
    if model_side is None:
        positions = {int(v): k for k, v in enumerate(template.fitted_vertices)}
        lmk = np.array([positions.get(int(v), -1) for v in model_vertices], np.int64)
        offset = cage[np.maximum(lmk, 0)]
    else:
        lmk = cKDTree(src).query(model_side)[1]
        offset = src[lmk] - model_side
    ok = lmk >= 0
    result = nonrigid_icp(
        src,
        template.fitted_faces,
        target,
        active=template.active,
        landmarks=lmk[ok],
        landmark_targets=(target_points + offset)[ok],
        landmark_weights=weights[ok],
        steps=steps,
        distance_threshold=distance_threshold,
        offsets=cage,
    )
    moved = template.base.copy()
    moved[template.fitted_vertices] = result.vertices
    return carry_template_parts(template, moved)


CARRY_NEIGHBOURS = 64
"""Fitted vertices nearest to a carried part whose motion defines its similarity."""


def carry_template_parts(template: Template, moved: np.ndarray) -> np.ndarray:
    """Every model piece the fit did not deform (eyes, teeth, tongue) moved by the
    similarity that best maps the :data:`CARRY_NEIGHBOURS` fitted vertices nearest to it
    from the template to ``moved`` (W0, 3), so it keeps its shape and its place in the head."""
    from scipy.spatial import cKDTree

    out = moved.copy()
    fitted = template.fitted_vertices
    carried = np.setdiff1d(np.arange(len(template.base)), fitted)
    if len(carried) == 0:
        return out
    piece = components(template.faces, len(template.base))
    tree = cKDTree(template.base[fitted])
    for p in np.unique(piece[carried]):
        ids = carried[piece[carried] == p]
        k = min(CARRY_NEIGHBOURS, len(fitted))
        near = np.unique(tree.query(template.base[ids], k=k)[1].reshape(-1))[: 4 * k]
        src, dst = template.base[fitted[near]], moved[fitted[near]]
        if np.allclose(src, dst, atol=1e-12):
            continue
        s = similarity_from_points(src, dst)
        out[ids] = s.apply(template.base[ids])
    return out


# --- dense map ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SurfaceMap:
    """Points mapped onto the model's surface at one subdivision level.

    ``face`` (M,) int64: triangle of the level's faces (-1: unmapped); ``bary`` (M, 3)
    float64 barycentrics there; ``distance_mm`` (M,) float64 distance to the surface they
    were mapped onto (model mm; inf where not mapped at all).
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
    frame, metres; ``faces`` (F, 3)); points farther than ``max_distance_mm`` are unmapped.

    With ``face_part`` (F,) int (the model's pieces: :func:`face_parts`) and
    ``point_group`` (M,) int (e.g. the connected pieces of the user's mesh), every group
    is mapped only onto the one part most of its points are closest to (see
    :func:`group_parts`), so that skin next to an eyeball, or a lip next to the teeth,
    does not land on the wrong piece. ``point_part`` (M,) int instead names each point's
    part directly (-1: any part; -2: not mapped at all).
    """
    v = np.asarray(surface_vertices, np.float64)
    f = np.asarray(faces, np.int64)
    pts = np.asarray(points, dtype=np.float64)
    m = len(pts)
    face = np.full(m, -1, np.int64)
    bary = np.zeros((m, 3))
    bary[:, 0] = 1.0
    dist = np.full(m, np.inf)
    want = np.full(m, -1, np.int64) if point_part is None else np.asarray(point_part, np.int64)
    todo = np.flatnonzero(want != -2)
    if len(todo):
        hit = SurfaceQuery(v, f).closest(pts[todo])
        face[todo], bary[todo], dist[todo] = hit.face, hit.bary, hit.distance
    if face_part is not None and (point_group is not None or point_part is not None):
        face_part = np.asarray(face_part)
        if point_part is None:
            want = group_parts(face_part[face], point_group)
        for part in np.unique(want[want >= 0]):
            wrong = np.flatnonzero((want == part) & (face_part[np.maximum(face, 0)] != part))
            if len(wrong):
                keep = np.flatnonzero(face_part == part)
                hit = SurfaceQuery(v, f[keep]).closest(pts[wrong])
                face[wrong], bary[wrong], dist[wrong] = keep[hit.face], hit.bary, hit.distance
    d_mm = 1000.0 * dist
    face = np.where(d_mm <= max_distance_mm, face, -1).astype(np.int64)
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
    join = None if vertices is None else unique_rows(np.asarray(vertices), return_inverse=True)[1].reshape(-1)
    return components(faces, n_vertices, join=join)


def dense_map(
    model: FaceModel, fitted: np.ndarray, points, parts: HeadParts, *, normals=None, piece_of=None
) -> SurfaceMap:
    """Step 4: user vertices ``points`` (V, 3, model frame) on the fitted level surface
    ``fitted`` (split vertices of a level). Skin onto the model's skin piece, each rigid
    piece onto the model part most of its points are closest to, follow pieces not mapped
    (``piece_of`` (V,) the vertices' pieces, default ``parts.piece``). With ``normals``
    (V, 3, model frame), a skin vertex whose normal is more than :data:`MAP_NORMAL_DEG`
    from the fitted surface's there is unmapped: a surface the model does not have
    (inside the nostrils, an eye socket behind the eyeball) is not paired with one it has."""
    level = _level_of(model, fitted)
    lv = model.level(level)
    fpart = face_parts(model, level)
    skin_piece = int(np.bincount(fpart[lv.part[lv.topology.faces[:, 0]] == 0]).argmax())
    piece = parts.piece if piece_of is None else np.asarray(piece_of)
    role = np.asarray(parts.role)[piece]
    want = np.where(role == "skin", skin_piece, np.where(role == "follow", -2, -1))
    vmap = surface_map(fitted, lv.topology.faces, points, face_part=fpart, point_part=want)
    if normals is not None:
        from ..io.meshfiles import welded_normals

        surface_n = vmap.interpolate(lv.topology.faces, welded_normals(fitted, lv.topology.faces))
        user_n = np.asarray(normals, np.float64)
        cos = np.einsum("ij,ij->i", surface_n, user_n) / np.maximum(
            np.linalg.norm(surface_n, axis=1) * np.linalg.norm(user_n, axis=1), 1e-12
        )
        vmap.face[(role == "skin") & (cos < np.cos(np.radians(MAP_NORMAL_DEG)))] = -1
    _map_rigid_pieces(vmap, fitted, lv.topology.faces, fpart, skin_piece, np.asarray(points), piece, role == "rigid")
    return vmap


RIGID_REACH_MM = 30.0
"""A rigid piece of the user's mesh whose median distance to the nearest of the model's
own rigid parts is at most this is carried by that part (however far each vertex is)."""


def _map_rigid_pieces(vmap: SurfaceMap, fitted, faces, fpart, skin_piece, points, piece, rigid) -> None:
    """Map each rigid user piece onto the one model part (eye, teeth, tongue) most of its
    vertices are nearest to, when it lies within :data:`RIGID_REACH_MM` of it: what carries
    it (the skull, the jaw) is what carries that part. A piece beyond reach keeps its skin
    map (the nearest skin within :data:`MAP_DISTANCE_MM`), in place in ``vmap``."""
    ids = np.flatnonzero(rigid)
    others = np.flatnonzero(fpart != skin_piece)
    if len(ids) == 0 or len(others) == 0:
        return
    hit = SurfaceQuery(fitted, faces[others]).closest(points[ids])
    chosen = group_parts(fpart[others[hit.face]], piece[ids])
    for q in np.unique(piece[ids]):
        sel = ids[piece[ids] == q]
        part = int(chosen[piece[ids] == q][0])
        keep = np.flatnonzero(fpart == part)
        on = SurfaceQuery(fitted, faces[keep]).closest(points[sel])
        if 1000.0 * np.median(on.distance) <= RIGID_REACH_MM:
            vmap.face[sel], vmap.bary[sel], vmap.distance_mm[sel] = keep[on.face], on.bary, 1000.0 * on.distance


def _level_of(model: FaceModel, fitted: np.ndarray) -> int:
    for s in range(4):
        if len(model.level(s).uv) == len(fitted):
            return s
    raise InputError(f"fitted: {len(fitted)} vertices match no subdivision level of the model")


# --- residual ---------------------------------------------------------------------------


@dataclass(frozen=True)
class PartResidual:
    """The fit on one part of the user's mesh (model mm): ``name``, ``role``, ``vertices``,
    ``mapped`` fraction, ``rms_mm`` / ``p95_mm`` of the mapped ones (NaN: none mapped)."""

    name: str
    role: str
    vertices: int
    mapped: float
    rms_mm: float
    p95_mm: float


@dataclass(frozen=True)
class FitResidual:
    """How well the model fits the user's skin (model mm): ``rms_mm``, ``mean_mm``,
    ``p95_mm``, ``max_mm`` of the mapped skin vertices' distances to the fitted surface;
    ``landmark_rms_mm`` the weighted RMS of the landmarks after the similarity alone;
    ``mapped`` fraction of skin vertices mapped; ``flipped`` fraction of fitted template
    faces turned over; ``deformation_rms_mm`` the RMS motion of the template's fitted
    vertices beyond the similarity (how far it had to bend); ``parts`` per part of the
    user's mesh (skin split by material and face region) for the diagnostics; ``worst``
    the skin part with the largest RMS."""

    rms_mm: float
    mean_mm: float
    p95_mm: float
    max_mm: float
    landmark_rms_mm: float
    mapped: float
    flipped: float
    deformation_rms_mm: float = 0.0
    parts: tuple[PartResidual, ...] = ()
    worst: str = ""


def _stats(d: np.ndarray) -> tuple[float, float]:
    return (float(np.sqrt(np.mean(d**2))), float(np.percentile(d, 95))) if len(d) else (np.nan, np.nan)


def _face_region(model: FaceModel, template: Template, surface_points: np.ndarray) -> np.ndarray:
    """(M,) index into :data:`REGIONS` of model-frame points near the template's surface:
    the iBUG group of the nearest model landmark, or 'the back of the head and neck'
    beyond :data:`REGION_REACH_MM` of every landmark."""
    from scipy.spatial import cKDTree

    lmk = template.base[model.level(0).topology.weld[model.landmark_indices]]
    group = np.empty(68, np.int64)
    for g, (_, idx) in enumerate(IBUG68_GROUPS.items()):
        group[list(idx)] = g
    d, i = cKDTree(lmk).query(surface_points)
    return np.where(1000.0 * d > REGION_REACH_MM, len(IBUG68_GROUPS), group[i])


REGIONS = (*IBUG68_GROUPS, "back of the head and neck")
REGION_REACH_MM = 40.0


def fit_residual(
    model: FaceModel,
    template: Template,
    vmap: SurfaceMap,
    parts: HeadParts,
    points: np.ndarray,
    *,
    landmark_rms_mm: float,
    flipped: float,
    deformation_rms_mm: float = 0.0,
    piece_of=None,
    face_material=None,
    material_names=(),
    faces=None,
) -> FitResidual:
    """Step 5: the residual over the mapped skin, overall and per part (the user's pieces
    by name, and the skin split by material and face region)."""
    piece = parts.piece if piece_of is None else np.asarray(piece_of)
    role = np.asarray(parts.role)[piece]
    skin = role == "skin"
    d_all = vmap.distance_mm
    ok = vmap.mapped
    d = d_all[skin & ok]
    if len(d) == 0:
        d = np.array([np.inf])
    records = []
    names = np.asarray(parts.name)[piece]
    for name in dict.fromkeys(names[~skin]):
        sel = (names == name) & ~skin
        r = np.asarray(parts.role)[piece[sel][0]]
        if r == "follow":
            continue
        rms, p95 = _stats(d_all[sel & ok])
        records.append(PartResidual(str(name), str(r), int(sel.sum()), float(ok[sel].mean()), rms, p95))
    material = np.full(len(points), "", object)
    if face_material is not None and faces is not None and len(material_names):
        fm = np.asarray(face_material)
        for k in range(3):
            material[np.asarray(faces)[:, k]] = np.where(fm >= 0, np.asarray(material_names, object)[fm], "")
    region = np.full(len(points), len(REGIONS) - 1)
    region[skin] = _face_region(model, template, np.asarray(points)[skin])
    worst, worst_rms = "", -1.0
    for m in dict.fromkeys(material[skin]):
        for g, gname in enumerate(REGIONS):
            sel = skin & (material == m) & (region == g)
            if sel.sum() < 20:
                continue
            rms, p95 = _stats(d_all[sel & ok])
            name = f"{m}, {gname}" if m else gname
            records.append(PartResidual(name, "skin", int(sel.sum()), float(ok[sel].mean()), rms, p95))
            if np.isfinite(rms) and rms > worst_rms:
                worst, worst_rms = name, rms
    rms, p95 = _stats(d)
    return FitResidual(
        rms_mm=rms,
        mean_mm=float(d.mean()),
        p95_mm=p95,
        max_mm=float(d.max()),
        landmark_rms_mm=float(landmark_rms_mm),
        mapped=float(ok[skin].mean()) if skin.any() else 0.0,
        flipped=float(flipped),
        deformation_rms_mm=float(deformation_rms_mm),
        parts=tuple(records),
        worst=worst,
    )


# --- landmarks and similarity, checked before any heavy work ------------------------------


@dataclass(frozen=True, eq=False)
class LandmarkFit:
    """Steps 1-2: the landmark pairs, the model side (``model_vertices`` (K,) base vertices,
    or ``model_side`` (K, 3) points on the template), the robust similarity, the pairs'
    final ``weights`` and their weighted RMS after it (model mm)."""

    pairs: LandmarkPairs
    model_vertices: np.ndarray
    model_side: np.ndarray | None
    similarity: Similarity
    weights: np.ndarray
    residual_mm: np.ndarray
    landmark_rms_mm: float


def fit_landmarks(
    model: FaceModel,
    vertices,
    faces,
    landmarks,
    *,
    landmark_vertices=None,
    model_landmarks=None,
    template: str = "default",
    check: bool = True,
) -> LandmarkFit:
    """Steps 1-2 alone (milliseconds): parse the landmarks, check that points lie on the
    mesh (``vertices`` (V, 3), ``faces`` (F, 3)), pair them with the model's and fit the
    robust similarity; with ``check``, landmarks that fit no similarity are a
    :class:`~eri3d.errors.FitError` naming the likely mistake. Arguments as
    :func:`register_to_model`."""
    pairs = landmark_pairs(landmarks, vertices if landmark_vertices is None else landmark_vertices)
    if not pairs.from_index:
        check_landmarks_on_surface(pairs.points, SurfaceQuery(vertices, faces))
    model_side = None
    if model_landmarks is not None:
        model_side = np.asarray(model_landmarks, dtype=np.float64)
        if model_side.shape != (68, 3):
            raise InputError(f"model_landmarks: shape {model_side.shape}; expected (68, 3) points (NaN for none)")
        both = np.isfinite(model_side[pairs.model_index]).all(axis=1)
        pairs = LandmarkPairs(
            tuple(n for n, ok in zip(pairs.names, both) if ok),
            pairs.model_index[both],
            pairs.points[both],
            pairs.from_index,
        )
        if len(pairs.names) < MIN_LANDMARKS:
            raise InputError(
                f"landmarks: only {len(pairs.names)} of them have a point on the model side too; expected at "
                f"least {MIN_LANDMARKS}"
            )
        model_side = model_side[pairs.model_index]
    weld0 = model.level(0).topology.weld
    lmk_base = weld0[model.landmark_indices[pairs.model_index]]
    base = model.level(0).topology.position_matrix @ model.identity_vertices(template)
    model_pts = base[lmk_base] if model_side is None else model_side
    base_w = np.where(pairs.model_index < 17, CONTOUR_WEIGHT, 1.0)
    sim, weights, lmk_res = robust_similarity(model_pts, pairs.points, base_w)
    landmark_rms = float(np.sqrt(np.sum(weights * lmk_res**2) / max(weights.sum(), 1e-12)))
    if check and landmark_rms > MAX_LANDMARK_RMS_MM:
        raise FitError(
            f"landmarks: after the best rotation, scale and translation they are {landmark_rms:.1f} mm (weighted "
            f"RMS, at the model's scale) from the model's; expected at most {MAX_LANDMARK_RMS_MM:g} mm."
            + diagnose_landmarks(model_pts, pairs.points, pairs.names)
        )
    return LandmarkFit(pairs, lmk_base, model_side, sim, weights, lmk_res, landmark_rms)


# --- registration -----------------------------------------------------------------------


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
    landmarks : LandmarkPairs         the pairs used; ``landmark_weights`` (K,) their final weights.
    parts : HeadParts                 the user's mesh split into skin, rigid and follow parts.
    shape : ShapeFit or None          the identity-space fit the ICP started from (:func:`shape_template`).
    """

    similarity: Similarity
    subdivisions: int
    faces: np.ndarray
    fitted: np.ndarray
    vertex_map: SurfaceMap
    residual: FitResidual
    template: str = "default"
    landmarks: LandmarkPairs | None = field(default=None, repr=False)
    landmark_weights: np.ndarray | None = field(default=None, repr=False)
    parts: HeadParts | None = field(default=None, repr=False)
    shape: ShapeFit | None = field(default=None, repr=False)

    def to_model_frame(self, mesh: TexturedMesh) -> TexturedMesh:
        """A user-frame mesh moved into the model frame (positions by the inverse
        similarity, normals by its rotation), e.g. to render it under a :class:`Scene`."""
        s = self.similarity
        return TexturedMesh(s.invert(mesh.vertices), mesh.faces, mesh.uv, s.unrotate(mesh.normals), mesh.texture)


def _flipped_fraction(before: np.ndarray, after: np.ndarray, faces: np.ndarray) -> float:
    def normals(v):
        return np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])

    a, b = normals(before), normals(after)
    ok = (np.linalg.norm(a, axis=1) > 0) & (np.linalg.norm(b, axis=1) > 0)
    return float(np.mean(np.einsum("ij,ij->i", a[ok], b[ok]) < 0))


def _skin_target(mesh: TexturedMesh, skin: np.ndarray, user: np.ndarray) -> Targets:
    """The user's skin in the model frame, welded by position (so UV seams are no border),
    zero-area triangles dropped (they have no normal)."""
    f = mesh.faces[skin[mesh.faces].all(axis=1)]
    positions, inverse = unique_rows(user, return_inverse=True)
    welded = inverse.reshape(-1)[f]
    tri = positions[welded]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not np.any(area > 1e-14):
        raise FitError("mesh: its skin has no triangle of non-zero area to fit the face model to")
    return Targets(positions, welded[area > 1e-14])


SHAPE_TRUST_MM = 0.5
"""The identity-space fit is kept only when it lies this close to the user's skin
(point-to-plane RMS, model mm): a head the model's own targets make (a MakeHuman export,
remeshed or not: 0.19 mm for erik). A head they do not hold (ICT FaceKit's people:
1.1-1.2 mm) keeps the default template: kept there, the fitted targets bent its
parametrization without pinning the surface, and the kit's smile from person 1 to person
2 lost 0.5 dB in the expression region, where the remeshed erik's smile onto diego gained
5.7 dB."""


def shape_template(
    model: FaceModel,
    template: Template,
    target: Targets,
    model_vertices: np.ndarray,
    target_points: np.ndarray,
    weights: np.ndarray,
    *,
    distance_threshold: float = 0.01,
    model_side=None,
) -> tuple[Template, ShapeFit | None]:
    """Step 3, first half: ``template`` reshaped by the model's identity space and a
    global affine map fitted to ``target`` (:func:`eri3d.meshes.shape_fit.fit_shape`), and
    that fit; ``template`` and None when the fit lies farther than :data:`SHAPE_TRUST_MM`
    from ``target``. The landmark pairs are :func:`fit_template`'s; the model side is each
    base vertex's point on the level's surface (with ``model_side``, the nearest fitted
    vertex's, its target shifted by the same offset)."""
    from scipy.spatial import cKDTree

    skin = np.flatnonzero(template.part == model.part_names.index("skin"))
    surface = np.asarray(template.even @ template.base)
    fitted = template.fitted_vertices
    if model_side is None:  # as fit_template pairs them: the fitted base vertices among them
        keep = np.isin(model_vertices, fitted)
        lmk, points = np.asarray(model_vertices, np.int64)[keep], np.asarray(target_points, np.float64)[keep]
        weights = np.asarray(weights)[keep]
    else:
        lmk = fitted[cKDTree(surface[fitted]).query(model_side)[1]]
        points = target_points + surface[lmk] - model_side
    fit = fit_shape(
        template.base,
        template.faces,
        template.even,
        skin,
        model.shape_space(),
        target,
        lmk,
        points,
        weights,
        distance_threshold=distance_threshold,
        give_up_mm=2 * SHAPE_TRUST_MM,
    )
    if fit.rms_mm > SHAPE_TRUST_MM:
        return template, None
    return replace(template, base=fit.base), fit


def carry_points(before: Template, after: Template, points: np.ndarray) -> np.ndarray:
    """Points on ``before``'s surface (K, 3) moved with the template to ``after`` (the same
    topology, reshaped): each by its nearest fitted base vertex's motion, so that its
    offset from that vertex (a detector's own, :func:`fit_template`) is kept."""
    from scipy.spatial import cKDTree

    fitted = before.fitted_vertices
    near = fitted[cKDTree(before.base[fitted]).query(points)[1]]
    return np.asarray(points, np.float64) + (after.base - before.base)[near]


def fitted_surface(model: FaceModel, template: Template, moved: np.ndarray) -> np.ndarray:
    """Step 4: the fitted model's vertices (V, 3) at level ``template.level`` (split at the
    UV seams as that level's vertices are): the base vertices' motion by the fit
    (``moved - template.base``, (W0, 3)) subdivided by the level's position matrix and added
    to the template's own surface there, so that an unmoved template gives that surface."""
    topology = model.level(template.level).topology
    welded = topology.position_matrix @ template.base
    return (welded + topology.position_matrix @ (moved - template.base))[topology.weld]


def deformation_rms_mm(template: Template, moved: np.ndarray) -> float:
    """RMS motion (mm) of the template's fitted base vertices beyond the similarity:
    ``moved`` (W0, 3) against ``template.base``, model frame in metres."""
    d = (moved - template.base)[template.fitted_vertices]
    return 1000.0 * float(np.sqrt(np.mean(np.sum(d**2, axis=1))))


def register_to_model(
    model: FaceModel,
    mesh: TexturedMesh,
    landmarks,
    *,
    subdivisions: int = 2,
    template: str = "default",
    distance_threshold: float = 0.01,
    steps=NICP_STEPS,
    check: bool = True,
    model_landmarks=None,
    parts: HeadParts | None = None,
    landmark_vertices=None,
    face_material=None,
    material_names=(),
    shape: bool = True,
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
        The non-rigid ICP's schedule (:data:`NICP_STEPS`).
    check : bool
        Raise :class:`~eri3d.errors.FitError` on a failed fit (see the module docstring);
        ``False`` returns it with its residual (for measuring and diagnostics).
    model_landmarks : (68, 3) float, optional
        The model side of the pairs as points on ``template``'s neutral surface (model
        frame, metres, iBUG-68 order, NaN where there is none) instead of the model's
        landmark vertices: for landmarks found by a detector
        (:func:`eri3d.meshes.autolandmarks.model_landmarks`). Only landmarks with a point on
        both sides are paired.
    parts : HeadParts, optional
        ``mesh``'s parts (:func:`eri3d.meshes.parts.find_parts`); default found from the
        mesh alone (pieces, geometry).
    landmark_vertices : (N, 3) float, optional
        The positions vertex-index landmarks refer to (a file's own index space, e.g.
        :meth:`eri3d.io.meshfiles.MeshData.file_positions`); default ``mesh.vertices``.
    face_material, material_names
        Per-triangle material of ``mesh`` and the names, to name parts in the residual.
    shape : bool
        Fit the model's identity space before the ICP (:func:`shape_template`); ``False``
        starts the ICP from ``template`` itself.

    Returns
    -------
    Registration
    """
    if not isinstance(mesh, TexturedMesh):
        raise InputError(f"mesh: expected a TexturedMesh (eri3d.meshes.prepare_user_mesh), got {type(mesh).__name__}")
    fit = fit_landmarks(
        model,
        mesh.vertices,
        mesh.faces,
        landmarks,
        landmark_vertices=landmark_vertices,
        model_landmarks=model_landmarks,
        template=template,
        check=check,
    )
    pairs, sim, weights, landmark_rms = fit.pairs, fit.similarity, fit.weights, fit.landmark_rms_mm
    model_side, lmk_base = fit.model_side, fit.model_vertices
    if parts is None:
        parts = find_parts(mesh.vertices, mesh.faces, landmarks=pairs.points)
    start = template_for_fit(model, template, subdivisions)
    user = sim.invert(mesh.vertices)
    skin = parts.skin
    target = _skin_target(mesh, skin, user)
    tpl, shape_fit = start, None
    if shape:
        tpl, shape_fit = shape_template(
            model,
            start,
            target,
            lmk_base,
            sim.invert(pairs.points),
            weights,
            distance_threshold=distance_threshold,
            model_side=model_side,
        )
        if shape_fit is not None and model_side is not None:
            model_side = carry_points(start, tpl, model_side)
    moved = fit_template(
        tpl,
        target,
        lmk_base,
        sim.invert(pairs.points),
        weights,
        distance_threshold=distance_threshold,
        steps=steps,
        model_side=model_side,
    )
    fitted = fitted_surface(model, tpl, moved)
    vmap = dense_map(model, fitted, user, parts, normals=sim.unrotate(mesh.normals))
    # faces the ICP turned over; the model's own targets fold a few (kenji's: 0.7 % of the
    # default's), so the identity fit's start is the reference, not the default identity
    flipped = _flipped_fraction(tpl.base[tpl.fitted_vertices], moved[tpl.fitted_vertices], tpl.fitted_faces)
    residual = fit_residual(
        model,
        tpl,
        vmap,
        parts,
        user,
        landmark_rms_mm=landmark_rms,
        flipped=flipped,
        deformation_rms_mm=deformation_rms_mm(start, moved),
        face_material=face_material,
        material_names=material_names,
        faces=mesh.faces,
    )
    faces = model.level(subdivisions).topology.faces
    reg = Registration(
        sim, int(subdivisions), faces, fitted, vmap, residual, template, pairs, weights, parts, shape=shape_fit
    )
    if check:
        check_fit(reg)
    return reg


def check_fit(reg: Registration) -> None:
    """Raise :class:`~eri3d.errors.FitError` if ``reg`` fails a bound of the module
    docstring; the message names the worst part of the skin."""
    r = reg.residual
    problems = []
    if r.landmark_rms_mm > MAX_LANDMARK_RMS_MM:
        problems.append(
            f"the landmarks lie {r.landmark_rms_mm:.1f} mm (weighted RMS) from the model's after the best similarity "
            f"(expected at most {MAX_LANDMARK_RMS_MM:g} mm)"
        )
    if r.mapped < MIN_MAPPED:
        problems.append(
            f"only {100 * r.mapped:.0f}% of the mesh's skin lies within {MAP_DISTANCE_MM:g} mm of the fitted "
            f"model (expected at least {100 * MIN_MAPPED:.0f}%)"
        )
    if r.rms_mm > MAX_RMS_MM or r.p95_mm > MAX_P95_MM:
        problems.append(
            f"the skin lies {r.rms_mm:.2f} mm (RMS) / {r.p95_mm:.2f} mm (95th percentile) from the fitted model; "
            f"expected at most {MAX_RMS_MM:g} / {MAX_P95_MM:g} mm"
        )
    if r.deformation_rms_mm > MAX_DEFORMATION_RMS_MM:
        problems.append(
            f"the model had to bend by {r.deformation_rms_mm:.1f} mm (RMS) beyond a similarity to reach it "
            f"(human heads need 3-8; at most {MAX_DEFORMATION_RMS_MM:g})"
        )
    if r.flipped > MAX_FLIPPED:
        problems.append(
            f"the fit turned {100 * r.flipped:.1f}% of the model's faces over (at most {100 * MAX_FLIPPED:.1f}%)"
        )
    if problems:
        worst = next((p for p in r.parts if p.name == r.worst), None)
        where = f" Worst part: {worst.name} ({worst.rms_mm:.2f} mm RMS)." if worst is not None else ""
        raise FitError(
            "mesh: the face model does not fit it: "
            + "; ".join(problems)
            + "."
            + where
            + " Is it a human head, with the landmarks in iBUG-68 order?"
        )
