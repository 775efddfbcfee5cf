"""Capture folders (contracts.md, ``hairgraph.capture/1``): reading them into a
:class:`~hairgraph.nodes.types.Capture` and writing one back.

Plain functions: :func:`load_capture`, :func:`write_capture`, :func:`capture_files`,
:func:`capture_schema`. Nodes: ``capture.load``, ``capture.unpack``, ``capture.write``.
"""

from ._load import FORMAT, MANIFEST, capture_schema, load_capture
from ._nodes import CaptureOutputs, load, unpack, write
from ._write import IMAGE_FORMATS, MESH_FORMATS, capture_files, write_capture

__all__ = ["load_capture", "write_capture", "capture_files", "capture_schema", "CaptureOutputs", "load", "unpack", "write",
           "FORMAT", "MANIFEST", "IMAGE_FORMATS", "MESH_FORMATS"]
