"""``hairgraph eval PRED GT [--json FILE] [--report DIR]``: strand accuracy from the shell.

Registered through the engine's ``hairgraph.commands`` entry point
(:func:`register_command`). Either side may be any USD file (every BasisCurves prim) or a
USC-HairSalon ``.data`` file. Exit 0 on success, 2 on bad input (a clear message on stderr).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

__all__ = ["register_command", "load_strands", "run_eval"]

EXIT_OK, EXIT_BAD_INPUT = 0, 2
_USD = (".usd", ".usda", ".usdc", ".usdz")


def load_strands(path: str | pathlib.Path, *, data_units: str = "m"):
    """Strands from a USD file or a USC-HairSalon ``.data`` file (by extension)."""
    from hairgraph import NodeError
    from ..usd import read_hair_data, read_strands
    path = pathlib.Path(path)
    ext = path.suffix.lower()
    if ext == ".data":
        return read_hair_data(path, units=data_units)
    if ext in _USD:
        return read_strands(path)
    raise NodeError(f"{path}: unknown strand file type {ext!r} (USD {', '.join(_USD)} or .data)", input="path")


def run_eval(args: argparse.Namespace) -> int:
    from hairgraph import HairgraphError, NodeError
    from ._metrics import strand_metrics
    from ._report import metrics_json, report_files
    from ._table import metrics_table
    try:
        pred = load_strands(args.pred, data_units=args.data_units)
        truth = load_strands(args.truth, data_units=args.data_units)
        if len(truth) == 0:
            raise NodeError(f"{args.truth}: the ground truth has no strands", input="truth")
        head = shell = None
        if args.head or args.shell:
            from ..mesh import load_mesh
            head = load_mesh(args.head) if args.head else None
            shell = load_mesh(args.shell) if args.shell else None
    except (HairgraphError, OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    details: dict = {}
    metrics = strand_metrics(pred, truth, segment_length=args.segment_length, backend=args.backend,
                             head=head, shell=shell, details=details)
    metrics["pred"]["file"] = str(args.pred)
    metrics["truth"]["file"] = str(args.truth)
    print(metrics_table(metrics))
    if args.json:
        pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        pathlib.Path(args.json).write_bytes(metrics_json(metrics))
    if args.report:
        files = report_files(metrics, details, pred, truth, head=head, renders=not args.no_renders)
        out = pathlib.Path(args.report)
        for name, blob in files.items():
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            (out / name).write_bytes(blob)
        print(f"report: {out / 'index.html'}")
    return EXIT_OK


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def register_command(subparsers) -> argparse.ArgumentParser:
    """Add ``eval`` to the ``hairgraph`` command line (``hairgraph.commands`` entry point)."""
    p = subparsers.add_parser(
        "eval", help="strand accuracy of a prediction against ground truth",
        description="Precision / recall / F1 (signed and unsigned) and strand consistency at the "
                    "contracts.md thresholds, plus surface orientation error, density uniformity and "
                    "coverage. PRED and GT: USD files (every BasisCurves prim) or USC-HairSalon .data.")
    p.add_argument("pred", help="predicted strands (.usd/.usda/.usdc/.usdz or .data)")
    p.add_argument("truth", metavar="GT", help="ground-truth strands (.usd/.usda/.usdc/.usdz or .data)")
    p.add_argument("--json", metavar="FILE", help="write the metrics as JSON (hairgraph.eval/2)")
    p.add_argument("--report", metavar="DIR", help="write the HTML report (figures, renders, metrics.json)")
    p.add_argument("--segment-length", type=_positive, default=1.0, help="resampling segment length, mm (1)")
    p.add_argument("--backend", choices=("auto", "numpy", "opencl"), default="auto",
                   help="point matching: OpenCL grid scan where available (auto), or SciPy KD-tree")
    p.add_argument("--head", metavar="MESH", help="head mesh: counts predicted points inside it")
    p.add_argument("--shell", metavar="MESH", help="hair shell mesh: counts predicted points outside it")
    p.add_argument("--data-units", choices=("m", "cm", "mm"), default="m",
                   help="length unit of .data files (USC-HairSalon: m)")
    p.add_argument("--no-renders", action="store_true", help="leave the renders out of the report")
    p.set_defaults(func=run_eval)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run ``eval`` standalone (``python -m hairgraph.nodes.eval._cli PRED GT ...``)."""
    parser = argparse.ArgumentParser(prog="hairgraph")
    register_command(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["eval", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
