"""flow.orient_strokes: strokes run away from the parting (§4.2), in the parting's own view and
in the others through the shell."""

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.flow._orient import densify_polyline, orient_strokes, parting_in_views
from hairgraph.nodes.types import Capture, Image, Strokes2D, View

from meshes import uv_sphere

RADIUS = 45.0
SIZE = 480
PARTING = np.array([[240.0, 170.0], [236.0, 230.0], [240.0, 300.0]])


@pytest.fixture(scope="module")
def scene():
    eyes = {"top": (0, 700, 0), "front": (0, 0, 700), "left": (700, 0, 0), "back": (0, 0, -700)}
    views = []
    for name, eye in eyes.items():
        up = (0, 0, -1) if name == "top" else (0, 1, 0)
        cam = look_at(eye, (0, 0, 0), up, focal_px=2400.0, width=SIZE, height=SIZE)
        views.append(View(name, Image(np.zeros((SIZE, SIZE, 1), np.float32)), cam))
    shell = uv_sphere(RADIUS, rings=64, segments=128)
    cap = Capture(tuple(views), shell, shell, None, np.zeros((0, 3)), "top", PARTING)
    return cap, shell


def analytic_parting(cap, name):
    """The parting in view ``name`` lifted onto the exact sphere (ray-sphere) and projected."""
    top = cap.view("top").camera
    px = densify_polyline(PARTING, 1.0)
    o, d = top.rays(px)
    b = (o * d).sum(axis=1)
    disc = b * b - ((o * o).sum(axis=1) - RADIUS ** 2)
    hit = disc > 0
    t = -b[hit] - np.sqrt(disc[hit])
    pts = o[hit] + t[:, None] * d[hit]
    return densify_polyline(cap.view(name).camera.project(pts), 0.5)


def radial_strokes(parting, rng, n=2000, min_distance=8.0, length=6.0):
    """Short straight strokes pointing away from the parting, stored in random point order.
    Returns the strokes' points (n * 7, 2), counts and their true outward directions."""
    from scipy.spatial import cKDTree

    tree = cKDTree(parting)
    centres, out = [], []
    while len(centres) < n:
        p = rng.uniform(20, SIZE - 20, (4 * n, 2))
        d, j = tree.query(p)
        ok = d >= min_distance
        centres.extend(p[ok])
        out.extend((p[ok] - parting[j[ok]]) / d[ok, None])
    c = np.array(centres[:n])
    u = np.array(out[:n])
    s = np.linspace(-length / 2, length / 2, 7)
    pts = c[:, None, :] + s[None, :, None] * u[:, None, :]
    flip = rng.random(n) < 0.5
    pts[flip] = pts[flip, ::-1]
    return pts.reshape(-1, 2).astype(np.float32), np.full(n, 7, np.int32), u


@pytest.mark.parametrize("name", ["top", "front", "left", "back"])
def test_radial_pattern_runs_away_from_the_parting(scene, name):
    cap, shell = scene
    parting = densify_polyline(PARTING, 0.5) if name == "top" else analytic_parting(cap, name)
    pts, counts, outward = radial_strokes(parting, np.random.default_rng(len(name)))
    strokes = Strokes2D((name,), pts, counts, np.zeros(len(counts), np.int32), np.ones(len(counts), np.float32))
    out = orient_strokes(strokes, cap, shell)
    assert out.oriented and np.array_equal(out.counts, counts)
    p = out.points.reshape(-1, 7, 2)
    ok = ((p[:, -1] - p[:, 0]) * outward).sum(axis=1) > 0
    assert ok.mean() >= 0.99
    # each stroke keeps its own points, in one of its two orders
    q = pts.reshape(-1, 7, 2)
    same = np.all(p == q, axis=(1, 2)) | np.all(p == q[:, ::-1], axis=(1, 2))
    assert same.all()


def test_parting_is_carried_through_the_shell(scene):
    cap, shell = scene
    carried = parting_in_views(cap, shell, ["front", "left"])
    from scipy.spatial import cKDTree

    for got, name in zip(carried, ["front", "left"]):
        truth = analytic_parting(cap, name)
        d, _ = cKDTree(truth).query(got)
        assert np.percentile(d, 95) < 1.5  # faceted sphere vs exact sphere, in pixels
        # hidden points count too: in the back view the parting is partly behind the shell's rim
    back = parting_in_views(cap, shell, ["back"])[0]
    assert len(back) > 50


def test_multi_view_strokes_and_errors(scene):
    cap, shell = scene
    rng = np.random.default_rng(9)
    parts = []
    for i, name in enumerate(["front", "top"]):
        parting = densify_polyline(PARTING, 0.5) if name == "top" else analytic_parting(cap, name)
        parts.append(radial_strokes(parting, rng, n=300) + (i,))
    pts = np.concatenate([p[0] for p in parts])
    counts = np.concatenate([p[1] for p in parts])
    outward = np.concatenate([p[2] for p in parts])
    vidx = np.concatenate([np.full(len(p[1]), p[3], np.int32) for p in parts])
    s = Strokes2D(("front", "top"), pts, counts, vidx, np.ones(len(counts), np.float32))
    out = orient_strokes(s, cap, shell)
    p = out.points.reshape(-1, 7, 2)
    assert (((p[:, -1] - p[:, 0]) * outward).sum(axis=1) > 0).mean() >= 0.99
    with pytest.raises(NodeError):
        orient_strokes(Strokes2D(("nope",), pts[:7], counts[:1], np.zeros(1, np.int32), np.ones(1, np.float32)),
                       cap, shell)
    with pytest.raises(NodeError):
        orient_strokes(s, cap, None)  # the front view needs the shell
    # only the parting's own view needs no shell
    top_only = Strokes2D(("top",), parts[1][0], parts[1][1], np.zeros(300, np.int32), np.ones(300, np.float32))
    assert orient_strokes(top_only, cap, None).oriented
    no_parting = Capture(cap.views, shell, shell, None, np.zeros((0, 3)), "top", np.zeros((0, 2)))
    with pytest.raises(NodeError):
        orient_strokes(top_only, no_parting, shell)
    # an empty stroke set stays empty, and oriented
    empty = Strokes2D(("top",), np.zeros((0, 2), np.float32), np.zeros(0, np.int32), np.zeros(0, np.int32),
                      np.zeros(0, np.float32))
    assert orient_strokes(empty, cap, shell).oriented
