"""Benchmark: strand accuracy metrics on a full-size groom (23,000 strands x 300 points).

    python benchmarks/bench_eval.py [--strands 23000] [--points 300] [--repeat 3]

Prediction and truth are two different synthetic grooms of the same style (straight strands
from a hemispherical scalp, 1 mm apart along each strand). Prints medians of wall time and
of process CPU time (all threads), for the OpenCL grid matcher and, at a tenth of the size,
the NumPy/SciPy reference. Target (issue 8): 23,000 x 300 in under 30 s.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from hairgraph.nodes import _opencl
from hairgraph.nodes.eval import strand_metrics
from hairgraph.nodes.types import Strands


def groom(n_strands: int, n_points: int, seed: int) -> Strands:
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, np.pi / 2, n_strands)
    phi = rng.uniform(0, 2 * np.pi, n_strands)
    roots = 90.0 * np.c_[np.sin(theta) * np.cos(phi), np.cos(theta), np.sin(theta) * np.sin(phi)]
    d = np.c_[0.3 * np.cos(phi), -np.ones(n_strands), 0.3 * np.sin(phi)]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = roots[:, None, :] + np.arange(n_points)[None, :, None] * d[:, None, :]
    return Strands(pts.reshape(-1, 3).astype(np.float32), np.full(n_strands, n_points, np.int32),
                   np.arange(n_strands, dtype=np.int32), np.ones(n_strands, np.int32))


def timed(fn, repeat: int):
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strands", type=int, default=23_000)
    ap.add_argument("--points", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    pred, truth = groom(args.strands, args.points, 1), groom(args.strands, args.points, 0)
    strand_metrics(groom(50, 20, 1), groom(50, 20, 0))  # build the OpenCL program once
    print(f"{args.strands} strands x {args.points} points per side, medians of {args.repeat}")
    backends = ["opencl"] if _opencl.available() else []
    for backend in backends:
        wall, cpu, m = timed(lambda: strand_metrics(pred, truth, backend=backend), args.repeat)
        print(f"  strand_metrics ({backend}, all metrics)       wall {wall:6.1f} s   cpu {cpu:6.1f} s   "
              f"F1(3 mm, 30 deg) {m['thresholds'][1]['signed']['f1']:.3f}")
        wall, cpu, _ = timed(lambda: strand_metrics(pred, truth, backend=backend, region_metrics=False), args.repeat)
        print(f"  strand_metrics ({backend}, contract metrics)  wall {wall:6.1f} s   cpu {cpu:6.1f} s")
    small = max(args.strands // 10, 1)
    sp, st = groom(small, args.points, 1), groom(small, args.points, 0)
    for backend in backends + ["numpy"]:
        wall, cpu, _ = timed(lambda: strand_metrics(sp, st, backend=backend, region_metrics=False), args.repeat)
        print(f"  {small} strands, {backend:6s} contract metrics      wall {wall:6.1f} s   cpu {cpu:6.1f} s")


if __name__ == "__main__":
    main()
