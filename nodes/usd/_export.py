"""The groom as USD layers (contracts.md, "Strands, follicles and head in USD").

A root layer ``<name>.usda`` (ASCII) defines ``/Groom`` (an Xform, ``kind = component``, the
default prim) and sublayers one crate file per kind of data, so a pipeline can swap or
reference each part on its own::

    <name>.usda             root, sublayers below
    layers/head.usdc        /Groom/Head        UsdGeomMesh
    layers/follicles.usdc   /Groom/Follicles   UsdGeomPoints
    layers/strands.usdc     /Groom/Strands     UsdGeomBasisCurves
    layers/guides.usdc      /Groom/Guides      UsdGeomBasisCurves, purpose = guide
    layers/looks.usdc       /Groom/Looks       UsdPreviewSurface materials, bound to the above

Every layer authors upAxis Y, metersPerUnit and defaultPrim, so each opens alone. Arrays go
from numpy to Vt in one call each (``Vt.*Array.FromNumpy``): no per-curve Python objects.
Extents are UsdGeom's own (``ComputeExtentFromPlugins``). With a head, the head gets UVs
(``primvars:st``) and every curve's root its binding to the scalp (:mod:`._surface`).
"""

from __future__ import annotations

import pathlib

import numpy as np

from ..types import Follicles, Mesh, Strands
from ._curves import arc_lengths
from ._looks import define_looks
from ._surface import ScalpBinding, bind_roots, scalp_uvs

__all__ = ["groom_layers", "CURVE_TYPES", "CURVE_BASES", "CURVE_WRAPS", "UNITS_METERS"]

CURVE_TYPES = ("linear", "cubic")
CURVE_BASES = ("catmullRom", "bspline")
CURVE_WRAPS = ("auto", "nonperiodic", "pinned")
UNITS_METERS = {"m": 1.0, "cm": 0.01, "mm": 0.001}

_MM = 0.001  # metres per millimetre: hairgraph's internal unit
HEAD_PATH = "/Groom/Head"
SURFACE_REL = "hairgraph:surface"  # curves -> the mesh their roots are bound to


def _vec3f(a: np.ndarray):
    from pxr import Vt
    return Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(a, np.float32).reshape(-1, 3))


def _floats(a: np.ndarray):
    from pxr import Vt
    return Vt.FloatArray.FromNumpy(np.ascontiguousarray(a, np.float32).ravel())


def _ints(a: np.ndarray):
    from pxr import Vt
    return Vt.IntArray.FromNumpy(np.ascontiguousarray(a, np.int32).ravel())


def _author_extent(boundable) -> None:
    """Author ``extent`` exactly as UsdGeom computes it (``UsdGeomBoundable::
    ComputeExtentFromPlugins``: float32 min/max of the points, grown by half the widest width
    for curves, by each point's half width for points), bit for bit: a stricter validator
    compares the two. Call after the points (and widths) are authored."""
    from pxr import Usd, UsdGeom
    extent = UsdGeom.Boundable.ComputeExtentFromPlugins(boundable, Usd.TimeCode.Default())
    if extent is None:  # no plugin for the type: nothing to author
        return
    boundable.CreateExtentAttr(extent)


def _new_stage(path: pathlib.Path, meters_per_unit: float):
    from pxr import Kind, Usd, UsdGeom
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    groom = UsdGeom.Xform.Define(stage, "/Groom")
    Usd.ModelAPI(groom.GetPrim()).SetKind(Kind.Tokens.component)
    stage.SetDefaultPrim(groom.GetPrim())
    return stage


def _taper(points: np.ndarray, counts: np.ndarray, root_width: float, tip_width: float) -> np.ndarray:
    """Widths (P,) mm thinning linearly in arc length from the root width to the tip width."""
    s, lengths = arc_lengths(points, counts)
    inv = np.divide(1.0, lengths, out=np.zeros_like(lengths), where=lengths > 0)
    t = (s * np.repeat(inv, counts)).astype(np.float32)
    return np.float32(root_width) + np.float32(tip_width - root_width) * t


def _curve_geometry(strands: Strands, resample_to: int | None, root_width: float, tip_width: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Points (mm), counts, per-point widths (mm) and per-point colours (or None) of the
    curves to write."""
    points = np.asarray(strands.points)
    counts = np.asarray(strands.counts, np.int64)
    widths = None if strands.widths is None else np.asarray(strands.widths, np.float64)
    colours = None if strands.point_colors is None else np.asarray(strands.point_colors, np.float64)
    if resample_to is not None:
        from ..strands import resample_polylines
        src = np.asarray(points, np.float64)
        points, new_counts, widths = resample_polylines(src, counts, count=int(resample_to), values=widths)
        if colours is not None:
            colours = np.stack([resample_polylines(src, counts, count=int(resample_to), values=colours[:, c])[2]
                                for c in range(3)], axis=1)
        counts = new_counts
    if widths is None:
        widths = _taper(points, counts, root_width, tip_width)
    return points, counts, widths, colours


def _define_binding(curves, binding: ScalpBinding) -> None:
    """The roots' attachment to the head (contracts.md): uniform primvars a DCC reads as
    per-curve attributes, and the relationship to the surface."""
    from pxr import Sdf, UsdGeom, Vt
    primvars = UsdGeom.PrimvarsAPI(curves.GetPrim())
    uv = np.ascontiguousarray(binding.uv, np.float32).reshape(-1, 2)
    bary = np.ascontiguousarray(binding.bary, np.float32).reshape(-1, 2)
    primvars.CreatePrimvar("surface_uv_coordinate", Sdf.ValueTypeNames.Float2Array, UsdGeom.Tokens.uniform).Set(
        Vt.Vec2fArray.FromNumpy(uv))
    primvars.CreatePrimvar("skinprim", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform).Set(
        _ints(binding.face))
    primvars.CreatePrimvar("skinprimuv", Sdf.ValueTypeNames.Float2Array, UsdGeom.Tokens.uniform).Set(
        Vt.Vec2fArray.FromNumpy(bary))
    curves.GetPrim().CreateRelationship(SURFACE_REL, custom=True).SetTargets([Sdf.Path(binding.skin)])


def _define_guide_blend(curves, ids: np.ndarray, weights: np.ndarray | None) -> None:
    """Per curve the guides it was blended from (contracts.md): ``primvars:guideIds`` (int,
    indices of ``/Groom/Guides``' curves, -1 for none) and ``primvars:guideWeights`` (float),
    uniform with elementSize k."""
    from pxr import Sdf, UsdGeom
    primvars = UsdGeom.PrimvarsAPI(curves.GetPrim())
    k = int(ids.shape[1])
    pv = primvars.CreatePrimvar("guideIds", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform, k)
    pv.Set(_ints(ids))
    if weights is not None:
        pv = primvars.CreatePrimvar("guideWeights", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.uniform, k)
        pv.Set(_floats(weights))


def _define_curves(stage, path: str, strands: Strands, *, scale: float, curve_type: str, basis: str,
                   wrap: str, resample_to: int | None, root_width: float, tip_width: float,
                   purpose: str | None = None, binding: ScalpBinding | None = None,
                   blend: tuple[np.ndarray, np.ndarray | None] | None = None):
    from pxr import Sdf, UsdGeom
    points, counts, widths, colours = _curve_geometry(strands, resample_to, root_width, tip_width)
    p32 = (points * scale).astype(np.float32) if scale != 1.0 else np.asarray(points, np.float32)
    widths = np.asarray(widths * scale, np.float32)
    curves = UsdGeom.BasisCurves.Define(stage, path)
    curves.CreateTypeAttr(curve_type)
    if curve_type == "cubic":
        curves.CreateBasisAttr(basis)
    curves.CreateWrapAttr(wrap)
    curves.CreateCurveVertexCountsAttr(_ints(counts))
    curves.CreatePointsAttr(_vec3f(p32))
    curves.CreateWidthsAttr(_floats(widths))
    curves.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
    _author_extent(curves)
    if purpose is not None:
        curves.CreatePurposeAttr(purpose)
    primvars = UsdGeom.PrimvarsAPI(curves.GetPrim())
    primvars.CreatePrimvar("follicleId", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform).Set(
        _ints(strands.follicle_ids))
    primvars.CreatePrimvar("layer", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform).Set(
        _ints(strands.layers))
    if colours is not None:  # root to tip: one colour per point
        curves.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex).Set(_vec3f(colours.astype(np.float32)))
    elif strands.colors is not None:
        curves.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform).Set(_vec3f(strands.colors))
    if binding is not None:
        _define_binding(curves, binding)
    if blend is not None:
        _define_guide_blend(curves, *blend)
    return curves


def _define_follicles(stage, follicles: Follicles, *, scale: float, width: float):
    from pxr import Sdf, UsdGeom, Vt
    pts = UsdGeom.Points.Define(stage, "/Groom/Follicles")
    p32 = (np.asarray(follicles.positions, np.float64) * scale).astype(np.float32)
    pts.CreatePointsAttr(_vec3f(p32))
    n = len(p32)
    pts.CreateWidthsAttr(_floats(np.full(n, width * scale)))
    pts.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
    pts.CreateNormalsAttr(_vec3f(follicles.normals))
    pts.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    pts.CreateIdsAttr(Vt.Int64Array.FromNumpy(np.ascontiguousarray(follicles.ids, np.int64)))
    _author_extent(pts)
    UsdGeom.PrimvarsAPI(pts.GetPrim()).CreatePrimvar(
        "layer", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex).Set(_ints(follicles.layers))
    return pts


def _define_head(stage, head: Mesh, *, scale: float, uvs: tuple[np.ndarray, np.ndarray] | None = None):
    from pxr import Sdf, UsdGeom, Vt
    mesh = UsdGeom.Mesh.Define(stage, HEAD_PATH)
    p32 = (np.asarray(head.vertices, np.float64) * scale).astype(np.float32)
    faces = np.asarray(head.faces, np.int32)
    mesh.CreatePointsAttr(_vec3f(p32))
    mesh.CreateFaceVertexCountsAttr(_ints(np.full(len(faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(_ints(faces))
    mesh.CreateNormalsAttr(_vec3f(head.normals))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if uvs is not None:
        values, indices = uvs
        st = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(values, np.float32)))
        st.SetIndices(_ints(indices))
    _author_extent(mesh)
    return mesh


def groom_layers(strands: Strands, *, head: Mesh | None = None, follicles: Follicles | None = None,
                 guides: Strands | None = None, name: str = "groom", meters_per_unit: float = 1.0,
                 curve_type: str = "linear", basis: str = "catmullRom", wrap: str = "auto",
                 resample_to: int | None = None, root_width: float = 0.08, tip_width: float = 0.02,
                 follicle_width: float = 0.2, looks: bool = True, bind: bool = True,
                 guide_ids: np.ndarray | None = None, guide_weights: np.ndarray | None = None) -> dict[str, bytes]:
    """The groom as USD layers: relative path -> file bytes (contracts.md layout).

    Parameters
    ----------
    strands : Strands
        The hair, mm, root first.
    head : Mesh, optional
        Written to ``layers/head.usdc`` as ``/Groom/Head``.
    follicles : Follicles, optional
        Written to ``layers/follicles.usdc`` as ``/Groom/Follicles`` (UsdGeomPoints).
    guides : Strands, optional
        Guide curves, ``layers/guides.usdc``, ``/Groom/Guides`` with ``purpose = guide``.
    name : str
        Root layer file name without extension (``<name>.usda``).
    meters_per_unit : float
        The layers' linear unit (1.0 metres, as Houdini expects; 0.01 cm; 0.001 mm); the
        geometry is scaled from mm to match.
    curve_type : {"linear", "cubic"}
        BasisCurves ``type``.
    basis : {"catmullRom", "bspline"}
        BasisCurves ``basis`` of cubic curves.
    wrap : {"auto", "nonperiodic", "pinned"}
        BasisCurves ``wrap``; ``auto`` is ``nonperiodic`` for linear curves and ``pinned`` for
        cubic ones (so each curve starts at its root and ends at its tip).
    resample_to : int, optional
        Resample every strand to this many points (control points of cubic curves), evenly
        spaced in arc length; None writes the points as they are.
    root_width, tip_width : float
        Strand widths (mm) at root and tip, interpolated linearly in arc length; used when the
        strands carry no widths of their own.
    follicle_width : float
        Width (mm) of the follicle points.
    looks : bool
        Write ``layers/looks.usdc``: UsdPreviewSurface materials for the hair (diffuse from
        ``displayColor``) and the head, bound to the curves and the head mesh.
    bind : bool
        With a head: give it UVs (``primvars:st``, :func:`~._surface.scalp_uvs`) and bind
        every strand's and guide's root to its closest point on it (``primvars:skinprim``,
        ``skinprimuv``, ``surface_uv_coordinate`` and the ``hairgraph:surface``
        relationship).
    guide_ids, guide_weights : (S, k) arrays, optional
        Per strand the guides it was blended from (indices of ``guides``' curves, -1 for
        none) and their weights (``strands.interpolate``): ``primvars:guideIds`` and
        ``primvars:guideWeights`` on ``/Groom/Strands``, uniform, elementSize k.

    Returns
    -------
    dict of str to bytes
        ``{"groom.usda": ..., "layers/strands.usdc": ..., ...}``, the same bytes for the same
        inputs on every run.

    Examples
    --------
    >>> import numpy as np
    >>> from hairgraph.nodes.types import Strands
    >>> s = Strands(np.array([[0, 0, 0], [0, -1, 0], [0, -2, 0]], np.float32), np.array([3], np.int32),
    ...             np.array([7], np.int32), np.array([1], np.int32))
    >>> sorted(groom_layers(s))
    ['groom.usda', 'layers/looks.usdc', 'layers/strands.usdc']
    """
    if curve_type not in CURVE_TYPES:
        raise ValueError(f"curve_type must be one of {CURVE_TYPES}, not {curve_type!r}")
    if basis not in CURVE_BASES:
        raise ValueError(f"basis must be one of {CURVE_BASES}, not {basis!r}")
    if wrap not in CURVE_WRAPS:
        raise ValueError(f"wrap must be one of {CURVE_WRAPS}, not {wrap!r}")
    if not (meters_per_unit > 0 and np.isfinite(meters_per_unit)):
        raise ValueError(f"meters_per_unit must be positive, not {meters_per_unit!r}")
    if resample_to is not None and resample_to < 2:
        raise ValueError(f"resample_to must be at least 2, not {resample_to}")
    if not name or "/" in name or "\\" in name:
        raise ValueError(f"name {name!r} must be a plain file name")
    if len(strands) and int(np.min(strands.counts)) < 2:
        raise ValueError("every strand needs at least 2 points")
    blend = None
    if guide_ids is not None:
        guide_ids = np.asarray(guide_ids)
        if guide_ids.ndim != 2 or len(guide_ids) != len(strands) or (
                guide_weights is not None and np.shape(guide_weights) != guide_ids.shape):
            raise ValueError(f"guide_ids {guide_ids.shape} / guide_weights {np.shape(guide_weights)} must be "
                             f"({len(strands)}, k), a row per strand")
        blend = (guide_ids, None if guide_weights is None else np.asarray(guide_weights))
    elif guide_weights is not None:
        raise ValueError("guide_weights needs guide_ids")
    if wrap == "auto":
        wrap = "pinned" if curve_type == "cubic" else "nonperiodic"
    scale = _MM / meters_per_unit
    curve_args = dict(scale=scale, curve_type=curve_type, basis=basis, wrap=wrap,
                      resample_to=resample_to, root_width=root_width, tip_width=tip_width)
    uvs = bindings = None
    if head is not None and bind and len(head.faces):
        values, indices, _ = scalp_uvs(head)
        uvs = (values, indices)
        bindings = {}
        for key, part in (("strands", strands), ("guides", guides)):
            if part is not None:
                roots = np.asarray(part.points, np.float64)[part.offsets[:-1]]
                bindings[key] = bind_roots(head, roots, values, indices, skin=HEAD_PATH)

    from .._scratch import scratch_dir

    with scratch_dir("usd-export") as root:
        (root / "layers").mkdir()
        written: list[str] = []

        def sublayer(rel: str, define) -> None:
            stage = _new_stage(root / rel, meters_per_unit)
            define(stage)
            stage.GetRootLayer().Save()
            written.append(rel)

        sublayer("layers/strands.usdc", lambda st: _define_curves(
            st, "/Groom/Strands", strands, binding=(bindings or {}).get("strands"), blend=blend, **curve_args))
        if guides is not None:
            sublayer("layers/guides.usdc", lambda st: _define_curves(
                st, "/Groom/Guides", guides, purpose="guide", binding=(bindings or {}).get("guides"), **curve_args))
        if follicles is not None:
            sublayer("layers/follicles.usdc",
                     lambda st: _define_follicles(st, follicles, scale=scale, width=follicle_width))
        if head is not None:
            sublayer("layers/head.usdc", lambda st: _define_head(st, head, scale=scale, uvs=uvs))
        if looks:
            hair_paths = ["/Groom/Strands"] + (["/Groom/Guides"] if guides is not None else [])
            sublayer("layers/looks.usdc", lambda st: define_looks(
                st, hair_paths=hair_paths, head_path="/Groom/Head" if head is not None else None))
            written.insert(0, written.pop())  # the look is the strongest opinion

        root_name = f"{name}.usda"
        stage = _new_stage(root / root_name, meters_per_unit)
        layer = stage.GetRootLayer()
        layer.subLayerPaths = [f"./{rel}" for rel in written]
        layer.documentation = "hairgraph groom (contracts.md: Strands, follicles and head in USD)"
        layer.Save()
        del stage, layer
        return {rel: (root / rel).read_bytes() for rel in [root_name, *written]}
