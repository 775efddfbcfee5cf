"""The content-addressed cache: file hashing, verification, maintenance."""

from __future__ import annotations

import json
import time
import os
import pathlib

import numpy as np
import pytest
import xxhash

import hairgraph
from hairgraph import Cache, HairgraphError, dump, execute, load_graph
from hairgraph._cache import atomic_write, parse_size
from hairgraph._filehash import FileHasher


def read_graph(kind="read", param_type="file"):
    return load_graph({"format": "hairgraph/1", "inputs": {"p": {"type": param_type}},
                       "nodes": {"r": {"type": f"test.{kind}", "params": {"path": "$inputs.p"}}},
                       "outputs": {"text": "r.out"}})


def age(path, seconds=10):
    """Move a file's mtime into the past (beyond the racy window of the stat memo)."""
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns - int(seconds * 1e9)))


def test_changed_file_content_invalidates_a_touched_unchanged_file_does_not(tmp_path, cache_dir, calls):
    f = tmp_path / "data.txt"
    f.write_text("one")
    age(f)
    assert execute(read_graph(), {"p": str(f)}, cache=cache_dir).outputs["text"] == "one"
    assert calls() == ["r"]
    os.utime(f)  # touched, content unchanged
    execute(read_graph(), {"p": str(f)}, cache=cache_dir)
    assert calls() == []
    f.write_text("two")  # same path, same size, new content
    age(f, 5)
    assert execute(read_graph(), {"p": str(f)}, cache=cache_dir).outputs["text"] == "two"
    assert calls() == ["r"]


def test_same_content_elsewhere_shares_the_key_only_with_the_same_file_name(tmp_path, cache_dir, calls):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for d in ("a", "b"):
        (tmp_path / d / "data.txt").write_text("same")
    (tmp_path / "a" / "other.txt").write_text("same")
    execute(read_graph(), {"p": str(tmp_path / "a" / "data.txt")}, cache=cache_dir)
    execute(read_graph(), {"p": str(tmp_path / "b" / "data.txt")}, cache=cache_dir)
    assert calls() == ["r"]
    execute(read_graph(), {"p": str(tmp_path / "a" / "other.txt")}, cache=cache_dir)
    assert calls() == ["r"]  # the name can matter to a reader (extension): part of the key


def test_folder_parameters_hash_every_file_below(tmp_path, cache_dir, calls):
    d = tmp_path / "cap"
    (d / "sub").mkdir(parents=True)
    (d / "a.txt").write_text("A")
    (d / "sub" / "b.txt").write_text("B")
    g = read_graph("listdir", "folder")
    execute(g, {"p": str(d)}, cache=cache_dir)
    execute(g, {"p": str(d)}, cache=cache_dir)
    assert calls() == ["r"]
    (d / "sub" / "b.txt").write_text("C")  # a file the node does not list still counts
    execute(g, {"p": str(d)}, cache=cache_dir)
    assert calls() == ["r"]
    (d / "sub" / "b.txt").rename(d / "sub" / "c.txt")  # a rename changes the folder
    execute(g, {"p": str(d)}, cache=cache_dir)
    assert calls() == ["r"]


def test_stat_memo_skips_reading_unchanged_files(tmp_path, monkeypatch):
    import time

    import hairgraph._filehash as filehash

    # the memo trusts a stat only once the inode change time (which utime moves too) is
    # older than the racy window: shortened here instead of waiting two seconds
    monkeypatch.setattr(filehash, "_RACY_NS", 200_000_000)
    f = tmp_path / "big.bin"
    f.write_bytes(os.urandom(1 << 16))
    age(f)
    time.sleep(0.3)
    h = FileHasher(tmp_path / "memo")
    first = h.file_hash(f)
    assert h.bytes_read == 1 << 16
    assert h.file_hash(f) == first and h.bytes_read == 1 << 16
    fresh = FileHasher(tmp_path / "memo")  # another process: the memo on disk
    assert fresh.file_hash(f) == first and fresh.bytes_read == 0
    os.utime(f)
    assert fresh.file_hash(f) == first and fresh.bytes_read == 1 << 16


def test_recently_modified_files_are_not_memoised(tmp_path):
    f = tmp_path / "new.txt"
    f.write_text("x")
    h = FileHasher()
    h.file_hash(f)
    h.file_hash(f)
    assert h.bytes_read == 2


def corrupt_all_objects(cache: Cache, mode: str) -> int:
    n = 0
    for p in cache.objects.glob("*/*"):
        data = p.read_bytes()
        if mode == "flip":
            p.write_bytes(data[:-1] + bytes([data[-1] ^ 0xFF]))
        elif mode == "truncate":
            p.write_bytes(data[: len(data) // 2])
        else:
            p.unlink()
        n += 1
    return n


@pytest.mark.parametrize("mode", ["flip", "truncate", "delete"])
def test_corrupted_objects_are_detected_and_recomputed(cache_dir, calls, mode):
    g = load_graph({"format": "hairgraph/1", "nodes": {
        "a": {"type": "test.array", "params": {"n": 100, "seed": 3}},
        "t": {"type": "test.total", "inputs": {"x": "a.out"}},
        "b": {"type": "test.scale", "inputs": {"x": "t.out"}}}, "outputs": {"b": "b.out", "a": "a.out"}})
    expected = execute(g, cache=cache_dir).outputs
    calls()
    assert corrupt_all_objects(Cache(cache_dir), mode) >= 3
    r = execute(g, cache=cache_dir)
    assert r.outputs["b"] == expected["b"]
    np.testing.assert_array_equal(r.outputs["a"], expected["a"])
    assert calls() == ["a", "b", "t"]  # b needs t, whose object is broken too
    assert r.report["nodes"]["a"].get("recomputed") and r.report["nodes"]["b"].get("recomputed")
    for p in Cache(cache_dir).objects.glob("*/*"):  # the store is whole again
        assert hairgraph._cache.object_hash(p.read_bytes()) == p.name


def test_corrupted_input_object_is_recomputed_for_a_consumer(cache_dir, calls):
    g = load_graph({"format": "hairgraph/1", "nodes": {
        "a": {"type": "test.array", "params": {"n": 50}},
        "t": {"type": "test.total", "inputs": {"x": "a.out"}}}, "outputs": {"t": "t.out"}})
    expected = execute(g, cache=cache_dir).outputs["t"]
    calls()
    cache = Cache(cache_dir)
    for e in cache.entries.glob("*/*.json"):
        entry = json.loads(e.read_text())
        if entry["node"] == "test.array":  # break a's object
            obj = pathlib.Path(cache._object_path(entry["outputs"]["out"]["object"]))
            obj.write_bytes(obj.read_bytes()[:-8])
        else:  # and make t run, so that it needs a's array
            e.unlink()
    assert execute(g, cache=cache_dir).outputs["t"] == expected
    assert calls() == ["a", "t"]
    execute(g, cache=cache_dir)
    assert calls() == []


def test_corrupted_entry_is_a_miss(cache_dir, calls):
    g = load_graph({"format": "hairgraph/1", "nodes": {"c": {"type": "test.const", "params": {"value": 7}}},
                    "outputs": {"c": "c.out"}})
    execute(g, cache=cache_dir)
    for e in Cache(cache_dir).entries.glob("*/*.json"):
        e.write_text("{not json")
    calls()
    assert execute(g, cache=cache_dir).outputs["c"] == 7.0 and calls() == ["c"]


def test_info_clear_and_gc(cache_dir):
    cache = Cache(cache_dir)
    for seed in range(4):
        g = load_graph({"format": "hairgraph/1", "nodes": {"b": {"type": "test.big", "params": {"megabytes": 1},
                                                                 "inputs": {"x": "c.out"}},
                                                           "c": {"type": "test.const", "params": {"value": seed}}}})
        execute(g, cache=cache)
        entries = sorted(cache.entries.glob("*/*.json"), key=os.path.getmtime)
        for i, e in enumerate(entries):  # distinct use times: older runs first
            os.utime(e, (1e9 + i, 1e9 + i))
    info = cache.info()
    assert info["entries"] == 8 and info["bytes"] > 4 << 20
    out = cache.gc(parse_size("2.5M"))
    assert cache.info()["bytes"] <= parse_size("2.5M") and out["removed_entries"] >= 2
    assert cache.info()["entries"] >= 2  # the most recently used run survives
    kept = {e.stem for e in cache.entries.glob("*/*.json")}
    assert {p.stem for p in cache.locks.glob("*/*.lock")} <= kept  # evicted keys' locks went too
    cache.clear()
    assert cache.info() == {**info, "entries": 0, "objects": 0, "bytes": 0}


def test_parse_size():
    assert parse_size("500") == 500
    assert parse_size("1K") == 1024 and parse_size("2M") == 2 << 20 and parse_size("1.5GiB") == int(1.5 * (1 << 30))
    with pytest.raises(ValueError):
        parse_size("lots")


def test_atomic_write_leaves_nothing_behind_on_failure(tmp_path):
    target = tmp_path / "x.bin"
    with pytest.raises(TypeError):
        atomic_write(target, object())  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []
    atomic_write(target, b"ok")
    assert target.read_bytes() == b"ok" and list(tmp_path.iterdir()) == [target]


def test_env_variable_moves_the_default_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HAIRGRAPH_CACHE", str(tmp_path / "elsewhere"))
    assert hairgraph.default_cache_dir() == tmp_path / "elsewhere"
    assert Cache().root == tmp_path / "elsewhere"


# --------------------------------------------------------------------------- a cache that stays small


def sparse_graph(value: float = 1.0, megabytes: int = 8) -> dict:
    return {"format": "hairgraph/1",
            "nodes": {"c": {"type": "test.const", "params": {"value": value}},
                      "s": {"type": "test.sparse", "inputs": {"x": "c.out"}, "params": {"megabytes": megabytes}}},
            "outputs": {"s": "s.out"}}


def object_file(cache: Cache, key: str, port: str = "out") -> pathlib.Path:
    entry = cache.get_entry(key)
    oid = entry["outputs"][port]["object"]
    return cache.objects / oid[:2] / oid


def test_large_objects_are_stored_compressed_and_verified_on_read(cache_dir, calls):
    from hairgraph._cache import COMPRESS_MIN, _ZSTD_MAGIC

    first = execute(sparse_graph(), cache=cache_dir)
    value = np.array(first.outputs["s"])
    cache = Cache(cache_dir)
    path = object_file(cache, first.report["nodes"]["s"]["key"])
    blob = path.read_bytes()
    assert blob.startswith(_ZSTD_MAGIC) and len(blob) < value.nbytes / 20  # 8 MiB of mostly zeros
    assert path.name == xxhash.xxh3_128_hexdigest(dump(value))  # named by the uncompressed bytes
    calls()
    again = execute(sparse_graph(), cache=cache_dir)
    assert calls() == [] and np.array_equal(again.outputs["s"], value)
    # a flipped byte inside the compressed frame, then a truncated frame: a miss, never a wrong value
    for damage in (lambda b: b[:100] + bytes([b[100] ^ 0xFF]) + b[101:], lambda b: b[: len(b) // 2]):
        path.write_bytes(damage(blob))
        rerun = execute(sparse_graph(), cache=cache_dir)
        assert calls() == ["s"] and np.array_equal(rerun.outputs["s"], value)
        assert path.read_bytes() == blob  # stored again, whole
    # small objects and incompressible ones stay raw
    small = execute(sparse_graph(2.0), cache=cache_dir)
    assert not object_file(cache, small.report["nodes"]["c"]["key"]).read_bytes().startswith(_ZSTD_MAGIC)
    big = execute({"format": "hairgraph/1", "nodes": {"c": {"type": "test.const"},
                                                      "b": {"type": "test.big", "inputs": {"x": "c.out"},
                                                            "params": {"megabytes": 1}}},
                   "outputs": {"b": "b.out"}}, cache=cache_dir)
    raw = object_file(cache, big.report["nodes"]["b"]["key"]).read_bytes()
    assert not raw.startswith(_ZSTD_MAGIC) and len(raw) > COMPRESS_MIN


def test_cache_info_breaks_the_size_down_by_node_type(cache_dir):
    execute(sparse_graph(1.0), cache=cache_dir)
    execute(sparse_graph(2.0), cache=cache_dir)
    info = Cache(cache_dir).info(by_node=True)
    assert list(info["by_node"]) == ["test.sparse", "test.const"]  # largest first
    assert info["by_node"]["test.sparse"]["entries"] == 2 and info["by_node"]["test.const"]["entries"] == 2
    assert info["by_node"]["test.sparse"]["bytes"] + info["by_node"]["test.const"]["bytes"] == info["bytes"]


def test_gc_keeps_what_the_latest_runs_used(cache_dir):
    cache = Cache(cache_dir)
    old = execute(sparse_graph(1.0), cache=cache)
    time.sleep(0.01)
    new = execute(sparse_graph(2.0), cache=cache)
    for e in cache.entries.glob("*/*.json"):  # the older run's entries used last: LRU alone would keep them
        os.utime(e, (2e9, 2e9) if e.stem in old.report["nodes"]["s"]["key"] else (1e9, 1e9))
    out = cache.gc(0, keep_runs=1)
    assert out["kept_for_runs"] == 2 and out["entries"] == 2
    kept = {e.stem for e in cache.entries.glob("*/*.json")}
    assert kept == {n["key"] for n in new.report["nodes"].values()}
    assert np.array_equal(execute(sparse_graph(2.0), cache=cache).outputs["s"], new.outputs["s"])
    # without a size: everything the latest N runs did not use goes
    execute(sparse_graph(3.0), cache=cache)
    execute(sparse_graph(2.0), cache=cache)
    cache.gc(keep_runs=1)
    assert {e.stem for e in cache.entries.glob("*/*.json")} == kept
    with pytest.raises(HairgraphError, match="--max-size"):
        cache.gc()
    assert len(cache.recent_runs(100)) == 5


def test_compression_can_be_turned_off_and_both_kinds_read(cache_dir, monkeypatch, calls):
    from hairgraph._cache import _ZSTD_MAGIC

    monkeypatch.setenv("HAIRGRAPH_CACHE_COMPRESS", "0")
    raw = execute(sparse_graph(), cache=cache_dir)
    assert not object_file(Cache(cache_dir), raw.report["nodes"]["s"]["key"]).read_bytes().startswith(_ZSTD_MAGIC)
    monkeypatch.delenv("HAIRGRAPH_CACHE_COMPRESS")
    calls()
    again = execute(sparse_graph(), cache=cache_dir)  # raw objects read by a compressing cache
    assert calls() == [] and np.array_equal(again.outputs["s"], raw.outputs["s"])


def test_the_key_recipe_is_the_hasher_stream(cache_dir):
    """Keys are built as one byte string (the scheduler's fast path) but stay the framed
    stream a Hasher gives: prefix, canonical parameters, each input port and hash."""
    from hairgraph import node_spec
    from hairgraph._cache import CACHE_FORMAT
    from hairgraph._code import code_digest
    from hairgraph._porttypes import Hasher, canonical_json, content_hash

    g = load_graph({"format": "hairgraph/1", "nodes": {
        "c": {"type": "test.const", "params": {"value": 3}},
        "s": {"type": "test.scale", "inputs": {"x": "c.out"}, "params": {"factor": 1.5}},
        "a": {"type": "test.add", "inputs": {"a": "s.out"}}}, "outputs": {"a": "a.out"}})
    report = execute(g, cache=cache_dir).report["nodes"]

    def key(node_type, params, inputs):
        spec = node_spec(node_type)
        h = Hasher()
        h.update_str(b"C", "\0".join([CACHE_FORMAT, spec.name, str(spec.version), code_digest(spec.module)]))
        h.update_str(b"P", canonical_json(params))
        for port in spec.inputs:
            h.update_str(b"I", port)
            h.update_str(b"H", inputs.get(port, "-"))
        return h.hexdigest()

    defaults = {n: p.default for n, p in node_spec("test.scale").params.items()}
    assert report["c"]["key"] == key("test.const", {"value": 3}, {})
    assert report["s"]["key"] == key("test.scale", {**defaults, "factor": 1.5}, {"x": content_hash(3.0)})
    assert report["a"]["key"] == key("test.add", {}, {"a": content_hash(4.5)})


def test_temporary_names_are_unique_and_say_their_process():
    import concurrent.futures

    from hairgraph._cache import _TMP_RE, temp_name

    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        names = list(pool.map(lambda _: temp_name(), range(2000)))
    assert len(set(names)) == len(names)
    assert all(int(_TMP_RE.match(n).group(1)) == os.getpid() for n in names)
