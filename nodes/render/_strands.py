"""Strand rendering: Kajiya-Kay tube shading, shadowing, coverage anti-aliasing, compositing.

The work splits in two:

1. **Preparation** (NumPy, shared by both backends): strand vertices are projected through the
   camera (with its distortion), shaded per vertex (Kajiya-Kay diffuse and two shifted
   specular lobes, per light, attenuated by a deep-shadow estimate and the head's shadow),
   their width in mm projected to pixels; segments are sorted front to back (by mid-point
   camera depth, quantised to 16 bits, ties in strand order) and binned into square screen
   tiles. The head mesh is rasterised (:func:`rasterize_mesh`) and Lambert shaded.
2. **Coverage and compositing**, per tile: each segment deposits, on the pixels along its
   major axis, the overlap of each pixel's box with the strand's band (so a strand of
   projected width w < 1 px leaves exactly w of "ink" per pixel of length and looks fainter,
   never vanishes), depth-tested against the head, composited front to back per pixel
   (C += T a c, T *= 1 - a) until the pixel is opaque. That is an OpenCL kernel
   (``strands.cl``, one work-group per tile) and its NumPy twin :func:`_composite_numpy`,
   which performs the same float32 operations in the same order.

Occlusion between strands is resolved per segment: segments composite in front-to-back
order of their mid-point depth (exact unless two segments cross in depth inside one pixel,
where the nearer mid-point wins: invisible at hair scale). The head occludes per pixel by a
depth test (fragments more than ``depth_bias`` mm behind the head surface are dropped);
what the hair leaves uncovered shows the shaded head, else the background.
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from hairgraph.nodes.types import Camera, Mesh, Strands

from ._raster import rasterize_mesh

__all__ = ["render_strands", "DEFAULT_LIGHTS"]

# (dx, dy, dz, intensity): direction toward the light; in camera space by default (x right,
# y down, z forward): a key light above left in front, a fill from the right, a rim from behind.
DEFAULT_LIGHTS = ((-0.45, -0.75, -0.5, 2.2), (0.8, -0.2, -0.55, 0.7), (0.1, -0.5, 0.85, 1.4))

TILE = 32  # pixels per tile side
T_MIN = 1.0 / 1024.0  # transmittance below which a pixel counts as opaque
DEPTH_BIAS = 0.5  # mm a hair fragment may lie behind the head surface and still show
PROFILE = 0.35  # how much a strand wider than a pixel darkens toward its silhouette
NEAR = 1.0  # mm; segments nearer to the camera plane are dropped


@dataclasses.dataclass
class _Prepared:
    """What both compositing backends consume."""

    geo: np.ndarray  # (V, 4) float32 u, v, z, width_px per vertex
    color: np.ndarray  # (V, 4) float32 linear r, g, b, 0 per vertex
    tile_start: np.ndarray  # (ntiles + 1,) int32
    items: np.ndarray  # (K,) int32 segment start vertices, front to back within each tile
    head_depth: np.ndarray  # (H, W) float32, inf where no head
    under: np.ndarray  # (H, W, 3) float32: the shaded head, else the background
    head_mask: np.ndarray  # (H, W) bool
    width: int
    height: int
    tiles_x: int
    opacity: float


# --------------------------------------------------------------------------- geometry helpers


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    return v / np.maximum(n, 1e-12)


# (N, 3) @ (3, 3) through BLAS is very slow for tall, thin arrays when threads are busy;
# einsum's own loop is not
def _transform(X: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """R X + t for points (N, 3)."""
    return np.einsum("ij,kj->ik", X, R) + t


def _dot(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (N, 3) with one vector (3,)."""
    return np.einsum("ij,j->i", A, v)


def _project(camera: Camera, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) with distortion, as Camera.project, and camera z (N,)."""
    from hairgraph.nodes.types import _distort

    xc = _transform(X, camera.R, camera.t)
    z = xc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xn = xc[:, :2] / z[:, None]
    xn = _distort(xn, np.asarray(camera.dist, np.float64))
    K = camera.K
    uv = np.empty_like(xn)
    uv[:, 0] = K[0, 0] * xn[:, 0] + K[0, 1] * xn[:, 1] + K[0, 2]
    uv[:, 1] = K[1, 1] * xn[:, 1] + K[1, 2]
    uv[z <= 0] = np.nan
    return uv, z


def _light_camera(direction: np.ndarray, lo: np.ndarray, hi: np.ndarray, cell: float) -> Camera:
    """A (nearly orthographic) camera far along ``direction`` looking back at the box
    [lo, hi], with pixels of ``cell`` mm at the box centre."""
    z = -_unit(direction)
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


class _ShadowMap:
    """Light visibility from one direction: a deep-shadow estimate from the hair (optical
    depth grows with the distance below the first hair the light meets) times the head's
    hard shadow."""

    def __init__(self, direction, points, head, lo, hi, cell, density):
        self.cam = _light_camera(direction, lo, hi, cell)
        self.density = density
        self.cell = cell
        W = self.cam.width
        uv, z = self._project(points)
        self.first = np.full(W * W, np.inf, np.float32)
        if len(points):
            np.minimum.at(self.first, self._index(uv), z.astype(np.float32))
        self.first = self._spread(self.first.reshape(W, W))
        self.head = rasterize_mesh(head, self.cam).depth if head is not None else None

    def _project(self, X):
        xc = _transform(np.asarray(X, np.float64), self.cam.R, self.cam.t)
        uv = xc[:, :2] / xc[:, 2:3] * self.cam.K[0, 0] + self.cam.K[:2, 2]
        return uv, xc[:, 2]

    def _index(self, uv):
        W = self.cam.width
        ij = np.clip(np.rint(uv).astype(np.int64), 0, W - 1)
        return ij[:, 1] * W + ij[:, 0]

    @staticmethod
    def _spread(first):
        # a cell's first hit is the nearest over its neighbourhood, so sparse hair casts
        # a continuous shadow rather than one per sampled cell
        from scipy.ndimage import minimum_filter

        return minimum_filter(first, size=3, mode="nearest").ravel()

    def visibility(self, X: np.ndarray, *, head_bias: float = 2.0, hair: bool = True) -> np.ndarray:
        uv, z = self._project(X)
        idx = self._index(uv)
        vis = np.ones(len(X), np.float32)
        if hair:
            below = np.maximum(z - self.first[idx], 0.0)
            below[~np.isfinite(below)] = 0.0
            vis = np.exp(-self.density * below).astype(np.float32)
        if self.head is not None:
            hd = self.head.ravel()[idx]
            # soft over 2 mm, so the shadow edge on strands does not alias
            vis *= np.clip(1.0 - (z - hd - head_bias) / 2.0, 0.0, 1.0).astype(np.float32)
        return vis


def _radial_occlusion(points, centre, density, bins=(90, 180)):
    """Ambient occlusion of hair: exp(-density * depth below the hair's outer surface),
    the depth measured radially from the head centre against the outermost hair in each
    direction bin."""
    d = points - centre
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    u = d / np.maximum(r, 1e-9)[:, None]
    th = np.clip(((np.arccos(np.clip(u[:, 1], -1, 1)) / np.pi) * bins[0]).astype(np.int64), 0, bins[0] - 1)
    ph = np.clip((((np.arctan2(u[:, 2], u[:, 0]) + np.pi) / (2 * np.pi)) * bins[1]).astype(np.int64), 0, bins[1] - 1)
    cell = th * bins[1] + ph
    outer = np.full(bins[0] * bins[1], -np.inf)
    np.maximum.at(outer, cell, r)
    from scipy.ndimage import maximum_filter

    outer = maximum_filter(outer.reshape(bins), size=3, mode="wrap").ravel()
    return np.exp(-density * (outer[cell] - r)).astype(np.float32)


# --------------------------------------------------------------------------- preparation


def _strand_layout(strands: Strands):
    counts = np.asarray(strands.counts, np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    strand_of = np.repeat(np.arange(len(counts)), counts)
    local = np.arange(offsets[-1]) - offsets[:-1][strand_of]
    return counts, offsets, strand_of, local


def _vertex_tangents(P, counts, offsets):
    n = len(P)
    seg = np.zeros_like(P)
    seg[:-1] = P[1:] - P[:-1]
    is_root = np.zeros(n, bool)
    is_tip = np.zeros(n, bool)
    nz = counts > 0
    is_root[offsets[:-1][nz]] = True
    is_tip[offsets[1:][nz] - 1] = True
    nxt = np.where(is_tip[:, None], 0.0, seg)
    prv = np.zeros_like(P)
    prv[1:] = seg[:-1]
    prv[is_root] = 0.0
    return _unit(_unit(nxt) + _unit(prv)), is_tip


def _shade_vertices(P, T, strand_of, local, counts, strands, camera, head, lights_world, p):
    """Per-vertex linear RGB: Kajiya-Kay diffuse and two shifted specular lobes per light,
    times light visibility, plus occluded ambient."""
    rng = np.random.default_rng(p["seed"])
    S = len(counts)
    base = np.asarray(strands.colors, np.float32) if strands.colors is not None else \
        np.broadcast_to(np.asarray(p["hair_color"], np.float32), (S, 3))
    cv = float(p["color_variation"])
    # per strand: brightness (log-normal) and a smaller per-channel tint, so neighbouring
    # strands read as individual hairs
    gain = np.exp(cv * rng.standard_normal(S)).astype(np.float32)
    tint = np.exp(0.25 * cv * rng.standard_normal((S, 3))).astype(np.float32)
    shift_jitter = (0.5 * cv * rng.standard_normal(S)).astype(np.float32)
    phase = rng.uniform(0, 2 * np.pi, S).astype(np.float32)
    albedo = np.clip(base * gain[:, None] * tint, 0.0, 1.0)[strand_of]

    centre = head.vertices.mean(axis=0) if head is not None else 0.5 * (P.min(axis=0) + P.max(axis=0))
    radial = P - centre
    # the tube's mean normal: radially out from the head, made perpendicular to the tangent
    N = _unit(radial - np.sum(radial * T, axis=1, keepdims=True) * T)
    V = _unit(camera.center - P)
    # along-strand variation of the highlight position (hair is not a perfect cylinder)
    arclen = np.zeros(len(P), np.float32)
    seglen = np.zeros(len(P), np.float32)
    d = P[1:] - P[:-1]
    seglen[1:] = np.sqrt(np.einsum("ij,ij->i", d, d))
    seglen[local == 0] = 0.0
    arclen = np.cumsum(seglen)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    arclen -= np.repeat(arclen[offsets[:-1][counts > 0]], counts[counts > 0])
    wobble = 0.04 * np.sin(arclen / 7.0 + phase[strand_of])

    ks1, ks2 = p["specular"]
    e1, e2 = p["exponents"]
    s1, s2 = p["shifts"]
    T1 = _unit(T + (s1 + shift_jitter[strand_of] + wobble)[:, None] * N)
    T2 = _unit(T + (s2 + shift_jitter[strand_of] + wobble)[:, None] * N)

    lo, hi = P.min(axis=0), P.max(axis=0)
    if head is not None:
        lo, hi = np.minimum(lo, head.vertices.min(axis=0)), np.maximum(hi, head.vertices.max(axis=0))
    density = float(p["shadow_density"])
    occlusion = _radial_occlusion(P, centre, density) if density > 0 else np.ones(len(P), np.float32)
    rgb = (p["ambient"] * occlusion)[:, None] * albedo
    maps = []
    for L, intensity in lights_world:
        sm = _ShadowMap(L, P, head, lo, hi, p["shadow_cell"], density)
        maps.append(sm)
        vis = sm.visibility(P) * np.float32(intensity)
        TL = _dot(T, L)
        diffuse = np.sqrt(np.maximum(1.0 - TL * TL, 0.0))
        H = _unit(L[None, :] + V)
        c1 = np.sum(T1 * H, axis=1)
        c2 = np.sum(T2 * H, axis=1)
        spec1 = np.power(np.sqrt(np.maximum(1.0 - c1 * c1, 0.0)), e1)
        spec2 = np.power(np.sqrt(np.maximum(1.0 - c2 * c2, 0.0)), e2)
        # lobes fade where the light is behind the strand as seen from the camera side
        facing = np.clip(0.5 + 0.5 * _dot(N, L), 0.0, 1.0)
        rgb += vis[:, None] * (albedo * diffuse[:, None] * (0.5 + 0.5 * facing[:, None])
                               + (ks1 * spec1 * facing)[:, None]
                               + ks2 * (spec2 * facing)[:, None] * albedo)
    return rgb.astype(np.float32), maps


def _shade_head(raster, head, lights_world, maps, p):
    """Lambert shading of the visible head pixels with interpolated vertex normals, the
    hair's and the head's own shadows, and ambient."""
    H, W = raster.face.shape
    under = np.empty((H, W, 3), np.float32)
    under[:] = np.asarray(p["background"], np.float32)
    mask = raster.face >= 0
    if not mask.any():
        return under, mask
    X = raster.position[mask].astype(np.float64)
    tri = head.faces[raster.face[mask]]
    A, B, C = (head.vertices[tri[:, k]] for k in range(3))
    # barycentric coordinates of X in its face
    v0, v1, v2 = B - A, C - A, X - A
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-300)
    b1 = (d11 * d20 - d01 * d21) / den
    b2 = (d00 * d21 - d01 * d20) / den
    b0 = 1 - b1 - b2
    N = _unit(b0[:, None] * head.normals[tri[:, 0]] + b1[:, None] * head.normals[tri[:, 1]]
              + b2[:, None] * head.normals[tri[:, 2]])
    skin = np.asarray(p["skin_color"], np.float32)
    light = np.full(len(X), p["ambient"], np.float32)
    for (L, intensity), sm in zip(lights_world, maps):
        # the head's own cast shadow with a bias along the normal against self-shadow acne
        vis = sm.visibility(X + 1.5 * N, head_bias=1.0)
        light += np.float32(intensity) * vis * np.maximum(_dot(N, L), 0.0).astype(np.float32)
    under[mask] = light[:, None] * skin
    return under, mask


def _prepare(strands, camera, head, p) -> _Prepared:
    W, H = int(camera.width), int(camera.height)
    P = np.asarray(strands.points, np.float64).reshape(-1, 3)
    counts, offsets, strand_of, local = _strand_layout(strands)
    if len(P) != offsets[-1]:
        raise ValueError(f"strands: counts sum to {offsets[-1]} but there are {len(P)} points")

    lights = np.asarray(p["lights"], np.float64).reshape(-1, 4)
    dirs = _unit(lights[:, :3])
    if p["light_space"] == "camera":
        dirs = dirs @ camera.R  # R^T d per row
    lights_world = [(d, float(i)) for d, i in zip(dirs, lights[:, 3])]

    # projection (with distortion) and per-vertex depth and width
    uv, z = _project(camera, P)
    f = 0.5 * (camera.K[0, 0] + camera.K[1, 1])
    if strands.widths is not None:
        wmm = np.asarray(strands.widths, np.float64)
    else:
        frac = local / np.maximum(counts[strand_of] - 1, 1)
        wmm = p["width_mm"] * (1.0 + (p["tip_width"] - 1.0) * frac)
    with np.errstate(divide="ignore", invalid="ignore"):
        wpx = wmm * f / z

    if len(P):
        T, is_tip = _vertex_tangents(P, counts, offsets)
        rgb, maps = _shade_vertices(P, T, strand_of, local, counts, strands, camera, head, lights_world, p)
    else:
        is_tip = np.zeros(0, bool)
        rgb = np.zeros((0, 3), np.float32)
        maps = [_ShadowMap(L, P, head, *head.bounds(), p["shadow_cell"], p["shadow_density"])
                for L, _ in lights_world] if head is not None else []

    geo = np.zeros((len(P) + 1, 4), np.float32)  # one spare vertex so i + 1 is always valid
    geo[:-1, 0:2] = uv
    geo[:-1, 2] = z
    geo[:-1, 3] = wpx
    color = np.zeros((len(P) + 1, 4), np.float32)
    color[:-1, :3] = rgb

    if head is not None:
        raster = rasterize_mesh(head, camera)
        head_depth = raster.depth
        under, head_mask = _shade_head(raster, head, lights_world, maps, p)
    else:
        head_depth = np.full((H, W), np.inf, np.float32)
        under = np.empty((H, W, 3), np.float32)
        under[:] = np.asarray(p["background"], np.float32)
        head_mask = np.zeros((H, W), bool)

    # segments: start vertices that are not tips, both ends in front of the camera
    start = np.flatnonzero(~is_tip).astype(np.int64)
    ok = (z[start] > NEAR) & (z[start + 1] > NEAR) & np.all(np.isfinite(uv[start]), 1) \
        & np.all(np.isfinite(uv[start + 1]), 1)
    start = start[ok]
    a, b = geo[start], geo[start + 1]
    margin = 0.75 * np.maximum(a[:, 3], b[:, 3]) + 1.0
    tiles_x, tiles_y = -(-W // TILE), -(-H // TILE)
    tx0 = np.floor((np.minimum(a[:, 0], b[:, 0]) - margin) / TILE).astype(np.int64)
    tx1 = np.floor((np.maximum(a[:, 0], b[:, 0]) + margin) / TILE).astype(np.int64)
    ty0 = np.floor((np.minimum(a[:, 1], b[:, 1]) - margin) / TILE).astype(np.int64)
    ty1 = np.floor((np.maximum(a[:, 1], b[:, 1]) + margin) / TILE).astype(np.int64)
    on = (tx1 >= 0) & (ty1 >= 0) & (tx0 < tiles_x) & (ty0 < tiles_y)
    start, a, b = start[on], a[on], b[on]
    tx0, tx1 = np.clip(tx0[on], 0, tiles_x - 1), np.clip(tx1[on], 0, tiles_x - 1)
    ty0, ty1 = np.clip(ty0[on], 0, tiles_y - 1), np.clip(ty1[on], 0, tiles_y - 1)

    # front to back: 16-bit quantised mid depth with a stable (radix) sort keeps strand
    # order among ties, so the order is deterministic
    mid = 0.5 * (a[:, 2] + b[:, 2])
    if len(mid):
        lo_z, hi_z = float(mid.min()), float(mid.max())
        q = ((mid - lo_z) * (65535.0 / max(hi_z - lo_z, 1e-6))).astype(np.uint16)
        order = np.argsort(q, kind="stable")
    else:
        order = np.zeros(0, np.int64)
    start, tx0, tx1, ty0, ty1 = start[order], tx0[order], tx1[order], ty0[order], ty1[order]
    nx = tx1 - tx0 + 1
    n = nx * (ty1 - ty0 + 1)
    seg = np.repeat(np.arange(len(start)), n)
    k = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
    nxs = nx[seg]
    tile = (ty0[seg] + k // nxs) * tiles_x + tx0[seg] + k % nxs
    ntiles = tiles_x * tiles_y
    tile_key = tile.astype(np.uint16 if ntiles <= 65536 else np.uint32)
    by_tile = np.argsort(tile_key, kind="stable")
    items = start[seg[by_tile]].astype(np.int32)
    tile_start = np.zeros(ntiles + 1, np.int64)
    tile_start[1:] = np.cumsum(np.bincount(tile, minlength=ntiles))
    return _Prepared(geo, color, tile_start.astype(np.int32), items, head_depth.astype(np.float32), under,
                     head_mask, W, H, tiles_x, float(p["opacity"]))


# --------------------------------------------------------------------------- compositing


def _fragments_numpy(prep: _Prepared):
    """Every (pixel, fragment) the kernel would visit, in the kernel's arithmetic: returns
    pixel index, tile-list position (the compositing order), alpha, shade-weighted colour
    and depth of each covered fragment."""
    f32 = np.float32
    tiles = np.repeat(np.arange(len(prep.tile_start) - 1), np.diff(prep.tile_start))
    order = np.arange(len(prep.items))
    i = prep.items.astype(np.int64)
    ga, gb = prep.geo[i], prep.geo[i + 1]
    ca, cb = prep.color[i, :3], prep.color[i + 1, :3]
    x0 = (tiles % prep.tiles_x) * TILE
    y0 = (tiles // prep.tiles_x) * TILE
    x1 = np.minimum(x0 + TILE, prep.width)
    y1 = np.minimum(y0 + TILE, prep.height)
    dx = gb[:, 0] - ga[:, 0]
    dy = gb[:, 1] - ga[:, 1]
    xmajor = np.abs(dx) >= np.abs(dy)
    a0 = np.where(xmajor, ga[:, 0], ga[:, 1])
    da = np.where(xmajor, dx, dy)
    b0 = np.where(xmajor, ga[:, 1], ga[:, 0])
    db = np.where(xmajor, dy, dx)
    keep = da != 0
    with np.errstate(divide="ignore", invalid="ignore"):
        stretch = (np.sqrt(dx * dx + dy * dy) / np.abs(da)).astype(f32)
    alo, ahi = np.where(xmajor, x0, y0), np.where(xmajor, x1, y1)
    blo, bhi = np.where(xmajor, y0, x0), np.where(xmajor, y1, x1)
    with np.errstate(invalid="ignore"):
        as_ = np.maximum(np.ceil(np.fmin(a0, a0 + da)), alo)
        ae = np.minimum(np.floor(np.fmax(a0, a0 + da)), ahi - 1)
    n_a = np.where(keep, np.maximum(ae - as_ + 1, 0), 0).astype(np.int64)
    # expand to (item, a)
    it = np.repeat(np.arange(len(i)), n_a)
    a = (as_[it] + (np.arange(len(it)) - np.repeat(np.cumsum(n_a) - n_a, n_a))).astype(f32)
    t = (a - a0[it]) / da[it]
    ok = (t >= 0) & (t < 1)
    it, a, t = it[ok], a[ok], t[ok]
    bc = b0[it] + t * db[it]
    wpx = ga[it, 3] + t * (gb[it, 3] - ga[it, 3])
    hw = f32(0.5) * wpx * stretch[it]
    z = ga[it, 2] + t * (gb[it, 2] - ga[it, 2])
    bs = np.maximum(np.ceil(bc - hw - f32(0.5)), blo[it])
    be = np.minimum(np.floor(bc + hw + f32(0.5)), bhi[it] - 1)
    n_b = np.maximum(be - bs + 1, 0).astype(np.int64)
    # expand to (item, a, b)
    j = np.repeat(np.arange(len(it)), n_b)
    b = (bs[j] + (np.arange(len(j)) - np.repeat(np.cumsum(n_b) - n_b, n_b))).astype(f32)
    bcj, hwj = bc[j], hw[j]
    cov = np.fmin(b + f32(0.5), bcj + hwj) - np.fmax(b - f32(0.5), bcj - hwj)
    ok = cov > 0
    j, b, cov = j[ok], b[ok], cov[ok]
    itj = it[j]
    x = np.where(xmajor[itj], a[j], b).astype(np.int64)
    y = np.where(xmajor[itj], b, a[j]).astype(np.int64)
    pix = y * prep.width + x
    zj = z[j]
    visible = ~(zj > prep.head_depth.ravel()[pix] + f32(DEPTH_BIAS))
    j, b, cov, itj, pix = j[visible], b[visible], cov[visible], itj[visible], pix[visible]
    alpha = f32(prep.opacity) * np.fmin(cov, f32(1.0))
    s = (b - bc[j]) / np.fmax(hw[j], f32(0.5))
    shade = f32(1.0) - f32(PROFILE) * np.clip(wpx[j] - f32(1.0), f32(0.0), f32(1.0)) * np.fmin(s * s, f32(1.0))
    tj = t[j][:, None]
    col = ca[itj] + tj * (cb[itj] - ca[itj])
    return pix, order[itj], alpha.astype(f32), shade.astype(f32), col.astype(f32)


def _composite_numpy(prep: _Prepared) -> np.ndarray:
    """NumPy reference of ``composite_tiles``: (H*W, 4) float32 (r, g, b, T)."""
    f32 = np.float32
    out = np.zeros((prep.width * prep.height, 4), f32)
    out[:, 3] = 1.0
    pix, rank, alpha, shade, col = _fragments_numpy(prep)
    if not len(pix):
        return out
    # per pixel, fragments in the tile list's order; then composite layer by layer (the
    # k-th fragment of every pixel at once), which is the kernel's sequential loop per pixel
    srt = np.lexsort((rank, pix))
    pix, alpha, shade, col = pix[srt], alpha[srt], shade[srt], col[srt]
    first = np.r_[0, np.flatnonzero(np.diff(pix)) + 1]
    counts = np.diff(np.r_[first, len(pix)])
    layer = np.arange(len(pix)) - np.repeat(first, counts)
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
        out[p, :3] += wt[:, None] * col[sel]
        out[p, 3] = T * (f32(1.0) - alpha[sel])
    return out


def _composite_opencl(prep: _Prepared) -> np.ndarray:
    import pyopencl as cl

    from hairgraph.nodes import _opencl

    queue = _opencl.get_queue()
    src = (pathlib.Path(__file__).with_name("strands.cl")).read_text()
    prog = _opencl.build_program(src)
    ctx = queue.context
    mf = cl.mem_flags

    def buf(a):
        a = np.ascontiguousarray(a)
        if a.nbytes == 0:
            a = np.zeros(1, a.dtype)
        return cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a)

    out = np.empty((prep.width * prep.height, 4), np.float32)
    out_buf = cl.Buffer(ctx, mf.WRITE_ONLY, out.nbytes)
    ntiles = len(prep.tile_start) - 1
    kernel = cl.Kernel(prog, "composite_tiles")
    kernel(queue, (ntiles,), (1,), buf(prep.geo), buf(prep.color), buf(prep.tile_start), buf(prep.items),
           buf(prep.head_depth), out_buf, np.int32(prep.width), np.int32(prep.height), np.int32(prep.tiles_x),
           np.int32(TILE), np.float32(prep.opacity), np.float32(DEPTH_BIAS), np.float32(PROFILE),
           np.float32(T_MIN))
    cl.enqueue_copy(queue, out, out_buf)
    queue.finish()
    return out


# --------------------------------------------------------------------------- public function


def render_strands(strands: Strands, camera: Camera, *, head: Mesh | None = None,
                   hair_color=(0.20, 0.11, 0.055), color_variation: float = 0.25,
                   lights=DEFAULT_LIGHTS, light_space: str = "camera", ambient: float = 0.06,
                   width_mm: float = 0.08, tip_width: float = 0.5, opacity: float = 0.9,
                   specular=(0.22, 0.3), exponents=(180.0, 40.0), shifts=(-0.1, 0.12),
                   shadow_density: float = 0.3, shadow_cell: float = 1.0,
                   skin_color=(0.55, 0.36, 0.28), background=(0.18, 0.18, 0.18), seed: int = 0,
                   backend: str = "auto") -> np.ndarray:
    """Render strands (and optionally the head) through a camera, as a linear RGBA image.

    Parameters
    ----------
    strands : Strands
        Polylines root first, mm. Their ``widths`` (mm, per point) and ``colors`` (linear
        RGB per strand) are used when set.
    camera : Camera
        The view; the image is ``camera.height`` x ``camera.width``.
    head : Mesh, optional
        Rendered Lambert-shaded, occluding the strands behind it and casting shadows.
    hair_color : (r, g, b)
        Linear albedo of the hair where ``strands.colors`` is not set.
    color_variation : float
        Standard deviation of the per-strand log brightness (and a quarter of it per
        channel); also scales the jitter of the highlight shift.
    lights : sequence of (dx, dy, dz, intensity)
        Directions toward each light and their intensities.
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
        Optical density of hair per mm for self-shadowing and ambient occlusion
        (0 disables both).
    shadow_cell : float
        Shadow map cell size (mm).
    skin_color : (r, g, b)
        Linear albedo of the head.
    background : (r, g, b)
        Linear colour where neither hair nor head is.
    seed : int
        Seed of the per-strand variations.
    backend : {"auto", "numpy", "opencl"}
        Coverage and compositing on OpenCL (default where available) or NumPy.

    Returns
    -------
    numpy.ndarray
        (H, W, 4) float32 linear RGBA. RGB includes the background; alpha is the coverage
        of hair and head (so with a black background the image is premultiplied).

    Notes
    -----
    Paper §7 renders grooms for comparison with the photographs. Shading is Kajiya-Kay
    (diffuse sin(T, L), specular sin(T', H)^e of a tangent T' shifted along the tube's
    normal, Scheuermann's two highlights), evaluated per vertex and interpolated along each
    segment. Lights are attenuated by a deep-shadow estimate (optical depth of hair below
    the first hair the light meets, from a light-space depth map) and by the head's shadow.
    Coverage: box-filter overlap of each pixel with the strand band along the segment's
    minor axis, so the integrated coverage equals the projected width exactly; alpha =
    ``opacity`` x coverage. Compositing: segments front to back (sorted by mid-point depth),
    per pixel C += T a c, T *= (1 - a), depth-tested against the head.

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
    from hairgraph.nodes._opencl import resolve_backend

    params = dict(hair_color=hair_color, color_variation=color_variation, lights=lights,
                  light_space=light_space, ambient=ambient, width_mm=width_mm, tip_width=tip_width,
                  opacity=opacity, specular=specular, exponents=exponents, shifts=shifts,
                  shadow_density=shadow_density, shadow_cell=shadow_cell, skin_color=skin_color,
                  background=background, seed=seed)
    prep = _prepare(strands, camera, head, params)
    use = resolve_backend(backend, "render.strands")
    rgbt = _composite_opencl(prep) if use == "opencl" else _composite_numpy(prep)
    return _finish(prep, rgbt)


def _finish(prep: _Prepared, rgbt: np.ndarray) -> np.ndarray:
    H, W = prep.height, prep.width
    rgbt = rgbt.reshape(H, W, 4)
    T = rgbt[..., 3:4]
    img = np.empty((H, W, 4), np.float32)
    img[..., :3] = rgbt[..., :3] + T * prep.under
    img[..., 3] = np.where(prep.head_mask, 1.0, 1.0 - T[..., 0])
    return img
