"""Regenerate the README's demo figure and score tables from a fresh run of the demo.

    python scripts/update_readme.py

Runs ``eri3d demo`` (default settings) into a temporary folder, writes the smile figure
(half size) to ``assets/readme/``, and rewrites the README between the markers
``<!-- demo:start -->`` and ``<!-- demo:end -->``. Nothing in that block is typed by hand.
"""

from __future__ import annotations

import json
import re
import sys
import tempfile
from pathlib import Path

import cv2
import imageio.v3 as iio
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from eri3d.app.cli import app  # noqa: E402
from eri3d.app.demo import DemoSettings  # noqa: E402
from eri3d.app.report import markdown_table  # noqa: E402
from eri3d.io.images import write_png, write_text  # noqa: E402

FIGURE = "smile_lambert.png"
START, END = "<!-- demo:start -->", "<!-- demo:end -->"


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        result = CliRunner().invoke(app, ["demo", "--out", tmp])
        if result.exit_code != 0:
            raise SystemExit(result.output)
        rows = json.loads((Path(tmp) / "scores.json").read_text())
        fig = iio.imread(Path(tmp) / FIGURE)
    half = cv2.resize(fig, (fig.shape[1] // 2, fig.shape[0] // 2), interpolation=cv2.INTER_AREA)
    write_png(ROOT / "assets" / "readme" / FIGURE, half)
    s = DemoSettings()
    block = "\n".join(
        [
            START,
            f"![smile: B, B_g, B' with ERI, ground truth, ERI, weight](assets/readme/{FIGURE})",
            "",
            f"*Smile of {s.identity_a} mapped onto {s.identity_b}, exact Lambert shading, {s.size} px. "
            "Panels: B | B_g (geometric warp only) | B' with the ERI | ground-truth render | ERI "
            "(grey = 1, log scale) | NCC weight 1 - c.*",
            "",
            "PSNR (dB) and SSIM against the ground-truth render, **in the expression's wrinkle region**:",
            "",
            markdown_table(rows, "expression"),
            "",
            "The same, **over the whole face**:",
            "",
            markdown_table(rows, "face"),
            END,
        ]
    )
    readme = ROOT / "README.md"
    text = readme.read_text()
    if START not in text or END not in text:
        raise SystemExit(f"{readme}: markers {START} / {END} not found")
    text = re.sub(re.escape(START) + ".*?" + re.escape(END), lambda _: block, text, flags=re.S)
    write_text(readme, text)
    print(f"updated {readme} and assets/readme/{FIGURE}")


if __name__ == "__main__":
    main()
