"""The full seed graph (graphs/seed.json) on a synthetic capture: cold and fully cached.

    python benchmarks/bench_seed.py [--strands 23000] [--width 2592 --height 1944] [--repeat 3]

The capture (the paper's five views, default 2592 x 1944 and 23,000 strands) is made once by
``synthetic.head`` / ``synthetic.groom`` / ``synthetic.capture`` and written to a folder; then
the seed graph runs on that folder ``--repeat`` times with an empty cache (cold) and
``--repeat`` times on the cache the last cold run filled (fully cached). Prints the medians
of wall and CPU time, and the machine's load average (the machines are shared).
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
    args = ap.parse_args()
    hairgraph.load_plugins()
    with tempfile.TemporaryDirectory(prefix="hairgraph-bench-seed-") as tmp:
        tmp = pathlib.Path(tmp)
        capture_dir = tmp / "capture"
        print(f"making the capture: {args.strands} strands, 5 x {args.width} x {args.height} ...", flush=True)
        make_capture(capture_dir, args.strands, args.width, args.height)
        inputs = {"capture": str(capture_dir), "strands": args.strands}

        def run(cache):
            hairgraph.execute(ROOT / "graphs" / "seed.json", inputs=inputs, out_dir=tmp / "out", cache=cache,
                              jobs=args.jobs).raise_for_error()

        cold, cached = [], []
        for i in range(args.repeat):
            cache = hairgraph.Cache(tmp / f"cache{i}")
            cold.append(timed(lambda: run(cache)))
        for _ in range(args.repeat):
            cached.append(timed(lambda: run(cache)))
    load = os.getloadavg()[0]
    for name, runs in (("cold", cold), ("fully cached", cached)):
        print(f"seed graph {name:13s}: median wall {statistics.median(r[0] for r in runs):7.2f} s, "
              f"median CPU {statistics.median(r[1] for r in runs):7.2f} s  ({args.repeat} runs)")
    print(f"load average at the end: {load:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
