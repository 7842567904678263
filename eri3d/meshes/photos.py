"""Two photos of one person as the expression source: the paper's Steps 1-5 with the face
model's surface as the common frame (Section 6 for real images in texture space).

**Step 1, feature points.** MediaPipe's 478 face-mesh points (:mod:`eri3d.io.detect`, the
``eri3d[landmarks]`` extra) on A and A'. Their model side, :func:`model_photo_points`, is
where the same detector puts them on a front render of the model's template, lifted onto
its surface (triangle, barycentrics): one correspondence for every identity and expression,
since they all share one topology (detector offsets cancel).

**The fit** (:func:`fit_photo_pair`). A's camera and identity: for every built-in identity,
a perspective camera of ``yfov_deg`` (focal length ``H / (2 tan(yfov / 2))``, principal
point at the image centre) posed by OpenCV's ``solvePnP`` on the points, started from the
rotation of a 3D similarity onto MediaPipe's points with their depth (``x``, ``y`` pixels,
``z`` times the width: MediaPipe's relative depth); the identity whose points reproject
best wins; or, given a mesh of A (``neutral``: the model registered to it,
:func:`neutral_from_mesh`), A's own shape. A''s expression (``driver``): by default
MediaPipe's 52 blendshape scores of A' referenced to A's
(:func:`eri3d.faces.driver.weights_from_scores` with ``neutral``: the pair's own neutral,
nothing learned), or the shipped calibration of the scores, or a
bounded Gauss-Newton fit of the weights to Step 2's point motion; then A''s camera is
re-posed on A's model points moved by that motion (the head may move between the photos).

**Steps 2-4 in UV** (:func:`photo_ratio`). Each photo is projected into the model's UV
layout through its fitted mesh (A: neutral, A': the fitted expression, both without
wrinkles) and camera (:func:`eri3d.texture.project.project_to_uv`: backward lookup, depth
test against the fitted mesh's own depth render), inside the hull of its detected points:
texel (u, v) is the same surface point in both, which is Step 3's alignment (optionally
refined by dense optical flow in UV, :func:`align_in_uv`; off by default: on renders with
known truth it lowered the expression region's PSNR, ``scripts/studies/photo_pair_study.py``).
R = A'(u, v) / A(u, v) (channel sums: the lights of a photo pair are one colour, Section
3.1) where both photos see the skin texel, then the Section 4 filter island by island
(:func:`eri3d.texture.filtering.filter_texture_ratio`).

**Geometry** (``geometry``): ``"model"`` (the default: B gets the fitted weights' smooth
expression, and R is divided by the fitted meshes' own Lambert ratio under ``scene``'s
lights, which that geometry already shows: what remains is the detail the model lacks)
or ``"none"`` (B keeps its neutral shape and R carries the whole shading change). The
first assumes the photos were lit like ``scene``; renders whose lights are known satisfy
it, real photos only roughly. On renders with known truth the first scored higher in the
expression's region (``scripts/studies/photo_pair_study.py``).

Step 5 (B' = R B) is :func:`eri3d.texture.mapping.apply_texture_ratio` in the model's UV
(built-in B) or, for a user's mesh, the ratio carried through the model's registration
(:func:`eri3d.meshes.transfer.map_to_user_mesh` with ``ratio=``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import FitError, InputError
from ..faces.model import FaceModel
from ..faces.presets import IDENTITIES
from ..geometry.camera import Camera
from ..geometry.mesh import TexturedMesh
from ..render.scene import Scene
from ..texture.bake import TextureRatio, bake_ratio, ratio_of
from ..texture.filtering import filter_texture_ratio
from ..texture.gutters import island_map
from ..texture.project import Projection, View, project_to_uv
from ..texture.rasterize import UVMap
from .register import similarity_from_points

__all__ = [
    "PHOTO_YFOV_DEG",
    "ModelPoints",
    "PhotoFit",
    "PhotoPairFit",
    "PhotoRatio",
    "model_photo_points",
    "fit_photo_pair",
    "neutral_from_mesh",
    "MESH_IDENTITY",
    "photo_ratio",
    "posed_camera",
    "PhotoMappingResult",
    "map_photo_expression",
    "map_photo_pair",
]

PHOTO_YFOV_DEG = 20.0
"""Default vertical field of view (degrees) assumed for a photo: the project's own
:func:`eri3d.render.front_camera` (a portrait lens, about 70 mm on full frame)."""
MODEL_SIDE_SIZE = 512
"""Pixels of the template render the model side of the points is detected on."""
EDGE_PX = 2
"""A model-side point this close (pixels) to the template's outline is dropped: its lift
onto the surface is unstable (the jaw contour)."""
WEIGHT_RIDGE = 50.0
"""Ridge on the expression weights (pixels^2 per unit weight^2): keeps blendshapes the
points cannot see (tongue, cheek puff) at 0."""
DRIVERS = ("neutral", "calibrated", "points")
"""How A''s weights are found (:func:`fit_photo_pair`)."""
UNSEEN_BLENDSHAPES = ("eyeLook", "cheekPuff", "tongue")
"""Blendshapes the fit leaves at 0: the skin points cannot see the eyeballs turn, and a
puffed cheek or the tongue move no detected point reliably."""
FIT_ITERATIONS = 4
"""Pose / weights alternations of the expression fit."""
MESH_IDENTITY = "A's mesh"
""":attr:`PhotoPairFit.identity` when A's own mesh gave the shape (``neutral``)."""
MAX_POINT_RMS = 0.04
"""A fit whose points reproject with an RMS above this fraction of the face's size (the
points' bounding-box diagonal) is refused: the photo is not the face the points say."""


@dataclass(frozen=True, eq=False)
class ModelPoints:
    """The model side of the 478 points: ``face`` (K,) triangle of the model's level
    ``subdivisions``, ``bary`` (K, 3), ``kept`` (478,) bool (which detector points have a
    model side: not on the outline, on the skin), ``index`` (K,) the kept points' detector
    indices."""

    face: np.ndarray
    bary: np.ndarray
    kept: np.ndarray
    index: np.ndarray
    subdivisions: int

    def on(self, mesh: TexturedMesh) -> np.ndarray:
        """(K, 3) positions of the points on ``mesh`` (any mesh of the model at this level)."""
        return np.einsum("kc,kcd->kd", self.bary, mesh.vertices[mesh.faces[self.face]])


_MODEL_POINTS: dict = {}


def model_photo_points(model: FaceModel, *, subdivisions: int = 2, renderer=None) -> ModelPoints:
    """Where MediaPipe puts its 478 points on the model (module docstring); cached per
    process and (model, level)."""
    from ..faces.albedo import skin_albedo
    from ..io.detect import FaceLandmarker
    from ..render.renderer import shared_renderer
    from ..render.scene import default_scene

    key = (id(model), subdivisions)
    hit = _MODEL_POINTS.get(key)
    if hit is not None and hit[0] is model:
        return hit[1]
    albedo = skin_albedo("medium", seed=1, size=512, model=model)
    head = model.mesh("default", "neutral", subdivisions=subdivisions, albedo=albedo, wrinkles=False)
    scene = default_scene(MODEL_SIDE_SIZE)
    renderer = renderer or shared_renderer(MODEL_SIDE_SIZE, MODEL_SIDE_SIZE)
    res = scene.render(renderer, head, supersample=3, passes=("face_id", "bary"))
    with FaceLandmarker() as detector:
        found = detector.detect(res.color, name="the face model's template")
    if found is None:
        raise FitError("the face model's template: no face detected on its own render (detector or model broken)")
    xy = found.mesh[:, :2]
    h, w = res.face_id.shape
    col, row = np.rint(xy[:, 0]).astype(int), np.rint(xy[:, 1]).astype(int)
    skin_vertex = model.level(subdivisions).part == 0
    kept = np.zeros(len(xy), bool)
    for k in range(len(xy)):
        i, j = row[k], col[k]
        if not (EDGE_PX <= i < h - EDGE_PX and EDGE_PX <= j < w - EDGE_PX):
            continue
        window = res.face_id[i - EDGE_PX : i + EDGE_PX + 1, j - EDGE_PX : j + EDGE_PX + 1]
        kept[k] = (window >= 0).all() and skin_vertex[head.faces[res.face_id[i, j]]].all()
    face = res.face_id[row[kept], col[kept]].astype(np.int64)
    bary = res.bary[row[kept], col[kept]].astype(np.float64)
    bary /= bary.sum(axis=1, keepdims=True)
    points = ModelPoints(face, bary, kept, np.flatnonzero(kept), subdivisions)
    _MODEL_POINTS[key] = (model, points)
    return points


def _intrinsics(width: int, height: int, yfov_deg: float) -> np.ndarray:
    f = height / (2.0 * np.tan(np.deg2rad(yfov_deg) / 2.0))
    return np.array([[f, 0.0, width / 2.0 - 0.5], [0.0, f, height / 2.0 - 0.5], [0.0, 0.0, 1.0]])


_CV_TO_GL = np.diag([1.0, -1.0, -1.0])


def posed_camera(rvec, tvec, width: int, height: int, yfov_deg: float) -> Camera:
    """The :class:`Camera` (OpenGL pose, this package's pixel convention) of an OpenCV pose
    ``x_cv = R(rvec) X + tvec`` with :func:`_intrinsics`' focal length and centre."""
    from scipy.spatial.transform import Rotation

    view = np.eye(4)
    view[:3, :3] = _CV_TO_GL @ Rotation.from_rotvec(np.ravel(rvec)).as_matrix()
    view[:3, 3] = _CV_TO_GL @ np.ravel(tvec)
    return Camera(int(width), int(height), pose=np.linalg.inv(view), yfov=np.deg2rad(yfov_deg), znear=0.01, zfar=100.0)


def _cv_pose(camera: Camera):
    from scipy.spatial.transform import Rotation

    view = camera.view_matrix()
    r = _CV_TO_GL @ view[:3, :3]
    return Rotation.from_matrix(r).as_rotvec(), _CV_TO_GL @ view[:3, 3]


def _solve_pose(points3d, xy, depth_xyz, width, height, yfov_deg, guess=None):
    """OpenCV rvec, tvec, RMS px of a camera seeing ``points3d`` (K, 3) at ``xy`` (K, 2);
    started from ``guess`` or from a 3D similarity onto ``depth_xyz`` (K, 3)."""
    import cv2

    k = _intrinsics(width, height, yfov_deg)
    if guess is None:
        # MediaPipe's (x, y, z W) in cv camera axes (x right, y down, z away) is a scaled
        # orthographic copy of the face: its rotation starts the perspective solve
        sim = similarity_from_points(points3d, depth_xyz)
        rvec = cv2.Rodrigues(sim.rotation)[0]
        centre = points3d.mean(axis=0)
        distance = k[0, 0] / sim.scale
        c2 = xy.mean(axis=0)
        ray = np.array([(c2[0] - k[0, 2]) / k[0, 0], (c2[1] - k[1, 2]) / k[1, 1], 1.0])
        tvec = ray * distance - sim.rotation @ centre
    else:
        rvec, tvec = guess
    ok, rvec, tvec = cv2.solvePnP(
        points3d.astype(np.float64),
        xy.astype(np.float64),
        k,
        None,
        rvec=np.asarray(rvec, np.float64).reshape(3, 1),
        tvec=np.asarray(tvec, np.float64).reshape(3, 1),
        useExtrinsicGuess=True,
        flags=cv2.SOLVEPNP_ITERATIVE,
    )
    proj = cv2.projectPoints(points3d.astype(np.float64), rvec, tvec, k, None)[0].reshape(-1, 2)
    rms = float(np.sqrt(np.mean(np.sum((proj - xy) ** 2, axis=1))))
    return rvec.ravel(), tvec.ravel(), rms


@dataclass(frozen=True, eq=False)
class PhotoFit:
    """The model fitted to one photo: ``camera`` (model frame, metres), ``weights`` (ARKit
    weights; ``{}`` for A), ``mesh`` the fitted surface without wrinkles, ``rms_px`` the
    points' reprojection RMS (pixels), ``points_xy`` (478, 2) the detected points (px)."""

    camera: Camera
    weights: dict
    mesh: TexturedMesh
    rms_px: float
    points_xy: np.ndarray


@dataclass(frozen=True, eq=False)
class PhotoPairFit:
    """A's and A''s fits, the ``identity`` chosen and each identity's RMS (``identity_rms``, px)."""

    a: PhotoFit
    a_prime: PhotoFit
    identity: str
    identity_rms: dict
    points: ModelPoints


def _depth_points(mesh478: np.ndarray, width: int) -> np.ndarray:
    """MediaPipe's (x, y, z) in pixels: z (relative, the scale of x / W) times the width."""
    return np.c_[mesh478[:, 0], mesh478[:, 1], mesh478[:, 2] * width]


def _blendshape_points(model: FaceModel, identity: str, points: ModelPoints) -> tuple[list, np.ndarray]:
    """The blendshapes' displacements (B, K, 3) at the points (unit weight, linear in w)."""
    lv = model.level(points.subdivisions)
    pm, weld, faces = lv.topology.position_matrix, lv.topology.weld, lv.topology.faces
    corners = weld[faces[points.face]]  # (K, 3) welded vertices
    names = [n for n in model.blendshape_names if not n.startswith(UNSEEN_BLENDSHAPES)]
    out = np.empty((len(names), len(points.face), 3))
    for j, name in enumerate(names):
        d = pm @ model.expression_delta({name: 1.0})
        out[j] = np.einsum("kc,kcd->kd", points.bary, d[corners])
    return names, out


def _project_jac(camera: Camera, x: np.ndarray):
    """Pixels (K, 2) of world points and the projection's Jacobians (K, 2, 3)."""
    view = camera.view_matrix()
    r = view[:3, :3]
    xc = x @ r.T + view[:3, 3]
    f = camera.height / (2.0 * np.tan(camera.yfov / 2.0))
    z = -xc[:, 2]
    u = camera.width / 2.0 - 0.5 + f * xc[:, 0] / z
    v = camera.height / 2.0 - 0.5 - f * xc[:, 1] / z
    j = np.zeros((len(x), 2, 3))
    j[:, 0, 0] = f / z
    j[:, 0, 2] = f * xc[:, 0] / z**2
    j[:, 1, 1] = -f / z
    j[:, 1, 2] = -f * xc[:, 1] / z**2
    return np.c_[u, v], j @ r


def fit_photo_pair(
    model: FaceModel,
    detection_a,
    detection_a_prime,
    size: tuple[int, int],
    *,
    identity: str | None = None,
    yfov_deg: float = PHOTO_YFOV_DEG,
    subdivisions: int = 2,
    points: ModelPoints | None = None,
    names=("A", "A'"),
    driver: str = "neutral",
    neutral: TexturedMesh | None = None,
) -> PhotoPairFit:
    """Fit the model to photos A and A' (module docstring).

    Parameters
    ----------
    detection_a, detection_a_prime : :class:`eri3d.io.detect.FaceDetection`
    size : (width, height) of both photos, pixels.
    identity : a built-in identity to use instead of choosing the best.
    neutral : A's own shape on the model's topology at ``subdivisions`` (model frame,
        metres: the model fitted to a mesh of A, :func:`neutral_from_mesh`), used instead
        of a built-in identity; the fit's ``identity`` is then :data:`MESH_IDENTITY`.
    yfov_deg : the photos' vertical field of view, degrees.
    driver : {"neutral", "calibrated", "points"}
        A''s weights: MediaPipe's blendshape scores of A' referenced to A's
        (:func:`eri3d.faces.driver.weights_from_scores` with ``neutral``, the default),
        the shipped calibration of the scores, or fitted to the points' motion
        (:func:`_fit_weights`). Which is closer is measured in
        ``scripts/studies/photo_pair_study.py``.

    Raises
    ------
    FitError
        No identity reproduces A's points within :data:`MAX_POINT_RMS` of the face's size.
    """
    if driver not in DRIVERS:
        raise InputError(f"driver: {driver!r}; expected one of {', '.join(DRIVERS)}")
    width, height = size
    points = points or model_photo_points(model, subdivisions=subdivisions)
    sel = points.index
    xy_a, xy_p = detection_a.mesh[sel, :2], detection_a_prime.mesh[sel, :2]
    depth_a = _depth_points(detection_a.mesh, width)[sel]
    face_size = float(np.linalg.norm(np.ptp(xy_a, axis=0)))
    if neutral is not None and identity is not None:
        raise InputError("identity: not with neutral (A's own mesh is the identity)")
    if neutral is not None:
        shapes = {MESH_IDENTITY: neutral}
    else:
        candidates = [identity] if identity is not None else ["default", *IDENTITIES]
        shapes = {i: model.mesh(i, "neutral", subdivisions=subdivisions, wrinkles=False) for i in candidates}
    rms, poses = {}, {}
    for ident, shape in shapes.items():
        r, t, e = _solve_pose(points.on(shape), xy_a, depth_a, width, height, yfov_deg)
        rms[ident], poses[ident] = e, (r, t)
    best = min(rms, key=rms.get)
    if rms[best] > MAX_POINT_RMS * face_size:
        raise FitError(
            f"{names[0]}: the face model's points reproject {rms[best]:.1f} px RMS from the detected ones "
            f"(face {face_size:.0f} px across; at most {MAX_POINT_RMS:.0%} accepted): not a face the model can fit"
        )
    mesh_a = shapes[best]
    cam_a = posed_camera(*poses[best], width, height, yfov_deg)
    fit_a = PhotoFit(cam_a, {}, mesh_a, rms[best], detection_a.mesh[:, :2])

    x0 = points.on(mesh_a)
    # Step 2's difference vector: A's model points as A's camera sees them, moved by the
    # detected motion A -> A' (the detector's and the identity's offsets cancel)
    target = _project_jac(cam_a, x0)[0] + (xy_p - xy_a)
    bnames, basis = _blendshape_points(model, best, points)
    pose = poses[best]
    if driver == "points":
        w = _fit_weights(basis, x0, target, pose, (width, height), yfov_deg)
    else:
        from ..faces.driver import load_driver_calibration, weights_from_scores

        cal = load_driver_calibration(None, names=model.blendshape_names) if driver == "calibrated" else None
        neutral = detection_a.blendshapes if driver == "neutral" else None
        scores = weights_from_scores(
            detection_a_prime.blendshapes, model.blendshape_names, neutral=neutral, calibration=cal
        )
        w = np.array([scores.get(n, 0.0) for n in bnames])
    x = x0 + np.einsum("b,bkd->kd", w, basis)
    r, t, e = _solve_pose(x, target, None, width, height, yfov_deg, guess=pose)
    cam_p = posed_camera(r, t, width, height, yfov_deg)
    weights = {n: float(v) for n, v in zip(bnames, w) if v > 1e-3}
    mesh_p = _with_expression(model, mesh_a, weights, subdivisions) if weights else mesh_a
    return PhotoPairFit(fit_a, PhotoFit(cam_p, weights, mesh_p, e, detection_a_prime.mesh[:, :2]), best, rms, points)


def _with_expression(model: FaceModel, neutral: TexturedMesh, weights: dict, subdivisions: int) -> TexturedMesh:
    """``neutral`` (the model's topology) moved by the expression's smooth displacement:
    the model's ARKit targets add the same offsets to every identity."""
    from ..io.meshfiles import welded_normals

    base = model.mesh("default", "neutral", subdivisions=subdivisions, wrinkles=False)
    moved = model.mesh("default", weights, subdivisions=subdivisions, wrinkles=False)
    v = neutral.vertices + (moved.vertices - base.vertices)
    return TexturedMesh(v, neutral.faces, neutral.uv, welded_normals(v, neutral.faces))


def neutral_from_mesh(model: FaceModel, mesh, landmarks, *, subdivisions: int = 2, texture_size: int = 256, **options):
    """A's own shape for :func:`fit_photo_pair` from a mesh of A (any topology, units and
    frame; :class:`~eri3d.io.meshfiles.MeshData` or a prepared
    :class:`~eri3d.meshes.unwrap.UserMesh`) and its iBUG-68 ``landmarks``: the face model
    registered to it (:func:`eri3d.meshes.transfer.register_user_mesh`, ``options`` passed
    on), its fitted surface on the model's topology and UVs, model frame, metres. Returns
    ``(mesh, registration)``."""
    from ..io.meshfiles import welded_normals
    from .transfer import register_user_mesh
    from .unwrap import UserMesh, prepare_user_mesh

    user = mesh if isinstance(mesh, UserMesh) else prepare_user_mesh(mesh, texture_size)
    reg = register_user_mesh(model, user, landmarks, subdivisions=subdivisions, **options)
    template = model.mesh("default", "neutral", subdivisions=subdivisions, wrinkles=False)
    fitted = TexturedMesh(reg.fitted, template.faces, template.uv, welded_normals(reg.fitted, template.faces))
    return fitted, reg


def _fit_weights(basis, x0, target, pose, size, yfov_deg) -> np.ndarray:
    """Weights (B,) in [0, 1] whose points, re-posed, best reproduce ``target`` (K, 2) px:
    bounded Gauss-Newton (``lsq_linear``) with the ridge :data:`WEIGHT_RIDGE`, alternating
    with the camera's pose."""
    from scipy.optimize import lsq_linear

    width, height = size
    n = len(basis)
    w = np.zeros(n)
    for _ in range(FIT_ITERATIONS):
        x = x0 + np.einsum("b,bkd->kd", w, basis)
        r, t, _ = _solve_pose(x, target, None, width, height, yfov_deg, guess=pose)
        pose = (r, t)
        cam = posed_camera(r, t, width, height, yfov_deg)
        uv, jac = _project_jac(cam, x)
        a = np.einsum("kij,bkj->kib", jac, basis).reshape(-1, n)  # (2K, B)
        res = (target - uv).reshape(-1)
        lam = np.sqrt(WEIGHT_RIDGE)
        a_aug = np.vstack([a, lam * np.eye(n)])
        b_aug = np.r_[res, -lam * w]
        step = lsq_linear(a_aug, b_aug, bounds=(-w, 1.0 - w), method="bvls").x
        w = np.clip(w + step, 0.0, 1.0)
    return w


@dataclass(frozen=True, eq=False)
class PhotoRatio:
    """The photos in UV and their ratio: ``eri`` (filtered, in the model's UV layout),
    ``raw`` (before the filter), ``a`` / ``a_prime`` the projections, ``weight`` the
    Section 4 weight map (N, N) float32, ``model_ratio`` the fitted meshes' Lambert ratio
    divided out for ``geometry="model"`` (None for "none")."""

    eri: TextureRatio
    raw: TextureRatio
    a: Projection
    a_prime: Projection
    weight: np.ndarray
    model_ratio: TextureRatio | None


def face_hull(xy: np.ndarray, shape) -> np.ndarray:
    """(H, W) bool: the convex hull of the detected points ``xy`` (478, 2) px, the face
    MediaPipe outlines (forehead to chin, cheek to cheek)."""
    from scipy.spatial import ConvexHull
    from skimage.draw import polygon

    hull = xy[ConvexHull(xy).vertices]
    mask = np.zeros(shape, bool)
    rr, cc = polygon(hull[:, 1], hull[:, 0], shape)
    mask[rr, cc] = True
    return mask


def _view(renderer, fit: PhotoFit, photo: np.ndarray, face: np.ndarray) -> View:
    scene = Scene(fit.camera, lights=(), ambient=(1.0, 1.0, 1.0))
    res = scene.render(renderer, fit.mesh, passes=("depth",))
    rgb = np.repeat(photo[..., None], 3, axis=2) if photo.ndim == 2 else photo
    return View(fit.camera, rgb.astype(np.float32), res.depth, res.mask & face)


FLOW = {"pyr_scale": 0.5, "levels": 3, "winsize": 9, "iterations": 3, "poly_n": 5, "poly_sigma": 1.1, "flags": 0}
"""OpenCV Farneback settings of :func:`align_in_uv` (texels; a 9-texel window)."""


def align_in_uv(pa: Projection, pp: Projection) -> Projection:
    """A''s projection resampled onto A's by dense optical flow in UV (OpenCV's Farneback
    on the sRGB luma of both, gutters and unseen texels filled from their nearest seen
    one): Step 3's alignment refined where the fitted surfaces put one skin feature (a
    brow hair, a lip edge) at texels a little apart. Texels whose flowed source is not
    seen in A' are left unseen."""
    import cv2

    from ..core.color import linear_to_srgb
    from ..texture.gutters import fill_gutters

    def luma8(p: Projection) -> np.ndarray:
        y = fill_gutters(p.texture.mean(axis=-1), p.seen)
        return np.clip(np.rint(255 * linear_to_srgb(np.clip(y, 0.0, 1.0))), 0, 255).astype(np.uint8)

    if not pa.seen.any() or not pp.seen.any():
        return pp
    flow = cv2.calcOpticalFlowFarneback(luma8(pa), luma8(pp), None, **FLOW)
    h, w = pa.seen.shape
    gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    mx, my = gx + flow[..., 0], gy + flow[..., 1]
    texture = cv2.remap(fill_gutters(pp.texture, pp.seen), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    seen = cv2.remap(pp.seen.astype(np.float32), mx, my, cv2.INTER_LINEAR) > 0.999
    texture[~seen] = 0.0
    return Projection(texture.astype(np.float32), pp.weight, seen, pp.views)


def photo_ratio(
    model: FaceModel,
    photo_a: np.ndarray,
    photo_a_prime: np.ndarray,
    fit: PhotoPairFit,
    uvmap: UVMap,
    *,
    geometry: str = "model",
    scene: Scene | None = None,
    renderer=None,
    filtering: bool = True,
    flow: bool = False,
) -> PhotoRatio:
    """Steps 2-4 in the model's UV (module docstring).

    ``photo_a``, ``photo_a_prime``: (H, W[, 3]) float32 linear, the sizes of the fit's
    cameras; ``uvmap`` a UV raster of the model's level (:func:`eri3d.texture.rasterize.uv_rasterize`);
    ``scene``: the lights divided out for ``geometry="model"``; ``flow``: align A' to A
    in UV (:func:`align_in_uv`) before the ratio; ``filtering``: the Section 4 filter.
    """
    from ..render.renderer import shared_renderer

    if geometry not in ("none", "model"):
        raise InputError(f"geometry: {geometry!r}; expected 'none' or 'model' for photos")
    cam = fit.a.camera
    renderer = renderer or shared_renderer(cam.width, cam.height)
    shape = photo_a.shape[:2]
    pa = project_to_uv(uvmap, fit.a.mesh, [_view(renderer, fit.a, photo_a, face_hull(fit.a.points_xy, shape))])
    face_p = face_hull(fit.a_prime.points_xy, shape)
    pp = project_to_uv(uvmap, fit.a_prime.mesh, [_view(renderer, fit.a_prime, photo_a_prime, face_p)])
    if flow:
        pp = align_in_uv(pa, pp)
    size = uvmap.coverage.shape[0]
    _, part = model.texel_map(size)
    skin = pa.seen & pp.seen & (part == 0)
    raw = ratio_of(pp.texture.astype(np.float64), pa.texture.astype(np.float64), skin, "single")
    model_ratio = None
    eri = raw
    if filtering and raw.valid.any():
        eri, weight = filter_texture_ratio(raw, pa.texture.sum(-1), pp.texture.sum(-1), island_map(uvmap))
    else:
        weight = np.zeros(raw.valid.shape, np.float32)
    if geometry == "model":
        if scene is None:
            raise InputError("scene: geometry='model' needs the scene whose lights the fitted geometry is lit by")
        model_ratio = bake_ratio(fit.a.mesh, fit.a_prime.mesh, scene.lights, uvmap, ambient=scene.ambient)
        ok = eri.valid & model_ratio.valid
        detail = np.ones_like(eri.ratio)
        np.divide(eri.ratio, model_ratio.ratio, out=detail, where=ok)
        eri = TextureRatio(np.where(ok, detail, 1.0).astype(np.float32), ok, eri.mode)
    return PhotoRatio(eri, raw, pa, pp, weight, model_ratio)


@dataclass(frozen=True, eq=False)
class PhotoMappingResult:
    """What :func:`map_photo_expression` returns.

    ``eri`` the applied ERI (the model's UV for a built-in B, B's working atlas for a
    mesh); ``texture`` B's new texture (N, N, 3) float32 linear, gutters filled; ``mesh``
    B' with it, ``geometry_only`` B' with B's own texture (for a mesh B: B's frame and
    units); ``fit`` the photos' fit; ``ratio`` the photos in UV and their ratio (model
    UV); ``geometry`` ("none" or "model"), ``use``; ``user`` / ``registration`` /
    ``similarity`` B prepared and fitted (mesh B only, else None)."""

    eri: TextureRatio
    texture: np.ndarray
    mesh: TexturedMesh
    geometry_only: TexturedMesh
    fit: PhotoPairFit
    ratio: PhotoRatio
    geometry: str
    use: str
    user: object = None
    registration: object = None

    @property
    def unlit(self) -> bool:
        return self.use == "appearance"


def check_photo_pair(photo_a, photo_a_prime, names=("A", "A'")) -> None:
    """One-line InputError when the two photos differ in size (one camera took both)."""
    if photo_a.shape[:2] != photo_a_prime.shape[:2]:
        raise InputError(
            f"{names[1]}: {photo_a_prime.shape[1]}x{photo_a_prime.shape[0]} px, but {names[0]} is "
            f"{photo_a.shape[1]}x{photo_a.shape[0]}; a photo pair needs one camera and one framing (same size)"
        )


def detect_pair(photo_a, photo_a_prime, names=("A", "A'")):
    """MediaPipe's faces on both photos; InputError naming the photo that shows none."""
    from ..io.detect import FaceLandmarker

    found = []
    with FaceLandmarker() as detector:
        for image, name in zip((photo_a, photo_a_prime), names):
            face = detector.detect(image, name=name)
            if face is None:
                raise InputError(
                    f"{name}: no face detected; expected a photo of one face, roughly frontal and at least "
                    "~100 px across"
                )
            found.append(face)
    return found


def map_photo_expression(
    model: FaceModel,
    photo_a: np.ndarray,
    photo_a_prime: np.ndarray,
    target,
    scene: Scene,
    *,
    landmarks=None,
    detections=None,
    geometry: str = "model",
    use: str = "shaded",
    texture_size: int = 1024,
    subdivisions: int = 2,
    yfov_deg: float = PHOTO_YFOV_DEG,
    identity: str | None = None,
    names=("A", "A'"),
    flow: bool = False,
    driver: str = "neutral",
    neutral: TexturedMesh | None = None,
    **map_options,
) -> PhotoMappingResult:
    """Map the expression of photos A -> A' onto B (module docstring).

    Parameters
    ----------
    photo_a, photo_a_prime : (H, W[, 3]) float32 linear, one size
    target : str or MeshData or UserMesh
        A built-in identity, or B's mesh (then ``landmarks``: its iBUG-68 landmarks, as
        :func:`eri3d.meshes.map_to_user_mesh` takes them).
    scene : Scene
        The lights B is shown under and (``geometry="model"``) divided out of the ratio.
    detections : (FaceDetection, FaceDetection), optional
        A's and A''s, if already made (else detected here).
    geometry : {"none", "model"}, use : {"shaded", "appearance"}
    flow : align A' to A in UV by optical flow (:func:`align_in_uv`)
    driver : how A''s weights are found (:func:`fit_photo_pair`)
    neutral : A's own shape from a mesh of A (:func:`neutral_from_mesh`) instead of a
        built-in identity (:func:`fit_photo_pair`)
    map_options
        For a mesh B: passed to :func:`~eri3d.meshes.map_to_user_mesh` (frames,
        part_overrides, model_landmarks, ...).
    """
    from ..faces.albedo import skin_albedo
    from ..texture.bake import bake_irradiance
    from ..texture.gutters import fill_gutters
    from ..texture.mapping import apply_texture_ratio
    from ..texture.rasterize import uv_rasterize

    if use not in ("shaded", "appearance"):
        raise InputError(f"use: {use!r}; expected 'shaded' or 'appearance'")
    if geometry not in ("none", "model"):
        raise InputError(f"geometry: {geometry!r}; expected 'none' or 'model' for a photo pair")
    check_photo_pair(photo_a, photo_a_prime, names)
    if np.array_equal(photo_a, photo_a_prime):
        raise InputError(f"{names[1]}: identical to {names[0]}; expected the same person with an expression")
    det_a, det_p = detections if detections is not None else detect_pair(photo_a, photo_a_prime, names)
    h, w = photo_a.shape[:2]
    fit = fit_photo_pair(
        model, det_a, det_p, (w, h), identity=identity, yfov_deg=yfov_deg, subdivisions=subdivisions, names=names,
        driver=driver, neutral=neutral,
    )  # fmt: skip
    uvmap = uv_rasterize(fit.a.mesh, texture_size)
    pr = photo_ratio(model, photo_a, photo_a_prime, fit, uvmap, geometry=geometry, scene=scene, flow=flow)
    expression = fit.a_prime.weights if geometry == "model" and fit.a_prime.weights else "neutral"
    if isinstance(target, str):
        albedo = skin_albedo(model.identity_tone(target), seed=1, size=texture_size, model=model)
        b = model.mesh(target, expression, subdivisions=subdivisions, wrinkles=False)
        cov = uvmap.coverage
        tex = albedo if use == "shaded" else albedo * bake_irradiance(b, uvmap, scene.lights, scene.ambient)
        tex = fill_gutters(np.asarray(tex, np.float32), cov)
        new = fill_gutters(apply_texture_ratio(tex, pr.eri), cov)
        return PhotoMappingResult(pr.eri, new, b.with_texture(new), b.with_texture(tex), fit, pr, geometry, use)
    from .transfer import map_to_user_mesh

    res = map_to_user_mesh(
        model,
        "default" if fit.identity == MESH_IDENTITY else fit.identity,  # B's motion: the same offsets for any A
        expression,
        target,
        landmarks,
        scene,
        use=use,
        texture_size=texture_size,
        subdivisions=subdivisions,
        ratio=pr.eri,
        **map_options,
    )
    return PhotoMappingResult(
        res.eri, res.texture, res.mesh, res.geometry_only, fit, pr, geometry, use, res.user, res.registration
    )


def map_photo_pair(
    photo_a, photo_a_prime, target, *, landmarks=None, scene: Scene | None = None, model: FaceModel | None = None,
    source_mesh=None, source_landmarks=None, **options,
) -> PhotoMappingResult:  # fmt: skip
    """The expression of two photos onto B in one call (the Python side of ``eri3d map3d
    --source-photos A.png A_prime.png --target B``).

    ``photo_a``, ``photo_a_prime``: paths or (H, W[, 3]) float32 linear arrays of one size;
    ``target``: a built-in identity, a mesh path or :class:`~eri3d.io.meshfiles.MeshData`
    (with ``landmarks``, as :func:`eri3d.meshes.map_to_user_mesh` takes them); ``scene``
    defaults to :func:`eri3d.render.default_scene`; ``source_mesh`` (a path or MeshData)
    with ``source_landmarks``: a mesh of A, which gives the fit A's shape
    (:func:`neutral_from_mesh`); ``options`` go to :func:`map_photo_expression`.
    """
    from ..faces.model import load_face_model
    from ..io.images import read_image
    from ..io.meshfiles import read_mesh
    from ..render.scene import default_scene

    def as_photo(x):
        return x if isinstance(x, np.ndarray) else read_image(x)

    if not isinstance(target, str) or target not in IDENTITIES:
        target = target if not isinstance(target, (str, bytes)) and hasattr(target, "vertices") else read_mesh(target)
        if landmarks is None:
            raise InputError("landmarks: a mesh target needs its landmarks to register the face model")
    a, a_prime = as_photo(photo_a), as_photo(photo_a_prime)
    names = tuple(str(p) if not isinstance(p, np.ndarray) else n for p, n in ((photo_a, "A"), (photo_a_prime, "A'")))
    model = model or load_face_model()
    if source_mesh is not None:
        if source_landmarks is None:
            raise InputError("source_landmarks: a mesh of A needs its landmarks to register the face model")
        data = source_mesh if hasattr(source_mesh, "vertices") else read_mesh(source_mesh)
        level = options.get("subdivisions", 2)
        options["neutral"] = neutral_from_mesh(model, data, source_landmarks, subdivisions=level)[0]
    return map_photo_expression(
        model, a, a_prime, target, scene or default_scene(), landmarks=landmarks, names=names, **options,
    )  # fmt: skip
