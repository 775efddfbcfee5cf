"""Camera pose from 2D-3D landmark correspondences (Perspective-n-Point, OpenCV)."""

from __future__ import annotations

import numpy as np

from hairgraph import NodeError

from ..types import Camera

__all__ = ["solve_pnp", "reprojection_rms"]


def reprojection_rms(camera: Camera, points3d: np.ndarray, points2d: np.ndarray) -> float:
    """Root mean square distance (px) between projected ``points3d`` and ``points2d``."""
    uv = camera.project(np.asarray(points3d, np.float64))
    d2 = np.sum((uv - np.asarray(points2d, np.float64)) ** 2, axis=1)
    return float(np.sqrt(np.mean(d2))) if len(d2) else 0.0


def _check_inputs(K, dist, points3d, points2d, width, height, where: str):
    K = np.asarray(K, np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise NodeError(f"{where}K must be a finite 3 x 3 matrix with positive focal lengths", input="K")
    d = np.zeros(0) if dist is None else np.asarray(dist, np.float64).reshape(-1)
    if len(d) not in (0, 4, 5) or not np.all(np.isfinite(d)):
        raise NodeError(f"{where}dist must hold 0, 4 or 5 finite coefficients (k1, k2, p1, p2[, k3])",
                        input="dist")
    X = np.asarray(points3d, np.float64)
    x = np.asarray(points2d, np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or x.ndim != 2 or x.shape[1] != 2 or len(X) != len(x):
        raise NodeError(f"{where}landmarks must be matching (N, 3) world and (N, 2) pixel arrays, got "
                        f"{X.shape} and {x.shape}", input="landmarks")
    if len(X) < 4:
        raise NodeError(f"{where}camera pose needs at least 4 landmarks seen in the image, got {len(X)}",
                        input="landmarks")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(x))):
        raise NodeError(f"{where}landmark coordinates must be finite", input="landmarks")
    # degenerate configurations: points on a line (3D) or image points on a line
    s3 = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    s2 = np.linalg.svd(x - x.mean(axis=0), compute_uv=False)
    if s3[0] == 0 or s3[1] <= 1e-6 * s3[0]:
        raise NodeError(f"{where}the 3D landmarks are degenerate (coincident or collinear): the pose is "
                        "undetermined", input="landmarks")
    if s2[0] == 0 or s2[1] <= 1e-6 * s2[0]:
        raise NodeError(f"{where}the 2D landmarks are degenerate (coincident or collinear): the pose is "
                        "undetermined", input="landmarks")
    if int(width) <= 0 or int(height) <= 0:
        raise NodeError(f"{where}image width and height must be positive", input="width")
    return K, d, X, x


def solve_pnp(K, dist, points3d, points2d, width: int, height: int, *, ransac: bool = False,
              ransac_threshold: float = 8.0, where: str = "") -> tuple[Camera, float]:
    """The camera pose (R, t) that maps 3D landmarks onto their 2D observations.

    Parameters
    ----------
    K : array_like, (3, 3)
        Intrinsic matrix (pixels).
    dist : array_like or None
        OpenCV distortion (k1, k2, p1, p2[, k3]), or None / empty for none.
    points3d : array_like, (N, 3)
        Landmark positions in the world (mm), N >= 4, not all on a line.
    points2d : array_like, (N, 2)
        Their pixel positions in the image (pixel (0, 0) the centre of the top-left pixel).
    width, height : int
        Image size in pixels, stored in the camera.
    ransac : bool
        Reject outlier correspondences with ``cv2.solvePnPRansac`` (reprojection threshold
        ``ransac_threshold`` px) before refining on the inliers.
    ransac_threshold : float
        RANSAC inlier threshold in pixels.
    where : str
        Prefix for error messages (e.g. the file and JSON pointer of the view).

    Returns
    -------
    camera : Camera
        OpenCV convention, x_c = R X + t.
    rms : float
        Root mean square reprojection error (px) over the correspondences used (the
        inliers with ``ransac``).

    Raises
    ------
    NodeError
        With fewer than 4 correspondences, a degenerate set (coincident or collinear points),
        or when no solution puts every landmark in front of the camera.

    Notes
    -----
    Paper §2: the cameras of the five photographs. Several OpenCV solvers are tried
    (SQPnP, EPnP, and the iterative Levenberg-Marquardt one, which also covers planar sets);
    each result is refined by Levenberg-Marquardt on the reprojection error and the one with
    the lowest error that has every point in front of the camera is kept. Nearly orthographic
    set-ups (long lenses far away, as in the paper) leave the distance weakly determined by
    the perspective; the refinement still recovers it from well-spread landmarks.

    Examples
    --------
    >>> import numpy as np
    >>> from hairgraph.nodes.camera import look_at
    >>> truth = look_at([0, 0, 1500], [0, 0, 0], focal_px=3000, width=1000, height=800)
    >>> X = np.random.default_rng(0).uniform(-80, 80, (12, 3))
    >>> cam, rms = solve_pnp(truth.K, None, X, truth.project(X), 1000, 800)
    >>> bool(rms < 1e-6 and np.allclose(cam.center, truth.center, atol=1e-3))
    True
    """
    import cv2

    K, d, X, x = _check_inputs(K, dist, points3d, points2d, width, height, where)
    inliers = np.arange(len(X))
    if ransac:
        ok, rvec, tvec, idx = cv2.solvePnPRansac(X, x, K, d, reprojectionError=float(ransac_threshold),
                                                 iterationsCount=200, confidence=0.999,
                                                 flags=cv2.SOLVEPNP_EPNP)
        if not ok or idx is None or len(idx) < 4:
            raise NodeError(f"{where}RANSAC found no pose with 4 or more inlier landmarks", input="landmarks")
        inliers = np.sort(idx.reshape(-1))
    Xi, xi = X[inliers], x[inliers]
    candidates = []
    methods = [cv2.SOLVEPNP_SQPNP, cv2.SOLVEPNP_EPNP, cv2.SOLVEPNP_ITERATIVE]
    if ransac:
        candidates.append((rvec, tvec))
    for method in methods:
        try:
            ok, rvec0, tvec0 = cv2.solvePnP(Xi, xi, K, d, flags=method)
        except cv2.error:
            continue
        if ok:
            candidates.append((rvec0, tvec0))
    best = None
    for rvec0, tvec0 in candidates:
        rvec1, tvec1 = cv2.solvePnPRefineLM(Xi, xi, K, d, rvec0.copy(), tvec0.copy(),
                                            (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-12))
        R = cv2.Rodrigues(rvec1)[0]
        t = tvec1.reshape(3)
        if not np.all(Xi @ R.T[:, 2] + t[2] > 0):
            continue
        cam = Camera(K.copy(), d.copy(), R, t.astype(np.float64), int(width), int(height))
        rms = reprojection_rms(cam, Xi, xi)
        if np.isfinite(rms) and (best is None or rms < best[1]):
            best = (cam, rms)
    if best is None:
        raise NodeError(f"{where}no camera pose puts every landmark in front of the camera", input="landmarks")
    return best
