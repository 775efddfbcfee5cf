"""Export-friendly strand curves: arc-length resampling and shape-preserving smoothing."""

from __future__ import annotations

import dataclasses

from typing import Annotated

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import Strands

__all__ = ["resample", "smooth", "resample_polylines"]


def resample_polylines(points: np.ndarray, counts: np.ndarray, *, segment_length: float | None = None,
                       count: int | None = None, values: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Resample concatenated polylines evenly by arc length, both ends kept.

    With ``segment_length`` each polyline gets max(2, round(L / segment_length) + 1) points
    (segments as close to ``segment_length`` as the length allows); with ``count`` each gets
    exactly ``count`` points. ``values`` (P,) per point (e.g. widths) are interpolated along.
    Returns the new points, counts and values.
    """
    pts = np.asarray(points, np.float64)
    counts = np.asarray(counts, np.int64)
    n = len(counts)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    # arc length along the concatenation, with a unit gap between polylines so that each
    # polyline's parameter range is disjoint from the next
    is_first = np.zeros(len(pts), bool)
    is_first[offsets[:-1][counts > 0]] = True
    step = np.concatenate([[0.0], np.where(is_first[1:], 1.0, seg)])
    s = np.cumsum(step)
    start = s[offsets[:-1].clip(max=len(s) - 1)] if len(s) else np.zeros(n)
    end = s[(offsets[1:] - 1).clip(min=0)] if len(s) else np.zeros(n)
    lengths = np.where(counts > 0, end - start, 0.0)
    if count is not None:
        new_counts = np.full(n, int(count), np.int64)
    else:
        new_counts = np.maximum(2, np.round(lengths / float(segment_length)).astype(np.int64) + 1)
    new_counts[counts == 0] = 0
    strand = np.repeat(np.arange(n), new_counts)
    new_off = np.concatenate([[0], np.cumsum(new_counts)])
    k = np.arange(new_off[-1]) - new_off[strand]
    frac = k / np.maximum(new_counts[strand] - 1, 1)
    target = start[strand] + frac * lengths[strand]
    out = np.stack([np.interp(target, s, pts[:, c]) for c in range(3)], axis=1)
    new_values = None if values is None else np.interp(target, s, np.asarray(values, np.float64))
    return out, new_counts.astype(np.int32), new_values


def _check(strands: Strands) -> None:
    if len(strands) == 0:
        raise NodeError("no strands", input="strands")


@node("strands.resample", version=1)
def resample(strands: Strands, *, segment_length: Annotated[float | None, Range(0.0, None, exclusive_min=True)] = 1.0,
             count: Annotated[int | None, Range(2, None)] = None, ctx: Context) -> Strands:
    """Resample every strand evenly along its arc length.

    Parameters
    ----------
    strands : Strands
        Strands to resample.
    segment_length : float or None
        Target segment length, mm; each strand gets round(L / segment_length) + 1 points
        (at least 2), both ends kept. Ignored when ``count`` is given.
    count : int or None
        Exactly this many points per strand (e.g. for cubic curves of fixed size).

    Returns
    -------
    Strands
        The resampled strands, with the follicle id, layer, colour of each strand kept and
        widths and per-point colours interpolated.

    Notes
    -----
    Linear interpolation on the polyline (the grown strands are polylines of 1 mm segments,
    paper §6.1), so every new point lies on the original curve.

    Examples
    --------
    >>> s = Strands(np.array([[0, 0, 0], [0, 3, 0]], np.float32), np.array([2], np.int32),
    ...             np.array([7], np.int32), np.array([1], np.int32))
    >>> resample(s, segment_length=1.0).counts.tolist()
    [4]
    """
    _check(strands)
    if count is None and segment_length is None:
        raise NodeError("give segment_length or count", input="segment_length")
    # the new points (float64 while interpolating, float32 out) and their interpolation
    # weights, about 64 bytes a point, before anything is allocated
    if count is not None:
        new_points, asked = float(len(strands.counts)) * count, "count"
    else:
        a, b = strands.segments()
        length = float(np.sqrt(np.einsum("ij,ij->i", b - a, b - a, dtype=np.float64)).sum())
        new_points, asked = length / segment_length + 2.0 * len(strands.counts), "segment_length"
    ctx.check_memory(64.0 * new_points, what=f"{new_points:.3g} resampled strand points", input=asked)
    pts, counts, widths = resample_polylines(strands.points, strands.counts, segment_length=segment_length,
                                             count=count, values=strands.widths)
    out = Strands(
        points=pts.astype(np.float32), counts=counts, follicle_ids=np.asarray(strands.follicle_ids, np.int32),
        layers=np.asarray(strands.layers, np.int32),
        widths=None if widths is None else widths.astype(np.float32),
        colors=strands.colors,
    )
    if strands.point_colors is None:
        return out
    pc = np.asarray(strands.point_colors, np.float64)
    pc = np.stack([resample_polylines(strands.points, strands.counts, segment_length=segment_length, count=count,
                                      values=pc[:, c])[2] for c in range(3)], axis=1)
    return dataclasses.replace(out, point_colors=pc.astype(np.float32))


@node("strands.smooth", version=1)
def smooth(strands: Strands, *, iterations: Annotated[int, Range(0, 1000)] = 5,
           strength: Annotated[float, Range(0.0, 1.0)] = 0.5) -> Strands:
    """Smooth strands without shrinking them (Taubin lambda/mu smoothing); roots and tips stay put.

    Parameters
    ----------
    strands : Strands
        Strands to smooth.
    iterations : int
        Number of smoothing passes (each a shrink step then an inflate step).
    strength : float
        lambda, the fraction of the way each interior point moves toward the mean of its
        two neighbours in a pass (the inflate step uses mu = -(lambda + 0.03)).

    Returns
    -------
    Strands
        Smoothed strands: same counts, follicle ids, layers, widths and colours (per strand
        and per point).

    Notes
    -----
    Voxel-stepped growth (paper §6.2) zig-zags by up to a voxel where a strand hugs the
    region boundary; a few passes remove that and keep the shape (Taubin 1995).

    Examples
    --------
    >>> s = Strands(np.array([[0, 0, 0], [1, 1, 0], [2, 0, 0]], np.float32), np.array([3], np.int32),
    ...             np.array([0], np.int32), np.array([1], np.int32))
    >>> bool(smooth(s, iterations=3).points[1, 1] < 1.0)
    True
    """
    _check(strands)
    p = np.asarray(strands.points, np.float64).copy()
    off = strands.offsets
    counts = np.asarray(strands.counts)
    # every point but each strand's root and tip moves; its two neighbours are then in its own
    # strand. Shifted slices over the whole array (no gathers) compute the same Jacobi update
    # for every point, and the roots and tips, which also moved, are put back after each step.
    ends = np.unique(np.concatenate([off[:-1][counts > 0], off[1:][counts > 0] - 1]))
    kept = p[ends]
    if len(p) >= 3:
        inner = p[1:-1]
        for _ in range(iterations):
            for factor in (strength, -(strength + 0.03)):
                inner += factor * (0.5 * (p[:-2] + p[2:]) - inner)
                p[ends] = kept
    return Strands(points=p.astype(np.float32), counts=np.asarray(strands.counts, np.int32),
                   follicle_ids=np.asarray(strands.follicle_ids, np.int32), layers=np.asarray(strands.layers, np.int32),
                   widths=strands.widths, colors=strands.colors, point_colors=strands.point_colors)
