"""Mesh files: OBJ, PLY, STL, OFF through pymeshlab; USD meshes through pxr.UsdGeom.

Readers convert what the file declares (or what the caller says it is) to hairgraph's
frame: millimetres, Y up (contracts.md). Writers produce exact, deterministic bytes
(positions printed with round-trip precision; PLY with float64 positions), so a written
mesh reads back equal and hashes the same every time.
"""

from __future__ import annotations

import io
import pathlib
import struct

import numpy as np

from hairgraph import NodeError, atomic_write

from ..types import Mesh
from ._arrays import mesh_from_arrays

__all__ = ["load_mesh", "write_mesh", "mesh_bytes", "UNIT_SCALE", "Z_UP_TO_Y_UP", "MESH_EXTENSIONS",
           "USD_EXTENSIONS"]

#: Millimetres per unit.
UNIT_SCALE = {"mm": 1.0, "cm": 10.0, "m": 1000.0}

#: The rotation taking a Z-up frame to hairgraph's Y-up one: (x, y, z) -> (x, z, -y).
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off")
#: peak bytes per vertex and per triangle of reading and cleaning a mesh (pymeshlab's mesh,
#: our float64 / int32 copies, normals, the clean-up's adjacency): an estimate, high side
MESH_VERTEX_BYTES = 400
MESH_FACE_BYTES = 200
USD_EXTENSIONS = (".usd", ".usda", ".usdc", ".usdz")


def load_mesh(path, *, clean: bool = True, units: str | None = None, up_axis: str | None = None) -> Mesh:
    """Read a mesh file as a :class:`~hairgraph.nodes.types.Mesh` in mm, Y up.

    Parameters
    ----------
    path : path-like
        An OBJ, PLY, STL or OFF file (read with pymeshlab; polygons are triangulated) or a
        USD layer (``.usd``, ``.usda``, ``.usdc``, ``.usdz``): every active, visible
        ``UsdGeom.Mesh`` on the stage that is not a guide or proxy (instances included), in
        world space at its first time sample, merged into one mesh.
    clean : bool
        Run :func:`clean_mesh` (merge close vertices, drop duplicate and degenerate faces,
        orient consistently outward, close small holes).
    units : {"mm", "cm", "m"}, optional
        The file's length unit. Default: the stage's ``metersPerUnit`` for USD, mm otherwise.
    up_axis : {"Y", "Z"}, optional
        The file's up axis; Z-up geometry is turned by (x, y, z) -> (x, z, -y). Default: the
        stage's ``upAxis`` for USD, Y otherwise.

    Returns
    -------
    Mesh

    Raises
    ------
    NodeError
        Naming the file when it is missing, unreadable, of an unknown format or holds no
        triangles.
    """
    path = pathlib.Path(path)
    if units is not None and units not in UNIT_SCALE:
        raise NodeError(f"{path}: units must be one of {sorted(UNIT_SCALE)}, got {units!r}", input="units")
    if up_axis is not None and up_axis not in ("Y", "Z"):
        raise NodeError(f"{path}: up_axis must be 'Y' or 'Z', got {up_axis!r}", input="up_axis")
    if not path.is_file():
        raise NodeError(f"{path}: mesh file not found", input="path")
    ext = path.suffix.lower()
    if ext in USD_EXTENSIONS:
        vertices, faces, stage_scale, stage_up = _read_usd(path)
        scale = UNIT_SCALE[units] if units is not None else stage_scale
        up = up_axis or stage_up
    elif ext in MESH_EXTENSIONS:
        from ._validate import validate_mesh_file

        info = validate_mesh_file(path)  # pymeshlab trusts the file: a bad index is a segfault, not an error
        from hairgraph import check_memory

        check_memory(MESH_VERTEX_BYTES * info.vertices + MESH_FACE_BYTES * info.faces,
                     what=f"reading {path.name} ({info.vertices} vertices, {info.faces} triangles)", input="path")
        vertices, faces = _read_meshlab(path)
        scale = UNIT_SCALE[units or "mm"]
        up = up_axis or "Y"
    else:
        raise NodeError(f"{path}: unknown mesh format {ext!r} (expected one of "
                        f"{', '.join(MESH_EXTENSIONS + USD_EXTENSIONS)})", input="path")
    if len(faces) == 0:
        raise NodeError(f"{path}: the file holds no faces", input="path")
    vertices = vertices * scale
    if up == "Z":
        vertices = vertices @ Z_UP_TO_Y_UP.T
    try:
        mesh = mesh_from_arrays(vertices, faces)
    except NodeError as e:
        raise NodeError(f"{path}: {e.reason}", input="path") from None
    if clean:
        from ._clean import clean_mesh

        mesh = clean_mesh(mesh)
    bad = non_manifold_edges(mesh.faces)
    if bad:
        import logging

        logging.getLogger("hairgraph.nodes.mesh").warning(
            "%s: %d non-manifold edge(s) (shared by more than two triangles): orientation, inside tests and "
            "distances near them may be wrong", path, bad)
    return mesh


def non_manifold_edges(faces: np.ndarray) -> int:
    """How many edges more than two triangles share."""
    f = np.asarray(faces, np.int64)
    if len(f) == 0:
        return 0
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e[:, 0] * (int(f.max()) + 1) + e[:, 1], return_counts=True)
    return int(np.sum(counts > 2))


def _read_meshlab(path: pathlib.Path) -> tuple[np.ndarray, np.ndarray]:
    import pymeshlab

    from .._meshlab import meshlab_lock

    with meshlab_lock:
        ms = pymeshlab.MeshSet()
        try:
            ms.load_new_mesh(str(path))
        except pymeshlab.PyMeshLabException as e:
            detail = " ".join(str(e).split())
            raise NodeError(f"{path}: not a readable mesh ({detail})", input="path") from None
        m = ms.current_mesh()
        return np.array(m.vertex_matrix(), np.float64), np.array(m.face_matrix(), np.int64).reshape(-1, 3)


def _read_usd(path: pathlib.Path) -> tuple[np.ndarray, np.ndarray, float, str]:
    from pxr import Usd, UsdGeom

    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as e:  # pxr raises Tf.ErrorException
        raise NodeError(f"{path}: not a readable USD stage ({' '.join(str(e).split())})", input="path") from None
    if stage is None:
        raise NodeError(f"{path}: not a readable USD stage", input="path")
    scale = UsdGeom.GetStageMetersPerUnit(stage) * 1000.0
    up = str(UsdGeom.GetStageUpAxis(stage))
    # the first time sample of animated attributes, else their default value
    time = Usd.TimeCode.EarliestTime()
    xforms = UsdGeom.XformCache(time)
    all_v, all_f, offset = [], [], 0
    for prim in stage.Traverse(Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        # render geometry only: no guides or proxies standing in for it, nothing invisible
        if mesh.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
            continue
        if mesh.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        points = mesh.GetPointsAttr().Get(time)
        counts = mesh.GetFaceVertexCountsAttr().Get(time)
        indices = mesh.GetFaceVertexIndicesAttr().Get(time)
        if points is None or counts is None or indices is None or len(points) == 0:
            continue
        p = np.array(points, np.float64).reshape(-1, 3)
        world = np.array(xforms.GetLocalToWorldTransform(prim), np.float64)  # row-vector convention
        p = np.c_[p, np.ones(len(p))] @ world
        p = p[:, :3] / p[:, 3:4]
        tris = _fan_triangulate(np.array(counts, np.int64), np.array(indices, np.int64))
        left_handed = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
        if left_handed != (np.linalg.det(world[:3, :3]) < 0):  # either one mirrors the winding
            tris = tris[:, ::-1]
        if len(tris) and (tris.min() < 0 or tris.max() >= len(p)):
            raise NodeError(f"{path}: {prim.GetPath()}.faceVertexIndices refer to missing points", input="path")
        all_v.append(p)
        all_f.append(tris + offset)
        offset += len(p)
    if not all_v:
        raise NodeError(f"{path}: the stage holds no UsdGeom.Mesh with points and faces", input="path")
    return np.concatenate(all_v), np.concatenate(all_f), scale, up


def _fan_triangulate(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Triangles (T, 3) of polygons given as counts and concatenated indices (fans)."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    keep = counts >= 3
    starts, counts = starts[keep], counts[keep]
    n_tris = counts - 2
    poly = np.repeat(np.arange(len(counts)), n_tris)
    k = np.arange(n_tris.sum()) - np.repeat(np.cumsum(n_tris) - n_tris, n_tris)
    base = starts[poly]
    return np.c_[indices[base], indices[base + k + 1], indices[base + k + 2]]


def mesh_bytes(mesh: Mesh, ext: str) -> bytes:
    """The bytes of a mesh file of format ``ext`` (".obj", ".ply", ".stl", ".off").

    OBJ, OFF and PLY keep float64 positions exactly; STL stores float32 by definition.
    """
    ext = ext.lower() if ext.startswith(".") else "." + ext.lower()
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces, np.int64)
    if ext == ".obj":
        lines = ["# hairgraph mesh, millimetres, Y up"]
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
        lines += [f"f {a} {b} {c}" for a, b, c in (f + 1).tolist()]
        return ("\n".join(lines) + "\n").encode()
    if ext == ".off":
        lines = ["OFF", f"{len(v)} {len(f)} 0"]
        lines += [f"{x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
        lines += [f"3 {a} {b} {c}" for a, b, c in f.tolist()]
        return ("\n".join(lines) + "\n").encode()
    if ext == ".ply":
        header = (f"ply\nformat binary_little_endian 1.0\ncomment hairgraph mesh, millimetres, Y up\n"
                  f"element vertex {len(v)}\nproperty double x\nproperty double y\nproperty double z\n"
                  f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n")
        face_rec = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
        face_rec["n"] = 3
        face_rec["i"] = f
        return header.encode() + v.astype("<f8").tobytes() + face_rec.tobytes()
    if ext == ".stl":
        rec = np.zeros(len(f), dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
        rec["n"] = mesh.face_normals() if len(f) else np.zeros((0, 3))
        rec["v"] = v[f]
        out = io.BytesIO()
        out.write(b"hairgraph mesh, millimetres, Y up".ljust(80, b" "))
        out.write(struct.pack("<I", len(f)))
        out.write(rec.tobytes())
        return out.getvalue()
    raise NodeError(f"cannot write mesh format {ext!r} (expected one of {', '.join(MESH_EXTENSIONS)})", input="path")


def write_mesh(mesh: Mesh, path) -> pathlib.Path:
    """Write ``mesh`` to ``path``; the format follows the extension (.obj, .ply, .stl, .off).

    The file is written atomically (a temporary file in the same folder, then renamed).
    Returns the path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from hairgraph.nodes.mesh import mesh_from_arrays, load_mesh
    >>> m = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_mesh(m, pathlib.Path(d) / "tri.obj")
    ...     load_mesh(p, clean=False).vertices.shape
    (3, 3)
    """
    path = pathlib.Path(path)
    atomic_write(path, mesh_bytes(mesh, path.suffix))
    return path
