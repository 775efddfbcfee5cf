"""Defects 2, 3 and 9 of issue 18: folder hashing stays inside the folder and always ends;
path checks come before the cache lookup; the stat memo never serves a stale hash."""

from __future__ import annotations

import json
import os
import time

import pytest

from hairgraph import HairgraphError, NodeError, execute, load_graph, load_plugins
from hairgraph._filehash import MAX_DEPTH, FileHasher

from fault_captures import LOAD_GRAPH, write_tiny_capture


def test_a_link_loop_in_a_folder_ends_with_the_same_hash_every_time(tmp_path):
    (tmp_path / "a" / "b").mkdir(parents=True)
    (tmp_path / "a" / "f.txt").write_text("x")
    os.symlink("..", tmp_path / "a" / "b" / "up")          # a -> b -> up -> a -> ...
    os.symlink("loop2", tmp_path / "a" / "loop1")          # a dangling loop of links
    os.symlink("loop1", tmp_path / "a" / "loop2")
    h = FileHasher()
    t = time.perf_counter()
    first = h.folder_hash(tmp_path / "a")
    assert time.perf_counter() - t < 5
    assert h.bytes_read == 1  # f.txt once, nothing through the links
    assert FileHasher().folder_hash(tmp_path / "a") == first


def test_a_link_to_outside_the_folder_is_refused_before_anything_is_read(tmp_path):
    (tmp_path / "cap").mkdir()
    (tmp_path / "cap" / "f.txt").write_text("x")
    os.symlink("/", tmp_path / "cap" / "root")
    h = FileHasher(tmp_path / "memo")
    with pytest.raises(HairgraphError, match="root is a symbolic link leading outside the folder"):
        h.folder_hash(tmp_path / "cap")
    assert h.bytes_read <= 1
    assert not (tmp_path / "memo").exists() or len(list((tmp_path / "memo").iterdir())) <= 1
    (tmp_path / "secret").write_text("outside")
    os.unlink(tmp_path / "cap" / "root")
    os.symlink(tmp_path / "secret", tmp_path / "cap" / "leak.txt")
    with pytest.raises(HairgraphError, match="leak.txt is a symbolic link leading outside"):
        h.folder_hash(tmp_path / "cap")


def test_links_inside_the_folder_and_special_files_are_fine(tmp_path):
    (tmp_path / "cap" / "sub").mkdir(parents=True)
    (tmp_path / "cap" / "sub" / "f.txt").write_text("x")
    os.symlink("sub/f.txt", tmp_path / "cap" / "alias.txt")
    os.symlink("sub", tmp_path / "cap" / "alias")
    os.mkfifo(tmp_path / "cap" / "pipe")  # reading it would block forever
    h = FileHasher()
    first = h.folder_hash(tmp_path / "cap")
    (tmp_path / "cap" / "sub" / "f.txt").write_text("y")
    assert FileHasher().folder_hash(tmp_path / "cap") != first


def test_a_very_deep_folder_is_an_error_not_a_recursion_error(tmp_path):
    d = tmp_path / "deep"
    path = str(d)
    os.makedirs(path)
    fd = os.open(path, os.O_RDONLY)
    try:  # deeper than PATH_MAX allows by name: made relative to each new folder
        for _ in range(3 * MAX_DEPTH):
            os.mkdir("d", dir_fd=fd)
            nfd = os.open("d", os.O_RDONLY, dir_fd=fd)
            os.close(fd)
            fd = nfd
    finally:
        os.close(fd)
    with pytest.raises(HairgraphError, match=f"more than {MAX_DEPTH} folders deep"):
        FileHasher().folder_hash(d)


def test_a_nul_in_a_path_is_an_error_not_a_value_error(tmp_path):
    with pytest.raises(HairgraphError, match="NUL"):
        FileHasher().file_hash(str(tmp_path / "a\0b"))
    with pytest.raises(HairgraphError, match="NUL"):
        FileHasher().folder_hash(str(tmp_path) + "\0")


def _run(graph, cap, cache):
    return execute(graph, {"capture": cap}, out_dir=None, cache=cache, check=False)


def test_a_cache_hit_does_not_skip_the_escape_check(tmp_path):
    """head.obj cached as a file, then replaced by a link to the same bytes outside the
    folder: the cached run must refuse as the uncached one does."""
    load_plugins()
    cap = write_tiny_capture(tmp_path / "cap")
    graph = load_graph(LOAD_GRAPH)
    assert _run(graph, cap, tmp_path / "cache").ok
    outside = tmp_path / "outside.obj"
    outside.write_bytes((cap / "head.obj").read_bytes())
    (cap / "head.obj").unlink()
    os.symlink(outside, cap / "head.obj")
    for cache in (tmp_path / "cache", None):
        run = _run(graph, cap, cache)
        assert not run.ok
        assert "head.obj is a symbolic link leading outside the folder" in str(run.error)
        assert run.error.node == "load"


def test_a_manifest_linked_from_outside_is_refused_even_uncached(tmp_path):
    from hairgraph.nodes.capture import load_capture

    load_plugins()
    cap = write_tiny_capture(tmp_path / "cap")
    real = tmp_path / "elsewhere.json"
    real.write_bytes((cap / "capture.json").read_bytes())
    (cap / "capture.json").unlink()
    os.symlink(real, cap / "capture.json")
    with pytest.raises(NodeError, match="manifest leaves the capture folder"):
        load_capture(cap)
    run = _run(load_graph(LOAD_GRAPH), cap, None)
    assert not run.ok and "leading outside the folder" in str(run.error)


def _age(path, seconds=10.0):
    t = time.time() - seconds
    os.utime(path, (t, t))


def test_an_edit_that_keeps_size_mtime_and_inode_is_seen(tmp_path, monkeypatch):
    """The stat memo: an in-place edit of the same size whose mtime is put back (as
    `touch -d` or a restoring tool does) changes the hash (the inode change time moved),
    even once the edit is older than the racy window."""
    import hairgraph._filehash as fh

    monkeypatch.setattr(fh, "_RACY_NS", 200_000_000)
    f = tmp_path / "capture.json"
    f.write_text('{"a": 1}')
    _age(f)
    time.sleep(0.3)
    memo = tmp_path / "memo"
    first = FileHasher(memo).file_hash(f)
    again = FileHasher(memo)
    assert again.file_hash(f) == first and again.bytes_read == 0  # memoised on disk
    st = os.stat(f)
    with open(f, "r+b") as fh_:  # same inode, same size
        fh_.write(b'{"a": 2}')
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    st2 = os.stat(f)
    assert (st2.st_size, st2.st_mtime_ns, st2.st_ino) == (st.st_size, st.st_mtime_ns, st.st_ino)
    time.sleep(0.3)  # past the racy window: only the change time tells
    second = FileHasher(memo).file_hash(f)  # a new process: the memo on disk
    assert second != first


def test_a_file_changed_just_now_is_not_memoised(tmp_path, monkeypatch):
    import hairgraph._filehash as fh

    monkeypatch.setattr(fh, "_RACY_NS", 300_000_000)
    f = tmp_path / "x.bin"
    f.write_bytes(b"a" * 100)
    h = FileHasher(tmp_path / "memo")
    h.file_hash(f)
    h.file_hash(f)
    assert h.bytes_read == 200  # racy: read both times
    time.sleep(0.4)
    h.file_hash(f)
    h.file_hash(f)
    assert h.bytes_read == 300  # settled: memoised


def test_a_graph_over_an_edited_capture_is_not_served_stale(tmp_path):
    load_plugins()
    cap = write_tiny_capture(tmp_path / "cap")
    for p in cap.iterdir():
        _age(p)
    graph = load_graph(LOAD_GRAPH)
    first = execute(graph, {"capture": cap}, out_dir=None, cache=tmp_path / "cache")
    manifest = cap / "capture.json"
    st = os.stat(manifest)
    doc = json.loads(manifest.read_text())
    text = manifest.read_text()
    new = text.replace('"front"', '"frOnt"').replace('"view": "front"', '"view": "frOnt"')
    assert len(new) == len(text) and new != text
    with open(manifest, "r+") as fh:
        fh.write(new)
    os.utime(manifest, ns=(st.st_atime_ns, st.st_mtime_ns))
    second = execute(graph, {"capture": cap}, out_dir=None, cache=tmp_path / "cache")
    assert not second.report["nodes"]["load"]["cache_hit"]
    assert first.report["nodes"]["load"]["key"] != second.report["nodes"]["load"]["key"]
    assert first.report["outputs"]["files"]["hash"] != second.report["outputs"]["files"]["hash"]
    assert doc["views"][0]["name"] == "front"


def test_cache_gc_reclaims_memo_files_of_gone_or_changed_files(tmp_path, monkeypatch):
    import hairgraph._filehash as fh
    from hairgraph import Cache

    monkeypatch.setattr(fh, "_RACY_NS", 0)
    cache = Cache(tmp_path / "cache")
    files = []
    for i in range(5):
        f = tmp_path / f"f{i}.txt"
        f.write_text(str(i))
        files.append(f)
    h = FileHasher(cache.files)
    for f in files:
        h.file_hash(f)
    assert len(list(cache.files.iterdir())) == 5
    files[0].unlink()
    files[1].write_text("changed")
    out = cache.gc(1 << 30)
    assert out["removed_memo_files"] == 2
    assert len(list(cache.files.iterdir())) == 3
