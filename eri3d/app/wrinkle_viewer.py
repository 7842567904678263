"""An offline HTML page with a slider for every blendshape of a GLB from
:mod:`eri3d.texture.wrinkle_export`, each driving both the morph target and, where the
blendshape creases, its ERI wrinkle map, live in three.js (the vendored 0.170.0 of
:mod:`eri3d.app.viewer`, embedded as data: URLs; the GLB gzip-compressed, inflated by the
browser).

The page explains itself: a heading, what it shows, a link back to the report when it is
part of one, the sliders grouped by face part (:data:`GROUPS`; the blendshapes with a
wrinkle map marked), a reset, and a visible message when loading fails (a classic script
that runs first reports errors and a load that never finishes).

The page's script (``eri3d/app/web/wrinkle_viewer.js``) replaces the material by a
Lambert one whose fragment shader multiplies the albedo by ``exp(sum_i s_i log R_i)``,
decoding the packed maps as the GLB's ``extras.eri3d_wrinkle_maps`` says; the lights are
the maps' baking rig (the ratios hold its shading).
"""

from __future__ import annotations

import html
import json
import struct

from ..errors import InputError
from .viewer import _WEB, _script_json, packed, viewer_head_html

__all__ = ["GROUPS", "glb_names", "grouped", "wrinkle_viewer_html"]

GROUPS = (
    ("brows", ("brow",)),
    ("eyes", ("eye",)),
    ("cheeks and nose", ("cheek", "nose")),
    ("mouth", ("mouth",)),
    ("jaw and tongue", ("jaw", "tongue")),
)
"""Slider groups: (heading, the name prefixes (ARKit names) that go there)."""

LOAD_TIMEOUT_S = 45
"""Seconds after which a page still loading says so (a browser without ES modules)."""

_CSS = """
html, body { height: 100%; }
body { margin: 0; font: 14px/1.35 system-ui, sans-serif; color: #222; background: #fafafa;
  display: flex; flex-direction: column; }
header { padding: 8px 14px 6px; border-bottom: 1px solid #ddd; }
header h1 { font-size: 20px; margin: 0 0 2px; }
header p { margin: 2px 0; color: #555; max-width: 70em; }
#wm-main { flex: 1; display: flex; min-height: 0; }
#wm-sliders { width: 350px; box-sizing: border-box; flex: none; overflow: hidden auto; padding: 6px 10px;
  border-right: 1px solid #ddd; }
#wm-sliders .wm-top { display: flex; gap: 1em; align-items: center; margin: 4px 0 6px; }
#wm-sliders details { margin: 2px 0 6px; }
#wm-sliders summary { font-weight: bold; cursor: pointer; padding: 2px 0; }
#wm-sliders label.wm-row { display: grid; grid-template-columns: 150px 1fr 36px; align-items: center; gap: 4px; }
#wm-sliders label.wm-row span { overflow: hidden; text-overflow: ellipsis; white-space: nowrap; }
#wm-sliders .wm-creases span::after { content: " \\25CF"; color: #b5651d; }
#wm-canvas { position: relative; flex: 1; min-width: 0; background: #6b6b6b; }
#wm-canvas canvas { display: block; width: 100%; height: 100%; }
#wm-status { position: absolute; left: 8px; top: 8px; margin: 0; background: #fffd; padding: 3px 8px;
  border-radius: 3px; }
#wm-status.wm-error { background: #fde8e8; color: #8a1010; font-weight: bold; max-width: 40em; }
.wm-mark { color: #b5651d; }
"""

# A classic script, run before the module: any error, or a load that never finishes, is
# shown in the status line instead of "loading" forever.
_FAIL_JS = """
window.wmFail = function (e) {
  const msg = (e && e.message) ? e.message : String(e);
  document.body.dataset.state = 'error';
  const s = document.getElementById('wm-status');
  if (s) {
    s.hidden = false; s.className = 'wm-error';
    s.textContent = 'The 3D view could not be shown: ' + msg;
  }
  console.error('eri3d wrinkle viewer:', e);
};
window.addEventListener('error', (ev) => window.wmFail(ev.error || ev.message));
window.addEventListener('unhandledrejection', (ev) => window.wmFail(ev.reason));
setTimeout(() => {
  if (document.body.dataset.state === 'loading') {
    window.wmFail('still not loaded after %d s (this page needs JavaScript modules and WebGL)');
  }
}, %d000);
"""


def glb_names(glb: bytes) -> tuple[list[str], set[str]]:
    """(morph target names in order, the names with a wrinkle map) of a GLB from
    :func:`eri3d.texture.wrinkle_export.encode_wrinkle_glb`."""
    glb = bytes(glb)
    if len(glb) < 20 or glb[:4] != b"glTF":
        raise InputError("wrinkle viewer: the model is not a GLB (no 'glTF' header)")
    (n,) = struct.unpack_from("<I", glb, 12)
    doc = json.loads(glb[20 : 20 + n])
    names = list(doc["meshes"][0].get("extras", {}).get("targetNames", []))
    maps = doc.get("extras", {}).get("eri3d_wrinkle_maps", {}).get("maps", [])
    return names, {m["blendshape"] for m in maps}


def grouped(names) -> list[tuple[str, list[str]]]:
    """``names`` in :data:`GROUPS` (in their order, each group keeping the names' order);
    names that fit no group go last, under "other". Every name appears once."""
    out = {g: [] for g, _ in GROUPS}
    other = []
    for n in names:
        g = next((g for g, prefixes in GROUPS if n.lower().startswith(prefixes)), None)
        (out[g] if g else other).append(n)
    rows = [(g, v) for g, v in out.items() if v]
    return rows + ([("other", other)] if other else [])


def _sliders_html(names, creasing: set[str], track: bool = False) -> str:
    play = (
        '<label><input type="checkbox" id="wm-play" checked> play track <output id="wm-frame"></output></label>'
        if track
        else ""
    )
    parts = [
        '<div class="wm-top"><label><input type="checkbox" id="wm-on" checked> wrinkle maps</label>'
        f'<button type="button" id="wm-reset">reset</button>{play}</div>'
    ]
    for group, members in grouped(names):
        rows = "".join(
            f'<label class="wm-row{" wm-creases" if n in creasing else ""}" title="{html.escape(n)}">'
            f"<span>{html.escape(n)}</span>"
            f'<input type="range" min="0" max="1" step="0.01" value="0" data-b="{html.escape(n)}">'
            "<output>0.00</output></label>"
            for n in members
        )
        parts.append(f"<details open><summary>{html.escape(group)} ({len(members)})</summary>{rows}</details>")
    return "".join(parts)


def wrinkle_viewer_html(
    glb: bytes,
    *,
    title: str = "eri3d wrinkle maps",
    back: tuple[str, str] | None = None,
    sliders=None,
    track=None,
) -> str:
    """A self-contained HTML page (str) showing ``glb`` with a slider per blendshape
    (default: every morph target of the GLB, grouped by :data:`GROUPS`); ``back`` is an
    optional (href, text) link shown under the heading (the report the page belongs to).

    ``track``: optionally ``(timecodes, frames, fps)`` -- ``frames`` a list of
    ``{blendshape: weight}`` (as :func:`eri3d.app.animate_cmd.read_track`) -- which the page
    plays, looping, at ``fps`` frames per second: morph targets and wrinkle maps at each
    frame's weights, drawn by the browser (``eri3d animate --preview``)."""
    names, creasing = glb_names(glb)
    names = list(sliders) if sliders is not None else names
    cfg = {"glb": packed(glb), "encoding": "gzip+base64"}
    if track is not None:
        timecodes, frames, fps = track
        played = sorted({n for f in frames for n in f})
        cfg["track"] = {
            "fps": float(fps),
            "names": played,
            "timecodes": [str(t) for t in timecodes],
            "weights": [[round(float(f.get(n, 0.0)), 4) for n in played] for f in frames],
        }
    js = (_WEB / "wrinkle_viewer.js").read_text(encoding="utf-8")
    link = f' <a href="{html.escape(back[0], quote=True)}">&larr; {html.escape(back[1])}</a>' if back else ""
    about = (
        f"<p>{len(names)} blendshapes of an ARKit-named face rig ({len(creasing)} with a wrinkle map, marked "
        '<span class="wm-mark">&#9679;</span>). Each slider moves the mesh (its morph target) and multiplies '
        "the skin by the blendshape's expression ratio image, so the creases appear with the shape: "
        f"R(w) = exp(&Sigma; w<sub>i</sub> log R<sub>i</sub>). Drag to rotate, wheel to zoom.{link}</p>"
    )
    return (
        '<!doctype html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n"
        f"<script>{_FAIL_JS % (LOAD_TIMEOUT_S, LOAD_TIMEOUT_S)}</script>\n{viewer_head_html()}"
        '</head><body data-state="loading">\n'
        f"<header><h1>{html.escape(title)}</h1>{about}</header>\n"
        f'<div id="wm-main"><aside id="wm-sliders">{_sliders_html(names, creasing, track is not None)}</aside>\n'
        '<div id="wm-canvas"><p id="wm-status">loading the 3D view &hellip;</p></div></div>\n'
        "<noscript><p>The 3D view needs JavaScript.</p></noscript>\n"
        f'<script type="application/json" id="wm-data">{_script_json(cfg)}</script>\n'
        f'<script type="module">{js}</script>\n'
        "</body></html>\n"
    )
