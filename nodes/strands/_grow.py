"""Layered strand growth in the voxel hair region (paper §6.2, eq 8-10; layers §6.3, eq 11).

Two backends take exactly the same steps: a NumPy reference, vectorised across the strands
of a layer, and an OpenCL kernel (``grow.cl``, one work-item per strand). Both compute in
float32 in the same order, so they agree to float tolerance (in practice bit for bit).

The voxel *state* array holds, per voxel, bit 0 = in the current region Omega_l (a hair
voxel no earlier layer used), bit 1 = head (the normal phase may cross head voxels just
above the root, where a voxel centre lies inside the head), bit 2 = hair (Omega_1, used
or not: where ``on_exit="pass"`` may still go) and bit 3 = the field defines w there.
"""

from __future__ import annotations

import mmap
import pathlib
from typing import Annotated, Literal, Sequence

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_HEAD, FlowField, Follicles, Strands

__all__ = ["grow", "grow_layers", "alpha_candidates", "alpha_table", "steering_turns"]

IN_REGION = np.uint8(1)
HEAD = np.uint8(2)
HAIR = np.uint8(4)  # Omega_1: stays set when a layer uses the voxel
FLOW = np.uint8(8)  # the field defines w here (elsewhere w = 0)
_PARAMS_DTYPE = np.dtype([
    ("ie", "<f4"), ("c0x", "<f4"), ("c0y", "<f4"), ("c0z", "<f4"),
    ("cx", "<f4"), ("cy", "<f4"), ("cz", "<f4"), ("step", "<f4"),
    ("nx", "<i4"), ("ny", "<i4"), ("nz", "<i4"), ("max_steps", "<i4"),
    ("n_alpha", "<i4"), ("alpha_stride", "<i4"), ("follow", "<i4"), ("n_steer", "<i4"),
    ("normal_steps", "<i4"),
])


def alpha_candidates(alpha_min: float, alpha_max: float, steps: int) -> np.ndarray:
    """The alphas of eq 9 tried at each step, largest first (float32); the first one whose
    next point stays inside the region wins. They are evenly spaced in atan(alpha) (the angle
    between u and the tangent plane when w is perpendicular to N), from atan(alpha_max) down
    to atan(alpha_min), so the turn is resolved equally finely at every slope."""
    if steps == 1:
        return np.array([alpha_max], np.float32)
    return np.tan(np.linspace(np.arctan(alpha_max), np.arctan(alpha_min), steps)).astype(np.float32)


def steering_turns(angles: Sequence[float]) -> np.ndarray:
    """(cos, sin, 1 - cos) per steering angle in degrees, float32, as both backends use them.
    Raises NodeError (input ``steer``) for an angle outside (0, 180]."""
    deg = np.asarray(angles, np.float64).reshape(-1)
    bad = deg[~((deg > 0.0) & (deg <= 180.0))]
    if len(bad):
        raise NodeError(f"steering angles must lie in (0, 180] degrees, got {bad.tolist()}", input="steer")
    rad = np.radians(deg)
    return np.stack([np.cos(rad), np.sin(rad), 1.0 - np.cos(rad)], axis=1).astype(np.float32).reshape(-1, 3)


def alpha_table(alphas: np.ndarray) -> np.ndarray:
    """Per candidate (alpha, 2 alpha, alpha^2), float32, as both backends use them."""
    a = np.asarray(alphas, np.float32)
    return np.stack([a, a + a, a * a], axis=1)


class _Volume:
    """Flat float32 / uint8 views of the grid that both backends index the same way."""

    def __init__(self, field: FlowField, inset: float = 0.0):
        grid = field.grid
        self.shape = grid.shape
        self.inv_edge = np.float32(1.0 / grid.edge)
        # voxel of p = floor(p * inv_edge + c0), c0 = 0.5 - origin / edge (float32 in both backends)
        self.c0 = (0.5 - np.asarray(grid.origin, np.float64) / grid.edge).astype(np.float32)
        self.center = np.asarray(grid.center, np.float32)
        labels = grid.labels
        state = np.where((labels & VOXEL_HAIR) != 0, IN_REGION | HAIR, np.uint8(0))
        state |= np.where((labels & VOXEL_HEAD) != 0, HEAD, np.uint8(0))
        state |= np.where(np.asarray(field.defined, bool), FLOW, np.uint8(0))
        if inset > 0:  # out of the region, still in Omega_1 (which on_exit="pass" may cross)
            from hairgraph.nodes.voxels import shell_band

            state[shell_band(labels, int(round(inset / grid.edge)))] &= ~IN_REGION
        self.state = np.ascontiguousarray(state, np.uint8).reshape(-1)
        # the field's own arrays (no copy when they are float32 already): the grids are large
        self.flow = np.ascontiguousarray(field.vectors, np.float32).reshape(-1, 3)
        self.normals = np.ascontiguousarray(grid.normals, np.float32).reshape(-1, 3)

    def tip_frame(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """w and N (N, 3) float32 at points p, as both backends read them at a tip: the
        voxel's flow (0 where the field defines none) and normal (radial from the head
        centre where the grid has none)."""
        zero, one = np.float32(0), np.float32(1)
        v = self.voxel_of(p)
        inside = v >= 0
        vv = np.where(inside, v, 0)
        nrm = np.where(inside[:, None], self.normals[vv], zero)
        w = np.where((inside & ((self.state[vv] & FLOW) != 0))[:, None], self.flow[vv], zero)
        no_normal = ~(_dot(nrm, nrm) > 0)
        if no_normal.any():
            d = p[no_normal] - self.center
            l2 = _dot(d, d)
            ok = l2 > 0
            radial = np.zeros_like(d)
            radial[ok] = d[ok] * (one / np.sqrt(l2[ok]))[:, None]
            nrm[no_normal] = radial
        return w, nrm

    def voxel_of(self, p: np.ndarray) -> np.ndarray:
        """Flat voxel index (N,) of float32 points (N, 3), -1 outside the grid."""
        f = p * self.inv_edge + self.c0
        dims = np.array(self.shape, np.float32)
        ok = np.all((f >= 0) & (f < dims), axis=1)
        i = np.where(ok[:, None], f, 0).astype(np.int64)  # truncation: floor, as f >= 0
        flat = (i[:, 0] * self.shape[1] + i[:, 1]) * self.shape[2] + i[:, 2]
        return np.where(ok, flat, -1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]) + a[:, 2] * b[:, 2]  # the kernel's order


def _first_inside(vol: _Volume, p: np.ndarray, w: np.ndarray, n: np.ndarray, table: np.ndarray,
                  step: np.float32) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the first candidate of eq 9 (largest alpha first) whose next point from p
    along w + alpha N lies in the current region: its index (len(table) where none does)
    and that point."""
    k = np.full(len(p), len(table), np.int32)
    q = np.zeros_like(p)
    ww, wn, nn = _dot(w, w), _dot(w, n), _dot(n, n)
    todo = np.arange(len(p))
    for i, (alpha, twice, squared) in enumerate(table):
        if len(todo) == 0:
            break
        l2 = (ww[todo] + twice * wn[todo]) + squared * nn[todo]
        t = todo[l2 > 0]
        sc = step / np.sqrt(l2[l2 > 0])
        qa = p[t] + sc[:, None] * (w[t] + alpha * n[t])
        vq = vol.voxel_of(qa)
        ok = (vq >= 0) & ((vol.state[np.where(vq >= 0, vq, 0)] & IN_REGION) != 0)
        k[t[ok]] = i
        q[t[ok]] = qa[ok]
        todo = todo[k[todo] == len(table)]
    return k, q


def _turned(w: np.ndarray, n: np.ndarray, turn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """w turned about n by +angle and -angle (Rodrigues, turn = (cos, sin, 1 - cos)):
    w' = (w cos +- (n x w) sin) + n (n.w)(1 - cos), in grow.cl's operation order."""
    c, s, omc = (np.float32(x) for x in turn)
    cross = np.stack([n[:, 1] * w[:, 2] - n[:, 2] * w[:, 1], n[:, 2] * w[:, 0] - n[:, 0] * w[:, 2],
                      n[:, 0] * w[:, 1] - n[:, 1] * w[:, 0]], axis=1)
    a, b, e = w * c, cross * s, n * (_dot(n, w) * omc)[:, None]
    return (a + b) + e, (a - b) + e


def _grow_layer_numpy(vol: _Volume, roots: np.ndarray, table: np.ndarray, step: np.float32,
                      max_steps: int, follow: int, turns: np.ndarray,
                      normal_steps: int = -1) -> tuple[np.ndarray, np.ndarray]:
    n = len(roots)
    points = np.zeros((n, max_steps + 1, 3), np.float32)
    points[:, 0] = roots
    counts = np.ones(n, np.int32)
    pos = roots.astype(np.float32).copy()
    phase = np.zeros(n, np.int8)
    active = np.arange(n)
    none = len(table)
    for it in range(max_steps):
        if len(active) == 0:
            break
        if it == normal_steps:  # every strand has grown its steps along N (all start together)
            phase[:] = 1
        p = pos[active]
        w, nrm = vol.tip_frame(p)
        q = p.copy()
        moved = np.zeros(len(active), bool)
        # normal phase, eq 8: along N while inside the region (or still in the head)
        normal = np.flatnonzero(phase[active] == 0)
        if len(normal):
            qn = p[normal] + step * nrm[normal]
            vq = vol.voxel_of(qn)
            ok = (vq >= 0) & ((vol.state[np.where(vq >= 0, vq, 0)] & np.uint8(3)) != 0)
            q[normal[ok]] = qn[ok]
            moved[normal[ok]] = True
            phase[active[normal[~ok]]] = 1
        # flow phase, eq 9: the largest alpha whose next point stays inside the region
        pending = np.flatnonzero((phase[active] == 1) & ~moved)
        k, qa = _first_inside(vol, p[pending], w[pending], nrm[pending], table, step)
        q[pending[k < none]] = qa[k < none]
        moved[pending[k < none]] = True
        # steering: w turned about N to both sides, the side with the larger alpha first
        todo = pending[k == none]
        for turn in turns:
            if len(todo) == 0:
                break
            plus, minus = _turned(w[todo], nrm[todo], turn)
            kp, qp = _first_inside(vol, p[todo], plus, nrm[todo], table, step)
            km, qm = _first_inside(vol, p[todo], minus, nrm[todo], table, step)
            take_plus = (kp < none) & (kp <= km)
            found = take_plus | (km < none)
            q[todo[found]] = np.where(take_plus[:, None], qp, qm)[found]
            moved[todo[found]] = True
            todo = todo[~found]
        if follow and len(todo):  # 1: follow w anywhere, 2: while inside Omega_1
            wt = w[todo]
            if follow == 2:  # no flow at the tip (a root in a head voxel under used hair): along N
                wt = np.where((_dot(wt, wt) > 0)[:, None], wt, nrm[todo])
            ww = _dot(wt, wt)
            t, wt = todo[ww > 0], wt[ww > 0]
            qf = p[t] + (step / np.sqrt(ww[ww > 0]))[:, None] * wt
            if follow == 2:
                vq = vol.voxel_of(qf)
                ok = (vq >= 0) & ((vol.state[np.where(vq >= 0, vq, 0)] & HAIR) != 0)
                t, qf = t[ok], qf[ok]
            q[t] = qf
            moved[t] = True
        go = active[moved]
        pos[go] = q[moved]
        points[go, counts[go]] = q[moved]
        counts[go] += 1
        active = go
    return points, counts


def _morton(points: np.ndarray, vol: _Volume) -> np.ndarray:
    """Morton (Z-order) keys (N,) of the voxels of points (N, 3)."""
    idx = np.clip(np.floor(points * vol.inv_edge + vol.c0), 0, (1 << 20) - 1).astype(np.int64)
    key = np.zeros(len(points), np.int64)
    for b in range(20):
        for axis in range(3):
            key |= ((idx[:, axis] >> b) & 1) << (3 * b + axis)
    return key


def _mark_used_numpy(vol: _Volume, points: np.ndarray, counts: np.ndarray) -> None:
    keep = np.arange(points.shape[1])[None, :] < counts[:, None]
    v = vol.voxel_of(points[keep])
    vol.state[v[v >= 0]] &= ~IN_REGION


def _untouched_points(n: int) -> np.ndarray:
    """A zero (n, 3) float32 array in fresh private anonymous memory without huge pages;
    pages never written cost nothing. NumPy advises transparent huge pages for large arrays;
    where the kernel must compact memory to find them, first touch of a few hundred MB
    stalled for up to 0.8 s in system time here, against a steady 0.1-0.2 s with 4 KiB pages."""
    if n == 0:
        return np.empty((0, 3), np.float32)
    memory = mmap.mmap(-1, n * 12, flags=mmap.MAP_PRIVATE)
    if hasattr(mmap, "MADV_NOHUGEPAGE"):
        memory.madvise(mmap.MADV_NOHUGEPAGE)
    return np.frombuffer(memory, np.float32).reshape(n, 3)


class _OpenCLGrower:
    """The grid on the device (shared with the host on a CPU device: no copy) and the
    kernels; :meth:`grow` grows one layer."""

    chunk = 1 << 14  # strands per launch: bounds the scratch rows to chunk x (M + 1) points

    def __init__(self, vol: _Volume, table: np.ndarray, step: np.float32, max_steps: int, follow: int,
                 turns: np.ndarray, normal_steps: int = -1):
        import pyopencl as cl

        from hairgraph.nodes import _opencl

        self.cl, self.ocl = cl, _opencl
        self.queue = q = _opencl.get_queue()
        src = (pathlib.Path(__file__).with_name("grow.cl")).read_text()
        prog = _opencl.build_program(src, ("-cl-fp32-correctly-rounded-divide-sqrt",))
        self.grow_kernel = cl.Kernel(prog, "grow_layer")
        self.apply_kernel = cl.Kernel(prog, "apply_used")
        self.pack_kernel = cl.Kernel(prog, "pack_points")
        self.vol = vol
        self.state = _opencl.shared_buffer(q, vol.state, writable=True)
        self.used = cl.Buffer(q.context, cl.mem_flags.READ_WRITE, vol.state.nbytes)
        cl.enqueue_fill_buffer(q, self.used, np.uint8(0), 0, vol.state.nbytes)
        self.flow = _opencl.shared_buffer(q, vol.flow)
        self.normals = _opencl.shared_buffer(q, vol.normals)
        stride = -(-len(table) // 4) * 4  # grow.cl reads the candidates four at a time
        planes = np.zeros((3, stride), np.float32)  # alpha, 2 alpha, alpha^2; zero padded
        planes[:, :len(table)] = np.asarray(table, np.float32).T
        # then (cos, sin, 1 - cos) per steering angle
        self.alphas = _opencl.buffer(q, np.concatenate([planes.ravel(), np.asarray(turns, np.float32).ravel()]))
        params = np.zeros((), _PARAMS_DTYPE)
        params["ie"] = vol.inv_edge
        params["c0x"], params["c0y"], params["c0z"] = vol.c0
        params["cx"], params["cy"], params["cz"] = vol.center
        params["step"] = step
        params["nx"], params["ny"], params["nz"] = vol.shape
        params["max_steps"] = max_steps
        params["n_alpha"] = len(table)
        params["alpha_stride"] = stride
        params["follow"] = int(follow)
        params["n_steer"] = len(turns)
        params["normal_steps"] = int(normal_steps)
        self.params = _opencl.buffer(q, params.reshape(1))
        self.max_steps = max_steps
        self.scratch = None
        self.scratch_rows = 0

    def _launch(self, kernel, n: int, *args) -> None:
        local = 16
        kernel(self.queue, ((n + local - 1) // local * local,), (local,), *args)

    def grow(self, roots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grow one layer and take its voxels out of the region. Returns the points of all
        its strands packed in root order (P, 3) and the points per strand (N,)."""
        cl, q = self.cl, self.queue
        n, row = len(roots), self.max_steps + 1
        rows = min(n, self.chunk)
        if rows > self.scratch_rows:
            self.scratch = cl.Buffer(q.context, cl.mem_flags.READ_WRITE, rows * row * 12)
            self.scratch_rows = rows
        # room for every strand at full length; pages no strand reaches are never touched
        packed = _untouched_points(n * row)
        shared = self.ocl.host_is_device(q)
        if shared:  # the kernels pack straight into the host array
            packed_buf = self.ocl.shared_buffer(q, packed, writable=True)
        else:  # device memory for one chunk's points, copied out after each chunk
            packed_buf = cl.Buffer(q.context, cl.mem_flags.READ_WRITE, rows * row * 12)
        counts_buf = cl.Buffer(q.context, cl.mem_flags.READ_WRITE, rows * 4)
        counts = np.empty(n, np.int32)
        total = 0
        try:
            for start in range(0, n, rows):  # chunks of consecutive roots
                part = roots[start:start + rows]
                m = len(part)
                # launch in Morton order: consecutive work-items (run one after the other on a
                # CPU device) then walk through the same voxels, which stay in cache
                launch = np.argsort(_morton(part, self.vol), kind="stable")
                roots_buf = self.ocl.buffer(q, np.ascontiguousarray(part[launch], np.float32))
                self._launch(self.grow_kernel, m, self.state, self.used, self.flow, self.normals, self.params,
                             self.alphas, roots_buf, np.int32(m), self.scratch, counts_buf)
                launched = np.empty(m, np.int32)
                cl.enqueue_copy(q, launched, counts_buf)  # blocking
                c = counts[start:start + m]
                c[launch] = launched
                first = np.concatenate([[0], np.cumsum(c[:-1], dtype=np.int64)]) + (total if shared else 0)
                dest_buf = self.ocl.buffer(q, np.ascontiguousarray(first[launch], np.int64))
                self._launch(self.pack_kernel, m, self.params, self.scratch, np.int32(m), counts_buf, dest_buf,
                             packed_buf)
                grown = int(c.sum())
                if not shared and grown:
                    cl.enqueue_copy(q, packed[total:total + grown], packed_buf)  # blocking
                total += grown
            self._launch(self.apply_kernel, len(self.vol.state), self.state, self.used,
                         np.int64(len(self.vol.state)))
            packed = packed[:total]
            if shared and total:
                self.ocl.read_back(q, packed_buf, packed)
        finally:  # no kernel may still use host memory when an error unwinds past it
            q.finish()
        return packed, counts

    def read_state(self) -> np.ndarray:
        self.ocl.read_back(self.queue, self.state, self.vol.state)
        return self.vol.state


def grow_layers(field: FlowField, roots: np.ndarray, layer_of: np.ndarray, *, step: float = 1.0,
                length: float = 300.0, alpha_min: float = -8.0, alpha_max: float = 0.5, alpha_steps: int = 9,
                steer: Sequence[float] = (), on_exit: str = "stop", inset: float = 0.0,
                normal_length: float | None = None, backend: str = "numpy",
                progress=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grow one strand per root, layer by layer.

    ``steer`` lists angles (degrees) by which w is turned about N, to both sides, when no
    alpha keeps a strand inside (see :func:`grow`).
    ``layer_of`` (N,) gives each root's layer; layers grow in increasing order, each in the
    region its predecessors left (Omega_{l+1} = Omega_l minus the voxels of layer l's points).
    Returns the points of all strands concatenated in root order (P, 3) float32, the number of
    points per root (N,) (1 where the strand could not leave its root) and the final region
    (flat uint8 state, bit 0 = hair voxel no layer used).
    """
    if int(np.prod(field.grid.shape)) >= 2 ** 31:
        raise NodeError(f"the voxel grid {field.grid.shape} has 2^31 voxels or more: use a larger edge",
                        input="field")
    vol = _Volume(field, inset)
    if not np.any(vol.state & IN_REGION):
        raise NodeError("the flow field's grid has no hair voxels: no room to grow strands", input="field")
    table = alpha_table(alpha_candidates(alpha_min, alpha_max, alpha_steps))
    step32 = np.float32(step)
    max_steps = int(np.floor(length / step + 1e-9))
    follow = {"stop": 0, "follow": 1, "pass": 2}[on_exit]
    turns = steering_turns(steer)
    # -1: along N for as long as the region allows (eq 8); else at most this many steps
    normal_steps = -1 if normal_length is None else int(np.floor(normal_length / step + 1e-9))
    roots = np.ascontiguousarray(roots, np.float32)
    grower = (_OpenCLGrower(vol, table, step32, max_steps, follow, turns, normal_steps)
              if backend == "opencl" else None)
    counts = np.zeros(len(roots), np.int64)
    chunks: list[tuple[np.ndarray, np.ndarray]] = []  # (strand indices, their points packed)
    levels = np.unique(layer_of)
    for done, level in enumerate(levels):
        members = np.flatnonzero(layer_of == level)  # root order within the layer
        if grower is not None:
            packed, c = grower.grow(roots[members])
        else:
            points, c = _grow_layer_numpy(vol, roots[members], table, step32, max_steps, follow, turns,
                                          normal_steps)
            _mark_used_numpy(vol, points, c)
            packed = points[np.arange(points.shape[1])[None, :] < c[:, None]]
            del points
        counts[members] = c
        chunks.append((members, packed))
        if progress is not None:
            progress(done + 1, len(levels), f"layer {int(level)} ({len(members)} strands)")
    if all(len(m) and m[-1] - m[0] + 1 == len(m) for m, _ in chunks) and \
            all(a[0][-1] < b[0][0] for a, b in zip(chunks, chunks[1:])):
        parts = [p for _, p in chunks]  # the layers follow each other in root order
        out = parts[0] if len(parts) == 1 else np.concatenate(parts) if parts else np.zeros((0, 3), np.float32)
    else:  # gather every strand's points into root order
        offsets = np.concatenate([[0], np.cumsum(counts)])
        out = np.empty((int(offsets[-1]), 3), np.float32)
        for members, pts in chunks:
            c = counts[members]
            dest = np.repeat(offsets[members], c) + (np.arange(len(pts)) - np.repeat(np.cumsum(c) - c, c))
            out[dest] = pts
    state = grower.read_state() if grower is not None else vol.state
    return out, counts.astype(np.int32), state


@node("strands.grow", version=7)
def grow(field: FlowField, follicles: Follicles, *,
         step: Annotated[float, Range(0.05, None)] = 1.0,
         length: Annotated[float, Range(0.0, None, exclusive_min=True)] = 300.0,
         layers: int | Literal["auto", "follicles"] = "auto",
         alpha_min: float = -8.0,
         alpha_max: float = 0.5,
         alpha_steps: Annotated[int, Range(1, 257)] = 9,
         steer: tuple[float, ...] = (),
         on_exit: Literal["stop", "follow", "pass"] = "stop",
         inset: Annotated[float, Range(0.0, 50.0)] = 0.0,
         normal_length: Annotated[float, Range(0.0, None)] | None = None,
         backend: Literal["auto", "numpy", "opencl"] = "auto",
         ctx: Context) -> Strands:
    """Grow one strand per follicle through the flow field, layer by layer (paper §6.2).

    Parameters
    ----------
    field : FlowField
        Flow vector per hair voxel (flow.propagate_inward) on the hair-region grid.
    follicles : Follicles
        Roots on the scalp, with their distance to the parting (follicles.layers).
    step : float
        Segment length d, mm (paper: 1 mm).
    length : float
        Maximum strand length M, mm: growth stops after floor(M / d) steps. With
        ``on_exit="pass"`` strands end where the flow leaves the hair volume, so M is only
        a bound for those that never do (graphs/reconstruct.json: 1000 mm).
    layers : int or "auto" or "follicles"
        L: "auto" takes eq 11 (L = 2 mu / epsilon, mu the median hair thickness of the grid)
        and assigns layers by eq 7 from the follicles' distances; an integer uses that L with
        eq 7; "follicles" keeps the layer numbers the follicles carry.
    alpha_min : float
        Smallest alpha of eq 9 tried (negative: the strand turns inward). The default, -8
        (83 degrees inward), lets a strand riding the outer edge of a voxel step back in
        where the voxel boundary steps down, instead of stopping there.
    alpha_max : float
        Largest alpha of eq 9, tried first (0.5: 27 degrees outward).
    alpha_steps : int
        Number of alphas tried, evenly spaced in the angle atan(alpha) from alpha_max down
        to alpha_min.
    steer : tuple of float
        Steering angles in degrees (0 < angle <= 180), tried in order when no alpha keeps the
        next point inside the region: w turned about N by +angle and by -angle, each swept
        with the alphas; the side whose largest alpha inside is larger wins (+angle on a
        tie). Empty (the paper): no steering. (30, 60) lets a strand go round an earlier
        layer's strand lying across its way instead of ending there; the region rule still
        holds, so layers still share no voxel.
    on_exit : {"stop", "follow", "pass"}
        When no alpha (and no steering angle) keeps the next point inside the region:
        "stop" the strand (method.md's reading: the end of the hair volume); "follow" w
        unmodified wherever it leads; "pass":
        follow w while the next point stays in the hair volume Omega_1, through voxels earlier
        layers used (where few strands per layer leave pockets that would end strands early);
        where the tip has no w (a root in a head voxel under earlier layers' voxels), along N.
    inset : float
        Keep strands this far (mm, rounded to whole voxels) inside the shell: the hair
        voxels that near the outside are taken out of the region Omega_1 before layer 1
        grows (they stay in the hair volume, which "pass" may cross where the flow leads
        there). A shell lies outside the outermost hair (scanned threads over it, a closing,
        a visual hull), and eq 9's largest alpha hugs it with layer 1; 0 (the paper) starts
        from the whole volume.
    normal_length : float or None
        At most this far (mm, rounded down to whole steps) along N before the flow phase
        (eq 9) takes over. None (the paper): along N for as long as the next point stays in
        the region, so a strand of an early layer rises through the whole hair thickness at
        90 degrees to the flow. Hair leaves the scalp at a slant: with a few millimetres, the
        flow phase's largest alpha (27 degrees outward at ``alpha_max`` 0.5) lifts the strand
        while it already follows the flow.
    backend : {"auto", "numpy", "opencl"}
        Implementation; "auto" takes OpenCL where a device exists.

    Returns
    -------
    Strands
        One strand per follicle that grew at least one segment, in follicle order, with the
        follicle id and layer of each strand.

    Notes
    -----
    Normal phase, eq 8: s_{j+1} = s_j + d N while the next point lies in the current region
    (or, just above the root, in the head). Then eq 9 at every step, u = (w + alpha N) /
    |w + alpha N| with alpha the largest candidate whose next point stays in the region
    (*reading* of "the largest u that stays inside Omega"), and eq 10, s_i = s_0 + d sum u_j.
    w and N are read at the voxel of the current tip; N is the grid's outward normal (radial
    from the head centre where the grid has none). The candidate alphas are tan of angles
    evenly spaced from atan(alpha_max) to atan(alpha_min) (for w perpendicular to N, the angle
    between u and the tangent plane). After a layer, every voxel a point of its strands lies
    in leaves the region (Omega_{l+1}).
    Strands of one layer do not see each other, so they grow in parallel (one OpenCL
    work-item per strand). Both backends compute in float32 in the same operation order and
    agree bit for bit in practice.

    Examples
    --------
    >>> strands = grow(field, follicles, layers="follicles")  # doctest: +SKIP
    """
    from hairgraph.nodes import _opencl
    from hairgraph.nodes.follicles import assign_layers, layer_count

    if alpha_min > alpha_max:
        raise NodeError(f"alpha_min ({alpha_min}) must not exceed alpha_max ({alpha_max})", input="alpha_min")
    n = len(follicles)
    if n == 0:
        raise NodeError("no follicles to grow from", input="follicles")
    if layers == "follicles":
        layer_of = np.asarray(follicles.layers, np.int32)
        if np.any(layer_of < 1):
            raise NodeError("follicles carry no layer numbers: run follicles.layers, or use layers='auto'",
                            input="follicles")
    else:
        distance = np.asarray(follicles.distance, np.float64)
        if not np.all(np.isfinite(distance)):
            raise NodeError("follicles have no distance to the parting: run follicles.layers first",
                            input="follicles")
        count = layer_count(field.grid) if layers == "auto" else int(layers)
        if count < 1:
            raise NodeError(f"layers must be at least 1, got {count}", input="layers")
        layer_of = assign_layers(distance, count)
    which = _opencl.resolve_backend(backend, "strands.grow")
    # room for every strand at full length (pages never reached cost nothing but address
    # space) and, in NumPy, a layer's rows at full length and their copy
    row = int(np.floor(length / step + 1e-9)) + 1
    widest = int(np.bincount(np.unique(layer_of, return_inverse=True)[1]).max())
    ctx.check_memory(12.0 * row * (n + 2 * (widest if which == "numpy" else min(n, _OpenCLGrower.chunk))),
                     what=f"{n} strands of up to {row} points", input="length")
    order = np.argsort(follicles.ids, kind="stable")  # follicle order
    ctx.log.info("growing %d strands in %d layers (%s, M = %.0f mm)", n, len(np.unique(layer_of)), which, length)
    points, counts, _ = grow_layers(field, np.asarray(follicles.positions, np.float32)[order], layer_of[order],
                                    step=step, length=length, alpha_min=alpha_min, alpha_max=alpha_max,
                                    alpha_steps=alpha_steps, steer=steer, on_exit=on_exit, inset=inset,
                                    normal_length=normal_length, backend=which, progress=ctx.progress)
    grown = counts >= 2
    if not grown.all():
        ctx.log.info("%d of %d follicles found no room to grow", int((~grown).sum()), n)
    if not grown.any():
        raise NodeError("no strand could grow: is the flow field's hair region above the follicles?",
                        input="follicles")
    return Strands(
        points=points[np.repeat(grown, counts)],
        counts=counts[grown].astype(np.int32),
        follicle_ids=np.asarray(follicles.ids, np.int32)[order][grown],
        layers=layer_of[order][grown].astype(np.int32),
    )
