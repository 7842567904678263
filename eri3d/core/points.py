"""Feature points: named ``(x, y)`` points that drive the warps (paper, Section 5).

The paper puts mark points on the face features by hand (Section 5, Figure 2) and warps
by their Delaunay triangulation; these points are the only correspondence the 2D
pipeline has, so bad point sets are caught here (files: :mod:`eri3d.io.pointfiles`).

Coordinates are ``(x, y)`` pixels with pixel centres at integers (scikit-image, and this
package): the top-left pixel's centre is ``(0, 0)`` and an ``(H, W)`` image covers
``-0.5 <= x <= W - 0.5``, ``-0.5 <= y <= H - 0.5``.

Names
-----
Correspondence between point sets is by position *and* name (:func:`check_matching`
requires the same names in the same order). The 68 iBUG points have one naming scheme
everywhere in eri3d, :data:`IBUG68_NAMES` (``jaw_01``..``jaw_17``, ``right_brow_1``..,
``left_brow_1``.., ``nose_bridge_1``.., ``nose_base_1``.., ``right_eye_1``..,
``left_eye_1``.., ``outer_lip_01``.., ``inner_lip_1``..; "right" is the subject's right,
the image's left): ``.pts`` files, the face model's landmarks and automatic detectors all
use it, so a user's own 68-point file combines with points exported from renders.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from .checks import COINCIDENT_PX

__all__ = [
    "FeaturePoints",
    "IBUG68_NAMES",
    "IBUG68_MIRROR",
    "IBUG68_GROUPS",
    "check_points",
    "check_matching",
    "ibug_names",
]

COLLINEAR_PX = 1e-3  # all points within this of one line are "collinear"

_IBUG_68_GROUPS = (
    ("jaw", 17),
    ("right_brow", 5),
    ("left_brow", 5),
    ("nose_bridge", 4),
    ("nose_base", 5),
    ("right_eye", 6),
    ("left_eye", 6),
    ("outer_lip", 12),
    ("inner_lip", 8),
)


def ibug_names(n: int) -> tuple[str, ...]:
    """Names of an ``n``-point set read from a file without names: :data:`IBUG68_NAMES`
    for 68 points, else ``pt_001``, ``pt_002``, ..."""
    if n != 68:
        return tuple(f"pt_{i:03d}" for i in range(1, n + 1))
    return tuple(f"{group}_{i:0{len(str(count))}d}" for group, count in _IBUG_68_GROUPS for i in range(1, count + 1))


IBUG68_NAMES: tuple[str, ...] = ibug_names(68)

IBUG68_MIRROR: tuple[int, ...] = (
    *range(16, -1, -1),  # jaw
    *range(26, 21, -1),  # right brow <-> left brow
    *range(21, 16, -1),
    27,
    28,
    29,
    30,  # nose bridge
    *range(35, 30, -1),  # nose base
    45,
    44,
    43,
    42,
    47,
    46,  # right eye <-> left eye
    39,
    38,
    37,
    36,
    41,
    40,
    54,
    53,
    52,
    51,
    50,
    49,
    48,
    59,
    58,
    57,
    56,
    55,  # outer lip
    64,
    63,
    62,
    61,
    60,
    67,
    66,
    65,  # inner lip
)
"""The iBUG-68 index each point becomes when the face is mirrored left to right."""

IBUG68_GROUPS: dict[str, range] = {
    "jaw line": range(0, 17),
    "brows": range(17, 27),
    "nose": range(27, 36),
    "eyes": range(36, 48),
    "mouth": range(48, 68),
}
"""The iBUG-68 points by face region."""
"""The 68 iBUG point names, in iBUG order (1..68 in the mark-up, 0..67 here)."""


@dataclass(frozen=True, eq=False)
class FeaturePoints:
    """Named feature points.

    Attributes
    ----------
    names : tuple of str
        One unique, non-empty name per point.
    xy : (N, 2) float64
        ``(x, y)`` pixels, pixel centres at integers. Stored read-only.
    image_size : (W, H) tuple of int or None
        Size of the image the points were marked on, if known (from the file). When set,
        :func:`check_points` insists the image has this size.
    """

    names: tuple[str, ...]
    xy: np.ndarray
    image_size: tuple[int, int] | None = field(default=None)

    def __post_init__(self):
        try:
            names = tuple(self.names)
        except TypeError:
            raise InputError(f"FeaturePoints.names: {self.names!r}; expected a sequence of strings") from None
        try:
            xy = np.array(self.xy, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError("FeaturePoints.xy: expected an (N, 2) array of (x, y) pixel numbers") from None
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise InputError(f"FeaturePoints.xy: shape {xy.shape}; expected (N, 2) (x, y) pixels")
        if len(names) != len(xy) or not all(isinstance(n, str) and n for n in names):
            raise InputError(f"FeaturePoints.names: expected {len(xy)} non-empty strings, got {names!r}")
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise InputError(f"FeaturePoints.names: {dupes} used more than once; names must be unique")
        xy.flags.writeable = False
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "xy", xy)
        if self.image_size is not None:
            object.__setattr__(self, "image_size", _image_size(self.image_size, "FeaturePoints.image_size"))

    def __len__(self) -> int:
        return len(self.names)

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, FeaturePoints)
            and self.names == other.names
            and self.image_size == other.image_size
            and np.array_equal(self.xy, other.xy)
        )

    def __hash__(self) -> int:
        return hash((self.names, self.xy.tobytes(), self.image_size))


def _image_size(value, where: str) -> tuple[int, int]:
    ok = (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in value)
    )
    if not ok:
        raise InputError(f"{where}: {value!r}; expected [W, H], two positive integers")
    return int(value[0]), int(value[1])


def check_points(points: FeaturePoints, image_shape, *, name: str) -> None:
    """Check that ``points`` can drive a warp of an image of ``image_shape``.

    Parameters
    ----------
    points : FeaturePoints
    image_shape : tuple
        ``(H, W)`` or ``(H, W, C)`` of the image the points are on.
    name : str
        What to call the point set in messages (e.g. its file name).

    Raises
    ------
    InputError
        NaN/Inf, a point outside the image's pixel extent (see module docstring), two
        points closer than ``COINCIDENT_PX``, fewer than 3 points or all within
        ``COLLINEAR_PX`` of one line, or an ``image_size`` that differs from the image.
    """
    try:
        h, w = int(image_shape[0]), int(image_shape[1])
    except (TypeError, ValueError, IndexError):
        raise InputError(f"{name}: image_shape {image_shape!r}; expected (H, W) or (H, W, C)") from None
    xy, names = points.xy, points.names
    if points.image_size is not None and points.image_size != (w, h):
        raise InputError(
            f"{name}: points were marked on a {points.image_size[0]}x{points.image_size[1]} "
            f"image but the image is {w}x{h} (W x H)"
        )
    finite = np.all(np.isfinite(xy), axis=1)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise InputError(f"{name}: point {i} ({names[i]!r}) is {xy[i].tolist()}; coordinates must be finite")
    outside = (xy[:, 0] < -0.5) | (xy[:, 0] > w - 0.5) | (xy[:, 1] < -0.5) | (xy[:, 1] > h - 0.5)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise InputError(
            f"{name}: point {i} ({names[i]!r}) at {xy[i].tolist()} is outside the {w}x{h} image; "
            f"valid x is in [-0.5, {w - 0.5}], y in [-0.5, {h - 0.5}]"
        )
    pairs = sorted(cKDTree(xy).query_pairs(COINCIDENT_PX)) if len(xy) > 1 else []
    if pairs:
        i, j = pairs[0]
        raise InputError(
            f"{name}: points {i} ({names[i]!r}) and {j} ({names[j]!r}) coincide at "
            f"{xy[i].tolist()}; each point must be distinct"
        )
    if len(xy) < 3 or _line_distance(xy) <= COLLINEAR_PX:
        raise InputError(
            f"{name}: the {len(xy)} points are degenerate (fewer than 3, or all on one line); "
            "a warp needs at least 3 points that span an area"
        )


def _line_distance(xy: np.ndarray) -> float:
    """Largest distance of a point from the best-fit line through all points, in px."""
    centred = xy - xy.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
    return float(np.abs(centred @ normal).max())


def check_matching(*named_point_sets: tuple[str, FeaturePoints]) -> None:
    """Check that point sets correspond one to one: same count, same names, same order.

    Parameters
    ----------
    *named_point_sets : (str, FeaturePoints)
        Each set with the name to use in messages, e.g. ``("A.json", pts_a)``.

    Raises
    ------
    InputError
        Naming the first two sets that differ and how.
    """
    if not named_point_sets:
        return
    ref_name, ref = named_point_sets[0]
    for other_name, other in named_point_sets[1:]:
        if len(other) != len(ref):
            raise InputError(
                f"{other_name} has {len(other)} points but {ref_name} has {len(ref)}; "
                "point sets must correspond one to one"
            )
        if other.names != ref.names:
            i = next(k for k, (a, b) in enumerate(zip(ref.names, other.names)) if a != b)
            how = (
                "the same names in a different order" if sorted(other.names) == sorted(ref.names) else "different names"
            )
            raise InputError(
                f"{other_name} and {ref_name} have {how}: point {i} is {other.names[i]!r} in "
                f"{other_name} but {ref.names[i]!r} in {ref_name}"
            )
