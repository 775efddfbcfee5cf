"""Follicles on the scalp (paper §5): the parting on the head, hexagonal close packing,
layers by distance to the parting (eq 7) and the layer count from the hair thickness (eq 11).

Nodes: ``follicles.parting`` (a drawn stroke), ``follicles.find_parting`` (found in the top
photograph, with a confidence; the crown's whorl when there is no line), ``follicles.hcp``,
``follicles.layers``.
"""

from ._hcp import even_subset, hcp_follicles
from ._layers import assign_layers, distance_to_polyline, hair_thickness, layer_count
from ._nodes import PartingOutputs, find_parting, hcp, layers, lift_stroke, parting
from ._surface import interpolate_normals

__all__ = ["parting", "find_parting", "PartingOutputs", "hcp", "layers", "assign_layers", "hair_thickness",
           "layer_count", "distance_to_polyline", "lift_stroke", "interpolate_normals", "hcp_follicles", "even_subset"]
