"""How the shipped reconstruction's cost grows with the strand count: wall, CPU and peak RSS per
node, a log-log plot and the fitted exponent per node.

    python benchmarks/bench_scale.py [--graph graphs/reconstruct.json]
                                     [--counts 5000,23000,100000,200000,500000] [--guides 23000]
                                     [--width 2592 --height 1944] [--jobs 1] [--plot FILE] [--json FILE]

The capture (five views, ``--width`` x ``--height``, a groom of ``--guides`` strands) is made
once. For each count N the graph runs cold (an empty cache) with ``strands`` = min(N,
``--guides``) reconstructed strands and, where the graph has the input, ``render_strands`` = N
render strands interpolated from them (how reconstruct.json makes density); a graph without
``render_strands`` reconstructs N strands. The nodes run one at a time (``--jobs 1``, the
default) so that each node's CPU time (process CPU while it runs, its own threads included)
and peak RSS (the process's resident memory, sampled every 20 ms while it runs) are its own;
the total wall is then the serial one (``--jobs 2`` gives the scheduler's, with CPU and RSS per
node shared between the nodes that overlap). One untimed run at the smallest count goes first
(imports, OpenCL program builds).

Prints a table per count (the nodes, slowest first) and one of wall time against N per node
with the exponent b of a least-squares fit wall ~ N^b over the counts of at least
``--fit-from`` strands (default ``--guides``: below it the guides themselves change); nodes
whose time does not grow with the count (the per-capture work) show b near 0. ``--plot``
writes the log-log plot (PNG), ``--json`` every figure.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import tempfile
import threading
import time

import numpy as np

import hairgraph

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_seed import make_capture  # noqa: E402  (the same capture as bench_seed's)


def _rss() -> int:
    """The process's resident set size, bytes (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


class NodeMeter(hairgraph.Observer):
    """Per node: wall (the engine's seconds), CPU (process CPU from running to done) and the
    peak RSS while it ran (a sampler thread)."""

    def __init__(self, interval: float = 0.02) -> None:
        self.nodes: dict[str, dict] = {}
        self.types: dict[str, str] = {}
        self._lock = threading.Lock()
        self._running: dict[str, tuple[float, int]] = {}
        self._peak: dict[str, int] = {}
        self.peak_total = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, args=(interval,), daemon=True)
        self._thread.start()

    def _sample(self, interval: float) -> None:
        while not self._stop.wait(interval):
            rss = _rss()
            with self._lock:
                self.peak_total = max(self.peak_total, rss)
                for node in self._running:
                    self._peak[node] = max(self._peak.get(node, 0), rss)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()

    def run_started(self, nodes):
        self.types.update(nodes)

    def node_state(self, node_id, state, *, seconds=None, error=None):
        with self._lock:
            if state == "running":
                self._running[node_id] = (time.process_time(), _rss())
                self._peak[node_id] = _rss()
            elif state in ("done", "failed") and node_id in self._running:
                cpu0, _ = self._running.pop(node_id)
                self.nodes[node_id] = {"type": self.types.get(node_id, ""), "wall_s": seconds or 0.0,
                                       "cpu_s": time.process_time() - cpu0,
                                       "peak_rss_gib": max(self._peak.pop(node_id, 0), _rss()) / 2 ** 30}


def fit_exponent(counts: list[int], times: list[float]) -> float | None:
    """b of the least-squares fit log t = a + b log N (None for fewer than two counts or a zero time)."""
    if len(counts) < 2 or min(times) <= 0:
        return None
    return float(np.polyfit(np.log(counts), np.log(times), 1)[0])


def plot(path: pathlib.Path, counts: list[int], walls: dict[str, list[float]], exps: dict[str, float | None],
         total: list[float]) -> None:
    """A log-log plot of wall time against strands per node (OpenCV drawing, as the project's
    other figures: no plotting library)."""
    import cv2

    w, h, m = 1100, 760, 90
    img = np.full((h, w, 3), 255, np.uint8)
    series = {"total": total, **walls}
    vals = [v for s in series.values() for v in s if v > 0]
    t_lo, t_hi = np.log10(max(min(vals), 1e-3)), np.log10(max(vals))
    n_lo, n_hi = np.log10(min(counts)), np.log10(max(counts))
    t_lo, t_hi = np.floor(t_lo), np.ceil(t_hi)

    def xy(n, t):
        x = m + (np.log10(n) - n_lo) / max(n_hi - n_lo, 1e-9) * (w - 2 * m - 260)
        y = h - m - (np.log10(max(t, 10 ** t_lo)) - t_lo) / max(t_hi - t_lo, 1e-9) * (h - 2 * m)
        return int(round(x)), int(round(y))

    font = cv2.FONT_HERSHEY_SIMPLEX
    for e in range(int(t_lo), int(t_hi) + 1):
        y = xy(counts[0], 10 ** e)[1]
        cv2.line(img, (m, y), (w - m - 260, y), (225, 225, 225), 1)
        cv2.putText(img, f"{10 ** e:g} s", (10, y + 5), font, 0.5, (60, 60, 60), 1, cv2.LINE_AA)
    for n in counts:
        x = xy(n, 10 ** t_lo)[0]
        cv2.line(img, (x, m), (x, h - m), (225, 225, 225), 1)
        cv2.putText(img, f"{n:,}", (x - 30, h - m + 25), font, 0.5, (60, 60, 60), 1, cv2.LINE_AA)
    cv2.putText(img, "strands", (w // 2 - 160, h - 25), font, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "wall time per node against strands (log-log); b: fitted exponent", (m, 40), font, 0.65,
                (0, 0, 0), 1, cv2.LINE_AA)
    rng = np.random.default_rng(1)
    for k, (name, ts) in enumerate(sorted(series.items(), key=lambda kv: -max(kv[1]))[:14]):
        colour = (0, 0, 0) if name == "total" else tuple(int(c) for c in rng.integers(0, 200, 3))
        pts = [xy(n, t) for n, t in zip(counts, ts)]
        for a, b in zip(pts, pts[1:]):
            cv2.line(img, a, b, colour, 3 if name == "total" else 2, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, p, 4, colour, -1, cv2.LINE_AA)
        b = exps.get(name)
        label = f"{name}" + (f"  b={b:.2f}" if b is not None else "")
        cv2.putText(img, label, (w - m - 240, m + 22 * k), font, 0.5, colour, 1, cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--graph", default=str(ROOT / "graphs" / "reconstruct.json"))
    ap.add_argument("--counts", default="5000,23000,100000,200000,500000")
    ap.add_argument("--guides", type=int, default=23_000)
    ap.add_argument("--fit-from", type=int, default=None, help="fit the exponents over counts >= this "
                    "(default: --guides)")
    ap.add_argument("--width", type=int, default=2592)
    ap.add_argument("--height", type=int, default=1944)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--plot", default=None, help="log-log plot PNG")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    counts = sorted(int(c) for c in args.counts.split(","))
    hairgraph.load_plugins()
    graph = hairgraph.load_graph(args.graph)
    has_render = "render_strands" in graph.inputs
    results: dict[int, dict] = {}
    with tempfile.TemporaryDirectory(prefix="hairgraph-bench-scale-") as tmp:
        tmp = pathlib.Path(tmp)
        capture = tmp / "capture"
        print(f"making the capture: {args.guides} strands, 5 x {args.width} x {args.height} ...", flush=True)
        make_capture(capture, args.guides, args.width, args.height)
        # a warm-up run at the smallest count: imports, OpenCL program builds and the page cache
        # are not the first count's cost
        warm = {"capture": str(capture), "strands": min(counts[0], args.guides) if has_render else counts[0]}
        if has_render:
            warm["render_strands"] = counts[0]
        hairgraph.execute(graph, inputs=warm, out_dir=tmp / "out" / "warm", cache=None, jobs=args.jobs
                          ).raise_for_error()
        for n in counts:
            inputs = {"capture": str(capture), "strands": min(n, args.guides) if has_render else n}
            if has_render:
                inputs["render_strands"] = n
            meter = NodeMeter()
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                hairgraph.execute(graph, inputs=inputs, out_dir=tmp / "out" / str(n),
                                  cache=hairgraph.Cache(tmp / f"cache-{n}"), jobs=args.jobs,
                                  observer=meter).raise_for_error()
            finally:
                meter.close()
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            results[n] = {"inputs": inputs, "wall_s": wall, "cpu_s": cpu, "peak_rss_gib": meter.peak_total / 2 ** 30,
                          "nodes": meter.nodes, "load": os.getloadavg()[0]}
            print(f"\n## {n:,} strands ({inputs}): wall {wall:.1f} s, CPU {cpu:.1f} s, peak RSS "
                  f"{meter.peak_total / 2 ** 30:.2f} GiB, load {os.getloadavg()[0]:.1f}")
            print("| node | type | wall s | CPU s | peak RSS GiB |\n|---|---|---|---|---|")
            for node, r in sorted(meter.nodes.items(), key=lambda kv: -kv[1]["wall_s"]):
                print(f"| {node} | {r['type']} | {r['wall_s']:.2f} | {r['cpu_s']:.2f} | {r['peak_rss_gib']:.2f} |")
            sys.stdout.flush()
    fit_from = args.fit_from if args.fit_from is not None else args.guides
    fit_counts = [n for n in counts if n >= fit_from] or counts
    nodes = sorted({k for r in results.values() for k in r["nodes"]})
    walls = {k: [results[n]["nodes"].get(k, {}).get("wall_s", 0.0) for n in counts] for k in nodes}
    exps = {k: fit_exponent(fit_counts, [walls[k][counts.index(n)] for n in fit_counts]) for k in nodes}
    total = [results[n]["wall_s"] for n in counts]
    exps["total"] = fit_exponent(fit_counts, [results[n]["wall_s"] for n in fit_counts])
    print(f"\n## wall s against strands (exponent b fitted over {', '.join(f'{n:,}' for n in fit_counts)})")
    print("| node | " + " | ".join(f"{n:,}" for n in counts) + " | b |")
    print("|---|" + "---|" * (len(counts) + 1))
    for k in ["total"] + sorted(nodes, key=lambda k: -walls[k][-1]):
        ts = total if k == "total" else walls[k]
        b = exps.get(k)
        print(f"| {k} | " + " | ".join(f"{t:.2f}" for t in ts) + f" | {'-' if b is None else f'{b:.2f}'} |")
    print("| peak RSS GiB | " + " | ".join(f"{results[n]['peak_rss_gib']:.2f}" for n in counts) + " | |")
    if args.plot:
        plot(pathlib.Path(args.plot), counts, walls, exps, total)
        print(f"plot: {args.plot}")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"counts": counts, "fit_counts": fit_counts, "exponents": exps,
                                                       "runs": {str(n): r for n, r in results.items()}}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
