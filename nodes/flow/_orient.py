"""Strokes run away from the parting (paper §4.2).

Hair flows radially from the parting. Each stroke gets the distance of its two end points to
the parting stroke in its own image, and runs from the nearer end to the farther one. The
parting is drawn on one view; for the others it is lifted onto the shell (pixel -> ray ->
the visible shell point, through the parting view's z-buffer) and projected through their
cameras. Every lifted point counts in every view, also where the shell hides it there: the
parting is a curve on the head, not something seen.
"""

from __future__ import annotations

import numpy as np

from hairgraph import Context, NodeError, node
from hairgraph.nodes.types import Capture, Mesh, Strokes2D

__all__ = ["orient_strokes", "parting_in_views", "parting_distance", "orient_by_parting", "densify_polyline"]


def densify_polyline(points: np.ndarray, step: float = 0.5, *, breaks: np.ndarray | None = None) -> np.ndarray:
    """Points along a 2D polyline no farther apart than ``step``. ``breaks`` (bool per
    segment) marks segments not to fill (gaps where the lifted parting missed the shell)."""
    p = np.asarray(points, np.float64).reshape(-1, 2)
    if len(p) < 2:
        return p
    seg = p[1:] - p[:-1]
    length = np.linalg.norm(seg, axis=1)
    n = np.maximum(np.ceil(length / step).astype(np.int64), 1)
    if breaks is not None:
        n = np.where(breaks, 1, n)
    k = np.repeat(np.arange(len(seg)), n)
    t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    out = p[k] + seg[k] * t[:, None]
    return np.vstack([out, p[-1:]])


def parting_in_views(capture: Capture, shell: Mesh | None, views: list[str] | None = None) -> list[np.ndarray]:
    """The parting as dense 2D points (K_i, 2) in each of ``views`` (names; default all views
    of ``capture``, in order): the drawn stroke in its own view, the stroke lifted onto
    ``shell`` and projected in the others. ``shell`` is only needed for the others."""
    try:
        pview = capture.view(capture.parting_view)
    except KeyError:
        raise NodeError(f"the parting is drawn on view {capture.parting_view!r}, which the capture does not have",
                        input="capture") from None
    stroke = np.asarray(capture.parting_stroke, np.float64).reshape(-1, 2)
    if len(stroke) == 0:
        raise NodeError("the capture has no parting stroke", input="capture")
    out = []
    lifted = None
    for name in (views if views is not None else [v.name for v in capture.views]):
        try:
            view = capture.view(name)
        except KeyError:
            raise NodeError(f"view {name!r} is not in the capture", input="capture") from None
        if view.name == pview.name:
            out.append(densify_polyline(stroke))
            continue
        if lifted is None:
            if shell is None:
                raise NodeError("a shell is needed to carry the parting into the other views", input="shell")
            from hairgraph.nodes.follicles import lift_stroke

            lifted = lift_stroke(shell, pview.camera, stroke)
            if len(lifted) == 0:
                raise NodeError(f"the parting stroke does not touch the shell in view {pview.name!r}", input="shell")
        uv = view.camera.project(lifted)
        ok = np.all(np.isfinite(uv), axis=1)
        if not ok.any():
            raise NodeError(f"the lifted parting lies behind camera {view.name!r}", input="capture")
        # fill only between consecutive lifted points (about a pixel apart in the parting view)
        idx = np.flatnonzero(ok)
        out.append(densify_polyline(uv[idx], breaks=np.diff(idx) > 1))
    return out


def parting_distance(points: np.ndarray, parting: np.ndarray) -> np.ndarray:
    """Distance (N,) of 2D points to the nearest of the dense parting points."""
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return np.zeros(0)
    d, _ = cKDTree(parting).query(np.asarray(points, np.float64), k=1)
    return d


def orient_by_parting(strokes: Strokes2D, partings: list[np.ndarray]) -> Strokes2D:
    """Reverse every stroke whose last point is nearer its view's parting than its first
    (ties keep the order). ``partings[i]`` holds dense 2D points of view ``strokes.views[i]``."""
    counts = np.asarray(strokes.counts, np.int64)
    off = np.concatenate([[0], np.cumsum(counts)])
    n = len(counts)
    if n == 0:
        return Strokes2D(strokes.views, strokes.points, strokes.counts, strokes.view_index, strokes.weights, True)
    first = strokes.points[off[:-1]]
    last = strokes.points[np.maximum(off[1:] - 1, off[:-1])]
    flip = np.zeros(n, bool)
    vi = np.asarray(strokes.view_index)
    for v in np.unique(vi):
        sel = np.flatnonzero(vi == v)
        part = partings[int(v)]
        d0 = parting_distance(first[sel], part)
        d1 = parting_distance(last[sel], part)
        flip[sel] = d1 < d0
    sid = np.repeat(np.arange(n), counts)
    j = np.arange(len(strokes.points)) - off[sid]
    src = np.where(flip[sid], off[sid + 1] - 1 - j, off[sid] + j)
    return Strokes2D(strokes.views, np.ascontiguousarray(strokes.points[src]), strokes.counts, strokes.view_index,
                     strokes.weights, True)


@node("flow.orient_strokes", version=1)
def orient_strokes(strokes: Strokes2D, capture: Capture, shell: Mesh, *, ctx: Context) -> Strokes2D:
    """Make every stroke run from the parting outward (paper §4.2).

    Parameters
    ----------
    strokes : Strokes2D
        2D strokes of the capture's views (e.g. from image.strokes or
        image.orientation_samples).
    capture : Capture
        Holds the parting stroke, drawn on the view ``parting_view``, and the cameras.
    shell : Mesh
        The hair shell, onto which the parting is lifted to carry it into the other views.

    Returns
    -------
    Strokes2D
        The same strokes, each reversed where needed so that it starts at its end nearer the
        parting (in its own image), with ``oriented = True``.

    Notes
    -----
    §4.2: hair flows radially from the parting; the stroke's direction is from the end point
    nearer the parting stroke to the farther one. In the parting's own view the drawn stroke
    is used; in the others, its pixels lifted onto the shell (first surface hit through the
    parting view's z-buffer) and projected, hidden or not.

    Examples
    --------
    >>> from hairgraph.nodes.types import Camera, Image, View
    >>> cam = Camera(np.eye(3), np.zeros(0), np.eye(3), np.zeros(3), 32, 32)
    >>> cap = Capture((View("top", Image(np.zeros((32, 32, 1), np.float32)), cam),), None, None, None,
    ...               np.zeros((0, 3)), "top", np.array([[16.0, 0.0], [16.0, 31.0]]))
    >>> s = Strokes2D(("top",), np.array([[30, 5], [20, 5]], np.float32), np.array([2], np.int32),
    ...               np.zeros(1, np.int32), np.ones(1, np.float32))
    >>> orient_strokes(s, cap, None).points.tolist()
    [[20.0, 5.0], [30.0, 5.0]]
    """
    names = [v.name for v in capture.views]
    for name in strokes.views:
        if name not in names:
            raise NodeError(f"strokes of view {name!r}, which the capture does not have", input="strokes")
    used = set(np.unique(np.asarray(strokes.view_index)).tolist())
    wanted = [name for i, name in enumerate(strokes.views) if i in used]
    dense = dict(zip(wanted, parting_in_views(capture, shell, wanted)))
    partings = [dense.get(name) for name in strokes.views]
    out = orient_by_parting(strokes, partings)
    flipped = int(np.sum(np.any(out.points != strokes.points, axis=1))) if len(strokes.points) else 0
    ctx.log.info("oriented %d strokes from the parting (%d points moved)", len(strokes.counts), flipped)
    return out
