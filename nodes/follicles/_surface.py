"""Closest points on a triangle mesh (exact point-triangle distance on KD-tree candidates)."""

from __future__ import annotations

import numpy as np

from hairgraph.nodes.types import Mesh

__all__ = ["closest_points", "closest_on_triangles", "interpolate_normals"]


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Closest point on triangles (a, b, c) to points p, all (N, 3), and its barycentric
    coordinates (N, 3) (Ericson, Real-Time Collision Detection, §5.1.5, vectorised)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    n = len(p)
    bary = np.zeros((n, 3))
    done = np.zeros(n, bool)

    def take(mask, u, v, w):
        m = mask & ~done
        bary[m, 0], bary[m, 1], bary[m, 2] = u[m], v[m], w[m]
        done[m] = True

    with np.errstate(divide="ignore", invalid="ignore"):
        one, zero = np.ones(n), np.zeros(n)
        take((d1 <= 0) & (d2 <= 0), one, zero, zero)  # vertex a
        take((d3 >= 0) & (d4 <= d3), zero, one, zero)  # vertex b
        t = d1 / (d1 - d3)
        take((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t, t, zero)  # edge ab
        take((d6 >= 0) & (d5 <= d6), zero, zero, one)  # vertex c
        t = d2 / (d2 - d6)
        take((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t, zero, t)  # edge ac
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        take((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), zero, 1 - t, t)  # edge bc
        denom = 1.0 / (va + vb + vc)
        v, w = vb * denom, vc * denom
        take(np.ones(n, bool), 1 - v - w, v, w)  # inside the face
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    q = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return q, bary


def closest_points(mesh: Mesh, points: np.ndarray, *, k: int = 8
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest point on ``mesh`` to each of ``points`` (N, 3).

    Returns the points (N, 3), their face (N,), barycentric coordinates (N, 3) and distance
    (N,). Candidates are the faces of the ``k`` nearest face centroids; where a farther face
    could still be nearer (its centroid within the best distance plus the largest face
    radius), all faces in that ball are tested, so the result is exact.
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, np.float64)
    tri = mesh.vertices[mesh.faces]
    centroid = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centroid[:, None], axis=2).max()
    tree = cKDTree(centroid)
    k = min(k, len(centroid))
    best_q = np.zeros_like(pts)
    best_f = np.zeros(len(pts), np.int64)
    best_b = np.zeros((len(pts), 3))
    best_d = np.full(len(pts), np.inf)
    cdist, cand = tree.query(pts, k=k)
    cdist, cand = cdist.reshape(len(pts), -1), cand.reshape(len(pts), -1)
    for j in range(cand.shape[1]):
        f = cand[:, j]
        q, b = closest_on_triangles(pts, tri[f, 0], tri[f, 1], tri[f, 2])
        d = np.linalg.norm(q - pts, axis=1)
        better = d < best_d
        best_q[better], best_f[better], best_b[better], best_d[better] = q[better], f[better], b[better], d[better]
    unsure = np.flatnonzero(cdist[:, -1] < best_d + radius) if k < len(centroid) else np.zeros(0, np.int64)
    if len(unsure):
        balls = tree.query_ball_point(pts[unsure], best_d[unsure] + radius)
        lens = np.array([len(x) for x in balls])
        owner = np.repeat(unsure, lens)
        f = np.concatenate([np.asarray(x, np.int64) for x in balls]) if lens.sum() else np.zeros(0, np.int64)
        q, b = closest_on_triangles(pts[owner], tri[f, 0], tri[f, 1], tri[f, 2])
        d = np.linalg.norm(q - pts[owner], axis=1)
        order = np.lexsort((d, owner))
        first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
        o = owner[first]
        better = d[first] < best_d[o]
        o, first = o[better], first[better]
        best_q[o], best_f[o], best_b[o], best_d[o] = q[first], f[first], b[first], d[first]
    return best_q, best_f, best_b, best_d


def interpolate_normals(mesh: Mesh, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Unit normals (N, 3) from the vertex normals at barycentric points of faces; the face
    normal where they disagree with it."""
    vn = mesh.normals[mesh.faces[face]]
    n = (bary[:, :, None] * vn).sum(axis=1)
    fn = mesh.face_normals()[face]
    ln = np.linalg.norm(n, axis=1)
    bad = ~np.isfinite(ln) | (ln < 1e-9) | ((n * fn).sum(axis=1) <= 0)
    n[~bad] /= ln[~bad, None]
    n[bad] = fn[bad]
    return n
