"""Benchmark: writing (and reading back, and validating) a large groom as USD layers.

    python benchmarks/bench_usd.py [--strands 100000] [--points 100] [--repeat 5] [--no-groom]
                                   [--guides 23000]

Prints medians over the repeats. Target (issue 7): writing 100,000 strands x 100 points in
under 5 s. The "full groom" row writes what the export writes in the graphs: strands with
colour grown from the scalp of the synthetic head, the head and the follicles (and, where the
exporter makes them, the head's UVs, each root's binding to the scalp and the looks layer:
issue 15's target is 150,000 strands x 100 points with colour and binding in under 8 s).
The "+ guides" row adds what graphs/reconstruct.json's export writes beside render hair:
``--guides`` guide curves (``/Groom/Guides``, bound to the scalp too; 0 skips the row) and
per render strand its 4 guides and weights (``primvars:guideIds``, ``guideWeights``).
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import tempfile
import time

import numpy as np

from hairgraph.nodes.types import Strands
from hairgraph.nodes.usd import groom_layers, read_strands, validate_path


def make_strands(n_strands: int, n_points: int, seed: int = 0) -> Strands:
    rng = np.random.default_rng(seed)
    roots = rng.normal(size=(n_strands, 1, 3)) * 60.0
    steps = rng.normal(size=(n_strands, n_points, 3)) * 0.3 + np.array([0.0, -2.0, 0.0])
    pts = (roots + np.cumsum(steps, axis=1)).astype(np.float32).reshape(-1, 3)
    return Strands(pts, np.full(n_strands, n_points, np.int32), np.arange(n_strands, dtype=np.int32),
                   np.ones(n_strands, np.int32), colors=rng.random((n_strands, 3)).astype(np.float32))


def make_groom(n_strands: int, n_points: int, seed: int = 0):
    """Strands x points grown outward from roots 0.5 mm off the synthetic head's scalp, the
    head mesh and the follicles (mm)."""
    from hairgraph.nodes.synthetic import build_head
    from hairgraph.nodes.types import Follicles

    head = build_head(resolution=3.0, triangles=30000)
    mesh = head.mesh
    rng = np.random.default_rng(seed)
    scalp = np.flatnonzero(head.scalp_faces)
    tri = mesh.vertices[mesh.faces[scalp]]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    f = rng.choice(len(scalp), size=n_strands, p=area / area.sum())
    w = rng.dirichlet([1, 1, 1], size=n_strands)
    normal = mesh.face_normals()[scalp[f]]
    roots = np.einsum("sc,scd->sd", w, tri[f]) + 0.5 * normal
    steps = normal[:, None, :] * 1.0 + rng.normal(size=(n_strands, n_points, 3)) * 0.3
    steps[:, 0] = 0
    pts = (roots[:, None, :] + np.cumsum(steps, axis=1)).astype(np.float32).reshape(-1, 3)
    strands = Strands(pts, np.full(n_strands, n_points, np.int32), np.arange(n_strands, dtype=np.int32),
                      np.ones(n_strands, np.int32), colors=rng.random((n_strands, 3)).astype(np.float32))
    follicles = Follicles(roots.astype(np.float32), normal.astype(np.float32), np.arange(n_strands, dtype=np.int32),
                          np.ones(n_strands, np.int32), np.zeros(n_strands, np.float32))
    return strands, mesh, follicles


def median_time(fn, repeat: int) -> tuple[float, object]:
    """Median wall time (and, in ``CPU_TIMES``, the median process CPU time: on a shared
    machine the wall time also counts the time other processes held the cores)."""
    times, cpus, out = [], [], None
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    CPU_TIMES.append(statistics.median(cpus))
    return statistics.median(times), out


CPU_TIMES: list[float] = []


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strands", type=int, default=100_000)
    ap.add_argument("--points", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-groom", action="store_true", help="skip the full-groom rows (head, follicles, binding)")
    ap.add_argument("--guides", type=int, default=23_000,
                    help="guide curves of the '+ guides' row (render hair's guides, ids and weights; 0: no row)")
    args = ap.parse_args()
    strands = make_strands(args.strands, args.points)
    print(f"{args.strands} strands x {args.points} points ({len(strands.points):,} points), "
          f"medians of {args.repeat}")
    t_lin, layers = median_time(lambda: groom_layers(strands), args.repeat)
    size = sum(len(b) for b in layers.values()) / 2**20
    print(f"  groom_layers linear                  {t_lin:7.3f} s   cpu {CPU_TIMES[-1]:6.3f} s   ({size:.0f} MiB)")
    t_cub, _ = median_time(lambda: groom_layers(strands, curve_type="cubic", resample_to=16), args.repeat)
    print(f"  groom_layers cubic, resample_to=16   {t_cub:7.3f} s   cpu {CPU_TIMES[-1]:6.3f} s")
    if not args.no_groom:
        g_strands, g_head, g_follicles = make_groom(args.strands, args.points)
        t_full, full = median_time(lambda: groom_layers(g_strands, head=g_head, follicles=g_follicles), args.repeat)
        size = sum(len(b) for b in full.values()) / 2**20
        print(f"  groom_layers full groom              {t_full:7.3f} s   cpu {CPU_TIMES[-1]:6.3f} s   ({size:.0f} MiB, "
              f"{len(full)} files, head {len(g_head.faces)} faces)")
        if args.guides:
            guides, _, g_follicles = make_groom(args.guides, args.points, seed=1)
            rng = np.random.default_rng(2)
            ids = rng.integers(0, args.guides, size=(args.strands, 4)).astype(np.int32)
            weights = rng.random((args.strands, 4)).astype(np.float32)
            weights /= weights.sum(axis=1, keepdims=True)
            t_g, full = median_time(lambda: groom_layers(g_strands, head=g_head, follicles=g_follicles, guides=guides,
                                                         guide_ids=ids, guide_weights=weights), args.repeat)
            size = sum(len(b) for b in full.values()) / 2**20
            print(f"  full groom + {args.guides} guides, ids, weights {t_g:7.3f} s   cpu {CPU_TIMES[-1]:6.3f} s   "
                  f"({size:.0f} MiB, {len(full)} files)")
    with tempfile.TemporaryDirectory() as tmp:
        root = pathlib.Path(tmp)
        for name, blob in layers.items():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).write_bytes(blob)
        t_read, back = median_time(lambda: read_strands(root / "groom.usda"), args.repeat)
        print(f"  read_strands                         {t_read:7.3f} s   cpu {CPU_TIMES[-1]:6.3f} s")
        t_val, report = median_time(lambda: validate_path(root / "groom.usda"), args.repeat)
        print(f"  validate_path (OpenUSD + hairgraph)  {t_val:7.3f} s   cpu {CPU_TIMES[-1]:6.3f} s   ok={report['ok']}")
    assert np.array_equal(back.counts, strands.counts)
    print(f"  write target < 5 s: {'met' if t_lin < 5 else 'MISSED'} ({t_lin / 5:.2f} of budget)")


if __name__ == "__main__":
    main()
