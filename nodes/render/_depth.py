"""Depth maps: what a camera or a light sees first along a direction, for depth tests.

The render's deep opacity maps (``_strands``) begin with a first-hit map per light: the
nearest hair depth per cell of a near-orthographic camera looking back along the light
(every second vertex splatted, a minimum per cell, so order independent), dilated by a
3 x 3 minimum, beside the head's depth from :func:`rasterize_mesh`. :func:`depth_maps`
builds those two maps alone for any set of directions (toward cameras, toward lights), and
:func:`depth_behind` says how far behind the first hair and behind the head a point lies
along each: a point a millimetre or two behind the first hair is on the hair's visible
surface; far behind it, or behind the head, it is hidden (a shadow-map test).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from hairgraph.nodes.types import Mesh

from ._raster import rasterize_mesh
from ._strands import _light_camera, _light_cell, _min_filter, _unit, _xform

__all__ = ["DepthMaps", "depth_maps", "depth_behind", "light_transmittance"]

f32 = np.float32


class DepthMaps(NamedTuple):
    """What :func:`depth_maps` returns, one entry per direction.

    ``cameras``: the near-orthographic map cameras (:class:`~hairgraph.nodes.types.Camera`,
    far along each direction looking back, square cells of ``cell`` mm at the centre);
    ``hair``: (size * size,) float32 nearest hair depth per cell over its 3 x 3 neighbourhood
    (inf where none); ``head``: the same size, the head's depth (inf where none or no head).
    """

    cameras: tuple
    hair: tuple
    head: tuple
    cell: float


def depth_maps(points: np.ndarray, directions: np.ndarray, *, head: Mesh | None = None, cell: float = 1.0,
               stride: int = 2, bounds: tuple[np.ndarray, np.ndarray] | None = None) -> DepthMaps:
    """First-hit depth maps of hair points (and a head) along directions.

    Parameters
    ----------
    points : numpy.ndarray
        (V, 3) hair points (e.g. ``Strands.points``), mm.
    directions : numpy.ndarray
        (D, 3) world directions from the hair toward the viewer of each map (a light, or a
        camera's centre); any length.
    head : Mesh, optional
        Rasterised into each map's ``head`` (:func:`rasterize_mesh`).
    cell : float
        Map cell size (mm).
    stride : int
        Every ``stride``-th point is splatted (the render's maps: 2, for 1 mm segments and
        1 mm cells).
    bounds : (lo, hi), optional
        The box the maps cover; by default the points' and the head's.

    Returns
    -------
    DepthMaps

    Notes
    -----
    The maps of the render's deep opacity shadows (Yuksel & Keyser 2008), first layer
    only: the same cameras (``_light_camera``), cell lookup and 3 x 3 dilation. The cameras
    stand 50 box radii away, so a map is nearly orthographic: for a photograph taken from
    2.5 m with a long lens, a view's map along the direction to its camera stands for the
    camera's own depth buffer within a fraction of a cell.

    Examples
    --------
    >>> pts = np.array([[0, 0, 0], [0, 0, 5]], np.float32)  # one point 5 mm nearer +z
    >>> m = depth_maps(pts, np.array([[0.0, 0, 1]]), stride=1)
    >>> behind, _ = depth_behind(m, pts)
    >>> np.round(behind, 3).tolist()
    [[5.0, 0.0]]
    """
    P = np.ascontiguousarray(np.asarray(points, f32).reshape(-1, 3))
    dirs = np.asarray(directions, np.float64).reshape(-1, 3)
    if bounds is None:
        parts = [P.astype(np.float64)] + ([np.asarray(head.vertices, np.float64)] if head is not None else [])
        allp = np.vstack(parts) if sum(len(p) for p in parts) else np.zeros((1, 3))
        lo, hi = allp.min(axis=0), allp.max(axis=0)
    else:
        lo, hi = (np.asarray(b, np.float64) for b in bounds)
    Q = P[::max(int(stride), 1)]
    cams, hair, heads = [], [], []
    for d in dirs:
        cam = _light_camera(_unit(d), lo, hi, float(cell))
        n = cam.width * cam.height
        first = np.full(n, np.inf, f32)
        if len(Q):
            q = _xform(cam.R, cam.t, Q)
            np.minimum.at(first, _light_cell(cam, 0, q), q[2])
        first = _min_filter(first.reshape(cam.height, cam.width), 3).ravel()
        if head is not None:
            hd = rasterize_mesh(head, cam).depth.ravel()
        else:
            hd = np.full(n, np.inf, f32)
        cams.append(cam)
        hair.append(first)
        heads.append(hd)
    return DepthMaps(tuple(cams), tuple(hair), tuple(heads), float(cell))


def depth_behind(maps: DepthMaps, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far (mm) each point lies behind the first hair and behind the head along each
    map's direction: two (D, N) float32 arrays (negative: in front; -inf where the map's
    cell holds no hair / no head)."""
    P = np.asarray(points, f32).reshape(-1, 3)
    hair = np.empty((len(maps.cameras), len(P)), f32)
    head = np.empty_like(hair)
    for k, (cam, first, hd) in enumerate(zip(maps.cameras, maps.hair, maps.head)):
        q = _xform(cam.R, cam.t, P)
        c = _light_cell(cam, 0, q)
        with np.errstate(invalid="ignore"):
            hair[k] = q[2] - first[c]
            head[k] = q[2] - hd[c]
    return hair, head


def light_transmittance(strands, camera, points: np.ndarray, *, head: Mesh | None = None, lights=None,
                        light_space: str = "camera", shadow_density: float = 1.0, shadow_cell: float = 1.0,
                        width_mm: float = 0.08, tip_width: float = 0.5, every: int = 1) -> np.ndarray:
    """What reaches points from each light of a ``render.strands`` scene: (L, N) float32.

    Parameters
    ----------
    strands : Strands
        The hair that casts the shadows (its widths where it carries them, else ``width_mm``
        tapering to ``tip_width`` of it, as :func:`render_strands`).
    camera : Camera
        The view (lights in camera space turn with it).
    points : numpy.ndarray
        (N, 3) points to light, mm.
    head, lights, light_space, shadow_density, shadow_cell, width_mm, tip_width
        As :func:`render_strands` (``lights`` None: its default lights).
    every : int
        The hair's coverage from every ``every``-th strand only, each counted ``every``
        times as wide (the same hair area, a fraction of the cost; the first hits, where the
        hair begins toward each light, still from every strand, so the shadows do not start
        deeper).

    Returns
    -------
    numpy.ndarray
        Per light and point, the transmittance through the hair in front of it toward the
        light, exp(-shadow_density x hair coverage) from the render's deep opacity maps, times
        the head's shadow: what :func:`render_strands` applies to a hair vertex there (its
        NumPy twin's maps and lookups, exactly).
    """
    from ._strands import (DEFAULT_LIGHTS, HEAD_BIAS, _deep_cumulative, _dilate_first, _fast_exp, _hair_optical,
                           _maps_numpy, _scene, _splat_first_numpy, _splat_opacity_numpy)

    params = dict(hair_color=(1.0, 1.0, 1.0), color_variation=0.0,
                  lights=DEFAULT_LIGHTS if lights is None else lights, light_space=light_space, ambient=0.0,
                  width_mm=width_mm, tip_width=tip_width, opacity=1.0, specular=(0.0, 0.0),
                  exponents=(1.0, 1.0), shifts=(0.0, 0.0), shadow_density=shadow_density,
                  shadow_cell=shadow_cell, skin_color=(0.0, 0.0, 0.0), background=(0.0, 0.0, 0.0), seed=0)
    sc = _scene(strands, camera, head, params)
    if every <= 1:
        first, cum = _maps_numpy(sc)
    else:
        first = _dilate_first(sc, _splat_first_numpy(sc))
        counts = np.diff(sc.offsets.astype(np.int64))
        chosen = np.arange(len(counts)) % int(every) == 0
        keep = np.repeat(chosen, counts)
        sub = np.asarray(counts[chosen], np.int64)
        strand_of = np.empty(int(sub.sum()) + 1, np.int32)
        strand_of[:-1] = np.repeat(np.arange(len(sub), dtype=np.int32), sub)
        strand_of[-1] = -1
        widths = None if sc.widths is None else np.ascontiguousarray(sc.widths[keep] * f32(every))
        thin = dataclasses.replace(sc, P=np.ascontiguousarray(sc.P[keep]), strand_of=strand_of,
                                   offsets=np.concatenate([[0], np.cumsum(sub)]).astype(np.int32), widths=widths,
                                   shade=dict(sc.shade, root_width=float(sc.shade["root_width"]) * every))
        cum = _deep_cumulative(_splat_opacity_numpy(thin, first))
    P = np.ascontiguousarray(np.asarray(points, f32).reshape(-1, 3))
    out = np.empty((len(sc.light_cams), len(P)), f32)
    density = f32(shadow_density)
    for li, (cam, off) in enumerate(zip(sc.light_cams, sc.map_offsets)):
        q = _xform(cam.R, cam.t, P)
        cell = _light_cell(cam, int(off), q)
        vis = _fast_exp(-density * _hair_optical(first, cum, cell, q[2]))
        hd = sc.head_maps[cell]
        out[li] = vis * np.clip(f32(1) - (q[2] - hd - f32(HEAD_BIAS)) / f32(2), f32(0), f32(1))
    return out
