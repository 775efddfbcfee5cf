"""hairgraph: strand-level hair reconstruction from photographs, as a graph of typed nodes.

The engine (this package) knows graphs, port types, hashing, caching and scheduling, and
nothing about hair; the node library lives in :mod:`hairgraph.nodes`.
"""

from ._artefacts import Files
from ._errors import GraphError, HairgraphError, NodeError, Problem
from ._node import Context, File, Folder, NodeSpec, ParamSpec, PortSpec, Range, node, node_spec, registered_nodes
from ._plugins import load_plugins
from ._porttypes import canonical_json, content_hash, dump, load, lookup_type, port_type, registered_types, type_name

__version__ = "0.1.0"

__all__ = [
    "Context", "File", "Files", "Folder", "GraphError", "HairgraphError", "NodeError", "NodeSpec",
    "ParamSpec", "PortSpec", "Problem", "Range", "canonical_json", "content_hash", "dump", "load",
    "load_plugins", "lookup_type", "node", "node_spec", "port_type", "registered_nodes",
    "registered_types", "type_name", "__version__",
]
