"""Inside tests for triangle meshes: hole capping, scanline-parity voxelisation, points.

Both tests cast rays along +Z and count how many triangles each ray crosses above the
query (odd = inside). Parity ignores the winding, so inward-wound or inconsistently wound
meshes work. Open meshes (a head scanned without the neck or the eyes) are closed first:
every boundary loop is capped with a fan of triangles to the loop's centroid
(:func:`capped_triangles`), which closes the opening with a cone whatever the loop's
shape (for a neck opening: a shallow cone across the neck). Rays are shifted by a tiny irrational fraction of a
voxel, so a ray through a vertex or along an edge (mesh vertices on grid positions are
common in synthetic data) has probability zero.
"""

from __future__ import annotations

import os

import numpy as np

from ..types import Mesh

__all__ = ["capped_triangles", "voxelize_solid", "inside_mesh"]

# Ray offset in grid units: irrational-looking, far below any tolerance a user cares about.
_RAY_SHIFT = np.array([1.2345678912e-5 * np.sqrt(2.0), 0.98765432198e-5 * np.sqrt(3.0)])


def _welded(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces with coincident vertices merged (STL-style meshes store every
    triangle's corners separately, which would make every edge look like a boundary)."""
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces, np.int64)
    if len(v) == 0:
        return v.reshape(0, 3), f.reshape(0, 3)
    scale = max(float(np.ptp(v, axis=0).max()), 1e-12)
    key = np.round(v / (scale * 1e-9)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    f = inverse.reshape(-1)[f]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return v[first], f[keep]


def _unwound_boundary_loops(f: np.ndarray) -> list[np.ndarray]:
    """Boundary loops (edges used by exactly one face) found by walking the boundary edges
    as an undirected graph, so that faces wound against their neighbours do not break a
    loop. :func:`hairgraph.nodes.mesh.boundary_loops` walks half-edges in the direction of
    their faces and gives up on such loops; parity needs every opening closed, and does not
    care which way a cap is wound."""
    if len(f) == 0:
        return []
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1).astype(np.int64)
    n = int(f.max()) + 1
    keys, counts = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    keys = keys[counts == 1]
    edges = np.stack([keys // n, keys % n], 1)
    neighbours: dict[int, list[int]] = {}
    for a, b in edges.tolist():
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    used: set[tuple[int, int]] = set()
    loops = []
    for a, b in edges.tolist():
        if (a, b) in used:
            continue
        used.add((a, b))
        loop, prev, cur = [a], a, b
        while cur != a:
            loop.append(cur)
            nxt = next((n for n in neighbours[cur] if (min(cur, n), max(cur, n)) not in used and n != prev), None)
            if nxt is None:
                nxt = next((n for n in neighbours[cur] if (min(cur, n), max(cur, n)) not in used), None)
            if nxt is None:
                break
            used.add((min(cur, nxt), max(cur, nxt)))
            prev, cur = cur, nxt
        if cur == a and len(loop) >= 3:
            loops.append(np.array(loop, np.int64))
    return loops


def capped_triangles(mesh: Mesh) -> np.ndarray:
    """The mesh's triangles (M', 3, 3) with every boundary loop capped by a fan.

    Each loop gets a new apex at its centroid and one triangle per boundary edge (their
    winding is arbitrary: parity does not use it). A closed mesh comes back as is.
    """
    v, f = _welded(mesh)
    tris = [v[f]]
    loops = _unwound_boundary_loops(f)
    for loop in loops:
        apex = v[loop].mean(axis=0)
        a, b = v[loop], v[np.roll(loop, -1)]
        tris.append(np.stack([np.broadcast_to(apex, a.shape), b, a], axis=1))
    return np.concatenate(tris) if tris else np.zeros((0, 3, 3))


def _projected(tris: np.ndarray, origin2: np.ndarray, cell: float, shift: np.ndarray):
    """Triangles projected to grid units of the XY plane, moved by ``-shift``, without the
    ones whose projection has no area: their XY corners (M, 3, 2) and, per triangle, the
    affine maps (M, 3, 3) from a ray position (x, y, 1) to the barycentric weights of
    corners b and c and to the crossing's z, and the highest z of each triangle."""
    p = (tris[:, :, :2] - origin2) / cell - shift
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    e1, e2 = b - a, c - a
    denom = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    ok = np.abs(denom) > 1e-14 * np.maximum(1.0, np.abs(p).max(axis=(1, 2))) ** 2
    p, a, e1, e2, denom, z = p[ok], a[ok], e1[ok], e2[ok], denom[ok], tris[ok, :, 2]
    # s = ((x - ax) e2y - e2x (y - ay)) / d ;  u = (e1x (y - ay) - (x - ax) e1y) / d
    sx, sy = e2[:, 1] / denom, -e2[:, 0] / denom
    ux, uy = -e1[:, 1] / denom, e1[:, 0] / denom
    s0 = -(sx * a[:, 0] + sy * a[:, 1])
    u0 = -(ux * a[:, 0] + uy * a[:, 1])
    dzb, dzc = z[:, 1] - z[:, 0], z[:, 2] - z[:, 0]
    maps = np.stack([np.stack([sx, sy, s0], 1), np.stack([ux, uy, u0], 1),
                     np.stack([dzb * sx + dzc * ux, dzb * sy + dzc * uy, z[:, 0] + dzb * s0 + dzc * u0], 1)], 1)
    return p, maps, z.max(axis=1)


def _hits(maps: np.ndarray, t: np.ndarray, qx: np.ndarray, qy: np.ndarray):
    """For candidate (triangle t, ray at grid position qx, qy) pairs: whether the ray
    crosses the triangle, and at which z."""
    m = maps[t]
    s = m[:, 0, 0] * qx + m[:, 0, 1] * qy + m[:, 0, 2]
    u = m[:, 1, 0] * qx + m[:, 1, 1] * qy + m[:, 1, 2]
    inside = (s >= 0) & (u >= 0) & (s + u <= 1)
    zhit = m[:, 2, 0] * qx + m[:, 2, 1] * qy + m[:, 2, 2]
    return inside, zhit


def _expand_boxes(lo: np.ndarray, hi: np.ndarray):
    """All integer cells (i, j) of each box [lo, hi] (inclusive, (M, 2) int): the box index
    of each cell and the cell coordinates."""
    n = np.maximum(hi - lo + 1, 0)
    count = n[:, 0] * n[:, 1]
    box = np.repeat(np.arange(len(lo)), count)
    local = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    nj = n[box, 1]
    return box, lo[box, 0] + local // nj, lo[box, 1] + local % nj


def voxelize_solid(mesh: Mesh, origin, edge: float, shape) -> np.ndarray:
    """Which voxel centres of a grid lie inside a mesh (scanline parity along Z).

    Parameters
    ----------
    mesh : Mesh
        A triangle mesh; open boundaries are capped first (:func:`capped_triangles`), the
        winding does not matter.
    origin : array_like, (3,)
        Centre of voxel (0, 0, 0) in mm.
    edge : float
        Voxel edge in mm.
    shape : tuple of 3 ints
        Grid shape (X, Y, Z); voxel (i, j, k) has its centre at ``origin + edge * (i, j, k)``.

    Returns
    -------
    ndarray of bool, shape ``shape``
        True where the voxel centre is inside.

    Notes
    -----
    Every triangle lists the Z-columns whose (x, y) fall inside its projection, and marks
    the first voxel above its crossing; a cumulative sum along Z then gives the crossing
    parity of every voxel at once, so the cost is O(triangles + columns hit + voxels).

    Examples
    --------
    >>> from hairgraph.nodes.types import Mesh
    >>> v = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 2]], float)
    >>> f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> voxelize_solid(Mesh(v, f, v), (0.25, 0.25, 0.25), 0.5, (4, 4, 4)).sum()
    np.int64(10)
    """
    origin = np.asarray(origin, np.float64)
    nx, ny, nz = (int(s) for s in shape)
    out = np.zeros((nx, ny, nz + 1), np.uint8)
    tris = capped_triangles(mesh)
    if len(tris) and nx and ny and nz:
        p, maps, _ = _projected(tris, origin[:2], edge, _RAY_SHIFT)  # rays at integer positions
        lo = np.clip(np.ceil(p.min(axis=1)), 0, [nx, ny]).astype(np.int64)
        hi = np.clip(np.floor(p.max(axis=1)), -1, [nx - 1, ny - 1]).astype(np.int64)
        t, i, j = _expand_boxes(lo, hi)
        inside, zhit = _hits(maps, t, i.astype(np.float64), j.astype(np.float64))
        i, j, zhit = i[inside], j[inside], zhit[inside]
        k = np.clip(np.ceil((zhit - origin[2]) / edge), 0, nz).astype(np.int64)
        flat, counts = np.unique((i * ny + j) * (nz + 1) + k, return_counts=True)
        out.reshape(-1)[flat] = (counts & 1).astype(np.uint8)
        np.cumsum(out, axis=2, dtype=np.uint8, out=out)
    return (out[:, :, :nz] & 1).astype(bool)


def inside_mesh(mesh: Mesh, points, *, chunk: int = 2_000_000, workers: int | None = None) -> np.ndarray:
    """Whether each point lies inside a mesh (ray parity along +Z; open boundaries capped).

    Parameters
    ----------
    mesh : Mesh
        A triangle mesh, closed or open (see :func:`capped_triangles`); any winding.
    points : array_like, (N, 3)
        Query points in mm.
    chunk : int
        Upper bound on (point, candidate triangle) pairs tested at once, per worker (memory).
    workers : int | None
        Threads the chunks are shared among (NumPy releases the GIL in the arithmetic);
        None: two, or one on a single CPU. The result does not depend on it.

    Returns
    -------
    ndarray of bool, (N,)

    Examples
    --------
    >>> from hairgraph.nodes.types import Mesh
    >>> v = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 2]], float)
    >>> f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> inside_mesh(Mesh(v, f, v), [[0.2, 0.2, 0.2], [1, 1, 1]]).tolist()
    [True, False]
    """
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    result = np.zeros(len(pts), bool)
    tris = capped_triangles(mesh)
    if len(tris) == 0 or len(pts) == 0:
        return result
    lo3 = np.minimum(tris.min(axis=(0, 1)), pts.min(axis=0))
    # bin the XY plane in cells about the size of a typical triangle
    ext = np.ptp(tris[:, :, :2], axis=1).max(axis=1)
    cell = max(float(np.median(ext)), 1e-9)
    p, maps, top = _projected(tris, lo3[:2], cell, np.zeros(2))
    lo = np.floor(p.min(axis=1)).astype(np.int64)
    hi = np.floor(p.max(axis=1)).astype(np.int64)
    q = (pts[:, :2] - lo3[:2]) / cell + _RAY_SHIFT
    qc = np.floor(q).astype(np.int64)
    ncell = int(max(hi[:, 1].max(), qc[:, 1].max())) + 1
    t, ci, cj = _expand_boxes(lo, hi)
    key = ci * ncell + cj
    order = np.argsort(key, kind="stable")
    key, t = key[order], t[order]
    qkey = qc[:, 0] * ncell + qc[:, 1]
    start = np.searchsorted(key, qkey, "left")
    stop = np.searchsorted(key, qkey, "right")
    n = stop - start
    bounds = np.concatenate([[0], np.cumsum(n)])
    chunks = []  # point ranges of at most ``chunk`` (point, triangle) pairs
    first = 0
    while first < len(pts):
        last = int(np.searchsorted(bounds, bounds[first] + max(chunk, 1), "right")) - 1
        last = min(max(last, first + 1), len(pts))
        chunks.append((first, last))
        first = last

    def one(first: int, last: int) -> None:  # each chunk writes its own rows
        sel = np.arange(first, last)
        cnt = n[sel]
        pid = np.repeat(sel, cnt)
        pair = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt) + np.repeat(start[sel], cnt)
        tt = t[pair]
        # only triangles reaching above the point can be crossed above it
        above = top[tt] > pts[pid, 2]
        pid, tt = pid[above], tt[above]
        inside, zhit = _hits(maps, tt, q[pid, 0], q[pid, 1])
        up = inside & (zhit > pts[pid, 2])
        result[sel] = (np.bincount(pid[up] - first, minlength=len(sel)) & 1).astype(bool)

    n_workers = min(workers if workers is not None else min(2, os.cpu_count() or 1), len(chunks))
    if n_workers > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=n_workers, thread_name_prefix="inside_mesh") as pool:
            for fut in [pool.submit(one, a, b) for a, b in chunks]:
                fut.result()
    else:
        for a, b in chunks:
            one(a, b)
    return result
