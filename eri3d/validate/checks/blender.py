"""Blender's Cycles as a second independent renderer (issue 19, item 2): the wrinkle maps'
``.blend`` (:func:`eri3d.blender.build.write_wrinkle_blend`) rendered at each expression
preset's weights, against eri3d's own render of the same weights.

Per preset (the maps' person, their baking rig seen by :func:`~eri3d.render.scene.front_camera`):

* **eri3d's own render**: the smooth head at the weights, its albedo times the composed
  ratio :func:`~eri3d.texture.wrinklemaps.compose` as one texture, exact Lambert,
  ``supersample`` k (box filter);
* **the same model term by term**: eri3d's irradiance and UVs at k x k sub-samples, with
  the vertex normals weighted by corner angle as Blender's
  (:func:`~eri3d.blender.convert.angle_weighted_normals`, eri3d weights by area) and the
  material evaluated as the ``.blend``'s node tree does, ``albedo(uv) * exp(sum_i w_i log
  R_i(uv))`` with every texture sampled bilinearly on its own (eri3d's composed texture
  samples the product). What differs from eri3d's own render is then convention, not
  renderer: what remains against Cycles is Cycles' Monte Carlo noise;
* **Cycles**: :func:`eri3d.blender.cycles.render_blend`, the drivers setting the maps'
  weights from the shape keys, twice with different seeds (their difference / sqrt(2) is
  one render's noise), once with Cycles' shadows and ambient occlusion (eri3d renders
  none: their share of the difference is reported, as for Mitsuba), and twice with one
  sample at each pixel centre, with the maps and with the group node muted: their ratio is
  the node tree's ``exp(sum_i w_i log R_i)`` as the drivers set it, against the model's
  at the same UVs.

PSNR is on sRGB-encoded floats (data range 1) over the face: pixels eri3d's mask keeps
(no silhouette) that Cycles covers fully. *Crease pixels*: the preset's wrinkle region
where the composed ratio differs from 1 by at least :data:`~eri3d.validate.checks.CHANGED`.

Criteria: PSNR over the face against eri3d's own render >= :data:`PSNR_TARGET` (worst
preset); crease pixels, the same model term by term, within :data:`NOISE_FACTOR` of Cycles'
noise; the node tree's ratio at pixel centres within :data:`NODE_RATIO_TOL`; info: eri3d's
own render against the noise, the shadows' share, the ``.blend``'s size and Cycles' time.
Plots: ``blender_psnr`` (bars). Skipped without ``bpy``.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.ndimage import map_coordinates

from ...core.color import linear_to_srgb
from ...core.metrics import masked_psnr
from ...faces.regions import pixel_region, region_vertices
from ...geometry.mesh import TexturedMesh
from ...io.images import encode_png, read_image
from ...render.scene import Scene, front_camera
from ...texture.wrinklemaps import CANONICAL_AMBIENT, CANONICAL_RIG, bake_wrinkle_maps, compose
from .base import CHANGED, CheckResult, Criterion, Info, Plot
from .context import Context

__all__ = ["check_blender", "PSNR_TARGET", "NOISE_FACTOR", "NODE_RATIO_TOL", "model_render"]

PSNR_TARGET = 40.0
"""The issue's target: PSNR (dB, sRGB) of Cycles against eri3d's own render over the face."""
NOISE_FACTOR = 1.5
"""Crease pixels, the same model term by term: RMS of (Cycles - eri3d) / eri3d at most this
times the RMS of Cycles' own noise. A difference that is noise alone gives 1; eri3d's k x k
sub-sample grid is a second, smaller estimate of each pixel's area average."""
NODE_RATIO_TOL = 1e-4
"""Max over the crease pixels' channels of the median |R_Cycles - R_model|, R = render with
the maps / without, one sample at each pixel centre (box filter 0.01 px wide) and the same
seed in both Cycles renders, so that the lighting cancels and R is the node tree's
``exp(sum_i w_i log R_i)`` at the centre's UV: float32 evaluation of the same bilinear
lookups, plus the samples' 0.005 px spread across the creases' gradients."""


def _bilinear(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(..., C) float64 bilinear samples of (H, W, C) ``texture`` at ``uv`` (..., 2), texel
    centres at ``((1 - v) H - 0.5, u W - 0.5)``, clamped to the edge (eri3d's and Cycles'
    ``EXTEND``)."""
    h, w = texture.shape[:2]
    coords = [(1.0 - uv[..., 1]) * h - 0.5, uv[..., 0] * w - 0.5]
    return np.stack(
        [
            map_coordinates(texture[..., c].astype(np.float64), coords, order=1, mode="nearest")
            for c in range(texture.shape[2])
        ],
        axis=-1,
    )


def model_render(renderer, scene: Scene, mesh: TexturedMesh, albedo, maps, weights, k: int, *, with_maps=True):
    """The node tree's material on eri3d's irradiance: (H, W, 3) float32 and the (H, W)
    mask of a ``k``-times supersampled render of ``mesh`` (its own normals), each sub-sample
    ``E * albedo(uv) * exp(sum_i w_i log R_i(uv))`` (module docstring)."""
    cam = scene.camera
    big = replace(cam, width=cam.width * k, height=cam.height * k)
    res = renderer.render(mesh, big, scene.lights, ambient=scene.ambient, albedo=False, passes=("uv",))
    uv = res.uv.astype(np.float64)
    tex = _bilinear(albedo, uv)
    if with_maps:
        s = maps.exponents(weights)
        active = np.flatnonzero(s)
        if len(active):
            logs = _bilinear(np.moveaxis(maps.log_ratio[active], 0, -1), uv)
            tex *= np.exp(logs @ s[active].astype(np.float64))[..., None]
    h, w = cam.height, cam.width
    img = (res.color * tex).reshape(h, k, w, k, 3).mean(axis=(1, 3))
    return img.astype(np.float32), res.mask.reshape(h, k, w, k).all(axis=(1, 3))


def _node_ratio(maps, weights, uv) -> np.ndarray:
    """(H, W) float64 ``exp(sum_i s_i log R_i(uv))``, each map sampled bilinearly at ``uv``."""
    s = maps.exponents(weights)
    active = np.flatnonzero(s)
    if not len(active):
        return np.ones(uv.shape[:2])
    logs = _bilinear(np.moveaxis(maps.log_ratio[active], 0, -1), uv.astype(np.float64))
    return np.exp(logs @ s[active].astype(np.float64))


def _channel_median(d: np.ndarray) -> float:
    return float(np.median(d, axis=0).max()) if d.size else float("nan")


def _percentile(d: np.ndarray, q: float) -> float:
    return float(np.percentile(d, q)) if d.size else float("nan")


def _srgb(x):
    return linear_to_srgb(np.clip(x, 0.0, 1.0))


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else float("nan")


def _backend():
    from ...blender import blender_available
    from ...blender.build import write_wrinkle_blend
    from ...blender.cycles import render_blend

    return blender_available, write_wrinkle_blend, render_blend


def _renders(render, path, weights, scene, spp: int) -> dict:
    """The Cycles renders of one preset (module docstring)."""
    centre = {"samples": 1, "seed": 0, "per_light": False, "filter_width": 0.01}
    return {
        "seed 0": render(path, weights, scene, samples=spp, seed=0),
        "seed 1": render(path, weights, scene, samples=spp, seed=1),
        "shadows": render(path, weights, scene, samples=spp, seed=0, shadows=True),
        "centre, maps": render(path, weights, scene, **centre),
        "centre, no maps": render(path, weights, scene, maps=False, **centre),
    }


def _preset_row(ctx: Context, scene: Scene, maps, albedo, head, person: str, weights, cycles: dict, k: int) -> dict:
    """Every figure of one preset: eri3d's own render and the same model term by term
    against the Cycles renders ``cycles`` (:func:`_renders`)."""
    from ...blender.convert import angle_weighted_normals

    model, sub = ctx.model, ctx.settings.subdivisions
    smooth = model.mesh(person, weights, wrinkles=False, subdivisions=sub)
    own = ctx.render(
        smooth.with_texture(albedo * compose(maps, weights)[..., None]),
        scene,
        supersample=k,
        passes=("face_id", "bary", "uv"),
    )
    pos = head.vertices + np.tensordot(np.array([weights.get(n, 0.0) for n in head.names]), head.offsets, 1)
    like = TexturedMesh(smooth.vertices, smooth.faces, smooth.uv, angle_weighted_normals(pos, head.faces)[head.split])
    m_on, m_mask = model_render(ctx.renderer, scene, like, albedo, maps, weights, k)
    m_off, _ = model_render(ctx.renderer, scene, like, albedo, maps, weights, k, with_maps=False)
    c0, c1, c_sh = (cycles[n].color for n in ("seed 0", "seed 1", "shadows"))
    face = own.mask & m_mask & (cycles["seed 0"].alpha >= 1.0 - 1e-6) & (m_on > 0).all(-1)
    region = face & pixel_region(region_vertices(model, weights, sub), smooth.faces, own.face_id, own.bary)
    r_model = np.divide(m_on, m_off, out=np.ones_like(m_on), where=m_off > 0)
    crease = region & (np.abs(r_model - 1.0) >= CHANGED).any(-1)
    ref = m_on[crease].astype(np.float64)
    noise = _rms((c0 - c1)[crease] / np.sqrt(2.0) / ref)
    p_on, p_off = cycles["centre, maps"].color, cycles["centre, no maps"].color
    lit = crease & (p_off > 0).all(-1)
    d_ratio = np.abs(p_on[lit] / p_off[lit] - _node_ratio(maps, weights, own.uv)[lit][:, None])
    srgb_own = _srgb(own.color)
    mse = {n: float(np.mean((_srgb(x)[face] - srgb_own[face]) ** 2)) for n, x in (("off", c0), ("on", c_sh))}
    return {
        "PSNR face, eri3d's own render (dB)": masked_psnr(_srgb(c0), srgb_own, face),
        "PSNR face, same model term by term (dB)": masked_psnr(_srgb(c0), _srgb(m_on), face),
        "PSNR face, Cycles' noise alone (dB)": masked_psnr(_srgb(c0), _srgb(c1), face) + 10 * np.log10(2),
        "PSNR crease pixels, eri3d's own render (dB)": masked_psnr(_srgb(c0), srgb_own, crease),
        "face pixels": int(face.sum()),
        "crease pixels": int(crease.sum()),
        "crease RMS rel. difference / noise, eri3d's own render": _rms((c0 - own.color)[crease] / ref) / noise,
        "crease RMS rel. difference / noise, same model": _rms((c0 - m_on)[crease] / ref) / noise,
        "crease RMS relative noise of one Cycles render": noise,
        "node-tree ratio at pixel centres: median |R_Cycles - R_model|": _channel_median(d_ratio),
        "node-tree ratio at pixel centres: p99 |R_Cycles - R_model|": _percentile(d_ratio, 99),
        "PSNR face with Cycles' shadows (dB)": masked_psnr(_srgb(c_sh), srgb_own, face),
        "face pixels darkened > 1% by shadows": float(np.mean((c_sh < 0.99 * c0).any(-1)[face])),
        "shadows' share of the squared difference": 1.0 - mse["off"] / mse["on"] if mse["on"] > 0 else 0.0,
        "Cycles seconds per render": cycles["seed 0"].seconds,
    }


def check_blender(ctx: Context, *, backend=None) -> CheckResult:
    """Cycles (``bpy``) against eri3d on the wrinkle maps' ``.blend`` (module docstring).
    ``backend``: ``(available, write_wrinkle_blend, render_blend)``, replaceable by a test."""
    from ...blender import INSTALL_HINT
    from ...blender.convert import head_mesh

    res = CheckResult(
        "blender",
        "Independent renderer: Blender Cycles",
        "I = albedo exp(sum_i w_i log R_i) (ambient + sum_j I_j c_j max(n.l_j, 0)): Cycles on the .blend, its "
        "shape keys driving the maps, = eri3d",
    )
    available, write_blend, render = backend or _backend()
    if not available():
        res.skipped = f"bpy not installed; {INSTALL_HINT}"
        return res
    s = ctx.settings
    model, person, sub, size = ctx.model, s.person_c, s.subdivisions, s.blender_size
    scene = Scene(front_camera(size), lights=CANONICAL_RIG, ambient=CANONICAL_AMBIENT)
    t = time.perf_counter()
    maps = bake_wrinkle_maps(model, person, size=s.texture_size, subdivisions=sub)
    bake_s = time.perf_counter() - t
    head = head_mesh(model, person, subdivisions=sub)
    rows = {}
    with tempfile.TemporaryDirectory(prefix="eri3d-validate-blender-") as tmp:
        png = Path(tmp) / "albedo.png"
        png.write_bytes(encode_png(ctx.albedo(model.identity_tone(person)), bits=16))
        albedo = read_image(png)  # the .blend's albedo: the same 16-bit PNG
        t = time.perf_counter()
        info = write_blend(Path(tmp) / "head.blend", model, maps, albedo=albedo, subdivisions=sub)
        build_s = time.perf_counter() - t
        for preset in s.blender_presets:
            w = model.expression_weights(preset)
            cycles = _renders(render, info.path, w, scene, s.blender_spp)
            rows[preset] = _preset_row(ctx, scene, maps, albedo, head, person, w, cycles, s.blender_supersample)
    res.figures.update(
        {
            "person": person,
            "size": size,
            "subdivisions": sub,
            "texture size": s.texture_size,
            "Cycles samples per pixel (per lamp)": s.blender_spp,
            "eri3d supersample (box filter)": s.blender_supersample,
            ".blend bytes": info.bytes,
            ".blend vertices": info.vertices,
            "seconds: bake maps": bake_s,
            "seconds: write .blend": build_s,
            "per preset": rows,
        }
    )
    res.plots.append(_plot(rows, person, size, s.blender_spp))
    res.criteria += _criteria(rows, info, len(maps.names), s)
    return res


def _worst(rows: dict, key: str, pick=max) -> float:
    return float(pick(r[key] for r in rows.values()))


def _plot(rows: dict, person: str, size: int, spp: int) -> Plot:
    presets = list(rows)
    series = {
        "eri3d's own render": "PSNR face, eri3d's own render (dB)",
        "same model term by term": "PSNR face, same model term by term (dB)",
        "Cycles' noise alone": "PSNR face, Cycles' noise alone (dB)",
        "with Cycles' shadows": "PSNR face with Cycles' shadows (dB)",
    }
    return Plot(
        name="blender_psnr",
        title=f"Cycles vs eri3d, {person}, {size} px, {spp} spp per lamp",
        ylabel="PSNR over the face (dB, sRGB)",
        groups=presets,
        bars={label: [rows[p][key] for p in presets] for label, key in series.items()},
    )


def _criteria(rows: dict, info, n_maps: int, s) -> list[Criterion | Info]:
    return [
        Criterion(
            f"PSNR over the face, Cycles vs eri3d's own render, worst of {len(rows)} presets (dB)",
            _worst(rows, "PSNR face, eri3d's own render (dB)", min),
            ">=",
            PSNR_TARGET,
            "the issue's target (shadows off in both, same camera, lamps, ambient and weights)",
        ),
        Criterion(
            "crease pixels, same model term by term: RMS difference / Cycles' RMS noise (worst preset)",
            _worst(rows, "crease RMS rel. difference / noise, same model"),
            "<=",
            NOISE_FACTOR,
            "within the noise: 1 is noise alone, plus eri3d's own k x k sub-sample estimate",
        ),
        Criterion(
            "node tree and drivers: median |R_Cycles - R_model| at crease pixel centres (worst preset, channel)",
            _worst(rows, "node-tree ratio at pixel centres: median |R_Cycles - R_model|"),
            "<=",
            NODE_RATIO_TOL,
            "Cycles with the maps / without them is exp(sum_i w_i log R_i) with the shape keys' weights",
        ),
        Info(
            "crease pixels, eri3d's own render: RMS difference / Cycles' RMS noise (worst preset)",
            _worst(rows, "crease RMS rel. difference / noise, eri3d's own render"),
            "adds the two conventions: normals weighted by area (eri3d) or angle (Blender); one product "
            "texture sampled (eri3d) or each map sampled and multiplied (the node tree)",
        ),
        Info(
            "shadows' share of the squared difference to eri3d (worst preset)",
            _worst(rows, "shadows' share of the squared difference"),
            "eri3d renders no shadows; Cycles' shadows and ambient occlusion, reported",
        ),
        Info(
            ".blend size (MB)",
            info.bytes / 1e6,
            f"{info.vertices} vertices, 53 shape keys, {n_maps} maps at {s.texture_size}^2, zstd-compressed",
        ),
        Info(
            "Cycles seconds per render (all lamps, worst preset)",
            _worst(rows, "Cycles seconds per render"),
            f"{s.blender_size}^2 px, {s.blender_spp} spp per lamp, CPU",
        ),
    ]
