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


def test_shared_buffers_carry_kernel_results_back():
    """shared_buffer/read_back: a kernel's writes reach the host array (without a copy on a
    CPU device), inputs are read in place, and read_back of a prefix fills that prefix."""
    if not _opencl.available():
        pytest.skip("no OpenCL device (PoCL not installed)")
    import numpy as np

    q = _opencl.get_queue()
    prog = _opencl.build_program(
        "__kernel void twice(__global const float *a, __global float *b) {"
        " int i = get_global_id(0); b[i] = 2.0f * a[i]; }")
    a = np.arange(1000, dtype=np.float32)
    b = np.zeros(2000, np.float32)
    a_buf = _opencl.shared_buffer(q, a)
    b_buf = _opencl.shared_buffer(q, b, writable=True)
    prog.twice(q, (1000,), None, a_buf, b_buf)
    head = b[:1000]
    _opencl.read_back(q, b_buf, head)
    np.testing.assert_array_equal(head, 2 * a)
    assert _opencl.buffer(q, np.zeros(0, np.float32)).size == 4  # one element for an empty array
    with pytest.raises(ValueError):
        _opencl.shared_buffer(q, np.zeros((4, 4), np.float32)[:, 1])


def test_read_back_needs_the_array_of_a_shared_buffer():
    if not _opencl.available():
        pytest.skip("no OpenCL device (PoCL not installed)")
    import numpy as np

    q = _opencl.get_queue()
    a = np.zeros(100, np.float32)
    buf = _opencl.shared_buffer(q, a, writable=True)
    if not _opencl.host_is_device(q):
        pytest.skip("not a CPU device: shared buffers are copies")
    with pytest.raises(ValueError, match="array it was made over"):
        _opencl.read_back(q, buf, np.zeros(100, np.float32))
    _opencl.read_back(q, buf, a[:10])  # a prefix is fine
