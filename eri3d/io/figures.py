"""Figures for people: pictures in a grid, each with a title, a log-scale colour bar beside
every ratio picture, and text drawn at a size that stays readable where the figure is shown.

Sizes. A figure is shown at most :data:`DISPLAY_WIDTH` pixels wide in the narrowest place
it goes at full width (a README column on GitHub; the report's column is wider), so its
text is drawn at ``TEXT_PX * max(1, width / DISPLAY_WIDTH)`` pixels (DejaVu Sans, the font
matplotlib ships): at display size every label is at least :data:`TEXT_PX` pixels, and at
least :data:`MIN_TEXT_PX` even when the figure is shown a little narrower.
:func:`display_scale` is the factor the figure is shrunk by there;
:func:`plot_font_pt` gives matplotlib font sizes by the same rule.

Pictures are display-encoded (sRGB) float in [0, 1] or uint8, ``(H, W)`` or ``(H, W, 3)``;
figures come back as uint8 RGB. Ratio pictures are :func:`eri3d.core.ratio.ratio_to_display`'s
(ratio 1 mid grey, log scale, ``max_ratio`` white, ``1 / max_ratio`` black); their colour
bar spans the same mapping.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = [
    "DISPLAY_WIDTH",
    "MIN_TEXT_PX",
    "TEXT_PX",
    "Panel",
    "Figure",
    "grid",
    "table",
    "title_strip",
    "text_px",
    "display_scale",
    "plot_font_pt",
    "font",
    "crop_box",
    "crop",
    "fit",
    "outline",
    "plot_rc",
    "plot_png",
    "plot_texts",
]

DISPLAY_WIDTH = 830
"""Pixels: the narrowest width a figure is shown at in full (GitHub's README column)."""
TEXT_PX = 13
"""Pixels: the font size (em) of a figure's text at :data:`DISPLAY_WIDTH`."""
MIN_TEXT_PX = 11
"""Pixels: the least font size at display size any figure's text may have."""
BACKGROUND = (0, 0, 0)
INK = (236, 236, 236)


@lru_cache(maxsize=1)
def _font_path() -> Path:
    import matplotlib

    return Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"


@lru_cache(maxsize=32)
def font(px: int):
    """DejaVu Sans (matplotlib's font) at ``px`` pixels (em), as a PIL font."""
    from PIL import ImageFont

    return ImageFont.truetype(str(_font_path()), int(px))


def display_scale(width: int, display_width: int = DISPLAY_WIDTH) -> float:
    """How much a figure ``width`` pixels wide is shrunk where it is shown (at most 1)."""
    return min(1.0, display_width / max(int(width), 1))


def text_px(width: int) -> int:
    """Font size (em, pixels) for a figure ``width`` pixels wide: :data:`TEXT_PX` at display size."""
    return math.ceil(TEXT_PX / display_scale(width))


def plot_font_pt(width_px: int, dpi: float, *, px: float = TEXT_PX) -> float:
    """Matplotlib font size (points) for a plot ``width_px`` wide at ``dpi``, so that its
    text is ``px`` pixels at display size (``points = pixels * 72 / dpi``)."""
    return px / display_scale(width_px) * 72.0 / dpi


def _uint8(image) -> np.ndarray:
    a = np.asarray(image)
    if a.dtype != np.uint8:
        a = np.asarray(a, np.float32)
        if not np.all(np.isfinite(a)):
            raise InputError("figure panel: image contains NaN or Inf")
        a = np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] != 3:
        raise InputError(f"figure panel: expected an (H, W) or (H, W, 3) picture, got shape {a.shape}")
    return a


def crop_box(masks: Sequence[np.ndarray], *, margin: float = 0.04) -> tuple[int, int, int, int]:
    """``(row0, row1, col0, col1)``: the box around every True pixel of ``masks`` (same
    shape), widened by ``margin`` of its size on each side, clipped to the image; the whole
    image when nothing is True."""
    union = np.zeros(masks[0].shape[:2], bool)
    for m in masks:
        union |= m
    h, w = union.shape
    if not union.any():
        return 0, h, 0, w
    rows, cols = np.flatnonzero(union.any(axis=1)), np.flatnonzero(union.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    dr, dc = round(margin * (r1 - r0)), round(margin * (c1 - c0))
    return max(r0 - dr, 0), min(r1 + dr, h), max(c0 - dc, 0), min(c1 + dc, w)


def crop(image: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    r0, r1, c0, c1 = box
    return image[r0:r1, c0:c1]


def _fitted(shape, size: tuple[int, int]) -> tuple[int, int, int, int]:
    """(x, y, w, h) of a picture of ``shape`` scaled to fit ``size`` (w, h), centred."""
    w, h = size
    s = min(w / shape[1], h / shape[0])
    nw, nh = max(1, round(shape[1] * s)), max(1, round(shape[0] * s))
    return (w - nw) // 2, (h - nh) // 2, nw, nh


def fit(image, size: tuple[int, int], background=BACKGROUND) -> np.ndarray:
    """uint8 ``(h, w, 3)`` (``size = (w, h)``): ``image`` scaled to fit, centred on ``background``."""
    import cv2

    a = _uint8(image)
    w, h = size
    x, y, nw, nh = _fitted(a.shape, size)
    if (nw, nh) != (a.shape[1], a.shape[0]):
        a = cv2.resize(a, (nw, nh), interpolation=cv2.INTER_AREA if nw < a.shape[1] else cv2.INTER_LINEAR)
    out = np.empty((h, w, 3), np.uint8)
    out[:] = background
    out[y : y + nh, x : x + nw] = a
    return out


def outline(image, box: tuple[int, int, int, int], color=(255, 210, 0), width: int = 2) -> np.ndarray:
    """A uint8 copy of ``image`` with the rectangle ``(row0, row1, col0, col1)`` drawn on it."""
    a = _uint8(image).copy()
    r0, r1, c0, c1 = box
    h, w = a.shape[:2]
    r1, c1 = min(r1, h), min(c1, w)
    a[r0 : r0 + width, c0:c1] = color
    a[max(r1 - width, 0) : r1, c0:c1] = color
    a[r0:r1, c0 : c0 + width] = color
    a[r0:r1, max(c1 - width, 0) : c1] = color
    return a


@dataclass(frozen=True)
class Panel:
    """One picture of a grid: ``image`` (display-encoded), its ``title``; ``ratio`` marks a
    :func:`~eri3d.core.ratio.ratio_to_display` picture (it gets a colour bar); ``inset`` a
    small picture drawn in its bottom-right corner (e.g. where a crop lies in the whole)."""

    image: np.ndarray
    title: str
    ratio: bool = False
    inset: np.ndarray | None = None


@dataclass
class Figure:
    """A drawn figure: ``image`` uint8 (H, W, 3) RGB; ``text_px`` the font size (em, pixels)
    of its text; ``labels`` every text drawn, with its box ``(x0, y0, x1, y1)`` in pixels."""

    image: np.ndarray
    text_px: int
    labels: list[tuple[str, tuple[int, int, int, int]]] = field(default_factory=list)

    @property
    def width(self) -> int:
        return int(self.image.shape[1])


def _wrap(text: str, f, width: int) -> list[str]:
    words, lines = text.split(" "), []
    for word in words:
        if lines and f.getlength(lines[-1] + " " + word) <= width:
            lines[-1] += " " + word
        else:
            lines.append(word)
    return lines


def _ticks(max_ratio: float) -> list[tuple[float, str]]:
    """(position 0 (bottom) .. 1 (top), label) of a ratio colour bar's ticks."""
    m, s = float(max_ratio), math.sqrt(max_ratio)
    return [(1.0, f"≥{m:g}"), (0.75, f"{s:.2f}"), (0.5, "1"), (0.25, f"{1 / s:.2f}"), (0.0, f"≤{1 / m:.2g}")]


class _Canvas:
    def __init__(self, w: int, h: int, px: int):
        from PIL import Image, ImageDraw

        self.img = Image.new("RGB", (w, h), BACKGROUND)
        self.draw = ImageDraw.Draw(self.img)
        self.px, self.font, self.labels = px, font(px), []

    def text(self, x: float, y: float, s: str, anchor: str = "la", fill=INK) -> None:
        x, y = round(x), round(y)
        self.draw.text((x, y), s, font=self.font, fill=fill, anchor=anchor)
        self.labels.append((s, tuple(int(v) for v in self.draw.textbbox((x, y), s, font=self.font, anchor=anchor))))

    def paste(self, a: np.ndarray, x: int, y: int) -> None:
        from PIL import Image

        self.img.paste(Image.fromarray(a), (int(x), int(y)))

    def figure(self) -> Figure:
        return Figure(np.asarray(self.img).copy(), self.px, self.labels)


def _colorbar_width(px: int, max_ratio: float) -> int:
    f = font(px)
    labels = max(f.getlength(t) for _, t in _ticks(max_ratio))
    return round(0.4 * px + max(0.75 * px, 10) + 0.35 * px + labels + 0.4 * px)


def _draw_colorbar(c: _Canvas, x: int, y: int, h: int, max_ratio: float) -> None:
    """A vertical bar ``h`` px tall at (x, y): ratio ``max_ratio`` (top, white) to
    ``1 / max_ratio`` (bottom, black), linear in log ratio, with tick labels."""
    px = c.px
    bw = max(round(0.75 * px), 10)
    x0 = x + round(0.4 * px)
    pad = round(0.6 * px)  # room for the top and bottom labels
    y0, y1 = y + pad, y + h - pad
    n = max(y1 - y0, 2)
    values = 1.0 - np.arange(n) / (n - 1)  # 1 at the top: the display value of max_ratio
    bar = np.repeat(np.round(values * 255).astype(np.uint8)[:, None], bw, axis=1)
    c.paste(np.repeat(bar[..., None], 3, axis=2), x0, y0)
    c.draw.rectangle((x0 - 1, y0 - 1, x0 + bw, y0 + n), outline=(128, 128, 128))
    for pos, label in _ticks(max_ratio):
        ty = y0 + (1.0 - pos) * (n - 1)
        c.draw.line((x0 + bw, round(ty), x0 + bw + round(0.3 * px), round(ty)), fill=INK)
        c.text(x0 + bw + round(0.35 * px), ty, label, anchor="lm")


def _draw_inset(tile: np.ndarray, inset: np.ndarray, picture: tuple[int, int, int, int], frac: float = 0.36) -> None:
    """Put ``inset`` in ``tile``'s bottom-right corner: in the letterbox below the picture
    (rect ``(x, y, w, h)`` in the tile) when it has room, so it covers nothing; else over the
    picture's corner, ``frac`` of the tile's size."""
    ph, pw = tile.shape[:2]
    room = ph - (picture[1] + picture[3]) - 2
    side = min(room, round(0.45 * pw)) if room >= frac * min(pw, ph) else round(frac * min(pw, ph))
    _, _, iw, ih = _fitted(inset.shape, (side, side))
    small = outline(fit(inset, (iw, ih)), (0, ih, 0, iw), color=(200, 200, 200), width=1)
    tile[ph - ih - 1 : ph - 1, pw - iw - 1 : pw - 1] = small


def grid(
    rows: Sequence[Sequence[Panel | None]],
    *,
    title: str | None = None,
    panel_size: tuple[int, int] | None = None,
    max_ratio: float = 2.0,
    gap: int | None = None,
) -> Figure:
    """Panels in rows (``None``: an empty cell), each titled above; a ratio panel gets a
    log-scale colour bar on its right. Every panel is scaled to fit ``panel_size`` ``(w,
    h)`` (default: the first panel's size), keeping its aspect. The text size follows the
    figure's width (:func:`text_px`); a title too long for its panel wraps."""
    rows = [list(r) for r in rows]
    if not rows or not any(p is not None for r in rows for p in r):
        raise InputError("figure: no panel given")
    ncol = max(len(r) for r in rows)
    rows = [r + [None] * (ncol - len(r)) for r in rows]
    first = next(p for r in rows for p in r if p is not None)
    pw, ph = panel_size or (first.image.shape[1], first.image.shape[0])
    has_bar = [any(r[j] is not None and r[j].ratio for r in rows) for j in range(ncol)]
    px = text_px(ncol * pw)
    for _ in range(3):  # the width depends on the text size (colour bar labels) and back
        g = gap if gap is not None else max(2, round(0.3 * px))
        bar_w = [_colorbar_width(px, max_ratio) if b else 0 for b in has_bar]
        width = ncol * pw + (ncol - 1) * g + sum(bar_w)
        new = text_px(width)
        if new == px:
            break
        px = new
    f = font(px)
    line = round(1.25 * px)
    pad = round(0.35 * px)
    strips = [
        pad + line * max([len(_wrap(p.title, f, pw - 2)) for p in r if p is not None] or [1]) + pad // 2 for r in rows
    ]
    head = 0 if title is None else pad + line * len(_wrap(title, f, width - 2 * pad)) + pad // 2
    height = head + sum(strips) + sum(ph for _ in rows) + (len(rows) - 1) * g
    c = _Canvas(width, height, px)
    if title is not None:
        for k, s in enumerate(_wrap(title, f, width - 2 * pad)):
            c.text(pad, pad + k * line, s)
    y = head
    for r, strip in zip(rows, strips):
        x = 0
        for j, p in enumerate(r):
            if p is not None:
                for k, s in enumerate(_wrap(p.title, f, pw - 2)):
                    c.text(x + pw / 2, y + pad + k * line, s, anchor="ma")
                tile = fit(p.image, (pw, ph))
                fx, fy, fw, fh = _fitted(p.image.shape, (pw, ph))
                if p.inset is not None:
                    _draw_inset(tile, p.inset, (fx, fy, fw, fh))
                c.paste(tile, x, y + strip)
                if p.ratio:
                    _draw_colorbar(c, x + pw, y + strip + fy, max(fh, 6 * px), max_ratio)
            x += pw + bar_w[j] + g
        y += strip + ph + g
    return c.figure()


def title_strip(width: int, titles: Sequence[str], *, height_multiple: int = 1) -> Figure:
    """A strip ``width`` px wide naming equal columns (``titles``, centred over each), its
    height rounded up to ``height_multiple`` (e.g. 16 for H.264 macro blocks)."""
    px = text_px(width)
    h = round(1.6 * px)
    h = -(-h // height_multiple) * height_multiple
    c = _Canvas(width, h, px)
    cw = width / len(titles)
    for k, t in enumerate(titles):
        c.text((k + 0.5) * cw, h / 2, t, anchor="mm")
    return c.figure()


def plot_rc(width_px: int, dpi: float) -> dict:
    """matplotlib rcParams for a plot ``width_px`` wide at ``dpi``: every text (titles,
    labels, ticks, legends, annotations) at :data:`TEXT_PX` pixels at display size, the
    titles a little larger. Draw *and save* the figure inside ``matplotlib.rc_context(...)``
    of it (tick labels are made when drawn)."""
    pt = plot_font_pt(width_px, dpi)
    return {
        "font.size": pt,
        "axes.titlesize": 1.1 * pt,
        "axes.labelsize": pt,
        "xtick.labelsize": pt,
        "ytick.labelsize": pt,
        "legend.fontsize": pt,
        "legend.title_fontsize": pt,
        "figure.titlesize": 1.1 * pt,
    }


def plot_png(fig) -> bytes:
    """PNG bytes of a matplotlib figure at its own dpi (no timestamp metadata)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def plot_texts(fig) -> list[tuple[object, float]]:
    """(Text artist, font size in pixels) of every text a drawn matplotlib figure shows:
    titles, labels, legend entries, annotations and the tick labels inside the axes' view
    (matplotlib keeps, but does not draw, the others)."""
    from matplotlib.text import Text

    fig.canvas.draw()
    hidden = set()
    for ax in fig.axes:
        for axis, (lo, hi) in ((ax.xaxis, sorted(ax.get_xlim())), (ax.yaxis, sorted(ax.get_ylim()))):
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                loc = tick.get_loc()
                if loc is None or not lo - 1e-9 * abs(hi - lo) <= loc <= hi + 1e-9 * abs(hi - lo):
                    hidden |= {id(tick.label1), id(tick.label2)}
    out = []
    for t in fig.findobj(Text):
        if id(t) not in hidden and t.get_visible() and t.get_text().strip() and t.get_window_extent().width > 0:
            out.append((t, t.get_fontsize() * fig.dpi / 72.0))
    return out


def table(
    cells: Sequence[Sequence[np.ndarray]],
    *,
    col_titles: Sequence[str],
    row_titles: Sequence[str | Sequence[str]],
    tile: tuple[int, int] | None = None,
    title: str | None = None,
) -> Figure:
    """A contact sheet: pictures in rows (each scaled to fit ``tile`` (w, h), default the
    first's size), the columns titled on top, the rows at the left (a row title may be
    several lines). Text sized as :func:`grid`'s."""
    tw, th = tile or (cells[0][0].shape[1], cells[0][0].shape[0])
    ncol = max(len(r) for r in cells)
    lines = [[t] if isinstance(t, str) else list(t) for t in row_titles]
    px = text_px(ncol * tw)
    for _ in range(3):
        f = font(px)
        pad = round(0.4 * px)
        left = round(max(f.getlength(s) for ls in lines for s in ls) + 2 * pad)
        width = left + ncol * tw
        new = text_px(width)
        if new == px:
            break
        px = new
    f, line = font(px), round(1.25 * px)
    heads = [_wrap(t, f, tw - 4) for t in col_titles]
    head = pad + line * max(len(h) for h in heads) + pad // 2
    tops = 0 if title is None else pad + line * len(_wrap(title, f, width - 2 * pad)) + pad // 2
    c = _Canvas(width, tops + head + th * len(cells), px)
    if title is not None:
        for k, s in enumerate(_wrap(title, f, width - 2 * pad)):
            c.text(pad, pad + k * line, s)
    for j, h in enumerate(heads):
        for k, s in enumerate(h):
            c.text(left + (j + 0.5) * tw, tops + pad + k * line, s, anchor="ma")
    for i, row in enumerate(cells):
        y = tops + head + i * th
        for k, s in enumerate(lines[i]):
            c.text(pad, y + th / 2 + (k - (len(lines[i]) - 1) / 2) * line, s, anchor="lm")
        for j, im in enumerate(row):
            c.paste(fit(im, (tw, th)), left + j * tw, y)
    return c.figure()
