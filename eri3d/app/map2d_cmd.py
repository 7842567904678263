"""``eri3d map2d``: the paper's Steps 1-5 on three images (A, A', B), with their feature
points given or detected.

Registered on the command line by :mod:`eri3d.app.cli`. Writes into the output folder the
files of :data:`eri3d.app.results.MAPPING_FILES` (:func:`eri3d.app.results.stage_mapping`)
and ``<role>_points.json`` for each point set it detected.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path

import typer

from ..core.filtering import FilterSettings
from ..core.points import check_matching, check_points
from ..errors import InputError
from ..image.mapping import MAPPING_BYTES_PER_PIXEL, hull_mask, map_expression, mapping_memory
from ..io.images import available_memory, check_pixel_count, image_shape, read_image
from ..io.outputs import OutputFolder
from ..io.pointfiles import load_points
from .commands import RatioMode, detail, guarded, say, warn
from .results import stage_mapping


def _load_points(path: Path, shape, image_path: Path):
    points = load_points(path)
    check_points(points, shape, name=f"{path} (points of {image_path.name})")
    return points


def _check_sizes(paths, max_pixels: int | None) -> None:
    """Refuse, from the files' headers alone, inputs larger than ``--max-pixels`` or (when it
    is not given) inputs whose mapping would not fit in the available memory."""
    shapes = {p: image_shape(p) for p in paths}
    if max_pixels is not None:
        for p, shape in shapes.items():
            check_pixel_count(p, shape, max_pixels, option="--max-pixels")
        return
    available = available_memory()
    if available is None:
        return
    need = mapping_memory(*shapes.values())
    if need > available:
        p, (h, w) = max(shapes.items(), key=lambda item: item[1][0] * item[1][1])
        raise InputError(
            f"{p}: {w}x{h} image ({h * w / 1e6:.1f} megapixels) needs about {need / 1e9:.1f} GB for the 2D "
            f"mapping ({MAPPING_BYTES_PER_PIXEL} bytes per pixel) but {available / 1e9:.1f} GB of memory is "
            f"available; downscale the images, or pass --max-pixels {h * w} to try anyway"
        )


def _warn_if_folded(result) -> None:
    if result.flipped_triangles:
        warn(
            f"{result.flipped_triangles} triangles of the warp onto B_g are mirrored: the "
            "points of A, A' and B do not correspond (a point set mirrored left-right, or points swapped?); "
            "B_prime.png is wrong there"
        )


class MotionMode(str, Enum):
    auto = "auto"
    similarity = "similarity"
    raw = "raw"


_DETECTED_HELP = (
    "; default: the 68 iBUG points detected automatically (MediaPipe, offline; needs pip install 'eri3d[landmarks]')"
)


def _points_of(roles, images: dict, given: dict, *, detect: bool):
    """Step 1's feature points of A, A' and B: the given files' (``given``, by role), the
    others detected (68 iBUG points, one model load for all images). Returns (the three
    point arrays, their labels for messages, the detected (role, points))."""
    points, labels, detected = [], [], []
    if detect:  # after the given files were checked: loading the model takes seconds
        from ..io.detect import FaceLandmarker

        landmarker = FaceLandmarker()  # closed explicitly below
    try:
        for role, image, pts, option in roles:
            if pts is not None:
                points.append(given[role])
                labels.append(str(pts))
                continue
            found = landmarker.detect(images[image], name=str(image))
            if found is None:
                raise InputError(
                    f"{image}: the landmark detector found no face; mark the points by hand and pass {option} FILE"
                )
            label = f"points detected on {image}"
            check_points(found.points, images[image].shape, name=label)
            points.append(found.points)
            labels.append(label)
            detected.append((role, found.points))
    finally:
        if detect:
            landmarker.close()
    return points, labels, detected


@guarded
def map2d(
    a: Path = typer.Argument(..., help="A: neutral face of person A (PNG, sRGB)."),
    a_prime: Path = typer.Argument(..., help="A': the same person with the expression."),
    b: Path = typer.Argument(..., help="B: neutral face of person B."),
    points_a: Path | None = typer.Option(
        None, "--points-a", show_default=False, help="Feature points of A (.json or .pts)" + _DETECTED_HELP + "."
    ),
    points_a_prime: Path | None = typer.Option(
        None, "--points-a-prime", show_default=False, help="Feature points of A'" + _DETECTED_HELP + "."
    ),
    points_b: Path | None = typer.Option(
        None, "--points-b", show_default=False, help="Feature points of B" + _DETECTED_HELP + "."
    ),
    out: Path = typer.Option(..., "--out", help="Output folder (created if missing)."),
    motion: MotionMode = typer.Option(
        MotionMode.auto,
        "--motion",
        help="Step 2's point motion A' - A on B: raw: as it is, in pixels (the paper); similarity: scaled and "
        "rotated to B's face by the least-squares similarity transform of A's points onto B's (for faces of "
        "different sizes). auto: similarity when any points were detected (photos), raw when all three point "
        "files are given.",
    ),
    mode: RatioMode = typer.Option(
        RatioMode.luma,
        "--mode",
        help="luma: the paper's Y ratio applied to R, G, B alike (B's colours kept); yuv: Y ratio "
        "with U, V kept (the literal reading, shifts hue in creases); rgb: one ratio per channel; "
        "single: one ratio of the channel sums.",
    ),
    match_histograms: bool = typer.Option(False, "--match-histograms", help="Match A, A' to B on the face first."),
    no_filter: bool = typer.Option(False, "--no-filter", help="Skip Section 4's adaptive filter."),
    whole_image: bool = typer.Option(
        False,
        "--whole-image",
        help="Keep the ratio outside the face too (default: only inside the hull of "
        "the points, so background and hair keep B_g's pixels).",
    ),
    max_pixels: int | None = typer.Option(
        None,
        "--max-pixels",
        metavar="N",
        show_default=False,
        help="Refuse images with more pixels than this (default: automatic, whatever fits in the available memory).",
    ),
) -> None:
    """Map A's expression onto B (paper Steps 1-5). Writes B_g.png, B_prime.png, ERI.png,
    weight.png, B_g_points.json and overview.png (them all in one titled figure) into OUT,
    and A_points.json, A_prime_points.json, B_points.json for the points it detected; never
    overwrites an input.

    Without --points-a/--points-a-prime/--points-b the 68 iBUG points are detected on
    that image (the eri3d[landmarks] extra), and --motion auto scales the expression's
    motion to B's face (see eri3d.image.mapping.motion_transform)."""
    if max_pixels is not None and max_pixels < 1:
        raise InputError(f"--max-pixels: {max_pixels}; expected a positive number of pixels")
    inputs = tuple(p for p in (a, a_prime, b, points_a, points_a_prime, points_b) if p is not None)
    folder = OutputFolder(out, protect=inputs)
    try:
        from ..io.pointfiles import encode_points
        from .results import MAPPING_FILES

        roles = (("A", a, points_a, "--points-a"), ("A_prime", a_prime, points_a_prime, "--points-a-prime"))
        roles += (("B", b, points_b, "--points-b"),)
        detect_names = [f"{role}_points.json" for role, _, pts, _ in roles if pts is None]
        folder.check_names(MAPPING_FILES + tuple(detect_names))
        _check_sizes((a, a_prime, b), max_pixels)
        images = {p: read_image(p) for p in (a, a_prime, b)}
        detail("read " + ", ".join(f"{p} ({im.shape[1]}x{im.shape[0]})" for p, im in images.items()))
        given = {role: _load_points(pts, images[image].shape, image) for role, image, pts, _ in roles if pts}
        points, labels, detected = _points_of(roles, images, given, detect=bool(detect_names))
        pa, pap, pb = points
        check_matching(*zip(labels, points))
        if motion is MotionMode.auto:
            motion = MotionMode.similarity if detected else MotionMode.raw
        masks = None if whole_image else (hull_mask(pa, images[a].shape), hull_mask(pap, images[a_prime].shape))
        result = map_expression(
            images[a],
            images[a_prime],
            images[b],
            pa,
            pap,
            pb,
            mode=mode.value,
            histogram_matching="face" if match_histograms else None,
            filtering=None if no_filter else FilterSettings(),
            face_masks=masks,
            motion=motion.value,
        )
        detail(f"mapped with mode {mode.value}; {result.flipped_triangles} mirrored warp triangles")
        _warn_if_folded(result)
        stage_mapping(result, folder, images[b])
        for role, found in detected:
            folder.write_text(f"{role}_points.json", encode_points(found))
        if motion is MotionMode.similarity:
            import math

            m = result.motion_matrix  # s R: its first column is s (cos t, sin t)
            scale, angle = math.hypot(m[0, 0], m[1, 0]), math.degrees(math.atan2(m[1, 0], m[0, 0]))
            typer.echo(f"motion A' - A scaled by {scale:.3f} and rotated by {angle:+.1f} deg to B's face (--motion)")
    except BaseException:
        folder.abort()
        raise
    written = folder.commit()
    say("wrote " + ", ".join(str(p) for p in written))
