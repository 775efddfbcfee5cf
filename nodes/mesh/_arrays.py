"""Meshes from arrays: validation and area-weighted vertex normals."""

from __future__ import annotations

import numpy as np

from hairgraph import NodeError

from ..types import Mesh

__all__ = ["mesh_from_arrays", "vertex_normals"]


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (N, 3) float64.

    Each face adds its unnormalised normal (twice its area times its unit normal) to its
    three vertices, so large faces count more than slivers. A vertex used by no face (or only
    by degenerate faces) gets a zero normal.
    """
    vertices = np.asarray(vertices, np.float64)
    faces = np.asarray(faces, np.int64)
    normals = np.zeros_like(vertices)
    if len(faces):
        v = vertices[faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        for corner in range(3):
            np.add.at(normals, faces[:, corner], n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def mesh_from_arrays(vertices, faces) -> Mesh:
    """A :class:`~hairgraph.nodes.types.Mesh` from vertex and triangle arrays.

    Parameters
    ----------
    vertices : array_like, (N, 3)
        Vertex positions in mm (stored as float64).
    faces : array_like, (M, 3)
        Vertex indices of each triangle, counter-clockwise seen from outside (stored as
        int32).

    Returns
    -------
    Mesh
        The mesh with area-weighted vertex normals.

    Raises
    ------
    NodeError
        When an array has the wrong shape, a vertex is not finite or a face index is out of
        range.

    Examples
    --------
    >>> m = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> m.normals[0].tolist()
    [0.0, 0.0, 1.0]
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.size == 0:
        v = v.reshape(0, 3)
    if f.size == 0:
        f = f.reshape(0, 3)
    if v.ndim != 2 or v.shape[1] != 3:
        raise NodeError(f"vertices must be an (N, 3) array, got shape {v.shape}", input="vertices")
    if f.ndim != 2 or f.shape[1] != 3:
        raise NodeError(f"faces must be an (M, 3) array of triangles, got shape {f.shape}", input="faces")
    if not np.all(np.isfinite(v)):
        raise NodeError(f"{int(np.sum(~np.isfinite(v).all(axis=1)))} vertices are not finite", input="vertices")
    if f.dtype.kind not in "iu":
        if f.dtype.kind == "f" and np.all(f == np.round(f)):
            f = f.astype(np.int64)
        else:
            raise NodeError(f"faces must hold integer vertex indices, got {f.dtype}", input="faces")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise NodeError(f"face indices must lie in [0, {len(v)}), got [{f.min()}, {f.max()}]", input="faces")
    v = np.ascontiguousarray(v)
    f = np.ascontiguousarray(f, dtype=np.int32)
    return Mesh(v, f, vertex_normals(v, f))
