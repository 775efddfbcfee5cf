"""Port types: content hashes and the pickle-free cache format."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import hairgraph
from hairgraph import Files, HairgraphError, canonical_json, content_hash, dump, load, port_type


@port_type("test.Cloud")
@dataclasses.dataclass(frozen=True)
class Cloud:
    points: np.ndarray
    label: str = ""
    weights: tuple = ()
    meta: dict = dataclasses.field(default_factory=dict)
    child: "Cloud | None" = None


def assert_same(a, b):
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)
    elif dataclasses.is_dataclass(a):
        assert type(a) is type(b)
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name))
    elif isinstance(a, (tuple, list)):
        assert type(a) is type(b) and len(a) == len(b)
        for x, y in zip(a, b):
            assert_same(x, y)
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_same(a[k], b[k])
    elif isinstance(a, float) and math.isnan(a):
        assert math.isnan(b)
    else:
        assert a == b and type(a) is type(b)


def test_nested_port_type_round_trips_without_pickle():
    inner = Cloud(np.arange(6, dtype=np.float32).reshape(2, 3), "inner")
    value = Cloud(np.eye(3), "outer", (1, 2.5, "x", None), {"a": [1, 2], "b": {"c": np.int64(3).item()}}, inner)
    data = dump(value)
    assert b"pickle" not in data
    back = load(data)
    assert_same(value, back)
    assert content_hash(back) == content_hash(value)
    assert not back.points.flags.writeable  # cached arrays are read-only


def test_files_and_bytes_round_trip():
    f = Files.from_mapping({"b/x.bin": bytes(range(256)), "a.txt": b"hello"})
    back = load(dump(f))
    assert back.names == ("a.txt", "b/x.bin") and back.blobs == f.blobs
    assert content_hash(back) == content_hash(f)


@pytest.mark.parametrize("value", [1, 2.5, float("inf"), float("-inf"), "text", True, None, {"k": [1, (2, 3)]},
                                   [1, "a"], (1, 2), b"raw"])
def test_plain_values_round_trip(value):
    assert_same(value, load(dump(value)))


def test_hash_distinguishes_dtype_shape_structure_and_type():
    a = np.zeros((2, 3))
    assert content_hash(a) != content_hash(a.astype(np.float32))
    assert content_hash(a) != content_hash(a.reshape(3, 2))
    assert content_hash([1, [2]]) != content_hash([[1], 2])
    assert content_hash({"a": 1}) != content_hash({"b": 1})
    assert content_hash(Cloud(a)) != content_hash(Cloud(a, "x"))
    assert content_hash("1") != content_hash(1)
    assert content_hash(np.asfortranarray(np.arange(6).reshape(2, 3))) == content_hash(np.arange(6).reshape(2, 3))


def test_odd_arrays_round_trip():
    structured = np.zeros(3, dtype=[("x", "<f4"), ("y", "<i2", (2,)), ("z", [("q", "u1")])])
    for array in (np.array(3.5), np.zeros((0, 3)), np.eye(2, dtype=">f8"), structured,
                  np.array(["2020-01-01"], dtype="datetime64[D]"), np.arange(12).reshape(3, 4)[:, ::2]):
        back = load(dump(array))
        assert back.dtype == array.dtype and back.shape == array.shape
        np.testing.assert_array_equal(back, array)
    assert content_hash(np.array(3.5)) != content_hash(np.array([3.5]))


def test_empty_arrays_of_any_shape_hash_by_shape():
    # a view with no strokes gives (0, 2) point arrays: hashing them must not fail
    hashes = {content_hash(np.zeros(shape, np.float32)) for shape in [(0,), (0, 2), (0, 3), (2, 0, 3)]}
    assert len(hashes) == 4
    assert content_hash(np.zeros((0, 2), np.float32)) != content_hash(np.zeros((0, 2), np.float64))


def test_objects_written_as_npz_by_earlier_versions_still_load():
    import io
    import json

    buf = io.BytesIO()
    doc = json.dumps({"format": hairgraph._porttypes.FORMAT_VERSION, "value": {"$array": "a0"}})
    np.savez(buf, a0=np.arange(4.0), __structure__=np.frombuffer(doc.encode(), np.uint8))
    np.testing.assert_array_equal(load(buf.getvalue()), np.arange(4.0))


def test_canonical_json_normalises_numbers_and_key_order():
    assert canonical_json({"b": 1.0, "a": (1, 2)}) == canonical_json({"a": [1, 2], "b": 1}) == '{"a":[1,2],"b":1}'
    assert canonical_json(float("nan")) != canonical_json(float("inf"))


def test_unregistered_types_are_refused():
    @dataclasses.dataclass(frozen=True)
    class Loose:
        x: int

    with pytest.raises(HairgraphError):
        dump(Loose(1))
    with pytest.raises(HairgraphError):
        dump(np.array([object()], dtype=object))
    with pytest.raises(HairgraphError):
        port_type("test.NotFrozen")(type("NotFrozen", (), {}))


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(dtype=st.sampled_from([np.float32, np.float64, np.int32, np.uint8, np.bool_]),
                  shape=hnp.array_shapes(min_dims=0, max_dims=3, max_side=5)))
def test_arrays_round_trip_and_hash_stably(array):
    back = load(dump(array))
    assert back.dtype == array.dtype and back.shape == array.shape
    assert back.tobytes() == array.tobytes()
    assert content_hash(back) == content_hash(array.copy())


json_leaves = st.none() | st.booleans() | st.integers(-2**60, 2**60) | st.floats() | st.text(max_size=10)
json_trees = st.recursive(json_leaves, lambda c: st.lists(c, max_size=3) | st.tuples(c, c)
                          | st.dictionaries(st.text(max_size=5), c, max_size=3), max_leaves=15)


@settings(max_examples=100, deadline=None)
@given(json_trees)
def test_json_trees_round_trip(value):
    back = load(dump(value))
    assert_same(value, back)
    assert content_hash(back) == content_hash(value)


def test_registered_builtin_names():
    names = hairgraph.registered_types()
    assert {"int", "float", "str", "bool", "dict", "list", "ndarray", "Files"} <= set(names)
    assert hairgraph.type_name(np.ndarray) == "ndarray" and hairgraph.lookup_type("Files") is Files
