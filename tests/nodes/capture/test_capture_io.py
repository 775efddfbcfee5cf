"""Capture folders: write then load round trips, units and up axes, PnP views, image kinds."""

import dataclasses
import json

import numpy as np
import pytest

from hairgraph import Files, content_hash, node_spec
from hairgraph.nodes._imageio import srgb_to_linear, write_image
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.capture import capture_files, capture_schema, load, load_capture, write, write_capture
from hairgraph.nodes.mesh import clean_mesh, mesh_from_arrays, mesh_bytes
from hairgraph.nodes.types import Capture, Image, View

from meshes import uv_sphere

W, H = 96, 72
M = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # Z up -> Y up


def sphere(radius, center):
    """A small UV sphere as loading it gives it back (clean_mesh's normals)."""
    return clean_mesh(uv_sphere(radius, rings=8, segments=16, center=center))


def landmarks3d(n=12):
    d = np.random.default_rng(3).normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return {f"lm{i:02d}": (p * [70.0, 100.0, 90.0] + [0, 1600.0, 0]).tolist() for i, p in enumerate(d)}


def make_capture(*, traces=False, shell_center=(0.0, 1600.0, 0.0)) -> Capture:
    """A small capture in mm, Y up: 8-bit pixels (exact in PNG), masks, 2D landmarks."""
    rng = np.random.default_rng(0)
    head = sphere(80.0, center=(0.0, 1600.0, 0.0))
    lms = landmarks3d()
    X = np.array(list(lms.values()))
    target = np.array([0.0, 1600.0, 0.0])
    views = []
    for name, eye, up, dist in [("front", [0, 1600, 1200], [0, 1, 0], [-0.05, 0.01, 0.001, 0.0]),
                                ("top", [0, 2800, 30], [0, 0, -1], [])]:
        cam = look_at(eye, target, up, focal_px=160.0, width=W, height=H, dist=dist)
        # 8-bit values as OpenImageIO decodes them (k * float32(1/255))
        pixels = rng.integers(0, 256, (H, W, 3)).astype(np.float32) * np.float32(1 / 255)
        mask = rng.random((H, W)) < 0.3
        uv = cam.project(X)
        views.append(View(name, Image(pixels, "sRGB", f"{name}.png"), cam, mask,
                          {n: p.tolist() for n, p in zip(lms, uv)}))
    boundary = np.array([[60.0 * np.cos(a), 1660.0, 60.0 * np.sin(a)] for a in np.linspace(0, 2 * np.pi, 9)[:-1]])
    shell = None if traces else sphere(95.0, center=shell_center)
    tr = (tuple(np.c_[np.linspace(-50, 50, 5), np.full(5, 1690.0 + k), np.linspace(0, 20, 5) * k] for k in range(3))
          if traces else None)
    return Capture(tuple(views), head, shell, tr, boundary, "top", np.array([[40.5, 30.25], [50.0, 31.0], [60.0, 33.5]]),
                   lms)


def assert_same_capture(a: Capture, b: Capture, *, atol=1e-9):
    assert [v.name for v in a.views] == [v.name for v in b.views]
    for va, vb in zip(a.views, b.views):
        np.testing.assert_array_equal(va.image.pixels, vb.image.pixels)
        assert va.image.colorspace == vb.image.colorspace
        np.testing.assert_array_equal(va.mask, vb.mask)
        for f in ("K", "dist", "R", "t"):
            np.testing.assert_allclose(getattr(va.camera, f), getattr(vb.camera, f), atol=atol, err_msg=f)
        assert (va.camera.width, va.camera.height) == (vb.camera.width, vb.camera.height)
        assert va.landmarks.keys() == vb.landmarks.keys()
        for k in va.landmarks:
            np.testing.assert_allclose(va.landmarks[k], vb.landmarks[k], atol=atol)
    np.testing.assert_allclose(a.head.vertices, b.head.vertices, atol=atol)
    np.testing.assert_array_equal(a.head.faces, b.head.faces)
    assert (a.shell is None) == (b.shell is None) and (a.traces is None) == (b.traces is None)
    if a.shell is not None:
        np.testing.assert_allclose(a.shell.vertices, b.shell.vertices, atol=atol)
        np.testing.assert_array_equal(a.shell.faces, b.shell.faces)
    else:
        assert len(a.traces) == len(b.traces)
        for ta, tb in zip(a.traces, b.traces):
            np.testing.assert_allclose(ta, tb, atol=atol)
    np.testing.assert_allclose(a.scalp_boundary, b.scalp_boundary, atol=atol)
    assert a.parting_view == b.parting_view
    np.testing.assert_allclose(a.parting_stroke, b.parting_stroke, atol=atol)
    assert a.landmarks.keys() == b.landmarks.keys()
    for k in a.landmarks:
        np.testing.assert_allclose(a.landmarks[k], b.landmarks[k], atol=atol)


@pytest.mark.parametrize("traces", [False, True])
def test_write_then_load_round_trips_exactly(tmp_path, traces):
    cap = make_capture(traces=traces)
    write_capture(cap, tmp_path)
    back = load_capture(tmp_path)
    assert_same_capture(cap, back, atol=0)
    # and again: loading what was loaded and written gives the same bytes and content hash
    files = capture_files(back)
    assert files == capture_files(load_capture(write_capture(back, tmp_path / "again")))
    assert content_hash(load_capture(tmp_path / "again")) == content_hash(back)


@pytest.mark.parametrize("image_format, mesh_format", [("tif", "ply"), ("exr", "off")])
def test_other_formats_round_trip(tmp_path, image_format, mesh_format):
    cap = make_capture()
    write_capture(cap, tmp_path, image_format=image_format, mesh_format=mesh_format)
    doc = json.loads((tmp_path / "capture.json").read_text())
    assert doc["head_mesh"] == f"head.{mesh_format}"
    assert doc["views"][0]["image"].endswith("." + image_format)
    back = load_capture(tmp_path)
    for va, vb in zip(cap.views, back.views):
        # EXR holds linear values: the same colours as the sRGB photograph
        expected = srgb_to_linear(va.image.pixels) if image_format == "exr" else va.image.pixels
        np.testing.assert_allclose(vb.image.pixels, expected, atol=1e-6)
        assert vb.image.colorspace == ("linear" if image_format == "exr" else "sRGB")
    # a linear image is stored as float EXR whatever the format, and comes back exactly
    lin = dataclasses.replace(cap.views[0], image=Image(cap.views[0].image.pixels ** 2.2, "linear"))
    cap2 = dataclasses.replace(cap, views=(lin, cap.views[1]))
    back2 = load_capture(write_capture(cap2, tmp_path / "linear", image_format=image_format))
    assert back2.views[0].image.source == "front.exr" and back2.views[0].image.colorspace == "linear"
    np.testing.assert_array_equal(back2.views[0].image.pixels, lin.image.pixels)


def test_z_up_centimetre_capture_is_converted(tmp_path):
    """A capture written by hand in cm, Z up (head facing -Y), loads as the mm, Y-up one."""
    cap = make_capture()
    ref = tmp_path / "ref"
    write_capture(cap, ref)
    doc = json.loads((ref / "capture.json").read_text())
    to_file = lambda p: (np.asarray(p) @ M / 10.0).tolist()  # noqa: E731  (inverse of the loader's map)
    zcm = tmp_path / "zcm"
    zcm.mkdir()
    doc.update(units="cm", up_axis="Z", scalp_boundary=to_file(doc["scalp_boundary"]),
               landmarks={k: to_file(v) for k, v in doc["landmarks"].items()})
    for name in ("head", "shell"):
        m = getattr(cap, name)
        (zcm / f"{name}.obj").write_bytes(mesh_bytes(mesh_from_arrays(to_file(m.vertices), m.faces), ".obj"))
    for v in doc["views"]:
        for key in ("image", "mask"):
            (zcm / v[key]).write_bytes((ref / v[key]).read_bytes())
        R, t = np.array(v["camera"]["R"]), np.array(v["camera"]["t"])
        v["camera"]["R"] = (R @ M).tolist()
        v["camera"]["t"] = (t / 10.0).tolist()
    (zcm / "capture.json").write_text(json.dumps(doc))
    back = load_capture(zcm)
    assert_same_capture(cap, back, atol=1e-9)
    # the cameras see the world as before
    X = np.array(list(cap.landmarks.values()))
    for va, vb in zip(cap.views, back.views):
        np.testing.assert_allclose(vb.camera.project(np.array(list(back.landmarks.values()))), va.camera.project(X),
                                   atol=1e-7)


@pytest.mark.parametrize("units, up_axis", [("mm", "Y"), ("m", "Z")])
def test_view_with_intrinsics_and_landmarks_gets_its_pose_by_pnp(tmp_path, units, up_axis):
    cap = make_capture()
    write_capture(cap, tmp_path)
    doc = json.loads((tmp_path / "capture.json").read_text())
    scale = {"mm": 1.0, "m": 1000.0}[units]
    if up_axis == "Z":  # rewrite the geometry in the file's frame; the meshes are not used by PnP
        conv = lambda p: (np.asarray(p) @ M / scale).tolist()  # noqa: E731
        doc.update(units=units, up_axis=up_axis, scalp_boundary=conv(doc["scalp_boundary"]),
                   landmarks={k: conv(v) for k, v in doc["landmarks"].items()})
        doc["views"][1]["camera"]["R"] = (np.array(doc["views"][1]["camera"]["R"]) @ M).tolist()
        doc["views"][1]["camera"]["t"] = (np.array(doc["views"][1]["camera"]["t"]) / scale).tolist()
    cam = doc["views"][0]["camera"]
    del cam["R"], cam["t"]
    (tmp_path / "capture.json").write_text(json.dumps(doc))
    back = load_capture(tmp_path, clean=False)
    truth = cap.views[0].camera
    solved = back.views[0].camera
    np.testing.assert_allclose(solved.center, truth.center, atol=1e-6)
    np.testing.assert_allclose(solved.R, truth.R, atol=1e-9)


def test_image_kinds_and_mask_rule(tmp_path):
    cap = make_capture()
    write_capture(cap, tmp_path)
    doc = json.loads((tmp_path / "capture.json").read_text())
    grey16 = (np.arange(H * W).reshape(H, W) % 65536 / 65535.0).astype(np.float32)
    write_image(tmp_path / "grey16.png", grey16, dtype="uint16")
    rgba = np.random.default_rng(1).random((H, W, 4)).astype(np.float32)
    write_image(tmp_path / "rgba.exr", rgba, dtype="float")
    mask = np.zeros((H, W, 4), np.float32)
    mask[10:20, 5:9, 1] = 0.2  # any non-zero colour channel is hair
    mask[..., 3] = 1.0  # an opaque alpha channel is not
    write_image(tmp_path / "rgba_mask.png", mask)
    doc["views"][0]["image"], doc["views"][1]["image"] = "grey16.png", "rgba.exr"
    doc["views"][0]["mask"] = "rgba_mask.png"
    (tmp_path / "capture.json").write_text(json.dumps(doc))
    back = load_capture(tmp_path)
    g = back.views[0].image
    assert g.pixels.shape == (H, W, 1) and g.colorspace == "sRGB" and g.source == "grey16.png"
    np.testing.assert_allclose(g.pixels[..., 0], grey16, atol=1e-7)
    e = back.views[1].image
    assert e.pixels.shape == (H, W, 4) and e.colorspace == "linear"
    np.testing.assert_array_equal(e.pixels, rgba)
    assert back.views[0].mask.dtype == bool and back.views[0].mask.sum() == 40


def test_nodes(tmp_path):
    cap = make_capture()
    files = write(cap)
    assert isinstance(files, Files) and "capture.json" in files.names
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    out = load(path=str(tmp_path))
    assert_same_capture(cap, out.capture, atol=0)
    assert out.head is out.capture.head
    assert out.scalp_boundary.closed and out.scalp_boundary.points.shape == (8, 3)
    assert set(node_spec("capture.load").outputs) == {"capture", "head", "scalp_boundary"}
    assert node_spec("capture.load").params["path"].path_kind == "folder"


def test_unpack_gives_what_load_gives():
    from hairgraph.nodes.capture import unpack

    cap = make_capture()
    out = unpack(cap)
    assert out.capture is cap and out.head is cap.head
    assert out.scalp_boundary.closed
    np.testing.assert_array_equal(out.scalp_boundary.points, cap.scalp_boundary)
    assert node_spec("capture.unpack").outputs.keys() == node_spec("capture.load").outputs.keys()


def test_schema_file_is_the_one_the_loader_uses():
    import pathlib

    import jsonschema

    repo = pathlib.Path(__file__).resolve().parents[3]
    assert json.loads((repo / "schemas" / "capture.schema.json").read_text()) == capture_schema()
    jsonschema.Draft202012Validator.check_schema(capture_schema())


def test_given_cameras_are_checked_against_the_landmarks(tmp_path, caplog):
    import logging

    from hairgraph import Context

    cap = make_capture()
    write_capture(cap, tmp_path)
    with caplog.at_level(logging.INFO, logger="hairgraph.node"):
        load_capture(tmp_path, ctx=Context())
    assert "view front: the given camera reprojects 12 landmarks with an RMS error of 0.000 px" in caplog.text
    edit = json.loads((tmp_path / "capture.json").read_text())
    edit["views"][0]["camera"]["t"][0] += 50.0  # 50 mm off: several pixels
    (tmp_path / "capture.json").write_text(json.dumps(edit))
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="hairgraph.node"):
        load_capture(tmp_path, ctx=Context())
    assert any(r.levelno == logging.WARNING and "view front" in r.getMessage() for r in caplog.records)
