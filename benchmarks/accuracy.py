"""Accuracy of a reconstruction graph (default graphs/seed.json) on a fixed suite of synthetic captures.

    python benchmarks/accuracy.py [--graph graphs/seed.json] [--strands 23000] [--paper-size]
                                  [--cases straight-centre,...] [--out DIR] [--json FILE] [--report]
                                  [--input NAME=VALUE ...] [--set NODE.PARAM=JSON ...] [--render-hair]
                                  [--photos-only]

For each case a synthetic head and ground-truth groom are made (``synthetic.head``,
``synthetic.groom``), photographed into a capture folder (``synthetic.capture``), and the
graph (``--graph``: any graph with a ``capture`` and a ``strands`` input and a ``strands``
output, e.g. graphs/reconstruct.json) reconstructs strands from that folder alone; ``strand_metrics`` then compares
them with the ground truth (contracts.md, "Strand accuracy metrics"), with the capture's
head and shell for the region metrics. Both stages run through the engine, so a rerun
reuses the cache. Prints one table row per case (markdown, for the README) and each case's
full table; ``--json`` writes every metric, ``--report`` each case's HTML report.

``--photos-only``: the capture is also written as its views alone (``capture.views_only``,
under OUT/CASE/photos: photographs, hair and head masks, cameras, landmarks), and the graph
runs on that folder (``graphs/photos_only.json`` finds the head, shell, scalp and parting in
the photographs); the metrics use the full capture's head and shell, as for any graph.

``--render-hair``: a graph with render hair (graphs/reconstruct.json: ``strands.interpolate``
on the cleared reconstruction, output ``render_hair``, count from its ``render_strands``
input, default 100,000) is measured twice: the guides (the ``strands`` output, comparable
with seed.json's and earlier figures: the main table and every key of the JSON as before)
and the render hair against the same truth (the JSON's ``render_hair`` key per case, a
second table, and a guides-against-render summary: F1 signed at 3 mm / 30 deg, density
std / mean per 2 mm voxel beside the truth's, points inside the head by the exact test).

Cases (23,000 strands each by default, as the paper's figure):

- ``straight-centre``: long straight hair (400 mm), centre parting;
- ``bob-side``: a side-parted bob (150 mm, straight);
- ``wavy``: wavy hair (250 mm, waviness 6 mm), centre parting;
- ``short-side``: short hair (90 mm, waviness 4 mm, volume 15 mm), side parting: a fourth
  case unlike the three, reported without a target.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import hairgraph

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED_GRAPH = ROOT / "graphs" / "seed.json"

#: case name -> (head parameters, groom parameters)
CASES: dict[str, tuple[dict, dict]] = {
    "straight-centre": ({"parting": "centre"}, {"length": 400.0, "waviness": 0.0, "volume": 20.0}),
    "bob-side": ({"parting": "side"}, {"length": 150.0, "waviness": 0.0, "volume": 25.0}),
    "wavy": ({"parting": "centre"}, {"length": 250.0, "waviness": 6.0, "volume": 25.0}),
    # a fourth case unlike the three, reported without a target: short, side-parted, waved
    "short-side": ({"parting": "side"}, {"length": 90.0, "waviness": 4.0, "volume": 15.0}),
}
#: the cases the acceptance targets are set on (``--cases`` default: all of CASES)
TARGET_CASES = ("straight-centre", "bob-side", "wavy")


def synthetic_graph(head_params: dict, groom_params: dict, *, strands: int, width: int, height: int,
                    seed: int, photos_only: bool = False) -> dict:
    """Head -> groom -> capture folder, as a graph document (outputs: the folder and the truth);
    ``photos_only``: the capture with head masks, and its views alone (``capture.views_only``)
    as a second folder, ``photos``."""
    return {
        "format": "hairgraph/1",
        "description": "accuracy suite: a synthetic capture with its ground truth",
        "nodes": {
            "head": {"type": "synthetic.head", "params": dict(head_params)},
            "groom": {"type": "synthetic.groom", "inputs": {"head": "head.head"},
                      "params": {**groom_params, "count": strands, "seed": seed}},
            "capture": {"type": "synthetic.capture",
                        "inputs": {"head": "head.head", "strands": "groom.strands", "parting": "groom.parting"},
                        "params": {"width": width, "height": height, "seed": seed, "folder": "capture",
                                   **({"head_masks": True} if photos_only else {})}},
            **({"bare": {"type": "capture.views_only", "inputs": {"capture": "capture.capture"}},
                "bare_files": {"type": "capture.write", "inputs": {"capture": "bare"}},
                "photos": {"type": "files.under", "inputs": {"files": "bare_files"}, "params": {"folder": "photos"}}}
               if photos_only else {}),
        },
        "outputs": {"capture_folder": "capture.files", "truth": "groom.strands",
                    **({"photos_folder": "photos"} if photos_only else {})},
    }


def render_summary(metrics: dict) -> dict:
    """Guides against render hair (a case's metrics with ``render_hair``): F1 signed at
    3 mm / 30 deg, density std / mean per 2 mm voxel (pred and truth), exact inside-head points."""
    def row(m: dict) -> dict:
        f1 = next(t["signed"]["f1"] for t in m["thresholds"] if (t["distance_mm"], t["angle_deg"]) == (3.0, 30.0))
        fine = next((sc for sc in m["density"].get("scales", []) if sc["block"] == 1), {})  # 2 mm voxels
        return {"strands": m["pred"]["strands"], "f1_signed_3mm_30deg": f1, "density_cv_2mm": fine.get("pred_cv"),
                "truth_density_cv_2mm": fine.get("truth_cv"),
                "points_inside_head_exact": m.get("points_inside_head_exact")}

    guides, render = row(metrics), row(metrics["render_hair"])
    truth = guides["truth_density_cv_2mm"]
    closer = (None if None in (truth, guides["density_cv_2mm"], render["density_cv_2mm"]) else
              abs(render["density_cv_2mm"] - truth) < abs(guides["density_cv_2mm"] - truth))
    return {"guides": guides, "render_hair": render,
            "f1_drop": guides["f1_signed_3mm_30deg"] - render["f1_signed_3mm_30deg"],
            "f1_target_met": render["f1_signed_3mm_30deg"] >= guides["f1_signed_3mm_30deg"] - 0.03,
            "density_closer_to_truth": closer}


def run_case(name: str, *, strands: int, width: int, height: int, seed: int, out: pathlib.Path,
             report: bool, log, seed_inputs: dict | None = None, graph: pathlib.Path = SEED_GRAPH,
             overrides: dict | None = None, render_hair: bool = False, photos_only: bool = False) -> dict:
    from hairgraph.nodes.capture import load_capture
    from hairgraph.nodes.eval import report_files, strand_metrics
    from hairgraph.nodes.voxels import inside_mesh

    head_params, groom_params = CASES[name]
    case_dir = out / name
    t0 = time.perf_counter()
    synth = hairgraph.execute(synthetic_graph(head_params, groom_params, strands=strands, width=width,
                                              height=height, seed=seed, photos_only=photos_only), out_dir=case_dir)
    source = case_dir / ("photos" if photos_only else "capture")
    truth = synth.outputs["truth"]
    t1 = time.perf_counter()
    recon = hairgraph.execute(graph, overrides=overrides, inputs={**(seed_inputs or {}), "capture": str(source),
                                                     "strands": strands},
                              out_dir=case_dir / "reconstruction",
                              outputs=["strands", "groom"] + (["render_hair"] if render_hair else []),
                              inputs_from_text=True)  # --input values are text, as on the command line
    pred = recon.outputs["strands"]
    t2 = time.perf_counter()
    capture = load_capture(case_dir / "capture")
    details: dict = {}
    metrics = strand_metrics(pred, truth, head=capture.head, shell=capture.shell, details=details)
    metrics["points_inside_head_exact"] = int(inside_mesh(capture.head, pred.points).sum())
    t3 = time.perf_counter()
    if render_hair:
        hair = recon.outputs["render_hair"]
        metrics["render_hair"] = strand_metrics(hair, truth, head=capture.head, shell=capture.shell)
        metrics["render_hair"]["points_inside_head_exact"] = int(inside_mesh(capture.head, hair.points).sum())
        metrics["render_summary"] = render_summary(metrics)
        log(f"{name}: render hair metrics {time.perf_counter() - t3:.0f} s")
    metrics["case"] = {"name": name, "head": head_params, "groom": groom_params, "strands": strands,
                       "graph": str(graph.relative_to(ROOT) if graph.is_relative_to(ROOT) else graph),
                       "seed_graph_inputs": dict(seed_inputs or {}), "overrides": dict(overrides or {}),
                       "photo_size": [width, height], "seed": seed, "photos_only": photos_only,
                       "seconds": {"synthetic": t1 - t0, "reconstruction": t2 - t1, "metrics": t3 - t2}}
    log(f"{name}: synthetic {t1 - t0:.0f} s, reconstruction {t2 - t1:.0f} s, metrics {t3 - t2:.0f} s")
    if report:
        files = report_files(metrics, details, pred, truth, head=capture.head, capture=capture)
        for rel, blob in files.items():
            (case_dir / "report" / rel).parent.mkdir(parents=True, exist_ok=True)
            (case_dir / "report" / rel).write_bytes(blob)
    return metrics


def parse_assignments(items: list[str], flag: str, *, parse: bool = False) -> dict | None:
    """``NAME=VALUE`` items as a dict (values as text, or as JSON where ``parse``: plain text
    where it is no JSON, e.g. a choice); None, with the error printed, for a malformed one."""
    out: dict = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name or (flag == "--set" and "." not in name):
            shape = "NODE.PARAM=VALUE" if flag == "--set" else "NAME=VALUE"
            print(f"error: {flag} {item!r} is not {shape}", file=sys.stderr)
            return None
        if parse:
            try:
                out[name] = json.loads(value)
                continue
            except json.JSONDecodeError:
                pass
        out[name] = value
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--graph", default=str(SEED_GRAPH),
                    help="the reconstruction graph (default graphs/seed.json; e.g. graphs/reconstruct.json)")
    ap.add_argument("--strands", type=int, default=23_000, help="strands per case (23000, as the paper)")
    ap.add_argument("--paper-size", action="store_true", help="photographs of 2592 x 1944 (default 1296 x 972)")
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma-separated subset of {', '.join(CASES)}")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="out/accuracy", help="where captures, reconstructions and reports go")
    ap.add_argument("--json", help="write every case's metrics to this JSON file")
    ap.add_argument("--report", action="store_true", help="write each case's HTML report under OUT/CASE/report")
    ap.add_argument("--input", action="append", default=[], metavar="NAME=VALUE",
                    help="an input of the graph, e.g. on_exit=pass or max_length=400 (repeatable)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=JSON",
                    help="a node parameter of the graph, e.g. grow.alpha_min=-1 or render_hair.clump=0.3 (repeatable)")
    ap.add_argument("--render-hair", action="store_true",
                    help="also measure the graph's render_hair output (graphs/reconstruct.json's strands.interpolate; "
                         "--input render_strands=N sets its count) against the truth, beside the guides (the strands "
                         "output): a second table, a guides/render summary, per case the JSON's render_hair and "
                         "render_summary keys")
    ap.add_argument("--photos-only", action="store_true",
                    help="reconstruct from each capture's views alone (capture.views_only: photographs, hair and "
                         "head masks, cameras, landmarks; no head mesh, shell, scalp boundary or parting), e.g. "
                         "with --graph graphs/photos_only.json; measured against the same truth, head and shell")
    args = ap.parse_args(argv)
    seed_inputs = parse_assignments(args.input, "--input")
    overrides = parse_assignments(args.set, "--set", parse=True)
    if seed_inputs is None or overrides is None:
        return 2
    from hairgraph.nodes.eval import metrics_table, suite_table

    hairgraph.load_plugins()
    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in names if c not in CASES]
    if unknown:
        print(f"error: unknown cases {unknown}; known: {list(CASES)}", file=sys.stderr)
        return 2
    width, height = (2592, 1944) if args.paper_size else (1296, 972)
    graph = pathlib.Path(args.graph).resolve()
    if not graph.is_file():
        print(f"error: --graph {args.graph!r} is not a file", file=sys.stderr)
        return 2
    out = pathlib.Path(args.out)
    results = {}
    for name in names:
        results[name] = run_case(name, strands=args.strands, width=width, height=height, seed=args.seed,
                                 out=out, report=args.report, log=lambda m: print(m, file=sys.stderr),
                                 seed_inputs=seed_inputs, graph=graph, overrides=overrides,
                                 render_hair=args.render_hair, photos_only=args.photos_only)
        print(f"\n## {name} (done)\n{metrics_table(results[name])}", file=sys.stderr, flush=True)
        if args.json:  # after every case, so a long suite leaves what it finished
            pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            pathlib.Path(args.json).write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    given = "".join(f", {k}={v}" for k, v in {**seed_inputs, **overrides}.items())
    shown = graph.relative_to(ROOT) if graph.is_relative_to(ROOT) else graph
    print(f"\nAccuracy of {shown}{given}, {args.strands} strands per case, photographs {width} x {height}, "
          f"1 mm segments (F1 signed / unsigned; consistency at 3 mm / 30 deg)\n")
    print(suite_table(results))
    if args.render_hair:
        print("\nRender hair (the graph's render_hair output) against the same truth\n")
        print(suite_table({name: m["render_hair"] for name, m in results.items()}))
        print("\n| case | guides / render strands | F1 signed 3mm/30° guides / render (drop; target <= 0.03) "
              "| density CV 2mm guides / render / truth (render closer) | points inside the head (exact) guides / render |")
        print("|---|---|---|---|---|")
        for name, m in results.items():
            r = m["render_summary"]
            g, h = r["guides"], r["render_hair"]
            print(f"| {name} | {g['strands']} / {h['strands']} | {g['f1_signed_3mm_30deg']:.3f} / "
                  f"{h['f1_signed_3mm_30deg']:.3f} ({r['f1_drop']:+.3f}, {'met' if r['f1_target_met'] else 'MISSED'}) | "
                  f"{g['density_cv_2mm']:.3f} / {h['density_cv_2mm']:.3f} / {g['truth_density_cv_2mm']:.3f} "
                  f"({'yes' if r['density_closer_to_truth'] else 'NO'}) | "
                  f"{g['points_inside_head_exact']} / {h['points_inside_head_exact']} |")
    for name, m in results.items():
        print(f"\n## {name}\n{metrics_table(m)}")
        if args.render_hair:
            print(f"\n## {name}: render hair\n{metrics_table(m['render_hair'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
