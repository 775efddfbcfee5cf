"""synthetic.capture: five rendered views and a capture folder that round-trips."""

import json

import numpy as np
import pytest

from hairgraph.nodes.capture import load_capture
from hairgraph.nodes.synthetic import capture
from hairgraph.nodes.voxels import inside_mesh

VIEWS = ["front", "left", "right", "back", "top"]


@pytest.fixture(scope="module")
def shot(synthetic_head, small_groom):
    return capture(synthetic_head, small_groom.strands, small_groom.parting, width=648, height=486,
                   folder="", backend="numpy")


@pytest.fixture(scope="module")
def folder(shot, tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic_capture")
    for name, data in shot.files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    return root


def test_views_look_like_photographs(shot):
    cap = shot.capture
    assert [v.name for v in cap.views] == VIEWS
    for v in cap.views:
        px = v.image.pixels
        assert px.shape == (486, 648, 3) and v.image.colorspace == "sRGB"
        assert v.mask.shape == (486, 648) and 0.02 < v.mask.mean() < 0.6
        # hair is darker than the background, and textured (strands, not a flat fill)
        grey = px.mean(axis=2)
        background = np.median(grey[~v.mask])
        assert np.median(grey[v.mask]) < background
        assert grey[v.mask].std() > 0.02


def test_head_fills_the_frame(shot):
    for v in shot.capture.views:
        rows = np.flatnonzero(v.mask.any(axis=1) | (v.image.pixels.std(axis=2) > 0.05).any(axis=1))
        cols = np.flatnonzero(v.mask.any(axis=0))
        assert rows.max() - rows.min() > 0.6 * 486 or cols.max() - cols.min() > 0.6 * 648


def test_landmarks_project_where_expected(shot, synthetic_head):
    front = shot.capture.view("front")
    lm = front.landmarks
    for name in ["left_eye_outer", "right_eye_outer", "nose_tip", "left_mouth_corner", "chin"]:
        assert name in lm, name
        expected = front.camera.project(np.array([synthetic_head.landmarks[name]]))[0]
        assert np.allclose(lm[name], expected, atol=1e-9)
    # the subject's left eye is on the viewer's right; eyes above the nose above the mouth
    assert lm["left_eye_outer"][0] > lm["nose_tip"][0] > lm["right_eye_outer"][0]
    assert lm["left_eye_outer"][1] < lm["nose_tip"][1] < lm["left_mouth_corner"][1] < lm["chin"][1]
    assert abs(lm["nose_tip"][0] - (648 - 1) / 2) < 20
    # in the left view the face looks toward the image's left
    left = shot.capture.view("left")
    nose = left.camera.project(np.array([synthetic_head.landmarks["nose_tip"]]))[0]
    assert nose[0] < (648 - 1) / 2 - 50
    assert "right_eye_outer" not in left.landmarks  # hidden behind the head


def test_shell_encloses_hair_and_scalp(shot, small_groom, synthetic_head):
    shell = shot.capture.shell
    pts = small_groom.strands.points[::3]
    assert inside_mesh(shell, pts).all()
    scalp = synthetic_head.mesh.vertices[np.unique(synthetic_head.mesh.faces[synthetic_head.scalp_faces])]
    assert inside_mesh(shell, scalp + 0.5 * synthetic_head.mesh.normals[np.unique(
        synthetic_head.mesh.faces[synthetic_head.scalp_faces])]).all()


def test_parting_stroke_in_top_view(shot, small_groom):
    cap = shot.capture
    assert cap.parting_view == "top"
    top = cap.view("top")
    expected = top.camera.project(small_groom.parting.points)
    assert np.allclose(cap.parting_stroke, expected)
    # the parting runs down the middle of the top view, front (image top) to back
    assert np.abs(cap.parting_stroke[:, 0] - (648 - 1) / 2).max() < 10
    assert cap.parting_stroke[0, 1] < cap.parting_stroke[-1, 1]


def test_round_trip_through_capture_load(shot, folder):
    manifest = json.loads((folder / "capture.json").read_text())
    assert manifest["format"] == "hairgraph.capture/1"
    loaded = load_capture(folder)
    cap = shot.capture
    assert [v.name for v in loaded.views] == VIEWS
    for a, b in zip(cap.views, loaded.views):
        assert np.allclose(a.camera.K, b.camera.K) and np.allclose(a.camera.R, b.camera.R)
        assert np.allclose(a.camera.t, b.camera.t)
        assert np.abs(a.image.pixels - b.image.pixels).max() < 1e-6
        assert np.array_equal(a.mask, b.mask)
        assert a.landmarks.keys() == b.landmarks.keys()
    assert np.allclose(loaded.scalp_boundary, cap.scalp_boundary)
    assert np.allclose(loaded.parting_stroke, cap.parting_stroke)
    assert loaded.shell is not None and len(loaded.shell.faces) > 1000
    assert set(loaded.landmarks) == set(cap.landmarks)


def test_truth_usd_layout(folder, small_groom):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(folder / "truth" / "groom.usda"))
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Groom/Strands"))
    counts = np.array(curves.GetCurveVertexCountsAttr().Get())
    assert len(counts) == len(small_groom.strands)
    points = np.array(curves.GetPointsAttr().Get())
    # metres per unit 1.0 (contracts.md): mm / 1000
    assert np.allclose(points[:60] * 1000.0, small_groom.strands.points[:60], atol=1e-3)
    assert stage.GetPrimAtPath("/Groom/Head").IsValid()
    assert stage.GetPrimAtPath("/Groom/Follicles").IsValid()


def test_traces_and_noise(synthetic_head, small_groom, shot):
    out = capture(synthetic_head, small_groom.strands, small_groom.parting, width=160, height=120,
                  shell="traces", camera_noise_deg=0.5, camera_noise_mm=2.0, landmark_noise_px=1.0,
                  backend="numpy", seed=5)
    cap = out.capture
    assert cap.shell is None and len(cap.traces) > 10
    # traces lie ~1 cm apart in height, over the hair
    flat = [t for t in cap.traces if np.ptp(t[:, 1]) < 1e-6]  # horizontal sections
    heights = np.unique(np.round([t[0, 1] for t in flat], 3))
    gaps = np.diff(heights)
    assert len(heights) > 10 and np.allclose(gaps, 10.0 * np.maximum(np.round(gaps / 10.0), 1), atol=1e-3)
    sagittal = [t for t in cap.traces if np.ptp(t[:, 0]) < 1e-6]  # over the top of the head
    assert sagittal and min(t[:, 1].min() for t in sagittal) > 0
    assert len(flat) + len(sagittal) == len(cap.traces)
    knots = np.concatenate([np.linalg.norm(np.diff(t, axis=0), axis=1) for t in cap.traces])
    assert np.median(knots) == pytest.approx(5.0, rel=0.05)
    # the pose of the rendering cameras does not depend on the resolution: compare with the
    # noise-free capture at 648 x 486
    moved = [np.degrees(np.arccos(np.clip((np.trace(a.camera.R @ b.camera.R.T) - 1) / 2, -1, 1)))
             for a, b in zip(cap.views, shot.capture.views)]
    assert 0.05 < np.mean(moved) < 2.0
    assert "capture/traces.json" in out.files.names and "capture/truth/groom.usda" in out.files.names


def test_photographs_beyond_the_memory_budget_are_refused_before_rendering(synthetic_head, small_groom,
                                                                          monkeypatch):
    from hairgraph import NodeError

    monkeypatch.setenv("HAIRGRAPH_MEMORY_LIMIT", "2G")
    with pytest.raises(NodeError) as e:  # the schema's maximum: 16384 x 16384, about 38 GB
        capture(synthetic_head, small_groom.strands, small_groom.parting, width=16384, height=16384, folder="")
    assert e.value.input == "width" and "memory budget" in str(e.value)


def test_more_views_and_head_masks(synthetic_head, small_groom, shot, tmp_path):
    """views=8 / 12 add cameras by the five's framing rule (the five unchanged); head_masks
    gives each view the head's pixels outside the hair mask, written and read back."""
    from hairgraph.nodes.capture import write_capture
    from hairgraph.nodes.render import rasterize_mesh

    more = capture(synthetic_head, small_groom.strands, small_groom.parting, width=324, height=243, views=8,
                   head_masks=True, folder="", backend="numpy").capture
    names = [v.name for v in more.views]
    assert names == VIEWS + ["az45_el40", "az165_el40", "az285_el40"]
    five = capture(synthetic_head, small_groom.strands, small_groom.parting, width=324, height=243,
                   folder="", backend="numpy").capture
    for a, b in zip(five.views, more.views):  # the first five are the five
        np.testing.assert_array_equal(a.camera.R, b.camera.R)
        np.testing.assert_array_equal(a.image.pixels, b.image.pixels)
        assert a.head_mask is None
    up = more.view("az45_el40")
    centre = up.camera.center - 0.5 * (small_groom.strands.points.min(axis=0) + small_groom.strands.points.max(axis=0))
    elevation = np.degrees(np.arcsin(centre[1] / np.linalg.norm(centre)))
    assert abs(elevation - 40.0) < 1.0 and centre[0] > 0 and centre[2] > 0  # above, front-left
    for v in more.views:
        head = np.isfinite(rasterize_mesh(more.head, v.camera).depth)
        assert v.head_mask.shape == v.mask.shape and not np.any(v.head_mask & v.mask)
        np.testing.assert_array_equal(v.head_mask | v.mask, head | v.mask)
    front = more.view("front")
    assert 0.05 < front.head_mask.mean() < 0.6  # the face shows
    write_capture(more, tmp_path / "cap")
    loaded = load_capture(tmp_path / "cap")
    assert [v.name for v in loaded.views] == names
    for a, b in zip(more.views, loaded.views):
        np.testing.assert_array_equal(a.head_mask, b.head_mask)
    twelve = capture(synthetic_head, small_groom.strands, small_groom.parting, width=160, height=120, views=12,
                     folder="", backend="numpy").capture
    assert len(twelve.views) == 12 and twelve.views[-1].name == "az315_el0"
