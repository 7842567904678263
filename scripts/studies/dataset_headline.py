"""The paper's claim measured on a generated set: the README's dataset headline table.

    python scripts/studies/dataset_headline.py [--n 200] [--seed 2001] [--workers 2] [--out DIR]

Makes (or completes: it resumes) a ground-truth set with ``eri3d dataset`` at the default
config, scores it with ``eri3d dataset --score`` (PSNR/SSIM of B_g, B' by the image-space
ERI and B' by the texture-space ERI, per expression, face and wrinkle regions, means with
95% confidence intervals) and rewrites the README between ``<!-- dataset:start -->`` and
``<!-- dataset:end -->``. Nothing in that block is typed by hand.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.app.cli import app  # noqa: E402
from eri3d.io.images import write_text  # noqa: E402

START, END = "<!-- dataset:start -->", "<!-- dataset:end -->"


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
    block = "\n".join(
        [
            START,
            f"`python scripts/studies/dataset_headline.py`: {args.n} samples of `eri3d dataset --seed {args.seed}` "
            "at the default "
            "config (random identity blends, skin tones, presets and random ARKit weights, lights, camera and pose; "
            "exact Lambert), scored by `eri3d dataset --score`. PSNR in dB and SSIM against the true B', "
            "mean ± 95% confidence interval over the samples. B_g and the image-space ERI work on the images alone "
            "(Steps 1-5); B' by the texture-space ERI is rendered on B's true smooth expression with the detail ERI, "
            "baked under B's lights, in its albedo, so its gain over B_g includes the 3D geometry that the 2D warp "
            "only approximates (the ERI's own share in texture space is the demo's geometry-only vs ERI column "
            "above).",
            "",
            table,
            END,
        ]
    )
    readme = ROOT / "README.md"
    text = readme.read_text()
    if START not in text or END not in text:
        raise SystemExit(f"{readme}: markers {START} / {END} not found")
    write_text(readme, re.sub(re.escape(START) + ".*?" + re.escape(END), lambda _: block, text, flags=re.S))
    print(f"updated {readme}")


if __name__ == "__main__":
    main()
