"""Defects 7 and 8 of issue 18 (and the output-collision part of 6): bad output and report
paths are said clearly before anything runs; corrupt objects of multi-output nodes are all
repaired by one rerun."""

from __future__ import annotations

import json
import os

import pytest

from hairgraph import Cache, HairgraphError, execute, load_graph, load_plugins

from faults_helpers import run_cli
from fault_captures import LOAD_GRAPH, write_tiny_capture


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("outputs")
    cap = write_tiny_capture(root / "cap")
    g = root / "load.json"
    g.write_text(json.dumps(LOAD_GRAPH))
    layered = json.loads(json.dumps(LOAD_GRAPH))
    layered["nodes"]["under"] = {"type": "files.under", "inputs": {"files": "write.out"},
                                 "params": {"folder": "layers"}}
    layered["outputs"] = {"files": "under.out"}
    g2 = root / "layered.json"
    g2.write_text(json.dumps(layered))
    return root, cap, g, g2


def _cli(graph, cap, *args):
    return run_cli("execute", str(graph), "--input", f"capture={cap}", "--no-cache", "--plain", *args)


def _no_traceback(p):
    assert "Traceback" not in p.stderr and p.stderr.strip().splitlines()[-1].startswith("error: "), p.stderr


def test_out_that_is_a_file_or_cannot_be_made(setup, tmp_path):
    _, cap, g, _ = setup
    f = tmp_path / "file"
    f.write_text("x")
    for out, message in [(f, "is a file, not a folder"), (f / "sub", "is a file, not a folder")]:
        p = _cli(g, cap, "--out", str(out))
        assert p.returncode == 2, p.stderr
        _no_traceback(p)
        assert message in p.stderr
        assert "started" not in p.stderr  # said before any node ran
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling")
    p = _cli(g, cap, "--out", str(tmp_path / "dangling"))
    assert p.returncode == 2 and "dangling symbolic link" in p.stderr
    _no_traceback(p)


@pytest.mark.parametrize("kind", ["dangling", "file"])
def test_out_layers_that_is_a_dangling_link_or_a_file(setup, tmp_path, kind):
    _, cap, _, g2 = setup
    out = tmp_path / "out"
    out.mkdir()
    if kind == "dangling":
        os.symlink(tmp_path / "nowhere", out / "layers")
    else:
        (out / "layers").write_text("x")
    p = _cli(g2, cap, "--out", str(out))
    assert p.returncode == 1, p.stderr  # found when the files are written: the run fails
    _no_traceback(p)
    assert "layers" in p.stderr and ("dangling symbolic link" in p.stderr or "is a file, not a folder" in p.stderr)
    assert sorted(x.name for x in out.iterdir()) == ["layers"]


def test_report_that_is_a_folder_or_under_a_file(setup, tmp_path):
    _, cap, g, _ = setup
    (tmp_path / "rdir").mkdir()
    (tmp_path / "file").write_text("x")
    for report, message in [(tmp_path / "rdir", "is a folder"), (tmp_path / "file" / "r.json", "is a file")]:
        p = _cli(g, cap, "--out", str(tmp_path / "out"), "--report", str(report))
        assert p.returncode == 2, p.stderr
        _no_traceback(p)
        assert message in p.stderr
        assert not (tmp_path / "out").exists()
    p = run_cli("batch", str(g), "--captures", str(cap), "--no-cache", "--out", str(tmp_path / "bout"),
                "--report", str(tmp_path / "rdir"))
    assert p.returncode == 2 and "is a folder" in p.stderr
    _no_traceback(p)


def test_an_output_collision_writes_nothing(setup, tmp_path):
    _, cap, _, _ = setup
    doc = json.loads(json.dumps(LOAD_GRAPH))
    doc["nodes"]["write2"] = {"type": "capture.write", "inputs": {"capture": "load.capture"},
                              "params": {"image_format": "tif"}}
    doc["outputs"] = {"a": "write.out", "b": "write2.out"}
    run = execute(load_graph(doc), {"capture": cap}, out_dir=tmp_path / "out", cache=None, check=False)
    assert not run.ok and "both write 'capture.json'" in str(run.error)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_every_corrupt_object_of_a_multi_output_node_is_repaired_by_one_rerun(setup, tmp_path):
    _, cap, _, _ = setup
    load_plugins()
    doc = {"format": "hairgraph/1", "inputs": {"capture": {"type": "folder"}},
           "nodes": {"load": {"type": "capture.load", "params": {"path": "$inputs.capture"}}},
           "outputs": {"capture": "load.capture", "head": "load.head", "boundary": "load.scalp_boundary"}}
    graph = load_graph(doc)
    cache = Cache(tmp_path / "cache")
    first = execute(graph, {"capture": cap}, cache=cache, out_dir=None)
    objects = sorted(p for p in cache.objects.glob("*/*"))
    assert len(objects) == 3
    for p in objects:  # flip the last byte of every object
        data = bytearray(p.read_bytes())
        data[-1] ^= 0xFF
        p.write_bytes(bytes(data))
    second = execute(graph, {"capture": cap}, cache=cache, out_dir=None)
    assert second.report["nodes"]["load"].get("recomputed")
    third = execute(graph, {"capture": cap}, cache=cache, out_dir=None)
    assert third.report["nodes"]["load"]["cache_hit"] and not third.report["nodes"]["load"].get("recomputed")
    for p in cache.objects.glob("*/*"):
        assert cache.get_object(p.name) is not None
    assert {k: v["hash"] for k, v in third.report["outputs"].items()} == \
        {k: v["hash"] for k, v in first.report["outputs"].items()}


def test_put_object_replaces_a_corrupt_object_of_the_same_name(tmp_path):
    cache = Cache(tmp_path / "cache")
    oid = cache.put_object(b"hello world")
    path = cache._object_path(oid)
    with open(path, "wb") as f:
        f.write(b"hellO world")  # same size, other bytes
    assert cache.put_object(b"hello world") == oid
    assert cache.get_object(oid) == b"hello world"
