"""The demo's report: figures (PNG), plots, score tables (CSV, JSON) and one self-contained
``index.html`` that works offline from the file system, with an interactive 3D viewer (and
the wrinkle-map slider page beside it).

Figures (:mod:`eri3d.io.figures`: titled panels, text sized for an 830-px column):

* image space, one per case and shading, two rows of four cropped to the faces:
  ``A | A' | weight 1-c | ERI`` over ``B | B_g (warp only) | B' (with ERI) | ground truth``;
* texture space, one per case: the detail ERI and B's new albedo in UV, cropped to the
  face's chart with the whole layout as an inset, beside the front and 3/4 renders of
  geometry only, with the ERI and the ground truth.

ERI panels use :func:`eri3d.core.ratio.ratio_to_display` (ratio 1 = mid grey, log scale,
2 and above white, 1/2 and below black) with a colour bar of that scale; the weight panel
shows Section 4's ``1 - c``.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from ..core.ratio import ratio_to_display
from ..io import figures
from ..io.images import encode_png
from ..io.outputs import OutputFolder
from .demo import CaseOutput, DemoResult, DemoSettings, scores_table, texture_rows
from .viewer import viewer_head_html, viewer_snippet_html

IMAGE_ROWS = (("A", "A'", "weight 1-c", "ERI A'/A"), ("B", "B_g (warp only)", "B' (with ERI)", "ground truth"))
"""The image-space figure's panel titles, two rows of four."""
TEXTURE_ROWS = (
    ("detail ERI (UV, face)", "front: geometry only", "front: with ERI", "front: ground truth"),
    ("B's albedo × ERI (UV)", "3/4: geometry only", "3/4: with ERI", "3/4: ground truth"),
)
"""The texture-space figure's panel titles, two rows of four."""
EMBED_MAX_WIDTH = 1368
"""Figures wider than this (pixels: the page's widest column) are embedded in the page scaled
down to it; their PNG files keep the full size."""
JPEG_QUALITY = 85


def _drawn(*images: np.ndarray, level: float = 0.02) -> list[np.ndarray]:
    """Masks of what is drawn in renders on black (any channel above ``level``)."""
    return [np.asarray(im).reshape(im.shape[0], im.shape[1], -1).max(axis=2) > level for im in images]


def _face_crop(images: Sequence[np.ndarray]) -> tuple[int, int, int, int]:
    """One crop box for renders of the same camera: around every drawn pixel of them."""
    return figures.crop_box(_drawn(*images), margin=0.03)


def figure_row(out: CaseOutput, *, title: str | None = None) -> figures.Figure:
    """The image-space figure of one case and shading: A, A', Section 4's weight
    and the ERI over B, B_g, B' and the truth, all cropped to the faces."""
    box = _face_crop([out.a, out.a_prime, out.b, out.truth])
    c = lambda im: figures.crop(im, box)  # noqa: E731
    images = (
        (out.a, out.a_prime, np.clip(out.weight, 0, 1), ratio_to_display(out.ratio)),
        (out.b, out.b_geometric, out.b_eri, out.truth),
    )
    rows = [
        [figures.Panel(c(im), t, ratio=(t == "ERI A'/A")) for im, t in zip(ims, titles)]
        for ims, titles in zip(images, IMAGE_ROWS)
    ]
    return figures.grid(rows, title=title)


def uv_panels(eri: np.ndarray, albedo: np.ndarray, box: tuple[int, int, int, int], covered=None) -> tuple:
    """(ERI panel picture, albedo panel picture, inset): ``eri`` (N, N[, 3]) ratio and
    ``albedo`` (N, N, 3) display-encoded, cropped to ``box`` (the face's chart); the inset
    is the whole ERI layout, texels no chart ``covered`` (bool (N, N)) dark, with the box
    outlined."""
    shown = ratio_to_display(eri)
    n = shown.shape[0]
    whole = shown if covered is None else np.where(covered.reshape(covered.shape + (1,) * (shown.ndim - 2)), shown, 0.1)
    inset = figures.outline(whole, box, width=max(2, n // 100))
    return figures.crop(shown, box), figures.crop(albedo, box), inset


VIEW_TITLES = {"front": "front", "three_quarter": "3/4"}
KIND_TITLES = {"geometry": "geometry only", "eri": "with ERI", "truth": "ground truth"}


def ratio_box(ratio: np.ndarray, valid=None, *, level: float = 0.01) -> tuple[int, int, int, int]:
    """A crop box for a ratio picture of an unknown UV layout: around the texels whose ratio
    departs from 1 by more than ``level`` (log), widened by a tenth."""
    r = np.asarray(ratio, np.float64)
    changed = np.abs(np.log(np.clip(r, 1e-6, None))).reshape(r.shape[0], r.shape[1], -1).max(axis=2) > level
    if valid is not None:
        changed &= valid
    return figures.crop_box([changed], margin=0.1)


def texture_figure(
    eri: np.ndarray,
    texture: np.ndarray,
    renders: dict[str, np.ndarray],
    *,
    box: tuple[int, int, int, int] | None = None,
    covered=None,
    title: str | None = None,
    eri_title: str = TEXTURE_ROWS[0][0],
    texture_title: str = TEXTURE_ROWS[1][0],
    kind_titles: dict[str, str] = KIND_TITLES,
) -> figures.Figure:
    """The texture-space figure: the ERI (N, N[, 3]) and the new texture (N, N, 3,
    display-encoded) in UV, cropped to ``box`` (default the face's chart of the built-in
    model's layout) with the whole layout (texels ``covered``) as an inset; beside them, one
    row per view, the ``renders`` (display-encoded, keyed ``"{view}_{kind}"``: views
    ``front`` and ``three_quarter``, kinds ``geometry``, ``eri``, ``truth``, those present),
    cropped to the face."""
    if box is None:
        from ..faces.model import load_face_model
        from ..faces.regions import face_texel_box

        model = load_face_model()
        box, covered = face_texel_box(model, eri.shape[0]), model.texel_map(eri.shape[0])[1] >= 0
    views = [v for v in VIEW_TITLES if any(k.startswith(v + "_") for k in renders)]
    kinds = [k for k in kind_titles if f"{views[0]}_{k}" in renders]
    rbox = _face_crop([renders[f"{v}_{k}"] for v in views for k in kinds])
    uv_eri, uv_tex, inset = uv_panels(eri, texture, box, covered)
    first = [figures.Panel(uv_eri, eri_title, ratio=True, inset=inset), figures.Panel(uv_tex, texture_title)]
    rows = [
        [first[i] if i < 2 else None]
        + [figures.Panel(figures.crop(renders[f"{v}_{k}"], rbox), f"{VIEW_TITLES[v]}: {kind_titles[k]}") for k in kinds]
        for i, v in enumerate(views)
    ]
    if len(views) == 1:
        rows.append([first[1]])
    size = (rbox[3] - rbox[2], rbox[1] - rbox[0])
    return figures.grid(rows, title=title, panel_size=size)


WRINKLE_TITLES = ("geometry only", "wrinkle maps", "wrinkled mesh")


def wrinkle_figure(picture: np.ndarray, *, title: str | None = None, photo: np.ndarray | None = None) -> figures.Figure:
    """A wrinkle-map picture (one row: geometry only | wrinkle maps | wrinkled mesh,
    square panels) titled and cropped to the face; ``photo`` (display-encoded) first when given."""
    w = picture.shape[1] // 3
    tiles = [picture[:, k * w : (k + 1) * w] for k in range(3)]
    box = _face_crop(tiles)
    panels = [figures.Panel(figures.crop(t, box), name) for t, name in zip(tiles, WRINKLE_TITLES)]
    if photo is not None:
        panels.insert(0, figures.Panel(photo, "the photo (68 points)"))
    size = (box[3] - box[2], box[1] - box[0])
    return figures.grid([panels], title=title, panel_size=size)


def _name(case: str) -> str:
    return case.replace("_", " ")


def _square(picture: np.ndarray) -> np.ndarray:
    """The centre square of a picture wider than tall."""
    h, w = picture.shape[:2]
    x = max((w - h) // 2, 0)
    return picture[:, x : x + min(h, w)]


def figure_name(out: CaseOutput) -> str:
    return f"{out.case.name}_{out.shading}.png"


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def markdown_table(rows: list[dict], region: str = "expression") -> str:
    """The image-space scores of one region as a Markdown table (README, terminal)."""
    lines = [
        "| case | shading | PSNR B_g (dB) | PSNR ERI (dB) | SSIM B_g | SSIM ERI |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        if r["region"] == region:
            lines.append(
                f"| {r['case']} | {r['shading']} | {r['psnr_geometric']:.2f} | {r['psnr_eri']:.2f} "
                f"| {r['ssim_geometric']:.4f} | {r['ssim_eri']:.4f} |"
            )
    return "\n".join(lines)


def headline(result: DemoResult) -> list[dict]:
    """Per case, in the expression's region, Lambert, front view: PSNR / SSIM of geometry
    only (image-space warp B_g), the image-space ERI, and the texture-space detail ERI (b)
    with its own geometry-only baseline."""
    out = []
    img = {
        r["case"]: r for r in scores_table(result.image) if r["shading"] == "lambert" and r["region"] == "expression"
    }
    tex = {
        r["case"]: r
        for r in texture_rows(result)
        if r["method"] == "shaded (b)" and r["view"] == "front" and r["region"] == "expression"
    }
    for case in result.settings.cases:
        i, t = img.get(case.name), tex.get(case.name)
        if i is None:
            continue
        row = {"case": case.name, "image: warp only": i["psnr_geometric"], "image: ERI": i["psnr_eri"]}
        if t is not None:
            row.update({"texture: geometry only": t["psnr_geometric"], "texture: ERI": t["psnr_eri"]})
        row.update({"SSIM image: warp only": i["ssim_geometric"], "SSIM image: ERI": i["ssim_eri"]})
        if t is not None:
            row.update({"SSIM texture: geometry only": t["ssim_geometric"], "SSIM texture: ERI": t["ssim_eri"]})
        out.append(row)
    return out


def markdown_headline(rows: list[dict]) -> str:
    """:func:`headline` as Markdown, the best PSNR and SSIM of each row in bold."""
    if not rows:
        return ""
    keys = [k for k in rows[0] if k != "case"]
    lines = [
        "| case | "
        + " | ".join(k.replace("SSIM ", "SSIM, ") + ("" if k.startswith("SSIM") else " (dB)") for k in keys)
        + " |",
        "|---|" + "---:|" * len(keys),
    ]
    for r in rows:
        cells = []
        for k in keys:
            group = [c for c in keys if c.startswith("SSIM") == k.startswith("SSIM")]
            best = max(r[c] for c in group)
            fmt = f"{r[k]:.4f}" if k.startswith("SSIM") else f"{r[k]:.2f}"
            cells.append(f"**{fmt}**" if r[k] == best else fmt)
        lines.append(f"| {r['case']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _html_table(rows: list[dict], *, best_groups: Sequence[Sequence[str]] = (), caption: str = "") -> str:
    if not rows:
        return ""
    keys = list(rows[0])
    head = "".join(f"<th>{html.escape(k)}</th>" for k in keys)
    body = []
    for r in rows:
        best = {
            k
            for g in best_groups
            for k in g
            if isinstance(r.get(k), float) and r[k] == max(r[c] for c in g if isinstance(r.get(c), float))
        }
        cells = []
        for k in keys:
            v = r[k]
            text = f"{v:.4f}" if isinstance(v, float) and abs(v) < 2 else f"{v:.2f}" if isinstance(v, float) else v
            text = html.escape(str(text))
            cells.append(f'<td class="best">{text}</td>' if k in best else f"<td>{text}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    cap = f"<caption>{caption}</caption>" if caption else ""
    return f"<table>{cap}<tr>{head}</tr>{''.join(body)}</table>"


def gain_plot(result: DemoResult) -> bytes:
    """:func:`gain_figure` as PNG bytes."""
    return figures.plot_png(gain_figure(result))


def gain_figure(result: DemoResult):
    """A drawn matplotlib figure, a bar chart: PSNR gain (dB) over geometry alone in each expression's region, per
    method (image space Lambert / PBR, texture space (a) and (b) front); the legend below
    the axes, clear of the bars."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    methods = {}
    for r in scores_table(result.image):
        if r["region"] == "expression":
            methods.setdefault(f"image space, {r['shading']}", {})[r["case"]] = r["psnr_eri"] - r["psnr_geometric"]
    for r in texture_rows(result):
        if r["region"] == "expression" and r["view"] in ("front", "texture"):
            label = f"texture space, {r['method']}, {r['view']}"
            methods.setdefault(label, {})[r["case"]] = r["psnr_eri"] - r["psnr_geometric"]
    cases = [c.name for c in result.settings.cases]
    width_px, dpi = 1000, 100
    with matplotlib.rc_context(figures.plot_rc(width_px, dpi)):
        fig = Figure(figsize=(width_px / dpi, 5.2), dpi=dpi, layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        width = 0.8 / max(len(methods), 1)
        for k, (label, gains) in enumerate(methods.items()):
            x = np.arange(len(cases)) + (k - (len(methods) - 1) / 2) * width
            ax.bar(x, [gains.get(c, np.nan) for c in cases], width, label=label)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(np.arange(len(cases)), [_name(c) for c in cases])
        ax.set_ylabel("PSNR gain over geometry only (dB)")
        ax.set_title("What the ERI adds, in each expression's wrinkle region")
        ax.grid(axis="y", alpha=0.3)
        fig.legend(loc="outside lower center", ncol=2, frameon=False)
        fig.canvas.draw()  # makes every tick label at the sizes above
    return fig


def _img(name: str, data: bytes, alt: str, *, jpeg: bool = True) -> str:
    """An embedded picture linking to its PNG file. Figures are embedded as JPEG (quality
    :data:`JPEG_QUALITY`) to keep the page light; the linked PNG files are exact."""
    kind = "png"
    if jpeg:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if img.shape[1] > EMBED_MAX_WIDTH:
            h = round(img.shape[0] * EMBED_MAX_WIDTH / img.shape[1])
            img = cv2.resize(img, (EMBED_MAX_WIDTH, h), interpolation=cv2.INTER_AREA)
        data, kind = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])[1].tobytes(), "jpeg"
    b64 = base64.b64encode(data).decode("ascii")
    return f'<a href="{name}"><img src="data:image/{kind};base64,{b64}" alt="{html.escape(alt)}"></a>'


_CSS = """body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1400px;padding:0 1em;
background:#fafafa;color:#222} img{max-width:100%} table{border-collapse:collapse;margin:.5em 0 1.5em}
caption{text-align:left;color:#555;padding:.3em 0} td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}
th{background:#eee} td:first-child{text-align:left}
td.best{font-weight:bold;background:#e3f4e3} figure{margin:1.2em 0} .note{color:#555;max-width:60em}"""


def _validation_html(results, pngs: dict[str, bytes]) -> str:
    """The validation summary: one row per criterion, and its plots (error against shape and
    pose difference, light direction, PBR, shadows, Mitsuba's sample count)."""
    from ..validate.report import summary

    rows = []
    for r in results:
        if r.skipped is not None:
            rows.append(
                {
                    "check": r.title,
                    "equation": r.equation,
                    "measured": "skipped",
                    "value": "",
                    "expected": "",
                    "status": r.skipped,
                }
            )
            continue
        for i, c in enumerate(r.criteria):
            rows.append(
                {
                    "check": r.title if i == 0 else "",
                    "equation": r.equation if i == 0 else "",
                    "measured": c.what,
                    "value": f"{c.measured:.3g}",
                    "expected": "(reported)" if c.passed is None else f"{c.op} {c.limit:.3g}",
                    "status": {True: "pass", False: "FAIL", None: "info"}[c.passed],
                }
            )
    plots = "".join(
        f"<figure>{_img(name, pngs[name], name, jpeg=False)}</figure>"
        for name in sorted(pngs)
        if name.startswith("validate_")
    )
    return (
        "<h2>Validation: the paper's equations against renders</h2>"
        f"<p class='note'><code>eri3d validate --quick</code>: {html.escape(summary(results))}. Each tolerance "
        "is stated with its reason in <code>eri3d validate</code>'s own output and JSON; "
        "<code>eri3d validate</code> without <code>--quick</code> runs the full sweeps.</p>" + _html_table(rows) + plots
    )


def _wrinkles_html(section, pngs: dict[str, bytes]) -> str:
    """Beyond the paper: B's per-blendshape wrinkle maps composed per case, and a photo driving them."""
    fig = f"wrinkle_maps_{section.case}.png"
    front = section.picture_rows[0]
    parts = [
        "<h2>Beyond the paper: wrinkle maps for engines, driven by a photo</h2>"
        f"<p class='note'>The detail ERI of every blendshape of {html.escape(section.identity)} that creases, baked "
        "at weight 1 under a fixed 3-light rig, composed at any weights as R(w) = exp(&Sigma; w<sub>i</sub> log "
        "R<sub>i</sub>) and multiplied into the albedo of the smooth blendshape mesh (<code>eri3d wrinklemaps</code> "
        "exports them for engines, <code>eri3d animate</code> plays a track). Shading PSNR (dB) in texture space, "
        "in the wrinkle regions the weights drive, against the wrinkled mesh at the same weights."
        + (
            " <a href='wrinklemaps.html'>The slider viewer</a> (the maps and the base mesh's 52 morph targets, "
            "exported as <code>eri3d wrinklemaps</code> does, in three.js: each slider drives a morph target and "
            "its wrinkle map together)."
            if section.viewer_html
            else ""
        )
        + "</p>",
        _html_table(section.rows, best_groups=[["PSNR geometry only (dB)", "PSNR wrinkle maps (dB)"]]),
        f"<figure>{_img(fig, pngs[fig], fig)}<figcaption>{html.escape(section.case)}: geometry only | wrinkle "
        f"maps | wrinkled mesh; front view, wrinkle region PSNR {front['psnr_geometry_region']:.2f} dB &rarr; "
        f"{front['psnr_maps_region']:.2f} dB (sRGB renders)</figcaption></figure>",
    ]
    if section.photo is None:
        parts.append(f"<p class='note'>Driven by a photo: skipped ({html.escape(section.photo_skipped or '')}).</p>")
        return "".join(parts)
    ph = section.photo
    top = sorted(ph["weights"].items(), key=lambda kv: -kv[1])[:8]
    row = ph["rows"][0]
    parts.append(
        "<h3>Driven by a photo</h3><p class='note'><code>eri3d animate --from-photo PHOTO --target "
        f"{html.escape(section.identity)}</code>: MediaPipe's FaceLandmarker reads the photo's 52 blendshape "
        "scores (here <code>skimage.data.astronaut()</code>, public domain); the default driver, a linear "
        "calibration fitted on renders of the built-in faces (<code>eri3d.faces.driver</code>), turns them into "
        "the model's weights, which drive the morphs and the wrinkle maps. Weights: "
        + ", ".join(f"{html.escape(n)} {w:.2f}" for n, w in top)
        + f". The wrinkled mesh at those weights scores {row['psnr_geometry_region']:.2f} dB (geometry only) "
        f"&rarr; {row['psnr_maps_region']:.2f} dB (wrinkle maps) in the wrinkle region; there is no ground "
        "truth for the photo itself.</p>"
    )
    for name, caption in (
        ("photo_detection.png", "the photo with the 68 points detected"),
        ("photo_wrinkle_maps.png", "its expression on B: geometry only | wrinkle maps | wrinkled mesh"),
    ):
        parts.append(f"<figure>{_img(name, pngs[name], name)}<figcaption>{caption}</figcaption></figure>")
    return "".join(parts)


def _page(result: DemoResult, pngs: dict[str, bytes]) -> str:
    s: DemoSettings = result.settings
    head_rows = headline(result)
    groups = (
        [
            [k for k in head_rows[0] if k != "case" and not k.startswith("SSIM")],
            [k for k in head_rows[0] if k.startswith("SSIM")],
        ]
        if head_rows
        else []
    )
    parts = [
        f"""<h1>Expression ratio images, in images and in texture space</h1>
<p class="note">An <b>expression ratio image</b> (ERI) is the per-point ratio R = A'/A of a face's shading
with and without an expression (Liu, Shan, Zhang, SIGGRAPH 2001, Eq. 4). Under Lambertian light it does not
depend on the skin's reflectance, so multiplying it onto another face B carries the creases a geometric warp
alone misses (Eq. 10). Here person A
({html.escape(s.identity_a)}) and person B ({html.escape(s.identity_b)}) are rendered, so every result is scored against
B's true expression. {s.size}&times;{s.size} px renders, {s.texture_size}&times;{s.texture_size} textures, subdivision
level {s.subdivisions}.</p>
<h2>Headline: PSNR (dB) and SSIM in each expression's wrinkle region</h2>
<p class="note">Exact Lambert shading, front view. <i>image</i>: the paper's Steps 1-5 (warp only = B<sub>g</sub>).
<i>texture</i>: the detail ERI baked in UV and multiplied into B's albedo (use (b)), rendered on B's smooth expression
(geometry only = the same without the ERI). Best per row in bold.</p>
{_html_table(head_rows, best_groups=groups)}
{_img("gain.png", pngs["gain.png"], "PSNR gain per expression", jpeg=False)}"""
    ]
    if result.viewer:
        parts.append(
            "<h2>B' in 3D</h2>"
            + viewer_snippet_html(result.viewer, viewer_id="viewer-b-prime", title=f"{s.viewer_case}: {s.identity_b}")
        )
    if result.validation:
        parts.append(_validation_html(result.validation, pngs))
    if result.relighting:
        rows = [
            {
                "case": r["case"],
                "lights changed": r["view"],
                "method": r["method"],
                "PSNR geometry only (dB)": r["psnr_geometric"],
                "PSNR with ERI (dB)": r["psnr_eri"],
                "SSIM geometry only": r["ssim_geometric"],
                "SSIM with ERI": r["ssim_eri"],
            }
            for r in result.relighting
            if r["region"] == "expression"
        ]
        parts.append(
            "<h2>The paper's lighting limitation (Section 7) and its 3D fix</h2>"
            "<p class='note'>A and A' lit by L1, B and its truth by L2 (key light turned 40&deg;, or warm key "
            "and cool fill). An ERI from L1 is wrong under L2; in texture space it can be baked again under "
            "L2. Wrinkle region.</p>"
            + _html_table(rows, best_groups=[["PSNR geometry only (dB)", "PSNR with ERI (dB)"]])
        )
    if result.wrinkles is not None:
        parts.append(_wrinkles_html(result.wrinkles, pngs))
    parts.append("<h2>Image space (the paper's Steps 1-5)</h2>")
    for o in result.image:
        name = figure_name(o)
        parts.append(
            f"<figure>{_img(name, pngs[name], name)}<figcaption>{html.escape(o.case.name)} &mdash; "
            f'{o.shading} shading (<a href="{name}">{name}</a>)</figcaption></figure>'
        )
    if result.texture:
        parts.append("<h2>Texture space (the paper's Section 6)</h2>")
        for case in result.texture:
            name = f"{case}_texture.png"
            parts.append(
                f"<figure>{_img(name, pngs[name], name)}<figcaption>{html.escape(case)} &mdash; "
                f'texture space, use (b) (<a href="{name}">{name}</a>)</figcaption></figure>'
            )
    parts.append(
        "<h2>All scores</h2><p class='note'>Also in <a href='scores.csv'>scores.csv</a>, "
        "<a href='texture_scores.csv'>texture_scores.csv</a> and <a href='scores.json'>scores.json</a>. "
        "PSNR in dB, SSIM unitless; display-encoded images in [0, 1].</p>"
    )
    parts.append(
        _html_table(
            scores_table(result.image),
            best_groups=[["psnr_geometric", "psnr_eri"], ["ssim_geometric", "ssim_eri"]],
            caption="image space",
        )
    )
    parts.append(
        _html_table(
            texture_rows(result),
            best_groups=[["psnr_geometric", "psnr_eri"], ["ssim_geometric", "ssim_eri"]],
            caption="texture space",
        )
    )
    viewer_head = viewer_head_html() if result.viewer else ""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        "<title>eri3d demo: expression ratio images</title>"
        f"<style>{_CSS}</style>{viewer_head}</head><body>\n" + "\n".join(parts) + "\n</body></html>\n"
    )


def write_report(result: DemoResult, folder: OutputFolder) -> Path:
    """Stage every figure, the plots, the score tables, ``index.html`` and the wrinkle-map
    page in ``folder``; returns the HTML path. The pages embed their 3D models and three.js
    (with its licence), so no copy of them is written beside."""
    s = result.settings
    pngs = {}
    for o in result.image:
        title = f"{_name(o.case.name)}, {o.shading} shading: {s.identity_a}'s expression on {s.identity_b}, image space"
        pngs[figure_name(o)] = encode_png(figure_row(o, title=title).image)
    if result.texture:
        from ..faces.model import load_face_model
        from ..faces.regions import face_texel_box

        model = load_face_model()
    for case, tc in result.texture.items():
        title = f"{_name(case)}: {s.identity_a}'s detail ERI on {s.identity_b}, texture space (use b)"
        n = tc.eri.shape[0]
        box, covered = face_texel_box(model, n), model.texel_map(n)[1] >= 0
        fig = texture_figure(tc.eri, tc.images["albedo_b_prime"], tc.images, box=box, covered=covered, title=title)
        pngs[f"{case}_texture.png"] = encode_png(fig.image)
    pngs["gain.png"] = gain_plot(result)
    if result.wrinkles is not None:
        w = result.wrinkles
        title = f"{_name(w.case)} on {w.identity}: composed wrinkle maps against the wrinkled mesh"
        pngs[f"wrinkle_maps_{w.case}.png"] = encode_png(wrinkle_figure(w.picture, title=title).image)
        if w.photo is not None:
            det = figures.grid([[figures.Panel(w.photo["detection"], "the 68 points detected")]])
            pngs["photo_detection.png"] = encode_png(det.image)
            title = f"the astronaut photo's expression on {w.identity}"
            pngs["photo_wrinkle_maps.png"] = encode_png(
                wrinkle_figure(w.photo["picture"], title=title, photo=_square(w.photo["detection"])).image
            )
    if result.validation:
        from ..validate.report import plot_png

        for r in result.validation:
            for spec in r.plots:
                pngs[f"validate_{spec.name}.png"] = plot_png(spec)
    for name, data in pngs.items():
        folder.write_bytes(name, data)
    rows = scores_table(result.image)
    folder.write_text("scores.csv", _csv(rows))
    trows = texture_rows(result)
    if trows:
        folder.write_text("texture_scores.csv", _csv(trows))
    doc = {"image_space": rows, "texture_space": trows, "relighting": result.relighting, "headline": headline(result)}
    if result.wrinkles is not None:
        w = result.wrinkles
        if w.viewer_html:
            folder.write_text("wrinklemaps.html", w.viewer_html)
        doc["wrinkle_maps"] = {
            "identity": w.identity,
            "composition": w.rows,
            "renders": {"case": w.case, "rows": w.picture_rows},
            "photo": None if w.photo is None else {"weights": w.photo["weights"], "rows": w.photo["rows"]},
            "photo_skipped": w.photo_skipped,
        }
    if result.validation:
        from ..validate.report import results_json

        doc["validation"] = json.loads(results_json(result.validation))
    folder.write_text("scores.json", json.dumps(doc, indent=2) + "\n")
    return folder.write_text("index.html", _page(result, pngs))
