import numpy as np
import pytest

from hairgraph.nodes import _opencl
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.render import _strands as S
from hairgraph.nodes.render import render_strands
from hairgraph.nodes.types import Strands

from meshes import falling_groom, strands_of, uv_sphere

needs_opencl = pytest.mark.skipif(not _opencl.available(), reason="no OpenCL device")

# ambient light only, no shadows, no per-strand variation: every strand shows its albedo
FLAT = dict(lights=((0.0, -1.0, 0.0, 0.0),), ambient=1.0, shadow_density=0.0, color_variation=0.0,
            hair_color=(1.0, 1.0, 1.0), background=(0.0, 0.0, 0.0), tip_width=1.0)


def sphere():
    """The head the strands fall on: a 40 mm UV sphere."""
    return uv_sphere(40.0, rings=24, segments=48)


def line(a, b, n=20):
    return np.linspace(a, b, n)


def camera(width=160, height=120, eye=(0.0, 0.0, 300.0), dist=None, focal=250.0):
    return look_at(eye, (0, 0, 0), (0, 1, 0), focal_px=focal, width=width, height=height, dist=dist)


# --------------------------------------------------------------------------- backends agree


@needs_opencl
def test_opencl_matches_numpy_reference(monkeypatch):
    groom, head = falling_groom(), sphere()
    cam = camera(dist=(-0.05, 0.01, 0.0, 0.0))
    monkeypatch.setattr(S, "_CHUNK_KEYS", 300)  # the NumPy twin composites in many batches
    a = render_strands(groom, cam, head=head, backend="numpy")
    b = render_strands(groom, cam, head=head, backend="opencl")
    assert a.shape == (120, 160, 4) and a.dtype == np.float32
    # the hair covers a good part of the image, so the comparison says something
    assert ((a[..., 3] > 0.5) & (a[..., 3] < 1)).sum() > 500 or (a[..., 3] > 0.5).sum() > 2000
    np.testing.assert_allclose(b, a, atol=2e-4)


@needs_opencl
def test_each_kernel_matches_its_twin():
    from hairgraph.nodes.render import _strands_cl as C

    groom, head = falling_groom(120, 16), sphere()
    cam = camera()
    sc = S._scene(groom, cam, head, dict(S_DEFAULTS))
    raw_n = S._splat_first_numpy(sc)
    first = S._dilate_first(sc, raw_n)
    layers_n = S._splat_opacity_numpy(sc, first)
    cum = S._deep_cumulative(layers_n)
    geo_n, color_n = S._shade_numpy(sc, first, cum)
    raw_c, layers_c, geo_c, color_c = C.stages_opencl(sc, first, cum)
    np.testing.assert_array_equal(raw_c, raw_n)
    assert np.isfinite(raw_n).sum() > 100 and layers_n.sum() > 0
    np.testing.assert_allclose(layers_c, layers_n, atol=len(sc.light_cams))
    np.testing.assert_allclose(geo_c, geo_n, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(color_c, color_n, rtol=1e-4, atol=1e-5)
    assert np.ptp(color_n[:-1, 0]) > 0.05  # the shading varies


S_DEFAULTS = dict(hair_color=(0.2, 0.11, 0.055), color_variation=0.25, lights=S.DEFAULT_LIGHTS,
                  light_space="camera", ambient=0.06, width_mm=0.08, tip_width=0.5, opacity=0.9,
                  specular=(0.22, 0.3), exponents=(180.0, 40.0), shifts=(-0.1, 0.12), shadow_density=0.3,
                  shadow_cell=1.0, skin_color=(0.55, 0.36, 0.28), background=(0.18, 0.18, 0.18), seed=0)


def test_numpy_batches_do_not_change_the_image(monkeypatch):
    groom, head = falling_groom(), sphere()
    cam = camera()
    whole = render_strands(groom, cam, head=head, backend="numpy")
    monkeypatch.setattr(S, "_CHUNK_KEYS", 100)
    assert np.array_equal(render_strands(groom, cam, head=head, backend="numpy"), whole)


@needs_opencl
def test_opencl_is_deterministic():
    groom, head = falling_groom(), sphere()
    cam = camera()
    a = render_strands(groom, cam, head=head, backend="opencl")
    b = render_strands(groom, cam, head=head, backend="opencl")
    assert np.array_equal(a, b)


# --------------------------------------------------------------------------- geometry


@pytest.mark.parametrize("dist", [None, (-0.12, 0.03, 0.002, -0.001)])
def test_straight_strand_lands_where_the_camera_projects_it(dist):
    cam = camera(200, 150, eye=(30.0, 20.0, 280.0), dist=dist)
    pts = line((-60.0, -25.0, 10.0), (55.0, 30.0, -20.0), 60)
    img = render_strands(strands_of([pts]), cam, width_mm=0.6, opacity=1.0, backend="numpy", **FLAT)
    alpha = img[..., 3]
    uv = cam.project(pts.astype(np.float64))
    # across the strand (it runs mostly along u), the alpha-weighted mean row of each
    # column is the projected v there
    checked = 0
    for u in range(int(np.ceil(uv[:, 0].min())) + 1, int(np.floor(uv[:, 0].max()))):
        col = alpha[:, u]
        if col.sum() < 0.3:
            continue
        v_img = (col * np.arange(len(col))).sum() / col.sum()
        v_true = np.interp(u, uv[:, 0], uv[:, 1])
        assert abs(v_img - v_true) < 0.1, (u, v_img, v_true)
        checked += 1
    assert checked > 80
    # nothing far from the projected polyline
    vv, uu = np.nonzero(alpha > 0)
    dense = np.linspace(0, 1, 2000)
    poly = np.c_[np.interp(dense, np.linspace(0, 1, len(uv)), uv[:, 0]),
                 np.interp(dense, np.linspace(0, 1, len(uv)), uv[:, 1])]
    d = np.min(np.hypot(uu[:, None] - poly[None, :, 0], vv[:, None] - poly[None, :, 1]), axis=1)
    assert d.max() < 2.0


def test_head_occludes_strands_behind_it():
    head = sphere()
    cam = camera()
    behind = line((-120.0, 5.0, -60.0), (120.0, 5.0, -60.0), 40)  # passes behind the sphere
    front = line((-70.0, -15.0, 60.0), (70.0, -15.0, 60.0), 40)  # passes in front of it
    kw = dict(head=head, width_mm=0.8, opacity=1.0, backend="numpy", lights=((0, 0, -1, 1.0),),
              hair_color=(0.0, 0.0, 1.0), skin_color=(1.0, 0.0, 0.0), shadow_density=0.0,
              color_variation=0.0, background=(0.0, 1.0, 0.0), tip_width=1.0)
    bare = render_strands(strands_of([line((0, 500, 0), (1, 500, 0), 2)]), cam, **kw)
    img = render_strands(strands_of([behind, front]), cam, **kw)
    head_px = bare[..., 0] > 0.05  # lit skin
    # the strand behind: visible beside the head, hidden over it
    row_b = int(round(cam.project(np.array([[0.0, 5.0, -60.0]]))[0, 1]))
    cols = np.arange(cam.width)
    over_head = head_px[row_b]
    assert over_head.sum() > 40
    blue_b = img[row_b - 1:row_b + 2, :, 2].max(axis=0)
    assert np.all(blue_b[over_head] < 1e-6)
    beside = (~over_head) & (np.abs(cols - cam.width / 2) < 75) & (bare[row_b, :, 1] > 0.99)
    assert beside.sum() > 10 and np.all(blue_b[beside] > 0.1)
    # the strand in front: visible over the head
    row_f = int(round(cam.project(np.array([[0.0, -15.0, 60.0]]))[0, 1]))
    blue_f = img[row_f - 1:row_f + 2, :, 2].max(axis=0)
    assert np.all(blue_f[head_px[row_f]] > 0.3)
    # elsewhere the head is untouched by the strands
    far = np.ones(cam.height, bool)
    far[[row_b - 2, row_b - 1, row_b, row_b + 1, row_b + 2, row_f - 2, row_f - 1, row_f, row_f + 1, row_f + 2]] = False
    np.testing.assert_allclose(img[far], bare[far], atol=1e-6)


def test_strands_occlude_each_other_front_to_back():
    cam = camera()
    near = line((-50.0, 0.0, 40.0), (50.0, 0.0, 40.0), 30)
    far = line((0.0, -40.0, -40.0), (0.0, 40.0, -40.0), 30)
    s = strands_of([far, near])
    colors = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], np.float32)
    s = Strands(s.points, s.counts, s.follicle_ids, s.layers, colors=colors)
    img = render_strands(s, cam, width_mm=3.0, opacity=1.0, backend="numpy", **{**FLAT, "hair_color": (1, 1, 1)})
    c = cam.project(np.array([[0.0, 0.0, 40.0]]))[0]
    px = img[int(round(c[1])), int(round(c[0]))]
    assert px[1] > 0.9 and px[0] < 1e-3  # the near (green) strand covers the far (red) one


# --------------------------------------------------------------------------- coverage


@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (1.0, 0.55, 0.0), (0.3, 1.0, 0.0)])
def test_subpixel_strand_brightness_scales_with_width(direction):
    cam = camera(200, 150, focal=400.0)
    d = np.asarray(direction) / np.linalg.norm(direction)
    pts = line(-45 * d, 45 * d, 30)
    totals = []
    widths_px = np.array([0.1, 0.2, 0.4, 0.8])
    for w in widths_px:
        img = render_strands(strands_of([pts]), cam, width_mm=w * 300.0 / 400.0, opacity=1.0, backend="numpy",
                             **FLAT)
        totals.append(img[..., 0].sum())
        # fainter, never more than its width (per column or row: w / cos of the angle)
        stretch = 1.0 / np.max(np.abs(d[:2]) / np.linalg.norm(d[:2]))
        assert img[..., 3].max() <= w * stretch * 1.0001 + 1e-6
    totals = np.array(totals)
    # ink = width x projected length: proportional to the width
    np.testing.assert_allclose(totals / totals[0], widths_px / widths_px[0], rtol=0.01)
    length_px = np.linalg.norm(np.diff(cam.project(np.array([-45 * d, 45 * d])), axis=0))
    np.testing.assert_allclose(totals[0], 0.1 * length_px, rtol=0.03)


def test_width_projects_with_distance():
    pts_near = line((-30.0, 10.0, 100.0), (30.0, 10.0, 100.0), 20)
    pts_far = line((-30.0, -10.0, -100.0), (30.0, -10.0, -100.0), 20)
    cam = camera(200, 150)
    one = lambda p: render_strands(strands_of([p]), cam, width_mm=0.3, opacity=1.0, backend="numpy", **FLAT)  # noqa: E731
    ink_near, ink_far = one(pts_near)[..., 0].sum(), one(pts_far)[..., 0].sum()
    len_near = np.ptp(cam.project(pts_near[[0, -1]].astype(np.float64))[:, 0])
    len_far = np.ptp(cam.project(pts_far[[0, -1]].astype(np.float64))[:, 0])
    # ink ~ length x width, both scale with 1 / z
    expected = (len_near / len_far) * (400.0 / 200.0)
    assert abs(ink_near / ink_far / expected - 1) < 0.03


# --------------------------------------------------------------------------- shading


def test_shading_varies_along_and_across_strands():
    groom, head = falling_groom(400, 24), sphere()
    cam = camera(320, 240, focal=500.0)
    img = render_strands(groom, cam, head=head, backend="numpy")
    hair = img[..., 3] > 0.9
    lum = img[..., :3].mean(axis=2)[hair]
    assert hair.sum() > 3000
    assert lum.std() / lum.mean() > 0.15
    # no strand renders black or blows out everywhere
    assert 0.005 < np.median(lum) < 1.0


def test_empty_groom_shows_head_and_background():
    head, cam = sphere(), camera()
    empty = Strands(np.zeros((0, 3), np.float32), np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0, np.int32))
    img = render_strands(empty, cam, head=head, backend="numpy", background=(0.0, 0.0, 1.0))
    assert img[60, 80, 3] == 1.0 and img[60, 80, 0] > img[60, 80, 2]
    np.testing.assert_array_equal(img[0, 0], [0, 0, 1, 0])
    if _opencl.available():
        np.testing.assert_allclose(render_strands(empty, cam, head=head, backend="opencl",
                                                  background=(0.0, 0.0, 1.0)), img, atol=1e-6)


# --------------------------------------------------------------------------- visiting order


def test_visit_order_is_whole_strands_grouped_by_root():
    groom = falling_groom(300, 12)
    offsets = np.concatenate([[0], np.cumsum(groom.counts)])
    visit = S.visit_order(groom.points, offsets)
    assert sorted(visit.tolist()) == list(range(len(groom.points)))  # a permutation
    # whole strands, root first, each in its own order
    starts = np.flatnonzero(np.isin(visit, offsets[:-1]))
    for a, b in zip(starts, np.r_[starts[1:], len(visit)]):
        run = visit[a:b]
        assert np.array_equal(run, np.arange(run[0], run[0] + len(run)))
    # consecutive strands grow close together (the groom lists them in random order)
    roots = groom.points[visit[starts]]
    listed = groom.points[offsets[:-1]]
    step = np.linalg.norm(np.diff(roots, axis=0), axis=1).mean()
    assert step < 0.5 * np.linalg.norm(np.diff(listed, axis=0), axis=1).mean()


@needs_opencl
def test_visiting_order_does_not_change_the_image():
    from hairgraph.nodes.render import _strands_cl as C

    groom, head = falling_groom(), sphere()
    cam = camera()
    sc = S._scene(groom, cam, head, dict(S_DEFAULTS))
    depth = np.full((cam.height, cam.width), np.inf, np.float32)
    assert sc.visit is not None and not np.array_equal(sc.visit, np.arange(len(sc.P)))
    grouped = C.render_opencl(sc, depth, direction=True)
    sc.visit = None  # the vertices in their stored order
    stored = C.render_opencl(sc, depth, direction=True)
    for a, b in zip(grouped, stored):
        np.testing.assert_array_equal(a, b)
    assert (grouped[0][:, 3] < 0.9).sum() > 1000  # the hair covers a good part of the image
