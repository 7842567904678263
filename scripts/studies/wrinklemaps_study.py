"""The measurements of issue 14's closing note, written to scripts/studies/wrinklemaps_study.md:

1. composition error: shading PSNR (dB) per wrinkle region against the ground truth (the
   wrinkled mesh of the combined weights) for singles, pairs and full-face presets:
   geometry only, product ``R_i^{w_i}``, saturating ``R_i^{min(1, g_i w_i)}``, and each
   with the worst pair's correction map;
2. where the product breaks down: every pair of blendshapes that drive one wrinkle
   family, at (1, 1), ranked by the product's error;
3. ERI vs tangent-space normal map under the baking rig and under a different rig.

Run: ``python scripts/studies/wrinklemaps_study.py [--size 512] [--subdivisions 2] [--identity diego]``.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from eri3d.faces.model import load_face_model  # noqa: E402
from eri3d.faces.presets import EXPRESSIONS  # noqa: E402
from eri3d.faces.wrinkles import WRINKLES  # noqa: E402
from eri3d.texture import wrinklemaps as wm  # noqa: E402

SINGLES = [
    {"browInnerUp": 0.5},
    {"browDownLeft": 0.5},
    {"noseSneerLeft": 0.3},
    {"mouthSmileLeft": 0.6},
    {"cheekSquintLeft": 0.6},
    {"eyeSquintLeft": 0.35},
    {"mouthFrownLeft": 0.5},
    {"mouthShrugLower": 0.4},
]
PAIRS = [
    {"mouthSmileLeft": 0.7, "cheekSquintLeft": 0.7},
    {"browInnerUp": 0.7, "browDownLeft": 0.7},
    {"browInnerUp": 0.7, "browOuterUpLeft": 0.7},
    {"eyeSquintLeft": 0.5, "cheekSquintLeft": 0.5},
]
PRESETS = ["smile", "frown", "sad", "frown_on_smile", "raised_eyebrows", "thinking"]


def label(w):
    return ", ".join(f"{k} {v:g}" for k, v in w.items())


def candidate_pairs(names):
    """Pairs of creasing blendshapes that drive one wrinkle (same family and side)."""
    out = set()
    for w in WRINKLES:
        keys = set()
        for k in w.drivers:
            keys |= set(k) if isinstance(k, tuple) else {k}
        keys &= set(names)
        out |= {tuple(sorted(p)) for p in itertools.combinations(keys, 2)}
    return sorted(out)


def fmt(x):
    return "inf" if x == float("inf") else f"{x:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--subdivisions", type=int, default=2)
    ap.add_argument("--identity", default="diego")
    args = ap.parse_args()
    model = load_face_model()
    t = time.perf_counter()
    maps = wm.bake_wrinkle_maps(model, args.identity, size=args.size, subdivisions=args.subdivisions, normal_maps=True)
    bake_s = time.perf_counter() - t
    lines = [
        "# Wrinkle maps (issue 14): measured",
        "",
        f"`python scripts/studies/wrinklemaps_study.py --size {args.size} --subdivisions {args.subdivisions} "
        f"--identity {args.identity}`; {len(maps.names)} creasing blendshapes baked in {bake_s:.0f} s. "
        "Shading PSNR in dB (linear Lambert shading / 3 under the canonical rig, data range 1) over the "
        "texels of each driven wrinkle family, against the wrinkled mesh of the same weights.",
        "",
    ]
    # 2. the worst pair first (its correction enters table 1)
    ranked = []
    for a, b in candidate_pairs(maps.names):
        e = wm.composition_error(model, maps, {a: 1.0, b: 1.0}, modes=("product",), pairs=False)["all"]
        ranked.append((e["product"], e["geometry"], a, b))
    ranked.sort()
    worst = ranked[0][2:]
    wm.add_pair_correction(model, maps, *worst)
    # 1. composition table
    lines += [
        "## Composition error",
        "",
        f"Pair correction: the worst pair, {worst[0]} + {worst[1]} (section 2).",
        "",
        "| weights | region | geometry | product | saturating | product+pair | saturating+pair |",
        "|---|---|---|---|---|---|---|",
    ]
    cases = [(label(w), w) for w in SINGLES + PAIRS] + [(p, EXPRESSIONS[p]) for p in PRESETS]
    cases.append((label(dict.fromkeys(worst, 0.6)), dict.fromkeys(worst, 0.6)))
    for name, w in cases:
        err = wm.composition_error(model, maps, w)
        for region, row in err.items():
            cells = [row["geometry"], row["product"], row["saturating"]]
            cells += [row.get("product+pairs", float("nan")), row.get("saturating+pairs", float("nan"))]
            lines.append(
                f"| {name if region == 'all' or len(err) == 1 else ''} | {region} | "
                + " | ".join(fmt(c) for c in cells)
                + " |"
            )
        print(name, "done", flush=True)
    lines += [
        "",
        "## Where the product breaks down: pairs driving one wrinkle, both at weight 1",
        "",
        "| pair | geometry | product |",
        "|---|---|---|",
    ]
    lines += [f"| {a} + {b} | {fmt(g)} | {fmt(p)} |" for p, g, a, b in ranked]
    # 3. relighting
    lines += [
        "",
        "## ERI vs tangent-space normal map, single blendshape at weight 1",
        "",
        "Region: texels whose normal the wrinkles move (dilated 2). New rig: "
        "raking light from the subject's right + light from below (`RELIGHT_RIG`).",
        "",
        "| blendshape | geometry (bake rig) | ERI (bake rig) | normal map (bake rig) "
        "| geometry (new rig) | ERI (new rig) | normal map (new rig) |",
        "|---|---|---|---|---|---|---|",
    ]
    for b in [
        "browInnerUp",
        "browDownLeft",
        "noseSneerLeft",
        "mouthSmileLeft",
        "cheekSquintLeft",
        "eyeSquintLeft",
        "mouthFrownLeft",
        "mouthShrugLower",
    ]:
        r = wm.relight_comparison(model, b, identity=args.identity, size=args.size, subdivisions=args.subdivisions)
        keys = [
            "psnr_geometry_bake",
            "psnr_eri_bake",
            "psnr_normal_map_bake",
            "psnr_geometry",
            "psnr_eri",
            "psnr_normal_map",
        ]
        lines.append(f"| {b} | " + " | ".join(fmt(r[k]) for k in keys) + " |")
        print(b, "relit", flush=True)
    lines += [
        "",
        "## Composed ERIs vs composed normal maps (delta blend), at the presets' weights, product",
        "",
        "PSNR over the union of the driven wrinkle regions.",
        "",
        "| expression | geometry (bake rig) | ERI (bake rig) | normal maps (bake rig) "
        "| geometry (new rig) | ERI (new rig) | normal maps (new rig) |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in PRESETS:
        a = wm.relit_composition_error(model, maps, EXPRESSIONS[p], (wm.CANONICAL_RIG, wm.CANONICAL_AMBIENT))
        b = wm.relit_composition_error(model, maps, EXPRESSIONS[p])
        cells = [a["geometry"], a["eri"], a["normal_map"], b["geometry"], b["eri"], b["normal_map"]]
        lines.append(f"| {p} | " + " | ".join(fmt(c) for c in cells) + " |")
    out = ROOT / "scripts" / "studies" / "wrinklemaps_study.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
