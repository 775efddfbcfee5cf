"""Discovery of node libraries through the ``hairgraph.nodes`` entry-point group."""

from __future__ import annotations

import importlib.metadata
import logging

from ._errors import HairgraphError

__all__ = ["load_plugins", "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "hairgraph.nodes"
_loaded = False
log = logging.getLogger("hairgraph.plugins")


def load_plugins(*, force: bool = False) -> list[str]:
    """Import every entry point of the ``hairgraph.nodes`` group (once per process).

    An entry point names a module (importing it registers its nodes and types) or a
    callable (called with no argument). Returns the names of the entry points loaded.
    """
    global _loaded
    if _loaded and not force:
        return []
    names = []
    for ep in sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        try:
            obj = ep.load()
        except Exception as exc:  # a broken plugin must say which one it is
            raise HairgraphError(f"node library {ep.name!r} ({ep.value}) failed to load: {exc}") from exc
        if callable(obj) and not isinstance(obj, type(importlib)):
            obj()
        names.append(ep.name)
    _loaded = True
    return names
