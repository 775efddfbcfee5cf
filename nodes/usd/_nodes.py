"""The ``usd.*`` nodes: thin wrappers over the plain functions of this family."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np

from hairgraph import Context, File, Files, NodeError, Range, node

from ..types import Follicles, Mesh, Strands
from ._exchange import hair_data_bytes, ply_polylines_bytes, read_hair_data
from ._export import UNITS_METERS, groom_layers
from ._read import read_mesh, read_strands
from ._validate import report_json, report_text, validate_path

__all__ = ["export_groom", "read_strands_node", "read_mesh_node", "read_hair_data_node",
           "write_hair_data_node", "write_ply_polylines_node", "validate"]

_USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def _groom_files(params: dict, inputs: dict) -> list[str]:
    """The files ``export_groom`` writes, from its parameters and connected inputs (for
    validation to find output collisions before the run)."""
    names = [f"{params['name']}.usda", "layers/strands.usdc"]
    names += [f"layers/{part}.usdc" for part in ("head", "follicles", "guides") if part in inputs]
    if params.get("looks", True):
        names.append("layers/looks.usdc")
    folder = params["folder"].strip("/")
    return [f"{folder}/{n}" for n in names] if folder else names


@node("usd.export_groom", version=5, files=_groom_files, threadsafe=False)  # USD stage writing
def export_groom(strands: Strands, head: Mesh | None = None, follicles: Follicles | None = None,
                 guides: Strands | None = None, guide_ids: np.ndarray | None = None,
                 guide_weights: np.ndarray | None = None, *, name: str = "groom", folder: str = "",
                 units: Literal["m", "cm", "mm"] = "m",
                 curve_type: Literal["linear", "cubic"] = "linear",
                 basis: Literal["catmullRom", "bspline"] = "catmullRom",
                 wrap: Literal["auto", "nonperiodic", "pinned"] = "auto",
                 resample_to: Annotated[int, Range(0, None)] = 0,
                 root_width: Annotated[float, Range(0, None, exclusive_min=True)] = 0.08,
                 tip_width: Annotated[float, Range(0, None, exclusive_min=True)] = 0.02,
                 follicle_width: Annotated[float, Range(0, None, exclusive_min=True)] = 0.2,
                 looks: bool = True, bind: bool = True, ctx: Context) -> Files:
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
    guide_ids : ndarray
        Optional (S, k) int: per strand the indices of the guides it was made from (curves of
        ``guides``, -1 for none; ``strands.interpolate``'s ``guide_ids``), written on
        ``/Groom/Strands`` as ``primvars:guideIds`` (uniform, elementSize k).
    guide_weights : ndarray
        Optional (S, k) float: their weights (``strands.interpolate``'s ``guide_weights``),
        ``primvars:guideWeights`` (uniform, elementSize k). Needs ``guide_ids``.
    name : str
        Root layer name: ``<name>.usda``.
    folder : str
        A relative folder for all of it (``<folder>/<name>.usda``, ``<folder>/layers/``;
        the root layer's sublayer paths are relative, so it stays self-contained): two
        exports in one graph write beside each other. "" (the default): at the top.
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
    looks : bool
        Also write ``layers/looks.usdc``: UsdPreviewSurface materials for the hair (diffuse
        from ``displayColor`` through a primvar reader, a brown fallback) and the head, bound
        with UsdShade.MaterialBindingAPI.
    bind : bool
        With a head: UVs on it (``primvars:st``, faceVarying: an equal-area azimuthal
        projection from the head centre) and each strand's root bound to its closest point
        (``primvars:skinprim``, ``skinprimuv``, ``surface_uv_coordinate``, uniform; the
        ``hairgraph:surface`` relationship to ``/Groom/Head``).

    Returns
    -------
    Files
        ``<name>.usda`` and ``layers/*.usdc`` (contracts.md, "Strands, follicles and head in USD"),
        below ``folder`` if given.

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
    if not name or "/" in name or "\\" in name or name in (".", "..") or "\0" in name:
        raise NodeError(f"name {name!r} must be a plain file name (no '/', '\\', '..' or NUL): the root layer "
                        f"is <name>.usda", input="name")
    if len(strands) and int(strands.counts.min()) < 2:
        raise NodeError("every strand needs at least 2 points", input="strands")
    if guide_weights is not None and guide_ids is None:
        raise NodeError("guide_weights needs guide_ids", input="guide_weights")
    for port, arr in (("guide_ids", guide_ids), ("guide_weights", guide_weights)):
        if arr is not None and (arr.ndim != 2 or len(arr) != len(strands)):
            raise NodeError(f"{port} has shape {arr.shape}: expected ({len(strands)}, k), a row per strand",
                            input=port)
    if guide_ids is not None and guide_weights is not None and guide_weights.shape != guide_ids.shape:
        raise NodeError(f"guide_weights has shape {guide_weights.shape}, guide_ids {guide_ids.shape}",
                        input="guide_weights")
    if guide_ids is not None and len(guide_ids) and guides is not None and int(guide_ids.max()) >= len(guides):
        raise NodeError(f"guide_ids names guide {int(guide_ids.max())} of {len(guides)}", input="guide_ids")
    ctx.log.info("writing %d strands, %d points", len(strands), len(strands.points))
    layers = groom_layers(strands, head=head, follicles=follicles, guides=guides, name=name,
                          meters_per_unit=UNITS_METERS[units], curve_type=curve_type, basis=basis,
                          wrap=wrap, resample_to=resample_to or None, root_width=root_width,
                          tip_width=tip_width, follicle_width=follicle_width, looks=looks,
                          bind=bind, guide_ids=guide_ids, guide_weights=guide_weights)
    try:
        return Files.from_mapping(layers).under(folder.strip("/"))
    except Exception as exc:  # HairgraphError from the path check: absolute, '..'
        raise NodeError(str(exc), input="folder") from None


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


@node("usd.read_hair_data", version=1)
def read_hair_data_node(*, path: File, units: Literal["m", "cm", "mm"] = "m",
                        min_points: Annotated[int, Range(1, None)] = 2) -> Strands:
    """Read a USC-HairSalon ``.data`` file as strands (mm).

    Parameters
    ----------
    path : File
        The ``.data`` file (little-endian int32 strand count, then per strand an int32
        vertex count and float32 xyz).
    units : str
        The file's length unit: the format declares none; the USC-HairSalon database is in
        metres (its head model stands about 1.7 units tall), hence the default.
    min_points : int
        Strands with fewer points are dropped (the database marks bald follicles with
        one-point strands).

    Returns
    -------
    Strands
        Follicle ids are the strands' indices in the file.

    Examples
    --------
    >>> truth = read_hair_data_node(path="strands00001.data")  # doctest: +SKIP
    """
    return read_hair_data(path, units=units, min_points=min_points)


@node("usd.write_hair_data", version=1)
def write_hair_data_node(strands: Strands, *, name: str = "strands.data",
                         units: Literal["m", "cm", "mm"] = "m") -> Files:
    """Write strands as a USC-HairSalon ``.data`` file.

    Parameters
    ----------
    strands : Strands
        The hair (mm).
    name : str
        Output file name.
    units : str
        Length unit to write in (metres, as the database is).

    Returns
    -------
    Files
        The one ``.data`` file.

    Examples
    --------
    >>> files = write_hair_data_node(strands)  # doctest: +SKIP
    """
    return Files.from_mapping({name: hair_data_bytes(strands, units=units)})


@node("usd.write_ply_polylines", version=1)
def write_ply_polylines_node(strands: Strands, *, name: str = "strands.ply",
                             units: Literal["m", "cm", "mm"] = "mm") -> Files:
    """Write strands as PLY polylines (binary: vertex x, y, z and edge vertex1, vertex2).

    Parameters
    ----------
    strands : Strands
        The hair (mm).
    name : str
        Output file name.
    units : str
        Length unit to write in.

    Returns
    -------
    Files
        The one ``.ply`` file.

    Examples
    --------
    >>> files = write_ply_polylines_node(strands)  # doctest: +SKIP
    """
    return Files.from_mapping({name: ply_polylines_bytes(strands, units=units)})


def _root_of(names: tuple[str, ...], root: str) -> str:
    if root:
        if root not in names:
            raise NodeError(f"root {root!r} is not among the files {list(names)}", input="root")
        return root
    top = [n for n in names if "/" not in n and n.endswith(_USD_SUFFIXES)]
    if len(top) != 1:
        raise NodeError(f"cannot tell the root layer among {list(names)}: name it with root", input="root")
    return top[0]


@node("usd.validate", version=3)
def validate(layers: Files | None = None, *, path: File | None = None, root: str = "",
             fail_on: Literal["error", "warning", "never"] = "error",
             report_name: str = "validation", ctx: Context) -> Files:
    """Validate USD layers: every OpenUSD validator plus hairgraph's BasisCurves checks.

    Parameters
    ----------
    layers : Files
        USD files (e.g. the output of ``usd.export_groom``); the root stage is validated
        and every USD file is also opened and validated alone.
    path : File
        A USD file on disk to validate instead of ``layers``.
    root : str
        The root layer among ``layers`` ("" = the only USD file at the top level).
    fail_on : str
        Fail the node on errors (default), on warnings too, or never.
    report_name : str
        Base name of the report files (``<report_name>.json`` and ``.txt``).

    Returns
    -------
    Files
        The report as JSON (``hairgraph.usd-validation/1``) and as text.

    Raises
    ------
    NodeError
        When the report has errors (or warnings, with ``fail_on="warning"``); the message
        lists them.

    Notes
    -----
    OpenUSD's validators (``pxr.UsdValidation``: stage metadata, composition, attribute
    types, encapsulation, ...) do not look inside curve data; hairgraph adds: vertex counts
    adding up to the points, minimum vertex counts per basis and wrap, primvar and width
    lengths per interpolation (meshes' too), finite values, extents containing the points and
    equal to what ``UsdGeom.Boundable.ComputeExtentFromPlugins`` computes (a warning,
    ``extent-exact``), root bindings to the scalp complete and in range (``surface-binding``).

    Examples
    --------
    >>> report = validate(export_groom(strands))  # doctest: +SKIP
    """
    import pathlib

    from .._scratch import scratch_dir

    if (layers is None) == (path is None):
        raise NodeError("give exactly one of the layers input and the path parameter", input="layers")
    with scratch_dir("usd-validate") as tmp:
        if layers is not None:
            base = pathlib.Path(tmp)
            for n, blob in layers.items():
                (base / n).parent.mkdir(parents=True, exist_ok=True)
                (base / n).write_bytes(blob)
            target = base / _root_of(layers.names, root)
            others = [base / n for n in layers.names if n.endswith(_USD_SUFFIXES)]
        else:
            target, others = pathlib.Path(path), []
            if not target.is_file():
                raise NodeError(f"{target}: no such file", input="path")
        report = validate_path(target, each_layer=others)
    text = report_text(report)
    ctx.log.info(text.splitlines()[0])
    c = report["counts"]
    if (fail_on == "error" and c["error"]) or (fail_on == "warning" and (c["error"] or c["warning"])):
        shown = text.splitlines()
        more = f"\n  ... and {len(shown) - 21} more" if len(shown) > 21 else ""
        raise NodeError("\n".join(shown[:21]) + more, input="layers" if layers is not None else "path")
    return Files.from_mapping({f"{report_name}.json": report_json(report).encode(),
                               f"{report_name}.txt": text.encode()})
