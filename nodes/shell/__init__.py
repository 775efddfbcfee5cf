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

Visual hull (benchmarks/bench_visual_hull.py: a synthetic head and groom, masks = the true
shell's silhouettes at 2592 x 1944, 1 mm voxels, above the chin, hull to truth / truth to hull,
mean / p95 in mm): 5 views 5.9 / 20.4 and 6.8 / 24.3, 8 views 3.7 / 14.0 and 4.8 / 18.7,
12 views 2.9 / 12.3 and 4.0 / 17.1, with all of the truth inside the hull (a visual hull overestimates
where no view sees past the silhouettes). The hull from 5 x 2592 x 1944 masks (25 M voxels)
takes about 3 s with the OpenCL kernel on 2 busy CPU cores.
"""

from ._nodes import from_traces, reconstruct_shell, visual_hull
from ._visual_hull import grow_silhouettes, view_silhouettes, visual_hull_mesh

__all__ = ["from_traces", "reconstruct_shell", "visual_hull", "visual_hull_mesh", "view_silhouettes", "grow_silhouettes"]
