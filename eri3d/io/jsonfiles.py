"""JSON documents that users hand in (point and landmark files, lights, calibrations)."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError

__all__ = ["parse_json"]


def parse_json(text: str, path: Path, kind: str):
    """``json.loads(text)``; InputError naming ``path`` for invalid, too deeply nested or
    otherwise unparsable JSON (``kind``: what the file should be, e.g. "points", for the
    message)."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except RecursionError:
        raise InputError(f"{path}: JSON nested too deeply; not an eri3d {kind} file") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise InputError(f"{path}: not valid JSON ({exc})") from None
