"""eval.colour_metrics: Delta E 2000 between strand colours at matched points."""

import numpy as np
import pytest
from skimage.color import deltaE_ciede2000, rgb2lab

from hairgraph.nodes.eval import colour_metrics, linear_to_lab
from hairgraph.nodes.types import Strands


def two(points, colors=None, point_colors=None):
    pts = np.asarray(points, np.float32)
    s = Strands(pts, np.array([len(pts)], np.int32), np.zeros(1, np.int32), np.zeros(1, np.int32), colors=colors)
    return s.with_point_colors(point_colors) if point_colors is not None else s


def test_lab_of_linear_colours_goes_through_srgb():
    # linear 0.2140 is sRGB 0.5: Lab of the linear value must be rgb2lab of the sRGB one
    lab = linear_to_lab(np.array([[0.2140, 0.2140, 0.2140]]))
    np.testing.assert_allclose(lab, rgb2lab(np.array([[[0.5, 0.5, 0.5]]]))[0], atol=0.05)


def test_matched_points_and_visible_subset():
    pts = [[0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0]]
    truth = two(pts, point_colors=np.array([[0.1, 0.05, 0.02]] * 2 + [[0.5, 0.3, 0.1]] * 2))
    # the prediction: 1 mm off, right colour at the first two points, the dark one at the others
    pred = two(np.asarray(pts) + [1.0, 0, 0], point_colors=np.array([[0.1, 0.05, 0.02]] * 4))
    m = colour_metrics(pred, truth, radius=3.0, visible=np.array([True, True, False, False]))
    expect = deltaE_ciede2000(linear_to_lab(np.array([0.1, 0.05, 0.02])), linear_to_lab(np.array([0.5, 0.3, 0.1])))
    assert m["all"]["matched"] == 4
    assert m["all"]["mean_delta_e"] == pytest.approx(expect / 2, rel=1e-6)
    assert m["visible"]["mean_delta_e"] == pytest.approx(0.0, abs=1e-9)
    # nothing within 0.5 mm: nothing scored
    far = colour_metrics(pred, truth, radius=0.5)
    assert far["all"]["matched"] == 0 and far["all"]["mean_delta_e"] is None


def test_per_strand_colours_count_at_every_point():
    pts = [[0, 0, 0], [0, 1, 0]]
    a = two(pts, colors=np.array([[0.2, 0.1, 0.05]], np.float32))
    b = two(pts, point_colors=np.array([[0.2, 0.1, 0.05], [0.2, 0.1, 0.05]]))
    assert colour_metrics(a, b)["all"]["mean_delta_e"] == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError):
        colour_metrics(two(pts), b)


def test_photo_metrics_groom_resamples_point_colours():
    # eval.photos renders a finely sampled groom resampled: its root-to-tip colour with it
    from hairgraph.nodes.eval import PhotoSettings
    from hairgraph.nodes.eval._photos import prepare_strands

    pts = np.c_[np.zeros(101), -0.1 * np.arange(101), np.zeros(101)]
    t = np.linspace(0.0, 1.0, 101)
    s = two(pts, point_colors=np.c_[t, 1 - t, 0.5 + 0 * t])
    out = prepare_strands(s, PhotoSettings())
    assert len(out.points) < len(s.points)
    assert out.point_colors.shape == (len(out.points), 3)
    np.testing.assert_allclose(out.point_colors[[0, -1]], [[0, 1, 0.5], [1, 0, 0.5]], atol=1e-6)
