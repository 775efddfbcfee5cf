import pytest

from hairgraph import Files, NodeError, execute
from hairgraph.nodes.files import merge, under


def test_under_names_files_below_a_folder():
    f = Files.from_mapping({"index.html": b"<html/>", "fig/a.png": b"png"})
    out = under(f, folder="report/run1")
    assert out.names == ("report/run1/fig/a.png", "report/run1/index.html")
    assert out.blobs == f.blobs
    assert under(f, folder="") is f


@pytest.mark.parametrize("folder", ["../up", "/abs", "a/../../b"])
def test_under_refuses_folders_leaving_the_output(folder):
    with pytest.raises(NodeError, match="folder"):
        under(Files.from_mapping({"a": b""}), folder=folder)


def test_merge_later_wins_and_sorts():
    a = Files.from_mapping({"x": b"1", "y": b"1"})
    b = Files.from_mapping({"y": b"2"})
    out = merge(a, b)
    assert out.names == ("x", "y") and out.blobs == (b"1", b"2")


def test_in_a_graph_files_land_below_the_folder(tmp_path):
    graph = {
        "format": "hairgraph/1",
        "inputs": {"layers": {"type": "Files"}},
        "nodes": {"put": {"type": "files.under", "inputs": {"files": "$inputs.layers"}, "params": {"folder": "sub"}}},
        "outputs": {"files": "put"},
    }
    result = execute(graph, inputs={"layers": Files.from_mapping({"a.txt": b"hi"})}, out_dir=tmp_path, cache=None)
    result.raise_for_error()
    assert (tmp_path / "sub" / "a.txt").read_bytes() == b"hi"
