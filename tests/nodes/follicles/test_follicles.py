"""follicles.hcp (§5.1), follicles.layers (eq 7, eq 11) and follicles.parting on a spherical head."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

from hairgraph import NodeError
from hairgraph.nodes.follicles import assign_layers, hcp, layers, parting
from hairgraph.nodes.follicles._hcp import hcp_lattice, lattice_near, region_area
from hairgraph.nodes.scalp import closest_points
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_HEAD, VOXEL_SCALP, Capture, Follicles, Image, Polyline3D, View, VoxelGrid


def _hex_spacing(region, n):
    """The spacing of a hexagonal packing with n points on the region's area."""
    return np.sqrt(2 * region_area(region) / (np.sqrt(3) * n))


@pytest.fixture(scope="module")
def packed(head):
    return hcp(head.region, spacing=3.0)


def test_hcp_lattice_is_close_packed():
    pts = hcp_lattice([0, 0, 0], [20, 20, 20], 2.0)
    d, _ = cKDTree(pts).query(pts, k=13)
    inner = np.all((pts > 4) & (pts < 16), axis=1)
    np.testing.assert_allclose(d[inner, 1:], 2.0, atol=1e-9)  # 12 neighbours at one diameter


@pytest.mark.parametrize("spacing", [0.7, 1.3, 2.0])
def test_lattice_near_is_the_whole_lattices_part_near_the_points(spacing):
    """The spheres made near the points hold every sphere of the whole box's lattice within
    reach of them, with the same bits and in the lattice's order (so follicles.hcp packs the
    same follicles as from the whole lattice), and not many more."""
    rng = np.random.default_rng(3)
    lo, hi = np.array([-7.0, 1.5, -3.0]), np.array([9.0, 17.0, 12.5])
    pts = rng.uniform(lo + spacing, hi - spacing, size=(300, 3))
    reach = spacing / np.sqrt(6.0) + 0.5 * spacing
    whole = hcp_lattice(lo, hi, spacing)
    near = lattice_near(pts, lo, hi, spacing, reach)
    d, _ = cKDTree(pts).query(whole, distance_upper_bound=reach)
    within = whole[np.isfinite(d)]
    rows = {tuple(p): i for i, p in enumerate(whole)}
    where = np.array([rows[tuple(p)] for p in near])  # KeyError: a centre not bit-equal to the lattice's
    assert np.all(np.diff(where) > 0)  # the lattice's order
    assert {tuple(p) for p in within} <= {tuple(p) for p in near}
    assert len(near) <= 64 * len(pts)  # at most 4 x 4 x 4 spheres a point: its neighbourhood, not the box


def test_hcp_spacing_within_5_percent(packed, head):
    assert abs(_hex_spacing(head.region, len(packed)) / 3.0 - 1) < 0.05
    d, _ = cKDTree(packed.positions).query(packed.positions, k=2)
    assert d[:, 1].min() > 0.55 * 3.0  # no two follicles from neighbouring spheres coincide
    assert 0.8 * 3.0 < np.median(d[:, 1]) <= 1.01 * 3.0


def test_hcp_follicles_on_the_surface_inside_the_region(packed, head):
    q, face, dist = closest_points(head.mesh, packed.positions)
    assert dist.max() < 0.5
    assert head.region.faces[face].all()
    r = np.linalg.norm(packed.positions, axis=1)
    assert np.abs(r - head.radius).max() < 0.5
    radial = packed.positions / r[:, None]
    assert (packed.normals * radial).sum(axis=1).min() > 0.99
    assert packed.positions[:, 1].min() > 30.0 - 3.0
    np.testing.assert_array_equal(packed.ids, np.arange(len(packed)))
    assert np.isnan(packed.distance).all() and not packed.layers.any()


def test_hcp_covers_the_region(packed, head):
    """Every region point has a follicle within one spacing (no holes)."""
    mesh, faces = head.mesh, head.region.faces
    centroids = mesh.vertices[mesh.faces[faces]].mean(axis=1)
    centroids = centroids[centroids[:, 1] > 33.0]  # away from the region's rim
    d, _ = cKDTree(packed.positions).query(centroids)
    assert d.max() < 3.0


def test_hcp_by_count(head):
    f = hcp(head.region, count=2000)
    assert len(f) == 2000
    _, face, dist = closest_points(head.mesh, f.positions)
    assert dist.max() < 0.5 and head.region.faces[face].all()
    d, _ = cKDTree(f.positions).query(f.positions, k=2)
    assert d[:, 1].min() > 0.55 * _hex_spacing(head.region, 2000)


def test_hcp_is_deterministic(packed, head):
    again = hcp(head.region, spacing=3.0)
    np.testing.assert_array_equal(again.positions, packed.positions)


def test_layers_follow_eq_7(packed):
    line = Polyline3D(np.array([[0, 90.0, -30], [0, 90.0, 30]]))
    out = layers(packed, line, layers=5)
    p = out.positions.astype(np.float64)
    # distance to the segment x = 0, y = 90, |z| <= 30
    closest = np.stack([np.zeros(len(p)), np.full(len(p), 90.0), np.clip(p[:, 2], -30, 30)], axis=1)
    d = np.linalg.norm(p - closest, axis=1)
    np.testing.assert_allclose(out.distance, d, atol=1e-3)
    expected = np.minimum(np.floor(5 * (d - d.min()) / (d.max() - d.min())).astype(int) + 1, 5)
    np.testing.assert_array_equal(out.layers, expected)
    assert set(out.layers.tolist()) == {1, 2, 3, 4, 5}
    assert np.all(np.diff(out.distance) >= 0)  # numbered by increasing distance
    np.testing.assert_array_equal(out.ids, np.arange(len(out)))
    assert np.all(np.diff(out.layers) >= 0)


def test_eq7_clamps_the_farthest_follicle():
    assert assign_layers(np.array([0.0, 5.0, 10.0]), 4).tolist() == [1, 3, 4]
    assert assign_layers(np.array([2.0, 2.0]), 4).tolist() == [1, 1]


def test_layers_numbering_is_stable_for_ties():
    pos = np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, 2, 0]], np.float32)
    f = Follicles(pos, pos, np.array([0, 1, 2, 3], np.int32), np.zeros(4, np.int32), np.full(4, np.nan, np.float32))
    out = layers(f, Polyline3D(np.zeros((1, 3))), layers=2)
    np.testing.assert_allclose(out.positions, pos[[0, 1, 2, 3]])  # ties at 1 keep their order
    assert out.layers.tolist() == [1, 1, 1, 2]


def test_auto_layers_from_the_grid_and_from_thickness(packed):
    line = Polyline3D(np.array([[0, 90.0, 0]]))
    assert layers(packed, line, layers="auto").layers.max() == 80  # paper: mu 4 cm, epsilon 1 mm
    assert layers(packed, line, layers="auto", thickness=10.0, edge=2.0).layers.max() == 10
    n = 30
    ax = np.arange(-n, n + 1) * 2.0
    c = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1)
    r = np.linalg.norm(c, axis=-1)
    labels = np.where(r <= 30, VOXEL_HEAD, 0).astype(np.uint8)
    hair = (r > 30) & (r <= 50)
    labels[hair] = VOXEL_HAIR
    labels[hair & (r <= 32)] |= VOXEL_SCALP
    grid = VoxelGrid(np.full(3, -2.0 * n), 2.0, labels, np.where(hair[..., None], c / np.maximum(r, 1e-9)[..., None], 0).astype(np.float32), np.zeros(3))
    got = layers(packed, line, grid, layers="auto").layers.max()
    assert abs(got - 2 * 20 / 2.0) <= 1  # mu = 20 mm of hair, epsilon = 2 mm


def test_parting_lifted_onto_the_head(head):
    truth_z = np.linspace(-40, 40, 9)
    truth = np.stack([np.full(9, 5.0), np.sqrt(head.radius ** 2 - 25 - truth_z ** 2), truth_z], axis=1)
    stroke = head.top.project(truth)
    cap = Capture(views=(View("top", Image(np.zeros((480, 640, 1), np.float32)), head.top),), head=head.mesh,
                  shell=None, traces=None, scalp_boundary=np.zeros((0, 3)), parting_view="top", parting_stroke=stroke)
    line = parting(cap, head.mesh)
    assert len(line.points) > 50  # about one point per pixel of the stroke
    r = np.linalg.norm(line.points, axis=1)
    assert np.abs(r - head.radius).max() < 0.1
    assert np.abs(line.points[:, 0] - 5.0).max() < 0.1
    np.testing.assert_allclose(line.points[[0, -1]], truth[[0, -1]], atol=0.1)
    with pytest.raises(NodeError):
        parting(dataclasses.replace(cap, parting_view="front"), head.mesh)
    with pytest.raises(NodeError):
        parting(dataclasses.replace(cap, parting_stroke=np.array([[1.0, 1.0], [3.0, 1.0]])), head.mesh)


def test_bad_inputs(head, packed):
    with pytest.raises(NodeError):
        hcp(dataclasses.replace(head.region, faces=np.zeros_like(head.region.faces)), spacing=3.0)
    with pytest.raises(NodeError):
        layers(packed, Polyline3D(np.zeros((0, 3))))
