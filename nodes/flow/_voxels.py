"""Flow voxels (paper §4.3): eq 6 on the surface voxels, then inward one voxel shell at a time."""

from __future__ import annotations

from typing import Annotated

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_SURFACE, FlowField, FlowSamples, VoxelGrid

__all__ = ["surface_voxels", "propagate_inward"]

# the 26 neighbour offsets and their unit directions
_OFFSETS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)])
_UNIT = _OFFSETS / np.linalg.norm(_OFFSETS, axis=1, keepdims=True)


def _padded_flat(shape: tuple[int, int, int]) -> tuple[tuple[int, int, int], np.ndarray]:
    """Shape of the grid padded by one voxel and the flat offsets of the 26 neighbours in it,
    so neighbour lookups need no bounds checks."""
    ps = tuple(s + 2 for s in shape)
    flat = (_OFFSETS[:, 0] * ps[1] + _OFFSETS[:, 1]) * ps[2] + _OFFSETS[:, 2]
    return ps, flat


def _unpad(flat: np.ndarray, ps: tuple[int, int, int], shape: tuple[int, int, int]) -> np.ndarray:
    """Flat indices in the grid of flat indices of interior voxels of the padded grid."""
    i, rest = np.divmod(flat, ps[1] * ps[2])
    j, k = np.divmod(rest, ps[2])
    return ((i - 1) * shape[1] + (j - 1)) * shape[2] + (k - 1)


def _pad_index(idx: np.ndarray, ps: tuple[int, int, int]) -> np.ndarray:
    return ((idx[:, 0] + 1) * ps[1] + (idx[:, 1] + 1)) * ps[2] + (idx[:, 2] + 1)


def _normalise(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(v, axis=-1)
    ok = n > 1e-12
    out = np.zeros_like(v)
    out[ok] = v[ok] / n[ok, None]
    return out, ok


def _surface_mask(grid: VoxelGrid) -> np.ndarray:
    hair = (grid.labels & VOXEL_HAIR) != 0
    surface = hair & ((grid.labels & VOXEL_SURFACE) != 0)
    if not surface.any():
        raise NodeError("the voxel grid has no shell-surface voxels (VOXEL_SURFACE)", input="grid")
    return surface


def _bin_samples(samples: FlowSamples, grid: VoxelGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge samples per voxel: weighted mean position, summed weighted direction, weight."""
    pos = np.asarray(samples.positions, np.float64)
    d = np.asarray(samples.directions, np.float64)
    w = np.asarray(samples.weights, np.float64)
    ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(d), axis=1) & np.isfinite(w) & (w > 0)
    pos, d, w = pos[ok], d[ok], w[ok]
    if len(pos) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    key = grid.index_of(pos)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    m = inv.max() + 1
    wsum = np.bincount(inv, w, m)
    psum = np.stack([np.bincount(inv, w * pos[:, c], m) for c in range(3)], axis=1)
    dsum = np.stack([np.bincount(inv, w * d[:, c], m) for c in range(3)], axis=1)
    return psum / wsum[:, None], dsum, wsum


@node("flow.surface_voxels", version=1)
def surface_voxels(samples: FlowSamples, grid: VoxelGrid, *,
                   radius: Annotated[float, Range(0.0, None, exclusive_min=True)] = 10.0,
                   ctx: Context) -> FlowField:
    """The flow of each shell-surface voxel: the mean of the 3D samples within ``radius`` (eq 6).

    Parameters
    ----------
    samples : FlowSamples
        3D flow observations on the shell (flow.lift_to_shell).
    grid : VoxelGrid
        The hair region; its ``VOXEL_SURFACE`` voxels get a flow.
    radius : float
        r of eq 6, mm (paper: 10 voxels of 1 mm).

    Returns
    -------
    FlowField
        Unit vectors on the surface voxels (``defined`` there), nothing inside yet.

    Notes
    -----
    Eq 6: w(i,j,k) = Ave(sum Q(x,y,z)) over the samples with (x-i)^2 + (y-j)^2 + (z-k)^2 <= r^2,
    weighted by the samples' weights (viewing angle). Samples are first merged per voxel (their
    weighted mean position carries the merged sample), which keeps the ball queries
    (``scipy.spatial.cKDTree``) small. Surface voxels with no sample within r take the mean of
    their filled surface neighbours, repeatedly, and any surface voxel still empty (a part of
    the surface no view saw) takes the vector of the nearest filled one. Coverage is logged.

    Examples
    --------
    >>> field = surface_voxels(samples, grid, radius=10.0)  # doctest: +SKIP
    """
    from scipy.spatial import cKDTree

    surface = _surface_mask(grid)
    idx = np.argwhere(surface)
    centres = grid.centers(idx)
    bpos, bdir, bw = _bin_samples(samples, grid)
    if len(bpos) == 0:
        raise NodeError("no usable flow samples (all weights zero or positions undefined)", input="samples")
    tree = cKDTree(bpos)
    acc = np.zeros((len(idx), 3))
    chunk = 4096
    for start in range(0, len(idx), chunk):
        sub = cKDTree(centres[start:start + chunk])
        pairs = sub.sparse_distance_matrix(tree, radius, output_type="ndarray")
        if len(pairs):
            for c in range(3):
                acc[start:start + chunk, c] = np.bincount(pairs["i"], bdir[pairs["j"], c], len(sub.data))
        ctx.progress(min(start + chunk, len(idx)), len(idx), "surface voxels (eq 6)")
    vec, ok = _normalise(acc)
    observed = ok.mean()
    vec, ok, by_neighbours = _fill_surface(idx, vec, ok, grid.shape)
    ctx.log.info("surface voxels: %d; with samples within %.3g mm: %.1f%%; filled from neighbours: %.1f%%; "
                 "nearest-filled: %.1f%%", len(idx), radius, 100 * observed, 100 * by_neighbours,
                 100 * (1 - observed - by_neighbours))
    vectors = np.zeros(grid.shape + (3,), np.float32)
    defined = np.zeros(grid.shape, bool)
    vectors[idx[:, 0], idx[:, 1], idx[:, 2]] = vec
    defined[idx[:, 0], idx[:, 1], idx[:, 2]] = ok
    return FlowField(grid=grid, vectors=vectors, defined=defined)


def _fill_surface(idx: np.ndarray, vec: np.ndarray, ok: np.ndarray, shape: tuple[int, int, int]
                  ) -> tuple[np.ndarray, np.ndarray, float]:
    """Fill empty surface voxels from their filled 26-neighbours (mean), front by front; what
    no front reaches takes the nearest filled surface voxel."""
    from scipy.spatial import cKDTree

    n = len(idx)
    if ok.all() or not ok.any():
        return vec, ok, 0.0
    ps, offs = _padded_flat(shape)
    lookup = np.full(int(np.prod(ps)), -1, np.int64)  # padded flat -> surface voxel number
    flat = _pad_index(idx, ps)
    lookup[flat] = np.arange(n)
    nbr = lookup[flat[:, None] + offs[None, :]]  # (n, 26)
    start_ok = ok.sum()
    while True:
        empty = np.flatnonzero(~ok)
        nb = nbr[empty]
        valid = nb >= 0
        filled = np.zeros_like(valid)
        filled[valid] = ok[nb[valid]]
        has = filled.any(axis=1)
        if not has.any():
            break
        e, nb, filled = empty[has], nb[has], filled[has]
        s = np.where(filled[..., None], vec[np.where(filled, nb, 0)], 0.0).sum(axis=1)
        v, good = _normalise(s)
        vec[e[good]] = v[good]
        ok[e[good]] = True
        if not good.any():
            break
    by_neighbours = (ok.sum() - start_ok) / n
    if not ok.all():
        src = np.flatnonzero(ok)
        _, near = cKDTree(idx[src]).query(idx[~ok])
        vec[~ok] = vec[src[near]]
        ok[:] = True
    return vec, ok, float(by_neighbours)


@node("flow.propagate_inward", version=2)
def propagate_inward(field: FlowField, *, ctx: Context) -> FlowField:
    """Fill every hair voxel with a flow, going inward from the surface one voxel shell at a time.

    Parameters
    ----------
    field : FlowField
        A flow defined on (some of) the hair voxels, e.g. the surface voxels (flow.surface_voxels).

    Returns
    -------
    FlowField
        A flow on every hair voxel of the grid.

    Notes
    -----
    Paper §4.3: each voxel of the next shell inward (the empty hair voxels face-adjacent to
    the last filled shell) copies the vector of the voxel one step along its outward normal N
    (N rounded to a 26-neighbour), the nearest outer voxel in the direction of the normal,
    when an outer shell filled it; otherwise that of the filled 26-neighbour most nearly
    along N.
    Hair voxels no shell reaches (pockets cut off from every filled voxel) take the vector of
    the nearest filled voxel, so that at the end every hair voxel has w. Coverage is logged.

    Examples
    --------
    >>> full = propagate_inward(surface_voxels(samples, grid))  # doctest: +SKIP
    """
    from scipy import ndimage

    grid = field.grid
    hair = (grid.labels & VOXEL_HAIR) != 0
    defined = np.asarray(field.defined, bool) & hair
    if not defined.any():
        raise NodeError("the flow field has no defined hair voxel to propagate from", input="field")
    # masks padded by one voxel, so neighbour lookups need no bounds checks; the (large)
    # vector and normal arrays stay unpadded, indexed through _unpad
    ps, offs = _padded_flat(grid.shape)
    hair_p = np.pad(hair, 1).reshape(-1)
    def_p = np.pad(defined, 1).reshape(-1)
    vec = np.array(field.vectors, np.float32).reshape(-1, 3)  # a copy: filled in place
    nrm = np.asarray(grid.normals, np.float32).reshape(-1, 3)
    front = np.flatnonzero(def_p)
    total_hair = int(hair.sum())
    six = np.array([ps[1] * ps[2], -ps[1] * ps[2], ps[2], -ps[2], 1, -1])
    stride = np.array([ps[1] * ps[2], ps[2], 1])
    unit = _UNIT.T.astype(np.float32)
    mark = np.full(len(def_p), -1, np.int32)  # dedupes candidates without sorting
    shells = 0
    while len(front):
        # the next shell inward: empty hair voxels face-adjacent to the last one
        near = (front[:, None] + six[None, :]).reshape(-1)
        near = near[hair_p[near] & ~def_p[near]]
        if len(near) == 0:
            break
        mark[near] = np.arange(len(near))
        cand = near[mark[near] == np.arange(len(near))]
        cand_u = _unpad(cand, ps, grid.shape)
        n = nrm[cand_u]
        # the voxel one step along the outward normal, when an outer shell filled it
        src = cand + np.rint(n).astype(np.int64) @ stride
        ok = def_p[src] & (src != cand)
        rest = np.flatnonzero(~ok)
        if len(rest):  # else the filled 26-neighbour most nearly along N
            nb = cand[rest, None] + offs[None, :]
            score = np.where(def_p[nb], n[rest] @ unit, -np.inf)
            src[rest] = nb[np.arange(len(rest)), np.argmax(score, axis=1)]
        vec[cand_u] = vec[_unpad(src, ps, grid.shape)]
        def_p[cand] = True  # all at once: a shell copies only from the shells outside it
        front = cand
        shells += 1
        ctx.progress(shells, None, f"shell {shells} inward")
    defined = def_p.reshape(ps)[1:-1, 1:-1, 1:-1] & hair
    vectors = vec.reshape(grid.shape + (3,))
    reached = defined.sum()
    if reached < total_hair:
        _, near = ndimage.distance_transform_edt(~defined, return_indices=True)
        missing = hair & ~defined
        src = tuple(near[a][missing] for a in range(3))
        vectors[missing] = vectors[src]
        defined = defined | missing
    vectors[~hair] = 0.0
    ctx.log.info("inward propagation: %d shells; %d hair voxels, %.2f%% reached by shells, %.2f%% by nearest",
                 shells, total_hair, 100 * reached / max(total_hair, 1), 100 * (1 - reached / max(total_hair, 1)))
    return FlowField(grid=grid, vectors=vectors, defined=hair.copy())
