"""The hair data types that travel between nodes (port types).

All lengths are millimetres, Y up, the face toward +Z (contracts.md). Arrays are numpy;
every type is a frozen dataclass registered with :func:`hairgraph.port_type`, so it hashes
its content and round-trips through the cache without pickle. Keep methods here small
and generic (geometry every family needs); algorithms live in their family's module.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from hairgraph import port_type

__all__ = [
    "Image", "Camera", "View", "Mesh", "Capture", "SurfaceRegion", "Polyline3D", "Strokes2D",
    "OrientationMap", "VoxelGrid", "FlowField", "FlowSamples", "Follicles", "Strands", "HeadModel",
    "VOXEL_HAIR", "VOXEL_SURFACE", "VOXEL_SCALP", "VOXEL_HEAD",
]


# --------------------------------------------------------------------------- images, cameras


@port_type("Image")
@dataclasses.dataclass(frozen=True)
class Image:
    """A picture: float32 pixels H x W x C (C = 1, 3 or 4), values nominally in [0, 1].

    ``colorspace`` is ``"sRGB"`` (display-referred, as photographs are) or ``"linear"``.
    ``source`` is the file it came from, relative to its capture folder ("" if none).
    """

    pixels: np.ndarray
    colorspace: str = "sRGB"
    source: str = ""

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    def gray(self) -> np.ndarray:
        """Luminance H x W float32 (Rec. 709 weights on the stored values)."""
        p = self.pixels
        if p.shape[2] == 1:
            return p[..., 0]
        return (0.2126 * p[..., 0] + 0.7152 * p[..., 1] + 0.0722 * p[..., 2]).astype(np.float32)


@port_type("Camera")
@dataclasses.dataclass(frozen=True)
class Camera:
    """A pinhole camera in OpenCV's convention (contracts.md).

    A world point X (mm) maps to camera coordinates x_c = R X + t; the camera looks along
    +z_c with x_c right and y_c down; pixel = K x_c / z_c after OpenCV distortion ``dist``
    (k1, k2, p1, p2[, k3]); pixel (0, 0) is the centre of the top-left pixel.
    """

    K: np.ndarray  # (3, 3) float64
    dist: np.ndarray  # (0,), (4,) or (5,) float64
    R: np.ndarray  # (3, 3) float64
    t: np.ndarray  # (3,) float64, mm
    width: int
    height: int

    @property
    def center(self) -> np.ndarray:
        """The camera centre in world coordinates, -R^T t."""
        return -self.R.T @ self.t

    def to_camera(self, X: np.ndarray) -> np.ndarray:
        """World points (N, 3) to camera coordinates (N, 3)."""
        return np.asarray(X, np.float64) @ self.R.T + self.t

    def project(self, X: np.ndarray) -> np.ndarray:
        """World points (N, 3) to pixels (N, 2), with distortion. Points behind the camera
        give NaN."""
        xc = self.to_camera(X)
        z = xc[:, 2:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = xc[:, :2] / z
        xn = _distort(xn, self.dist)
        uv = xn @ self.K[:2, :2].T + self.K[:2, 2]
        uv[(z[:, 0] <= 0)] = np.nan
        return uv

    def rays(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) to world rays: origins (N, 3) and unit directions (N, 3)."""
        xn = np.linalg.solve(self.K, np.c_[np.asarray(uv, np.float64), np.ones(len(uv))].T).T[:, :2]
        xn = _undistort(xn, self.dist)
        d_cam = np.c_[xn, np.ones(len(xn))]
        d = d_cam @ self.R  # R^T d_cam, row-wise
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return np.broadcast_to(self.center, d.shape).copy(), d

    def unproject(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) and camera-space depths z_c (N,) to world points (N, 3)."""
        xn = np.linalg.solve(self.K, np.c_[np.asarray(uv, np.float64), np.ones(len(uv))].T).T[:, :2]
        xn = _undistort(xn, self.dist)
        xc = np.c_[xn, np.ones(len(xn))] * np.asarray(depth, np.float64)[:, None]
        return (xc - self.t) @ self.R


def _distort(xn: np.ndarray, dist: np.ndarray) -> np.ndarray:
    if dist is None or len(dist) == 0 or not np.any(dist):
        return xn
    k1, k2, p1, p2 = dist[:4]
    k3 = dist[4] if len(dist) > 4 else 0.0
    x, y = xn[:, 0], xn[:, 1]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.c_[xd, yd]


def _undistort(xd: np.ndarray, dist: np.ndarray, iterations: int = 20) -> np.ndarray:
    """Invert :func:`_distort` by fixed-point iteration (as OpenCV's undistortPoints)."""
    if dist is None or len(dist) == 0 or not np.any(dist):
        return xd
    x = xd.copy()
    for _ in range(iterations):
        x = x + (xd - _distort(x, dist))
    return x


@port_type("View")
@dataclasses.dataclass(frozen=True)
class View:
    """One photograph of a capture: its image, its camera, an optional hair mask
    (bool H x W, True = hair), its 2D landmarks (name -> (u, v) pixels) and an optional
    head mask (bool H x W, True = the rest of the head: skin, face, ears, neck)."""

    name: str
    image: Image
    camera: Camera
    mask: Optional[np.ndarray] = None
    landmarks: dict = dataclasses.field(default_factory=dict)
    head_mask: Optional[np.ndarray] = None


# --------------------------------------------------------------------------- geometry


@port_type("Mesh")
@dataclasses.dataclass(frozen=True)
class Mesh:
    """A triangle mesh in millimetres: vertices (N, 3) float64, faces (M, 3) int32 wound
    counter-clockwise seen from outside, vertex normals (N, 3) float64 pointing outward."""

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray

    def face_normals(self) -> np.ndarray:
        """Unit face normals (M, 3) from the winding."""
        v = self.vertices[self.faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


@port_type("SurfaceRegion")
@dataclasses.dataclass(frozen=True)
class SurfaceRegion:
    """A part of a mesh's surface: the mesh and a bool mask over its faces (M,)."""

    mesh: Mesh
    faces: np.ndarray


@port_type("Polyline3D")
@dataclasses.dataclass(frozen=True)
class Polyline3D:
    """A 3D polyline (N, 3) in mm, e.g. the parting lifted onto the head."""

    points: np.ndarray
    closed: bool = False


@port_type("Capture")
@dataclasses.dataclass(frozen=True)
class Capture:
    """A loaded capture folder (contracts.md ``hairgraph.capture/1``), converted to mm, Y up.

    At most one of ``shell`` and ``traces`` is set. ``traces`` is a tuple of (K_i, 3)
    polylines. ``parting_stroke`` is (P, 2) pixels in the view named ``parting_view``.
    ``landmarks`` maps a name to its 3D position (x, y, z) in mm. A capture of photographs
    alone has ``head`` None, neither shell nor traces, ``scalp_boundary`` (0, 3) and
    ``parting_view`` "" (see :func:`hairgraph.nodes.capture.require`).
    """

    views: tuple
    head: Optional[Mesh]
    shell: Optional[Mesh]
    traces: Optional[tuple]
    scalp_boundary: np.ndarray
    parting_view: str
    parting_stroke: np.ndarray
    landmarks: dict = dataclasses.field(default_factory=dict)

    def view(self, name: str) -> View:
        for v in self.views:
            if v.name == name:
                return v
        raise KeyError(name)


# --------------------------------------------------------------------------- 2D observations


@port_type("Strokes2D")
@dataclasses.dataclass(frozen=True)
class Strokes2D:
    """2D hair strokes of several views, as pixel polylines.

    ``points`` (P, 2) float32 holds every stroke's pixels concatenated, ``counts`` (S,)
    int32 the number of points per stroke, ``view_index`` (S,) int32 the index into
    ``views`` (view names) of each stroke, ``weights`` (S,) float32 a confidence per stroke.
    ``oriented`` says whether each stroke runs root to tip (after flow.orient_strokes);
    otherwise the order of its points is arbitrary. Dense orientation samples are strokes
    of two points.
    """

    views: tuple
    points: np.ndarray
    counts: np.ndarray
    view_index: np.ndarray
    weights: np.ndarray
    oriented: bool = False

    @property
    def offsets(self) -> np.ndarray:
        """Start index of each stroke in ``points`` (S + 1,), the last being len(points)."""
        return np.concatenate([[0], np.cumsum(self.counts, dtype=np.int64)])

    def stroke(self, i: int) -> np.ndarray:
        o = self.offsets
        return self.points[o[i]:o[i + 1]]


@port_type("OrientationMap")
@dataclasses.dataclass(frozen=True)
class OrientationMap:
    """Dense 2D orientation per view: ``angles[i]`` H x W float32 in [0, pi) (image
    coordinates: 0 = +u, pi/2 = +v, i.e. down), ``confidence[i]`` H x W float32 >= 0 (0 where
    no hair)."""

    views: tuple
    angles: tuple
    confidence: tuple


# --------------------------------------------------------------------------- volumes

# Voxel label bits (VoxelGrid.labels is uint8).
VOXEL_HAIR = 1  # in the hair region Omega_1: inside the shell, outside the head
VOXEL_SURFACE = 2  # a hair voxel next to the shell (outer boundary)
VOXEL_SCALP = 4  # a hair voxel next to the head (inner boundary)
VOXEL_HEAD = 8  # inside the head


@port_type("VoxelGrid")
@dataclasses.dataclass(frozen=True)
class VoxelGrid:
    """A regular grid of cubic voxels of edge ``edge`` mm.

    Voxel (i, j, k) has its centre at ``origin + edge * (i, j, k)``. ``labels`` (X, Y, Z)
    uint8 holds the VOXEL_* bits; ``normals`` (X, Y, Z, 3) float32 the outward unit normal of
    each hair voxel (zero elsewhere); ``center`` (3,) the head centre the normals point away
    from (paper §6.2).
    """

    origin: np.ndarray
    edge: float
    labels: np.ndarray
    normals: np.ndarray
    center: np.ndarray

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(s) for s in self.labels.shape)  # type: ignore[return-value]

    def index_of(self, points: np.ndarray) -> np.ndarray:
        """Integer voxel indices (N, 3) of points (N, 3) (may lie outside the grid)."""
        return np.floor((np.asarray(points, np.float64) - self.origin) / self.edge + 0.5).astype(np.int64)

    def centers(self, idx: np.ndarray) -> np.ndarray:
        return self.origin + self.edge * np.asarray(idx, np.float64)

    def contains(self, idx: np.ndarray) -> np.ndarray:
        """Whether each index (N, 3) lies inside the grid."""
        return np.all((idx >= 0) & (idx < np.array(self.shape)), axis=-1)


@port_type("FlowSamples")
@dataclasses.dataclass(frozen=True)
class FlowSamples:
    """3D flow observations on the shell: positions (N, 3) mm, unit directions (N, 3)
    root to tip, weights (N,) (e.g. from the viewing angle)."""

    positions: np.ndarray
    directions: np.ndarray
    weights: np.ndarray


@port_type("FlowField")
@dataclasses.dataclass(frozen=True)
class FlowField:
    """A flow vector per hair voxel: ``vectors`` (X, Y, Z, 3) float32 unit vectors on the
    grid of ``grid``, ``defined`` (X, Y, Z) bool where a vector is set."""

    grid: VoxelGrid
    vectors: np.ndarray
    defined: np.ndarray


# --------------------------------------------------------------------------- hair


@port_type("Follicles")
@dataclasses.dataclass(frozen=True)
class Follicles:
    """Hair roots on the scalp: positions (N, 3) float32 mm, outward normals (N, 3), stable
    ids (N,) int32, layer numbers (N,) int32 (1-based, eq 7; 0 until assigned) and the
    distance to the parting (N,) float32 mm (NaN until computed). Follicles are stored in
    increasing distance to the parting once layers are assigned."""

    positions: np.ndarray
    normals: np.ndarray
    ids: np.ndarray
    layers: np.ndarray
    distance: np.ndarray

    def __len__(self) -> int:
        return int(len(self.ids))


@port_type("Strands")
@dataclasses.dataclass(frozen=True)
class Strands:
    """Hair strands as polylines, root first.

    ``points`` (P, 3) float32 mm, all strands concatenated; ``counts`` (S,) int32 points per
    strand; ``follicle_ids`` (S,) int32 and ``layers`` (S,) int32 per strand (-1 / 0 when
    unknown); optional ``widths`` (P,) float32 mm per point, ``colors`` (S, 3) float32
    linear RGB per strand and ``point_colors`` (P, 3) float32 linear RGB per point (root to
    tip colour).

    Where ``point_colors`` is set it is the colour, and ``colors`` holds each strand's mean of
    it (so a consumer that knows only per-strand colour still reads a sensible one); a node
    that rebuilds strands carries ``point_colors`` along with the points or drops it, never
    keeps it when the points change count. ``point_colors`` without ``colors`` is invalid.
    """

    points: np.ndarray
    counts: np.ndarray
    follicle_ids: np.ndarray
    layers: np.ndarray
    widths: Optional[np.ndarray] = None
    colors: Optional[np.ndarray] = None
    point_colors: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return int(len(self.counts))

    def colors_per_point(self) -> Optional[np.ndarray]:
        """Colour of every point (P, 3) float32: ``point_colors``, else each strand's
        ``colors`` repeated along it, else None."""
        if self.point_colors is not None:
            return np.asarray(self.point_colors, np.float32)
        if self.colors is None:
            return None
        return np.repeat(np.asarray(self.colors, np.float32), np.asarray(self.counts, np.int64), axis=0)

    def with_point_colors(self, point_colors: Optional[np.ndarray]) -> "Strands":
        """These strands with ``point_colors`` (P, 3) set and ``colors`` their mean per strand
        (None: both per-point colour dropped, per-strand colour kept)."""
        if point_colors is None:
            return dataclasses.replace(self, point_colors=None)
        pc = np.ascontiguousarray(point_colors, np.float32).reshape(-1, 3)
        if len(pc) != len(self.points):
            raise ValueError(f"point_colors: {len(pc)} rows for {len(self.points)} points")
        counts = np.asarray(self.counts, np.int64)
        sums = np.add.reduceat(pc.astype(np.float64), self.offsets[:-1].clip(max=max(len(pc) - 1, 0)), axis=0) \
            if len(pc) else np.zeros((len(counts), 3))
        mean = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], 0.0)
        return dataclasses.replace(self, colors=mean.astype(np.float32), point_colors=pc)

    @property
    def offsets(self) -> np.ndarray:
        """Start index of each strand in ``points`` (S + 1,)."""
        return np.concatenate([[0], np.cumsum(self.counts, dtype=np.int64)])

    def strand(self, i: int) -> np.ndarray:
        o = self.offsets
        return self.points[o[i]:o[i + 1]]

    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Start and end points (Q, 3) of every segment of every strand."""
        o = self.offsets
        last = np.zeros(len(self.points), bool)
        last[o[1:] - 1] = True
        starts = np.flatnonzero(~last)
        return self.points[starts], self.points[starts + 1]


@port_type("HeadModel")
@dataclasses.dataclass(frozen=True)
class HeadModel:
    """A head with what a groom needs (synthetic.head): the closed ``mesh``, the follicle
    region as a closed loop ``scalp_boundary`` (N, 3) and a face mask ``scalp_faces`` (M,)
    bool over the mesh, 3D ``landmarks`` (name -> [x, y, z] mm), a ``parting`` polyline
    (P, 3) on the scalp, the skull ``center`` (3,), and the signed distance to the surface
    ``sdf`` (X, Y, Z) float32 mm (negative inside), sample (i, j, k) at
    ``sdf_origin + sdf_edge * (i, j, k)``."""

    mesh: Mesh
    scalp_boundary: np.ndarray
    scalp_faces: np.ndarray
    landmarks: dict
    parting: np.ndarray
    center: np.ndarray
    sdf: np.ndarray
    sdf_origin: np.ndarray
    sdf_edge: float
