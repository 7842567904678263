"""A hand mutation pass: plausible bugs planted one at a time into a copy of the package,
each followed by the tests of the module it breaks; a mutant is *killed* when those tests
fail. Prints one line per mutant and the kill rate per package, twice: by the module's own
tests, and with the *pin* tests (tests/test_meshcore.py), each written for a mutant those
tests let through (an independent oracle: geometry worked out by hand), run only when the
module's tests did not kill it.

``python scripts/studies/mutation_pass.py [--only SUBSTRING ...] [--list] [--jobs N] [--before]``:
runs in scratch copies of the checkout (the checkout is never modified), one per worker,
under ``nice``. Each test run is a fork of a process that has imported the third-party
libraries once (eri3d itself is imported from the scratch copy), so a mutant costs its
tests, not the interpreter's start-up. Each mutant is a textual replacement that must match
exactly once (a mutant that no longer applies is reported, not counted); every test
selection is first run once unmutated (``--no-baseline`` skips that), since tests that fail
anyway kill nothing. The tests listed for a mutant are ones a developer would run for that
module (``pytest -x``), not the whole suite. For the registration the end-to-end fits
(tests/test_usermesh.py's registration tests, tests/test_realheads.py's ICT person) take
minutes each on a shared machine, so the mesh mutants run the module's quick tests and the
transfer's one end-to-end test (the template onto itself); the 2D core was measured in an
earlier round. The last rates of the new code's mutants are in the README (Development).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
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
    pins: tuple[str, ...] = ()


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
U = "tests/test_usermesh.py::test_"
R = "tests/test_realheads.py::test_"
T_REG = (  # the registration's end-to-end tests take minutes on a loaded machine: see the docstring
    f"{U}similarity_from_points_is_exact {R}landmarks_in_other_units_or_mirrored_are_refused_before_the_fit "
    f"{R}a_landmark_index_of_an_unused_vertex_is_refused"
)
T_NICP = f"{R}nicp_does_not_drag_the_template_into_a_hole_of_the_target {R}nicp_lets_go_of_pairs_that_would_turn_triangles_over"
T_PARTS = f"{R}parts_by_name_and_by_shape"
T_TRANSFER = f"{U}transfer_onto_the_template_itself_reproduces_its_expression"
S = "tests/test_sources.py::test_"
T_SOURCE = f"{S}shaded_direct_geometry_needs_no_eri_and_moves_b_by_as_motion {S}bad_sources_get_one_line_errors_naming_the_file"
T_GEOM = T_NICP
T_RIG = (
    f"{S}arkit_names_and_weights {S}bad_sources_get_one_line_errors_naming_the_file {S}a_rig_folder_gives_its_shapes_at_arkit_weights "
    f"{S}a_glb_rig_is_read_from_its_morph_targets"
)
F = "tests/test_meshfiles.py::test_"
T_OBJ = (
    f"{F}obj_reader_parses_every_corner_form_negative_indices_ngons_groups_and_colours {F}obj_numbers_are_read_exactly "
    f"{F}obj_reader_splits_seams_keeps_v_order_and_face_order {F}rewriting_an_obj_keeps_its_text_and_moves_only_the_v_lines "
    f"{F}obj_round_trip_of_the_builtin_face_keeps_geometry_uvs_and_texture"
)
T_WRITE = (
    f"{F}rewriting_an_obj_keeps_its_text_and_moves_only_the_v_lines {F}vn_lines_turn_with_the_surface "
    f"{F}glb_and_ply_keep_their_vertex_order_and_ply_its_polygons {F}glb_and_ply_written_like_their_source_keep_order_polygons_and_tiles "
    f"{F}obj_round_trip_of_the_builtin_face_keeps_geometry_uvs_and_texture"
)
T_UDIM = "tests/test_udim.py"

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
    M("dataset", "eri3d/dataset/verify.py", "        elif name not in layout.TOP_LEVEL:", "        elif False:", T_DS, "verify: stray top-level files not seen"),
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
    # --- meshes: registration, parts, non-rigid ICP, transfer, the user's own source --------------------
    M("meshes", "eri3d/meshes/register.py", "    sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])\n    rotation = u @ sign @ vt",
      "    sign = np.eye(3)\n    rotation = u @ sign @ vt", T_REG, "Umeyama without the reflection guard: a mirrored mesh registers as a reflection"),
    M("meshes", "eri3d/meshes/register.py", "            if not 0 <= i < len(v):", "            if not 0 <= i <= len(v):", T_REG,
      "landmark index bound < len -> <= len"),
    M("meshes", "eri3d/meshes/register.py", "    if r.rms_mm > MAX_RMS_MM or r.p95_mm > MAX_P95_MM:", "    if r.rms_mm > MAX_RMS_MM and r.p95_mm > MAX_P95_MM:",
      T_REG, "the residual bound: rms or p95 -> and"),
    M("meshes", "eri3d/meshes/register.py", "    if r.deformation_rms_mm > MAX_DEFORMATION_RMS_MM:", "    if False:", T_REG,
      "the deformation bound not checked"),
    M("meshes", "eri3d/meshes/register.py", "    if r.flipped > MAX_FLIPPED:", "    if False:", T_REG, "the flipped-faces bound not checked"),
    M("meshes", "eri3d/meshes/register.py", "        new = base * np.where(u < 1.0, (1.0 - u**2) ** 2, 0.0)", "        new = base * np.ones_like(u)",
      T_REG, "robust similarity: no Tukey reweighting (an outlier bends the fit)"),
    M("meshes", "eri3d/meshes/register.py", "    face = np.where(d_mm <= max_distance_mm, face, -1).astype(np.int64)", "    face = face.astype(np.int64)",
      T_REG, "dense map: far vertices not unmapped"),
    M("meshes", "eri3d/meshes/register.py", "    if np.mean(far) <= 0.25:\n        return", "    if True:\n        return", T_REG,
      "landmark points off the surface accepted"),
    M("meshes", "eri3d/meshes/register.py", "    return float(np.mean(np.einsum(\"ij,ij->i\", a[ok], b[ok]) < 0))",
      "    return float(np.mean(np.einsum(\"ij,ij->i\", a[ok], b[ok]) > 0))", T_REG, "flipped fraction counts the unturned faces"),
    M("meshes", "eri3d/meshes/register.py", "            wrong = np.flatnonzero((want == part) & (face_part[np.maximum(face, 0)] != part))",
      "            wrong = np.zeros(0, np.int64)", T_REG, "surface_map: points not kept to their part"),
    M("meshes", "eri3d/meshes/transfer.py", "    ok_points = eri.valid[row, col]", "    ok_points = ~eri.valid[row, col]", T_TRANSFER,
      "resample_ratio: the validity row inverted"),
    M("meshes", "eri3d/meshes/transfer.py", "    sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])\n    rot = u @ sign @ vt",
      "    sign = np.eye(3)\n    rot = u @ sign @ vt", T_TRANSFER, "rigid parts' Kabsch without the reflection guard"),
    M("meshes", "eri3d/meshes/transfer.py", "    return (x - ma) @ rot.T + mb", "    return (x - ma) @ rot + mb", T_TRANSFER,
      "rigid parts' Kabsch: rotation transposed"),
    M("meshes", "eri3d/meshes/transfer.py", "            a, b = p[src], p[src] + model_motion[src]", "            a, b = p[src], out[src]", T_TRANSFER,
      "rigid parts follow the (zero) skin motion instead of the model's"),
    M("meshes", "eri3d/meshes/transfer.py", "        out[follow] = anchor1 + np.einsum(\"mij,mj->mi\", np.transpose(r1, (0, 2, 1)), offset)",
      "        out[follow] = anchor1 + (p[follow] - hit.point)", T_TRANSFER, "follow parts: the offset not turned with the skin"),
    M("meshes", "eri3d/meshes/transfer.py", "        anchor1 = np.einsum(\"mk,mkc->mc\", hit.bary, tri1)", "        anchor1 = np.einsum(\"mk,mkc->mc\", hit.bary, tri0)",
      T_TRANSFER, "follow parts anchored on the neutral skin"),
    M("meshes", "eri3d/meshes/transfer.py", "    if loose.any() and (skin & mapped).any():", "    if False:", T_TRANSFER,
      "unmapped skin does not move (no harmonic fill)"),
    M("meshes", "eri3d/meshes/transfer.py", "        cov = uvmap.coverage & reg.parts.skin[user.faces].all(axis=1)[np.maximum(uvmap.face_id, 0)]",
      "        cov = uvmap.coverage", T_TRANSFER, "texel_map: eyes, teeth and lashes carry the ERI"),
    M("meshes", "eri3d/meshes/nicp.py", "                if not guard_flips or not turned.any():", "                if True:", T_NICP,
      "non-rigid ICP: the flip guard off"),
    M("meshes", "eri3d/meshes/nicp.py", "                weight &= ~on_border", "                pass", T_NICP, "non-rigid ICP: border pairs kept"),
    M("meshes", "eri3d/meshes/nicp.py", "opposite = np.sort(np.stack([f[:, [1, 2]], f[:, [2, 0]], f[:, [0, 1]]], axis=1), axis=2)",
      "opposite = np.sort(np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1), axis=2)", T_NICP,
      "non-rigid ICP: border edge k not the one opposite corner k"),
    M("meshes", "eri3d/meshes/nicp.py", "            weight = act & (hit.distance / scale <= thr)", "            weight = act & (hit.distance >= 0)", T_NICP,
      "non-rigid ICP: the distance threshold ignored"),
    M("meshes", "eri3d/meshes/nicp.py", "                weight *= np.clip(np.einsum(\"ij,ij->i\", sn, tn), 0.0, 1.0) ** step.normal_weight",
      "                weight *= np.abs(np.einsum(\"ij,ij->i\", sn, tn)) ** step.normal_weight", T_NICP,
      "non-rigid ICP: back-facing pairs take a data term"),
    M("meshes", "eri3d/meshes/parts.py", '    ("follow", r"lash|hair|brow|fur|lacrimal|tear|occlusion|blend|meniscus|caruncle|shell|fluid"),\n    ("rigid", r"eye|iris|sclera|cornea|pupil|teeth|tooth|gum|tongue"),',
      '    ("rigid", r"eye|iris|sclera|cornea|pupil|teeth|tooth|gum|tongue"),\n    ("follow", r"lash|hair|brow|fur|lacrimal|tear|occlusion|blend|meniscus|caruncle|shell|fluid"),',
      T_PARTS, "parts: role words checked rigid first (EyeLashes -> rigid)"),
    M("meshes", "eri3d/meshes/parts.py", "            if re.search(pattern, nm.lower()):", "            if re.search(pattern, nm):", T_PARTS,
      "parts: names matched case-sensitively"),
    M("meshes", "eri3d/meshes/parts.py", '        seed, seed_why = int(np.argmax(votes)), f"holds', '        seed, seed_why = int(np.argmax(piece_area)), f"holds',
      T_PARTS, "parts: the skin is the largest piece even with landmarks"),
    M("meshes", "eri3d/meshes/parts.py", "            if role[p] is None and skin_materials & set(np.unique(fm[face_piece == p]).tolist()):",
      "            if False:", T_PARTS, "parts: pieces sharing the skin's material not skin"),
    M("meshes", "eri3d/meshes/parts.py", "            if on_skin >= SHELL:", "            if on_skin <= SHELL:", T_PARTS, "parts: shell test inverted"),
    M("meshes", "eri3d/meshes/parts.py", '            role[p], why[p] = r, f"override {key}={r}"', '            why[p] = f"override {key}={r}"', T_PARTS,
      "parts: overrides change only the reason"),
    M("meshes", "eri3d/meshes/parts.py", "    keys = [np.c_[v, vertex_material]] + ([] if join is None else [np.asarray(join, np.int64)[:, None]])",
      "    keys = [] if join is None else [np.asarray(join, np.int64)[:, None]]", T_PARTS,
      "parts: vertices at one position not joined (split seams cut pieces)"),
    M("meshes", "eri3d/meshes/source.py", "    valid = ratio.valid & ~far", "    valid = ratio.valid", T_SOURCE,
      "source: the trust mask (carried geometry misses A') dropped"),
    M("meshes", "eri3d/meshes/source.py", "    far = a_user.uvmap.interpolate(gap[:, None])[..., 0] > CARRY_TOLERANCE_MM",
      "    far = a_user.uvmap.interpolate(gap[:, None])[..., 0] > 1000 * CARRY_TOLERANCE_MM", T_SOURCE,
      "source: the trust tolerance in metres instead of mm"),
    M("meshes", "eri3d/meshes/source.py", "        b_moved = b.vertices + offset[b_user.source.file_vertex[b_user.source_vertex]]",
      "        b_moved = b.vertices + offset[b_user.source_vertex]", T_SOURCE, "source: direct geometry indexed by loaded vertex, not file vertex"),
    M("meshes", "eri3d/meshes/source.py", "    expression = file_pos[a.file_vertex]", "    expression = a_prime.vertices", T_SOURCE,
      "source: A' taken in its own loaded order"),
    M("meshes", "eri3d/meshes/source.py", '        geometry = "direct" if shared else "model"', '        geometry = "model"', T_SOURCE,
      "source: auto never picks direct geometry"),
    M("meshes", "eri3d/meshes/source.py", "    if np.abs(d).max(initial=0.0) <= NO_MOTION * size:", "    if False:", T_SOURCE,
      "source: an A' identical to A accepted"),
    # --- geometry: closest points and mesh graphs ----------------------------------------------------
    M("geometry", "eri3d/geometry/closest.py", "    return np.where(s > 0, bary / np.where(s > 0, s, 1.0), [1.0, 0.0, 0.0])", "    return bary",
      T_GEOM, "barycentrics clipped but not renormalised"),
    M("geometry", "eri3d/geometry/closest.py", "    bary = np.clip(np.stack([1.0 - b1 - b2, b1, b2], axis=1), 0.0, None)",
      "    bary = np.stack([1.0 - b1 - b2, b1, b2], axis=1)", T_GEOM, "barycentrics not clipped to the triangle"),
    M("geometry", "eri3d/geometry/closest.py", "np.sqrt(np.maximum(np.asarray(d2, dtype=np.float64).reshape(-1), 0.0))",
      "np.maximum(np.asarray(d2, dtype=np.float64).reshape(-1), 0.0)", T_GEOM, "closest: squared distances reported"),
    M("geometry", "eri3d/geometry/graph.py", "    return unique[count == 1]", "    return unique[count <= 2]", T_GEOM, "boundary edges: every edge"),
    M("geometry", "eri3d/geometry/graph.py", "    ids = np.arange(int(n_vertices)) if join is None else np.unique(np.asarray(join), return_inverse=True)[1]",
      "    ids = np.arange(int(n_vertices))", T_GEOM, "components: join ignored"),
    M("geometry", "eri3d/geometry/graph.py", "    rows, cols = np.r_[g[:, 0], g[:, 1]], np.r_[g[:, 1], g[:, 2]]",
      "    rows, cols = g[:, 0], g[:, 1]", T_GEOM, "components: only each triangle's first edge joins"),
    # --- io: rigs, OBJ, writing like the source, UDIM numbers --------------------------------------------
    M("io", "eri3d/io/rigs.py", '    sided = base + ("Left" if side == "L" else "Right")', '    sided = base + ("Right" if side == "L" else "Left")', T_RIG,
      "rigs: _L read as Right"),
    M("io", "eri3d/io/rigs.py", "    if base in ARKIT_NAMES:\n        return base, side", '    if base in ARKIT_NAMES:\n        return base, ""', T_RIG,
      "rigs: an unsided blendshape's halves lose their side"),
    M("io", "eri3d/io/rigs.py", "        if not (np.isfinite(w) and 0.0 <= w <= 1.0):", "        if not np.isfinite(w):", T_RIG,
      "rigs: weights outside [0, 1] accepted"),
    M("io", "eri3d/io/rigs.py", "            out[rows.reshape(-1).astype(np.int64)] = vals", "            out[: len(vals)] = vals", T_RIG,
      "rigs: sparse accessor values written at the first rows"),
    M("io", "eri3d/io/rigs.py", "        d = np.concatenate(parts) @ linear.T", "        d = np.concatenate(parts)", T_RIG,
      "rigs: morph targets not moved by the node's transform"),
    M("io", "eri3d/io/rigs.py", "                out += w * self.deltas[shape]", "                out += self.deltas[shape]", T_RIG,
      "rigs: weights ignored"),
    M("io", "eri3d/io/rigs.py", "        and np.array_equal(a.file_vertex[a.faces], b.file_vertex[b.faces])\n", "\n", T_RIG,
      "rigs: same_topology ignores the triangles"),
    M("io", "eri3d/io/obj.py", "            resolved[neg] = np.searchsorted(lines[kind], corner_line[neg]) + idx[neg]",
      "            resolved[neg] = len(lines[kind]) + idx[neg]", T_OBJ, "OBJ: negative indices counted from the file's end"),
    M("io", "eri3d/io/obj.py", "        return np.stack([first, first + i, first + i + 1], axis=1), polygon",
      "        return np.stack([first, first + i + 1, first + i], axis=1), polygon", T_OBJ, "OBJ: fans wound backwards"),
    M("io", "eri3d/io/obj.py", "    which = np.searchsorted(np.asarray(stmt_lines), poly_lines) - 1", "    which = np.searchsorted(np.asarray(stmt_lines), poly_lines)",
      T_OBJ, "OBJ: a face takes the next usemtl/g, not the one in force"),
    M("io", "eri3d/io/obj.py", '        vt[:, 1] = np.where(vt_counts >= 2, vt_rows[:, 1], 0.0)  # "vt u": v = 0', "        vt[:, 1] = vt_rows[:, 1]",
      T_OBJ, "OBJ: 'vt u' gives v = NaN"),
    M("io", "eri3d/io/obj.py", '    line = prefix + " ".join(["%r"] * arr.shape[1]) + "\\n"', '    line = prefix + " ".join(["%.6g"] * arr.shape[1]) + "\\n"',
      T_OBJ, "OBJ: written floats rounded to 6 digits"),
    M("io", "eri3d/io/obj.py", "                if end > start and text[end - 1] == 13:  # keep a \\\\r\\\\n line ending\n                    out.append(b\"\\r\")",
      "                if False:\n                    pass", T_OBJ, "OBJ rewrite: CRLF line endings lost"),
    M("io", "eri3d/io/meshwrite.py", "            repl[line] += b\" \" + b\" \".join(tokens[4:])", "            pass", T_WRITE,
      "write like source: w / colour numbers of v lines dropped"),
    M("io", "eri3d/io/meshwrite.py", "            turned = np.einsum(\"nij,nj->ni\", rot[cv[moved]], obj.vn[cvn[moved]])", "            turned = obj.vn[cvn[moved]]",
      T_WRITE, "write like source: vn lines not turned"),
    M("io", "eri3d/io/meshwrite.py", "        if b - a == 1 or cont[a + 1 : b].all():", "        if b - a == 1:", T_WRITE,
      "rebuilt OBJ: quads written as triangles"),
    M("io", "eri3d/io/meshwrite.py", "                s = str(int(fv[vtx]) + 1)", "                s = str(vtx + 1)", T_WRITE,
      "rebuilt OBJ: faces index loaded vertices, not the file's"),
    M("io", "eri3d/io/meshwrite.py", '        names = {t: f"{stem}{label}.png" if t == ANY_TILE else f"{stem}{label}.{t}.png" for t in s.images}',
      '        names = {t: f"{stem}{label}.png" if t == ANY_TILE else f"{stem}{label}_{t}.png" for t in s.images}', T_UDIM,
      "texture files: _1001 instead of .1001"),
    M("io", "eri3d/io/meshwrite.py", "            refs[m] = files[tiles[0]] if len(tiles) == 1 else ref", "            refs[m] = ref", T_UDIM,
      "MTL: a one-tile material names the <UDIM> set"),
    M("io", "eri3d/io/meshfiles.py", "    return np.where(ok, 1001 + k + 10 * m, -1)", "    return np.where(ok, 1001 + 10 * k + m, -1)", T_UDIM,
      "UDIM number: u and v swapped"),
    M("io", "eri3d/io/meshfiles.py", "    straddles = ((local < -TILE_SLACK) | (local > 1 + TILE_SLACK)).any(axis=(1, 2))",
      "    straddles = (local > 1 + TILE_SLACK).any(axis=(1, 2))", T_UDIM, "tiles: straddling below a tile not seen"),
    # --- texture: UDIM tiles -----------------------------------------------------------------------------
    M("texture", "eri3d/texture/udim.py", "    return (int(tile) - 1001) % 10, (int(tile) - 1001) // 10", "    return (int(tile) - 1001) // 10, (int(tile) - 1001) % 10",
      T_UDIM, "UDIM tile offset: k and m swapped"),
    M("texture", "eri3d/texture/udim.py", "offset = np.array([[b.col / n, (n - b.row - s) / n] for b in self.blocks]",
      "offset = np.array([[b.col / n, b.row / n] for b in self.blocks]", T_UDIM, "atlas block offset: v from the top"),
    M("texture", "eri3d/texture/udim.py", "        return (uv - km[block]) * scale[block][..., None] + offset[block]", "        return uv * scale[block][..., None] + offset[block]",
      T_UDIM, "to_atlas: the tile's offset not removed"),
    M("texture", "eri3d/texture/udim.py", "                if frac > OVERLAP_TOLERANCE:\n                    problems[m] = f\"overlapping UVs ({100 * frac:.1f}% of the covered texels covered twice)\"",
      "                if False:\n                    pass", T_UDIM, "plan_tiles: overlapping UVs within a material kept"),
    M("texture", "eri3d/texture/udim.py", "            if straddles[mine].any():", "            if False:", T_UDIM, "plan_tiles: straddling UVs kept"),
]
# fmt: on

C = "tests/test_meshcore.py::test_"
PINS = {
    "Umeyama without the reflection guard: a mirrored mesh registers as a reflection": "the_similarity_of_mirrored_points_is_a_rotation_not_a_reflection",
    "landmark index bound < len -> <= len": "a_landmark_index_one_past_the_last_vertex_is_refused_by_name",
    "the residual bound: rms or p95 -> and": "each_fit_bound_alone_refuses_the_fit",
    "the deformation bound not checked": "each_fit_bound_alone_refuses_the_fit",
    "the flipped-faces bound not checked": "each_fit_bound_alone_refuses_the_fit",
    "robust similarity: no Tukey reweighting (an outlier bends the fit)": "an_outlier_landmark_gets_no_weight_and_does_not_bend_the_similarity",
    "dense map: far vertices not unmapped": "the_dense_map_leaves_far_points_unmapped_and_keeps_points_to_their_part",
    "surface_map: points not kept to their part": "the_dense_map_leaves_far_points_unmapped_and_keeps_points_to_their_part",
    "resample_ratio: the validity row inverted": "resampled_ratio_is_valid_exactly_where_the_model_texel_is",
    "rigid parts' Kabsch without the reflection guard": "rigid_fit_recovers_a_rotation_and_never_mirrors",
    "rigid parts' Kabsch: rotation transposed": "rigid_fit_recovers_a_rotation_and_never_mirrors",
    "rigid parts follow the (zero) skin motion instead of the model's": "skin_rigid_and_follow_parts_move_by_their_rules",
    "follow parts: the offset not turned with the skin": "skin_rigid_and_follow_parts_move_by_their_rules",
    "follow parts anchored on the neutral skin": "skin_rigid_and_follow_parts_move_by_their_rules",
    "unmapped skin does not move (no harmonic fill)": "skin_rigid_and_follow_parts_move_by_their_rules",
    "non-rigid ICP: border edge k not the one opposite corner k": "the_border_flag_of_a_triangle_edge_is_the_edge_opposite_that_corner",
    "non-rigid ICP: the distance threshold ignored": "the_fit_gives_no_data_term_to_pairs_beyond_the_distance_threshold",
    "parts: names matched case-sensitively": "parts_share_the_skins_material_and_names_are_read_in_any_case",
    "parts: the skin is the largest piece even with landmarks": "the_skin_is_the_piece_holding_the_landmarks_not_the_largest",
    "parts: pieces sharing the skin's material not skin": "parts_share_the_skins_material_and_names_are_read_in_any_case",
    "parts: vertices at one position not joined (split seams cut pieces)": "vertices_of_one_material_at_one_position_are_one_piece",
    "source: the trust mask (carried geometry misses A') dropped": "the_detail_eri_is_not_trusted_where_the_carried_geometry_misses_a_prime",
    "source: the trust tolerance in metres instead of mm": "the_detail_eri_is_not_trusted_where_the_carried_geometry_misses_a_prime",
    "source: A' taken in its own loaded order": "a_pair_source_reads_a_prime_through_the_files_own_vertex_indices",
    "barycentrics clipped but not renormalised": "barycentrics_are_clipped_to_the_triangle_and_sum_to_one",
    "barycentrics not clipped to the triangle": "barycentrics_are_clipped_to_the_triangle_and_sum_to_one",
    "closest: squared distances reported": "closest_points_and_distances_on_a_triangle",
    "boundary edges: every edge": "borders_and_pieces_of_small_meshes",
    "components: join ignored": "borders_and_pieces_of_small_meshes",
    "components: only each triangle's first edge joins": "borders_and_pieces_of_small_meshes",
    "rigs: sparse accessor values written at the first rows": "a_sparse_morph_target_under_a_turned_scaled_node_is_read_in_the_meshs_frame",
    "rigs: morph targets not moved by the node's transform": "a_sparse_morph_target_under_a_turned_scaled_node_is_read_in_the_meshs_frame",
    "rigs: weights ignored": "a_sparse_morph_target_under_a_turned_scaled_node_is_read_in_the_meshs_frame",
    "rigs: same_topology ignores the triangles": "same_topology_compares_the_triangles_not_only_their_counts",
    "OBJ rewrite: CRLF line endings lost": "rewriting_a_crlf_obj_keeps_its_line_endings",
    "OBJ: negative indices counted from the file's end": "negative_obj_indices_count_back_from_the_face_line_not_the_files_end",
    "flipped fraction counts the unturned faces": "the_flipped_fraction_counts_the_triangles_turned_over",
    "texel_map: eyes, teeth and lashes carry the ERI": "only_the_skin_carries_the_eri_into_the_users_layout",
    "non-rigid ICP: back-facing pairs take a data term": "the_fit_gives_no_data_term_to_pairs_whose_normals_face_away",
    "OBJ: 'vt u' gives v = NaN": "an_obj_vt_line_with_u_alone_has_v_zero",
    "write like source: w / colour numbers of v lines dropped": "an_obj_written_like_its_source_keeps_the_colour_numbers_of_moved_v_lines",
    "rebuilt OBJ: quads written as triangles": "a_ply_quad_written_as_obj_stays_one_quad_on_the_files_vertices",
    "source: direct geometry indexed by loaded vertex, not file vertex": "direct_geometry_moves_each_file_vertex_of_b_by_as_motion_there",
    "source: auto never picks direct geometry": "direct_geometry_moves_each_file_vertex_of_b_by_as_motion_there",
}
"""Mutants (by description) and the test written for each when the module's tests did not
kill it (tests/test_meshcore.py): run after the module's tests, to give the rate after."""
_unknown = set(PINS) - {m.what for m in MUTANTS}
assert not _unknown, _unknown
MUTANTS = [
    Mutant(m.package, m.path, m.old, m.new, m.tests, m.what, (C + PINS[m.what],)) if m.what in PINS else m
    for m in MUTANTS
]


def _copy(dst: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", ".git", "*.egg-info", "build", ".pytest_cache")
    for name in ("eri3d", "tests", "scripts", "assets"):
        shutil.copytree(ROOT / name, dst / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, dst / name)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--only",
        action="append",
        default=[],
        help="Run the mutants whose package, file or description contains this (repeat for any of several).",
    )
    ap.add_argument("--before", action="store_true", help="Do not run the pin tests (the rate before them).")
    ap.add_argument(
        "--no-baseline", action="store_true", help="Skip running each test selection once on the unmutated copy."
    )
    ap.add_argument("--list", action="store_true", help="List the mutants and exit.")
    ap.add_argument("--jobs", type=int, default=1, help="Mutants run at once, each worker in its own scratch copy.")
    ap.add_argument(
        "--timeout", type=float, default=3600.0, help="Seconds per mutant before it counts as killed (hang)."
    )
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or any(o in f"{m.package} {m.path} {m.what}" for o in args.only)]
    if args.list:
        for m in chosen:
            hits = (ROOT / m.path).read_text().count(m.old)
            flag = "" if hits == 1 else f"  [does not apply: {hits} matches]"
            print(f"{m.package:9} {m.path:36} {m.what}{flag}")
        return 0
    work = Path(tempfile.mkdtemp(prefix="eri3d-mutants-"))
    _copy(work)
    _preload()
    jobs = max(1, args.jobs)
    results = work / "results.jsonl"
    try:
        broken = set() if args.no_baseline else _baseline(chosen, work, args.timeout)
        workers = []
        for w in range(jobs):
            mine = work / f"copy{w}"
            _copy(mine)
            pid = os.fork()
            if pid == 0:  # a worker: its share of the mutants, in its own copy
                code = 0
                try:
                    for k, m in enumerate(chosen, 1):
                        if (k - 1) % jobs == w:
                            _mutant(k, len(chosen), m, mine, broken, args, results)
                except BaseException:  # noqa: BLE001 - reported, then the worker ends
                    import traceback

                    traceback.print_exc()
                    code = 1
                os._exit(code)
            workers.append(pid)
        for pid in workers:
            os.waitpid(pid, 0)
        tally: dict[str, list[int]] = {}
        rows = [json.loads(line) for line in results.read_text().splitlines()] if results.exists() else []
        for r in rows:
            row = tally.setdefault(r["package"], [0, 0, 0])
            row[0] += r["killed"]
            row[1] += r["after"]
            row[2] += 1
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print("\npackage    killed by the module's tests / tried   killed with the pin tests / tried")
    tally = {p: tally[p] for p in dict.fromkeys(m.package for m in chosen) if p in tally}
    tally["all"] = [sum(v[i] for v in tally.values()) for i in range(3)]
    for package, (killed, after, tried) in tally.items():
        t = max(tried, 1)
        print(
            f"{package:10} {killed:3d} / {tried:<3d} ({100 * killed / t:3.0f} %)"
            f"   {after:3d} / {tried:<3d} ({100 * after / t:3.0f} %)"
        )
    return 0


def _mutant(k: int, n: int, m: Mutant, work: Path, broken: set, args, results: Path) -> None:
    """Plant mutant ``m`` in the copy ``work``, run its tests (then its pins), restore the file."""
    label = f"[{k}/{n}] {m.package}:"
    if m.tests in broken:
        print(f"{label} NOT COUNTED (its tests fail unmutated): {m.what}", flush=True)
        return
    path = work / m.path
    original = path.read_text()
    hits = original.count(m.old)
    if hits != 1:
        print(f"{label} NOT APPLICABLE ({hits} matches): {m.what}", flush=True)
        return
    path.write_text(original.replace(m.old, m.new))
    t0 = time.perf_counter()
    try:
        killed, how = _run_tests(m.tests, work, args.timeout)
        after = killed
        if not killed and m.pins and not args.before:
            after, how = _run_tests(m.pins, work, args.timeout)
    finally:
        path.write_text(original)
    with open(results, "a") as fh:  # one short line per write: appends do not interleave
        fh.write(json.dumps({"package": m.package, "what": m.what, "killed": killed, "after": after}) + "\n")
    state = "killed" if killed else "killed by its pin test" if after else "SURVIVED"
    print(f"{label} {state} ({time.perf_counter() - t0:.0f} s) {m.what} -- {how}", flush=True)


def _preload() -> None:
    """Import the third-party libraries the tests use once, before forking: every test run
    is a fork of this process that imports only eri3d (from the scratch copy) itself, which
    saves seconds of start-up per mutant on a loaded machine."""
    import importlib

    for name in ("numpy", "scipy.sparse", "scipy.sparse.linalg", "scipy.spatial", "scipy.sparse.csgraph",
                 "scipy.ndimage", "PIL.Image", "trimesh", "igl", "pytest", "typer", "rich"):  # fmt: skip
        try:
            importlib.import_module(name)
        except ImportError:
            pass


def _run_tests(tests: tuple[str, ...], work: Path, timeout: float) -> tuple[bool, str]:
    """(whether the tests failed, pytest's last line), run in a fork of this process in the
    scratch copy ``work`` (eri3d imported from there)."""
    out = work / ".pytest-out.txt"
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        code = 99
        try:
            fd = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            os.chdir(work)
            sys.path.insert(0, str(work))
            os.environ["PYTHONPATH"] = str(work)
            os.environ["PYOPENGL_PLATFORM"] = "egl"
            import pytest

            code = int(pytest.main(["-x", "-q", "-p", "no:cacheprovider", *_split(tests)]))
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
    deadline = time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return True, "timed out"
        time.sleep(0.5)
    lines = out.read_text(errors="replace").strip().splitlines() if out.exists() else []
    return os.waitstatus_to_exitcode(status) != 0, (lines or [""])[-1]


def _baseline(chosen: list[Mutant], work: Path, timeout: float) -> set[tuple[str, ...]]:
    """Every test selection once on the unmutated copy; the ones that fail (a mutant
    cannot be killed by tests that fail anyway)."""
    broken = set()
    for tests in dict.fromkeys(m.tests for m in chosen):
        t0 = time.perf_counter()
        failed, how = _run_tests(tests, work, timeout)
        state = "FAILS UNMUTATED" if failed else "passes"
        print(f"[baseline] {state} ({time.perf_counter() - t0:.0f} s) {' '.join(tests)[:100]} -- {how}", flush=True)
        if failed:
            broken.add(tests)
    return broken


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
