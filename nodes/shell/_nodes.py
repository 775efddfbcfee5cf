"""Shell nodes and the plain reconstruction entry point."""

from __future__ import annotations

from typing import Annotated, Literal

from hairgraph import Context, NodeError, Range, node

from ..types import Capture, Mesh
from ._traces import as_traces

__all__ = ["reconstruct_shell", "from_traces"]


def reconstruct_shell(traces, *, method: Literal["poisson", "sections"] = "poisson", center=None,
                      depth: int = 8, section_step: float = 2.0, edge: float = 2.0) -> Mesh:
    """The hair shell (outer hair surface) through traced 3D polylines.

    Parameters
    ----------
    traces : sequence of (K, 3) arrays
        Polylines traced along the hair surface, mm, Y up.
    method : {"poisson", "sections"}
        ``"poisson"``: screened Poisson reconstruction (pymeshlab) of the resampled traces
        with normals fitted across neighbouring traces and oriented away from ``center``,
        trimmed back to the traced part. ``"sections"``: the paper's horizontal sections,
        each a cubic spline r(phi) around the vertical axis through ``center``, triangulated
        between consecutive sections.
    center : array_like (3,), optional
        A point inside the head to orient by (default: the centre of the sphere that best
        fits the traces).
    depth : int
        Octree depth of the Poisson solve (8: cells of about 1/256 of the traces' extent).
    section_step : float
        Vertical distance between sections (mm), ``"sections"`` only.
    edge : float
        Target edge length along a section (mm), ``"sections"`` only.

    Returns
    -------
    Mesh
        The shell, wound with outward normals; open where the traces stop.

    Notes
    -----
    On traces 1 cm apart on a known ellipsoidal cap (benchmarks/bench_shell.py), both
    methods recover the surface to a few hundredths of a millimetre; with 0.3-1 mm of
    scanner noise on the traces, Poisson is about twice as accurate (the sections' splines
    interpolate the noise), so it is the default.

    Examples
    --------
    >>> from hairgraph.nodes.shell._reference import ellipsoid_cap
    >>> truth, traces = ellipsoid_cap()
    >>> shell = reconstruct_shell(traces, method="sections")
    >>> len(shell.faces) > 1000
    True
    """
    from ..mesh import mesh_from_arrays

    lines = as_traces(traces)
    if method == "poisson":
        from ._poisson import poisson_shell

        v, f = poisson_shell(lines, center=center, depth=depth)
    elif method == "sections":
        from ._sections import section_shell

        v, f = section_shell(lines, center=center, section_step=section_step, edge=edge)
    else:
        raise NodeError(f"unknown shell reconstruction method {method!r}: use 'poisson' or 'sections'",
                        input="method")
    return mesh_from_arrays(v, f)


@node("shell.from_traces", version=1)
def from_traces(capture: Capture, *, method: Literal["poisson", "sections"] = "poisson",
                depth: Annotated[int, Range(5, 11)] = 8,
                section_step: Annotated[float, Range(0.1, 50.0)] = 2.0,
                edge: Annotated[float, Range(0.1, 50.0)] = 2.0,
                ctx: Context) -> Mesh:
    """The hair shell of a capture: its own shell mesh, or one rebuilt from its traces.

    Parameters
    ----------
    capture : Capture
        A capture with either a ``hair_shell`` mesh (returned cleaned: merged vertices,
        consistent outward winding) or ``hair_traces``.
    method : {"poisson", "sections"}
        How to rebuild from traces (see :func:`reconstruct_shell`): screened Poisson
        (default, the more accurate on noisy traces) or the paper's horizontal sections.
    depth : int
        Poisson octree depth.
    section_step : float
        Distance between horizontal sections (mm), ``"sections"`` only.
    edge : float
        Target edge length along a section (mm), ``"sections"`` only.

    Returns
    -------
    Mesh
        The shell in mm, Y up, outward normals.

    Notes
    -----
    Paper §3: threads laid along the hair are scanned, cut by horizontal sections,
    spline-interpolated per section and triangulated. Reconstruction orients by the centre
    of the capture's head mesh.

    Examples
    --------
    >>> shell = from_traces(capture)  # doctest: +SKIP
    """
    if capture.shell is not None:
        from ..mesh import clean_mesh

        return clean_mesh(capture.shell, max_hole_edges=0)
    from ..capture import require

    require(capture, "hair_shell or hair_traces", why="a capture of photographs alone has neither: carve a shell "
            "from its masks with shell.visual_hull")
    center = None
    if capture.head is not None and len(capture.head.faces):
        from ..voxels import head_center

        center = head_center(capture.head)
    ctx.log.info("rebuilding the shell from %d traces (%s)", len(capture.traces), method)
    shell = reconstruct_shell(capture.traces, method=method, center=center, depth=depth,
                              section_step=section_step, edge=edge)
    ctx.log.info("shell: %d vertices, %d faces", len(shell.vertices), len(shell.faces))
    return shell
