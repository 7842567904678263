"""README.md's commands cannot drift: every ``eri3d`` line of its ``bash`` blocks parses
with the real command line in each of its variants, every script it names runs its
``--help``, every file it names exists (``scripts/readme/readme_commands.py``; CI also runs the
commands themselves from the wheel, ``.ci/wheel-check``). And the shipped examples reach
a wheel user through ``eri3d examples``."""

import importlib.util
import sys
from pathlib import Path

from typer.testing import CliRunner

from eri3d.app.cli import app

ROOT = Path(__file__).resolve().parent.parent


def _script():
    spec = importlib.util.spec_from_file_location("readme_commands", ROOT / "scripts" / "readme" / "readme_commands.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_readme_command_parses_and_every_script_runs():
    rc = _script()
    lines = rc.command_lines((ROOT / "README.md").read_text(encoding="utf-8"))
    assert len(lines) >= 20 and any(c.startswith("eri3d examples") for _, c in lines)
    assert rc.check(ROOT / "README.md") == []


def test_the_check_catches_a_drifted_readme(tmp_path):
    rc = _script()
    bad = tmp_path / "README.md"
    bad.write_text(
        "```bash\n"
        "eri3d map3d --expresion smile --out DIR      # a misspelt option\n"
        "eri3d demo [--mode luma|sideways]\n"
        "eri3d nosuch\n"
        "python scripts/missing.py\n"
        "```\n"
    )
    problems = rc.check(bad)
    assert any("--expresion" in p for p in problems)
    assert any("--mode sideways" in p for p in problems) and not any("--mode luma" in p for p in problems)
    assert any("nosuch" in p for p in problems) and any("missing.py" in p for p in problems)


def test_variants_take_every_alternative_and_the_bare_form():
    rc = _script()
    got = rc.variants("eri3d dataset --out DIR [--workers K | --scheduler ADDRESS] --x a|b")
    assert ["eri3d", "dataset", "--out", "DIR", "--workers", "K", "--x", "a"] in got
    assert ["eri3d", "dataset", "--out", "DIR", "--scheduler", "ADDRESS", "--x", "b"] in got
    assert rc.bare("eri3d dataset --verify DIR | --score DIR") == ["eri3d", "dataset", "--verify", "DIR"]
    assert ["eri3d", "dataset", "--score", "DIR"] in rc.variants("eri3d dataset --verify DIR | --score DIR")


def test_eri3d_examples_copies_the_shipped_inputs(tmp_path):
    out = tmp_path / "examples"
    result = CliRunner().invoke(app, ["examples", str(out)])
    assert result.exit_code == 0, result.output
    shipped = sorted(p.name for p in (ROOT / "assets" / "examples").iterdir())
    assert sorted(p.name for p in out.iterdir()) == shipped and "sample_track.csv" in shipped
    for name in shipped:
        assert (out / name).read_bytes() == (ROOT / "assets" / "examples" / name).read_bytes()
    assert f"eri3d animate {out / 'sample_track.csv'}" in result.output


def _blocks():
    spec = importlib.util.spec_from_file_location("readme_blocks", ROOT / "scripts" / "readme" / "blocks.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["readme_blocks"] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


def test_readme_headlines_are_those_of_their_measurement_files():
    """Each headline in the README is a copy of the one beside its measured table
    (scripts/readme/blocks.py); a table regenerated without copying its headline fails here."""
    assert _blocks().problems() == []


def test_the_staleness_check_catches_an_edited_headline_and_a_missing_block(tmp_path):
    blocks = _blocks()
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    stale = tmp_path / "README.md"
    stale.write_text(text.replace("<!-- demo-headline:start -->\n", "<!-- demo-headline:start -->\nedited "))
    assert any("demo headline differs" in p for p in blocks.problems(stale))
    gone = tmp_path / "gone.md"
    gone.write_text(text.replace("<!-- photo-headline:start -->", "").replace("<!-- photo-headline:end -->", ""))
    assert any("no photo-headline block" in p for p in blocks.problems(gone))
    extra = tmp_path / "extra.md"
    extra.write_text(text + "\n<!-- nosuch-headline:start -->\nx\n<!-- nosuch-headline:end -->\n")
    assert any("'nosuch' is not a block" in p for p in blocks.problems(extra))
    # copying repairs the edited one
    blocks.copy_headlines(stale)
    assert blocks.problems(stale) == []


def test_replace_block_appends_then_rewrites(tmp_path):
    blocks = _blocks()
    f = tmp_path / "t.md"
    blocks.replace_block(f, "x", "one")
    blocks.replace_block(f, "x", "two")
    assert f.read_text().count("<!-- x:start -->") == 1 and blocks.find_block(f.read_text(), "x") == "two"
