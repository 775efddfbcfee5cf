"""``hairgraph eval GROOM [GT] [--capture DIR] [--json FILE] [--report DIR] [--run REPORT]``: strand accuracy
against ground truth, photo consistency against a capture, or both, from the shell.

Registered through the engine's ``hairgraph.commands`` entry point
(:func:`register_command`). Either groom may be any USD file (every BasisCurves prim) or a
USC-HairSalon ``.data`` file; ``--capture`` is a capture folder (contracts.md). With GT
alone the JSON is the strand metrics (``hairgraph.eval/2``); with ``--capture`` alone it is
the photo metrics (``hairgraph.eval.photos/1``); with both, the strand metrics with the
photo metrics under ``"photos"``. The report has a section per measure; with ``--run`` (the
``hairgraph execute --report`` file of the run that made GROOM) it names the graph and the
parameters that produced it. Exit 0 on success, 2 on bad input (a clear message on stderr).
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
    from ._photo_report import photo_pictures, photo_report_files, photo_table, photos_json
    from ._photos import PhotoSettings, photo_metrics
    from ._report import metrics_json, provenance_from_run_report, report_files, with_provenance
    from ._table import metrics_table
    if args.truth is None and args.capture is None:
        print("error: nothing to compare the groom with: give a ground truth GT, --capture DIR, or both",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    provenance = None
    if getattr(args, "run", None):
        try:
            provenance = provenance_from_run_report(json.loads(pathlib.Path(args.run).read_text()))
        except (OSError, ValueError) as exc:
            print(f"error: --run {args.run}: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        pred = load_strands(args.pred, data_units=args.data_units)
        truth = None
        if args.truth is not None:
            truth = load_strands(args.truth, data_units=args.data_units)
            if len(truth) == 0:
                raise NodeError(f"{args.truth}: the ground truth has no strands", input="truth")
        head = shell = capture = None
        if args.head or args.shell:
            from ..mesh import load_mesh
            head = load_mesh(args.head) if args.head else None
            shell = load_mesh(args.shell) if args.shell else None
        if args.capture is not None:
            from ..capture import load_capture
            if not pathlib.Path(args.capture).is_dir():
                raise NodeError(f"--capture {args.capture}: no such capture folder", input="capture")
            capture = load_capture(args.capture)
    except (HairgraphError, OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    metrics = details = None
    if truth is not None:
        details = {}
        if capture is not None:  # the capture's head and shell shape the hair region unless given
            head = head if head is not None else capture.head
            shell = shell if shell is not None else capture.shell
        metrics = strand_metrics(pred, truth, segment_length=args.segment_length, backend=args.backend,
                                 head=head, shell=shell, details=details)
        metrics["pred"]["file"] = str(args.pred)
        metrics["truth"]["file"] = str(args.truth)
        print(metrics_table(metrics))
    photos = photo_files = None
    if capture is not None:
        views: list = []
        if head is None and capture.head is None:
            head = _groom_head(args.pred)  # a capture of photographs alone: the groom's own head
        try:
            photos = photo_metrics(capture, pred, head, settings=PhotoSettings(max_width=args.max_width), details=views)
        except HairgraphError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        photos["groom"]["file"] = str(args.pred)
        photos["capture"] = str(args.capture)
        if metrics is not None:
            print()
        print(photo_table(photos))
        if args.report:
            photo_files = photo_report_files(photos, photo_pictures(views)[0])
    if args.json:
        pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        if metrics is not None:
            blob = metrics_json({**metrics, **({"photos": photos} if photos is not None else {})})
        else:
            blob = photos_json(photos)
        pathlib.Path(args.json).write_bytes(blob)
    if args.report:
        if metrics is not None:
            files = report_files(metrics, details, pred, truth, head=head, capture=capture,
                                 renders=not args.no_renders, photos=photo_files, provenance=provenance)
        else:
            files = dict(photo_files)
            files["index.html"] = with_provenance(files["index.html"], provenance)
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


def _width(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a width in pixels (>= 64), got {text!r}") from None
    if v < 64:
        raise argparse.ArgumentTypeError(f"expected a width in pixels (>= 64), got {text!r}")
    return v


def _groom_head(path):
    """The head a groom file carries (``/Groom/Head``, contracts.md), to occlude its hair in the
    photo-consistency renders where the capture has no head mesh (photographs alone: without a
    head, hair behind it shows through the face and counts as hair outside the masks); None,
    with a note, where the file has none."""
    from hairgraph import HairgraphError

    from ..usd import read_mesh

    try:
        head = read_mesh(path, prim_path="/Groom/Head")
    except (HairgraphError, OSError, ValueError):
        print("note: neither the capture nor the groom has a head mesh (give --head): nothing occludes the hair "
              "in the photo-consistency renders", file=sys.stderr)
        return None
    print(f"note: the capture has no head mesh: the groom's /Groom/Head ({len(head.faces)} faces) occludes the hair "
          "in the photo-consistency renders", file=sys.stderr)
    return head


def register_command(subparsers) -> argparse.ArgumentParser:
    """Add ``eval`` to the ``hairgraph`` command line (``hairgraph.commands`` entry point)."""
    p = subparsers.add_parser(
        "eval", help="strand accuracy against ground truth, photo consistency against a capture",
        description="Against ground truth GT: precision / recall / F1 (signed and unsigned) and strand "
                    "consistency at the contracts.md thresholds, plus surface orientation error, density "
                    "uniformity and coverage. Against a capture (--capture DIR, no ground truth needed): the "
                    "groom rendered through every camera, its silhouette IoU with the hair masks, its 2D "
                    "orientation against the photographs', direction away from the parting, colour. Give GT, "
                    "--capture or both. GROOM and GT: USD files (every BasisCurves prim) or USC-HairSalon .data.")
    p.add_argument("pred", metavar="GROOM", help="the groom: predicted strands (.usd/.usda/.usdc/.usdz or .data)")
    p.add_argument("truth", metavar="GT", nargs="?", default=None,
                   help="ground-truth strands (.usd/.usda/.usdc/.usdz or .data); optional with --capture")
    p.add_argument("--capture", metavar="DIR", help="a capture folder: score the groom against its photographs")
    p.add_argument("--max-width", type=_width, default=1296,
                   help="photo consistency at most this many pixels wide (views scaled down; 1296)")
    p.add_argument("--json", metavar="FILE",
                   help="write the metrics as JSON (hairgraph.eval/2; hairgraph.eval.photos/1 with --capture alone)")
    p.add_argument("--report", metavar="DIR", help="write the HTML report (figures, renders, metrics.json)")
    p.add_argument("--run", metavar="REPORT.json",
                   help="the run report (hairgraph execute --report) of the run that made GROOM: the HTML report "
                        "names its graph file, hash, inputs and every node's parameters")
    p.add_argument("--segment-length", type=_positive, default=1.0, help="resampling segment length, mm (1)")
    p.add_argument("--backend", choices=("auto", "numpy", "opencl"), default="auto",
                   help="point matching: OpenCL grid scan where available (auto), or SciPy KD-tree")
    p.add_argument("--head", metavar="MESH", help="head mesh: counts predicted points inside it; occludes the "
                   "hair in the photo-consistency renders (default there: the capture's head, else the groom's "
                   "/Groom/Head)")
    p.add_argument("--shell", metavar="MESH", help="hair shell mesh: counts predicted points outside it")
    p.add_argument("--data-units", choices=("m", "cm", "mm"), default="m",
                   help="length unit of .data files (USC-HairSalon: m)")
    p.add_argument("--no-renders", action="store_true", help="leave the renders out of the report")
    p.set_defaults(func=run_eval)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run ``eval`` standalone (``python -m hairgraph.nodes.eval._cli GROOM [GT] [--capture DIR] ...``)."""
    parser = argparse.ArgumentParser(prog="hairgraph")
    register_command(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["eval", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
