"""Rasterising meshes and rendering strands through capture cameras.

``rasterize_mesh`` is a z-buffer rasteriser other families use (depth, face and world
position per pixel). The strand renderer and its nodes are added to this family's API below.
"""

from ._raster import Raster, rasterize_mesh

__all__ = ["Raster", "rasterize_mesh"]
