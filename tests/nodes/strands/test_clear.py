"""strands.clear_head: no strand point inside the head mesh; points inside land the clearance outside."""

import numpy as np
import pytest
from meshes import icosphere

from hairgraph import NodeError
from hairgraph.nodes.strands import clear_head
from hairgraph.nodes.types import Strands
from hairgraph.nodes.voxels import inside_mesh

R = 30.0


@pytest.fixture(scope="module")
def head():
    return icosphere(R, subdiv=4)


def _strands(points, counts):
    counts = np.asarray(counts, np.int32)
    return Strands(points=np.asarray(points, np.float32), counts=counts,
                   follicle_ids=np.arange(len(counts), dtype=np.int32), layers=np.ones(len(counts), np.int32),
                   widths=np.full(int(counts.sum()), 0.08, np.float32))


def test_points_inside_move_out_the_rest_stay(head):
    rng = np.random.default_rng(3)
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = rng.uniform(R - 8.0, R + 8.0, size=3000)
    s = _strands(d * r[:, None], [30] * 100)
    out = clear_head(s, head, clearance=0.5)
    # the mesh is a polyhedron inside the sphere: measure against it exactly
    assert not inside_mesh(head, out.points).any()
    from hairgraph.nodes.scalp import closest_points
    was_inside = inside_mesh(head, s.points)
    assert was_inside.sum() > 1000
    dist = closest_points(head, out.points[was_inside])[2]
    np.testing.assert_allclose(dist, 0.5, atol=1e-3)
    # points outside are untouched, bit for bit, however near; moved ones keep their
    # direction from the centre
    np.testing.assert_array_equal(out.points[~was_inside], s.points[~was_inside])
    moved = was_inside
    cos = np.einsum("ij,ij->i", out.points[moved], s.points[moved]) / (
        np.linalg.norm(out.points[moved], axis=1) * np.linalg.norm(s.points[moved], axis=1))
    assert cos.min() > 0.99
    np.testing.assert_array_equal(out.counts, s.counts)
    np.testing.assert_array_equal(out.widths, s.widths)


def test_roots_just_under_the_scalp_sit_at_the_clearance(head):
    v = head.vertices[:50]
    s = _strands(np.repeat(v, 2, axis=0) * np.tile([[0.995], [1.2]], (50, 1)), [2] * 50)
    out = clear_head(s, head, clearance=0.3)
    roots = out.points[out.offsets[:-1]]
    np.testing.assert_allclose(np.linalg.norm(roots, axis=1), R + 0.3, atol=1e-3)
    np.testing.assert_array_equal(out.points[1::2], s.points[1::2])  # tips 6 mm out stay


def test_bad_input(head):
    s = _strands([[0, 0, 0], [np.nan, 0, 0]], [2])
    with pytest.raises(NodeError) as e:
        clear_head(s, head)
    assert e.value.input == "strands"


def _box(lo, hi):
    """A closed, outward-wound box mesh."""
    from hairgraph.nodes.types import Mesh

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1], lo[2] if i & 4 == 0 else hi[2]]
                  for i in range(8)])
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    return Mesh(v, f, np.zeros_like(v))


def test_a_point_pushed_into_a_fold_is_pushed_on():
    """Between the lips: a point just inside one part of the head, whose push lands inside a
    thin part beside it, is pushed out of that one too (no point stays inside)."""
    from hairgraph.nodes.types import Mesh

    a, b = _box([-20, -20, -20], [0, 20, 20]), _box([0.3, -20, -20], [0.6, 20, 20])
    fold = Mesh(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + len(a.vertices)]),
                np.zeros((16, 3)))
    point = np.array([[-0.1, 1.0, 2.0], [-5.0, 3.0, 1.0], [5.0, 0.0, 0.0], [-0.1, 1.0, 3.0]])
    assert inside_mesh(fold, point).tolist() == [True, True, False, True]
    out = clear_head(_strands(point, [2, 2]), fold, clearance=0.5)
    assert not inside_mesh(fold, out.points.astype(np.float64)).any()
    np.testing.assert_allclose(out.points[0], [1.1, 1.0, 2.0], atol=1e-5)  # out of the first, then the second
    np.testing.assert_array_equal(out.points[2], point[2].astype(np.float32))  # outside: unmoved
