"""Strand accuracy against ground truth (contracts.md, "Strand accuracy metrics").

Both strand sets are resampled to the same segment length and sampled as points with unit
directions (each vertex but the tip, direction to the next vertex). A point is matched at
(d, theta) when the other set has a point within d whose direction differs by at most
theta: signed (direction matters, root to tip) or unsigned (|cos|). Matching is exact: every
reference point within the largest d is considered (a SciPy KD-tree ball query, or an
OpenCL grid scan on millions of points), and every threshold and both variants are tested
on them at once.

Beyond the contract's precision / recall / F1 and strand consistency, :func:`strand_metrics`
reports what the paper claims qualitatively (§6.3, figure 11): the orientation error on the
visible surface (the outer ``surface_depth`` mm of the hair), the uniformity of the strand
density inside the hair region (coefficient of variation of points per voxel), coverage
(share of hair-region voxels the prediction reaches), and the points that left the hair
region (inside the head, outside the shell).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from ..types import Mesh, Strands, VoxelGrid, VOXEL_HAIR

__all__ = ["DEFAULT_THRESHOLDS", "Samples", "sample_strands", "match_samples", "strand_metrics",
           "hair_region_grid", "RegionGrid", "METRICS_FORMAT", "DENSITY_SCALES"]

#: Format of :func:`strand_metrics`' dict. /2 adds ``density.scales`` (std / mean at 2 mm and
#: 6 mm, both sides and their ratio); every /1 key is unchanged.
METRICS_FORMAT = "hairgraph.eval/2"

#: (distance mm, angle degrees) pairs of contracts.md.
DEFAULT_THRESHOLDS: tuple[tuple[float, float], ...] = ((2.0, 20.0), (3.0, 30.0), (4.0, 40.0), (4.0, 90.0))
VARIANTS = ("signed", "unsigned")
#: Block sizes (voxels) of ``density.scales``: the 2 mm voxel itself and 3^3 voxels (6 mm).
DENSITY_SCALES: tuple[int, ...] = (1, 3)


@dataclasses.dataclass(frozen=True)
class Samples:
    """Strand points with unit directions: positions (M, 3) float32 mm, directions (M, 3)
    float32, the strand of each point (M,) int64, and the number of strands."""

    positions: np.ndarray
    directions: np.ndarray
    strand: np.ndarray
    n_strands: int

    def __len__(self) -> int:
        return int(len(self.positions))


def sample_strands(strands: Strands, segment_length: float = 1.0) -> Samples:
    """Resample to ``segment_length`` and take every vertex but the tip with its unit
    direction to the next vertex; zero-length segments (repeated points) are dropped."""
    from ..strands import resample_polylines

    counts = np.asarray(strands.counts, np.int64)
    if len(counts) == 0 or counts.sum() == 0:
        return Samples(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), np.zeros(0, np.int64), len(counts))
    pts, new_counts, _ = resample_polylines(np.asarray(strands.points, np.float64), counts,
                                            segment_length=float(segment_length))
    new_counts = np.asarray(new_counts, np.int64)
    pts = pts.astype(np.float32)
    # segment i runs from point i to i + 1; the one from a tip to the next root is no segment
    d = pts[1:] - pts[:-1]
    length = np.sqrt(np.einsum("pc,pc->p", d, d))
    keep = length > 1e-6
    tips = np.cumsum(new_counts)[:-1] - 1  # every tip but the last point's
    keep[tips[tips >= 0]] = False
    strand = np.repeat(np.arange(len(new_counts), dtype=np.int64), new_counts)[:-1][keep]
    return Samples(pts[:-1][keep], d[keep] / length[keep, None], strand, len(counts))


def match_samples(query: Samples, ref: Samples, thresholds: Sequence[tuple[float, float]] = DEFAULT_THRESHOLDS, *,
                  want_strand: bool = True, backend: str = "auto") -> dict:
    """Match every query point against the reference points, exactly.

    Parameters
    ----------
    query, ref : Samples
    thresholds : sequence of (distance mm, angle deg)
    want_strand : bool
        Also return the strand of each point's nearest passing reference point.
    backend : {"auto", "numpy", "opencl"}
        NumPy: a SciPy KD-tree ball query per point (all reference points within the
        largest distance), tested vectorised; OpenCL: a uniform grid scanned per point,
        skipping cells farther than any answer could still improve (see ``match.cl``).
        Both give the same answer (up to float32 rounding at a threshold's boundary).

    Returns
    -------
    dict
        ``matched`` (T, 2, M) bool (threshold, variant signed/unsigned, point);
        ``strand`` (T, 2, M) int32, the reference strand of the nearest passing point
        (-1 if none; None unless ``want_strand``); ``nearest_distance`` (M,) and
        ``nearest_cos`` (M,) of the nearest reference point of any direction (inf / nan
        when none lies within the largest distance).
    """
    from .._opencl import resolve_backend
    thresholds = tuple((float(d), float(a)) for d, a in thresholds)
    T, M = len(thresholds), len(query)
    if M == 0 or len(ref) == 0:
        return dict(matched=np.zeros((T, 2, M), bool),
                    strand=np.full((T, 2, M), -1, np.int32) if want_strand else None,
                    nearest_distance=np.full(M, np.inf), nearest_cos=np.full(M, np.nan))
    if resolve_backend(backend, "eval.strands") == "opencl":
        from ._match_cl import match_opencl
        return match_opencl(query, ref, thresholds, want_strand=want_strand)
    return _match_numpy(query, ref, thresholds, want_strand=want_strand)


def _match_numpy(query: Samples, ref: Samples, thresholds, *, want_strand: bool) -> dict:
    from scipy.spatial import cKDTree
    T, M = len(thresholds), len(query)
    d_max = max(d for d, _ in thresholds)
    dist2_t = np.array([d * d for d, _ in thresholds], np.float32)
    cos_t = np.cos(np.radians([a for _, a in thresholds])).astype(np.float32)
    qpos = query.positions.astype(np.float32)
    qdir = query.directions.astype(np.float32)
    rpos = ref.positions.astype(np.float32)
    rdir = ref.directions.astype(np.float32)
    rstrand = ref.strand.astype(np.int32)
    tree = cKDTree(rpos.astype(np.float64), leafsize=32, balanced_tree=False, compact_nodes=False)
    matched = np.zeros((T, 2, M), bool)
    strand = np.full((T, 2, M), -1, np.int32) if want_strand else None
    nearest_d2 = np.full(M, np.inf, np.float32)
    nearest_cos = np.full(M, np.nan, np.float32)
    chunk = 20_000
    for lo in range(0, M, chunk):
        hi = min(lo + chunk, M)
        lists = tree.query_ball_point(qpos[lo:hi].astype(np.float64), r=d_max * (1 + 1e-6), workers=-1)
        lengths = np.fromiter((len(x) for x in lists), np.int64, len(lists))
        if lengths.sum() == 0:
            continue
        j = np.concatenate([np.asarray(x, np.int64) for x in lists])
        qi = np.repeat(np.arange(lo, hi), lengths)
        diff = rpos[j] - qpos[qi]
        d2 = np.einsum("pc,pc->p", diff, diff)
        keep = d2 <= np.float32(d_max * d_max)
        j, qi, d2 = j[keep], qi[keep], d2[keep]
        cs = np.einsum("pc,pc->p", rdir[j], qdir[qi])
        # sort pairs by (query, distance): the first pair of a query passing a test is its nearest
        order = np.lexsort((d2, qi))
        j, qi, d2, cs = j[order], qi[order], d2[order], cs[order]
        first = np.r_[True, qi[1:] != qi[:-1]]
        nearest_d2[qi[first]] = d2[first]
        nearest_cos[qi[first]] = cs[first]
        for t in range(T):
            within = d2 <= dist2_t[t]
            for v, c in enumerate((cs, np.abs(cs))):
                ok = within & (c >= cos_t[t])
                q_ok, idx = np.unique(qi[ok], return_index=True)
                matched[t, v, q_ok] = True
                if want_strand:
                    strand[t, v, q_ok] = rstrand[j[ok][idx]]
    return dict(matched=matched, strand=strand, nearest_distance=np.sqrt(nearest_d2.astype(np.float64)),
                nearest_cos=nearest_cos.astype(np.float64))


def _consistency(truth: Samples, matched: np.ndarray, pred_strand: np.ndarray) -> tuple[float | None, int]:
    """Per ground-truth strand, the share of its matched points that match its single
    most-matched predicted strand, averaged over the strands with any matched point."""
    gt = truth.strand[matched]
    pr = pred_strand[matched]
    if len(gt) == 0:
        return None, 0
    n_pred = int(pr.max()) + 1
    pairs, pair_counts = np.unique(gt * n_pred + pr, return_counts=True)
    pair_gt = pairs // n_pred
    best = np.zeros(truth.n_strands, np.int64)
    np.maximum.at(best, pair_gt, pair_counts)
    total = np.bincount(gt, minlength=truth.n_strands)
    has = total > 0
    return float(np.mean(best[has] / total[has])), int(has.sum())


def _ratio(num: float, den: float) -> float | None:
    return float(num) / float(den) if den else None


def _f1(p: float | None, r: float | None) -> float | None:
    if p is None or r is None:
        return None
    return 2 * p * r / (p + r) if p + r > 0 else 0.0


# --------------------------------------------------------------------------- the hair region


@dataclasses.dataclass(frozen=True)
class RegionGrid:
    """The hair region on a regular grid: voxel (i, j, k) centred at ``origin + edge *
    (i, j, k)``; ``region`` (X, Y, Z) bool; ``depth`` (X, Y, Z) float mm from the outside of
    the hair (0 outside); ``head`` (X, Y, Z) bool voxels inside the head (if known);
    ``shell`` the voxels inside the shell (if known); ``source`` says what defined the region."""

    origin: np.ndarray
    edge: float
    region: np.ndarray
    depth: np.ndarray
    head: np.ndarray
    source: str
    shell: np.ndarray | None = None

    def index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Voxel indices (N, 3) of points and whether each lies inside the grid."""
        p = np.asarray(points, np.float32)
        idx = np.floor((p - self.origin.astype(np.float32)) * np.float32(1.0 / self.edge) + np.float32(0.5)).astype(np.int32)
        inside = np.all((idx >= 0) & (idx < np.array(self.region.shape, np.int32)), axis=1)
        return idx, inside

    def lookup(self, volume: np.ndarray, points: np.ndarray, fill=0):
        idx, inside = self.index(points)
        out = np.full(len(idx), fill, dtype=volume.dtype)
        i = idx[inside]
        out[inside] = volume[i[:, 0], i[:, 1], i[:, 2]]
        return out

    def counts(self, points: np.ndarray) -> np.ndarray:
        """Points per voxel (X, Y, Z) int64 (points outside the grid ignored)."""
        idx, inside = self.index(points)
        i = idx[inside].astype(np.int64)
        X, Y, Z = self.region.shape
        flat = (i[:, 0] * Y + i[:, 1]) * Z + i[:, 2]
        return np.bincount(flat, minlength=self.region.size).reshape(self.region.shape)


def hair_region_grid(truth_points: np.ndarray, *, edge: float = 2.0, head: Mesh | None = None,
                     shell: Mesh | None = None, grid: VoxelGrid | None = None, margin: float = 10.0) -> RegionGrid:
    """The hair region: the grid's hair voxels when a VoxelGrid is given, else inside the
    shell and outside the head, else the voxels the ground-truth strands occupy (closed and
    hole-filled). ``depth`` is the distance to the nearest voxel outside the hair that is
    not head (so the scalp side does not count as surface)."""
    from scipy import ndimage

    pts = np.asarray(truth_points, np.float64)
    lo_parts = [pts.min(axis=0)] if len(pts) else []
    hi_parts = [pts.max(axis=0)] if len(pts) else []
    if shell is not None:
        lo_parts.append(shell.vertices.min(axis=0))
        hi_parts.append(shell.vertices.max(axis=0))
    if grid is not None:
        lo_parts.append(grid.origin)
        hi_parts.append(grid.origin + grid.edge * (np.array(grid.shape) - 1))
    if not lo_parts:
        raise ValueError("no ground-truth points and no shell or grid: the hair region is empty")
    lo = np.min(lo_parts, axis=0) - margin
    hi = np.max(hi_parts, axis=0) + margin
    shape = tuple(int(s) for s in np.ceil((hi - lo) / edge).astype(np.int64) + 1)
    origin = lo
    centres_axes = [origin[a] + edge * np.arange(shape[a]) for a in range(3)]
    head_mask = np.zeros(shape, bool)
    shell_mask = None
    if head is not None:
        from ..voxels import voxelize_solid
        head_mask = voxelize_solid(head, origin, edge, shape)
    if shell is not None:
        from ..voxels import voxelize_solid
        shell_mask = voxelize_solid(shell, origin, edge, shape)
    if grid is not None:
        # nearest grid voxel of every centre of ours
        idx = [np.floor((centres_axes[a] - grid.origin[a]) / grid.edge + 0.5).astype(np.int64) for a in range(3)]
        ok = [(i >= 0) & (i < grid.shape[a]) for a, i in enumerate(idx)]
        hair = (grid.labels & VOXEL_HAIR) != 0
        sub = hair[np.ix_(np.clip(idx[0], 0, grid.shape[0] - 1), np.clip(idx[1], 0, grid.shape[1] - 1),
                          np.clip(idx[2], 0, grid.shape[2] - 1))]
        region = sub & ok[0][:, None, None] & ok[1][None, :, None] & ok[2][None, None, :]
        source = "grid"
    elif shell_mask is not None:
        region = shell_mask & ~head_mask
        source = "shell"
    else:
        occupied = np.zeros(shape, bool)
        i = np.floor((pts - origin) / edge + 0.5).astype(np.int64)
        occupied[i[:, 0], i[:, 1], i[:, 2]] = True
        region = ndimage.binary_closing(occupied, iterations=2)
        region = ndimage.binary_fill_holes(region | occupied) & ~head_mask
        source = "truth"
    outside = ~region & ~head_mask
    depth = ndimage.distance_transform_edt(~outside) * edge
    depth[~region] = 0.0
    return RegionGrid(origin, float(edge), region, depth, head_mask, source, shell_mask)


def inside_solid(mesh: Mesh, mask: np.ndarray, region: RegionGrid, points: np.ndarray) -> np.ndarray:
    """Which points lie inside ``mesh``, given ``mask``, its voxelisation on ``region``'s grid.

    A point in a voxel whose 26 neighbours share its label takes that label; points near
    the surface (or off the grid) get the exact ray-parity test. Exact but for features
    thinner than a voxel, and several times faster than testing every point."""
    from scipy import ndimage

    from ..voxels import inside_mesh
    cube = np.ones((3, 3, 3), bool)
    boundary = ndimage.binary_dilation(mask, cube) & ~ndimage.binary_erosion(mask, cube, border_value=0)
    idx, on_grid = region.index(points)
    i = idx[on_grid]
    out = np.zeros(len(points), bool)
    label = mask[i[:, 0], i[:, 1], i[:, 2]]
    near = boundary[i[:, 0], i[:, 1], i[:, 2]]
    decided = np.flatnonzero(on_grid)[~near]
    out[decided] = label[~near]
    exact = np.flatnonzero(~on_grid)
    exact = np.concatenate([exact, np.flatnonzero(on_grid)[near]])
    if len(exact):
        out[exact] = inside_mesh(mesh, np.asarray(points, np.float64)[exact])
    return out


def _cv(values: np.ndarray) -> float | None:
    if len(values) < 2 or values.mean() == 0:
        return None
    return float(values.std() / values.mean())


def _density_cv(mask: np.ndarray, point_counts: np.ndarray, block: int) -> float | None:
    """CV of points per unit volume over blocks of block^3 voxels, counting only each
    block's voxels inside ``mask`` and only blocks at least half inside."""
    counts = np.where(mask, point_counts, 0)
    X, Y, Z = (int(math.ceil(s / block)) * block for s in mask.shape)
    pad = [(0, X - mask.shape[0]), (0, Y - mask.shape[1]), (0, Z - mask.shape[2])]
    c = np.pad(counts, pad).reshape(X // block, block, Y // block, block, Z // block, block).sum(axis=(1, 3, 5))
    v = np.pad(mask, pad).reshape(X // block, block, Y // block, block, Z // block, block).sum(axis=(1, 3, 5))
    keep = v >= (block ** 3) / 2
    return _cv(c[keep] / v[keep])


def _density_scale(region: np.ndarray, interior: np.ndarray, pred_counts: np.ndarray,
                   truth_counts: np.ndarray, voxel_size: float, block: int) -> dict:
    """One entry of ``density.scales``: std / mean of points per block of block^3 voxels
    over the hair region and its interior, prediction and truth, and pred / truth."""
    if block < 1:
        raise ValueError(f"density block sizes must be at least 1 voxel, got {block}")
    pred_cv, truth_cv = _density_cv(region, pred_counts, block), _density_cv(region, truth_counts, block)
    pred_in, truth_in = _density_cv(interior, pred_counts, block), _density_cv(interior, truth_counts, block)
    return {"voxel_mm": float(voxel_size * block), "block": int(block),
            "pred_cv": pred_cv, "truth_cv": truth_cv,
            "ratio": None if pred_cv is None or not truth_cv else pred_cv / truth_cv,
            "pred_interior_cv": pred_in, "truth_interior_cv": truth_in,
            "interior_ratio": None if pred_in is None or not truth_in else pred_in / truth_in}


def _angles(cos: np.ndarray) -> dict:
    signed = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    unsigned = np.degrees(np.arccos(np.clip(np.abs(cos), 0, 1)))
    out = {}
    for name, a in (("signed", signed), ("unsigned", unsigned)):
        out[name] = ({"median_deg": float(np.median(a)), "p90_deg": float(np.percentile(a, 90))}
                     if len(a) else {"median_deg": None, "p90_deg": None})
    return out


def strand_metrics(pred: Strands, truth: Strands, *, segment_length: float = 1.0,
                   thresholds: Sequence[tuple[float, float]] = DEFAULT_THRESHOLDS, backend: str = "auto",
                   head: Mesh | None = None, shell: Mesh | None = None, grid: VoxelGrid | None = None,
                   voxel_size: float = 2.0, density_block: int = 3,
                   density_scales: Sequence[int] = DENSITY_SCALES, surface_depth: float = 5.0,
                   region_metrics: bool = True, details: dict | None = None) -> dict:
    """Accuracy of predicted strands against ground truth (contracts.md).

    Parameters
    ----------
    pred, truth : Strands
        Predicted and ground-truth strands (mm), root first.
    segment_length : float
        Both sets are resampled to this segment length (mm) before sampling.
    thresholds : sequence of (float, float)
        (distance mm, angle degrees) pairs; contracts.md's by default.
    backend : {"auto", "numpy", "opencl"}
        Matching implementation (see :func:`match_samples`); the results agree.
    head, shell : Mesh, optional
        Enable "points inside the head" and "points outside the shell", and shape the hair
        region (inside the shell, outside the head).
    grid : VoxelGrid, optional
        The hair region (``VOXEL_HAIR`` voxels), e.g. from ``voxels.hair_region``.
    voxel_size : float
        Voxel edge (mm) of the region grid used for depth and coverage.
    density_block : int
        The legacy density keys (``density.pred_cv``, ...) count blocks of
        ``density_block``^3 voxels (6 mm by default).
    density_scales : sequence of int
        Block sizes (in voxels) of ``density.scales``, one entry per size, with
        ``density_block`` always among them; 1 is the voxel itself (2 mm by default), where
        clumping shows that coarser blocks average away.
    surface_depth : float
        The "visible surface": hair points at most this deep below the outside (mm).
    region_metrics : bool
        Also compute the region metrics (density, coverage, surface orientation, ...).
    details : dict, optional
        When given, filled with the arrays behind the numbers (samples, matches, region) for
        figures.

    Returns
    -------
    dict
        JSON-ready: ``format`` ``"hairgraph.eval/2"``; ``thresholds``: one entry per
        (distance, angle) with ``signed`` and ``unsigned`` precision, recall, f1 and
        consistency; ``pred`` / ``truth`` sizes; and, with ``region_metrics``,
        ``surface_orientation``, ``density`` (with ``scales``: std / mean per block size,
        both sides and their ratio), ``coverage``, ``inside_head``,
        ``outside_shell`` (None where the input it needs is missing). Undefined ratios
        (an empty set) are None.

    Examples
    --------
    >>> m = strand_metrics(strands, strands)  # doctest: +SKIP
    >>> m["thresholds"][0]["signed"]["f1"]  # doctest: +SKIP
    1.0
    """
    thresholds = tuple((float(d), float(a)) for d, a in thresholds)
    ps = sample_strands(pred, segment_length)
    ts = sample_strands(truth, segment_length)
    prec = match_samples(ps, ts, thresholds, want_strand=False, backend=backend)
    rec = match_samples(ts, ps, thresholds, want_strand=True, backend=backend)
    rows = []
    for t, (d, a) in enumerate(thresholds):
        row = {"distance_mm": d, "angle_deg": a}
        for v, variant in enumerate(VARIANTS):
            p = _ratio(prec["matched"][t, v].sum(), len(ps))
            r = _ratio(rec["matched"][t, v].sum(), len(ts))
            if v == 1 and np.array_equal(rec["matched"][t, 0], rec["matched"][t, 1]) and np.array_equal(
                    rec["strand"][t, 0], rec["strand"][t, 1]):
                cons, n_cons = row["signed"]["consistency"], row["signed"]["consistency_strands"]
            else:
                cons, n_cons = _consistency(ts, rec["matched"][t, v], rec["strand"][t, v])
            row[variant] = {"precision": p, "recall": r, "f1": _f1(p, r), "consistency": cons,
                            "consistency_strands": n_cons}
        rows.append(row)
    out = {
        "format": METRICS_FORMAT,
        "segment_length_mm": float(segment_length),
        "pred": {"strands": len(pred), "points": len(ps)},
        "truth": {"strands": len(truth), "points": len(ts)},
        "thresholds": rows,
    }
    if details is not None:
        details.update(pred_samples=ps, truth_samples=ts, precision_match=prec, recall_match=rec)
    if not region_metrics:
        return out
    if len(ts) == 0 and shell is None and grid is None:
        out.update(surface_orientation=None, density=None, coverage=None, inside_head=None, outside_shell=None)
        return out
    region = hair_region_grid(ts.positions, edge=voxel_size, head=head, shell=shell, grid=grid)
    # surface orientation: true points in the outer layer against their nearest prediction
    depth = region.lookup(region.depth, ts.positions, fill=0.0)
    surface = (depth > 0) & (depth <= surface_depth)
    near = surface & np.isfinite(rec["nearest_distance"])
    out["surface_orientation"] = {
        "depth_mm": float(surface_depth), "truth_points": int(surface.sum()),
        "matched_fraction": _ratio(near.sum(), surface.sum()),
        "within_mm": max(d for d, _ in thresholds),
        **_angles(rec["nearest_cos"][near]),
    }
    interior = region.region & (region.depth > surface_depth)
    pred_counts = region.counts(ps.positions)
    truth_counts = region.counts(ts.positions)
    out["density"] = {
        "voxel_mm": float(voxel_size * density_block),
        "region": region.source,
        "pred_cv": _density_cv(region.region, pred_counts, density_block),
        "truth_cv": _density_cv(region.region, truth_counts, density_block),
        "pred_interior_cv": _density_cv(interior, pred_counts, density_block),
        "truth_interior_cv": _density_cv(interior, truth_counts, density_block),
        "scales": [_density_scale(region.region, interior, pred_counts, truth_counts, voxel_size, block)
                   for block in sorted({int(b) for b in density_scales} | {int(density_block)})],
    }
    n_region = int(region.region.sum())
    out["coverage"] = {
        "voxel_mm": float(voxel_size), "region_voxels": n_region,
        "pred": _ratio(np.sum((pred_counts > 0) & region.region), n_region),
        "truth": _ratio(np.sum((truth_counts > 0) & region.region), n_region),
    }
    out["inside_head"] = None
    if head is not None and len(ps):
        inside = inside_solid(head, region.head, region, ps.positions)
        out["inside_head"] = {"points": int(inside.sum()), "fraction": float(inside.mean())}
    out["outside_shell"] = None
    if shell is not None and len(ps):
        if region.shell is None:  # the region came from a grid: voxelise the shell here
            from ..voxels import voxelize_solid
            region = dataclasses.replace(region, shell=voxelize_solid(shell, region.origin, region.edge,
                                                                      region.region.shape))
        outside = ~inside_solid(shell, region.shell, region, ps.positions)
        out["outside_shell"] = {"points": int(outside.sum()), "fraction": float(outside.mean())}
    if details is not None:
        details.update(region=region, surface=surface)
    return out
