import pathlib

import numpy as np
import pytest

from hairgraph import Files, NodeError
from hairgraph.nodes._imageio import read_pixels
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.render import contact_sheet, render_strands
from hairgraph.nodes.render import strands as render_node
from hairgraph.nodes.types import Capture, Image, Strands, View

from meshes import uv_sphere


def groom(n=150, points=12):
    rng = np.random.default_rng(3)
    u = rng.standard_normal((n * 4, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    u = u[u[:, 1] > 0.3][:n]
    pts = [u * 40.5 + k * 4.0 * (u + np.array([0, -1.5, 0])) for k in range(points)]
    pts = np.stack(pts, axis=1).reshape(-1, 3).astype(np.float32)
    return Strands(pts, np.full(len(u), points, np.int32), np.arange(len(u), dtype=np.int32),
                   np.ones(len(u), np.int32))


@pytest.fixture(scope="module")
def capture():
    head = uv_sphere(40.0, rings=16, segments=32)
    views = []
    for name, eye in (("front", (0, 0, 300)), ("left", (300, 0, 0)), ("top", (0, 300, 1))):
        cam = look_at(eye, (0, 0, 0), (0, 1, 0) if name != "top" else (0, 0, -1), focal_px=200, width=96,
                      height=72)
        photo = np.full((72, 96, 3), 0.5, np.float32)
        photo[:, :10] = 0.0  # a mark to find in the sheet
        views.append(View(name, Image(photo, "sRGB", f"{name}.png"), cam))
    return Capture(tuple(views), head, head, None, np.zeros((0, 3)), "top", np.zeros((0, 2)), {})


def decode(blob: bytes, suffix: str, tmp_path: pathlib.Path) -> tuple[np.ndarray, str]:
    p = tmp_path / f"img{suffix}"
    p.write_bytes(blob)
    return read_pixels(p)


def test_render_node_writes_one_srgb_png_per_view(capture, tmp_path):
    out = render_node(groom(), capture, capture.head, backend="numpy")
    assert out.images.names == ("renders/front.png", "renders/left.png", "renders/top.png")
    pixels, fmt = decode(dict(out.images.items())["renders/front.png"], ".png", tmp_path)
    assert fmt == "uint8" and pixels.shape == (72, 96, 3)
    # the PNG is the sRGB encoding of the linear render
    from hairgraph.nodes._imageio import linear_to_srgb

    lin = render_strands(groom(), capture.view("front").camera, head=capture.head, backend="numpy")
    np.testing.assert_allclose(pixels, np.clip(linear_to_srgb(lin[..., :3]), 0, 1), atol=0.6 / 255)


def test_render_node_exr_is_linear_rgba(capture, tmp_path):
    out = render_node(groom(), capture, capture.head, views=("left",), format="exr", backend="numpy")
    assert out.images.names == ("renders/left.exr",)
    pixels, fmt = decode(out.images.blobs[0], ".exr", tmp_path)
    assert fmt == "half" and pixels.shape == (72, 96, 4)
    lin = render_strands(groom(), capture.view("left").camera, head=capture.head, backend="numpy")
    np.testing.assert_allclose(pixels, lin, rtol=2e-3, atol=2e-3)


def test_render_node_rejects_unknown_views(capture):
    with pytest.raises(NodeError, match="back"):
        render_node(groom(), capture, views=("front", "back"), backend="numpy")


def test_render_node_rejects_non_finite_points_and_no_lights(capture):
    bad = groom()
    pts = bad.points.copy()
    pts[5, 1] = np.nan
    with pytest.raises(NodeError, match="finite"):
        render_node(Strands(pts, bad.counts, bad.follicle_ids, bad.layers), capture, backend="numpy")
    with pytest.raises(NodeError, match="lights"):
        render_node(groom(), capture, lights=(), backend="numpy")


def test_contact_sheet_lays_renders_beside_photos(capture, tmp_path):
    renders = render_node(groom(), capture, capture.head, backend="numpy").images
    sheet = contact_sheet(capture, renders, cell_height=72, labels=False)
    assert sheet.names == ("contact_sheet.png",)
    pixels, _ = decode(sheet.blobs[0], ".png", tmp_path)
    # three rows (views) of photo | gap | render, rows separated by 4 px
    assert pixels.shape == (3 * 72 + 2 * 4, 96 + 4 + 96, 3)
    front_photo = pixels[:72, :96]
    assert np.all(front_photo[:, :8] < 0.01) and abs(front_photo[:, 20:].mean() - 0.5) < 0.01
    rendered, _ = decode(dict(renders.items())["renders/front.png"], ".png", tmp_path)
    np.testing.assert_allclose(pixels[:72, 100:], rendered, atol=1.5 / 255)


def test_contact_sheet_with_reference_column_and_labels(capture, tmp_path):
    renders = render_node(groom(), capture, capture.head, views=("front", "top"), backend="numpy").images
    reference = Files.from_mapping({"truth/front.png": renders.blobs[0]})
    sheet = contact_sheet(capture, renders, reference, cell_height=144)
    pixels, _ = decode(sheet.blobs[0], ".png", tmp_path)
    assert pixels.shape == (2 * 144 + 4, 3 * 192 + 2 * 4, 3)
    # labels are drawn: the top-left of the first cell is no longer the plain photo
    assert pixels[:30, 10:120].max() > 0.9


def test_contact_sheet_needs_matching_renders(capture):
    with pytest.raises(NodeError, match="no render"):
        contact_sheet(capture, Files.from_mapping({"renders/back.png": b"x"}))


def test_render_node_uniform_widths_ignore_the_stored_ones(capture, tmp_path):
    import dataclasses

    plain = groom()
    thin = dataclasses.replace(plain, widths=np.full(len(plain.points), 0.01, np.float32))
    kw = dict(views=("front",), width_mm=0.6, backend="numpy")
    as_stored = render_node(thin, capture, None, **kw).images.blobs[0]
    uniform = render_node(thin, capture, None, widths="uniform", **kw).images.blobs[0]
    assert uniform == render_node(plain, capture, None, **kw).images.blobs[0]

    def hair_pixels(blob):
        pixels = decode(blob, ".png", tmp_path)[0]
        return int((np.abs(pixels - pixels[0, -1]).sum(axis=2) > 0.02).sum())  # corner: background

    assert hair_pixels(uniform) > 2 * hair_pixels(as_stored) > 0
