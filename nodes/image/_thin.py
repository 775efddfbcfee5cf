"""Thinning binary images to one-pixel lines: Hilditch's algorithm, exact and vectorised.

Hilditch's algorithm (as taught in the Japanese image-processing literature the paper
follows) scans the image in raster order, pass after pass, and marks a foreground pixel p
for deletion (value -1) when all six conditions hold on its neighbours x1..x8 (x1 right,
then counter-clockwise: x2 upper right, x3 up, x4 upper left, x5 left, x6 lower left,
x7 down, x8 lower right), with marked pixels still counting as foreground (|x|):

1. p is foreground;
2. p is a border point: one of x1, x3, x5, x7 is background;
3. p is not an end point: at least two neighbours are foreground;
4. p is not isolated: at least one neighbour is unmarked foreground;
5. deleting p keeps connectivity: the 8-connectivity number N8 (Yokoi) is 1;
6. two-pixel-wide lines survive: for every marked neighbour x_k, N8 with x_k cleared is 1.

Marked pixels are cleared at the end of each pass; passes repeat until nothing changes.

The scan is sequential only through conditions 4 and 6, which read the marks of the four
neighbours scanned before p (x2, x3, x4, x5). Conditions 1, 2, 3 and 5 depend on the
image at the start of the pass alone and are evaluated for all pixels at once with a
256-entry table. The remaining decision of a candidate is a table lookup on its 8-bit
neighbourhood and the 4 marks of its earlier neighbours (256 x 16). Candidates whose earlier
neighbours are not candidates decide at once; the others are resolved in rounds, each
round settling every candidate whose outcome no longer depends on an unsettled earlier
neighbour. The earliest unsettled candidate in raster order always settles, so this gives
exactly the sequential result (tested against a plain sequential implementation).
"""

from __future__ import annotations

import numpy as np

__all__ = ["hilditch", "hilditch_reference", "thin_opencv", "connectivity_number"]

# neighbour k = 1..8 as (row, column) offsets; bit k-1 of a neighbourhood code
_OFFSETS = ((0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1))
_EARLIER = (2, 3, 4, 5)  # neighbours scanned before p in raster order
_EARLIER_BITS = np.array([1 << (k - 1) for k in _EARLIER], np.int64)


def connectivity_number(code: int) -> int:
    """Yokoi's 8-connectivity number of a neighbourhood code (bit k-1 = x_k)."""
    x = [(code >> k) & 1 for k in range(8)]
    xb = [1 - v for v in x] + [1 - x[0]]  # x9 = x1
    return sum(xb[k] - xb[k] * xb[k + 1] * xb[k + 2] for k in (0, 2, 4, 6))


def _popcount(v: int) -> int:
    return bin(v).count("1")


def _tables() -> tuple[np.ndarray, np.ndarray]:
    n8 = np.array([connectivity_number(c) for c in range(256)])
    base = np.zeros(256, bool)
    for c in range(256):
        border = (c & 0b01010101) != 0b01010101  # condition 2
        base[c] = border and _popcount(c) >= 2 and n8[c] == 1  # conditions 2, 3, 5
    decide = np.zeros((256, 16), bool)
    for c in range(256):
        if not base[c]:
            continue
        for m in range(16):
            marked = sum(int(_EARLIER_BITS[j]) for j in range(4) if (m >> j) & 1)
            if marked & ~c:
                continue  # a mark on a background pixel cannot occur
            if _popcount(c) - _popcount(marked) < 1:  # condition 4
                continue
            ok = all(n8[c & ~int(b)] == 1 for b in _EARLIER_BITS if marked & int(b))  # condition 6
            decide[c, m] = ok
    return base, decide


_BASE, _DECIDE = _tables()
_KEEP, _DELETE, _OPEN = 0, 1, 2


def _resolve_table() -> np.ndarray:
    """Outcome of a candidate given its code, the marks of its settled earlier neighbours
    (4 bits) and which earlier neighbours are still unsettled (4 bits): keep, delete, or
    open when it depends on the unsettled ones. Index (code << 8) | (known << 4) | unknown."""
    known = np.arange(16)[:, None]
    unknown = np.arange(16)[None, :]
    can_delete = np.zeros((256, 16, 16), bool)
    can_keep = np.zeros((256, 16, 16), bool)
    for m in range(16):
        valid = (m & ~unknown) == 0  # m sets only unsettled neighbours (16 x 16 via broadcast)
        d = _DECIDE[:, (known | m)]  # (256, 16 known, 16 unknown)
        can_delete |= valid[None] & d
        can_keep |= valid[None] & ~d
    out = np.where(can_delete & can_keep, _OPEN, np.where(can_delete, _DELETE, _KEEP)).astype(np.uint8)
    return out.reshape(-1)


_RESOLVE = _resolve_table()
# contribution of an earlier neighbour j in state 0..3 to the resolve key: unsettled
# candidates set an unknown bit, marked pixels a known bit
_STATE_BITS = [np.array([0, 1 << j, 0, 1 << (4 + j)], np.intp) for j in range(4)]


def _codes(flat: np.ndarray, idx: np.ndarray, offs: np.ndarray) -> np.ndarray:
    code = np.zeros(len(idx), np.uint8)
    for k, o in enumerate(offs):
        code |= flat[idx + o] << k
    return code.astype(np.intp)


def hilditch(binary: np.ndarray, *, max_passes: int = 0) -> np.ndarray:
    """Thin a binary image (H x W, nonzero = foreground) with Hilditch's algorithm.

    Returns a bool H x W skeleton, identical to the sequential raster-scan algorithm.
    ``max_passes`` > 0 stops after that many passes (0: until convergence).
    """
    b = np.asarray(binary) != 0
    h, w = b.shape
    img = np.zeros((h + 2, w + 2), np.uint8)
    img[1:-1, 1:-1] = b
    W = w + 2
    flat = img.reshape(-1)
    offs = np.array([dr * W + dc for dr, dc in _OFFSETS], np.int64)
    earlier_offs = offs[[k - 1 for k in _EARLIER]]
    # Only pixels next to a deletion can change their decision in the next pass: a pixel
    # kept with no marked neighbour stays kept with any (more marks only add conditions).
    active = np.flatnonzero(flat)
    # per-pixel state during a pass: 0 not a candidate, 1 unsettled candidate,
    # 2 settled and kept, 3 settled and marked
    state = np.zeros(flat.shape, np.uint8)
    near = np.zeros(flat.shape, bool)
    passes = 0
    while len(active):
        if len(active) > len(flat) // 16:  # many pixels: shifted whole-image ORs are cheaper
            full = np.zeros_like(img)
            for k, (dr, dc) in enumerate(_OFFSETS):
                full[1:-1, 1:-1] |= img[1 + dr:h + 1 + dr, 1 + dc:w + 1 + dc] << k
            code = full.reshape(-1)[active].astype(np.intp)
        else:
            code = _codes(flat, active, offs)
        base = _BASE[code]
        cand = active[base]
        if len(cand) == 0:
            break
        ccode = code[base]
        state[cand] = 1
        # candidates none of whose earlier neighbours is a candidate decide at once
        maybe = state[cand + earlier_offs[0]].copy()
        for o in earlier_offs[1:]:
            maybe |= state[cand + o]
        delete = np.zeros(len(cand), bool)
        free = maybe == 0
        delete[free] = _DECIDE[ccode[free], 0]
        state[cand[free]] = 2 + delete[free]
        todo = np.flatnonzero(~free)
        while len(todo):
            p = cand[todo]
            key = ccode[todo] << 8
            for j, o in enumerate(earlier_offs):
                s = state[p + o]
                key |= _STATE_BITS[j][s]
            outcome = _RESOLVE[key]
            done = outcome != _OPEN
            dt = todo[done]
            dd = outcome[done] == _DELETE
            delete[dt] = dd
            state[cand[dt]] = 2 + dd
            todo = todo[~done]
        removed = cand[delete]
        state[cand] = 0
        flat[removed] = 0
        passes += 1
        if len(removed) == 0 or (max_passes and passes >= max_passes):
            break
        for o in offs:
            near[removed + o] = True
        near &= flat.view(bool)
        active = np.flatnonzero(near)
        near[active] = False
    return img[1:-1, 1:-1].astype(bool)


def hilditch_reference(binary: np.ndarray) -> np.ndarray:
    """Hilditch's algorithm as a plain sequential raster scan (slow; the specification the
    vectorised :func:`hilditch` is tested against)."""
    b = np.asarray(binary) != 0
    h, w = b.shape
    g = np.zeros((h + 2, w + 2), np.int8)
    g[1:-1, 1:-1] = b

    def n8(x):
        xb = [1 - v for v in x] + [1 - x[0]]
        return sum(xb[k] - xb[k] * xb[k + 1] * xb[k + 2] for k in (0, 2, 4, 6))

    changed = True
    while changed:
        changed = False
        for r in range(1, h + 1):
            for c in range(1, w + 1):
                if g[r, c] != 1:
                    continue
                x = [int(g[r + dr, c + dc]) for dr, dc in _OFFSETS]
                ax = [abs(v) for v in x]
                if sum(1 - ax[k] for k in (0, 2, 4, 6)) < 1:
                    continue
                if sum(ax) < 2:
                    continue
                if sum(1 for v in x if v == 1) < 1:
                    continue
                if n8(ax) != 1:
                    continue
                ok = True
                for k in range(8):
                    if x[k] == -1:
                        y = list(ax)
                        y[k] = 0
                        if n8(y) != 1:
                            ok = False
                            break
                if not ok:
                    continue
                g[r, c] = -1
                changed = True
        g[g == -1] = 0
    return g[1:-1, 1:-1] == 1


def thin_opencv(binary: np.ndarray, method: str) -> np.ndarray:
    """Zhang-Suen or Guo-Hall thinning from OpenCV's ximgproc (bool H x W)."""
    import cv2

    kind = {"zhang_suen": cv2.ximgproc.THINNING_ZHANGSUEN, "guo_hall": cv2.ximgproc.THINNING_GUOHALL}[method]
    src = (np.asarray(binary) != 0).astype(np.uint8) * 255
    return cv2.ximgproc.thinning(src, thinningType=kind) != 0
