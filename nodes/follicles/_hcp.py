"""Follicles by hexagonal close packing (paper §5.1)."""

from __future__ import annotations

import numpy as np

from hairgraph import NodeError, check_memory
from hairgraph.nodes.types import Follicles, SurfaceRegion

from ._surface import interpolate_normals

__all__ = ["hcp_lattice", "hcp_points", "region_area"]

_SQRT3 = np.sqrt(3.0)
_LAYER = np.sqrt(2.0 / 3.0)  # distance between HCP layers, in sphere diameters


def _lattice_shape(lo: np.ndarray, hi: np.ndarray, spacing: float) -> tuple[int, int, int]:
    """(nx, ny, nz): sphere indices of :func:`hcp_lattice` along X, Y (layers) and Z."""
    r = 0.5 * spacing
    ny = int(np.ceil((hi[1] - lo[1]) / (_LAYER * spacing))) + 1
    nx = int(np.ceil((hi[0] - lo[0]) / spacing)) + 2
    nz = int(np.ceil((hi[2] - lo[2]) / (_SQRT3 * r))) + 2
    return nx, ny, nz


def _lattice_centres(i: np.ndarray, j: np.ndarray, k: np.ndarray, lo: np.ndarray, spacing: float) -> np.ndarray:
    """Centres (N, 3) of the spheres with indices (i, j, k) (one arithmetic for the whole
    lattice and for its parts, so both give the same bits)."""
    r = 0.5 * spacing
    x = (2 * i + ((j + k) % 2)) * r  # (Wikipedia's HCP coordinates, with its z as our Y)
    z = _SQRT3 * (j + (k % 2) / 3.0) * r
    y = _LAYER * spacing * k
    return np.stack([x, y, z], axis=1) + lo - [r, 0, r]


def hcp_lattice(lo: np.ndarray, hi: np.ndarray, spacing: float) -> np.ndarray:
    """Centres (N, 3) of spheres of diameter ``spacing`` in hexagonal close packing filling
    the box [lo, hi]; layers ABAB... stacked along Y (the head's up axis). Ordered by layer
    k, then i (X), then j (Z)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    nx, ny, nz = _lattice_shape(lo, hi, spacing)
    k, i, j = (a.ravel() for a in np.meshgrid(np.arange(ny), np.arange(nx), np.arange(nz), indexing="ij"))
    return _lattice_centres(i, j, k, lo, spacing)


def lattice_near(points: np.ndarray, lo: np.ndarray, hi: np.ndarray, spacing: float, reach: float,
                 *, chunk: int = 1 << 15) -> np.ndarray:
    """The spheres of :func:`hcp_lattice` (lo, hi, spacing) whose centres may lie within
    ``reach`` of any of ``points``: a superset of those that do, in the lattice's order, with
    the same bits; work and memory in proportion to the points, not to the box's volume.

    Parameters
    ----------
    points : (N, 3) array
        Points inside the box.
    lo, hi : (3,) arrays
        The lattice's box.
    spacing : float
        Sphere diameter.
    reach : float
        Distance from the points.

    Returns
    -------
    (M, 3) float64
        Sphere centres.
    """
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    nx, ny, nz = _lattice_shape(lo, hi, spacing)
    r = 0.5 * spacing
    p = np.asarray(points, np.float64) - lo + [r, 0.0, r]  # lattice frame: sphere (0, 0, 0) at the origin
    # x = (2i + (j + k) % 2) r, y = layer k, z = sqrt3 (j + (k % 2) / 3) r: per axis the cell,
    # and the rows' and layers' largest offset in cells, give each point's index range
    cell = np.array([spacing, _LAYER * spacing, _SQRT3 * r])
    shift = np.array([0.5, 0.0, 1.0 / 3.0])
    first = np.floor((p - reach) / cell - shift).astype(np.int64)
    width = (np.floor(2 * reach / cell + shift) + 2).astype(np.int64)
    box = np.stack(np.meshgrid(*(np.arange(w) for w in width), indexing="ij"), axis=-1).reshape(-1, 3)
    dims = np.array([nx, ny, nz])
    keys = []
    for a in range(0, len(p), chunk):
        # neighbouring points share their first index: each once
        f = np.clip(first[a:a + chunk], -width, dims) + width  # >= 0: a key per first index
        f = np.unique((f[:, 1] * (nx + 2 * width[0]) + f[:, 0]) * (nz + 2 * width[2]) + f[:, 2])
        f1, rest = np.divmod(f, (nx + 2 * width[0]) * (nz + 2 * width[2]))
        f0, f2 = np.divmod(rest, nz + 2 * width[2])
        f = np.stack([f0, f1, f2], axis=1) - width
        idx = (f[:, None, :] + box[None]).reshape(-1, 3)
        idx = idx[np.all((idx >= 0) & (idx < dims), axis=1)]
        keys.append(np.unique((idx[:, 1] * nx + idx[:, 0]) * nz + idx[:, 2]))
    key = np.unique(np.concatenate(keys)) if keys else np.zeros(0, np.int64)
    k, rest = np.divmod(key, nx * nz)
    i, j = np.divmod(rest, nz)
    return _lattice_centres(i, j, k, lo, spacing)


def region_area(region: SurfaceRegion) -> float:
    tri = region.mesh.vertices[region.mesh.faces[np.asarray(region.faces, bool)]]
    return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())


def hcp_bytes(tri: np.ndarray, step: float) -> float:
    """Peak bytes of :func:`hcp_points` (high side): the surface samples with their k-d tree
    (about 80 bytes a sample) and the lattice spheres near them (at most 8 a sample, float64
    centres queried against the samples: about 150 bytes a sphere)."""
    edge = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    m = np.maximum(1.0, np.ceil(edge / step))
    samples = float(np.sum((m + 1) * (m + 2) / 2)) + 4.0 * len(tri)
    return (80.0 + 8 * 150.0) * samples


def hcp_points(region: SurfaceRegion, spacing: float, *, input: str = "spacing") -> tuple[np.ndarray, np.ndarray]:
    """Follicle positions and normals for one spacing (see :func:`hcp` for the rule).
    Raises :class:`NodeError` naming ``input`` when the packing would exceed the memory
    budget (:func:`hairgraph.check_memory`)."""
    from scipy.spatial import cKDTree

    mesh = region.mesh
    inside = np.asarray(region.faces, bool)
    tri = mesh.vertices[mesh.faces[inside]]
    lo, hi = tri.reshape(-1, 3).min(axis=0) - spacing, tri.reshape(-1, 3).max(axis=0) + spacing
    step = max(0.5 * spacing, 1e-3)
    check_memory(hcp_bytes(tri, step), what=f"hexagonal packing at a spacing of {spacing:.4g} mm", input=input)
    touch = spacing / np.sqrt(6.0)  # half the layer distance: each surface point claimed once
    # cheap prefilter: near a densely sampled region surface, then exact distances. Only the
    # lattice's spheres near the samples are made: the whole box's lattice grows with the
    # count to the power 1.5, the surface's part in proportion to it
    samples = _surface_samples(tri, step)
    lattice = lattice_near(samples, lo, hi, spacing, touch + step)
    dist, _ = cKDTree(samples).query(lattice, distance_upper_bound=touch + step)
    near = lattice[np.isfinite(dist)]
    if len(near) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    from hairgraph.nodes.scalp import closest_points

    q, face, d = closest_points(mesh, near)
    keep = (d <= touch) & inside[face]
    return q[keep], interpolate_normals(mesh, face[keep], q[keep])


def _surface_samples(tri: np.ndarray, step: float) -> np.ndarray:
    """Points on triangles (T, 3, 3) no farther than ``step`` from any surface point."""
    edge = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    m = np.maximum(1, np.ceil(edge / step)).astype(np.int64)
    out = [tri.mean(axis=1), tri.reshape(-1, 3)]
    for level in np.unique(m):
        sel = tri[m == level]
        a, b = np.meshgrid(np.arange(level + 1), np.arange(level + 1), indexing="ij")
        ok = a + b <= level
        u, v = a[ok] / level, b[ok] / level
        w = 1 - u - v
        pts = (w[None, :, None] * sel[:, None, 0] + u[None, :, None] * sel[:, None, 1]
               + v[None, :, None] * sel[:, None, 2])
        out.append(pts.reshape(-1, 3))
    return np.concatenate(out)


def hcp_follicles(region: SurfaceRegion, spacing: float | None, count: int | None, log=None) -> Follicles:
    """Follicles packed hexagonally on a scalp region (the function behind ``follicles.hcp``).

    Parameters
    ----------
    region : SurfaceRegion
        The scalp faces to pack.
    spacing : float | None
        Follicle spacing, mm (used where ``count`` is None).
    count : int | None
        How many follicles (the spacing is searched for it; None: from ``spacing``).
    log : logging.Logger, optional
        Where the packing's figures are logged.

    Returns
    -------
    Follicles
        Positions on the region with its interpolated normals.
    """
    if not np.any(region.faces):
        raise NodeError("the follicle region has no faces", input="region")
    if count == 0:
        return Follicles(positions=np.zeros((0, 3), np.float32), normals=np.zeros((0, 3), np.float32),
                         ids=np.zeros(0, np.int32), layers=np.zeros(0, np.int32), distance=np.zeros(0, np.float32))
    if count is None:
        pos, nrm = hcp_points(region, float(spacing))
    else:
        area = region_area(region)
        s = np.sqrt(2.0 * area / (_SQRT3 * count))  # hexagonal packing of `count` on the area
        best = None
        for _ in range(8):  # count ~ 1 / s^2; a few secant-like updates
            pos, nrm = hcp_points(region, s, input="count")
            if best is None or abs(len(pos) - count) < abs(len(best[0]) - count) or \
                    (len(best[0]) < count <= len(pos)):
                best = (pos, nrm, s)
            if len(pos) >= count and len(pos) <= 1.01 * count:
                break
            s *= np.sqrt(max(len(pos), 1) / count) * (0.998 if len(pos) < count else 1.0)
        pos, nrm, s = best
        if len(pos) > count:  # drop the surplus evenly over the lattice order
            pos, nrm = pos[even_subset(len(pos), count)], nrm[even_subset(len(pos), count)]
        if log is not None:
            log.info("hcp: %d follicles at spacing %.4g mm (target count %d)", len(pos), s, count)
    if len(pos) == 0:
        raise NodeError("no lattice sphere touches the follicle region: spacing too large?", input="spacing")
    n = len(pos)
    return Follicles(positions=pos.astype(np.float32), normals=nrm.astype(np.float32),
                     ids=np.arange(n, dtype=np.int32), layers=np.zeros(n, np.int32),
                     distance=np.full(n, np.nan, np.float32))


def even_subset(n: int, k: int) -> np.ndarray:
    """k of n indices spread evenly (the dropped ones are spread too)."""
    drop = np.unique(np.floor((np.arange(n - k) + 0.5) * n / (n - k)).astype(np.int64))
    keep = np.ones(n, bool)
    keep[drop] = False
    idx = np.flatnonzero(keep)
    return idx[:k]
