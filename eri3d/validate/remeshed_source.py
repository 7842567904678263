"""The user's source path measured against the built-in path: a built-in A and A' exported
as files with a topology of their own, mapped onto a built-in target (issue 23, item 4).

``map3d --source erik --expression smile --target diego`` (:func:`eri3d.texture.builtin.map_builtin`)
knows A, A' and B on the model's own topology and UVs. :func:`export_remeshed_pair` writes
A and A' as a user would bring them: A = :func:`eri3d.validate.user_meshes.remeshed_head`
(decimated, relaxed, xatlas UVs, its albedo), A' = the same vertices moved by the model's
expression at their true surface points (wrinkles included), as OBJ files with their
texture. :func:`score_remeshed_source` maps them with
:func:`eri3d.meshes.source.map_mesh_expression` (read back from the files, A's 68
landmark points) onto the built-in target and scores the front render of both paths
against B's true expression (wrinkled, B's albedo), in the expression's region and over
the face: what ``map3d --source A.obj --source-expression A_prime.obj --target diego``
gives against what the built-in path gives.

Options isolate the error's sources: ``b_fit="exact"`` gives B its exact fit
(:func:`eri3d.meshes.transfer.builtin_registration`) instead of registering the model to
it; ``a_fit="truth"`` gives A the remesh's true correspondence instead of its
registration (an oracle: what the path reaches when A's fit is perfect).
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..faces.model import FaceModel
from ..faces.regions import pixel_region, region_vertices
from ..io.meshfiles import MeshData, read_mesh, write_obj
from ..meshes.register import SurfaceMap
from ..meshes.source import builtin_as_mesh, map_mesh_expression
from ..meshes.transfer import DEFAULT_FRAMES, builtin_registration
from ..meshes.unwrap import prepare_user_mesh
from ..render.scene import Scene
from ..texture.builtin import map_builtin
from .scoring import compare_to_truth
from .user_meshes import RemeshedHead, _identity_registration, remeshed_head

__all__ = ["export_remeshed_pair", "score_remeshed_source"]


def export_remeshed_pair(
    model: FaceModel, identity: str, expression, folder, *, subdivisions: int, faces: int, texture_size: int
) -> tuple[RemeshedHead, Path, Path]:
    """Write ``A.obj`` and ``A_prime.obj`` (with their PNG texture) into ``folder``: the
    remeshed ``identity`` neutral and with ``expression`` (module docstring)."""
    head = remeshed_head(model, identity, subdivisions=subdivisions, faces=faces, texture_size=texture_size)
    d = head.data
    a_prime = MeshData(head.expression_vertices(model, expression), d.faces, uv=d.uv, texture=d.texture)
    folder = Path(folder)
    return head, write_obj(folder / "A.obj", d), write_obj(folder / "A_prime.obj", a_prime)


def _true_fit(model: FaceModel, head: RemeshedHead, a_data: MeshData, texture_size: int):
    """A's registration replaced by the remesh's true correspondence (the oracle)."""
    a_user = prepare_user_mesh(a_data, texture_size)
    k = a_data.file_vertex[a_user.source_vertex]
    tm = head.truth_map
    neutral = model.mesh(head.identity, "neutral", subdivisions=head.subdivisions)
    return _identity_registration(
        model, neutral, SurfaceMap(tm.face[k], tm.bary[k], tm.distance_mm[k]), head.subdivisions
    )


def score_remeshed_source(
    model: FaceModel,
    head: RemeshedHead,
    paths: tuple[Path, Path],
    target: str,
    expression,
    scene: Scene,
    renderer,
    *,
    texture_size: int,
    frames: str = DEFAULT_FRAMES,
    b_fit: str = "registered",
    a_fit: str = "registered",
    source_registration=None,
) -> tuple[list[dict], object]:
    """Score the user path and the built-in path (module docstring), front view.

    Returns ``(rows, result)``: rows (dicts: case ``"built-in"`` / ``"files"``, region,
    pixels, PSNR / SSIM geometry only and with the ERI; the files' row also ``geometry_p95_mm``,
    B''s distance to B's true smooth expression) and the user path's
    :class:`~eri3d.meshes.source.SourceMappingResult` (its ``source_registration`` can be
    passed back as ``source_registration`` to skip A's fit).
    """
    if b_fit not in ("registered", "exact") or a_fit not in ("registered", "truth"):
        raise InputError(f"b_fit {b_fit!r} / a_fit {a_fit!r}; expected 'registered' or 'exact' / 'truth'")
    s = head.subdivisions
    builtin = map_builtin(model, head.identity, expression, target, scene, texture_size=texture_size, subdivisions=s)
    data, marks = builtin_as_mesh(model, target, s, texture_size)
    b_user = prepare_user_mesh(data, texture_size)
    a_data = read_mesh(paths[0])
    reg_a = _true_fit(model, head, a_data, texture_size) if a_fit == "truth" else source_registration
    reg_b = builtin_registration(model, target, b_user, s) if b_fit == "exact" else None
    result = map_mesh_expression(
        b_user,
        marks,
        source=a_data,
        source_expression=paths[1],
        source_landmarks=head.landmarks,
        scene=scene,
        model=model,
        texture_size=texture_size,
        subdivisions=s,
        frames=frames,
        registrations=(reg_a, reg_b),
    )
    # B's frame is the model frame (a built-in target): every mesh is rendered as it is
    t = scene.render(renderer, builtin.truth, passes=("face_id", "bary"))
    inside = region_vertices(model, expression, s)
    renders = {
        "built-in": (scene.render(renderer, builtin.geometry_only), scene.render(renderer, builtin.mesh)),
        "files": (scene.render(renderer, result.geometry_only), scene.render(renderer, result.mesh)),
    }
    face = t.mask
    for g, e in renders.values():
        face = face & g.mask & e.mask
    regions = {"face": face, "expression": face & pixel_region(inside, builtin.truth.faces, t.face_id, t.bary)}
    smooth = builtin.geometry_only.vertices[b_user.source_vertex]
    gap = 1000.0 * np.linalg.norm(result.geometry_only.vertices - smooth, axis=1)
    rows = []
    for case, (g, e) in renders.items():
        for sc in compare_to_truth(case, "front", g.display, e.display, t.display, regions):
            row = asdict(sc)
            row.pop("shading")
            if case == "files":
                row["geometry_p95_mm"] = float(np.percentile(gap, 95))
            rows.append(row)
    return rows, result
