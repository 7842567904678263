import numpy as np
import pytest

from eri3d.errors import InputError
from eri3d.geometry.camera import Camera, look_at


def test_look_at_pose_is_rigid_and_looks_at_target():
    pose = look_at([0.3, 0.2, 1.0], target=[0.0, 0.05, 0.0])
    R = pose[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    forward = -R[:, 2]
    to_target = np.array([0.0, 0.05, 0.0]) - pose[:3, 3]
    np.testing.assert_allclose(forward, to_target / np.linalg.norm(to_target), atol=1e-12)


@pytest.mark.parametrize("kind", ["perspective", "orthographic"])
def test_target_projects_to_image_centre(kind):
    kw = {"yfov": 0.6} if kind == "perspective" else {"ortho_half_height": 0.15}
    cam = Camera(64, 48, pose=look_at([0.0, 0.0, 1.0]), **kw)
    xy, depth = cam.project([[0.0, 0.0, 0.0]])
    # Image spans [-0.5, W - 0.5], so its centre is ((W - 1) / 2, (H - 1) / 2).
    np.testing.assert_allclose(xy, [[31.5, 23.5]], atol=1e-9)
    np.testing.assert_allclose(depth, [1.0], atol=1e-12)


def test_perspective_projection_matches_pinhole_formula():
    cam = Camera(200, 100, pose=np.eye(4), yfov=np.deg2rad(40))
    f = 0.5 * cam.height / np.tan(cam.yfov / 2)  # focal length in pixels
    pts = np.array([[0.1, 0.05, -2.0], [-0.3, -0.2, -1.5]])
    xy, depth = cam.project(pts)
    expect_x = (cam.width - 1) / 2 + f * pts[:, 0] / -pts[:, 2]
    expect_y = (cam.height - 1) / 2 - f * pts[:, 1] / -pts[:, 2]
    np.testing.assert_allclose(xy[:, 0], expect_x, rtol=1e-12)
    np.testing.assert_allclose(xy[:, 1], expect_y, rtol=1e-12)
    np.testing.assert_allclose(depth, [2.0, 1.5])


def test_orthographic_projection_is_affine_with_square_pixels():
    cam = Camera(120, 60, pose=np.eye(4), ortho_half_height=0.3)
    xy, _ = cam.project([[0.0, 0.0, -1.0], [0.1, 0.1, -5.0]])
    px_per_m = cam.height / (2 * 0.3)
    np.testing.assert_allclose(xy[1] - xy[0], [0.1 * px_per_m, -0.1 * px_per_m], rtol=1e-12)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"width": 0, "height": 10, "yfov": 0.5}, "width"),
        ({"width": 10, "height": 10}, "exactly one of"),
        ({"width": 10, "height": 10, "yfov": 0.5, "ortho_half_height": 1.0}, "exactly one of"),
        ({"width": 10, "height": 10, "yfov": 4.0}, "yfov"),
        ({"width": 10, "height": 10, "yfov": 0.5, "pose": np.full((4, 4), np.nan)}, "pose"),
        ({"width": 10, "height": 10, "yfov": 0.5, "znear": 2.0, "zfar": 1.0}, "znear"),
    ],
)
def test_bad_camera_arguments_are_named(kwargs, message):
    with pytest.raises(InputError, match=message):
        Camera(**kwargs)


def test_look_at_rejects_degenerate_input():
    with pytest.raises(InputError, match="differ"):
        look_at([0, 0, 0], target=[0, 0, 0])
    with pytest.raises(InputError, match="parallel"):
        look_at([0, 1, 0], target=[0, 0, 0], up=[0, 1, 0])
