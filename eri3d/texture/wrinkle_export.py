"""Wrinkle maps for engines: a GLB with the head, its 52 named morph targets, the albedo and
the wrinkle maps, and an engine-agnostic JSON that says how to blend them (issue 14).

The glTF is written directly (JSON + one binary buffer; trimesh does not export morph
targets):

* one mesh, one primitive: ``POSITION``, ``NORMAL``, ``TEXCOORD_0`` (glTF's ``v`` points
  down: ``(u, 1 - v)`` of the package's UVs), ``uint32`` indices; the neutral smooth head
  of the identity at the chosen subdivision level;
* 52 morph targets (``POSITION`` and ``NORMAL`` deltas of each ARKit blendshape at weight 1,
  smooth, float32), named in ``mesh.extras.targetNames`` (the convention three.js and
  Blender read; trimesh keeps the names but ignores morph targets). A blendshape moves only
  its part of the face, so each target is a pair of glTF *sparse* accessors (spec 3.6.2.3:
  no ``bufferView``, zeros except at ``sparse.indices``) over the vertices where the
  POSITION *or* the NORMAL delta is non-zero (exactly: no threshold, so the decoded deltas
  are the dense float32 ones bit for bit); the two accessors share one index buffer view
  (``uint16`` while the vertex count allows, else ``uint32``). Normals also change on the
  ring around the moved vertices, so normals on the positions' set alone would be wrong
  there. A target whose sparse form
  would not be smaller (more than 24 / (24 + index bytes) of the vertices changed) is
  stored dense; one that changes nothing is a pair of accessors with neither
  ``bufferView`` nor ``sparse`` (all zeros: ``sparse.count`` must be >= 1). The POSITION
  targets' ``min`` / ``max`` are those of the full (decoded) delta arrays.
  ``encode_wrinkle_glb(..., sparse=False)`` writes every target dense;
* material: metallic-roughness, ``baseColorTexture`` = the albedo (8-bit sRGB PNG);
* wrinkle maps: the ``log R_i`` of :mod:`eri3d.texture.wrinklemaps`, three per RGB PNG
  (8-bit, *not* colour data), square-root companded (:data:`LOG_RANGE`), so ``log R = 0``
  (no crease) is exactly byte 128; each
  a glTF texture, listed with its channels' blendshapes in ``extras.eri3d_wrinkle_maps``
  of the root (the same dict as :func:`blend_description`).

The blend (in a shader, per texel): ``albedo' = albedo * exp(sum_i s_i(w_i) log R_i)``,
``s_i`` as :func:`eri3d.texture.wrinklemaps.compose` (mode and gains in the JSON).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..io.glb import pack_glb
from ..io.images import encode_png, to_uint8_srgb
from .wrinklemaps import CANONICAL_AMBIENT, CANONICAL_RIG, WrinkleMaps

__all__ = ["LOG_RANGE", "encode_log_maps", "decode_log_maps", "blend_description", "encode_wrinkle_glb"]

LOG_RANGE = 2.0
"""``L``: log ratios are stored over [-L, L] (R in [0.14, 7.4]: the rare texels that turn
from the lights in a crease reach |log R| = 1.6) with square-root companding, so the many
faint creases keep precision: ``t = sign(x) sqrt(|x| / L)``, ``byte = 128 + round(127 t)``;
the step is ``L / 127^2 = 1.2e-4`` at 0 and ``2 sqrt(|x| L) / 127`` at ``x`` (0.012 at 0.3)."""


def encode_log_maps(log_ratio: np.ndarray, log_range: float = LOG_RANGE) -> list[np.ndarray]:
    """(K, N, N) float log ratios -> ceil(K / 3) (N, N, 3) uint8 images (unused channels 128)."""
    lr = np.asarray(log_ratio, np.float64)
    k = lr.shape[0]
    t = np.sign(lr) * np.sqrt(np.clip(np.abs(lr) / log_range, 0.0, 1.0))
    q = (128 + np.round(127 * t)).astype(np.uint8)
    pad = (-k) % 3
    if pad:
        q = np.concatenate([q, np.full((pad,) + q.shape[1:], 128, np.uint8)])
    return [np.moveaxis(q[i : i + 3], 0, -1).copy() for i in range(0, len(q), 3)]


def decode_log_maps(images, count: int, log_range: float = LOG_RANGE) -> np.ndarray:
    """Inverse of :func:`encode_log_maps`: (count, N, N) float32."""
    chans = np.concatenate([np.moveaxis(np.asarray(im), -1, 0) for im in images])[:count]
    t = (chans.astype(np.float32) - 128.0) / 127.0
    return (np.sign(t) * t * t * log_range).astype(np.float32)


def blend_description(maps: WrinkleMaps, *, mode: str = "product", texture_files=None) -> dict:
    """The engine-agnostic recipe (JSON-ready dict) for blending ``maps``."""
    files = texture_files or [f"wrinkle_{i}.png" for i in range((len(maps.names) + 2) // 3)]
    return {
        "format": "eri3d-wrinkle-maps/1",
        "formula": "albedo_out = albedo * exp(sum_i s_i(w_i) * logR_i + sum_pairs s_i * s_j * C_ij)",
        "mode": mode,
        "exponent": {
            "product": "s_i(w) = w",
            "saturating": "s_i(w) = min(1, gain_i * w)",
        },
        "decode": {
            "logR": "t = (byte - 128) / 127; logR = sign(t) * t * t * log_range",
            "log_range": LOG_RANGE,
            "colour_space": "data (not sRGB); sample with linear filtering, no sRGB decode",
        },
        "uv": "glTF TEXCOORD_0; texture row 0 at the top (v = 0 in glTF)",
        "baking_rig": {
            "lights": [
                {"direction": [float(x) for x in li.direction], "intensity": li.intensity} for li in CANONICAL_RIG
            ],
            "ambient": list(CANONICAL_AMBIENT),
            "note": "the ratios hold this rig's shading; under other lights prefer normal maps",
        },
        "maps": [
            {
                "blendshape": n,
                "texture": files[i // 3],
                "texture_index": i // 3,
                "channel": "rgb"[i % 3],
                "gain": float(maps.gains[i]),
            }
            for i, n in enumerate(maps.names)
        ],
        "pairs": [{"blendshapes": [maps.names[i], maps.names[j]]} for i, j in maps.pairs],
        "identity": maps.identity if isinstance(maps.identity, str) else "custom",
    }


class _Buffer:
    def __init__(self):
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, payload: bytes, target=None) -> int:
        while len(self.data) % 4:
            self.data.append(0)
        v = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(payload)}
        if target:
            v["target"] = target
        self.data += payload
        self.views.append(v)
        return len(self.views) - 1

    def accessor(self, array: np.ndarray, *, kind: str, bounds: bool = False, target=34962) -> int:
        arr = np.ascontiguousarray(array)
        comp = {np.dtype(np.float32): 5126, np.dtype(np.uint32): 5125}[arr.dtype]
        acc = {
            "bufferView": self.view(arr.tobytes(), target),
            "componentType": comp,
            "count": int(arr.shape[0]),
            "type": kind,
        }
        if bounds:
            acc["min"] = [float(x) for x in arr.min(axis=0)]
            acc["max"] = [float(x) for x in arr.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def morph_target(self, deltas: dict[str, np.ndarray], *, sparse: bool = True) -> dict[str, int]:
        """Accessors of one morph target: ``deltas`` = {attribute: (V, 3) float32}, the
        same V for all; ``POSITION`` gets ``min`` / ``max``. Sparse over the vertices where
        any attribute's delta is non-zero, dense when that is not smaller, bufferless
        zeros when no vertex changes (module docstring)."""
        arrays = {k: np.ascontiguousarray(d, np.float32) for k, d in deltas.items()}
        n = len(next(iter(arrays.values())))
        changed = np.zeros(n, bool)
        for d in arrays.values():
            changed |= np.any(d != 0, axis=1)
        rows = np.flatnonzero(changed)
        index_type = np.uint16 if n <= 65536 else np.uint32  # indices go up to V - 1
        per_vertex = 12 * len(arrays)
        if not sparse or len(rows) * (per_vertex + index_type().itemsize) >= per_vertex * n:
            return {k: self.accessor(d, kind="VEC3", bounds=k == "POSITION") for k, d in arrays.items()}
        indices = self.view(rows.astype(index_type).tobytes()) if len(rows) else None
        out = {}
        for k, d in arrays.items():
            acc = {"componentType": 5126, "count": n, "type": "VEC3"}
            values = d[rows]
            if len(rows):
                acc["sparse"] = {
                    "count": len(rows),
                    "indices": {"bufferView": indices, "componentType": 5123 if index_type is np.uint16 else 5125},
                    "values": {"bufferView": self.view(values.tobytes())},
                }
            if k == "POSITION":  # the decoded array's bounds: the stored values and the zeros
                full = np.concatenate([values, np.zeros((1 if len(rows) < n else 0, 3), np.float32)])
                acc["min"] = [float(x) for x in full.min(axis=0)]
                acc["max"] = [float(x) for x in full.max(axis=0)]
            self.accessors.append(acc)
            out[k] = len(self.accessors) - 1
        return out


def encode_wrinkle_glb(
    model, maps: WrinkleMaps, *, albedo=None, subdivisions: int = 1, mode: str = "product", sparse: bool = True
) -> bytes:
    """GLB bytes of ``maps.identity``'s head with 52 morph targets, albedo and wrinkle maps
    (see the module docstring). ``albedo``: (N, N, 3) float32 linear, or None (white);
    ``sparse``: sparse morph-target accessors where smaller (False: all dense)."""
    ident = maps.identity
    base = model.mesh(ident, "neutral", wrinkles=False, subdivisions=subdivisions)
    buf = _Buffer()
    pos = base.vertices.astype(np.float32)
    nrm = base.normals.astype(np.float32)
    uv = np.c_[base.uv[:, 0], 1.0 - base.uv[:, 1]].astype(np.float32)
    attrs = {
        "POSITION": buf.accessor(pos, kind="VEC3", bounds=True),
        "NORMAL": buf.accessor(nrm, kind="VEC3"),
        "TEXCOORD_0": buf.accessor(uv, kind="VEC2"),
    }
    indices = buf.accessor(base.faces.reshape(-1).astype(np.uint32), kind="SCALAR", target=34963)
    targets, names = [], list(model.blendshape_names)
    for n in names:
        m = model.mesh(ident, {n: 1.0}, wrinkles=False, subdivisions=subdivisions)
        dp = (m.vertices - base.vertices).astype(np.float32)
        dn = (m.normals - base.normals).astype(np.float32)
        targets.append(buf.morph_target({"POSITION": dp, "NORMAL": dn}, sparse=sparse))
    images, textures = [], []
    if albedo is not None:
        alb = np.asarray(albedo, np.float32)
        if alb.ndim != 3 or alb.shape[2] != 3:
            raise InputError(f"albedo: shape {alb.shape}; expected (N, N, 3) linear RGB")
        images.append({"bufferView": buf.view(encode_png(to_uint8_srgb(alb), linear=False)), "mimeType": "image/png"})
        textures.append({"sampler": 0, "source": 0, "name": "albedo"})
    first_map = len(textures)
    for k, im in enumerate(encode_log_maps(maps.log_ratio)):
        images.append({"bufferView": buf.view(encode_png(im, linear=False)), "mimeType": "image/png"})
        textures.append({"sampler": 0, "source": len(images) - 1, "name": f"wrinkle_{k}"})
    desc = blend_description(maps, mode=mode, texture_files=[t["name"] for t in textures[first_map:]])
    for entry in desc["maps"]:
        entry["gltf_texture"] = first_map + entry["texture_index"]
    material = {"name": "skin", "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.85}}
    if albedo is not None:
        material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    gltf = {
        "asset": {"version": "2.0", "generator": "eri3d wrinkle_export"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "head"}],
        "meshes": [
            {
                "name": "head",
                "primitives": [{"attributes": attrs, "indices": indices, "material": 0, "mode": 4, "targets": targets}],
                "weights": [0.0] * len(names),
                "extras": {"targetNames": names},
            }
        ],
        "materials": [material],
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071}],
        "images": images,
        "textures": textures,
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": 0}],
        "extras": {"eri3d_wrinkle_maps": desc},
    }
    return pack_glb(gltf, buf.data)
