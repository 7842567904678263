"""Every command of README.md's ``bash`` blocks, checked so the README cannot drift.

``python scripts/readme/readme_commands.py`` (the check; ``tests/test_readme.py`` runs it): each
``eri3d`` command line is expanded into concrete variants -- each ``a|b`` alternative and
each ``[optional]`` part taken at least once, placeholders (``DIR``, ``A.png``, ``N``, ...)
replaced -- and every variant is parsed by the real command line (option names, types,
choices, arguments), without running it; every ``python scripts/X.py`` exists and its
``--help`` runs (imports included); every file a command names exists where a user
finds it (``assets/examples/...`` in the checkout and through ``eri3d examples``).

``python scripts/readme/readme_commands.py --run`` runs each ``eri3d`` command for real, the
first variant of each line, in a scratch folder, with the example inputs from ``eri3d
examples`` and small sizes appended (``--size 64 --texture-size 64 --subdivisions 0``
where a command has them) so that the whole README takes minutes. It runs whichever
``eri3d`` is installed (``.ci/wheel-check`` runs it from the built wheel, outside the
checkout); commands that need an extra that is missing are reported as skipped.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

PLACEHOLDERS = {
    "DIR": "{out}",
    "A.png": "{ex}/a.png",
    "A_prime.png": "{ex}/a_prime.png",
    "B.png": "{ex}/b.png",
    "a.json": "{ex}/a.json",
    "ap.json": "{ex}/a_prime.json",
    "b.json": "{ex}/b.json",
    "face.png": "{ex}/a.png",
    "head.obj": "{work}/head.obj",
    "marks.json": "{work}/head_landmarks.json",
    "L": "{work}/head_landmarks.json",
    "MESH": "{work}/head.obj",
    "rig/": "{work}/rig",
    "video.mp4": "{work}/video.mp4",
    "frames/": "{work}/frames",
    "'f*.png'": "{work}/frames/f*.png",
    "N": "2",
    "S": "0",
    "K": "1",
    "FILE": "{work}/tiny_config.json",
    "ADDRESS": "tcp://127.0.0.1:1",
    "CHECK": "eq1_lambert",
}
"""README placeholder -> concrete value (``{ex}``: the examples, ``{work}``: the scratch
folder, ``{out}``: the command's output folder)."""

SMALL = {
    "--size": "64",
    "--texture-size": "64",
    "--subdivisions": "0",
    "--mesh-subdivisions": "0",
    "--supersample": "1",
}
"""Appended in ``--run`` to a command that has the option and does not give it."""

RUN_EXTRA = {"validate": ["--quick", "--only", "eq1_lambert"], "dataset": ["--config", "{work}/tiny_config.json"]}
"""Further options appended in ``--run`` (the full validation takes many minutes)."""

NOT_RUN = {
    "demo": "the demo runs in .ci/wheel-check (demo --quick) and in tests/test_demo.py",
    "--scheduler": "needs a Dask cluster (tests/test_dataset.py runs one)",
    "head.obj": "the user-mesh registration takes minutes (tests/test_usermesh.py runs it)",
}
"""Variants not run by ``--run`` (why), matched on a word of the command line."""


# --- reading the README ---------------------------------------------------------------------------


def command_lines(text: str) -> list[tuple[int, str]]:
    """``(line number, command)`` of every command in the ``bash`` blocks: comments removed,
    ``a && b`` split into two."""
    out, inside = [], False
    for number, line in enumerate(text.splitlines(), start=1):
        if line.startswith("```"):
            inside = line.strip() == "```bash" and not inside
            continue
        if not inside or not line.strip():
            continue
        code = re.sub(r"\s+#\s.*$", "", line).strip()
        out += [(number, part.strip()) for part in code.split("&&") if part.strip()]
    return out


def _tokens(command: str) -> list[str]:
    spaced = command.replace("[", " [ ").replace("]", " ] ")
    return [t for t in re.split(r"\s+", spaced) if t]


def _parse_seq(tokens: list[str], i: int):
    """Items until ``|`` or ``]``: ``("word", [alternatives])`` or ``("opt", [sequences])``."""
    items = []
    while i < len(tokens) and tokens[i] not in ("|", "]"):
        t = tokens[i]
        if t == "[":
            alts, i = _parse_alts(tokens, i + 1)
            if i >= len(tokens) or tokens[i] != "]":
                raise ValueError(f"unclosed [ in {' '.join(tokens)}")
            items.append(("opt", alts))
        else:
            items.append(("word", t.split("|") if "|" in t and not t.startswith("'") else [t]))
        i += 1
    return items, i


def _parse_alts(tokens: list[str], i: int):
    alts = []
    seq, i = _parse_seq(tokens, i)
    alts.append(seq)
    while i < len(tokens) and tokens[i] == "|":
        seq, i = _parse_seq(tokens, i + 1)
        alts.append(seq)
    return alts, i


def _choose(seq, k: int, *, bare: bool = False) -> list[str]:
    """Variant ``k``: alternative ``k mod n`` at every choice point, every optional part
    taken (``bare``: the first alternative, no optional part)."""
    out = []
    for kind, alts in seq:
        if kind == "word":
            out.append(alts[0 if bare else k % len(alts)])
        elif not bare:
            out += _choose(alts[k % len(alts)], k)
    return out


def _width(seq) -> int:
    w = 1
    for kind, alts in seq:
        w = max(w, len(alts))
        if kind == "opt":
            w = max([w] + [_width(a) for a in alts])
    return w


def _top(command: str) -> list:
    """The command's alternatives at the top level (``eri3d dataset --verify DIR | --score
    DIR``): each after the first shares the first's leading words (command and name)."""
    alts, _ = _parse_alts(_tokens(command), 0)
    lead = []
    for item in alts[0]:
        if item[0] != "word" or item[1][0].startswith("-"):
            break
        lead.append(item)
    return [alts[0]] + [lead + a for a in alts[1:]]


def bare(command: str) -> list[str]:
    """The plainest variant of ``command``: the first alternative, no optional part."""
    return _choose(_top(command)[0], 0, bare=True)


def variants(command: str) -> list[list[str]]:
    """Token lists of ``command`` that take every alternative at least once (each with
    every optional part), and its :func:`bare` variant."""
    seen, out = set(), []
    for seq in _top(command):
        for v in [_choose(seq, k) for k in range(_width(seq))] + [_choose(seq, 0, bare=True)]:
            if tuple(v) not in seen:
                seen.add(tuple(v))
                out.append(v)
    return out


def concrete(tokens: list[str], **where) -> list[str]:
    return [PLACEHOLDERS.get(t, t).format(**where) for t in tokens]


# --- checking -----------------------------------------------------------------------------------


def parse_only(args: list[str]) -> str | None:
    """Parse ``eri3d ARGS`` with the real command line without running it; the error, or None."""
    import typer

    from eri3d.app.cli import app

    group = typer.main.get_command(app)
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # --version prints while it is parsed
            ctx = group.make_context("eri3d", list(args), resilient_parsing=False)
            rest = [*getattr(ctx, "_protected_args", getattr(ctx, "protected_args", [])), *ctx.args]
            if not rest:
                return None  # global options only (eri3d --version)
            name, cmd, rest = group.resolve_command(ctx, rest)
            cmd.make_context(name, rest, parent=ctx)
    except Exception as exc:  # click's UsageError / Exit, whichever copy of click typer runs on
        if type(exc).__name__ == "Exit" and getattr(exc, "exit_code", 1) == 0:
            return None  # --version, --help: eager options that end the parse
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        return f"{type(exc).__name__}: {message}"
    return None


def check(readme: Path) -> list[str]:
    """Problems of the README's commands (empty: every one parses, every script and file is there)."""
    problems = []
    where = {"ex": str(ROOT / "assets" / "examples"), "work": "/tmp/w", "out": "/tmp/w/out"}
    for number, command in command_lines(readme.read_text(encoding="utf-8")):
        words = command.split()
        if words[0] == "eri3d":
            for v in variants(command):
                error = parse_only(concrete(v[1:], **where))
                if error:
                    problems.append(f"README.md:{number}: `{' '.join(v)}`: {error}")
            for path in re.findall(r"assets/\S+", command):
                if not (ROOT / path).exists():
                    problems.append(f"README.md:{number}: {path}: no such file in the checkout")
        elif words[:2] == ["python", "-m"] or words[0] == "pip":
            continue  # the install and test commands: .ci/run runs them verbatim
        elif words[0] == '"$BLENDER_PYTHON"':
            continue  # Blender's own Python installing eri3d (tests/test_blender.py runs the add-on)
        elif words[0] == "python" and words[1].startswith("scripts/"):
            script = ROOT / words[1]
            if not script.is_file():
                problems.append(f"README.md:{number}: {words[1]}: no such script")
                continue
            r = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True, cwd=ROOT)
            if r.returncode != 0:
                last = (r.stderr.strip().splitlines() or ["(no output)"])[-1]
                problems.append(f"README.md:{number}: python {words[1]} --help: exit {r.returncode}: {last}")
        else:
            problems.append(f"README.md:{number}: `{command}`: not a command this check knows how to check")
    return problems


# --- running ------------------------------------------------------------------------------------


def _setup(work: Path) -> None:
    """The inputs the README's placeholders stand for: the examples (``eri3d examples``), a
    head mesh with its landmarks, a rig folder (its neutral and two smile shapes), a short
    video and its frames, a tiny dataset config."""
    subprocess.run(["eri3d", "--quiet", "examples", str(work / "examples")], check=True)
    import imageio.v2 as iio
    import numpy as np

    from eri3d.faces.model import load_face_model
    from eri3d.io.meshfiles import write_obj

    model = load_face_model()
    mesh = model.mesh("diego", "neutral", subdivisions=0)
    write_obj(work / "head.obj", mesh, texture_bits=8)
    marks = dict(zip(model.landmark_names, model.landmarks(mesh).tolist()))
    (work / "head_landmarks.json").write_text(json.dumps(marks))
    (work / "frames").mkdir()
    frames = [iio.imread(work / "examples" / f) for f in ("a.png", "a_prime.png", "a_prime.png", "a.png")]
    for k, frame in enumerate(frames):
        iio.imwrite(work / "frames" / f"f{k}.png", frame)
    with iio.get_writer(work / "video.mp4", fps=4, codec="libx264", macro_block_size=16) as writer:
        for frame in frames:
            writer.append_data(np.ascontiguousarray(frame[..., :3]))
    (work / "rig").mkdir()  # a rig folder as ICT's: a neutral and ARKit-named shapes of its topology
    write_obj(work / "rig" / "neutral.obj", mesh, texture_bits=8)
    for name in ("mouthSmileLeft", "mouthSmileRight"):
        shape = model.mesh("diego", {name: 1.0}, subdivisions=0, wrinkles=False)  # the same topology and UVs
        write_obj(work / "rig" / f"{name}.obj", shape, texture_bits=8)
    tiny = {"resolution": 64, "subdivisions": 1, "texture_size": 256, "passes": ["uv"]}
    (work / "tiny_config.json").write_text(json.dumps(tiny))


def _options(args: list[str]) -> set[str]:
    import typer

    from eri3d.app.cli import app

    group = typer.main.get_command(app)
    name = next((a for a in args if not a.startswith("-")), None)
    cmd = group.commands.get(name)
    return {o for p in cmd.params for o in getattr(p, "opts", [])} if cmd else set()


def run(readme: Path, work: Path) -> int:
    """Run the :func:`bare` variant of each ``eri3d`` line in the README's order (a file one
    command writes, e.g. ``track.csv``, is the next one's input); prints one line per
    command; returns the number that failed."""
    from importlib.util import find_spec

    has_landmarks = find_spec("mediapipe") is not None
    has_bpy = find_spec("bpy") is not None
    _setup(work)
    where = {"ex": str(work / "examples"), "work": str(work)}
    failed = 0
    for number, command in command_lines(readme.read_text(encoding="utf-8")):
        if not command.startswith("eri3d"):
            continue
        tokens = bare(command)
        why = next((w for key, w in NOT_RUN.items() if key in tokens), None)
        if why is None and not has_landmarks and ("map2d" in tokens and "--points-a" not in tokens or any(
            t in tokens for t in ("--from-photo", "track"))):  # fmt: skip
            why = "needs the landmarks extra (pip install 'eri3d[landmarks]')"
        if why is None and not has_bpy and tokens[1:3] == ["blender", "wrinklemaps"]:
            why = "needs the blender extra (bpy, Python 3.11; tests/test_blender.py runs it)"
        if why:
            print(f"README.md:{number}: skipped `{command}`: {why}", flush=True)
            continue
        name = next((t for t in tokens[1:] if not t.startswith("-")), "version")
        args = concrete(tokens[1:], **where, out=str(work / f"out-{name}"))
        have = _options(args)
        args += [x for opt, v in SMALL.items() if opt in have and opt not in args for x in (opt, v)]
        if not any(a in ("--verify", "--score") for a in args):
            args += [a.format(**where) for a in RUN_EXTRA.get(name, [])]
        t0 = time.perf_counter()
        r = subprocess.run(["eri3d", *args], cwd=work, capture_output=True, text=True)
        seconds = time.perf_counter() - t0
        ok = r.returncode == 0
        failed += not ok
        last = (r.stderr.strip().splitlines() or r.stdout.strip().splitlines() or [""])[-1]
        shown = shlex.join(args).replace(str(work) + "/", "")
        print(f"README.md:{number}: {'ok' if ok else 'FAILED'} ({seconds:.0f} s) `eri3d {shown}`", flush=True)
        if not ok:
            print(f"    exit {r.returncode}: {last}")
    return failed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true", help="Run every eri3d command (minutes), not only parse it.")
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md")
    args = ap.parse_args(argv)
    if not args.run:
        problems = check(args.readme)
        for p in problems:
            print(p)
        print(f"readme commands: {len(command_lines(args.readme.read_text()))} checked, {len(problems)} problems")
        return 1 if problems else 0
    work = Path(tempfile.mkdtemp(prefix="eri3d-readme-"))
    try:
        failed = run(args.readme, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"readme commands: {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    sys.exit(main())
