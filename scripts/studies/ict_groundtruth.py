"""Ground truth on real shapes (issue 23, item 4): ICT FaceKit people, whose expressions are
additive deltas, so every person's true expression is known.

    python scripts/studies/ict_groundtruth.py [--kit /work/shared/data/ict-facekit] [--pairs 1:2,3:4,5:6]
        [--texture-size 256] [--size 320] [--subdivisions 1] [--frames global|local]
        [--figure assets/readme/ict_groundtruth.png]
        [--write scripts/studies/ict_groundtruth.md] [--rows rows.json | --from-rows a.json b.json ...] [--json]

For each pair (A, B) of the kit's sampled people (``people/person_000N.obj``, seeds 1-6) and
each expression below, A' = A + delta and B's truth = B + delta (the kit's own ARKit shapes
at the weights below), all rendered under eri3d's default scene; then
:func:`eri3d.validate.additive_truth.score_additive_pair` scores the image-space Steps 1-5,
B x ERI on B's neutral geometry, the geometry through the face model with its ERI, and the
ceiling (A's delta carried exactly) in the expression region (face vertices the delta
moves by more than 0.5 mm) and over the face (the kit's v lines 0-9408). ``--write``
rewrites the ``ictgroundtruth`` block (the mean tables) and its headline in that markdown
file (``scripts/readme/blocks.py`` copies the headline into the README); ``--figure``
draws the first pair's renders. ``--rows`` keeps every score row, ``--from-rows`` builds
the tables from such files (pairs run as separate processes) instead of running.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts" / "bench"))

import benchlib

FACE_VERTICES = 9409  # the kit's README: v lines 0-9408 are the face
THRESHOLD_CM = 0.05  # 0.5 mm: the expression region
EXPRESSIONS = {  # ARKit weights (the kit splits unsided shapes into _L/_R; a weight drives both)
    "smile": {"mouthSmileLeft": 0.85, "mouthSmileRight": 0.85, "cheekSquintLeft": 0.6, "cheekSquintRight": 0.6},
    "frown": {"browDownLeft": 0.85, "browDownRight": 0.85, "mouthFrownLeft": 0.7, "mouthFrownRight": 0.7},
    "sad": {"browInnerUp": 0.9, "browDownLeft": 0.35, "browDownRight": 0.35, "mouthFrownLeft": 0.7,
            "mouthFrownRight": 0.7, "mouthShrugLower": 0.4},
    "raised brows": {"browInnerUp": 0.9, "browOuterUpLeft": 0.9, "browOuterUpRight": 0.9},
}  # fmt: skip


def run(args) -> tuple[list[dict], dict]:
    """Every pair and expression: the score rows, and the first pair's images per expression."""
    from eri3d.faces.model import load_face_model
    from eri3d.io.meshfiles import read_mesh
    from eri3d.render.renderer import shared_renderer
    from eri3d.render.scene import default_scene
    from eri3d.validate.additive_truth import additive_delta, score_additive_pair

    kit = args.kit
    e = np.load(kit / "expression_deltas.npz")
    names, deltas = e["names"], e["deltas"]
    marks = json.loads((kit / "vertex_indices.json").read_text())["idx_to_landmark_verts"]
    model = load_face_model()
    scene = default_scene(args.size)
    renderer = shared_renderer(args.size, args.size)
    rows, images = [], {}
    for pair in args.pairs.split(","):
        ia, ib = (int(x) for x in pair.split(":"))
        a = read_mesh(kit / "people" / f"person_{ia:04d}.obj")
        b = read_mesh(kit / "people" / f"person_{ib:04d}.obj")
        face = np.arange(a.n_file_vertices) < FACE_VERTICES
        regs = None
        for expr in args.expressions.split(","):
            t = time.perf_counter()
            s = score_additive_pair(
                model,
                a,
                b,
                additive_delta(names, deltas, EXPRESSIONS[expr]),
                marks,
                scene,
                renderer,
                case=expr,
                threshold=THRESHOLD_CM,
                face_vertices=face,
                texture_size=args.texture_size,
                subdivisions=args.subdivisions,
                supersample=args.supersample,
                frames=args.frames,
                registrations=regs,
            )
            regs = s.registrations
            for r in s.rows:
                rows.append({"pair": f"{ia} -> {ib}"} | r)
            if not images.get(expr):
                images[expr] = s.images
            print(f"person {ia} -> {ib}, {expr}: {time.perf_counter() - t:.0f} s", file=sys.stderr)
    return rows, images


def mean_table(rows: list[dict], region: str) -> str:
    """Mean over pairs, per method and expression, of one region."""
    from eri3d.validate.additive_truth import METHODS

    out = "| method | " + " | ".join(EXPRESSIONS) + " |\n|---|" + "---:|" * len(EXPRESSIONS) + "\n"
    for label in METHODS.values():
        cells = []
        for expr in EXPRESSIONS:
            sel = [r for r in rows if r["method"] == label and r["case"] == expr and r["region"] == region]
            if not sel:
                cells.append("")
                continue
            g, e = (np.mean([r[k] for r in sel]) for k in ("psnr_geometric", "psnr_eri"))
            sg, se = (np.mean([r[k] for r in sel]) for k in ("ssim_geometric", "ssim_eri"))
            fmt = lambda x: "inf" if not np.isfinite(x) else f"{x:.1f}"  # noqa: E731
            cells.append(f"{fmt(g)} -> {fmt(e)} ({sg:.3f} -> {se:.3f})")
        out += f"| {label} | " + " | ".join(cells) + " |\n"
    return out


def _mean(rows, label, region, key) -> float:
    return float(np.mean([r[key] for r in rows if r["method"] == label and r["region"] == region]))


def headline(rows: list[dict], pairs: int) -> str:
    """One paragraph for the README: per method, the expression region's PSNR without the
    ERI and the ERI's gain, ranges over the expressions (means over the pairs)."""
    from eri3d.validate.additive_truth import METHODS

    parts = []
    for k, what in (
        ("image", "image space (Steps 1-5), warp"),
        ("none", "B's neutral geometry"),
        ("model", "geometry through the face model"),
    ):
        sel = [r for r in rows if r["method"] == METHODS[k] and r["region"] == "expression"]
        geo = [np.mean([r["psnr_geometric"] for r in sel if r["case"] == e]) for e in EXPRESSIONS]
        gain = [np.mean([r["psnr_eri"] - r["psnr_geometric"] for r in sel if r["case"] == e]) for e in EXPRESSIONS]
        parts.append(f"{what} {min(geo):.1f}-{max(geo):.1f} dB, the ERI {min(gain):+.1f} to {max(gain):+.1f} dB")
    return (
        f"{pairs} pairs of ICT people, the kit's smile, frown, sad and raised brows, expression region, PSNR against "
        "B + A's delta: " + "; ".join(parts) + ". ICT's shapes are smooth: this is the ERI's large-scale shading "
        "change, not creases (A's delta carried exactly is the truth by construction, a ceiling, not a result)."
    )


def figure(images: dict, path: Path) -> None:
    """One pair's renders, one row per expression, cropped to the face."""
    from PIL import Image

    from eri3d.io.figures import Panel, crop, crop_box, grid
    from eri3d.io.images import write_png

    cols = [
        ("A", "A"),
        ("A_prime", "A'"),
        ("B", "B"),
        ("image_geometric", "image: warp"),
        ("image_eri", "image: x ERI"),
        ("none_eri", "texture: B x ERI"),
        ("model_eri", "texture: model geometry x ERI"),
        ("truth", "truth B + delta"),
    ]
    first = next(iter(images.values()))
    box = crop_box([first["truth"].sum(axis=2) > 0, first["A"].sum(axis=2) > 0])
    rows = [[Panel(crop(im[k], box), f"{expr}: {t}") for k, t in cols if k in im] for expr, im in images.items()]
    fig = grid(rows, title="ICT FaceKit people (A = person 1, B = person 2) under eri3d's default lights")
    h, w = fig.image.shape[:2]
    small = Image.fromarray(fig.image).resize((w // 2, h // 2), Image.LANCZOS)  # a README picture, not a scan
    write_png(path, np.asarray(small), linear=False)


def main() -> None:
    from eri3d.meshes.transfer import DEFAULT_FRAMES

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kit", type=Path, default=Path("/work/shared/data/ict-facekit"))
    ap.add_argument("--pairs", default="1:2,3:4,5:6", help="A:B person numbers")
    ap.add_argument("--expressions", default=",".join(EXPRESSIONS))
    ap.add_argument("--texture-size", type=int, default=256)
    ap.add_argument("--size", type=int, default=320)
    ap.add_argument("--subdivisions", type=int, default=1)
    ap.add_argument("--supersample", type=int, default=1)
    ap.add_argument("--frames", default=DEFAULT_FRAMES, choices=("global", "local"), help="how A's motion is carried")
    ap.add_argument("--figure", type=Path, help="write one pair's renders here (PNG)")
    ap.add_argument("--write", type=Path, help="rewrite the ictgroundtruth block and headline in this markdown file")
    ap.add_argument("--rows", type=Path, help="also write every score row here (JSON)")
    ap.add_argument(
        "--from-rows", type=Path, nargs="+", help="tables from rows written by earlier runs (e.g. one per pair)"
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.json:
        benchlib.json_mode("ict_groundtruth")
    if args.from_rows:
        rows, images = [r for p in args.from_rows for r in json.loads(p.read_text())], {}
        args.pairs = ",".join(dict.fromkeys(r["pair"].replace(" -> ", ":") for r in rows))
    else:
        rows, images = run(args)
    if args.figure and images:
        figure(images, args.figure)
    if args.rows:
        args.rows.write_text(json.dumps(rows, indent=1, default=float) + "\n")
    n = len(args.pairs.split(","))
    text = (
        f"One run of `python scripts/studies/ict_groundtruth.py` ({time.strftime('%Y-%m-%d')}; {n} pairs of the kit's "
        f"sampled people ({args.pairs.replace(',', ', ')}), texture {args.texture_size} per tile, renders "
        f"{args.size} px, model level {args.subdivisions}). Mean over the pairs "
        "of PSNR in dB, first image -> second (SSIM in brackets), front view:\n\n"
        "Expression region (face vertices the delta moves by more than 0.5 mm):\n\n"
        + mean_table(rows, "expression")
        + "\nWhole face:\n\n"
        + mean_table(rows, "face")
    )
    print(text)
    for r in rows:
        benchlib.record(f"{r['pair']} {r['case']} {r['method']} {r['region']} psnr_eri", r["psnr_eri"], unit="dB")
    if args.write:
        sys.path.insert(0, str(ROOT / "scripts" / "readme"))
        from blocks import replace_block

        replace_block(args.write, "ictgroundtruth-headline", headline(rows, n))
        replace_block(args.write, "ictgroundtruth", text)


if __name__ == "__main__":
    main()
