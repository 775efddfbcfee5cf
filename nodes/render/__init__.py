"""Rasterising meshes and rendering strands through capture cameras.

Plain functions for other families: :func:`rasterize_mesh` (a z-buffer rasteriser: depth,
face and world position per pixel, :class:`Raster`), :func:`render_strands` (a groom and
its head as a linear RGBA image), :func:`render_passes` (that image with the hair's own
coverage and image-space direction, :class:`RenderPasses`), :func:`depth_maps` and
:func:`depth_behind` (the first-hit maps of the render's shadows, for depth tests of points
toward cameras and lights), :func:`light_transmittance` (what reaches points from each light
through the render's deep opacity shadows) and :func:`draw_label` (legible text on a picture). Nodes: ``render.strands`` (:func:`strands`) and
``render.contact_sheet`` (:func:`contact_sheet`). OpenCL (``strands.cl``) is loaded only
when a render runs.
"""

from ._depth import DepthMaps, depth_behind, depth_maps, light_transmittance
from ._nodes import RenderOutputs, contact_sheet, draw_label, strands
from ._raster import Raster, rasterize_mesh
from ._strands import DEFAULT_LIGHTS, RenderPasses, render_passes, render_strands

__all__ = ["Raster", "rasterize_mesh", "render_strands", "render_passes", "RenderPasses", "DEFAULT_LIGHTS",
           "RenderOutputs", "strands", "contact_sheet", "draw_label", "DepthMaps", "depth_maps", "depth_behind",
           "light_transmittance"]
