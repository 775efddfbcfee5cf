"""Scalp: the follicle region on the head mesh (paper §2, §5).

Nodes
-----
``scalp.region``
    The faces of the head enclosed by the traced scalp boundary loop.

Helpers
-------
:func:`enclosed_faces`
    The same on arrays: the face mask a loop encloses.
:func:`closest_points`
    Closest points on a triangle mesh (with their faces and distances).
"""

from ._closest import closest_points
from ._region import enclosed_faces, region

__all__ = ["region", "enclosed_faces", "closest_points"]
