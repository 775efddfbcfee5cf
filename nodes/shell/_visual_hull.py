"""The visual hull: the hair-and-head volume carved from every view's silhouette (issue 16).

Steps (:func:`visual_hull_mesh`):

1. **Silhouettes** (:func:`view_silhouettes`): per view, the hair ``mask`` united with the
   ``head_mask``, or with the head mesh's projection where the capture has a head mesh and
   no head mask.
2. **Bounds** (:func:`hull_bounds`): the box around the intersection of the views' cones
   through their silhouettes' bounding rectangles (six linear programs); every voxel of it
   is in front of every camera and inside every frame, up to the margin.
3. **Carving** (:func:`carve_numpy`, :func:`carve_opencl`, bit-equal): a voxel is kept when
   its centre projects onto a silhouette pixel (the nearest pixel centre) of *every* view.
   Blocks of 4^3 voxels that every view keeps whole, or some view carves whole, are
   settled first from their corners' pixel rectangles (:func:`classify_blocks`), with the
   same result; the rest are tested voxel by voxel.
   A voxel behind a camera or outside a view's frame is carved: a view vouches only for
   what it sees, so the hull is the part of the common field of view that every silhouette
   covers (a view that crops the subject crops the hull).
4. **Mesh** (:func:`hull_mesh`): the largest connected part of the occupancy, zero-padded,
   Gaussian-smoothed (sigma ``blur`` voxels) and meshed at level 0.5 by scikit-image's
   marching cubes every ``mesh_step`` voxels (closed, since the padding is empty), then
   cleaned (duplicate and unreferenced vertices) and Taubin-smoothed by pymeshlab; wound
   outward. (Quadric decimation of the full-resolution surface would cost more than all
   the rest together: meshing every second voxel gives as few triangles for nothing.)
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from hairgraph import NodeError

from ..types import Camera, Capture, Mesh

__all__ = ["HullGrid", "view_silhouettes", "mesh_silhouette", "grow_silhouettes", "hull_bounds", "hull_grid", "classify_blocks", "carve_numpy",
           "carve_opencl", "carve", "hull_mesh", "visual_hull_mesh", "is_watertight"]

#: per-view camera constants passed to the kernel (see visual_hull.cl)
CAM_FLOATS = 16
#: a silhouette covering more than this fraction of its frame carves (almost) nothing
FULL_FRAME = 0.98


@dataclasses.dataclass(frozen=True)
class HullGrid:
    """A carved voxel grid: ``occupancy`` (nx, ny, nz) bool, True = inside every silhouette;
    voxel (i, j, k) is centred at ``origin + (i, j, k) * edge`` (mm)."""

    occupancy: np.ndarray
    origin: np.ndarray
    edge: float


def mesh_silhouette(mesh: Mesh, camera: Camera) -> np.ndarray:
    """The pixels (H, W) bool that a mesh's projected triangles cover or touch.

    Triangles with a vertex behind the camera (or within 1e-3 mm of its plane) are skipped.
    Each triangle is filled by OpenCV (``fillConvexPoly`` at 1/16 px; pixel (0, 0) is the
    centre of the top-left pixel, as in :class:`~hairgraph.nodes.types.Camera`), which also
    sets the pixels its edges pass through: up to half a pixel wider than the pixel-centre
    rule of :func:`hairgraph.nodes.render.rasterize_mesh`, and about twice as fast.
    (``fillPoly`` of all triangles at once would leave overlaps unfilled, even-odd.)
    """
    import cv2

    out = np.zeros((camera.height, camera.width), np.uint8)
    if mesh is None or not len(mesh.faces):
        return out.astype(bool)
    z = camera.to_camera(mesh.vertices)[:, 2]
    with np.errstate(all="ignore"):
        uv = camera.project(mesh.vertices)
    faces = np.asarray(mesh.faces, np.int64)
    ok = np.all(z[faces] > 1e-3, axis=1) & np.all(np.isfinite(uv[faces]).reshape(len(faces), -1), axis=1)
    tri = uv[faces[ok]]
    # far outside the frame: clip to a generous box (fillPoly works in int32 at 1/16 px)
    lim = 4.0 * max(camera.width, camera.height)
    tri = np.clip(tri, -lim, lim)
    pts = np.round(tri * 16.0).astype(np.int32)
    for p in pts:
        cv2.fillConvexPoly(out, p, 1, cv2.LINE_8, 4)
    return out.astype(bool)


def view_silhouettes(capture: Capture, *, use_head: bool = True, log=None) -> list[np.ndarray]:
    """Each view's silhouette of the head and hair (H, W) bool.

    Parameters
    ----------
    capture : Capture
        Every view needs a ``mask`` or a ``head_mask``.
    use_head : bool
        Where a view has no ``head_mask`` and the capture has a ``head`` mesh, unite the
        hair mask with the head's projection (a synthetic capture's masks are hair only).
    log : logging.Logger, optional
        Warnings (a view with hair masks alone, a silhouette covering its frame).

    Returns
    -------
    list of (H, W) bool arrays
        ``mask | head_mask`` (or ``mask | head projection``), one per view.

    Raises
    ------
    NodeError
        ``input 'capture'``: a view with neither mask, or whose silhouette is empty.

    Examples
    --------
    >>> sil = view_silhouettes(capture)  # doctest: +SKIP
    """
    out = []
    hair_only = []
    for v in capture.views:
        h, w = v.camera.height, v.camera.width
        if v.mask is None and v.head_mask is None:
            raise NodeError(f"view {v.name!r} has no mask: the visual hull carves by every view's hair mask "
                            f"(united with its head mask)", input="capture")
        sil = np.zeros((h, w), bool)
        for m, what in ((v.mask, "mask"), (v.head_mask, "head mask")):
            if m is None:
                continue
            m = np.asarray(m, bool)
            if m.shape != (h, w):
                raise NodeError(f"view {v.name!r}: its {what} is {m.shape[1]} x {m.shape[0]} px, its camera "
                                f"{w} x {h}", input="capture")
            sil |= m
        if v.head_mask is None:
            if use_head and capture.head is not None:
                sil |= mesh_silhouette(capture.head, v.camera)
            else:
                hair_only.append(v.name)
        if not sil.any():
            raise NodeError(f"view {v.name!r}: its silhouette (mask and head mask) is empty: the visual hull would "
                            f"be empty (a wrong mask file, or a camera that does not see the subject)",
                            input="capture")
        if sil.mean() > FULL_FRAME and log is not None:
            log.warning("view %s: the silhouette covers %.0f%% of the frame: this view carves (almost) nothing",
                        v.name, 100 * sil.mean())
        out.append(sil)
    if hair_only and log is not None:
        log.warning("view(s) %s: hair mask only (no head mask, no head mesh): the face and skin are carved away, "
                    "and with them whatever hair lies behind them in that view", ", ".join(hair_only))
    return out


def _normalised_rectangle(camera: Camera, sil: np.ndarray, margin_px: float) -> tuple[float, float, float, float]:
    """The bounding rectangle of a silhouette's pixels, in undistorted normalised camera
    coordinates (x0, x1, y0, y1), grown by ``margin_px`` (and the rectangle's edges sampled
    every pixel, so that distortion bends no part of the silhouette out of it)."""
    rows = np.flatnonzero(sil.any(axis=1))
    cols = np.flatnonzero(sil.any(axis=0))
    u0, u1 = cols[0] - margin_px, cols[-1] + margin_px
    v0, v1 = rows[0] - margin_px, rows[-1] + margin_px
    nu = int(np.ceil(u1 - u0)) + 2
    nv = int(np.ceil(v1 - v0)) + 2
    us, vs = np.linspace(u0, u1, nu), np.linspace(v0, v1, nv)
    edge = np.vstack([np.c_[us, np.full(nu, v0)], np.c_[us, np.full(nu, v1)],
                      np.c_[np.full(nv, u0), vs], np.c_[np.full(nv, u1), vs]])
    _, d = camera.rays(edge)  # undistorted, world directions
    dc = d @ camera.R.T
    xn = dc[:, :2] / dc[:, 2:3]
    return float(xn[:, 0].min()), float(xn[:, 0].max()), float(xn[:, 1].min()), float(xn[:, 1].max())


def _cone_constraints(camera: Camera, rect) -> tuple[np.ndarray, np.ndarray]:
    """Half-spaces A X <= b of the cone (in front of the camera) through a rectangle."""
    x0, x1, y0, y1 = rect
    R, t = camera.R, camera.t
    rows, rhs = [], []
    for axis, lo, hi in ((0, x0, x1), (1, y0, y1)):
        # x_c[axis] >= lo z_c  and  x_c[axis] <= hi z_c
        rows.append(-(R[axis] - lo * R[2]))
        rhs.append(t[axis] - lo * t[2])
        rows.append(R[axis] - hi * R[2])
        rhs.append(-(t[axis] - hi * t[2]))
    rows.append(-R[2])  # z_c >= 1 mm
    rhs.append(t[2] - 1.0)
    return np.array(rows), np.array(rhs)


def hull_bounds(cameras, silhouettes, *, names=None, margin_px: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """The box (lo, hi) in mm bounding every point that projects inside every silhouette's
    bounding rectangle (grown by ``margin_px``), in front of every camera.

    Six linear programs (scipy's HiGHS) over the views' cones. Raises :class:`NodeError`
    (``input 'capture'``) when the cones do not meet (naming the view whose cone misses the
    others', when leaving one view out makes them meet) or do not close a finite volume.

    Examples
    --------
    >>> lo, hi = hull_bounds([v.camera for v in capture.views], silhouettes)  # doctest: +SKIP
    """
    from scipy.optimize import linprog

    names = list(names) if names is not None else [f"#{i}" for i in range(len(cameras))]
    cons = [_cone_constraints(c, _normalised_rectangle(c, s, margin_px)) for c, s in zip(cameras, silhouettes)]

    def solve(parts, objective):
        A = np.vstack([p[0] for p in parts])
        b = np.concatenate([p[1] for p in parts])
        scale = np.linalg.norm(A, axis=1)
        return linprog(objective, A_ub=A / scale[:, None], b_ub=b / scale, bounds=[(None, None)] * 3,
                       method="highs")

    lo, hi = np.empty(3), np.empty(3)
    for axis in range(3):
        for sign, target in ((1.0, lo), (-1.0, hi)):
            c = np.zeros(3)
            c[axis] = sign
            res = solve(cons, c)
            if res.status == 2:  # infeasible
                culprit = [names[i] for i in range(len(cons))
                           if len(cons) > 2 and solve(cons[:i] + cons[i + 1:], c).status != 2]
                who = (f"view {culprit[0]!r} does not see what the others see (its camera pose, or its mask, "
                       f"is wrong)" if len(culprit) == 1 else "a camera pose or a mask is wrong")
                raise NodeError(f"the views' silhouettes have no common volume: {who}", input="capture")
            if res.status == 3 or not np.isfinite(res.fun):
                raise NodeError("the views' silhouettes do not close a finite volume: the cameras must look at the "
                                "subject from different directions", input="capture")
            if res.status != 0:
                raise NodeError(f"bounding the visual hull failed ({res.message})", input="capture")
            target[axis] = res.x[axis]
    return lo, hi


def hull_grid(lo, hi, edge: float, *, pad: int = 1) -> tuple[np.ndarray, tuple[int, int, int]]:
    """The grid (origin, shape) of voxel centres ``edge`` apart covering [lo, hi], grown by
    ``pad`` voxels on each side."""
    lo = np.asarray(lo, np.float64) - pad * edge
    hi = np.asarray(hi, np.float64) + pad * edge
    shape = tuple(int(n) for n in np.floor((hi - lo) / edge).astype(np.int64) + 1)
    return lo, shape


def _tables(cameras, origin, edge: float, shape) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per view and axis, the camera-coordinate contributions of the voxel centres (float32):
    A (V, nx, 3) = R[:, 0] x_i, B (V, ny, 3) = R[:, 1] y_j, C (V, nz, 3) = R[:, 2] z_k + t."""
    axes = [origin[a] + edge * np.arange(shape[a], dtype=np.float64) for a in range(3)]
    A = np.stack([c.R[:, 0][None, :] * axes[0][:, None] for c in cameras]).astype(np.float32)
    B = np.stack([c.R[:, 1][None, :] * axes[1][:, None] for c in cameras]).astype(np.float32)
    C = np.stack([c.R[:, 2][None, :] * axes[2][:, None] + c.t[None, :] for c in cameras]).astype(np.float32)
    return A, B, C


def _camera_constants(camera: Camera) -> np.ndarray:
    K, d = camera.K, np.zeros(5)
    dist = np.asarray(camera.dist, np.float64).reshape(-1)
    d[:len(dist)] = dist
    k1, k2, p1, p2, k3 = d
    distorted = float(np.any(dist != 0))
    q = [K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2], k1, k2, k3, p1, 2 * p1, p2, 2 * p2,
         camera.width, camera.height, distorted, 0.0]
    return np.array(q, np.float32)


def _project_keep(a, b, c, q, mask: np.ndarray) -> np.ndarray:
    """Which voxels (camera-coordinate terms a, b, c: (N, 3) float32) project onto ``mask``,
    in visual_hull.cl's operation order."""
    f32 = np.float32
    x0 = (a[:, 0] + b[:, 0]) + c[:, 0]
    x1 = (a[:, 1] + b[:, 1]) + c[:, 1]
    x2 = (a[:, 2] + b[:, 2]) + c[:, 2]
    front = x2 > f32(0)
    with np.errstate(all="ignore"):
        x = x0 / x2
        y = x1 / x2
        if q[14] != 0:
            r2 = x * x + y * y
            radial = f32(1) + r2 * (q[5] + r2 * (q[6] + r2 * q[7]))
            xy = x * y
            xd = x * radial + (q[9] * xy + q[10] * (r2 + f32(2) * (x * x)))
            yd = y * radial + (q[8] * (r2 + f32(2) * (y * y)) + q[11] * xy)
            x, y = xd, yd
        u = (q[0] * x + q[1] * y) + q[2]
        w = q[3] * y + q[4]
        fu = np.floor(u + f32(0.5))
        fv = np.floor(w + f32(0.5))
        inside = front & (fu >= f32(0)) & (fu < q[12]) & (fv >= f32(0)) & (fv < q[13])
    keep = np.zeros(len(a), bool)
    idx = np.flatnonzero(inside)
    keep[idx] = mask[fv[idx].astype(np.int64), fu[idx].astype(np.int64)]
    return keep


def classify_blocks(silhouettes, cameras, origin, edge: float, shape, *, block: int = 4,
                    margin_px: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """Blocks of ``block``^3 voxels that every view keeps whole, and blocks some view carves
    whole: (full, empty), each (bx, by, bz) bool.

    A block's voxel centres lie in the box between its lattice corners (voxel ``block * b``
    to ``block * (b + 1)`` on each axis); where all eight corners are in front of a camera,
    the box projects inside the rectangle of its corners' pixels (grown by ``margin_px``,
    float64 :meth:`~hairgraph.nodes.types.Camera.project`). No silhouette pixel of the
    rectangle inside the frame: the view carves the whole block; the rectangle inside the
    frame and all silhouette: the view keeps it whole. Blocks neither full nor empty are
    carved voxel by voxel. The margin covers the float32 rounding of the voxel test and
    the bending of straight lines by lens distortion across a block (with a calibration
    whose distortion stays monotonic over the frame).
    """
    nb = tuple(-(-n // block) for n in shape)
    axes = [origin[a] + edge * block * np.arange(nb[a] + 1, dtype=np.float64) for a in range(3)]
    full = np.ones(nb, bool)
    empty = np.zeros(nb, bool)
    corners = [(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)]

    def over_corners(values, reduce):
        g = values.reshape(nb[0] + 1, nb[1] + 1, nb[2] + 1)
        parts = [g[a:a + nb[0], b:b + nb[1], c:c + nb[2]] for a, b, c in corners]
        return reduce.reduce(np.stack(parts), axis=0)

    for cam, sil in zip(cameras, silhouettes):
        h, w = sil.shape
        u, v, z = _project_lattice(cam, axes)
        front = over_corners(z > 1.0, np.logical_and) & over_corners(np.isfinite(u) & np.isfinite(v),
                                                                        np.logical_and)
        u0 = np.floor(over_corners(u, np.fmin) - margin_px + 0.5)
        u1 = np.floor(over_corners(u, np.fmax) + margin_px + 0.5)
        v0 = np.floor(over_corners(v, np.fmin) - margin_px + 0.5)
        v1 = np.floor(over_corners(v, np.fmax) + margin_px + 0.5)
        inside = front & (u0 >= 0) & (u1 <= w - 1) & (v0 >= 0) & (v1 <= h - 1)
        c0 = np.clip(np.nan_to_num(u0, nan=0), 0, w).astype(np.int64)
        c1 = np.clip(np.nan_to_num(u1, nan=-1), -1, w - 1).astype(np.int64) + 1
        r0 = np.clip(np.nan_to_num(v0, nan=0), 0, h).astype(np.int64)
        r1 = np.clip(np.nan_to_num(v1, nan=-1), -1, h - 1).astype(np.int64) + 1
        c1, r1 = np.maximum(c1, c0), np.maximum(r1, r0)
        area = (r1 - r0) * (c1 - c0)
        # a summed-area table over the silhouette's bounding rectangle (outside it: no pixel)
        rows, cols = np.flatnonzero(sil.any(axis=1)), np.flatnonzero(sil.any(axis=0))
        ra, rb, ca, cb = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        table = np.zeros((rb - ra + 1, cb - ca + 1), np.int32)
        np.cumsum(np.cumsum(sil[ra:rb, ca:cb], axis=0, dtype=np.int32), axis=1, out=table[1:, 1:])
        r0, r1 = np.clip(r0 - ra, 0, rb - ra), np.clip(r1 - ra, 0, rb - ra)
        c0, c1 = np.clip(c0 - ca, 0, cb - ca), np.clip(c1 - ca, 0, cb - ca)
        count = (table[r1, c1].astype(np.int64) - table[r0, c1] - table[r1, c0] + table[r0, c0])
        empty |= front & (count == 0)
        full &= inside & (count == area)
    full &= ~empty
    return full, empty


def _project_lattice(camera: Camera, axes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels (u, v) and depth z (float64, flat) of the lattice ``axes[0] x axes[1] x
    axes[2]`` (ij order), as :meth:`Camera.project` computes them, by broadcasting per axis
    (no matrix product: BLAS threads only cost time on a busy machine here)."""
    R, t = camera.R, camera.t
    xc = [(R[r, 0] * axes[0])[:, None, None] + (R[r, 1] * axes[1])[None, :, None]
          + (R[r, 2] * axes[2] + t[r])[None, None, :] for r in range(3)]
    with np.errstate(all="ignore"):
        x, y = (xc[0] / xc[2]).reshape(-1), (xc[1] / xc[2]).reshape(-1)
        d = np.zeros(5)
        dist = np.asarray(camera.dist, np.float64).reshape(-1)
        d[:len(dist)] = dist
        if np.any(d):
            k1, k2, p1, p2, k3 = d
            r2 = x * x + y * y
            radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
            x, y = (x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                    y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)
        K = camera.K
        u = K[0, 0] * x + K[0, 1] * y + K[0, 2]
        v = K[1, 1] * y + K[1, 2]
    z = xc[2].reshape(-1)
    u[~(z > 0)] = np.nan
    v[~(z > 0)] = np.nan
    return u, v, z


def _block_voxels(mask: np.ndarray, block: int, shape) -> np.ndarray:
    """Flat indices (int64, ascending) of the grid voxels in the blocks ``mask`` marks."""
    nx, ny, nz = shape
    b = np.argwhere(mask)
    off = np.indices((block,) * 3).reshape(3, -1).T
    v = (b[:, None, :] * block + off[None, :, :]).reshape(-1, 3)
    v = v[(v[:, 0] < nx) & (v[:, 1] < ny) & (v[:, 2] < nz)]
    return np.sort((v[:, 0] * ny + v[:, 1]) * nz + v[:, 2])


def _fill_blocks(occ: np.ndarray, full: np.ndarray, block: int) -> None:
    nx, ny, nz = occ.shape
    up = np.repeat(np.repeat(np.repeat(full, block, 0), block, 1), block, 2)
    occ |= up[:nx, :ny, :nz]


def carve_numpy(silhouettes, cameras, origin, edge: float, shape, *, block: int = 4,
                chunk_voxels: int = 1 << 21) -> np.ndarray:
    """The NumPy reference of the carving: occupancy (nx, ny, nz) bool.

    A voxel is kept when its centre projects in front of each camera, inside its frame,
    onto a True pixel of its silhouette (the pixel whose centre is nearest, in float32 as
    visual_hull.cl computes it). With ``block`` > 1, :func:`classify_blocks` first settles
    the blocks every view keeps whole or some view carves whole, and only the others are
    tested voxel by voxel (the same voxels come out: ``block=0`` tests every voxel). Works
    through chunks of ``chunk_voxels`` voxels, projecting in each view only the voxels
    every earlier view kept.

    Examples
    --------
    >>> occ = carve_numpy(sil, cams, origin, 1.0, shape)  # doctest: +SKIP
    """
    nx, ny, nz = shape
    origin = np.asarray(origin, np.float64)
    A, B, C = _tables(cameras, origin, edge, shape)
    Q = [_camera_constants(c) for c in cameras]
    masks = [np.ascontiguousarray(s, bool) for s in silhouettes]
    occ = np.zeros(shape, bool)
    flat = occ.reshape(-1)
    if block > 1:
        full, empty = classify_blocks(masks, cameras, origin, edge, shape, block=block)
        _fill_blocks(occ, full, block)
        todo = _block_voxels(~full & ~empty, block, shape)
    else:
        todo = None
    n = len(todo) if todo is not None else flat.size
    for s0 in range(0, n, chunk_voxels):
        alive = todo[s0:s0 + chunk_voxels] if todo is not None else np.arange(s0, min(n, s0 + chunk_voxels))
        for v in range(len(cameras)):
            if not len(alive):
                break
            i = alive // (ny * nz)
            j = (alive // nz) % ny
            k = alive % nz
            alive = alive[_project_keep(A[v][i], B[v][j], C[v][k], Q[v], masks[v])]
        flat[alive] = True
    return occ


def carve_opencl(silhouettes, cameras, origin, edge: float, shape, *, block: int = 4) -> np.ndarray:
    """The OpenCL kernel of the carving (visual_hull.cl), equal to :func:`carve_numpy`:
    one work-item per voxel the block test (:func:`classify_blocks`) left open (``block``
    > 1; on the 25 M voxel grid of benchmarks/bench_visual_hull.py about 2.5 times faster
    than testing them all), or per voxel of the grid (``block=0``)."""
    import pyopencl as cl

    from .. import _opencl

    queue = _opencl.get_queue()
    if queue is None:
        raise NodeError("shell.visual_hull: backend 'opencl' requested but no OpenCL device is available",
                        input="backend")
    nx, ny, nz = shape
    origin = np.asarray(origin, np.float64)
    A, B, C = _tables(cameras, origin, edge, shape)
    Q = np.stack([_camera_constants(c) for c in cameras]).astype(np.float32)
    sizes = [s.size for s in silhouettes]
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.uint64)
    masks = np.concatenate([np.ascontiguousarray(s, np.uint8).reshape(-1) for s in silhouettes])
    src = pathlib.Path(__file__).with_name("visual_hull.cl").read_text()
    prog = _opencl.build_program(src, ("-cl-fp32-correctly-rounded-divide-sqrt",))
    occ = np.zeros(shape, np.uint8)
    if block > 1:
        full, empty = classify_blocks(silhouettes, cameras, origin, edge, shape, block=block)
        todo = _block_voxels(~full & ~empty, block, shape).astype(np.uint32 if occ.size < 2 ** 32 else np.uint64)
    else:
        full, todo = None, None
    bufs = [_opencl.buffer(queue, x) for x in (A, B, C, Q)]
    mbuf = _opencl.shared_buffer(queue, masks)
    obuf = _opencl.buffer(queue, offsets)
    dst = _opencl.shared_buffer(queue, occ, writable=True)
    common = (np.int32(len(cameras)), np.int32(nx), np.int32(ny), np.int32(nz))
    if todo is None:
        kernel = cl.Kernel(prog, "carve")
        kernel.set_args(*bufs, mbuf, obuf, *common, dst)
        cl.enqueue_nd_range_kernel(queue, kernel, (nz, ny, nx), None)
    elif len(todo):
        kernel = cl.Kernel(prog, "carve_list" if todo.dtype == np.uint32 else "carve_list64")
        ibuf = _opencl.buffer(queue, todo)
        kernel.set_args(*bufs, mbuf, obuf, *common, ibuf, np.uint64(len(todo)), dst)
        cl.enqueue_nd_range_kernel(queue, kernel, (len(todo),), None)
    _opencl.read_back(queue, dst, occ)
    out = occ.view(bool)
    if full is not None:
        _fill_blocks(out, full, block)
    return out


def carve(silhouettes, cameras, origin, edge: float, shape, *, backend: str = "auto") -> np.ndarray:
    """Occupancy by :func:`carve_opencl` or :func:`carve_numpy` (both with the block test
    of 4^3 voxels first), which keep the same voxels (``backend``: auto, numpy, opencl;
    auto takes OpenCL where a device exists)."""
    from .._opencl import resolve_backend

    if resolve_backend(backend, "shell.visual_hull") == "opencl":
        return carve_opencl(silhouettes, cameras, origin, edge, shape)
    return carve_numpy(silhouettes, cameras, origin, edge, shape)


def is_watertight(faces: np.ndarray) -> bool:
    """Whether every edge of a triangle mesh is shared by exactly two faces, once in each
    direction (closed, manifold and consistently wound)."""
    f = np.asarray(faces, np.int64)
    if not len(f):
        return False
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = int(directed.max()) + 1
    code = directed[:, 0] * n + directed[:, 1]
    if len(np.unique(code)) != len(code):
        return False
    reverse = np.sort(directed[:, 1] * n + directed[:, 0])
    return bool(np.array_equal(np.sort(code), reverse))


def hull_mesh(grid: HullGrid, *, blur: float = 1.0, smooth: int = 10, mesh_step: int = 2) -> Mesh:
    """A watertight, outward-wound mesh of a carved grid's largest connected part.

    Parameters
    ----------
    grid : HullGrid
        The carved occupancy.
    blur : float
        Gaussian sigma (voxels) applied to the occupancy before marching cubes at level 0.5:
        rounds off the voxel staircase (0: none).
    smooth : int
        Taubin smoothing steps (pymeshlab; lambda 0.5, mu -0.53: smooths without shrinking).
    mesh_step : int
        Marching cubes samples every ``mesh_step`` voxels (1: every voxel; 2: a quarter of
        the triangles, edges of about 2 voxels).

    Returns
    -------
    Mesh
        Closed, manifold, wound outward (positive signed volume), in mm.

    Examples
    --------
    >>> mesh = hull_mesh(HullGrid(occ, origin, 1.0))  # doctest: +SKIP
    """
    from scipy import ndimage
    from skimage.measure import marching_cubes

    from .._meshlab import meshlab_lock
    from ..mesh import mesh_from_arrays

    occ = np.asarray(grid.occupancy, bool)
    labels, n = ndimage.label(occ)
    if n == 0:
        raise NodeError("the visual hull is empty: no voxel projects inside every view's silhouette (a camera pose "
                        "or a mask is wrong)", input="capture")
    if n > 1:
        sizes = np.bincount(labels.reshape(-1))
        sizes[0] = 0
        occ = labels == int(np.argmax(sizes))
    del labels
    # crop to the part, pad with empty voxels so that the surface closes
    nz = [np.flatnonzero(occ.any(axis=tuple(b for b in range(3) if b != a))) for a in range(3)]
    lo = np.array([x[0] for x in nz])
    hi = np.array([x[-1] for x in nz]) + 1
    pad = 2 + int(np.ceil(3 * blur))
    vol = np.zeros(tuple(hi - lo + 2 * pad), np.float32)
    vol[pad:-pad, pad:-pad, pad:-pad] = occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
    if blur > 0:
        vol = ndimage.gaussian_filter(vol, sigma=float(blur))
    if not vol.max() > 0.5:
        raise NodeError("the visual hull is thinner than its smoothing: use a smaller voxel_size or blur",
                        input="capture")
    verts, faces, _, _ = marching_cubes(vol, level=0.5, spacing=(grid.edge,) * 3, step_size=int(mesh_step),
                                        allow_degenerate=False)
    verts = verts.astype(np.float64) + (np.asarray(grid.origin, np.float64) + (lo - pad) * grid.edge)
    faces = faces.astype(np.int64)
    import pymeshlab

    with meshlab_lock:
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=verts, face_matrix=faces.astype(np.int32)))
        ms.meshing_remove_duplicate_vertices()
        ms.meshing_remove_unreferenced_vertices()
        if smooth > 0:
            ms.apply_coord_taubin_smoothing(lambda_=0.5, mu=-0.53, stepsmoothnum=int(smooth))
        m = ms.current_mesh()
        verts = np.asarray(m.vertex_matrix(), np.float64)
        faces = np.asarray(m.face_matrix(), np.int64)
    tri = verts[faces]
    if np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() < 0:
        faces = faces[:, ::-1]
    return mesh_from_arrays(verts, faces.astype(np.int32))


def grow_silhouettes(silhouettes, cameras, center, grow_mm: float) -> list[np.ndarray]:
    """Each silhouette dilated by ``grow_mm`` at the subject: a disc of ``grow_mm * fx / z``
    pixels, z the depth of ``center`` in that view (OpenCV ``dilate``)."""
    import cv2

    out = []
    for sil, cam in zip(silhouettes, cameras):
        z = float(cam.to_camera(np.asarray(center, np.float64)[None])[0, 2])
        r = int(round(grow_mm * cam.K[0, 0] / max(z, 1e-6)))
        if r < 1:
            out.append(sil)
            continue
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        out.append(cv2.dilate(np.ascontiguousarray(sil, np.uint8), disc).astype(bool))
    return out


def _culprit(silhouettes, cams, names, lo, hi) -> str:
    """Which view empties the hull: the one without which a coarse hull (about 64^3 voxels)
    keeps the most."""
    edge = float(np.max(np.asarray(hi) - np.asarray(lo))) / 64.0
    origin, shape = hull_grid(lo, hi, max(edge, 1e-3))
    kept = []
    for i in range(len(cams)):
        others = [j for j in range(len(cams)) if j != i]
        occ = carve_numpy([silhouettes[j] for j in others], [cams[j] for j in others], origin, edge, shape)
        kept.append(int(occ.sum()))
    if len(cams) > 2 and max(kept) > 0 and sorted(kept)[-2] < max(kept) / 4:
        return (f"without view {names[int(np.argmax(kept))]!r} the others keep {max(kept)} voxels of "
                f"{edge:.1f} mm: its camera or its mask is wrong")
    return "a camera pose or a mask is wrong"


def visual_hull_mesh(capture: Capture, *, voxel_size: float = 1.0, use_head: bool = True, grow: float = 0.0,
                     blur: float = 1.0, smooth: int = 10, mesh_step: int = 2, backend: str = "auto",
                     silhouettes=None, log=None, check_memory=None) -> tuple[Mesh, HullGrid]:
    """The visual hull of a capture: (mesh, carved grid). See ``shell.visual_hull``.

    ``silhouettes`` (one (H, W) bool array per view) replaces :func:`view_silhouettes`;
    ``grow`` (mm) dilates them first (:func:`grow_silhouettes`, about the bounds' centre).
    ``check_memory(nbytes, what=...)`` is called before the grid is allocated.

    Examples
    --------
    >>> mesh, grid = visual_hull_mesh(capture, voxel_size=2.0)  # doctest: +SKIP
    """
    views = capture.views
    if len(views) < 2:
        raise NodeError(f"the visual hull needs at least 2 views, the capture has {len(views)}", input="capture")
    if silhouettes is None:
        silhouettes = view_silhouettes(capture, use_head=use_head, log=log)
    cams = [v.camera for v in views]
    lo, hi = hull_bounds(cams, silhouettes, names=[v.name for v in views])
    if grow > 0:
        silhouettes = grow_silhouettes(silhouettes, cams, 0.5 * (lo + hi), grow)
        lo, hi = hull_bounds(cams, silhouettes, names=[v.name for v in views])
    origin, shape = hull_grid(lo, hi, voxel_size)
    n = int(np.prod(shape, dtype=np.int64))
    if check_memory is not None:
        check_memory(n * 10.0, what=f"a visual hull grid of {' x '.join(map(str, shape))} voxels of {voxel_size:g} mm")
    if log is not None:
        log.info("visual hull: %d views, grid %s at %g mm over [%s] - [%s] mm", len(views),
                 " x ".join(map(str, shape)), voxel_size, ", ".join(f"{x:.0f}" for x in lo),
                 ", ".join(f"{x:.0f}" for x in hi))
    occ = carve(silhouettes, cams, origin, voxel_size, shape, backend=backend)
    if not occ.any():
        raise NodeError(f"the visual hull is empty: no voxel projects inside every view's silhouette; "
                        f"{_culprit(silhouettes, cams, [v.name for v in views], lo, hi)}", input="capture")
    grid = HullGrid(occ, origin, float(voxel_size))
    if log is not None:
        log.info("visual hull: %d of %d voxels kept (%.1f cm^3)", int(occ.sum()), n,
                 occ.sum() * voxel_size ** 3 / 1000.0)
    return hull_mesh(grid, blur=blur, smooth=smooth, mesh_step=mesh_step), grid
