"""Photo consistency: does a groom, rendered through a capture's cameras, look like the photographs?

No ground truth is needed, only the capture. Per view, at a working resolution (views wider
than ``max_width`` are scaled down, camera and photograph alike):

- **silhouette**: the groom's hair coverage (:func:`hairgraph.nodes.render.render_passes`,
  occluded by the head) above one half is the rendered hair; the capture's hair mask (or the
  shell's silhouette where a view has none) is the photographed hair; both are closed by
  ``mask_close`` pixels (a mask from strand coverage has gaps between strands). IoU =
  |M and R| / |M or R|; ``uncovered`` = |M \\ R| / |M|; ``outside`` = |R \\ M| / |R|.
- **orientation**: the same Gabor bank (``image.gabor_orientation``'s
  :func:`~hairgraph.nodes.image._gabor.gabor_orientation_map`) on the photograph and on the
  render, inside the mask; where both are hair (M and R, shrunk by ``margin`` pixels) and
  both relative confidences reach ``min_confidence``, the undirected angle between the two
  orientations, weighted by the geometric mean of the relative confidences: weighted
  median, mean and share within 15 degrees.
- **direction** (where the capture has a parting): the photograph's orientation directed
  away from the parting (as ``image.orientation_samples`` directs its samples, §4.2: from the
  nearer to the farther end, so along +-(p - q) for the nearest parting point q) against the
  render's direction pass (root to tip): the weighted share of pixels where they agree.
  Pixels within ``parting_margin`` pixels of the parting, where hair runs along it
  (|cos| < 0.25 to the way away from it) or where the visible strands disagree among
  themselves (mean direction shorter than 0.5) are left out.
- **colour** (where the strands carry colour, ``Strands.colors``): CIE Delta E 2000
  (:func:`skimage.color.deltaE_ciede2000`) between photograph and render in M and R: per
  pixel mean and median, and between the mean colours (Lab means).

Totals over the views pool the pixels (IoU from summed areas, the orientation statistics
from all views' weighted pixels).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import weakref

import numpy as np

from hairgraph import NodeError

from ..types import Capture, Mesh, Strands

__all__ = ["PHOTOS_FORMAT", "PHOTO_LIGHTS", "PhotoSettings", "ViewResult", "photo_metrics", "prepare_strands"]

#: Format of :func:`photo_metrics`' dict (contracts.md, "Photo consistency metrics").
PHOTOS_FORMAT = "hairgraph.eval.photos/1"

#: The default lights: a studio set in camera coordinates (a key light close to the lens, a
#: fill from the right, a rim from behind), as the project's synthetic photographs are lit.
PHOTO_LIGHTS = ((-0.25, -0.35, -1.0, 1.6), (0.6, -0.2, -0.8, 0.5), (0.1, -0.5, 0.85, 1.1))

WITHIN_DEG = 15.0  # the orientation share is "within 15 degrees"
_PARALLEL_COS = 0.25  # hair running along the parting has no away-from-it direction
_COHERENT = 0.5  # the visible strands' mean direction must be at least this long


@dataclasses.dataclass(frozen=True)
class PhotoSettings:
    """Every setting of :func:`photo_metrics`: the ``eval.photos`` node's parameters, with
    the same names, meanings and defaults (see the node).

    Examples
    --------
    >>> PhotoSettings(max_width=648).as_dict()["max_width"]
    648
    """

    views: tuple = ()
    max_width: int = 1296
    segment_length: float = 2.0
    width_mm: float = 0.2
    widths: str = "uniform"
    hair_color: tuple = (0.20, 0.11, 0.055)
    lights: tuple = PHOTO_LIGHTS
    ambient: float = 0.1
    shadow_density: float = 1.0
    mask_close: int = 2
    margin: int = 2
    orientations: int = 36
    sigma: float = 2.0
    wavelength: float = 4.0
    gamma: float = 0.5
    min_confidence: float = 0.1
    parting_margin: float = 3.0
    seed: int = 0
    backend: str = "auto"

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        return {k: (list(map(list, v)) if k == "lights" else list(v) if isinstance(v, tuple) else v)
                for k, v in d.items()}


def prepare_strands(strands: Strands, settings: PhotoSettings) -> Strands:
    """The groom as it is rendered: resampled to ``segment_length`` where its segments are
    shorter (the render's cost is per vertex; a 2 mm chord of hair waved 6 mm over 30 mm is
    0.15 mm off the curve, under a pixel at the working size), its widths dropped where
    ``widths`` is "uniform".

    Examples
    --------
    >>> pts = np.c_[np.zeros(101), -np.arange(101.0), np.zeros(101)].astype(np.float32)  # 100 mm, 1 mm steps
    >>> s = Strands(pts, np.array([101], np.int32), np.zeros(1, np.int32), np.zeros(1, np.int32))
    >>> prepare_strands(s, PhotoSettings(segment_length=2.0)).counts.tolist()
    [51]"""
    from ..strands import resample_polylines

    s = strands
    if settings.widths == "uniform" and s.widths is not None:
        s = dataclasses.replace(s, widths=None)
    if len(s) == 0 or len(s.points) <= len(s):
        return s
    if not _mean_segment(s) < 0.75 * settings.segment_length:
        return s
    pts, new_counts, widths = resample_polylines(s.points, s.counts, segment_length=settings.segment_length,
                                                 values=None if s.widths is None else s.widths)
    point_colors = None
    if s.point_colors is not None:  # root-to-tip colour resampled with the points
        pc = np.asarray(s.point_colors, np.float64)
        point_colors = np.stack([resample_polylines(s.points, s.counts, segment_length=settings.segment_length,
                                                    values=pc[:, c])[2] for c in range(3)], axis=1).astype(np.float32)
    return dataclasses.replace(s, points=np.ascontiguousarray(pts, np.float32),
                               counts=np.asarray(new_counts, np.int32),
                               widths=None if widths is None else np.asarray(widths, np.float32),
                               point_colors=point_colors)


def _mean_segment(s: Strands) -> float:
    """The mean length of the groom's segments (float32 differences, summed in float64: a
    tenth of the time of :meth:`Strands.segments`' float64 copies on millions of points)."""
    P = np.asarray(s.points, np.float32).reshape(-1, 3)
    counts = np.asarray(s.counts, np.int64)
    if len(P) < 2:
        return 0.0
    d = P[1:] - P[:-1]
    L = np.sqrt(np.einsum("ij,ij->i", d, d))
    inner = np.ones(len(L), bool)  # pairs within a strand: not from a strand's last point
    ends = np.cumsum(counts)[:-1] - 1  # the point before each later strand's start (empty strands: the same)
    inner[ends[(ends >= 0) & (ends < len(L))]] = False
    n = int(inner.sum())
    return float(L[inner].sum(dtype=np.float64) / n) if n else 0.0


# --------------------------------------------------------------------------- small helpers


def _scaled_camera(camera, factor: float):
    """The camera of the same view with an image ``factor`` times the size (pixel (0, 0) is
    a pixel centre, so principal points map as (c + 0.5) f - 0.5)."""
    from ..types import Camera

    if factor == 1.0:
        return camera
    width = max(1, int(round(camera.width * factor)))
    height = max(1, int(round(camera.height * factor)))
    fx, fy = width / camera.width, height / camera.height
    K = np.array(camera.K, np.float64)
    K[0, :] *= fx
    K[1, :] *= fy
    K[0, 2] = (camera.K[0, 2] + 0.5) * fx - 0.5
    K[1, 2] = (camera.K[1, 2] + 0.5) * fy - 0.5
    return Camera(K, camera.dist, camera.R, camera.t, width, height)


def _factor(view, s: "PhotoSettings") -> float:
    """The working size of a view as a fraction of its own."""
    return min(1.0, s.max_width / float(view.image.width))


def _working_capture(capture: Capture, s: "PhotoSettings") -> Capture:
    """The capture's cameras and parting stroke at the working size (images untouched), so
    that the parting is lifted and carried into the views at the size it is used at (the
    full-size shell raster of the parting view costs seconds at 2592 x 1944)."""
    views = tuple(dataclasses.replace(v, camera=_scaled_camera(v.camera, _factor(v, s))) for v in capture.views)
    stroke = np.asarray(capture.parting_stroke, np.float64).reshape(-1, 2)
    try:
        f = _factor(capture.view(capture.parting_view), s)
        stroke = (stroke + 0.5) * f - 0.5
    except KeyError:
        pass  # parting_in_views names the missing view
    return dataclasses.replace(capture, views=views, parting_stroke=stroke)


def _resize(a: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    import cv2

    if a.shape[1] == size[0] and a.shape[0] == size[1]:
        return np.ascontiguousarray(a, np.float32)
    return cv2.resize(np.ascontiguousarray(a, np.float32), size, interpolation=cv2.INTER_AREA)


def _close(mask: np.ndarray, radius: int) -> np.ndarray:
    import cv2

    if radius <= 0 or not mask.any():
        return mask
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, k) != 0


def _erode(mask: np.ndarray, radius: int) -> np.ndarray:
    import cv2

    if radius <= 0 or not mask.any():
        return mask
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    # a border of zeros: the frame's edge is an edge of the region too
    return cv2.erode(mask.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) != 0


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    order = np.argsort(values, kind="stable")
    cw = np.cumsum(weights[order], dtype=np.float64)
    return float(values[order][np.searchsorted(cw, 0.5 * cw[-1])])


def _ratio(num: float, den: float):
    return None if den <= 0 else float(num) / float(den)


def _orientation_stats(err_deg: np.ndarray, weight: np.ndarray) -> dict | None:
    if len(err_deg) == 0 or not float(weight.sum()) > 0:
        return None
    w = weight.astype(np.float64)
    return {"pixels": int(len(err_deg)), "weight": float(w.sum()),
            "median_deg": _weighted_median(err_deg, w),
            "mean_deg": float(np.sum(w * err_deg) / w.sum()),
            "within_15deg": float(np.sum(w * (err_deg <= WITHIN_DEG)) / w.sum())}


def _direction_stats(agree: np.ndarray, weight: np.ndarray) -> dict | None:
    if len(agree) == 0 or not float(weight.sum()) > 0:
        return None
    w = weight.astype(np.float64)
    return {"pixels": int(len(agree)), "agreement": float(np.sum(w * agree) / w.sum())}


def _colour_stats(lab_photo: np.ndarray, lab_render: np.ndarray) -> dict | None:
    from skimage.color import deltaE_ciede2000

    if len(lab_photo) == 0:
        return None
    de = deltaE_ciede2000(lab_photo, lab_render)
    means = deltaE_ciede2000(lab_photo.mean(axis=0), lab_render.mean(axis=0))
    return {"pixels": int(len(de)), "mean_delta_e": float(de.mean()), "median_delta_e": float(np.median(de)),
            "delta_e_of_means": float(means)}


# --------------------------------------------------------------------------- the photograph side


@dataclasses.dataclass
class _PhotoSide:
    """A view's photograph at the working size: sRGB pixels, the closed hair mask and (made
    on first use) the Gabor bank's orientation and relative confidence inside the mask."""

    photo: np.ndarray
    mask: np.ndarray
    orientation: tuple | None = None  # (angle, relative confidence)
    lab: tuple | None = None  # (CIE Lab of the mask's pixels (M, 3) float64, (h, w) int32 row of each, -1 outside)


_photo_lock = threading.Lock()
_photo_memo: dict = {}  # key -> (weak references to the arrays the key names, _PhotoSide)
_PHOTO_MEMO_VIEWS = 6  # about a capture's views (some 25 MB each at the default working size)


def _photo_key(view, shell, size, s: "PhotoSettings"):
    """What a view's photograph side depends on: its pixels, mask (or the shell and camera
    it is projected with, where it has none), the working size and the closing and Gabor
    settings. Arrays by identity, held by weak references (an identity is the array's while
    it lives; a capture let go is not kept alive by the memo)."""
    cam = view.camera
    held = (view.image.pixels, view.mask) if view.mask is not None else \
        (view.image.pixels, shell.vertices if shell is not None else None, shell.faces if shell is not None else None)
    key = (view.name, view.image.colorspace, tuple(size), tuple(map(id, held)),
           np.asarray(cam.K, np.float64).tobytes(), np.asarray(cam.R, np.float64).tobytes(),
           np.asarray(cam.t, np.float64).tobytes(), np.asarray(cam.dist, np.float64).tobytes(),
           s.mask_close, s.orientations, s.sigma, s.wavelength, s.gamma)
    return key, held


def _photo_side(capture: Capture, view, size, s: "PhotoSettings") -> _PhotoSide:
    """The view's :class:`_PhotoSide`, remembered for the views of the last capture scored in
    this process: the photographs are the same for every groom compared with a capture, so
    scoring several grooms (or the same one again) resizes, masks and filters each
    photograph once. Its arrays are read-only."""
    from .._imageio import linear_to_srgb
    from ..image import view_hair_mask

    key, held = _photo_key(view, capture.shell, size, s)
    with _photo_lock:
        hit = _photo_memo.get(key)
        if hit is not None and all((r is None and a is None) or (r is not None and r() is a)
                                   for r, a in zip(hit[0], held)):
            return hit[1]
    pixels = view.image.pixels
    rgb = np.repeat(pixels, 3, axis=2) if pixels.shape[2] == 1 else pixels[..., :3]
    if view.image.colorspace == "linear":
        rgb = linear_to_srgb(rgb)
    photo = np.clip(_resize(rgb, size), 0, 1)
    mask_full = view_hair_mask(view, capture.shell, input_name="capture")
    mask = _close(_resize(mask_full.astype(np.float32), size) > 0.5, s.mask_close)
    photo.setflags(write=False)
    mask.setflags(write=False)
    side = _PhotoSide(photo, mask)
    with _photo_lock:
        if len(_photo_memo) >= _PHOTO_MEMO_VIEWS:
            _photo_memo.pop(next(iter(_photo_memo)))  # the oldest
        _photo_memo[key] = (tuple(None if a is None else weakref.ref(a) for a in held), side)
    return side


def _photo_orientation(side: _PhotoSide, s: "PhotoSettings") -> tuple[np.ndarray, np.ndarray]:
    """The Gabor orientation and relative confidence of the photograph inside its mask,
    made once per :class:`_PhotoSide` (two threads asking at once may both make it: the
    same arrays)."""
    from ..image import gabor_orientation_map, relative_confidence

    if side.orientation is None:
        a, c = gabor_orientation_map(_gray(side.photo), side.mask, orientations=s.orientations, sigma=s.sigma,
                                     wavelength=s.wavelength, gamma=s.gamma)
        rc = relative_confidence(c)
        a.setflags(write=False)
        rc.setflags(write=False)
        side.orientation = (a, rc)
    return side.orientation


def _photo_lab(side: _PhotoSide, region: np.ndarray) -> np.ndarray:
    """CIE Lab (float64) of the photograph's pixels in ``region`` (inside the mask), from
    the Lab of the mask's pixels made once per :class:`_PhotoSide` (per pixel, so the same
    values as converting the region's pixels)."""
    from skimage.color import rgb2lab

    if side.lab is None:
        index = np.full(side.mask.shape, -1, np.int32)
        index[side.mask] = np.arange(int(side.mask.sum()), dtype=np.int32)
        lab = rgb2lab(side.photo[side.mask].astype(np.float64))
        lab.setflags(write=False)
        index.setflags(write=False)
        side.lab = (lab, index)
    lab, index = side.lab
    rows = index[region]
    if len(rows) and rows.min() < 0:
        raise ValueError("the region must lie inside the photograph's mask")
    return lab[rows]


def _gray(c: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(0.2126 * c[..., 0] + 0.7152 * c[..., 1] + 0.0722 * c[..., 2], np.float32)


# --------------------------------------------------------------------------- per view


@dataclasses.dataclass
class ViewResult:
    """One view's numbers and the arrays its pictures are drawn from (working size)."""

    metrics: dict
    photo: np.ndarray  # (h, w, 3) sRGB float32
    render: np.ndarray  # (h, w, 3) sRGB float32
    mask: np.ndarray  # (h, w) bool, photographed hair (closed)
    hair: np.ndarray  # (h, w) bool, rendered hair (closed)
    error: np.ndarray  # (h, w) float32 degrees, NaN where not compared
    weight: np.ndarray  # (h, w) float32, 0 where not compared
    agree: np.ndarray | None  # (h, w) float32 1 / 0, NaN where not compared
    parting: np.ndarray | None  # (K, 2) working-size pixels


def _view(capture: Capture, view, strands: Strands, head: Mesh | None, s: PhotoSettings,
          parting_work: np.ndarray | None) -> ViewResult:
    from .._imageio import linear_to_srgb
    from ..image import gabor_orientation_map, relative_confidence
    from ..render import render_passes

    factor = _factor(view, s)
    cam = _scaled_camera(view.camera, factor)
    if (view.camera.width, view.camera.height) != (view.image.width, view.image.height):
        raise NodeError(f"view {view.name!r}: camera is {view.camera.width} x {view.camera.height} px but the "
                        f"image is {view.image.width} x {view.image.height}", input="capture")
    size = (cam.width, cam.height)
    side = _photo_side(capture, view, size, s)
    photo, mask = side.photo, side.mask

    if len(strands):
        passes = render_passes(strands, cam, head=head, direction=parting_work is not None, width_mm=s.width_mm,
                               hair_color=s.hair_color, lights=s.lights, ambient=s.ambient,
                               shadow_density=s.shadow_density, seed=s.seed, backend=s.backend)
        render = np.clip(linear_to_srgb(passes.rgba[..., :3]), 0, 1)
        hair = _close(passes.hair_alpha > 0.5, s.mask_close)
        direction = passes.direction
    else:
        render = np.empty_like(photo)
        render[:] = linear_to_srgb(np.float32(0.18))
        hair = np.zeros(mask.shape, bool)
        direction = None

    m, r = int(mask.sum()), int(hair.sum())
    both = mask & hair
    inter, union = int(both.sum()), int((mask | hair).sum())
    metrics: dict = {"name": view.name, "size": [int(cam.width), int(cam.height)], "scale": float(factor),
                     "mask_pixels": m, "render_pixels": r,
                     "silhouette": {"iou": _ratio(inter, union), "uncovered": _ratio(m - inter, m),
                                    "outside": _ratio(r - inter, r),
                                    "intersection": inter, "union": union}}
    if union == 0:
        metrics["silhouette"]["iou"] = None

    # orientation: the same bank on both pictures, compared where both are confident hair
    error = np.full(mask.shape, np.nan, np.float32)
    weight = np.zeros(mask.shape, np.float32)
    agree = None
    parting = None
    region = _erode(both, s.margin)
    if region.any():
        bank = dict(orientations=s.orientations, sigma=s.sigma, wavelength=s.wavelength, gamma=s.gamma)
        a_p, rc_p = _photo_orientation(side, s)
        a_r, c_r = gabor_orientation_map(_gray(render), hair, **bank)
        rc_r = relative_confidence(c_r)
        use = region & (rc_p >= s.min_confidence) & (rc_r >= s.min_confidence)
        d = np.abs(a_p[use] - a_r[use]).astype(np.float64) % math.pi
        err = np.degrees(np.minimum(d, math.pi - d)).astype(np.float32)
        w = np.sqrt(rc_p[use] * rc_r[use]).astype(np.float32)
        error[use] = err
        weight[use] = w
        metrics["orientation"] = _orientation_stats(err, w)
        if direction is not None and parting_work is not None and len(parting_work):
            from scipy.spatial import cKDTree

            parting = np.asarray(parting_work, np.float64)
            vv, uu = np.nonzero(use)
            p = np.stack([uu, vv], axis=1).astype(np.float64)
            dist, idx = cKDTree(parting).query(p, k=1)
            away = (p - parting[idx]) / np.maximum(dist, 1e-9)[:, None]
            ang = a_p[vv, uu].astype(np.float64)
            t = np.stack([np.cos(ang), np.sin(ang)], axis=1)
            cos_away = np.einsum("ij,ij->i", t, away)
            dr = direction[vv, uu].astype(np.float64)
            mean_dir = dr[:, :2] / np.maximum(dr[:, 2:3], 1e-9)
            coherent = np.linalg.norm(mean_dir, axis=1) >= _COHERENT
            ok = (dist > s.parting_margin) & (np.abs(cos_away) >= _PARALLEL_COS) & coherent & (dr[:, 2] > 1e-3)
            photo_dir = t * np.sign(cos_away)[:, None]
            agrees = (np.einsum("ij,ij->i", photo_dir, mean_dir) > 0).astype(np.float32)
            agree = np.full(mask.shape, np.nan, np.float32)
            agree[vv[ok], uu[ok]] = agrees[ok]
            metrics["direction"] = _direction_stats(agrees[ok], w[ok])
        else:
            metrics["direction"] = None
        if strands.colors is not None:
            from skimage.color import rgb2lab

            metrics["colour"] = _colour_stats(_photo_lab(side, region), rgb2lab(render[region].astype(np.float64)))
        else:
            metrics["colour"] = None
    else:
        metrics["orientation"] = metrics["direction"] = metrics["colour"] = None
    return ViewResult(metrics, photo, render, mask, hair, error, weight, agree, parting)


# --------------------------------------------------------------------------- all views


#: Views scored at once (threads); ``HAIRGRAPH_PHOTOS_THREADS`` overrides (1: one at a time).
THREADS_ENV = "HAIRGRAPH_PHOTOS_THREADS"


def _workers(n_views: int) -> int:
    """Threads for ``n_views`` views: two (the renders keep the OpenCL device busy while the
    other view's host work runs; more only hold more views in memory), at most the CPUs and
    the views, or ``$HAIRGRAPH_PHOTOS_THREADS``."""
    import os

    env = os.environ.get(THREADS_ENV, "").strip()
    if env:
        try:
            return max(1, min(int(env), n_views))
        except ValueError:
            pass
    return max(1, min(2, os.cpu_count() or 1, n_views))


def photo_metrics(capture: Capture, strands: Strands, head: Mesh | None = None, *,
                  settings: PhotoSettings = PhotoSettings(), details: list | None = None,
                  progress=None, log=None) -> dict:
    """Photo-consistency metrics of a groom against a capture (module notes).

    Parameters
    ----------
    capture : Capture
        Its photographs, hair masks (or shell), cameras and parting.
    strands : Strands
        The groom (mm); may be empty (IoU 0, a note says why).
    head : Mesh, optional
        Occludes the hair in the renders; default the capture's head.
    settings : PhotoSettings
        Working size, render and comparison settings.
    details : list, optional
        Receives one :class:`ViewResult` per view (for the pictures).
    progress : callable, optional
        ``progress(done, total, message)`` after each view.
    log : logging.Logger, optional
        Receives the notes as warnings.

    Returns
    -------
    dict
        JSON-ready, format ``hairgraph.eval.photos/1`` (contracts.md, "Photo consistency
        metrics"): ``views`` (per view), ``overall`` (pooled) and ``notes``.

    Notes
    -----
    Definitions in the module notes. Orientation errors come in steps of the bank's
    resolution (180 / ``orientations`` degrees: 5 at the default 36), so the median is a
    multiple of it; the mean is not. README "Photo consistency" gives what the scores mean in
    ground-truth terms (the calibration of ``benchmarks/calibrate_photos.py``).

    Examples
    --------
    >>> from hairgraph.nodes.capture import load_capture  # doctest: +SKIP
    >>> from hairgraph.nodes.usd import read_strands  # doctest: +SKIP
    >>> m = photo_metrics(load_capture("capture"), read_strands("groom.usda"))  # doctest: +SKIP
    >>> m["overall"]["silhouette"]["iou"], m["overall"]["orientation"]["median_deg"]  # doctest: +SKIP
    (0.93, 5.0)
    """
    names = list(settings.views) if settings.views else [v.name for v in capture.views]
    known = [v.name for v in capture.views]
    missing = [n for n in names if n not in known]
    if missing:
        raise NodeError(f"views {missing} are not in the capture (it has {known})", input="views")
    if not names:
        raise NodeError("the capture has no views", input="capture")
    if not np.all(np.isfinite(np.asarray(strands.points, np.float64))):
        raise NodeError("strand points must be finite (found NaN or inf)", input="strands")
    head = head if head is not None else capture.head
    notes: list[str] = []
    if len(strands) == 0:
        notes.append("the groom has no strands: nothing is rendered, so the silhouette IoU is 0 and "
                     "orientation, direction and colour are not measured")
        if log is not None:
            log.warning("%s", notes[-1])
    if strands.colors is None:
        notes.append("the strands carry no colour (Strands.colors is None): colour difference not measured")
    groom = prepare_strands(strands, settings)

    partings: dict[str, np.ndarray] = {}
    stroke = np.asarray(capture.parting_stroke, np.float64).reshape(-1, 2)
    if len(groom) and len(stroke):
        from ..flow import parting_in_views

        try:
            partings = dict(zip(names, parting_in_views(_working_capture(capture, settings), capture.shell,
                                                        names)))
        except NodeError as exc:
            notes.append(f"direction not measured: {exc}")
    elif len(groom):
        notes.append("the capture has no parting stroke: direction away from the parting not measured")

    def one(name):
        return _view(capture, capture.view(name), groom, head, settings, partings.get(name))

    results = []
    workers = _workers(len(names))
    if workers > 1:
        # views on threads: the renders (OpenCL), the Gabor banks (OpenCV) and most NumPy
        # work release the GIL, so one view's host work overlaps another's kernels; results
        # are taken in the views' order, so the output is the serial one
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="eval.photos") as pool:
            futures = [pool.submit(one, name) for name in names]
            for k, (name, fut) in enumerate(zip(names, futures)):
                if progress is not None:
                    progress(k, len(names), f"photos: view {name}")
                results.append(fut.result())
    else:
        for k, name in enumerate(names):
            if progress is not None:
                progress(k, len(names), f"photos: view {name}")
            results.append(one(name))
    for name, res in zip(names, results):
        if res.metrics["mask_pixels"] == 0:
            notes.append(f"view {name!r} has no hair in its mask: its IoU is not defined")
    if progress is not None:
        progress(len(names), len(names), "photos: done")

    # pooled over the views
    inter = sum(r.metrics["silhouette"]["intersection"] for r in results)
    union = sum(r.metrics["silhouette"]["union"] for r in results)
    m = sum(r.metrics["mask_pixels"] for r in results)
    rp = sum(r.metrics["render_pixels"] for r in results)
    err = np.concatenate([r.error[r.weight > 0] for r in results])
    wts = np.concatenate([r.weight[r.weight > 0] for r in results])
    overall: dict = {"mask_pixels": m, "render_pixels": rp,
                     "silhouette": {"iou": None if union == 0 else float(inter) / union,
                                    "uncovered": _ratio(m - inter, m), "outside": _ratio(rp - inter, rp),
                                    "intersection": inter, "union": union},
                     "orientation": _orientation_stats(err, wts)}
    if any(r.agree is not None for r in results):
        ag = np.concatenate([r.agree[np.isfinite(r.agree)] for r in results if r.agree is not None])
        aw = np.concatenate([r.weight[np.isfinite(r.agree)] for r in results if r.agree is not None])
        overall["direction"] = _direction_stats(ag, aw)
    else:
        overall["direction"] = None
    colours = [r.metrics["colour"] for r in results if r.metrics.get("colour")]
    if colours:
        px = sum(c["pixels"] for c in colours)
        overall["colour"] = {"pixels": px,
                             "mean_delta_e": sum(c["mean_delta_e"] * c["pixels"] for c in colours) / px,
                             "delta_e_of_means": sum(c["delta_e_of_means"] * c["pixels"] for c in colours) / px}
    else:
        overall["colour"] = None
    if log is not None:  # (the empty groom's note is a warning, above; the others are expected)
        for n in notes[1:] if len(strands) == 0 else notes:
            log.info("%s", n)
    if details is not None:
        details.extend(results)
    return {"format": PHOTOS_FORMAT,
            "groom": {"strands": int(len(strands)), "points": int(len(strands.points)),
                      "rendered_points": int(len(groom.points)), "colours": strands.colors is not None},
            "settings": settings.as_dict(), "views": [r.metrics for r in results], "overall": overall,
            "notes": notes}
