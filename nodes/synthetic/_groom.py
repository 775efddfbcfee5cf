"""Ground-truth hairstyles grown on a :class:`HeadModel`'s scalp, all strands at once.

Every strand is integrated in lock step (one NumPy operation per step for all strands):

1. roots spread evenly over the follicle region (area-weighted samples relaxed apart);
2. a strand leaves the scalp along its normal and turns to flow away from the parting
   along the surface; gravity takes over with arc length;
3. each strand keeps outside the head by an offset that grows with its layer depth: strands
   rooted near the parting lie outermost (offset ``volume``), those rooted far from it
   (the hairline, the nape) next to the scalp (paper §6.1: layer 1 hugs the shell);
4. waves are a sideways oscillation of the direction, in step within a lock of
   neighbouring roots;
5. a final pass pushes any point nearer the head than ``clearance`` back out.
"""

from __future__ import annotations

import numpy as np

from ..types import HeadModel, Strands
from ._field import GridField

__all__ = ["grow_groom", "spread_roots", "layer_numbers", "colour_pattern_colours", "STREAK_COLOURS"]

_GRAVITY = np.array([0.0, -1.0, 0.0])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def spread_roots(head: HeadModel, count: int, rng: np.random.Generator, *, lift: float = 0.5,
                 iterations: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """``count`` nearly evenly spaced roots on the follicle region, ``lift`` mm outside the
    surface, and their outward normals."""
    from scipy.spatial import cKDTree

    mesh = head.mesh
    field = GridField(head.sdf, head.sdf_origin, head.sdf_edge)
    tri = mesh.vertices[mesh.faces[head.scalp_faces]]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    face = rng.choice(len(tri), size=count, p=area / area.sum())
    a, b = rng.random(count), rng.random(count)
    flip = a + b > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    t = tri[face]
    p = t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])

    centroids = mesh.vertices[mesh.faces].mean(axis=1)
    face_tree = cKDTree(centroids)
    spacing = np.sqrt(2.0 * area.sum() / (np.sqrt(3.0) * count))  # hexagonal packing
    for _ in range(iterations):
        p = _project(field, p, lift)
        dist, idx = cKDTree(p).query(p, k=7, distance_upper_bound=spacing)
        dist, idx = dist[:, 1:], idx[:, 1:]
        near = np.isfinite(dist)
        q = p[np.where(near, idx, 0)]
        away = _unit(p[:, None, :] - q) * (np.where(near, spacing - dist, 0.0) * 0.5)[..., None]
        moved = _project(field, p + away.sum(axis=1), lift)
        inside = head.scalp_faces[face_tree.query(moved)[1]]
        p = np.where(inside[:, None], moved, p)
    p = _project(field, p, lift)
    _, normal = field.normal(p)
    return p, normal


def _project(field: GridField, p: np.ndarray, level: float, iterations: int = 3) -> np.ndarray:
    """Move points along the gradient onto the ``level`` set of the distance field."""
    for _ in range(iterations):
        s, n = field.normal(p)
        p = p - (s - level)[:, None] * n
    return p


def layer_numbers(distance: np.ndarray, layers: int) -> np.ndarray:
    """Eq (7): J = int(L (D - Dmin) / (Dmax - Dmin)) + 1, clamped to L (method.md)."""
    d0, d1 = float(distance.min()), float(distance.max())
    j = np.floor(layers * (distance - d0) / max(d1 - d0, 1e-9)).astype(np.int64) + 1
    return np.clip(j, 1, layers).astype(np.int32)


class _WavePhase:
    """The phase of the waves: 2 pi (-y) / wavelength at the strand's current point, plus an
    offset per lock: a smooth random function of the root (plane waves of 25 mm). Strands of
    one lock stay parallel and wave together, neighbouring locks wave out of step, as real
    hair does (a per-strand phase would make every strand cross its neighbours)."""

    def __init__(self, roots: np.ndarray, rng: np.random.Generator, wavelength: float) -> None:
        k = _unit(rng.normal(size=(6, 3))) * (2 * np.pi / 25.0)
        self.lock = 1.3 * np.sin(roots @ k.T + rng.uniform(0, 2 * np.pi, 6)).sum(axis=1)
        self.lock += rng.normal(scale=0.15, size=len(roots))
        self.wavelength = wavelength

    def __call__(self, p: np.ndarray) -> np.ndarray:
        return -2 * np.pi * p[:, 1] / self.wavelength + self.lock


def grow_groom(head: HeadModel, parting: np.ndarray, *, count: int = 23000, length: float = 250.0,
               waviness: float = 3.0, volume: float = 20.0, seed: int = 0, points: int = 200,
               clearance: float = 1.0, wavelength: float = 30.0, color=(0.13, 0.07, 0.035),
               width: float = 0.08, colour_pattern: str = "uniform", progress=None) -> Strands:
    """Grow a hairstyle; see the module docstring. Lengths in mm. ``colour_pattern``
    "streaks" adds root-to-tip colour (:func:`colour_pattern`); "uniform" (the default)
    gives one colour per strand, bit for bit as before the pattern existed."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    field = GridField(head.sdf, head.sdf_origin, head.sdf_edge)
    roots, normals = spread_roots(head, count, rng, lift=clearance * 0.5)

    part = _dense_polyline(np.asarray(parting, np.float64), 0.5)
    part_tree = cKDTree(part)
    dist, nearest = part_tree.query(roots)
    order = np.argsort(dist, kind="stable")  # strands in follicle order: by distance to the parting
    roots, normals, dist = roots[order], normals[order], dist[order]
    anchor = part[nearest[order]]  # each strand flows away from its root's nearest parting point
    # roots in front of the parting's front end comb sideways, not down over the forehead
    front = _unit(part[0] - part[min(10, len(part) - 1)])
    ahead = (nearest[order] == 0) & ((roots - part[0]) @ front > 0)
    along = (roots[ahead] - part[0]) @ front
    anchor[ahead] = part[0] + along[:, None] * front  # on the parting's extension: flow across it
    n_layers = max(1, int(round(2.0 * volume / 1.0)))  # eq (11) with epsilon = 1 mm
    layers = layer_numbers(dist, n_layers)
    u = (dist - dist.min()) / max(float(np.ptp(dist)), 1e-9)
    offset = clearance + (volume - clearance) * (1.0 - u) * rng.uniform(0.85, 1.0, count)

    lengths = length * np.clip(1.0 + 0.07 * rng.normal(size=count), 0.75, 1.2)
    step = lengths / (points - 1)
    phase = _WavePhase(roots, rng, wavelength)
    amp = 2 * np.pi * waviness / wavelength  # direction swing giving a wave of +-waviness mm
    jitter = rng.normal(size=(points, count, 3)).astype(np.float32) * 0.015

    pts = np.empty((points, count, 3), np.float64)
    pts[0] = roots
    p = roots.copy()
    flow = _away_from(p, normals, anchor)
    d = _unit(normals * 1.2 + flow)
    arc = np.zeros(count)
    s, n = field.normal(p)
    for i in range(1, points):
        w_flow = np.exp(-arc / 45.0)[:, None]
        if w_flow.max() > 0.02:  # the parting's pull has faded everywhere after that
            flow = _away_from(p, n, anchor)
        target = np.minimum(offset, clearance + 0.7 * arc)  # lift off the scalp gradually
        contact = np.clip(1.0 - (s - target) / 8.0, 0.0, 1.0)[:, None]
        g_t = _GRAVITY - contact * np.einsum("ij,j->i", n, _GRAVITY)[:, None] * n
        lift = np.clip((target - s) / np.maximum(target, 1.0), -0.3, 1.0)[:, None]
        want = _unit(w_flow * 1.5 * flow + (1.0 - w_flow) * g_t + lift * n + _face_push(p))
        side = _unit(np.cross(d, n))
        wave = amp * np.minimum(arc / 40.0, 1.0)[:, None] * np.cos(phase(p))[:, None]
        turn = np.clip(step / 6.0, 0.05, 0.6)[:, None]
        d = _unit(d + turn * (want - d) + wave * side * turn + jitter[i])
        q0 = p + step[:, None] * d
        # keep outside the head by the ramped offset, then restore the segment length; the
        # field at the moved point is taken to first order (one lookup per step), and the
        # final pass below corrects what that misses
        s, n = field.normal(q0)
        q = q0 + np.maximum(target - s, 0.0)[:, None] * n
        d = _unit(q - p)
        q = p + step[:, None] * d
        s = s + np.einsum("ij,ij->i", q - q0, n)
        push = np.maximum(clearance - s, 0.0)
        q = q + push[:, None] * n
        s = s + push
        pts[i] = q
        arc += step
        p = q
        if progress is not None and i % 20 == 0:
            progress(i, points - 1, "growing strands")
    strands_pts = np.ascontiguousarray(pts.transpose(1, 0, 2)).reshape(-1, 3)
    strands_pts = _final_clearance(field, strands_pts, clearance)

    tone = np.clip(rng.normal(1.0, 0.12, count), 0.7, 1.35)[:, None]
    colors = (np.asarray(color, np.float64)[None, :] * tone).astype(np.float32)
    taper = np.linspace(1.0, 0.5, points)
    widths = np.tile(width * taper, count).astype(np.float32)
    out = Strands(points=strands_pts.astype(np.float32), counts=np.full(count, points, np.int32),
                  follicle_ids=np.arange(count, dtype=np.int32), layers=layers, widths=widths,
                  colors=colors)
    if colour_pattern == "uniform":
        return out
    if colour_pattern != "streaks":
        raise ValueError(f"colour_pattern must be 'uniform' or 'streaks', not {colour_pattern!r}")
    return out.with_point_colors(colour_pattern_colours(roots, colors, points, seed=seed))


#: The streaks' colours (linear RGB): a light golden blonde and a copper red.
STREAK_COLOURS = ((0.6, 0.4, 0.18), (0.45, 0.1, 0.03))


def colour_pattern_colours(roots: np.ndarray, colors: np.ndarray, points: int, *, seed: int = 0,
                           root_gain: float = 0.35, tip_gain: float = 2.2, locks: int = 14,
                           lock_radius: float = 18.0) -> np.ndarray:
    """Per-point colours (S * points, 3) float32 of the "streaks" pattern, root first.

    Each strand's own colour (``colors``, per strand) darkens toward the root and lightens
    toward the tip (a gain from ``root_gain`` to ``tip_gain``, linear in arc length up to
    two thirds of it, then constant); ``locks`` locks of roots within ``lock_radius`` mm of a
    random root (soft-edged) turn, over the outer two thirds of their length, toward one of
    the :data:`STREAK_COLOURS` (lighter and redder strands). Drawn from its own random
    stream (``seed``), so the strands' geometry is the same with or without the pattern.
    """
    rng = np.random.default_rng([int(seed), 0xC0100])
    S = len(roots)
    t = np.linspace(0.0, 1.0, points)
    gain = root_gain + (tip_gain - root_gain) * np.clip(t / 0.67, 0.0, 1.0)  # (points,)
    base = np.asarray(colors, np.float64)[:, None, :] * gain[None, :, None]  # (S, points, 3)
    centres = roots[rng.choice(S, size=min(locks, S), replace=False)] if S else np.zeros((0, 3))
    streak = np.zeros(S)
    hue = np.zeros(S, np.int64)
    for k, c in enumerate(centres):
        d = np.linalg.norm(roots - c, axis=1)
        w = np.clip(1.5 - d / lock_radius, 0.0, 1.0)  # full within 0.5 r, none beyond 1.5 r
        take = w > streak
        streak[take], hue[take] = w[take], k % len(STREAK_COLOURS)
    along = np.clip((t - 0.2) / 0.3, 0.0, 1.0)  # the streak fades in over 20-50% of the length
    mix = (0.85 * streak)[:, None] * along[None, :]  # (S, points)
    target = np.asarray(STREAK_COLOURS, np.float64)[hue]  # (S, 3)
    out = base * (1.0 - mix[..., None]) + target[:, None, :] * mix[..., None]
    return np.clip(out, 0.0, 1.0).reshape(-1, 3).astype(np.float32)


def _final_clearance(field: GridField, points: np.ndarray, clearance: float) -> np.ndarray:
    """Push the (few) points nearer the head than ``clearance`` back out along the normal."""
    bad = np.flatnonzero(field.sample(points, gradient=False) < clearance)
    for _ in range(4):
        if len(bad) == 0:
            break
        s, n = field.normal(points[bad])
        points[bad] += np.maximum(clearance - s + 1e-3, 0.0)[:, None] * n
        bad = bad[field.sample(points[bad], gradient=False) < clearance]
    return points


def _dense_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], max(int(s[-1] / spacing), 1) + 1)
    return np.stack([np.interp(t, s, points[:, k]) for k in range(3)], axis=1)


def _away_from(p: np.ndarray, n: np.ndarray, anchor: np.ndarray) -> np.ndarray:
    """Unit tangent directions pointing away from each strand's parting point."""
    v = p - anchor
    v = v - np.einsum("ij,ij->i", v, n)[:, None] * n
    sideways = np.zeros_like(p)
    sideways[:, 0] = np.where(p[:, 0] >= 0, 1.0, -1.0)
    fallback = sideways - np.einsum("ij,ij->i", n, sideways)[:, None] * n
    small = np.linalg.norm(v, axis=1) < 1e-6
    v[small] = fallback[small]
    return _unit(v)


def _face_push(p: np.ndarray) -> np.ndarray:
    """A sideways steer for strands that would hang in front of the face (no fringe)."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    strength = (np.clip((85.0 - y) / 15.0, 0, 1) * np.clip((66.0 - np.abs(x)) / 12.0, 0, 1)
                * np.clip((z - 5.0) / 15.0, 0, 1))
    push = np.zeros_like(p)
    push[:, 0] = np.sign(x + 1e-9) * strength * 3.0
    return push
