"""strands.interpolate's cost: R render strands from G guides (median of several runs).

The guides are a synthetic groom (``synthetic.head``, ``synthetic.groom``: 23,000 strands of
200 points, the accuracy suite's straight-centre case, 400 mm, by default) and the render roots
a hexagonal packing of R follicles on the head's scalp region (``scalp.region``,
``follicles.hcp``); these inputs are made through the engine (cached: a rerun reuses them) and
are not timed. Each timed run interpolates the render hair (k = 4 guides per strand, the
default ``points`` per strand), keeps it in the hair region between the head and a shell
``--volume`` mm outside the guides (``voxels.hair_region``' labels, when ``--grid``), and keeps
every point out of the head (the exact test). Prints the medians of wall and CPU seconds
(the machine may be shared: CPU time says what the work cost), and checks that no point lies
inside the head.

``--accuracy CASE`` instead measures the render hair against the truth on one case of the
accuracy suite already run (``benchmarks/accuracy.py --out DIR``: its capture, truth and
reconstruction are read from DIR/CASE, nothing is reconstructed): the reconstruction's strands
(its ``/Groom/Guides`` where the graph made render hair) are the guides, ``--render`` follicles packed on the capture's scalp region the roots, the
hair region (``voxels.hair_region``) the volume; ``strand_metrics`` of guides and render hair
against the truth: F1 signed at 3 mm / 30 deg and density std / mean per 2 mm voxel.

    python benchmarks/bench_interpolate.py [--guides 23000] [--render 150000] [--points 64]
                                           [--length 400] [--repeat 3] [--grid]
    python benchmarks/bench_interpolate.py --accuracy bob-side [--out out/accuracy] [--render 100000]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import hairgraph


def inputs(guides: int, render: int, length: float, seed: int = 0) -> dict:
    """Head mesh, guide strands and render follicles, through the engine (cached)."""
    graph = {
        "format": "hairgraph/1",
        "description": "bench_interpolate: a synthetic groom as guides, follicles for the render hair",
        "nodes": {
            "head": {"type": "synthetic.head", "params": {"parting": "centre"}},
            "groom": {"type": "synthetic.groom", "inputs": {"head": "head.head"},
                      "params": {"count": guides, "length": length, "waviness": 0.0, "volume": 20.0,
                                 "seed": seed}},
            "scalp": {"type": "scalp.region", "inputs": {"head": "head.mesh", "boundary": "head.scalp_boundary"}},
            "follicles": {"type": "follicles.hcp", "inputs": {"region": "scalp"}, "params": {"count": render}},
        },
        "outputs": {"head": "head.mesh", "guides": "groom.strands", "follicles": "follicles"},
    }
    return hairgraph.execute(graph).outputs


def volume_grid(head, guides, margin: float):
    """A hair region on 2 mm voxels: outside the head, within ``margin`` of the guides' points."""
    from scipy import ndimage

    from hairgraph.nodes.types import VOXEL_HAIR, VOXEL_HEAD, VoxelGrid
    from hairgraph.nodes.voxels import voxelize_solid

    edge = 2.0
    pts = np.asarray(guides.points, np.float64)
    lo = np.minimum(pts.min(axis=0), head.vertices.min(axis=0)) - margin - 2 * edge
    hi = np.maximum(pts.max(axis=0), head.vertices.max(axis=0)) + margin + 2 * edge
    shape = tuple(int(s) for s in np.ceil((hi - lo) / edge).astype(int) + 1)
    occupied = np.zeros(shape, bool)
    idx = np.floor((pts - lo) / edge + 0.5).astype(np.int64)
    occupied[tuple(idx.T)] = True
    near = ndimage.binary_dilation(occupied, iterations=max(1, int(round(margin / edge))))
    in_head = voxelize_solid(head, lo, edge, shape)
    labels = (np.where(near & ~in_head, VOXEL_HAIR, 0).astype(np.uint8)
              | np.where(in_head, VOXEL_HEAD, 0).astype(np.uint8))
    return VoxelGrid(origin=lo, edge=edge, labels=labels, normals=np.zeros(shape + (3,), np.float32),
                     center=head.vertices.mean(axis=0))


def accuracy(case_dir, render: int, **params) -> dict:
    """Guides (the case's reconstruction) and render hair against the truth: F1 signed at
    3 mm / 30 deg, density std / mean per 2 mm voxel (pred and truth)."""
    from hairgraph.nodes.capture import load_capture
    from hairgraph.nodes.eval import strand_metrics
    from hairgraph.nodes.follicles._hcp import hcp_follicles
    from hairgraph.nodes.scalp import region as scalp_region
    from hairgraph.nodes.strands import interpolate
    from hairgraph.nodes.types import Polyline3D
    from hairgraph.nodes.usd import read_strands
    from hairgraph.nodes.voxels import hair_region, inside_mesh

    capture = load_capture(case_dir / "capture")
    truth = read_strands(case_dir / "capture" / "truth" / "groom.usda")
    groom = case_dir / "reconstruction" / "groom.usda"
    if (case_dir / "reconstruction" / "layers" / "guides.usdc").is_file():  # a graph with render hair: its guides
        guides = read_strands(groom, purposes=("guide",), prim_path="/Groom/Guides")
    else:
        guides = read_strands(groom)
    scalp = scalp_region(capture.head, Polyline3D(np.asarray(capture.scalp_boundary, np.float64), closed=True))
    grid = hair_region(capture.head, capture.shell, scalp)
    follicles = hcp_follicles(scalp, None, render)
    t0, c0 = time.perf_counter(), time.process_time()
    out = interpolate(guides, capture.head, follicles, grid=grid, **params)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rows = {}
    for name, strands in (("guides", guides), ("render", out.strands)):
        m = strand_metrics(strands, truth, head=capture.head, shell=capture.shell)
        f1 = next(t["signed"]["f1"] for t in m["thresholds"] if (t["distance_mm"], t["angle_deg"]) == (3.0, 30.0))
        d2 = next(sc for sc in m["density"]["scales"] if sc["block"] == 1)
        rows[name] = {"strands": len(strands), "f1_signed_3mm_30deg": f1, "density_cv_2mm": d2["pred_cv"],
                      "truth_density_cv_2mm": d2["truth_cv"], "inside_head": m["inside_head"]}
    rows["render"]["points_inside_head_exact"] = int(inside_mesh(capture.head, out.strands.points).sum())
    rows["seconds"] = {"wall": wall, "cpu": cpu}
    return rows


def main(argv: list[str] | None = None) -> int:
    from hairgraph.nodes.strands import interpolate
    from hairgraph.nodes.voxels import inside_mesh

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--guides", type=int, default=23_000)
    ap.add_argument("--render", type=int, default=150_000)
    ap.add_argument("--points", type=int, default=None, help="points per render strand (default: the node's)")
    ap.add_argument("--length", type=float, default=400.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--grid", action="store_true", help="also keep the strands in a hair volume")
    ap.add_argument("--volume", type=float, default=6.0, help="the volume's margin around the guides, mm")
    ap.add_argument("--accuracy", metavar="CASE", help="measure against the truth on this accuracy case instead")
    ap.add_argument("--out", default="out/accuracy", help="where benchmarks/accuracy.py wrote the cases")
    ap.add_argument("--set", nargs="*", default=[], metavar="PARAM=VALUE", help="interpolate's parameters (JSON)")
    args = ap.parse_args(argv)
    import json
    import pathlib

    params = {k: json.loads(v) for k, _, v in (item.partition("=") for item in args.set)}
    if args.points is not None:
        params["points"] = args.points
    if args.accuracy:
        rows = accuracy(pathlib.Path(args.out) / args.accuracy, args.render, **params)
        print(json.dumps({"case": args.accuracy, "params": params, **rows}, indent=1))
        return 0
    t0 = time.perf_counter()
    data = inputs(args.guides, args.render, args.length)
    head, guides, follicles = data["head"], data["guides"], data["follicles"]
    grid = volume_grid(head, guides, args.volume) if args.grid else None
    print(f"inputs: {len(guides)} guides x {int(np.median(guides.counts))} points, {len(follicles)} follicles, "
          f"head {len(head.faces)} triangles{', hair volume' if grid is not None else ''} "
          f"({time.perf_counter() - t0:.0f} s, cached after the first run)")
    walls, cpus = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = interpolate(guides, head, follicles, grid=grid, count=min(args.render, len(follicles)), **params)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    s = out.strands
    inside = int(inside_mesh(head, s.points).sum())
    wall = statistics.median(walls)
    print(f"strands.interpolate: {len(s):,} render strands x {int(s.counts[0])} points ({len(s.points) / 1e6:.1f} M) "
          f"from {len(guides):,} guides: median {wall:.2f} s wall, {statistics.median(cpus):.2f} s CPU "
          f"(runs: {', '.join(f'{w:.2f}' for w in walls)} s); {inside} points inside the head")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
