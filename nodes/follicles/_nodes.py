"""The follicle nodes: the parting on the head, HCP follicles, layers (paper §4.2, §5)."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import Capture, Follicles, Mesh, Polyline3D, SurfaceRegion, VoxelGrid

from ._hcp import hcp_follicles
from ._layers import assign_layers, distance_to_polyline, layer_count, order_by_distance

__all__ = ["parting", "hcp", "layers", "lift_stroke"]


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
