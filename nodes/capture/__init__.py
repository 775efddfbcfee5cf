"""Capture folders (contracts.md, ``hairgraph.capture/1``): reading them into a
:class:`~hairgraph.nodes.types.Capture` and writing one back.

Plain functions: :func:`load_capture`, :func:`write_capture`, :func:`capture_files`,
:func:`capture_schema`, :func:`require` (an optional field, or an error naming it). Nodes:
``capture.load``, ``capture.read`` (a capture of photographs alone), ``capture.unpack``,
``capture.complete`` (the parts a capture lacks, from nodes that find them),
``capture.views_only`` (what a capture of photographs alone has), ``capture.write``.
"""

from ._load import FORMAT, MANIFEST, OPTIONAL_FIELDS, capture_schema, load_capture, require
from ._complete import complete_capture, views_only
from ._nodes import CaptureOutputs, complete, load, photographs_only, read, unpack, write
from ._write import IMAGE_FORMATS, MESH_FORMATS, capture_files, write_capture

__all__ = ["load_capture", "write_capture", "capture_files", "capture_schema", "require", "CaptureOutputs", "load",
           "read", "unpack", "write", "complete", "complete_capture", "photographs_only", "views_only", "FORMAT", "MANIFEST", "OPTIONAL_FIELDS", "IMAGE_FORMATS", "MESH_FORMATS"]
