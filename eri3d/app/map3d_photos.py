"""``eri3d map3d --source-photos A.png A_prime.png``: the expression of a photo pair of one
person (with ``--source A.obj --source-landmarks L``, a mesh of that person gives the fit
A's shape) onto a built-in ``--target`` or a mesh with ``--landmarks``
(:mod:`eri3d.meshes.photos`: the model fitted to the photos, both projected into its UV,
their ratio carried to B).

Writes what a map3d run writes (``texture.png``, ``texture_linear.npz``, ``eri.png``,
``eri.npz``, ``B_prime.obj`` / ``.glb``; for a mesh B in the file's own layout,
:func:`eri3d.app.map3d.write_user_outputs`), ``photos_uv.png`` (A and A' projected into
the model's UV, and their raw ratio, cropped to the face), ``renders.png`` (front and 3/4:
geometry only | with the photos' ERI; a photo pair has no ground truth) and
``scores.json`` (the fit: identity, points' RMS, camera, weights; the ERI; B's
registration for a mesh).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..faces.model import load_face_model
from ..faces.presets import IDENTITIES
from ..io.images import encode_png, read_image
from ..io.meshfiles import MESH_FORMATS
from ..io.outputs import OutputFolder
from ..io.pointfiles import load_mesh_landmarks, load_model_side
from ..render.renderer import shared_renderer
from ..render.scene import Scene, default_scene, front_camera
from .commands import detail, say
from .outputs3d import (
    AUTO,
    VIEWS,
    auto_landmarks,
    read_target,
    renders_figure,
    write_builtin_outputs,
    write_user_outputs,
)

MAX_PHOTO_PIXELS = 40_000_000
"""Photos larger than this are refused from their header."""
MAX_PHOTO_SIDE = 1024
"""Photos are scaled down (both by one factor) so that their longer side is at most this
(pixels): the projection needs no more, and the fit renders at the photo's size."""
PHOTO_GEOMETRIES = ("none", "model")
KINDS = {"geometry": "geometry only", "eri": "with the photos' ERI"}


def read_photo_pair(paths) -> tuple[np.ndarray, np.ndarray]:
    """Both photos, linear float32, checked to be one size, scaled by one factor to at most
    :data:`MAX_PHOTO_SIDE`; one-line InputErrors name the photo."""
    from skimage.transform import rescale

    from ..meshes.photos import check_photo_pair

    photos = [read_image(Path(p), max_pixels=MAX_PHOTO_PIXELS) for p in paths]
    names = tuple(f"--source-photos {p}" for p in paths)
    check_photo_pair(*photos, names=names)
    out = []
    for img in photos:
        img = np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img[..., :3]
        s = MAX_PHOTO_SIDE / max(img.shape[:2])
        if s < 1:
            img = rescale(img, s, order=1, anti_aliasing=True, channel_axis=2)
        out.append(np.ascontiguousarray(img, dtype=np.float32))
    return out[0], out[1]


def check_photo_options(
    *, source, source_expression, source_rig, weights, source_landmarks, geometry
) -> tuple[str | None, Path | None, str]:
    """The fit's identity (None: the best built-in one), a mesh of A (or None) and the
    geometry, or a one-line InputError for options that do not go with ``--source-photos``."""
    for option, value in (
        ("--source-rig", source_rig),
        ("--source-expression", source_expression),
        ("--weights", weights),
    ):
        if value is not None:
            raise InputError(f"{option}: not with --source-photos (the photo pair is the source A, A')")
    mesh = source is not None and Path(source).suffix.lower() in MESH_FORMATS
    if source is not None and not mesh and source not in IDENTITIES:
        raise InputError(
            f"--source: {source!r} with --source-photos; expected a built-in identity to fit to the photos "
            f"({', '.join(IDENTITIES)}), a mesh file of A ({', '.join(MESH_FORMATS)}) or none (the best identity)"
        )
    if mesh and source_landmarks is None:
        raise InputError(f"--source-landmarks: the mesh of A ({source}) needs its landmarks to fit the face model")
    if mesh and source_landmarks == AUTO:
        raise InputError("--source-landmarks auto: not yet with a mesh --source; give a landmarks file")
    if not mesh and source_landmarks is not None:
        raise InputError("--source-landmarks: with --source-photos only for a mesh --source of A")
    geometry = "model" if geometry == "auto" else geometry
    if geometry not in PHOTO_GEOMETRIES:
        raise InputError(
            f"--geometry: {geometry!r} with --source-photos; expected 'model' (B gets the expression fitted from "
            "A', the default) or 'none' (B stays neutral)"
        )
    return (None, Path(source), geometry) if mesh else (source, None, geometry)


def _photos_uv(res) -> np.ndarray:
    """uint8 sRGB: A and A' in the model's UV and their raw ratio, cropped to the seen texels."""
    from ..core.color import linear_to_srgb
    from ..core.ratio import ratio_to_display
    from ..io import figures

    pr = res.ratio
    seen = pr.raw.valid
    rows, cols = np.nonzero(seen) if seen.any() else (np.array([0, seen.shape[0] - 1]),) * 2
    box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    ratio = ratio_to_display(pr.raw.ratio)
    ratio = ratio if ratio.ndim == 3 else np.repeat(ratio[..., None], 3, axis=2)
    ratio = ratio.astype(np.float32) / (255.0 if ratio.dtype == np.uint8 else 1.0)
    panels = [
        figures.Panel(linear_to_srgb(np.clip(pr.a.texture[box], 0, 1)), "A in the model's UV"),
        figures.Panel(linear_to_srgb(np.clip(pr.a_prime.texture[box], 0, 1)), "A' in the model's UV"),
        figures.Panel(ratio[box], "A' / A (before the filter)"),
    ]
    side = max(rows.max() - rows.min() + 1, cols.max() - cols.min() + 1)
    scale = max(1, 320 // side)
    return figures.grid([panels], panel_size=(scale * side, scale * side)).image


def map_photo_source(
    *,
    photos,
    source: str | None,
    target: str,
    source_mesh: Path | None = None,
    source_landmarks: str | None = None,
    landmarks: str | None,
    out: Path,
    use: str,
    geometry: str,
    frames: str,
    texture_size: int,
    size: int,
    subdivisions: int,
    part_overrides: dict,
) -> None:
    """The command's body for ``--source-photos`` (module docstring)."""
    from ..meshes.photos import map_photo_expression
    from ..meshes.unwrap import prepare_user_mesh

    photo_paths = [Path(p) for p in photos]
    builtin = target in IDENTITIES
    if not builtin and landmarks is None:
        raise InputError(f"--landmarks: a mesh --target ({target}) needs its landmarks: a file, or 'auto'")
    if builtin and landmarks is not None:
        raise InputError("--landmarks: only for a mesh --target, not a built-in identity")
    a, a_prime = read_photo_pair(photo_paths)
    model = load_face_model()
    scene = default_scene(size)
    data = None if builtin else read_target(Path(target))
    auto = not builtin and str(landmarks) == AUTO
    marks = side = None
    if not builtin and not auto:
        marks = load_mesh_landmarks(Path(landmarks), mesh=data)
        side = load_model_side(Path(landmarks))
    a_data = a_marks = None
    if source_mesh is not None:
        a_data = read_target(source_mesh)
        a_marks = load_mesh_landmarks(Path(source_landmarks), mesh=a_data)
    protect = photo_paths + ([Path(target)] if not builtin else []) + ([Path(landmarks)] if marks is not None else [])
    protect += [source_mesh, Path(source_landmarks)] if source_mesh is not None else []
    folder = OutputFolder(out, last="scores.json", protect=[p for p in protect if p.is_file()])
    try:
        names = tuple(f"--source-photos {p}" for p in photo_paths)
        options = {}
        target_arg = target
        found = None
        if not builtin:
            target_arg = prepare_user_mesh(data, texture_size)
            if auto:
                found, marks, side = auto_landmarks(folder, model, target_arg.mesh, Path(target))
            options = {"frames": frames, "part_overrides": part_overrides, "model_landmarks": side}
        neutral = reg_a = None
        if a_data is not None:
            from ..meshes.photos import neutral_from_mesh

            detail(f"fitting the face model to {source_mesh.name}, the mesh of A")
            neutral, reg_a = neutral_from_mesh(
                model, a_data, a_marks, subdivisions=subdivisions, texture_size=texture_size,
                part_overrides=part_overrides,
            )  # fmt: skip
        detail(f"fitting the face model to {photo_paths[0].name} and {photo_paths[1].name}")
        res = map_photo_expression(
            model, a, a_prime, target_arg, scene, landmarks=marks, geometry=geometry, use=use,
            texture_size=texture_size, subdivisions=subdivisions, identity=source, names=names, neutral=neutral,
            **options,
        )  # fmt: skip
        fit = res.fit
        detail(
            f"fitted {fit.identity} (points {fit.a.rms_px:.1f} px RMS on A, {fit.a_prime.rms_px:.1f} px on A'); "
            f"{int(res.ratio.eri.valid.sum())} texels seen in both photos"
        )
        if builtin:
            write_builtin_outputs(folder, res)
        else:
            write_user_outputs(folder, res)
        folder.write_bytes("photos_uv.png", encode_png(_photos_uv(res)))
        renderer = shared_renderer(size, size)
        to_model = res.registration.to_model_frame if res.registration is not None else (lambda m: m)
        renders = {}
        for view, yaw in VIEWS.items():
            lit = scene.with_camera(front_camera(size, yaw_deg=yaw))
            shown = Scene(lit.camera, lights=(), ambient=(1.0, 1.0, 1.0)) if res.unlit else lit
            renders[f"{view}_geometry"] = shown.render(renderer, to_model(res.geometry_only), supersample=3).display
            renders[f"{view}_eri"] = shown.render(renderer, to_model(res.mesh), supersample=3).display
        title = f"{photo_paths[0].name} -> {photo_paths[1].name} on {Path(target).name} (no ground truth)"
        eri_title = ("detail ERI" if geometry == "model" else "the photos' ERI") + " (UV, face)"
        fig = renders_figure(res, renders, title=title, user_mesh=not builtin, kind_titles=KINDS, eri_title=eri_title)
        folder.write_bytes("renders.png", encode_png(fig))
        cam = fit.a.camera
        doc = {
            "source_photos": [str(p) for p in photo_paths],
            "target": target,
            "use": use,
            "geometry": geometry,
            "fit": {
                "identity": fit.identity,
                "identity_rms_px": fit.identity_rms,
                "points_used": int(len(fit.points.index)),
                "rms_px": {"A": fit.a.rms_px, "A_prime": fit.a_prime.rms_px},
                "camera": {"yfov_deg": float(np.rad2deg(cam.yfov)), "eye_m": cam.pose[:3, 3].tolist()},
                "weights_A_prime": fit.a_prime.weights,
                "photo_size": [int(a.shape[1]), int(a.shape[0])],
            },
            "eri": {
                "valid_texels_model_uv": int(res.ratio.eri.valid.sum()),
                "ratio_range": [float(res.eri.ratio.min()), float(res.eri.ratio.max())],
            },
        }
        if res.registration is not None:
            reg = res.registration
            doc["registration"] = asdict(reg.residual) | {"scale": reg.similarity.scale}
            doc["uv_layout"] = res.user.layout_summary()
            if found is not None:
                doc["landmarks"] = {"file": "landmarks_auto.json", "kept": int(found.kept.sum())}
        if reg_a is not None:
            doc["source_mesh"] = str(source_mesh)
            doc["source_registration"] = asdict(reg_a.residual) | {
                "scale": reg_a.similarity.scale,
                "identity_fit_mm": reg_a.shape.rms_mm if reg_a.shape is not None else None,
            }
        folder.write_text("scores.json", json.dumps(doc, indent=2, default=float) + "\n")
    except BaseException:
        folder.abort()
        raise
    written = folder.commit()
    say(
        f"eri3d map3d: photos {photo_paths[0].name}, {photo_paths[1].name} -> {Path(target).name} "
        f"({use}, geometry {geometry}, fitted {fit.identity}); wrote {len(written)} files to {Path(out).resolve()}"
    )
