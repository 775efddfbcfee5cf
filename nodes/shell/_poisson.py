"""The shell by screened Poisson surface reconstruction of the traces (pymeshlab)."""

from __future__ import annotations

import numpy as np

from hairgraph import NodeError

from ._traces import fit_sphere_center, resample_traces, trace_spacing

__all__ = ["poisson_shell"]


def _pca_normals(points: np.ndarray, owner: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Unit normals by PCA, oriented away from ``center``.

    Each point's neighbourhood is a ball twice as wide as its distance to the nearest point
    of another trace (and no smaller than the median of that distance), so it always spans
    a neighbouring trace: a ball holding one noisy trace alone would leave the normal free
    to turn about the trace.
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    k = min(len(points), 32)
    d, j = tree.query(points, k)
    d_other = np.where(owner[j] != owner[:, None], d, np.inf).min(axis=1)
    fallback = np.median(d_other[np.isfinite(d_other)]) if np.isfinite(d_other).any() else d[:, -1].max()
    # no smaller than the typical trace spacing: where traces crowd (the crown), a tiny ball
    # would fit the noise
    radius = np.maximum(2.0 * np.where(np.isfinite(d_other), d_other, fallback), fallback) + 1e-9
    lists = tree.query_ball_point(points, radius)
    counts = np.fromiter((len(x) for x in lists), np.int64, len(lists))
    i = np.repeat(np.arange(len(points)), counts)
    j = np.concatenate([np.asarray(x, np.int64) for x in lists])
    d = points[j] - points[i]
    w = np.clip(1.0 - (np.linalg.norm(d, axis=1) / radius[i]) ** 2, 0, 1) + 1e-6  # smooth falloff
    n = np.bincount(i, weights=w, minlength=len(points))
    mean = np.stack([np.bincount(i, weights=w * d[:, a], minlength=len(points)) for a in range(3)], 1) / n[:, None]
    cov = np.empty((len(points), 3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = np.bincount(i, weights=w * d[:, a] * d[:, b], minlength=len(points)) / n
    cov -= mean[:, :, None] * mean[:, None, :]
    _, vecs = np.linalg.eigh(cov)
    normals = vecs[:, :, 0]
    flip = np.sum(normals * (points - center), axis=1) < 0
    normals[flip] *= -1
    return normals


def poisson_shell(traces: list[np.ndarray], *, center=None, depth: int = 8, sample_step: float = 1.0,
                  trim: float = 0.75) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of the shell through the traces, by screened Poisson.

    The traces are resampled to ``sample_step``, normals are fitted by PCA over a ball
    reaching the neighbouring traces and oriented away from ``center`` (default: the centre
    of the best fitting sphere), screened Poisson (Kazhdan & Hoppe 2013, single-threaded so
    that the result is deterministic) closes a watertight surface,
    which is then trimmed back to the traced part: vertices farther than ``trim`` trace
    spacings from every trace point, or past the end of a trace (beyond its last point
    along its direction), are removed, and the largest connected piece is kept.
    """
    import pymeshlab

    pts, owner = resample_traces(traces, sample_step)
    spacing = max(trace_spacing(pts, owner), sample_step)
    c = fit_sphere_center(pts) if center is None else np.asarray(center, np.float64)
    normals = _pca_normals(pts, owner, c)
    from .._meshlab import meshlab_lock

    with meshlab_lock:
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=pts, v_normals_matrix=normals))
        ms.generate_surface_reconstruction_screened_poisson(depth=int(depth), preclean=False, samplespernode=1.5,
                                                            pointweight=4.0, threads=1)
        m = ms.current_mesh()
        v = np.asarray(m.vertex_matrix(), np.float64)
        f = np.asarray(m.face_matrix(), np.int64)
    if len(f) == 0:
        raise NodeError("screened Poisson produced no surface from the traces", input="traces")

    from scipy.spatial import cKDTree

    tree = cKDTree(pts)
    dist, nearest = tree.query(v)
    keep = dist <= trim * spacing + sample_step
    # past the end of a trace: the nearest trace point is an end point, and the vertex lies
    # beyond it along the trace's direction there
    # (the direction at an end is taken over half a trace spacing, not the last noisy step)
    ends = []
    reach = max(0.5 * spacing, 3.0 * sample_step)
    for t in traces:
        s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(t, axis=0), axis=1))]
        back = t[min(int(np.searchsorted(s, s[-1] - reach)), len(t) - 2)]
        ahead = t[max(int(np.searchsorted(s, reach)), 1)]
        for end, prev in ((t[-1], back), (t[0], ahead)):
            d = end - prev
            ends.append((end, d / max(np.linalg.norm(d), 1e-12)))
    end_pts = np.array([e for e, _ in ends])
    end_dir = np.array([d for _, d in ends])
    d_end, which = cKDTree(end_pts).query(v)
    beyond = (d_end <= dist + 1e-9) & (np.sum((v - end_pts[which]) * end_dir[which], axis=1) > 0.5 * sample_step)
    keep &= ~beyond
    f = f[np.all(keep[f], axis=1)]
    f = _largest_component(f, len(v))
    used = np.unique(f)
    remap = np.full(len(v), -1, np.int64)
    remap[used] = np.arange(len(used))
    v, f = v[used], remap[f]
    # pymeshlab winds Poisson output outward already; make sure against the centre
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    if np.sum(n * (tri.mean(axis=1) - c)) < 0:
        f = f[:, ::-1]
    return v, f


def _largest_component(f: np.ndarray, n_vertices: int) -> np.ndarray:
    """The faces of the largest edge-connected piece."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if len(f) == 0:
        raise NodeError("nothing of the reconstructed surface lies near the traces", input="traces")
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    _, label = connected_components(g, directed=False)
    face_label = label[f[:, 0]]
    best = np.bincount(face_label).argmax()
    return f[face_label == best]
