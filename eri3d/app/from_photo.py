"""``eri3d animate --from-photo PHOTO``: the expression of a photo, with its creases, on a
built-in face or a user's registered mesh (issue 14, item 5).

MediaPipe's FaceLandmarker (the ``eri3d[landmarks]`` extra, :mod:`eri3d.io.detect`) reads
the photo's 52 ARKit blendshape scores; :func:`eri3d.faces.driver.weights_from_scores`
makes them the model's weights with ``--driver`` (:data:`eri3d.faces.driver.DRIVERS`):
``calibrated`` (the default, :data:`~eri3d.faces.driver.DEFAULT_DRIVER`: the shipped
learned map of the scores, or ``--calibration FILE``), ``raw`` (the scores as weights) or
``neutral`` (referenced to a neutral photo of the same person, ``--neutral``: the paper's
A next to A'; implied by ``--neutral``). Which is best is measured in
``scripts/studies/photo_driver_study.md``; ``weights.json`` records the driver used. The target's
smooth expression at those
weights gets its creases from the composed wrinkle maps
(:func:`eri3d.texture.wrinklemaps.compose`), rendered under the maps' baking rig
(:data:`~eri3d.texture.wrinklemaps.CANONICAL_RIG`):

* a built-in ``--target``: its own maps (creases of its age); the panels are geometry
  only | wrinkle maps | the wrinkled mesh at the same weights (the ground truth of what
  the maps approximate), and ``scores.json`` holds their PSNR;
* a mesh file ``--target`` with ``--landmarks`` (a file, or ``auto``: found on a render of
  the mesh, :func:`eri3d.meshes.autolandmarks.detect_mesh_landmarks`): the maps of ``--source`` (a built-in
  identity) resampled into the mesh's UVs and the expression carried over
  (:func:`eri3d.meshes.map_to_user_mesh` with ``ratio=``); panels geometry only | with
  the maps, in the model frame; ``scores.json`` holds the fit's residuals.

Writes ``detection.png`` (the photo(s) with the 68 detected points), ``weights.json``
(scores, neutral scores, the weights used and how), ``renders.png`` (the composed ratio
and the new texture in UV, cropped to the face, beside the titled front and 3/4 renders),
``texture.png`` (16-bit sRGB) + ``texture_linear.npz``, ``eri.png`` + ``eri.npz`` (the
composed ratio in the target's UVs), ``B_prime.obj`` (+ MTL, PNG) and ``B_prime.glb``,
and ``scores.json`` last.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..faces.albedo import skin_albedo
from ..faces.driver import DEFAULT_DRIVER, DRIVERS, load_driver_calibration, weights_from_scores
from ..faces.model import FaceModel, load_face_model
from ..faces.presets import IDENTITIES
from ..faces.regions import pixel_region, region_vertices
from ..geometry.mesh import TexturedMesh
from ..io.images import encode_png, read_image
from ..io.meshfiles import MESH_FORMATS
from ..io.outputs import OutputFolder
from ..io.pointfiles import load_mesh_landmarks, load_model_side
from ..render.renderer import shared_renderer
from ..render.scene import Scene, front_camera
from ..texture.bake import TextureRatio
from ..texture.rasterize import MAX_SIZE as MAX_TEXTURE_SIZE
from ..texture.wrinklemaps import CANONICAL_AMBIENT, CANONICAL_RIG, bake_wrinkle_maps, compose, creasing_blendshapes
from .commands import check_choice, check_range, detail
from .map3d import AUTO, VIEWS, _write_common, auto_landmarks, read_target, renders_figure, write_user_outputs
from .progress import Progress
from .render_cmd import MAX_RENDER_SIDE

MAX_PHOTO_PIXELS = 40_000_000
"""Photos larger than this are refused from their header (the detector works at 256 px)."""


@dataclass(frozen=True, eq=False)
class PhotoExpression:
    """What was read from the photo(s): ``weights`` (model blendshape -> weight in (0, 1]),
    the raw ``scores`` and ``neutral_scores`` (None without ``--neutral``), the linear
    photos and their 68 detected points ((68, 2) float64 px), and ``driver``: how the
    scores became the weights (JSON-able, for weights.json)."""

    weights: dict
    scores: dict
    neutral_scores: dict | None
    photos: list
    points: list
    driver: dict


def resolve_driver(driver: str | None, neutral, calibration) -> str:
    """The driver to use: ``driver``, else ``neutral`` with a neutral photo, else
    :data:`~eri3d.faces.driver.DEFAULT_DRIVER`; InputError for inconsistent options."""
    if driver is None:
        driver = "neutral" if neutral is not None else DEFAULT_DRIVER
    if driver not in DRIVERS:
        raise InputError(f"--driver: {driver!r}; expected one of {', '.join(DRIVERS)}")
    if driver == "neutral" and neutral is None:
        raise InputError("--driver neutral: needs --neutral PHOTO (a neutral photo of the same person)")
    if driver != "neutral" and neutral is not None:
        raise InputError(f"--neutral: only with --driver neutral (not {driver})")
    if calibration is not None and driver != "calibrated":
        raise InputError(f"--calibration: only with --driver calibrated (not {driver})")
    return driver


def read_photo_expression(
    photo: Path,
    neutral: Path | None,
    model: FaceModel,
    *,
    floor: float = 0.0,
    driver: str | None = None,
    calibration: Path | None = None,
) -> PhotoExpression:
    """Detect the face in ``photo`` (and ``neutral``) and derive the model's weights with
    ``driver`` (:func:`resolve_driver`; ``calibrated`` uses the calibration file
    ``calibration``, default the shipped one).

    Raises
    ------
    InputError
        A photo is unreadable, too large, or shows no face (named); inconsistent driver
        options; a bad calibration file (named);
        :class:`~eri3d.io.detect.LandmarksUnavailableError` without the landmarks extra.
    """
    from ..io.detect import FaceLandmarker

    driver = resolve_driver(driver, neutral, calibration)
    cal = load_driver_calibration(calibration, names=model.blendshape_names) if driver == "calibrated" else None

    paths = [("--from-photo", Path(photo))] + ([("--neutral", Path(neutral))] if neutral is not None else [])
    images = [read_image(p, max_pixels=MAX_PHOTO_PIXELS) for _, p in paths]
    found = []
    with FaceLandmarker() as landmarker:
        for (option, path), image in zip(paths, images):
            face = landmarker.detect(image, name=f"{option} {path}")
            if face is None:
                raise InputError(
                    f"{option}: {path}: no face detected; expected a photo of one face, roughly frontal and "
                    "at least ~100 px across"
                )
            found.append(face)
    neutral_scores = found[1].blendshapes if neutral is not None else None
    weights = weights_from_scores(
        found[0].blendshapes, model.blendshape_names, neutral=neutral_scores, floor=floor, calibration=cal
    )
    how = {
        "raw": "w = clip(s, 0, 1): the scores taken as the weights",
        "neutral": "w = clip((s - n) / (1 - n), 0, 1), n = the neutral photo's scores",
        "calibrated": "w = clip(bias + A s, 0, 1), the calibration's coefficients",
    }[driver]
    doc = {"name": driver, "rule": how + "; w < floor -> 0", "floor": floor}
    if cal is not None:
        doc["calibration"] = {
            "file": str(calibration) if calibration is not None else "shipped (assets/driver_calibration.json)",
            "fit_version": cal.meta.get("fit_version"),
            "seed": cal.meta.get("seed"),
            "ridge": cal.meta.get("ridge"),
            "training": (cal.meta.get("training") or {}).get("description"),
        }
    points = [f.points.xy.copy() for f in found]
    return PhotoExpression(weights, found[0].blendshapes, neutral_scores, images, points, doc)


def detection_tiles(expr: PhotoExpression, height: int = 512, *, margin: float = 0.35) -> list[np.ndarray]:
    """(H, W_i, 3) float32 linear per photo: cropped to a square around its detected points
    (``margin`` times their extent on every side, clipped to the photo), scaled to
    ``height`` px, with the 68 points drawn as green dots."""
    from skimage.draw import disk
    from skimage.transform import resize

    tiles = []
    for image, pts in zip(expr.photos, expr.points):
        rgb = np.repeat(image[..., None], 3, axis=2) if image.ndim == 2 else image
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        half = (1 + 2 * margin) * float(np.max(hi - lo)) / 2
        cx, cy = (lo + hi) / 2
        x0, y0 = max(0, int(cx - half)), max(0, int(cy - half))
        x1, y1 = min(rgb.shape[1], int(np.ceil(cx + half)) + 1), min(rgb.shape[0], int(np.ceil(cy + half)) + 1)
        crop = rgb[y0:y1, x0:x1]
        s = height / crop.shape[0]
        tile = resize(crop, (height, max(1, round(crop.shape[1] * s))), order=1, anti_aliasing=s < 1)
        tile = tile.astype(np.float32)
        r = max(2.0, height / 200)
        for x, y in (pts - (x0, y0)) * s + (s - 1) / 2:
            rr, cc = disk((y, x), r, shape=tile.shape[:2])
            tile[rr, cc] = (0.05, 0.8, 0.1)
        tiles.append(tile)
    return tiles


def detection_picture(expr: PhotoExpression, height: int = 512, *, margin: float = 0.35) -> np.ndarray:
    """(H, W, 3) float32 linear: :func:`detection_tiles` side by side."""
    return np.concatenate(detection_tiles(expr, height, margin=margin), axis=1)


def detection_figure(expr: PhotoExpression, height: int = 512) -> np.ndarray:
    """uint8 sRGB: each photo with its 68 detected points, titled (the photo, the neutral photo)."""
    from ..core.color import linear_to_srgb
    from ..io import figures

    names = ["the photo", "the neutral photo"]
    tiles = detection_tiles(expr, height)
    panels = [figures.Panel(linear_to_srgb(np.clip(t, 0, 1)), f"{n}: 68 points") for t, n in zip(tiles, names)]
    size = (max(t.shape[1] for t in tiles), height)
    return figures.grid([panels], panel_size=size).image


def wrinkle_renders(picture: np.ndarray, size: int, views=VIEWS, kinds=("geometry", "eri", "truth")) -> dict:
    """The tiles of :func:`wrinkle_panels`'s picture (rows: ``views``, columns: ``kinds``)
    keyed ``"{view}_{kind}"``, as :func:`eri3d.app.report.texture_figure` takes them."""
    return {
        f"{v}_{k}": picture[i * size : (i + 1) * size, j * size : (j + 1) * size]
        for i, v in enumerate(views)
        for j, k in enumerate(kinds)
    }


WRINKLE_KINDS = {"geometry": "geometry only", "eri": "wrinkle maps", "truth": "wrinkled mesh"}
MAPS_TITLE = "composed wrinkle maps (UV)"


def wrinkle_ratio(model: FaceModel, identity: str, weights: dict, *, size: int, subdivisions: int, mode: str):
    """The composed wrinkle maps of ``identity`` at ``weights`` as a :class:`TextureRatio`
    in the model's UVs; only the creasing blendshapes with a non-zero weight are baked
    (the others contribute exactly 0 to the composition)."""
    active = [n for n in creasing_blendshapes(model.blendshape_names) if weights.get(n, 0.0) > 0]
    if not active:
        from ..texture.rasterize import uv_rasterize

        cov = uv_rasterize(model.mesh(identity, "neutral", subdivisions=subdivisions), size).coverage
        return TextureRatio(np.ones(cov.shape, np.float32), cov, "single"), active
    maps = bake_wrinkle_maps(model, identity, size=size, subdivisions=subdivisions, names=active)
    return TextureRatio(compose(maps, weights, mode=mode), maps.valid, "single"), active


def psnr_or_none(a, b, mask) -> float | None:
    """PSNR (dB, data range 1) over ``mask``; None (JSON null) for an empty mask or identical pixels."""
    if not mask.any():
        return None
    mse = float(np.mean((a[mask] - b[mask]) ** 2))
    return None if mse == 0 else float(10 * np.log10(1.0 / mse))


@dataclass(frozen=True, eq=False)
class _Result:  # what map3d's _write_common writes
    texture: np.ndarray
    eri: TextureRatio
    mesh: TexturedMesh


def animate_photo(
    photo: Path,
    target: str,
    out: Path,
    *,
    neutral: Path | None = None,
    source: str = "default",
    landmarks: Path | None = None,
    size: int = 512,
    texture_size: int = 1024,
    subdivisions: int = 2,
    mode: str = "product",
    floor: float = 0.0,
    driver: str | None = None,
    calibration: Path | None = None,
) -> dict:
    """Put the photo's expression on ``target`` (module docstring); returns scores.json's document."""
    user_mesh = Path(target).suffix.lower() in MESH_FORMATS
    if not user_mesh and target not in IDENTITIES:
        raise InputError(
            f"--target: unknown identity {target!r}; valid: {', '.join(IDENTITIES)}, or a mesh file "
            f"({', '.join(MESH_FORMATS)}) with --landmarks"
        )
    if user_mesh and landmarks is None:
        raise InputError(f"--landmarks: a mesh --target ({target}) needs its landmarks to register the face model")
    if not user_mesh and landmarks is not None:
        raise InputError("--landmarks: only for a mesh --target, not a built-in identity")
    if source not in IDENTITIES and source != "default":
        raise InputError(f"--source: unknown identity {source!r}; valid: default, {', '.join(IDENTITIES)}")
    check_choice("--mode", mode, ("product", "saturating"))
    check_range("--size", size, 64, MAX_RENDER_SIDE // 3, "pixels (renders are supersampled 3x)")
    check_range("--texture-size", texture_size, 8, MAX_TEXTURE_SIZE, "texels")
    check_range("--subdivisions", subdivisions, 0, 3)
    if not 0.0 <= floor < 1.0:
        raise InputError(f"--floor: {floor}; expected a weight in [0, 1)")
    resolve_driver(driver, neutral, calibration)
    auto = user_mesh and str(landmarks) == AUTO
    inputs = [Path(photo)] + ([Path(neutral)] if neutral else []) + ([Path(target)] if user_mesh else [])
    inputs += [Path(landmarks)] if user_mesh and not auto else []
    inputs += [Path(calibration)] if calibration else []
    data = read_target(Path(target)) if user_mesh else None
    marks = AUTO if auto else load_mesh_landmarks(landmarks, mesh=data) if user_mesh else None
    side = load_model_side(landmarks) if user_mesh and not auto else None
    folder = OutputFolder(out, last="scores.json", protect=inputs)
    progress = Progress("animate", total=2).start()
    try:
        progress.begin(f"reading the expression of {Path(photo).name}")
        model = load_face_model()
        expr = read_photo_expression(photo, neutral, model, floor=floor, driver=driver, calibration=calibration)
        progress.begin(f"baking the wrinkle maps and rendering {Path(target).name}")
        folder.write_bytes("detection.png", encode_png(detection_figure(expr)))
        folder.write_text(
            "weights.json",
            json.dumps(
                {
                    "photo": str(photo),
                    "neutral_photo": str(neutral) if neutral else None,
                    "driver": expr.driver,
                    "weights": expr.weights,
                    "scores": expr.scores,
                    "neutral_scores": expr.neutral_scores,
                },
                indent=2,
            )
            + "\n",
        )
        detail(f"weights from the photo: {top_weights(expr.weights)}")
        if user_mesh:
            doc = _onto_user_mesh(
                folder, model, expr, source, Path(target), data, marks, size, texture_size, subdivisions, mode, side
            )
        else:
            doc = _onto_builtin(folder, model, expr, target, size, texture_size, subdivisions, mode)
        doc = {"photo": str(photo), "neutral_photo": str(neutral) if neutral else None, "target": str(target),
               "mode": mode, "driver": expr.driver["name"], "weights": expr.weights, **doc}  # fmt: skip
        folder.write_text("scores.json", json.dumps(doc, indent=2) + "\n")
        progress.stop()
    except BaseException:
        progress.stop(finished=False)
        folder.abort()
        raise
    doc["files"] = [p.name for p in folder.commit()]
    return doc


def top_weights(weights: dict, k: int = 5) -> str:
    best = sorted(weights.items(), key=lambda kv: -kv[1])[:k]
    return ", ".join(f"{n} {w:.2f}" for n, w in best) if best else "none (a neutral face)"


def _scene(size: int, yaw: float) -> Scene:
    return Scene(front_camera(size, yaw_deg=yaw), lights=CANONICAL_RIG, ambient=CANONICAL_AMBIENT)


def wrinkle_panels(model, identity, weights, albedo, ratio, *, size: int, subdivisions: int, views=VIEWS):
    """Render built-in ``identity`` at ``weights`` under the maps' baking rig, per view
    (name -> yaw in degrees): geometry only | composed maps (``albedo`` (N, N, 3) linear
    times ``ratio`` (N, N)) | the wrinkled mesh at the same weights. Returns (score rows:
    PSNR in dB of the sRGB renders over the face and the wrinkle region, picture: (rows
    x size, 3 x size, 3) float32 display-encoded, the mesh with the maps)."""
    smooth = model.mesh(identity, weights, wrinkles=False, subdivisions=subdivisions, albedo=albedo)
    eri = replace(smooth, texture=albedo * ratio[..., None])
    truth = model.mesh(identity, weights, wrinkles=True, subdivisions=subdivisions, albedo=albedo)
    renderer = shared_renderer(size, size)
    inside = region_vertices(model, weights, subdivisions)
    rows, tiles = [], []
    for view, yaw in views.items():
        scene = _scene(size, yaw)
        g, e = scene.render(renderer, smooth, supersample=3), scene.render(renderer, eri, supersample=3)
        t = scene.render(renderer, truth, supersample=3, passes=("face_id", "bary"))
        face = g.mask & e.mask & t.mask
        region = face & pixel_region(inside, truth.faces, t.face_id, t.bary)
        rows.append(
            {
                "view": view,
                "psnr_geometry_face": psnr_or_none(g.display, t.display, face),
                "psnr_maps_face": psnr_or_none(e.display, t.display, face),
                "psnr_geometry_region": psnr_or_none(g.display, t.display, region),
                "psnr_maps_region": psnr_or_none(e.display, t.display, region),
                "region_pixels": int(region.sum()),
            }
        )
        tiles.append(np.concatenate([g.display, e.display, t.display], axis=1))
    return rows, np.concatenate(tiles, axis=0), eri


def _onto_builtin(folder, model, expr, target, size, texture_size, subdivisions, mode) -> dict:
    w = expr.weights
    ratio, active = wrinkle_ratio(model, target, w, size=texture_size, subdivisions=subdivisions, mode=mode)
    albedo = skin_albedo(model.identity_tone(target), size=texture_size, model=model)
    rows, picture, mesh = wrinkle_panels(model, target, w, albedo, ratio.ratio, size=size, subdivisions=subdivisions)
    _write_common(folder, _Result(mesh.texture, ratio, mesh))
    title = f"the photo's expression on {target}: composed wrinkle maps"
    renders = wrinkle_renders(picture, size)
    fig = renders_figure(
        _Result(mesh.texture, ratio, mesh), renders, title=title, kind_titles=WRINKLE_KINDS, eri_title=MAPS_TITLE
    )
    folder.write_bytes("renders.png", encode_png(fig))
    return {
        "maps": {"identity": target, "blendshapes": active, "texture_size": texture_size},
        "panels": "geometry only | wrinkle maps | wrinkled mesh at the same weights",
        "psnr_db_srgb": rows,
    }


def _onto_user_mesh(
    folder, model, expr, source, target, data, marks, size, texture_size, subdivisions, mode, side=None
) -> dict:
    from ..meshes.transfer import map_to_user_mesh
    from ..meshes.unwrap import prepare_user_mesh

    w = expr.weights
    user = prepare_user_mesh(data, texture_size)
    found = None
    if marks == AUTO:
        found, marks, side = auto_landmarks(folder, model, user.mesh, target)
    ratio, active = wrinkle_ratio(model, source, w, size=texture_size, subdivisions=subdivisions, mode=mode)
    result = map_to_user_mesh(
        model, source, w, user, marks, _scene(size, 0.0), subdivisions=subdivisions, ratio=ratio, model_landmarks=side
    )
    write_user_outputs(folder, result)
    renderer = shared_renderer(size, size)
    to_model = result.registration.to_model_frame
    renders = {}
    for view, yaw in VIEWS.items():
        scene = _scene(size, yaw)
        g = scene.render(renderer, to_model(result.geometry_only), supersample=3)
        e = scene.render(renderer, to_model(result.mesh), supersample=3)
        renders |= {f"{view}_geometry": g.display, f"{view}_eri": e.display}
    title = f"the photo's expression on {target.name}: {source}'s wrinkle maps (no ground truth)"
    fig = renders_figure(result, renders, title=title, user_mesh=True, kind_titles=WRINKLE_KINDS, eri_title=MAPS_TITLE)
    folder.write_bytes("renders.png", encode_png(fig))
    reg = result.registration
    return {
        "maps": {"identity": source, "blendshapes": active, "texture_size": texture_size},
        "panels": "geometry only | wrinkle maps",
        "landmarks": (
            {"file": "landmarks_auto.json", "kept": int(found.kept.sum()), "dropped": int((~found.kept).sum())}
            if found is not None
            else {"count": len(reg.landmarks.names)}
        )
        | {"paired": len(reg.landmarks.names), "model_side": "detected" if side is not None else "landmark vertices"},
        "registration": {**asdict(reg.residual), "scale": reg.similarity.scale, "template": reg.template},
    }
