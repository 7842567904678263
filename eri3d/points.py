"""Feature-point files: named ``(x, y)`` points that drive the warps (paper, Section 5).

The paper puts mark points on the face features by hand (Section 5, Figure 2) and warps
by their Delaunay triangulation; these points are the only correspondence the 2D
pipeline has, so bad point files are caught here, with the file named.

Coordinates are ``(x, y)`` pixels with pixel centres at integers (scikit-image, and this
package): the top-left pixel's centre is ``(0, 0)`` and an ``(H, W)`` image covers
``-0.5 <= x <= W - 0.5``, ``-0.5 <= y <= H - 0.5``.

The eri3d JSON format (version 1)
---------------------------------
::

    {
      "format": "eri3d-points",
      "version": 1,
      "image_size": [W, H],            // optional (null or absent): the image the points are on
      "points": [
        {"name": "left_eye_outer", "x": 101.5, "y": 230.25},
        ...
      ]
    }

``name`` is a non-empty string, unique within the file; correspondence between point sets
is by position *and* name (:func:`check_matching` requires the same names in the same
order). ``x``, ``y`` are finite numbers in the convention above. Other keys are ignored.

iBUG / 300-W ``.pts`` files
---------------------------
::

    version: 1
    n_points:  68
    {
    x1 y1
    ...
    }

These coordinates are 1-based (Matlab; the top-left pixel's centre is ``(1, 1)``), as
menpo reads them; **1 is subtracted** on reading to reach our convention. For 68 points
the names follow the iBUG 68-point mark-up (``jaw_01``..``jaw_17``, ``right_brow_1``..,
``left_brow_1``.., ``nose_bridge_1``.., ``nose_base_1``.., ``right_eye_1``..,
``left_eye_1``.., ``outer_lip_01``.., ``inner_lip_1``..; "right" is the subject's right,
the image's left); other counts are named ``pt_001``, ``pt_002``, ...
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from .errors import InputError
from .imagefile import write_text

__all__ = ["FeaturePoints", "load_points", "save_points", "check_points", "check_matching"]

FORMAT = "eri3d-points"
VERSION = 1
DUPLICATE_PX = 1e-3  # points closer than this are "the same point"
COLLINEAR_PX = 1e-3  # all points within this of one line are "collinear"

_IBUG_68_GROUPS = (("jaw", 17), ("right_brow", 5), ("left_brow", 5), ("nose_bridge", 4), ("nose_base", 5),
                   ("right_eye", 6), ("left_eye", 6), ("outer_lip", 12), ("inner_lip", 8))


def _ibug_names(n: int) -> tuple[str, ...]:
    if n != 68:
        return tuple(f"pt_{i:03d}" for i in range(1, n + 1))
    return tuple(f"{group}_{i:0{len(str(count))}d}" for group, count in _IBUG_68_GROUPS
                 for i in range(1, count + 1))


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
        names = tuple(self.names)
        xy = np.array(self.xy, dtype=np.float64)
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
        return (isinstance(other, FeaturePoints) and self.names == other.names
                and self.image_size == other.image_size and np.array_equal(self.xy, other.xy))

    def __hash__(self) -> int:
        return hash((self.names, self.xy.tobytes(), self.image_size))


def _image_size(value, where: str) -> tuple[int, int]:
    ok = (isinstance(value, (list, tuple)) and len(value) == 2
          and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in value))
    if not ok:
        raise InputError(f"{where}: {value!r}; expected [W, H], two positive integers")
    return int(value[0]), int(value[1])


def load_points(path) -> FeaturePoints:
    """Read feature points from an eri3d ``.json`` file or an iBUG ``.pts`` file.

    The format is chosen by the suffix (see the module docstring for both). ``.pts``
    coordinates are shifted by -1 (1-based to 0-based pixel centres).

    Raises
    ------
    InputError
        The file is missing, unreadable or malformed, or holds NaN/Inf coordinates; the
        message names the file and the problem.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".json", ".pts"):
        raise InputError(f"{path}: unknown points file type {path.suffix!r}; expected .json or .pts")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: points file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read points file ({exc.__class__.__name__}: {exc})") from None
    points = _parse_json(text, path) if suffix == ".json" else _parse_pts(text, path)
    bad = ~np.all(np.isfinite(points.xy), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{path}: point {i} ({points.names[i]!r}) is {points.xy[i].tolist()}; "
                         "coordinates must be finite numbers")
    return points


def _parse_json(text: str, path: Path) -> FeaturePoints:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f'{path}: not an eri3d points file; expected a JSON object with "format": "{FORMAT}"')
    if doc.get("version") != VERSION:
        raise InputError(f"{path}: version {doc.get('version')!r} is not supported; expected {VERSION}")
    entries = doc.get("points")
    if not isinstance(entries, list):
        raise InputError(f'{path}: "points" must be a list of {{"name", "x", "y"}} objects')
    names, xy = [], []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or not {"name", "x", "y"} <= entry.keys():
            raise InputError(f'{path}: points[{i}] must be an object with "name", "x" and "y"')
        name, x, y = entry["name"], entry["x"], entry["y"]
        if not isinstance(name, str) or not name:
            raise InputError(f"{path}: points[{i}] has name {name!r}; expected a non-empty string")
        if name in names:
            raise InputError(f"{path}: points[{i}] repeats the name {name!r}; names must be unique")
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (x, y)):
            raise InputError(f"{path}: points[{i}] ({name!r}) has x={x!r}, y={y!r}; expected numbers")
        names.append(name)
        xy.append((float(x), float(y)))
    size = doc.get("image_size")
    size = None if size is None else _image_size(size, f"{path}: image_size")
    return FeaturePoints(tuple(names), np.array(xy, dtype=np.float64).reshape(-1, 2), size)


def _parse_pts(text: str, path: Path) -> FeaturePoints:
    match = re.fullmatch(r"\s*version:\s*(\S+)\s*\n\s*n_points:\s*(\d+)\s*\n\s*\{(.*)\}\s*", text, re.S)
    if match is None:
        raise InputError(f"{path}: not a .pts file; expected 'version: 1', 'n_points: N', then N 'x y' "
                         "lines between '{' and '}'")
    n = int(match.group(2))
    rows = [line.split() for line in match.group(3).splitlines() if line.strip()]
    if len(rows) != n:
        raise InputError(f"{path}: header says n_points: {n} but the file has {len(rows)} point lines")
    try:
        xy = np.array([[float(a), float(b)] for a, b in rows]) if rows else np.zeros((0, 2))
    except ValueError:
        bad = next(i for i, r in enumerate(rows) if len(r) != 2 or not all(_is_number(v) for v in r))
        raise InputError(f"{path}: point line {bad + 1} is {' '.join(rows[bad])!r}; expected two numbers 'x y'") \
            from None
    return FeaturePoints(_ibug_names(n), xy.reshape(-1, 2) - 1.0)


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def save_points(path, points: FeaturePoints, *, image_size=None, protect=()) -> Path:
    """Write ``points`` as an eri3d JSON file, atomically (:func:`eri3d.imagefile.write_text`).

    ``image_size`` (``(W, H)``) overrides ``points.image_size``; with neither it is null.
    ``protect`` lists paths that must not be overwritten (the inputs of a run).
    Coordinates are written at full precision, so :func:`load_points` returns them exactly.
    """
    if not isinstance(points, FeaturePoints):
        raise InputError(f"points: expected FeaturePoints, got {type(points).__name__}")
    size = points.image_size if image_size is None else _image_size(tuple(image_size), "image_size")
    if not np.all(np.isfinite(points.xy)):
        raise InputError(f"{path}: refusing to save NaN/Inf coordinates")
    doc = {"format": FORMAT, "version": VERSION, "image_size": None if size is None else list(size),
           "points": [{"name": n, "x": float(x), "y": float(y)} for n, (x, y) in zip(points.names, points.xy)]}
    return write_text(path, json.dumps(doc, indent=1) + "\n", protect=protect)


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
        points closer than ``DUPLICATE_PX``, fewer than 3 points or all within
        ``COLLINEAR_PX`` of one line, or an ``image_size`` that differs from the image.
    """
    try:
        h, w = int(image_shape[0]), int(image_shape[1])
    except (TypeError, ValueError, IndexError):
        raise InputError(f"{name}: image_shape {image_shape!r}; expected (H, W) or (H, W, C)") from None
    xy, names = points.xy, points.names
    if points.image_size is not None and points.image_size != (w, h):
        raise InputError(f"{name}: points were marked on a {points.image_size[0]}x{points.image_size[1]} "
                         f"image but the image is {w}x{h} (W x H)")
    finite = np.all(np.isfinite(xy), axis=1)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise InputError(f"{name}: point {i} ({names[i]!r}) is {xy[i].tolist()}; coordinates must be finite")
    outside = (xy[:, 0] < -0.5) | (xy[:, 0] > w - 0.5) | (xy[:, 1] < -0.5) | (xy[:, 1] > h - 0.5)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise InputError(f"{name}: point {i} ({names[i]!r}) at {xy[i].tolist()} is outside the {w}x{h} image; "
                         f"valid x is in [-0.5, {w - 0.5}], y in [-0.5, {h - 0.5}]")
    pairs = sorted(cKDTree(xy).query_pairs(DUPLICATE_PX)) if len(xy) > 1 else []
    if pairs:
        i, j = pairs[0]
        raise InputError(f"{name}: points {i} ({names[i]!r}) and {j} ({names[j]!r}) coincide at "
                         f"{xy[i].tolist()}; each point must be distinct")
    if len(xy) < 3 or _line_distance(xy) <= COLLINEAR_PX:
        raise InputError(f"{name}: the {len(xy)} points are degenerate (fewer than 3, or all on one line); "
                         "a warp needs at least 3 points that span an area")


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
            raise InputError(f"{other_name} has {len(other)} points but {ref_name} has {len(ref)}; "
                             "point sets must correspond one to one")
        if other.names != ref.names:
            i = next(k for k, (a, b) in enumerate(zip(ref.names, other.names)) if a != b)
            how = ("the same names in a different order" if sorted(other.names) == sorted(ref.names)
                   else "different names")
            raise InputError(f"{other_name} and {ref_name} have {how}: point {i} is {other.names[i]!r} in "
                             f"{other_name} but {ref.names[i]!r} in {ref_name}")

