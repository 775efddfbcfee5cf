"""Glue for building the paper's chain from the single-step nodes in a graph: one view's
photograph and hair mask as Images, strokes of several views merged into one set, and any
strokes drawn over the photographs."""

from __future__ import annotations

from typing import Annotated, NamedTuple

import numpy as np

from hairgraph import Context, Files, NodeError, Range, node
from hairgraph.nodes.types import Capture, Image, Mesh, Strokes2D

from ._mask import mask_image, view_hair_mask

__all__ = ["ViewOutputs", "view", "merge_strokes", "draw_strokes"]


class ViewOutputs(NamedTuple):
    image: Image
    mask: Image


@node("image.view", version=1)
def view(capture: Capture, shell: Mesh | None = None, *, name: str = "front",
         mask_close: Annotated[int, Range(0, None)] = 3, ctx: Context) -> ViewOutputs:
    """One view's photograph and hair mask, for the single-step nodes.

    Parameters
    ----------
    capture : Capture
        The capture.
    shell : Mesh | None
        Hair shell whose silhouette is the mask when the view has none (default: the
        capture's shell).
    name : str
        The view's name (``front``, ``left``, ``right``, ``back``, ``top``...).
    mask_close : int
        Radius (pixels) of the closing of the capture's mask (as image.strokes does).

    Returns
    -------
    ViewOutputs
        ``image``: the photograph (its ``source`` is the view name); ``mask``: the hair mask as
        a single-channel 0/1 Image.

    Notes
    -----
    With image.prewitt_edges, image.ptile_threshold, image.thin, image.remove_crossings,
    image.remove_small_regions and image.extract_strokes (``view`` = the same name) this is
    image.strokes for one view, each step replaceable.

    Examples
    --------
    >>> from hairgraph.nodes.types import Camera, View
    >>> cam = Camera(np.eye(3), np.zeros(0), np.eye(3), np.zeros(3), 8, 8)
    >>> cap = Capture((View("top", Image(np.zeros((8, 8, 1), np.float32)), cam, np.ones((8, 8), bool)),),
    ...               None, None, None, np.zeros((0, 3)), "top", np.zeros((0, 2)))
    >>> view(cap, name="top").mask.pixels.shape
    (8, 8, 1)
    """
    try:
        v = capture.view(name)
    except KeyError:
        raise NodeError(f"the capture has no view {name!r} (it has {[x.name for x in capture.views]})",
                        input="name") from None
    mask = view_hair_mask(v, shell if shell is not None else capture.shell, close=mask_close)
    img = Image(v.image.pixels, v.image.colorspace, v.name)
    return ViewOutputs(img, mask_image(mask, v.name))


@node("image.merge_strokes", version=1)
def merge_strokes(first: Strokes2D, second: Strokes2D, *, ctx: Context) -> Strokes2D:
    """Strokes of two sets in one (views united by name; chain it to merge more).

    Parameters
    ----------
    first : Strokes2D
        Strokes of some views.
    second : Strokes2D
        Strokes of other (or the same) views, appended after ``first``'s.

    Returns
    -------
    Strokes2D
        All strokes; ``views`` lists ``first``'s views then the new ones of ``second``;
        ``oriented`` only if both were.

    Notes
    -----
    For graphs that run the single-step nodes per view (image.extract_strokes gives one view).

    Examples
    --------
    >>> a = Strokes2D(("front",), np.zeros((2, 2), np.float32), np.array([2], np.int32),
    ...               np.zeros(1, np.int32), np.ones(1, np.float32))
    >>> b = Strokes2D(("top",), np.ones((3, 2), np.float32), np.array([3], np.int32),
    ...               np.zeros(1, np.int32), np.ones(1, np.float32))
    >>> m = merge_strokes(a, b)
    >>> m.views, m.view_index.tolist(), m.counts.tolist()
    (('front', 'top'), [0, 1], [2, 3])
    """
    views = list(first.views)
    for name in second.views:
        if name not in views:
            views.append(name)
    remap = np.array([views.index(n) for n in second.views], np.int32)
    vi2 = remap[np.asarray(second.view_index, np.int64)] if len(second.counts) else np.zeros(0, np.int32)
    return Strokes2D(tuple(views),
                     np.concatenate([first.points, second.points]).astype(np.float32),
                     np.concatenate([first.counts, second.counts]).astype(np.int32),
                     np.concatenate([first.view_index, vi2]).astype(np.int32),
                     np.concatenate([first.weights, second.weights]).astype(np.float32),
                     bool(first.oriented and second.oriented))


@node("image.draw_strokes", version=1)
def draw_strokes(strokes: Strokes2D, capture: Capture, *, ctx: Context) -> Files:
    """Strokes coloured by direction over each view's photograph (a debug picture).

    Parameters
    ----------
    strokes : Strokes2D
        Strokes or samples, e.g. from flow.orient_strokes or image.orientation_samples.
    capture : Capture
        The photographs the strokes were found in.

    Returns
    -------
    Files
        ``draw/<view>.jpg`` per view. Oriented strokes: hue = direction of travel (red =
        toward +u, i.e. right; yellow-green = down; cyan = left; violet = up); unoriented:
        hue = twice the angle (red = horizontal, cyan = vertical).

    Notes
    -----
    Tangents are least-squares slopes over four points on either side (two-point samples:
    their own direction). The parting stroke is drawn in white in its own view.

    Examples
    --------
    >>> from hairgraph.nodes.types import Camera, View
    >>> cam = Camera(np.eye(3), np.zeros(0), np.eye(3), np.zeros(3), 8, 8)
    >>> cap = Capture((View("top", Image(np.zeros((8, 8, 1), np.float32)), cam),), None, None, None,
    ...               np.zeros((0, 3)), "top", np.zeros((0, 2)))
    >>> s = Strokes2D(("top",), np.array([[1, 1], [5, 1]], np.float32), np.array([2], np.int32),
    ...               np.zeros(1, np.int32), np.ones(1, np.float32), True)
    >>> draw_strokes(s, cap).names
    ('draw/top.jpg',)
    """
    import cv2

    from . import _debug
    from ._extract import polyline_tangents
    from ._mask import display_gray

    tangents = polyline_tangents(strokes.points, strokes.counts)
    sid = np.repeat(np.arange(len(strokes.counts)), strokes.counts)
    files = {}
    for i, name in enumerate(strokes.views):
        try:
            v = capture.view(name)
        except KeyError:
            raise NodeError(f"strokes of view {name!r}, which the capture does not have", input="strokes") from None
        sel = strokes.view_index[sid] == i if len(sid) else np.zeros(0, bool)
        over = _debug.stroke_overlay(strokes.points[sel], tangents[sel], (v.image.height, v.image.width),
                                     oriented=strokes.oriented, photo=display_gray(v.image))
        if name == capture.parting_view and len(capture.parting_stroke) > 1:
            poly = np.rint(np.asarray(capture.parting_stroke, np.float64) * 16).astype(np.int32)
            cv2.polylines(over, [poly], False, (1.0, 1.0, 1.0), 1, cv2.LINE_AA, 4)
        files[f"draw/{name}.jpg"] = _debug.encode_jpeg(over)
    return Files.from_mapping(files)
