"""flow.surface_voxels (eq 6) and flow.propagate_inward on a spherical hair region."""

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.flow import propagate_inward, surface_voxels
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_SURFACE, FlowField, FlowSamples


def _angles(a, b):
    return np.degrees(np.arccos(np.clip((a * b).sum(axis=-1), -1, 1)))


def _shell_samples(spheres, n=20000, noise_deg=15.0, cap=None, seed=1):
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    p = p[p[:, 1] * spheres.r_shell >= spheres.y_cut]
    if cap is not None:
        p = p[p[:, 1] >= cap]
    pos = p * spheres.r_shell
    w = spheres.flow(pos)
    d = w + np.radians(noise_deg) * rng.standard_normal(w.shape)  # noisy observations
    d -= (d * p).sum(axis=1, keepdims=True) * p
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return FlowSamples(pos.astype(np.float32), d.astype(np.float32), rng.uniform(0.2, 1.0, len(p)).astype(np.float32))


def _surface_idx(grid):
    return np.argwhere((grid.labels & VOXEL_SURFACE) != 0)


def test_eq6_reproduces_the_analytic_flow_on_the_surface(spheres):
    field = surface_voxels(_shell_samples(spheres), spheres.grid, radius=10.0)
    idx = _surface_idx(spheres.grid)
    assert field.defined[tuple(idx.T)].all()
    assert field.defined.sum() == len(idx)  # nothing inside yet
    got = field.vectors[tuple(idx.T)]
    truth = spheres.flow(spheres.grid.centers(idx))
    err = _angles(got, truth)
    top = spheres.grid.centers(idx)[:, 1] > spheres.r_shell - 5  # the pole, where the flow is singular
    assert np.median(err[~top]) < 5.0
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-5)


def test_eq6_is_the_weighted_mean_within_r(spheres):
    """One voxel checked by hand: the mean of the samples within r, weighted."""
    samples = _shell_samples(spheres, n=3000, noise_deg=40.0)
    field = surface_voxels(samples, spheres.grid, radius=6.0)
    grid = spheres.grid
    idx = _surface_idx(grid)
    v = idx[np.argmin(np.abs(grid.centers(idx)[:, 1] - 10) + np.abs(grid.centers(idx)[:, 0]))]
    c = grid.centers(v[None])[0]
    # samples are merged per voxel before the ball query: repeat that merge here
    key = grid.index_of(samples.positions)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    w = samples.weights.astype(np.float64)
    m = inv.max() + 1
    mean_pos = np.stack([np.bincount(inv, w * samples.positions[:, k], m) for k in range(3)], 1) / np.bincount(inv, w, m)[:, None]
    near = np.linalg.norm(mean_pos - c, axis=1) <= 6.0
    expected = (w[:, None] * samples.directions)[near[inv]].sum(axis=0)
    expected /= np.linalg.norm(expected)
    assert _angles(field.vectors[tuple(v)], expected) < 0.01


def test_unseen_surface_is_filled_from_neighbours(spheres):
    samples = _shell_samples(spheres, cap=0.3, noise_deg=5.0)  # only the top is observed
    field = surface_voxels(samples, spheres.grid, radius=5.0)
    idx = _surface_idx(spheres.grid)
    assert field.defined[tuple(idx.T)].all()
    np.testing.assert_allclose(np.linalg.norm(field.vectors[tuple(idx.T)], axis=1), 1.0, atol=1e-5)


def test_propagate_inward_fills_every_hair_voxel(spheres):
    grid = spheres.grid
    field = propagate_inward(surface_voxels(_shell_samples(spheres), grid))
    hair = (grid.labels & VOXEL_HAIR) != 0
    assert field.defined[hair].all()  # 100 % of hair voxels
    assert not field.defined[~hair].any()
    np.testing.assert_allclose(np.linalg.norm(field.vectors[hair], axis=1), 1.0, atol=1e-5)
    # the meridian flow does not change along the radius: the copies along N keep it
    idx = np.argwhere(hair)
    c = grid.centers(idx)
    away = c[:, 1] < np.linalg.norm(c, axis=1) * 0.8  # not near the pole
    err = _angles(field.vectors[tuple(idx.T)], spheres.flow(c))
    assert np.median(err[away]) < 5.0


def test_propagation_copies_along_the_normal(spheres):
    """A surface flow that differs per meridian reaches the inside on the same meridian."""
    grid = spheres.grid
    idx = _surface_idx(grid)
    vectors = np.zeros(grid.shape + (3,), np.float32)
    c = grid.centers(idx)
    east = (c[:, 0] > 0)
    vectors[tuple(idx.T)] = np.where(east[:, None], [0, 0, 1.0], [0, 0, -1.0])
    defined = np.zeros(grid.shape, bool)
    defined[tuple(idx.T)] = True
    full = propagate_inward(FlowField(grid, vectors, defined))
    hair = np.argwhere((grid.labels & VOXEL_HAIR) != 0)
    h = grid.centers(hair)
    clear = np.abs(h[:, 0]) > 4  # away from the dividing plane
    z = full.vectors[tuple(hair.T)][:, 2]
    assert np.all(np.sign(z[clear]) == np.sign(h[clear, 0]))


def test_pockets_without_a_path_still_get_a_flow(spheres):
    """Hair voxels cut off from every filled voxel take the nearest filled vector."""
    import dataclasses

    grid = spheres.grid
    labels = grid.labels.copy()
    centre = np.array(grid.shape) // 2
    pocket = tuple(slice(c - 1, c + 2) for c in centre)  # a 3^3 island inside the head
    labels[pocket] = VOXEL_HAIR
    island = dataclasses.replace(grid, labels=labels)
    idx = _surface_idx(grid)
    defined = np.zeros(grid.shape, bool)
    defined[tuple(idx.T)] = True
    vectors = np.zeros(grid.shape + (3,), np.float32)
    vectors[tuple(idx.T)] = [1, 0, 0]
    full = propagate_inward(FlowField(island, vectors, defined))
    hair = (labels & VOXEL_HAIR) != 0
    assert full.defined[hair].all()
    np.testing.assert_allclose(full.vectors[hair], np.tile([1, 0, 0], (hair.sum(), 1)))


def test_errors(spheres):
    empty = FlowSamples(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), np.zeros(0, np.float32))
    with pytest.raises(NodeError):
        surface_voxels(empty, spheres.grid)
    grid = spheres.grid
    with pytest.raises(NodeError):
        propagate_inward(FlowField(grid, np.zeros(grid.shape + (3,), np.float32), np.zeros(grid.shape, bool)))
