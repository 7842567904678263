"""The main job end to end (quick setting): files, report, and the paper's claim measured."""

import json
import re

import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.app.demo import CASES, DemoSettings

pytestmark = [pytest.mark.gl, pytest.mark.slow]


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    result = CliRunner().invoke(app, ["demo", "--quick", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out, result.output


def test_demo_writes_every_figure_and_table(demo_out):
    out, output = demo_out
    shadings = DemoSettings().shadings
    names = {f"{c.name}_{s}.png" for c in CASES for s in shadings}
    assert names <= {p.name for p in out.glob("*.png")}
    rows = json.loads((out / "scores.json").read_text())
    assert len(rows) == len(CASES) * len(shadings) * 2  # face and expression region
    assert (out / "scores.csv").read_text().count("\n") == len(rows) + 1
    assert output.strip().splitlines()[-1].endswith(str(out.resolve()))


def test_html_references_every_figure(demo_out):
    out, _ = demo_out
    page = (out / "index.html").read_text()
    linked = set(re.findall(r'href="([^"]+\.png)"', page))
    assert linked == {p.name for p in out.glob("*.png")}
    assert page.count("data:image/png;base64,") == len(linked)  # self-contained


@pytest.mark.parametrize("case", ["smile", "frown"])
def test_eri_beats_geometric_warp_in_the_expression_region_under_lambert(demo_out, case):
    """The paper's claim on ground truth: with the ERI, B' is closer to the rendered truth
    than B_g (geometric warping alone) where the expression's wrinkles are."""
    out, _ = demo_out
    rows = json.loads((out / "scores.json").read_text())
    (row,) = [r for r in rows if r["case"] == case and r["shading"] == "lambert" and r["region"] == "expression"]
    assert row["pixels"] > 100
    assert row["psnr_eri"] > row["psnr_geometric"] + 0.5, row
