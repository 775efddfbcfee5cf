"""Keep strands out of the head: an exact inside test on the head mesh, then a push to the surface."""

from __future__ import annotations

from typing import Annotated

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import Mesh, Strands

__all__ = ["clear_head", "push_out_of_mesh", "push_out_inside"]


def _near_head(mesh: Mesh, points: np.ndarray, band: float) -> np.ndarray:
    """Indices of the points that may lie inside the head or within ``band`` mm of it: the
    head voxelised (1 mm, coarser for a large one) and dilated rules out the far points
    cheaply, so the exact tests only see the few near the surface."""
    from scipy import ndimage

    from hairgraph.nodes.voxels import voxelize_solid

    lo, hi = mesh.bounds()
    steps = 2  # margin voxels: a point inside or within band lies within band + 2 edges of a centre inside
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


def push_out_of_mesh(mesh: Mesh, points: np.ndarray, clearance: float, *,
                     near: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Move every point inside ``mesh`` to ``clearance`` mm outside the nearest point of its
    surface (along the outward direction from it).

    ``near``: the indices of the points that may lie inside (a superset, e.g. from
    :func:`hairgraph.nodes.strands._interpolate.head_candidates`), when the caller has them;
    None: found here on the voxelised head.

    Returns the moved points (a float copy) and how many moved."""
    pts = np.array(points, np.float64)
    _, moved = push_out_inside(mesh, pts, clearance, near=near)
    return pts, int(len(moved))


def push_out_inside(mesh: Mesh, pts: np.ndarray, clearance: float, *,
                    near: np.ndarray | None = None, rounds: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """:func:`push_out_of_mesh` in place on a float64 array: returns the indices of the points
    that were inside (and moved) and of those still inside after ``rounds`` more pushes
    (almost always none). A point pushed out of a fold of the surface (between the lips, an
    ear against the head) can land inside another part of it: it is pushed on from there."""
    moved, still = _push_once(mesh, pts, clearance, near)
    for _ in range(rounds):
        if len(still) == 0:
            break
        _, still = _push_once(mesh, pts, clearance, still)
    return moved, still


def _push_once(mesh: Mesh, pts: np.ndarray, clearance: float,
               near: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """One push of the points inside (among ``near``, or found here): their indices, and
    those whose push the parity test still finds inside."""
    from hairgraph.nodes.scalp import closest_points
    from hairgraph.nodes.voxels import inside_mesh

    none = np.zeros(0, np.int64)
    cand = _near_head(mesh, pts, 0.0) if near is None else np.asarray(near, np.int64)
    if len(cand) == 0:
        return none, none
    idx = cand[inside_mesh(mesh, pts[cand])]
    if len(idx) == 0:
        return none, none
    c, f, d = closest_points(mesh, pts[idx])
    # outward: from the point (inside) to the surface; the face normal where the point lies
    # (almost) on the surface
    direction = c - pts[idx]
    ok = d > 1e-6
    direction[ok] /= d[ok, None]
    direction[~ok] = mesh.face_normals()[f[~ok]]
    pushed = c + clearance * direction
    # ray parity can misjudge a point a hair's breadth from the surface (a ray through an
    # edge): a pushed point the test still finds inside went the wrong way, so it goes the
    # other way; one still inside then takes its face's outward normal. Only the points a
    # round moved are tested again.
    test = np.arange(len(idx))
    for attempt in range(3):
        wrong = test[inside_mesh(mesh, pushed[test])] if len(test) else test
        if len(wrong) == 0 or attempt == 2:
            break
        direction[wrong] = -direction[wrong] if attempt == 0 else mesh.face_normals()[f[wrong]]
        pushed[wrong] = c[wrong] + clearance * direction[wrong]
        test = wrong
    pts[idx] = pushed
    return idx, idx[wrong]


@node("strands.clear_head", version=2)
def clear_head(strands: Strands, head: Mesh, *,
               clearance: Annotated[float, Range(0.0, 10.0, exclusive_min=True)] = 0.5,
               ctx: Context) -> Strands:
    """Move every strand point that lies inside the head to ``clearance`` mm outside the
    nearest point of the head's surface.

    Parameters
    ----------
    strands : Strands
        Strands, e.g. after growth and smoothing.
    head : Mesh
        The head mesh (closed or open: boundaries are capped for the inside test).
    clearance : float
        How far outside the surface a point from inside lands, mm. Points outside the head
        stay where they are, however near.

    Returns
    -------
    Strands
        The same strands (counts, ids, layers, widths, colours per strand and per point)
        with no point inside the head.

    Notes
    -----
    Growth runs on voxels: a voxel counts as hair when its centre lies outside the head, so
    a strand may cut a corner of the head inside a boundary voxel, and smoothing may pull a
    point across the surface. The test here is exact (ray parity against the mesh,
    :func:`hairgraph.nodes.voxels.inside_mesh`, then closest points on its triangles for
    the points inside), so "no point in the head" holds for the mesh itself, not its voxels;
    a pushed point the parity test still finds inside (a ray through an edge) is pushed the
    other way, and one pushed out of a fold into another part of the head (between the lips)
    is pushed on from there, up to four times. Points far from the head are ruled out first on a voxelised, dilated head
    (only the few near the surface meet the exact tests). Not in the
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
    moved_pts = np.array(pts, np.float64)
    moved, still = push_out_inside(head, moved_pts, clearance)
    if len(still):
        ctx.log.warning("clear_head: %d points still inside the head after 5 pushes", len(still))
    moved = len(moved)
    ctx.log.info("clear_head: %d of %d points (%.3f%%) inside the head moved to %.2f mm outside it", moved, len(pts),
                 100.0 * moved / max(len(pts), 1), clearance)
    return Strands(points=moved_pts.astype(np.float32), counts=strands.counts, follicle_ids=strands.follicle_ids,
                   layers=strands.layers, widths=strands.widths, colors=strands.colors,
                   point_colors=strands.point_colors)
