"""Surface flow beyond eq 6: a confidence-weighted orientation tensor with a radius that adapts
to the local sample density (after the structure tensors of dense hair capture)."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import FlowField, FlowSamples, VoxelGrid

from ._voxels import _fill_surface, _normalise, _surface_mask

__all__ = ["surface_tensor", "bin_sample_tensors", "principal_directions"]


def bin_sample_tensors(samples: FlowSamples, grid: VoxelGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Merge samples per voxel of ``grid``: weighted mean position (B, 3), summed weighted
    direction (B, 3), summed weighted outer products d d^T (B, 6: xx yy zz xy xz yz) and
    summed weight (B,). Samples with a non-finite value or a weight <= 0 are dropped."""
    pos = np.asarray(samples.positions, np.float64).reshape(-1, 3)
    d = np.asarray(samples.directions, np.float64).reshape(-1, 3)
    w = np.asarray(samples.weights, np.float64).reshape(-1)
    if not (len(pos) == len(d) == len(w)):
        raise NodeError(f"samples have {len(pos)} positions, {len(d)} directions and {len(w)} weights",
                        input="samples")
    ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(d), axis=1) & np.isfinite(w) & (w > 0)
    pos, d, w = pos[ok], d[ok], w[ok]
    if len(pos) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 6)), np.zeros(0)
    d, _ = _normalise(d)
    _, inv = np.unique(grid.index_of(pos), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    m = int(inv.max()) + 1
    wsum = np.bincount(inv, w, m)
    psum = np.stack([np.bincount(inv, w * pos[:, c], m) for c in range(3)], axis=1)
    dsum = np.stack([np.bincount(inv, w * d[:, c], m) for c in range(3)], axis=1)
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    tsum = np.stack([np.bincount(inv, w * d[:, a] * d[:, b], m) for a, b in pairs], axis=1)
    return psum / wsum[:, None], dsum, tsum, wsum


def principal_directions(tensors: np.ndarray, signed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit principal axes (N, 3) of packed symmetric tensors (N, 6: xx yy zz xy xz yz), each
    signed to agree with ``signed`` (N, 3), and their coherence (N,): (l1 - l2) / (l1 + l2) of
    the two largest eigenvalues (1: all directions on one axis, 0: no preferred axis)."""
    t = np.asarray(tensors, np.float64)
    m = np.empty((len(t), 3, 3))
    m[:, 0, 0], m[:, 1, 1], m[:, 2, 2] = t[:, 0], t[:, 1], t[:, 2]
    m[:, 0, 1] = m[:, 1, 0] = t[:, 3]
    m[:, 0, 2] = m[:, 2, 0] = t[:, 4]
    m[:, 1, 2] = m[:, 2, 1] = t[:, 5]
    vals, vecs = np.linalg.eigh(m)  # ascending
    axis = vecs[:, :, 2]
    flip = np.einsum("ij,ij->i", axis, signed) < 0
    axis[flip] *= -1
    l1, l2 = vals[:, 2], vals[:, 1]
    coherence = np.where(l1 + l2 > 1e-12, (l1 - l2) / np.maximum(l1 + l2, 1e-12), 0.0)
    return axis, coherence


@node("flow.surface_tensor", version=1)
def surface_tensor(samples: FlowSamples, grid: VoxelGrid, *,
                   radius: Annotated[float, Range(0.0, None, exclusive_min=True)] = 3.0,
                   max_radius: Annotated[float, Range(0.0, None, exclusive_min=True)] = 10.0,
                   min_weight: Annotated[float, Range(0.0, None)] = 3.0,
                   estimate: Literal["tensor", "mean"] = "tensor",
                   sign_radius: Annotated[float, Range(0.0, None)] = 0.0,
                   ctx: Context) -> FlowField:
    """The flow of each shell-surface voxel: a confidence-weighted orientation tensor of the samples.

    A Gaussian kernel over a radius that grows only where samples are few (in place of eq 6).

    Parameters
    ----------
    samples : FlowSamples
        3D flow observations on the shell (flow.lift_to_shell); their weights are the
        confidence of each observation (e.g. Gabor confidence x viewing angle).
    grid : VoxelGrid
        The hair region; its ``VOXEL_SURFACE`` voxels get a flow.
    radius : float
        The smallest radius tried, mm: well below the scale of the hair's detail (a wave of
        30 mm wavelength needs a few mm).
    max_radius : float
        The largest radius tried, mm (eq 6's r = 10 mm by default).
    min_weight : float
        The support a voxel needs: the radius is the first of ``radius`` x 1.5^k (up to
        ``max_radius``) whose kernel-weighted sample weight reaches this.
    estimate : {"tensor", "mean"}
        ``tensor``: the principal axis of sum g w d d^T, signed by the weighted mean
        direction (orientation outliers and sign flips of single samples do not pull the
        axis); ``mean``: the weighted mean sum g w d (eq 6 with a Gaussian kernel).

    Returns
    -------
    FlowField
        Unit vectors on the surface voxels (``defined`` there), nothing inside yet.

    Notes
    -----
    Beyond the paper. Eq 6 averages every sample within r = 10 mm with equal kernel weight,
    which smooths away detail of that scale (the waves of wavy hair). Here each sample of
    weight w at distance s gets g = exp(-s^2 / (2 (r/2)^2)) within r. The radius adapts to
    the sample density: it starts at ``radius`` and grows by 1.5x only for the voxels whose
    support sum g w is below ``min_weight``; voxels that reach ``max_radius`` without it take
    what is there. The tensor's principal axis (``numpy.linalg.eigh``) is signed to agree
    with the weighted mean direction. Samples are merged per voxel first (as in eq 6).
    Surface voxels with no sample take their neighbours' flow as in ``flow.surface_voxels``.
    The chosen radii and the mean coherence are logged.

    Examples
    --------
    >>> field = surface_tensor(samples, grid, radius=3.0)  # doctest: +SKIP
    """
    from scipy.spatial import cKDTree

    if max_radius < radius:
        raise NodeError(f"max_radius {max_radius} is below radius {radius}", input="max_radius")
    surface = _surface_mask(grid)
    idx = np.argwhere(surface)
    centres = grid.centers(idx)
    bpos, bdir, bten, bw = bin_sample_tensors(samples, grid)
    if len(bpos) == 0:
        raise NodeError("no usable flow samples (all weights zero or positions undefined)", input="samples")
    tree = cKDTree(bpos)
    n = len(idx)
    signed = np.zeros((n, 3))
    tensor = np.zeros((n, 6))
    support = np.zeros(n)
    used_radius = np.full(n, np.nan)
    todo = np.arange(n)
    r = float(radius)
    chunk = 4096
    while len(todo):
        last = r >= max_radius
        sigma2 = 2.0 * (0.5 * r) ** 2
        s_acc = np.zeros((len(todo), 3))
        t_acc = np.zeros((len(todo), 6))
        w_acc = np.zeros(len(todo))
        for start in range(0, len(todo), chunk):
            sub = cKDTree(centres[todo[start:start + chunk]])
            pairs = sub.sparse_distance_matrix(tree, r, output_type="ndarray")
            if len(pairs) == 0:
                continue
            g = np.exp(-pairs["v"] ** 2 / sigma2)
            i, j, m = pairs["i"], pairs["j"], len(sub.data)
            sl = slice(start, start + m)
            w_acc[sl] = np.bincount(i, g * bw[j], m)
            for c in range(3):
                s_acc[sl, c] = np.bincount(i, g * bdir[j, c], m)
            for c in range(6):
                t_acc[sl, c] = np.bincount(i, g * bten[j, c], m)
        done = (w_acc >= min_weight) | last
        sel = todo[done]
        signed[sel], tensor[sel], support[sel], used_radius[sel] = s_acc[done], t_acc[done], w_acc[done], r
        todo = todo[~done]
        ctx.progress(n - len(todo), n, f"surface voxels (radius {r:.3g} mm)")
        r = min(r * 1.5, float(max_radius))
    if estimate == "tensor":
        if sign_radius > 0:  # the sense from eq 6's wide ball, the axis from the fine kernel
            signed = np.zeros((n, 3))
            for start in range(0, n, chunk):
                sub = cKDTree(centres[start:start + chunk])
                pairs = sub.sparse_distance_matrix(tree, float(sign_radius), output_type="ndarray")
                if len(pairs):
                    for c in range(3):
                        signed[start:start + chunk, c] = np.bincount(pairs["i"], bdir[pairs["j"], c], len(sub.data))
        vec, coherence = principal_directions(tensor, signed)
        ok = support > 0
        vec[~ok] = 0.0
    else:
        vec, ok = _normalise(signed)
        coherence = np.zeros(n)
    observed = ok.mean()
    vec, ok, by_neighbours = _fill_surface(idx, vec, ok, grid.shape)
    radii, counts = np.unique(used_radius, return_counts=True)
    ctx.log.info("surface voxels: %d; observed %.1f%%, filled from neighbours %.1f%%; radius (mm: share) %s; "
                 "mean coherence %.2f", n, 100 * observed, 100 * by_neighbours,
                 ", ".join(f"{a:.3g}: {c / n:.0%}" for a, c in zip(radii, counts)),
                 float(coherence[support > 0].mean()) if (support > 0).any() else 0.0)
    vectors = np.zeros(grid.shape + (3,), np.float32)
    defined = np.zeros(grid.shape, bool)
    vectors[idx[:, 0], idx[:, 1], idx[:, 2]] = vec
    defined[idx[:, 0], idx[:, 1], idx[:, 2]] = ok
    return FlowField(grid=grid, vectors=vectors, defined=defined)
