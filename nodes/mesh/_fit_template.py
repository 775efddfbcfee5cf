"""A bald head for a capture without a scan: a template head fitted to the photographs (issue 16).

Steps (:func:`fit_head`):

1. **Landmarks** (:func:`capture_landmarks`): the capture's 3D landmarks, or, where it has
   none, its views' 2D landmarks triangulated (:func:`triangulate_landmarks`: the rays'
   least-squares meeting point, refined by minimising the reprojection error over every view
   that sees the landmark; a landmark seen by fewer than two views is left out).
2. **Similarity** (:func:`similarity`): rotation, uniform scale and translation of the
   template's landmarks onto the capture's (Umeyama, scikit-image's ``SimilarityTransform``).
3. **Landmark warp**: the residuals at the landmarks interpolated over space by a
   thin-plate spline with an affine part and smoothing (``scipy.interpolate.RBFInterpolator``):
   the anisotropic part of the head's shape (wider, longer, deeper) follows the landmarks
   everywhere, the cranium under the hair included.
4. **Silhouette fit** (:func:`silhouette_fit`): a few rounds of a smooth displacement field
   (Gaussian radial basis functions on control points about ``spacing`` apart over the
   head, regularised by the field's RKHS norm) fitted by least squares to (a) the landmarks
   and (b) per view, the head's outline vertices (rim vertices on the outline of the
   head's own projection) moved across the outline, along their normal, onto the edge
   between the view's skin and the background where the photograph shows one (the skin
   silhouette), and back inside the view's silhouette of head and hair where they stick
   out of it (the visual hull). Where hair covers the outline nothing is asked but the
   hull.

The fitted mesh keeps the template's triangles (so it stays closed and manifold); the fit
reports the faces whose normal turned by more than 90 degrees (folds: none is allowed).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import pathlib

import numpy as np

from hairgraph import NodeError

from ..camera import shrunk_camera
from ..types import Camera, Capture, Mesh

__all__ = ["similarity", "triangulate_landmarks", "capture_landmarks", "template_landmarks", "default_template",
           "view_evidence", "silhouette_fit", "fit_head", "FitReport"]

#: fewer common landmarks than this: no fit
MIN_LANDMARKS = 4
#: the landmark warp's affine part needs this many landmarks ...
AFFINE_LANDMARKS = 6
#: ... whose thinnest principal extent is at least this share of their widest
AFFINE_SPREAD = 0.3
#: without the affine part, the width (mm) of the Gaussians that carry the landmarks' residuals
LOCAL_SIGMA = 60.0


def _spans_3d(points: np.ndarray) -> bool:
    """Whether landmarks fix an affine map well: enough of them, spread in all three axes."""
    p = np.asarray(points, np.float64)
    if len(p) < AFFINE_LANDMARKS:
        return False
    sv = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    return bool(sv[2] >= AFFINE_SPREAD * sv[0])


# --------------------------------------------------------------------------- landmarks


def similarity(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The 4 x 4 similarity (rotation, uniform scale, translation) taking ``src`` (N, 3) onto
    ``dst`` (N, 3) in the least-squares sense (Umeyama 1991, scikit-image)."""
    from skimage.transform import SimilarityTransform

    tf = SimilarityTransform.from_estimate(np.asarray(src, np.float64), np.asarray(dst, np.float64))
    if not tf:
        raise NodeError(f"the landmarks do not fix a similarity (collinear or coincident): {tf}", input="capture")
    return np.asarray(tf.params, np.float64)


def _apply(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    return np.asarray(points, np.float64) @ matrix[:3, :3].T + matrix[:3, 3]


def _triangulate_one(cams: list[Camera], uv: np.ndarray) -> tuple[np.ndarray, float]:
    """One point from its pixels in two or more views: the rays' least-squares meeting point
    refined by Levenberg-Marquardt on the reprojection error. Returns (point, RMS px)."""
    from scipy.optimize import least_squares

    A = np.zeros((3, 3))
    b = np.zeros(3)
    for cam, p in zip(cams, uv):
        o, d = cam.rays(p[None])
        P = np.eye(3) - np.outer(d[0], d[0])
        A += P
        b += P @ o[0]
    x0 = np.linalg.solve(A, b)

    def residual(x):
        return np.concatenate([cam.project(x[None])[0] - p for cam, p in zip(cams, uv)])

    r0 = residual(x0)
    if np.all(np.isfinite(r0)):
        sol = least_squares(residual, x0, method="lm", xtol=1e-10, ftol=1e-10)
        x, r = sol.x, sol.fun
    else:
        x, r = x0, r0
    return x, float(np.sqrt(np.mean(np.square(r)))) if np.all(np.isfinite(r)) else float("inf")


def triangulate_landmarks(views, *, log=None) -> tuple[dict, dict]:
    """3D landmarks from the views' 2D ones: ``(points, errors)``, name -> [x, y, z] mm and
    name -> RMS reprojection error (px). A landmark seen by fewer than two views is left
    out, with a warning naming it and the view that sees it."""
    seen: dict[str, list] = {}
    for v in views:
        for name, uv in (v.landmarks or {}).items():
            seen.setdefault(name, []).append((v, np.asarray(uv, np.float64)))
    points, errors = {}, {}
    for name in sorted(seen):
        obs = seen[name]
        if len(obs) < 2:
            if log is not None:
                log.warning("mesh.fit_template: landmark %r is seen by one view only (%s): it needs two to be "
                            "triangulated and is left out", name, obs[0][0].name)
            continue
        x, err = _triangulate_one([v.camera for v, _ in obs], np.array([p for _, p in obs]))
        points[name] = [float(c) for c in x]
        errors[name] = err
    return points, errors


def capture_landmarks(capture: Capture, *, log=None) -> tuple[dict, str]:
    """The capture's 3D landmarks (name -> xyz mm) and where they came from: ``"capture"``
    (its own) or ``"triangulated"`` (from its views' 2D landmarks)."""
    if capture.landmarks:
        return {k: [float(x) for x in v] for k, v in capture.landmarks.items()}, "capture"
    points, errors = triangulate_landmarks(capture.views, log=log)
    if log is not None and points:
        log.info("mesh.fit_template: %d landmarks triangulated (RMS reprojection %s px)", len(points),
                 ", ".join(f"{k} {e:.2f}" for k, e in errors.items()))
    return points, "triangulated"


def template_landmarks(landmarks) -> dict:
    """Template landmarks from a dict (name -> [x, y, z] mm) or a JSON file holding one
    (either the dict itself or ``{"landmarks": {...}}``)."""
    if landmarks is None:
        return {}
    if isinstance(landmarks, (str, pathlib.Path)):
        path = pathlib.Path(landmarks)
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            raise NodeError(f"{path.name}: cannot read template landmarks ({e})", input="landmarks_file") from None
        if isinstance(doc, dict) and isinstance(doc.get("landmarks"), dict):
            doc = doc["landmarks"]
        landmarks = doc
        where = "landmarks_file"
    else:
        where = "template_landmarks"
    if not isinstance(landmarks, dict):
        raise NodeError("template landmarks must map a name to [x, y, z] mm", input=where)
    out = {}
    for k, v in landmarks.items():
        p = np.asarray(v, np.float64).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise NodeError(f"template landmark {k!r} must be [x, y, z] mm, got {v!r}", input=where)
        out[str(k)] = p.tolist()
    return out


@functools.lru_cache(maxsize=4)
def default_template(resolution: float = 2.0, triangles: int = 20000):
    """The synthetic head (``synthetic.head``'s :func:`~hairgraph.nodes.synthetic.build_head`,
    scale 1) as a template: (mesh, landmarks). Built once per process and size."""
    from ..synthetic import build_head

    model = build_head(scale=1.0, resolution=float(resolution), triangles=int(triangles))
    return model.mesh, {k: [float(x) for x in v] for k, v in model.landmarks.items()}


# --------------------------------------------------------------------------- evidence


@dataclasses.dataclass(frozen=True)
class ViewEvidence:
    """One view at working size: its camera, silhouette of head and hair, where the outline
    is the skin's (``edge``), and the maps that find the nearest such pixels."""

    name: str
    camera: Camera
    silhouette: np.ndarray        # (H, W) bool: head and hair
    edge: np.ndarray | None       # (H, W) bool: skin pixels next to the background
    hair: np.ndarray              # (H, W) bool: silhouette pixels that are not skin, grown by 1 px
    inside_index: np.ndarray      # (2, H, W): nearest silhouette pixel (row, col) of each pixel
    inside_depth: np.ndarray      # (H, W): distance (px) of a silhouette pixel to the background
    edge_index: np.ndarray | None  # (2, H, W): nearest skin-edge pixel


def _resize(mask: np.ndarray, cam: Camera) -> np.ndarray:
    import cv2

    m = np.asarray(mask, bool)
    if m.shape == (cam.height, cam.width):
        return m
    return cv2.resize(m.astype(np.float32), (cam.width, cam.height), interpolation=cv2.INTER_AREA) > 0.5


def _silhouette(mesh: Mesh, cam: Camera) -> np.ndarray:
    """The pixels (H, W) bool a mesh covers in a view (pixel centres inside a triangle)."""
    from ..render import rasterize_mesh

    return rasterize_mesh(mesh, cam).face >= 0


def view_evidence(capture: Capture, *, hull: Mesh | None = None, max_side: int = 800, hair_margin: float = 3.0,
                  landmarks: np.ndarray | None = None, log=None) -> list[ViewEvidence]:
    """Each usable view's evidence at working size (longer side at most ``max_side`` px).

    The silhouette is ``mask | head_mask``; the skin is ``head_mask``. A view without a
    head mask uses the projection of ``hull`` (the visual hull) as its silhouette and the
    part of it outside the hair mask as skin; without a hull it is not used (a warning).
    Skin-edge pixels are skin pixels beside a background pixel, at least ``hair_margin`` px
    from hair and 2 px from the frame's border (a frame that cuts the neck is no outline). A
    view that takes the hull is left out (a warning) when more than a fifth of ``landmarks``
    (3D, mm) project outside the hull (a hull carved from hair masks alone has lost the face).
    """
    import cv2
    from scipy import ndimage

    out, unused = [], []
    for v in capture.views:
        cam, _ = shrunk_camera(v.camera, max_side)
        hair = _resize(v.mask, cam) if v.mask is not None else np.zeros((cam.height, cam.width), bool)
        if v.head_mask is not None:
            skin = _resize(v.head_mask, cam)
            sil = hair | skin
        elif hull is not None:
            sil = _silhouette(hull, cam)
            skin = sil & ~hair
            if landmarks is not None and len(landmarks):
                near = cv2.dilate(sil.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
                uv = cam.project(np.asarray(landmarks, np.float64))
                ok = np.all(np.isfinite(uv), axis=1)
                iu = np.clip(np.rint(np.nan_to_num(uv[:, 0])).astype(np.int64), 0, cam.width - 1)
                iv = np.clip(np.rint(np.nan_to_num(uv[:, 1])).astype(np.int64), 0, cam.height - 1)
                lost = float(np.mean(~(ok & near[iv, iu])))
                if lost > 0.2:
                    if log is not None:
                        log.warning("mesh.fit_template: view %s has no head mask and %.0f%% of the landmarks lie "
                                    "outside the visual hull there (carved from hair masks alone?): the view is "
                                    "not used", v.name, 100 * lost)
                    continue
        else:
            unused.append(v.name)
            continue
        if not sil.any():
            raise NodeError(f"view {v.name!r}: its silhouette (hair and head masks) is empty", input="capture")
        bg = ~sil
        near_bg = cv2.dilate(bg.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        r = max(int(round(hair_margin)), 1)
        near_hair = cv2.dilate(hair.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1,) * 2))
        edge = skin & near_bg & ~near_hair.astype(bool)
        edge[:2] = edge[-2:] = False
        edge[:, :2] = edge[:, -2:] = False
        _, inside_index = ndimage.distance_transform_edt(bg, return_indices=True)
        inside_depth = ndimage.distance_transform_edt(np.pad(sil, 1))[1:-1, 1:-1]
        edge_index = ndimage.distance_transform_edt(~edge, return_indices=True)[1] if edge.any() else None
        hairy = cv2.dilate((sil & ~skin).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        out.append(ViewEvidence(v.name, cam, sil, edge if edge.any() else None, hairy, inside_index.astype(np.int32),
                                inside_depth.astype(np.float32),
                                None if edge_index is None else edge_index.astype(np.int32)))
    if unused and log is not None:
        log.warning("mesh.fit_template: view(s) %s have no head mask (and no hull is connected): they do not "
                    "constrain the head's outline", ", ".join(unused))
    return out


# --------------------------------------------------------------------------- the fit


@dataclasses.dataclass
class FitReport:
    """What a fit did: landmark residuals (mm) after each step, outline constraints used in
    the last round, rounds run, folded faces, vertices outside the hull (share)."""

    landmarks: list
    source: str
    similarity_scale: float
    affine: bool = False
    residual_similarity: float = float("nan")
    residual_warp: float = float("nan")
    residual_fit: float = float("nan")
    skin_constraints: int = 0
    hull_constraints: int = 0
    rounds: int = 0
    folded_faces: int = 0
    outside_hull: float = 0.0
    similarity_vertices: np.ndarray | None = None
    warp_vertices: np.ndarray | None = None


def _gauss(a: np.ndarray, b: np.ndarray, sigma: float) -> np.ndarray:
    from scipy.spatial.distance import cdist

    return np.exp(-cdist(a, b, "sqeuclidean") / (2.0 * sigma * sigma))


def _control_points(vertices: np.ndarray, spacing: float) -> np.ndarray:
    """One control point per occupied cell of a ``spacing`` grid: the mean of its vertices
    (deterministic; sorted by cell)."""
    cell = np.floor((vertices - vertices.min(axis=0)) / spacing).astype(np.int64)
    _, inv = np.unique(cell, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    n = inv.max() + 1
    sums = np.zeros((n, 3))
    np.add.at(sums, inv, vertices)
    return sums / np.bincount(inv, minlength=n)[:, None]


def _outline_constraints(ev: ViewEvidence, X: np.ndarray, normals: np.ndarray, faces: np.ndarray, *,
                         rim: float, reach_mm: float):
    """Constraints of one view on the current vertices: (indices, directions (k, 3), signed
    moves (k,) mm along them, kinds (k,) 0 = skin edge, 1 = hull)."""
    import cv2

    cam = ev.camera
    h, w = cam.height, cam.width
    C = cam.center
    ray = X - C
    depth = np.linalg.norm(ray, axis=1)
    d = ray / depth[:, None]
    nd = np.einsum("ij,ij->i", normals, d)
    uv = cam.project(X)
    ok = np.all(np.isfinite(uv), axis=1)
    ok &= (uv[:, 0] > 0.5) & (uv[:, 0] < w - 1.5) & (uv[:, 1] > 0.5) & (uv[:, 1] < h - 1.5)
    ok &= np.abs(nd) < rim
    # the head's own silhouette: its faces turned toward the camera cover it (a closed mesh)
    tri = X[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    front = np.einsum("ij,ij->i", fn, tri.mean(axis=1) - C) < 0
    own = _silhouette(Mesh(X, faces[front], normals), cam)
    own_depth = cv2.distanceTransform(np.pad(own, 1).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    iu = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, w - 1)
    iv = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, h - 1)
    ok &= own_depth[iv, iu] <= 2.0  # on the outline of the head's own projection
    idx = np.flatnonzero(ok)
    if not len(idx):
        return idx, np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int8)
    # the direction across the outline: the normal, made perpendicular to the ray
    a = normals[idx] - nd[idx, None] * d[idx]
    a /= np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    z = cam.to_camera(X[idx])[:, 2]
    mm_per_px = z / float(0.5 * (cam.K[0, 0] + cam.K[1, 1]))
    step = 0.5 * mm_per_px
    m = cam.project(X[idx] + step[:, None] * a) - uv[idx]
    m_len = np.linalg.norm(m, axis=1)
    good = np.isfinite(m_len) & (m_len > 1e-9)
    m = m / np.maximum(m_len, 1e-12)[:, None]
    mm_per_px = step / np.maximum(m_len, 1e-12)  # along a, per pixel of image motion
    p = uv[idx]
    pi, pj = iv[idx], iu[idx]
    moves = np.full(len(idx), np.nan)
    kinds = np.zeros(len(idx), np.int8)
    # (b) the hull: a vertex that projects onto the background goes back to 1 px inside the silhouette
    depth_in = ev.inside_depth[pi, pj]
    out = depth_in < 1.0
    if out.any():
        q = np.stack([ev.inside_index[1][pi, pj], ev.inside_index[0][pi, pj]], axis=1).astype(np.float64)
        s = np.einsum("ij,ij->i", q - p, m) - 1.0
        s = np.minimum(s, 0.0)  # inward only
        sel = out & good
        moves[sel] = s[sel] * mm_per_px[sel]
        kinds[sel] = 1
    # (a) the skin's outline: the nearest skin-edge pixel, across the outline (its outside
    # is background, its inside skin) and not too far
    if ev.edge_index is not None:
        e = np.stack([ev.edge_index[1][pi, pj], ev.edge_index[0][pi, pj]], axis=1).astype(np.float64)
        dv = e - p
        s = np.einsum("ij,ij->i", dv, m)
        perp = np.linalg.norm(dv - s[:, None] * m, axis=1)
        reach_px = reach_mm / np.maximum(mm_per_px, 1e-9)
        o = np.clip(np.rint(e + 2.0 * m).astype(np.int64), 0, [w - 1, h - 1])
        i = np.clip(np.rint(e - 2.0 * m).astype(np.int64), 0, [w - 1, h - 1])
        facing = (~ev.silhouette[o[:, 1], o[:, 0]]) & ev.silhouette[i[:, 1], i[:, 0]]
        # no hair between the vertex and the edge (nor under the vertex): an outline hidden
        # by hair says nothing of where the head's is
        t = np.linspace(0.0, 1.0, 17)
        seg = p[:, None, :] + t[None, :, None] * dv[:, None, :]
        su = np.clip(np.rint(seg[..., 0]).astype(np.int64), 0, w - 1)
        sv = np.clip(np.rint(seg[..., 1]).astype(np.int64), 0, h - 1)
        clear = ~ev.hair[sv, su].any(axis=1)
        sel = (np.abs(s) <= reach_px) & (perp <= 1.5 + 0.25 * np.abs(s)) & facing & clear & good & ~(kinds == 1)
        moves[sel] = s[sel] * mm_per_px[sel]
        kinds[sel] = 0
    keep = np.isfinite(moves)
    return idx[keep], a[keep], moves[keep], kinds[keep]


def silhouette_fit(vertices: np.ndarray, faces: np.ndarray, evidence: list[ViewEvidence], lm_base: np.ndarray,
                   lm_target: np.ndarray, *, spacing: float = 26.0, sigma: float = 32.0, stiffness: float = 1.0,
                   landmark_weight: float = 20.0, rounds: int = 5, rim: float = 0.25, reach: float = 15.0,
                   tol: float = 0.05):
    """The smooth displacement of ``vertices`` that puts the outline on the evidence.

    Returns (vertices, report dict). The field is u(x) = sum_k g(|x - c_k|) alpha_k over
    control points c_k (``spacing`` apart, Gaussian g of ``sigma`` mm), evaluated at the
    starting positions; each round refits alpha by least squares to the landmarks (weight
    ``landmark_weight`` each, 3D) and the outline moves of every view (1 each, along the
    normal), with ``stiffness`` times the field's RKHS norm alpha^T G alpha.
    """
    import scipy.linalg

    from ._arrays import vertex_normals

    X0 = np.asarray(vertices, np.float64)
    ctrl = _control_points(X0, spacing)
    K = len(ctrl)
    Kv = _gauss(X0, ctrl, sigma)               # (N, K)
    Kl = _gauss(lm_base, ctrl, sigma)          # (L, K)
    G = _gauss(ctrl, ctrl, sigma) + 1e-8 * np.eye(K)
    reg = np.kron(np.eye(3), G) * stiffness
    alpha = np.zeros((K, 3))
    X = X0.copy()
    report = {"skin": 0, "hull": 0, "rounds": 0}
    # the landmark rows: u(l) = target - base, one per axis
    lm_rows = np.kron(np.eye(3), Kl)           # (3L, 3K)
    lm_rhs = (lm_target - lm_base).T.reshape(-1)
    for r in range(int(rounds)):
        normals = vertex_normals(X, faces)
        u = X - X0
        rows, rhs = [lm_rows * np.sqrt(landmark_weight)], [lm_rhs * np.sqrt(landmark_weight)]
        n_skin = n_hull = 0
        for ev in evidence:
            idx, a, mv, kind = _outline_constraints(ev, X, normals, faces, rim=rim, reach_mm=reach)
            if not len(idx):
                continue
            rows.append(np.hstack([a[:, [0]] * Kv[idx], a[:, [1]] * Kv[idx], a[:, [2]] * Kv[idx]]))
            rhs.append(np.einsum("ij,ij->i", a, u[idx]) + mv)
            n_skin += int((kind == 0).sum())
            n_hull += int((kind == 1).sum())
        A = np.vstack(rows)
        b = np.concatenate(rhs)
        sol = scipy.linalg.cho_solve(scipy.linalg.cho_factor(A.T @ A + reg), A.T @ b)
        new_alpha = sol.reshape(3, K).T
        X_new = X0 + Kv @ new_alpha
        change = float(np.max(np.linalg.norm(X_new - X, axis=1)))
        alpha, X = new_alpha, X_new
        report.update(skin=n_skin, hull=n_hull, rounds=r + 1)
        if change < tol:
            break
    report["landmarks"] = lm_base + Kl @ alpha
    return X, report


def _folded(faces: np.ndarray, before: np.ndarray, after: np.ndarray) -> int:
    def fn(v):
        t = v[faces]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    return int(np.sum(np.einsum("ij,ij->i", fn(before), fn(after)) < 0.0))


def outside_share(vertices: np.ndarray, evidence: list[ViewEvidence], *, tolerance_px: float = 1.5) -> float:
    """The share of vertices that project more than ``tolerance_px`` outside some view's
    silhouette (outside the visual hull)."""
    bad = np.zeros(len(vertices), bool)
    for ev in evidence:
        cam = ev.camera
        uv = cam.project(vertices)
        ok = np.all(np.isfinite(uv), axis=1)
        iu = np.clip(np.rint(np.nan_to_num(uv[:, 0])).astype(np.int64), 0, cam.width - 1)
        iv = np.clip(np.rint(np.nan_to_num(uv[:, 1])).astype(np.int64), 0, cam.height - 1)
        inside = ev.silhouette[iv, iu]
        if not inside.all():
            from scipy import ndimage

            dist = ndimage.distance_transform_edt(~ev.silhouette)
            inside = dist[iv, iu] <= tolerance_px
        bad |= ok & ~inside
    return float(bad.mean()) if len(bad) else 0.0


def fit_head(template: Mesh, template_lm: dict, capture: Capture, *, hull: Mesh | None = None,
             landmark_smoothing: float = 1e4, spacing: float = 26.0, sigma: float = 32.0, stiffness: float = 1.0,
             landmark_weight: float = 20.0, rounds: int = 5, reach: float = 15.0, max_side: int = 800,
             log=None) -> tuple[Mesh, FitReport]:
    """Fit ``template`` (with its landmarks ``template_lm``) to ``capture``: (mesh, report).
    See ``mesh.fit_template``."""
    from scipy.interpolate import RBFInterpolator

    from ._arrays import mesh_from_arrays

    target_lm, source = capture_landmarks(capture, log=log)
    common = sorted(set(target_lm) & set(template_lm))
    if len(common) < MIN_LANDMARKS:
        have = ", ".join(common) if common else "none"
        missing = sorted(set(template_lm) - set(target_lm))
        where = ("its 3D landmarks" if source == "capture" else
                 "its views' 2D landmarks seen by two or more views")
        raise NodeError(f"the fit needs at least {MIN_LANDMARKS} landmarks that both the template and the capture "
                        f"have; from {where} there are {len(common)} ({have}); missing: "
                        f"{', '.join(missing) if missing else 'none'}", input="capture")
    src = np.array([template_lm[k] for k in common], np.float64)
    dst = np.array([target_lm[k] for k in common], np.float64)
    S = similarity(src, dst)
    scale = float(np.cbrt(np.linalg.det(S[:3, :3])))
    V0 = np.asarray(template.vertices, np.float64)
    faces = np.asarray(template.faces, np.int64)
    V1 = _apply(S, V0)
    L1 = _apply(S, src)
    report = FitReport(landmarks=common, source=source, similarity_scale=scale,
                       residual_similarity=float(np.mean(np.linalg.norm(L1 - dst, axis=1))),
                       similarity_vertices=V1)
    # the landmark warp: a thin-plate spline with its affine part where the landmarks span
    # the head in 3D, else Gaussians that fade to the similarity (an affine part fitted to a
    # few nearly coplanar face landmarks would tilt and stretch the cranium at will)
    report.affine = _spans_3d(dst)
    if report.affine:
        rbf = RBFInterpolator(L1, dst - L1, kernel="thin_plate_spline", smoothing=float(landmark_smoothing),
                              degree=1)
    else:
        rbf = RBFInterpolator(L1, dst - L1, kernel="gaussian", epsilon=1.0 / (np.sqrt(2.0) * LOCAL_SIGMA),
                              smoothing=1e-2, degree=0)
    V2 = V1 + rbf(V1)
    L2 = L1 + rbf(L1)
    report.residual_warp = float(np.mean(np.linalg.norm(L2 - dst, axis=1)))
    report.warp_vertices = V2
    evidence = view_evidence(capture, hull=hull, max_side=max_side, landmarks=dst, log=log)
    if evidence and rounds > 0:
        V3, r = silhouette_fit(V2, faces, evidence, L2, dst, spacing=spacing, sigma=sigma, stiffness=stiffness,
                               landmark_weight=landmark_weight, rounds=rounds, reach=reach)
        report.skin_constraints, report.hull_constraints, report.rounds = r["skin"], r["hull"], r["rounds"]
        report.residual_fit = float(np.mean(np.linalg.norm(r["landmarks"] - dst, axis=1)))
    else:
        V3 = V2
        report.residual_fit = report.residual_warp
    report.folded_faces = _folded(faces, V0, V3)
    report.outside_hull = outside_share(V3, evidence) if evidence else 0.0
    tri = V3[faces]
    if np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() < 0:  # a mirroring template
        faces = faces[:, ::-1]
    return mesh_from_arrays(V3, faces.astype(np.int32)), report
