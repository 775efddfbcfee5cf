"""Colour from the photographs: a root-to-tip colour for every strand (``strands.colour_from_photos``).

Per strand, points every ``spacing`` mm along it are looked up in every photograph where
they are seen; the views are combined robustly into a colour at a few control points along
the arc length, and the control points give every point its colour:

1. **Visibility** by depth tests (:func:`hairgraph.nodes.render.depth_maps`, the first-hit
   maps of the render's shadows): a point is seen by a camera when it lies within
   ``tolerance`` mm of the first hair along the direction to the camera (fading out over as
   much again) and not behind the head (rasterised by the render's :func:`rasterize_mesh`).
2. **Lighting divided out** (``lighting="divide"``): a photograph shows albedo x light plus
   highlights. The light a point receives is the render's own model (``render.strands``:
   Kajiya-Kay diffuse sin(T, L), halved toward the side turned from the light; the
   secondary, hair-coloured highlight) under the studio ``lights`` given in camera
   coordinates, each light's reach through the render's deep opacity shadows of the strands
   themselves (:func:`hairgraph.nodes.render.light_transmittance`, the coverage from every
   ``n / shadow_strands``-th strand drawn as much wider), plus ``ambient``; the primary
   (white) highlight of the same model is subtracted first. (photograph - highlight) / light
   is the albedo ``render.strands`` takes, so the preview, lit as the photographs were,
   looks like them. Samples given less than 0.15 of light are left out, dim and highlighted
   ones count less. ``lighting="keep"`` keeps the
   shaded colour seen (linear radiance) instead, for a renderer that is not to light it
   again; it is not what ``render.strands`` expects (it would be lit twice).
3. **Views combined** per (strand, control interval): each seen sample weighs its
   visibility x how square-on the strand is to the camera x how much the hair faces it; the
   weighted median of luminance is found, samples brighter than ``highlight`` x it
   (specular highlights) or darker than it / ``highlight`` (shadows the model misses, gaps
   to the skin) are dropped, and the rest's weighted mean is the colour.
4. **Neighbours on the scalp**: each control colour is the weighted mean over the
   ``neighbours`` strands with roots nearest (a KD-tree) that saw that control interval,
   so one strand's noise (or its photograph's per-strand variation) averages out; a strand
   that did not see it inherits from those neighbours robustly (the ones within 1.3 x of
   their weighted median luminance: hidden hair's nearest seen neighbours are often at the
   parting or the hair's edge, where pixels mix in skin or background). Per point, the
   control colours are interpolated linearly in arc length.

Photographs are sRGB-encoded (``Image.colorspace``): they are decoded to linear first; the
colours written are linear RGB (``Strands.point_colors``, and ``colors`` their mean).
"""

from __future__ import annotations

from typing import Annotated, Callable, Literal, NamedTuple, Optional

import numpy as np

from hairgraph import Context, NodeError, Range, node

from ..types import Capture, Mesh, Strands

__all__ = ["STUDIO_LIGHTS", "ColourResult", "recover_colours", "colour_from_photos"]

#: The lights of the photographs, camera coordinates (x right, y down, z forward: direction
#: toward the light, intensity): a key light near the lens, a fill from the right, a rim
#: from behind; as ``synthetic.capture`` lights its photographs and ``eval.photos`` by default.
STUDIO_LIGHTS = ((-0.25, -0.35, -1.0, 1.6), (0.6, -0.2, -0.8, 0.5), (0.1, -0.5, 0.85, 1.1))
STUDIO_AMBIENT = 0.1

_HEAD_BIAS = 2.0  # mm below the head's surface before a point is behind it (the render's)
_MIN_LIGHT = 0.15  # below this light a photograph's value says little about the albedo


class ColourResult(NamedTuple):
    """What :func:`recover_colours` returns.

    ``strands``: the input with ``point_colors`` (and ``colors``, their mean per strand).
    ``seen``: (P,) bool, whether some photograph saw the part of the strand a point takes its
    colour from (its nearest control interval); the rest inherited from neighbours.
    ``control``: (S, C, 3) float32 the control colours; ``control_seen``: (S, C) bool;
    ``views``: per view, the share of samples it saw.
    """

    strands: Strands
    seen: np.ndarray
    control: np.ndarray
    control_seen: np.ndarray
    views: dict


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _ramp(d: np.ndarray, tol: float) -> np.ndarray:
    """1 up to ``tol`` mm behind the first hair, 0 from 2 ``tol`` on (NaN / -inf: 1)."""
    with np.errstate(invalid="ignore"):
        return np.clip(2.0 - np.nan_to_num(d, nan=-1.0, neginf=-1.0) / tol, 0.0, 1.0).astype(np.float32)


def _samples(strands: Strands, spacing: float, controls: int):
    """About every ``spacing`` mm along each strand, the strand's own points (every k-th, k
    from the median segment length; the tip too): positions (N, 3), unit tangents (central
    differences of the polyline), strand index and control interval of each."""
    P = np.asarray(strands.points, np.float32)
    counts = np.asarray(strands.counts, np.int64)
    offsets = strands.offsets
    S = len(counts)
    sid_all = np.repeat(np.arange(S), counts)
    k_all = np.arange(len(P)) - offsets[sid_all]
    seg = np.linalg.norm(np.diff(P[: min(len(P), 200000)], axis=0), axis=1)
    step = max(1, int(round(spacing / max(float(np.median(seg)) if len(seg) else 1.0, 1e-6))))
    pick = np.flatnonzero((k_all % step == 0) | (k_all == counts[sid_all] - 1))
    sid, k = sid_all[pick], k_all[pick]
    q = P[pick]
    last = counts[sid] - 1
    nxt = P[pick + (k < last)]
    prv = P[pick - (k > 0)]
    tangent = _unit((nxt - prv).astype(np.float64)).astype(np.float32)
    t = k / np.maximum(last, 1)
    interval = np.minimum((t * controls).astype(np.int64), controls - 1)
    return q, tangent, sid, interval


def _arc_fraction(P: np.ndarray, counts: np.ndarray, strand_of: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Arc length from the root over the strand's length, per point (P,) (0 for a strand of
    no length)."""
    if not len(P):
        return np.zeros(0)
    seg = np.zeros(len(P))
    seg[1:] = np.linalg.norm(np.diff(P.astype(np.float64), axis=0), axis=1)
    seg[offsets[:-1][counts > 0]] = 0.0
    s = np.cumsum(seg)
    s -= np.repeat(s[np.minimum(offsets[:-1], len(P) - 1)], counts)
    length = np.zeros(len(counts))
    length[counts > 0] = s[offsets[1:][counts > 0] - 1]
    return s / np.maximum(length[strand_of], 1e-12)


def _photo_values(view, iu: np.ndarray) -> np.ndarray:
    """Linear RGB (N, 3) float64 of the photograph's pixels ``iu`` (N, 2) (u, v): sRGB decoded
    at the pixels looked up only."""
    from .._imageio import srgb_to_linear

    px = np.asarray(view.image.pixels)[iu[:, 1], iu[:, 0]].astype(np.float64)
    if px.shape[1] == 1:
        px = np.repeat(px, 3, axis=1)
    px = px[:, :3]
    return px if view.image.colorspace == "linear" else np.asarray(srgb_to_linear(np.clip(px, 0.0, 1.0)), np.float64)


def recover_colours(capture: Capture, strands: Strands, head: Mesh | None = None, *, spacing: float = 3.0,
                    controls: int = 8, lighting: str = "divide", lights=STUDIO_LIGHTS,
                    ambient: float = STUDIO_AMBIENT, tolerance: float = 1.0, cell: float = 1.0,
                    highlight: float = 1.6, neighbours: int = 48, specular=(0.3, 0.3),
                    exponents=(80.0, 20.0), shifts=(-0.1, 0.12), hair_width: float = 0.2,
                    shadow_density: float = 1.0, shadow_strands: int | None = 6000,
                    progress: Callable[[int, int, str], None] | None = None) -> ColourResult:
    """The strands with colour from the capture's photographs (see the module docstring).

    Parameters
    ----------
    capture : Capture
        Photographs and cameras (and hair masks, used where present: a sample must land on
        photographed hair).
    strands : Strands
        The strands to colour, mm, root first.
    head : Mesh, optional
        The occluding head; the capture's by default.
    spacing : float
        Distance between samples along a strand (mm).
    controls : int
        Control points (equal intervals of arc length) per strand.
    lighting : {"divide", "keep"}
        Divide the photographs' light out (albedo, what ``render.strands`` takes) or keep
        the shaded colour seen.
    lights : sequence of (dx, dy, dz, intensity)
        The photographs' lights in camera coordinates (every view lit alike).
    ambient : float
        Ambient light.
    tolerance : float
        How far behind the first hair (mm) a point still counts as seen (fully; seen less
        and less out to twice that).
    cell : float
        Cell of the visibility maps (mm).
    hair_width, shadow_density : float
        The photographs' hair width (mm) and optical density for the lights' shadows
        (``synthetic.capture``'s defaults).
    shadow_strands : int or None
        The lights' shadow coverage from about this many strands (every n-th, drawn n times
        as wide); None: from all.
    highlight : float
        Samples brighter than this times the weighted median (or darker than it divided by
        this) are left out.
    specular, exponents, shifts : (float, float)
        The photographs' two Kajiya-Kay highlights (``render.strands``' parameters and
        defaults): the primary (white) one is subtracted, the secondary (hair coloured)
        one counts as light on the albedo.
    neighbours : int
        Strands (nearest roots) whose control colours are averaged.
    progress : callable, optional
        ``progress(done, total, message)``.

    Returns
    -------
    ColourResult
    """
    from scipy.spatial import cKDTree

    import dataclasses

    from ..render import depth_behind, depth_maps, light_transmittance

    if lighting not in ("divide", "keep"):
        raise ValueError(f"lighting must be 'divide' or 'keep', not {lighting!r}")
    if head is None:
        from ..capture import require

        head = require(capture, "head_mesh", why="(or the head input) for the depth test of what each view sees")
    S = len(strands)
    C = int(controls)
    P = np.asarray(strands.points, np.float32)
    q, T, sid, interval = _samples(strands, float(spacing), C)
    group = sid * C + interval
    centre = np.asarray(head.vertices, np.float64).mean(axis=0) if len(head.vertices) else q.mean(axis=0)
    rad = q - centre
    N = _unit(rad - np.einsum("ij,ij->i", rad, T)[:, None] * T)
    lights = np.asarray(lights, np.float64).reshape(-1, 4)
    lo = np.minimum(P.min(axis=0), head.vertices.min(axis=0)) if len(P) else head.vertices.min(axis=0)
    hi = np.maximum(P.max(axis=0), head.vertices.max(axis=0)) if len(P) else head.vertices.max(axis=0)
    bounds = (np.asarray(lo, np.float64), np.asarray(hi, np.float64))
    box_centre = 0.5 * (bounds[0] + bounds[1])
    # the hair that shades the photographs, for the lights' deep shadows: every thin-th strand
    # drawn thin times as wide (the same hair area, a fraction of the cost)
    thin = max(1, int(round(S / float(shadow_strands)))) if shadow_strands else 1
    shadows = dataclasses.replace(strands, widths=None, colors=None, point_colors=None)

    entries = []  # (group, rgb, weight) per seen sample and view
    shares = {}
    n_views = len(capture.views)
    for k, view in enumerate(capture.views):
        if progress is not None:
            progress(k, n_views, f"colour from {view.name}")
        cam = view.camera
        to_cam = _unit(cam.center - box_centre)
        maps = depth_maps(P, to_cam[None], head=head, cell=cell, stride=2, bounds=bounds)
        behind, behind_head = depth_behind(maps, q)
        vis = _ramp(behind[0], tolerance)
        with np.errstate(invalid="ignore"):
            vis[behind_head[0] > _HEAD_BIAS] = 0.0
        idx = np.flatnonzero(vis > 0.0)
        uv = cam.project(q[idx].astype(np.float64))
        iu = np.round(uv).astype(np.int64, copy=False) if len(idx) else np.zeros((0, 2), np.int64)
        with np.errstate(invalid="ignore"):
            ok = np.all(np.isfinite(uv), axis=1)
        iu[~ok] = -1
        ok &= (iu[:, 0] >= 0) & (iu[:, 0] < cam.width) & (iu[:, 1] >= 0) & (iu[:, 1] < cam.height)
        if view.mask is not None:
            ok[ok] &= np.asarray(view.mask, bool)[iu[ok, 1], iu[ok, 0]]
        idx, iu = idx[ok], iu[ok]
        shares[view.name] = float(len(idx) / max(len(q), 1))
        if not len(idx):
            continue
        rgb = _photo_values(view, iu)
        t, n = T[idx], N[idx]
        V = _unit(cam.center - q[idx])
        square = np.sqrt(np.clip(1.0 - np.einsum("ij,ij->i", t, V) ** 2, 0.0, 1.0))
        facing = 0.25 + 0.75 * np.clip(np.einsum("ij,ij->i", n, V), 0.0, 1.0)
        w = vis[idx] * square * facing
        if lighting == "divide":
            Lw = _unit(lights[:, :3] @ cam.R)  # camera -> world: R^T d per row
            through = light_transmittance(shadows, cam, q[idx], head=head, lights=tuple(map(tuple, lights)),
                                          light_space="camera", shadow_density=shadow_density,
                                          width_mm=hair_width, tip_width=0.5, every=thin)
            light = np.zeros(len(idx))  # what multiplies the albedo
            white = np.zeros(len(idx))  # the primary highlight, the light's colour
            reach_sum = np.zeros(len(idx))
            ks1, ks2 = (float(x) for x in specular)
            e1, e2 = (float(x) for x in exponents)
            t1 = _unit(t + float(shifts[0]) * n)
            t2 = _unit(t + float(shifts[1]) * n)
            for li, (L, intensity) in enumerate(zip(Lw, lights[:, 3])):
                reach = through[li].astype(np.float64)
                tl = t @ L
                diffuse = np.sqrt(np.clip(1.0 - tl * tl, 0.0, 1.0))
                side = np.clip(0.5 + 0.5 * (n @ L), 0.0, 1.0)
                H = _unit(L[None, :] + V)
                c1, c2 = np.einsum("ij,ij->i", t1, H), np.einsum("ij,ij->i", t2, H)
                lobe1 = np.clip(1.0 - c1 * c1, 0.0, 1.0) ** (0.5 * e1)
                lobe2 = np.clip(1.0 - c2 * c2, 0.0, 1.0) ** (0.5 * e2)
                on = intensity * reach
                light += on * (diffuse * (0.5 + 0.5 * side) + ks2 * lobe2 * side)
                white += on * ks1 * lobe1 * side
                reach_sum += reach
            light += ambient * reach_sum / len(lights)
            keep = light > _MIN_LIGHT
            rgb = (rgb[keep] - white[keep, None]) / light[keep, None]
            # a dim sample's albedo is its noise over little light, a highlighted one's the
            # highlight's error over the hair's own colour: both count less
            idx, w = idx[keep], (w[keep] * np.minimum(light[keep] / 0.5, 1.0)
                                 / (1.0 + 4.0 * white[keep] / np.maximum(light[keep], 1e-6)))
        entries.append((group[idx], rgb, w))
    if progress is not None:
        progress(n_views, n_views, "combining views")

    G = S * C
    colour = np.zeros((G, 3))
    weight = np.zeros(G)
    if entries:
        g = np.concatenate([e[0] for e in entries])
        rgb = np.concatenate([e[1] for e in entries])
        w = np.concatenate([e[2] for e in entries]).astype(np.float64)
        lum = rgb @ np.array([0.2126, 0.7152, 0.0722])
        order = np.lexsort((lum, g))
        g, rgb, w, lum = g[order], rgb[order], w[order], lum[order]
        start = np.r_[0, np.flatnonzero(np.diff(g)) + 1]
        cw = np.cumsum(w)
        before = np.repeat(cw[start] - w[start], np.diff(np.r_[start, len(g)]))
        total = np.bincount(g, weights=w, minlength=G)
        # the weighted median: the first sample of its group whose cumulative weight reaches half
        reached = (cw - before) >= 0.5 * total[g]
        first = np.full(G, len(g), np.int64)
        np.minimum.at(first, g[reached], np.flatnonzero(reached))
        med = np.full(G, np.nan)
        has = first < len(g)
        med[has] = lum[first[has]]
        m = med[g]
        inlier = (lum <= highlight * m) & (lum >= m / highlight)
        wk = np.where(inlier, w, 0.0)
        weight = np.bincount(g, weights=wk, minlength=G)
        for c in range(3):
            colour[:, c] = np.bincount(g, weights=wk * rgb[:, c], minlength=G)
        colour /= np.maximum(weight, 1e-12)[:, None]
    colour = colour.reshape(S, C, 3)
    weight = weight.reshape(S, C)
    seen = weight > 0.05

    # neighbours on the scalp: each control colour the weighted mean over the nearest roots'
    # strands that saw it (itself included)
    offsets = strands.offsets
    roots = P[np.minimum(offsets[:-1], max(len(P) - 1, 0))].astype(np.float64) if len(P) else np.zeros((S, 3))
    out = np.zeros((S, C, 3))
    fallback = (colour[seen].T @ weight[seen] / max(weight[seen].sum(), 1e-12)) if seen.any() else \
        np.full(3, 0.05)
    for j in range(C):
        have = np.flatnonzero(seen[:, j])
        if not len(have):
            out[:, j] = np.nan
            continue
        kk = min(int(neighbours), len(have))
        _, nb = cKDTree(roots[have]).query(roots, k=kk)
        nb = have[np.asarray(nb).reshape(S, kk)]
        wj = weight[nb, j]
        cj = colour[nb, j]  # (S, k, 3)
        # a strand that saw the interval: the weighted mean over its neighbours (itself
        # among them), which averages one strand's noise out
        mean = np.einsum("sk,skc->sc", wj, cj) / np.maximum(wj.sum(axis=1), 1e-12)[:, None]
        # one that did not inherits robustly: the neighbours within 1.3x of their weighted
        # median luminance, so that a few whose pixels mixed in skin or background (seen at
        # the parting or the hair's edge, where hidden hair's nearest seen neighbours often
        # are) do not pull the rest
        lum = cj @ np.array([0.2126, 0.7152, 0.0722])
        o = np.argsort(lum, axis=1)
        cw = np.cumsum(np.take_along_axis(wj, o, axis=1), axis=1)
        med = lum[np.arange(S), o[np.arange(S), np.argmax(cw >= 0.5 * cw[:, -1:], axis=1)]][:, None]
        wn = wj * ((lum <= 1.3 * med) & (lum >= med / 1.3))
        robust = np.einsum("sk,skc->sc", wn, cj) / np.maximum(wn.sum(axis=1), 1e-12)[:, None]
        out[:, j] = np.where(seen[:, j, None], mean, robust)
    # intervals no strand saw anywhere: the strand's nearest interval that has a colour
    missing = np.isnan(out[..., 0])
    if missing.any():
        col_ok = ~missing[0]
        if col_ok.any():
            js = np.flatnonzero(col_ok)
            near = js[np.abs(np.arange(C)[:, None] - js[None, :]).argmin(axis=1)]
            out = out[:, near]
        else:
            out[:] = fallback
    control = out.astype(np.float32)

    # per point: linear in arc length between the control points (interval centres)
    counts = np.asarray(strands.counts, np.int64)
    strand_of = np.repeat(np.arange(S), counts)
    frac = _arc_fraction(P, counts, strand_of, offsets)
    f = np.clip(frac * C - 0.5, 0.0, C - 1.0)
    j0 = np.minimum(np.floor(f).astype(np.int64), C - 1)
    j1 = np.minimum(j0 + 1, C - 1)
    a = (f - j0)[:, None]
    pc = (1.0 - a) * control[strand_of, j0] + a * control[strand_of, j1]
    seen_pt = seen[strand_of, np.minimum((frac * C).astype(np.int64), C - 1)]
    return ColourResult(strands.with_point_colors(np.clip(pc, 0.0, None).astype(np.float32)), seen_pt, control,
                        seen, shares)


@node("strands.colour_from_photos", version=1)
def colour_from_photos(capture: Capture, strands: Strands, head: Optional[Mesh] = None, *,
                       spacing: Annotated[float, Range(0.25, 50.0)] = 3.0,
                       controls: Annotated[int, Range(1, 64)] = 8,
                       lighting: Literal["divide", "keep"] = "divide",
                       lights: tuple[tuple[float, float, float, float], ...] = STUDIO_LIGHTS,
                       ambient: Annotated[float, Range(0.0, None)] = STUDIO_AMBIENT,
                       tolerance: Annotated[float, Range(0.0, None, exclusive_min=True)] = 1.0,
                       cell: Annotated[float, Range(0.1, 10.0)] = 1.0,
                       highlight: Annotated[float, Range(1.0, None, exclusive_min=True)] = 1.6,
                       neighbours: Annotated[int, Range(1, 256)] = 48,
                       specular: tuple[float, float] = (0.3, 0.3),
                       exponents: tuple[float, float] = (80.0, 20.0),
                       shifts: tuple[float, float] = (-0.1, 0.12),
                       hair_width: Annotated[float, Range(0.0, None, exclusive_min=True)] = 0.2,
                       shadow_density: Annotated[float, Range(0.0, None)] = 1.0,
                       ctx: Context) -> Strands:
    """Give every strand a root-to-tip colour from the photographs.

    Parameters
    ----------
    capture : Capture
        Photographs (sRGB or linear), cameras and hair masks.
    strands : Strands
        The strands to colour (e.g. the reconstruction), mm, root first.
    head : Mesh, optional
        The head that hides hair behind it; the capture's when not connected.
    spacing : float
        Samples every ``spacing`` mm along each strand.
    controls : int
        Colour control points per strand (equal intervals of arc length), interpolated
        linearly to every point.
    lighting : {"divide", "keep"}
        "divide": the photographs' light and primary highlight taken out, giving the albedo
        ``render.strands`` shades (the preview then looks like the photographs); "keep": the
        shaded colour as seen.
    lights : tuple of (dx, dy, dz, intensity)
        The photographs' lights in camera coordinates (``synthetic.capture``'s studio set by
        default).
    ambient : float
        Ambient light of the photographs.
    tolerance : float
        How far (mm) behind the first hair toward a camera a point still counts as seen.
    cell : float
        Cell (mm) of the depth maps of the visibility test.
    highlight : float
        Samples brighter than ``highlight`` x the weighted median of their control interval,
        or darker than it / ``highlight``, are left out.
    neighbours : int
        Control colours are averaged over this many strands with the nearest roots (that saw
        the interval); strands nobody sees inherit from them.
    specular, exponents, shifts : (float, float)
        The photographs' Kajiya-Kay highlights (``render.strands``' parameters).
    hair_width, shadow_density : float
        Hair width (mm) and optical density of the hair's shadows in the photographs
        (``synthetic.capture``'s ``hair_width`` and ``shadow_density``).

    Returns
    -------
    Strands
        The same strands with ``point_colors`` (P, 3) linear RGB and ``colors`` their mean per
        strand.

    Notes
    -----
    Not in the paper (§7 renders grooms in one colour). See
    :mod:`hairgraph.nodes.strands._colour` for the steps: depth tests through the render's
    depth maps (:func:`hairgraph.nodes.render.depth_maps`, the head rasterised), the
    render's shading model inverted, a weighted median per control interval that rejects
    highlights, and neighbours on the scalp (SciPy KD-tree) for what nobody saw. Measured on
    a synthetic capture with a known pattern (``synthetic.groom colour_pattern="streaks"``):
    ``benchmarks/bench_colour.py`` and ``tests/nodes/strands/test_colour.py`` (Delta E 2000,
    :func:`hairgraph.nodes.eval.colour_metrics`).

    Examples
    --------
    >>> coloured = colour_from_photos(capture, strands)  # doctest: +SKIP
    >>> coloured.point_colors.shape == coloured.points.shape  # doctest: +SKIP
    True
    """
    if len(strands) == 0:
        raise NodeError("no strands", input="strands")
    if not capture.views:
        raise NodeError("the capture has no views", input="capture")
    pts = np.asarray(strands.points)
    if not np.all(np.isfinite(pts)):
        raise NodeError("strand points must be finite (found NaN or inf)", input="strands")
    if not 1 <= len(lights) <= 8:
        raise NodeError(f"1 to 8 lights, got {len(lights)}", input="lights")
    if head is None:
        from ..capture import require

        head = require(capture, "head_mesh", why="(or the head input) for the depth test of what each view sees")
    mesh = head
    # samples (positions, tangents, normals: about 100 bytes each) and per view a decoded
    # photograph (12 bytes a pixel)
    n_samples = float(np.asarray(strands.counts).sum())
    biggest = max(v.image.width * v.image.height for v in capture.views)
    ctx.check_memory(100.0 * n_samples + 12.0 * biggest, what=f"colour samples of {len(strands):,} strands",
                     input="strands")
    result = recover_colours(capture, strands, mesh, spacing=spacing, controls=controls, lighting=lighting,
                             lights=lights, ambient=ambient, tolerance=tolerance, cell=cell, highlight=highlight,
                             neighbours=neighbours, specular=specular, exponents=exponents, shifts=shifts,
                             hair_width=hair_width, shadow_density=shadow_density,
                             progress=lambda done, total, msg: ctx.progress(done, total, msg))
    ctx.log.info("colour_from_photos: %.1f%% of points seen (the rest inherit from neighbours); samples seen per "
                 "view: %s", 100.0 * float(np.mean(result.seen)) if len(result.seen) else 0.0,
                 ", ".join(f"{k} {100 * v:.1f}%" for k, v in result.views.items()))
    return result.strands
