"""Speed of ``follicles.hcp``'s packing against the follicle count, on the synthetic scalp.

    python benchmarks/bench_follicles.py [--counts 23000,100000,200000,500000] [--repeat 3]
                                         [--whole-up-to 100000]

For each count the spacing that packs it on the synthetic head's scalp region (the node's
first guess, 2 area / (sqrt 3 count)) is packed with :func:`hcp_points`, which makes only the
lattice spheres near the scalp (``lattice_near``), and, up to ``--whole-up-to``, with the
formulation it replaced (the whole bounding box's lattice, queried sphere by sphere), in the
same run; both give the same follicles (checked here, and in tests/nodes/follicles). Prints the
median wall time per count, the ratio, and the exponent of time against count fitted over the
counts (log-log least squares).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import hairgraph
from hairgraph.nodes.follicles._hcp import _surface_samples, hcp_lattice, hcp_points, region_area
from hairgraph.nodes.scalp import closest_points
from hairgraph.nodes.follicles._surface import interpolate_normals
from hairgraph.nodes.types import SurfaceRegion


def hcp_points_whole(region: SurfaceRegion, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """hcp_points before lattice_near: the whole box's lattice, then the same filter."""
    from scipy.spatial import cKDTree

    mesh = region.mesh
    inside = np.asarray(region.faces, bool)
    tri = mesh.vertices[mesh.faces[inside]]
    lo, hi = tri.reshape(-1, 3).min(axis=0) - spacing, tri.reshape(-1, 3).max(axis=0) + spacing
    step = max(0.5 * spacing, 1e-3)
    lattice = hcp_lattice(lo, hi, spacing)
    touch = spacing / np.sqrt(6.0)
    samples = _surface_samples(tri, step)
    dist, _ = cKDTree(samples).query(lattice, distance_upper_bound=touch + step)
    near = lattice[np.isfinite(dist)]
    q, face, d = closest_points(mesh, near)
    keep = (d <= touch) & inside[face]
    return q[keep], interpolate_normals(mesh, face[keep], q[keep])


def timed(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--counts", default="23000,100000,200000,500000")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--whole-up-to", type=int, default=100000,
                    help="also time the whole-lattice formulation up to this count (0: never)")
    args = ap.parse_args()
    doc = {"format": "hairgraph/1", "nodes": {"head": {"type": "synthetic.head"}}, "outputs": {"head": "head.head"}}
    head = hairgraph.execute(doc).raise_for_error().outputs["head"]
    region = SurfaceRegion(mesh=head.mesh, faces=head.scalp_faces)
    area = region_area(region)
    print(f"follicles.hcp packing on the synthetic scalp ({area:.0f} mm2), median of {args.repeat}, "
          f"load average {os.getloadavg()[0]:.1f} at the start")
    print("| follicles | spacing mm | near the scalp s | whole box s | ratio |")
    print("|---|---|---|---|---|")
    counts, near_times = [], []
    for count in (int(c) for c in args.counts.split(",")):
        s = float(np.sqrt(2.0 * area / (np.sqrt(3.0) * count)))
        t_near, (pos, nrm) = timed(lambda: hcp_points(region, s), args.repeat)
        whole = ratio = "-"
        if count <= args.whole_up_to:
            t_whole, (pos_w, nrm_w) = timed(lambda: hcp_points_whole(region, s), args.repeat)
            if not (np.array_equal(pos, pos_w) and np.array_equal(nrm, nrm_w)):
                raise SystemExit(f"{count}: the two formulations pack different follicles")
            whole, ratio = f"{t_whole:.2f}", f"{t_whole / t_near:.2f}x"
        counts.append(len(pos))
        near_times.append(t_near)
        print(f"| {len(pos):,} | {s:.3f} | {t_near:.2f} | {whole} | {ratio} |", flush=True)
    if len(counts) > 1:
        slope = np.polyfit(np.log(counts), np.log(near_times), 1)[0]
        print(f"time ~ count^{slope:.2f} (near the scalp, {counts[0]:,} to {counts[-1]:,})")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
