"""Ground truth on real shapes: people of one rig whose expressions are additive deltas.

A rig such as ICT FaceKit registers every person to one topology, and an expression is a
per-vertex delta added to any person: person P with expression e is ``P + D_e``. So for
people A and B of the rig and a delta D, A' = A + D and B's *true* expression is
B + D, known exactly. :func:`score_additive_pair` maps A -> A' onto B the ways eri3d offers
and scores each render against the render of B + D, all under one scene's lights (every
mesh moved into the model frame by its own landmark similarity, as eri3d bakes and
shows user meshes):

* **image space** (the paper's own experiment, Steps 1-5,
  :func:`eri3d.image.mapping.map_expression`) on renders of A, A' and B, with the 68
  landmark vertices projected as feature points: the warp alone against the warp times
  the ERI;
* **texture space, B's expression geometry unknown** (the user's case,
  :func:`eri3d.meshes.source.map_source_expression`): B's texture times the ERI on B's
  neutral geometry (``geometry="none"``), and the same with A's motion carried onto B
  through the face model (``geometry="model"``: geometry only against with its ERI);
* **the ceiling**: A's delta carried vertex by vertex (``geometry="direct"``, A and B of
  one topology), B + D by construction. It needs no ERI and is a bound, not a result.

PSNR and SSIM (:func:`eri3d.validate.scoring.compare_to_truth`) on two pixel sets of the
truth render, shared by every method: the **face** (pixels showing the rig's face
vertices) and the **expression region** (the face vertices the delta moves by more than
a threshold, projected to pixels with the render's triangle and barycentric passes). The
pixels must also be covered (and silhouette-free) in every candidate render.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..core.color import linear_to_srgb
from ..core.points import FeaturePoints
from ..errors import InputError
from ..faces.landmarks import project_landmarks
from ..faces.model import FaceModel
from ..faces.regions import pixel_region
from ..geometry.mesh import TexturedMesh
from ..image.mapping import map_expression
from ..io.meshfiles import MeshData, welded_normals
from ..io.rigs import arkit_name
from ..meshes.register import Similarity, fit_landmarks
from ..meshes.source import map_source_expression, pair_source
from ..meshes.transfer import DEFAULT_FRAMES
from ..meshes.unwrap import UserMesh, prepare_user_mesh
from ..render.scene import Scene
from .scoring import compare_to_truth

__all__ = ["METHODS", "AdditiveScores", "additive_delta", "with_positions", "score_additive_pair"]

METHODS = {
    "image": "image space, Steps 1-5 (warp -> x ERI)",
    "none": "texture, B's neutral geometry (B -> B x ERI)",
    "model": "texture, geometry via the face model (geometry -> x ERI)",
    "direct": "ceiling: A's delta carried exactly (shared topology)",
}
"""Method key -> the label of its rows."""


def additive_delta(names, deltas, weights: dict[str, float]) -> np.ndarray:
    """A rig's expression at ARKit ``weights``: ``sum_i w_i deltas[i]`` (N, 3) float64.

    ``names`` (K,) the rig's shape names (ARKit or ``_L``/``_R``, as
    :func:`eri3d.io.rigs.arkit_name` reads them; a weight for an unsided blendshape drives
    both halves of a rig that splits it), ``deltas`` (K, N, 3) per file vertex, any units.

    Raises
    ------
    InputError
        A weight names a blendshape none of ``names`` drives.
    """
    keys = [arkit_name(str(n)) for n in names]
    have = {k[0] for k in keys if k is not None}
    missing = [k for k, w in weights.items() if w and k not in have]
    if missing:
        raise InputError(f"weights: the rig has no shape for {', '.join(missing)}")
    d = np.asarray(deltas)
    out = np.zeros(d.shape[1:], np.float64)
    for i, key in enumerate(keys):
        w = weights.get(key[0], 0.0) if key is not None else 0.0
        if w:
            out += w * d[i].astype(np.float64)
    return out


def with_positions(data: MeshData, file_positions) -> MeshData:
    """``data`` with its file vertices at ``file_positions`` (N_file, 3) (the file's own
    index space and units); everything else (UVs, materials, polygons) kept, normals dropped."""
    p = np.asarray(file_positions, np.float64)
    if p.shape != (data.n_file_vertices, 3):
        raise InputError(f"file_positions: shape {p.shape}; expected ({data.n_file_vertices}, 3)")
    return replace(data, vertices=p[data.file_vertex], normals=None, source=None)


@dataclass
class AdditiveScores:
    """What :func:`score_additive_pair` returns: ``rows`` (dicts: case, method, region,
    pixels, PSNR dB / SSIM of the first image of the method and of the second; see
    :data:`METHODS`), ``images`` (name -> (H, W, 3) display-encoded float32 in [0, 1]),
    ``registrations`` (A's and B's model fits, for the pair's next expression)."""

    rows: list[dict] = field(default_factory=list)
    images: dict = field(default_factory=dict)
    registrations: tuple | None = None


def _similarity(model: FaceModel, data: MeshData, landmarks) -> Similarity:
    return fit_landmarks(
        model, data.vertices, data.faces, landmarks, landmark_vertices=data.file_positions()
    ).similarity


def _in_model_frame(mesh: TexturedMesh, sim: Similarity) -> TexturedMesh:
    return TexturedMesh(sim.invert(mesh.vertices), mesh.faces, mesh.uv, sim.unrotate(mesh.normals), mesh.texture)


def _lit(user: UserMesh, vertices) -> TexturedMesh:
    m = user.mesh
    return TexturedMesh(vertices, m.faces, m.uv, welded_normals(vertices, m.faces), m.texture)


def _display(linear) -> np.ndarray:
    return linear_to_srgb(np.clip(linear, 0.0, 1.0)).astype(np.float32)


def score_additive_pair(
    model: FaceModel,
    a: MeshData,
    b: MeshData,
    delta,
    landmarks,
    scene: Scene,
    renderer,
    *,
    case: str = "",
    threshold: float,
    face_vertices=None,
    methods=tuple(METHODS),
    texture_size: int = 512,
    subdivisions: int = 2,
    supersample: int = 1,
    registrations=None,
    frames: str = DEFAULT_FRAMES,
) -> AdditiveScores:
    """Map A -> A + ``delta`` onto B and score it against B + ``delta`` (module docstring).

    Parameters
    ----------
    a, b : MeshData
        Two people of one rig (one topology; the rig's units, e.g. ICT's centimetres).
    delta : (N_file, 3) float
        The expression, per file vertex, in those units (:func:`additive_delta`).
    landmarks
        The 68 iBUG landmark vertex indices (file index space), shared by A and B.
    scene : Scene
        Camera and lights (model frame), ``renderer`` one of its size.
    threshold : float
        A face vertex is in the expression region when the delta moves it farther than
        this (the rig's units: 0.05 for 0.5 mm in centimetres).
    face_vertices : (N_file,) bool, optional
        The rig's face vertices (default: every vertex).
    methods
        Keys of :data:`METHODS` to run.
    texture_size, subdivisions
        As :func:`eri3d.meshes.source.map_source_expression`.
    registrations
        A's and B's model fits from an earlier call on this pair (``result.registrations``).
    frames
        How the face model carries A's motion (:data:`eri3d.meshes.transfer.DEFAULT_FRAMES`).
    """
    unknown = set(methods) - set(METHODS)
    if unknown:
        raise InputError(f"methods: {sorted(unknown)}; expected some of {', '.join(METHODS)}")
    d = np.asarray(delta, np.float64)
    if d.shape != (a.n_file_vertices, 3) or a.n_file_vertices != b.n_file_vertices:
        raise InputError(f"delta: shape {d.shape}; expected ({a.n_file_vertices}, 3), A and B of one topology")
    face = np.ones(b.n_file_vertices, bool) if face_vertices is None else np.asarray(face_vertices, bool)
    pos_a = a.file_positions()
    a_prime = with_positions(a, np.where(np.isfinite(pos_a), pos_a + d, 0.0))
    pos_b = b.file_positions()
    truth_data = with_positions(b, np.where(np.isfinite(pos_b), pos_b + d, 0.0))
    src = pair_source(a, a_prime)
    b_user = prepare_user_mesh(b, texture_size)
    sim_a, sim_b = _similarity(model, a, landmarks), _similarity(model, b, landmarks)
    out = AdditiveScores(registrations=registrations)

    def shoot(mesh, sim, passes=()):
        return scene.render(renderer, _in_model_frame(mesh, sim), supersample=supersample, passes=passes)

    fv = b.file_vertex[b_user.source_vertex]
    t = shoot(_lit(b_user, truth_data.vertices[b_user.source_vertex]), sim_b, ("depth", "face_id", "bary"))
    moved = np.linalg.norm(d, axis=1) > threshold
    faces = b_user.mesh.faces
    face_px = pixel_region(face[fv], faces, t.face_id, t.bary) & t.mask
    region_px = pixel_region(face[fv] & moved[fv], faces, t.face_id, t.bary) & t.mask
    candidates = {}
    a_user = None
    for g in ("none", "model", "direct"):
        if g not in methods:
            continue
        res = map_source_expression(
            model,
            src,
            b_user,
            landmarks,
            scene,
            geometry=g,
            texture_size=texture_size,
            subdivisions=subdivisions,
            registrations=out.registrations if g == "model" else None,
            frames=frames,
        )
        if g == "model":
            out.registrations = (res.source_registration, res.registration)
        a_user = res.source_user
        candidates[g] = (shoot(res.geometry_only, sim_b), shoot(res.mesh, sim_b))
    b_shot = shoot(b_user.mesh, sim_b, ("depth",))
    if "image" in methods:
        a_user = a_user or prepare_user_mesh(a, texture_size)
        shots = [
            shoot(a_user.mesh, sim_a, ("depth",)),
            shoot(_lit(a_user, a_prime.vertices[a_user.source_vertex]), sim_a, ("depth",)),
            b_shot,
        ]
        marks = np.asarray(landmarks, np.int64)
        pts = [
            project_landmarks(sim.invert(p[marks]), scene.camera, s.depth)
            for p, sim, s in zip((pos_a, a_prime.file_positions(), pos_b), (sim_a, sim_a, sim_b), shots)
        ]
        used = pts[0][1] & pts[1][1] & pts[2][1]
        names = tuple(f"p{i}" for i in np.flatnonzero(used))
        fp = [FeaturePoints(names, xy[used]) for xy, _ in pts]
        m = map_expression(
            shots[0].linear, shots[1].linear, shots[2].linear, *fp, face_masks=(shots[0].mask, shots[1].mask)
        )
        candidates["image"] = (m, m)
        out.images |= {"A": shots[0].display, "A_prime": shots[1].display}
    common = face_px & b_shot.mask
    for g, (geo, eri) in candidates.items():
        if g != "image":
            common &= geo.mask & eri.mask
    regions = {"face": common, "expression": common & region_px}
    out.images |= {"B": b_shot.display, "truth": t.display}
    for g in methods:
        geo, eri = candidates[g]
        if g == "image":
            gi, ei = _display(geo.b_geometric), _display(eri.b_prime)
        else:
            gi, ei = geo.display, eri.display
        out.images[f"{g}_geometric"], out.images[f"{g}_eri"] = gi, ei
        for s in compare_to_truth(case, METHODS[g], gi, ei, t.display, regions):
            row = asdict(s)
            row["method"] = row.pop("shading")
            out.rows.append(row)
    return out
