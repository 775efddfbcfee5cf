"""End to end on a rendered synthetic capture with known strands: image.strokes (inside the
capture's masks, or the shell's silhouettes) and flow.orient_strokes, and the Gabor path,
against the true strands projected into each view."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

from hairgraph.nodes.image import gabor_orientation, orientation_samples, polyline_tangents, strokes

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def rendered():
    from hairgraph.nodes.synthetic import capture, groom, head

    h = head(triangles=12000).head
    g = groom(h, count=2500, points=60, length=220.0, waviness=3.0, seed=3)
    cap = capture(h, g.strands, g.parting, width=864, height=648, backend="numpy").capture
    return cap, g.strands


def true_directions(strands, camera):
    """Front-most true strand segment per pixel in a view: 2D midpoints and root-to-tip
    directions, leaving out segments foreshortened by more than 60 degrees."""
    off = strands.offsets
    p = strands.points.astype(np.float64)
    last = np.zeros(len(p), bool)
    last[off[1:] - 1] = True
    i = np.flatnonzero(~last)
    a, b = p[i], p[i + 1]
    a2, b2 = camera.project(a), camera.project(b)
    dc = camera.to_camera(b) - camera.to_camera(a)
    ok = np.all(np.isfinite(a2) & np.isfinite(b2), axis=1)
    ok &= np.abs(dc[:, 2]) < 0.5 * np.linalg.norm(dc, axis=1)
    mid, d, z = 0.5 * (a2 + b2)[ok], (b2 - a2)[ok], camera.to_camera(0.5 * (a + b))[ok, 2]
    px = np.rint(mid).astype(np.int64)
    key = px[:, 1] * 1_000_000 + px[:, 0]
    order = np.lexsort((z, key))
    first = np.r_[True, key[order][1:] != key[order][:-1]]
    sel = order[first]
    return mid[sel], d[sel] / np.linalg.norm(d[sel], axis=1, keepdims=True)


def agreement(cap, strands, st):
    """Per view: (unsigned share within 20 degrees, signed share pointing root to tip) of the
    oriented stroke points that lie within 1.5 px of a true strand."""
    t = polyline_tangents(st.points, st.counts)
    sid = np.repeat(np.arange(len(st.counts)), st.counts)
    out = {}
    for vi, name in enumerate(st.views):
        mid, d = true_directions(strands, cap.view(name).camera)
        sel = st.view_index[sid] == vi
        dist, j = cKDTree(mid).query(st.points[sel])
        c = (t[sel] * d[j]).sum(axis=1)[dist < 1.5]
        out[name] = (float(np.mean(np.abs(c) > np.cos(np.radians(20)))), float(np.mean(c > 0)))
    return out


@pytest.mark.parametrize("masks", ["capture", "shell"])
def test_strokes_and_samples_follow_the_true_strands(rendered, masks):
    from hairgraph.nodes.flow._orient import orient_strokes

    cap, truth = rendered
    if masks == "shell":  # no masks: the shell's silhouettes
        cap = dataclasses.replace(cap, views=tuple(dataclasses.replace(v, mask=None) for v in cap.views))
    st = orient_strokes(strokes(cap, debug=False).strokes, cap, cap.shell)
    om = gabor_orientation(cap, orientations=32, debug=False).orientation
    sm = orientation_samples(om, cap, debug=False).samples
    # measured (unsigned within 20 deg / signed), capture masks: strokes 0.60-0.77 / 0.92-1.00,
    # samples 0.58-0.78 / 0.97-1.00; shell silhouettes: strokes 0.62-0.75 / 0.94-1.00. The truth
    # is approximate (front-most segment per pixel, no head occlusion), so unsigned stays low.
    for label, result in (("strokes", agreement(cap, truth, st)), ("samples", agreement(cap, truth, sm))):
        print(f"\n{masks} masks, {label}: " + ", ".join(f"{v} {u:.2f}/{s:.2f}" for v, (u, s) in result.items()))
        for view, (unsigned, signed) in result.items():
            assert unsigned > 0.45, (label, view)
            assert signed > 0.9, (label, view)
