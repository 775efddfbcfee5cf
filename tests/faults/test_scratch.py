"""Scratch folders of native writers (USD export, validation): a process killed inside one
leaves it behind, and the next scratch folder made removes it (issue 18, defect 6)."""

import os
import signal
import subprocess
import sys
import time

from hairgraph.nodes._scratch import scratch_dir, scratch_root

_HOLD = """
import sys, time
from hairgraph.nodes._scratch import scratch_dir
with scratch_dir("usd-export") as d:
    (d / "layers").mkdir()
    (d / "layers" / "strands.usdc").write_bytes(b"half written")
    print(d, flush=True)
    time.sleep(60)
"""


def test_a_killed_writers_scratch_folder_is_removed_by_the_next(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    p = subprocess.Popen([sys.executable, "-c", _HOLD], env={**os.environ}, stdout=subprocess.PIPE, text=True)
    try:
        left = p.stdout.readline().strip()
        assert left and os.path.isdir(left)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    assert os.path.isdir(left)  # the kill left it behind
    with scratch_dir("usd-validate") as mine:
        assert not os.path.exists(left)  # removed: its owner is gone
        assert mine.parent == scratch_root() and mine.is_dir()
    assert not mine.exists()


def test_a_live_processs_scratch_folder_is_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)
    p = subprocess.Popen([sys.executable, "-c", _HOLD], env={**os.environ}, stdout=subprocess.PIPE, text=True)
    try:
        held = p.stdout.readline().strip()
        with scratch_dir("usd-validate"):
            assert os.path.isdir(held)  # its owner still runs
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    time.sleep(0.05)
    with scratch_dir("usd-validate"):
        assert not os.path.exists(held)


def test_export_leaves_no_scratch_folder(tmp_path, monkeypatch):
    import numpy as np

    import tempfile
    from hairgraph.nodes.types import Strands
    from hairgraph.nodes.usd import export_groom

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)
    s = Strands(np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0]], np.float32), np.array([3], np.int32),
                np.array([0], np.int32), np.array([1], np.int32))
    files = export_groom(s)
    assert "groom.usda" in set(files.names)
    assert list(scratch_root().iterdir()) == []
