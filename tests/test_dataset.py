"""``eri3d dataset``: synthetic ground-truth sets that are the same bytes whatever made them,
survive being killed, catch corruption, validate against their schema, and score the
paper's claim. Tiny settings (64 px, subdivision 1, 256-texel skins) keep it quick."""

import copy
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.dataset import config as dconfig
from eri3d.dataset import layout
from eri3d.dataset.config import load_config, resolve_config
from eri3d.dataset.run import generate
from eri3d.dataset.sample import (
    ARRAY_DOC,
    draw_parameters,
    render_sample,
    sample_seed,
    wrinkled_mesh,
)
from eri3d.dataset.score import score
from eri3d.dataset.verify import verify
from eri3d.errors import InputError

ROOT = Path(__file__).resolve().parent.parent
N, SEED = 5, 11
TINY = {
    "resolution": 64,
    "subdivisions": 1,
    "texture_size": 256,
    "passes": ["uv", "normal", "depth"],
    "expression": {"random_probability": 0.4},
    "lights": {"point_probability": 0.3, "b_differs_probability": 0.3},
}

pytestmark = pytest.mark.gl


def tree(root: Path) -> dict[str, bytes]:
    """Every file of a set (but the lock and scores), by relative path."""
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != layout.LOCK and layout.TMP not in p.parts and "scores" not in p.parts
    }


def assert_same_set(made: Path, reference: Path) -> None:
    a, b = tree(made), tree(reference)
    assert sorted(a) == sorted(b)
    differ = [k for k in a if a[k] != b[k]]
    assert not differ, f"files differ: {differ}"


@pytest.fixture(scope="module")
def cfg():
    return resolve_config(copy.deepcopy(TINY))


@pytest.fixture(scope="module")
def reference(tmp_path_factory, cfg):
    """The set made in this process, one sample after the other."""
    out = tmp_path_factory.mktemp("reference") / "set"
    report = generate(out, N, SEED, cfg, workers=1)
    assert (report.made, report.kept) == (N, 0)
    return out


# --- config ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "raw, named",
    [
        ({"lights": {"cout": 2}}, "'lights.cout'"),
        ({"resolutoin": 64}, "'resolutoin'"),
        ({"lights": {"count": [1, 9]}}, "'lights.count'"),
        ({"camera": {"yaw_deg": [30, -30]}}, "'camera.yaw_deg'"),
        ({"camera": {"yfov_deg": "wide"}}, "'camera.yfov_deg'"),
        ({"resolution": 64.5}, "'resolution'"),
        ({"shading": "phong"}, "'shading'"),
        ({"identity": {"tones": ["green"]}}, "'identity.tones'"),
        ({"expression": {"random_probability": 1.5}}, "'expression.random_probability'"),
        ({"eri": {"filtering": "yes"}}, "'eri.filtering'"),
        ({"camera": 3}, "'camera'"),
        ({"texture_space": "yes"}, "'texture_space'"),
    ],
)
def test_bad_config_error_names_the_key(raw, named):
    with pytest.raises(InputError) as err:
        resolve_config(raw, source="my.json")
    assert named in str(err.value) and "my.json" in str(err.value)
    assert "expected" in str(err.value) or "valid keys" in str(err.value)


def test_config_files_json_and_toml_and_the_cli_name_the_bad_key(tmp_path):
    (tmp_path / "c.toml").write_text("resolution = 96\n[camera]\nyaw_deg = [-5, 5]\n")
    cfg = load_config(tmp_path / "c.toml")
    assert cfg["resolution"] == 96 and cfg["camera"]["yaw_deg"] == [-5.0, 5.0]
    assert cfg["lights"] == dconfig.default_config()["lights"]
    (tmp_path / "bad.json").write_text(json.dumps({"lights": {"intensity": [0.2, 99]}}))
    result = CliRunner().invoke(
        app, ["dataset", "--out", str(tmp_path / "o"), "--n", "1", "--config", str(tmp_path / "bad.json")]
    )
    assert result.exit_code == 2
    assert "'lights.intensity'" in result.output and "bad.json" in result.output
    assert not (tmp_path / "o").exists()  # refused before any work


def test_blendshape_names_match_the_face_model():
    from eri3d.faces import load_face_model

    assert tuple(dconfig.BLENDSHAPES) == load_face_model().blendshape_names


# --- parameters -------------------------------------------------------------------------------


def test_sample_seed_depends_only_on_master_seed_and_index():
    seeds = [sample_seed(SEED, i) for i in range(200)]
    assert len(set(seeds)) == 200 and all(0 <= s < 2**53 for s in seeds)
    assert sample_seed(SEED, 7) == seeds[7] and sample_seed(SEED + 1, 7) != seeds[7]


def test_parameters_stay_inside_the_configured_ranges(cfg):
    c = resolve_config({"lights": {"count": [2, 4], "max_total_intensity": 1.0}, "camera": {"yaw_deg": [-5, 30]}})
    for i in range(40):
        p = draw_parameters(c, sample_seed(3, i))
        assert -5 <= p["camera"]["yaw_deg"] <= 30
        lights = p["lights_a"]["lights"]
        assert 2 <= len(lights) <= 4 and sum(li["irradiance"] for li in lights) <= 1.0 + 1e-12
        for who in ("identity_a", "identity_b"):
            ident = p[who]
            assert 0.5 <= ident["macros"]["age"] <= 1.0 and ident["tone"] in c["identity"]["tones"]
            assert all(0.1 <= w <= 0.6 for w in ident["shape"].values())
        assert all(0 < w <= 1 for w in p["expression"]["weights"].values())
        assert p["expression"]["label"] in [*c["expression"]["presets"], "random"]
        assert json.loads(json.dumps(p)) == p  # plain JSON, exactly


def test_each_topic_draws_from_its_own_stream():
    """Changing the lights' distribution leaves the people, expression and camera as drawn."""
    base = resolve_config({})
    other = resolve_config({"lights": {"count": 4, "color_saturation": 0.5}})
    for i in range(5):
        p, q = draw_parameters(base, sample_seed(1, i)), draw_parameters(other, sample_seed(1, i))
        for key in ("identity_a", "identity_b", "expression", "camera"):
            assert p[key] == q[key]
        assert p["lights_a"] != q["lights_a"]


def test_wrinkle_depth_scale_interpolates_the_models_wrinkles():
    from eri3d.faces import load_face_model

    model = load_face_model()
    w = {"browInnerUp": 0.9, "mouthSmileLeft": 0.8}
    full = model.mesh("default", w, subdivisions=1)
    smooth = model.mesh("default", w, wrinkles=False, subdivisions=1)
    assert np.array_equal(wrinkled_mesh(model, "default", w, 1.0, 1, None).vertices, full.vertices)
    half = wrinkled_mesh(model, "default", w, 0.5, 1, None)
    np.testing.assert_allclose(half.vertices, 0.5 * (full.vertices + smooth.vertices), atol=1e-12)
    assert np.abs(full.vertices - smooth.vertices).max() > 1e-4  # the wrinkles are there to scale


# --- one sample ----------------------------------------------------------------------------------


def test_sample_arrays_are_documented_lossless_and_readable_with_numpy(reference):
    record = layout.read_manifest(reference).records[0]
    folder = reference / layout.sample_folder(0)
    assert json.loads((folder / "parameters.json").read_text()) == record["parameters"]
    with np.load(folder / "arrays.npz") as s:
        names = set(s.files)
        patterns = {k.replace("<X>", x) for k in ARRAY_DOC for x in ("A", "A_prime", "B", "B_prime_true")}
        assert names == patterns
        for key in ("A", "A_prime", "B", "B_prime_true", "B_g", "B_prime_image_eri"):
            assert s[key].dtype == np.float32 and s[key].shape == (64, 64, 3)
        assert s["face"].dtype == bool and s["face"].any()
        assert s["landmarks_2d_A"].shape == (68, 2) and s["landmarks_3d_B"].shape == (68, 3)
        assert s["uv_A"].shape == (64, 64, 2) and s["normal_B"].shape == (64, 64, 3) and s["depth_A"].shape == (64, 64)
        # Step 5 in single mode, exactly: B' = R * B_g
        np.testing.assert_allclose(s["B_prime_image_eri"], s["B_g"] * s["eri_image"][..., None], rtol=1e-6)
        # the landmarks' 3D points project to their 2D points
        from eri3d.dataset.sample import scene_of

        cam = scene_of(record["parameters"], "lights_a").camera
        xy, _ = cam.project(s["landmarks_3d_A"].astype(np.float64))
        np.testing.assert_allclose(xy, s["landmarks_2d_A"], atol=1e-3)


def test_rendering_from_the_stored_parameters_gives_the_stored_arrays(reference):
    record = layout.read_manifest(reference).records[2]
    params = json.loads((reference / layout.sample_folder(2) / "parameters.json").read_text())
    again = render_sample(params)
    with np.load(reference / layout.sample_folder(2) / "arrays.npz") as s:
        for key in ("A_prime", "B_prime_true", "B_prime_image_eri", "region"):
            assert np.array_equal(s[key], again[key]), key
    assert record["seed"] == params["seed"] == sample_seed(SEED, 2)


def test_a_face_out_of_the_picture_is_an_error_naming_the_sample_and_the_camera_keys(tmp_path):
    from eri3d.dataset.run import produce_sample

    close = resolve_config({**TINY, "camera": {"distance": 0.3, "yfov_deg": 5.0}})
    with pytest.raises(InputError, match=r"sample 000003 \(seed \d+\).*camera\.distance"):
        produce_sample(str(tmp_path), close, SEED, 3)


def test_pbr_samples_are_decoded_linear_light_and_score(tmp_path):
    from eri3d.dataset.run import produce_sample
    from eri3d.dataset.score import score_sample

    pbr = resolve_config({**TINY, "shading": "pbr", "passes": []})
    record, _ = produce_sample(str(tmp_path), pbr, SEED, 0)
    with np.load(tmp_path / layout.sample_folder(0) / "arrays.npz") as s:
        truth = s["B_prime_true"]
        assert truth.dtype == np.float32 and 0.0 <= truth.min() and truth.max() <= 1.0
        codes = (truth ** (1 / 2.2) * 255)[s["face"]]  # pyrender's 8-bit gamma-2.2 output, decoded
        np.testing.assert_allclose(codes, np.round(codes), atol=2e-3)
    rows = score_sample(tmp_path, record)
    assert rows and all(r["shading"] == "pbr" and np.isfinite(r["psnr_image_eri"]) for r in rows)


# --- the set: determinism, resume, corruption -----------------------------------------------------


def test_same_seed_same_bytes_with_two_worker_processes(reference, cfg, tmp_path):
    report = generate(tmp_path / "set", N, SEED, cfg, workers=2)
    assert report.made == N and len(report.peak_rss_mb) == 2  # both processes worked
    assert_same_set(tmp_path / "set", reference)


def test_resume_after_sigkill_completes_the_same_set(reference, cfg, tmp_path):
    import psutil

    out = tmp_path / "set"
    (tmp_path / "tiny.json").write_text(json.dumps(TINY))
    cmd = [sys.executable, "-m", "eri3d", "dataset", "--out", str(out), "--n", str(N), "--seed", str(SEED)]
    cmd += ["--workers", "2", "--config", str(tmp_path / "tiny.json")]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not layout.read_manifest(out).records and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.02)
        workers = psutil.Process(proc.pid).children(recursive=True)
        os.kill(proc.pid, signal.SIGKILL)  # mid-run: one sample recorded, others being written
        proc.wait()
        _, alive = psutil.wait_procs(workers, timeout=15)
        assert not alive, "worker processes outlived the killed run"
    finally:
        if proc.poll() is None:
            proc.kill()
    made_before = len(layout.read_manifest(out).records)
    assert 1 <= made_before < N
    assert not verify(out).ok
    report = generate(out, N, SEED, cfg, workers=1)
    assert report.kept == made_before and report.made == N - made_before
    assert_same_set(out, reference)
    assert verify(out).ok


def test_corrupt_file_is_named_by_verify_and_regenerated_on_resume(reference, cfg, tmp_path):
    out = tmp_path / "set"
    shutil.copytree(reference, out)
    victim = out / layout.sample_folder(1) / "arrays.npz"
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0xFF
    victim.write_bytes(bytes(data))
    with open(out / layout.MANIFEST, "ab") as fh:  # a torn last line, as after a power loss
        fh.write(b'{"index": 3, "id": "0000')
    report = verify(out)
    assert any(p.startswith("samples/000001/arrays.npz") and "sha256" in p for p in report.problems)
    assert any("manifest.jsonl line" in p for p in report.problems)
    result = CliRunner().invoke(app, ["dataset", "--verify", str(out)])
    assert result.exit_code == 2 and "samples/000001/arrays.npz" in result.output
    again = generate(out, N, SEED, cfg, workers=1)
    assert (again.made, again.kept) == (1, N - 1)
    assert_same_set(out, reference)
    result = CliRunner().invoke(app, ["dataset", "--verify", str(out)])
    assert result.exit_code == 0 and f"{N} samples" in result.output


def test_a_folder_of_another_set_or_of_other_files_is_refused(reference, cfg, tmp_path):
    out = tmp_path / "set"
    shutil.copytree(reference, out)
    with pytest.raises(InputError, match="--seed"):
        generate(out, N, SEED + 1, cfg)
    with pytest.raises(InputError, match="another config"):
        generate(out, N, SEED, resolve_config({**TINY, "resolution": 96}))
    with pytest.raises(InputError, match="at least"):
        generate(out, N - 1, SEED, cfg)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "holiday.jpg").write_bytes(b"\xff\xd8")
    with pytest.raises(InputError, match="holiday.jpg"):
        generate(tmp_path / "other", 1, SEED, cfg)


# --- manifest, card -------------------------------------------------------------------------


def test_manifest_records_validate_against_the_shipped_schema(reference):
    schema = json.loads((ROOT / "eri3d" / "dataset" / "manifest.schema.json").read_text())
    assert json.loads((reference / layout.SCHEMA).read_text()) == schema
    lines = (reference / layout.MANIFEST).read_text().splitlines()
    assert [json.loads(line)["index"] for line in lines] == list(range(N))
    for line in lines:
        record = json.loads(line)
        jsonschema.validate(record, schema, cls=jsonschema.Draft202012Validator)
        assert record["generator"] == layout.GENERATOR and record["seed"] == sample_seed(SEED, record["index"])
    bad = json.loads(lines[0])
    bad["files"][0]["sha256"] = "not-a-hash"
    del bad["seed"]
    problems = layout.schema_problems(bad)
    assert any("sha256" in p for p in problems) and any("seed" in p for p in problems)


def test_dataset_card_lists_the_distributions_and_shows_the_first_samples(reference, cfg):
    card = (reference / layout.CARD).read_text()
    for key, _ in dconfig.flat_keys():
        assert f"`{key}`" in card
    assert "numpy.load" in card and "contact_sheet.png" in card
    from eri3d.io.images import read_image

    sheet = read_image(reference / layout.CONTACT_SHEET)
    assert sheet.shape[0] > N * 100 and sheet.std() > 0.05
    assert json.loads((reference / layout.CONFIG).read_text()) == cfg


# --- Dask -------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_dask_local_cluster_makes_the_same_files(reference, tmp_path):
    """``--scheduler ADDRESS`` on a LocalCluster of 2 worker processes: each renders with its
    own context and writes into the shared folder; the set is byte-identical."""
    distributed = pytest.importorskip("distributed")
    (tmp_path / "tiny.json").write_text(json.dumps(TINY))
    args = ["dataset", "--out", str(tmp_path / "set"), "--n", str(N), "--seed", str(SEED)]
    args += ["--config", str(tmp_path / "tiny.json")]
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None, silence_logs=40
    ) as cluster:
        result = CliRunner().invoke(app, [*args, "--scheduler", cluster.scheduler_address])
    assert result.exit_code == 0, result.output
    assert f"{N} made" in result.output
    assert_same_set(tmp_path / "set", reference)


# --- score ------------------------------------------------------------------------------------------


def test_score_gives_per_expression_means_with_intervals_and_plots(reference, tmp_path):
    out = tmp_path / "set"
    shutil.copytree(reference, out)
    report = score(out)
    labels = {r["label"] for r in report.rows}
    assert {(e["label"], e["region"]) for e in report.summary} >= {(lab, "face") for lab in labels | {"all"}}
    everything = next(e for e in report.summary if e["label"] == "all" and e["region"] == "face")
    faces = [r for r in report.rows if r["region"] == "face"]
    assert everything["n"] == len(faces) == N
    mean, lo, hi = everything["psnr_gain_image_eri"]
    assert mean == pytest.approx(np.mean([r["psnr_image_eri"] - r["psnr_geometric"] for r in faces]))
    assert lo < mean < hi
    assert {p.name for p in report.written} == {
        "per_sample.csv",
        "summary.csv",
        "summary.json",
        "summary.md",
        "scores.png",
    }
    assert verify(out).ok  # scoring adds nothing the verification objects to
    result = CliRunner().invoke(app, ["dataset", "--score", str(out)])
    assert result.exit_code == 0 and "summary.md" in result.output


# --- faults: temporaries, extra files, tampering, disk full, a run in progress ---------------------


def _verify_cli(out: Path):
    return CliRunner().invoke(app, ["dataset", "--verify", str(out)])


def test_a_kill_during_the_final_writes_leaves_temporaries_only_inside_tmp(reference, cfg, tmp_path, monkeypatch):
    out = tmp_path / "set"
    shutil.copytree(reference, out)
    real = os.replace

    def killed(src, dst):  # the run dies just before the card's rename
        if Path(dst).name == layout.CARD:
            raise KeyboardInterrupt
        real(src, dst)

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        generate(out, N, SEED, cfg)
    monkeypatch.setattr(os, "replace", real)
    assert [p.name for p in out.iterdir() if p.name.endswith(".tmp") and p.name != layout.TMP] == []  # none at the top
    assert any(p.name.startswith(layout.CARD) for p in (out / layout.TMP).iterdir())
    assert any(p.startswith(layout.TMP) for p in verify(out).problems)
    # an older version's temporary at the top: flagged, and removed by the next run
    (out / f".{layout.CONTACT_SHEET}.4242.tmp").write_bytes(b"half a png")
    assert any(p.startswith(f".{layout.CONTACT_SHEET}.4242.tmp: not part") for p in verify(out).problems)
    report = generate(out, N, SEED, cfg)
    assert report.kept == N and report.removed == [f".{layout.CONTACT_SHEET}.4242.tmp"]
    assert verify(out).ok
    assert_same_set(out, reference)


def test_write_atomically_keeps_the_old_bytes_when_killed_mid_write(tmp_path, monkeypatch):
    target = tmp_path / layout.CARD
    target.write_bytes(b"old card")
    from eri3d.io import atomic

    real = atomic.write_durably

    def torn(path, data, **kwargs):  # half the bytes reach the disk, then the process dies
        real(path, data[: len(data) // 2], **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic, "write_durably", torn)
    with pytest.raises(KeyboardInterrupt):
        layout.write_atomically(target, b"the new card, longer")
    assert target.read_bytes() == b"old card"
    assert sorted(p.name for p in tmp_path.iterdir()) == [layout.TMP, layout.CARD]


def test_sample_files_and_folders_are_fsynced_before_they_count(cfg, tmp_path, monkeypatch):
    """Power-loss safety: every sample file, its folder and ``samples/`` are fsync'ed before
    the record is appended, and the manifest after it."""
    synced: list[str] = []
    real = os.fsync

    def recording(fd):
        synced.append(os.readlink(f"/proc/self/fd/{fd}"))
        real(fd)

    if not Path("/proc/self/fd").is_dir():  # pragma: no cover - Linux only
        pytest.skip("needs /proc/self/fd to name the synced files")
    monkeypatch.setattr(os, "fsync", recording)
    out = tmp_path / "set"
    generate(out, 1, SEED, cfg)
    record = layout.read_manifest(out).records[0]
    names = [Path(e["path"]).name for e in record["files"]]
    stage = [Path(p) for p in synced if f"/{layout.TMP}/000000-" in p]
    assert {p.name for p in stage if p.parent.name.startswith("000000-")} == set(names)  # every file
    assert any(p.name.startswith("000000-") and p.parent.name == layout.TMP for p in stage)  # its folder
    assert str(out / layout.SAMPLES) in synced
    last_file = max(i for i, p in enumerate(synced) if f"/{layout.TMP}/000000-" in p)
    assert str(out / layout.MANIFEST) in synced[last_file:]


def test_extra_files_in_samples_are_named_by_verify_and_removed_on_resume(reference, cfg, tmp_path):
    out = tmp_path / "set"
    shutil.copytree(reference, out)
    extra = ["samples/000002/notes.txt", "samples/000002/sub/deep.txt", "samples/stray.txt", "samples/000099/x.png"]
    for rel in extra:
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text("not part of the set")
    problems = verify(out).problems
    for named in ("samples/000002/notes.txt", "samples/000002/sub/", "samples/stray.txt", "samples/000099"):
        assert any(p.startswith(named) and "not listed" in p for p in problems), (named, problems)
    result = CliRunner().invoke(
        app, ["dataset", "--out", str(out), "--n", str(N), "--seed", str(SEED), "--config", str(out / layout.CONFIG)]
    )
    assert result.exit_code == 0, result.output
    assert "0 made, 5 kept" in result.output and "removed 4 entries" in result.stderr
    assert verify(out).ok and _verify_cli(out).exit_code == 0
    assert_same_set(out, reference)


def _edit_record(out: Path, index: int, edit) -> None:
    found = layout.read_manifest(out).records
    edit(found[index])
    (out / layout.MANIFEST).write_text("".join(layout.record_line(found[i]) for i in sorted(found)))


@pytest.mark.parametrize(
    "damage, named",
    [
        (lambda out: _edit_record(out, 1, lambda r: r.update(label="smile" if r["label"] != "smile" else "sad")),
         "record 000001: label"),
        (lambda out: _edit_record(out, 2, lambda r: r["parameters"]["camera"].update(yaw_deg=1.25)),
         "record 000002: parameters"),
        (lambda out: _edit_record(out, 3, lambda r: r.update(id="000004")), "record 000003: id"),
        (lambda out: (out / layout.MANIFEST).write_text(
            "".join(reversed((out / layout.MANIFEST).read_text().splitlines(keepends=True)))),
         f"{layout.MANIFEST}: not in the form"),
        (lambda out: (out / layout.MANIFEST).write_text((out / layout.MANIFEST).read_text().replace(":", ": ", 1)),
         f"{layout.MANIFEST}: not in the form"),
        (lambda out: _flip(out / layout.CONTACT_SHEET), f"{layout.CONTACT_SHEET}: differs"),
        (lambda out: _flip(out / layout.CARD), f"{layout.CARD}: differs"),
        (lambda out: (out / layout.CONTACT_SHEET).unlink(), f"{layout.CONTACT_SHEET}: missing"),
        (lambda out: _flip(out / layout.CONFIG), f"{layout.CONFIG}: differs"),
        (lambda out: _flip(out / layout.SCHEMA), f"{layout.SCHEMA}: differs"),
        (lambda out: _edit_record(out, 0, lambda r: r.update(generator={**r["generator"], "version": "0.0.1"})),
         "record 000000: generator"),
    ],
)  # fmt: skip
def test_tampering_is_named_by_verify_and_repaired_on_resume(reference, cfg, tmp_path, damage, named):
    out = tmp_path / "set"
    shutil.copytree(reference, out)
    damage(out)
    report = verify(out)
    assert any(named in p for p in report.problems), report.problems
    assert _verify_cli(out).exit_code == 2
    generate(out, N, SEED, cfg)
    assert verify(out).ok
    assert_same_set(out, reference)


def _flip(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))


def test_resume_takes_the_last_record_of_an_index_and_checks_its_generator(reference, cfg, tmp_path):
    out = tmp_path / "set"
    shutil.copytree(reference, out)
    lines = (out / layout.MANIFEST).read_text().splitlines(keepends=True)
    stale = json.loads(lines[0])
    stale["files"][0]["sha256"] = "0" * 64  # an older record of sample 0, appended before the good one
    (out / layout.MANIFEST).write_text(layout.record_line(stale) + "".join(lines))
    report = generate(out, N, SEED, cfg)
    assert (report.made, report.kept) == (0, N)  # the later, valid record counts
    _edit_record(out, 4, lambda r: r.update(generator={**r["generator"], "version": "0.0.1"}))
    report = generate(out, N, SEED, cfg)
    assert (report.made, report.kept) == (1, N - 1)  # another generator's sample is made again
    assert_same_set(out, reference)


def test_disk_full_names_the_file_and_a_failed_first_run_leaves_no_folder(cfg, tmp_path, monkeypatch):
    import errno

    from eri3d.io import atomic  # the one writer the dataset writes through

    real = open

    def full_on_npz(path, mode="r", *args, **kwargs):  # the disk fills up while the first sample is written
        if Path(path).name == "arrays.npz" and "w" in mode:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, mode, *args, **kwargs)

    monkeypatch.setattr(atomic, "open", full_on_npz, raising=False)
    (tmp_path / "tiny.json").write_text(json.dumps(TINY))
    out = tmp_path / "set"
    result = CliRunner().invoke(
        app, ["dataset", "--out", str(out), "--n", "2", "--config", str(tmp_path / "tiny.json")]
    )
    assert result.exit_code == 2
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith(f"eri3d: error: {out.resolve()}/") and line.endswith("arrays.npz: No space left on device")
    assert not out.exists()  # the run made the folder and no sample: nothing left


def test_an_os_error_keeps_its_file_name_across_processes():
    import errno
    import pickle

    err = pickle.loads(pickle.dumps(OSError(errno.ENOSPC, "No space left on device", "/data/set/manifest.jsonl")))
    assert (err.errno, err.filename) == (errno.ENOSPC, "/data/set/manifest.jsonl")


def test_verify_during_a_run_says_a_run_is_in_progress(reference, tmp_path):
    from eri3d.dataset.run import _locked

    out = tmp_path / "set"
    shutil.copytree(reference, out)
    (out / layout.TMP).mkdir()
    with _locked(out.resolve()):
        result = _verify_cli(out)
    assert result.exit_code == 2 and "a run is in progress" in result.stderr and "unfinished" not in result.output
    result = _verify_cli(out)  # the run is gone, its .tmp is left: unfinished
    assert result.exit_code == 2 and "left by an unfinished run" in result.output


def test_verify_refuses_an_absurd_header_and_streams_a_large_manifest(reference, tmp_path):
    import tracemalloc

    out = tmp_path / "set"
    shutil.copytree(reference, out)
    head = json.loads((out / layout.HEADER).read_text())
    (out / layout.HEADER).write_text(json.dumps({**head, "n": 10**12}))
    with pytest.raises(InputError, match="n = 1000000000000"):
        verify(out)
    result = CliRunner().invoke(app, ["dataset", "--out", str(out), "--n", "10"])
    assert result.exit_code == 2 and "n = 1000000000000" in result.stderr
    # 1000 records (copies of the real ones under other indices): memory stays flat
    many = 1000
    (out / layout.HEADER).write_text(json.dumps({**head, "n": many}))
    lines = (out / layout.MANIFEST).read_text().splitlines()
    with open(out / layout.MANIFEST, "w") as fh:
        for i in range(many):
            rec = json.loads(lines[i % N])
            rec["index"], rec["id"] = i, f"{i:06d}"
            fh.write(layout.record_line(rec))
    size = (out / layout.MANIFEST).stat().st_size
    tracemalloc.start()
    report = verify(out)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert report.samples == many and len(report.problems) + report.more >= many - N
    assert peak < size / 2, f"verify held {peak / 1e6:.1f} MB for a {size / 1e6:.1f} MB manifest"


def test_the_seed_defaults_to_0_and_workers_to_one_process(tmp_path, monkeypatch):
    """`eri3d dataset --out DIR --n N` is `--seed 0 --workers 1` (the card's remake command
    and the README's numbers rely on it)."""
    import eri3d.dataset.run as run

    seen = {}

    def fake(out, n, seed, cfg, *, workers, client, progress):
        seen.update(n=n, seed=seed, workers=workers, client=client)
        return run.RunReport(Path(out), n, n, 0, 0.0)

    monkeypatch.setattr(run, "generate", fake)
    result = CliRunner().invoke(app, ["dataset", "--out", str(tmp_path / "set"), "--n", "3"])
    assert result.exit_code == 0, result.output
    assert seen == {"n": 3, "seed": 0, "workers": 1, "client": None}


def test_a_run_refused_by_the_lock_leaves_the_other_runs_folder(cfg, tmp_path):
    from eri3d.dataset.run import _locked

    out = (tmp_path / "set").resolve()
    with _locked(out) as other:  # another run made the folder and holds it
        assert other.created
        (out / layout.HEADER).write_text("{}")
        with pytest.raises(InputError, match="another eri3d dataset run is writing this folder"):
            generate(out, 2, SEED, cfg)
        assert (out / layout.HEADER).read_text() == "{}"


def test_is_done_needs_the_seed_the_generator_and_intact_files(reference):
    record = layout.read_manifest(reference).records[0]
    seed = sample_seed(SEED, 0)
    assert layout.is_done(reference, record, seed)
    assert not layout.is_done(reference, record, seed + 1)
    assert not layout.is_done(reference, {**record, "generator": {**record["generator"], "version": "0.0.1"}}, seed)
    assert not layout.is_done(reference, {**record, "files": []}, seed)
    assert not layout.is_done(reference, None, seed)
