"""follicles.find_parting: the parting found in the top photograph of small synthetic captures,
against the groom's true 3D parting (issue 16: within 5 mm mean distance on the centre and side
partings), the whorl fallback, and its errors on bad input."""

import dataclasses

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.follicles import PartingOutputs, find_parting
from hairgraph.nodes.follicles._find_parting import polyline_distances
from hairgraph.nodes.scalp import closest_points
from hairgraph.nodes.types import OrientationMap, Polyline3D, SurfaceRegion

# Small photographs (648 x 486, about 0.52 mm a pixel on the scalp), 4000 short strands drawn
# 0.6 mm wide: the parting shows as a 2-5 mm line of scalp, as in the accuracy suite's captures.
COUNT, POINTS, LENGTH, WIDTH, HEIGHT, HAIR_WIDTH = 4000, 20, 150.0, 648, 486, 0.6


@pytest.fixture(scope="module")
def shots():
    """One head; a centre-parted, a side-parted and a whorl groom (hair radiating from one
    point on the crown, no parting line), each photographed: name -> (capture, true parting)."""
    from hairgraph.nodes.synthetic import groom, head
    from hairgraph.nodes.synthetic._capture import build_capture
    from hairgraph.nodes.synthetic._groom import grow_groom

    def photograph(strands, parting):
        # synthetic.capture's photographs, masks and cameras; traces rather than a shell mesh
        # (not used here, and a third of the time)
        return build_capture(h, strands, parting, width=WIDTH, height=HEIGHT, shell_kind="traces",
                             hair_width=HAIR_WIDTH)[0]

    h = head(triangles=12000, resolution=3.0).head
    out = {}
    for kind in ("centre", "side"):
        g = groom(h, parting=kind, count=COUNT, points=POINTS, length=LENGTH, seed=3)
        out[kind] = (photograph(g.strands, g.parting.points), np.asarray(g.parting.points))
    # the whorl: a "parting" 2 mm long along the crown's normal, so every root flows away
    # from one point (grow_groom combs roots ahead of a parting's first point across it)
    crown = out["centre"][1][-1]
    n = (crown - h.center) / np.linalg.norm(crown - h.center)
    seg = np.stack([crown, crown - 2.0 * n])
    s = grow_groom(h, seg, count=COUNT, length=LENGTH, waviness=1.5, volume=20.0, seed=3, points=POINTS)
    out["whorl"] = (photograph(s, seg), crown[None])
    out["head"] = h
    return out


def without_view(cap, name):
    return dataclasses.replace(cap, views=tuple(v for v in cap.views if v.name != name))


@pytest.mark.parametrize("kind", ["centre", "side"])
def test_parting_within_5mm(shots, kind):
    cap, truth = shots[kind]
    out = find_parting(cap, cap.head)
    assert isinstance(out, PartingOutputs) and isinstance(out.parting, Polyline3D) and not out.parting.closed
    pts = out.parting.points
    d = polyline_distances(pts, truth)
    assert d["mean"] < 5.0, d  # measured 1.4 (centre), 2.2 (side)
    assert d["max"] < 15.0, d  # measured 4.4, 4.2
    assert out.confidence > 0.6, out.confidence  # measured 1.0 and 1.0
    # on the head, front to back, about 1 mm apart, covering most of the true parting
    assert closest_points(cap.head, pts)[2].max() < 0.5
    assert pts[0, 2] > pts[-1, 2]
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert 0.8 < np.median(seg) < 1.2
    true_len = np.linalg.norm(np.diff(truth, axis=0), axis=1).sum()
    assert seg.sum() > 0.6 * true_len, (seg.sum(), true_len)


def test_a_large_top_view_is_analysed_shrunk(shots):
    """max_side: the top view shrunk (photograph, masks, camera) finds the same parting within
    a few millimetres, in mm on the head as before."""
    cap, truth = shots["centre"]
    full = find_parting(cap, cap.head, max_side=0)
    half = find_parting(cap, cap.head, max_side=WIDTH // 2)  # 324 x 243: about 1 mm a pixel
    d = polyline_distances(half.parting.points, truth)
    assert d["mean"] < 5.0, d
    assert polyline_distances(half.parting.points, full.parting.points)["mean"] < 3.0
    assert closest_points(cap.head, half.parting.points)[2].max() < 0.5


def test_side_parting_is_not_the_centre(shots):
    # the side parting's points lie off the midline (17 deg to the subject's left, +X): a
    # detector that found the middle of the head would fail here
    cap, truth = shots["side"]
    pts = find_parting(cap, cap.head).parting.points
    assert np.median(pts[:, 0]) > 15.0 and abs(np.median(pts[:, 0]) - np.median(truth[:, 0])) < 5.0


def test_scalp_region_and_orientation_given(shots):
    # the true scalp faces and the top view's orientation from image.gabor_orientation_map:
    # the same parting; the orientation is what decides it: turned 90 deg (the hair along the
    # parting), the line found is elsewhere
    from hairgraph.nodes.image import gabor_orientation_map
    from hairgraph.nodes.image._mask import display_gray

    cap, truth = shots["centre"]
    h = shots["head"]
    top = cap.view("top")
    a, c = gabor_orientation_map(display_gray(top.image), np.asarray(top.mask, bool), orientations=36)
    om = OrientationMap(("top",), (a,), (c,))
    scalp = SurfaceRegion(cap.head, h.scalp_faces)
    out = find_parting(cap, cap.head, om, scalp)
    assert polyline_distances(out.parting.points, truth)["mean"] < 5.0  # measured 1.6
    turned = OrientationMap(("top",), (((a + np.pi / 2) % np.pi).astype(np.float32),), (c,))
    bad = find_parting(cap, cap.head, turned, scalp)
    assert polyline_distances(bad.parting.points, truth)["mean"] > 10.0  # measured 45 (a whorl elsewhere)


def test_confidence_higher_on_a_clear_parting(shots):
    line = find_parting(shots["centre"][0], shots["centre"][0].head).confidence
    whorl = find_parting(shots["whorl"][0], shots["whorl"][0].head).confidence
    assert line > 0.8 and whorl < 0.3 and line > whorl + 0.5, (line, whorl)  # measured 1.0 and 0.21


def test_whorl_fallback_warns(shots, caplog):
    cap, crown = shots["whorl"]
    with caplog.at_level("WARNING"):
        out = find_parting(cap, cap.head, whorl_length=4.0)
    assert "whorl" in caplog.text and "no parting line" in caplog.text
    pts = out.parting.points
    # a short segment through the whorl, on the head, within a few mm of the true one
    assert np.linalg.norm(pts - crown, axis=1).min() < 5.0, pts  # measured 0.9
    assert 3.0 < np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() < 5.0
    assert closest_points(cap.head, pts)[2].max() < 0.5


def test_whorl_of_a_parting_is_its_crown_end(shots):
    # the whorl the fallback would return, on a parted head: the hair radiates from the
    # parting's back end, not from the middle of the line
    from hairgraph.nodes.follicles._find_parting import find_parting as fit_parting

    cap, truth = shots["centre"]
    fit = fit_parting(cap, cap.head)
    assert fit.kind == "line"
    assert np.linalg.norm(fit.whorl - truth[-1]) < 8.0, (fit.whorl, truth[-1])  # measured 3.1
    assert np.linalg.norm(fit.whorl - truth[len(truth) // 2]) > 30.0


def test_no_top_view_is_named(shots):
    cap, _ = shots["centre"]
    with pytest.raises(NodeError, match=r"follicles\.find_parting: no view of the capture looks down"):
        find_parting(without_view(cap, "top"), cap.head)
    with pytest.raises(NodeError, match=r"follicles\.find_parting: view 'front' does not look down"):
        find_parting(cap, cap.head, view="front")


def test_no_orientation_where_the_scalp_is(shots):
    cap, _ = shots["centre"]
    top = cap.view("top")
    shape = (top.image.height, top.image.width)
    other = OrientationMap(("front",), (np.zeros(shape, np.float32),), (np.ones(shape, np.float32),))
    with pytest.raises(NodeError, match=r"follicles\.find_parting: the orientation has no map of view 'top'"):
        find_parting(cap, cap.head, other)
    empty = np.zeros(shape, np.float32)
    conf = np.zeros(shape, np.float32)
    conf[:10, :10] = 1.0  # a corner of the frame, off the head
    blank = OrientationMap(("top",), (empty,), (conf,))
    with pytest.raises(NodeError, match=r"follicles\.find_parting: no orientation where the scalp is"):
        find_parting(cap, cap.head, blank)


def test_in_a_graph_in_place_of_the_drawn_parting(shots, tmp_path):
    # a capture folder through capture.load, the found parting into follicles.layers where
    # follicles.parting's output goes; its confidence as a graph output
    import hairgraph
    from hairgraph.nodes.capture import capture_files

    cap, truth = shots["centre"]
    folder = tmp_path / "capture"
    for name, blob in capture_files(cap).items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(blob)
    graph = {
        "format": "hairgraph/1",
        "nodes": {
            "load": {"type": "capture.load", "params": {"path": str(folder)}},
            "scalp": {"type": "scalp.region", "inputs": {"head": "load.head", "boundary": "load.scalp_boundary"}},
            "hcp": {"type": "follicles.hcp", "inputs": {"region": "scalp"}, "params": {"count": 300}},
            "find": {"type": "follicles.find_parting", "inputs": {"capture": "load.capture", "head": "load.head",
                                                                  "scalp": "scalp"}},
            "layers": {"type": "follicles.layers", "inputs": {"follicles": "hcp", "parting": "find.parting"},
                       "params": {"layers": 4}},
        },
        "outputs": {"follicles": "layers", "parting": "find.parting", "confidence": "find.confidence"},
    }
    result = hairgraph.execute(graph, out_dir=tmp_path / "out", cache=tmp_path / "cache")
    assert polyline_distances(result.outputs["parting"].points, truth)["mean"] < 5.0
    assert 0.6 < result.outputs["confidence"] <= 1.0
    f = result.outputs["follicles"]
    assert len(f) >= 300 and set(np.unique(f.layers)) == {1, 2, 3, 4}
