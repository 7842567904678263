"""The built-in people and expressions of the face model (names -> parameters).

An *identity* is a weighted mix of MakeHuman targets (see :class:`eri3d.faces.FaceModel`)
plus a skin tone of :data:`eri3d.faces.albedo.SKIN_TONES_SRGB`. An *expression* is a dict
``{ARKit blendshape: weight in [0, 1]}``; the presets below are the paper's expressions
(its Figures 1 and 3-10).
"""

from __future__ import annotations

from ..errors import InputError


def check_name(kind: str, name, valid) -> None:
    if name not in valid:
        raise InputError(f"unknown {kind} {name!r}; valid: {', '.join(sorted(valid))}")


# Built-in people: diverse in sex, age, ethnicity, head, nose and chin shape.
IDENTITIES: dict[str, dict] = {
    "amara": {
        "tone": "dark",
        "macros": {"gender": 0.0, "age": 0.55, "african": 0.9, "asian": 0.0, "caucasian": 0.1},
        "shape": {
            "head-oval": 0.6,
            "nose-flaring-incr": 0.5,
            "nose-nostrils-width-incr": 0.4,
            "mouth-lowerlip-volume-incr": 0.5,
            "chin-prominent-decr": 0.3,
        },
    },
    "kenji": {
        "tone": "olive",
        "macros": {"gender": 1.0, "age": 0.6, "african": 0.0, "asian": 0.95, "caucasian": 0.05},
        "shape": {
            "head-square": 0.5,
            "nose-hump-decr": 0.5,
            "chin-width-incr": 0.4,
            "l-cheek-bones-incr": 0.4,
            "r-cheek-bones-incr": 0.4,
        },
    },
    "margaret": {
        "tone": "light",
        "macros": {"gender": 0.0, "age": 0.95, "african": 0.0, "asian": 0.0, "caucasian": 1.0, "weight": 0.3},
        "shape": {
            "head-invertedtriangular": 0.5,
            "nose-point-down": 0.4,
            "nose-scale-vert-incr": 0.4,
            "chin-height-incr": 0.3,
            "head-age-incr": 0.5,
        },
    },
    "diego": {
        "tone": "medium",
        "macros": {"gender": 1.0, "age": 0.7, "african": 0.2, "asian": 0.3, "caucasian": 0.5, "weight": 0.8},
        "shape": {
            "head-round": 0.6,
            "head-fat-incr": 0.5,
            "nose-hump-incr": 0.6,
            "nose-scale-horiz-incr": 0.3,
            "chin-prognathism-incr": 0.3,
        },
    },
    "priya": {
        "tone": "brown",
        "macros": {"gender": 0.1, "age": 0.52, "african": 0.15, "asian": 0.6, "caucasian": 0.25},
        "shape": {
            "head-diamond": 0.5,
            "nose-point-width-decr": 0.5,
            "nose-greek-incr": 0.4,
            "chin-triangle": 0.5,
            "mouth-upperlip-volume-incr": 0.3,
        },
    },
    "tunde": {
        "tone": "dark",
        "macros": {"gender": 0.9, "age": 0.85, "african": 1.0, "asian": 0.0, "caucasian": 0.0, "weight": 0.6},
        "shape": {
            "head-rectangular": 0.6,
            "nose-scale-depth-decr": 0.3,
            "nose-width2-incr": 0.5,
            "chin-jaw-drop-incr": 0.4,
            "chin-bones-incr": 0.4,
        },
    },
    "erik": {
        "tone": "light",
        "macros": {"gender": 0.8, "age": 0.5, "african": 0.0, "asian": 0.0, "caucasian": 1.0, "weight": 0.2},
        "shape": {
            "head-triangular": 0.4,
            "nose-scale-vert-incr": 0.5,
            "nose-trans-forward": 0.3,
            "chin-cleft-incr": 0.6,
            "chin-prominent-incr": 0.5,
            "head-scale-vert-incr": 0.3,
        },
    },
}

# Named expression presets over the 52 ARKit blendshapes (the paper's Figures 6-8).
EXPRESSIONS: dict[str, dict[str, float]] = {
    "neutral": {},
    "smile": {
        "mouthSmileLeft": 0.85,
        "mouthSmileRight": 0.85,
        "cheekSquintLeft": 0.6,
        "cheekSquintRight": 0.6,
        "eyeSquintLeft": 0.35,
        "eyeSquintRight": 0.35,
        "mouthDimpleLeft": 0.2,
        "mouthDimpleRight": 0.2,
    },
    "sad": {  # FACS AU 1 + 4 + 15 + 17: inner brows raised and drawn together, corners down, chin up
        "browInnerUp": 0.9,
        "browDownLeft": 0.35,
        "browDownRight": 0.35,
        "mouthFrownLeft": 0.7,
        "mouthFrownRight": 0.7,
        "mouthShrugLower": 0.4,
        "mouthPressLeft": 0.2,
        "mouthPressRight": 0.2,
    },
    "frown": {  # FACS AU 4 + 7 + 9 + 24: brows down and together, lids tightened, nose wrinkled, lips pressed
        "browDownLeft": 0.85,
        "browDownRight": 0.85,
        "noseSneerLeft": 0.3,
        "noseSneerRight": 0.3,
        "eyeSquintLeft": 0.4,
        "eyeSquintRight": 0.4,
        "mouthPressLeft": 0.3,
        "mouthPressRight": 0.3,
    },
    "raised_eyebrows": {
        "browInnerUp": 0.9,
        "browOuterUpLeft": 0.9,
        "browOuterUpRight": 0.9,
        "eyeWideLeft": 0.3,
        "eyeWideRight": 0.3,
    },
    "thinking": {  # asymmetric: the left brow drawn down, the right one raised, the left eye narrowed
        "browDownLeft": 0.7,
        "browOuterUpRight": 0.9,
        "eyeSquintLeft": 0.5,
        "cheekSquintLeft": 0.5,
        "mouthPressLeft": 0.35,
        "mouthPressRight": 0.2,
        "mouthLeft": 0.15,
        "mouthRollLower": 0.2,
        "mouthShrugLower": 0.3,
    },
    "surprise": {
        "browInnerUp": 1.0,
        "browOuterUpLeft": 1.0,
        "browOuterUpRight": 1.0,
        "eyeWideLeft": 0.7,
        "eyeWideRight": 0.7,
        "jawOpen": 0.45,
        "mouthFunnel": 0.2,
    },
}
EXPRESSIONS["frown_on_smile"] = {
    **EXPRESSIONS["smile"],
    "browDownLeft": 0.8,
    "browDownRight": 0.8,
    "noseSneerLeft": 0.3,
    "noseSneerRight": 0.3,
}


def compose_expressions(*expressions) -> dict[str, float]:
    """Sum several expressions (names or dicts) blendshape by blendshape, saturating at 1."""
    total: dict[str, float] = {}
    for e in expressions:
        if isinstance(e, str):
            check_name("expression", e, EXPRESSIONS)
            e = EXPRESSIONS[e]
        for k, v in e.items():
            total[k] = min(1.0, total.get(k, 0.0) + float(v))
    return total
