"""Benchmark of the 2D paths on one 5 MP photograph (2592 x 1944, the paper's camera).

The photograph is synthesised: several thousand anti-aliased hair-like curves following a
flow that fans out from a parting above the head, over a darker background with sensor
noise, inside an elliptical hair mask. Timed (medians of ``--repeat`` runs):

- seed path: ``image.strokes`` (one-sided Prewitt, P-tile, Hilditch, eq 5, theta, tracing)
  without and with its debug pictures, and each stage alone;
- Gabor path: ``image.gabor_orientation`` with 32 orientations, then
  ``image.orientation_samples`` (the parting carried nowhere: one view).

Run: ``python benchmarks/bench_image.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from hairgraph.nodes.image import gabor_orientation, orientation_samples, strokes
from hairgraph.nodes.types import Camera, Capture, Image, View

W, H = 2592, 1944


def synth_photo(seed: int = 0, curves: int = 9000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RGB float32 H x W x 3 photo, bool hair mask and the parting stroke (2 points)."""
    import cv2

    rng = np.random.default_rng(seed)
    cx, cy, ax, ay = W / 2, H * 0.55, W * 0.36, H * 0.42
    mask = np.zeros((H, W), np.uint8)
    cv2.ellipse(mask, (int(cx), int(cy)), (int(ax), int(ay)), 0, 0, 360, 1, -1)
    parting = np.array([[cx - 150, cy - ay * 0.9], [cx + 150, cy - ay * 0.9]])
    img = np.full((H, W), 45, np.uint8)
    # start points inside the ellipse; every curve follows a direction fanning out from a
    # focus above the parting, with a slow per-curve bend
    r = np.sqrt(rng.random(curves))
    t = rng.random(curves) * 2 * np.pi
    p = np.stack([cx + ax * r * np.cos(t), cy + ay * r * np.sin(t)], axis=1)
    bend = rng.normal(0, 0.004, curves)
    steps = rng.integers(40, 160, curves)
    pts = [p.copy()]
    heading = None
    for k in range(int(steps.max())):
        d = p - np.array([cx, cy - ay * 1.6])
        a = np.arctan2(d[:, 1], d[:, 0]) + bend * k
        step = np.stack([np.cos(a), np.sin(a)], axis=1) * 2.5
        heading = step if heading is None else 0.7 * heading + 0.3 * step
        p = p + heading
        pts.append(p.copy())
    pts = np.stack(pts, axis=1)  # (curves, steps + 1, 2)
    shift = 4
    bright = rng.integers(90, 230, curves)
    for i in range(curves):
        poly = np.rint(pts[i, : steps[i]] * (1 << shift)).astype(np.int32)
        cv2.polylines(img, [poly], False, int(bright[i]), 1, cv2.LINE_AA, shift)
    photo = cv2.GaussianBlur(img.astype(np.float32) / 255.0, (0, 0), 0.6)
    photo += rng.normal(0, 0.015, photo.shape).astype(np.float32)
    rgb = np.clip(np.stack([photo * 1.0, photo * 0.85, photo * 0.7], axis=2), 0, 1).astype(np.float32)
    return rgb, mask > 0, parting


CPU: dict[str, float] = {}


def timed(fn, repeat: int, name: str = "") -> tuple[float, object]:
    """Median wall time of ``repeat`` calls (and, under ``name``, the median CPU time of the
    process: on a shared machine wall time grows with the other jobs, CPU time much less)."""
    times, cpu, out = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    if name:
        CPU[name] = statistics.median(cpu)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rgb, mask, parting = synth_photo()
    cam = Camera(np.array([[3000.0, 0, W / 2], [0, 3000.0, H / 2], [0, 0, 1]]), np.zeros(0), np.eye(3),
                 np.array([0, 0, 800.0]), W, H)
    cap = Capture((View("front", Image(rgb, "sRGB", "front.png"), cam, mask),), None, None, None, np.zeros((0, 3)),
                  "front", parting)
    full = Capture((View("front", Image(rgb, "sRGB", "front.png"), cam, np.ones((H, W), bool)),), None, None, None,
                   np.zeros((0, 3)), "front", parting)
    print(f"photo {W} x {H}, hair mask {mask.mean():.0%} of the frame; {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}; medians of {args.repeat} runs")

    from hairgraph.nodes.image._extract import remove_crossings, remove_small, trace_strokes
    from hairgraph.nodes.image._seed import binarize, edges_of
    from hairgraph.nodes.image._thin import hilditch, thin_opencv

    gray = cap.views[0].image.gray()
    rows = []
    t, e = timed(lambda: edges_of(gray, mask, tolerance=0.1, mask_margin=2), args.repeat)
    rows.append(("  prewitt_edges (eq 1-2, one-sided)", t))
    t, (b, _) = timed(lambda: binarize(e, fraction=0.5, threshold=None), args.repeat)
    rows.append(("  ptile_threshold (eq 3-4)", t))
    t, sk = timed(lambda: hilditch(b), args.repeat)
    rows.append(("  thin: hilditch", t))
    t_zs, _ = timed(lambda: thin_opencv(b, "zhang_suen"), args.repeat)
    rows.append(("  thin: zhang_suen (OpenCV, for comparison)", t_zs))
    t, sp = timed(lambda: remove_crossings(sk), args.repeat)
    rows.append(("  remove_crossings (eq 5)", t))
    t, kept = timed(lambda: remove_small(sp, 5), args.repeat)
    rows.append(("  remove_small_regions (theta = 5)", t))
    t, (pts, counts) = timed(lambda: trace_strokes(kept), args.repeat)
    rows.append(("  extract_strokes (tracing)", t))

    t_seed, st = timed(lambda: strokes(cap, debug=False), args.repeat, "seed")
    t_seed_dbg, _ = timed(lambda: strokes(cap, debug=True), args.repeat)
    t_seed_full, _ = timed(lambda: strokes(full, debug=False), args.repeat)
    t_gabor, om = timed(lambda: gabor_orientation(cap, orientations=32, debug=False), args.repeat, "gabor")
    t_samples, sm = timed(lambda: orientation_samples(om.orientation, cap, debug=False), args.repeat, "samples")
    t_gabor_full, _ = timed(lambda: gabor_orientation(full, orientations=32, debug=False), args.repeat)
    t_gabor_dbg, _ = timed(lambda: gabor_orientation(cap, orientations=32, debug=True), args.repeat)

    n_strokes = len(st.strokes.counts)
    print(f"seed path  image.strokes (no debug)            {t_seed:7.3f} s   target < 2 s   "
          f"({n_strokes} strokes, {int(st.strokes.counts.sum())} px, {b.sum()} binary px)")
    print(f"           image.strokes (with debug pictures) {t_seed_dbg:7.3f} s")
    print(f"           image.strokes, full-frame mask      {t_seed_full:7.3f} s")
    for name, tt in rows:
        print(f"{name:45s} {tt:7.3f} s")
    print(f"           Hilditch / Zhang-Suen time ratio    {rows[2][1] / t_zs:7.2f}")
    total = t_gabor + t_samples
    print(f"Gabor path gabor_orientation (32) + samples    {total:7.3f} s   target < 4 s   "
          f"({len(sm.samples.counts)} samples)")
    print(f"           gabor_orientation (32)              {t_gabor:7.3f} s")
    print(f"           orientation_samples                 {t_samples:7.3f} s")
    print(f"           gabor_orientation, full-frame mask  {t_gabor_full:7.3f} s")
    print(f"           gabor_orientation with debug        {t_gabor_dbg:7.3f} s")
    print(f"CPU time (all threads): seed path {CPU['seed']:.3f} s, Gabor path "
          f"{CPU['gabor'] + CPU['samples']:.3f} s; load average now {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
