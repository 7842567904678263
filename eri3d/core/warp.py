"""Delaunay piecewise-affine image warps between two feature-point sets (paper, Section 5).

The paper warps an image "from one set of markers to another by simply applying Delauney
triangulation to the mark points" (Section 5; used in Steps 2 and 3 of Section 3.2). This
module does exactly that, on the CPU, fast enough to be applied many times per mapping.

Geometry
--------
Points are ``(x, y)`` pixels with pixel centres at integers (scikit-image convention).
The warp is an *inverse* map: output pixel ``q`` samples the input at ``T(q)``, where
``T`` is affine on each triangle of the Delaunay triangulation of ``dst_points`` and
sends ``dst_points[i]`` to ``src_points[i]``. Image content at ``src_points[i]`` therefore
moves to ``dst_points[i]``. This is scikit-image's
``warp(image, PiecewiseAffineTransform.from_estimate(dst_points, src_points))`` -- note
the reversed ``(dst, src)`` order there, because ``skimage.transform.warp`` wants the
output-to-input map.

Border anchors
--------------
With ``border=True`` (the default) 16 anchor points are added: the 4 corners of the
output's pixel extent, ``(-0.5, -0.5)`` and ``(W - 0.5, H - 0.5)`` etc., and 3 points on
each side at 1/4, 1/2 and 3/4 of its length. Each anchor maps to the same relative spot on
the *input's* pixel extent, which is the anchor itself when input and output shapes agree
("mapped to themselves"). Every output pixel centre then lies strictly inside the
triangulated hull, so the whole output is defined. An anchor closer than :data:`~eri3d.core.checks.COINCIDENT_PX` to a
``dst_points`` entry is dropped (the user's point wins). With ``border=False`` output
pixels outside the hull of ``dst_points`` get ``cval`` and NaN source coordinates.

Folds
-----
Nothing in a piecewise-affine warp stops a triangle from being mirrored: if the two point
sets do not correspond (points swapped, one set mirrored left-right), some triangles of
``dst_points`` have source triangles of the opposite orientation and the warp folds the
image over itself. :func:`flipped_triangles` (and :attr:`PiecewiseAffineWarp.flipped`)
say which; the warp itself still runs.

Sampling and agreement with scikit-image
----------------------------------------
Bilinear sampling (``order=1``) is exact, in float32: samples beyond the input's edge are
``cval`` and are interpolated like any other value, as scikit-image does with
``mode='constant'`` (scipy's ``'grid-constant'``). Inside the hull our result agrees with
scikit-image's ``warp(..., order=1, mode='constant', preserve_range=True)`` to
``|diff| <= 1e-5`` on images with values in [0, 1] (float32 rounding only; the tests and
``scripts/bench/bench_2d.py`` measure it), and :meth:`PiecewiseAffineWarp.source_coordinates`
agrees with scikit-image's transform to 1e-9 px. ``order=0`` takes the nearest input pixel.

Speed
-----
Everything that depends only on the points and the output shape is done once, in
``__init__``: the triangulation, the triangle of each output pixel (exact, see
:func:`_triangle_of_pixels`) and each triangle's affine map. A call is then one compiled
pass over the output (:func:`eri3d.core._warp_kernels.sample`: affine map, then bilinear
sample of every channel), parallel over rows. numba compiles the two kernels once per
machine (cached on disk). ``scripts/bench/bench_2d.py`` measures the speed against
scikit-image in the same run.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

from ..errors import InputError
from . import _warp_kernels as _kernels
from .checks import COINCIDENT_PX, check_float32_range, check_memory, check_shape, check_xy
from .raster import rasterize

__all__ = ["PiecewiseAffineWarp", "flipped_triangles", "warp_image"]

WARP_BYTES_PER_PIXEL = 32
"""Memory of a warp per output pixel, roughly: the rasteriser's label and barycentrics,
then an RGB float32 output; an ``output_shape`` that would not fit is refused first."""
_ANCHOR_FRACTIONS = (0.0, 0.25, 0.5, 0.75)  # along each side, walking round the border


def _border_anchors(shape: tuple[int, int]) -> np.ndarray:
    """(16, 2) points on the pixel extent of an (H, W) image: corners + 3 per side."""
    h, w = shape
    x0, y0, x1, y1 = -0.5, -0.5, w - 0.5, h - 0.5
    sides = [((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))]
    pts = [np.add(a, f * np.subtract(b, a)) for a, b in sides for f in _ANCHOR_FRACTIONS]
    return np.array(pts)


_LAST: dict = {}
"""The last triangulation and pixel raster made (one of each, keyed by the destination
points' bytes and the output shape): the warps of one mapping share their destination
points (Steps 2-3 warp B, A and A' onto ``points_bg``), so they are made once. Entries are
replaced whole, never mutated, so a reader sees a consistent pair."""


def _delaunay(dst: np.ndarray) -> Delaunay:
    key = (dst.shape, dst.tobytes())
    last = _LAST.get("delaunay")
    if last is None or last[0] != key:
        last = _LAST["delaunay"] = (key, Delaunay(dst))
    return last[1]


def _triangle_of_pixels(tri: Delaunay, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) int32 index of the Delaunay simplex containing each pixel centre, -1 outside:
    :func:`eri3d.core.raster.rasterize` (scipy's ``find_simplex`` test and tolerance, the
    test scikit-image uses; a pixel within the tolerance of a shared edge, where the
    affine maps agree up to rounding, goes to the lowest index). Read-only: the last one
    is shared with the next warp onto the same points and shape."""
    key = (tri.points.tobytes(), tuple(shape))
    last = _LAST.get("labels")
    if last is None or last[0] != key:
        labels = rasterize(tri.points[tri.simplices], shape, barycentrics=False)
        labels.flags.writeable = False
        last = _LAST["labels"] = (key, labels)
    return last[1]


def _coefficient_table(tri: Delaunay, src_all: np.ndarray) -> np.ndarray:
    """(6, T + 1) affine coefficients per triangle; column -1 (outside the hull) is NaN.

    Rows are C00, C01, C10, C11, C20, C21 of the (3, 2) matrix C with
    ``[x, y, 1] @ C = source (x, y)`` on that triangle.
    """
    verts = tri.simplices
    m = np.concatenate([tri.points[verts], np.ones(verts.shape + (1,))], axis=2)
    try:
        coef = np.linalg.solve(m, src_all[verts])
    except np.linalg.LinAlgError:
        raise InputError(
            "dst_points: triangulation has a zero-area triangle; points must not be (nearly) collinear"
        ) from None
    return np.vstack([coef.reshape(-1, 6), np.full((1, 6), np.nan)]).T


def _source_xy(labels: np.ndarray, table: np.ndarray):
    """Source x and y, each (H, W) float64, of every output pixel (NaN outside the hull)."""
    lab = labels.astype(np.intp)
    xs = np.arange(labels.shape[1], dtype=np.float64)[None, :]
    ys = np.arange(labels.shape[0], dtype=np.float64)[:, None]
    return [
        np.take(table[k], lab) * xs + np.take(table[2 + k], lab) * ys + np.take(table[4 + k], lab) for k in range(2)
    ]


class PiecewiseAffineWarp:
    """A Delaunay piecewise-affine warp, precomputed for one output shape.

    Parameters
    ----------
    src_points, dst_points : (N, 2) array_like of float
        ``(x, y)`` pixels. The output at ``dst_points[i]`` samples the input at
        ``src_points[i]``; affine on each triangle of the Delaunay triangulation of
        ``dst_points`` (plus the border anchors).
    output_shape : tuple
        ``(H, W)`` or ``(H, W, C)`` of the output; only ``(H, W)`` is used.
    input_shape : tuple, optional
        ``(H, W)`` of the images to be warped. Places the border anchors' sources on the
        input's border and is then enforced at call time. Default: any size is accepted
        and the anchors map to themselves.
    border : bool
        Add the 16 border anchors described in the module docstring, so every output
        pixel is defined. Without them, pixels outside the hull of ``dst_points`` get
        ``cval``.

    Attributes
    ----------
    src_points, dst_points : (M, 2) float64
        The points actually triangulated: the given ones followed by the border anchors
        (pass these to scikit-image to reproduce this warp exactly).
    triangulation : scipy.spatial.Delaunay
        Delaunay triangulation of ``dst_points``.
    flipped : (T,) bool
        Per triangle of ``triangulation``: its source triangle has the opposite orientation
        (see :func:`flipped_triangles`). ``flipped.sum()`` counts the folds, ``flipped.mean()``
        is their fraction; all False for point sets that correspond.

    Raises
    ------
    InputError
        Shapes not ``(N, 2)``, different point counts, NaN/Inf, coincident
        ``dst_points``, or too few / collinear points to triangulate.
    """

    def __init__(self, src_points, dst_points, output_shape, *, input_shape=None, border=True):
        src, dst = _check_pair(src_points, dst_points)
        self.output_shape = check_shape(output_shape, "output_shape")
        check_memory(self.output_shape[0] * self.output_shape[1], WARP_BYTES_PER_PIXEL, "output_shape", "the warp")
        self.input_shape = None if input_shape is None else check_shape(input_shape, "input_shape")
        src, dst, self.triangulation = _triangulate(src, dst, self.output_shape, self.input_shape, border)
        self.src_points, self.dst_points = src, dst  # including anchors
        self.flipped = _flipped(self.triangulation, src)
        self._labels = _triangle_of_pixels(self.triangulation, self.output_shape)
        self._table = _coefficient_table(self.triangulation, src)
        self._affine = np.ascontiguousarray(self._table[:, :-1].T)  # (T, 6) for the kernel

    def source_coordinates(self) -> np.ndarray:
        """(H, W, 2) float64: the input ``(x, y)`` each output pixel samples; NaN outside the hull."""
        return np.stack(_source_xy(self._labels, self._table), axis=-1)

    def __call__(self, image, *, order: int = 1, cval: float = 0.0) -> np.ndarray:
        """Warp ``image``.

        Parameters
        ----------
        image : (Hi, Wi) or (Hi, Wi, C) array
            Float (any colour space; linear light by package convention) or bool mask.
        order : {0, 1}
            0 nearest, 1 bilinear.
        cval : float
            Value outside the input (and outside the hull when ``border=False``).

        Returns
        -------
        (H, W) or (H, W, C) array
            float32 for numeric input. A bool mask is warped as float and thresholded at
            0.5, returning bool (with ``order=1`` a pixel is True when the True inputs
            carry at least half of its bilinear weight).
        """
        arr = np.asarray(image)
        if arr.ndim not in (2, 3) or arr.size == 0:
            raise InputError(f"image: shape {arr.shape}; expected (H, W) or (H, W, C)")
        if order not in (0, 1):
            raise InputError(f"order: {order!r}; expected 0 (nearest) or 1 (bilinear)")
        if self.input_shape is not None and arr.shape[:2] != self.input_shape:
            raise InputError(f"image: shape {arr.shape}; this warp was built for input_shape {self.input_shape}")
        is_mask = arr.dtype == bool
        if not (is_mask or np.issubdtype(arr.dtype, np.number)) or np.iscomplexobj(arr):
            raise InputError(f"image: dtype {arr.dtype}; expected a real float image or a bool mask")
        if arr.dtype.kind == "f":
            check_float32_range(arr, "image", "finite values")
        img = arr.astype(np.float32, copy=False)
        chans = np.ascontiguousarray(img[..., None] if img.ndim == 2 else img)
        out = np.empty(self.output_shape[:2] + (chans.shape[2],), np.float32)  # numpy's: huge pages
        _kernels.sample(chans, self._labels, self._affine, float(cval), order, out)
        out = out[..., 0] if img.ndim == 2 else out
        return out >= 0.5 if is_mask else out


def _check_pair(src_points, dst_points):
    src = check_xy(src_points, "src_points")
    dst = check_xy(dst_points, "dst_points")
    if len(src) != len(dst):
        raise InputError(
            f"src_points has {len(src)} points but dst_points has {len(dst)}; they must correspond one to one"
        )
    return src, dst


def _triangulate(src, dst, output_shape, input_shape, border):
    """``(src, dst, Delaunay(dst))`` with the border anchors appended if ``border``."""
    _check_distinct(dst)
    if border:
        src, dst = _with_anchors(src, dst, output_shape, input_shape or output_shape)
    if len(dst) < 3:
        raise InputError(f"dst_points: {len(dst)} points cannot be triangulated; need at least 3 (or border=True)")
    try:
        return src, dst, _delaunay(dst)
    except QhullError:
        raise InputError("dst_points: cannot triangulate; the points are collinear") from None


def _signed_areas(points: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    """Twice the signed area of each triangle (positive counter-clockwise in x, y)."""
    p = points[simplices]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]


def _flipped(tri: Delaunay, src_all: np.ndarray) -> np.ndarray:
    return _signed_areas(tri.points, tri.simplices) * _signed_areas(src_all, tri.simplices) < 0


def flipped_triangles(src_points, dst_points, output_shape, *, input_shape=None, border=True) -> np.ndarray:
    """Which triangles of a warp fold over: (T,) bool per Delaunay triangle of ``dst_points``.

    A piecewise-affine warp is one-to-one only if every triangle keeps its orientation. A
    triangle of ``dst_points`` whose corresponding ``src_points`` triangle has the
    opposite signed area is mirrored by its affine map: the point sets do not correspond
    there (points swapped, a point set mirrored left-right, a fold). Such a warp still
    runs, and silently gives a wrong image (a puckered mouth). Collapsed source triangles
    (zero area) are not counted.

    Arguments, triangulation and border anchors as :class:`PiecewiseAffineWarp`, which
    reports the same array as its ``flipped`` attribute; this function skips the
    per-pixel work, so it can check a warp done by another function (e.g. scikit-image's).
    """
    src, dst = _check_pair(src_points, dst_points)
    out_shape = check_shape(output_shape, "output_shape")
    in_shape = None if input_shape is None else check_shape(input_shape, "input_shape")
    src, _, tri = _triangulate(src, dst, out_shape, in_shape, border)
    return _flipped(tri, src)


def _check_distinct(dst: np.ndarray) -> None:
    pairs = sorted(cKDTree(dst).query_pairs(COINCIDENT_PX)) if len(dst) > 1 else []
    if pairs:
        i, j = pairs[0]
        raise InputError(
            f"dst_points[{i}] and dst_points[{j}] coincide at {dst[i].tolist()}; destination points must be distinct"
        )


def _with_anchors(src, dst, out_shape, in_shape):
    anchors = _border_anchors(out_shape)
    near = (
        np.min(np.linalg.norm(anchors[:, None] - dst[None], axis=2), axis=1) < COINCIDENT_PX
        if len(dst)
        else np.zeros(len(anchors), bool)
    )
    anchors = anchors[~near]
    scale = np.array([in_shape[1] / out_shape[1], in_shape[0] / out_shape[0]])
    return np.vstack([src, (anchors + 0.5) * scale - 0.5]), np.vstack([dst, anchors])


def warp_image(image, src_points, dst_points, *, output_shape=None, order=1, border=True) -> np.ndarray:
    """Warp ``image`` so its content at ``src_points`` moves to ``dst_points`` (one-off use).

    ``output_shape`` defaults to the input's ``(H, W)``; see :class:`PiecewiseAffineWarp`
    for the geometry, border anchors and return type.
    """
    arr = np.asarray(image)
    if arr.ndim not in (2, 3):
        raise InputError(f"image: shape {arr.shape}; expected (H, W) or (H, W, C)")
    shape = arr.shape[:2] if output_shape is None else output_shape
    warp = PiecewiseAffineWarp(src_points, dst_points, shape, input_shape=arr.shape[:2], border=border)
    return warp(arr, order=order)
