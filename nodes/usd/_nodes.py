"""The ``usd.*`` nodes: thin wrappers over the plain functions of this family."""

from __future__ import annotations

from typing import Annotated, Literal

from hairgraph import Context, File, Files, NodeError, Range, node

from ..types import Follicles, Mesh, Strands
from ._export import UNITS_METERS, groom_layers
from ._read import read_mesh, read_strands

__all__ = ["export_groom", "read_strands_node", "read_mesh_node"]


@node("usd.export_groom", version=1)
def export_groom(strands: Strands, head: Mesh | None = None, follicles: Follicles | None = None,
                 guides: Strands | None = None, *, name: str = "groom",
                 units: Literal["m", "cm", "mm"] = "m",
                 curve_type: Literal["linear", "cubic"] = "linear",
                 basis: Literal["catmullRom", "bspline"] = "catmullRom",
                 wrap: Literal["auto", "nonperiodic", "pinned"] = "auto",
                 resample_to: Annotated[int, Range(0, None)] = 0,
                 root_width: Annotated[float, Range(0, None, exclusive_min=True)] = 0.08,
                 tip_width: Annotated[float, Range(0, None, exclusive_min=True)] = 0.02,
                 follicle_width: Annotated[float, Range(0, None, exclusive_min=True)] = 0.2,
                 ctx: Context) -> Files:
    """Write the groom as USD: an ASCII root layer and one crate sublayer per part.

    Parameters
    ----------
    strands : Strands
        The hair (mm), root first, in follicle order.
    head : Mesh
        Optional head mesh, ``layers/head.usdc`` at ``/Groom/Head``.
    follicles : Follicles
        Optional roots, ``layers/follicles.usdc`` at ``/Groom/Follicles`` (UsdGeomPoints).
    guides : Strands
        Optional guide curves, ``layers/guides.usdc`` at ``/Groom/Guides`` (purpose guide).
    name : str
        Root layer name: ``<name>.usda``.
    units : str
        Linear unit of the layers (metersPerUnit 1, 0.01 or 0.001); metres by default, as
        Houdini expects.
    curve_type : str
        BasisCurves type.
    basis : str
        Basis of cubic curves.
    wrap : str
        BasisCurves wrap; auto: nonperiodic for linear, pinned for cubic curves.
    resample_to : int
        Resample every strand to this many points (cubic control points); 0 keeps them.
    root_width : float
        Strand width at the root (mm), when the strands carry no widths.
    tip_width : float
        Strand width at the tip (mm).
    follicle_width : float
        Width of the follicle points (mm).

    Returns
    -------
    Files
        ``<name>.usda`` and ``layers/*.usdc`` (contracts.md, "Strands, follicles and head in USD").

    Notes
    -----
    Not a step of the paper: the hand-off to DCC pipelines. The bytes are the same for the
    same inputs on every run (no timestamps, no random ids).

    Examples
    --------
    >>> files = export_groom(strands, head, units="cm")  # doctest: +SKIP
    """
    if resample_to == 1:
        raise NodeError("resample_to must be 0 (keep the points) or at least 2", input="resample_to")
    if len(strands) and int(strands.counts.min()) < 2:
        raise NodeError("every strand needs at least 2 points", input="strands")
    ctx.log.info("writing %d strands, %d points", len(strands), len(strands.points))
    layers = groom_layers(strands, head=head, follicles=follicles, guides=guides, name=name,
                          meters_per_unit=UNITS_METERS[units], curve_type=curve_type, basis=basis,
                          wrap=wrap, resample_to=resample_to or None, root_width=root_width,
                          tip_width=tip_width, follicle_width=follicle_width)
    return Files.from_mapping(layers)


@node("usd.read_strands", version=1)
def read_strands_node(*, path: File, include_guides: bool = False, prim_path: str = "") -> Strands:
    """Read every BasisCurves prim of a USD file as strands (mm, Y up).

    Parameters
    ----------
    path : File
        Any USD file, ours or a DCC's.
    include_guides : bool
        Also read curves with purpose guide (skipped by default: guides are not hair).
    prim_path : str
        Read only curves at or below this prim ("" = the whole stage).

    Returns
    -------
    Strands
        World transforms applied, converted from the file's metersPerUnit and upAxis.

    Notes
    -----
    Lets a graph start from a groom made elsewhere, and evaluation read ground truth.

    Examples
    --------
    >>> strands = read_strands_node(path="groom.usda")  # doctest: +SKIP
    """
    purposes = ("default", "render", "guide") if include_guides else ("default", "render")
    return read_strands(path, purposes=purposes, prim_path=prim_path or None)


@node("usd.read_mesh", version=1)
def read_mesh_node(*, path: File, prim_path: str = "") -> Mesh:
    """Read one Mesh prim of a USD file as a triangle mesh (mm, Y up).

    Parameters
    ----------
    path : File
        Any USD file.
    prim_path : str
        The Mesh prim to read ("" = the first Mesh prim).

    Returns
    -------
    Mesh
        Fan-triangulated, world transform applied, converted from metersPerUnit and upAxis.

    Examples
    --------
    >>> head = read_mesh_node(path="groom.usda", prim_path="/Groom/Head")  # doctest: +SKIP
    """
    return read_mesh(path, prim_path=prim_path or None)
