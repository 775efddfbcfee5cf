"""pymeshlab is not safe to use from several threads at once (the scheduler runs independent
nodes on a thread pool): every use of a ``MeshSet`` holds this process-wide lock."""

import threading

meshlab_lock = threading.RLock()

__all__ = ["meshlab_lock"]
