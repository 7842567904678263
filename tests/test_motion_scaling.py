"""Step 2's motion vector scaled to B's face (issue 13): ``motion="similarity"``.

The paper adds A's pixel motion ``A' - A`` to B's points as it is. When B's face is a
different size (or at another in-plane angle) that motion is too large or too small for
it: a face a third of A's size gets a grin three times too wide. ``motion="similarity"``
multiplies the motion by ``s R``, the scale and rotation of the least-squares similarity
transform of A's points onto B's.

The claim tested here: when B *is* A photographed at another size and angle (B = A moved
by a similarity transform T), mapping A's expression onto B gives T(A') -- that face's own
expression -- exactly in the points and to resampling precision in the images, while the
raw motion does not.
"""

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.core.points import FeaturePoints
from eri3d.errors import InputError
from eri3d.image.mapping import (
    hull_mask,
    map_expression,
    map_with_ratio,
    motion_transform,
    precompute_ratio,
    similarity_transform,
)
from eri3d.io.assets import assets_dir
from eri3d.io.images import read_image, write_png
from eri3d.io.pointfiles import load_points, save_points

EXAMPLES = assets_dir() / "examples"
POINT_TOL = 1e-9  # px: points_bg = T(A') is exact up to float64 rounding (measured ~1e-13)
IMAGE_TOL = 0.004  # mean |B' - T(A')| on the face with motion="similarity", unfiltered (measured 0.0012-0.0015)
RAW_MIN_ERROR = 0.015  # the raw motion's mean error there (measured 0.017-0.042)


def similarity(scale, degrees, shift=(0.0, 0.0)):
    th = np.radians(degrees)
    sr = scale * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return np.column_stack([sr, shift])


def moved(T, xy):
    return xy @ T[:, :2].T + T[:, 2]


@pytest.fixture(scope="module")
def example():
    a, a_prime = read_image(EXAMPLES / "a.png"), read_image(EXAMPLES / "a_prime.png")
    pa, pap = load_points(EXAMPLES / "a.json"), load_points(EXAMPLES / "a_prime.json")
    # keep the points well inside the frame (the support points reach the scalp), so that
    # every transformed copy below stays inside its image
    c = np.array(a.shape[:2][::-1]) / 2
    keep = np.all(np.abs(np.r_[pa.xy, pap.xy] - c) < 0.36 * a.shape[0], axis=1)
    keep = keep[: len(pa)] & keep[len(pa) :]
    names = tuple(n for n, k in zip(pa.names, keep) if k)
    return a, a_prime, FeaturePoints(names, pa.xy[keep]), FeaturePoints(names, pap.xy[keep])


def photographed_again(example, scale, degrees):
    """B (and the truth, B with A's expression): A and A' moved by a similarity T into a
    square image whose centre is the face's centre."""
    a, a_prime, pa, pap = example
    size = int(round(256 * max(scale, 0.6)))
    T = similarity(scale, degrees)
    T[:, 2] = size / 2 - T[:, :2] @ pa.xy.mean(axis=0)
    b, truth = (np.maximum(cv2.warpAffine(im, T, (size, size), flags=cv2.INTER_LINEAR), 0) for im in (a, a_prime))
    return T, b, truth, FeaturePoints(pa.names, moved(T, pa.xy)), moved(T, pap.xy)


def test_similarity_transform_recovers_a_known_transform_exactly():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 200, (68, 2))
    for scale, degrees in ((0.29, 2.7), (1.7, -30.0), (1.0, 0.0), (0.5, 179.0)):
        T = similarity(scale, degrees, (13.0, -4.5))
        assert np.allclose(similarity_transform(a, moved(T, a)), T, atol=1e-10)
        assert np.allclose(motion_transform(a, moved(T, a)), T[:, :2], atol=1e-10)


def test_similarity_is_a_rotation_even_for_a_mirrored_point_set():
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 100, (20, 2))
    m = motion_transform(a, a * [-1.0, 1.0])  # mirrored left-right: no rotation fits well
    assert np.linalg.det(m) > 0  # a rotation times a positive scale, never a reflection
    assert np.allclose(m[0, 0], m[1, 1]) and np.allclose(m[0, 1], -m[1, 0])


def test_raw_motion_is_the_papers_step_2(example):
    a, a_prime, pa, pap = example
    T, b, _, pb, _ = photographed_again(example, 0.6, 12.0)
    r = map_expression(a, a_prime, b, pa, pap, pb, filtering=None)  # default: raw
    assert np.array_equal(r.motion_matrix, np.eye(2))
    assert np.allclose(r.points_bg.xy, pb.xy + (pap.xy - pa.xy), atol=1e-12)


@pytest.mark.parametrize("scale, degrees", [(0.6, 12.0), (1.7, -8.0), (0.35, 0.0)])
def test_the_same_face_at_another_size_and_angle_gets_its_own_expression(example, scale, degrees):
    a, a_prime, pa, pap = example
    T, b, truth, pb, truth_points = photographed_again(example, scale, degrees)
    face = hull_mask(FeaturePoints(pa.names, truth_points), b.shape)
    masks = (hull_mask(pa, a.shape), hull_mask(pap, a.shape))
    err = {}
    for motion in ("raw", "similarity"):
        r = map_expression(a, a_prime, b, pa, pap, pb, motion=motion, face_masks=masks, filtering=None)
        err[motion] = float(np.abs(r.b_prime - truth)[face].mean())
        if motion == "similarity":
            assert np.allclose(r.motion_matrix, T[:, :2], atol=1e-10)
            assert np.max(np.abs(r.points_bg.xy - truth_points)) < POINT_TOL
            assert r.flipped_triangles == 0
        else:
            assert np.max(np.abs(r.points_bg.xy - truth_points)) > 3.0  # 6-11 px off
    assert err["similarity"] < IMAGE_TOL, err
    assert err["raw"] > RAW_MIN_ERROR, err


def test_a_small_face_in_a_big_frame_does_not_fold(example):
    """A fills its image, B's face is a third as large: the raw warp's border triangles fold
    (mirrored triangles, streaks of A's face outside B's); aligning A onto B first does not."""
    a, a_prime, pa, pap = example
    T, b, _, pb, _ = photographed_again(example, 0.35, 0.0)
    masks = (hull_mask(pa, a.shape), hull_mask(pap, a.shape))
    raw = map_expression(a, a_prime, b, pa, pap, pb, face_masks=masks)
    sim = map_expression(a, a_prime, b, pa, pap, pb, face_masks=masks, motion="similarity")
    assert raw.flipped_triangles > 0 and sim.flipped_triangles == 0
    outside = ~hull_mask(sim.points_bg, b.shape)
    assert np.all(sim.ratio[outside] == 1.0)  # the ERI stays on the face


def test_precomputed_ratio_scales_the_motion_too(example):
    a, a_prime, pa, pap = example
    T, b, truth, pb, truth_points = photographed_again(example, 0.6, 12.0)
    pre = precompute_ratio(a, a_prime, pa, pap, filtering=None)
    r = map_with_ratio(pre, b, pb, motion="similarity")
    assert np.max(np.abs(r.points_bg.xy - truth_points)) < POINT_TOL and r.flipped_triangles == 0
    direct = map_expression(a, a_prime, b, pa, pap, pb, motion="similarity", filtering=None)
    face = hull_mask(r.points_bg, b.shape)
    assert np.abs(r.b_prime - direct.b_prime)[face].mean() < 0.01


def test_unknown_motion_is_refused(example):
    a, a_prime, pa, pap = example
    with pytest.raises(InputError, match="motion"):
        map_expression(a, a_prime, a, pa, pap, pa, motion="affine")


def test_map2d_scales_the_motion_on_request_and_keeps_raw_for_point_files(example, tmp_path):
    a, a_prime, pa, pap = example
    T, b, _, pb, truth_points = photographed_again(example, 0.6, 12.0)
    write_png(tmp_path / "B.png", b)
    save_points(tmp_path / "b.json", pb)
    save_points(tmp_path / "a.json", pa)
    save_points(tmp_path / "a_prime.json", pap)
    args = [str(EXAMPLES / "a.png"), str(EXAMPLES / "a_prime.png"), str(tmp_path / "B.png")]
    args += ["--points-a", str(tmp_path / "a.json"), "--points-a-prime", str(tmp_path / "a_prime.json")]
    args += ["--points-b", str(tmp_path / "b.json")]
    runs = {}
    for motion in ("auto", "raw", "similarity"):
        result = CliRunner().invoke(app, ["map2d", *args, "--out", str(tmp_path / motion), "--motion", motion])
        assert result.exit_code == 0, result.output
        runs[motion] = load_points(tmp_path / motion / "B_g_points.json").xy
        assert ("scaled by 0.600 and rotated by +12.0 deg" in result.stdout) == (motion == "similarity")
    assert np.array_equal(runs["auto"], runs["raw"])  # all three point files given: the paper's Step 2
    assert np.allclose(runs["raw"], pb.xy + (pap.xy - pa.xy), atol=1e-9)
    assert np.allclose(runs["similarity"], truth_points, atol=1e-6)
