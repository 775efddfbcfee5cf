"""Engine benchmarks: scheduler overhead per node, cached re-runs, hashing throughput,
cache codecs, the demo's cache size and warm runs against a baseline engine.

Run: ``python benchmarks/bench_engine.py [--nodes 1000] [--repeat 5] [--gib 1]``. Prints
medians. Targets (issue 2): < 1 ms per node cold on a 1,000-node graph of trivial nodes,
a fully cached re-run < 0.5 s, content hashing >= 1 GB/s.

``--baseline REV`` also runs the scheduler benchmark on the engine of git revision REV
(checked out into a temporary worktree, with REV's node library), alternating the two
engines ``--repeat`` times, and prints both medians and their ratio. ``--also REV2``
(repeatable) adds more revisions to that alternation (say, the commit before a change
beside the one a target is set against).

``--codecs`` compresses a mostly empty flow field (5 % of its voxels set, like a hair
region's) with the candidate cache codecs and prints sizes and speeds.

``--demo`` runs ``graphs/demo.json`` at reduced size (``--demo-input NAME=VALUE`` to
change it; default 2,000 strands and follicles, 648 x 486 photographs, 1 mm voxels)
into a fresh cache per variant: this engine, this engine with compression off
(``HAIRGRAPH_CACHE_COMPRESS=0``, the codec's own effect) and, with ``--baseline REV``,
REV's engine and node library: the cold run's time, the cache's size on disk (per node
type), fully cached (warm) runs alternated ``--demo-repeat`` times, reading back every
cache object, and which written files differ.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import pathlib
import shutil
import statistics
import subprocess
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


ROOT = pathlib.Path(__file__).resolve().parents[1]


def scheduler_times(n: int, repeat: int, jobs: int | None) -> dict[str, float]:
    """Medians (s) of cold with a cache, cold without, and fully cached runs of ``n`` nodes."""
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
    return {"cold": t_cold, "nocache": t_nocache, "cached": t_cached}


@contextlib.contextmanager
def baseline_engine(rev: str | None):
    """A temporary git worktree of ``rev`` (None: nothing); yields its path."""
    if rev is None:
        yield None
        return
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="hairgraph-baseline-"))
    path = tmp / "engine"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(path), rev], check=True)
    # its own node library as hairgraph.nodes (found before this checkout's editable mapping)
    (path / "hairgraph" / "nodes").symlink_to(path / "nodes", target_is_directory=True)
    try:
        yield path
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(path)], check=False)
        shutil.rmtree(tmp, ignore_errors=True)


def engine_env(engine: pathlib.Path | None) -> dict[str, str]:
    """The environment of a child process that imports the engine (and node library) at
    ``engine`` (None: this checkout's)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(engine or ROOT), env.get("PYTHONPATH", "")])
    env["HAIRGRAPH_BENCH_ENGINE"] = str(engine or ROOT)
    return env


def scheduler_child(engine: pathlib.Path | None, n: int, jobs: int | None) -> dict[str, float]:
    cmd = [sys.executable, str(pathlib.Path(__file__).resolve()), "--scheduler-json", "--nodes", str(n), "--repeat", "1"]
    if jobs:
        cmd += ["--jobs", str(jobs)]
    out = subprocess.run(cmd, env=engine_env(engine), capture_output=True, text=True, check=True,
                         cwd=tempfile.gettempdir())
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_scheduler_against(engines: dict[str, pathlib.Path], n: int, repeat: int, jobs: int | None) -> None:
    """The scheduler benchmark in child processes, alternating this engine with each of
    ``engines`` (label -> worktree; the first is the baseline); medians and the ratios of
    this engine to each."""
    runs: dict[str, list[dict[str, float]]] = {label: [] for label in [*engines, "current"]}
    for _ in range(repeat):  # alternated, so that load from other work hits all alike
        for label, path in engines.items():
            runs[label].append(scheduler_child(path, n, jobs))
        runs["current"].append(scheduler_child(None, n, jobs))
    labels = list(runs)
    others = labels[:-1]
    print(f"scheduler, {n} trivial nodes, this engine against {', '.join(others)} "
          f"(median of {repeat} alternated child runs):")
    print(f"  {'':22}" + "".join(f"{label[:10]:>11}" for label in labels)
          + "".join(f"{'/' + label[:9]:>11}" for label in others))
    for what, label, scale, unit in (("cold", "cold, with cache", 1, "s"), ("nocache", "cold, no cache", 1, "s"),
                                     ("cached", "fully cached re-run", 1, "s"),
                                     ("cold", "cold ms/node", 1000 / n, " "),
                                     ("nocache", "nocache ms/node", 1000 / n, " ")):
        med = {lab: statistics.median(r[what] for r in runs[lab]) * scale for lab in labels}
        print(f"  {label:<22}" + "".join(f"{med[lab]:10.3f}{unit}" for lab in labels)
              + "".join(f"{med['current'] / med[lab]:11.3f}" for lab in others))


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


def sparse_field(shape: tuple[int, int, int] = (240, 240, 300), fraction: float = 0.05) -> np.ndarray:
    """A flow-field-like array: unit vectors in ``fraction`` of the voxels, zeros elsewhere."""
    rng = np.random.default_rng(0)
    out = np.zeros((*shape, 3), np.float32)
    mask = rng.random(shape) < fraction
    v = rng.standard_normal((int(mask.sum()), 3)).astype(np.float32)
    out[mask] = v / np.linalg.norm(v, axis=1, keepdims=True)
    return out


def bench_codecs(repeat: int) -> None:
    import zstandard

    data = hairgraph.dump(sparse_field())
    codecs = {f"zstd {lvl}": (zstandard.ZstdCompressor(level=lvl).compress, zstandard.ZstdDecompressor().decompress)
              for lvl in (-3, 1, 3, 9)}
    try:
        import lz4.frame

        codecs["lz4"] = (lz4.frame.compress, lz4.frame.decompress)
    except ImportError:
        pass
    try:
        import blosc2

        codecs["blosc2 zstd 1 shuffle"] = (
            lambda d: blosc2.compress(d, typesize=4, clevel=1, codec=blosc2.Codec.ZSTD), blosc2.decompress)
    except ImportError:
        pass
    t_copy = median_time(lambda: bytes(bytearray(data)), repeat)
    print(f"cache codecs on a mostly empty flow field ({len(data) / 1e6:.0f} MB, 5 % of voxels set; "
          f"median of {repeat}; copying it takes {t_copy:.3f} s):")
    print(f"  {'codec':<24}{'ratio':>8}{'compress':>12}{'decompress':>12}")
    for name, (comp, decomp) in codecs.items():
        packed = comp(data)
        assert bytes(decomp(packed)) == data
        tc = median_time(lambda: comp(data), repeat)
        td = median_time(lambda: decomp(packed), repeat)
        print(f"  {name:<24}{len(data) / len(packed):7.1f}x{len(data) / tc / 1e9:9.2f} GB/s{len(data) / td / 1e9:9.2f} GB/s")


DEMO_INPUTS = {"strands": "2000", "follicles": "2000", "width": "648", "height": "486"}


def demo_run(engine: pathlib.Path | None, cache: pathlib.Path, out: pathlib.Path, inputs: dict[str, str],
             env: dict[str, str] | None = None) -> float:
    cmd = [sys.executable, "-m", "hairgraph", "execute", str(ROOT / "graphs" / "demo.json"), "--cache", str(cache),
           "--out", str(out), "--quiet"]
    for k, v in inputs.items():
        cmd += ["--input", f"{k}={v}"]
    t0 = time.perf_counter()
    # not from ROOT: `python -m` puts the current folder first on sys.path, before PYTHONPATH
    proc = subprocess.run(cmd, env={**engine_env(engine), **(env or {})}, capture_output=True, text=True,
                          cwd=cache.parent)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"demo run failed ({engine or 'current'}):\n{proc.stderr[-3000:]}")
    return seconds


def read_all_objects(cache: pathlib.Path) -> float:
    """Seconds to read and verify every object of a cache (raw or compressed)."""
    from hairgraph import Cache

    c = Cache(cache)
    oids = [p.name for p in c.objects.glob("*/*")]
    t0 = time.perf_counter()
    for oid in oids:
        assert c.get_object(oid) is not None
    return time.perf_counter() - t0


def manifest(out: pathlib.Path) -> dict[str, str]:
    doc = json.loads((out / ".hairgraph-outputs.json").read_text())
    files = doc.get("files", doc)
    return {k: (v if isinstance(v, str) else json.dumps(v, sort_keys=True)) for k, v in files.items()}


def bench_demo(baseline: pathlib.Path | None, rev: str | None, inputs: dict[str, str], repeat: int) -> None:
    """The reduced demo with each variant: REV's engine and node library (with
    ``--baseline``), this engine with cache compression off (``HAIRGRAPH_CACHE_COMPRESS=0``:
    the same node library, so the codec's own effect), and this engine as it is."""
    from hairgraph import Cache
    from hairgraph._cache import format_size

    variants: dict[str, tuple[pathlib.Path | None, dict[str, str]]] = {}
    if baseline is not None:
        variants["baseline"] = (baseline, {})
    variants["uncompressed"] = (None, {"HAIRGRAPH_CACHE_COMPRESS": "0"})
    variants["current"] = (None, {})
    with tempfile.TemporaryDirectory(prefix="hairgraph-bench-demo-") as tmp:
        root = pathlib.Path(tmp)
        cold: dict[str, float] = {}
        warm: dict[str, list[float]] = {n: [] for n in variants}
        read: dict[str, list[float]] = {n: [] for n in variants}
        for name, (engine, env) in variants.items():
            cold[name] = demo_run(engine, root / f"cache-{name}", root / f"out-{name}", inputs, env)
        infos = {n: Cache(root / f"cache-{n}").info(by_node=True) for n in variants}
        for _ in range(repeat):  # alternated, so that load from other work hits all alike
            for name, (engine, env) in variants.items():
                warm[name].append(demo_run(engine, root / f"cache-{name}", root / f"out-{name}", inputs, env))
                read[name].append(read_all_objects(root / f"cache-{name}"))
        files = {n: manifest(root / f"out-{n}") for n in variants}
    desc = ", ".join(f"{k}={v}" for k, v in inputs.items())
    names = list(variants)
    print(f"demo ({desc}){'; baseline ' + rev if rev else ''}; warm and read: median of {repeat}, alternated; "
          f"ratios current / each other variant:")
    print(f"  {'':30}" + "".join(f"{n:>14}" for n in names) + "".join(f"{'/' + n[:6]:>10}" for n in names[:-1]))

    def row(label: str, values: dict[str, float], fmt) -> None:
        print(f"  {label:<30}" + "".join(f"{fmt(values[n]):>14}" for n in names)
              + "".join(f"{values['current'] / values[n]:10.3f}" for n in names[:-1]))

    row("cold run", cold, lambda v: f"{v:.1f} s")
    row("cache size on disk", {n: infos[n]["bytes"] for n in names}, format_size)
    row("warm (fully cached) run", {n: statistics.median(v) for n, v in warm.items()}, lambda v: f"{v:.2f} s")
    row("read + verify every object", {n: statistics.median(v) for n, v in read.items()}, lambda v: f"{v:.2f} s")
    for n in names[:-1]:
        differ = sorted(k for k in set(files[n]) | set(files["current"]) if files[n].get(k) != files["current"].get(k))
        print(f"  files written by {n} and current: " + ("the same" if not differ else
                                                          f"{len(differ)} differ: {', '.join(differ[:6])}"))
    print("  largest node types in the cache (" + " / ".join(names) + "):")
    for node_type in list(infos["current"]["by_node"])[:6]:
        print(f"    {node_type:<28}" + "".join(
            f"{format_size(infos[n]['by_node'].get(node_type, {}).get('bytes', 0)):>12}" for n in names))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nodes", type=int, default=1000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--gib", type=float, default=1.0)
    p.add_argument("--jobs", type=int, default=None)
    p.add_argument("--baseline", metavar="REV", default=None, help="compare with the engine of this git revision")
    p.add_argument("--also", metavar="REV", action="append", default=[],
                   help="with --baseline: the scheduler benchmark also alternates the engine of this revision")
    p.add_argument("--codecs", action="store_true", help="measure the cache codecs")
    p.add_argument("--demo", action="store_true", help="the reduced demo's cache size and warm runs")
    p.add_argument("--demo-input", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--demo-repeat", type=int, default=3)
    p.add_argument("--only", action="store_true", help="only the benchmarks asked for (--codecs, --demo)")
    p.add_argument("--scheduler-json", action="store_true", help=argparse.SUPPRESS)  # a child of --baseline
    args = p.parse_args(argv)
    if args.scheduler_json:
        want = os.environ.get("HAIRGRAPH_BENCH_ENGINE")
        got = pathlib.Path(hairgraph.__file__).resolve().parents[1]
        if want and pathlib.Path(want).resolve() != got:
            raise SystemExit(f"the child imported the engine at {got}, not {want}")
        print(json.dumps(scheduler_times(args.nodes, args.repeat, args.jobs)))
        return 0
    print(f"hairgraph {hairgraph.__version__}, Python {sys.version.split()[0]}, {os.cpu_count()} CPUs")
    with contextlib.ExitStack() as stack:
        baseline = stack.enter_context(baseline_engine(args.baseline))
        if not args.only:
            if baseline is not None:
                engines = {args.baseline: baseline}
                engines.update({rev: stack.enter_context(baseline_engine(rev)) for rev in args.also})
                bench_scheduler_against(engines, args.nodes, args.repeat, args.jobs)
            else:
                bench_scheduler(args.nodes, args.repeat, args.jobs)
            bench_hashing(args.gib, args.repeat)
        if args.codecs:
            bench_codecs(args.repeat)
        if args.demo:
            inputs = dict(DEMO_INPUTS)
            inputs.update(dict(a.split("=", 1) for a in args.demo_input))
            bench_demo(baseline, args.baseline, inputs, args.demo_repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
