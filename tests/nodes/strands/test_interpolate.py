"""strands.interpolate: render hair blended from guides in their root frames, on the scalp, out of the
head, inside the hair volume."""

import numpy as np
import pytest
from meshes import icosphere

from hairgraph import NodeError
from hairgraph.nodes.scalp import closest_points
from hairgraph.nodes.strands import colour_from_guides, interpolate
from hairgraph.nodes.strands._clear import _near_head
from hairgraph.nodes.strands._interpolate import guide_weights, head_candidates, resample_fractions
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_HEAD, Follicles, Mesh, Strands, SurfaceRegion, VoxelGrid
from hairgraph.nodes.voxels import inside_mesh

R = 30.0


@pytest.fixture(scope="module")
def sphere():
    return icosphere(R, subdiv=4)


def _meridian_strands(directions, *, points=30, step=2.0, lift=0.5, rise=3.0, colors=None):
    """Strands from roots at R + lift along each direction, rising ``rise`` mm off the sphere
    and running down its meridian (always outside the sphere)."""
    d = np.asarray(directions, np.float64)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    s = np.arange(points) * step
    # the meridian: rotate d towards -Y by the angle s / R about the axis y x d
    axis = np.cross(np.array([0.0, 1.0, 0.0]), d)
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-12)
    ang = s[None, :] / R
    cos, sin = np.cos(ang)[..., None], np.sin(ang)[..., None]
    # Rodrigues (axis perpendicular to d): d cos + (axis x d) sin
    rot = d[:, None, :] * cos + np.cross(axis, d)[:, None, :] * sin
    radius = R + lift + rise * (1 - np.exp(-s / 5.0))
    pts = (rot * radius[None, :, None]).reshape(-1, 3)
    n = len(d)
    return Strands(points=pts.astype(np.float32), counts=np.full(n, points, np.int32),
                   follicle_ids=np.arange(n, dtype=np.int32), layers=np.arange(n, dtype=np.int32) % 3 + 1,
                   widths=np.tile(np.linspace(0.08, 0.04, points), n).astype(np.float32),
                   colors=colors if colors is not None else np.tile([0.2, 0.1, 0.05], (n, 1)).astype(np.float32))


@pytest.fixture(scope="module")
def guides(spheres):
    f = spheres.follicles(n=300)
    return _meridian_strands(f.positions)


@pytest.fixture(scope="module")
def render_follicles(spheres):
    return spheres.follicles(n=3000)


def test_count_ids_weights_and_attributes(sphere, guides, render_follicles):
    out = interpolate(guides, sphere, render_follicles, points=24, neighbours=4)
    s = out.strands
    assert len(s) == len(render_follicles)
    assert np.all(s.counts == 24) and len(s.points) == 24 * len(s)
    np.testing.assert_array_equal(s.follicle_ids, render_follicles.ids)
    assert out.guide_ids.shape == out.guide_weights.shape == (len(s), 4)
    assert out.guide_ids.dtype == np.int32 and out.guide_weights.dtype == np.float32
    np.testing.assert_allclose(out.guide_weights.sum(axis=1), 1.0, atol=1e-5)
    assert np.all(out.guide_weights >= 0)
    assert np.all((out.guide_ids >= -1) & (out.guide_ids < len(guides)))
    assert np.all(out.guide_weights[out.guide_ids == -1] == 0)
    assert s.widths.shape == (len(s.points),) and s.colors.shape == (len(s), 3)
    np.testing.assert_allclose(s.colors, np.broadcast_to([0.2, 0.1, 0.05], s.colors.shape), atol=1e-6)
    np.testing.assert_allclose(s.widths.reshape(len(s), 24)[:, [0, -1]], [[0.08, 0.04]] * len(s), atol=1e-6)
    np.testing.assert_array_equal(s.layers, guides.layers[out.guide_ids[:, 0]])
    # a subset of the follicles when count is given
    sub = interpolate(guides, sphere, render_follicles, count=1000, points=8)
    assert len(sub.strands) == 1000 and len(np.unique(sub.strands.follicle_ids)) == 1000
    assert np.isin(sub.strands.follicle_ids, render_follicles.ids).all()


def test_deterministic_with_a_seed(sphere, guides, render_follicles):
    kw = dict(points=16, jitter=1.0, clump=0.5, clump_strength=0.7)
    a = interpolate(guides, sphere, render_follicles, seed=3, **kw).strands
    b = interpolate(guides, sphere, render_follicles, seed=3, **kw).strands
    c = interpolate(guides, sphere, render_follicles, seed=4, **kw).strands
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.points, c.points)


def test_roots_on_the_scalp_and_no_point_inside(sphere, guides, render_follicles):
    out = interpolate(guides, sphere, render_follicles, points=20, jitter=4.0, lift=0.5, clearance=0.5).strands
    roots = out.points[out.offsets[:-1]]
    d = closest_points(sphere, roots)[2]
    assert np.all(d < 0.5 + 0.05), d.max()  # each root stands ``lift`` off the scalp, outside it
    assert not inside_mesh(sphere, out.points).any()
    # the roots are the follicles, lifted along their normals
    np.testing.assert_allclose(roots, render_follicles.positions + 0.5 * render_follicles.normals, atol=1e-4)


def test_a_strand_between_two_guides_lies_between_them(sphere):
    # two guides leaving the top of the sphere along their normals, 8 mm apart
    u = np.array([[np.sin(-0.13), np.cos(-0.13), 0.0], [np.sin(0.13), np.cos(0.13), 0.0]])
    s = np.linspace(0.0, 20.0, 21)
    pts = ((R + 0.5 + s)[None, :, None] * u[:, None, :]).reshape(-1, 3)
    g = Strands(points=pts.astype(np.float32), counts=np.array([21, 21], np.int32),
                follicle_ids=np.array([0, 1], np.int32), layers=np.array([1, 1], np.int32),
                colors=np.array([[1, 0, 0], [0, 0, 1]], np.float32))
    mid = np.array([[0.0, 1.0, 0.0]])
    f = Follicles(positions=(R * mid).astype(np.float32), normals=mid.astype(np.float32), ids=np.array([7], np.int32),
                  layers=np.array([1], np.int32), distance=np.zeros(1, np.float32))
    out = interpolate(g, sphere, f, points=21, neighbours=2)
    np.testing.assert_allclose(out.guide_weights, [[0.5, 0.5]], atol=1e-6)
    np.testing.assert_allclose(out.strands.colors, [[0.5, 0, 0.5]], atol=1e-6)
    p = out.strands.points.astype(np.float64)
    a, b = pts[:21], pts[21:]
    # at every arc fraction: on the bisecting plane, within the two guides' span, near their chord
    np.testing.assert_allclose(np.linalg.norm(p - a, axis=1), np.linalg.norm(p - b, axis=1), atol=1e-3)
    t = np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a)
    np.testing.assert_allclose(t, 0.5, atol=1e-4)
    chord = a + t[:, None] * (b - a)
    assert np.linalg.norm(p - chord, axis=1).max() < 0.02 * np.linalg.norm(b - a, axis=1).max() + 0.2
    # the same shape as the guides in its own root frame: straight out along the normal
    np.testing.assert_allclose(p[:, 0], 0.0, atol=1e-4)
    np.testing.assert_allclose(np.diff(p[:, 1]), 1.0, atol=1e-4)


def test_guides_are_transported_in_their_root_frames(sphere, guides):
    # a guide's own root reproduces it (weight 1 at zero distance with one neighbour), and a
    # root elsewhere gets the guide's shape turned with the scalp, not its positions
    g0 = _meridian_strands([[0.3, 1.0, 0.0]], points=30)
    n = np.array([[0.0, 1.0, 0.3], [0.3, 1.0, 0.0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    f = Follicles(positions=(R * n).astype(np.float32), normals=n.astype(np.float32), ids=np.array([0, 1], np.int32),
                  layers=np.ones(2, np.int32), distance=np.zeros(2, np.float32))
    out = interpolate(g0, sphere, f, points=30, neighbours=1, lift=0.5).strands
    moved, same = out.points[:30].astype(np.float64), out.points[30:].astype(np.float64)
    np.testing.assert_allclose(same, g0.points, atol=0.15)  # the mesh's normals vs the analytic ones
    # the guide runs down its meridian, 3 mm off the sphere: so does the transported copy
    r = np.linalg.norm(moved, axis=1)
    np.testing.assert_allclose(r, np.linalg.norm(g0.points, axis=1), atol=0.3)
    assert moved[-1, 1] < moved[0, 1] - 20  # it hangs down, as the guide does


def test_clumping_pulls_towards_the_nearest_guide(sphere, guides, render_follicles):
    free = interpolate(guides, sphere, render_follicles, points=16).strands
    full = interpolate(guides, sphere, render_follicles, points=16, clump=1.0, clump_strength=1.0)
    half = interpolate(guides, sphere, render_follicles, points=16, clump=0.5, clump_strength=1.0).strands
    tips = full.strands.points[full.strands.offsets[1:] - 1]
    table, _, _ = resample_fractions(guides.points, guides.counts, 16)
    np.testing.assert_allclose(tips, table[full.guide_ids[:, 0], -1], atol=0.05)
    roots = full.strands.points[full.strands.offsets[:-1]]
    np.testing.assert_allclose(roots, free.points[free.offsets[:-1]], atol=1e-5)  # no pull at the root
    changed = np.any(np.abs(half.points - free.points).reshape(len(free), -1) > 1e-4, axis=1).mean()
    assert 0.4 < changed < 0.6


def test_parting_guides_heading_the_other_way_are_left_out():
    roots = np.array([[0.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0]])
    heading = np.array([[1.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0]])
    ids, w = guide_weights(roots, heading, np.array([[0.2, 0, 0]]), neighbours=3, split_angle=90.0)
    assert ids[0, 0] == 0 and -1 in ids[0] and w[0, list(ids[0]).index(-1)] == 0
    np.testing.assert_allclose(w.sum(), 1.0, atol=1e-6)
    ids, w = guide_weights(roots, heading, np.array([[0.2, 0, 0]]), neighbours=3, split_angle=180.0)
    assert np.all(ids >= 0) and np.all(w[0, :2] > 0)


def test_weights_are_continuous_over_the_scalp():
    rng = np.random.default_rng(0)
    roots = rng.uniform(-10, 10, (200, 3)) * [1, 0, 1]
    heading = np.tile([0.0, 1.0, 0.0], (200, 1))
    x = np.linspace(-5, 5, 4001)
    q = np.stack([x, np.zeros_like(x), np.full_like(x, 0.3)], axis=1)
    ids, w = guide_weights(roots, heading, q, neighbours=4)
    dense = np.zeros((len(q), 200))
    np.put_along_axis(dense, ids.astype(np.int64), w, axis=1)
    # a small step along the scalp changes every weight by a little: no seam
    assert np.abs(np.diff(dense, axis=0)).max() < 0.05


def test_no_point_inside_a_real_head_and_inside_the_volume():
    from scipy import ndimage

    from hairgraph.nodes.synthetic._groom import grow_groom
    from hairgraph.nodes.synthetic._head import build_head
    from hairgraph.nodes.voxels import voxelize_solid

    head = build_head(resolution=4.0, triangles=8000)
    guides = grow_groom(head, np.asarray(head.parting, np.float64), count=400, length=120.0, waviness=3.0,
                        volume=12.0, points=40, seed=2)
    mesh = head.mesh
    # a hair volume: 2 mm voxels within 4 mm of the guides, outside the head
    edge = 2.0
    lo = mesh.vertices.min(axis=0) - 20
    shape = tuple(int(s) for s in np.ceil((mesh.vertices.max(axis=0) + 20 - lo) / edge) + 1)
    occ = np.zeros(shape, bool)
    idx = np.floor((guides.points - lo) / edge + 0.5).astype(int)
    occ[tuple(idx.T)] = True
    in_head = voxelize_solid(mesh, lo, edge, shape)
    hair = ndimage.binary_dilation(occ, iterations=2) & ~in_head
    labels = np.where(hair, VOXEL_HAIR, 0).astype(np.uint8) | np.where(in_head, VOXEL_HEAD, 0).astype(np.uint8)
    grid = VoxelGrid(origin=lo, edge=edge, labels=labels, normals=np.zeros(shape + (3,), np.float32),
                     center=np.asarray(head.center))
    region = SurfaceRegion(mesh=mesh, faces=np.asarray(head.scalp_faces, bool))
    # roots packed on the scalp region; large jitter so that points do cross the head and the volume
    out = interpolate(guides, mesh, region=region, grid=grid, count=3000, points=30, jitter=6.0, clump=0.3)
    s = out.strands
    assert abs(len(s) - 3000) <= 30
    assert not inside_mesh(mesh, s.points).any()
    roots = s.points[s.offsets[:-1]]
    foot, face, d = closest_points(mesh, roots)
    assert np.all(d < 0.5 + 0.1) and np.all(np.asarray(head.scalp_faces)[face])
    body = np.ones(len(s.points), bool)
    body[s.offsets[:-1]] = False  # the roots stay on the scalp, wherever the voxels end
    vox = grid.index_of(s.points[body])
    assert grid.contains(vox).all()
    allowed = (labels[tuple(vox.T)] & (VOXEL_HAIR | VOXEL_HEAD)) > 0
    # in the volume, or (the head's push comes last) pushed to the clearance outside the head
    pushed = closest_points(mesh, s.points[body][~allowed])[2]
    assert np.all(pushed <= 0.5 + 0.01)
    assert allowed.mean() > 0.98
    # the jitter did take points out of the volume: the same strands without it differ
    loose = interpolate(guides, mesh, region=region, count=3000, points=30, jitter=6.0, clump=0.3).strands
    vl = grid.index_of(loose.points[body])
    assert not ((labels[tuple(vl.T)] & (VOXEL_HAIR | VOXEL_HEAD)) > 0).all()
    # without a region or follicles, roots are packed on the head's faces near the guides' roots
    near = interpolate(guides, mesh, count=1500, points=10).strands
    nd = closest_points(mesh, near.points[near.offsets[:-1]])
    g_feet = closest_points(mesh, guides.points[guides.offsets[:-1]])[0]
    from scipy.spatial import cKDTree
    assert np.all(nd[2] < 0.6) and np.all(cKDTree(g_feet).query(nd[0])[0] < 15.0)


def test_head_candidates_are_clear_heads(sphere):
    rng = np.random.default_rng(1)
    p = rng.normal(size=(50000, 3))
    p *= (rng.uniform(R - 6, R + 8, len(p)) / np.linalg.norm(p, axis=1))[:, None]
    np.testing.assert_array_equal(head_candidates(sphere, p), _near_head(sphere, p, 0.0))


def test_resample_fractions_even_arc_length():
    pts = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0], [0, 0, 0], [0, 4, 0]], float)
    table, length, w = resample_fractions(pts, np.array([3, 2]), 5, widths=np.array([1, 2, 3, 4, 8.0]))
    np.testing.assert_allclose(length, [3, 4])
    np.testing.assert_allclose(table[0, :, 0], [0, 0.75, 1.5, 2.25, 3])
    np.testing.assert_allclose(table[1, :, 1], [0, 1, 2, 3, 4])
    np.testing.assert_allclose(w[0], [1, 1.75, 2.25, 2.625, 3])
    # a one-point strand repeats its root
    t1, l1, _ = resample_fractions(np.array([[1.0, 2, 3]]), np.array([1]), 4)
    np.testing.assert_allclose(t1[0], [[1, 2, 3]] * 4) and np.testing.assert_allclose(l1, [0])


def test_bad_inputs_name_the_input(sphere, guides, render_follicles):
    empty = Strands(points=np.zeros((0, 3), np.float32), counts=np.zeros(0, np.int32),
                    follicle_ids=np.zeros(0, np.int32), layers=np.zeros(0, np.int32))
    with pytest.raises(NodeError) as e:
        interpolate(empty, sphere, render_follicles)
    assert e.value.input == "guides"
    bad = Strands(points=np.where(np.arange(len(guides.points))[:, None] == 5, np.nan, guides.points),
                  counts=guides.counts, follicle_ids=guides.follicle_ids, layers=guides.layers)
    with pytest.raises(NodeError, match="finite") as e:
        interpolate(bad, sphere, render_follicles)
    assert e.value.input == "guides"
    with pytest.raises(NodeError) as e:
        interpolate(guides, Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros((0, 3))), render_follicles)
    assert e.value.input == "head"
    with pytest.raises(NodeError, match="more than") as e:
        interpolate(guides, sphere, render_follicles, count=len(render_follicles) + 1)
    assert e.value.input == "count"
    none = Follicles(positions=np.zeros((0, 3), np.float32), normals=np.zeros((0, 3), np.float32),
                     ids=np.zeros(0, np.int32), layers=np.zeros(0, np.int32), distance=np.zeros(0, np.float32))
    with pytest.raises(NodeError) as e:
        interpolate(guides, sphere, none)
    assert e.value.input == "follicles"
    with pytest.raises(NodeError) as e:
        interpolate(guides, sphere, region=SurfaceRegion(sphere, np.zeros(len(sphere.faces), bool)), count=100)
    assert e.value.input == "region"
    grid = VoxelGrid(origin=np.zeros(3), edge=1.0, labels=np.zeros((4, 4, 4), np.uint8),
                     normals=np.zeros((4, 4, 4, 3), np.float32), center=np.zeros(3))
    with pytest.raises(NodeError) as e:
        interpolate(guides, sphere, render_follicles, grid=grid)
    assert e.value.input == "grid"


def test_count_zero_passes_the_guides_through(sphere, guides, render_follicles):
    """count 0: no render hair; the guides are the strands and the guide outputs None (the
    export then writes the guides as /Groom/Strands and no /Groom/Guides)."""
    for kw in ({"follicles": render_follicles}, {"region": SurfaceRegion(sphere, np.ones(len(sphere.faces), bool))}):
        out = interpolate(guides, sphere, count=0, **kw)
        assert out.strands is guides
        assert out.guides is None and out.guide_ids is None and out.guide_weights is None
    made = interpolate(guides, sphere, render_follicles, count=500, points=8)
    assert made.guides is guides and len(made.strands) == 500


def test_point_colours_are_blended_root_to_tip(sphere, guides, render_follicles):
    """Guides with a colour per point (root to tip): the render hair gets per-point colour at
    the same arc-length fractions, blended with the weights; ``colors`` their mean."""
    if "point_colors" not in {f.name for f in __import__("dataclasses").fields(Strands)}:
        pytest.skip("Strands has no point_colors here")
    frac = np.tile(np.linspace(0.0, 1.0, int(guides.counts[0])), len(guides)).astype(np.float32)
    root, tip = np.array([0.05, 0.03, 0.02], np.float32), np.array([0.6, 0.5, 0.3], np.float32)
    coloured = guides.with_point_colors(root + frac[:, None] * (tip - root))
    out = interpolate(coloured, sphere, render_follicles, count=500, points=11).strands
    pc = out.point_colors.reshape(500, 11, 3)
    np.testing.assert_allclose(pc[:, 0], np.broadcast_to(root, (500, 3)), atol=1e-5)
    np.testing.assert_allclose(pc[:, -1], np.broadcast_to(tip, (500, 3)), atol=1e-5)
    np.testing.assert_allclose(pc[:, 5], np.broadcast_to((root + tip) / 2, (500, 3)), atol=1e-3)
    np.testing.assert_allclose(out.colors, pc.mean(axis=1), atol=1e-5)
    plain = interpolate(guides, sphere, render_follicles, count=500, points=11).strands
    assert plain.point_colors is None
    np.testing.assert_array_equal(plain.points, out.points)


def test_colour_from_guides_is_the_blend_interpolate_applies(sphere, guides, render_follicles):
    """strands.colour_from_guides: render hair shaped from uncoloured guides, then coloured
    from the coloured guides, equals render hair interpolated from the coloured guides, bit
    for bit (so reconstruct.json can shape the render hair while the guides are coloured)."""
    frac = np.tile(np.linspace(0.0, 1.0, int(guides.counts[0])), len(guides)).astype(np.float32)
    streak = (np.arange(len(guides)) % 7 == 0).astype(np.float32)[:, None]
    base = np.repeat(0.1 + 0.4 * streak, int(guides.counts[0]), axis=0)
    coloured = guides.with_point_colors(base + frac[:, None] * np.array([0.5, 0.35, 0.2], np.float32))
    direct = interpolate(coloured, sphere, render_follicles, count=500, points=11)
    shaped = interpolate(guides, sphere, render_follicles, count=500, points=11)
    out = colour_from_guides(shaped.strands, coloured, shaped.guide_ids, shaped.guide_weights)
    assert out.guides is coloured
    np.testing.assert_array_equal(out.strands.points, direct.strands.points)
    np.testing.assert_array_equal(out.strands.point_colors, direct.strands.point_colors)
    np.testing.assert_array_equal(out.strands.colors, direct.strands.colors)
    assert np.ptp(out.strands.colors[:, 0]) > 0.1  # the streaks came through, not one colour
    # per-strand colours only: blended per strand
    plain = colour_from_guides(shaped.strands, guides, shaped.guide_ids, shaped.guide_weights).strands
    assert plain.point_colors is None
    np.testing.assert_array_equal(plain.colors, shaped.strands.colors)
    # no render hair (interpolate's count 0): the coloured guides are the strands, no guides
    none = colour_from_guides(guides, coloured, None, None)
    assert none.strands is coloured and none.guides is None


def test_colour_from_guides_bad_inputs_name_the_input(sphere, guides, render_follicles):
    shaped = interpolate(guides, sphere, render_follicles, count=200, points=6)
    with pytest.raises(NodeError) as e:
        colour_from_guides(shaped.strands, guides, shaped.guide_ids, None)
    assert e.value.input == "guide_weights"
    with pytest.raises(NodeError) as e:
        colour_from_guides(shaped.strands, guides, shaped.guide_ids[:10], shaped.guide_weights[:10])
    assert e.value.input == "guide_ids" and "200" in str(e.value)
    few = Strands(points=guides.points[:60], counts=guides.counts[:2], follicle_ids=guides.follicle_ids[:2],
                  layers=guides.layers[:2], colors=guides.colors[:2])
    with pytest.raises(NodeError) as e:
        colour_from_guides(shaped.strands, few, shaped.guide_ids, shaped.guide_weights)
    assert e.value.input == "guides" and "not the guides" in str(e.value)


def _spherical_volume(inner: float, outer: float, edge: float = 1.0) -> VoxelGrid:
    """Hair voxels between radii ``inner`` and ``outer`` around the origin, head voxels inside."""
    n = int(np.ceil(outer / edge)) + 3
    ax = np.arange(-n, n + 1) * edge
    r = np.sqrt(ax[:, None, None] ** 2 + ax[None, :, None] ** 2 + ax[None, None, :] ** 2)
    labels = np.where((r > inner) & (r < outer), VOXEL_HAIR, 0).astype(np.uint8) | \
        np.where(r <= inner, VOXEL_HEAD, 0).astype(np.uint8)
    return VoxelGrid(origin=np.full(3, -n * edge), edge=edge, labels=labels,
                     normals=np.zeros(labels.shape + (3,), np.float32), center=np.zeros(3))


def test_inset_keeps_the_render_hair_off_the_shell(sphere, guides, render_follicles):
    grid = _spherical_volume(R - 1.0, R + 12.0)
    kw = dict(points=20, jitter=4.0, grid=grid)
    loose = interpolate(guides, sphere, render_follicles, **kw).strands
    inset = interpolate(guides, sphere, render_follicles, inset=6.0, **kw).strands
    r_loose, r_inset = (np.linalg.norm(s.points, axis=1) for s in (loose, inset))
    assert r_loose.max() > R + 8.0  # the jitter does reach into the band
    # within the hair voxels 6 mm (to the band's 7%) short of the shell, and the half voxel
    assert r_inset.max() <= R + 12.0 - 6.0 * 0.93 + 0.5 * np.sqrt(3)
    np.testing.assert_array_equal(inset.points[inset.offsets[:-1]], loose.points[loose.offsets[:-1]])
    with pytest.raises(NodeError, match="inset"):
        interpolate(guides, sphere, render_follicles, grid=grid, inset=20.0, points=8)


def test_lock_clumping_pulls_strands_to_fewer_guides(sphere, guides, render_follicles):
    near = interpolate(guides, sphere, render_follicles, points=16, clump=1.0, clump_strength=1.0).strands
    locks = interpolate(guides, sphere, render_follicles, points=16, clump=1.0, clump_strength=1.0,
                        clump_spacing=12.0).strands
    table, _, _ = resample_fractions(guides.points, guides.counts, 16)
    tips_near, tips_locks = (s.points[s.offsets[1:] - 1] for s in (near, locks))
    n_near, n_locks = (len(np.unique(np.round(t, 3), axis=0)) for t in (tips_near, tips_locks))
    assert n_locks < n_near / 4  # one guide per 12 mm cube of roots, against every guide
    # each tip is on a guide's tip but near the pole, where the guides run apart (a whorl: a
    # lock centre heading more than split_angle away clumps none); every root stays
    from scipy.spatial import cKDTree
    off = cKDTree(table[:, -1]).query(tips_locks)[0] > 0.05
    roots = locks.points[locks.offsets[:-1]]
    assert off.mean() < 0.1 and np.all(roots[off, 1] > 0.7 * R)
    np.testing.assert_allclose(locks.points[locks.offsets[:-1]], near.points[near.offsets[:-1]], atol=1e-5)


def test_lock_centres_one_per_cube_and_not_across_a_parting():
    from hairgraph.nodes.strands._interpolate import lock_centres

    rng = np.random.default_rng(3)
    g = rng.uniform(0, 40, (500, 3)) * [1, 1, 0]
    h = np.tile([0.0, 0.0, 1.0], (500, 1))
    h[g[:, 0] > 20] = [0.0, 0.0, -1.0]  # the right half heads the other way
    c = lock_centres(g, h, g, h, 10.0)
    centres = np.unique(c[c >= 0])
    assert len(np.unique(np.floor(g[centres] / 10.0), axis=0)) == len(centres)  # one per cube
    assert 12 <= len(centres) <= 16  # 4 x 4 cubes of 10 mm hold the roots
    assert np.all(c[c >= 0] != -1) and np.all((g[c[c >= 0], 0] > 20) == (g[c >= 0, 0] > 20))
