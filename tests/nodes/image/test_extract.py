"""The step nodes of §4.1: one-sided Prewitt edges, P-tile, crossings, small regions and
stroke tracing."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hairgraph import NodeError
from hairgraph.nodes.image import (extract_strokes, polyline_tangents, prewitt_edges, ptile_threshold,
                                   remove_crossings, remove_small_regions, split_at_turns)
from hairgraph.nodes.image._extract import neighbour_count, ptile_level, trace_strokes
from hairgraph.nodes.image._thin import hilditch
from hairgraph.nodes.types import Image


def img1(a, source=""):
    return Image(np.asarray(a, np.float32)[..., None], "linear", source)


def test_prewitt_matches_eq1_and_keeps_one_side_of_a_hair():
    g = np.zeros((20, 20), np.float32)
    g[:, 10] = 1.0  # a bright vertical hair, one pixel wide
    e = prewitt_edges(img1(g), tolerance=0.1).edges.pixels[..., 0]
    plain = prewitt_edges(img1(g), one_sided=False).edges.pixels[..., 0]
    # eq (1)-(2): f_x = +3 left of the hair (brighter to the right), -3 right of it
    assert plain[5, 9] == pytest.approx(3.0) and plain[5, 11] == pytest.approx(3.0)
    assert e[5, 9] == pytest.approx(3.0)  # f_x > 0, f_y ~ 0: kept
    assert e[5, 11] == 0.0  # f_x < 0: dropped
    # a horizontal hair: f_x ~ 0, kept where f_y < 0 (brighter above), i.e. below the hair
    h = g.T.copy()
    eh = prewitt_edges(img1(h)).edges.pixels[..., 0]
    assert eh[11, 5] == pytest.approx(3.0) and eh[9, 5] == 0.0


@settings(max_examples=40, deadline=None)
@given(st.floats(0, 2 * np.pi), st.floats(0.0, 0.3))
def test_one_sided_selection_keeps_exactly_one_of_two_opposite_gradients(angle, tol):
    from hairgraph.nodes.image._extract import one_sided_magnitude

    fx = np.array([np.cos(angle), -np.cos(angle)], np.float32)
    fy = np.array([np.sin(angle), -np.sin(angle)], np.float32)
    kept = one_sided_magnitude(fx, fy, tol) > 0
    assert kept.sum() == 1


def test_prewitt_mask_and_margin():
    rng = np.random.default_rng(1)
    g = rng.random((30, 30)).astype(np.float32)
    m = np.zeros((30, 30), np.float32)
    m[5:25, 5:25] = 1
    e = prewitt_edges(img1(g), img1(m), mask_margin=2).edges.pixels[..., 0]
    assert not e[:7].any() and not e[23:].any() and e[7:23, 7:23].any()
    with pytest.raises(NodeError):
        prewitt_edges(img1(g), img1(np.ones((10, 10))))


def test_ptile_fraction_and_fixed_threshold():
    e = np.zeros((10, 20), np.float32)
    e[:, :10] = np.arange(1, 101, dtype=np.float32).reshape(10, 10) / 100  # 100 non-zero values
    for p in (0.05, 0.3, 0.77):
        b = ptile_threshold(img1(e), fraction=p).binary.pixels
        assert b.sum() == np.ceil(p * 100)  # eq (4): P of the R non-zero pixels
    b = ptile_threshold(img1(e), threshold=0.905).binary.pixels
    assert b.sum() == 10
    assert ptile_level(np.zeros(4), 0.5) == np.inf
    out = ptile_threshold(img1(e, "front.png"), fraction=0.3)
    assert set(out.debug.names) == {"threshold/front.png", "threshold/front.json"}


def shapes():
    """Thin junction shapes and the number of arms each must fall into."""
    out = []
    plus = np.zeros((21, 21), bool)
    plus[10, 2:19] = True
    plus[2:19, 10] = True
    out.append((plus, 4))
    x = np.zeros((21, 21), bool)
    for i in range(3, 18):
        x[i, i] = x[i, 20 - i] = True
    out.append((x, 4))
    t = np.zeros((21, 21), bool)
    t[4, 2:19] = True
    t[4:19, 10] = True
    out.append((t, 3))
    y = np.zeros((25, 25), np.uint8)
    cv2.line(y, (12, 12), (12, 23), 1)
    cv2.line(y, (12, 12), (2, 2), 1)
    cv2.line(y, (12, 12), (22, 3), 1)
    out.append((y > 0, 3))
    return out


@pytest.mark.parametrize("shape,arms", shapes())
def test_remove_crossings_splits_every_junction(shape, arms):
    sk = hilditch(shape)
    out = remove_crossings(img1(sk)).binary.pixels[..., 0] > 0
    assert neighbour_count(out)[out].max() <= 2
    n, _ = cv2.connectedComponents(out.astype(np.uint8), connectivity=8)
    assert n - 1 == arms


@st.composite
def skeletons(draw):
    h, w = draw(st.integers(20, 60)), draw(st.integers(20, 60))
    img = np.zeros((h, w), np.uint8)
    for _ in range(draw(st.integers(1, 6))):
        pts = np.array([[draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1))] for _ in range(3)], np.int32)
        cv2.polylines(img, [pts], False, 1, draw(st.integers(1, 4)))
    return hilditch(img > 0)


@settings(max_examples=80, deadline=None)
@given(skeletons())
def test_crossing_removal_leaves_only_paths_and_tracing_orders_them(sk):
    split = remove_crossings(img1(sk)).binary.pixels[..., 0] > 0
    nc = neighbour_count(split)
    assert nc[split].max(initial=0) <= 2
    # every junction pixel (3+ neighbours) of the skeleton is gone, nothing else is
    assert np.array_equal(split, sk & (neighbour_count(sk) <= 2))
    pts, counts = trace_strokes(split)
    assert counts.sum() == split.sum()
    off = np.r_[0, np.cumsum(counts)]
    covered = np.zeros_like(split)
    covered[pts[:, 1].astype(int), pts[:, 0].astype(int)] = True
    assert np.array_equal(covered, split)
    for i in range(len(counts)):
        s = pts[off[i]:off[i + 1]]
        if len(s) > 1:
            assert np.abs(np.diff(s, axis=0)).max() <= 1  # consecutive points are 8-neighbours


def test_remove_small_regions_theta():
    b = np.zeros((10, 30), np.float32)
    b[1, 0:5] = 1  # 5 pixels: removed with theta = 5
    b[3, 0:6] = 1  # 6 pixels: kept
    b[6, 10:28] = 1
    out = remove_small_regions(img1(b), theta=5).binary.pixels[..., 0]
    assert out[1].sum() == 0 and out[3].sum() == 6 and out[6].sum() == 18
    assert remove_small_regions(img1(b), theta=0).binary.pixels.sum() == b.sum()


def test_extract_strokes_orders_paths_and_loops():
    b = np.zeros((30, 40), np.uint8)
    cv2.circle(b, (28, 15), 8, 1, 1)
    b[3, 2:20] = 1
    b = hilditch(b > 0)
    photo = Image(np.full((30, 40, 3), 0.5, np.float32))
    out = extract_strokes(img1(b), photo, view="top")
    s = out.strokes
    assert s.views == ("top",) and not s.oriented and len(s.counts) == 2
    line = s.stroke(0)
    assert line[0].tolist() == [2.0, 3.0] and line[-1].tolist() == [19.0, 3.0]
    loop = s.stroke(1)
    assert np.abs(np.diff(loop, axis=0)).max() <= 1
    assert np.abs(loop[0] - loop[-1]).max() <= 1  # opened loop: its ends are neighbours
    assert out.debug.names == ("strokes/top.jpg",)
    jpg = cv2.imdecode(np.frombuffer(out.debug.blobs[0], np.uint8), cv2.IMREAD_COLOR)
    assert jpg.shape == (30, 40, 3)


def test_split_at_turns_cuts_corners_only():
    # an L: 20 px right then 20 px down
    pts = np.array([[i, 0] for i in range(20)] + [[19, j] for j in range(1, 20)], np.float32)
    p, c = split_at_turns(pts, np.array([len(pts)]), 60.0, min_pixels=3)
    assert len(c) == 2 and c.sum() < len(pts)
    p, c = split_at_turns(pts, np.array([len(pts)]), 180.0)
    assert c.tolist() == [len(pts)]
    # a gentle arc is not split
    t = np.linspace(0, 1.5, 60)
    arc = np.stack([40 * np.cos(t), 40 * np.sin(t)], axis=1).astype(np.float32)
    assert split_at_turns(arc, np.array([60]), 60.0)[1].tolist() == [60]


def test_polyline_tangents_of_a_digital_line():
    # a digital line at atan(1/3): one-pixel steps must average out
    pts = np.array([[i, np.floor(i / 3)] for i in range(40)], np.float32)
    t = polyline_tangents(pts, np.array([40]))
    ang = np.degrees(np.arctan2(t[:, 1], t[:, 0]))
    assert np.abs(ang[5:-5] - np.degrees(np.arctan(1 / 3))).max() < 6.0


def test_linear_images_are_encoded_like_photographs():
    from hairgraph.nodes._imageio import linear_to_srgb, srgb_to_linear

    rng = np.random.default_rng(4)
    srgb = rng.random((24, 24)).astype(np.float32)
    a = prewitt_edges(Image(srgb[..., None], "sRGB")).edges.pixels
    b = prewitt_edges(Image(srgb_to_linear(srgb)[..., None], "linear")).edges.pixels
    assert np.allclose(a, b, atol=1e-4)
    assert not np.allclose(linear_to_srgb(srgb), srgb)  # the test would pass trivially otherwise
