"""The paper's chain (image.strokes) on pictures of known orientation, masks from the shell,
and its debug output."""

import json

import cv2
import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.image import polyline_tangents, strokes
from hairgraph.nodes.mesh import mesh_from_arrays
from hairgraph.nodes.types import Capture, Image, View


def stroke_accuracy(synth, picture, **params):
    gray, families = picture
    out = strokes(synth.single_view_capture(gray), mask_margin=0, debug=False, **params).strokes
    t = polyline_tangents(out.points, out.counts)
    err = synth.orientation_error(out.points[:, 0], out.points[:, 1], np.arctan2(t[:, 1], t[:, 0]), families)
    return float(np.mean(err < np.radians(10))), int(out.counts.sum())


@pytest.mark.parametrize("angle", [0.0, 0.35, 1.0, np.pi / 2, 2.3])
def test_parallel_lines_orientation(synth, angle):
    acc, n = stroke_accuracy(synth, synth.parallel_lines(angle=angle))
    assert n > 2000  # about one stroke pixel per line pixel
    assert acc >= 0.95


def test_arcs_orientation(synth):
    acc, n = stroke_accuracy(synth, synth.arcs())
    assert n > 2500 and acc >= 0.95


@pytest.mark.parametrize("a1,a2", [(0.3, 1.9), (0.0, 1.2), (0.5, 2.0)])
def test_crossings_orientation(synth, a1, a2):
    acc, n = stroke_accuracy(synth, synth.crossings(a1=a1, a2=a2))
    assert n > 2000 and acc >= 0.95


@pytest.mark.parametrize("thinning", ["zhang_suen", "guo_hall"])
def test_other_thinnings_and_corner_split(synth, thinning):
    """The OpenCV thinnings are options, a little less exact on crossings (measured with the
    corner split: Zhang-Suen 0.96, Guo-Hall 0.93 within 10 degrees, Hilditch 0.97)."""
    acc, _ = stroke_accuracy(synth, synth.crossings(), thinning=thinning, max_turn=60.0)
    assert acc >= 0.90


def test_noise_only_gives_few_long_strokes(synth):
    """Without hair, strokes are short and few pixels survive theta."""
    rng = np.random.default_rng(3)
    gray = (0.5 + rng.normal(0, 0.05, (120, 120))).astype(np.float32)
    lines, _ = synth.parallel_lines(shape=(120, 120), angle=0.7)
    noise = strokes(synth.single_view_capture(gray), debug=False).strokes
    hair = strokes(synth.single_view_capture(lines), debug=False).strokes
    assert noise.counts.mean() < hair.counts.mean() / 3


def test_debug_files_and_stats(synth):
    gray, _ = synth.parallel_lines(shape=(64, 80))
    mask = np.zeros((64, 80), bool)
    mask[8:56, 10:70] = True
    out = strokes(synth.single_view_capture(gray, mask, name="front"))
    names = set(out.debug.names)
    for f in ("mask.png", "edges.png", "binary.png", "thin.png", "split.png", "kept.png", "strokes.jpg", "stats.json"):
        assert f"seed/front/{f}" in names
    blobs = dict(out.debug.items())
    stats = json.loads(blobs["seed/front/stats.json"])
    assert stats["stroke_pixels"] == int(out.strokes.counts.sum())
    assert stats["mask_pixels"] == int(mask.sum())
    overlay = cv2.imdecode(np.frombuffer(blobs["seed/front/strokes.jpg"], np.uint8), cv2.IMREAD_COLOR)
    assert overlay.shape == (64, 80, 3)
    # strokes stay inside the (eroded) mask
    p = out.strokes.points.astype(int)
    assert mask[p[:, 1], p[:, 0]].all()
    # the fixed paper threshold is honoured
    fixed = strokes(synth.single_view_capture(gray, mask), threshold=40 / 255, debug=False)
    assert json.loads(dict(fixed.debug.items())["seed/front/stats.json"])["threshold_8bit"] == pytest.approx(40)


def box_mesh(lo, hi):
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = []
    for a, b, c, d in quads:
        f += [(a, b, c), (a, c, d)]
    f = np.array(f)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = (n * (tri.mean(1) - v.mean(0))).sum(1) < 0
    f[flip] = f[flip][:, ::-1]
    return mesh_from_arrays(v, f)


def test_mask_from_the_shell_silhouette(synth):
    gray, _ = synth.parallel_lines(shape=(120, 160), angle=0.4)
    cam = look_at((0, 0, 500), (0, 0, 0), (0, 1, 0), focal_px=400, width=160, height=120)
    shell = box_mesh((-60, -45, -40), (60, 45, 40))
    view = View("front", Image(gray[..., None]), cam)
    cap = Capture((view,), None, None, None, np.zeros((0, 3)), "front", np.zeros((0, 2)))
    with pytest.raises(NodeError):
        strokes(cap)  # no mask, no shell
    out = strokes(cap, shell, mask_margin=0)
    uv = cam.project(shell.vertices)
    u0, v0 = uv.min(axis=0)
    u1, v1 = uv.max(axis=0)
    p = out.strokes.points
    assert len(p) > 500
    assert (p[:, 0] >= u0 - 1).all() and (p[:, 0] <= u1 + 1).all()
    assert (p[:, 1] >= v0 - 1).all() and (p[:, 1] <= v1 + 1).all()
    mask_png = cv2.imdecode(np.frombuffer(dict(out.debug.items())["seed/front/mask.png"], np.uint8), cv2.IMREAD_GRAYSCALE)
    assert 0.2 < (mask_png > 0).mean() < 0.9


def test_gappy_coverage_masks_are_closed(synth):
    """Strand-coverage masks (hair pixels with gaps between strands) are closed first."""
    gray, _ = synth.parallel_lines(shape=(100, 120), angle=0.6)
    solid = np.zeros((100, 120), bool)
    solid[10:90, 10:110] = True
    gappy = solid & (np.random.default_rng(0).random(solid.shape) < 0.6)
    n_solid = strokes(synth.single_view_capture(gray, solid), debug=False).strokes.counts.sum()
    n_closed = strokes(synth.single_view_capture(gray, gappy), debug=False).strokes.counts.sum()
    n_raw = strokes(synth.single_view_capture(gray, gappy), mask_close=0, debug=False).strokes.counts.sum()
    assert n_closed > 0.9 * n_solid and n_raw < 0.5 * n_solid


def test_step_nodes_compose_to_the_chain(synth):
    """image.view -> prewitt_edges -> ptile_threshold -> thin -> remove_crossings ->
    remove_small_regions -> extract_strokes gives image.strokes' strokes of that view."""
    from hairgraph.nodes.image import (extract_strokes, merge_strokes, prewitt_edges, ptile_threshold,
                                       remove_crossings, remove_small_regions, thin, view)

    gray, _ = synth.arcs(shape=(90, 100))
    mask = np.zeros((90, 100), bool)
    mask[5:85, 8:95] = True
    cap = synth.single_view_capture(gray, mask, name="front")
    chain = strokes(cap, debug=False).strokes
    v = view(cap, name="front")
    e = prewitt_edges(v.image, v.mask).edges
    b = ptile_threshold(e).binary
    s = remove_small_regions(remove_crossings(thin(b).skeleton).binary).binary
    steps = extract_strokes(s, v.image, view="front").strokes
    assert steps.views == chain.views
    assert np.array_equal(steps.counts, chain.counts) and np.array_equal(steps.points, chain.points)
    both = merge_strokes(steps, chain)
    assert both.views == ("front",) and len(both.counts) == 2 * len(chain.counts)
    with pytest.raises(NodeError):
        view(cap, name="top")


def test_draw_strokes_colours_by_direction(synth):
    from hairgraph.nodes.image import draw_strokes
    from hairgraph.nodes.types import Strokes2D

    cap = synth.single_view_capture(np.zeros((30, 60), np.float32), name="top", parting=[[2, 2], [2, 28]])
    right = np.stack([np.arange(5, 55), np.full(50, 8)], axis=1)
    left = np.stack([np.arange(55, 5, -1), np.full(50, 20)], axis=1)
    pts = np.concatenate([right, left]).astype(np.float32)
    s = Strokes2D(("top",), pts, np.array([50, 50], np.int32), np.zeros(2, np.int32), np.ones(2, np.float32), True)
    files = draw_strokes(s, cap)
    assert files.names == ("draw/top.jpg",)
    bgr = cv2.imdecode(np.frombuffer(files.blobs[0], np.uint8), cv2.IMREAD_COLOR).astype(int)
    b, g, r = bgr[8, 20:40].mean(axis=0)
    assert r > g + 60 and r > b + 60  # toward +u: red (JPEG blurs the chroma of 1 px lines)
    b, g, r = bgr[20, 20:40].mean(axis=0)
    assert g > r + 60 and b > r + 60  # toward -u: cyan
    assert bgr[5:25, 2].mean() > 100 and bgr[5:25, 10].mean() < 30  # the parting in white
