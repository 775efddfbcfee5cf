"""strands.grow on two concentric spheres (head r=30, shell r=45, cut at y=-10), flow down
the meridians: the layered growth of paper §6.2 as method.md reads it."""

import numpy as np
import pytest

from hairgraph import Context, NodeError
from hairgraph.nodes import _opencl
from hairgraph.nodes.follicles._layers import hair_thickness, layer_count
from hairgraph.nodes.strands import alpha_candidates, grow
from hairgraph.nodes.types import Follicles

R_HEAD, R_SHELL, Y_CUT = 30.0, 45.0, -10.0  # as in conftest.py

needs_opencl = pytest.mark.skipif(not _opencl.available(), reason="no OpenCL device")


@pytest.fixture(scope="module")
def grown(meridian_field, follicles_cap):
    return grow(meridian_field, follicles_cap, layers="follicles", backend="numpy")


def test_one_strand_per_follicle_in_follicle_order(grown, follicles_cap):
    assert len(grown) == len(follicles_cap)
    assert np.all(np.diff(grown.follicle_ids) > 0)
    np.testing.assert_array_equal(grown.layers, follicles_cap.layers[grown.follicle_ids])
    roots = grown.points[grown.offsets[:-1]]
    np.testing.assert_allclose(roots, follicles_cap.positions[grown.follicle_ids], atol=1e-5)


def test_segments_have_length_d(grown):
    a, b = grown.segments()
    np.testing.assert_allclose(np.linalg.norm(b - a, axis=1), 1.0, atol=1e-4)
    assert grown.counts.max() <= 301


def test_strands_stay_between_head_and_shell(grown):
    r = np.linalg.norm(grown.points, axis=1)
    assert r.min() >= R_HEAD - 1.0  # never more than a voxel into the head
    assert r.max() <= R_SHELL + 1.0  # never more than a voxel out of the shell
    assert grown.points[:, 1].min() >= Y_CUT - 1.0


def test_mean_depth_increases_with_layer(grown):
    depth = R_SHELL - np.linalg.norm(grown.points, axis=1)
    layer = np.repeat(grown.layers, grown.counts)
    means = [depth[layer == level].mean() for level in np.unique(layer)]
    assert len(means) == 4
    assert np.all(np.diff(means) > 0), means


def test_layers_share_no_voxel(grown, meridian_field):
    grid = meridian_field.grid
    flat = np.ravel_multi_index(grid.index_of(grown.points).T, grid.shape)
    layer = np.repeat(grown.layers, grown.counts)
    grown_point = np.ones(len(flat), bool)
    grown_point[grown.offsets[:-1]] = False  # roots are given by the follicles, not grown
    used = {}
    for level in np.unique(layer):
        used[level] = set(flat[(layer == level) & grown_point].tolist())
    levels = sorted(used)
    for i, a in enumerate(levels):
        for b in levels[i + 1:]:
            assert not used[a] & used[b], (a, b)


def test_strands_follow_the_flow_along_the_surface(grown, meridian_field):
    """Past the normal phase, the tangential part of each step points along w."""
    a, b = grown.segments()
    d = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    rhat = a / np.linalg.norm(a, axis=1, keepdims=True)
    tangential = d - (d * rhat).sum(axis=1, keepdims=True) * rhat
    moving = np.linalg.norm(tangential, axis=1) > 0.3  # not in the radial normal phase
    assert moving.mean() > 0.5
    w = -np.array([0, 1.0, 0]) + rhat[:, 1:2] * rhat
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    t = tangential[moving] / np.linalg.norm(tangential[moving], axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip((t * w[moving]).sum(axis=1), -1, 1)))
    assert np.median(angle) < 5.0


def test_strands_hug_the_outer_boundary(grown):
    """Eq 9 with the largest alpha: layer 1 runs within two voxels of the shell."""
    first = np.repeat(grown.layers == 1, grown.counts)
    r = np.linalg.norm(grown.points[first], axis=1)
    tips = grown.points[grown.offsets[1:] - 1][grown.layers == 1]
    assert np.median(R_SHELL - r) < 2.0
    assert np.all(tips[:, 1] < 0)  # they reached the lower end of the hair region


def test_length_limits_the_strand(meridian_field, follicles_cap):
    short = grow(meridian_field, follicles_cap, layers="follicles", length=20.0, backend="numpy")
    assert short.counts.max() == 21


def test_auto_layers_follow_eq_11(meridian_field, follicles_cap):
    mu = hair_thickness(meridian_field.grid)
    assert abs(mu - (R_SHELL - R_HEAD)) <= 1.5
    L = layer_count(meridian_field.grid)
    assert L == round(2 * mu / meridian_field.grid.edge)
    s = grow(meridian_field, follicles_cap, length=30.0, backend="numpy")
    assert s.layers.max() <= L  # clamped eq 7
    assert s.layers.max() > 0.8 * L


def test_progress_per_layer(meridian_field, follicles_cap):
    seen = []
    ctx = Context("grow", on_progress=lambda node, done, total, msg: seen.append((done, total)))
    grow(meridian_field, follicles_cap, layers=3, length=10.0, backend="numpy", ctx=ctx)
    assert seen == [(1, 3), (2, 3), (3, 3)]


def test_follow_continues_past_the_region(meridian_field, follicles_cap):
    stop = grow(meridian_field, follicles_cap, layers="follicles", length=80.0, backend="numpy")
    follow = grow(meridian_field, follicles_cap, layers="follicles", length=80.0, on_exit="follow",
                  backend="numpy")
    assert follow.counts.sum() > stop.counts.sum()


def test_alpha_candidates_largest_first():
    a = alpha_candidates(-1.0, 2.0, 7)
    assert a[0] == 2.0 and a[-1] == -1.0 and np.all(np.diff(a) < 0)


def test_bad_inputs(meridian_field, follicles_cap):
    unassigned = Follicles(follicles_cap.positions, follicles_cap.normals, follicles_cap.ids,
                           np.zeros(len(follicles_cap), np.int32), np.full(len(follicles_cap), np.nan, np.float32))
    with pytest.raises(NodeError):
        grow(meridian_field, unassigned, layers="follicles", backend="numpy")
    with pytest.raises(NodeError):
        grow(meridian_field, unassigned, layers=4, backend="numpy")
    with pytest.raises(NodeError):
        grow(meridian_field, follicles_cap, alpha_min=3.0, alpha_max=1.0, backend="numpy")


@needs_opencl
def test_numpy_equals_opencl(grown, meridian_field, follicles_cap):
    cl = grow(meridian_field, follicles_cap, layers="follicles", backend="opencl")
    np.testing.assert_array_equal(cl.counts, grown.counts)
    np.testing.assert_array_equal(cl.follicle_ids, grown.follicle_ids)
    np.testing.assert_array_equal(cl.layers, grown.layers)
    np.testing.assert_allclose(cl.points, grown.points, atol=1e-4)


@needs_opencl
def test_numpy_equals_opencl_follow_and_other_flow(spheres):
    field = spheres.field(flow="around", edge=1.5)
    fol = spheres.follicles(n=200, y_min=0.3, layers=3)
    a = grow(field, fol, layers="follicles", length=60.0, on_exit="follow", alpha_steps=9, backend="numpy")
    b = grow(field, fol, layers="follicles", length=60.0, on_exit="follow", alpha_steps=9, backend="opencl")
    np.testing.assert_array_equal(a.counts, b.counts)
    np.testing.assert_allclose(a.points, b.points, atol=1e-4)


def test_pass_goes_through_used_voxels_but_stays_in_the_hair(meridian_field, follicles_cap):
    stop = grow(meridian_field, follicles_cap, layers="follicles", length=120.0, backend="numpy")
    passing = grow(meridian_field, follicles_cap, layers="follicles", length=120.0, on_exit="pass",
                   backend="numpy")
    assert passing.counts.sum() > stop.counts.sum()
    r = np.linalg.norm(passing.points, axis=1)
    assert r.min() >= R_HEAD - 1.0 and r.max() <= R_SHELL + 1.0
    assert passing.points[:, 1].min() >= Y_CUT - 1.0


@needs_opencl
def test_numpy_equals_opencl_pass(meridian_field, follicles_cap):
    a = grow(meridian_field, follicles_cap, layers="follicles", length=120.0, on_exit="pass", backend="numpy")
    b = grow(meridian_field, follicles_cap, layers="follicles", length=120.0, on_exit="pass", backend="opencl")
    np.testing.assert_array_equal(a.counts, b.counts)
    np.testing.assert_allclose(a.points, b.points, atol=1e-4)


def test_interleaved_layers_keep_follicle_order(meridian_field, follicles_cap, grown):
    """Layers need not be contiguous in follicle order: strands still come out in it."""
    import dataclasses

    mixed = dataclasses.replace(follicles_cap, layers=(follicles_cap.ids % 3 + 1).astype(np.int32))
    backends = ["numpy"] + (["opencl"] if _opencl.available() else [])
    results = [grow(meridian_field, mixed, layers="follicles", length=40.0, backend=b) for b in backends]
    for s in results:
        assert np.all(np.diff(s.follicle_ids) > 0)
        np.testing.assert_allclose(s.points[s.offsets[:-1]], mixed.positions[s.follicle_ids], atol=1e-5)
        np.testing.assert_array_equal(s.layers, mixed.layers[s.follicle_ids])
    if len(results) == 2:
        np.testing.assert_array_equal(results[0].counts, results[1].counts)
        np.testing.assert_allclose(results[0].points, results[1].points, atol=1e-4)


@needs_opencl
def test_opencl_in_many_launches_equals_numpy(grown, meridian_field, follicles_cap, monkeypatch):
    """A layer larger than one launch grows in chunks through one scratch buffer: the
    points still land in follicle order, the region still shrinks once per layer."""
    from hairgraph.nodes.strands import _grow

    monkeypatch.setattr(_grow._OpenCLGrower, "chunk", 7)
    cl = grow(meridian_field, follicles_cap, layers="follicles", backend="opencl")
    np.testing.assert_array_equal(cl.counts, grown.counts)
    np.testing.assert_array_equal(cl.points, grown.points)


@needs_opencl
def test_opencl_final_region_equals_numpy(meridian_field, follicles_cap):
    """The region left after the last layer (the voxels no strand used) is the same."""
    from hairgraph.nodes.strands import grow_layers

    roots = np.asarray(follicles_cap.positions, np.float32)
    layers = np.asarray(follicles_cap.layers, np.int32)
    _, _, a = grow_layers(meridian_field, roots, layers, length=80.0, backend="numpy")
    _, _, b = grow_layers(meridian_field, roots, layers, length=80.0, backend="opencl")
    np.testing.assert_array_equal(a, b)
    assert (a & 1).sum() < ((meridian_field.grid.labels & 1) != 0).sum()  # layers used voxels


@needs_opencl
def test_opencl_with_device_memory_equals_numpy(grown, meridian_field, follicles_cap, monkeypatch):
    """The path a GPU takes: grid and output copied to and from device memory instead of
    shared with the host (forced here on the CPU device)."""
    monkeypatch.setattr(_opencl, "host_is_device", lambda queue: False)
    cl = grow(meridian_field, follicles_cap, layers="follicles", backend="opencl")
    np.testing.assert_array_equal(cl.counts, grown.counts)
    np.testing.assert_array_equal(cl.points, grown.points)


def test_steering_goes_round_a_blocking_strand(meridian_field, follicles_cap):
    """A strand whose way down the meridian is blocked by an earlier layer's strand lying
    across it stops without steering, and goes round it with steering; layers still share
    no voxel."""
    from hairgraph.nodes.strands import grow_layers

    roots = np.asarray(follicles_cap.positions, np.float32)
    layers = np.asarray(follicles_cap.layers, np.int32)
    plain = grow(meridian_field, follicles_cap, layers="follicles", length=120.0, backend="numpy")
    steered = grow(meridian_field, follicles_cap, layers="follicles", length=120.0, steer=(30.0, 60.0),
                   backend="numpy")
    assert steered.counts.sum() > plain.counts.sum()
    grid = meridian_field.grid
    flat = np.ravel_multi_index(grid.index_of(steered.points).T, grid.shape)
    layer = np.repeat(steered.layers, steered.counts)
    grown_point = np.ones(len(flat), bool)
    grown_point[steered.offsets[:-1]] = False
    owners = {}
    for f, level in zip(flat[grown_point].tolist(), layer[grown_point].tolist()):
        owners.setdefault(f, set()).add(level)
    assert max(len(o) for o in owners.values()) == 1
    _, _, state = grow_layers(meridian_field, roots, layers, length=120.0, steer=(30.0, 60.0))
    assert (state & 1).sum() < (grow_layers(meridian_field, roots, layers, length=120.0)[2] & 1).sum()


@needs_opencl
@pytest.mark.parametrize("on_exit", ["stop", "pass"])
def test_numpy_equals_opencl_with_steering(meridian_field, follicles_cap, spheres, on_exit):
    for field, fol in ((meridian_field, follicles_cap),
                       (spheres.field(flow="around", edge=1.5), spheres.follicles(n=200, y_min=0.3, layers=3))):
        kw = dict(layers="follicles", length=120.0, steer=(25.0, 50.0, 100.0), on_exit=on_exit)
        a = grow(field, fol, backend="numpy", **kw)
        b = grow(field, fol, backend="opencl", **kw)
        np.testing.assert_array_equal(a.counts, b.counts)
        np.testing.assert_array_equal(a.points, b.points)


def test_steering_angles_are_checked(meridian_field, follicles_cap):
    with pytest.raises(NodeError, match="steer"):
        grow(meridian_field, follicles_cap, layers="follicles", steer=(0.0,), backend="numpy")


@needs_opencl
def test_error_between_launches_leaves_no_kernel_on_freed_memory(meridian_field, follicles_cap, monkeypatch):
    """An exception between two chunk launches propagates after the queue has drained (the
    output is host memory the device writes into); the next growth works."""
    from hairgraph.nodes.strands import _grow

    monkeypatch.setattr(_grow._OpenCLGrower, "chunk", 5)
    real, calls = _grow._morton, []

    def failing_morton(points, vol):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("injected")
        return real(points, vol)

    monkeypatch.setattr(_grow, "_morton", failing_morton)
    with pytest.raises(RuntimeError, match="injected"):
        grow(meridian_field, follicles_cap, layers="follicles", backend="opencl")
    monkeypatch.setattr(_grow, "_morton", real)
    again = grow(meridian_field, follicles_cap, layers="follicles", backend="opencl")
    assert again.counts.sum() > len(again.counts)


def test_growth_output_memory_is_private():
    """The output array is private anonymous memory (a fork does not share its writes)."""
    import sys

    from hairgraph.nodes.strands import _grow

    a = _grow._untouched_points(100_000)
    assert a.flags.writeable and not a[:10].any()
    if not sys.platform.startswith("linux"):
        return
    start = a.ctypes.data
    with open("/proc/self/maps") as maps:
        for line in maps:
            lo, hi = (int(x, 16) for x in line.split()[0].split("-"))
            if lo <= start < hi:
                assert line.split()[1][3] == "p", line  # rw-p, not rw-s
                break
        else:
            pytest.fail("mapping not found")


def test_a_grid_without_hair_is_a_clear_error(meridian_field, follicles_cap):
    import dataclasses

    from hairgraph.nodes.types import VOXEL_HAIR

    grid = meridian_field.grid
    bare = dataclasses.replace(grid, labels=(grid.labels & ~np.uint8(VOXEL_HAIR)).astype(grid.labels.dtype))
    field = dataclasses.replace(meridian_field, grid=bare)
    for backend in ["numpy"] + (["opencl"] if _opencl.available() else []):
        with pytest.raises(NodeError, match="no hair voxels"):
            grow(field, follicles_cap, layers="follicles", backend=backend)


def test_inset_keeps_strands_inside_the_shell_by_that_much(meridian_field, follicles_cap):
    plain = grow(meridian_field, follicles_cap, layers="follicles", length=120.0, backend="numpy")
    inset = grow(meridian_field, follicles_cap, layers="follicles", length=120.0, inset=3.0, backend="numpy")
    r_plain = np.linalg.norm(plain.points, axis=1)
    r_inset = np.linalg.norm(inset.points, axis=1)
    assert r_plain.max() > R_SHELL - 1.5  # layer 1 hugs the shell ...
    # ... and 3 voxels in, it hugs a shell 3 mm smaller (points anywhere in their voxel)
    assert R_SHELL - 3.0 - 1.0 < r_inset.max() <= R_SHELL - 3.0 + 1.0
    assert np.percentile(r_inset, 99) < np.percentile(r_plain, 99) - 2.0
    assert r_inset.min() >= R_HEAD - 1.0
    assert inset.points[:, 1].min() >= Y_CUT + 3.0 - 1.0  # the cut side is shell too
    # "pass" may cross the inset band, never the shell
    passing = grow(meridian_field, follicles_cap, layers="follicles", length=120.0, inset=3.0, on_exit="pass",
                   backend="numpy")
    assert passing.counts.sum() > inset.counts.sum()
    assert np.linalg.norm(passing.points, axis=1).max() <= R_SHELL + 1.0


def test_pass_lifts_a_root_without_flow_along_n(spheres):
    """Roots in head voxels (no w there) under an earlier layer's voxels: layer 2 starts
    where layer 1 did. "stop" cannot leave the root; "pass" rises along N through the used
    voxels and then follows the flow."""
    one = spheres.follicles(n=200, y_min=0.6, layers=1)
    pos = np.concatenate([one.positions, one.positions]) * np.float32(0.985)  # 0.45 mm into the head
    n = len(pos)
    fol = Follicles(positions=pos, normals=np.concatenate([one.normals, one.normals]),
                    ids=np.arange(n, dtype=np.int32), layers=np.repeat(np.array([1, 2], np.int32), n // 2),
                    distance=np.concatenate([one.distance, one.distance]))
    field = spheres.field()
    stop = grow(field, fol, layers="follicles", length=200.0, backend="numpy")
    passing = grow(field, fol, layers="follicles", length=200.0, on_exit="pass", backend="numpy")
    assert np.median(stop.counts[stop.layers == 1]) > 20  # layer 1 grows either way
    assert (~np.isin(np.arange(n // 2, n), stop.follicle_ids)).mean() > 0.9  # layer 2 is stuck
    late = passing.counts[passing.layers == 2]
    assert len(late) > 0.9 * (n // 2) and np.median(late) > 20
    if _opencl.available():
        cl = grow(field, fol, layers="follicles", length=200.0, on_exit="pass", backend="opencl")
        np.testing.assert_array_equal(cl.counts, passing.counts)
        np.testing.assert_allclose(cl.points, passing.points, atol=1e-4)


def test_a_length_beyond_the_memory_budget_is_refused_before_growing(meridian_field, follicles_cap, monkeypatch):
    monkeypatch.setenv("HAIRGRAPH_MEMORY_LIMIT", "64M")
    with pytest.raises(NodeError) as e:
        grow(meridian_field, follicles_cap, layers="follicles", length=1e7, backend="numpy")
    assert e.value.input == "length" and "memory budget" in str(e.value)


def _radial_run(strands) -> np.ndarray:
    """Per strand, the number of leading segments that run along the radius (the meridian
    field's N) within 1 degree."""
    runs = np.zeros(len(strands), np.int64)
    for i, pts in enumerate(np.split(strands.points, np.cumsum(strands.counts)[:-1])):
        seg = np.diff(pts.astype(np.float64), axis=0)
        radial = pts[:-1] / np.linalg.norm(pts[:-1], axis=1, keepdims=True)
        along = np.einsum("ij,ij->i", seg, radial) / np.linalg.norm(seg, axis=1) > np.cos(np.radians(1.0))
        runs[i] = len(along) if along.all() else int(np.argmin(along))
    return runs


def test_normal_length_bounds_the_rise_along_n(meridian_field, follicles_cap, grown):
    """The paper's eq 8 rises along N while the region allows (layer 1: through the whole
    hair thickness); normal_length = 3 mm stops the rise after three steps, and the flow
    phase then lifts the strand at alpha_max's slant instead of straight up."""
    bounded = grow(meridian_field, follicles_cap, layers="follicles", normal_length=3.0, backend="numpy")
    assert np.median(_radial_run(grown)[grown.layers == 1]) > 6  # the paper: far along N
    assert _radial_run(bounded).max() <= 3
    np.testing.assert_array_equal(bounded.follicle_ids, grown.follicle_ids)  # every strand still grows
    r = np.linalg.norm(bounded.points, axis=1)
    assert r.min() >= R_HEAD - 1.0 and r.max() <= R_SHELL + 1.0
    # the first segment after the rise turns towards the flow: about 27 degrees off N at alpha_max
    first = [pts[3:5] for pts in np.split(bounded.points, np.cumsum(bounded.counts)[:-1]) if len(pts) > 5]
    seg = np.array([b - a for a, b in first], np.float64)
    radial = np.array([a / np.linalg.norm(a) for a, _ in first])
    off_n = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", seg, radial) / np.linalg.norm(seg, axis=1), -1, 1)))
    assert np.median(off_n) > 45.0


def test_normal_length_zero_starts_in_the_flow_phase(meridian_field, follicles_cap):
    """No step along N: a root in a voxel with flow turns at once; one in a head voxel (w = 0
    there, so every candidate u of eq 9 is N) takes one step out before the flow takes over."""
    none = grow(meridian_field, follicles_cap, layers="follicles", normal_length=0.0, on_exit="pass",
                backend="numpy")
    runs = _radial_run(none)
    assert runs.max() <= 1 and (runs == 0).mean() > 0.3


@needs_opencl
@pytest.mark.parametrize("normal_length,on_exit", [(0.0, "pass"), (2.0, "pass"), (3.0, "stop")])
def test_numpy_equals_opencl_normal_length(meridian_field, follicles_cap, normal_length, on_exit):
    kw = dict(layers="follicles", length=120.0, on_exit=on_exit, normal_length=normal_length)
    a = grow(meridian_field, follicles_cap, backend="numpy", **kw)
    b = grow(meridian_field, follicles_cap, backend="opencl", **kw)
    np.testing.assert_array_equal(a.counts, b.counts)
    np.testing.assert_allclose(a.points, b.points, atol=1e-4)
