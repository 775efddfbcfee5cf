"""Surface normals at points on a triangle mesh (closest points: scalp.closest_points)."""

from __future__ import annotations

import numpy as np

from hairgraph.nodes.types import Mesh

__all__ = ["barycentric", "interpolate_normals"]


def barycentric(mesh: Mesh, face: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (N, 3) of points (N, 3) lying on faces (N,), clipped to the
    triangle."""
    tri = mesh.vertices[mesh.faces[face]]
    e1, e2, q = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], np.asarray(points, np.float64) - tri[:, 0]
    d11, d12, d22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    q1, q2 = (q * e1).sum(1), (q * e2).sum(1)
    det = d11 * d22 - d12 * d12
    det = np.where(np.abs(det) > 1e-300, det, 1.0)
    b1 = np.clip((d22 * q1 - d12 * q2) / det, 0, 1)
    b2 = np.clip((d11 * q2 - d12 * q1) / det, 0, 1)
    return np.stack([np.clip(1 - b1 - b2, 0, 1), b1, b2], axis=1)


def interpolate_normals(mesh: Mesh, face: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Unit normals (N, 3) at points on faces: the vertex normals interpolated
    barycentrically; the face normal where they disagree with it."""
    bary = barycentric(mesh, face, points)
    vn = mesh.normals[mesh.faces[face]]
    n = (bary[:, :, None] * vn).sum(axis=1)
    fn = mesh.face_normals()[face]
    ln = np.linalg.norm(n, axis=1)
    bad = ~np.isfinite(ln) | (ln < 1e-9) | ((n * fn).sum(axis=1) <= 0)
    n[~bad] /= np.where(bad, 1.0, ln)[~bad, None]
    n[bad] = fn[bad]
    return n
