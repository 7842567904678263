"""``eri3d dataset`` under faults, measured: SIGKILLs of the process group at random moments,
kinds of damage to a finished set, a full disk, two runs on one folder.

``python scripts/studies/dataset_faults.py [--kills 24] [--n 4]`` makes a reference set (a tiny
config), then:

* kills: starts ``eri3d dataset --workers 2`` on a fresh folder, SIGKILLs its whole process
  group after a random delay, resumes with the same command and counts a kill survived when
  the resumed set passes ``--verify`` and is byte-identical to the reference;
* damage: copies the reference, damages it one way (:data:`DAMAGES`), and counts it
  *detected* when ``--verify`` exits 2 and *repaired* when a resume then exits 0 and leaves
  the set passing ``--verify``, byte-identical to the reference;
* disk full: runs into a 2 MB tmpfs (needs ``mount``; skipped, saying so, without it) and
  checks the one-line error names the file;
* two runs: starts two runs on one folder at once; one must be refused by name, the other
  complete the set.

Prints one line per trial and the counts. Nothing here is a test: it takes minutes.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.dataset import layout  # noqa: E402

TINY = {
    "resolution": 64,
    "subdivisions": 1,
    "texture_size": 256,
    "passes": ["uv", "normal", "depth"],
    "expression": {"random_probability": 0.4},
    "lights": {"point_probability": 0.3, "b_differs_probability": 0.3},
}
SEED = 11


def eri3d(*args, check=False, **kw) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "eri3d", *map(str, args)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, check=check, **kw)


def make(out: Path, n: int, config: Path, *extra) -> subprocess.CompletedProcess:
    return eri3d("dataset", "--out", out, "--n", n, "--seed", SEED, "--config", config, *extra)


def tree(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != layout.LOCK
    }


def same(a: Path, b: Path) -> bool:
    return tree(a) == tree(b)


def verified(out: Path) -> bool:
    return eri3d("dataset", "--verify", out).returncode == 0


# --- damage -------------------------------------------------------------------------------------


def _flip(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))


def _records(out: Path) -> dict:
    return layout.read_manifest(out).records


def _rewrite(out: Path, records: dict) -> None:
    (out / layout.MANIFEST).write_text("".join(layout.record_line(records[i]) for i in sorted(records)))


def _edit(index: int, fn):
    def damage(out: Path) -> None:
        recs = _records(out)
        fn(recs[index])
        _rewrite(out, recs)

    return damage


def _write(rel: str, data: bytes = b"not part of the set"):
    def damage(out: Path) -> None:
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_bytes(data)

    return damage


DAMAGES = {
    "a flipped byte in arrays.npz": lambda out: _flip(out / layout.sample_folder(1) / "arrays.npz"),
    "a flipped byte in a PNG": lambda out: _flip(out / layout.sample_folder(0) / "B_prime_true.png"),
    "a flipped byte in parameters.json": lambda out: _flip(out / layout.sample_folder(2) / "parameters.json"),
    "a sample file deleted": lambda out: (out / layout.sample_folder(1) / "A.png").unlink(),
    "a sample folder deleted": lambda out: shutil.rmtree(out / layout.sample_folder(2)),
    "an extra file in a sample": _write(f"{layout.sample_folder(0)}/notes.txt"),
    "a folder inside a sample": _write(f"{layout.sample_folder(0)}/sub/deep.txt"),
    "a stray sample folder": _write(f"{layout.SAMPLES}/000099/x.png"),
    "a stray file at the top": _write(".contact_sheet.png.4242.tmp"),
    "a .tmp left by a killed run": _write(f"{layout.TMP}/000001-1-0/arrays.npz"),
    "a torn last manifest line": lambda out: open(out / layout.MANIFEST, "ab").write(b'{"index": 3, "id": "0'),
    "a manifest record's label edited": _edit(1, lambda r: r.update(label="sad" if r["label"] != "sad" else "smile")),
    "a manifest record's parameter edited": _edit(2, lambda r: r["parameters"]["camera"].update(yaw_deg=1.25)),
    "a manifest record's seed edited": _edit(0, lambda r: r.update(seed=r["seed"] + 1)),
    "a manifest record's generator edited": _edit(0, lambda r: r.update(generator={**r["generator"], "version": "0"})),
    "a manifest record's file hash edited": _edit(1, lambda r: r["files"][0].update(sha256="0" * 64)),
    "a manifest record deleted": lambda out: _rewrite(out, {k: v for k, v in _records(out).items() if k != 1}),
    "a manifest record duplicated": lambda out: open(out / layout.MANIFEST, "a").write(
        layout.record_line(_records(out)[0])
    ),
    "manifest lines reordered": lambda out: (out / layout.MANIFEST).write_text(
        "".join(reversed((out / layout.MANIFEST).read_text().splitlines(keepends=True)))
    ),
    "a flipped byte in contact_sheet.png": lambda out: _flip(out / layout.CONTACT_SHEET),
    "a flipped byte in README.md": lambda out: _flip(out / layout.CARD),
    "README.md deleted": lambda out: (out / layout.CARD).unlink(),
    "a flipped byte in config.json": lambda out: _flip(out / layout.CONFIG),
    "manifest.schema.json edited": lambda out: _flip(out / layout.SCHEMA),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=24)
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0, help="Seed of the kill delays.")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="eri3d-faults-"))
    config = work / "tiny.json"
    config.write_text(json.dumps(TINY))
    reference = work / "reference"
    t0 = time.perf_counter()
    make(reference, args.n, config).check_returncode()
    made_s = time.perf_counter() - t0
    print(f"reference: {args.n} samples in {made_s:.0f} s", flush=True)
    rng = random.Random(args.seed)
    try:
        survived = 0
        for k in range(args.kills):
            out = work / f"killed{k}"
            delay = rng.uniform(0.5, made_s * 1.2)
            env = {**os.environ, "PYTHONPATH": str(ROOT)}
            cmd = [sys.executable, "-m", "eri3d", "dataset", "--out", str(out), "--n", str(args.n), "--seed",
                   str(SEED), "--config", str(config), "--workers", "2"]  # fmt: skip
            proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                    start_new_session=True)  # fmt: skip
            time.sleep(delay)
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            before = len(layout.read_manifest(out).records) if out.exists() else 0
            resumed = make(out, args.n, config)
            ok = resumed.returncode == 0 and verified(out) and same(out, reference)
            survived += ok
            print(f"kill {k + 1}: after {delay:.1f} s ({before} recorded) -> {'ok' if ok else 'FAILED'}", flush=True)
            shutil.rmtree(out, ignore_errors=True)
        print(f"kills survived: {survived} / {args.kills}", flush=True)

        detected = repaired = 0
        for name, damage in DAMAGES.items():
            out = work / "damaged"
            shutil.copytree(reference, out)
            damage(out)
            found = eri3d("dataset", "--verify", out)
            resumed = make(out, args.n, config)
            fixed = resumed.returncode == 0 and verified(out) and same(out, reference)
            detected += found.returncode == 2
            repaired += fixed
            first = (found.stderr.strip().splitlines() or [""])[-1].strip()
            print(f"damage '{name}': verify exit {found.returncode} ({first}); resume -> "
                  f"{'repaired' if fixed else 'NOT REPAIRED'}", flush=True)  # fmt: skip
            shutil.rmtree(out)
        print(f"damages detected: {detected} / {len(DAMAGES)}, repaired by a resume: {repaired} / {len(DAMAGES)}")

        mnt = work / "full"
        mnt.mkdir()
        if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2M", "tmpfs", str(mnt)], capture_output=True).returncode:
            print("disk full: skipped (cannot mount a small tmpfs here)")
        else:
            try:
                r = make(mnt / "set", args.n, config)
                line = (r.stderr.strip().splitlines() or [""])[-1]
                named = r.returncode == 2 and "No space left on device" in line and str(mnt) in line
                print(f"disk full: exit {r.returncode}, {line!r} -> {'named' if named else 'NOT NAMED'}")
            finally:
                subprocess.run(["umount", str(mnt)])

        out = work / "twice"
        procs = [subprocess.Popen([sys.executable, "-m", "eri3d", "dataset", "--out", str(out), "--n", str(args.n),
                                   "--seed", str(SEED), "--config", str(config)], cwd=ROOT,
                                  env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for _ in range(2)]  # fmt: skip
        results = [(p.wait(), p.stderr.read()) for p in procs]
        refused = [e for code, e in results if code == 2 and "another eri3d dataset run is writing" in e]
        done = [code for code, _ in results if code == 0]
        ok = len(refused) == 1 and len(done) == 1 and verified(out) and same(out, reference)
        print(f"two runs on one folder: exit codes {[c for c, _ in results]} -> {'ok' if ok else 'FAILED'}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
