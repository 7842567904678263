"""The dataset card: ``README.md`` (what the set is, how it was drawn, how to read it) and
``contact_sheet.png`` (the first samples), written into the dataset folder at the end of
every run. Both depend only on the header and the records, so they are as deterministic
as the samples."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from ..io.images import encode_png
from . import layout
from .config import SPEC, flat_keys
from .sample import ARRAY_DOC

__all__ = ["write_card", "card_text", "card_files", "CardCounts", "contact_sheet", "SHEET_COLUMNS", "SHEET_ROWS"]

SHEET_COLUMNS = (
    ("A", "A"),
    ("A_prime", "A'"),
    ("B", "B"),
    ("B_g", "B_g (geometry)"),
    ("B_prime_image_eri", "B' (image ERI)"),
    ("B_prime_true", "B' (truth)"),
)
SHEET_ROWS = 8
TILE = 128


def card_files(root: Path, head: dict, records, first: list[dict]) -> dict[str, bytes]:
    """The bytes of ``README.md`` and (with samples) ``contact_sheet.png`` of the set in
    ``root``: ``records`` as :func:`card_text` takes them, ``first`` the records of the
    first :data:`SHEET_ROWS` samples by index."""
    files = {}
    if first:
        files[layout.CONTACT_SHEET] = encode_png(contact_sheet(Path(root), first))
    files[layout.CARD] = card_text(head, records).encode()
    return files


def write_card(root: Path, head: dict, records: dict[int, dict]) -> None:
    """Write ``README.md`` and ``contact_sheet.png`` of the set in ``root`` (atomically)."""
    root = Path(root)
    first = [records[i] for i in sorted(records)[:SHEET_ROWS]]
    for name, data in card_files(root, head, records, first).items():
        layout.write_atomically(root / name, data)


def contact_sheet(root: Path, records: list[dict]) -> np.ndarray:
    """(H, W, 3) uint8 sRGB: one row per record (index and expression at the left), the
    columns of :data:`SHEET_COLUMNS` titled on top, each image scaled to :data:`TILE`
    pixels (text sized by :func:`eri3d.io.figures.table`)."""
    from ..core.color import linear_to_srgb
    from ..io.figures import table

    def tile(image):
        return cv2.resize(linear_to_srgb(np.clip(image, 0.0, 1.0)), (TILE, TILE), interpolation=cv2.INTER_AREA)

    cells = []
    for record in records:
        with np.load(Path(root) / layout.sample_folder(record["index"]) / "arrays.npz") as arrays:
            cells.append([tile(arrays[key]) for key, _ in SHEET_COLUMNS])
    rows = [(f"#{r['id']}", r["label"].replace("_", " ")) for r in records]
    return table(cells, col_titles=[t for _, t in SHEET_COLUMNS], row_titles=rows, tile=(TILE, TILE)).image


def _value(v) -> str:
    if isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v):
        return f"{v[0]:g} .. {v[1]:g}" if v[0] != v[1] else f"{v[0]:g}"
    if isinstance(v, list):
        return ", ".join(map(str, v)) if v else "(none)"
    if isinstance(v, bool):
        return "true" if v else "false"
    return f"{v:g}" if isinstance(v, float) else str(v)


def _get(config: dict, dotted: str):
    for part in dotted.split("."):
        config = config[part]
    return config


def _counts(c: Counter) -> str:
    return ", ".join(f"{k}: {v}" for k, v in sorted(c.items(), key=lambda kv: (-kv[1], str(kv[0]))))


class CardCounts:
    """What the card says about the samples, counted one sample's parameters at a time
    (:meth:`add`), so a set of any size is summarised in constant memory."""

    def __init__(self):
        self.samples = 0
        self.labels, self.identities, self.tones, self.lights = Counter(), Counter(), Counter(), Counter()
        self.b_differs = 0

    def add(self, params: dict) -> None:
        self.samples += 1
        self.labels[params["expression"]["label"]] += 1
        for k in ("identity_a", "identity_b"):
            self.identities[params[k]["name"] or "random blend"] += 1
            self.tones[params[k]["tone"]] += 1
        self.lights[len(params["lights_a"]["lights"])] += 1
        self.b_differs += bool(params["lights_b_differ"])


def card_text(head: dict, records) -> str:
    """The README of a set (Markdown), from its header and its records (a dict index ->
    record) or a :class:`CardCounts` of their parameters."""
    if isinstance(records, CardCounts):
        counts = records
    else:
        counts = CardCounts()
        for i in sorted(records):
            counts.add(records[i]["parameters"])
    config, n = head["config"], head["n"]
    gen = head["generator"]
    lines = [
        "# eri3d synthetic ground-truth set",
        "",
        f"{counts.samples} of {n} samples, master seed {head['seed']}, made by {gen['name']} {gen['version']} "
        f"(layout format {gen['format']}).",
        "",
        "```",
        f"eri3d dataset --out DIR --n {n} --seed {head['seed']} --config config.json"
        "   # remake or complete it, byte for byte",
        "eri3d dataset --verify DIR    # every file against its sha256",
        "eri3d dataset --score DIR     # PSNR / SSIM of B_g and B' against the truth, per expression",
        "```",
        "",
        "Each sample: two people A and B (random blends of MakeHuman identity targets, CC0) and one "
        "expression. A (A neutral), A' (A with the expression) and B (B neutral) are the inputs of "
        "expression mapping; B' true (B with the expression, rendered) is the ground truth; B_g "
        "(geometric warp) and B' by the image-space expression ratio image (Liu, Shan, Zhang 2001, "
        "Steps 1-5) are the two answers to score.",
        "",
        "![contact sheet](contact_sheet.png)",
        "",
        "## Drawn in this set",
        "",
        f"- expressions: {_counts(counts.labels)}",
        f"- built-in identities: {_counts(counts.identities)}",
        f"- skin tones: {_counts(counts.tones)}",
        f"- lights per sample: {_counts(counts.lights)}",
        f"- B lit differently from A: {counts.b_differs} samples",
        "",
        "## Parameter distributions",
        "",
        "Every value is drawn uniformly in its range (`lo .. hi`) or among its names. Each topic "
        "(identity A, identity B, expression, camera, lights A, lights B) draws from its own random "
        "stream, spawned from the sample's seed.",
        "",
        "| key | value | meaning |",
        "| --- | --- | --- |",
    ]
    for key, spec in flat_keys(SPEC):
        lines.append(f"| `{key}` | {_value(_get(config, key))} | {spec.doc} |")
    lines += [
        "",
        "## Layout",
        "",
        "```",
        "dataset.json            header: format, generator, master seed, n, the config",
        "config.json             the config alone (what --config takes)",
        "manifest.jsonl          one JSON record per sample, sorted by index (schema: manifest.schema.json):",
        "                        index, id, seed, generator, label, parameters, files [{path, sha256, bytes}]",
        "samples/000000/         one folder per sample",
        "  arrays.npz            every array, lossless",
        "  parameters.json       every parameter of the sample (as in its manifest record)",
        "  *.png                 8-bit sRGB pictures for looking at",
        "contact_sheet.png       the first samples",
        "```",
        "",
        "A sample's seed is 53 bits of `numpy.random.SeedSequence(master_seed, spawn_key=(index,))`: "
        "samples do not depend on each other, nor on the number of workers that made them.",
        "",
        "### arrays.npz",
        "",
        "A NumPy `.npz` archive: `numpy.load(path)` gives a dict-like of arrays (no pickles). "
        "Images are float32 **linear light**, unclipped (exact Lambert) or pyrender's PBR output "
        "decoded with `c ** 2.2`; encode with the sRGB curve to display. `<X>` is one of "
        "`A`, `A_prime`, `B`, `B_prime_true`.",
        "",
        "```python",
        "import numpy as np",
        'with np.load("samples/000000/arrays.npz") as s:',
        '    b_true, b_eri, face = s["B_prime_true"], s["B_prime_image_eri"], s["face"]',
        "```",
        "",
        "| array | what it holds |",
        "| --- | --- |",
    ]
    lines += [f"| `{k}` | {v} |" for k, v in ARRAY_DOC.items()]
    lines += [
        "",
        "### Pictures",
        "",
        "| file | what it shows |",
        "| --- | --- |",
    ]
    lines += [f"| `{k}` | `{v}` as 8-bit sRGB (clipped to [0, 1]) |" for k, v in layout.PICTURES.items()]
    lines += [f"| `{k}` | {v} |" for k, v in layout.EXTRA_PICTURES.items()]
    lines += [
        "",
        "### Coordinates",
        "",
        "Points are `(x, y)` pixels with pixel centres at integers, row 0 at the top. 3D points are metres "
        "in the world frame (+Y up, the face looks along +Z, the middle of the face near (0, 0.01, 0)). "
        "The camera pose is camera-to-world (OpenGL: it looks along its local -Z); lights are given by "
        "their angles to the camera axis and in world space (`direction`: the way the light travels; "
        "`intensity`: what the renderer uses, for point lights irradiance x distance^2).",
        "",
    ]
    return "\n".join(lines)
