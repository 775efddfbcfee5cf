"""The node library's OpenCL context: one per process, even when nodes start together."""

import threading

import pytest

from hairgraph.nodes import _opencl


def test_threads_starting_together_share_one_context(monkeypatch):
    if not _opencl.available():
        pytest.skip("no OpenCL device (PoCL not installed)")
    monkeypatch.setattr(_opencl, "_the_context", _opencl._UNSET)
    real = _opencl._create_context
    created = []

    def slow_create():
        ctx = real()
        created.append(ctx)
        return ctx

    monkeypatch.setattr(_opencl, "_create_context", slow_create)
    barrier = threading.Barrier(4)
    contexts = []

    def start():
        barrier.wait()
        contexts.append(_opencl.get_queue().context.int_ptr)

    threads = [threading.Thread(target=start) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(created) == 1
    assert len(set(contexts)) == 1


def test_resolve_backend():
    assert _opencl.resolve_backend("numpy", "x.y") == "numpy"
    assert _opencl.resolve_backend("auto", "x.y") == ("opencl" if _opencl.available() else "numpy")
