"""Follicle layers (paper §5.2, eq 7) and the layer count from the hair thickness (§6.3, eq 11)."""

from __future__ import annotations

import numpy as np

from hairgraph import NodeError
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_HEAD, VOXEL_SCALP, Follicles, Polyline3D, VoxelGrid

__all__ = ["assign_layers", "hair_thickness", "layer_count", "distance_to_polyline", "order_by_distance"]


def assign_layers(distance: np.ndarray, layers: int) -> np.ndarray:
    """Eq 7: J_i = int(L (D_i - D_min) / (D_max - D_min)) + 1, clamped to L.

    Parameters
    ----------
    distance : ndarray (N,)
        Distance of each follicle to the parting, mm.
    layers : int
        L, the number of layers (>= 1).

    Returns
    -------
    ndarray (N,) int32
        Layer number per follicle, 1..L. All follicles get layer 1 when every distance is
        equal.

    Examples
    --------
    >>> assign_layers(np.array([0.0, 1.0, 2.0, 4.0]), 2).tolist()
    [1, 1, 2, 2]
    """
    d = np.asarray(distance, np.float64)
    if len(d) == 0:
        return np.zeros(0, np.int32)
    lo, hi = float(d.min()), float(d.max())
    if not hi > lo:
        return np.ones(len(d), np.int32)
    j = np.floor(layers * (d - lo) / (hi - lo)).astype(np.int64) + 1
    return np.minimum(j, layers).astype(np.int32)  # the farthest follicle would get L + 1


def hair_thickness(grid: VoxelGrid) -> float:
    """mu of eq 11: the median hair thickness over the scalp, in mm.

    From each hair voxel next to the head (``VOXEL_SCALP``; else any hair voxel with a head
    6-neighbour) march along its outward normal in half-voxel steps until leaving the hair
    region; the thickness is the marched distance. Raises :class:`NodeError` when the grid
    has no hair voxel next to the head.
    """
    labels = grid.labels
    hair = (labels & VOXEL_HAIR) != 0
    scalp = hair & ((labels & VOXEL_SCALP) != 0)
    if not scalp.any():
        head = (labels & VOXEL_HEAD) != 0
        near = np.zeros_like(head)
        for axis in range(3):
            for shift in (1, -1):
                near |= np.roll(head, shift, axis=axis)
        scalp = hair & near
    idx = np.argwhere(scalp)
    if len(idx) == 0:
        raise NodeError("the voxel grid has no hair voxel next to the head: cannot measure the hair thickness",
                        input="grid")
    if len(idx) > 20000:  # a median needs no more
        idx = idx[np.linspace(0, len(idx) - 1, 20000).astype(np.int64)]
    n = grid.normals[idx[:, 0], idx[:, 1], idx[:, 2]].astype(np.float64)
    ok = np.linalg.norm(n, axis=1) > 0.5
    idx, n = idx[ok], n[ok]
    if len(idx) == 0:
        raise NodeError("the voxel grid's scalp voxels have no normals", input="grid")
    start = grid.centers(idx)
    length = np.zeros(len(idx))
    alive = np.ones(len(idx), bool)
    h = 0.5 * grid.edge
    for _ in range(4 * sum(grid.shape)):
        if not alive.any():
            break
        a = np.flatnonzero(alive)
        p = start[a] + (length[a] + h)[:, None] * n[a]
        vi = grid.index_of(p)
        inside = grid.contains(vi)
        vi = np.clip(vi, 0, np.array(grid.shape) - 1)
        inside &= hair[vi[:, 0], vi[:, 1], vi[:, 2]]
        length[a[inside]] += h
        alive[a[~inside]] = False
    return float(np.median(length + 0.5 * grid.edge))


def layer_count(grid: VoxelGrid) -> int:
    """Eq 11: L = 2 mu / epsilon, with mu from :func:`hair_thickness` and epsilon the voxel
    edge (at least 1)."""
    return max(1, int(round(2.0 * hair_thickness(grid) / grid.edge)))


def distance_to_polyline(points: np.ndarray, polyline: Polyline3D) -> np.ndarray:
    """Euclidean distance (N,) from each point (N, 3) to the nearest segment of a polyline."""
    pts = np.asarray(points, np.float64)
    line = np.asarray(polyline.points, np.float64)
    if polyline.closed and len(line) > 2:
        line = np.vstack([line, line[:1]])
    if len(line) == 1:
        return np.linalg.norm(pts - line[0], axis=1)
    a, b = line[:-1], line[1:]
    ab = b - a
    ab2 = np.maximum((ab * ab).sum(axis=1), 1e-300)
    best = np.full(len(pts), np.inf)
    for start in range(0, len(pts), 4096):  # bounded memory: chunk x segments
        p = pts[start:start + 4096, None, :]
        t = np.clip(((p - a) * ab).sum(axis=2) / ab2, 0.0, 1.0)
        d2 = ((p - (a + t[..., None] * ab)) ** 2).sum(axis=2)
        best[start:start + 4096] = np.sqrt(d2.min(axis=1))
    return best


def order_by_distance(follicles: Follicles, distance: np.ndarray, layers: np.ndarray) -> Follicles:
    """Follicles sorted by increasing distance (ties by their previous id) and renumbered
    0..N-1 in that order (paper §6.2: numbered by closeness to the parting)."""
    order = np.lexsort((follicles.ids, distance))
    return Follicles(
        positions=np.asarray(follicles.positions, np.float32)[order],
        normals=np.asarray(follicles.normals, np.float32)[order],
        ids=np.arange(len(order), dtype=np.int32),
        layers=np.asarray(layers, np.int32)[order],
        distance=np.asarray(distance, np.float32)[order],
    )
