"""Scalp: the follicle region on the head mesh (paper §2, §5) and closest points on meshes."""

from ._closest import closest_points

__all__ = ["closest_points"]
