"""Figures a person can read: every text at least MIN_TEXT_PX pixels where the figure is
shown (measured: the ink of each drawn label against the same string drawn at that size),
grids of at most four panels across, a colour bar beside every ratio picture, legends clear
of the data, and interval bounds inside the metric's range. No OpenGL: synthetic pictures
at the sizes the commands use."""

import math

import numpy as np
import pytest
from PIL import Image, ImageDraw, ImageFont

from eri3d.io import figures

RNG = np.random.default_rng(0)
FONT = str(figures._font_path())  # DejaVu Sans, the font matplotlib ships


def ink_rows(gray: np.ndarray, level: int = 80) -> int:
    """Rows (pixels) from the top of the ink to its bottom in a grey picture on black."""
    rows = np.flatnonzero((gray > level).any(axis=1))
    return 0 if len(rows) == 0 else int(rows[-1] - rows[0] + 1)


def reference_ink(text: str, px: float) -> int:
    """The ink height of ``text`` drawn by PIL alone at ``px`` pixels (em)."""
    f = ImageFont.truetype(FONT, max(1, math.floor(px)))
    x0, y0, x1, y1 = f.getbbox(text)
    img = Image.new("L", (x1 - x0 + 8, y1 - y0 + 8), 0)
    ImageDraw.Draw(img).text((4 - x0, 4 - y0), text, font=f, fill=255)
    return ink_rows(np.asarray(img))


def assert_labels_readable(fig: figures.Figure, display_width: int = figures.DISPLAY_WIDTH):
    """Every label of ``fig``, shown ``display_width`` px wide (or at its own size when
    narrower), is at least as tall as the same text at MIN_TEXT_PX pixels."""
    scale = figures.display_scale(fig.width, display_width)
    assert fig.text_px * scale >= figures.MIN_TEXT_PX, (fig.text_px, fig.width)
    gray = fig.image.max(axis=2)
    assert fig.labels
    for text, (x0, y0, x1, y1) in fig.labels:
        if not text.strip(" .,-_'"):
            continue
        drawn = ink_rows(gray[max(y0, 0) : y1, max(x0, 0) : x1])
        wanted = reference_ink(text, figures.MIN_TEXT_PX / scale)
        assert drawn >= wanted - 1, (text, drawn, wanted, fig.width)


def face(h=512, w=512, tone=(0.8, 0.6, 0.5)):
    """A display-encoded 'render': a lit ellipse on black."""
    yy, xx = np.mgrid[0:h, 0:w]
    inside = ((yy - h * 0.5) / (h * 0.42)) ** 2 + ((xx - w * 0.5) / (w * 0.3)) ** 2 < 1
    img = np.zeros((h, w, 3), np.float32)
    img[inside] = tone
    return img + RNG.uniform(0, 0.05, img.shape).astype(np.float32) * inside[..., None]


def ratio(h=512, w=512):
    return np.exp(RNG.normal(0, 0.2, (h, w))).astype(np.float32)


@pytest.mark.parametrize("size", [96, 256, 512, 1024])
def test_grid_labels_are_readable_at_every_panel_size(size):
    rows = [
        [figures.Panel(face(size, size), "A"), figures.Panel(face(size, size), "A'")]
        + [figures.Panel(face(size, size), "weight 1-c")]
        + [figures.Panel(ratio(size, size), "ERI A'/A", ratio=True)],
        [figures.Panel(face(size, size), t) for t in ("B", "B_g (warp only)", "B' (with ERI)", "ground truth")],
    ]
    fig = figures.grid(rows, title="smile, lambert shading: erik's expression on diego")
    assert_labels_readable(fig)
    assert fig.image.dtype == np.uint8 and fig.image.shape[2] == 3


def test_colour_bar_is_log_scale_with_one_grey():
    """The bar beside a ratio panel runs from white (ratio 2) to black (1/2) and is mid
    grey where its tick "1" is, as ratio_to_display shows ratio 1."""
    fig = figures.grid([[figures.Panel(ratio(200, 200), "ERI", ratio=True)]])
    ticks = {t: box for t, box in fig.labels}
    assert {"≥2", "1.41", "1", "0.71", "≤0.5"} <= set(ticks)
    x0, y0, x1, y1 = ticks["1"]
    y = (y0 + y1) // 2
    row = fig.image[y, 200 : x0 - 2, 0].astype(int)  # between the panel and the tick label
    assert abs(int(np.median(row[row > 0])) - 128) <= 2
    top, bottom = (ticks["≥2"][1] + ticks["≥2"][3]) // 2, (ticks["≤0.5"][1] + ticks["≤0.5"][3]) // 2
    band = fig.image[top + 1 : bottom, 200 : x0 - 2, 0].astype(int)
    column = band[:, np.argmax(band.max(axis=0) - band.min(axis=0))]  # the bar's middle
    assert column[0] > 245 and column[-1] < 10 and np.all(np.diff(column) <= 0)  # white (2) down to black (1/2)


def test_long_titles_wrap_inside_their_panel():
    fig = figures.grid([[figures.Panel(face(120, 120), "a very long title that cannot fit one line")]])
    assert len(fig.labels) > 1
    assert all(x1 <= 122 for _, (_, _, x1, _) in fig.labels)


def test_inset_sits_in_the_letterbox_when_there_is_room():
    """A wide picture in a square panel: the inset goes below it and covers none of it."""
    wide = np.full((60, 300, 3), 0.5, np.float32)
    inset = np.full((50, 50, 3), 1.0, np.float32)
    fig = figures.grid([[figures.Panel(wide, "wide", inset=inset)]], panel_size=(300, 300))
    strip = max(y1 for _, (_, _, _, y1) in fig.labels)
    panel = fig.image[strip:, :300].max(axis=2)
    rows = np.flatnonzero((np.abs(panel.astype(int) - 128) < 3).all(axis=1))  # the picture's grey rows
    assert len(rows) == 60  # the picture is whole: no inset pixel on it
    assert (panel[rows[-1] + 1 :] > 240).any()  # the white inset is below it


def test_title_strip_height_is_a_multiple_of_16():
    for width in (288, 1536):
        strip = figures.title_strip(width, ("geometry only", "wrinkle maps", "ground truth"), height_multiple=16)
        assert strip.image.shape[0] % 16 == 0 and strip.image.shape[1] == width
        assert_labels_readable(strip)


def test_contact_sheet_labels_are_readable():
    cells = [[face(128, 128) for _ in range(6)] for _ in range(8)]
    fig = figures.table(
        cells,
        col_titles=["A", "A'", "B", "B_g (geometry)", "B' (image ERI)", "B' (truth)"],
        row_titles=[(f"#{k:04d}", "raised eyebrows") for k in range(8)],
        tile=(128, 128),
    )
    assert_labels_readable(fig)


# --- the report's figures -------------------------------------------------------------------------


def case_output(size=512):
    from eri3d.app.demo import Case, CaseOutput

    return CaseOutput(
        Case("smile", "smile"),
        "lambert",
        *(face(size, size) for _ in range(6)),
        ratio(size, size),
        RNG.uniform(0, 1, (size, size)).astype(np.float32),
    )


@pytest.mark.parametrize("size", [256, 512])
def test_report_figures_are_two_rows_of_four_with_readable_labels(size):
    from eri3d.app import report

    fig = report.figure_row(case_output(size), title="smile, lambert shading: erik's expression on diego")
    assert_labels_readable(fig)
    titles = {t for t, _ in fig.labels}
    assert {t for row in report.IMAGE_ROWS for t in row} <= titles
    assert "≥2" in titles  # the ERI's colour bar
    renders = {f"{v}_{k}": face(size, size) for v in ("front", "three_quarter") for k in ("geometry", "eri", "truth")}
    n = 2 * size
    tex = report.texture_figure(
        ratio(n, n), face(n, n), renders, box=(n // 6, n // 2, n // 3, 2 * n // 3), covered=np.ones((n, n), bool)
    )
    assert_labels_readable(tex)
    assert {t for row in report.TEXTURE_ROWS for t in row} <= {t for t, _ in tex.labels}
    assert tex.width < 5 * size  # four panels across (faces cropped), not eight
    strip = np.concatenate([face(size, size)] * 3, axis=1)
    assert_labels_readable(report.wrinkle_figure(strip, title="frown on smile on diego", photo=face(size, size)))


def test_the_uv_eri_is_cropped_to_the_face_chart_with_the_whole_layout_inset():
    from eri3d.app import report
    from eri3d.faces.model import load_face_model
    from eri3d.faces.regions import face_texel_box

    model = load_face_model()
    n = 512
    box = face_texel_box(model, n)
    r0, r1, c0, c1 = box
    assert 0.2 < (r1 - r0) / n < 0.6 and 0.2 < (c1 - c0) / n < 0.6  # the face, not the whole layout
    p, part = model.texel_map(n)
    marks = model.canonical_positions(0)[model.level(0).topology.weld][model.landmark_indices]
    nose_tip = marks[30]  # iBUG 31: the nose tip, mid-face
    d = np.linalg.norm(p - nose_tip, axis=-1)
    d[part < 0] = np.inf
    tr, tc = np.unravel_index(np.argmin(d), d.shape)
    assert r0 <= tr < r1 and c0 <= tc < c1
    eri, tex, inset = report.uv_panels(np.ones((n, n), np.float32), np.zeros((n, n, 3), np.float32), box, part >= 0)
    assert eri.shape[:2] == (r1 - r0, c1 - c0) and inset.shape[:2] == (n, n)
    ring = np.zeros((n, n), bool)
    ring[r0 - 8 : r1 + 8, c0 - 8 : c1 + 8] = True
    ring[r0 + 8 : r1 - 8, c0 + 8 : c1 - 8] = False
    assert (inset[(part < 0) & ~ring] < 40).all()  # uncovered texels dark in the inset
    assert (inset[r0 + 3, c0 + 10 : c1 - 10] == (255, 210, 0)).all()  # the crop outlined


# --- plots ------------------------------------------------------------------------------------------


def assert_plot_readable(fig):
    """Every text of a drawn matplotlib figure at MIN_TEXT_PX at display size, and the
    legend clear of every axes (no data under it)."""
    width = fig.get_figwidth() * fig.dpi
    scale = figures.display_scale(width)
    texts = figures.plot_texts(fig)
    assert texts
    canvas = np.asarray(fig.canvas.buffer_rgba())[..., :3].min(axis=2)
    for t, px in texts:
        assert px * scale >= figures.MIN_TEXT_PX - 1e-6, (t.get_text(), px, width)
        text = t.get_text()
        if "\n" in text or t.get_rotation() != 0 or "$" in text:
            continue  # the ink of one upright line of plain text is measured
        b = t.get_window_extent()  # dark text on white: its ink, as the grids' labels
        y0, y1 = int(canvas.shape[0] - b.y1), int(math.ceil(canvas.shape[0] - b.y0))
        crop = 255 - canvas[max(y0, 0) : y1, max(int(b.x0), 0) : int(math.ceil(b.x1))]
        assert ink_rows(crop) >= reference_ink(text, figures.MIN_TEXT_PX / scale) - 2, text
    legends = fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert legends
    for legend in legends:
        lb = legend.get_window_extent()
        for ax in fig.axes:
            assert not lb.overlaps(ax.get_window_extent()), "a legend covers an axes"


def test_gain_plot_is_readable_and_its_legend_covers_no_bar():
    from eri3d.app.demo import CASES, DemoResult, DemoSettings
    from eri3d.app.report import gain_figure
    from eri3d.validate.scoring import CaseScores

    result = DemoResult(DemoSettings())
    for c in CASES:
        out = case_output(64)
        out.case, out.shading = c, "lambert"
        out.scores = [CaseScores(c.name, "lambert", "expression", 100, 30.0, 33.0, 0.9, 0.95)]
        result.image.append(out)
    assert_plot_readable(gain_figure(result))


def test_validation_plots_are_readable_and_their_legends_cover_no_data():
    from eri3d.validate.checks import Plot
    from eri3d.validate.report import plot_figure

    lines = {
        "name": "eq8",
        "title": "Eq. 8: error against shape difference",
        "xlabel": "shape",
        "ylabel": "error",
        "x": [0, 1, 2, 3],
        "lines": {
            "image ERI": [0.1, 0.2, 0.3, 0.4],
            "texture ERI": [0.05, 0.1, 0.2, 0.3],
            "image geometry only": [0.3, 0.3, 0.3, 0.3],
        },
        "annotate": ["a", "b", "c", "d"],
    }
    bars = {
        "name": "pbr",
        "kind": "bars",
        "title": "PBR vs Eq. 5",
        "ylabel": "departure",
        "logy": True,
        "groups": ["smile", "frown"],
        "bars": {f"method {k}": [0.01 * (k + 1), 0.02] for k in range(6)},
    }
    for spec in (lines, bars):
        assert_plot_readable(plot_figure(Plot(**{k: v for k, v in spec.items() if k != "kind"})))


def dataset_rows(n_per_label):
    rows = []
    for label, n in n_per_label.items():
        for k in range(n):
            for region in ("face", "wrinkles"):
                ssim_g = 0.995 + 0.004 * RNG.uniform()
                rows.append(
                    {
                        "index": len(rows),
                        "label": label,
                        "shading": "lambert",
                        "region": region,
                        "pixels": 500,
                        "psnr_geometric": 30 + RNG.normal(),
                        "ssim_geometric": ssim_g,
                        "psnr_image_eri": 33 + 3 * RNG.normal(),
                        "ssim_image_eri": min(1.0, ssim_g + 0.004 * k),
                    }
                )
    return rows


def test_dataset_intervals_stay_inside_the_metric_range():
    """Two samples of SSIM near 1 give a Student-t half-width of about 12.7 standard
    deviations: clipped at 1 (and the gains at the range of a difference)."""
    from eri3d.dataset.score import mean_ci, metric_range, summarize

    m, lo, hi, n = mean_ci([0.999, 0.99], bounds=metric_range("ssim"))
    assert n == 2 and lo < m < hi == 1.0
    assert mean_ci([0.999, 0.99])[2] > 1.0  # unclipped, the interval would pass 1
    summary = summarize(dataset_rows({"smile": 2, "frown": 1, "sad": 5}), ["geometric", "image_eri"])
    for e in summary:
        for key, triple in e.items():
            if isinstance(triple, tuple) and math.isfinite(triple[1]):
                metric, gain = key.split("_")[0], "_gain_" in key
                low, high = metric_range(metric, gain)
                assert low <= triple[1] <= triple[0] <= triple[2] <= high, (e["label"], key, triple)


def test_dataset_plot_is_readable_and_its_legend_covers_no_data():
    from eri3d.dataset.score import plot_figure, summarize

    methods = ["geometric", "image_eri"]
    assert_plot_readable(plot_figure(summarize(dataset_rows({"smile": 2, "frown": 1, "sad": 5}), methods), methods))


def test_clipped_intervals_are_printed_as_bounds():
    from eri3d.dataset.score import format_cell

    assert format_cell((0.99, 0.98, 1.0), 4) == "0.9900 ± 0.0100"
    assert format_cell((0.995, 0.97, 1.0), 4) == "0.9950 [0.9700, 1.0000]"
