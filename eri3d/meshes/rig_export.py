"""A user's rig with its baked maps for engines: a GLB with the rig's own morph targets and
the maps of every UDIM tile, in the extras format of
:mod:`eri3d.texture.wrinkle_export` (so the wrinkle viewer and the ``blend.json`` recipe
serve both).

* One primitive per block of the layout (:class:`~eri3d.texture.udim.TileLayout`: a UDIM
  tile of a texture set), on that block's vertices of the prepared neutral
  (:class:`~eri3d.meshes.unwrap.UserMesh`; a vertex on two blocks is repeated), in block
  order: ``POSITION``, ``NORMAL`` (welded over the file's vertices), ``TEXCOORD_0`` the
  file's own UVs ``(u, 1 - v)`` (tile offsets kept; the sampler repeats, so tile ``k, m``'s
  image is sampled at the fractional part, as UDIM does), ``uint32`` indices.
* Morph targets: the exported morphs of :mod:`eri3d.meshes.rig_maps` (``POSITION`` deltas,
  float32, bit for bit; ``NORMAL`` deltas of the welded normals), named by the rig's own
  shape names in ``mesh.extras.targetNames``; sparse where smaller.
* Per block a material ``<label>.<tile>`` with its maps (:func:`encode_log_maps`, three
  shapes per PNG) and, when there is one, its base colour: the rig's texture (detail
  kind), or the rig's albedo times the neutral's shading under the baking rig (full kind,
  for unlit display).
* ``extras.eri3d_wrinkle_maps``: :func:`rig_blend_description`, the built-in recipe
  (``maps``: the first block's, for readers of one texture set) plus ``tiles``, one entry
  per block (``tile``, ``label``, ``material``, ``primitive``, ``maps``, ``base_color``),
  ``use`` (``"shaded"``: lit, the maps multiply the albedo; ``"appearance"``: unlit, the
  base colour holds the neutral's shading) and how the maps were made (``kind``,
  ``smoothing_edges``).
"""

from __future__ import annotations

import numpy as np

from ..io.glb import pack_glb
from ..io.images import encode_png, to_uint8_srgb
from ..texture.wrinkle_export import _Buffer, blend_description, encode_log_maps
from .rig_maps import RigMaps, _normals, _welded

__all__ = ["tile_suffixes", "tile_map_files", "rig_blend_description", "encode_rig_glb", "tile_base_colours"]

REPEAT = 10497


def tile_suffixes(user) -> list[str]:
    """Per block, its file-name suffix (as ``eri3d map3d`` names per-tile outputs):
    ``<label>.<tile>`` in a UDIM layout, ``<label>`` otherwise."""
    layout = user.layout
    return [layout.groups[b.set].label + (f".{b.tile}" if layout.udim else "") for b in layout.blocks]


def tile_map_files(rm: RigMaps) -> list[list[str]]:
    """Per block, the names of its packed map PNGs: ``wrinkle_<k><suffix>.png``."""
    n = (len(rm.names) + 2) // 3
    return [[f"wrinkle_{k}{s}.png" for k in range(n)] for s in tile_suffixes(rm.user)]


def tile_base_colours(rm: RigMaps) -> list[np.ndarray] | None:
    """Per block, the base colour (S, S, 3) float32 linear: the rig's texture (detail), or
    albedo x the neutral's shading (full, for unlit display); None for a detail rig
    without colour (white)."""
    user = rm.user
    if rm.kind == "full":
        colour = user.mesh.texture * rm.neutral_shading[..., None]
    elif user.has_colour:
        colour = user.mesh.texture
    else:
        return None
    return user.layout.split(user.fill_gutters(np.asarray(colour, np.float32)))


def rig_blend_description(rm: RigMaps, *, mode: str = "product", gltf=None) -> dict:
    """The recipe (JSON-ready) for ``rm``'s maps (module docstring); ``gltf``: optionally
    per block ``(primitive, material, [gltf texture of each packed map], base colour
    texture or None)`` to record the GLB's indices."""
    files = tile_map_files(rm)
    desc = blend_description(rm.maps, mode=mode, texture_files=files[0])
    layout = rm.user.layout
    appearance = rm.kind == "full"
    desc["identity"] = "rig"
    desc["rig"] = str(rm.rig.source.name)
    desc["use"] = "appearance" if appearance else "shaded"
    desc["kind"] = rm.kind
    desc["smoothing_edges"] = rm.smoothing
    desc["meaning"] = (
        "logR_i = log E(neutral + d_i) - log E(neutral): the full shape's shading against the neutral's; the "
        "morphs are the full shapes; show unlit with the neutral's shading in the base colour"
        if appearance
        else "logR_i = log E(neutral + d_i) - log E(neutral + smooth(d_i)): the shading the smooth morph lacks; "
        "the morphs are the smoothed shapes; show lit under the baking rig"
    )
    if appearance:
        desc["formula"] = "colour_out = base_colour * exp(sum_i s_i(w_i) * logR_i)  (unlit)"
    desc["uv"] = "glTF TEXCOORD_0 = the file's UVs (u, 1 - v), UDIM tiles kept: sample each tile's maps at the fraction"
    tiles = []
    for j, b in enumerate(layout.blocks):
        entry = {
            "tile": int(b.tile),
            "label": layout.groups[b.set].label,
            "files": files[j],
            "maps": [dict(m, texture=files[j][m["texture_index"]]) for m in desc["maps"]],
        }
        if gltf is not None:
            prim, material, textures, base = gltf[j]
            entry |= {"primitive": prim, "material": material, "base_color": base}
            for m in entry["maps"]:
                m["gltf_texture"] = textures[m["texture_index"]]
        tiles.append(entry)
    desc["tiles"] = tiles
    desc["maps"] = tiles[0]["maps"]
    return desc


def encode_rig_glb(rm: RigMaps, *, mode: str = "product", sparse: bool = True) -> bytes:
    """GLB bytes of the rig's neutral with its morphs and maps (module docstring)."""
    user = rm.user
    layout = user.layout
    base = user.mesh
    weld, _ = _welded(user)
    n0 = _normals(base.vertices, base.faces, weld)
    normal_deltas = [
        (_normals(base.vertices + rm.morphs[k].astype(np.float64), base.faces, weld) - n0).astype(np.float32)
        for k in range(len(rm.names))
    ]
    colours = tile_base_colours(rm)
    buf = _Buffer()
    images, textures, materials, primitives, gltf = [], [], [], [], []

    def texture(png: bytes, name: str) -> int:
        images.append({"bufferView": buf.view(png), "mimeType": "image/png"})
        textures.append({"sampler": 0, "source": len(images) - 1, "name": name})
        return len(textures) - 1

    suffixes = tile_suffixes(user)
    logs = [layout.split(lr) for lr in rm.maps.log_ratio]  # per shape, per block
    for j, _block in enumerate(layout.blocks):
        faces = base.faces[layout.face_block == j]
        verts, local = np.unique(faces, return_inverse=True)
        uv = user.file_uv[verts]
        attrs = {
            "POSITION": buf.accessor(base.vertices[verts].astype(np.float32), kind="VEC3", bounds=True),
            "NORMAL": buf.accessor(n0[verts].astype(np.float32), kind="VEC3"),
            "TEXCOORD_0": buf.accessor(np.c_[uv[:, 0], 1.0 - uv[:, 1]].astype(np.float32), kind="VEC2"),
        }
        indices = buf.accessor(local.reshape(-1).astype(np.uint32), kind="SCALAR", target=34963)
        targets = [
            buf.morph_target({"POSITION": rm.morphs[k][verts], "NORMAL": normal_deltas[k][verts]}, sparse=sparse)
            for k in range(len(rm.names))
        ]
        name = (suffixes[j] or ".1001").lstrip("._") or "tile"
        pbr = {"metallicFactor": 0.0, "roughnessFactor": 0.85}
        base_tex = None
        if colours is not None:
            base_tex = texture(encode_png(to_uint8_srgb(colours[j]), linear=False), f"base_colour{suffixes[j]}")
            pbr["baseColorTexture"] = {"index": base_tex}
        packed = encode_log_maps(np.stack([lr[j] for lr in logs]))
        tex = [texture(encode_png(im, linear=False), f"wrinkle_{k}{suffixes[j]}") for k, im in enumerate(packed)]
        materials.append({"name": name, "pbrMetallicRoughness": pbr})
        primitives.append({"attributes": attrs, "indices": indices, "material": j, "mode": 4, "targets": targets})
        gltf.append((j, name, tex, base_tex))
    desc = rig_blend_description(rm, mode=mode, gltf=gltf)
    names = list(rm.names)
    doc = {
        "asset": {"version": "2.0", "generator": "eri3d rig_export"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "rig"}],
        "meshes": [
            {"name": "rig", "primitives": primitives, "weights": [0.0] * len(names), "extras": {"targetNames": names}}
        ],
        "materials": materials,
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": REPEAT, "wrapT": REPEAT}],
        "images": images,
        "textures": textures,
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": 0}],
        "extras": {"eri3d_wrinkle_maps": desc},
    }
    return pack_glb(doc, buf.data)
