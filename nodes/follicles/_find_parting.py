"""The parting found in the top photograph (issue 16, item 4): ``follicles.find_parting``.

The parting is the line on the scalp that the hair runs away from on both sides. In the top
view it shows two ways: scalp shows through the hair along it (a skin-coloured or bright line,
a thin gap in the hair mask), and the hair on either side runs *across* it. The 2D orientation
of a photograph is unsigned (mod 180 deg), so the flip of the hair's direction across the
line, the divergence itself, is not in the orientation field: hair that crosses a line and
hair that leaves it on both sides have the same orientations. The sidedness is therefore
imposed, not measured: a candidate line is taken as the place the hair on either side points
away from, and it is scored by how well the hair there runs across it (the doubled-angle
field, smoothed as a structure tensor, gives the local orientation and the line direction
perpendicular to it) times how much scalp shows along it. What the orientation field does
show is the crown's whorl, the point the hair radiates from (an orientation field aligned
with the rays from a point); it is the fallback when no line is found.

Steps (:func:`find_parting`):

1. the top view: the capture's ``parting_view`` when it looks down, else the view that
   looks down the most (within 45 deg of -Y);
2. the scalp in that view: the head rasterised through its camera, the pixels on the scalp
   region's faces (or, without a region, on faces turned toward the camera within the hair
   mask, closed and hole-filled);
3. scalp evidence per pixel: how much closer its colour (CIE Lab) is to the skin (the head's
   pixels outside the hair masks) than to the hair (the median of the hair on the scalp),
   and 1 in gaps of the hair mask;
4. a line detector on that evidence (an oriented second derivative of a Gaussian, elongated
   along the line), at each pixel in the direction across the local hair orientation;
5. the best path through the detector's response along the head's front-back axis (dynamic
   programming with a smoothness penalty), cut to its longest run of strong response;
6. that 2D curve lifted onto the head (``lift_stroke``, as ``follicles.parting`` lifts a
   drawn stroke), smoothed along its length, put back on the surface and resampled;
7. a confidence from the line's contrast, how well the hair runs across it and its length;
   below ``min_confidence`` the whorl (radial fit of the orientation field) is returned
   instead, as a short segment (the confidence stays the line's).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hairgraph import NodeError
from hairgraph.nodes.types import Capture, Mesh, OrientationMap, SurfaceRegion, View

__all__ = ["PartingFit", "find_parting", "top_view", "polyline_distances"]

DOWN = np.array([0.0, -1.0, 0.0])
FRONT = np.array([0.0, 0.0, 1.0])


@dataclasses.dataclass
class PartingFit:
    """What :func:`find_parting` found: 3D points on the head (front to back), confidence in
    [0, 1], ``kind`` "line" or "whorl", the 2D stroke in ``view``, and measurements."""

    points: np.ndarray
    confidence: float
    kind: str
    view: str
    stroke: np.ndarray
    whorl: np.ndarray
    details: dict


def _looks_down(view: View) -> float:
    return float(np.asarray(view.camera.R, np.float64)[2] @ DOWN)


def _shrunk_view(view: View, max_side: int) -> View:
    """The view with its photograph, masks and camera shrunk so that the longer side is at most
    ``max_side`` px (area-averaged pixels; a mask pixel is set where at least half of what it
    covers was); the view itself when it is already that small."""
    import cv2

    from hairgraph.nodes.camera import shrunk_camera

    cam, s = shrunk_camera(view.camera, max_side)
    if s >= 1.0:
        return view
    size = (cam.width, cam.height)
    pixels = cv2.resize(np.asarray(view.image.pixels, np.float32), size, interpolation=cv2.INTER_AREA)
    if pixels.ndim == 2:
        pixels = pixels[..., None]

    def mask(m):
        return None if m is None else cv2.resize(np.asarray(m, np.float32), size, interpolation=cv2.INTER_AREA) >= 0.5

    image = dataclasses.replace(view.image, pixels=pixels)
    return dataclasses.replace(view, image=image, camera=cam, mask=mask(view.mask), head_mask=mask(view.head_mask),
                               landmarks={k: [(u + 0.5) * s - 0.5, (v + 0.5) * s - 0.5]
                                          for k, (u, v) in view.landmarks.items()})


def top_view(capture: Capture, name: str | None = None) -> View:
    """The view the parting is looked for in: ``name`` when given, else the capture's
    ``parting_view`` when it looks down, else the view looking down the most; one whose optical
    axis is more than 45 deg from straight down is an error."""
    limit = np.cos(np.radians(45.0))
    if name:
        try:
            view = capture.view(name)
        except KeyError:
            raise NodeError(f"follicles.find_parting: the capture has no view {name!r}", input="capture") from None
        if _looks_down(view) < limit:
            deg = np.degrees(np.arccos(np.clip(_looks_down(view), -1, 1)))
            raise NodeError(f"follicles.find_parting: view {name!r} does not look down on the head "
                            f"(its axis is {deg:.0f} deg from -Y; at most 45)", input="view")
        return view
    if not capture.views:
        raise NodeError("follicles.find_parting: the capture has no views", input="capture")
    names = [v.name for v in capture.views]
    if capture.parting_view in names and _looks_down(capture.view(capture.parting_view)) >= limit:
        return capture.view(capture.parting_view)
    best = max(capture.views, key=_looks_down)
    if _looks_down(best) < limit:
        raise NodeError("follicles.find_parting: no view of the capture looks down on the head (a top view "
                        f"within 45 deg of -Y is needed; views: {', '.join(names)})", input="capture")
    return best


# --------------------------------------------------------------------------- pictures


def _srgb_lab(pixels: np.ndarray) -> np.ndarray:
    from skimage.color import gray2rgb, rgb2lab

    p = np.clip(np.asarray(pixels, np.float32), 0, 1)
    if p.ndim == 3 and p.shape[2] == 1:
        p = p[..., 0]
    if p.ndim == 2:
        p = gray2rgb(p)
    return rgb2lab(p[..., :3]).astype(np.float32)


def _view_lab(view: View) -> np.ndarray:
    px = np.asarray(view.image.pixels, np.float32)
    if view.image.colorspace == "linear":
        from hairgraph.nodes._imageio import linear_to_srgb

        px = linear_to_srgb(np.clip(px, 0, 1))
    return _srgb_lab(px)


def _hair_mask(view: View) -> np.ndarray | None:
    if view.mask is None:
        return None
    m = np.asarray(view.mask)
    return (m.reshape(m.shape[0], m.shape[1]) != 0) if m.ndim == 2 or m.shape[2] == 1 else np.any(m != 0, axis=2)


def _disk(r: int) -> np.ndarray:
    import cv2

    r = max(int(r), 1)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def _skin_colour(capture: Capture, head: Mesh, first: View, lab: np.ndarray, raster) -> np.ndarray | None:
    """Median Lab of head pixels well outside the hair mask: the top view's first, then the
    other views'."""
    import cv2

    from hairgraph.nodes.render import rasterize_mesh

    def sample(view, lab, raster):
        m = _hair_mask(view)
        if m is None:
            return None
        near = cv2.dilate(m.astype(np.uint8), _disk(4)) != 0
        skin = (raster.face >= 0) & ~near
        skin = cv2.erode(skin.astype(np.uint8), _disk(2)) != 0
        return lab[skin] if skin.sum() >= 50 else None

    s = sample(first, lab, raster)
    if s is None:
        for v in capture.views:
            if v.name == first.name or v.mask is None:
                continue
            s = sample(v, _view_lab(v), rasterize_mesh(head, v.camera))
            if s is not None:
                break
    return None if s is None else np.median(s, axis=0)


# --------------------------------------------------------------------------- orientation


def _orientation_of(view: View, orientation: OrientationMap | None, mask: np.ndarray, log) -> tuple:
    """Angle (H, W) in [0, pi) and confidence relative to its 99th percentile (0..1) of the view."""
    from hairgraph.nodes.image import relative_confidence

    h, w = view.image.height, view.image.width
    if orientation is None:
        from hairgraph.nodes.image import gabor_orientation_map
        from hairgraph.nodes.image import display_gray

        hm = _hair_mask(view)
        region = mask if hm is None else (mask & hm)
        a, c = gabor_orientation_map(display_gray(view.image), region, orientations=36)
        log.info("find_parting: orientation of view %s from a Gabor bank (36 orientations)", view.name)
    else:
        if view.name not in orientation.views:
            raise NodeError(f"follicles.find_parting: the orientation has no map of view {view.name!r} "
                            f"(it has {', '.join(orientation.views) or 'none'})", input="orientation")
        i = list(orientation.views).index(view.name)
        a = np.asarray(orientation.angles[i], np.float32)
        c = np.asarray(orientation.confidence[i], np.float32)
        if a.shape != (h, w) or c.shape != (h, w):
            raise NodeError(f"follicles.find_parting: the orientation map of view {view.name!r} is "
                            f"{a.shape[1]} x {a.shape[0]} px, the image {w} x {h}", input="orientation")
    return a, relative_confidence(c)


def _tensor(angles: np.ndarray, weight: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The doubled-angle field (cos 2a, sin 2a) weighted and Gaussian-smoothed (a structure
    tensor): local orientation in [0, pi), coherence |mean| / mean weight (0..1), and the
    smoothed weight."""
    from scipy.ndimage import gaussian_filter

    c2 = gaussian_filter(weight * np.cos(2 * angles), sigma)
    s2 = gaussian_filter(weight * np.sin(2 * angles), sigma)
    wm = gaussian_filter(weight, sigma)
    ang = (0.5 * np.arctan2(s2, c2)) % np.pi
    coh = np.hypot(c2, s2) / np.maximum(wm, 1e-6)
    return ang.astype(np.float32), np.clip(coh, 0, 1).astype(np.float32), wm.astype(np.float32)


def _line_kernels(bins: int, across: float, along: float) -> tuple[list, np.ndarray]:
    """Bright-line detectors: minus the second derivative across a Gaussian line of widths
    ``across`` (sigma across) and ``along`` (sigma along), zero-mean, at ``bins`` directions
    over [0, pi) (the direction the line runs, image coordinates)."""
    half = int(np.ceil(3 * max(across * 2, along)))
    y, x = np.mgrid[-half:half + 1, -half:half + 1].astype(np.float64)
    dirs = np.arange(bins) * np.pi / bins
    out = []
    for d in dirs:
        t = x * np.cos(d) + y * np.sin(d)  # along the line
        n = -x * np.sin(d) + y * np.cos(d)  # across
        g = np.exp(-0.5 * (t / along) ** 2 - 0.5 * (n / across) ** 2)
        k = (1.0 - (n / across) ** 2) * g  # - d2/dn2 of the Gaussian (up to a constant)
        k -= k.mean()
        k /= np.abs(k).sum()
        out.append(k.astype(np.float32))
    return out, dirs


def _ideal_response(across: float, along: float) -> float:
    """The detector's response on the axis of a line of evidence 1, 2 ``across`` wide, on 0."""
    (k,), _ = _line_kernels(1, across, along)
    half = k.shape[0] // 2
    n = np.abs(np.arange(-half, half + 1))[:, None] * np.ones((1, k.shape[1]))
    return max(float(k[n <= across].sum()), 1e-9)


def _oriented_response(evidence: np.ndarray, line_dir: np.ndarray, across: float, along: float,
                       region: np.ndarray, bins: int = 16) -> np.ndarray:
    """The line detector's response at each pixel of ``region`` in the bin nearest
    ``line_dir`` (H, W; 0 outside). Only the region's bounding box plus the kernels' reach is
    filtered (the same values as the whole frame there)."""
    import cv2

    kernels, dirs = _line_kernels(bins, across, along)
    out = np.zeros(evidence.shape, np.float32)
    rows, cols = np.flatnonzero(region.any(axis=1)), np.flatnonzero(region.any(axis=0))
    if len(rows) == 0:
        return out
    reach = kernels[0].shape[0] // 2
    h, w = evidence.shape
    r0, r1 = max(rows[0] - reach, 0), min(rows[-1] + reach + 1, h)
    c0, c1 = max(cols[0] - reach, 0), min(cols[-1] + reach + 1, w)
    src = np.ascontiguousarray(evidence[r0:r1, c0:c1], np.float32)
    k = np.rint(line_dir[r0:r1, c0:c1] / (np.pi / bins)).astype(np.int64) % bins
    inside = region[r0:r1, c0:c1]
    crop = out[r0:r1, c0:c1]
    for i, ker in enumerate(kernels):
        sel = (k == i) & inside
        if sel.any():
            crop[sel] = cv2.filter2D(src, cv2.CV_32F, ker, borderType=cv2.BORDER_REFLECT)[sel]
    return out


# --------------------------------------------------------------------------- the path


def _best_path(resp: np.ndarray, valid: np.ndarray, max_step: int, penalty: float) -> np.ndarray:
    """Dynamic programming over the columns of ``resp`` (rows = lateral offsets): the row per
    column maximising the summed response less ``penalty`` times the squared row change."""
    nb, na = resp.shape
    score = np.where(valid[:, 0], resp[:, 0], -1e9)
    back = np.zeros((nb, na), np.int64)
    rows = np.arange(nb)
    for j in range(1, na):
        best = np.full(nb, -np.inf)
        arg = np.zeros(nb, np.int64)
        for d in range(-max_step, max_step + 1):
            src = rows - d
            ok = (src >= 0) & (src < nb)
            cand = np.full(nb, -np.inf)
            cand[ok] = score[src[ok]] - penalty * d * d
            take = cand > best
            best[take], arg[take] = cand[take], src[take]
        score = best + np.where(valid[:, j], resp[:, j], 0.0)
        back[:, j] = arg
    path = np.zeros(na, np.int64)
    path[-1] = int(np.argmax(score))
    for j in range(na - 1, 0, -1):
        path[j - 1] = back[path[j], j]
    return path


def _longest_run(flag: np.ndarray, gap: int) -> tuple[int, int] | None:
    """The longest run of True in ``flag`` bridging gaps of up to ``gap`` False; (start, stop)."""
    from scipy.ndimage import binary_closing, label

    f = flag.copy()
    if gap > 0 and f.any():
        f = binary_closing(np.pad(f, gap), np.ones(2 * gap + 1, bool))[gap:-gap] | f
    lab, n = label(f)
    if n == 0:
        return None
    sizes = np.bincount(lab)[1:]
    k = int(np.argmax(sizes)) + 1
    idx = np.flatnonzero(lab == k)
    return int(idx[0]), int(idx[-1]) + 1


# --------------------------------------------------------------------------- 3D


def _smooth_on_head(head: Mesh, points: np.ndarray, smooth: float, spacing: float) -> np.ndarray:
    """Resample a 3D polyline by arc length, Gaussian-smooth it (sigma ``smooth`` mm), put it
    back on the head (closest points) and resample it ``spacing`` mm apart."""
    from scipy.ndimage import gaussian_filter1d

    from hairgraph.nodes.scalp import closest_points

    def resample(p, step):
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        s = np.concatenate([[0], np.cumsum(seg)])
        if s[-1] <= 0:
            return p[:1]
        t = np.linspace(0, s[-1], max(2, int(np.ceil(s[-1] / step)) + 1))
        return np.stack([np.interp(t, s, p[:, k]) for k in range(3)], axis=1)

    p = resample(np.asarray(points, np.float64), 0.5)
    if smooth > 0 and len(p) > 3:
        p = gaussian_filter1d(p, smooth / 0.5, axis=0, mode="nearest")
    p = closest_points(head, p)[0]
    return resample(p, spacing)


def polyline_distances(a: np.ndarray, b: np.ndarray) -> dict:
    """Symmetric distances (mm) between two 3D polylines: from ``a``'s points to ``b`` and back;
    ``mean`` is the mean of the two directions' means, ``max`` the larger maximum."""
    from hairgraph.nodes.types import Polyline3D

    from ._layers import distance_to_polyline

    ab = distance_to_polyline(np.asarray(a, np.float64), Polyline3D(np.asarray(b, np.float64)))
    ba = distance_to_polyline(np.asarray(b, np.float64), Polyline3D(np.asarray(a, np.float64)))
    return {"mean": 0.5 * (float(ab.mean()) + float(ba.mean())), "max": max(float(ab.max()), float(ba.max())),
            "found_to_true_mean": float(ab.mean()), "true_to_found_mean": float(ba.mean())}


# --------------------------------------------------------------------------- whorl


def _whorl(angle: np.ndarray, weight: np.ndarray, mask: np.ndarray, radius: float, step: int) -> tuple:
    """The point the orientation field radiates from: over candidate centres on a grid of
    ``step`` px inside ``mask``, the weighted mean of cos^2 between each pixel's orientation and
    the ray from the centre, within ``radius`` px (and beyond a quarter of it); the best
    centre (u, v) and its fit (0..1, 0.5 = chance)."""
    vv, uu = np.nonzero(mask & (weight > 0))
    if len(uu) == 0:
        return None, 0.0
    sub = max(1, len(uu) // 8000)
    uu, vv = uu[::sub].astype(np.float64), vv[::sub].astype(np.float64)
    a, w = angle[vv.astype(int), uu.astype(int)].astype(np.float64), weight[vv.astype(int), uu.astype(int)]
    ca, sa = np.cos(a), np.sin(a)
    cv_, cu_ = np.mgrid[0:mask.shape[0]:step, 0:mask.shape[1]:step]
    cand = mask[cv_, cu_]
    cu, cv = cu_[cand].astype(np.float64), cv_[cand].astype(np.float64)
    best, fit = None, -1.0
    for x, y in zip(cu, cv):
        du, dv = uu - x, vv - y
        r = np.hypot(du, dv)
        sel = (r < radius) & (r > 0.25 * radius)
        if sel.sum() < 50:
            continue
        cos = (ca[sel] * du[sel] + sa[sel] * dv[sel]) / r[sel]
        f = float((w[sel] * cos ** 2).sum() / max(w[sel].sum(), 1e-9))
        if f > fit:
            best, fit = (x, y), f
    return (None if best is None else np.array(best)), max(fit, 0.0)


# --------------------------------------------------------------------------- the node's work


def find_parting(capture: Capture, head: Mesh, orientation: OrientationMap | None = None,
                 scalp: SurfaceRegion | None = None, *, view: str | None = None, width: float = 3.0,
                 length: float = 12.0, smooth: float = 4.0, spacing: float = 1.0, min_confidence: float = 0.3,
                 min_length: float = 30.0, whorl_length: float = 4.0, max_side: int | None = 1296, log=None,
                 debug: dict | None = None) -> PartingFit:
    """Find the parting in the top view; see the module docstring. Lengths in mm. ``debug``, a
    dict, receives the intermediate pictures (evidence, line response, scalp mask, path)."""
    import cv2
    import logging

    from hairgraph.nodes.render import rasterize_mesh

    from ._nodes import lift_stroke

    log = log or logging.getLogger(__name__)
    top = top_view(capture, view)
    if max_side and orientation is None:
        top = _shrunk_view(top, int(max_side))
    cam = top.camera
    h, w = top.image.height, top.image.width
    if (cam.width, cam.height) != (w, h):
        raise NodeError(f"follicles.find_parting: view {top.name!r}: camera is {cam.width} x {cam.height} px, "
                        f"the image {w} x {h}", input="capture")
    raster = rasterize_mesh(head, cam)
    face = raster.face
    on_head = face >= 0
    if not on_head.any():
        raise NodeError(f"follicles.find_parting: the head is not in view {top.name!r}", input="head")
    fn = head.face_normals()
    toward = -np.asarray(cam.R, np.float64)[2]
    facing = np.zeros((h, w), bool)
    facing[on_head] = fn[face[on_head]] @ toward > 0.3
    mm_px = float(np.median(raster.depth[on_head])) / float(cam.K[0, 0])  # mm per pixel on the head
    px = lambda mm: max(float(mm) / mm_px, 0.5)  # noqa: E731
    hair = _hair_mask(top)
    if scalp is not None:
        if len(scalp.faces) != len(head.faces):
            raise NodeError("follicles.find_parting: the scalp region is on another mesh than the head "
                            f"({len(scalp.faces)} faces, the head {len(head.faces)})", input="scalp")
        mask = np.zeros((h, w), bool)
        mask[on_head] = np.asarray(scalp.faces, bool)[face[on_head]]
        mask &= facing
    else:
        from hairgraph.nodes.scalp import photo_scalp_faces

        try:
            faces = photo_scalp_faces(capture, head)[0]
        except NodeError as e:
            faces = None
            log.warning("find_parting: no scalp region from the photographs (%s); the hair mask of view %s "
                        "on the head's faces turned toward it instead", e, top.name)
        if faces is not None:
            mask = np.zeros((h, w), bool)
            mask[on_head] = faces[face[on_head]]
            mask &= facing
        elif hair is None:
            raise NodeError(f"follicles.find_parting: view {top.name!r} has no hair mask and no scalp region "
                            "is connected", input="scalp")
        else:
            from scipy.ndimage import binary_fill_holes

            filled = cv2.morphologyEx(hair.astype(np.uint8), cv2.MORPH_CLOSE, _disk(px(6.0))) != 0
            mask = facing & binary_fill_holes(filled)
    # the parting's own gap can be cut from a region found in the masks (a notch at the
    # front hairline, as wide as the skin shows): the region's convex hull in the view
    if mask.any():
        from skimage.morphology import convex_hull_image

        mask = convex_hull_image(mask) & facing
    if mask.sum() < 100:
        raise NodeError(f"follicles.find_parting: the scalp is not seen in view {top.name!r} "
                        f"({int(mask.sum())} px)", input="scalp" if scalp is not None else "capture")

    angles, conf = _orientation_of(top, orientation, mask, log)
    wgt = np.where(mask, conf, 0).astype(np.float32)
    if (wgt[mask] > 0.05).mean() < 0.05:
        raise NodeError(f"follicles.find_parting: no orientation where the scalp is in view {top.name!r} "
                        f"({100 * float((wgt[mask] > 0.05).mean()):.1f}% of its {int(mask.sum())} scalp px)",
                        input="orientation")
    hair_dir, _, wmean = _tensor(angles, wgt, px(3.0))
    # where the orientation is missing (the parting itself, gaps), the field's smoothed value
    # from around: a second, wider smoothing
    wide, _, _ = _tensor(angles, wgt, px(6.0))
    hair_dir = np.where(wmean > 0.05, hair_dir, wide)

    # scalp evidence: skin-coloured (or off the hair's colour) pixels, and gaps in the mask
    lab = _view_lab(top)
    hair_px = mask & (hair if hair is not None else True) & (wgt > 0.05)
    hair_lab = np.median(lab[hair_px], axis=0) if hair_px.any() else np.median(lab[mask], axis=0)
    skin_lab = _skin_colour(capture, head, top, lab, raster)
    # colour distances weigh lightness a third: lit hair is nearly as light as skin, its hue is not
    wl = np.array([1.0 / 3.0, 1.0, 1.0], np.float32)
    d_hair = np.linalg.norm((lab - hair_lab) * wl, axis=2)
    if skin_lab is not None:
        d_skin = np.linalg.norm((lab - skin_lab) * wl, axis=2)
        evidence = d_hair ** 2 / np.maximum(d_hair ** 2 + d_skin ** 2, 1e-6)
    else:
        evidence = np.clip(d_hair / max(float(np.percentile(d_hair[mask], 99)), 1e-6), 0, 1)
    if hair is not None:  # and the gaps of the hair mask, as much
        evidence = 0.5 * (evidence + (~hair).astype(np.float32))
    # on the whole head facing the view (a region's edge is no line), searched in the region
    evidence = np.where(facing, evidence, 0).astype(np.float32)

    line_dir = (hair_dir + np.pi / 2) % np.pi
    inner = cv2.erode(mask.astype(np.uint8), _disk(px(3.0))) != 0
    resp = _oriented_response(evidence, line_dir, px(width), px(length), inner)

    # the head's front-back axis in the image, and a (lateral, along) grid over the scalp
    centre3 = np.nanmedian(raster.position[mask], axis=0).astype(np.float64)
    c2, f2 = cam.project(np.stack([centre3, centre3 + 50.0 * FRONT]))
    ax = (c2 - f2) / max(np.linalg.norm(c2 - f2), 1e-9)  # front -> back in the image
    # a parting runs front to back: where the hair runs along that axis (behind a whorl, down
    # the back) a bright line across it is no parting; the response fades out beyond 45 deg
    align = np.cos(line_dir - np.arctan2(ax[1], ax[0])) ** 2
    resp = resp * np.clip((align - 0.5) / 0.5, 0, 1).astype(np.float32)
    lat = np.array([-ax[1], ax[0]])
    vv, uu = np.nonzero(mask)
    rel = np.stack([uu - c2[0], vv - c2[1]], axis=1)
    ta, tb = rel @ ax, rel @ lat
    a_s = np.arange(np.floor(ta.min()), np.ceil(ta.max()) + 1)
    b_s = np.arange(np.floor(tb.min()), np.ceil(tb.max()) + 1)
    A, B = np.meshgrid(a_s, b_s)  # rows: lateral, columns: along
    mapx = (c2[0] + A * ax[0] + B * lat[0]).astype(np.float32)
    mapy = (c2[1] + A * ax[1] + B * lat[1]).astype(np.float32)
    R = cv2.remap(resp, mapx, mapy, cv2.INTER_LINEAR, borderValue=0)
    V = cv2.remap(inner.astype(np.float32), mapx, mapy, cv2.INTER_NEAREST, borderValue=0) > 0.5
    scale = _ideal_response(px(width), px(length))  # a full-contrast line as wide as the detector
    Rn = np.where(V, np.clip(R / scale, -1, 1), 0)
    path = _best_path(Rn, V, max_step=1, penalty=0.05)
    along_resp = Rn[path, np.arange(len(a_s))]
    from scipy.ndimage import gaussian_filter1d

    sm = gaussian_filter1d(along_resp, px(3.0), mode="nearest")
    # the run: where the path's response is a good part of its best (a parting fades out at
    # its ends); its contrast is in units of a full-contrast line
    strong = sm > max(0.25 * float(sm.max(initial=0.0)), 0.02)
    run = _longest_run(strong, int(round(px(10.0))))
    details: dict = {"view": top.name, "mm_per_px": mm_px, "scalp_px": int(mask.sum())}
    if debug is not None:
        debug.update(evidence=evidence, resp=resp, mask=mask, hair_dir=hair_dir, Rn=Rn, path=path, sm=sm,
                     a_s=a_s, b_s=b_s, c2=c2, ax=ax, lat=lat)
    if run is not None:
        s0, s1 = run
        details["line_px"] = s1 - s0
        stroke = np.stack([c2[0] + a_s[s0:s1] * ax[0] + b_s[path[s0:s1]] * lat[0],
                           c2[1] + a_s[s0:s1] * ax[1] + b_s[path[s0:s1]] * lat[1]], axis=1)
        contrast = float(np.mean(sm[s0:s1]))
        # how well the hair runs across the line on either side (|sin| of hair vs line tangent)
        tang = np.gradient(stroke, axis=0)
        tang_a = np.arctan2(tang[:, 1], tang[:, 0])
        side = px(4.0)
        nrm = np.stack([-np.sin(tang_a), np.cos(tang_a)], axis=1)
        across = []
        for sgn in (-1, 1):
            q = np.rint(stroke + sgn * side * nrm).astype(np.int64)
            q[:, 0] = np.clip(q[:, 0], 0, w - 1)
            q[:, 1] = np.clip(q[:, 1], 0, h - 1)
            hd = hair_dir[q[:, 1], q[:, 0]]
            across.append(np.abs(np.sin(hd - tang_a)))
        across = float(np.mean(np.concatenate(across)))
        length_mm = (s1 - s0) * mm_px
        length_score = float(np.clip(length_mm / max(min_length, 1e-6), 0, 1))
        confidence = float(np.clip((contrast - 0.03) / 0.07, 0, 1) * np.clip((across - 0.5) / 0.4, 0, 1)
                           * length_score)
        details.update({"contrast": contrast, "across": across, "length_mm": length_mm})
    else:
        stroke = np.zeros((0, 2))
        confidence = 0.0
    details["line_confidence"] = confidence

    whorl_uv, fit = _whorl(hair_dir, np.where(mask, wmean, 0), mask, px(25.0), max(int(px(3.0)), 1))
    details["whorl_fit"] = fit
    whorl3 = np.zeros(3)
    if whorl_uv is not None:
        wp = lift_stroke(head, cam, whorl_uv[None])
        if len(wp):
            whorl3 = wp[0]

    if confidence >= min_confidence and len(stroke) >= 2:
        pts = lift_stroke(head, cam, stroke)
        if len(pts) >= 2:
            pts = _smooth_on_head(head, pts, smooth, spacing)
            if (pts[0] - pts[-1]) @ FRONT < 0:  # front to back
                pts = pts[::-1]
            return PartingFit(pts, confidence, "line", top.name, stroke, whorl3, details)
    if whorl_uv is None:
        raise NodeError(f"follicles.find_parting: neither a parting line nor a whorl in view {top.name!r}",
                        input="orientation")
    # the fallback: a short segment through the whorl along the head's front-back axis
    half = 0.5 * whorl_length / mm_px
    seg = np.stack([whorl_uv - half * ax, whorl_uv + half * ax])
    pts = lift_stroke(head, cam, seg)
    if len(pts) < 2:
        pts = np.stack([whorl3, whorl3])
    pts = _smooth_on_head(head, pts, 0.0, min(spacing, whorl_length / 4))
    if (pts[0] - pts[-1]) @ FRONT < 0:
        pts = pts[::-1]
    wconf = float(np.clip((fit - 0.5) / 0.4, 0, 1))
    details["whorl_confidence"] = wconf
    return PartingFit(pts, confidence, "whorl", top.name, seg, whorl3, details)
