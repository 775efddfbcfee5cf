"""The engine's error types. Every failure the engine reports is a :class:`HairgraphError`."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["HairgraphError", "Problem", "GraphError", "NodeError"]


class HairgraphError(Exception):
    """Base class of every error hairgraph raises on purpose."""


@dataclass(frozen=True)
class Problem:
    """One problem found in a graph file: where it is and what is wrong.

    ``location`` is a JSON-pointer-like path into the file (``/nodes/grow/params/step``).
    """

    location: str
    message: str

    def __str__(self) -> str:
        return f"{self.location or '/'}: {self.message}"


class GraphError(HairgraphError):
    """A graph is invalid; ``problems`` lists every problem found, not just the first."""

    def __init__(self, problems: list[Problem], source: str = "") -> None:
        self.problems = list(problems)
        self.source = source
        head = f"{source}: " if source else ""
        lines = "\n".join(f"  {p}" for p in self.problems)
        super().__init__(f"{head}{len(self.problems)} problem(s) in graph\n{lines}")


class NodeError(HairgraphError):
    """A node failed on its input: names the node, the input (or parameter) and the reason.

    Node implementations raise it (or any exception; the engine wraps others) as
    ``NodeError("the mesh has no faces", input="head")``; the engine fills in the node.
    """

    def __init__(self, reason: str, *, input: str | None = None, node: str | None = None) -> None:
        self.reason = reason
        self.input = input
        self.node = node
        super().__init__(self._text())

    def _text(self) -> str:
        where = []
        if self.node:
            where.append(f"node {self.node!r}")
        if self.input:
            where.append(f"input {self.input!r}")
        return (", ".join(where) + ": " if where else "") + self.reason

    def with_node(self, node: str) -> "NodeError":
        err = NodeError(self.reason, input=self.input, node=node)
        err.__cause__ = self.__cause__ or self
        return err
