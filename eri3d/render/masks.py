"""The silhouette-free pixel mask of a render (pure numpy / OpenCV, no OpenGL): pixels
whose 3x3 neighbourhood shows one continuous piece of one mesh, so that no background or
occluded surface is mixed into them."""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry.camera import Camera

MAX_DEPTH_STEP = 16.0
"""Largest depth range in a pixel's 3x3 window, in pixel footprints (see :func:`interior_mask`)."""


def pixel_footprint(camera: Camera, depth: np.ndarray) -> np.ndarray | float:
    """World size (metres) of one pixel at view depth ``depth`` (float32 (H, W) metres)."""
    if camera.is_orthographic:
        return 2.0 * camera.ortho_half_height / camera.height
    return depth * np.float32(2.0 * np.tan(camera.yfov / 2.0) / camera.height)


def interior_mask(label: np.ndarray, depth: np.ndarray, footprint, max_step: float = MAX_DEPTH_STEP) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood shows one continuous piece of one mesh.

    A pixel is kept when it and its 8 neighbours are covered by the same mesh and the
    depth range over those 9 pixel centres is at most ``max_step`` pixel footprints.
    For a straight silhouette or occlusion edge this excludes every pixel the edge
    crosses: if a half-plane cuts the pixel square it contains one of its corners, hence
    the diagonal neighbour's centre beyond that corner (it lies twice as far along the
    edge normal). So multisampled renders have no background or occluded surface mixed
    into a masked pixel. The depth test also drops surfaces seen at grazing angles
    (steeper than about atan(16 / (2 sqrt 2)) = 80 degrees).

    Parameters
    ----------
    label : (H, W) float32
        Mesh label per pixel, 0 on the background.
    depth : (H, W) float32
        View depth in metres (``inf`` on the background).
    footprint : float or (H, W) float32
        Pixel size in metres at each pixel (:func:`pixel_footprint`).
    """
    kernel = np.ones((3, 3), np.uint8)
    opts = dict(borderType=cv2.BORDER_CONSTANT)
    same = (cv2.erode(label, kernel, borderValue=0, **opts) == label) & (
        cv2.dilate(label, kernel, borderValue=0, **opts) == label
    )
    far = float(np.finfo(np.float32).max / 4)  # finite, so the range below is never inf - inf
    d = np.where(label > 0, depth, far).astype(np.float32)
    d_range = cv2.dilate(d, kernel, borderValue=far, **opts) - cv2.erode(d, kernel, borderValue=far, **opts)
    return (label > 0) & same & (d_range <= max_step * footprint)
