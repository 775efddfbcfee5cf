"""The follicle region: the part of the head a closed boundary loop encloses."""

from __future__ import annotations

import numpy as np

from hairgraph import Context, NodeError, node

from ..types import Mesh, Polyline3D, SurfaceRegion
from ._closest import closest_points

__all__ = ["region", "enclosed_faces", "face_adjacency"]


def face_adjacency(faces: np.ndarray, *, with_edges: bool = False):
    """Pairs (a, b) of faces sharing an edge (each pair once), as two (E,) int64 arrays;
    with ``with_edges`` also the shared edges' (E, 2) vertex ids, smaller first.

    Examples
    --------
    >>> a, b = face_adjacency(np.array([[0, 1, 2], [2, 1, 3], [3, 4, 5]]))
    >>> a.tolist(), b.tolist()
    ([1], [0])
    """
    f = np.asarray(faces, np.int64)
    he = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    owner = np.tile(np.arange(len(f)), 3)
    key = np.sort(he, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, owner = key[order], owner[order]
    same = np.all(key[1:] == key[:-1], axis=1)
    a, b = owner[:-1][same], owner[1:][same]
    return (a, b, key[:-1][same]) if with_edges else (a, b)

def _densify_loop(points: np.ndarray, step: float) -> np.ndarray:
    """The closed polyline resampled so that consecutive points are at most ``step`` apart."""
    a = points
    b = np.roll(points, -1, axis=0)
    n = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / step).astype(int), 1)
    seg = np.repeat(np.arange(len(a)), n)
    frac = np.concatenate([np.arange(k) / k for k in n])
    return a[seg] + frac[:, None] * (b[seg] - a[seg])


def _edge_graph(v: np.ndarray, f: np.ndarray):
    """The mesh's vertex graph (symmetric CSR, edge lengths as weights)."""
    from scipy.sparse import coo_matrix

    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    w = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1) + 1e-12
    g = coo_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(len(v), len(v)))
    return g.tocsr()


def _cut_path(graph, chain: np.ndarray, limits: np.ndarray) -> list[tuple[int, int]]:
    """Mesh edges of the shortest paths joining consecutive vertices of a closed chain."""
    from scipy.sparse.csgraph import dijkstra

    cut = []
    for k, (src, dst) in enumerate(zip(chain, np.roll(chain, -1))):
        if src == dst:
            continue
        _, pred = dijkstra(graph, directed=False, indices=int(src), return_predecessors=True, limit=float(limits[k]))
        if pred[dst] < 0:
            _, pred = dijkstra(graph, directed=False, indices=int(src), return_predecessors=True)
            if pred[dst] < 0:
                raise NodeError("the scalp boundary runs across parts of the head mesh that are not connected",
                                input="boundary")
        node_ = int(dst)
        while node_ != src:
            prev = int(pred[node_])
            cut.append((min(prev, node_), max(prev, node_)))
            node_ = prev
    return cut


def enclosed_faces(head: Mesh, loop: np.ndarray, *, max_offset: float | None = None) -> np.ndarray:
    """Faces of ``head`` enclosed by the closed ``loop`` on the side of the topmost point.

    The loop is resampled to half an edge, each point snapped to its closest surface point
    and from there to the nearest corner of that face; consecutive corners are joined by
    shortest edge paths (Dijkstra), and the face adjacency graph is cut along those edges.
    The region is the connected part that holds the highest face (contracts.md).

    Raises
    ------
    NodeError
        When the loop lies farther than ``max_offset`` from the surface (default: a tenth
        of the head's size), or when it does not separate the surface (the region would be
        everything the top face is connected to).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v = np.asarray(head.vertices, np.float64)
    f = np.asarray(head.faces, np.int64)
    pts = np.asarray(loop, np.float64)
    if len(f) == 0:
        raise NodeError("the head mesh has no faces", input="head")
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
        raise NodeError(f"the scalp boundary must be a closed loop of at least 3 points, got shape {pts.shape}",
                        input="boundary")
    if not np.all(np.isfinite(pts)):
        raise NodeError("the scalp boundary has non-finite points", input="boundary")
    if np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]  # a loop written with its first point repeated
    edge_len = np.linalg.norm(v[f[:, [1, 2, 0]]] - v[f], axis=2)
    step = 0.5 * float(np.median(edge_len))
    dense = _densify_loop(pts, step)
    snapped, face, dist = closest_points(head, dense)
    size = float(np.ptp(v, axis=0).max())
    limit = 0.1 * size if max_offset is None else float(max_offset)
    if np.median(dist) > limit:
        raise NodeError(f"the scalp boundary lies {np.median(dist):.1f} mm (median) from the head surface; "
                        f"it must lie on or near it (within {limit:.1f} mm)", input="boundary")
    corners = f[face]
    nearest = np.argmin(np.linalg.norm(v[corners] - snapped[:, None, :], axis=2), axis=1)
    chain = corners[np.arange(len(corners)), nearest]
    keep = np.r_[True, chain[1:] != chain[:-1]]
    chain = chain[keep]
    if len(chain) > 1 and chain[0] == chain[-1]:
        chain = chain[:-1]
    if len(np.unique(chain)) < 3:
        raise NodeError("the scalp boundary snaps to fewer than 3 head vertices: it encloses nothing",
                        input="boundary")
    graph = _edge_graph(v, f)
    seg = np.linalg.norm(v[np.roll(chain, -1)] - v[chain], axis=1)
    cut = set(_cut_path(graph, chain, 4.0 * seg + 4.0 * step))

    # face adjacency across edges that are not cut
    a, b, edge_keys = face_adjacency(f, with_edges=True)
    cut_arr = np.array(sorted(cut), np.int64).reshape(-1, 2)
    cut_code = cut_arr[:, 0] * len(v) + cut_arr[:, 1]
    is_cut = np.isin(edge_keys[:, 0] * len(v) + edge_keys[:, 1], cut_code)

    def components(mask):
        g = coo_matrix((np.ones(int(mask.sum())), (a[mask], b[mask])), shape=(len(f), len(f)))
        return connected_components(g, directed=False)[1]

    top = int(np.argmax(v[f].mean(axis=1)[:, 1]))
    before = components(np.ones(len(a), bool))
    after = components(~is_cut)
    region = after == after[top]
    reachable = before == before[top]
    if region.sum() == reachable.sum():
        raise NodeError("the scalp boundary does not separate the head surface: the part it should enclose "
                        "is connected to the rest (is the loop closed, and does it go round the scalp?)",
                        input="boundary")
    return region


@node("scalp.region", version=1)
def region(head: Mesh, boundary: Polyline3D, *, ctx: Context) -> SurfaceRegion:
    """The follicle region: the part of the head the closed scalp boundary encloses.

    Parameters
    ----------
    head : Mesh
        The head surface (open at the neck or eyes is fine).
    boundary : Polyline3D
        The traced scalp boundary (``scalp_boundary`` of the capture): a closed loop on the
        head, or a few millimetres off it (it is snapped to the surface). Treated as closed
        whatever its ``closed`` flag.

    Returns
    -------
    SurfaceRegion
        The head mesh and a mask of its faces inside the loop, on the side of the topmost
        head point (contracts.md).

    Notes
    -----
    Paper §2, §5: the follicle region is traced with a stylus as a closed loop; follicles
    are placed on the head surface inside it. The region's edge follows mesh edges, so it
    is as fine as the head mesh (within about one edge of the loop).

    Examples
    --------
    >>> scalp = region(head, Polyline3D(loop, closed=True))  # doctest: +SKIP
    >>> scalp.faces.sum() < len(head.faces)  # doctest: +SKIP
    True
    """
    mask = enclosed_faces(head, boundary.points)
    tri = head.vertices[head.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    ctx.log.info("scalp region: %d of %d faces, %.0f mm^2", int(mask.sum()), len(mask), float(area[mask].sum()))
    return SurfaceRegion(mesh=head, faces=mask)
