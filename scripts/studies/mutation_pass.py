"""A hand mutation pass: plausible bugs planted one at a time into a copy of the package,
each followed by the tests of the module it breaks; a mutant is *killed* when those tests
fail. Prints one line per mutant and the kill rate per package.

``python scripts/studies/mutation_pass.py [--only SUBSTRING] [--list]``: runs in a scratch copy of
the checkout (the checkout is never modified), on one core at a time, with ``nice``. Each
mutant is a textual replacement that must match exactly once (a mutant that no longer
applies is reported, not counted). The tests listed for a mutant are the ones a developer
would run for that module (``pytest -x``), not the whole suite.

Out of scope here: ``eri3d/meshes/register.py`` and ``transfer.py`` (being rewritten),
the 2D core (measured in an earlier round).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Mutant:
    package: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]
    what: str


def M(package, path, old, new, tests, what):  # noqa: N802 - a table row
    return Mutant(package, path, old, new, tuple(tests.split()), what)


T_OUT = "tests/test_outputs.py tests/test_cli_conventions.py"
T_FAIL = "tests/test_fail_fast.py"
T_DS = (
    "tests/test_dataset.py -k kill_during_or_atomically_or_fsynced_or_extra_files_or_tampering_or_last_record_or_disk_full"
    "_or_in_progress_or_absurd_or_corrupt_or_refused_or_seed_defaults_or_schema_or_sigkill_or_is_done"
)
T_VAL = "tests/test_validate.py -k tiny_or_few_or_fails_or_exits_or_exit_status"
T_TEX = "tests/test_texture.py -k not_renders_agree_and_not_projection_and_not_more_views_and_not_detail_eri"

# fmt: off
MUTANTS = [
    # --- io ---------------------------------------------------------------------------------------------
    M("io", "eri3d/io/outputs.py", "order = [n for n in self._names if n != self.last] + [n for n in self._names if n == self.last]",
      "order = list(self._names)", T_OUT, "commit: the last file not moved last"),
    M("io", "eri3d/io/outputs.py", "        if (self.path / name).resolve() in self._protect:\n            raise InputError(f\"{self.path / name}: refusing to overwrite an input file; choose another output folder\")\n        if name not in self._names:",
      "        if name not in self._names:", T_OUT, "an input may be overwritten"),
    M("io", "eri3d/io/outputs.py", "            if not done:\n                self._remove_created()", "            pass", T_OUT, "abort leaves the folder it created"),
    M("io", "eri3d/io/outputs.py", "keep = [n for n in self._names if n in set(keep) and (self._stage / n).is_file()]", "keep = []",
      T_OUT, "abort(keep=...) keeps nothing"),
    M("io", "eri3d/io/outputs.py", "        except OSError as exc:\n            self._remove_created()\n", "        except OSError as exc:\n",
      T_FAIL, "a folder that cannot be staged is left behind"),
    M("io", "eri3d/io/atomic.py", "            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None", "            raise",
      T_OUT, "the atomic writer names its temporary file on an OS error"),
    M("io", "eri3d/io/images.py", "        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f\".{path.name}.\", suffix=\".probe\")\n        os.close(fd)\n        os.unlink(tmp)",
      "        pass", T_FAIL, "check_writable probes nothing"),
    M("io", "eri3d/io/detect.py", "        os.dup2(held.fileno(), 2)\n        try:", "        try:", "tests/test_detect.py -k native",
      "MediaPipe's native log lines reach stderr"),
    # --- texture ------------------------------------------------------------------------------------------
    M("texture", "eri3d/texture/bake.py", "/ np.sqrt(d2), 0.0) / d2", "/ np.sqrt(d2), 0.0) / np.sqrt(d2)", T_TEX,
      "point-light falloff 1/d instead of 1/d^2"),
    M("texture", "eri3d/texture/bake.py", "        ok = covered & (den >= dark_threshold)\n    elif", "        ok = covered\n    elif", T_TEX,
      "single mode does not mask dark texels"),
    M("texture", "eri3d/texture/bake.py", "ok = covered & (den >= dark_threshold).all(axis=-1)", "ok = covered & (den >= dark_threshold).any(axis=-1)",
      T_TEX, "rgb mode masks only texels dark in every channel"),
    M("texture", "eri3d/texture/bake.py", "    ratio = np.ones_like(num)\n    np.divide(num, den, out=ratio, where=okb & (den > 0))\n    ratio = np.clip(np.where(okb, ratio, 1.0), 0.0, MAX_RATIO)",
      "    ratio = np.clip(num / np.maximum(den, 1e-30), 0.0, MAX_RATIO)", T_TEX, "invalid texels keep their ratio instead of 1"),
    M("texture", "eri3d/texture/bake.py", "cos = np.maximum(flat_n @ -light.direction, 0.0)", "cos = flat_n @ -light.direction", T_TEX,
      "directional light: back faces get negative light"),
    M("texture", "eri3d/texture/bake.py", "e = np.broadcast_to(np.asarray(ambient, dtype=np.float64), flat_p.shape).copy()",
      "e = np.zeros(flat_p.shape)", T_TEX, "the ambient term is dropped"),
    M("texture", "eri3d/texture/bake.py", "for c in colours)", "for c in colours[:1])", T_TEX, "lights_are_white looks at the first light only"),
    M("texture", "eri3d/texture/wrinkle_export.py", "uv = np.c_[base.uv[:, 0], 1.0 - base.uv[:, 1]]", "uv = np.c_[base.uv[:, 0], base.uv[:, 1]]",
      "tests/test_wrinklemaps.py -k glb", "the GLB's TEXCOORD_0 without glTF's v flip"),
    # --- app ----------------------------------------------------------------------------------------------
    M("app", "eri3d/app/outputs3d.py", 'npz_bytes(ratio=result.eri.ratio, valid=result.eri.valid)', 'npz_bytes(ratio=result.eri.ratio, valid=np.ones_like(result.eri.valid))',
      "tests/test_map3d.py -k shaded", "map3d's eri.npz: valid all True"),
    M("app", "eri3d/app/dataset_cmd.py", 'seed: int = typer.Option(0, "--seed"', 'seed: int = typer.Option(1, "--seed"', "tests/test_dataset.py -k seed_defaults",
      "dataset --seed default changed"),
    M("app", "eri3d/app/validate_cmd.py", "if any(r.passed is False for r in results):", "if all(r.passed is False for r in results):",
      "tests/test_validate.py -k exit", "validate exits 1 only when every check fails"),
    M("app", "eri3d/app/commands.py", '            where = f"{exc.filename}: " if exc.filename else ""', '            where = ""',
      "tests/test_dataset.py -k disk_full", "an OS error without its file"),
    M("app", "eri3d/app/commands.py", "            sys.exit(EXIT_BAD_INPUT)", "            sys.exit(1)", "tests/test_cli_conventions.py",
      "usage errors exit 1"),
    M("app", "eri3d/app/commands.py", '            typer.echo(f"eri3d: error: {message} (see {where} --help)", err=True)',
      "            exc.show()", "tests/test_cli_conventions.py", "click's usage block instead of one line"),
    M("app", "eri3d/app/animate_cmd.py", '    check_choice("--mode", mode, COMPOSE_MODES)\n', "", T_FAIL, "animate --mode checked only after the bake"),
    M("app", "eri3d/app/track_cmd.py", '    check_writable(out, "--out")  # before minutes of tracking\n', "", T_FAIL, "track --out checked after tracking"),
    M("app", "eri3d/app/map2d_cmd.py", '    if max_pixels is not None and max_pixels < 1:\n        raise InputError(f"--max-pixels: {max_pixels}; expected a positive number of pixels")\n',
      "", T_FAIL, "--max-pixels 0 accepted"),
    M("app", "eri3d/app/dataset_cmd.py", "    if workers is not None and workers < 1:", "    if False:", T_FAIL, "--workers 0 not refused by name"),
    M("app", "eri3d/app/dataset_cmd.py", '    check_range("--n", n, 1, MAX_N, "samples")\n', "", T_FAIL, "--n unchecked before the progress bar"),
    M("app", "eri3d/app/progress.py", "if last or time.perf_counter() - self._last_line >= self.every:", "if last:",
      "tests/test_progress.py", "piped steps print only the last line"),
    M("app", "eri3d/app/progress.py", "        elif self.enabled and not self.live:\n            self._line(label)", "        elif False:\n            pass",
      "tests/test_progress.py", "piped stages print nothing"),
    M("app", "eri3d/app/commands.py", "(console if console.is_terminal else Console(width=10_000)).print(table)", "console.print(table)",
      "tests/test_progress.py", "piped tables cut to 80 columns"),
    M("app", "eri3d/app/examples_cmd.py", "    return sorted(p for p in example_dir().iterdir() if p.is_file())",
      '    return sorted(p for p in example_dir().iterdir() if p.is_file() and p.suffix != ".csv")', "tests/test_readme.py",
      "eri3d examples forgets the track"),
    M("app", "eri3d/app/map3d.py", "from .progress import Progress\n", "from .progress import Progress\n\nProgress.begin = lambda self, label: None\n",
      "tests/test_map3d.py -k shaded", "map3d silent when piped"),
    # --- dataset ------------------------------------------------------------------------------------------
    M("dataset", "eri3d/io/atomic.py", "        fh.flush()\n        os.fsync(fh.fileno())", "        fh.flush()", T_DS, "sample files not fsync'ed"),
    M("dataset", "eri3d/dataset/layout.py", "            os.write(fd, record_line(record).encode())\n            os.fsync(fd)",
      "            os.write(fd, record_line(record).encode())", T_DS, "the manifest append not fsync'ed"),
    M("dataset", "eri3d/dataset/layout.py", "    os.rename(stage, final)\n    atomic.fsync_dir(root / SAMPLES)", "    os.rename(stage, final)", T_DS,
      "samples/ not fsync'ed after the rename"),
    M("dataset", "eri3d/dataset/layout.py", "    atomic.atomic_write(path, data, scratch=path.parent / TMP)", "    atomic.write_durably(path, data)", T_DS, "the atomic write done in place"),
    M("dataset", "eri3d/dataset/layout.py", "    atomic.atomic_write(path, data, scratch=path.parent / TMP)", "    atomic.atomic_write(path, data)",
      T_DS, "temporaries outside .tmp/"),
    M("dataset", "eri3d/dataset/layout.py", 'if record is None or record.get("seed") != seed or record.get("generator") != GENERATOR:',
      'if record is None or record.get("seed") != seed:', T_DS, "is_done ignores the generator"),
    M("dataset", "eri3d/dataset/layout.py", "        records[index] = rec\n    return ManifestRead", "        records.setdefault(index, rec)\n    return ManifestRead",
      T_DS, "a duplicate record resolved to the first"),
    M("dataset", "eri3d/dataset/layout.py", '            if entry.is_dir(follow_symlinks=False):\n                out.append(rel + "/")',
      "            if entry.is_dir(follow_symlinks=False):\n                continue", T_DS, "folders inside a sample not seen (rglob -> glob)"),
    M("dataset", "eri3d/dataset/layout.py", "        elif file_sha256(path) != entry[\"sha256\"]:", "        elif False:", T_DS, "sha256 not checked"),
    M("dataset", "eri3d/dataset/layout.py", '    for key, low, high in (("n", 1, MAX_N), ("seed", 0, None)):', "    for key, low, high in ():",
      T_DS, "the header's n unbounded"),
    M("dataset", "eri3d/dataset/verify.py", "        canonical &= index > previous and line == layout.record_line(record).encode()", "        pass",
      T_DS, "verify: the manifest's form not checked"),
    M("dataset", "eri3d/dataset/verify.py", "    if clean:  # the card", "    if False:  # the card", T_DS, "verify: the card not compared"),
    M("dataset", "eri3d/dataset/verify.py", "    if record == expected:\n        return []", "    return []", T_DS,
      "verify: records not compared with the generator's"),
    M("dataset", "eri3d/dataset/verify.py", "    if layout.run_in_progress(root):", "    if False:", T_DS, "verify during a run: 'unfinished'"),
    M("dataset", "eri3d/dataset/verify.py", "            elif name not in layout.TOP_LEVEL:", "            elif False:", T_DS, "verify: stray top-level files not seen"),
    M("dataset", "eri3d/dataset/run.py", "        for rel in layout.unlisted_files(root, record) if record is not None else ():", "        for rel in ():",
      T_DS, "resume keeps extra files in samples"),
    M("dataset", "eri3d/dataset/run.py", "and _as_generated(record, config):", "and True:", T_DS, "resume keeps an edited record"),
    M("dataset", "eri3d/dataset/run.py", "            if lock.created and report.made == 0:", "            if False:", T_DS,
      "a failed first run leaves its folder"),
    M("dataset", "eri3d/dataset/run.py", "        if _OLD_TEMPORARY.match(name) and (root / name).is_file():", "        if False:", T_DS,
      "resume keeps an older version's temporaries"),
    # --- validate -----------------------------------------------------------------------------------------
    M("validate", "eri3d/validate/checks/eq1_lambert.py", "        worst = max(worst, float(err.max()))\n    res.figures[\"scenes\"]",
      "        worst = max(worst, float(np.median(err)))\n    res.figures[\"scenes\"]", T_VAL, "Eq. 1: max -> median"),
    M("validate", "eri3d/validate/checks/eq5_reflectance.py", "            img_worst = max(img_worst, float(e.max()))", "            img_worst = max(img_worst, float(np.median(e)))",
      T_VAL, "Eq. 5 image: max -> median"),
    M("validate", "eri3d/validate/checks/eq5_reflectance.py", "            tex_worst = max(tex_worst, float(et.max()))", "            tex_worst = max(tex_worst, float(np.median(et)))",
      T_VAL, "Eq. 5 texture: max -> median"),
    M("validate", "eri3d/validate/checks/eq8_identities.py", "            float(np.min(spearmans)),  # nan", "            float(np.max(spearmans)),  # nan", T_VAL,
      "Eq. 8 rank: min -> max"),
    M("validate", "eri3d/validate/checks/eq8_identities.py", "zero_err = max(zero_err, float(d[valid & ctx.skin_texels].max() / r_a.ratio[valid].max()))",
      "zero_err = max(zero_err, float(np.median(d[valid & ctx.skin_texels]) / r_a.ratio[valid].max()))", T_VAL, "Eq. 8 t=0: max -> median"),
    M("validate", "eri3d/validate/checks/eq8_identities.py", "            float(max(rel_at_1)),", "            float(min(rel_at_1)),", T_VAL, "Eq. 8 t=1: worst -> best expression"),
    M("validate", "eri3d/validate/checks/fig13_pose.py", "            max(rebaked_max),  # nan", "            float(np.median(rebaked_max)),  # nan", T_VAL,
      "pose re-baked: max over yaws -> median"),
    M("validate", "eri3d/validate/checks/fig13_pose.py", "(np.abs(rebaked - tex_t)[mr] / tex_t[mr]).max()", "np.median(np.abs(rebaked - tex_t)[mr] / tex_t[mr])",
      T_VAL, "pose re-baked: max over texels -> median"),
    M("validate", "eri3d/validate/checks/fig13_pose.py", 'out["image ERI"][-1] / max(out["image ERI"][0], 1e-30)', 'out["image ERI"][-1] / max(out["image ERI"][1], 1e-30)',
      T_VAL, "pose: the error ratio against the wrong yaw"),
    M("validate", "eri3d/validate/checks/sec31_colour.py", "            float(spread1.max()),", "            float(np.median(spread1)),", T_VAL, "Section 3.1 one colour: max -> median"),
    M("validate", "eri3d/validate/checks/sec31_colour.py", "            float(per_channel.max()),", "            float(np.median(per_channel)),", T_VAL,
      "Section 3.1 per channel: max -> median"),
    M("validate", "eri3d/validate/checks/sec31_colour.py", "            float(np.percentile(spread_c, 90)),", "            float(np.percentile(spread_c, 99.9)) + 1.0,", T_VAL,
      "Section 3.1 coloured: spread claimed, whatever it is"),
    M("validate", "eri3d/validate/checks/sec32_lights.py", "            min(d_med[1:]),", "            max(d_med[1:]),", T_VAL, "Section 3.2: smallest -> largest"),
    M("validate", "eri3d/validate/checks/sec32_lights.py", "        worst = max(worst, float(relative_errors(rk, r0, mk & m0).max()))",
      "        worst = max(worst, float(np.median(relative_errors(rk, r0, mk & m0))))", T_VAL, "Section 3.2 intensity: max -> median"),
    M("validate", "eri3d/validate/checks/shadows.py", "        img_worst = max(img_worst, float(relative_errors(r, r_ref, m & m_ref).max()))",
      "        img_worst = max(img_worst, float(np.median(relative_errors(r, r_ref, m & m_ref))))", T_VAL, "shadows image: max -> median"),
    M("validate", "eri3d/validate/checks/shadows.py", "        tex_worst = max(tex_worst, float(relative_errors(rt, r_tex, mt).max()))",
      "        tex_worst = max(tex_worst, float(np.median(relative_errors(rt, r_tex, mt))))", T_VAL, "shadows texture: max -> median"),
    M("validate", "eri3d/validate/checks/pbr.py", '    worst_face = min(table[f"{e} / changed"]', '    worst_face = max(table[f"{e} / changed"]', T_VAL,
      "PBR: least expression -> most"),
    M("validate", "eri3d/validate/checks/shadows.py", "    shadow_fraction = float(occluded(a, scene)[mask].mean())", "    shadow_fraction = 1.0", T_VAL,
      "shadows: occurrence claimed"),
]
# fmt: on


def _copy(dst: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", ".git", "*.egg-info", "build", ".pytest_cache")
    for name in ("eri3d", "tests", "scripts", "assets"):
        shutil.copytree(ROOT / name, dst / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, dst / name)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="Run the mutants whose package, file or description contains this.")
    ap.add_argument("--list", action="store_true", help="List the mutants and exit.")
    ap.add_argument(
        "--timeout", type=float, default=3600.0, help="Seconds per mutant before it counts as killed (hang)."
    )
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if args.only in f"{m.package} {m.path} {m.what}"]
    if args.list:
        for m in chosen:
            print(f"{m.package:9} {m.path:36} {m.what}")
        return 0
    work = Path(tempfile.mkdtemp(prefix="eri3d-mutants-"))
    _copy(work)
    env = {**os.environ, "PYTHONPATH": str(work), "PYOPENGL_PLATFORM": "egl"}
    tally: dict[str, list[int]] = {}
    try:
        for k, m in enumerate(chosen, 1):
            path = work / m.path
            original = path.read_text()
            hits = original.count(m.old)
            if hits != 1:
                print(f"[{k}/{len(chosen)}] {m.package}: NOT APPLICABLE ({hits} matches): {m.what}", flush=True)
                continue
            path.write_text(original.replace(m.old, m.new))
            cmd = [
                "nice",
                "-n",
                "10",
                sys.executable,
                "-m",
                "pytest",
                "-x",
                "-q",
                "-p",
                "no:cacheprovider",
                *_split(m.tests),
            ]
            t0 = time.perf_counter()
            try:
                r = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=args.timeout)
                killed, how = r.returncode != 0, (r.stdout.strip().splitlines() or [""])[-1]
            except subprocess.TimeoutExpired:
                killed, how = True, "timed out"
            finally:
                path.write_text(original)
            tally.setdefault(m.package, [0, 0])
            tally[m.package][0] += killed
            tally[m.package][1] += 1
            state = "killed" if killed else "SURVIVED"
            print(
                f"[{k}/{len(chosen)}] {m.package}: {state} ({time.perf_counter() - t0:.0f} s) {m.what} -- {how}",
                flush=True,
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print("\npackage    killed / tried")
    for package, (killed, tried) in tally.items():
        print(f"{package:10} {killed:3d} / {tried:<3d} ({100 * killed / tried:.0f} %)")
    killed, tried = sum(v[0] for v in tally.values()), sum(v[1] for v in tally.values())
    print(f"{'all':10} {killed:3d} / {tried:<3d} ({100 * killed / max(tried, 1):.0f} %)")
    return 0


def _split(tests: tuple[str, ...]) -> list[str]:
    """The pytest arguments of a mutant: files, and ``-k EXPR`` where EXPR uses ``_or_`` /
    ``not_`` for spaces (the table splits on whitespace)."""
    out, it = [], iter(tests)
    for t in it:
        if t == "-k":
            out += ["-k", next(it).replace("_or_", " or ").replace("_and_", " and ").replace("not_", "not ")]
        else:
            out.append(t)
    return out


if __name__ == "__main__":
    sys.exit(main())
