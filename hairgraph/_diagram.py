"""Diagrams of a graph: Graphviz DOT and Mermaid flowcharts."""

from __future__ import annotations

import json
import re

from ._graph import Graph
from ._node import registered_nodes

__all__ = ["to_dot", "to_mermaid"]


def _edges(graph: Graph) -> list[tuple[str, str, str, str]]:
    """(source, target, label, kind) with kind "node", "input" or "output"."""
    edges = []
    for nid, inst in graph.nodes.items():
        for port, ref in inst.inputs.items():
            if ref.is_graph_input:
                edges.append((f"$inputs.{ref.port}", nid, port, "input"))
            else:
                out = graph.output_port(ref) or "?"
                label = port if out == "out" else f"{out} → {port}"
                edges.append((ref.node or "", nid, label, "node"))
        for pname, value in inst.params.items():
            if isinstance(value, str) and value.startswith("$inputs."):
                edges.append((value, nid, pname, "input"))
    for name, ref in graph.outputs.items():
        out = graph.output_port(ref) or "?"
        edges.append((ref.node or "", f"$outputs.{name}", out, "output"))
    return edges


def _q(text: str) -> str:
    return json.dumps(text)


def to_dot(graph: Graph) -> str:
    """A Graphviz DOT digraph: nodes as boxes (id and type), graph inputs and outputs as ellipses."""
    specs = registered_nodes()
    lines = ["digraph hairgraph {", "  rankdir=LR;", '  node [shape=box, style="rounded", fontname="Helvetica"];',
             '  edge [fontname="Helvetica", fontsize=10];']
    for name, gi in graph.inputs.items():
        lines.append(f"  {_q('$inputs.' + name)} [shape=ellipse, label={_q(name + ': ' + gi.type)}];")
    for nid, inst in graph.nodes.items():
        known = inst.type in specs
        extra = "" if known else ", color=red"
        lines.append(f"  {_q(nid)} [label={_q(nid + chr(10) + inst.type)}{extra}];")
    for name in graph.outputs:
        lines.append(f"  {_q('$outputs.' + name)} [shape=ellipse, style=bold, label={_q(name)}];")
    for src, dst, label, _kind in _edges(graph):
        lines.append(f"  {_q(src)} -> {_q(dst)} [label={_q(label)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _mid(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", text)


def _mlabel(text: str) -> str:
    return '"' + text.replace('"', "#quot;") + '"'


def to_mermaid(graph: Graph) -> str:
    """A Mermaid flowchart (left to right)."""
    lines = ["flowchart LR"]
    for name, gi in graph.inputs.items():
        lines.append(f"  in_{_mid(name)}([{_mlabel(name + ': ' + gi.type)}])")
    for nid, inst in graph.nodes.items():
        lines.append(f"  n_{_mid(nid)}[{_mlabel(nid + '<br/>' + inst.type)}]")
    for name in graph.outputs:
        lines.append(f"  out_{_mid(name)}(({_mlabel(name)}))")

    def ident(x: str) -> str:
        if x.startswith("$inputs."):
            return "in_" + _mid(x[len("$inputs."):])
        if x.startswith("$outputs."):
            return "out_" + _mid(x[len("$outputs."):])
        return "n_" + _mid(x)

    for src, dst, label, _kind in _edges(graph):
        lines.append(f"  {ident(src)} -->|{_mlabel(label)}| {ident(dst)}")
    return "\n".join(lines) + "\n"
