"""``eri3d track VIDEO --out track.csv``: a video's facial expression as a Live Link Face
style blendshape track, which ``eri3d animate TRACK.csv`` (:mod:`eri3d.app.animate_cmd`)
plays back with the wrinkle maps.

Registered on the command line by :mod:`eri3d.app.cli`. Needs the ``eri3d[landmarks]``
extra (MediaPipe's FaceLandmarker, :mod:`eri3d.io.detect`).

Input
-----
``VIDEO`` is a video file that ffmpeg reads (imageio-ffmpeg; its frame rate from the
file), a folder of images (``.png``, ``.jpg``, ``.jpeg``, ``.tif``, ``.tiff``, ``.bmp``,
``.webp``), or a glob pattern of images (quoted, e.g. ``'shots/f*.png'``); images are
taken in natural name order (``f2`` before ``f10``) at ``--fps``. Frames are decoded as
8-bit sRGB and handed to the detector as such (through the package's linear float).

Tracking
--------
One :class:`~eri3d.io.detect.FaceLandmarker` in MediaPipe's VIDEO mode sees the frames in
order, frame ``k`` at ``round(1000 k / fps)`` ms, and tracks the face between them. Each
frame's 52 blendshape scores become the model's weights with ``--driver``
(:func:`eri3d.faces.driver.weights_from_scores`): ``calibrated`` (default, the shipped
calibration or ``--calibration FILE``) or ``raw`` (the scores as weights). The
``neutral`` driver of ``animate --from-photo`` needs a neutral photo and is not offered.
A frame where no face is found keeps the weights of the last frame with one (frames
before the first face get the first face's); the count and the frame numbers are
reported. No face in any frame is an error. No temporal smoothing is applied.

Output
------
A CSV written atomically (never over the input): ``Timecode`` as Live Link Face writes it,
``HH:MM:SS:FF.fff`` (``FF`` the frame within the second at the frame rate, ``.fff`` the
sub-frame fraction, 0 at an integer frame rate), ``BlendShapeCount`` (52), then the model's 52 blendshapes
capitalised as Live Link Face does (``EyeBlinkLeft``), weights in [0, 1] to 6 decimals;
one row per input frame.
"""

from __future__ import annotations

import glob as globlib
import math
import re
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import typer

from ..core.color import srgb_to_linear
from ..errors import InputError
from ..faces.driver import DEFAULT_DRIVER, load_driver_calibration, weights_from_scores
from ..faces.model import load_face_model
from ..io.images import check_writable, read_image, write_text
from .commands import guarded, say, warn
from .from_photo import MAX_PHOTO_PIXELS
from .progress import Progress

TRACK_DRIVERS = ("raw", "calibrated")
"""The drivers of ``eri3d track`` (those that need no neutral photo)."""

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")
_GLOB = re.compile(r"[*?\[]")


def _why(exc: Exception) -> str:
    """The first line of a decoder's message, shortened."""
    line = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    return line if len(line) <= 160 else line[:157] + "..."


def _natural(path: Path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path.name)]


def image_sequence(source: str) -> list[Path] | None:
    """The images of a folder or glob pattern ``source`` in natural name order, or ``None``
    when ``source`` is neither (a video file). InputError when the folder or pattern holds
    no images."""
    path = Path(source)
    if path.is_dir():
        files = [p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES]
        where = f"{path}: a folder with no images"
    elif not path.exists() and _GLOB.search(source):
        files = [Path(p) for p in globlib.glob(source) if Path(p).suffix.lower() in IMAGE_SUFFIXES]
        where = f"{source}: the pattern matches no images"
    else:
        return None
    if not files:
        raise InputError(f"VIDEO: {where}; expected {', '.join(IMAGE_SUFFIXES)} files")
    return sorted(files, key=_natural)


def read_frames(source: str, fps: float | None) -> tuple[float, Iterator[np.ndarray]]:
    """``(fps, frames)`` of a video file, image folder or glob.

    Frames are (H, W, 3) float32 linear light, decoded one at a time. ``fps`` overrides a
    video's own rate and is the rate of an image sequence (default 30).
    """
    images = image_sequence(source)
    if images is not None:
        rate = 30.0 if fps is None else fps
        return rate, (read_image(p, max_pixels=MAX_PHOTO_PIXELS) for p in images)
    path = Path(source)
    if not path.is_file():
        raise InputError(f"VIDEO: {source}: no such file; expected a video file, a folder of images or a glob pattern")
    import imageio.v2 as iio

    try:
        reader = iio.get_reader(path, "ffmpeg")
        meta = reader.get_meta_data()
    except Exception as exc:  # imageio-ffmpeg raises OSError, RuntimeError, ... for bad files
        raise InputError(f"VIDEO: {path}: not a readable video ({_why(exc)})") from None
    w, h = meta.get("size", (0, 0))
    if w * h > MAX_PHOTO_PIXELS:
        reader.close()
        raise InputError(f"VIDEO: {path}: {w}x{h} frames; expected at most {MAX_PHOTO_PIXELS} pixels")
    rate = fps if fps is not None else float(meta.get("fps") or 0.0)
    if not (math.isfinite(rate) and rate > 0):
        reader.close()
        raise InputError(f"VIDEO: {path}: no frame rate in the file; give --fps")

    def frames() -> Iterator[np.ndarray]:
        try:
            for k, frame in enumerate(reader):
                arr = np.asarray(frame)
                if arr.ndim != 3 or arr.shape[2] < 3 or arr.dtype != np.uint8:
                    raise InputError(f"VIDEO: {path}: frame {k} has shape {arr.shape} {arr.dtype}; expected 8-bit RGB")
                yield srgb_to_linear(arr[..., :3].astype(np.float32) / 255.0).astype(np.float32)
        except InputError:
            raise
        except Exception as exc:
            raise InputError(f"VIDEO: {path}: cannot decode it ({_why(exc)})") from None
        finally:
            reader.close()

    return rate, frames()


def live_link_name(name: str) -> str:
    """The Live Link Face column of an ARKit name: its first letter capitalised."""
    return name[:1].upper() + name[1:]


def timecode(k: int, fps: float) -> str:
    """Live Link Face's ``HH:MM:SS:FF.fff`` of frame ``k`` at ``fps`` frames per second:
    frames counted at the nominal rate ``round(fps)``, ``.fff`` the sub-frame fraction."""
    nominal = max(1, round(fps))
    milli = round(k * nominal * 1000 / fps)  # thousandths of a nominal frame since 0
    s, rem = divmod(milli, nominal * 1000)
    ff, frac = divmod(rem, 1000)
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}:{ff:02d}.{frac:03d}"


def track_csv(names, times: list[str], frames: list[dict]) -> str:
    """The CSV text: header ``Timecode,BlendShapeCount,<52 names>``, one row per frame."""
    lines = [",".join(["Timecode", "BlendShapeCount", *map(live_link_name, names)])]
    for tc, w in zip(times, frames):
        lines.append(",".join([tc, str(len(names)), *(f"{w.get(n, 0.0):.6f}" for n in names)]))
    return "\n".join(lines) + "\n"


def track_video(
    source: str,
    out: Path,
    *,
    driver: str = DEFAULT_DRIVER,
    calibration: Path | None = None,
    fps: float | None = None,
    min_confidence: float = 0.5,
) -> dict:
    """Track ``source`` and write the CSV ``out`` (module docstring); returns a summary
    ``{"frames", "faces", "held": [frame numbers without a face], "fps", "track_fps",
    "driver", "weights": [per-frame dicts], "scores": [per-frame dicts or None]}``."""
    from ..io.detect import FaceLandmarker

    if driver not in TRACK_DRIVERS:
        raise InputError(f"--driver: {driver!r}; expected one of {', '.join(TRACK_DRIVERS)}")
    if calibration is not None and driver != "calibrated":
        raise InputError(f"--calibration: only with --driver calibrated (not {driver})")
    if fps is not None and not (math.isfinite(fps) and 0 < fps <= 1000):
        raise InputError(f"--fps: {fps}; expected a frame rate in (0, 1000]")
    out = Path(out)
    if out.is_dir():
        raise InputError(f"--out: {out}: is a folder; expected a CSV file name, e.g. track.csv")
    check_writable(out, "--out")  # before minutes of tracking
    model = load_face_model()
    names = model.blendshape_names
    cal = load_driver_calibration(calibration, names=names) if driver == "calibrated" else None
    images = image_sequence(source)
    inputs = images if images is not None else [Path(source)]
    if any(out.resolve() == p.resolve() for p in inputs):
        raise InputError(f"--out: {out}: is the input; choose another output file")
    rate, frames = read_frames(source, fps)
    scores: list[dict | None] = []
    with FaceLandmarker(video=True, min_confidence=min_confidence) as landmarker, Progress("track") as progress:
        t0 = time.perf_counter()  # decoding and tracking, not loading the model
        for k, image in enumerate(frames):
            found = landmarker.detect_frame(image, round(1000 * k / rate), name=f"VIDEO {source} frame {k}")
            scores.append(None if found is None else found.blendshapes)
            progress.advance(f"tracking {Path(source).name}: frame {k + 1}")
    seconds = time.perf_counter() - t0
    if not scores:
        raise InputError(f"VIDEO: {source}: no frames")
    held = [k for k, s in enumerate(scores) if s is None]
    if len(held) == len(scores):
        raise InputError(
            f"VIDEO: {source}: no face detected in any of its {len(scores)} frames; expected one face, roughly "
            "frontal and at least ~100 px across"
        )
    weights: list[dict] = []
    last = weights_from_scores(next(s for s in scores if s is not None), names, calibration=cal)
    for s in scores:
        if s is not None:
            last = weights_from_scores(s, names, calibration=cal)
        weights.append(last)
    times = [timecode(k, rate) for k in range(len(weights))]
    write_text(out, track_csv(names, times, weights), protect=inputs)
    return {
        "source": str(source),
        "out": str(out),
        "frames": len(scores),
        "faces": len(scores) - len(held),
        "held": held,
        "fps": rate,
        "track_fps": len(scores) / seconds if seconds > 0 else float("inf"),
        "driver": driver,
        "weights": weights,
        "scores": scores,
    }


@guarded
def track(
    video: str = typer.Argument(
        ..., help="A video file (ffmpeg), a folder of images, or a quoted glob pattern of images ('f*.png')."
    ),
    out: Path = typer.Option(Path("track.csv"), "--out", "-o", help="The track CSV to write (Live Link Face style)."),
    driver: str = typer.Option(
        DEFAULT_DRIVER, "--driver", help=f"How scores become weights: {', '.join(TRACK_DRIVERS)}."
    ),
    calibration: Path = typer.Option(
        None, "--calibration", help="With --driver calibrated: a calibration JSON (default: the shipped one)."
    ),
    fps: float = typer.Option(
        None, "--fps", help="Frame rate of the timecodes (default: the video's own; 30 for images)."
    ),
    min_confidence: float = typer.Option(0.5, "--min-confidence", help="Face detection confidence in (0, 1]."),
) -> None:
    """Track the face in a video (or image sequence) with MediaPipe and write its blendshape
    weights per frame as a Live Link Face style CSV, for ``eri3d animate TRACK.csv``."""
    if not (0.0 < min_confidence <= 1.0):
        raise InputError(f"--min-confidence: {min_confidence}; expected a number in (0, 1]")
    doc = track_video(video, out, driver=driver, calibration=calibration, fps=fps, min_confidence=min_confidence)
    held = doc["held"]
    if held:
        shown = ", ".join(map(str, held[:10])) + (" ..." if len(held) > 10 else "")
        warn(f"track: no face in frames {shown}; their weights are held from the last frame with one")
    say(
        f"eri3d track: {doc['frames']} frames at {doc['fps']:g} fps, a face in {doc['faces']} "
        f"({len(held)} held), driver {driver}; {doc['track_fps']:.1f} frames/s; wrote {Path(out).resolve()}"
    )
