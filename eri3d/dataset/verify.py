"""Checking a finished set (``eri3d dataset --verify DIR``): every record against the
schema and its expected seed, every file against its size and sha256, every sample
present, nothing unlisted, no unfinished run."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from . import layout
from .sample import sample_seed

__all__ = ["verify", "VerifyReport"]


@dataclass
class VerifyReport:
    """``problems``: one line each, naming the file or record (empty: the set is intact)."""

    root: Path
    n: int
    samples: int = 0
    files: int = 0
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def verify(root) -> VerifyReport:
    """Check the set in ``root``; raises :class:`InputError` only if it is no dataset at all."""
    root = Path(root)
    head = layout.read_header(root) if root.is_dir() else None
    if head is None:
        raise InputError(f"{root}: no {layout.HEADER}; expected a folder made by `eri3d dataset --out`")
    report = VerifyReport(root, head["n"])
    found = layout.read_manifest(root)
    report.problems += [f"{layout.MANIFEST} line {k}: not a JSON record (torn or corrupt)" for k in found.bad_lines]
    report.problems += [f"{layout.MANIFEST}: sample {i:06d} recorded more than once" for i in found.duplicates]
    listed = set()
    for index in range(head["n"]):
        record = found.records.get(index)
        if record is None:
            report.problems.append(f"{layout.sample_folder(index)}: no record in {layout.MANIFEST}")
            continue
        report.samples += 1
        report.problems += [f"{layout.MANIFEST} record {index:06d}: {p}" for p in layout.schema_problems(record)]
        if record.get("seed") != sample_seed(head["seed"], index):
            report.problems.append(f"{layout.MANIFEST} record {index:06d}: seed differs from the master seed's")
        if record.get("generator") != head["generator"]:
            report.problems.append(f"{layout.MANIFEST} record {index:06d}: generator differs from {layout.HEADER}'s")
        entries = record.get("files", []) if isinstance(record.get("files"), list) else []
        report.files += len(entries)
        listed |= {e.get("path") for e in entries if isinstance(e, dict)}
        report.problems += layout.file_problems(root, record)
        params = next((e for e in entries if str(e.get("path", "")).endswith("/parameters.json")), None)
        if params and params.get("sha256") != layout.sha256(layout.to_json(record.get("parameters")).encode()):
            report.problems.append(f"{params['path']}: differs from the parameters in its manifest record")
    report.problems += [
        f"{layout.MANIFEST} record {i:06d}: index beyond n = {head['n']}" for i in found.records if i >= head["n"]
    ]
    samples = root / layout.SAMPLES
    if samples.is_dir():
        for path in sorted(samples.rglob("*")):
            rel = path.relative_to(root).as_posix()
            if path.is_file() and rel not in listed:
                report.problems.append(f"{rel}: not listed in {layout.MANIFEST}")
    if (root / layout.TMP).exists():
        report.problems.append(f"{layout.TMP}: left by an unfinished run (run the same command again to complete it)")
    for name in (layout.CARD, layout.SCHEMA, layout.CONFIG):
        if not (root / name).is_file():
            report.problems.append(f"{name}: missing")
    return report
