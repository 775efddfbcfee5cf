"""The hair shell (outer surface of a groom) and thread-like traces on it.

The shell is what the paper scans (§3): a closed surface around the hair and the scalp.
Here it is the morphological closing of the voxelised strands united with the head solid,
smoothed and meshed by marching cubes, so it encloses every strand point and the scalp.
Traces are its sections over the hair (horizontal, and sagittal over the top of the head),
like the paper's scanned threads, as polylines about 1 cm apart.
"""

from __future__ import annotations

import numpy as np

from ..types import Mesh, Strands

__all__ = ["hair_shell", "shell_traces", "ShellVolume"]


class ShellVolume:
    """The smoothed occupancy grid a shell was meshed from (level 0.5)."""

    def __init__(self, values: np.ndarray, origin: np.ndarray, edge: float) -> None:
        self.values = values
        self.origin = origin
        self.edge = edge


def _shell_volume(strands: Strands, head: Mesh, *, edge: float, closing: float, margin: float) -> ShellVolume:
    from scipy import ndimage

    from ..voxels import voxelize_solid

    pts = np.asarray(strands.points, np.float64)
    pad = closing + margin + 4 * edge
    lo = np.minimum(pts.min(axis=0), head.vertices.min(axis=0)) - pad
    hi = np.maximum(pts.max(axis=0), head.vertices.max(axis=0)) + pad
    shape = tuple(int(s) for s in np.ceil((hi - lo) / edge).astype(int) + 1)
    occ = np.zeros(shape, bool)
    # strand segments sampled at half a voxel, so no voxel along a strand is skipped
    a, b = strands.segments()
    seg_len = np.linalg.norm(b - a, axis=1)
    n_sub = int(np.clip(np.ceil(seg_len.max() / (0.5 * edge)), 1, 16)) if len(a) else 1
    for t in np.linspace(0.0, 1.0, n_sub + 1):
        idx = np.round((a + t * (b - a) - lo) / edge).astype(np.int64)
        occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    idx = np.round((pts - lo) / edge).astype(np.int64)
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    occ |= voxelize_solid(head, lo, edge, shape)
    # dilate by margin + closing, erode by closing: a closing that also grows by margin
    grow = ndimage.distance_transform_edt(~occ, sampling=edge) <= margin + closing
    solid = ndimage.distance_transform_edt(grow, sampling=edge) > closing
    solid = ndimage.binary_fill_holes(solid)
    values = ndimage.gaussian_filter(solid.astype(np.float32), sigma=1.0)
    return ShellVolume(values, lo, edge)


def hair_shell(strands: Strands, head: Mesh, *, edge: float = 2.0, closing: float = 8.0,
               margin: float = 3.0, triangles: int = 40000, volume: ShellVolume | None = None) -> Mesh:
    """A closed outward-facing mesh around all strands and the head.

    ``edge`` is the voxel size (mm), ``closing`` the radius (mm) of the morphological closing
    that bridges the gaps between strands, ``margin`` how far (mm) the shell stays outside
    the outermost strands.
    """
    from skimage.measure import marching_cubes

    from ..mesh import mesh_from_arrays
    from ._head import _decimate

    vol = volume or _shell_volume(strands, head, edge=edge, closing=closing, margin=margin)
    verts, faces, _, _ = marching_cubes(vol.values, level=0.5, spacing=(vol.edge,) * 3)
    verts = verts + vol.origin
    faces = faces.astype(np.int64)
    verts, faces = _decimate(verts, faces, triangles)
    v = verts[faces]
    if np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() < 0:
        faces = faces[:, ::-1]
    return mesh_from_arrays(verts, faces.astype(np.int32))


def shell_traces(volume: ShellVolume, strands: Strands, *, spacing: float = 10.0,
                 knot_spacing: float = 5.0, hair_distance: float = 6.0,
                 min_length: float = 30.0) -> tuple:
    """Threads on the shell over the hair, as (K, 3) polylines with points ``knot_spacing``
    mm apart: horizontal sections every ``spacing`` mm, and over the top of the head, where
    those lie far apart along the surface, sagittal sections (x = const) every ``spacing``
    mm. Only the parts with hair under them (within ``hair_distance`` mm of a strand point)
    are kept; arcs shorter than ``min_length`` mm are dropped."""
    from scipy.spatial import cKDTree

    pts = np.asarray(strands.points, np.float64)
    tree = cKDTree(pts[:: max(1, len(pts) // 400000)])
    top = pts[:, 1].max()
    traces = []
    # horizontal sections (axis 1), from the top down
    for y in np.arange(top - spacing / 2, pts[:, 1].min(), -spacing):
        traces += _sections(volume, 1, y, tree, hair_distance, knot_spacing, min_length, upward=False)
    # sagittal sections (axis 0) where the shell faces up
    for x in np.arange(np.ceil(pts[:, 0].min() / spacing) * spacing, pts[:, 0].max(), spacing):
        traces += _sections(volume, 0, x, tree, hair_distance, knot_spacing, min_length, upward=True)
    return tuple(traces)


def _sections(volume: ShellVolume, axis: int, level: float, tree, hair_distance: float,
              knot_spacing: float, min_length: float, *, upward: bool) -> list[np.ndarray]:
    """The contours of the shell in the plane ``axis = level``, cut to the hair-covered (and,
    when ``upward``, up-facing) parts."""
    from skimage.measure import find_contours

    vals = volume.values
    g = (level - volume.origin[axis]) / volume.edge
    j = int(np.floor(g))
    if j < 0 or j + 1 >= vals.shape[axis]:
        return []
    f = g - j
    section = (1 - f) * np.take(vals, j, axis=axis) + f * np.take(vals, j + 1, axis=axis)
    other = [k for k in range(3) if k != axis]
    if upward:
        grad_up = np.gradient(section, axis=0 if other[0] == 1 else 1)  # d/dy in the section
    out = []
    for contour in find_contours(section, 0.5):
        loop = np.empty((len(contour), 3))
        loop[:, axis] = level
        loop[:, other] = volume.origin[other] + contour * volume.edge
        keep = tree.query(loop, distance_upper_bound=hair_distance)[0] < hair_distance
        if upward:
            from scipy.ndimage import map_coordinates

            gy = map_coordinates(grad_up, contour.T, order=1)
            gall = np.hypot(*[map_coordinates(np.gradient(section, axis=a), contour.T, order=1) for a in (0, 1)])
            keep &= -gy > 0.6 * np.maximum(gall, 1e-9)  # outward normal (-grad) points up
        closed = np.allclose(loop[0], loop[-1])
        for arc in _runs(loop, keep, closed):
            arc = _resample(arc, knot_spacing)
            if len(arc) >= 2 and (len(arc) - 1) * knot_spacing >= min_length:
                out.append(arc)
    return out


def _runs(loop: np.ndarray, keep: np.ndarray, closed: bool) -> list[np.ndarray]:
    """Maximal runs of consecutive kept points (wrapping around a closed loop)."""
    if keep.all():
        return [loop]
    if not keep.any():
        return []
    if closed:
        start = int(np.argmin(keep))  # rotate so that the loop starts at a dropped point
        loop, keep = np.roll(loop[:-1], -start, axis=0), np.roll(keep[:-1], -start)
    edges = np.diff(np.r_[0, keep.astype(np.int8), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [loop[s:e] for s, e in zip(starts, ends)]


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < spacing:
        return points[[0, -1]] if len(points) > 1 else points
    t = np.arange(0.0, s[-1] + 1e-9, spacing)
    return np.stack([np.interp(t, s, points[:, k]) for k in range(3)], axis=1)
