"""Launches the kernels of ``strands.cl`` (imported only when the OpenCL backend runs)."""

from __future__ import annotations

import functools
import threading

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
_MAP_RECORD = 16  # floats per light-map cell record of shade_vertices (MAP_RECORD in strands.cl)
assert S.DEEP_LAYERS + 3 <= _MAP_RECORD


def map_records(first: np.ndarray, cum: np.ndarray, head_maps: np.ndarray) -> np.ndarray:
    """The light-map cell records ``shade_vertices`` reads (the ``map_records`` kernel writes
    them on the device): per cell the first hit, the head's depth and the DEEP_LAYERS + 1 prefix
    sums, padded to _MAP_RECORD floats (one 64-byte cache line per lookup)."""
    n = len(first)
    rec = np.zeros((n, _MAP_RECORD), np.float32)
    rec[:, 0] = first
    rec[:, 1] = head_maps
    rec[:, 2:S.DEEP_LAYERS + 3] = np.asarray(cum, np.float32).reshape(n, S.DEEP_LAYERS + 1)
    return rec.ravel()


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
    if sc.visit is None:
        visit = np.arange(len(sc.P), dtype=np.int32)
        return visit, np.ascontiguousarray(visit[visit % 2 == 0])
    with _visit_lock:  # the groom's order is shared by its views: its even part made once
        if _visit_memo and _visit_memo[0][0] is sc.visit:
            return sc.visit, _visit_memo[0][1]
    even = np.ascontiguousarray(sc.visit[sc.visit % 2 == 0])
    with _visit_lock:
        _visit_memo[:] = [(sc.visit, even)]
    return sc.visit, even


_visit_lock = threading.Lock()
_visit_memo: list = []  # [(visit order, its even vertices)]: the last groom's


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


def _records(queue, prog, sc, first_buf, P, even_buf, n_even, strand_of, offsets_buf, widths_buf, has_widths,
             params_buf, lights, n_lights, stage=lambda name: None):
    """The light-map cell records (cells, _MAP_RECORD) float32 and their buffer: each cell's
    first hit and head depth, the opacity splats added (as ints) into the record's layers,
    which then become their prefix sums in place (the values of ``map_records`` on separate
    layers: integer sums)."""
    import pyopencl as cl

    n_cells = int(sc.map_offsets[-1])
    records = np.empty((n_cells, _MAP_RECORD), np.float32)
    records_buf = _opencl.shared_buffer(queue, records, writable=True)
    cl.Kernel(prog, "init_records")(queue, (n_cells,), None, first_buf, _input_buffer(queue, sc.head_maps),
                                    np.int32(n_cells), records_buf)
    cl.Kernel(prog, "splat_opacity_records")(queue, (max(int(n_even), 1),), None, P, even_buf, n_even, strand_of,
                                             offsets_buf, widths_buf, np.int32(has_widths), params_buf, lights,
                                             n_lights, records_buf)
    stage("opacity")
    cl.Kernel(prog, "records_cumulative")(queue, (n_cells,), None, np.int32(n_cells), records_buf)
    _opencl.read_back(queue, records_buf, records)
    return records, records_buf


def light_records_opencl(sc: S._Scene, first: np.ndarray, *, in_place: bool = True) -> np.ndarray:
    """The light-map records of ``render_opencl`` from the dilated first hits ``first``:
    splatted into the records (``in_place``) or into separate layers packed afterwards
    (``splat_opacity`` and ``map_records``), for comparing the two."""
    import pyopencl as cl

    queue = _opencl.get_queue()
    prog = _program(len(sc.light_cams))
    ro = functools.partial(_opencl.buffer, queue)
    visit, even = _visits(sc)
    has = sc.widths is not None
    args = (ro(sc.P.ravel()), ro(even), np.int32(len(even)), ro(sc.strand_of), ro(sc.offsets),
            ro(sc.widths if has else np.zeros(1, np.float32)), has, ro(_shade_params(sc)), ro(_light_cams(sc)),
            np.int32(len(sc.light_cams)))
    first_buf = ro(np.ascontiguousarray(first, np.float32))
    if in_place:
        return _records(queue, prog, sc, first_buf, *args)[0].ravel()
    n_cells = int(sc.map_offsets[-1])
    layers = np.zeros(n_cells * S.DEEP_LAYERS, np.int32)
    layers_buf = _opencl.buffer(queue, layers, writable=True)
    if len(even):
        cl.Kernel(prog, "splat_opacity")(queue, (len(even),), None, *args[:6], np.int32(has), *args[7:], first_buf,
                                         layers_buf)
    cl.enqueue_copy(queue, layers, layers_buf)
    queue.finish()
    return records_opencl(layers, first, sc.head_maps)


def render_opencl(sc: S._Scene, head_depth: np.ndarray, timings: dict | None = None, *, direction: bool = False
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """All the stages on the OpenCL device. Returns (H * W, 4) float32 (r, g, b, T), the
    deep opacity maps (first hits; cumulative coverage, (cells, DEEP_LAYERS + 1) float32, a
    view of the light-map records ``shade_vertices`` reads) for shading the head on the host,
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
    stage("first hits")
    first = S._dilate_first(sc, first)
    first_buf = ro(first)
    records, records_buf = _records(queue, prog, sc, first_buf, P, even_buf, n_even, strand_of, offsets_buf,
                                    widths_buf, has_widths, params_buf, lights, n_lights, stage)
    cum = records[:, 2:S.DEEP_LAYERS + 3]  # (cells, DEEP_LAYERS + 1), a view of the records
    stage("shadow maps")

    # 2. projection of every vertex
    geo_buf = cl.Buffer(ctx, mf.READ_WRITE, (V + 1) * 16)
    cl.enqueue_fill_buffer(queue, geo_buf, np.zeros(4, np.float32), 0, (V + 1) * 16)
    cl.Kernel(prog, "project_vertices")(queue, gsize, None, P, n_v, strand_of, offsets_buf, widths_buf,
                                        np.int32(has_widths), params_buf, geo_buf)
    stage("projection")

    # 3. binning (less the tiles where the head hides a segment), the vertices it uses
    tiles_x, tiles_y = -(-W // S.TILE), -(-H // S.TILE)
    ntiles = tiles_x * tiles_y
    far_buf = ro(S._tile_far(head_depth, W, H))
    counts = np.zeros(ntiles, np.int32)
    counts_buf = rw(counts)
    used = np.zeros(V + 1, np.uint8)
    used_buf = _opencl.shared_buffer(queue, used, writable=True)
    bin_args = (geo_buf, strand_of, n_v, np.int32(tiles_x), np.int32(tiles_y), np.int32(S.TILE),
                np.float32(S.NEAR), far_buf)
    cl.Kernel(prog, "bin_count")(queue, gsize, None, *bin_args, counts_buf, used_buf)
    cl.enqueue_copy(queue, counts, counts_buf)
    _opencl.read_back(queue, used_buf, used)
    stage("bin count")
    tile_start = np.zeros(ntiles + 1, np.int64)
    tile_start[1:] = np.cumsum(counts)
    if tile_start[-1] >= 2**31:
        raise ValueError("render: more than 2^31 segment-tile pairs; split the groom")
    tile_start = tile_start.astype(np.int32)
    n_keys = max(int(tile_start[-1]), 1)
    keys_buf = cl.Buffer(ctx, mf.READ_WRITE, n_keys * 8)
    cl.Kernel(prog, "bin_fill")(queue, gsize, None, *bin_args, rw(tile_start[:-1]), keys_buf)
    start_buf = ro(tile_start)
    stage("binning")
    scratch_buf = cl.Buffer(ctx, mf.READ_WRITE, n_keys * 8)
    cl.Kernel(prog, "sort_tiles")(queue, (ntiles,), (1,), start_buf, keys_buf, scratch_buf)
    stage("sorting")

    # 4. shading of the used vertices, in visiting order
    # (not cleared: compositing reads the colours of the binned segments' vertices alone)
    color_buf = cl.Buffer(ctx, mf.READ_WRITE, (V + 1) * 16)
    shade = np.ascontiguousarray(visit[used[visit] != 0])
    stage("shading list")
    if len(shade):
        cl.Kernel(prog, "shade_vertices")(
            queue, ((len(shade) + _LANES - 1) // _LANES,), None, P, n_v, ro(shade), np.int32(len(shade)),
            strand_of, offsets_buf, ro(sc.strand_info), ro(sc.strand_phase), params_buf, lights, records_buf,
            *_albedo_args(sc, ro), color_buf)
    stage("vertices")

    # 5. compositing
    depth_buf = ro(head_depth.astype(np.float32))
    out = np.empty((W * H, 4), np.float32)
    out_buf = cl.Buffer(ctx, mf.WRITE_ONLY, out.nbytes)
    args = (geo_buf, color_buf, start_buf, keys_buf, depth_buf, out_buf, np.int32(W), np.int32(H), np.int32(tiles_x),
            np.int32(S.TILE), np.float32(sc.opacity), np.float32(S.DEPTH_BIAS), np.float32(S.PROFILE),
            np.float32(S.T_MIN))
    dirs = None
    if direction:
        # the direction pass in the same loop: the same segments, weights and early stop
        dir_buf = cl.Buffer(ctx, mf.READ_WRITE, (V + 1) * 16)  # every vertex written (the spare never read)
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


def stages_opencl(sc: S._Scene, first: np.ndarray, cum: np.ndarray, shade: np.ndarray | None = None):
    """The map and vertex stages alone on OpenCL, the vertex stage from the given maps:
    raw first-hit maps, opacity layers (from the given ``first``), geo and color (V + 1, 4)
    (``shade``: the vertices to shade, int32, default all in visiting order; the others'
    colours stay 0). For comparing each kernel with its NumPy twin."""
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
    if shade is None:
        shade = visit
    cl.Kernel(prog, "project_vertices")(
        queue, (V,), None, ro(sc.P.ravel()), np.int32(V), ro(sc.strand_of), ro(sc.offsets),
        ro(sc.widths if has_widths else np.zeros(1, np.float32)), np.int32(has_widths), ro(_shade_params(sc)),
        geo_buf)
    shade = np.ascontiguousarray(shade, np.int32)
    if len(shade):
        cl.Kernel(prog, "shade_vertices")(
            queue, ((len(shade) + _LANES - 1) // _LANES,), None, ro(sc.P.ravel()), np.int32(V), ro(shade),
            np.int32(len(shade)), ro(sc.strand_of), ro(sc.offsets), ro(sc.strand_info), ro(sc.strand_phase),
            ro(_shade_params(sc)), ro(_light_cams(sc)), ro(map_records(first, cum, sc.head_maps)),
            *_albedo_args(sc, ro), color_buf)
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


def records_opencl(layers: np.ndarray, first: np.ndarray, head_maps: np.ndarray) -> np.ndarray:
    """The ``map_records`` kernel (for comparing it with :func:`map_records` of the host's
    ``_deep_cumulative``)."""
    import pyopencl as cl

    queue = _opencl.get_queue()
    prog = _program(1)
    n_cells = len(first)
    rec = np.empty((max(n_cells, 1), _MAP_RECORD), np.float32)
    buf = _opencl.shared_buffer(queue, rec, writable=True)
    if n_cells:
        cl.Kernel(prog, "map_records")(queue, (n_cells,), None, _opencl.buffer(queue, np.ascontiguousarray(
            layers, np.int32)), np.int32(n_cells), _opencl.buffer(queue, np.ascontiguousarray(first, np.float32)),
            _opencl.buffer(queue, np.ascontiguousarray(head_maps, np.float32)), buf)
    _opencl.read_back(queue, buf, rec)
    return rec[:n_cells].ravel()


def sort_opencl(tile_start: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The ``sort_tiles`` kernel on keys grouped by ``tile_start`` (int32, ntiles + 1): each
    tile's keys ascending (for comparing it with a sort on the host)."""
    import pyopencl as cl

    queue = _opencl.get_queue()
    prog = _program(1)
    keys = np.ascontiguousarray(keys, np.uint64).copy()
    if len(keys) == 0:
        return keys
    buf = _opencl.buffer(queue, keys, writable=True)
    scratch = cl.Buffer(queue.context, cl.mem_flags.READ_WRITE, keys.nbytes)
    ntiles = len(tile_start) - 1
    cl.Kernel(prog, "sort_tiles")(queue, (ntiles,), (1,), _opencl.buffer(queue, np.asarray(tile_start, np.int32)),
                                  buf, scratch)
    cl.enqueue_copy(queue, keys, buf)
    queue.finish()
    return keys
