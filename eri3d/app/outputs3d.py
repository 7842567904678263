"""What the 3D commands write and read alike: ``eri3d map3d`` (a built-in or a mesh
``--target``, and ``--source``), ``eri3d animate --from-photo`` and ``eri3d blender``.

The files are those :mod:`eri3d.app.map3d`'s docstring lists: :func:`write_builtin_outputs`
for a built-in face, :func:`write_user_outputs` for a user's mesh (in the file's own layout
and UDIM tiles), :func:`renders_figure` for ``renders.png``; :func:`read_target` reads a
mesh file with its warnings shown on the command line and :func:`auto_landmarks` finds a
mesh's landmarks on a front render (``--landmarks auto``).
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np

from ..core.ratio import ratio_to_display
from ..errors import InputWarning
from ..io import figures
from ..io.images import encode_png
from ..io.meshfiles import read_mesh, write_glb, write_obj
from ..io.meshwrite import write_like_source
from ..io.outputs import OutputFolder
from .commands import detail, warn

__all__ = [
    "VIEWS",
    "AUTO",
    "npz_bytes",
    "renders_figure",
    "write_builtin_outputs",
    "tile_suffixes",
    "write_user_outputs",
    "read_target",
    "auto_landmarks",
]

VIEWS = {"front": 0.0, "three_quarter": 35.0}
"""The views of ``renders.png``: name -> camera yaw (degrees)."""
AUTO = "auto"
"""``--landmarks auto``: find the landmarks on a front render of the mesh."""


def npz_bytes(**arrays) -> bytes:
    """The bytes of an uncompressed ``.npz`` holding ``arrays``."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def renders_figure(result, renders: dict, *, title: str, user_mesh: bool = False, kind_titles=None, eri_title=None):
    """``renders.png``: the ERI and B's new texture in UV (cropped to the face: the built-in
    layout's face chart, or where a user's ratio departs from 1) beside the titled front and
    3/4 renders (:func:`eri3d.app.report.texture_figure`)."""
    from ..core.color import linear_to_srgb
    from .report import KIND_TITLES, ratio_box, texture_figure

    eri = result.eri.ratio
    kw = {"box": ratio_box(eri, result.eri.valid), "covered": result.eri.valid} if user_mesh else {}
    kw["kind_titles"] = kind_titles or KIND_TITLES
    lit = "lit texture" if getattr(result, "unlit", False) else "albedo"
    return texture_figure(
        eri,
        linear_to_srgb(np.clip(result.texture, 0.0, 1.0)),
        renders,
        title=title,
        eri_title=eri_title or ("ERI" if getattr(result, "unlit", False) else "detail ERI") + " (UV, face)",
        texture_title=f"B's {lit} × ERI (UV)",
        **kw,
    ).image


def write_builtin_outputs(folder: OutputFolder, result) -> None:
    """The texture, ERI and B' files of a built-in face (:mod:`eri3d.app.map3d`'s list), staged in ``folder``."""
    folder.write_png("texture.png", result.texture, bits=16)
    folder.write_bytes("texture_linear.npz", npz_bytes(texture=result.texture))
    folder.write_png("eri.png", ratio_to_display(result.eri.ratio), linear=False)
    folder.write_bytes("eri.npz", npz_bytes(ratio=result.eri.ratio, valid=result.eri.valid))
    write_obj(folder.stage_dir() / "B_prime.obj", result.mesh, texture_bits=8)
    write_glb(folder.stage_dir() / "B_prime.glb", result.mesh)
    folder.adopt_staged()


def tile_suffixes(user) -> list[str]:
    """Per block of ``user``'s atlas, the suffix of its output files (module docstring):
    ``<label>.<tile>`` for a UDIM layout, ``<label>`` otherwise ("" for one plain texture)."""
    layout = user.layout
    return [layout.groups[b.set].label + (f".{b.tile}" if layout.udim else "") for b in layout.blocks]


def write_user_outputs(folder: OutputFolder, result) -> None:
    """The texture, ERI and B' files of a user's mesh, in the file's own layout and tiles."""
    user = result.user
    layout = user.layout
    names = tile_suffixes(user)
    textures = layout.split(result.texture)
    ratios, valids = layout.split(result.eri.ratio), layout.split(result.eri.valid)
    for suffix, tex, ratio in zip(names, textures, ratios):
        folder.write_png(f"texture{suffix}.png", tex, bits=16)
        folder.write_png(f"eri{suffix}.png", ratio_to_display(ratio), linear=False)
    folder.write_bytes("texture_linear.npz", npz_bytes(**{f"texture{n}": t for n, t in zip(names, textures)}))
    arrays = {f"ratio{n}": r for n, r in zip(names, ratios)} | {f"valid{n}": v for n, v in zip(names, valids)}
    folder.write_bytes("eri.npz", npz_bytes(**arrays))
    stage = folder.stage_dir()
    positions = user.file_positions(result.mesh.vertices)
    kwargs = {"corner_uv": user.corner_uv(), "textures": user.tile_textures(result.texture)}
    write_like_source(stage / "B_prime.obj", user.source, positions, texture_bits=8, **kwargs)
    write_like_source(stage / "B_prime.glb", user.source, positions, **kwargs)
    source = user.source.source
    if source is not None and source.suffix.lower() == ".ply" and len(layout.blocks) == 1:
        write_like_source(stage / "B_prime.ply", user.source, positions, texture_bits=8, **kwargs)
    folder.adopt_staged()


def read_target(target: Path):
    """``read_mesh(target)``, its warnings (a missing MTL or texture) shown on the command line."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputWarning)
        data = read_mesh(target)
    for w in caught:
        if issubclass(w.category, InputWarning):
            warn(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return data


def auto_landmarks(folder: OutputFolder, model, mesh, target: Path):
    """Find ``mesh``'s landmarks on a front render, with the model side detected the same
    way (offsets cancelled); stage ``landmarks_auto.json`` and ``.png``. Returns (the
    :class:`~eri3d.meshes.autolandmarks.MeshLandmarks`, its landmarks, the model side's
    (68, 3) points)."""
    from ..meshes.autolandmarks import detect_mesh_landmarks, model_landmarks

    detail(f"finding the landmarks of {target.name} on a front render")
    found = detect_mesh_landmarks(mesh, name=str(target))
    model_side = model_landmarks(model)
    folder.write_text("landmarks_auto.json", found.to_json(model_side))
    kept, dropped = int(found.kept.sum()), int((~found.kept).sum())
    caption = f"{target.name}: {kept} landmarks kept (green), {dropped} dropped (red)"
    picture = figures.grid([[figures.Panel(found.picture(), caption)]])
    folder.write_bytes("landmarks_auto.png", encode_png(picture.image))
    return found, found.landmarks, model_side.points
