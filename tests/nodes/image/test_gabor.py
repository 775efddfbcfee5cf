"""Gabor orientation maps and orientation samples on pictures of known orientation."""

import json

import cv2
import numpy as np
import pytest

from hairgraph.nodes.image import gabor_orientation, orientation_samples
from hairgraph.nodes.image._gabor import _bank, gabor_kernels, gabor_orientation_map
from hairgraph.nodes.types import OrientationMap

PICTURES = {
    "lines-0": lambda s: s.parallel_lines(angle=0.0),
    "lines-20": lambda s: s.parallel_lines(angle=0.35),
    "lines-90": lambda s: s.parallel_lines(angle=np.pi / 2),
    "lines-132": lambda s: s.parallel_lines(angle=2.3),
    "arcs": lambda s: s.arcs(),
    "crossings-a": lambda s: s.crossings(),
    "crossings-b": lambda s: s.crossings(a1=0.0, a2=1.2),
}


@pytest.mark.parametrize("name", list(PICTURES))
def test_gabor_path_orientation(synth, name):
    gray, families = PICTURES[name](synth)
    cap = synth.single_view_capture(gray, parting=[[0.0, 0.0], [1.0, 0.0]])
    om = gabor_orientation(cap, orientations=32, mask_margin=0, debug=False).orientation
    a = om.angles[0]
    # the dense map on the hair pixels
    near = np.minimum.reduce([d for d, _ in families]) <= 1.5
    v, u = np.nonzero(near)
    err = synth.orientation_error(u, v, a[v, u], families)
    assert np.mean(err < np.radians(10)) >= 0.95
    # the samples fed to the 3D flow
    s = orientation_samples(om, cap, debug=False).samples
    assert s.oriented and np.all(s.counts == 2) and len(s.counts) > 1000
    mid = 0.5 * (s.points[0::2] + s.points[1::2])
    d = s.points[1::2] - s.points[0::2]
    err = synth.orientation_error(mid[:, 0], mid[:, 1], np.arctan2(d[:, 1], d[:, 0]), families, reach=np.inf)
    assert np.mean(err < np.radians(10)) >= 0.95


def test_full_bank_default_and_refinement(synth):
    gray, families = synth.arcs(shape=(120, 120), center=(20.0, 30.0))
    near = families[0][0] <= 1.5
    v, u = np.nonzero(near)
    for kw in ({}, {"iterations": 2}):
        a, c = gabor_orientation_map(gray, **kw)  # 180 orientations
        err = synth.orientation_error(u, v, a[v, u], families)
        assert np.mean(err < np.radians(10)) >= 0.95, kw


def test_packed_argmax_equals_plain_argmax():
    rng = np.random.default_rng(2)
    img = cv2.GaussianBlur(rng.random((40, 50)).astype(np.float32), (0, 0), 1.0)
    kernels, hair = gabor_kernels(12, 2.0, 4.0, 0.5)
    a, c = _bank(img, kernels, hair, False)
    r = np.stack([np.abs(cv2.filter2D(img, cv2.CV_32F, k, borderType=cv2.BORDER_REFLECT)) for k in kernels])
    top = np.sort(r, axis=0)
    clear = (top[-1] - top[-2]) > 1e-3 * top[-1]  # ties below the packed precision aside
    assert np.array_equal(a[clear], hair[np.argmax(r, axis=0)][clear])
    assert np.allclose(c, r.std(axis=0), rtol=1e-3, atol=1e-6)
    for k in kernels:
        assert abs(float(k.sum())) < 1e-4


def test_confidence_is_high_on_hair_and_low_on_noise(synth):
    lines, _ = synth.parallel_lines(shape=(80, 80), angle=0.8)
    rng = np.random.default_rng(5)
    noise = (0.5 + rng.normal(0, 0.02, (80, 80))).astype(np.float32)
    _, c_hair = gabor_orientation_map(lines, orientations=16)
    _, c_noise = gabor_orientation_map(noise, orientations=16)
    assert np.median(c_hair) > 5 * np.median(c_noise)


def test_mask_crop_and_debug(synth):
    gray, _ = synth.parallel_lines(shape=(90, 110), angle=1.1)
    mask = np.zeros((90, 110), bool)
    mask[20:70, 30:80] = True
    cap = synth.single_view_capture(gray, mask, name="side")
    out = gabor_orientation(cap, orientations=16, mask_margin=0)
    a, c = out.orientation.angles[0], out.orientation.confidence[0]
    assert out.orientation.views == ("side",)
    assert not c[~mask].any() and not a[~mask].any() and (c[mask] > 0).mean() > 0.9
    assert a.min() >= 0 and a.max() < np.pi
    # cropping to the mask gives the same values as filtering the whole picture
    a_full, c_full = gabor_orientation_map(gray, orientations=16)
    assert np.allclose(c[mask], c_full[mask], rtol=1e-3, atol=1e-5)
    assert set(out.debug.names) == {"gabor/side/orientation.jpg", "gabor/side/confidence.png", "gabor/side/stats.json"}
    blobs = dict(out.debug.items())
    assert json.loads(blobs["gabor/side/stats.json"])["mask_pixels"] == int(mask.sum())
    jpg = cv2.imdecode(np.frombuffer(blobs["gabor/side/orientation.jpg"], np.uint8), cv2.IMREAD_COLOR)
    far = ~cv2.dilate(mask.astype(np.uint8), np.ones((17, 17), np.uint8)).astype(bool)
    assert jpg.shape == (90, 110, 3) and jpg[far].mean() < 2 and jpg[mask].mean() > 40


def test_samples_run_away_from_the_parting(synth):
    """Radial hair around a point parting: every sample points away from it."""
    h = w = 120
    cx, cy = 60.0, 60.0
    yy, xx = np.mgrid[0:h, 0:w]
    ang = np.mod(np.arctan2(yy - cy, xx - cx), np.pi).astype(np.float32)
    conf = np.ones((h, w), np.float32)
    conf[np.hypot(xx - cx, yy - cy) < 8] = 0
    cap = synth.single_view_capture(np.zeros((h, w), np.float32), name="top", parting=[[cx - 1, cy], [cx + 1, cy]])
    om = OrientationMap(("top",), (ang,), (conf,))
    out = orientation_samples(om, cap, spacing=3, length=3.0)
    s = out.samples
    a, b = s.points[0::2], s.points[1::2]
    radial = 0.5 * (a + b) - np.array([cx, cy])
    assert np.mean(((b - a) * radial).sum(axis=1) > 0) >= 0.99
    assert s.weights.min() >= 0 and s.weights.max() <= 1
    assert out.debug.names == ("samples/top.jpg",)
    # fewer samples with a higher confidence floor, none above every confidence
    conf2 = conf * np.linspace(0, 1, w, dtype=np.float32)[None, :]
    few = orientation_samples(OrientationMap(("top",), (ang,), (conf2,)), cap, min_confidence=0.5, debug=False)
    assert 0 < len(few.samples.counts) < len(s.counts)
