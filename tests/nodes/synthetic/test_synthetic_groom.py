"""synthetic.groom: strands on the scalp, outside the head, deterministic from a seed."""

import numpy as np
import pytest

from hairgraph import content_hash
from hairgraph.nodes.synthetic import groom
from hairgraph.nodes.voxels import inside_mesh


@pytest.fixture
def model(synthetic_head):
    return synthetic_head


@pytest.fixture
def hair(small_groom):
    return small_groom


def test_no_point_inside_the_head(model, hair):
    strands = hair.strands
    assert strands.points.shape == (1500 * 60, 3)
    assert not inside_mesh(model.mesh, strands.points).any()


def test_inside_test_would_catch_a_strand_through_the_head(model):
    # the check above is meaningful: points pushed into the head are detected
    roots = groom(model, count=50, points=8, seed=1).strands.points[::8].astype(np.float64)
    from hairgraph.nodes.synthetic._field import GridField

    _, n = GridField(model.sdf, model.sdf_origin, model.sdf_edge).normal(roots)
    assert inside_mesh(model.mesh, roots - 3.0 * n).all()


def test_roots_cover_the_follicle_region(model, hair):
    from scipy.spatial import cKDTree

    s = hair.strands
    roots = s.points[s.offsets[:-1]].astype(np.float64)
    centroids = model.mesh.vertices[model.mesh.faces].mean(axis=1)
    _, face = cKDTree(centroids).query(roots)
    assert model.scalp_faces[face].mean() > 0.99
    # evenly spread: nearest-neighbour distances vary little (random sampling gives ~0.5)
    d = cKDTree(roots).query(roots, k=2)[0][:, 1]
    assert d.std() / d.mean() < 0.3


def test_strands_fall_and_flow_away_from_the_parting(hair):
    s = hair.strands
    pts = s.points.reshape(len(s), -1, 3)
    roots, tips = pts[:, 0], pts[:, -1]
    assert np.mean(tips[:, 1] < roots[:, 1] - 50) > 0.95  # gravity
    # each strand leaves its root away from the nearest point of the parting
    from scipy.spatial import cKDTree

    part = hair.parting.points
    away = roots - part[cKDTree(part).query(roots)[1]]
    first = pts[:, 5] - roots
    assert np.mean(np.einsum("ij,ij->i", away, first) > 0) > 0.95
    # beside the parting on top of the head: sideways, away from the midline
    top = (roots[:, 1] > 60) & (np.abs(roots[:, 0]) > 5) & (np.abs(roots[:, 0]) < 30) & (roots[:, 2] > -40)
    assert top.sum() > 50
    assert np.mean(np.abs(tips[top, 0]) > np.abs(roots[top, 0]) + 20) > 0.9
    lengths = np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(axis=1)
    assert 180 < np.median(lengths) < 260
    assert s.layers.min() == 1 and s.layers.max() == 40  # L = 2 mu / 1 mm, eq (11)
    assert np.all(np.diff(s.layers) >= 0)  # follicle order


def test_deterministic_from_seed(model, hair):
    again = groom(model, count=1500, points=60, length=220.0, waviness=3.0, seed=3)
    assert content_hash(again.strands) == content_hash(hair.strands)
    other = groom(model, count=1500, points=60, length=220.0, waviness=3.0, seed=4)
    assert content_hash(other.strands) != content_hash(hair.strands)


def test_side_parting(model):
    out = groom(model, parting="side", count=300, points=30)
    assert out.parting.points[:, 0].min() > 10
    assert not inside_mesh(model.mesh, out.strands.points).any()
