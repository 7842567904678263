"""Write assets/examples/sample_track.csv: a 2 s ARKit blendshape track at 12 fps in the
layout Live Link Face exports (Timecode, BlendShapeCount, the 52 names capitalised, head
rotations), going neutral -> smile -> frown with smoothstep transitions.

    python scripts/build/make_sample_track.py
"""

from pathlib import Path

from eri3d.faces.model import load_face_model
from eri3d.faces.presets import EXPRESSIONS

FPS, FRAMES = 12, 24
KEYS = ((0, "neutral"), (8, "smile"), (18, "frown"), (23, "frown"))


def weights_at(frame: int) -> dict:
    for (f0, e0), (f1, e1) in zip(KEYS, KEYS[1:]):
        if f0 <= frame <= f1:
            t = (frame - f0) / (f1 - f0)
            t = t * t * (3 - 2 * t)
            a, b = EXPRESSIONS[e0], EXPRESSIONS[e1]
            return {k: (1 - t) * a.get(k, 0.0) + t * b.get(k, 0.0) for k in set(a) | set(b)}
    raise ValueError(frame)


def main() -> None:
    names = load_face_model().blendshape_names
    header = ["Timecode", "BlendShapeCount", *[n[0].upper() + n[1:] for n in names], "HeadYaw", "HeadPitch", "HeadRoll"]
    lines = [",".join(header)]
    for f in range(FRAMES):
        w = weights_at(f)
        tc = f"00:00:{f // FPS:02d}:{f % FPS:02d}.000"
        lines.append(",".join([tc, str(len(names)), *[f"{w.get(n, 0.0):.6f}" for n in names], "0", "0", "0"]))
    out = Path(__file__).resolve().parents[2] / "assets" / "examples" / "sample_track.csv"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out} ({FRAMES} frames at {FPS} fps)")


if __name__ == "__main__":
    main()
