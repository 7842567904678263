"""Blendshape weights of the face model from a detector's blendshape scores.

A face tracker (MediaPipe's FaceLandmarker, :func:`eri3d.io.detect.detect_face`, or an
ARKit / Live Link Face capture) reports 52 ARKit-named *scores* in [0, 1]. They are not
the model's weights: the tracker's rig is not the model's, and its scores are not 0 on a
neutral face (on renders of the built-in neutral faces MediaPipe reports eyeSquint and
browInnerUp up to 0.6; ``scripts/photo_driver_study.py`` measures it). This module turns
scores into weights of :class:`~eri3d.faces.model.FaceModel` (pure functions on dicts).

Neutral reference (``neutral``, the paper's A next to A'): with the scores ``n_i`` of a
neutral photo of the same person under the same camera,

    w_i = clip((s_i - n_i) / (1 - n_i), 0, 1)

so the neutral photo maps to weight 0 and a score of 1 stays 1: what the expression adds
to that person's resting face. Without one ``n_i = 0`` (the scores taken as weights).
Weights below ``floor`` after that are set to 0 (a dead zone against tracker noise).

Which of these helps is measured, not assumed (``scripts/photo_driver_study.py``, renders
of built-in faces as photos): the raw scores drive the maps best; the neutral reference
and a floor of 0.1 each cost about 1 dB and 0.1 dB, because the tracker's responses are
not additive (an expression's scores of blendshapes also active at rest are not the
resting score plus the expression's own).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import InputError

__all__ = ["weights_from_scores", "check_scores"]


def check_scores(scores, name: str, names: Sequence[str]) -> dict[str, float]:
    """``{model blendshape name: score}`` of ``scores`` (a mapping of ARKit names, any
    capitalisation as Live Link Face writes them; ``_neutral`` and names the model lacks
    are dropped). Raises InputError naming ``name`` for a non-mapping, a non-number or a
    score outside [0, 1]."""
    if not isinstance(scores, Mapping):
        raise InputError(f"{name}: {type(scores).__name__}; expected a mapping {{blendshape name: score in [0, 1]}}")
    lower = {n.lower(): n for n in names}
    out: dict[str, float] = {}
    for key, value in scores.items():
        model_name = lower.get(str(key).lower())
        if model_name is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise InputError(f"{name}[{key!r}]: {value!r}; expected a number in [0, 1]")
        v = float(value)
        if not (np.isfinite(v) and -1e-6 <= v <= 1 + 1e-6):
            raise InputError(f"{name}[{key!r}]: {v}; expected a score in [0, 1]")
        out[model_name] = min(1.0, max(0.0, v))
    return out


def weights_from_scores(
    scores: Mapping[str, float],
    names: Sequence[str],
    *,
    neutral: Mapping[str, float] | None = None,
    floor: float = 0.0,
) -> dict[str, float]:
    """The model's blendshape weights for a tracker's ``scores`` (module docstring).

    Parameters
    ----------
    scores : mapping of str to float
        ARKit-named scores in [0, 1] of the expression (case-insensitive names;
        ``_neutral`` and unknown names ignored).
    names : sequence of str
        The model's blendshape names (``FaceModel.blendshape_names``).
    neutral : mapping of str to float, optional
        Scores of a neutral photo of the same person, subtracted as above.
    floor : float
        Weights below it become 0; in [0, 1).

    Returns
    -------
    dict of str to float
        ``{name: weight in (0, 1]}`` for the model's blendshapes with a non-zero weight,
        in the model's order.
    """
    if not (isinstance(floor, (int, float)) and 0.0 <= floor < 1.0):
        raise InputError(f"floor: {floor!r}; expected a number in [0, 1)")
    s = check_scores(scores, "scores", names)
    n = check_scores(neutral, "neutral", names) if neutral is not None else {}
    out: dict[str, float] = {}
    for name in names:
        value, rest = s.get(name, 0.0), n.get(name, 0.0)
        w = 0.0 if rest >= 1.0 else (value - rest) / (1.0 - rest)
        w = min(1.0, max(0.0, w))
        if w > 0.0 and w >= floor:
            out[name] = w
    return out
