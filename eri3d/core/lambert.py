"""Lambert irradiance (the paper's Eqs. 1-2) and its ratio (Eq. 4) at every pixel of a
triangle raster, in one compiled pass.

A raster (:func:`eri3d.core.raster.rasterize_labels`: the triangle ``labels`` of every
pixel centre and the triangles' barycentric transforms) and a mesh's per-vertex positions and normals give each
pixel a surface point ``p`` and a unit shading normal ``n`` (the vertex normals
interpolated and renormalised). Its irradiance is

    E = ambient + sum_dir rgb_k max(n . l_k, 0) + sum_point rgb_k max(n . d_k / |d_k|, 0) / |d_k|^2

with ``l_k`` the unit surface-to-light vector of a directional light, ``d_k = position_k -
p`` for a point light and ``rgb_k = intensity_k * color_k`` (linear RGB). The kernels
(:mod:`eri3d.core._lambert_kernels`) compute each pixel's barycentrics as the rasteriser
did and keep them, ``p``, ``n`` and ``E`` in float64 registers, so a 4096^2 ratio costs one
read of the (H, W) labels and one write of the float32 result, and equals
the numpy evaluation of the same formula on interpolated arrays to float64 rounding.

Lights are plain arrays here; :mod:`eri3d.texture.bake` turns light objects into them.
"""

from __future__ import annotations

import numpy as np

from . import _lambert_kernels as _kernels

__all__ = ["LightArrays", "raster_irradiance", "raster_ratio"]


class LightArrays:
    """Lights as arrays for the kernels.

    Parameters
    ----------
    to_light : (L, 3) float
        Unit surface-to-light vectors of the directional lights.
    dir_rgb : (L, 3) float
        Their ``intensity * color``, linear RGB.
    point_pos : (P, 3) float
        Point light positions (metres).
    point_rgb : (P, 3) float
        Their ``intensity * color``.
    ambient : (3,) float
        Ambient irradiance, linear RGB.
    """

    def __init__(self, to_light=(), dir_rgb=(), point_pos=(), point_rgb=(), ambient=(0.0, 0.0, 0.0)):
        def arr(a):
            return np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(-1, 3))

        self.to_light, self.dir_rgb = arr(to_light), arr(dir_rgb)
        self.point_pos, self.point_rgb = arr(point_pos), arr(point_rgb)
        self.ambient = np.ascontiguousarray(np.asarray(ambient, dtype=np.float64).reshape(3))
        if len(self.to_light) != len(self.dir_rgb) or len(self.point_pos) != len(self.point_rgb):
            raise ValueError("LightArrays: one colour per light expected")

    def args(self) -> tuple:
        return self.to_light, self.dir_rgb, self.point_pos, self.point_rgb, self.ambient


def _mesh(faces, vertices, normals):
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    n = np.ascontiguousarray(normals, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or n.shape != v.shape:
        raise ValueError(f"vertices {v.shape} and normals {n.shape}: expected two (V, 3) arrays")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"faces: indices outside 0..{len(v) - 1}")
    return f, v, n


def _raster(labels, origin, inverse, n_faces: int):
    lab = np.ascontiguousarray(labels, dtype=np.int32)
    r = np.ascontiguousarray(origin, dtype=np.float64)
    inv = np.ascontiguousarray(inverse, dtype=np.float64)
    if lab.ndim != 2 or r.shape != (n_faces, 2) or inv.shape != (n_faces, 4):
        raise ValueError(
            f"labels {lab.shape}, origin {r.shape}, inverse {inv.shape}: "
            f"expected (H, W), ({n_faces}, 2), ({n_faces}, 4)"
        )
    if lab.size and lab.max() >= n_faces:
        raise ValueError(f"labels: triangle indices beyond the {n_faces} faces")
    return lab, r, inv


def raster_irradiance(
    labels, origin, inverse, faces, vertices, normals, lights: LightArrays, *, channel_sum: bool = False
) -> np.ndarray:
    """(H, W, 3) float64 Lambert irradiance of the mesh (``faces`` (F, 3), ``vertices`` and
    ``normals`` (V, 3)) at every pixel of a raster: ``labels`` (H, W) int and the triangles'
    barycentric transforms ``origin`` (F, 2), ``inverse`` (F, 4) of
    :func:`eri3d.core.raster.rasterize_labels`; 0 where ``labels < 0``. With
    ``channel_sum``: (H, W), the sum of the three channels (``e.sum(axis=-1)`` to the bit)."""
    f, v, n = _mesh(faces, vertices, normals)
    lab, r, inv = _raster(labels, origin, inverse, len(f))
    out = np.zeros(lab.shape + (1 if channel_sum else 3,))
    _kernels.irradiance(lab, r, inv, f, v, n, *lights.args(), out)
    return out[..., 0] if channel_sum else out


def raster_ratio(
    labels,
    origin,
    inverse,
    faces,
    den_mesh,
    num_mesh,
    lights: LightArrays,
    *,
    per_channel: bool,
    dark: float,
    max_ratio: float,
):
    """Eq. (4) per pixel: ``E(num_mesh) / E(den_mesh)`` on one raster (as
    :func:`raster_irradiance`) and one set of faces.

    ``den_mesh``, ``num_mesh``: ``(vertices, normals)`` pairs, (V, 3) each. Without
    ``per_channel``, one ratio of the channel sums (valid where the denominator's sum is
    at least ``dark``); with it, one per channel (valid where every channel is). Ratios are
    clipped to ``[0, max_ratio]`` in float64 and returned as float32, 1.0 where invalid.

    Returns ``(ratio (H, W) or (H, W, 3) float32, valid (H, W) bool)``.
    """
    f, va, na = _mesh(faces, *den_mesh)
    _, vb, nb = _mesh(faces, *num_mesh)
    if vb.shape != va.shape:
        raise ValueError(f"num_mesh: {vb.shape[0]} vertices, den_mesh {va.shape[0]}; expected one topology")
    lab, r, inv = _raster(labels, origin, inverse, len(f))
    out = np.ones(lab.shape + (3 if per_channel else 1,), np.float32)
    valid = np.zeros(lab.shape, bool)
    _kernels.ratio(
        lab, r, inv, f, va, na, vb, nb, *lights.args(), bool(per_channel), float(dark), float(max_ratio), out, valid
    )
    return (out if per_channel else out[..., 0]), valid
