"""One sample of a synthetic ground-truth set, from its seed to its arrays, top to bottom.

1. :func:`sample_seed` -- the sample's seed, from the master seed and its index only (so the
   order in which samples are made, and by which worker, changes nothing).
2. :func:`draw_parameters` -- every random choice, as a JSON-able dict: two people (random
   blends of MakeHuman identity targets, skin tones, wrinkle depth by age), one expression
   (a preset or random ARKit weights, with an intensity), the lights of A/A' and of B/B',
   the camera. Each topic draws from its own generator spawned from the sample's seed,
   so changing, say, the lights' distribution leaves the people and expressions as they were.
3. :func:`render_sample` -- from the parameters alone: renders A (person A neutral), A'
   (person A with the expression), B (person B neutral) and the true B' (person B with the
   expression) and maps the expression onto B with the paper's Steps 1-5 in image space
   (:func:`eri3d.image.mapping.map_expression`), giving ``B_g`` (geometric warp alone) and
   B' by the image-space ERI. Returns named arrays (:data:`ARRAY_DOC`).

Conventions: images float32 linear light (H, W, 3); for ``shading="pbr"`` they are
pyrender's 8-bit gamma-2.2 output decoded with ``c ** 2.2``. Points ``(x, y)`` pixels,
centres at integers. 3D points in metres, world frame (+Y up, the face looks +Z).

Lights are placed relative to the camera (a studio that turns with the camera), and the
camera orbits the head: ``yaw``/``pitch`` therefore turn the head inside a fixed studio.
"""

from __future__ import annotations

import colorsys
import re
from dataclasses import dataclass

import numpy as np

from ..core.filtering import FilterSettings
from ..core.points import FeaturePoints
from ..errors import InputError
from ..faces.model import DEFAULT_MACROS, FaceModel, load_face_model
from ..faces.presets import EXPRESSIONS, IDENTITIES
from ..geometry.camera import Camera, look_at
from ..geometry.mesh import TexturedMesh
from ..geometry.subdivision import vertex_normals
from ..image.mapping import map_expression
from ..render.lights import DirectionalLight, PointLight
from ..render.renderer import Renderer
from ..render.scene import Scene
from ..texture import apply_texture_ratio, detail_ratio, fill_gutters, uv_rasterize
from ..validate.groundtruth import Person, Shot, Studio
from .config import BLENDSHAPES

__all__ = [
    "sample_seed",
    "draw_parameters",
    "render_sample",
    "texture_space_products",
    "Look",
    "IMAGES",
    "ARRAY_DOC",
    "CAMERA_TARGET",
]

TOPICS = ("identity_a", "identity_b", "expression", "camera", "lights_a", "lights_b")
"""The independent random streams of a sample, in spawn order (never reorder: it would
change every dataset)."""

CAMERA_TARGET = (0.0, 0.01, 0.0)
"""The point the camera looks at and orbits (metres; the middle of the face)."""

IMAGES = ("A", "A_prime", "B", "B_prime_true")
"""The four renders of a sample."""

MIN_POINTS = 12
"""Fewest feature points (seen in A, A' and B) a sample's image-space mapping may use."""


# --- 1. the sample's seed ------------------------------------------------------------------


def sample_seed(master_seed: int, index: int) -> int:
    """The seed of sample ``index`` of a set: 53 bits of ``SeedSequence(master_seed,
    spawn_key=(index,))`` (an integer JSON and every language read exactly)."""
    state = np.random.SeedSequence(int(master_seed), spawn_key=(int(index),)).generate_state(1, np.uint64)[0]
    return int(state >> np.uint64(11))


# --- 2. the parameters ---------------------------------------------------------------------


def draw_parameters(config: dict, seed: int, *, model: FaceModel | None = None) -> dict:
    """Every random choice of one sample, drawn from ``config`` (resolved, see
    :mod:`eri3d.dataset.config`) with ``seed``; JSON-able, complete: :func:`render_sample`
    needs nothing else."""
    model = model or load_face_model()
    rng = dict(zip(TOPICS, (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(len(TOPICS)))))
    camera = draw_camera(config["camera"], config["resolution"], rng["camera"])
    lights_a = draw_lights(config["lights"], camera, rng["lights_a"])
    b_differs = bool(rng["lights_b"].random() < config["lights"]["b_differs_probability"])
    lights_b = draw_lights(config["lights"], camera, rng["lights_b"]) if b_differs else lights_a
    shape_names = model.shape_target_names
    return {
        "seed": int(seed),
        "identity_a": draw_identity(config["identity"], config["wrinkles"], shape_names, rng["identity_a"]),
        "identity_b": draw_identity(config["identity"], config["wrinkles"], shape_names, rng["identity_b"]),
        "expression": draw_expression(config["expression"], rng["expression"]),
        "camera": camera,
        "lights_a": lights_a,
        "lights_b": lights_b,
        "lights_b_differ": b_differs,
        "render": {
            "shading": config["shading"],
            "subdivisions": config["subdivisions"],
            "texture_size": config["texture_size"],
            "passes": list(config["passes"]),
        },
        "eri": dict(config["eri"]),
        "texture_space": config["texture_space"],
    }


def _uniform(rng: np.random.Generator, bounds) -> float:
    lo, hi = bounds
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


def _integer(rng: np.random.Generator, bounds) -> int:
    lo, hi = bounds
    return int(rng.integers(lo, hi + 1))


def draw_identity(cfg: dict, wrinkles: dict, shape_names, rng: np.random.Generator) -> dict:
    """A person: a built-in identity (with chance ``named_probability``) or macros drawn
    from their ranges (ethnicity proportions from a Dirichlet) plus a few shape targets;
    a skin tone and skin seed; a wrinkle depth factor that grows with the age macro."""
    if rng.random() < cfg["named_probability"]:
        name = cfg["named"][int(rng.integers(len(cfg["named"])))]
        preset = IDENTITIES[name]
        macros = {**DEFAULT_MACROS, **preset["macros"]}
        shape, tone = dict(preset["shape"]), preset["tone"]
    else:
        name = None
        african, asian, caucasian = (float(x) for x in rng.dirichlet([cfg["ethnicity_concentration"]] * 3))
        macros = {
            "gender": _uniform(rng, cfg["gender"]),
            "age": _uniform(rng, cfg["age"]),
            "weight": _uniform(rng, cfg["weight"]),
            "african": african,
            "asian": asian,
            "caucasian": caucasian,
        }
        shape = draw_shape(cfg, shape_names, rng)
        tone = cfg["tones"][int(rng.integers(len(cfg["tones"])))]
    skin_seed = int(rng.integers(2**31))
    young, old = wrinkles["scale_at_25"], wrinkles["scale_at_90"]
    by_age = young + (old - young) * (macros["age"] - 0.5) / 0.5
    wrinkle_scale = by_age * (1.0 + _uniform(rng, (-wrinkles["jitter"], wrinkles["jitter"])))
    return {
        "name": name,
        "macros": macros,
        "shape": shape,
        "tone": tone,
        "skin_seed": skin_seed,
        "wrinkle_scale": float(wrinkle_scale),
    }


_DIRECTION = re.compile(r"-(incr|decr|in|out|up|down|backward|forward|compress|uncompress|concave|convex)$")


def shape_features(shape_names, groups, symmetric: bool) -> list[list[tuple[str, ...]]]:
    """The drawable shape features: each a list of variants (``-incr`` / ``-decr`` ...), each
    variant the targets it sets (one, or a left/right pair when ``symmetric``). Whole-head
    translations (``head-trans-*``) are a pose, not a shape, and are left out."""
    features: dict[str, dict[str, list[str]]] = {}
    for name in shape_names:
        side, base = (name[:2], name[2:]) if name[:2] in ("l-", "r-") else ("", name)
        group = base.split("-")[0]
        group = "eyes" if group == "eye" else group
        if group not in groups or name.startswith("head-trans-"):
            continue
        stem = _DIRECTION.sub("", base)
        variant = base[len(stem) :] or "-"
        key = stem if symmetric else side + stem
        features.setdefault(key, {}).setdefault(variant, []).append(name)
    return [[tuple(targets) for targets in variants.values()] for variants in features.values()]


def draw_shape(cfg: dict, shape_names, rng: np.random.Generator) -> dict[str, float]:
    """``{shape target: weight}``: ``shape_targets`` distinct features, one variant each."""
    features = shape_features(shape_names, cfg["shape_groups"], cfg["symmetric"])
    count = min(_integer(rng, cfg["shape_targets"]), len(features))
    shape = {}
    for f in rng.choice(len(features), size=count, replace=False):
        variants = features[int(f)]
        targets = variants[int(rng.integers(len(variants)))]
        weight = _uniform(rng, cfg["shape_weight"])
        shape.update({t: weight for t in targets})
    return dict(sorted(shape.items()))


def draw_expression(cfg: dict, rng: np.random.Generator) -> dict:
    """A preset (uniformly from ``presets``) or, with chance ``random_probability``, random
    ARKit weights; every weight times an ``intensity`` (capped at 1). ``label`` is the
    preset's name or ``"random"`` (the score groups by it)."""
    random_kind = not cfg["presets"] or rng.random() < cfg["random_probability"]
    intensity = _uniform(rng, cfg["intensity"])
    if random_kind:
        preset, base = None, random_blendshapes(cfg, rng)
    else:
        preset = cfg["presets"][int(rng.integers(len(cfg["presets"])))]
        base = EXPRESSIONS[preset]
    weights = {k: min(1.0, float(w) * intensity) for k, w in sorted(base.items())}
    return {
        "label": preset or "random",
        "preset": preset,
        "intensity": intensity,
        "weights": {k: w for k, w in weights.items() if w > 0},
    }


def random_blendshapes(cfg: dict, rng: np.random.Generator) -> dict[str, float]:
    """Random ARKit weights: ``random_blendshapes`` units (a blendshape, or a Left/Right pair
    when ``random_symmetric``), each with a weight drawn from ``random_weight``."""
    pool = [b for b in BLENDSHAPES if b not in cfg["random_exclude"]]
    units: dict[str, list[str]] = {}
    for b in pool:
        key = re.sub(r"(Left|Right)$", "", b) if cfg["random_symmetric"] else b
        units.setdefault(key, []).append(b)
    groups = list(units.values())
    count = min(_integer(rng, cfg["random_blendshapes"]), len(groups))
    weights = {}
    for u in rng.choice(len(groups), size=count, replace=False):
        w = _uniform(rng, cfg["random_weight"])
        weights.update({b: w for b in groups[int(u)]})
    return weights


def draw_camera(cfg: dict, resolution: int, rng: np.random.Generator) -> dict:
    """A perspective camera orbiting :data:`CAMERA_TARGET`: distance, yaw (+: towards the
    subject's left), pitch (+: from above), vertical field of view; its 4x4 pose."""
    distance = _uniform(rng, cfg["distance"])
    yaw_deg, pitch_deg = _uniform(rng, cfg["yaw_deg"]), _uniform(rng, cfg["pitch_deg"])
    yfov_deg = _uniform(rng, cfg["yfov_deg"])
    yaw, pitch = np.deg2rad(yaw_deg), np.deg2rad(pitch_deg)
    target = np.array(CAMERA_TARGET)
    eye = target + distance * np.array([np.sin(yaw) * np.cos(pitch), np.sin(pitch), np.cos(yaw) * np.cos(pitch)])
    return {
        "width": int(resolution),
        "height": int(resolution),
        "distance": distance,
        "yaw_deg": yaw_deg,
        "pitch_deg": pitch_deg,
        "yfov_deg": yfov_deg,
        "target": list(CAMERA_TARGET),
        "pose": look_at(eye, target).tolist(),
    }


def draw_lights(cfg: dict, camera: dict, rng: np.random.Generator) -> dict:
    """``count`` lights, each from an azimuth/elevation relative to the camera axis, with an
    irradiance and a colour of luminance 1 (random hue, drawn saturation); directional, or
    a point light (chance ``point_probability``) at a drawn distance. Lights are scaled
    down together when their irradiances add up to more than ``max_total_intensity``.
    World-space directions/positions are stored with the angles."""
    rotation = np.asarray(camera["pose"])[:3, :3]
    target = np.asarray(camera["target"])
    lights = []
    for _ in range(_integer(rng, cfg["count"])):
        azimuth, elevation = _uniform(rng, cfg["azimuth_deg"]), _uniform(rng, cfg["elevation_deg"])
        irradiance = _uniform(rng, cfg["intensity"])
        color = light_color(float(rng.random()), _uniform(rng, cfg["color_saturation"]))
        point = bool(rng.random() < cfg["point_probability"])
        distance = _uniform(rng, cfg["point_distance"])  # drawn for every light: a fixed draw order
        az, el = np.deg2rad(azimuth), np.deg2rad(elevation)
        to_light = rotation @ np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
        light = {"type": "point" if point else "directional", "azimuth_deg": azimuth, "elevation_deg": elevation}
        light.update({"color": color, "irradiance": irradiance})
        if point:
            light.update({"position": (target + distance * to_light).tolist(), "distance": distance})
        else:
            light["direction"] = (-to_light).tolist()
        lights.append(light)
    total = sum(light["irradiance"] for light in lights)
    scale = min(1.0, cfg["max_total_intensity"] / total) if total > 0 else 1.0
    for light in lights:
        light["irradiance"] *= scale
        light["intensity"] = light["irradiance"] * (light["distance"] ** 2 if light["type"] == "point" else 1.0)
    a = _uniform(rng, cfg["ambient"])
    return {"lights": lights, "ambient": [a, a, a]}


def light_color(hue: float, saturation: float) -> list[float]:
    """Linear RGB of ``hue``/``saturation`` (HSV, value 1), scaled to Rec. 709 luminance 1."""
    rgb = np.array(colorsys.hsv_to_rgb(hue, saturation, 1.0))
    return (rgb / float(rgb @ [0.2126, 0.7152, 0.0722])).tolist()


# --- 3. the renders and the image-space mapping --------------------------------------------


@dataclass(frozen=True)
class Look:
    """What one render of a person shows: ARKit ``weights`` (a sorted tuple of pairs,
    hashable) and the ``wrinkle_scale`` their wrinkles are deepened by."""

    weights: tuple[tuple[str, float], ...]
    wrinkle_scale: float

    @classmethod
    def of(cls, weights: dict, wrinkle_scale: float) -> Look:
        return cls(tuple(sorted(weights.items())), float(wrinkle_scale))


def wrinkled_mesh(
    model: FaceModel, identity, weights: dict, wrinkle_scale: float, subdivisions: int, albedo
) -> TexturedMesh:
    """:meth:`FaceModel.mesh` with the wrinkle displacement times ``wrinkle_scale``.

    The model displaces the smooth surface along its normals by ``h``; here the positions
    are ``smooth + s * (wrinkled - smooth)`` (= smooth + s h n) and the normals are
    recomputed on the welded surface, as the model does. ``s = 1`` is the model's mesh.
    """
    full = model.mesh(identity, weights, subdivisions=subdivisions, albedo=albedo)
    if wrinkle_scale == 1.0 or not weights:
        return full
    smooth = model.mesh(identity, weights, wrinkles=False, subdivisions=subdivisions, albedo=albedo)
    topology = model.level(subdivisions).topology
    welded = np.zeros((topology.position_matrix.shape[0], 3))
    welded[topology.weld] = smooth.vertices + wrinkle_scale * (full.vertices - smooth.vertices)
    normals = vertex_normals(welded, topology.weld[topology.faces])
    return TexturedMesh(welded[topology.weld], full.faces, full.uv, normals[topology.weld], albedo)


class LookStudio(Studio):
    """A :class:`~eri3d.validate.groundtruth.Studio` whose expressions are :class:`Look` s
    (any ARKit weights, wrinkles of any depth)."""

    def __init__(self, scene: Scene, **kwargs):
        super().__init__(scene, **kwargs)
        self._looks: dict = {}

    def mesh(self, person: Person, expression: Look) -> TexturedMesh:
        key = (person, expression)
        if key not in self._looks:
            self._looks[key] = wrinkled_mesh(
                self.model,
                person.identity_spec(),
                dict(expression.weights),
                expression.wrinkle_scale,
                self.subdivisions,
                self.albedo(person),
            )
        return self._looks[key]


def scene_of(params: dict, lights_key: str) -> Scene:
    """The :class:`Scene` of ``params["camera"]`` lit by ``params[lights_key]``."""
    cam = params["camera"]
    camera = Camera(cam["width"], cam["height"], pose=np.asarray(cam["pose"]), yfov=np.deg2rad(cam["yfov_deg"]))
    lights = []
    for light in params[lights_key]["lights"]:
        if light["type"] == "point":
            lights.append(PointLight(light["position"], light["color"], light["intensity"]))
        else:
            lights.append(DirectionalLight(light["direction"], light["color"], light["intensity"]))
    return Scene(camera, tuple(lights), tuple(params[lights_key]["ambient"]))


def person_of(identity: dict) -> Person:
    return Person({"macros": identity["macros"], "shape": identity["shape"]}, identity["tone"], identity["skin_seed"])


def render_sample(params: dict, *, model: FaceModel | None = None, renderer: Renderer | None = None) -> dict:
    """The arrays of one sample (:data:`ARRAY_DOC`), from its parameters
    (:func:`draw_parameters`) alone."""
    model = model or load_face_model()
    r, eri = params["render"], params["eri"]
    kwargs = dict(model=model, renderer=renderer, subdivisions=r["subdivisions"], texture_size=r["texture_size"])
    studio_a = LookStudio(scene_of(params, "lights_a"), support=eri["support_points"], **kwargs)
    studio_b = LookStudio(scene_of(params, "lights_b"), support=eri["support_points"], **kwargs)
    person_a, person_b = person_of(params["identity_a"]), person_of(params["identity_b"])
    weights = params["expression"]["weights"]
    scale_a, scale_b = params["identity_a"]["wrinkle_scale"], params["identity_b"]["wrinkle_scale"]
    shading = r["shading"]
    shots = {
        "A": studio_a.shoot(person_a, Look.of({}, scale_a), shading),
        "A_prime": studio_a.shoot(person_a, Look.of(weights, scale_a), shading, region_expression=weights),
        "B": studio_b.shoot(person_b, Look.of({}, scale_b), shading),
        "B_prime_true": studio_b.shoot(person_b, Look.of(weights, scale_b), shading, region_expression=weights),
    }
    used, result = map_in_image_space(shots, studio_a.point_names, eri)
    arrays = sample_arrays(shots, used, result, studio_a.point_names, model)
    for name, shot in shots.items():
        scene = studio_a.scene if name.startswith("A") else studio_b.scene
        arrays.update(render_passes(scene, studio_a.renderer, shot.mesh, r["passes"], name))
    if params["texture_space"]:
        arrays.update(texture_space_products(params, shots, (studio_a, studio_b), model=model))
    return arrays


def map_in_image_space(shots: dict[str, Shot], point_names, eri: dict):
    """Steps 1-5 on the renders: the feature points visible in A, A' and B whose moved
    position (B + A' - A) stays inside B are used. Returns ``(used, MappingResult)``."""
    a, a_prime, b = shots["A"], shots["A_prime"], shots["B"]
    h, w = b.linear.shape[:2]
    moved = b.points + (a_prime.points - a.points)
    inside = (moved[:, 0] >= 0) & (moved[:, 0] <= w - 1) & (moved[:, 1] >= 0) & (moved[:, 1] <= h - 1)
    used = a.visible & a_prime.visible & b.visible & inside
    if used.sum() < MIN_POINTS:
        raise InputError(
            f"only {int(used.sum())} of {len(used)} feature points are visible in A, A' and B (at least "
            f"{MIN_POINTS} needed): the face is out of the picture or turned away; narrow the config's "
            "camera ranges (camera.distance, camera.yfov_deg, camera.yaw_deg, camera.pitch_deg)"
        )
    names = tuple(n for n, u in zip(point_names, used) if u)
    pts = [FeaturePoints(names, shot.points[used]) for shot in (a, a_prime, b)]
    result = map_expression(
        a.linear,
        a_prime.linear,
        b.linear,
        *pts,
        mode=eri["mode"],
        filtering=FilterSettings() if eri["filtering"] else None,
        face_masks=(a.mask, a_prime.mask),
    )
    return used, result


ARRAY_DOC = {
    "A": "(H, W, 3) float32 linear RGB: person A, neutral, lights A.",
    "A_prime": "(H, W, 3) float32 linear RGB: person A with the expression, lights A.",
    "B": "(H, W, 3) float32 linear RGB: person B, neutral, lights B.",
    "B_prime_true": "(H, W, 3) float32 linear RGB: person B with the expression, lights B (the ground truth).",
    "B_g": "(H, W, 3) float32 linear RGB: B warped by the feature points' motion A -> A' (geometry only).",
    "B_prime_image_eri": "(H, W, 3) float32 linear RGB: B' by the image-space ERI, R * B_g (Steps 1-5).",
    "eri_image": "(H, W) or (H, W, 3) float32: the image-space ERI in B_g's frame (1.0 where invalid).",
    "eri_image_valid": "(H, W) bool: where the ERI is valid.",
    "B_prime_texture_eri": "(H, W, 3) float32 linear RGB: B' by the texture-space detail ERI (baked under lights B)"
    " in B's albedo, on B's smooth expression [texture_space].",
    "eri_uv": "(T, T) or (T, T, 3) float32: the detail ERI in the model's UV layout, row 0 at v = 1 (1.0 where invalid)"
    " [texture_space].",
    "eri_uv_valid": "(T, T) bool: where the UV ERI is valid [texture_space].",
    "eri_image_weight": "(H, W) float32 in [0, 1]: Section 4's filter weight.",
    "face": "(H, W) bool: pixels inside both B and B' true (no silhouettes): where scores are taken.",
    "region": "(H, W) bool: face pixels inside the expression's wrinkle regions (may be empty).",
    "region_A_prime": "(H, W) bool: A' pixels inside the expression's wrinkle regions.",
    "mask_<X>": "(H, W) bool: pixels fully inside the face mesh in render X (X in A, A_prime, B, B_prime_true).",
    "landmarks_2d_<X>": "(68, 2) float32 pixels (x, y): the iBUG-68 landmarks projected into render X.",
    "landmarks_visible_<X>": "(68,) bool: landmark not hidden (depth test) and inside render X.",
    "landmarks_3d_<X>": "(68, 3) float32 metres, world frame: the landmarks on the mesh of render X.",
    "feature_names": "(L,) str: names of the feature points (68 landmarks, then support points).",
    "feature_points_<X>": "(L, 2) float32 pixels: all feature points in render X.",
    "feature_visible_<X>": "(L,) bool: feature point visible in render X.",
    "feature_used": "(L,) bool: points the image-space mapping used (visible in A, A', B; moved inside B).",
    "feature_points_B_g": "(L, 2) float32 pixels: B's points moved by A' - A (B_g's points; used ones only "
    "are meaningful).",
    "uv_<X>": "(H, W, 2) float32 texture coordinates (u right, v up) of render X; 0 on the background [passes].",
    "normal_<X>": "(H, W, 3) float32 world-space unit normals of render X; 0 on the background [passes].",
    "depth_<X>": "(H, W) float32 metres along the camera axis of render X; inf on the background [passes].",
}
"""What each array of a sample's ``arrays.npz`` holds (``[passes]``: only when asked for)."""


def sample_arrays(shots: dict[str, Shot], used, result, point_names, model: FaceModel) -> dict[str, np.ndarray]:
    """The arrays of :data:`ARRAY_DOC` (without passes), in a fixed order."""
    f32 = lambda x: np.ascontiguousarray(x, dtype=np.float32)
    b, truth = shots["B"], shots["B_prime_true"]
    face = b.mask & truth.mask
    arrays = {name: f32(shot.linear) for name, shot in shots.items()}
    arrays.update(
        {
            "B_g": f32(result.b_geometric),
            "B_prime_image_eri": f32(result.b_prime),
            "eri_image": f32(result.ratio),
            "eri_image_valid": np.asarray(result.valid, bool),
            "eri_image_weight": f32(result.weight),
            "face": face,
            "region": face & truth.region,
            "region_A_prime": shots["A_prime"].region & shots["A_prime"].mask,
        }
    )
    for name, shot in shots.items():
        arrays[f"mask_{name}"] = np.asarray(shot.mask, bool)
    n = len(model.landmark_indices)
    for name, shot in shots.items():
        arrays[f"landmarks_2d_{name}"] = f32(shot.points[:n])
        arrays[f"landmarks_visible_{name}"] = np.asarray(shot.visible[:n], bool)
        arrays[f"landmarks_3d_{name}"] = f32(shot.mesh.vertices[model.landmark_indices])  # valid at every level
    arrays["feature_names"] = np.array(point_names)
    for name, shot in shots.items():
        arrays[f"feature_points_{name}"] = f32(shot.points)
        arrays[f"feature_visible_{name}"] = np.asarray(shot.visible, bool)
    arrays["feature_used"] = np.asarray(used, bool)
    arrays["feature_points_B_g"] = f32(b.points + (shots["A_prime"].points - shots["A"].points))
    return arrays


def render_passes(scene: Scene, renderer: Renderer, mesh: TexturedMesh, passes, name: str) -> dict[str, np.ndarray]:
    """The asked-for ``uv``/``normal``/``depth`` passes of ``mesh`` under ``scene``, named
    ``<pass>_<name>`` (an extra geometry-only draw; empty when none are asked for)."""
    if not passes:
        return {}
    res = scene.render(renderer, mesh, passes=tuple(passes))
    return {f"{p}_{name}": np.ascontiguousarray(getattr(res, p), dtype=np.float32) for p in passes}


def texture_space_products(params: dict, shots: dict[str, Shot], studios, *, model: FaceModel) -> dict:
    """The texture-space products of one sample (the paper's Section 6, use (b) of
    :mod:`eri3d.texture.mapping`): the detail ERI of A's expression -- shading of A' with its
    wrinkles over that of A's smooth blendshape, baked per texel in the model's UV layout
    **under B's lights** (in 3D the ERI can be baked under the lights it is shown under,
    the fix of the paper's Section 7 limitation) -- multiplied into B's albedo and rendered
    on B's smooth expression under lights B.

    Returns
    -------
    dict with ``B_prime_texture_eri`` (H, W, 3) float32 linear RGB (scored beside ``B_g``
    and ``B_prime_image_eri``), ``eri_uv`` (T, T) or (T, T, 3) float32 (row 0 at v = 1,
    1.0 where invalid) and ``eri_uv_valid`` (T, T) bool.
    """
    studio_a, studio_b = studios
    weights = params["expression"]["weights"]
    person_a, person_b = person_of(params["identity_a"]), person_of(params["identity_b"])
    a_prime = shots["A_prime"].mesh
    a_smooth = studio_a.mesh(person_a, Look.of(weights, 0.0))
    b_smooth = studio_b.mesh(person_b, Look.of(weights, 0.0))
    uvmap = uv_rasterize(a_prime, params["render"]["texture_size"])
    scene_b = studio_b.scene
    eri = detail_ratio(a_smooth, a_prime, scene_b.lights, uvmap, ambient=scene_b.ambient)
    albedo = fill_gutters(apply_texture_ratio(studio_b.albedo(person_b), eri), uvmap.coverage)
    shot = studio_b.shoot(
        person_b, Look.of(weights, 0.0), params["render"]["shading"], mesh=b_smooth.with_texture(albedo)
    )
    return {
        "B_prime_texture_eri": np.ascontiguousarray(shot.linear, dtype=np.float32),
        "eri_uv": np.ascontiguousarray(eri.ratio, dtype=np.float32),
        "eri_uv_valid": eri.valid,
    }
