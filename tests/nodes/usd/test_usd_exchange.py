"""USC-HairSalon .data read/write and PLY polylines."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.types import Strands
from hairgraph.nodes.usd import (hair_data_bytes, ply_polylines_bytes, read_hair_data, read_hair_data_node,
                                 write_hair_data, write_hair_data_node, write_ply_polylines_node)


def strands() -> Strands:
    pts = np.array([[0, 1.7, 0], [0, 1.6, 0.01], [0, 1.5, 0.02],
                    [0.05, 1.7, 0], [0.05, 1.6, 0]], np.float32) * 1000  # mm
    return Strands(pts, np.array([3, 2], np.int32), np.array([0, 1], np.int32), np.zeros(2, np.int32))


def hand_written_data() -> bytes:
    """A file as the USC-HairSalon database has them: metres, with a one-point bald strand."""
    out = struct.pack("<i", 3)
    out += struct.pack("<i", 2) + struct.pack("<6f", 0, 1.7, 0, 0, 1.6, 0.01)
    out += struct.pack("<i", 1) + struct.pack("<3f", 0.1, 1.7, 0)
    out += struct.pack("<i", 3) + struct.pack("<9f", 0.05, 1.7, 0, 0.05, 1.6, 0, 0.05, 1.5, 0)
    return out


def test_read_hand_written_file(tmp_path):
    (tmp_path / "s.data").write_bytes(hand_written_data())
    s = read_hair_data(tmp_path / "s.data")
    assert s.counts.tolist() == [2, 3]
    assert s.follicle_ids.tolist() == [0, 2]  # index in the file: the bald strand is skipped
    np.testing.assert_allclose(s.points[0], [0, 1700, 0], atol=1e-3)
    np.testing.assert_allclose(s.points[-1], [50, 1500, 0], atol=1e-3)
    keep_all = read_hair_data_node(path=tmp_path / "s.data", min_points=1, units="mm")
    assert keep_all.counts.tolist() == [2, 1, 3]
    np.testing.assert_allclose(keep_all.points[0], [0, 1.7, 0], atol=1e-6)


@pytest.mark.parametrize("units", ["m", "cm", "mm"])
def test_write_then_read(tmp_path, units):
    s = strands()
    write_hair_data(s, tmp_path / "s.data", units=units)
    back = read_hair_data(tmp_path / "s.data", units=units)
    np.testing.assert_array_equal(back.counts, s.counts)
    np.testing.assert_allclose(back.points, s.points, rtol=1e-6)
    data = (tmp_path / "s.data").read_bytes()
    assert struct.unpack_from("<ii", data) == (2, 3)
    assert len(data) == 4 * (1 + 2 + 3 * 5)
    files = dict(write_hair_data_node(s, units=units).items())
    assert files["strands.data"] == data


def test_broken_data_files_fail_with_the_reason(tmp_path):
    good = hand_written_data()
    for name, blob, match in [("trunc.data", good[:-8], "past the end"),
                              ("odd.data", good + b"\0", "4-byte"),
                              ("extra.data", good + b"\0\0\0\0", "after the last"),
                              ("short.data", struct.pack("<i", 5) + good[4:], "truncated")]:
        (tmp_path / name).write_bytes(blob)
        with pytest.raises(NodeError, match=match):
            read_hair_data(tmp_path / name)
    with pytest.raises(NodeError, match="no such file"):
        read_hair_data(tmp_path / "missing.data")


def test_ply_polylines_have_vertices_and_segment_edges():
    s = strands()
    blob = ply_polylines_bytes(s)
    header, body = blob.split(b"end_header\n", 1)
    lines = header.decode().splitlines()
    assert lines[:2] == ["ply", "format binary_little_endian 1.0"]
    assert "element vertex 5" in lines and "element edge 3" in lines
    verts = np.frombuffer(body[:5 * 12], "<f4").reshape(5, 3)
    edges = np.frombuffer(body[5 * 12:], "<i4").reshape(-1, 2)
    np.testing.assert_array_equal(verts, s.points)
    assert edges.tolist() == [[0, 1], [1, 2], [3, 4]]
    files = dict(write_ply_polylines_node(s, units="m").items())
    metres = np.frombuffer(files["strands.ply"].split(b"end_header\n", 1)[1][:60], "<f4").reshape(5, 3)
    np.testing.assert_allclose(metres, s.points / 1000, rtol=1e-6)
    assert hair_data_bytes(s) == hair_data_bytes(s)
