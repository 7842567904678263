"""iBUG-68 landmarks of a user's mesh found automatically: a render, a 2D detector, a lift.

:func:`detect_mesh_landmarks` renders the mesh from the front with the package's renderer
(:func:`eri3d.render.framing_camera`: the whole mesh's bounding box, seen from its +Z
side, so any units work; the face must look along +Z with +Y up, as the rest of
:mod:`eri3d.meshes` assumes), lit by :data:`eri3d.render.DEFAULT_LIGHTS` over its own
texture or vertex colours (a mesh without colour is white), finds the 68 iBUG points on
the render with MediaPipe's FaceLandmarker (:mod:`eri3d.io.detect`, the optional extra
``eri3d[landmarks]``), and lifts every 2D point onto the surface: the triangle and
barycentrics seen at the nearest pixel centre (the renderer's ``face_id`` and ``bary``
passes), interpolated on the mesh's own vertices, so the 3D point is in the mesh's frame
and units.

Not every detected point lifts to the point it names. A point on an occluding contour
of the 2D image -- the jaw line (iBUG 0-16, the face's outline seen from the front) and
the inner lip line of a closed mouth (60-67, where the lips meet) -- is the image of a
curve that slides over the surface as the view changes, and its pixel shows whatever
surface lies in front: the cheek, the neck, the outer lip. Those points are dropped
(:data:`CONTOUR_POINTS`), as is any other point whose pixel is off the mesh, next to the
background, or sees the surface at a grazing angle (:data:`MIN_FACING`). What was
measured for each group is in ``scripts/bench/bench_autolandmarks.py``'s output (README, User
meshes); the kept points are what :func:`~eri3d.meshes.register.landmark_pairs` takes
as a dict ``{iBUG name: (x, y, z)}``.

With several ``yaws`` the mesh is rendered from each, and a landmark kept in more than
one view is the per-coordinate median of its lifts.

**The model side.** MediaPipe's points are not defined as the face model's landmark
vertices (its brow points follow the brow's upper edge, its eyelid points sit off the
model's lid-margin rule), so pairing them with those vertices puts a fixed, per-point
offset into every registration. :func:`model_landmarks` detects the points the same way
(this function, its default settings) on the model's own template head, and
``register_to_model(..., model_landmarks=model_landmarks(model).points)`` pairs each user
point with "where the detector puts that point on the model" instead, so the definition
offsets cancel; only points kept on both sides are paired. ``eri3d map3d`` and ``animate
--from-photo`` with ``--landmarks auto`` do this (the measurements are in the README,
User meshes), and write the model side into ``landmarks_auto.json``
(:data:`eri3d.io.pointfiles.MODEL_SIDE_KEY`) so that the file passed back pairs the same way.
The model side is computed once per process (one render and detection, with the installed
detector and renderer, as the user's side is) rather than shipped as a file, which a
detector update would silently put out of step with the user's side.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..core.points import IBUG68_NAMES
from ..errors import InputError
from ..geometry.camera import Camera
from ..geometry.mesh import TexturedMesh
from ..io.pointfiles import MODEL_SIDE_KEY
from ..render.scene import DEFAULT_AMBIENT, DEFAULT_LIGHTS, Scene, framing_camera

__all__ = [
    "CONTOUR_POINTS",
    "MIN_FACING",
    "MeshLandmarks",
    "detect_mesh_landmarks",
    "model_landmarks",
    "NoFaceFoundError",
]

CONTOUR_POINTS: dict[int, str] = {
    **{i: "jaw contour" for i in range(0, 17)},
    **{i: "inner lip contour" for i in range(60, 68)},
}
"""iBUG indices (0-based) that are occluding contours in a frontal render, and are never
lifted: the jaw line and the inner lip line (see the module docstring)."""

MIN_FACING = 0.25
"""Smallest cosine between the surface normal at a lifted point and the direction to the
camera (75.5 degrees); a more grazing point is on its way to a silhouette and dropped."""

EDGE_PX = 2
"""A point with a background pixel within this many pixels (Chebyshev) is on the mesh's
outline and dropped."""


MODEL_SIDE_NOTE = (
    "the points above pair with these: the same detection on the face model's template "
    "(eri3d.meshes.autolandmarks.model_landmarks, model frame, metres); delete this entry if you move the "
    "points above onto the true iBUG-68 positions"
)


class NoFaceFoundError(InputError):
    """The detector found no face on the renders of a mesh."""


@dataclass(frozen=True, eq=False)
class MeshLandmarks:
    """Landmarks found on a mesh (:func:`detect_mesh_landmarks`).

    Attributes
    ----------
    points : (68, 3) float64
        Lifted points in the mesh's frame and units, iBUG-68 order; NaN where dropped.
    kept : (68,) bool
        Which points are used.
    reasons : tuple of 68 str
        ``""`` for a kept point, else why it was dropped.
    xy : (68, 2) float64
        The detected points on the first (front) render, pixels (centres at integers).
    image : (S, S, 3) float32
        That render, linear light.
    camera : Camera
        Its camera.
    views : int
        Number of renders a face was found on.
    """

    points: np.ndarray
    kept: np.ndarray
    reasons: tuple[str, ...]
    xy: np.ndarray
    image: np.ndarray
    camera: Camera
    views: int = 1

    @property
    def landmarks(self) -> dict[str, tuple[float, float, float]]:
        """``{iBUG name: (x, y, z)}`` of the kept points, for
        :func:`~eri3d.meshes.register.landmark_pairs`."""
        return {IBUG68_NAMES[i]: tuple(float(c) for c in self.points[i]) for i in np.flatnonzero(self.kept)}

    def to_json(self, model_side: MeshLandmarks | None = None) -> str:
        """The kept points as :func:`eri3d.io.pointfiles.load_mesh_landmarks` reads them
        (``{"landmarks": {name: [x, y, z]}}``), with the dropped names and reasons; with
        ``model_side`` (:func:`model_landmarks`) also the model-side points they pair with
        (:data:`eri3d.io.pointfiles.MODEL_SIDE_KEY`, read by
        :func:`eri3d.io.pointfiles.load_model_side`)."""
        doc = {
            "landmarks": {k: list(v) for k, v in self.landmarks.items()},
            "dropped": {IBUG68_NAMES[i]: self.reasons[i] for i in np.flatnonzero(~self.kept)},
            "detector": "MediaPipe FaceLandmarker on a render (eri3d.meshes.autolandmarks)",
        }
        if model_side is not None:
            points = {k: list(v) for k, v in model_side.landmarks.items()}
            doc[MODEL_SIDE_KEY] = {"note": MODEL_SIDE_NOTE, "points": points}
        return json.dumps(doc, indent=2) + "\n"

    def picture(self, radius: int | None = None) -> np.ndarray:
        """The front render, display-encoded (sRGB, (S, S, 3) float32 in [0, 1]), with the 68
        detected points drawn: kept points as green discs, dropped ones as red rings."""
        from skimage.draw import disk

        from ..core.color import linear_to_srgb

        out = linear_to_srgb(np.clip(self.image, 0.0, 1.0)).astype(np.float32)
        h, w = out.shape[:2]
        r = radius or max(2, round(w / 256))
        for (x, y), ok in zip(self.xy, self.kept):
            centre = (y, x)
            if ok:
                rr, cc = disk(centre, r + 0.5, shape=(h, w))
                out[rr, cc] = (0.1, 0.95, 0.2)
            else:
                ring = np.zeros((h, w), bool)
                ring[disk(centre, r + 1.5, shape=(h, w))] = True
                ring[disk(centre, r, shape=(h, w))] = False
                out[ring] = (1.0, 0.15, 0.1)
        return out


def _lift(res, xy: np.ndarray, mesh: TexturedMesh, eye: np.ndarray):
    """(68, 3) surface points at the pixels nearest ``xy`` and why each fails ("" = ok)."""
    h, w = res.face_id.shape
    col, row = np.rint(xy[:, 0]).astype(int), np.rint(xy[:, 1]).astype(int)
    points = np.full((len(xy), 3), np.nan)
    reasons = []
    v, f = mesh.vertices, mesh.faces
    for k in range(len(xy)):
        i, j = row[k], col[k]
        if not (0 <= i < h and 0 <= j < w) or res.face_id[i, j] < 0:
            reasons.append("off the mesh")
            continue
        window = res.face_id[max(i - EDGE_PX, 0) : i + EDGE_PX + 1, max(j - EDGE_PX, 0) : j + EDGE_PX + 1]
        if (window < 0).any() or window.shape != (2 * EDGE_PX + 1,) * 2:
            reasons.append("on the outline")
            continue
        tri = f[res.face_id[i, j]]
        p = res.bary[i, j].astype(np.float64) @ v[tri]
        n = np.cross(v[tri[1]] - v[tri[0]], v[tri[2]] - v[tri[0]])
        to_eye = eye - p
        facing = float(n @ to_eye) / max(np.linalg.norm(n) * np.linalg.norm(to_eye), 1e-300)
        if facing < MIN_FACING:
            reasons.append("grazing")
            continue
        points[k] = p
        reasons.append("")
    return points, reasons


def detect_mesh_landmarks(
    mesh: TexturedMesh,
    *,
    size: int = 512,
    yaws=(0.0,),
    lit: bool = True,
    renderer=None,
    name: str = "mesh",
) -> MeshLandmarks:
    """Find the iBUG-68 landmarks of a head mesh (see the module docstring).

    Parameters
    ----------
    mesh : TexturedMesh
        The user's mesh in its own frame and units (e.g. :attr:`UserMesh.mesh`, whose
        texture holds the file's texture or vertex colours), +Y up, the face looking +Z.
    size : int
        Render size in pixels (square; at least 128).
    yaws : sequence of float
        Views, degrees about +Y (0: from +Z); the first is the one drawn and whose
        ``xy`` are kept.
    lit : bool
        ``True``: :data:`~eri3d.render.DEFAULT_LIGHTS` and ambient over the colour;
        ``False``: the colour alone (ambient 1, no lights).
    renderer : Renderer, optional
        Default :func:`eri3d.render.shared_renderer`.
    name : str
        The mesh's name in error messages (e.g. its file).

    Returns
    -------
    MeshLandmarks

    Raises
    ------
    NoFaceFoundError
        No face on the front render (the message names the mesh and the assumptions to
        check), or fewer than :data:`~eri3d.meshes.register.MIN_LANDMARKS` points kept.
    LandmarksUnavailableError
        Without the ``eri3d[landmarks]`` extra.
    """
    from ..io.detect import FaceLandmarker
    from ..render.renderer import shared_renderer
    from .register import MIN_LANDMARKS

    if not isinstance(mesh, TexturedMesh):
        raise InputError(f"mesh: expected a TexturedMesh (eri3d.meshes.prepare_user_mesh), got {type(mesh).__name__}")
    if not isinstance(size, (int, np.integer)) or size < 128:
        raise InputError(f"size: {size!r}; expected an integer of at least 128 pixels")
    yaws = [float(y) for y in yaws]
    if not yaws or not all(np.isfinite(yaws)) or any(abs(y) >= 90 for y in yaws):
        raise InputError(f"yaws: {yaws!r}; expected one or more angles in (-90, 90) degrees")
    renderer = renderer or shared_renderer(size, size)
    lifts, first = [], None
    with FaceLandmarker() as detector:
        for yaw in yaws:
            camera = framing_camera(mesh.vertices, int(size), yaw_deg=yaw)
            scene = Scene(camera, DEFAULT_LIGHTS, DEFAULT_AMBIENT) if lit else Scene(camera, (), (1.0, 1.0, 1.0))
            res = scene.render(renderer, mesh, supersample=3, passes=("face_id", "bary"))
            found = detector.detect(res.color, name=name)
            if found is None:
                if first is None:
                    raise NoFaceFoundError(_no_face_message(name, mesh))
                continue
            xy = found.points.xy
            points, reasons = _lift(res, xy, mesh, camera.pose[:3, 3])
            for i, why in CONTOUR_POINTS.items():
                points[i], reasons[i] = np.nan, why
            lifts.append((points, reasons))
            if first is None:
                first = (xy, res.color, camera)
    stack = np.stack([p for p, _ in lifts])
    good = np.isfinite(stack).all(axis=2)
    kept = good.any(axis=0)
    points = np.full((68, 3), np.nan)
    for i in np.flatnonzero(kept):
        points[i] = np.median(stack[good[:, i], i], axis=0)
    reasons = tuple("" if kept[i] else lifts[0][1][i] or "not kept in any view" for i in range(68))
    if kept.sum() < MIN_LANDMARKS:
        raise NoFaceFoundError(
            f"{name}: a face was found on its render but only {int(kept.sum())} of its landmarks lie on the mesh "
            f"(at least {MIN_LANDMARKS} needed); give --landmarks as a file instead"
        )
    xy, image, camera = first
    return MeshLandmarks(points, kept, reasons, xy, image, camera, len(lifts))


def _no_face_message(name: str, mesh: TexturedMesh) -> str:
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    extent = hi - lo
    return (
        f"{name}: no face was detected on a front render of the mesh (bounding box {np.round(extent, 3).tolist()} "
        "in its units). The render looks along -Z at the whole mesh: check that the face looks along +Z with "
        "+Y up, that the mesh is one head rather than a scene or a full body, and that it has its colour "
        "(texture or vertex colours) or at least its shape; or give --landmarks as a file"
    )


MODEL_SIDE_LEVEL = 2
"""Subdivision level of the template rendered by :func:`model_landmarks`."""
MODEL_SIDE_TEXTURE = 512
"""Texels of its albedo (:func:`eri3d.faces.albedo.skin_albedo`, the identity's tone, seed 1,
as :func:`eri3d.validate.user_meshes.original_head` paints the built-in heads)."""

_MODEL_SIDE: dict = {}


def model_landmarks(model, template: str = "default", *, renderer=None) -> MeshLandmarks:
    """Where the detector puts the 68 points on the face model itself: the model side of
    automatic landmarks (see the module docstring).

    ``template``'s neutral head (level :data:`MODEL_SIDE_LEVEL`, its albedo of
    :data:`MODEL_SIDE_TEXTURE` texels; ``"default"`` has the ``"medium"`` tone) is
    rendered and lifted by :func:`detect_mesh_landmarks` with its default settings, so
    its ``points`` ((68, 3) float64, model frame, metres, NaN where dropped) are defined
    as a user's mesh's are. Computed once per process and (model, template): a render and
    a detection, deterministic for one model, renderer and detector version.
    """
    from ..faces.albedo import skin_albedo
    from ..faces.presets import IDENTITIES

    key = (id(model), template)
    hit = _MODEL_SIDE.get(key)
    if hit is not None and hit[0] is model:
        return hit[1]
    tone = model.identity_tone(template) if template in IDENTITIES else "medium"
    albedo = skin_albedo(tone, seed=1, size=MODEL_SIDE_TEXTURE, model=model)
    head = model.mesh(template, "neutral", subdivisions=MODEL_SIDE_LEVEL, albedo=albedo)
    found = detect_mesh_landmarks(head, renderer=renderer, name=f"the face model's {template!r} head")
    _MODEL_SIDE[key] = (model, found)
    return found
