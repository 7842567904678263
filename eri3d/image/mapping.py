"""Expression mapping in image space: the paper's Steps 1-5 (Section 3) and the
precomputed-ratio variant.

Given A (neutral), A' (expression) of one person and B (neutral) of another, with
matching feature points on each (Step 1 is the caller's: the points are inputs):

* Step 2: ``points_bg = points_b + (points_a_prime - points_a)``; ``B_g`` = B warped so
  its points move to ``points_bg`` (classic geometric expression mapping). With
  ``motion="similarity"`` the motion vectors are first scaled and rotated to B's face
  (:func:`motion_transform`): ``points_bg = points_b + s R (points_a_prime - points_a)``.
* Step 3: A and A' warped onto ``points_bg`` (aligned with ``B_g``).
* Step 4: ``R = A' / A`` (:func:`eri3d.core.ratio.expression_ratio`), optionally filtered
  (Section 4, :func:`eri3d.core.filtering.filter_ratio`).
* Step 5: ``B' = R * B_g`` (:func:`eri3d.core.ratio.apply_ratio`).

Optionally, before all this, A and A' are histogram-matched to B (Section 3.2).

The precomputed variant (end of Section 3) computes R once in A's (or A''s) frame;
each target then needs two warps (B -> B_g, R -> B_g) instead of three.

Images are float32 linear light, ``(H, W)`` or ``(H, W, 3)``. A and A' must have the
same size (one camera); B may have another size but the same channel count. Points are
``(x, y)`` pixels (:class:`eri3d.core.points.FeaturePoints` or ``(N, 2)`` arrays).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from ..core.checks import check_image, check_memory
from ..core.color import match_histograms_shared
from ..core.filtering import FilterSettings, check_filter_settings, filter_ratio, weight_map
from ..core.points import FeaturePoints, check_matching, check_points
from ..core.ratio import DARK_THRESHOLD, Mode, apply_ratio, expression_ratio
from ..core.warp import flipped_triangles, warp_image
from ..errors import InputError

WarpFn = Callable[..., np.ndarray]
"""``warp(image, src_points, dst_points, *, output_shape) -> image`` moving the content at
``src_points`` to ``dst_points`` (the signature of :func:`eri3d.core.warp.warp_image`)."""

HistogramMatching = Literal["face", "image"]
Motion = Literal["raw", "similarity"]
VALID_WARPED = 0.999  # a warped pixel is valid when valid inputs carry this much of its weight
MAPPING_BYTES_PER_PIXEL = 200
"""Peak memory of :func:`map_expression` (filter and face masks on) per pixel of its
largest image, RGB: an upper bound of what ``scripts/bench/bench_2d.py`` (part 4) measures,
with a margin. Used by :func:`mapping_memory` to refuse inputs that cannot fit."""


def mapping_memory(*shapes) -> int:
    """Estimated peak memory in bytes of :func:`map_expression` on images of ``shapes``
    (``(H, W)`` or ``(H, W, C)`` of A, A' and B): :data:`MAPPING_BYTES_PER_PIXEL` times the
    largest pixel count. Conservative when B is much smaller than A (most buffers are B's size)."""
    return MAPPING_BYTES_PER_PIXEL * max(int(s[0]) * int(s[1]) for s in shapes)


@dataclass(frozen=True)
class MappingResult:
    """The products of Steps 2-5, all in B_g's frame (B's image size).

    Attributes
    ----------
    b_geometric : (H, W[, 3]) float32
        ``B_g``, B warped by the expression's point motion (geometric mapping alone).
    b_prime : (H, W[, 3]) float32
        ``B' = R * B_g``; linear light, may exceed 1 where R > 1.
    ratio : (H, W) or (H, W, 3) float32
        The ERI applied (after filtering, if any); invalid pixels 1.0.
    valid : (H, W) bool
        Where the ratio is valid (denominator not too dark, sampled inside A).
    weight : (H, W) float32 in [0, 1]
        Section 4's weight ``1 - c`` (computed even when filtering is off).
    a_aligned, a_prime_aligned : (H, W[, 3]) float32 or None
        A and A' warped onto ``points_bg`` (Step 3); None in the precomputed variant.
    points_bg : FeaturePoints
        B_g's feature points, ``points_b + (points_a_prime - points_a)``.
    mode : str
        The ratio mode (``"luma"``, ``"yuv"``, ``"rgb"``, ``"single"``).
    motion_matrix : (2, 2) float64
        The matrix ``M`` that Step 2's motion vectors were multiplied by,
        ``points_bg = points_b + (points_a_prime - points_a) @ M.T``: the identity for
        ``motion="raw"``, ``s R`` for ``"similarity"`` (:func:`motion_transform`).
    flipped_triangles : int
        How many triangles of B_g's Delaunay triangulation (``points_bg`` and the border
        anchors, :func:`eri3d.core.warp.flipped_triangles`) are mirrored by at least one
        of the warps onto B_g (from B, A, A' or the precomputed ratio's frame). 0 when the
        point sets correspond; more means folded or mirrored point sets (e.g. B's points
        mirrored left-right), whose result is wrong however it looks.
    """

    b_geometric: np.ndarray
    b_prime: np.ndarray
    ratio: np.ndarray
    valid: np.ndarray
    weight: np.ndarray
    a_aligned: np.ndarray | None
    a_prime_aligned: np.ndarray | None
    points_bg: FeaturePoints
    mode: str
    flipped_triangles: int = 0
    motion_matrix: np.ndarray = field(default_factory=lambda: np.eye(2))


@dataclass(frozen=True)
class PrecomputedRatio:
    """An ERI computed once in the frame of A (``frame="a"``) or A' (``"a_prime"``).

    ``ratio`` / ``valid`` / ``weight`` as in :class:`MappingResult`, sized as A;
    ``frame_points`` are the points of that frame; ``points_a`` and ``points_a_prime``
    give the expression's point motion for each target; ``channels`` is A's channel
    count, which targets must share.
    """

    ratio: np.ndarray
    valid: np.ndarray
    weight: np.ndarray
    frame_points: FeaturePoints
    points_a: FeaturePoints
    points_a_prime: FeaturePoints
    mode: str
    channels: int


def _feature_points(points, name: str) -> FeaturePoints:
    if isinstance(points, FeaturePoints):
        return points
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(
            f"{name}: expected FeaturePoints or an (N, 2) array of (x, y) pixels, got {type(points).__name__}"
        )
    return FeaturePoints(names=tuple(f"p{i}" for i in range(len(arr))), xy=arr)


def similarity_transform(points_a, points_b) -> np.ndarray:
    """The least-squares similarity transform of A's points onto B's, as a (2, 3) matrix
    ``[s R | t]`` (Procrustes without reflection, Umeyama 1991):
    ``s, R, t = argmin sum_i |s R a_i + t - b_i|^2`` over all points, ``R`` a rotation.

    Parameters
    ----------
    points_a, points_b : FeaturePoints or (N, 2) arrays
        Matching ``(x, y)`` pixel points (same count, at least 3, finite, A's not all equal).

    Returns
    -------
    (2, 3) float64
        ``b ~ T[:, :2] @ a + T[:, 2]``; exact when B's points are a similarity transform of A's.
    """
    pa = _feature_points(points_a, "points_a").xy
    pb = _feature_points(points_b, "points_b").xy
    if pa.shape != pb.shape or len(pa) < 3 or not (np.all(np.isfinite(pa)) and np.all(np.isfinite(pb))):
        raise InputError(
            f"points_a, points_b: {len(pa)} and {len(pb)} points; expected the same number (>= 3) of finite points"
        )
    mean_a, mean_b = pa.mean(axis=0), pb.mean(axis=0)
    x, y = pa - mean_a, pb - mean_b
    var_a = float(np.sum(x * x))
    if var_a <= 0.0:
        raise InputError("points_a: all points coincide; a similarity transform needs points that span an area")
    u, sv, vt = np.linalg.svd(y.T @ x)  # cross-covariance of B on A
    d = np.diag([1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])  # a rotation, never a reflection
    sr = float(np.sum(sv * np.diag(d))) / var_a * (u @ d @ vt)
    return np.column_stack([sr, mean_b - sr @ mean_a])


def motion_transform(points_a, points_b, motion: Motion = "similarity") -> np.ndarray:
    """The (2, 2) matrix ``M`` that carries Step 2's motion vectors from A's face to B's.

    ``motion="raw"``: the identity (the paper: B's points move by A's pixel motion).

    ``motion="similarity"``: ``M = s R``, the scale and rotation of the similarity
    transform of A's (neutral) points onto B's (:func:`similarity_transform`, least
    squares over all points). The expression's motion ``A' - A`` then becomes
    ``s R (A' - A)``: what it would be had A's face been photographed at B's size and
    in-plane angle. A grin whose mouth corners move 10 px on A moves them ``10 s`` px on
    B, so a face a third of A's size gets a third of the pixel motion (raw motion would
    triple the grin relative to B's face). Out-of-plane differences (pose, proportions)
    are not corrected. When B's points are exactly a similarity transform of A's,
    ``points_b + s R (A' - A)`` is exactly that transform of A''s points.

    Returns
    -------
    (2, 2) float64
    """
    if motion == "raw":
        return np.eye(2)
    if motion != "similarity":
        raise InputError(f"motion: {motion!r}; expected 'raw' or 'similarity'")
    return similarity_transform(points_a, points_b)[:, :2].copy()


def _align(transform: np.ndarray, shape, images=(), masks=(), points=()):
    """Images (bilinear), bool masks (nearest) and FeaturePoints moved by the (2, 3) affine
    ``transform`` into an image of ``shape`` (H, W); outside the source extent 0 / False."""
    h, w = int(shape[0]), int(shape[1])

    def move(arr, interp):
        out = cv2.warpAffine(arr, transform, (w, h), flags=interp, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return out.reshape((h, w) + arr.shape[2:])

    imgs = [np.maximum(move(im, cv2.INTER_LINEAR), 0.0).astype(np.float32) for im in images]
    msks = [move(m.astype(np.uint8), cv2.INTER_NEAREST).astype(bool) for m in masks]
    pts = [FeaturePoints(p.names, p.xy @ transform[:, :2].T + transform[:, 2], (w, h)) for p in points]
    return imgs, msks, pts


def _moved(
    points_b: FeaturePoints, points_a: FeaturePoints, points_a_prime: FeaturePoints, matrix: np.ndarray
) -> FeaturePoints:
    """Step 2's target points: B's points moved by the difference vector A' - A, times ``matrix``."""
    delta = points_a_prime.xy - points_a.xy
    if not np.array_equal(matrix, np.eye(2)):
        delta = delta @ matrix.T
    return FeaturePoints(points_b.names, points_b.xy + delta, points_b.image_size)


def _channels(image: np.ndarray) -> int:
    return 1 if image.ndim == 2 else image.shape[2]


def _check_inputs(a, a_prime, b, points_a, points_a_prime, points_b, motion: Motion = "raw"):
    """All up-front checks of Steps 1-5; returns validated arrays and FeaturePoints."""
    _check_mapping_memory(a=a, a_prime=a_prime, b=b)
    a, a_prime = check_image(a, "a"), check_image(a_prime, "a_prime")
    if a.shape != a_prime.shape:
        raise InputError(f"a_prime: shape {a_prime.shape} differs from a {a.shape}; A and A' must have the same size")
    pa, pap = _feature_points(points_a, "points_a"), _feature_points(points_a_prime, "points_a_prime")
    check_points(pa, a.shape, name="points_a")
    check_points(pap, a.shape, name="points_a_prime")
    if b is None:
        check_matching(("points_a", pa), ("points_a_prime", pap))
        return a, a_prime, None, pa, pap, None, None, None
    b, pb, pbg, matrix = _check_target(b, points_b, pa, pap, _channels(a), ("points_a_prime", pap), motion=motion)
    return a, a_prime, b, pa, pap, pb, pbg, matrix


def _check_mapping_memory(**images) -> None:
    """Refuse, from the shapes alone (nothing converted yet), images whose mapping would not
    fit in memory (:func:`mapping_memory`), naming the largest."""
    shapes = {k: np.shape(v) for k, v in images.items() if v is not None}
    shapes = {k: s for k, s in shapes.items() if len(s) >= 2}
    if shapes:
        name, (h, w) = max(((k, s[:2]) for k, s in shapes.items()), key=lambda kv: kv[1][0] * kv[1][1])
        check_memory(h * w, MAPPING_BYTES_PER_PIXEL, name, "the 2D mapping")


def _check_target(
    b, points_b, pa: FeaturePoints, pap: FeaturePoints, channels: int, *also_matched, motion: Motion = "raw"
):
    """Checks of target B and its points against A's: returns ``(b, points_b, points_bg,
    motion_matrix)``.

    ``also_matched`` are further ``(name, FeaturePoints)`` that ``points_b`` must match,
    after ``pa`` (as in :func:`eri3d.core.points.check_matching`).
    """
    _check_mapping_memory(b=b)
    b = check_image(b, "b")
    if _channels(b) != channels:
        raise InputError(f"b: {_channels(b)} channel(s) but a has {channels}; expected the same channel count")
    pb = _feature_points(points_b, "points_b")
    check_points(pb, b.shape, name="points_b")
    check_matching(("points_a", pa), *also_matched, ("points_b", pb))
    matrix = motion_transform(pa, pb, motion)
    pbg = _moved(pb, pa, pap, matrix)
    moved = "points_b + (points_a_prime - points_a)" if motion == "raw" else "points_b + sR (points_a_prime - points_a)"
    check_points(pbg, b.shape, name=moved)
    return b, pb, pbg, matrix


def hull_mask(points: FeaturePoints, shape) -> np.ndarray:
    """(H, W) bool: pixels inside the convex hull of the points (the face region)."""
    mask = np.zeros(tuple(shape[:2]), np.uint8)
    hull = cv2.convexHull(np.round(points.xy * 16).astype(np.int32))
    cv2.fillConvexPoly(mask, hull, 1, lineType=cv2.LINE_8, shift=4)
    return mask.astype(bool)


def _count_flipped(pbg: FeaturePoints, shape, *sources) -> int:
    """Triangles of ``pbg``'s triangulation (output ``shape``) mirrored by the warp from any
    of ``sources``, each ``(points, input_shape)``; see ``MappingResult.flipped_triangles``."""
    flipped = [flipped_triangles(p.xy, pbg.xy, shape, input_shape=s[:2]) for p, s in sources]
    return int(np.count_nonzero(np.logical_or.reduce(flipped)))


def _match(a, a_prime, b, pa, pb, how):
    if how is None:
        return a, a_prime
    if how not in ("face", "image"):
        raise InputError(f"histogram_matching: {how!r}; expected None, 'face' or 'image'")
    masks = (hull_mask(pa, a.shape), hull_mask(pb, b.shape)) if how == "face" else (None, None)
    a_m, ap_m = match_histograms_shared([a, a_prime], b, mask=masks[0], reference_mask=masks[1])
    return a_m, ap_m


def _ratio_and_weight(a_al, ap_al, mode, dark_threshold, filtering):
    """Step 4 (+ Section 4): ``(ratio, valid, weight)`` of aligned A, A'."""
    eri = expression_ratio(a_al, ap_al, mode=mode, dark_threshold=dark_threshold)
    if filtering is None:
        return eri.ratio, eri.valid, weight_map(a_al, ap_al, window=FilterSettings().window)
    ratio, weight = filter_ratio(eri.ratio, a_al, ap_al, valid=eri.valid, settings=filtering)
    return ratio, eri.valid, weight


def map_expression(
    a,
    a_prime,
    b,
    points_a,
    points_a_prime,
    points_b,
    *,
    mode: Mode = "luma",
    histogram_matching: HistogramMatching | None = None,
    filtering: FilterSettings | None = FilterSettings(),
    dark_threshold: float = DARK_THRESHOLD,
    face_masks=None,
    motion: Motion = "raw",
    warp: WarpFn = warp_image,
) -> MappingResult:
    """Map A's expression onto B: Steps 2-5 of the paper (three warps).

    Parameters
    ----------
    a, a_prime : (H, W) or (H, W, 3) float32, linear light, same shape
        Neutral and expression images of person A (not aligned with each other).
    b : (H2, W2) or (H2, W2, 3) float32, linear light
        Neutral image of person B; same channel count as A.
    points_a, points_a_prime, points_b : FeaturePoints or (N, 2) arrays
        Matching ``(x, y)`` pixel feature points of each image (Step 1).
    mode : {"luma", "yuv", "rgb", "single"}
        Ratio mode, see :mod:`eri3d.core.ratio`. Default ``"luma"``: the paper's Y ratio
        (Section 3.2), applied to all of B's channels so its chromaticity is kept
        (reading (ii)); ``"yuv"`` keeps U and V instead (reading (i)).
    histogram_matching : {None, "face", "image"}
        Section 3.2: match A, A' to B first (one mapping estimated on A, shared by A';
        see :func:`eri3d.core.color.match_histograms_shared`), on the points' convex hulls
        (``"face"``) or whole images.
    filtering : FilterSettings or None
        Section 4's adaptive filter of R; None for none.
    dark_threshold : float
        Linear value below which a ratio's denominator makes the pixel invalid.
    face_masks : (mask_a, mask_a_prime), optional
        (H, W) bool masks of the face in A and A'. The ERI is a property of the face:
        where either, warped onto B_g, does not cover a pixel (carries less than 99.9 %
        of its bilinear weight, :data:`VALID_WARPED`; background, silhouettes), the
        filtered ratio is set to 1 ("no change") and the pixel is invalid.
    motion : {"raw", "similarity"}
        Step 2's motion vectors: ``"raw"`` (the paper) adds A's pixel motion to B's
        points as it is; ``"similarity"`` scales and rotates it to B's face first, by
        the similarity transform of A's points onto B's (:func:`motion_transform`), for
        faces of different sizes or in-plane angles. With ``"similarity"``, A and A'
        (and ``face_masks``) are also moved onto B's face by that transform
        (:func:`similarity_transform`, bilinear) before Step 3: inside the points' hull
        this changes nothing but one more resampling (the composed map is the same
        piecewise-affine map), and outside it keeps the warp's border triangles from
        folding when A fills its image and B's face is small.
    warp : callable
        The warp used for all three warps (default :func:`eri3d.core.warp.warp_image`), e.g.
        scikit-image's for the benchmark.

    Returns
    -------
    MappingResult
        Its ``flipped_triangles`` is above 0 when the point sets fold (do not correspond).

    Raises
    ------
    InputError
        Naming the argument: non-float, NaN/Inf or negative images, A and A' of different
        sizes, different channel counts, point sets that are invalid for their image or
        do not match, or moved points that leave B.
    """
    check_filter_settings(filtering, "filtering", allow_none=True)
    a, a_prime, b, pa, pap, pb, pbg, matrix = _check_inputs(a, a_prime, b, points_a, points_a_prime, points_b, motion)
    if motion == "similarity":  # A, A' (and masks) moved onto B's face first: see the docstring
        masks = _face_mask_pair(face_masks, a.shape) if face_masks is not None else ()
        (a, a_prime), masks, (pa, pap) = _align(similarity_transform(pa, pb), b.shape, (a, a_prime), masks, (pa, pap))
        face_masks = masks or None
    a, a_prime = _match(a, a_prime, b, pa, pb, histogram_matching)
    shape = b.shape[:2]
    b_g = warp(b, pb.xy, pbg.xy, output_shape=shape)  # Step 2
    a_al = warp(a, pa.xy, pbg.xy, output_shape=shape)  # Step 3
    ap_al = warp(a_prime, pap.xy, pbg.xy, output_shape=shape)
    ratio, valid, weight = _ratio_and_weight(a_al, ap_al, mode, dark_threshold, filtering)  # Step 4
    if face_masks is not None:
        ratio, valid = _restrict_to_face(ratio, valid, face_masks, a.shape, (pa, pap), pbg, shape, warp)
    b_prime = apply_ratio(b_g, ratio, mode=mode)  # Step 5
    flipped = _count_flipped(pbg, shape, (pb, b.shape), (pa, a.shape), (pap, a.shape))
    return MappingResult(b_g, b_prime, ratio, valid, weight, a_al, ap_al, pbg, mode, flipped, matrix)


def _face_mask_pair(face_masks, a_shape) -> list[np.ndarray]:
    """``face_masks`` checked: two bool (H, W) arrays of A's size."""
    try:
        masks = [np.asarray(m) for m in face_masks]
    except TypeError:
        masks = []
    if len(masks) != 2:
        raise InputError("face_masks: expected a pair (mask_a, mask_a_prime) of (H, W) bool arrays")
    for name, m in zip(("face_masks[0]", "face_masks[1]"), masks):
        if m.dtype != bool or m.shape != tuple(a_shape[:2]):
            raise InputError(f"{name}: {m.dtype} {m.shape}; expected a bool (H, W) = {tuple(a_shape[:2])} mask")
    return masks


def _restrict_to_face(ratio, valid, face_masks, a_shape, points, pbg, shape, warp):
    """``ratio`` set to 1 and ``valid`` False where a face mask of A or A', warped onto
    ``pbg``, does not cover the pixel (see ``face_masks`` in :func:`map_expression`)."""
    masks = _face_mask_pair(face_masks, a_shape)
    on_face = np.ones(shape, bool)
    for m, p in zip(masks, points):
        on_face &= warp(m.astype(np.float32), p.xy, pbg.xy, output_shape=shape) >= VALID_WARPED
    out = np.where(on_face if ratio.ndim == 2 else on_face[..., None], ratio, np.float32(1.0))
    return out.astype(np.float32, copy=False), valid & on_face


def precompute_ratio(
    a,
    a_prime,
    points_a,
    points_a_prime,
    *,
    frame: Literal["a", "a_prime"] = "a",
    mode: Mode = "luma",
    filtering: FilterSettings | None = FilterSettings(),
    dark_threshold: float = DARK_THRESHOLD,
    warp: WarpFn = warp_image,
) -> PrecomputedRatio:
    """The ERI of A, A' computed once, in A's frame (A' warped onto A's points) or in A''s
    (A warped onto A''s points), for mapping the same expression to many faces with
    :func:`map_with_ratio` (end of the paper's Section 3). Arguments as
    :func:`map_expression`; histogram matching depends on B and is not available here.
    """
    check_filter_settings(filtering, "filtering", allow_none=True)
    a, a_prime, _, pa, pap, _, _, _ = _check_inputs(a, a_prime, None, points_a, points_a_prime, None)
    if frame == "a":
        a_al, ap_al, frame_points = a, warp(a_prime, pap.xy, pa.xy, output_shape=a.shape[:2]), pa
    elif frame == "a_prime":
        a_al, ap_al, frame_points = warp(a, pa.xy, pap.xy, output_shape=a.shape[:2]), a_prime, pap
    else:
        raise InputError(f"frame: {frame!r}; expected 'a' or 'a_prime'")
    ratio, valid, weight = _ratio_and_weight(a_al, ap_al, mode, dark_threshold, filtering)
    return PrecomputedRatio(ratio, valid, weight, frame_points, pa, pap, mode, _channels(a))


def map_with_ratio(
    pre: PrecomputedRatio, b, points_b, *, motion: Motion = "raw", warp: WarpFn = warp_image
) -> MappingResult:
    """Steps 2 and 5 with a precomputed ERI: two warps per target (``motion`` as in
    :func:`map_expression`).

    ``B_g`` = B warped to ``points_bg``; the ratio (as ``R - 1``, so samples beyond A's
    edge mean "no change"), its validity and weight are warped from the ratio's frame to
    ``points_bg`` in one call; ``B' = R_g * B_g``. A warped pixel is valid when valid
    ratio pixels carry at least 99.9 % of its interpolation weight.

    Agreement with :func:`map_expression`: where each Delaunay triangle of the ratio's
    frame corresponds to the same triangle of ``points_bg``, the composed affine maps
    equal the direct ones, and the two results differ only by one more bilinear
    resampling (about 2e-3 on smooth images of values ~0.5, see the tests). Where the
    triangulations differ (large or shearing point motions) they also differ by the
    difference of two piecewise-affine geometries, up to about 2e-2 in our tests.
    """
    if not isinstance(pre, PrecomputedRatio):
        raise InputError(f"pre: {type(pre).__name__}; expected a PrecomputedRatio from precompute_ratio")
    b, pb, pbg, matrix = _check_target(b, points_b, pre.points_a, pre.points_a_prime, pre.channels, motion=motion)
    shape = b.shape[:2]
    b_g = warp(b, pb.xy, pbg.xy, output_shape=shape)
    ratio = pre.ratio if pre.ratio.ndim == 3 else pre.ratio[..., None]
    stack = np.dstack([ratio - 1.0, pre.valid.astype(np.float32), pre.weight])
    frame_points, frame_shape = pre.frame_points, pre.ratio.shape
    if motion == "similarity":  # as in map_expression: the ratio's frame moved onto B's face first
        transform = similarity_transform(pre.points_a, pb)
        h, w = shape
        stack = cv2.warpAffine(stack, transform, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        stack = stack.reshape(h, w, -1)
        frame_points = FeaturePoints(frame_points.names, frame_points.xy @ transform[:, :2].T + transform[:, 2])
        frame_shape = shape
    moved = warp(stack, frame_points.xy, pbg.xy, output_shape=shape)
    valid = moved[..., -2] >= VALID_WARPED
    ratio_g = np.maximum(moved[..., :-2] + 1.0, 0.0)
    ratio_g[~valid] = 1.0
    ratio_g = ratio_g[..., 0] if pre.ratio.ndim == 2 else ratio_g
    b_prime = apply_ratio(b_g, ratio_g, mode=pre.mode)
    weight = np.clip(moved[..., -1], 0.0, 1.0)
    flipped = _count_flipped(pbg, shape, (pb, b.shape), (frame_points, frame_shape))
    return MappingResult(b_g, b_prime, ratio_g, valid, weight, None, None, pbg, pre.mode, flipped, matrix)
