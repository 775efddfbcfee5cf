"""Mesh repair: merge close vertices, drop duplicate and degenerate faces, orient every
connected part consistently and outward, close small holes."""

from __future__ import annotations

import numpy as np

from ..types import Mesh
from ._arrays import mesh_from_arrays

__all__ = ["clean_mesh", "orient_outward", "boundary_loops"]


def clean_mesh(mesh: Mesh, *, merge_distance: float = 1e-3, min_area: float = 1e-12,
               orient: bool = True, max_hole_edges: int = 30) -> Mesh:
    """Repair a triangle mesh.

    Parameters
    ----------
    mesh : Mesh
        The mesh to repair.
    merge_distance : float
        Vertices closer than this (mm) are merged into one (the lowest index of each cluster
        is kept; triangle soups such as STL files become connected). 0 merges only exact
        duplicates.
    min_area : float
        Faces with an area at or below this (mm^2) are degenerate and dropped, as are faces
        with a repeated vertex after merging.
    orient : bool
        Orient faces consistently within each connected part and outward (see Notes).
    max_hole_edges : int
        Boundary loops of at most this many edges are closed (a fan around the loop's
        centroid); 0 closes none. Large openings (a neck) stay open.

    Returns
    -------
    Mesh
        The repaired mesh, without unreferenced vertices, with area-weighted normals.

    Notes
    -----
    Duplicate faces are faces with the same three vertices in any order; the first is kept.
    Consistent orientation propagates over manifold edges (shared by exactly two faces)
    breadth-first, flipping a face whose shared edge runs in the same direction as its
    neighbour's. A part is then flipped if its signed volume relative to its own centroid,
    sum over faces of (v0 - c) . ((v1 - c) x (v2 - c)) / 6, is negative. For a closed part
    that is its volume, whatever the reference point; for an open part (a head open at the
    neck) it is the area-weighted vote of face normals pointing away from the centroid,
    each face weighing its area times its distance along its normal.

    Examples
    --------
    >>> from hairgraph.nodes.mesh import mesh_from_arrays
    >>> inward = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
    ...                           [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    >>> clean_mesh(inward).faces[0].tolist()   # inward tetrahedron flipped outward
    [2, 1, 0]
    """
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces, np.int64)
    v, f = _merge_vertices(v, f, merge_distance)
    f = _drop_bad_faces(v, f, min_area)
    v, f = _drop_unreferenced(v, f)
    if orient and len(f):
        f = _orient_coherently(f, len(v))
    if max_hole_edges > 0 and len(f):
        v, f = _close_holes(v, f, max_hole_edges)
    if orient and len(f):
        f = orient_outward(v, f)
    return mesh_from_arrays(v, f)


def _merge_vertices(v: np.ndarray, f: np.ndarray, distance: float) -> tuple[np.ndarray, np.ndarray]:
    if len(v) == 0:
        return v, f
    if distance > 0:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        pairs = cKDTree(v).query_pairs(distance, output_type="ndarray")
        if len(pairs) == 0:
            return v, f
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(v), len(v)))
        _, label = connected_components(graph, directed=False)
    else:
        _, label = np.unique(v, axis=0, return_inverse=True)
        label = label.reshape(-1)
    # representative: the lowest vertex index of each cluster, so the order is kept
    first = np.full(label.max() + 1, len(v), np.int64)
    np.minimum.at(first, label, np.arange(len(v)))
    return v, first[label][f]


def _drop_bad_faces(v: np.ndarray, f: np.ndarray, min_area: float) -> np.ndarray:
    if len(f) == 0:
        return f
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    p = v[f]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    f = f[~repeated & (area > min_area)]
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    return f[np.sort(first)]


def _drop_unreferenced(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    used = np.zeros(len(v), bool)
    used[f.reshape(-1)] = True
    new_index = np.cumsum(used) - 1
    return v[used], new_index[f]


def _edges(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directed half-edges (3M, 2) of the faces (face i gives rows i, M + i, 2M + i) and the
    face of each."""
    he = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    return he, np.tile(np.arange(len(f)), 3)


def _manifold_pairs(f: np.ndarray, n_vertices: int):
    """Pairs of faces sharing a manifold edge, and whether each pair winds consistently."""
    he, face = _edges(f)
    key = np.minimum(he[:, 0], he[:, 1]) * n_vertices + np.maximum(he[:, 0], he[:, 1])
    order = np.argsort(key, kind="stable")
    key_s = key[order]
    uniq, start, count = np.unique(key_s, return_index=True, return_counts=True)
    two = start[count == 2]
    a, b = order[two], order[two + 1]
    consistent = he[a, 0] != he[b, 0]  # opposite directions along the shared edge
    return face[a], face[b], consistent, uniq, count


def _orient_coherently(f: np.ndarray, n_vertices: int) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    fa, fb, consistent, _, _ = _manifold_pairs(f, n_vertices)
    m = len(f)
    ones = np.ones(2 * len(fa), np.int8)
    graph = coo_matrix((ones, (np.r_[fa, fb], np.r_[fb, fa])), shape=(m, m)).tocsr()
    n_parts, part = connected_components(graph, directed=False)
    pair_key = np.minimum(fa, fb) * m + np.maximum(fa, fb)
    key_order = np.argsort(pair_key)
    sorted_key, sorted_inconsistent = pair_key[key_order], ~consistent[key_order]
    flip = [False] * m
    roots = np.full(n_parts, m)
    np.minimum.at(roots, part, np.arange(m))
    for root in roots:
        order, pred = breadth_first_order(graph, int(root), directed=False, return_predecessors=True)
        child = order[1:].astype(np.int64)  # csgraph returns int32: keys below would overflow
        parent = pred[order[1:]].astype(np.int64)
        k = np.searchsorted(sorted_key, np.minimum(child, parent) * m + np.maximum(child, parent))
        inconsistent = sorted_inconsistent[k].tolist()
        # breadth-first order visits a parent before its children
        for node, par, inc in zip(child.tolist(), parent.tolist(), inconsistent):
            flip[node] = flip[par] ^ inc
    flip = np.array(flip, bool)
    out = f.copy()
    out[flip] = out[flip][:, ::-1]
    return out


def boundary_loops(f: np.ndarray) -> list[np.ndarray]:
    """Closed loops of boundary edges (edges used by exactly one face), as vertex index
    arrays in the direction of their faces' winding.

    Every boundary half-edge is used by at most one loop; at a vertex where two loops touch
    they are split where the walk meets the vertex again. Walks that cannot close (around
    inconsistently wound faces) are omitted.
    """
    f = np.asarray(f, np.int64)
    if len(f) == 0:
        return []
    he, _ = _edges(f)
    n = int(he.max()) + 1
    key = np.minimum(he[:, 0], he[:, 1]) * n + np.maximum(he[:, 0], he[:, 1])
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    boundary = he[counts[inverse.reshape(-1)] == 1]
    boundary = boundary[np.lexsort((boundary[:, 1], boundary[:, 0]))]
    outgoing: dict[int, list[int]] = {}
    for a, b in boundary.tolist():
        outgoing.setdefault(a, []).append(b)
    loops = []
    for start in sorted(outgoing):
        while outgoing[start]:
            loop, cur = [start], outgoing[start].pop(0)
            while cur != start and outgoing.get(cur):
                loop.append(cur)
                cur = outgoing[cur].pop(0)
            if cur == start and len(loop) >= 3:
                loops.append(np.array(loop, np.int64))
    return loops


def _close_holes(v: np.ndarray, f: np.ndarray, max_edges: int) -> tuple[np.ndarray, np.ndarray]:
    new_v, new_f = [v], [f]
    n = len(v)
    for loop in boundary_loops(f):
        if len(loop) > max_edges:
            continue
        if len(loop) == 3:
            new_f.append(loop[::-1][None])
            continue
        center = v[loop].mean(axis=0)
        c = n
        n += 1
        new_v.append(center[None])
        nxt = np.roll(loop, -1)
        # boundary edge a -> b belongs to a face; the patch must run b -> a
        new_f.append(np.c_[nxt, loop, np.full(len(loop), c)])
    return np.concatenate(new_v), np.concatenate(new_f)


def orient_outward(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Flip each connected part of a consistently oriented mesh whose signed volume about
    its centroid is negative (see :func:`clean_mesh`). Returns the new faces."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    m = len(f)
    # faces sharing a vertex are in the same part: components of the face-vertex graph
    rows = np.repeat(np.arange(m), 3)
    n = m + len(v)
    graph = coo_matrix((np.ones(3 * m, np.int8), (rows, m + f.reshape(-1))), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    _, part = np.unique(label[:m], return_inverse=True)
    part = part.reshape(-1)
    n_parts = int(part.max()) + 1 if m else 0
    p = v[f]
    area_w = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    weights = np.maximum(area_w, 1e-300)
    centroid = np.zeros((n_parts, 3))
    np.add.at(centroid, part, p.mean(axis=1) * weights[:, None])
    centroid /= np.bincount(part, weights=weights, minlength=n_parts)[:, None]
    c = centroid[part]
    vol = np.einsum("ij,ij->i", p[:, 0] - c, np.cross(p[:, 1] - c, p[:, 2] - c))
    signed = np.bincount(part, weights=vol, minlength=n_parts)
    flip = signed[part] < 0
    out = f.copy()
    out[flip] = out[flip][:, ::-1]
    return out
