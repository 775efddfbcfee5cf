"""Thinning: the vectorised Hilditch equals the sequential algorithm, and gives one-pixel-wide
8-connected skeletons that keep every component (property tests)."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hairgraph.nodes.image import thin
from hairgraph.nodes.image._extract import neighbour_count
from hairgraph.nodes.image._thin import connectivity_number, hilditch, hilditch_reference, thin_opencv
from hairgraph.nodes.types import Image


@st.composite
def noise_images(draw):
    h = draw(st.integers(3, 24))
    w = draw(st.integers(3, 24))
    seed = draw(st.integers(0, 2**31 - 1))
    density = draw(st.floats(0.2, 0.9))
    return np.random.default_rng(seed).random((h, w)) < density


@st.composite
def stroke_images(draw):
    """Thick random polylines (hair-like strokes, 1 to 6 px wide), possibly crossing."""
    h = draw(st.integers(16, 64))
    w = draw(st.integers(16, 64))
    img = np.zeros((h, w), np.uint8)
    for _ in range(draw(st.integers(1, 4))):
        n = draw(st.integers(2, 5))
        pts = np.array([[draw(st.integers(2, w - 3)), draw(st.integers(2, h - 3))] for _ in range(n)], np.int32)
        cv2.polylines(img, [pts], False, 1, draw(st.integers(1, 6)))
    return img > 0


def components(b):
    n, _ = cv2.connectedComponents(b.astype(np.uint8), connectivity=8)
    return n - 1


def holes(b):
    """Number of 4-connected background regions enclosed by the foreground."""
    n, _ = cv2.connectedComponents(np.pad(~b, 1, constant_values=True).astype(np.uint8), connectivity=4)
    return n - 2  # minus the label 0 and the outer background


@settings(max_examples=150, deadline=None)
@given(noise_images())
def test_vectorised_hilditch_equals_sequential_scan(b):
    assert np.array_equal(hilditch(b), hilditch_reference(b))


@settings(max_examples=60, deadline=None)
@given(stroke_images())
def test_vectorised_hilditch_equals_sequential_scan_on_strokes(b):
    assert np.array_equal(hilditch(b), hilditch_reference(b))


@settings(max_examples=120, deadline=None)
@given(stroke_images())
def test_skeleton_is_thin_and_keeps_topology(b):
    s = hilditch(b)
    assert not (s & ~b).any(), "skeleton leaves the input"
    # one pixel wide: a fully set 2 x 2 block only where four diagonal arms meet (each of
    # its pixels carries an arm, so none can go), never inside a line
    nc = neighbour_count(s)
    blocks = s[:-1, :-1] & s[1:, :-1] & s[:-1, 1:] & s[1:, 1:]
    for r, c in zip(*np.nonzero(blocks)):
        assert nc[r:r + 2, c:c + 2].min() >= 4
    # lines are not broken and no component vanishes; loops are kept
    assert components(s) == components(b)
    assert holes(s) == holes(b)


@settings(max_examples=80, deadline=None)
@given(stroke_images())
def test_skeleton_has_no_deletable_pixel_left(b):
    """At convergence no pixel is a simple border point with two or more neighbours that
    Hilditch could still remove: each such pixel has connectivity number != 1."""
    s = hilditch(b)
    p = np.pad(s, 1)
    offs = ((0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1))
    for r, c in zip(*np.nonzero(s)):
        code = sum(int(p[r + 1 + dr, c + 1 + dc]) << k for k, (dr, dc) in enumerate(offs))
        if bin(code).count("1") >= 2 and (code & 0b01010101) != 0b01010101:
            assert connectivity_number(code) != 1


def test_thick_straight_line_thins_to_one_unbroken_pixel_line():
    b = np.zeros((40, 120), bool)
    cv2.line(b.view(np.uint8), (10, 12), (110, 28), 1, 5)
    s = hilditch(b)
    assert components(s) == 1
    cols = s.sum(axis=0)
    assert cols[20:100].max() == 1 and cols[20:100].min() == 1
    assert neighbour_count(s)[s].max() <= 2


@pytest.mark.parametrize("method", ["zhang_suen", "guo_hall"])
def test_opencv_thinning_with_one_pixel_cleanup(method):
    b = np.zeros((60, 80), np.uint8)
    cv2.ellipse(b, (40, 30), (30, 18), 15, 0, 300, 1, 4)
    b = b > 0
    raw = thin_opencv(b, method)
    out = thin(Image(b[..., None].astype(np.float32)), method=method).skeleton.pixels[..., 0] > 0
    assert not (out & ~raw).any()
    assert components(out) == components(b) == 1
    # the open arc becomes a simple path: two ends, every other pixel two neighbours
    nc = neighbour_count(out)[out]
    assert nc.max() <= 2 and (nc == 1).sum() == 2


def test_thin_node_output_and_debug():
    b = np.zeros((20, 30, 1), np.float32)
    b[5:10, 3:27] = 1
    out = thin(Image(b, "linear", "x.png"))
    sk = out.skeleton.pixels
    assert sk.shape == b.shape and set(np.unique(sk)) <= {0.0, 1.0}
    assert out.debug.names == ("thin/x.png",)
    png = cv2.imdecode(np.frombuffer(out.debug.blobs[0], np.uint8), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(png > 0, sk[..., 0] > 0)
