"""Discovery of node libraries through the ``hairgraph.nodes`` entry-point group.

Besides entry points, the environment variable ``HAIRGRAPH_PLUGINS`` may name extra
modules to import (comma-separated), e.g. a studio's node module that is not packaged.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import logging
import os
import types

from ._errors import HairgraphError

__all__ = ["load_plugins", "plugin_errors", "ENTRY_POINT_GROUP", "COMMANDS_GROUP", "PLUGINS_ENV"]

ENTRY_POINT_GROUP = "hairgraph.nodes"
COMMANDS_GROUP = "hairgraph.commands"
PLUGINS_ENV = "HAIRGRAPH_PLUGINS"
_loaded = False
_errors: dict[str, str] = {}
log = logging.getLogger("hairgraph.plugins")


def load_plugins(*, force: bool = False, strict: bool = False) -> list[str]:
    """Import every entry point of the ``hairgraph.nodes`` group (once per process), then
    the modules named in ``HAIRGRAPH_PLUGINS``.

    An entry point names a module (importing it registers its nodes and types) or a
    callable (called with no argument). A library that fails to load is logged and
    remembered (:func:`plugin_errors`; graph validation mentions it next to an unknown node
    type) so that one broken library does not stop graphs that do not use it; with
    ``strict=True`` it raises :class:`HairgraphError` instead. Returns the names loaded.
    """
    global _loaded
    if _loaded and not force:
        return []
    names = []
    entries = [(ep.name, ep.value, ep.load) for ep in
               sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)]
    for module in filter(None, (m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(","))):
        entries.append((module, module, lambda module=module: importlib.import_module(module)))
    for name, value, load in entries:
        try:
            obj = load()
            if callable(obj) and not isinstance(obj, types.ModuleType):
                obj()
        except Exception as exc:  # a broken plugin must say which one it is
            message = f"{type(exc).__name__}: {exc}"
            _errors[name] = message
            if strict:
                raise HairgraphError(f"node library {name!r} ({value}) failed to load: {message}") from exc
            log.warning("node library %r (%s) failed to load: %s", name, value, message)
            continue
        _errors.pop(name, None)
        names.append(name)
    _loaded = True
    return names


def plugins_loaded() -> bool:
    """Whether :func:`load_plugins` has run in this process."""
    return _loaded


def plugin_errors() -> dict[str, str]:
    """Node libraries that failed to load in :func:`load_plugins`, with their errors."""
    return dict(_errors)


def command_entry_points() -> list[importlib.metadata.EntryPoint]:
    """Entry points of the ``hairgraph.commands`` group (extra CLI subcommands)."""
    return sorted(importlib.metadata.entry_points(group=COMMANDS_GROUP), key=lambda e: e.name)
