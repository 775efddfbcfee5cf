"""Cameras placed by eye, target and up vector (OpenCV convention)."""

from __future__ import annotations

import numpy as np

from hairgraph import NodeError

from ..types import Camera

__all__ = ["look_at", "intrinsics", "shrunk_camera"]


def intrinsics(focal_px: float, width: int, height: int, *, cx: float | None = None,
               cy: float | None = None) -> np.ndarray:
    """The 3 x 3 pinhole matrix K with square pixels and the principal point at the image
    centre ((W - 1) / 2, (H - 1) / 2: pixel (0, 0) is the centre of the top-left pixel)."""
    cx = (width - 1) / 2.0 if cx is None else float(cx)
    cy = (height - 1) / 2.0 if cy is None else float(cy)
    return np.array([[focal_px, 0.0, cx], [0.0, focal_px, cy], [0.0, 0.0, 1.0]])


def look_at(eye, target, up=(0.0, 1.0, 0.0), *, focal_px: float, width: int, height: int,
            dist=None) -> Camera:
    """A camera at ``eye`` looking at ``target``, with ``up`` pointing up in the image.

    Parameters
    ----------
    eye, target : array_like, (3,)
        Camera centre and the point it looks at (mm, world coordinates).
    up : array_like, (3,)
        World direction that appears up in the image (the image's -y_c); it must not be
        parallel to the viewing direction.
    focal_px : float
        Focal length in pixels (fx = fy).
    width, height : int
        Image size in pixels; the principal point is the image centre.
    dist : array_like, optional
        OpenCV distortion (k1, k2, p1, p2[, k3]); none by default.

    Returns
    -------
    Camera
        OpenCV convention: z_c along target - eye, x_c to the image's right, y_c down.

    Examples
    --------
    >>> cam = look_at([0, 0, 1000], [0, 0, 0], [0, 1, 0], focal_px=1000, width=641, height=481)
    >>> cam.project([[0, 0, 0], [10, 10, 0]]).round(3).tolist()
    [[320.0, 240.0], [330.0, 230.0]]
    """
    eye = np.asarray(eye, np.float64).reshape(3)
    target = np.asarray(target, np.float64).reshape(3)
    up = np.asarray(up, np.float64).reshape(3)
    forward = target - eye
    norm = np.linalg.norm(forward)
    if not np.isfinite(norm) or norm == 0:
        raise NodeError("look_at: eye and target must be distinct finite points", input="target")
    z = forward / norm
    x = np.cross(z, up)  # right = down x forward = forward x up
    if np.linalg.norm(x) < 1e-9 * max(np.linalg.norm(up), 1e-300) or np.linalg.norm(up) == 0:
        raise NodeError("look_at: the up vector is zero or parallel to the viewing direction", input="up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    t = -R @ eye
    if focal_px <= 0 or width <= 0 or height <= 0:
        raise NodeError("look_at: focal_px, width and height must be positive", input="focal_px")
    d = np.zeros(0) if dist is None else np.asarray(dist, np.float64).reshape(-1)
    return Camera(intrinsics(focal_px, width, height), d, R, t, int(width), int(height))


def shrunk_camera(cam: Camera, max_side: int) -> tuple[Camera, float]:
    """The camera of the same view with its image shrunk so that its longer side is at most
    ``max_side`` pixels (unchanged when it already is), and the scale factor s <= 1.

    The intrinsics scale with the image, keeping pixel centres at integer coordinates
    (contracts.md: pixel (0, 0) is the centre of the top-left pixel): f' = s f, c' = s c +
    (s - 1) / 2. Distortion, pose and everything else are the camera's own."""
    s = min(1.0, max_side / max(cam.width, cam.height))
    if s >= 1.0:
        return cam, 1.0
    K = np.array(cam.K, np.float64)
    K[:2] *= s
    K[:2, 2] += 0.5 * s - 0.5
    w, h = max(int(round(cam.width * s)), 1), max(int(round(cam.height * s)), 1)
    return Camera(K=K, dist=cam.dist, R=cam.R, t=cam.t, width=w, height=h), s
