"""Inside tests: voxelize_solid and inside_mesh against analytic solids."""

import numpy as np
import pytest

from hairgraph.nodes.mesh import mesh_from_arrays
from hairgraph.nodes.voxels import capped_triangles, inside_mesh, voxelize_solid

from meshes import icosphere


def box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    v = lo + corners * (hi - lo)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return mesh_from_arrays(v, f)


def grid_centers(origin, edge, shape):
    idx = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), -1)
    return np.asarray(origin) + edge * idx


def test_box_is_voxelised_exactly():
    m = box((-10, -5, -3), (10, 5, 3))
    solid = voxelize_solid(m, (-11.5, -6.5, -4.5), 1.0, (23, 13, 9))
    c = grid_centers((-11.5, -6.5, -4.5), 1.0, (23, 13, 9))
    expected = np.all(np.abs(c) < [10, 5, 3], axis=-1)
    assert solid.sum() == 20 * 10 * 6
    assert np.array_equal(solid, expected)


def test_sphere_volume_and_voxels_match_the_analytic_ball():
    r = 60.0
    m = icosphere(r, 6)
    origin, edge, shape = (-64.0, -64.0, -64.0), 1.0, (129, 129, 129)
    solid = voxelize_solid(m, origin, edge, shape)
    assert solid.sum() * edge ** 3 == pytest.approx(4 / 3 * np.pi * r ** 3, rel=0.005)
    d = np.linalg.norm(grid_centers(origin, edge, shape), axis=-1)
    far = np.abs(d - r) > 0.2  # the icosphere lies within 0.1 mm of the sphere
    assert np.array_equal(solid[far], (d < r)[far])


def test_vertices_on_voxel_centres_do_not_break_parity():
    # every vertex of this box sits exactly on a voxel centre, so rays meet edges and corners
    m = box((0, 0, 0), (4, 4, 4))
    solid = voxelize_solid(m, (-1, -1, -1), 1.0, (7, 7, 7))
    inner = solid[2:5, 2:5, 2:5]
    assert inner.all()
    outside = solid.copy()
    outside[1:6, 1:6, 1:6] = False
    assert not outside.any()


def test_open_mesh_is_capped_and_winding_does_not_matter():
    m = icosphere(50, 5)
    keep = m.vertices[m.faces].mean(axis=1)[:, 1] > -20  # cut the bottom off: an open bowl
    opened = mesh_from_arrays(m.vertices, m.faces[keep])
    inward = mesh_from_arrays(m.vertices, m.faces[keep][:, ::-1])
    mixed_faces = m.faces[keep].copy()
    flip = np.random.default_rng(0).random(len(mixed_faces)) < 0.5
    mixed_faces[flip] = mixed_faces[flip][:, ::-1]  # half the faces, the rim's included, wound inward
    mixed = mesh_from_arrays(m.vertices, mixed_faces)
    origin, edge, shape = (-52.0, -52.0, -52.0), 1.0, (105, 105, 105)
    a = voxelize_solid(opened, origin, edge, shape)
    assert np.array_equal(a, voxelize_solid(inward, origin, edge, shape))
    assert np.array_equal(a, voxelize_solid(mixed, origin, edge, shape))
    # the rim (faces kept down to y = -20, so the rim is within one face of it) is closed by
    # a nearly flat fan: inside above the rim, outside below it
    c = grid_centers(origin, edge, shape)
    d = np.linalg.norm(c, axis=-1)
    assert a[(d < 48) & (c[..., 1] > -15)].all()
    assert not a[(d > 51) | (c[..., 1] < -25)].any()
    assert a.sum() > 0.9 * 4 / 3 * np.pi * 50 ** 3 * 0.5


def test_unwelded_triangles_are_not_taken_for_holes():
    m = icosphere(30, 4)
    soup = m.vertices[m.faces].reshape(-1, 3)
    split = mesh_from_arrays(soup, np.arange(len(soup)).reshape(-1, 3))
    assert len(capped_triangles(split)) == len(m.faces)
    origin, shape = (-32.0, -32.0, -32.0), (65, 65, 65)
    assert np.array_equal(voxelize_solid(split, origin, 1.0, shape), voxelize_solid(m, origin, 1.0, shape))


def test_inside_mesh_matches_the_ball_and_the_voxeliser():
    r = 40.0
    m = icosphere(r, 5)
    pts = np.random.default_rng(3).uniform(-50, 50, (20000, 3))
    d = np.linalg.norm(pts, axis=1)
    far = np.abs(d - r) > 0.5
    got = inside_mesh(m, pts)
    assert np.array_equal(got[far], (d < r)[far])
    # small chunks give the same answer, on one thread or shared among three
    assert np.array_equal(inside_mesh(m, pts, chunk=1000, workers=1), got)
    assert np.array_equal(inside_mesh(m, pts, chunk=1000, workers=3), got)
    origin, shape = (-45.0, -45.0, -45.0), (46, 46, 46)
    c = grid_centers(origin, 2.0, shape).reshape(-1, 3)
    assert np.array_equal(inside_mesh(m, c), voxelize_solid(m, origin, 2.0, shape).reshape(-1))


def test_inside_mesh_on_points_outside_the_mesh_footprint():
    m = box((0, 0, 0), (1, 1, 1))
    got = inside_mesh(m, [[0.5, 0.5, 0.5], [5, 5, 0.5], [-3, 0.5, 0.5], [0.5, 0.5, 2], [0.5, 0.5, -2]])
    assert got.tolist() == [True, False, False, False, False]
