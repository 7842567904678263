"""An offline HTML page with sliders for the main blendshapes that drive both the morph
targets and the ERI wrinkle maps of a GLB from :mod:`eri3d.texture.wrinkle_export`, live
in three.js (the vendored 0.170.0 of :mod:`eri3d.app.viewer`, embedded as data: URLs).

The page's script (``eri3d/app/web/wrinkle_viewer.js``) replaces the material by a
Lambert one whose fragment shader multiplies the albedo by ``exp(sum_i s_i log R_i)``,
decoding the packed maps as the GLB's ``extras.eri3d_wrinkle_maps`` says; the lights are
the maps' baking rig (the ratios hold its shading).
"""

from __future__ import annotations

import base64
import html
import json

from .viewer import _WEB, viewer_head_html

__all__ = ["SLIDERS", "wrinkle_viewer_html"]

SLIDERS = (
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "browDownLeft",
    "browDownRight",
    "noseSneerLeft",
    "noseSneerRight",
    "eyeSquintLeft",
    "eyeSquintRight",
    "cheekSquintLeft",
    "cheekSquintRight",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthShrugLower",
    "jawOpen",
)
"""The blendshapes that get a slider: every creasing one of the model, and jawOpen."""

_CSS = """
body { margin: 0; font: 13px/1.3 system-ui, sans-serif; display: flex; }
#wm-sliders { width: 300px; padding: 8px; display: flex; flex-direction: column; gap: 2px; }
#wm-sliders label { display: grid; grid-template-columns: 130px 1fr 36px; align-items: center; gap: 4px; }
#wm-canvas { position: relative; width: 640px; height: 640px; }
#wm-status { position: absolute; left: 8px; top: 8px; margin: 0; background: #fffd; padding: 2px 6px; }
"""


def wrinkle_viewer_html(glb: bytes, *, title: str = "eri3d wrinkle maps", sliders=SLIDERS, track=None) -> str:
    """A self-contained HTML page (str) showing ``glb`` with blendshape sliders.

    ``track``: optionally ``(timecodes, frames, fps)`` -- ``frames`` a list of
    ``{blendshape: weight}`` (as :func:`eri3d.app.animate_cmd.read_track`) -- which the page
    plays, looping, at ``fps`` frames per second: morph targets and wrinkle maps at each
    frame's weights, drawn by the browser (``eri3d animate --preview``)."""
    cfg = {"glb": base64.b64encode(bytes(glb)).decode("ascii"), "sliders": list(sliders)}
    if track is not None:
        timecodes, frames, fps = track
        names = sorted({n for f in frames for n in f})
        cfg["track"] = {
            "fps": float(fps),
            "names": names,
            "timecodes": [str(t) for t in timecodes],
            "weights": [[round(float(f.get(n, 0.0)), 4) for n in names] for f in frames],
        }
    js = (_WEB / "wrinkle_viewer.js").read_text(encoding="utf-8")
    return (
        "<!doctype html>\n<html><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n{viewer_head_html()}"
        "</head><body>\n"
        '<div id="wm-sliders"><label><span>wrinkle maps</span><input type="checkbox" id="wm-on" checked>'
        "<output></output></label></div>\n"
        '<div id="wm-canvas"><p id="wm-status">loading ...</p></div>\n'
        f'<script type="application/json" id="wm-data">{json.dumps(cfg)}</script>\n'
        f'<script type="module">{js}</script>\n'
        "</body></html>\n"
    )
