"""Per-blendshape ERIs of the user's own rig, in the rig's own UVs (issue 23, item 2).

A rig (:func:`eri3d.io.rigs.read_rig`: a neutral and one displacement ``d_i`` per shape)
is baked in its own UV layout: :func:`eri3d.meshes.unwrap.prepare_user_mesh` keeps the
file's UDIM tiles, one block of the working atlas per tile of each texture set, so a map
texel is the same surface point in every shape (the shapes share the neutral's topology).
``E(X)`` is the Lambert irradiance per texel of the neutral's surface moved by ``X``, under
:data:`~eri3d.texture.wrinklemaps.CANONICAL_RIG` (normals welded over the file's vertices,
so UV seams cast no seams in the shading).

What a map means (not double counting)
--------------------------------------
An engine shows a morph target's geometry *and* a map; whatever shading the geometry
already produces must not be in the map again. Two kinds (``kind``):

* ``"detail"`` (default): the exported morph is the shape's low-frequency part
  ``s(d_i)``, the displacement diffused over the surface (:func:`smooth_deltas`: the heat
  equation ``(M - t L) s = M d`` with libigl's cotangent Laplacian ``L`` and Voronoi mass
  ``M``: one backward-Euler step of the heat equation over ``t = sigma^2 / 2``, ``sigma =
  smoothing`` x the mean edge length, whose kernel (screened Poisson, not a Gaussian) has a
  width of about ``sigma``). The map is the shading the smooth
  morph lacks, the detail ERI of use (b) of :mod:`eri3d.texture.mapping`::

      log R_i = log E(neutral + d_i) - log E(neutral + s(d_i))

  A lit render of the smooth morph times ``R_i`` is the full shape's shading, exactly in
  texture space at weight 1 (``E(n + s(d_i)) R_i = E(n + d_i)`` texel by texel); at other
  weights and in combinations the maps compose as the built-in wrinkle maps do,
  ``R(w) = exp(sum_i w_i log R_i)`` (:func:`eri3d.texture.wrinklemaps.compose`), which is
  an approximation, measured by :func:`texture_scores`. This is the built-in path's
  design (smooth morph + wrinkle ERI over it) for a rig whose detail is in its geometry.
* ``"full"``: the exported morph is the whole ``d_i`` and the map is the paper's ERI of
  the shape against the neutral, ``log R_i = log E(neutral + d_i) - log E(neutral)``: the
  geometry moves, the shading change lives in the map, for **unlit** display
  (appearance use (a)): ``colour = albedo x E(neutral) x R(w)``, the neutral's shading
  baked into the base colour (the GLB's ``baseColorTexture``; the recipe says
  ``"use": "appearance"``). Lit, it would count the shading twice.

``smoothing = 0`` with ``kind="detail"`` gives maps of exactly 0 (the morph is the whole
shape); use ``kind="full"`` for the full morphs.

Arrays: log maps float32 (K, N, N) over the atlas (N = ``layout.size``), 0 on invalid
texels (uncovered or dark), gutters filled block by block; morphs (K, V, 3) float32 in the
prepared mesh's vertex order and the rig's units.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry.mesh import TexturedMesh
from ..io.rigs import Rig
from ..render.lights import Light
from ..texture.wrinklemaps import CANONICAL_AMBIENT, CANONICAL_RIG, WrinkleMaps, _log_ratio, _shading
from .unwrap import UserMesh, prepare_user_mesh

__all__ = [
    "KINDS",
    "DEFAULT_SMOOTHING",
    "RigMaps",
    "smooth_deltas",
    "bake_rig_maps",
    "shape_weights",
    "texture_scores",
]

KINDS = ("detail", "full")
DEFAULT_SMOOTHING = 3.0
"""Width of the low-pass (``sigma``) in mean edge lengths of the rig's surface."""


def _welded(user: UserMesh) -> tuple[np.ndarray, np.ndarray]:
    """(weld (V,) int64 compact file-vertex id of each prepared vertex, first (W,) a prepared
    vertex of each id): the surface welded over the file's own vertices."""
    file_index = user.source.file_vertex[user.source_vertex]
    ids, weld = np.unique(file_index, return_inverse=True)
    first = np.empty(len(ids), np.int64)
    first[weld[::-1]] = np.arange(len(weld))[::-1]
    return weld.reshape(-1), first


def _normals(vertices: np.ndarray, faces: np.ndarray, weld: np.ndarray) -> np.ndarray:
    """(V, 3) area-weighted unit normals on the surface welded by ``weld``."""
    fn = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    acc = np.zeros((int(weld.max()) + 1, 3))
    for k in range(3):
        np.add.at(acc, weld[faces[:, k]], fn)
    n = acc[weld]
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.where(length > 0, length, 1.0), [0.0, 0.0, 1.0])


def smooth_deltas(vertices, faces, deltas: np.ndarray, smoothing: float) -> np.ndarray:
    """The low-frequency part of per-vertex displacements on a welded surface.

    Parameters
    ----------
    vertices : (W, 3) float     the neutral surface (any units), every vertex used by a face.
    faces : (F, 3) int
    deltas : (K, W, 3) float    displacements in the same units.
    smoothing : float           ``sigma`` in mean edge lengths (>= 0; 0 returns the input).

    Returns
    -------
    (K, W, 3) float64: one implicit heat step ``(M - t L) s = M d``, ``t = sigma^2 / 2``
    (libigl's cotangent Laplacian and Voronoi mass matrix; module docstring). Linear in
    ``d``, so ``s(sum_i w_i d_i) = sum_i w_i s(d_i)``.
    """
    import igl
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    d = np.asarray(deltas, np.float64)
    if not (np.isfinite(smoothing) and smoothing >= 0):
        raise InputError(f"smoothing: {smoothing!r}; expected a width >= 0 in mean edge lengths")
    if smoothing == 0 or len(d) == 0:
        return d.copy()
    v = np.ascontiguousarray(vertices, np.float64)
    f = np.ascontiguousarray(faces, np.int64)
    edges = np.concatenate([v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 1]], v[f[:, 0]] - v[f[:, 2]]])
    sigma = float(smoothing) * float(np.linalg.norm(edges, axis=1).mean())
    lap = igl.cotmatrix(v, f)
    mass = igl.massmatrix(v, f, igl.MASSMATRIX_TYPE_VORONOI)
    floor = 1e-12 * float(mass.diagonal().mean())  # vertices of degenerate triangles only
    mass = mass + sp.identity(len(v), format="csc") * floor
    solve = splu((mass - 0.5 * sigma**2 * lap).tocsc()).solve
    k, w = d.shape[:2]
    rhs = mass @ np.moveaxis(d, 0, 1).reshape(w, 3 * k)
    return np.moveaxis(solve(rhs).reshape(w, k, 3), 1, 0)


@dataclass(frozen=True, eq=False)
class RigMaps:
    """A rig's baked maps (module docstring).

    Attributes
    ----------
    rig : Rig
    user : UserMesh                 the neutral prepared in its own UVs (tiles kept).
    kind : {"detail", "full"}
    smoothing : float               ``sigma`` in mean edge lengths (detail kind).
    maps : WrinkleMaps              ``names`` the rig's shape names (as in its files),
        ``log_ratio`` (K, N, N) float32, ``valid`` (N, N), gains 1.
    morphs : (K, V, 3) float32      the exported morph of each shape (prepared vertices).
    full : (K, V, 3) float32        each shape's whole displacement.
    neutral_shading : (N, N) float32    ``E(neutral)`` per texel, one channel (the lights
        are white), 0 outside the charts.
    lights, ambient : the baking rig.
    """

    rig: Rig
    user: UserMesh
    kind: str
    smoothing: float
    maps: WrinkleMaps
    morphs: np.ndarray
    full: np.ndarray
    neutral_shading: np.ndarray
    lights: tuple = CANONICAL_RIG
    ambient: tuple = CANONICAL_AMBIENT

    @property
    def names(self) -> tuple:
        return self.maps.names

    def mesh(self, weights: Mapping[str, float], *, full: bool) -> TexturedMesh:
        """The prepared neutral moved by the shapes at ``weights`` (``{shape name: w}``,
        :func:`shape_weights`): the whole displacements (``full``) or the exported morphs,
        with welded normals and the rig's texture."""
        w = np.array([float(weights.get(n, 0.0)) for n in self.names])
        d = np.tensordot(w, (self.full if full else self.morphs).astype(np.float64), axes=1) if len(w) else 0.0
        base = self.user.mesh
        v = base.vertices + d
        weld, _ = _welded(self.user)
        return TexturedMesh(v, base.faces, base.uv, _normals(v, base.faces, weld), base.texture)

    def shading(self, weights: Mapping[str, float], *, full: bool) -> np.ndarray:
        """(N, N) float64 ``E`` of :meth:`mesh` per texel (one channel; 0 outside the charts)."""
        return _shading(self.mesh(weights, full=full), self.user.uvmap, self.lights, self.ambient) / 3.0


def shape_weights(rig: Rig, weights: Mapping[str, float]) -> dict[str, float]:
    """``{shape name: weight}`` of ARKit-named ``weights`` (a weight of an unsided
    blendshape drives both halves of a rig that splits it, as :meth:`Rig.displacement`)."""
    return {shape: float(weights[name]) for shape, (name, _side) in rig.keys.items() if weights.get(name, 0.0)}


def bake_rig_maps(
    rig: Rig,
    *,
    texture_size: int = 1024,
    kind: str = "detail",
    smoothing: float = DEFAULT_SMOOTHING,
    names: Sequence[str] | None = None,
    user: UserMesh | None = None,
    lights: Sequence[Light] = CANONICAL_RIG,
    ambient=CANONICAL_AMBIENT,
) -> RigMaps:
    """Bake one map per shape of ``rig`` in its own UVs (see the module docstring).

    Parameters
    ----------
    rig : Rig
    texture_size : int      texels per tile side.
    kind : {"detail", "full"}
    smoothing : float       ``sigma`` of the detail kind's low-pass, in mean edge lengths.
    names : the rig's shapes to bake (default all, in the rig's order).
    user : the neutral already prepared (:func:`~eri3d.meshes.unwrap.prepare_user_mesh`).
    lights, ambient : the baking rig (default the canonical one).
    """
    if kind not in KINDS:
        raise InputError(f"kind: {kind!r}; expected one of {', '.join(KINDS)}")
    names = tuple(rig.deltas) if names is None else tuple(names)
    for n in names:
        if n not in rig.deltas:
            raise InputError(f"names: {n!r} is no shape of {rig.source}; it has {', '.join(rig.deltas)}")
    if not names:
        raise InputError(f"names: no shapes of {rig.source} to bake")
    user = prepare_user_mesh(rig.neutral, texture_size) if user is None else user
    weld, first = _welded(user)
    full = np.stack([rig.deltas[n][user.source_vertex] for n in names])
    if kind == "detail":
        # the surface welded over the file's vertices: seams do not cut the low-pass
        sw = smooth_deltas(user.mesh.vertices[first], weld[user.mesh.faces], full[:, first], smoothing)
        morphs = sw[:, weld]
    else:
        morphs = full
    morphs32, full32 = morphs.astype(np.float32), full.astype(np.float32)
    base, uvmap, cov = user.mesh, user.uvmap, user.uvmap.coverage
    lights = tuple(lights)
    ambient = tuple(float(a) for a in ambient)

    def shade(d):
        v = base.vertices + d
        return _shading(TexturedMesh(v, base.faces, base.uv, _normals(v, base.faces, weld)), uvmap, lights, ambient)

    neutral = shade(0.0)
    logs, valid = [], cov.copy()
    for k in range(len(names)):
        num = shade(full32[k].astype(np.float64))
        den = neutral if kind == "full" else shade(morphs32[k].astype(np.float64))
        lr, ok = _log_ratio(num, den, cov)
        logs.append(lr)
        valid &= ok
    log_ratio = np.stack(logs)
    filled = user.fill_gutters(np.moveaxis(log_ratio, 0, -1))  # no bilinear tap reads an unset gutter
    log_ratio = np.ascontiguousarray(np.moveaxis(filled, -1, 0), np.float32)
    maps = WrinkleMaps(names, log_ratio, valid, np.ones(len(names)), {}, "rig", 0)
    return RigMaps(
        rig, user, kind, float(smoothing if kind == "detail" else 0.0), maps, morphs32, full32,
        (neutral / 3.0).astype(np.float32), lights, ambient,
    )  # fmt: skip


def _psnr(a, b, mask) -> float | None:
    if not mask.any():
        return None
    mse = float(np.mean((a[mask] - b[mask]) ** 2))
    return float("inf") if mse == 0 else float(10.0 * np.log10(1.0 / mse))


def texture_scores(rm: RigMaps, weights: Mapping[str, float], *, region=None) -> dict:
    """Texture-space scores at shape ``weights``: PSNR (dB, linear irradiance, data range
    1) against the full shapes' shading ``E(n + sum w d)`` of the baseline (detail: the
    exported morphs' ``E``; full: the neutral's) and of the baseline times the composed
    maps, over ``region`` ((N, N) bool, default: the valid texels where the shapes move
    the surface by more than 1 % of their largest motion), and the texel count."""
    from ..texture.wrinklemaps import compose

    truth = rm.shading(weights, full=True)
    base = rm.neutral_shading.astype(np.float64) if rm.kind == "full" else rm.shading(weights, full=False)
    r = compose(rm.maps, weights)
    if region is None:
        w = np.array([float(weights.get(n, 0.0)) for n in rm.names])
        motion = np.linalg.norm(np.tensordot(w, rm.full.astype(np.float64), axes=1), axis=1)
        moved = rm.user.uvmap.interpolate(motion[:, None])[..., 0]
        region = rm.maps.valid & (moved > 0.01 * max(float(motion.max()), 1e-30))
    return {
        "psnr_baseline": _psnr(base, truth, region),
        "psnr_maps": _psnr(base * r, truth, region),
        "max_abs_error_maps": float(np.abs(base * r - truth)[region].max(initial=0.0)),
        "texels": int(region.sum()),
    }
