"""The interior flow as a smooth blend of the surface flow: a Laplace solve over the hair region
(beyond the paper, which copies the outer voxel along the normal, §4.3)."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_SCALP, FlowField, VoxelGrid

__all__ = ["diffuse_inward", "laplace_fill"]


def _coarsen(hair: np.ndarray, fixed: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid of 2 x 2 x 2 blocks: hair where any voxel is, fixed where any is, with the mean
    of the block's fixed values."""
    pad = [(0, s % 2) for s in hair.shape]
    h, f = np.pad(hair, pad), np.pad(fixed, pad)
    v = np.pad(np.where(fixed[..., None], values, 0.0), pad + [(0, 0)])
    X, Y, Z = (s // 2 for s in h.shape)
    blocks = lambda a: a.reshape(X, 2, Y, 2, Z, 2, *a.shape[3:])  # noqa: E731
    count = blocks(f).sum(axis=(1, 3, 5))
    total = blocks(v).sum(axis=(1, 3, 5))
    return blocks(h).any(axis=(1, 3, 5)), count > 0, total / np.maximum(count, 1)[..., None]


def laplace_fill(hair: np.ndarray, fixed: np.ndarray, values: np.ndarray, *, tolerance: float = 1e-4,
                 max_iterations: int = 500, levels: int = 1) -> tuple[np.ndarray, int, bool]:
    """Harmonic interpolation of ``values`` (X, Y, Z, C) from the ``fixed`` voxels into the
    rest of ``hair`` (both (X, Y, Z) bool): the discrete Laplace equation on the 6-connected
    hair voxels, Dirichlet at ``fixed``, no flux across the region's other boundary (Neumann).

    Solved per channel by conjugate gradients (``scipy.sparse.linalg.cg``, Jacobi
    preconditioner). The start is the solution on a grid of 2 x 2 x 2 blocks when ``levels``
    > 1 (solved the same way, recursively: the slow, smooth part of the solution is cheap
    there), else the nearest fixed voxel's value. Free voxels whose connected part holds no
    fixed voxel take the nearest fixed voxel's value. Returns the filled values (a copy;
    outside ``hair`` unchanged), the largest iteration count on the finest grid and whether
    every channel reached ``tolerance`` (relative residual).
    """
    from scipy import ndimage, sparse
    from scipy.sparse.linalg import LinearOperator, cg

    hair = np.asarray(hair, bool)
    fixed = np.asarray(fixed, bool) & hair
    out = np.array(values, np.float64)
    if not fixed.any():
        raise ValueError("no fixed voxel to interpolate from")
    free = hair & ~fixed
    if not free.any():
        return out, 0, True
    parts, _ = ndimage.label(hair)
    anchored = np.zeros(parts.max() + 1, bool)
    anchored[np.unique(parts[fixed])] = True
    solve = free & anchored[parts]
    if (free & ~solve).any():  # cut off from every fixed voxel: the nearest one's value
        _, near = ndimage.distance_transform_edt(~fixed, return_indices=True)
        lost = free & ~solve
        out[lost] = out[tuple(near[a][lost] for a in range(3))]
        del near
    n = int(solve.sum())
    if n == 0:
        return out, 0, True
    idx = np.argwhere(solve)
    if levels > 1 and min(hair.shape) >= 8:
        coarse, _, _ = laplace_fill(*_coarsen(hair, fixed, out), tolerance=tolerance,
                                    max_iterations=max_iterations, levels=levels - 1)
        x0 = coarse[tuple((idx // 2).T)]
    else:
        _, near = ndimage.distance_transform_edt(~fixed, return_indices=True)
        x0 = out[tuple(near[a][solve] for a in range(3))]
        del near
    number = np.full(hair.shape, -1, np.int64)
    number[solve] = np.arange(n)
    rows, cols, fixed_rows, fixed_src = [], [], [], []
    degree = np.zeros(n)
    shape = np.array(hair.shape)
    for axis in range(3):
        for step in (-1, 1):
            nb = idx.copy()
            nb[:, axis] += step
            inside = (nb[:, axis] >= 0) & (nb[:, axis] < shape[axis])
            me, nb = np.flatnonzero(inside), nb[inside]
            t = tuple(nb.T)
            in_hair = hair[t]
            me, t = me[in_hair], tuple(a[in_hair] for a in t)
            degree += np.bincount(me, minlength=n)
            other = number[t]
            unknown = other >= 0
            rows.append(me[unknown])
            cols.append(other[unknown])
            fixed_rows.append(me[~unknown])
            fixed_src.append(np.ravel_multi_index(tuple(a[~unknown] for a in t), hair.shape))
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    fixed_rows, fixed_src = np.concatenate(fixed_rows), np.concatenate(fixed_src)
    flat = out.reshape(-1, out.shape[-1])
    a = sparse.csr_matrix((np.full(len(rows), -1.0), (rows, cols)), shape=(n, n)) + sparse.diags(degree)
    inv_deg = 1.0 / degree
    pre = LinearOperator((n, n), matvec=lambda x: inv_deg * x, dtype=np.float64)
    worst, converged = 0, True
    for c in range(out.shape[-1]):
        rhs = np.bincount(fixed_rows, flat[fixed_src, c], n)
        count = [0]

        def tick(_x, count=count):
            count[0] += 1

        x, info = cg(a, rhs, x0=x0[:, c], rtol=tolerance, maxiter=max_iterations, M=pre, callback=tick)
        x0[:, c] = x
        worst = max(worst, count[0])
        converged &= info == 0
    out[solve] = x0
    return out, worst, bool(converged)


@node("flow.diffuse_inward", version=1)
def diffuse_inward(field: FlowField, *,
                   tolerance: Annotated[float, Range(0.0, 1.0, exclusive_min=True)] = 1e-3,
                   max_iterations: Annotated[int, Range(1, None)] = 500,
                   levels: Annotated[int, Range(1, 6)] = 3,
                   scalp: Literal["free", "tangent"] = "free",
                   ctx: Context) -> FlowField:
    """Fill every hair voxel with a Laplace blend of the given (surface) flow.

    The solution of the Laplace equation with the defined voxels as boundary values.

    Parameters
    ----------
    field : FlowField
        A flow defined on some hair voxels (e.g. the surface voxels, flow.surface_voxels or
        flow.surface_tensor); these keep their vectors.
    tolerance : float
        Relative residual at which conjugate gradients stop.
    max_iterations : int
        Most conjugate-gradient iterations per vector component.
    levels : int
        Grids solved, coarsest first (each of 2 x 2 x 2 blocks of the next), each starting
        the next: 1 solves on the voxels alone (slow on large grids).
    scalp : {"free", "tangent"}
        ``free``: no condition at the head (no flux across it); ``tangent``: the voxels next
        to the scalp (``VOXEL_SCALP``) lose the component along their normal, so the flow
        there runs along the head, the way hair grows out of it.

    Returns
    -------
    FlowField
        A unit flow on every hair voxel.

    Notes
    -----
    Beyond the paper (§4.3 copies the outer voxel along the normal, shell by shell, which
    carries every surface detail straight down and leaves seams where the normals part).
    Each vector component is the harmonic function on the 6-connected hair voxels that
    takes the defined voxels' values, with no flux across the rest of the region's boundary
    (the head, open ends); the result is normalised. Where the blended vector vanishes (flows
    that cancel) or a part of the region holds no defined voxel, the nearest defined voxel's
    vector is used. The solve is ``scipy.sparse.linalg.cg`` with a Jacobi preconditioner,
    started from the solution on coarser grids (``levels``; see :func:`laplace_fill`).

    Examples
    --------
    >>> full = diffuse_inward(surface_tensor(samples, grid))  # doctest: +SKIP
    """
    grid: VoxelGrid = field.grid
    hair = (grid.labels & VOXEL_HAIR) != 0
    vectors = np.asarray(field.vectors, np.float64)
    if vectors.shape != grid.shape + (3,):
        raise NodeError(f"flow vectors have shape {vectors.shape}, the grid {grid.shape} (+ 3)", input="field")
    # boundary values: the defined hair voxels with a vector (a zero vector says nothing)
    defined = np.asarray(field.defined, bool) & hair & (np.linalg.norm(vectors, axis=-1) > 1e-6)
    if not defined.any():
        raise NodeError("the flow field has no defined hair voxel to diffuse from", input="field")
    ctx.progress(0, 2, "Laplace solve")
    filled, iterations, converged = laplace_fill(hair, defined, vectors, tolerance=tolerance,
                                                 max_iterations=max_iterations, levels=levels)
    if scalp == "tangent":
        at_scalp = hair & ~defined & ((grid.labels & VOXEL_SCALP) != 0)
        nrm = np.asarray(grid.normals, np.float64)[at_scalp]
        v = filled[at_scalp]
        filled[at_scalp] = v - np.einsum("ij,ij->i", v, nrm)[:, None] * nrm
    norm = np.linalg.norm(filled, axis=-1)
    weak = hair & (norm < 1e-6)
    if weak.any():  # cancelled: the nearest defined vector
        from scipy import ndimage

        _, near = ndimage.distance_transform_edt(~defined, return_indices=True)
        filled[weak] = vectors[tuple(near[a][weak] for a in range(3))]
        norm = np.linalg.norm(filled, axis=-1)
    out = np.zeros(grid.shape + (3,), np.float32)
    out[hair] = (filled[hair] / np.maximum(norm[hair], 1e-12)[:, None]).astype(np.float32)
    ctx.progress(2, 2, "Laplace solve")
    ctx.log.info("Laplace interior: %d hair voxels, %d defined; CG %d iterations%s; %d voxels took the nearest",
                 int(hair.sum()), int(defined.sum()), iterations, "" if converged else " (not converged)",
                 int(weak.sum()))
    return FlowField(grid=grid, vectors=out, defined=hair.copy())
