"""A cache that cannot serve a stale result: node code, kernel files and port type schemas
are part of what a cache hit needs (issue 17, item 2).

Each test edits a real plugin package on disk between two command-line runs sharing one
cache, as a plugin author would, without bumping the node's ``version``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import textwrap

import numpy as np
import pytest

from hairgraph import dump, load, port_type
from hairgraph._code import code_digest, module_closure
from hairgraph._porttypes import SchemaMismatch, type_schema

from conftest import run_cli, write_graph  # noqa: E402

NODE_MODULE = '''
from hairgraph import node
from ._maths import factor


@node("stale.value", version=1)
def value(*, x: float = 1.0) -> float:
    """x times a factor, plus the kernel file's length."""
    import pathlib
    kernel = (pathlib.Path(__file__).parent / "k.cl").read_text()
    return x * factor() * {mult} + len(kernel)
'''


def make_plugin(root: pathlib.Path, name: str, *, mult: int = 1, factor: float = 2.0, kernel: str = "abc") -> None:
    pkg = root / name
    pkg.mkdir(parents=True, exist_ok=True)
    (pkg / "__init__.py").write_text("from . import _nodes  # noqa: F401\n")
    (pkg / "_nodes.py").write_text(NODE_MODULE.format(mult=mult))
    (pkg / "_maths.py").write_text(f"def factor():\n    return {factor}\n")
    (pkg / "_unused.py").write_text("X = 1\n")  # imported by nothing
    (pkg / "k.cl").write_text(kernel)


def plugin_path(lib: pathlib.Path) -> str:
    return os.pathsep.join([str(lib), str(pathlib.Path(__file__).parent), os.environ.get("PYTHONPATH", "")])


def run(tmp_path: pathlib.Path, name: str) -> tuple[float, bool]:
    graph = write_graph(tmp_path / "g.json", {"nodes": {"v": {"type": "stale.value"}}, "outputs": {"v": "v.out"}})
    report = tmp_path / "report.json"
    proc = run_cli("execute", str(graph), "--cache", str(tmp_path / "cache"), "--plain", "--report", str(report),
                   env={"PYTHONPATH": plugin_path(tmp_path / "lib"),
                        "HAIRGRAPH_PLUGINS": name})
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(report.read_text())
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("v: "))
    return float(line.split()[1]), rep["nodes"]["v"]["cache_hit"]


@pytest.mark.parametrize("edit", ["function", "helper module", "kernel file"])
def test_an_edited_node_never_serves_its_old_result(tmp_path, edit):
    name = f"stale_{edit.replace(' ', '_')}"
    lib = tmp_path / "lib"
    make_plugin(lib, name)
    assert run(tmp_path, name) == (2.0 + 3, False)
    assert run(tmp_path, name) == (2.0 + 3, True)  # unchanged: a hit
    if edit == "function":
        make_plugin(lib, name, mult=10)
        expected = 20.0 + 3
    elif edit == "helper module":
        make_plugin(lib, name, factor=5.0)
        expected = 5.0 + 3
    else:
        make_plugin(lib, name, kernel="abcdefg")
        expected = 2.0 + 7
    assert run(tmp_path, name) == (expected, False)  # the edit runs, version not bumped
    assert run(tmp_path, name) == (expected, True)


def test_editing_a_module_the_node_does_not_import_keeps_it_cached(tmp_path):
    lib = tmp_path / "lib"
    make_plugin(lib, "stale_unrelated")
    run(tmp_path, "stale_unrelated")
    (lib / "stale_unrelated" / "_unused.py").write_text("X = 2\n")
    assert run(tmp_path, "stale_unrelated") == (5.0, True)


def test_the_digest_follows_imports_inside_functions_and_kernels(tmp_path, monkeypatch):
    lib = tmp_path / "lib"
    make_plugin(lib, "stale_closure")
    monkeypatch.syspath_prepend(str(lib))
    import importlib

    importlib.import_module("stale_closure")
    assert module_closure("stale_closure._nodes") == ["stale_closure", "stale_closure._maths", "stale_closure._nodes"]
    digest, parts = code_digest("stale_closure._nodes", details=True)
    assert "stale_closure/k.cl" in parts and "stale_closure._unused" not in parts
    (lib / "stale_closure" / "k.cl").write_text("changed")
    assert code_digest("stale_closure._nodes") != digest  # kernel files are re-read when they change


def test_a_digest_imports_nothing(tmp_path, monkeypatch):
    """A module the node imports only when called (and a subpackage not imported yet) is
    in the digest, read from disk, but not imported by it."""
    lib = tmp_path / "lib"
    make_plugin(lib, "stale_lazy")
    pkg = lib / "stale_lazy"
    source = (pkg / "_nodes.py").read_text().replace("stale.value", "stale.lazy")  # a type of its own
    (pkg / "_nodes.py").write_text(source + textwrap.dedent('''
        def later():
            from . import _lazy
            from .sub._deep import Y
            return _lazy.X + Y
        '''))
    (pkg / "_lazy.py").write_text("raise RuntimeError('imported by the digest')\n")
    (pkg / "sub").mkdir()
    (pkg / "sub" / "__init__.py").write_text("raise RuntimeError('imported by the digest')\n")
    (pkg / "sub" / "_deep.py").write_text("Y = 1\n")
    monkeypatch.syspath_prepend(str(lib))
    import importlib
    import sys

    importlib.import_module("stale_lazy")
    closure = module_closure("stale_lazy._nodes")
    assert {"stale_lazy._lazy", "stale_lazy.sub", "stale_lazy.sub._deep"} <= set(closure)
    assert not {"stale_lazy._lazy", "stale_lazy.sub", "stale_lazy.sub._deep"} & set(sys.modules)
    digest = code_digest("stale_lazy._nodes")
    (pkg / "sub" / "_deep.py").write_text("Y = 2\n")
    # sources are read once per process: a fresh process sees the edit
    from hairgraph._code import forget_module

    for m in closure:
        forget_module(m)
    assert code_digest("stale_lazy._nodes") != digest


# --------------------------------------------------------------------------- port type schemas

TYPES_V1 = '''
import dataclasses
import numpy as np
from hairgraph import port_type


@port_type("stale.Blob")
@dataclasses.dataclass(frozen=True)
class Blob:
    data: np.ndarray
'''

TYPES_V2 = TYPES_V1 + "    label: str = 'new'\n"

USE_TYPES = '''
import numpy as np
from hairgraph import node
from stale_types import Blob


@node("stale.blob", version=1)
def blob(*, n: int = 3) -> Blob:
    """A blob of n zeros."""
    return Blob(np.zeros(n))


@node("stale.label", version=1)
def label(b: Blob) -> str:
    """The blob's label, if it has one."""
    return getattr(b, "label", "no label attribute")
'''


def test_a_port_type_that_gained_a_field_is_a_miss_not_an_object_without_it(tmp_path):
    # the type lives in another library than the nodes, so the code digest does not see
    # its edit: the schema recorded in the entry and the object's header must
    lib = tmp_path / "lib"
    (lib / "stale_types").mkdir(parents=True)
    (lib / "stale_types" / "__init__.py").write_text(TYPES_V1)
    (lib / "stale_users").mkdir()
    (lib / "stale_users" / "__init__.py").write_text(USE_TYPES)
    graph = write_graph(tmp_path / "g.json", {"nodes": {"b": {"type": "stale.blob"},
                                                        "l": {"type": "stale.label", "inputs": {"b": "b.out"}}},
                                              "outputs": {"label": "l.out", "blob": "b.out"}})

    def go():
        report = tmp_path / "r.json"
        proc = run_cli("execute", str(graph), "--cache", str(tmp_path / "cache"), "--plain", "--report", str(report),
                       env={"PYTHONPATH": plugin_path(lib), "HAIRGRAPH_PLUGINS": "stale_users"})
        assert proc.returncode == 0, proc.stderr
        return json.loads(report.read_text())["nodes"], proc.stdout

    nodes, out = go()
    assert "label: 'no label attribute'" in out
    (lib / "stale_types" / "__init__.py").write_text(TYPES_V2)
    nodes, out = go()
    assert not nodes["b"]["cache_hit"]  # the stored Blob has the old fields: recomputed
    assert "label: 'new'" in out


def test_a_stored_value_of_another_schema_does_not_load():
    @port_type("test.SchemaA")
    @dataclasses.dataclass(frozen=True)
    class A:
        x: np.ndarray

    blob = dump(A(np.arange(3)))
    old_schema = type_schema(A)
    assert load(blob).x.tolist() == [0, 1, 2]

    @port_type("test.SchemaA")
    @dataclasses.dataclass(frozen=True)
    class A:  # noqa: F811  (the same class, edited: a field added)
        x: np.ndarray
        y: float = 0.5

    assert type_schema(A) != old_schema
    with pytest.raises(SchemaMismatch, match=r"fields \(x\); the class has version 1 and fields \(x, y\)"):
        load(blob)

    @port_type("test.SchemaA", version=2)
    @dataclasses.dataclass(frozen=True)
    class A:  # noqa: F811  (the same fields, a new meaning)
        x: np.ndarray

    with pytest.raises(SchemaMismatch, match="schema version 1"):
        load(blob)
    assert load(dump(A(np.arange(2)))).x.tolist() == [0, 1]


def test_the_schema_version_is_in_the_content_hash():
    from hairgraph import content_hash

    @port_type("test.SchemaB")
    @dataclasses.dataclass(frozen=True)
    class B:
        x: int

    h1 = content_hash(B(1))

    @port_type("test.SchemaB", version=2)
    @dataclasses.dataclass(frozen=True)
    class B:  # noqa: F811
        x: int

    assert content_hash(B(1)) != h1
