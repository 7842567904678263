"""Per-blendshape wrinkle maps from detail ERIs, composed at any weights (issue 14).

Game and film rigs blend hand-painted wrinkle maps by blendshape weights. Here they are
baked from geometry: for every blendshape ``i`` that creases (drives some wrinkle of
:data:`eri3d.faces.wrinkles.WRINKLES` at weight 1; :func:`creasing_blendshapes`) the
*detail ERI* (use (b) of :mod:`eri3d.texture.mapping`)

    R_i = E(smooth blendshape i at weight 1 + its wrinkles) / E(smooth blendshape i at weight 1)

per texel, E the Lambert irradiance under :data:`CANONICAL_RIG` (:func:`bake_wrinkle_maps`),
and its log ``log R_i`` (0 on invalid texels, and exactly 0 wherever the wrinkles do not
reach, since they have compact support). At weights ``w`` the maps compose as

    R(w) = exp(sum_i s_i(w_i) log R_i)                                     (:func:`compose`)

with ``s_i(w) = w`` (``"product"``: the product of ratios R_i^{w_i}) or ``s_i(w) =
min(1, g_i w)`` (``"saturating"``: ``g_i`` the largest gain with which blendshape ``i``
drives a wrinkle, mirroring the drivers' ``min(1, gain * weight)``). Both give exactly 1
at all-zero weights and exactly ``R_i`` for blendshape ``i`` alone at weight 1. Optional
pairwise corrections ``C_ij = log R_ij - log R_i - log R_j`` (``R_ij`` baked at ``i`` and
``j`` both at 1) add ``s_i s_j C_ij``: they remove what the product gets wrong where two
blendshapes drive one crease (the drivers take the *max* of their gains, so the product
double-counts) or where creases overlap.

The maps are applied as a shaded model's albedo multiplier: ``albedo' = R(w) x albedo`` on
B's smooth geometry at ``w``, rendered under the same lights as the bake.

**Normal-map deltas** (:func:`bake_normal_deltas`): per texel, the wrinkled unit normal in
the smooth surface's tangent frame ``(T, B, N)``: ``T``, ``B`` from the UV derivatives of
the smooth positions (per triangle, ``dP/du``, ``dP/dv``), Gram-Schmidt-orthonormalised
against the smooth shading normal ``N`` (right-handed, ``B = N x T`` flipped to follow
``dP/dv``). Unlike the ERI, which is a ratio of shadings under one rig, the normal map
relights under any rig (:func:`relight_comparison`).

Canonical rig (:data:`CANONICAL_RIG`): white directional lights, a key from the upper
left front, a fill from the right and a top light, ambient 0.05: every front-facing
texel of the face receives some light, so the ratio is defined on the whole face.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core.lambert import raster_irradiance
from ..errors import InputError
from ..faces.wrinkles import WRINKLES
from ..geometry.mesh import TexturedMesh
from ..render.lights import DirectionalLight, Light
from .bake import lambert_irradiance, light_arrays
from .rasterize import UVMap, uv_rasterize

__all__ = [
    "CANONICAL_RIG",
    "CANONICAL_AMBIENT",
    "RELIGHT_RIG",
    "RELIGHT_AMBIENT",
    "WrinkleMaps",
    "creasing_blendshapes",
    "blendshape_gain",
    "bake_wrinkle_maps",
    "compose",
    "add_pair_correction",
    "tangent_frames",
    "bake_normal_deltas",
    "apply_normal_deltas",
    "relight_comparison",
    "composition_error",
    "compose_normals",
    "relit_composition_error",
    "family_regions",
]

CANONICAL_RIG: tuple[Light, ...] = (
    DirectionalLight(direction=(0.45, -0.55, -1.0), intensity=0.7),  # key: upper left, front
    DirectionalLight(direction=(-0.7, -0.1, -1.0), intensity=0.3),  # fill from the right
    DirectionalLight(direction=(0.0, -1.0, -0.35), intensity=0.25),  # top
)
"""The baking rig of the wrinkle maps: three white directional lights (see module docstring)."""
CANONICAL_AMBIENT = (0.05, 0.05, 0.05)
"""Ambient irradiance (linear RGB) of the baking rig."""

RELIGHT_RIG: tuple[Light, ...] = (
    DirectionalLight(direction=(-0.9, 0.15, -0.45), intensity=0.8),  # raking light from the subject's right, low
    DirectionalLight(direction=(0.3, 0.8, -0.6), intensity=0.25),  # from below left
)
"""A rig unlike the baking rig (raking side light, light from below), to test relighting."""
RELIGHT_AMBIENT = (0.03, 0.03, 0.03)


def _weight_of(key, weights: Mapping[str, float]) -> float:
    return min(weights.get(k, 0.0) for k in key) if isinstance(key, tuple) else weights.get(key, 0.0)


def creasing_blendshapes(names: Sequence[str]) -> tuple[str, ...]:
    """The blendshapes of ``names`` (in that order) that drive some wrinkle when alone at weight 1."""
    return tuple(n for n in names if any(w.drive({n: 1.0}) > 0 for w in WRINKLES))


def blendshape_gain(name: str) -> float:
    """The largest gain with which ``name`` alone drives a wrinkle (0 if none): at weight
    ``w`` that wrinkle is driven by ``min(1, gain * w)``."""
    return max([g for w in WRINKLES for k, g in w.drivers.items() if k == name] + [0.0])


@dataclass(frozen=True, eq=False)
class WrinkleMaps:
    """Baked wrinkle maps of one identity.

    Attributes
    ----------
    names : tuple[str, ...]           the K creasing blendshapes, in the model's order.
    log_ratio : (K, N, N) float32     ``log R_i``; 0 where invalid or unwrinkled.
    valid : (N, N) bool               texels valid in every map (covered, lit).
    gains : (K,) float64              :func:`blendshape_gain` of each blendshape.
    pairs : dict {(i, j): (N, N) float32}   pairwise log corrections (module docstring).
    identity, subdivisions : how they were baked.
    normals : (K, N, N, 3) float32 or None   tangent-space normal of each blendshape's
        wrinkles (:func:`bake_normal_deltas`), when baked with ``normal_maps=True``.
    """

    names: tuple
    log_ratio: np.ndarray
    valid: np.ndarray
    gains: np.ndarray
    pairs: dict = field(default_factory=dict)
    identity: object = "default"
    subdivisions: int = 2
    normals: np.ndarray | None = None

    @property
    def size(self) -> int:
        return self.log_ratio.shape[-1]

    def ratio(self, name: str) -> np.ndarray:
        """(N, N) float32 ``R_i`` of one blendshape."""
        return np.exp(self.log_ratio[self._index(name)])

    def _index(self, name: str) -> int:
        if name not in self.names:
            raise InputError(f"blendshape {name!r} has no wrinkle map; maps: {', '.join(self.names)}")
        return self.names.index(name)

    def exponents(self, weights: Mapping[str, float], mode: str = "product") -> np.ndarray:
        """(K,) float32 exponents ``s_i(w_i)`` of :func:`compose` (weights of blendshapes
        without a map are ignored)."""
        w = np.array([float(weights.get(n, 0.0)) for n in self.names])
        if np.any(~np.isfinite(w)) or np.any(w < 0) or np.any(w > 1):
            raise InputError("weights: expected every blendshape weight in [0, 1]")
        if mode == "product":
            return w.astype(np.float32)
        if mode == "saturating":
            return np.minimum(1.0, self.gains * w).astype(np.float32)
        raise InputError(f"mode: {mode!r}; expected 'product' or 'saturating'")


def _shading(mesh: TexturedMesh, uvmap: UVMap, lights, ambient) -> np.ndarray:
    """(N, N) float64: ``bake_irradiance(...).sum(axis=-1)``, summed in the bake's kernel."""
    uvmap._check(mesh)
    return raster_irradiance(
        uvmap.face_id, uvmap.origin, uvmap.inverse, uvmap.faces, mesh.vertices, mesh.normals,
        light_arrays(lights, ambient), channel_sum=True,
    )  # fmt: skip


def _log_ratio(num: np.ndarray, den: np.ndarray, covered: np.ndarray, dark: float = 1e-3):
    ok = covered & (den >= dark) & (num > 0)
    out, log_den = np.zeros(num.shape, np.float64), np.zeros(num.shape, np.float64)
    np.log(num, out=out, where=ok)
    np.log(den, out=log_den, where=ok)
    np.subtract(out, log_den, out=out, where=ok)
    return out.astype(np.float32), ok


def bake_wrinkle_maps(
    model,
    identity="default",
    *,
    size: int = 1024,
    subdivisions: int = 2,
    names: Sequence[str] | None = None,
    pairs: Sequence[tuple[str, str]] = (),
    lights: Sequence[Light] = CANONICAL_RIG,
    ambient=CANONICAL_AMBIENT,
    normal_maps: bool = False,
) -> WrinkleMaps:
    """Bake the detail ERI of every creasing blendshape of ``model`` at weight 1 on ``identity``.

    Parameters
    ----------
    model : FaceModel
    identity : str or dict          the character the maps are for (depth and width of the
        creases follow its age).
    size : int                      texture size in texels.
    subdivisions : int              mesh level of the bake (2: the creases are sampled).
    names : blendshapes to bake (default :func:`creasing_blendshapes`).
    pairs : pairs of blendshapes to bake a correction map for.
    lights, ambient : the baking rig (default :data:`CANONICAL_RIG`).
    normal_maps : also bake the tangent-space normal deltas (:attr:`WrinkleMaps.normals`).
    """
    names = creasing_blendshapes(model.blendshape_names) if names is None else tuple(names)
    for n in names:
        if n not in model.blendshape_names:
            raise InputError(f"names: {n!r} is not one of the model's 52 blendshapes")
    probe = model.mesh(identity, "neutral", subdivisions=subdivisions)
    uvmap = uv_rasterize(probe, size)
    cov = uvmap.coverage
    logs, valid = [], cov.copy()

    normals = []
    for n in names:
        smooth = model.mesh(identity, {n: 1.0}, wrinkles=False, subdivisions=subdivisions)
        wrinkled = model.mesh(identity, {n: 1.0}, wrinkles=True, subdivisions=subdivisions)
        lr, ok = _log_ratio(_shading(wrinkled, uvmap, lights, ambient), _shading(smooth, uvmap, lights, ambient), cov)
        logs.append(lr)
        valid &= ok
        if normal_maps:
            normals.append(bake_normal_deltas(smooth, wrinkled, uvmap))
    maps = WrinkleMaps(
        names,
        np.stack(logs),
        valid,
        np.array([blendshape_gain(n) for n in names]),
        {},
        identity,
        subdivisions,
        np.stack(normals) if normal_maps else None,
    )
    for a, b in pairs:
        add_pair_correction(model, maps, a, b, lights=lights, ambient=ambient)
    return maps


def add_pair_correction(
    model, maps: WrinkleMaps, a: str, b: str, *, lights: Sequence[Light] = CANONICAL_RIG, ambient=CANONICAL_AMBIENT
) -> np.ndarray:
    """Bake ``C_ab = log R_ab - log R_a - log R_b`` (``R_ab``: both at weight 1) into
    ``maps.pairs`` and return it ((N, N) float32, 0 where either bake is invalid)."""
    i, j = maps._index(a), maps._index(b)
    if i == j:
        raise InputError(f"pair: {a!r} twice; expected two different blendshapes")
    weights = {a: 1.0, b: 1.0}
    smooth = model.mesh(maps.identity, weights, wrinkles=False, subdivisions=maps.subdivisions)
    wrinkled = model.mesh(maps.identity, weights, wrinkles=True, subdivisions=maps.subdivisions)
    uvmap = uv_rasterize(smooth, maps.size)
    lr, ok = _log_ratio(
        _shading(wrinkled, uvmap, lights, ambient), _shading(smooth, uvmap, lights, ambient), uvmap.coverage
    )
    corr = np.where(ok & maps.valid, lr - maps.log_ratio[i] - maps.log_ratio[j], 0.0).astype(np.float32)
    maps.pairs[(min(i, j), max(i, j))] = corr
    return corr


def compose(
    maps: WrinkleMaps, weights: Mapping[str, float], *, mode: str = "product", pairs: bool = True, out=None
) -> np.ndarray:
    """``R(w) = exp(sum_i s_i log R_i + sum_pairs s_i s_j C_ij)``: (N, N) float32.

    Exactly 1 at all-zero weights; exactly ``R_i`` for blendshape ``i`` alone at weight 1
    (no pair term is then active). Blendshapes with exponent 0 are skipped, so the cost
    is that of a weighted sum of the active maps plus one ``exp``.
    """
    s = maps.exponents(weights, mode)
    active = np.flatnonzero(s)
    if out is None:
        out = np.empty(maps.log_ratio.shape[1:], np.float32)
    if len(active) == 0:
        out.fill(1.0)
        return out
    k = maps.log_ratio.shape[0]
    if 2 * len(active) > k:  # one pass over all maps (zero exponents add exact zeros), no copies
        np.dot(s, maps.log_ratio.reshape(k, -1), out=out.reshape(-1))
    else:  # few active maps: touch only those
        np.multiply(maps.log_ratio[active[0]], s[active[0]], out=out)
        for i in active[1:]:
            out += s[i] * maps.log_ratio[i]
    if pairs:
        for (i, j), c in maps.pairs.items():
            if s[i] > 0 and s[j] > 0:
                out += np.float32(s[i] * s[j]) * c
    return np.exp(out, out=out)


# -- tangent-space normal maps ---------------------------------------------------------


def tangent_frames(mesh: TexturedMesh, uvmap: UVMap) -> np.ndarray:
    """(N, N, 3, 3) float64 per-texel orthonormal frames: ``[..., :, 0] = T``, ``[..., :, 1] =
    B``, ``[..., :, 2] = N`` (columns), from the triangle's ``dP/du``, ``dP/dv`` and the
    interpolated shading normal; identity in the gutter."""
    f = mesh.faces
    p, uv = mesh.vertices[f], mesh.uv[f]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    det = np.where(np.abs(det) < 1e-20, 1e-20, det)
    t = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) / det[:, None]
    b = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) / det[:, None]
    cov = uvmap.coverage
    fid = np.maximum(uvmap.face_id, 0)
    n = uvmap.normals(mesh)
    tt, bb = t[fid], b[fid]
    tt = tt - np.sum(tt * n, -1, keepdims=True) * n
    tt /= np.maximum(np.linalg.norm(tt, axis=-1, keepdims=True), 1e-30)
    bo = np.cross(n, tt)
    sign = np.where(np.sum(bo * bb, -1, keepdims=True) < 0, -1.0, 1.0)
    frames = np.stack([tt, sign * bo, n], axis=-1)
    frames[~cov] = np.eye(3)
    return frames


def bake_normal_deltas(smooth: TexturedMesh, wrinkled: TexturedMesh, uvmap: UVMap) -> np.ndarray:
    """(N, N, 3) float32 tangent-space normal of ``wrinkled`` in ``smooth``'s frame
    (:func:`tangent_frames`): (0, 0, 1) where the two agree and in the gutter. The delta
    an engine blends is this minus (0, 0, 1)."""
    frames = tangent_frames(smooth, uvmap)
    nw = uvmap.normals(wrinkled)
    ts = np.einsum("...ji,...j->...i", frames, nw)
    ts[~uvmap.coverage] = (0.0, 0.0, 1.0)
    return ts.astype(np.float32)


def apply_normal_deltas(smooth: TexturedMesh, uvmap: UVMap, tangent_normals: np.ndarray) -> np.ndarray:
    """(N, N, 3) float64 world normals: ``tangent_normals`` (renormalised) put in ``smooth``'s frames."""
    frames = tangent_frames(smooth, uvmap)
    ts = np.asarray(tangent_normals, np.float64)
    ts = ts / np.maximum(np.linalg.norm(ts, axis=-1, keepdims=True), 1e-30)
    return np.einsum("...ij,...j->...i", frames, ts)


def _psnr(a, b, mask, data_range=1.0) -> float:
    mse = float(np.mean((a[mask] - b[mask]) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(data_range**2 / mse)


def relight_comparison(
    model,
    blendshape: str,
    *,
    identity="default",
    size: int = 512,
    subdivisions: int = 2,
    bake_rig=(CANONICAL_RIG, CANONICAL_AMBIENT),
    new_rig=(RELIGHT_RIG, RELIGHT_AMBIENT),
) -> dict:
    """ERI versus tangent-space normal map as carriers of one blendshape's creases.

    Both are baked under ``bake_rig`` at weight 1; then the smooth blendshape is shaded
    under ``new_rig`` (a) times the ERI, (b) with the normal map's normals, and compared
    with the wrinkled mesh shaded under ``new_rig`` (the truth), by PSNR (dB, linear
    shading, data range 1) over the blendshape's wrinkle region (texels where the
    wrinkles move the normal, dilated). Returns ``{"psnr_geometry", "psnr_eri",
    "psnr_normal_map"}`` under the new rig and the same under the bake rig (``*_bake``).
    """
    weights = {blendshape: 1.0}
    smooth = model.mesh(identity, weights, wrinkles=False, subdivisions=subdivisions)
    wrinkled = model.mesh(identity, weights, wrinkles=True, subdivisions=subdivisions)
    uvmap = uv_rasterize(smooth, size)
    cov = uvmap.coverage
    ps, ns, nw = uvmap.positions(smooth), uvmap.normals(smooth), uvmap.normals(wrinkled)
    region = cov & (np.sum(ns * nw, -1) < 1 - 1e-9)
    from scipy import ndimage

    region = ndimage.binary_dilation(region, iterations=2) & cov
    ts = bake_normal_deltas(smooth, wrinkled, uvmap)
    nmap = apply_normal_deltas(smooth, uvmap, ts)

    def shade(p, n, rig):
        out = np.zeros(cov.shape)
        out[cov] = lambert_irradiance(p[cov], n[cov], rig[0], rig[1]).mean(axis=-1)
        return out

    base_lr, ok = _log_ratio(shade(ps, nw, bake_rig), shade(ps, ns, bake_rig), cov)
    eri = np.exp(base_lr)
    out = {"blendshape": blendshape, "texels": int(region.sum())}
    for tag, rig in (("", new_rig), ("_bake", bake_rig)):
        truth = shade(uvmap.positions(wrinkled), nw, rig)
        geo = shade(ps, ns, rig)
        out["psnr_geometry" + tag] = _psnr(geo, truth, region)
        out["psnr_eri" + tag] = _psnr(geo * eri, truth, region)
        out["psnr_normal_map" + tag] = _psnr(shade(ps, nmap, rig), truth, region)
    return out


# -- measuring the composition against ground truth ------------------------------------


def family_regions(model, size: int, weights: Mapping[str, float]) -> dict[str, np.ndarray]:
    """``{wrinkle family: (N, N) bool}`` texels inside the window of each family (both
    sides) that ``weights`` drive, on skin."""
    p, part = model.texel_map(size)
    skin = part == model.part_names.index("skin")
    flat = p.reshape(-1, 3)
    out: dict[str, np.ndarray] = {}
    for w in WRINKLES:
        if w.drive(weights) > 0:
            m = (w.window(flat) > 0).reshape(part.shape) & skin
            out[w.name] = out.get(w.name, np.zeros_like(m)) | m
    return out


def composition_error(
    model, maps: WrinkleMaps, weights: Mapping[str, float], *, modes=("product", "saturating"), pairs: bool = True
) -> dict:
    """Shading PSNR (dB, linear single-channel shading, data range 1) against the ground
    truth at ``weights`` (the wrinkled mesh of the combined expression under the baking
    rig) in each driven wrinkle family's region and over their union (``"all"``), for
    geometry only (smooth mesh) and for each composition mode (``"<mode>"``, and
    ``"<mode>+pairs"`` when the maps carry pair corrections)."""
    ident, sub, size = maps.identity, maps.subdivisions, maps.size
    smooth = model.mesh(ident, dict(weights), wrinkles=False, subdivisions=sub)
    wrinkled = model.mesh(ident, dict(weights), wrinkles=True, subdivisions=sub)
    uvmap = uv_rasterize(smooth, size)
    geo = _shading(smooth, uvmap, CANONICAL_RIG, CANONICAL_AMBIENT) / 3.0
    truth = _shading(wrinkled, uvmap, CANONICAL_RIG, CANONICAL_AMBIENT) / 3.0
    regions = family_regions(model, size, weights)
    if regions:
        regions["all"] = np.logical_or.reduce(list(regions.values()))
    regions = {k: v & maps.valid for k, v in regions.items()}
    candidates = {"geometry": geo}
    for m in modes:
        candidates[m] = geo * compose(maps, weights, mode=m, pairs=False)
        if pairs and maps.pairs:
            candidates[m + "+pairs"] = geo * compose(maps, weights, mode=m, pairs=True)
    return {k: {c: _psnr(img, truth, r) for c, img in candidates.items()} for k, r in regions.items() if r.any()}


def compose_normals(maps: WrinkleMaps, weights: Mapping[str, float], *, mode: str = "product") -> np.ndarray:
    """(N, N, 3) float32 unit tangent-space normals at ``weights``: the engines' delta blend
    ``normalize((0, 0, 1) + sum_i s_i (n_i - (0, 0, 1)))`` of the baked normal maps."""
    if maps.normals is None:
        raise InputError("maps: baked without normal maps; bake_wrinkle_maps(..., normal_maps=True)")
    s = maps.exponents(weights, mode)
    out = np.zeros(maps.normals.shape[1:], np.float32)
    out[..., 2] = 1.0
    for i in np.flatnonzero(s):
        out += s[i] * (maps.normals[i] - np.array([0.0, 0.0, 1.0], np.float32))
    out /= np.maximum(np.linalg.norm(out, axis=-1, keepdims=True), 1e-12)
    return out


def relit_composition_error(
    model,
    maps: WrinkleMaps,
    weights: Mapping[str, float],
    rig=(RELIGHT_RIG, RELIGHT_AMBIENT),
    *,
    mode: str = "product",
) -> dict:
    """PSNR (dB, linear shading, data range 1) over the driven wrinkle regions (union)
    under ``rig`` of geometry only, the composed ERI (baked under the canonical rig) and
    the composed normal maps, against the wrinkled mesh at ``weights`` under ``rig``."""
    ident, sub, size = maps.identity, maps.subdivisions, maps.size
    smooth = model.mesh(ident, dict(weights), wrinkles=False, subdivisions=sub)
    wrinkled = model.mesh(ident, dict(weights), wrinkles=True, subdivisions=sub)
    uvmap = uv_rasterize(smooth, size)
    cov = uvmap.coverage
    ps = uvmap.positions(smooth)

    def shade(p, n):
        out = np.zeros(cov.shape)
        out[cov] = lambert_irradiance(p[cov], n[cov], rig[0], rig[1]).mean(axis=-1)
        return out

    truth = shade(uvmap.positions(wrinkled), uvmap.normals(wrinkled))
    geo = shade(ps, uvmap.normals(smooth))
    nmap = shade(ps, apply_normal_deltas(smooth, uvmap, compose_normals(maps, weights, mode=mode)))
    regions = family_regions(model, size, weights)
    region = np.logical_or.reduce(list(regions.values())) & maps.valid if regions else maps.valid
    return {
        "geometry": _psnr(geo, truth, region),
        "eri": _psnr(geo * compose(maps, weights, mode=mode, pairs=False), truth, region),
        "normal_map": _psnr(nmap, truth, region),
    }
