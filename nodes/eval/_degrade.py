"""Deliberately degraded copies of a groom, to calibrate scores against known defects.

Used by ``benchmarks/calibrate_photos.py`` (photo consistency beside ground-truth F1) and the
tests: each degradation is a defect a reconstruction can have, of a known size.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hairgraph import NodeError

from ..types import Mesh, Strands

__all__ = ["DEGRADATIONS", "degrade"]

#: name -> what it does (the README's calibration table lists them in this order).
DEGRADATIONS: dict[str, str] = {
    "half length": "every strand cut to the first half of its points",
    "half the strands": "every other strand removed",
    "reversed": "every strand's points in reverse order (tip first)",
    "flow rotated 30°": "every strand turned by 30° about its root's head normal (the nearest head vertex's)",
    "shifted 3 mm": "every point moved 3 mm along +X (the subject's left)",
}


def _per_point(strands: Strands):
    counts = np.asarray(strands.counts, np.int64)
    off = strands.offsets
    sid = np.repeat(np.arange(len(counts)), counts)
    return counts, off, sid, np.arange(len(strands.points)) - off[sid]


def _take_points(strands: Strands, sel: np.ndarray, counts: np.ndarray, keep: np.ndarray | None = None) -> Strands:
    """The strands with points ``sel`` (an index or mask array, in strand order) and new counts;
    ``keep`` (strand indices) also selects the per-strand fields."""
    k = slice(None) if keep is None else keep
    return dataclasses.replace(
        strands, points=np.ascontiguousarray(strands.points[sel]), counts=np.asarray(counts, np.int32),
        follicle_ids=np.asarray(strands.follicle_ids)[k], layers=np.asarray(strands.layers)[k],
        widths=None if strands.widths is None else np.ascontiguousarray(np.asarray(strands.widths)[sel]),
        colors=None if strands.colors is None else np.asarray(strands.colors)[k],
        point_colors=None if strands.point_colors is None else np.ascontiguousarray(np.asarray(strands.point_colors)[sel]))


def degrade(strands: Strands, kind: str, *, head: Mesh | None = None, degrees: float = 30.0,
            shift_mm: float = 3.0) -> Strands:
    """A degraded copy of ``strands`` (:data:`DEGRADATIONS`).

    Parameters
    ----------
    strands : Strands
        The groom (root first, mm).
    kind : str
        One of :data:`DEGRADATIONS`' names.
    head : Mesh, optional
        Needed by "flow rotated 30°" (the roots' normals).
    degrees : float
        The rotation of "flow rotated 30°" (its name stays).
    shift_mm : float
        The shift of "shifted 3 mm" (its name stays).

    Returns
    -------
    Strands
        The degraded groom; per-strand fields follow their strands.

    Examples
    --------
    >>> import numpy as np
    >>> s = Strands(np.arange(12, dtype=np.float32).reshape(4, 3), np.array([4], np.int32),
    ...             np.zeros(1, np.int32), np.zeros(1, np.int32))
    >>> degrade(s, "half length").points.tolist()
    [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]
    >>> degrade(s, "reversed").points[0].tolist()
    [9.0, 10.0, 11.0]
    """
    counts, off, sid, j = _per_point(strands)
    if kind == "half length":
        keep_n = np.maximum((counts + 1) // 2, np.minimum(counts, 2))
        return _take_points(strands, j < keep_n[sid], keep_n)
    if kind == "half the strands":
        keep = np.arange(0, len(counts), 2)
        return _take_points(strands, (sid % 2) == 0, counts[keep], keep)
    if kind == "reversed":
        return _take_points(strands, off[sid + 1] - 1 - j, counts)
    if kind == "flow rotated 30°":
        if head is None:
            raise NodeError("'flow rotated 30°' needs the head (the roots' normals)", input="head")
        from scipy.spatial import cKDTree

        roots = np.asarray(strands.points[off[:-1]], np.float64)
        if len(roots) == 0:
            return strands
        _, idx = cKDTree(head.vertices).query(roots, k=1)
        k = np.asarray(head.normals, np.float64)[idx]
        k /= np.maximum(np.linalg.norm(k, axis=1, keepdims=True), 1e-12)
        v = np.asarray(strands.points, np.float64) - roots[sid]
        kk = k[sid]
        a = np.radians(degrees)
        # Rodrigues: v cos a + (k x v) sin a + k (k . v) (1 - cos a)
        rot = v * np.cos(a) + np.cross(kk, v) * np.sin(a) + kk * np.einsum("ij,ij->i", kk, v)[:, None] * (1 - np.cos(a))
        return dataclasses.replace(strands, points=(rot + roots[sid]).astype(np.float32))
    if kind == "shifted 3 mm":
        return dataclasses.replace(strands, points=(np.asarray(strands.points, np.float32)
                                                    + np.array([shift_mm, 0.0, 0.0], np.float32)))
    raise NodeError(f"unknown degradation {kind!r} (known: {list(DEGRADATIONS)})", input="kind")
