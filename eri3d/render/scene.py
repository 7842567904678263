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
from .renderer import MAX_LIGHTS_PER_TYPE

__all__ = [
    "Scene",
    "default_scene",
    "DEFAULT_LIGHTS",
    "DEFAULT_AMBIENT",
    "front_camera",
    "framing_camera",
    "lights_from_dict",
]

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


MAX_EXTENT = 1e15
"""Largest mesh extent (bounding-box diagonal, in the mesh's units) :func:`framing_camera`
frames; positions go to the GPU as float32, whose range and precision end not far above."""


def framing_camera(
    vertices, size: int, *, yaw_deg: float = 0.0, yfov_deg: float = 20.0, margin: float = 1.05
) -> Camera:
    """A perspective camera that shows a whole mesh: it looks at the centre of the bounding
    box of ``vertices`` ((V, 3), any units) from its +Z side, turned ``yaw_deg`` about the
    vertical axis (+Y; positive: towards the subject's left, as :func:`front_camera`), far
    enough for the bounding sphere (times ``margin``) to fit the ``yfov_deg`` vertical field
    of view, with near and far planes around the sphere. ``size`` x ``size`` pixels.

    Raises
    ------
    InputError
        ``size`` not a positive integer; ``vertices`` not (V >= 1, 3) finite, or spanning
        nothing or more than :data:`MAX_EXTENT`.
    """
    if not isinstance(size, (int, np.integer)) or size < 1:
        raise InputError(f"size: {size!r}; expected a positive integer (pixels)")
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0 or not np.all(np.isfinite(v)):
        raise InputError(f"vertices: {v.shape}; expected finite (V >= 1, 3) positions")
    if not (np.isfinite(yaw_deg) and 0 < yfov_deg < 180 and margin >= 1):
        raise InputError(
            f"framing_camera: yaw {yaw_deg!r}, yfov {yfov_deg!r}, margin {margin!r}; expected finite, (0, 180), >= 1"
        )
    lo, hi = v.min(axis=0), v.max(axis=0)
    scale = float(np.abs(np.r_[lo, hi]).max())
    radius = 0.5 * float(np.linalg.norm((hi - lo) / scale)) * scale if scale > 0 else 0.0
    if not 0 < radius <= 0.5 * MAX_EXTENT or radius < 1e-5 * scale:  # float32 keeps ~7 digits
        raise InputError(
            f"vertices span {2 * radius:.3g} units (bounding box {lo.tolist()} .. {hi.tolist()}); expected a mesh "
            f"of size above zero and at most {MAX_EXTENT:.0e} units, not too small for its distance from the origin"
        )
    centre = 0.5 * (lo + hi)
    distance = margin * radius / np.sin(np.deg2rad(yfov_deg) / 2)
    yaw = np.deg2rad(yaw_deg)
    eye = centre + distance * np.array([np.sin(yaw), 0.0, np.cos(yaw)])
    near = max(distance - 1.5 * radius, 1e-3 * distance)
    return Camera(
        int(size),
        int(size),
        pose=look_at(eye, centre),
        yfov=np.deg2rad(yfov_deg),
        znear=near,
        zfar=distance + 1.5 * radius,
    )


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


_LIGHT_KEYS = {"directional": ("direction", DirectionalLight), "point": ("position", PointLight)}


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: {value!r}; expected a number")
    return float(value)


def lights_from_dict(doc, *, name: str = "lights") -> tuple[tuple[Light, ...], tuple[float, float, float]]:
    """Lights and ambient term from plain data (a parsed JSON document).

    The document is ``{"lights": [...], "ambient": [r, g, b]}`` (``ambient`` optional,
    default :data:`DEFAULT_AMBIENT`; a bare list is the ``lights`` alone). Each light is
    ``{"type": "directional", "direction": [x, y, z], "color": [r, g, b], "intensity": f}``
    (the direction the light travels, world space, +Y up, the face looks +Z) or
    ``{"type": "point", "position": [x, y, z] (metres), "color": ..., "intensity": f}``;
    ``color`` (linear RGB, default white) and ``intensity`` (default 1) are optional. At
    most :data:`~eri3d.render.renderer.MAX_LIGHTS_PER_TYPE` (4) lights of each type.

    Returns
    -------
    (lights, ambient) : tuple of DirectionalLight / PointLight, and 3 floats (linear RGB)

    Raises
    ------
    InputError
        Naming ``name`` and the offending entry (``name: lights[2].direction ...``).
    """
    if isinstance(doc, list):
        doc = {"lights": doc}
    if not isinstance(doc, dict):
        raise InputError(f'{name}: expected an object {{"lights": [...], "ambient": [r, g, b]}} or a list of lights')
    unknown = set(doc) - {"lights", "ambient"}
    if unknown:
        raise InputError(f"{name}: unknown keys {sorted(unknown)}; expected 'lights' and optionally 'ambient'")
    entries = doc.get("lights", [])
    if not isinstance(entries, list):
        raise InputError(f"{name}: 'lights' must be a list of light objects, got {type(entries).__name__}")
    lights = []
    for i, entry in enumerate(entries):
        where = f"{name}: lights[{i}]"
        if not isinstance(entry, dict) or entry.get("type") not in _LIGHT_KEYS:
            raise InputError(f'{where}: expected an object with "type": "directional" or "point"')
        key, kind = _LIGHT_KEYS[entry["type"]]
        extra = set(entry) - {"type", key, "color", "intensity"}
        if extra or key not in entry:
            raise InputError(
                f"{where}: a {entry['type']} light has keys type, {key} (required), color, intensity; "
                + (f"unknown {sorted(extra)}" if extra else f"{key} is missing")
            )
        args = {key: entry[key]}
        if "color" in entry:
            args["color"] = entry["color"]
        if "intensity" in entry:
            args["intensity"] = _number(entry["intensity"], f"{where}.intensity")
        for k in (key, "color"):
            if k in args and (
                not isinstance(args[k], list)
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in args[k])
            ):
                raise InputError(f"{where}.{k}: {args[k]!r}; expected a list of 3 numbers")
        try:
            lights.append(kind(**args))
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    for kind in (DirectionalLight, PointLight):
        if sum(isinstance(light, kind) for light in lights) > MAX_LIGHTS_PER_TYPE:
            raise InputError(
                f"{name}: more than {MAX_LIGHTS_PER_TYPE} {kind.__name__}s; the renderer takes at most "
                f"{MAX_LIGHTS_PER_TYPE} of each type"
            )
    ambient = doc.get("ambient", DEFAULT_AMBIENT)
    if not isinstance(ambient, (list, tuple)) or not all(
        isinstance(c, (int, float)) and not isinstance(c, bool) for c in ambient
    ):
        raise InputError(f"{name}: ambient: {ambient!r}; expected a list of 3 numbers (linear RGB >= 0)")
    amb = check_vec3(ambient, f"{name}: ambient", non_negative=True)
    return tuple(lights), tuple(float(a) for a in amb)
