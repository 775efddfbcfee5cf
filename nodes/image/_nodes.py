"""Nodes of the paper's 2D stroke extraction (§4.1): each step alone on one Image, and the
chain over every view of a capture."""

from __future__ import annotations

import json
from typing import Annotated, Literal, NamedTuple

import numpy as np

from hairgraph import Context, Files, NodeError, Range, node
from hairgraph.nodes.types import Capture, Image, Mesh, Strokes2D

from . import _debug
from ._mask import display_gray, image_mask, mask_image, view_hair_mask

__all__ = [
    "EdgeOutputs", "BinaryOutputs", "SkeletonOutputs", "StrokeOutputs",
    "prewitt_edges", "ptile_threshold", "thin", "remove_crossings", "remove_small_regions",
    "extract_strokes", "strokes",
]

Thinning = Literal["hilditch", "zhang_suen", "guo_hall"]

# the paper's defaults, shared by the step nodes and the chain
DEFAULT_TOLERANCE = 0.1
DEFAULT_MARGIN = 2
DEFAULT_CLOSE = 3
DEFAULT_FRACTION = 0.5
DEFAULT_THETA = 5


class EdgeOutputs(NamedTuple):
    edges: Image
    debug: Files


class BinaryOutputs(NamedTuple):
    binary: Image
    debug: Files


class SkeletonOutputs(NamedTuple):
    skeleton: Image
    debug: Files


class StrokeOutputs(NamedTuple):
    strokes: Strokes2D
    debug: Files


def _binary_of(img: Image, name: str) -> np.ndarray:
    p = img.pixels
    if p.ndim != 3 or p.shape[2] != 1:
        raise NodeError(f"{name} must be a single-channel binary Image, got {p.shape[2]} channels", input=name)
    return p[..., 0] != 0


def _stem(img: Image, fallback: str) -> str:
    src = img.source.rsplit("/", 1)[-1]
    return src.rsplit(".", 1)[0] if src else fallback


@node("image.prewitt_edges", version=1)
def prewitt_edges(image: Image, mask: Image | None = None, *,
                  tolerance: Annotated[float, Range(0.0, 1.0)] = DEFAULT_TOLERANCE,
                  one_sided: bool = True,
                  mask_margin: Annotated[int, Range(0, None)] = DEFAULT_MARGIN,
                  ctx: Context) -> EdgeOutputs:
    """One-sided Prewitt edge magnitude of a photograph (paper §4.1, eq 1-2).

    Parameters
    ----------
    image : Image
        The photograph (grey or colour; its luminance is used, sRGB-encoded as photographs
        store it; linear images are encoded first).
    mask : Image | None
        Hair mask (non-zero = hair); the edges are zero outside it.
    tolerance : float
        What "f ~ 0" means: a derivative whose magnitude is at most ``tolerance`` times the
        edge magnitude (an angular band of about ``tolerance`` radians).
    one_sided : bool
        Keep only one edge of each hair (the paper's four conditions); off gives the plain
        magnitude of eq (2).
    mask_margin : int
        Pixels the mask is shrunk by, so the silhouette's own contrast is not taken for hair.

    Returns
    -------
    EdgeOutputs
        ``edges``: single-channel float Image of I (eq 2) where kept, else 0. Values are on the
        paper's scale divided by 255 (t = 40 on 8-bit photos is 40 / 255 here).
        ``debug``: ``edges/<name>.png``.

    Notes
    -----
    f_x and f_y are the correlations with h_x = [[-1, 0, 1]] x 3 and h_y = h_x^T (eq 1).
    I is kept where (f_x > 0, f_y > 0), (f_x > 0, f_y < 0), (f_x ~ 0, f_y < 0) or
    (f_x > 0, f_y ~ 0): a half-plane of gradient directions, so exactly one of the two
    opposite edges of a hair survives.

    Examples
    --------
    >>> img = Image(np.zeros((32, 32, 1), np.float32))
    >>> prewitt_edges(img).edges.pixels.shape
    (32, 32, 1)
    """
    from ._seed import edges_of

    gray = display_gray(image)
    m = image_mask(mask, gray.shape)
    e = edges_of(gray, m, tolerance=tolerance, one_sided=one_sided, mask_margin=mask_margin)
    name = _stem(image, "image")
    debug = Files.from_mapping({f"edges/{name}.png": _debug.gray_png(e)})
    return EdgeOutputs(Image(e[..., None], "linear", image.source), debug)


@node("image.ptile_threshold", version=1)
def ptile_threshold(edges: Image, *, fraction: Annotated[float, Range(0.0, 1.0, exclusive_min=True)] = DEFAULT_FRACTION,
                    threshold: Annotated[float | None, Range(0.0, None)] = None, ctx: Context) -> BinaryOutputs:
    """Binarise an edge image with the P-tile threshold (paper §4.1, eq 3-4).

    Parameters
    ----------
    edges : Image
        Single-channel edge magnitudes (zero = no edge), e.g. from image.prewitt_edges.
    fraction : float
        P: the fraction of the non-zero pixels that end up set (eq 4).
    threshold : float | None
        A fixed t instead of the P-tile (the paper's t = 40 on 8-bit photos is 40 / 255 on the
        scale of image.prewitt_edges).

    Returns
    -------
    BinaryOutputs
        ``binary``: float 0/1 single-channel Image, 1 where edges >= t (eq 3).
        ``debug``: ``threshold/<name>.png`` and ``threshold/<name>.json`` (t and counts).

    Notes
    -----
    With K pixels, R of them non-zero and frequencies P_i, t satisfies
    sum_{i >= t} K P_i / R = P (eq 4): t is the ceil(P R)-th largest non-zero value.

    Examples
    --------
    >>> e = Image(np.arange(1, 101, dtype=np.float32).reshape(10, 10, 1))
    >>> int(ptile_threshold(e, fraction=0.2).binary.pixels.sum())
    20
    """
    from ._seed import binarize

    e = edges.pixels
    if e.shape[2] != 1:
        raise NodeError("edges must be a single-channel Image", input="edges")
    b, t = binarize(e[..., 0], fraction=fraction, threshold=threshold)
    ctx.log.info("threshold t = %.5f (%d of %d non-zero pixels set)", t, int(b.sum()), int((e > 0).sum()))
    name = _stem(edges, "image")
    info = {"threshold": t, "threshold_8bit": t * 255.0, "nonzero": int((e > 0).sum()), "set": int(b.sum()),
            "fraction": None if threshold is not None else fraction}
    debug = Files.from_mapping({f"threshold/{name}.png": _debug.binary_png(b),
                                f"threshold/{name}.json": json.dumps(info, indent=1).encode()})
    return BinaryOutputs(mask_image(b, edges.source), debug)


@node("image.thin", version=1)
def thin(binary: Image, *, method: Thinning = "hilditch", one_pixel: bool = True, ctx: Context) -> SkeletonOutputs:
    """Thin a binary image to one-pixel-wide lines (paper §4.1: Hilditch's algorithm).

    Parameters
    ----------
    binary : Image
        Single-channel binary Image (non-zero = set).
    method : str
        ``hilditch`` (the paper; exact sequential semantics, vectorised), or OpenCV
        ximgproc's ``zhang_suen`` or ``guo_hall``.
    one_pixel : bool
        For the OpenCV methods, remove their redundant staircase pixels with a Hilditch pass,
        so every line pixel has at most two 8-neighbours (as crossing removal, eq 5, expects).

    Returns
    -------
    SkeletonOutputs
        ``skeleton``: float 0/1 single-channel Image; ``debug``: ``thin/<name>.png``.

    Notes
    -----
    Hilditch's six conditions (border point, not an end point, not isolated, connectivity
    number 1, two-pixel-wide lines kept) are evaluated with lookup tables; the raster-scan
    order is honoured exactly (see ``hairgraph.nodes.image._thin``).

    Examples
    --------
    >>> b = np.zeros((9, 20, 1), np.float32); b[3:6, 2:18] = 1
    >>> sk = thin(Image(b)).skeleton.pixels[..., 0]
    >>> int(sk.sum(axis=0)[4:16].max())
    1
    """
    from ._seed import thin_binary

    b = _binary_of(binary, "binary")
    s = thin_binary(b, method, one_pixel=one_pixel)
    name = _stem(binary, "image")
    return SkeletonOutputs(mask_image(s, binary.source), Files.from_mapping({f"thin/{name}.png": _debug.binary_png(s)}))


@node("image.remove_crossings", version=1)
def remove_crossings(binary: Image, *, ctx: Context) -> BinaryOutputs:
    """Split strokes at junctions (paper §4.1, eq 5).

    Parameters
    ----------
    binary : Image
        A thinned single-channel binary Image.

    Returns
    -------
    BinaryOutputs
        ``binary``: the image with every set pixel cleared whose 3 x 3 sum exceeds 3 (it
        has three or more set neighbours); ``debug``: ``crossings/<name>.png``.

    Notes
    -----
    g(i, j) = 0 where g(i, j) = 1 and sum_{k,l = -1..1} g(i + k, j + l) > 3 (eq 5), evaluated
    on the input at once. Afterwards no pixel has more than two neighbours.

    Examples
    --------
    >>> b = np.zeros((9, 9, 1), np.float32); b[4, :] = 1; b[:, 4] = 1
    >>> int(remove_crossings(Image(b)).binary.pixels.sum())  # the centre and its 4 neighbours go
    12
    """
    from ._extract import remove_crossings as split

    b = _binary_of(binary, "binary")
    out = split(b)
    name = _stem(binary, "image")
    debug = Files.from_mapping({f"crossings/{name}.png": _debug.binary_png(out)})
    return BinaryOutputs(mask_image(out, binary.source), debug)


@node("image.remove_small_regions", version=1)
def remove_small_regions(binary: Image, *, theta: Annotated[int, Range(0, None)] = DEFAULT_THETA,
                         ctx: Context) -> BinaryOutputs:
    """Drop small connected regions (paper §4.1: theta = 5).

    Parameters
    ----------
    binary : Image
        Single-channel binary Image.
    theta : int
        8-connected components of ``theta`` pixels or fewer are removed.

    Returns
    -------
    BinaryOutputs
        ``binary``: the remaining components; ``debug``: ``small/<name>.png``.

    Notes
    -----
    Each remaining component is one 2D hair stroke.

    Examples
    --------
    >>> b = np.zeros((5, 12, 1), np.float32); b[1, 0:3] = 1; b[3, 2:10] = 1
    >>> int(remove_small_regions(Image(b)).binary.pixels.sum())
    8
    """
    from ._extract import remove_small

    b = _binary_of(binary, "binary")
    out = remove_small(b, theta)
    name = _stem(binary, "image")
    debug = Files.from_mapping({f"small/{name}.png": _debug.binary_png(out)})
    return BinaryOutputs(mask_image(out, binary.source), debug)


def _tangents(points: np.ndarray, counts: np.ndarray) -> np.ndarray:
    from ._extract import polyline_tangents

    return polyline_tangents(points, counts)


@node("image.extract_strokes", version=1)
def extract_strokes(binary: Image, photo: Image | None = None, *, view: str = "",
                    min_pixels: Annotated[int, Range(1, None)] = 1,
                    max_turn: Annotated[float, Range(0.0, 180.0)] = 180.0, ctx: Context) -> StrokeOutputs:
    """Trace the components of a thin binary image into ordered pixel polylines (§4.1).

    Parameters
    ----------
    binary : Image
        Thin single-channel binary Image (after image.remove_small_regions).
    photo : Image | None
        The photograph, as background of the debug picture.
    view : str
        The view name the strokes belong to (default: the binary's source file name).
    min_pixels : int
        Shortest stroke kept, in pixels.
    max_turn : float
        Beyond the paper: split strokes where they turn by more than this many degrees over
        three pixels on either side (where the one-sided edges of crossing hairs meet in a
        corner). 180 (default) keeps the paper's strokes.

    Returns
    -------
    StrokeOutputs
        ``strokes``: Strokes2D of one view (unoriented: the point order follows the stroke
        from its first endpoint in raster order); ``debug``: ``strokes/<view>.jpg``, strokes
        coloured by orientation (hue = twice the angle) over the dimmed photo.

    Notes
    -----
    Pixels with more than two neighbours (junctions left in the input) are left out, so
    every stroke is a simple path; closed loops are opened at their first pixel.

    Examples
    --------
    >>> b = np.zeros((5, 12, 1), np.float32); b[2, 1:11] = 1
    >>> s = extract_strokes(Image(b), view="front").strokes
    >>> s.counts.tolist(), s.stroke(0)[0].tolist()
    ([10], [1.0, 2.0])
    """
    from ._extract import split_at_turns, trace_strokes

    b = _binary_of(binary, "binary")
    points, counts = trace_strokes(b, min_pixels=min_pixels)
    points, counts = split_at_turns(points, counts, max_turn, min_pixels=min_pixels)
    name = view or _stem(binary, "image")
    st = Strokes2D((name,), points, counts, np.zeros(len(counts), np.int32), np.ones(len(counts), np.float32), False)
    bg = None if photo is None else display_gray(photo)
    if bg is not None and bg.shape[:2] != b.shape:
        raise NodeError("photo and binary differ in size", input="photo")
    over = _debug.stroke_overlay(points, _tangents(points, counts), b.shape, oriented=False, photo=bg)
    return StrokeOutputs(st, Files.from_mapping({f"strokes/{name}.jpg": _debug.encode_jpeg(over)}))


@node("image.strokes", version=4)
def strokes(capture: Capture, shell: Mesh | None = None, *,
            tolerance: Annotated[float, Range(0.0, 1.0)] = DEFAULT_TOLERANCE,
            mask_close: Annotated[int, Range(0, None)] = DEFAULT_CLOSE,
            mask_margin: Annotated[int, Range(0, None)] = DEFAULT_MARGIN,
            fraction: Annotated[float, Range(0.0, 1.0, exclusive_min=True)] = DEFAULT_FRACTION,
            threshold: Annotated[float | None, Range(0.0, None)] = None,
            thinning: Thinning = "hilditch",
            theta: Annotated[int, Range(0, None)] = DEFAULT_THETA,
            max_turn: Annotated[float, Range(0.0, 180.0)] = 180.0,
            debug: bool = True, ctx: Context) -> StrokeOutputs:
    """2D hair strokes of every view of a capture (paper §4.1, the whole chain).

    Parameters
    ----------
    capture : Capture
        The capture; each view is processed inside its hair mask.
    shell : Mesh | None
        Hair shell whose silhouette is the mask of views without one (default: the
        capture's shell).
    tolerance : float
        "~ 0" band of the one-sided edge selection (see image.prewitt_edges).
    mask_close : int
        Radius (pixels) of the morphological closing of the capture's masks, which fills the
        gaps of strand-coverage masks (0: as given). Shell silhouettes are solid already.
    mask_margin : int
        Pixels the hair mask is shrunk by.
    fraction : float
        P of the P-tile threshold (eq 4), over the edge pixels inside the mask.
    threshold : float | None
        A fixed t instead (the paper's t = 40 is 40 / 255 here).
    thinning : str
        ``hilditch`` (the paper), ``zhang_suen`` or ``guo_hall``.
    theta : int
        Components of theta pixels or fewer are dropped (paper: 5).
    max_turn : float
        Beyond the paper: split strokes at corners sharper than this (degrees); 180 = off.
    debug : bool
        Write the debug pictures of every stage of every view.

    Returns
    -------
    StrokeOutputs
        ``strokes``: Strokes2D over all views (unoriented; flow.orient_strokes orients them
        from the parting). ``debug``: per view ``seed/<view>/mask.png``, ``edges.png``,
        ``binary.png``, ``thin.png``, ``split.png`` (eq 5), ``kept.png`` (theta),
        ``strokes.jpg`` (coloured by orientation over the photo) and ``stats.json`` (t,
        counts, density).

    Notes
    -----
    Eq (1)-(5) and theta, in the paper's order; see the single-step nodes.

    Examples
    --------
    >>> from hairgraph.nodes.types import Camera, View, Capture, Mesh
    >>> cam = Camera(np.eye(3), np.zeros(0), np.eye(3), np.zeros(3), 16, 16)
    >>> img = Image(np.zeros((16, 16, 1), np.float32))
    >>> empty = Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros((0, 3)))
    >>> cap = Capture((View("front", img, cam, np.ones((16, 16), bool)),), empty, empty, None,
    ...               np.zeros((0, 3)), "front", np.zeros((0, 2)))
    >>> len(strokes(cap).strokes.counts)
    0
    """
    from ._seed import extract_seed

    shell = shell if shell is not None else capture.shell
    all_points, all_counts, all_views = [], [], []
    files: dict[str, bytes] = {}
    names = tuple(v.name for v in capture.views)
    for i, view in enumerate(capture.views):
        ctx.progress(i, len(capture.views), f"strokes: view {view.name}")
        mask = view_hair_mask(view, shell, close=mask_close)
        gray = display_gray(view.image)
        st = extract_seed(gray, mask, tolerance=tolerance, mask_margin=mask_margin, fraction=fraction,
                          threshold=threshold, thinning=thinning, theta=theta, max_turn=max_turn)
        all_points.append(st.points)
        all_counts.append(st.counts)
        all_views.append(np.full(len(st.counts), i, np.int32))
        area = int(mask.sum())
        stats = {"view": view.name, "threshold": st.threshold, "threshold_8bit": st.threshold * 255.0,
                 "mask_pixels": area, "edge_pixels": int((st.edges > 0).sum()), "binary_pixels": int(st.binary.sum()),
                 "strokes": int(len(st.counts)), "stroke_pixels": int(st.counts.sum()),
                 "density": float(st.counts.sum()) / max(area, 1)}
        ctx.log.info("view %s: %d strokes, %d stroke pixels, t = %.4f", view.name, len(st.counts),
                     int(st.counts.sum()), st.threshold)
        files[f"seed/{view.name}/stats.json"] = json.dumps(stats, indent=1).encode()
        if debug:
            files[f"seed/{view.name}/mask.png"] = _debug.binary_png(mask)
            files[f"seed/{view.name}/edges.png"] = _debug.gray_png(st.edges)
            files[f"seed/{view.name}/binary.png"] = _debug.binary_png(st.binary)
            files[f"seed/{view.name}/thin.png"] = _debug.binary_png(st.skeleton)
            files[f"seed/{view.name}/split.png"] = _debug.binary_png(st.split)
            files[f"seed/{view.name}/kept.png"] = _debug.binary_png(st.kept)
            over = _debug.stroke_overlay(st.points, _tangents(st.points, st.counts), mask.shape, oriented=False,
                                         photo=gray)
            files[f"seed/{view.name}/strokes.jpg"] = _debug.encode_jpeg(over)
    ctx.progress(len(capture.views), len(capture.views), "strokes: done")
    out = Strokes2D(names, _cat(all_points, (0, 2), np.float32), _cat(all_counts, (0,), np.int32),
                    _cat(all_views, (0,), np.int32), np.ones(int(sum(len(c) for c in all_counts)), np.float32), False)
    return StrokeOutputs(out, Files.from_mapping(files))


def _cat(parts: list, empty_shape: tuple, dtype) -> np.ndarray:
    return np.concatenate(parts).astype(dtype) if parts else np.zeros(empty_shape, dtype)
