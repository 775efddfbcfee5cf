"""render_strands with per-point colour, and the depth maps of depth_maps / depth_behind."""

import dataclasses

import numpy as np
import pytest

from hairgraph.nodes import _opencl
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.render import _strands as S
from hairgraph.nodes.render import depth_behind, depth_maps, render_strands

from meshes import falling_groom, strands_of, uv_sphere

needs_opencl = pytest.mark.skipif(not _opencl.available(), reason="no OpenCL device")

FLAT = dict(lights=((0.0, -1.0, 0.0, 0.0),), ambient=1.0, shadow_density=0.0, color_variation=0.0,
            background=(0.0, 0.0, 0.0), tip_width=1.0, width_mm=2.0, opacity=1.0, specular=(0.0, 0.0))


def camera(width=160, height=120):
    return look_at((0.0, 0.0, 300.0), (0, 0, 0), (0, 1, 0), focal_px=250.0, width=width, height=height)


def test_point_colours_show_root_to_tip():
    # one horizontal strand, red at the root (left) and blue at the tip: flat lighting shows
    # the albedo, so the image runs red to blue along it
    s = strands_of([np.linspace([-40.0, 0, 0], [40.0, 0, 0], 41)])
    pc = np.zeros((41, 3), np.float32)
    pc[:, 0] = np.linspace(1.0, 0.0, 41)
    pc[:, 2] = np.linspace(0.0, 1.0, 41)
    img = render_strands(s.with_point_colors(pc), camera(), backend="numpy", **FLAT)
    row = img[60]
    left, right = row[54], row[106]
    assert left[0] > 0.4 and right[2] > 0.4 and left[0] > 3 * left[2] and right[2] > 3 * right[0]
    # per-strand colour (the mean) renders one colour: the same strand without point colours
    flat = render_strands(dataclasses.replace(s, colors=np.array([[0.5, 0.0, 0.5]], np.float32)), camera(),
                          backend="numpy", **FLAT)
    assert flat[60, 54, 0] > 0.3 and abs(flat[60, 54, 0] - flat[60, 106, 0]) < 1e-3


def test_uniform_point_colours_render_as_the_strand_colour():
    groom = falling_groom(60, 12)
    col = np.random.default_rng(0).uniform(0.1, 0.6, (len(groom), 3)).astype(np.float32)
    per_strand = dataclasses.replace(groom, colors=col)
    per_point = per_strand.with_point_colors(np.repeat(col, groom.counts, axis=0))
    head = uv_sphere(40.0, rings=16, segments=32)
    a = render_strands(per_strand, camera(), head=head, backend="numpy")
    b = render_strands(per_point, camera(), head=head, backend="numpy")
    np.testing.assert_allclose(b, a, atol=1e-6)


@needs_opencl
def test_opencl_point_colours_equal_numpy():
    from hairgraph.nodes.render import _strands_cl as C

    groom = falling_groom(120, 16)
    rng = np.random.default_rng(1)
    groom = groom.with_point_colors(rng.uniform(0.05, 0.8, (len(groom.points), 3)))
    head = uv_sphere(40.0, rings=16, segments=32)
    params = dict(hair_color=(0.2, 0.11, 0.055), color_variation=0.25, lights=S.DEFAULT_LIGHTS,
                  light_space="camera", ambient=0.06, width_mm=0.3, tip_width=0.5, opacity=0.9,
                  specular=(0.22, 0.3), exponents=(180.0, 40.0), shifts=(-0.1, 0.12), shadow_density=0.3,
                  shadow_cell=1.0, skin_color=(0.55, 0.36, 0.28), background=(0.18, 0.18, 0.18), seed=0)
    sc = S._scene(groom, camera(), head, params)
    assert sc.vertex_albedo is not None
    first = S._dilate_first(sc, S._splat_first_numpy(sc))
    cum = S._deep_cumulative(S._splat_opacity_numpy(sc, first))
    _, color_n = S._shade_numpy(sc, first, cum)
    _, _, _, color_c = C.stages_opencl(sc, first, cum)
    np.testing.assert_allclose(color_c, color_n, rtol=1e-4, atol=1e-5)
    # the per-point albedo reaches the shading: neighbouring vertices of a strand differ in hue
    ratio = color_n[:-1, 0] / np.maximum(color_n[:-1, 2], 1e-6)
    assert np.ptp(ratio[:16]) > 0.5
    a = render_strands(groom, camera(), head=head, backend="numpy")
    b = render_strands(groom, camera(), head=head, backend="opencl")
    np.testing.assert_allclose(b, a, atol=2e-4)


def test_depth_maps_find_the_first_hair_and_the_head():
    # a sheet of hair points at z = 20 in front of a sphere of radius 10 at the origin, and
    # a point behind the sphere: seen from +z the sheet is first, the far point is behind both
    xs = np.arange(-15.0, 15.01, 0.5)
    sheet = np.array([[x, y, 20.0] for x in xs for y in (-5.0, 0.0, 5.0)], np.float32)
    head = uv_sphere(10.0, rings=24, segments=48)
    maps = depth_maps(sheet, np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]), head=head, cell=1.0, stride=1)
    probe = np.array([[0.0, 0.0, 20.0], [0.0, 0.0, 18.0], [0.0, 0.0, -15.0]], np.float32)
    hair, behind_head = depth_behind(maps, probe)
    np.testing.assert_allclose(hair[0], [0.0, 2.0, 35.0], atol=1e-3)
    # behind the head from +z: the far point (sphere front at z = 10), not the sheet's
    assert behind_head[0, 2] > 20 and behind_head[0, 0] < 0
    # from -z the far point is in front of everything
    assert hair[1, 2] < 0 and behind_head[1, 2] < 0 and behind_head[1, 0] > 0


def test_light_transmittance_through_a_sheet_of_hair():
    from hairgraph.nodes.render import light_transmittance

    # 81 parallel strands 0.5 mm apart at z = 0, lit from +z (world): what lies in front of
    # the sheet sees the light, what lies 3 mm behind it is in its shadow; counting every
    # second strand twice as wide gives about the same shadow
    ys = np.arange(-20.0, 20.01, 0.5)
    sheet = strands_of([np.linspace([-20.0, y, 0.0], [20.0, y, 0.0], 41) for y in ys])
    probe = np.array([[0.0, 0.0, 5.0], [5.0, 3.0, 5.0], [0.0, 0.0, -3.0], [5.0, 3.0, -3.0]], np.float32)
    kw = dict(lights=((0.0, 0.0, 1.0, 1.0),), light_space="world", shadow_density=1.0, width_mm=0.3)
    t = light_transmittance(sheet, camera(), probe, **kw)
    assert t.shape == (1, 4)
    # behind it: exp(-density x coverage), the coverage the hair's area over the sheet's
    # (0.3 mm tapering to half over 0.5 mm spacing: 0.45)
    assert np.all(t[0, :2] > 0.99)
    np.testing.assert_allclose(t[0, 2:], np.exp(-0.45), atol=0.03)
    # counted from every second strand, twice as wide: lumpier per point, the same on average
    rng = np.random.default_rng(0)
    behind = np.c_[rng.uniform(-15, 15, (400, 2)), np.full(400, -3.0)].astype(np.float32)
    full = light_transmittance(sheet, camera(), behind, **kw)[0]
    half = light_transmittance(sheet, camera(), behind, every=2, **kw)[0]
    assert abs(full.mean() - np.exp(-0.45)) < 0.05
    assert abs(half.mean() - full.mean()) < 0.06
