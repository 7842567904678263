"""Expression wrinkles: fine creases the smooth blendshapes lack (paper, Section 6 / Fig. 8).

Each wrinkle is a height field ``h(p) <= 0`` (metres) over the *canonical* surface -- the
neutral default head at the same subdivision level (:meth:`FaceModel.canonical_positions`),
so a crease sits at the same surface point on every identity and moves with the
expression. It is scaled by the weights of the blendshapes that drive it and applied along
the welded normals of the smooth subdivided surface (:meth:`FaceModel.mesh`), so seams do
not crack. Every field has compact support: outside its region the surface, and hence the
normals, are exactly those of the smooth mesh; with all drivers at 0 (neutral) nothing moves.

Canonical frame: metres, x to the subject's left, y up, z out of the face; eye centres at
about (+-0.029, 0.027, 0.063), nose tip (0, -0.009, 0.104), mouth corners (+-0.026, -0.036).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def bump(t):
    """Compactly supported smooth window ``(1 - t^2)^2`` on ``|t| < 1``, 0 outside."""
    t = np.asarray(t, float)
    return np.where(np.abs(t) < 1.0, (1.0 - t * t) ** 2, 0.0)


def _gate(z, z_min):
    """0 behind ``z_min``, ramping to 1 over 5 mm in front of it (keeps the back of the head out)."""
    return np.clip((z - z_min) / 0.005, 0.0, 1.0)


@dataclass(frozen=True)
class Wrinkle:
    """One side of one wrinkle family.

    ``side`` is +1 (subject's left, +x), -1 (right) or 0 (midline); ``drivers`` maps a
    blendshape to its gain, the drive being ``min(1, max_k gain_k * weight_k)``.
    """

    name: str
    side: int
    drivers: dict
    depth: float  # metres, crease depth at full drive

    def drive(self, weights: dict) -> float:
        return min(1.0, max([g * weights.get(b, 0.0) for b, g in self.drivers.items()] + [0.0]))

    def window(self, p: np.ndarray) -> np.ndarray:
        """Region weight in [0, 1], 0 outside the wrinkle's region."""
        return _FIELDS[self.name][0](self, p)

    def profile(self, p: np.ndarray) -> np.ndarray:
        """Crease profile in [0, 1] (1 at the bottom of a crease)."""
        return _FIELDS[self.name][1](self, p)


def _forehead_window(w, p):
    x, y, z = p.T
    lateral = np.clip(w.side * x / 0.03, 0.0, 1.0) if w.side else bump(x / 0.03)
    return bump(x / 0.05) * bump((y - 0.077) / 0.022) * _gate(z, 0.055) * lateral


def _forehead_profile(w, p):
    x, y, _ = p.T
    period = 0.0085
    t = (y + 9.0 * x * x - 0.062) / period  # lines arc down towards the temples
    d = (t - np.round(t)) * period
    return np.exp(-((d / 0.0011) ** 2))


def _glabella_window(w, p):
    x, y, z = p.T
    return bump((x - w.side * 0.007) / 0.007) * bump((y - 0.047) / 0.016) * _gate(z, 0.07)


def _glabella_profile(w, p):
    x, y, _ = p.T
    d = x - w.side * (0.0055 + 0.12 * (y - 0.047))
    return np.exp(-((d / 0.0012) ** 2))


_NASOLABIAL = np.array([[0.016, -0.009], [0.031, -0.020], [0.033, -0.050]])  # Bezier, +x side


def _curve_distance(p2, ctrl, n=48):
    """Distance (N,) from 2D points to a quadratic Bezier curve and the curve parameter."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    c = (1 - s) ** 2 * ctrl[0] + 2 * s * (1 - s) * ctrl[1] + s**2 * ctrl[2]
    d = np.linalg.norm(p2[:, None, :] - c[None], axis=2)
    k = np.argmin(d, axis=1)
    return d[np.arange(len(p2)), k], s[k, 0]


def _nasolabial_window(w, p):
    x, y, z = p.T
    ctrl = _NASOLABIAL * [w.side, 1]
    near = (np.abs(x - ctrl[:, 0].mean()) < 0.03) & (np.abs(y - ctrl[:, 1].mean()) < 0.035)
    out = np.zeros(len(p))
    if near.any():
        d, s = _curve_distance(p[near, :2], ctrl)
        out[near] = bump(d / 0.007) * bump(2 * s - 1) ** 0.5 * _gate(z[near], 0.06)
    return out


def _nasolabial_profile(w, p):
    out = np.zeros(len(p))
    near = w.window(p) > 0
    if near.any():
        d, _ = _curve_distance(p[near, :2], _NASOLABIAL * [w.side, 1])
        out[near] = np.exp(-((d / 0.0018) ** 2))
    return out


_CROW_CENTRE = np.array([0.048, 0.026])
_CROW_ANGLES = np.radians([-34.0, -14.0, 6.0, 26.0])


def _crow_polar(w, p):
    v = p[:, :2] - _CROW_CENTRE * [w.side, 1]
    r = np.linalg.norm(v, axis=1)
    theta = np.arctan2(v[:, 1], w.side * v[:, 0])  # 0 = straight out to the temple
    return r, theta


def _crow_window(w, p):
    r, theta = _crow_polar(w, p)
    return bump((r - 0.0135) / 0.0095) * bump(theta / np.radians(55)) * _gate(p[:, 2], 0.02)


def _crow_profile(w, p):
    r, theta = _crow_polar(w, p)
    d = r[:, None] * np.sin(theta[:, None] - _CROW_ANGLES[None])
    return np.exp(-((np.min(np.abs(d), axis=1) / 0.0008) ** 2))


_FIELDS = {
    "forehead": (_forehead_window, _forehead_profile),
    "glabella": (_glabella_window, _glabella_profile),
    "nasolabial": (_nasolabial_window, _nasolabial_profile),
    "crows_feet": (_crow_window, _crow_profile),
}


def _sided(name, depth, drivers_for_side):
    return [Wrinkle(name, s, drivers_for_side(s), depth) for s in (-1, 1)]


def _lr(s):
    return "Left" if s > 0 else "Right"


WRINKLES: tuple[Wrinkle, ...] = (
    Wrinkle("forehead", 0, {"browInnerUp": 1.0}, 0.0014),
    *_sided("forehead", 0.0014, lambda s: {f"browOuterUp{_lr(s)}": 1.0}),
    *_sided("glabella", 0.0014, lambda s: {f"browDown{_lr(s)}": 1.0}),
    *_sided("nasolabial", 0.002, lambda s: {f"mouthSmile{_lr(s)}": 1.0, f"cheekSquint{_lr(s)}": 0.6}),
    *_sided("crows_feet", 0.0009, lambda s: {f"cheekSquint{_lr(s)}": 1.0, f"mouthSmile{_lr(s)}": 0.7}),
)
"""All wrinkles: forehead lines (browInnerUp centre, browOuterUp sides), glabellar furrows
(browDown: frown, thinking), nasolabial folds and crow's feet (mouthSmile, cheekSquint)."""


def wrinkle_displacement(canonical: np.ndarray, weights: dict, part: np.ndarray) -> np.ndarray:
    """Height (W,) float64 metres along the normal, <= 0, for an expression's weights.

    Parameters
    ----------
    canonical : (W, 3) float64   canonical positions (see module docstring).
    weights : dict               validated ``{blendshape: weight in [0, 1]}``.
    part : (W,) int              part index; only skin (0) wrinkles.
    """
    h = np.zeros(len(canonical))
    skin = part == 0
    for w in WRINKLES:
        a = w.drive(weights)
        if a > 0:
            win = w.window(canonical) * skin
            sel = win > 0
            h[sel] -= a * w.depth * win[sel] * w.profile(canonical[sel])
    return h


def wrinkle_region(canonical: np.ndarray, weights: dict) -> np.ndarray:
    """Bool (N,): points inside the region of some wrinkle the expression drives."""
    out = np.zeros(len(canonical), bool)
    for w in WRINKLES:
        if w.drive(weights) > 0:
            out |= w.window(canonical) > 0
    return out
