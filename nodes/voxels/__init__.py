"""Voxels: the hair region Omega_1 on a regular grid (paper §4.3) and inside tests for meshes.

Nodes
-----
``voxels.hair_region``
    Voxels inside the shell and outside the head, labelled (hair, shell side, scalp side,
    head) with an outward normal per hair voxel.

Helpers
-------
:func:`inside_mesh`, :func:`voxelize_solid`
    Point-in-mesh tests by ray parity, robust to open meshes (boundaries are capped) and to
    any winding.
:func:`head_center`
    The centroid of the volume a head mesh encloses.
:func:`shell_band`
    The hair voxels within a distance of the shell side (the growth's and the
    interpolation's ``inset``).
"""

from ._region import hair_region, head_center, shell_band
from ._solid import capped_triangles, inside_mesh, voxelize_solid

__all__ = ["hair_region", "head_center", "shell_band", "inside_mesh", "voxelize_solid", "capped_triangles"]
