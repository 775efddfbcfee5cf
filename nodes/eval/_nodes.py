"""The ``eval.strands`` node."""

from __future__ import annotations

from typing import Annotated, Literal, NamedTuple

from hairgraph import Context, Files, NodeError, Range, node

from ..types import Capture, Mesh, Strands, VoxelGrid
from ._metrics import strand_metrics
from ._report import report_files

__all__ = ["EvalOutputs", "strands"]


class EvalOutputs(NamedTuple):
    metrics: dict
    report: Files


@node("eval.strands", version=2)
def strands(pred: Strands, truth: Strands, head: Mesh | None = None, shell: Mesh | None = None,
            grid: VoxelGrid | None = None, capture: Capture | None = None, *,
            segment_length: Annotated[float, Range(0, None, exclusive_min=True)] = 1.0,
            voxel_size: Annotated[float, Range(0, None, exclusive_min=True)] = 2.0,
            surface_depth: Annotated[float, Range(0, None, exclusive_min=True)] = 5.0,
            renders: bool = True,
            render_width: Annotated[int, Range(32, 4096)] = 384,
            backend: Literal["auto", "numpy", "opencl"] = "auto",
            ctx: Context) -> EvalOutputs:
    """Strand accuracy of a prediction against ground truth, with a report.

    Parameters
    ----------
    pred : Strands
        The reconstructed strands (mm).
    truth : Strands
        The ground-truth strands (mm).
    head : Mesh
        Optional: counts predicted points inside the head; shapes the hair region.
    shell : Mesh
        Optional: counts predicted points outside the shell; the hair region is inside it.
    grid : VoxelGrid
        Optional hair region (its hair voxels), e.g. from ``voxels.hair_region``.
    capture : Capture
        Optional: the report renders prediction and truth from its cameras (and its head).
    segment_length : float
        Both sets are resampled to this segment length (mm).
    voxel_size : float
        Voxel edge (mm) of the hair-region grid (depth, coverage; density per voxel and on
        3 x 3 x 3 blocks).
    surface_depth : float
        Depth (mm) of the visible surface layer for the orientation error.
    renders : bool
        Render prediction and truth side by side in the report.
    render_width : int
        Width (pixels) of each render.
    backend : str
        Point matching: SciPy KD-tree (numpy) or a grid scan in OpenCL; the same answers.

    Returns
    -------
    EvalOutputs
        ``metrics``: the JSON-ready numbers (contracts.md "Strand accuracy metrics", format
        ``hairgraph.eval/2``); ``report``: ``index.html``, ``metrics.json`` and PNG figures.

    Notes
    -----
    Precision / recall at (2 mm, 20°), (3 mm, 30°), (4 mm, 40°), (4 mm, 90°), signed and
    unsigned, and strand consistency (contracts.md); the interior density uniformity the
    paper claims (§6.3, figure 11) as a coefficient of variation (std / mean) of points per
    voxel, per voxel (2 mm) and per 3^3 block (6 mm), prediction and truth.

    Examples
    --------
    >>> out = strands(pred, truth)  # doctest: +SKIP
    >>> out.metrics["thresholds"][1]["unsigned"]["f1"]  # doctest: +SKIP
    """
    if len(truth) == 0:
        raise NodeError("the ground truth has no strands", input="truth")
    ctx.progress(0, 2, "matching strands")
    details: dict = {}
    metrics = strand_metrics(pred, truth, segment_length=segment_length, backend=backend, head=head,
                             shell=shell, grid=grid, voxel_size=voxel_size, surface_depth=surface_depth,
                             details=details)
    ctx.progress(1, 2, "drawing the report")
    files = report_files(metrics, details, pred, truth, head=head, capture=capture, renders=renders,
                         render_width=render_width)
    ctx.progress(2, 2, "done")
    return EvalOutputs(metrics, Files.from_mapping(files))
