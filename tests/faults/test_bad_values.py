"""Defects 5 and 10 of issue 18: non-finite numbers are refused at validation, naming the
parameter; malformed graphs, paths and names give the engine's own errors, never a foreign
exception."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from hairgraph import GraphError, HairgraphError, NodeError, execute, load_graph, load_plugins

from faults_helpers import run_cli
from fault_captures import LOAD_GRAPH, write_tiny_capture

SEED = pathlib.Path(__file__).resolve().parents[2] / "graphs" / "seed.json"


@pytest.mark.parametrize("args, where, shown", [
    (["--input", "edge=nan"], "/inputs/edge", "NaN"),
    (["--input", "edge=1e999"], "/inputs/edge", "Infinity"),
    (["--input", "max_length=inf"], "/inputs/max_length", "Infinity"),
    (["--input", "max_length=-inf"], "/inputs/max_length", "-Infinity"),
    (["--set", "surface_flow.radius=NaN"], "/nodes/surface_flow/params/radius", "NaN"),
    (["--set", "grow.step=Infinity"], "/nodes/grow/params/step", "Infinity"),
])
def test_non_finite_numbers_are_refused_before_anything_runs(tmp_path, args, where, shown):
    p = run_cli("execute", str(SEED), "--input", f"capture={tmp_path}", *args, "--no-cache", "--out",
                str(tmp_path / "out"))
    assert p.returncode == 2, p.stderr
    assert f"{where}: " in p.stderr and f"{shown} is not a finite number" in p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "out").exists()


def test_validate_refuses_infinity_in_a_graph_file(tmp_path):
    doc = json.loads(SEED.read_text())
    doc["nodes"]["grow"]["params"]["step"] = float("inf")
    doc["inputs"]["edge"]["default"] = float("nan")
    g = tmp_path / "g.json"
    g.write_text(json.dumps(doc))  # json writes Infinity / NaN, and reads them back
    assert "Infinity" in g.read_text()
    p = run_cli("validate", str(g))
    assert p.returncode == 2
    assert "/nodes/grow/params/step: Infinity is not a finite number" in p.stderr
    assert "/inputs/edge/default: NaN is not a finite number" in p.stderr
    with pytest.raises(GraphError) as e:
        load_graph(g)
    assert {pr.location for pr in e.value.problems} == {"/nodes/grow/params/step", "/inputs/edge/default"}


def test_non_finite_python_inputs_and_overrides_are_graph_errors(tmp_path):
    load_plugins()
    graph = load_graph(SEED)
    with pytest.raises(GraphError, match="Infinity is not a finite number"):
        execute(graph, {"capture": tmp_path, "edge": float("inf")}, cache=None, out_dir=None)
    with pytest.raises(GraphError, match="radius: NaN is not a finite number"):
        execute(graph, {"capture": tmp_path}, {"surface_flow.radius": float("nan")}, cache=None, out_dir=None)


def test_malformed_graphs_are_graph_errors():
    deep: dict = {}
    d = deep
    for _ in range(500):
        d["x"] = {}
        d = d["x"]
    with pytest.raises(GraphError, match="nested more than"):
        load_graph({"format": "hairgraph/1", "nodes": {}, "deep": deep})
    with pytest.raises(GraphError, match="not an array"):
        load_graph([{"format": "hairgraph/1"}])
    with pytest.raises(GraphError, match="not an integer"):
        load_graph(42)
    with pytest.raises(GraphError, match="NUL"):
        load_graph("graphs/seed\0.json")


def test_a_deeply_nested_graph_file_is_a_graph_error(tmp_path):
    g = tmp_path / "deep.json"
    g.write_text('{"format": "hairgraph/1", "nodes": {}, "x": ' + "[" * 100000 + "]" * 100000 + "}")
    p = run_cli("validate", str(g))
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    g.write_text('{"format": "hairgraph/1", "nodes": {}, "x": ' + "[" * 300 + "]" * 300 + "}")
    p = run_cli("validate", str(g))
    assert p.returncode == 2 and "nested more than" in p.stderr, p.stderr


def test_a_nul_in_an_input_path_is_a_graph_error(tmp_path):
    graph = load_graph(LOAD_GRAPH)
    with pytest.raises(GraphError, match="NUL"):
        execute(graph, {"capture": str(tmp_path) + "\0x"}, cache=None, out_dir=None)
    p = run_cli("execute", str(SEED), "--input", "capture=/tmp/a\x01b", "--no-cache")
    assert p.returncode == 2 and "Traceback" not in p.stderr


def test_export_name_with_a_slash_names_the_parameter():
    from hairgraph.nodes.types import Strands
    from hairgraph.nodes.usd import export_groom

    pts = np.array([[0, 0, 0], [0, 1, 0]], np.float32)
    strands = Strands(pts, np.array([2], np.int32), np.array([0], np.int32), np.zeros((1, 3), np.float32))
    for bad in ("a/b", "../x", "", ".."):
        with pytest.raises(NodeError) as e:
            export_groom(strands, name=bad)
        assert e.value.input == "name" and "plain file name" in str(e.value)


def test_a_camera_inside_the_head_is_an_error_not_nan_px(tmp_path):
    from hairgraph.nodes.capture import load_capture

    cap = write_tiny_capture(tmp_path / "cap")
    doc = json.loads((cap / "capture.json").read_text())
    cam = doc["views"][0]["camera"]
    R = np.array(cam["R"])
    cam["t"] = (-R @ np.array([0.0, 1600.0, 0.0])).tolist()  # the camera centre at the head's centre
    (cap / "capture.json").write_text(json.dumps(doc))
    with pytest.raises(NodeError, match="lie behind the camera.*inside the head") as e:
        load_capture(cap)
    assert "views[0].camera" in str(e.value) and "'front'" in str(e.value)


def test_a_huge_parting_stroke_is_loaded_with_a_warning(tmp_path, caplog):
    import logging

    from hairgraph import Context
    from hairgraph.nodes.capture import load_capture

    cap = write_tiny_capture(tmp_path / "cap")
    doc = json.loads((cap / "capture.json").read_text())
    t = np.linspace(0, 1, 100_001)
    doc["parting"]["stroke"] = np.c_[20 + 8 * t, 15 + 2 * t].tolist()
    (cap / "capture.json").write_text(json.dumps(doc))
    with caplog.at_level(logging.WARNING, logger="hairgraph.node"):
        load_capture(cap, ctx=Context())
    assert "the parting stroke has 100001 points" in caplog.text
