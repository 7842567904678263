"""Checking a finished set (``eri3d dataset --verify DIR``): every record is what the
generator makes from the header's config, master seed and its index (so an edited
``label`` or parameter is caught), valid against the schema; every file has its size and
sha256 and nothing unlisted lies among them; every sample is present; the manifest is in
the form a run writes; the card (``README.md``, ``contact_sheet.png``), ``config.json``
and the schema are what the records and the header make; no run is unfinished.

It streams: the manifest is read one line at a time and only a bit per sample, the card's
counts and the first records of the contact sheet are kept, so a set of any size is
checked in a small, bounded memory.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from . import layout
from .card import SHEET_ROWS, CardCounts, card_files
from .sample import draw_parameters, sample_seed

__all__ = ["verify", "VerifyReport", "MAX_PROBLEMS"]

MAX_PROBLEMS = 1000
"""Problems listed one by one; beyond this many they are only counted (:attr:`VerifyReport.more`)."""


@dataclass
class VerifyReport:
    """``problems``: one line each, naming the file or record (empty: the set is intact);
    ``more``: how many further problems were found and not listed."""

    root: Path
    n: int
    samples: int = 0
    files: int = 0
    problems: list[str] = field(default_factory=list)
    more: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems

    def add(self, *problems: str) -> None:
        for p in problems:
            if len(self.problems) < MAX_PROBLEMS:
                self.problems.append(p)
            else:
                self.more += 1


def _record_problems(record: dict, head: dict, config: dict) -> list[str]:
    """Where ``record`` differs from the one the generator makes for its index (its files
    are checked against the disk, not here). The schema is consulted only to describe a
    record that differs (the generator's records follow it)."""
    index = record["index"]
    where = f"{layout.MANIFEST} record {index:0{layout.INDEX_DIGITS}d}"
    seed = sample_seed(head["seed"], index)
    if record.get("seed") != seed:
        return [f"{where}: seed differs from the master seed's"]
    if record.get("generator") != head["generator"]:
        return [f"{where}: generator differs from {layout.HEADER}'s"]
    try:
        expected = layout.make_record(index, seed, draw_parameters(config, seed), record.get("files"))
    except (InputError, KeyError, TypeError, ValueError) as exc:  # a header config this version cannot draw from
        return [f"{where}: cannot redraw its parameters from {layout.HEADER}'s config ({exc})"]
    if record == expected:
        return []
    problems = [f"{where}: {p}" for p in layout.schema_problems(record)]
    changed = sorted(k for k in set(expected) | set(record) if record.get(k) != expected.get(k))
    if changed:
        problems.append(
            f"{where}: {', '.join(changed)} differ(s) from what the generator makes for this index, seed and config"
        )
    return problems


def verify(root) -> VerifyReport:
    """Check the set in ``root``; raises :class:`InputError` only if it is no dataset at
    all, or if a run is writing it now (it holds the lock)."""
    root = Path(root)
    head = layout.read_header(root) if root.is_dir() else None
    if head is None:
        raise InputError(f"{root}: no {layout.HEADER}; expected a folder made by `eri3d dataset --out`")
    if layout.run_in_progress(root):
        raise InputError(
            f"{root}: a run is in progress (it holds {layout.LOCK}); verify the set once that run has finished"
        )
    n, config = head["n"], head["config"]
    report = VerifyReport(root, n)
    seen = bytearray(n)
    counts, first = CardCounts(), {}
    previous, canonical = -1, True
    for number, line, record in layout.iter_manifest(root):
        if record is None:
            report.add(f"{layout.MANIFEST} line {number}: not a JSON record (torn or corrupt)")
            continue
        index = record["index"]
        if not 0 <= index < n:
            report.add(f"{layout.MANIFEST} record {index}: index outside 0..{n - 1} (n = {n})")
            continue
        if seen[index]:
            report.add(f"{layout.MANIFEST}: sample {index:06d} recorded more than once")
            continue
        seen[index] = 1
        canonical &= index > previous and line == layout.record_line(record).encode()
        previous = index
        report.samples += 1
        problems = _record_problems(record, head, config)
        entries = record.get("files") if isinstance(record.get("files"), list) else []
        report.files += len(entries)
        problems += layout.file_problems(root, record)
        problems += [f"{p}: not listed in {layout.MANIFEST}" for p in layout.unlisted_files(root, record)]
        report.add(*problems)
        if not problems:
            counts.add(record["parameters"])
            if len(first) < SHEET_ROWS or index < max(first):
                first[index] = record
                if len(first) > SHEET_ROWS:
                    del first[max(first)]
    if not canonical:
        report.add(f"{layout.MANIFEST}: not in the form a run writes (one record per line, sorted by index)")
    for i in range(n):
        if not seen[i]:
            report.add(f"{layout.sample_folder(i)}: no record in {layout.MANIFEST}")
    _check_folders(root, n, seen, report)
    _check_top_level(root, head, counts, first, clean=report.ok, report=report)
    return report


def _check_folders(root: Path, n: int, seen: bytearray, report: VerifyReport) -> None:
    """Entries of ``samples/`` that are not the folder of a recorded sample."""
    samples = root / layout.SAMPLES
    if not samples.is_dir():
        return
    with os.scandir(samples) as entries:
        for entry in sorted(entries, key=lambda e: e.name):
            name = entry.name
            index = int(name) if name.isdigit() and len(name) == layout.INDEX_DIGITS else -1
            if not (entry.is_dir(follow_symlinks=False) and 0 <= index < n and seen[index]):
                report.add(f"{layout.SAMPLES}/{name}: not listed in {layout.MANIFEST}")


def _check_top_level(root: Path, head: dict, counts, first: dict, *, clean: bool, report: VerifyReport) -> None:
    for name in sorted(os.listdir(root)):
        if name == layout.TMP:
            report.add(f"{layout.TMP}: left by an unfinished run (run the same command again to complete it)")
        elif name not in layout.TOP_LEVEL:
            report.add(f"{name}: not part of an eri3d dataset (left by an earlier version, or added by hand)")
    expected = {
        layout.CONFIG: layout.to_json(head["config"]).encode(),
        layout.SCHEMA: layout.to_json(layout.manifest_schema()).encode(),
    }
    if clean:  # the card is made from intact records only; with damaged ones it is not comparable
        expected |= card_files(root, head, counts, [first[i] for i in sorted(first)])
    for name in (layout.CARD, layout.CONTACT_SHEET, layout.SCHEMA, layout.CONFIG):
        path = root / name
        if not path.is_file():
            if name in expected or name != layout.CONTACT_SHEET:
                report.add(f"{name}: missing")
        elif name in expected and path.read_bytes() != expected[name]:
            report.add(f"{name}: differs from what the header and the records make (edited or damaged)")
