"""Vectorised polyline helpers shared by the USD export and the evaluation (no per-strand loops).

Every function takes strands as concatenated points (P, 3) and counts (S,), as
:class:`~hairgraph.nodes.types.Strands` stores them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["arc_lengths", "resample_counts", "resample_polylines", "strand_index"]


def strand_index(counts: np.ndarray) -> np.ndarray:
    """The strand number of every point (P,) int64."""
    counts = np.asarray(counts, np.int64)
    return np.repeat(np.arange(len(counts), dtype=np.int64), counts)


def arc_lengths(points: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc length from its strand's root at every point (P,) float64, and each strand's length (S,).

    Computed as one global cumulative sum with the jumps between strands zeroed, so the
    running length restarts at every root.
    """
    points = np.asarray(points, np.float64)
    counts = np.asarray(counts, np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    if len(points) == 0:
        return np.zeros(0), np.zeros(len(counts))
    seg = np.zeros(len(points))
    seg[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1)
    roots = offsets[:-1][counts > 0]
    seg[roots] = 0.0  # the step from the previous strand's tip to this root is no segment
    g = np.cumsum(seg)
    start = np.repeat(g[np.minimum(offsets[:-1], len(points) - 1)], counts)
    s = g - start
    lengths = np.zeros(len(counts))
    nz = counts > 0
    lengths[nz] = s[offsets[1:][nz] - 1]
    return s, lengths


def resample_counts(lengths: np.ndarray, segment_length: float, *, min_points: int = 2) -> np.ndarray:
    """Points per strand (S,) int64 so that each strand's segments are as close as possible
    to ``segment_length`` (at least ``min_points`` points)."""
    n_seg = np.rint(np.asarray(lengths, np.float64) / float(segment_length)).astype(np.int64)
    return np.maximum(n_seg + 1, min_points)


def resample_polylines(points: np.ndarray, counts: np.ndarray, new_counts: np.ndarray | int,
                       *extra: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Resample every strand to ``new_counts`` points spaced evenly along its arc length.

    Parameters
    ----------
    points : (P, 3) array
        Concatenated strand points, root first.
    counts : (S,) int array
        Points per strand (each at least 1).
    new_counts : int or (S,) int array
        Points per strand after resampling (each at least 1; 1 keeps the root only).
    *extra : (P, ...) arrays
        Per-point attributes (widths, ...) interpolated the same way.

    Returns
    -------
    points : (Q, 3) float64
    counts : (S,) int64
    extra : list of (Q, ...) float64 arrays

    Notes
    -----
    Roots and tips are kept exactly; a strand of zero length gives repeated roots.
    """
    points = np.asarray(points, np.float64)
    counts = np.asarray(counts, np.int64)
    S = len(counts)
    new_counts = np.broadcast_to(np.asarray(new_counts, np.int64), (S,)).copy()
    if np.any(counts < 1) or np.any(new_counts < 1):
        raise ValueError("every strand needs at least one point before and after resampling")
    offsets = np.concatenate([[0], np.cumsum(counts)])
    s, lengths = arc_lengths(points, counts)
    g_start = offsets[:-1]
    # a global, non-decreasing coordinate: arc length plus a gap of 1 between strands
    base = np.concatenate([[0.0], np.cumsum(lengths + 1.0)])[:-1]
    g = s + np.repeat(base, counts)
    owner = strand_index(new_counts)
    new_offsets = np.concatenate([[0], np.cumsum(new_counts)])
    j = np.arange(new_offsets[-1], dtype=np.int64) - new_offsets[:-1][owner]
    denom = np.maximum(new_counts - 1, 1)[owner]
    t = np.where(new_counts[owner] > 1, j / denom, 0.0)
    target = base[owner] + t * lengths[owner]
    idx = np.searchsorted(g, target, side="right") - 1
    first = g_start[owner]
    last_seg = np.maximum(offsets[1:][owner] - 2, first)  # the last segment's start point
    idx = np.clip(idx, first, last_seg)
    nxt = np.minimum(idx + 1, offsets[1:][owner] - 1)
    span = g[nxt] - g[idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(span > 0, (target - g[idx]) / span, 0.0)
    frac = np.clip(frac, 0.0, 1.0)

    def interp(a: np.ndarray) -> np.ndarray:
        a = np.asarray(a, np.float64)
        f = frac.reshape((-1,) + (1,) * (a.ndim - 1))
        return a[idx] * (1.0 - f) + a[nxt] * f

    out = interp(points)
    # keep tips exact (the interpolation lands there only up to rounding)
    tips = new_offsets[1:][new_counts > 1] - 1
    out[tips] = points[offsets[1:][new_counts > 1] - 1]
    return out, new_counts, [interp(a) for a in extra]
