"""eval.photos scores views on threads: the result is the serial one, and the backends agree."""

from __future__ import annotations

import pytest

from hairgraph.nodes import _opencl
from hairgraph.nodes.eval import PhotoSettings, photo_metrics
from hairgraph.nodes.eval._photos import THREADS_ENV, _workers

VIEWS = ("front", "left", "top")


def test_workers(monkeypatch):
    monkeypatch.delenv(THREADS_ENV, raising=False)
    assert 1 <= _workers(5) <= 2 and _workers(1) == 1
    monkeypatch.setenv(THREADS_ENV, "1")
    assert _workers(5) == 1
    monkeypatch.setenv(THREADS_ENV, "3")
    assert _workers(2) == 2


def test_threads_give_the_serial_result(photo_case, monkeypatch):
    capture, truth, _ = photo_case
    monkeypatch.setenv(THREADS_ENV, "1")
    d1: list = []
    serial = photo_metrics(capture, truth, settings=PhotoSettings(views=VIEWS), details=d1)
    monkeypatch.setenv(THREADS_ENV, "2")
    d2: list = []
    threaded = photo_metrics(capture, truth, settings=PhotoSettings(views=VIEWS), details=d2)
    assert threaded == serial
    assert [r.metrics["name"] for r in d2] == list(VIEWS)
    for a, b in zip(d1, d2):
        assert (a.render == b.render).all() and (a.hair == b.hair).all()


@pytest.mark.skipif(not _opencl.available(), reason="no OpenCL device")
def test_backends_agree_on_the_scores(photo_case):
    capture, truth, _ = photo_case
    out = {b: photo_metrics(capture, truth, settings=PhotoSettings(views=("front",), backend=b))["overall"]
           for b in ("numpy", "opencl")}
    a, b = out["numpy"], out["opencl"]
    assert abs(a["silhouette"]["iou"] - b["silhouette"]["iou"]) < 1e-3
    assert abs(a["orientation"]["median_deg"] - b["orientation"]["median_deg"]) < 1e-6
    assert abs(a["orientation"]["mean_deg"] - b["orientation"]["mean_deg"]) < 0.05
    assert abs(a["direction"]["agreement"] - b["direction"]["agreement"]) < 1e-3


def test_photographs_are_prepared_once_per_capture(photo_case, monkeypatch):
    """A second groom scored against the same capture reuses each photograph's working-size
    pixels, mask and Gabor orientation (the bank runs once per view, on the render); another
    photograph in the same view is prepared afresh."""
    import dataclasses

    import numpy as np

    import hairgraph.nodes.eval._photos as P

    capture, truth, _ = photo_case
    settings = PhotoSettings(views=("front",))
    monkeypatch.setattr(P, "_photo_memo", {})
    fresh = photo_metrics(capture, truth, settings=settings)
    calls = []
    import hairgraph.nodes.image as image

    original = image.gabor_orientation_map

    def counting(gray, mask, **kw):
        calls.append(gray.shape)
        return original(gray, mask, **kw)

    monkeypatch.setattr(image, "gabor_orientation_map", counting)
    again = photo_metrics(capture, truth, settings=settings)
    assert again == fresh and len(calls) == 1  # the render's bank only
    # half the strands: the photograph side is the memo's, the scores are the groom's
    half = dataclasses.replace(truth, points=truth.points[: int(truth.counts[: len(truth) // 2].sum())],
                               counts=truth.counts[: len(truth) // 2],
                               follicle_ids=None if truth.follicle_ids is None else truth.follicle_ids[: len(truth) // 2],
                               layers=None if truth.layers is None else truth.layers[: len(truth) // 2],
                               widths=None if truth.widths is None else
                               truth.widths[: int(truth.counts[: len(truth) // 2].sum())],
                               colors=None if truth.colors is None else truth.colors[: len(truth) // 2])
    calls.clear()
    P._photo_memo.clear()
    cold = photo_metrics(capture, half, settings=settings)
    assert len(calls) == 2
    calls.clear()
    photo_metrics(capture, truth, settings=settings)  # fills the memo again
    calls.clear()
    assert photo_metrics(capture, half, settings=settings) == cold and len(calls) == 1
    # a different photograph of the same view is not served from the memo
    view = capture.view("front")
    darker = dataclasses.replace(view.image, pixels=np.ascontiguousarray(view.image.pixels * 0.5))
    other = dataclasses.replace(capture, views=tuple(dataclasses.replace(v, image=darker) if v.name == "front" else v
                                                     for v in capture.views))
    calls.clear()
    photo_metrics(other, truth, settings=settings)
    assert len(calls) == 2
