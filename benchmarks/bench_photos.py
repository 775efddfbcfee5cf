"""Speed of ``eval.photos`` on the accuracy suite's captures at the paper's photo size.

    python benchmarks/bench_photos.py [--cases straight-centre,bob-side,wavy] [--size 2592x1944]
                                      [--strands 23000] [--repeat 3] [--groom truth|reconstruct]

Each case's capture (``benchmarks/accuracy.py``'s ``synthetic_graph``: served from the engine's
cache where accuracy.py made it) is scored with the node as a graph runs it (every view,
the default working size, pictures included), ``--repeat`` times. The groom is the true one
(23,000 strands x 200 points) or, with ``--groom reconstruct``, graphs/reconstruct.json's
reconstruction of it (1 mm segments, as the graph exports). Prints each run's wall time, the
median per case and the median over all runs (the issue's acceptance: < 20 s per capture),
and the process's CPU time (all threads: on a machine shared with other jobs the wall time
grows, the CPU time much less) and the load average beside each case.

``eval.photos`` remembers the photographs' side of each view (working-size pixels, mask,
Gabor orientation) for the last capture it scored, so the second and later runs on a capture
only render and filter the groom; ``--cold`` clears that memo before every run (each run as
the first on its capture), and the first run of each case is printed on its own either way.
``--from-disk`` takes a case's capture and true groom from ``--out`` where an earlier run
left them (``<case>/capture``, its ``truth/groom.usda``) instead of from the engine, whose
cache misses whenever the groom's nodes change (a few minutes per case): for comparing two
checkouts of the render and eval nodes on the same captures; ``--metrics-out DIR`` writes each
case's metrics dict there (``DIR/<case>.json``) to check that two checkouts score alike.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import accuracy  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    import hairgraph
    from hairgraph.nodes._opencl import available
    from hairgraph.nodes.capture import load_capture
    from hairgraph.nodes.eval import photos

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(accuracy.TARGET_CASES))
    ap.add_argument("--size", default="2592x1944", help="photo size WxH (2592x1944, the paper's)")
    ap.add_argument("--strands", type=int, default=23_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--groom", choices=("truth", "reconstruct"), default="truth")
    ap.add_argument("--out", default="out/bench_photos")
    ap.add_argument("--cold", action="store_true", help="forget the photographs between runs")
    ap.add_argument("--from-disk", action="store_true", help="captures and true grooms from --out where present")
    ap.add_argument("--metrics-out", default=None,
                    help="write each case's metrics (the last run's) to DIR/<case>.json, to compare two checkouts")
    args = ap.parse_args(argv)
    width, height = (int(x) for x in args.size.lower().split("x"))
    hairgraph.load_plugins()
    print(f"eval.photos, {args.groom} groom, photographs {width} x {height}, OpenCL: {available()}")
    all_runs, all_cpu, medians = [], [], {}
    for case in [c.strip() for c in args.cases.split(",") if c.strip()]:
        head_params, groom_params = accuracy.CASES[case]
        case_dir = pathlib.Path(args.out) / case
        on_disk = case_dir / "capture" / "truth" / "groom.usda"
        if args.from_disk and on_disk.exists() and args.groom == "truth":
            from hairgraph.nodes.usd import read_strands

            groom = read_strands(on_disk)
        else:
            synth = hairgraph.execute(accuracy.synthetic_graph(head_params, groom_params, strands=args.strands,
                                                               width=width, height=height, seed=0), out_dir=case_dir)
            groom = synth.outputs["truth"]
        if args.groom == "reconstruct":
            groom = hairgraph.execute(ROOT / "graphs" / "reconstruct.json",
                                      inputs={"capture": str(case_dir / "capture"), "strands": args.strands},
                                      out_dir=case_dir / "reconstruct", outputs=["strands"],
                                      inputs_from_text=True).outputs["strands"]
        capture = load_capture(case_dir / "capture")
        runs, cpus = [], []
        load0 = os.getloadavg()[0]
        for _ in range(args.repeat):
            if args.cold:
                from hairgraph.nodes.eval import _photos

                getattr(_photos, "_photo_memo", {}).clear()
            t0, c0 = time.perf_counter(), time.process_time()
            out = photos(capture, groom)
            runs.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        all_cpu += cpus
        if args.metrics_out:
            import json

            pathlib.Path(args.metrics_out).mkdir(parents=True, exist_ok=True)
            (pathlib.Path(args.metrics_out) / f"{case}.json").write_text(json.dumps(out.metrics, indent=1, sort_keys=True))
        o = out.metrics["overall"]
        medians[case] = statistics.median(runs)
        all_runs += runs
        print(f"{case:16s} {len(groom)} strands, {len(groom.points)} points: "
              + ", ".join(f"{r:.1f}" for r in runs) + f" s; median {medians[case]:.1f} s, CPU "
              f"{statistics.median(cpus):.1f} s "
              f"(IoU {o['silhouette']['iou']:.3f}, orientation median {o['orientation']['median_deg']:.1f} deg); "
              f"first run {runs[0]:.1f} s, CPU {cpus[0]:.1f} s; CPU per run "
              + ", ".join(f"{c:.1f}" for c in cpus)
              + f" s; load {load0:.2f} -> {os.getloadavg()[0]:.2f}", flush=True)
    print(f"median over {len(all_runs)} runs: {statistics.median(all_runs):.1f} s per capture, CPU time "
          f"{statistics.median(all_cpu):.1f} s (all threads of the process, OpenCL's included) "
          f"(cases: {', '.join(f'{k} {v:.1f} s' for k, v in medians.items())})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
