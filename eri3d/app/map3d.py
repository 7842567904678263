"""``eri3d map3d``: texture-space expression mapping (Section 6) onto a built-in face or a
user's mesh.

``--target`` is a built-in identity, or a mesh file (``.obj``, ``.glb``, ``.gltf``,
``.ply``) with ``--landmarks``: a file (:func:`eri3d.io.pointfiles.load_mesh_landmarks`)
or ``auto``, found on a front render of the mesh
(:func:`eri3d.meshes.autolandmarks.detect_mesh_landmarks`, the ``eri3d[landmarks]``
extra; the jaw line and inner lips are dropped, they do not lift onto the surface;
they pair with the detector's own points on the model's template,
:func:`eri3d.meshes.autolandmarks.model_landmarks`, not its landmark vertices) and
written as ``landmarks_auto.json`` (a landmarks file to correct and pass back; it carries
those model-side points, :func:`eri3d.io.pointfiles.load_model_side`) and
``landmarks_auto.png`` (the render with the kept points green, the dropped red). The face
model is registered to it and the expression and ERI carried over
(:func:`eri3d.meshes.map_to_user_mesh`) with ``--frames global`` (unrotated, the
default: :data:`eri3d.meshes.transfer.DEFAULT_FRAMES`) or ``local`` (surface frames); its renders are
geometry only | with the ERI (there is no ground truth), seen in the model frame, the UV
pictures cropped to where the ratio departs from 1, and
``scores.json`` holds the fit's residuals, the frames and the landmarks used instead of
scores.

Registered on the command line by :mod:`eri3d.app.cli`. Writes into the output folder:

* ``texture.png`` -- B's new texture, 16-bit sRGB PNG (lossless enough to compute with;
  ``read_image`` decodes it to linear), and ``texture_linear.npz`` (float32 linear,
  ``numpy.load(...)["texture"]``);
* ``eri.png`` (the ERI as :func:`~eri3d.core.ratio.ratio_to_display` shows it) and
  ``eri.npz`` (float32 ``ratio`` and bool ``valid``);
* ``B_prime.obj`` + ``.mtl`` + texture PNG, and ``B_prime.glb``: the textured mesh;
* ``renders.png``: the ERI and the new texture in UV (cropped to the face, the whole layout
  as an inset, a log-scale colour bar), beside the titled front and 3/4 views: geometry
  only | with ERI | ground truth;
* ``scores.json``: PSNR/SSIM of geometry only and with the ERI against the ground truth.

For a mesh ``--target`` the outputs follow the file (:func:`eri3d.io.meshwrite.write_like_source`):
``B_prime.obj`` is the user's own OBJ text with its ``v`` lines moved (same count and order,
the same faces -- quads stay quads -- groups and materials; ``vn`` lines turned with the
surface) and its MTL rewritten next to it with ``map_Kd`` pointing to the new textures;
``B_prime.glb`` has one primitive per material and UV tile; a PLY target also gets
``B_prime.ply`` (same vertex order, polygons kept) when its texture is one image. Where the
file's UVs lie in several UDIM tiles, or its materials have textures of their own, every
texture output is written per tile of each texture set, with the suffix ``<label>.<tile>``:
``texture.1001.png``, ``texture.1002.png``, ... for the main set, e.g.
``texture_M_ScleraLeft.1001.png`` for another material's texture, ``texture_unwrapped.png``-
style names for materials xatlas re-unwrapped (their own tile 1001); the same for
``eri<suffix>.png``, for the mesh's textures (``B_prime.1001.png``, ...; a set of several
tiles is ``B_prime.<UDIM>.png`` in the MTL), and for the arrays: ``texture_linear.npz``
holds ``texture<suffix>`` per tile and ``eri.npz`` ``ratio<suffix>`` and ``valid<suffix>``.
A layout in tile 1001 only, with one texture, keeps the plain names above.
``scores.json`` says under ``uv_layout`` whether the file's layout was kept (and its tiles)
or where xatlas made a fresh one, and why.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from ..faces.model import load_face_model
from ..faces.presets import EXPRESSIONS, IDENTITIES
from ..faces.regions import pixel_region, region_vertices
from ..io.images import encode_png
from ..io.meshfiles import MESH_FORMATS
from ..io.outputs import OutputFolder
from ..io.pointfiles import load_mesh_landmarks, load_model_side
from ..meshes.transfer import DEFAULT_FRAMES
from ..render.renderer import shared_renderer
from ..render.scene import Scene, default_scene, front_camera
from ..texture.builtin import map_builtin
from ..texture.rasterize import MAX_SIZE as MAX_TEXTURE_SIZE
from ..validate.scoring import compare_to_truth
from .commands import MAX_RENDER_SIDE, check_range, detail, guarded, say
from .outputs3d import (
    AUTO,
    VIEWS,
    auto_landmarks,
    read_target,
    renders_figure,
    tile_suffixes,
    write_builtin_outputs,
    write_user_outputs,
)
from .progress import Progress

FRAMES = ("local", "global")
MODEL_SIDE_DETECTED = "the detector's points on the template (offsets cancelled)"
MODEL_SIDE_VERTICES = "the model's landmark vertices"


def _render_views(result, model, expression, size: int, subdivisions: int, supersample: int):
    renderer = shared_renderer(size, size)
    rows, renders = [], {}
    base = default_scene(size)
    inside = region_vertices(model, expression, subdivisions)
    for view, yaw in VIEWS.items():
        lit = base.with_camera(front_camera(size, yaw_deg=yaw))
        shown = Scene(lit.camera, lights=(), ambient=(1.0, 1.0, 1.0)) if result.unlit else lit
        geo = shown.render(renderer, result.geometry_only, supersample=supersample)
        eri = shown.render(renderer, result.mesh, supersample=supersample)
        truth = lit.render(renderer, result.truth, supersample=supersample, passes=("face_id", "bary"))
        face = truth.mask & geo.mask & eri.mask
        region = face & pixel_region(inside, result.truth.faces, truth.face_id, truth.bary)
        scores = compare_to_truth(
            expression, view, geo.display, eri.display, truth.display, {"face": face, "expression": region}
        )
        rows += [{**s.__dict__, "view": s.__dict__.pop("shading")} for s in scores]
        renders |= {f"{view}_geometry": geo.display, f"{view}_eri": eri.display, f"{view}_truth": truth.display}
    return rows, renders


def _check_output_options(*, use, frames, size, texture_size, subdivisions) -> None:
    """The options every map3d source shares (built-in, mesh pair or rig, photos), checked
    before any work."""
    from ..errors import InputError

    if frames is not None and frames not in FRAMES:
        raise InputError(f"--frames: {frames!r}; expected 'local' or 'global'")
    if use not in ("shaded", "appearance"):
        raise InputError(f"--use: {use!r}; expected 'shaded' or 'appearance'")
    check_range("--size", size, 64, MAX_RENDER_SIDE // 3, "pixels (renders are supersampled 3x)")
    check_range("--texture-size", texture_size, 8, MAX_TEXTURE_SIZE, "texels")
    check_range("--subdivisions", subdivisions, 0, 3)


@guarded
def map3d(
    source: str = typer.Option(
        None,
        "--source",
        show_default=False,
        help=f"Person A, whose expression is mapped: {', '.join(IDENTITIES)} (default erik), or a mesh file of "
        "A's neutral face (with --source-expression); with --source-photos, the built-in identity fitted to the "
        "photos (default: the best one) or a mesh of A (with --source-landmarks) that gives the fit A's shape.",
    ),
    source_photos: tuple[Path, Path] = typer.Option(
        None,
        "--source-photos",
        show_default=False,
        help="Two photos of one person, neutral (A) and with the expression (A'), one camera and size: the face "
        "model is fitted to them (needs pip install 'eri3d[landmarks]'), both are projected into its UV and "
        "their ratio goes onto the target's texture.",
    ),
    source_expression: str = typer.Option(
        None, "--source-expression", help="A' for a mesh --source: the same person with the expression, same topology."
    ),
    source_rig: str = typer.Option(
        None,
        "--source-rig",
        help="A blendshape rig as the source: a folder (neutral.obj + ARKit-named shapes, e.g. mouthSmile_L.obj) or "
        "a .glb with named morph targets; A' = neutral + shapes at --weights.",
    ),
    weights: str = typer.Option(
        None,
        "--weights",
        help="For --source-rig: a preset name or NAME=VALUE,... (ARKit names, or _L/_R); default: "
        "--expression's preset.",
    ),
    source_landmarks: str = typer.Option(
        None,
        "--source-landmarks",
        help="For a mesh or rig source of another topology than the target, or a mesh of A with --source-photos: "
        "A's iBUG-68 landmarks (a file, as --landmarks); default the target's when they share a topology.",
    ),
    geometry: str = typer.Option(
        "auto",
        "--geometry",
        help="For a mesh or rig source: how B gets A's motion: 'direct' (vertex by vertex, A and B of one "
        "topology), 'model' (through the face model), 'none' (B stays neutral, the ERI carries the shading "
        "change), 'auto' (direct when the topologies match, else model; model for --source-photos).",
    ),
    expression: str = typer.Option("smile", "--expression", help=f"A's expression: {', '.join(EXPRESSIONS)}."),
    target: str = typer.Option(
        "diego",
        "--target",
        help="Person B, who receives it: a built-in identity, or a mesh file (.obj, .glb, .gltf, .ply) "
        "with --landmarks.",
    ),
    landmarks: str = typer.Option(
        None,
        "--landmarks",
        help="For a mesh --target: its iBUG-68 landmarks, .json ({name: vertex index or [x, y, z]}, or a "
        "list of 68) or .txt (68 lines of an index or 'x y z'); or 'auto': found on a front render of the "
        "mesh (needs pip install 'eri3d[landmarks]'; the face must look along +Z, +Y up) and paired with the "
        "detector's points on the model's template, written to landmarks_auto.json and .png to inspect, "
        "correct and pass back.",
    ),
    frames: str = typer.Option(
        None,
        "--frames",
        help="For a mesh --target: 'global' (default) carries the expression's displacements unrotated, "
        "which scored 0.7-4.7 dB higher on every pair with a known truth (built-in and ICT FaceKit heads); "
        "'local' in surface frames, for a head shaped far from any of those.",
    ),
    out: Path = typer.Option(Path("eri3d-map3d"), "--out", "-o", help="Output folder (created if missing)."),
    use: str = typer.Option(
        "shaded",
        "--use",
        help="'shaded': B's albedo times the detail ERI, for a renderer that lights the mesh; "
        "'appearance': B's lit texture times the ERI, shown unlit.",
    ),
    texture_size: int = typer.Option(1024, "--texture-size", help="Texture size in texels."),
    size: int = typer.Option(512, "--size", help="Render size in pixels."),
    subdivisions: int = typer.Option(2, "--subdivisions", help="Loop subdivision level of the meshes (0-3)."),
    parts: str = typer.Option(
        None,
        "--parts",
        help="For a mesh --target: override how its parts are told apart, NAME=ROLE,... with NAME a material, "
        "group or piece:N and ROLE skin (fitted, carries the ERI), rigid (moves as one body: eyes, teeth) or "
        "follow (rides on the skin: lashes, tear shells); by default found from names and shapes "
        "(scores.json lists the parts and why).",
    ),
) -> None:
    """Map a built-in person's expression, with its creases, onto another built-in person or a
    user's mesh in texture space (the paper's Section 6): new texture, textured mesh (OBJ,
    GLB) and renders."""
    from ..errors import InputError

    user_mesh = Path(target).suffix.lower() in MESH_FORMATS
    _check_output_options(use=use, frames=frames, size=size, texture_size=texture_size, subdivisions=subdivisions)
    if source_photos is not None:
        from ..meshes.parts import parse_part_overrides
        from .map3d_photos import check_photo_options, map_photo_source

        identity, source_mesh, photo_geometry = check_photo_options(
            source=source,
            source_expression=source_expression,
            source_rig=source_rig,
            weights=weights,
            source_landmarks=source_landmarks,
            geometry=geometry,
        )
        if not user_mesh and target not in IDENTITIES:
            raise InputError(
                f"--target: unknown identity {target!r}; valid: {', '.join(IDENTITIES)}, or a mesh file "
                f"({', '.join(MESH_FORMATS)})"
            )
        map_photo_source(
            photos=source_photos,
            source=identity,
            source_mesh=source_mesh,
            source_landmarks=source_landmarks,
            target=target,
            landmarks=landmarks,
            out=out,
            use=use,
            geometry=photo_geometry,
            frames=frames or DEFAULT_FRAMES,
            texture_size=texture_size,
            size=size,
            subdivisions=subdivisions,
            part_overrides=parse_part_overrides(parts),
        )
        return
    source = source or "erik"
    user_source = source_rig is not None or Path(source).suffix.lower() in MESH_FORMATS
    if user_source:
        from ..meshes.parts import parse_part_overrides
        from .map3d_source import map_user_source

        map_user_source(
            source=source,
            source_expression=source_expression,
            source_rig=source_rig,
            weights=weights,
            expression=expression,
            source_landmarks=source_landmarks,
            target=target,
            landmarks=landmarks,
            out=out,
            use=use,
            geometry=geometry,
            frames=frames or DEFAULT_FRAMES,
            texture_size=texture_size,
            size=size,
            subdivisions=subdivisions,
            part_overrides=parse_part_overrides(parts),
        )
        return
    for option, value in (
        ("--source-expression", source_expression),
        ("--weights", weights),
        ("--source-landmarks", source_landmarks),
    ):
        if value is not None:
            raise InputError(f"{option}: only with a mesh --source or a --source-rig")
    if geometry != "auto":
        raise InputError("--geometry: only with a mesh --source or a --source-rig")
    for name, value in (("--source", source),) + (() if user_mesh else (("--target", target),)):
        if value not in IDENTITIES:
            raise InputError(
                f"{name}: unknown identity {value!r}; valid: {', '.join(IDENTITIES)}"
                + (f", or a mesh file ({', '.join(MESH_FORMATS)})" if name == "--target" else "")
            )
    if user_mesh and landmarks is None:
        raise InputError(
            f"--landmarks: a mesh --target ({target}) needs its landmarks to register the face model: a file, "
            "or 'auto' to find them"
        )
    if not user_mesh and landmarks is not None:
        raise InputError("--landmarks: only for a mesh --target, not a built-in identity")
    if not user_mesh and frames is not None:
        raise InputError("--frames: only for a mesh --target (a built-in one gets its own expression's geometry)")
    if expression not in EXPRESSIONS:
        raise InputError(f"--expression: unknown expression {expression!r}; valid: {', '.join(EXPRESSIONS)}")
    if not user_mesh and parts is not None:
        raise InputError("--parts: only for a mesh --target")
    if user_mesh:
        from ..meshes.parts import parse_part_overrides

        overrides = parse_part_overrides(parts)
        _map_user_mesh(
            source,
            expression,
            Path(target),
            landmarks,
            out,
            use,
            texture_size,
            size,
            subdivisions,
            frames or DEFAULT_FRAMES,
            overrides,
        )
        return
    folder = OutputFolder(out, last="scores.json")
    try:
        with Progress("map3d", total=3) as progress:
            progress.begin(f"mapping {source}'s {expression} onto {target} in texture space")
            model = load_face_model()
            result = map_builtin(
                model,
                source,
                expression,
                target,
                default_scene(size),
                use=use,
                texture_size=texture_size,
                subdivisions=subdivisions,
            )
            detail(f"mapped {source}'s {expression} onto {target} ({use}, {texture_size}^2 texture); writing files")
            progress.begin("writing the texture, the ERI and the meshes")
            write_builtin_outputs(folder, result)
            detail(f"rendering the front and 3/4 views at {size} px")
            progress.begin(f"rendering the front and 3/4 views at {size} px")
            rows, renders = _render_views(result, model, expression, size, subdivisions, supersample=3)
            title = f"{source}'s {expression} on {target} in texture space ({use})"
            folder.write_bytes("renders.png", encode_png(renders_figure(result, renders, title=title)))
            doc = {"source": source, "expression": expression, "target": target, "use": use, "scores": rows}
            folder.write_text("scores.json", json.dumps(doc, indent=2) + "\n")
    except BaseException:
        folder.abort()
        raise
    written = folder.commit()
    front = next(r for r in rows if r["view"] == "front" and r["region"] == "expression")
    say(
        f"eri3d map3d: {source} -> {target}, {expression} ({use}): in the expression's region, front view, "
        f"PSNR {front['psnr_geometric']:.2f} dB geometry only -> {front['psnr_eri']:.2f} dB with the ERI; "
        f"wrote {len(written)} files to {Path(out).resolve()}"
    )


def _write_fit_diagnostics(folder: OutputFolder, user, reg) -> None:
    """Stage ``landmarks.png`` (the mesh with the landmarks used) and ``fit_residual.png``
    (distance to the fitted model and the parts, :mod:`eri3d.meshes.diagnostics`)."""
    from ..meshes.diagnostics import DIAGNOSTIC_SIZE, landmarks_picture, residual_picture

    renderer = shared_renderer(DIAGNOSTIC_SIZE, DIAGNOSTIC_SIZE)
    folder.write_png("landmarks.png", landmarks_picture(renderer, user.mesh, reg.landmarks.points), linear=False)
    folder.write_png("fit_residual.png", residual_picture(renderer, user.mesh, reg), linear=False)


def _keep_diagnostics(out: Path, target: Path, user, reg) -> str:
    """After a refused fit: write the diagnostics (and the fit's numbers) into ``out``, so
    the user can see why; returns where they are."""
    from dataclasses import asdict

    folder = OutputFolder(out, protect=(target,))
    _write_fit_diagnostics(folder, user, reg)
    doc = {
        "target": str(target),
        "fit_failed": True,
        "registration": asdict(reg.residual),
        "parts": reg.parts.summary(),
    }
    folder.write_text("fit_failed.json", json.dumps(doc, indent=2) + "\n")
    folder.commit()
    return f"{Path(out) / 'fit_residual.png'}, {Path(out) / 'landmarks.png'}, {Path(out) / 'fit_failed.json'}"


def _map_user_mesh(
    source,
    expression,
    target: Path,
    landmarks: str,
    out: Path,
    use,
    texture_size,
    size,
    subdivisions,
    frames,
    part_overrides=None,
):
    from dataclasses import asdict

    from ..errors import FitError
    from ..meshes.register import check_fit, fit_landmarks
    from ..meshes.transfer import map_to_user_mesh, register_user_mesh
    from ..meshes.unwrap import prepare_user_mesh

    auto = landmarks == AUTO
    data = read_target(target)
    marks = None if auto else load_mesh_landmarks(Path(landmarks), mesh=data)
    side = None if auto else load_model_side(Path(landmarks))
    folder = OutputFolder(out, last="scores.json", protect=(target,) if auto else (target, Path(landmarks)))
    try:
        model = load_face_model()
        if not auto:  # landmarks off the mesh, in other units or another order: seconds, not minutes
            fit_landmarks(
                model, data.vertices, data.faces, marks, landmark_vertices=data.file_positions(), model_landmarks=side
            )
        scene = default_scene(size)
        user = prepare_user_mesh(data, texture_size)
        found = None
        if auto:
            found, marks, side = auto_landmarks(folder, model, user.mesh, target)
        detail(f"registering the face model to {target.name}")
        reg = register_user_mesh(
            model,
            user,
            marks,
            subdivisions=subdivisions,
            model_landmarks=side,
            part_overrides=part_overrides,
            check=False,
        )
        _write_fit_diagnostics(folder, user, reg)
        try:
            check_fit(reg)
        except FitError as exc:
            folder.abort()
            raise FitError(f"{exc} Diagnostics: {_keep_diagnostics(out, target, user, reg)}") from None
        result = map_to_user_mesh(
            model,
            source,
            expression,
            user,
            marks,
            scene,
            use=use,
            subdivisions=subdivisions,
            frames=frames,
            registration=reg,
        )
        write_user_outputs(folder, result)
        renderer = shared_renderer(size, size)
        renders = {}
        for view, yaw in VIEWS.items():
            lit = scene.with_camera(front_camera(size, yaw_deg=yaw))
            shown = Scene(lit.camera, lights=(), ambient=(1.0, 1.0, 1.0)) if result.unlit else lit
            to_model = result.registration.to_model_frame
            geo = shown.render(renderer, to_model(result.geometry_only), supersample=3)
            eri = shown.render(renderer, to_model(result.mesh), supersample=3)
            renders |= {f"{view}_geometry": geo.display, f"{view}_eri": eri.display}
        title = f"{source}'s {expression} on {target.name} in texture space ({use}; no ground truth)"
        folder.write_bytes("renders.png", encode_png(renders_figure(result, renders, title=title, user_mesh=True)))
        reg = result.registration
        doc = {
            "source": source,
            "expression": expression,
            "target": str(target),
            "use": use,
            "frames": frames,
            "landmarks": (
                {
                    "file": "landmarks_auto.json",
                    "kept": int(found.kept.sum()),
                    "dropped": int((~found.kept).sum()),
                    "paired": len(reg.landmarks.names),
                }
                if auto
                else {"file": str(landmarks), "count": len(reg.landmarks.names)}
            )
            | {"model_side": MODEL_SIDE_DETECTED if side is not None else MODEL_SIDE_VERTICES},
            "uv_layout": result.user.layout_summary(),
            "texture_tiles": tile_suffixes(result.user),
            "registration": {
                **asdict(reg.residual),
                "scale": reg.similarity.scale,
                "template": reg.template,
                "identity_fit": None
                if reg.shape is None
                else {"rms_mm": reg.shape.rms_mm, "targets": reg.shape.named_weights(model.shape_space())},
                "landmark_weights": dict(zip(reg.landmarks.names, np.round(reg.landmark_weights, 3).tolist())),
            },
            "parts": reg.parts.summary(),
        }
        folder.write_text("scores.json", json.dumps(doc, indent=2) + "\n")
    except BaseException:
        folder.abort()
        raise
    written = folder.commit()
    r = result.registration.residual
    how = f"{int(found.kept.sum())} landmarks found, " if auto else ""
    typer.echo(
        f"eri3d map3d: {source} -> {target.name}, {expression} ({use}, {frames} frames): {how}fit residual "
        f"{r.rms_mm:.2f} mm RMS ({r.p95_mm:.2f} mm 95th percentile, {100 * r.mapped:.0f}% of the mesh mapped); "
        f"wrote {len(written)} files to {Path(out).resolve()}"
    )
