"""Graph files: loading, validation (every problem, located), overrides, the schema."""

from __future__ import annotations

import json
import pathlib

import jsonschema
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hairgraph
from hairgraph import GraphError, HairgraphError, load_graph
from hairgraph._graph import schema_surely_valid

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCHEMA_VALIDATOR = jsonschema.Draft202012Validator(hairgraph.graph_schema())


def doc(**parts):
    return {"format": "hairgraph/1", **parts}


def problems_of(d) -> dict[str, str]:
    with pytest.raises(GraphError) as info:
        load_graph(d)
    return {p.location: p.message for p in info.value.problems}


def test_valid_graph_loads_with_inputs_nodes_outputs():
    d = doc(inputs={"k": {"type": "number", "default": 2, "description": "a number"}},
            nodes={"c": {"type": "test.const", "params": {"value": "$inputs.k"}},
                   "s": {"type": "test.scale", "inputs": {"x": "c.out"}}},
            outputs={"y": "s.out", "z": "c"})
    assert schema_surely_valid(d) and SCHEMA_VALIDATOR.is_valid(d)
    g = load_graph(d)
    assert set(g.nodes) == {"c", "s"}
    assert g.inputs["k"].default == 2 and g.inputs["k"].description == "a number"
    assert str(g.outputs["y"]) == "s.out"
    assert g.output_port(g.outputs["z"]) == "out"  # a single-output node may be named alone
    assert list(g.dag().edges) == [("c", "s")]


def test_every_problem_is_reported_together_with_its_location():
    found = problems_of(doc(
        nodes={"a": {"type": "test.cnst"},
               "b": {"type": "test.scale", "inputs": {"x": "c.out"}, "params": {"factor": 1000, "mod": "x"}},
               "c": {"type": "test.scale", "inputs": {"x": "b.out"}},
               "d": {"type": "test.total", "inputs": {"x": "b.out"}},
               "e": {"type": "test.add", "inputs": {"q": "b.out"}},
               "f": {"type": "test.needs_param"},
               "g": {"type": "test.scale", "params": {"mode": "pow"}, "inputs": {"x": "b.nope"}}},
        outputs={"o": "zz.out"}, extra=True))
    assert "test.const" in found["/nodes/a/type"]  # nearest name suggested
    assert "maximum" in found["/nodes/b/params/factor"]
    assert "'mode'" in found["/nodes/b/params/mod"]
    assert "ndarray" in found["/nodes/d/inputs/x"] and "float" in found["/nodes/d/inputs/x"]
    assert "no input 'q'" in found["/nodes/e/inputs/q"]
    assert "required input 'a'" in found["/nodes/e/inputs"]
    assert "requires parameter" in found["/nodes/f/params"]
    assert "pow" in found["/nodes/g/params/mode"]
    assert "no output 'nope'" in found["/nodes/g/inputs/x"]
    assert "no node 'zz'" in found["/outputs/o"]
    assert "extra" in found[""]
    cycle = [m for loc, m in found.items() if m.startswith("cycle")]
    assert cycle == ["cycle: b -> c -> b"]


def test_graph_inputs_are_checked_against_what_they_feed():
    found = problems_of(doc(
        inputs={"n": {"type": "integer", "default": "x"}, "p": {"type": "folder"},
                "m": {"type": "Mesh" if "Mesh" in hairgraph.registered_types() else "Files"},
                "t": {"type": "numbr"}, "f": {"type": "number", "default": 500}},
        nodes={"r": {"type": "test.read", "params": {"path": "$inputs.p"}},
               "s": {"type": "test.scale", "inputs": {"x": "$inputs.m"}, "params": {"factor": "$inputs.f"}},
               "q": {"type": "test.scale", "inputs": {"x": "$inputs.missing"}}}))
    assert "not a valid integer" in found["/inputs/n/default"]
    assert "takes a file" in found["/nodes/r/params/path"]
    assert "input 'x'" in found["/nodes/s/inputs/x"]
    assert "number" in found["/inputs/t/type"]
    assert "maximum" in found["/inputs/f/default"]
    assert "no graph input 'missing'" in found["/nodes/q/inputs/x"]


def test_overrides_are_validated_and_located():
    g = load_graph(doc(nodes={"s": {"type": "test.scale", "inputs": {"x": "c.out"}}, "c": {"type": "test.const"}}))
    assert g.with_overrides({"s.factor": 3}).nodes["s"].params == {"factor": 3}
    assert g.with_overrides({"s": {"mode": "div"}}).nodes["s"].params == {"mode": "div"}
    bad = g.with_overrides({"s.factor": -1, "s.fact": 1})
    found = {p.location: p.message for p in bad.problems()}
    assert "(--set)" in found["/nodes/s/params/fact"] and "minimum" in found["/nodes/s/params/factor"]
    with pytest.raises(GraphError, match="no node 'x'"):
        g.with_overrides({"x.factor": 1})


def test_bad_files_raise_graph_errors(tmp_path):
    (tmp_path / "a.json").write_text("{ nope")
    with pytest.raises(GraphError, match="not valid JSON"):
        load_graph(tmp_path / "a.json")
    with pytest.raises(GraphError, match="cannot read"):
        load_graph(tmp_path / "missing.json")
    (tmp_path / "b.json").write_text("[1, 2]")
    with pytest.raises(GraphError, match="JSON object"):
        load_graph(tmp_path / "b.json")


def test_graph_file_base_dir_is_its_folder(tmp_path):
    path = tmp_path / "sub" / "g.json"
    path.parent.mkdir()
    path.write_text(json.dumps(doc(nodes={"c": {"type": "test.const"}})))
    assert load_graph(path).base_dir == path.parent.resolve()


def test_shipped_schema_matches_the_package_copy_and_is_valid():
    shipped = json.loads((ROOT / "schemas" / "graph.schema.json").read_text())
    assert shipped == hairgraph.graph_schema()
    jsonschema.Draft202012Validator.check_schema(shipped)


def test_repository_graphs_validate_against_the_schema():
    graphs = sorted((ROOT / "graphs").glob("*.json"))
    validator = jsonschema.Draft202012Validator(hairgraph.graph_schema())
    for path in graphs:
        errors = list(validator.iter_errors(json.loads(path.read_text())))
        assert not errors, f"{path.name}: {errors[0].message}"


# --------------------------------------------------------------------------- property tests

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=20)
names = st.sampled_from(["a", "b", "c", "x", "out", "value", "factor", "$inputs.k", "k", "", "a.out", "b.out",
                         "c.low", "$inputs.", "..", "test.const", "test.scale", "test.add", "test.split"])
node_docs = st.fixed_dictionaries(
    {"type": st.sampled_from(["test.const", "test.scale", "test.add", "test.split", "test.total", "no.such"]) | names},
    optional={"params": st.dictionaries(names, json_values | names, max_size=3),
              "inputs": st.dictionaries(names, names | json_values, max_size=3)})
graph_docs = st.fixed_dictionaries(
    {"format": st.sampled_from(["hairgraph/1", "hairgraph/2"]) | json_values},
    optional={"nodes": st.dictionaries(names, node_docs | json_values, max_size=4),
              "inputs": st.dictionaries(names, st.fixed_dictionaries({"type": names | json_values},
                                                                     optional={"default": json_values}) | json_values,
                                        max_size=3),
              "outputs": st.dictionaries(names, names | json_values, max_size=3)})


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(graph_docs)
def test_loader_raises_only_graph_errors_on_structured_documents(d):
    if schema_surely_valid(d):  # the fast path never hides a schema problem
        assert SCHEMA_VALIDATOR.is_valid(d)
    try:
        g = load_graph(d)
    except GraphError as err:
        assert err.problems and all(p.location == "" or p.location.startswith("/") for p in err.problems)
        return
    hairgraph.plan(g)  # a valid graph can be planned


@settings(max_examples=100, deadline=None)
@given(json_values)
def test_loader_raises_only_graph_errors_on_any_json(d):
    try:
        load_graph(d) if isinstance(d, dict) else hairgraph.Graph(d).validate()
    except HairgraphError:
        pass


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_loader_raises_only_graph_errors_on_any_bytes(tmp_path, data):
    path = tmp_path / "g.json"
    path.write_bytes(data)
    try:
        load_graph(path)
    except GraphError:
        pass


def test_broken_node_library_is_reported_next_to_unknown_types(monkeypatch):
    from hairgraph import _plugins

    monkeypatch.setattr(_plugins.importlib.metadata, "entry_points", lambda group: [])
    monkeypatch.setenv("HAIRGRAPH_PLUGINS", "engine_testnodes, no_such_node_library_xyz")
    monkeypatch.setattr(_plugins, "_errors", {})
    loaded = hairgraph.load_plugins(force=True)
    assert loaded == ["engine_testnodes"]
    assert "no_such_node_library_xyz" in hairgraph.plugin_errors()
    found = problems_of(doc(nodes={"x": {"type": "studio.thing"}}))
    assert "node library 'no_such_node_library_xyz' failed to load" in found["/nodes/x/type"]
    with pytest.raises(HairgraphError, match="no_such_node_library_xyz"):
        hairgraph.load_plugins(force=True, strict=True)


def test_types_of_installed_libraries_load_on_demand():
    """A fresh process validates a graph of the installed node library without calling
    load_plugins: the first unknown type loads the libraries."""
    import subprocess
    import sys

    code = ("import hairgraph, hairgraph._plugins as p; assert not p.plugins_loaded(); "
            "g = hairgraph.load_graph('graphs/seed.json'); assert p.plugins_loaded(); print(len(g.nodes))")
    root = pathlib.Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout.split()[-1]) > 10


def test_unknown_type_tries_the_node_libraries_once(monkeypatch):
    from hairgraph import _plugins

    monkeypatch.setattr(_plugins, "_loaded", False)
    calls = []
    monkeypatch.setattr(_plugins, "load_plugins", lambda **kw: calls.append(kw) or [])
    found = problems_of(doc(nodes={"x": {"type": "studio.thing"}}))
    assert "unknown node type 'studio.thing'" in found["/nodes/x/type"]
    assert len(calls) == 1  # one attempt, for the unknown type
