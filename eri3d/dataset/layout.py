"""The on-disk layout of a dataset, and the only code that writes or checks it.

::

    DIR/
      dataset.json            header: format, generator, master seed, n, the resolved config
      config.json             the resolved config alone (pass it to --config to remake the set)
      manifest.jsonl          one JSON record per sample (schema: manifest.schema.json), sorted
      manifest.schema.json    JSON Schema of one manifest record (a copy of the package's)
      README.md               the dataset card (parameter distributions, layout, contact sheet)
      contact_sheet.png       the first samples: A, A', B, B_g, B' image ERI, B' true
      samples/000000/         one folder per sample (index zero-padded to 6 digits)
        arrays.npz            every array, lossless (float32 linear light, bool masks): numpy.load
        parameters.json       every parameter of the sample (enough to render it again)
        A.png ...             8-bit sRGB pictures for looking at
      .tmp/                   work in progress, every temporary file (removed at the end of a run)
      .lock                   held by the run writing the folder

Crash safety (a run may be killed at any instruction, or the machine may lose power):

* a sample is written into ``.tmp/<index>-<pid>-<n>/``, every file and the folder are
  fsync'ed, then the folder is renamed to ``samples/<index>`` (a stale folder of that name
  is first renamed away) and ``samples/`` is fsync'ed: a sample folder is complete or absent;
* only then is its record appended to ``manifest.jsonl`` (``O_APPEND``, one ``write``,
  fsync). A torn last line (power loss mid-append) does not parse and is ignored;
* every other file (header, config, manifest, card) is replaced atomically through a
  temporary file inside ``.tmp/``, so a killed run leaves no temporary file elsewhere;
* on resume, a sample counts as done only if its record parses, matches the expected seed
  and generator, every file it lists has the recorded size and sha256 and its folder
  holds nothing else; anything else is regenerated. The manifest is rewritten (atomically)
  with the valid records, sorted by index, at the start and at the end of every run, so a
  finished set's manifest does not depend on the order samples were completed in.

Determinism: file bytes depend only on the sample's parameters. NPZ files are zip archives
written with fixed entry order, fixed timestamps (1980-01-01) and permissions; deflate
(level 1, zlib) is deterministic for one zlib version, ``npz_compression: "none"`` makes
the bytes independent of it. PNGs are written by imageio (no timestamps).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import zipfile
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.ratio import ratio_to_display
from ..errors import InputError
from ..io import atomic
from ..io.images import encode_png

FORMAT = 1
"""Version of this layout (bumped when files or records change meaning)."""

GENERATOR = {"name": "eri3d.dataset", "version": __version__, "format": FORMAT}

HEADER = "dataset.json"
CONFIG = "config.json"
MANIFEST = "manifest.jsonl"
SCHEMA = "manifest.schema.json"
CARD = "README.md"
CONTACT_SHEET = "contact_sheet.png"
SAMPLES = "samples"
TMP = ".tmp"
LOCK = ".lock"
SCORES = "scores"  # written by ``eri3d dataset --score`` (eri3d.dataset.score)
TOP_LEVEL = (HEADER, CONFIG, MANIFEST, SCHEMA, CARD, CONTACT_SHEET, SAMPLES, LOCK, SCORES)
"""Every name a set may hold at its top level (``.tmp`` only while a run works)."""

INDEX_DIGITS = 6
MAX_N = 10**INDEX_DIGITS
"""At most this many samples: sample folders are numbered with :data:`INDEX_DIGITS` digits."""

PICTURES = {
    "A.png": "A",
    "A_prime.png": "A_prime",
    "B.png": "B",
    "B_prime_true.png": "B_prime_true",
    "B_g.png": "B_g",
    "B_prime_image_eri.png": "B_prime_image_eri",
}
"""PNG name -> array: linear images written as 8-bit sRGB (clipped to [0, 1])."""

EXTRA_PICTURES = {
    "eri_image.png": "the ERI, log scale: ratio 1 mid grey, 1/2 black, 2 white",
    "face.png": "the face mask (white)",
    "region.png": "the expression's wrinkle regions (white)",
}


def sample_folder(index: int) -> str:
    """``samples/000012``: the folder of sample ``index``, relative to the dataset."""
    return f"{SAMPLES}/{index:0{INDEX_DIGITS}d}"


# --- file contents ------------------------------------------------------------------------


def encode_npz(arrays: dict[str, np.ndarray], *, compress: bool = True) -> bytes:
    """The bytes of an ``.npz`` file holding ``arrays`` (read it with ``numpy.load``), made
    deterministic: entries in the dict's order, fixed timestamps and permissions, no pickles."""
    buf = io.BytesIO()
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(buf, "w", compression=method, allowZip64=True) as zf:
        for name, array in arrays.items():
            npy = io.BytesIO()
            np.lib.format.write_array(npy, np.ascontiguousarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = method
            info.external_attr = 0o644 << 16
            info.create_system = 3
            zf.writestr(info, npy.getvalue(), compresslevel=1 if compress else None)
    return buf.getvalue()


def to_json(value) -> str:
    """Canonical JSON text of a record or parameters (sorted keys, 2-space indent)."""
    return json.dumps(value, indent=2, sort_keys=True, allow_nan=False) + "\n"


def sample_files(arrays: dict[str, np.ndarray], params: dict, *, png: bool, compress: bool) -> dict[str, bytes]:
    """Name -> bytes of every file of one sample, in a fixed order."""
    files = {"arrays.npz": encode_npz(arrays, compress=compress), "parameters.json": to_json(params).encode()}
    if png:
        for name, key in PICTURES.items():
            files[name] = encode_png(arrays[key])
        files["eri_image.png"] = encode_png(ratio_to_display(arrays["eri_image"]), linear=False)
        files["face.png"] = encode_png(arrays["face"].astype(np.uint8) * np.uint8(255))
        files["region.png"] = encode_png(arrays["region"].astype(np.uint8) * np.uint8(255))
    return files


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# --- durable writes -------------------------------------------------------------------------


def write_atomically(path: Path, data: bytes) -> None:
    """Write ``path`` (a file at the top of a set) so that it holds the old or the new
    bytes, never a mix (:func:`eri3d.io.atomic.atomic_write`: fsync, rename, fsync of the
    folder), the temporary file in the set's ``.tmp/``: a run killed meanwhile leaves it
    only there."""
    path = Path(path)
    atomic.atomic_write(path, data, scratch=path.parent / TMP)


_counter = iter(range(1 << 62))


def write_sample(root: Path, index: int, files: dict[str, bytes]) -> list[dict]:
    """Write one sample's files into ``samples/<index>`` crash-safely (see the module
    docstring); returns the manifest's file entries ``{"path", "sha256", "bytes"}``."""
    root = Path(root)
    tmp_root = root / TMP
    tmp_root.mkdir(exist_ok=True)
    stage = tmp_root / f"{index:06d}-{os.getpid()}-{next(_counter)}"
    stage.mkdir()
    entries = []
    for name, data in files.items():
        atomic.write_durably(stage / name, data)
        entries.append({"path": f"{sample_folder(index)}/{name}", "sha256": sha256(data), "bytes": len(data)})
    atomic.fsync_dir(stage)
    (root / SAMPLES).mkdir(exist_ok=True)
    final = root / sample_folder(index)
    if final.exists():  # a stale or corrupt copy: move it aside (a folder cannot be renamed over a full one)
        stale = tmp_root / f"stale-{stage.name}"
        os.rename(final, stale)
        shutil.rmtree(stale, ignore_errors=True)
    os.rename(stage, final)
    atomic.fsync_dir(root / SAMPLES)
    return entries


# --- the manifest ---------------------------------------------------------------------------


def make_record(index: int, seed: int, params: dict, files: list[dict]) -> dict:
    """One manifest record (schema: ``manifest.schema.json``)."""
    return {
        "index": int(index),
        "id": f"{index:06d}",
        "seed": int(seed),
        "generator": dict(GENERATOR),
        "label": params["expression"]["label"],
        "parameters": params,
        "files": files,
    }


def record_line(record: dict) -> str:
    return json.dumps(record, sort_keys=True, separators=(",", ":"), allow_nan=False) + "\n"


def append_record(root: Path, record: dict) -> None:
    """Append one record to the manifest: one ``write`` with ``O_APPEND``, then fsync."""
    path = Path(root) / MANIFEST
    with atomic.named_os_errors(path):
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, record_line(record).encode())
            os.fsync(fd)
        finally:
            os.close(fd)


def rewrite_manifest(root: Path, records: dict[int, dict]) -> None:
    """Replace the manifest atomically by ``records``, sorted by index."""
    text = "".join(record_line(records[i]) for i in sorted(records))
    write_atomically(Path(root) / MANIFEST, text.encode())


@dataclass
class ManifestRead:
    """What :func:`read_manifest` found: the last parsed record of each index, and the
    line numbers (1-based) that did not parse as a JSON object."""

    records: dict[int, dict]
    bad_lines: list[int]
    duplicates: list[int]


def iter_manifest(root: Path):
    """Stream the manifest: ``(line number, line bytes, record or None)`` for each non-empty
    line, ``None`` where the line does not parse as a record with an integer index. Reads
    one line at a time, whatever the manifest's size."""
    path = Path(root) / MANIFEST
    if not path.exists():
        return
    with open(path, "rb") as fh:
        for number, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                if not isinstance(rec, dict) or not isinstance(rec["index"], int) or isinstance(rec["index"], bool):
                    raise ValueError
            except (ValueError, KeyError, TypeError):
                rec = None
            yield number, line, rec


def read_manifest(root: Path) -> ManifestRead:
    """Every record of the manifest: the last one of an index wins (a record appended later
    is the newer one)."""
    records, bad, dup = {}, [], []
    for number, _, rec in iter_manifest(root):
        if rec is None:
            bad.append(number)
            continue
        index = rec["index"]
        if index in records:
            dup.append(index)
        records[index] = rec
    return ManifestRead(records, bad, dup)


# --- checking -------------------------------------------------------------------------------


@cache
def manifest_schema() -> dict:
    """The JSON Schema of one manifest record (shipped in the package)."""
    return json.loads(resources.files(__package__).joinpath(SCHEMA).read_text(encoding="utf-8"))


def schema_problems(record) -> list[str]:
    """Why ``record`` does not validate against :func:`manifest_schema` (empty: it does)."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(manifest_schema())
    return [
        f"{'/'.join(str(p) for p in e.absolute_path) or '(record)'}: {e.message}"
        for e in sorted(validator.iter_errors(record), key=lambda e: list(map(str, e.absolute_path)))
    ]


def file_problems(root: Path, record: dict) -> list[str]:
    """Files of ``record`` that are missing or whose size or sha256 differ (as paths with
    the reason); empty when all check out."""
    out = []
    for entry in record.get("files", []):
        if not isinstance(entry, dict) or not {"path", "bytes", "sha256"} <= set(entry):
            out.append(f"record {record.get('index')}: malformed file entry {entry!r}")
            continue
        path = Path(root) / entry["path"]
        if not path.is_file():
            out.append(f"{entry['path']}: missing")
        elif path.stat().st_size != entry["bytes"]:
            out.append(f"{entry['path']}: {path.stat().st_size} bytes, expected {entry['bytes']}")
        elif file_sha256(path) != entry["sha256"]:
            out.append(f"{entry['path']}: sha256 differs from the manifest")
    return out


def unlisted_files(root: Path, record: dict) -> list[str]:
    """Entries of the sample folder of ``record`` that its record does not list (a sample's
    files lie directly in its folder, so any sub-folder is unlisted, shown with a trailing
    ``/``), as paths relative to the set."""
    folder = Path(root) / sample_folder(record["index"])
    if not folder.is_dir():
        return []
    files = record.get("files")
    listed = {e.get("path") for e in files if isinstance(e, dict)} if isinstance(files, list) else set()
    out = []
    with os.scandir(folder) as entries:
        for entry in entries:
            rel = f"{sample_folder(record['index'])}/{entry.name}"
            if entry.is_dir(follow_symlinks=False):
                out.append(rel + "/")
            elif rel not in listed or not entry.is_file(follow_symlinks=False):
                out.append(rel)
    return sorted(out)


def is_done(root: Path, record: dict | None, seed: int) -> bool:
    """A sample is done when its record has the expected seed and generator, lists files,
    every file checks out against its size and sha256, and its folder holds nothing else."""
    if record is None or record.get("seed") != seed or record.get("generator") != GENERATOR:
        return False
    return bool(record.get("files")) and not file_problems(root, record) and not unlisted_files(root, record)


def run_in_progress(root: Path) -> bool:
    """Whether a run holds the set's ``.lock`` now (a shared ``flock`` is refused)."""
    import fcntl

    path = Path(root) / LOCK
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # closing releases a lock this took
    return False


# --- the header -------------------------------------------------------------------------------


def header(seed: int, n: int, config: dict) -> dict:
    return {"format": FORMAT, "generator": dict(GENERATOR), "seed": int(seed), "n": int(n), "config": config}


def read_header(root: Path) -> dict | None:
    path = Path(root) / HEADER
    if not path.exists():
        return None
    try:
        head = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(head, dict) or not {"seed", "n", "config", "generator"} <= set(head):
            raise ValueError
    except ValueError:
        raise InputError(f"{path}: not an eri3d dataset header (unreadable JSON or keys missing)") from None
    for key, low, high in (("n", 1, MAX_N), ("seed", 0, None)):
        v = head[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < low or (high is not None and v > high):
            raise InputError(
                f"{path}: {key} = {v!r}; expected an integer in {low}..{high if high is not None else ''}"
                " (a damaged or hand-edited header)"
            )
    return head


def check_header_matches(root: Path, head: dict, seed: int, n: int, config: dict) -> None:
    """Refuse to resume ``root`` with another seed, config or generator (or fewer samples)."""
    where = Path(root) / HEADER
    if head["generator"] != GENERATOR:
        raise InputError(
            f"{where}: made by {head['generator']}, this is {GENERATOR}; the files would differ. Use a new --out folder"
        )
    if head["seed"] != seed:
        raise InputError(f"{where}: the set was started with --seed {head['seed']}, not {seed}; use a new --out folder")
    if head["config"] != config:
        changed = [k for k in sorted(set(head["config"]) | set(config)) if head["config"].get(k) != config.get(k)]
        raise InputError(
            f"{where}: the set was started with another config (differs in: {', '.join(changed)}); "
            "pass the same --config, or use a new --out folder"
        )
    if n < head["n"]:
        raise InputError(f"{where}: the set has n = {head['n']} samples; --n must be at least that")
