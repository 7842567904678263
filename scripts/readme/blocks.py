"""The README's generated blocks: where each lives, what regenerates it, and a staleness check.

    python scripts/readme/blocks.py                    # copy every headline into the README
    python scripts/readme/blocks.py --regenerate demo,dataset   # rerun their generators first
    python scripts/readme/blocks.py --regenerate all   # every generator (hours on 2 cores)
    python scripts/readme/blocks.py --check            # exit 1 when a README headline is stale

Measured tables live beside the scripts that measure them (``scripts/*/*.md``), between
``<!-- NAME:start -->`` and ``<!-- NAME:end -->``; each such file also holds a one-paragraph
headline, ``<!-- NAME-headline:start -->`` ... ``<!-- NAME-headline:end -->``, that the
README carries as a copy. The generator of a block rewrites both in its file
(:func:`replace_block`); this script copies the headlines into the README, and ``--check``
(run by ``tests/test_readme.py``) fails when a README headline differs from its file's, when
a registered block is missing, or when the README carries a headline nobody registered.
Blocks whose generator is ``None`` are pasted from the output named in ``source`` (their
headline is written by hand from the table beside it).
"""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@dataclass(frozen=True)
class Block:
    name: str
    file: str  # relative to the checkout
    source: str  # the command whose output the block is
    generator: str | None  # the command that rewrites the block in ``file``; None: pasted from ``source``


BLOCKS = (
    Block("demo", "scripts/readme/demo.md", "eri3d demo", "python scripts/readme/update_readme.py"),
    Block(
        "dataset",
        "scripts/studies/dataset_headline.md",
        "eri3d dataset --n 200 --seed 2001; eri3d dataset --score",
        "python scripts/studies/dataset_headline.py",
    ),
    Block(
        "photo",
        "scripts/studies/photo_driver_study.md",
        "python scripts/studies/photo_driver_study.py",
        "python scripts/studies/photo_driver_study.py --markdown scripts/studies/photo_driver_study.md",
    ),
    Block(
        "realheads",
        "scripts/bench/bench_realheads.md",
        "python scripts/bench/bench_realheads.py",
        "python scripts/bench/bench_realheads.py --presets smile --auto 12 --write scripts/bench/bench_realheads.md",
    ),
    Block("usermesh", "scripts/bench/bench_usermesh.md", "python scripts/bench/bench_usermesh.py", None),
    Block(
        "ictgroundtruth",
        "scripts/studies/ict_groundtruth.md",
        "python scripts/studies/ict_groundtruth.py",
        "python scripts/studies/ict_groundtruth.py --figure assets/readme/ict_groundtruth.png "
        "--write scripts/studies/ict_groundtruth.md",
    ),
    Block("remeshedsource", "scripts/studies/remeshed_source.md", "python scripts/studies/remeshed_source.py", None),
    Block("validate", "scripts/readme/validation.md", "eri3d validate", None),
    Block("blender", "scripts/readme/validation.md", "eri3d validate --only blender", None),
    Block("bench", "scripts/bench/bench_all.md", "python scripts/bench/bench_all.py", None),
    Block("mutation", "scripts/studies/mutation_pass.md", "python scripts/studies/mutation_pass.py", None),
)


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:start -->", f"<!-- {name}:end -->"


def find_block(text: str, name: str) -> str | None:
    """The text between ``name``'s markers (without them), or None when they are absent."""
    start, end = _markers(name)
    m = re.search(re.escape(start) + r"\n?(.*?)\n?" + re.escape(end), text, flags=re.S)
    return None if m is None else m.group(1)


def replace_block(path: Path, name: str, body: str) -> None:
    """Rewrite ``name``'s block in ``path`` (appended when the file has none; the file is
    made when missing), atomically."""
    from eri3d.io.images import write_text

    start, end = _markers(name)
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    block = f"{start}\n{body.strip()}\n{end}"
    if find_block(text, name) is None:
        text = (text.rstrip() + "\n\n" if text.strip() else "") + block + "\n"
    else:
        text = re.sub(re.escape(start) + r".*?" + re.escape(end), lambda _: block, text, flags=re.S)
    write_text(path, text)


def problems(readme: Path = README) -> list[str]:
    """Why the README's headlines are stale (empty: they are not)."""
    out = []
    text = readme.read_text(encoding="utf-8")
    known = {b.name for b in BLOCKS}
    for name in re.findall(r"<!-- ([\w-]+)-headline:start -->", text):
        if name not in known:
            out.append(f"README.md: headline {name!r} is not a block of scripts/readme/blocks.py")
    for b in BLOCKS:
        path = ROOT / b.file
        source = path.read_text(encoding="utf-8") if path.is_file() else ""
        if find_block(source, b.name) is None:
            out.append(f"{b.file}: no {b.name} block (regenerate: {b.generator or 'paste the output of ' + b.source})")
        want = find_block(source, f"{b.name}-headline")
        if want is None:
            out.append(f"{b.file}: no {b.name}-headline block")
            continue
        got = find_block(text, f"{b.name}-headline")
        if got is None:
            out.append(f"README.md: no {b.name}-headline block (the headline of {b.file})")
        elif got.strip() != want.strip():
            out.append(f"README.md: the {b.name} headline differs from {b.file}'s: run python scripts/readme/blocks.py")
    return out


def copy_headlines(readme: Path = README) -> int:
    """Copy every block's headline into the README; returns how many changed."""
    changed = 0
    for b in BLOCKS:
        want = find_block((ROOT / b.file).read_text(encoding="utf-8"), f"{b.name}-headline")
        text = readme.read_text(encoding="utf-8")
        if want is not None and find_block(text, f"{b.name}-headline") not in (None, want):
            replace_block(readme, f"{b.name}-headline", want)
            changed += 1
    return changed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--regenerate", default="", help="comma-separated block names, or 'all'")
    ap.add_argument("--check", action="store_true", help="only report stale headlines (exit 1 if any)")
    args = ap.parse_args()
    if args.check:
        found = problems()
        print("\n".join(found) or "README headlines are up to date")
        return 1 if found else 0
    names = {b.name for b in BLOCKS} if args.regenerate == "all" else set(filter(None, args.regenerate.split(",")))
    for b in BLOCKS:
        if b.name in names:
            if b.generator is None:
                print(f"{b.name}: pasted from `{b.source}`; rerun it and paste into {b.file}")
                continue
            print(f"{b.name}: {b.generator}")
            subprocess.run([sys.executable, *shlex.split(b.generator)[1:]], cwd=ROOT, check=True)
    print(f"{copy_headlines()} README headline(s) updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
