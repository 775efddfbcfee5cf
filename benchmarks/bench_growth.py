"""Strand growth throughput (strands.grow, paper §6.2): strand-steps per second.

100,000 strands x 300 steps of 1 mm in one layer, in a spherical hair region (head r = 60 mm,
shell r = 90 mm, 1 mm voxels) with a flow around the vertical axis, so that every strand
takes all its steps. NumPy reference and OpenCL kernel (PoCL here) on the same inputs;
medians of several runs after a warm-up (kernel build), and their ratio. Each run is the
whole ``grow_layers`` call (grid upload, growth, marking the used voxels, read-back). On a
shared machine wall time counts other processes' load; the CPU seconds the process used
(NumPy and PoCL's threads) are printed beside it.

    python benchmarks/bench_growth.py [--strands N] [--steps S] [--repeat R]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from hairgraph.nodes import _opencl
from hairgraph.nodes.strands import grow_layers
from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_HEAD, FlowField, VoxelGrid


def spherical_field(r_head=60.0, r_shell=90.0, edge=1.0) -> FlowField:
    n = int(np.ceil(r_shell / edge)) + 3
    ax = (np.arange(-n, n + 1) * edge).astype(np.float32)
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    r = np.sqrt(x * x + y * y + z * z)
    hair = (r > r_head) & (r <= r_shell)
    labels = np.where(hair, VOXEL_HAIR, np.where(r <= r_head, VOXEL_HEAD, 0)).astype(np.uint8)
    inv = np.where(hair, 1.0 / np.maximum(r, 1e-6), 0).astype(np.float32)
    normals = np.stack([x * inv, y * inv, z * inv], axis=-1)
    rho = np.sqrt(x * x + z * z)
    irho = np.where(hair & (rho > 1e-3), 1.0 / np.maximum(rho, 1e-6), 0).astype(np.float32)
    vectors = np.stack([-z * irho, np.zeros_like(x), x * irho], axis=-1)  # around +Y
    grid = VoxelGrid(origin=np.full(3, -n * edge), edge=edge, labels=labels, normals=normals, center=np.zeros(3))
    return FlowField(grid=grid, vectors=vectors, defined=hair)


def roots_on_head(n: int, r_head=60.0, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    y = rng.uniform(-0.5, 0.8, n)  # latitudes away from the poles, where the flow circles
    phi = rng.uniform(0, 2 * np.pi, n)
    rr = np.sqrt(1 - y * y)
    return (np.stack([rr * np.cos(phi), y, rr * np.sin(phi)], axis=1) * r_head).astype(np.float32)


def run(field, roots, steps, backend):
    t, cpu = time.perf_counter(), time.process_time()
    points, counts, _ = grow_layers(field, roots, np.ones(len(roots), np.int32), length=float(steps),
                                    backend=backend)
    return time.perf_counter() - t, time.process_time() - cpu, int((counts - 1).sum()), (points, counts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strands", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--numpy-repeat", type=int, default=3)
    ap.add_argument("--backends", default="numpy,opencl", help="comma-separated: numpy, opencl")
    args = ap.parse_args()
    field = spherical_field()
    roots = roots_on_head(args.strands)
    print(f"grid {field.grid.shape}, {args.strands} strands x {args.steps} steps")
    results = {}
    backends = [b for b in args.backends.split(",") if b == "numpy" or (b == "opencl" and _opencl.available())]
    ref = None
    for backend in backends:
        run(field, roots[:1000], args.steps, backend)  # warm-up (kernel build, caches)
        times, cpus, steps = [], [], 0
        for _ in range(args.numpy_repeat if backend == "numpy" else args.repeat):
            dt, cpu, steps, lines = run(field, roots, args.steps, backend)
            times.append(dt)
            cpus.append(cpu)
        med, cpu = statistics.median(times), statistics.median(cpus)
        results[backend] = steps / med
        print(f"{backend:>7}: median {med:.3f} s wall ({cpu:.3f} CPU s) over {len(times)} runs, {steps} strand-steps: "
              f"{steps / med / 1e6:.2f} M steps/s wall, {steps / cpu / 1e6:.2f} M steps per CPU second")
        if backend == "opencl":
            print(f"         target >= 20 M steps/s (wall): {'met' if results['opencl'] >= 20e6 else 'not met'}")
        if ref is None:
            ref = lines
        else:
            same = all(np.array_equal(a, b) for a, b in zip(ref, lines))  # points, counts
            print(f"         identical to numpy: {same}")
    if "opencl" in results and "numpy" in results:
        print(f"  ratio opencl / numpy: {results['opencl'] / results['numpy']:.1f}x")


if __name__ == "__main__":
    main()
