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

__all__ = ["get_queue", "available", "build_program", "resolve_backend", "buffer", "shared_buffer", "read_back",
           "host_is_device"]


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


def buffer(queue, array, *, writable: bool = False):
    """A device buffer initialised with a copy of ``array`` (an empty array gets one element,
    as OpenCL has no empty buffers)."""
    import numpy as np
    import pyopencl as cl

    array = np.ascontiguousarray(array)
    if array.nbytes == 0:
        array = np.zeros(1, array.dtype)
    flags = (cl.mem_flags.READ_WRITE if writable else cl.mem_flags.READ_ONLY) | cl.mem_flags.COPY_HOST_PTR
    return cl.Buffer(queue.context, flags, hostbuf=array)


def host_is_device(queue) -> bool:
    """Whether the queue's device is the host CPU (PoCL), sharing its memory."""
    import pyopencl as cl

    return bool(queue.device.type & cl.device_type.CPU)


def shared_buffer(queue, array, *, writable: bool = False):
    """A device buffer over ``array`` (C-contiguous, non-empty): on a CPU device (PoCL) the
    array's own memory, with no copy in either direction, so large grids and outputs cost no
    transfer and no second allocation; on other devices a copy of ``array``. Kernels may
    write into it when ``writable``; :func:`read_back` then makes the results visible in
    ``array``. The array must outlive the buffer and must not change while kernels use it."""
    import numpy as np
    import pyopencl as cl

    if not (isinstance(array, np.ndarray) and array.flags.c_contiguous and array.nbytes):
        raise ValueError("shared_buffer needs a non-empty C-contiguous array")
    mf = cl.mem_flags
    access = mf.READ_WRITE if writable else mf.READ_ONLY
    if host_is_device(queue):
        return cl.Buffer(queue.context, access | mf.USE_HOST_PTR, hostbuf=array)
    return cl.Buffer(queue.context, access | mf.COPY_HOST_PTR, hostbuf=array)


def read_back(queue, buf, array) -> None:
    """Wait for the queue, then make the first ``array.nbytes`` of ``buf`` visible in
    ``array``: a map and unmap where ``buf`` is a :func:`shared_buffer` over ``array`` (or
    over an array that ``array`` starts) on a CPU device, so no copy; a copy otherwise."""
    import numpy as np
    import pyopencl as cl

    if buf.flags & cl.mem_flags.USE_HOST_PTR:
        if buf.get_host_array((1,), np.uint8).ctypes.data != array.ctypes.data or array.nbytes > buf.size:
            raise ValueError("read_back of a shared buffer needs the array it was made over (or a prefix of it)")
        mapped, _ = cl.enqueue_map_buffer(queue, buf, cl.map_flags.READ, 0, array.shape, array.dtype)
        mapped.base.release(queue)
        queue.finish()
    else:
        cl.enqueue_copy(queue, array, buf)
        queue.finish()
