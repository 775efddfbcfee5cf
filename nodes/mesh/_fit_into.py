"""Fitting into the silhouettes (``mesh.fit_into``): move a mesh's vertices until it projects inside every view's silhouette
(issue 16).

The smoothed visual hull (blur, marching cubes, Taubin) bulges a little outside some
silhouettes, and where the views disagree (calibration error, a mask that misses a strand)
it stands outside one view's silhouette. Per iteration (:func:`fit_into_mesh`):

1. every vertex is projected into every view; a vertex whose nearest pixel is not a
   silhouette pixel is moved, in that view, onto the centre of the nearest silhouette pixel
   (Euclidean distance transform of the silhouette's complement, with indices), back-projected
   at the vertex's depth in that camera (a move across the view's rays);
2. of the views' moves of a vertex, the largest is taken (the others follow in later
   iterations: summing would overshoot where two views ask for the same move);
3. the displacement field (zero at vertices inside every silhouette) is smoothed over the
   mesh by ``smoothing`` umbrella passes (each vertex halfway towards its neighbours'
   mean), so that the surface moves as a smooth sheet, and applied times ``step``; where a
   step would turn a face over (its normal against the input's), the vertices of those
   faces are held still for this round and the step tried again (halved from the third try
   on, eight tries at most, else the fit stops there).

It stops when no more than ``tolerance`` of the vertices are outside a silhouette, after
``iterations``, or after five rounds that left no fewer vertices outside. A vertex that
projects outside a view's frame, or behind its camera, is not constrained by that view (a view vouches only for what it sees). The faces are the input's:
a watertight, outward mesh stays so. Vertices only: an edge between two inside vertices can
still cross a concave notch of a silhouette.

The gain on a 1 mm hull is small: the carving keeps voxel centres inside every silhouette, so
blur, marching cubes and Taubin leave about half the vertices outside by under a pixel, and the
fit moves them 0.12 mm on average (largest 1-2 mm). benchmarks/bench_visual_hull.py --fit-into
(5 views, 2592 x 1944, 1 mm; hull->truth and truth->hull mean / p95 mm, hull -> fitted):
true-shell masks 6.08 / 20.77, 6.79 / 24.21 -> 6.03 / 20.64, 6.69 / 24.10 (49% of the vertices
outside -> 2 of 93,496; 13 rounds, 5.2 s on 2 busy cores; none of the truth cut off); the front
camera 0.5 degrees off 7.20 / 20.34, 7.77 / 21.20 -> 7.15 / 20.22, 7.71 / 21.40; the rendered
hair masks and the head 6.42 / 15.07, 5.65 / 13.57 -> 6.41 / 15.28, 5.63 / 13.54 (48% -> 2.5%
outside: gaps between strands hold some vertices; 16 s), grown 3 mm 5.27 / 18.81, 5.72 / 21.88
-> 5.32 / 18.99, 5.68 / 21.75 (those masks are tighter than the true shell, so fitting them
closer moves away from it). No fold in any case.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hairgraph import NodeError

from ..types import Camera, Mesh

__all__ = ["FitIntoReport", "fit_into_mesh", "silhouette_lookup", "outside_moves", "flipped_faces", "signed_volume"]

#: tries of a round's step that would fold a face (each holds the folding faces' vertices still,
#: from the third on also halves the step) before the fit gives up
MAX_TRIES = 8
#: rounds without fewer vertices outside before the fit stops (a few stubborn vertices, e.g.
#: where two views push them to and fro, are not worth a hundred rounds)
PATIENCE = 5


@dataclasses.dataclass(frozen=True)
class FitIntoReport:
    """What :func:`fit_into_mesh` did: vertices outside some silhouette before and after,
    the iterations run, the mean and largest vertex move (mm), folded faces (0 unless the
    input had some) and whether it stopped on a step that would have folded a face."""

    outside_before: int
    outside_after: int
    vertices: int
    iterations: int
    mean_move: float
    max_move: float
    folded_faces: int
    stalled: bool


def silhouette_lookup(silhouette: np.ndarray) -> np.ndarray:
    """For every pixel, the (row, col) of the nearest silhouette pixel: (2, H, W) int32
    (itself on the silhouette; scipy's exact Euclidean distance transform)."""
    from scipy import ndimage

    sil = np.asarray(silhouette, bool)
    if sil.all():
        return np.indices(sil.shape, dtype=np.int32)
    idx = ndimage.distance_transform_edt(~sil, return_distances=False, return_indices=True)
    return idx.astype(np.int32, copy=False)


def outside_moves(X: np.ndarray, camera: Camera, silhouette: np.ndarray, lookup: np.ndarray):
    """The moves (N, 3) mm that bring the vertices outside a view's silhouette onto the centre
    of its nearest silhouette pixel, at their depth (zero for the others), and which vertices
    the view sees (in front, inside the frame) and which are outside."""
    R, t = camera.R, camera.t
    z = X[:, 0] * R[2, 0] + X[:, 1] * R[2, 1] + X[:, 2] * R[2, 2] + t[2]  # no BLAS threads for a 3-vector
    with np.errstate(all="ignore"):
        uv = camera.project(X)
        pix = np.floor(uv + 0.5)
    seen = (z > 1e-3) & np.all(np.isfinite(pix), axis=1)
    seen &= (pix[:, 0] >= 0) & (pix[:, 0] < camera.width) & (pix[:, 1] >= 0) & (pix[:, 1] < camera.height)
    moves = np.zeros_like(X)
    idx = np.flatnonzero(seen)
    col = pix[idx, 0].astype(np.int64)
    row = pix[idx, 1].astype(np.int64)
    out_local = ~silhouette[row, col]
    out = np.zeros(len(X), bool)
    out[idx[out_local]] = True
    if out_local.any():
        o = idx[out_local]
        rr, cc = row[out_local], col[out_local]
        target = np.c_[lookup[1, rr, cc], lookup[0, rr, cc]].astype(np.float64)  # (u, v) pixel centres
        moves[o] = camera.unproject(target, z[o]) - X[o]
    return moves, seen, out


def _face_normals(X: np.ndarray, faces: np.ndarray) -> np.ndarray:
    v = X[faces]
    return np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])


def flipped_faces(before: np.ndarray, after: np.ndarray, faces) -> np.ndarray:
    """Which faces (M,) bool turned over (or collapsed) from ``before`` to ``after`` vertices:
    their normals' dot product <= 0."""
    f = np.asarray(faces, np.int64)
    return np.einsum("ij,ij->i", _face_normals(before, f), _face_normals(after, f)) <= 0


def signed_volume(X: np.ndarray, faces) -> float:
    """The signed volume (mm^3) a closed mesh encloses: positive when wound outward."""
    tri = np.asarray(X, np.float64)[np.asarray(faces, np.int64)]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def _umbrella(faces: np.ndarray, n: int):
    """The row-normalised vertex adjacency (sparse): (A @ D)[i] = mean of i's neighbours."""
    from scipy import sparse

    f = np.asarray(faces, np.int64)
    i = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    j = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    A = sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    A.data[:] = 1.0  # duplicate edges summed: count each neighbour once
    deg = np.asarray(A.sum(axis=1)).ravel()
    deg[deg == 0] = 1.0
    return sparse.diags(1.0 / deg) @ A


def fit_into_mesh(mesh: Mesh, silhouettes, cameras, *, names=None, iterations: int = 30, step: float = 1.0,
                  smoothing: int = 1, tolerance: float = 0.0, log=None) -> tuple[Mesh, FitIntoReport]:
    """Move a mesh's vertices so that it projects inside every silhouette (the core of the
    ``mesh.fit_into`` node; the module's docstring gives the method and its measured effect).

    Parameters
    ----------
    mesh : Mesh
        A closed mesh around the subject, e.g. ``shell.visual_hull``'s. Its faces are kept.
    silhouettes : sequence of (H, W) bool arrays
        One per camera: ``mask | head_mask`` as ``shell.visual_hull`` forms them
        (``view_silhouettes``, grown as the hull was by ``grow_silhouettes``).
    cameras : sequence of Camera
    names : sequence of str, optional
        The views' names, for errors.
    iterations : int
        At most this many rounds; it also stops after five rounds that left no fewer
        vertices outside, and when no more than ``tolerance`` of them are.
    step : float
        The share of each round's smoothed displacement applied.
    smoothing : int
        Umbrella passes over the displacement field per round (each vertex halfway towards
        its neighbours' mean): more keeps the surface smoother and converges more slowly (on
        the synthetic hull, 3 passes took twice the rounds of 1 for the same error); 0 moves
        only the vertices outside.
    tolerance : float
        Stop when no more than this share of the vertices is outside.
    log : logging.Logger, optional
        A warning when it stops on folds.

    Returns
    -------
    (Mesh, FitIntoReport)
        The moved mesh (the input's faces, normals recomputed; the input's vertices bit for
        bit when none is outside) and what was done.

    Raises
    ------
    NodeError
        ``input 'mesh'``: no faces; ``input 'capture'``: a view that sees none of the mesh.

    Examples
    --------
    >>> out, report = fit_into_mesh(hull, silhouettes, cameras)  # doctest: +SKIP
    """
    from ._arrays import mesh_from_arrays

    faces = np.asarray(mesh.faces, np.int64)
    X0 = np.asarray(mesh.vertices, np.float64)
    if not len(faces) or not len(X0):
        raise NodeError("the mesh has no faces: mesh.fit_into moves a closed mesh's vertices", input="mesh")
    names = list(names) if names is not None else [f"#{i}" for i in range(len(cameras))]
    sils = [np.ascontiguousarray(s, bool) for s in silhouettes]
    for s, c, name in zip(sils, cameras, names):
        if s.shape != (c.height, c.width):
            raise NodeError(f"view {name!r}: its silhouette is {s.shape[1]} x {s.shape[0]} px, its camera "
                            f"{c.width} x {c.height}", input="capture")
    used = np.unique(faces)
    lookups = [silhouette_lookup(s) for s in sils]
    umbrella = _umbrella(faces, len(X0))

    def evaluate(X):
        best = np.zeros_like(X)
        best_norm = np.zeros(len(X))
        outside = np.zeros(len(X), bool)
        for c, s, lk, name in zip(cameras, sils, lookups, names):
            m, seen, out = outside_moves(X, c, s, lk)
            if not seen[used].any():
                raise NodeError(f"view {name!r} sees none of the mesh (every vertex is behind its camera or outside "
                                f"its frame): its camera pose is wrong, or the mesh is not this capture's",
                                input="capture")
            norm = np.linalg.norm(m, axis=1)
            take = norm > best_norm
            best[take] = m[take]
            best_norm[take] = norm[take]
            outside |= out
        return best, outside

    X = X0.copy()
    folded0 = flipped_faces(X0, X0, faces)  # degenerate input faces
    moves, outside = evaluate(X)
    before = int(outside[used].sum())
    allowed = int(np.floor(tolerance * len(used)))
    done = 0
    stalled = False
    count = before
    best, since = before, 0
    while count > allowed and done < iterations and since < PATIENCE:
        D = moves
        for _ in range(int(smoothing)):
            D = 0.5 * D + 0.5 * (umbrella @ D)
        s = float(step)
        ok = False
        for attempt in range(MAX_TRIES):
            Xn = X + s * D
            bad = flipped_faces(X0, Xn, faces) & ~folded0
            if not bad.any():
                ok = bool(np.any(Xn != X))
                break
            D = D.copy()
            D[faces[bad].ravel()] = 0.0  # hold the vertices of the faces it would fold
            if attempt >= 2:
                s *= 0.5
        if not ok:
            stalled = True
            if log is not None:
                log.warning("mesh.fit_into: stopped after %d rounds: every step left would fold faces over "
                            "(%d vertices still outside)", done, count)
            break
        X = Xn
        done += 1
        moves, outside = evaluate(X)
        count = int(outside[used].sum())
        best, since = (count, 0) if count < best else (best, since + 1)
    if done == 0:
        X = X0
    move = np.linalg.norm(X - X0, axis=1)[used]
    report = FitIntoReport(before, count, int(len(used)), done, float(move.mean()), float(move.max()),
                           int((flipped_faces(X0, X, faces) & ~folded0).sum()), stalled)
    out = mesh_from_arrays(X, faces.astype(np.int32)) if done else mesh
    return out, report
