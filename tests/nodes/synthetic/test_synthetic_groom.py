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


def test_colour_pattern_is_opt_in_and_leaves_the_geometry(model, hair):
    # default: one colour per strand, no per-point colour; "streaks": the same strands (bit for
    # bit) with root-to-tip colour whose mean per strand is the per-strand colour
    streaks = groom(model, count=1500, points=60, length=220.0, waviness=3.0, seed=3,
                    colour_pattern="streaks").strands
    plain = hair.strands
    assert plain.point_colors is None and plain.colors.shape == (1500, 3)
    np.testing.assert_array_equal(streaks.points, plain.points)
    np.testing.assert_array_equal(streaks.widths, plain.widths)
    pc = streaks.point_colors.reshape(1500, 60, 3)
    np.testing.assert_allclose(streaks.colors, pc.mean(axis=1), rtol=1e-5, atol=1e-6)
    lum = pc @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(lum[:, 0] < 0.5 * lum[:, -1])  # dark roots, light tips on every strand
    # the plain groom's own colour at mid-length, most strands; some (the locks) much redder
    # or lighter than their own colour would be
    expected_tip = plain.colors * 2.2
    off = np.linalg.norm(pc[:, -1] - np.clip(expected_tip, 0, 1), axis=1) > 0.05
    assert 0.05 < off.mean() < 0.6


def test_colour_pattern_streaks_are_locks_of_neighbouring_roots(model):
    s = groom(model, count=800, points=20, seed=2, colour_pattern="streaks").strands
    roots = s.points[s.offsets[:-1]].astype(np.float64)
    tips = s.point_colors.reshape(800, 20, 3)[:, -1]
    red = tips[:, 0] / np.maximum(tips[:, 1], 1e-6)
    streak = np.abs(red - np.median(red)) > 0.3 * np.median(red)
    assert streak.sum() >= 10
    from scipy.spatial import cKDTree

    # a streak strand's nearest root is mostly a streak strand too (locks, not salt and pepper)
    _, nb = cKDTree(roots).query(roots[streak], k=2)
    assert streak[nb[:, 1]].mean() > 0.6
