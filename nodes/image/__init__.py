"""2D hair observations from the photographs: the paper's strokes (§4.1) and Gabor
orientation fields (beyond the paper).

Seed path, one node per step on a single :class:`~hairgraph.nodes.types.Image` (binary
images are single-channel 0/1 float Images): ``image.prewitt_edges`` (eq 1-2, one-sided),
``image.ptile_threshold`` (eq 3-4), ``image.thin`` (Hilditch), ``image.remove_crossings``
(eq 5), ``image.remove_small_regions`` (theta), ``image.extract_strokes``; and the chain over
all views of a capture, ``image.strokes``. ``image.view`` gives one view's photograph and
mask to the step nodes, ``image.merge_strokes`` joins the strokes of several views, and
``image.draw_strokes`` draws any strokes (oriented ones by direction) over the photographs.

Dense path: ``image.gabor_orientation`` (orientation and confidence from a Gabor filter
bank) and ``image.orientation_samples`` (oriented two-point strokes from it, directed away
from the parting), so either path feeds the 3D flow. Every node also returns debug pictures
(Files). The strokes are oriented by ``flow.orient_strokes``.
"""

from ._extract import polyline_tangents, split_at_turns
from ._gabor import gabor_orientation_map
from ._mask import display_gray, view_hair_mask
from ._nodes import (BinaryOutputs, EdgeOutputs, SkeletonOutputs, StrokeOutputs, extract_strokes, prewitt_edges,
                     ptile_threshold, remove_crossings, remove_small_regions, strokes, thin)
from ._orientation import (OrientationOutputs, SampleOutputs, gabor_orientation, orientation_samples,
                           relative_confidence)
from ._views import ViewOutputs, draw_strokes, merge_strokes, view

__all__ = [
    "prewitt_edges", "ptile_threshold", "thin", "remove_crossings", "remove_small_regions", "extract_strokes",
    "strokes", "gabor_orientation", "orientation_samples", "view", "merge_strokes", "draw_strokes",
    "EdgeOutputs", "BinaryOutputs", "SkeletonOutputs", "StrokeOutputs", "OrientationOutputs", "SampleOutputs",
    "ViewOutputs", "polyline_tangents", "split_at_turns", "view_hair_mask", "relative_confidence",
    "gabor_orientation_map", "display_gray",
]
