"""Graph files (``"format": "hairgraph/1"``): loading, validation, overrides.

A graph is a JSON document with named ``inputs``, ``nodes`` and ``outputs``
(``schemas/graph.schema.json``). :func:`load_graph` reads it; :meth:`Graph.problems`
checks everything that can be checked before a node runs (the schema, node types, ports,
parameter types and ranges, port types, cycles, unconnected inputs) and
:meth:`Graph.validate` raises one :class:`GraphError` listing all of them, each located
by a JSON pointer into the file.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import json
import math
import os
import pathlib
import re
import types as pytypes
import typing
from importlib import resources
from typing import Any, Iterable, Mapping

import jsonschema
import networkx as nx
import xxhash

from ._errors import GraphError, HairgraphError, Problem
from ._node import NodeSpec, ParamSpec, node_spec, registered_nodes
from ._porttypes import lookup_type, registered_types, type_name

__all__ = ["Graph", "GraphInput", "NodeInstance", "PortRef", "load_graph", "graph_schema", "FORMAT",
           "SCALAR_INPUT_TYPES", "pointer"]

FORMAT = "hairgraph/1"
INPUT_PREFIX = "$inputs."

# Graph input types that are not port types, and the JSON type of their values.
SCALAR_INPUT_TYPES = {
    "path": "string", "file": "string", "folder": "string",
    "number": "number", "integer": "integer", "string": "string", "boolean": "boolean",
}
# Scalar input types that can also feed an input port, and the port type they feed.
_SCALAR_PORT_ALIASES = {"number": "float", "integer": "int", "string": "str", "boolean": "bool"}
# Port types that are plain JSON values, and their JSON type.
_JSON_PORT_TYPES = {"int": "integer", "float": "number", "str": "string", "bool": "boolean",
                    "dict": "object", "list": "array"}
PATH_TYPES = ("path", "file", "folder")
#: graph documents and JSON values nested deeper than this are refused (deeper ones exhaust
#: Python's recursion in copying and schema checks long before they mean anything)
MAX_JSON_DEPTH = 64


def json_number(x: float) -> str:
    """A float as JSON writes it (``NaN``, ``Infinity``, ``-Infinity``, or its repr)."""
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "Infinity" if x > 0 else "-Infinity"
    return repr(x)


def json_value_problems(value: Any, *, max_depth: int = MAX_JSON_DEPTH) -> list[tuple[tuple[Any, ...], str]]:
    """Where a JSON value holds a non-finite number or nests too deeply: ``[(path, message)]``
    (iterative: any depth is reported, never a RecursionError)."""
    found: list[tuple[tuple[Any, ...], str]] = []
    stack: list[tuple[Any, tuple[Any, ...]]] = [(value, ())]
    while stack:
        v, path = stack.pop()
        if isinstance(v, float):
            if not math.isfinite(v):
                found.append((path, f"{json_number(v)} is not a finite number (NaN and Infinity are not allowed)"))
            continue
        if isinstance(v, (dict, list, tuple)):
            if len(path) >= max_depth:
                found.append((path, f"nested more than {max_depth} levels deep"))
                continue
            items = v.items() if isinstance(v, dict) else enumerate(v)
            stack.extend((child, path + (k,)) for k, child in reversed(list(items)))
    return found


def pointer(*parts: Any) -> str:
    """A JSON pointer (RFC 6901) from path parts."""
    return "".join("/" + str(p).replace("~", "~0").replace("/", "~1") for p in parts)


@functools.lru_cache(maxsize=1)
def graph_schema() -> dict[str, Any]:
    """The JSON Schema (2020-12) of graph files."""
    return json.loads(resources.files("hairgraph").joinpath("graph.schema.json").read_text())


@functools.lru_cache(maxsize=1)
def _graph_validator() -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(graph_schema())


_param_validators: dict[tuple[str, int, int], jsonschema.Draft202012Validator] = {}


def param_validator(spec: NodeSpec) -> jsonschema.Draft202012Validator:
    key = (spec.name, spec.version, id(spec))
    v = _param_validators.get(key)
    if v is None:
        v = _param_validators[key] = jsonschema.Draft202012Validator(spec.params_schema())
    return v


_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")
_FIELD = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_TYPE = re.compile(r"^[a-z][a-z0-9_]*(\.[a-z][a-z0-9_]*)+$")
_PORT_REF = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*(\.[A-Za-z_][A-Za-z0-9_]*)?$")
_INPUT_REF = re.compile(r"^(\$inputs\.[A-Za-z_][A-Za-z0-9_-]*|[A-Za-z_][A-Za-z0-9_-]*(\.[A-Za-z_][A-Za-z0-9_]*)?)$")


def _names_ok(d: Any, pattern: re.Pattern[str]) -> bool:
    return isinstance(d, dict) and all(isinstance(k, str) and pattern.search(k) for k in d)


def schema_surely_valid(doc: Any) -> bool:
    """A fast check of the common case: True only if ``doc`` conforms to the graph schema
    (jsonschema is slow on big graphs and only needed to explain problems). Kept equal to
    the schema by a property test."""
    if not isinstance(doc, dict) or not set(doc) <= {"$schema", "format", "description", "inputs", "nodes", "outputs"}:
        return False
    if doc.get("format") != FORMAT or not _names_ok(doc.get("nodes"), _NAME):
        return False
    for key in ("$schema", "description"):
        if key in doc and not isinstance(doc[key], str):
            return False
    inputs = doc.get("inputs", {})
    if not _names_ok(inputs, _NAME):
        return False
    for d in inputs.values():
        if not (isinstance(d, dict) and set(d) <= {"type", "default", "description"} and isinstance(d.get("type"), str)
                and isinstance(d.get("description", ""), str)):
            return False
    for d in doc["nodes"].values():
        if not (isinstance(d, dict) and set(d) <= {"type", "description", "params", "inputs"}
                and isinstance(d.get("type"), str) and _TYPE.search(d["type"])
                and isinstance(d.get("description", ""), str)
                and _names_ok(d.get("params", {}), _FIELD) and _names_ok(d.get("inputs", {}), _FIELD)):
            return False
        if not all(isinstance(r, str) and _INPUT_REF.search(r) for r in d.get("inputs", {}).values()):
            return False
    outputs = doc.get("outputs", {})
    return _names_ok(outputs, _NAME) and all(isinstance(r, str) and _PORT_REF.search(r) for r in outputs.values())


def _suggest(name: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


@dataclasses.dataclass(frozen=True)
class PortRef:
    """Where an input comes from: a node's output port, or a graph input (``node`` None)."""

    node: str | None
    port: str

    @property
    def is_graph_input(self) -> bool:
        return self.node is None

    def __str__(self) -> str:
        return f"{INPUT_PREFIX}{self.port}" if self.node is None else f"{self.node}.{self.port}"


@dataclasses.dataclass
class GraphInput:
    """A named graph input: its type, optional default and description."""

    name: str
    type: str
    default: Any = None
    has_default: bool = False
    description: str = ""

    @property
    def required(self) -> bool:
        return not self.has_default


@dataclasses.dataclass
class NodeInstance:
    """One node of a graph: its id, node type, parameter values and connected inputs."""

    id: str
    type: str
    params: dict[str, Any]
    inputs: dict[str, PortRef]
    description: str = ""


def _parse_ref(text: Any) -> PortRef | None:
    if not isinstance(text, str) or not text:
        return None
    if text.startswith(INPUT_PREFIX):
        name = text[len(INPUT_PREFIX):]
        return PortRef(None, name) if name else None
    node, _, port = text.partition(".")
    return PortRef(node, port) if node else None


def _input_ref(value: Any) -> str | None:
    """The graph input a parameter value refers to (``"$inputs.name"``), else None."""
    if isinstance(value, str) and value.startswith(INPUT_PREFIX) and len(value) > len(INPUT_PREFIX):
        return value[len(INPUT_PREFIX):]
    return None


def _json_kinds(schema: Mapping[str, Any]) -> set[str] | None:
    """The JSON types a schema accepts (None: any)."""
    if "anyOf" in schema:
        kinds: set[str] = set()
        for member in schema["anyOf"]:
            k = _json_kinds(member)
            if k is None:
                return None
            kinds |= k
        return kinds
    if "enum" in schema:
        return {_kind_of(v) for v in schema["enum"]}
    t = schema.get("type")
    if t is None:
        return None
    return set(t) if isinstance(t, list) else {t}


def _kind_of(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, (list, tuple)):
        return "array"
    return "object"


def _kind_accepted(kind: str, accepted: set[str] | None) -> bool:
    return accepted is None or kind in accepted or (kind == "integer" and "number" in accepted)


def _value_matches_input_type(value: Any, type_: str) -> bool:
    json_kind = SCALAR_INPUT_TYPES.get(type_) or _JSON_PORT_TYPES.get(type_)
    if json_kind is None:
        return False
    if type_ in PATH_TYPES:
        return isinstance(value, (str, os.PathLike))
    return _kind_accepted(_kind_of(value), {json_kind})


class Graph:
    """A loaded graph file. Construct with :func:`load_graph`.

    Attributes
    ----------
    doc : dict
        The JSON document (after overrides).
    source : str
        Where it came from (a path, or ``"<dict>"``), used in messages.
    base_dir : pathlib.Path
        The folder relative paths in the file resolve against (the file's folder).
    inputs, nodes, outputs : dict
        :class:`GraphInput` by name, :class:`NodeInstance` by id, :class:`PortRef` by name
        (what could be read of them; :meth:`problems` says what is wrong).
    """

    def __init__(self, doc: Any, *, source: str = "<dict>", base_dir: os.PathLike | str | None = None) -> None:
        self.doc = doc
        self.source = source
        self.base_dir = pathlib.Path(base_dir if base_dir is not None else os.getcwd()).resolve()
        self.inputs: dict[str, GraphInput] = {}
        self.nodes: dict[str, NodeInstance] = {}
        self.outputs: dict[str, PortRef] = {}
        self.overridden: set[tuple[str, str]] = set()
        # (node, param) -> the graph input an override replaced ("$inputs.name" before)
        self.replaced_inputs: dict[tuple[str, str], str] = {}
        # xxh3-128 of the graph file's bytes (None for a graph given as a dict)
        self.file_hash: str | None = None
        self._valid_for: tuple[int, int] | None = None
        self._parse()

    # ------------------------------------------------------------------ parsing (tolerant)

    def _parse(self) -> None:
        doc = self.doc if isinstance(self.doc, dict) else {}
        inputs = doc.get("inputs")
        if isinstance(inputs, dict):
            for name, d in inputs.items():
                if isinstance(d, dict) and isinstance(d.get("type"), str):
                    self.inputs[name] = GraphInput(name, d["type"], d.get("default"), "default" in d,
                                                   d.get("description", "") if isinstance(d.get("description"), str) else "")
        nodes = doc.get("nodes")
        if isinstance(nodes, dict):
            for nid, d in nodes.items():
                if not isinstance(d, dict) or not isinstance(d.get("type"), str):
                    continue
                params = d.get("params") if isinstance(d.get("params"), dict) else {}
                ins: dict[str, PortRef] = {}
                raw_inputs = d.get("inputs") if isinstance(d.get("inputs"), dict) else {}
                for port, ref in raw_inputs.items():
                    parsed = _parse_ref(ref)
                    if parsed is not None:
                        ins[port] = parsed
                desc = d.get("description", "")
                self.nodes[nid] = NodeInstance(nid, d["type"], dict(params), ins, desc if isinstance(desc, str) else "")
        outputs = doc.get("outputs")
        if isinstance(outputs, dict):
            for name, ref in outputs.items():
                parsed = _parse_ref(ref)
                if parsed is not None and not parsed.is_graph_input:
                    self.outputs[name] = parsed

    # ------------------------------------------------------------------ helpers

    def spec(self, node_id: str) -> NodeSpec:
        """The :class:`NodeSpec` of a node of this graph (KeyError if its type is unknown)."""
        # node_spec, not registered_nodes(): that copies the registry, and runs ask per node
        return node_spec(self.nodes[node_id].type)

    def output_port(self, ref: PortRef) -> str:
        """The output port a reference names (``"node"`` alone: the node's single output)."""
        if ref.port:
            return ref.port
        spec = None
        if ref.node in self.nodes:
            try:
                spec = node_spec(self.nodes[ref.node].type)
            except KeyError:
                pass
        if spec is not None and len(spec.outputs) == 1:
            return next(iter(spec.outputs))
        return ""

    def dag(self) -> nx.DiGraph:
        """The dependency graph: an edge u -> v when v reads an output of u."""
        g = nx.DiGraph()
        g.add_nodes_from(self.nodes)
        for nid, inst in self.nodes.items():
            for ref in inst.inputs.values():
                if ref.node is not None and ref.node in self.nodes:
                    g.add_edge(ref.node, nid)
        return g

    def to_dict(self) -> Any:
        return copy.deepcopy(self.doc)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Graph":
        """A copy with parameter values replaced: ``{"node.param": value}`` or
        ``{"node": {"param": value}}``. Unknown nodes or parameters are reported by
        :meth:`problems` (located at the override)."""
        doc = copy.deepcopy(self.doc) if isinstance(self.doc, dict) else {}
        flat: dict[tuple[str, str], Any] = {}
        for key, value in overrides.items():
            if isinstance(value, Mapping) and "." not in key:
                for p, v in value.items():
                    flat[(key, p)] = v
            else:
                nid, dot, param = str(key).partition(".")
                if not dot or not nid or not param:
                    raise GraphError([Problem("--set", f"override {key!r} must be NODE.PARAM")], self.source)
                flat[(nid, param)] = value
        problems = []
        replaced_inputs: dict[tuple[str, str], str] = {}
        nodes = doc.get("nodes") if isinstance(doc.get("nodes"), dict) else {}
        for (nid, param), value in flat.items():
            node = nodes.get(nid)
            if not isinstance(node, dict):
                problems.append(Problem(pointer("nodes", nid), f"--set {nid}.{param}: no node {nid!r}"
                                        + _suggest(nid, nodes)))
                continue
            if not isinstance(node.get("params"), dict):
                node["params"] = {}
            replaced = _input_ref(node["params"].get(param))
            if replaced is not None and _input_ref(value) is None:
                replaced_inputs[(nid, param)] = replaced
            node["params"][param] = value
        if problems:
            raise GraphError(problems, self.source)
        g = Graph(doc, source=self.source, base_dir=self.base_dir)
        g.overridden = set(self.overridden) | set(flat)
        g.replaced_inputs = {**self.replaced_inputs, **replaced_inputs}
        g.file_hash = self.file_hash
        return g

    # ------------------------------------------------------------------ validation

    def validate(self) -> "Graph":
        """Raise :class:`GraphError` listing every problem; return ``self`` if none."""
        # a graph found valid stays valid until node types or port types are registered
        state = (len(registered_nodes()), len(registered_types()))
        if self._valid_for == state:
            return self
        problems = self.problems()
        if problems:
            raise GraphError(problems, self.source)
        self._valid_for = state
        return self

    def problems(self) -> list[Problem]:
        """Every problem of the graph, each located by a JSON pointer."""
        try:
            return self._problems()
        except HairgraphError:
            raise
        except Exception as exc:  # a validator bug must still surface as the engine's error
            return [Problem("", f"graph could not be checked: {type(exc).__name__}: {exc}")]

    def _problems(self) -> list[Problem]:
        problems: list[Problem] = []
        if not isinstance(self.doc, dict):
            return [Problem("", f"a graph file is a JSON object, not {_kind_of(self.doc)}")]
        bad_values = json_value_problems(self.doc)
        if bad_values:  # checked first: the checks below assume finite, reasonably nested values
            return [Problem(pointer(*path), message) for path, message in bad_values]
        if not schema_surely_valid(self.doc):
            for err in sorted(_graph_validator().iter_errors(self.doc), key=lambda e: list(map(str, e.absolute_path))):
                problems.append(Problem(pointer(*err.absolute_path), _schema_message(err)))
        nodes_spec = registered_nodes()
        types = registered_types()
        from ._plugins import load_plugins, plugins_loaded

        wanted = {inst.type for inst in self.nodes.values()} | {gi.type for gi in self.inputs.values()}
        if not plugins_loaded() and not wanted <= {*nodes_spec, *types, *SCALAR_INPUT_TYPES, *_JSON_PORT_TYPES}:
            load_plugins()  # a type the graph names may come from an installed node library
            nodes_spec, types = registered_nodes(), registered_types()

        for name, gi in self.inputs.items():
            if gi.type not in SCALAR_INPUT_TYPES and gi.type not in types:
                problems.append(Problem(pointer("inputs", name, "type"), f"unknown input type {gi.type!r}"
                                        + _suggest(gi.type, [*SCALAR_INPUT_TYPES, *types])))
            elif gi.has_default and not _value_matches_input_type(gi.default, gi.type):
                problems.append(Problem(pointer("inputs", name, "default"),
                                        f"default {gi.default!r} is not a valid {gi.type}"))

        used_inputs: set[str] = set()
        specs: dict[str, NodeSpec] = {}
        for nid, inst in self.nodes.items():
            spec = nodes_spec.get(inst.type)
            if spec is None:
                from ._plugins import plugin_errors
                broken = "".join(f"; node library {n!r} failed to load: {e}" for n, e in plugin_errors().items())
                problems.append(Problem(pointer("nodes", nid, "type"), f"unknown node type {inst.type!r}"
                                        + _suggest(inst.type, nodes_spec) + broken))
                continue
            specs[nid] = spec
            problems += self._check_params(nid, inst, spec, used_inputs)
            problems += self._check_inputs(nid, inst, spec, used_inputs)

        for name, ref in self.outputs.items():
            where = pointer("outputs", name)
            if ref.node not in self.nodes:
                problems.append(Problem(where, f"no node {ref.node!r}" + _suggest(ref.node or "", self.nodes)))
                continue
            spec = specs.get(ref.node)
            if spec is None:
                continue
            port = self.output_port(ref)
            if port not in spec.outputs:
                problems.append(Problem(where, _no_port_message(ref, spec)))

        g = self.dag()
        for component in nx.strongly_connected_components(g):
            if len(component) > 1 or any(g.has_edge(n, n) for n in component):
                members = sorted(component)
                cycle = nx.find_cycle(g.subgraph(members), source=members[0])
                path = " -> ".join([u for u, _ in cycle] + [cycle[0][0]])
                problems.append(Problem(pointer("nodes", members[0]), f"cycle: {path}"))
        if not problems:  # names propagate along a sound graph only
            from ._collisions import graph_collisions

            problems += graph_collisions(self)
        return problems

    def _check_params(self, nid: str, inst: NodeInstance, spec: NodeSpec, used_inputs: set[str]) -> list[Problem]:
        problems = []
        literal: dict[str, Any] = {}
        for pname, value in inst.params.items():
            where = pointer("nodes", nid, "params", pname)
            suffix = " (--set)" if (nid, pname) in self.overridden else ""
            pspec = spec.params.get(pname)
            if pspec is None:
                problems.append(Problem(where, f"{spec.name} has no parameter {pname!r}{suffix}"
                                        + _suggest(pname, spec.params)
                                        + (f"; parameters: {', '.join(spec.params)}" if spec.params else "")))
                continue
            ref = _input_ref(value)
            if ref is None:
                literal[pname] = value
                continue
            used_inputs.add(ref)
            gi = self.inputs.get(ref)
            if gi is None:
                problems.append(Problem(where, f"no graph input {ref!r}" + _suggest(ref, self.inputs)))
                continue
            problems += _check_param_input(where, pspec, gi)
        for err in param_validator(spec).iter_errors(literal):
            if err.validator == "required":
                # a required parameter may be given by a graph input
                missing = [m for m in err.validator_value if m not in inst.params]
                if not missing:
                    continue
                problems.append(Problem(pointer("nodes", nid, "params"),
                                        f"{spec.name} requires parameter(s) {', '.join(map(repr, missing))}"))
                continue
            path = list(err.absolute_path)
            suffix = " (--set)" if path and (nid, str(path[0])) in self.overridden else ""
            problems.append(Problem(pointer("nodes", nid, "params", *path), _schema_message(err) + suffix))
        return problems

    def _check_inputs(self, nid: str, inst: NodeInstance, spec: NodeSpec, used_inputs: set[str]) -> list[Problem]:
        problems = []
        raw = self.doc["nodes"][nid].get("inputs") if isinstance(self.doc["nodes"][nid].get("inputs"), dict) else {}
        for port in raw:
            if port not in spec.inputs:
                problems.append(Problem(pointer("nodes", nid, "inputs", port),
                                        f"{spec.name} has no input {port!r}" + _suggest(port, spec.inputs)
                                        + (f"; inputs: {', '.join(spec.inputs)}" if spec.inputs else "")))
        for port, pspec in spec.inputs.items():
            where = pointer("nodes", nid, "inputs", port)
            ref = inst.inputs.get(port)
            if ref is None:
                if not pspec.optional and port not in raw:
                    problems.append(Problem(pointer("nodes", nid, "inputs"),
                                            f"required input {port!r} ({pspec.type_name}) is not connected"))
                continue
            if ref.is_graph_input:
                used_inputs.add(ref.port)
                gi = self.inputs.get(ref.port)
                if gi is None:
                    problems.append(Problem(where, f"no graph input {ref.port!r}" + _suggest(ref.port, self.inputs)))
                    continue
                type_ = _SCALAR_PORT_ALIASES.get(gi.type, gi.type)
                if type_ != pspec.type_name:
                    problems.append(Problem(where, f"graph input {ref.port!r} is a {gi.type}, "
                                                   f"input {port!r} of {spec.name} takes {pspec.type_name}"))
                continue
            if ref.node not in self.nodes:
                problems.append(Problem(where, f"no node {ref.node!r}" + _suggest(ref.node or "", self.nodes)))
                continue
            src_spec = registered_nodes().get(self.nodes[ref.node].type)
            if src_spec is None:
                continue  # reported at the source node
            src_port = self.output_port(ref)
            out = src_spec.outputs.get(src_port)
            if out is None:
                problems.append(Problem(where, _no_port_message(ref, src_spec)))
                continue
            if not _port_compatible(out.type, pspec.type):
                problems.append(Problem(where, f"{ref} is {out.type_name}, input {port!r} of {spec.name} "
                                               f"takes {pspec.type_name}"))
            elif out.optional and not pspec.optional:
                problems.append(Problem(where, f"{ref} may be None (optional output), input {port!r} of "
                                               f"{spec.name} is required"))
        return problems


def _no_port_message(ref: PortRef, spec: NodeSpec) -> str:
    outs = ", ".join(spec.outputs)
    if not ref.port:
        return f"{spec.name} has several outputs ({outs}): name one, e.g. {ref.node}.{next(iter(spec.outputs))}"
    return f"{spec.name} has no output {ref.port!r}" + _suggest(ref.port, spec.outputs) + f"; outputs: {outs}"


def _port_compatible(out_type: Any, in_type: Any) -> bool:
    if out_type is in_type:
        return True
    if in_type is float and out_type is int:
        return True
    return isinstance(out_type, type) and isinstance(in_type, type) and issubclass(out_type, in_type)


def _check_param_input(where: str, pspec: ParamSpec, gi: GraphInput) -> list[Problem]:
    kind = SCALAR_INPUT_TYPES.get(gi.type) or _JSON_PORT_TYPES.get(gi.type)
    if kind is None:
        return [Problem(where, f"graph input {gi.name!r} is a {gi.type}; only JSON values can set a parameter")]
    path_kind = pspec.path_kind
    if path_kind is not None and gi.type not in (path_kind, "path"):
        return [Problem(where, f"parameter {pspec.name!r} takes a {path_kind}, graph input {gi.name!r} is a {gi.type}")]
    if not _kind_accepted(kind, _json_kinds(pspec.json_schema())):
        return [Problem(where, f"parameter {pspec.name!r} does not take a {gi.type} (graph input {gi.name!r})")]
    if gi.has_default and gi.type not in PATH_TYPES:
        v = jsonschema.Draft202012Validator(pspec.json_schema())
        errs = list(v.iter_errors(gi.default))
        if errs:
            return [Problem(pointer("inputs", gi.name, "default"),
                            f"{_schema_message(errs[0])} (feeds parameter {pspec.name!r} at {where})")]
    return []


def _schema_message(err: jsonschema.ValidationError) -> str:
    if err.validator == "additionalProperties" and isinstance(err.instance, dict):
        allowed = err.schema.get("properties", {})
        extra = [k for k in err.instance if k not in allowed]
        if extra and allowed:
            return "; ".join(f"unknown property {k!r}" + _suggest(k, allowed) for k in extra)
    if err.validator == "pattern":
        return f"{err.instance!r} is not a valid name or reference"
    if err.validator == "const":
        return f"{err.instance!r} must be {err.validator_value!r}"
    msg = err.message
    return msg if len(msg) < 300 else msg[:297] + "..."


def load_graph(source: str | os.PathLike | Mapping[str, Any], *, validate: bool = True) -> Graph:
    """Load a graph from a JSON file (path) or a dict.

    Parameters
    ----------
    source : path or dict
        A graph file, or its JSON document. Relative paths in a file resolve against the
        file's folder; in a dict, against the current directory.
    validate : bool
        Check the graph (raise :class:`GraphError` listing every problem). A node or port
        type not registered yet loads the installed node libraries
        (:func:`hairgraph.load_plugins`) first.

    Returns
    -------
    Graph
    """
    if isinstance(source, Mapping):
        deep = [m for _, m in json_value_problems(dict(source)) if m.startswith("nested")]
        if deep:
            raise GraphError([Problem("", f"the graph is {deep[0]}")], "<dict>")
        graph = Graph(copy.deepcopy(dict(source)), source="<dict>")
    elif not isinstance(source, (str, os.PathLike)):
        raise GraphError([Problem("", f"a graph is a JSON object (a dict) or the path of a graph file, not "
                                      f"{'an ' if _kind_of(source)[0] in 'aeiou' else 'a '}{_kind_of(source)}")],
                         "<graph>")
    elif "\0" in os.fsdecode(os.fspath(source)):
        raise GraphError([Problem("", "a graph file's path cannot contain a NUL character")], repr(source))
    else:
        path = pathlib.Path(source)
        try:
            raw = path.read_bytes()
            text = raw.decode("utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise GraphError([Problem("", f"cannot read graph file: {exc}")], str(path)) from None
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise GraphError([Problem("", f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}")],
                             str(path)) from None
        except RecursionError:
            raise GraphError([Problem("", "not valid JSON: nested too deeply")], str(path)) from None
        graph = Graph(doc, source=str(path), base_dir=path.resolve().parent)
        graph.file_hash = xxhash.xxh3_128_hexdigest(raw)
    if validate:
        graph.validate()
    return graph


def resolve_input_value(gi: GraphInput, value: Any, *, base_dir: pathlib.Path, from_text: bool) -> Any:
    """A graph input's value, converted and checked: text from the command line is parsed
    per its type; relative paths resolve against ``base_dir``. Raises ValueError."""
    t = gi.type
    if from_text and isinstance(value, str):
        if t in ("number", "float"):
            value = float(value)
        elif t in ("integer", "int"):
            value = int(value)
        elif t in ("boolean", "bool"):
            low = value.strip().lower()
            if low not in ("true", "false", "1", "0", "yes", "no", "on", "off"):
                raise ValueError(f"{value!r} is not a boolean (true/false)")
            value = low in ("true", "1", "yes", "on")
        elif t in ("dict", "list"):
            try:
                value = json.loads(value)
            except ValueError:
                example = f"[{value}]" if t == "list" else "{\"key\": 1}"
                raise ValueError(f"{value!r} is not a JSON {'array' if t == 'list' else 'object'}: write "
                                 f"--input {gi.name}='{example}'") from None
        elif t not in PATH_TYPES and t not in ("string", "str"):
            raise ValueError(f"a {t} cannot be given as text; pass it from Python")
    if t in PATH_TYPES:
        if not isinstance(value, (str, os.PathLike)):
            raise ValueError(f"{value!r} is not a path")
        if "\0" in os.fsdecode(os.fspath(value)):
            raise ValueError(f"{os.fsdecode(os.fspath(value))!r}: a path cannot contain a NUL character")
        p = pathlib.Path(value).expanduser()
        p = p if p.is_absolute() else base_dir / p
        p = pathlib.Path(os.path.normpath(p))
        if t == "file" and not p.is_file():
            raise ValueError(f"{p} is not a file")
        if t == "folder" and not p.is_dir():
            raise ValueError(f"{p} is not a folder")
        if t == "path" and not p.exists():
            raise ValueError(f"{p} does not exist")
        return p
    if t in SCALAR_INPUT_TYPES or t in _JSON_PORT_TYPES:
        if not _value_matches_input_type(value, t):
            raise ValueError(f"{value!r} is not a valid {t}")
        bad = json_value_problems(value)
        if bad:
            path, message = bad[0]
            raise ValueError(f"{''.join(f'[{k!r}]' for k in path)}{' ' if path else ''}{message}".strip())
        if t in ("number", "float") and isinstance(value, int):
            value = float(value)
        return value
    cls = lookup_type(t)
    if not isinstance(value, cls):
        raise ValueError(f"got a {type_name(type(value))}, expected a {t}")
    return value


def param_call_value(pspec: ParamSpec, value: Any, base_dir: pathlib.Path) -> Any:
    """A parameter value as the node function receives it: paths absolute
    (:class:`pathlib.Path`; relative ones against ``base_dir``), JSON lists as tuples where
    the annotation is a tuple."""
    if pspec.path_kind is not None and isinstance(value, (str, os.PathLike)):
        p = pathlib.Path(value).expanduser()
        return pathlib.Path(os.path.normpath(p if p.is_absolute() else base_dir / p))
    if isinstance(value, list) and _is_tuple_annotation(pspec.annotation):
        return _to_tuples(value)
    return value


def _to_tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_to_tuples(v) for v in value)
    return value


def _is_tuple_annotation(annotation: Any) -> bool:
    if typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    union = typing.get_origin(annotation) in (typing.Union, pytypes.UnionType)
    for member in typing.get_args(annotation) if union else (annotation,):
        if typing.get_origin(member) is tuple or member is tuple:
            return True
    return False
