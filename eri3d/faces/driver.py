"""Blendshape weights of the face model from a detector's blendshape scores.

A face tracker (MediaPipe's FaceLandmarker, :func:`eri3d.io.detect.detect_face`, or an
ARKit / Live Link Face capture) reports 52 ARKit-named *scores* in [0, 1]. They are not
the model's weights: the tracker's rig is not the model's, and its scores are not 0 on a
neutral face (on renders of the built-in neutral faces MediaPipe reports eyeSquint and
browInnerUp up to 0.6; it never reports cheekSquint on a smile, and under-reports browDown,
mouthFrown and eyeWide; ``scripts/studies/photo_driver_study.py`` measures it). This module turns
scores into weights of :class:`~eri3d.faces.model.FaceModel` (pure functions on dicts), by
one of three :data:`DRIVERS`:

* ``raw``: the scores taken as the weights, ``w_i = s_i``;
* ``neutral`` (the paper's A next to A'): with the scores ``n_i`` of a neutral photo of the
  same person under the same camera,

      w_i = clip((s_i - n_i) / (1 - n_i), 0, 1)

  so the neutral photo maps to weight 0 and a score of 1 stays 1;
* ``calibrated``: a learned affine map of all 52 scores per weight, clipped to [0, 1]
  (:class:`DriverCalibration`; the shipped one, :func:`load_driver_calibration`, is fitted
  by ``scripts/build/fit_driver_calibration.py`` on renders of the built-in faces whose weights
  are known, each also mirrored). It can, for instance, give cheekSquint from mouthSmile.

Weights below ``floor`` after that are set to 0 (a dead zone against tracker noise).

Which helps is measured, not assumed (``scripts/studies/photo_driver_study.py``, renders of built-in
faces as photos, table in ``scripts/studies/photo_driver_study.md``): on identities left out of its
fit the calibration drives the wrinkle maps best, ahead of the raw scores, which beat the
neutral reference (the tracker's responses are not additive: an expression's scores of
blendshapes also active at rest are not the resting score plus the expression's own) and a
floor. :data:`DEFAULT_DRIVER` is therefore ``calibrated``. Much of its gain is a prior: its
training renders hold the presets (at other intensities, on other faces); with the photo's
preset also left out of the fit its weights are still closer to the truth than the raw
scores, but the maps gain little over raw and lose on some photos. On a real photo it pulls
the expression towards the presets it has seen (a smile gets the smile preset's cheek
raise, also some brow lowering the photo does not show).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = [
    "weights_from_scores",
    "check_scores",
    "DriverCalibration",
    "load_driver_calibration",
    "mirror_name",
    "DRIVERS",
    "DEFAULT_DRIVER",
]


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
    calibration: DriverCalibration | None = None,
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
    calibration : DriverCalibration, optional
        Map the scores with it (:meth:`DriverCalibration.apply`) instead of taking them as
        the weights; not with ``neutral``.

    Returns
    -------
    dict of str to float
        ``{name: weight in (0, 1]}`` for the model's blendshapes with a non-zero weight,
        in the model's order.
    """
    if not (isinstance(floor, (int, float)) and 0.0 <= floor < 1.0):
        raise InputError(f"floor: {floor!r}; expected a number in [0, 1)")
    if calibration is not None:
        if neutral is not None:
            raise InputError("neutral: a calibration maps the scores of one photo; give neutral or calibration")
        if gone := calibration.missing(names):
            raise InputError(f"calibration: no coefficients for {', '.join(gone[:5])}; expected one per blendshape")
        w = calibration.apply(scores, names)
        return {n: v for n, v in w.items() if v > 0.0 and v >= floor}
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


# --- a learned calibration: scores -> weights ----------------------------------------------

DRIVERS = ("raw", "neutral", "calibrated")
"""How scores become weights: as they are, referenced to a neutral photo, or mapped by a
:class:`DriverCalibration`."""

DEFAULT_DRIVER = "calibrated"
"""The driver without a neutral photo: the one measured best on identities left out of the
calibration's fit (``scripts/studies/photo_driver_study.md``)."""

CALIBRATION_FORMAT = "eri3d-driver-calibration"
CALIBRATION_VERSION = 1
CALIBRATION_FILE = "driver_calibration.json"
"""The shipped calibration's file name in the assets directory (:func:`eri3d.io.assets.assets_dir`)."""

_SIDE = re.compile(r"(Left|Right)$")


def mirror_name(name: str) -> str:
    """The ARKit name of ``name`` on the face's other side (``mouthSmileLeft`` <->
    ``mouthSmileRight``, ``jawLeft`` <-> ``jawRight``); a central name is its own mirror."""
    return _SIDE.sub(lambda m: "Right" if m.group(1) == "Left" else "Left", name)


@dataclass(frozen=True, eq=False)
class DriverCalibration:
    """An affine map, clipped to [0, 1], from a tracker's scores to the model's weights.

    ``w_j = clip(b_j + sum_i a_ji s_i, 0, 1)`` for each output blendshape ``j`` of
    ``outputs``, over the scores ``s_i`` of ``inputs`` (a missing score counts 0);
    ``coefficients`` is (len(outputs), len(inputs) + 1) float64 with the bias ``b_j``
    in the last column. Mirror symmetric when fitted by :meth:`fit`: the row of
    ``mouthSmileRight`` is the row of ``mouthSmileLeft`` with the inputs' sides swapped.
    ``meta`` holds how it was made (JSON-able). Pure: :func:`load_driver_calibration`
    reads the file.
    """

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    coefficients: np.ndarray
    meta: dict = field(default_factory=dict)

    def apply(self, scores: Mapping[str, float], names: Sequence[str] | None = None) -> dict[str, float]:
        """``{name: weight in [0, 1]}`` for every output (or only ``names``) from ``scores``
        (ARKit names, any capitalisation, checked by :func:`check_scores`)."""
        s = check_scores(scores, "scores", self.inputs)
        x = np.array([s.get(n, 0.0) for n in self.inputs] + [1.0])
        w = np.clip(self.coefficients @ x, 0.0, 1.0)
        out = dict(zip(self.outputs, (float(v) for v in w)))
        return out if names is None else {n: out.get(n, 0.0) for n in names}

    # --- fitting ---------------------------------------------------------------------------

    @classmethod
    def fit(
        cls,
        scores: Sequence[Mapping[str, float]],
        weights: Sequence[Mapping[str, float]],
        names: Sequence[str],
        *,
        ridge: float = 1.0,
        meta: dict | None = None,
    ) -> DriverCalibration:
        """Ridge regression of each weight on [the scores, 1], with mirror-shared coefficients.

        For each output ``j`` (one of every Left/Right pair, and every central name) the
        equations of all samples, ``w_j = a . s + b``, are stacked with their mirror
        images, ``w_mirror(j) = a . mirror(s) + b``; ``a`` is penalised by ``ridge`` (times
        the number of equations), ``b`` is not. ``names`` are both the inputs and the
        outputs (the model's blendshapes; missing scores and weights count 0).
        """
        names = tuple(names)
        if len(scores) != len(weights) or not scores:
            raise InputError(f"scores, weights: {len(scores)} and {len(weights)} samples; expected as many, >= 1")
        if not (isinstance(ridge, (int, float)) and ridge >= 0):
            raise InputError(f"ridge: {ridge!r}; expected a number >= 0")
        index = {n: i for i, n in enumerate(names)}
        perm = np.array([index.get(mirror_name(n), i) for i, n in enumerate(names)])
        x = np.array([[s.get(n, 0.0) for n in names] for s in (check_scores(s, "scores", names) for s in scores)])
        y = np.array([[w.get(n, 0.0) for n in names] for w in weights], dtype=np.float64)
        a = np.concatenate([np.hstack([x, np.ones((len(x), 1))]), np.hstack([x[:, perm], np.ones((len(x), 1))])])
        gram = a.T @ a
        penalty = np.eye(a.shape[1]) * ridge * len(a)
        penalty[-1, -1] = 0.0
        coef = np.zeros((len(names), len(names) + 1))
        for j in range(len(names)):
            m = perm[j]
            if m < j:  # the mirror of an output already fitted
                continue
            target = np.concatenate([y[:, j], y[:, m]])
            c = np.linalg.solve(gram + penalty, a.T @ target)
            coef[j] = c
            if m != j:
                coef[m, :-1], coef[m, -1] = c[:-1][perm], c[-1]
        return cls(names, names, coef, dict(meta or {}, ridge=float(ridge)))

    # --- plain data ------------------------------------------------------------------------

    def to_dict(self, digits: int = 6) -> dict:
        """The JSON document: format, version, ``meta`` and, per output, ``bias`` and the
        non-zero input ``weights`` rounded to ``digits`` decimals."""
        rows = {}
        for name, row in zip(self.outputs, self.coefficients):
            coef = {n: round(float(c), digits) for n, c in zip(self.inputs, row[:-1])}
            rows[name] = {"bias": round(float(row[-1]), digits), "scores": {n: c for n, c in coef.items() if c != 0}}
        return {
            "format": CALIBRATION_FORMAT,
            "version": CALIBRATION_VERSION,
            "rule": "w = clip(bias + sum over scores of coefficient * score, 0, 1)",
            **self.meta,
            "inputs": list(self.inputs),
            "coefficients": rows,
        }

    @classmethod
    def from_dict(cls, doc, *, name: str = "calibration") -> DriverCalibration:
        """The calibration of a :meth:`to_dict` document; InputError naming ``name`` (the
        file) and the key for anything else."""

        def bad(where: str, what: str) -> InputError:
            return InputError(f"{name}: {where}: {what}; expected an {CALIBRATION_FORMAT} version "
                              f"{CALIBRATION_VERSION} file "
                              "(as scripts/build/fit_driver_calibration.py writes)")  # fmt: skip

        if not isinstance(doc, Mapping):
            raise bad("document", f"a {type(doc).__name__}, not a JSON object")
        if doc.get("format") != CALIBRATION_FORMAT or doc.get("version") != CALIBRATION_VERSION:
            raise bad("format/version", f"{doc.get('format')!r} version {doc.get('version')!r}")
        inputs, rows = doc.get("inputs"), doc.get("coefficients")
        if not (isinstance(inputs, list) and inputs and all(isinstance(n, str) for n in inputs)):
            raise bad("inputs", "missing or not a list of score names")
        if not (isinstance(rows, Mapping) and rows):
            raise bad("coefficients", "missing or not an object {blendshape: {bias, scores}}")
        col = {n: i for i, n in enumerate(inputs)}
        coef = np.zeros((len(rows), len(inputs) + 1))
        for j, (out, row) in enumerate(rows.items()):
            if (
                not isinstance(row, Mapping)
                or not _number(row.get("bias"))
                or not isinstance(row.get("scores"), Mapping)
            ):
                raise bad(f"coefficients[{out!r}]", "expected {'bias': number, 'scores': {score name: number}}")
            coef[j, -1] = float(row["bias"])
            for score, c in row["scores"].items():
                if score not in col or not _number(c):
                    raise bad(f"coefficients[{out!r}][{score!r}]", f"{c!r} (unknown input or not a number)")
                coef[j, col[score]] = float(c)
        meta = {k: v for k, v in doc.items() if k not in ("format", "version", "rule", "inputs", "coefficients")}
        return cls(tuple(inputs), tuple(rows), coef, meta)

    def missing(self, names: Sequence[str]) -> list[str]:
        """The ``names`` this calibration has no output for."""
        return [n for n in names if n not in self.outputs]


def _number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and bool(np.isfinite(v))


def load_driver_calibration(path=None, *, names: Sequence[str] | None = None) -> DriverCalibration:
    """The calibration in the JSON file ``path`` (default: the shipped
    ``driver_calibration.json`` of :func:`eri3d.io.assets.assets_dir`); with ``names``,
    checked to have an output for each.

    Raises
    ------
    InputError
        Naming the file: unreadable, not JSON, not a calibration, or missing a name.
    """
    from ..io.assets import assets_dir

    p = Path(path) if path is not None else assets_dir() / CALIBRATION_FILE
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{p}: cannot read the driver calibration ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:  # ValueError: JSONDecodeError, huge ints
        raise InputError(f"{p}: not a JSON driver calibration ({exc})") from None
    cal = DriverCalibration.from_dict(doc, name=str(p))
    if names is not None and (gone := cal.missing(names)):
        raise InputError(
            f"{p}: no coefficients for {', '.join(gone[:5])}{' ...' if len(gone) > 5 else ''}; "
            "expected one row per model blendshape (refit with scripts/build/fit_driver_calibration.py)"
        )
    return cal
