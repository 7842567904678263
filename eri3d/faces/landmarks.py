"""68 named facial landmarks (iBUG-68 layout, the paper's Figure 2 marks) on the face model.

Landmarks are vertex indices of the base mesh, found once by geometric rules on the
canonical (neutral default) head: jaw line = frontal occluding contour of the face, eyes
= the eyelid rims (boundary loops of the skin around the eyeballs), inner lips = the seam
between lip skin and mouth cavity, nose = midline ridge and nose base, brows and outer
lips = the feature curves :data:`BROW_CURVE` / :func:`outer_lip_points` that
:mod:`eri3d.faces.albedo` also paints. Because base vertices keep their index at every
subdivision level and on every identity and expression, ``mesh.vertices[idx]`` follows
the face. Points are ordered as iBUG's 1..68 (0-based here): image-left is the
subject's right (-x).
"""

from __future__ import annotations

import numpy as np

from ..core.points import IBUG68_NAMES
from ..errors import InputError
from ..geometry.camera import Camera
from ..geometry.subdivision import vertex_normals

BROW_CURVE = np.array([[0.012, 0.039], [0.033, 0.052], [0.056, 0.038]])
"""Quadratic Bezier (x, y) metres of the subject's left brow, inner to outer (mirror: -x)."""

LANDMARK_NAMES: tuple[str, ...] = IBUG68_NAMES
"""The model's 68 landmarks carry the package's one iBUG naming scheme
(:data:`eri3d.core.points.IBUG68_NAMES`), as ``.pts`` files do."""


def bezier(ctrl: np.ndarray, s) -> np.ndarray:
    """Points (N, 2) of a quadratic Bezier with control points ``ctrl`` (3, 2) at ``s`` (N,)."""
    s = np.asarray(s, float)[:, None]
    return (1 - s) ** 2 * ctrl[0] + 2 * s * (1 - s) * ctrl[1] + s**2 * ctrl[2]


def _nearest(p, normals, ok, xy, min_nz=0.2):
    """Index of the candidate vertex (front-facing, ``ok``) nearest each target ``xy`` (N, 2)."""
    cand = np.flatnonzero(ok & (normals[:, 2] > min_nz))
    d = np.linalg.norm(p[cand, None, :2] - np.asarray(xy)[None], axis=2)
    return cand[np.argmin(d, axis=0)]


OUTLINE_NZ = 0.2
"""The face's outline in a frontal view: where the surface normal's z component (towards
the viewer) falls below this (78 degrees from the view direction), the side of the head
begins."""

VISIBLE_NZ = 0.35
"""Jaw landmarks sit on base vertices whose normal z exceeds this, a few millimetres inside
the outline: grazing points further out are hidden by their own cheek or chin in many
renders (measured at 256 px over the built-in identities and expressions)."""


def _polar(p, front, centre):
    """``(idx, r, phi)``: the ``front`` vertices' indices, radii and angles about ``centre``
    (x, y) in the frontal projection, for :func:`_contour_vertex`'s rays (made once for all)."""
    idx = np.flatnonzero(front)
    v = p[idx, :2] - centre
    return idx, np.linalg.norm(v, axis=1), np.arctan2(v[:, 1], v[:, 0])


def _contour_vertex(p, normals, polar, angle, r_start):
    """The frontal occluding contour of the face along one ray of the frontal projection.

    Walks outwards from the centre of ``polar`` (:func:`_polar` of the front-facing skin) at
    ``angle`` (radians) in 2 mm steps of radius, taking the front-most vertex of each step
    in a 3 degree wedge; past ``r_start`` it stops where the surface turns away from the
    viewer (normal z < :data:`OUTLINE_NZ`: the side of the head) or where the front-most
    surface drops back by more than 1 cm (the jaw over the neck). Returns the last vertex
    before the stop.
    """
    idx, radius, phi = polar
    near = np.flatnonzero(np.abs((phi - angle + np.pi) % (2 * np.pi) - np.pi) < np.radians(3.5))  # a superset
    inside = near[np.abs(np.angle(np.exp(1j * (phi[near] - angle)))) < np.radians(3.0)]  # the wedge test itself
    wedge, rw = idx[inside], radius[inside]
    r = dict(zip(wedge.tolist(), rw.tolist()))
    bins = np.floor(rw / 0.002).astype(int)
    best = prev_z = None
    for b in np.unique(bins):
        i = int(wedge[bins == b][np.argmax(p[wedge[bins == b], 2])])
        if r[i] > r_start and (p[i, 2] < prev_z - 0.01 or normals[i, 2] < OUTLINE_NZ):
            break
        best, prev_z = i, p[i, 2]
    return best


def _jaw(model, top_y):
    """iBUG 1-17 (welded base vertices): the frontal occluding contour of the face, from the
    subject's right at eye height ``top_y`` down round the chin to the left, evenly spaced
    by arc length.

    The left half (chin to eye height) is traced ray by ray (:func:`_contour_vertex`, rays
    from below the nose, starting 35 mm out so that the nose's side wall does not stop the
    walk) on the dense level-2 canonical surface. Its 9 points, evenly spaced along it, snap
    to distinct base vertices (the nearest that face the viewer, normal z >
    :data:`VISIBLE_NZ`); the right half is their mirror image (:attr:`FaceModel.mirror`).
    """
    lv = model.level(2)
    p = model.canonical_positions(2)
    normals = vertex_normals(p, lv.topology.weld[lv.topology.faces])
    skin = model.welded_part(2) == 0
    front = skin & (p[:, 2] > 0.0)
    polar = _polar(p, front, np.array([0.0, -0.01]))
    trace = []
    for a in np.radians(np.arange(270.0, 420.0, 1.0)):
        i = _contour_vertex(p, normals, polar, a, r_start=0.035)
        if i is None or p[i, 1] > top_y:
            break
        trace.append(i)
    xy = p[trace, :2]
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    targets = xy[[int(np.argmin(np.abs(arc - s))) for s in np.linspace(0.0, arc[-1], 9)]]
    n_base = len(model.mirror)
    cand = np.flatnonzero(skin[:n_base] & (normals[:n_base, 2] > VISIBLE_NZ) & (p[:n_base, 0] >= -1e-9))
    cand = cand[np.argsort(np.abs(p[cand, 0]) > 1e-9, kind="stable")]  # midline first: the chin is on it
    left = []
    for t in targets:
        d = np.linalg.norm(p[cand, :2] - t, axis=1)
        d[np.isin(cand, left)] = np.inf
        left.append(int(cand[np.argmin(d)]))
    return [int(model.mirror[i]) for i in left[:0:-1]] + left


def _eye(p, skin, eyeball):
    """6 iBUG points of one eye: the lid margin, i.e. the innermost front skin point seen
    from the eye axis, at angles 180, 120, 60, 0, -60, -120 degrees (image order)."""
    c = p[eyeball].mean(axis=0)
    radius = np.linalg.norm(p[eyeball] - c, axis=1).max()
    cand = np.flatnonzero(skin & (p[:, 2] > c[2]) & (np.linalg.norm(p - c, axis=1) < radius + 0.003))
    v = p[cand, :2] - c[:2]
    r, psi = np.linalg.norm(v, axis=1), np.arctan2(v[:, 1], v[:, 0])
    out = []
    for a in np.radians([180.0, 120.0, 60.0, 0.0, -60.0, -120.0]):
        wedge = np.abs(np.angle(np.exp(1j * (psi - a)))) < np.radians(12.0)
        out.append(cand[wedge][np.argmin(r[wedge])])
    return out


def outer_lip_points(corners_xy: np.ndarray, mid_y: float) -> np.ndarray:
    """The 12 outer-lip targets (x, y) metres (iBUG 49-60) from the mouth corners
    ``corners_xy`` (2, 2) (right, left) and the lip line height ``mid_y``: right corner,
    upper lip right -> left (with the cupid's bow), left corner, lower lip left -> right."""
    (xr, yr), (xl, yl) = corners_xy
    xc = max(abs(xr), abs(xl)) + 0.002
    upper = [
        (f * xc, mid_y + dy) for f, dy in ((-0.62, 0.0045), (-0.3, 0.006), (0.0, 0.005), (0.3, 0.006), (0.62, 0.0045))
    ]
    lower = [
        (f * xc, mid_y + dy)
        for f, dy in ((0.62, -0.0075), (0.3, -0.0095), (0.0, -0.010), (-0.3, -0.0095), (-0.62, -0.0075))
    ]
    return np.array([(-xc, yr), *upper, (xc, yl), *lower])


def find_landmarks(model) -> np.ndarray:
    """Base-mesh split-vertex indices (68,) int64 of the landmarks, in :data:`LANDMARK_NAMES` order."""
    lv = model.level(0)
    weld, faces = lv.topology.weld, lv.topology.faces
    p = model.canonical_positions(0)
    normals = vertex_normals(p, weld[faces])
    has_part = np.zeros((len(p), len(model.part_names)), bool)
    has_part[weld, lv.part] = True
    skin = has_part[:, 0]
    eyes = []
    for name in ("eye_right", "eye_left"):
        eyes += _eye(p, skin, np.flatnonzero(has_part[:, model.part_names.index(name)]))
    eye_height = float(np.mean(p[[eyes[0], eyes[3], eyes[6], eyes[9]], 1]))  # the four eye corners
    jaw = _jaw(model, eye_height)
    brows = []
    for side in (-1, 1):
        s = np.linspace(0, 1, 5)[::-1] if side < 0 else np.linspace(0, 1, 5)
        brows += list(_nearest(p, normals, skin, bezier(BROW_CURVE * [side, 1], s)))
    midline = skin & (np.abs(p[:, 0]) < 0.0015)
    bridge = []
    for y in (0.030, 0.017, 0.004, -0.009):
        c = np.flatnonzero(midline & (np.abs(p[:, 1] - y) < 0.003))
        bridge.append(c[np.argmax(p[c, 2])])
    base = list(_nearest(p, normals, skin, [(x, -0.0195) for x in (-0.013, -0.0065, 0.0, 0.0065, 0.013)], 0.0))
    inner = np.flatnonzero(has_part[:, 0] & has_part[:, 1])
    inner = inner[p[inner, 2] > 0.06]  # the lips' seam, not the back of the cavity
    xs = p[inner, 0]
    r_c, l_c = inner[np.argmin(xs)], inner[np.argmax(xs)]
    mid_y = float(np.mean(p[[r_c, l_c], 1]))
    upper = inner[p[inner, 1] >= mid_y]
    lower = inner[p[inner, 1] < mid_y]
    near_x = lambda sel, x: sel[np.argmin(np.abs(p[sel, 0] - x))]
    xc = p[l_c, 0]
    inner_pts = (
        [r_c]
        + [near_x(upper, f * xc) for f in (-0.5, 0.0, 0.5)]
        + [l_c]
        + [near_x(lower, f * xc) for f in (0.5, 0.0, -0.5)]
    )
    outer = list(_nearest(p, normals, skin, outer_lip_points(p[[r_c, l_c], :2], mid_y), 0.0))
    welded = np.array(jaw + brows + bridge + base + eyes + outer + inner_pts, np.int64)
    first_split = np.full(len(p), -1)
    first_split[weld[::-1]] = np.arange(len(weld))[::-1]
    return first_split[welded]


def project_landmarks(points, camera: Camera, depth=None, *, tolerance=0.002, reach=1):
    """Pixel positions of 3D landmarks and whether each is visible.

    Parameters
    ----------
    points : (L, 3) float   world positions, metres (:meth:`FaceModel.landmarks`).
    camera : Camera
    depth : (H, W) float32, optional   the rendered depth pass (metres, ``inf`` on the
        background). With it a point is visible only where the surface drawn within
        ``reach`` pixels of its (rounded) pixel lies within ``tolerance`` metres of the
        point; without it, visibility means inside the image and in front of the camera.
        The reach lets points on steep surfaces count (the jaw line lies on the face's
        outline, where depth changes by millimetres from one pixel to the next), while a
        point behind the head, centimetres behind the drawn surface, still does not.

    Returns
    -------
    xy : (L, 2) float64   pixel coordinates, centres at integers (:meth:`Camera.project`).
    visible : (L,) bool
    """
    pts = np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"project_landmarks: points must be (L, 3), got {pts.shape}")
    xy, z = camera.project(pts)
    inside = (
        (z > 0)
        & (xy[:, 0] >= -0.5)
        & (xy[:, 0] < camera.width - 0.5)
        & (xy[:, 1] >= -0.5)
        & (xy[:, 1] < camera.height - 0.5)
    )
    if depth is None:
        return xy, inside
    depth = np.asarray(depth)
    if depth.shape != (camera.height, camera.width):
        raise InputError(f"project_landmarks: depth must be {(camera.height, camera.width)}, got {depth.shape}")
    col, row = np.rint(xy[:, 0]).astype(int), np.rint(xy[:, 1]).astype(int)
    near = np.zeros(len(pts), bool)
    for dr in range(-reach, reach + 1):
        for dc in range(-reach, reach + 1):
            r = np.clip(row + dr, 0, camera.height - 1)
            c = np.clip(col + dc, 0, camera.width - 1)
            near |= np.abs(depth[r, c] - z) < tolerance
    return xy, inside & near


SUPPORT_SPACING = 0.022
"""Grid spacing (metres) of the support points added to the 68 landmarks."""


def support_points(model, spacing: float = SUPPORT_SPACING, clearance: float = 0.012) -> np.ndarray:
    """Base-mesh vertex indices of extra feature points covering the front of the head.

    The 68 landmarks (:mod:`eri3d.faces.landmarks`) stop at the brows and the jaw; without points
    on the forehead, scalp, temples and neck, the warps of A and A' stretch the same
    triangles differently there and misalign a region that did not move. These are the
    front-facing skin vertices nearest a square grid (``spacing`` metres) in the
    canonical head's frontal projection, at least ``clearance`` metres from every landmark.
    Like the landmarks, they are vertex indices, so they follow identities and expressions.
    """
    lv = model.level(0)
    p = model.canonical_positions(0)[lv.topology.weld]
    n = vertex_normals(model.canonical_positions(0), lv.topology.weld[lv.topology.faces])[lv.topology.weld]
    ok = (lv.part == 0) & (n[:, 2] > 0.35)
    landmarks = p[model.landmark_indices, :2]
    lo, hi = p[ok, :2].min(axis=0), p[ok, :2].max(axis=0)
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], spacing), np.arange(lo[1], hi[1], spacing))
    grid = np.c_[gx.ravel(), gy.ravel()] + spacing / 2
    cand = np.flatnonzero(ok)
    d = np.linalg.norm(p[cand, None, :2] - grid[None], axis=2)
    pick = cand[np.argmin(d, axis=0)]
    close = d.min(axis=0) < spacing / 3
    far = np.linalg.norm(p[pick, None, :2] - landmarks[None], axis=2).min(axis=1) > clearance
    return np.unique(pick[close & far])
