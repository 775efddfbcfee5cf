"""Dense hair orientation from a bank of oriented Gabor filters (beyond the paper; as in
multi-view hair capture since Paris et al. 2004 and Chai et al. 2012).

Each filter is the even (cosine) Gabor kernel of OpenCV, made zero-mean:
exp(-(x'^2 + gamma^2 y'^2) / (2 sigma^2)) cos(2 pi x' / lambda), with x' across and y' along
the hair, at ``n`` hair orientations evenly spaced over [0, pi). A pixel's orientation is the
one with the strongest response |K_theta * I|; its confidence is the spread of the responses
over the orientations (their standard deviation: a strong, sharply tuned response is a
clear hair, a flat one is none). Refinement iterations filter the previous confidence map
again, which reinforces coherent strands and suppresses isolated noise.
"""

from __future__ import annotations

import numpy as np

__all__ = ["gabor_kernels", "gabor_orientation_map"]


def gabor_kernels(orientations: int, sigma: float, wavelength: float, gamma: float) -> tuple[list, np.ndarray]:
    """Zero-mean even Gabor kernels (float32) and the hair orientation (radians in [0, pi),
    image coordinates: 0 = +u, pi/2 = +v) each one responds to."""
    import cv2

    half = int(np.ceil(2.5 * sigma / min(gamma, 1.0)))  # the envelope is below 5 % beyond
    size = 2 * half + 1
    hair = np.arange(orientations) * (np.pi / orientations)
    kernels = []
    for phi in hair:
        # OpenCV's theta is the direction across the stripes: the hair runs at theta + pi/2
        k = cv2.getGaborKernel((size, size), sigma, float(phi + np.pi / 2), wavelength, gamma, 0.0, ktype=cv2.CV_32F)
        kernels.append((k - k.mean()).astype(np.float32))
    return kernels, hair.astype(np.float32)


def _bank(image: np.ndarray, kernels: list, hair: np.ndarray, pool: bool,
          progress=None) -> tuple[np.ndarray, np.ndarray]:
    """Strongest orientation and response spread of every pixel. The running argmax keeps the
    orientation index in the low mantissa bits of the (non-negative) response, so one
    integer maximum updates value and index together."""
    import cv2

    shape = image.shape
    n = len(kernels)
    bits = max(int(np.ceil(np.log2(max(n, 2)))), 1)
    low = np.int32((1 << bits) - 1)
    best = np.zeros(shape, np.int32)
    s1 = np.zeros(shape, np.float32)
    s2 = np.zeros(shape, np.float32)
    sq = np.empty(shape, np.float32)
    for i, k in enumerate(kernels):
        r = cv2.filter2D(image, cv2.CV_32F, k, borderType=cv2.BORDER_REFLECT)
        if pool:
            # even filters vanish a quarter wavelength off a hair's centre; pooling the energy
            # over the 3 x 3 neighbourhood fills that gap
            cv2.multiply(r, r, dst=r)
            cv2.boxFilter(r, -1, (3, 3), dst=r, normalize=True, borderType=cv2.BORDER_REFLECT)
            cv2.sqrt(r, dst=r)
        else:
            np.abs(r, out=r)
        np.add(s1, r, out=s1)
        np.multiply(r, r, out=sq)
        np.add(s2, sq, out=s2)
        key = r.view(np.int32)
        np.bitwise_and(key, ~low, out=key)
        np.bitwise_or(key, np.int32(i), out=key)
        cv2.max(best, key, dst=best)
        if progress is not None:
            progress(i + 1, n)
    mean = s1 / np.float32(n)
    var = np.maximum(s2 / np.float32(n) - mean * mean, 0.0)
    return hair[best & low], np.sqrt(var).astype(np.float32)


def gabor_orientation_map(gray: np.ndarray, mask: np.ndarray | None = None, *, orientations: int = 180,
                          sigma: float = 2.0, wavelength: float = 4.0, gamma: float = 0.5, iterations: int = 0,
                          pool: bool = True, progress=None) -> tuple[np.ndarray, np.ndarray]:
    """Orientation (H x W float32, [0, pi)) and confidence (H x W float32 >= 0) of a grey
    picture; both 0 outside ``mask``. Only the mask's bounding box (plus the kernel's reach)
    is filtered."""
    g = np.ascontiguousarray(gray, np.float32)
    h, w = g.shape
    kernels, hair = gabor_kernels(orientations, sigma, wavelength, gamma)
    reach = kernels[0].shape[0] // 2
    if mask is not None:
        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        if len(rows) == 0:
            return np.zeros((h, w), np.float32), np.zeros((h, w), np.float32)
        r0, r1 = max(rows[0] - reach, 0), min(rows[-1] + reach + 1, h)
        c0, c1 = max(cols[0] - reach, 0), min(cols[-1] + reach + 1, w)
    else:
        r0, r1, c0, c1 = 0, h, 0, w
    crop = g[r0:r1, c0:c1]
    m = None if mask is None else mask[r0:r1, c0:c1]
    steps = iterations + 1
    src = crop
    for it in range(steps):
        cb = None if progress is None else (lambda d, t, it=it: progress(it * t + d, steps * t))
        ang, conf = _bank(np.ascontiguousarray(src), kernels, hair, pool, cb)
        if m is not None:
            conf[~m] = 0
        if it + 1 < steps:
            scale = np.percentile(conf[conf > 0], 99) if np.any(conf > 0) else 1.0
            src = np.clip(conf / max(float(scale), 1e-12), 0, 1).astype(np.float32)
    angles = np.zeros((h, w), np.float32)
    confidence = np.zeros((h, w), np.float32)
    if m is not None:
        ang = np.where(m, ang, 0)
    angles[r0:r1, c0:c1] = ang
    confidence[r0:r1, c0:c1] = conf
    return angles, confidence
