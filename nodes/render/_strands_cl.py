"""Launches the kernels of ``strands.cl`` (imported only when the OpenCL backend runs)."""

from __future__ import annotations

import functools

import pathlib

import numpy as np

from hairgraph.nodes import _opencl

from . import _strands as S

_LIGHT_CAM = np.dtype([("R", "<f4", 9), ("t", "<f4", 3), ("f", "<f4"), ("c", "<f4"), ("cell", "<f4"), ("size", "<i4"),
                       ("offset", "<i4")])
_SHADE = np.dtype([("R", "<f4", 9), ("t", "<f4", 3), ("fx", "<f4"), ("fy", "<f4"), ("skew", "<f4"),
                   ("cx", "<f4"), ("cy", "<f4"), ("dist", "<f4", 5), ("eye", "<f4", 3),
                   ("head_centre", "<f4", 3), ("light_dir", "<f4", 3 * S.MAX_LIGHTS),
                   ("light_intensity", "<f4", S.MAX_LIGHTS), ("n_lights", "<i4"), ("has_dist", "<i4"),
                   ("ambient", "<f4"), ("ks1", "<f4"), ("ks2", "<f4"),
                   ("e1", "<f4"), ("e2", "<f4"), ("s1", "<f4"), ("s2", "<f4"), ("density", "<f4"),
                   ("root_width", "<f4"), ("tip_width", "<f4"), ("f_mean", "<f4"), ("head_bias", "<f4")])


_LANES = 8  # vertices per work-item of shade_vertices (LANES in strands.cl)


def _program(n_lights: int):
    src = pathlib.Path(__file__).with_name("strands.cl").read_text()
    return _opencl.build_program(src, (f"-DN_LIGHTS={int(n_lights)}", f"-DDEEP_LAYERS={S.DEEP_LAYERS}",
                                       f"-DDEEP_STEP={S.DEEP_STEP!r}f", f"-DDEEP_SCALE={S.DEEP_SCALE!r}f"))


def _light_cams(sc: S._Scene) -> np.ndarray:
    rec = np.zeros(len(sc.light_cams), _LIGHT_CAM)
    for k, (cam, off) in enumerate(zip(sc.light_cams, sc.map_offsets)):
        rec[k]["R"] = cam.R.ravel()
        rec[k]["t"] = cam.t
        rec[k]["f"] = cam.K[0, 0]
        rec[k]["c"] = cam.K[0, 2]
        rec[k]["cell"] = sc.cell
        rec[k]["size"] = cam.width
        rec[k]["offset"] = off
    return rec


def _shade_params(sc: S._Scene) -> np.ndarray:
    sp = sc.shade
    rec = np.zeros(1, _SHADE)
    r = rec[0]
    for name in _SHADE.names:
        if name == "light_dir":
            d = np.zeros(3 * S.MAX_LIGHTS)
            d[:3 * sp["n_lights"]] = np.asarray(sp["light_dir"]).ravel()
            r[name] = d
        elif name == "light_intensity":
            d = np.zeros(S.MAX_LIGHTS)
            d[:sp["n_lights"]] = sp["light_intensity"]
            r[name] = d
        else:
            r[name] = np.asarray(sp[name]).ravel() if np.ndim(sp[name]) else sp[name]
    return rec


def _visits(sc: S._Scene) -> tuple[np.ndarray, np.ndarray]:
    """The visiting order of the vertices (``_strands.visit_order``) and its even vertices
    (the ones the light-map splats use)."""
    visit = sc.visit if sc.visit is not None else np.arange(len(sc.P), dtype=np.int32)
    return visit, np.ascontiguousarray(visit[visit % 2 == 0])


def _albedo_args(sc: S._Scene, ro) -> tuple:
    """``shade_vertices``' per-vertex albedo buffer and flag (a one-element buffer and 0 where
    the strands carry colour per strand)."""
    if sc.vertex_albedo is None:
        return ro(np.zeros(4, np.float32)), np.int32(0)
    return ro(np.ascontiguousarray(sc.vertex_albedo, np.float32)), np.int32(1)


def _input_buffer(queue, array):
    """A read-only device buffer of ``array``: on a CPU device (PoCL) over the array's own
    memory (no copy: the groom's points and the light maps are tens of MB a view), else a
    copy. The buffer keeps the array alive; kernels only read it."""
    array = np.ascontiguousarray(array)
    if array.nbytes == 0:
        return _opencl.buffer(queue, array)
    return _opencl.shared_buffer(queue, array)


def render_opencl(sc: S._Scene, head_depth: np.ndarray, timings: dict | None = None, *, direction: bool = False
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """All four stages on the OpenCL device. Returns (H * W, 4) float32 (r, g, b, T), the
    deep opacity maps (first hits, cumulative coverage) for shading the head on the host,
    and, where ``direction``, the direction pass (H * W, 4) (the same sorted segments
    composited once more with the ``direction_colors`` kernel's colours; else None).
    ``timings``, when given, receives the wall time of each stage (s), waiting for the
    device after each."""
    import time

    import pyopencl as cl

    clock = [time.perf_counter()]

    def stage(name):
        if timings is not None:
            queue.finish()
            now = time.perf_counter()
            timings[name] = timings.get(name, 0.0) + now - clock[0]
            clock[0] = now

    queue = _opencl.get_queue()
    ctx = queue.context
    prog = _program(len(sc.light_cams))
    mf = cl.mem_flags

    ro = functools.partial(_input_buffer, queue)
    rw = functools.partial(_opencl.buffer, queue, writable=True)

    V = len(sc.P)
    W, H = sc.width, sc.height
    if V == 0:
        out = np.zeros((W * H, 4), np.float32)
        out[:, 3] = 1.0
        return (out, np.full(sc.map_offsets[-1], np.inf, np.float32),
                np.zeros(sc.map_offsets[-1] * (S.DEEP_LAYERS + 1), np.float32), out.copy() if direction else None)
    n_v = np.int32(V)
    gsize = (max(V, 1),)
    P = ro(sc.P.ravel())
    lights = ro(_light_cams(sc))
    n_lights = np.int32(len(sc.light_cams))

    # 1. deep opacity maps
    visit, visit_even = _visits(sc)
    visit_buf, even_buf = ro(visit), ro(visit_even)
    n_even = np.int32(len(visit_even))
    half = (len(visit_even),)
    strand_of, offsets_buf = ro(sc.strand_of), ro(sc.offsets)
    has_widths = sc.widths is not None
    widths_buf = ro(sc.widths if has_widths else np.zeros(1, np.float32))
    params_buf = ro(_shade_params(sc))
    first = np.full(sc.map_offsets[-1], np.inf, np.float32)
    first_buf = rw(first.view(np.int32))
    cl.Kernel(prog, "splat_first")(queue, half, None, P, even_buf, n_even, lights, n_lights, first_buf)
    cl.enqueue_copy(queue, first.view(np.int32), first_buf)
    first = S._dilate_first(sc, first)
    first_buf = ro(first)
    layers = np.zeros(sc.map_offsets[-1] * S.DEEP_LAYERS, np.int32)
    layers_buf = rw(layers)
    cl.Kernel(prog, "splat_opacity")(queue, half, None, P, even_buf, n_even, strand_of, offsets_buf, widths_buf,
                                     np.int32(has_widths), params_buf, lights, n_lights, first_buf, layers_buf)
    cl.enqueue_copy(queue, layers, layers_buf)
    cum = S._deep_cumulative(layers)
    stage("shadow maps")

    # 2. vertices
    geo_buf = cl.Buffer(ctx, mf.READ_WRITE, (V + 1) * 16)
    color_buf = cl.Buffer(ctx, mf.READ_WRITE, (V + 1) * 16)
    cl.enqueue_fill_buffer(queue, geo_buf, np.zeros(4, np.float32), 0, (V + 1) * 16)
    cl.enqueue_fill_buffer(queue, color_buf, np.zeros(4, np.float32), 0, (V + 1) * 16)
    lanes = ((V + _LANES - 1) // _LANES,)
    cl.Kernel(prog, "shade_vertices")(
        queue, lanes, None, P, n_v, visit_buf, strand_of, offsets_buf, ro(sc.strand_info), ro(sc.strand_phase),
        widths_buf, np.int32(has_widths), params_buf, lights, first_buf, ro(cum), ro(sc.head_maps),
        *_albedo_args(sc, ro), geo_buf, color_buf)
    stage("vertices")

    # 3. binning
    tiles_x, tiles_y = -(-W // S.TILE), -(-H // S.TILE)
    ntiles = tiles_x * tiles_y
    counts = np.zeros(ntiles, np.int32)
    counts_buf = rw(counts)
    bin_args = (geo_buf, strand_of, n_v, np.int32(tiles_x), np.int32(tiles_y), np.int32(S.TILE),
                np.float32(S.NEAR))
    cl.Kernel(prog, "bin_count")(queue, gsize, None, *bin_args, counts_buf)
    cl.enqueue_copy(queue, counts, counts_buf)
    tile_start = np.zeros(ntiles + 1, np.int64)
    tile_start[1:] = np.cumsum(counts)
    if tile_start[-1] >= 2**31:
        raise ValueError("render: more than 2^31 segment-tile pairs; split the groom")
    tile_start = tile_start.astype(np.int32)
    keys_buf = cl.Buffer(ctx, mf.READ_WRITE, max(int(tile_start[-1]), 1) * 8)
    cl.Kernel(prog, "bin_fill")(queue, gsize, None, *bin_args, rw(tile_start[:-1]), keys_buf)
    start_buf = ro(tile_start)
    stage("binning")
    cl.Kernel(prog, "sort_tiles")(queue, (ntiles,), (1,), start_buf, keys_buf)
    stage("sorting")

    # 4. compositing
    depth_buf = ro(head_depth.astype(np.float32))
    out = np.empty((W * H, 4), np.float32)
    out_buf = cl.Buffer(ctx, mf.WRITE_ONLY, out.nbytes)
    args = (geo_buf, color_buf, start_buf, keys_buf, depth_buf, out_buf, np.int32(W), np.int32(H), np.int32(tiles_x),
            np.int32(S.TILE), np.float32(sc.opacity), np.float32(S.DEPTH_BIAS), np.float32(S.PROFILE),
            np.float32(S.T_MIN))
    dirs = None
    if direction:
        # the direction pass in the same loop: the same segments, weights and early stop
        dir_buf = cl.Buffer(ctx, mf.READ_WRITE, (V + 1) * 16)
        cl.enqueue_fill_buffer(queue, dir_buf, np.zeros(4, np.float32), 0, (V + 1) * 16)
        cl.Kernel(prog, "direction_colors")(queue, gsize, None, geo_buf, strand_of, offsets_buf, n_v, dir_buf)
        dirs = np.empty((W * H, 4), np.float32)
        dirs_buf = cl.Buffer(ctx, mf.WRITE_ONLY, dirs.nbytes)
        cl.Kernel(prog, "composite_tiles_two")(queue, (ntiles,), (1,), *args, dir_buf, dirs_buf)
        cl.enqueue_copy(queue, dirs, dirs_buf)
    else:
        cl.Kernel(prog, "composite_tiles")(queue, (ntiles,), (1,), *args)
    cl.enqueue_copy(queue, out, out_buf)
    queue.finish()
    stage("compositing")
    return out, first, cum, dirs


def stages_opencl(sc: S._Scene, first: np.ndarray, cum: np.ndarray):
    """The map and vertex stages alone on OpenCL, the vertex stage from the given maps:
    raw first-hit maps, opacity layers (from the given ``first``), geo and color (V + 1, 4).
    For comparing each kernel with its NumPy twin."""
    import pyopencl as cl

    queue = _opencl.get_queue()
    prog = _program(len(sc.light_cams))
    ro = functools.partial(_opencl.buffer, queue)
    rw = functools.partial(_opencl.buffer, queue, writable=True)

    V = len(sc.P)
    geo = np.zeros((V + 1, 4), np.float32)
    color = np.zeros((V + 1, 4), np.float32)
    if V == 0:
        return geo, color
    geo_buf = rw(geo)
    color_buf = rw(color)
    has_widths = sc.widths is not None
    visit, visit_even = _visits(sc)
    cl.Kernel(prog, "shade_vertices")(
        queue, ((V + _LANES - 1) // _LANES,), None, ro(sc.P.ravel()), np.int32(V), ro(visit), ro(sc.strand_of),
        ro(sc.offsets),
        ro(sc.strand_info), ro(sc.strand_phase), ro(sc.widths if has_widths else np.zeros(1, np.float32)),
        np.int32(has_widths), ro(_shade_params(sc)), ro(_light_cams(sc)), ro(first), ro(cum), ro(sc.head_maps),
        *_albedo_args(sc, ro), geo_buf, color_buf)
    cl.enqueue_copy(queue, geo, geo_buf)
    cl.enqueue_copy(queue, color, color_buf)
    raw = np.full(sc.map_offsets[-1], np.inf, np.float32)
    raw_buf = rw(raw.view(np.int32))
    lights = ro(_light_cams(sc))
    n_l = np.int32(len(sc.light_cams))
    half = (len(visit_even),)
    even, n_even = ro(visit_even), np.int32(len(visit_even))
    cl.Kernel(prog, "splat_first")(queue, half, None, ro(sc.P.ravel()), even, n_even, lights, n_l, raw_buf)
    cl.enqueue_copy(queue, raw.view(np.int32), raw_buf)
    layers = np.zeros(sc.map_offsets[-1] * S.DEEP_LAYERS, np.int32)
    layers_buf = rw(layers)
    has = sc.widths is not None
    cl.Kernel(prog, "splat_opacity")(queue, half, None, ro(sc.P.ravel()), even, n_even, ro(sc.strand_of),
                                     ro(sc.offsets), ro(sc.widths if has else np.zeros(1, np.float32)),
                                     np.int32(has), ro(_shade_params(sc)), lights, n_l, ro(first), layers_buf)
    cl.enqueue_copy(queue, layers, layers_buf)
    queue.finish()
    return raw, layers, geo, color
