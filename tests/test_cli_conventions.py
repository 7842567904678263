"""What every ``eri3d`` command shares: help on every option, --quiet / --verbose, and the
exit codes 0 (success), 2 (bad input or usage), 130 (interrupted)."""

import pytest
import typer
from typer.testing import CliRunner

from eri3d.app import cli
from eri3d.app.cli import app

GROUP = typer.main.get_command(app)
COMMANDS = sorted(GROUP.commands)


def test_the_commands_exist():
    assert {"demo", "map2d", "map3d", "render"} <= set(COMMANDS)


@pytest.mark.parametrize("name", COMMANDS)
def test_every_option_and_argument_has_help(name):
    command = GROUP.commands[name]
    assert command.help and command.help.strip()
    missing = [p.name for p in command.params if not (getattr(p, "help", None) or "").strip()]
    assert not missing, f"eri3d {name}: no --help text for {missing}"
    result = CliRunner().invoke(app, [name, "--help"])
    assert result.exit_code == 0


def test_global_options_have_help():
    options = [p for p in GROUP.params if p.param_type_name == "option"]
    assert {"--version", "--quiet", "--verbose"} <= {o for p in options for o in p.opts}
    assert all((p.help or "").strip() for p in options)


def test_quiet_silences_and_verbose_details(tmp_path):
    args = ["render", "--size", "16", "--supersample", "1", "--subdivisions", "0", "--texture-size", "16"]
    normal = CliRunner().invoke(app, [*args, "-o", str(tmp_path / "a")])
    quiet = CliRunner().invoke(app, ["--quiet", *args, "-o", str(tmp_path / "b")])
    verbose = CliRunner().invoke(app, ["--verbose", *args, "-o", str(tmp_path / "c")])
    assert normal.exit_code == quiet.exit_code == verbose.exit_code == 0
    assert "wrote" in normal.stdout and normal.stderr == ""
    assert quiet.stdout == "" and quiet.stderr == "" and (tmp_path / "b" / "render.png").is_file()
    assert "wrote" in verbose.stdout and "eri3d: rendering 16x16" in verbose.stderr
    both = CliRunner().invoke(app, ["--quiet", "--verbose", *args])
    assert both.exit_code == 2 and "exclude each other" in both.output


def test_quiet_keeps_errors(tmp_path):
    result = CliRunner().invoke(app, ["-q", "render", "--size", "1", "-o", str(tmp_path)])
    assert result.exit_code == 2 and "eri3d: error: --size: 1" in result.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["no-such-command"],
        ["render", "--size", "many"],
        ["render", "--no-such-option"],
        ["demo", "--mode", "sum"],
        ["map2d"],
        ["map2d", "a.png", "b.png", "c.png", "--out", "o", "--max-pixels", "0"],
        ["--quiet", "--verbose", "render"],
    ],
)
def test_usage_errors_are_one_line_and_exit_2(args):
    """A usage error is eri3d's one line naming the option, not click's usage block."""
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("eri3d: error: "), result.stderr
    assert "Usage:" not in result.output and "Traceback" not in result.output


def test_interrupt_exits_130_and_writes_nothing(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("eri3d.app.render_cmd.Scene.render", interrupted)
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["render", "--size", "16", "--subdivisions", "0", "-o", str(out)])
    assert result.exit_code == cli.EXIT_INTERRUPTED == 130
    assert "eri3d: interrupted" in result.stderr
    assert not out.exists() and not list(tmp_path.glob(".eri3d-partial-*"))  # the folder it made is gone


def test_no_opengl_exits_1_with_what_to_install(tmp_path, monkeypatch):
    from eri3d.errors import RenderingUnavailableError

    def unavailable(*args, **kwargs):
        raise RenderingUnavailableError("no EGL: apt-get install libegl1")

    monkeypatch.setattr("eri3d.app.render_cmd.shared_renderer", unavailable)
    result = CliRunner().invoke(app, ["render", "--size", "16", "--subdivisions", "0", "-o", str(tmp_path / "o")])
    assert result.exit_code == cli.EXIT_UNAVAILABLE == 1
    assert "eri3d: error: no EGL: apt-get install libegl1" in result.stderr and "Traceback" not in result.output
