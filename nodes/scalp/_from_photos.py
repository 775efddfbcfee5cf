"""The follicle region found in the photographs: the head surface under the hair masks."""

from __future__ import annotations

import numpy as np

from hairgraph import Context, NodeError, node

from ..camera import shrunk_camera
from ..types import Camera, Capture, Mesh, SurfaceRegion
from ._region import face_adjacency

__all__ = ["from_photos", "photo_scalp_faces", "hairline_floor", "region_iou"]


def _face_geometry(head: Mesh):
    tri = np.asarray(head.vertices, np.float64)[np.asarray(head.faces, np.int64)]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    normal = cross / np.maximum(2.0 * area[:, None], 1e-300)
    return tri.mean(axis=1), normal, area


def region_iou(a: np.ndarray, b: np.ndarray, area: np.ndarray) -> float:
    """Area-weighted intersection over union of two face masks."""
    union = float(area[a | b].sum())
    return float(area[a & b].sum()) / union if union > 0 else 1.0


def _sample(image: np.ndarray, uv: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Nearest-pixel values of a 2D array at pixels ``uv`` where ``ok`` (False elsewhere)."""
    h, w = image.shape[:2]
    out = np.zeros(len(uv), image.dtype)
    u = np.rint(uv[ok, 0]).astype(np.int64)
    v = np.rint(uv[ok, 1]).astype(np.int64)
    out[ok] = image[np.clip(v, 0, h - 1), np.clip(u, 0, w - 1)]
    return out


def _components(mask: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    keep = mask[a] & mask[b]
    n = len(mask)
    g = coo_matrix((np.ones(int(keep.sum())), (a[keep], b[keep])), shape=(n, n))
    return connected_components(g, directed=False)[1]


def _clean(mask: np.ndarray, area: np.ndarray, a: np.ndarray, b: np.ndarray, smooth: int,
           close: int = 0, max_hole: float = 0.1) -> np.ndarray:
    """One connected region: gaps closed, the largest part (by area), holes filled, boundary smoothed."""
    from scipy.sparse import coo_matrix

    n = len(mask)
    adj = coo_matrix((np.ones(2 * len(a)), (np.r_[a, b], np.r_[b, a])), shape=(n, n)).tocsr()
    deg = np.asarray(adj.sum(axis=1)).ravel()

    def largest(m):
        if not m.any():
            return m
        lab = _components(m, a, b)
        w = np.bincount(lab[m], weights=area[m], minlength=lab.max() + 1)
        return m & (lab == int(np.argmax(w)))

    def fill(m):
        # every part of the complement but the largest (the face, the neck) is a hole; holes
        # smaller than ``max_hole`` of the region are filled (a parting, a gap between
        # views), larger ones are skin the photographs show (a bald crown) and stay
        rest = ~m
        if not rest.any():
            return m
        lab = _components(rest, a, b)
        w = np.bincount(lab[rest], weights=area[rest], minlength=lab.max() + 1)
        big = int(np.argmax(w))
        small = (w < max_hole * float(area[m].sum())) & (np.arange(len(w)) != big)
        return m | (rest & small[lab])

    m = mask.copy()
    for _ in range(int(close)):  # a closing: rings of faces grown, then shrunk
        m = m | (adj @ m.astype(np.float64) > 0)
    for _ in range(int(close)):
        m = m & ~(adj @ (~m).astype(np.float64) > 0)
    m = fill(largest(m))
    for _ in range(int(smooth)):
        votes = adj @ m.astype(np.float64)
        m = np.where(votes * 2 > deg, True, np.where(votes * 2 < deg, False, m))
    return fill(largest(m))


# The lowest the hairline goes, against the azimuth about the ears' midpoint (0 = the face,
# 90 = over an ear, 180 = the nape): height above the ears' level in units of the ear-to-eye
# depth D (about 76 mm on an adult head). Adult hairlines: the forehead's a head-width above
# the brows, the temples lower, the sideburns down to the ear's top, over the ears, then
# down behind them to the nape below the ears' level. Each value here is about 0.2 D
# (15 mm) below those, a floor the photographs' vote works above.
_FLOOR = np.array([[0.0, 0.75], [45.0, 0.6], [60.0, 0.25], [75.0, 0.0], [90.0, 0.35], [105.0, 0.35],
                   [120.0, -0.25], [150.0, -0.6], [180.0, -0.72]])


def _floor_of(landmarks: dict):
    """(ears' midpoint, unit forward, side, ear-to-eye depth D) or None."""
    ears = [np.asarray(landmarks[n], np.float64) for n in ("left_ear", "right_ear") if n in landmarks]
    eyes = [np.asarray(v, np.float64) for n, v in landmarks.items() if "_eye" in n]
    if len(ears) < 2 or not eyes:
        return None
    e = 0.5 * (ears[0] + ears[1])
    fwd = np.mean(eyes, axis=0) - e
    fwd[1] = 0.0
    depth = float(np.linalg.norm(fwd))
    if depth < 1e-6:
        return None
    fwd = fwd / depth
    return e, fwd, np.cross(np.array([0.0, 1.0, 0.0]), fwd), depth


def hairline_floor(landmarks: dict, points: np.ndarray, *, margin: float = 0.0) -> np.ndarray | None:
    """Which points lie above the lowest plausible hairline (None without ear and eye landmarks).

    The floor is :data:`_FLOOR` about the midpoint of the ``left_ear`` / ``right_ear``
    landmarks, the face toward the eyes' midpoint (any of the ``*_eye_*`` landmarks), Y up,
    lowered by ``margin`` mm.
    """
    frame = _floor_of(landmarks)
    if frame is None:
        return None
    e, fwd, side, depth = frame
    q = np.asarray(points, np.float64) - e
    az = np.degrees(np.abs(np.arctan2(q @ side, q @ fwd)))
    floor = np.interp(az, _FLOOR[:, 0], _FLOOR[:, 1]) * depth - margin
    return q[:, 1] > floor


def photo_scalp_faces(capture: Capture, head: Mesh, *, min_facing: float = 0.35, depth_tolerance: float = 3.0,
                      hair_vote: float = 0.7, smooth: int = 3, raster_side: int = 640, min_views: int = 1,
                      floor_margin: float | None = 0.0, close: int = 3):
    """The scalp face mask and the per-face evidence (see :func:`from_photos`).

    Returns ``(mask, seen, hair)``: the cleaned (M,) bool mask, and (V, M) float arrays:
    how directly each view sees each face (its facing cosine, 0 where hidden or outside the
    frame) and whether the view's mask says hair there.
    """
    from ..render import rasterize_mesh

    faces = np.asarray(head.faces)
    if len(faces) == 0:
        raise NodeError("the head mesh has no faces", input="head")
    c, nrm, area = _face_geometry(head)
    views = [v for v in capture.views if v.mask is not None]
    if not views:
        raise NodeError("no view of the capture has a hair mask: the scalp is found where the masks say hair",
                        input="capture")
    seen = np.zeros((len(views), len(c)))
    hair = np.zeros((len(views), len(c)))
    for k, view in enumerate(views):
        cam = view.camera
        mask = np.asarray(view.mask, bool)
        if not mask.any():
            raise NodeError(f"view {view.name!r}: its hair mask is empty", input="capture")
        if mask.mean() > 0.98:
            raise NodeError(f"view {view.name!r}: its hair mask covers the whole frame", input="capture")
        to_cam = cam.center[None] - c
        dist = np.linalg.norm(to_cam, axis=1)
        facing = np.einsum("ij,ij->i", nrm, to_cam) / np.maximum(dist, 1e-12)
        small, _ = shrunk_camera(cam, raster_side)
        depth = rasterize_mesh(head, small).depth
        z = cam.to_camera(c)[:, 2]
        uv_s = small.project(c)
        uv = cam.project(c)
        inside = np.all(np.isfinite(uv), axis=1) & (z > 0)
        inside &= (uv[:, 0] > -0.5) & (uv[:, 0] < cam.width - 0.5) & (uv[:, 1] > -0.5) & (uv[:, 1] < cam.height - 0.5)
        # the depth test in the shrunk raster: the nearest surface within a pixel's footprint
        # (a face's centroid may lie a little behind the surface a neighbouring face shows)
        from scipy.ndimage import maximum_filter

        dmax = maximum_filter(np.where(np.isfinite(depth), depth, -np.inf), size=3)
        front = _sample(dmax.astype(np.float64), uv_s, inside)
        pix = float(np.median(z[inside])) / float(small.K[0, 0]) if inside.any() else 1.0
        visible = inside & (z <= front + depth_tolerance + 2.0 * pix)
        seen[k] = np.where(visible & (facing > min_facing), facing, 0.0)
        hair[k] = _sample(mask, uv, inside)
    if not (seen > 0).any():
        raise NodeError("no view sees the head: check the cameras (each looks at the head and has it in frame)",
                        input="capture")
    weight = seen.sum(axis=0)
    vote = np.where(weight > 0, (seen * hair).sum(axis=0) / np.maximum(weight, 1e-12), 0.0)
    raw = (vote > hair_vote) & ((seen > 0).sum(axis=0) >= min_views)
    if floor_margin is not None:
        floor = hairline_floor(capture.landmarks, c, margin=float(floor_margin))
        if floor is not None:
            raw &= floor
    a, b = face_adjacency(faces)
    mask = _clean(raw, area, a, b, smooth, close)
    return mask, seen, hair


@node("scalp.from_photos", version=1)
def from_photos(capture: Capture, head: Mesh, *, min_facing: float = 0.35, hair_vote: float = 0.7,
                smooth: int = 3, close: int = 3, floor_margin: float = 0.0, hairline_floor: bool = True,
                ctx: Context) -> SurfaceRegion:
    """The follicle region found in the photographs: the head surface under the hair masks.

    Parameters
    ----------
    capture : Capture
        Views with hair masks and cameras (the scalp boundary is not used).
    head : Mesh
        The head surface (the capture's, or one fitted by ``mesh.fit_template``).
    min_facing : float
        A view sees a face directly when the face is not hidden from it and the cosine
        between its normal and the direction to the camera exceeds this.
    hair_vote : float
        A face is scalp when the views that see it directly, each weighted by that cosine,
        say hair by more than this share.
    smooth : int
        Majority-vote iterations over face neighbours that smooth the boundary.
    close : int
        Rings of faces of the closing (grown, then shrunk) that bridges gaps in the raw mask,
        such as a parting the top view sees as skin.
    floor_margin : float
        How far (mm) below the plausible lowest hairline (:func:`hairline_floor`, from the
        capture's ear and eye landmarks) the region may reach.
    hairline_floor : bool
        False: no floor (the masks alone decide; hair hanging over the ears and neck then
        counts as scalp).

    Returns
    -------
    SurfaceRegion
        The head mesh and the mask of its scalp faces: one connected region (holes only
        where the photographs show a large patch of skin inside it).

    Notes
    -----
    Paper §2 traces the follicle region by hand; issue 16 finds it in the photographs.
    Per face: its centroid and normal; per view with a mask: visibility by a depth test of
    the centroid against the head rasterised through the view's camera (shrunk to at most
    640 pixels a side, :func:`hairgraph.nodes.render.rasterize_mesh`), facing (the normal
    toward the camera), and the mask at the centroid's pixel. Views see a face directly when
    it is visible and faces them; a face is scalp when their facing-weighted vote says hair.
    The front and side views give the hairline, the top view the crown. The raw mask is
    cleaned: a closing of ``close`` face rings (bridges a parting or the skin between sparse
    strands), its largest connected part (face adjacency, by area), holes filled (the parts
    of the rest but the largest, each under a tenth of the region's area: a larger one is
    skin the photographs show, such as a bald crown, and stays), ``smooth`` majority votes
    over neighbours, and the largest part and the holes again.

    Hair that hangs over the ears, forehead or neck lies on the skin in the view that sees
    that skin most directly, so the masks alone call it scalp (area IoU 0.38-0.70 on the
    accuracy suite, the long hair worst). A second view cannot outvote it (the back and the
    side views both see long hair on the neck), so the vote is bounded below by a hairline
    floor (:func:`hairline_floor`): the lowest plausible hairline against the azimuth about
    the ears, in units of the ear-to-eye depth, from the capture's ``left_ear``,
    ``right_ear`` and eye landmarks (3D; without them no floor, and a warning). The masks
    decide above it: the crown, the forehead and temples, and any receding hairline. The
    floor is a prior of adult anatomy, set about 15 mm below the synthetic head's hairline;
    where long hair covers the skin down to it, the region's edge is the floor, so errors
    there are up to that margin. Measured on the accuracy suite (1296 x 972, 5 views, the
    true region from the traced boundary): IoU 0.867 straight-centre, 0.878 bob-side,
    0.878 wavy, 0.882 short-side, about 0.5 s each.

    Raises
    ------
    NodeError
        No view has a mask; a view's mask is empty or covers the whole frame (named); no
        view sees the head.

    Examples
    --------
    >>> scalp = from_photos(capture, capture.head)  # doctest: +SKIP
    >>> scalp.faces.sum() < len(capture.head.faces)  # doctest: +SKIP
    True
    """
    mask, seen, _ = photo_scalp_faces(capture, head, min_facing=min_facing, hair_vote=hair_vote, smooth=smooth,
                                      close=close, floor_margin=floor_margin if hairline_floor else None)
    if hairline_floor and _floor_of(capture.landmarks) is None:
        ctx.log.warning("scalp.from_photos: the capture has no ear and eye landmarks; no hairline floor, so hair "
                        "hanging over the ears or neck may count as scalp")
    views = [v for v in capture.views if v.mask is not None]
    for k, view in enumerate(views):
        if not (seen[k] > 0).any():
            ctx.log.warning("scalp.from_photos: view %r does not see the head; it is not used", view.name)
    _, _, area = _face_geometry(head)
    ctx.log.info("scalp from photos: %d of %d faces, %.0f mm^2", int(mask.sum()), len(mask), float(area[mask].sum()))
    return SurfaceRegion(mesh=head, faces=mask)
