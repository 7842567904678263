"""Step 3 of the registration, first half: the model's identity space fitted to the user's skin.

Before the non-rigid ICP bends the template (:func:`eri3d.meshes.register.fit_template`),
the template itself is chosen: the ``"default"`` identity plus the model's identity
targets (:meth:`eri3d.faces.FaceModel.shape_space`: MakeHuman's macro and shape targets,
each weight in [0, 1]) and a global affine map, fitted to the user's skin (model frame)
by iterated bounded linear least squares (:func:`scipy.optimize.lsq_linear`, BVLS, on the
Cholesky factor of the normal equations):

* point-to-plane distances of the template's skin to their closest points on the user's
  skin, with a small point-to-point term (:data:`POINT_WEIGHT`) so the shape cannot slide
  along the surface; the template's points are those of the subdivided surface it stands
  for (``template.even @ base``), not the cage vertices, so a user mesh equal to an
  identity of the model is fitted exactly;
* the landmark pairs, each with its weight;
* a weak ridge (:data:`RIDGE`) towards the default identity.

Pairs farther than the ICP's distance threshold, pairs on an open border of the user's
surface, and pairs whose normals disagree take no data term, as in the ICP. A template
already shaped like the user leaves the ICP little to bend and so little to slide: on the
built-in erik remeshed as a user's file, the correspondence's mean tangential error in
the smile's region falls from 0.85 to 0.10 mm (``scripts/studies/remeshed_source.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..faces.model import ShapeSpace
from ..io.meshfiles import welded_normals
from .nicp import BORDER_BARY, Targets

__all__ = ["ShapeFit", "fit_shape", "ITERATIONS", "POINT_WEIGHT", "RIDGE", "GIVE_UP_AFTER"]

ITERATIONS = 6
"""Closest-point / solve rounds. The point-to-plane RMS settles by the fifth: erik's
level-1 mesh 0.435, 0.205, 0.190, 0.187, 0.186, 0.185 mm (0.185 after 8), kenji's 0.388
... 0.171 (0.170 after 8)."""
POINT_WEIGHT = 0.3
"""Weight of the point-to-point term relative to the point-to-plane term."""
RIDGE = 0.1
"""Ridge on the weights' change from the default identity, relative to the data term's
mean diagonal. Weaker ridges fit the built-in identities closer (a remeshed erik's
correspondence in the smile's region: 0.02 mm mean at 0.01, 0.11 mm at 0.1, 0.26 mm at
0.3) but let opposite targets (``nose-hump-incr`` and ``-decr``) both run to 1 on heads
the space does not hold (35 targets at a bound on an ICT FaceKit head at 0.01, 2 at 0.1)."""
GIVE_UP_AFTER = 3
"""Rounds after which a fit still far from the skin stops (``give_up_mm``): by the third
round the RMS of a built-in identity is within 0.005 mm of its final value (erik 0.190
against 0.185 mm), so one still above ``give_up_mm`` there will not be kept (ICT
FaceKit's person_0001 and identity001: 1.20 and 1.14 mm, after 1.31 and 1.18)."""
MIN_NORMAL_AGREEMENT = 0.5
"""Pairs whose unit normals' dot product is below this take no data term."""


@dataclass(frozen=True, eq=False)
class ShapeFit:
    """What :func:`fit_shape` found.

    ``base`` (W0, 3) float64 the fitted template's welded base vertices (model frame, m);
    ``weights`` (T,) every target's weight (:class:`~eri3d.faces.model.ShapeSpace` order);
    ``affine`` (3, 4) the global map ``x -> affine[:, :3] @ x + affine[:, 3]`` applied
    after the targets; ``rms_mm`` the final point-to-plane RMS over the paired skin (model
    mm); ``paired`` the fraction of the template's skin that took a data term;
    ``history`` the RMS after every round.
    """

    base: np.ndarray
    weights: np.ndarray
    affine: np.ndarray
    rms_mm: float
    paired: float
    history: tuple[float, ...] = ()

    def named_weights(self, space: ShapeSpace, min_change: float = 0.05) -> dict[str, float]:
        """The targets whose weight moved from the default by at least ``min_change``."""
        moved = np.abs(self.weights - space.default) >= min_change
        return {n: round(float(w), 3) for n, w, m in zip(space.names, self.weights, moved) if m}


def _jacobian(lin: np.ndarray, deltas: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(K, T + 12, 3): the derivative of the fitted points by the weights (``lin`` (3, 3)
    times ``deltas`` (T, K, 3)) and by a further affine map ``A x + t`` at ``A = 0, t = 0``
    (A's 9 entries row major, then t's 3) at ``points`` (K, 3)."""
    affine = np.zeros((len(points), 12, 3))
    for r in range(3):
        affine[:, 3 * r : 3 * r + 3, r] = points
        affine[:, 9 + r, r] = 1.0
    return np.concatenate([np.einsum("rc,tkc->ktr", lin, deltas), affine], axis=1)


def fit_shape(
    base: np.ndarray,
    faces: np.ndarray,
    even,
    skin: np.ndarray,
    space: ShapeSpace,
    target: Targets,
    landmark_vertices: np.ndarray,
    landmark_points: np.ndarray,
    landmark_weights: np.ndarray,
    *,
    distance_threshold: float = 0.01,
    iterations: int = ITERATIONS,
    ridge: float = RIDGE,
    give_up_mm: float = np.inf,
) -> ShapeFit:
    """Fit the identity space and a global affine map to ``target`` (module docstring).

    Parameters
    ----------
    base : (W0, 3) float
        The template's welded base vertices (model frame, metres): the default identity.
    faces : (F0, 3) int
        Their triangles (for the normals).
    even : (W0, W0) sparse
        The base vertices' points on the subdivided surface: ``even @ base`` (W0, 3).
    skin : (S,) int
        Base vertices that take a data term (the template's skin).
    space : ShapeSpace
    target : Targets
        The user's skin in the model frame.
    landmark_vertices : (L,) int, landmark_points : (L, 3) float, landmark_weights : (L,) float
        Base vertices whose surface points should land on the user's landmark points
        (model frame), and the pairs' weights.
    distance_threshold : float
        Metres: farther pairs take no data term.
    iterations, ridge
        See :data:`ITERATIONS` and :data:`RIDGE`.
    give_up_mm : float
        Stop after :data:`GIVE_UP_AFTER` rounds when the point-to-plane RMS is still above
        this (model mm): a fit that will not be kept need not finish.
    """
    from scipy.optimize import lsq_linear  # here, not at import: the CLI's start-up need not load it

    base = np.asarray(base, np.float64)
    n_t = len(space.names)
    shape = space.deltas.shape[1:]
    # the targets at the surface points: one sparse product for all of them
    stacked = space.deltas.transpose(1, 0, 2).reshape(shape[0], -1)
    deltas = np.asarray(even @ stacked).reshape(shape[0], n_t, 3).transpose(1, 0, 2)  # (T, W0, 3)
    surface = np.asarray(even @ base)
    weights = np.zeros(n_t)  # change from the default
    lin, shift = np.eye(3), np.zeros(3)
    lmk = np.asarray(landmark_vertices, np.int64)
    lw = np.repeat(np.asarray(landmark_weights, np.float64), 3)
    lo, hi = -space.default, 1.0 - space.default
    rms, paired, history = np.inf, 0.0, []
    for round_ in range(int(iterations)):
        current = (surface + np.tensordot(weights, deltas, 1)) @ lin.T + shift
        hit = target.query.closest(current[skin])
        tn = np.einsum("mk,mkc->mc", hit.bary, target.vertex_normals[target.query.faces[hit.face]])
        tn /= np.maximum(np.linalg.norm(tn, axis=1, keepdims=True), 1e-12)
        sn = welded_normals(current, faces)[skin]
        ok = hit.distance <= distance_threshold
        ok &= np.einsum("kc,kc->k", sn, tn) >= MIN_NORMAL_AGREEMENT
        ok &= ~(target.border_edge[hit.face] & (hit.bary < BORDER_BARY)).any(axis=1)
        idx = skin[ok]
        if len(idx) < n_t:
            break
        normal, point = tn[ok], hit.point[ok]
        j = _jacobian(lin, deltas[:, idx], current[idx])
        residual = point - current[idx]
        plane = np.einsum("kpc,kc->kp", j, normal)
        flat = j.transpose(0, 2, 1).reshape(-1, n_t + 12)
        lhs = (plane.T @ plane + POINT_WEIGHT**2 * flat.T @ flat) / len(idx)
        rhs = plane.T @ np.einsum("kc,kc->k", residual, normal) + POINT_WEIGHT**2 * flat.T @ residual.ravel()
        rhs /= len(idx)
        if len(lmk):
            jl = _jacobian(lin, deltas[:, lmk], current[lmk]).transpose(0, 2, 1).reshape(-1, n_t + 12) * lw[:, None]
            lhs += jl.T @ jl / len(lmk)
            rhs += jl.T @ ((landmark_points - current[lmk]).ravel() * lw) / len(lmk)
        damping = ridge**2 * np.trace(lhs[:n_t, :n_t]) / n_t
        lhs[:n_t, :n_t] += damping * np.eye(n_t)
        rhs[:n_t] -= damping * weights
        try:
            factor = np.linalg.cholesky(lhs + 1e-12 * np.trace(lhs) / len(lhs) * np.eye(len(lhs)))
        except np.linalg.LinAlgError:  # a skin the affine map cannot be pinned on (flat): not kept
            rms = np.inf
            break
        free = np.full(12, np.inf)
        step = lsq_linear(
            factor.T,
            np.linalg.solve(factor, rhs),
            bounds=(np.r_[lo - weights, -free], np.r_[hi - weights, free]),
            method="bvls",
        ).x
        weights = np.clip(weights + step[:n_t], lo, hi)
        a = np.eye(3) + step[n_t : n_t + 9].reshape(3, 3)
        lin, shift = a @ lin, a @ shift + step[n_t + 9 :]
        fitted = (surface[idx] + np.tensordot(weights, deltas[:, idx], 1)) @ lin.T + shift
        rms = 1000.0 * float(np.sqrt(np.mean(np.einsum("kc,kc->k", fitted - point, normal) ** 2)))
        paired = len(idx) / len(skin)
        history.append(rms)
        if round_ + 1 >= GIVE_UP_AFTER and rms > give_up_mm:
            break
    out = (base + np.tensordot(weights, space.deltas, 1)) @ lin.T + shift
    return ShapeFit(out, space.default + weights, np.c_[lin, shift], rms, paired, tuple(history))
