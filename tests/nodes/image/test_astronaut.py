"""A real photograph: scikit-image's astronaut portrait, with a hand-drawn hair mask. Strokes
and orientations must be dense in the hair and agree with each other; the plain wall beside
the head (no hair) gives no strokes at the hair's threshold and an incoherent field."""

import json

import cv2
import numpy as np
import pytest

from hairgraph.nodes.image import gabor_orientation, orientation_samples, polyline_tangents, strokes
from hairgraph.nodes.types import Camera, Capture, Image, View

# hair of skimage.data.astronaut() (512 x 512), (u, v) pixels, traced by hand
HAIR = np.array([(196, 24), (215, 16), (240, 15), (262, 21), (281, 34), (293, 50), (300, 66), (301, 86), (298, 102),
                 (291, 118), (283, 130), (276, 130), (274, 112), (271, 96), (266, 84), (255, 78), (238, 74),
                 (220, 76), (204, 80), (192, 86), (187, 98), (186, 112), (183, 124), (176, 124), (165, 114),
                 (157, 100), (153, 82), (156, 64), (165, 48), (180, 34)], np.int32)
# plain wall right of the head (no hair)
WALL = np.array([(308, 40), (365, 40), (365, 140), (308, 140)], np.int32)
# the parting: the hair sweeps from the upper left of the head to the right and down
PARTING = np.array([[200.0, 42.0], [228.0, 22.0]])


def polygon_mask(poly, shape=(512, 512)):
    m = np.zeros(shape, np.uint8)
    cv2.fillPoly(m, [poly], 1)
    return m > 0


@pytest.fixture(scope="module")
def astronaut():
    skimage_data = pytest.importorskip("skimage.data")
    rgb = skimage_data.astronaut().astype(np.float32) / 255.0
    h, w = rgb.shape[:2]
    cam = Camera(np.array([[600.0, 0, w / 2], [0, 600.0, h / 2], [0, 0, 1]]), np.zeros(0), np.eye(3),
                 np.array([0, 0, 600.0]), w, h)

    def capture(mask):
        view = View("front", Image(rgb, "sRGB", "astronaut.png"), cam, mask)
        return Capture((view,), None, None, None, np.zeros((0, 3)), "front", PARTING)

    return capture


def local_coherence(angles, confidence, mask, size=9):
    """Median over the mask of |sum c exp(2 i theta)| / sum c in size x size windows (1 =
    every orientation alike, 0 = isotropic)."""
    z = confidence * np.exp(2j * angles)
    num = np.hypot(cv2.blur(z.real, (size, size)), cv2.blur(z.imag, (size, size)))
    den = cv2.blur(confidence, (size, size))
    inner = cv2.erode(mask.astype(np.uint8), np.ones((size, size), np.uint8)) > 0
    return float(np.median((num / np.maximum(den, 1e-12))[inner]))


def test_hair_strokes_are_dense_and_coherent(astronaut):
    hair = polygon_mask(HAIR)
    wall = polygon_mask(WALL)
    cap = astronaut(hair)
    st, files = strokes(cap, debug=False)
    density = st.counts.sum() / hair.sum()
    # the wall, binarised at the threshold the hair's P-tile chose (P-tile alone adapts to any
    # region and would find its faintest texture)
    t = json.loads(dict(files.items())["seed/front/stats.json"])["threshold"]
    wall_st = strokes(astronaut(wall), threshold=t, debug=False).strokes
    wall_density = wall_st.counts.sum() / wall.sum()

    om = gabor_orientation(cap, debug=False).orientation
    ang, conf = om.angles[0], om.confidence[0]
    t = polyline_tangents(st.points, st.counts)
    u, v = st.points[:, 0].astype(int), st.points[:, 1].astype(int)
    d = np.abs(np.mod(np.arctan2(t[:, 1], t[:, 0]) - ang[v, u], np.pi))
    agree = np.mean(np.minimum(d, np.pi - d) < np.radians(20))
    coherence = local_coherence(ang, conf, hair)
    wall_om = gabor_orientation(astronaut(wall), debug=False).orientation
    wall_coherence = local_coherence(wall_om.angles[0], wall_om.confidence[0], wall)
    samples = orientation_samples(om, cap, debug=False).samples
    coverage = len(samples.counts) * 16 / hair.sum()  # a sample per 4 x 4 px
    print(f"\nastronaut hair: {hair.sum()} px, stroke density {density:.4f} (wall {wall_density:.4f}), "
          f"{len(st.counts)} strokes; stroke/Gabor agreement within 20 deg {agree:.3f}; "
          f"Gabor local coherence {coherence:.3f} (wall {wall_coherence:.3f}); sample coverage {coverage:.3f}")
    # measured: density 0.052 (wall 0.000), agreement 0.79, coherence 0.85 (wall 0.47), coverage 0.63
    assert density > 0.035
    assert wall_density < density / 4
    assert agree > 0.65
    assert coherence > 0.75 and coherence > wall_coherence + 0.2
    assert coverage > 0.5
    # the hair on the crown runs away from the parting: mostly rightward right of it
    mid = 0.5 * (samples.points[0::2] + samples.points[1::2])
    dirs = samples.points[1::2] - samples.points[0::2]
    crown = (mid[:, 0] > 235) & (mid[:, 1] < 50)
    assert crown.sum() > 20 and np.mean(dirs[crown, 0] > 0) > 0.8
