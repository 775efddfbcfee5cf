"""The hairgraph node library: the paper's steps (and what goes beyond it) as typed nodes.

One subpackage (or module) per node family, named as the node prefixes are: ``capture``,
``camera``, ``mesh``, ``shell``, ``scalp``, ``voxels``, ``image``, ``flow``, ``follicles``,
``strands``, ``render``, ``synthetic``, ``usd``, ``eval``. Shared data types are in
:mod:`hairgraph.nodes.types`. The library registers itself through the ``hairgraph.nodes``
entry point, as third-party libraries do: :func:`register` imports every family.
"""

from __future__ import annotations

import importlib
import pkgutil

from . import types  # noqa: F401  (registers the port types)

__all__ = ["register", "families"]


def families() -> list[str]:
    """The node families of this library (public subpackages and modules)."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_") and m.name != "types")


def register() -> None:
    """Import every family, registering its nodes. Heavy dependencies (OpenCV, USD,
    pymeshlab, OpenCL, OpenImageIO) are imported inside the nodes, not here."""
    from ._meshlab import preload

    preload()  # see _meshlab: pymeshlab must not be loaded first by a worker thread
    for name in families():
        importlib.import_module(f"{__name__}.{name}")
