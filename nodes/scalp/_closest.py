"""Closest points on a triangle mesh, vectorised."""

from __future__ import annotations

import os

import numpy as np

from ..types import Mesh

__all__ = ["closest_points", "closest_on_triangles"]


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The closest point to each ``p[i]`` on triangle ``(a[i], b[i], c[i])`` (all (..., 3)).

    Ericson, *Real-Time Collision Detection* §5.1.5: classify p against the Voronoi regions
    of the triangle's vertices, edges and face. Degenerate triangles give a point on them.
    """
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("...i,...i->...", ab, ap)
    d2 = np.einsum("...i,...i->...", ac, ap)
    bp = p - b
    d3 = np.einsum("...i,...i->...", ab, bp)
    d4 = np.einsum("...i,...i->...", ac, bp)
    cp = p - c
    d5 = np.einsum("...i,...i->...", ab, cp)
    d6 = np.einsum("...i,...i->...", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        out = a + ab * v[..., None] + ac * w[..., None]  # face region
        # edge regions (later assignments take precedence over earlier ones, as in Ericson's
        # early returns read bottom-up)
        t_bc = np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)
        m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        out = np.where(m[..., None], b + (c - b) * np.nan_to_num(t_bc)[..., None], out)
        t_ac = np.clip(d2 / (d2 - d6), 0, 1)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out = np.where(m[..., None], a + ac * np.nan_to_num(t_ac)[..., None], out)
        t_ab = np.clip(d1 / (d1 - d3), 0, 1)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out = np.where(m[..., None], a + ab * np.nan_to_num(t_ab)[..., None], out)
    # vertex regions
    out = np.where(((d6 >= 0) & (d5 <= d6))[..., None], c, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[..., None], b, out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[..., None], a, out)
    return out


def closest_points(mesh: Mesh, points, *, candidates: int = 16, chunk: int = 32768, workers: int | None = None):
    """The closest point on a mesh's surface to each query point.

    Parameters
    ----------
    mesh : Mesh
        A triangle mesh with at least one face.
    points : array_like, (N, 3)
        Query points.
    candidates : int
        Triangles tested per point: those with the nearest centroids, plus every triangle
        around the nearest vertex (so large triangles beside small ones are not missed).
    chunk : int
        Points processed at once, per worker (memory: about 12 kB a point).
    workers : int | None
        Threads the chunks are shared among (NumPy releases the GIL in the arithmetic);
        None: two, or one on a single CPU. The result does not depend on it.

    Returns
    -------
    closest : ndarray (N, 3)
        The closest surface points.
    face : ndarray (N,) int64
        The face each lies on.
    distance : ndarray (N,)
        Distances from the query points.

    Examples
    --------
    >>> from hairgraph.nodes.types import Mesh
    >>> tri = Mesh(np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]), np.zeros((3, 3)))
    >>> closest_points(tri, [[0.2, 0.2, 3.0]])[2].tolist()
    [3.0]
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, np.float64).reshape(-1, 3)
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces, np.int64)
    tri = v[f]
    k = min(candidates, len(f))
    face_tree = cKDTree(tri.mean(axis=1))
    vert_tree = cKDTree(v)
    # faces around each vertex, padded with the vertex's first face
    order = np.argsort(f.reshape(-1), kind="stable")
    owner = (order // 3)
    vert_of = f.reshape(-1)[order]
    start = np.searchsorted(vert_of, np.arange(len(v)), "left")
    valence = np.searchsorted(vert_of, np.arange(len(v)), "right") - start
    width = int(min(max(valence.max(initial=1), 1), 32))
    ring_idx = start[:, None] + np.minimum(np.arange(width)[None], np.maximum(valence[:, None] - 1, 0))
    ring = np.where(valence[:, None] > 0, owner[np.minimum(ring_idx, len(owner) - 1)], 0)

    closest = np.empty_like(pts)
    face = np.empty(len(pts), np.int64)
    dist = np.empty(len(pts))

    def one(s: int) -> None:  # each chunk writes its own rows: the same bits in any order
        q = pts[s:s + chunk]
        _, near_faces = face_tree.query(q, k)
        near_faces = np.asarray(near_faces).reshape(len(q), -1)
        _, near_vert = vert_tree.query(q)
        cand = np.concatenate([near_faces, ring[near_vert]], axis=1)
        t = tri[cand]
        c = closest_on_triangles(q[:, None, :], t[..., 0, :], t[..., 1, :], t[..., 2, :])
        d2 = np.sum((c - q[:, None, :]) ** 2, axis=2)
        best = np.argmin(d2, axis=1)
        rows = np.arange(len(q))
        closest[s:s + chunk] = c[rows, best]
        face[s:s + chunk] = cand[rows, best]
        dist[s:s + chunk] = np.sqrt(d2[rows, best])

    starts = range(0, len(pts), chunk)
    n_workers = min(workers if workers is not None else min(2, os.cpu_count() or 1), len(starts))
    if n_workers > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=n_workers, thread_name_prefix="closest_points") as pool:
            for fut in [pool.submit(one, s) for s in starts]:
                fut.result()
    else:
        for s in starts:
            one(s)
    return closest, face, dist
