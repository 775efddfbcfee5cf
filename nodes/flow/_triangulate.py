"""3D flow directions triangulated from several views (beyond the paper): the plane through each
camera ray and its 2D hair direction contains the 3D tangent; two planes meet in it."""

from __future__ import annotations

from typing import Annotated

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import Capture, FlowSamples, Mesh, Strokes2D

from ._lift import lift_view, stroke_directions, surface_normals

__all__ = ["triangulate_samples", "view_planes"]


def view_planes(origin: np.ndarray, ray: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Unit normals (N, 3) of the planes spanned by each view ray and a 3D direction whose
    projection is the sample's 2D direction (any such direction spans the same plane)."""
    m = np.cross(ray, direction)
    return m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-12)


def _pack(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    return np.stack([w * v[:, a] * v[:, b] for a, b in pairs], axis=1)


@node("flow.triangulate_samples", version=1)
def triangulate_samples(strokes: Strokes2D, capture: Capture, shell: Mesh, *,
                        radius: Annotated[float, Range(0.0, None, exclusive_min=True)] = 2.0,
                        min_angle: Annotated[float, Range(0.0, 90.0)] = 20.0,
                        min_cos: Annotated[float, Range(0.0, 1.0)] = 0.15,
                        window: Annotated[int, Range(1, 50)] = 4,
                        depth: Annotated[float, Range(0.0, None)] = 0.0,
                        ctx: Context) -> FlowSamples:
    """3D flow samples whose direction is triangulated where two or more views see the point.

    Parameters
    ----------
    strokes : Strokes2D
        Oriented strokes (root to tip, flow.orient_strokes) of the capture's views.
    capture : Capture
        Gives each view's camera.
    shell : Mesh
        The hair-shape model: where each sample lies (as flow.lift_to_shell).
    radius : float
        Samples of other views within this distance (mm, on the shell) see the same hair.
    min_angle : float
        The planes must differ by at least this much (degrees; in effect, the views' rays)
        for the intersection to count; else the sample keeps its tangent-plane direction.
    min_cos, window, depth : float, int, float
        As in flow.lift_to_shell.

    Returns
    -------
    FlowSamples
        The samples of flow.lift_to_shell (same positions and weights), each direction the
        3D line where its own view plane meets those of the other views nearby, signed as
        the tangent-plane direction; samples seen by one view only keep that direction.

    Notes
    -----
    Beyond the paper, which projects each view's 2D flow onto the shell's tangent plane: that
    is wrong wherever hair leaves the surface and is ill-conditioned for oblique views. The
    view plane of a sample (camera ray r, lifted direction d) has normal m = r x d / |r x d|;
    the tangent t is perpendicular to all planes of the samples that see the same hair:
    the eigenvector of the least eigenvalue of sum w m m^T over the sample (its own plane,
    once) and the other views' samples within ``radius`` (weights: their confidence). It is
    used where the middle eigenvalue is at least sin^2(min_angle) of the largest (two
    distinct planes). Use with ``depth`` where the shell stands off the hair, so that
    samples at one place see the same hair from every view.

    Examples
    --------
    >>> samples = triangulate_samples(oriented, capture, shell, radius=2.0)  # doctest: +SKIP
    """
    from scipy.spatial import cKDTree

    from hairgraph.nodes.render import rasterize_mesh

    if not strokes.oriented:
        raise NodeError("strokes are not oriented root to tip: run flow.orient_strokes first", input="strokes")
    names = {v.name: v for v in capture.views}
    mid, d2, stroke = stroke_directions(strokes, window=window)
    weights = np.asarray(strokes.weights, np.float64)
    pos, dirs, wts, planes, views = [], [], [], [], []
    for vi, name in enumerate(strokes.views):
        sel = np.flatnonzero(np.asarray(strokes.view_index)[stroke] == vi)
        if len(sel) == 0:
            continue
        if name not in names:
            raise NodeError(f"strokes name view {name!r}, which the capture does not have", input="strokes")
        cam = names[name].camera
        raster = rasterize_mesh(shell, cam)
        normal = surface_normals(shell, raster.face, raster.position)
        p, d, cos, kept = lift_view(cam, raster.position, normal, mid[sel], d2[sel], min_cos=min_cos, depth=depth)
        _, ray = cam.rays(mid[sel][kept])
        pos.append(p)
        dirs.append(d)
        wts.append(cos * weights[stroke[sel][kept]])
        planes.append(view_planes(np.zeros_like(ray), ray, d))
        views.append(np.full(len(p), vi))
        ctx.progress(vi + 1, len(strokes.views) + 1, f"view {name}")
    if not pos or sum(len(p) for p in pos) == 0:
        raise NodeError("no stroke lies on the shell in any view (cameras or shell misregistered?)", input="strokes")
    pos, dirs, wts = np.concatenate(pos), np.concatenate(dirs), np.concatenate(wts)
    planes, views = np.concatenate(planes), np.concatenate(views)
    n = len(pos)
    tensor = _pack(planes, wts)  # its own plane
    tree = cKDTree(pos)
    chunk = 20000
    for start in range(0, n, chunk):
        sub = cKDTree(pos[start:start + chunk])
        pairs = sub.sparse_distance_matrix(tree, radius, output_type="ndarray")
        i, j = pairs["i"], pairs["j"]
        other = views[start + i] != views[j]
        i, j = i[other], j[other]
        m = len(sub.data)
        packed = _pack(planes[j], wts[j])
        for c in range(6):
            tensor[start:start + m, c] += np.bincount(i, packed[:, c], m)
    t = np.empty((n, 3, 3))
    t[:, 0, 0], t[:, 1, 1], t[:, 2, 2] = tensor[:, 0], tensor[:, 1], tensor[:, 2]
    t[:, 0, 1] = t[:, 1, 0] = tensor[:, 3]
    t[:, 0, 2] = t[:, 2, 0] = tensor[:, 4]
    t[:, 1, 2] = t[:, 2, 1] = tensor[:, 5]
    vals, vecs = np.linalg.eigh(t)  # ascending
    line = vecs[:, :, 0]
    two_planes = vals[:, 1] >= np.sin(np.radians(min_angle)) ** 2 * np.maximum(vals[:, 2], 1e-300)
    line[np.einsum("ij,ij->i", line, dirs) < 0] *= -1
    out = np.where(two_planes[:, None], line, dirs)
    ctx.log.info("triangulated %d of %d samples (%.1f%%) from two or more views", int(two_planes.sum()), n,
                 100 * two_planes.mean())
    return FlowSamples(positions=pos.astype(np.float32), directions=out.astype(np.float32),
                       weights=wts.astype(np.float32))
