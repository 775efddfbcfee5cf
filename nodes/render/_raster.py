"""A vectorised NumPy z-buffer rasteriser of triangle meshes through a :class:`Camera`.

Triangles are projected through the camera *with* its lens distortion (each vertex lands
where the photograph shows it; edges stay straight between the distorted vertices, which
is exact without distortion and a sub-pixel approximation with the mild distortion of real
lenses). Coverage is tested at pixel centres (integer coordinates, contracts.md).

Work is vectorised by binning: every triangle's pixel bounding box (split into tiles when
large) becomes one work item, items are grouped by their box size rounded up to a few
classes, and each group is evaluated as one dense (items x box pixels) array. Fragments are
resolved with one ``np.minimum.at`` on a packed (depth bits << 32 | face) int64 key, which
is order independent, so the result is deterministic.

The winning face's exact point is then found by intersecting each covered pixel's ray
(undistorted with the camera's model) with the face's plane, so ``position`` and
``depth`` are the true ray-surface intersection wherever the face is hit.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hairgraph.nodes.types import Camera, Mesh

__all__ = ["Raster", "rasterize_mesh", "pixel_rays"]

# Box size classes (pixels per side); a box is evaluated at the next class up, so the dense
# arrays waste at most (4/3)^2 of their work. Boxes above the largest class are tiled.
_SIZE_CLASSES = np.array([1, 2, 3, 4, 6, 8, 11, 16, 22, 32, 44, 64], np.int64)
_TILE = int(_SIZE_CLASSES[-1])
_CHUNK = 1 << 22  # candidate pixels evaluated per dense batch (memory bound, ~200 MB)
_NEAR = 1e-3  # mm; triangles with a vertex nearer than this are dropped (no near clipping)


class Raster(NamedTuple):
    """Per-pixel result of :func:`rasterize_mesh` (H x W arrays of the camera's image).

    depth : float32 camera-space z_c of the visible surface (mm), ``inf`` where no face.
    face : int32 index of the visible face, -1 where none.
    position : float32 (H, W, 3) world point of the visible surface, NaN where none.
    """

    depth: np.ndarray
    face: np.ndarray
    position: np.ndarray


def _work_items(bx0, by0, bx1, by1):
    """Split triangle boxes (inclusive integer pixel ranges) into tiles of at most _TILE per
    side. Returns (triangle index, x0, y0, w, h) arrays."""
    w = bx1 - bx0 + 1
    h = by1 - by0 + 1
    nx = (w + _TILE - 1) // _TILE
    ny = (h + _TILE - 1) // _TILE
    n = nx * ny
    tri = np.repeat(np.arange(len(w)), n)
    # position of each tile inside its triangle's tile grid
    first = np.repeat(np.cumsum(n) - n, n)
    k = np.arange(len(tri)) - first
    tx = k % nx[tri]
    ty = k // nx[tri]
    x0 = bx0[tri] + tx * _TILE
    y0 = by0[tri] + ty * _TILE
    tw = np.minimum(_TILE, bx1[tri] - x0 + 1)
    th = np.minimum(_TILE, by1[tri] - y0 + 1)
    return tri, x0, y0, tw, th


def pixel_rays(camera: Camera, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Camera-space ray directions (N, 3), z = 1, of pixels (u, v), lens distortion undone."""
    K = camera.K
    y = (np.asarray(v, np.float64) - K[1, 2]) / K[1, 1]
    x = (np.asarray(u, np.float64) - K[0, 2] - K[0, 1] * y) / K[0, 0]
    d = np.stack([x, y, np.ones_like(x)], axis=1)
    if camera.dist is not None and len(camera.dist) and np.any(camera.dist):
        from hairgraph.nodes.types import _undistort

        d[:, :2] = _undistort(d[:, :2], np.asarray(camera.dist, np.float64))
    return d


def rasterize_mesh(mesh: Mesh, camera: Camera) -> Raster:
    """Z-buffer rasterisation of a triangle mesh through a camera.

    Parameters
    ----------
    mesh : Mesh
        Triangles in world millimetres (either winding: no back-face culling, so open
        meshes and views from inside work).
    camera : Camera
        OpenCV camera; its ``width`` x ``height`` is the raster size.

    Returns
    -------
    Raster
        ``depth`` (H, W) float32 camera z (inf = background), ``face`` (H, W) int32
        (-1 = background), ``position`` (H, W, 3) float32 world points (NaN = background).

    Notes
    -----
    A pixel is covered by a triangle when its centre (integer coordinates) lies inside or
    on the edges of the projected triangle. Vertices are projected with the camera's
    distortion; depth and position are the exact intersection of the pixel's (undistorted)
    ray with the winning face's plane. Triangles with a vertex behind (or within 1e-3 mm
    of) the camera plane are skipped rather than clipped.

    Examples
    --------
    >>> import numpy as np
    >>> from hairgraph.nodes.types import Camera, Mesh
    >>> cam = Camera(np.array([[100., 0, 32], [0, 100., 24], [0, 0, 1]]), np.zeros(0),
    ...              np.eye(3), np.array([0., 0, 500]), 64, 48)
    >>> v = np.array([[-50., -50, 0], [50, -50, 0], [0, 50, 0]])
    >>> tri = Mesh(v, np.array([[0, 1, 2]], np.int32), np.tile([0., 0, 1], (3, 1)))
    >>> r = rasterize_mesh(tri, cam)
    >>> int(r.face[24, 32]), float(r.depth[24, 32])
    (0, 500.0)
    """
    W, H = int(camera.width), int(camera.height)
    depth_key = np.full(H * W, np.iinfo(np.int64).max, np.int64)
    verts = np.asarray(mesh.vertices, np.float64)
    faces = np.asarray(mesh.faces, np.int64).reshape(-1, 3)
    vc = camera.to_camera(verts)
    uv = camera.project(verts)
    z = vc[:, 2]

    fz = z[faces]
    fuv = uv[faces]  # (M, 3, 2)
    ok = np.all(fz > _NEAR, axis=1) & np.all(np.isfinite(fuv), axis=(1, 2))
    x = fuv[..., 0]
    y = fuv[..., 1]
    area = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    ok &= np.abs(area) > 1e-12
    bx0 = np.maximum(np.ceil(x.min(axis=1)), 0)
    by0 = np.maximum(np.ceil(y.min(axis=1)), 0)
    bx1 = np.minimum(np.floor(x.max(axis=1)), W - 1)
    by1 = np.minimum(np.floor(y.max(axis=1)), H - 1)
    with np.errstate(invalid="ignore"):
        ok &= (bx0 <= bx1) & (by0 <= by1)
    idx = np.flatnonzero(ok)

    if len(idx):
        X, Y = x[idx], y[idx]
        ia = 1.0 / area[idx]
        # barycentric weights and 1/z are affine in the pixel: w = a u + b v + c. Normalising
        # by the signed area makes weights inside non-negative for either winding.
        a0, b0 = -(Y[:, 2] - Y[:, 1]) * ia, (X[:, 2] - X[:, 1]) * ia
        c0 = -(a0 * X[:, 1] + b0 * Y[:, 1])
        a1, b1 = -(Y[:, 0] - Y[:, 2]) * ia, (X[:, 0] - X[:, 2]) * ia
        c1 = -(a1 * X[:, 2] + b1 * Y[:, 2])
        iz = 1.0 / fz[idx]
        # 1/z = w0/z0 + w1/z1 + (1 - w0 - w1)/z2
        az = a0 * (iz[:, 0] - iz[:, 2]) + a1 * (iz[:, 1] - iz[:, 2])
        bz = b0 * (iz[:, 0] - iz[:, 2]) + b1 * (iz[:, 1] - iz[:, 2])
        cz = c0 * (iz[:, 0] - iz[:, 2]) + c1 * (iz[:, 1] - iz[:, 2]) + iz[:, 2]
        tri, x0, y0, tw, th = _work_items(*(b[idx].astype(np.int64) for b in (bx0, by0, bx1, by1)))
        cw = _SIZE_CLASSES[np.searchsorted(_SIZE_CLASSES, tw)]
        ch = _SIZE_CLASSES[np.searchsorted(_SIZE_CLASSES, th)]
        # per work item: coefficients relative to the item's box origin, in float32 (the
        # local coordinates are small, so float32 keeps ~1e-6 of a pixel)
        def local(a, b, c):
            return (a[tri].astype(np.float32), b[tri].astype(np.float32),
                    (c[tri] + a[tri] * x0 + b[tri] * y0).astype(np.float32))
        e0, e1, ez = local(a0, b0, c0), local(a1, b1, c1), local(az, bz, cz)
        group = cw * 1000 + ch
        order = np.argsort(group, kind="stable")
        bounds = np.flatnonzero(np.diff(group[order])) + 1
        for sel in np.split(order, bounds):
            gw, gh = int(cw[sel[0]]), int(ch[sel[0]])
            per = max(1, _CHUNK // (gw * gh))
            gx = np.tile(np.arange(gw, dtype=np.float32), gh)
            gy = np.repeat(np.arange(gh, dtype=np.float32), gw)
            for s in range(0, len(sel), per):
                it = sel[s:s + per]
                w0 = e0[0][it, None] * gx + e0[1][it, None] * gy + e0[2][it, None]
                w1 = e1[0][it, None] * gx + e1[1][it, None] * gy + e1[2][it, None]
                inside = (w0 >= 0) & (w1 >= 0) & (w0 + w1 <= 1)
                inside &= (gx < tw[it, None]) & (gy < th[it, None])
                rows, cols = np.nonzero(inside)
                if not len(rows):
                    continue
                itr = it[rows]
                lx, ly = gx[cols], gy[cols]
                recip = ez[0][itr] * lx + ez[1][itr] * ly + ez[2][itr]
                dz = (1.0 / recip).astype(np.float32)
                key = (dz.view(np.int32).astype(np.int64) << 32) | idx[tri[itr]]
                pix = (y0[itr] + ly.astype(np.int64)) * W + x0[itr] + lx.astype(np.int64)
                np.minimum.at(depth_key, pix, key)

    hit = depth_key != np.iinfo(np.int64).max
    face = np.full(H * W, -1, np.int32)
    face[hit] = (depth_key[hit] & 0xFFFFFFFF).astype(np.int32)
    depth = np.full(H * W, np.inf, np.float32)
    position = np.full((H * W, 3), np.nan, np.float32)
    pix = np.flatnonzero(hit)
    if len(pix):
        f = face[pix].astype(np.int64)
        rays = pixel_rays(camera, pix % W, pix // W)
        # face plane in camera space: n . X = n . V0
        tv = vc[faces]
        n = np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])
        offset = np.einsum("ij,ij->i", n, tv[:, 0])
        denom = np.einsum("ij,ij->i", n[f], rays)
        with np.errstate(divide="ignore", invalid="ignore"):
            zc = offset[f] / denom
        # grazing faces: keep the interpolated depth
        interp = (depth_key[pix] >> 32).astype(np.int32).view(np.float32).astype(np.float64)
        bad = ~np.isfinite(zc) | (zc <= 0) | (np.abs(zc - interp) > 0.05 * interp + 1.0)
        zc[bad] = interp[bad]
        xc = rays * zc[:, None]
        depth[pix] = zc.astype(np.float32)
        # R^T (x_c - t) per row; einsum because BLAS is slow on tall (N, 3) products under load
        position[pix] = np.einsum("ij,jk->ik", xc - camera.t, camera.R).astype(np.float32)
    return Raster(depth.reshape(H, W), face.reshape(H, W), position.reshape(H, W, 3))
