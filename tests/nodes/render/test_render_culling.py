"""The render's shortcuts leave its images as they are: segment-tile pairs the head hides
are not binned, only the vertices of binned segments are shaded, the deep opacity sums run
on the device, the tiles' keys are merge sorted, and the head's soft shadow maps are
filtered only where the head looks them up."""

import numpy as np
import pytest

from hairgraph.nodes import _opencl
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.render import _strands as S
from hairgraph.nodes.render._raster import rasterize_mesh

from meshes import falling_groom, uv_sphere

needs_opencl = pytest.mark.skipif(not _opencl.available(), reason="no OpenCL device")

PARAMS = dict(hair_color=(0.2, 0.11, 0.055), color_variation=0.25, lights=S.DEFAULT_LIGHTS,
              light_space="camera", ambient=0.06, width_mm=0.08, tip_width=0.5, opacity=0.9,
              specular=(0.22, 0.3), exponents=(180.0, 40.0), shifts=(-0.1, 0.12), shadow_density=0.3,
              shadow_cell=1.0, skin_color=(0.55, 0.36, 0.28), background=(0.18, 0.18, 0.18), seed=0)


def scene(eye=(0.0, 80.0, 300.0), width=256, height=192):
    """A groom falling over a sphere seen from above the front: the strands behind the
    sphere are hidden by it in tiles the sphere fills."""
    groom, head = falling_groom(400, 20), uv_sphere(40.0, rings=24, segments=48)
    cam = look_at(eye, (0, 0, 0), (0, 1, 0), focal_px=700.0, width=width, height=height)
    sc = S._scene(groom, cam, head, dict(PARAMS))
    return sc, cam, head, rasterize_mesh(head, cam).depth


def test_tile_far_is_the_farthest_visible_depth_of_each_tile():
    depth = np.full((40, 70), np.inf, np.float32)
    depth[:32, :32] = 100.0
    depth[5, 7] = 120.0
    depth[:32, 32:64] = 50.0
    depth[0, 40] = np.inf  # one pixel without head: nothing is hidden in that tile
    far = S._tile_far(depth, 70, 40)
    assert far.shape == (3 * 2,)
    assert far[0] == np.float32(120.0) + np.float32(S.DEPTH_BIAS)
    assert far[1] == np.inf and np.all(far[2:] == np.inf)
    depth[0, 40] = 60.0
    assert S._tile_far(depth, 70, 40)[1] == np.float32(60.0) + np.float32(S.DEPTH_BIAS)


def test_segment_near_is_the_nearer_end_where_the_depths_are_close():
    a = np.array([10.0, 10.0, 2.0], np.float32)
    b = np.array([12.0, 30.0, 3.0], np.float32)
    assert S._segment_near(a, b).tolist() == [10.0, -np.inf, 2.0]


def test_numpy_culling_drops_hidden_pairs_and_keeps_the_image():
    sc, cam, head, depth = scene()
    first, cum = S._maps_numpy(sc)
    geo = S._project_numpy(sc)
    start_all, keys_all, tiles_x = S._bin_numpy(sc, geo)
    start, keys, _ = S._bin_numpy(sc, geo, S._tile_far(depth, sc.width, sc.height))
    assert len(keys) < 0.9 * len(keys_all)  # the sphere hides a good share of the pairs
    assert set(keys.tolist()) <= set(keys_all.tolist())
    used = S._used_vertices(sc, keys)
    assert 0.3 * len(sc.P) < used.sum() < len(sc.P)
    _, color_all = S._shade_numpy(sc, first, cum)
    _, color = S._shade_numpy(sc, first, cum, only=used, geo=geo)
    np.testing.assert_array_equal(color[used], color_all[used])
    assert not color[~used].any()
    a = S._composite_numpy(sc, geo, color_all, start_all, keys_all, tiles_x, depth)
    b = S._composite_numpy(sc, geo, color, start, keys, tiles_x, depth)
    np.testing.assert_array_equal(b, a)
    assert (a[:, 3] < 0.9).sum() > 1000  # hair in the picture


@needs_opencl
@pytest.mark.parametrize("eye", [(0.0, 80.0, 300.0), (0.0, -300.0, 40.0)])
def test_opencl_culling_keeps_every_pass(monkeypatch, eye):
    from hairgraph.nodes.render import _strands_cl as C

    sc, cam, head, depth = scene(eye)
    culled = C.render_opencl(sc, depth, direction=True)
    far = S._tile_far(depth, sc.width, sc.height)
    assert np.isfinite(far).sum() >= 2  # tiles the head fills
    monkeypatch.setattr(S, "_tile_far", lambda d, w, h: np.full_like(far, np.inf))
    whole = C.render_opencl(sc, depth, direction=True)
    for a, b in zip(culled, whole):
        np.testing.assert_array_equal(a, b)


@needs_opencl
def test_opencl_shades_only_the_listed_vertices_as_the_twin():
    from hairgraph.nodes.render import _strands_cl as C

    sc, cam, head, depth = scene()
    first, cum = S._maps_numpy(sc)
    geo = S._project_numpy(sc)
    _, keys, _ = S._bin_numpy(sc, geo, S._tile_far(depth, sc.width, sc.height))
    used = S._used_vertices(sc, keys)
    shade = sc.visit[used[sc.visit]]
    _, _, geo_c, color_c = C.stages_opencl(sc, first, cum, shade=shade)
    _, color_n = S._shade_numpy(sc, first, cum, only=used)
    np.testing.assert_allclose(geo_c, geo, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(color_c, color_n, rtol=1e-4, atol=1e-5)
    assert not color_c[~used].any() and np.all(color_c[:-1][used[:-1]][:, :3].sum(axis=1) > 0)


@needs_opencl
def test_map_records_kernel_packs_the_host_sums():
    from hairgraph.nodes.render import _strands_cl as C

    rng = np.random.default_rng(3)
    n = 500
    layers = rng.integers(0, 1 << 27, size=n * S.DEEP_LAYERS).astype(np.int32)  # sums beyond float's 2^24
    layers[: 8 * S.DEEP_LAYERS] = rng.integers(0, 9, size=8 * S.DEEP_LAYERS)
    first = rng.uniform(100, 200, n).astype(np.float32)
    first[::7] = np.inf
    head = np.where(rng.uniform(size=n) < 0.5, np.inf, rng.uniform(100, 200, n)).astype(np.float32)
    rec = C.records_opencl(layers, first, head)
    np.testing.assert_array_equal(rec, C.map_records(first, S._deep_cumulative(layers), head))
    rec = rec.reshape(n, -1)
    np.testing.assert_array_equal(rec[:, 2:S.DEEP_LAYERS + 3].ravel(), S._deep_cumulative(layers))
    assert rec[:, 3:S.DEEP_LAYERS + 3].max() > 2**24 / S.DEEP_SCALE
    assert len(C.records_opencl(np.zeros(0, np.int32), np.zeros(0, np.float32), np.zeros(0, np.float32))) == 0


@needs_opencl
def test_sort_tiles_sorts_each_tile():
    from hairgraph.nodes.render import _strands_cl as C

    rng = np.random.default_rng(5)
    sizes = [0, 1, 2, 15, 16, 17, 33, 64, 100, 1000, 4097]  # one run, several, odd and even merge passes
    start = np.r_[0, np.cumsum(sizes)].astype(np.int32)
    keys = rng.choice(np.uint64(1) << np.uint64(60), size=int(start[-1]), replace=False).astype(np.uint64)
    keys[start[9]:start[10]] = np.arange(1000, 0, -1, dtype=np.uint64)  # descending
    out = C.sort_opencl(start, keys)
    for a, b in zip(start[:-1], start[1:]):
        np.testing.assert_array_equal(out[a:b], np.sort(keys[a:b]))


def _soft_maps_whole(sc, first, cum):
    """The head's soft maps filtered over the whole of every map (the reference)."""
    from scipy.ndimage import gaussian_filter

    soft_first, soft_cum = np.empty_like(first), np.empty_like(cum)
    for cam, off in zip(sc.light_cams, sc.map_offsets):
        n = cam.width * cam.height
        soft_first[off:off + n] = S._min_filter(first[off:off + n].reshape(cam.height, cam.width), 5).ravel()
        c = cum[off * (S.DEEP_LAYERS + 1):(off + n) * (S.DEEP_LAYERS + 1)].reshape(cam.height, cam.width, -1)
        soft_cum[off * (S.DEEP_LAYERS + 1):(off + n) * (S.DEEP_LAYERS + 1)] = \
            gaussian_filter(c, sigma=(2.0, 2.0, 0.0), mode="nearest").ravel()
    return soft_first, soft_cum


def test_head_soft_maps_filtered_where_looked_up_equal_the_whole_maps(monkeypatch):
    sc, cam, head, depth = scene()
    first, cum = S._maps_numpy(sc)
    X, N = np.asarray(head.vertices, np.float64), np.asarray(head.normals, np.float64)
    vis, amb = S._map_visibility(sc, first, cum, X, N)
    # the reference: the lookups on maps filtered whole (the filters made identities on the
    # crop, with the wholly filtered maps passed in)
    soft_first, soft_cum = _soft_maps_whole(sc, first, cum)
    monkeypatch.setattr(S, "_min_filter", lambda a, size: a)
    import scipy.ndimage

    monkeypatch.setattr(scipy.ndimage, "gaussian_filter", lambda a, **k: a)
    vis_w, amb_w = S._map_visibility(sc, soft_first, soft_cum, X, N)
    for a, b in zip(vis, vis_w):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(amb, amb_w)
    assert 0.05 < float(np.mean([v.mean() for v in vis])) < 0.999  # some shadow on the head


@needs_opencl
def test_opacity_splatted_into_the_records_equals_separate_layers():
    from hairgraph.nodes.render import _strands_cl as C

    sc, cam, head, depth = scene()
    first = S._dilate_first(sc, S._splat_first_numpy(sc))
    direct = C.light_records_opencl(sc, first)
    packed = C.light_records_opencl(sc, first, in_place=False)
    np.testing.assert_array_equal(direct, packed)
    rec = direct.reshape(len(first), -1)
    assert rec[:, S.DEEP_LAYERS + 2].max() > 1.0 and np.isfinite(rec[:, 0]).sum() > 100  # hair in the maps
    np.testing.assert_array_equal(rec[:, 1], sc.head_maps)
