"""Triangle meshes: reading, writing and repairing them (the head scan, the hair shell).

Plain functions for other families: :func:`mesh_from_arrays`, :func:`load_mesh`,
:func:`write_mesh`, :func:`mesh_bytes`, :func:`clean_mesh`, :func:`vertex_normals`,
:func:`boundary_loops`. Nodes: ``mesh.load``, ``mesh.clean``.
"""

from ._arrays import mesh_from_arrays, vertex_normals
from ._clean import boundary_loops, clean_mesh, orient_outward
from ._io import load_mesh, mesh_bytes, write_mesh
from ._nodes import clean, load

__all__ = ["mesh_from_arrays", "vertex_normals", "load_mesh", "write_mesh", "mesh_bytes", "clean_mesh",
           "orient_outward", "boundary_loops", "load", "clean"]
