"""strands.clear_head: no strand point inside the head mesh or nearer it than the clearance."""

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


def test_points_inside_and_too_near_move_out_the_rest_stay(head):
    rng = np.random.default_rng(3)
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = rng.uniform(R - 8.0, R + 8.0, size=3000)
    s = _strands(d * r[:, None], [30] * 100)
    out = clear_head(s, head, clearance=0.5)
    # the mesh is a polyhedron inside the sphere: measure against it exactly
    assert not inside_mesh(head, out.points).any()
    from hairgraph.nodes.scalp import closest_points
    dist = closest_points(head, out.points)[2]
    assert dist.min() >= 0.5 - 1e-3
    # far points are untouched, bit for bit; near ones keep their direction from the centre
    far = closest_points(head, s.points)[2] > 0.5
    far &= ~inside_mesh(head, s.points)
    np.testing.assert_array_equal(out.points[far], s.points[far])
    moved = ~far
    assert moved.sum() > 500
    cos = np.einsum("ij,ij->i", out.points[moved], s.points[moved]) / (
        np.linalg.norm(out.points[moved], axis=1) * np.linalg.norm(s.points[moved], axis=1))
    assert cos.min() > 0.99
    np.testing.assert_array_equal(out.counts, s.counts)
    np.testing.assert_array_equal(out.widths, s.widths)


def test_roots_on_the_scalp_sit_at_the_clearance(head):
    v = head.vertices[:50]
    s = _strands(np.repeat(v, 2, axis=0) * np.tile([[1.0], [1.2]], (50, 1)), [2] * 50)
    out = clear_head(s, head, clearance=0.3)
    roots = out.points[out.offsets[:-1]]
    np.testing.assert_allclose(np.linalg.norm(roots, axis=1), R + 0.3, atol=1e-3)
    np.testing.assert_array_equal(out.points[1::2], s.points[1::2])  # tips 6 mm out stay


def test_bad_input(head):
    s = _strands([[0, 0, 0], [np.nan, 0, 0]], [2])
    with pytest.raises(NodeError) as e:
        clear_head(s, head)
    assert e.value.input == "strands"
