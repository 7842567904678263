"""Bad input fails fast: every option and path is checked before any baking, rendering,
tracking or sample is made, with eri3d's one line (``eri3d: error: ...``, exit status 2),
and a failed run leaves no output folder behind.

Each case runs the real command in this process with the expensive work replaced by a
tripwire (``_WORK``): reaching it fails the case, so "fast" means "before the work", not
"under some seconds" (which a loaded machine could break)."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "assets" / "examples"
TRACK = EXAMPLES / "sample_track.csv"

_WORK = [  # (module, name): the first expensive step of each command
    ("eri3d.app.animate_cmd", "bake_wrinkle_maps"),
    ("eri3d.app.animate_cmd", "shared_renderer"),
    ("eri3d.app.from_photo", "read_photo_expression"),
    ("eri3d.app.map3d", "map_builtin"),
    ("eri3d.app.map3d", "shared_renderer"),
    ("eri3d.meshes.unwrap", "prepare_user_mesh"),
    ("eri3d.app.map2d_cmd", "map_expression"),
    ("eri3d.app.render_cmd", "shared_renderer"),
    ("eri3d.app.demo", "run_demo"),
    ("eri3d.validate.checks", "run_checks"),
    ("eri3d.dataset.run", "render_sample"),
    ("eri3d.io.detect", "FaceLandmarker"),
]


class WorkStarted(AssertionError):
    pass


@pytest.fixture
def tripwires(monkeypatch):
    import importlib

    for module, name in _WORK:

        def tripped(*args, _where=f"{module}.{name}", **kwargs):
            raise WorkStarted(f"{_where} ran before the bad input was refused")

        monkeypatch.setattr(importlib.import_module(module), name, tripped)


def _read_only(tmp: Path, monkeypatch) -> Path:
    """A folder nothing can be written into (as root, chmod does not stop writes: the
    probe and the writer's temporary files are refused by a patched ``mkstemp``)."""
    import os
    import tempfile

    folder = tmp / "readonly"
    folder.mkdir()
    folder.chmod(0o555)
    for name in ("mkstemp", "mkdtemp"):
        real = getattr(tempfile, name)

        def refuse(*args, dir=None, _real=real, **kwargs):
            if dir is not None and folder.resolve() in (Path(dir).resolve(), *Path(dir).resolve().parents):
                raise PermissionError(13, "Permission denied", os.path.join(str(dir), "tmpXXXX"))
            return _real(*args, dir=dir, **kwargs)

        monkeypatch.setattr(tempfile, name, refuse)
    return folder


def _files(tmp: Path) -> None:
    (tmp / "not_an_image.png").write_text("text")
    (tmp / "bad_track.csv").write_text("Timecode,jawOpen\n00:00:00:00.000,7\n")


def _cases():
    """(args, what the message must name) for each bad input: ``OUT`` is the output folder,
    ``TMP`` the test's folder, ``READONLY`` a folder that cannot be written."""
    tmp = Path("TMP")
    bad_image, bad_track = tmp / "not_an_image.png", tmp / "bad_track.csv"
    a, b = str(EXAMPLES / "a.png"), str(EXAMPLES / "b.png")
    animate = ["animate", str(TRACK), "--out", "OUT"]
    photo = ["animate", "--from-photo", a, "--out", "OUT"]
    map3d = ["map3d", "--out", "OUT"]
    dataset = ["dataset", "--out", "OUT"]
    return [
        (animate + ["--mode", "sum"], "--mode: 'sum'"),
        (animate + ["--size", "100"], "--size: 100"),
        (animate + ["--size", "0"], "--size: 0"),
        (animate + ["--size", "65536"], "--size: 65536"),
        (animate + ["--texture-size", "0"], "--texture-size: 0"),
        (animate + ["--texture-size", "100000"], "--texture-size: 100000"),
        (animate + ["--subdivisions", "7"], "--subdivisions: 7"),
        (animate + ["--fps", "0"], "--fps: 0"),
        (animate + ["--fps", "nan"], "--fps: nan"),
        (animate + ["--target", "nobody"], "--target: unknown identity 'nobody'"),
        (["animate", str(tmp / "missing.csv"), "--out", "OUT"], "missing.csv: no such file"),
        (["animate", str(bad_track), "--out", "OUT"], "jawOpen=7.0"),
        (["animate", str(bad_image), "--out", "OUT"], "no 'Timecode' column"),
        (photo + ["--mode", "sum"], "--mode: 'sum'"),
        (photo + ["--texture-size", "3"], "--texture-size: 3"),
        (photo + ["--subdivisions", "-1"], "--subdivisions: -1"),
        (photo + ["--floor", "2"], "--floor: 2"),
        (photo + ["--driver", "magic"], "--driver: 'magic'"),
        (["animate", "--out", "OUT"], "give a TRACK.csv or --from-photo"),
        (["wrinklemaps", "--out", "OUT", "--mode", "sum"], "--mode: 'sum'"),
        (["wrinklemaps", "--out", "OUT", "--texture-size", "0"], "--texture-size: 0"),
        (["wrinklemaps", "--out", "OUT", "--mesh-subdivisions", "9"], "--mesh-subdivisions: 9"),
        (map3d + ["--source", "nobody"], "--source: unknown identity"),
        (map3d + ["--target", "nobody"], "--target: unknown identity"),
        (map3d + ["--expression", "yawn"], "--expression: unknown expression"),
        (map3d + ["--use", "both"], "--use: 'both'"),
        (map3d + ["--size", "10"], "--size: 10"),
        (map3d + ["--size", "5000"], "--size: 5000"),
        (map3d + ["--texture-size", "0"], "--texture-size: 0"),
        (map3d + ["--subdivisions", "5"], "--subdivisions: 5"),
        (map3d + ["--frames", "global"], "--frames: only for a mesh"),
        (map3d + ["--target", str(tmp / "head.obj")], "--landmarks: a mesh --target"),
        (map3d + ["--target", str(tmp / "head.obj"), "--landmarks", "auto"], "head.obj"),
        (["map2d", a, a, b, "--out", "OUT", "--max-pixels", "0"], "--max-pixels: 0"),
        (["map2d", a, a, b, "--out", "OUT", "--max-pixels", "-5"], "--max-pixels: -5"),
        (["map2d", a, a, b, "--out", "OUT", "--max-pixels", "10"], "larger than --max-pixels"),
        (["map2d", str(bad_image), a, b, "--out", "OUT"], "not a readable image"),
        (["map2d", a, a, str(tmp / "none.png"), "--out", "OUT"], "none.png: image file not found"),
        (["map2d", a, a, b, "--points-a", str(tmp / "none.json"), "--out", "OUT"], "none.json"),
        (["render", "--out", "OUT", "--size", "1"], "--size: 1"),
        (["render", "--out", "OUT", "--supersample", "2"], "--supersample: 2"),
        (["render", "--out", "OUT", "--yaw", "nan"], "--yaw: nan"),
        (["render", "--out", "OUT", "--lights", str(tmp / "none.json")], "none.json"),
        (["render", "--out", "OUT", "--subdivisions", "4"], "--subdivisions: 4"),
        (["render", str(bad_image), "--out", "OUT"], "not_an_image.png"),
        (["track", a, "--out", str(tmp / "t.csv"), "--driver", "neutral"], "--driver: 'neutral'"),
        (["track", a, "--out", str(tmp / "t.csv"), "--fps", "0"], "--fps: 0"),
        (["track", a, "--out", str(tmp / "t.csv"), "--min-confidence", "0"], "--min-confidence: 0"),
        (["track", str(tmp / "none.mp4"), "--out", str(tmp / "t.csv")], "none.mp4: no such file"),
        (["track", a, "--out", str(tmp)], "is a folder"),
        (["track", a, "--out", "READONLY/track.csv"], "cannot write there"),
        (["validate", "--out", "OUT", "--only", "eq99"], "--only: unknown check 'eq99'"),
        (["demo", "--out", "OUT", "--size", "10"], "--size: 10"),
        (["demo", "--out", "OUT", "--mode", "sum"], "'sum' is not one of"),
        (dataset + ["--n", "0"], "--n: 0"),
        (dataset + ["--n", "-3"], "--n: -3"),
        (dataset + ["--n", "1000000000000"], "--n: 1000000000000"),
        (dataset + ["--n", "2", "--workers", "0"], "--workers: 0"),
        (dataset + ["--n", "2", "--seed", "-1"], "--seed: -1"),
        (dataset + ["--n", "2", "--scheduler", "notaurl"], "--scheduler: 'notaurl'"),
        (dataset + ["--n", "2", "--config", str(tmp / "none.json")], "none.json"),
        (dataset + ["--n", "2", "--workers", "2", "--scheduler", "tcp://x:1"], "not both"),
        (["dataset"], "exactly one of"),
        (["dataset", "--verify", str(tmp / "nothing")], "no dataset.json"),
        (["dataset", "--score", str(tmp)], "no dataset.json"),
        (["render", "--out", str(bad_image)], "exists and is not a folder"),
        (["render", "--out", "READONLY/out"], "cannot create or write the output folder"),
    ]


CASES = _cases()


@pytest.mark.parametrize("args, named", CASES, ids=[" ".join(a[:1] + a[2:5] if len(a) > 2 else a) for a, _ in CASES])
def test_bad_input_is_refused_in_one_line_before_any_work(args, named, tmp_path, tripwires, monkeypatch):
    readonly = _read_only(tmp_path, monkeypatch)
    _files(tmp_path)
    out = tmp_path / "out"
    args = [
        str(out) if a == "OUT" else a.replace("READONLY", str(readonly)).replace("TMP", str(tmp_path)) for a in args
    ]
    result = CliRunner().invoke(app, args)
    lines = result.stderr.strip().splitlines()
    assert result.exit_code == 2, (args, result.output, result.exception)
    assert not isinstance(result.exception, WorkStarted), result.exception
    assert len(lines) == 1 and lines[0].startswith("eri3d: error: "), (args, result.stderr)
    assert named in lines[0], (args, lines[0])
    assert not result.stdout.strip(), result.stdout
    assert not out.exists(), f"{args}: left {out} behind"
    assert not any(readonly.iterdir()), f"{args}: left {list(readonly.iterdir())} behind"


def test_a_run_that_fails_after_it_started_leaves_no_output_folder(tmp_path, monkeypatch):
    """Input that only the work can find bad (here: the bake fails) and Ctrl-C: the output
    folder the run created is removed again."""
    from eri3d.errors import InputError

    def failing(*args, **kwargs):
        raise InputError("the bake found something wrong")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    for fake, code in ((failing, 2), (interrupted, 130)):
        monkeypatch.setattr("eri3d.app.animate_cmd.bake_wrinkle_maps", fake)
        out = tmp_path / "new" / "out"
        result = CliRunner().invoke(app, ["animate", str(TRACK), "--out", str(out)])
        assert result.exit_code == code, result.output
        assert not (tmp_path / "new").exists()
