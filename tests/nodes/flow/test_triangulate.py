"""flow.triangulate_samples: hair that leaves the shell's tangent plane, seen by several views,
gets its 3D direction back where the tangent-plane lift cannot."""

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.flow import lift_to_shell, triangulate_samples, view_planes
from hairgraph.nodes.types import Strokes2D

TILT = np.radians(30.0)


def _angles(a, b):
    return np.degrees(np.arccos(np.clip((a * b).sum(axis=-1), -1, 1)))


def tilted_flow(spheres, points):
    """Down the meridians, tilted 30 degrees out of the sphere's tangent plane (outward)."""
    r = points / np.linalg.norm(points, axis=-1, keepdims=True)
    return np.cos(TILT) * spheres.flow(points) + np.sin(TILT) * r


def _strokes(spheres, n=4000, seed=4, half=1.5):
    """Short straight strokes along the tilted flow through shell points, drawn in every view
    that faces the point: the same 3D hair seen from several cameras."""
    rng = np.random.default_rng(seed)
    s = rng.standard_normal((n, 3))
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    s = s[(s[:, 1] > 0.1) & (s[:, 1] < 0.8)] * spheres.r_shell  # away from the pole and the cut
    v = tilted_flow(spheres, s)
    pts, counts, view_index = [], [], []
    for vi, (name, cam) in enumerate(spheres.cameras.items()):
        facing = (s * (cam.center / np.linalg.norm(cam.center))).sum(axis=1) / spheres.r_shell > 0.3
        for p, d in zip(s[facing], v[facing]):
            pts.append(cam.project(np.stack([p - half * d, p, p + half * d])))
            counts.append(3)
            view_index.append(vi)
    return Strokes2D(views=tuple(spheres.cameras), points=np.concatenate(pts).astype(np.float32),
                     counts=np.array(counts, np.int32), view_index=np.array(view_index, np.int32),
                     weights=np.ones(len(counts), np.float32), oriented=True)


def test_triangulation_recovers_hair_that_leaves_the_tangent_plane(spheres):
    strokes = _strokes(spheres)
    lifted = lift_to_shell(strokes, spheres.capture, spheres.shell, window=1)
    tri = triangulate_samples(strokes, spheres.capture, spheres.shell, radius=1.5, window=1)
    assert len(tri.positions) == len(lifted.positions)
    np.testing.assert_array_equal(tri.positions, lifted.positions)
    lift_err = _angles(lifted.directions, tilted_flow(spheres, lifted.positions.astype(np.float64)))
    tri_err = _angles(tri.directions, tilted_flow(spheres, tri.positions.astype(np.float64)))
    assert np.median(lift_err) > 10.0  # the tangent plane cannot hold a 30-degree tilt
    assert np.median(tri_err) < 5.0
    np.testing.assert_allclose(np.linalg.norm(tri.directions, axis=1), 1.0, atol=1e-5)


def test_a_single_view_keeps_the_tangent_plane_direction(spheres):
    strokes = _strokes(spheres, n=600)
    only = np.flatnonzero(strokes.view_index == 0)
    one = Strokes2D(strokes.views, strokes.points.reshape(-1, 3, 2)[only].reshape(-1, 2), strokes.counts[only],
                    strokes.view_index[only], strokes.weights[only], True)
    lifted = lift_to_shell(one, spheres.capture, spheres.shell, window=1)
    tri = triangulate_samples(one, spheres.capture, spheres.shell, radius=3.0, window=1)
    np.testing.assert_allclose(tri.directions, lifted.directions, atol=1e-6)


def test_view_planes_contain_the_ray_and_the_direction():
    rng = np.random.default_rng(0)
    ray, d = rng.standard_normal((50, 3)), rng.standard_normal((50, 3))
    m = view_planes(np.zeros((50, 3)), ray, d)
    np.testing.assert_allclose(np.linalg.norm(m, axis=1), 1.0)
    np.testing.assert_allclose((m * ray).sum(axis=1), 0, atol=1e-9)
    np.testing.assert_allclose((m * d).sum(axis=1), 0, atol=1e-9)


def test_errors(spheres):
    strokes = _strokes(spheres, n=50)
    unoriented = Strokes2D(strokes.views, strokes.points, strokes.counts, strokes.view_index, strokes.weights, False)
    with pytest.raises(NodeError, match="oriented"):
        triangulate_samples(unoriented, spheres.capture, spheres.shell)
    far = Strokes2D(strokes.views, strokes.points + 5000, strokes.counts, strokes.view_index, strokes.weights, True)
    with pytest.raises(NodeError, match="shell"):
        triangulate_samples(far, spheres.capture, spheres.shell)
