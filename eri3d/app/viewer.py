"""Offline interactive GLB viewer for the eri3d HTML report.

The page must work from file:// with nothing fetched at view time. Chromium
refuses ``<script type="module" src=...>`` and ``fetch()`` of sibling files from
file://, so everything the page runs is inside the HTML:

* three.js and its addons are put into an import map as ``data:`` URLs
  (Chromium, Firefox and Safari load data: URL modules from a file:// page);
  GLTFLoader's one relative import is rewritten to a bare specifier because a
  relative import cannot be resolved against a data: URL;
* each GLB is gzip-compressed and base64 in a ``<script type="application/json">``
  block, inflated with the browser's ``DecompressionStream`` and parsed with
  ``GLTFLoader.parseAsync(arrayBuffer)``; embedded textures go through blob: URLs
  created by GLTFLoader itself, which file:// pages may load. :func:`compact_glb` writes
  light GLBs for it (quantized attributes, JPEG texture).

The canvas keeps 4:3 and fits the window's height (heading, controls and hint included), so
the whole face is in view once the viewer is scrolled to.

The vendored files are the unmodified ones of the npm package ``three@0.170.0``
(``scripts/build/vendor_three.py`` fetches them with ``npm pack`` and checks the hashes in
``eri3d/app/web/vendor/three-0.170.0/SHA256SUMS``); three.js's MIT licence travels inside
the page (:func:`viewer_head_html` puts it in a comment), so nothing is copied beside it.

For a bigger report page: put :func:`viewer_head_html` once in ``<head>``
(the import map must come before any module script) and
:func:`viewer_snippet_html` wherever a viewer goes (any number of them).
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

THREE_VERSION = "0.170.0"
_WEB = Path(__file__).resolve().parent / "web"
VENDOR_DIR = _WEB / "vendor" / f"three-{THREE_VERSION}"
APP_JS = _WEB / "viewer.js"

# import-map specifier -> vendored file
_MODULES = {
    "three": "three.module.min.js",
    "three/addons/loaders/GLTFLoader.js": "GLTFLoader.js",
    "three/addons/controls/OrbitControls.js": "OrbitControls.js",
    "three/addons/utils/BufferGeometryUtils.js": "BufferGeometryUtils.js",
}
# relative imports inside the vendored addons -> bare specifiers
_REWRITES = {
    "GLTFLoader.js": [("from '../utils/BufferGeometryUtils.js'", "from 'three/addons/utils/BufferGeometryUtils.js'")],
}

DEFAULT_BACKGROUND = "#6b6b6b"  # neutral mid-grey

_CSS = """
.eri3d-viewer { margin: 0 0 1em; font: 14px/1.4 system-ui, sans-serif; max-width: 100%; }
.eri3d-viewer h3 { margin: .2em 0; }
.eri3d-viewer .eri3d-bar { display: flex; flex-wrap: wrap; gap: .25em 1.2em; align-items: center; margin: .3em 0; }
.eri3d-viewer .eri3d-bar label { cursor: pointer; white-space: nowrap; }
.eri3d-viewer .eri3d-canvas { position: relative; aspect-ratio: 4 / 3;
  width: min(100%, calc((100vh - 7.5em) * 4 / 3)); }
.eri3d-viewer .eri3d-canvas canvas { display: block; width: 100%; height: 100%; touch-action: none; }
.eri3d-viewer .eri3d-status { position: absolute; left: .5em; top: .5em; margin: 0; padding: .2em .5em;
  background: rgba(255,255,255,.85); color: #222; border-radius: 3px; }
.eri3d-viewer[data-state="error"] .eri3d-status { background: #fde8e8; color: #8a1010; font-weight: bold; }
.eri3d-viewer .eri3d-hint { color: #666; font-size: 12px; }
"""


def _data_url(js: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(js.encode("utf-8")).decode("ascii")


def _module_source(fname: str) -> str:
    src = (VENDOR_DIR / fname).read_text(encoding="utf-8")
    for old, new in _REWRITES.get(fname, []):
        if src.count(old) != 1:
            raise RuntimeError(f"vendored {fname}: expected one {old!r} to rewrite")
        src = src.replace(old, new)
    return src


def _script_json(obj) -> str:
    # JSON safe inside <script>: no "</script>", no "<!--"
    return json.dumps(obj).replace("<", "\\u003c")


def licence_comment() -> str:
    """three.js's MIT licence as an HTML comment, for a page that embeds it."""
    text = (VENDOR_DIR / "LICENSE").read_text(encoding="utf-8").replace("--", "- -")
    return f"<!-- three.js {THREE_VERSION} (npm package 'three'), embedded below as data: URLs:\n{text}-->\n"


def viewer_head_html() -> str:
    """Import map + CSS, with three.js's licence. Once per page, in <head>."""
    imports = {spec: _data_url(_module_source(f)) for spec, f in _MODULES.items()}
    imports["eri3d/viewer"] = _data_url(APP_JS.read_text(encoding="utf-8"))
    return (
        licence_comment() + f"<style>{_CSS}</style>\n"
        f'<script type="importmap">{_script_json({"imports": imports})}</script>\n'
    )


def packed(data: bytes) -> str:
    """``data`` gzip-compressed (fixed timestamp: same bytes, same text) and base64-encoded,
    as the pages' ``inflate()`` reads it."""
    import gzip

    return base64.b64encode(gzip.compress(bytes(data), compresslevel=9, mtime=0)).decode("ascii")


def viewer_snippet_html(
    glbs: dict[str, bytes],
    *,
    viewer_id: str,
    title: str | None = None,
    initial: str | None = None,
    background: str = DEFAULT_BACKGROUND,
    force_dielectric: bool = True,
) -> str:
    """One viewer: radio buttons (one per GLB, in dict order) + canvas + embedded GLBs, and
    the module that mounts it."""
    if not glbs:
        raise ValueError("no GLB given")
    labels = list(glbs)
    initial = labels[0] if initial is None else initial
    if initial not in glbs:
        raise KeyError(initial)
    cfg = {
        "background": background,
        "forceDielectric": bool(force_dielectric),
        "glbs": {k: packed(v) for k, v in glbs.items()},
        "encoding": "gzip+base64",
    }
    vid = html.escape(viewer_id, quote=True)
    radios = "\n".join(
        f'<label><input type="radio" class="eri3d-variant" name="{vid}-variant" '
        f'value="{html.escape(k, quote=True)}"{" checked" if k == initial else ""}> {html.escape(k)}</label>'
        for k in labels
    )
    heading = f"<h3>{html.escape(title)}</h3>\n" if title else ""
    return (
        f'<figure class="eri3d-viewer" id="{vid}">\n{heading}'
        f'<div class="eri3d-bar">\n{radios}\n'
        '<label><input type="checkbox" class="eri3d-unlit"> unlit</label>\n'
        '<button type="button" class="eri3d-reset">reset view</button>\n</div>\n'
        '<div class="eri3d-canvas"><p class="eri3d-status">loading 3D view …</p></div>\n'
        '<figcaption class="eri3d-hint">drag: rotate · wheel: zoom · right-drag / shift-drag: pan</figcaption>\n'
        f'<script type="application/json" class="eri3d-viewer-data">{_script_json(cfg)}</script>\n'
        "<noscript>The 3D view needs JavaScript.</noscript>\n"
        "</figure>\n"
        # async: runs as soon as three.js is ready, while the rest of a long page still parses
        '<script type="module" async>import { mountAll } from "eri3d/viewer"; mountAll();</script>\n'
    )


def compact_glb(mesh, *, jpeg_quality: int = 90) -> bytes:
    """A light GLB of a :class:`~eri3d.geometry.mesh.TexturedMesh` for the viewers
    (``KHR_mesh_quantization``, which three.js reads): positions as normalized int16 with the
    node's translation and scale bringing them back (steps of ``extent / 65534``), normals
    as normalized int8, UVs as normalized uint16 (glTF's v down), indices uint16 or uint32,
    the texture as an 8-bit sRGB JPEG of ``jpeg_quality``; material as
    :func:`eri3d.io.meshfiles.encode_glb`'s (dielectric, roughness 0.85). For display, not
    for computing with: :func:`~eri3d.io.meshfiles.encode_glb` writes float32."""
    import struct

    import cv2
    import numpy as np

    from ..io.images import to_uint8_srgb

    v = np.asarray(mesh.vertices, np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-12)
    pos = np.zeros((len(v), 4), np.int16)
    pos[:, :3] = np.round((v - centre) / half * 32767)
    nor = np.zeros((len(v), 4), np.int8)
    nor[:, :3] = np.round(np.clip(mesh.normals, -1, 1) * 127)
    uv = np.round(np.clip(np.c_[mesh.uv[:, 0], 1.0 - mesh.uv[:, 1]], 0, 1) * 65535).astype(np.uint16)
    big = len(v) > 65535
    idx = np.asarray(mesh.faces, np.uint32 if big else np.uint16).ravel()
    chunks = [idx.tobytes(), pos.tobytes(), nor.tobytes(), uv.tobytes()]
    if mesh.texture is not None:
        rgb = to_uint8_srgb(mesh.texture)
        chunks.append(cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])[1].tobytes())
    views, blob = [], b""
    for c in chunks:
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(c)})
        blob += c + b"\0" * (-len(c) % 4)
    views[0]["target"], views[1]["byteStride"], views[2]["byteStride"] = 34963, 8, 4
    for k in (1, 2, 3):
        views[k]["target"] = 34962
    material = {"pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.85}, "name": "eri3d"}
    doc = {
        "asset": {"version": "2.0", "generator": "eri3d viewer"},
        "extensionsUsed": ["KHR_mesh_quantization"],
        "extensionsRequired": ["KHR_mesh_quantization"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "translation": centre.tolist(), "scale": [half] * 3}],
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": 1, "NORMAL": 2, "TEXCOORD_0": 3}, "indices": 0, "material": 0}]}
        ],
        "materials": [material],
        "accessors": [
            {"bufferView": 0, "componentType": 5125 if big else 5123, "count": int(idx.size), "type": "SCALAR"},
            {
                "bufferView": 1,
                "componentType": 5122,
                "normalized": True,
                "count": len(v),
                "type": "VEC3",
                "min": pos[:, :3].min(axis=0).tolist(),
                "max": pos[:, :3].max(axis=0).tolist(),
            },
            {"bufferView": 2, "componentType": 5120, "normalized": True, "count": len(v), "type": "VEC3"},
            {"bufferView": 3, "componentType": 5123, "normalized": True, "count": len(v), "type": "VEC2"},
        ],
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob)}],
    }
    if mesh.texture is not None:
        material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
        doc["textures"] = [{"source": 0, "sampler": 0}]
        doc["samplers"] = [{"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071}]
        doc["images"] = [{"bufferView": 4, "mimeType": "image/jpeg"}]
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    total = 12 + 8 + len(js) + 8 + len(blob)
    return (
        struct.pack("<III", 0x46546C67, 2, total)
        + struct.pack("<II", len(js), 0x4E4F534A) + js
        + struct.pack("<II", len(blob), 0x004E4942) + blob
    )  # fmt: skip
