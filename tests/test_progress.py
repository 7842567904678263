"""Progress wherever a person waits (eri3d.app.progress): a live bar on a terminal, one
plain line per stage when stderr is a pipe or a log, nothing with --quiet; tables printed
whole when stdout is not a terminal."""

import io

from rich.console import Console
from rich.table import Table

from eri3d.app import commands
from eri3d.app.progress import Progress


def _console(terminal: bool) -> tuple[Console, io.StringIO]:
    buf = io.StringIO()
    return Console(file=buf, force_terminal=terminal, width=100), buf


def test_piped_progress_prints_one_line_per_stage():
    console, buf = _console(False)
    with Progress("map3d", total=3, console=console) as p:
        for stage in ("mapping", "writing", "rendering"):
            p.begin(stage)
    lines = buf.getvalue().splitlines()
    assert [line.split(" (")[0] for line in lines] == [
        "eri3d map3d: [1/3] mapping",
        "eri3d map3d: [2/3] writing",
        "eri3d map3d: [3/3] rendering",
    ]
    assert all(line.endswith(" s)") for line in lines)


def test_piped_steps_are_throttled_but_the_last_is_always_shown():
    console, buf = _console(False)
    with Progress("animate", total=101, every=1e9, console=console) as p:
        p.begin("baking")
        for k in range(100):
            p.advance(f"frame {k + 1}")
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2 and lines[0].startswith("eri3d animate: [1/101] baking")
    assert lines[1].startswith("eri3d animate: [101/101] frame 100")
    console, buf = _console(False)
    with Progress("demo", total=4, every=0, console=console) as p:
        for k in range(4):
            p.advance(f"step {k}")
    assert len(buf.getvalue().splitlines()) == 4


def test_a_terminal_gets_a_live_bar_not_lines():
    console, buf = _console(True)
    with Progress("map3d", total=2, console=console) as p:
        p.begin("mapping")
        p.begin("rendering")
    text = buf.getvalue()
    assert "rendering" in text and "2/2" in text and "eri3d map3d: [" not in text


def test_quiet_shows_nothing(monkeypatch):
    monkeypatch.setattr(commands, "verbosity", commands.QUIET)
    for terminal in (False, True):
        console, buf = _console(terminal)
        with Progress("map3d", total=1, console=console) as p:
            p.begin("mapping")
        assert buf.getvalue() == ""


def test_a_piped_table_keeps_every_cell_whole(capsys):
    table = Table(title="scores")
    for name in ["expression", "region"] + [f"PSNR gain column {i}" for i in range(10)]:
        table.add_column(name)
    table.add_row("smile", "face", *[f"22.{i}1 ± 0.{i}3" for i in range(10)])
    commands.show_table(table)  # capsys: stdout is not a terminal
    out = capsys.readouterr().out
    assert "…" not in out and all(f"22.{i}1 ± 0.{i}3" in out for i in range(10))
    assert max(len(line) for line in out.splitlines()) > 200
