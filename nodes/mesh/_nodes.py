"""The mesh family's nodes."""

from __future__ import annotations

import pathlib
from typing import Annotated, Literal

from hairgraph import Context, File, Range, node

from ..types import Mesh
from ._clean import clean_mesh
from ._io import load_mesh


@node("mesh.load", version=1)
def load(*, path: File, clean: bool = True, units: Literal["mm", "cm", "m"] = "mm",
         up_axis: Literal["Y", "Z"] = "Y", ctx: Context) -> Mesh:
    """Read a mesh file (OBJ, PLY, STL, OFF or USD) as a mesh in mm, Y up.

    Parameters
    ----------
    path : File
        The mesh file. OBJ, PLY, STL and OFF are read with pymeshlab (polygons
        triangulated); a USD layer contributes every ``UsdGeom.Mesh`` on its stage, in world
        space.
    clean : bool
        Repair the mesh (see ``mesh.clean``): merge close vertices, drop duplicate and
        degenerate faces, orient faces consistently outward, close small holes.
    units : {"mm", "cm", "m"}
        The length unit of an OBJ/PLY/STL/OFF file. A USD stage declares its own
        (``metersPerUnit``), which is used instead.
    up_axis : {"Y", "Z"}
        The up axis of an OBJ/PLY/STL/OFF file; Z-up is turned to Y-up by
        (x, y, z) -> (x, z, -y). A USD stage's ``upAxis`` is used instead.

    Returns
    -------
    Mesh
        Vertices in mm, Y up, area-weighted vertex normals.

    Notes
    -----
    Paper §2: the coarse head model the method starts from (contracts.md, "Units and axes").

    Examples
    --------
    >>> head = load(path="head.obj", units="cm")  # doctest: +SKIP
    """
    path = pathlib.Path(path)
    usd = path.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz")
    mesh = load_mesh(path, clean=clean, units=None if usd else units, up_axis=None if usd else up_axis)
    ctx.log.info("%s: %d vertices, %d faces", path.name, len(mesh.vertices), len(mesh.faces))
    return mesh


@node("mesh.clean", version=1)
def clean(mesh: Mesh, *, merge_distance: Annotated[float, Range(0, None)] = 1e-3,
          min_area: Annotated[float, Range(0, None)] = 1e-12, orient: bool = True,
          max_hole_edges: Annotated[int, Range(0, None)] = 30) -> Mesh:
    """Repair a triangle mesh: merge, deduplicate, orient outward, close small holes.

    Parameters
    ----------
    mesh : Mesh
        The mesh to repair.
    merge_distance : float
        Vertices closer than this (mm) are merged.
    min_area : float
        Faces with an area at or below this (mm^2) are dropped as degenerate.
    orient : bool
        Orient faces consistently within each connected part, and outward: a part is
        flipped when its signed volume about its centroid is negative (for an open part,
        the area-weighted vote of normals pointing away from its centroid).
    max_hole_edges : int
        Close boundary loops of at most this many edges; 0 closes none.

    Returns
    -------
    Mesh
        The repaired mesh with area-weighted vertex normals.

    Notes
    -----
    Input preparation for paper §2-§4.3: the voxel hair region needs a head whose normals
    point outward and whose small holes (eyes, nostrils) are closed.

    Examples
    --------
    >>> from hairgraph.nodes.mesh import mesh_from_arrays
    >>> m = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
    ...                      [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    >>> len(clean(m).faces)
    4
    """
    return clean_mesh(mesh, merge_distance=merge_distance, min_area=min_area, orient=orient,
                      max_hole_edges=max_hole_edges)
