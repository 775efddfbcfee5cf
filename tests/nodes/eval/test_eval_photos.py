"""eval.photos: photo consistency of a groom against its capture (issue 14's acceptance)."""

from __future__ import annotations

import dataclasses
import json
import pathlib

import numpy as np
import pytest

from hairgraph import Files, NodeError
from hairgraph.nodes._imageio import read_pixels
from hairgraph.nodes.eval import (DEGRADATIONS, PHOTOS_FORMAT, PhotoSettings, degrade, photo_metrics, photos,
                                  strands as eval_strands)
from hairgraph.nodes.eval._photo_report import EXTRA_RGB, MISSING_RGB
from hairgraph.nodes.types import Strands

VIEWS = ("front", "left", "top")  # the degradations are scored on these (each shows every defect)


def empty_groom() -> Strands:
    z = np.zeros(0, np.int32)
    return Strands(np.zeros((0, 3), np.float32), z, z, z)


def decode(blob: bytes, tmp_path: pathlib.Path, name: str = "img.png") -> np.ndarray:
    path = tmp_path / name
    path.write_bytes(blob)
    return read_pixels(path)[0]


@pytest.fixture(scope="module")
def truth_out(photo_case):
    capture, truth, _ = photo_case
    return photos(capture, truth)


@pytest.fixture(scope="module")
def scores(photo_case):
    """Overall photo metrics of the true groom and of each degradation, on VIEWS."""
    capture, truth, _ = photo_case
    out = {}
    for kind in ("truth", *DEGRADATIONS):
        groom = truth if kind == "truth" else degrade(truth, kind, head=capture.head)
        out[kind] = photo_metrics(capture, groom, settings=PhotoSettings(views=VIEWS))["overall"]
    return out


# --------------------------------------------------------------------------- the true groom


def test_true_groom_matches_its_own_photographs(truth_out):
    m = truth_out.metrics
    assert m["format"] == PHOTOS_FORMAT
    assert [v["name"] for v in m["views"]] == ["front", "left", "right", "back", "top"]
    o = m["overall"]
    assert o["silhouette"]["iou"] >= 0.97
    assert o["orientation"]["median_deg"] <= 5.0
    assert o["orientation"]["within_15deg"] >= 0.8
    assert o["direction"]["agreement"] >= 0.85
    for v in m["views"]:
        assert v["silhouette"]["iou"] >= 0.97, v["name"]
        assert v["orientation"]["pixels"] > 1000, v["name"]
    # the synthetic groom carries colour: the difference is measured, and small
    assert m["groom"]["colours"] and o["colour"]["mean_delta_e"] < 5.0
    assert m["notes"] == []


def test_report_files_and_metrics_agree(truth_out):
    files = dict(truth_out.report.items())
    assert json.loads(files["photos.json"]) == json.loads(json.dumps(truth_out.metrics))
    for view in ("front", "left", "right", "back", "top"):
        for kind in ("silhouette", "orientation"):
            name = f"photos/{view}_{kind}.png"
            assert files[name].startswith(b"\x89PNG"), name
            assert f'src="{name}"'.encode() in files["index.html"]
    assert b"Photo consistency" in files["index.html"]
    assert truth_out.overlays.names == tuple(f"overlays/{v}.png" for v in ("back", "front", "left", "right", "top"))


@pytest.mark.slow
def test_deterministic(photo_case, truth_out):
    capture, truth, _ = photo_case
    again = photos(capture, truth)
    assert again.metrics == truth_out.metrics
    assert dict(again.report.items()) == dict(truth_out.report.items())


# --------------------------------------------------------------------------- degradations


def test_half_length_uncovers_the_mask(scores):
    t, d = scores["truth"]["silhouette"], scores["half length"]["silhouette"]
    assert d["iou"] <= t["iou"] - 0.2
    assert d["uncovered"] >= t["uncovered"] + 0.2
    assert d["outside"] <= 0.05  # shorter hair stays inside the photographed hair


def test_half_the_strands_uncovers_the_mask(scores):
    t, d = scores["truth"]["silhouette"], scores["half the strands"]["silhouette"]
    assert d["iou"] <= t["iou"] - 0.2
    assert d["uncovered"] >= t["uncovered"] + 0.2


def test_reversed_strands_disagree_in_direction_not_orientation(scores):
    t, d = scores["truth"], scores["reversed"]
    assert d["direction"]["agreement"] <= t["direction"]["agreement"] - 0.5
    assert d["direction"]["agreement"] < 0.3
    # orientation has no direction: a reversed strand lies where it lay
    assert d["orientation"]["median_deg"] <= t["orientation"]["median_deg"] + 10.0


def test_rotated_flow_shows_in_orientation(scores):
    t, d = scores["truth"]["orientation"], scores["flow rotated 30°"]["orientation"]
    assert d["median_deg"] >= t["median_deg"] + 15.0
    assert d["within_15deg"] <= t["within_15deg"] - 0.3


def test_shift_moves_the_silhouette(scores):
    t, d = scores["truth"]["silhouette"], scores["shifted 3 mm"]["silhouette"]
    assert d["iou"] <= t["iou"] - 0.1
    assert d["outside"] >= t["outside"] + 0.05
    assert d["uncovered"] >= t["uncovered"] + 0.05


# --------------------------------------------------------------------------- edge cases and errors


def test_empty_groom_scores_zero_with_a_message(photo_case, tmp_path):
    capture, _, _ = photo_case
    out = photos(capture, empty_groom(), views=("front",))
    o = out.metrics["overall"]
    assert o["silhouette"]["iou"] == 0.0 and o["silhouette"]["uncovered"] == 1.0
    assert o["silhouette"]["outside"] is None  # nothing rendered
    assert o["orientation"] is None and o["direction"] is None and o["colour"] is None
    assert any("no strands" in n for n in out.metrics["notes"])
    files = dict(out.report.items())
    assert b"no strands" in files["index.html"]
    # the overlay shows the whole mask as missing
    over = decode(files["photos/front_silhouette.png"], tmp_path)
    mask = capture.view("front").mask
    assert np.mean(np.all(np.abs(over[mask] - MISSING_RGB) < 0.25, axis=-1)) > 0.9


def test_strands_without_colour_skip_the_colour_score(photo_case):
    capture, truth, _ = photo_case
    out = photo_metrics(capture, dataclasses.replace(truth, colors=None), settings=PhotoSettings(views=("front",)))
    assert out["overall"]["colour"] is None and out["views"][0]["colour"] is None
    assert out["groom"]["colours"] is False
    assert any("carry no colour" in n for n in out["notes"])
    assert out["overall"]["silhouette"]["iou"] >= 0.97  # the rest is measured as before


def test_capture_without_parting_skips_the_direction(photo_case):
    capture, truth, _ = photo_case
    bare = dataclasses.replace(capture, parting_stroke=np.zeros((0, 2)))
    out = photo_metrics(bare, truth, settings=PhotoSettings(views=("front",)))
    assert out["overall"]["direction"] is None
    assert any("no parting" in n for n in out["notes"])


@pytest.mark.parametrize("change, kwargs, port, message", [
    (None, {"views": ("nose",)}, "views", "not in the capture"),
    ("nan", {}, "strands", "finite"),
    ("no mask", {}, "capture", "no hair mask"),
    (None, {"lights": ((0.0, 0.0, 1.0),)}, "lights", "lights"),
])
def test_bad_input_is_refused_naming_the_port(photo_case, change, kwargs, port, message):
    capture, truth, _ = photo_case
    if change == "nan":
        pts = truth.points.copy()
        pts[5] = np.nan
        truth = dataclasses.replace(truth, points=pts)
    if change == "no mask":
        views = tuple(dataclasses.replace(v, mask=None) for v in capture.views)
        capture = dataclasses.replace(capture, views=views, shell=None, traces=())
    with pytest.raises(NodeError, match=message) as exc:
        photos(capture, truth, **kwargs)
    assert exc.value.input == port


# --------------------------------------------------------------------------- pictures


def test_pictures_are_not_trivial(photo_case, tmp_path):
    capture, truth, _ = photo_case
    shifted = degrade(truth, "shifted 3 mm")
    out = photos(capture, shifted, views=("front",))
    files = dict(out.report.items())
    over = decode(files["photos/front_silhouette.png"], tmp_path, "over.png")
    photo = capture.view("front").image.pixels
    assert over.shape == photo.shape
    missing = np.all(np.abs(over - MISSING_RGB) < 0.25, axis=-1)
    extra = np.all(np.abs(over - EXTRA_RGB) < 0.25, axis=-1)
    # a 3 mm shift sideways: a band of missing hair on one side, of extra hair on the other
    assert missing.mean() > 0.002 and extra.mean() > 0.002
    ys, xs = np.nonzero(missing)
    ye, xe = np.nonzero(extra)
    assert abs(np.median(xs) - np.median(xe)) > 10  # on different sides of the head
    assert over.std() > 0.05
    heat = decode(files["photos/front_orientation.png"], tmp_path, "heat.png")
    assert heat.shape[0] > 300 and heat.shape[1] > 300
    # coloured pixels (the error map and its bar) over a grey photograph, both ends of the
    # colour bar (viridis: 0 degrees dark purple, 90 yellow) present
    rgb = heat[..., :3]
    coloured = (rgb.max(axis=-1) - rgb.min(axis=-1)) > 0.15
    assert coloured.mean() > 0.01
    for end in ((0.267, 0.005, 0.329), (0.993, 0.906, 0.144)):
        assert np.any(np.all(np.abs(rgb - end) < 0.06, axis=-1)), end
    assert heat.std() > 0.1


# --------------------------------------------------------------------------- the strand report


def test_strand_report_gets_a_photo_section(photo_case, truth_out):
    _, truth, _ = photo_case
    out = eval_strands(truth, truth, renders=False, photos=truth_out.report)
    files = dict(out.report.items())
    page = files["index.html"].decode()
    assert "Strand accuracy" in page and "Photo consistency" in page
    assert "photos/front_silhouette.png" in files and "photos.json" in files
    assert json.loads(files["metrics.json"])["format"] == "hairgraph.eval/2"


def test_strand_report_refuses_other_files_as_photos(photo_case):
    _, truth, _ = photo_case
    with pytest.raises(NodeError, match="photos.json") as exc:
        eval_strands(truth, truth, renders=False, photos=Files.from_mapping({"a.txt": b"x"}))
    assert exc.value.input == "photos"


def test_photo_lab_is_the_region_converted(photo_case):
    """The photograph's Lab is converted once per view (over its mask) and read back for the
    compared region: the values of converting the region itself."""
    from skimage.color import rgb2lab

    from hairgraph.nodes.eval import _photos

    capture = photo_case[0]
    view = capture.view("front")
    s = PhotoSettings()
    f = _photos._factor(view, s)
    size = (max(1, int(round(view.camera.width * f))), max(1, int(round(view.camera.height * f))))
    side = _photos._PhotoSide(np.random.default_rng(0).uniform(0, 1, (size[1], size[0], 3)).astype(np.float32),
                              np.zeros((size[1], size[0]), bool))
    side.mask[10:60, 20:90] = True
    region = np.zeros_like(side.mask)
    region[15:40, 30:70] = True
    region[15, 30] = False
    lab = _photos._photo_lab(side, region)
    np.testing.assert_allclose(lab, rgb2lab(side.photo[region].astype(np.float64)), rtol=0, atol=1e-9)
    held = side.lab
    _photos._photo_lab(side, region)
    assert side.lab is held  # made once
    region[5, 5] = True  # outside the mask
    with pytest.raises(ValueError):
        _photos._photo_lab(side, region)


def test_mean_segment_is_the_mean_of_the_segments():
    from hairgraph.nodes.eval._photos import _mean_segment

    rng = np.random.default_rng(2)
    counts = np.array([0, 5, 1, 0, 7, 2, 0], np.int32)  # empty and one-point strands end nothing
    pts = rng.normal(size=(int(counts.sum()), 3)).astype(np.float32) * 10
    s = Strands(pts, counts, np.arange(len(counts), dtype=np.int32), np.ones(len(counts), np.int32))
    a, b = s.segments()
    expect = float(np.linalg.norm(np.asarray(b, np.float64) - a, axis=1).mean())
    assert len(a) == 4 + 6 + 1
    assert _mean_segment(s) == pytest.approx(expect, rel=1e-6)
    assert _mean_segment(empty_groom()) == 0.0
