"""Landmarks: 68 named points that follow the face and project where the renderer draws them."""

import numpy as np
import pytest

from eri3d.errors import InputError
from eri3d.faces import load_face_model
from eri3d.faces.landmarks import project_landmarks
from eri3d.geometry.camera import Camera, look_at
from eri3d.render import DirectionalLight

FM = load_face_model()
NAMES = list(FM.landmark_names)


def _p(points, name):
    return points[NAMES.index(name)]


def test_at_least_sixty_named_distinct_landmarks():
    assert len(NAMES) >= 60 and len(set(NAMES)) == len(NAMES)
    assert len(set(FM.landmark_indices.tolist())) == len(NAMES)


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
    xy, visible = project_landmarks(pts, cam, res.depth)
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
