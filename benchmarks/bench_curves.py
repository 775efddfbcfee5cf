"""Speed of ``strands.smooth`` and ``strands.resample`` on a groom of reconstruct.json's size.

    python benchmarks/bench_curves.py [--strands 23000] [--points 400] [--repeat 5]

The groom: ``--strands`` random-walk strands of 1 mm steps with lengths uniform in
[1, 2 x ``--points``] points (reconstruct.json's strands on the straight case average about
400 points, 9 M in all). Prints the median wall time of each node over ``--repeat`` runs and,
for ``strands.smooth``, of the formulation it replaced (interior points gathered by index,
``p[idx - 1]`` / ``p[idx + 1]``), measured in the same run, with the ratio; both give the same
bits (checked here and in tests/nodes/strands/test_curves.py).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from hairgraph.nodes.strands import resample, smooth
from hairgraph.nodes.types import Strands


def groom(n: int, points: int, seed: int = 0) -> Strands:
    rng = np.random.default_rng(seed)
    counts = rng.integers(1, 2 * points + 1, n).astype(np.int32)
    steps = rng.normal(size=(int(counts.sum()), 3))
    steps /= np.linalg.norm(steps, axis=1, keepdims=True)
    pts = np.cumsum(steps, axis=0).astype(np.float32)
    return Strands(pts, counts, np.arange(n, dtype=np.int32), np.ones(n, np.int32))


def smooth_gathered(strands: Strands, iterations: int = 5, strength: float = 0.5) -> np.ndarray:
    """strands.smooth v1's loop: the interior points gathered by index."""
    p = np.asarray(strands.points, np.float64).copy()
    off, counts = strands.offsets, np.asarray(strands.counts)
    first = np.zeros(len(p), bool)
    last = np.zeros(len(p), bool)
    first[off[:-1][counts > 0]] = True
    last[off[1:][counts > 0] - 1] = True
    idx = np.flatnonzero(~(first | last))
    for _ in range(iterations):
        for factor in (strength, -(strength + 0.03)):
            mid = 0.5 * (p[idx - 1] + p[idx + 1])
            p[idx] += factor * (mid - p[idx])
    return p.astype(np.float32)


def timed(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strands", type=int, default=23_000)
    ap.add_argument("--points", type=int, default=400, help="mean points per strand")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    s = groom(args.strands, args.points)
    print(f"{args.strands} strands, {len(s.points):,} points; load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    t_old, a = timed(lambda: smooth_gathered(s), args.repeat)
    t_new, b = timed(lambda: smooth(s), args.repeat)
    assert np.array_equal(a, b.points), "the two formulations differ"
    print(f"strands.smooth (5 iterations): {t_new:.2f} s against {t_old:.2f} s gathered ({t_old / t_new:.1f}x), same bits")
    t_res, _ = timed(lambda: resample(s, segment_length=1.0), args.repeat)
    print(f"strands.resample (1 mm): {t_res:.2f} s")


if __name__ == "__main__":
    main()
