"""Running a graph: planning what is needed, cache keys, the scheduler, artefacts.

The scheduler walks the DAG in the main thread. For each node whose inputs are ready it
computes the cache key (node type, version, canonical parameters with files hashed by
content, input content hashes in port order, cache format); a key with an entry in the
cache is a hit, decided without loading anything (downstream keys only need the content
hashes the entry stores). A miss goes to the executor, whose worker takes the key's lock
(another process computing the same key is waited for, and its result used), loads the
inputs it needs (verified on read; a corrupted object is recomputed), runs the node, and
stores the outputs. Values stay in memory only while a consumer still needs them.
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import heapq
import logging
import os
import pathlib
import threading
import time
from typing import Any, Iterable, Mapping

import networkx as nx
import xxhash

from ._artefacts import Files, check_out_dir, write_files
from ._cache import CACHE_FORMAT, Cache
from ._code import code_digest
from ._errors import GraphError, HairgraphError, NodeError, Problem
from ._executor import Executor, LocalExecutor, entry_matches
from ._filehash import FileHasher
from ._work import NOVALUE, Cancelled, InputLost, InputRef, MemoryValues, UnitEvents, UnitResult, WorkerLost, WorkUnit
from ._graph import Graph, PortRef, _input_ref, _suggest, param_call_value, pointer, resolve_input_value
from ._node import Context, _jsonable
from ._porttypes import canonical_json, content_hash, dump, load, type_name
from ._replay import document_hash, environment, report_value

__all__ = ["execute", "RunResult", "Observer", "plan", "REPORT_FORMAT"]

log = logging.getLogger("hairgraph.run")
REPORT_FORMAT = "hairgraph.report/1"
_DEFAULT = object()


class Observer:
    """Receives a run's events (from any thread: implementations must be thread-safe).

    States: ``queued``, ``running``, ``cached``, ``done``, ``failed``, ``cancelled``,
    ``skipped`` (not started because the run stopped).
    """

    def run_started(self, nodes: Mapping[str, str]) -> None:
        """``nodes``: the node ids the run needs, in order, with their node types."""

    def node_state(self, node_id: str, state: str, *, seconds: float | None = None,
                   error: str | None = None) -> None:
        """A node changed state."""

    def node_progress(self, node_id: str, done: float, total: float | None, message: str) -> None:
        """A running node reported progress (``ctx.progress``)."""

    def run_finished(self, report: dict[str, Any]) -> None:
        """The run ended (also when it failed or was interrupted)."""


@dataclasses.dataclass
class RunResult:
    """What :func:`execute` returns.

    Attributes
    ----------
    outputs : dict
        Graph output values by name (those the run computed).
    report : dict
        The run report (``hairgraph.report/1``): per node status, cache hit, key, seconds.
    files : list of pathlib.Path
        Files written into the output folder.
    error : HairgraphError or None
        Why the run failed, if it did.
    """

    outputs: dict[str, Any]
    report: dict[str, Any]
    files: list[pathlib.Path]
    error: HairgraphError | None = None

    @property
    def ok(self) -> bool:
        return self.error is None

    def raise_for_error(self) -> "RunResult":
        if self.error is not None:
            raise self.error
        return self


def _node_port_output(graph: Graph, name: str) -> tuple[PortRef | None, str | None]:
    """``--output NODE.PORT`` (or ``NODE`` with one output): any node's output port, a
    debug port included, as an output of this run; else why not, listing what exists."""
    have = (f"graph outputs: {', '.join(graph.outputs)}" if graph.outputs else "the graph has no outputs")
    node, _, port = name.partition(".")
    if node not in graph.nodes:
        return None, (f"no graph output {name!r} (--output)" + _suggest(name, [*graph.outputs, *graph.nodes])
                      + f"; {have}; or a node's port, NODE.PORT")
    try:
        spec = graph.spec(node)
    except Exception:  # an unknown node type: validation says so
        return None, f"node {node!r} has an unknown type (--output {name})"
    ports = ", ".join(f"{node}.{p}" for p in spec.outputs)
    if not port:
        if len(spec.outputs) != 1:
            return None, f"node {node!r} has several outputs: name one (--output {name}.PORT): {ports}"
        port = next(iter(spec.outputs))
    if port not in spec.outputs:
        return None, (f"node {node!r} ({spec.name}) has no output {port!r}" + _suggest(port, spec.outputs)
                      + f"; its outputs: {ports}")
    return PortRef(node, port), None


def plan(graph: Graph, outputs: Iterable[str] | None = None, until: str | Iterable[str] | None = None
         ) -> tuple[list[str], dict[str, PortRef]]:
    """The nodes a run needs (in a topological order) and the graph outputs it returns.

    ``outputs``: graph output names, or any node's output port as ``NODE.PORT`` (a
    debug port), which is then an output of the run by that name (None: all graph
    outputs). ``until``: node id(s) to run with their
    ancestors; with ``until`` and no ``outputs``, the graph outputs those nodes produce.
    A graph without outputs runs every node.
    """
    problems = []
    preds = _predecessors(graph)
    targets: set[str] = set()
    requested: dict[str, PortRef] = {}
    if outputs is not None:
        for name in outputs:
            ref = graph.outputs.get(name)
            if ref is None:
                ref, problem = _node_port_output(graph, name)
                if problem is not None:
                    problems.append(Problem(pointer("outputs"), problem))
                    continue
            requested[name] = ref
            targets.add(ref.node)  # type: ignore[arg-type]
    untils = [until] if isinstance(until, str) else list(until or [])
    for u in untils:
        if u not in graph.nodes:
            problems.append(Problem(pointer("nodes"), f"no node {u!r} (--until)" + _suggest(u, graph.nodes)))
        else:
            targets.add(u)
    if problems:
        raise GraphError(problems, graph.source)
    if outputs is None and not untils:
        requested = dict(graph.outputs)
        targets = {r.node for r in requested.values()} if requested else set(graph.nodes)  # type: ignore[misc]
    needed = _with_ancestors(preds, targets)
    if outputs is None and untils:
        requested = {n: r for n, r in graph.outputs.items() if r.node in needed}
    order = _lexicographic_order(preds)
    if order is None:  # a cycle (validation reports it): networkx's error, as before
        order = list(nx.lexicographical_topological_sort(graph.dag()))
    return [n for n in order if n in needed], requested


# plan() on plain dicts: networkx's graph building, ancestors and lexicographical sort
# were a fifth of a fully cached re-run of 1,000 nodes


def _predecessors(graph: Graph) -> dict[str, set[str]]:
    """Per node, the nodes whose outputs it reads (the edges of ``graph.dag()``)."""
    nodes = graph.nodes
    return {nid: {ref.node for ref in inst.inputs.values() if ref.node is not None and ref.node in nodes}
            for nid, inst in nodes.items()}


def _with_ancestors(preds: Mapping[str, set[str]], targets: Iterable[str]) -> set[str]:
    """``targets`` and every node they depend on, directly or not."""
    seen = set(targets)
    todo = list(seen)
    while todo:
        for p in preds[todo.pop()]:
            if p not in seen:
                seen.add(p)
                todo.append(p)
    return seen


def _lexicographic_order(preds: Mapping[str, set[str]]) -> list[str] | None:
    """The topological order ``nx.lexicographical_topological_sort`` gives (of the ready
    nodes, the smallest id first); None if the graph has a cycle."""
    succs: dict[str, list[str]] = {nid: [] for nid in preds}
    waiting = {}
    for nid, ps in preds.items():
        waiting[nid] = len(ps)
        for p in ps:
            succs[p].append(nid)
    ready = [nid for nid, n in waiting.items() if n == 0]
    heapq.heapify(ready)
    order = []
    while ready:
        nid = heapq.heappop(ready)
        order.append(nid)
        for s in succs[nid]:
            waiting[s] -= 1
            if waiting[s] == 0:
                heapq.heappush(ready, s)
    return order if len(order) == len(preds) else None


def _frame(tag: bytes, text: str) -> bytes:
    """``text`` as :meth:`Hasher.update_str` frames it: tag, 8-byte length, UTF-8 bytes."""
    data = text.encode()
    return tag + len(data).to_bytes(8, "little") + data


_NO_PARAMS_FRAME = _frame(b"P", canonical_json({}))


class _Run:
    def __init__(self, graph: Graph, order: list[str], requested: dict[str, PortRef], inputs: dict[str, Any],
                 params: dict[str, dict[str, Any]], cache: Cache | None, executor: Executor,
                 observer: Observer) -> None:
        self.g = graph
        self.order = order
        self.requested = requested
        self.inputs = inputs
        self.params = params
        self.cache = cache
        self.executor = executor
        self.observer = observer
        self.hasher = FileHasher(cache.files if cache is not None else None)
        self.specs = {nid: graph.spec(nid) for nid in order}
        # per node and input port: ("node", src, port) / ("input", name) / None
        self.sources: dict[str, dict[str, tuple[str, str] | None]] = {}
        self.consumers = collections.Counter()
        for nid in order:
            inst = graph.nodes[nid]
            src: dict[str, tuple[str, str] | None] = {}
            ups = set()
            for port in self.specs[nid].inputs:
                ref = inst.inputs.get(port)
                if ref is None:
                    src[port] = None
                elif ref.is_graph_input:
                    src[port] = ("$", ref.port)
                else:
                    src[port] = (ref.node, graph.output_port(ref))  # type: ignore[assignment]
                    ups.add(ref.node)
            self.sources[nid] = src
            for u in ups:
                self.consumers[u] += 1
        self.upstream = {nid: {s[0] for s in self.sources[nid].values() if s and s[0] != "$"} for nid in order}
        self.downstream: dict[str, list[str]] = {nid: [] for nid in order}
        for nid in order:
            for u in sorted(self.upstream[nid]):
                self.downstream[u].append(nid)
        self.keep = {r.node for r in requested.values()}
        self.keys: dict[str, str] = {}
        self.hashes: dict[tuple[str, str], str] = {}
        self.objects: dict[tuple[str, str], str] = {}
        self.values: dict[str, dict[str, Any]] = {}
        self.input_hashes: dict[str, str] = {}
        self.handles: dict[str, Any] = {}  # the executor's handles of results (values in memory, futures)
        self.input_objects: dict[str, str] = {}
        self.cache_root = str(cache.root) if cache is not None else None
        self.shares_memory = bool(getattr(executor, "shares_memory", False))
        self.state_lock = threading.RLock()
        self.code_digests: dict[str, str] = {}
        self.code_memo: dict[str, Any] = {}  # kernel folders and files checked this run (_code)
        self.key_prefixes: dict[str, str] = {}
        self.key_frames: dict[str, tuple[bytes, tuple[tuple[str, bytes], ...]]] = {}
        self.attempts: collections.Counter = collections.Counter()
        self.cancel = threading.Event()
        self.failure: HairgraphError | None = None
        self.reports: dict[str, dict[str, Any]] = {
            nid: {"type": self.specs[nid].name, "status": "queued", "cache_hit": False, "key": None,
                  "seconds": None} for nid in order}
        self.events = _Events(self)

    # ------------------------------------------------------------------ events
    def _state(self, nid: str, state: str, *, seconds: float | None = None, error: str | None = None) -> None:
        with self.state_lock:
            rep = self.reports[nid]
            rep["status"] = state
            if seconds is not None:
                rep["seconds"] = round(seconds, 6)
            if error is not None:
                rep["error"] = error
        self.observer.node_state(nid, state, seconds=seconds, error=error)

    def _progress(self, nid: str, done: float, total: float | None, message: str) -> None:
        self.observer.node_progress(nid, done, total, message)

    # ------------------------------------------------------------------ keys
    def _key_prefix(self, spec: Any) -> str:
        """What a node type puts in each of its keys before its parameters and inputs: the
        cache format, its name, version and code digest (framed by NULs), once per run."""
        prefix = self.key_prefixes.get(spec.name)
        if prefix is None:
            prefix = self.key_prefixes[spec.name] = "\0".join(
                [CACHE_FORMAT, spec.name, str(spec.version), self._code_digest(spec.module)])
        return prefix

    def _key_frames(self, spec: Any) -> tuple[bytes, tuple[tuple[str, bytes], ...]]:
        """A node type's fixed parts of its keys, once per run, framed as :class:`Hasher`
        frames them (tag, 8-byte length, bytes): its prefix (``C``), and per input port
        its name (``I``) followed by the tag of the input's hash (``H``, whose length and
        bytes each node adds)."""
        frames = self.key_frames.get(spec.name)
        if frames is None:
            ports = []
            for port in spec.inputs:
                name = port.encode()
                ports.append((port, b"I" + len(name).to_bytes(8, "little") + name + b"H"))
            frames = self.key_frames[spec.name] = (_frame(b"C", self._key_prefix(spec)), tuple(ports))
        return frames

    def _code_digest(self, module: str) -> str:
        """The code digest of a node module (``_code``), once per run: kernel files edited
        between runs of one process are seen by the next run."""
        digest = self.code_digests.get(module)
        if digest is None:
            digest = self.code_digests[module] = code_digest(module, run_memo=self.code_memo)
        return digest

    def _input_hash(self, nid: str, port: str) -> str | None:
        src = self.sources[nid][port]
        if src is None:
            return None
        if src[0] == "$":
            name = src[1]
            h = self.input_hashes.get(name)
            if h is None:
                h = self.input_hashes[name] = content_hash(self.inputs[name])
            return h
        return self.hashes[src]

    def _key(self, nid: str) -> str:
        """The node's cache key: the xxh3-128 of the framed stream ``C`` (prefix), ``P``
        (canonical parameters, files by content), then per input port ``I`` (its name) and
        ``H`` (the input's content hash, ``-`` if unconnected). Built as one byte string
        and hashed once (the stream, and so every key, is what a :class:`Hasher` fed frame
        by frame gives: caches stay valid)."""
        spec = self.specs[nid]
        params = self.params[nid]
        if params:
            key_params = {}
            for name, value in params.items():
                kind = spec.params[name].path_kind
                if kind is not None and isinstance(value, os.PathLike):
                    try:
                        if kind == "file":
                            key_params[name] = {"$file": [pathlib.Path(value).name, self.hasher.file_hash(value)]}
                        else:
                            key_params[name] = {"$folder": self.hasher.folder_hash(value)}
                    except HairgraphError as exc:
                        raise NodeError(str(exc), input=name, node=nid) from None
                else:
                    key_params[name] = _jsonable(value)
            params_frame = _frame(b"P", canonical_json(key_params))
        else:
            params_frame = _NO_PARAMS_FRAME
        prefix, ports = self._key_frames(spec)
        parts = [prefix, params_frame]
        for port, frame in ports:
            h = (self._input_hash(nid, port) or "-").encode()
            parts += (frame, len(h).to_bytes(8, "little"), h)
        return xxhash.xxh3_128_hexdigest(b"".join(parts))

    # ------------------------------------------------------------------ cache
    def _adopt(self, nid: str, entry: dict[str, Any]) -> bool:
        found = entry_matches(self.specs[nid], entry)
        if found is None:
            return False
        for port, (oid, h) in found.items():
            self.objects[(nid, port)] = oid
            self.hashes[(nid, port)] = h
        return True

    def _load_objects(self, nid: str) -> dict[str, Any] | None:
        if self.cache is None:
            return None
        vals = {}
        ok = True
        for port in self.specs[nid].outputs:  # every port, so that every corrupt object is deleted now
            oid = self.objects.get((nid, port))
            data = self.cache.get_object(oid) if oid else None
            if data is None:
                ok = False
                continue
            if not ok:
                continue  # verified (and kept); no need to decode it
            try:
                vals[port] = load(data)
            except Exception as exc:  # e.g. a port type no longer registered
                log.warning("node %s: cached output %r unreadable (%s)", nid, port, exc)
                ok = False
        return vals if ok else None

    def output_values(self, nid: str) -> dict[str, Any]:
        """The output values of a finished node: in memory, from the executor, else read
        from the cache (verified)."""
        vals = self.values.get(nid)
        if vals is None:
            handle = self.handles.get(nid)
            vals = self.executor.fetch(handle) if handle is not None else None
            if vals is None:
                vals = self._load_objects(nid)
            if vals is None:
                raise HairgraphError(f"node {nid!r}: its result is missing from the cache (deleted during the run?)")
            self.values[nid] = vals
        return vals

    materialise = output_values

    # ------------------------------------------------------------------ work units
    def _ref(self, nid: str, port: str) -> InputRef | None:
        """An input of a node's unit: a graph input's value (or, for executors that pass
        values through the cache, its object), or an upstream output by hash, object and
        the executor's handle of it."""
        src = self.sources[nid][port]
        if src is None:
            return None
        if src[0] == "$":
            name = src[1]
            value = self.inputs[name]
            h = self._input_hash(nid, port)
            if self.executor.values_through_cache and not _plain(value):
                oid = self.input_objects.get(name)
                if oid is None or not self.cache.has_object(oid):  # type: ignore[union-attr]
                    oid = self.input_objects[name] = self.cache.put_object(dump(value))  # type: ignore[union-attr]
                return InputRef(h, oid)
            return InputRef(h, None, value)
        up, uport = src
        handle = self.handles.get(up)
        if handle is None and self.shares_memory and self.cache is not None:
            # a cache hit: read once, by the first unit that needs it, then shared
            handle = self.handles[up] = MemoryValues(
                self.cache, {p: self.objects[(up, p)] for p in self.specs[up].outputs if (up, p) in self.objects})
        spec = self.specs[up]
        return InputRef(self.hashes[src], self.objects.get(src), NOVALUE,  # type: ignore[index]
                        (spec.module, spec.name, self.keys[up]), uport, handle)

    def _submit(self, nid: str, recompute: bool = False) -> concurrent.futures.Future:
        spec = self.specs[nid]
        attempt = self.attempts[nid]
        self.attempts[nid] += 1
        unit = WorkUnit((spec.module, spec.name), nid, self.keys[nid], self.params[nid],
                        {port: self._ref(nid, port) for port in spec.inputs}, self.cache_root, recompute, attempt)
        return self.executor.submit(unit, self.events)

    def _take(self, nid: str, result: UnitResult) -> tuple[str, float]:
        for port, h in result.hashes.items():
            self.hashes[(nid, port)] = h
        for port, oid in result.objects.items():
            self.objects[(nid, port)] = oid
        self.values.pop(nid, None)
        if result.handle is not None:
            self.handles[nid] = result.handle
        else:
            self.handles.pop(nid, None)
        return result.status, result.seconds

    # ------------------------------------------------------------------ scheduling
    def _running(self, nid: str) -> None:
        with self.state_lock:
            if self.reports[nid]["status"] == "queued":
                self._state(nid, "running")

    def _release_inputs(self, nid: str) -> None:
        for u in self.upstream[nid]:
            self.consumers[u] -= 1
            if self.consumers[u] <= 0 and u not in self.keep:
                self.values.pop(u, None)
                self.handles.pop(u, None)

    def _fail(self, nid: str, exc: BaseException) -> None:
        if isinstance(exc, NodeError):
            err = exc if exc.node else exc.with_node(nid)
        elif isinstance(exc, HairgraphError):
            err = NodeError(str(exc), node=nid)
            err.__cause__ = exc
        else:
            err = NodeError(f"{type(exc).__name__}: {exc}", node=nid)
            err.__cause__ = exc
        self._state(nid, "failed", error=str(err))
        if self.failure is None:
            self.failure = err
        self.cancel.set()

    def run(self) -> None:
        """Walk the DAG: keys and cache hits here, misses as work units on the executor."""
        waiting = {nid: len(self.upstream[nid]) for nid in self.order}
        ready = collections.deque(nid for nid in self.order if waiting[nid] == 0)
        held: collections.deque = collections.deque()  # misses waiting for the executor's room
        running: dict[concurrent.futures.Future, str] = {}
        suspects: collections.deque = collections.deque()  # nodes whose worker died: retried alone
        alone: set[str] = set()  # suspects that ran with nothing beside them
        recovering: dict[str, list[str]] = {}  # a node whose stored output was lost -> nodes waiting for it
        recompute: set[str] = set()

        def finished(nid: str, status: str, seconds: float) -> None:
            self.reports[nid]["cache_hit"] = status == "cached"
            self._state(nid, status, seconds=seconds)
            self._release_inputs(nid)
            for d in self.downstream[nid]:
                waiting[d] -= 1
                if waiting[d] == 0:
                    ready.append(d)

        def submit(nid: str) -> None:
            try:
                running[self._submit(nid, nid in recompute)] = nid
            except Exception as exc:
                self._fail(nid, exc)

        def lost(nid: str, exc: InputLost) -> None:
            """An input's object was gone when the unit read it: recompute its node, then
            submit this one again."""
            recompute.discard(nid)  # its entry may be whole again once the input is back (a pass-through)
            src = self.sources[nid].get(exc.port)
            if src is None or src[0] == "$":  # a graph input stored for the workers: store it again
                held.appendleft(nid)
                return
            up = src[0]
            log.warning("node %s: cached result missing or corrupted; recomputing", up)
            self.reports[up]["recomputed"] = True
            self.values.pop(up, None)
            self.handles.pop(up, None)
            if up not in recovering:
                recovering[up] = []
                recompute.add(up)
                held.appendleft(up)
            recovering[up].append(nid)

        try:
            while True:
                while ready and not self.cancel.is_set():
                    nid = ready.popleft()
                    try:
                        key = self.keys[nid] = self._key(nid)
                    except Exception as exc:
                        self._fail(nid, exc)
                        break
                    self.reports[nid]["key"] = key
                    if self.cache is not None:
                        entry = self.cache.get_entry(key)
                        if entry is not None and self._adopt(nid, entry):
                            if nid not in self.keep:
                                finished(nid, "cached", 0.0)
                                continue
                            vals = self._load_objects(nid)  # a requested output: read it now
                            if vals is not None:
                                self.values[nid] = vals
                                if self.shares_memory:
                                    self.handles[nid] = vals
                                finished(nid, "cached", 0.0)
                                continue
                            log.warning("node %s: cached result missing or corrupted; recomputing", nid)
                            self.reports[nid]["recomputed"] = True
                            recompute.add(nid)
                    held.append(nid)
                if not self.cancel.is_set():
                    # after a worker died, its nodes run again one at a time, alone: the one
                    # that kills its worker again is the one that fails
                    if suspects:
                        if not running:
                            nid = suspects.popleft()
                            alone.add(nid)
                            submit(nid)
                    else:
                        while held and not self.cancel.is_set() and self.executor.can_submit():
                            submit(held.popleft())
                if not running:
                    if (held or suspects) and not self.cancel.is_set():
                        time.sleep(0.005)  # the executor is busy with another run's units
                        continue
                    break
                done, _ = concurrent.futures.wait(running, timeout=0.25,
                                                  return_when=concurrent.futures.FIRST_COMPLETED)
                for fut in done:
                    nid = running.pop(fut)
                    if fut.cancelled():
                        self._state(nid, "cancelled")
                        continue
                    exc = fut.exception()
                    if exc is None:
                        status, seconds = self._take(nid, fut.result())
                        recompute.discard(nid)
                        if nid in recovering:  # a lost result is back: the nodes that needed it go again
                            for waiter in reversed(recovering.pop(nid)):
                                held.appendleft(waiter)
                            if self.reports[nid]["status"] in ("cached", "done"):
                                continue
                        finished(nid, status, seconds)
                    elif isinstance(exc, (KeyboardInterrupt, Cancelled)):
                        self._state(nid, "cancelled")
                    elif isinstance(exc, WorkerLost):
                        if nid in alone:
                            self._fail(nid, NodeError("its worker process died while running it (killed by a "
                                                      "signal, out of memory, or a crash in native code)", node=nid))
                        else:
                            log.warning("node %s: its worker process died; running it again, alone", nid)
                            suspects.append(nid)
                    elif isinstance(exc, InputLost) and exc.node_id == nid and self.cache is not None:
                        lost(nid, exc)
                    else:
                        self._fail(nid, exc)
                if self.cancel.is_set():
                    for fut in running:
                        fut.cancel()
        except KeyboardInterrupt:
            self.cancel.set()
            for fut in running:
                fut.cancel()
            for fut, nid in running.items():
                if fut.cancelled():
                    self._state(nid, "cancelled")
            # let running nodes stop at their next check (a second Ctrl-C leaves at once)
            concurrent.futures.wait([f for f in running if not f.cancelled()])
            for fut, nid in running.items():
                if not fut.cancelled():
                    if fut.exception() is None:
                        finished(nid, *self._take(nid, fut.result()))
                    else:
                        self._state(nid, "cancelled")
            self._mark_skipped()
            raise
        self._mark_skipped()

    def _mark_skipped(self) -> None:
        for nid, rep in self.reports.items():
            if rep["status"] in ("queued", "running"):
                self._state(nid, "skipped" if rep["status"] == "queued" else "cancelled")


class _Events(UnitEvents):
    """A run's side of its units' events (from any thread)."""

    def __init__(self, run: _Run) -> None:
        self.run = run
        self.cache = run.cache

    def running(self, node_id: str) -> None:
        self.run._running(node_id)

    def progress(self, node_id: str, done: float, total: float | None, message: str) -> None:
        self.run.observer.node_progress(node_id, done, total, message)

    def cancelled(self) -> bool:
        return self.run.cancel.is_set()


def _plain(value: Any) -> bool:
    """A graph input's value that any executor can take as it is (JSON scalars, paths)."""
    return value is None or isinstance(value, (bool, int, float, str, os.PathLike))


def _resolve(graph: Graph, order: list[str], given: Mapping[str, Any], from_text: bool,
             input_base: pathlib.Path) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """Graph input values and every needed node's call parameters; GraphError if any is bad."""
    problems: list[Problem] = []
    for name in given:
        if name not in graph.inputs:
            problems.append(Problem(pointer("inputs"), f"no graph input {name!r} (--input)"
                                    + _suggest(name, graph.inputs)))
    used: set[str] = set()
    for nid in order:
        inst = graph.nodes[nid]
        used |= {r.port for r in inst.inputs.values() if r.is_graph_input}
        used |= {ref for v in inst.params.values() if (ref := _input_ref(v)) is not None}
    values: dict[str, Any] = {}
    for name in sorted(used):
        gi = graph.inputs[name]
        try:
            if name in given:
                values[name] = resolve_input_value(gi, given[name], base_dir=input_base, from_text=from_text)
            elif gi.has_default:
                values[name] = resolve_input_value(gi, gi.default, base_dir=graph.base_dir, from_text=False)
            else:
                problems.append(Problem(pointer("inputs", name), f"graph input {name!r} ({gi.type}) is required: "
                                                                 f"--input {name}=..."))
        except (ValueError, TypeError, KeyError) as exc:
            problems.append(Problem(pointer("inputs", name), f"input {name!r}: {exc}"))
    params: dict[str, dict[str, Any]] = {}
    from ._graph import param_validator
    for nid in order:
        spec = graph.spec(nid)
        inst = graph.nodes[nid]
        call: dict[str, Any] = {}
        for pname, pspec in spec.params.items():
            where = pointer("nodes", nid, "params", pname)
            if pname in inst.params:
                raw = inst.params[pname]
                ref = _input_ref(raw)
                if ref is not None:
                    if ref not in values:
                        continue  # reported above
                    value = values[ref]
                    check = os.fspath(value) if isinstance(value, os.PathLike) else value
                    errs = list(param_validator(spec).iter_errors({pname: check}))
                    errs = [e for e in errs if e.validator != "required"]
                    if errs:
                        problems.append(Problem(where, f"{errs[0].message} (from graph input {ref!r})"))
                        continue
                    call[pname] = param_call_value(pspec, value, input_base)
                else:  # literal: relative paths against the graph file, overrides against the cwd
                    base = input_base if (nid, pname) in graph.overridden else graph.base_dir
                    call[pname] = param_call_value(pspec, raw, base)
            elif not pspec.required:
                call[pname] = pspec.default
            else:
                continue  # reported by validation
            value = call[pname]
            kind = pspec.path_kind
            if kind is not None and isinstance(value, os.PathLike):
                if kind == "file" and not os.path.isfile(value):
                    problems.append(Problem(where, f"file not found: {value}"))
                elif kind == "folder" and not os.path.isdir(value):
                    problems.append(Problem(where, f"folder not found: {value}"))
        params[nid] = call
    if problems:
        raise GraphError(problems, graph.source)
    return values, params


def execute(graph: Graph | str | os.PathLike | Mapping[str, Any], inputs: Mapping[str, Any] | None = None,
            overrides: Mapping[str, Any] | None = None, *, out_dir: os.PathLike | str | None = None,
            cache: Cache | os.PathLike | str | None | Any = _DEFAULT, jobs: int | None = None,
            outputs: Iterable[str] | None = None, until: str | Iterable[str] | None = None,
            executor: Executor | None = None, observer: Observer | None = None, check: bool = True,
            inputs_from_text: bool = False) -> RunResult:
    """Run a graph.

    Parameters
    ----------
    graph : Graph, path or dict
        The graph (loaded with :func:`load_graph` if it is not a :class:`Graph`).
    inputs : dict, optional
        Graph input values by name. Relative paths resolve against the current directory
        (graph file defaults against the graph file's folder).
    overrides : dict, optional
        Parameter values, ``{"node.param": value}``.
    out_dir : path, optional
        Where graph outputs of type :class:`Files` are written (None: not written).
    cache : Cache, path or None
        The cache (default: :func:`default_cache_dir`); None runs without one.
    jobs : int, optional
        Nodes run at once (default: the number of CPUs).
    outputs : list of str, optional
        The graph outputs to compute (default: all).
    until : str, optional
        Run this node and what it needs.
    executor : Executor, optional
        Where node work runs (default: a :class:`LocalExecutor` of ``jobs`` threads).
    observer : Observer, optional
        Receives progress events.
    check : bool
        Raise the run's :class:`NodeError` if a node failed (else return it in the result).
    inputs_from_text : bool
        ``inputs`` are command-line text, parsed per input type.

    Returns
    -------
    RunResult
    """
    from ._graph import load_graph

    t_start = time.perf_counter()
    outputs = list(outputs) if outputs is not None else None
    if not isinstance(graph, Graph):
        graph = load_graph(graph, validate=False)
    if overrides:
        graph = graph.with_overrides(overrides)
    graph.validate()
    for (nid, pname), name in sorted(graph.replaced_inputs.items()):
        log.warning("--set %s.%s replaces graph input %r there (the graph gives it $inputs.%s)%s", nid, pname, name,
                    name, "; the --input given for it does not reach that parameter" if name in (inputs or {}) else "")
    order, requested = plan(graph, outputs, until)
    input_values, params = _resolve(graph, order, dict(inputs or {}), inputs_from_text, pathlib.Path.cwd())
    if out_dir is not None:  # output collisions with the inputs' values, before the first node runs
        from ._collisions import run_collisions

        clashes = run_collisions(graph, order, requested, params)
        if clashes:
            raise GraphError(clashes, graph.source)
    if out_dir is not None:
        check_out_dir(out_dir)  # a bad --out is said before anything runs, not after the last node
    if cache is _DEFAULT:
        cache = Cache()
    elif cache is not None and cache is not False and not isinstance(cache, Cache):
        cache = Cache(cache)
    elif cache is False:
        cache = None
    if getattr(executor, "values_through_cache", False) and cache is None:
        raise HairgraphError("the process executor passes values between its workers through the cache: "
                             "run it with a cache (not --no-cache)")
    observer = observer or Observer()
    own_executor = executor is None
    executor = executor or LocalExecutor(jobs)
    run = _Run(graph, order, requested, input_values, params, cache, executor, observer)
    observer.run_started({nid: run.specs[nid].name for nid in order})
    result_outputs: dict[str, Any] = {}
    files: list[pathlib.Path] = []
    output_report: dict[str, Any] = {}
    status = "ok"
    try:
        run.run()
        if run.failure is None:
            for name, ref in requested.items():
                port = graph.output_port(ref)
                value = run.output_values(ref.node)[port]  # type: ignore[arg-type]
                result_outputs[name] = value
            if out_dir is not None:  # names no node declared: every collision, before anything is written
                from ._collisions import collision_problems

                actual = {(ref.node, graph.output_port(ref)): list(result_outputs[name].names)
                          for name, ref in requested.items() if isinstance(result_outputs[name], Files)}
                clashes = collision_problems(graph, requested, actual)
                if clashes:
                    raise HairgraphError("output files collide:\n  " + "\n  ".join(str(p) for p in clashes))
            sets = [v for v in result_outputs.values() if isinstance(v, Files)]
            written_paths: dict[str, pathlib.Path] = {}
            if sets and out_dir is not None:  # every output's files as one set: all or none appear
                together = Files.from_mapping({n: b for f in sets for n, b in f.items()})
                written_paths = dict(zip(together.names, write_files(together, out_dir)))
            for name, ref in requested.items():
                port = graph.output_port(ref)
                value = result_outputs[name]
                rep = {"node": ref.node, "port": port, "type": type_name(type(value)) if value is not None else None,
                       "hash": run.hashes.get((ref.node, port))}  # type: ignore[arg-type]
                if isinstance(value, Files) and out_dir is not None:
                    paths = [written_paths[n] for n in value.names]
                    files += paths
                    rep["files"] = [str(p) for p in paths]
                output_report[name] = rep
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    except HairgraphError as exc:
        if run.failure is None:
            run.failure = exc
    finally:
        run.handles.clear()  # the executor's results (a Dask cluster's memory) are this run's no longer
        if own_executor:
            executor.shutdown(cancel_pending=True)
        if status == "ok" and run.failure is not None:
            status = "failed"
        report = {
            "format": REPORT_FORMAT, "graph": graph.source, "status": status,
            "seconds": round(time.perf_counter() - t_start, 6), "jobs": executor.jobs,
            "cache": str(cache.root) if cache is not None else None,
            "out": str(pathlib.Path(out_dir).resolve()) if out_dir is not None else None,
            "graph_hash": graph.file_hash, "graph_doc_hash": document_hash(graph.doc),
            "inputs": {n: report_value(v) for n, v in input_values.items()},
            "given_inputs": sorted(inputs or {}),
            "overrides": {k: report_value(v) for k, v in (overrides or {}).items()},
            "replaced_inputs": {f"{n}.{p}": i for (n, p), i in sorted(graph.replaced_inputs.items())},
            "params": {nid: {k: report_value(v) for k, v in params[nid].items()} for nid in order},
            "request": {"outputs": list(outputs) if outputs is not None else None,
                        "until": ([until] if isinstance(until, str) else list(until)) if until else None},
            "environment": environment(),
            "nodes": run.reports, "outputs": output_report,
        }
        if run.failure is not None:
            report["error"] = str(run.failure)
        if cache is not None and run.keys:
            try:  # what this run used, so that `gc --keep-runs` keeps it
                cache.record_run(list(run.keys.values()), graph=graph.source)
            except OSError as exc:
                log.warning("cannot record the run in the cache: %s", exc)
        observer.run_finished(report)
    result = RunResult(result_outputs, report, files, run.failure)
    if run.failure is not None:
        run.failure.result = result  # type: ignore[attr-defined]
        if check:
            raise run.failure
    return result
