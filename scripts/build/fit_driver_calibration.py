"""Fit the driver calibration: MediaPipe's 52 blendshape scores -> the face model's weights.

Training data are renders of the built-in identities (:data:`eri3d.faces.presets.IDENTITIES`,
wrinkles on, 1024^2 albedo, ``--size`` px) at expressions with known weights, each read by
one :class:`eri3d.io.detect.FaceLandmarker`, and the same render flipped left-right (the
mirror expression: weights with Left and Right swapped) read again. Per identity,
``--per-identity`` expressions drawn with a fixed seed:

* ``neutral`` (8 %): the resting face;
* ``preset`` (37 %): a preset of :data:`~eri3d.faces.presets.EXPRESSIONS` at an intensity in
  [0.3, 1] (:func:`eri3d.dataset.sample.draw_expression`);
* ``mixture`` (25 %): two presets at intensities in [0.3, 1] each, summed, capped at 1;
* ``random`` (30 %): 1-3 blendshapes (single, or Left/Right pairs with one weight, half the
  time each) at weights in [0.2, 1] (:func:`eri3d.dataset.sample.random_blendshapes`).

Half of the renders use the demo's scene (:func:`eri3d.render.scene.default_scene`), half a
camera (yaw +-20 deg, pitch +-10 deg, distance, field of view) and 1-3 lights drawn as the
dataset draws them (:func:`eri3d.dataset.sample.draw_camera`, ``draw_lights``).

The fit is :meth:`eri3d.faces.driver.DriverCalibration.fit` (per blendshape ridge on [the
scores, 1], mirror-shared), its ridge chosen by leave-one-identity-out cross-validation on
the training identities (the L1 weight error over the 52 names, summed). The script also
reports the leave-one-identity-out weight error of raw scores and of the calibration for
every identity (fit on the other six), by expression kind.

Run: ``python scripts/build/fit_driver_calibration.py`` (renders, ~6 min on 2 cores) writes
``tests/data/driver_calibration_samples.json.gz`` (the scores and true weights) and
``assets/driver_calibration.json``; ``--from-samples`` refits from the stored samples
without rendering (the same JSON: the fit is deterministic).
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.faces.driver import DriverCalibration, mirror_name  # noqa: E402
from eri3d.faces.model import load_face_model  # noqa: E402
from eri3d.faces.presets import EXPRESSIONS, IDENTITIES  # noqa: E402

FIT_VERSION = 1
"""Bump when the sampling or the fit changes (recorded in the JSON)."""

SEED = 20261214
SAMPLES = ROOT / "tests" / "data" / "driver_calibration_samples.json.gz"
OUT = ROOT / "assets" / "driver_calibration.json"
RIDGES = (0.0001, 0.0003, 0.001, 0.003, 0.01, 0.03, 0.1)
KINDS = {"neutral": 0.08, "preset": 0.37, "mixture": 0.25, "random": 0.30}
PRESETS = [e for e in EXPRESSIONS if e != "neutral"]
SCORE_DIGITS = 4


def draw_weights(kind: str, rng: np.random.Generator) -> tuple[str, dict[str, float]]:
    from eri3d.dataset.config import default_config
    from eri3d.dataset.sample import draw_expression, random_blendshapes

    cfg = default_config()["expression"]
    if kind == "neutral":
        return "neutral", {}
    if kind == "preset":
        e = draw_expression({**cfg, "presets": PRESETS, "random_probability": 0.0, "intensity": [0.3, 1.0]}, rng)
        return e["label"], e["weights"]
    if kind == "mixture":
        p, q = (PRESETS[int(i)] for i in rng.choice(len(PRESETS), size=2, replace=False))
        a, b = rng.uniform(0.3, 1.0, size=2)
        w: dict[str, float] = {}
        for preset, s in ((p, a), (q, b)):
            for k, v in EXPRESSIONS[preset].items():
                w[k] = min(1.0, w.get(k, 0.0) + float(s) * v)
        return f"{p}+{q}", dict(sorted(w.items()))
    symmetric = bool(rng.random() < 0.5)
    cfg = {**cfg, "random_blendshapes": [1, 3], "random_weight": [0.2, 1.0], "random_symmetric": symmetric}
    return "random", dict(sorted(random_blendshapes(cfg, rng).items()))


def draw_scene(size: int, rng: np.random.Generator):
    from eri3d.dataset.config import default_config
    from eri3d.dataset.sample import draw_camera, draw_lights, scene_of
    from eri3d.render.scene import default_scene

    if rng.random() < 0.5:
        return default_scene(size), {"scene": "default"}
    cfg = default_config()
    camera = draw_camera(cfg["camera"], size, rng)
    lights = draw_lights({**cfg["lights"], "point_probability": 0.0}, camera, rng)
    info = {"scene": "drawn", "yaw_deg": round(camera["yaw_deg"], 3), "pitch_deg": round(camera["pitch_deg"], 3),
            "lights": len(lights["lights"])}  # fmt: skip
    return scene_of({"camera": camera, "lights": lights}, "lights"), info


def collect(size: int, per_identity: int, seed: int) -> list[dict]:
    """Render, detect and record ``per_identity`` expressions (and their mirror images) of
    every built-in identity; each identity's draws come from ``default_rng([seed, i])``."""
    from eri3d.faces.albedo import skin_albedo
    from eri3d.io.detect import FaceLandmarker
    from eri3d.render.renderer import shared_renderer

    model = load_face_model()
    names = model.blendshape_names
    renderer = shared_renderer(size, size)
    kinds, probs = list(KINDS), np.array(list(KINDS.values()))
    records = []
    with FaceLandmarker() as landmarker:
        for i, identity in enumerate(IDENTITIES):
            rng = np.random.default_rng([seed, i])
            albedo = skin_albedo(model.identity_tone(identity), size=1024, model=model)
            for k in range(per_identity):
                kind = kinds[int(rng.choice(len(kinds), p=probs / probs.sum()))]
                label, weights = draw_weights(kind, rng)
                scene, info = draw_scene(size, rng)
                photo = scene.render(renderer, model.mesh(identity, weights, subdivisions=2, albedo=albedo)).linear
                for mirrored, image in ((False, photo), (True, np.ascontiguousarray(photo[:, ::-1]))):
                    found = landmarker.detect(image)
                    if found is None:
                        print(f"no face on {identity} #{k} {label} mirrored={mirrored}", file=sys.stderr)
                        continue
                    s = found.blendshapes
                    w = {mirror_name(n): v for n, v in weights.items()} if mirrored else weights
                    records.append({
                        "identity": identity, "index": k, "kind": kind, "label": label, "mirrored": mirrored,
                        **info, "weights": {n: round(float(v), 6) for n, v in sorted(w.items())},
                        "scores": [round(float(s.get(n, 0.0)), SCORE_DIGITS) for n in names],
                    })  # fmt: skip
            print(f"{identity}: {sum(r['identity'] == identity for r in records)} detections", flush=True)
    return records


def write_samples(path: Path, records: list[dict], meta: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {**meta, "score_names": list(load_face_model().blendshape_names), "samples": records}
    data = (json.dumps(doc, separators=(",", ":")) + "\n").encode()
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as f:  # no name, mtime 0: the same bytes from the same samples
        with gzip.GzipFile(filename="", fileobj=f, mode="wb", mtime=0) as gz:
            gz.write(data)
    tmp.replace(path)


def read_samples(path: Path) -> dict:
    with gzip.open(path, "rt") as f:
        return json.load(f)


def scores_of(record: dict, score_names) -> dict[str, float]:
    return dict(zip(score_names, record["scores"]))


def fit(records: list[dict], score_names, ridge: float, meta: dict | None = None) -> DriverCalibration:
    return DriverCalibration.fit(
        [scores_of(r, score_names) for r in records], [r["weights"] for r in records], score_names,
        ridge=ridge, meta=meta,
    )  # fmt: skip


def weight_error(w_hat: dict, w: dict, names) -> float:
    """L1 over ``names`` of two weight dicts (missing = 0)."""
    return float(sum(abs(w_hat.get(n, 0.0) - w.get(n, 0.0)) for n in names))


def cv_error(records: list[dict], score_names, ridge: float) -> float:
    """Mean L1 weight error, leave-one-identity-out over the identities of ``records``."""
    errors = []
    for held in sorted({r["identity"] for r in records}):
        cal = fit([r for r in records if r["identity"] != held], score_names, ridge)
        test = [r for r in records if r["identity"] == held]
        x = np.array([r["scores"] + [1.0] for r in test])  # the calibration's inputs are score_names
        y = np.array([[r["weights"].get(n, 0.0) for n in cal.outputs] for r in test])
        errors += list(np.abs(np.clip(x @ cal.coefficients.T, 0.0, 1.0) - y).sum(axis=1))
    return float(np.mean(errors))


def choose_ridge(records: list[dict], score_names) -> tuple[float, dict]:
    curve = {str(lam): round(cv_error(records, score_names, lam), 6) for lam in RIDGES}
    best = min(RIDGES, key=lambda lam: curve[str(lam)])
    return best, curve


def fit_excluding(samples: dict, held_out: str | None, expression: str | None = None) -> DriverCalibration:
    """The calibration fitted, with its ridge chosen by inner cross-validation, on every
    stored sample whose identity is not ``held_out`` (None: all) and, with ``expression``
    (a preset's name), whose expression does not involve that preset (alone or in a
    mixture)."""
    names = samples["score_names"]
    train = [
        r
        for r in samples["samples"]
        if r["identity"] != held_out and (expression is None or expression not in r["label"].split("+"))
    ]
    ridge, curve = choose_ridge(train, names)
    identities = sorted({r["identity"] for r in train})
    meta = {
        "fit_version": FIT_VERSION,
        "seed": samples["seed"],
        "training": {
            "description": samples["description"],
            "identities": identities,
            **({"without_expression": expression} if expression else {}),
            "samples": len(train),
            "render_size": samples["size"],
            "ridge_cv_mean_l1": curve,
        },
    }
    return fit(train, names, ridge, meta)


def loo_table(samples: dict) -> dict:
    """Per held-out identity and expression kind: mean L1 weight error of the raw scores
    and of the calibration fitted on the other identities."""
    names = samples["score_names"]
    out: dict = {}
    for held in IDENTITIES:
        cal = fit_excluding(samples, held)
        rows = [r for r in samples["samples"] if r["identity"] == held]
        for r in rows:
            s = scores_of(r, names)
            raw = weight_error(s, r["weights"], names)
            calibrated = weight_error(cal.apply(s), r["weights"], names)
            for key in (r["kind"], "all"):
                acc = out.setdefault(held, {}).setdefault(key, {"n": 0, "raw": 0.0, "calibrated": 0.0})
                acc["n"] += 1
                acc["raw"] += raw
                acc["calibrated"] += calibrated
        print(f"held out {held}: ridge {cal.meta['ridge']}, " + ", ".join(
            f"{k} {v['raw'] / v['n']:.2f}->{v['calibrated'] / v['n']:.2f}" for k, v in out[held].items()
        ), flush=True)  # fmt: skip
    for per in out.values():
        for acc in per.values():
            acc["raw"] = round(acc["raw"] / acc["n"], 4)
            acc["calibrated"] = round(acc["calibrated"] / acc["n"], 4)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=320, help="render size (px)")
    ap.add_argument("--per-identity", type=int, default=80)
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--samples", type=Path, default=SAMPLES, help="where the scores + true weights are stored")
    ap.add_argument("--from-samples", action="store_true", help="refit from --samples, no rendering")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--no-loo", action="store_true", help="skip the leave-one-identity-out report")
    args = ap.parse_args(argv)
    if args.from_samples:
        samples = read_samples(args.samples)
    else:
        records = collect(args.size, args.per_identity, args.seed)
        description = (
            f"renders ({args.size} px, wrinkles on) of the {len(IDENTITIES)} built-in identities x {args.per_identity} "
            "expressions (neutral 8%, a preset at intensity 0.3-1 37%, two presets summed 25%, 1-3 single or "
            "Left/Right-paired blendshapes at 0.2-1 30%), half under the demo's scene, half under a drawn camera "
            "(yaw +-20, pitch +-10 deg) and 1-3 lights; each also flipped left-right (weights mirrored); scores by "
            "MediaPipe FaceLandmarker"
        )
        meta = {"seed": args.seed, "size": args.size, "per_identity": args.per_identity, "description": description,
                "fit_version": FIT_VERSION}  # fmt: skip
        write_samples(args.samples, records, meta)
        samples = read_samples(args.samples)  # fit on exactly what is stored (scores rounded)
    cal = fit_excluding(samples, None)
    doc = cal.to_dict()
    if not args.no_loo:
        doc["leave_one_identity_out_l1"] = loo_table(samples)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.out} (ridge {cal.meta['ridge']}, {len(samples['samples'])} samples)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
