"""Dense render hair from guide strands: each new strand blended from its root's nearest guides,
in the guides' root frames."""

from __future__ import annotations

import dataclasses
from typing import Annotated, NamedTuple

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_HEAD, Follicles, Mesh, Strands, SurfaceRegion, VoxelGrid

__all__ = ["interpolate", "InterpolateOutputs", "colour_from_guides", "GuideColourOutputs", "with_guide_colours", "guide_weights", "lock_centres", "resample_fractions", "root_frames",
           "blend_strands", "keep_in_volume", "head_candidates"]

_CHUNK = 8192  # render strands blended at once (bounds the temporaries: chunk x points x neighbours x 3)
_HEADING_ARC = 20.0  # mm: a guide's heading (for the parting test) is the direction to its point this far along


class InterpolateOutputs(NamedTuple):
    strands: Strands
    guide_ids: np.ndarray | None
    guide_weights: np.ndarray | None
    guides: Strands | None = None


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(_norm(v), 1e-12)[..., None]


def resample_fractions(points: np.ndarray, counts: np.ndarray, samples: int,
                       widths: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Resample polylines at common arc-length fractions.

    Parameters
    ----------
    points : (P, 3) array
        Polyline points, all strands concatenated, root first.
    counts : (G,) array
        Points per strand (each at least 1).
    samples : int
        Samples per strand, at arc-length fractions j / (samples - 1), j = 0 .. samples - 1.
    widths : (P,) or (P, C) array, optional
        A value (or C values, e.g. a colour) per point, resampled the same way.

    Returns
    -------
    table : (G, samples, 3) float64
        Sample j of strand g at the fraction j / (samples - 1) of its length (a strand of one
        point, or of zero length, repeats its root).
    length : (G,) float64
        Each strand's arc length, mm.
    widths : (G, samples) or (G, samples, C) float32 or None
        The resampled ``widths``.
    """
    pts = np.asarray(points, np.float64)
    counts = np.asarray(counts, np.int64)
    off = np.concatenate([[0], np.cumsum(counts)])
    starts, ends = off[:-1], off[1:] - 1
    sid = np.repeat(np.arange(len(counts)), counts)
    seg = _norm(np.diff(pts, axis=0))
    seg[sid[1:] != sid[:-1]] = 0.0
    cum = np.concatenate([[0.0], np.cumsum(seg)])  # non-decreasing over all strands
    length = cum[ends] - cum[starts]
    frac = np.linspace(0.0, 1.0, samples)
    target = cum[starts][:, None] + frac[None, :] * length[:, None]
    i0 = np.searchsorted(cum, target, side="right") - 1
    i0 = np.clip(i0, starts[:, None], np.maximum(ends - 1, starts)[:, None])
    i1 = np.minimum(i0 + 1, ends[:, None])
    span = cum[i1] - cum[i0]
    t = np.clip((target - cum[i0]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    t[span <= 0] = 0.0
    table = pts[i0] + t[..., None] * (pts[i1] - pts[i0])
    w = None
    if widths is not None:
        wv = np.asarray(widths, np.float32)
        tf = t.astype(np.float32)
        if wv.ndim == 2:
            tf = tf[..., None]
        w = (wv[i0] + tf * (wv[i1] - wv[i0])).astype(np.float32)
    return table, length, w


def root_frames(normals: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Orthonormal frames (N, 3, 3), rows (e1, e2, n): n the scalp normal, e1 the part of
    ``directions`` across n (any direction across n where ``directions`` runs along it),
    e2 = n x e1."""
    n = _unit(np.asarray(normals, np.float64))
    d = np.asarray(directions, np.float64)
    e1 = d - np.einsum("ij,ij->i", d, n)[:, None] * n
    weak = _norm(e1) < 1e-3 * np.maximum(_norm(d), 1e-12)
    if weak.any():  # the strand leaves along n: any direction across n (from the axis least along n)
        axis = np.eye(3)[np.argmin(np.abs(n[weak]), axis=1)]
        e1[weak] = axis - np.einsum("ij,ij->i", axis, n[weak])[:, None] * n[weak]
    e1 = _unit(e1)
    return np.stack([e1, np.cross(n, e1), n], axis=1)


def guide_weights(guide_roots: np.ndarray, guide_headings: np.ndarray, roots: np.ndarray, *, neighbours: int,
                  split_angle: float = 90.0) -> tuple[np.ndarray, np.ndarray]:
    """Each root's nearest guides and their blending weights.

    Parameters
    ----------
    guide_roots : (G, 3) array
        The guides' roots on the scalp, mm.
    guide_headings : (G, 3) array
        Unit direction of each guide from its root to its point about 20 mm along it.
    roots : (S, 3) array
        The new strands' roots, mm.
    neighbours : int
        Guides per root, k (fewer where there are fewer guides).
    split_angle : float
        A guide heading more than this many degrees away from the root's nearest guide is
        left out (weight 0): hair on the other side of a parting; 180 keeps every guide.

    Returns
    -------
    ids : (S, k) int32
        Guide indices, nearest first; -1 where a guide is left out.
    weights : (S, k) float32
        Weights, summing to 1 over each row (0 where the id is -1).

    Notes
    -----
    A compact smooth kernel w_i = (1 - (d_i / R)^2)^2 of the root distances d_i, with R the
    distance of the (k + 1)-th nearest guide: a guide's weight falls to 0 exactly where it
    leaves the k nearest, so the weights (and the strands) vary continuously over the
    scalp, with no seams where the neighbour set changes. With k or fewer guides R is twice
    the farthest distance.
    """
    from scipy.spatial import cKDTree

    g = len(guide_roots)
    k = int(min(neighbours, g))
    q = min(k + 1, g)
    dist, idx = cKDTree(np.asarray(guide_roots, np.float64)).query(np.asarray(roots, np.float64), k=q)
    dist, idx = dist.reshape(len(roots), q), idx.reshape(len(roots), q)
    if q > k:
        radius = dist[:, k]
    else:
        radius = 2.0 * dist[:, -1]
    dist, idx = dist[:, :k], idx[:, :k]
    radius = np.maximum(radius, 1e-9)
    w = np.clip(1.0 - (dist / radius[:, None]) ** 2, 0.0, None) ** 2
    heading = np.asarray(guide_headings, np.float64)
    if split_angle < 180.0 and k > 1:
        cos = np.einsum("skj,sj->sk", heading[idx], heading[idx[:, 0]])
        out = cos < np.cos(np.radians(split_angle))
        w[out] = 0.0
    else:
        out = np.zeros(w.shape, bool)
    total = w.sum(axis=1)
    none = total <= 1e-12  # every guide at the same distance as the (k + 1)-th: the nearest alone
    w[none] = 0.0
    w[none, 0] = 1.0
    total[none] = 1.0
    w /= total[:, None]
    ids = idx.astype(np.int32)
    ids[out & (w == 0.0)] = -1
    return ids, w.astype(np.float32)


def lock_centres(guide_roots: np.ndarray, guide_headings: np.ndarray, roots: np.ndarray, headings: np.ndarray,
                 spacing: float, split_angle: float = 90.0) -> np.ndarray:
    """Each root's lock: the guide it clumps to, one guide per ``spacing`` mm cube of roots.

    Parameters
    ----------
    guide_roots : (G, 3) array
        The guides' roots, mm.
    guide_headings : (G, 3) array
        Unit heading of each guide (as :func:`guide_weights`').
    roots : (S, 3) array
        The new strands' roots, mm.
    headings : (S, 3) array
        Unit heading of each new strand (its nearest guide's).
    spacing : float
        Edge of the cubes, mm: the guide nearest each occupied cube's centre is its lock's
        centre, so locks are about this far apart.
    split_angle : float
        A root whose nearest centre heads more than this many degrees away from it (across a
        parting) clumps to none.

    Returns
    -------
    (S,) int64
        Guide index of each root's lock centre, -1 for none.

    Examples
    --------
    >>> g = np.array([[0.0, 0, 0], [1, 0, 0], [10, 0, 0]])
    >>> h = np.tile([0.0, -1, 0], (3, 1))
    >>> lock_centres(g, h, np.array([[0.4, 0, 0], [9.0, 0, 0]]), h[:2], 5.0).tolist()
    [1, 2]
    """
    from scipy.spatial import cKDTree

    g = np.asarray(guide_roots, np.float64)
    cell = np.floor(g / spacing).astype(np.int64)
    d = np.linalg.norm(g - (cell + 0.5) * spacing, axis=1)
    _, inverse = np.unique(cell, axis=0, return_inverse=True)
    order = np.lexsort((np.arange(len(g)), d, inverse.reshape(-1)))  # per cube, nearest its centre first
    first = np.ones(len(order), bool)
    first[1:] = inverse.reshape(-1)[order][1:] != inverse.reshape(-1)[order][:-1]
    centres = order[first]
    _, j = cKDTree(g[centres]).query(np.asarray(roots, np.float64))
    out = centres[j].astype(np.int64)
    cos = np.einsum("sj,sj->s", np.asarray(guide_headings, np.float64)[out], np.asarray(headings, np.float64))
    out[cos < np.cos(np.radians(split_angle))] = -1
    return out


def blend_strands(local: np.ndarray, frames: np.ndarray, ids: np.ndarray, weights: np.ndarray, roots: np.ndarray,
                  normals: np.ndarray) -> np.ndarray:
    """Blend guides, given in their root frames, at new roots.

    Parameters
    ----------
    local : (G, M, 3) float32
        Each guide's samples relative to its root, in its root frame (e1, e2, n).
    frames : (G, 3, 3)
        The guides' root frames (rows e1, e2, n).
    ids, weights : (S, k)
        Guides and weights per new strand (:func:`guide_weights`; id -1 has weight 0).
    roots, normals : (S, 3)
        The new strands' roots and scalp normals.

    Returns
    -------
    (S, M, 3) float32
        The new strands: root + sum_k w_k (x_k e1'_k + y_k e2'_k + z_k n), with (x, y, z)_k
        guide k's local coordinates and e1'_k its e1 carried across the new root's normal n
        (e2'_k = n x e1'_k), so each guide's shape is transported to the new root's frame
        before the blend.
    """
    s_count, k = ids.shape
    m = local.shape[1]
    out = np.empty((s_count, m, 3), np.float32)
    n_all = _unit(np.asarray(normals, np.float64))
    for a in range(0, s_count, _CHUNK):
        b = min(a + _CHUNK, s_count)
        g = np.maximum(ids[a:b], 0)
        w = weights[a:b].astype(np.float64)
        n = n_all[a:b]
        e1 = frames[g, 0]  # (c, k, 3)
        e1 = _unit(e1 - np.einsum("ckj,cj->ck", e1, n)[..., None] * n[:, None, :])
        e2 = np.cross(n[:, None, :], e1)
        # (c, k, 3, 3): row i of guide k's rotation into the world, scaled by its weight
        basis = (np.stack([e1, e2, np.broadcast_to(n[:, None, :], e1.shape)], axis=2)
                 * w[:, :, None, None]).astype(np.float32)
        o = out[a:b]
        o[:] = np.asarray(roots[a:b], np.float32)[:, None, :]
        for kk in range(k):  # one batched (M, 3) @ (3, 3) product per neighbour
            o += np.matmul(local[g[:, kk]], basis[:, kk])
    return out


def keep_in_volume(grid: VoxelGrid, points: np.ndarray, *, chunk: int = 1 << 20) -> tuple[np.ndarray, int]:
    """Move every point outside the hair region (``VOXEL_HAIR`` voxels; ``VOXEL_HEAD`` voxels
    count as inside, the exact head test deals with them) into the nearest hair voxel of the
    region's boundary (its cell, at the point nearest to where it was).

    Returns the points (a copy, of the same dtype) and how many moved."""
    from scipy import ndimage
    from scipy.spatial import cKDTree

    pts = np.array(points, copy=True)
    labels = np.asarray(grid.labels)
    hair = (labels & VOXEL_HAIR) > 0
    allowed = ((labels & (VOXEL_HAIR | VOXEL_HEAD)) > 0).reshape(-1)
    shape = np.array(grid.shape)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    outside = np.zeros(len(pts), bool)
    for a in range(0, len(pts), chunk):
        idx = grid.index_of(pts[a:a + chunk])
        ok = np.all((idx >= 0) & (idx < shape), axis=1)
        outside[a:a + chunk] = ~(ok & allowed[np.where(ok, idx @ strides, 0)])
    bad = np.flatnonzero(outside)
    if len(bad) == 0:
        return pts, 0
    edge_voxels = hair & ~ndimage.binary_erosion(hair, border_value=0)
    centres = grid.centers(np.argwhere(edge_voxels))
    q = pts[bad].astype(np.float64)
    _, near = cKDTree(centres).query(q, workers=2)  # the answer does not depend on the threads
    c = centres[near]
    half = 0.5 * grid.edge * (1.0 - 1e-3)
    pts[bad] = c + np.clip(q - c, -half, half)
    return pts, int(len(bad))


def head_candidates(mesh: Mesh, points: np.ndarray, *, chunk: int = 1 << 20) -> np.ndarray:
    """Indices of the points that may lie inside ``mesh``: exactly the points
    ``strands.clear_head``'s prefilter keeps (its voxelised head at the same edge, dilated by
    the same two voxels, as a 5^3 maximum filter), looked up in chunks, so that the full
    render hair is indexed once and only these points meet the exact test."""
    from scipy import ndimage

    from hairgraph.nodes.voxels import voxelize_solid

    lo, hi = mesh.bounds()
    steps = 2  # as _clear._near_head with band 0
    edge = max(1.0, float(np.prod(hi - lo)) ** (1 / 3) / 400.0)
    pad = (steps + 2) * edge
    lo, hi = lo - pad, hi + pad
    shape = tuple(int(s) for s in np.ceil((hi - lo) / edge).astype(int) + 1)
    inside = voxelize_solid(mesh, lo, edge, shape)
    near = ndimage.maximum_filter(inside.view(np.uint8), size=2 * steps + 1, mode="constant").view(bool).reshape(-1)
    del inside
    dims = np.array(shape)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    keep = np.zeros(len(points), bool)
    for a in range(0, len(points), chunk):
        idx = np.floor((np.asarray(points[a:a + chunk], np.float64) - lo) / edge + 0.5).astype(np.int64)
        ok = np.all((idx >= 0) & (idx < dims), axis=1)
        keep[a:a + chunk] = ok & near[np.where(ok, idx @ strides, 0)]
    return np.flatnonzero(keep)


def _scalp_region_of(head: Mesh, feet: np.ndarray) -> SurfaceRegion:
    """The head's faces near the guides' roots: those whose centroid lies within the guides'
    typical spacing (the median distance between neighbouring roots, or a face's size if
    larger) of a root's foot."""
    from scipy.spatial import cKDTree

    tree = cKDTree(feet)
    if len(feet) > 1:
        d, _ = tree.query(feet, k=2)
        spacing = float(np.median(d[:, 1]))
    else:
        spacing = 0.0
    tri = head.vertices[head.faces]
    edge = float(np.median(np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1)))
    reach = max(spacing, edge)
    d, _ = tree.query(tri.mean(axis=1), distance_upper_bound=reach)
    return SurfaceRegion(mesh=head, faces=np.isfinite(d))


def with_guide_colours(strands: Strands, guides: Strands, ids: np.ndarray, weights: np.ndarray) -> Strands:
    """``strands`` (S strands of equal point counts, made from ``guides`` with ``ids`` /
    ``weights`` (S, k)) with their guides' colours blended by the same weights: per point at
    the same arc-length fractions where the guides have ``point_colors`` (``colors`` then
    their mean per strand), else per strand from the guides' ``colors``; unchanged where the
    guides have neither."""
    ids, weights = np.asarray(ids), np.asarray(weights, np.float32)
    counts = np.asarray(strands.counts)
    gpc = getattr(guides, "point_colors", None)  # per-point colour (root to tip), where the guides have it
    if gpc is not None:
        points = int(counts[0]) if len(counts) else 0
        if np.any(counts != points):
            raise ValueError("per-point guide colours need strands of equal point counts")
        _, _, gcol = resample_fractions(np.asarray(guides.points), np.asarray(guides.counts, np.int64), points,
                                        np.asarray(gpc, np.float32).reshape(-1, 3))
        point_colors = np.zeros((len(counts), points, 3), np.float32)
        for kk in range(ids.shape[1]):
            point_colors += weights[:, kk, None, None] * gcol[np.maximum(ids[:, kk], 0)]
        return strands.with_point_colors(point_colors.reshape(-1, 3))  # colors: their mean per strand
    if guides.colors is not None:
        gc = np.asarray(guides.colors, np.float32)
        colors = np.einsum("sk,skc->sc", weights, gc[np.maximum(ids, 0)]).astype(np.float32)
        return dataclasses.replace(strands, colors=colors)
    return strands


class GuideColourOutputs(NamedTuple):
    strands: Strands
    guides: Strands | None


@node("strands.colour_from_guides", version=1)
def colour_from_guides(strands: Strands, guides: Strands, guide_ids: np.ndarray | None = None,
                       guide_weights: np.ndarray | None = None, *, ctx: Context) -> GuideColourOutputs:
    """Give render hair its guides' colours, blended with the weights that made its shapes.

    Parameters
    ----------
    strands : Strands
        Render hair from ``strands.interpolate`` (its ``strands``).
    guides : Strands
        The guides it was made from, now with colours (e.g. ``strands.colour_from_photos`` of
        the same strands ``strands.interpolate`` took as guides).
    guide_ids, guide_weights : (S, k) arrays, optional
        ``strands.interpolate``'s ``guide_ids`` / ``guide_weights``. None (its ``count`` 0,
        no render hair): ``strands`` are the guides themselves, and the coloured ``guides``
        are passed on in their place.

    Returns
    -------
    GuideColourOutputs
        ``strands``: the render hair with ``point_colors`` (root to tip, at the same
        arc-length fractions, where the guides have them; ``colors`` their mean) or
        ``colors`` blended from the guides'; ``guides``: the coloured guides (None without
        render hair), for ``usd.export_groom``'s ``guides``.

    Notes
    -----
    Not in the paper. The colour blend is the one ``strands.interpolate`` applies when its
    guides already carry colours, bit for bit; as a node of its own it lets the render hair
    be interpolated while the guides are still being coloured (the two do not depend on each
    other), and a change of colour re-runs only this cheap blend.

    Examples
    --------
    >>> hair = interpolate(guides, head, count=100_000)  # doctest: +SKIP
    >>> coloured = colour_from_guides(hair.strands, colour_from_photos(...).strands,  # doctest: +SKIP
    ...                               hair.guide_ids, hair.guide_weights)
    """
    if (guide_ids is None) != (guide_weights is None):
        raise NodeError("give both guide_ids and guide_weights, or neither",
                        input="guide_ids" if guide_ids is None else "guide_weights")
    if guide_ids is None:
        ctx.log.info("colour_from_guides: no render hair, the %d coloured guides pass through", len(guides))
        return GuideColourOutputs(guides, None)
    ids, w = np.asarray(guide_ids), np.asarray(guide_weights)
    if ids.ndim != 2 or ids.shape != w.shape or len(ids) != len(strands):
        raise NodeError(f"guide_ids {ids.shape} and guide_weights {w.shape} must both be (strands, k) for the "
                        f"{len(strands):,} strands", input="guide_ids")
    if len(ids) and (ids.max() >= len(guides) or ids.min() < -1):
        raise NodeError(f"guide_ids refer to guides outside 0..{len(guides) - 1}: not the guides the strands "
                        "were made from?", input="guides")
    if guides.colors is None and getattr(guides, "point_colors", None) is None:
        ctx.log.warning("colour_from_guides: the guides carry no colour; the strands stay uncoloured")
    try:
        out = with_guide_colours(strands, guides, ids, w)
    except ValueError as e:
        raise NodeError(str(e), input="strands") from None
    return GuideColourOutputs(out, guides)


@node("strands.interpolate", version=2)
def interpolate(guides: Strands, head: Mesh, follicles: Follicles | None = None,
                region: SurfaceRegion | None = None, grid: VoxelGrid | None = None, *,
                count: Annotated[int | None, Range(0, 5_000_000)] = None,
                points: Annotated[int, Range(2, 2000)] = 64,
                neighbours: Annotated[int, Range(1, 16)] = 4,
                split_angle: Annotated[float, Range(0.0, 180.0)] = 90.0,
                clump: Annotated[float, Range(0.0, 1.0)] = 0.0,
                clump_strength: Annotated[float, Range(0.0, 1.0)] = 0.5,
                clump_spacing: Annotated[float, Range(0.0, 100.0)] = 0.0,
                jitter: Annotated[float, Range(0.0, 50.0)] = 0.0,
                inset: Annotated[float, Range(0.0, 50.0)] = 0.0,
                lift: Annotated[float, Range(0.0, 10.0)] = 0.5,
                clearance: Annotated[float, Range(0.0, 10.0, exclusive_min=True)] = 0.5,
                seed: int = 0, ctx: Context) -> InterpolateOutputs:
    """Dense render hair from guide strands: each new strand blended from its root's nearest
    guides, in their root frames.

    Parameters
    ----------
    guides : Strands
        The guide strands (e.g. the reconstruction, after ``strands.clear_head``), roots on
        the scalp.
    head : Mesh
        The head: scalp normals for the root frames, and the exact inside test every point
        is kept out of (``strands.clear_head``'s).
    follicles : Follicles | None
        The new strands' roots (e.g. ``follicles.hcp`` on the scalp region with the render
        count); their normals are the scalp normals.
    region : SurfaceRegion | None
        Without ``follicles``: the scalp region to pack ``count`` roots on (hexagonal close
        packing, as ``follicles.hcp``). Without either, the head's faces within the guides'
        spacing of their roots.
    grid : VoxelGrid | None
        The hair volume (``VOXEL_HAIR`` voxels, e.g. ``voxels.hair_region``); every point but
        the roots outside it (and outside the head's voxels, which the exact head test deals
        with) is moved into its nearest boundary voxel. None: no volume constraint.
    count : int | None
        New strands. With ``follicles``: None takes all of them, fewer takes an even subset;
        without: the number of roots packed on the region (None: 100,000). 0: no render hair
        (``strands`` is then ``guides`` itself, and ``guides``, ``guide_ids`` and
        ``guide_weights`` are None), so that one graph input can turn the render hair off.
    points : int
        Points per new strand, at even arc-length fractions (the guides are resampled to the
        same fractions before the blend).
    neighbours : int
        Guides blended per strand, k.
    split_angle : float
        Degrees: a neighbour heading (over its first 20 mm) more than this away from the
        nearest guide's is left out, so strands do not cross a parting; 180 keeps all.
    clump : float
        Share of the strands pulled towards their nearest guide (or their lock's centre, with
        ``clump_spacing``; chosen at random with ``seed``); 0: no clumping.
    clump_strength : float
        How far a clumped strand is pulled at its tip (1: onto the guide); the pull grows
        from 0 at the root (smoothstep in the arc fraction).
    clump_spacing : float
        Locks, mm: with ``clump``, strands are pulled to their lock's centre guide, one guide
        per cube of this edge (:func:`lock_centres`), rather than to their nearest guide; a
        centre heading across a parting clumps none. 0: the nearest guide.
    jitter : float
        Per-strand random offset at the tip across the root's normal, mm (standard
        deviation per axis; grows linearly from 0 at the root); 0: none.
    inset : float
        With ``grid``: the volume the strands keep to leaves out the hair voxels within this
        many mm of the shell side (:func:`hairgraph.nodes.voxels.shell_band`), as
        ``strands.grow``'s ``inset`` does for the guides; 0: the whole hair volume.
    lift : float
        The new roots stand this far off the scalp along its normal, mm (reconstructed and
        synthetic roots stand about 0.5 mm off).
    clearance : float
        Points inside the head land this far outside it, mm (``strands.clear_head``).
    seed : int
        Seeds the clump choice and the jitter: the same seed gives the same strands.

    Returns
    -------
    InterpolateOutputs
        ``strands``: the render hair, ``points`` points each, root first; ``follicle_ids``
        the roots' follicle ids, ``layers`` the nearest guide's, ``widths`` (per point),
        ``colors`` (per strand) and ``point_colors`` (per point, root to tip, at the same
        arc-length fractions; ``colors`` then their mean per strand) blended from the guides'
        with the weights (None where the guides have none). ``guide_ids`` (S, k) int32: per strand the indices of its guides
        in ``guides`` (nearest first; -1 for a neighbour left out), ``guide_weights``
        (S, k) float32 their weights (each row sums to 1; 0 for -1), the blend that made
        each strand's shape before clumping, jitter and the head and volume constraints;
        ``guides`` the guides, unchanged, for ``usd.export_groom``'s ``guides`` input. With
        ``count`` 0: ``strands`` is the guides, the other three None (the export then writes
        the guides as ``/Groom/Strands`` and no ``/Groom/Guides``, as without this node).

    Notes
    -----
    Not in the paper (it grows one strand per follicle). Weights are those of the k nearest
    guide roots (Euclidean distance between roots on the scalp, a compact smooth kernel,
    :func:`guide_weights`), chosen over barycentric coordinates in a Delaunay triangulation
    of a scalp parameterisation because they need no parameterisation of the closed head
    (no cut, no distortion at the hairline), treat roots outside the guides' hull (the
    hairline) like any other, and let a parting be respected by leaving out the guides that
    head the other way; the kernel vanishes where a guide leaves the k nearest, so the blend
    is continuous over the scalp. Each guide is resampled to ``points`` arc-length fractions
    and written relative to its root in its root frame (e1 its initial direction across the
    scalp normal n, e2 = n x e1, n); at a new root the frame is carried across (e1 projected
    on the new normal's plane) and the guide's local coordinates are placed in it, so each
    guide's shape follows the curvature of the scalp to the new root instead of being
    averaged as positions (on a sphere, exactly a rotation about the centre). Then the
    optional clumping and jitter; then the hair volume (``grid``, less its ``inset``); last, as in
    ``strands.clear_head``, the exact inside test against ``head`` and the push out, so no
    point lies inside the head. Fully vectorised (strands in blocks of 8,192).

    Examples
    --------
    >>> out = interpolate(guides, head, follicles, count=100_000)  # doctest: +SKIP
    >>> len(out.strands), out.guide_weights.sum(axis=1).min()  # doctest: +SKIP
    (100000, 0.99999994)
    """
    from hairgraph.nodes.follicles import even_subset, hcp_follicles, interpolate_normals
    from hairgraph.nodes.scalp import closest_points

    from ._clear import push_out_inside

    if len(head.faces) == 0:
        raise NodeError("the head mesh has no faces", input="head")
    gcounts = np.asarray(guides.counts, np.int64)
    if len(gcounts) == 0:
        raise NodeError("no guide strands to interpolate", input="guides")
    if np.any(gcounts < 1):
        raise NodeError("a guide strand has no points", input="guides")
    gpts = np.asarray(guides.points)
    if not np.all(np.isfinite(gpts)):
        raise NodeError("guide points are not all finite", input="guides")
    if count == 0:  # no render hair: the guides are the strands
        ctx.log.info("interpolate: count 0, no render hair: the %d guides pass through", len(gcounts))
        return InterpolateOutputs(guides, None, None, None)
    if grid is not None and not np.any(np.asarray(grid.labels) & VOXEL_HAIR):
        raise NodeError("the hair volume has no hair voxels", input="grid")
    if grid is not None and inset > 0.0:
        from hairgraph.nodes.voxels import shell_band

        labels = np.array(grid.labels, copy=True)
        labels[shell_band(labels, int(round(inset / grid.edge)))] &= ~np.uint8(VOXEL_HAIR)
        if not np.any(labels & VOXEL_HAIR):
            raise NodeError(f"no hair voxels are more than inset {inset:g} mm from the shell", input="inset")
        grid = dataclasses.replace(grid, labels=labels)

    # --- the new roots
    if follicles is not None:
        if len(follicles) == 0:
            raise NodeError("the follicle set is empty", input="follicles")
        if count is not None and count > len(follicles):
            raise NodeError(f"count {count:,} is more than the {len(follicles):,} follicles given: pack more "
                            "follicles or lower count", input="count")
        take = np.arange(len(follicles)) if count is None else even_subset(len(follicles), count)
        froots = np.asarray(follicles.positions, np.float64)[take]
        fnormals = np.asarray(follicles.normals, np.float64)[take]
        fids = np.asarray(follicles.ids, np.int32)[take]
    else:
        n_new = 100_000 if count is None else int(count)
        if region is None:
            g_feet = closest_points(head, gpts[np.concatenate([[0], np.cumsum(gcounts)[:-1]])])[0]
            region = _scalp_region_of(head, g_feet)
        elif not np.any(region.faces):
            raise NodeError("the scalp region has no faces", input="region")
        packed = hcp_follicles(region, None, n_new, log=ctx.log)
        froots = np.asarray(packed.positions, np.float64)
        fnormals = np.asarray(packed.normals, np.float64)
        fids = np.asarray(packed.ids, np.int32)
    fnormals = _unit(fnormals)
    if not (np.all(np.isfinite(froots)) and np.all(np.isfinite(fnormals))):
        raise NodeError("follicle positions or normals are not all finite", input="follicles")
    roots = froots + lift * fnormals
    s_count = len(roots)
    ctx.check_memory(float(s_count) * points * (3 * 4 * 4 + 16) + float(len(gcounts)) * points * 64,
                     what=f"{s_count:,} render strands of {points} points", input="count")
    ctx.progress(0, 4, "resampling the guides")

    # --- guides: resampled to common fractions, in their root frames
    table, glen, gwidths = resample_fractions(gpts, gcounts, points, guides.widths)
    groots = table[:, 0]
    feet, faces, _ = closest_points(head, groots)
    gnormals = interpolate_normals(head, faces, feet)
    frames = root_frames(gnormals, table[:, 1] - groots)
    local = np.einsum("gij,gmj->gmi", frames, table - groots[:, None, :]).astype(np.float32)
    j_head = np.clip(np.round(_HEADING_ARC / np.maximum(glen, 1e-9) * (points - 1)), 1, points - 1).astype(np.int64)
    headings = _unit(table[np.arange(len(table)), j_head] - groots)
    headings[glen <= 0] = gnormals[glen <= 0]

    # --- weights and blend
    ctx.progress(1, 4, "blending")
    ids, weights = guide_weights(feet, headings, froots, neighbours=neighbours, split_angle=split_angle)
    out = blend_strands(local, frames, ids, weights, roots, fnormals)
    nearest = ids[:, 0]  # never -1
    frac = np.linspace(0.0, 1.0, points, dtype=np.float32)
    rng = np.random.default_rng(seed)
    if clump > 0.0 and clump_strength > 0.0:
        chosen = np.flatnonzero(rng.random(s_count) < clump)
        ramp = clump_strength * frac * frac * (3.0 - 2.0 * frac)
        centre = nearest if clump_spacing <= 0.0 else lock_centres(feet, headings, froots, headings[nearest],
                                                                    clump_spacing, split_angle)
        chosen = chosen[centre[chosen] >= 0]
        for a in range(0, len(chosen), _CHUNK):
            c = chosen[a:a + _CHUNK]
            out[c] += ramp[None, :, None] * (table[centre[c]].astype(np.float32) - out[c])
    else:
        rng.random(s_count)  # the jitter draws the same numbers whether or not clumping is on
    if jitter > 0.0:
        f = root_frames(fnormals, np.broadcast_to([0.0, 1.0, 0.0], fnormals.shape))
        ab = rng.normal(0.0, jitter, size=(s_count, 2))
        tip = (ab[:, :1] * f[:, 0] + ab[:, 1:] * f[:, 1]).astype(np.float32)
        for a in range(0, s_count, _CHUNK):
            out[a:a + _CHUNK] += frac[None, :, None] * tip[a:a + _CHUNK, None, :]

    # --- constraints: the hair volume, then (last) the head
    ctx.progress(2, 4, "keeping the strands in the hair volume and out of the head")
    flat = out.reshape(-1, 3)
    if grid is not None:
        body = out[:, 1:].reshape(-1, 3)  # roots stay on the scalp, wherever the voxels end
        moved_pts, moved_vol = keep_in_volume(grid, body)
        out[:, 1:] = moved_pts.reshape(s_count, points - 1, 3)
        del body, moved_pts
        ctx.log.info("interpolate: %d points outside the hair volume moved into it", moved_vol)
    cand = head_candidates(head, flat)
    near = flat[cand].astype(np.float64)
    moved, still = push_out_inside(head, near, clearance, near=np.arange(len(cand)))
    moved_head = len(moved)
    if len(still):
        ctx.log.warning("interpolate: %d points still inside the head after 5 pushes", len(still))
    pushed = flat.copy()
    pushed[cand] = near
    ctx.log.info("interpolate: %d of %d points inside the head moved to %.2f mm outside it", moved_head,
                 len(flat), clearance)
    ctx.progress(3, 4, "strand attributes")

    # --- attributes
    widths = None
    if gwidths is not None:
        widths = np.zeros((s_count, points), np.float32)
        for kk in range(ids.shape[1]):
            widths += weights[:, kk, None] * gwidths[np.maximum(ids[:, kk], 0)]
        widths = widths.reshape(-1)
    layers = np.asarray(guides.layers, np.int32)[nearest]
    strands = Strands(points=pushed.astype(np.float32), counts=np.full(s_count, points, np.int32),
                      follicle_ids=fids, layers=layers, widths=widths)
    strands = with_guide_colours(strands, guides, ids, weights)
    ctx.progress(4, 4, "done")
    ctx.log.info("interpolate: %d render strands of %d points from %d guides (k = %d)", s_count, points,
                 len(gcounts), ids.shape[1])
    return InterpolateOutputs(strands, ids, weights, guides)
