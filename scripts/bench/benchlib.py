"""Machine-readable results for the benchmark scripts (``--json``), read by ``bench_all.py``.

A script records each result with :func:`record` while it prints its human table. Run with
``--json``, :func:`json_mode` sends that table to stderr instead and, at exit, prints one
JSON document on stdout: ``{"script": ..., "results": [entry, ...]}`` with entries

    {"name": str, "value": float, "unit": str, "baseline": str, "goal": str or null, "met": bool or null}

``value`` is a ratio against ``baseline`` measured in the same run (unit ``"x"``) or, where
there is no baseline, a plain measurement (``"s"``, ``"MB"``); ``goal`` is ``"<= 1.5"`` or
``">= 30"`` and ``met`` says whether ``value`` reaches it.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import operator
import statistics
import sys
import time

RESULTS: list[dict] = []
_OPS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}


def record(name: str, value: float, *, unit: str = "x", baseline: str = "", goal: str | None = None) -> None:
    met = None
    if goal is not None:
        op, target = goal.split()
        met = bool(_OPS[op](value, float(target)))
    RESULTS.append({"name": name, "value": float(value), "unit": unit, "baseline": baseline, "goal": goal, "met": met})


def json_mode(script: str) -> None:
    """Human output to stderr from now on; the JSON document to stdout at exit."""
    out = sys.stdout
    redirect = contextlib.redirect_stdout(sys.stderr)
    redirect.__enter__()

    def dump():
        redirect.__exit__(None, None, None)
        out.write(json.dumps({"script": script, "results": RESULTS}) + "\n")
        out.flush()

    atexit.register(dump)


def median_times(fns: dict, repeats: int, *, warmup: bool = False) -> dict:
    """Median wall time (s) of each function of ``fns`` (name -> callable); the functions
    take turns within every repeat, so a change of machine load hits all of them alike.
    ``warmup``: call each once first, untimed (uploads, compilation)."""
    if warmup:
        for fn in fns.values():
            fn()
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t)
    return {k: statistics.median(v) for k, v in times.items()}
