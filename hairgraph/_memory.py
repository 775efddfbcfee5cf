"""The memory budget: large allocations are estimated before they are made.

An input inside its validated range can still ask for more memory than the machine has (a
small PNG declaring 30000 x 30000 pixels, a voxel edge of 0.25 mm, a billion follicles).
Without a check the process swaps, is killed by the kernel, or fails deep inside NumPy with
a ``MemoryError`` naming no input. Nodes therefore estimate each large allocation first and
call :func:`check_memory` (or ``ctx.check_memory``), which raises a :class:`NodeError`
naming the input, what was to be allocated and the estimate when it exceeds the budget.

The budget is, in order: :func:`set_memory_limit` (``--memory-limit SIZE`` on the command
line), the ``HAIRGRAPH_MEMORY_LIMIT`` environment variable (``8G``, ``512M``, bytes; child
processes and Dask workers started from this environment inherit it), else
:data:`DEFAULT_FRACTION` of the memory available to the process: physical memory, or less
where a cgroup (container) limit or an address-space rlimit says so.
"""

from __future__ import annotations

import os

from ._errors import HairgraphError, NodeError

__all__ = ["check_memory", "memory_limit", "set_memory_limit", "parse_size", "format_bytes", "DEFAULT_FRACTION",
           "MEMORY_LIMIT_ENV"]

#: the share of the available memory one allocation (estimate) may take by default
DEFAULT_FRACTION = 0.75
MEMORY_LIMIT_ENV = "HAIRGRAPH_MEMORY_LIMIT"

_limit: int | None = None


def parse_size(text: str | int) -> int:
    """``"8G"``, ``"512M"``, ``"1000000"`` -> bytes (as ``cache gc --max-size`` reads them)."""
    from ._cache import parse_size as _parse

    try:
        value = _parse(text)
    except ValueError as exc:
        raise HairgraphError(str(exc)) from None
    if value < 1:
        raise HairgraphError(f"{text!r}: a memory limit must be at least 1 byte")
    return value


def format_bytes(n: float) -> str:
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} EiB"  # pragma: no cover


def set_memory_limit(nbytes: int | str | None) -> None:
    """Set the budget for this process (None: back to the environment / the default)."""
    global _limit
    _limit = parse_size(nbytes) if isinstance(nbytes, str) else (None if nbytes is None else int(nbytes))


def _available() -> int:
    """Memory this process may use: physical memory, capped by a cgroup limit and RLIMIT_AS."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = 8 << 30
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(path) as f:
                text = f.read().strip()
            if text.isdigit() and 0 < int(text) < total:
                total = int(text)
        except OSError:
            pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY and 0 < soft < total:
            total = soft
    except (ImportError, ValueError, OSError):
        pass
    return int(total)


def memory_limit() -> int:
    """The budget in bytes (see the module docstring)."""
    if _limit is not None:
        return _limit
    env = os.environ.get(MEMORY_LIMIT_ENV)
    if env:
        return parse_size(env)
    return int(_available() * DEFAULT_FRACTION)


def check_memory(nbytes: float, *, what: str, input: str | None = None, node: str | None = None) -> None:
    """Raise :class:`NodeError` if an allocation of about ``nbytes`` exceeds the budget.

    Parameters
    ----------
    nbytes : float
        The estimate (a float: products of large dimensions may not fit 64 bits).
    what : str
        What would be allocated, for the message (``"a voxel grid of 1200 x 1500 x 900"``).
    input : str, optional
        The input port or parameter that asks for it (``"edge"``).
    """
    limit = memory_limit()
    if not nbytes <= limit:  # NaN too
        raise NodeError(f"{what} needs about {format_bytes(nbytes)}, more than the memory budget of "
                        f"{format_bytes(limit)} (--memory-limit or {MEMORY_LIMIT_ENV} sets it)",
                        input=input, node=node)
