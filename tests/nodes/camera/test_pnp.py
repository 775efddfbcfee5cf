"""Camera pose from landmarks: accuracy at the paper's set-up, RANSAC, degenerate sets, the node."""

import dataclasses

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.camera import look_at, reprojection_rms, solve_pnp, solve_pnp_node
from hairgraph.nodes.mesh import mesh_from_arrays
from hairgraph.nodes.types import Capture, Image, View

WIDTH, HEIGHT = 2592, 1944  # the paper's photographs
DISTANCE = 1800.0  # mm: far enough to be nearly orthographic (depth varies by +-6 %)
FOCAL = 13000.0  # px: a 250 mm head fills the 1944 px frame, as in the paper
DIST = np.array([-0.02, 0.01, 0.0, 0.0])


def _head_landmarks(n=30, seed=0):
    """Well-spread points on a head-sized ellipsoid (semi-axes 75, 110, 95 mm)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * [75.0, 110.0, 95.0] + [0.0, 1650.0, 0.0]


def _cameras():
    """The paper's five views: front, left, right, back and top, DISTANCE away."""
    head = np.array([0.0, 1650.0, 0.0])
    eyes = [([0, 0, 1], [0, 1, 0]), ([-1, 0.04, 0], [0, 1, 0]), ([1, -0.04, 0], [0, 1, 0]),
            ([0.08, 0, -1], [0, 1, 0]), ([0, 1, 0.02], [0, 0, -1])]
    return [look_at(head + DISTANCE * np.array(e, float) / np.linalg.norm(e), head, up, focal_px=FOCAL, width=WIDTH, height=HEIGHT,
                    dist=DIST) for e, up in eyes]


def _rotation_error_deg(Ra, Rb):
    c = (np.trace(Ra.T @ Rb) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


@pytest.mark.parametrize("seed", range(4))
def test_recovers_paper_cameras_under_half_pixel_noise(seed):
    # 30 landmarks (thread knots, eyes, nose, mouth); the error is noise-limited: at this
    # distance a rotation of the camera about the head trades against its sideways position
    rng = np.random.default_rng(100 + seed)
    for truth in _cameras():
        X = _head_landmarks(30, seed)
        uv = truth.project(X) + rng.normal(0, 0.5, (len(X), 2))
        assert np.all((uv >= 0) & (uv < [WIDTH, HEIGHT]))
        cam, rms = solve_pnp(truth.K, truth.dist, X, uv, WIDTH, HEIGHT)
        assert rms < 1.0
        assert rms == pytest.approx(reprojection_rms(cam, X, uv))
        assert np.linalg.norm(cam.center - truth.center) < 2.0
        assert _rotation_error_deg(cam.R, truth.R) < 0.5
        assert (cam.width, cam.height) == (WIDTH, HEIGHT)
        np.testing.assert_array_equal(cam.K, truth.K)


def test_ransac_rejects_outliers():
    truth = _cameras()[0]
    rng = np.random.default_rng(5)
    X = _head_landmarks(30, 3)
    uv = truth.project(X) + rng.normal(0, 0.5, (len(X), 2))
    uv[[2, 7, 11]] += [[80, -40], [-60, 90], [120, 30]]  # three mislabelled landmarks
    plain, plain_rms = solve_pnp(truth.K, truth.dist, X, uv, WIDTH, HEIGHT)
    robust, rms = solve_pnp(truth.K, truth.dist, X, uv, WIDTH, HEIGHT, ransac=True)
    assert plain_rms > 10
    assert rms < 1.0
    assert np.linalg.norm(robust.center - truth.center) < 2.0
    assert _rotation_error_deg(robust.R, truth.R) < 0.5


def test_planar_landmarks_are_fine():
    truth = look_at([0, 0, 600], [0, 0, 0], focal_px=1500, width=1000, height=800)
    X = np.c_[np.random.default_rng(0).uniform(-60, 60, (8, 2)), np.zeros(8)]
    cam, rms = solve_pnp(truth.K, None, X, truth.project(X), 1000, 800)
    assert rms < 1e-6
    np.testing.assert_allclose(cam.center, truth.center, atol=1e-3)


@pytest.mark.parametrize("case, message", [
    ("three", "at least 4 landmarks"),
    ("collinear", "collinear"),
    ("coincident_2d", "2D landmarks are degenerate"),
    ("nan", "finite"),
    ("mismatch", "matching"),
])
def test_degenerate_landmark_sets_are_clear_errors(case, message):
    truth = _cameras()[0]
    X = _head_landmarks(8)
    uv = truth.project(X)
    if case == "three":
        X, uv = X[:3], uv[:3]
    elif case == "collinear":
        X = np.outer(np.linspace(0, 1, 8), [10.0, 20.0, 5.0]) + [0, 1650, 0]
        uv = truth.project(X) + np.random.default_rng(0).normal(0, 0.5, (8, 2))
    elif case == "coincident_2d":
        uv = np.tile(uv[:1], (len(uv), 1))
    elif case == "nan":
        X[3, 1] = np.nan
    elif case == "mismatch":
        uv = uv[:-1]
    with pytest.raises(NodeError, match=message) as e:
        solve_pnp(truth.K, truth.dist, X, uv, WIDTH, HEIGHT, where="capture.json views[0]: ")
    assert "views[0]" in str(e.value)


def test_bad_intrinsics_are_clear_errors():
    X = _head_landmarks(8)
    with pytest.raises(NodeError, match="K must be"):
        solve_pnp(np.eye(2), None, X, X[:, :2], WIDTH, HEIGHT)
    with pytest.raises(NodeError, match="dist must"):
        solve_pnp(np.eye(3), [0.1, 0.2, 0.3], X, X[:, :2], WIDTH, HEIGHT)


def test_node_solves_the_landmarked_views_of_a_capture():
    cams = _cameras()[:2]
    names = [f"lm{i}" for i in range(30)]
    X = _head_landmarks(30, 7)
    rng = np.random.default_rng(9)
    image = Image(np.zeros((4, 4, 3), np.float32))
    wrong = look_at([0, 1650, 900], [0, 1650, 0], focal_px=FOCAL, width=WIDTH, height=HEIGHT, dist=DIST)
    views = (
        View("front", image, dataclasses.replace(wrong),  # pose to be solved from landmarks
             landmarks={n: tuple(p) for n, p in zip(names, cams[0].project(X) + rng.normal(0, 0.5, (30, 2)))}),
        View("left", image, cams[1]),  # a full camera: kept
    )
    tetra = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    capture = Capture(views, tetra, tetra, None, np.zeros((0, 3)), "front", np.zeros((0, 2)),
                      {n: tuple(p) for n, p in zip(names, X)})
    out = solve_pnp_node(capture)
    assert set(out.errors) == {"front"} and out.errors["front"] < 1.0
    assert np.linalg.norm(out.capture.view("front").camera.center - cams[0].center) < 2.0
    assert out.capture.view("left").camera is cams[1]
    bare = dataclasses.replace(capture, views=(views[1],))
    with pytest.raises(NodeError, match="no view has 2D landmarks"):
        solve_pnp_node(bare)
