"""The follicle nodes: the parting on the head, HCP follicles, layers (paper §4.2, §5)."""

from __future__ import annotations

from typing import Annotated, Literal, NamedTuple

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import Capture, Follicles, Mesh, OrientationMap, Polyline3D, SurfaceRegion, VoxelGrid

from ._hcp import hcp_follicles
from ._layers import assign_layers, distance_to_polyline, layer_count, order_by_distance

__all__ = ["parting", "find_parting", "PartingOutputs", "hcp", "layers", "lift_stroke"]


class PartingOutputs(NamedTuple):
    parting: Polyline3D
    confidence: float


def lift_stroke(mesh: Mesh, camera, stroke: np.ndarray) -> np.ndarray:
    """The points (K, 3) of ``mesh`` seen through a 2D stroke (P, 2) in ``camera``: the stroke
    resampled at about one point per pixel, each pixel's ray intersected with the visible
    face (z-buffer) at that pixel; pixels that miss the mesh are left out."""
    from hairgraph.nodes.render import rasterize_mesh

    stroke = np.asarray(stroke, np.float64).reshape(-1, 2)
    if len(stroke) > 1:
        seg = np.linalg.norm(np.diff(stroke, axis=0), axis=1)
        s = np.concatenate([[0], np.cumsum(seg)])
        t = np.linspace(0, s[-1], max(2, int(np.ceil(s[-1])) + 1))
        stroke = np.stack([np.interp(t, s, stroke[:, 0]), np.interp(t, s, stroke[:, 1])], axis=1)
    raster = rasterize_mesh(mesh, camera)
    px = np.rint(stroke).astype(np.int64)
    h, w = raster.face.shape
    ok = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    stroke, px = stroke[ok], px[ok]
    face = raster.face[px[:, 1], px[:, 0]]
    hit = face >= 0
    stroke, px, face = stroke[hit], px[hit], face[hit]
    if len(face) == 0:
        return np.zeros((0, 3))
    p0 = raster.position[px[:, 1], px[:, 0]].astype(np.float64)
    n = mesh.face_normals()[face]
    origin, ray = camera.rays(stroke)
    denom = (ray * n).sum(axis=1)
    good = np.abs(denom) > 1e-6
    t = np.where(good, ((p0 - origin) * n).sum(axis=1) / np.where(good, denom, 1.0), 0.0)
    exact = origin + t[:, None] * ray
    return np.where(good[:, None], exact, p0)


@node("follicles.parting", version=1)
def parting(capture: Capture, head: Mesh, *, ctx: Context) -> Polyline3D:
    """The parting stroke drawn on the top photograph, lifted onto the head (paper §4.2, §5.2).

    Parameters
    ----------
    capture : Capture
        Holds the parting stroke (pixels of the view ``parting_view``) and that view's camera.
    head : Mesh
        The head model the stroke is lifted onto.

    Returns
    -------
    Polyline3D
        The parting on the head surface, one point per stroke pixel that sees the head.

    Notes
    -----
    Each pixel along the stroke is cast as a ray through the view's camera and meets the
    visible head surface (the rasterised z-buffer of render.rasterize_mesh, refined to the
    exact ray-face intersection). The hair is what the photograph shows of the scalp, so the
    head (not the shell) carries the parting the follicle distances D_i of eq 7 refer to.

    Examples
    --------
    >>> line = parting(capture, head)  # doctest: +SKIP
    """
    stroke = np.asarray(capture.parting_stroke, np.float64)
    if stroke.size == 0:
        raise NodeError("the capture has no parting stroke", input="capture")
    try:
        view = capture.view(capture.parting_view)
    except KeyError:
        raise NodeError(f"the parting names view {capture.parting_view!r}, which the capture does not have",
                        input="capture") from None
    points = lift_stroke(head, view.camera, stroke)
    if len(points) == 0:
        raise NodeError(f"the parting stroke does not meet the head in view {view.name!r}", input="capture")
    ctx.log.info("parting: %d points on the head from view %s", len(points), view.name)
    return Polyline3D(points=points.astype(np.float64), closed=False)


@node("follicles.find_parting", version=1)
def find_parting(capture: Capture, head: Mesh, orientation: OrientationMap | None = None,
                 scalp: SurfaceRegion | None = None, *, view: str = "",
                 width: Annotated[float, Range(0.5, 20.0)] = 3.0,
                 length: Annotated[float, Range(1.0, 60.0)] = 12.0,
                 smooth: Annotated[float, Range(0.0, 50.0)] = 4.0,
                 spacing: Annotated[float, Range(0.1, 10.0)] = 1.0,
                 min_confidence: Annotated[float, Range(0.0, 1.0)] = 0.3,
                 min_length: Annotated[float, Range(1.0, None)] = 30.0,
                 whorl_length: Annotated[float, Range(0.5, 50.0)] = 4.0,
                 max_side: Annotated[int, Range(0, 16384)] = 1296,
                 ctx: Context) -> PartingOutputs:
    """The parting found in the top photograph, on the head: no hand-drawn stroke (issue 16).

    Parameters
    ----------
    capture : Capture
        Needs a view that looks down on the head (within 45 deg of -Y: the capture's
        ``parting_view`` when it does, else the one looking down the most), with its photograph
        and hair mask; the other views' masks give the skin colour when the top view shows no skin.
    head : Mesh
        The head the parting is found and lifted onto.
    orientation : OrientationMap, optional
        2D hair orientation with a map of the top view (``image.gabor_orientation``); without
        it the top view's orientation is computed here (a Gabor bank of 36 orientations).
    scalp : SurfaceRegion, optional
        The follicle region on ``head`` (``scalp.region``, ``scalp.from_photos``); without it
        the region is found from the capture's masks as ``scalp.from_photos`` finds it (or, if
        that fails, the top view's hair mask on the head's faces turned toward that view).
    view : str
        The view to look in ("" = chosen as above).
    width : float
        Width (mm, sigma across) of the line the parting is looked for as.
    length : float
        Length (mm, sigma along) over which the line detector averages.
    smooth : float
        Gaussian smoothing (mm, sigma along the curve) of the lifted 3D parting.
    spacing : float
        Distance (mm) between the returned parting's points.
    min_confidence : float
        Below this confidence the crown's whorl is returned instead of a line (a warning).
    min_length : float
        A line this long (mm) or longer gets full marks for length in the confidence.
    whorl_length : float
        Length (mm) of the short segment returned at the whorl.
    max_side : int
        Without ``orientation``, the top view is analysed shrunk to at most this many pixels on
        its longer side (photograph area-averaged, masks and camera with it): lengths are in
        mm, and the 2 mm-wide line of scalp is still several pixels wide on a head that fills
        1296 px; 0 keeps the photograph's size.

    Returns
    -------
    PartingOutputs
        ``parting``: Polyline3D on the head surface, front to back, ``spacing`` mm apart (the
        type ``follicles.parting`` returns; ``follicles.layers`` takes either).
        ``confidence``: 0..1, how clearly the top view shows a parting line (0 = none; the
        whorl was returned).

    Notes
    -----
    2D orientations are unsigned (mod 180 deg), so the flip of the hair's direction across
    the parting is not in the orientation field itself: hair crossing a line and hair leaving
    it on both sides have the same orientations. The sidedness is imposed instead: a line is
    a parting candidate where the hair on either side runs *across* it (the line direction is
    perpendicular to the local orientation of the doubled-angle field, Gaussian-smoothed as a
    structure tensor) and scalp shows through along it. Per pixel of the head in the top view
    (rasterised through its camera, faces turned toward it): the evidence of scalp is the
    mean of how much nearer its CIE Lab colour is to the skin (the head's pixels outside the
    hair masks) than to the hair (the median hair colour on the scalp; lightness weighs a
    third: lit hair is nearly as light as skin, not as red) and whether the hair mask has a
    gap there; a bright-line detector (minus the second derivative of an
    elongated Gaussian, ``width`` by ``length``) is applied to it in the direction across
    the hair at each pixel, and faded out where that direction is more than 45 deg off the
    head's front-back axis (+Z projected). Dynamic programming finds the best path along
    that axis, inside the scalp region's convex hull in the view (a region found in the
    masks may have the parting's gap cut out at the hairline); its longest run above 35% of its peak response is the parting in 2D, lifted
    onto the head with ``lift_stroke`` (as ``follicles.parting`` lifts a drawn stroke),
    smoothed by ``smooth``, put back on the surface (``scalp.closest_points``) and resampled.

    Confidence = contrast x across x length: the run's mean response in units of a
    full-contrast line (0.03 -> 0, 0.10 -> 1), the mean |sin| between the hair 4 mm either
    side and the line (0.5 -> 0, 0.9 -> 1), and its length over ``min_length``.

    Fallback (hair combed back, a whorl, no clear line: confidence below
    ``min_confidence``): the whorl, the point the orientation field radiates from (the
    candidate centre whose rays the orientations within 25 mm follow best), returned as a
    ``whorl_length`` mm segment through it along the front-back axis, with a warning; the
    confidence stays the line's (low).

    Measured (symmetric mean distance to the true parting; benchmarks/bench_find_parting.py):
    the accuracy suite's captures (1296 x 972, 23,000 strands) 0.65 / 2.84 / 2.40 / 2.35 mm
    (straight-centre, bob-side, wavy, short-side; the wavy one misses the front 25 mm, hidden
    under the waves); small captures (648 x 486 and 1296 x 972, 3,000-8,000 strands,
    centre and side) 0.5-3.2 mm.

    Examples
    --------
    >>> out = find_parting(capture, capture.head)  # doctest: +SKIP
    >>> out.parting.points.shape[1], 0.0 <= out.confidence <= 1.0  # doctest: +SKIP
    (3, True)
    """
    from ._find_parting import find_parting as _find

    if head is None or len(head.faces) == 0:
        raise NodeError("follicles.find_parting: the head mesh has no faces", input="head")
    fit = _find(capture, head, orientation, scalp, view=view or None, width=width, length=length, smooth=smooth,
                spacing=spacing, min_confidence=min_confidence, min_length=min_length, whorl_length=whorl_length,
                max_side=max_side or None, log=ctx.log)
    d = fit.details
    if fit.kind == "whorl":
        w = fit.whorl
        ctx.log.warning("find_parting: no parting line in view %s (confidence %.2f < %.2f); the crown's whorl "
                        "at (%.1f, %.1f, %.1f) mm instead (radial fit %.2f), a %.0f mm segment", fit.view,
                        fit.confidence, min_confidence, w[0], w[1], w[2], d.get("whorl_fit", 0.0), whorl_length)
    else:
        ctx.log.info("find_parting: a %.0f mm parting line in view %s, %d points, confidence %.2f (contrast %.3f, "
                     "across %.2f)", d.get("length_mm", 0.0), fit.view, len(fit.points), fit.confidence,
                     d.get("contrast", 0.0), d.get("across", 0.0))
    return PartingOutputs(Polyline3D(points=np.asarray(fit.points, np.float64), closed=False), float(fit.confidence))


@node("follicles.hcp", version=1)
def hcp(region: SurfaceRegion, *, spacing: Annotated[float, Range(0.05, None)] = 2.0,
        count: Annotated[int | None, Range(0, None)] = None, ctx: Context) -> Follicles:
    """Follicles on the scalp region by hexagonal close packing of spheres (paper §5.1).

    Parameters
    ----------
    region : SurfaceRegion
        The follicle region on the head (scalp.region).
    spacing : float
        Sphere diameter, mm: the distance between neighbouring follicles of a hexagonal
        packing of the same density. Ignored when ``count`` is given.
    count : int or None
        Target number of follicles: the spacing is searched so that the packing yields at
        least this many, and the surplus (under 1 %) is dropped evenly. 0: no follicles (an
        empty set), so that one graph input can turn their use off (reconstruct.json's render
        roots with ``render_strands`` 0).

    Returns
    -------
    Follicles
        Positions on the head surface, normals (the mesh's, interpolated), ids in lattice
        order; no layers yet.

    Notes
    -----
    A box around the region is filled with spheres in hexagonal close packing (layers along
    Y). *Reading* of "spheres touching the surface": a sphere touches when its centre lies
    within half a layer distance (spacing / sqrt(6)) of the surface, so each surface point is
    claimed by one lattice layer on average and the follicle density equals a hexagonal
    packing of that spacing, 2 / (sqrt(3) spacing^2). Kept spheres are those whose closest
    surface point lies inside the region; that point (the centre snapped to the surface) is
    the follicle. Where the surface cuts the lattice layers obliquely, neighbours from two
    layers mix: nearest-neighbour distances then range from about 0.6 to 1 spacing.

    Examples
    --------
    >>> follicles = hcp(region, count=23000)  # doctest: +SKIP
    """
    if count is None and not spacing > 0:
        raise NodeError("give a positive spacing or a count", input="spacing")
    out = hcp_follicles(region, spacing, count, log=ctx.log)
    ctx.log.info("hcp: %d follicles", len(out))
    return out


@node("follicles.layers", version=1)
def layers(follicles: Follicles, parting: Polyline3D, grid: VoxelGrid | None = None, *,
           layers: int | Literal["auto"] = "auto",
           thickness: Annotated[float, Range(0.0, None, exclusive_min=True)] = 40.0,
           edge: Annotated[float, Range(0.0, None, exclusive_min=True)] = 1.0,
           ctx: Context) -> Follicles:
    """Number the follicles by distance to the parting and split them into layers (eq 7).

    Parameters
    ----------
    follicles : Follicles
        Follicles on the scalp (follicles.hcp).
    parting : Polyline3D
        The parting on the head (follicles.parting).
    grid : VoxelGrid, optional
        The hair region; with ``layers="auto"`` its median hair thickness gives L (eq 11).
    layers : int or "auto"
        L. "auto": eq 11, L = 2 mu / epsilon, with mu and epsilon from ``grid`` when connected,
        else from ``thickness`` and ``edge``.
    thickness : float
        mu of eq 11, mm, used for "auto" without a grid (paper: 4 cm).
    edge : float
        epsilon of eq 11, mm, used for "auto" without a grid (paper: 1 mm).

    Returns
    -------
    Follicles
        The follicles ordered by increasing distance D_i to the parting and renumbered
        0..N-1 in that order (ties keep their previous order), each with its distance and its
        layer J_i.

    Notes
    -----
    Eq 7: J_i = int(L (D_i - D_min) / (D_max - D_min)) + 1, *reading*: clamped to L (the
    farthest follicle would get L + 1). D_i is the Euclidean distance to the nearest segment
    of the parting polyline.

    Examples
    --------
    >>> numbered = layers(follicles, parting, grid, layers="auto")  # doctest: +SKIP
    """
    if len(follicles) == 0:
        raise NodeError("no follicles", input="follicles")
    if len(parting.points) == 0:
        raise NodeError("the parting has no points", input="parting")
    if layers == "auto":
        count = layer_count(grid) if grid is not None else max(1, int(round(2 * thickness / edge)))
    else:
        count = int(layers)
    if count < 1:
        raise NodeError(f"layers must be at least 1, got {count}", input="layers")
    d = distance_to_polyline(follicles.positions, parting)
    out = order_by_distance(follicles, d, assign_layers(d, count))
    ctx.log.info("layers: L = %d; D from %.1f to %.1f mm", count, float(d.min()), float(d.max()))
    return out
