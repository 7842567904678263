"""Property-based fuzzing of the public API and the command line (issue 13, item 6).

Every example must end in one of two ways: a valid result (right shape and dtype, every
value finite) or the project's own :class:`~eri3d.errors.InputError` whose message names
the argument or file. Any other exception, or a NaN/Inf in an output, fails the test.

Inputs: random shapes and dtypes (int, bool, complex, object, float16/32/64), NaN/Inf,
negative and huge values, empty and huge shapes (huge arrays are zero-cost broadcast
views: they must be refused before anything is allocated), mismatched and degenerate
point sets (collinear, duplicate, mirrored), random and truncated image files, point
files, mesh files, lights files, and garbage command-line arguments.

Mesh files: ``tests/test_meshfiles.py`` already fuzzes :func:`read_mesh` with random
bytes, truncations, byte changes and OBJ-shaped text (``test_random_*_never_crash_the_reader``);
here only what it does not cover: glTF JSON, ASCII PLY headers and MTL/texture references.

Fixed seed (``derandomize=True``) and bounded example counts; the number of examples each
target ran is printed in pytest's terminal summary (``FUZZ_COUNTS``, see conftest.py).
"""

from __future__ import annotations

import functools
import json
import os
import struct
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import eri3d
from eri3d.app.cli import app
from eri3d.core.color import match_histograms
from eri3d.core.points import check_matching, check_points
from eri3d.errors import InputError
from eri3d.io.images import encode_png
from eri3d.io.meshfiles import read_mesh
from eri3d.texture.bake import TextureRatio, bake_ratio
from eri3d.texture.gutters import fill_gutters
from eri3d.texture.rasterize import uv_rasterize

FUZZ_COUNTS: dict[str, int] = {}
"""Examples run per target (including hypothesis' shrinking and replays)."""
FUZZ_VALID: dict[str, int] = {}
"""Of those, the examples that gave a valid result (checked by :func:`all_finite`); the
others ended in an InputError (or, for the CLI, exit status 2)."""
_checked = [False]


RANDOM_RUN = bool(os.environ.get("ERI3D_FUZZ_RANDOM"))
"""Set ``ERI3D_FUZZ_RANDOM=1`` (with ``--hypothesis-seed=N``) to draw other examples than
CI's fixed ones: every oracle must hold for any input a strategy can generate."""


def fuzz(n: int):
    return settings(
        max_examples=n,
        derandomize=not RANDOM_RUN,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large],
    )


def counted(target: str):
    def decorate(fn):
        @functools.wraps(fn)
        def run(*args, **kwargs):
            FUZZ_COUNTS[target] = FUZZ_COUNTS.get(target, 0) + 1
            _checked[0] = False
            out = fn(*args, **kwargs)
            FUZZ_VALID[target] = FUZZ_VALID.get(target, 0) + _checked[0]
            return out

        return run

    return decorate


def attempt(fn, *args, names=(), **kwargs):
    """``fn(*args, **kwargs)``, or None when it raises an InputError whose message names one
    of ``names``; any other exception propagates (and fails the test)."""
    try:
        return fn(*args, **kwargs)
    except InputError as exc:
        message = str(exc)
        assert message.strip(), "an InputError without a message"
        assert not names or any(n in message for n in names), f"message names none of {names}: {message}"
        return None


def all_finite(*arrays):
    _checked[0] = True
    for a in arrays:
        a = np.asarray(a)
        assert a.dtype.kind in "fb" or a.dtype.kind in "iu", a.dtype
        assert np.all(np.isfinite(a)), "NaN or Inf in an output"


pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")  # a silent overflow or 0/0 is a finding too


# --- strategies ------------------------------------------------------------------------

DTYPES = (np.float32, np.float64, np.float16, np.int32, np.uint8, np.bool_, np.complex64, object)
SPECIALS = (np.nan, np.inf, -np.inf, -1.0, 0.0, 1e-30, 1e30, 1e300)
MODES = ("luma", "yuv", "rgb", "single")


@st.composite
def arrays(draw, shape=None, dtype=None, *, specials=True, low=0.0):
    """A random array: drawn (or given) shape and dtype, values in [low, 1), sometimes a few
    NaN / Inf / negative / huge values (huge float64 overflow float32)."""
    if shape is None:
        shape = draw(
            st.one_of(
                st.tuples(st.integers(0, 7), st.integers(0, 7)),
                st.tuples(st.integers(1, 7), st.integers(1, 7), st.sampled_from([1, 2, 3, 4])),
                st.sampled_from([(), (5,), (2, 3, 3, 1)]),
            )
        )
    dtype = draw(st.sampled_from(DTYPES)) if dtype is None else dtype
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    base = low + (1 - low) * rng.random(shape)
    if specials and base.size and draw(st.integers(0, 3)) == 0:
        flat = base.reshape(-1)
        for _ in range(draw(st.integers(1, 3))):
            flat[rng.integers(flat.size)] = draw(st.sampled_from(SPECIALS))
    if dtype is object:
        return base.astype(object)
    with np.errstate(all="ignore"):
        out = base.astype(dtype)
    return out + 0.5j if np.dtype(dtype).kind == "c" else out


def good_images(h=(4, 12), w=(4, 12), channels=(None, 3)):
    """Mostly valid linear images: float32, (H, W) or (H, W, 3), values in [0.05, 1)."""

    @st.composite
    def draw_image(draw):
        c = draw(st.sampled_from(channels))
        shape = (draw(st.integers(*h)), draw(st.integers(*w))) + (() if c is None else (c,))
        return draw(arrays(shape, np.float32, specials=False, low=0.05))

    return draw_image()


def huge(shape, value=0.5, dtype=np.float32):
    """A zero-cost view of a huge array (every element the same memory)."""
    return np.broadcast_to(np.asarray(value, dtype), shape)


HUGE_SHAPES = ((200_000, 200_000), (100_000, 300_000, 3))


@st.composite
def point_sets(draw, shape, n=None):
    """Feature points on an image of ``shape``: random, or degenerate on purpose."""
    h, w = max(int(shape[0]), 2), max(int(shape[1]), 2)
    n = draw(st.integers(0, 9)) if n is None else n
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    xy = np.c_[rng.uniform(0, w - 1, n), rng.uniform(0, h - 1, n)]
    how = draw(st.sampled_from(["random"] * 4 + ["collinear", "duplicate", "mirrored", "outside", "nan", "same"]))
    if how == "collinear" and n:
        t = rng.uniform(0, 1, n)
        xy = np.c_[t * (w - 1), t * (h - 1)]
    elif how == "duplicate" and n > 1:
        xy[1] = xy[0]
    elif how == "mirrored":
        xy[:, 0] = w - 1 - xy[:, 0]
    elif how == "outside" and n:
        xy[0] = (w + 5, -3)
    elif how == "nan" and n:
        xy[-1, 1] = np.nan
    elif how == "same" and n:
        xy[:] = xy[0]
    return xy


def corner_points(shape, inset=1.0, jitter=None):
    """A valid 5-point set: the corners inset by ``inset`` px and the centre."""
    h, w = shape[:2]
    xy = np.array([[inset, inset], [w - 1 - inset, inset], [w - 1 - inset, h - 1 - inset], [inset, h - 1 - inset]])
    xy = np.vstack([xy, [(w - 1) / 2, (h - 1) / 2]])
    return xy if jitter is None else np.clip(xy + jitter, 0, [w - 1, h - 1])


# --- the ratio maths (eri3d.core.ratio) --------------------------------------------------


FLOAT32_MAX = float(np.finfo(np.float32).max)


def is_valid_image(x) -> bool:
    """What a valid linear image is, written here independently of eri3d.core.checks (the
    oracle): a real float array, (H, W) or (H, W, 3) with H, W >= 1, every value finite,
    >= 0 and within float32's range."""
    a = np.asarray(x)
    if a.dtype.kind != "f" or not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)) or 0 in a.shape[:2]:
        return False
    with np.errstate(all="ignore"):
        return bool(np.all(np.isfinite(a)) and a.min() >= 0 and np.abs(a).max() <= FLOAT32_MAX)


def bad_images():
    """Images that are wrong in one way: dtype, shape, emptiness, NaN / Inf / negative values,
    float64 values beyond float32's range. Every draw is invalid (:func:`is_valid_image`):
    a random array that happens to be a valid image is drawn again."""

    @st.composite
    def draw_bad(draw):
        how = draw(st.sampled_from(["random", "special", "special", "overflow", "empty", "dtype"]))
        if how == "random":
            return draw(arrays().filter(lambda a: not is_valid_image(a)))
        shape = (draw(st.integers(2, 6)), draw(st.integers(2, 6)), 3)
        if how == "empty":
            return np.zeros(draw(st.sampled_from([(0, 4), (4, 0, 3), (0, 0)])), np.float32)
        if how == "dtype":
            return draw(arrays(shape, draw(st.sampled_from(DTYPES[3:]))))
        img = np.full(shape, 0.5, np.float64 if how == "overflow" else np.float32)
        img[draw(st.integers(0, shape[0] - 1)), draw(st.integers(0, shape[1] - 1))] = (
            draw(st.sampled_from([1e300, 3.5e38, -1e300])) if how == "overflow" else draw(st.sampled_from(SPECIALS[:4]))
        )
        return img

    return draw_bad()


def one_bad(valid: dict, bad: dict):
    """Keyword arguments: the ``valid`` ones, with at most one replaced by a draw from its
    ``bad`` strategy (which one is drawn too), so every bad value meets valid others."""

    @st.composite
    def draw_kwargs(draw):
        kwargs = {k: draw(v) if isinstance(v, st.SearchStrategy) else v for k, v in valid.items()}
        which = draw(st.sampled_from([None, None, *bad]))
        if which is not None:
            kwargs[which] = draw(bad[which])
        return which, kwargs

    return draw_kwargs()


@fuzz(150)
@given(
    case=one_bad(
        {"a": good_images(), "mode": st.sampled_from(MODES), "dark_threshold": 1e-3, "max_ratio": 1e3},
        {
            "a": bad_images(),
            "a_prime": st.one_of(bad_images(), good_images()),
            "mode": st.sampled_from(["hsv", None, 3, "RGB"]),
            "dark_threshold": st.sampled_from([0.0, -1.0, np.nan, np.inf, 1e30, "1e-3"]),
            "max_ratio": st.sampled_from([0.0, -1.0, np.nan, np.inf, 1.0, "2"]),
        },
    )
)
@counted("expression_ratio")
def test_expression_ratio(case):
    which, kw = case
    a = kw.pop("a")
    a_prime = kw.pop("a_prime", np.clip(np.asarray(a) * 0.9, 0, None) if which != "a" else a)
    names = ("a", "a_prime", "mode", "dark_threshold", "max_ratio")
    eri = attempt(eri3d.expression_ratio, a, a_prime, **kw, names=names)
    if eri is None:
        return
    assert which in (None, "a_prime", "dark_threshold", "max_ratio"), f"bad {which} accepted"
    a = np.asarray(a)
    assert eri.ratio.dtype == np.float32 and eri.valid.dtype == bool and eri.valid.shape == a.shape[:2]
    assert eri.ratio.shape == (a.shape if kw["mode"] == "rgb" and a.ndim == 3 else a.shape[:2])
    all_finite(eri.ratio)
    assert eri.ratio.min() >= 0 and np.all(eri.ratio[~eri.valid] == 1)


@fuzz(120)
@given(
    case=one_bad(
        {"image": good_images(), "mode": st.sampled_from((*MODES, None)), "factor": st.floats(0.0, 5.0)},
        {
            "image": bad_images(),
            "ratio": st.one_of(bad_images(), arrays(), st.sampled_from([[[1.0]], "r", None])),
            "mode": st.sampled_from(["bogus", 1]),
            "factor": st.sampled_from([np.nan, np.inf, -1.0, 1e300]),
        },
    )
)
@counted("apply_ratio")
def test_apply_ratio(case):
    which, kw = case
    img = np.asarray(kw["image"])
    if "ratio" in kw:
        ratio = kw["ratio"]
    else:
        hw = img.shape if kw["mode"] == "rgb" else img.shape[:2]
        with np.errstate(over="ignore", invalid="ignore"):
            ratio = (np.full(hw, 1.0) * kw["factor"]).astype(np.float64 if which == "factor" else np.float32)
    out = attempt(eri3d.apply_ratio, kw["image"], ratio, mode=kw["mode"], names=("image", "ratio", "mode"))
    if out is not None:
        assert out.dtype == np.float32 and out.shape == img.shape
        all_finite(out)
        assert out.min() >= 0


@fuzz(80)
@given(
    ratios=st.lists(st.one_of(good_images(h=(3, 3), w=(4, 4)), bad_images(), arrays((3, 4))), min_size=0, max_size=3),
    modes=st.lists(st.sampled_from((*MODES, "hsv")), min_size=3, max_size=3),
    valid=st.sampled_from(["ok", "wrong", "ints"]),
    intensities=st.one_of(
        st.none(),
        st.lists(
            st.one_of(st.floats(-3, 3), st.sampled_from([np.nan, np.inf, 1e6, -1e6, "1", None])), min_size=0, max_size=4
        ),
    ),
    plain=st.booleans(),
)
@counted("compose_ratios / scale_ratio")
def test_compose_and_scale_ratios(ratios, modes, valid, intensities, plain):
    eris = []
    for r, m in zip(ratios, modes):
        hw = np.shape(r)[:2] if np.ndim(r) >= 2 else (0, 0)
        mask = {"ok": np.ones(hw, bool), "wrong": np.ones((1, 1), bool), "ints": np.ones(hw, int)}[valid]
        eris.append(r if plain else eri3d.ExpressionRatio(r, mask, m))
    out = attempt(eri3d.compose_ratios, *eris, intensities=intensities, names=("ratio", "intensities", "mode"))
    if out is not None:
        assert out.ratio.dtype == np.float32 and out.ratio.shape == np.shape(ratios[0])
        all_finite(out.ratio)
        assert out.valid.dtype == bool and out.valid.shape == np.shape(ratios[0])[:2]
    for r, t in zip(ratios, intensities or [2.0]):
        scaled = attempt(eri3d.scale_ratio, r, t, names=("ratio", "intensity"))
        if scaled is not None:
            assert scaled.dtype == np.float32 and scaled.shape == np.shape(r)
            all_finite(scaled)


def test_huge_ratio_inputs_are_refused_before_allocating():
    FUZZ_COUNTS["huge arrays"] = FUZZ_COUNTS.get("huge arrays", 0)
    for shape in HUGE_SHAPES:
        FUZZ_COUNTS["huge arrays"] += 3
        big = huge(shape)
        with pytest.raises(InputError, match=r"^a: .* megapixels; checking the image needs about .* GB"):
            eri3d.expression_ratio(big, big)
        with pytest.raises(InputError, match="^image: .* megapixels"):
            eri3d.apply_ratio(big, huge(shape[:2], 1.0), mode="luma")
        with pytest.raises(InputError, match="^a: .* megapixels; the 2D mapping needs about"):
            eri3d.map_expression(big, big, big, corner_points((8, 8)), corner_points((8, 8)), corner_points((8, 8)))


# --- the warp (eri3d.core.warp) ----------------------------------------------------------


@fuzz(150)
@given(
    data=st.data(),
    case=one_bad(
        {"image": st.one_of(good_images(), st.just(np.zeros((6, 6), bool))), "order": st.sampled_from([0, 1])},
        {
            "image": bad_images(),
            "output_shape": st.sampled_from([(0, 5), (5, -1), (3,), "abc", (7, 9, 3), (1, 1), (2.5, 4), (np.nan, 3)]),
            "order": st.sampled_from([2, -1, 0.5, "1"]),
            "src_points": st.just("draw"),
            "dst_points": st.just("draw"),
        },
    ),
    border=st.booleans(),
)
@counted("warp_image / PiecewiseAffineWarp")
def test_warp(data, case, border):
    which, kw = case
    image = kw["image"]
    shape = np.shape(image) if np.ndim(image) >= 2 and min(np.shape(image)[:2]) > 0 else (6, 6)
    src = corner_points(shape, inset=0.5)
    dst = corner_points(shape, inset=0.5, jitter=data.draw(st.sampled_from([0.0, 0.4, -0.3])))
    if which in ("src_points", "dst_points"):
        bad = data.draw(st.one_of(point_sets(shape), point_sets(shape, n=5), st.just(src[::-1]), st.just("xy")))
        src, dst = (bad, dst) if which == "src_points" else (src, bad)
    output_shape = kw.get("output_shape")
    names = ("image", "src_points", "dst_points", "output_shape", "order")
    out = attempt(
        eri3d.warp_image, image, src, dst, output_shape=output_shape, order=kw["order"], border=border, names=names
    )
    if out is None:
        return
    arr = np.asarray(image)
    expect = tuple(int(s) for s in (output_shape or arr.shape)[:2]) + arr.shape[2:]
    assert out.shape == expect and out.dtype == (bool if arr.dtype == bool else np.float32)
    if border:
        all_finite(out)
    warp = eri3d.PiecewiseAffineWarp(src, dst, expect)
    assert warp.flipped.dtype == bool and warp.source_coordinates().shape == expect[:2] + (2,)


# --- Section 4's filter, histogram matching ---------------------------------------------


@fuzz(60)
@given(
    a=st.one_of(good_images(h=(5, 10), w=(5, 10)), arrays()),
    ratio=st.one_of(st.just("matching"), arrays()),
    valid=st.sampled_from(["all", "none", "random", "wrong", None]),
    settings_=st.sampled_from(
        [
            eri3d.FilterSettings(),
            eri3d.FilterSettings(window=4),
            eri3d.FilterSettings(window=-3),
            eri3d.FilterSettings(window=999),
            eri3d.FilterSettings(levels=0),
            eri3d.FilterSettings(levels=5, sigma_detail=0.0),
            eri3d.FilterSettings(sigma_detail=9.0, sigma_smooth=1.0),
            eri3d.FilterSettings(sigma_smooth=np.nan),
            eri3d.FilterSettings(full_weight=0.0),
            eri3d.FilterSettings(sigma_smooth=1e9),
        ]
    ),
)
@counted("filter_ratio")
def test_filter_ratio(a, ratio, valid, settings_):
    arr = np.asarray(a)
    if isinstance(ratio, str):
        ratio = np.full(arr.shape[:2], 1.2, np.float32)
    hw = np.shape(ratio)[:2]
    mask = {
        "all": np.ones(hw, bool),
        "none": np.zeros(hw, bool),
        "random": np.random.default_rng(0).random(hw) > 0.5,
        "wrong": np.ones((2, 2), bool),
        None: None,
    }[valid]
    a_prime = arr * 0.8 if arr.dtype.kind == "f" else arr
    names = ("ratio", "a", "a_prime", "valid", "window", "levels", "sigma", "full_weight", "weight", "image")
    out = attempt(eri3d.filter_ratio, ratio, a, a_prime, valid=mask, settings=settings_, names=names)
    if out is not None:
        filtered, weight = out
        assert filtered.dtype == np.float32 and filtered.shape == np.shape(ratio)
        assert weight.dtype == np.float32 and weight.shape == arr.shape[:2]
        all_finite(filtered, weight)
        assert weight.min() >= 0 and weight.max() <= 1


@fuzz(60)
@given(
    image=st.one_of(good_images(), arrays()),
    reference=st.one_of(good_images(), arrays()),
    masks=st.sampled_from(["none", "all", "empty", "wrong", "half"]),
)
@counted("match_histograms")
def test_match_histograms(image, reference, masks):
    def mask_for(a):
        hw = np.shape(a)[:2]
        return {
            "none": None,
            "all": np.ones(hw, bool),
            "empty": np.zeros(hw, bool),
            "wrong": np.ones((1, 2), bool),
            "half": np.arange(int(np.prod(hw))).reshape(hw) % 2 == 0 if len(hw) == 2 else None,
        }[masks]

    names = ("image", "reference", "mask", "reference_mask")
    out = attempt(match_histograms, image, reference, mask=mask_for(image), reference_mask=mask_for(reference))
    if out is not None:
        assert out.dtype == np.float32 and out.shape == np.shape(image)
        all_finite(out)
    del names


# --- points ------------------------------------------------------------------------------


@fuzz(120)
@given(
    data=st.data(),
    case=one_bad(
        {"shape": st.tuples(st.integers(4, 40), st.integers(4, 40)), "names": "auto", "image_size": "match"},
        {
            "shape": st.sampled_from([(0, 5), (5,), "x", None, (2, 2)]),
            "names": st.sampled_from(["dupes", "empty", "ints", "short", 7]),
            "image_size": st.sampled_from([None, (3, 3), (0, 4), (2.5, 3), "ab", (True, 3), (10**30, 3)]),
            "xy": st.just("draw"),
        },
    ),
)
@counted("FeaturePoints / check_points / check_matching")
def test_feature_points(data, case):
    which, kw = case
    shape = kw["shape"]
    hw = shape if isinstance(shape, tuple) and len(shape) == 2 and min(shape) > 0 else (9, 9)
    xy = corner_points(hw, inset=0.5)
    if which == "xy":
        xy = data.draw(st.one_of(point_sets(hw), st.just(np.zeros((3, 3))), st.just([[1, "a"]]), st.just("xy")))
    n = len(xy) if np.ndim(xy) == 2 else 3
    labels = {
        "auto": tuple(f"p{i}" for i in range(n)),
        "dupes": ("a",) * n,
        "empty": ("",) * n,
        "ints": tuple(range(n)),
        "short": ("a",),
        7: 7,
    }[kw["names"]]
    size = (hw[1], hw[0]) if kw["image_size"] == "match" else kw["image_size"]
    try:
        points = eri3d.FeaturePoints(labels, xy, size)
    except InputError as exc:
        assert "FeaturePoints" in str(exc)
        return
    assert points.xy.dtype == np.float64 and points.xy.shape == (len(labels), 2)
    try:
        check_points(points, shape, name="pts.json")
        all_finite(points.xy)  # a valid point set for this image
    except InputError as exc:
        assert "pts.json" in str(exc), str(exc)
    other = eri3d.FeaturePoints(tuple(reversed(points.names)), points.xy)
    attempt(check_matching, ("a.json", points), ("b.json", other), names=("a.json", "b.json"))


# --- the 2D mapping end to end (eri3d.image) ---------------------------------------------


@fuzz(80)
@given(
    data=st.data(),
    case=one_bad(
        {
            "a": good_images(h=(10, 14), w=(10, 14)),
            "b": good_images(h=(9, 16), w=(9, 16)),
            "mode": st.sampled_from(MODES),
            "histogram_matching": st.sampled_from([None, "face", "image"]),
            "filtering": st.sampled_from([None, eri3d.FilterSettings()]),
            "motion": st.sampled_from([(0.0, 0.0), (0.7, -0.5), (-1.0, 1.0)]),
        },
        {
            "a": bad_images(),
            "a_prime": st.one_of(bad_images(), good_images(h=(10, 14), w=(10, 14))),
            "b": st.one_of(bad_images(), good_images(channels=(None,))),
            "mode": st.sampled_from(["nope", None]),
            "histogram_matching": st.sampled_from(["both", 1]),
            "filtering": st.sampled_from([eri3d.FilterSettings(window=2), eri3d.FilterSettings(levels=0), "yes"]),
            "points_a": st.just("draw"),
            "points_a_prime": st.just("draw"),
            "points_b": st.just("draw"),
            "motion": st.sampled_from([(40.0, 0.0), (0.0, -9.0)]),  # moves a point of B off the image
            "face_masks": st.sampled_from(["wrong", "ints", "one"]),
        },
    ),
    precomputed=st.booleans(),
)
@counted("map_expression / precompute_ratio + map_with_ratio")
def test_map_expression(data, case, precomputed):
    which, kw = case
    a, b = kw["a"], kw["b"]
    a_prime = kw.get("a_prime", np.clip(np.asarray(a) * 0.9, 0, None) if which != "a" else a)
    sa = np.shape(a) if np.ndim(a) >= 2 and min(np.shape(a)[:2]) >= 6 else (10, 10)
    sb = np.shape(b) if np.ndim(b) >= 2 and min(np.shape(b)[:2]) >= 6 else (10, 10)
    jitter = np.zeros((5, 2))
    jitter[4] = kw["motion"]
    pa, pap, pb = corner_points(sa), corner_points(sa) + jitter, corner_points(sb, inset=2.0)
    if which in ("points_a", "points_a_prime", "points_b"):
        shape = sb if which == "points_b" else sa
        bad = data.draw(st.one_of(point_sets(shape), point_sets(shape, n=5), st.just(pa[::-1]), st.just("xy")))
        pa, pap, pb = (
            bad if which == n else p for n, p in (("points_a", pa), ("points_a_prime", pap), ("points_b", pb))
        )
    masks = None
    if which == "face_masks":
        hw = np.shape(a)[:2]
        masks = {"wrong": (np.ones((2, 2), bool),) * 2, "ints": (np.ones(hw, int),) * 2, "one": np.ones(hw, bool)}[
            kw["face_masks"]
        ]
    names = ("a", "b", "points", "mode", "histogram_matching", "window", "levels", "filtering", "face_masks")
    if precomputed:
        pre = attempt(
            eri3d.precompute_ratio, a, a_prime, pa, pap, mode=kw["mode"], filtering=kw["filtering"], names=names
        )
        if pre is None:
            return
        result = attempt(eri3d.map_with_ratio, pre, b, pb, names=names)
    else:
        result = attempt(
            eri3d.map_expression,
            a,
            a_prime,
            b,
            pa,
            pap,
            pb,
            mode=kw["mode"],
            histogram_matching=kw["histogram_matching"],
            filtering=kw["filtering"],
            face_masks=masks,
            names=names,
        )
    if result is None:
        return
    b_arr = np.asarray(b)
    assert result.b_prime.shape == b_arr.shape and result.b_prime.dtype == np.float32
    assert result.b_geometric.shape == b_arr.shape and result.valid.shape == b_arr.shape[:2]
    all_finite(result.b_prime, result.b_geometric, result.ratio, result.weight)
    assert result.flipped_triangles >= 0


# --- files: images, points ----------------------------------------------------------------


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_with_header(width, height, bit_depth=8, color_type=2, data=b"\0" * 64):
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(data)) + _chunk(b"IEND", b"")


@st.composite
def image_files(draw):
    """Bytes of a valid, damaged or lying image file."""
    kind = draw(st.sampled_from(["valid", "valid16", "grey", "truncated", "flipped", "random", "header", "empty"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    shape = (int(rng.integers(1, 9)), int(rng.integers(1, 9))) + ((3,) if rng.random() < 0.6 else ())
    good = encode_png(rng.random(shape).astype(np.float32), bits=16 if kind == "valid16" else 8)
    if kind in ("valid", "valid16", "grey"):
        return good
    if kind == "truncated":
        return good[: draw(st.integers(0, len(good) - 1))]
    if kind == "flipped":
        data = bytearray(good)
        for _ in range(draw(st.integers(1, 6))):
            data[int(rng.integers(len(data)))] = int(rng.integers(256))
        return bytes(data)
    if kind == "header":
        w, h = draw(st.sampled_from([(0, 5), (1, 1), (100_000, 100_000), (2**31 - 1, 2), (12_000, 12_000)]))
        depth, ctype = draw(st.sampled_from([(8, 2), (16, 2), (1, 0), (8, 6), (8, 3), (7, 2), (8, 5)]))
        return png_with_header(w, h, depth, ctype)
    if kind == "empty":
        return b""
    return draw(st.binary(max_size=300))


@fuzz(120)
@given(content=image_files(), suffix=st.sampled_from([".png", ".jpg", ".tif", ".txt"]), linear=st.booleans())
@counted("read_image (random, truncated, damaged, lying files)")
def test_read_image(tmp_path_factory, content, suffix, linear):
    path = tmp_path_factory.mktemp("img") / f"x{suffix}"
    path.write_bytes(content)
    img = attempt(eri3d.read_image, path, linear=linear, max_pixels=10**6, names=(str(path),))
    if img is not None:
        assert img.dtype == np.float32 and (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3))
        all_finite(img)
        assert img.min() >= 0 and img.max() <= 1


JSON_VALUES = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-(10**400), 10**400),
        st.floats(allow_nan=False, allow_infinity=False),
        st.text(max_size=4),
    ),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=5), inner, max_size=4)),
    max_leaves=12,
)
NUMBERS = st.one_of(
    st.floats(-5, 40), st.sampled_from([10**400, -(10**400), 1e308, True, None, "3", [1], float("nan"), float("inf")])
)


@st.composite
def point_file_texts(draw):
    kind = draw(st.sampled_from(["json", "near-json", "pts", "near-pts", "text", "deep", "long int"]))
    if kind == "json":
        return ".json", json.dumps(draw(JSON_VALUES))
    if kind == "deep":
        return ".json", "[" * draw(st.sampled_from([10, 5000, 100_000])) + "]" * 3
    if kind == "long int":
        return ".json", '{"format": "eri3d-points", "version": 1, "points": [{"name": "a", "x": ' + "9" * 5000 + "}]}"
    if kind == "near-json":
        n = draw(st.integers(3, 8))
        doc = {
            "format": "eri3d-points",
            "version": 1,
            "points": [{"name": f"p{i}", "x": 2.0 + 3 * i, "y": 1.0 + (i * i) % 7} for i in range(n)],
            "image_size": [64, 48],
        }
        which = draw(st.sampled_from([None, None, "format", "version", "name", "x", "y", "image_size", "points"]))
        if which in ("format", "version"):
            doc[which] = draw(st.sampled_from(["x", None, 2, "1", [1]]))
        elif which in ("name", "x", "y"):
            doc["points"][draw(st.integers(0, n - 1))][which] = draw(
                st.sampled_from(["", 3, "p0", None, True]) if which == "name" else NUMBERS
            )
        elif which == "image_size":
            doc[which] = draw(st.sampled_from([[0, 3], [2.5, 3], "ab", [True, 2], [10**400, 2], [64], None]))
        elif which == "points":
            doc[which] = draw(st.sampled_from([{}, [1, 2], [{"name": "a"}], None]))
        text = json.dumps(doc)
        return ".json", text.replace('"x": null', '"x": NaN').replace('"y": null', '"y": Infinity')
    if kind in ("pts", "near-pts"):
        n = draw(st.integers(0, 70))
        rows = [f"{draw(NUMBERS)} {draw(NUMBERS)}" if kind == "near-pts" else f"{10 + i % 7} {5 + i}" for i in range(n)]
        count = n if draw(st.booleans()) else draw(st.sampled_from([0, n + 1, 10**30]))
        return ".pts", f"version: 1\nn_points: {count}\n{{\n" + "\n".join(rows) + "\n}\n"
    return draw(st.sampled_from([".json", ".pts"])), draw(st.text(max_size=80))


@fuzz(150)
@given(file=point_file_texts())
@counted("load_points (random JSON / .pts text)")
def test_load_points(tmp_path_factory, file):
    suffix, text = file
    path = tmp_path_factory.mktemp("pts") / f"p{suffix}"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    points = attempt(eri3d.load_points, path, names=(str(path),))
    if points is not None:
        assert points.xy.dtype == np.float64 and points.xy.shape == (len(points.names), 2)
        all_finite(points.xy)


# --- mesh files not covered by tests/test_meshfiles.py ------------------------------------

_TRIANGLE = {
    "asset": {"version": "2.0"},
    "buffers": [{"byteLength": 36, "uri": "data:application/octet-stream;base64,"}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
    "nodes": [{"mesh": 0}],
    "scenes": [{"nodes": [0]}],
}


@st.composite
def mesh_files(draw):
    """(suffix, files): a glTF with a mutated JSON tree, an ASCII PLY with a mutated header,
    or an OBJ whose MTL / texture references are broken."""
    import base64
    import copy

    kind = draw(st.sampled_from(["gltf", "ply", "obj-mtl"]))
    if kind == "gltf":
        doc = copy.deepcopy(_TRIANGLE)
        xyz = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4").tobytes()
        doc["buffers"][0]["uri"] += base64.b64encode(xyz).decode()
        for _ in range(draw(st.integers(1, 3))):
            section = draw(st.sampled_from(["buffers", "bufferViews", "accessors", "meshes", "nodes"]))
            key = draw(
                st.sampled_from(
                    [
                        "byteLength",
                        "byteOffset",
                        "count",
                        "type",
                        "componentType",
                        "uri",
                        "mesh",
                        "buffer",
                        "bufferView",
                        "primitives",
                        "matrix",
                        "indices",
                    ]
                )
            )
            value = draw(
                st.one_of(JSON_VALUES, st.sampled_from([2**40, -1, 7, "VEC2", 5125, "../x.bin", [1e308] * 16]))
            )
            doc[section][0][key] = value
        return ".gltf", {"m.gltf": json.dumps(doc).encode()}
    if kind == "ply":
        nv = draw(st.sampled_from(["3", "-1", "99999999999", "x", "0", "2"]))
        nf = draw(st.sampled_from(["1", "0", "5", "-2", "1e9"]))
        prop = draw(
            st.sampled_from(
                [
                    "float x\nproperty float y\nproperty float z",
                    "float x",
                    "blob x",
                    "double x\nproperty double y\nproperty double z",
                ]
            )
        )
        body = draw(
            st.sampled_from(
                [
                    "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
                    "0 0\n",
                    "nan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
                    "0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n",
                    "0 0 0\n1 0 0\n0 1 0\n4 0 1 2 2\n",
                    "",
                ]
            )
        )
        header = f"ply\nformat ascii 1.0\nelement vertex {nv}\nproperty {prop}\nelement face {nf}\n"
        header += "property list uchar int vertex_indices\nend_header\n"
        return ".ply", {"m.ply": (header + body).encode()}
    mtl = draw(
        st.sampled_from(
            [
                "newmtl a\nmap_Kd t.png\n",
                "newmtl a\nmap_Kd\n",
                "newmtl a\nmap_Kd -s 1 t.png\n",
                "newmtl a\nmap_Kd missing.png\n",
                "map_Kd ../t.png\n",
                "newmtl a\nmap_Kd /etc/passwd\n",
                "\x00\xff garbage",
            ]
        )
    )
    tex = draw(st.sampled_from([encode_png(np.full((2, 2, 3), 0.5, np.float32)), b"not a png", b"", None]))
    obj = "mtllib m.mtl\nusemtl a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n"
    files = {"m.obj": obj.encode(), "m.mtl": mtl.encode("utf-8", "surrogateescape")}
    if tex is not None:
        files["t.png"] = tex
    return ".obj", files


@fuzz(90)
@given(mesh=mesh_files())
@counted("read_mesh (glTF JSON, ASCII PLY headers, MTL/texture references)")
def test_read_mesh_structured_damage(tmp_path_factory, mesh):
    suffix, files = mesh
    folder = tmp_path_factory.mktemp("mesh")
    for name, data in files.items():
        (folder / name).write_bytes(data)
    path = folder / f"m{suffix}"
    data = attempt(read_mesh, path, names=(str(path), "m.mtl", "t.png", "missing.png"))
    if data is not None:
        assert len(data.faces) and data.faces.min() >= 0 and data.faces.max() < len(data.vertices)
        all_finite(data.vertices)
        for extra in (data.uv, data.normals, data.texture, data.vertex_colors):
            if extra is not None:
                all_finite(extra)


@fuzz(100)
@given(
    direction=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=4),
    intensity=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(["1", None])),
)
@counted("DirectionalLight / PointLight")
def test_lights(direction, intensity):
    """Any finite non-zero direction (1e308 or 1e-320 alike) gives a unit direction; the
    norm of (1e308, 1e308, 1e308) once overflowed and the light was refused as zero."""
    light = attempt(eri3d.DirectionalLight, direction, intensity=1.0, names=("DirectionalLight.direction",))
    if light is not None:
        all_finite(light.direction)
        assert abs(np.linalg.norm(light.direction) - 1) < 1e-12
    point = attempt(eri3d.PointLight, (0, 0, 1), intensity=intensity, names=("PointLight.intensity",))
    if point is not None:
        assert np.isfinite(point.intensity) and point.intensity >= 0


# --- texture space: UV rasterisation, bake, gutters ---------------------------------------


@st.composite
def small_meshes(draw):
    """Arrays of a random small mesh: 3-9 vertices, 1-8 triangles (indices sometimes out of
    range), UVs in [-0.5, 1.5] (sometimes NaN), normals random (sometimes zero)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    nv, nf = int(rng.integers(3, 10)), int(rng.integers(1, 9))
    v = rng.normal(size=(nv, 3)) * 0.1
    f = rng.integers(0, nv + (1 if rng.random() < 0.1 else 0), size=(nf, 3))
    uv = rng.uniform(-0.5, 1.5, size=(nv, 2)) if rng.random() < 0.5 else rng.uniform(0, 1, size=(nv, 2))
    n = rng.normal(size=(nv, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    damage = draw(st.sampled_from(["none"] * 5 + ["nan uv", "zero normals", "flat", "same uv", "tex"]))
    if damage == "nan uv":
        uv[0, 0] = np.nan
    elif damage == "zero normals":
        n[:] = 0
    elif damage == "flat":
        v[:, 2] = 0
    elif damage == "same uv":
        uv[:] = 0.5
    tex = rng.random((4, 4, 3)).astype(np.float32) if damage == "tex" else None
    return v, f, uv, n, tex


LIGHT_SETS = st.sampled_from(
    [
        (eri3d.DirectionalLight((0.3, -0.2, -1.0)),),
        (eri3d.DirectionalLight((0, 0, -1.0), color=(1.0, 0.5, 0.2)), eri3d.PointLight((0, 0, 0.5), intensity=0.1)),
        (eri3d.PointLight((0, 0, 0.0), intensity=1.0),),  # a light inside the mesh's box
        (),
        (eri3d.DirectionalLight((1e308, 1e308, 1e308), intensity=1e30),),
    ]
)


@fuzz(80)
@given(
    mesh=small_meshes(),
    size=st.sampled_from([8, 16, 33, 7, 0, 10**6, 8.0, "16"]),
    lights=LIGHT_SETS,
    ambient=st.sampled_from([(0.0, 0.0, 0.0), (0.1, 0.1, 0.1), (-1, 0, 0), (np.nan, 0, 0)]),
    mode=st.sampled_from(["auto", "single", "rgb", "x"]),
    bend=st.floats(-0.05, 0.05),
)
@counted("uv_rasterize / bake_ratio on random small meshes")
def test_uv_rasterize_and_bake(mesh, size, lights, ambient, mode, bend):
    v, f, uv, n, tex = mesh
    a = attempt(eri3d.TexturedMesh, v, f, uv, n, tex, names=("TexturedMesh",))
    if a is None:
        return
    uvmap = attempt(uv_rasterize, a, size, names=("size",))
    if uvmap is None:
        return
    assert uvmap.face_id.shape == (size, size) and uvmap.face_id.max() < len(f) and uvmap.face_id.min() >= -1
    all_finite(uvmap.bary)
    moved = a.vertices + bend * np.sin(7 * a.vertices[:, ::-1])
    a_prime = eri3d.TexturedMesh(moved, a.faces, a.uv, a.normals, a.texture)
    names = ("ambient", "mode", "lights", "Light")
    eri = attempt(bake_ratio, a, a_prime, lights, uvmap, ambient=ambient, mode=mode, names=names)
    if eri is not None:
        assert isinstance(eri, TextureRatio) and eri.valid.shape == (size, size)
        assert eri.ratio.shape[:2] == (size, size) and eri.ratio.dtype == np.float32
        all_finite(eri.ratio)
        assert eri.ratio.min() >= 0


@fuzz(80)
@given(
    texture=st.one_of(arrays(), good_images()),
    covered=st.sampled_from(["random", "none", "all", "wrong", "ints", "one"]),
)
@counted("fill_gutters")
def test_fill_gutters(texture, covered):
    hw = np.shape(texture)[:2]
    rng = np.random.default_rng(len(hw))
    cov = {
        "random": rng.random(hw) > 0.5 if len(hw) == 2 else np.ones(hw, bool),
        "none": np.zeros(hw, bool),
        "all": np.ones(hw, bool),
        "wrong": np.ones((2, 9), bool),
        "ints": np.ones(hw, int),
        "one": np.eye(*hw, dtype=bool) if len(hw) == 2 else np.ones(hw, bool),
    }[covered]
    out = attempt(fill_gutters, texture, cov, names=("texture", "covered"))
    if out is not None:
        tex = np.asarray(texture)
        assert out.shape == tex.shape and out.dtype == tex.dtype
        c = np.asarray(cov, bool)
        np.testing.assert_array_equal(out[c], tex[c])
        all_finite(out)


def test_huge_warp_and_raster_sizes_are_refused_before_allocating():
    pts = corner_points((8, 8))
    FUZZ_COUNTS["huge arrays"] = FUZZ_COUNTS.get("huge arrays", 0) + 3
    with pytest.raises(InputError, match="^output_shape: 1000000.0 megapixels; the warp needs about"):
        eri3d.warp_image(np.ones((8, 8), np.float32), pts, pts, output_shape=(10**6, 10**6))
    with pytest.raises(InputError, match="^output_shape: .* megapixels"):
        eri3d.PiecewiseAffineWarp(pts, pts, (300_000, 300_000))
    with pytest.raises(InputError, match="^texture: .* megapixels"):
        fill_gutters(huge((200_000, 200_000, 3)), huge((200_000, 200_000), False, bool))


# --- the command line ------------------------------------------------------------------------


def check_exit_ok(result, *, allow_success=True):
    """The CLI ended with 0 (if allowed) or 2 and a one-line ``eri3d: error:`` / usage message;
    never a traceback or another exception."""
    assert result.exit_code in ((0, 2) if allow_success else (2,)), (result.exit_code, result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.output
    if result.exit_code == 2:
        assert "eri3d: error:" in result.stderr or "Usage:" in result.stderr, result.output


@pytest.fixture(scope="module")
def cli_files(tmp_path_factory):
    """Valid small inputs for map2d and render, and a folder to damage them in."""
    folder = tmp_path_factory.mktemp("cli")
    rng = np.random.default_rng(0)
    shape = (24, 24, 3)
    for name in ("a", "ap", "b"):
        (folder / f"{name}.png").write_bytes(encode_png(rng.uniform(0.2, 0.9, shape).astype(np.float32)))
    pts = corner_points(shape, inset=3.0)
    moved = pts + np.r_[np.zeros((4, 2)), [[0.6, 0.8]]]
    for name, xy in (("a", pts), ("ap", moved), ("b", pts)):
        eri3d.save_points(folder / f"{name}.json", eri3d.FeaturePoints(tuple(f"p{i}" for i in range(5)), xy))
    (folder / "cube.obj").write_text(
        "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"
        "f 5 6 7\nf 5 7 8\nf 1 3 2\nf 1 4 3\nf 2 3 7\nf 2 7 6\nf 1 5 8\nf 1 8 4\n"
    )
    return folder


GARBAGE_FILES = {
    "random.png": b"\x00\x01garbage",
    "empty.png": b"",
    "truncated.png": None,  # filled from a valid PNG in the test
    "huge.png": png_with_header(100_000, 100_000),
    "bad.json": b"{nope",
    "deep.json": b"[" * 100_000,
    "few.json": json.dumps({"format": "eri3d-points", "version": 1, "points": []}).encode(),
    "bad.pts": b"version: 1\nn_points: 2\n{\n1 2\n}\n",
    "broken.obj": b"v 0 0 0\nf 1 2 3\n",
    "nan.obj": b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "lights.json": json.dumps({"lights": [{"type": "point", "position": [0, 0, 3], "intensity": 5}]}).encode(),
    "badlights.json": json.dumps({"lights": [{"type": "directional", "direction": [0, 0, 0]}]}).encode(),
    "manylights.json": json.dumps({"lights": [{"type": "directional", "direction": [0, 0, -1]}] * 5}).encode(),
    "hotlights.json": json.dumps(
        {"lights": [{"type": "directional", "direction": [0, 0, -1], "intensity": 1e300}]}
    ).encode(),
}


def _garbage(folder, name):
    path = folder / name
    if not path.exists():
        data = GARBAGE_FILES[name]
        path.write_bytes((folder / "a.png").read_bytes()[:60] if data is None else data)
    return path


@fuzz(40)
@given(
    files=st.lists(
        st.sampled_from(
            ["valid"] * 12 + ["missing.png", "random.png", "empty.png", "truncated.png", "huge.png", "dir"]
        ),
        min_size=3,
        max_size=3,
    ),
    points=st.lists(
        st.sampled_from(["valid"] * 30 + ["bad.json", "deep.json", "few.json", "bad.pts", "a.txt"]),
        min_size=3,
        max_size=3,
    ),
    extra=st.lists(
        st.sampled_from(
            [
                ["--mode", "rgb"],
                ["--mode", "single"],
                ["--no-filter"],
                ["--whole-image"],
                ["--match-histograms"],
                ["--mode", "hsv"],
                ["--max-pixels", "0"],
                ["--max-pixels", "-5"],
                ["--max-pixels", "10"],
                ["--bogus"],
                ["--max-pixels", "1e99"],
            ]
        ),
        max_size=2,
    ),
    out=st.sampled_from(["out"] * 6 + ["file", "input"]),
)
@counted("CLI map2d (random files and options)")
def test_cli_map2d(cli_files, files, points, extra, out):
    folder = cli_files
    images = []
    for name, kind in zip(("a", "ap", "b"), files):
        images.append(
            folder / f"{name}.png"
            if kind == "valid"
            else folder
            if kind == "dir"
            else _garbage(folder, kind)
            if kind != "missing.png"
            else folder / "missing.png"
        )
    pts = [
        folder / f"{n}.json" if k == "valid" else _garbage(folder, k) if k != "a.txt" else folder / "a.txt"
        for n, k in zip(("a", "ap", "b"), points)
    ]
    target = {"out": folder / "out", "file": folder / "a.json", "input": folder}[out]
    args = [*map(str, images), "--points-a", str(pts[0]), "--points-a-prime", str(pts[1]), "--points-b", str(pts[2])]
    before = {p: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    result = CliRunner().invoke(app, ["map2d", *args, "--out", str(target), *(a for e in extra for a in e)])
    check_exit_ok(result)
    assert all(p.read_bytes() == data for p, data in before.items() if p.name in {"a.png", "ap.png", "b.png"})
    if result.exit_code == 0:
        b_prime = eri3d.read_image(target / "B_prime.png")
        assert b_prime.shape == (24, 24, 3)
        all_finite(b_prime)


MAP3D_BAD = st.sampled_from(
    [
        ["--source", "nobody"],
        ["--target", ""],
        ["--expression", "grin"],
        ["--use", "both"],
        ["--size", "3"],
        ["--size", "x"],
        ["--texture-size", "4"],
        ["--subdivisions", "9"],
        ["--texture-size", "-1"],
        ["--subdivisions", "-1"],
        ["--out", "/proc/version"],
        ["--frobnicate"],
    ]
)


@fuzz(25)
@given(bad=st.lists(MAP3D_BAD, min_size=1, max_size=3))
@counted("CLI map3d (garbage arguments)")
def test_cli_map3d_garbage(tmp_path_factory, bad):
    out = ["--out", str(tmp_path_factory.mktemp("m3") / "out")]
    result = CliRunner().invoke(
        app,
        ["map3d", "--size", "64", "--texture-size", "64", "--subdivisions", "0", *out, *(a for b in bad for a in b)],
    )
    check_exit_ok(result, allow_success=False)


@fuzz(30)
@given(
    mesh=st.sampled_from(["cube.obj", "cube.obj", "broken.obj", "nan.obj", "missing.ply", "random.png", None]),
    lights=st.sampled_from(
        [
            None,
            None,
            "lights.json",
            "badlights.json",
            "manylights.json",
            "hotlights.json",
            "deep.json",
            "bad.json",
            "missing.json",
        ]
    ),
    extra=st.lists(
        st.sampled_from(
            [
                ["--size", "24"],
                ["--size", "5000"],
                ["--size", "0"],
                ["--shading", "pbr"],
                ["--shading", "toon"],
                ["--supersample", "2"],
                ["--supersample", "1"],
                ["--no-albedo"],
                ["--yaw", "nan"],
                ["--yaw", "1e308"],
                ["--yaw", "-90"],
                ["--no-exr"],
                ["--identity", "x"],
                ["--texture-size", "1"],
                ["--subdivisions", "7"],
                ["--tone", "blue"],
                ["--seed", "-1"],
            ]
        ),
        max_size=3,
    ),
)
@counted("CLI render (random meshes, lights files, options)")
def test_cli_render(cli_files, tmp_path_factory, mesh, lights, extra):
    folder = cli_files
    args = ["render", "--size", "24", "--subdivisions", "0", "--texture-size", "16"]
    if mesh is not None:
        args.append(str(folder / mesh if mesh in ("cube.obj", "missing.ply") else _garbage(folder, mesh)))
    if lights is not None:
        args += ["--lights", str(folder / lights if lights == "missing.json" else _garbage(folder, lights))]
    out = tmp_path_factory.mktemp("r") / "out"
    result = CliRunner().invoke(app, [*args, *(a for e in extra for a in e), "--out", str(out)])
    check_exit_ok(result)
    if result.exit_code == 0:
        npz = np.load(out / "render.npz")
        assert set(npz.files) == {"color", "mask", "uv", "normal", "depth", "face_id", "bary"}
        all_finite(*(npz[k] for k in npz.files))
        assert eri3d.read_image(out / "render.png").shape[2] == 3


# --- the bugs the fuzzing found, pinned ------------------------------------------------------

_PTS = corner_points((8, 8))
_GOOD = np.full((8, 8, 3), 0.5, np.float32)
REGRESSIONS = {
    "float64 beyond float32 became Inf": (lambda: eri3d.expression_ratio(np.full((2, 2), 1e300), np.ones((2, 2))),
                                          "a: values up to 1e+300 exceed float32's range"),
    "R * B overflowed to Inf": (lambda: eri3d.apply_ratio(np.full((2, 2), 3e38, np.float32), np.full((2, 2), 1e3,
                                np.float32)), "R * image overflows float32"),
    "max_ratio NaN gave a NaN ERI": (lambda: eri3d.expression_ratio(_GOOD, _GOOD, max_ratio=np.nan), "max_ratio: nan"),
    "max_ratio -1 gave negative ratios": (lambda: eri3d.expression_ratio(_GOOD, _GOOD, max_ratio=-1), "max_ratio: -1"),
    "empty ratio: ValueError": (lambda: eri3d.scale_ratio(np.zeros((0, 0)), 2.0), "ratio: float64 (0, 0)"),
    "a plain array in compose_ratios: AttributeError": (lambda: eri3d.compose_ratios(_GOOD), "ratios[0]: ndarray"),
    "FeaturePoints of strings: ValueError": (lambda: eri3d.FeaturePoints(("a",), [[1, "x"]]), "FeaturePoints.xy"),
    "PointLight intensity None: TypeError": (lambda: eri3d.PointLight((0, 0, 1), intensity=None),
                                             "PointLight.intensity"),
    "warp of a NaN image gave NaN": (lambda: eri3d.warp_image(np.full((8, 8), np.nan, np.float32), _PTS, _PTS),
                                     "image: contains NaN or Inf"),
    "sigma 1e9: std::bad_alloc in OpenCV": (lambda: eri3d.filter_ratio(_GOOD[..., 0], _GOOD, _GOOD,
                                            settings=eri3d.FilterSettings(sigma_smooth=1e9)), "sigma_smooth"),
    "match_histograms of an empty reference: ValueError": (lambda: match_histograms(_GOOD, np.zeros((0, 0, 3))),
                                                            "reference: shape (0, 0, 3)"),
    "fill_gutters passed NaN through": (lambda: fill_gutters(np.array([[np.nan, 1.0]]), np.array([[True, False]])),
                                        "texture: contains NaN"),
    "a warp output_shape of 1e12 pixels was allocated": (lambda: eri3d.warp_image(_GOOD, _PTS, _PTS,
                                                         output_shape=(10**6, 10**6)), "output_shape: 1000000.0 meg"),
}  # fmt: skip


@pytest.mark.parametrize("case", REGRESSIONS, ids=list(REGRESSIONS))
def test_found_bugs_now_give_clear_errors(case):
    call, message = REGRESSIONS[case]
    with pytest.raises(InputError) as info:
        call()
    assert message in str(info.value)


@pytest.mark.parametrize(
    "name,text", [("deep.json", "[" * 100_000), ("long.json", '{"x": ' + "9" * 5000 + "}")], ids=["deep", "long-int"]
)
def test_found_bugs_in_point_files(tmp_path, name, text):
    """load_points raised RecursionError on deeply nested JSON and ValueError on an integer
    of more than 4300 digits; both are now the file's InputError."""
    (tmp_path / name).write_text(text)
    with pytest.raises(InputError, match=name):
        eri3d.load_points(tmp_path / name)


def test_found_bug_huge_directional_light_is_a_unit_direction():
    np.testing.assert_allclose(eri3d.DirectionalLight((1e308, 1e308, 1e308)).direction, np.full(3, 3**-0.5))
