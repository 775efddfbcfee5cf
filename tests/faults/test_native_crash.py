"""Defect 1 of issue 18: a malformed mesh file must not crash the process, and a batch in
which one capture crashes a native library still reports the others and exits 1."""

from __future__ import annotations

import json
import signal

import pytest

from faults_helpers import GOOD_OBJ, SEGFAULT_OBJ, run_cli, run_python
from fault_captures import LOAD_GRAPH, write_tiny_capture


def test_pymeshlab_really_crashes_on_the_file_the_loader_refuses(tmp_path):
    """The hazard is real: pymeshlab given the file directly dies by SIGSEGV; load_mesh
    refuses the same file with an error naming the line."""
    bad = tmp_path / "head.obj"
    bad.write_bytes(SEGFAULT_OBJ)
    raw = run_python(f"import pymeshlab; ms = pymeshlab.MeshSet(); ms.load_new_mesh({str(bad)!r})")
    assert raw.returncode == -signal.SIGSEGV
    ours = run_python("from hairgraph.nodes.mesh import load_mesh\n"
                      "from hairgraph import NodeError\n"
                      f"try:\n    load_mesh({str(bad)!r})\nexcept NodeError as e:\n    print('refused:', e)\n")
    assert ours.returncode == 0, ours.stderr
    assert "refused:" in ours.stdout and "head.obj" in ours.stdout and "line 4" in ours.stdout
    assert "vertex index 100000000" in ours.stdout


def _graph(tmp_path):
    g = tmp_path / "raw.json"
    g.write_text(json.dumps({
        "format": "hairgraph/1",
        "inputs": {"capture": {"type": "folder"}},
        "nodes": {"raw": {"type": "faults.raw_meshlab", "params": {"path": "$inputs.capture"}}},
        "outputs": {"n": "raw.out"},
    }))
    return g


def test_a_batch_survives_a_capture_that_segfaults_a_native_library(tmp_path):
    shoot = tmp_path / "shoot"
    for name in ("a", "b", "c"):
        (shoot / name).mkdir(parents=True)
        (shoot / name / "head.obj").write_bytes(SEGFAULT_OBJ if name == "b" else GOOD_OBJ)
    p = run_cli("batch", str(_graph(tmp_path)), "--captures", str(shoot / "*"), "--out", str(tmp_path / "out"),
                "--cache", str(tmp_path / "cache"), "--report", str(tmp_path / "r.json"), "--plain")
    assert p.returncode == 1, p.stderr
    rows = {line.split()[0]: line.split()[1] for line in p.stdout.splitlines()[1:4]}
    assert rows == {"a": "ok", "b": "failed", "c": "ok"}
    assert "2 of 3 capture(s) ok" in p.stdout
    report = json.loads((tmp_path / "r.json").read_text())
    b = next(c for c in report["captures"] if c["name"] == "b")
    assert "SIGSEGV" in b["error"] and "'raw'" in b["error"]
    a = next(c for c in report["captures"] if c["name"] == "a")
    assert a["status"] == "ok" and a["report"]["nodes"]["raw"]["status"] == "done"


def test_a_batch_without_isolation_is_still_taken_down_by_the_crash(tmp_path):
    """--no-isolate runs captures in-process: the crash ends the whole batch (what the
    isolation protects against; this pins down that the test above tests something)."""
    shoot = tmp_path / "shoot"
    for name in ("a", "b"):
        (shoot / name).mkdir(parents=True)
        (shoot / name / "head.obj").write_bytes(SEGFAULT_OBJ if name == "b" else GOOD_OBJ)
    p = run_cli("batch", str(_graph(tmp_path)), "--captures", str(shoot / "*"), "--out", str(tmp_path / "out"),
                "--no-cache", "--plain", "--no-isolate")
    assert p.returncode == -signal.SIGSEGV


def test_a_batch_of_real_captures_one_with_a_hostile_head_mesh(tmp_path):
    """The seed-graph failure mode: capture.load on a head.obj with an out-of-range index.
    The bad capture fails alone, naming the file and line; the others complete."""
    shoot = tmp_path / "shoot"
    for i in range(3):
        write_tiny_capture(shoot / f"cap{i}", i)
    head = shoot / "cap1" / "head.obj"
    head.write_bytes(head.read_bytes() + b"f 1 2 2147483648\n")
    g = tmp_path / "load.json"
    g.write_text(json.dumps(LOAD_GRAPH))
    p = run_cli("batch", str(g), "--captures", str(shoot / "cap*"), "--out", str(tmp_path / "out"),
                "--cache", str(tmp_path / "cache"), "--plain")
    assert p.returncode == 1, p.stderr
    rows = {line.split()[0]: line.split()[1] for line in p.stdout.splitlines()[1:4]}
    assert rows == {"cap0": "ok", "cap1": "failed", "cap2": "ok"}
    assert "head.obj" in p.stdout and "vertex index 2147483648" in p.stdout
    assert (tmp_path / "out" / "cap2" / "capture.json").is_file()


@pytest.mark.parametrize("group", [True, False])
def test_ctrl_c_stops_an_isolated_batch_and_its_children(tmp_path, group):
    import os
    import subprocess
    import sys
    import time

    from faults_helpers import cli_env

    shoot = tmp_path / "shoot"
    for name in ("a", "b"):
        (shoot / name).mkdir(parents=True)
    g = tmp_path / "sleep.json"
    g.write_text(json.dumps({"format": "hairgraph/1", "inputs": {"capture": {"type": "folder"}},
                             "nodes": {"s": {"type": "faults.sleep", "params": {"path": "$inputs.capture"}}},
                             "outputs": {"pid": "s.out"}}))
    p = subprocess.Popen([sys.executable, "-m", "hairgraph", "batch", str(g), "--captures", str(shoot / "*"),
                          "--no-cache", "--out", str(tmp_path / "out"), "--plain"], env=cli_env(),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(4)
    children = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True, text=True).stdout.split()
    assert children, "the capture runs in a child process"
    if group:
        os.killpg(p.pid, signal.SIGINT)  # Ctrl-C on a terminal reaches the whole process group
    else:
        p.send_signal(signal.SIGINT)  # the batch alone: it stops its children
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted" in err
    for pid in children:
        assert not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z"
