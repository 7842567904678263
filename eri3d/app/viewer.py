"""Offline interactive GLB viewer for the eri3d HTML report.

The page must work from file:// with nothing fetched at view time. Chromium
refuses ``<script type="module" src=...>`` and ``fetch()`` of sibling files from
file://, so everything the page runs is inside the HTML:

* three.js and its addons are put into an import map as ``data:`` URLs
  (Chromium, Firefox and Safari load data: URL modules from a file:// page);
  GLTFLoader's one relative import is rewritten to a bare specifier because a
  relative import cannot be resolved against a data: URL;
* each GLB is base64 in a ``<script type="application/json">`` block and parsed
  with ``GLTFLoader.parseAsync(arrayBuffer)``; embedded textures go through
  blob: URLs created by GLTFLoader itself, which file:// pages may load.

The vendored files are the unmodified ones of the npm package ``three@0.170.0``
(``scripts/vendor_three.py`` fetches them with ``npm pack`` and checks the hashes in
``eri3d/app/web/vendor/three-0.170.0/SHA256SUMS``); they and three.js's MIT LICENSE are
copied to ``out_dir/vendor/three-<version>/`` so the notice travels with the report.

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
_VENDOR_FILES = list(_MODULES.values()) + ["LICENSE"]
# relative imports inside the vendored addons -> bare specifiers
_REWRITES = {
    "GLTFLoader.js": [("from '../utils/BufferGeometryUtils.js'", "from 'three/addons/utils/BufferGeometryUtils.js'")],
}

DEFAULT_BACKGROUND = "#6b6b6b"  # neutral mid-grey

_CSS = """
.eri3d-viewer { margin: 0 0 1em; font: 14px/1.4 system-ui, sans-serif; max-width: 100%; }
.eri3d-viewer .eri3d-bar { display: flex; flex-wrap: wrap; gap: .25em 1.2em; align-items: center; margin: .3em 0; }
.eri3d-viewer .eri3d-bar label { cursor: pointer; white-space: nowrap; }
.eri3d-viewer .eri3d-canvas { position: relative; width: 100%; aspect-ratio: 4 / 3; }
.eri3d-viewer .eri3d-canvas canvas { display: block; width: 100%; height: 100%; touch-action: none; }
.eri3d-viewer .eri3d-status { position: absolute; left: .5em; top: .5em; margin: 0; padding: .2em .5em;
  background: rgba(255,255,255,.85); color: #222; border-radius: 3px; }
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


def viewer_head_html() -> str:
    """Import map + CSS + the module that mounts all viewers. Once per page, in <head>."""
    imports = {spec: _data_url(_module_source(f)) for spec, f in _MODULES.items()}
    imports["eri3d/viewer"] = _data_url(APP_JS.read_text(encoding="utf-8"))
    return (
        f"<style>{_CSS}</style>\n"
        f'<script type="importmap">{_script_json({"imports": imports})}</script>\n'
        '<script type="module">import { mountAll } from "eri3d/viewer"; mountAll();</script>\n'
    )


def viewer_snippet_html(
    glbs: dict[str, bytes],
    *,
    viewer_id: str,
    title: str | None = None,
    initial: str | None = None,
    background: str = DEFAULT_BACKGROUND,
    force_dielectric: bool = True,
) -> str:
    """One viewer: radio buttons (one per GLB, in dict order) + canvas + embedded GLBs."""
    if not glbs:
        raise ValueError("no GLB given")
    labels = list(glbs)
    initial = labels[0] if initial is None else initial
    if initial not in glbs:
        raise KeyError(initial)
    cfg = {
        "background": background,
        "forceDielectric": bool(force_dielectric),
        "glbs": {k: base64.b64encode(bytes(v)).decode("ascii") for k, v in glbs.items()},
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
    )


def copy_vendor_files(folder) -> None:
    """Stage the unmodified vendored three.js files, its LICENSE and a note in an
    :class:`~eri3d.io.outputs.OutputFolder` (as ``vendor_three-<version>_<file>``: the
    folder takes plain file names), so the licence travels with the report."""
    for f in _VENDOR_FILES:
        folder.write_bytes(f"vendor_three-{THREE_VERSION}_{f}", (VENDOR_DIR / f).read_bytes())
    folder.write_text(
        f"vendor_three-{THREE_VERSION}_README.txt",
        f"three.js {THREE_VERSION} (npm package 'three'), MIT licence: see the LICENSE file beside this.\n"
        "These files are embedded in index.html as data: URLs; the page does not load them from here\n"
        "(file:// pages cannot import module files).\n",
    )
