"""The dataset config: which distributions every sample's parameters are drawn from.

A config is a JSON or TOML file (``--config FILE``) with any of the keys of :data:`SPEC`;
missing keys take their defaults. The whole resolved config is stored in the dataset's
``dataset.json`` and described in its README (:mod:`eri3d.dataset.card`).

Kinds of values:

* ``range``: ``[lo, hi]`` with ``lo <= hi``, both inside the key's limits; the value is drawn
  uniformly in it. A single number ``x`` means ``[x, x]`` (fixed).
* ``int range``: the same, with integers, drawn uniformly among ``lo..hi`` (inclusive).
* ``probability``: a number in [0, 1].
* ``subset``: a non-empty list of names drawn from the key's choices.

Any unknown key, wrong type or value outside its limits raises :class:`InputError`
naming the file and the key (``lights.count``) and saying what a valid value looks like.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..faces.albedo import SKIN_TONES_SRGB
from ..faces.presets import EXPRESSIONS, IDENTITIES

__all__ = ["SPEC", "Key", "load_config", "resolve_config", "default_config", "flat_keys", "SHAPE_GROUPS"]

SHAPE_GROUPS = ("head", "nose", "chin", "cheek", "mouth", "eyes", "eyebrows", "forehead")
"""Families of MakeHuman shape targets (by name: ``nose-*``, ``l-cheek-*`` / ``r-cheek-*`` ...)."""

BLENDSHAPES = (
    "browDownLeft browDownRight browInnerUp browOuterUpLeft browOuterUpRight cheekPuff cheekSquintLeft "
    "cheekSquintRight eyeBlinkLeft eyeBlinkRight eyeLookDownLeft eyeLookDownRight eyeLookInLeft eyeLookInRight "
    "eyeLookOutLeft eyeLookOutRight eyeLookUpLeft eyeLookUpRight eyeSquintLeft eyeSquintRight eyeWideLeft "
    "eyeWideRight jawForward jawLeft jawOpen jawRight mouthClose mouthDimpleLeft mouthDimpleRight mouthFrownLeft "
    "mouthFrownRight mouthFunnel mouthLeft mouthLowerDownLeft mouthLowerDownRight mouthPressLeft mouthPressRight "
    "mouthPucker mouthRight mouthRollLower mouthRollUpper mouthShrugLower mouthShrugUpper mouthSmileLeft "
    "mouthSmileRight mouthStretchLeft mouthStretchRight mouthUpperUpLeft mouthUpperUpRight noseSneerLeft "
    "noseSneerRight tongueOut"
).split()
"""The 52 ARKit blendshape names of the face model (``FaceModel.blendshape_names``)."""


@dataclass(frozen=True)
class Key:
    """One config key: its ``kind`` (``int``, ``float``, ``bool``, ``choice``, ``subset``,
    ``range``, ``int range``, ``probability``), ``default``, hard ``limits`` (numbers) or
    ``choices`` (names), and what it means (``doc``)."""

    kind: str
    default: Any
    doc: str
    limits: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    allow_empty: bool = False


_PRESETS = tuple(e for e in EXPRESSIONS if e != "neutral")

SPEC: dict[str, Any] = {
    "resolution": Key("int", 256, "Image width = height in pixels.", (32, 2048)),
    "shading": Key(
        "choice", "lambert", "Exact linear Lambert, or pyrender's PBR (8-bit gamma 2.2).", None, ("lambert", "pbr")
    ),
    "subdivisions": Key("int", 2, "Loop subdivision levels of the head mesh (2: about 77k vertices).", (0, 3)),
    "texture_size": Key("int", 512, "Procedural skin albedo size in texels.", (64, 4096)),
    "passes": Key(
        "subset",
        [],
        "Extra render passes stored for A, A', B, B' true.",
        None,
        ("uv", "normal", "depth"),
        allow_empty=True,
    ),
    "png": Key("bool", True, "Also write 8-bit sRGB PNGs for looking at."),
    "npz_compression": Key(
        "choice",
        "deflate",
        "Compression of arrays.npz: deflate (zlib level 1, about 3x "
        "smaller) or none (bytes independent of the zlib version).",
        None,
        ("deflate", "none"),
    ),
    "texture_space": Key("bool", True, "Texture-space products: B' by the UV-space detail ERI and the UV ERI."),
    "eri": {
        "mode": Key(
            "choice",
            "single",
            "ERI mode of the image-space mapping (eri3d.core.ratio).",
            None,
            ("single", "luma", "rgb"),
        ),
        "filtering": Key("bool", True, "Section 4's adaptive filter of the ratio."),
        "support_points": Key("bool", True, "Use support points (forehead, scalp, cheeks) besides the 68 landmarks."),
    },
    "identity": {
        "named_probability": Key("probability", 0.0, "Chance that a person is one of the built-in identities."),
        "named": Key("subset", list(IDENTITIES), "Built-in identities that may be drawn.", None, tuple(IDENTITIES)),
        "gender": Key("range", [0.0, 1.0], "MakeHuman macro: 0 female .. 1 male.", (0.0, 1.0)),
        "age": Key("range", [0.5, 1.0], "MakeHuman macro: 0.5 = 25 years .. 1 = 90 years.", (0.5, 1.0)),
        "weight": Key("range", [0.1, 0.9], "MakeHuman macro: 0 thin .. 1 heavy.", (0.0, 1.0)),
        "ethnicity_concentration": Key(
            "float",
            1.0,
            "Dirichlet concentration of the african/asian/caucasian proportions (1: uniform).",
            (0.05, 100.0),
        ),
        "shape_targets": Key("int range", [2, 6], "How many shape features are mixed in.", (0, 30)),
        "shape_weight": Key("range", [0.1, 0.6], "Weight of each shape target.", (0.0, 1.0)),
        "shape_groups": Key(
            "subset", list(SHAPE_GROUPS), "Families of shape targets that may be drawn.", None, SHAPE_GROUPS
        ),
        "symmetric": Key("bool", True, "Left/right shape targets are drawn in pairs with one weight."),
        "tones": Key(
            "subset", list(SKIN_TONES_SRGB), "Skin tones that may be drawn (uniformly).", None, tuple(SKIN_TONES_SRGB)
        ),
    },
    "expression": {
        "presets": Key(
            "subset",
            list(_PRESETS),
            "Expression presets that may be drawn (uniformly).",
            None,
            _PRESETS,
            allow_empty=True,
        ),
        "random_probability": Key("probability", 0.25, "Chance of random ARKit weights instead of a preset."),
        "random_blendshapes": Key("int range", [2, 8], "How many blendshapes a random expression moves.", (1, 52)),
        "random_weight": Key("range", [0.3, 1.0], "Weight of each blendshape of a random expression.", (0.0, 1.0)),
        "random_symmetric": Key("bool", True, "Random Left/Right blendshapes move together with one weight."),
        "random_exclude": Key(
            "subset",
            ["tongueOut"],
            "Blendshapes random expressions never move.",
            None,
            tuple(BLENDSHAPES),
            allow_empty=True,
        ),
        "intensity": Key("range", [0.6, 1.0], "Every weight of the expression is multiplied by this.", (0.0, 1.0)),
    },
    "wrinkles": {
        "scale_at_25": Key("float", 0.6, "Wrinkle depth factor of a 25-year-old (1: the model's depth).", (0.0, 3.0)),
        "scale_at_90": Key(
            "float", 1.6, "Wrinkle depth factor of a 90-year-old (linear in the age macro between).", (0.0, 3.0)
        ),
        "jitter": Key(
            "float", 0.2, "Relative random variation of the factor: times 1 + U(-jitter, jitter).", (0.0, 0.9)
        ),
    },
    "lights": {
        "count": Key("int range", [1, 3], "Number of lights.", (1, 4)),
        "azimuth_deg": Key(
            "range",
            [-60.0, 60.0],
            "Light direction left/right of the camera axis (+: from the image's right).",
            (-90.0, 90.0),
        ),
        "elevation_deg": Key(
            "range", [-10.0, 50.0], "Light direction above (+) / below the camera axis.", (-80.0, 80.0)
        ),
        "intensity": Key("range", [0.3, 0.9], "Irradiance of each light on a surface facing it.", (0.0, 10.0)),
        "max_total_intensity": Key(
            "float", 1.2, "The lights are scaled down together if their sum exceeds this.", (0.01, 20.0)
        ),
        "color_saturation": Key(
            "range",
            [0.0, 0.2],
            "Saturation of each light's colour (0 white), random hue; colours have luminance 1.",
            (0.0, 1.0),
        ),
        "ambient": Key("range", [0.02, 0.08], "Grey ambient irradiance.", (0.0, 1.0)),
        "point_probability": Key("probability", 0.0, "Chance that a light is a point light (else directional)."),
        "point_distance": Key(
            "range",
            [0.6, 1.5],
            "Distance of a point light from the face centre (m); its "
            "intensity is scaled by distance^2 so the face gets the drawn irradiance.",
            (0.2, 10.0),
        ),
        "b_differs_probability": Key(
            "probability",
            0.0,
            "Chance that B and B' are lit by lights of their own, drawn independently (relighting test).",
        ),
    },
    "camera": {
        "distance": Key("range", [0.68, 0.8], "Distance from the face centre, metres.", (0.3, 3.0)),
        "yaw_deg": Key(
            "range",
            [-20.0, 20.0],
            "Head turn (the camera and its lights orbit the head; +: the subject's left side shows).",
            (-60.0, 60.0),
        ),
        "pitch_deg": Key("range", [-10.0, 10.0], "Head tilt (+: camera above, looking down).", (-45.0, 45.0)),
        "yfov_deg": Key("range", [18.0, 22.0], "Vertical field of view (focal length), degrees.", (5.0, 90.0)),
    },
}
"""Every config key with its kind, default, limits and meaning (nested as in the file)."""


def flat_keys(spec: dict = SPEC, prefix: str = "") -> list[tuple[str, Key]]:
    """``[("lights.count", Key), ...]`` in the order of :data:`SPEC`."""
    out = []
    for name, value in spec.items():
        if isinstance(value, dict):
            out += flat_keys(value, f"{prefix}{name}.")
        else:
            out.append((prefix + name, value))
    return out


def default_config() -> dict:
    """The resolved config with every key at its default."""
    return resolve_config({})


def load_config(path) -> dict:
    """Read and resolve a config file (``.json`` or ``.toml``); see :func:`resolve_config`."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: config file not found")
    text = path.read_text(encoding="utf-8")
    try:
        raw = tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        kind = "TOML" if path.suffix.lower() == ".toml" else "JSON"
        raise InputError(f"{path}: not valid {kind} ({exc}); expected a {kind} object of config keys") from None
    return resolve_config(raw, source=str(path))


def resolve_config(raw: dict, *, source: str = "config") -> dict:
    """Check ``raw`` against :data:`SPEC` and fill in defaults; returns a new nested dict of
    plain JSON values (ranges as ``[lo, hi]`` lists).

    Raises
    ------
    InputError
        Naming ``source`` and the key: unknown key, wrong type, value outside the limits,
        or ``lo > hi``.
    """
    if not isinstance(raw, dict):
        raise InputError(f"{source}: expected an object of config keys, got {type(raw).__name__}")
    out = _resolve(raw, SPEC, "", source)
    return out


def _resolve(raw: dict, spec: dict, prefix: str, source: str) -> dict:
    for name in raw:
        if name not in spec:
            where = f"in '{prefix[:-1]}'" if prefix else "at the top level"
            raise InputError(f"{source}: unknown config key '{prefix}{name}'; valid keys {where}: {', '.join(spec)}")
    out = {}
    for name, key in spec.items():
        full = prefix + name
        if isinstance(key, dict):
            sub = raw.get(name, {})
            if not isinstance(sub, dict):
                raise InputError(f"{source}: config key '{full}': expected a table of keys ({', '.join(key)})")
            out[name] = _resolve(sub, key, full + ".", source)
        else:
            out[name] = _value(raw[name], key, full, source) if name in raw else copy.deepcopy(key.default)
    return out


def _value(value, key: Key, name: str, source: str):
    def bad(expected: str):
        return InputError(f"{source}: config key '{name}': {value!r} is invalid; expected {expected}")

    lo, hi = key.limits if key.limits else (None, None)
    if key.kind == "bool":
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if key.kind == "choice":
        if value not in key.choices:
            raise bad("one of " + ", ".join(repr(c) for c in key.choices))
        return value
    if key.kind == "subset":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise bad("a list of names from " + ", ".join(key.choices))
        unknown = [v for v in value if v not in key.choices]
        if unknown:
            raise bad(f"names from {', '.join(key.choices)} (unknown: {', '.join(unknown)})")
        if not value and not key.allow_empty:
            raise bad("a non-empty list of names from " + ", ".join(key.choices))
        return list(dict.fromkeys(value))
    if key.kind == "probability":
        lo, hi = 0.0, 1.0
    if key.kind in ("int", "float", "probability"):
        number = _number(value, integer=key.kind == "int")
        if number is None:
            raise bad("an integer" if key.kind == "int" else "a number")
        if not lo <= number <= hi:
            raise bad(f"a value in [{lo}, {hi}]")
        return number
    if key.kind in ("range", "int range"):
        integer = key.kind == "int range"
        pair = [value, value] if not isinstance(value, list) else value
        what = "integers" if integer else "numbers"
        numbers = [_number(v, integer=integer) for v in pair]
        if len(pair) != 2 or any(v is None for v in numbers):
            raise bad(f"[lo, hi] ({what}) or a single number, inside [{lo}, {hi}]")
        a, b = numbers
        if a > b:
            raise bad(f"[lo, hi] with lo <= hi, inside [{lo}, {hi}]")
        if a < lo or b > hi:
            raise bad(f"[lo, hi] inside [{lo}, {hi}]")
        return [a, b]
    raise AssertionError(f"unknown kind {key.kind!r}")  # pragma: no cover - SPEC is ours


def _number(value, *, integer: bool):
    """``value`` as int / float, or None if it is not one (bools are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    if not math.isfinite(value):
        return None
    if integer:
        return int(value) if float(value).is_integer() else None
    return float(value)
