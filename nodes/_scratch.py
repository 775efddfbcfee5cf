"""Scratch folders that a killed process cannot leak for good.

Native writers (USD's ``Sdf.Layer.Save``, the validators) need real files. A process killed
inside ``tempfile.TemporaryDirectory`` leaves its folder behind; these folders carry the
owner's process id in their name, under one parent, and the next one made removes those whose
owner is gone.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import shutil
import tempfile
from typing import Iterator

__all__ = ["scratch_dir", "scratch_root"]


def scratch_root() -> pathlib.Path:
    """``$TMPDIR/hairgraph-scratch-UID``: the parent of every scratch folder of this user."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return pathlib.Path(tempfile.gettempdir()) / f"hairgraph-scratch-{uid}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def _remove_orphans(root: pathlib.Path) -> None:
    for entry in root.iterdir():
        parts = entry.name.rsplit("-", 2)  # PREFIX-PID-RANDOM
        if len(parts) == 3 and parts[1].isdigit() and int(parts[1]) != os.getpid() and not _alive(int(parts[1])):
            shutil.rmtree(entry, ignore_errors=True)


@contextlib.contextmanager
def scratch_dir(prefix: str) -> Iterator[pathlib.Path]:
    """A fresh folder ``scratch_root()/PREFIX-PID-RANDOM``, removed on exit; folders a killed
    process left there are removed first."""
    root = scratch_root()
    root.mkdir(mode=0o700, exist_ok=True)
    _remove_orphans(root)
    path = pathlib.Path(tempfile.mkdtemp(prefix=f"{prefix}-{os.getpid()}-", dir=root))
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)
