"""Non-rigid ICP with per-vertex data weights (Amberg, Romdhani, Vetter 2007, "Optimal Step
Nonrigid ICP Algorithms for Surface Registration").

Every source vertex ``i`` gets an affine transform ``X_i`` (4 x 3). One solve minimises

    stiffness^2 ||(M (x) G) X||^2 + ||W (D X - U)||^2 + landmark_weight^2 ||L (D_l X - U_l)||^2

with ``M`` the edge-vertex incidence (edges weighted by their inverse length), ``G =
diag(1, 1, 1, gamma)``, ``D`` the source positions, ``U`` their closest points on the
target, ``W`` the per-vertex data weights and ``L`` per-landmark weights (Eqs. 6-12 of
the paper). The stiffness steps down over the schedule; each step iterates closest
points and solves until the weighted error stops falling.

Why not :func:`trimesh.registration.nricp_amberg`, which this follows (same
normalisation, so the same schedules): a face model is more than a skin. Its data term
must be switched off per vertex -- on parts the user's mesh may not have (the mouth
cavity), and wherever the closest point lies on an open border of the target (an open
scan's eye and mouth holes: pairing with a hole's rim drags the model into it) -- and
trimesh's version weights only by distance and normal. It also builds its right-hand
side as a ``lil`` matrix and queries closest points through rtree; here the normal
equations are assembled directly and closest points come from libigl's AABB tree
(:class:`eri3d.geometry.closest.SurfaceQuery`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ..errors import InputError
from ..geometry.closest import SurfaceQuery
from ..geometry.graph import adjacency, boundary_edges, edges
from ..io.meshfiles import welded_normals

__all__ = ["Step", "Targets", "NicpResult", "nonrigid_icp"]


@dataclass(frozen=True)
class Step:
    """One stage of the schedule: ``stiffness`` (alpha), ``landmark_weight`` (beta),
    ``normal_weight`` (the exponent of the normal agreement in the data weight, 0: off)
    and at most ``iterations`` closest-point/solve rounds. Weights are for the source
    scaled to a unit bounding-box diagonal."""

    stiffness: float
    landmark_weight: float
    normal_weight: float
    iterations: int


class Targets:
    """The target surface of a fit: an AABB tree, its interpolated vertex normals and
    which of its triangles' edges are open borders.

    ``vertices`` (V, 3) float, ``faces`` (F, 3) int: welded (vertices shared between
    neighbouring triangles), or every triangle counts as a border.
    """

    def __init__(self, vertices, faces):
        self.query = SurfaceQuery(vertices, faces)
        v, f = self.query.vertices, self.query.faces
        self.vertex_normals = welded_normals(v, f)
        n = np.int64(len(v))
        border = boundary_edges(f)
        # edge k of a triangle is the one opposite its corner k
        opposite = np.sort(np.stack([f[:, [1, 2]], f[:, [2, 0]], f[:, [0, 1]]], axis=1), axis=2)
        keys = opposite[..., 0] * n + opposite[..., 1]
        self.border_edge = np.isin(keys, border[:, 0] * n + border[:, 1])


BORDER_BARY = 1e-6
"""A closest point whose barycentric opposite a border edge is below this lies on the
target's open border (a hole's rim): its pair is rejected."""


@dataclass(frozen=True, eq=False)
class NicpResult:
    """``vertices`` (V, 3) the fitted source; ``weight`` (V,) the final data weights;
    ``errors`` the weighted mean distance after every solve (source units)."""

    vertices: np.ndarray
    weight: np.ndarray
    errors: tuple[float, ...]


FLIP_ROUNDS = 4
"""Most repeated solves per iteration while triangles turn over (see ``guard_flips``)."""


def _face_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])


def _turned_over(before: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(F,) bool: the triangle's normal is more than 90 degrees from ``before``'s."""
    return np.einsum("ij,ij->i", before, _face_normals(v, f)) < 0


def _solve(step: Step, stiff_normal, d_all, weight, nearest, dl_normal, dl_rhs) -> np.ndarray:
    """One solve of the normal equations (module docstring) for the (4V, 3) transforms."""
    w2 = weight**2
    lhs = step.stiffness**2 * stiff_normal + (d_all.T @ sp.diags(w2) @ d_all)
    rhs = d_all.T @ (w2[:, None] * nearest)
    if dl_normal is not None and step.landmark_weight > 0:
        lhs = lhs + step.landmark_weight**2 * dl_normal
        rhs = rhs + step.landmark_weight**2 * dl_rhs
    # symmetric positive definite: a symmetric ordering and no pivoting (25 % less fill
    # and time than splu's default COLAMD on the level-0 template, the same solution)
    lu = splu(lhs.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return lu.solve(np.asarray(rhs))


def _incidence(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    e = edges(faces)
    length = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    inv = 1.0 / np.maximum(length, 1e-12)
    rows = np.repeat(np.arange(len(e)), 2)
    data = np.stack([inv, -inv], axis=1).reshape(-1)
    return sp.csr_matrix((data, (rows, e.reshape(-1))), shape=(len(e), len(vertices)))


def _data_matrix(vertices: np.ndarray, rows=None) -> sp.csr_matrix:
    """(K, 4V) rows [x y z 1] of the chosen vertices at their 4 unknown columns."""
    n = len(vertices)
    idx = np.arange(n) if rows is None else np.asarray(rows, np.int64)
    h = np.c_[vertices[idx], np.ones(len(idx))]
    cols = (4 * idx[:, None] + np.arange(4)).reshape(-1)
    return sp.csr_matrix((h.reshape(-1), (np.repeat(np.arange(len(idx)), 4), cols)), shape=(len(idx), 4 * n))


def nonrigid_icp(
    vertices,
    faces,
    target: Targets,
    *,
    active=None,
    landmarks=None,
    landmark_targets=None,
    landmark_weights=None,
    steps=(Step(0.02, 10.0, 0.5, 3), Step(0.005, 2.5, 0.5, 3), Step(0.002, 0.0, 0.0, 3)),
    distance_threshold: float = 0.01,
    reject_border: bool = True,
    gamma: float = 1.0,
    eps: float = 1e-4,
    guard_flips: bool = True,
    offsets=None,
) -> NicpResult:
    """Deform a source mesh onto ``target`` (see the module docstring).

    Parameters
    ----------
    vertices : (V, 3) float, faces : (F, 3) int
        The source mesh (welded), in the target's frame and units.
    target : Targets
    active : (V,) bool, optional
        Source vertices that may take a data term (default all); the others follow by
        stiffness (and landmarks) alone.
    landmarks : (K,) int, landmark_targets : (K, 3) float, landmark_weights : (K,) float
        Source vertices asked to move to points of the target's frame, each with a weight
        (default 1) multiplying the step's ``landmark_weight``.
    steps : sequence of Step
    distance_threshold : float
        Source units: farther pairs get no data term.
    reject_border : bool
        Pairs whose closest point lies on the target's open border get no data term.
    gamma : float
        Weight of the translation part in the stiffness term (Amberg's gamma).
    eps : float
        A step ends when the weighted mean error (unit scale) falls by less than this.
    guard_flips : bool
        When a solve turns a source triangle over (its normal more than 90 degrees from
        the source's), the vertices of that triangle and their neighbours (one more ring
        each round) take no data term in this iteration and the solve is repeated (up to
        :data:`FLIP_ROUNDS` times): a pair that folds the surface is a wrong pair (a fold
        of the target the template has no room for). A round that turns no fewer
        triangles than the one before ends the repeats with the one before's solution:
        those pairs were not the cause (on an ICT head, 17 of its 40 solves had been
        such rounds).
    offsets : (V, 3) float, optional
        Per source vertex, where it lies relative to the surface it stands for (a
        subdivision cage's vertex against its point on the limit surface, source units):
        vertex ``i`` is paired with the closest target point of ``current_i - offsets_i``,
        plus ``offsets_i``, so that a source whose surface already lies on the target
        needs no motion.
    """
    v0 = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = len(v0)
    act = np.ones(n, bool) if active is None else np.asarray(active, bool)
    if act.shape != (n,):
        raise InputError(f"active: shape {act.shape}; expected ({n},)")
    off = np.zeros_like(v0) if offsets is None else np.asarray(offsets, np.float64)
    if off.shape != v0.shape:
        raise InputError(f"offsets: shape {off.shape}; expected {v0.shape}")
    centroid = v0.mean(axis=0)
    scale = float(np.linalg.norm(np.ptp(v0, axis=0))) or 1.0
    src = (v0 - centroid) / scale
    thr = distance_threshold / scale
    stiff = sp.kron(_incidence(src, f), sp.diags([1.0, 1.0, 1.0, gamma])).tocsr()
    stiff_normal = (stiff.T @ stiff).tocsc()
    d_all = _data_matrix(src)
    use_lmk = landmarks is not None and len(landmarks) > 0
    if use_lmk:
        lmk = np.asarray(landmarks, np.int64)
        lmk_t = (np.asarray(landmark_targets, np.float64) - centroid) / scale
        lw = np.ones(len(lmk)) if landmark_weights is None else np.asarray(landmark_weights, np.float64)
        dl = sp.diags(lw) @ _data_matrix(src, lmk)
        dl_normal = (dl.T @ dl).tocsc()
        dl_rhs = dl.T @ (lw[:, None] * lmk_t)
    else:
        dl_normal = dl_rhs = None
    face_n0 = _face_normals(src, f)
    ring = adjacency(f, n)
    current = src.copy()
    weight = np.zeros(n)
    errors: list[float] = []
    for step in steps:
        last = np.inf
        for _ in range(int(step.iterations)):
            hit = target.query.closest(current * scale + centroid - off)
            nearest = (hit.point + off - centroid) / scale
            weight = act & (hit.distance / scale <= thr)
            if reject_border:
                on_border = (target.border_edge[hit.face] & (hit.bary < BORDER_BARY)).any(axis=1)
                weight &= ~on_border
            weight = weight.astype(np.float64)
            if step.normal_weight > 0:
                tn = np.einsum("mk,mkc->mc", hit.bary, target.vertex_normals[target.query.faces[hit.face]])
                tn /= np.maximum(np.linalg.norm(tn, axis=1, keepdims=True), 1e-12)
                sn = welded_normals(current, f)
                weight *= np.clip(np.einsum("ij,ij->i", sn, tn), 0.0, 1.0) ** step.normal_weight
            frozen = np.zeros(n, bool)
            before = None  # the last round's solution, its weights and how many triangles it turned
            for round_ in range(FLIP_ROUNDS):
                x = _solve(step, stiff_normal, d_all, weight, nearest, dl_normal, dl_rhs)
                current = d_all @ x
                turned = _turned_over(face_n0, current, f)
                if not guard_flips or not turned.any():
                    break
                if before is not None and turned.sum() >= before[2]:
                    # letting those pairs go turned no fewer triangles: they were not what
                    # folds the surface, so the last round's solution and weights stand
                    current, weight = before[0], before[1]
                    break
                before = (current, weight.copy(), int(turned.sum()))
                # the pairs that fold the surface let go: the triangle's corners and, round
                # by round, one more ring of neighbours; stiffness alone holds those vertices
                grow = np.zeros(n, bool)
                grow[f[turned].reshape(-1)] = True
                for _ in range(round_ + 1):
                    grow |= ring @ grow.astype(np.float64) > 0
                frozen |= grow
                weight[frozen] = 0.0
            err = float(np.sum(np.linalg.norm(nearest - current, axis=1) * weight) / max(weight.sum(), 1e-12))
            errors.append(err * scale)
            if last - err < eps:
                break
            last = err
    return NicpResult(current * scale + centroid, weight, tuple(errors))
