"""Node declaration: a typed Python function registered as a node type.

A node is a plain function. Its typed positional parameters are its input ports, its
keyword-only parameters its parameters (JSON values with defaults; ranges and choices are
declared beside them with ``Annotated``), its return annotation its output ports: one
registered port type (a port named ``out``) or a ``typing.NamedTuple`` of them (one port per
field). A keyword-only parameter annotated :class:`Context` receives the run context.

>>> from typing import Annotated
>>> @node("example.scale", version=1)
... def scale(values: float, *, factor: Annotated[float, Range(0, 10)] = 2.0) -> float:
...     '''Multiply a value.'''
...     return values * factor
>>> scale(3.0)
6.0
>>> node_spec("example.scale").params["factor"].default
2.0
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import logging
import os
import pathlib
import re
import types
import typing
from typing import Any, Callable, Literal

from ._code import forget_module
from ._errors import HairgraphError
from ._porttypes import is_registered, type_name

__all__ = [
    "node",
    "Range",
    "File",
    "Folder",
    "Context",
    "NodeSpec",
    "ParamSpec",
    "PortSpec",
    "node_spec",
    "registered_nodes",
]

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*(\.[a-z][a-z0-9_]*)+$")
_NODES: dict[str, "NodeSpec"] = {}


@dataclasses.dataclass(frozen=True)
class Range:
    """Inclusive bounds of a numeric parameter: ``Annotated[float, Range(0, 1)]``.

    ``None`` leaves a side open; ``exclusive_min`` / ``exclusive_max`` make a side strict.
    """

    min: float | None = None
    max: float | None = None
    exclusive_min: bool = False
    exclusive_max: bool = False


class File(str):
    """Parameter type of a path to a file the node reads; the engine hashes its content
    (not its path) into the cache key and passes a :class:`pathlib.Path`."""


class Folder(str):
    """Parameter type of a folder the node reads; every file below it is hashed by content
    (with its relative name) into the cache key. The node receives a :class:`pathlib.Path`."""


class Context:
    """What a running node may use of the engine: progress, logging, cancellation.

    Node code calls ``ctx.progress(done, total, message)`` on long work and
    ``ctx.log.info(...)``; both are cheap. The default context (used when a node function is
    called directly from Python) only logs.
    """

    def __init__(self, node_id: str = "", *, on_progress: Callable[[str, float, float | None, str], None] | None = None,
                 cancelled: Callable[[], bool] | None = None) -> None:
        self.node_id = node_id
        self._log: logging.Logger | None = None
        self._on_progress = on_progress
        self._cancelled = cancelled

    @property
    def log(self) -> logging.Logger:
        """The node's logger, ``hairgraph.node.<node id>`` (made on first use: most nodes
        never log, and ``logging.getLogger`` takes a global lock)."""
        if self._log is None:
            self._log = logging.getLogger(f"hairgraph.node.{self.node_id}" if self.node_id else "hairgraph.node")
        return self._log

    def progress(self, done: float, total: float | None = None, message: str = "") -> None:
        """Report progress: ``done`` of ``total`` units (``total`` None: unknown)."""
        if self._on_progress is not None:
            self._on_progress(self.node_id, done, total, message)
        self.check_cancelled()

    def check_cancelled(self) -> None:
        """Raise :class:`KeyboardInterrupt` if the run was cancelled (Ctrl-C, first failure)."""
        if self._cancelled is not None and self._cancelled():
            raise KeyboardInterrupt(f"node {self.node_id!r} cancelled")

    def check_memory(self, nbytes: float, *, what: str, input: str | None = None) -> None:
        """Raise :class:`NodeError` naming ``input`` if allocating about ``nbytes`` for
        ``what`` would exceed the memory budget (:func:`hairgraph.check_memory`)."""
        from ._memory import check_memory

        check_memory(nbytes, what=what, input=input)


@dataclasses.dataclass(frozen=True)
class PortSpec:
    """An input or output port: its name, its port type and whether it may stay unconnected."""

    name: str
    type: Any
    optional: bool = False
    doc: str = ""

    @property
    def type_name(self) -> str:
        return type_name(self.type)


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """A parameter: its annotation, default (``inspect.Parameter.empty`` if required),
    range, allowed values and documentation."""

    name: str
    annotation: Any
    default: Any
    range: Range | None = None
    doc: str = ""

    @property
    def required(self) -> bool:
        return self.default is inspect.Parameter.empty

    @property
    def path_kind(self) -> str | None:
        """``"file"`` or ``"folder"`` for path parameters, else None."""
        for t in _union_members(self.annotation):
            if t is File:
                return "file"
            if t is Folder:
                return "folder"
        return None

    def json_schema(self) -> dict[str, Any]:
        schema = _annotation_schema(self.annotation)
        if self.range is not None:
            r = self.range
            target = schema
            if "anyOf" in schema:  # put bounds on the numeric member
                target = next((s for s in schema["anyOf"] if s.get("type") in ("number", "integer")), schema)
            if r.min is not None:
                target["exclusiveMinimum" if r.exclusive_min else "minimum"] = r.min
            if r.max is not None:
                target["exclusiveMaximum" if r.exclusive_max else "maximum"] = r.max
        if not self.required:
            schema["default"] = _jsonable(self.default)
        if self.doc:
            schema["description"] = self.doc
        return schema


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """Everything the engine knows of a node type, read from its function."""

    name: str
    version: int
    func: Callable[..., Any]
    inputs: dict[str, PortSpec]
    params: dict[str, ParamSpec]
    outputs: dict[str, PortSpec]
    context_param: str | None
    doc: str
    module: str
    multi_output: bool
    threadsafe: bool = True
    files: Callable[..., Any] | None = None

    @property
    def summary(self) -> str:
        return self.doc.strip().splitlines()[0] if self.doc.strip() else ""

    def params_schema(self) -> dict[str, Any]:
        """JSON Schema (2020-12) of this node's ``params`` object."""
        return {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": f"{self.name} parameters",
            "type": "object",
            "properties": {n: p.json_schema() for n, p in self.params.items()},
            "required": [n for n, p in self.params.items() if p.required],
            "additionalProperties": False,
        }


# --------------------------------------------------------------------------- annotations


def _union_members(annotation: Any) -> tuple[Any, ...]:
    if typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    origin = typing.get_origin(annotation)
    if origin is typing.Union or origin is types.UnionType:
        return typing.get_args(annotation)
    return (annotation,)


def _strip_annotated(annotation: Any) -> tuple[Any, tuple[Any, ...]]:
    if typing.get_origin(annotation) is typing.Annotated:
        base, *meta = typing.get_args(annotation)
        return base, tuple(meta)
    return annotation, ()


def _annotation_schema(annotation: Any) -> dict[str, Any]:
    annotation, _ = _strip_annotated(annotation)
    origin = typing.get_origin(annotation)
    if origin is typing.Union or origin is types.UnionType:
        members = [_annotation_schema(a) for a in typing.get_args(annotation)]
        return {"anyOf": members}
    if origin is Literal:
        return {"enum": list(typing.get_args(annotation))}
    if origin in (tuple, list):
        args = [a for a in typing.get_args(annotation) if a is not Ellipsis]
        item = _annotation_schema(args[0]) if args else {}
        if origin is tuple and args and Ellipsis not in typing.get_args(annotation):
            return {"type": "array", "prefixItems": [_annotation_schema(a) for a in args],
                    "minItems": len(args), "maxItems": len(args)}
        return {"type": "array", "items": item}
    if origin is dict or annotation is dict:
        return {"type": "object"}
    if annotation in (File, Folder):
        return {"type": "string", "format": "path"}
    simple = {bool: "boolean", int: "integer", float: "number", str: "string", type(None): "null"}
    if annotation in simple:
        return {"type": simple[annotation]}
    if annotation is Any:
        return {}
    raise HairgraphError(f"unsupported parameter annotation {annotation!r}")


def _jsonable(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


def _param_docs(doc: str) -> dict[str, str]:
    """Descriptions from a numpydoc ``Parameters`` section (first paragraph of each)."""
    lines = inspect.cleandoc(doc or "").splitlines()
    out: dict[str, str] = {}
    try:
        start = next(i for i, ln in enumerate(lines) if ln.strip() == "Parameters"
                     and i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"})
    except StopIteration:
        return out
    current = None
    for ln in lines[start + 2:]:
        if ln.strip() and set(ln.strip()) == {"-"}:
            break  # next section's underline: drop its title from the last description
        if ln and not ln.startswith(" "):
            names = ln.split(":")[0]
            current = [n.strip() for n in names.split(",")]
            for n in current:
                out.setdefault(n, "")
        elif current and ln.strip():
            for n in current:
                out[n] = (out[n] + " " + ln.strip()).strip()
    # a section title directly above an underline was appended to the previous entry
    return {k: re.sub(r"\s+(Returns|Notes|Examples|Raises|See Also|Yields)$", "", v) for k, v in out.items()}


def _check_port_type(node_name: str, where: str, annotation: Any) -> tuple[Any, bool]:
    members = _union_members(annotation)
    optional = type(None) in members
    concrete = [m for m in members if m is not type(None)]
    if len(concrete) != 1:
        raise HairgraphError(f"node {node_name!r}: {where} must have one port type, got {annotation!r}")
    t = concrete[0]
    base = typing.get_origin(t) or t
    if not is_registered(base):
        raise HairgraphError(f"node {node_name!r}: {where} type {t!r} is not a registered port type")
    return base, optional


# --------------------------------------------------------------------------- decorator


def node(name: str, *, version: int, threadsafe: bool = True,
         files: Callable[..., Any] | None = None) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Register a typed function as the node type ``name``.

    Parameters
    ----------
    name : str
        Dotted node type name, ``family.action`` (``"strands.grow"``).
    version : int
        Implementation version; bump it whenever the output for the same inputs and
        parameters changes. (Cached results of edited code are not reused either way: the
        cache key holds a digest of the node's source, see ``hairgraph._code``.)
    threadsafe : bool
        False for a node that calls a library which must not run in two threads of one
        process at once (pymeshlab, writing a USD stage): the scheduler runs such nodes one
        at a time per process (one lane), whatever else runs beside them.
    files : callable, optional
        For a node with ``Files`` outputs whose file names follow from its parameters:
        ``files(params, inputs)`` returns the names it writes (a list, or a dict of lists
        by output port), so that validation finds output collisions before anything runs.
        ``params`` holds the parameters known before the run (defaults filled in; one
        whose value is not known yet is absent: a ``KeyError`` then means "not known");
        ``inputs`` has a key per connected input port, whose value is the list of file
        names a ``Files`` input will carry, when known, else None. Return None when the
        names cannot be told.

    Returns
    -------
    callable
        The function itself, still callable from Python (a default :class:`Context` is
        passed when none is given), with its :class:`NodeSpec` as ``__hairgraph_node__``.
    """
    if not _NAME_RE.match(name):
        raise HairgraphError(f"node name {name!r} must be dotted lower-case words, e.g. 'strands.grow'")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise HairgraphError(f"node {name!r}: version must be a positive integer")

    def register(func: Callable[..., Any]) -> Callable[..., Any]:
        hints = typing.get_type_hints(func, include_extras=True)
        sig = inspect.signature(func)
        doc = inspect.getdoc(func) or ""
        pdocs = _param_docs(doc)
        inputs: dict[str, PortSpec] = {}
        params: dict[str, ParamSpec] = {}
        context_param = None
        for p in sig.parameters.values():
            ann = hints.get(p.name, inspect.Parameter.empty)
            if ann is inspect.Parameter.empty:
                raise HairgraphError(f"node {name!r}: parameter {p.name!r} has no type annotation")
            if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD):
                t, optional = _check_port_type(name, f"input {p.name!r}", ann)
                optional = optional or p.default is not inspect.Parameter.empty
                inputs[p.name] = PortSpec(p.name, t, optional, pdocs.get(p.name, ""))
            elif p.kind is p.KEYWORD_ONLY:
                if _strip_annotated(ann)[0] is Context:
                    context_param = p.name
                    continue
                base, meta = _strip_annotated(ann)
                rng = next((m for m in meta if isinstance(m, Range)), None)
                _annotation_schema(ann)  # raises on unsupported types at declaration time
                params[p.name] = ParamSpec(p.name, ann, p.default, rng, pdocs.get(p.name, ""))
            else:
                raise HairgraphError(f"node {name!r}: *args / **kwargs are not allowed ({p.name!r})")
        ret = hints.get("return", inspect.Parameter.empty)
        if ret is inspect.Parameter.empty or ret is None or ret is type(None):
            raise HairgraphError(f"node {name!r}: the return annotation declares the outputs and is required")
        multi = isinstance(ret, type) and issubclass(ret, tuple) and hasattr(ret, "_fields")
        outputs: dict[str, PortSpec] = {}
        if multi:
            rhints = typing.get_type_hints(ret, include_extras=True)
            for field in ret._fields:
                t, optional = _check_port_type(name, f"output {field!r}", rhints[field])
                outputs[field] = PortSpec(field, t, optional)
        else:
            t, optional = _check_port_type(name, "return", ret)
            outputs["out"] = PortSpec("out", t, optional)

        spec_holder: list[NodeSpec] = []

        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            if context_param is not None and context_param not in kwargs:
                kwargs[context_param] = Context(spec_holder[0].name)
            for pname, pspec in params.items():
                if pspec.path_kind and isinstance(kwargs.get(pname), (str, os.PathLike)):
                    kwargs[pname] = pathlib.Path(kwargs[pname])
            return func(*args, **kwargs)

        spec = NodeSpec(name, version, wrapper, inputs, params, outputs, context_param, doc,
                        func.__module__, multi, bool(threadsafe), files)
        spec_holder.append(spec)
        existing = _NODES.get(name)
        if existing is not None and (existing.module, existing.func.__qualname__) != (spec.module, func.__qualname__):
            raise HairgraphError(f"node type {name!r} is already registered by {existing.module}")
        _NODES[name] = spec
        forget_module(spec.module)  # a (re)imported module's source is digested as imported
        wrapper.__hairgraph_node__ = spec  # type: ignore[attr-defined]
        return wrapper

    return register


def node_spec(name: str) -> NodeSpec:
    """The :class:`NodeSpec` of a registered node type; :class:`KeyError` if unknown."""
    return _NODES[name]


def registered_nodes() -> dict[str, NodeSpec]:
    """All registered node types by name (plugins loaded or not: see ``load_plugins``)."""
    return dict(_NODES)
