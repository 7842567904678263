"""Landmarks: 68 named points that follow the face and project where the renderer draws them."""

import cv2
import numpy as np
import pytest

from eri3d.core.points import IBUG68_NAMES
from eri3d.errors import InputError
from eri3d.faces import load_face_model
from eri3d.faces.landmarks import project_landmarks
from eri3d.geometry.camera import Camera, look_at
from eri3d.render import DirectionalLight, default_scene

FM = load_face_model()
NAMES = list(FM.landmark_names)
EYE_CORNERS = [NAMES.index(n) for n in ("right_eye_1", "right_eye_4", "left_eye_1", "left_eye_4")]


def _p(points, name):
    return points[NAMES.index(name)]


def test_at_least_sixty_named_distinct_landmarks():
    assert len(NAMES) >= 60 and len(set(NAMES)) == len(NAMES)
    assert len(set(FM.landmark_indices.tolist())) == len(NAMES)


def test_names_are_the_ibug_scheme_one_based_like_pts_files():
    assert tuple(NAMES) == IBUG68_NAMES
    assert NAMES[0] == "jaw_01" and NAMES[16] == "jaw_17" and NAMES[30] == "nose_bridge_4"  # iBUG 31: nose tip


@pytest.mark.parametrize("identity", [*FM.identity_names, "default"])
def test_jaw_runs_along_the_face_outline_from_eye_height_round_the_chin(identity):
    """iBUG 1-17 on the frontal outline: the ends at the face's sides at eye height (not
    beside the nose), the chin lowest, the contour going down to it and up again, its x
    moving from the subject's right to the left, and the nose and mouth inside it."""
    for expression in ("neutral", "smile", "surprise"):
        p = FM.landmarks(FM.mesh(identity, expression))
        jaw, eye_y = p[:17], p[EYE_CORNERS, 1].mean()
        assert -jaw[0, 0] > 0.055 and jaw[16, 0] > 0.055  # metres; was 0.009 (beside the nose)
        assert np.abs(jaw[[0, 16], 1] - eye_y).max() < 0.006
        outer_eye = np.abs(p[[NAMES.index("right_eye_1"), NAMES.index("left_eye_4")], 0])
        assert np.all(np.abs(jaw[[0, 16], 0]) > outer_eye + 0.015)
        assert np.all(np.diff(jaw[:8, 1]) < 0) and np.all(np.diff(jaw[9:, 1]) > 0)
        assert jaw[8, 1] < p[:, 1].min() + 0.002 and abs(jaw[8, 0]) < 0.002  # the chin: lowest (flat within 2 mm)
        # x monotone right -> left; only the top pair may step back, where the outline is
        # near vertical and the cheekbone bulges below the temple (measured up to 6.4 mm)
        dx, dy = np.diff(jaw[:, 0]), np.diff(jaw[:, 1])
        assert np.all(dx[1:-1] > -0.001), np.round(dx * 1000, 1)
        assert np.all(np.abs(dx[[0, -1]]) < 0.007) and np.all(np.abs(dy[[0, -1]]) > 0.012)
        contour = (jaw[:, :2] * 1000).astype(np.float32).reshape(-1, 1, 2)
        for name in NAMES:
            if name.startswith(("nose_base", "outer_lip", "inner_lip")) or name == "nose_bridge_4":
                q = p[NAMES.index(name), :2] * 1000
                assert cv2.pointPolygonTest(contour, (float(q[0]), float(q[1])), True) > 5.0, name  # mm


def test_jaw_is_mirror_symmetric_on_the_symmetric_head():
    jaw = FM.landmarks(FM.mesh("default"))[:17]
    np.testing.assert_allclose(jaw, jaw[::-1] * [-1, 1, 1], atol=1e-12)


@pytest.mark.parametrize("identity", ["default", "kenji", "margaret"])
def test_features_sit_where_ibug_puts_them(identity):
    """Brows above the eyes above the nose base above the mouth; the subject's right
    (image left) at -x, the left at +x; the nose tip (iBUG 31) the front-most point."""
    p = FM.landmarks(FM.mesh(identity, "neutral"))
    group = lambda g: p[[i for i, n in enumerate(NAMES) if n.startswith(g)]]
    assert group("right_brow")[:, 1].min() > group("right_eye")[:, 1].max()
    assert group("left_brow")[:, 1].min() > group("left_eye")[:, 1].max()
    assert group("right_eye")[:, 1].min() > group("nose_base")[:, 1].max()
    assert group("nose_base")[:, 1].min() > group("outer_lip")[:, 1].max()
    for side, sign in (("right", -1), ("left", 1)):
        assert np.all(sign * group(f"{side}_")[:, 0] > 0.005)
    assert np.all(np.abs(group("nose_bridge")[:, 0]) < 1e-3)
    assert np.argmax(p[:, 2]) == NAMES.index("nose_bridge_4")
    # outer lip corners at or outside the inner ones (they nearly meet on a closed mouth),
    # inner eye corners nearer the midline
    assert _p(p, "outer_lip_01")[0] < _p(p, "inner_lip_1")[0] + 0.001
    assert _p(p, "outer_lip_07")[0] > _p(p, "inner_lip_5")[0] - 0.001
    assert _p(p, "right_eye_4")[0] > _p(p, "right_eye_1")[0] and _p(p, "left_eye_1")[0] < _p(p, "left_eye_4")[0]


def test_landmarks_sit_in_anatomical_order():
    pts = FM.landmarks(FM.mesh("kenji", "neutral", subdivisions=0))
    y = lambda n: _p(pts, n)[1]
    assert y("left_brow_3") > y("left_eye_2") > y("nose_base_3") > y("outer_lip_04") > y("outer_lip_10") > y("jaw_09")
    assert y("jaw_09") < pts[:17, 1].min() + 0.002  # the chin is the lowest jaw point (flat within 2 mm)
    for side, sign in (("right", -1), ("left", 1)):
        assert all(sign * pts[i, 0] > 0 for i, n in enumerate(NAMES) if n.startswith(side))
    assert (
        _p(pts, "right_eye_1")[0] < _p(pts, "right_eye_4")[0] < 0 < _p(pts, "left_eye_1")[0] < _p(pts, "left_eye_4")[0]
    )


def test_landmarks_follow_identity_and_expression():
    neutral = FM.mesh("priya", "neutral")
    smile = FM.mesh("priya", "smile")
    a, b = FM.landmarks(neutral), FM.landmarks(smile)
    np.testing.assert_array_equal(a, neutral.vertices[FM.landmark_indices])
    for corner, sign in (("outer_lip_01", -1), ("outer_lip_07", 1)):
        move = _p(b, corner) - _p(a, corner)
        assert move[1] > 0.003 and sign * move[0] > 0.002  # mouth corners go up and out
    assert np.abs(_p(b, "nose_bridge_1") - _p(a, "nose_bridge_1")).max() < 5e-4
    other = FM.landmarks(FM.mesh("tunde", "neutral"))
    assert np.linalg.norm(other - a, axis=1).mean() > 0.002


@pytest.mark.parametrize(
    "identity, expression, azimuth",
    [("default", "neutral", 0.0), ("margaret", "smile", 30.0), ("amara", "surprise", -25.0)],
)
def test_projected_landmarks_land_on_the_rendered_vertex(renderer, identity, expression, azimuth):
    mesh = FM.mesh(identity, expression)
    az = np.radians(azimuth)
    cam = Camera(320, 320, look_at((0.5 * np.sin(az), 0.0, 0.5 * np.cos(az)), (0, 0, 0)), yfov=np.radians(24))
    res = renderer.render(mesh, cam, [DirectionalLight(direction=(0, 0, -1))], passes=("depth", "face_id"))
    pts = FM.landmarks(mesh)
    xy, visible = project_landmarks(pts, cam, res.depth, reach=0)  # the point's own pixel only
    assert visible.sum() >= 45
    rows, cols = np.rint(xy[visible, 1]).astype(int), np.rint(xy[visible, 0]).astype(int)
    assert np.all(res.face_id[rows, cols] >= 0)
    # the triangle drawn at each landmark's pixel is within a pixel's reach of the vertex
    tri = mesh.vertices[mesh.faces[res.face_id[rows, cols]]]
    dist = np.linalg.norm(tri - pts[visible, None, :], axis=2).min(axis=1)
    pixel = 2 * 0.5 * np.tan(np.radians(12)) / 320
    assert dist.max() < 3 * pixel
    _, depth = cam.project(pts[visible])
    np.testing.assert_allclose(res.depth[rows, cols], depth, atol=0.002)


def test_landmarks_hidden_behind_the_head_are_not_visible(renderer):
    mesh = FM.mesh("erik", "neutral")
    cam = Camera(200, 200, look_at((0.0, 0.0, -0.5), (0, 0, 0)), yfov=np.radians(30))  # from behind
    res = renderer.render(mesh, cam, [DirectionalLight(direction=(0, 0, 1))], passes=("depth",))
    _, visible = project_landmarks(FM.landmarks(mesh), cam, res.depth)
    assert not visible.any()
    _, in_frame = project_landmarks(FM.landmarks(mesh), cam)
    assert in_frame.all()


def test_bad_inputs_raise():
    cam = Camera(10, 10, look_at((0, 0, 1)), yfov=1.0)
    with pytest.raises(InputError, match="points"):
        project_landmarks(np.zeros((5, 2)), cam)
    with pytest.raises(InputError, match="depth"):
        project_landmarks(np.zeros((5, 3)), cam, np.zeros((3, 3)))
    with pytest.raises(InputError, match="vertices"):
        FM.landmarks(FM.mesh("erik").__class__(np.zeros((3, 3)), [[0, 1, 2]], np.zeros((3, 2)), np.ones((3, 3))))


@pytest.mark.gl
def test_jaw_points_on_the_outline_are_visible_in_the_demo_scene(renderer):
    """The outline lies on steep surface, where depth changes by millimetres from one pixel
    to the next: the visibility test looks one pixel around the point (``reach``), and the
    jaw counts as visible in the demo's frontal renders."""
    from eri3d.validate.groundtruth import Person, Studio

    studio = Studio(default_scene(256), support=False, texture_size=256)
    for identity in ("erik", "diego", "margaret", "kenji"):
        for expression in ("neutral", "smile"):
            shot = studio.shoot(Person(identity), expression)
            assert shot.visible[:17].all(), (identity, expression, np.flatnonzero(~shot.visible[:17]))


@pytest.mark.gl
def test_a_point_behind_the_drawn_surface_is_not_visible_even_with_reach(renderer):
    mesh = FM.mesh("erik", "neutral")
    scene = default_scene(256)
    res = scene.render(renderer, mesh, passes=("depth",))
    pts = FM.landmarks(mesh)
    _, visible = project_landmarks(pts, scene.camera, res.depth)
    assert visible[:17].all()
    eye = scene.camera.pose[:3, 3]
    ray = (pts - eye) / np.linalg.norm(pts - eye, axis=1, keepdims=True)
    _, behind = project_landmarks(pts + 0.01 * ray, scene.camera, res.depth)  # 1 cm behind, same pixel
    assert not behind[visible].any()


@pytest.mark.gl
@pytest.mark.slow
def test_the_68_landmarks_alone_give_the_papers_mapping(renderer):
    """A user with only a 68-point mark-up (no support points): Steps 2-5 run, and with the
    ERI B' is closer to the rendered truth than geometric warping alone in the smile's
    wrinkle region (measured +2.3 dB at the quick setting)."""
    from eri3d.app.demo import CASES, DemoSettings, run_case

    settings = DemoSettings.quick()
    studio = settings.studio(support=False)
    assert studio.point_names == IBUG68_NAMES
    (smile,) = [c for c in CASES if c.name == "smile"]
    out = run_case(studio, settings, smile, "lambert")
    (row,) = [s for s in out.scores if s.region == "expression"]
    assert row.pixels > 100
    assert row.psnr_eri > row.psnr_geometric + 1.0, row
