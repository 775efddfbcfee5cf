"""2D strokes onto the shell: 3D flow samples (paper §4.2, last paragraph)."""

from __future__ import annotations

from typing import Annotated

import numpy as np

from hairgraph import Context, NodeError, Range, node
from hairgraph.nodes.types import Camera, Capture, FlowSamples, Mesh, Strokes2D

__all__ = ["lift_to_shell", "lift_view", "stroke_directions", "surface_normals"]


def surface_normals(mesh: Mesh, face: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Smooth unit normals (..., 3) at surface points of ``mesh`` (vertex normals interpolated
    in the face each point lies on; zero where ``face`` is -1)."""
    from hairgraph.nodes.follicles import interpolate_normals

    out = np.zeros(face.shape + (3,))
    hit = face >= 0
    out[hit] = interpolate_normals(mesh, face[hit], position[hit].astype(np.float64))
    return out


def stroke_directions(strokes: Strokes2D, *, window: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One 2D sample per stroke segment: its midpoint (Q, 2), its direction (Q, 2) measured
    over +-``window`` points along the stroke (pixel chains turn in 45-degree steps, so a
    longer baseline gives a truer angle) and the index of its stroke (Q,)."""
    pts = np.asarray(strokes.points, np.float64)
    counts = np.asarray(strokes.counts, np.int64)
    off = np.concatenate([[0], np.cumsum(counts)])
    nseg = np.maximum(counts - 1, 0)
    stroke = np.repeat(np.arange(len(counts)), nseg)
    seg_off = np.concatenate([[0], np.cumsum(nseg)])
    i = off[stroke] + (np.arange(seg_off[-1]) - seg_off[stroke])  # first point of each segment
    first, last = off[stroke], off[stroke + 1] - 1
    mid = 0.5 * (pts[i] + pts[i + 1])
    j0 = np.maximum(i - window, first)
    j1 = np.minimum(i + 1 + window, last)
    return mid, pts[j1] - pts[j0], stroke


def lift_view(camera: Camera, position: np.ndarray, normal: np.ndarray, uv: np.ndarray, dir2d: np.ndarray,
              *, min_cos: float = 0.15, depth: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Lift 2D samples of one view onto the visible surface.

    ``position`` (H, W, 3) and ``normal`` (H, W, 3) are the visible surface point and its
    unit normal per pixel (NaN / zero where none, e.g. from a rasterised position buffer).
    Each sample at pixel ``uv`` with 2D direction ``dir2d`` becomes the surface point seen
    through that pixel (the ray through the exact sub-pixel position intersected with the
    tangent plane of the pixel's surface point) and the tangent-plane vector whose projection
    has the 2D direction. With ``depth`` > 0 the ray meets that tangent plane moved ``depth``
    mm inward (where the hair under a shell that stands off it is seen) and the position is
    the point ``depth`` straight above it (along the normal), near the shell. Returns positions (Q', 3), unit directions (Q', 3), cosines between
    the view ray and the normal (Q',) and the indices of the kept samples (Q',).
    """
    h, w = position.shape[:2]
    uv = np.asarray(uv, np.float64)
    px = np.rint(uv).astype(np.int64)
    inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    keep = np.flatnonzero(inside)
    p0 = position[px[keep, 1], px[keep, 0]].astype(np.float64)
    n = normal[px[keep, 1], px[keep, 0]].astype(np.float64)
    hit = np.all(np.isfinite(p0), axis=1) & (np.linalg.norm(n, axis=1) > 0.5)
    keep, p0, n = keep[hit], p0[hit], n[hit]
    origin, ray = camera.rays(uv[keep])
    denom = (ray * n).sum(axis=1)
    cos = np.abs(denom)
    good = cos >= max(min_cos, 1e-6)
    keep, p0, n, origin, ray, denom, cos = keep[good], p0[good], n[good], origin[good], ray[good], denom[good], cos[good]
    t = ((p0 - origin) * n).sum(axis=1) / denom
    p = origin + t[:, None] * ray
    at = p  # where the direction is measured: the point the ray sees
    if depth:
        # the hair is seen ``depth`` below the shell: its point along the ray, back up the normal
        at = origin + (t - depth / denom)[:, None] * ray  # denom < 0: the ray goes in
        p = at + depth * n
    # tangent basis e1, e2 and the projection's Jacobian on it (finite differences through
    # the camera, so lens distortion is included)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(n, e1)
    step = 1e-3 * np.maximum(np.abs(t), 1.0)[:, None]  # mm, relative to the distance
    base = camera.project(at)
    d1 = (camera.project(at + step * e1) - base) / step
    d2 = (camera.project(at + step * e2) - base) / step
    M = np.stack([d1, d2], axis=2)  # (Q, 2 pixel, 2 tangent)
    d = np.asarray(dir2d, np.float64)[keep]
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    ok = np.abs(det) > 1e-12
    a = np.where(ok, (M[:, 1, 1] * d[:, 0] - M[:, 0, 1] * d[:, 1]) / np.where(ok, det, 1), 0)
    b = np.where(ok, (M[:, 0, 0] * d[:, 1] - M[:, 1, 0] * d[:, 0]) / np.where(ok, det, 1), 0)
    v = a[:, None] * e1 + b[:, None] * e2
    length = np.linalg.norm(v, axis=1)
    ok &= length > 0
    return p[ok], v[ok] / length[ok, None], cos[ok], keep[ok]


@node("flow.lift_to_shell", version=2)
def lift_to_shell(strokes: Strokes2D, capture: Capture, shell: Mesh, *,
                  min_cos: Annotated[float, Range(0.0, 1.0)] = 0.15,
                  window: Annotated[int, Range(1, 50)] = 4,
                  depth: Annotated[float, Range(0.0, None)] = 0.0,
                  ctx: Context) -> FlowSamples:
    """Oriented 2D strokes of every view become 3D flow samples on the shell.

    Parameters
    ----------
    strokes : Strokes2D
        Oriented strokes (root to tip, flow.orient_strokes) of the capture's views.
    capture : Capture
        Gives each view's camera.
    shell : Mesh
        The hair-shape model; only the surface each camera sees receives samples.
    min_cos : float
        Samples where the view ray meets the surface more obliquely than this cosine are
        dropped (their 3D direction is ill-conditioned).
    window : int
        Each segment's direction is measured over +-window stroke points.
    depth : float
        How far below the shell the visible hair lies, mm (0: on the shell, the paper). A
        shell that stands off the hair (a padded scan, a closed voxel hull) makes each view
        see the hair at a point shifted sideways along its ray; with ``depth`` the sample is
        placed on the shell straight above the hair point the ray reaches ``depth`` mm
        inside, so the views agree where they see the same hair.

    Returns
    -------
    FlowSamples
        One sample per stroke segment that hits the shell: position on the shell, unit 3D
        direction root to tip in the tangent plane, weight = stroke weight x |cos| of the
        viewing angle. The samples of all views are concatenated (eq 6 averages them).

    Notes
    -----
    Paper §4.2: the flow estimated in the photographs is projected onto the hair-shape model.
    The visible shell point per pixel comes from the rasterised position buffer
    (render.rasterize_mesh); the 3D direction is the tangent-plane vector t with J t parallel
    to the 2D direction, J the Jacobian of the camera projection at that point.

    Examples
    --------
    >>> samples = lift_to_shell(oriented, capture, shell)  # doctest: +SKIP
    """
    from hairgraph.nodes.render import rasterize_mesh

    if not strokes.oriented:
        raise NodeError("strokes are not oriented root to tip: run flow.orient_strokes first", input="strokes")
    names = {v.name: v for v in capture.views}
    mid, d2, stroke = stroke_directions(strokes, window=window)
    out_p, out_d, out_w = [], [], []
    weights = np.asarray(strokes.weights, np.float64)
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
        out_p.append(p)
        out_d.append(d)
        out_w.append(cos * weights[stroke[sel][kept]])
        ctx.log.info("view %s: %d of %d stroke segments on the shell", name, len(p), len(sel))
        ctx.progress(vi + 1, len(strokes.views), f"view {name}")
    if not out_p or sum(len(p) for p in out_p) == 0:
        raise NodeError("no stroke lies on the shell in any view (cameras or shell misregistered?)",
                        input="strokes")
    return FlowSamples(positions=np.concatenate(out_p).astype(np.float32),
                       directions=np.concatenate(out_d).astype(np.float32),
                       weights=np.concatenate(out_w).astype(np.float32))
