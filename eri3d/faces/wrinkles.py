"""Expression wrinkles: the creases the smooth blendshapes lack (paper, Section 6 / Fig. 8).

Each wrinkle is a height field ``h(p)`` (metres along the normal) over the *canonical*
surface -- the neutral default head at the same subdivision level
(:meth:`FaceModel.canonical_positions`), so a crease sits at the same surface point on
every identity and moves with the expression. It is scaled by the weights of the
blendshapes that drive it and applied along the welded normals of the smooth subdivided
surface (:meth:`FaceModel.mesh`), so seams do not crack. Every field has compact support:
outside its region the surface, and hence the normals, are exactly those of the smooth
mesh; with all drivers at 0 (neutral) nothing moves. Only skin moves, and skin within
:data:`CLEARANCE` of the eyes, the mouth cavity, the teeth or the tongue stays put.

A crease is a curve in the frontal (x, y) projection with a cross-section
``exp(-(d / w)^2) - shoulder * exp(-(d / (2.5 w))^2)`` at distance ``d`` from it: a
valley of width ``w`` flanked by low rolls of compressed skin (so folds, not engraved
grooves), tapering to nothing at the curve's ends and varying in depth along it.
The width at half depth (``1.67 w``, 1.8-3.7 mm at age 0.5) is at least about the level-2 mesh's
local edge length there (2.2 mm on the forehead, 0.6-1.7 mm round the eyes and mouth), so
the creases are sampled, not aliased, and span 3 px or more in a 512 px render of the face
(0.5 mm per pixel). The chin adds dimples ("orange peel", :data:`DIMPLES`).

Age (the identity macro ``age``: 0.5 = 25 years .. 1 = 90 years, :func:`age_scales`):
with ``t = (age - 0.5) / 0.5``, depth grows as ``1 + AGE_DEPTH * t`` and width as
``1 + AGE_WIDTH * t``: a 90-year-old's creases are twice as deep and 30 % wider than a
25-year-old's.

Canonical frame: metres, x to the subject's left, y up, z out of the face; eye centres at
about (+-0.029, 0.027, 0.063), outer eye corners (+-0.038, 0.028), brows at y = 0.04,
nose tip (0, -0.009, 0.104), mouth corners (+-0.024, -0.040), chin (0, -0.079).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

AGE_DEPTH = 1.0
"""Crease depth grows by this fraction of itself from age 0.5 (25 years) to 1 (90 years)."""
AGE_WIDTH = 0.3
"""Crease width grows by this fraction of itself from age 0.5 to 1."""
DEFAULT_AGE = 0.5
"""The age of identities that do not set one (MakeHuman's default: 25 years)."""
CLEARANCE = (0.002, 0.005)
"""Metres: wrinkles fade from full depth at 5 mm to 0 at 2 mm from any non-skin vertex
(eyes, mouth cavity, teeth, tongue), so lids and lips never cut into what they cover."""


def age_scales(age: float) -> tuple[float, float]:
    """(depth factor, width factor) of the creases at ``age`` in [0.5, 1] (module docstring)."""
    t = (float(np.clip(age, 0.5, 1.0)) - 0.5) / 0.5
    return 1.0 + AGE_DEPTH * t, 1.0 + AGE_WIDTH * t


def bump(t):
    """Compactly supported smooth window ``(1 - t^2)^2`` on ``|t| < 1``, 0 outside."""
    t = np.asarray(t, float)
    return np.where(np.abs(t) < 1.0, (1.0 - t * t) ** 2, 0.0)


def plateau(t, edge=0.4):
    """Compactly supported flat-topped window: 1 on ``|t| <= 1 - edge``, falling smoothly
    (C1, smoothstep) to 0 at ``|t| = 1``."""
    u = np.clip((1.0 - np.abs(np.asarray(t, float))) / edge, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def _gate(z, z_min):
    """0 behind ``z_min``, ramping to 1 over 5 mm in front of it (keeps the back of the head out)."""
    return np.clip((z - z_min) / 0.005, 0.0, 1.0)


def _half(w, p, blend=0.003):
    """The side ``w.side`` of a partition of unity across the midline (blending over
    ``blend`` metres either side), so a crease that crosses the midline is one crease."""
    u = np.clip((w.side * p[:, 0] + blend) / (2 * blend), 0.0, 1.0)
    return u * u * (3 - 2 * u)


def _ellipse(p, centre, radii, angle=0.0):
    """Flat-topped window (:func:`plateau`) over an ellipse in (x, y) with semi-axes
    ``radii`` (metres) turned by ``angle`` radians."""
    v = p[:, :2] - centre
    c, s = np.cos(angle), np.sin(angle)
    u = (c * v[:, 0] + s * v[:, 1]) / radii[0]
    w = (-s * v[:, 0] + c * v[:, 1]) / radii[1]
    return plateau(np.sqrt(u * u + w * w))


# -- creases: curves with a cross-section ----------------------------------------------


@dataclass(frozen=True, eq=False)
class Crease:
    """One crease line: a polyline ``points`` (K, 2) metres in the frontal projection of
    the subject's left side (+x; mirrored for the right), its ``width`` (metres, valley
    half-width at 1/e depth), relative ``depth`` in [0, 1], the fraction of its length
    over which each end tapers (``taper``) and the rolls beside it (``shoulder``, relative
    height; 0 for a plain valley). ``ripple`` (amplitude, cycles, phase) varies the depth
    along the line."""

    points: tuple
    width: float
    depth: float = 1.0
    taper: float = 0.3
    shoulder: float = 0.3
    ripple: tuple = (0.3, 2.0, 0.0)
    _tree: object = field(default=None, repr=False)
    _s: object = field(default=None, repr=False)

    def __post_init__(self):
        pts = np.asarray(self.points, float)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        arc = np.r_[0.0, np.cumsum(seg)]
        n = max(2, int(arc[-1] / 0.0002) + 1)  # 0.2 mm samples
        s = np.linspace(0.0, arc[-1], n)
        dense = np.c_[np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])]
        object.__setattr__(self, "_tree", cKDTree(dense))
        object.__setattr__(self, "_s", s / arc[-1])

    def shape(self, xy: np.ndarray, widen: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(valley, roll) in [0, 1] at points ``xy`` (N, 2): the crease's cross-section
        components, already weighted by its taper and depth profile along the line."""
        w = self.width * widen
        d, k = self._tree.query(xy, distance_upper_bound=8.0 * w)
        hit = np.isfinite(d)
        valley, roll = np.zeros(len(xy)), np.zeros(len(xy))
        if hit.any():
            s = self._s[k[hit]]
            t = self.taper
            ends = np.clip(np.minimum(s, 1.0 - s) / t, 0.0, 1.0) if t > 0 else np.ones_like(s)
            amp, cycles, phase = self.ripple
            along = (
                self.depth
                * (ends * ends * (3 - 2 * ends))
                * (1.0 - amp * (0.5 + 0.5 * np.sin(2 * np.pi * cycles * s + phase)))
            )
            valley[hit] = along * np.exp(-((d[hit] / w) ** 2))
            roll[hit] = along * self.shoulder * np.exp(-((d[hit] / (2.5 * w)) ** 2))
        return valley, roll


def _profile(creases, xy, widen):
    """Crease profile (N,) at ``xy``: 1 at the bottom of the deepest crease, slightly
    negative on the rolls; overlapping creases do not add up (maximum of each part)."""
    valley, roll = np.zeros(len(xy)), np.zeros(len(xy))
    for c in creases:
        v, r = c.shape(xy, widen)
        np.maximum(valley, v, out=valley)
        np.maximum(roll, r, out=roll)
    return valley - roll * (1.0 - valley)


def _arc(x0, x1, y0, bend=0.0, wave=(0.0, 1.0, 0.0), n=24):
    """Points of a near-horizontal curve ``y = y0 + bend * x^2 + a sin(2 pi c u + phi)``,
    ``u`` in [0, 1] along x0 -> x1."""
    x = np.linspace(x0, x1, n)
    u = np.linspace(0.0, 1.0, n)
    a, c, phi = wave
    return tuple(map(tuple, np.c_[x, y0 + bend * x * x + a * np.sin(2 * np.pi * c * u + phi)]))


def _line(*pts, n=16):
    """Points of a smooth curve through ``pts`` (a quadratic Bezier for 3 control points)."""
    pts = np.asarray(pts, float)
    if len(pts) == 2:
        return tuple(map(tuple, pts))
    s = np.linspace(0.0, 1.0, n)[:, None]
    return tuple(map(tuple, (1 - s) ** 2 * pts[0] + 2 * s * (1 - s) * pts[1] + s**2 * pts[2]))


# Forehead (frontalis): five lines across the forehead, arching down towards the temples,
# each with its own length, depth and waviness; they run the full width, and the windows
# of the centre (browInnerUp) and side (browOuterUp) wrinkles split them.
_FOREHEAD = tuple(
    Crease(
        _arc(-x, x, y, bend=-2.2, wave=(0.0010, 1.5, ph)),
        width=0.0021,
        depth=d,
        taper=0.18,
        shoulder=0.35,
        ripple=(0.45, c, ph),
    )
    for x, y, d, ph, c in (
        (0.050, 0.056, 0.8, 0.3, 2.5),
        (0.057, 0.066, 1.0, 1.9, 3.0),
        (0.056, 0.0765, 1.0, 4.1, 2.0),
        (0.050, 0.087, 0.85, 2.6, 3.5),
        (0.036, 0.097, 0.6, 5.0, 2.0),
    )
)


def _forehead_window(w, p):
    x, y, z = p.T
    u = np.clip(np.abs(x) / 0.03, 0.0, 1.0)
    outer = u * u * (3 - 2 * u)  # centre and sides: a partition of unity across the forehead
    lateral = outer * (w.side * x > 0) if w.side else 1.0 - outer
    return plateau(x / 0.064) * plateau((y - 0.076) / 0.030) * _gate(z, 0.04) * lateral


# Glabella: the vertical "11" lines of the corrugators and procerus between the brows
# (browDown), slightly diverging upwards, a shorter second line beside the first.
_GLABELLA = (
    Crease(
        _line((0.0040, 0.031), (0.0052, 0.043), (0.0078, 0.056)),
        width=0.0017,
        taper=0.3,
        shoulder=0.4,
        ripple=(0.3, 1.5, 0.5),
    ),
    Crease(
        _line((0.0098, 0.036), (0.0110, 0.045), (0.0135, 0.053)),
        width=0.0015,
        depth=0.6,
        taper=0.35,
        shoulder=0.3,
        ripple=(0.3, 1.0, 2.0),
    ),
)


def _glabella_window(w, p):
    return _ellipse(p * [w.side, 1, 1], np.array([0.0075, 0.044]), (0.0095, 0.020)) * _half(w, p) * _gate(p[:, 2], 0.07)


# Corrugator obliques: lines above the inner brow rising towards the mid-forehead, the
# creases of worry and grief (browInnerUp with the brows drawn together).
_CORRUGATOR = (
    Crease(
        _line((0.0070, 0.044), (0.0140, 0.052), (0.0240, 0.057)),
        width=0.0018,
        taper=0.3,
        shoulder=0.35,
        ripple=(0.3, 1.0, 1.0),
    ),
    Crease(
        _line((0.0040, 0.050), (0.0095, 0.058), (0.0170, 0.064)),
        width=0.0017,
        depth=0.75,
        taper=0.35,
        shoulder=0.3,
        ripple=(0.3, 1.5, 3.0),
    ),
)


def _corrugator_window(w, p):
    return (
        _ellipse(p * [w.side, 1, 1], np.array([0.013, 0.053]), (0.017, 0.014), 0.5) * _half(w, p) * _gate(p[:, 2], 0.07)
    )


# Nasal root and bunny lines (noseSneer): a horizontal crease across the root of the nose
# and short oblique lines on the upper sides of the nose (kept off the steep side walls,
# where lines drawn in the frontal projection would spread into rings).
_NOSE = (
    Crease(
        _line((-0.0060, 0.0283), (0.0040, 0.0286), (0.0110, 0.0305)),
        width=0.0016,
        taper=0.3,
        shoulder=0.3,
        ripple=(0.2, 1.0, 0.0),
    ),
    Crease(
        _line((0.0025, 0.0225), (0.0050, 0.0200), (0.0078, 0.0180)),
        width=0.0012,
        depth=0.8,
        taper=0.35,
        shoulder=0.0,
        ripple=(0.2, 1.0, 1.0),
    ),
    Crease(
        _line((0.0025, 0.0175), (0.0048, 0.0152), (0.0072, 0.0137)),
        width=0.0011,
        depth=0.6,
        taper=0.4,
        shoulder=0.0,
        ripple=(0.2, 1.0, 2.5),
    ),
)


def _nose_window(w, p):
    return (
        _ellipse(p * [w.side, 1, 1], np.array([0.0050, 0.0225]), (0.0085, 0.0125)) * _half(w, p) * _gate(p[:, 2], 0.07)
    )


# Nasolabial fold: from beside the nose wing down round the mouth corner; the cheek rolls
# over it (strong shoulder).
_NASOLABIAL = (
    Crease(
        _line((0.0165, -0.0100), (0.0320, -0.0215), (0.0330, -0.0500), n=24),
        width=0.0022,
        taper=0.2,
        shoulder=0.5,
        ripple=(0.25, 1.0, 1.5),
    ),
)


def _nasolabial_window(w, p):
    return _ellipse(p * [w.side, 1, 1], np.array([0.0285, -0.0300]), (0.0110, 0.0260), 0.25) * _gate(p[:, 2], 0.06)


# Crow's feet: a fan of lines beside the outer eye corner.
_CROW_CENTRE = np.array([0.0395, 0.0275])
_CROWS = tuple(
    Crease(
        _line(
            _CROW_CENTRE + r0 * np.array([np.cos(a), np.sin(a)]),
            _CROW_CENTRE + r1 * np.array([np.cos(a + bend), np.sin(a + bend)]),
        ),
        width=0.0011,
        depth=d,
        taper=0.35,
        shoulder=0.3,
        ripple=(0.3, 1.0, a * 3),
    )
    for a, r0, r1, d, bend in (
        (np.radians(-40.0), 0.0075, 0.0200, 0.8, -0.10),
        (np.radians(-18.0), 0.0065, 0.0215, 1.0, -0.05),
        (np.radians(3.0), 0.0065, 0.0220, 1.0, 0.0),
        (np.radians(24.0), 0.0070, 0.0200, 0.9, 0.08),
        (np.radians(44.0), 0.0080, 0.0170, 0.6, 0.12),
    )
)


def _crow_window(w, p):
    return _ellipse(p * [w.side, 1, 1], _CROW_CENTRE + [0.0120, 0.0], (0.0135, 0.0165)) * _gate(p[:, 2], 0.02)


# Lower lid: the crease under the lower eyelid and the lid-cheek fold below it (eyeSquint,
# cheekSquint), following the lid's curve.
_LOWER_LID = (
    Crease(
        _line((0.0210, 0.0160), (0.0300, 0.0125), (0.0420, 0.0185)),
        width=0.0012,
        taper=0.3,
        shoulder=0.35,
        ripple=(0.3, 1.5, 0.7),
    ),
    Crease(
        _line((0.0230, 0.0085), (0.0330, 0.0050), (0.0460, 0.0120)),
        width=0.0015,
        depth=0.7,
        taper=0.35,
        shoulder=0.35,
        ripple=(0.35, 1.0, 2.0),
    ),
)


def _lower_lid_window(w, p):
    return _ellipse(p * [w.side, 1, 1], np.array([0.0330, 0.0115]), (0.0175, 0.0090), 0.1) * _gate(p[:, 2], 0.05)


# Marionette line: from the mouth corner down towards the jaw (mouthFrown).
_MARIONETTE = (
    Crease(
        _line((0.0265, -0.0440), (0.0300, -0.0540), (0.0318, -0.0660)),
        width=0.0019,
        taper=0.3,
        shoulder=0.45,
        ripple=(0.25, 1.0, 0.5),
    ),
)


def _marionette_window(w, p):
    return _ellipse(p * [w.side, 1, 1], np.array([0.0293, -0.0550]), (0.0085, 0.0160), 0.12) * _gate(p[:, 2], 0.05)


# Chin (mentalis, midline): the horizontal mental crease under the lower lip and the
# "orange peel" dimpling of the chin pad below it.
_MENTAL = (
    Crease(
        _arc(-0.0170, 0.0170, -0.0590, bend=9.0, wave=(0.0004, 1.0, 0.5)),
        width=0.0020,
        taper=0.25,
        shoulder=0.35,
        ripple=(0.3, 1.5, 1.0),
    ),
)
_DIMPLE_RNG = np.random.default_rng(20010801)  # fixed seed: the dimples are part of the model
_DIMPLE_GRID = np.array(
    [
        (x, y)
        for y in np.arange(-0.0740, -0.0625, 0.0042)
        for x in np.arange(-0.0150, 0.0151, 0.0045) + (0.00225 if round((y + 0.074) / 0.0042) % 2 else 0.0)
    ]
)
_DIMPLES = _DIMPLE_GRID + _DIMPLE_RNG.uniform(-0.0013, 0.0013, _DIMPLE_GRID.shape)
_DIMPLE_DEPTH = _DIMPLE_RNG.uniform(0.35, 0.7, len(_DIMPLES))
_DIMPLE_SIZE = _DIMPLE_RNG.uniform(0.0015, 0.0020, len(_DIMPLES))


def _chin_window(w, p):
    return _ellipse(p, np.array([0.0, -0.0665]), (0.0230, 0.0150)) * _gate(p[:, 2], 0.05)


def _chin_profile(w, p, widen):
    """The mental crease and the dimples ("orange peel") of the chin pad below it: pits
    of 1.5-2 mm radius at a jittered 4.5 mm spacing, of random depth."""
    xy = p[:, :2]
    crease = _profile(_MENTAL, xy, widen)
    d, k = cKDTree(_DIMPLES).query(xy)
    pad = bump((xy[:, 1] + 0.0680) / 0.0090) * bump(xy[:, 0] / 0.0185)
    pits = _DIMPLE_DEPTH[k] * np.exp(-((d / (_DIMPLE_SIZE[k] * widen)) ** 2)) * pad
    return np.maximum(crease, pits)


def _sided_profile(creases):
    def profile(w, p, widen):
        return _profile(creases, p[:, :2] * [w.side if w.side else 1, 1], widen)

    return profile


CREASES: dict[str, tuple[Crease, ...]] = {
    "forehead": _FOREHEAD,
    "glabella": _GLABELLA,
    "corrugator": _CORRUGATOR,
    "nose": _NOSE,
    "nasolabial": _NASOLABIAL,
    "crows_feet": _CROWS,
    "lower_lid": _LOWER_LID,
    "marionette": _MARIONETTE,
    "chin": _MENTAL,
}
"""The crease lines of each wrinkle family (the chin's dimples are not lines: :data:`DIMPLES`)."""
DIMPLES = _DIMPLES
"""Centres (N, 2) metres of the chin's dimples; radii 1.5-2 mm at age 0.5."""

_FIELDS = {
    "forehead": (_forehead_window, _sided_profile(_FOREHEAD)),
    "glabella": (_glabella_window, _sided_profile(_GLABELLA)),
    "corrugator": (_corrugator_window, _sided_profile(_CORRUGATOR)),
    "nose": (_nose_window, _sided_profile(_NOSE)),
    "nasolabial": (_nasolabial_window, _sided_profile(_NASOLABIAL)),
    "crows_feet": (_crow_window, _sided_profile(_CROWS)),
    "lower_lid": (_lower_lid_window, _sided_profile(_LOWER_LID)),
    "marionette": (_marionette_window, _sided_profile(_MARIONETTE)),
    "chin": (_chin_window, _chin_profile),
}


@dataclass(frozen=True)
class Wrinkle:
    """One side of one wrinkle family.

    ``side`` is +1 (subject's left, +x), -1 (right) or 0 (midline); ``drivers`` maps a
    blendshape to its gain, the drive being ``min(1, max_k gain_k * weight_k)``; a key
    that is a tuple of blendshapes stands for their combination, weighted by the least of
    them (the corrugator obliques of grief need the inner brows raised *and* drawn down);
    ``depth`` is the crease depth in metres at full drive and age 0.5.
    """

    name: str
    side: int
    drivers: dict
    depth: float

    def drive(self, weights: dict) -> float:
        def weight(b):
            return min(weights.get(k, 0.0) for k in b) if isinstance(b, tuple) else weights.get(b, 0.0)

        return min(1.0, max([g * weight(b) for b, g in self.drivers.items()] + [0.0]))

    def window(self, p: np.ndarray) -> np.ndarray:
        """Region weight (N,) in [0, 1] at canonical points ``p`` (N, 3), 0 outside the region."""
        return _FIELDS[self.name][0](self, p)

    def profile(self, p: np.ndarray, widen: float = 1.0) -> np.ndarray:
        """Crease profile (N,): 1 at the bottom of a crease, slightly negative on the rolls
        beside it; ``widen`` scales the crease widths (:func:`age_scales`)."""
        return _FIELDS[self.name][1](self, p, widen)


def _sided(name, depth, drivers_for_side):
    return [Wrinkle(name, s, drivers_for_side(s), depth) for s in (-1, 1)]


def _lr(s):
    return "Left" if s > 0 else "Right"


WRINKLES: tuple[Wrinkle, ...] = (
    Wrinkle("forehead", 0, {"browInnerUp": 1.0}, 0.0028),
    *_sided("forehead", 0.0028, lambda s: {f"browOuterUp{_lr(s)}": 1.0}),
    *_sided("glabella", 0.0018, lambda s: {f"browDown{_lr(s)}": 1.2, ("browInnerUp", f"browDown{_lr(s)}"): 3.5}),
    *_sided("corrugator", 0.0016, lambda s: {("browInnerUp", f"browDown{_lr(s)}"): 2.5, f"browDown{_lr(s)}": 0.8}),
    *_sided("nose", 0.0012, lambda s: {f"noseSneer{_lr(s)}": 2.5}),
    *_sided("nasolabial", 0.0020, lambda s: {f"mouthSmile{_lr(s)}": 1.0, f"cheekSquint{_lr(s)}": 1.0}),
    *_sided("crows_feet", 0.0008, lambda s: {f"cheekSquint{_lr(s)}": 1.3, f"mouthSmile{_lr(s)}": 0.8}),
    *_sided("lower_lid", 0.00095, lambda s: {f"eyeSquint{_lr(s)}": 2.5, f"cheekSquint{_lr(s)}": 1.2}),
    *_sided("marionette", 0.0013, lambda s: {f"mouthFrown{_lr(s)}": 1.2}),
    Wrinkle("chin", 0, {"mouthShrugLower": 2.5, "mouthRollLower": 2.0}, 0.0023),
)
"""All wrinkles: forehead lines (browInnerUp centre, browOuterUp sides), glabellar "11"
lines (browDown; browInnerUp with browDown), corrugator obliques (browInnerUp with
browDown: sad; browDown: frown), nasal root and bunny lines (noseSneer), nasolabial folds
(mouthSmile, cheekSquint), crow's feet (cheekSquint, mouthSmile), lower-lid creases
(eyeSquint, cheekSquint), marionette lines (mouthFrown) and the chin's mental crease and
dimpling (mouthShrugLower, mouthRollLower). Gains above 1 let a moderate weight crease
fully (``sad``'s mouthShrugLower 0.4); depths are metres at full drive and age 0.5."""


def _clearance(canonical: np.ndarray, part: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """Weight in [0, 1] at the points ``sel`` (index array): 0 within 2 mm of a non-skin
    vertex, 1 beyond 5 mm (:data:`CLEARANCE`)."""
    other = canonical[part != 0]
    if len(other) == 0:
        return np.ones(len(sel))
    d, _ = cKDTree(other).query(canonical[sel])
    lo, hi = CLEARANCE
    t = np.clip((d - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3 - 2 * t)


@dataclass(frozen=True, eq=False)
class WrinkleTerms:
    """The weight-independent part of :func:`wrinkle_displacement` on one set of canonical
    points, for one age: per wrinkle of :data:`WRINKLES` (in that order) the points it can
    move, its window, the clearance weight and the crease profile there, and the points
    inside its region (:func:`wrinkle_region`). An expression then costs a weighted sum
    over the driven wrinkles' points (:meth:`displacement`), not a window evaluation over
    every point. Made by :func:`wrinkle_terms`; kept by :class:`~eri3d.faces.FaceModel`."""

    n_points: int
    depth_scale: float
    terms: tuple  # per wrinkle: (sel (M,) int, win[sel], keep[sel], profile[sel])
    inside: tuple  # per wrinkle: (N,) bool, window > 0

    def displacement(self, weights: dict) -> np.ndarray:
        """:func:`wrinkle_displacement` for ``weights``, to the bit (same terms, same order)."""
        h = np.zeros(self.n_points)
        for w, (sel, win, keep, prof) in zip(WRINKLES, self.terms):
            a = w.drive(weights)
            if a > 0 and len(sel):
                h[sel] -= a * w.depth * self.depth_scale * win * keep * prof
        return h

    def region(self, weights: dict) -> np.ndarray:
        """:func:`wrinkle_region` for ``weights``."""
        out = np.zeros(self.n_points, bool)
        for w, inside in zip(WRINKLES, self.inside):
            if w.drive(weights) > 0:
                out |= inside
        return out


def wrinkle_terms(canonical: np.ndarray, part: np.ndarray, age: float = DEFAULT_AGE) -> WrinkleTerms:
    """The :class:`WrinkleTerms` of every wrinkle (arguments as :func:`wrinkle_displacement`).

    The clearance weight is a function of each point alone (its distance to the nearest
    non-skin point), so computing it once for every wrinkle's points gives what
    :func:`wrinkle_displacement` computes for the driven ones."""
    depth_scale, widen = age_scales(age)
    skin = part == 0
    wins = [w.window(canonical) for w in WRINKLES]
    masked = [win * skin for win in wins]
    any_sel = np.flatnonzero(np.logical_or.reduce([win > 0 for win in masked]))
    keep = np.zeros(len(canonical))
    if len(any_sel):
        keep[any_sel] = _clearance(canonical, part, any_sel)
    terms = []
    for w, win in zip(WRINKLES, masked):
        sel = np.flatnonzero(win * keep > 0)
        terms.append((sel, win[sel], keep[sel], w.profile(canonical[sel], widen) if len(sel) else np.zeros(0)))
    return WrinkleTerms(len(canonical), depth_scale, tuple(terms), tuple(win > 0 for win in wins))


def wrinkle_displacement(
    canonical: np.ndarray, weights: dict, part: np.ndarray, age: float = DEFAULT_AGE
) -> np.ndarray:
    """Height (W,) float64 metres along the normal for an expression's weights: negative in
    the creases, slightly positive on the rolls beside them, 0 outside every driven region.

    Parameters
    ----------
    canonical : (W, 3) float64   canonical positions (see module docstring).
    weights : dict               validated ``{blendshape: weight in [0, 1]}``.
    part : (W,) int              part index; only skin (0) wrinkles, and not within
        :data:`CLEARANCE` of another part.
    age : float in [0.5, 1]      the identity's age macro (:func:`age_scales`).

    For many expressions on one head, :func:`wrinkle_terms` once and
    :meth:`WrinkleTerms.displacement` per expression give the same heights.
    """
    h = np.zeros(len(canonical))
    depth_scale, widen = age_scales(age)
    skin = part == 0
    driven = [(w, w.drive(weights)) for w in WRINKLES]
    driven = [(w, a) for w, a in driven if a > 0]
    if not driven:
        return h
    wins = [w.window(canonical) * skin for w, _ in driven]
    any_sel = np.flatnonzero(np.logical_or.reduce([win > 0 for win in wins]))
    if len(any_sel) == 0:
        return h
    keep = np.zeros(len(canonical))
    keep[any_sel] = _clearance(canonical, part, any_sel)
    for (w, a), win in zip(driven, wins):
        sel = np.flatnonzero(win * keep > 0)
        if len(sel):
            h[sel] -= a * w.depth * depth_scale * win[sel] * keep[sel] * w.profile(canonical[sel], widen)
    return h


def wrinkle_region(canonical: np.ndarray, weights: dict) -> np.ndarray:
    """Bool (N,): points inside the region of some wrinkle the expression drives."""
    out = np.zeros(len(canonical), bool)
    for w in WRINKLES:
        if w.drive(weights) > 0:
            out |= w.window(canonical) > 0
    return out
