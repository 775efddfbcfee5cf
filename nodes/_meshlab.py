"""pymeshlab, made safe for the engine's worker threads.

- ``MeshSet`` is not safe to use from several threads at once (the scheduler runs independent
  nodes on a thread pool): every use holds :data:`meshlab_lock`.
- pymeshlab's shared libraries (its bundled GnuTLS and OpenMP among them) must be loaded by the
  main thread: loaded first by a worker thread, after SciPy's Fortran runtime, they leave a heap
  that glibc finds corrupt at interpreter exit ("malloc_consolidate(): unaligned fastbin chunk
  detected", exit status 134, even after a successful run). :func:`preload` imports pymeshlab
  on the main thread; the library's ``register`` (run by ``hairgraph.load_plugins``) calls it.
"""

import threading

meshlab_lock = threading.RLock()

__all__ = ["meshlab_lock", "preload"]


def preload() -> bool:
    """Import pymeshlab now if this is the main thread. Returns whether it is imported."""
    if threading.current_thread() is not threading.main_thread():
        return False
    try:
        import pymeshlab  # noqa: F401
    except ImportError:  # the nodes that need it report the missing dependency themselves
        return False
    return True
