"""USD layers for DCC pipelines, the hair-capture exchange formats, and their validation.

Plain functions:

- :func:`groom_layers` — strands, follicles and head as the contracts.md USD layers (bytes).
- :func:`read_strands`, :func:`read_mesh` — BasisCurves / Mesh prims of any USD file into
  hairgraph's units (mm) and axes (Y up).

Nodes: ``usd.export_groom``, ``usd.read_strands``, ``usd.read_mesh``.

``pxr`` is imported inside the functions, so importing this family stays cheap.
"""

from ._export import groom_layers
from ._nodes import export_groom, read_mesh_node, read_strands_node
from ._read import read_mesh, read_strands

__all__ = ["groom_layers", "read_strands", "read_mesh", "export_groom", "read_strands_node",
           "read_mesh_node"]
