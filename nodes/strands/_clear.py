"""Keep strands out of the head: an exact inside test on the head mesh, then a push to the surface."""

from __future__ import annotations

from typing import Annotated

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import Mesh, Strands

__all__ = ["clear_head", "push_out_of_mesh"]


def _near_head(mesh: Mesh, points: np.ndarray, band: float) -> np.ndarray:
    """Indices of the points that may lie inside the head or within ``band`` mm of it: the
    head voxelised (1 mm, coarser for a large one) and dilated rules out the far points
    cheaply, so the exact tests only see the few near the surface."""
    from scipy import ndimage

    from hairgraph.nodes.voxels import voxelize_solid

    lo, hi = mesh.bounds()
    steps = 2  # margin voxels: a point within band of the surface lies within band + 2 edges
    edge = max(1.0, float(np.prod(hi - lo + 2 * band)) ** (1 / 3) / 400.0)  # at most ~64 M voxels
    pad = band + (steps + 2) * edge
    lo, hi = lo - pad, hi + pad
    shape = tuple(int(s) for s in np.ceil((hi - lo) / edge).astype(int) + 1)
    inside = voxelize_solid(mesh, lo, edge, shape)
    # 26-connected steps reach every voxel centre within (Chebyshev, so also Euclidean) distance
    near_mask = ndimage.binary_dilation(inside, structure=np.ones((3, 3, 3), bool),
                                        iterations=int(np.ceil(band / edge)) + steps)
    idx = np.floor((points - lo) / edge + 0.5).astype(np.int64)
    on_grid = np.all((idx >= 0) & (idx < np.array(shape)), axis=1)
    near = np.zeros(len(points), bool)
    i = idx[on_grid]
    near[on_grid] = near_mask[i[:, 0], i[:, 1], i[:, 2]]
    return np.flatnonzero(near)


def push_out_of_mesh(mesh: Mesh, points: np.ndarray, clearance: float) -> tuple[np.ndarray, int]:
    """Move every point inside ``mesh``, or nearer its surface than ``clearance`` mm, to
    ``clearance`` mm outside the nearest surface point (along the outward direction from it).

    Returns the moved points (a float copy) and how many moved."""
    from hairgraph.nodes.scalp import closest_points
    from hairgraph.nodes.voxels import inside_mesh

    pts = np.array(points, np.float64)
    cand = _near_head(mesh, pts, clearance)
    if len(cand) == 0:
        return pts, 0
    closest, face, dist = closest_points(mesh, pts[cand])
    inside = inside_mesh(mesh, pts[cand])
    move = inside | (dist < clearance)
    if not move.any():
        return pts, 0
    c, f, d, ins = closest[move], face[move], dist[move], inside[move]
    away = pts[cand[move]] - c
    # the outward direction: from the surface to an outside point, the reverse for one
    # inside; the face normal where the point lies (almost) on the surface
    normal = mesh.face_normals()[f]
    direction = np.where(ins[:, None], -away, away)
    ok = d > 1e-6
    direction[ok] /= d[ok, None]
    direction[~ok] = normal[~ok]
    # a point exactly on the surface, or just inside where the mesh winds inward: take the
    # side the inside test says is outside
    pts[cand[move]] = c + clearance * direction
    return pts, int(move.sum())


@node("strands.clear_head", version=1)
def clear_head(strands: Strands, head: Mesh, *,
               clearance: Annotated[float, Range(0.0, 10.0, exclusive_min=True)] = 0.5,
               ctx: Context) -> Strands:
    """Move every strand point that lies inside the head, or nearer it than ``clearance``,
    to ``clearance`` mm outside the nearest point of the head's surface.

    Parameters
    ----------
    strands : Strands
        Strands, e.g. after growth and smoothing.
    head : Mesh
        The head mesh (closed or open: boundaries are capped for the inside test).
    clearance : float
        The distance from the head surface every point keeps, mm. Roots, which lie on the
        scalp, move out by this much.

    Returns
    -------
    Strands
        The same strands (counts, ids, layers, widths, colours) with no point inside the
        head or within ``clearance`` of it.

    Notes
    -----
    Growth runs on voxels: a voxel counts as hair when its centre lies outside the head, so
    a strand may cut a corner of the head inside a boundary voxel, and smoothing may pull a
    point across the surface. The test here is exact (ray parity against the mesh,
    :func:`hairgraph.nodes.voxels.inside_mesh`, and closest points on its triangles), so
    "no point in the head" holds for the mesh itself, not its voxels. Points far from the
    head are ruled out first on a voxelised, dilated head. Not in the
    paper (§6.2 keeps strands out of the head only through the voxel region).

    Examples
    --------
    >>> cleared = clear_head(strands, head, clearance=0.5)  # doctest: +SKIP
    """
    if len(head.faces) == 0:
        raise NodeError("the head mesh has no faces", input="head")
    pts = np.asarray(strands.points)
    if len(pts) and not np.all(np.isfinite(pts)):
        raise NodeError("strand points are not all finite", input="strands")
    moved_pts, moved = push_out_of_mesh(head, pts, clearance)
    ctx.log.info("clear_head: %d of %d points (%.3f%%) moved to %.2f mm outside the head", moved, len(pts),
                 100.0 * moved / max(len(pts), 1), clearance)
    return Strands(points=moved_pts.astype(np.float32), counts=strands.counts, follicle_ids=strands.follicle_ids,
                   layers=strands.layers, widths=strands.widths, colors=strands.colors)
