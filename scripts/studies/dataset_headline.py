"""The paper's claim measured on a generated set: the README's dataset headline table.

    python scripts/studies/dataset_headline.py [--n 200] [--seed 2001] [--workers 2] [--out DIR]

Makes (or completes: it resumes) a ground-truth set with ``eri3d dataset`` at the default
config, scores it with ``eri3d dataset --score`` (PSNR/SSIM of B_g, B' by the image-space
ERI and B' by the texture-space ERI, per expression, face and wrinkle regions, means with
95% confidence intervals) and rewrites the table and its headline in
``scripts/studies/dataset_headline.md`` (``scripts/readme/blocks.py`` copies the headline
into the README). Nothing in them is typed by hand.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

sys.path.insert(0, str(ROOT / "scripts" / "readme"))

from blocks import replace_block  # noqa: E402

from eri3d.app.cli import app  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2001)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("/tmp/eri3d-headline"))
    args = ap.parse_args()
    run = CliRunner().invoke(
        app,
        [
            "--quiet",
            "dataset",
            "--out",
            str(args.out),
            "--n",
            str(args.n),
            "--seed",
            str(args.seed),
            "--workers",
            str(args.workers),
        ],
    )
    if run.exit_code != 0:
        raise SystemExit(run.output)
    score = CliRunner().invoke(app, ["--quiet", "dataset", "--score", str(args.out)])
    if score.exit_code != 0:
        raise SystemExit(score.output)
    table = (args.out / "scores" / "summary.md").read_text().strip()
    about = (
        f"`python scripts/studies/dataset_headline.py`: {args.n} samples of `eri3d dataset --seed {args.seed}` "
        "at the default "
        "config (random identity blends, skin tones, presets and random ARKit weights, lights, camera and pose; "
        "exact Lambert), scored by `eri3d dataset --score`. PSNR in dB and SSIM against the true B', "
        "mean ± 95% confidence interval over the samples. B_g and the image-space ERI work on the images alone "
        "(Steps 1-5); B' by the texture-space ERI is rendered on B's true smooth expression with the detail ERI, "
        "baked under B's lights, in its albedo, so its gain over B_g includes the 3D geometry that the 2D warp "
        "only approximates (the ERI's own share in texture space is the demo's geometry-only vs ERI column)."
    )
    rows = {tuple(c.strip() for c in line.strip("|").split("|")[:3]): line for line in table.splitlines()}
    head = [c.strip() for c in table.splitlines()[0].strip("|").split("|")]

    def cell(expression, region, column):
        line = next(v for k, v in rows.items() if k[:2] == (expression, region))
        return [c.strip() for c in line.strip("|").split("|")][head.index(column)]

    headline = (
        f"{args.n} generated samples (`eri3d dataset --seed {args.seed}`: random identity blends, skin tones, "
        "expressions, lights, camera and pose), PSNR against the true B' in the wrinkle regions, mean ± 95% CI over "
        f"{cell('all', 'wrinkles', 'n')} samples: the image-space ERI gains "
        f"**{cell('all', 'wrinkles', 'PSNR gain image ERI')} dB** over the warp alone, the texture-space ERI "
        f"**{cell('all', 'wrinkles', 'PSNR gain texture ERI')} dB** (over the whole face "
        f"{cell('all', 'face', 'PSNR gain image ERI')} and {cell('all', 'face', 'PSNR gain texture ERI')} dB)."
    )
    out = ROOT / "scripts" / "studies" / "dataset_headline.md"
    replace_block(out, "dataset-headline", headline)
    replace_block(out, "dataset", about + "\n\n" + table)
    print(f"updated {out}; python scripts/readme/blocks.py copies its headline into the README")


if __name__ == "__main__":
    main()
