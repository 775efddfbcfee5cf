"""What each change of graphs/reconstruct.json buys: the accuracy suite per variant.

    python benchmarks/ablation.py [--rows all|NAME,...] [--cases straight-centre,bob-side,wavy]
                                  [--strands 23000] [--paper-size] [--out DIR] [--json FILE]

Each row is the seed graph (the paper) or graphs/reconstruct.json with some of its changes
undone (``--input`` / ``--set`` values, as ``benchmarks/accuracy.py`` takes them), run over the
same synthetic captures (``accuracy.run_case``: cached, so rows share the captures and every
node they have in common). Prints one markdown table (the README's ablation table): per case
F1 signed at 2 mm / 20 deg and 3 mm / 30 deg, the ratio of predicted to true total length
(points of the 1 mm resampling), density std / mean at 2 mm against the truth's, the share of
points inside the head and outside the shell, and the surface orientation median.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import accuracy  # noqa: E402  (the suite's cases and runner)

import hairgraph  # noqa: E402

ROOT = accuracy.ROOT
SEED = ROOT / "graphs" / "seed.json"
RECONSTRUCT = ROOT / "graphs" / "reconstruct.json"

#: name -> (label, graph, graph inputs, node parameter overrides); reconstruct.json's changes
#: undone one at a time ("without ..."), then alone on the seed graph ("seed + ...")
ROWS: dict[str, tuple[str, pathlib.Path, dict, dict]] = {
    "seed": ("seed.json (the paper)", SEED, {}, {}),
    "seed+pass": ("seed + pass through used voxels, M = 1000 mm", SEED,
                  {"on_exit": "pass", "max_length": "1000"}, {}),
    "seed+inset": ("seed + inset 3 mm", SEED, {}, {"grow.inset": 3.0}),
    "without-pass": ("reconstruct without pass (stop, M = 300 mm)", RECONSTRUCT,
                     {"on_exit": "stop", "max_length": "300"}, {}),
    "without-inset": ("reconstruct without the inset", RECONSTRUCT, {"inset": "0"}, {}),
    "without-turn": ("reconstruct with the paper's inward turns (alpha_min -8)", RECONSTRUCT, {},
                     {"grow.alpha_min": -8.0}),
    "without-slant": ("reconstruct with the paper's rise along N (normal_length None)", RECONSTRUCT, {},
                      {"grow.normal_length": None}),
    "without-waves": ("reconstruct without waves (strands.wave amplitude 0)", RECONSTRUCT, {},
                      {"wave.amplitude": 0.0}),
    "reconstruct": ("reconstruct.json (all together)", RECONSTRUCT, {}, {}),
}


def summary(m: dict) -> dict:
    """The ablation's figures of one case's metrics."""
    f1 = {(t["distance_mm"], t["angle_deg"]): t["signed"]["f1"] for t in m["thresholds"]}
    two = next(s for s in m["density"]["scales"] if s["voxel_mm"] == 2.0)
    return {"f1_2_20": f1[(2.0, 20.0)], "f1_3_30": f1[(3.0, 30.0)],
            "length_ratio": m["pred"]["points"] / max(m["truth"]["points"], 1),
            "density_2mm": (two["pred_cv"], two["truth_cv"]),
            "inside_head": m["inside_head"]["fraction"], "outside_shell": m["outside_shell"]["fraction"],
            "surface_median": m["surface_orientation"]["signed"]["median_deg"]}


def table(results: dict[str, dict[str, dict]], cases: list[str]) -> str:
    head = ("| variant | " + " | ".join(f"{c}: F1 2/20, 3/30" for c in cases)
            + " | length pred/true | density 2 mm pred/truth | in head / out of shell | surface orient. median |")
    lines = [head, "|" + "---|" * (len(cases) + 5)]
    for name, per_case in results.items():
        s = {c: summary(per_case[c]) for c in cases}
        cells = [f"{s[c]['f1_2_20']:.3f}, {s[c]['f1_3_30']:.3f}" for c in cases]
        cells.append(" / ".join(f"{s[c]['length_ratio']:.2f}" for c in cases))
        cells.append(" / ".join(f"{s[c]['density_2mm'][0]:.2f}:{s[c]['density_2mm'][1]:.2f}" for c in cases))
        cells.append(" / ".join(f"{100 * s[c]['inside_head']:.2f}%:{100 * s[c]['outside_shell']:.2f}%"
                                for c in cases))
        cells.append(" / ".join(f"{s[c]['surface_median']:.1f}°" for c in cases))
        lines.append(f"| {ROWS[name][0]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + f"\n\n(cases in each multi-case cell: {' / '.join(cases)})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="all", help=f"comma-separated subset of {', '.join(ROWS)}")
    ap.add_argument("--cases", default=",".join(accuracy.TARGET_CASES))
    ap.add_argument("--strands", type=int, default=23_000)
    ap.add_argument("--paper-size", action="store_true", help="photographs of 2592 x 1944 (default 1296 x 972)")
    ap.add_argument("--out", default="out/accuracy")
    ap.add_argument("--json", help="write every row's metrics to this JSON file")
    args = ap.parse_args(argv)
    rows = list(ROWS) if args.rows == "all" else [r.strip() for r in args.rows.split(",") if r.strip()]
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    bad = [r for r in rows if r not in ROWS] + [c for c in cases if c not in accuracy.CASES]
    if bad:
        print(f"error: unknown rows or cases {bad}; rows: {list(ROWS)}, cases: {list(accuracy.CASES)}",
              file=sys.stderr)
        return 2
    hairgraph.load_plugins()
    width, height = (2592, 1944) if args.paper_size else (1296, 972)
    results: dict[str, dict[str, dict]] = {}
    for name in rows:
        label, graph, inputs, overrides = ROWS[name]
        results[name] = {}
        for case in cases:
            results[name][case] = accuracy.run_case(
                case, strands=args.strands, width=width, height=height, seed=0, out=pathlib.Path(args.out),
                report=False, log=lambda m: print(m, file=sys.stderr), seed_inputs=inputs, graph=graph,
                overrides=overrides)
        print(f"{name}: " + ", ".join(f"{c} {summary(results[name][c])['f1_3_30']:.3f}" for c in cases),
              file=sys.stderr, flush=True)
        if args.json:
            pathlib.Path(args.json).write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"\nAblation on the accuracy suite: {args.strands} strands per case, photographs {width} x {height}\n")
    print(table(results, cases))
    return 0


if __name__ == "__main__":
    sys.exit(main())
