"""strands.colour_from_photos: the colour of a synthetic groom with a known pattern, recovered from
its photographs (Delta E 2000 at matched points, issue 15's acceptance), on the true strands and
(slow) on a reconstruction."""

import dataclasses

import numpy as np
import pytest

from hairgraph.nodes.eval import colour_metrics
from hairgraph.nodes.strands import colour_from_photos, recover_colours

# Fewer strands than the paper's 23,000 and smaller photographs, each strand drawn wider so
# that the hair covers the photographs as densely as 23,000 strands of 0.2 mm at 2592 px do.
COUNT, POINTS, WIDTH, HEIGHT, HAIR_WIDTH = 3000, 80, 864, 648, 1.5


@pytest.fixture(scope="module")
def shot():
    from hairgraph.nodes.synthetic import capture, groom, head

    h = head(triangles=12000).head
    g = groom(h, count=COUNT, points=POINTS, length=220.0, waviness=1.5, seed=3, colour_pattern="streaks")
    cap = capture(h, g.strands, g.parting, width=WIDTH, height=HEIGHT, hair_width=HAIR_WIDTH, folder="").capture
    return h, g.strands, cap


@pytest.fixture(scope="module")
def recovered(shot):
    _, truth, cap = shot
    return recover_colours(cap, truth, hair_width=HAIR_WIDTH)


def test_true_strands_colour_within_acceptance(shot, recovered):
    _, truth, _ = shot
    m = colour_metrics(recovered.strands, truth, visible=recovered.seen)
    assert m["all"]["matched_share"] == 1.0  # the same strands: every point matches itself
    # a fair share of the hair is seen (the rest inherits), and the acceptance holds
    assert 0.15 < recovered.seen.mean() < 0.95
    assert m["visible"]["mean_delta_e"] < 6.0, m
    assert m["all"]["mean_delta_e"] < 12.0, m


def test_recovery_beats_the_best_single_colour(shot, recovered):
    # the pattern is recovered, not just its mean: the best single colour (the truth's own
    # mean, which no method knows) is farther from the truth than the recovered colours
    _, truth, _ = shot
    mean = truth.point_colors.mean(axis=0)
    flat = truth.with_point_colors(np.broadcast_to(mean, truth.point_colors.shape))
    m_flat = colour_metrics(flat, truth, visible=recovered.seen)
    m = colour_metrics(recovered.strands, truth, visible=recovered.seen)
    assert m_flat["all"]["mean_delta_e"] > 7.0  # a pattern worth recovering
    # what the photographs show, clearly; the hidden hair (inherited from neighbours) less so
    assert m["visible"]["mean_delta_e"] < 0.75 * m_flat["visible"]["mean_delta_e"], (m, m_flat)
    assert m["all"]["mean_delta_e"] < 0.85 * m_flat["all"]["mean_delta_e"], (m, m_flat)


def test_roots_darker_than_tips_and_streaks_redder(shot, recovered):
    _, truth, _ = shot
    C = recovered.control.shape[1]
    lum = recovered.control @ np.array([0.2126, 0.7152, 0.0722])
    assert np.median(lum[:, 0]) < 0.8 * np.median(lum[:, C - 1])
    # strands of the copper locks (true red over green well above the base's) come out redder
    tc = truth.point_colors.reshape(len(truth), POINTS, 3)[:, -1]
    rc = recovered.control[:, -1]
    red = tc[:, 0] / tc[:, 1] > 2.6
    plain = tc[:, 0] / tc[:, 1] < 2.0
    assert red.sum() > 20 and plain.sum() > 100
    assert np.median(rc[red, 0] / rc[red, 1]) > np.median(rc[plain, 0] / rc[plain, 1]) + 0.3


def test_dividing_the_light_out_matters(shot):
    # "keep" returns the shaded radiance (lit albedo and highlights), farther from the albedo
    _, truth, cap = shot
    kept = recover_colours(cap, truth, lighting="keep", hair_width=HAIR_WIDTH)
    divided = recover_colours(cap, truth, hair_width=HAIR_WIDTH)
    mk = colour_metrics(kept.strands, truth, visible=kept.seen)["visible"]["mean_delta_e"]
    md = colour_metrics(divided.strands, truth, visible=divided.seen)["visible"]["mean_delta_e"]
    assert md < mk


def test_unseen_strands_inherit_from_neighbours(shot):
    # seen from the top alone, the hair hanging at the back is hidden: its strands still get
    # a colour, from the nearest strands (by root) that were seen
    _, truth, cap = shot
    top = dataclasses.replace(cap, views=tuple(v for v in cap.views if v.name == "top"))
    r = recover_colours(top, truth, hair_width=HAIR_WIDTH)
    assert 0.02 < r.seen.mean() < 0.6
    pc = r.strands.point_colors
    assert np.all(np.isfinite(pc)) and np.all(pc >= 0)
    unseen = ~r.control_seen[:, 0]
    seen = r.control_seen[:, 0]
    assert unseen.any() and seen.any()
    # the hidden strands' inherited colours are nearer their true colours than one colour for
    # all of them (the seen strands' mean: what a fallback without neighbours would give)
    from skimage.color import deltaE_ciede2000

    from hairgraph.nodes.eval import linear_to_lab

    C = r.control.shape[1]
    tc = truth.point_colors.reshape(len(truth), POINTS, 3)
    part = np.minimum((np.arange(POINTS) / (POINTS - 1) * C).astype(int), C - 1)
    for j in (0, C // 2):
        hidden = ~r.control_seen[:, j]
        true_j = tc[:, part == j].mean(axis=1)[hidden]
        inherited = deltaE_ciede2000(linear_to_lab(r.control[hidden, j]), linear_to_lab(true_j)).mean()
        one = r.control[r.control_seen[:, j], j].mean(axis=0)
        flat = deltaE_ciede2000(linear_to_lab(np.broadcast_to(one, true_j.shape)), linear_to_lab(true_j)).mean()
        assert inherited < flat, (j, inherited, flat)


def test_node_returns_point_colours_and_their_means(shot):
    _, truth, cap = shot
    bare = dataclasses.replace(truth, colors=None, point_colors=None)
    out = colour_from_photos(cap, bare, controls=4, hair_width=HAIR_WIDTH)
    assert out.point_colors.shape == (len(truth.points), 3) and out.point_colors.dtype == np.float32
    np.testing.assert_array_equal(out.points, truth.points)
    mean = out.point_colors.reshape(len(truth), POINTS, 3).mean(axis=1)
    np.testing.assert_allclose(out.colors, mean, rtol=1e-5, atol=1e-6)


def test_a_capture_without_a_head_needs_the_head_input(shot):
    from hairgraph import NodeError

    h, truth, cap = shot
    headless = dataclasses.replace(cap, head=None)
    with pytest.raises(NodeError, match="head_mesh"):
        colour_from_photos(headless, truth, controls=4, hair_width=HAIR_WIDTH)
    with pytest.raises(NodeError, match="head_mesh"):
        recover_colours(headless, truth, hair_width=HAIR_WIDTH)
    given = colour_from_photos(headless, truth, head=cap.head, controls=4, hair_width=HAIR_WIDTH)
    np.testing.assert_array_equal(given.point_colors,
                                  colour_from_photos(cap, truth, controls=4, hair_width=HAIR_WIDTH).point_colors)


@pytest.mark.slow
def test_reconstruction_colour_from_photos():
    """graphs/demo.json's reconstruction (small), coloured from its photographs."""
    import json
    import pathlib

    import hairgraph

    root = pathlib.Path(__file__).resolve().parents[3]
    graph = json.loads((root / "graphs" / "demo.json").read_text())
    graph["nodes"]["groom"]["params"]["colour_pattern"] = "streaks"
    graph["nodes"]["capture"]["params"]["hair_width"] = HAIR_WIDTH
    graph["nodes"]["colour"] = {"type": "strands.colour_from_photos",
                                "inputs": {"capture": "load.capture", "strands": "clear", "head": "load.head"}}
    # (the node's default hair width, 0.2 mm, for the shadows: from the reconstructed strands,
    # laid out unlike the true ones, the photographs' 1.5 mm over-shadows: Delta E 11.4, not 7.6)
    for name in ("previews", "truth_previews", "photos", "sheet", "eval", "report", "export"):
        graph["nodes"].pop(name, None)
    graph["outputs"] = {"coloured": "colour", "truth": "groom.strands"}
    out = hairgraph.execute(graph, inputs={"strands": COUNT, "follicles": COUNT, "width": WIDTH,
                                           "height": HEIGHT}).outputs
    m = colour_metrics(out["coloured"], out["truth"], radius=3.0)
    assert m["all"]["matched_share"] > 0.5
    assert m["all"]["mean_delta_e"] < 12.0, m


@pytest.mark.slow
def test_paper_size_capture_within_acceptance():
    """23,000 strands of 0.2 mm, five 2592 x 1944 photographs (benchmarks/bench_colour.py's)."""
    import sys
    import pathlib

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[3] / "benchmarks"))
    from bench_colour import inputs

    data = inputs(23000, 2592, 1944, 0.2)
    r = recover_colours(data["capture"], data["truth"])
    m = colour_metrics(r.strands, data["truth"], visible=r.seen)
    assert m["visible"]["mean_delta_e"] < 6.0, m
    assert m["all"]["mean_delta_e"] < 12.0, m
