"""Benchmark: scalp.from_photos against the traced scalp region, on capture folders.

For each capture folder (e.g. the accuracy suite's ``out/accuracy/<case>/capture``, written by
``benchmarks/accuracy.py``), the true region is ``scalp.region`` of the capture's head and
traced ``scalp_boundary``; the found one is ``scalp.from_photos`` of its views and head.
Printed per capture: area-weighted IoU on the head surface (issue 16's target >= 0.85), the
same with the masks alone (no hairline floor) and with the floor alone (everything above it),
the found and true areas, and the node's time.

Run: ``python benchmarks/bench_scalp_photos.py out/accuracy/*/capture``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    from hairgraph.nodes.capture import load_capture
    from hairgraph.nodes.scalp import enclosed_faces, hairline_floor, photo_scalp_faces, region_iou
    from hairgraph.nodes.scalp._from_photos import _face_geometry

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("captures", nargs="+", type=Path, help="capture folders with a head and a scalp boundary")
    ap.add_argument("--floor-margin", type=float, default=0.0, help="scalp.from_photos' floor_margin (mm)")
    args = ap.parse_args(argv)
    print(f"{'capture':<40} {'IoU':>6} {'masks':>6} {'floor':>6} {'area mm2':>9} {'truth':>7} {'time s':>7}")
    ious = []
    for folder in args.captures:
        cap = load_capture(folder)
        truth = enclosed_faces(cap.head, cap.scalp_boundary)
        c, _, area = _face_geometry(cap.head)
        t = time.perf_counter()
        found, _, _ = photo_scalp_faces(cap, cap.head, floor_margin=args.floor_margin)
        dt = time.perf_counter() - t
        masks_only, _, _ = photo_scalp_faces(cap, cap.head, floor_margin=None)
        floor = hairline_floor(cap.landmarks, c)
        iou = region_iou(found, truth, area)
        ious.append(iou)
        fl = f"{region_iou(floor, truth, area):6.3f}" if floor is not None else f"{'-':>6}"
        name = str(folder)[-40:]
        print(f"{name:<40} {iou:6.3f} {region_iou(masks_only, truth, area):6.3f} {fl} "
              f"{area[found].sum():9.0f} {area[truth].sum():7.0f} {dt:7.2f}")
    print(f"mean IoU {np.mean(ious):.3f}, min {np.min(ious):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
