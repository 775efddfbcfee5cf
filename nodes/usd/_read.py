"""Strands and meshes from any USD file, ours or a DCC's, into hairgraph's units and axes.

Points are taken at the earliest authored time (the default value when nothing is
animated), moved to world space by their prims' transforms, then converted from the
stage's ``metersPerUnit`` to mm and from a Z-up stage to Y-up by (x, y, z) -> (x, z, -y)
(contracts.md, "Units and axes").
"""

from __future__ import annotations

import os
import pathlib

import numpy as np

from hairgraph import NodeError

from ..types import Mesh, Strands

__all__ = ["read_strands", "read_mesh", "open_stage", "stage_to_mm"]

SURFACE_REL = "hairgraph:surface"  # as _export writes it


def open_stage(path: os.PathLike | str, *, input: str = "path"):
    """Open a USD stage, raising :class:`NodeError` naming the file when it cannot be read."""
    from pxr import Tf, Usd
    path = pathlib.Path(path)
    if not path.is_file():
        raise NodeError(f"{path}: no such file", input=input)
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        raise NodeError(f"{path}: not a readable USD stage ({' '.join(str(exc).split())})", input=input) from None
    if stage is None:
        raise NodeError(f"{path}: not a readable USD stage", input=input)
    return stage


def stage_to_mm(stage) -> np.ndarray:
    """The 4 x 4 row-vector matrix taking the stage's world coordinates to hairgraph's
    (mm, Y up): ``p_mm = [p, 1] @ M``."""
    from pxr import UsdGeom
    scale = UsdGeom.GetStageMetersPerUnit(stage) * 1000.0
    M = np.eye(4) * scale
    M[3, 3] = 1.0
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        # (x, y, z) -> (x, z, -y), as row vectors: columns are the images of x, y, z
        R = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], np.float64)
        M[:3, :3] = R * scale
    return M


def _world(stage, xforms, prim) -> np.ndarray:
    """Local-to-hairgraph row-vector matrix of a prim."""
    return np.array(xforms.GetLocalToWorldTransform(prim), np.float64) @ stage_to_mm(stage)


def _apply(M: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ M[:3, :3] + M[3, :3]


def _get(attr, time):
    return attr.Get(time) if attr and attr.HasValue() else None


def _flattened(primvars, name: str, time):
    """A primvar's flattened values and its interpolation, or None where it has none."""
    pv = primvars.GetPrimvar(name)
    if not pv or not pv.HasValue():
        return None
    value = pv.ComputeFlattened(time)
    return None if value is None else (np.asarray(value), pv.GetInterpolation())


def _uniform_primvar(primvars, name: str, n_curves: int, n_points: int, time):
    """A primvar as one value per curve (uniform, or constant broadcast), else None."""
    from pxr import UsdGeom
    got = _flattened(primvars, name, time)
    if got is None:
        return None
    a, interp = got
    if interp == UsdGeom.Tokens.uniform and len(a) == n_curves:
        return a
    if interp == UsdGeom.Tokens.constant and len(a) == 1:
        return np.repeat(a, n_curves, axis=0)
    return None


def _vertex_primvar(primvars, name: str, n_points: int, time):
    """A primvar as one value per point (vertex or varying with as many values), else None."""
    from pxr import UsdGeom
    got = _flattened(primvars, name, time)
    if got is None:
        return None
    a, interp = got
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and len(a) == n_points:
        return a
    return None


def read_strands(path: os.PathLike | str, *, purposes: tuple[str, ...] = ("default", "render"),
                 prim_path: str | None = None, with_binding: bool = False):
    """Every BasisCurves prim of a USD file as one :class:`Strands` (mm, Y up).

    Parameters
    ----------
    path : path
        Any USD file (``.usd``, ``.usda``, ``.usdc``, ``.usdz``), e.g. the root layer of
        :func:`groom_layers` or a groom from a DCC.
    purposes : tuple of str
        Curves whose computed purpose is not in this list are skipped: by default guide and
        proxy curves are not hair.
    prim_path : str, optional
        Read only the curves at or below this prim.

    Returns
    -------
    Strands
        Curves in traversal order, each curve's control points as a polyline (for cubic
        curves with pinned or Catmull-Rom bases the curve passes through them); widths
        (mm) when every prim has vertex or constant widths; ``follicle_ids`` and ``layers``
        from ``primvars:follicleId`` / ``primvars:layer`` when present (else -1 / 0);
        colours from a uniform or constant ``primvars:displayColor`` on every prim (per
        strand), or a vertex one (root-to-tip: ``point_colors``, and ``colors`` their mean
        per curve).
    ScalpBinding or None
        Only with ``with_binding``: the roots' attachment to the head when every prim has it
        (``primvars:skinprim``, ``skinprimuv`` and ``surface_uv_coordinate``, uniform, and the
        ``hairgraph:surface`` relationship to one Mesh): face, barycentrics, UV, the bound
        point on that mesh (mm, as :func:`read_mesh` reads it) and each root's distance to it.

    Raises
    ------
    NodeError
        When the file cannot be opened, holds no curves, or a prim's counts do not add up
        to its points.

    Examples
    --------
    >>> strands = read_strands("out/groom.usda")  # doctest: +SKIP
    """
    from pxr import Sdf, Usd, UsdGeom
    stage = open_stage(path)
    time = Usd.TimeCode.EarliestTime()
    xforms = UsdGeom.XformCache(time)
    root = stage.GetPseudoRoot()
    if prim_path:
        root = stage.GetPrimAtPath(Sdf.Path(prim_path))
        if not root:
            raise NodeError(f"{path}: no prim {prim_path!r}", input="prim_path")
    parts = []
    for prim in Usd.PrimRange(root):
        if not prim.IsA(UsdGeom.BasisCurves):
            continue
        curves = UsdGeom.BasisCurves(prim)
        if curves.ComputePurpose() not in purposes:
            continue
        counts = _get(curves.GetCurveVertexCountsAttr(), time)
        points = _get(curves.GetPointsAttr(), time)
        if counts is None or points is None:
            continue
        counts = np.asarray(counts, np.int64)
        points = np.asarray(points, np.float64).reshape(-1, 3)
        if counts.sum() != len(points) or np.any(counts < 0):
            raise NodeError(f"{path}: {prim.GetPath()}: curveVertexCounts add up to {int(counts.sum())}, "
                            f"but there are {len(points)} points", input="path")
        M = _world(stage, xforms, prim)
        scale = abs(np.linalg.det(M[:3, :3])) ** (1 / 3)
        widths = _get(curves.GetWidthsAttr(), time)
        if widths is not None:
            widths = np.asarray(widths, np.float64)
            interp = curves.GetWidthsInterpolation()
            if interp == UsdGeom.Tokens.constant and len(widths) == 1:
                widths = np.full(len(points), widths[0])
            elif len(widths) != len(points):
                widths = None  # varying widths live per segment end: no per-point value
            if widths is not None:
                widths = widths * scale
        primvars = UsdGeom.PrimvarsAPI(prim)
        n = len(counts)
        fid = _uniform_primvar(primvars, "follicleId", n, len(points), time)
        lay = _uniform_primvar(primvars, "layer", n, len(points), time)
        col = _uniform_primvar(primvars, "displayColor", n, len(points), time)
        vcol = None if col is not None else _vertex_primvar(primvars, "displayColor", len(points), time)
        if vcol is not None:  # root-to-tip colour: per point, and its mean per curve
            vcol = np.asarray(vcol, np.float64).reshape(-1, 3)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).clip(max=max(len(points) - 1, 0))
            sums = np.add.reduceat(vcol, starts, axis=0) if len(vcol) else np.zeros((n, 3))
            col = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], 0.0)
        binding = _read_binding(stage, prim, primvars, n, len(points), time) if with_binding else None
        parts.append(dict(
            binding=binding, points=_apply(M, points), counts=counts, widths=widths,
            follicle_ids=np.full(n, -1, np.int64) if fid is None else fid.astype(np.int64),
            layers=np.zeros(n, np.int64) if lay is None else lay.astype(np.int64),
            colors=None if col is None else np.asarray(col, np.float64).reshape(-1, 3), point_colors=vcol))
    if not parts:
        raise NodeError(f"{path}: no BasisCurves prims with purpose in {list(purposes)}", input="path")
    widths = None
    if all(p["widths"] is not None for p in parts):
        widths = np.concatenate([p["widths"] for p in parts]).astype(np.float32)
    colors = None
    if all(p["colors"] is not None for p in parts):
        colors = np.concatenate([p["colors"] for p in parts]).astype(np.float32)
    point_colors = None
    if all(p["point_colors"] is not None for p in parts):
        point_colors = np.concatenate([p["point_colors"] for p in parts]).astype(np.float32)
    strands = Strands(
        points=np.concatenate([p["points"] for p in parts]).astype(np.float32),
        counts=np.concatenate([p["counts"] for p in parts]).astype(np.int32),
        follicle_ids=np.concatenate([p["follicle_ids"] for p in parts]).astype(np.int32),
        layers=np.concatenate([p["layers"] for p in parts]).astype(np.int32),
        widths=widths, colors=colors, point_colors=point_colors)
    if not with_binding:
        return strands
    return strands, _joined_binding(path, stage, [p["binding"] for p in parts], strands)


def _read_binding(stage, prim, primvars, n_curves: int, n_points: int, time) -> dict | None:
    """One prim's root binding as read from the file, or None where any part is missing."""
    rel = prim.GetRelationship(SURFACE_REL)
    targets = rel.GetForwardedTargets() if rel else []
    face = _uniform_primvar(primvars, "skinprim", n_curves, n_points, time)
    bary = _uniform_primvar(primvars, "skinprimuv", n_curves, n_points, time)
    uv = _uniform_primvar(primvars, "surface_uv_coordinate", n_curves, n_points, time)
    if len(targets) != 1 or face is None or bary is None or uv is None:
        return None
    return dict(skin=str(targets[0]), face=np.asarray(face, np.int64),
                bary=np.asarray(bary, np.float64).reshape(-1, 2), uv=np.asarray(uv, np.float64).reshape(-1, 2))


def _joined_binding(path, stage, bindings: list, strands: Strands):
    from pxr import UsdGeom

    from ._surface import ScalpBinding
    if not bindings or any(b is None for b in bindings) or len({b["skin"] for b in bindings}) != 1:
        return None
    skin = bindings[0]["skin"]
    surface = stage.GetPrimAtPath(skin)
    if not surface or not surface.IsA(UsdGeom.Mesh):
        return None  # e.g. a sublayer read alone: the surface lives in another layer
    mesh = read_mesh(path, prim_path=skin, as_authored=True)
    face = np.concatenate([b["face"] for b in bindings])
    bary = np.concatenate([b["bary"] for b in bindings])
    if len(face) and (face.min() < 0 or face.max() >= len(mesh.faces)):
        raise NodeError(f"{path}: skinprim indices out of range of {skin}'s {len(mesh.faces)} faces", input="path")
    t = mesh.vertices[mesh.faces[face]]
    surface = t[:, 0] + bary[:, :1] * (t[:, 1] - t[:, 0]) + bary[:, 1:] * (t[:, 2] - t[:, 0])
    roots = np.asarray(strands.points, np.float64)[strands.offsets[:-1]]
    return ScalpBinding(face=face.astype(np.int32), bary=bary.astype(np.float32),
                        uv=np.concatenate([b["uv"] for b in bindings]).astype(np.float32), surface=surface,
                        distance=np.linalg.norm(roots - surface, axis=1), skin=skin)


def _mesh_from_arrays(vertices: np.ndarray, faces: np.ndarray) -> Mesh:
    from ..mesh import mesh_from_arrays
    return mesh_from_arrays(vertices, faces)


def read_mesh(path: os.PathLike | str, *, prim_path: str | None = None, as_authored: bool = False) -> Mesh:
    """One Mesh prim of a USD file as a triangle :class:`Mesh` (mm, Y up).

    Parameters
    ----------
    path : path
        Any USD file.
    prim_path : str, optional
        The Mesh prim to read; by default the first Mesh prim in traversal order.
    as_authored : bool
        Keep the faces and their corners exactly as authored (no re-winding): face ``i`` is
        the file's face ``i``, so face indices and barycentrics authored against it (a
        strand's ``skinprim`` / ``skinprimuv``) hold. Only for triangle meshes.

    Returns
    -------
    Mesh
        Polygons fan-triangulated, world transform applied, wound counter-clockwise seen
        from outside (a ``leftHanded`` orientation or a mirroring transform is undone), with
        area-weighted vertex normals.

    Raises
    ------
    NodeError
        When the file cannot be opened, has no (such) Mesh prim, or its topology is broken.
    """
    from pxr import Sdf, Usd, UsdGeom
    stage = open_stage(path)
    time = Usd.TimeCode.EarliestTime()
    if prim_path:
        prim = stage.GetPrimAtPath(Sdf.Path(prim_path))
        if not prim or not prim.IsA(UsdGeom.Mesh):
            raise NodeError(f"{path}: no Mesh prim at {prim_path!r}", input="prim_path")
    else:
        prim = next((p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)), None)
        if prim is None:
            raise NodeError(f"{path}: no Mesh prim", input="path")
    mesh = UsdGeom.Mesh(prim)
    points = _get(mesh.GetPointsAttr(), time)
    fvc = _get(mesh.GetFaceVertexCountsAttr(), time)
    fvi = _get(mesh.GetFaceVertexIndicesAttr(), time)
    if points is None or fvc is None or fvi is None:
        raise NodeError(f"{path}: {prim.GetPath()} lacks points or face topology", input="path")
    points = np.asarray(points, np.float64).reshape(-1, 3)
    fvc = np.asarray(fvc, np.int64)
    fvi = np.asarray(fvi, np.int64)
    if fvc.sum() != len(fvi) or np.any(fvc < 3) or (len(fvi) and (fvi.min() < 0 or fvi.max() >= len(points))):
        raise NodeError(f"{path}: {prim.GetPath()}: faceVertexCounts/faceVertexIndices are inconsistent",
                        input="path")
    if as_authored and np.any(fvc != 3):
        raise NodeError(f"{path}: {prim.GetPath()} is not a triangle mesh: its faces cannot be read as authored",
                        input="path")
    # fan triangulation, vectorised: face f with n corners gives n - 2 triangles (c0, ci, ci+1)
    starts = np.concatenate([[0], np.cumsum(fvc)[:-1]])
    ntri = fvc - 2
    face_of = np.repeat(np.arange(len(fvc)), ntri)
    k = np.arange(ntri.sum()) - np.repeat(np.concatenate([[0], np.cumsum(ntri)[:-1]]), ntri)
    s = starts[face_of]
    tris = np.stack([fvi[s], fvi[s + k + 1], fvi[s + k + 2]], axis=1)
    M = _world(stage, UsdGeom.XformCache(time), prim)
    flip = mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded
    if np.linalg.det(M[:3, :3]) < 0:
        flip = not flip
    if flip and not as_authored:
        tris = tris[:, ::-1]
    return _mesh_from_arrays(_apply(M, points), tris)
