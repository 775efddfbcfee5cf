"""Strand rendering: Kajiya-Kay tube shading, shadowing, coverage anti-aliasing, compositing.

Stages (each an OpenCL kernel in ``strands.cl`` and a NumPy twin here doing the same
float32 arithmetic in the same order; :mod:`._strands_cl` launches the kernels):

1. **Deep opacity maps** (``splat_first``, ``splat_opacity``; Yuksel & Keyser 2008): per
   light, a near-orthographic light camera; the first hair depth per map cell (a minimum
   over vertices, order independent), then the hair area seen from the light accumulated
   in depth layers below it (fixed point, order independent). The head's depth from each
   light comes from :func:`rasterize_mesh`.
2. **Vertices** (``shade_vertices``): projection through the camera (with distortion),
   the width in mm projected to pixels, and Kajiya-Kay shading (diffuse sin(T, L); two
   highlights sin(T', H)^e of tangents shifted along the tube's normal, after Scheuermann),
   each light attenuated by the hair in front of the vertex (transmittance exp(-density x
   hair coverage), from the deep opacity map) and by the head's shadow; ambient light
   attenuated by the mean hair transmittance toward the lights.
3. **Binning** (``bin_count``/``bin_fill``/``sort_tiles``): every segment goes to the
   square screen tiles its box touches, keyed ``mid-depth bits << 32 | start vertex``; each
   tile's keys are sorted (unique keys: a deterministic front-to-back order).
4. **Compositing** (``composite_tiles``, one work-group per tile): each segment deposits,
   on the pixels along its major axis, its band across that axis filtered by a one-pixel
   tent (so a strand of projected width w < 1 px leaves exactly w of "ink" per pixel of
   length, centred where it projects: fainter, never gone), depth-tested against the head,
   composited front to back per pixel (C += T a c, T *= 1 - a) until the pixel is opaque.

Lens distortion: strand vertices are projected with it (segments are straight between the
distorted vertices); the head is rasterised likewise (:func:`rasterize_mesh`).

Occlusion between strands is resolved per segment: segments composite in front-to-back
order of their mid-point depth (exact unless two segments cross in depth inside one pixel,
where the nearer mid-point wins: invisible at hair scale). The head occludes per pixel by a
depth test (fragments more than ``DEPTH_BIAS`` mm behind the head surface are dropped); what
the hair leaves uncovered shows the Lambert-shaded head (NumPy), else the background.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import NamedTuple

import numpy as np

from hairgraph.nodes.types import Camera, Mesh, Strands

from ._raster import rasterize_mesh

__all__ = ["render_strands", "render_passes", "RenderPasses", "DEFAULT_LIGHTS"]

# (dx, dy, dz, intensity): direction toward the light; in camera space by default (x right,
# y down, z forward): a key light above left in front, a fill from the right, a rim from behind.
DEFAULT_LIGHTS = ((-0.45, -0.75, -0.5, 1.5), (0.8, -0.2, -0.55, 0.45), (0.1, -0.5, 0.85, 0.9))

MAX_LIGHTS = 8
TILE = 32  # pixels per tile side
T_MIN = 1.0 / 512.0  # transmittance below which a pixel counts as opaque
DEPTH_BIAS = 0.5  # mm a hair fragment may lie behind the head surface and still show
PROFILE = 0.35  # how much a strand wider than a pixel darkens toward its silhouette
NEAR = 1.0  # mm; segments nearer to the camera plane are dropped
HEAD_BIAS = 2.0  # mm below the head's light-facing surface before a point is in its shadow
DEEP_LAYERS = 8  # depth layers of the deep opacity maps
DEEP_STEP = 3.0  # mm per layer
DEEP_SCALE = 4096.0  # fixed-point scale of the accumulated coverage
f32 = np.float32


# --------------------------------------------------------------------------- the scene


@dataclasses.dataclass
class _Scene:
    """Everything the kernels read, as host arrays (float32 / int32)."""

    P: np.ndarray  # (V, 3) float32 points
    strand_of: np.ndarray  # (V + 1,) int32 strand of each vertex (a sentinel -1 at the end)
    offsets: np.ndarray  # (S + 1,) int32
    strand_info: np.ndarray  # (S, 4) float32 albedo rgb, highlight shift jitter
    strand_phase: np.ndarray  # (S,) float32
    widths: np.ndarray | None  # (V,) float32 mm, or None (taper from the root width)
    shade: dict  # scalars and small vectors of shade_params_t
    light_cams: list  # of Camera, one per light
    cell: float  # light map cell size (mm)
    head_maps: np.ndarray  # concatenated head depth maps of the light cameras, inf = none
    map_offsets: np.ndarray  # start of each light's map in the concatenated maps
    head_centre: np.ndarray  # (3,) float64
    width: int
    height: int
    opacity: float
    visit: np.ndarray | None = None  # (V,) int32: the order the vertex kernels visit vertices in
    vertex_albedo: np.ndarray | None = None  # (V, 4) float32 per-vertex albedo rgb (and 0), or None


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    return v / np.maximum(n, 1e-12)


def _light_camera(direction: np.ndarray, lo: np.ndarray, hi: np.ndarray, cell: float) -> Camera:
    """A near-orthographic camera far along ``direction`` looking back at the box [lo, hi],
    with pixels of ``cell`` mm at the box centre."""
    z = -_unit(np.asarray(direction, np.float64))
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = _unit(np.cross(helper, z))
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo)) + cell
    dist = 50.0 * radius
    eye = centre - z * dist
    size = int(np.ceil(2 * radius / cell)) + 3
    f = dist / cell
    K = np.array([[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1]])
    return Camera(K, np.zeros(0), R, -R @ eye, size, size)


class _Groom(NamedTuple):
    """The view-independent part of a scene: the groom's arrays, its per-strand variations
    and its bounds."""

    P: np.ndarray
    strand_of: np.ndarray
    offsets: np.ndarray
    info: np.ndarray
    phase: np.ndarray
    widths: np.ndarray | None
    lo: np.ndarray
    hi: np.ndarray
    visit: np.ndarray
    vertex_albedo: np.ndarray | None


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """The low 21 bits of each value spread to every third bit (for a 3D Morton code)."""
    x = v.astype(np.uint64) & np.uint64(0x1FFFFF)
    for shift, m in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                     (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
        x = (x | (x << np.uint64(shift))) & np.uint64(m)
    return x


def visit_order(P: np.ndarray, offsets: np.ndarray, cell: float = 2.0) -> np.ndarray:
    """The order in which the vertex kernels visit the vertices: whole strands, root first,
    the strands sorted by the 3D Morton code of their roots on a grid of ``cell`` mm.

    Neighbouring roots grow neighbouring strands, so consecutive strands then read and
    write the same light-map cells while they are in the cache (grooms list their strands
    in follicle order, which is random over the scalp: a cache miss per vertex and light).
    What the kernels compute does not depend on the order (integer and minimum atomics, one
    output per vertex), so the images are the same in any order.

    Parameters
    ----------
    P : numpy.ndarray
        (V, 3) vertices, strand after strand.
    offsets : numpy.ndarray
        (S + 1,) start of each strand in ``P``.
    cell : float
        Grid step (mm) of the Morton code.

    Returns
    -------
    numpy.ndarray
        (V,) int32, a permutation of ``arange(V)``.

    Examples
    --------
    >>> P = np.array([[9, 0, 0], [9, 1, 0], [0, 0, 0], [0, 1, 0], [9, 0, 0.5]], np.float32)
    >>> visit_order(P, np.array([0, 2, 4, 5])).tolist()  # the strand rooted at x = 0 first
    [2, 3, 0, 1, 4]
    """
    offsets = np.asarray(offsets, np.int64)
    counts = np.diff(offsets)
    V = int(offsets[-1])
    if V == 0:
        return np.zeros(0, np.int32)
    nonempty = counts > 0
    roots = np.zeros((len(counts), 3), np.float64)
    roots[nonempty] = P[offsets[:-1][nonempty]]
    q = np.floor((roots - roots[nonempty].min(axis=0)) / float(cell)).clip(0, 0x1FFFFF).astype(np.int64)
    code = _spread_bits(q[:, 0]) | (_spread_bits(q[:, 1]) << np.uint64(1)) | (_spread_bits(q[:, 2]) << np.uint64(2))
    order = np.argsort(code, kind="stable")
    n = counts[order]
    start = np.cumsum(n) - n  # where each strand begins in the visiting order
    return (np.repeat(offsets[:-1][order] - start, n) + np.arange(V)).astype(np.int32)


_groom_lock = threading.Lock()
_groom_memo: list = []  # [(key objects, params, _Groom)]: the last groom prepared


def _groom(strands: Strands, p: dict) -> _Groom:
    """:func:`_prepare_groom`, remembered for the last groom (by the identity of its arrays,
    which are held so that the identities stay theirs, and the parameters it depends on):
    rendering one groom through several cameras (``eval.photos``, ``render.strands``)
    prepares it once."""
    arrays = (strands.points, strands.counts, strands.colors, strands.widths, strands.point_colors)
    params = (p["seed"], tuple(np.asarray(p["hair_color"], np.float64).ravel()), float(p["color_variation"]))
    with _groom_lock:
        if _groom_memo and all(a is b for a, b in zip(_groom_memo[0][0], arrays)) and _groom_memo[0][1] == params:
            return _groom_memo[0][2]
        g = _prepare_groom(strands, p)
        _groom_memo[:] = [(arrays, params, g)]
        return g


def _prepare_groom(strands: Strands, p: dict) -> _Groom:
    P = np.ascontiguousarray(np.asarray(strands.points, f32).reshape(-1, 3))
    counts = np.asarray(strands.counts, np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    if len(P) != offsets[-1]:
        raise ValueError(f"strands: counts sum to {offsets[-1]} but there are {len(P)} points")
    if len(P) >= 2**31 - 2:
        raise ValueError("strands: more than 2^31 points")
    if not np.all(np.isfinite(P)):
        raise ValueError("strands: points must be finite (found NaN or inf)")
    S = len(counts)
    strand_of = np.empty(len(P) + 1, np.int32)
    strand_of[:-1] = np.repeat(np.arange(S, dtype=np.int32), counts)
    strand_of[-1] = -1

    rng = np.random.default_rng(p["seed"])
    base = np.asarray(strands.colors, f32) if strands.colors is not None else \
        np.broadcast_to(np.asarray(p["hair_color"], f32), (S, 3))
    cv = float(p["color_variation"])
    # per strand: a brightness (log-normal), a smaller per-channel tint and a highlight
    # shift, so that neighbouring strands read as individual hairs
    gain = np.exp(cv * rng.standard_normal(S))
    tint = np.exp(0.25 * cv * rng.standard_normal((S, 3)))
    info = np.empty((S, 4), f32)
    info[:, :3] = np.clip(base * (gain[:, None] * tint), 0.0, 1.0)
    info[:, 3] = 0.2 * cv * rng.standard_normal(S)
    phase = rng.uniform(0, 1, S).astype(f32)
    if len(P):
        lo, hi = P.min(axis=0).astype(np.float64), P.max(axis=0).astype(np.float64)
    else:
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    widths = None if strands.widths is None else np.ascontiguousarray(np.asarray(strands.widths, f32))
    vertex_albedo = None
    if strands.point_colors is not None:
        # per-point colour: each vertex's own, with its strand's brightness and tint (the
        # same draws as above, so the per-strand variation is that of per-strand colours)
        pc = np.asarray(strands.point_colors, f32).reshape(-1, 3)
        if len(pc) != len(P):
            raise ValueError(f"strands: {len(pc)} point colours for {len(P)} points")
        vertex_albedo = np.zeros((len(P), 4), f32)
        vertex_albedo[:, :3] = np.clip(pc * (gain[:, None] * tint).astype(f32)[strand_of[:-1]], 0.0, 1.0)
    # (shared by every scene made from it: nothing writes into a scene's arrays)
    return _Groom(P, strand_of, offsets.astype(np.int32), info, phase, widths, lo, hi, visit_order(P, offsets),
                  vertex_albedo)


def _scene(strands: Strands, camera: Camera, head: Mesh | None, p: dict) -> _Scene:
    g = _groom(strands, p)
    P, strand_of, info, phase, lo, hi = g.P, g.strand_of, g.info, g.phase, g.lo.copy(), g.hi.copy()

    lights = np.asarray(p["lights"], np.float64).reshape(-1, 4)
    if not 1 <= len(lights) <= MAX_LIGHTS:
        raise ValueError(f"lights: 1 to {MAX_LIGHTS} lights are supported, got {len(lights)}")
    dirs = _unit(lights[:, :3])
    if p["light_space"] == "camera":
        dirs = dirs @ camera.R  # R^T d per row
    if head is not None:
        lo, hi = np.minimum(lo, head.vertices.min(axis=0)), np.maximum(hi, head.vertices.max(axis=0))
    if not np.all(np.isfinite(lo)):
        lo, hi = np.zeros(3), np.ones(3)
    centre = head.vertices.mean(axis=0) if head is not None else 0.5 * (lo + hi)
    cams = [_light_camera(d, lo, hi, float(p["shadow_cell"])) for d in dirs]
    cell = float(p["shadow_cell"])
    sizes = [c.width * c.height for c in cams]
    map_offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    head_maps = np.full(map_offsets[-1], np.inf, f32)
    if head is not None:
        for c, o in zip(cams, map_offsets):
            head_maps[o:o + c.width * c.height] = rasterize_mesh(head, c).depth.ravel()

    K = camera.K
    dist = np.zeros(5)
    d = np.asarray(camera.dist, np.float64).ravel()
    dist[:len(d)] = d[:5]
    shade = dict(R=camera.R, t=camera.t, fx=K[0, 0], fy=K[1, 1], skew=K[0, 1], cx=K[0, 2], cy=K[1, 2],
                 dist=dist, eye=camera.center, head_centre=centre, light_dir=dirs, light_intensity=lights[:, 3],
                 n_lights=len(lights), has_dist=int(np.any(dist != 0)),
                 ambient=p["ambient"], ks1=p["specular"][0], ks2=p["specular"][1], e1=p["exponents"][0],
                 e2=p["exponents"][1], s1=p["shifts"][0], s2=p["shifts"][1], density=p["shadow_density"],
                 root_width=p["width_mm"], tip_width=p["tip_width"], f_mean=0.5 * (K[0, 0] + K[1, 1]),
                 head_bias=HEAD_BIAS)
    return _Scene(P, strand_of, g.offsets, info, phase, g.widths, shade, cams, cell, head_maps,
                  map_offsets, centre, int(camera.width), int(camera.height), float(p["opacity"]), g.visit,
                  g.vertex_albedo)


# --------------------------------------------------------------------------- NumPy twins


def _xform(R, t, P):
    """R p + t in float32, in the kernel's order of operations."""
    R, t = np.asarray(R, f32), np.asarray(t, f32)
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    return [R[k, 0] * x + R[k, 1] * y + R[k, 2] * z + t[k] for k in range(3)]


def _unit3(x, y, z):
    s = np.fmax(np.sqrt(x * x + y * y + z * z), f32(1e-12))
    return x / s, y / s, z / s


def _light_cell(cam: Camera, offset: int, q):
    f, c = f32(cam.K[0, 0]), f32(cam.K[0, 2])
    u = f * q[0] / q[2] + c
    v = f * q[1] / q[2] + c
    hi = f32(cam.width - 1)
    ix = np.clip(u + f32(0.5), f32(0), hi).astype(np.int64)
    iy = np.clip(v + f32(0.5), f32(0), hi).astype(np.int64)
    return offset + iy * cam.width + ix


_LOG2 = [f32(c) for c in (-0.025790711864829063, 0.12146852910518646, -0.2773372232913971, 0.45715612173080444,
                          -0.7180331945419312, 1.4425348043441772)]
_EXP2 = [f32(c) for c in (0.00021796271903440356, 0.0012414237717166543, 0.009681276977062225, 0.0554824098944664,
                          0.24022991955280304, 0.6931470036506653)]


def _fast_log2(x):
    """The kernel's polynomial log2 of x > 0 (float32)."""
    bits = np.asarray(x, f32).view(np.int32)
    e = ((bits >> 23) - 127).astype(f32)
    t = ((bits & 0x007FFFFF) | 0x3F800000).view(f32) - f32(1)
    p = _LOG2[0] * t + _LOG2[1]
    for c in _LOG2[2:]:
        p = p * t + c
    return e + p * t


def _fast_exp2(y):
    """The kernel's polynomial exp2 (float32)."""
    y = np.clip(np.asarray(y, f32), f32(-126), f32(126))
    fi = np.floor(y)
    t = y - fi
    p = _EXP2[0] * t + _EXP2[1]
    for c in _EXP2[2:]:
        p = p * t + c
    p = p * t + f32(1)
    return (p.view(np.int32) + (fi.astype(np.int32) << 23)).view(f32)


def _fast_exp(x):
    return _fast_exp2(np.asarray(x, f32) * f32(1.44269504))


def _lobe(x, e):
    """x^e for x in [0, 1] (0 for x <= 0), as the kernel's ``lobe``."""
    return np.where(x > 0, _fast_exp2(e * _fast_log2(np.fmax(x, f32(1e-30)))), f32(0)).astype(f32)


def _wave(x):
    """The kernel's sine-like wave of period 1."""
    h = f32(4) * np.abs(x - np.floor(x) - f32(0.5)) - f32(1)
    return h * (f32(1.5) - f32(0.5) * h * h)


def _splat_first_numpy(sc: _Scene) -> np.ndarray:
    """Twin of ``splat_first``: raw first-hit maps (float32, inf where no hair)."""
    first = np.full(sc.map_offsets[-1], np.inf, f32)
    P = sc.P[::2]  # every second vertex, as the kernel
    for cam, off in zip(sc.light_cams, sc.map_offsets):
        q = _xform(cam.R, cam.t, P)
        np.minimum.at(first, _light_cell(cam, int(off), q), q[2])
    return first


def _dilate_first(sc: _Scene, first: np.ndarray) -> np.ndarray:
    """A cell's first hit is the nearest over its 3 x 3 neighbourhood, so sparse hair casts
    a continuous shadow rather than one per sampled cell."""
    out = np.empty_like(first)
    for cam, o in zip(sc.light_cams, sc.map_offsets):
        n = cam.width * cam.height
        out[o:o + n] = _min_filter(first[o:o + n].reshape(cam.height, cam.width), 3).ravel()
    return out


def _min_filter(a: np.ndarray, size: int) -> np.ndarray:
    """The minimum over each ``size`` x ``size`` neighbourhood, edges replicated: exactly
    ``scipy.ndimage.minimum_filter(a, size, mode="nearest")`` (a minimum has no rounding),
    by OpenCV's erosion, a tenth of the time."""
    import cv2

    a = np.ascontiguousarray(a, f32)
    return cv2.erode(a, np.ones((size, size), np.uint8), borderType=cv2.BORDER_REPLICATE)


def _vertex_width(sc: _Scene, idx, o0, o1):
    sp = sc.shade
    frac = (idx - o0).astype(f32) / np.maximum(o1 - o0 - 1, 1).astype(f32)
    if sc.widths is not None:
        return sc.widths[idx], frac
    return f32(sp["root_width"]) * (f32(1) + (f32(sp["tip_width"]) - f32(1)) * frac), frac


def _splat_opacity_numpy(sc: _Scene, first: np.ndarray) -> np.ndarray:
    """Twin of ``splat_opacity``: fixed-point hair coverage per (cell, layer), int32."""
    layers = np.zeros(sc.map_offsets[-1] * DEEP_LAYERS, np.int64)
    idx = np.arange(0, len(sc.P), 2)
    if not len(idx):
        return layers.astype(np.int32)
    s = sc.strand_of[idx].astype(np.int64)
    o0, o1 = sc.offsets[s].astype(np.int64), sc.offsets[s + 1].astype(np.int64)
    j = np.where(idx + 1 < o1, idx + 1, np.maximum(idx - 1, o0))
    P = sc.P[idx]
    d = sc.P[j] - P
    length = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
    area = f32(2) * _vertex_width(sc, idx, o0, o1)[0] * length
    for cam, off in zip(sc.light_cams, sc.map_offsets):
        q = _xform(cam.R, cam.t, P)
        cell = _light_cell(cam, int(off), q)
        c = f32(sc.cell)
        cover = area / (c * c)
        k = np.clip((np.fmax(q[2] - first[cell], f32(0)) / f32(DEEP_STEP)).astype(np.int64), 0, DEEP_LAYERS - 1)
        np.add.at(layers, cell * DEEP_LAYERS + k, (cover * f32(DEEP_SCALE) + f32(0.5)).astype(np.int32))
    return layers.astype(np.int32)


def _deep_cumulative(layers: np.ndarray) -> np.ndarray:
    """Per cell, the exclusive prefix sums of its layers' coverage and the total
    (cells x (DEEP_LAYERS + 1) float32)."""
    # integer prefix sums scaled by a power of two: exactly the float64 sums of the scaled
    # layers (each a multiple of 1 / DEEP_SCALE far inside float64's range), rounded once
    c = layers.reshape(-1, DEEP_LAYERS)
    cum = np.zeros((len(c), DEEP_LAYERS + 1), f32)
    np.multiply(np.cumsum(c, axis=1, dtype=np.int64), 1.0 / DEEP_SCALE, out=cum[:, 1:], casting="unsafe")
    return cum.ravel()


def _hair_optical(first, cum, cell, z):
    """Twin of ``hair_optical``: the hair coverage in front of depth z in each cell."""
    f0 = first[cell]
    hit = np.isfinite(f0)
    z = np.asarray(z, f32)
    d = np.fmin(np.fmax(z - np.where(hit, f0, z), f32(0)) / f32(DEEP_STEP), f32(DEEP_LAYERS))
    k = np.minimum(d.astype(np.int64), DEEP_LAYERS - 1)
    base = cell * (DEEP_LAYERS + 1)
    a, b = cum[base + k], cum[base + k + 1]
    inside = a + (d - k.astype(f32)) * (b - a)
    return np.where(hit, inside, f32(0)).astype(f32)


def _maps_numpy(sc: _Scene) -> tuple[np.ndarray, np.ndarray]:
    """The deep opacity maps: dilated first hits and cumulative coverage."""
    first = _dilate_first(sc, _splat_first_numpy(sc))
    return first, _deep_cumulative(_splat_opacity_numpy(sc, first))


def _project_numpy(sc: _Scene) -> np.ndarray:
    """Twin of ``project_vertices``: geo (V + 1, 4) float32 (u, v, camera z, width px; one
    spare vertex so that i + 1 is always valid)."""
    sp = sc.shade
    P = sc.P
    V = len(P)
    geo = np.zeros((V + 1, 4), f32)
    if V == 0:
        return geo
    s = sc.strand_of[:-1].astype(np.int64)
    o0, o1 = sc.offsets[s].astype(np.int64), sc.offsets[s + 1].astype(np.int64)
    xc = _xform(sp["R"], sp["t"], P)
    xn, yn = xc[0] / xc[2], xc[1] / xc[2]
    if sp["has_dist"]:
        k1, k2, p1, p2, k3 = (f32(v) for v in sp["dist"])
        two = f32(2)
        r2 = xn * xn + yn * yn
        radial = f32(1) + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        xd = xn * radial + two * p1 * xn * yn + p2 * (r2 + two * xn * xn)
        yd = yn * radial + p1 * (r2 + two * yn * yn) + two * p2 * xn * yn
        xn, yn = xd, yd
    geo[:V, 0] = f32(sp["fx"]) * xn + f32(sp["skew"]) * yn + f32(sp["cx"])
    geo[:V, 1] = f32(sp["fy"]) * yn + f32(sp["cy"])
    geo[:V, 2] = xc[2]
    wmm, _ = _vertex_width(sc, np.arange(V), o0, o1)
    geo[:V, 3] = wmm * f32(sp["f_mean"]) / xc[2]
    return geo


def _shade_numpy(sc: _Scene, first: np.ndarray, cum: np.ndarray, only: np.ndarray | None = None,
                 geo: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Twin of ``project_vertices`` and ``shade_vertices``: geo (V + 1, 4) and color (V + 1, 4)
    float32 (one spare vertex so that i + 1 is always valid). ``only``: the vertices to shade
    (bool, V or V + 1; the others' colours stay 0, as the kernel leaves them), default all;
    ``geo``: the projection where already made."""
    sp = sc.shade
    V = len(sc.P)
    geo = _project_numpy(sc) if geo is None else geo
    color = np.zeros((V + 1, 4), f32)
    if V == 0:
        return geo, color
    idx = np.arange(V) if only is None else np.flatnonzero(np.asarray(only, bool)[:V])
    if not len(idx):
        return geo, color
    Pall = sc.P
    P = Pall[idx]
    s = sc.strand_of[idx].astype(np.int64)
    o0, o1 = sc.offsets[s].astype(np.int64), sc.offsets[s + 1].astype(np.int64)
    nxt = np.zeros_like(P)
    has_next = idx + 1 < o1
    nxt[has_next] = Pall[idx[has_next] + 1] - P[has_next]
    prv = np.zeros_like(P)
    has_prev = idx > o0
    prv[has_prev] = P[has_prev] - Pall[idx[has_prev] - 1]
    un = _unit3(nxt[:, 0], nxt[:, 1], nxt[:, 2])
    up = _unit3(prv[:, 0], prv[:, 1], prv[:, 2])
    T = _unit3(un[0] + up[0], un[1] + up[1], un[2] + up[2])
    frac = (idx - o0).astype(f32) / np.maximum(o1 - o0 - 1, 1).astype(f32)

    eye, hc = np.asarray(sp["eye"], f32), np.asarray(sp["head_centre"], f32)
    Vd = _unit3(eye[0] - P[:, 0], eye[1] - P[:, 1], eye[2] - P[:, 2])
    rad = (P[:, 0] - hc[0], P[:, 1] - hc[1], P[:, 2] - hc[2])
    rt = rad[0] * T[0] + rad[1] * T[1] + rad[2] * T[2]
    N = _unit3(rad[0] - rt * T[0], rad[1] - rt * T[1], rad[2] - rt * T[2])
    info = sc.strand_info[s]
    if sc.vertex_albedo is not None:
        va = sc.vertex_albedo[idx]
        albedo = (va[:, 0], va[:, 1], va[:, 2])
    else:
        albedo = (info[:, 0], info[:, 1], info[:, 2])
    wobble = f32(0.04) * _wave(f32(3) * frac + sc.strand_phase[s])
    sh1 = f32(sp["s1"]) + info[:, 3] + wobble
    sh2 = f32(sp["s2"]) + info[:, 3] + wobble
    T1 = _unit3(T[0] + sh1 * N[0], T[1] + sh1 * N[1], T[2] + sh1 * N[2])
    T2 = _unit3(T[0] + sh2 * N[0], T[1] + sh2 * N[1], T[2] + sh2 * N[2])

    density = f32(sp["density"])
    rgb = [f32(0), f32(0), f32(0)]
    ambient_vis = f32(0)
    dot = lambda a, b: a[0] * b[0] + a[1] * b[1] + a[2] * b[2]  # noqa: E731
    for li, (cam, off) in enumerate(zip(sc.light_cams, sc.map_offsets)):
        L = tuple(f32(v) for v in sp["light_dir"][li])
        q = _xform(cam.R, cam.t, P)
        cell = _light_cell(cam, int(off), q)
        vis = _fast_exp(-density * _hair_optical(first, cum, cell, q[2]))
        ambient_vis = ambient_vis + vis
        hd = sc.head_maps[cell]  # inf where no head: the clip gives 1
        vis = vis * np.clip(f32(1) - (q[2] - hd - f32(sp["head_bias"])) / f32(2), f32(0), f32(1))
        vis = vis * f32(sp["light_intensity"][li])
        TL = dot(T, L)
        diffuse = np.sqrt(np.fmax(f32(1) - TL * TL, f32(0)))
        H = _unit3(L[0] + Vd[0], L[1] + Vd[1], L[2] + Vd[2])
        c1, c2 = dot(T1, H), dot(T2, H)
        spec1 = _lobe(f32(1) - c1 * c1, f32(0.5) * f32(sp["e1"]))
        spec2 = _lobe(f32(1) - c2 * c2, f32(0.5) * f32(sp["e2"]))
        facing = np.clip(f32(0.5) + f32(0.5) * dot(N, L), f32(0), f32(1))
        kd = diffuse * (f32(0.5) + f32(0.5) * facing)
        w1 = f32(sp["ks1"]) * spec1 * facing
        w2 = f32(sp["ks2"]) * spec2 * facing
        for k in range(3):
            rgb[k] = rgb[k] + vis * (albedo[k] * kd + w1 + w2 * albedo[k])
    amb = f32(sp["ambient"]) * ambient_vis / f32(len(sc.light_cams))
    for k in range(3):
        color[idx, k] = rgb[k] + amb * albedo[k]
    return geo, color


def _tile_far(head_depth: np.ndarray, width: int, height: int) -> np.ndarray:
    """Per screen tile, the farthest depth a fragment may have and still pass the head's
    depth test at every pixel of the tile (max of head depth + ``DEPTH_BIAS``, float32 as
    the compositing adds them; inf where some pixel has no head): a segment nearer than
    that nowhere in the tile is hidden there by the head (``bin_count``)."""
    tiles_x, tiles_y = -(-width // TILE), -(-height // TILE)
    far = np.full((tiles_y * TILE, tiles_x * TILE), -np.inf, f32)  # pad pixels: no constraint
    far[:height, :width] = np.asarray(head_depth, f32).reshape(height, width) + f32(DEPTH_BIAS)
    return np.ascontiguousarray(far.reshape(tiles_y, TILE, tiles_x, TILE).max(axis=(1, 3)).ravel())


def _segment_near(a_z: np.ndarray, b_z: np.ndarray) -> np.ndarray:
    """Twin of ``segment_near``: min(a, b) where max <= 2 min (every fragment of the segment
    is at least that far), else -inf (never culled)."""
    lo, hi = np.fmin(a_z, b_z), np.fmax(a_z, b_z)
    return np.where(hi <= f32(2) * lo, lo, f32(-np.inf)).astype(f32)


def _used_vertices(sc: _Scene, keys: np.ndarray) -> np.ndarray:
    """The vertices of the binned segments (bool, V + 1): the ones ``shade_vertices`` shades."""
    used = np.zeros(len(sc.P) + 1, bool)
    i = (keys & np.uint64(0xFFFFFFFF)).astype(np.int64)
    used[i] = True
    used[i + 1] = True
    return used


def _bin_numpy(sc: _Scene, geo: np.ndarray, tile_far: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, int]:
    """Twin of ``bin_count``/``bin_fill``/``sort_tiles``: tile offsets (ntiles + 1,) int32
    and the sorted keys (uint64) per tile; also tiles_x. ``tile_far`` (:func:`_tile_far`):
    segment-tile pairs hidden by the head are left out."""
    W, H = sc.width, sc.height
    tiles_x, tiles_y = -(-W // TILE), -(-H // TILE)
    ntiles = tiles_x * tiles_y
    V = len(sc.P)
    i = np.arange(max(V - 1, 0))
    a, b = geo[i], geo[i + 1]
    ok = (sc.strand_of[i + 1] == sc.strand_of[i]) & (a[:, 2] > f32(NEAR)) & (b[:, 2] > f32(NEAR))
    ok &= np.isfinite(a[:, 0]) & np.isfinite(a[:, 1]) & np.isfinite(b[:, 0]) & np.isfinite(b[:, 1])
    margin = f32(0.75) * np.fmax(a[:, 3], b[:, 3]) + f32(1.5)
    ts = f32(TILE)
    with np.errstate(invalid="ignore"):
        fx0 = np.floor((np.fmin(a[:, 0], b[:, 0]) - margin) / ts)
        fx1 = np.floor((np.fmax(a[:, 0], b[:, 0]) + margin) / ts)
        fy0 = np.floor((np.fmin(a[:, 1], b[:, 1]) - margin) / ts)
        fy1 = np.floor((np.fmax(a[:, 1], b[:, 1]) + margin) / ts)
        ok &= ~((fx1 < 0) | (fy1 < 0) | (fx0 >= tiles_x) | (fy0 >= tiles_y))
    i, fx0, fx1, fy0, fy1, a, b = i[ok], fx0[ok], fx1[ok], fy0[ok], fy1[ok], a[ok], b[ok]
    tx0, ty0 = np.fmax(fx0, 0).astype(np.int64), np.fmax(fy0, 0).astype(np.int64)
    tx1, ty1 = np.fmin(fx1, tiles_x - 1).astype(np.int64), np.fmin(fy1, tiles_y - 1).astype(np.int64)
    mid = f32(0.5) * (a[:, 2] + b[:, 2])
    key = (mid.view(np.uint32).astype(np.uint64) << np.uint64(32)) | i.astype(np.uint64)
    nx = tx1 - tx0 + 1
    n = nx * (ty1 - ty0 + 1)
    seg = np.repeat(np.arange(len(i)), n)
    k = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
    tile = (ty0[seg] + k // nx[seg]) * tiles_x + tx0[seg] + k % nx[seg]
    keys = key[seg]
    if tile_far is not None:
        keep = ~(_segment_near(a[:, 2], b[:, 2])[seg] > np.asarray(tile_far, f32)[tile])
        tile, keys = tile[keep], keys[keep]
    order = np.lexsort((keys, tile))
    tile_start = np.zeros(ntiles + 1, np.int64)
    tile_start[1:] = np.cumsum(np.bincount(tile, minlength=ntiles))
    return tile_start.astype(np.int32), keys[order], tiles_x


def _tent_cdf(x):
    """The kernel's ``tent_cdf``: the integral of max(0, 1 - |x|) up to x."""
    a = np.clip(x, f32(-1), f32(1))
    return np.where(a < 0, f32(0.5) * (a + f32(1)) * (a + f32(1)), f32(1) - f32(0.5) * (f32(1) - a) * (f32(1) - a))


_CHUNK_KEYS = 1 << 18  # segment-tile pairs per NumPy compositing batch (bounds its memory)


def _composite_numpy(sc: _Scene, geo, color, tile_start, keys, tiles_x, head_depth) -> np.ndarray:
    """Twin of ``composite_tiles``: (H * W, 4) float32 (r, g, b, T). Tiles own disjoint
    pixels, so they are composited in batches of whole tiles."""
    out = np.zeros((sc.width * sc.height, 4), f32)
    out[:, 3] = 1.0
    ntiles = len(tile_start) - 1
    t0 = 0
    while t0 < ntiles:
        # as many whole tiles as fit in a batch (at least one)
        t1 = int(np.searchsorted(tile_start, tile_start[t0] + _CHUNK_KEYS, side="right")) - 1
        t1 = min(max(t1, t0 + 1), ntiles)
        _composite_tiles_numpy(sc, geo, color, tile_start, keys, tiles_x, head_depth, out, t0, t1)
        t0 = t1
    return out


def _composite_tiles_numpy(sc, geo, color, tile_start, keys, tiles_x, head_depth, out, t0, t1) -> None:
    """Composite tiles [t0, t1) into ``out``."""
    W, H = sc.width, sc.height
    k0, k1 = int(tile_start[t0]), int(tile_start[t1])
    if k0 == k1:
        return
    tiles = t0 + np.repeat(np.arange(t1 - t0), np.diff(tile_start[t0:t1 + 1]))
    keys = keys[k0:k1]
    order = np.arange(len(keys))
    vi = (keys & np.uint64(0xFFFFFFFF)).astype(np.int64)
    ga, gb = geo[vi], geo[vi + 1]
    ca, cb = color[vi, :3], color[vi + 1, :3]
    x0 = (tiles % tiles_x) * TILE
    y0 = (tiles // tiles_x) * TILE
    x1 = np.minimum(x0 + TILE, W)
    y1 = np.minimum(y0 + TILE, H)
    dx = gb[:, 0] - ga[:, 0]
    dy = gb[:, 1] - ga[:, 1]
    xmajor = np.abs(dx) >= np.abs(dy)
    a0 = np.where(xmajor, ga[:, 0], ga[:, 1])
    da = np.where(xmajor, dx, dy)
    b0 = np.where(xmajor, ga[:, 1], ga[:, 0])
    db = np.where(xmajor, dy, dx)
    keep = da != 0
    with np.errstate(divide="ignore", invalid="ignore"):
        stretch = np.sqrt(dx * dx + dy * dy) / np.abs(da)
    alo, ahi = np.where(xmajor, x0, y0), np.where(xmajor, x1, y1)
    blo, bhi = np.where(xmajor, y0, x0), np.where(xmajor, y1, x1)
    as_ = np.fmax(np.ceil(np.fmin(a0, a0 + da)), alo.astype(f32)).astype(np.int64)
    ae = np.fmin(np.floor(np.fmax(a0, a0 + da)), (ahi - 1).astype(f32)).astype(np.int64)
    n_a = np.where(keep, np.maximum(ae - as_ + 1, 0), 0)
    # expand to (item, a)
    it = np.repeat(np.arange(len(vi)), n_a)
    a = (as_[it] + (np.arange(len(it)) - np.repeat(np.cumsum(n_a) - n_a, n_a))).astype(f32)
    t = (a - a0[it]) / da[it]
    ok = (t >= 0) & (t < 1)
    it, a, t = it[ok], a[ok], t[ok]
    bc = b0[it] + t * db[it]
    wpx = ga[it, 3] + t * (gb[it, 3] - ga[it, 3])
    hw = f32(0.5) * wpx * stretch[it]
    bs = np.fmax(np.ceil(bc - hw - f32(1)), blo[it].astype(f32)).astype(np.int64)
    be = np.fmin(np.floor(bc + hw + f32(1)), (bhi[it] - 1).astype(f32)).astype(np.int64)
    z = ga[it, 2] + t * (gb[it, 2] - ga[it, 2])
    col = ca[it] + t[:, None] * (cb[it] - ca[it])
    wide = f32(PROFILE) * np.clip(wpx - f32(1), f32(0), f32(1))
    n_b = np.maximum(be - bs + 1, 0)
    # expand to (item, a, b)
    j = np.repeat(np.arange(len(it)), n_b)
    b = (bs[j] + (np.arange(len(j)) - np.repeat(np.cumsum(n_b) - n_b, n_b))).astype(f32)
    bcj, hwj = bc[j], hw[j]
    cov = _tent_cdf(b - bcj + hwj) - _tent_cdf(b - bcj - hwj)
    itj = it[j]
    x = np.where(xmajor[itj], a[j], b).astype(np.int64)
    y = np.where(xmajor[itj], b, a[j]).astype(np.int64)
    pix = y * W + x
    ok = (cov > 0) & ~(z[j] > head_depth.ravel()[pix] + f32(DEPTH_BIAS))
    j, b, cov, pix = j[ok], b[ok], cov[ok], pix[ok]
    alpha = f32(sc.opacity) * np.fmin(cov, f32(1))
    s = (b - bc[j]) / np.fmax(hw[j], f32(0.5))
    shade = f32(1) - wide[j] * np.fmin(s * s, f32(1))
    rank = order[it[j]]
    if not len(pix):
        return
    # per pixel, fragments in the tile list's order; then composite layer by layer (the
    # k-th fragment of every pixel at once), which is the kernel's sequential loop per pixel
    srt = np.lexsort((rank, pix))
    pix, alpha, shade, j = pix[srt], alpha[srt], shade[srt], j[srt]
    first = np.r_[0, np.flatnonzero(np.diff(pix)) + 1]
    layer = np.arange(len(pix)) - np.repeat(first, np.diff(np.r_[first, len(pix)]))
    by_layer = np.argsort(layer, kind="stable")
    bounds = np.r_[0, np.cumsum(np.bincount(layer))]
    for k in range(len(bounds) - 1):
        sel = by_layer[bounds[k]:bounds[k + 1]]
        p = pix[sel]
        T = out[p, 3]
        live = T > f32(T_MIN)
        if not live.any():
            continue
        sel, p, T = sel[live], p[live], T[live]
        wt = T * alpha[sel] * shade[sel]
        out[p, :3] += wt[:, None] * col[j[sel]]
        out[p, 3] = T * (f32(1) - alpha[sel])


def _direction_colors(sc: _Scene, geo: np.ndarray) -> np.ndarray:
    """Per-vertex "colours" of the direction pass, (V + 1, 4) float32: the unit image-space
    tangent root to tip (central difference of the projected vertices ``geo[:, :2]``; one
    sided at the root and tip) in r, g and 1 in b, so that compositing them as colours gives
    per pixel the coverage-weighted sum of the visible hair's directions (r, g) and of its
    weights (b)."""
    V = len(sc.P)
    color = np.zeros((V + 1, 4), f32)
    if V == 0:
        return color
    uv = np.asarray(geo[:V, :2], f32)
    s = sc.strand_of[:-1].astype(np.int64)
    idx = np.arange(V)
    has_next = idx + 1 < sc.offsets[s + 1]
    has_prev = idx > sc.offsets[s]
    nxt = np.zeros((V, 2), f32)
    prv = np.zeros((V, 2), f32)
    nxt[has_next] = uv[1:][has_next[:-1]] - uv[:-1][has_next[:-1]]
    prv[has_prev] = uv[has_prev] - uv[idx[has_prev] - 1]

    def unit(d):
        n = np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
        return np.where(n > 0, d / np.maximum(n, f32(1e-12)), f32(0))

    t = unit(unit(nxt) + unit(prv))
    color[:V, :2] = t
    color[:V, 2] = 1.0
    return color


# --------------------------------------------------------------------------- the head


def _map_visibility(sc: _Scene, first: np.ndarray, cum: np.ndarray, X: np.ndarray,
                    normals: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Per light, the visibility of surface points X (the head): the hair's deep shadow and
    the head's own cast shadow (points lifted along their normals against shadow acne);
    and the mean hair transmittance (ambient occlusion)."""
    from scipy.ndimage import gaussian_filter

    out = []
    density = float(sc.shade["density"])
    ambient = np.zeros(len(X), f32)
    # skin scatters light under hair: its shadows are soft, so look up maps blurred by ~2 cells
    # (only over the cells the points look up, plus the filters' reach: a filter's value at
    # a cell depends on its reach alone, so the crop gives the whole map's values there)
    Xl = X + 1.5 * normals
    soft_first = np.full_like(first, np.inf)
    cum = cum.reshape(-1, DEEP_LAYERS + 1)  # (cells, layers + 1), flat or a view of the device's records
    soft_cum = np.zeros(len(cum) * (DEEP_LAYERS + 1), f32)
    reach = int(4.0 * 2.0 + 0.5)  # gaussian_filter's radius (truncate 4, sigma 2); the minimum's is 2
    for cam, off in zip(sc.light_cams, sc.map_offsets):
        if not len(X):
            break
        q = np.einsum("ij,kj->ik", Xl, cam.R) + cam.t
        u0 = np.clip(np.floor(cam.K[0, 0] * q[:, 0] / q[:, 2] + cam.K[0, 2]), 0, cam.width - 2)
        v0 = np.clip(np.floor(cam.K[0, 0] * q[:, 1] / q[:, 2] + cam.K[0, 2]), 0, cam.height - 2)
        ok = np.isfinite(u0) & np.isfinite(v0)
        if not ok.any():
            continue
        r0, r1 = int(v0[ok].min()), int(v0[ok].max()) + 2  # the looked-up rows [r0, r1)
        c0, c1 = int(u0[ok].min()), int(u0[ok].max()) + 2
        R0, R1 = max(r0 - reach, 0), min(r1 + reach, cam.height)
        C0, C1 = max(c0 - reach, 0), min(c1 + reach, cam.width)
        n = cam.width * cam.height
        f = first[off:off + n].reshape(cam.height, cam.width)
        sf = soft_first[off:off + n].reshape(cam.height, cam.width)
        sf[r0:r1, c0:c1] = _min_filter(f[R0:R1, C0:C1], 5)[r0 - R0:r1 - R0, c0 - C0:c1 - C0]
        c = cum[off:off + n].reshape(cam.height, cam.width, -1)
        scm = soft_cum[off * (DEEP_LAYERS + 1):(off + n) * (DEEP_LAYERS + 1)].reshape(cam.height, cam.width, -1)
        scm[r0:r1, c0:c1] = gaussian_filter(c[R0:R1, C0:C1], sigma=(2.0, 2.0, 0.0),
                                            mode="nearest")[r0 - R0:r1 - R0, c0 - C0:c1 - C0]
    first, cum = soft_first, soft_cum
    for cam, off in zip(sc.light_cams, sc.map_offsets):
        q = np.einsum("ij,kj->ik", Xl, cam.R) + cam.t
        u = cam.K[0, 0] * q[:, 0] / q[:, 2] + cam.K[0, 2]
        v = cam.K[0, 0] * q[:, 1] / q[:, 2] + cam.K[0, 2]
        z = q[:, 2].astype(f32)
        # bilinear over the four nearest cells: skin shows soft shadow edges, not map cells
        u0 = np.clip(np.floor(u), 0, cam.width - 2)
        v0 = np.clip(np.floor(v), 0, cam.height - 2)
        fu, fv = np.clip(u - u0, 0, 1), np.clip(v - v0, 0, 1)
        optical = np.zeros(len(X))
        head_vis = np.zeros(len(X))
        for du, dv, wgt in ((0, 0, (1 - fu) * (1 - fv)), (1, 0, fu * (1 - fv)), (0, 1, (1 - fu) * fv),
                            (1, 1, fu * fv)):
            cell = off + (v0.astype(np.int64) + dv) * cam.width + u0.astype(np.int64) + du
            optical += wgt * _hair_optical(first, cum, cell, z)
            with np.errstate(invalid="ignore"):
                hd = sc.head_maps[cell].astype(np.float64)
                head_vis += wgt * np.where(np.isfinite(hd), np.clip(1.0 - (q[:, 2] - hd - 1.0) / 2.0, 0, 1), 1.0)
        vis = np.exp(-density * optical)
        ambient += vis.astype(f32)
        vis = vis * head_vis
        out.append(vis.astype(f32))
    return out, ambient / f32(len(sc.light_cams))


def _shade_head(sc: _Scene, raster, head: Mesh, first: np.ndarray, cum: np.ndarray, p: dict,
                seen: np.ndarray):
    """Lambert shading of the head pixels ``seen`` through the hair (interpolated vertex
    normals, the hair's and the head's shadows, ambient): the image under the hair."""
    under = np.empty((sc.height, sc.width, 3), f32)
    under[:] = np.asarray(p["background"], f32)
    mask = (raster.face >= 0) & seen
    if not mask.any():
        return under
    X = raster.position[mask].astype(np.float64)
    tri = head.faces[raster.face[mask]]
    A, B, C = (head.vertices[tri[:, k]] for k in range(3))
    v0, v1, v2 = B - A, C - A, X - A
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-300)
    b1 = (d11 * d20 - d01 * d21) / den
    b2 = (d00 * d21 - d01 * d20) / den
    b0 = 1 - b1 - b2
    N = _unit(b0[:, None] * head.normals[tri[:, 0]] + b1[:, None] * head.normals[tri[:, 1]]
              + b2[:, None] * head.normals[tri[:, 2]])
    # shadows are found at the mesh vertices and interpolated (the head's triangles are a
    # few mm, about the softness of shadows on skin); Lambert's N.L per pixel
    vis_v, ambient_v = _map_visibility(sc, first, cum, np.asarray(head.vertices, np.float64),
                                       np.asarray(head.normals, np.float64))

    def interpolate(values):
        return (b0 * values[tri[:, 0]] + b1 * values[tri[:, 1]] + b2 * values[tri[:, 2]]).astype(f32)

    light = f32(p["ambient"]) * interpolate(ambient_v)
    for L, intensity, v in zip(sc.shade["light_dir"], sc.shade["light_intensity"], vis_v):
        light += f32(intensity) * interpolate(v) * np.maximum(np.einsum("ij,j->i", N, L), 0.0).astype(f32)
    under[mask] = light[:, None] * np.asarray(p["skin_color"], f32)
    return under


# --------------------------------------------------------------------------- public function


class RenderPasses(NamedTuple):
    """What :func:`render_passes` returns: the picture and the hair's own layers.

    ``rgba``: (H, W, 4) float32 linear RGBA, exactly :func:`render_strands`'s image.
    ``hair_alpha``: (H, W) float32, the coverage of hair alone (1 - its transmittance),
    occluded by the head but not counting it. ``direction``: (H, W, 3) float32 or None: per
    pixel the coverage-weighted sum of the visible hair's unit image-space directions, root
    to tip (u, v: x right, y down), and of the weights; (u, v) / weight is the mean direction
    and its length, at most 1, how much the visible strands agree.
    """

    rgba: np.ndarray
    hair_alpha: np.ndarray
    direction: np.ndarray | None


def render_strands(strands: Strands, camera: Camera, *, head: Mesh | None = None,
                   hair_color=(0.20, 0.11, 0.055), color_variation: float = 0.25,
                   lights=DEFAULT_LIGHTS, light_space: str = "camera", ambient: float = 0.06,
                   width_mm: float = 0.08, tip_width: float = 0.5, opacity: float = 0.9,
                   specular=(0.3, 0.3), exponents=(80.0, 20.0), shifts=(-0.1, 0.12),
                   shadow_density: float = 1.0, shadow_cell: float = 1.0,
                   skin_color=(0.55, 0.36, 0.28), background=(0.18, 0.18, 0.18), seed: int = 0,
                   backend: str = "auto") -> np.ndarray:
    """Render strands (and optionally the head) through a camera, as a linear RGBA image.

    Parameters
    ----------
    strands : Strands
        Polylines root first, mm. Their ``widths`` (mm, per point) and ``colors`` (linear
        RGB per strand) are used when set.
    camera : Camera
        The view (its lens distortion included); the image is ``camera.height`` x
        ``camera.width``.
    head : Mesh, optional
        Rendered Lambert-shaded, occluding the strands behind it and casting shadows.
    hair_color : (r, g, b)
        Linear albedo of the hair where ``strands.colors`` is not set.
    color_variation : float
        Standard deviation of the per-strand log brightness (and a quarter of it per
        channel); also scales the jitter of the highlight shift.
    lights : sequence of (dx, dy, dz, intensity)
        Directions toward each light (1 to 8 lights) and their intensities.
    light_space : {"camera", "world"}
        Whether light directions are in camera coordinates (x right, y down, z forward;
        every view lit alike, like a studio photograph) or world coordinates.
    ambient : float
        Ambient light, attenuated for hair by its radial depth below the hair surface.
    width_mm : float
        Hair width at the root (mm) where ``strands.widths`` is not set.
    tip_width : float
        Width at the tip as a fraction of ``width_mm`` (linear taper).
    opacity : float
        Opacity of a hair covering a pixel completely.
    specular : (float, float)
        Strengths of the primary (white) and secondary (hair coloured) highlights.
    exponents : (float, float)
        Kajiya-Kay specular exponents of the two highlights.
    shifts : (float, float)
        Tangent shifts of the two highlights along the strand's normal (Scheuermann):
        negative toward the root.
    shadow_density : float
        Optical density of hair for self-shadowing and ambient occlusion: light through
        hair whose area seen from the light covers the area c times is attenuated by
        exp(-shadow_density c) (0 disables shadows from hair).
    shadow_cell : float
        Shadow map cell size (mm).
    skin_color : (r, g, b)
        Linear albedo of the head.
    background : (r, g, b)
        Linear colour where neither hair nor head is.
    seed : int
        Seed of the per-strand variations.
    backend : {"auto", "numpy", "opencl"}
        Run the kernels on OpenCL (default where available) or their NumPy twins.

    Returns
    -------
    numpy.ndarray
        (H, W, 4) float32 linear RGBA. RGB includes the background; alpha is the coverage
        of hair and head (so with a black background the image is premultiplied).

    Notes
    -----
    Paper §7 renders grooms for comparison with the photographs. Shading is Kajiya-Kay
    (diffuse sin(T, L), specular sin(T', H)^e of a tangent T' shifted along the tube's
    normal: Scheuermann's two highlights), per vertex, interpolated along each segment.
    Coverage: the strand's band along the segment's minor axis, filtered by a tent of one
    pixel radius, so the coverage summed across the strand equals its projected width and
    its centroid is the projected centre line, at any width; alpha =
    ``opacity`` x coverage. Compositing: segments front to back (sorted by mid-point depth),
    per pixel C += T a c, T *= (1 - a), depth-tested against the head. A pixel stops
    accumulating once its transmittance is below 1/512.

    Examples
    --------
    >>> import numpy as np
    >>> from hairgraph.nodes.types import Camera, Strands
    >>> cam = Camera(np.array([[200., 0, 31.5], [0, 200., 23.5], [0, 0, 1]]), np.zeros(0),
    ...              np.eye(3), np.array([0., 0, 100]), 64, 48)
    >>> pts = np.array([[-10., 0, 0], [10., 0, 0]], np.float32)
    >>> s = Strands(pts, np.array([2], np.int32), np.array([0], np.int32), np.array([0], np.int32))
    >>> img = render_strands(s, cam, width_mm=1.0, background=(0, 0, 0), backend="numpy")
    >>> img.shape, bool(img[23, 32, 3] > 0.5), float(img[0, 0, 3])
    ((48, 64, 4), True, 0.0)
    """
    return render_passes(strands, camera, head=head, hair_color=hair_color, color_variation=color_variation,
                         lights=lights, light_space=light_space, ambient=ambient, width_mm=width_mm,
                         tip_width=tip_width, opacity=opacity, specular=specular, exponents=exponents,
                         shifts=shifts, shadow_density=shadow_density, shadow_cell=shadow_cell,
                         skin_color=skin_color, background=background, seed=seed, backend=backend).rgba


def render_passes(strands: Strands, camera: Camera, *, head: Mesh | None = None, direction: bool = False,
                  hair_color=(0.20, 0.11, 0.055), color_variation: float = 0.25,
                  lights=DEFAULT_LIGHTS, light_space: str = "camera", ambient: float = 0.06,
                  width_mm: float = 0.08, tip_width: float = 0.5, opacity: float = 0.9,
                  specular=(0.3, 0.3), exponents=(80.0, 20.0), shifts=(-0.1, 0.12),
                  shadow_density: float = 1.0, shadow_cell: float = 1.0,
                  skin_color=(0.55, 0.36, 0.28), background=(0.18, 0.18, 0.18), seed: int = 0,
                  backend: str = "auto") -> RenderPasses:
    """:func:`render_strands`'s picture together with the hair's coverage and direction.

    Parameters
    ----------
    strands, camera, head
        As :func:`render_strands`.
    direction : bool
        Also composite the direction pass (a second compositing of the same sorted
        segments, with each vertex's image-space tangent as its colour).
    hair_color, color_variation, lights, light_space, ambient, width_mm, tip_width, opacity, \
specular, exponents, shifts, shadow_density, shadow_cell, skin_color, background, seed, backend
        As :func:`render_strands`.

    Returns
    -------
    RenderPasses
        ``rgba`` (the image of :func:`render_strands`), ``hair_alpha`` (hair coverage
        without the head) and ``direction`` (None unless asked for).

    Notes
    -----
    The direction pass runs the compositing stage once more on the binned and sorted
    segments of the picture, so it resolves occlusion (between strands, and by the head)
    exactly as the picture does: what it reports is the direction of the hair one sees.
    The photo-consistency evaluation (``eval.photos``) compares the silhouette
    (``hair_alpha``) with a capture's hair masks and the direction with the parting's.

    Examples
    --------
    >>> import numpy as np
    >>> from hairgraph.nodes.types import Camera, Strands
    >>> cam = Camera(np.array([[200., 0, 31.5], [0, 200., 23.5], [0, 0, 1]]), np.zeros(0),
    ...              np.eye(3), np.array([0., 0, 100]), 64, 48)
    >>> pts = np.array([[10., 0, 0], [-10., 0, 0]], np.float32)  # root at +x: runs toward -u
    >>> s = Strands(pts, np.array([2], np.int32), np.array([0], np.int32), np.array([0], np.int32))
    >>> out = render_passes(s, cam, width_mm=1.0, direction=True, backend="numpy")
    >>> d = out.direction[23, 32]
    >>> bool(out.hair_alpha[23, 32] > 0.5), float(np.round(d[0] / d[2], 3)), float(d[1])
    (True, -1.0, 0.0)
    """
    from hairgraph.nodes._opencl import resolve_backend

    params = dict(hair_color=hair_color, color_variation=color_variation, lights=lights,
                  light_space=light_space, ambient=ambient, width_mm=width_mm, tip_width=tip_width,
                  opacity=opacity, specular=specular, exponents=exponents, shifts=shifts,
                  shadow_density=shadow_density, shadow_cell=shadow_cell, skin_color=skin_color,
                  background=background, seed=seed)
    sc = _scene(strands, camera, head, params)
    if head is not None:
        raster = rasterize_mesh(head, camera)
        head_depth = raster.depth
    else:
        raster = None
        head_depth = np.full((sc.height, sc.width), np.inf, f32)
    if resolve_backend(backend, "render.strands") == "opencl":
        from ._strands_cl import render_opencl

        rgbt, first, cum, dirt = render_opencl(sc, head_depth, direction=direction)
    else:
        first, cum = _maps_numpy(sc)
        geo = _project_numpy(sc)
        tile_start, keys, tiles_x = _bin_numpy(sc, geo, _tile_far(head_depth, sc.width, sc.height))
        _, color = _shade_numpy(sc, first, cum, only=_used_vertices(sc, keys), geo=geo)
        rgbt = _composite_numpy(sc, geo, color, tile_start, keys, tiles_x, head_depth)
        dirt = None
        if direction:
            dirt = _composite_numpy(sc, geo, _direction_colors(sc, geo), tile_start, keys, tiles_x, head_depth)
    rgbt = rgbt.reshape(sc.height, sc.width, 4)
    T = rgbt[..., 3:4]
    if head is not None:
        head_mask = raster.face >= 0
        # only where the hair leaves the head visible: where the hair is opaque (T <= T_MIN)
        # its contribution T x skin is below 1/512 and left out, as fragments there are
        under = _shade_head(sc, raster, head, first, cum, params, seen=T[..., 0] > f32(T_MIN))
    else:
        under = np.empty((sc.height, sc.width, 3), f32)
        under[:] = np.asarray(background, f32)
        head_mask = np.zeros((sc.height, sc.width), bool)
    img = np.empty((sc.height, sc.width, 4), f32)
    img[..., :3] = rgbt[..., :3] + T * under
    img[..., 3] = np.where(head_mask, f32(1), f32(1) - T[..., 0])
    hair_alpha = np.ascontiguousarray(f32(1) - T[..., 0])
    if dirt is not None:
        dirt = np.ascontiguousarray(dirt.reshape(sc.height, sc.width, 4)[..., :3])
    return RenderPasses(img, hair_alpha, dirt)
