"""One graph over many capture folders: :func:`run_batch` and ``hairgraph batch``.

Every capture folder matching a glob becomes one run of the graph with its graph input
``capture`` set to that folder and its files written to ``OUT/<capture folder name>/``.
The runs share one executor (local threads or a Dask cluster) and one cache, and run
several at once; each run is separate, so a bad capture fails alone with its error while
the others complete. A summary table closes the batch; the exit code is 1 if any failed.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import glob
import os
import pathlib
import sys
import threading
import time
from typing import Any, Iterable, Mapping, Sequence, TextIO

from ._cache import Cache
from ._errors import GraphError, HairgraphError, Problem
from ._executor import Executor, LocalExecutor
from ._graph import Graph, pointer
from ._run import Observer, execute

__all__ = ["run_batch", "BatchResult", "CaptureResult", "find_captures", "capture_names", "open_executor",
           "add_executor_options", "register_command", "BATCH_REPORT_FORMAT", "CAPTURE_INPUT"]

BATCH_REPORT_FORMAT = "hairgraph.batch-report/1"
CAPTURE_INPUT = "capture"
_DEFAULT = object()


# --------------------------------------------------------------------------- executors


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """``--executor local|dask`` and ``--scheduler ADDRESS`` (shared by execute and batch)."""
    parser.add_argument("--executor", choices=("local", "dask"), default=None,
                        help="where nodes run: threads in this process (local, the default) or a Dask cluster "
                             "(needs hairgraph[dask]; a local cluster of --jobs worker processes unless "
                             "--scheduler is given)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (implies "
                             "--executor dask; the cache and input paths must be shared with the workers)")


def open_executor(kind: str | None = None, scheduler: str | None = None, jobs: int | None = None) -> Executor:
    """The executor ``--executor`` / ``--scheduler`` ask for (use it as a context manager)."""
    if kind == "local" and scheduler:
        raise HairgraphError("--scheduler needs --executor dask")
    if kind == "dask" or scheduler:
        from ._dask import DaskExecutor

        return DaskExecutor(scheduler, workers=jobs)
    return LocalExecutor(jobs)


# --------------------------------------------------------------------------- captures


def find_captures(pattern: str | os.PathLike) -> list[pathlib.Path]:
    """The folders matching a glob (``**`` recurses), sorted; files are ignored."""
    pattern = os.path.expanduser(os.fspath(pattern))
    found = sorted({pathlib.Path(p) for p in glob.glob(pattern, recursive=True) if os.path.isdir(p)})
    if not found:
        raise HairgraphError(f"no capture folder matches {pattern!r}")
    return found


def capture_names(paths: Sequence[pathlib.Path]) -> list[str]:
    """Output folder names: each capture folder's name, or, where names repeat, its path
    below the folders' common parent (``shotA/capture``)."""
    names = [p.name or p.resolve().name for p in paths]
    if len(set(names)) == len(names):
        return names
    resolved = [p.resolve() for p in paths]
    common = pathlib.Path(os.path.commonpath([str(p) for p in resolved]))
    return [p.relative_to(common).as_posix() if p != common else p.name for p in resolved]


# --------------------------------------------------------------------------- results


@dataclasses.dataclass
class CaptureResult:
    """One capture's run in a batch.

    Attributes
    ----------
    name : str
        Its output folder's name below the batch's output folder.
    path : pathlib.Path
        The capture folder.
    status : str
        ``"ok"``, ``"failed"``, ``"cancelled"`` (the batch was interrupted) or ``"queued"``.
    seconds : float or None
        Wall time of its run.
    error : str or None
        Why it failed.
    out : pathlib.Path or None
        Its output folder.
    report : dict or None
        The run report (``hairgraph.report/1``).
    files : list of pathlib.Path
        Files written.
    """

    name: str
    path: pathlib.Path
    status: str = "queued"
    seconds: float | None = None
    error: str | None = None
    out: pathlib.Path | None = None
    report: dict[str, Any] | None = None
    files: list[pathlib.Path] = dataclasses.field(default_factory=list)
    nodes_done: int = 0
    nodes_total: int = 0

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, "path": str(self.path), "status": self.status, "seconds": self.seconds,
                "error": self.error, "out": str(self.out) if self.out is not None else None,
                "files": [str(f) for f in self.files], "report": self.report}


@dataclasses.dataclass
class BatchResult:
    """What :func:`run_batch` returns: one :class:`CaptureResult` per capture, in order."""

    captures: list[CaptureResult]
    seconds: float
    graph: str = ""
    executor: str = "local"
    interrupted: bool = False

    @property
    def ok(self) -> bool:
        return all(c.status == "ok" for c in self.captures)

    @property
    def failed(self) -> list[CaptureResult]:
        return [c for c in self.captures if c.status != "ok"]

    def report(self) -> dict[str, Any]:
        return {"format": BATCH_REPORT_FORMAT, "graph": self.graph, "executor": self.executor,
                "seconds": round(self.seconds, 6), "ok": sum(c.status == "ok" for c in self.captures),
                "failed": sum(c.status == "failed" for c in self.captures),
                "captures": [c.as_json() for c in self.captures]}


class BatchObserver:
    """Receives a batch's events (from any thread)."""

    def batch_started(self, captures: list[CaptureResult]) -> None:
        """The batch began; ``captures`` are updated in place as their runs progress."""

    def capture_started(self, capture: CaptureResult) -> None:
        """A capture's run began."""

    def capture_progress(self, capture: CaptureResult) -> None:
        """A node of a capture finished (``nodes_done`` of ``nodes_total``)."""

    def capture_finished(self, capture: CaptureResult) -> None:
        """A capture's run ended (``status`` says how)."""


class _CaptureObserver(Observer):
    """Counts a capture's finished nodes; stops its run when the batch is interrupted.

    The engine stops a run on a :class:`KeyboardInterrupt` in its scheduler thread (the
    thread that called :func:`execute`, which is this capture's) and stops a running node
    on one raised from its ``ctx.progress``: on the batch's Ctrl-C both are raised from
    here, once each.
    """

    def __init__(self, capture: CaptureResult, batch: BatchObserver, stop: threading.Event) -> None:
        self.capture = capture
        self.batch = batch
        self.stop = stop
        self.thread = threading.current_thread()
        self.stopping = False

    def run_started(self, nodes: Mapping[str, str]) -> None:
        self.capture.nodes_total = len(nodes)

    def node_state(self, node_id: str, state: str, *, seconds: float | None = None, error: str | None = None) -> None:
        if state in ("cached", "done"):
            self.capture.nodes_done += 1
            self.batch.capture_progress(self.capture)
        if self.stop.is_set() and not self.stopping and threading.current_thread() is self.thread:
            self.stopping = True  # once: the run's own cancellation then reports its nodes
            raise KeyboardInterrupt("batch interrupted")

    def node_progress(self, node_id: str, done: float, total: float | None, message: str) -> None:
        if self.stop.is_set() and threading.current_thread() is not self.thread:
            raise KeyboardInterrupt("batch interrupted")  # stops the node (its ctx.progress)


# --------------------------------------------------------------------------- running


def run_batch(graph: Graph | str | os.PathLike | Mapping[str, Any], captures: Iterable[str | os.PathLike], *,
              out_dir: str | os.PathLike = "out", inputs: Mapping[str, Any] | None = None,
              overrides: Mapping[str, Any] | None = None, cache: Cache | str | os.PathLike | None | Any = _DEFAULT,
              executor: Executor | None = None, jobs: int | None = None, parallel: int | None = None,
              observer: BatchObserver | None = None, inputs_from_text: bool = False,
              isolate: bool = False) -> BatchResult:
    """Run ``graph`` once per capture folder.

    Parameters
    ----------
    graph : Graph, path or dict
        A graph with an input named ``capture`` (a folder).
    captures : iterable of paths
        The capture folders (see :func:`find_captures`).
    out_dir : path
        Each capture's files go to ``out_dir/<name>/`` (:func:`capture_names`).
    inputs, overrides : dict, optional
        Other graph inputs and parameter overrides, the same for every capture.
    cache : Cache, path or None
        Shared by all runs (default: the user cache); None runs without one.
    executor : Executor, optional
        Shared by all runs (default: a :class:`LocalExecutor` of ``jobs`` threads).
    parallel : int, optional
        Captures run at once. Default: one on the local executor (its threads then serve
        one capture's nodes: native libraries such as pymeshlab and USD are not safe to
        call from two threads at once, and a batch runs the same nodes side by side);
        on Dask, the cluster's worker threads (each node runs in a worker process).
    observer : BatchObserver, optional
        Receives per-capture events.
    isolate : bool
        Run each capture's graph in a child process (``python -m hairgraph._isolate``, its
        own local executor of ``jobs`` threads, the same cache), so that a crash in native
        code (a segmentation fault in a file loader) fails that capture alone instead of
        ending the batch. ``hairgraph batch`` does this on the local executor. The node
        libraries must be installed or named by ``HAIRGRAPH_PLUGINS`` (the child loads them
        as the command line does); ignored with a Dask executor (nodes run in worker
        processes there already) and when an input cannot travel as JSON.

    Returns
    -------
    BatchResult
        Never raises for a failed capture: its :class:`CaptureResult` holds the error.
        Ctrl-C stops the runs (finished nodes stay cached) and returns with
        ``interrupted`` set.
        Raises :class:`GraphError` if the graph is invalid or has no ``capture`` input.
    """
    from ._graph import load_graph
    from ._plugins import load_plugins

    t0 = time.perf_counter()
    if not isinstance(graph, Graph):
        load_plugins()
        graph = load_graph(graph, validate=False)
    if overrides:
        graph = graph.with_overrides(overrides)
    graph.validate()
    if CAPTURE_INPUT not in graph.inputs:
        raise GraphError([Problem(pointer("inputs"), f"a batch needs a graph input named {CAPTURE_INPUT!r} (the "
                                                     f"capture folder); this graph has {sorted(graph.inputs) or 'none'}")],
                         graph.source)
    inputs = dict(inputs or {})
    if CAPTURE_INPUT in inputs:
        raise HairgraphError(f"the {CAPTURE_INPUT!r} input is set per capture by --captures")
    paths = [pathlib.Path(p) for p in captures]
    names = capture_names(paths)
    out_root = pathlib.Path(out_dir)
    results = [CaptureResult(n, p, out=out_root / n) for n, p in zip(names, paths)]
    if cache is _DEFAULT:
        cache = Cache()
    elif cache is not None and not isinstance(cache, Cache):
        cache = Cache(cache)
    from ._isolate import execute_isolated, jsonable_inputs

    if executor is not None and hasattr(executor, "run_graph"):
        isolate = False  # Dask: every node runs in a worker process already
    if isolate and jsonable_inputs(inputs) is None:
        isolate = False
    own_executor = executor is None and not isolate
    if not isolate:
        executor = executor or LocalExecutor(jobs)
    observer = observer or BatchObserver()
    stop = threading.Event()
    observer.batch_started(results)

    def one(res: CaptureResult) -> None:
        if stop.is_set():
            res.status = "cancelled"
            return
        res.status = "running"
        observer.capture_started(res)
        t = time.perf_counter()
        if isolate:
            def on_event(msg: dict[str, Any]) -> None:
                if msg.get("event") == "run_started":
                    res.nodes_total = int(msg.get("nodes") or 0)
                elif msg.get("event") == "node" and msg.get("state") in ("cached", "done"):
                    res.nodes_done += 1
                    observer.capture_progress(res)

            try:
                got = execute_isolated(graph, {**inputs, CAPTURE_INPUT: res.path}, out_dir=res.out, cache=cache,
                                       jobs=jobs, inputs_from_text=inputs_from_text, on_event=on_event, stop=stop)
                res.status, res.error, res.report = got["status"], got["error"], got["report"]
                res.files = [pathlib.Path(f) for f in got["files"]]
            except KeyboardInterrupt:
                res.status, res.error = "cancelled", "interrupted"
            finally:
                res.seconds = time.perf_counter() - t
                observer.capture_finished(res)
            return
        try:
            run = execute(graph, {**inputs, CAPTURE_INPUT: res.path}, out_dir=res.out, cache=cache,
                          executor=executor, observer=_CaptureObserver(res, observer, stop), check=False,
                          inputs_from_text=inputs_from_text)
            res.report = run.report
            res.files = list(run.files)
            if run.ok:
                res.status = "ok"
            else:
                res.status, res.error = "failed", str(run.error)
        except KeyboardInterrupt:
            res.status, res.error = "cancelled", "interrupted"
        except GraphError as exc:  # e.g. this capture folder is not a folder
            res.status, res.error = "failed", "; ".join(p.message for p in exc.problems) or str(exc)
        except HairgraphError as exc:
            res.status, res.error = "failed", str(exc)
        except Exception as exc:  # one broken capture must not end the batch
            res.status, res.error = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            res.seconds = time.perf_counter() - t
            observer.capture_finished(res)

    if parallel is None:
        parallel = executor.jobs if executor is not None and hasattr(executor, "run_graph") else 1
    workers = max(1, min(len(results), parallel))
    pool = concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="hairgraph-batch")
    futures = [pool.submit(one, res) for res in results]
    interrupted = False
    try:
        try:
            concurrent.futures.wait(futures)
        except KeyboardInterrupt:  # running captures stop at their next event; the rest never start
            interrupted = True
            stop.set()
            concurrent.futures.wait(futures)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
        if own_executor and executor is not None:
            executor.shutdown(cancel_pending=True)
    for res in results:
        if res.status in ("queued", "running"):
            res.status = "cancelled"
    kind = "dask" if executor is not None and hasattr(executor, "run_graph") else "local"
    return BatchResult(results, time.perf_counter() - t0, graph.source, kind, interrupted)


# --------------------------------------------------------------------------- display


def _fmt_seconds(s: float | None) -> str:
    if s is None:
        return ""
    return f"{s:.2f}"


_STATUS_STYLE = {"ok": "bold green", "failed": "bold red", "running": "bold cyan", "queued": "dim",
                 "cancelled": "yellow"}


def summary_table(result: BatchResult) -> Any:
    """A rich table: capture, status, seconds, nodes, error."""
    from rich.table import Table
    from rich.text import Text

    table = Table(title=f"batch: {sum(c.status == 'ok' for c in result.captures)} of {len(result.captures)} ok, "
                        f"{result.seconds:.2f} s", title_justify="left")
    table.add_column("capture")
    table.add_column("status")
    table.add_column("seconds", justify="right")
    table.add_column("nodes", justify="right")
    table.add_column("error", overflow="fold")
    for c in result.captures:
        table.add_row(c.name, Text(c.status, style=_STATUS_STYLE.get(c.status, "")), _fmt_seconds(c.seconds),
                      f"{c.nodes_done}/{c.nodes_total}" if c.nodes_total else "", c.error or "")
    return table


def summary_text(result: BatchResult) -> str:
    """The summary as plain text (what a log file gets)."""
    rows = [("capture", "status", "seconds", "error")]
    rows += [(c.name, c.status, _fmt_seconds(c.seconds), c.error or "") for c in result.captures]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = ["  ".join(r[i].ljust(widths[i]) for i in range(3)) + ("  " + r[3] if r[3] else "") for r in rows]
    ok = sum(c.status == "ok" for c in result.captures)
    lines.append(f"{ok} of {len(result.captures)} capture(s) ok, {result.seconds:.2f} s")
    return "\n".join(line.rstrip() for line in lines) + "\n"


class _PlainBatchObserver(BatchObserver):
    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.lock = threading.Lock()
        self.t0 = time.monotonic()

    def _line(self, text: str) -> None:
        with self.lock:
            print(f"[{time.monotonic() - self.t0:8.2f}s] {text}", file=self.stream, flush=True)

    def capture_started(self, capture: CaptureResult) -> None:
        self._line(f"started   {capture.name}")

    def capture_finished(self, capture: CaptureResult) -> None:
        extra = f": {capture.error}" if capture.error else ""
        self._line(f"{capture.status:9} {capture.name} ({_fmt_seconds(capture.seconds)} s){extra}")


class _LiveBatchObserver(BatchObserver):
    """A live table of the captures (status, nodes finished, time) on a terminal."""

    def __init__(self, console: Any) -> None:
        from rich.live import Live

        self.captures: list[CaptureResult] = []
        self.started: dict[str, float] = {}
        self.t0 = time.monotonic()
        self.live = Live(console=console, refresh_per_second=4, transient=True, get_renderable=self._render)

    def __enter__(self) -> "_LiveBatchObserver":
        self.live.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.live.stop()

    def batch_started(self, captures: list[CaptureResult]) -> None:
        self.captures = captures

    def capture_started(self, capture: CaptureResult) -> None:
        self.started[capture.name] = time.monotonic()

    def _render(self) -> Any:
        from rich.table import Table
        from rich.text import Text

        now = time.monotonic()
        table = Table(box=None, header_style="bold")
        for col in ("capture", "status", "nodes", "seconds", "error"):
            table.add_column(col, justify="right" if col in ("nodes", "seconds") else "left")
        for c in self.captures:
            secs = c.seconds if c.seconds is not None else (now - self.started[c.name] if c.name in self.started
                                                            else None)
            table.add_row(c.name, Text(c.status, style=_STATUS_STYLE.get(c.status, "")),
                          f"{c.nodes_done}/{c.nodes_total}" if c.nodes_total else "", _fmt_seconds(secs),
                          (c.error or "")[:80])
        table.caption = f"{now - self.t0:.1f} s"
        return table


# --------------------------------------------------------------------------- command line


def cmd_batch(args: argparse.Namespace) -> int:
    """``hairgraph batch``: exit 0 if every capture succeeded, 1 if any failed."""
    import contextlib

    from ._artefacts import check_out_dir
    from .cli import (EXIT_INTERRUPTED, EXIT_NODE_FAILED, EXIT_OK, _load, apply_memory_option, check_report_path,
                      write_report)

    graph = _load(args.graph)
    check_report_path(args.report)
    apply_memory_option(args)
    check_out_dir(args.out)
    captures = find_captures(args.captures)
    cache = None if args.no_cache else Cache(args.cache) if args.cache else Cache()
    console = None
    if not args.plain and not args.quiet and sys.stderr.isatty():
        from rich.console import Console

        console = Console(stderr=True)
    isolate = not args.no_isolate and args.executor != "dask" and not args.scheduler
    opened = contextlib.nullcontext() if isolate else open_executor(args.executor, args.scheduler, args.jobs)
    with opened as executor:
        if console is not None:
            live = _LiveBatchObserver(console)
            observer: BatchObserver = live
        else:
            live = contextlib.nullcontext()
            observer = BatchObserver() if args.quiet else _PlainBatchObserver(sys.stderr)
        with live:
            result = run_batch(graph, captures, out_dir=args.out, inputs=dict(args.input or []),
                               overrides=dict(args.set or []), cache=cache, executor=executor,
                               parallel=args.parallel, observer=observer, inputs_from_text=True, jobs=args.jobs,
                               isolate=isolate)
    if args.report:
        write_report(args.report, result.report())
    if console is not None:
        console.print(summary_table(result))
    else:
        sys.stdout.write(summary_text(result))
    if result.interrupted:
        print("interrupted: finished nodes are cached; rerun to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK if result.ok else EXIT_NODE_FAILED


def register_command(subparsers: Any) -> None:
    """Add ``hairgraph batch`` to the ``hairgraph`` command line."""
    from .cli import _input_arg, _jobs_arg, _set_arg

    p = subparsers.add_parser(
        "batch", help="run a graph over many capture folders",
        description="Run GRAPH once per capture folder matching --captures (its graph input 'capture' set to "
                    "the folder), each writing its files to OUT/<capture folder name>/; a failed capture does "
                    "not stop the others. Ends with a summary table; exit code 1 if any capture failed.")
    p.add_argument("graph", metavar="GRAPH", help="graph file with an input named 'capture'")
    p.add_argument("--captures", "-c", required=True, metavar="GLOB",
                   help="capture folders, e.g. 'shoot/*' or 'data/**/capture' (quote it)")
    p.add_argument("--out", "-o", default="out", metavar="DIR", help="output folder (default: ./out)")
    p.add_argument("--input", "-i", action="append", type=_input_arg, metavar="NAME=VALUE",
                   help="another graph input, the same for every capture; repeatable")
    p.add_argument("--set", "-s", action="append", type=_set_arg, metavar="NODE.PARAM=VALUE",
                   help="override a parameter for every capture; repeatable")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--cache", metavar="DIR", help="cache folder (default: $HAIRGRAPH_CACHE or the user cache dir)")
    g.add_argument("--no-cache", action="store_true", help="run without a cache")
    p.add_argument("--jobs", "-j", type=_jobs_arg, default=None, metavar="N",
                   help="nodes run at once (local threads, or local Dask worker processes)")
    add_executor_options(p)
    p.add_argument("--parallel", "-p", type=_jobs_arg, default=None, metavar="N",
                   help="captures run at once (default: 1 on the local executor, whose --jobs threads serve "
                        "one capture's nodes; on Dask, the cluster's worker threads)")
    from .cli import add_memory_option

    add_memory_option(p)
    p.add_argument("--no-isolate", action="store_true",
                   help="run every capture in this process (by default, on the local executor, each capture runs "
                        "in a child process, so that a crash in a native library fails that capture alone)")
    p.add_argument("--report", metavar="FILE.json", help="write the batch report (every capture's run report)")
    p.add_argument("--plain", action="store_true", help="plain log lines even on a terminal")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_batch)
