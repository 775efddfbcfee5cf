"""One graph run in a child process, so that a crash in native code fails that run alone.

A segmentation fault in a native library (a mesh loader handed a hostile file, a C++
library's abort) ends the process it happens in; no ``try`` catches it. ``hairgraph batch``
therefore runs each capture's graph in a child process (:func:`execute_isolated`): the
child is ``python -m hairgraph._isolate``, which reads the request as JSON on its standard
input, runs :func:`hairgraph.execute` with the cache the parent names (shared safely by
processes, see the cache's locks) and writes its events and result as JSON lines on a pipe
of its own (not its stdout, which native code may write to). Nothing is pickled.

A child that dies by a signal or exits without a result gives a failed run whose error
names the signal, the nodes that were running and the last lines the child wrote on its
standard error. Each child imports the engine and the node libraries again (about half a
second; ``benchmarks/faults.py`` measures it), which is small beside a capture's run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from typing import Any, Callable, Mapping

__all__ = ["execute_isolated", "jsonable_inputs"]

_FD_ENV = "HAIRGRAPH_ISOLATE_FD"


def jsonable_inputs(inputs: Mapping[str, Any]) -> dict[str, Any] | None:
    """The inputs as JSON (paths as strings), or None if one cannot travel as JSON."""
    out: dict[str, Any] = {}
    for k, v in inputs.items():
        if isinstance(v, os.PathLike):
            v = os.fspath(v)
        try:
            json.dumps(v, allow_nan=False)
        except (TypeError, ValueError):
            return None
        out[str(k)] = v
    return out


def _signal_name(code: int) -> str:
    try:
        return signal.Signals(code).name
    except ValueError:
        return f"signal {code}"


def execute_isolated(graph: Any, inputs: Mapping[str, Any], *, out_dir: os.PathLike | str | None,
                     cache: Any, jobs: int | None, inputs_from_text: bool,
                     on_event: Callable[[dict[str, Any]], None] | None = None,
                     stop: threading.Event | None = None, timeout: float | None = None) -> dict[str, Any]:
    """Run ``graph`` (a :class:`~hairgraph.Graph`) in a child process.

    Returns ``{"status": "ok" | "failed" | "cancelled", "error": str | None, "report":
    dict | None, "files": [str]}``; never raises for what happens in the child.
    ``on_event`` receives the child's events (``{"event": "run_started", "nodes": N}``,
    ``{"event": "node", "node": ID, "state": STATE}``) from a reader thread. Setting
    ``stop`` interrupts the child (SIGINT: it stops as a Ctrl-C would, finished nodes
    cached).
    """
    payload = {"doc": graph.doc, "source": graph.source, "base_dir": str(graph.base_dir),
               "inputs": jsonable_inputs(inputs), "out_dir": None if out_dir is None else os.fspath(out_dir),
               "cache": None if cache is None else str(cache.root), "jobs": jobs,
               "inputs_from_text": inputs_from_text}
    if payload["inputs"] is None:
        raise ValueError("inputs must be JSON values or paths to run in a child process")
    read_fd, write_fd = os.pipe()
    env = dict(os.environ)
    env[_FD_ENV] = str(write_fd)
    try:
        child = subprocess.Popen([sys.executable, "-m", "hairgraph._isolate"], stdin=subprocess.PIPE,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, pass_fds=(write_fd,), env=env)
    except OSError as e:
        os.close(read_fd)
        os.close(write_fd)
        return {"status": "failed", "error": f"cannot start a child process: {e}", "report": None, "files": []}
    os.close(write_fd)
    stderr_tail: list[bytes] = []

    def drain_stderr() -> None:
        assert child.stderr is not None
        for line in child.stderr:
            stderr_tail.append(line)
            del stderr_tail[:-20]

    err_thread = threading.Thread(target=drain_stderr, name="hairgraph-isolate-stderr", daemon=True)
    err_thread.start()
    result: dict[str, Any] | None = None
    running: dict[str, None] = {}
    done = threading.Event()

    def watch_stop() -> None:
        while not done.wait(0.1):
            if stop is not None and stop.is_set():
                try:
                    child.send_signal(signal.SIGINT)
                except OSError:
                    pass
                return

    watcher = threading.Thread(target=watch_stop, name="hairgraph-isolate-stop", daemon=True)
    watcher.start()
    try:
        try:
            assert child.stdin is not None
            child.stdin.write(json.dumps(payload).encode())
            child.stdin.close()
        except (BrokenPipeError, OSError):
            pass  # the child died at once: its exit status says why
        with os.fdopen(read_fd, "rb") as events:
            for line in events:
                try:
                    msg = json.loads(line)
                except ValueError:
                    continue
                if msg.get("event") == "result":
                    result = msg
                    continue
                if msg.get("event") == "node":
                    if msg.get("state") == "running":
                        running[msg["node"]] = None
                    else:
                        running.pop(msg.get("node"), None)
                if on_event is not None:
                    on_event(msg)
        try:
            code = child.wait(timeout)
        except subprocess.TimeoutExpired:
            child.kill()
            code = child.wait()
            return {"status": "failed", "error": f"the run took longer than {timeout} s and was killed",
                    "report": None, "files": []}
    finally:
        done.set()
        if child.poll() is None:  # interrupted here (Ctrl-C in the parent): the child stops too
            try:
                child.send_signal(signal.SIGINT)
                child.wait(30)
            except (OSError, subprocess.TimeoutExpired):
                child.kill()
                child.wait()
    err_thread.join(5)
    if result is not None and code == 0:
        return {"status": result["status"], "error": result.get("error"), "report": result.get("report"),
                "files": result.get("files") or []}
    tail = b"".join(stderr_tail).decode("utf-8", "replace").strip()
    tail = " | ".join(tail.splitlines()[-3:])
    where = f" while running node(s) {', '.join(repr(n) for n in running)}" if running else ""
    if code < 0:
        why = f"the run's process was killed by {_signal_name(-code)}{where} (a crash in native code)"
    else:
        why = f"the run's process exited with status {code}{where} without a result"
    if tail:
        why += f"; its last words: {tail[-500:]}"
    report = result.get("report") if result else None
    return {"status": "failed", "error": why, "report": report, "files": []}


# --------------------------------------------------------------------------- the child


def _child() -> int:
    fd = int(os.environ.pop(_FD_ENV))
    out = os.fdopen(fd, "w", buffering=1)
    lock = threading.Lock()

    def send(msg: dict[str, Any]) -> None:
        with lock:
            out.write(json.dumps(msg, default=str) + "\n")
            out.flush()

    from ._cache import Cache
    from ._errors import GraphError, HairgraphError
    from ._graph import Graph
    from ._plugins import load_plugins
    from ._run import Observer, execute

    class Events(Observer):
        def run_started(self, nodes: Mapping[str, str]) -> None:
            send({"event": "run_started", "nodes": len(nodes)})

        def node_state(self, node_id: str, state: str, *, seconds: float | None = None,
                       error: str | None = None) -> None:
            send({"event": "node", "node": node_id, "state": state})

    req = json.loads(sys.stdin.buffer.read())
    load_plugins()
    res: dict[str, Any]
    try:
        graph = Graph(req["doc"], source=req["source"], base_dir=req["base_dir"])
        cache = Cache(req["cache"]) if req["cache"] is not None else None
        run = execute(graph, req["inputs"], out_dir=req["out_dir"], cache=cache, jobs=req["jobs"],
                      observer=Events(), check=False, inputs_from_text=req["inputs_from_text"])
        res = {"status": "ok" if run.ok else "failed", "error": None if run.ok else str(run.error),
               "report": run.report, "files": [str(f) for f in run.files]}
    except KeyboardInterrupt:
        res = {"status": "cancelled", "error": "interrupted", "report": None, "files": []}
    except GraphError as exc:
        res = {"status": "failed", "error": "; ".join(p.message for p in exc.problems) or str(exc),
               "report": None, "files": []}
    except HairgraphError as exc:
        res = {"status": "failed", "error": str(exc), "report": None, "files": []}
    except Exception as exc:  # reported, not raised: the parent reads the result
        res = {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "report": None, "files": []}
    send({"event": "result", **res})
    out.close()
    return 0


if __name__ == "__main__":
    code = _child()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # see cli.main: native libraries may abort in exit-time destructors
