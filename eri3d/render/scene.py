"""What every render of a set shares: the camera, the lights and the ambient term.

The demo, the dataset generator and the validation all render A, A', B and B' with one
:class:`Scene`, so that the only thing that differs between the images is the face.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core.checks import check_vec3
from ..errors import InputError
from ..geometry.camera import Camera, look_at
from .lights import DirectionalLight, Light, PointLight

__all__ = ["Scene", "default_scene", "DEFAULT_LIGHTS", "DEFAULT_AMBIENT", "front_camera"]

DEFAULT_LIGHTS: tuple[Light, ...] = (
    DirectionalLight(direction=(0.45, -0.55, -1.0), intensity=0.85),  # key: upper left, front
    DirectionalLight(direction=(-0.7, -0.1, -1.0), intensity=0.3),  # fill from the right
)
DEFAULT_AMBIENT = (0.06, 0.06, 0.06)


def front_camera(size: int, *, distance: float = 0.72, yfov_deg: float = 20.0, yaw_deg: float = 0.0) -> Camera:
    """A perspective camera ``distance`` metres from the middle of the face (at y = 0.01),
    ``yfov_deg`` vertical field of view, turned ``yaw_deg`` about the vertical axis
    (positive: towards the subject's left), ``size`` x ``size`` pixels."""
    if not isinstance(size, (int, np.integer)) or size < 1:
        raise InputError(f"size: {size!r}; expected a positive integer (pixels)")
    yaw = np.deg2rad(yaw_deg)
    target = np.array([0.0, 0.01, 0.0])
    eye = target + distance * np.array([np.sin(yaw), 0.0, np.cos(yaw)])
    return Camera(int(size), int(size), pose=look_at(eye, target), yfov=np.deg2rad(yfov_deg))


@dataclass(frozen=True)
class Scene:
    """A camera, up to 4 lights of each type (:mod:`eri3d.render.lights`) and an ambient
    irradiance (linear RGB, >= 0)."""

    camera: Camera
    lights: tuple[Light, ...] = DEFAULT_LIGHTS
    ambient: tuple[float, float, float] = DEFAULT_AMBIENT

    def __post_init__(self):
        if not isinstance(self.camera, Camera):
            raise InputError(f"Scene.camera: expected an eri3d Camera, got {type(self.camera).__name__}")
        lights = tuple(self.lights)
        if not all(isinstance(light, (DirectionalLight, PointLight)) for light in lights):
            raise InputError("Scene.lights: expected DirectionalLight / PointLight objects")
        object.__setattr__(self, "lights", lights)
        object.__setattr__(
            self, "ambient", tuple(float(a) for a in check_vec3(self.ambient, "Scene.ambient", non_negative=True))
        )

    def with_camera(self, camera: Camera) -> Scene:
        return replace(self, camera=camera)

    def scaled(self, factor: float) -> Scene:
        """The same scene with every light and the ambient term times ``factor`` (Section 3.2's
        pure intensity change)."""
        lights = tuple(replace(light, intensity=light.intensity * factor) for light in self.lights)
        return replace(self, lights=lights, ambient=tuple(a * factor for a in self.ambient))

    def render(self, renderer, meshes, **kwargs):
        """``renderer.render(meshes, camera, lights, ambient=..., **kwargs)`` for this scene."""
        return renderer.render(meshes, self.camera, self.lights, ambient=self.ambient, **kwargs)


def default_scene(size: int = 512) -> Scene:
    """The demo's scene: :func:`front_camera`, a key and a fill light (white), ambient 0.06."""
    return Scene(front_camera(size))
