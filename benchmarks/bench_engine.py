"""Engine benchmarks: scheduler overhead per node, cached re-runs, hashing throughput.

Run: ``python benchmarks/bench_engine.py [--nodes 1000] [--repeat 5] [--gib 1]``. Prints
medians. Targets (issue 2): < 1 ms per node cold on a 1,000-node graph of trivial nodes,
a fully cached re-run < 0.5 s, content hashing >= 1 GB/s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np

import hairgraph
from hairgraph import Context, execute, load_graph, node


@node("bench.const", version=1)
def bench_const(*, value: float = 1.0, ctx: Context) -> float:
    """A constant."""
    return value


@node("bench.add", version=1)
def bench_add(a: float, b: float | None = None, *, ctx: Context) -> float:
    """a + b."""
    return a + (b or 0.0)


def trivial_graph(n: int, seed: int = 0) -> hairgraph.Graph:
    """n trivial nodes: 10 constants, the rest each adding the previous node and a random
    earlier one (so the last node needs all of them)."""
    rng = np.random.default_rng(seed)
    nodes = {f"n{i}": {"type": "bench.const", "params": {"value": float(i)}} for i in range(10)}
    for i in range(10, n):
        a, b = i - 1, rng.integers(0, i)
        nodes[f"n{i}"] = {"type": "bench.add", "inputs": {"a": f"n{a}.out", "b": f"n{b}.out"}}
    return load_graph({"format": "hairgraph/1", "nodes": nodes, "outputs": {"last": f"n{n - 1}.out"}})


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_scheduler(n: int, repeat: int, jobs: int | None) -> None:
    g = trivial_graph(n)
    with tempfile.TemporaryDirectory() as tmp:
        counter = iter(range(10**6))

        def cold() -> None:
            execute(g, cache=os.path.join(tmp, f"cold{next(counter)}"), jobs=jobs)

        t_cold = median_time(cold, repeat)
        t_nocache = median_time(lambda: execute(g, cache=None, jobs=jobs), repeat)
        warm = os.path.join(tmp, "warm")
        execute(g, cache=warm, jobs=jobs)
        t_cached = median_time(lambda: execute(g, cache=warm, jobs=jobs), repeat)
        r = execute(g, cache=warm, jobs=jobs)
        assert all(v["cache_hit"] for v in r.report["nodes"].values())
    print(f"scheduler, {n} trivial nodes, jobs={jobs or os.cpu_count()} (median of {repeat}):")
    print(f"  cold, with cache     {t_cold:8.3f} s   {1000 * t_cold / n:6.3f} ms/node   (target < 1 ms/node)")
    print(f"  cold, no cache       {t_nocache:8.3f} s   {1000 * t_nocache / n:6.3f} ms/node")
    print(f"  fully cached re-run  {t_cached:8.3f} s   {1000 * t_cached / n:6.3f} ms/node   (target < 0.5 s)")
    print(f"  cold / cached ratio  {t_cold / t_cached:8.1f}")


def bench_hashing(gib: float, repeat: int) -> None:
    nbytes = int(gib * (1 << 30))
    array = np.random.default_rng(0).integers(0, 255, nbytes, dtype=np.uint8).view(np.uint8)
    t_hash = median_time(lambda: hairgraph.content_hash(array), repeat)
    target = np.empty_like(array)
    t_copy = median_time(lambda: np.copyto(target, array), repeat)
    print(f"hashing a {gib:g} GiB array (median of {repeat}):")
    print(f"  content_hash   {t_hash:7.3f} s   {nbytes / t_hash / 1e9:6.2f} GB/s   (target >= 1 GB/s)")
    print(f"  memcpy (ref.)  {t_copy:7.3f} s   {nbytes / t_copy / 1e9:6.2f} GB/s   hash/memcpy time ratio "
          f"{t_hash / t_copy:.2f}")
    small = array[: 64 << 20]
    t_dump = median_time(lambda: hairgraph.dump(small), repeat)
    print(f"  dump (64 MiB)  {t_dump:7.3f} s   {small.nbytes / t_dump / 1e9:6.2f} GB/s")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nodes", type=int, default=1000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--gib", type=float, default=1.0)
    p.add_argument("--jobs", type=int, default=None)
    args = p.parse_args(argv)
    print(f"hairgraph {hairgraph.__version__}, Python {sys.version.split()[0]}, {os.cpu_count()} CPUs")
    bench_scheduler(args.nodes, args.repeat, args.jobs)
    bench_hashing(args.gib, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
