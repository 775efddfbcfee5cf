"""Shell nodes and the plain reconstruction entry point."""

from __future__ import annotations

from typing import Annotated, Literal

from hairgraph import Context, NodeError, Range, node

from ..types import Capture, Mesh
from ._traces import as_traces

__all__ = ["reconstruct_shell", "from_traces", "visual_hull"]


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


@node("shell.visual_hull", version=1)
def visual_hull(capture: Capture, *, voxel_size: Annotated[float, Range(0.25, 20.0)] = 1.0,
                use_head: bool = True, grow: Annotated[float, Range(0.0, 20.0)] = 0.0,
                blur: Annotated[float, Range(0.0, 4.0)] = 1.0,
                smooth: Annotated[int, Range(0, 200)] = 10, mesh_step: Annotated[int, Range(1, 4)] = 2,
                backend: Literal["auto", "numpy", "opencl"] = "auto", ctx: Context) -> Mesh:
    """The hair-and-head volume carved from every view's silhouette: a closed shell from
    photographs, masks and cameras alone (issue 16).

    Parameters
    ----------
    capture : Capture
        At least two views, each with a ``mask`` (hair) and/or a ``head_mask`` (the rest of
        the head), and a camera.
    voxel_size : float
        Edge of the carving grid's voxels (mm).
    use_head : bool
        Where a view has no ``head_mask`` and the capture has a head mesh, unite the hair
        mask with the head's projection (synthetic captures have hair masks and a head).
    grow : float
        Dilate every silhouette by this much (mm at the subject) before carving: for masks
        that follow the strands more tightly than the shell should (a synthetic capture's
        true shell lies 3 mm outside its hair and bridges the gaps between strands), or to
        forgive a little calibration error. 0: the masks as they are.
    blur : float
        Gaussian sigma (voxels) on the occupancy before meshing (0: the voxel staircase).
    smooth : int
        Taubin smoothing steps on the mesh (pymeshlab).
    mesh_step : int
        Marching cubes step (voxels): 1 meshes every voxel, 2 (default) a quarter of the
        triangles, about 2-voxel edges.
    backend : {"auto", "numpy", "opencl"}
        The carving: the OpenCL kernel (visual_hull.cl) or the NumPy reference, which keep
        the same voxels; auto takes OpenCL where a device exists.

    Returns
    -------
    Mesh
        Watertight (every edge shared by two faces, once each way), wound outward, mm, Y
        up: the outer surface of head and hair as far as the views can tell.

    Notes
    -----
    Silhouettes: per view, ``mask | head_mask``, or ``mask | projection of the head mesh``
    when the view has no head mask (``use_head``), else the hair mask alone (a warning: the
    face is then carved away with the hair behind it). Bounds: the box around the common
    part of the views' cones through their silhouettes' bounding rectangles (linear
    programs). A voxel is kept when its centre projects, in front of the camera and inside
    the frame, onto a silhouette pixel of every view; outside a view's frame it is carved
    (a view vouches only for what it sees), so the hull is clipped to the common field of
    view, e.g. flat where the frames cut the neck. The largest connected part is meshed
    (marching cubes, scikit-image) and smoothed (pymeshlab). A visual hull contains the
    true volume when masks and cameras are right, and overestimates it where no view sees
    a concavity past the silhouettes (between five views 90 degrees apart: up to about a
    fifth of the radius toward the diagonals). benchmarks/bench_visual_hull.py, a synthetic
    head and groom at 2592 x 1944 and 1 mm, above the chin, hull to true shell / true shell
    to hull, mean / p95 mm: from the true shell's silhouettes, 5 views 5.9 / 20.4 and
    6.8 / 24.3 (12 views: 2.9 / 12.3 and 4.0 / 17.1), all of the truth inside; from the
    synthetic capture's own hair masks and the head, 5 views 5.6 / 15.7 and 5.9 / 16.1,
    with 40% of the true shell more than 4 mm outside (it lies 3 mm outside the strands and
    bridges their gaps); ``grow=3``: 5.0 / 18.5 and 5.6 / 21.4, 4% more than 4 mm outside.

    Examples
    --------
    >>> shell = visual_hull(capture, voxel_size=2.0)  # doctest: +SKIP
    >>> len(shell.faces) > 0  # doctest: +SKIP
    True
    """
    from ._visual_hull import visual_hull_mesh

    mesh, grid = visual_hull_mesh(capture, voxel_size=voxel_size, use_head=use_head, grow=grow, blur=blur,
                                  smooth=smooth, mesh_step=mesh_step, backend=backend, log=ctx.log,
                                  check_memory=lambda n, what: ctx.check_memory(n, what=what, input="voxel_size"))
    ctx.log.info("visual hull: %d vertices, %d faces", len(mesh.vertices), len(mesh.faces))
    return mesh
