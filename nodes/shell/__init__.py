"""Shell: the outer surface of the hair (paper §3), given or rebuilt from traced polylines.

Nodes
-----
``shell.from_traces``
    The capture's shell mesh, or one rebuilt from its traces.
``shell.visual_hull``
    The hair-and-head volume carved from every view's mask and camera (issue 16): a
    watertight shell for captures of photographs alone.

Helpers
-------
:func:`reconstruct_shell`
    A shell through traces: screened Poisson (default) or the paper's horizontal sections.
:func:`visual_hull_mesh`
    The visual hull of a capture (mesh and carved grid), with optional silhouettes of one's own.

Accuracy (benchmarks/bench_shell.py: traces 1 cm apart on a known ellipsoidal cap, rebuilt
to true surface / true to rebuilt, mean and 95th percentile in mm): on exact traces both
methods are within 0.1 mm; with 0.3 / 0.5 / 1 mm of scanner noise Poisson gives
0.09 / 0.16 / 0.66-0.77 mean, the sections 0.15-0.17 / 0.26 / 1.0-4.1 (their splines pass
through the noise, and noisy crossings break sections apart), hence the default.
"""

from ._nodes import from_traces, reconstruct_shell, visual_hull
from ._visual_hull import visual_hull_mesh

__all__ = ["from_traces", "reconstruct_shell", "visual_hull", "visual_hull_mesh"]
