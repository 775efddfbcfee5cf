"""Optional capture fields (issue 16): a capture of photographs, masks and cameras alone
validates, loads, writes back; nodes that need a missing field name it."""

import dataclasses
import importlib.util
import json
import pathlib

import jsonschema
import numpy as np
import pytest

from hairgraph import NodeError, execute
from hairgraph.nodes.capture import capture_files, capture_schema, load_capture, require, unpack, write_capture
from hairgraph.nodes.types import Capture

_spec = importlib.util.spec_from_file_location("capture_io_data", pathlib.Path(__file__).with_name("test_capture_io.py"))
_data = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_data)


def bare(capture: Capture, *, head_masks: bool = False) -> Capture:
    """The capture's views (photographs, hair masks, cameras) and nothing else."""
    views = tuple(dataclasses.replace(v, landmarks={},
                                      head_mask=(np.roll(v.mask, 3, axis=1) if head_masks else None))
                  for v in capture.views)
    return Capture(views, None, None, None, np.zeros((0, 3)), "", np.zeros((0, 2)))


@pytest.fixture(scope="module")
def full():
    return _data.make_capture()


def test_views_alone_validate_load_and_write_back(tmp_path, full):
    cap = bare(full)
    folder = write_capture(cap, tmp_path / "cap")
    doc = json.loads((folder / "capture.json").read_text())
    assert set(doc) == {"format", "units", "up_axis", "views"}
    jsonschema.validate(doc, capture_schema())
    back = load_capture(folder)
    assert back.head is None and back.shell is None and back.traces is None
    assert back.scalp_boundary.shape == (0, 3) and back.parting_view == "" and back.parting_stroke.shape == (0, 2)
    assert back.landmarks == {}
    for a, b in zip(cap.views, back.views):
        np.testing.assert_array_equal(a.mask, b.mask)
        np.testing.assert_array_equal(a.image.pixels, b.image.pixels)
        np.testing.assert_allclose(a.camera.R, b.camera.R, atol=1e-12)
        assert b.head_mask is None
    assert capture_files(back) == capture_files(cap)


@pytest.mark.parametrize("field", ["head_mesh", "hair_shell", "scalp_boundary", "parting"])
def test_each_field_may_be_left_out_alone(tmp_path, full, field):
    folder = write_capture(full, tmp_path / "cap")
    doc = json.loads((folder / "capture.json").read_text())
    del doc[field]
    (folder / "capture.json").write_text(json.dumps(doc))
    back = load_capture(folder)
    assert (back.head is None) == (field == "head_mesh")
    assert (back.shell is None) == (field == "hair_shell") and back.traces is None
    assert (len(back.scalp_boundary) == 0) == (field == "scalp_boundary")
    assert (back.parting_view == "") == (field == "parting")


def test_head_masks_round_trip(tmp_path, full):
    cap = bare(full, head_masks=True)
    folder = write_capture(cap, tmp_path / "cap")
    doc = json.loads((folder / "capture.json").read_text())
    assert doc["views"][0]["head_mask"] == "front_head_mask.png"
    back = load_capture(folder)
    for a, b in zip(cap.views, back.views):
        np.testing.assert_array_equal(a.head_mask, b.head_mask)
    assert capture_files(back) == capture_files(cap)


def test_view_file_names_do_not_collide(tmp_path, full):
    """A view called ``front_mask`` (or ``front_head``) must not overwrite front's masks."""
    v = bare(full, head_masks=True).views[0]
    views = (dataclasses.replace(v, name="front_mask"), v, dataclasses.replace(v, name="front_head"))
    cap = Capture(views, None, None, None, np.zeros((0, 3)), "", np.zeros((0, 2)))
    files = capture_files(cap)
    doc = json.loads(dict(files.items())["capture.json"])
    names = [f for e in doc["views"] for f in (e["image"], e["mask"], e["head_mask"])]
    assert len(names) == len(set(names)) == 9
    back = load_capture(write_capture(cap, tmp_path / "cap"))
    assert [b.name for b in back.views] == ["front_mask", "front", "front_head"]


def test_a_bad_given_field_is_still_an_exact_error(tmp_path, full):
    folder = write_capture(bare(full, head_masks=True), tmp_path / "cap")
    doc = json.loads((folder / "capture.json").read_text())
    doc["scalp_boundary"] = [[0, 0, 0], [1, 0, 0]]
    (folder / "capture.json").write_text(json.dumps(doc))
    with pytest.raises(NodeError, match=r"capture.json: scalp_boundary: .*should be non-empty|capture.json: "
                                        r"scalp_boundary: .*too short"):
        load_capture(folder)
    doc["scalp_boundary"] = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    doc["hair_shell"], doc["hair_traces"] = "shell.obj", "traces.json"
    (folder / "capture.json").write_text(json.dumps(doc))
    with pytest.raises(NodeError, match=r"\(root\): at most one of hair_shell"):
        load_capture(folder)
    del doc["hair_traces"]
    (folder / "capture.json").write_text(json.dumps(doc))
    with pytest.raises(NodeError, match=r"capture.json: hair_shell: .*shell.obj: file not found"):
        load_capture(folder)
    del doc["hair_shell"]
    (folder / "front_head_mask.png").write_bytes((folder / "capture.json").read_bytes())
    (folder / "capture.json").write_text(json.dumps(doc))
    with pytest.raises(NodeError, match=r"capture.json: views\[0\].head_mask: .*front_head_mask.png"):
        load_capture(folder)


def test_a_wrong_sized_head_mask_names_the_view(tmp_path, full):
    from hairgraph.nodes._imageio import write_image

    folder = write_capture(bare(full, head_masks=True), tmp_path / "cap")
    write_image(folder / "top_head_mask.png", np.zeros((10, 12, 1), np.float32), dtype="uint8")
    with pytest.raises(NodeError, match=r"views\[1\].head_mask: .*head mask is 12 x 10 px but the image top.png is 96 x 72"):
        load_capture(folder)


def test_require_names_the_missing_field(full):
    cap = bare(full)
    for field in ("head_mesh", "hair_shell", "hair_traces", "hair_shell or hair_traces", "scalp_boundary", "parting"):
        with pytest.raises(NodeError) as e:
            require(cap, field, input="capture", why="for testing")
        assert e.value.input == "capture" and f"the capture has no {field} (for testing;" in e.value.reason
    assert require(full, "head_mesh") is full.head
    assert require(full, "hair_shell or hair_traces") is full.shell
    assert require(full, "parting")[0] == "top"
    np.testing.assert_array_equal(require(full, "scalp_boundary"), full.scalp_boundary)
    with pytest.raises(NodeError, match="input 'capture': the capture has no head_mesh"):
        unpack(cap)


def graph(node_type, **inputs):
    nodes = {"load": {"type": "capture.read", "params": {"path": "$inputs.path"}}}
    if node_type == "capture.load":
        nodes = {"load": {"type": "capture.load", "params": {"path": "$inputs.path"}}}
        out = "load.head"
    else:
        nodes["use"] = {"type": node_type, "inputs": {"capture": "load"}}
        out = "use"
    return {"format": "hairgraph/1", "inputs": {"path": {"type": "folder"}}, "nodes": nodes, "outputs": {"out": out}}


@pytest.mark.parametrize("node_type, words", [
    ("capture.load", "node 'load', input 'path': the capture has no head_mesh"),
    ("capture.unpack", "node 'use', input 'capture': the capture has no head_mesh"),
    ("shell.from_traces", "node 'use', input 'capture': the capture has no hair_shell or hair_traces"),
])
def test_nodes_that_need_a_missing_field_name_node_input_and_field(tmp_path, full, node_type, words):
    folder = write_capture(bare(full), tmp_path / "cap")
    if node_type == "capture.unpack":
        doc = graph(node_type)
        doc["outputs"] = {"out": "use.head"}
    else:
        doc = graph(node_type)
    with pytest.raises(NodeError) as e:
        execute(doc, {"path": str(folder)}, cache=None)
    assert words in str(e.value)
    assert "AttributeError" not in str(e.value)


def test_capture_read_node_loads_views_alone(tmp_path, full):
    folder = write_capture(bare(full), tmp_path / "cap")
    doc = {"format": "hairgraph/1", "inputs": {"path": {"type": "folder"}},
           "nodes": {"read": {"type": "capture.read", "params": {"path": "$inputs.path"}}},
           "outputs": {"capture": "read"}}
    cap = execute(doc, {"path": str(folder)}, cache=None).outputs["capture"]
    assert isinstance(cap, Capture) and cap.head is None and len(cap.views) == 2


def test_capture_load_names_the_first_missing_output(tmp_path, full):
    """capture.load's head and scalp_boundary outputs are the capture's: without a
    scalp boundary (head given) the error names scalp_boundary; capture.read reads it."""
    folder = write_capture(dataclasses.replace(full, scalp_boundary=np.zeros((0, 3))), tmp_path / "cap")
    with pytest.raises(NodeError, match="node 'load', input 'path': the capture has no scalp_boundary"):
        execute(graph("capture.load"), {"path": str(folder)}, cache=None)
    doc = {"format": "hairgraph/1", "inputs": {"path": {"type": "folder"}},
           "nodes": {"read": {"type": "capture.read", "params": {"path": "$inputs.path"}}},
           "outputs": {"capture": "read"}}
    cap = execute(doc, {"path": str(folder)}, cache=None).outputs["capture"]
    assert cap.head is not None and cap.shell is not None and cap.scalp_boundary.shape == (0, 3)
