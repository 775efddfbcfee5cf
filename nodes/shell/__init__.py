"""Shell: the outer surface of the hair (paper §3), given or rebuilt from traced polylines.

Nodes
-----
``shell.from_traces``
    The capture's shell mesh, or one rebuilt from its traces.

Helpers
-------
:func:`reconstruct_shell`
    A shell through traces: screened Poisson (default) or the paper's horizontal sections.
"""

from ._nodes import from_traces, reconstruct_shell

__all__ = ["from_traces", "reconstruct_shell"]
