"""Shared fixtures. Only one OpenGL context per process is reliable, so every test that
renders uses the session-scoped ``renderer`` (the process-wide shared renderer).

Markers: every test that uses the ``renderer`` fixture is marked ``gl`` automatically
(modules that render without it mark themselves); ``python -m pytest -m "not gl"`` runs
the subset that needs no OpenGL."""

import pytest


@pytest.fixture(scope="session")
def renderer():
    from eri3d.render import shared_renderer

    return shared_renderer()


def pytest_collection_modifyitems(items):
    for item in items:
        if "renderer" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.gl)


def pytest_terminal_summary(terminalreporter):
    """Print how many examples each property-based target of tests/test_fuzz.py ran, and how
    many of them gave a valid result (the others: the project's InputError / exit status 2)."""
    import sys

    # isinstance, not hasattr: some modules (bpy.ops) answer every attribute name
    module = next((m for m in list(sys.modules.values()) if isinstance(getattr(m, "FUZZ_COUNTS", None), dict)), None)
    if module is None or not module.FUZZ_COUNTS:
        return
    counts, valid = module.FUZZ_COUNTS, module.FUZZ_VALID
    terminalreporter.section("fuzzing: examples tried per target")
    width = max(len(k) for k in counts)
    terminalreporter.write_line(f"{'target':<{width}}  {'examples':>8}  {'valid':>6}  {'refused':>7}")
    for target, n in counts.items():
        ok = valid.get(target, 0)
        terminalreporter.write_line(f"{target:<{width}}  {n:>8}  {ok:>6}  {n - ok:>7}")
    total, ok = sum(counts.values()), sum(valid.values())
    terminalreporter.write_line(f"{'total':<{width}}  {total:>8}  {ok:>6}  {total - ok:>7}")
