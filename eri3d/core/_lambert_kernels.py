"""Compiled kernels of :mod:`eri3d.core.lambert` (numba, parallel over rows, cached on disk).

Per raster pixel: the position and the renormalised shading normal interpolated from the
pixel's triangle (as :func:`eri3d.core._raster_kernels.interpolate`), then Lambert
irradiance under directional and point lights, all in float64 registers: no per-pixel
arrays of positions or normals are ever made. The arithmetic is that of the numpy path
(:func:`eri3d.texture.bake.lambert_irradiance` on interpolated arrays), term by term in
the same order, so the two agree to float64 rounding.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._raster_kernels import barycentric


@njit(cache=True, nogil=True, inline="always")
def _surface(t, b0, b1, b2, faces, vertices, normals, want_position):  # pragma: no cover - compiled
    """Position ``(px, py, pz)`` (zeros unless ``want_position``) and unit shading normal
    ``(nx, ny, nz)`` of triangle ``t`` at barycentrics ``b``: the vertex normals interpolated
    and renormalised (a zero normal stays zero)."""
    i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
    px = py = pz = 0.0
    if want_position:
        px = b0 * vertices[i0, 0] + b1 * vertices[i1, 0] + b2 * vertices[i2, 0]
        py = b0 * vertices[i0, 1] + b1 * vertices[i1, 1] + b2 * vertices[i2, 1]
        pz = b0 * vertices[i0, 2] + b1 * vertices[i1, 2] + b2 * vertices[i2, 2]
    nx = b0 * normals[i0, 0] + b1 * normals[i1, 0] + b2 * normals[i2, 0]
    ny = b0 * normals[i0, 1] + b1 * normals[i1, 1] + b2 * normals[i2, 1]
    nz = b0 * normals[i0, 2] + b1 * normals[i1, 2] + b2 * normals[i2, 2]
    s = nx * nx + ny * ny + nz * nz
    if s > 0:
        s = np.sqrt(s)
        nx /= s
        ny /= s
        nz /= s
    return px, py, pz, nx, ny, nz


@njit(cache=True, nogil=True, inline="always")
def _irradiance(px, py, pz, nx, ny, nz, to_light, dir_rgb, point_pos, point_rgb, ambient):  # pragma: no cover
    """``(e0, e1, e2)`` = ambient + the Lambert terms of every light at ``p`` with normal ``n``."""
    e0, e1, e2 = ambient[0], ambient[1], ambient[2]
    for k in range(to_light.shape[0]):
        cos = nx * to_light[k, 0] + ny * to_light[k, 1] + nz * to_light[k, 2]
        if cos > 0:
            e0 += cos * dir_rgb[k, 0]
            e1 += cos * dir_rgb[k, 1]
            e2 += cos * dir_rgb[k, 2]
    for k in range(point_pos.shape[0]):
        d0, d1, d2 = point_pos[k, 0] - px, point_pos[k, 1] - py, point_pos[k, 2] - pz
        dd = d0 * d0 + d1 * d1 + d2 * d2
        cos = (nx * d0 + ny * d1 + nz * d2) / np.sqrt(dd)
        if cos > 0:
            cos = cos / dd
            e0 += cos * point_rgb[k, 0]
            e1 += cos * point_rgb[k, 1]
            e2 += cos * point_rgb[k, 2]
    return e0, e1, e2


@njit(parallel=True, cache=True, nogil=True)
def irradiance(
    labels, r, inv, faces, vertices, normals, to_light, dir_rgb, point_pos, point_rgb, ambient, out
):  # pragma: no cover - compiled
    """(h, w, 3) float64 Lambert irradiance at every pixel of a raster (0 where ``labels < 0``).

    ``r``, ``inv``: the triangles' barycentric transforms (:mod:`eri3d.core.raster`).
    ``to_light`` (L, 3) unit surface-to-light vectors of the directional lights and
    ``dir_rgb`` (L, 3) their ``intensity * color``; ``point_pos`` (P, 3), ``point_rgb``
    (P, 3) the point lights; ``ambient`` (3,). Writes ``out`` (h, w, 3) float64 (or, when
    it is (h, w, 1), the sum of the three channels), zeros from the caller (numpy's
    allocation: huge pages, see :mod:`eri3d.core._ratio_kernels`)."""
    h, w = labels.shape
    want_p = point_pos.shape[0] > 0
    for y in prange(h):
        for x in range(w):
            t = labels[y, x]
            if t < 0:
                continue
            b0, b1, b2 = barycentric(t, x, y, r, inv)
            px, py, pz, nx, ny, nz = _surface(t, b0, b1, b2, faces, vertices, normals, want_p)
            e0, e1, e2 = _irradiance(px, py, pz, nx, ny, nz, to_light, dir_rgb, point_pos, point_rgb, ambient)
            if out.shape[2] == 1:  # the channel sum, in the order of numpy's e.sum(axis=-1)
                out[y, x, 0] = e0 + e1 + e2
            else:
                out[y, x, 0], out[y, x, 1], out[y, x, 2] = e0, e1, e2


@njit(parallel=True, cache=True, nogil=True)
def ratio(
    labels,
    r,
    inv,
    faces,
    v_den,
    n_den,
    v_num,
    n_num,
    to_light,
    dir_rgb,
    point_pos,
    point_rgb,
    ambient,
    per_channel,
    dark,
    max_ratio,
    out,
    valid,
):  # pragma: no cover - compiled
    """Eq. (4) per pixel: irradiance of (``v_num``, ``n_num``) over that of (``v_den``,
    ``n_den``), both meshes on one raster (raster and lights as :func:`irradiance`).

    ``per_channel`` False: ratio (h, w, 1) of the channel sums, valid where the
    denominator's sum is >= ``dark``; True: (h, w, 3), valid where every channel is. Both
    as float64 clipped to ``[0, max_ratio]``, rounded to float32; 1.0 where invalid (and
    where a denominator is 0, possible only with ``dark = 0``). Writes ``out`` (h, w, 1 or
    3) float32 ones and ``valid`` (h, w) bool zeros, both from the caller."""
    h, w = labels.shape
    want_p = point_pos.shape[0] > 0
    for y in prange(h):
        for x in range(w):
            t = labels[y, x]
            if t < 0:
                continue
            b0, b1, b2 = barycentric(t, x, y, r, inv)
            px, py, pz, nx, ny, nz = _surface(t, b0, b1, b2, faces, v_den, n_den, want_p)
            a0, a1, a2 = _irradiance(px, py, pz, nx, ny, nz, to_light, dir_rgb, point_pos, point_rgb, ambient)
            px, py, pz, nx, ny, nz = _surface(t, b0, b1, b2, faces, v_num, n_num, want_p)
            c0, c1, c2 = _irradiance(px, py, pz, nx, ny, nz, to_light, dir_rgb, point_pos, point_rgb, ambient)
            if per_channel:
                if a0 >= dark and a1 >= dark and a2 >= dark:
                    valid[y, x] = True
                    if a0 > 0:
                        out[y, x, 0] = np.float32(min(max(c0 / a0, 0.0), max_ratio))
                    if a1 > 0:
                        out[y, x, 1] = np.float32(min(max(c1 / a1, 0.0), max_ratio))
                    if a2 > 0:
                        out[y, x, 2] = np.float32(min(max(c2 / a2, 0.0), max_ratio))
            else:
                den = a0 + a1 + a2
                if den >= dark:
                    valid[y, x] = True
                    if den > 0:
                        out[y, x, 0] = np.float32(min(max((c0 + c1 + c2) / den, 0.0), max_ratio))
