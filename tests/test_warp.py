"""The Delaunay piecewise-affine warp (paper, Section 5; Steps 2-3 of Section 3.2)."""

import numpy as np
import pytest
from scipy.spatial import Delaunay
from skimage.transform import AffineTransform, PiecewiseAffineTransform, warp

from eri3d.core.warp import PiecewiseAffineWarp, flipped_triangles, warp_image
from eri3d.errors import InputError

H, W = 90, 120
SKIMAGE_TOL = 1e-5  # max |ours - skimage| on [0, 1] images (float32 rounding only, ~2e-7 measured)
COORD_TOL = 1e-9  # px, source coordinates against skimage's transform


def _points(seed, n=20, jitter=6.0):
    """Well-spread dst points inside the image and src points moved by up to ~3 * jitter px."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.linspace(15, W - 15, 5), np.linspace(12, H - 12, 4))
    dst = np.column_stack([gx.ravel(), gy.ravel()])[:n] + rng.uniform(-4, 4, (n, 2))
    return dst + rng.normal(0, jitter, (n, 2)), dst


def _image(seed, shape=(H, W, 3)):
    return np.random.default_rng(seed).random(shape).astype(np.float32)


def _skimage_warp(image, src, dst, order=1):
    tform = PiecewiseAffineTransform.from_estimate(dst, src)  # skimage wants output -> input
    return warp(image, tform, order=order, mode="constant", cval=0.0, preserve_range=True), tform


def _pixel_grid(shape):
    ys, xs = np.mgrid[0 : shape[0], 0 : shape[1]]
    return np.column_stack([xs.ravel(), ys.ravel()]).astype(np.float64)


def test_identity_warp_is_the_identity():
    _, dst = _points(0)
    image = _image(1)
    out = PiecewiseAffineWarp(dst, dst, (H, W))(image)
    assert out.dtype == np.float32 and out.shape == image.shape
    np.testing.assert_allclose(out, image, rtol=0, atol=1e-6)


@pytest.mark.parametrize("order", [0, 1])
def test_agrees_with_skimage_inside_the_convex_hull(order):
    src, dst = _points(2, jitter=10.0)
    src[0] = (-3.0, 5.0)  # a source outside the input: samples blend with cval like skimage
    image = _image(3)
    ours = PiecewiseAffineWarp(src, dst, (H, W), border=False)
    expected, tform = _skimage_warp(image, src, dst, order=order)
    inside = (Delaunay(dst).find_simplex(_pixel_grid((H, W))) >= 0).reshape(H, W)
    assert 0.3 < inside.mean() < 0.95  # the hull is a real part of the image, not all of it
    got = ours(image, order=order)
    assert np.abs(got - expected)[inside].max() <= SKIMAGE_TOL
    assert np.all(got[~inside] == 0.0)
    coords = ours.source_coordinates()
    np.testing.assert_allclose(coords[inside], tform(_pixel_grid((H, W)))[inside.ravel()], atol=COORD_TOL)
    assert np.all(np.isnan(coords[~inside]))


def test_agrees_with_skimage_everywhere_when_given_the_same_border_anchors():
    src, dst = _points(4, jitter=8.0)
    image = _image(5, (H, W))
    ours = PiecewiseAffineWarp(src, dst, (H, W))
    expected, _ = _skimage_warp(image, ours.src_points, ours.dst_points)
    assert np.abs(ours(image) - expected).max() <= SKIMAGE_TOL


def test_known_affine_warp_reproduces_the_affine_transform():
    affine = AffineTransform(scale=(1.1, 0.9), rotation=0.1, shear=0.05, translation=(-4.0, 6.0))
    corners = np.array([[-0.5, -0.5], [W - 0.5, -0.5], [W - 0.5, H - 0.5], [-0.5, H - 0.5]])
    _, dst = _points(6)
    dst = np.vstack([dst, corners])  # hull = whole output, so the map is one affine everywhere
    ours = PiecewiseAffineWarp(affine(dst), dst, (H, W), border=False)
    grid = _pixel_grid((H, W))
    np.testing.assert_allclose(ours.source_coordinates().reshape(-1, 2), affine(grid), atol=COORD_TOL)
    # Bilinear sampling is exact on a linear ramp, so the output is the ramp at the affine image.
    ramp = lambda xy: 0.2 + 0.003 * xy[..., 0] + 0.002 * xy[..., 1]  # noqa: E731
    big = np.stack(np.meshgrid(np.arange(2 * W), np.arange(2 * H)), axis=-1) - [W // 2, H // 2]
    image = ramp(big.astype(np.float64)).astype(np.float32)  # covers the affine's source range
    ours = PiecewiseAffineWarp(affine(dst) + [W // 2, H // 2], dst, (H, W), border=False)
    np.testing.assert_allclose(ours(image).ravel(), ramp(affine(grid)), atol=1e-6)


def test_border_anchors_define_every_output_pixel():
    src, dst = _points(7, n=6, jitter=5.0)  # few points, far from the border
    image = _image(8) + 1.0  # no pixel equals cval = 0
    with_border = PiecewiseAffineWarp(src, dst, (H, W))
    assert np.all(np.isfinite(with_border.source_coordinates()))
    assert np.all(with_border(image) > 0.5)
    without = PiecewiseAffineWarp(src, dst, (H, W), border=False)
    assert np.any(without(image) == 0.0)  # the contrast: without anchors the border is cval


def test_border_anchors_map_output_border_to_input_border_across_sizes():
    _, dst = _points(9)
    src = (dst + 0.5) * 2 - 0.5  # the same relative spots on an input twice the size
    ours = PiecewiseAffineWarp(src, dst, (H, W), input_shape=(2 * H, 2 * W))
    expected = (_pixel_grid((H, W)) + 0.5) * 2 - 0.5  # one scaling everywhere, anchors included
    np.testing.assert_allclose(ours.source_coordinates().reshape(-1, 2), expected, atol=COORD_TOL)
    assert ours(_image(10, (2 * H, 2 * W, 3))).shape == (H, W, 3)


def documented_anchors(shape):
    """The 16 border anchors as the module docstring states them, for an (H, W) image: the
    corners of the pixel extent (-0.5, -0.5) .. (W - 0.5, H - 0.5) and 3 points on each
    side at 1/4, 1/2 and 3/4 of its length."""
    h, w = shape
    xs, ys = (
        (-0.5, w / 4 - 0.5, w / 2 - 0.5, 3 * w / 4 - 0.5, w - 0.5),
        (-0.5, h / 4 - 0.5, h / 2 - 0.5, 3 * h / 4 - 0.5, h - 0.5),
    )
    border = {(x, y) for x in xs for y in ys if x in (xs[0], xs[-1]) or y in (ys[0], ys[-1])}
    return np.array(sorted(border))


def _sorted_rows(a):
    return a[np.lexsort(a.T[::-1])]


# 128 x 80 (W x H) input, 64 x 80 output: x halves, y stays, so a swap of the x and y
# scales of the anchors' sources shows.
IN_SHAPE, OUT_SHAPE = (80, 128), (80, 64)
SCALE = np.array([128 / 64, 80 / 80])  # input / output, per (x, y)


def test_border_anchors_are_the_documented_points_and_map_to_the_same_spots_on_the_input():
    _, dst = _points(15, n=8)
    dst = dst * (64 / W, 80 / H)  # inside the 64 x 80 output
    src = (dst + 0.5) * SCALE - 0.5 + np.random.default_rng(16).normal(0, 2.0, dst.shape)
    ours = PiecewiseAffineWarp(src, dst, OUT_SHAPE, input_shape=IN_SHAPE)
    expected = documented_anchors(OUT_SHAPE)
    assert len(ours.dst_points) == len(dst) + 16
    np.testing.assert_allclose(_sorted_rows(ours.dst_points[len(dst) :]), expected, atol=1e-12)
    np.testing.assert_allclose(
        _sorted_rows(ours.src_points[len(dst) :]), _sorted_rows(documented_anchors(IN_SHAPE)), atol=1e-12
    )
    # and the warp is scikit-image's with those anchors, everywhere (corners included)
    tform = PiecewiseAffineTransform.from_estimate(
        np.vstack([dst, expected]), np.vstack([src, (expected + 0.5) * SCALE - 0.5])
    )
    np.testing.assert_allclose(ours.source_coordinates().reshape(-1, 2), tform(_pixel_grid(OUT_SHAPE)), atol=COORD_TOL)


def test_corner_pixels_of_a_128x80_to_64x80_warp_sample_the_input_corners():
    """Points that follow the one scaling x * 2, y * 1: every output pixel, the four corner
    pixels among them, samples ``((x + 0.5) * 2 - 0.5, y)`` of the 128 x 80 input."""
    _, dst = _points(17, n=12)
    dst = dst * (64 / W, 80 / H)
    ours = PiecewiseAffineWarp((dst + 0.5) * SCALE - 0.5, dst, OUT_SHAPE, input_shape=IN_SHAPE)
    coords = ours.source_coordinates()
    corners = {(0, 0): (0.5, 0.0), (0, 63): (126.5, 0.0), (79, 0): (0.5, 79.0), (79, 63): (126.5, 79.0)}
    for (row, col), xy in corners.items():
        np.testing.assert_allclose(coords[row, col], xy, atol=COORD_TOL)
    np.testing.assert_allclose(coords.reshape(-1, 2), (_pixel_grid(OUT_SHAPE) + 0.5) * SCALE - 0.5, atol=COORD_TOL)
    ramp = np.tile(np.arange(128, dtype=np.float32), (80, 1))  # value = input x
    np.testing.assert_allclose(ours(ramp)[:, [0, -1]], np.tile([0.5, 126.5], (80, 1)), atol=1e-5)


def test_flipped_counts_the_triangles_a_mirrored_point_set_folds():
    """Mirrored sources (x -> W - 1 - x) invert every triangle of the user's points; the
    identity and a mild warp flip none. ``flipped_triangles`` agrees with the warp's own."""
    src, dst = _points(18, jitter=1.5)
    assert not PiecewiseAffineWarp(src, dst, (H, W)).flipped.any()
    assert not PiecewiseAffineWarp(dst, dst, (H, W)).flipped.any()
    mirrored = np.column_stack([W - 1 - dst[:, 0], dst[:, 1]])
    ours = PiecewiseAffineWarp(mirrored, dst, (H, W), border=False)
    assert ours.flipped.all() and ours.flipped.shape == (len(ours.triangulation.simplices),)
    with_border = PiecewiseAffineWarp(mirrored, dst, (H, W))
    np.testing.assert_array_equal(flipped_triangles(mirrored, dst, (H, W)), with_border.flipped)
    inner = np.all(with_border.triangulation.simplices < len(dst), axis=1)  # triangles of user points only
    assert with_border.flipped[inner].all() and 0 < with_border.flipped.mean() < 1


def test_one_warp_gives_the_same_result_per_channel_and_for_masks():
    src, dst = _points(11)
    ours = PiecewiseAffineWarp(src, dst, (H, W))
    image = _image(12)
    rgb = ours(image)
    for c in range(3):
        np.testing.assert_array_equal(rgb[..., c], ours(image[..., c]))
    mask = image[..., 0] > 0.5
    warped_mask = ours(mask)
    assert warped_mask.dtype == bool
    np.testing.assert_array_equal(warped_mask, ours(mask.astype(np.float32)) >= 0.5)
    np.testing.assert_array_equal(PiecewiseAffineWarp(dst, dst, (H, W))(mask), mask)


def test_warp_image_moves_content_from_src_to_dst():
    image = np.zeros((H, W), np.float32)
    image[40, 50] = 1.0
    src = np.array([[50.0, 40.0], [20.0, 20.0], [100.0, 20.0], [60.0, 80.0]])
    dst = src.copy()
    dst[0] = (62.0, 45.0)
    out = warp_image(image, src, dst)
    assert out.shape == (H, W)
    assert np.unravel_index(np.argmax(out), out.shape) == (45, 62)
    assert out[45, 62] == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize(
    "src, dst, kwargs, message",
    [
        (np.zeros((5, 3)), np.zeros((5, 3)), {}, "src_points: shape (5, 3); expected (N, 2)"),
        ([[1, 2], [3, 4], [5, 7]], [[1, 2], [3, 4]], {}, "src_points has 3 points but dst_points has 2"),
        ([[1, 2], [3, 4], [5, 7]], [[1, 2], [np.nan, 4], [5, 7]], {}, "dst_points[1] = [nan, 4.0] is not finite"),
        ([[1, 2], [3, 4], [5, 7]], [[1, 2], [3, 4], [1, 2]], {}, "dst_points[0] and dst_points[2] coincide"),
        ([[1, 2], [3, 4], [5, 7]], [[1, 1], [2, 2], [3, 3]], {"border": False}, "collinear"),
        ([[1, 2], [3, 4]], [[1, 2], [3, 4]], {"border": False}, "need at least 3"),
        ([[1, 2], [3, 4]], [[1, 2], [3, 4]], {"output_shape": (0, 5)}, "output_shape"),
    ],
)
def test_bad_points_give_clear_errors(src, dst, kwargs, message):
    kwargs = {"output_shape": (H, W), **kwargs}
    with pytest.raises(InputError) as info:
        PiecewiseAffineWarp(src, dst, kwargs.pop("output_shape"), **kwargs)
    assert message in str(info.value)


def test_bad_images_give_clear_errors():
    src, dst = _points(13)
    ours = PiecewiseAffineWarp(src, dst, (H, W), input_shape=(H, W))
    with pytest.raises(InputError, match=r"image: shape \(80, 120\); this warp was built for input_shape"):
        ours(np.zeros((80, W), np.float32))
    with pytest.raises(InputError, match=r"image: shape \(90,\); expected \(H, W\) or \(H, W, C\)"):
        ours(np.zeros(H, np.float32))
    with pytest.raises(InputError, match="order: 3; expected 0"):
        ours(np.zeros((H, W), np.float32), order=3)
    with pytest.raises(InputError, match="image: dtype <U1"):
        ours(np.full((H, W), "a"))


def test_every_pixel_gets_its_own_triangle_with_many_small_triangles():
    # 80 points on 256 x 256: many triangle edges; each pixel near one must get the triangle
    # of the exact point-in-triangle test (skimage's find_simplex).
    rng = np.random.default_rng(14)
    dst = rng.uniform(5, 250, (80, 2))
    src = dst + rng.normal(0, 4, dst.shape)
    ours = PiecewiseAffineWarp(src, dst, (256, 256))
    tform = PiecewiseAffineTransform.from_estimate(ours.dst_points, ours.src_points)
    expected = tform(_pixel_grid((256, 256)))
    np.testing.assert_allclose(ours.source_coordinates().reshape(-1, 2), expected, atol=COORD_TOL)


@pytest.mark.parametrize("integer_vertices", [False, True])
def test_pixel_triangles_match_find_simplex_for_a_scaled_shifted_point_set(integer_vertices):
    """Regression for a point set that was slow to build (the benchmark's scene(1) points,
    scaled by 0.9 and shifted, as B's face in the mapping): every pixel's triangle is the one
    ``find_simplex`` (scikit-image's test) gives, except pixels exactly on a shared edge,
    which lie in both triangles; and the warp agrees with scikit-image everywhere."""
    rng = np.random.default_rng(1)
    g = np.linspace(12, W - 13, 9)
    src = np.array([(x, y * H / W) for y in g for x in g]) + rng.uniform(-1.5, 1.5, (81, 2))
    moved = src + rng.uniform(-0.8, 0.8, src.shape)
    src, dst = 0.9 * src + (4.0, 6.0), 0.9 * moved + (4.0, 6.0)
    if integer_vertices:  # pixel centres exactly on triangle edges
        dst = np.round(dst)
        keep = np.unique(dst, axis=0, return_index=True)[1]
        src, dst = src[np.sort(keep)], dst[np.sort(keep)]
    ours = PiecewiseAffineWarp(src, dst, (H, W))
    tri = Delaunay(ours.dst_points)
    ref = tri.find_simplex(_pixel_grid((H, W)))
    got = ours._labels.ravel()
    differ = np.flatnonzero(got != ref)
    for k in differ:  # ties only: the pixel is (within rounding) in both triangles
        xy = _pixel_grid((H, W))[k]
        for j in (got[k], ref[k]):
            assert j >= 0
            c = tri.transform[j, :2] @ (xy - tri.transform[j, 2])
            assert min(c.min(), 1 - c.sum()) >= -1e-12
    assert integer_vertices or differ.size == 0
    image = _image(13, (H, W))
    expected, _ = _skimage_warp(image, ours.src_points, ours.dst_points)
    assert np.abs(ours(image) - expected).max() <= SKIMAGE_TOL
