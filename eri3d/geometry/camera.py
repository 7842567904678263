"""Pinhole and orthographic cameras shared by the renderer and landmark projection.

Pure numpy; :mod:`eri3d.render.renderer` turns a :class:`Camera` into a pyrender camera with the
same projection matrix, so that :meth:`Camera.project` agrees with what is drawn.

Conventions
-----------
* World units are metres. The face assets are centred near the origin, +Y up, facing +Z.
* ``pose`` is the 4x4 camera-to-world matrix in the OpenGL convention: the camera looks
  along its local -Z axis with +Y up (as pyrender).
* Pixel coordinates are ``(x, y)`` with x to the right, y down, row 0 at the top of the
  image and pixel centres at integers: the image spans ``[-0.5, W - 0.5]`` in x.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError


def look_at(eye, target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Camera-to-world pose (4x4 float64) of a camera at ``eye`` looking at ``target``."""
    eye = np.asarray(eye, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64)
    forward = target - eye
    if not np.all(np.isfinite(forward)) or np.linalg.norm(forward) == 0:
        raise InputError(f"look_at: eye {eye.tolist()} must differ from target {target.tolist()}")
    z = -forward / np.linalg.norm(forward)
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-12:
        raise InputError(f"look_at: up {up.tolist()} is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


@dataclass(frozen=True)
class Camera:
    """A camera with an image size, a pose and either a vertical field of view or an
    orthographic half-height.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    pose : (4, 4) array_like
        Camera-to-world transform (OpenGL convention, looks along local -Z).
    yfov : float, optional
        Vertical field of view in radians (perspective camera).
    ortho_half_height : float, optional
        Half of the visible height in world units (orthographic camera); the half-width
        is ``ortho_half_height * width / height`` so pixels are square.
    znear, zfar : float
        Clip distances in world units.
    """

    width: int
    height: int
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    yfov: float | None = None
    ortho_half_height: float | None = None
    znear: float = 0.01
    zfar: float = 100.0

    def __post_init__(self):
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise InputError(f"Camera.{name} must be a positive integer, got {v!r}")
        pose = np.asarray(self.pose, dtype=np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise InputError(f"Camera.pose must be a finite 4x4 matrix, got shape {pose.shape}")
        object.__setattr__(self, "pose", pose)
        if (self.yfov is None) == (self.ortho_half_height is None):
            raise InputError("Camera needs exactly one of yfov (perspective) or ortho_half_height (orthographic)")
        if self.yfov is not None and not (0 < self.yfov < np.pi):
            raise InputError(f"Camera.yfov must be in (0, pi) radians, got {self.yfov!r}")
        if self.ortho_half_height is not None and not self.ortho_half_height > 0:
            raise InputError(f"Camera.ortho_half_height must be > 0, got {self.ortho_half_height!r}")
        if not (0 < self.znear < self.zfar):
            raise InputError(f"Camera needs 0 < znear < zfar, got znear={self.znear}, zfar={self.zfar}")

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def is_orthographic(self) -> bool:
        return self.ortho_half_height is not None

    def view_matrix(self) -> np.ndarray:
        """World-to-camera transform (4x4 float64)."""
        return np.linalg.inv(self.pose)

    def projection_matrix(self) -> np.ndarray:
        """OpenGL clip-space projection (4x4 float64), identical to pyrender's for this camera."""
        n, f = self.znear, self.zfar
        P = np.zeros((4, 4))
        if self.is_orthographic:
            ymag = self.ortho_half_height
            xmag = ymag * self.aspect
            P[0, 0] = 1.0 / xmag
            P[1, 1] = 1.0 / ymag
            P[2, 2] = 2.0 / (n - f)
            P[2, 3] = (f + n) / (n - f)
            P[3, 3] = 1.0
        else:
            t = np.tan(self.yfov / 2.0)
            P[0, 0] = 1.0 / (self.aspect * t)
            P[1, 1] = 1.0 / t
            P[2, 2] = (f + n) / (n - f)
            P[2, 3] = 2.0 * f * n / (n - f)
            P[3, 2] = -1.0
        return P

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Project world points to pixels.

        Parameters
        ----------
        points : (N, 3) array_like
            World coordinates in metres.

        Returns
        -------
        xy : (N, 2) float64
            Pixel coordinates ``(x, y)``, pixel centres at integers, y down.
        depth : (N,) float64
            Distance in front of the camera along its viewing axis (metres; > 0 is visible).
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"Camera.project: points must have shape (N, 3), got {pts.shape}")
        homo = np.c_[pts, np.ones(len(pts))]
        cam = homo @ self.view_matrix().T
        clip = cam @ self.projection_matrix().T
        ndc = clip[:, :2] / clip[:, 3:4]
        x = (ndc[:, 0] + 1.0) * 0.5 * self.width - 0.5
        y = (1.0 - ndc[:, 1]) * 0.5 * self.height - 0.5
        return np.c_[x, y], -cam[:, 2]
