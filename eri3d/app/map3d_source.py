"""``eri3d map3d`` with the user's own expression source (``--source A.obj --source-expression
A_prime.obj``, or ``--source-rig DIR|rig.glb --weights ...``): the pipeline of
:mod:`eri3d.meshes.source`, onto a mesh or a built-in ``--target``.

Writes what a mesh ``--target`` run writes (:func:`eri3d.app.outputs3d.write_user_outputs`:
textures and ERI per tile, ``B_prime.obj`` in the file's own layout, ``B_prime.glb``),
``renders.png`` (front and 3/4: geometry only | with the ERI) and ``scores.json`` with the
source, the geometry and ERI kinds used, and the fits of A and B when they went through
the face model.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ..faces.model import load_face_model
from ..faces.presets import EXPRESSIONS, IDENTITIES
from ..geometry.mesh import TexturedMesh
from ..io.images import to_uint8_srgb
from ..io.outputs import OutputFolder
from ..io.pointfiles import load_mesh_landmarks, load_model_side
from ..meshes.source import builtin_as_mesh
from ..render.renderer import shared_renderer
from ..render.scene import Scene, default_scene, front_camera
from .commands import detail
from .outputs3d import VIEWS, read_target, write_user_outputs

GEOMETRIES = ("auto", "direct", "model", "none")


def load_source(source, source_expression, source_rig, weights, expression):
    """The user's expression source: a mesh pair (``source``, ``source_expression``) or a rig
    (``source_rig`` at ``weights``, default ``expression``'s preset); one-line errors."""
    from ..io.rigs import parse_weights, read_rig
    from ..meshes.source import pair_source, rig_source

    if source_rig is not None:
        if source_expression is not None:
            raise InputError("--source-expression: not with --source-rig (the rig's weights make A')")
        rig = read_rig(source_rig)
        w = dict(EXPRESSIONS[weights]) if weights in EXPRESSIONS else parse_weights(weights or EXPRESSIONS[expression])
        src = rig_source(rig, w)
        for name in src.missing:
            detail(f"the rig has no shape for {name}: left out")
        return src
    if source_expression is None:
        raise InputError(
            f"--source-expression: a mesh --source ({source}) needs A' (the same person with the expression)"
        )
    return pair_source(read_target(Path(source)), read_target(Path(source_expression)))


def map_user_source(
    *,
    source: str,
    source_expression: str | None,
    source_rig: str | None,
    weights: str | None,
    expression: str,
    source_landmarks: str | None,
    target: str,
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
    """The command's body for a user's source (module docstring)."""
    from ..meshes.source import map_source_expression
    from ..meshes.unwrap import prepare_user_mesh

    if geometry not in GEOMETRIES:
        raise InputError(f"--geometry: {geometry!r}; expected one of {', '.join(GEOMETRIES)}")
    if landmarks == "auto" or source_landmarks == "auto":
        raise InputError(
            "--landmarks auto: not yet with a user's --source; give landmark files (vertex indices or points)"
        )
    model = load_face_model()
    src = load_source(source, source_expression, source_rig, weights, expression)
    protect = [p for p in (source, source_expression, source_rig, landmarks, source_landmarks) if p]
    if target in IDENTITIES:
        data, marks = builtin_as_mesh(model, target, subdivisions, texture_size)
        side = None
    else:
        if landmarks is None:
            raise InputError(f"--landmarks: a mesh --target ({target}) needs its landmarks")
        data = read_target(Path(target))
        marks = load_mesh_landmarks(Path(landmarks), mesh=data)
        side = load_model_side(Path(landmarks))
        protect.append(target)
    a_marks = None
    if source_landmarks is not None:
        a_marks = load_mesh_landmarks(Path(source_landmarks), mesh=src.neutral)
    folder = OutputFolder(out, last="scores.json", protect=[Path(p) for p in protect if Path(p).is_file()])
    try:
        scene = default_scene(size)
        user = prepare_user_mesh(data, texture_size)
        detail(f"mapping {src.name} onto {Path(target).name} ({use}, geometry {geometry})")
        result = map_source_expression(
            model,
            src,
            user,
            marks,
            scene,
            source_landmarks=a_marks,
            use=use,
            geometry=geometry,
            texture_size=texture_size,
            subdivisions=subdivisions,
            frames=frames,
            part_overrides=part_overrides,
            model_landmarks=side,
        )
        write_user_outputs(folder, result)
        renderer = shared_renderer(size, size)
        sim = result.similarity
        tiles = []
        for yaw in VIEWS.values():
            lit = scene.with_camera(front_camera(size, yaw_deg=yaw))
            shown = Scene(lit.camera, lights=(), ambient=(1.0, 1.0, 1.0)) if result.unlit else lit
            row = []
            for mesh in (result.geometry_only, result.mesh):
                moved = TexturedMesh(
                    sim.invert(mesh.vertices), mesh.faces, mesh.uv, sim.unrotate(mesh.normals), mesh.texture
                )
                row.append(shown.render(renderer, moved, supersample=3).display)
            tiles.append(np.concatenate(row, axis=1))
        folder.write_png("renders.png", to_uint8_srgb(np.concatenate(tiles, axis=0), linear=False))
        doc = {
            "source": src.name,
            "weights": src.weights,
            "target": target,
            "use": use,
            "geometry": result.geometry,
            "eri": {
                "valid_texels": int(result.eri.valid.sum()),
                "ratio_range": [float(result.eri.ratio.min()), float(result.eri.ratio.max())],
            },
            "uv_layout": user.layout_summary(),
        }
        for key, reg in (("registration", result.registration), ("source_registration", result.source_registration)):
            if reg is not None:
                doc[key] = asdict(reg.residual) | {"scale": reg.similarity.scale}
        folder.write_text("scores.json", json.dumps(doc, indent=2, default=float) + "\n")
    except BaseException:
        folder.abort()
        raise
    written = folder.commit()
    typer.echo(
        f"eri3d map3d: {src.name} -> {Path(target).name} ({use}, geometry {result.geometry}); "
        f"wrote {len(written)} files to {Path(out).resolve()}"
    )
