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
