"""``eri3d blender``: eri3d where artists work (issue 19).

* ``eri3d blender wrinklemaps`` -- bake a built-in face's wrinkle maps and write
  ``head.blend``: the head with its 52 shape keys, the albedo and the maps packed, and a
  material whose node tree computes ``albedo * exp(sum_i w_i log R_i)`` with each ``w_i``
  driven by its shape key (:mod:`eri3d.blender.build`). Needs ``bpy``
  (``pip install 'eri3d[blender]'``, Python 3.11).
* ``eri3d blender addon`` -- write the Blender add-on (a zip for Blender's own installer,
  Edit > Preferences > Add-ons > Install from Disk): a panel in the 3D view's sidebar that
  maps a built-in person's expression onto the selected head mesh with
  :func:`map_mesh_file`, inside Blender, and wires the new texture into its material. The
  add-on needs eri3d installed in Blender's own Python (README, "Blender").

:func:`map_mesh_file` is the add-on's mapping: what ``eri3d map3d --target MESH
--landmarks FILE`` computes (:func:`eri3d.meshes.map_to_user_mesh` on the file, the ERI
baked under :func:`~eri3d.render.scene.default_scene`'s lights), without its renders
(so that it needs no OpenGL inside Blender), writing map3d's files with map3d's own writer
(:func:`eri3d.app.outputs3d.write_user_outputs`: one texture per texture set and UDIM tile).
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import asdict
from importlib import resources
from pathlib import Path

import typer

from .. import __version__
from ..errors import InputError
from ..faces.presets import EXPRESSIONS, IDENTITIES
from ..io.outputs import OutputFolder
from ..meshes.transfer import DEFAULT_FRAMES
from .commands import detail, guarded, say

__all__ = ["ADDON_MODULE", "addon_zip", "map_mesh_file", "SOURCES", "MAPPABLE_EXPRESSIONS", "FRAMES", "USES"]

HELP = "eri3d in Blender: the wrinkle maps as a .blend (needs pip install 'eri3d[blender]'), and the add-on."
"""``eri3d blender --help``'s text (the group is assembled in :mod:`eri3d.app.cli`)."""

ADDON_MODULE = "eri3d_blender"
"""The add-on's module (folder) name inside the zip."""
SOURCES = tuple(IDENTITIES)
"""The built-in persons an expression can be taken from."""
MAPPABLE_EXPRESSIONS = tuple(e for e in EXPRESSIONS if e != "neutral")
FRAMES = ("local", "global")
USES = ("shaded", "appearance")


def map_mesh_file(
    mesh_path,
    landmarks,
    out,
    *,
    source: str = "erik",
    expression: str = "smile",
    use: str = "shaded",
    texture_size: int = 1024,
    subdivisions: int = 2,
    frames: str = DEFAULT_FRAMES,
    source_mesh=None,
    source_expression_mesh=None,
    source_rig=None,
    weights: str | None = None,
    source_landmarks=None,
    geometry: str = "auto",
) -> dict:
    """Map ``source``'s ``expression`` onto the mesh file ``mesh_path`` as ``eri3d map3d``
    does, keeping the file's UV layout and tiles (a layout that cannot carry the ERI is
    refused, not re-unwrapped: the textures must fit the mesh they go back to).

    The user's own expression instead of a built-in one, as ``eri3d map3d --source A.obj
    --source-expression A_prime.obj`` or ``--source-rig DIR|rig.glb --weights W`` does:
    ``source_mesh`` and ``source_expression_mesh`` (A, A'), or ``source_rig`` with
    ``weights`` (a preset name or ``name=value,...``; default: ``expression``'s preset),
    ``source_landmarks`` (A's, needed unless A and the head share a topology) and
    ``geometry`` (auto | direct | model | none).

    Parameters
    ----------
    mesh_path : path-like          ``.obj``, ``.glb``, ``.gltf`` or ``.ply``.
    landmarks : path-like or "auto"  its iBUG-68 landmarks (``eri3d map3d --landmarks``).
    out : path-like                 output folder: what map3d writes for a mesh
        (:func:`eri3d.app.outputs3d.write_user_outputs`: ``texture<suffix>.png`` per texture
        set and UDIM tile, ``texture_linear.npz``, ``eri...``, ``B_prime...``) and
        ``mapping.json`` (the fit and the texture files per material).
    source, expression, use, texture_size, subdivisions, frames : as ``eri3d map3d``'s options.

    Returns
    -------
    dict : ``textures`` (per texture set: ``materials``, the names that use it; ``files``
        {UDIM tile or 0: Path}; ``udim``: the files are tiles, ``pattern`` the ``<UDIM>``
        path), ``files`` (every Path written), ``residual`` (the fit's RMS / p95 / max mm,
        fraction mapped), ``landmarks`` (count used).
    """
    from ..faces.model import load_face_model
    from ..io.meshfiles import ANY_TILE, MESH_FORMATS
    from ..io.meshwrite import texture_file_names
    from ..io.pointfiles import load_mesh_landmarks, load_model_side
    from ..meshes.register import fit_landmarks
    from ..meshes.transfer import map_to_user_mesh
    from ..meshes.unwrap import prepare_user_mesh
    from ..render.scene import default_scene
    from .outputs3d import auto_landmarks, read_target, write_user_outputs

    mesh_path = Path(mesh_path)
    for name, value, valid in (
        ("source", source, SOURCES),
        ("expression", expression, MAPPABLE_EXPRESSIONS),
        ("use", use, USES),
        ("frames", frames, FRAMES),
    ):
        if value not in valid:
            raise InputError(f"{name}: {value!r}; valid: {', '.join(valid)}")
    if mesh_path.suffix.lower() not in MESH_FORMATS:
        raise InputError(f"{mesh_path}: not a mesh file; expected one of {', '.join(MESH_FORMATS)}")
    own = source_mesh is not None or source_rig is not None
    auto = str(landmarks) == "auto"
    if own and (auto or str(source_landmarks) == "auto"):
        raise InputError("landmarks: 'auto' is not yet supported with your own source; give landmark files")
    if not auto and not Path(landmarks).is_file():
        raise InputError(f"landmarks: {landmarks}: no such file; expected the head's iBUG-68 landmarks (.json, .txt)")
    data = read_target(mesh_path)
    marks = None if auto else load_mesh_landmarks(Path(landmarks), mesh=data)
    side = None if auto else load_model_side(Path(landmarks))
    protect = (mesh_path,) if auto else (mesh_path, Path(landmarks))
    out = Path(out)
    folder = OutputFolder(out, last="mapping.json", protect=protect)
    try:
        model = load_face_model()
        if not auto:  # landmarks off the mesh, in other units or another order: refused in milliseconds
            fit_landmarks(
                model, data.vertices, data.faces, marks, landmark_vertices=data.file_positions(), model_landmarks=side
            )
        user = prepare_user_mesh(data, texture_size, unwrap="never")
        if auto:
            _, marks, side = auto_landmarks(folder, model, user.mesh, mesh_path)
        if own:
            from ..meshes.source import map_source_expression
            from .map3d_source import load_source

            src = load_source(
                None if source_mesh is None else str(source_mesh),
                None if source_expression_mesh is None else str(source_expression_mesh),
                None if source_rig is None else str(source_rig),
                weights,
                expression,
            )
            a_marks = None
            if source_landmarks is not None:
                a_marks = load_mesh_landmarks(Path(source_landmarks), mesh=src.neutral)
            detail(f"mapping {src.name} onto {mesh_path.name}")
            result = map_source_expression(
                model,
                src,
                user,
                marks,
                default_scene(64),
                source_landmarks=a_marks,
                use=use,
                geometry=geometry,
                texture_size=texture_size,
                subdivisions=subdivisions,
                frames=frames,
                model_landmarks=side,
            )
            source = src.name
        else:
            detail(f"mapping {source}'s {expression} onto {mesh_path.name}")
            result = map_to_user_mesh(
                model,
                source,
                expression,
                user,
                marks,
                default_scene(64),
                use=use,
                subdivisions=subdivisions,
                frames=frames,
                model_landmarks=side,
            )
        write_user_outputs(folder, result)
        sets = result.user.tile_textures(result.texture)
        textures = [
            {
                "materials": list(s.materials),
                "files": {int(t): out / f for t, f in names.items()},
                "udim": any(t != ANY_TILE for t in names),
                "pattern": out / ref,
            }
            for s, (names, ref) in zip(sets, texture_file_names("texture", sets))
        ]
        reg = result.registration
        doc = {
            "source": source,
            "expression": expression,
            "target": mesh_path.name,
            "use": use,
            "frames": frames,
            "texture_size": int(texture_size),
            "textures": [
                {"materials": t["materials"], "files": {str(k): v.name for k, v in t["files"].items()}}
                for t in textures
            ],
            "landmarks": 0 if reg is None else len(reg.landmarks.names),
            "registration": None if reg is None else {**asdict(reg.residual), "scale": reg.similarity.scale},
        }
        folder.write_text("mapping.json", json.dumps(doc, indent=2) + "\n")
    except BaseException:
        folder.abort()
        raise
    files = folder.commit()
    return {
        "textures": textures,
        "files": files,
        "residual": None if reg is None else asdict(reg.residual),
        "landmarks": 0 if reg is None else len(reg.landmarks.names),
    }


def _addon_files() -> dict[str, bytes]:
    """The add-on's files (name -> bytes) from the package: ``__init__.py`` and the manifest."""
    root = resources.files("eri3d.app") / "blender_addon"
    out = {}
    for name in ("__init__.py", "blender_manifest.toml"):
        text = (root / name).read_text(encoding="utf-8")
        out[name] = text.replace("@ERI3D_VERSION@", __version__).encode("utf-8")
    return out


def addon_zip() -> bytes:
    """The add-on as zip bytes: folder :data:`ADDON_MODULE` with ``__init__.py`` (a legacy
    add-on's ``bl_info``) and ``blender_manifest.toml`` (an extension's, Blender >= 4.2), so
    that Blender's installer takes it either way."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in _addon_files().items():
            info = zipfile.ZipInfo(f"{ADDON_MODULE}/{name}", date_time=(2025, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            zf.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
    return buf.getvalue()


@guarded
def addon(
    out: Path = typer.Option(
        Path("eri3d-blender"), "--out", "-o", help="Output folder (created if missing): writes eri3d_blender.zip."
    ),
) -> None:
    """Write the Blender add-on eri3d_blender.zip: install it with Blender's Edit > Preferences >
    Add-ons > Install from Disk; its panel is in the 3D view's sidebar (N), tab eri3d."""
    folder = OutputFolder(out)
    folder.write_bytes(f"{ADDON_MODULE}.zip", addon_zip())
    written = folder.commit()
    say(f"eri3d blender addon: wrote {written[0].resolve()}")


@guarded
def wrinklemaps(
    target: str = typer.Option("diego", "--target", help=f"The face to bake for: {', '.join(IDENTITIES)}."),
    out: Path = typer.Option(Path("eri3d-blender"), "--out", "-o", help="Output folder (created if missing)."),
    texture_size: int = typer.Option(1024, "--texture-size", help="Wrinkle map and albedo size in texels."),
    subdivisions: int = typer.Option(2, "--subdivisions", help="Mesh level of the bake (0-3)."),
    mesh_subdivisions: int = typer.Option(1, "--mesh-subdivisions", help="Mesh level of the Blender head (0-3)."),
    mode: str = typer.Option("product", "--mode", help="What the drivers compute: product (w) or saturating."),
) -> None:
    """Bake a face's per-blendshape ERI wrinkle maps and write head.blend: the head with 52
    shape keys, albedo and maps packed, and a node tree albedo * exp(sum_i w_i log R_i)
    whose weights are driven by the shape keys (open it, move mouthSmileLeft)."""
    from ..blender import bpy_module
    from ..blender.build import write_wrinkle_blend
    from ..faces.albedo import skin_albedo
    from ..faces.model import load_face_model
    from ..texture.wrinklemaps import bake_wrinkle_maps

    if target not in IDENTITIES:
        raise InputError(f"--target: unknown identity {target!r}; valid: {', '.join(IDENTITIES)}")
    if mode not in ("product", "saturating"):
        raise InputError(f"--mode: {mode!r}; expected 'product' or 'saturating'")
    for option, value in (("--subdivisions", subdivisions), ("--mesh-subdivisions", mesh_subdivisions)):
        if not 0 <= value <= 3:
            raise InputError(f"{option}: {value}; expected 0..3")
    bpy_module()  # fails now, with how to install it, not after the bake
    folder = OutputFolder(out, last="head.blend")
    try:
        model = load_face_model()
        detail(f"baking the wrinkle maps of {target} at {texture_size}^2")
        maps = bake_wrinkle_maps(model, target, size=texture_size, subdivisions=subdivisions)
        albedo = skin_albedo(model.identity_tone(target), size=texture_size, model=model)
        detail("writing head.blend")
        info = write_wrinkle_blend(
            folder.staged("head.blend"), model, maps, albedo=albedo, subdivisions=mesh_subdivisions, mode=mode
        )
    except BaseException:
        folder.abort()
        raise
    written = folder.commit()
    say(
        f"eri3d blender wrinklemaps: {target}, {info.vertices} vertices, {len(info.shape_keys)} shape keys, "
        f"{len(info.maps)} wrinkle maps; wrote {written[0].resolve()} ({info.bytes / 1e6:.1f} MB)"
    )
