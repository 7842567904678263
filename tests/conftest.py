"""Shared fixtures. Only one OpenGL context per process is reliable, so every test that
renders uses the session-scoped ``renderer`` (the process-wide shared renderer).

Markers: every test that uses the ``renderer`` fixture is marked ``gl`` automatically
(modules that render without it mark themselves); ``python -m pytest -m "not gl"`` runs
the subset that needs no OpenGL."""

import os
import sys

import pytest

if os.environ.pop("PYTHONDONTWRITEBYTECODE", None) or sys.dont_write_bytecode:
    # Machines that forbid bytecode caching (PYTHONDONTWRITEBYTECODE) make every interpreter
    # the tests start compile eri3d's sources again: test_every_module_imports_first spent
    # 60 of its 64 s in compile(). The tests and the interpreters they start write it, into
    # the checkout's __pycache__ folders beside numba's caches (git ignores them). Not
    # PYTHONPYCACHEPREFIX: that makes Python pass over the bytecode pip compiled into
    # site-packages, and a fresh venv's interpreters each compiled scipy, matplotlib, ...
    # again (imports 3.2 s -> 9.5 s a process until that cache filled).
    sys.dont_write_bytecode = False

if os.environ.get("PYTEST_XDIST_WORKER"):
    # pytest-xdist runs one worker per core: one BLAS / OpenMP / numba thread each, rather
    # than every worker's pools spinning on all the cores (which cost 50 % more CPU time)
    for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(_var, "1")


@pytest.fixture(scope="session")
def renderer():
    from eri3d.render import shared_renderer

    return shared_renderer()


def pytest_collection_modifyitems(items):
    for item in items:
        if "renderer" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.gl)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """After each test of a module with ``FUZZ_COUNTS`` (tests/test_fuzz.py), its running
    totals ride on the teardown report, which pytest-xdist carries from the worker."""
    outcome = yield
    counts = getattr(getattr(item, "module", None), "FUZZ_COUNTS", None)
    if call.when == "teardown" and isinstance(counts, dict) and counts:
        totals = {"counts": dict(counts), "valid": dict(item.module.FUZZ_VALID)}
        outcome.get_result().user_properties.append(("fuzz", totals))


def pytest_terminal_summary(terminalreporter):
    """Print how many examples each property-based target of tests/test_fuzz.py ran, and how
    many of them gave a valid result (the others: the project's InputError / exit status 2)."""
    totals = [
        value
        for reports in terminalreporter.stats.values()
        for report in reports
        for key, value in getattr(report, "user_properties", ())
        if key == "fuzz"
    ]
    if not totals:
        return
    last = max(totals, key=lambda t: sum(t["counts"].values()))  # the totals only grow
    counts, valid = last["counts"], last["valid"]
    terminalreporter.section("fuzzing: examples tried per target")
    width = max(len(k) for k in counts)
    terminalreporter.write_line(f"{'target':<{width}}  {'examples':>8}  {'valid':>6}  {'refused':>7}")
    for target, n in counts.items():
        ok = valid.get(target, 0)
        terminalreporter.write_line(f"{target:<{width}}  {n:>8}  {ok:>6}  {n - ok:>7}")
    total, ok = sum(counts.values()), sum(valid.values())
    terminalreporter.write_line(f"{'total':<{width}}  {total:>8}  {ok:>6}  {total - ok:>7}")
