"""Benchmark: follicles.find_parting against the capture's own parting, on capture folders.

For each capture folder (e.g. the accuracy suite's ``out/accuracy/<case>/capture``, written by
``benchmarks/accuracy.py``), the true parting is the capture's parting stroke lifted onto its
head (``follicles.parting``; a synthetic capture's stroke is the true 3D parting projected into
the top view, so this is that parting to within a pixel); the found one is
``follicles.find_parting`` of the capture and its head alone (scalp region from the photographs,
orientation from the top photograph). Printed per capture: the symmetric mean distance
(issue 16's target: within 5 mm), found -> true and true -> found means, the larger maximum,
the found and true lengths, the confidence, what was returned (line / whorl) and the median
time of ``--repeat`` runs.

Run: ``python benchmarks/bench_find_parting.py out/accuracy/*/capture [--repeat 3]``
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    from hairgraph.nodes.capture import load_capture
    from hairgraph.nodes.follicles import lift_stroke
    from hairgraph.nodes.follicles._find_parting import find_parting, polyline_distances

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("captures", nargs="+", type=Path, help="capture folders with a head and a parting stroke")
    ap.add_argument("--repeat", type=int, default=3, help="runs per capture for the median time")
    args = ap.parse_args(argv)
    log = logging.getLogger("bench_find_parting")
    print(f"{'capture':<40} {'mean':>6} {'f->t':>6} {'t->f':>6} {'max':>6} {'len':>6} {'true':>6} "
          f"{'conf':>5} {'kind':>6} {'time s':>7}")
    means = []
    for folder in args.captures:
        cap = load_capture(folder)
        truth = lift_stroke(cap.head, cap.view(cap.parting_view).camera, cap.parting_stroke)
        times = []
        for _ in range(max(args.repeat, 1)):
            t = time.perf_counter()
            fit = find_parting(cap, cap.head, log=log)
            times.append(time.perf_counter() - t)
        d = polyline_distances(fit.points, truth)
        means.append(d["mean"])
        length = float(np.linalg.norm(np.diff(fit.points, axis=0), axis=1).sum())
        true_len = float(np.linalg.norm(np.diff(truth, axis=0), axis=1).sum())
        name = str(folder)[-40:]
        print(f"{name:<40} {d['mean']:6.2f} {d['found_to_true_mean']:6.2f} {d['true_to_found_mean']:6.2f} "
              f"{d['max']:6.1f} {length:6.0f} {true_len:6.0f} {fit.confidence:5.2f} {fit.kind:>6} "
              f"{float(np.median(times)):7.2f}")
    print(f"mean of the symmetric means {np.mean(means):.2f} mm, worst {np.max(means):.2f} mm (target < 5)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
