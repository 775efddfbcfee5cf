"""Strand growth and curve post-processing (paper §6).

Nodes: ``strands.grow`` (layered growth through the flow field, NumPy and OpenCL),
``strands.resample`` and ``strands.smooth`` (export-friendly curves), ``strands.clear_head``
(no point inside the head mesh: an exact test and a push to the surface), ``strands.wave``
(waves whose swing is measured in the photographs), ``strands.colour_from_photos`` (a
root-to-tip colour per strand from the photographs), ``strands.interpolate`` (dense render hair
from guides) and ``strands.colour_from_guides`` (the render hair in its guides' colours).
"""

from ._clear import clear_head, push_out_of_mesh
from ._colour import ColourResult, colour_from_photos, recover_colours
from ._curves import resample, resample_polylines, smooth
from ._grow import alpha_candidates, grow, grow_layers
from ._interpolate import GuideColourOutputs, InterpolateOutputs, colour_from_guides, interpolate
from ._wave import field_wave_transfer, measured_swing, wave, wave_polylines

__all__ = ["grow", "grow_layers", "alpha_candidates", "resample", "smooth", "resample_polylines", "clear_head",
           "push_out_of_mesh", "wave", "wave_polylines", "measured_swing", "field_wave_transfer",
           "interpolate", "InterpolateOutputs", "colour_from_guides", "GuideColourOutputs", "colour_from_photos", "recover_colours", "ColourResult"]
