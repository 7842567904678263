"""Bilinear lookups of a texture at UV coordinates, compiled: what the renderer's texture
unit does (``GL_LINEAR``, clamped to the edge), point by point on the CPU."""

from __future__ import annotations

import numpy as np

from ..core import _sample_kernels
from ..errors import InputError

__all__ = ["sample_texture"]


def sample_texture(texture, uv) -> np.ndarray:
    """``texture`` (H, W) or (H, W, C) sampled bilinearly at ``uv`` (..., 2) (u right, v up;
    texel ``(row, col)`` centred at ``u = (col + 0.5) / W``, ``v = 1 - (row + 0.5) / H``;
    clamped to the edge texels). Returns float64 of shape ``uv.shape[:-1] (+ (C,))``, the
    values of :func:`eri3d.meshes._sampling.sample_bilinear` with ``wrap="clamp"``."""
    tex = np.asarray(texture)
    uv = np.asarray(uv, dtype=np.float64)
    if tex.ndim not in (2, 3) or tex.size == 0 or uv.shape[-1:] != (2,):
        raise InputError(f"texture {tex.shape}, uv {uv.shape}: expected an (H, W[, C]) texture and (..., 2) uv")
    planes = np.ascontiguousarray(tex[..., None] if tex.ndim == 2 else tex, dtype=np.float32)
    flat = np.ascontiguousarray(uv.reshape(-1, 2))
    out = np.empty((len(flat), planes.shape[2]))
    _sample_kernels.sample_clamped(planes, flat, out)
    return out.reshape(uv.shape[:-1] + (() if tex.ndim == 2 else (planes.shape[2],)))
