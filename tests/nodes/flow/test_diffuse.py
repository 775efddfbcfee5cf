"""flow.diffuse_inward: a Laplace interior that keeps the boundary values and is harmonic inside."""

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.flow import diffuse_inward, laplace_fill
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_SCALP, VOXEL_SURFACE, FlowField


def _angles(a, b):
    return np.degrees(np.arccos(np.clip((a * b).sum(axis=-1), -1, 1)))


def test_laplace_fill_reproduces_a_linear_function_in_a_slab():
    """Dirichlet at x = 0 and x = 9, no flux elsewhere: the harmonic fill is linear in x."""
    hair = np.ones((10, 6, 5), bool)
    fixed = np.zeros_like(hair)
    fixed[0], fixed[-1] = True, True
    values = np.zeros(hair.shape + (2,))
    values[0, ..., 0], values[-1, ..., 0] = 1.0, 10.0
    values[0, ..., 1], values[-1, ..., 1] = -2.0, -2.0
    out, iterations, converged = laplace_fill(hair, fixed, values, tolerance=1e-10)
    assert converged and iterations > 0
    expected = 1.0 + np.arange(10) * 1.0
    np.testing.assert_allclose(out[..., 0], np.broadcast_to(expected[:, None, None], hair.shape), atol=1e-6)
    np.testing.assert_allclose(out[..., 1], -2.0, atol=1e-6)
    np.testing.assert_array_equal(out[fixed], values[fixed])  # boundary values kept


def test_laplace_fill_is_harmonic_and_leaves_cut_off_parts_at_the_nearest_value():
    rng = np.random.default_rng(0)
    hair = np.zeros((14, 14, 14), bool)
    hair[1:13, 1:13, 1:13] = True
    fixed = hair & ~np.pad(np.ones((10, 10, 10), bool), 2)  # the outer two layers
    values = rng.standard_normal(hair.shape + (1,))
    island = (slice(6, 8),) * 3
    hair_island = hair.copy()
    hair_island[5:9, 5:9, 5:9] = False
    hair_island[island] = True  # a pocket with no path to the fixed voxels
    out, _, converged = laplace_fill(hair_island, fixed, values, tolerance=1e-10)
    assert converged
    free = hair_island & ~fixed
    free[island] = False
    i = np.argwhere(free)
    # the mean of the hair neighbours equals the value at every solved voxel
    total, count = np.zeros((len(i), 1)), np.zeros((len(i), 1))
    for o in np.vstack([np.eye(3, dtype=int), -np.eye(3, dtype=int)]):
        j = tuple((i + o).T)
        inside = hair_island[j][:, None]
        total += np.where(inside, out[j], 0)
        count += inside
    np.testing.assert_allclose(out[tuple(i.T)], total / count, atol=1e-7)
    from scipy import ndimage

    _, near = ndimage.distance_transform_edt(~fixed, return_indices=True)
    pocket = np.zeros_like(hair)
    pocket[island] = True
    src = tuple(near[a][pocket] for a in range(3))
    np.testing.assert_array_equal(out[pocket], values[src])  # the pocket: each its nearest fixed value


def test_diffuse_inward_keeps_the_surface_and_fills_every_hair_voxel(spheres):
    grid = spheres.grid
    hair = (grid.labels & VOXEL_HAIR) != 0
    surface = np.argwhere((grid.labels & VOXEL_SURFACE) != 0)
    c = grid.centers(surface)
    vectors = np.zeros(grid.shape + (3,), np.float32)
    vectors[tuple(surface.T)] = spheres.flow(c)
    defined = np.zeros(grid.shape, bool)
    defined[tuple(surface.T)] = True
    full = diffuse_inward(FlowField(grid, vectors, defined))
    assert full.defined[hair].all() and not full.defined[~hair].any()
    np.testing.assert_allclose(np.linalg.norm(full.vectors[hair], axis=1), 1.0, atol=1e-5)
    given = vectors[tuple(surface.T)]
    kept = np.linalg.norm(given, axis=1) > 0  # the pole voxel has no meridian: it is filled
    np.testing.assert_allclose(full.vectors[tuple(surface.T)][kept], given[kept], atol=1e-6)
    # the meridian flow is the same at every radius: the blend keeps it away from the pole
    idx = np.argwhere(hair)
    p = grid.centers(idx)
    away = p[:, 1] < np.linalg.norm(p, axis=1) * 0.8
    assert np.median(_angles(full.vectors[tuple(idx.T)][away], spheres.flow(p[away]))) < 3.0


def test_the_interior_blends_two_surface_flows_smoothly(spheres):
    """Surface flow +z in the east half, +x in the west: inside, the blend turns gradually
    (an angle between the two), where copying along the normal would jump."""
    grid = spheres.grid
    surface = np.argwhere((grid.labels & VOXEL_SURFACE) != 0)
    c = grid.centers(surface)
    vectors = np.zeros(grid.shape + (3,), np.float32)
    vectors[tuple(surface.T)] = np.where((c[:, 0] > 0)[:, None], [0, 0, 1.0], [1.0, 0, 0])
    defined = np.zeros(grid.shape, bool)
    defined[tuple(surface.T)] = True
    full = diffuse_inward(FlowField(grid, vectors, defined))
    hair = np.argwhere(((grid.labels & VOXEL_HAIR) != 0) & ~defined)
    p = grid.centers(hair)
    mid = (np.abs(p[:, 0]) < 1.0) & (p[:, 1] > 5)  # on the dividing plane, inside
    v = full.vectors[tuple(hair[mid].T)]
    angle_to_z = _angles(v, np.array([0, 0, 1.0]))
    assert np.all((angle_to_z > 10) & (angle_to_z < 80))  # neither side's flow: a blend
    assert 30 < np.median(angle_to_z) < 70


def test_scalp_tangent_removes_the_normal_component(spheres):
    grid = spheres.grid
    surface = np.argwhere((grid.labels & VOXEL_SURFACE) != 0)
    vectors = np.zeros(grid.shape + (3,), np.float32)
    c = grid.centers(surface)
    vectors[tuple(surface.T)] = 0.6 * spheres.flow(c) - 0.8 * c / np.linalg.norm(c, axis=1, keepdims=True)
    defined = np.zeros(grid.shape, bool)
    defined[tuple(surface.T)] = True
    full = diffuse_inward(FlowField(grid, vectors, defined), scalp="tangent")
    scalp = np.argwhere(((grid.labels & VOXEL_SCALP) != 0) & ~defined)
    n = grid.normals[tuple(scalp.T)]
    assert np.abs((full.vectors[tuple(scalp.T)] * n).sum(axis=1)).max() < 1e-5


def test_errors(spheres):
    grid = spheres.grid
    with pytest.raises(NodeError, match="no defined"):
        diffuse_inward(FlowField(grid, np.zeros(grid.shape + (3,), np.float32), np.zeros(grid.shape, bool)))
    with pytest.raises(NodeError, match="shape"):
        diffuse_inward(FlowField(grid, np.zeros((3, 3, 3, 3), np.float32), (grid.labels & VOXEL_HAIR) != 0))


def test_coarse_grids_only_change_the_start():
    """levels > 1 starts from coarser solutions; the converged answer is the same."""
    rng = np.random.default_rng(2)
    hair = np.zeros((24, 20, 18), bool)
    hair[2:22, 2:18, 2:16] = True
    hair[8:12, 6:14, 5:12] = False  # a hole (the head)
    fixed = hair & ~np.pad(np.ones((16, 12, 10), bool), ((4, 4), (4, 4), (4, 4)))
    values = rng.standard_normal(hair.shape + (3,))
    one, _, ok1 = laplace_fill(hair, fixed, values, tolerance=1e-10, max_iterations=2000, levels=1)
    three, _, ok3 = laplace_fill(hair, fixed, values, tolerance=1e-10, max_iterations=2000, levels=3)
    assert ok1 and ok3
    np.testing.assert_allclose(three[hair], one[hair], atol=1e-6)
