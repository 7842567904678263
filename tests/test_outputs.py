"""The one writer of results (eri3d.io.outputs.OutputFolder) and the commands that use it:
a bad output folder fails before any work, an interrupted run leaves nothing half done,
and a run interrupted while committing is completed by the next one."""

import os

import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.app import cli
from eri3d.errors import InputError
from eri3d.io.outputs import OutputFolder


def test_a_folder_that_cannot_be_created_is_refused_at_once(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    with pytest.raises(InputError, match="cannot create or write the output folder"):
        OutputFolder(blocker / "out")
    with pytest.raises(InputError, match="exists and is not a folder"):
        OutputFolder(blocker)


def test_demo_with_a_bad_out_fails_before_rendering(tmp_path, monkeypatch):
    import eri3d.app.demo as demo

    def boom(*args, **kwargs):  # pragma: no cover - must not be reached
        raise AssertionError("rendering started before the output folder was checked")

    monkeypatch.setattr(demo, "run_demo", boom)
    (tmp_path / "file.txt").write_text("x")
    result = CliRunner().invoke(cli.app, ["demo", "--quick", "--out", str(tmp_path / "file.txt" / "out")])
    assert result.exit_code == 2 and "cannot create or write the output folder" in result.output


def test_an_interrupted_demo_leaves_the_folder_as_it_was(tmp_path, monkeypatch):
    import eri3d.app.demo as demo

    out = tmp_path / "out"
    out.mkdir()
    (out / "index.html").write_text("old report")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(demo, "run_demo", interrupted)
    result = CliRunner().invoke(cli.app, ["demo", "--quick", "--out", str(out)])
    assert result.exit_code == 130 and "interrupted" in result.output
    assert (out / "index.html").read_text() == "old report"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging folder left


def test_a_commit_cut_short_leaves_no_index_and_the_next_run_completes(tmp_path, monkeypatch):
    out = tmp_path / "out"
    folder = OutputFolder(out, last="index.html")
    for name in ("a.png", "b.csv"):
        folder.write_text(name, name)
    folder.write_text("index.html", "report")
    real, calls = os.replace, []

    def flaky(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise OSError("power lost")
        real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OSError):
        folder.commit()
    monkeypatch.setattr(os, "replace", real)
    assert (out / "a.png").exists() and not (out / "index.html").exists()  # incomplete: no index
    again = OutputFolder(out, last="index.html")  # the next run removes the stale staging folder
    for name in ("a.png", "b.csv", "index.html"):
        again.write_text(name, name)
    again.commit()
    assert sorted(p.name for p in out.iterdir()) == ["a.png", "b.csv", "index.html"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_protected_inputs_are_never_written(tmp_path):
    src = tmp_path / "B.png"
    src.write_bytes(b"input")
    folder = OutputFolder(tmp_path, protect=[src])
    with pytest.raises(InputError, match="refusing to overwrite an input file"):
        folder.write_png("B.png", np.zeros((4, 4, 3), np.float32))
    folder.abort()
    assert src.read_bytes() == b"input"


def test_a_failed_run_removes_the_folders_it_created(tmp_path):
    out = tmp_path / "new" / "deeper" / "out"
    folder = OutputFolder(out)
    folder.write_text("a.txt", "a")
    folder.abort()
    assert list(tmp_path.iterdir()) == []  # out, deeper and new were made by the run: all gone


def test_a_failed_run_leaves_an_existing_folder_and_its_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    folder = OutputFolder(out / "sub")
    folder.abort()
    assert sorted(p.name for p in out.iterdir()) == ["old.txt"]  # sub (made) gone, out (there) kept
    folder = OutputFolder(out)
    folder.write_text("new.txt", "new")
    folder.abort()
    assert sorted(p.name for p in out.iterdir()) == ["old.txt"]


def test_abort_keeps_a_folder_that_others_wrote_into(tmp_path):
    out = tmp_path / "out"
    folder = OutputFolder(out)
    (out / "theirs.txt").write_text("x")  # written meanwhile by someone else
    folder.abort()
    assert (out / "theirs.txt").read_text() == "x"


def test_abort_can_keep_named_diagnostics(tmp_path):
    out = tmp_path / "out"
    folder = OutputFolder(out, last="scores.json")
    folder.write_text("fit_report.json", "{}")
    folder.write_text("fit.png", "png")
    folder.write_text("texture.png", "half done")
    kept = folder.abort(keep=("fit_report.json", "fit.png", "not_written.txt"))
    assert kept == [out / "fit_report.json", out / "fit.png"]
    assert sorted(p.name for p in out.iterdir()) == ["fit.png", "fit_report.json"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging folder left


def test_commands_that_fail_leave_no_output_folder(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_text("not an image")
    out = tmp_path / "out"
    result = CliRunner().invoke(cli.app, ["map2d", str(bad), str(bad), str(bad), "--out", str(out)])
    assert result.exit_code == 2 and "not a readable image" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.png"]


def test_the_last_file_is_moved_last_whatever_order_it_was_written_in(tmp_path, monkeypatch):
    from pathlib import Path

    folder = OutputFolder(tmp_path / "out", last="index.html")
    folder.write_text("index.html", "report")  # written first
    folder.write_text("a.png", "a")
    moved, real = [], os.replace

    def recording(src, dst):
        moved.append(Path(dst).name)
        real(src, dst)

    monkeypatch.setattr(os, "replace", recording)
    folder.commit()
    assert moved == ["a.png", "index.html"]


def test_an_os_error_names_the_file_not_its_temporary(tmp_path, monkeypatch):
    import errno

    from eri3d.io import images

    real = os.fdopen

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fdopen", lambda fd, *a, **k: Full(real(fd, *a, **k)))
    with pytest.raises(OSError) as info:
        images.write_text(tmp_path / "report.json", "{}")
    assert (info.value.errno, info.value.filename) == (errno.ENOSPC, str(tmp_path / "report.json"))
    assert list(tmp_path.iterdir()) == []  # and no temporary file is left


def test_every_output_file_and_its_folder_are_fsynced(tmp_path, monkeypatch):
    """One writer for everything (eri3d.io.atomic): the image writers and OutputFolder
    fsync each file before its rename and the folder after it."""
    from pathlib import Path

    from eri3d.io import images

    if not Path("/proc/self/fd").is_dir():  # pragma: no cover - Linux only
        pytest.skip("needs /proc/self/fd to name the synced files")
    synced, real = [], os.fsync

    def recording(fd):
        synced.append(os.readlink(f"/proc/self/fd/{fd}"))
        real(fd)

    monkeypatch.setattr(os, "fsync", recording)
    images.write_text(tmp_path / "alone.json", "{}")
    assert any(Path(p).name.startswith(".alone.json.") for p in synced)  # the file, before its rename
    assert synced[-1] == str(tmp_path)  # the folder, after it
    synced.clear()
    folder = OutputFolder(tmp_path / "out")
    folder.write_text("a.txt", "a")
    folder.write_png("b.png", np.zeros((4, 4, 3), np.float32))
    staged = {Path(p).name for p in synced}
    assert any(n.startswith(".a.txt.") for n in staged) and any(n.startswith(".b.png.") for n in staged)
    folder.commit()
    assert synced[-1] == str(tmp_path / "out")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.txt", "b.png"]
