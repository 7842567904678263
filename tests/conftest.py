"""Shared fixtures. Only one OpenGL context per process is reliable, so every test that
renders uses the session-scoped ``renderer`` (the process-wide shared renderer)."""

import pytest


@pytest.fixture(scope="session")
def renderer():
    from eri3d.render import shared_renderer

    return shared_renderer()
