"""Shipped reconstruction graphs (graphs/seed.json, graphs/reconstruct.json) on a synthetic capture: cold and fully cached.

    python benchmarks/bench_seed.py [--graphs seed,reconstruct] [--strands 23000] [--width 2592 --height 1944]
                                    [--repeat 3]

The capture (the paper's five views, default 2592 x 1944 and 23,000 strands) is made once by
``synthetic.head`` / ``synthetic.groom`` / ``synthetic.capture`` and written to a folder; then
each graph runs on that folder ``--repeat`` times with an empty cache (cold) and
``--repeat`` times on the cache the last cold run filled (fully cached), the graphs' cold runs
interleaved so that they share the machine's state. Prints the medians of wall and CPU time
per graph, the ratio of each graph's cold median to the first's, and the machine's load
average (the machines are shared).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import tempfile
import time

import hairgraph

ROOT = pathlib.Path(__file__).resolve().parents[1]


def make_capture(folder: pathlib.Path, strands: int, width: int, height: int) -> None:
    from hairgraph.nodes.synthetic import capture, groom, head

    h = head()
    g = groom(h.head, count=strands)
    files = capture(h.head, g.strands, g.parting, width=width, height=height, folder="").files
    for name, data in files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strands", type=int, default=23_000)
    ap.add_argument("--width", type=int, default=2592)
    ap.add_argument("--height", type=int, default=1944)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--graphs", default="seed,reconstruct",
                    help="comma-separated graph names in graphs/ (default: seed,reconstruct)")
    args = ap.parse_args()
    names = [n.strip() for n in args.graphs.split(",") if n.strip()]
    missing = [n for n in names if not (ROOT / "graphs" / f"{n}.json").is_file()]
    if missing or not names:
        print(f"error: no graphs/NAME.json for {missing or args.graphs!r}", file=sys.stderr)
        return 2
    hairgraph.load_plugins()
    with tempfile.TemporaryDirectory(prefix="hairgraph-bench-seed-") as tmp:
        tmp = pathlib.Path(tmp)
        capture_dir = tmp / "capture"
        print(f"making the capture: {args.strands} strands, 5 x {args.width} x {args.height} ...", flush=True)
        make_capture(capture_dir, args.strands, args.width, args.height)
        inputs = {"capture": str(capture_dir), "strands": args.strands}

        def run(name, cache):
            hairgraph.execute(ROOT / "graphs" / f"{name}.json", inputs=inputs, out_dir=tmp / "out" / name,
                              cache=cache, jobs=args.jobs).raise_for_error()

        cold = {n: [] for n in names}
        cached = {n: [] for n in names}
        last = {}
        for i in range(args.repeat):
            for name in names:
                last[name] = hairgraph.Cache(tmp / f"cache-{name}-{i}")
                cold[name].append(timed(lambda: run(name, last[name])))
        for _ in range(args.repeat):
            for name in names:
                cached[name].append(timed(lambda: run(name, last[name])))
    load = os.getloadavg()[0]
    first = statistics.median(r[0] for r in cold[names[0]])
    for name in names:
        for kind, runs in (("cold", cold[name]), ("fully cached", cached[name])):
            wall = statistics.median(r[0] for r in runs)
            ratio = f", {wall / first:.2f}x {names[0]}'s cold" if kind == "cold" and name != names[0] else ""
            print(f"{name:12s} {kind:13s}: median wall {wall:7.2f} s, "
                  f"median CPU {statistics.median(r[1] for r in runs):7.2f} s  ({args.repeat} runs{ratio})")
    print(f"load average at the end: {load:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
