"""voxels.hair_region: voxel counts against analytic volumes, labels, normals, a real head."""

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.mesh import load_mesh, mesh_from_arrays
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_HEAD, VOXEL_SCALP, VOXEL_SURFACE, SurfaceRegion
from hairgraph.nodes.voxels import hair_region, head_center, inside_mesh

from meshes import icosphere


def box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return mesh_from_arrays(lo + corners * (hi - lo), [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def centers(grid):
    idx = np.stack(np.meshgrid(*[np.arange(s) for s in grid.shape], indexing="ij"), -1)
    return grid.origin + grid.edge * idx


def count(grid, bit):
    return int(((grid.labels & bit) != 0).sum())


def test_spherical_shell_volume_within_one_percent():
    r_head, r_shell = 40.0, 60.0
    grid = hair_region(icosphere(r_head, 6), icosphere(r_shell, 6), edge=1.0)
    exact = 4 / 3 * np.pi * (r_shell ** 3 - r_head ** 3)
    assert count(grid, VOXEL_HAIR) * grid.edge ** 3 == pytest.approx(exact, rel=0.01)
    assert count(grid, VOXEL_HEAD) * grid.edge ** 3 == pytest.approx(4 / 3 * np.pi * r_head ** 3, rel=0.01)
    assert np.linalg.norm(grid.center) < 0.5
    d = np.linalg.norm(centers(grid), axis=-1)
    surface = (grid.labels & VOXEL_SURFACE) != 0
    scalp = (grid.labels & VOXEL_SCALP) != 0
    assert surface.any() and scalp.any()
    assert np.all(d[surface] > r_shell - 1.8) and np.all(d[scalp] < r_head + 1.8)
    # shell-side voxels cover the shell: every direction has one
    assert surface.sum() == pytest.approx(4 * np.pi * r_shell ** 2, rel=0.35)
    # HEAD and HAIR never overlap; SURFACE and SCALP are always hair
    hair = (grid.labels & VOXEL_HAIR) != 0
    assert not np.any(hair & ((grid.labels & VOXEL_HEAD) != 0))
    assert np.all(hair[surface | scalp])


def test_box_labels_are_exact():
    # voxel centres fall on half-millimetres, never on a box face
    grid = hair_region(box((-20, -20, -20), (20, 20, 20)), box((-40, -40, -40), (40, 40, 40)), edge=1.0, margin=2)
    assert grid.shape == (84, 84, 84)
    assert np.allclose(grid.origin, -41.5)
    assert count(grid, VOXEL_HAIR) == 80 ** 3 - 40 ** 3
    assert count(grid, VOXEL_HEAD) == 40 ** 3
    assert count(grid, VOXEL_SURFACE) == 80 ** 3 - 78 ** 3
    assert count(grid, VOXEL_SCALP) == 6 * 40 ** 2  # 6-adjacency: no edge or corner voxels
    c = centers(grid)
    scalp = (grid.labels & VOXEL_SCALP) != 0
    assert np.all(np.sort(np.abs(c[scalp]), axis=1)[:, 2] == 20.5)


def test_center_normals_point_away_from_the_head_centre():
    grid = hair_region(icosphere(30, 5, (5, 10, -3)), icosphere(45, 5, (5, 10, -3)), edge=1.5)
    assert np.allclose(grid.center, (5, 10, -3), atol=0.5)
    hair = (grid.labels & VOXEL_HAIR) != 0
    n = grid.normals[hair]
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5)
    radial = centers(grid)[hair] - grid.center
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.min(np.sum(n * radial, axis=1)) > 0.9999
    assert not grid.normals[~hair].any()


def test_distance_normals_point_away_from_the_nearest_head_surface():
    # an off-centre head in a big shell: centre normals and distance normals differ
    head = box((-20, -20, -20), (20, 20, 20))
    grid = hair_region(head, icosphere(60, 5), edge=1.0, normals="distance")
    c = centers(grid)
    hair = (grid.labels & VOXEL_HAIR) != 0
    # voxels straight above the top face: the nearest head point is below them
    above = hair & (np.abs(c[..., 0]) < 15) & (np.abs(c[..., 2]) < 15) & (c[..., 1] > 25)
    n = grid.normals[above]
    assert above.sum() > 1000
    assert np.mean(n[:, 1]) > 0.99
    assert np.allclose(np.linalg.norm(grid.normals[hair], axis=1), 1, atol=1e-5)


def test_scalp_region_restricts_the_scalp_bit():
    head = icosphere(40, 5)
    top = head.vertices[head.faces].mean(axis=1)[:, 1] > 10
    everything = hair_region(head, icosphere(55, 5), edge=1.0)
    restricted = hair_region(head, icosphere(55, 5), SurfaceRegion(head, top), edge=1.0)
    c = centers(restricted)
    scalp = (restricted.labels & VOXEL_SCALP) != 0
    assert 0 < scalp.sum() < count(everything, VOXEL_SCALP)
    assert c[scalp][:, 1].min() > 10 - 2.5
    # the other bits do not change
    assert np.array_equal(restricted.labels & ~np.uint8(VOXEL_SCALP), everything.labels & ~np.uint8(VOXEL_SCALP))
    with pytest.raises(NodeError, match="scalp"):
        hair_region(head, icosphere(55, 5), SurfaceRegion(head, top[:-1]), edge=1.0)


def test_bad_inputs_are_clear_errors():
    with pytest.raises(NodeError, match="outside the head"):
        hair_region(icosphere(50, 3), icosphere(40, 3), edge=2.0)  # shell inside the head
    with pytest.raises(NodeError, match="no faces"):
        hair_region(mesh_from_arrays(np.zeros((0, 3)), np.zeros((0, 3), int)), icosphere(40, 3))


@pytest.fixture(scope="module")
def real_head(cgal_head_off):
    m = load_mesh(cgal_head_off)
    # CGAL's head: units of about a centimetre, face toward -X. To mm, face toward +Z.
    rot = np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float)  # -X -> +Z
    return mesh_from_arrays(12.0 * m.vertices @ rot.T, m.faces)


def test_real_head_hair_region(real_head):
    head = real_head
    center = head_center(head)
    assert inside_mesh(head, center[None])[0]
    scale = 1.15
    shell = mesh_from_arrays(center + scale * (head.vertices - center), head.faces)
    grid = hair_region(head, shell, edge=2.0)
    head_voxels, hair_voxels = count(grid, VOXEL_HEAD), count(grid, VOXEL_HAIR)
    # the shell is the (capped) head scaled about its centre: its volume is scale^3 times
    assert hair_voxels == pytest.approx((scale ** 3 - 1) * head_voxels, rel=0.03)
    assert np.allclose(grid.center, center, atol=1e-9)
    hair = (grid.labels & VOXEL_HAIR) != 0
    assert np.allclose(np.linalg.norm(grid.normals[hair], axis=1), 1, atol=1e-5)
    # the head is open at the neck, yet its inside is a solid: no hair voxel deep inside it
    inner = mesh_from_arrays(center + 0.8 * (head.vertices - center), head.faces)
    c = centers(grid)[hair]
    assert not inside_mesh(inner, c).any()


def test_real_head_with_its_scalp_region(real_head):
    from hairgraph.nodes.scalp import region
    from hairgraph.nodes.types import Polyline3D

    head = real_head
    v, f = head.vertices, head.faces
    lo, hi = head.bounds()
    y0 = lo[1] + 0.78 * (hi[1] - lo[1])  # above the eyes: the loop goes round the forehead
    e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    e = e[(v[e[:, 0], 1] > y0) != (v[e[:, 1], 1] > y0)]
    u = (y0 - v[e[:, 0], 1]) / (v[e[:, 1], 1] - v[e[:, 0], 1])
    pts = v[e[:, 0]] + u[:, None] * (v[e[:, 1]] - v[e[:, 0]])
    mid = pts.mean(axis=0)
    loop = pts[np.argsort(np.arctan2(pts[:, 0] - mid[0], pts[:, 2] - mid[2]))]
    scalp = region(head, Polyline3D(loop + [0.0, 2.0, 0.0], closed=True))  # 2 mm above the surface
    center = head_center(head)
    shell = mesh_from_arrays(center + 1.12 * (head.vertices - center), head.faces)
    grid = hair_region(head, shell, scalp, edge=2.0)
    everywhere = hair_region(head, shell, edge=2.0)
    scalp_bit = (grid.labels & VOXEL_SCALP) != 0
    assert 0 < scalp_bit.sum() < count(everywhere, VOXEL_SCALP)
    mesh_edge = np.median(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1))
    assert centers(grid)[scalp_bit][:, 1].min() > y0 - 2 * mesh_edge - 2 * grid.edge
    # the scalp side covers the region: about one voxel layer over its area
    t = v[f[scalp.faces]]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
    assert 0.5 < scalp_bit.sum() * grid.edge ** 2 / area < 2.0


def test_shell_band_follows_the_euclidean_distance_from_the_outside():
    from scipy import ndimage

    from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_HEAD
    from hairgraph.nodes.voxels import shell_band

    n = 41
    ax = np.arange(n) - n // 2
    r = np.sqrt(ax[:, None, None] ** 2 + ax[None, :, None] ** 2 + ax[None, None, :] ** 2)
    labels = np.where((r > 6) & (r < 18), VOXEL_HAIR, 0).astype(np.uint8) | np.where(r <= 6, VOXEL_HEAD, 0).astype(np.uint8)
    hair = (labels & VOXEL_HAIR) != 0
    dist = ndimage.distance_transform_edt((labels & (VOXEL_HAIR | VOXEL_HEAD)) != 0)  # to the nearest outside voxel
    for k in (1, 2, 3, 4, 5, 6):
        band = shell_band(labels, k)
        assert not band[~hair].any()  # only hair voxels, never the head
        # within 7% of the Euclidean distance, to a voxel
        assert band[hair & (dist <= k * 0.93)].all()
        assert not band[hair & (dist >= k * 1.07 + 1.0)].any()
        assert not band[hair & (r < 10)].any()  # the scalp side is not the shell side
    assert not shell_band(labels, 0).any()
