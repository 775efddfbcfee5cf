"""strands.colour_from_photos: its cost and its colour error on a synthetic capture with a known pattern.

The inputs are made through the engine (cached: a rerun reuses them) and are not timed: a
synthetic head, a groom of ``--strands`` strands (200 points, 250 mm, waviness 1.5) with the
opt-in colour pattern (``synthetic.groom colour_pattern="streaks"``: dark roots, light tips,
golden and copper locks) and its five photographs at ``--width`` x ``--height``
(``synthetic.capture``, hair ``--hair-width`` mm). Each timed run recovers the colour of the
true strands (:func:`hairgraph.nodes.strands.recover_colours`, the node's work); prints the
median wall and CPU seconds (the machine may be shared: CPU time says what the work cost) and
Delta E 2000 against the true colours at matched points (:func:`hairgraph.nodes.eval.colour_metrics`),
over the points some photograph saw and over all.

``--demo`` instead runs ``graphs/demo.json`` with the pattern switched on in memory (the file
is not changed) and the node after the reconstruction (``strands.clear_head``), and scores
the reconstruction's recovered colour against the truth (within 3 mm).

    python benchmarks/bench_colour.py [--strands 23000] [--width 2592] [--height 1944] [--repeat 3]
    python benchmarks/bench_colour.py --demo [--strands 8000] [--width 1296] [--height 972]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import time

import hairgraph


def inputs(strands: int, width: int, height: int, hair_width: float, seed: int = 0) -> dict:
    """Head, patterned groom and its capture, through the engine (cached)."""
    graph = {
        "format": "hairgraph/1",
        "description": "bench_colour: a groom with the colour pattern and its photographs",
        "nodes": {
            "head": {"type": "synthetic.head", "params": {"parting": "centre"}},
            "groom": {"type": "synthetic.groom", "inputs": {"head": "head.head"},
                      "params": {"count": strands, "length": 250.0, "waviness": 1.5, "volume": 20.0,
                                 "seed": seed, "colour_pattern": "streaks"}},
            "capture": {"type": "synthetic.capture",
                        "inputs": {"head": "head.head", "strands": "groom.strands", "parting": "groom.parting"},
                        "params": {"width": width, "height": height, "seed": seed, "folder": "",
                                   "hair_width": hair_width}},
        },
        "outputs": {"capture": "capture.capture", "truth": "groom.strands"},
    }
    return hairgraph.execute(graph).outputs


def demo_graph(strands: int, width: int, height: int) -> dict:
    """graphs/demo.json with the colour pattern on and strands.colour_from_photos after the
    reconstruction, read into memory (the file is not changed)."""
    graph = json.loads((pathlib.Path(__file__).resolve().parents[1] / "graphs" / "demo.json").read_text())
    graph["nodes"]["groom"]["params"]["colour_pattern"] = "streaks"
    graph["nodes"]["colour"] = {"type": "strands.colour_from_photos",
                                "inputs": {"capture": "load.capture", "strands": "clear", "head": "load.head"}}
    graph["outputs"] = {"coloured": "colour", "truth": "groom.strands", "capture": "load.capture"}
    for name in ("previews", "truth_previews", "photos", "sheet", "eval", "report", "export"):
        graph["nodes"].pop(name, None)
    return hairgraph.execute(graph, inputs={"strands": strands, "follicles": strands, "width": width,
                                            "height": height}).outputs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strands", type=int, default=23000)
    ap.add_argument("--width", type=int, default=2592)
    ap.add_argument("--height", type=int, default=1944)
    ap.add_argument("--hair-width", type=float, default=0.2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--demo", action="store_true")
    args = ap.parse_args()

    from hairgraph.nodes.eval import colour_metrics
    from hairgraph.nodes.strands import recover_colours

    if args.demo:
        out = demo_graph(args.strands, args.width, args.height)
        m = colour_metrics(out["coloured"], out["truth"], radius=3.0)
        a = m["all"]
        print(f"demo.json reconstruction, {args.strands} strands at {args.width} x {args.height}: "
              f"Delta E 2000 mean {a['mean_delta_e']:.2f}, median {a['median_delta_e']:.2f} "
              f"({a['matched_share']:.1%} of points within 3 mm of the truth)")
        return
    t0 = time.perf_counter()
    data = inputs(args.strands, args.width, args.height, args.hair_width)
    print(f"inputs (cached after the first run): {time.perf_counter() - t0:.1f} s")
    cap, truth = data["capture"], data["truth"]
    walls, cpus = [], []
    result = None
    for _ in range(args.repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        result = recover_colours(cap, truth)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    m = colour_metrics(result.strands, truth, radius=3.0, visible=result.seen)
    print(f"{len(truth):,} strands ({len(truth.points):,} points), five {args.width} x {args.height} photographs, "
          f"hair {args.hair_width} mm")
    print(f"recover_colours: median wall {statistics.median(walls):.2f} s, CPU {statistics.median(cpus):.2f} s "
          f"({args.repeat} runs: {', '.join(f'{w:.2f}' for w in walls)})")
    print(f"seen: {result.seen.mean():.1%} of points; per view {', '.join(f'{k} {v:.1%}' for k, v in result.views.items())}")
    for part in ("visible", "all"):
        s = m[part]
        print(f"Delta E 2000 {part:>7}: mean {s['mean_delta_e']:.2f}, median {s['median_delta_e']:.2f}, "
              f"p90 {s['p90_delta_e']:.2f} ({s['matched']:,} points)")


if __name__ == "__main__":
    main()
