"""User meshes measured: a built-in head remeshed to a topology of its own, with ground truth.

:func:`remeshed_head` turns a built-in identity into what a user might bring: its welded
surface at a subdivision level is split (trimesh's midpoint subdivision) and decimated
(quadric edge collapse, ``fast-simplification``) to about ``faces`` triangles, then one
step of tangential relaxation and a small seeded tangent shake move every vertex off
the model's vertices (to within the decimation's error of the surface); a fresh atlas gives it
a UV layout, and its albedo texture is the identity's skin albedo resampled into that
layout through the known (ground-truth) correspondence: every vertex's closest point on
the identity's surface, on the model piece its piece of the mesh lies on.

Every remeshed vertex has a known point of the original surface (triangle and
barycentrics), so the remeshed *true* expression is defined exactly: each vertex moves by
the model's expression displacement (with wrinkles) interpolated at its point. :func:`evaluate_user_mapping`
maps an expression onto such a target through registration and transfer
(:func:`eri3d.meshes.map_to_user_mesh`) and scores renders against that truth: PSNR/SSIM
in the expression's region and over the face (:mod:`eri3d.validate.scoring`), geometry
only and with the ERI, plus the transferred geometry's error in mm.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import InputError
from ..faces.albedo import skin_albedo
from ..faces.model import FaceModel
from ..faces.regions import pixel_region, region_vertices
from ..geometry import graph
from ..geometry.mesh import TexturedMesh
from ..io.meshfiles import MeshData, welded_normals
from ..meshes._sampling import sample_bilinear
from ..meshes.register import FitResidual, Registration, Similarity, SurfaceMap, face_parts, mesh_pieces, surface_map
from ..meshes.transfer import UserMappingResult, texel_map
from ..meshes.unwrap import prepare_user_mesh
from ..render.scene import Scene, front_camera
from ..texture.gutters import fill_gutters
from .scoring import compare_to_truth

__all__ = ["RemeshedHead", "remeshed_head", "original_head", "evaluate_user_mapping", "VIEWS"]

VIEWS = {"front": 0.0, "three_quarter": 35.0}


@dataclass(frozen=True, eq=False)
class RemeshedHead:
    """A user-style head with ground truth.

    ``data`` the mesh as a user would bring it (metres, model frame; UVs, albedo texture);
    ``truth_map`` each of its vertices on the identity's surface at ``subdivisions``;
    ``landmarks`` (68, 3) float64 the model's landmark points of the identity (on that
    surface); ``identity``, ``subdivisions``.
    """

    data: MeshData
    truth_map: SurfaceMap
    landmarks: np.ndarray
    identity: str
    subdivisions: int

    def expression_vertices(self, model: FaceModel, expression, *, wrinkles: bool = True) -> np.ndarray:
        """(V, 3) the true expression: every vertex moved by the model's displacement at its point."""
        s = self.subdivisions
        neutral = model.mesh(self.identity, "neutral", subdivisions=s)
        moved = model.mesh(self.identity, expression, subdivisions=s, wrinkles=wrinkles)
        return self.data.vertices + self.truth_map.interpolate(neutral.faces, moved.vertices - neutral.vertices)

    def region(self, model: FaceModel, expression) -> np.ndarray:
        """(V,) bool: vertices in the expression's wrinkle region (at least half of the
        barycentric weight of their point on region vertices)."""
        inside = region_vertices(model, expression, self.subdivisions).astype(np.float64)
        faces = model.level(self.subdivisions).topology.faces
        return self.truth_map.interpolate(faces, inside[:, None])[:, 0] >= 0.5


def _identity_registration(model: FaceModel, surface: TexturedMesh, vmap: SurfaceMap, s: int) -> Registration:
    zero = FitResidual(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    sim = Similarity(1.0, np.eye(3), np.zeros(3))
    return Registration(sim, s, surface.faces, surface.vertices, vmap, zero, "truth")


def remeshed_head(
    model: FaceModel,
    identity: str,
    *,
    subdivisions: int = 1,
    faces: int = 20000,
    texture_size: int = 512,
    relax: float = 0.5,
    seed: int = 0,
) -> RemeshedHead:
    """Remesh a built-in identity (see the module docstring).

    ``faces``: target triangle count of the decimation; ``relax``: step of the tangential
    relaxation; ``seed``: the albedo's (``seed + 1``).
    """
    import trimesh

    try:
        import fast_simplification
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError(
            "remeshed_head needs the fast-simplification package (pip install fast-simplification)"
        ) from None
    s = int(subdivisions)
    neutral = model.mesh(identity, "neutral", subdivisions=s)
    lv = model.level(s)
    welded = lv.topology.position_matrix @ model.identity_vertices(identity)
    v2, f2 = trimesh.remesh.subdivide(welded, lv.topology.weld[lv.topology.faces])
    pv, pf = fast_simplification.simplify(v2, f2, target_count=int(faces), agg=3)
    pf = np.asarray(pf, np.int64)
    pv = _relax(np.asarray(pv, np.float64), pf, relax, np.random.default_rng(seed))
    truth = surface_map(
        neutral.vertices,
        neutral.faces,
        pv,
        max_distance_mm=np.inf,
        face_part=face_parts(model, s),
        point_group=mesh_pieces(pf, len(pv)),
    )
    # a fresh atlas (eri3d.meshes.atlas.fresh_atlas), then the albedo resampled through the true correspondence
    user = prepare_user_mesh(MeshData(pv, pf), texture_size, unwrap="always")
    k = user.source_vertex
    vmap = SurfaceMap(truth.face[k], truth.bary[k], truth.distance_mm[k])
    reg = _identity_registration(model, neutral, vmap, s)
    tmap = texel_map(model, reg, user.mesh, user.uvmap)
    albedo = skin_albedo(model.identity_tone(identity), seed=seed + 1, size=texture_size, model=model)
    texture = np.ones(tmap.valid.shape + (3,), np.float32)
    texture[tmap.valid] = sample_bilinear(albedo, tmap.model_uv[tmap.valid])
    texture = fill_gutters(texture, user.uvmap.coverage)
    m = user.mesh
    data = MeshData(m.vertices, m.faces, uv=m.uv, texture=texture)
    landmarks = neutral.vertices[model.landmark_indices]
    return RemeshedHead(data, vmap, landmarks, identity, s)


def _relax(v: np.ndarray, f: np.ndarray, step: float, rng) -> np.ndarray:
    """One step of tangential relaxation (isotropic remeshing's smoothing): every vertex
    moves ``step`` of the way to its neighbours' centroid, within its tangent plane;
    boundary vertices move along the boundary, towards their two boundary neighbours.
    Then every interior vertex slides by a random tangent offset of a twentieth of the
    mean edge length (regular patches the relaxation leaves in place move too)."""
    n = len(v)
    edges, boundary = graph.edges(f), graph.boundary_edges(f)

    def centroid_step(pairs):
        a = graph.edge_adjacency(pairs, n)
        deg = np.asarray(a.sum(axis=1)).ravel()
        return (a @ v) / np.maximum(deg, 1)[:, None] - v, deg > 0

    lap, _ = centroid_step(edges)
    normals = welded_normals(v, f)
    lap -= np.einsum("ij,ij->i", lap, normals)[:, None] * normals
    blap, on_boundary = centroid_step(boundary)
    lap[on_boundary] = blap[on_boundary]
    mean_edge = float(np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1).mean())
    shake = rng.uniform(-1.0, 1.0, size=v.shape)
    shake -= np.einsum("ij,ij->i", shake, normals)[:, None] * normals
    shake *= (0.05 * mean_edge / np.maximum(np.linalg.norm(shake, axis=1), 1e-12))[:, None]
    shake[on_boundary] = 0.0
    return v + step * lap + shake


def original_head(model: FaceModel, identity: str, *, subdivisions: int = 1, texture_size: int = 512, seed: int = 0):
    """The same identity on the model's own topology as a user mesh (its own UVs and
    albedo), with the identity correspondence as ground truth: a :class:`RemeshedHead`."""
    s = int(subdivisions)
    albedo = skin_albedo(model.identity_tone(identity), seed=seed + 1, size=texture_size, model=model)
    neutral = model.mesh(identity, "neutral", subdivisions=s)
    data = MeshData(neutral.vertices, neutral.faces, uv=neutral.uv, normals=neutral.normals, texture=albedo)
    n = len(neutral.vertices)
    faces = neutral.faces
    # vertex i is vertex i: a corner of one of its faces with barycentric 1
    face_of = np.zeros(n, np.int64)
    corner = np.zeros(n, np.int64)
    for k in range(3):
        face_of[faces[:, k]] = np.arange(len(faces))
        corner[faces[:, k]] = k
    bary = np.zeros((n, 3))
    bary[np.arange(n), corner] = 1.0
    vmap = SurfaceMap(face_of, bary, np.zeros(n))
    return RemeshedHead(data, vmap, neutral.vertices[model.landmark_indices], identity, s)


@dataclass
class UserMappingScores:
    """``rows`` (dicts: case, view, region, pixels, PSNR/SSIM geometry only and with the ERI),
    ``geometry`` (mm: mean / p95 / max of the transferred vertices' distance to the true
    smooth expression, on the mapped vertices), ``images`` (name -> display (H, W, 3))."""

    rows: list[dict] = field(default_factory=list)
    geometry: dict = field(default_factory=dict)
    images: dict = field(default_factory=dict)


def evaluate_user_mapping(
    model: FaceModel,
    head: RemeshedHead,
    result: UserMappingResult,
    expression,
    scene: Scene,
    renderer,
    *,
    case: str = "",
    views=VIEWS,
    supersample: int = 1,
) -> UserMappingScores:
    """Score a :func:`~eri3d.meshes.map_to_user_mesh` result on ``head`` against its truth
    (``use="shaded"``: B' with B's albedo and the wrinkled true expression, lit by ``scene``'s
    lights from each view)."""
    if result.use != "shaded":
        raise InputError("result: only use='shaded' results are scored against a lit truth")
    reg = result.registration
    user = result.user.mesh
    truth_v = head.expression_vertices(model, expression)[result.user.source_vertex]
    smooth_v = head.expression_vertices(model, expression, wrinkles=False)[result.user.source_vertex]
    truth = TexturedMesh(truth_v, user.faces, user.uv, welded_normals(truth_v, user.faces), user.texture)
    ok = reg.vertex_map.mapped
    err = 1000.0 * np.linalg.norm(result.mesh.vertices - smooth_v, axis=1)[ok] / reg.similarity.scale
    moved = 1000.0 * np.linalg.norm(smooth_v - user.vertices, axis=1)[ok] / reg.similarity.scale
    out = UserMappingScores()
    out.geometry = {
        "mean_mm": float(err.mean()),
        "p95_mm": float(np.percentile(err, 95)),
        "max_mm": float(err.max()),
        "true_motion_mean_mm": float(moved.mean()),
    }
    inside = head.region(model, expression)[result.user.source_vertex]
    in_model = reg.to_model_frame
    for view, yaw in views.items():
        sc = scene.with_camera(front_camera(scene.camera.width, yaw_deg=yaw))
        t = sc.render(renderer, in_model(truth), supersample=supersample, passes=("face_id", "bary"))
        g = sc.render(renderer, in_model(result.geometry_only), supersample=supersample)
        e = sc.render(renderer, in_model(result.mesh), supersample=supersample)
        face = t.mask & g.mask & e.mask
        region = face & pixel_region(inside, user.faces, t.face_id, t.bary)
        for s in compare_to_truth(case, view, g.display, e.display, t.display, {"face": face, "expression": region}):
            row = asdict(s)
            row["view"] = row.pop("shading")
            out.rows.append(row)
        out.images[f"{view}_geometry"] = g.display
        out.images[f"{view}_eri"] = e.display
        out.images[f"{view}_truth"] = t.display
    return out
