"""One OpenCL context per process, shared by every node that has an OpenCL kernel.

PoCL provides a CPU device where no GPU exists; where no OpenCL platform exists at all,
:func:`get_queue` returns None and nodes fall back to their NumPy reference.
"""

from __future__ import annotations

import logging
import os
import threading

log = logging.getLogger("hairgraph.opencl")
_lock = threading.RLock()

__all__ = ["get_queue", "available", "build_program", "resolve_backend"]


_UNSET = object()
_the_context = _UNSET


def _context():
    """The process's one OpenCL context (None without a device). Created under a lock:
    two nodes starting at once on two threads must not make two contexts, or a program
    built on one would be launched on a queue of the other (INVALID_CONTEXT)."""
    global _the_context
    if _the_context is _UNSET:
        with _lock:
            if _the_context is _UNSET:
                _the_context = _create_context()
    return _the_context


def _create_context():
    try:
        import pyopencl as cl
    except Exception as exc:  # pyopencl missing or its ICD loader broken
        log.info("OpenCL unavailable: %s", exc)
        return None
    wanted = os.environ.get("HAIRGRAPH_OPENCL_PLATFORM", "").lower()
    try:
        platforms = cl.get_platforms()
    except Exception as exc:
        log.info("no OpenCL platform: %s", exc)
        return None
    devices = []
    for p in platforms:
        if wanted and wanted not in p.name.lower():
            continue
        try:
            devices.extend(p.get_devices())
        except Exception:
            continue
    if not devices:
        return None
    # prefer a GPU, else the first device (PoCL's CPU device here)
    gpus = [d for d in devices if d.type & cl.device_type.GPU]
    device = (gpus or devices)[0]
    ctx = cl.Context([device])
    log.info("OpenCL device: %s (%s)", device.name, device.platform.name)
    return ctx


_queues = threading.local()


def get_queue():
    """A command queue on the process's OpenCL context (one per thread), or None."""
    ctx = _context()
    if ctx is None:
        return None
    q = getattr(_queues, "queue", None)
    if q is None:
        import pyopencl as cl

        q = cl.CommandQueue(ctx)
        _queues.queue = q
    return q


def available() -> bool:
    """Whether an OpenCL device can be used."""
    return _context() is not None


_programs: dict = {}


def build_program(source: str, options: tuple[str, ...] = ()):
    """Build (once per process) and return an OpenCL program for ``source``."""
    import pyopencl as cl

    key = (source, options)
    with _lock:
        prog = _programs.get(key)
        if prog is None:
            prog = cl.Program(_context(), source).build(options=list(options))
            _programs[key] = prog
    return prog


def resolve_backend(backend: str, node_name: str) -> str:
    """Turn a node's ``backend`` parameter (``auto``, ``numpy``, ``opencl``) into the one to
    use: ``auto`` takes OpenCL where available; ``opencl`` without a device is an error."""
    from hairgraph import NodeError

    if backend == "numpy":
        return "numpy"
    if backend == "opencl":
        if not available():
            raise NodeError(f"{node_name}: backend 'opencl' requested but no OpenCL device is available")
        return "opencl"
    return "opencl" if available() else "numpy"
