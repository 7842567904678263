"""Lights of the exact Lambert model (the paper's Eqs. 1-2): directional and point lights
with linear RGB colours. Pure data, validated on construction; no OpenGL."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.checks import check_vec3
from ..errors import InputError

__all__ = ["DirectionalLight", "PointLight", "Light"]


def _check_color_intensity(obj, kind: str) -> None:
    color = check_vec3(obj.color, f"{kind}.color", non_negative=True)
    value = obj.intensity
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{kind}.intensity must be a finite float >= 0, got {value!r}")
    intensity = float(value)
    if not np.isfinite(intensity) or intensity < 0:
        raise InputError(f"{kind}.intensity must be a finite float >= 0, got {obj.intensity!r}")
    object.__setattr__(obj, "color", color)
    object.__setattr__(obj, "intensity", intensity)


@dataclass(frozen=True, eq=False)
class DirectionalLight:
    """A distant light.

    Parameters
    ----------
    direction : (3,) float
        World-space direction the light travels (from the light towards the scene); the
        surface-to-light vector is ``l = -direction / |direction|``.
    color : (3,) float
        Linear RGB (floats; integers are not rescaled).
    intensity : float
        Irradiance factor ``I_i`` (a surface facing the light receives ``I_i * color``).
    """

    direction: np.ndarray
    color: np.ndarray = (1.0, 1.0, 1.0)
    intensity: float = 1.0

    def __post_init__(self):
        d = check_vec3(self.direction, "DirectionalLight.direction")
        scale = np.abs(d).max()  # scaled first: the norm of (1e308, ...) overflows, of (1e-200, ...) underflows
        if scale == 0:
            raise InputError("DirectionalLight.direction must be non-zero")
        d = d / scale
        object.__setattr__(self, "direction", d / np.linalg.norm(d))
        _check_color_intensity(self, "DirectionalLight")


@dataclass(frozen=True, eq=False)
class PointLight:
    """An isotropic point light with inverse-square falloff.

    Parameters
    ----------
    position : (3,) float
        World position in metres.
    color : (3,) float
        Linear RGB.
    intensity : float
        ``I_i``: a surface at distance ``d`` facing the light receives
        ``I_i * color / d**2``.
    """

    position: np.ndarray
    color: np.ndarray = (1.0, 1.0, 1.0)
    intensity: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "position", check_vec3(self.position, "PointLight.position"))
        _check_color_intensity(self, "PointLight")


Light = DirectionalLight | PointLight
