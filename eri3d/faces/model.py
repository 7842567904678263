"""Face model: MakeHuman heads (CC0) with named identities, ARKit expressions and wrinkles.

The data are read from ``assets/face_model.npz`` (built by ``scripts/build/build_assets.py``;
override the directory with the environment variable ``ERI3D_ASSETS``). Nothing is
downloaded at run time.

Invariants (tested in ``tests/test_faces.py``)
-----------------------------------------------
* For a given ``subdivisions`` level every mesh has the same vertex count, vertex order,
  triangles and UVs, whatever the identity, expression or wrinkles: vertex ``i`` is the
  same surface point on every face, and all faces share one UV layout.
* Vertices of a coarser level keep their index at finer levels (new vertices are appended),
  so landmark vertex indices hold at every level.
* Meshes are in metres, +Y up, the face looks along +Z. One fixed offset (the neutral
  default head's bounding-box centre) is subtracted for every identity, so identities
  differ naturally in size and shape; macro targets (sex, age, ethnicity, body weight) have
  their mean translation over the head removed (body height is not a face property).
* Normals are computed on the welded surface, so UV-seam duplicates carry identical normals
  and wrinkle displacement along them opens no cracks.

An *identity* is a weighted mix of MakeHuman targets: macros (``gender`` 0 = female ..
1 = male, ``age`` 0.5 = 25 years .. 1 = 90 years, ``african``/``asian``/``caucasian``
proportions, ``weight`` 0 = thin .. 1 = heavy) plus shape targets (``nose-hump-incr``: 0..1,
...). An *expression* is a dict ``{ARKit blendshape: weight in [0, 1]}``, a preset name,
or a list of them (composed by adding weights, saturating at 1).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..core.raster import interpolate, rasterize
from ..errors import InputError
from ..geometry.mesh import TexturedMesh
from ..geometry.subdivision import SubdividedTopology, loop_subdivide, vertex_normals
from ..io.assets import assets_dir
from .landmarks import LANDMARK_NAMES, find_landmarks
from .presets import EXPRESSIONS, IDENTITIES, check_name, compose_expressions
from .wrinkles import DEFAULT_AGE, WrinkleTerms, wrinkle_terms

DEFAULT_MACROS = {"gender": 0.5, "age": 0.5, "african": 1 / 3, "asian": 1 / 3, "caucasian": 1 / 3, "weight": 0.5}
MACRO_RANGES = {
    "gender": (0.0, 1.0),
    "age": (0.5, 1.0),
    "african": (0.0, 1.0),
    "asian": (0.0, 1.0),
    "caucasian": (0.0, 1.0),
    "weight": (0.0, 1.0),
}


def _macro_weights(macros: dict) -> dict[str, float]:
    """MakeHuman macro target weights for gender/age/ethnicity/body weight (muscle average)."""
    for k, v in macros.items():
        check_name("macro", k, MACRO_RANGES)
        lo, hi = MACRO_RANGES[k]
        if not lo <= v <= hi:
            raise InputError(f"macro {k!r}={v} outside [{lo}, {hi}]")
    m = {**DEFAULT_MACROS, **macros}
    eth = np.array([m["african"], m["asian"], m["caucasian"]])
    if eth.sum() <= 0:
        raise InputError("macros african + asian + caucasian must be > 0")
    eth = eth / eth.sum()
    sex = {"female": 1 - m["gender"], "male": m["gender"]}
    age = {"young": 1 - 2 * (m["age"] - 0.5), "old": 2 * (m["age"] - 0.5)}
    w = m["weight"]
    body = {"min": max(0.0, 1 - 2 * w), "average": 1 - abs(2 * w - 1), "max": max(0.0, 2 * w - 1)}
    out = {}
    for g, gw in sex.items():
        for a, aw in age.items():
            for r, rw in zip(("african", "asian", "caucasian"), eth):
                out[f"{r}-{g}-{a}"] = rw * gw * aw
            for b, bw in body.items():
                out[f"universal-{g}-{a}-averagemuscle-{b}weight"] = gw * aw * bw
    return out


@dataclass(frozen=True, eq=False)
class ShapeSpace:
    """The model's identity targets as a linear basis (:meth:`FaceModel.shape_space`).

    ``names`` (T,) target names; ``deltas`` (T, W0, 3) float64 metres, per welded base
    vertex; ``default`` (T,) float64 the ``"default"`` identity's weight of each (macro
    weights of the default sliders, 0 for shape targets). Every weight lies in [0, 1].
    """

    names: tuple[str, ...]
    deltas: np.ndarray
    default: np.ndarray


@dataclass(frozen=True)
class _Level:
    topology: SubdividedTopology
    uv: np.ndarray  # (N, 2)
    part: np.ndarray  # (N,) part index of each split vertex (nearest-base rule)


class FaceModel:
    """Identities x expressions of the MakeHuman head; see the module docstring.

    Attributes
    ----------
    identity_names, expression_names, blendshape_names : tuple[str, ...]
    part_names : tuple[str, ...]   ``skin``, ``mouth_cavity``, ``eye_left``, ...
    """

    def __init__(self, directory: Path):
        data = np.load(directory / "face_model.npz")
        meta = json.loads((directory / "face_model.json").read_text())
        self._base = data["base_vertices"].astype(np.float64)
        self._weld = data["weld"].astype(np.int64)
        self._faces = data["faces"].astype(np.int64)
        self._uv = data["uv"].astype(np.float64)
        self._part = data["part"].astype(np.int64)
        self.mirror = data["mirror"].astype(np.int64)
        self.part_names = tuple(meta["parts"])
        off, idx, delta = data["target_offsets"], data["target_index"], data["target_delta"]
        step = float(meta["units"]["target_delta"].split()[3])
        self._targets: dict[tuple[str, str], np.ndarray] = {}
        welded_part = np.zeros(len(self._base), np.int64)
        welded_part[self._weld] = self._part
        mouth = np.flatnonzero(np.isin(welded_part, [self.part_names.index("teeth"), self.part_names.index("tongue")]))
        skin = np.flatnonzero(welded_part == 0)
        gums = skin[cKDTree(self._base[skin]).query(self._base[mouth])[1]]
        for i, t in enumerate(meta["targets"]):
            d = np.zeros_like(self._base)
            d[idx[off[i] : off[i + 1]]] = delta[off[i] : off[i + 1]] * step
            if t["category"] == "macro":
                d -= d.mean(axis=0)
            elif t["category"] != "arkit" and not d[mouth].any():
                d[mouth] = d[gums]  # shape targets leave teeth and tongue behind: carry them with the lips
            self._targets[(t["category"], t["name"])] = d
        self.blendshape_names = tuple(n for c, n in self._targets if c == "arkit")
        self.shape_target_names = tuple(n for c, n in self._targets if c not in ("arkit", "macro"))
        self.identity_names = tuple(IDENTITIES)
        self.expression_names = tuple(EXPRESSIONS)
        default = self._base + self._macro_delta({})
        skin = self._weld[self._part == 0]
        lo, hi = default[skin].min(0), default[skin].max(0)
        self.offset = np.round(0.5 * (lo + hi), 4)  # metres, fixed for every identity
        self._identity_cache: dict[str, np.ndarray] = {}
        self._landmarks = None

    # -- identities and expressions (base resolution, welded vertices) ---------------
    def _macro_delta(self, macros: dict) -> np.ndarray:
        d = np.zeros_like(self._base)
        for name, w in _macro_weights(macros).items():
            t = self._targets.get(("macro", name))
            if t is not None and w:  # targets that do not touch the head were not stored
                d += w * t
        return d

    def identity_vertices(self, identity="default") -> np.ndarray:
        """Welded base-resolution vertices (W0, 3) float64, metres, of a named or given identity.

        ``identity`` is a name in :attr:`identity_names`, ``"default"`` (MakeHuman's default
        human) or a dict ``{"macros": {...}, "shape": {target: weight in [0, 1]}}``.
        """
        key = identity if isinstance(identity, str) else None
        if key is not None and key in self._identity_cache:
            return self._identity_cache[key]
        spec = _identity_spec(identity)
        v = self._base + self._macro_delta(spec.get("macros", {}))
        for name, w in spec.get("shape", {}).items():
            check_name("shape target", name, self.shape_target_names)
            if not 0.0 <= w <= 1.0:
                raise InputError(f"shape target {name!r} weight {w} outside [0, 1]")
            v = v + w * self._targets[(_category(name, self._targets), name)]
        v = v - self.offset
        if key is not None:
            self._identity_cache[key] = v
        return v

    @lru_cache(maxsize=1)
    def shape_space(self) -> ShapeSpace:
        """The identities' linear span (cached): every macro and shape target as a column,
        the ``"default"`` identity's weights, and each weight's range [0, 1]
        (:class:`ShapeSpace`). ``identity_vertices("default") + shape_space().deltas``
        weighted by ``weights - default`` is any identity (the macros taken one target at a
        time, a superset of what the six macro sliders reach)."""
        defaults = _macro_weights({})
        keys = [k for k in self._targets if k[0] != "arkit"]
        deltas = np.stack([self._targets[k] for k in keys])
        default = np.array([defaults.get(n, 0.0) if c == "macro" else 0.0 for c, n in keys])
        return ShapeSpace(tuple(n for _, n in keys), deltas, default)

    def identity_age(self, identity="default") -> float:
        """The ``age`` macro (0.5 = 25 years .. 1 = 90 years) of a named or given identity,
        :data:`eri3d.faces.wrinkles.DEFAULT_AGE` where it sets none; it sets the depth and
        width of the expression wrinkles (:func:`eri3d.faces.wrinkles.age_scales`)."""
        spec = _identity_spec(identity)
        age = spec.get("macros", {}).get("age", DEFAULT_AGE)
        lo, hi = MACRO_RANGES["age"]
        if not (isinstance(age, (int, float, np.floating)) and lo <= age <= hi):
            raise InputError(f"macro 'age'={age!r} outside [{lo}, {hi}]")
        return float(age)

    def identity_tone(self, identity: str) -> str:
        """The skin tone (:data:`eri3d.faces.albedo.SKIN_TONES_SRGB`) of a built-in identity."""
        check_name("identity", identity, IDENTITIES)
        return IDENTITIES[identity]["tone"]

    def expression_weights(self, expression) -> dict[str, float]:
        """Validated ``{blendshape: weight}`` for a preset name, a dict, or a list of them."""
        if isinstance(expression, (list, tuple)):
            weights = compose_expressions(*expression)
        elif isinstance(expression, str):
            check_name("expression", expression, EXPRESSIONS)
            weights = dict(EXPRESSIONS[expression])
        elif isinstance(expression, dict):
            weights = {k: float(v) for k, v in expression.items()}
        else:
            raise InputError(f"expression must be a name, a dict or a list, got {type(expression).__name__}")
        for k, w in weights.items():
            check_name("blendshape", k, self.blendshape_names)
            if not (np.isfinite(w) and 0.0 <= w <= 1.0):
                raise InputError(f"blendshape {k!r} weight {w} outside [0, 1]")
        return weights

    def expression_delta(self, expression) -> np.ndarray:
        """Welded base-resolution displacement (W0, 3) metres of an expression."""
        d = np.zeros_like(self._base)
        for k, w in self.expression_weights(expression).items():
            d += w * self._targets[("arkit", k)]
        return d

    # -- subdivided meshes -----------------------------------------------------------
    @lru_cache(maxsize=4)
    def level(self, subdivisions: int) -> _Level:
        """Topology, UVs and part labels at a subdivision level (cached)."""
        if not isinstance(subdivisions, (int, np.integer)) or not 0 <= subdivisions <= 3:
            raise InputError(f"subdivisions must be an integer in 0..3, got {subdivisions!r}")
        topo = loop_subdivide(self._faces, self._weld, int(subdivisions))
        uv = topo.uv_matrix @ self._uv
        # a new vertex takes the part of its first contributing base vertex
        first = topo.uv_matrix.indices[topo.uv_matrix.indptr[:-1]]
        return _Level(topo, uv, self._part[first])

    @lru_cache(maxsize=4)
    def canonical_positions(self, subdivisions: int = 2) -> np.ndarray:
        """Welded positions (W, 3) of the neutral default head: the frame wrinkles and
        albedo regions are defined in (metres, centred like every mesh)."""
        return self.level(subdivisions).topology.position_matrix @ self.identity_vertices("default")

    def mesh(
        self, identity="default", expression="neutral", *, wrinkles=True, subdivisions=2, albedo=None
    ) -> TexturedMesh:
        """A head mesh for one identity and expression.

        Parameters
        ----------
        identity : str or dict      see :meth:`identity_vertices`.
        expression : str, dict or list   see :meth:`expression_weights`.
        wrinkles : bool             add the expression wrinkles (:mod:`eri3d.faces.wrinkles`),
            displaced along the welded normals of the smooth subdivided surface, deeper
            and wider with the identity's age (:meth:`identity_age`).
        subdivisions : int in 0..3  Loop subdivision levels (2: about 77k vertices).
        albedo : (H, W, 3) float32 or None   linear albedo in this model's UV layout.
        """
        weights = self.expression_weights(expression)
        lv = self.level(subdivisions)
        base = self.identity_vertices(identity) + self.expression_delta(weights)
        pos = lv.topology.position_matrix @ base
        welded_faces = lv.topology.weld[lv.topology.faces]
        normals = vertex_normals(pos, welded_faces)
        if wrinkles and weights:
            h = self.wrinkle_terms(subdivisions, self.identity_age(identity)).displacement(weights)
            if np.any(h):
                pos = pos + h[:, None] * normals
                normals = vertex_normals(pos, welded_faces)
        w = lv.topology.weld
        return TexturedMesh(pos[w], lv.topology.faces, lv.uv, normals[w], albedo)

    @lru_cache(maxsize=4)
    def texel_map(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        """What each texel of a ``size`` x ``size`` texture shows, in this model's UV layout.

        Returns
        -------
        positions : (H, W, 3) float64   canonical position (metres) at each texel centre,
            interpolated over the base triangles; 0 on texels no triangle covers.
        part : (H, W) int64   part index (:attr:`part_names`), -1 on uncovered texels.
        """
        if not isinstance(size, (int, np.integer)) or not 8 <= size <= 8192:
            raise InputError(f"texture size must be an integer in 8..8192, got {size!r}")
        lv = self.level(0)
        # texel centre convention: (row, col) = ((1 - v) H - 0.5, u W - 0.5); rule: eri3d.core.raster
        xy = np.c_[self._uv[:, 0] * size - 0.5, (1 - self._uv[:, 1]) * size - 0.5]
        faces = lv.topology.faces
        face_id, bary = rasterize(xy[faces], (size, size))
        canon = self.canonical_positions(0)[lv.topology.weld]
        positions = interpolate(face_id, bary, faces, canon)
        covered = face_id >= 0
        part = np.full((size, size), -1, np.int64)
        corner = np.argmax(bary[covered], axis=1)
        part[covered] = self._part[faces[face_id[covered], corner]]
        return positions, part

    @property
    def landmark_names(self) -> tuple[str, ...]:
        return LANDMARK_NAMES

    @property
    def landmark_indices(self) -> np.ndarray:
        """Vertex indices (68,) of the landmarks, valid on every mesh of this model."""
        if self._landmarks is None:
            self._landmarks = find_landmarks(self)
        return self._landmarks

    def landmarks(self, mesh: TexturedMesh) -> np.ndarray:
        """World positions (68, 3) float64 metres of the landmarks on ``mesh`` (from :meth:`mesh`)."""
        if len(mesh.vertices) not in {self.level(k).uv.shape[0] for k in range(4)}:
            raise InputError(
                f"landmarks: mesh has {len(mesh.vertices)} vertices; expected a mesh made by this FaceModel"
            )
        return mesh.vertices[self.landmark_indices]

    @lru_cache(maxsize=8)
    def wrinkle_terms(self, subdivisions: int = 2, age: float = DEFAULT_AGE) -> WrinkleTerms:
        """The weight-independent part of the wrinkles at a level and age (cached):
        :func:`eri3d.faces.wrinkles.wrinkle_terms` of the canonical welded positions."""
        return wrinkle_terms(self.canonical_positions(subdivisions), self.welded_part(subdivisions), age=float(age))

    @lru_cache(maxsize=4)
    def welded_part(self, subdivisions: int) -> np.ndarray:
        """Part index (W,) of each welded vertex at a level."""
        lv = self.level(subdivisions)
        out = np.zeros(lv.topology.position_matrix.shape[0], np.int64)
        out[lv.topology.weld] = lv.part
        return out


def _identity_spec(identity) -> dict:
    """The ``{"macros": ..., "shape": ...}`` of a built-in name, ``"default"`` or a dict."""
    if isinstance(identity, str):
        if identity != "default":
            check_name("identity", identity, IDENTITIES)
        return IDENTITIES.get(identity, {})
    if isinstance(identity, dict):
        return identity
    raise InputError(f"identity must be a name or a dict, got {type(identity).__name__}")


def _category(name: str, targets) -> str:
    return next(c for c, n in targets if n == name)


@lru_cache(maxsize=2)
def _load(directory: str) -> FaceModel:
    return FaceModel(Path(directory))


def load_face_model(assets_dir_=None) -> FaceModel:
    """The face model from ``assets_dir_`` (default: see :func:`assets_dir`), cached per directory."""
    return _load(str(assets_dir(assets_dir_)))
