"""``eri3d wrinklemaps --rig`` and ``eri3d animate TRACK --rig``: the user's own blendshape
rig (a folder with a neutral, or a GLB with morph targets) with maps baked in its own UVs
(:mod:`eri3d.meshes.rig_maps`, :mod:`eri3d.meshes.rig_export`).

``wrinklemaps --rig`` writes ``rig.glb`` (the morphs, one primitive per UDIM tile with its
maps), ``wrinkle_<k><label>.<tile>.png`` (three shapes per PNG, as ``blend.json`` says),
``blend.json``, ``viewer.html`` and ``scores.json``: per shape, what the maps carry
(``|log R|``: largest, 99th percentile, fraction of the valid texels above 0.01) and how
the composition does against the full shape (the truth of a rig) at weights 1 and 0.5:
PSNR in texture space (linear) and in a front render (sRGB) of the baseline (detail: the
smoothed morph; full: the neutral's shading unlit) and of the baseline times the maps.

``animate TRACK --rig`` renders each frame's baseline | baseline x composed maps | full
shapes (the truth), under the baking rig, seen from the front of the neutral's bounding
box (+Z), with per-frame PSNR over the face and over the moving part; ``--preview`` writes
``rig.glb`` and the viewer playing the track instead.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..faces.regions import pixel_region
from ..io import figures
from ..io.images import encode_png, to_uint8_srgb
from ..io.outputs import OutputFolder
from ..io.rigs import ARKIT_NAMES, Rig, read_rig
from ..meshes.rig_export import encode_rig_glb, rig_blend_description, tile_map_files
from ..meshes.rig_maps import KINDS, RigMaps, bake_rig_maps, shape_weights, texture_scores
from ..render.renderer import shared_renderer
from ..render.scene import Scene, framing_camera
from ..texture.wrinkle_export import encode_log_maps
from ..texture.wrinklemaps import compose
from .animate_cmd import read_track, textured_panels
from .commands import check_choice, check_range
from .from_photo import psnr_or_none
from .progress import Progress

__all__ = ["COLUMNS", "check_rig_options", "RigRenderer", "rig_wrinklemaps", "rig_animate_track", "rig_preview_track"]

COLUMNS = {
    "detail": ("smoothed morphs", "morphs x maps", "full shapes (truth)"),
    "full": ("neutral shading, unlit", "unlit x maps", "full shapes, lit (truth)"),
}
"""The video's columns per kind of maps."""


def check_rig_options(*, kind: str, smoothing: float, texture_size: int) -> None:
    """The rig options, checked before any file is read."""
    from ..texture.rasterize import MAX_SIZE

    check_choice("--maps", kind, KINDS)
    check_range("--smoothing", smoothing, 0.0, 50.0, "mean edge lengths")
    check_range("--texture-size", texture_size, 8, MAX_SIZE, "texels")
    if kind == "detail" and smoothing == 0:
        raise InputError("--smoothing: 0 with --maps detail leaves no detail (every map 1); use --maps full")


class RigRenderer:
    """Front renders of a rig's frames: the three panels of :data:`COLUMNS` and their PSNR."""

    def __init__(self, rm: RigMaps, size: int):
        self.rm = rm
        # framed on what the shapes move (the face), seen from +Z
        reach = np.linalg.norm(rm.full, axis=2).max(axis=0) if len(rm.names) else np.zeros(len(rm.user.mesh.vertices))
        moving = reach > 0.01 * max(float(reach.max()), 1e-30)
        shown = rm.user.mesh.vertices[moving] if moving.sum() >= 3 else rm.user.mesh.vertices
        self.scene = Scene(framing_camera(shown, size), lights=rm.lights, ambient=rm.ambient)
        self.unlit = Scene(self.scene.camera, lights=(), ambient=(1.0, 1.0, 1.0))
        self.renderer = shared_renderer(size, size)
        tex = rm.user.mesh.texture
        self.albedo = tex if tex is not None else np.ones(rm.user.uvmap.coverage.shape + (3,), np.float32)
        self.base = self.albedo * rm.neutral_shading[..., None] if rm.kind == "full" else self.albedo

    def panels(self, weights: dict) -> tuple[list, dict]:
        """(the three panels' display images (H, W, 3) sRGB, scores) at shape ``weights``."""
        rm = self.rm
        r = compose(rm.maps, weights)
        truth_mesh = rm.mesh(weights, full=True).with_texture(self.albedo)
        t = self.scene.render(self.renderer, truth_mesh, passes=("face_id", "bary"))
        if rm.kind == "full":
            shading = self.unlit.render(self.renderer, truth_mesh, albedo=False, passes=("uv", "depth"))
        else:
            smooth = rm.mesh(weights, full=False)
            shading = self.scene.render(self.renderer, smooth, albedo=False, passes=("uv", "depth"))
        g, e = textured_panels(shading, self.base, self.base * r[..., None])
        w = np.array([float(weights.get(n, 0.0)) for n in rm.names])
        motion = np.linalg.norm(np.tensordot(w, rm.full.astype(np.float64), axes=1), axis=1) if len(w) else 0
        moving = motion > 0.01 * max(float(np.max(motion)), 1e-30)
        face = g.mask & t.mask
        region = face & pixel_region(moving, truth_mesh.faces, t.face_id, t.bary)
        gd, ed, td = g.display, e.display, t.display
        return [gd, ed, td], {
            "psnr_baseline_face": psnr_or_none(gd, td, face),
            "psnr_maps_face": psnr_or_none(ed, td, face),
            "psnr_baseline_moving": psnr_or_none(gd, td, region),
            "psnr_maps_moving": psnr_or_none(ed, td, region),
            "moving_pixels": int(region.sum()),
        }


def _load(rig_path) -> Rig:
    return read_rig(Path(rig_path))


def _carried(rm: RigMaps) -> list[dict]:
    """Per shape, what its map carries: ``|log R|`` over the valid texels."""
    out = []
    for i, n in enumerate(rm.names):
        a = np.abs(rm.maps.log_ratio[i][rm.maps.valid])
        out.append({
            "shape": n,
            "max_abs_log_ratio": float(a.max(initial=0.0)),
            "p99_abs_log_ratio": float(np.percentile(a, 99)) if a.size else 0.0,
            "fraction_above_0.01": float(np.mean(a > 0.01)) if a.size else 0.0,
            "morph_removed_max": float(np.abs(rm.full[i] - rm.morphs[i]).max(initial=0.0)),
        })  # fmt: skip
    return out


def rig_wrinklemaps(
    rig_path, out: Path, *, texture_size: int = 1024, kind: str = "detail", smoothing: float = 3.0,
    mode: str = "product", size: int = 256, score: bool = True,
) -> dict:  # fmt: skip
    """Bake and export a rig's maps (module docstring); returns the scores document."""
    from .wrinkle_viewer import wrinkle_viewer_html

    check_rig_options(kind=kind, smoothing=smoothing, texture_size=texture_size)
    rig = _load(rig_path)
    folder = OutputFolder(out, last="viewer.html", protect=[Path(rig_path)] if Path(rig_path).is_file() else [])
    progress = Progress("wrinklemaps", total=3 if score else 2).start()
    try:
        progress.begin(f"baking {len(rig.deltas)} maps of {Path(rig_path).name} ({texture_size}^2 texels per tile)")
        t0 = time.perf_counter()
        rm = bake_rig_maps(rig, texture_size=texture_size, kind=kind, smoothing=smoothing)
        bake_s = time.perf_counter() - t0
        doc = {
            "rig": str(rig_path),
            "kind": kind,
            "smoothing_edges": rm.smoothing,
            "texture_size": texture_size,
            "tiles": [f"{rm.user.layout.groups[b.set].label or 'main'}:{b.tile}" for b in rm.user.layout.blocks],
            "uv_layout": rm.user.layout_summary(),
            "bake_seconds": bake_s,
            "carried": _carried(rm),
        }
        if score:
            progress.begin(f"scoring the composition against the full shapes ({len(rm.names)} shapes)")
            view = RigRenderer(rm, size)
            rows = []
            for n in rm.names:
                for w in (1.0, 0.5):
                    row = {"shape": n, "weight": w} | {f"texture_{k}": v for k, v in texture_scores(rm, {n: w}).items()}
                    row |= {f"render_{k}": v for k, v in view.panels({n: w})[1].items()}
                    rows.append(row)
            doc["scores"] = rows
            doc["score_note"] = (
                "PSNR in dB against the full shapes (the rig's truth): texture_* on linear irradiance over the texels "
                "the shape moves (exact at weight 1 by construction: float32 rounding), render_* on the sRGB front "
                "render over the face and over its moving part"
            )
        progress.begin("exporting rig.glb, the maps and the viewer")
        glb = encode_rig_glb(rm, mode=mode)
        folder.write_bytes("rig.glb", glb)
        layout = rm.user.layout
        for j, files in enumerate(tile_map_files(rm)):
            for name, im in zip(files, encode_log_maps(np.stack([layout.split(lr)[j] for lr in rm.maps.log_ratio]))):
                folder.write_bytes(name, encode_png(im, linear=False))
        folder.write_text("blend.json", json.dumps(rig_blend_description(rm, mode=mode), indent=2) + "\n")
        folder.write_text("scores.json", json.dumps(doc, indent=2) + "\n")
        folder.write_text("viewer.html", wrinkle_viewer_html(glb, title=f"eri3d wrinkle maps: {Path(rig_path).name}"))
        progress.stop()
    except BaseException:
        progress.stop(finished=False)
        folder.abort()
        raise
    folder.commit()
    return doc


def _track_on_rig(track: Path, rig: Rig, rig_path) -> tuple[list, list]:
    """(timecodes, per-frame shape weights) of a track on a rig; refuses a track that drives
    none of the rig's shapes."""
    times, frames = read_track(track, ARKIT_NAMES)
    shaped = [shape_weights(rig, w) for w in frames]
    if not any(shaped):
        named = sorted({k for w in frames for k in w})
        raise InputError(
            f"TRACK: {track}: its weights ({', '.join(named[:6]) or 'all zero'}) drive none of the shapes of "
            f"{rig_path} ({', '.join(sorted({n for n, _ in rig.keys.values()})[:6])} ...)"
        )
    return times, shaped


def rig_animate_track(
    track: Path, rig_path, out: Path, *, size: int = 512, texture_size: int = 1024, kind: str = "detail",
    smoothing: float = 3.0, fps: float = 12.0, max_frames: int | None = None,
) -> dict:  # fmt: skip
    """Render a track on a rig (module docstring); returns the scores document."""
    import imageio.v2 as iio

    from .render_cmd import MAX_RENDER_SIDE

    if not 64 <= size <= MAX_RENDER_SIDE or size % 16:
        raise InputError(f"--size: {size}; expected a multiple of 16 in 64..{MAX_RENDER_SIDE} (H.264 blocks)")
    if not (np.isfinite(fps) and 0 < fps <= 1000):
        raise InputError(f"--fps: {fps}; expected a frame rate in (0, 1000]")
    check_rig_options(kind=kind, smoothing=smoothing, texture_size=texture_size)
    rig = _load(rig_path)
    times, frames = _track_on_rig(track, rig, rig_path)
    if max_frames:
        times, frames = times[:max_frames], frames[:max_frames]
    folder = OutputFolder(out, last="scores.json", protect=[Path(track)])
    progress = Progress("animate", total=1 + len(frames), remaining=True).start()
    try:
        progress.begin(f"baking the maps of {Path(rig_path).name}")
        rm = bake_rig_maps(rig, texture_size=texture_size, kind=kind, smoothing=smoothing)
        view = RigRenderer(rm, size)
        strip = figures.title_strip(3 * size, COLUMNS[kind], height_multiple=16).image
        video = folder.stage_dir() / "video.mp4"
        writer = iio.get_writer(video, fps=fps, codec="libx264", quality=8, macro_block_size=16, pixelformat="yuv420p")
        rows = []
        try:
            for k, w in enumerate(frames):
                panels, scores = view.panels(w)
                frame = to_uint8_srgb(np.concatenate(panels, axis=1), linear=False)
                writer.append_data(np.concatenate([strip, frame], axis=0))
                tex = texture_scores(rm, w) if w else {}
                rows.append({"frame": k, "timecode": times[k]} | scores | {f"texture_{a}": b for a, b in tex.items()})
                progress.advance(f"frame {k + 1} of {len(frames)}")
        finally:
            writer.close()
        progress.stop()
        folder.adopt_staged()
        doc = {
            "track": str(track),
            "rig": str(rig_path),
            "kind": kind,
            "smoothing_edges": rm.smoothing,
            "frames": len(frames),
            "columns": list(COLUMNS[kind]),
            "fps": fps,
            "texture_size": texture_size,
            "truth": "the full shapes at the frame's weights, lit by the baking rig",
            "per_frame": rows,
        }
        folder.write_text("scores.json", json.dumps(doc, indent=2) + "\n")
    except BaseException:
        progress.stop(finished=False)
        folder.abort()
        raise
    folder.commit()
    return doc


def rig_preview_track(
    track: Path, rig_path, out: Path, *, texture_size: int = 1024, kind: str = "detail", smoothing: float = 3.0,
    fps: float = 12.0, mode: str = "product",
) -> list[str]:  # fmt: skip
    """``rig.glb`` and ``preview.html`` (the viewer playing the track on the rig's morphs and maps)."""
    from .wrinkle_viewer import wrinkle_viewer_html

    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"--fps: {fps}; expected a positive frame rate")
    check_rig_options(kind=kind, smoothing=smoothing, texture_size=texture_size)
    rig = _load(rig_path)
    times, frames = _track_on_rig(track, rig, rig_path)
    folder = OutputFolder(out, last="preview.html", protect=[Path(track)])
    try:
        rm = bake_rig_maps(rig, texture_size=texture_size, kind=kind, smoothing=smoothing)
        glb = encode_rig_glb(rm, mode=mode)
        folder.write_bytes("rig.glb", glb)
        title = f"eri3d animate: {Path(track).name} on {Path(rig_path).name}"
        folder.write_text("preview.html", wrinkle_viewer_html(glb, title=title, track=(times, frames, fps)))
    except BaseException:
        folder.abort()
        raise
    return [p.name for p in folder.commit()]


def rig_photo(
    photo: Path, rig_path, out: Path, *, neutral: Path | None = None, driver: str | None = None,
    calibration: Path | None = None, floor: float = 0.0, size: int = 512, texture_size: int = 1024,
    kind: str = "detail", smoothing: float = 3.0,
) -> dict:  # fmt: skip
    """``animate --from-photo PHOTO --rig``: the photo's 52 blendshape scores (MediaPipe, the
    ``landmarks`` extra) as the rig's weights; writes ``renders.png`` (the three panels of
    :data:`COLUMNS`), ``detection.png``, ``weights.json`` (ARKit and shape weights) and
    ``scores.json``; returns the scores document."""
    from ..faces.model import load_face_model
    from .from_photo import detection_figure, read_photo_expression, resolve_driver

    check_range("--size", size, 64, 2048, "pixels")
    if not 0.0 <= floor < 1.0:
        raise InputError(f"--floor: {floor}; expected a weight in [0, 1)")
    check_rig_options(kind=kind, smoothing=smoothing, texture_size=texture_size)
    resolve_driver(driver, neutral, calibration)
    rig = _load(rig_path)
    inputs = [Path(photo)] + ([Path(neutral)] if neutral else []) + ([Path(calibration)] if calibration else [])
    folder = OutputFolder(
        out, last="scores.json", protect=inputs + ([Path(rig_path)] if Path(rig_path).is_file() else [])
    )
    progress = Progress("animate", total=2).start()
    try:
        progress.begin(f"reading the expression of {Path(photo).name}")
        expr = read_photo_expression(
            photo, neutral, load_face_model(), floor=floor, driver=driver, calibration=calibration
        )
        w = shape_weights(rig, expr.weights)
        if not w:
            raise InputError(
                f"--from-photo: {photo}: its weights drive none of the shapes of {rig_path} (read: "
                f"{', '.join(sorted(expr.weights)[:6]) or 'none above the floor'})"
            )
        progress.begin(f"baking the maps of {Path(rig_path).name} and rendering")
        rm = bake_rig_maps(rig, texture_size=texture_size, kind=kind, smoothing=smoothing)
        panels, scores = RigRenderer(rm, size).panels(w)
        strip = figures.title_strip(3 * size, COLUMNS[kind]).image
        folder.write_bytes("detection.png", encode_png(detection_figure(expr)))
        picture = to_uint8_srgb(np.concatenate(panels, axis=1), linear=False)
        folder.write_bytes("renders.png", encode_png(np.concatenate([strip, picture], axis=0)))
        folder.write_text(
            "weights.json",
            json.dumps({"photo": str(photo), "driver": expr.driver, "weights": expr.weights, "shape_weights": w,
                        "scores": expr.scores}, indent=2) + "\n",
        )  # fmt: skip
        doc = {"photo": str(photo), "rig": str(rig_path), "kind": kind, "smoothing_edges": rm.smoothing,
               "columns": list(COLUMNS[kind]), "shape_weights": w, "render": scores,
               "texture": texture_scores(rm, w)}  # fmt: skip
        folder.write_text("scores.json", json.dumps(doc, indent=2) + "\n")
        progress.stop()
    except BaseException:
        progress.stop(finished=False)
        folder.abort()
        raise
    doc["files"] = [p.name for p in folder.commit()]
    return doc
