"""Bad capture folders: every problem is a NodeError naming the file and the field."""

import importlib.util
import json
import os
import pathlib

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes._imageio import write_image
from hairgraph.nodes.capture import load_capture, write_capture

_spec = importlib.util.spec_from_file_location("capture_io_data", pathlib.Path(__file__).with_name("test_capture_io.py"))
_data = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_data)


@pytest.fixture
def folder(tmp_path):
    """A valid capture folder; tests break one thing in it."""
    d = tmp_path / "cap"
    write_capture(_data.make_capture(), d)
    return d


def edit(folder, change):
    doc = json.loads((folder / "capture.json").read_text())
    change(doc)
    (folder / "capture.json").write_text(json.dumps(doc))


def expect_error(folder, *needles):
    with pytest.raises(NodeError) as e:
        load_capture(folder)
    text = str(e.value)
    for needle in needles:
        assert needle in text, f"{needle!r} not in {text!r}"
    assert e.value.input == "path"
    return text


def test_valid_folder_loads(folder):
    assert len(load_capture(folder).views) == 2
    edit(folder, lambda d: d.update({"x-studio": {"take": 3}}) or d["views"][0].update({"x-lens": "85mm"}))
    assert len(load_capture(folder).views) == 2  # 'x-' properties are free for tools' metadata


def test_missing_folder_and_manifest(tmp_path):
    expect_error(tmp_path / "nope", "nope", "not found")
    (tmp_path / "empty").mkdir()
    expect_error(tmp_path / "empty", "capture.json", "not found")


def test_manifest_that_is_not_json(folder):
    (folder / "capture.json").write_text('{"format": "hairgraph.capture/1",\n  "views": [}')
    expect_error(folder, "capture.json", "not valid JSON", "line 2")


@pytest.mark.parametrize("change, field, words", [
    (lambda d: d.update(format="hairgraph.capture/9"), "format", "unsupported format"),
    (lambda d: d.update(units="inch"), "units", "inch"),
    (lambda d: d.update(head_mesh=7), "head_mesh", "not of type"),  # optional (issue 16), but checked when given
    (lambda d: d.update(head_mesh=""), "head_mesh", "should be non-empty"),
    (lambda d: d.update(traces="t.json"), "(root)", "traces"),
    (lambda d: d.update(hair_traces="traces.json"), "(root)", "at most one of hair_shell"),
    (lambda d: d["views"][1].update(image=7), "views[1].image", "not of type"),
    (lambda d: d["views"][0]["camera"].update(K=[[1, 0, 0], [0, 1, 0]]), "views[0].camera.K", ""),
    (lambda d: d["views"][0]["camera"].update(R=[[1, 0, 0], [0, 1, 0], [0, 0, "x"]]), "views[0].camera.R[2][2]", ""),
    (lambda d: d["views"][0]["camera"].pop("t"), "views[0].camera", "'t' is a dependency of 'R'"),
    (lambda d: d["views"][0]["camera"].update(dist=[0.1, 0.2, 0.3]), "views[0].camera.dist", "4 or 5"),
    (lambda d: d["views"][0]["landmarks"].update(nose=[1, 2, 3]), "views[0].landmarks.nose", ""),
    (lambda d: d["scalp_boundary"][2].append(1.0), "scalp_boundary[2]", ""),
    (lambda d: d.update(parting={"view": "side", "stroke": [[0, 0], [1, 1]]}), "parting.view", "side"),
    (lambda d: d["views"][1].update(name="front"), "views[1].name", "used twice"),
    (lambda d: d["views"][0].update(imag="x.png"), "views[0]", "unknown property 'imag'"),
    (lambda d: d["views"][0]["camera"].update(K=[[1, 0, 0], [0, 1, 0]]), "views[0].camera.K", "3 x 3 matrix"),
])
def test_schema_and_manifest_problems_name_the_field(folder, change, field, words):
    edit(folder, change)
    expect_error(folder, "capture.json", field + ":", words)


def test_non_finite_numbers_are_refused(folder):
    text = (folder / "capture.json").read_text()
    doc = json.loads(text)
    doc["views"][0]["camera"]["R"][1][1] = float("nan")
    (folder / "capture.json").write_text(json.dumps(doc))  # Python writes NaN, which JSON lacks
    expect_error(folder, "capture.json", "views[0].camera.R[1][1]:", "finite")


@pytest.mark.parametrize("R, words", [
    ([[2, 0, 0], [0, 1, 0], [0, 0, 1]], "not a rotation"),
    ([[-1, 0, 0], [0, 1, 0], [0, 0, 1]], "det = -1"),
])
def test_r_must_be_a_rotation(folder, R, words):
    edit(folder, lambda d: d["views"][1]["camera"].update(R=R))
    expect_error(folder, "capture.json", "views[1].camera.R:", words)


def test_k_must_be_a_pinhole_matrix(folder):
    edit(folder, lambda d: d["views"][0]["camera"].update(K=[[100, 0, 40], [0, -100, 30], [0, 0, 1]]))
    expect_error(folder, "views[0].camera.K:", "fx, fy > 0")


def test_view_with_neither_camera_nor_landmarks(folder):
    def change(d):
        del d["views"][1]["camera"], d["views"][1]["landmarks"]
    edit(folder, change)
    expect_error(folder, "capture.json", "views[1]:", "needs a camera")


def test_view_with_intrinsics_only(folder):
    def change(d):
        cam = d["views"][1]["camera"]
        del cam["R"], cam["t"], d["views"][1]["landmarks"]
    edit(folder, change)
    expect_error(folder, "views[1]:", "needs a camera")


def test_view_with_landmarks_but_no_intrinsics(folder):
    edit(folder, lambda d: d["views"][1].pop("camera"))
    expect_error(folder, "views[1].camera:", "camera.K")


def test_pnp_view_with_too_few_known_landmarks(folder):
    def change(d):
        cam = d["views"][0]["camera"]
        del cam["R"], cam["t"]
        lms = d["views"][0]["landmarks"]
        d["views"][0]["landmarks"] = dict(list(lms.items())[:3]) | {"chin": [10.0, 10.0]}
    edit(folder, change)
    expect_error(folder, "views[0].landmarks:", "at least 4", "chin have no 3D position")


def test_pnp_view_with_collinear_landmarks(folder):
    def change(d):
        cam = d["views"][0]["camera"]
        del cam["R"], cam["t"]
        for k, name in enumerate(list(d["landmarks"])):
            d["landmarks"][name] = [10.0 * k, 1600.0 + 5.0 * k, 2.0 * k]
    edit(folder, change)
    expect_error(folder, "views[0].landmarks:", "collinear")


@pytest.mark.parametrize("field, set_to", [
    ("head_mesh", "missing.obj"), ("hair_shell", "missing.obj"), ("views[0].image", "missing.png"),
    ("views[1].mask", "missing.png"),
])
def test_missing_files_name_file_and_field(folder, field, set_to):
    def change(d):
        if field.startswith("views"):
            d["views"][int(field[6])][field.split(".")[1]] = set_to
        else:
            d[field] = set_to
    edit(folder, change)
    expect_error(folder, "capture.json", field, set_to, "file not found")


def test_unreadable_files(folder):
    (folder / "front.png").write_bytes(b"not a png at all")
    expect_error(folder, "views[0].image", "front.png", "not a readable image")
    write_capture(_data.make_capture(), folder)
    (folder / "head.obj").write_bytes(b"\x00\x01garbage")
    expect_error(folder, "head_mesh", "head.obj", "not a readable mesh")


def test_bad_traces_file(tmp_path):
    d = tmp_path / "cap"
    write_capture(_data.make_capture(traces=True), d)
    (d / "traces.json").write_text("[[[0, 0, 0], [1, 1]]]")
    expect_error(d, "hair_traces", "traces.json", "[0]")
    (d / "traces.json").write_text("[[[0, 0")
    expect_error(d, "hair_traces", "traces.json", "not valid JSON")


@pytest.mark.parametrize("bad", ["/etc/passwd", "../outside.png", "sub/../../outside.png", "C:/photos/front.png",
                                 "\\\\server\\share\\front.png"])
def test_paths_may_not_leave_the_folder(folder, bad):
    (folder.parent / "outside.png").write_bytes((folder / "front.png").read_bytes())
    edit(folder, lambda d: d["views"][0].update(image=bad))
    text = expect_error(folder, "capture.json", "views[0].image:")
    assert "absolute" in text or "leaves the capture folder" in text


def test_symlink_escaping_the_folder(folder):
    outside = folder.parent / "elsewhere"
    outside.mkdir()
    (outside / "head.obj").write_bytes((folder / "head.obj").read_bytes())
    os.symlink(outside, folder / "linked")  # a folder link to a file outside
    edit(folder, lambda d: d.update(head_mesh="linked/head.obj"))
    expect_error(folder, "head_mesh:", "leaves the capture folder", "symbolic link")
    # a link that stays inside the folder is fine
    os.symlink(folder / "head.obj", folder / "head_link.obj")
    edit(folder, lambda d: d.update(head_mesh="head_link.obj"))
    assert load_capture(folder).head.vertices.shape[1] == 3


def test_image_size_disagreeing_with_its_camera(folder):
    edit(folder, lambda d: d["views"][0]["camera"].update(width=97))
    expect_error(folder, "views[0].camera.width:", "front.png", "97")
    write_capture(_data.make_capture(), folder)
    write_image(folder / "front.png", np.zeros((20, 30, 3), np.float32))  # smaller than K's principal point
    def change(d):
        d["views"][0]["camera"].pop("width")
        d["views"][0]["camera"].pop("height")
        d["views"][0].pop("mask")
    edit(folder, change)
    expect_error(folder, "views[0].camera.K:", "front.png", "outside the 30 x 20 image")


def test_mask_size_disagreeing_with_its_image(folder):
    write_image(folder / "front_mask.png", np.zeros((10, 10), np.float32))
    expect_error(folder, "views[0].mask:", "front_mask.png", "10 x 10")


@pytest.mark.parametrize("t, words", [
    ([0.0, 0.0, 0.0], ["head mesh vertices lie behind the camera", "inside the head"]),
    ([1e308, 1e308, 1e308], ["the head projects", "pose or intrinsics are wrong"]),
    ([0.0, 0.0, 1e9], ["the head projects", "px across"]),
])
def test_degenerate_camera_poses_are_refused(folder, t, words):
    """Without landmarks to contradict it, a given camera that cannot see the head."""
    def change(d):
        d["views"][0]["camera"]["t"] = t
        d["views"][0].pop("landmarks", None)
    edit(folder, change)
    text = expect_error(folder, *words)
    assert "views[0].camera" in text
