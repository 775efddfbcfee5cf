"""Triangle meshes: reading, writing and repairing them (the head scan, the hair shell).

Plain functions for other families: :func:`mesh_from_arrays`, :func:`load_mesh`,
:func:`write_mesh`, :func:`mesh_bytes`, :func:`clean_mesh`, :func:`vertex_normals`,
:func:`boundary_loops`; the unit scales, the Z-up to Y-up rotation and the file extensions it
reads (``UNIT_SCALE``, ``Z_UP_TO_Y_UP``, ``MESH_EXTENSIONS``, ``USD_EXTENSIONS``). Nodes:
``mesh.load``, ``mesh.clean``, ``mesh.fit_template`` (a bald head from a template head, fitted to
a capture's landmarks and photographs: issue 16; :func:`fit_head`, :func:`triangulate_landmarks`
and :func:`similarity` are its steps as plain functions), ``mesh.fit_into`` (a mesh, e.g. the visual hull, moved
inside every view's silhouette: issue 16; :func:`fit_into_mesh` its core).
"""

from ._arrays import mesh_from_arrays, vertex_normals
from ._clean import boundary_loops, clean_mesh, orient_outward
from ._io import MESH_EXTENSIONS, UNIT_SCALE, USD_EXTENSIONS, Z_UP_TO_Y_UP, load_mesh, mesh_bytes, write_mesh
from ._fit_template import fit_head, similarity, triangulate_landmarks
from ._fit_into import fit_into_mesh
from ._nodes import clean, fit_into, fit_template, load

__all__ = ["mesh_from_arrays", "vertex_normals", "load_mesh", "write_mesh", "mesh_bytes", "clean_mesh",
           "orient_outward", "boundary_loops", "load", "clean", "fit_template", "fit_into", "fit_into_mesh",
           "fit_head", "similarity", "triangulate_landmarks", "UNIT_SCALE", "Z_UP_TO_Y_UP", "MESH_EXTENSIONS",
           "USD_EXTENSIONS"]
