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
  one render's noise), once with the maps muted (the node tree's ratio, Cycles(on) /
  Cycles(off), against the model's), and once with Cycles' shadows and ambient occlusion
  (eri3d renders none: their share of the difference is reported, as for Mitsuba).

PSNR is on sRGB-encoded floats (data range 1) over the face: pixels eri3d's mask keeps
(no silhouette) that Cycles covers fully. *Crease pixels*: the preset's wrinkle region
where the composed ratio differs from 1 by at least :data:`~eri3d.validate.checks.CHANGED`.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.ndimage import map_coordinates

from ..core.color import linear_to_srgb
from ..core.metrics import masked_psnr
from ..faces.regions import pixel_region, region_vertices
from ..geometry.mesh import TexturedMesh
from ..io.images import encode_png, read_image
from ..render.scene import Scene, front_camera
from ..texture.wrinklemaps import CANONICAL_AMBIENT, CANONICAL_RIG, bake_wrinkle_maps, compose
from .checks import CHANGED, CheckResult, Context, Criterion

__all__ = ["check_blender", "PSNR_TARGET", "NOISE_FACTOR", "NODE_RATIO_TOL", "model_render"]

PSNR_TARGET = 40.0
"""The issue's target: PSNR (dB, sRGB) of Cycles against eri3d's own render over the face."""
NOISE_FACTOR = 1.5
"""Crease pixels, the same model term by term: RMS of (Cycles - eri3d) / eri3d at most this
times the RMS of Cycles' own noise. A difference that is noise alone gives 1; eri3d's k x k
sub-sample grid is a second, smaller estimate of each pixel's area average."""
NODE_RATIO_TOL = 1e-3
"""Median |R_Cycles - R_model| over the crease pixels, R = render with the maps / without:
the same samples in both Cycles renders (one seed), so their noise mostly cancels; the
limit is :data:`eri3d.validate.checks.REFERENCE_TARGET`'s, the Mitsuba ratio check's."""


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


def _srgb(x):
    return linear_to_srgb(np.clip(x, 0.0, 1.0))


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else float("nan")


def _backend():
    from ..blender import blender_available
    from ..blender.build import write_wrinkle_blend
    from ..blender.cycles import render_blend

    return blender_available, write_wrinkle_blend, render_blend


def check_blender(ctx: Context, *, backend=None) -> CheckResult:
    """Cycles (``bpy``) against eri3d on the wrinkle maps' ``.blend`` (module docstring).
    ``backend``: ``(available, write_wrinkle_blend, render_blend)``, replaceable by a test."""
    from ..blender import INSTALL_HINT
    from ..blender.convert import angle_weighted_normals, head_mesh

    res = CheckResult(
        "blender",
        "Independent renderer: Blender Cycles",
        "I = albedo exp(sum_i w_i log R_i) sum_j I_j c_j max(n.l_j, 0) + ambient: Cycles (.blend, shape keys "
        "driving the maps) = eri3d",
    )
    available, write_blend, render = backend or _backend()
    if not available():
        res.skipped = f"bpy not installed; {INSTALL_HINT}"
        return res
    s = ctx.settings
    model, person, sub, size, k, spp = (
        ctx.model,
        s.person_c,
        s.subdivisions,
        s.blender_size,
        s.blender_supersample,
        s.blender_spp,
    )
    scene = Scene(front_camera(size), lights=CANONICAL_RIG, ambient=CANONICAL_AMBIENT)
    t = time.perf_counter()
    maps = bake_wrinkle_maps(model, person, size=s.texture_size, subdivisions=sub)
    bake_s = time.perf_counter() - t
    head = head_mesh(model, person, subdivisions=sub)
    rows, worst = {}, {"psnr": np.inf, "noise": 0.0, "ratio": 0.0}
    with tempfile.TemporaryDirectory(prefix="eri3d-validate-blender-") as tmp:
        png = Path(tmp) / "albedo.png"
        png.write_bytes(encode_png(ctx.albedo(model.identity_tone(person)), bits=16))
        albedo = read_image(png)  # the .blend's albedo: the same 16-bit PNG
        t = time.perf_counter()
        info = write_blend(Path(tmp) / "head.blend", model, maps, albedo=albedo, subdivisions=sub)
        build_s = time.perf_counter() - t
        for preset in s.blender_presets:
            w = model.expression_weights(preset)
            smooth = model.mesh(person, w, wrinkles=False, subdivisions=sub)
            own = ctx.render(
                smooth.with_texture(albedo * compose(maps, w)[..., None]),
                scene,
                supersample=k,
                passes=("face_id", "bary"),
            )
            pos = head.vertices + np.tensordot(np.array([w.get(n, 0.0) for n in head.names]), head.offsets, 1)
            blender_normals = angle_weighted_normals(pos, head.faces)[head.split]
            like = TexturedMesh(smooth.vertices, smooth.faces, smooth.uv, blender_normals)
            m_on, m_mask = model_render(ctx.renderer, scene, like, albedo, maps, w, k)
            m_off, _ = model_render(ctx.renderer, scene, like, albedo, maps, w, k, with_maps=False)
            c0 = render(info.path, w, scene, samples=spp, seed=0)
            c1 = render(info.path, w, scene, samples=spp, seed=1)
            c_off = render(info.path, w, scene, samples=spp, seed=0, maps=False)
            c_sh = render(info.path, w, scene, samples=spp, seed=0, shadows=True)
            face = own.mask & m_mask & (c0.alpha >= 1.0 - 1e-6) & (m_on > 0).all(-1)
            region = face & pixel_region(region_vertices(model, w, sub), smooth.faces, own.face_id, own.bary)
            r_model = np.divide(m_on, m_off, out=np.ones_like(m_on), where=m_off > 0)
            crease = region & (np.abs(r_model - 1.0) >= CHANGED).any(-1)
            ref = m_on[crease].astype(np.float64)
            rel_noise = _rms((c0.color - c1.color)[crease] / np.sqrt(2.0) / ref)
            d_ratio = np.abs(c0.color[crease] / np.maximum(c_off.color[crease], 1e-30) - r_model[crease])
            mse = {
                n: float(np.mean((_srgb(x)[face] - _srgb(own.color)[face]) ** 2))
                for n, x in (("off", c0.color), ("on", c_sh.color))
            }
            row = {
                "PSNR face, eri3d's own render (dB)": masked_psnr(_srgb(c0.color), _srgb(own.color), face),
                "PSNR face, same model term by term (dB)": masked_psnr(_srgb(c0.color), _srgb(m_on), face),
                "PSNR face, Cycles' noise alone (dB)": masked_psnr(_srgb(c0.color), _srgb(c1.color), face)
                + 10 * np.log10(2),
                "PSNR crease pixels, eri3d's own render (dB)": masked_psnr(_srgb(c0.color), _srgb(own.color), crease),
                "crease pixels": int(crease.sum()),
                "face pixels": int(face.sum()),
                "crease RMS rel. difference / noise, eri3d's own render": _rms((c0.color - own.color)[crease] / ref)
                / rel_noise,
                "crease RMS rel. difference / noise, same model": _rms((c0.color - m_on)[crease] / ref) / rel_noise,
                "crease RMS relative noise of one Cycles render": rel_noise,
                "node-tree ratio: median |R_Cycles - R_model|": float(np.median(d_ratio))
                if d_ratio.size
                else float("nan"),
                "node-tree ratio: p99 |R_Cycles - R_model|": float(np.percentile(d_ratio, 99))
                if d_ratio.size
                else float("nan"),
                "PSNR face with Cycles' shadows (dB)": masked_psnr(_srgb(c_sh.color), _srgb(own.color), face),
                "face pixels darkened > 1% by shadows": float(np.mean((c_sh.color < 0.99 * c0.color).any(-1)[face])),
                "shadows' share of the squared difference": 1.0 - mse["off"] / mse["on"] if mse["on"] > 0 else 0.0,
                "Cycles seconds per render": c0.seconds,
            }
            rows[preset] = row
            worst["psnr"] = min(worst["psnr"], row["PSNR face, eri3d's own render (dB)"])
            worst["noise"] = max(worst["noise"], row["crease RMS rel. difference / noise, same model"])
            worst["ratio"] = max(worst["ratio"], row["node-tree ratio: median |R_Cycles - R_model|"])
    res.figures.update(
        {
            "person": person,
            "size": size,
            "subdivisions": sub,
            "texture size": s.texture_size,
            "Cycles samples per pixel (per lamp)": spp,
            "eri3d supersample (box filter)": k,
            ".blend bytes": info.bytes,
            ".blend vertices": info.vertices,
            "seconds: bake maps": bake_s,
            "seconds: write .blend": build_s,
            "per preset": rows,
        }
    )
    presets = list(rows)
    res.plots.append(
        {
            "name": "blender_psnr",
            "kind": "bars",
            "title": f"Cycles vs eri3d, {person}, {size} px, {spp} spp per lamp",
            "ylabel": "PSNR over the face (dB, sRGB)",
            "groups": presets,
            "bars": {
                "eri3d's own render": [rows[p]["PSNR face, eri3d's own render (dB)"] for p in presets],
                "same model term by term": [rows[p]["PSNR face, same model term by term (dB)"] for p in presets],
                "Cycles' noise alone": [rows[p]["PSNR face, Cycles' noise alone (dB)"] for p in presets],
                "with Cycles' shadows": [rows[p]["PSNR face with Cycles' shadows (dB)"] for p in presets],
            },
        }
    )
    res.criteria += [
        Criterion(
            f"PSNR over the face, Cycles vs eri3d's own render, worst of {len(presets)} presets (dB)",
            worst["psnr"],
            ">=",
            PSNR_TARGET,
            "the issue's target (shadows off in both, same camera, lamps, ambient and weights)",
        ),
        Criterion(
            "crease pixels, same model term by term: RMS difference / Cycles' RMS noise (worst preset)",
            worst["noise"],
            "<=",
            NOISE_FACTOR,
            "within the noise: 1 is noise alone, plus eri3d's own k x k sub-sample estimate",
        ),
        Criterion(
            "node tree and drivers: median |R_Cycles - R_model| over crease pixels (worst preset)",
            worst["ratio"],
            "<=",
            NODE_RATIO_TOL,
            "Cycles with the maps / without them is exp(sum_i w_i log R_i) set by the shape keys",
        ),
        Criterion(
            "shadows' share of the squared difference to eri3d (worst preset)",
            max(rows[p]["shadows' share of the squared difference"] for p in presets),
            "info",
            0.0,
            "eri3d renders no shadows; Cycles' shadows and ambient occlusion, reported",
        ),
        Criterion(
            ".blend size (MB)",
            info.bytes / 1e6,
            "info",
            0.0,
            f"{info.vertices} vertices, 53 shape keys, {len(maps.names)} maps at {s.texture_size}^2, zstd-compressed",
        ),
        Criterion(
            "Cycles seconds per render (all lamps, worst preset)",
            max(rows[p]["Cycles seconds per render"] for p in presets),
            "info",
            0.0,
            f"{size}^2 px, {spp} spp per lamp, CPU",
        ),
    ]
    return res
