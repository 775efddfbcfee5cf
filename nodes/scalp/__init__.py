"""Scalp: the follicle region on the head mesh (paper §2, §5).

Nodes
-----
``scalp.region``
    The faces of the head enclosed by the traced scalp boundary loop.
``scalp.from_photos``
    The faces of the head under the hair masks of the views that see them directly (no
    traced boundary: issue 16), cleaned to one region, above a landmark hairline floor.

Helpers
-------
:func:`enclosed_faces`
    The same on arrays: the face mask a loop encloses.
:func:`closest_points`
    Closest points on a triangle mesh (with their faces and distances).
:func:`photo_scalp_faces`
    ``scalp.from_photos`` on arrays, with the per-view evidence.
:func:`hairline_floor`
    Which points lie above the lowest plausible hairline, from ear and eye landmarks.
:func:`region_iou`
    Area-weighted IoU of two face masks.
"""

from ._closest import closest_points
from ._from_photos import from_photos, hairline_floor, photo_scalp_faces, region_iou
from ._region import enclosed_faces, region

__all__ = ["region", "enclosed_faces", "closest_points", "from_photos", "photo_scalp_faces", "hairline_floor",
           "region_iou"]
