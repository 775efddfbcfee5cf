"""Host side of ``match.cl``: the exact matcher on a uniform grid, for millions of points."""

from __future__ import annotations

import functools
import pathlib

import numpy as np

__all__ = ["match_opencl"]

_SOURCE = pathlib.Path(__file__).with_name("match.cl")
_MAX_CELLS = 1 << 26


def match_opencl(query, ref, thresholds, *, want_strand: bool) -> dict:
    import pyopencl as cl

    from .._opencl import buffer, build_program, get_queue

    T, M = len(thresholds), len(query)
    d_max = max(d for d, _ in thresholds)
    qpos = np.ascontiguousarray(query.positions, np.float32)
    qdir = np.ascontiguousarray(query.directions, np.float32)
    rpos = np.asarray(ref.positions, np.float32)
    # cells of the largest distance: each point scans at most 3^3 cells (empty ones cost a
    # lookup each, so larger cells win where the reference is sparse, and cost little where dense)
    lo = np.minimum(qpos.min(axis=0), rpos.min(axis=0)).astype(np.float64) - d_max
    hi = np.maximum(qpos.max(axis=0), rpos.max(axis=0)).astype(np.float64) + d_max
    cell = float(d_max)
    while np.prod(np.ceil((hi - lo) / cell) + 1) > _MAX_CELLS:
        cell *= 1.5
    reach = int(np.ceil(d_max / cell))
    dims = (np.ceil((hi - lo) / cell).astype(np.int64) + 1)
    ijk = ((rpos - lo.astype(np.float32)) * np.float32(1.0 / cell)).astype(np.int32)  # >= 0: floor
    cell_id = ijk[:, 0] + np.int32(dims[0]) * (ijk[:, 1] + np.int32(dims[1]) * ijk[:, 2])
    order = np.argsort(cell_id, kind="stable")
    start = np.zeros(int(np.prod(dims)) + 1, np.int32)
    np.cumsum(np.bincount(cell_id, minlength=int(np.prod(dims))), out=start[1:])
    rpos_s = np.ascontiguousarray(rpos[order])
    rdir_s = np.ascontiguousarray(np.asarray(ref.directions, np.float32)[order])
    rstrand_s = np.ascontiguousarray(ref.strand[order], np.int32)
    dist2 = np.array([d * d for d, _ in thresholds], np.float32)
    cos_t = (np.cos(np.radians([a for _, a in thresholds])) - 1e-6).astype(np.float32)

    queue = get_queue()
    ctx = queue.context
    r = np.arange(-reach, reach + 1)
    offsets = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    # a cell can hold a point within d_max only if its nearest corner-to-cell gap allows it
    gap = np.maximum(np.abs(offsets) - 1, 0) * cell
    gap2 = np.einsum("oc,oc->o", gap, gap)
    keep = gap2 <= d_max * d_max
    offsets, gap2 = offsets[keep], gap2[keep]
    # nearest cells first: by least possible distance, then by offset length
    order_o = np.lexsort((np.einsum("oc,oc->o", offsets, offsets), gap2))
    offsets = np.ascontiguousarray(offsets[order_o], np.int32)
    gap2 = np.ascontiguousarray(gap2[order_o], np.float32)
    all_found = (1 << (2 * T)) - 1
    options = (f"-DNT={T}", f"-DN_OFFSETS={len(offsets)}", f"-DD_MAX2={float(np.float32(d_max * d_max))!r}f",
               f"-DALL_FOUND={all_found}u")
    prog = build_program(_SOURCE.read_text(), options)
    mf = cl.mem_flags

    buf = functools.partial(buffer, queue)

    bits = np.empty(M, np.uint32)
    strand = np.empty((T, 2, M), np.int32) if want_strand else np.empty(1, np.int32)
    near_d2 = np.empty(M, np.float32)
    near_cos = np.empty(M, np.float32)
    b_bits = cl.Buffer(ctx, mf.WRITE_ONLY, bits.nbytes)
    b_strand = cl.Buffer(ctx, mf.WRITE_ONLY, strand.nbytes)
    b_d2 = cl.Buffer(ctx, mf.WRITE_ONLY, near_d2.nbytes)
    b_cos = cl.Buffer(ctx, mf.WRITE_ONLY, near_cos.nbytes)
    kernel = cl.Kernel(prog, "match_points")
    kernel(queue, (M,), None, buf(qpos), buf(qdir), buf(rpos_s), buf(rdir_s), buf(rstrand_s), buf(start),
           buf(dist2), buf(cos_t), buf(offsets), buf(gap2), np.float32(lo[0]), np.float32(lo[1]), np.float32(lo[2]), np.float32(cell),
           np.int32(dims[0]), np.int32(dims[1]), np.int32(dims[2]), np.int32(M),
           b_bits, b_strand, b_d2, b_cos, np.int32(want_strand))
    cl.enqueue_copy(queue, bits, b_bits)
    cl.enqueue_copy(queue, near_d2, b_d2)
    cl.enqueue_copy(queue, near_cos, b_cos)
    if want_strand:
        cl.enqueue_copy(queue, strand, b_strand)
    queue.finish()
    shifts = (2 * np.arange(T)[:, None] + np.arange(2)[None, :]).astype(np.uint32)  # (T, 2)
    matched = ((bits[None, None, :] >> shifts[:, :, None]) & 1).astype(bool)
    return dict(matched=matched, strand=strand if want_strand else None,
                nearest_distance=np.sqrt(near_d2.astype(np.float64)), nearest_cos=near_cos.astype(np.float64))
