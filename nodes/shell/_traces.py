"""Trace polylines: validation, resampling, spacing and a centre to orient by."""

from __future__ import annotations

import numpy as np

from hairgraph import NodeError

__all__ = ["as_traces", "resample_traces", "trace_spacing", "fit_sphere_center"]


def as_traces(traces, *, input: str = "traces") -> list[np.ndarray]:
    """The traces as a list of (K, 3) float64 arrays; a clear error for anything else."""
    if traces is None:
        raise NodeError("no hair traces given", input=input)
    out = []
    for i, t in enumerate(traces):
        a = np.asarray(t, np.float64)
        if a.ndim != 2 or a.shape[1] != 3:
            raise NodeError(f"trace {i} must be a list of [x, y, z] points, got shape {a.shape}", input=input)
        if not np.all(np.isfinite(a)):
            raise NodeError(f"trace {i} has non-finite coordinates", input=input)
        if len(a) >= 2:
            out.append(a)
    if len(out) < 3:
        raise NodeError(f"at least 3 traces of 2 or more points are needed to build a shell, got {len(out)}",
                        input=input)
    return out


def resample_traces(traces: list[np.ndarray], step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along every trace at most ``step`` apart (the original points kept), and the
    index of the trace each point belongs to."""
    pts, owner = [], []
    for i, t in enumerate(traces):
        seg = np.diff(t, axis=0)
        n = np.maximum(np.ceil(np.linalg.norm(seg, axis=1) / step).astype(int), 1)
        frac = np.concatenate([np.arange(k) / k for k in n])
        base = np.repeat(np.arange(len(seg)), n)
        p = np.concatenate([t[base] + frac[:, None] * seg[base], t[-1:]])
        pts.append(p)
        owner.append(np.full(len(p), i))
    return np.concatenate(pts), np.concatenate(owner)


def trace_spacing(points: np.ndarray, owner: np.ndarray) -> float:
    """How far apart neighbouring traces are: the median distance from a trace point to the
    nearest point of another trace (distances below the sampling step are crossings and do
    not count)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    k = min(len(points), 32)
    d, j = tree.query(points, k)
    other = owner[j] != owner[:, None]
    d = np.where(other, d, np.inf).min(axis=1)
    d = d[np.isfinite(d)]
    if len(d) == 0:
        return float(np.ptp(points, axis=0).max())
    return float(np.median(d))


def fit_sphere_center(points: np.ndarray) -> np.ndarray:
    """Centre of the least-squares sphere through the points (|p|^2 = 2 c.p + k, linear in
    c and k): for a hair shell, a point well inside the head."""
    p = np.asarray(points, np.float64)
    mean = p.mean(axis=0)
    q = p - mean
    a = np.c_[2 * q, np.ones(len(q))]
    sol, *_ = np.linalg.lstsq(a, np.sum(q * q, axis=1), rcond=None)
    return mean + sol[:3]
