"""Measurements the checks share: ratios on a mask (:func:`masked_ratio`), statistics
(:func:`summary_stats`, :func:`relative_errors`, :func:`spearman`), heads and key lights
turned about the vertical (:func:`rotated_y`, :func:`turn_key`), and Steps 2-5 as the pose
and light checks run them (:data:`MAPPING`, :func:`feature_points`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ...core.points import FeaturePoints
from ...core.ratio import DARK_THRESHOLD
from ...geometry.mesh import TexturedMesh
from ...render.scene import Scene


def masked_ratio(num: np.ndarray, den: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(float64 num / den (..., 3), mask): where ``ok`` and every channel of ``den`` is at
    least the dark threshold."""
    num, den = np.asarray(num, np.float64), np.asarray(den, np.float64)
    m = ok & (den >= DARK_THRESHOLD).all(axis=-1)
    r = np.ones_like(num)
    np.divide(num, den, out=r, where=m[..., None])
    return r, m


def summary_stats(x) -> dict:
    x = np.asarray(x, np.float64).ravel()
    if x.size == 0:
        return {"n": 0, "median": float("nan"), "p90": float("nan"), "p99": float("nan"), "max": float("nan")}
    q = np.percentile(x, [50, 90, 99])
    return {"n": int(x.size), "median": float(q[0]), "p90": float(q[1]), "p99": float(q[2]), "max": float(x.max())}


def spearman(x, y) -> float:
    """Spearman rank correlation (ties get their mean rank); nan for fewer than 2 points or a
    constant series (then nothing grows)."""
    from scipy.stats import spearmanr

    if len(x) < 2 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan")
    return float(spearmanr(x, y).statistic)


def relative_errors(a: np.ndarray, b: np.ndarray, m: np.ndarray) -> np.ndarray:
    """|a - b| / |b| at mask ``m`` (all channels)."""
    m = np.broadcast_to(m[..., None], a.shape) if m.ndim < a.ndim else m
    return (np.abs(a[m] - b[m]) / np.abs(b[m])).ravel()


def rotation_y(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotated_y(mesh: TexturedMesh, deg: float) -> TexturedMesh:
    """``mesh`` turned ``deg`` degrees about the vertical axis through the origin (the head's
    centre), positions and normals."""
    rot = rotation_y(deg)
    return TexturedMesh(mesh.vertices @ rot.T, mesh.faces, mesh.uv, mesh.normals @ rot.T, mesh.texture)


def turn_key(scene: Scene, deg: float) -> Scene:
    """The scene with its first (key) light turned ``deg`` degrees about the vertical axis."""
    key, *rest = scene.lights
    return replace(scene, lights=(replace(key, direction=rotation_y(deg) @ key.direction), *rest))


MAPPING = {"mode": "single", "filtering": None}
"""Steps 2-5 as measured here: one ratio (the lights are white) and no Section 4 filter -- on
renders there is no misalignment noise for it to remove, and at these sizes it would blur
the creases whose transfer is measured."""


def feature_points(*shots):
    used = np.logical_and.reduce([sh.visible for sh in shots])
    names = tuple(f"p{i}" for i in np.flatnonzero(used))
    return [FeaturePoints(names, sh.points[used]) for sh in shots]
