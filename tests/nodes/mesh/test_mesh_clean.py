"""Mesh repair: merging, duplicate/degenerate faces, outward orientation, holes; CGAL's head."""

import numpy as np
from scipy.spatial import ConvexHull

from hairgraph.nodes.mesh import boundary_loops, clean, clean_mesh, load, mesh_from_arrays, write_mesh

from meshes import icosphere


def _sphere(n=400, radius=50.0, center=(0.0, 0.0, 0.0)):
    """A closed triangulated sphere whose faces are wound arbitrarily (hull simplices)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5 ** 0.5) * i
    p = np.c_[np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)]
    return p * radius + np.asarray(center), ConvexHull(p).simplices.copy()


def _outward_fraction(mesh, center):
    fc = mesh.vertices[mesh.faces].mean(axis=1)
    return float(np.mean(np.einsum("ij,ij->i", mesh.face_normals(), fc - center) > 0))


def _edge_use(faces):
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return counts


def test_scrambled_closed_sphere_is_oriented_outward():
    v, f = _sphere()
    rng = np.random.default_rng(1)
    flip = rng.random(len(f)) < 0.5
    f[flip] = f[flip][:, ::-1]
    m = mesh_from_arrays(v, f)
    assert 0.3 < _outward_fraction(m, 0) < 0.7
    c = clean_mesh(m)
    assert _outward_fraction(c, 0) == 1.0
    np.testing.assert_allclose(np.einsum("ij,ij->i", c.normals, v / 50.0) > 0.99, True)


def test_inward_sphere_is_flipped_and_each_part_on_its_own():
    v1, f1 = _sphere(radius=50.0)
    v2, f2 = _sphere(n=200, radius=10.0, center=(200.0, 0, 0))
    f1 = clean_mesh(mesh_from_arrays(v1, f1)).faces[:, ::-1]  # consistently inward
    f2 = clean_mesh(mesh_from_arrays(v2, f2)).faces  # outward
    m = mesh_from_arrays(np.r_[v1, v2], np.r_[f1, f2 + len(v1)])
    c = clean_mesh(m)
    assert _outward_fraction(mesh_from_arrays(c.vertices, c.faces[: len(f1)]), 0) == 1.0
    assert _outward_fraction(mesh_from_arrays(c.vertices, c.faces[len(f1):]), (200.0, 0, 0)) == 1.0


def test_triangle_soup_is_merged_and_duplicates_and_slivers_dropped():
    v, f = _sphere(n=100)
    soup_v = v[f].reshape(-1, 3) + np.random.default_rng(2).normal(0, 1e-5, (3 * len(f), 3))
    soup_f = np.arange(3 * len(f)).reshape(-1, 3)
    dup = soup_f[:5][:, [1, 2, 0]]  # the same faces again, rotated
    sliver_v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]) + 500  # collinear
    repeated = np.array([[0, 0, 1]])
    m = mesh_from_arrays(np.r_[soup_v, sliver_v],
                         np.r_[soup_f, dup, [[len(soup_v), len(soup_v) + 1, len(soup_v) + 2]], repeated])
    c = clean_mesh(m)
    assert len(c.vertices) == 100 and len(c.faces) == len(f)
    assert np.all(_edge_use(c.faces) == 2)  # closed and manifold again
    assert _outward_fraction(c, 0) == 1.0


def test_small_holes_close_and_large_ones_stay_open():
    v, f = _sphere(n=800)
    c0 = clean_mesh(mesh_from_arrays(v, f))
    v, f = c0.vertices, c0.faces
    # cut a small cap (around +z) and a large one (around -z)
    fc = v[f].mean(axis=1) / 50.0
    small = fc[:, 2] > 0.97
    large = fc[:, 2] < -0.6
    m = mesh_from_arrays(v, f[~small & ~large])
    loops = sorted(len(lp) for lp in boundary_loops(m.faces))
    assert len(loops) == 2 and loops[0] <= 30 < loops[1]
    c = clean(m, max_hole_edges=30)
    assert sorted(len(lp) for lp in boundary_loops(c.faces)) == [loops[1]]
    assert _outward_fraction(c, c.vertices.mean(axis=0)) == 1.0
    assert len(boundary_loops(clean(m, max_hole_edges=0).faces)) == 2


def test_cgal_head_is_repaired_outward(cgal_head_off, tmp_path):
    raw = load(path=cgal_head_off, clean=False)
    assert raw.vertices.shape == (1487, 3)
    center = raw.vertices.mean(axis=0)
    assert _outward_fraction(raw, center) < 0.05  # the file winds its triangles inward
    head = load(path=cgal_head_off)
    assert _outward_fraction(head, center) > 0.98
    # the eyes are closed, the neck stays open
    assert len(boundary_loops(raw.faces)) == 3
    assert len(boundary_loops(head.faces)) == 1
    # the face looks toward -X: the nose tip's normal points that way
    nose = np.argmin(head.vertices[:, 0])
    assert head.normals[nose, 0] < -0.5
    # the top of the head (Y up) has an upward normal
    top = np.argmax(head.vertices[:, 1])
    assert head.normals[top, 1] > 0.5
    # cleaning is idempotent and survives a file round trip
    again = load(path=write_mesh(head, tmp_path / "head.ply"))
    np.testing.assert_array_equal(again.faces, head.faces)
    np.testing.assert_array_equal(again.vertices, head.vertices)


def test_large_scrambled_mesh_is_oriented():
    """More faces than 2**31 squared-index keys allow in int32 (a past overflow)."""
    ball = icosphere(100.0, 6)
    v, f = ball.vertices, ball.faces.copy()
    assert len(f) > 46341
    flip = np.random.default_rng(3).random(len(f)) < 0.5
    f[flip] = f[flip][:, ::-1]
    c = clean_mesh(mesh_from_arrays(v, f))
    assert _outward_fraction(c, 0) == 1.0


def test_boundary_loops_of_touching_holes_and_inconsistent_winding():
    # two triangles sharing only vertex 0: two loops meet there
    f = np.array([[0, 1, 2], [0, 3, 4]])
    loops = boundary_loops(f)
    assert sorted(sorted(lp.tolist()) for lp in loops) == [[0, 1, 2], [0, 3, 4]]
    # a closed mesh with a face wound the wrong way has no boundary
    v, faces = _sphere(n=60)
    c = clean_mesh(mesh_from_arrays(v, faces)).faces.copy()
    c[0] = c[0][::-1]
    assert boundary_loops(c) == []
