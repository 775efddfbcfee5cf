"""Benchmark: how well each shell reconstruction recovers a known hair shell from traces.

Traces on an ellipsoidal cap (80 x 105 x 95 mm semi-axes, hairline high at the forehead,
low at the nape), 1 cm apart: meridians from the crown to the rim, or horizontal sections;
points 1 mm apart along them, with 0 to 1 mm of Gaussian scanner noise. For both methods it prints the
distance from the rebuilt surface to the true one and back (mean and 95th percentile, mm;
targets: mean < 1, p95 < 3) and the median wall and CPU time of a reconstruction. Run: ``python benchmarks/bench_shell.py``.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from hairgraph.nodes.shell import reconstruct_shell
from hairgraph.nodes.shell._reference import ellipsoid_cap, surface_distances


def main(repeats: int = 3) -> None:
    print(f"{'traces':<9}  {'noise':>5}  {'method':<8}  {'rebuilt->true mean/p95':>22}  "
          f"{'true->rebuilt mean/p95':>22}  {'wall s':>8}  {'CPU s':>8}")
    for layout, noise in [("meridians", 0.0), ("meridians", 0.3), ("meridians", 0.5), ("meridians", 1.0),
                          ("sections", 0.0), ("sections", 0.5)]:
        truth, traces = ellipsoid_cap(spacing=10.0, step=1.0, noise=noise, seed=0, layout=layout)
        for method in ("poisson", "sections"):
            times, cpu = [], []
            for _ in range(repeats):
                t, c = time.perf_counter(), time.process_time()
                shell = reconstruct_shell(traces, method=method)
                times.append(time.perf_counter() - t)
                cpu.append(time.process_time() - c)
            a, b = surface_distances(shell, truth, count=20000)
            print(f"{layout:<9}  {noise:5.1f}  {method:<8}  {a.mean():10.3f} /{np.percentile(a, 95):7.3f}    "
                  f"{b.mean():10.3f} /{np.percentile(b, 95):7.3f}    {statistics.median(times):8.2f}"
                  f"  {statistics.median(cpu):8.2f}")


if __name__ == "__main__":
    main()
