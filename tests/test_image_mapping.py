"""The paper's Steps 1-5 (Section 3) and the precomputed-ratio variant on synthetic faces
whose answer is known."""

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from eri3d.core.filtering import FilterSettings, adaptive_filter, weight_map
from eri3d.core.points import FeaturePoints
from eri3d.core.ratio import expression_ratio
from eri3d.core.warp import warp_image
from eri3d.errors import InputError
from eri3d.image.mapping import (
    MAPPING_BYTES_PER_PIXEL,
    MappingResult,
    hull_mask,
    map_expression,
    map_with_ratio,
    precompute_ratio,
)

SIZE = 96
LIGHTS = [((0.3, 0.4, 1.0), 0.9), ((-0.6, 0.1, 1.0), 0.4)]  # white lights, Lambert (Eq. 1)


def height(x, y, expression):
    """A dome; the expression adds creases across its middle. x, y in pixels."""
    u, v = (x - SIZE / 2) / SIZE, (y - SIZE / 2) / SIZE
    z = 10.0 * np.exp(-(u**2 + v**2) / 0.08)
    if expression:
        z = z + 0.6 * np.sin(50 * v) * np.exp(-(u**2) / 0.02 - v**2 / 0.01)
    return z


def render(albedo_fn, expression, shift=(0.0, 0.0), gain=1.0):
    """Lambertian image of the surface translated by ``shift`` (x, y) pixels, analytically."""
    y, x = np.mgrid[0:SIZE, 0:SIZE].astype(np.float64)
    xs, ys = x - shift[0], y - shift[1]
    e = 1e-3
    gx = (height(xs + e, ys, expression) - height(xs - e, ys, expression)) / (2 * e)
    gy = (height(xs, ys + e, expression) - height(xs, ys - e, expression)) / (2 * e)
    n = np.dstack([-gx, -gy, np.ones_like(gx)])
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    s = sum(i * np.maximum(n @ (np.asarray(d) / np.linalg.norm(d)), 0) for d, i in LIGHTS)
    return (gain * albedo_fn(xs, ys) * s[..., None]).astype(np.float32)


def albedo_a(x, y):
    return np.dstack([0.7 + 0.1 * np.sin(x / 9), 0.5 + 0.1 * np.cos(y / 7), 0.4 + 0.05 * np.sin((x + y) / 11)])


def albedo_b(x, y):
    return np.dstack([0.45 + 0.1 * np.cos(x / 6), 0.35 + 0.05 * np.sin(y / 13), 0.3 + 0.1 * np.cos((x - y) / 8)])


def grid_points(shift=(0.0, 0.0)):
    g = np.linspace(20, SIZE - 21, 5)
    xy = np.array([(x, y) for y in g for x in g]) + np.asarray(shift)
    return FeaturePoints(names=tuple(f"p{i}" for i in range(len(xy))), xy=xy)


def interior(margin=24):
    m = np.zeros((SIZE, SIZE), bool)
    m[margin:-margin, margin:-margin] = True
    return m


@pytest.mark.parametrize("mode", ["rgb", "single", "luma"])
def test_same_geometry_gives_the_lambertian_ground_truth_exactly(mode):
    """Eq. (10) with n_a = n_b: B' = R B is B's rendered expression (white light)."""
    a, a_prime = render(albedo_a, False), render(albedo_a, True)
    b, truth = render(albedo_b, False), render(albedo_b, True)
    p = grid_points()
    res = map_expression(a, a_prime, b, p, p, p, mode=mode, filtering=None)
    assert isinstance(res, MappingResult) and res.valid.all()
    np.testing.assert_allclose(res.b_geometric, b, atol=1e-6)  # no point motion: B_g = B
    np.testing.assert_allclose(res.b_prime, truth, rtol=1e-5, atol=1e-6)


def test_translated_target_gets_its_ground_truth_through_the_warps():
    """B is the same surface moved by (3.3, -2.7) px with another albedo: Steps 2-5 must
    find B's expression; the only error left is bilinear resampling of A and A'."""
    shift = (3.3, -2.7)
    a, a_prime = render(albedo_a, False), render(albedo_a, True)
    b, truth = render(albedo_b, False, shift), render(albedo_b, True, shift)
    p = grid_points()
    res = map_expression(a, a_prime, b, p, p, grid_points(shift), mode="rgb", filtering=None)
    geometric_err = np.abs(res.b_geometric - truth)[interior()].max()
    err = np.abs(res.b_prime - truth)[interior()].max()
    assert geometric_err > 0.05  # geometric warping alone misses the creases' shading
    # measured: 0.003 (ERI) vs 0.072 (geometric warp alone)
    assert err < 0.01 and err < 0.1 * geometric_err, f"ERI error {err:.4f} vs geometric {geometric_err:.4f}"


def test_yuv_mode_maps_the_shading_to_b_s_luma():
    a, a_prime = render(albedo_a, False), render(albedo_a, True)
    b, truth = render(albedo_b, False), render(albedo_b, True)
    p = grid_points()
    res = map_expression(a, a_prime, b, p, p, p, mode="yuv", filtering=None)
    y = np.float32([0.299, 0.587, 0.114])
    ok = (res.b_prime > 0).all(axis=2)  # away from the documented clip at 0
    np.testing.assert_allclose((res.b_prime @ y)[ok], (truth @ y)[ok], rtol=1e-4, atol=1e-5)


def test_face_masks_leave_b_unchanged_off_the_face():
    """Outside the (warped) face of A or A' the ERI means nothing: ratio 1, B' = B_g there;
    inside, the result equals the unmasked mapping."""
    a, a_prime = render(albedo_a, False), render(albedo_a, True)
    b = render(albedo_b, False)
    p = grid_points()
    face = np.zeros((SIZE, SIZE), bool)
    face[30:70, 25:75] = True
    face_prime = face.copy()
    face_prime[44:52, 40:60] = False  # A' shows less face than A, across the creases
    plain = map_expression(a, a_prime, b, p, p, p, mode="single")
    masked = map_expression(a, a_prime, b, p, p, p, mode="single", face_masks=(face, face_prime))
    on = face & face_prime  # identity warp: masks stay in place
    assert np.array_equal(masked.valid, plain.valid & on)
    assert np.all(masked.ratio[~on] == 1.0)
    np.testing.assert_array_equal(masked.b_prime[~on], masked.b_geometric[~on])
    np.testing.assert_array_equal(masked.b_prime[on], plain.b_prime[on])
    assert np.abs(plain.ratio[~on] - 1).max() > 0.01  # the mask really changed something


@pytest.mark.parametrize(
    "masks, message",
    [
        (np.zeros((SIZE, SIZE), bool), "expected a pair"),
        ((np.zeros((SIZE, SIZE)), np.zeros((SIZE, SIZE), bool)), r"face_masks\[0\]"),
        ((np.zeros((SIZE, SIZE), bool), np.zeros((4, 4), bool)), r"face_masks\[1\]"),
    ],
)
def test_bad_face_masks_are_named(masks, message):
    a = render(albedo_a, False)
    p = grid_points()
    with pytest.raises(InputError, match=message):
        map_expression(a, a, a, p, p, p, face_masks=masks)


def test_point_motion_moves_b_s_points_by_the_difference_vector():
    pa = grid_points()
    pap = FeaturePoints(names=pa.names, xy=pa.xy + np.random.default_rng(0).uniform(-2, 2, pa.xy.shape))
    pb = grid_points((4.0, 1.0))
    img = render(albedo_a, False)
    res = map_expression(img, img, render(albedo_b, False), pa, pap, pb, filtering=None)
    np.testing.assert_allclose(res.points_bg.xy, pb.xy + pap.xy - pa.xy)
    assert res.points_bg.names == pb.names


def smooth_image(seed, channels=3, shape=(SIZE, SIZE)):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]] / SIZE
    out = np.zeros(shape + (channels,))
    for _ in range(4):
        fx, fy, ph = rng.uniform(0.5, 3, 3)
        out += rng.uniform(0.02, 0.08, channels) * np.sin(2 * np.pi * (fx * x + fy * y) + 6 * ph)[..., None]
    return (0.5 + out).astype(np.float32)


def lattice_points():
    """A triangular lattice: its Delaunay triangulation is stable under small motions."""
    xy = np.array([(x, y) for j, y in enumerate(range(20, 77, 14)) for x in np.arange(20 + 8 * (j % 2), 77, 16.0)])
    return FeaturePoints(names=tuple(f"p{i}" for i in range(len(xy))), xy=xy.astype(float))


@pytest.mark.parametrize("frame", ["a", "a_prime"])
@pytest.mark.parametrize("mode", ["luma", "rgb"])
def test_precomputed_ratio_equals_three_warp_result(frame, mode):
    """Two warps per target (R warped) vs three (A, A' warped). Where the triangles of the
    ratio's frame and of B_g correspond, the composed piecewise-affine maps equal the
    direct ones and only the extra bilinear resampling differs. Tolerance: 4e-3 absolute
    on B' (images ~0.5, so under 1 %); measured 1.2e-3 to 2.3e-3."""
    rng = np.random.default_rng(1)
    pa = lattice_points()
    pap = FeaturePoints(names=pa.names, xy=pa.xy + rng.uniform(-1.5, 1.5, pa.xy.shape))
    pb = FeaturePoints(names=pa.names, xy=0.9 * pa.xy + (6.0, 4.0))
    a, b = smooth_image(2), smooth_image(4)
    a_prime = (a * smooth_image(3)[..., :1] / 0.5).astype(np.float32)  # A' = A x a smooth shading change
    three = map_expression(a, a_prime, b, pa, pap, pb, mode=mode, filtering=None)
    pre = precompute_ratio(a, a_prime, pa, pap, frame=frame, mode=mode, filtering=None)
    two = map_with_ratio(pre, b, pb)
    hull = interior(30)
    assert np.abs(three.b_prime - b)[hull].max() > 0.1  # the ratio does something
    np.testing.assert_allclose(two.b_geometric, three.b_geometric, atol=1e-6)
    assert np.abs(two.b_prime - three.b_prime)[hull].max() < 4e-3
    assert np.abs(two.ratio - three.ratio)[hull].max() < 8e-3
    assert two.valid[hull].all()


def test_precomputed_ratio_needs_two_warps_per_target_and_three_warp_needs_three():
    calls = []

    def counting_warp(image, src, dst, *, output_shape):
        calls.append(np.shape(image))
        return warp_image(image, src, dst, output_shape=output_shape)

    p = grid_points()
    img = smooth_image(5)
    map_expression(img, img, img, p, p, p, warp=counting_warp)
    assert len(calls) == 3
    pre = precompute_ratio(img, img, p, p, warp=counting_warp)
    calls.clear()
    map_with_ratio(pre, img, p, warp=counting_warp)
    map_with_ratio(pre, smooth_image(6), p, warp=counting_warp)
    assert len(calls) == 4


def test_filtering_smooths_a_noisy_ratio_where_a_and_a_prime_agree():
    texture = gaussian_filter(np.random.default_rng(7).normal(0, 0.2, (SIZE, SIZE)), 1.5)[..., None]
    a = (smooth_image(7) + texture).astype(np.float32)
    noise = 1 + 0.02 * np.random.default_rng(8).normal(size=a.shape[:2])[..., None]
    a_prime = (a * noise).astype(np.float32)
    p = grid_points()
    raw = map_expression(a, a_prime, a, p, p, p, filtering=None)
    filtered = map_expression(a, a_prime, a, p, p, p, filtering=FilterSettings())
    assert np.mean(filtered.weight < 0.25) > 0.99  # A, A' correlate: the strong-smoothing level
    assert np.std(filtered.ratio) < 0.3 * np.std(raw.ratio)


def test_histogram_matching_keeps_the_eri_under_a_light_gain():
    """Section 3.2: B lit half as brightly; matching A, A' to B must not change R."""
    a, a_prime = render(albedo_a, False), render(albedo_a, True)
    b = render(albedo_a, False, gain=0.5)
    p = grid_points()
    plain = map_expression(a, a_prime, b, p, p, p, mode="rgb", filtering=None)
    for how in ("face", "image"):
        matched = map_expression(a, a_prime, b, p, p, p, mode="rgb", filtering=None, histogram_matching=how)
        np.testing.assert_allclose(matched.a_aligned, 0.5 * a, rtol=2e-3, atol=1e-4)
        np.testing.assert_allclose(matched.ratio[interior()], plain.ratio[interior()], rtol=2e-3)


def test_grey_images_map_too():
    a, a_prime = render(albedo_a, False)[..., 1], render(albedo_a, True)[..., 1]
    b, truth = render(albedo_b, False)[..., 1], render(albedo_b, True)[..., 1]
    p = grid_points()
    res = map_expression(a, a_prime, b, p, p, p, filtering=None)
    np.testing.assert_allclose(res.b_prime, truth, rtol=1e-5, atol=1e-6)
    assert res.ratio.shape == (SIZE, SIZE)


def test_b_may_have_another_size_than_a():
    a = smooth_image(9)
    b = np.full((120, 80, 3), 0.5, np.float32)
    p = grid_points()
    pb = FeaturePoints(names=p.names, xy=p.xy * (80 / SIZE, 120 / SIZE))
    res = map_expression(a, a, b, p, p, pb)
    assert res.b_prime.shape == (120, 80, 3) and res.ratio.shape == (120, 80)
    np.testing.assert_allclose(res.b_prime[10:-10, 10:-10], 0.5, atol=1e-5)  # A' = A: R = 1


def _args(**over):
    img = smooth_image(10)
    p = grid_points()
    args = dict(a=img, a_prime=img, b=img, points_a=p, points_a_prime=p, points_b=p)
    args.update(over)
    return args


@pytest.mark.parametrize(
    "over,message",
    [
        (dict(a_prime=smooth_image(10)[:50]), "a_prime: shape (50, 96, 3) differs from a (96, 96, 3)"),
        (dict(b=smooth_image(10)[..., 0]), "b: 1 channel(s) but a has 3"),
        (dict(b=np.full((96, 96, 3), np.nan, np.float32)), "b: contains NaN or Inf"),
        (dict(a=np.zeros((96, 96, 3), np.uint8)), "a: dtype uint8; expected float linear light"),
        (dict(a_prime=-smooth_image(10)), "a_prime: has negative values"),
        (dict(points_b="points.json"), "points_b: expected FeaturePoints or an (N, 2) array"),
        (dict(histogram_matching="yes"), "histogram_matching: 'yes'; expected None, 'face' or 'image'"),
        (dict(mode="hsv"), "mode: 'hsv'; expected one of luma, yuv, rgb, single"),
    ],
)
def test_bad_input_gives_a_clear_error_naming_the_argument(over, message):
    kwargs = {k: over.pop(k) for k in ("histogram_matching", "mode") if k in over}
    with pytest.raises(InputError) as err:
        map_expression(**_args(**over), **kwargs)
    assert message in str(err.value)


@pytest.mark.parametrize(
    "name,points",
    [
        ("points_a", grid_points((0.0, 200.0))),  # outside the image
        ("points_b", FeaturePoints(names=tuple("abc"), xy=np.array([[10.0, 10], [50, 10], [10, 50]]))),
        ("points_a_prime", FeaturePoints(names=grid_points().names, xy=np.full((25, 2), np.nan))),
    ],
)
def test_bad_points_give_an_error_naming_the_point_set(name, points):
    with pytest.raises(InputError) as err:
        map_expression(**_args(**{name: points}))
    assert name in str(err.value)


def test_moved_points_that_leave_b_are_named():
    pa = grid_points()
    down = FeaturePoints(names=pa.names, xy=pa.xy + (0.0, 15.0))
    with pytest.raises(InputError, match=r"points_b \+ \(points_a_prime - points_a\): point .* is outside"):
        map_expression(**_args(points_a_prime=down, points_b=down))  # B's points would move 15 px further


def test_precompute_rejects_an_unknown_frame_and_map_with_ratio_a_wrong_target():
    img, p = smooth_image(11), grid_points()
    with pytest.raises(InputError, match="frame: 'b'; expected 'a' or 'a_prime'"):
        precompute_ratio(img, img, p, p, frame="b")
    pre = precompute_ratio(img, img, p, p)
    with pytest.raises(InputError, match="b: 1 channel"):
        map_with_ratio(pre, img[..., 0], p)
    with pytest.raises(InputError, match="pre: dict; expected a PrecomputedRatio"):
        map_with_ratio({}, img, p)


# --- Wiring: A, A' and B with their own sizes, positions and point motions -------------
#
# Fixtures where A, A' and B share sizes, points and defaults hide wiring bugs (a mask
# built from the wrong point set, an option not passed on). Here B is another size, its
# face smaller and elsewhere, and A' moves its points.

B_SHAPE = (112, 136)  # (H, W): neither A's size nor A's aspect ratio
MOVED = 0.7  # px, the scale of A''s point motion (non-integer, so warped masks get soft edges)


def wiring_points():
    """``(pa, pap, pb)``: A's lattice, A' with its points moved, B's face 0.6 x A's, elsewhere."""
    pa = lattice_points()
    motion = np.random.default_rng(21).uniform(-1, 1, pa.xy.shape) * MOVED + (0.0, 1.3)
    pap = FeaturePoints(pa.names, pa.xy + motion)
    pb = FeaturePoints(pa.names, 0.6 * pa.xy + (47.0, 30.0))
    return pa, pap, pb


def wiring_images():
    a = smooth_image(22)
    a_prime = (a * (0.8 + 0.4 * smooth_image(23)[..., :1])).astype(np.float32)
    return a, a_prime, smooth_image(24, shape=B_SHAPE)


def test_histogram_matching_on_the_face_uses_each_image_s_own_points():
    """Section 3.2, matched on the face: the mapping from A to B is estimated on A's face
    (hull of A's points) and B's face (hull of B's points). So B's pixels off its own
    face, and A's off its own, cannot change the matched A and A'."""
    pa, pap, pb = wiring_points()
    a, a_prime, b = wiring_images()
    off_b = ~hull_mask(pb, B_SHAPE)
    assert (hull_mask(pa, B_SHAPE) & off_b).mean() > 0.1  # A's points in B's frame cover B's background
    run = lambda a_, b_: map_expression(  # noqa: E731
        a_, a_prime, b_, pa, pap, pb, filtering=None, histogram_matching="face"
    )
    ref = run(a, b)
    bright, dark = b.copy(), b.copy()
    bright[off_b], dark[off_b] = 0.95, 0.02
    for other in (bright, dark):
        np.testing.assert_array_equal(run(a, other).a_aligned, ref.a_aligned)
        np.testing.assert_array_equal(run(a, other).a_prime_aligned, ref.a_prime_aligned)
    assert np.abs(ref.a_aligned - map_expression(a, a_prime, b, pa, pap, pb).a_aligned).max() > 0.02  # it matched
    a_off = a.copy()
    a_off[~hull_mask(pa, a.shape)] = 0.02  # A's background: its warped pixels change, not the mapping
    inside = hull_mask(FeaturePoints(pb.names, 0.8 * ref.points_bg.xy + 0.2 * ref.points_bg.xy.mean(0)), B_SHAPE)
    np.testing.assert_array_equal(run(a_off, b).a_prime_aligned[inside], ref.a_prime_aligned[inside])


def _soft_edge(warped):
    """Pixels whose warped mask value is fractional in [0.5, 0.999): where a looser
    validity threshold would differ from the documented one."""
    return (warped >= 0.5) & (warped < 0.999)


def test_face_masks_keep_only_pixels_the_warped_faces_cover_fully():
    """``face_masks``, documented: a pixel of B_g is on the face when the face masks of A
    and of A', each warped onto B_g's points, carry at least 99.9 % of its bilinear weight;
    elsewhere the ratio is 1 and the pixel invalid. Points move (A -> A' -> B_g), so the
    warped masks have soft edges where the threshold decides."""
    pa, pap, pb = wiring_points()
    a, a_prime, b = wiring_images()
    face = np.zeros(a.shape[:2], bool)
    face[28:70, 26:72] = True
    face_prime = face.copy()
    face_prime[45:51, 40:61] = False  # A' shows less face than A
    plain = map_expression(a, a_prime, b, pa, pap, pb)
    masked = map_expression(a, a_prime, b, pa, pap, pb, face_masks=(face, face_prime))
    w_a = warp_image(face.astype(np.float32), pa.xy, masked.points_bg.xy, output_shape=B_SHAPE)
    w_ap = warp_image(face_prime.astype(np.float32), pap.xy, masked.points_bg.xy, output_shape=B_SHAPE)
    on = (w_a >= 0.999) & (w_ap >= 0.999)
    assert _soft_edge(w_a).sum() > 20 and _soft_edge(w_ap).sum() > 20
    np.testing.assert_array_equal(masked.valid, plain.valid & on)
    assert np.all(masked.ratio[~on] == 1.0)
    np.testing.assert_array_equal(masked.b_prime[~on], masked.b_geometric[~on])
    np.testing.assert_array_equal(masked.ratio[on], plain.ratio[on])


def test_precomputed_ratio_is_valid_where_valid_pixels_carry_its_whole_weight():
    """``map_with_ratio``, documented: a warped pixel is valid when valid ratio pixels
    carry at least 99.9 % of its interpolation weight (B another size, points moved)."""
    pa, pap, pb = wiring_points()
    a, a_prime, b = wiring_images()
    a[40:52, 35:60] = 1e-4  # too dark: an invalid patch of the ratio
    pre = precompute_ratio(a, a_prime, pa, pap, frame="a_prime")
    assert not pre.valid.all()
    res = map_with_ratio(pre, b, pb)
    w = warp_image(pre.valid.astype(np.float32), pre.frame_points.xy, res.points_bg.xy, output_shape=B_SHAPE)
    assert _soft_edge(w).sum() > 10
    np.testing.assert_array_equal(res.valid, w >= 0.999)
    assert np.all(res.ratio[~res.valid] == 1.0)


FILTER = FilterSettings(window=15, levels=3, sigma_detail=1.0, sigma_smooth=3.0, full_weight=0.4)  # none default


def _expected_filtering(a_al, ap_al, settings):
    eri = expression_ratio(a_al, ap_al)
    weight = weight_map(a_al, ap_al, window=settings.window)
    ratio = adaptive_filter(
        eri.ratio,
        weight,
        valid=eri.valid,
        levels=settings.levels,
        sigma_detail=settings.sigma_detail,
        sigma_smooth=settings.sigma_smooth,
        full_weight=settings.full_weight,
    )
    return ratio, weight


def test_every_filter_setting_reaches_section_4s_filter():
    """``filtering=FilterSettings(...)`` with no default value: the weight is the NCC over
    the given window, the filter uses the given levels and sigmas (three warps, and the
    precomputed variant)."""
    pa, pap, pb = wiring_points()
    a, a_prime, b = wiring_images()
    res = map_expression(a, a_prime, b, pa, pap, pb, filtering=FILTER)
    ratio, weight = _expected_filtering(res.a_aligned, res.a_prime_aligned, FILTER)
    np.testing.assert_array_equal(res.weight, weight)
    np.testing.assert_array_equal(res.ratio, ratio)
    default_window = weight_map(res.a_aligned, res.a_prime_aligned)
    assert np.abs(res.weight - default_window).max() > 0.1  # the window matters on these images
    pre = precompute_ratio(a, a_prime, pa, pap, filtering=FILTER)
    a_frame = warp_image(a_prime, pap.xy, pa.xy)
    ratio, weight = _expected_filtering(a, a_frame, FILTER)
    np.testing.assert_array_equal(pre.weight, weight)
    np.testing.assert_array_equal(pre.ratio, ratio)


def test_mirrored_points_of_b_are_flagged_as_flipped_triangles():
    """B's points mirrored left-right (each name on the other side of the face) still map,
    but every warp from A onto B_g mirrors its triangles: the result says so."""
    pa, pap, pb = wiring_points()
    a, a_prime, b = wiring_images()
    assert map_expression(a, a_prime, b, pa, pap, pb).flipped_triangles == 0
    mirrored = FeaturePoints(pb.names, np.column_stack([B_SHAPE[1] - 1 - pb.xy[:, 0], pb.xy[:, 1]]))
    res = map_expression(a, a_prime, b, pa, pap, mirrored)
    assert res.flipped_triangles >= len(pa.xy)  # most of the face's triangles
    pre = precompute_ratio(a, a_prime, pa, pap)
    assert map_with_ratio(pre, b, pb).flipped_triangles == 0
    assert map_with_ratio(pre, b, mirrored).flipped_triangles >= len(pa.xy)


def test_swapping_two_points_of_b_flips_their_triangles():
    pa, pap, pb = wiring_points()
    a, a_prime, b = wiring_images()
    xy = pb.xy.copy()
    xy[[6, 7]] = xy[[7, 6]]  # two neighbours swapped
    res = map_expression(a, a_prime, b, pa, pap, FeaturePoints(pb.names, xy))
    assert 0 < res.flipped_triangles < 20


def test_a_pixel_covered_99_5_percent_is_off_the_face():
    """The threshold itself: B = A's geometry and A' moves every point 0.005 px right, so the
    edge column of A's warped face mask (and of the precomputed ratio's validity) is
    covered about 99.5 % (the border anchors stay, so a little more near them): below the
    documented 99.9 %, off the face and invalid."""
    a, a_prime, _ = wiring_images()
    p = lattice_points()
    pap = FeaturePoints(p.names, p.xy + (0.005, 0.0))
    face = np.zeros(a.shape[:2], bool)
    face[28:70, 26:72] = True
    res = map_expression(a, a_prime, a, p, pap, p, face_masks=(face, np.ones_like(face)))
    w = warp_image(face.astype(np.float32), p.xy, res.points_bg.xy)
    edge = (w > 0.99) & (w < 0.999)
    assert edge.sum() >= 30 and np.all(np.abs(w[edge] - 0.995) < 1e-3)  # the face's left column
    assert not res.valid[edge].any() and res.valid[w >= 0.999].mean() > 0.9
    dark = a.copy()
    dark[~face] = 1e-4  # the ratio is invalid off the face
    pre = precompute_ratio(dark, dark, p, p)
    shifted = map_with_ratio(pre, a, FeaturePoints(p.names, p.xy - (0.005, 0.0)))
    w = warp_image(pre.valid.astype(np.float32), p.xy, shifted.points_bg.xy)
    edge = (w > 0.99) & (w < 0.999)
    assert edge.sum() >= 40 and not shifted.valid[edge].any()


@pytest.mark.slow
def test_peak_memory_per_pixel_is_within_the_constant_inputs_are_refused_by():
    """``MAPPING_BYTES_PER_PIXEL`` (what ``eri3d map2d`` refuses too-large inputs by) bounds
    the measured peak memory of a 1-megapixel mapping (``scripts/bench/bench_2d.py``, part 4, in
    a fresh process), and is not so loose that it refuses what would fit by far."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, str(root / "scripts" / "bench" / "bench_2d.py"), "--memory-child", "1000"]
    peak = int(subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout.split()[-1])
    per_pixel = peak / 1e6
    assert 0.5 * MAPPING_BYTES_PER_PIXEL < per_pixel <= MAPPING_BYTES_PER_PIXEL, f"{per_pixel:.0f} bytes/pixel"
