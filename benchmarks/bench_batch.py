"""Batch throughput: one reconstruction graph over 8 reduced synthetic captures, on the
local executor (threads) and on a Dask ``LocalCluster`` (worker processes), no cache.

    python benchmarks/bench_batch.py [--captures 8] [--repeats 3] [--workers N]

The captures are made once by ``graphs/demo.json`` at reduced size (different seeds) and
kept, with their cache, in ``$TMPDIR/hairgraph-bench-batch``. Each executor first runs the
batch once untimed (imports, OpenCL kernel builds in every process), then ``--repeats``
timed runs; the medians and their ratio are printed, with the cluster's start-up time.
Both use ``run_batch``'s default concurrency: on the local executor one capture at a time
(its threads serve that capture's nodes; pymeshlab and USD are not thread-safe), on the
cluster one capture per worker process.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

RECONSTRUCTION = {
    "format": "hairgraph/1",
    "description": "Capture folder to USD groom, at benchmark size.",
    "inputs": {"capture": {"type": "folder"}},
    "nodes": {
        "load": {"type": "capture.load", "params": {"path": "$inputs.capture"}},
        "shell": {"type": "shell.from_traces", "inputs": {"capture": "load.capture"}},
        "strokes": {"type": "image.strokes", "inputs": {"capture": "load.capture", "shell": "shell.out"},
                    "params": {"debug": False}},
        "oriented": {"type": "flow.orient_strokes",
                     "inputs": {"strokes": "strokes.strokes", "capture": "load.capture", "shell": "shell.out"}},
        "samples": {"type": "flow.lift_to_shell",
                    "inputs": {"strokes": "oriented.out", "capture": "load.capture", "shell": "shell.out"}},
        "scalp": {"type": "scalp.region", "inputs": {"head": "load.head", "boundary": "load.scalp_boundary"}},
        "grid": {"type": "voxels.hair_region", "inputs": {"head": "load.head", "shell": "shell.out",
                                                          "scalp": "scalp.out"}, "params": {"edge": 3.0}},
        "surface": {"type": "flow.surface_voxels", "inputs": {"samples": "samples.out", "grid": "grid.out"}},
        "field": {"type": "flow.propagate_inward", "inputs": {"field": "surface.out"}},
        "parting": {"type": "follicles.parting", "inputs": {"capture": "load.capture", "head": "load.head"}},
        "hcp": {"type": "follicles.hcp", "inputs": {"region": "scalp.out"}, "params": {"count": 1000}},
        "layers": {"type": "follicles.layers",
                   "inputs": {"follicles": "hcp.out", "parting": "parting.out", "grid": "grid.out"}},
        "grow": {"type": "strands.grow", "inputs": {"field": "field.out", "follicles": "layers.out"},
                 "params": {"step": 2.0}},
        "usd": {"type": "usd.export_groom",
                "inputs": {"strands": "grow.out", "head": "load.head", "follicles": "layers.out"}},
    },
    "outputs": {"usd": "usd.out"},
}


def make_captures(folder: pathlib.Path, count: int) -> list[pathlib.Path]:
    """``count`` reduced demo captures (seeds 0..count-1), made once and kept."""
    from hairgraph import execute

    inputs = {"strands": 800, "width": 256, "height": 192}
    overrides = {"head.resolution": 4.0, "head.triangles": 4000, "groom.points": 32, "capture.backend": "numpy"}
    todo = [s for s in range(count) if not (folder / f"cap{s}" / "capture" / "capture.json").is_file()]
    if todo:
        print(f"making {len(todo)} capture(s) in {folder} (once)", file=sys.stderr, flush=True)
        for s in todo:  # one at a time: pymeshlab (decimation) is not thread-safe
            execute(ROOT / "graphs" / "demo.json", {**inputs, "seed": s}, overrides, out_dir=folder / f"cap{s}",
                    cache=folder / "cache", outputs=["capture_folder"])
    return [folder / f"cap{s}" / "capture" for s in range(count)]


def time_batch(captures, executor, out: pathlib.Path, repeats: int) -> list[float]:
    from hairgraph._batch import run_batch

    times = []
    for i in range(repeats + 1):  # the first is the warm-up
        t = time.perf_counter()
        result = run_batch(RECONSTRUCTION, captures, out_dir=out, cache=None, executor=executor)
        seconds = time.perf_counter() - t
        if not result.ok:
            raise SystemExit("batch failed: " + "; ".join(f"{c.name}: {c.error}" for c in result.failed))
        if i:
            times.append(seconds)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--captures", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="local threads and Dask worker processes (default: the CPU count)")
    args = parser.parse_args()

    from hairgraph import LocalExecutor, load_plugins
    from hairgraph._dask import DaskExecutor

    load_plugins()
    data = pathlib.Path(tempfile.gettempdir()) / "hairgraph-bench-batch"
    captures = make_captures(data, args.captures)
    with tempfile.TemporaryDirectory(prefix="hairgraph-bench-batch-out-") as tmp:
        with LocalExecutor(args.workers) as ex:
            local = time_batch(captures, ex, pathlib.Path(tmp) / "local", args.repeats)
        t = time.perf_counter()
        with DaskExecutor(workers=args.workers) as ex:
            startup = time.perf_counter() - t
            dask = time_batch(captures, ex, pathlib.Path(tmp) / "dask", args.repeats)
    lm, dm = statistics.median(local), statistics.median(dask)
    print(f"batch of {args.captures} captures ({len(RECONSTRUCTION['nodes'])} nodes each, no cache), "
          f"{args.workers} worker(s), median of {args.repeats} after a warm-up run")
    print(f"  local executor ({args.workers} threads, 1 capture at a time): {lm:7.2f} s "
          f"({lm / args.captures:.2f} s per capture)")
    print(f"  Dask LocalCluster ({args.workers} processes, {args.workers} at a time): {dm:7.2f} s "
          f"({dm / args.captures:.2f} s per capture)")
    print(f"  ratio Dask / local: {dm / lm:.2f}   (local / Dask speed-up: {lm / dm:.2f}x)")
    print(f"  LocalCluster start-up: {startup:.2f} s (not in the medians)")


if __name__ == "__main__":
    main()
