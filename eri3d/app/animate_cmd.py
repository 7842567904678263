"""``eri3d animate TRACK.csv``: an ARKit blendshape track played on a built-in face, with
its creases from composed wrinkle maps (:mod:`eri3d.texture.wrinklemaps`), side by side
with geometry alone and the ground truth. ``eri3d animate --from-photo PHOTO`` takes the
weights from a photo instead (:mod:`eri3d.app.from_photo`).

Registered on the command line by :mod:`eri3d.app.cli`. The track is a CSV with a
``Timecode`` column and blendshape columns named as ARKit (or Live Link Face, which
capitalises the first letter: ``EyeBlinkLeft``); other columns (``BlendShapeCount``, head
and eye rotations) are ignored, missing blendshapes are 0, one row is one frame. Writes:

* ``video.mp4`` -- H.264 (imageio-ffmpeg), each frame geometry only | composed wrinkle
  maps | ground truth (the wrinkled mesh of the frame's weights), ``3 size x size`` px under
  a title strip naming the columns (:data:`VIDEO_COLUMNS`; its height a multiple of 16),
  rendered under the maps' baking rig (:data:`~eri3d.texture.wrinklemaps.CANONICAL_RIG`);
* ``scores.json`` -- per-frame PSNR (dB, sRGB) against the ground truth over the face and
  over the frame's wrinkle regions, and the temporal stability of the composed ratio:
  in *static* texels (where no map creases) the frame-to-frame change must be exactly 0;
  everywhere ``|log R_t - log R_{t-1}| <= sum_i |s_i(t) - s_i(t-1)| max |log R_i|`` (the
  composition is Lipschitz in the exponents), reported as the largest ratio of the two.
"""

from __future__ import annotations

import csv
import json
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ..faces.albedo import skin_albedo
from ..faces.driver import DEFAULT_DRIVER, DRIVERS
from ..faces.model import load_face_model
from ..faces.presets import IDENTITIES
from ..faces.regions import pixel_region, region_vertices
from ..io import figures
from ..io.images import to_uint8_srgb
from ..io.outputs import OutputFolder
from ..meshes.rig_maps import DEFAULT_SMOOTHING as RIG_SMOOTHING
from ..render.renderer import shared_renderer
from ..render.scene import Scene, front_camera
from ..texture.rasterize import MAX_SIZE as MAX_TEXTURE_SIZE
from ..texture.sampling import sample_texture
from ..texture.wrinklemaps import CANONICAL_AMBIENT, CANONICAL_RIG, bake_wrinkle_maps, compose
from .commands import app, check_choice, check_range, guarded, say
from .from_photo import psnr_or_none
from .progress import Progress
from .render_cmd import MAX_RENDER_SIDE

COMPOSE_MODES = ("product", "saturating")


def check_options(*, mode: str, texture_size: int, subdivisions: int) -> None:
    """The wrinkle-map options every command takes, checked before any baking."""
    check_choice("--mode", mode, COMPOSE_MODES)
    check_range("--texture-size", texture_size, 8, MAX_TEXTURE_SIZE, "texels")
    check_range("--subdivisions", subdivisions, 0, 3)


VIDEO_COLUMNS = ("geometry only", "wrinkle maps", "ground truth")
"""The video's columns, named in the title strip above them."""


def read_track(path: Path, names) -> tuple[list[str], list[dict]]:
    """(timecodes, per-frame ``{blendshape: weight}``) of an ARKit / Live Link Face CSV."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"TRACK: {path}: no such file; expected a CSV with Timecode and ARKit blendshape columns")
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or "Timecode" not in rows[0]:
        raise InputError(f"TRACK: {path}: the first row has no 'Timecode' column; expected an ARKit track header")
    header = rows[0]
    lower = {n.lower(): n for n in names}
    cols = {i: lower[h.strip().lower()] for i, h in enumerate(header) if h.strip().lower() in lower}
    if not cols:
        raise InputError(f"TRACK: {path}: no ARKit blendshape columns (e.g. 'jawOpen' or 'JawOpen')")
    tc = header.index("Timecode")
    times, frames = [], []
    for r, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        try:
            w = {name: float(row[i]) for i, name in cols.items()}
        except (ValueError, IndexError):
            raise InputError(f"TRACK: {path}: row {r} has a missing or non-numeric weight") from None
        bad = [k for k, v in w.items() if not (np.isfinite(v) and -1e-6 <= v <= 1 + 1e-6)]
        if bad:
            raise InputError(f"TRACK: {path}: row {r}: {bad[0]}={w[bad[0]]}; expected weights in [0, 1]")
        times.append(row[tc])
        frames.append({k: float(np.clip(v, 0.0, 1.0)) for k, v in w.items() if v > 0})
    if not frames:
        raise InputError(f"TRACK: {path}: no frames")
    return times, frames


def textured_panels(shading, *textures):
    """Renders of one surface with each of ``textures`` ((N, N, 3) float32 linear albedo in
    its UV layout) from one untextured render ``shading`` (a RenderResult with ``albedo=False``
    and the ``uv`` and ``depth`` passes): colour = shading x the texture sampled bilinearly
    at each covered pixel's uv, as the renderer's texture unit does (clamped to the edge;
    they agree to float32 rounding, 4.4e-7 relative measured). Returns one RenderResult
    per texture, with the shading's mask."""
    covered = np.isfinite(shading.depth)
    uv = shading.uv[covered].astype(np.float64)
    out = []
    for tex in textures:
        color = np.zeros_like(shading.color)
        color[covered] = shading.color[covered] * sample_texture(tex, uv)
        out.append(replace(shading, color=color))
    return out


def animate_track(
    track: Path,
    target: str,
    out: Path,
    *,
    size: int = 512,
    texture_size: int = 1024,
    subdivisions: int = 2,
    fps: float = 12.0,
    mode: str = "product",
    max_frames: int | None = None,
) -> dict:
    """Render the track (see the module docstring); returns the scores document."""
    if target not in IDENTITIES:
        raise InputError(f"--target: unknown identity {target!r}; valid: {', '.join(IDENTITIES)}")
    if not 64 <= size <= MAX_RENDER_SIDE or size % 16:
        raise InputError(f"--size: {size}; expected a multiple of 16 in 64..{MAX_RENDER_SIDE} (H.264 blocks)")
    if not (math.isfinite(fps) and 0 < fps <= 1000):
        raise InputError(f"--fps: {fps}; expected a frame rate in (0, 1000]")
    check_options(mode=mode, texture_size=texture_size, subdivisions=subdivisions)  # before minutes of baking
    model = load_face_model()
    times, frames = read_track(track, model.blendshape_names)
    if max_frames:
        times, frames = times[:max_frames], frames[:max_frames]
    folder = OutputFolder(out, last="scores.json")
    progress = Progress("animate", total=1 + len(frames), remaining=True).start()
    try:
        progress.begin(f"baking {target}'s wrinkle maps ({texture_size}^2 texels)")
        t0 = time.perf_counter()
        maps = bake_wrinkle_maps(model, target, size=texture_size, subdivisions=subdivisions)
        bake_s = time.perf_counter() - t0
        albedo = skin_albedo(model.identity_tone(target), size=texture_size, model=model)
        scene = Scene(front_camera(size), lights=CANONICAL_RIG, ambient=CANONICAL_AMBIENT)
        renderer = shared_renderer(size, size)
        static = maps.valid & np.all(maps.log_ratio == 0, axis=0)
        peak = np.abs(maps.log_ratio).reshape(len(maps.names), -1).max(axis=1)
        import imageio.v2 as iio

        strip = figures.title_strip(3 * size, VIDEO_COLUMNS, height_multiple=16).image
        video = folder.stage_dir() / "video.mp4"
        writer = iio.get_writer(video, fps=fps, codec="libx264", quality=8, macro_block_size=16, pixelformat="yuv420p")
        rows, prev_log, prev_s, worst_static, worst_lip, compose_s = [], None, None, 0.0, 0.0, 0.0

        def finish(k, w, r, shading, t, truth):
            """Panels, scores and the video frame of frame ``k``: run in a worker thread while
            the main thread, which owns the GL context, renders the next frame."""
            # one render of the smooth surface serves two panels: albedo and albedo x R
            g, e = textured_panels(shading, albedo, albedo * r[..., None])
            face = g.mask & t.mask
            region = face & pixel_region(region_vertices(model, w, subdivisions), truth.faces, t.face_id, t.bary)
            gd, ed, td = g.display, e.display, t.display
            frame = to_uint8_srgb(np.concatenate([gd, ed, td], axis=1), linear=False)
            writer.append_data(np.concatenate([strip, frame], axis=0))
            return {
                "frame": k,
                "timecode": times[k],
                "psnr_geometry_face": psnr_or_none(gd, td, face),
                "psnr_eri_face": psnr_or_none(ed, td, face),
                "psnr_geometry_region": psnr_or_none(gd, td, region),
                "psnr_eri_region": psnr_or_none(ed, td, region),
                "region_pixels": int(region.sum()),
            }

        t1, c1 = time.perf_counter(), time.process_time()
        pool = ThreadPoolExecutor(max_workers=1)  # one worker: frames finish in order
        try:
            pending = None
            for k, w in enumerate(frames):
                tc = time.perf_counter()
                r = compose(maps, w, mode=mode)
                compose_s += time.perf_counter() - tc
                logr = np.log(r)
                s = maps.exponents(w, mode)
                if prev_log is not None:
                    step = np.abs(logr - prev_log)
                    worst_static = max(worst_static, float(step[static].max(initial=0.0)))
                    bound = float(np.abs(s - prev_s) @ peak)
                    lip = float(step[maps.valid].max(initial=0.0))
                    worst_lip = max(worst_lip, lip / bound if bound > 0 else (0.0 if lip == 0 else np.inf))
                prev_log, prev_s = logr, s
                smooth = model.mesh(target, w, wrinkles=False, subdivisions=subdivisions)
                truth = model.mesh(target, w, wrinkles=True, subdivisions=subdivisions, albedo=albedo)
                shading = scene.render(renderer, smooth, albedo=False, passes=("uv", "depth"))
                t = scene.render(renderer, truth, passes=("face_id", "bary"))
                if pending is not None:
                    rows.append(pending.result())
                    progress.advance(f"frame {k} of {len(frames)}")
                pending = pool.submit(finish, k, w, r, shading, t, truth)
            if pending is not None:
                rows.append(pending.result())
                progress.advance(f"frame {len(frames)} of {len(frames)}")
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            writer.close()
        progress.stop()
        render_s, render_cpu = time.perf_counter() - t1, time.process_time() - c1
        folder.adopt_staged()
        doc = {
            "track": str(track),
            "target": target,
            "frames": len(frames),
            "size": [size + strip.shape[0], 3 * size],
            "columns": list(VIDEO_COLUMNS),
            "fps": fps,
            "mode": mode,
            "texture_size": texture_size,
            "subdivisions": subdivisions,
            "bake_seconds": bake_s,
            "render_fps": len(frames) / render_s,
            "frame_cpu_seconds": render_cpu / len(frames),
            "compose_seconds_per_frame": compose_s / len(frames),
            "stability": {
                "static_texels": int(static.sum()),
                "max_static_log_step": worst_static,
                "static_bound": 0.0,
                "max_step_over_lipschitz_bound": worst_lip,
                "lipschitz_bound": "|log R_t - log R_t-1| <= sum_i |s_i(t) - s_i(t-1)| max|log R_i|",
            },
            "per_frame": rows,
        }
        folder.write_text("scores.json", json.dumps(doc, indent=2) + "\n")
    except BaseException:
        progress.stop(finished=False)
        folder.abort()
        raise
    folder.commit()
    return doc


def preview_track(
    track: Path,
    target: str,
    out: Path,
    *,
    texture_size: int = 1024,
    subdivisions: int = 2,
    mesh_subdivisions: int = 1,
    fps: float = 12.0,
    mode: str = "product",
) -> list[str]:
    """The track in the browser instead of rendered frames: ``head.glb`` (the face's 52
    morph targets, albedo and wrinkle maps, :func:`eri3d.texture.wrinkle_export.encode_wrinkle_glb`)
    and ``preview.html``, the wrinkle-map viewer (:mod:`eri3d.app.wrinkle_viewer`) with the
    track embedded, playing it at ``fps``. Returns the names of the files written."""
    from ..texture.wrinkle_export import encode_wrinkle_glb
    from .wrinkle_viewer import wrinkle_viewer_html

    if target not in IDENTITIES:
        raise InputError(f"--target: unknown identity {target!r}; valid: {', '.join(IDENTITIES)}")
    if not fps > 0:
        raise InputError(f"--fps: {fps}; expected a positive frame rate")
    if mode not in ("product", "saturating"):
        raise InputError(f"--mode: {mode!r}; expected 'product' or 'saturating'")
    model = load_face_model()
    times, frames = read_track(track, model.blendshape_names)
    folder = OutputFolder(out, last="preview.html")
    try:
        maps = bake_wrinkle_maps(model, target, size=texture_size, subdivisions=subdivisions)
        albedo = skin_albedo(model.identity_tone(target), size=texture_size, model=model)
        glb = encode_wrinkle_glb(model, maps, albedo=albedo, subdivisions=mesh_subdivisions, mode=mode)
        folder.write_bytes("head.glb", glb)
        page = wrinkle_viewer_html(
            glb, title=f"eri3d animate: {Path(track).name} on {target}", track=(times, frames, fps)
        )
        folder.write_text("preview.html", page)
    except BaseException:
        folder.abort()
        raise
    return [p.name for p in folder.commit()]


def _animate_rig(track, rig, out, *, preview, size, texture_size, kind, smoothing, fps, mode) -> None:
    """``animate TRACK --rig``: :mod:`eri3d.app.rig_animate`."""
    from .rig_animate import rig_animate_track, rig_preview_track

    check_choice("--mode", mode, COMPOSE_MODES)
    if preview:
        written = rig_preview_track(track, rig, out, texture_size=texture_size, kind=kind, smoothing=smoothing,
                                    fps=fps, mode=mode)  # fmt: skip
        say(f"eri3d animate --preview: {track.name} on {rig.name}; open {(Path(out) / 'preview.html').resolve()} "
            f"(wrote {len(written)} files)")  # fmt: skip
        return
    doc = rig_animate_track(track, rig, out, size=size, texture_size=texture_size, kind=kind, smoothing=smoothing,
                            fps=fps)  # fmt: skip
    rows = [r for r in doc["per_frame"] if r["psnr_baseline_moving"] is not None and r["psnr_maps_moving"] is not None]
    base = np.mean([r["psnr_baseline_moving"] for r in rows]) if rows else float("nan")
    maps = np.mean([r["psnr_maps_moving"] for r in rows]) if rows else float("nan")
    say(
        f"eri3d animate: {doc['frames']} frames on {rig.name} ({kind} maps); moving part: PSNR {base:.2f} dB "
        f"{doc['columns'][0]} -> {maps:.2f} dB with maps, against the full shapes; wrote {Path(out).resolve()}"
    )


@app.command("animate")
@guarded
def animate(
    track: Path = typer.Argument(
        None, help="ARKit / Live Link Face blendshape CSV (Timecode + the 52 names); or use --from-photo."
    ),
    from_photo: Path = typer.Option(
        None,
        "--from-photo",
        help="Instead of a track: a photo whose expression (MediaPipe's 52 blendshape scores, the "
        "'landmarks' extra) is put on --target.",
    ),
    neutral: Path = typer.Option(
        None, "--neutral", help="With --from-photo: a neutral photo of the same person; its scores are subtracted."
    ),
    driver: str = typer.Option(
        None,
        "--driver",
        help=f"With --from-photo: how scores become weights: {', '.join(DRIVERS)} (default: neutral with "
        f"--neutral, else {DEFAULT_DRIVER}).",
    ),
    calibration: Path = typer.Option(
        None, "--calibration", help="With --driver calibrated: a calibration JSON (default: the shipped one)."
    ),
    target: str = typer.Option(
        "diego",
        "--target",
        help=f"The face that plays it: {', '.join(IDENTITIES)}; with --from-photo also a mesh file "
        "(.obj, .glb, .gltf, .ply) with --landmarks.",
    ),
    landmarks: Path = typer.Option(
        None,
        "--landmarks",
        help="With --from-photo and a mesh --target: its iBUG-68 landmarks file, or 'auto' (as map3d's).",
    ),
    source: str = typer.Option(
        "default", "--source", help="With --from-photo and a mesh --target: the built-in face whose maps it gets."
    ),
    floor: float = typer.Option(0.0, "--floor", help="With --from-photo: weights below this become 0 (noise)."),
    out: Path = typer.Option(Path("eri3d-animate"), "--out", "-o", help="Output folder (created if missing)."),
    size: int = typer.Option(512, "--size", help="Render size in pixels (each panel)."),
    texture_size: int = typer.Option(1024, "--texture-size", help="Wrinkle map size in texels."),
    subdivisions: int = typer.Option(2, "--subdivisions", help="Loop subdivision level of the meshes (0-3)."),
    fps: float = typer.Option(12.0, "--fps", help="Frame rate of the video (one track row per frame)."),
    mode: str = typer.Option("product", "--mode", help="Composition: 'product' or 'saturating'."),
    preview: bool = typer.Option(
        False,
        "--preview",
        help="With a TRACK: render no frames; write head.glb and preview.html, the browser viewer "
        "playing the track (morphs and wrinkle maps at its weights, --fps).",
    ),
    rig: Path = typer.Option(
        None,
        "--rig",
        help="With a TRACK: play it on your own rig (a folder of ARKit-named shapes with neutral.obj, or a "
        ".glb with morph targets) instead of --target, with maps baked in the rig's own UVs.",
    ),
    maps_kind: str = typer.Option(
        "detail",
        "--maps",
        help="With --rig: 'detail' (smoothed morphs x detail maps) or 'full' (full morphs, "
        "maps of the whole shading change, unlit).",
    ),
    smoothing: float = typer.Option(
        RIG_SMOOTHING, "--smoothing", help="With --rig --maps detail: the morphs' low-pass width in mean edge lengths."
    ),
) -> None:
    """Play a blendshape track, or the expression of a photo (--from-photo), on a face with
    composed ERI wrinkle maps. A track gives a video of geometry only | wrinkle maps |
    ground truth with per-frame PSNR and ratio stability (or, with --preview, a page that
    plays it in the browser); a photo gives renders, the new texture, the textured mesh
    (OBJ, GLB) and the weights it read."""
    if (track is None) == (from_photo is None):
        raise InputError("animate: give a TRACK.csv or --from-photo PHOTO (one of them)")
    if rig is not None:
        if from_photo is not None:
            if preview:
                raise InputError("--preview: only with a TRACK.csv (a photo's result is not a track)")
            if landmarks is not None:
                raise InputError("--landmarks: not with --rig (the rig needs no registration)")
            from .rig_animate import rig_photo

            doc = rig_photo(from_photo, rig, out, neutral=neutral, driver=driver, calibration=calibration,
                            floor=floor, size=size, texture_size=texture_size, kind=maps_kind,
                            smoothing=smoothing)  # fmt: skip
            r = doc["render"]
            say(f"eri3d animate: {from_photo.name} -> {rig.name} ({len(doc['shape_weights'])} shapes); moving part: "
                f"PSNR {r['psnr_baseline_moving'] or float('nan'):.2f} dB {doc['columns'][0]} -> "
                f"{r['psnr_maps_moving'] or float('nan'):.2f} dB with maps; wrote {len(doc['files'])} files to "
                f"{Path(out).resolve()}")  # fmt: skip
            return
        for option, value in (("--neutral", neutral), ("--landmarks", landmarks), ("--driver", driver),
                              ("--calibration", calibration)):  # fmt: skip
            if value is not None:
                raise InputError(f"{option}: only with --from-photo")
        _animate_rig(track, rig, out, preview=preview, size=size, texture_size=texture_size, kind=maps_kind,
                     smoothing=smoothing, fps=fps, mode=mode)  # fmt: skip
        return
    if from_photo is None:
        for option, value in (("--neutral", neutral), ("--landmarks", landmarks), ("--driver", driver),
                              ("--calibration", calibration)):  # fmt: skip
            if value is not None:
                raise InputError(f"{option}: only with --from-photo")
    elif preview:
        raise InputError("--preview: only with a TRACK.csv (a photo's result is not a track)")
    else:
        from .from_photo import animate_photo, top_weights

        doc = animate_photo(
            from_photo, target, out, neutral=neutral, source=source, landmarks=landmarks, size=size,
            texture_size=texture_size, subdivisions=subdivisions, mode=mode, floor=floor, driver=driver,
            calibration=calibration,
        )  # fmt: skip
        front = next((r for r in doc.get("psnr_db_srgb", []) if r["view"] == "front"), None)
        scored = (
            f"; front view, wrinkle regions: PSNR {front['psnr_geometry_region']:.2f} dB geometry only -> "
            f"{front['psnr_maps_region']:.2f} dB with wrinkle maps"
            if front and front["psnr_geometry_region"] and front["psnr_maps_region"]
            else ""
        )
        say(
            f"eri3d animate: {from_photo.name} -> {Path(target).name}: {top_weights(doc['weights'])}{scored}; "
            f"wrote {len(doc['files'])} files to {Path(out).resolve()}"
        )
        return
    if preview:
        written = preview_track(track, target, out, texture_size=texture_size, subdivisions=subdivisions, fps=fps,
                                mode=mode)  # fmt: skip
        say(f"eri3d animate --preview: {track.name} on {target}; open {(Path(out) / 'preview.html').resolve()} "
            f"(wrote {len(written)} files)")  # fmt: skip
        return
    doc = animate_track(
        track, target, out, size=size, texture_size=texture_size, subdivisions=subdivisions, fps=fps, mode=mode
    )
    rows = doc["per_frame"]
    scored = [r for r in rows if r["psnr_geometry_region"] is not None and r["psnr_eri_region"] is not None]
    geo = np.mean([r["psnr_geometry_region"] for r in scored]) if scored else float("nan")
    eri = np.mean([r["psnr_eri_region"] for r in scored]) if scored else float("nan")
    say(
        f"eri3d animate: {doc['frames']} frames of {target}; wrinkle regions: PSNR {geo:.2f} dB geometry only -> "
        f"{eri:.2f} dB with wrinkle maps; {doc['render_fps']:.2f} frames/s; wrote {Path(out).resolve()}"
    )


@app.command("wrinklemaps")
@guarded
def wrinklemaps(
    target: str = typer.Option("diego", "--target", help=f"The face to bake for: {', '.join(IDENTITIES)}."),
    out: Path = typer.Option(Path("eri3d-wrinklemaps"), "--out", "-o", help="Output folder (created if missing)."),
    texture_size: int = typer.Option(1024, "--texture-size", help="Wrinkle map and albedo size in texels."),
    subdivisions: int = typer.Option(2, "--subdivisions", help="Mesh level of the bake (0-3)."),
    mesh_subdivisions: int = typer.Option(1, "--mesh-subdivisions", help="Mesh level of the GLB (0-3)."),
    mode: str = typer.Option("product", "--mode", help="Composition the GLB's recipe names: product|saturating."),
    rig: Path = typer.Option(
        None,
        "--rig",
        help="Bake your own rig instead of --target: a folder of ARKit-named shapes with neutral.obj, or a .glb "
        "with morph targets; maps in the rig's own UVs (UDIM tiles kept), rig.glb with its morphs.",
    ),
    maps_kind: str = typer.Option(
        "detail",
        "--maps",
        help="With --rig: 'detail' (smoothed morphs x detail maps, lit) or 'full' (full "
        "morphs, maps of the whole shading change, unlit).",
    ),
    smoothing: float = typer.Option(
        RIG_SMOOTHING, "--smoothing", help="With --rig --maps detail: the morphs' low-pass width in mean edge lengths."
    ),
    size: int = typer.Option(256, "--size", help="With --rig: size of the front renders that score the maps."),
) -> None:
    """Bake a face's per-blendshape ERI wrinkle maps and export them for engines:
    ``head.glb`` (52 named morph targets, albedo, packed maps in extras), ``blend.json``
    (how to blend them), ``wrinkle_<k>.png`` (the packed maps) and ``viewer.html``
    (three.js sliders driving morphs and maps)."""
    from ..io.images import encode_png
    from ..texture.wrinkle_export import blend_description, encode_log_maps, encode_wrinkle_glb
    from .wrinkle_viewer import wrinkle_viewer_html

    if rig is not None:
        from .rig_animate import rig_wrinklemaps

        check_choice("--mode", mode, COMPOSE_MODES)
        check_range("--size", size, 16, 2048, "pixels")
        doc = rig_wrinklemaps(rig, out, texture_size=texture_size, kind=maps_kind, smoothing=smoothing, mode=mode,
                              size=size)  # fmt: skip
        typer.echo(
            f"eri3d wrinklemaps: {len(doc['carried'])} {maps_kind} maps of {rig.name} on {len(doc['tiles'])} tiles; "
            f"wrote {out.resolve()}"
        )
        return
    if target not in IDENTITIES:
        raise InputError(f"--target: unknown identity {target!r}; valid: {', '.join(IDENTITIES)}")
    check_options(mode=mode, texture_size=texture_size, subdivisions=subdivisions)
    check_range("--mesh-subdivisions", mesh_subdivisions, 0, 3)
    folder = OutputFolder(out, last="viewer.html")
    progress = Progress("wrinklemaps", total=2).start()
    try:
        progress.begin(f"baking {target}'s wrinkle maps ({texture_size}^2 texels)")
        model = load_face_model()
        maps = bake_wrinkle_maps(model, target, size=texture_size, subdivisions=subdivisions)
        progress.begin("exporting head.glb, the maps and the viewer")
        albedo = skin_albedo(model.identity_tone(target), size=texture_size, model=model)
        glb = encode_wrinkle_glb(model, maps, albedo=albedo, subdivisions=mesh_subdivisions, mode=mode)
        folder.write_bytes("head.glb", glb)
        for k, im in enumerate(encode_log_maps(maps.log_ratio)):
            folder.write_bytes(f"wrinkle_{k}.png", encode_png(im, linear=False))
        folder.write_text("blend.json", json.dumps(blend_description(maps, mode=mode), indent=2) + "\n")
        folder.write_text("viewer.html", wrinkle_viewer_html(glb, title=f"eri3d wrinkle maps: {target}"))
        progress.stop()
    except BaseException:
        progress.stop(finished=False)
        folder.abort()
        raise
    written = folder.commit()
    typer.echo(f"eri3d wrinklemaps: {len(maps.names)} maps for {target}; wrote {len(written)} files to {out.resolve()}")
