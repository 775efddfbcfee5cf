"""flow.surface_tensor: a wave field on a spherical shell recovered where eq 6 smooths it away."""

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.flow import principal_directions, surface_tensor, surface_voxels
from hairgraph.nodes.types import VOXEL_SURFACE, FlowSamples

WAVELENGTH, SWING = 20.0, np.radians(45.0)


def _angles(a, b):
    return np.degrees(np.arccos(np.clip((a * b).sum(axis=-1), -1, 1)))


def wave_flow(spheres, points):
    """Down the meridians, swung sideways by up to 45 degrees with a 20 mm wavelength in y."""
    down = spheres.flow(points)
    r = points / np.linalg.norm(points, axis=-1, keepdims=True)
    side = np.cross(r, down)
    swing = SWING * np.cos(2 * np.pi * points[..., 1:2] / WAVELENGTH)
    return np.cos(swing) * down + np.sin(swing) * side


def _wave_samples(spheres, n=60000, noise_deg=10.0, flips=0.0, seed=3):
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    p = p[p[:, 1] * spheres.r_shell >= spheres.y_cut]
    pos = p * spheres.r_shell
    d = wave_flow(spheres, pos) + np.radians(noise_deg) * rng.standard_normal((len(p), 3))
    d -= (d * p).sum(axis=1, keepdims=True) * p
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[rng.random(len(d)) < flips] *= -1  # direction signs got wrong (strokes oriented backwards)
    return FlowSamples(pos.astype(np.float32), d.astype(np.float32), rng.uniform(0.2, 1.0, len(p)).astype(np.float32))


def _error(spheres, field):
    grid = spheres.grid
    idx = np.argwhere((grid.labels & VOXEL_SURFACE) != 0)
    c = grid.centers(idx)
    away = c[:, 1] < spheres.r_shell - 8  # the pole, where the meridians meet
    return _angles(field.vectors[tuple(idx.T)][away], wave_flow(spheres, c[away]))


def test_a_small_radius_keeps_the_waves_that_eq6_averages_away(spheres):
    samples = _wave_samples(spheres)
    eq6 = np.median(_error(spheres, surface_voxels(samples, spheres.grid, radius=10.0)))
    fine = _error(spheres, surface_tensor(samples, spheres.grid, radius=2.0, max_radius=10.0))
    assert eq6 > 20.0
    assert np.median(fine) < 8.0
    assert np.percentile(fine, 90) < 20.0


def test_the_tensor_ignores_sign_flips_that_pull_the_mean(spheres):
    samples = _wave_samples(spheres, flips=0.3)
    mean = _error(spheres, surface_tensor(samples, spheres.grid, radius=2.0, estimate="mean"))
    tensor = _error(spheres, surface_tensor(samples, spheres.grid, radius=2.0, estimate="tensor"))
    assert np.median(tensor) < 10.0
    assert np.percentile(tensor, 90) < np.percentile(mean, 90)


def test_the_radius_grows_only_where_samples_are_few(spheres):
    """Sparse samples on one side: the voxels there reach out further and still get the flow."""
    s = _wave_samples(spheres, noise_deg=5.0)
    keep = (s.positions[:, 0] < 0) | (np.random.default_rng(0).random(len(s.weights)) < 0.05)
    sparse = FlowSamples(s.positions[keep], s.directions[keep], s.weights[keep])
    field = surface_tensor(sparse, spheres.grid, radius=2.0, max_radius=10.0, min_weight=3.0)
    err = _error(spheres, field)
    assert np.median(err) < 12.0
    np.testing.assert_allclose(np.linalg.norm(field.vectors[field.defined], axis=1), 1.0, atol=1e-5)


def test_principal_directions_by_hand():
    d = np.array([[1.0, 0, 0], [-1.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]])
    t = np.array([[np.sum(d[:, a] * d[:, b]) for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))]])
    axis, coherence = principal_directions(t, d.sum(axis=0, keepdims=True))
    np.testing.assert_allclose(axis[0], [1, 0, 0], atol=1e-9)  # signed by the mean (+x)
    np.testing.assert_allclose(coherence, [(3 - 1) / (3 + 1)])


def test_errors(spheres):
    empty = FlowSamples(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), np.zeros(0, np.float32))
    with pytest.raises(NodeError, match="no usable"):
        surface_tensor(empty, spheres.grid)
    s = _wave_samples(spheres, n=100)
    with pytest.raises(NodeError, match="max_radius"):
        surface_tensor(s, spheres.grid, radius=5.0, max_radius=2.0)
    with pytest.raises(NodeError, match="weights"):
        surface_tensor(FlowSamples(s.positions, s.directions, s.weights[:3]), spheres.grid)
