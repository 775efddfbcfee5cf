"""Test-only nodes of the fault suite (loaded through ``HAIRGRAPH_PLUGINS=faults_testnodes``).

``faults.raw_meshlab`` hands a capture folder's ``head.obj`` to pymeshlab *without* the
engine's validation: a real native library crashing on a hostile file, to prove that a
batch survives a crash the validation did not foresee.
"""

from __future__ import annotations

from hairgraph import Context, Folder, node


@node("faults.raw_meshlab", version=1)
def raw_meshlab(*, path: Folder) -> int:
    """The vertex count pymeshlab reads from ``path/head.obj`` (unvalidated)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path / "head.obj"))
    return int(ms.current_mesh().vertex_number())


@node("faults.sleep", version=1)
def sleep(*, path: Folder, seconds: float = 30.0, ctx: Context) -> int:
    """Sleep (reporting progress, so that a cancelled run stops it); returns the pid."""
    import os
    import time

    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        ctx.progress(time.monotonic() - t0, seconds, "sleeping")
        time.sleep(0.05)
    return os.getpid()
