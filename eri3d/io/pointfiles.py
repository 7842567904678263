"""Feature-point files: the eri3d JSON format and iBUG ``.pts`` (read and write).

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

``name`` is a non-empty string, unique within the file; ``x``, ``y`` are finite numbers,
pixels with centres at integers (:mod:`eri3d.core.points`). Other keys are ignored.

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
menpo reads them; **1 is subtracted** on reading to reach our convention. 68 points are
named :data:`eri3d.core.points.IBUG68_NAMES`; other counts ``pt_001``, ``pt_002``, ...
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..core.points import FeaturePoints, _image_size, ibug_names
from ..errors import InputError
from .images import write_text
from .jsonfiles import parse_json

__all__ = [
    "load_points",
    "save_points",
    "encode_points",
    "load_mesh_landmarks",
    "resolve_landmarks",
    "load_model_side",
    "MODEL_SIDE_KEY",
]

MODEL_SIDE_KEY = "model_side"
"""Key of a mesh landmarks JSON file (as ``map3d --landmarks auto`` writes it) holding the
model side its points pair with: ``{"note": str, "points": {iBUG name: [x, y, z]}}``, the
detector's points on the face model's template (model frame, metres). Delete it from a
file whose points were moved onto the true iBUG-68 positions by hand."""

FORMAT = "eri3d-points"
VERSION = 1


def _read_text(path: Path, kind: str, suffixes: tuple[str, ...]) -> tuple[str, str]:
    """(UTF-8 text, lower-case suffix) of a ``kind`` file ("points", "landmarks") whose
    suffix must be one of ``suffixes``; InputError naming the file otherwise."""
    suffix = path.suffix.lower()
    if suffix not in suffixes:
        raise InputError(f"{path}: unknown {kind} file type {path.suffix!r}; expected {' or '.join(suffixes)}")
    try:
        return path.read_text(encoding="utf-8"), suffix
    except FileNotFoundError:
        raise InputError(f"{path}: {kind} file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read {kind} file ({exc.__class__.__name__}: {exc})") from None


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
    text, suffix = _read_text(path, "points", (".json", ".pts"))
    points = _parse_json(text, path) if suffix == ".json" else _parse_pts(text, path)
    bad = ~np.all(np.isfinite(points.xy), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{path}: point {i} ({points.names[i]!r}) is {points.xy[i].tolist()}; coordinates must be finite numbers"
        )
    return points


def _parse_json(text: str, path: Path) -> FeaturePoints:
    doc = parse_json(text, path, "points")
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
        try:
            xy.append((float(x), float(y)))
        except OverflowError:  # an integer beyond float range, e.g. 1 followed by 400 zeros
            raise InputError(
                f"{path}: points[{i}] ({name!r}) has a coordinate beyond float range; expected finite numbers"
            ) from None
        names.append(name)
    size = doc.get("image_size")
    size = None if size is None else _image_size(size, f"{path}: image_size")
    return FeaturePoints(tuple(names), np.array(xy, dtype=np.float64).reshape(-1, 2), size)


def _parse_pts(text: str, path: Path) -> FeaturePoints:
    match = re.fullmatch(r"\s*version:\s*(\S+)\s*\n\s*n_points:\s*(\d+)\s*\n\s*\{(.*)\}\s*", text, re.S)
    if match is None:
        raise InputError(
            f"{path}: not a .pts file; expected 'version: 1', 'n_points: N', then N 'x y' lines between '{{' and '}}'"
        )
    n = int(match.group(2))
    rows = [line.split() for line in match.group(3).splitlines() if line.strip()]
    if len(rows) != n:
        raise InputError(f"{path}: header says n_points: {n} but the file has {len(rows)} point lines")
    try:
        xy = np.array([[float(a), float(b)] for a, b in rows]) if rows else np.zeros((0, 2))
    except ValueError:
        bad = next(i for i, r in enumerate(rows) if len(r) != 2 or not all(_is_number(v) for v in r))
        raise InputError(
            f"{path}: point line {bad + 1} is {' '.join(rows[bad])!r}; expected two numbers 'x y'"
        ) from None
    return FeaturePoints(ibug_names(n), xy.reshape(-1, 2) - 1.0)


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def encode_points(points: FeaturePoints, *, image_size=None) -> str:
    """The eri3d JSON text of ``points`` (full precision, so :func:`load_points` returns them
    exactly). ``image_size`` (``(W, H)``) overrides ``points.image_size``; with neither it is null."""
    if not isinstance(points, FeaturePoints):
        raise InputError(f"points: expected FeaturePoints, got {type(points).__name__}")
    size = points.image_size if image_size is None else _image_size(tuple(image_size), "image_size")
    if not np.all(np.isfinite(points.xy)):
        raise InputError("points: refusing to save NaN/Inf coordinates")
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "image_size": None if size is None else list(size),
        "points": [{"name": n, "x": float(x), "y": float(y)} for n, (x, y) in zip(points.names, points.xy)],
    }
    return json.dumps(doc, indent=1) + "\n"


def save_points(path, points: FeaturePoints, *, image_size=None, protect=()) -> Path:
    """Write ``points`` as an eri3d JSON file (:func:`encode_points`), atomically.
    ``protect`` lists paths that must not be overwritten (the inputs of a run)."""
    return write_text(path, encode_points(points, image_size=image_size), protect=protect)


def load_mesh_landmarks(path, mesh=None):
    """Read 3D landmarks of a mesh (for :func:`eri3d.meshes.register_to_model`).

    ``.json``: a list of 68 vertex indices or 68 ``[x, y, z]`` points (iBUG-68 order), or
    an object ``{iBUG name: index or [x, y, z]}`` (a subset; optionally inside
    ``{"landmarks": ...}``). ``.txt``: 68 lines, each a vertex index or ``x y z``
    (``#`` comments and blank lines ignored). Vertex indices are 0-based, in the mesh
    file's own index space (an OBJ's ``v`` lines in file order; glTF and PLY vertex order).
    Returns a list or a dict, as :func:`eri3d.meshes.register.landmark_pairs` takes them;
    names and counts are checked there. With ``mesh`` (the
    :class:`~eri3d.io.meshfiles.MeshData` read from that file), vertex indices are
    resolved to points at once (:func:`resolve_landmarks`; errors name ``path``).
    """
    path = Path(path)
    marks = _read_mesh_landmarks(path)
    return marks if mesh is None else resolve_landmarks(marks, mesh, name=str(path))


def resolve_landmarks(landmarks, mesh, *, name: str = "landmarks"):
    """``landmarks`` (a list, or a dict name -> value) with every vertex index replaced by
    that vertex's position in ``mesh``'s file index space
    (:meth:`~eri3d.io.meshfiles.MeshData.file_positions`: index ``i`` is the file's vertex
    ``i``, e.g. an OBJ's ``i``-th ``v`` line, whatever seams split it into); points and
    other values are passed on as they are (checked by ``landmark_pairs``).

    Raises
    ------
    InputError
        Naming ``name``: an index outside the file's vertices, or on a vertex no face uses.
    """
    positions = mesh.file_positions()
    what = f"the file's {len(positions)} vertices" + (
        f" ({Path(mesh.source).name}'s v lines)" if getattr(mesh, "source", None) is not None else ""
    )

    def one(key, value):
        a = np.asarray(value) if isinstance(value, (int, float, np.integer, np.floating)) else None
        if a is None or isinstance(value, bool) or not (a.dtype.kind in "iu" or float(a).is_integer()):
            return value
        i = int(a)
        label = f"landmark {key!r}" if isinstance(key, str) else f"landmark {key}"
        if not 0 <= i < len(positions):
            raise InputError(f"{name}: {label} is vertex index {i}, outside {what} (0..{len(positions) - 1})")
        if not np.all(np.isfinite(positions[i])):
            raise InputError(f"{name}: {label} is vertex index {i}, a vertex no face of the mesh uses")
        return positions[i].tolist()

    if isinstance(landmarks, dict):
        return {k: one(k, v) for k, v in landmarks.items()}
    if isinstance(landmarks, np.ndarray) and landmarks.ndim == 2:
        return landmarks
    return [one(i, v) for i, v in enumerate(list(landmarks))]


def _read_mesh_landmarks(path: Path):
    text, suffix = _read_text(path, "landmarks", (".json", ".txt"))
    if suffix == ".json":
        doc = parse_json(text, path, "landmarks")
        if isinstance(doc, dict) and "landmarks" in doc:
            doc = doc["landmarks"]
        if not isinstance(doc, (list, dict)):
            raise InputError(f"{path}: expected a list of 68 landmarks or an object {{name: index or [x, y, z]}}")
        return doc
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        fields = line.split()
        if len(fields) not in (1, 3) or not all(_is_number(f) for f in fields):
            raise InputError(f"{path}: line {number} is {line!r}; expected a vertex index or 'x y z'")
        rows.append(
            int(fields[0]) if len(fields) == 1 and float(fields[0]).is_integer() else [float(f) for f in fields]
        )
    return rows


def load_model_side(path) -> np.ndarray | None:
    """The model-side points of a mesh landmarks file (:data:`MODEL_SIDE_KEY`): (68, 3)
    float64, model frame, metres, NaN for a name it lacks; ``None`` when the file has none
    (its points pair with the model's landmark vertices)."""
    from ..core.points import IBUG68_NAMES

    path = Path(path)
    if path.suffix.lower() != ".json":
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None  # load_mesh_landmarks says what is wrong with it
    side = doc.get(MODEL_SIDE_KEY) if isinstance(doc, dict) else None
    if side is None:
        return None
    points = side.get("points") if isinstance(side, dict) else None
    if not isinstance(points, dict):
        raise InputError(f'{path}: {MODEL_SIDE_KEY!r} must be {{"points": {{name: [x, y, z]}}}}')
    out = np.full((68, 3), np.nan)
    for name, xyz in points.items():
        ok = isinstance(xyz, list) and len(xyz) == 3
        ok = ok and all(isinstance(c, (int, float)) and not isinstance(c, bool) and np.isfinite(c) for c in xyz)
        if name not in IBUG68_NAMES or not ok:
            raise InputError(
                f"{path}: {MODEL_SIDE_KEY}.points[{name!r}] = {xyz!r}; expected an iBUG-68 name and [x, y, z]"
            )
        out[IBUG68_NAMES.index(name)] = np.asarray(xyz, dtype=np.float64)
    return out
