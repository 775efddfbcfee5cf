"""A scalar field sampled on a regular grid: trilinear value and gradient at many points."""

from __future__ import annotations

import numpy as np

__all__ = ["GridField"]


class GridField:
    """Trilinear interpolation of ``values`` (X, Y, Z), sample (i, j, k) at
    ``origin + edge * (i, j, k)``. Outside the grid the nearest border cell extrapolates
    linearly, which keeps a signed distance positive (and growing) far from the head.

    The eight corner values of every cell are stored side by side, so that one lookup
    reads one cache line (random gathers dominate the cost of sampling many points).
    """

    def __init__(self, values: np.ndarray, origin: np.ndarray, edge: float) -> None:
        v = np.asarray(values, np.float32)
        self.origin = np.asarray(origin, np.float64)
        self.edge = float(edge)
        self._cells_shape = np.array(v.shape) - 1
        corners = [v[i:i + self._cells_shape[0], j:j + self._cells_shape[1], k:k + self._cells_shape[2]]
                   for i in (0, 1) for j in (0, 1) for k in (0, 1)]
        self._cells = np.stack(corners, axis=-1).reshape(-1, 8)
        cy, cz = self._cells_shape[1], self._cells_shape[2]
        self._strides = np.array([cy * cz, cz, 1])

    def sample(self, points: np.ndarray, *, gradient: bool = True):
        """Value (N,) and, when ``gradient``, the gradient (N, 3) of the trilinear field."""
        g = (np.asarray(points, np.float64) - self.origin) / self.edge
        i0 = np.clip(np.floor(g).astype(np.int64), 0, self._cells_shape - 1)
        f = (g - i0).astype(np.float32)  # may leave [0, 1] outside the grid: extrapolation
        c = self._cells[i0 @ self._strides]
        c000, c001, c010, c011, c100, c101, c110, c111 = c.T
        fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
        c00 = c000 + (c001 - c000) * fz
        c01 = c010 + (c011 - c010) * fz
        c10 = c100 + (c101 - c100) * fz
        c11 = c110 + (c111 - c110) * fz
        c0 = c00 + (c01 - c00) * fy
        c1 = c10 + (c11 - c10) * fy
        value = c0 + (c1 - c0) * fx
        if not gradient:
            return value.astype(np.float64)
        gx = c1 - c0
        gy = (c01 - c00) * (1 - fx) + (c11 - c10) * fx
        d0 = (c001 - c000) * (1 - fy) + (c011 - c010) * fy
        d1 = (c101 - c100) * (1 - fy) + (c111 - c110) * fy
        gz = d0 * (1 - fx) + d1 * fx
        grad = np.stack([gx, gy, gz], axis=1).astype(np.float64) / self.edge
        return value.astype(np.float64), grad

    def normal(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Value (N,) and unit gradient (N, 3)."""
        value, grad = self.sample(points)
        n = np.linalg.norm(grad, axis=1, keepdims=True)
        return value, grad / np.maximum(n, 1e-12)
