"""graphs/photos_only.json against graphs/reconstruct.json on the default synthetic capture: time, and what each reconstructs.

    python benchmarks/bench_photos_only.py [--strands 23000] [--width 2592 --height 1944] [--repeat 1]
                                           [--render-strands N] [--json FILE]

The capture is ``synthetic.capture``'s default (the paper's five views, 2592 x 1944, 23,000
strands; head masks on, ``head_masks``), written twice: whole (head mesh, shell, scalp
boundary, parting stroke) and as its views alone (``capture.views_only``: photographs, hair
and head masks, cameras, 2D and 3D landmarks). ``graphs/reconstruct.json`` runs on the whole
capture and ``graphs/photos_only.json`` on the views, each cold (an empty cache) ``--repeat``
times, interleaved; printed: the medians of wall and CPU seconds, the photos-only graph's
finding nodes (visual hull, fitted head, scalp, parting) and both graphs' slowest nodes from
their last run's report, and
against the truth (``strand_metrics`` with the true head and shell): F1 signed at
2 mm / 20 deg and 3 mm / 30 deg, the length ratio, points inside the true head; and the
found parts against the true ones: the fitted head's distance to the true head (mean / p95,
above the chin), the scalp region's IoU on the true head (area-weighted, through the fitted
head's nearest faces), the parting's mean distance to the true parting.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np

import hairgraph

ROOT = pathlib.Path(__file__).resolve().parents[1]


def make_captures(folder: pathlib.Path, strands: int, width: int, height: int) -> dict:
    """The whole capture under folder/whole, its views alone under folder/photos; returns the
    truth (strands, head mesh, shell, scalp region faces, parting points)."""
    from hairgraph.nodes.capture import capture_files, photographs_only
    from hairgraph.nodes.scalp import region as scalp_region
    from hairgraph.nodes.synthetic import capture, groom, head
    from hairgraph.nodes.types import Polyline3D

    h = head()
    g = groom(h.head, count=strands)
    shot = capture(h.head, g.strands, g.parting, width=width, height=height, head_masks=True, folder="")
    for sub, files in (("whole", shot.files), ("photos", capture_files(photographs_only(shot.capture)))):
        for name, data in files.items():
            path = folder / sub / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
    region = scalp_region(h.mesh, Polyline3D(np.asarray(h.scalp_boundary.points, np.float64), closed=True))
    return {"strands": g.strands, "head": h.mesh, "shell": shot.capture.shell, "scalp": region,
            "parting": np.asarray(g.parting.points, np.float64), "landmarks": h.head.landmarks}


def surface_distance(a, b, n: int = 40_000, above: float | None = None, seed: int = 0) -> np.ndarray:
    """Distances from n points spread over mesh a (area-weighted, above y = ``above``) to mesh b."""
    from hairgraph.nodes.scalp import closest_points

    rng = np.random.default_rng(seed)
    tri = a.vertices[a.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if above is not None:
        area = area * (tri[:, :, 1].mean(axis=1) > above)
    f = rng.choice(len(tri), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    p = tri[f, 0] + u[:, None] * (tri[f, 1] - tri[f, 0]) + v[:, None] * (tri[f, 2] - tri[f, 0])
    return closest_points(b, p)[2]


def polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance from each point to a 3D polyline."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = (np.einsum("pk,sk->ps", points, ab) - np.einsum("sk,sk->s", a, ab)) / np.maximum(np.einsum("sk,sk->s", ab, ab), 1e-12)
    q = a[None] + np.clip(t, 0, 1)[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - q, axis=2).min(axis=1)


def found_parts(report: dict, outputs: dict, truth: dict) -> dict:
    """The photos-only run's found head, scalp and parting against the truth."""
    from hairgraph.nodes.scalp import closest_points
    from hairgraph.nodes.scalp._from_photos import region_iou

    head, true_head = outputs["head"], truth["head"]
    chin = min(v[1] for v in truth["landmarks"].values())
    d_ft = surface_distance(head, true_head, above=chin)
    d_tf = surface_distance(true_head, head, above=chin)
    # the found region carried onto the true head: each true face takes its nearest fitted face's label
    tri = true_head.vertices[true_head.faces]
    _, face, _ = closest_points(head, tri.mean(axis=1))
    found = np.asarray(outputs["scalp"].faces, bool)[face]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    iou = region_iou(found, np.asarray(truth["scalp"].faces, bool), area)
    parting = np.asarray(outputs["parting"].points, np.float64)
    d_p = np.concatenate([polyline_distance(parting, truth["parting"]), polyline_distance(truth["parting"], parting)])
    nodes = report["nodes"]
    return {"head_to_truth_mean": float(d_ft.mean()), "head_to_truth_p95": float(np.percentile(d_ft, 95)),
            "truth_to_head_mean": float(d_tf.mean()), "truth_to_head_p95": float(np.percentile(d_tf, 95)),
            "scalp_iou": float(iou), "parting_mean": float(d_p.mean()), "parting_max": float(d_p.max()),
            "parting_confidence": float(outputs["parting_confidence"]),
            "seconds": {k: nodes[k]["seconds"] for k in ("read", "template", "hull", "fitted_head", "found_scalp",
                                                          "found_parting", "load") if k in nodes}}


def accuracy(strands, truth: dict) -> dict:
    from hairgraph.nodes.eval import strand_metrics
    from hairgraph.nodes.voxels import inside_mesh

    m = strand_metrics(strands, truth["strands"], head=truth["head"], shell=truth["shell"])
    f1 = {f"{t['distance_mm']:g}mm_{t['angle_deg']:g}deg": t["signed"]["f1"] for t in m["thresholds"]}
    # 1 mm segments: points in proportion to total length
    return {"f1_signed": f1, "length_ratio": m["pred"]["points"] / max(m["truth"]["points"], 1),
            "points": m["pred"]["points"], "inside_true_head": int(inside_mesh(truth["head"], strands.points).sum())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strands", type=int, default=23_000)
    ap.add_argument("--width", type=int, default=2592)
    ap.add_argument("--height", type=int, default=1944)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--render-strands", type=int, default=None, help="both graphs' render_strands (default theirs)")
    ap.add_argument("--json", help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    hairgraph.load_plugins()
    with tempfile.TemporaryDirectory(prefix="hairgraph-bench-photos-only-") as tmp:
        tmp = pathlib.Path(tmp)
        t0 = time.perf_counter()
        print(f"making the capture: {args.strands} strands, 5 x {args.width} x {args.height}, head masks ...", flush=True)
        truth = make_captures(tmp, args.strands, args.width, args.height)
        print(f"  {time.perf_counter() - t0:.0f} s", flush=True)
        extra = {} if args.render_strands is None else {"render_strands": args.render_strands}
        runs = {"reconstruct": ("reconstruct.json", tmp / "whole"), "photos_only": ("photos_only.json", tmp / "photos")}
        times = {name: [] for name in runs}
        last = {}
        for i in range(args.repeat):
            for name, (graph, folder) in runs.items():
                graph_doc = json.loads((ROOT / "graphs" / graph).read_text())
                if name == "photos_only":  # the found parts as outputs too, to measure them
                    graph_doc["outputs"].update(head="fitted_head", scalp="found_scalp", parting="found_parting.parting")
                wall, cpu = time.perf_counter(), time.process_time()
                result = hairgraph.execute(graph_doc, inputs={"capture": str(folder), "strands": args.strands, **extra},
                                           out_dir=tmp / "out" / name, cache=hairgraph.Cache(tmp / f"cache-{name}-{i}"))
                result.raise_for_error()
                times[name].append((time.perf_counter() - wall, time.process_time() - cpu))
                last[name] = result
                print(f"  {name} cold run {i + 1}: {times[name][-1][0]:.1f} s wall, {times[name][-1][1]:.1f} s CPU",
                      flush=True)
        figures = {"load_average_end": os.getloadavg()[0], "strands": args.strands, "size": [args.width, args.height]}
        for name in runs:
            figures[name] = {"wall": statistics.median(t[0] for t in times[name]),
                             "cpu": statistics.median(t[1] for t in times[name]),
                             "nodes": {k: v["seconds"] for k, v in last[name].report["nodes"].items()
                                       if "seconds" in v},
                             "accuracy": accuracy(last[name].outputs["strands"], truth)}
        figures["photos_only"]["found"] = found_parts(last["photos_only"].report, last["photos_only"].outputs, truth)
    print(f"\nload average at the end: {figures['load_average_end']:.1f} on {os.cpu_count()} cores")
    print("| graph (capture) | cold wall / CPU, s | F1 signed 2 mm / 20° | F1 signed 3 mm / 30° | length pred / true | "
          "points in the true head |")
    print("|---|---|---|---|---|---|")
    for name, label in (("reconstruct", "reconstruct.json (whole capture)"), ("photos_only", "photos_only.json (views alone)")):
        f, a = figures[name], figures[name]["accuracy"]
        print(f"| {label} | {f['wall']:.1f} / {f['cpu']:.1f} | {a['f1_signed'].get('2mm_20deg', float('nan')):.3f} | "
              f"{a['f1_signed'].get('3mm_30deg', float('nan')):.3f} | "
              f"{a['length_ratio']:.2f} | {a['inside_true_head']} |")
    p = figures["photos_only"]["found"]
    print(f"\nfound parts: head to truth {p['head_to_truth_mean']:.2f} / {p['head_to_truth_p95']:.2f} mm (mean / p95), "
          f"truth to head {p['truth_to_head_mean']:.2f} / {p['truth_to_head_p95']:.2f} mm; scalp IoU {p['scalp_iou']:.3f}; "
          f"parting {p['parting_mean']:.2f} mm mean, {p['parting_max']:.1f} mm max (confidence {p['parting_confidence']:.2f})")
    print("finding nodes, s: " + ", ".join(f"{k} {v:.1f}" for k, v in p["seconds"].items()))
    for name in runs:  # where the time goes (nodes run two at a time: these overlap)
        slow = sorted(figures[name]["nodes"].items(), key=lambda kv: -kv[1])[:10]
        print(f"{name}, slowest nodes (s): " + ", ".join(f"{k} {v:.1f}" for k, v in slow))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(figures, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
