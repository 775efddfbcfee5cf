"""graphs/seed.json: the paper's pipeline is a valid graph of the library's nodes."""

import json
import pathlib

import hairgraph
from hairgraph import load_graph

SEED = pathlib.Path(__file__).resolve().parents[3] / "graphs" / "seed.json"

PAPER_ORDER = ["capture.load", "shell.from_traces", "scalp.region", "voxels.hair_region", "image.strokes",
               "flow.orient_strokes", "flow.lift_to_shell", "flow.surface_voxels", "flow.propagate_inward",
               "follicles.parting", "follicles.hcp", "follicles.layers", "strands.grow", "strands.resample",
               "usd.export_groom"]


def test_seed_graph_validates():
    hairgraph.load_plugins()
    load_graph(SEED)  # raises GraphError listing every problem


def test_seed_graph_is_the_paper_pipeline():
    doc = json.loads(SEED.read_text())
    types = {n["type"] for n in doc["nodes"].values()}
    assert set(PAPER_ORDER) <= types
    assert doc["inputs"]["capture"]["type"] == "folder" and "default" not in doc["inputs"]["capture"]
    assert doc["nodes"]["load"]["params"]["path"] == "$inputs.capture"
    assert doc["outputs"]["groom"] == "export"
