"""Camera.project / rays / unproject (nodes/types.py) against OpenCV, and look_at."""

import cv2
import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.types import Camera

DIST = np.array([-0.12, 0.05, 0.001, -0.0015, -0.01])


def _camera(dist=DIST):
    cam = look_at([300.0, 150.0, 900.0], [0.0, 20.0, 0.0], [0.0, 1.0, 0.0], focal_px=1400.0, width=1280,
                  height=960, dist=dist)
    K = cam.K.copy()
    K[0, 2], K[1, 2], K[1, 1] = 650.3, 470.9, 1395.0  # off-centre, non-square
    return Camera(K, cam.dist, cam.R, cam.t, cam.width, cam.height)


def _points(n=200, seed=0):
    return np.random.default_rng(seed).uniform(-150, 150, (n, 3))


@pytest.mark.parametrize("dist", [np.zeros(0), DIST[:4], DIST])
def test_project_matches_opencv(dist):
    cam = _camera(dist)
    X = _points()
    rvec = cv2.Rodrigues(cam.R)[0]
    expected = cv2.projectPoints(X, rvec, cam.t, cam.K, dist)[0].reshape(-1, 2)
    np.testing.assert_allclose(cam.project(X), expected, atol=1e-9)


def test_points_behind_the_camera_project_to_nan():
    cam = _camera()
    behind = cam.center + 2 * (cam.center - np.array([0.0, 20.0, 0.0]))
    uv = cam.project(np.array([[0.0, 20.0, 0.0], behind]))
    assert np.all(np.isfinite(uv[0])) and np.all(np.isnan(uv[1]))


def test_rays_and_unproject_match_opencv_undistort():
    cam = _camera()
    X = _points(seed=1)
    uv = cam.project(X)
    normalised = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist,
                                     criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)).reshape(-1, 2)
    origins, dirs = cam.rays(uv)
    np.testing.assert_allclose(origins, np.tile(cam.center, (len(X), 1)))
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    d_cam = dirs @ cam.R.T
    np.testing.assert_allclose(d_cam[:, :2] / d_cam[:, 2:], normalised, atol=1e-7)
    # the ray through a point's pixel passes through the point
    to_point = X - origins
    along = np.einsum("ij,ij->i", to_point, dirs)
    np.testing.assert_allclose(np.linalg.norm(to_point - along[:, None] * dirs, axis=1), 0, atol=1e-5)
    # unproject at the true depth gives the point back
    depth = cam.to_camera(X)[:, 2]
    np.testing.assert_allclose(cam.unproject(uv, depth), X, atol=1e-5)


def test_look_at_follows_opencv_convention():
    cam = look_at([0, 0, 1000], [0, 0, 0], [0, 1, 0], focal_px=1000, width=641, height=481)
    np.testing.assert_allclose(cam.center, [0, 0, 1000])
    np.testing.assert_allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(cam.R) == pytest.approx(1.0)
    np.testing.assert_allclose(cam.R[2], [0, 0, -1])  # looks along -Z
    # +X appears to the right, +Y (up) appears higher in the image (smaller v)
    uv = cam.project(np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]]))
    np.testing.assert_allclose(uv, [[320, 240], [330, 240], [320, 230]])


@pytest.mark.parametrize("eye, target, up", [
    ([0, 0, 0], [0, 0, 0], [0, 1, 0]),
    ([0, 10, 0], [0, 0, 0], [0, 1, 0]),
])
def test_look_at_rejects_degenerate_placements(eye, target, up):
    with pytest.raises(NodeError):
        look_at(eye, target, up, focal_px=100, width=10, height=10)
